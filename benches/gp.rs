//! Gaussian-process costs on 18-D inputs (the size of GPREPS's hockey
//! models), one output, ARD kernel: the fit with hyper-parameters (default
//! options: two starts screened for 10 L-BFGS iterations, the best continued
//! to 50) for n = 500 (exact;
//! target < 1 s) and n = 2000 (FITC with m = 200 inducing inputs,
//! hyper-parameters on a 500-point subset; target < 2 s), and 10 000
//! predictions with their variance from each model. For scale,
//! scikit-learn 1.9.1 (one BLAS thread) takes 12.5 s and 167 s for the two
//! exact fits and 0.34 s for 10 000 predictions with std.

use criterion::{criterion_group, criterion_main, Criterion};
use modpol::math::{Matrix, Vector};
use modpol::model::{Gp, GpOptions};
use rand::Rng as _;
use std::hint::black_box;
use std::time::Duration;

const D: usize = 18;

/// n points uniform in [−1, 1]^18 and a smooth target of all 18 inputs
/// with decreasing relevance, plus noise of std 0.05.
fn data(n: usize, seed: u64) -> (Matrix, Matrix) {
    let mut g = modpol::rng::from_seed(seed);
    let x = Matrix::from_fn(n, D, |_, _| g.random_range(-1.0..1.0));
    let y = Vector::from_fn(n, |i, _| {
        (0..D)
            .map(|d| (x[(i, d)] * (2.0 / (1.0 + d as f64))).sin())
            .sum::<f64>()
            + 0.05 * g.random_range(-1.7..1.7)
    });
    (x, Matrix::from_column_slice(n, 1, y.as_slice()))
}

fn gp(c: &mut Criterion) {
    modpol::host::keep_freed_memory();
    let mut g = c.benchmark_group("gp");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    let (x500, y500) = data(500, 1);
    let (x2000, y2000) = data(2000, 2);
    let opts = GpOptions::default();
    let exact = Gp::fit(&x500, &y500, &opts).unwrap();
    let fitc = Gp::fit(&x2000, &y2000, &opts).unwrap();
    assert!(!exact.is_sparse() && fitc.is_sparse());
    let (xq, _) = data(10_000, 3);
    g.bench_function("fit_exact_n500_d18", |b| {
        b.iter(|| Gp::fit(black_box(&x500), black_box(&y500), &opts).unwrap())
    });
    g.bench_function("fit_fitc_n2000_m200_d18", |b| {
        b.iter(|| Gp::fit(black_box(&x2000), black_box(&y2000), &opts).unwrap())
    });
    g.bench_function("predict_10000_exact_n500", |b| {
        b.iter(|| exact.predict(black_box(&xq)).unwrap())
    });
    g.bench_function("predict_10000_fitc_m200", |b| {
        b.iter(|| fitc.predict(black_box(&xq)).unwrap())
    });
    g.finish();
}

criterion_group!(benches, gp);
criterion_main!(benches);
