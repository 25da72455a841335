//! Trajectory plots: one panel per degree of freedom (stacked), every
//! trajectory drawn as a line of position over time in its own colour — or,
//! with `values`, coloured by a number per trajectory (viridis: dark blue at
//! the smallest, yellow at the largest) with a colour bar above the panels,
//! e.g. the context each trajectory was generated for.

use super::{axis_label, draw_err, padded_range, palette, save_figure, tick_label, Figure};
use crate::error::{Error, Result};
use crate::primitives::trajectory::Trajectory;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// Options of [`plot_trajectories`].
#[derive(Clone, Debug)]
pub struct TrajectoryPlot {
    /// Which degrees of freedom to draw (0-based); `None`: all.
    pub dofs: Option<Vec<usize>>,
    /// Title above the first panel.
    pub title: String,
    /// Width in pixels; the height grows with the number of panels.
    pub width: u32,
    /// Height of one panel in pixels.
    pub panel_height: u32,
    /// One number per trajectory that colours it (None: a palette colour each).
    pub values: Option<Vec<f64>>,
    /// What the values are, written beside the colour bar.
    pub value_label: String,
}

/// Height of the colour bar strip, in pixels.
const BAR_HEIGHT: u32 = 50;

impl Default for TrajectoryPlot {
    fn default() -> Self {
        TrajectoryPlot {
            dofs: None,
            title: "Trajectories".into(),
            width: 900,
            panel_height: 220,
            values: None,
            value_label: "value".into(),
        }
    }
}

struct TrajFigure<'a> {
    trajs: &'a [Trajectory],
    dofs: Vec<usize>,
    title: &'a str,
    /// Per trajectory, its value and the values' range.
    values: Option<(&'a [f64], f64, f64, &'a str)>,
}

/// Viridis at the value's place in [lo, hi] (the middle when lo = hi).
fn viridis(v: f64, lo: f64, hi: f64) -> RGBColor {
    use plotters::style::colors::colormaps::{ColorMap, ViridisRGB};
    let u = if hi > lo { (v - lo) / (hi - lo) } else { 0.5 };
    ViridisRGB.get_color(u.clamp(0.0, 1.0) as f32)
}

impl TrajFigure<'_> {
    fn colour(&self, i: usize) -> RGBColor {
        match self.values {
            Some((v, lo, hi, _)) => viridis(v[i], lo, hi),
            None => palette(i),
        }
    }

    /// The colour bar: a gradient from lo to hi with both ends labelled.
    fn bar<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        lo: f64,
        hi: f64,
        label: &str,
    ) -> std::result::Result<(), String> {
        let (w, _) = area.dim_in_pixel();
        let (x0, x1) = (w as i32 / 4, 3 * w as i32 / 4);
        let steps = (x1 - x0).max(1);
        for k in 0..steps {
            let c = viridis(lo + (hi - lo) * k as f64 / steps as f64, lo, hi);
            area.draw(&Rectangle::new(
                [(x0 + k, 10), (x0 + k + 1, 28)],
                c.filled(),
            ))
            .map_err(draw_err)?;
        }
        let font = ("sans-serif", 14).into_font();
        let text = |s: String, x: i32, pos: Pos| -> std::result::Result<(), String> {
            area.draw(&Text::new(
                s,
                (x, 19),
                font.clone().into_text_style(area).pos(pos),
            ))
            .map_err(draw_err)
        };
        let centre = Pos::new(HPos::Center, VPos::Center);
        text(tick_label(&lo), x0 - 8, Pos::new(HPos::Right, VPos::Center))?;
        text(tick_label(&hi), x1 + 8, Pos::new(HPos::Left, VPos::Center))?;
        area.draw(&Text::new(
            label.to_string(),
            ((x0 + x1) / 2, 40),
            font.clone().into_text_style(area).pos(centre),
        ))
        .map_err(draw_err)?;
        Ok(())
    }
}

impl Figure for TrajFigure<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), String> {
        let root = match self.values {
            Some((_, lo, hi, label)) => {
                let (bar, rest) = root.split_vertically(BAR_HEIGHT);
                self.bar(&bar, lo, hi, label)?;
                rest
            }
            None => root.clone(),
        };
        let panels = root.split_evenly((self.dofs.len(), 1));
        let (t0, t1) = padded_range(
            self.trajs
                .iter()
                .flat_map(|t| [t.times()[0], t.times()[t.len() - 1]]),
        );
        for (p, (area, &d)) in panels.iter().zip(&self.dofs).enumerate() {
            let (y0, y1) = padded_range(
                self.trajs
                    .iter()
                    .flat_map(|t| t.positions().column(d).iter().copied().collect::<Vec<_>>()),
            );
            let mut b = ChartBuilder::on(area);
            b.margin(10).x_label_area_size(30).y_label_area_size(60);
            if p == 0 {
                b.caption(self.title, ("sans-serif", 22));
            }
            let mut chart = b.build_cartesian_2d(t0..t1, y0..y1).map_err(draw_err)?;
            chart
                .configure_mesh()
                .x_label_formatter(&axis_label(t1 - t0))
                .y_label_formatter(&axis_label(y1 - y0))
                .x_desc(if p + 1 == self.dofs.len() {
                    "t [s]"
                } else {
                    ""
                })
                .y_desc(format!("q{}", d + 1))
                .label_style(("sans-serif", 13))
                .draw()
                .map_err(draw_err)?;
            for (i, t) in self.trajs.iter().enumerate() {
                let pts: Vec<(f64, f64)> = t
                    .times()
                    .iter()
                    .copied()
                    .zip(t.positions().column(d).iter().copied())
                    .collect();
                chart
                    .draw_series(LineSeries::new(pts, self.colour(i).stroke_width(2)))
                    .map_err(draw_err)?;
            }
        }
        Ok(())
    }
}

/// Draw trajectories, one panel per degree of freedom, into a PNG or SVG file.
pub fn plot_trajectories(
    trajs: &[Trajectory],
    path: impl AsRef<Path>,
    opts: &TrajectoryPlot,
) -> Result<()> {
    let first = trajs
        .first()
        .ok_or_else(|| Error::invalid("plot_trajectories needs at least one trajectory, got 0"))?;
    let dof = trajs.iter().map(|t| t.dof()).min().unwrap_or(first.dof());
    let dofs = opts.dofs.clone().unwrap_or_else(|| (0..dof).collect());
    if dofs.is_empty() {
        return Err(Error::invalid(
            "plot_trajectories: `dofs` selects no degree of freedom",
        ));
    }
    if let Some(d) = dofs.iter().find(|&&d| d >= dof) {
        return Err(Error::invalid(format!(
            "plot_trajectories: degree of freedom {d} does not exist (the trajectories have {dof}, numbered from 0)"
        )));
    }
    let values = match &opts.values {
        None => None,
        Some(v) => {
            if v.len() != trajs.len() {
                return Err(Error::invalid(format!(
                    "plot_trajectories: `values` needs one number per trajectory: {} trajectories, {} values",
                    trajs.len(),
                    v.len()
                )));
            }
            if let Some(x) = v.iter().find(|x| !x.is_finite()) {
                return Err(Error::invalid(format!(
                    "plot_trajectories: `values` must be finite numbers, got {x}"
                )));
            }
            let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            Some((v.as_slice(), lo, hi, opts.value_label.as_str()))
        }
    };
    let bar = if values.is_some() { BAR_HEIGHT } else { 0 };
    let height = opts.panel_height * dofs.len() as u32 + 40 + bar;
    save_figure(
        &TrajFigure {
            trajs,
            dofs,
            title: &opts.title,
            values,
        },
        path,
        (opts.width, height),
    )
}
