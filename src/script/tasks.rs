//! Bindings of the simulated tasks: `hockey_target`, `hockey_sequential` and
//! `tetherball` with their scene options, and the methods every task value
//! has (`context_dim`, `param_dim`, `param_names`, `sample_context`, `rollout`,
//! `initial_policy`, `render`, `animate`, `demo_theta`), plus the sequential
//! game's `horizon`, `step`, `final_reward`, `initial_step_policy` and `play`.
//!
//! A rollout's outcome is a map: `reward`, each reward term and note at the top
//! level (e.g. `o.min_distance`, `o.direction`), and `terms`, `paths` (Matrix
//! values, rows = time steps) and `notes` as maps; `render`/`animate` take it back.

use super::core::{err, guard, num, vector, Opts, RResult, Registrar, ScriptEnv};
use crate::math::Vector;
use crate::plot::scenes::{self, SceneKind, Zones};
use crate::policy::linear_gaussian::LinearGaussian;
use crate::sim::hockey::HockeyScene;
use crate::sim::tetherball::TetherScene;
use crate::task::hockey::{HockeyOptions, HockeySequential, HockeyTarget};
use crate::task::tetherball::{TetherOptions, Tetherball};
use crate::task::{Outcome, SequentialTask, Task};
use rhai::{Array, Dynamic, ImmutableString, Map};

// ------------------------------------------------------------ outcomes ----

/// An outcome as a script map (see the module docs).
pub fn outcome_to_map(o: &Outcome) -> Map {
    let mut m = Map::new();
    m.insert("reward".into(), Dynamic::from_float(o.reward));
    let mut terms = Map::new();
    for (k, v) in &o.terms {
        terms.insert(k.as_str().into(), Dynamic::from_float(*v));
        m.insert(k.as_str().into(), Dynamic::from_float(*v));
    }
    let mut notes = Map::new();
    for (k, v) in &o.notes {
        notes.insert(k.as_str().into(), Dynamic::from(v.clone()));
        m.insert(k.as_str().into(), Dynamic::from(v.clone()));
    }
    let mut paths = Map::new();
    for (k, v) in &o.paths {
        paths.insert(k.as_str().into(), Dynamic::from(v.clone()));
    }
    m.insert("terms".into(), terms.into());
    m.insert("notes".into(), notes.into());
    m.insert("paths".into(), paths.into());
    m
}

/// Rebuild an outcome from the map [`outcome_to_map`] made.
pub fn outcome_from_map(m: &Map, what: &str) -> RResult<Outcome> {
    let sub = |key: &str| -> RResult<Map> {
        match m.get(key) {
            Some(d) => d.clone().try_cast::<Map>().ok_or_else(|| {
                err(format!("{what}: the outcome's `{key}` must be a map"))
            }),
            None => Err(err(format!(
                "{what}: expected an outcome map from a task's rollout (with `{key}`), got a map without it"
            ))),
        }
    };
    let reward = match m.get("reward") {
        Some(d) => num(d, &format!("{what}: outcome.reward"))?,
        None => 0.0,
    };
    let mut o = Outcome::from_reward(reward);
    for (k, v) in sub("terms")? {
        o.terms
            .push((k.to_string(), num(&v, &format!("{what}: term {k}"))?));
    }
    for (k, v) in sub("notes")? {
        o.notes.push((k.to_string(), v.to_string()));
    }
    for (k, v) in sub("paths")? {
        let mat = super::core::matrix(&v, &format!("{what}: path {k}"))?;
        o.paths.push((k.to_string(), mat));
    }
    Ok(o)
}

// ------------------------------------------------------------- options ----

const HOCKEY_KEYS: &[&str] = &[
    "dt",
    "friction",
    "restitution",
    "puck_radius",
    "puck_height",
    "control_mass",
    "target_mass",
    "gravity",
    "rest_speed",
    "rest_steps",
    "max_time",
    "solver_iterations",
    "strike_duration",
    "stick_restitution",
    "basis",
    "stick_substeps",
    "brake_time",
];

const ZONE_KEYS: &[&str] = &["zones", "zone_depth", "zone_sector"];

const TETHER_KEYS: &[&str] = &[
    "dt",
    "duration",
    "window",
    "pole_radius",
    "pole_height",
    "ceiling",
    "anchor_gap",
    "string_length",
    "segments",
    "string_mass",
    "string_radius",
    "ball_radius",
    "ball_mass",
    "restitution",
    "damping",
    "gravity",
    "solver_iterations",
    "swing_duration",
    "hit_duration",
    "sweep",
    "basis",
];

fn hockey_options(o: &Opts) -> RResult<HockeyOptions> {
    let d = HockeyOptions::default();
    let s = &d.scene;
    let mut out = HockeyOptions {
        scene: HockeyScene {
            dt: o.positive("dt", s.dt)?,
            friction: o.positive("friction", s.friction)?,
            restitution: o.f64("restitution", s.restitution)?,
            puck_radius: o.positive("puck_radius", s.puck_radius)?,
            puck_height: o.positive("puck_height", s.puck_height)?,
            control_mass: o.positive("control_mass", s.control_mass)?,
            target_mass: o.positive("target_mass", s.target_mass)?,
            gravity: o.positive("gravity", s.gravity)?,
            rest_speed: o.positive("rest_speed", s.rest_speed)?,
            rest_steps: o.usize("rest_steps", s.rest_steps)?,
            max_time: o.positive("max_time", s.max_time)?,
            solver_iterations: o.usize("solver_iterations", s.solver_iterations)?,
            stick_substeps: o.usize("stick_substeps", s.stick_substeps)?,
        },
        brake_time: o.f64("brake_time", d.brake_time)?,
        strike_duration: o.positive("strike_duration", d.strike_duration)?,
        stick_restitution: o.f64("stick_restitution", d.stick_restitution)?,
        basis: o.usize("basis", d.basis)?,
        ..d.clone()
    };
    if let Some(z) = o.floats_opt("zones")? {
        if z.len() != 3 {
            return Err(err(format!(
                "hockey_sequential: option `zones` must be three radii, got {}",
                z.len()
            )));
        }
        out.zones = [z[0], z[1], z[2]];
    }
    out.zone_depth = o.f64("zone_depth", d.zone_depth)?;
    if let Some(z) = o.floats_opt("zone_sector")? {
        if z.len() != 2 {
            return Err(err(format!(
                "hockey_sequential: option `zone_sector` must be [from, to] in radians, got {} numbers",
                z.len()
            )));
        }
        out.zone_sector = (z[0], z[1]);
    }
    out.validate()?;
    Ok(out)
}

fn tether_options(o: &Opts) -> RResult<TetherOptions> {
    let d = TetherOptions::default();
    let s = &d.scene;
    let out = TetherOptions {
        scene: TetherScene {
            dt: o.positive("dt", s.dt)?,
            duration: o.positive("duration", s.duration)?,
            window: o.positive("window", s.window)?,
            pole_radius: o.positive("pole_radius", s.pole_radius)?,
            pole_height: o.positive("pole_height", s.pole_height)?,
            ceiling: o.positive("ceiling", s.ceiling)?,
            anchor_gap: o.f64("anchor_gap", s.anchor_gap)?,
            string_length: o.positive("string_length", s.string_length)?,
            segments: o.usize("segments", s.segments)?,
            string_mass: o.positive("string_mass", s.string_mass)?,
            string_radius: o.positive("string_radius", s.string_radius)?,
            ball_radius: o.positive("ball_radius", s.ball_radius)?,
            ball_mass: o.positive("ball_mass", s.ball_mass)?,
            restitution: o.f64("restitution", s.restitution)?,
            damping: o.f64("damping", s.damping)?,
            gravity: o.positive("gravity", s.gravity)?,
            solver_iterations: o.usize("solver_iterations", s.solver_iterations)?,
        },
        swing_duration: o.positive("swing_duration", d.swing_duration)?,
        hit_duration: o.positive("hit_duration", d.hit_duration)?,
        sweep: o.positive("sweep", d.sweep)?,
        basis: o.usize("basis", d.basis)?,
    };
    out.validate()?;
    Ok(out)
}

/// `std` from an options map: a number or one number per θ entry.
fn std_of(o: &Opts, default: f64) -> RResult<Vec<f64>> {
    match o.get("std") {
        None => Ok(vec![default]),
        Some(d) => Ok(vector(d, "initial_policy: option `std`")?
            .iter()
            .copied()
            .collect()),
    }
}

// ------------------------------------------------------- common methods ----

/// What the generic methods need from a task value beyond [`Task`].
trait ScriptTask: Task + Clone + Send + Sync + 'static {
    fn policy(&self, std: &[f64]) -> crate::Result<LinearGaussian>;
    fn demo(&self) -> Vector;
    fn scene(&self, o: &Outcome) -> SceneKind;
}

fn first_xy(o: &Outcome, name: &str) -> Option<(f64, f64)> {
    o.path(name)
        .filter(|m| m.nrows() > 0 && m.ncols() >= 3)
        .map(|m| (m[(0, 1)], m[(0, 2)]))
}

impl ScriptTask for HockeyTarget {
    fn policy(&self, std: &[f64]) -> crate::Result<LinearGaussian> {
        self.initial_policy(std)
    }
    fn demo(&self) -> Vector {
        self.demo_theta()
    }
    fn scene(&self, o: &Outcome) -> SceneKind {
        SceneKind::Hockey {
            puck_radius: self.rig().options().scene.puck_radius,
            zones: None,
            target: first_xy(o, "target_puck"),
        }
    }
}

impl ScriptTask for HockeySequential {
    fn policy(&self, std: &[f64]) -> crate::Result<LinearGaussian> {
        self.initial_policy(std)
    }
    fn demo(&self) -> Vector {
        self.demo_theta()
    }
    fn scene(&self, _o: &Outcome) -> SceneKind {
        let opts = self.rig().options();
        SceneKind::Hockey {
            puck_radius: opts.scene.puck_radius,
            zones: Some(Zones {
                radii: opts.zones,
                depth: opts.zone_depth,
                sector: opts.zone_sector,
            }),
            target: None,
        }
    }
}

impl ScriptTask for Tetherball {
    fn policy(&self, std: &[f64]) -> crate::Result<LinearGaussian> {
        self.initial_policy(std)
    }
    fn demo(&self) -> Vector {
        self.demo_theta()
    }
    fn scene(&self, _o: &Outcome) -> SceneKind {
        let s = &self.options().scene;
        let b = self.base().translation.vector;
        SceneKind::Tetherball {
            pole_radius: s.pole_radius,
            ball_radius: s.ball_radius,
            base: (b.x, b.y),
            pole_height: s.pole_height,
            ceiling: s.ceiling,
        }
    }
}

/// Register the methods every task value has, for the type `T`.
fn register_common<T: ScriptTask>(r: &mut Registrar, env: &ScriptEnv) {
    let e = &mut *r.engine;
    e.register_fn("name", |t: &mut T| -> String { t.name() });
    e.register_fn("context_dim", |t: &mut T| -> i64 { t.context_dim() as i64 });
    e.register_fn("param_dim", |t: &mut T| -> i64 { t.param_dim() as i64 });
    e.register_fn("param_names", |t: &mut T| -> Array {
        t.param_names().into_iter().map(Dynamic::from).collect()
    });
    e.register_fn("demo_theta", |t: &mut T| -> Vector { t.demo() });
    let env1 = env.clone();
    e.register_fn(
        "sample_context",
        move |t: &mut T, m: Map| -> RResult<Vector> {
            guard(|| {
                let o = Opts::new(&m, "sample_context", &["seed"])?;
                let mut rng = crate::rng::from_seed(env1.seed_from(&o, "seed")?);
                Ok(t.sample_context(&mut rng))
            })
        },
    );
    let env2 = env.clone();
    e.register_fn("sample_context", move |t: &mut T| -> RResult<Vector> {
        guard(|| {
            let mut rng = crate::rng::from_seed(env2.next_seed());
            Ok(t.sample_context(&mut rng))
        })
    });
    e.register_fn(
        "rollout",
        |t: &mut T, s: Dynamic, theta: Dynamic| -> RResult<Map> {
            guard(|| {
                let s = vector(&s, "rollout: the context s")?;
                let theta = vector(&theta, "rollout: theta")?;
                // The simulations are deterministic: the generator is not used.
                let mut rng = crate::rng::from_seed(0);
                Ok(outcome_to_map(&t.rollout(&s, &theta, &mut rng)?))
            })
        },
    );
    e.register_fn(
        "initial_policy",
        |t: &mut T, m: Map| -> RResult<LinearGaussian> {
            guard(|| {
                let o = Opts::new(&m, "initial_policy", &["std"])?;
                Ok(t.policy(&std_of(&o, 0.05)?)?)
            })
        },
    );
    e.register_fn("initial_policy", |t: &mut T| -> RResult<LinearGaussian> {
        guard(|| Ok(t.policy(&[0.05])?))
    });
    e.register_fn(
        "render",
        |t: &mut T, outcome: Map, path: ImmutableString| -> RResult<()> {
            guard(|| {
                let o = outcome_from_map(&outcome, "render")?;
                Ok(scenes::render(&o, &t.scene(&o), path.as_str())?)
            })
        },
    );
    let animate = |t: &mut T, outcome: Map, path: ImmutableString, m: Map| -> RResult<()> {
        guard(|| {
            let opts = Opts::new(&m, "animate", &["frames", "delay"])?;
            let frames = opts.usize("frames", 60)?;
            let delay = opts.usize("delay", 50)?.min(10_000) as u32;
            let o = outcome_from_map(&outcome, "animate")?;
            Ok(scenes::animate(
                &o,
                &t.scene(&o),
                path.as_str(),
                frames,
                delay,
            )?)
        })
    };
    e.register_fn("animate", animate);
    e.register_fn(
        "animate",
        move |t: &mut T, outcome: Map, path: ImmutableString| -> RResult<()> {
            animate(t, outcome, path, Map::new())
        },
    );
}

// ------------------------------------------------------------ register ----

/// Register the task constructors and methods.
pub fn register(r: &mut Registrar) {
    r.domain("tasks");
    r.ty::<HockeyTarget>("HockeyTarget")
        .ty::<HockeySequential>("HockeySequential")
        .ty::<Tetherball>("Tetherball");
    // learn(), evaluate() and the other policy-search functions accept them too.
    r.task_type::<HockeyTarget>("HockeyTarget")
        .task_type::<HockeySequential>("HockeySequential")
        .task_type::<Tetherball>("Tetherball");
    let env = r.env();
    register_common::<HockeyTarget>(r, &env);
    register_common::<HockeySequential>(r, &env);
    register_common::<Tetherball>(r, &env);

    r.func(
        "hockey_target",
        "hockey_target(#{ friction: 0.05, restitution: 0.6, puck_radius: 0.04, puck_height: 0.025, control_mass: 0.17, target_mass: 0.17, dt: 0.01, max_time: 8, rest_speed: 0.01, rest_steps: 5, gravity: 9.81, solver_iterations: 4, strike_duration: 1.0, stick_restitution: 0.6, basis: 10 }) -> HockeyTarget",
        "robot hockey target shooting: s = [b_x, b_y, d*], theta = the strike DMP's joint goals, final velocities, tau; R = -min|x_t - b| - |d_T - d*|",
        |m: Map| -> RResult<HockeyTarget> {
            guard(|| {
                let o = Opts::new(&m, "hockey_target", HOCKEY_KEYS)?;
                Ok(HockeyTarget::new(hockey_options(&o)?)?)
            })
        },
    );
    r.engine
        .register_fn("hockey_target", || -> RResult<HockeyTarget> {
            guard(|| Ok(HockeyTarget::new(HockeyOptions::default())?))
        });
    let mut seq_keys = HOCKEY_KEYS.to_vec();
    seq_keys.extend_from_slice(ZONE_KEYS);
    r.func(
        "hockey_sequential",
        "hockey_sequential(#{ ...hockey_target's options, zones: [2.3, 2.7, 3.1], zone_depth: 0.4, zone_sector: [0.0, 0.9] }) -> HockeySequential",
        "three strikes per game: step context = target puck [x, y], step theta = DMP joint goals, step reward -min|control - target|, final reward = zone 1/2/3 (0 outside); as a Task: the 3 theta stacked",
        move |m: Map| -> RResult<HockeySequential> {
            guard(|| {
                let o = Opts::new(&m, "hockey_sequential", &seq_keys)?;
                Ok(HockeySequential::new(hockey_options(&o)?)?)
            })
        },
    );
    r.engine
        .register_fn("hockey_sequential", || -> RResult<HockeySequential> {
            guard(|| Ok(HockeySequential::new(HockeyOptions::default())?))
        });
    r.func(
        "tetherball",
        "tetherball(#{ dt: 0.005, duration: 3, window: 1, pole_radius: 0.03, pole_height: 2, ceiling: 2, anchor_gap: 0.004, string_length: 1.1, segments: 44, string_mass: 0.1, string_radius: 0.006, ball_radius: 0.07, ball_mass: 0.25, restitution: 0.5, damping: 0.05, gravity: 9.81, solver_iterations: 12, swing_duration: 0.8, hit_duration: 0.5, sweep: 0.45, basis: 10 }) -> Tetherball",
        "Barrett WAM tetherball: theta = swing-in goals, hitting goals, hitting tau; R = mean winding speed of the ball about the pole over `window` s after the hit (rad/s), o.direction says which way",
        |m: Map| -> RResult<Tetherball> {
            guard(|| {
                let o = Opts::new(&m, "tetherball", TETHER_KEYS)?;
                Ok(Tetherball::new(tether_options(&o)?)?)
            })
        },
    );
    r.engine
        .register_fn("tetherball", || -> RResult<Tetherball> {
            guard(|| Ok(Tetherball::new(TetherOptions::default())?))
        });

    r.doc(
        "context_dim",
        "t.context_dim() -> int",
        "dimension of the task's context s",
    );
    r.doc("param_dim", "t.param_dim() -> int", "dimension of theta");
    r.doc(
        "param_names",
        "t.param_names() -> array",
        "a name per entry of theta",
    );
    r.doc(
        "demo_theta",
        "t.demo_theta() -> Vector",
        "theta of the demonstrated movement",
    );
    r.doc(
        "sample_context",
        "t.sample_context(#{ seed }) -> Vector",
        "draw s from the task's context distribution (uniform box; empty for tetherball)",
    );
    r.doc(
        "rollout",
        "t.rollout(s, theta) -> map",
        "simulate one episode: reward, its terms, notes and paths (Matrix, rows = steps); joint targets beyond the URDF limits are clamped and reported (clamped_steps, clamped)",
    );
    r.doc(
        "initial_policy",
        "t.initial_policy(#{ std: 0.05 }) -> LinearGaussian",
        "N(demo theta, std^2 I) with linear context features; std a number or one per theta entry",
    );
    r.doc(
        "render",
        "t.render(outcome, path)",
        "draw a rollout's scene (.png/.svg): hockey top view with zones and paths; tetherball path around the pole and winding angle",
    );
    r.doc(
        "animate",
        "t.animate(outcome, path, #{ frames: 60, delay: 50 })",
        "a GIF of the rollout (delay in ms per frame)",
    );

    // The sequential game.
    r.engine
        .register_fn("horizon", |t: &mut HockeySequential| -> i64 {
            t.horizon() as i64
        });
    r.doc(
        "horizon",
        "t.horizon() -> int",
        "number of strikes per game (3)",
    );
    r.engine.register_fn(
        "step",
        |t: &mut HockeySequential, k: Dynamic, s: Dynamic, theta: Dynamic| -> RResult<Map> {
            guard(|| {
                let k = super::core::count(&k, "step: k")?;
                let s = vector(&s, "step: the context s")?;
                let theta = vector(&theta, "step: theta")?;
                let mut rng = crate::rng::from_seed(0);
                let st = t.step(k, &s, &theta, &mut rng)?;
                let mut m = Map::new();
                m.insert("reward".into(), Dynamic::from_float(st.reward));
                m.insert("next_context".into(), Dynamic::from(st.next_context));
                m.insert("outcome".into(), outcome_to_map(&st.outcome).into());
                Ok(m)
            })
        },
    );
    r.doc(
        "step",
        "t.step(k, s, theta) -> #{ reward, next_context, outcome }",
        "one strike (k = 0, 1, 2) of the sequential game from target puck position s",
    );
    r.engine.register_fn(
        "final_reward",
        |t: &mut HockeySequential, s: Dynamic| -> RResult<f64> {
            guard(|| Ok(t.final_reward(&vector(&s, "final_reward: s")?)))
        },
    );
    r.doc(
        "final_reward",
        "t.final_reward(s) -> float",
        "the zone (1, 2, 3; 0 outside) of target puck position s",
    );
    let step_policy = |t: &mut HockeySequential, m: Map| -> RResult<LinearGaussian> {
        guard(|| {
            let o = Opts::new(&m, "initial_step_policy", &["std"])?;
            Ok(t.initial_step_policy(&std_of(&o, 0.05)?)?)
        })
    };
    r.engine.register_fn("initial_step_policy", step_policy);
    r.engine.register_fn(
        "initial_step_policy",
        move |t: &mut HockeySequential| -> RResult<LinearGaussian> { step_policy(t, Map::new()) },
    );
    r.doc(
        "initial_step_policy",
        "t.initial_step_policy(#{ std: 0.05 }) -> LinearGaussian",
        "per-strike policy N(demo joint goals, std^2 I) over a 2-D context (for play and sequential learners)",
    );
    let env_play = r.env();
    let play = move |t: &mut HockeySequential, pol: Dynamic, m: Map| -> RResult<Map> {
        guard(|| {
            let o = Opts::new(&m, "play", &["seed"])?;
            let pol = pol.clone().try_cast::<LinearGaussian>().ok_or_else(|| {
                err(format!(
                    "play: expected a LinearGaussian per-step policy, got {}",
                    super::core::type_name(&pol)
                ))
            })?;
            let mut rng = crate::rng::from_seed(env_play.seed_from(&o, "seed")?);
            let g = t.play(&pol, &mut rng)?;
            let mut out = Map::new();
            let ret: f64 = g.rewards.iter().sum::<f64>() + g.final_reward;
            out.insert(
                "contexts".into(),
                g.contexts
                    .into_iter()
                    .map(Dynamic::from)
                    .collect::<Array>()
                    .into(),
            );
            out.insert(
                "thetas".into(),
                g.thetas
                    .into_iter()
                    .map(Dynamic::from)
                    .collect::<Array>()
                    .into(),
            );
            out.insert(
                "rewards".into(),
                g.rewards
                    .into_iter()
                    .map(Dynamic::from_float)
                    .collect::<Array>()
                    .into(),
            );
            out.insert("final_reward".into(), Dynamic::from_float(g.final_reward));
            out.insert("total".into(), Dynamic::from_float(ret));
            out.insert(
                "outcomes".into(),
                g.outcomes
                    .iter()
                    .map(|o| Dynamic::from(outcome_to_map(o)))
                    .collect::<Array>()
                    .into(),
            );
            Ok(out)
        })
    };
    r.engine.register_fn("play", play.clone());
    r.engine.register_fn(
        "play",
        move |t: &mut HockeySequential, pol: Dynamic| -> RResult<Map> { play(t, pol, Map::new()) },
    );
    r.doc(
        "play",
        "t.play(step_policy, #{ seed }) -> #{ contexts, thetas, rewards, final_reward, total, outcomes }",
        "one game of three strikes with theta_k drawn from the per-step policy at context s_k",
    );

    r.engine
        .register_fn("mirrored_theta", |t: &mut Tetherball| -> Vector {
            t.mirrored_theta()
        });
    r.doc(
        "mirrored_theta",
        "t.mirrored_theta() -> Vector",
        "tetherball: the demonstration mirrored (hits from the other side, winds the other way)",
    );
}
