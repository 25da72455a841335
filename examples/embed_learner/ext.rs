//! What a host program adds to modpol, using only its public API: a policy
//! kind (a linear-Gaussian with a diagonal covariance, `DiagGaussian`), a
//! learner (reward-weighted regression with per-dimension variances,
//! `DiagRwr`) and a task (a ballistic throw to a target distance, `Throw`).
//! [`register`] adds all three to a `Runtime` (`rt.extend(register)`);
//! `main.rs` learns with them from a script, and `tests/embed_learner.rs`
//! includes this file to test them.

use modpol::learn::{Batch, Learner, Stats, UpdateContext};
use modpol::math::{Matrix, Vector};
use modpol::policy::{expect_kind, Policy};
use modpol::rng::Rng;
use modpol::script::core::{guard, vector, Opts, RResult, Registrar};
use modpol::script::learn::LearnerValue;
use modpol::task::{Outcome, Task};
use modpol::{Error, Result};
use rand::Rng as _;
use rand_distr::{Distribution, StandardNormal};
use rhai::{Dynamic, Map};
use serde::{Deserialize, Serialize};

/// π(θ|s) = N(a + A s, diag(σ²)): each θ entry explored independently.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DiagGaussian {
    /// The offset a.
    pub a: Vector,
    /// The gain A (dim θ × dim s).
    pub gain: Matrix,
    /// The standard deviations σ.
    pub std: Vector,
}

impl DiagGaussian {
    /// A policy with A = 0, checking that every σ is positive.
    pub fn new(a: Vector, context_dim: usize, std: Vector) -> Result<Self> {
        if std.len() != a.len() || std.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(Error::invalid(
                "diag_gaussian: one positive standard deviation per θ entry",
            ));
        }
        let n = a.len();
        Ok(DiagGaussian {
            a,
            gain: Matrix::zeros(n, context_dim),
            std,
        })
    }
}

impl Policy for DiagGaussian {
    modpol::policy_plumbing!("diag_gaussian");

    fn context_dim(&self) -> usize {
        self.gain.ncols()
    }
    fn dim(&self) -> usize {
        self.a.len()
    }
    fn mean(&self, s: &Vector) -> Result<Vector> {
        if s.len() != self.context_dim() {
            return Err(Error::invalid(format!(
                "diag_gaussian: expected a context of dimension {}, got {}",
                self.context_dim(),
                s.len()
            )));
        }
        Ok(&self.a + &self.gain * s)
    }
    fn sample(&self, s: &Vector, rng: &mut Rng) -> Result<Vector> {
        let m = self.mean(s)?;
        Ok(Vector::from_fn(m.len(), |i, _| {
            let z: f64 = StandardNormal.sample(rng);
            m[i] + self.std[i] * z
        }))
    }
    fn log_density(&self, s: &Vector, theta: &Vector) -> Result<f64> {
        let m = self.mean(s)?;
        let ln2pi = (2.0 * std::f64::consts::PI).ln();
        Ok((0..m.len())
            .map(|i| {
                let z = (theta[i] - m[i]) / self.std[i];
                -0.5 * (z * z + ln2pi) - self.std[i].ln()
            })
            .sum())
    }
}

/// Reward-weighted regression for [`DiagGaussian`] policies: weights
/// d_i ∝ exp((R_i − max R) / (β · std R)), then weighted least squares of
/// θ on [1, s] and weighted per-dimension variances (floored at `min_std`²).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DiagRwr {
    /// β > 0: the temperature relative to the returns' spread.
    pub beta: f64,
    /// The smallest standard deviation an update may leave.
    pub min_std: f64,
    last: Stats,
}

impl DiagRwr {
    /// The learner, with β > 0 and min_std > 0 checked.
    pub fn new(beta: f64, min_std: f64) -> Result<Self> {
        if !(beta.is_finite() && beta > 0.0 && min_std.is_finite() && min_std > 0.0) {
            return Err(Error::invalid(
                "diag_rwr: beta and min_std must be positive",
            ));
        }
        Ok(DiagRwr {
            beta,
            min_std,
            last: Vec::new(),
        })
    }
}

impl Learner for DiagRwr {
    fn name(&self) -> String {
        format!("diagonal RWR (β = {})", self.beta)
    }

    fn update(
        &mut self,
        policy: &dyn Policy,
        batch: &Batch,
        _cx: &mut UpdateContext<'_>,
    ) -> Result<Box<dyn Policy>> {
        let p = expect_kind::<DiagGaussian>(policy, "diag_rwr", "diag_gaussian")?;
        let s = &batch.samples;
        let n = s.len();
        let r = &s.returns;
        let mean = r.mean();
        let sd = (r.map(|x| (x - mean).powi(2)).sum() / n as f64).sqrt();
        if sd == 0.0 {
            self.last = vec![("degenerate".into(), 1.0)];
            return Ok(Box::new(p.clone()));
        }
        let best = r.max();
        let d = r.map(|x| ((x - best) / (self.beta * sd)).exp());
        // Weighted least squares of θ on x = [1, s]: (XᵀDX + λI) B = XᵀDΘ.
        let k = 1 + s.context_dim();
        let x = Matrix::from_fn(
            n,
            k,
            |i, j| if j == 0 { 1.0 } else { s.contexts[(i, j - 1)] },
        );
        let xd = Matrix::from_fn(n, k, |i, j| x[(i, j)] * d[i]);
        let gram = x.transpose() * &xd + Matrix::identity(k, k) * 1e-9;
        let rhs = xd.transpose() * &s.params;
        let coef = gram
            .cholesky()
            .ok_or_else(|| Error::invalid("diag_rwr: the weighted regression is singular"))?
            .solve(&rhs);
        let fitted = &x * &coef;
        let dsum = d.sum();
        let std = Vector::from_fn(p.dim(), |j, _| {
            let v: f64 = (0..n)
                .map(|i| d[i] * (s.params[(i, j)] - fitted[(i, j)]).powi(2))
                .sum::<f64>()
                / dsum;
            v.sqrt().max(self.min_std)
        });
        let new = DiagGaussian {
            a: coef.row(0).transpose(),
            gain: coef.rows(1, k - 1).transpose(),
            std,
        };
        let ess = dsum * dsum / d.map(|w| w * w).sum();
        self.last = vec![
            ("ess".into(), ess),
            ("mean_return".into(), mean),
            ("degenerate".into(), 0.0),
        ];
        Ok(Box::new(new))
    }

    fn stats(&self) -> Stats {
        self.last.clone()
    }

    fn state(&self) -> Result<serde_json::Value> {
        serde_json::to_value(self).map_err(|e| Error::invalid(e.to_string()))
    }

    fn restore(&mut self, state: &serde_json::Value) -> Result<()> {
        *self = serde_json::from_value(state.clone()).map_err(|e| Error::invalid(e.to_string()))?;
        Ok(())
    }

    fn clone_box(&self) -> Box<dyn Learner> {
        Box::new(self.clone())
    }
}

/// A ball thrown from the ground at speed v and angle α lands at
/// v² sin(2α)/g (no drag); the context is the target distance d ∈ [1, 3] m,
/// θ = [v, α], and R = −(landing − d)² − 0.01 v² (reach it without overdoing it).
#[derive(Clone, Debug)]
pub struct Throw {
    /// Gravity g (m/s²).
    pub gravity: f64,
}

impl Throw {
    /// Where a throw θ = [v, α] lands.
    pub fn landing(&self, theta: &Vector) -> f64 {
        theta[0] * theta[0] * (2.0 * theta[1]).sin() / self.gravity
    }
}

impl Task for Throw {
    fn name(&self) -> String {
        "throw".into()
    }
    fn context_dim(&self) -> usize {
        1
    }
    fn param_dim(&self) -> usize {
        2
    }
    fn param_names(&self) -> Vec<String> {
        vec!["speed".into(), "angle".into()]
    }
    fn sample_context(&self, rng: &mut Rng) -> Vector {
        Vector::from_element(1, rng.random_range(1.0..3.0))
    }
    fn rollout(&self, s: &Vector, theta: &Vector, _rng: &mut Rng) -> Result<Outcome> {
        if s.len() != 1 || theta.len() != 2 || theta.iter().chain(s.iter()).any(|x| !x.is_finite())
        {
            return Err(Error::invalid("throw: s = [d] and θ = [v, α], finite"));
        }
        let miss = self.landing(theta) - s[0];
        Ok(Outcome {
            reward: -miss * miss - 0.01 * theta[0] * theta[0],
            terms: vec![("miss".into(), miss.abs())],
            notes: vec![(
                "side".into(),
                if miss < 0.0 { "short" } else { "long" }.into(),
            )],
            ..Default::default()
        })
    }
}

/// Register the three kinds and their constructors with a runtime, documented
/// like modpol's own functions: `diag_gaussian(mean, context_dim, std)`,
/// `diag_rwr(#{ beta, min_std })` and `throw_task()`.
pub fn register(r: &mut Registrar) {
    r.domain("host");
    r.policy_kind::<DiagGaussian>("DiagGaussian", "diag_gaussian");
    r.ty::<Throw>("Throw").task_type::<Throw>("Throw");
    r.func(
        "diag_gaussian",
        "diag_gaussian(mean, context_dim, std) -> DiagGaussian",
        "π(θ|s) = N(a + A s, diag σ²) with A = 0",
        |a: Dynamic, k: i64, s: Dynamic| -> RResult<DiagGaussian> {
            guard(|| {
                let k = usize::try_from(k)
                    .map_err(|_| modpol::script::core::err("context_dim must not be negative"))?;
                Ok(DiagGaussian::new(
                    vector(&a, "mean")?,
                    k,
                    vector(&s, "std")?,
                )?)
            })
        },
    );
    r.func(
        "diag_rwr",
        "diag_rwr(#{ beta, min_std }) -> Learner",
        "reward-weighted regression with per-dimension variances",
        |m: Map| -> RResult<LearnerValue> {
            guard(|| {
                let o = Opts::new(&m, "diag_rwr", &["beta", "min_std"])?;
                Ok(LearnerValue(Box::new(DiagRwr::new(
                    o.f64("beta", 0.5)?,
                    o.f64("min_std", 1e-3)?,
                )?)))
            })
        },
    );
    r.func(
        "throw_task",
        "throw_task() -> Throw",
        "a ballistic throw to a target distance d ∈ [1, 3] m; θ = [speed, angle]",
        || Throw { gravity: 9.81 },
    );
}
