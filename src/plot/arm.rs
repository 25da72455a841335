//! Arm postures: a top view (x–y plane of the base frame) of a robot's
//! postures along movements, drawn every few steps as faint link polylines,
//! with the end-effector path on top and optional marked points (via-points,
//! targets).

use super::{axis_label, draw_err, palette, save_figure, Figure};
use crate::error::{Error, Result};
use crate::primitives::trajectory::Trajectory;
use crate::sim::robot::Robot;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Options of [`plot_arm`].
#[derive(Clone, Debug)]
pub struct ArmPlot {
    /// Draw a posture every this many steps (`None`: about 10 per movement).
    pub every: Option<usize>,
    /// Points to mark with a cross (x, y).
    pub points: Vec<[f64; 2]>,
    /// Title above the plot.
    pub title: String,
    /// Size in pixels.
    pub size: (u32, u32),
}

impl Default for ArmPlot {
    fn default() -> Self {
        ArmPlot {
            every: None,
            points: Vec::new(),
            title: "Arm postures".into(),
            size: (800, 800),
        }
    }
}

struct ArmFigure<'a> {
    /// Per trajectory: postures to draw, and the end-effector path.
    postures: Vec<Vec<Vec<(f64, f64)>>>,
    paths: Vec<Vec<(f64, f64)>>,
    opts: &'a ArmPlot,
}

impl Figure for ArmFigure<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), String> {
        // Equal scales on both axes: a square box around everything.
        let all = self
            .postures
            .iter()
            .flatten()
            .flatten()
            .chain(self.paths.iter().flatten())
            .copied()
            .chain(self.opts.points.iter().map(|p| (p[0], p[1])));
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for (x, y) in all.filter(|(x, y)| x.is_finite() && y.is_finite()) {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        if !x0.is_finite() {
            (x0, x1, y0, y1) = (-1.0, 1.0, -1.0, 1.0);
        }
        let half = 0.55 * (x1 - x0).max(y1 - y0).max(1e-3);
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        let mut chart = ChartBuilder::on(root)
            .caption(&self.opts.title, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(35)
            .y_label_area_size(50)
            .build_cartesian_2d((cx - half)..(cx + half), (cy - half)..(cy + half))
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .x_label_formatter(&axis_label(2.0 * half))
            .y_label_formatter(&axis_label(2.0 * half))
            .x_desc("x [m]")
            .y_desc("y [m]")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(draw_err)?;
        for (i, ps) in self.postures.iter().enumerate() {
            let col = palette(i);
            for p in ps {
                chart
                    .draw_series(LineSeries::new(p.clone(), col.mix(0.35).stroke_width(2)))
                    .map_err(draw_err)?;
                chart
                    .draw_series(p.iter().map(|&q| Circle::new(q, 2, col.mix(0.5).filled())))
                    .map_err(draw_err)?;
            }
        }
        for (i, path) in self.paths.iter().enumerate() {
            chart
                .draw_series(LineSeries::new(path.clone(), palette(i).stroke_width(3)))
                .map_err(draw_err)?;
        }
        chart
            .draw_series(std::iter::once(Circle::new((0.0, 0.0), 6, BLACK.filled())))
            .map_err(draw_err)?;
        chart
            .draw_series(
                self.opts
                    .points
                    .iter()
                    .map(|p| Cross::new((p[0], p[1]), 9, RED.stroke_width(3))),
            )
            .map_err(draw_err)?;
        Ok(())
    }
}

/// Draw a robot's postures along trajectories (joint space, one column per
/// joint) as a top view into a PNG or SVG file.
pub fn plot_arm(
    robot: &Robot,
    trajs: &[Trajectory],
    path: impl AsRef<Path>,
    opts: &ArmPlot,
) -> Result<()> {
    if trajs.is_empty() {
        return Err(Error::invalid(
            "plot_arm needs at least one trajectory, got 0",
        ));
    }
    if opts.every == Some(0) {
        return Err(Error::invalid(
            "plot_arm: `every` must be at least 1, got 0",
        ));
    }
    let mut postures = Vec::new();
    let mut paths = Vec::new();
    for (k, t) in trajs.iter().enumerate() {
        if t.dof() != robot.dof() {
            return Err(Error::invalid(format!(
                "plot_arm: trajectory {k} has {} degrees of freedom, but the robot has {} joints",
                t.dof(),
                robot.dof()
            )));
        }
        let every = opts.every.unwrap_or_else(|| (t.len() / 10).max(1));
        let mut ps = Vec::new();
        let mut path = Vec::with_capacity(t.len());
        for i in 0..t.len() {
            let q: Vec<f64> = t.positions().row(i).iter().copied().collect();
            let pts = robot.link_positions(&q)?;
            let tip = pts[pts.len() - 1];
            path.push((tip.x, tip.y));
            if i % every == 0 || i + 1 == t.len() {
                ps.push(pts.iter().map(|p| (p.x, p.y)).collect());
            }
        }
        postures.push(ps);
        paths.push(path);
    }
    save_figure(
        &ArmFigure {
            postures,
            paths,
            opts,
        },
        path,
        opts.size,
    )
}
