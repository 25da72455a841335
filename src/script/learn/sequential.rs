//! Sequential learning in scripts: per-step policies (`per_step`), the
//! sequential REPS learner (`seq_reps`), the generic `play` of any sequential
//! task, and how `learn`/`evaluate` turn their policy argument into per-step
//! policies for a sequential task ([`policy_for`]).

use super::super::core::{err, guard, type_name, Opts, RResult, Registrar, ScriptEnv};
use super::super::tasks::{outcome_to_map, task_arg, with_task};
use super::{features_arg, ml_opts, policy_arg, with_ml_keys, LearnerValue};
use crate::experiment::sequential::sequential_of;
use crate::learn::sequential::SeqReps;
use crate::policy::linear_gaussian::LinearGaussian;
use crate::policy::per_step::{PerStep, SharedStep};
use crate::policy::{check_policy_dims, downcast, Policy};
use crate::task::play::play;
use crate::task::Task;
use rhai::{Array, Dynamic, Map, NativeCallContext};

/// The policy argument of `learn`/`evaluate`/`play` for `task`: an array of
/// linear-Gaussians is one per decision step; a single linear-Gaussian that
/// fits one step of a sequential task (and not its stacked episodic θ) is
/// copied per step; anything else is taken as it is.
pub(crate) fn policy_for(
    env: &ScriptEnv,
    d: &Dynamic,
    task: &dyn Task,
    what: &str,
) -> RResult<Box<dyn Policy>> {
    if let Some(arr) = d.clone().try_cast::<Array>() {
        return Ok(Box::new(per_step_of(&arr, what)?));
    }
    let p = policy_arg(env, d, what)?;
    if let (Some(seq), Some(lg)) = (task.as_sequential(), downcast::<LinearGaussian>(p.as_ref())) {
        let episodic = lg.dim() == task.param_dim() && lg.context_dim() == task.context_dim();
        let one_step =
            check_policy_dims(lg, seq.step_context_dim(), seq.step_param_dim(), "").is_ok();
        if one_step && !episodic {
            return Ok(Box::new(PerStep::repeated(lg, seq.horizon())?));
        }
    }
    Ok(p)
}

fn per_step_of(arr: &Array, what: &str) -> RResult<PerStep> {
    let steps = arr
        .iter()
        .enumerate()
        .map(|(k, d)| {
            d.clone().try_cast::<LinearGaussian>().ok_or_else(|| {
                err(format!(
                    "{what}: per-step policies are linear_gaussian policies, entry {k} is a {}",
                    type_name(d)
                ))
            })
        })
        .collect::<RResult<Vec<_>>>()?;
    Ok(PerStep::new(steps)?)
}

fn make_seq_reps(m: &Map) -> RResult<LearnerValue> {
    let o = Opts::new(m, "seq_reps", &with_ml_keys(&["epsilon", "features"]))?;
    let features = o
        .get("features")
        .map(|d| features_arg(d, "seq_reps: option `features`"))
        .transpose()?;
    Ok(LearnerValue(Box::new(SeqReps::new(
        o.f64("epsilon", 1.0)?,
        features,
        ml_opts(&o)?,
    )?)))
}

fn do_play(
    ctx: &NativeCallContext,
    env: &ScriptEnv,
    t: Dynamic,
    p: Dynamic,
    m: Map,
) -> RResult<Map> {
    let task = task_arg(env, &t)?;
    let o = Opts::new(&m, "play", &["seed", "greedy"])?;
    let seed = env.seed_from(&o, "seed")?;
    let greedy = o.bool("greedy", false)?;
    with_task(ctx.engine(), env, &task, |tk| -> RResult<Map> {
        let Some(steps) = tk.as_sequential() else {
            return Err(err(format!(
                "play: {} is not a sequential task (use rollout for an episodic one)",
                tk.name()
            )));
        };
        let policy = policy_for(env, &p, tk, "play: the policy")?;
        // The loop's own check: horizon and step dimensions must match.
        let Some(seq) = sequential_of(tk, policy.as_ref())? else {
            return Err(err(format!(
                "play: {} plays decision steps and needs a per-step policy: one policy per step ([p1, p2, ...]), a shared_step policy, or one policy over a step's {}-D θ; got a {} policy over θ of dimension {}",
                tk.name(),
                steps.step_param_dim(),
                policy.kind(),
                policy.dim()
            )));
        };
        let mut rng = crate::rng::from_seed(seed);
        let ep = play(seq, policy.as_ref(), greedy, &mut rng, "play")?;
        let mut out = Map::new();
        let mut contexts: Array = ep
            .steps
            .iter()
            .map(|s| Dynamic::from(s.context.clone()))
            .collect();
        if let Some(last) = ep.steps.last() {
            contexts.push(Dynamic::from(last.next_context.clone()));
        }
        out.insert("contexts".into(), contexts.into());
        out.insert(
            "thetas".into(),
            ep.steps
                .iter()
                .map(|s| Dynamic::from(s.theta.clone()))
                .collect::<Array>()
                .into(),
        );
        out.insert(
            "rewards".into(),
            ep.steps
                .iter()
                .map(|s| Dynamic::from_float(s.reward))
                .collect::<Array>()
                .into(),
        );
        out.insert("final_reward".into(), Dynamic::from_float(ep.final_reward));
        out.insert("total".into(), Dynamic::from_float(ep.total()));
        out.insert(
            "outcomes".into(),
            ep.steps
                .iter()
                .map(|s| Dynamic::from(outcome_to_map(&s.outcome)))
                .collect::<Array>()
                .into(),
        );
        Ok(out)
    })
}

/// Register per-step policies, `seq_reps` and `play`.
pub(super) fn register(r: &mut Registrar) {
    r.policy_kind::<PerStep>("PerStep", "per_step");
    r.func(
        "per_step",
        "per_step([p1, p2, ...]) -> PerStep",
        "one linear_gaussian per decision step of a sequential task (what seq_reps learns; its context is [s, k])",
        |a: Array| -> RResult<PerStep> { guard(|| per_step_of(&a, "per_step")) },
    );
    r.func(
        "per_step",
        "per_step(p, horizon) -> PerStep",
        "the policy p copied for each of `horizon` decision steps",
        |p: LinearGaussian, k: i64| -> RResult<PerStep> {
            guard(|| {
                if k < 1 {
                    return Err(err(format!(
                        "per_step: horizon must be at least 1, got {k}"
                    )));
                }
                Ok(PerStep::repeated(&p, k as usize)?)
            })
        },
    );
    r.policy_kind::<SharedStep>("SharedStep", "shared_step");
    r.func(
        "shared_step",
        "shared_step(p, horizon) -> SharedStep",
        "one linear_gaussian over [s, k] (context_dim = the step's + 1; features of [s, k], e.g. \"quadratic\") shared by all `horizon` decision steps: seq_reps fits it to every step's samples at once",
        |p: LinearGaussian, k: i64| -> RResult<SharedStep> {
            guard(|| {
                if k < 1 {
                    return Err(err(format!("shared_step: horizon must be at least 1, got {k}")));
                }
                Ok(SharedStep::new(p, k as usize)?)
            })
        },
    );
    r.func(
        "steps",
        "p.steps() -> array",
        "the per-step policies π_k as linear_gaussian values, k = 0 .. K−1",
        |p: &mut PerStep| -> Array { p.steps().iter().cloned().map(Dynamic::from).collect() },
    );
    r.func(
        "horizon",
        "p.horizon() -> int",
        "the number of decision steps K of per-step policies",
        |p: &mut PerStep| -> i64 { p.horizon() as i64 },
    );
    r.display(
        "p",
        "how a PerStep prints",
        |p: &mut PerStep| {
            format!(
                "PerStep({} steps, dim θ = {}, step context_dim = {})",
                p.horizon(),
                Policy::dim(p),
                p.step_context_dim()
            )
        },
        |p: &mut PerStep| format!("PerStep({} steps)", p.horizon()),
    );
    r.func(
        "seq_reps",
        "seq_reps(#{ epsilon, features, ridge, min_eig, shrink, entropy_loss }) -> Learner",
        "sequential REPS (Daniel et al. 2013): one η_k and V_k(s) = v_kᵀφ(s) per decision step, KL bound epsilon per step (default 1), features of V default to the step policies'; learn(task, [p1, ..] or p, seq_reps(), ...) on a sequential task; stats: eta1.., kl1.., ess1..",
        |m: Map| -> RResult<LearnerValue> { guard(|| make_seq_reps(&m)) },
    );
    r.func(
        "seq_reps",
        "seq_reps() -> Learner",
        "sequential REPS with epsilon = 1",
        || -> RResult<LearnerValue> { guard(|| make_seq_reps(&Map::new())) },
    );
    let env = r.env();
    let play_fn = move |ctx: NativeCallContext, t: Dynamic, p: Dynamic, m: Map| -> RResult<Map> {
        guard(|| do_play(&ctx, &env, t, p, m))
    };
    r.func(
        "play",
        "play(task, policies, #{ seed, greedy }) -> #{ contexts, thetas, rewards, final_reward, total, outcomes }",
        "one episode of a sequential task: θ_k from the per-step policies at s_k (a draw, or the mean with greedy: true); policies: [p1, ..], a PerStep, or one policy copied per step; contexts are s_1 .. s_{K+1}",
        play_fn.clone(),
    );
    let env = r.env();
    r.func(
        "play",
        "play(task, policies) -> map",
        "play with the runtime generator's seed",
        move |ctx: NativeCallContext, t: Dynamic, p: Dynamic| -> RResult<Map> {
            guard(|| do_play(&ctx, &env, t, p, Map::new()))
        },
    );
}
