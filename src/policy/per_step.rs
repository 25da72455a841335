//! Per-step policies of a sequential task (Daniel et al. 2013): one
//! linear-Gaussian π_k(θ|s) per decision step k, as one [`Policy`] whose
//! context is the step's context with the step index appended, [s, k].
//!
//! [`SharedStep`] is the other option: one linear-Gaussian over [s, k] for
//! every step.
//!
//! Why one policy object with k in the context rather than K loose policies:
//! the learning loop, checkpoints, `evaluate` and saved files all handle one
//! `Policy`; appending k keeps the trait as it is (a learner of episodic tasks
//! never sees a per-step policy, and a per-step policy refuses a k outside
//! 0..K with a clear error).

use super::linear_gaussian::LinearGaussian;
use super::Policy;
use crate::error::{Error, Result};
use crate::math::Vector;
use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// One linear-Gaussian per decision step; context [s, k].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "PerStepData", into = "PerStepData")]
pub struct PerStep {
    steps: Vec<LinearGaussian>,
}

/// The serialised form of a [`PerStep`] (checked when read back).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PerStepData {
    /// π_k for k = 0 .. K−1.
    pub steps: Vec<LinearGaussian>,
}

impl TryFrom<PerStepData> for PerStep {
    type Error = Error;
    fn try_from(d: PerStepData) -> Result<Self> {
        PerStep::new(d.steps)
    }
}

impl From<PerStep> for PerStepData {
    fn from(p: PerStep) -> Self {
        PerStepData { steps: p.steps }
    }
}

impl PerStep {
    /// Per-step policies; all steps must share the context and θ dimensions.
    pub fn new(steps: Vec<LinearGaussian>) -> Result<Self> {
        let Some(first) = steps.first() else {
            return Err(Error::invalid(
                "per-step policies need at least one step's policy",
            ));
        };
        for (k, p) in steps.iter().enumerate() {
            if p.dim() != first.dim() || p.context_dim() != first.context_dim() {
                return Err(Error::invalid(format!(
                    "the per-step policies must share their dimensions: step 0's policy has θ of dimension {} and contexts of {}, step {k}'s {} and {}",
                    first.dim(),
                    first.context_dim(),
                    p.dim(),
                    p.context_dim()
                )));
            }
        }
        Ok(PerStep { steps })
    }

    /// The same policy for each of `horizon` steps.
    pub fn repeated(policy: &LinearGaussian, horizon: usize) -> Result<Self> {
        // K copies of the step policy (its Σ, Cholesky factor, mean and
        // gain): refused before allocating when K is absurd (2³² steps).
        let d = policy.dim();
        let per_copy = 2 * d * d + d * (policy.context_dim() + 2);
        crate::memory::check(
            &format!("per_step({horizon} steps)"),
            &[horizon, per_copy.max(1)],
            8,
        )?;
        PerStep::new(vec![policy.clone(); horizon])
    }

    /// The number of steps K.
    pub fn horizon(&self) -> usize {
        self.steps.len()
    }

    /// π_k.
    pub fn step(&self, k: usize) -> Result<&LinearGaussian> {
        self.steps.get(k).ok_or_else(|| {
            Error::invalid(format!(
                "step {k} is past the per-step policies' horizon {}",
                self.steps.len()
            ))
        })
    }

    /// All π_k in order.
    pub fn steps(&self) -> &[LinearGaussian] {
        &self.steps
    }

    /// The step's own context dimension (without k).
    pub fn step_context_dim(&self) -> usize {
        self.steps[0].context_dim()
    }

    /// [s, k] as the step index and the step's context.
    fn split<'a>(&self, s: &'a Vector) -> Result<(usize, nalgebra::DVectorView<'a, f64>)> {
        let d = self.step_context_dim();
        if s.len() != d + 1 {
            return Err(Error::invalid(format!(
                "per-step policies take [s, k]: a {d}-D step context and the step index, got {} numbers",
                s.len()
            )));
        }
        let k = s[d];
        if !(k >= 0.0 && k.fract() == 0.0 && (k as usize) < self.steps.len()) {
            return Err(Error::invalid(format!(
                "the step index (last context entry) must be an integer in 0..{}, got {k}",
                self.steps.len()
            )));
        }
        Ok((k as usize, s.rows(0, d)))
    }

    /// The context [s, k] a per-step policy takes.
    pub fn context(s: &Vector, k: usize) -> Vector {
        let mut c = Vector::zeros(s.len() + 1);
        c.rows_mut(0, s.len()).copy_from(s);
        c[s.len()] = k as f64;
        c
    }
}

impl Policy for PerStep {
    fn context_dim(&self) -> usize {
        self.step_context_dim() + 1
    }
    fn dim(&self) -> usize {
        self.steps[0].dim()
    }
    fn mean(&self, s: &Vector) -> Result<Vector> {
        let (k, s) = self.split(s)?;
        self.steps[k].mean(&s.into_owned())
    }
    fn sample(&self, s: &Vector, rng: &mut Rng) -> Result<Vector> {
        let (k, s) = self.split(s)?;
        self.steps[k].sample(&s.into_owned(), rng)
    }
    fn log_density(&self, s: &Vector, theta: &Vector) -> Result<f64> {
        let (k, s) = self.split(s)?;
        self.steps[k].log_density(&s.into_owned(), theta)
    }
    crate::policy_plumbing!("per_step");
}

/// One linear-Gaussian shared by all K decision steps, with the step index in
/// its context: π(θ | [s, k]) (the option of sequential REPS that fits one
/// policy to every step's samples; its features of [s, k] say how the step
/// enters, e.g. `quadratic` lets k scale the gain on s).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SharedStepData", into = "SharedStepData")]
pub struct SharedStep {
    policy: LinearGaussian,
    horizon: usize,
}

/// The serialised form of a [`SharedStep`].
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SharedStepData {
    /// π(θ | [s, k]).
    pub policy: LinearGaussian,
    /// K.
    pub horizon: usize,
}

impl TryFrom<SharedStepData> for SharedStep {
    type Error = Error;
    fn try_from(d: SharedStepData) -> Result<Self> {
        SharedStep::new(d.policy, d.horizon)
    }
}

impl From<SharedStep> for SharedStepData {
    fn from(p: SharedStep) -> Self {
        SharedStepData {
            policy: p.policy,
            horizon: p.horizon,
        }
    }
}

impl SharedStep {
    /// `policy` over [s, k] (context_dim = the step's + 1) for `horizon` steps.
    pub fn new(policy: LinearGaussian, horizon: usize) -> Result<Self> {
        if horizon == 0 {
            return Err(Error::invalid("a shared step policy needs horizon ≥ 1"));
        }
        if policy.context_dim() == 0 {
            return Err(Error::invalid(
                "a shared step policy takes [s, k]: its context_dim must be the step's context dimension + 1 (the step index)",
            ));
        }
        Ok(SharedStep { policy, horizon })
    }

    /// The number of steps K.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// π(θ | [s, k]).
    pub fn policy(&self) -> &LinearGaussian {
        &self.policy
    }

    /// The step's own context dimension (without k).
    pub fn step_context_dim(&self) -> usize {
        self.policy.context_dim() - 1
    }

    fn check(&self, s: &Vector) -> Result<()> {
        let d = self.step_context_dim();
        let k = s.get(d).copied().unwrap_or(f64::NAN);
        if s.len() != d + 1 || !(k >= 0.0 && k.fract() == 0.0 && (k as usize) < self.horizon) {
            return Err(Error::invalid(format!(
                "a shared step policy takes [s, k] with a {d}-D s and an integer k in 0..{}, got {:?}",
                self.horizon,
                s.as_slice()
            )));
        }
        Ok(())
    }
}

impl Policy for SharedStep {
    fn context_dim(&self) -> usize {
        self.policy.context_dim()
    }
    fn dim(&self) -> usize {
        self.policy.dim()
    }
    fn mean(&self, s: &Vector) -> Result<Vector> {
        self.check(s)?;
        self.policy.mean(s)
    }
    fn sample(&self, s: &Vector, rng: &mut Rng) -> Result<Vector> {
        self.check(s)?;
        self.policy.sample(s, rng)
    }
    fn log_density(&self, s: &Vector, theta: &Vector) -> Result<f64> {
        self.check(s)?;
        self.policy.log_density(s, theta)
    }
    crate::policy_plumbing!("shared_step");
}

/// The shape of a policy that plays decision steps: (K, the step's context
/// dimension, dim θ) for [`PerStep`] and [`SharedStep`], None for any other.
pub fn step_shape(p: &dyn Policy) -> Option<(usize, usize, usize)> {
    if let Some(ps) = super::downcast::<PerStep>(p) {
        return Some((ps.horizon(), ps.step_context_dim(), ps.dim()));
    }
    super::downcast::<SharedStep>(p).map(|sh| (sh.horizon(), sh.step_context_dim(), sh.dim()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::features::Features;
    use crate::math::Matrix;

    #[test]
    fn each_step_answers_with_its_own_policy() {
        let p0 = LinearGaussian::from_mean(
            Vector::from_vec(vec![1.0]),
            Matrix::identity(1, 1),
            1,
            Features::Linear,
        )
        .unwrap();
        let p1 = LinearGaussian::from_mean(
            Vector::from_vec(vec![-2.0]),
            Matrix::identity(1, 1) * 4.0,
            1,
            Features::Linear,
        )
        .unwrap();
        let ps = PerStep::new(vec![p0.clone(), p1.clone()]).unwrap();
        let s = Vector::from_vec(vec![0.3]);
        assert_eq!(
            ps.mean(&PerStep::context(&s, 1)).unwrap(),
            p1.mean(&s).unwrap()
        );
        let th = Vector::from_vec(vec![0.5]);
        assert_eq!(
            ps.log_density(&PerStep::context(&s, 0), &th).unwrap(),
            p0.log_density(&s, &th).unwrap()
        );
        assert!(ps.mean(&PerStep::context(&s, 2)).is_err());
        assert!(ps.mean(&Vector::from_vec(vec![0.3, 0.5])).is_err());
        assert!(ps.mean(&s).is_err());
        let back: PerStep = serde_json::from_value(ps.to_json().unwrap()).unwrap();
        assert_eq!(back, ps);
        let other = LinearGaussian::from_mean(
            Vector::zeros(2),
            Matrix::identity(2, 2),
            1,
            Features::Linear,
        )
        .unwrap();
        assert!(PerStep::new(vec![p0, other]).is_err());
        assert!(PerStep::new(vec![]).is_err());
    }
}
