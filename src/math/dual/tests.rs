//! Tests of the dual kernel: derivatives against finite differences, the
//! bounds met at the solution, scale invariance, degenerate and bad input,
//! and HiREPS reducing to REPS with one option.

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

/// A HiREPS problem: N samples, O options, log-responsibilities of
/// random logits normalised per sample.
fn hireps_problem(n: usize, o: usize, k: usize, seed: u64) -> (Vector, Matrix, Matrix) {
    let (r, phi) = problem(n, k, seed);
    let mut rng = from_seed(seed + 100);
    let mut lr = Matrix::from_fn(n, o, |_, _| 2.0 * randn_vector(1, &mut rng)[0]);
    for mut row in lr.row_iter_mut() {
        let m = row.max();
        let lse = m + row.iter().map(|x| (x - m).exp()).sum::<f64>().ln();
        row.add_scalar_mut(-lse);
    }
    (r, phi, lr)
}

#[test]
fn hireps_gradient_and_hessian_match_finite_differences() {
    // Central differences with h = 1e-6: truncation error O(h² g‴) ≈ 1e-12,
    // round-off ≈ 1e-16·|g|/h ≈ 1e-9 for |g| ~ 10, so the analytic
    // derivatives must agree to 1e-6 relative (1e-5 for the Hessian, whose
    // differences are of gradients).
    let (r, phi, lr) = hireps_problem(40, 4, 2, 4);
    let dual = Dual::hireps(&r, &phi, &lr, 0.5, 0.8).unwrap();
    assert_eq!(dual.dim(), 4);
    let x0 = Vector::from_vec(vec![1.3, 0.4, 0.2, -0.3]);
    let ev = dual.eval_at(&x0);
    assert!((ev.value - dual.value_at(&x0)).abs() < 1e-12);
    let h = 1e-6;
    for j in 0..4 {
        let mut xp = x0.clone();
        let mut xm = x0.clone();
        xp[j] += h;
        xm[j] -= h;
        let fd = (dual.value_at(&xp) - dual.value_at(&xm)) / (2.0 * h);
        assert!(
            (fd - ev.grad[j]).abs() < 1e-6 * (1.0 + fd.abs()),
            "grad {j}: {fd} vs {}",
            ev.grad[j]
        );
        let gp = dual.eval_at(&xp).grad;
        let gm = dual.eval_at(&xm).grad;
        for i in 0..4 {
            let fdh = (gp[i] - gm[i]) / (2.0 * h);
            assert!(
                (fdh - ev.hess[(i, j)]).abs() < 1e-5 * (1.0 + fdh.abs()),
                "hess {i},{j}: {fdh} vs {}",
                ev.hess[(i, j)]
            );
        }
    }
    // The closed form W_io ∝ p̃^{1+ξ/η} exp((R − vᵀφ)/η), computed naively.
    let (eta, xi) = (x0[0], x0[1]);
    let v = x0.rows(2, 2).into_owned();
    let phi_hat = phi.row_sum() / 40.0;
    let mut z = Vec::new();
    for i in 0..40 {
        for o in 0..4 {
            let adv = r[i] + (&phi_hat - phi.row(i)).dot(&v.transpose());
            z.push(((1.0 + xi / eta) * lr[(i, o)] + adv / eta).exp());
        }
    }
    let sz: f64 = z.iter().sum();
    for (j, zj) in z.iter().enumerate() {
        assert!((zj / sz - ev.weights[j]).abs() < 1e-12);
    }
}

#[test]
fn hireps_solution_meets_both_bounds() {
    let (r, phi, lr) = hireps_problem(200, 5, 1, 6);
    let h0 = -lr.map(f64::exp).component_mul(&lr).sum() / 200.0;
    for kappa in [0.3 * h0, 0.6 * h0, 10.0] {
        let s = Dual::hireps(&r, &phi, &lr, 0.5, kappa)
            .unwrap()
            .solve(&DualOptions::default())
            .unwrap();
        assert!(s.converged && s.eta > 0.0 && s.xi >= 0.0);
        // Active bounds hold to the solver's gradient tolerance (1e-9 in
        // normalised units; ∂g/∂ξ = κ − cross-entropy, ∂g/∂η = ε − KL).
        assert!((s.kl - 0.5).abs() < 1e-6, "kl {}", s.kl);
        assert!(
            s.cross_entropy <= kappa + 1e-6,
            "{} > {kappa}",
            s.cross_entropy
        );
        if kappa < 1.0 {
            assert!(s.xi > 0.0 && (s.cross_entropy - kappa).abs() < 1e-6);
        } else {
            assert_eq!(s.xi, 0.0, "an inactive bound leaves ξ at 0");
        }
        assert!((s.weights.sum() - 1.0).abs() < 1e-12);
    }
}

#[test]
fn one_option_hireps_is_reps() {
    // p̃ = 1 for the single option: c = ℓ = 0 and ∂g/∂ξ = κ > 0 holds ξ
    // at 0, so the solver takes REPS's steps.
    let (r, phi) = problem(150, 2, 8);
    let a = Dual::reps(&r, &phi, 0.7)
        .unwrap()
        .solve(&DualOptions::default())
        .unwrap();
    let b = Dual::hireps(&r, &phi, &Matrix::zeros(150, 1), 0.7, 5.0)
        .unwrap()
        .solve(&DualOptions::default())
        .unwrap();
    assert_eq!(b.xi, 0.0);
    assert!((&a.weights - &b.weights).amax() < 1e-12);
    assert!((a.eta - b.eta).abs() < 1e-9 * a.eta);
    assert!(Dual::hireps(&r, &phi, &Matrix::zeros(150, 1), 0.7, 0.0).is_err());
    assert!(Dual::hireps(&r, &phi, &Matrix::zeros(150, 0), 0.7, 1.0).is_err());
}

#[test]
fn sample_log_weights_equal_duplicated_samples() {
    // Weighting sample i by ω_i ∝ c_i (integer counts) is the same problem as
    // repeating it c_i times: same η, ξ and KL, and each weighted row's weight
    // equals the sum over its copies. (No context features, so the mean φ̂ of
    // the duplicated set cannot differ.)
    let (r, _, lr) = hireps_problem(40, 3, 0, 7);
    let counts: Vec<usize> = (0..40).map(|i| 1 + i % 3).collect();
    let total: usize = counts.iter().sum();
    let mut r2 = Vector::zeros(total);
    let mut lr2 = Matrix::zeros(total, 3);
    let mut j = 0;
    for (i, &c) in counts.iter().enumerate() {
        for _ in 0..c {
            r2[j] = r[i];
            lr2.row_mut(j).copy_from(&lr.row(i));
            j += 1;
        }
    }
    let log_w = Vector::from_fn(40, |i, _| (counts[i] as f64).ln() + 5.0);
    // The solver stops once the Newton decrement is below 1e-13 (the round-off
    // of g); the two problems are scaled by different std(r), so their η can
    // differ by ~√(1e-13/h) ≈ 1e-7 relative although the functions agree.
    let weighted = Dual::hireps(&r, &Matrix::zeros(40, 0), &lr, 0.5, 0.6)
        .unwrap()
        .with_sample_log_weights(&log_w)
        .unwrap()
        .solve(&DualOptions::default())
        .unwrap();
    let repeated = Dual::hireps(&r2, &Matrix::zeros(total, 0), &lr2, 0.5, 0.6)
        .unwrap()
        .solve(&DualOptions::default())
        .unwrap();
    assert!(weighted.converged && repeated.converged);
    // The same function: value and gradient agree at any (η, ξ).
    let wd = Dual::hireps(&r, &Matrix::zeros(40, 0), &lr, 0.5, 0.6)
        .unwrap()
        .with_sample_log_weights(&log_w)
        .unwrap();
    let rd = Dual::hireps(&r2, &Matrix::zeros(total, 0), &lr2, 0.5, 0.6).unwrap();
    for (eta, xi) in [(0.3, 0.0), (1.0, 0.5), (4.0, 2.0)] {
        let x = wd.point(eta, xi, &Vector::zeros(0));
        let (ew, er) = (wd.eval_at(&x), rd.eval_at(&x));
        assert!((ew.value - er.value).abs() < 1e-12 * er.value.abs().max(1.0));
        assert!((&ew.grad - &er.grad).amax() < 1e-12 * er.grad.amax().max(1.0));
    }
    assert!(
        (weighted.eta - repeated.eta).abs() < 1e-6 * repeated.eta,
        "{} vs {}",
        weighted.eta,
        repeated.eta
    );
    assert!((weighted.xi - repeated.xi).abs() < 1e-6 * (1.0 + repeated.xi));
    assert!((weighted.kl - repeated.kl).abs() < 1e-7);
    let mut j = 0;
    for (i, &c) in counts.iter().enumerate() {
        for o in 0..3 {
            let sum: f64 = (0..c).map(|k| repeated.weights[(j + k) * 3 + o]).sum();
            assert!(
                (weighted.weights[i * 3 + o] - sum).abs() < 1e-8,
                "sample {i}, option {o}"
            );
        }
        j += c;
    }
    // Equal log-weights change nothing.
    let plain = Dual::hireps(&r, &Matrix::zeros(40, 0), &lr, 0.5, 0.6).unwrap();
    let same = plain
        .clone()
        .with_sample_log_weights(&Vector::from_element(40, -3.0))
        .unwrap();
    let (a, b) = (
        plain.solve(&DualOptions::default()).unwrap(),
        same.solve(&DualOptions::default()).unwrap(),
    );
    assert!((a.eta - b.eta).abs() < 1e-12 * a.eta && (a.kl - b.kl).abs() < 1e-12);
    // A non-finite log-weight (a sample the proposal cannot have drawn) is an error.
    let mut bad = log_w.clone();
    bad[3] = f64::NEG_INFINITY;
    assert!(plain.with_sample_log_weights(&bad).is_err());
}

#[test]
fn log_weights_are_the_logs_of_the_weights() {
    // softmax(log_weights) = weights at the solution, for REPS and HiREPS,
    // and the logs stay finite where the weights underflow.
    let (r, phi, lr) = hireps_problem(60, 3, 2, 11);
    for dual in [
        Dual::reps(&r, &phi, 0.7).unwrap(),
        Dual::hireps(&r, &phi, &lr, 0.7, 0.5).unwrap(),
    ] {
        let sol = dual.solve(&DualOptions::default()).unwrap();
        let lw = dual.log_weights(&sol);
        let m = lw.max();
        let e = lw.map(|x| (x - m).exp());
        let w = &e / e.sum();
        assert!(
            (&w - &sol.weights).amax() < 1e-12,
            "{}",
            (&w - &sol.weights).amax()
        );
    }
    let mut r2 = r.clone();
    r2[0] = -1e4; // exp((R_0 − max)/η) underflows to 0
    let dual = Dual::reps(&r2, &phi, 0.7).unwrap();
    let sol = dual.solve(&DualOptions::default()).unwrap();
    assert_eq!(sol.weights[0], 0.0);
    assert!(dual.log_weights(&sol)[0].is_finite());
}

/// The returns and context features of `tests/fixtures/reps_dual_hockey_batch.txt`.
fn hockey_batch() -> (Vector, Matrix) {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/reps_dual_hockey_batch.txt"
    ))
    .unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 100);
    let r = Vector::from_iterator(rows.len(), rows.iter().map(|x| x[0]));
    let phi = Matrix::from_fn(rows.len(), 3, |i, j| rows[i][j + 1]);
    (r, phi)
}

/// A batch of hockey target shooting (N = 100 REPS rollouts, returns and
/// linear features of the 3-D context, iteration 38 of a model-free REPS
/// trial) on which the solver once stopped after 6 steps at η ≈ 2e-5 with
/// KL = log N = 4.6 against ε = 1 (all weight on one sample): from η = 0.1
/// the Newton step drove η towards 0 while ∂g/∂η < 0. Now it converges with
/// the bound active, the features matched, and the dual's value equal to
/// the weighted mean return (strong duality, the bound's term zero there).
#[test]
fn a_hockey_batch_that_once_stalled_the_solver_meets_the_bound() {
    let (r, phi) = hockey_batch();
    let s = Dual::reps(&r, &phi, 1.0)
        .unwrap()
        .solve(&DualOptions::default())
        .unwrap();
    assert!(s.converged, "{} iterations", s.iterations);
    // |∇g| ≤ 1e-9 in standardised units (std r ≈ 0.3 here).
    assert!((s.kl - 1.0).abs() < 1e-8, "kl {}", s.kl);
    assert!(s.feature_error < 1e-8, "feature error {}", s.feature_error);
    let primal: f64 = s.weights.iter().zip(r.iter()).map(|(w, r)| w * r).sum();
    assert!(
        (s.value - primal).abs() < 1e-8,
        "dual {} vs primal {primal}",
        s.value
    );
    assert!(s.ess > 10.0, "ess {}", s.ess);
}

/// A solve cut off before it converges (one Newton step) still keeps the
/// KL bound: η alone is raised until KL = ε (bisection on log η, to far
/// below 1e-9), on a random problem and on the hockey batch.
#[test]
fn a_solve_stopped_early_still_keeps_the_kl_bound() {
    let opts = DualOptions {
        max_iter: 1,
        ..DualOptions::default()
    };
    let (r, phi) = problem(200, 2, 2);
    for eps in [0.1, 1.0] {
        let s = Dual::reps(&r, &phi, eps).unwrap().solve(&opts).unwrap();
        assert!(!s.converged);
        assert!(s.kl <= eps + 1e-9, "kl {} for ε {eps}", s.kl);
    }
    let (r, phi) = hockey_batch();
    let s = Dual::reps(&r, &phi, 1.0).unwrap().solve(&opts).unwrap();
    assert!(!s.converged);
    assert!((s.kl - 1.0).abs() < 1e-9, "kl {}", s.kl);
}
