//! The sequential hockey game's own methods: `horizon`, `step`,
//! `final_reward`, `zones` and `initial_step_policy` (a game is played by the
//! generic `play` of `script::learn::sequential`).

use super::super::core::{count, err, guard, vector, Opts, RResult, Registrar};
use super::outcome::outcome_to_map;
use super::simulated::std_of;
use crate::policy::linear_gaussian::LinearGaussian;
use crate::task::hockey::HockeySequential;
use crate::task::SequentialTask;
use rhai::{Array, Dynamic, Map};

/// Register the sequential game's methods.
pub(super) fn register(r: &mut Registrar) {
    r.overload("horizon", |t: &mut HockeySequential| -> i64 {
        t.horizon() as i64
    });
    r.doc(
        "horizon",
        "t.horizon() -> int",
        "number of strikes per game (3)",
    );
    r.overload(
        "step",
        |t: &mut HockeySequential, k: Dynamic, s: Dynamic, theta: Dynamic| -> RResult<Map> {
            guard(|| {
                let k = count(&k, "step: k")?;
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
    r.overload(
        "final_reward",
        |t: &mut HockeySequential, s: Dynamic| -> RResult<f64> {
            guard(|| {
                let s = vector(&s, "final_reward: s")?;
                // The trait's final_reward answers 0 for a wrong length.
                if s.len() != 2 || s.iter().any(|x| !x.is_finite()) {
                    return Err(err(format!(
                        "final_reward: s must be the target puck's finite position [x, y], got {} entries",
                        s.len()
                    )));
                }
                Ok(t.final_reward(&s))
            })
        },
    );
    r.doc(
        "final_reward",
        "t.final_reward(s) -> float",
        "the zone (1, 2, 3; 0 outside) of target puck position s",
    );
    r.overload("zones", |t: &mut HockeySequential| -> Map {
        let o = t.rig().options();
        let floats = |xs: &[f64]| -> Array { xs.iter().map(|x| Dynamic::from_float(*x)).collect() };
        let mut m = Map::new();
        m.insert("radii".into(), floats(&o.zones).into());
        m.insert("depth".into(), Dynamic::from_float(o.zone_depth));
        m.insert(
            "sector".into(),
            floats(&[o.zone_sector.0, o.zone_sector.1]).into(),
        );
        m.insert(
            "target_mass".into(),
            Dynamic::from_float(o.scene.target_mass),
        );
        m
    });
    r.doc(
        "zones",
        "t.zones() -> #{ radii, depth, sector, target_mass }",
        "the game's zones: inner radii of zones 1, 2, 3 from the robot base (m), their radial depth (m), the angular sector [from, to] (rad), and the target puck's mass (kg); zone 3 lies beyond one strike's reach",
    );
    let step_policy = |t: &mut HockeySequential, m: Map| -> RResult<LinearGaussian> {
        guard(|| {
            let o = Opts::new(&m, "initial_step_policy", &["std"])?;
            Ok(t.initial_step_policy(&std_of(&o, 0.05)?)?)
        })
    };
    r.overload("initial_step_policy", step_policy);
    r.overload(
        "initial_step_policy",
        move |t: &mut HockeySequential| -> RResult<LinearGaussian> { step_policy(t, Map::new()) },
    );
    r.doc(
        "initial_step_policy",
        "t.initial_step_policy(#{ std: 0.05 }) -> LinearGaussian",
        "per-strike policy N(demo joint goals, std^2 I) over a 2-D context (for play and seq_reps, which copies it per strike)",
    );
}
