//! `plot_promp`: ProMPs and trajectory distributions as mean ± 2 std bands, one
//! panel per degree of freedom, with a few sampled movements and the
//! via-points marked. PNG or SVG by the file extension.

use super::{axis_label, chart_spans, free_corner, headroom, legend_size, tick_label};
use crate::error::{Error, Result};
use crate::math::Vector;
use crate::primitives::promp::ProMp;
use crate::primitives::trajdist::TrajDist;
use crate::primitives::trajectory::Trajectory;
use plotters::coord::Shift;
use plotters::prelude::*;

/// Something with per-time marginals that can be drawn.
#[derive(Clone, Debug)]
pub enum Dist {
    /// A ProMP (can also be sampled).
    ProMp(ProMp),
    /// A trajectory distribution (e.g. from `blend`).
    Traj(TrajDist),
}

impl Dist {
    fn dof(&self) -> usize {
        match self {
            Dist::ProMp(p) => p.dof(),
            Dist::Traj(d) => d.dof(),
        }
    }
    fn span(&self) -> (f64, f64) {
        match self {
            Dist::ProMp(p) => (0.0, p.duration()),
            Dist::Traj(d) => (d.start(), d.end()),
        }
    }
    fn mean_std(&self, t: f64) -> Result<(Vector, Vector)> {
        match self {
            Dist::ProMp(p) => Ok((p.mean(t)?, p.std(t)?)),
            Dist::Traj(d) => Ok((d.mean(t)?, d.std(t)?)),
        }
    }
}

/// A via-point to mark: positions `pos` of `dofs` (None: all) at time `t`.
#[derive(Clone, Debug)]
pub struct Via {
    /// Time.
    pub t: f64,
    /// Positions, one per marked DOF.
    pub pos: Vector,
    /// The DOFs the positions belong to (None: 0, 1, …).
    pub dofs: Option<Vec<usize>>,
}

/// Options of [`plot_promp`].
#[derive(Clone, Debug, Default)]
pub struct PlotOptions {
    /// Times to evaluate at (None: 101 over each distribution's span).
    pub times: Option<Vec<f64>>,
    /// Samples drawn from each ProMP.
    pub samples: usize,
    /// The DOFs to draw (None: all).
    pub dofs: Option<Vec<usize>>,
    /// Via-points to mark.
    pub via_points: Vec<Via>,
    /// Legend labels, one per distribution.
    pub labels: Option<Vec<String>>,
    /// Seed for the samples.
    pub seed: u64,
}

const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

struct Series {
    times: Vec<f64>,
    mean: Vec<Vector>,
    std: Vec<Vector>,
    samples: Vec<Trajectory>,
}

/// Draw `dists` into `path` (.png or .svg).
pub fn plot_promp(dists: &[Dist], path: &str, o: &PlotOptions) -> Result<()> {
    if dists.is_empty() {
        return Err(Error::invalid(
            "plot_promp needs at least one ProMP or distribution",
        ));
    }
    let dof = dists[0].dof();
    if let Some((i, d)) = dists.iter().enumerate().find(|(_, d)| d.dof() != dof) {
        return Err(Error::invalid(format!(
            "plot_promp needs equal DOFs: item 0 has {dof}, item {i} has {}",
            d.dof()
        )));
    }
    let dofs: Vec<usize> = o.dofs.clone().unwrap_or_else(|| (0..dof).collect());
    if dofs.is_empty() {
        return Err(Error::invalid(
            "plot_promp: dofs must name at least one DOF",
        ));
    }
    if let Some(&d) = dofs.iter().find(|&&d| d >= dof) {
        return Err(Error::invalid(format!(
            "plot_promp: DOF {d} is out of range for {dof} DOFs"
        )));
    }
    if let Some(l) = &o.labels {
        if l.len() != dists.len() {
            return Err(Error::invalid(format!(
                "plot_promp: {} labels for {} distributions",
                l.len(),
                dists.len()
            )));
        }
    }
    let mut rng = crate::rng::from_seed(o.seed);
    let mut series = Vec::with_capacity(dists.len());
    for d in dists {
        let (t0, t1) = d.span();
        let times = o.times.clone().unwrap_or_else(|| {
            (0..=100)
                .map(|k| t0 + (t1 - t0) * k as f64 / 100.0)
                .collect()
        });
        let mut mean = Vec::with_capacity(times.len());
        let mut std = Vec::with_capacity(times.len());
        for &t in &times {
            let (m, s) = d.mean_std(t)?;
            mean.push(m);
            std.push(s);
        }
        let samples = match d {
            Dist::ProMp(p) if o.samples > 0 => p.sample(o.samples, &times, &mut rng)?,
            _ => Vec::new(),
        };
        series.push(Series {
            times,
            mean,
            std,
            samples,
        });
    }
    if let Some(dir) = std::path::Path::new(path).parent() {
        if !dir.as_os_str().is_empty() && !dir.exists() {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        }
    }
    let lower = path.to_lowercase();
    let size = (900u32, (260 * dofs.len() as u32).clamp(300, 2400));
    let fail = |e: String| Error::io(path, e);
    // Text is laid out with the registered font for both backends.
    crate::plot::font::ensure_registered();
    if lower.ends_with(".svg") {
        let root = SVGBackend::new(path, size).into_drawing_area();
        draw(&root, &series, &dofs, o).map_err(fail)?;
        root.present().map_err(|e| fail(e.to_string()))
    } else if lower.ends_with(".png") {
        crate::memory::check(
            &format!("a {} × {} picture", size.0, size.1),
            &[size.0 as usize, size.1 as usize, 3],
            1,
        )?;
        let root = BitMapBackend::new(path, size).into_drawing_area();
        draw(&root, &series, &dofs, o).map_err(fail)?;
        root.present().map_err(|e| fail(e.to_string()))
    } else {
        Err(Error::invalid(format!(
            "plot_promp: the file must end in .png or .svg, got {path}"
        )))
    }
}

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    series: &[Series],
    dofs: &[usize],
    o: &PlotOptions,
) -> std::result::Result<(), String> {
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
    root.fill(&WHITE).map_err(e)?;
    let panels = root.split_evenly((dofs.len(), 1));
    for (panel, &d) in panels.iter().zip(dofs) {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let (mut t0, mut t1) = (f64::INFINITY, f64::NEG_INFINITY);
        for s in series {
            for (m, sd) in s.mean.iter().zip(&s.std) {
                lo = lo.min(m[d] - 2.0 * sd[d]);
                hi = hi.max(m[d] + 2.0 * sd[d]);
            }
            for tr in &s.samples {
                for v in tr.positions().column(d).iter() {
                    lo = lo.min(*v);
                    hi = hi.max(*v);
                }
            }
            t0 = t0.min(s.times[0]);
            t1 = t1.max(s.times[s.times.len() - 1]);
        }
        for v in &o.via_points {
            let idx = v.dofs.clone().unwrap_or_else(|| (0..v.pos.len()).collect());
            if let Some(k) = idx.iter().position(|&x| x == d) {
                if k < v.pos.len() {
                    lo = lo.min(v.pos[k]);
                    hi = hi.max(v.pos[k]);
                }
            }
        }
        let pad = ((hi - lo) * 0.05).max(1e-6);
        if t1 <= t0 {
            t1 = t0 + 1.0;
        }
        let build = |top: f64| {
            ChartBuilder::on(panel)
                .margin(8)
                .caption(format!("DOF {d}"), ("sans-serif", 16))
                .x_label_area_size(28)
                .y_label_area_size(52)
                .build_cartesian_2d(t0..t1, (lo - pad)..top)
        };
        let mut chart = build(hi + pad).map_err(e)?;
        // The legend goes to a corner that covers no band, sample or
        // via-point; when every corner covers some, the y range grows at the
        // top by the legend's height and the legend sits in that strip.
        let mut corner = SeriesLabelPosition::UpperRight;
        if let Some(labels) = &o.labels {
            let size = legend_size(labels, &("sans-serif", 12).into_font().into());
            let (area, px) = chart_spans(&chart, &drawn_spans(series, d, o));
            match free_corner(area, size, &px) {
                Some(c) => corner = c,
                None => {
                    panel.fill(&WHITE).map_err(e)?;
                    let top = headroom(lo - pad, hi + pad, area.1, size.1);
                    chart = build(top).map_err(e)?;
                }
            }
        }
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .x_label_formatter(&tick_label)
            .y_label_formatter(&axis_label(hi - lo))
            .draw()
            .map_err(e)?;
        for (i, s) in series.iter().enumerate() {
            let c = COLOURS[i % COLOURS.len()];
            let mut band: Vec<(f64, f64)> = s
                .times
                .iter()
                .zip(s.mean.iter().zip(&s.std))
                .map(|(&t, (m, sd))| (t, m[d] + 2.0 * sd[d]))
                .collect();
            band.extend(
                s.times
                    .iter()
                    .zip(s.mean.iter().zip(&s.std))
                    .rev()
                    .map(|(&t, (m, sd))| (t, m[d] - 2.0 * sd[d])),
            );
            chart
                .draw_series(std::iter::once(Polygon::new(band, c.mix(0.2).filled())))
                .map_err(e)?;
            for tr in &s.samples {
                let pts: Vec<(f64, f64)> = tr
                    .times()
                    .iter()
                    .zip(tr.positions().column(d).iter())
                    .map(|(&t, &y)| (t, y))
                    .collect();
                chart
                    .draw_series(LineSeries::new(pts, c.mix(0.5).stroke_width(1)))
                    .map_err(e)?;
            }
            let mean: Vec<(f64, f64)> = s
                .times
                .iter()
                .zip(&s.mean)
                .map(|(&t, m)| (t, m[d]))
                .collect();
            let line = chart
                .draw_series(LineSeries::new(mean, c.stroke_width(2)))
                .map_err(e)?;
            if let Some(l) = &o.labels {
                line.label(l[i].clone()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
            }
        }
        let marks: Vec<(f64, f64)> = o
            .via_points
            .iter()
            .filter_map(|v| {
                let idx = v.dofs.clone().unwrap_or_else(|| (0..v.pos.len()).collect());
                idx.iter()
                    .position(|&x| x == d)
                    .filter(|&k| k < v.pos.len())
                    .map(|k| (v.t, v.pos[k]))
            })
            .collect();
        chart
            .draw_series(
                marks
                    .into_iter()
                    .map(|p| Cross::new(p, 7, BLACK.stroke_width(2))),
            )
            .map_err(e)?;
        if o.labels.is_some() {
            chart
                .configure_series_labels()
                .position(corner)
                .border_style(BLACK)
                .background_style(WHITE.mix(0.8))
                .draw()
                .map_err(e)?;
        }
    }
    Ok(())
}

/// What a panel draws for DOF `d`, as vertical spans (t, low, high): each
/// band from mean − 2 std to mean + 2 std, each sample's points and each
/// via-point mark (± 2 % of the band's scale, the cross's size).
fn drawn_spans(series: &[Series], d: usize, o: &PlotOptions) -> Vec<(f64, f64, f64)> {
    let mut spans = Vec::new();
    for s in series {
        for (&t, (m, sd)) in s.times.iter().zip(s.mean.iter().zip(&s.std)) {
            spans.push((t, m[d] - 2.0 * sd[d], m[d] + 2.0 * sd[d]));
        }
        for tr in &s.samples {
            for (&t, &y) in tr.times().iter().zip(tr.positions().column(d).iter()) {
                spans.push((t, y, y));
            }
        }
    }
    for v in &o.via_points {
        let idx = v.dofs.clone().unwrap_or_else(|| (0..v.pos.len()).collect());
        if let Some(k) = idx
            .iter()
            .position(|&x| x == d)
            .filter(|&k| k < v.pos.len())
        {
            spans.push((v.t, v.pos[k], v.pos[k]));
        }
    }
    spans
}
