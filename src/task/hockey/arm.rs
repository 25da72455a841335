//! Driving a robot-carried tool (hockey stick, racket) from a joint movement,
//! and the checks and helpers both hockey tasks and tetherball share: θ and
//! context checks, uniform box contexts, the initial policy N(θ_demo, std² I).

use crate::error::{Error, Result};
use crate::math::features::Features;
use crate::math::{Matrix, Vector};
use crate::policy::linear_gaussian::LinearGaussian;
use crate::primitives::trajectory::Trajectory;
use crate::rng::Rng;
use crate::sim::physics::{Part, Shape, Tool};
use crate::sim::robot::Robot;
use nalgebra::{Isometry3, Point3, Vector3};
use rand::Rng as _;

/// A robot carrying a tool: joint paths become tool poses through forward
/// kinematics, with joint-limit clamping counted per joint.
#[derive(Clone, Debug)]
pub struct Arm {
    /// The kinematic chain.
    pub robot: Robot,
    /// Where the robot's base stands in the world.
    pub base: Isometry3<f64>,
}

/// Tool poses for a sampled joint path, and how often each joint was clamped.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmPath {
    /// Tool (flange) pose at the end of each simulation step.
    pub poses: Vec<Isometry3<f64>>,
    /// Per joint: the number of steps at which its target lay beyond the limits.
    pub clamped: Vec<usize>,
    /// The clamped joint angles (rows = steps).
    pub joints: Vec<Vec<f64>>,
    /// Per joint: the number of steps at which the commanded speed exceeded the
    /// URDF velocity limit (and was clamped to it); zeros from [`Arm::follow`].
    pub speed_limited: Vec<usize>,
    /// The largest depth (m) by which the tool would have passed below the
    /// floor before [`Arm::drive`] lifted it back onto the surface (0 if never).
    pub floor_depth: f64,
    /// The number of steps at which the tool was lifted onto the floor.
    pub floor_steps: usize,
}

impl ArmPath {
    /// An empty path of a `dof`-joint arm with room for `n` steps.
    pub fn with_capacity(n: usize, dof: usize) -> Self {
        ArmPath {
            poses: Vec::with_capacity(n),
            clamped: vec![0; dof],
            joints: Vec::with_capacity(n),
            speed_limited: vec![0; dof],
            floor_depth: 0.0,
            floor_steps: 0,
        }
    }
}

/// A surface the tool cannot pass below (the ice): points of the tool (in the
/// tool frame) that must stay at or above the height `z` of the surface.
#[derive(Clone, Debug, PartialEq)]
pub struct Floor {
    /// Tool-frame points that touch the surface first (e.g. a blade's bottom corners).
    pub points: Vec<Vector3<f64>>,
    /// The surface height in the world frame (m).
    pub z: f64,
}

/// How [`Arm::drive`] executes a joint movement on the robot.
#[derive(Clone, Debug, PartialEq)]
pub struct Drive {
    /// Control step (s): one commanded posture per step.
    pub dt: f64,
    /// Time over which the arm decelerates to rest after the movement ends
    /// (constant deceleration, shortened so that no joint passes its limit).
    pub brake_time: f64,
    /// The surface the tool rests on, if any.
    pub floor: Option<Floor>,
}

impl Arm {
    /// Sample `traj` at t = dt, 2 dt, ..., until `until` (the end posture is
    /// held past the trajectory's end), clamp into the limits, and map through
    /// the forward kinematics.
    pub fn follow(&self, traj: &Trajectory, dt: f64, until: f64) -> Result<ArmPath> {
        let dof = self.robot.dof();
        if traj.dof() != dof {
            return Err(Error::invalid(format!(
                "the movement has {} joints but the robot {} has {dof}",
                traj.dof(),
                self.robot.name()
            )));
        }
        let n = ((until / dt).ceil() as usize).max(1);
        let t0 = traj.times()[0];
        let mut out = ArmPath::with_capacity(n, dof);
        for k in 0..n {
            let mut q: Vec<f64> = traj.at(t0 + (k + 1) as f64 * dt)?.iter().copied().collect();
            for (j, (x, (lo, hi))) in q.iter_mut().zip(self.robot.limits()).enumerate() {
                if *x < *lo || *x > *hi {
                    out.clamped[j] += 1;
                    *x = x.clamp(*lo, *hi);
                }
            }
            out.poses.push(self.base * self.robot.fk_pose(&q)?);
            out.joints.push(q);
        }
        Ok(out)
    }

    /// The note and count that report clamping (empty note when nothing was clamped).
    pub fn clamp_report(&self, path: &ArmPath) -> (String, usize) {
        self.count_report(&path.clamped)
    }

    /// The note and count that report velocity limiting (empty note when no
    /// joint reached its limit).
    pub fn speed_report(&self, path: &ArmPath) -> (String, usize) {
        self.count_report(&path.speed_limited)
    }

    fn count_report(&self, counts: &[usize]) -> (String, usize) {
        let names = self.robot.joint_names();
        let parts: Vec<String> = counts
            .iter()
            .enumerate()
            .filter(|(_, &c)| c > 0)
            .map(|(j, c)| format!("{} ({c} steps)", names[j]))
            .collect();
        let worst = counts.iter().copied().max().unwrap_or(0);
        (parts.join(", "), worst)
    }
}

/// The minimum-jerk profile 10u³ − 15u⁴ + 6u⁵ on u ∈ [0, 1].
pub fn min_jerk(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
}

/// A tool whose parts are given in the world for a reference flange pose,
/// expressed in the flange frame: F⁻¹ · (world placement).
pub fn tool_from_world(flange: &Isometry3<f64>, parts: Vec<Part>, tip: Vector3<f64>) -> Tool {
    let inv = flange.inverse();
    let parts = parts
        .into_iter()
        .map(|mut p| {
            p.offset = inv * p.offset;
            if let Shape::Capsule { a, b, radius } = p.shape {
                p.shape = Shape::Capsule {
                    a: (p.offset * Point3::from(a)).coords,
                    b: (p.offset * Point3::from(b)).coords,
                    radius,
                };
                p.offset = Isometry3::identity();
            }
            p
        })
        .collect();
    Tool {
        parts,
        tip: (inv * Point3::from(tip)).coords,
    }
}

/// Check θ: its length and that every entry is finite.
pub fn check_theta(theta: &Vector, want: usize, task: &str) -> Result<()> {
    if theta.len() != want {
        return Err(Error::invalid(format!(
            "{task}: theta must have {want} entries, got {}",
            theta.len()
        )));
    }
    if let Some(i) = theta.iter().position(|x| !x.is_finite()) {
        return Err(Error::invalid(format!(
            "{task}: theta[{i}] is {}, expected a finite number",
            theta[i]
        )));
    }
    Ok(())
}

/// A path matrix with rows [t, columns...].
pub fn path_matrix<const N: usize>(times: &[f64], rows: impl Iterator<Item = [f64; N]>) -> Matrix {
    let rows: Vec<[f64; N]> = rows.collect();
    Matrix::from_fn(rows.len(), N + 1, |i, j| {
        if j == 0 {
            times[i]
        } else {
            rows[i][j - 1]
        }
    })
}

/// A uniform draw from a box.
pub fn uniform_box(support: &[(f64, f64)], rng: &mut Rng) -> Vector {
    Vector::from_iterator(
        support.len(),
        support
            .iter()
            .map(|(lo, hi)| lo + (hi - lo) * rng.random::<f64>()),
    )
}

/// Check a context against a box support.
pub fn check_context(s: &Vector, support: &[(f64, f64)], names: &[&str], task: &str) -> Result<()> {
    if s.len() != support.len() {
        return Err(Error::invalid(format!(
            "{task}: the context must have {} entries ({}), got {}",
            support.len(),
            names.join(", "),
            s.len()
        )));
    }
    for (i, ((lo, hi), x)) in support.iter().zip(s.iter()).enumerate() {
        if !(x.is_finite() && *x >= lo - 1e-12 && *x <= hi + 1e-12) {
            return Err(Error::invalid(format!(
                "{task}: context entry {} = {x} lies outside its support [{lo}, {hi}]",
                names[i]
            )));
        }
    }
    Ok(())
}

/// N(mean, diag(std²)) with A = 0; `std` has one entry (for all) or one per θ entry.
pub fn initial_policy(
    mean: Vector,
    std: &[f64],
    context_dim: usize,
    features: Features,
) -> Result<LinearGaussian> {
    let n = mean.len();
    let sd: Vec<f64> = match std.len() {
        1 => vec![std[0]; n],
        m if m == n => std.to_vec(),
        m => {
            return Err(Error::invalid(format!(
                "initial_policy: std must be one number or {n} numbers (one per θ entry), got {m}"
            )))
        }
    };
    if let Some(x) = sd.iter().find(|x| !(x.is_finite() && **x > 0.0)) {
        return Err(Error::invalid(format!(
            "initial_policy: std must be positive and finite, got {x}"
        )));
    }
    let cov = Matrix::from_diagonal(&Vector::from_iterator(n, sd.iter().map(|x| x * x)));
    LinearGaussian::from_mean(mean, cov, context_dim, features)
}
