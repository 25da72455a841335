//! Bindings of the simulated tasks: the constructors `hockey_target`,
//! `hockey_sequential` and `tetherball`, whose scene options come from the
//! tables in `options.rs`, and the methods every simulated task has
//! (`param_names`, `demo_theta`, `sample_context(#{ seed })`, `rollout`,
//! `initial_policy`, `render`, `animate`) registered once per task type.
//! Tetherball's `mirrored_theta` is here too; the sequential game's own
//! methods are in `sequential.rs`.

use super::super::core::{guard, vector, Opts, RResult, Registrar, ScriptEnv};
use super::options::{self, option_docs, read_options};
use super::outcome::{outcome_from_map, outcome_to_map};
use crate::math::Vector;
use crate::plot::scenes::{self, SceneKind, Zones};
use crate::policy::linear_gaussian::LinearGaussian;
use crate::primitives::trajectory::Trajectory;
use crate::sandbox::Access;
use crate::task::hockey::{HockeyOptions, HockeySequential, HockeyTarget};
use crate::task::tetherball::{TetherOptions, Tetherball};
use crate::task::{Outcome, Task};
use rhai::{Array, Dynamic, ImmutableString, Map};

/// `std` from an options map: a number or one number per θ entry.
pub(super) fn std_of(o: &Opts, default: f64) -> RResult<Vec<f64>> {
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
pub(super) trait SimTask: Task + Clone + Send + Sync + 'static {
    fn policy(&self, std: &[f64]) -> crate::Result<LinearGaussian>;
    fn demo(&self) -> Vector;
    fn scene(&self, o: &Outcome) -> SceneKind;
}

fn first_xy(o: &Outcome, name: &str) -> Option<(f64, f64)> {
    o.path(name)
        .filter(|m| m.nrows() > 0 && m.ncols() >= 3)
        .map(|m| (m[(0, 1)], m[(0, 2)]))
}

impl SimTask for HockeyTarget {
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

impl SimTask for HockeySequential {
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

impl SimTask for Tetherball {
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
fn register_common<T: SimTask>(r: &mut Registrar, env: &ScriptEnv) {
    r.overload("name", |t: &mut T| -> String { t.name() });
    r.overload("context_dim", |t: &mut T| -> i64 { t.context_dim() as i64 });
    r.overload("param_dim", |t: &mut T| -> i64 { t.param_dim() as i64 });
    r.overload("param_names", |t: &mut T| -> Array {
        t.param_names().into_iter().map(Dynamic::from).collect()
    });
    r.overload("demo_theta", |t: &mut T| -> Vector { t.demo() });
    let env1 = env.clone();
    r.overload(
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
    r.overload("sample_context", move |t: &mut T| -> RResult<Vector> {
        guard(|| {
            let mut rng = crate::rng::from_seed(env2.next_seed());
            Ok(t.sample_context(&mut rng))
        })
    });
    r.overload(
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
    r.overload(
        "initial_policy",
        |t: &mut T, m: Map| -> RResult<LinearGaussian> {
            guard(|| {
                let o = Opts::new(&m, "initial_policy", &["std"])?;
                Ok(t.policy(&std_of(&o, 0.05)?)?)
            })
        },
    );
    r.overload("initial_policy", |t: &mut T| -> RResult<LinearGaussian> {
        guard(|| Ok(t.policy(&[0.05])?))
    });
    let files = env.clone();
    r.overload(
        "render",
        move |t: &mut T, outcome: Map, path: ImmutableString| -> RResult<()> {
            guard(|| {
                let file = files.gate("render", &path, Access::Write)?;
                let o = outcome_from_map(&outcome, "render")?;
                Ok(scenes::render(&o, &t.scene(&o), file)?)
            })
        },
    );
    let files = env.clone();
    let animate = move |t: &mut T, outcome: Map, path: ImmutableString, m: Map| -> RResult<()> {
        guard(|| {
            let file = files.gate("animate", &path, Access::Write)?;
            let opts = Opts::new(&m, "animate", &["frames", "delay"])?;
            let frames = opts.usize("frames", 60)?;
            let delay = opts.usize("delay", 50)?.min(10_000) as u32;
            let o = outcome_from_map(&outcome, "animate")?;
            Ok(scenes::animate(&o, &t.scene(&o), file, frames, delay)?)
        })
    };
    r.overload("animate", animate.clone());
    r.overload(
        "animate",
        move |t: &mut T, outcome: Map, path: ImmutableString| -> RResult<()> {
            animate(t, outcome, path, Map::new())
        },
    );
}

/// Register a constructor `name(#{ options })` and `name()` whose options are
/// the rows of `tables`, documented with their defaults.
fn constructor<O, T>(
    r: &mut Registrar,
    name: &'static str,
    type_name: &str,
    help: &str,
    tables: &'static [&'static [options::SceneOption<O>]],
    defaults: fn() -> O,
    build: fn(O) -> crate::Result<T>,
) where
    O: 'static,
    T: Clone + Send + Sync + 'static,
{
    r.func(
        name,
        &format!("{name}(#{{ options }}) -> {type_name}"),
        help,
        move |m: Map| -> RResult<T> {
            guard(|| Ok(build(read_options(&m, name, tables, defaults())?)?))
        },
    )
    .with_options(option_docs(tables, &defaults()));
    r.overload(name, move || -> RResult<T> {
        guard(|| Ok(build(defaults())?))
    });
}

/// Register the task constructors and the methods of every simulated task.
pub(super) fn register(r: &mut Registrar) {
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

    const HOCKEY_TARGET: &[&[options::SceneOption<HockeyOptions>]] = &[options::HOCKEY];
    const HOCKEY_SEQUENTIAL: &[&[options::SceneOption<HockeyOptions>]] =
        &[options::HOCKEY, options::ZONES];
    const TETHERBALL: &[&[options::SceneOption<TetherOptions>]] = &[options::TETHERBALL];
    constructor(
        r,
        "hockey_target",
        "HockeyTarget",
        "robot hockey target shooting: s = [b_x, b_y, d*], theta = the strike DMP's joint goals, final velocities, tau; R = -min|x_t - b| - |d_T - d*|",
        HOCKEY_TARGET,
        HockeyOptions::default,
        HockeyTarget::new,
    );
    constructor(
        r,
        "hockey_sequential",
        "HockeySequential",
        "three strikes per game: step context = target puck [x, y], step theta = DMP joint goals, step reward -min|control - target|, final reward = zone 1/2/3 (0 outside); as a Task: the 3 theta stacked",
        HOCKEY_SEQUENTIAL,
        HockeyOptions::sequential,
        HockeySequential::new,
    );
    constructor(
        r,
        "tetherball",
        "Tetherball",
        "Barrett WAM tetherball: theta = swing-in goals, hitting goals, hitting tau; R = mean winding speed of the ball about the pole over `window` s after the hit (rad/s), o.direction says which way",
        TETHERBALL,
        TetherOptions::default,
        Tetherball::new,
    );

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
    r.func(
        "demonstrate",
        "h.demonstrate([theta, ...]) -> array of trajectory",
        "hockey_target: the joint paths the strikes of these theta command (for promp_fit); h.rollout_trajectory runs them as rollout runs theta",
        |t: &mut HockeyTarget, thetas: Array| -> RResult<Array> {
            guard(|| {
                let ths = thetas
                    .iter()
                    .enumerate()
                    .map(|(i, d)| vector(d, &format!("demonstrate: theta {i}")))
                    .collect::<RResult<Vec<_>>>()?;
                Ok(t.demonstrate(&ths)?.into_iter().map(Dynamic::from).collect())
            })
        },
    );
    r.func(
        "rollout_trajectory",
        "h.rollout_trajectory(s, traj) -> map",
        "hockey_target: execute a joint trajectory (a ProMP sample) as a strike in context s; the outcome map of rollout, with o.control_final = [x, y]",
        |t: &mut HockeyTarget, s: Dynamic, traj: Trajectory| -> RResult<Map> {
            guard(|| {
                let s = vector(&s, "rollout_trajectory: the context s")?;
                Ok(outcome_to_map(&t.rollout_trajectory(&s, &traj)?))
            })
        },
    );
    r.func(
        "mirrored_theta",
        "t.mirrored_theta() -> Vector",
        "tetherball: the demonstration mirrored (hits from the other side, winds the other way)",
        |t: &mut Tetherball| -> RResult<Vector> { guard(|| Ok(t.mirrored_theta()?)) },
    );
    r.func(
        "mirror",
        "t.mirror(theta) -> Vector",
        "tetherball: the mirror image of θ across the plane of the pole, the ball and the base (the goals of joints whose axes lie in that plane negated: the same stroke from the other side, winding the other way at the same speed)",
        |t: &mut Tetherball, th: Dynamic| -> RResult<Vector> {
            guard(|| Ok(t.mirror(&vector(&th, "tetherball.mirror: theta")?)?))
        },
    );
}
