//! Sequential tasks a script defines with closures,
//! `sequential_task(#{ name, horizon, context_dim, param_dim, initial_context,
//! step, final_reward })`, and the built-in LQ chain (`lq_chain(#{ ... })`).
//!
//! Like `task(#{ ... })` (see `defined.rs`), the closures are bound to the
//! calling engine and AST for one `learn`/`evaluate`/`play` call
//! ([`ScriptSeqTask`]), which implements [`SequentialTask`] (the decision
//! steps, for per-step policies) and [`Task`] (the episodic face: the K θ
//! stacked, R = Σ r_k + R_{K+1}), so both sequential and episodic learners run
//! on the same task. Closures draw rand()/randn() from the episode's stream.

use super::super::core::{err, type_name, vector, with_thread_rng, Opts, RResult};
use super::outcome::outcome_of;
use crate::math::Vector;
use crate::rng::Rng;
use crate::task::{Outcome, SequentialTask, StepOutcome, Task};
use rand::RngCore;
use rhai::{Dynamic, Engine, FnPtr, Map, AST};
use std::sync::Arc;

/// The parts of a script-defined sequential task.
#[derive(Clone)]
pub struct ScriptSeqSpec {
    pub(super) name: String,
    pub(super) horizon: usize,
    pub(super) context_dim: usize,
    pub(super) param_dim: usize,
    initial_context: FnPtr,
    step: FnPtr,
    final_reward: Option<FnPtr>,
}

impl ScriptSeqSpec {
    /// The episodic face's θ dimension: K · the step's.
    pub(super) fn stacked_dim(&self) -> usize {
        self.horizon * self.param_dim
    }
}

/// A script-defined sequential task bound to an engine and AST for one call.
pub struct ScriptSeqTask<'e> {
    pub(super) engine: &'e Engine,
    pub(super) ast: Arc<AST>,
    pub(super) spec: ScriptSeqSpec,
}

impl ScriptSeqTask<'_> {
    fn call(&self, f: &FnPtr, args: Vec<Dynamic>, seed: u64, what: &str) -> crate::Result<Dynamic> {
        with_thread_rng(crate::rng::from_seed(seed), || {
            f.call::<Dynamic>(self.engine, &self.ast, args)
        })
        .map_err(|e| crate::Error::invalid(format!("the {what} closure failed: {e}")))
    }

    fn context_of(&self, d: &Dynamic, what: &str) -> crate::Result<Vector> {
        let v = vector(d, what).map_err(|e| crate::Error::invalid(e.to_string()))?;
        if v.len() != self.spec.context_dim || v.iter().any(|x| !x.is_finite()) {
            return Err(crate::Error::invalid(format!(
                "{what} must be {} finite numbers (context_dim), got {:?}",
                self.spec.context_dim,
                v.as_slice()
            )));
        }
        Ok(v)
    }

    fn try_initial(&self, rng: &mut Rng) -> crate::Result<Vector> {
        let d = self.call(
            &self.spec.initial_context,
            vec![],
            rng.next_u64(),
            "initial_context",
        )?;
        self.context_of(&d, "the initial_context closure's result")
    }
}

impl SequentialTask for ScriptSeqTask<'_> {
    fn horizon(&self) -> usize {
        self.spec.horizon
    }
    fn step_context_dim(&self) -> usize {
        self.spec.context_dim
    }
    fn step_param_dim(&self) -> usize {
        self.spec.param_dim
    }
    fn initial_context(&self, rng: &mut Rng) -> Vector {
        // Infallible face: NaNs mark a failed closure, and `step` refuses them.
        self.try_initial(rng)
            .unwrap_or_else(|_| Vector::from_element(self.spec.context_dim, f64::NAN))
    }
    fn try_initial_context(&self, rng: &mut Rng) -> crate::Result<Vector> {
        self.try_initial(rng)
    }
    fn step(
        &self,
        k: usize,
        s: &Vector,
        theta: &Vector,
        rng: &mut Rng,
    ) -> crate::Result<StepOutcome> {
        if k >= self.spec.horizon {
            return Err(crate::Error::invalid(format!(
                "step {k} is past the horizon {}",
                self.spec.horizon
            )));
        }
        self.context_of(&Dynamic::from(s.clone()), "a step's context")?;
        if theta.len() != self.spec.param_dim {
            return Err(crate::Error::invalid(format!(
                "a step's θ has dimension {}, the task expects param_dim = {}",
                theta.len(),
                self.spec.param_dim
            )));
        }
        let d = self.call(
            &self.spec.step,
            vec![
                Dynamic::from_int(k as i64),
                Dynamic::from(s.clone()),
                Dynamic::from(theta.clone()),
            ],
            rng.next_u64(),
            "step",
        )?;
        let Some(m) = d.clone().try_cast::<Map>() else {
            return Err(crate::Error::invalid(format!(
                "the step closure must return #{{ reward, next }}, got {}",
                type_name(&d)
            )));
        };
        let next = m.get("next").ok_or_else(|| {
            crate::Error::invalid("the step closure's map needs `next` (the next context)")
        })?;
        let next = self.context_of(next, "the step closure's `next`")?;
        let mut outcome_map = m.clone();
        outcome_map.remove("next");
        let outcome: Outcome = outcome_of(Dynamic::from_map(outcome_map))?;
        Ok(StepOutcome {
            reward: outcome.reward,
            next_context: next,
            outcome,
        })
    }
    fn final_reward(&self, s: &Vector) -> f64 {
        self.try_final_reward(s).unwrap_or(f64::NAN)
    }
    fn try_final_reward(&self, s: &Vector) -> crate::Result<f64> {
        let Some(f) = &self.spec.final_reward else {
            return Ok(0.0);
        };
        // The final reward is a function of the state alone: no randomness.
        let d = self.call(f, vec![Dynamic::from(s.clone())], 0, "final_reward")?;
        let r = d
            .as_float()
            .or_else(|_| d.as_int().map(|i| i as f64))
            .map_err(|t| {
                crate::Error::invalid(format!(
                    "the final_reward closure must return a number, got {t}"
                ))
            })?;
        Ok(r)
    }
}

impl Task for ScriptSeqTask<'_> {
    fn name(&self) -> String {
        self.spec.name.clone()
    }
    fn context_dim(&self) -> usize {
        self.spec.context_dim
    }
    fn param_dim(&self) -> usize {
        self.spec.stacked_dim()
    }
    fn sample_context(&self, rng: &mut Rng) -> Vector {
        self.initial_context(rng)
    }
    fn try_sample_context(&self, rng: &mut Rng) -> crate::Result<Vector> {
        self.try_initial(rng)
    }
    /// The episodic face: θ = [θ_1; …; θ_K], R = Σ r_k + R_{K+1}.
    fn rollout(&self, s: &Vector, theta: &Vector, rng: &mut Rng) -> crate::Result<Outcome> {
        if theta.len() != self.spec.stacked_dim() {
            return Err(crate::Error::invalid(format!(
                "{}: the episodic θ stacks {} steps of {} ({}), got {}",
                self.spec.name,
                self.spec.horizon,
                self.spec.param_dim,
                self.spec.stacked_dim(),
                theta.len()
            )));
        }
        let n = self.spec.param_dim;
        let mut s = s.clone();
        let mut out = Outcome::default();
        let mut total = 0.0;
        for k in 0..self.spec.horizon {
            let th = theta.rows(k * n, n).into_owned();
            let st = self.step(k, &s, &th, rng)?;
            total += st.reward;
            out.terms.push((format!("step_reward{}", k + 1), st.reward));
            s = st.next_context;
        }
        let fin = self.try_final_reward(&s)?;
        out.terms.push(("final_reward".into(), fin));
        out.reward = total + fin;
        Ok(out)
    }
    fn as_sequential(&self) -> Option<&dyn SequentialTask> {
        Some(self)
    }
}

/// `sequential_task(#{ ... })`.
pub(super) fn script_seq_task(m: &Map) -> RResult<ScriptSeqSpec> {
    let o = Opts::new(
        m,
        "sequential_task",
        &[
            "name",
            "horizon",
            "context_dim",
            "param_dim",
            "initial_context",
            "step",
            "final_reward",
        ],
    )?;
    let need = |key: &str, what: &str| -> RResult<usize> {
        let v = o.usize_opt(key)?.ok_or_else(|| {
            err(format!(
                "sequential_task: option `{key}` ({what}) is required"
            ))
        })?;
        if v == 0 {
            return Err(err(format!("sequential_task: `{key}` must be at least 1")));
        }
        Ok(v)
    };
    let horizon = need("horizon", "the number of decision steps K")?;
    let context_dim = need("context_dim", "the dimension of a step's context")?;
    let param_dim = need("param_dim", "the dimension of a step's θ")?;
    let fnptr = |key: &str| -> RResult<Option<FnPtr>> {
        match o.get(key) {
            None => Ok(None),
            Some(d) => d.clone().try_cast::<FnPtr>().map(Some).ok_or_else(|| {
                err(format!(
                    "sequential_task: option `{key}` must be a closure, got {}",
                    type_name(d)
                ))
            }),
        }
    };
    let initial_context = fnptr("initial_context")?.ok_or_else(|| {
        err("sequential_task: option `initial_context` (a closure || [...] drawing s_1) is required")
    })?;
    let step = fnptr("step")?.ok_or_else(|| {
        err("sequential_task: option `step` (a closure |k, s, theta| #{ reward, next }) is required")
    })?;
    Ok(ScriptSeqSpec {
        name: o
            .string_opt("name")?
            .unwrap_or_else(|| "sequential_task".into()),
        horizon,
        context_dim,
        param_dim,
        initial_context,
        step,
        final_reward: fnptr("final_reward")?,
    })
}
