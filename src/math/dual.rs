//! The REPS dual kernel (algorithms.md §3), written once for every REPS-family
//! learner: the stable log-sum-exp weights, the achieved KL, the effective
//! sample size, and the dual
//!
//!   g(η, v) = ηε + η log((1/N) Σ_i exp(A_i/η)),   A_i = r_i + d_iᵀ v,
//!
//! with its analytic gradient and Hessian and a damped Newton solver on
//! (η, v) that keeps η > 0.
//!
//! Contextual episodic REPS is the case r_i = R_i, d_i = φ̂ − φ(s_i): then
//! g = ηε + vᵀφ̂ + η log((1/N) Σ exp((R_i − vᵀφ_i)/η)), exactly the dual of
//! the design, and Σ_i w_i d_i = φ̂ − Σ w_i φ_i is the feature error. Sequential
//! REPS (planned, not implemented yet) is to build its own d_i from φ(s_k) and
//! φ(s_{k+1}) and reuse [`lse_weights`], [`kl_uniform`] and [`Dual`] per
//! decision step.
//!
//! Derivatives, with w = softmax(A/η), Ā = Σ w_i A_i:
//!   ∂g/∂η = ε + log((1/N) Σ z_i) − Σ w_i (A_i − m)/η   (z_i = e^{(A_i − m)/η}, m = max A)
//!   ∂g/∂v = Σ w_i d_i
//!   ∂²g/∂η² = Var_w(A)/η³,  ∂²g/∂η∂v = −Σ w_i (A_i − Ā) d_i / η²,
//!   ∂²g/∂v∂vᵀ = Cov_w(d)/η.
//! g is jointly convex in (η, v) (a perspective of log-sum-exp).

use super::{Matrix, Vector};
use crate::error::{Error, Result};

/// Stable softmax weights of a/η and log((1/N) Σ exp(a_i/η)).
#[derive(Clone, Debug)]
pub struct LseWeights {
    /// log((1/N) Σ_i exp(a_i/η)), computed as m/η + log((1/N) Σ z_i).
    pub log_mean: f64,
    /// w_i = exp(a_i/η) / Σ_j exp(a_j/η) (sum to one).
    pub weights: Vector,
    /// m = max_i a_i.
    pub max: f64,
    /// log((1/N) Σ z_i) with z_i = exp((a_i − m)/η) (in [−log N, 0]).
    pub log_mean_z: f64,
}

/// The weights and log-mean-exp of a/η with the max-subtraction trick, so that
/// neither exp nor log can overflow for any finite a and η > 0.
pub fn lse_weights(a: &Vector, eta: f64) -> LseWeights {
    let n = a.len().max(1) as f64;
    let m = a.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let m = if m.is_finite() { m } else { 0.0 };
    let z = a.map(|ai| ((ai - m) / eta).exp());
    let sz: f64 = z.sum();
    // sz ≥ 1 because the maximum contributes exp(0).
    let log_mean_z = (sz / n).ln();
    LseWeights {
        log_mean: m / eta + log_mean_z,
        weights: z / sz,
        max: m,
        log_mean_z,
    }
}

/// The KL of weights p from the uniform distribution: Σ p_i log(N p_i).
pub fn kl_uniform(p: &Vector) -> f64 {
    let n = p.len() as f64;
    p.iter()
        .filter(|&&x| x > 0.0)
        .map(|&x| x * (n * x).ln())
        .sum::<f64>()
        .max(0.0)
}

/// The effective sample size 1 / Σ p_i² of normalised weights.
pub fn ess(p: &Vector) -> f64 {
    let s2 = p.norm_squared();
    if s2 > 0.0 {
        1.0 / s2
    } else {
        0.0
    }
}

/// Value, gradient and Hessian of the dual at one point. The unknowns are
/// ordered (η, v_1, …, v_k).
#[derive(Clone, Debug)]
pub struct DualEval {
    /// g(η, v).
    pub value: f64,
    /// ∇g (length 1 + k).
    pub grad: Vector,
    /// ∇²g ((1 + k) × (1 + k)).
    pub hess: Matrix,
    /// The sample weights w at this point.
    pub weights: Vector,
}

/// Options of the Newton solver.
#[derive(Clone, Debug)]
pub struct DualOptions {
    /// Maximum Newton iterations.
    pub max_iter: usize,
    /// Tolerance on the largest entry of the (projected) gradient, in units of
    /// the normalised problem (returns scaled to unit standard deviation).
    pub tol: f64,
    /// Smallest η, relative to std(r).
    pub min_eta: f64,
}

impl Default for DualOptions {
    fn default() -> Self {
        DualOptions {
            max_iter: 200,
            tol: 1e-9,
            min_eta: 1e-8,
        }
    }
}

/// The solution of the dual.
#[derive(Clone, Debug)]
pub struct DualSolution {
    /// The temperature η > 0 (0 only when `degenerate`).
    pub eta: f64,
    /// The multipliers v.
    pub v: Vector,
    /// The sample weights p_i (sum to one).
    pub weights: Vector,
    /// The dual value g(η, v).
    pub value: f64,
    /// Achieved KL Σ p_i log(N p_i).
    pub kl: f64,
    /// ‖Σ p_i d_i‖ (for REPS: ‖Σ p_i φ_i − φ̂‖).
    pub feature_error: f64,
    /// Effective sample size 1/Σ p_i².
    pub ess: f64,
    /// Newton iterations used.
    pub iterations: usize,
    /// True when the gradient tolerance was reached.
    pub converged: bool,
    /// True when all r_i were equal: the weights are uniform, η is reported as 0.
    pub degenerate: bool,
}

/// The dual g(η, v) = ηε + η log((1/N) Σ exp((r_i + d_iᵀv)/η)).
#[derive(Clone, Debug)]
pub struct Dual {
    r: Vector,
    d: Matrix,
    epsilon: f64,
}

impl Dual {
    /// A dual over N values r_i and N rows d_i (N × k; k may be 0) with KL bound ε.
    pub fn new(r: Vector, d: Matrix, epsilon: f64) -> Result<Self> {
        if !(epsilon.is_finite() && epsilon > 0.0) {
            return Err(Error::invalid(format!(
                "the KL bound epsilon must be a positive number, got {epsilon}"
            )));
        }
        if r.is_empty() {
            return Err(Error::invalid("the dual needs at least one sample"));
        }
        if d.nrows() != r.len() {
            return Err(Error::invalid(format!(
                "the dual has {} returns but {} feature rows",
                r.len(),
                d.nrows()
            )));
        }
        if let Some(i) = r.iter().position(|x| !x.is_finite()) {
            return Err(Error::invalid(format!(
                "return {i} is {} (returns must be finite numbers)",
                r[i]
            )));
        }
        if d.iter().any(|x| !x.is_finite()) {
            return Err(Error::invalid(
                "the context features contain NaN or infinity",
            ));
        }
        Ok(Dual { r, d, epsilon })
    }

    /// The contextual REPS dual: r = returns, d_i = φ̂ − φ_i for the rows φ_i of `phi`.
    pub fn reps(returns: &Vector, phi: &Matrix, epsilon: f64) -> Result<Self> {
        let n = phi.nrows().max(1) as f64;
        let phi_hat = phi.row_sum() / n;
        let mut d = -phi.clone();
        for mut row in d.row_iter_mut() {
            row += &phi_hat;
        }
        Dual::new(returns.clone(), d, epsilon)
    }

    /// The number of multipliers k = dim v.
    pub fn dim_v(&self) -> usize {
        self.d.ncols()
    }

    fn advantages(&self, v: &Vector) -> Vector {
        if self.d.ncols() == 0 {
            self.r.clone()
        } else {
            &self.r + &self.d * v
        }
    }

    /// g(η, v) alone (cheap; used by line searches and finite-difference tests).
    pub fn value(&self, eta: f64, v: &Vector) -> f64 {
        let a = self.advantages(v);
        let l = lse_weights(&a, eta);
        eta * self.epsilon + l.max + eta * l.log_mean_z
    }

    /// Value, gradient and Hessian at (η, v); η must be positive.
    pub fn eval(&self, eta: f64, v: &Vector) -> DualEval {
        let k = self.d.ncols();
        let a = self.advantages(v);
        let l = lse_weights(&a, eta);
        let w = &l.weights;
        let value = eta * self.epsilon + l.max + eta * l.log_mean_z;
        let abar = w.dot(&a);
        // Σ w (A − m)/η computed from centred values for accuracy.
        let g_eta = self.epsilon + l.log_mean_z - (abar - l.max) / eta;
        let var_a: f64 = w
            .iter()
            .zip(a.iter())
            .map(|(wi, ai)| wi * (ai - abar) * (ai - abar))
            .sum();
        let mut grad = Vector::zeros(1 + k);
        let mut hess = Matrix::zeros(1 + k, 1 + k);
        grad[0] = g_eta;
        hess[(0, 0)] = var_a / (eta * eta * eta);
        if k > 0 {
            let dbar = self.d.tr_mul(w); // Σ w d
            grad.rows_mut(1, k).copy_from(&dbar);
            // Cov_w(d) = DᵀWD − d̄d̄ᵀ (column scaling: contiguous in memory), and
            // Σ w (A − Ā)(d − d̄) = Dᵀ(w ∘ (A − Ā)) because Σ w (A − Ā) = 0.
            let mut dw = self.d.clone();
            for mut col in dw.column_iter_mut() {
                col.component_mul_assign(w);
            }
            let mut cov = dw.tr_mul(&self.d);
            cov.ger(-1.0, &dbar, &dbar, 1.0);
            cov /= eta;
            hess.view_mut((1, 1), (k, k)).copy_from(&cov);
            let wac = a.zip_map(w, |ai, wi| wi * (ai - abar));
            let cross = -self.d.tr_mul(&wac) / (eta * eta);
            hess.view_mut((1, 0), (k, 1)).copy_from(&cross);
            hess.view_mut((0, 1), (1, k)).copy_from(&cross.transpose());
        }
        DualEval {
            value,
            grad,
            hess,
            weights: l.weights,
        }
    }

    /// Minimise g over η > 0 and v by damped Newton steps, starting at
    /// η = std(r), v = 0.
    ///
    /// The problem is solved for returns scaled to zero mean and unit standard
    /// deviation (g is shift- and scale-equivariant), so η can neither overflow
    /// nor underflow for any scale of rewards. Steps are truncated so that η
    /// shrinks by at most a factor ten per step and stays above `min_eta`·std(r);
    /// when the bound cannot be active (ε ≥ log N with one best sample) η rests
    /// at that floor. All r_i equal gives uniform weights (`degenerate`).
    pub fn solve(&self, opts: &DualOptions) -> Result<DualSolution> {
        let n = self.r.len() as f64;
        let k = self.d.ncols();
        // Moments of r / max|r| so that squares cannot overflow.
        let scale = self.r.amax().max(1e-300);
        let rn = &self.r / scale;
        let mean_n = rn.mean();
        let sd_n = (rn.map(|x| (x - mean_n) * (x - mean_n)).sum() / n).sqrt();
        let mean = mean_n * scale;
        let sd = sd_n * scale;
        if sd_n <= 1e-12 {
            let w = Vector::from_element(self.r.len(), 1.0 / n);
            let fe = if k > 0 {
                (self.d.transpose() * &w).norm()
            } else {
                0.0
            };
            return Ok(DualSolution {
                eta: 0.0,
                v: Vector::zeros(k),
                value: mean,
                kl: 0.0,
                feature_error: fe,
                ess: n,
                weights: w,
                iterations: 0,
                converged: true,
                degenerate: true,
            });
        }
        let scaled = Dual {
            r: rn.map(|x| (x - mean_n) / sd_n),
            d: self.d.clone(),
            epsilon: self.epsilon,
        };
        let min_eta = opts.min_eta;
        let mut eta = 1.0;
        let mut v = Vector::zeros(k);
        let mut converged = false;
        let mut iterations = 0;
        let mut ev = scaled.eval(eta, &v);
        for it in 0..opts.max_iter {
            iterations = it + 1;
            let at_floor = eta <= min_eta * 1.000001 && ev.grad[0] > 0.0;
            let gmax = if at_floor {
                ev.grad.rows(1, k).amax()
            } else {
                ev.grad.amax()
            };
            let gmax = if k == 0 && at_floor { 0.0 } else { gmax };
            if gmax <= opts.tol {
                converged = true;
                break;
            }
            let step = newton_step(&ev, at_floor)?;
            // Keep η > 0: at most a factor ten smaller per step, never below the floor.
            let mut t: f64 = 1.0;
            if step[0] < 0.0 {
                t = t.min(0.9 * eta / -step[0]);
            }
            let slope = ev.grad.dot(&step);
            if slope >= 0.0 {
                // Not a descent direction: round-off dominates, we are at the optimum.
                converged = gmax <= opts.tol.sqrt();
                break;
            }
            if -slope <= 1e-13 {
                // Newton decrement below the round-off of g (≈ 1 in these units).
                converged = true;
                break;
            }
            // Backtracking (Armijo). The first, usually accepted, trial is a full
            // evaluation so that an accepted step costs one pass over the samples.
            let mut accepted = false;
            for trial in 0..60 {
                let e2 = (eta + t * step[0]).max(min_eta);
                let v2 = &v + step.rows(1, k) * t;
                let (g2, full) = if trial == 0 {
                    let e = scaled.eval(e2, &v2);
                    (e.value, Some(e))
                } else {
                    (scaled.value(e2, &v2), None)
                };
                if g2.is_finite() && g2 <= ev.value + 1e-4 * t * slope {
                    eta = e2;
                    v = v2;
                    ev = match full {
                        Some(e) => e,
                        None => scaled.eval(eta, &v),
                    };
                    accepted = true;
                    break;
                }
                t *= 0.5;
            }
            if !accepted {
                converged = gmax <= opts.tol.sqrt();
                break;
            }
        }
        let w = ev.weights.clone();
        if w.iter().any(|x| !x.is_finite()) {
            return Err(Error::numerical(
                "the REPS dual produced non-finite weights",
            ));
        }
        let fe = if k > 0 {
            (self.d.transpose() * &w).norm()
        } else {
            0.0
        };
        Ok(DualSolution {
            eta: eta * sd,
            v: &v * sd,
            value: ev.value * sd + mean,
            kl: kl_uniform(&w),
            feature_error: fe,
            ess: ess(&w),
            weights: w,
            iterations,
            converged,
            degenerate: false,
        })
    }
}

/// The Newton direction −H⁻¹∇g (through a Cholesky solve with jitter; a
/// Levenberg shift if H is not positive definite); with `fix_eta` only v moves.
fn newton_step(ev: &DualEval, fix_eta: bool) -> Result<Vector> {
    let m = ev.grad.len();
    let (h, g, off) = if fix_eta {
        (
            ev.hess.view((1, 1), (m - 1, m - 1)).into_owned(),
            ev.grad.rows(1, m - 1).into_owned(),
            1,
        )
    } else {
        (ev.hess.clone(), ev.grad.clone(), 0)
    };
    let mut step = Vector::zeros(m);
    if h.nrows() == 0 {
        return Ok(step);
    }
    let scale = h.diagonal().amax().max(1e-300);
    let mut mu = 0.0;
    for _ in 0..12 {
        let hm = &h + Matrix::identity(h.nrows(), h.nrows()) * mu;
        if let Some(c) = nalgebra::Cholesky::new(hm) {
            let s = c.solve(&(-&g));
            if s.iter().all(|x| x.is_finite()) {
                step.rows_mut(off, m - off).copy_from(&s);
                return Ok(step);
            }
        }
        mu = if mu == 0.0 { 1e-10 * scale } else { mu * 100.0 };
    }
    // Fall back to steepest descent, scaled by the curvature.
    step.rows_mut(off, m - off).copy_from(&(-&g / scale));
    Ok(step)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::linalg::randn_vector;
    use crate::rng::from_seed;

    fn problem(n: usize, k: usize, seed: u64) -> (Vector, Matrix) {
        let mut rng = from_seed(seed);
        let phi = Matrix::from_fn(n, k, |_, _| randn_vector(1, &mut rng)[0]);
        let r = Vector::from_fn(n, |i, _| {
            let x: f64 = phi.row(i).iter().sum();
            -x * x + 3.0 * randn_vector(1, &mut rng)[0]
        });
        (r, phi)
    }

    #[test]
    fn gradient_and_hessian_match_finite_differences() {
        let (r, phi) = problem(50, 3, 1);
        let dual = Dual::reps(&r, &phi, 0.5).unwrap();
        let eta = 1.7;
        let v = Vector::from_vec(vec![0.3, -0.2, 0.5]);
        let ev = dual.eval(eta, &v);
        let h = 1e-6;
        let f = |x: &Vector| dual.value(x[0], &x.rows(1, 3).into_owned());
        let x0 = Vector::from_vec(vec![eta, v[0], v[1], v[2]]);
        for j in 0..4 {
            let mut xp = x0.clone();
            let mut xm = x0.clone();
            xp[j] += h;
            xm[j] -= h;
            let fd = (f(&xp) - f(&xm)) / (2.0 * h);
            assert!(
                (fd - ev.grad[j]).abs() < 1e-6 * (1.0 + fd.abs()),
                "grad {j}: {fd} vs {}",
                ev.grad[j]
            );
            let gp = dual.eval(xp[0], &xp.rows(1, 3).into_owned()).grad;
            let gm = dual.eval(xm[0], &xm.rows(1, 3).into_owned()).grad;
            for i in 0..4 {
                let fdh = (gp[i] - gm[i]) / (2.0 * h);
                assert!(
                    (fdh - ev.hess[(i, j)]).abs() < 1e-5 * (1.0 + fdh.abs()),
                    "hess {i},{j}"
                );
            }
        }
    }

    #[test]
    fn solution_is_stationary_and_kl_meets_the_bound() {
        let (r, phi) = problem(200, 2, 2);
        for eps in [0.1, 0.5, 1.0] {
            let s = Dual::reps(&r, &phi, eps)
                .unwrap()
                .solve(&DualOptions::default())
                .unwrap();
            assert!(s.converged);
            assert!(s.eta > 0.0);
            // Bound active: at the optimum ∂g/∂η = ε − KL, and the solver stops
            // at |∇g| ≤ 1e-9, so the achieved KL is ε to well within 1e-6.
            assert!((s.kl - eps).abs() < 1e-6, "kl {} for eps {eps}", s.kl);
            assert!(s.feature_error < 1e-6);
            // Weights match the closed form p_i ∝ exp((R_i − vᵀφ_i)/η), naively.
            let logits: Vec<f64> = (0..r.len())
                .map(|i| (r[i] - s.v.dot(&phi.row(i).transpose())) / s.eta)
                .collect();
            let m = logits.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let z: Vec<f64> = logits.iter().map(|l| (l - m).exp()).collect();
            let sz: f64 = z.iter().sum();
            for (zi, wi) in z.iter().zip(s.weights.iter()) {
                assert!((zi / sz - wi).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn scale_invariance_and_no_overflow() {
        // The weights depend on the returns only through (R − mean)/std, so
        // R and aR + b (a > 0) give the same weights, η scales by a and v by a
        // (v multiplies features, not returns); even for a = 1e±200, where a
        // naive exp(R/η) would overflow or lose every digit.
        let (r, phi) = problem(100, 1, 3);
        let solve = |r: &Vector| {
            Dual::reps(r, &phi, 0.5)
                .unwrap()
                .solve(&DualOptions::default())
                .unwrap()
        };
        let base = solve(&r);
        assert!(!base.degenerate && base.converged);
        for (a, b) in [(1e200, 0.0), (1e-200, 0.0), (1e-3, 5.0), (7.0, -1e3)] {
            let t = r.map(|x| a * x + b);
            // Non-degenerate: the transformed returns still differ in f64.
            assert!(t.max() > t.min(), "a = {a}, b = {b}");
            let s = solve(&t);
            assert!(!s.degenerate && s.converged, "a = {a}, b = {b}");
            let dw = (&s.weights - &base.weights).amax();
            assert!(dw < 1e-9, "a = {a}, b = {b}: weights differ by {dw}");
            assert!(
                (s.eta / base.eta / a - 1.0).abs() < 1e-6,
                "a = {a}, b = {b}: η"
            );
            assert!((s.kl - base.kl).abs() < 1e-9, "a = {a}, b = {b}: KL");
        }
    }

    #[test]
    fn degenerate_and_bad_input() {
        let phi = Matrix::from_fn(10, 2, |i, j| (i * 3 + j) as f64);
        let s = Dual::reps(&Vector::from_element(10, 4.0), &phi, 1.0)
            .unwrap()
            .solve(&DualOptions::default())
            .unwrap();
        assert!(s.degenerate);
        assert!((s.weights.sum() - 1.0).abs() < 1e-12 && (s.weights[0] - 0.1).abs() < 1e-15);
        assert_eq!(s.kl, 0.0);
        assert!(Dual::reps(&Vector::from_element(10, 4.0), &phi, 0.0).is_err());
        assert!(Dual::reps(&Vector::from_element(10, 4.0), &phi, -1.0).is_err());
        let mut r = Vector::from_element(10, 1.0);
        r[3] = f64::NAN;
        assert!(Dual::reps(&r, &phi, 1.0).is_err());
        // ε beyond log N: the bound cannot be active, η rests at its floor and
        // all weight goes to the best sample.
        let r = Vector::from_vec(vec![0.0, 1.0, 2.0]);
        let s = Dual::reps(&r, &Matrix::zeros(3, 0), 5.0)
            .unwrap()
            .solve(&DualOptions::default())
            .unwrap();
        assert!(s.eta > 0.0 && (s.weights[2] - 1.0).abs() < 1e-9);
    }
}
