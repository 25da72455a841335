//! Robot hockey (tasks.md): the KUKA LWR strikes a control puck with a hockey
//! stick towards a target puck.
//!
//! - [`HockeyTarget`] — target shooting (GPREPS, Kupcsik et al.): context
//!   s = [b_x, b_y, d*], θ = the striking DMP's joint goals g, final joint
//!   velocities ġ and temporal scaling τ (15 values); reward
//!   R = −min_t ‖x_t − b‖ − |d_T − d*|.
//! - [`HockeySequential`] — three strikes per episode (Daniel et al. 2013): per
//!   step context = the target puck's 2-D position, per-step θ = the DMP's joint
//!   goals; step reward −min_t ‖x_t − y_t‖ (control to target puck), final
//!   reward = the zone (1, 2, 3) the target puck ends in, 0 outside. Its plain
//!   [`Task`] face is the episodic view with the three θ stacked.
//!
//! The demonstration is built here: a joint-space strike that swings joint a1
//! (the vertical base axis) through a minimum-jerk arc, the other joints held
//! at a reference posture. The stick is a rigid body fixed to the flange that
//! reaches the field; its blade meets the control puck at the arc's fastest
//! point, and the arc's centre φ₀ is solved so that the puck leaves towards the
//! mean target. A final-velocity DMP imitates this strike.
//!
//! Joint targets beyond the URDF limits are **clamped** at every step and
//! reported: term `clamped_steps` and note `clamped` list the joints affected.

mod arm;
mod drive;
pub mod model;
mod sequential;

pub use arm::{check_theta, initial_policy, min_jerk, tool_from_world, Arm, ArmPath, Drive, Floor};
pub use sequential::{Game, HockeySequential, STRIKES};

use super::{Outcome, StagePredictor, StageSpec, Task, TaskModel};
use crate::error::{Error, Result};
use crate::math::features::Features;
use crate::math::{Matrix, Vector};
use crate::policy::linear_gaussian::LinearGaussian;
use crate::primitives::dmp::{Dmp, DmpKind, DmpOptions, DmpParam, RolloutSpec};
use crate::primitives::trajectory::Trajectory;
use crate::rng::Rng;
use crate::sim::hockey::{simulate_strike, HockeyRun, HockeyScene, Stick};
use crate::sim::physics::{Part, Shape};
use crate::sim::robot::Robot;
use arm::{check_context, path_matrix, uniform_box};
use nalgebra::{Isometry3, UnitQuaternion, Vector2, Vector3};
use std::sync::Arc;

// ------------------------------------------------------------- the rig ----

/// Options of the hockey tasks (scene and demonstration), with defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct HockeyOptions {
    /// The physics scene (friction, masses, time step, ...).
    pub scene: HockeyScene,
    /// Duration T of the demonstrated strike (s).
    pub strike_duration: f64,
    /// Restitution of the stick's blade.
    pub stick_restitution: f64,
    /// DMP basis functions per joint.
    pub basis: usize,
    /// Inner radii (m, from the robot base) of zones 1, 2, 3 (sequential game).
    pub zones: [f64; 3],
    /// Radial depth of each zone (m).
    pub zone_depth: f64,
    /// Angular sector of the zones about the base, (from, to) in radians.
    pub zone_sector: (f64, f64),
    /// Time (s) over which the arm decelerates to rest after the strike's
    /// movement ends moving (shortened to stay within the joint limits).
    pub brake_time: f64,
}

impl Default for HockeyOptions {
    fn default() -> Self {
        HockeyOptions {
            scene: HockeyScene::default(),
            strike_duration: 1.0,
            stick_restitution: 0.6,
            basis: 10,
            zones: GAME_ZONES,
            zone_depth: GAME_ZONE_DEPTH,
            zone_sector: (0.0, 0.9),
            brake_time: 0.3,
        }
    }
}

/// Mass of the sequential game's target puck (kg): twice the control puck's.
///
/// Why heavier: a central hit of the control puck (speed u, mass m_c) sends the
/// target puck (mass m_t = q m_c) off at (1+e)/(1+q) u, handing it the share
/// ((1+e)/(1+q))² of the control puck's remaining sliding range. With equal
/// pucks (q = 1, e = 0.6) that share is 64 %: the first strike already closes
/// most of the gap to the control puck's own range, and later strikes add
/// little (measured by a cross-entropy search over the strike's joint goals:
/// 12.5 m with one strike, 13.9 m with three, 12 m from the robot). With
/// q = 2 the share is 28 %, so each strike carries the puck a similar step
/// further (measured: 6.57 m at most with one strike, 9.2–9.8 m with three).
pub const GAME_TARGET_MASS: f64 = 0.34;

/// Inner radii of the game's zones 1, 2, 3 (m from the robot base), placed from
/// the reachable single-strike distance: with [`GAME_TARGET_MASS`] one strike
/// carries the target puck at most 6.57 m from the base (the largest of 4
/// cross-entropy searches of 600 strikes each from the start box, whose
/// launches stayed at or below 4.25 m/s within the joint velocity limits), so zone 2
/// ([5.5, 7.5) m) needs a near-full single strike and zone 3 ([8, 10) m) needs
/// more than one. Three greedy strikes reached 9.24, 9.79 and 9.82 m.
pub const GAME_ZONES: [f64; 3] = [3.0, 5.5, 8.0];

/// Radial depth of each game zone (m).
pub const GAME_ZONE_DEPTH: f64 = 2.0;

impl HockeyOptions {
    /// The sequential game's defaults: the scene of target shooting with the
    /// heavier target puck of [`GAME_TARGET_MASS`] (the zones are the same in
    /// both; only the game uses them).
    pub fn sequential() -> Self {
        let mut o = HockeyOptions::default();
        o.scene.target_mass = GAME_TARGET_MASS;
        o
    }

    /// Check the options.
    pub fn validate(&self) -> Result<()> {
        self.scene.validate()?;
        if !(self.strike_duration.is_finite() && (0.2..=5.0).contains(&self.strike_duration)) {
            return Err(Error::invalid(format!(
                "hockey option `strike_duration` must lie in [0.2, 5] s, got {}",
                self.strike_duration
            )));
        }
        if !(0.0..=1.0).contains(&self.stick_restitution) {
            return Err(Error::invalid(format!(
                "hockey option `stick_restitution` must lie in [0, 1], got {}",
                self.stick_restitution
            )));
        }
        if !(self.brake_time.is_finite() && (0.0..=5.0).contains(&self.brake_time)) {
            return Err(Error::invalid(format!(
                "hockey option `brake_time` must lie in [0, 5] s, got {}",
                self.brake_time
            )));
        }
        if self.basis < 2 || self.basis > 100 {
            return Err(Error::invalid(format!(
                "hockey option `basis` must lie in [2, 100], got {}",
                self.basis
            )));
        }
        let z = self.zones;
        if !(z[0] > 0.0 && z[0] < z[1] && z[1] < z[2] && z.iter().all(|x| x.is_finite())) {
            return Err(Error::invalid(format!(
                "hockey option `zones` must be three increasing positive radii, got {z:?}"
            )));
        }
        if !(self.zone_depth > 0.0
            && self.zone_depth <= z[1] - z[0] + 1e-9
            && self.zone_depth <= z[2] - z[1] + 1e-9)
        {
            return Err(Error::invalid(format!(
                "hockey option `zone_depth` must be positive and no larger than the gap between zones, got {}",
                self.zone_depth
            )));
        }
        Ok(())
    }

    /// The zone (1, 2, 3) containing `p`, or 0.
    pub fn zone_of(&self, p: &Vector2<f64>) -> usize {
        let r = p.norm();
        let a = p.y.atan2(p.x);
        if a < self.zone_sector.0 || a > self.zone_sector.1 {
            return 0;
        }
        (0..3)
            .rev()
            .find(|&k| r >= self.zones[k] && r < self.zones[k] + self.zone_depth)
            .map(|k| k + 1)
            .unwrap_or(0)
    }
}

/// The context support of target shooting: b_x, b_y, d*.
pub const TARGET_SUPPORT: [(f64, f64); 3] = [(1.5, 2.5), (0.5, 1.0), (0.0, 1.0)];

/// Where the sequential game's target puck starts: uniform over this box.
pub const SEQUENTIAL_START: [(f64, f64); 2] = [(1.5, 2.0), (0.5, 1.0)];

/// The KUKA with its stick, the control puck's start and the demonstrated strike.
#[derive(Clone, Debug)]
pub struct HockeyRig {
    opts: HockeyOptions,
    arm: Arm,
    stick: Stick,
    control_start: Vector2<f64>,
    demo: Dmp,
    /// The blade's radius about the base axis.
    blade_radius: f64,
    /// The blade's bottom corners (tool frame): they ride on the ice.
    floor: Floor,
}

/// One strike's simulation and its arm path.
#[derive(Clone, Debug)]
pub struct Strike {
    /// The pucks' and the stick's paths.
    pub run: HockeyRun,
    /// The arm's path (tool poses, clamping).
    pub arm: ArmPath,
}

/// Reference posture of the LWR: the arm leans forward (+x) and the flange
/// points down-forward, about 0.7 m out and 0.5 m up.
const Q_REF: [f64; 7] = [0.0, -0.8, 0.0, 0.9, 0.0, -0.9, 0.0];

/// Half thickness of the blade along the sweep (m).
const BLADE_HALF: f64 = 0.01;

impl HockeyRig {
    /// Build the rig: robot, stick, the demonstrated strike aimed at `aim`
    /// (the mean target position) and its DMP.
    pub fn new(opts: HockeyOptions, aim: Vector2<f64>) -> Result<Self> {
        opts.validate()?;
        let robot = Robot::builtin("kuka_lwr4")?;
        let flange = robot.fk_pose(&Q_REF)?;
        let f = flange.translation.vector;
        let scene = &opts.scene;
        // The blade: on the field straight out from the flange, thin along the
        // sweep direction (+y at yaw 0), just above the ice.
        let blade_radius = Vector2::new(f.x, f.y).norm() + 0.1;
        // 8 cm tall, like a real blade: a few cm of vertical error still hits the puck.
        let blade_h = 0.04;
        let blade_c = Vector3::new(blade_radius, 0.0, blade_h + 0.002);
        let parts = vec![
            Part::new(Shape::Cuboid {
                half: Vector3::new(0.08, BLADE_HALF, blade_h),
            })
            .at(Isometry3::translation(blade_c.x, blade_c.y, blade_c.z))
            .friction(0.1)
            .restitution(opts.stick_restitution),
            Part::new(Shape::Capsule {
                a: f,
                b: blade_c + Vector3::new(0.0, 0.0, blade_h + 0.03),
                radius: 0.012,
            })
            .friction(0.1)
            .restitution(opts.stick_restitution),
        ];
        let stick = tool_from_world(&flange, parts, blade_c);
        // The blade's four bottom corners, in the tool frame: the points that
        // meet the ice first (the shaft ends above the blade).
        let inv = flange.inverse();
        let floor = Floor {
            points: [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)]
                .iter()
                .map(|(a, b)| {
                    let c = blade_c + Vector3::new(a * 0.08, b * BLADE_HALF, -blade_h);
                    (inv * nalgebra::Point3::from(c)).coords
                })
                .collect(),
            z: 0.0,
        };
        let arm = Arm {
            robot,
            base: Isometry3::identity(),
        };
        // Solve the arc's centre φ₀: the puck sits just ahead of the blade at φ₀,
        // and leaves along the blade's normal at first contact.
        let ahead = scene.puck_radius + BLADE_HALF + 0.002;
        let puck_at = |phi0: f64| {
            let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), phi0);
            let c = r * Vector3::new(blade_radius, ahead, 0.0);
            Vector2::new(c.x, c.y)
        };
        let leaves = |phi0: f64| {
            let c = puck_at(phi0);
            let psi = c.y.atan2(c.x) - ((scene.puck_radius + BLADE_HALF) / c.norm()).asin();
            Vector2::new(-psi.sin(), psi.cos())
        };
        let mut best = (f64::NEG_INFINITY, 0.0);
        for i in 0..=3000 {
            let phi0 = -1.5 + i as f64 * 0.001;
            let to = aim - puck_at(phi0);
            let score = leaves(phi0).dot(&to) / to.norm().max(1e-9);
            if score > best.0 {
                best = (score, phi0);
            }
        }
        let phi0 = best.1;
        let control_start = puck_at(phi0);
        // Amplitude A of the arc: the puck must slide past the target by ~0.6 m.
        // The puck leaves at ≈ (1 + e) times the blade's peak speed
        // r·2A·1.875/T (the minimum-jerk peak), and slides v²/(2 μ g).
        let e = 0.5 * (opts.stick_restitution + scene.restitution);
        let slide = (aim - control_start).norm() + 0.6;
        let v_puck = (2.0 * scene.friction * scene.gravity * slide).sqrt();
        let omega = v_puck / (1.0 + e) / blade_radius;
        let amp = (omega * opts.strike_duration / (2.0 * 1.875)).clamp(0.1, 1.2);
        let demo = Self::demo(&arm, phi0, amp, opts.strike_duration, opts.basis)?;
        Ok(HockeyRig {
            opts,
            arm,
            stick,
            control_start,
            demo,
            blade_radius,
            floor,
        })
    }

    /// The demonstrated strike: a1 sweeps φ₀ − A → φ₀ + A (minimum jerk), the
    /// other joints hold the reference posture; imitated by a final-velocity DMP.
    fn demo(arm: &Arm, phi0: f64, amp: f64, duration: f64, basis: usize) -> Result<Dmp> {
        let n = (duration / 0.01).round() as usize;
        let times: Vec<f64> = (0..=n).map(|k| k as f64 * duration / n as f64).collect();
        let q = Matrix::from_fn(n + 1, arm.robot.dof(), |k, j| {
            if j == 0 {
                phi0 + amp * (2.0 * min_jerk(times[k] / duration) - 1.0)
            } else {
                Q_REF[j]
            }
        });
        let traj = Trajectory::new(times, q)?;
        Dmp::fit(
            &traj,
            &DmpOptions {
                basis,
                kind: DmpKind::FinalVelocity,
                ..Default::default()
            },
        )
    }

    /// The options the rig was built with.
    pub fn options(&self) -> &HockeyOptions {
        &self.opts
    }

    /// The demonstrated strike's DMP.
    pub fn demo_dmp(&self) -> &Dmp {
        &self.demo
    }

    /// Where the control puck starts (it returns there before each strike).
    pub fn control_start(&self) -> Vector2<f64> {
        self.control_start
    }

    /// The blade's distance from the base axis.
    pub fn blade_radius(&self) -> f64 {
        self.blade_radius
    }

    /// The height above the ice of the blade's lowest corner for a tool
    /// (flange) pose: negative if the blade would be inside the ice.
    pub fn blade_clearance(&self, pose: &Isometry3<f64>) -> f64 {
        self.floor
            .points
            .iter()
            .map(|p| (pose * nalgebra::Point3::from(*p)).z - self.floor.z)
            .fold(f64::INFINITY, f64::min)
    }

    /// The robot arm carrying the stick.
    pub fn arm(&self) -> &Arm {
        &self.arm
    }

    /// The height above the ice of the blade's lowest corner when the
    /// demonstration meets the puck (the arc's centre, half-way through the
    /// movement), for the movement `theta` selects (no limits, no ice).
    /// θ's entry names for the parameters `select` of the strike DMP: the
    /// movement's own names (its layout of θ), with each DOF index replaced
    /// by the arm's joint name (`goal[2]` → `goal[a3]`).
    pub(crate) fn param_names(&self, select: &[DmpParam]) -> Vec<String> {
        let joints = self.arm.robot.joint_names();
        self.demo
            .param_names(select)
            .into_iter()
            .map(|n| match n.split_once('[') {
                Some((head, rest)) => {
                    let (index, tail) = rest.split_once(']').unwrap_or((rest, ""));
                    match index.parse::<usize>().ok().and_then(|d| joints.get(d)) {
                        Some(joint) => format!("{head}[{joint}]{tail}"),
                        None => n.clone(),
                    }
                }
                None => n,
            })
            .collect()
    }

    fn blade_height(&self, theta: &Vector, select: &[DmpParam]) -> Result<f64> {
        let dmp = self.demo.with_params(theta, select)?;
        let t = 0.5 * dmp.duration();
        let dt = self.opts.scene.dt;
        let traj = dmp.rollout(&RolloutSpec {
            dt: Some(dt),
            duration: Some(t),
            ..Default::default()
        })?;
        let q: Vec<f64> = traj.at(t)?.iter().copied().collect();
        let f = self.arm.robot.fk_pose(&q)?;
        Ok(self
            .floor
            .points
            .iter()
            .map(|p| (f * nalgebra::Point3::from(*p)).z)
            .fold(f64::INFINITY, f64::min))
    }

    /// The initial policy N(θ_demo, Σ) whose exploration keeps the blade at the
    /// puck's height. An isotropic σ² I would lift the blade over the puck: a
    /// few joints (the pitch joints a2, a4, a6 and, through the timing, τ) move
    /// it vertically by centimetres per 0.05 rad. So Σ keeps σ² in every
    /// direction of θ except g = ∂h/∂θ, the gradient of the blade's height h
    /// at the moment of impact, along which the height's standard deviation
    /// is σ_h = puck height / 4 (a 2σ lift leaves half the puck's height to
    /// strike): Σ = σ² (I − n nᵀ) + (σ_h / ‖g‖)² n nᵀ, n = g / ‖g‖, when
    /// σ ‖g‖ > σ_h (otherwise σ² I). Per-entry standard deviations (one per θ
    /// entry) give the diagonal N(θ_demo, diag(std²)) unchanged.
    pub(crate) fn exploration(
        &self,
        mean: Vector,
        select: &[DmpParam],
        std: &[f64],
        context_dim: usize,
    ) -> Result<LinearGaussian> {
        if std.len() != 1 {
            return initial_policy(mean, std, context_dim, Features::Linear);
        }
        let sigma = std[0];
        if !(sigma.is_finite() && sigma > 0.0) {
            return Err(Error::invalid(format!(
                "initial_policy: std must be positive and finite, got {sigma}"
            )));
        }
        let n = mean.len();
        // Central differences of h; ε small against σ, large against round-off.
        let eps = 1e-4;
        let mut g = Vector::zeros(n);
        for i in 0..n {
            let (mut up, mut down) = (mean.clone(), mean.clone());
            up[i] += eps;
            down[i] -= eps;
            g[i] =
                (self.blade_height(&up, select)? - self.blade_height(&down, select)?) / (2.0 * eps);
        }
        let sigma_h = 0.25 * self.opts.scene.puck_height;
        let gn = g.norm();
        let mut cov = Matrix::identity(n, n) * (sigma * sigma);
        if sigma * gn > sigma_h {
            let u = &g / gn;
            let along = (sigma_h / gn).powi(2);
            cov += &u * u.transpose() * (along - sigma * sigma);
        }
        LinearGaussian::from_mean(mean, cov, context_dim, Features::Linear)
    }

    /// Roll out `dmp` at the physics step while the stick moves (dt /
    /// `stick_substeps`), execute it on the arm ([`Arm::drive`]: velocity and
    /// position limits, braking after the movement, the blade riding on the
    /// ice) and simulate the pucks.
    pub fn strike(&self, dmp: &Dmp, target: Option<&Vector2<f64>>) -> Result<Strike> {
        self.execute(&self.command(dmp)?, target)
    }

    /// The step at which the arm is commanded: the physics step while the
    /// stick moves, dt / `stick_substeps`.
    fn stick_step(&self) -> f64 {
        self.opts.scene.dt / self.opts.scene.stick_substeps as f64
    }

    /// The joint trajectory the arm is commanded for `dmp`: its rollout at
    /// the stick's step, cut at the scene's time limit.
    pub(crate) fn command(&self, dmp: &Dmp) -> Result<Trajectory> {
        let duration = dmp.duration().min(self.opts.scene.max_time);
        dmp.rollout(&RolloutSpec {
            dt: Some(self.stick_step()),
            duration: Some(duration),
            ..Default::default()
        })
    }

    /// `traj` as a command: on the stick's time grid from its first time
    /// (positions, and velocities if it has them, interpolated linearly; a
    /// trajectory already on that grid is taken as it is), cut at the
    /// scene's time limit.
    pub(crate) fn command_from(&self, traj: &Trajectory) -> Result<Trajectory> {
        let dof = self.arm.robot.dof();
        if traj.dof() != dof {
            return Err(Error::invalid(format!(
                "hockey: a strike's joint trajectory needs {dof} joints (the {}), got {}",
                self.arm.robot.name(),
                traj.dof()
            )));
        }
        if traj.len() < 2 {
            return Err(Error::invalid(
                "hockey: a strike's joint trajectory needs at least two samples",
            ));
        }
        let h = self.stick_step();
        let ts = traj.times();
        let t0 = ts[0];
        let duration = traj.duration().min(self.opts.scene.max_time);
        let n = (duration / h + 1e-9).floor() as usize;
        let on_grid = n + 1 == ts.len()
            && ts
                .iter()
                .enumerate()
                .all(|(k, t)| (t - t0 - k as f64 * h).abs() <= 1e-9 * h.max(t.abs()));
        if on_grid {
            return Ok(traj.from_zero());
        }
        let times: Vec<f64> = (0..=n).map(|k| k as f64 * h).collect();
        let lerp = |m: &Matrix, t: f64| -> Vec<f64> {
            let i = ts.partition_point(|&x| x <= t).clamp(1, ts.len() - 1);
            let a = ((t - ts[i - 1]) / (ts[i] - ts[i - 1])).clamp(0.0, 1.0);
            (0..dof)
                .map(|j| m[(i - 1, j)] * (1.0 - a) + m[(i, j)] * a)
                .collect()
        };
        let grid = |m: &Matrix| {
            let rows: Vec<Vec<f64>> = times.iter().map(|t| lerp(m, t0 + t)).collect();
            Matrix::from_fn(times.len(), dof, |k, j| rows[k][j])
        };
        let positions = grid(traj.positions());
        let velocities = traj.given_velocities().map(grid);
        Trajectory::with_velocities(times, positions, velocities)
    }

    /// Execute a command (on the stick's grid) on the arm ([`Arm::drive`])
    /// and simulate the pucks.
    pub(crate) fn execute(
        &self,
        traj: &Trajectory,
        target: Option<&Vector2<f64>>,
    ) -> Result<Strike> {
        let scene = &self.opts.scene;
        let sub = scene.stick_substeps;
        let h = self.stick_step();
        let arm = self.arm.drive(
            traj,
            &Drive {
                dt: h,
                brake_time: self.opts.brake_time,
                floor: Some(self.floor.clone()),
            },
        )?;
        let run = simulate_strike(
            scene,
            &self.control_start,
            target,
            Some((&self.stick, &arm.poses)),
            sub,
            &Vector2::zeros(),
        )?;
        Ok(Strike { run, arm })
    }

    /// Paths and notes common to both tasks' outcomes.
    fn describe(&self, strike: &Strike, suffix: &str, out: &mut Outcome) {
        let r = &strike.run;
        out.paths.push((
            format!("control_puck{suffix}"),
            path_matrix(&r.times, r.control.iter().map(|p| [p.x, p.y])),
        ));
        if !r.target.is_empty() {
            out.paths.push((
                format!("target_puck{suffix}"),
                path_matrix(&r.times, r.target.iter().map(|p| [p.x, p.y])),
            ));
        }
        out.paths.push((
            format!("stick{suffix}"),
            path_matrix(&r.times, r.stick.iter().map(|p| [p.x, p.y, p.z])),
        ));
        // The arm's postures once per time step (top view: base, each joint,
        // the flange, and the blade), rows [t, x₀, y₀, x₁, y₁, ...].
        let sub = self.opts.scene.stick_substeps;
        let dt = self.opts.scene.dt;
        let rows: Vec<(f64, Vec<f64>)> = strike
            .arm
            .joints
            .iter()
            .enumerate()
            .filter(|(i, _)| (i + 1) % sub == 0)
            .filter_map(|(i, q)| {
                let mut pts = self.arm.robot.link_positions(q).ok()?;
                let f = self.arm.robot.fk_pose(q).ok()?;
                pts.push((f * nalgebra::Point3::from(self.stick.tip)).coords);
                let xy: Vec<f64> = pts.iter().flat_map(|p| [p.x, p.y]).collect();
                Some(((i + 1) as f64 / sub as f64 * dt, xy))
            })
            .collect();
        if let Some((_, first)) = rows.first() {
            let w = first.len();
            let m = Matrix::from_fn(rows.len(), w + 1, |i, j| {
                if j == 0 {
                    rows[i].0
                } else {
                    rows[i].1[j - 1]
                }
            });
            out.paths.push((format!("arm{suffix}"), m));
        }
        let (note, worst) = self.arm.clamp_report(&strike.arm);
        out.terms
            .push((format!("clamped_steps{suffix}"), worst as f64));
        if !note.is_empty() {
            out.notes.push((format!("clamped{suffix}"), note));
        }
        let (note, worst) = self.arm.speed_report(&strike.arm);
        out.terms
            .push((format!("speed_limited_steps{suffix}"), worst as f64));
        if !note.is_empty() {
            out.notes.push((format!("speed_limited{suffix}"), note));
        }
        // How far the commanded blade would have gone into the ice, and for how
        // many physics steps the ice held it up.
        out.terms
            .push((format!("ice_depth{suffix}"), strike.arm.floor_depth));
        out.terms
            .push((format!("ice_steps{suffix}"), strike.arm.floor_steps as f64));
        out.notes.push((
            format!("stick_hit{suffix}"),
            if r.stick_hit.is_some() { "yes" } else { "no" }.into(),
        ));
    }
}

// -------------------------------------------------------- target shooting ----

/// The θ layout of target shooting.
const TARGET_SELECT: [DmpParam; 3] = [DmpParam::Goal, DmpParam::GoalVel, DmpParam::Tau];

/// Robot hockey, target shooting (cheap to clone: the rig is shared).
#[derive(Clone, Debug)]
pub struct HockeyTarget {
    rig: Arc<HockeyRig>,
}

impl HockeyTarget {
    /// The task with the given options; the demonstration aims at the mean context.
    pub fn new(opts: HockeyOptions) -> Result<Self> {
        let aim = Vector2::new(
            0.5 * (TARGET_SUPPORT[0].0 + TARGET_SUPPORT[0].1),
            0.5 * (TARGET_SUPPORT[1].0 + TARGET_SUPPORT[1].1),
        );
        Ok(HockeyTarget {
            rig: Arc::new(HockeyRig::new(opts, aim)?),
        })
    }

    /// The rig (robot, stick, demonstration).
    pub fn rig(&self) -> &HockeyRig {
        &self.rig
    }

    /// θ of the demonstration (the initial policy's mean).
    pub fn demo_theta(&self) -> Vector {
        self.rig.demo.params(&TARGET_SELECT)
    }

    /// The initial policy N(θ_demo, Σ) with linear context features (A = 0):
    /// with one `std`, σ² in every direction but the one that lifts the blade
    /// (see [`HockeyRig::exploration`]); with one std per θ entry, diag(std²).
    pub fn initial_policy(&self, std: &[f64]) -> Result<LinearGaussian> {
        self.rig
            .exploration(self.demo_theta(), &TARGET_SELECT, std, 3)
    }

    /// The mean context [2.0, 0.75, 0.5].
    pub fn mean_context(&self) -> Vector {
        Vector::from_iterator(3, TARGET_SUPPORT.iter().map(|(lo, hi)| 0.5 * (lo + hi)))
    }

    /// Strikes as joint trajectories, for learning ProMPs from: for each θ
    /// the joint path the striking DMP commands (at the stick's step, from
    /// t = 0), which [`Self::rollout_trajectory`] executes exactly as
    /// [`Task::rollout`] executes θ.
    pub fn demonstrate(&self, thetas: &[Vector]) -> Result<Vec<Trajectory>> {
        thetas
            .iter()
            .enumerate()
            .map(|(i, th)| {
                check_theta(
                    th,
                    self.param_dim(),
                    &format!("hockey_target.demonstrate: θ {i}"),
                )?;
                self.rig
                    .command(&self.rig.demo.with_params(th, &TARGET_SELECT)?)
            })
            .collect()
    }

    /// Execute a joint trajectory (a ProMP's sample, a controller's rollout)
    /// in place of a DMP strike in context `s`: resampled onto the stick's
    /// step, then driven as a strike is (velocity and position limits clamped
    /// and reported, braking, the blade on the ice). The outcome is
    /// [`Task::rollout`]'s (reward, terms, paths, notes), without stage
    /// records: their first input would be a θ, and a trajectory has none.
    pub fn rollout_trajectory(&self, s: &Vector, traj: &Trajectory) -> Result<Outcome> {
        check_context(s, &TARGET_SUPPORT, &["b_x", "b_y", "d*"], "hockey_target")?;
        let command = self.rig.command_from(traj)?;
        let b = Vector2::new(s[0], s[1]);
        let strike = self.rig.execute(&command, Some(&b))?;
        let mut sim = model::Simulated::new(&self.rig, &strike.run, b);
        let ch = model::chain(&self.rig, b, &Vector::zeros(0), &mut |i, x| {
            sim.answer(i, x)
        })?;
        let mut out = self.outcome_of(s, ch);
        out.stages.clear();
        self.rig.describe(&strike, "", &mut out);
        Ok(out)
    }
}

impl HockeyTarget {
    /// The outcome's reward and terms from the chain's quantities.
    fn outcome_of(&self, s: &Vector, ch: model::Chained) -> Outcome {
        let err = (ch.target_displacement - s[2]).abs();
        Outcome {
            reward: -ch.min_distance - err,
            terms: vec![
                ("min_distance".into(), ch.min_distance),
                ("displacement_error".into(), err),
                ("target_displacement".into(), ch.target_displacement),
            ],
            stages: ch.stages,
            ..Default::default()
        }
    }
}

impl TaskModel for HockeyTarget {
    fn stages(&self) -> Vec<StageSpec> {
        model::stages(self.param_names())
    }
    fn predict_outcome(
        &self,
        s: &Vector,
        theta: &Vector,
        predict: &mut StagePredictor<'_>,
    ) -> Result<Outcome> {
        check_context(s, &TARGET_SUPPORT, &["b_x", "b_y", "d*"], "hockey_target")?;
        check_theta(theta, self.param_dim(), "hockey_target")?;
        let b = Vector2::new(s[0], s[1]);
        let ch = model::chain(&self.rig, b, theta, predict)?;
        Ok(self.outcome_of(s, ch))
    }
}

impl Task for HockeyTarget {
    fn model(&self) -> Option<&dyn TaskModel> {
        Some(self)
    }
    fn name(&self) -> String {
        "hockey_target".into()
    }
    fn context_dim(&self) -> usize {
        3
    }
    fn param_dim(&self) -> usize {
        self.rig.demo.param_count(&TARGET_SELECT)
    }
    fn param_names(&self) -> Vec<String> {
        self.rig.param_names(&TARGET_SELECT)
    }
    fn sample_context(&self, rng: &mut Rng) -> Vector {
        uniform_box(&TARGET_SUPPORT, rng)
    }
    fn rollout(&self, s: &Vector, theta: &Vector, _rng: &mut Rng) -> Result<Outcome> {
        check_context(s, &TARGET_SUPPORT, &["b_x", "b_y", "d*"], "hockey_target")?;
        check_theta(theta, self.param_dim(), "hockey_target")?;
        let dmp = self.rig.demo.with_params(theta, &TARGET_SELECT)?;
        let b = Vector2::new(s[0], s[1]);
        let strike = self.rig.strike(&dmp, Some(&b))?;
        // The reward from the stage states measured in the simulation, the
        // same function of them that the task model computes (see `model`).
        let mut sim = model::Simulated::new(&self.rig, &strike.run, b);
        let ch = model::chain(&self.rig, b, theta, &mut |i, x| sim.answer(i, x))?;
        let mut out = self.outcome_of(s, ch);
        self.rig.describe(&strike, "", &mut out);
        Ok(out)
    }
}
