//! Tetherball (tasks.md; HiREPS, Daniel et al. 2012): the Barrett WAM carries a
//! racket and must hit a ball on a string so that it winds around the pole.
//!
//! The movement is a swing-in DMP (home → back-swing posture) followed by a
//! hitting DMP (back-swing → follow-through) that starts where the swing-in
//! ended; θ = [swing-in joint goals (7), hitting joint goals (7), hitting τ (1)].
//! After the hit the racket is lifted 0.8 m out of the ball's way. The task has
//! no context (context_dim = 0).
//!
//! Reward: the mean winding speed |φ̇| of the ball about the pole after the
//! first racket contact, (|φ(T) − φ(t_hit)|)/(T − t_hit) in rad/s, 0 without a
//! hit; the outcome notes `direction`: "anticlockwise" (φ grows, seen from
//! above), "clockwise" or "none". Two solutions exist: hitting from either side.
//!
//! The demonstration hits from the robot's left (a1 goes +A → −A, the racket
//! moves along +y at the ball, the ball winds anticlockwise);
//! [`Tetherball::mirrored_theta`] is the hand-set mirror image (from the right).
//! Joint targets beyond the URDF limits are clamped and reported (term
//! `clamped_steps`, note `clamped`), as in hockey.

use super::hockey::{check_theta, min_jerk, tool_from_world, Arm, ArmPath};
use super::{Outcome, Task};
use crate::error::{Error, Result};
use crate::math::features::Features;
use crate::math::{Matrix, Vector};
use crate::policy::linear_gaussian::LinearGaussian;
use crate::primitives::dmp::{Dmp, DmpKind, DmpOptions, DmpParam, RolloutSpec};
use crate::primitives::trajectory::Trajectory;
use crate::rng::Rng;
use crate::sim::physics::{Part, Shape, Tool};
use crate::sim::robot::Robot;
use crate::sim::tetherball::{simulate, TetherRun, TetherScene};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::sync::Arc;

/// Options of the tetherball task (scene and demonstration), with defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct TetherOptions {
    /// The physics scene (string, ball, pole, time step, duration, ...).
    pub scene: TetherScene,
    /// Duration of the demonstrated swing-in (s).
    pub swing_duration: f64,
    /// Duration of the demonstrated hit (s).
    pub hit_duration: f64,
    /// Half-amplitude A of the hitting arc of joint j1 (rad).
    pub sweep: f64,
    /// DMP basis functions per joint.
    pub basis: usize,
}

impl Default for TetherOptions {
    fn default() -> Self {
        TetherOptions {
            scene: TetherScene::default(),
            swing_duration: 0.8,
            hit_duration: 0.5,
            sweep: 0.45,
            basis: 10,
        }
    }
}

impl TetherOptions {
    /// Check the options.
    pub fn validate(&self) -> Result<()> {
        self.scene.validate()?;
        for (name, v, lo, hi) in [
            ("swing_duration", self.swing_duration, 0.1, 5.0),
            ("hit_duration", self.hit_duration, 0.1, 5.0),
            ("sweep", self.sweep, 0.1, 1.2),
        ] {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(Error::invalid(format!(
                    "tetherball option `{name}` must lie in [{lo}, {hi}], got {v}"
                )));
            }
        }
        if self.basis < 2 || self.basis > 100 {
            return Err(Error::invalid(format!(
                "tetherball option `basis` must lie in [2, 100], got {}",
                self.basis
            )));
        }
        if self.swing_duration + self.hit_duration + 0.5 > self.scene.duration {
            return Err(Error::invalid(format!(
                "tetherball: the scene's duration ({} s) must exceed swing + hit + 0.5 s = {} s",
                self.scene.duration,
                self.swing_duration + self.hit_duration + 0.5
            )));
        }
        Ok(())
    }
}

/// Reference (hitting) posture of the WAM: the arm reaches out, the racket at
/// about 0.9 m from the base.
const Q_REF: [f64; 7] = [0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0];

/// The shoulder j2 is raised by this much at home, which holds the racket
/// above the ball before the swing-in.
const HOME_LIFT: f64 = 0.6;

const SELECT_GOAL: [DmpParam; 1] = [DmpParam::Goal];
const SELECT_HIT: [DmpParam; 2] = [DmpParam::Goal, DmpParam::Tau];

/// The tetherball task (cheap to clone: the parts are shared).
#[derive(Clone, Debug)]
pub struct Tetherball {
    inner: Arc<Inner>,
}

#[derive(Debug)]
struct Inner {
    opts: TetherOptions,
    arm: Arm,
    racket: Tool,
    swing: Dmp,
    hit: Dmp,
}

/// One rollout's simulation and arm path.
#[derive(Clone, Debug)]
pub struct TetherStrike {
    /// Ball, winding and racket paths.
    pub run: TetherRun,
    /// The arm's path (tool poses, clamping).
    pub arm: ArmPath,
}

impl Tetherball {
    /// Build the task: the WAM with its racket placed so that the racket meets
    /// the resting ball at the middle of the hitting arc.
    pub fn new(opts: TetherOptions) -> Result<Self> {
        opts.validate()?;
        let robot = Robot::builtin("barrett_wam")?;
        let flange = robot.fk_pose(&Q_REF)?;
        let tool_z = flange.rotation * Vector3::z();
        // The racket's face: 0.12 m beyond the flange along the tool axis,
        // a 0.2 m square, thin along y (the sweep direction at the ball).
        let face = flange.translation.vector + tool_z * 0.12;
        let parts = vec![
            Part::new(Shape::Cuboid {
                half: Vector3::new(0.1, 0.01, 0.1),
            })
            .at(Isometry3::translation(face.x, face.y, face.z))
            .friction(0.3)
            .restitution(opts.scene.restitution),
            Part::new(Shape::Capsule {
                a: flange.translation.vector,
                b: face - tool_z * 0.1,
                radius: 0.015,
            }),
        ];
        let racket = tool_from_world(&flange, parts, face);
        // The base faces the pole (yaw π) and stands so that the face's centre
        // at a1 = 0 is the ball's resting centre.
        let ball = opts.scene.ball_rest();
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
        let base_t = ball - turn * face;
        let base = Isometry3::from_parts(Translation3::from(base_t), turn);
        let arm = Arm { robot, base };
        let (swing, hit) = Self::demo(&arm, &opts)?;
        Ok(Tetherball {
            inner: Arc::new(Inner {
                opts,
                arm,
                racket,
                swing,
                hit,
            }),
        })
    }

    fn posture(a1: f64, lift: f64) -> Vec<f64> {
        let mut q = Q_REF.to_vec();
        q[0] = a1;
        q[1] -= lift;
        q
    }

    /// The demonstration: swing-in from home (a1 = 0, shoulder raised) to the
    /// back-swing (a1 = +A), then the hit through the ball to a1 = −A, both
    /// minimum jerk, each imitated by a discrete DMP.
    fn demo(arm: &Arm, o: &TetherOptions) -> Result<(Dmp, Dmp)> {
        let stroke = |from: &[f64], to: &[f64], duration: f64| -> Result<Dmp> {
            let n = (duration / 0.01).round() as usize;
            let times: Vec<f64> = (0..=n).map(|k| k as f64 * duration / n as f64).collect();
            let q = Matrix::from_fn(n + 1, arm.robot.dof(), |k, j| {
                from[j] + (to[j] - from[j]) * min_jerk(times[k] / duration)
            });
            Dmp::fit(
                &Trajectory::new(times, q)?,
                &DmpOptions {
                    basis: o.basis,
                    kind: DmpKind::Discrete,
                    ..Default::default()
                },
            )
        };
        let home = Self::posture(0.0, HOME_LIFT);
        let back = Self::posture(o.sweep, 0.0);
        let follow = Self::posture(-o.sweep, 0.0);
        Ok((
            stroke(&home, &back, o.swing_duration)?,
            stroke(&back, &follow, o.hit_duration)?,
        ))
    }

    /// θ of the demonstration (hits from the left: anticlockwise winding).
    pub fn demo_theta(&self) -> Vector {
        let a = self.inner.swing.params(&SELECT_GOAL);
        let b = self.inner.hit.params(&SELECT_HIT);
        Vector::from_iterator(a.len() + b.len(), a.iter().chain(b.iter()).copied())
    }

    /// The hand-set mirror image of the demonstration: j1's swing-in and hitting
    /// goals negated, so the racket hits from the other side (clockwise).
    pub fn mirrored_theta(&self) -> Vector {
        let mut th = self.demo_theta();
        let dof = self.inner.arm.robot.dof();
        th[0] = -th[0];
        th[dof] = -th[dof];
        th
    }

    /// The initial policy N(θ_demo, std² I) (no context: constant features).
    pub fn initial_policy(&self, std: &[f64]) -> Result<LinearGaussian> {
        super::hockey::initial_policy(self.demo_theta(), std, 0, Features::Constant)
    }

    /// The options the task was built with.
    pub fn options(&self) -> &TetherOptions {
        &self.inner.opts
    }

    /// Where the robot's base stands (pole frame).
    pub fn base(&self) -> Isometry3<f64> {
        self.inner.arm.base
    }

    /// Roll out both DMPs for θ, drive the racket, lift it, and simulate.
    pub fn strike(&self, theta: &Vector) -> Result<TetherStrike> {
        check_theta(theta, self.param_dim(), "tetherball")?;
        let dof = self.inner.arm.robot.dof();
        let dt = self.inner.opts.scene.dt;
        let swing = self
            .inner
            .swing
            .with_params(&theta.rows(0, dof).into_owned(), &SELECT_GOAL)?;
        let hit = self
            .inner
            .hit
            .with_params(&theta.rows(dof, dof + 1).into_owned(), &SELECT_HIT)?;
        let limit = self.inner.opts.scene.duration;
        let t_swing = swing.duration().min(limit);
        let a = swing.rollout(&RolloutSpec {
            dt: Some(dt),
            duration: Some(t_swing),
            ..Default::default()
        })?;
        let end = a.positions().row(a.len() - 1).transpose();
        let t_hit = hit.duration().min(limit);
        let b = hit.rollout(&RolloutSpec {
            start: Some(end),
            dt: Some(dt),
            duration: Some(t_hit),
            ..Default::default()
        })?;
        // One joint path: the hit starts where the swing-in ended.
        let mut times: Vec<f64> = a.times().to_vec();
        let shift = times[times.len() - 1];
        times.extend(b.times().iter().skip(1).map(|t| t - b.times()[0] + shift));
        let rows = a.len() + b.len() - 1;
        let q = Matrix::from_fn(rows, dof, |i, j| {
            if i < a.len() {
                a.positions()[(i, j)]
            } else {
                b.positions()[(i - a.len() + 1, j)]
            }
        });
        let traj = Trajectory::new(times, q)?;
        let moving = traj.duration().min(limit);
        let mut path = self.inner.arm.follow(&traj, dt, moving)?;
        // Lift the racket 0.8 m over 0.4 s (minimum jerk) out of the ball's way.
        if let Some(last) = path.poses.last().copied() {
            let n = (0.4 / dt).round() as usize;
            for k in 1..=n {
                let up = 0.8 * min_jerk(k as f64 / n as f64);
                path.poses.push(Isometry3::translation(0.0, 0.0, up) * last);
            }
        }
        let run = simulate(
            &self.inner.opts.scene,
            Some((&self.inner.racket, &path.poses)),
            &Vector3::zeros(),
        )?;
        Ok(TetherStrike { run, arm: path })
    }
}

impl Task for Tetherball {
    fn name(&self) -> String {
        "tetherball".into()
    }
    fn context_dim(&self) -> usize {
        0
    }
    fn param_dim(&self) -> usize {
        2 * self.inner.arm.robot.dof() + 1
    }
    fn param_names(&self) -> Vec<String> {
        let names = self.inner.arm.robot.joint_names();
        let mut out: Vec<String> = names.iter().map(|n| format!("swing.goal[{n}]")).collect();
        out.extend(names.iter().map(|n| format!("hit.goal[{n}]")));
        out.push("hit.tau".into());
        out
    }
    fn sample_context(&self, _rng: &mut Rng) -> Vector {
        Vector::zeros(0)
    }
    fn rollout(&self, s: &Vector, theta: &Vector, _rng: &mut Rng) -> Result<Outcome> {
        if !s.is_empty() {
            return Err(Error::invalid(format!(
                "tetherball has no context: s must be empty, got {} entries",
                s.len()
            )));
        }
        let st = self.strike(theta)?;
        let r = &st.run;
        let speed = r.winding_speed();
        let direction = if r.hit.is_none() || speed == 0.0 {
            "none"
        } else if speed > 0.0 {
            "anticlockwise"
        } else {
            "clockwise"
        };
        let t = &r.times;
        let ball = Matrix::from_fn(t.len(), 5, |i, j| match j {
            0 => t[i],
            4 => r.winding[i],
            _ => r.ball[i][j - 1],
        });
        let racket = Matrix::from_fn(r.racket.len(), 4, |i, j| {
            if j == 0 {
                t[i]
            } else {
                r.racket[i][j - 1]
            }
        });
        let (note, worst) = self.inner.arm.clamp_report(&st.arm);
        let mut out = Outcome {
            reward: speed.abs(),
            terms: vec![
                ("winding_speed".into(), speed),
                ("winding".into(), r.total_winding()),
                ("hit_time".into(), r.hit.unwrap_or(-1.0)),
                ("clamped_steps".into(), worst as f64),
            ],
            paths: vec![("ball".into(), ball), ("racket".into(), racket)],
            notes: vec![("direction".into(), direction.into())],
            ..Default::default()
        };
        if !note.is_empty() {
            out.notes.push(("clamped".into(), note));
        }
        Ok(out)
    }
}
