//! Trajectory plots: one panel per degree of freedom (stacked), every
//! trajectory drawn as a line of position over time in its own colour.

use super::{draw_err, padded_range, palette, save_figure, tick_label, Figure};
use crate::error::{Error, Result};
use crate::primitives::trajectory::Trajectory;
use plotters::coord::Shift;
use plotters::prelude::*;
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
}

impl Default for TrajectoryPlot {
    fn default() -> Self {
        TrajectoryPlot {
            dofs: None,
            title: "Trajectories".into(),
            width: 900,
            panel_height: 220,
        }
    }
}

struct TrajFigure<'a> {
    trajs: &'a [Trajectory],
    dofs: Vec<usize>,
    title: &'a str,
}

impl Figure for TrajFigure<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), String> {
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
                .x_label_formatter(&tick_label)
                .y_label_formatter(&tick_label)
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
                    .draw_series(LineSeries::new(pts, palette(i).stroke_width(2)))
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
    let height = opts.panel_height * dofs.len() as u32 + 40;
    save_figure(
        &TrajFigure {
            trajs,
            dofs,
            title: &opts.title,
        },
        path,
        (opts.width, height),
    )
}
