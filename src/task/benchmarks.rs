//! Benchmark tasks with known optima, for tests and learner comparisons.
//!
//! - `contextual_quadratic`: s ~ U[−1, 1]^d, θ*(s) = b + M s (linear in s),
//!   R(s, θ) = −(θ − θ*(s))ᵀ H (θ − θ*(s)); the optimal expected return is 0 and
//!   a linear-Gaussian policy with linear features can reach it exactly.
//! - `contextual_nonlinear`: θ*(s) = b + M s + c ⊙ sin(π W s) (not linear in s)
//!   and a quartic penalty R = −ΔᵀHΔ − ½ (ΔᵀΔ)², Δ = θ − θ*(s): the optimum is
//!   still 0, but linear features cannot reach it — richer features can.
//! - `sphere`: non-contextual R(θ) = −‖θ − c‖².
//! - `bimodal`: non-contextual R(θ) = −min(‖θ − c‖², ‖θ + c‖²) with
//!   ‖c‖ = separation/2: two equally good optima ±c (reward 0), for learners
//!   that select (HiREPS keeps an option on each; one Gaussian settles on one).
//! - `contextual_plant`: a model-learnable task for model-based learners
//!   (GPREPS). θ drives an unknown smooth plant y = f(θ) = Q g(θ), g
//!   elementwise θ_j + a_j sin(θ_j) with a_j ∈ [0.3, 0.5] (strictly monotone,
//!   so f is one-to-one); the context asks for the plant output
//!   y*(s) = f(b + M s) and R = −(y − y*)ᵀH(y − y*). The optimum θ*(s) = b + Ms
//!   is linear in s with reward 0. Its [`TaskModel`] has one learnable stage,
//!   `plant`: θ → y (measured with Gaussian sensor noise of std `noise`, from
//!   which the reward is computed, so a replay reproduces it exactly).
//!
//! H has eigenvalues log-spaced in [1, 10] along a random rotation, and all
//! constants are drawn from the task's own seed. Optional Gaussian reward
//! noise comes from the episode's generator.

use super::{Outcome, StagePredictor, StageRecord, StageSpec, Task, TaskModel};
use crate::error::{Error, Result};
use crate::math::linalg::randn_vector;
use crate::math::{Matrix, Vector};
use crate::rng::{from_seed, Rng};
use rand::Rng as _;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Which benchmark.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum BenchmarkKind {
    /// Quadratic reward around a linear optimum.
    ContextualQuadratic,
    /// Quartic reward around a non-linear optimum.
    ContextualNonlinear,
    /// −‖θ − c‖², no context.
    Sphere,
    /// −min(‖θ − c‖², ‖θ + c‖²), no context: two optima ±c.
    Bimodal,
    /// Quadratic reward in the output of a learnable plant y = f(θ).
    ContextualPlant,
}

/// A benchmark task (immutable; all constants fixed by its seed).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Benchmark {
    kind: BenchmarkKind,
    context_dim: usize,
    param_dim: usize,
    b: Vector,
    m: Matrix,
    h: Matrix,
    amp: Vector,
    w: Matrix,
    noise: f64,
    /// The plant's rotation Q (contextual_plant; empty otherwise).
    #[serde(default)]
    plant_q: Matrix,
}

impl Benchmark {
    fn build(
        kind: BenchmarkKind,
        context_dim: usize,
        param_dim: usize,
        seed: u64,
        noise: f64,
    ) -> Result<Self> {
        if param_dim == 0 {
            return Err(Error::invalid("a benchmark needs param_dim ≥ 1"));
        }
        let contextual = !matches!(kind, BenchmarkKind::Sphere | BenchmarkKind::Bimodal);
        if contextual && context_dim == 0 {
            return Err(Error::invalid(
                "a contextual benchmark needs context_dim ≥ 1 (use sphere for none)",
            ));
        }
        if !(noise.is_finite() && noise >= 0.0) {
            return Err(Error::invalid(format!(
                "the reward noise must be a non-negative number, got {noise}"
            )));
        }
        let mut rng = from_seed(seed);
        let d = context_dim;
        let n = param_dim;
        let b = Vector::from_fn(n, |_, _| rng.random_range(-1.0..1.0));
        let m = Matrix::from_fn(n, d, |_, _| {
            let z: f64 = StandardNormal.sample(&mut rng);
            0.5 * z
        });
        let h = if !contextual {
            Matrix::identity(n, n)
        } else {
            let g = Matrix::from_fn(n, n, |_, _| -> f64 { StandardNormal.sample(&mut rng) });
            let q = g.qr().q();
            let lam = Vector::from_fn(n, |i, _| {
                if n == 1 {
                    1.0
                } else {
                    10f64.powf(i as f64 / (n as f64 - 1.0))
                }
            });
            crate::math::linalg::symmetrize(&(&q * Matrix::from_diagonal(&lam) * q.transpose()))
        };
        let amp = randn_vector(n, &mut rng).map(|x| 0.3 + 0.2 * x.abs());
        let w = Matrix::from_fn(n, d, |_, _| -> f64 { StandardNormal.sample(&mut rng) });
        let plant_q = if kind == BenchmarkKind::ContextualPlant {
            let g = Matrix::from_fn(n, n, |_, _| -> f64 { StandardNormal.sample(&mut rng) });
            g.qr().q()
        } else {
            Matrix::zeros(0, 0)
        };
        Ok(Benchmark {
            kind,
            context_dim: d,
            param_dim: n,
            b,
            m,
            h,
            amp,
            w,
            noise,
            plant_q,
        })
    }

    /// The plant benchmark: θ → y = f(θ), R = −(y − f(b + Ms))ᵀH(y − f(b + Ms)),
    /// with sensor noise of std `noise` on y (see the module docs).
    pub fn contextual_plant(
        context_dim: usize,
        param_dim: usize,
        seed: u64,
        noise: f64,
    ) -> Result<Self> {
        Self::build(
            BenchmarkKind::ContextualPlant,
            context_dim,
            param_dim,
            seed,
            noise,
        )
    }

    /// The plant's output y = f(θ) = Q g(θ), g_j = θ_j + a_j sin θ_j
    /// (contextual_plant only).
    pub fn plant(&self, theta: &Vector) -> Result<Vector> {
        if self.kind != BenchmarkKind::ContextualPlant {
            return Err(Error::invalid(format!("{} has no plant", self.name())));
        }
        self.check_theta(theta)?;
        Ok(self.plant_unchecked(theta))
    }

    fn plant_unchecked(&self, theta: &Vector) -> Vector {
        // a_j = min(amp_j, 0.5) ∈ [0.3, 0.5]: g_j' = 1 + a_j cos θ_j ≥ 0.5 > 0.
        let g = Vector::from_fn(theta.len(), |j, _| {
            theta[j] + self.amp[j].min(0.5) * theta[j].sin()
        });
        &self.plant_q * g
    }

    /// The plant task's reward of a measured output y in context s.
    fn plant_reward(&self, s: &Vector, y: &Vector) -> f64 {
        let d = y - self.plant_unchecked(&self.opt(s));
        -d.dot(&(&self.h * &d))
    }

    fn check_theta(&self, theta: &Vector) -> Result<()> {
        if theta.len() != self.param_dim {
            return Err(Error::invalid(format!(
                "{}: expected θ of dimension {}, got {}",
                self.name(),
                self.param_dim,
                theta.len()
            )));
        }
        if theta.iter().any(|x| !x.is_finite()) {
            return Err(Error::invalid(format!(
                "{}: θ contains NaN or infinity",
                self.name()
            )));
        }
        Ok(())
    }

    /// The contextual quadratic benchmark.
    pub fn contextual_quadratic(
        context_dim: usize,
        param_dim: usize,
        seed: u64,
        noise: f64,
    ) -> Result<Self> {
        Self::build(
            BenchmarkKind::ContextualQuadratic,
            context_dim,
            param_dim,
            seed,
            noise,
        )
    }

    /// The harder benchmark with a non-linear optimum and a quartic reward.
    pub fn contextual_nonlinear(
        context_dim: usize,
        param_dim: usize,
        seed: u64,
        noise: f64,
    ) -> Result<Self> {
        Self::build(
            BenchmarkKind::ContextualNonlinear,
            context_dim,
            param_dim,
            seed,
            noise,
        )
    }

    /// The sphere −‖θ − c‖² (c drawn from the seed in [−1, 1]^n).
    pub fn sphere(param_dim: usize, seed: u64, noise: f64) -> Result<Self> {
        Self::build(BenchmarkKind::Sphere, 0, param_dim, seed, noise)
    }

    /// The bimodal benchmark: optima ±c, c a random direction (from the
    /// seed) of length separation/2 > 0.
    pub fn bimodal(param_dim: usize, separation: f64, seed: u64, noise: f64) -> Result<Self> {
        if !(separation.is_finite() && separation > 0.0) {
            return Err(Error::invalid(format!(
                "bimodal: the separation must be a positive number, got {separation}"
            )));
        }
        let mut t = Self::build(BenchmarkKind::Bimodal, 0, param_dim, seed, noise)?;
        let mut rng = from_seed(seed ^ 0xB1_0DA1);
        let u = randn_vector(param_dim, &mut rng);
        t.b = &u * (0.5 * separation / u.norm().max(1e-300));
        Ok(t)
    }

    /// The bimodal benchmark's optima c and −c.
    pub fn optima(&self) -> Vec<Vector> {
        match self.kind {
            BenchmarkKind::Bimodal => vec![self.b.clone(), -&self.b],
            _ => vec![self.b.clone()],
        }
    }

    /// Which benchmark this is.
    pub fn kind(&self) -> BenchmarkKind {
        self.kind
    }

    /// The optimal expected return (0 for every benchmark here).
    pub fn optimal_return(&self) -> f64 {
        0.0
    }

    /// The optimal linear map θ*(s) = b + M s as (b, M) (for the non-linear task
    /// this is only its linear part).
    pub fn optimal_linear_map(&self) -> (Vector, Matrix) {
        (self.b.clone(), self.m.clone())
    }

    /// The curvature H of the reward.
    pub fn curvature(&self) -> &Matrix {
        &self.h
    }

    /// The optimal θ*(s).
    pub fn optimal_params(&self, s: &Vector) -> Result<Vector> {
        self.check_context(s)?;
        Ok(self.opt(s))
    }

    fn opt(&self, s: &Vector) -> Vector {
        match self.kind {
            BenchmarkKind::Sphere | BenchmarkKind::Bimodal => self.b.clone(),
            BenchmarkKind::ContextualQuadratic | BenchmarkKind::ContextualPlant => {
                &self.b + &self.m * s
            }
            BenchmarkKind::ContextualNonlinear => {
                let ws = (&self.w * s).map(|x| (std::f64::consts::PI * x).sin());
                &self.b + &self.m * s + self.amp.component_mul(&ws)
            }
        }
    }

    fn check_context(&self, s: &Vector) -> Result<()> {
        if s.len() != self.context_dim {
            return Err(Error::invalid(format!(
                "{}: expected a context of dimension {}, got {}",
                self.name(),
                self.context_dim,
                s.len()
            )));
        }
        // As θ: a NaN context would turn the reward into NaN without a word.
        if let Some((i, x)) = s.iter().enumerate().find(|(_, x)| !x.is_finite()) {
            return Err(Error::invalid(format!(
                "{}: context entry {i} is {x}; contexts must be finite",
                self.name()
            )));
        }
        Ok(())
    }

    /// The noise-free reward R(s, θ).
    pub fn reward(&self, s: &Vector, theta: &Vector) -> Result<f64> {
        self.check_context(s)?;
        self.check_theta(theta)?;
        if self.kind == BenchmarkKind::ContextualPlant {
            return Ok(self.plant_reward(s, &self.plant_unchecked(theta)));
        }
        if self.kind == BenchmarkKind::Bimodal {
            let d1 = (theta - &self.b).norm_squared();
            let d2 = (theta + &self.b).norm_squared();
            return Ok(-d1.min(d2));
        }
        let delta = theta - self.opt(s);
        let q = delta.dot(&(&self.h * &delta));
        Ok(match self.kind {
            BenchmarkKind::ContextualNonlinear => -q - 0.5 * delta.norm_squared().powi(2),
            _ => -q,
        })
    }

    /// The exact expected return E_s[R] of the deterministic linear map
    /// θ = a + A s under s ~ U[−1, 1]^d (quadratic benchmark and sphere only):
    /// −(a − b)ᵀH(a − b) − tr((A − M)ᵀ H (A − M))/3.
    pub fn expected_return_linear(&self, a: &Vector, big_a: &Matrix) -> Result<f64> {
        if matches!(
            self.kind,
            BenchmarkKind::ContextualNonlinear
                | BenchmarkKind::Bimodal
                | BenchmarkKind::ContextualPlant
        ) {
            return Err(Error::invalid(
                "the expected return is only analytic for the quadratic benchmarks",
            ));
        }
        if a.len() != self.param_dim
            || big_a.nrows() != self.param_dim
            || big_a.ncols() != self.context_dim
        {
            return Err(Error::invalid(
                "expected_return_linear: a and A do not match the task's dimensions",
            ));
        }
        let da = a - &self.b;
        let dm = big_a - &self.m;
        Ok(-da.dot(&(&self.h * &da)) - (dm.transpose() * &self.h * &dm).trace() / 3.0)
    }
}

impl Task for Benchmark {
    fn name(&self) -> String {
        match self.kind {
            BenchmarkKind::ContextualQuadratic => "contextual_quadratic".into(),
            BenchmarkKind::ContextualNonlinear => "contextual_nonlinear".into(),
            BenchmarkKind::Sphere => "sphere".into(),
            BenchmarkKind::Bimodal => "bimodal".into(),
            BenchmarkKind::ContextualPlant => "contextual_plant".into(),
        }
    }

    fn model(&self) -> Option<&dyn TaskModel> {
        (self.kind == BenchmarkKind::ContextualPlant).then_some(self as &dyn TaskModel)
    }

    fn context_dim(&self) -> usize {
        self.context_dim
    }

    fn param_dim(&self) -> usize {
        self.param_dim
    }

    fn sample_context(&self, rng: &mut Rng) -> Vector {
        Vector::from_fn(self.context_dim, |_, _| rng.random_range(-1.0..1.0))
    }

    fn rollout(&self, s: &Vector, theta: &Vector, rng: &mut Rng) -> Result<Outcome> {
        if self.kind == BenchmarkKind::ContextualPlant {
            // Sensor noise on the measured output; the reward is computed
            // from the measurement, as the task model computes it.
            self.check_context(s)?;
            self.check_theta(theta)?;
            let mut y = self.plant_unchecked(theta);
            if self.noise > 0.0 {
                for v in y.iter_mut() {
                    let e: f64 = StandardNormal.sample(rng);
                    *v += self.noise * e;
                }
            }
            return self.plant_outcome(s, theta, y);
        }
        let r = self.reward(s, theta)?;
        let r = if self.noise > 0.0 {
            let e: f64 = StandardNormal.sample(rng);
            r + self.noise * e
        } else {
            r
        };
        Ok(Outcome::from_reward(r))
    }

    /// The bimodal benchmark's optimum θ is within a quarter of the
    /// separation of: "first" (c) or "second" (−c), else "neither".
    fn solution_label(&self, s: &Vector, theta: &Vector) -> Result<Option<String>> {
        if self.kind != BenchmarkKind::Bimodal {
            return Ok(None);
        }
        self.reward(s, theta)?;
        let r = 0.5 * self.b.norm();
        let label = if (theta - &self.b).norm() < r {
            "first"
        } else if (theta + &self.b).norm() < r {
            "second"
        } else {
            "neither"
        };
        Ok(Some(label.into()))
    }
}

impl Benchmark {
    fn plant_outcome(&self, s: &Vector, theta: &Vector, y: Vector) -> Result<Outcome> {
        let mut out = Outcome::from_reward(self.plant_reward(s, &y));
        out.stages.push(StageRecord {
            stage: "plant".into(),
            input: theta.clone(),
            output: y,
        });
        Ok(out)
    }
}

impl TaskModel for Benchmark {
    fn stages(&self) -> Vec<StageSpec> {
        vec![StageSpec {
            name: "plant".into(),
            inputs: self.param_names(),
            outputs: (0..self.param_dim).map(|j| format!("y[{j}]")).collect(),
            doc: "θ → the plant's output y = f(θ)".into(),
            // θ + a sin θ bends by up to half its slope: left to the GP.
            linear: false,
        }]
    }

    fn predict_outcome(
        &self,
        s: &Vector,
        theta: &Vector,
        predict: &mut StagePredictor<'_>,
    ) -> Result<Outcome> {
        self.check_context(s)?;
        self.check_theta(theta)?;
        let y = predict(0, theta)?;
        if y.len() != self.param_dim || y.iter().any(|v| !v.is_finite()) {
            return Err(Error::numerical(format!(
                "contextual_plant: the model's plant output must be {} finite numbers, got {:?}",
                self.param_dim,
                y.as_slice()
            )));
        }
        self.plant_outcome(s, theta, y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn optimum_has_zero_reward_and_analytic_expectation_matches_sampling() {
        let t = Benchmark::contextual_quadratic(3, 10, 7, 0.0).unwrap();
        let mut rng = from_seed(1);
        let s = t.sample_context(&mut rng);
        assert_eq!(t.reward(&s, &t.optimal_params(&s).unwrap()).unwrap(), 0.0);
        let e = t
            .reward(&s, &(t.optimal_params(&s).unwrap().add_scalar(0.1)))
            .unwrap();
        assert!(e < 0.0);
        // E_s[R] of a wrong linear map: analytic vs Monte Carlo.
        let a = Vector::zeros(10);
        let big_a = Matrix::zeros(10, 3);
        let exact = t.expected_return_linear(&a, &big_a).unwrap();
        let n = 20000;
        let mc: f64 = (0..n)
            .map(|_| {
                let s = t.sample_context(&mut rng);
                t.reward(&s, &(&a + &big_a * &s)).unwrap()
            })
            .sum::<f64>()
            / n as f64;
        assert!((mc - exact).abs() < 0.02 * exact.abs(), "{mc} vs {exact}");
        assert!(t.reward(&s, &Vector::zeros(9)).is_err());
        assert!(t.reward(&Vector::zeros(2), &Vector::zeros(10)).is_err());
        let nl = Benchmark::contextual_nonlinear(2, 4, 1, 0.0).unwrap();
        let s = nl.sample_context(&mut rng);
        assert_eq!(nl.reward(&s, &nl.optimal_params(&s).unwrap()).unwrap(), 0.0);
        assert!(Benchmark::contextual_quadratic(0, 3, 1, 0.0).is_err());
    }

    #[test]
    fn plant_optimum_is_zero_and_its_model_replays_the_rollout() {
        let t = Benchmark::contextual_plant(2, 3, 4, 0.05).unwrap();
        let mut rng = from_seed(2);
        for _ in 0..20 {
            let s = t.sample_context(&mut rng);
            let th = t.optimal_params(&s).unwrap();
            assert_eq!(t.reward(&s, &th).unwrap(), 0.0);
            // Any other θ is worse: f is one-to-one and H is positive definite.
            assert!(t.reward(&s, &th.add_scalar(0.05)).unwrap() < 0.0);
            // A noisy rollout's recorded stage, replayed through the model,
            // gives the rollout's reward to the last bit.
            let out = t.rollout(&s, &th.add_scalar(0.1), &mut rng).unwrap();
            assert_eq!(out.stages.len(), 1);
            let model = t.model().unwrap();
            let mut replay = crate::task::replay(model, &out.stages, 0.0);
            let again = model
                .predict_outcome(&s, &th.add_scalar(0.1), &mut replay)
                .unwrap();
            assert_eq!(again.reward, out.reward);
        }
        // g_j' = 1 + a_j cos θ_j ≥ 0.5: the plant's Jacobian Q diag(g') is
        // never singular; by central differences its smallest singular value
        // stays ≥ 0.5 (Q is orthogonal).
        let h = 1e-6;
        for k in 0..50 {
            let th = Vector::from_fn(3, |j, _| ((k * 7 + j * 3) as f64 * 0.37).sin() * 4.0);
            let jac = Matrix::from_fn(3, 3, |i, j| {
                let mut a = th.clone();
                let mut b = th.clone();
                a[j] += h;
                b[j] -= h;
                (t.plant(&a).unwrap()[i] - t.plant(&b).unwrap()[i]) / (2.0 * h)
            });
            let smin = jac.singular_values().min();
            assert!(smin >= 0.5 - 1e-6, "smallest singular value {smin}");
        }
        assert!(t.plant(&Vector::zeros(2)).is_err());
        assert!(Benchmark::sphere(2, 1, 0.0)
            .unwrap()
            .plant(&Vector::zeros(2))
            .is_err());
    }
}
