//! Sequential REPS (Daniel et al. 2013; algorithms.md §5): one η_k and one
//! value function V_k(s) = v_kᵀφ(s) per decision step k of a finite-horizon
//! sequential task, learned from the steps of whole episodes, and one
//! linear-Gaussian policy per step ([`PerStep`]) fitted by weighted ML — or,
//! as the option, one policy over [s, k] shared by all steps ([`SharedStep`]).
//!
//! The advantage of sample i at step k uses its own observed next context:
//!   A_k^i = r_k^i + V_{k+1}(s_{k+1}^i) − V_k(s_k^i),   V_{K+1} ≡ 0,
//! with the final reward R_{K+1} folded into the last step's reward r_K (the
//! learning loop does this when it records a sequential episode). The joint
//! dual is
//!   g(η, v) = v_1ᵀφ̂_1 + Σ_k [η_k ε + η_k log((1/N_k) Σ_i exp(A_k^i/η_k))].
//!
//! Each step's term is the shared REPS kernel ([`Dual`]) over all of v: its
//! rows d_k^i hold −φ(s_k^i) in block k, +φ(s_{k+1}^i) in block k+1, and (for
//! k = 1) φ̂_1 in block 1, which adds v_1ᵀφ̂_1 because the weights sum to one.
//! The joint value, gradient and Hessian are the sums of the steps'
//! evaluations, each step owning its η_k; [`SeqDual::solve`] runs damped
//! Newton over (η_1..η_K, v). It is a second Newton loop next to
//! [`Dual::solve`]'s (which has one η and HiREPS's ξ): the two should become
//! one solver for any number of temperatures.
//! The constant part of v_k (k > 1) cancels between steps k − 1 and k, so the
//! Hessian is singular along it; the Newton solve adds jitter for that.

use super::samples::Samples;
use super::{Batch, Learner, Stats, UpdateContext};
use crate::error::{Error, Result};
use crate::math::dual::{ess, kl_uniform, Dual};
use crate::math::features::Features;
use crate::math::{Matrix, Vector};
use crate::policy::linear_gaussian::{LinearGaussian, WeightedMl};
use crate::policy::per_step::{PerStep, SharedStep};
use crate::policy::{expect_kind, Policy};
use serde::{Deserialize, Serialize};

/// One decision step's samples, split out of a sequential [`Samples`].
#[derive(Clone, Debug)]
pub struct StepSamples {
    /// The step's contexts s_k (without the step index), N_k × dim s.
    pub contexts: Matrix,
    /// θ_k, N_k × dim θ.
    pub params: Matrix,
    /// r_k (the last step's includes the final reward).
    pub rewards: Vector,
    /// s_{k+1}, N_k × dim s.
    pub next: Matrix,
}

/// Split sequential samples (rows [s_k, k] with next contexts and steps) into
/// K steps' samples; every step must have at least one sample.
pub fn split_steps(samples: &Samples, horizon: usize) -> Result<Vec<StepSamples>> {
    let (Some(next), Some(steps)) = (&samples.next_contexts, &samples.steps) else {
        return Err(Error::invalid(
            "sequential REPS learns from the decision steps of sequential episodes: these samples have no next contexts and steps (learn a sequential task with per-step policies)",
        ));
    };
    let ds = samples.context_dim().saturating_sub(1);
    if samples.context_dim() == 0 || next.ncols() != samples.context_dim() {
        return Err(Error::invalid(format!(
            "sequential samples hold contexts [s, k] and next contexts of the same size, got {} and {} columns",
            samples.context_dim(),
            next.ncols()
        )));
    }
    let mut out = Vec::with_capacity(horizon);
    for k in 0..horizon {
        let rows: Vec<usize> = (0..samples.len()).filter(|&i| steps[i] == k).collect();
        if rows.is_empty() {
            return Err(Error::invalid(format!(
                "sequential REPS needs samples of every step 0..{horizon}, step {k} has none"
            )));
        }
        let pick =
            |m: &Matrix, cols: usize| Matrix::from_fn(rows.len(), cols, |r, c| m[(rows[r], c)]);
        out.push(StepSamples {
            contexts: pick(&samples.contexts, ds),
            params: pick(&samples.params, samples.param_dim()),
            rewards: Vector::from_iterator(rows.len(), rows.iter().map(|&i| samples.returns[i])),
            next: pick(next, ds),
        });
    }
    if let Some(i) = steps.iter().position(|&k| k >= horizon) {
        return Err(Error::invalid(format!(
            "sample {i} is of step {} but the policies have horizon {horizon}",
            steps[i]
        )));
    }
    Ok(out)
}

/// The joint sequential dual over (η_1..η_K, v = [v_1; ..; v_K]).
#[derive(Clone, Debug)]
pub struct SeqDual {
    steps: Vec<Dual>,
    /// Each step's rewards and rows d (kept to build the scaled problem).
    parts: Vec<(Vector, Matrix)>,
    epsilon: f64,
    dim_phi: usize,
}

/// Value, gradient and Hessian of the joint dual; unknowns ordered
/// (η_1, …, η_K, v).
#[derive(Clone, Debug)]
pub struct SeqDualEval {
    /// g.
    pub value: f64,
    /// ∇g.
    pub grad: Vector,
    /// ∇²g.
    pub hess: Matrix,
    /// Each step's normalised weights w_k.
    pub weights: Vec<Vector>,
}

/// The solution of the joint dual.
#[derive(Clone, Debug)]
pub struct SeqDualSolution {
    /// η_k per step.
    pub eta: Vec<f64>,
    /// v = [v_1; …; v_K] (each dim φ).
    pub v: Vector,
    /// Each step's normalised weights.
    pub weights: Vec<Vector>,
    /// KL of each step's weights from uniform.
    pub kl: Vec<f64>,
    /// Effective sample size per step.
    pub ess: Vec<f64>,
    /// g at the solution.
    pub value: f64,
    /// Newton iterations used.
    pub iterations: usize,
    /// True if the gradient fell below the tolerance.
    pub converged: bool,
}

impl SeqDual {
    /// The dual of K steps' samples with value features `features` and KL bound ε.
    pub fn new(steps: &[StepSamples], features: &Features, epsilon: f64) -> Result<Self> {
        let horizon = steps.len();
        if horizon == 0 {
            return Err(Error::invalid("sequential REPS needs at least one step"));
        }
        let phis: Vec<(Matrix, Matrix)> = steps
            .iter()
            .map(|st| Ok((features.matrix(&st.contexts)?, features.matrix(&st.next)?)))
            .collect::<Result<_>>()?;
        let m = phis[0].0.ncols();
        let n0 = phis[0].0.nrows().max(1) as f64;
        let phi_hat = phis[0].0.row_sum() / n0;
        let mut parts = Vec::with_capacity(horizon);
        for (k, (st, (phi, phi_next))) in steps.iter().zip(&phis).enumerate() {
            let n = st.rewards.len();
            let mut d = Matrix::zeros(n, horizon * m);
            for i in 0..n {
                for j in 0..m {
                    d[(i, k * m + j)] = -phi[(i, j)] + if k == 0 { phi_hat[j] } else { 0.0 };
                    if k + 1 < horizon {
                        d[(i, (k + 1) * m + j)] = phi_next[(i, j)];
                    }
                }
            }
            parts.push((st.rewards.clone(), d));
        }
        SeqDual::from_parts(parts, epsilon, m)
    }

    fn from_parts(parts: Vec<(Vector, Matrix)>, epsilon: f64, dim_phi: usize) -> Result<Self> {
        let steps = parts
            .iter()
            .map(|(r, d)| Dual::new(r.clone(), d.clone(), epsilon))
            .collect::<Result<_>>()?;
        Ok(SeqDual {
            steps,
            parts,
            epsilon,
            dim_phi,
        })
    }

    /// The horizon K.
    pub fn horizon(&self) -> usize {
        self.steps.len()
    }

    /// dim v = K · dim φ.
    pub fn dim_v(&self) -> usize {
        self.steps.len() * self.dim_phi
    }

    /// g alone.
    pub fn value(&self, eta: &[f64], v: &Vector) -> f64 {
        self.steps
            .iter()
            .zip(eta)
            .map(|(d, &e)| d.value(e, v))
            .sum()
    }

    /// Value, gradient and Hessian at (η, v); every η_k must be positive.
    pub fn eval(&self, eta: &[f64], v: &Vector) -> SeqDualEval {
        let kk = self.horizon();
        let nv = self.dim_v();
        let mut grad = Vector::zeros(kk + nv);
        let mut hess = Matrix::zeros(kk + nv, kk + nv);
        let mut value = 0.0;
        let mut weights = Vec::with_capacity(kk);
        for (k, (d, &e)) in self.steps.iter().zip(eta).enumerate() {
            let ev = d.eval(e, v);
            value += ev.value;
            grad[k] = ev.grad[0];
            hess[(k, k)] = ev.hess[(0, 0)];
            for a in 0..nv {
                grad[kk + a] += ev.grad[1 + a];
                hess[(k, kk + a)] = ev.hess[(0, 1 + a)];
                hess[(kk + a, k)] = ev.hess[(1 + a, 0)];
                for b in 0..nv {
                    hess[(kk + a, kk + b)] += ev.hess[(1 + a, 1 + b)];
                }
            }
            weights.push(ev.weights);
        }
        SeqDualEval {
            value,
            grad,
            hess,
            weights,
        }
    }

    /// Minimise g over η_k > 0 and v by damped Newton steps (Armijo
    /// backtracking; each η_k shrinks by at most a factor ten per step and
    /// stays above `min_eta`), on the problem with rewards centred per step and
    /// scaled by their pooled standard deviation (g is shift- and
    /// scale-equivariant), from η_k = 1, v = 0. Stops when the largest gradient
    /// entry is below `tol` in those units.
    pub fn solve(&self, tol: f64, max_iter: usize) -> Result<SeqDualSolution> {
        let kk = self.horizon();
        let nv = self.dim_v();
        let min_eta = 1e-8;
        // Scale: pooled std of the per-step centred rewards.
        let (mut ss, mut n) = (0.0, 0.0);
        let mut means = Vec::with_capacity(kk);
        for (r, _) in &self.parts {
            let m = r.mean();
            means.push(m);
            ss += r.iter().map(|x| (x - m) * (x - m)).sum::<f64>();
            n += r.len() as f64;
        }
        let sd = (ss / n).sqrt();
        let sd = if sd > 0.0 && sd.is_finite() { sd } else { 1.0 };
        let scaled = SeqDual::from_parts(
            self.parts
                .iter()
                .zip(&means)
                .map(|((r, d), m)| (r.map(|x| (x - m) / sd), d.clone()))
                .collect(),
            self.epsilon,
            self.dim_phi,
        )?;
        let mut eta = vec![1.0; kk];
        let mut v = Vector::zeros(nv);
        let mut ev = scaled.eval(&eta, &v);
        let mut converged = false;
        let mut iterations = 0;
        for it in 0..max_iter {
            iterations = it + 1;
            // An η at its floor with a gradient pushing it lower is fixed.
            let fixed: Vec<bool> = (0..kk)
                .map(|k| eta[k] <= min_eta * 1.000001 && ev.grad[k] > 0.0)
                .collect();
            let gmax = (0..kk + nv)
                .filter(|&i| i >= kk || !fixed[i])
                .map(|i| ev.grad[i].abs())
                .fold(0.0, f64::max);
            if gmax <= tol {
                converged = true;
                break;
            }
            let step = newton_direction(&ev, &fixed);
            let slope = ev.grad.dot(&step);
            if slope >= 0.0 {
                // Round-off dominates: at the optimum to the precision of g.
                converged = gmax <= tol.sqrt();
                break;
            }
            let mut t: f64 = 1.0;
            for k in 0..kk {
                if step[k] < 0.0 {
                    t = t.min(0.9 * eta[k] / -step[k]);
                }
            }
            // A Newton decrement below g's round-off: Armijo cannot tell the
            // trial points apart any more, but near the optimum the full step
            // converges quadratically. Take it while it shrinks the gradient.
            if -slope <= 1e-12 * (1.0 + ev.value.abs()) {
                let e2: Vec<f64> = (0..kk)
                    .map(|k| (eta[k] + t * step[k]).max(min_eta))
                    .collect();
                let v2 = &v + step.rows(kk, nv) * t;
                let ev2 = scaled.eval(&e2, &v2);
                if ev2.grad.iter().all(|x| x.is_finite()) && ev2.grad.amax() < ev.grad.amax() {
                    eta = e2;
                    v = v2;
                    ev = ev2;
                    continue;
                }
                converged = gmax <= tol.sqrt();
                break;
            }
            let mut accepted = false;
            for _ in 0..60 {
                let e2: Vec<f64> = (0..kk)
                    .map(|k| (eta[k] + t * step[k]).max(min_eta))
                    .collect();
                let v2 = &v + step.rows(kk, nv) * t;
                let g2 = scaled.value(&e2, &v2);
                if g2.is_finite() && g2 <= ev.value + 1e-4 * t * slope {
                    eta = e2;
                    v = v2;
                    ev = scaled.eval(&eta, &v);
                    accepted = true;
                    break;
                }
                t *= 0.5;
            }
            if !accepted {
                converged = gmax <= tol.sqrt();
                break;
            }
        }
        if ev.weights.iter().any(|w| w.iter().any(|x| !x.is_finite())) {
            return Err(Error::numerical(
                "the sequential REPS dual produced non-finite weights",
            ));
        }
        // Back to the caller's units: η and v scale with sd; the shift by the
        // per-step means adds Σ_k mean_k to g.
        Ok(SeqDualSolution {
            eta: eta.iter().map(|e| e * sd).collect(),
            v: &v * sd,
            kl: ev.weights.iter().map(kl_uniform).collect(),
            ess: ev.weights.iter().map(ess).collect(),
            value: ev.value * sd + means.iter().sum::<f64>(),
            weights: ev.weights,
            iterations,
            converged,
        })
    }
}

/// −H⁻¹∇g over the free unknowns (a fixed η_k does not move), through a
/// Cholesky solve with jitter (the Hessian is singular along the constant
/// parts of v_k, k > 1), steepest descent if that fails.
fn newton_direction(ev: &SeqDualEval, fixed: &[bool]) -> Vector {
    let n = ev.grad.len();
    let free: Vec<usize> = (0..n).filter(|&i| i >= fixed.len() || !fixed[i]).collect();
    let h = Matrix::from_fn(free.len(), free.len(), |a, b| ev.hess[(free[a], free[b])]);
    let g = Vector::from_iterator(free.len(), free.iter().map(|&i| -ev.grad[i]));
    let scale = h.diagonal().amax().max(1e-300);
    let mut step = Vector::zeros(n);
    let mut mu = 1e-12 * scale;
    for _ in 0..12 {
        let hm = &h + Matrix::identity(free.len(), free.len()) * mu;
        if let Some(c) = nalgebra::Cholesky::new(hm) {
            let s = c.solve(&g);
            if s.iter().all(|x| x.is_finite()) {
                for (a, &i) in free.iter().enumerate() {
                    step[i] = s[a];
                }
                return step;
            }
        }
        mu *= 100.0;
    }
    for (a, &i) in free.iter().enumerate() {
        step[i] = g[a] / scale;
    }
    step
}

/// The sequential REPS learner; it updates [`PerStep`] policies.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SeqReps {
    epsilon: f64,
    features: Option<Features>,
    ml: WeightedMl,
    last: Stats,
    /// The last solution's v, per step (for `value_function`).
    #[serde(default)]
    values: Vec<Vec<f64>>,
}

impl SeqReps {
    /// Sequential REPS with KL bound ε > 0 per step; `features` are φ(s) of
    /// V_k(s) = v_kᵀφ(s) (default: step 0's policy features).
    pub fn new(epsilon: f64, features: Option<Features>, ml: WeightedMl) -> Result<Self> {
        if !(epsilon.is_finite() && epsilon > 0.0) {
            return Err(Error::invalid(format!(
                "seq_reps: epsilon (the KL bound per step) must be a positive number, got {epsilon}"
            )));
        }
        ml.validate()?;
        Ok(SeqReps {
            epsilon,
            features,
            ml,
            last: Vec::new(),
            values: Vec::new(),
        })
    }

    /// v_k of the last update (dim φ each), one per step.
    pub fn value_weights(&self) -> &[Vec<f64>] {
        &self.values
    }

    /// Solve the joint dual of `samples` (K steps) with value features
    /// `features`; records the statistics and v. Returns the steps' samples
    /// and the solution.
    fn solve(
        &mut self,
        samples: &Samples,
        horizon: usize,
        features: &Features,
    ) -> Result<(Vec<StepSamples>, SeqDualSolution)> {
        let steps = split_steps(samples, horizon)?;
        let dual = SeqDual::new(&steps, features, self.epsilon)?;
        let sol = dual.solve(1e-9, 200)?;
        let m = dual.dim_v() / horizon;
        self.values = (0..horizon)
            .map(|k| sol.v.rows(k * m, m).iter().copied().collect())
            .collect();
        let episodes = steps[0].rewards.len() as f64;
        let mean_return = steps.iter().map(|s| s.rewards.sum()).sum::<f64>() / episodes;
        let mut stats: Stats = vec![
            ("dual".into(), sol.value),
            ("iterations".into(), sol.iterations as f64),
            ("converged".into(), if sol.converged { 1.0 } else { 0.0 }),
            ("mean_return".into(), mean_return),
        ];
        for k in 0..horizon {
            stats.push((format!("eta{}", k + 1), sol.eta[k]));
            stats.push((format!("kl{}", k + 1), sol.kl[k]));
            stats.push((format!("ess{}", k + 1), sol.ess[k]));
        }
        self.last = stats;
        Ok((steps, sol))
    }

    /// One update of per-step policies from sequential samples: π_k is
    /// fitted to step k's samples with its weights w_k.
    pub fn update_per_step(&mut self, policy: &PerStep, samples: &Samples) -> Result<PerStep> {
        let horizon = policy.horizon();
        let features = self
            .features
            .clone()
            .unwrap_or_else(|| policy.steps()[0].features().clone());
        let (steps, sol) = self.solve(samples, horizon, &features)?;
        let mut next = Vec::with_capacity(horizon);
        for (k, st) in steps.iter().enumerate() {
            let p: &LinearGaussian = policy.step(k)?;
            next.push(p.fit_weighted(&st.contexts, &st.params, &sol.weights[k], &self.ml)?);
        }
        PerStep::new(next)
    }

    /// One update of a shared step policy: π(θ | [s, k]) is fitted to every
    /// step's samples at once, step k's rows weighted by w_k (each step's
    /// weights sum to one, so every step counts alike). The value features
    /// default to linear ones of s (the shared policy's own features are of
    /// [s, k]).
    pub fn update_shared(&mut self, policy: &SharedStep, samples: &Samples) -> Result<SharedStep> {
        let horizon = policy.horizon();
        let features = self.features.clone().unwrap_or(Features::Linear);
        let (_, sol) = self.solve(samples, horizon, &features)?;
        let steps = samples
            .steps
            .as_ref()
            .ok_or_else(|| Error::invalid("sequential samples need their decision steps"))?;
        let mut next_row = vec![0usize; horizon];
        let mut w = Vector::zeros(samples.len());
        for (i, &k) in steps.iter().enumerate() {
            w[i] = sol.weights[k][next_row[k]];
            next_row[k] += 1;
        }
        let fitted =
            policy
                .policy()
                .fit_weighted(&samples.contexts, &samples.params, &w, &self.ml)?;
        SharedStep::new(fitted, horizon)
    }
}

impl Learner for SeqReps {
    fn name(&self) -> String {
        format!("sequential REPS (ε = {})", self.epsilon)
    }

    fn update(
        &mut self,
        policy: &dyn Policy,
        batch: &Batch,
        _cx: &mut UpdateContext<'_>,
    ) -> Result<Box<dyn Policy>> {
        if let Some(p) = crate::policy::downcast::<SharedStep>(policy) {
            return Ok(Box::new(self.update_shared(p, &batch.samples)?));
        }
        let p = expect_kind::<PerStep>(policy, "seq_reps", "per_step or shared_step")?;
        Ok(Box::new(self.update_per_step(p, &batch.samples)?))
    }

    crate::learner_plumbing!("sequential REPS");
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::linalg::randn_vector;
    use crate::rng::from_seed;

    fn random_steps(horizon: usize, n: usize, seed: u64) -> Vec<StepSamples> {
        let mut rng = from_seed(seed);
        (0..horizon)
            .map(|_| {
                let contexts = Matrix::from_fn(n, 2, |_, _| randn_vector(1, &mut rng)[0]);
                let next = Matrix::from_fn(n, 2, |_, _| randn_vector(1, &mut rng)[0]);
                let rewards = Vector::from_fn(n, |i, _| {
                    -contexts[(i, 0)].powi(2) + 0.5 * next[(i, 1)] + randn_vector(1, &mut rng)[0]
                });
                StepSamples {
                    params: Matrix::from_fn(n, 1, |_, _| 0.0),
                    contexts,
                    rewards,
                    next,
                }
            })
            .collect()
    }

    /// The analytic gradient matches central differences: with step h = 1e-5
    /// the difference quotient's error is O(h²‖∇³g‖) + O(ε_mach |g| / h) ≈ 1e-9.
    #[test]
    fn the_joint_dual_gradient_and_hessian_match_finite_differences() {
        let steps = random_steps(3, 40, 3);
        let d = SeqDual::new(&steps, &Features::Quadratic, 0.7).unwrap();
        let eta = [0.8, 1.3, 2.1];
        let v = Vector::from_fn(d.dim_v(), |i, _| 0.1 * (i as f64).sin());
        let ev = d.eval(&eta, &v);
        let h = 1e-5;
        let kk = 3;
        for i in 0..kk + d.dim_v() {
            let shifted = |s: f64| {
                let mut e = eta.to_vec();
                let mut w = v.clone();
                if i < kk {
                    e[i] += s;
                } else {
                    w[i - kk] += s;
                }
                (e, w)
            };
            let (ep, vp) = shifted(h);
            let (em, vm) = shifted(-h);
            let fd = (d.value(&ep, &vp) - d.value(&em, &vm)) / (2.0 * h);
            assert!(
                (fd - ev.grad[i]).abs() < 1e-7,
                "∂g/∂x{i}: {fd} vs {}",
                ev.grad[i]
            );
            let gp = d.eval(&ep, &vp).grad;
            let gm = d.eval(&em, &vm).grad;
            for j in 0..kk + d.dim_v() {
                let fd2 = (gp[j] - gm[j]) / (2.0 * h);
                assert!(
                    (fd2 - ev.hess[(j, i)]).abs() < 1e-6,
                    "H[{j},{i}]: {fd2} vs {}",
                    ev.hess[(j, i)]
                );
            }
        }
    }

    /// At the solution every step's KL meets the bound ε and the value
    /// features match: ∂g/∂η_k = ε − KL_k and ∂g/∂v = 0, solved to 1e-9.
    #[test]
    fn the_solution_meets_each_steps_bound() {
        let steps = random_steps(3, 200, 4);
        let d = SeqDual::new(&steps, &Features::Linear, 0.5).unwrap();
        let sol = d.solve(1e-9, 200).unwrap();
        assert!(sol.converged);
        for k in 0..3 {
            assert!((sol.kl[k] - 0.5).abs() < 1e-7, "KL_{k} = {}", sol.kl[k]);
        }
        let ev = d.eval(&sol.eta, &sol.v);
        let scale = steps.iter().map(|s| s.rewards.amax()).fold(0.0, f64::max);
        assert!(ev.grad.rows(3, d.dim_v()).amax() < 1e-7 * scale);
    }

    /// With horizon 1 the joint dual is contextual REPS's: same η, same
    /// weights as the REPS kernel on the same samples. Both solvers stop at a
    /// gradient below 1e-10 (scaled units), not at the same point: measured
    /// 3.1e-10 apart in weights of about 1/150, so 1e-9 (1.5e-7 relative).
    #[test]
    fn horizon_one_is_contextual_reps() {
        let steps = random_steps(1, 150, 5);
        let d = SeqDual::new(&steps, &Features::Linear, 0.8).unwrap();
        let sol = d.solve(1e-10, 200).unwrap();
        let phi = Features::Linear.matrix(&steps[0].contexts).unwrap();
        let reps = Dual::reps(&steps[0].rewards, &phi, 0.8)
            .unwrap()
            .solve(&crate::math::dual::DualOptions {
                tol: 1e-10,
                ..Default::default()
            })
            .unwrap();
        assert!(
            (sol.eta[0] - reps.eta).abs() < 1e-8 * reps.eta,
            "{} {}",
            sol.eta[0],
            reps.eta
        );
        let gap = (&sol.weights[0] - &reps.weights).amax();
        assert!(gap < 1e-9, "weights differ by {gap:e}");
    }
}
