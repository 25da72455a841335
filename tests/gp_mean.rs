//! The GP's linear prior mean (model::gp::Mean, R&W §2.7 with β fixed at
//! least squares): the closed form on the residual, extrapolation along the
//! line, an exact plane recovered, the fallback below 2(d + 1) points,
//! samples, saving, and the script option.

use modpol::math::{Matrix, Vector};
use modpol::model::gp::{linear_needs, Mean};
use modpol::model::{Gp, GpOptions, Hyper};
use modpol::Runtime;

fn linear() -> GpOptions {
    GpOptions {
        mean: Some(Mean::Linear),
        ..GpOptions::default()
    }
}

fn col(v: &Vector) -> Matrix {
    Matrix::from_column_slice(v.len(), 1, v.as_slice())
}

/// The least-squares coefficients [intercept, slopes] of y on [1, x], by
/// the normal equations in data units (the GP solves them standardised).
fn least_squares(x: &Matrix, y: &Vector) -> Vector {
    let h = Matrix::from_fn(x.nrows(), x.ncols() + 1, |i, j| {
        if j == 0 {
            1.0
        } else {
            x[(i, j - 1)]
        }
    });
    (h.transpose() * &h).try_inverse().unwrap() * h.transpose() * y
}

fn line_at(beta: &Vector, x: &[f64]) -> f64 {
    beta[0]
        + x.iter()
            .enumerate()
            .map(|(t, v)| beta[t + 1] * v)
            .sum::<f64>()
}

#[path = "common/gp_kernel.rs"]
mod gp_kernel;
use gp_kernel::{k, row};

/// Two inputs, a curved map with a strong linear part.
fn data() -> (Matrix, Vector) {
    let x = Matrix::from_fn(14, 2, |i, j| {
        ((i * 5 + j * 3) % 14) as f64 * 0.3 - 2.0 + 0.1 * j as f64
    });
    let y = Vector::from_fn(14, |i, _| {
        3.0 * x[(i, 0)] - 1.5 * x[(i, 1)] + 0.4 * (2.0 * x[(i, 0)]).sin() + 7.0
    });
    (x, y)
}

/// With fixed hyper-parameters the prediction is the least-squares line
/// plus the zero-mean GP posterior of the residual, written out by hand
/// (K, its inverse), and the variance is that posterior's: the identity
/// R&W's §2.7 gives for β at its estimate. The GP works in standardised
/// units with a ridge of 1e-9 n on the slopes, so it agrees to 1e-8.
#[test]
fn predictions_are_the_line_plus_the_residuals_posterior() {
    let (x, y) = data();
    let h = Hyper {
        lengthscales: Vector::from_row_slice(&[0.7, 1.1]),
        signal_std: 0.5,
        noise_std: 0.05,
    };
    let gp = Gp::with_hyper(&x, &col(&y), std::slice::from_ref(&h), &linear()).unwrap();
    assert_eq!(gp.mean(), Mean::Linear);
    let beta = least_squares(&x, &y);
    let slopes = &gp.mean_slopes().unwrap()[0];
    assert!((slopes[0] - beta[1]).abs() < 1e-8 && (slopes[1] - beta[2]).abs() < 1e-8);
    let n = x.nrows();
    let r = Vector::from_fn(n, |i, _| y[i] - line_at(&beta, &row(&x, i)));
    let kxx = Matrix::from_fn(n, n, |i, j| {
        k(&row(&x, i), &row(&x, j), &h) + if i == j { h.noise_std.powi(2) } else { 0.0 }
    });
    let inv = kxx.try_inverse().unwrap();
    let xs = Matrix::from_row_slice(4, 2, &[0.1, 0.2, -1.3, 0.9, 1.7, -0.4, 6.0, 5.0]);
    let (mean, var) = gp.predict(&xs).unwrap();
    for i in 0..xs.nrows() {
        let q = row(&xs, i);
        let ks = Vector::from_fn(n, |j, _| k(&q, &row(&x, j), &h));
        let m = line_at(&beta, &q) + ks.dot(&(&inv * &r));
        let v = h.signal_std.powi(2) - ks.dot(&(&inv * &ks));
        assert!(
            (mean[(i, 0)] - m).abs() < 1e-8 * (1.0 + m.abs()),
            "{i}: {} vs {m}",
            mean[(i, 0)]
        );
        assert!(
            (var[(i, 0)] - v).abs() < 1e-8,
            "{i}: {} vs {v}",
            var[(i, 0)]
        );
        // The one-point path agrees with the batch.
        let (m1, v1) = gp.predict_point(&q).unwrap();
        assert!((m1[0] - mean[(i, 0)]).abs() < 1e-12 * (1.0 + m.abs()));
        assert!((v1[0] - var[(i, 0)]).abs() < 1e-12);
    }
}

/// Far beyond the data, a fitted GP with the linear mean predicts the
/// least-squares line (the residual's kernel has decayed to nothing) with
/// the residual's prior variance, while the constant mean falls back to the
/// data's mean.
#[test]
fn far_from_the_data_the_prediction_follows_the_line() {
    let x = Vector::from_fn(40, |i, _| i as f64 * 0.05);
    let y = x.map(|v| 2.0 * v + 1.0 + 0.1 * (6.0 * v).sin());
    let gp = Gp::fit(&col(&x), &col(&y), &linear()).unwrap();
    let beta = least_squares(&col(&x), &y);
    let h = &gp.hyper()[0];
    assert!(h.lengthscales[0] < 1.0, "ℓ = {}", h.lengthscales[0]);
    let (m, v) = gp.predict_point(&[12.0]).unwrap();
    let line = beta[0] + 12.0 * beta[1];
    assert!(
        (m[0] - line).abs() < 1e-9 * line.abs(),
        "{} vs {line}",
        m[0]
    );
    assert!((v[0] - h.signal_std.powi(2)).abs() < 1e-9 * h.signal_std.powi(2));
    let flat = Gp::fit(&col(&x), &col(&y), &GpOptions::default()).unwrap();
    assert_eq!(flat.mean(), Mean::Constant);
    let (mf, _) = flat.predict_point(&[12.0]).unwrap();
    assert!(
        (mf[0] - y.mean()).abs() < 1e-6,
        "{} vs mean {}",
        mf[0],
        y.mean()
    );
}

/// Data on an exact plane in 3 inputs: the mean recovers the plane (to the
/// 1e-9 relative shrinkage of its conditioning ridge), and the prediction
/// anywhere is the plane.
#[test]
fn an_exact_plane_is_recovered() {
    let x = Matrix::from_fn(30, 3, |i, j| (((i * (j + 2) * 7) % 31) as f64) * 0.1 - 1.5);
    let b = [0.5, -2.0, 3.0];
    let y = Vector::from_fn(30, |i, _| {
        4.0 + (0..3).map(|t| b[t] * x[(i, t)]).sum::<f64>()
    });
    let gp = Gp::fit(&x, &col(&y), &linear()).unwrap();
    let s = &gp.mean_slopes().unwrap()[0];
    for t in 0..3 {
        assert!(
            (s[t] - b[t]).abs() < 1e-8 * b[t].abs(),
            "slope {t}: {}",
            s[t]
        );
    }
    for q in [[0.0, 0.0, 0.0], [9.0, -7.0, 3.0], [-0.3, 0.2, 1.1]] {
        let want = 4.0 + (0..3).map(|t| b[t] * q[t]).sum::<f64>();
        let (m, _) = gp.predict_point(&q).unwrap();
        assert!(
            (m[0] - want).abs() < 1e-7 * (1.0 + want.abs()),
            "{q:?}: {} vs {want}",
            m[0]
        );
    }
}

/// Fewer than 2(d + 1) points: the constant mean, as documented.
#[test]
fn too_few_points_for_a_line_keep_the_constant_mean() {
    let d = 2;
    assert_eq!(linear_needs(d), 6);
    let (x, y) = data();
    let few = Gp::fit(
        &x.rows(0, 5).into_owned(),
        &col(&y.rows(0, 5).into_owned()),
        &linear(),
    )
    .unwrap();
    assert_eq!(few.mean(), Mean::Constant);
    assert!(few.mean_slopes().is_none());
    let enough = Gp::fit(
        &x.rows(0, 6).into_owned(),
        &col(&y.rows(0, 6).into_owned()),
        &linear(),
    )
    .unwrap();
    assert_eq!(enough.mean(), Mean::Linear);
}

/// A joint draw of one point is the same draw as a per-point one (one
/// standard normal, the 1 × 1 factor is the standard deviation): both
/// paths add the line.
#[test]
fn joint_and_per_point_samples_both_follow_the_line() {
    let (x, y) = data();
    let gp = Gp::fit(&x, &col(&y), &linear()).unwrap();
    let q = Matrix::from_row_slice(1, 2, &[8.0, -6.0]);
    let joint = gp.sample(&q, true, &mut modpol::rng::from_seed(5)).unwrap();
    let single = gp
        .sample(&q, false, &mut modpol::rng::from_seed(5))
        .unwrap();
    assert!((joint[(0, 0)] - single[(0, 0)]).abs() < 1e-9 * single[(0, 0)].abs());
    let (m, _) = gp.predict(&q).unwrap();
    // The line at (8, −6) is near 3·8 + 1.5·6 + 7 = 40; a draw is within a
    // few residual σ_f of it, nowhere near the data's mean (≈ 7).
    assert!((single[(0, 0)] - m[(0, 0)]).abs() < 5.0 * gp.hyper()[0].signal_std);
    assert!(m[(0, 0)] > 30.0, "{}", m[(0, 0)]);
}

/// A GP with a linear mean saves and loads with the same predictions, and
/// a GP saved before the mean existed (no `linear` field) still loads, with
/// the constant mean.
#[test]
fn the_linear_mean_is_saved_and_old_files_still_load() {
    let (x, y) = data();
    let gp = Gp::fit(&x, &col(&y), &linear()).unwrap();
    let text = serde_json::to_string(&gp).unwrap();
    let back: Gp = serde_json::from_str(&text).unwrap();
    back.validate().unwrap();
    let q = [2.5, 3.5];
    assert_eq!(
        gp.predict_point(&q).unwrap().0[0],
        back.predict_point(&q).unwrap().0[0]
    );
    let flat = Gp::fit(&x, &col(&y), &GpOptions::default()).unwrap();
    let mut v: serde_json::Value = serde_json::to_value(&flat).unwrap();
    v.as_object_mut().unwrap().remove("linear");
    let old: Gp = serde_json::from_value(v).unwrap();
    assert_eq!(old.mean(), Mean::Constant);
    assert_eq!(
        old.predict_point(&q).unwrap().0[0],
        flat.predict_point(&q).unwrap().0[0]
    );
}

/// From a script: `mean: "linear"` extrapolates along the line, prints as
/// such, and an unknown mean is an error that lists the choices.
#[test]
fn scripts_choose_the_mean() {
    let mut rt = Runtime::new();
    let v = rt
        .eval(
            r#"
            let x = linspace(0.0, 2.0, 30);
            let y = [];
            for i in 0..x.len() { y.push(2.0 * x[i] + 1.0 + 0.05 * sin(5.0 * x[i])); }
            let g = gp_fit(x, y, #{ mean: "linear", seed: 1 });
            let c = gp_fit(x, y, #{ seed: 1 });
            [g.predict(10.0).mean, c.predict(10.0).mean, `${g}`]
            "#,
        )
        .unwrap()
        .cast::<rhai::Array>();
    let lin = v[0].as_float().unwrap();
    let x = Vector::from_fn(30, |i, _| 2.0 * i as f64 / 29.0);
    let y = x.map(|v| 2.0 * v + 1.0 + 0.05 * (5.0 * v).sin());
    let beta = least_squares(&col(&x), &y);
    let line = beta[0] + 10.0 * beta[1];
    assert!((lin - line).abs() < 1e-6 * line, "{lin} vs {line}");
    assert!(v[1].as_float().unwrap() < 4.0);
    assert_eq!(
        v[2].clone().into_string().unwrap(),
        "GP(30 points, 1 inputs → 1 output, exact, linear mean)"
    );
    let e = rt
        .eval(r#"gp_fit([0.0, 1.0, 2.0], [0.0, 1.0, 2.0], #{ mean: "quadratic" })"#)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("\"constant\", \"linear\"") && e.contains("quadratic"),
        "{e}"
    );
    assert!(e.starts_with("<eval>:1:"), "{e}");
}
