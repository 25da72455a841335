//! Target shooting's task model (algorithms.md §6): the rollout decomposed
//! into learnable stages and known geometry, so that a forward model can
//! predict R(s, θ) without the simulator (GPREPS).
//!
//! - `strike`: θ → the control puck's state [x, y, ẋ, ẏ] once it is out of
//!   the stick's reach (the first recorded step after its last contact with
//!   the stick; pushes and double hits are inside this stage).
//! - `slide`: a puck's speed → where it is and how it moves `SLIDE_STEP` s
//!   later, sliding freely (as if alone on the ice), in the frame of its
//!   heading.
//! - `contact`: the control puck's last free state before a contact,
//!   relative to the resting target puck and in the control puck's heading
//!   frame → both pucks' states (relative to the target's start b, in the
//!   same frame) 2Δ later, when the contact is over.
//!
//! Why the heading frame: the field is flat, uniform and unbounded, its
//! friction is isotropic, and the pucks do not spin, so a free slide and a
//! contact with the resting target look the same wherever they happen and
//! whichever way the control puck travels. In world coordinates a GP has to
//! learn that invariance from data, and cannot: the target puck slides where
//! few control pucks went, so its slides were extrapolated in position. In
//! the frame [ê, n̂] of the velocity (ê = v/|v|, n̂ = ê turned by +90°) the
//! same maps have fewer inputs — the slide depends on the speed alone, the
//! contact on the speed and the relative position — and the change of frame
//! is a rotation, so nothing is lost: the simulator's states are represented
//! exactly (a sideways drift would show as a non-zero n̂ component).
//!
//! Known parts: contact is detected from the geometry — the free segment
//! from one slide state to the next passes within 2r of b; a puck stops when
//! its speed falls below the scene's rest speed. The reward is computed from
//! the stage states alone: min_t ‖x_t − b‖ is the distance from b to the
//! control puck's polyline (the slide states, the contact point on the free
//! segment at 2r from b, the states after the contact), and d_T the target
//! puck's final distance from b. The simulator's reward is this same function
//! of the stage states measured in the simulation (the chain below, run with
//! the simulation answering each stage), so replaying a rollout's recorded
//! stages reproduces its reward exactly; a puck path sampled every Δ of a
//! straight slide loses nothing.

use super::HockeyRig;
use crate::error::{Error, Result};
use crate::math::Vector;
use crate::sim::hockey::{simulate, HockeyRun};
use crate::task::{StageRecord, StageSpec};
use nalgebra::Vector2;

/// Stage indices in [`stages`].
pub const STRIKE: usize = 0;
/// The free-sliding stage.
pub const SLIDE: usize = 1;
/// The puck–puck contact stage.
pub const CONTACT: usize = 2;

/// Δ (s): the free-sliding stage's time step.
pub const SLIDE_STEP: f64 = 0.1;

/// The stages of target shooting; `theta_names` name the strike's inputs.
pub fn stages(theta_names: Vec<String>) -> Vec<StageSpec> {
    let st = |p: &str| ["x", "y", "vx", "vy"].map(|n| format!("{p}{n}")).to_vec();
    // The heading frame's components: along ê, across n̂.
    let fr = |p: &str| {
        ["along", "across", "v_along", "v_across"]
            .map(|n| format!("{p}{n}"))
            .to_vec()
    };
    vec![
        StageSpec {
            name: "strike".into(),
            inputs: theta_names,
            outputs: st(""),
            doc: "θ → the control puck's state [x, y, vx, vy] once it is out of the stick's reach"
                .into(),
            // The robot's kinematics are nonlinear in θ, and with θ's many
            // dimensions a line would take most of the early data.
            linear: false,
        },
        StageSpec {
            name: "slide".into(),
            inputs: vec!["speed".into()],
            outputs: fr(""),
            doc: format!(
                "a puck's speed → its displacement and velocity {SLIDE_STEP} s later, sliding freely, along and across its heading"
            ),
            // v' = v − μ g Δt and Δ = v Δt − ½ μ g Δt² while the puck moves.
            linear: true,
        },
        StageSpec {
            name: "contact".into(),
            inputs: vec!["control.along".into(), "control.across".into(), "control.speed".into()],
            outputs: [fr("control."), fr("target.")].concat(),
            doc: format!(
                "the control puck's last free position relative to the resting target puck and its speed, in its heading frame → both pucks' positions relative to the target's start and velocities {} s later, in the same frame",
                2.0 * SLIDE_STEP
            ),
            // For a given geometry the impulse, and so every velocity
            // after the contact, is proportional to the incoming speed.
            linear: true,
        },
    ]
}

/// The heading frame of a puck state: ê = v/|v| (the x axis for a puck at
/// rest) and n̂ = ê turned by +90°.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    e: Vector2<f64>,
    n: Vector2<f64>,
}

impl Frame {
    /// The frame of state `s` = [x, y, vx, vy].
    pub fn of(s: &[f64; 4]) -> Self {
        let v = Vector2::new(s[2], s[3]);
        let speed = v.norm();
        let e = if speed > 0.0 { v / speed } else { Vector2::x() };
        Frame {
            e,
            n: Vector2::new(-e.y, e.x),
        }
    }

    /// World vector → its [along, across] components.
    pub fn local(&self, w: Vector2<f64>) -> [f64; 2] {
        [w.dot(&self.e), w.dot(&self.n)]
    }

    /// [along, across] components → the world vector.
    pub fn world(&self, along: f64, across: f64) -> Vector2<f64> {
        self.e * along + self.n * across
    }

    /// A state `s` as [along, across, v_along, v_across] about `origin`.
    pub fn local_state(&self, s: &[f64; 4], origin: Vector2<f64>) -> [f64; 4] {
        let p = self.local(Vector2::new(s[0], s[1]) - origin);
        let v = self.local(Vector2::new(s[2], s[3]));
        [p[0], p[1], v[0], v[1]]
    }

    /// [along, across, v_along, v_across] about `origin` → the world state.
    pub fn world_state(&self, f: &[f64], origin: Vector2<f64>) -> [f64; 4] {
        let p = origin + self.world(f[0], f[1]);
        let v = self.world(f[2], f[3]);
        [p.x, p.y, v.x, v.y]
    }
}

/// What the chain computed: reward terms and the stages it passed.
pub struct Chained {
    /// min_t ‖x_t − b‖ over the control puck's polyline.
    pub min_distance: f64,
    /// How far the target puck ended from b.
    pub target_displacement: f64,
    /// The stages in the order they were passed.
    pub stages: Vec<StageRecord>,
}

/// Distance from `b` to the segment p → q, and the segment parameter u ∈ [0, 1]
/// where the segment first comes within `r` of b (if it does).
fn segment(p: Vector2<f64>, q: Vector2<f64>, b: Vector2<f64>, r: f64) -> (f64, Option<f64>) {
    let d = q - p;
    let dd = d.norm_squared();
    let u = if dd > 0.0 {
        ((b - p).dot(&d) / dd).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let dist = (p + d * u - b).norm();
    if dist > r {
        return (dist, None);
    }
    // ‖p + u d − b‖ = r, smallest root in [0, 1].
    let w = p - b;
    let (a2, b1, c) = (dd, w.dot(&d), w.norm_squared() - r * r);
    let enter = if c <= 0.0 || a2 == 0.0 {
        0.0
    } else {
        let disc = (b1 * b1 - a2 * c).max(0.0);
        ((-b1 - disc.sqrt()) / a2).clamp(0.0, 1.0)
    };
    (dist, Some(enter))
}

/// The first four numbers of `v` as a finite puck state.
fn state(v: &[f64]) -> Result<[f64; 4]> {
    if v.len() < 4 || v.iter().take(4).any(|x| !x.is_finite()) {
        return Err(Error::numerical(format!(
            "hockey task model: a stage gave {v:?}, expected a finite puck state [x, y, vx, vy]"
        )));
    }
    Ok([v[0], v[1], v[2], v[3]])
}

/// Run the chain: `ask(stage, input)` answers each learnable stage.
pub fn chain(
    rig: &HockeyRig,
    b: Vector2<f64>,
    theta: &Vector,
    ask: &mut dyn FnMut(usize, &Vector) -> Result<Vector>,
) -> Result<Chained> {
    let scene = &rig.options().scene;
    let r2 = 2.0 * scene.puck_radius;
    let rest = scene.rest_speed;
    let max_steps = (scene.max_time / SLIDE_STEP).ceil() as usize + 1;
    let mut stages = Vec::new();
    let mut call = |stage: usize, input: Vector| -> Result<Vector> {
        let output = ask(stage, &input)?;
        stages.push(StageRecord {
            stage: ["strike", "slide", "contact"][stage].into(),
            input,
            output: output.clone(),
        });
        Ok(output)
    };
    let pos = |s: &[f64; 4]| Vector2::new(s[0], s[1]);
    let speed = |s: &[f64; 4]| Vector2::new(s[2], s[3]).norm();
    let moving = |s: &[f64; 4]| speed(s) >= rest;
    // One free slide of Δ from x, asked by speed and answered in x's heading frame.
    let slide = |x: &[f64; 4], call: &mut dyn FnMut(usize, Vector) -> Result<Vector>| {
        let out = state(call(SLIDE, Vector::from_element(1, speed(x)))?.as_slice())?;
        state(&Frame::of(x).world_state(&out, pos(x)))
    };
    let mut x = state(call(STRIKE, theta.clone())?.as_slice())?;
    let mut min_d = (pos(&x) - b).norm();
    let mut after: Option<([f64; 4], [f64; 4])> = None;
    for _ in 0..max_steps {
        if !moving(&x) {
            break;
        }
        let y = slide(&x, &mut call)?;
        let (d, hit) = segment(pos(&x), pos(&y), b, r2);
        if let Some(u) = hit {
            let frame = Frame::of(&x);
            let rel = frame.local(pos(&x) - b);
            let out = call(
                CONTACT,
                Vector::from_row_slice(&[rel[0], rel[1], speed(&x)]),
            )?;
            if out.len() != 8 {
                return Err(Error::numerical(
                    "hockey task model: the contact stage must give 8 numbers",
                ));
            }
            let c = state(&frame.world_state(&out.as_slice()[..4], b))?;
            let t = state(&frame.world_state(&out.as_slice()[4..], b))?;
            // The contact point on the free segment, then straight to c.
            let at = pos(&x) + (pos(&y) - pos(&x)) * u;
            min_d = min_d.min((at - b).norm());
            min_d = min_d.min(segment(at, pos(&c), b, 0.0).0);
            after = Some((c, t));
            break;
        }
        min_d = min_d.min(d);
        x = y;
    }
    let mut d_t = 0.0;
    if let Some((mut c, mut t)) = after {
        for _ in 0..max_steps {
            if !moving(&c) {
                break;
            }
            let y = slide(&c, &mut call)?;
            min_d = min_d.min(segment(pos(&c), pos(&y), b, 0.0).0);
            c = y;
        }
        for _ in 0..max_steps {
            if !moving(&t) {
                break;
            }
            t = slide(&t, &mut call)?;
        }
        d_t = (pos(&t) - b).norm();
    }
    Ok(Chained {
        min_distance: min_d,
        target_displacement: d_t,
        stages,
    })
}

/// The stages answered by the simulation `run` (the real rollout with both
/// pucks): the strike from its launch state, the control puck's free slides
/// from a simulation of that puck alone from the launch, the contact and the
/// slides after it from `run` itself. Answers come in the heading frames the
/// chain asks in: the simulator's world states, rotated.
pub struct Simulated<'a> {
    rig: &'a HockeyRig,
    run: &'a HockeyRun,
    b: Vector2<f64>,
    /// Recorded steps per Δ.
    n: usize,
    /// Index in `run` of the launch state.
    launch: usize,
    /// The lone control puck's free slide from the launch (sampled every dt).
    free: Option<HockeyRun>,
    /// Slides answered so far in the current phase.
    k: usize,
    /// The phase: 0 before contact, 1 the control puck after it, 2 the target's.
    phase: u8,
    /// Index in `run` of the contact stage's output.
    contact_at: usize,
    /// The world state of the puck the chain is at (the last one answered),
    /// and the one before it (the contact is asked in that state's frame).
    current: [f64; 4],
    previous: [f64; 4],
    /// The target's world state after the contact (its slides start there).
    target_after: [f64; 4],
    /// The chain's cap on slides per puck.
    max_slides: usize,
}

impl<'a> Simulated<'a> {
    /// Answer the stages of `run`, a rollout aimed at target position `b`.
    pub fn new(rig: &'a HockeyRig, run: &'a HockeyRun, b: Vector2<f64>) -> Self {
        let scene = &rig.options().scene;
        let n = ((SLIDE_STEP / scene.dt).round() as usize).max(1);
        let launch = run
            .stick_last
            .map(|t| run.times.partition_point(|&x| x <= t + 1e-12))
            .unwrap_or(0)
            .min(run.times.len() - 1);
        Simulated {
            rig,
            run,
            b,
            n,
            launch,
            free: None,
            k: 0,
            phase: 0,
            contact_at: 0,
            current: [0.0; 4],
            previous: [0.0; 4],
            target_after: [0.0; 4],
            max_slides: (scene.max_time / SLIDE_STEP).ceil() as usize + 1,
        }
    }

    fn at(path: &[Vector2<f64>], vel: &[Vector2<f64>], i: usize) -> [f64; 4] {
        let i = i.min(path.len() - 1);
        [path[i].x, path[i].y, vel[i].x, vel[i].y]
    }

    /// The next world state, to which the chain slides from `current`.
    fn next_slide(&mut self) -> Result<[f64; 4]> {
        let r = self.run;
        let rest = self.rig.options().scene.rest_speed;
        // The chain slides the control puck after the contact until it rests
        // (or the cap), then the target puck from the contact's state.
        if self.phase == 1 {
            let v = Vector2::new(self.current[2], self.current[3]).norm();
            if v < rest || self.k == self.max_slides {
                self.phase = 2;
                self.k = 0;
                self.current = self.target_after;
            }
        }
        self.k += 1;
        Ok(match self.phase {
            0 => {
                if self.free.is_none() {
                    let s = Self::at(&r.control, &r.control_vel, self.launch);
                    self.free = Some(simulate(
                        &self.rig.options().scene,
                        &Vector2::new(s[0], s[1]),
                        None,
                        None,
                        &Vector2::new(s[2], s[3]),
                    )?);
                }
                let f = self.free.as_ref().expect("set above");
                Self::at(&f.control, &f.control_vel, self.k * self.n)
            }
            1 => Self::at(
                &r.control,
                &r.control_vel,
                self.contact_at + self.k * self.n,
            ),
            _ => Self::at(&r.target, &r.target_vel, self.contact_at + self.k * self.n),
        })
    }

    /// The answer to stage `stage` (its input is the chain's own: the
    /// simulation already knows where the pucks are).
    pub fn answer(&mut self, stage: usize, _input: &Vector) -> Result<Vector> {
        let r = self.run;
        match stage {
            STRIKE => {
                self.current = Self::at(&r.control, &r.control_vel, self.launch);
                self.previous = self.current;
                Ok(Vector::from_row_slice(&self.current))
            }
            CONTACT => {
                // Asked in the frame of the free state j = k − 1 (the slide
                // to j + 1 was asked already); the output is 2Δ after it.
                let i = self.launch + (self.k + 1) * self.n;
                self.contact_at = i;
                let c = Self::at(&r.control, &r.control_vel, i);
                let t = if r.target.is_empty() {
                    [self.b.x, self.b.y, 0.0, 0.0]
                } else {
                    Self::at(&r.target, &r.target_vel, i)
                };
                let frame = Frame::of(&self.previous);
                let out = [frame.local_state(&c, self.b), frame.local_state(&t, self.b)].concat();
                self.phase = 1;
                self.k = 0;
                self.previous = c;
                self.current = c;
                self.target_after = t;
                Ok(Vector::from_row_slice(&out))
            }
            _ => {
                let y = self.next_slide()?;
                let from = self.current;
                let out = Frame::of(&from).local_state(&y, Vector2::new(from[0], from[1]));
                self.previous = from;
                self.current = y;
                Ok(Vector::from_row_slice(&out))
            }
        }
    }
}
