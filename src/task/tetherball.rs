//! Tetherball (tasks.md; HiREPS, Daniel et al. 2012): the Barrett WAM carries a
//! racket and must hit a ball on a string so that it winds around the pole.
//!
//! The movement is a [`Sequence`]: a swing-in DMP (home → back-swing posture)
//! followed by a hitting DMP (back-swing → follow-through) that starts from
//! the position and velocity where the swing-in ended; θ and its names come
//! from the sequence: [swing.goal (7), hit.goal (7), hit.tau (1)].
//! After the hit the racket is lifted 0.8 m out of the ball's way. The task has
//! no context (context_dim = 0).
//!
//! Reward: the mean winding speed |φ̇| of the ball about the pole over the
//! scene's `window` after the first racket contact, |φ(t_hit + W) − φ(t_hit)|/W
//! in rad/s, 0 without a hit (the rollout stops at t_hit + W); the outcome notes `direction`: "anticlockwise" (φ grows, seen from
//! above), "clockwise" or "none". Two solutions exist: hitting from either side.
//!
//! The demonstration hits from the robot's left (a1 goes +A → −A, the racket
//! moves along +y at the ball, the ball winds anticlockwise);
//! [`Tetherball::mirror`] maps any θ to its mirror image across the plane of
//! the pole, the ball and the base (the same stroke from the other side), and
//! [`Tetherball::mirrored_theta`] is the demonstration's (from the right).
//! Joint targets beyond the URDF limits are clamped and reported (term
//! `clamped_steps`, note `clamped`), as in hockey.

use super::hockey::{check_theta, min_jerk, tool_from_world, Arm, ArmPath};
use super::{Outcome, Task};
use crate::error::{Error, Result};
use crate::math::features::Features;
use crate::math::{Matrix, Vector};
use crate::policy::linear_gaussian::LinearGaussian;
use crate::primitives::dmp::{Dmp, DmpKind, DmpOptions, DmpParam};
use crate::primitives::movement::{Movement, Parameterized, Selected, Sequence, State, TimeGrid};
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
    /// The demonstrated swing-in + hit, with θ's selection in each part.
    movement: Sequence,
    /// Where the movement starts (home, at rest).
    home: Vector,
    /// θ's names, from the movement.
    names: Vec<String>,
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
        let home = swing.start().clone();
        let movement = Sequence::new(vec![
            Selected::new(swing, vec![DmpParam::Goal]).named("swing"),
            Selected::new(hit, vec![DmpParam::Goal, DmpParam::Tau]).named("hit"),
        ])?
        .with_dof_names(arm.robot.joint_names().to_vec())?;
        let names = movement.param_names(&());
        Ok(Tetherball {
            inner: Arc::new(Inner {
                opts,
                arm,
                racket,
                movement,
                home,
                names,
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
        self.inner.movement.params(&())
    }

    /// The demonstrated movement (swing-in, then hit) whose θ the task adapts.
    pub fn movement(&self) -> &Sequence {
        &self.inner.movement
    }

    /// The joint posture the movement starts from, at rest.
    pub fn home(&self) -> &Vector {
        &self.inner.home
    }

    /// The mirror image of the demonstration: [`Tetherball::mirror`] of
    /// θ_demo, which hits from the other side and winds the ball clockwise.
    pub fn mirrored_theta(&self) -> Result<Vector> {
        self.mirror(&self.demo_theta())
    }

    /// The mirror image of any θ across the plane y = 0, which holds the
    /// pole's axis, the anchor, the ball at rest and the robot's base: the
    /// stroke that winds the ball the other way at the same speed.
    ///
    /// A reflection maps a rotation by q about an axis a lying in the plane
    /// to a rotation by −q about the same axis, and one about the plane's
    /// normal to the same rotation. So every joint whose axis (at the zero
    /// configuration, in the base frame) lies in the plane — the WAM's
    /// j1, j3, j5, j7 — has its goal negated in both DMPs, and every joint
    /// about the normal (j2, j4, j6) and the timing keep theirs. An arm with a
    /// joint axis neither in the plane nor normal to it has no mirror image:
    /// an error.
    pub fn mirror(&self, theta: &Vector) -> Result<Vector> {
        check_theta(theta, self.param_dim(), "tetherball.mirror")?;
        let arm = &self.inner.arm;
        if arm.base.translation.vector.y.abs() > 1e-12 {
            return Err(Error::invalid(
                "tetherball.mirror: the robot's base is off the plane y = 0, so the scene has no mirror symmetry",
            ));
        }
        let normal = arm.base.rotation.inverse() * Vector3::y();
        let jac = arm.robot.jacobian(&vec![0.0; arm.robot.dof()])?;
        let mut out = theta.clone();
        for (i, joint) in arm.robot.joint_names().iter().enumerate() {
            let axis = Vector3::new(jac[(3, i)], jac[(4, i)], jac[(5, i)]);
            let along = axis.dot(&normal).abs();
            let negate = if along < 1e-9 {
                true
            } else if (along - axis.norm()).abs() < 1e-9 {
                false
            } else {
                return Err(Error::invalid(format!(
                    "tetherball.mirror: joint {joint}'s axis is neither in the mirror plane nor normal to it"
                )));
            };
            if !negate {
                continue;
            }
            for part in ["swing", "hit"] {
                let name = format!("{part}.goal[{joint}]");
                if let Some(k) = self.inner.names.iter().position(|n| *n == name) {
                    out[k] = -out[k];
                }
            }
        }
        Ok(out)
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

    /// Roll out the movement for θ, drive the racket, lift it, and simulate.
    pub fn strike(&self, theta: &Vector) -> Result<TetherStrike> {
        check_theta(theta, self.param_dim(), "tetherball")?;
        let dt = self.inner.opts.scene.dt;
        let limit = self.inner.opts.scene.duration;
        let traj = self.inner.movement.with_params(theta, &())?.rollout(
            &State::rest(self.inner.home.clone()),
            &TimeGrid { dt, horizon: limit },
        )?;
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
        self.inner.names.len()
    }
    fn param_names(&self) -> Vec<String> {
        self.inner.names.clone()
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
        let ball = Matrix::from_fn(t.len(), 6, |i, j| match j {
            0 => t[i],
            4 => r.winding[i],
            5 => r.free_length[i],
            _ => r.ball[i][j - 1],
        });
        // The string every 0.05 s (and at the end): enough for pictures and
        // animations without storing every step's chain in the outcome.
        let every = ((0.05 / self.inner.opts.scene.dt).round() as usize).max(1);
        let rows: Vec<usize> = (0..t.len())
            .filter(|i| i % every == 0 || *i == t.len() - 1)
            .collect();
        let nodes = r.string[0].len();
        let string = Matrix::from_fn(rows.len(), 1 + 3 * nodes, |i, j| {
            let k = rows[i];
            if j == 0 {
                t[k]
            } else {
                r.string[k][(j - 1) / 3][(j - 1) % 3]
            }
        });
        let top =
            r.ball.iter().map(|p| p.z).fold(f64::MIN, f64::max) + self.inner.opts.scene.ball_radius;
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
                ("free_length".into(), r.free_length[r.free_length.len() - 1]),
                ("max_stretch".into(), r.max_stretch),
                ("max_height".into(), top),
            ],
            paths: vec![
                ("ball".into(), ball),
                ("racket".into(), racket),
                ("string".into(), string),
            ],
            notes: vec![("direction".into(), direction.into())],
            ..Default::default()
        };
        if !note.is_empty() {
            out.notes.push(("clamped".into(), note));
        }
        Ok(out)
    }

    /// The side θ's stroke winds the ball round: "anticlockwise" (the
    /// demonstration's), "clockwise" (the mirrored stroke's) or "none" (one
    /// noise-free rollout of θ).
    fn solution_label(&self, s: &Vector, theta: &Vector) -> Result<Option<String>> {
        let o = self.rollout(s, theta, &mut crate::rng::from_seed(0))?;
        Ok(o.notes
            .into_iter()
            .find(|(k, _)| k == "direction")
            .map(|(_, v)| v))
    }
}
