//! Learning-curve plots: mean ± std bands of several curves in distinct
//! colours, with a legend, on a linear or logarithmic interaction axis.

use super::{
    axis_label, chart_spans, count_tick_label, draw_err, free_corner, headroom, legend_size,
    padded_range, palette, save_figure, Figure,
};
use crate::error::{Error, Result};
use crate::experiment::curve::Curve;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Options of [`plot_curves`].
#[derive(Clone, Debug)]
pub struct CurvePlot {
    /// Title above the plot.
    pub title: String,
    /// Label of the x axis.
    pub xlabel: String,
    /// Label of the y axis.
    pub ylabel: String,
    /// Logarithmic x axis (interaction counts spanning decades).
    pub log_x: bool,
    /// Size in pixels.
    pub size: (u32, u32),
}

impl Default for CurvePlot {
    fn default() -> Self {
        CurvePlot {
            title: "Learning curves".into(),
            xlabel: "interactions".into(),
            ylabel: "expected return".into(),
            log_x: false,
            size: (900, 600),
        }
    }
}

struct CurvesFigure<'a> {
    curves: &'a [Curve],
    opts: &'a CurvePlot,
}

impl Figure for CurvesFigure<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), String> {
        let xs = self.curves.iter().flat_map(|c| c.x.iter().copied());
        let (mut x0, mut x1) = padded_range(xs);
        let ys = self.curves.iter().flat_map(|c| {
            c.mean
                .iter()
                .zip(&c.std)
                .flat_map(|(m, s)| [m - s, m + s])
                .collect::<Vec<_>>()
        });
        let (y0, y1) = padded_range(ys);
        let mut chart = ChartBuilder::on(root);
        chart
            .caption(&self.opts.title, ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70);
        // Each arm draws the same series; only the coordinate type differs.
        let spans = drawn_spans(self.curves, self.opts.log_x);
        let y_label = axis_label(y1 - y0);
        let labels: Vec<String> = self.curves.iter().map(|c| c.label.clone()).collect();
        let legend = legend_size(&labels, &("sans-serif", 15).into_font().into());
        // The legend goes to a corner that covers no band; when every corner
        // covers some, the y range grows at the top to make room for it.
        macro_rules! series {
            ($build:expr) => {{
                let mut build = $build;
                let mut ctx = build(y1).map_err(draw_err)?;
                let (area, px) = chart_spans(&ctx, &spans);
                let corner = match free_corner(area, legend, &px) {
                    Some(c) => c,
                    None => {
                        root.fill(&WHITE).map_err(draw_err)?;
                        ctx = build(headroom(y0, y1, area.1, legend.1)).map_err(draw_err)?;
                        SeriesLabelPosition::UpperRight
                    }
                };
                // Interaction counts are whole numbers: integer ticks only.
                ctx.configure_mesh()
                    .x_desc(&self.opts.xlabel)
                    .y_desc(&self.opts.ylabel)
                    .x_label_formatter(&count_tick_label)
                    .y_label_formatter(&y_label)
                    .label_style(("sans-serif", 14))
                    .draw()
                    .map_err(draw_err)?;
                for (i, c) in self.curves.iter().enumerate() {
                    let col = palette(i);
                    let upper: Vec<(f64, f64)> =
                        c.x.iter()
                            .zip(c.mean.iter().zip(&c.std))
                            .map(|(&x, (&m, &s))| (x, m + s))
                            .collect();
                    let lower: Vec<(f64, f64)> =
                        c.x.iter()
                            .zip(c.mean.iter().zip(&c.std))
                            .map(|(&x, (&m, &s))| (x, m - s))
                            .collect();
                    let band: Vec<(f64, f64)> = upper
                        .iter()
                        .copied()
                        .chain(lower.iter().rev().copied())
                        .collect();
                    if band.len() >= 3 {
                        ctx.draw_series(std::iter::once(Polygon::new(band, col.mix(0.2).filled())))
                            .map_err(draw_err)?;
                    }
                    let line: Vec<(f64, f64)> =
                        c.x.iter().copied().zip(c.mean.iter().copied()).collect();
                    ctx.draw_series(LineSeries::new(line, col.stroke_width(2)))
                        .map_err(draw_err)?
                        .label(c.label.clone())
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(3))
                        });
                }
                ctx.configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 15))
                    .position(corner)
                    .draw()
                    .map_err(draw_err)?;
            }};
        }
        if self.opts.log_x {
            x0 = x0.max(
                self.curves
                    .iter()
                    .flat_map(|c| c.x.iter().copied())
                    .filter(|x| *x > 0.0)
                    .fold(f64::INFINITY, f64::min)
                    * 0.9,
            );
            if !x0.is_finite() || x0 <= 0.0 {
                x0 = 1.0;
            }
            x1 = x1.max(x0 * 10.0);
            series!(|top: f64| chart.build_cartesian_2d((x0..x1).log_scale(), y0..top));
        } else {
            series!(|top: f64| chart.build_cartesian_2d(x0..x1, y0..top));
        }
        Ok(())
    }
}

/// What the curves draw, as vertical spans (x, mean − std, mean + std) at
/// each point and 15 places between neighbours (a segment may cross a corner
/// between its points; on a log axis the places are spaced evenly in log x,
/// as the segment is drawn straight in pixels).
fn drawn_spans(curves: &[Curve], log_x: bool) -> Vec<(f64, f64, f64)> {
    let mut spans = Vec::new();
    for c in curves {
        let at = |i: usize| (c.x[i], c.mean[i] - c.std[i], c.mean[i] + c.std[i]);
        for i in 0..c.x.len() {
            let (x, lo, hi) = at(i);
            spans.push((x, lo, hi));
            if i + 1 < c.x.len() {
                let (x2, lo2, hi2) = at(i + 1);
                for k in 1..16 {
                    let f = k as f64 / 16.0;
                    let xf = if log_x && x > 0.0 && x2 > 0.0 {
                        x * (x2 / x).powf(f)
                    } else {
                        x + f * (x2 - x)
                    };
                    spans.push((xf, lo + f * (lo2 - lo), hi + f * (hi2 - hi)));
                }
            }
        }
    }
    spans
}

/// Draw learning curves (mean ± std bands, legend) into a PNG or SVG file.
pub fn plot_curves(curves: &[Curve], path: impl AsRef<Path>, opts: &CurvePlot) -> Result<()> {
    if curves.is_empty() {
        return Err(Error::invalid("plot_curves needs at least one curve"));
    }
    if let Some(c) = curves.iter().find(|c| c.is_empty()) {
        return Err(Error::invalid(format!(
            "curve \"{}\" has no points",
            c.label
        )));
    }
    if opts.log_x && curves.iter().all(|c| c.x.iter().all(|x| *x <= 0.0)) {
        return Err(Error::invalid("log_x needs positive x values"));
    }
    save_figure(&CurvesFigure { curves, opts }, path, opts.size)
}
