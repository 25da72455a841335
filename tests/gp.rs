//! Gaussian processes (model::gp): predictions against the closed form and
//! against friedrich, FITC against the exact GP, hyper-parameter recovery,
//! posterior samples against the predictive moments, bad input, and the
//! script bindings.

use modpol::math::{Matrix, Vector};
use modpol::model::{Gp, GpOptions, Hyper, Sparse};
use rand::Rng as _;
use rand_distr::{Distribution, StandardNormal};

#[path = "common/gp_kernel.rs"]
mod gp_kernel;
use gp_kernel::{k, row};

/// The GP posterior by hand: K, its full inverse, and the constant prior
/// mean the GP uses (the targets' mean). Returns mean, covariance of f at
/// `xs`, and log p(y).
fn closed_form(x: &Matrix, y: &Vector, h: &Hyper, xs: &Matrix) -> (Vector, Matrix, f64) {
    let n = x.nrows();
    let kxx = Matrix::from_fn(n, n, |i, j| {
        k(&row(x, i), &row(x, j), h) + if i == j { h.noise_std.powi(2) } else { 0.0 }
    });
    let inv = kxx.clone().try_inverse().unwrap();
    let mu = y.mean();
    let yc = y.map(|v| v - mu);
    let ks = Matrix::from_fn(xs.nrows(), n, |i, j| k(&row(xs, i), &row(x, j), h));
    let kss = Matrix::from_fn(xs.nrows(), xs.nrows(), |i, j| {
        k(&row(xs, i), &row(xs, j), h)
    });
    let mean = (&ks * &inv * &yc).map(|v| v + mu);
    let cov = kss - &ks * &inv * ks.transpose();
    let ll = -0.5 * yc.dot(&(&inv * &yc))
        - 0.5 * kxx.determinant().ln()
        - 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();
    (mean, cov, ll)
}

fn small_data() -> (Matrix, Vector) {
    let x = Matrix::from_fn(12, 2, |i, j| {
        ((i * 5 + j * 3) % 12) as f64 * 0.4 - 2.0 + 0.1 * j as f64
    });
    let y = Vector::from_fn(12, |i, _| (x[(i, 0)]).sin() * 3.0 + 0.5 * x[(i, 1)] + 10.0);
    (x, y)
}

fn col(v: &Vector) -> Matrix {
    Matrix::from_column_slice(v.len(), 1, v.as_slice())
}

fn hyper(ls: &[f64], sf: f64, sn: f64) -> Hyper {
    Hyper {
        lengthscales: Vector::from_row_slice(ls),
        signal_std: sf,
        noise_std: sn,
    }
}

#[test]
fn predictions_equal_the_closed_form() {
    let (x, y) = small_data();
    let h = hyper(&[0.8, 2.5], 2.0, 0.3);
    let gp = Gp::with_hyper(
        &x,
        &col(&y),
        std::slice::from_ref(&h),
        &GpOptions::default(),
    )
    .unwrap();
    let xs = Matrix::from_fn(7, 2, |i, j| i as f64 * 0.6 - 2.1 + j as f64 * 0.2);
    let (mean, var) = gp.predict(&xs).unwrap();
    let (m, c, ll) = closed_form(&x, &y, &h, &xs);
    for i in 0..7 {
        assert!((mean[(i, 0)] - m[i]).abs() < 1e-10 * m.amax(), "mean {i}");
        assert!(
            (var[(i, 0)] - c[(i, i)]).abs() < 1e-10 * 4.0,
            "variance {i}"
        );
    }
    assert!(
        (gp.log_likelihood() - ll).abs() < 1e-10 * ll.abs(),
        "{} vs {ll}",
        gp.log_likelihood()
    );
    assert!((gp.noise_variance()[0] - 0.09).abs() < 1e-15);
    let back = &gp.hyper()[0];
    assert!((back.lengthscales[0] - 0.8).abs() < 1e-12 && (back.signal_std - 2.0).abs() < 1e-12);
    assert_eq!(
        (gp.len(), gp.input_dim(), gp.output_dim(), gp.is_sparse()),
        (12, 2, 1, false)
    );
}

#[test]
fn several_outputs_are_independent_gps() {
    let (x, y) = small_data();
    let y2 = y.map(|v| (v - 10.0).powi(2));
    let t = Matrix::from_columns(&[y.clone(), y2.clone()]);
    let hs = [hyper(&[0.8, 2.5], 2.0, 0.3), hyper(&[1.5, 0.7], 4.0, 0.1)];
    let gp = Gp::with_hyper(&x, &t, &hs, &GpOptions::default()).unwrap();
    let xs = Matrix::from_fn(5, 2, |i, j| i as f64 * 0.7 - 1.5 + j as f64 * 0.1);
    let (mean, var) = gp.predict(&xs).unwrap();
    let mut ll = 0.0;
    for (o, yo) in [y, y2].iter().enumerate() {
        let (m, c, l) = closed_form(&x, yo, &hs[o], &xs);
        ll += l;
        for i in 0..5 {
            assert!((mean[(i, o)] - m[i]).abs() < 1e-10 * m.amax());
            assert!((var[(i, o)] - c[(i, i)]).abs() < 1e-10 * hs[o].signal_std.powi(2));
        }
    }
    assert!((gp.log_likelihood() - ll).abs() < 1e-10 * ll.abs());
}

/// The single-point path (what model rollouts use) gives what a batch
/// prediction gives for the same point, exact and FITC, every output: the
/// same sums in a different order, so to 1e-12 of the output's scale. Five
/// outputs fill one group of four SIMD lanes and part of a second (the
/// padding lanes must not leak); an exact GP on 300 points is past the
/// lanes' largest basis (256) and takes the per-output path.
#[test]
fn one_point_predictions_equal_batch_predictions() {
    let p = 5;
    let hs = [
        hyper(&[0.8, 1.5, 3.0], 1.2, 0.05),
        hyper(&[0.5, 2.0, 1.0], 0.7, 0.1),
        hyper(&[1.1, 0.9, 2.5], 2.0, 0.2),
        hyper(&[3.0, 0.6, 0.7], 0.4, 0.03),
        hyper(&[0.9, 4.0, 1.3], 1.5, 0.3),
    ];
    let xs = Matrix::from_fn(9, 3, |i, j| i as f64 * 0.4 - 1.8 + j as f64 * 0.15);
    for (n, sparse) in [
        (120, Sparse::Never),
        (120, Sparse::Always),
        (300, Sparse::Never),
    ] {
        let x = Matrix::from_fn(n, 3, |i, j| ((i * (j + 2) * 7919) % 97) as f64 / 30.0 - 1.5);
        let t = Matrix::from_fn(n, p, |i, o| {
            (x[(i, 0)] * (o + 1) as f64).sin() + 0.5 * x[(i, 1)] - 0.2 * x[(i, 2)] * o as f64
        });
        let opts = GpOptions {
            sparse,
            inducing: 30,
            ..Default::default()
        };
        let gp = Gp::with_hyper(&x, &t, &hs, &opts).unwrap();
        let (mean, var) = gp.predict(&xs).unwrap();
        for i in 0..xs.nrows() {
            let (m, v) = gp.predict_point(&row(&xs, i)).unwrap();
            assert_eq!((m.len(), v.len()), (p, p));
            for o in 0..p {
                let scale = hs[o].signal_std.powi(2);
                assert!(
                    (m[o] - mean[(i, o)]).abs() < 1e-12 * scale,
                    "n {n} {sparse:?} mean {i} {o}: {} against {}",
                    m[o],
                    mean[(i, o)]
                );
                assert!(
                    (v[o] - var[(i, o)]).abs() < 1e-12 * scale,
                    "n {n} {sparse:?} variance {i} {o}: {} against {}",
                    v[o],
                    var[(i, o)]
                );
            }
        }
        let e = gp
            .predict_point(&[0.0, f64::NAN, 1.0])
            .unwrap_err()
            .to_string();
        assert!(e.contains("coordinate 1 of the point is NaN"), "{e}");
        let e = gp.predict_point(&[0.0, 1.0]).unwrap_err().to_string();
        assert!(
            e.contains("expected a point with 3 input dimensions, got 2"),
            "{e}"
        );
    }
}

/// friedrich 0.6 has an isotropic squared-exponential kernel (amplitude =
/// σ_f²) and a constant prior mean: with fixed hyper-parameters and the
/// same constant (the targets' mean) both compute the same posterior.
/// (Its `likelihood()` sums log k(x,x) + σ² where log |K| belongs, so the
/// log-likelihoods are not compared.)
#[test]
fn predictions_agree_with_friedrich() {
    use friedrich::gaussian_process::GaussianProcess;
    use friedrich::kernel::Gaussian;
    use friedrich::prior::ConstantPrior;
    let (x, y) = small_data();
    let (ell, sf, sn) = (1.3, 1.7, 1.1);
    let gp = Gp::with_hyper(
        &x,
        &col(&y),
        &[hyper(&[ell, ell], sf, sn)],
        &GpOptions::default(),
    )
    .unwrap();
    let rows: Vec<Vec<f64>> = (0..x.nrows()).map(|i| row(&x, i)).collect();
    let theirs = GaussianProcess::builder(rows, y.iter().copied().collect::<Vec<f64>>())
        .set_prior(ConstantPrior::new(y.mean()))
        .set_kernel(Gaussian::new(ell, sf * sf))
        .set_noise(sn)
        .train();
    let xs = Matrix::from_fn(9, 2, |i, j| i as f64 * 0.5 - 2.2 + j as f64 * 0.3);
    let (mean, var) = gp.predict(&xs).unwrap();
    let qs: Vec<Vec<f64>> = (0..xs.nrows()).map(|i| row(&xs, i)).collect();
    let (m2, v2) = theirs.predict_mean_variance(&qs);
    for i in 0..9 {
        assert!(
            (mean[(i, 0)] - m2[i]).abs() < 1e-10 * 12.0,
            "mean {i}: {} vs {}",
            mean[(i, 0)],
            m2[i]
        );
        assert!(
            (var[(i, 0)] - v2[i]).abs() < 1e-10 * sf * sf,
            "variance {i}: {} vs {}",
            var[(i, 0)],
            v2[i]
        );
    }
}

/// Data drawn from a GP with known hyper-parameters (joint draw through
/// the Cholesky factor of K): the fit recovers them.
fn draw_from_gp(n: usize, h: &Hyper, seed: u64) -> (Matrix, Vector) {
    let d = h.lengthscales.len();
    let mut g = modpol::rng::from_seed(seed);
    let x = Matrix::from_fn(n, d, |_, _| g.random_range(0.0..4.0));
    let kxx = Matrix::from_fn(n, n, |i, j| {
        k(&row(&x, i), &row(&x, j), h) + if i == j { 1e-8 } else { 0.0 }
    });
    let l = kxx.cholesky().unwrap().l();
    let z = Vector::from_fn(n, |_, _| StandardNormal.sample(&mut g));
    let f = l * z;
    let y = Vector::from_fn(n, |i, _| {
        f[i] + h.noise_std * <StandardNormal as Distribution<f64>>::sample(&StandardNormal, &mut g)
    });
    (x, y)
}

#[test]
fn fitting_recovers_known_lengthscales_and_flags_an_irrelevant_input() {
    // Input 2 is irrelevant: its length-scale is huge (the data do not vary along it).
    let truth = hyper(&[0.5, 1.5, 1e6], 1.0, 0.05);
    let (x, y) = draw_from_gp(300, &truth, 7);
    let gp = Gp::fit(&x, &col(&y), &GpOptions::default()).unwrap();
    let h = &gp.hyper()[0];
    eprintln!("recovered: {h:?}");
    let ratio = |a: f64, b: f64| (a / b).max(b / a);
    assert!(
        ratio(h.lengthscales[0], 0.5) < 1.3,
        "ℓ0 = {}",
        h.lengthscales[0]
    );
    assert!(
        ratio(h.lengthscales[1], 1.5) < 1.3,
        "ℓ1 = {}",
        h.lengthscales[1]
    );
    assert!(
        h.lengthscales[2] > 10.0 * h.lengthscales[1],
        "ℓ2 = {}",
        h.lengthscales[2]
    );
    assert!(ratio(h.noise_std, 0.05) < 1.3, "σn = {}", h.noise_std);
    assert!(ratio(h.signal_std, 1.0) < 2.0, "σf = {}", h.signal_std);
}

/// The noise a chained prediction draws is the fitted noise above the
/// conditioning floor: none for a noise-free smooth function (whose fit sits
/// at the floor), and σ_n² − (floor · std y)² for noisy data, which recovers
/// the data's true noise variance. Measured on 300 points: σ_e² = 0.0113 for
/// a true 0.01; the tolerance (20 %) is about 2.5 standard errors (8 %) of a
/// variance estimated from 300 residuals.
#[test]
fn only_the_noise_above_the_floor_is_drawn() {
    let opts = GpOptions::default();
    let smooth = hyper(&[0.8, 1.2], 1.0, 0.0);
    let (x, y) = draw_from_gp(300, &smooth, 3);
    let gp = Gp::fit(&x, &col(&y), &opts).unwrap();
    let std_y = (y.map(|v| (v - y.mean()).powi(2)).sum() / y.len() as f64).sqrt();
    let floor2 = (opts.noise_floor * std_y).powi(2);
    // At the floor: σ_n² is the floor's (to rounding), and nothing is drawn.
    assert!(
        (gp.noise_variance()[0] - floor2).abs() < 1e-9 * floor2,
        "σ_n² = {:e}, floor² = {floor2:e}",
        gp.noise_variance()[0]
    );
    assert!(gp.excess_noise_variance()[0] < 1e-9 * floor2);
    let noisy = hyper(&[0.8, 1.2], 1.0, 0.1);
    let (x, y) = draw_from_gp(300, &noisy, 4);
    let gp = Gp::fit(&x, &col(&y), &opts).unwrap();
    let std_y = (y.map(|v| (v - y.mean()).powi(2)).sum() / y.len() as f64).sqrt();
    let floor2 = (opts.noise_floor * std_y).powi(2);
    let e = gp.excess_noise_variance()[0];
    assert!(
        (e - (gp.noise_variance()[0] - floor2)).abs() < 1e-15,
        "σ_e² = {e:e}"
    );
    assert!(
        (e - 0.01).abs() < 0.2 * 0.01,
        "σ_e² = {e}, true noise variance 0.01"
    );
}

/// A refit from the previous fit's hyper-parameters (what GPREPS does after
/// every rollout) ends where a fit from scratch ends, in the same basin, and
/// a refit from the optimum of the same data stays there. Wrong-sized start
/// values are a clear error.
#[test]
fn a_refit_from_earlier_hyper_parameters_reaches_the_fresh_fits_optimum() {
    let truth = hyper(&[0.6, 1.8], 1.0, 0.05);
    let (x, y) = draw_from_gp(300, &truth, 11);
    let opts = GpOptions {
        max_iterations: 200,
        ..Default::default()
    };
    let head = |m: usize| (x.rows(0, m).into_owned(), col(&y.rows(0, m).into_owned()));
    let (x250, y250) = head(250);
    let before = Gp::fit(&x250, &y250, &opts).unwrap();
    let (x300, y300) = head(300);
    let fresh = Gp::fit(&x300, &y300, &opts).unwrap();
    let warm = Gp::fit_from(&x300, &y300, &opts, &before.hyper()).unwrap();
    let again = Gp::fit_from(&x300, &y300, &opts, &fresh.hyper()).unwrap();
    let (lf, lw, la) = (
        fresh.log_likelihood(),
        warm.log_likelihood(),
        again.log_likelihood(),
    );
    eprintln!("log-likelihood: fresh {lf:.9}, warm {lw:.9}, again {la:.9}");
    for (h, g) in [(&warm.hyper()[0], "warm"), (&again.hyper()[0], "again")] {
        let f = &fresh.hyper()[0];
        for t in 0..2 {
            let r = (h.lengthscales[t] / f.lengthscales[t]).ln().abs();
            // Measured 8e-6: the likelihood is flat near its optimum, so
            // ℓ is known to about the square root of the cost tolerance.
            assert!(
                r < 1e-4,
                "{g}: ℓ{t} {} vs {}",
                h.lengthscales[t],
                f.lengthscales[t]
            );
        }
    }
    // L-BFGS stops when the likelihood changes by less than 1e-9 n per
    // step: both fits are that close to the optimum.
    assert!((lw - lf).abs() < 1e-9 * 300.0, "warm {lw} vs fresh {lf}");
    assert!(la >= lf - 1e-9 * lf.abs(), "again {la} vs fresh {lf}");
    let e = Gp::fit_from(&x300, &y300, &opts, &[])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("one set of hyper-parameters per output: 1 outputs, got 0"),
        "{e}"
    );
    let short = hyper(&[0.6], 1.0, 0.05);
    let e = Gp::fit_from(&x300, &y300, &opts, &[short])
        .unwrap_err()
        .to_string();
    assert!(e.contains("1 length-scales for 2 input dimensions"), "{e}");
}

#[test]
fn fitting_is_deterministic_and_independent_of_the_thread_count() {
    let truth = hyper(&[0.7, 2.0], 1.0, 0.1);
    let (x, y) = draw_from_gp(120, &truth, 3);
    let t = Matrix::from_columns(&[y.clone(), y.map(|v| v * v)]);
    let opts = GpOptions {
        restarts: 2,
        ..GpOptions::default()
    };
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    };
    let fit = |n| pool(n).install(|| Gp::fit(&x, &t, &opts).unwrap());
    let (a, b) = (fit(1), fit(2));
    let xs = Matrix::from_fn(50, 2, |i, j| (i as f64 * 0.08) + j as f64);
    let pa = pool(1).install(|| a.predict(&xs).unwrap());
    let pb = pool(2).install(|| b.predict(&xs).unwrap());
    assert_eq!(a.hyper(), b.hyper());
    assert_eq!(pa, pb);
    assert_eq!(a.log_likelihood().to_bits(), b.log_likelihood().to_bits());
}

#[test]
fn sparse_fits_are_identical_at_one_and_two_threads() {
    let truth = hyper(&[0.7, 2.0], 1.0, 0.1);
    let (x, y) = draw_from_gp(300, &truth, 4);
    let t = Matrix::from_columns(&[y.clone(), y.map(|v| v.sin())]);
    let opts = GpOptions {
        sparse: Sparse::Always,
        inducing: 40,
        hyper_subset: 100,
        ..GpOptions::default()
    };
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    };
    let xs = Matrix::from_fn(700, 2, |i, j| (i as f64 * 0.006) + j as f64);
    let run = |n| {
        pool(n).install(|| {
            let g = Gp::fit(&x, &t, &opts).unwrap();
            let p = g.predict(&xs).unwrap();
            let s = g
                .sample(
                    &xs.rows(0, 30).into_owned(),
                    true,
                    &mut modpol::rng::from_seed(9),
                )
                .unwrap();
            (g.hyper(), p, s, g.log_likelihood().to_bits())
        })
    };
    assert_eq!(run(1), run(2));
}

#[test]
fn fitc_with_every_point_inducing_equals_the_exact_gp() {
    let (x, y) = small_data();
    let h = [hyper(&[0.8, 2.5], 2.0, 0.3)];
    let exact = Gp::with_hyper(
        &x,
        &col(&y),
        &h,
        &GpOptions {
            sparse: Sparse::Never,
            ..Default::default()
        },
    )
    .unwrap();
    let fitc = Gp::with_hyper(
        &x,
        &col(&y),
        &h,
        &GpOptions {
            sparse: Sparse::Always,
            inducing: 100,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(fitc.is_sparse() && !exact.is_sparse());
    let xs = Matrix::from_fn(20, 2, |i, j| i as f64 * 0.25 - 2.5 + j as f64 * 0.1);
    let (m1, v1) = exact.predict(&xs).unwrap();
    let (m2, v2) = fitc.predict(&xs).unwrap();
    assert!((&m1 - &m2).amax() < 1e-8, "{}", (&m1 - &m2).amax());
    assert!((&v1 - &v2).amax() < 1e-8, "{}", (&v1 - &v2).amax());
    let (l1, l2) = (exact.log_likelihood(), fitc.log_likelihood());
    assert!((l1 - l2).abs() < 1e-8 * l1.abs(), "{l1} vs {l2}");
}

#[test]
fn fitc_with_fewer_inducing_points_is_close_to_exact_on_smooth_data() {
    let n = 600;
    let x = Matrix::from_fn(n, 1, |i, _| i as f64 * 10.0 / n as f64);
    let y = Vector::from_fn(n, |i, _| {
        (x[(i, 0)]).sin() + 0.1 * ((i * 7919) % 13) as f64 / 13.0
    });
    let h = [hyper(&[1.0], 1.0, 0.1)];
    let exact = Gp::with_hyper(
        &x,
        &col(&y),
        &h,
        &GpOptions {
            sparse: Sparse::Never,
            ..Default::default()
        },
    )
    .unwrap();
    let fitc = Gp::with_hyper(
        &x,
        &col(&y),
        &h,
        &GpOptions {
            sparse: Sparse::Always,
            inducing: 40,
            ..Default::default()
        },
    )
    .unwrap();
    let xs = Matrix::from_fn(200, 1, |i, _| i as f64 * 0.05);
    let (m1, v1) = exact.predict(&xs).unwrap();
    let (m2, v2) = fitc.predict(&xs).unwrap();
    let (dm, dv) = ((&m1 - &m2).amax(), (&v1 - &v2).amax());
    let (l1, l2) = (exact.log_likelihood(), fitc.log_likelihood());
    eprintln!(
        "FITC m = 40 of n = 600: |Δmean| {dm:.2e}, |Δvar| {dv:.2e}, log-lik {l1:.4} vs {l2:.4}"
    );
    // 40 inducing inputs 0.25 apart against a length-scale of 1: the
    // Nyström approximation of the kernel leaves differences of ~5e-9 here
    // (measured); the bounds are 20 times that.
    assert!(dm < 1e-7, "mean differs by {dm}");
    assert!(dv < 1e-7, "variance differs by {dv}");
    assert!((l1 - l2).abs() < 1e-7 * l1.abs(), "{l1} vs {l2}");
}

#[test]
fn automatic_sparsity_starts_above_the_threshold() {
    let n = 300;
    let x = Matrix::from_fn(n, 2, |i, j| ((i * (j + 2) * 131) % 97) as f64 / 20.0);
    let y = Vector::from_fn(n, |i, _| (x[(i, 0)]).sin() * (x[(i, 1)] * 0.5).cos());
    let opts = GpOptions {
        sparse_above: 200,
        inducing: 60,
        hyper_subset: 100,
        ..Default::default()
    };
    let gp = Gp::fit(&x, &col(&y), &opts).unwrap();
    assert!(gp.is_sparse());
    assert_eq!(gp.inducing_inputs().unwrap().shape(), (60, 2));
    let (m, _) = gp.predict(&x.rows(0, 20).into_owned()).unwrap();
    assert!((m.column(0) - y.rows(0, 20)).amax() < 0.1);
    let exact = Gp::fit(
        &x,
        &col(&y),
        &GpOptions {
            sparse_above: 300,
            ..opts.clone()
        },
    )
    .unwrap();
    assert!(!exact.is_sparse());
}

#[test]
fn per_point_samples_match_the_predictive_moments() {
    let (x, y) = small_data();
    let gp = Gp::with_hyper(
        &x,
        &col(&y),
        &[hyper(&[0.8, 2.5], 2.0, 0.3)],
        &GpOptions::default(),
    )
    .unwrap();
    let xs = Matrix::from_row_slice(3, 2, &[0.1, 0.2, -1.0, 3.0, 5.0, 5.0]);
    let (mean, var) = gp.predict(&xs).unwrap();
    let mut rng = modpol::rng::from_seed(11);
    let draws = 20_000;
    let mut sum = Vector::zeros(3);
    let mut sq = Vector::zeros(3);
    for _ in 0..draws {
        let s = gp.sample(&xs, false, &mut rng).unwrap();
        for i in 0..3 {
            sum[i] += s[(i, 0)];
            sq[i] += s[(i, 0)].powi(2);
        }
    }
    let n = draws as f64;
    for i in 0..3 {
        let m = sum[i] / n;
        let v = sq[i] / n - m * m;
        // 4.5 standard errors: a false alarm once in ~10⁵ runs of a fixed seed.
        let se_m = (var[(i, 0)] / n).sqrt();
        let se_v = var[(i, 0)] * (2.0 / (n - 1.0)).sqrt();
        assert!(
            (m - mean[(i, 0)]).abs() < 4.5 * se_m,
            "mean {i}: {m} vs {}",
            mean[(i, 0)]
        );
        assert!(
            (v - var[(i, 0)]).abs() < 4.5 * se_v,
            "variance {i}: {v} vs {}",
            var[(i, 0)]
        );
    }
}

#[test]
fn joint_samples_have_the_posterior_covariance() {
    let (x, y) = small_data();
    let h = hyper(&[0.8, 2.5], 2.0, 0.3);
    let gp = Gp::with_hyper(
        &x,
        &col(&y),
        std::slice::from_ref(&h),
        &GpOptions::default(),
    )
    .unwrap();
    let xs = Matrix::from_row_slice(3, 2, &[0.1, 0.2, 0.5, 0.4, 4.0, 1.0]);
    let (m, c, _) = closed_form(&x, &y, &h, &xs);
    let mut rng = modpol::rng::from_seed(5);
    let draws = 20_000;
    let mut s = Vec::with_capacity(draws);
    for _ in 0..draws {
        s.push(
            gp.sample(&xs, true, &mut rng)
                .unwrap()
                .column(0)
                .into_owned(),
        );
    }
    let n = draws as f64;
    let mean = s.iter().fold(Vector::zeros(3), |a, v| a + v) / n;
    let cov = s.iter().fold(Matrix::zeros(3, 3), |a, v| {
        a + (v - &mean) * (v - &mean).transpose()
    }) / (n - 1.0);
    for i in 0..3 {
        assert!((mean[i] - m[i]).abs() < 4.5 * (c[(i, i)] / n).sqrt());
        for j in 0..3 {
            // The standard error of a sample covariance of Gaussians.
            let se = ((c[(i, i)] * c[(j, j)] + c[(i, j)].powi(2)) / n).sqrt();
            assert!(
                (cov[(i, j)] - c[(i, j)]).abs() < 4.5 * se,
                "cov[{i},{j}] {} vs {}",
                cov[(i, j)],
                c[(i, j)]
            );
        }
    }
    // Points 0 and 1 are close: their draws are strongly correlated.
    assert!(c[(0, 1)] / (c[(0, 0)] * c[(1, 1)]).sqrt() > 0.5);
}

#[test]
fn bad_input_is_a_clear_error() {
    let (x, y) = small_data();
    let opts = GpOptions::default();
    let msg = |r: modpol::Result<Gp>| r.map(|_| ()).unwrap_err().to_string();
    let mut nan = x.clone();
    nan[(3, 1)] = f64::NAN;
    let e = msg(Gp::fit(&nan, &col(&y), &opts));
    assert!(e.contains("input row 3, column 1 is NaN"), "{e}");
    let mut inf = y.clone();
    inf[2] = f64::INFINITY;
    let e = msg(Gp::fit(&x, &col(&inf), &opts));
    assert!(e.contains("target row 2, column 0 is inf"), "{e}");
    let e = msg(Gp::fit(&x, &col(&y.rows(0, 5).into_owned()), &opts));
    assert!(e.contains("12 input rows and 5 target rows"), "{e}");
    let e = msg(Gp::fit(&Matrix::zeros(0, 2), &Matrix::zeros(0, 1), &opts));
    assert!(e.contains("at least one data point"), "{e}");
    let wide = Matrix::from_fn(4, 6, |i, j| (i + j) as f64);
    let e = msg(Gp::fit(&wide, &Matrix::from_element(4, 1, 1.0), &opts));
    assert!(
        e.contains("at least as many points as input dimensions")
            && e.contains("got 4 points of 6 dimensions"),
        "{e}"
    );
    let e = msg(Gp::with_hyper(
        &x,
        &col(&y),
        &[hyper(&[1.0], 1.0, 0.1)],
        &opts,
    ));
    assert!(e.contains("1 length-scales for 2 input dimensions"), "{e}");
    let e = msg(Gp::with_hyper(
        &x,
        &col(&y),
        &[hyper(&[1.0, -1.0], 1.0, 0.1)],
        &opts,
    ));
    assert!(e.contains("must be finite and positive"), "{e}");
    let e = msg(Gp::fit(
        &x,
        &col(&y),
        &GpOptions {
            noise_floor: f64::NAN,
            ..opts.clone()
        },
    ));
    assert!(e.contains("noise_floor"), "{e}");
    let gp = Gp::with_hyper(&x, &col(&y), &[hyper(&[1.0, 1.0], 1.0, 0.1)], &opts).unwrap();
    let e = gp.predict(&Matrix::zeros(3, 5)).unwrap_err().to_string();
    assert!(
        e.contains("expected points with 2 input dimensions") && e.contains("got 5 columns"),
        "{e}"
    );
    let e = gp
        .predict(&Matrix::from_element(1, 2, f64::NAN))
        .unwrap_err()
        .to_string();
    assert!(e.contains("point 0, coordinate 0 is NaN"), "{e}");
    let (m, v) = gp.predict(&Matrix::zeros(0, 2)).unwrap();
    assert_eq!((m.shape(), v.shape()), ((0, 1), (0, 1)));
}

/// Repeated inputs without noise: with different targets no noise-free GP
/// fits them (an error that says so); with equal targets the jitter ladder
/// makes the singular kernel matrix usable; and fitting the same data puts
/// the noise at its floor or above instead of failing.
#[test]
fn duplicated_points_without_noise_do_not_panic() {
    let x = Matrix::from_row_slice(4, 1, &[0.0, 1.0, 1.0, 2.0]);
    let differ = Matrix::from_row_slice(4, 1, &[0.0, 1.0, 2.0, 0.0]);
    let h = [hyper(&[1.0], 1.0, 0.0)];
    let e = Gp::with_hyper(&x, &differ, &h, &GpOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("rows 1 and 2 have the same inputs and different targets"),
        "{e}"
    );
    let same = Matrix::from_row_slice(4, 1, &[0.0, 1.0, 1.0, 0.0]);
    let gp = Gp::with_hyper(&x, &same, &h, &GpOptions::default()).unwrap();
    let (m, _) = gp.predict(&Matrix::from_row_slice(1, 1, &[1.0])).unwrap();
    assert!((m[(0, 0)] - 1.0).abs() < 1e-4, "{}", m[(0, 0)]);
    let fitted = Gp::fit(&x, &differ, &GpOptions::default()).unwrap();
    assert!(
        fitted.hyper()[0].noise_std >= 1e-2 * differ.column(0).variance().sqrt() * (1.0 - 1e-12)
    );
    // Every point the same: constant inputs and targets (scale 1, no division by 0).
    let flat = Gp::fit(
        &Matrix::from_element(5, 2, 3.0),
        &Matrix::from_element(5, 1, 2.0),
        &GpOptions::default(),
    )
    .unwrap();
    let (m, v) = flat
        .predict(&Matrix::from_row_slice(1, 2, &[3.0, 3.0]))
        .unwrap();
    assert!((m[(0, 0)] - 2.0).abs() < 1e-9 && v[(0, 0)].is_finite());
}

// ------------------------------------------------------------ scripts ----

use modpol::Runtime;

fn eval(src: &str) -> rhai::Dynamic {
    Runtime::new()
        .eval(src)
        .unwrap_or_else(|e| panic!("{src}: {e}"))
}

#[test]
fn scripts_fit_predict_sample_and_read_hyper_parameters() {
    // One 1-D output: a number is one point, a Vector many.
    let v = eval(
        r#"
        let x = linspace(0.0, 6.0, 40);
        let y = [];
        for i in 0..x.len() { y.push(sin(x[i])); }
        let g = gp_fit(x, y, #{ kernel: "ard_se", restarts: 1, seed: 3 });
        let one = g.predict(1.5);
        let many = g.predict(linspace(0.0, 6.0, 7));
        let h = g.hyper();
        let s = g.sample([1.0, 2.0, 3.0], #{ seed: 1, joint: true });
        [one.mean, one.variance, many.mean.len(), h.lengthscales.len(), h.signal_std, h.noise_std,
         s.len(), g.log_likelihood(), g.len(), g.is_sparse(), `${g}`]
        "#,
    )
    .cast::<rhai::Array>();
    let f = |i: usize| v[i].as_float().unwrap();
    assert!((f(0) - 1.5f64.sin()).abs() < 1e-3, "{}", f(0));
    assert!(f(1) >= 0.0 && f(1) < 1e-4);
    assert_eq!(v[2].as_int().unwrap(), 7);
    assert_eq!(v[3].as_int().unwrap(), 1);
    assert!(f(4) > 0.0 && f(5) > 0.0);
    assert_eq!(v[6].as_int().unwrap(), 3);
    assert!(f(7).is_finite());
    assert_eq!(v[8].as_int().unwrap(), 40);
    assert!(!v[9].as_bool().unwrap());
    assert_eq!(
        v[10].clone().into_string().unwrap(),
        "GP(40 points, 1 inputs → 1 output, exact)"
    );
}

#[test]
fn scripts_with_several_outputs_and_fixed_hyper_parameters_match_rust() {
    let (x, y) = small_data();
    let t = Matrix::from_columns(&[y.clone(), y.map(|v| v * 0.5)]);
    let hs = [hyper(&[0.8, 2.5], 2.0, 0.3), hyper(&[1.0, 1.0], 1.0, 0.2)];
    let gp = Gp::with_hyper(&x, &t, &hs, &GpOptions::default()).unwrap();
    let xs = Matrix::from_row_slice(2, 2, &[0.1, 0.2, 1.0, -1.0]);
    let (mean, var) = gp.predict(&xs).unwrap();
    let mut rt = Runtime::new();
    rt.scope_mut().push("x", x.clone());
    rt.scope_mut().push("t", t.clone());
    let r = rt
        .eval(
            r#"
            let hs = [#{ lengthscales: [0.8, 2.5], signal_std: 2.0, noise_std: 0.3 },
                      #{ lengthscales: [1, 1], signal_std: 1, noise_std: 0.2 }];
            let g = gp_fit(x, t, #{ hyper: hs });
            let one = g.predict([0.1, 0.2]);
            let many = g.predict([[0.1, 0.2], [1.0, -1.0]]);
            [one.mean, many.mean, many.variance, g.hyper()]
            "#,
        )
        .unwrap()
        .cast::<rhai::Array>();
    let one = r[0].clone().cast::<Vector>();
    assert_eq!(one, mean.row(0).transpose());
    assert_eq!(r[1].clone().cast::<Matrix>(), mean);
    assert_eq!(r[2].clone().cast::<Matrix>(), var);
    let hyper_maps = r[3].clone().cast::<rhai::Array>();
    assert_eq!(hyper_maps.len(), 2);
}

/// `start` refits from an earlier fit's `g.hyper()`: on 10 more points of
/// the same function the refit's log-likelihood equals a fresh fit's (the
/// same basin, both converged to L-BFGS's cost tolerance, 1e-9 n); `start`
/// with `hyper` is refused.
#[test]
fn scripts_refit_from_an_earlier_fit() {
    let v = eval(
        r#"
        let xs = linspace(0.0, 6.0, 50);
        let ys = [];
        for i in 0..xs.len() { ys.push(sin(xs[i]) + 0.05 * cos(37.0 * xs[i])); }
        let head = |v, n| { let out = []; for i in 0..n { out.push(v[i]); } out };
        let first = gp_fit(head.call(xs, 40), head.call(ys, 40), #{ max_iterations: 200 });
        let warm = gp_fit(xs, ys, #{ start: first.hyper(), max_iterations: 200 });
        let fresh = gp_fit(xs, ys, #{ max_iterations: 200 });
        [warm.log_likelihood(), fresh.log_likelihood(), warm.hyper().lengthscales[0], fresh.hyper().lengthscales[0]]
        "#,
    )
    .cast::<rhai::Array>();
    let f = |i: usize| v[i].as_float().unwrap();
    assert!((f(0) - f(1)).abs() < 1e-9 * 50.0, "{} vs {}", f(0), f(1));
    assert!((f(2) / f(3)).ln().abs() < 1e-4, "{} vs {}", f(2), f(3));
    let e = Runtime::new()
        .eval(
            "let g = gp_fit([0.0, 1.0, 2.0], [0.0, 1.0, 0.5]); gp_fit([0.0, 1.0, 2.0], [0.0, 1.0, 0.5], #{ hyper: g.hyper(), start: g.hyper() })",
        )
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("give `hyper` (fixed hyper-parameters) or `start`"),
        "{e}"
    );
}

#[test]
fn script_errors_say_what_was_expected_with_the_position() {
    let cases = [
        ("\n  gp_fit([[0.0 / 0.0, 1.0], [1.0, 2.0], [2.0, 0.0]], [1, 2, 3])", "input row 0, column 0 is NaN"),
        ("\n  gp_fit([[0.0, 1.0], [1.0, 2.0]], [1, 2, 3])", "2 input rows and 3 target rows"),
        ("\n  gp_fit([[0, 1, 2, 3], [1, 2, 3, 4]], [1, 2])", "at least as many points as input dimensions"),
        ("\n  gp_fit([0, 1, 2], [1, 2, 3], #{ kernel: \"matern\" })", "must be one of \"ard_se\", got \"matern\""),
        ("\n  gp_fit([0, 1, 2], [1, 2, 3], #{ kernal: \"ard_se\" })", "accepted options are"),
        ("\n  gp_fit([0, 1, 2], [1, 2, 3], #{ sparse: \"yes\" })", "true, false or \"auto\""),
        ("\n  gp_fit([0, 1, 1], [1, 2, 3], #{ hyper: #{ lengthscales: [1], signal_std: 1, noise_std: 0 } })", "same inputs and different targets"),
        ("\n  gp_fit([0, 1, 2], [1, 2, 3], #{ hyper: #{ lengthscales: [1], signal_std: 1 } })", "`noise_std` is required"),
        ("\n  gp_fit([0, 1, 2], [1, 2, 3]).predict([[1.0, 2.0]])", "expected points with 1 input dimensions"),
        ("\n  gp_fit([[0, 1], [1, 0], [2, 2]], [1, 2, 3]).predict([1.0, 2.0, 3.0])", "a point of this GP has 2 numbers, got 3"),
        ("\n  gp_fit([0, 1, 2], [1, 2, 3]).sample(1.0, #{ joint: 1 })", "must be true or false"),
        ("\n  gp_fit(\"a\", [1, 2, 3])", "gp_fit: inputs must be a Matrix, an array of rows or an array of numbers"),
    ];
    for (src, want) in cases {
        let e = Runtime::new().eval(src).expect_err(src);
        assert!(e.message.contains(want), "{src}: {}", e.message);
        assert_eq!(e.line, Some(2), "{src}: {}", e.message);
        assert!(e.message.contains(":2:"), "{src}: {}", e.message);
    }
}

#[test]
fn a_gp_saves_and_loads() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("gp.json");
    let src = format!(
        r#"
        let g = gp_fit([[0.0, 1.0], [1.0, 0.5], [2.0, 2.0], [3.0, 1.0]], [1.0, 2.0, 0.5, 0.0], #{{ seed: 1 }});
        save(g, "{p}");
        let h = load("{p}");
        [g.predict([1.5, 1.0]).mean, h.predict([1.5, 1.0]).mean]
        "#,
        p = path.display()
    );
    let r = eval(&src).cast::<rhai::Array>();
    assert_eq!(r[0].as_float().unwrap(), r[1].as_float().unwrap());
}

#[test]
fn the_readme_example_runs() {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let section = &readme[readme
        .find("## Gaussian processes")
        .expect("the README has the GP section")..];
    let start = section.find("```rhai\n").unwrap() + 8;
    let end = start + section[start..].find("```").unwrap();
    if let Err(e) = Runtime::new().eval(&section[start..end]) {
        panic!("the README's GP example fails: {e}");
    }
}
