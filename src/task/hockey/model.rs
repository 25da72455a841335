//! Target shooting's task model (algorithms.md §6): the rollout decomposed
//! into learnable stages and known geometry, so that a forward model can
//! predict R(s, θ) without the simulator (GPREPS).
//!
//! - `strike`: θ → the control puck's state [x, y, ẋ, ẏ] once it is out of
//!   the stick's reach (the first recorded step after its last contact with
//!   the stick; pushes and double hits are inside this stage).
//! - `slide`: a puck's state → its state Δ = `SLIDE_STEP` s later, sliding
//!   freely (as if alone on the ice).
//! - `contact`: the control puck's last free state before a contact,
//!   relative to the resting target puck → both pucks' states (relative to
//!   the target's start b) 2Δ later, when the contact is over.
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
    vec![
        StageSpec {
            name: "strike".into(),
            inputs: theta_names,
            outputs: st(""),
            doc: "θ → the control puck's state [x, y, vx, vy] once it is out of the stick's reach"
                .into(),
        },
        StageSpec {
            name: "slide".into(),
            inputs: st(""),
            outputs: st(""),
            doc: format!("a puck's state → its state {SLIDE_STEP} s later, sliding freely"),
        },
        StageSpec {
            name: "contact".into(),
            inputs: st("control."),
            outputs: [st("control."), st("target.")].concat(),
            doc: format!(
                "the control puck's last free state relative to the resting target puck → both pucks' states relative to the target's start {} s later",
                2.0 * SLIDE_STEP
            ),
        },
    ]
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

fn state(v: &Vector) -> Result<[f64; 4]> {
    if v.len() < 4 || v.iter().take(4).any(|x| !x.is_finite()) {
        return Err(Error::numerical(format!(
            "hockey task model: a stage gave {:?}, expected a finite puck state [x, y, vx, vy]",
            v.as_slice()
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
    let mut call = |stage: usize, input: Vector, stages: &mut Vec<StageRecord>| -> Result<Vector> {
        let output = ask(stage, &input)?;
        stages.push(StageRecord {
            stage: ["strike", "slide", "contact"][stage].into(),
            input,
            output: output.clone(),
        });
        Ok(output)
    };
    let v4 = |s: [f64; 4]| Vector::from_row_slice(&s);
    let pos = |s: &[f64; 4]| Vector2::new(s[0], s[1]);
    let moving = |s: &[f64; 4]| Vector2::new(s[2], s[3]).norm() >= rest;
    let mut x = state(&call(STRIKE, theta.clone(), &mut stages)?)?;
    let mut min_d = (pos(&x) - b).norm();
    let mut after: Option<([f64; 4], [f64; 4])> = None;
    for _ in 0..max_steps {
        if !moving(&x) {
            break;
        }
        let y = state(&call(SLIDE, v4(x), &mut stages)?)?;
        let (d, hit) = segment(pos(&x), pos(&y), b, r2);
        if let Some(u) = hit {
            let rel = v4([x[0] - b.x, x[1] - b.y, x[2], x[3]]);
            let out = call(CONTACT, rel, &mut stages)?;
            if out.len() != 8 {
                return Err(Error::numerical(
                    "hockey task model: the contact stage must give 8 numbers",
                ));
            }
            let c = state(&Vector::from_row_slice(&[
                out[0] + b.x,
                out[1] + b.y,
                out[2],
                out[3],
            ]))?;
            let t = state(&Vector::from_row_slice(&[
                out[4] + b.x,
                out[5] + b.y,
                out[6],
                out[7],
            ]))?;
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
            let y = state(&call(SLIDE, v4(c), &mut stages)?)?;
            min_d = min_d.min(segment(pos(&c), pos(&y), b, 0.0).0);
            c = y;
        }
        for _ in 0..max_steps {
            if !moving(&t) {
                break;
            }
            t = state(&call(SLIDE, v4(t), &mut stages)?)?;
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
/// slides after it from `run` itself.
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
    /// The target's state returned by the contact stage (to know when its
    /// slides begin).
    target_after: Option<Vector>,
}

impl<'a> Simulated<'a> {
    /// Answer the stages of `run`, a rollout aimed at target position `b`.
    pub fn new(rig: &'a HockeyRig, run: &'a HockeyRun, b: Vector2<f64>) -> Self {
        let dt = rig.options().scene.dt;
        let n = ((SLIDE_STEP / dt).round() as usize).max(1);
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
            target_after: None,
        }
    }

    fn at(&self, path: &[Vector2<f64>], vel: &[Vector2<f64>], i: usize, rel: bool) -> [f64; 4] {
        let i = i.min(path.len() - 1);
        let o = if rel { self.b } else { Vector2::zeros() };
        [path[i].x - o.x, path[i].y - o.y, vel[i].x, vel[i].y]
    }

    /// The answer to stage `stage` asked with `input`.
    pub fn answer(&mut self, stage: usize, input: &Vector) -> Result<Vector> {
        let r = self.run;
        let v = |s: [f64; 4]| Vector::from_row_slice(&s);
        match stage {
            STRIKE => Ok(v(self.at(&r.control, &r.control_vel, self.launch, false))),
            CONTACT => {
                // The input is the free state j = k − 1 (the slide to j + 1 was
                // asked already); the output is 2Δ after it.
                let i = self.launch + (self.k + 1) * self.n;
                self.contact_at = i;
                let c = self.at(&r.control, &r.control_vel, i, true);
                let t = if r.target.is_empty() {
                    [0.0; 4]
                } else {
                    self.at(&r.target, &r.target_vel, i, true)
                };
                self.phase = 1;
                self.k = 0;
                let out = Vector::from_row_slice(&[c, t].concat());
                self.target_after = Some(Vector::from_row_slice(&[
                    out[4] + self.b.x,
                    out[5] + self.b.y,
                    out[6],
                    out[7],
                ]));
                Ok(out)
            }
            _ => {
                // The chain slides the control puck after the contact first,
                // then the target puck, starting from the state the contact gave.
                if self.phase == 1 && self.target_after.as_ref() == Some(input) {
                    self.phase = 2;
                    self.k = 0;
                }
                self.k += 1;
                match self.phase {
                    0 => {
                        if self.free.is_none() {
                            let s = self.at(&r.control, &r.control_vel, self.launch, false);
                            self.free = Some(simulate(
                                &self.rig.options().scene,
                                &Vector2::new(s[0], s[1]),
                                None,
                                None,
                                &Vector2::new(s[2], s[3]),
                            )?);
                        }
                        let f = self.free.as_ref().expect("set above");
                        Ok(v(self.at(
                            &f.control,
                            &f.control_vel,
                            self.k * self.n,
                            false,
                        )))
                    }
                    1 => Ok(v(self.at(
                        &r.control,
                        &r.control_vel,
                        self.contact_at + self.k * self.n,
                        false,
                    ))),
                    _ => Ok(v(self.at(
                        &r.target,
                        &r.target_vel,
                        self.contact_at + self.k * self.n,
                        false,
                    ))),
                }
            }
        }
    }
}
