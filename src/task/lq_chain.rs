//! A linear-quadratic chain with a known optimal sequential policy, for
//! testing sequential learners: K decision steps moving a point s ∈ ℝᵈ,
//!   s_{k+1} = s_k + θ_k,   r_k = −ρ ‖θ_k‖²,   R_{K+1} = −q ‖s_{K+1}‖²,
//! s_1 uniform in [−1, 1]ᵈ. The Riccati recursion (scalar here, since every
//! matrix is a multiple of I) gives the optimum: P_{K+1} = q,
//!   θ*_k = −L_k s_k with L_k = P_{k+1} / (ρ + P_{k+1}),
//!   P_k = ρ P_{k+1} / (ρ + P_{k+1}),
//! the optimal value V*_k(s) = −P_k ‖s‖² and the optimal expected return
//! −P_1 E‖s_1‖² = −P_1 d / 3. Its plain [`Task`] face stacks the K θ_k.

use super::{Outcome, SequentialTask, StepOutcome, Task};
use crate::error::{Error, Result};
use crate::math::Vector;
use crate::rng::Rng;
use rand::Rng as _;

/// The LQ chain (cheap to clone).
#[derive(Clone, Debug, PartialEq)]
pub struct LqChain {
    dim: usize,
    horizon: usize,
    rho: f64,
    q: f64,
}

impl LqChain {
    /// A chain in `dim` dimensions with `horizon` steps, control cost ρ and
    /// final cost q.
    pub fn new(dim: usize, horizon: usize, rho: f64, q: f64) -> Result<Self> {
        if dim == 0 || horizon == 0 {
            return Err(Error::invalid(format!(
                "lq_chain needs dim ≥ 1 and horizon ≥ 1, got dim {dim}, horizon {horizon}"
            )));
        }
        if !(rho.is_finite() && rho > 0.0 && q.is_finite() && q > 0.0) {
            return Err(Error::invalid(format!(
                "lq_chain needs positive costs rho and q, got rho {rho}, q {q}"
            )));
        }
        Ok(LqChain {
            dim,
            horizon,
            rho,
            q,
        })
    }

    /// P_1 … P_{K+1} of the Riccati recursion.
    pub fn riccati(&self) -> Vec<f64> {
        let mut p = vec![0.0; self.horizon + 1];
        p[self.horizon] = self.q;
        for k in (0..self.horizon).rev() {
            p[k] = self.rho * p[k + 1] / (self.rho + p[k + 1]);
        }
        p
    }

    /// The optimal gains L_k (θ*_k = −L_k s_k), k = 0 … K−1.
    pub fn optimal_gains(&self) -> Vec<f64> {
        let p = self.riccati();
        (0..self.horizon)
            .map(|k| p[k + 1] / (self.rho + p[k + 1]))
            .collect()
    }

    /// The optimal expected return −P_1 d / 3.
    pub fn optimal_return(&self) -> f64 {
        -self.riccati()[0] * self.dim as f64 / 3.0
    }

    fn check(&self, v: &Vector, what: &str) -> Result<()> {
        if v.len() != self.dim || v.iter().any(|x| !x.is_finite()) {
            return Err(Error::invalid(format!(
                "lq_chain: {what} must be {} finite numbers, got {:?}",
                self.dim,
                v.as_slice()
            )));
        }
        Ok(())
    }
}

impl SequentialTask for LqChain {
    fn horizon(&self) -> usize {
        self.horizon
    }
    fn step_context_dim(&self) -> usize {
        self.dim
    }
    fn step_param_dim(&self) -> usize {
        self.dim
    }
    fn initial_context(&self, rng: &mut Rng) -> Vector {
        Vector::from_fn(self.dim, |_, _| rng.random_range(-1.0..=1.0))
    }
    fn step(&self, k: usize, s: &Vector, theta: &Vector, _rng: &mut Rng) -> Result<StepOutcome> {
        if k >= self.horizon {
            return Err(Error::invalid(format!(
                "lq_chain: step {k} is past the horizon {}",
                self.horizon
            )));
        }
        self.check(s, "a step context")?;
        self.check(theta, "a step's θ")?;
        let reward = -self.rho * theta.norm_squared();
        Ok(StepOutcome {
            reward,
            next_context: s + theta,
            outcome: Outcome::from_reward(reward),
        })
    }
    fn final_reward(&self, s: &Vector) -> f64 {
        -self.q * s.norm_squared()
    }
}

impl Task for LqChain {
    fn name(&self) -> String {
        "lq_chain".into()
    }
    fn context_dim(&self) -> usize {
        self.dim
    }
    fn param_dim(&self) -> usize {
        self.dim * self.horizon
    }
    fn sample_context(&self, rng: &mut Rng) -> Vector {
        self.initial_context(rng)
    }
    /// The episodic face: θ = [θ_1; …; θ_K], R = Σ r_k + R_{K+1}.
    fn rollout(&self, s: &Vector, theta: &Vector, rng: &mut Rng) -> Result<Outcome> {
        if theta.len() != self.param_dim() {
            return Err(Error::invalid(format!(
                "lq_chain: θ must hold the {} steps' {} entries each ({}), got {}",
                self.horizon,
                self.dim,
                self.param_dim(),
                theta.len()
            )));
        }
        let mut s = s.clone();
        let mut total = 0.0;
        for k in 0..self.horizon {
            let th = theta.rows(k * self.dim, self.dim).into_owned();
            let st = self.step(k, &s, &th, rng)?;
            total += st.reward;
            s = st.next_context;
        }
        Ok(Outcome::from_reward(total + self.final_reward(&s)))
    }
    fn as_sequential(&self) -> Option<&dyn SequentialTask> {
        Some(self)
    }
}
