//! Learning-curve plots: mean ± std bands of several curves in distinct
//! colours, with a legend, on a linear or logarithmic interaction axis.

use super::{draw_err, padded_range, palette, save_figure, Figure};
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
        macro_rules! series {
            ($ctx:expr) => {{
                let mut ctx = $ctx;
                ctx.configure_mesh()
                    .x_desc(&self.opts.xlabel)
                    .y_desc(&self.opts.ylabel)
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
                    .position(SeriesLabelPosition::LowerRight)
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
            series!(chart
                .build_cartesian_2d((x0..x1).log_scale(), y0..y1)
                .map_err(draw_err)?);
        } else {
            series!(chart.build_cartesian_2d(x0..x1, y0..y1).map_err(draw_err)?);
        }
        Ok(())
    }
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
