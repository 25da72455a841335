//! Point clouds on a plane: one square panel per cloud (two per row), all on
//! the same axes with equal scales, so that spreads compare across panels
//! (the puck endpoints of shots from several ProMPs, contexts of a learner).
//! Marks (a start, a target) are drawn in every panel.

use super::{axis_label, draw_err, padded_range, palette, save_figure, Figure};
use crate::error::{Error, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Options of [`plot_points`].
#[derive(Clone, Debug)]
pub struct PointsPlot {
    /// One title per cloud (default "set 1", "set 2", ...).
    pub labels: Vec<String>,
    /// Points marked with a cross in every panel, each with its name.
    pub marks: Vec<(String, (f64, f64))>,
    /// Axis names.
    pub xlabel: String,
    /// Axis names.
    pub ylabel: String,
    /// Side of one square panel in pixels.
    pub panel: u32,
}

impl Default for PointsPlot {
    fn default() -> Self {
        PointsPlot {
            labels: Vec::new(),
            marks: Vec::new(),
            xlabel: "x [m]".into(),
            ylabel: "y [m]".into(),
            panel: 420,
        }
    }
}

struct PointsFigure<'a> {
    sets: &'a [Vec<(f64, f64)>],
    opts: &'a PointsPlot,
    /// The common square window: (x0, x1, y0, y1).
    window: (f64, f64, f64, f64),
}

impl Figure for PointsFigure<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), String> {
        let cols = self.sets.len().min(2);
        let rows = self.sets.len().div_ceil(2);
        let panels = root.split_evenly((rows, cols));
        let (x0, x1, y0, y1) = self.window;
        for (i, (area, pts)) in panels.iter().zip(self.sets).enumerate() {
            let title = self
                .opts
                .labels
                .get(i)
                .cloned()
                .unwrap_or_else(|| format!("set {}", i + 1));
            let mut chart = ChartBuilder::on(area)
                .margin(12)
                .caption(title, ("sans-serif", 18))
                .x_label_area_size(35)
                .y_label_area_size(50)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(draw_err)?;
            chart
                .configure_mesh()
                .x_label_formatter(&axis_label(x1 - x0))
                .y_label_formatter(&axis_label(y1 - y0))
                .x_desc(self.opts.xlabel.as_str())
                .y_desc(self.opts.ylabel.as_str())
                .label_style(("sans-serif", 13))
                .draw()
                .map_err(draw_err)?;
            let colour = palette(i);
            chart
                .draw_series(
                    pts.iter()
                        .map(|&p| Circle::new(p, 3, colour.mix(0.7).filled())),
                )
                .map_err(draw_err)?;
            for (name, p) in &self.opts.marks {
                // The name beside the cross, not on it.
                let mark = EmptyElement::at(*p)
                    + Cross::new((0, 0), 6, BLACK.stroke_width(2))
                    + Text::new(name.clone(), (9, -16), ("sans-serif", 13));
                chart.draw_series(std::iter::once(mark)).map_err(draw_err)?;
            }
        }
        Ok(())
    }
}

/// Draw point clouds (each an array of (x, y)), one square panel per cloud on
/// common, equally scaled axes, into a PNG or SVG file.
pub fn plot_points(
    sets: &[Vec<(f64, f64)>],
    path: impl AsRef<Path>,
    opts: &PointsPlot,
) -> Result<()> {
    if sets.is_empty() || sets.len() > 12 {
        return Err(Error::invalid(format!(
            "plot_points needs 1 to 12 point sets, got {}",
            sets.len()
        )));
    }
    let all = || {
        sets.iter()
            .flatten()
            .copied()
            .chain(opts.marks.iter().map(|(_, p)| *p))
    };
    if let Some(p) = all().find(|(x, y)| !(x.is_finite() && y.is_finite())) {
        return Err(Error::invalid(format!(
            "plot_points: every point must be finite, got ({}, {})",
            p.0, p.1
        )));
    }
    if all().next().is_none() {
        return Err(Error::invalid(
            "plot_points: the sets hold no point to draw",
        ));
    }
    // One square window for every panel: equal scales on both axes.
    let (x0, x1) = padded_range(all().map(|p| p.0));
    let (y0, y1) = padded_range(all().map(|p| p.1));
    let half = 0.5 * (x1 - x0).max(y1 - y0);
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let window = (cx - half, cx + half, cy - half, cy + half);
    let cols = sets.len().min(2) as u32;
    let rows = sets.len().div_ceil(2) as u32;
    save_figure(
        &PointsFigure { sets, opts, window },
        path,
        (opts.panel * cols, opts.panel * rows),
    )
}
