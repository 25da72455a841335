//! What a runtime knows about the kinds of values the learning core works
//! with: which script types are policies (and how to turn them into
//! `Box<dyn Policy>` and back), which are tasks, and the [`PolicyKinds`] that
//! read saved policies back. Each `Runtime` has its own (no process-wide
//! list), filled by the built-in domains and by a host program through
//! [`Registrar::policy_kind`] and [`Registrar::task_type`]
//! (`Runtime::extend`).

use super::core::{guard, vector, RResult, Registrar};
use crate::math::Vector;
use crate::policy::{downcast, Policy, PolicyKinds};
use crate::task::Task;
use rhai::{Dynamic, Variant};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::sync::Arc;

type PolicyFrom = fn(&Dynamic) -> Option<Box<dyn Policy>>;
type PolicyTo = fn(&dyn Policy) -> Option<Dynamic>;
type TaskFrom = fn(&Dynamic) -> Option<Arc<dyn Task>>;

/// The runtime's registry of policy and task kinds.
#[derive(Clone)]
pub struct ScriptKinds {
    /// The decoders of saved policies (checkpoints, `load`).
    pub policies: PolicyKinds,
    policy_casts: Vec<(String, PolicyFrom, PolicyTo)>,
    task_casts: Vec<(String, TaskFrom)>,
}

impl Default for ScriptKinds {
    fn default() -> Self {
        ScriptKinds {
            policies: PolicyKinds::empty(),
            policy_casts: Vec::new(),
            task_casts: Vec::new(),
        }
    }
}

fn policy_from<T: Policy + Variant + Clone>(d: &Dynamic) -> Option<Box<dyn Policy>> {
    d.read_lock::<T>()
        .map(|p| Box::new(p.clone()) as Box<dyn Policy>)
}

fn policy_to<T: Policy + Variant + Clone>(p: &dyn Policy) -> Option<Dynamic> {
    downcast::<T>(p).map(|x| Dynamic::from(x.clone()))
}

fn task_from<T: Task + Variant + Clone>(d: &Dynamic) -> Option<Arc<dyn Task>> {
    d.read_lock::<T>()
        .map(|t| Arc::new(t.clone()) as Arc<dyn Task>)
}

impl ScriptKinds {
    /// The script value `d` as a policy, if it is one of the known kinds.
    pub fn policy(&self, d: &Dynamic) -> Option<Box<dyn Policy>> {
        self.policy_casts.iter().find_map(|(_, from, _)| from(d))
    }

    /// A policy as a script value of its own script type.
    pub fn value(&self, p: &dyn Policy) -> RResult<Dynamic> {
        self.policy_casts
            .iter()
            .find_map(|(_, _, to)| to(p))
            .ok_or_else(|| {
                super::core::err(format!(
                    "the policy kind \"{}\" has no script type in this runtime (register it with Registrar::policy_kind)",
                    p.kind()
                ))
            })
    }

    /// The script value `d` as a task, if it is one of the registered task types.
    pub fn task(&self, d: &Dynamic) -> Option<Arc<dyn Task>> {
        self.task_casts.iter().find_map(|(_, from)| from(d))
    }

    /// The script names of the policy types, for error messages.
    pub fn policy_types(&self) -> Vec<String> {
        self.policy_casts
            .iter()
            .map(|(n, _, _)| n.clone())
            .collect()
    }

    /// The script names of the task types, for error messages.
    pub fn task_types(&self) -> Vec<String> {
        self.task_casts.iter().map(|(n, _)| n.clone()).collect()
    }
}

/// The context argument of a policy method: `()` for a non-contextual policy.
pub(super) fn context_of(p: &dyn Policy, s: &Dynamic) -> RResult<Vector> {
    let v = if s.is_unit() {
        Vector::zeros(0)
    } else {
        vector(s, "the context")?
    };
    if v.len() != p.context_dim() {
        return Err(super::core::err(format!(
            "expected a context of dimension {}, got {}",
            p.context_dim(),
            v.len()
        )));
    }
    Ok(v)
}

impl Registrar<'_> {
    /// Make the Rust policy kind `T` a script type named `type_name` that
    /// `learn`, `evaluate`, learners' `update`, `save` and `load` accept, read
    /// back from checkpoints under `tag` (what `T::kind` returns). The methods
    /// every policy has (`sample`, `mean`, `log_pdf`, `dim`, `context_dim`,
    /// `kind`) are registered for it here.
    pub fn policy_kind<T: Policy + Variant + Clone + Serialize + DeserializeOwned>(
        &mut self,
        type_name: &str,
        tag: &str,
    ) -> &mut Self {
        self.policy_kind_with::<T>(type_name, tag, true)
    }

    /// [`Registrar::policy_kind`] for a kind whose script `sample` says more
    /// than θ (a mixture also returns the option it drew): the kind registers
    /// its own `sample` overloads; `with_sample = false` leaves them out here.
    pub fn policy_kind_with<T: Policy + Variant + Clone + Serialize + DeserializeOwned>(
        &mut self,
        type_name: &str,
        tag: &str,
        with_sample: bool,
    ) -> &mut Self {
        self.ty::<T>(type_name).saveable::<T>(type_name);
        self.env().with_kinds(|k| {
            k.policies.register::<T>(tag);
            k.policy_casts.retain(|(n, _, _)| n != type_name);
            k.policy_casts
                .push((type_name.to_string(), policy_from::<T>, policy_to::<T>));
        });
        register_policy_methods::<T>(self, type_name, with_sample);
        self
    }

    /// Make the Rust task type `T` (already a script type) acceptable to
    /// `learn`, `evaluate` and the other functions that take a task.
    pub fn task_type<T: Task + Variant + Clone>(&mut self, type_name: &str) -> &mut Self {
        self.env().with_kinds(|k| {
            k.task_casts.retain(|(n, _)| n != type_name);
            k.task_casts.push((type_name.to_string(), task_from::<T>));
        });
        self
    }
}

/// The methods every policy has, through the [`Policy`] trait.
fn register_policy_methods<T: Policy + Variant + Clone>(
    r: &mut Registrar,
    type_name: &str,
    with_sample: bool,
) {
    if with_sample {
        register_sample::<T>(r, type_name);
    }
    register_queries::<T>(r, type_name);
}

/// `p.sample(s)` and `p.sample()`: θ alone.
fn register_sample<T: Policy + Variant + Clone>(r: &mut Registrar, type_name: &str) {
    let env = r.env();
    r.func(
        "sample",
        &format!("p.sample(s) -> Vector  ({type_name})"),
        "a draw θ ~ π(θ|s) from the runtime generator (s = () for a non-contextual policy)",
        move |p: &mut T, s: Dynamic| -> RResult<Vector> {
            guard(|| {
                let s = context_of(p, &s)?;
                Ok(env.with_rng(|g| p.sample(&s, g))?)
            })
        },
    );
    let env = r.env();
    r.func(
        "sample",
        &format!("p.sample() -> Vector  ({type_name})"),
        "a draw θ ~ π(θ) of a non-contextual policy",
        move |p: &mut T| -> RResult<Vector> {
            guard(|| {
                let s = context_of(p, &Dynamic::UNIT)?;
                Ok(env.with_rng(|g| p.sample(&s, g))?)
            })
        },
    );
}

/// `mean`, `log_pdf`, `dim`, `context_dim`, `kind`.
fn register_queries<T: Policy + Variant + Clone>(r: &mut Registrar, type_name: &str) {
    r.func(
        "mean",
        &format!("p.mean(s) -> Vector  ({type_name})"),
        "the mean (greedy) θ for context s",
        |p: &mut T, s: Dynamic| -> RResult<Vector> {
            guard(|| Ok(Policy::mean(p, &context_of(p, &s)?)?))
        },
    );
    r.func(
        "mean",
        &format!("p.mean() -> Vector  ({type_name})"),
        "the mean θ of a non-contextual policy",
        |p: &mut T| -> RResult<Vector> {
            guard(|| Ok(Policy::mean(p, &context_of(p, &Dynamic::UNIT)?)?))
        },
    );
    r.func(
        "log_pdf",
        &format!("p.log_pdf(s, theta) -> float  ({type_name})"),
        "log π(θ|s)",
        |p: &mut T, s: Dynamic, th: Dynamic| -> RResult<f64> {
            guard(|| {
                let s = context_of(p, &s)?;
                let th = vector(&th, "theta")?;
                if th.len() != Policy::dim(p) {
                    return Err(super::core::err(format!(
                        "log_pdf: expected θ of dimension {}, got {}",
                        Policy::dim(p),
                        th.len()
                    )));
                }
                Ok(p.log_density(&s, &th)?)
            })
        },
    );
    r.func(
        "dim",
        &format!("p.dim() -> int  ({type_name})"),
        "the dimension of θ",
        |p: &mut T| -> i64 { Policy::dim(p) as i64 },
    );
    r.func(
        "context_dim",
        &format!("p.context_dim() -> int  ({type_name})"),
        "the dimension of the context s",
        |p: &mut T| -> i64 { Policy::context_dim(p) as i64 },
    );
    r.func(
        "kind",
        &format!("p.kind() -> string  ({type_name})"),
        "the policy's kind, as saved files and checkpoints name it",
        |p: &mut T| -> String { p.kind().to_string() },
    );
}
