//! ProMPs, their operators and the stochastic feedback controller: the
//! acceptance tests of issue 3 (part B), in Rust and through scripts.

use modpol::math::gaussian::Gaussian;
use modpol::math::{Matrix, Vector};
use modpol::primitives::basis::BasisSet;
use modpol::primitives::controller::{FeedbackController, System};
use modpol::primitives::promp::ProMp;
use modpol::primitives::promp_fit::{fit, FitMethod, FitOptions};
use modpol::primitives::promp_ops::{blend, Accuracy, ViaPoint};
use modpol::primitives::trajdist::TrajDist;
use modpol::rng::from_seed;
use modpol::Runtime;

mod common;
mod pictures;

/// A known ProMP: `dof` DOFs, `b` bases, T = 1, correlated weights (so that
/// DOFs and times are coupled) with a fixed seed.
fn known(dof: usize, b: usize, seed: u64, shift: f64) -> ProMp {
    let n = dof * b;
    let mut rng = from_seed(seed);
    let mean =
        modpol::math::linalg::randn_vector(n, &mut rng) * 0.5 + Vector::from_element(n, shift);
    let a = Matrix::from_fn(n, n, |_, _| {
        rand_distr::Distribution::<f64>::sample(&rand_distr::StandardNormal, &mut rng)
    }) * 0.15;
    let cov = &a * a.transpose() + Matrix::identity(n, n) * 1e-3;
    ProMp::new(
        BasisSet::gaussian(b, None).unwrap(),
        dof,
        1.0,
        Gaussian::new(mean, cov).unwrap(),
        Vector::from_element(dof, 1e-6),
    )
    .unwrap()
}

fn grid(n: usize) -> Vec<f64> {
    (0..=n).map(|k| k as f64 / n as f64).collect()
}

// ------------------------------------------------------------ products ----

/// Brute-force moments of Π p_i(x)^{α_i} for 2-D Gaussians on a grid.
fn grid_product_2d(gs: &[(&Gaussian, f64)]) -> (Vector, Matrix) {
    // Box: mean ± 8 std of the first factor's marginals, widened to cover all.
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for (g, _) in gs {
        for i in 0..2 {
            let s = g.cov()[(i, i)].sqrt();
            lo[i] = lo[i].min(g.mean()[i] - 8.0 * s);
            hi[i] = hi[i].max(g.mean()[i] + 8.0 * s);
        }
    }
    let n = 801;
    let (mut z, mut m, mut s) = (0.0, Vector::zeros(2), Matrix::zeros(2, 2));
    let mut logs = Vec::with_capacity(n * n);
    let mut pts = Vec::with_capacity(n * n);
    for i in 0..n {
        for j in 0..n {
            let x = Vector::from_vec(vec![
                lo[0] + (hi[0] - lo[0]) * i as f64 / (n - 1) as f64,
                lo[1] + (hi[1] - lo[1]) * j as f64 / (n - 1) as f64,
            ]);
            let l: f64 = gs.iter().map(|(g, a)| a * g.log_pdf(&x).unwrap()).sum();
            logs.push(l);
            pts.push(x);
        }
    }
    let mx = logs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    for (x, l) in pts.iter().zip(&logs) {
        let w = (l - mx).exp();
        z += w;
        m += x * w;
        s += x * x.transpose() * w;
    }
    let m = m / z;
    let s = s / z - &m * m.transpose();
    (m, s)
}

#[test]
fn coactivate_matches_brute_force_in_weight_space() {
    // One DOF, two bases: the weight space is 2-D and can be gridded.
    let p = known(1, 2, 1, 0.0);
    let q = known(1, 2, 2, 0.5);
    let (a1, a2) = (0.6, 1.5);
    let r = ProMp::coactivate(&[p.clone(), q.clone()], &[a1, a2]).unwrap();
    let (m, s) = grid_product_2d(&[(p.weights(), a1), (q.weights(), a2)]);
    assert!(
        (r.weights().mean() - &m).amax() < 1e-4,
        "{} vs {m}",
        r.weights().mean()
    );
    assert!((r.weights().cov() - &s).amax() < 1e-4 * s.amax().max(1.0));
}

#[test]
fn blend_matches_brute_force_on_the_state() {
    // One DOF: the state [q, q̇] is 2-D; constant activations.
    let p = known(1, 4, 3, 0.0);
    let q = known(1, 4, 4, 0.3);
    let times = grid(10);
    let (a1, a2) = (0.7, 1.3);
    let d = blend(
        &[p.clone(), q.clone()],
        &[vec![a1; times.len()], vec![a2; times.len()]],
        &times,
    )
    .unwrap();
    for &t in &[0.3, 0.8] {
        let (mp, cp) = p.state(t).unwrap();
        let (mq, cq) = q.state(t).unwrap();
        let gp = Gaussian::new(mp, cp).unwrap();
        let gq = Gaussian::new(mq, cq).unwrap();
        let (m, s) = grid_product_2d(&[(&gp, a1), (&gq, a2)]);
        let (bm, bs) = d.state(t).unwrap();
        assert!(
            (&bm - &m).amax() < 1e-3 * (1.0 + m.amax()),
            "t={t}: {bm} vs {m}"
        );
        assert!((&bs - &s).amax() < 1e-3 * s.amax(), "t={t}: {bs} vs {s}");
    }
}

#[test]
fn activations_one_zero_give_back_the_first() {
    let p = known(2, 5, 5, 0.0);
    let q = known(2, 5, 6, 1.0);
    let c = ProMp::coactivate(&[p.clone(), q.clone()], &[1.0, 0.0]).unwrap();
    assert!((c.weights().mean() - p.weights().mean()).amax() < 1e-12);
    assert!((c.weights().cov() - p.weights().cov()).amax() < 1e-12);
    let times = grid(20);
    let d = blend(&[p.clone(), q], &[vec![1.0; 21], vec![0.0; 21]], &times).unwrap();
    let exact = p.trajdist(&times).unwrap();
    for k in 0..times.len() {
        assert!((d.mean_at(k) - exact.mean_at(k)).amax() < 1e-12);
        assert!((d.cov_at(k) - exact.cov_at(k)).amax() < 1e-12);
    }
}

#[test]
fn product_with_itself_halves_the_covariance() {
    let p = known(2, 5, 7, 0.0);
    let pp = p.product(&p).unwrap();
    assert!((pp.weights().mean() - p.weights().mean()).amax() < 1e-9);
    assert!((pp.weights().cov() * 2.0 - p.weights().cov()).amax() < 1e-9);
    for &t in &[0.0, 0.4, 1.0] {
        assert!((pp.mean(t).unwrap() - p.mean(t).unwrap()).amax() < 1e-9);
        assert!((pp.cov(t).unwrap() * 2.0 - p.cov(t).unwrap()).amax() < 1e-9);
    }
}

// --------------------------------------------------------- conditioning ----

#[test]
fn conditioning_pins_the_via_point() {
    let p = known(3, 8, 8, 0.0);
    let y = Vector::from_vec(vec![0.4, -0.2, 1.0]);
    for sigma in [1e-6, 1e-8, 1e-10] {
        let c = p.condition(0.3, &y, &Accuracy::Scalar(sigma)).unwrap();
        assert!(
            (c.mean(0.3).unwrap() - &y).amax() < 1e-6 + 10.0 * sigma,
            "sigma={sigma}"
        );
        let s = c.std(0.3).unwrap();
        for d in 0..3 {
            // σ_post² = σ Σ_t (Σ_t + σ I)⁻¹ ≈ σ for σ ≪ Σ_t.
            assert!(
                (s[d] / sigma.sqrt() - 1.0).abs() < 0.02,
                "sigma={sigma} std={s}"
            );
        }
    }
    assert!(
        (p.condition(0.3, &y, &Accuracy::Scalar(1e-12))
            .unwrap()
            .mean(0.3)
            .unwrap()
            - &y)
            .amax()
            < 1e-6
    );
}

#[test]
fn two_via_points_in_either_order_agree() {
    let p = known(2, 8, 9, 0.0);
    let (ya, yb) = (
        Vector::from_vec(vec![0.5, 0.1]),
        Vector::from_vec(vec![-0.3, 0.7]),
    );
    let s = Accuracy::Scalar(1e-4);
    let ab = p
        .condition(0.25, &ya, &s)
        .unwrap()
        .condition(0.75, &yb, &s)
        .unwrap();
    let ba = p
        .condition(0.75, &yb, &s)
        .unwrap()
        .condition(0.25, &ya, &s)
        .unwrap();
    assert!((ab.weights().mean() - ba.weights().mean()).amax() < 1e-7);
    assert!((ab.weights().cov() - ba.weights().cov()).amax() < 1e-9);
    // And the two-point result is not the one-point result (the test can fail).
    let a = p.condition(0.25, &ya, &s).unwrap();
    assert!((a.mean(0.75).unwrap() - ab.mean(0.75).unwrap()).amax() > 1e-2);
}

#[test]
fn velocity_conditioning() {
    let p = known(2, 8, 10, 0.0);
    let via = ViaPoint {
        dofs: Some(vec![1]),
        pos: None,
        vel: Some(Vector::from_element(1, 2.5)),
        sigma: Accuracy::Scalar(1e-10),
    };
    let c = p.condition_on(0.6, &via).unwrap();
    assert!((c.mean_vel(0.6).unwrap()[1] - 2.5).abs() < 1e-6);
    assert!(c.std_vel(0.6).unwrap()[1] < 1e-4);
    assert!((p.mean_vel(0.6).unwrap()[1] - 2.5).abs() > 0.1);
    // Velocities against finite differences of the mean (the 1/T factor).
    let h = 1e-6;
    let fd = (c.mean(0.6 + h).unwrap() - c.mean(0.6 - h).unwrap()) / (2.0 * h);
    assert!((fd - c.mean_vel(0.6).unwrap()).amax() < 1e-5);
}

#[test]
fn subset_conditioning_moves_other_dofs_by_their_correlation() {
    let p = known(2, 6, 11, 0.0);
    let t = 0.4;
    let m = p.mean(t).unwrap();
    let s = p.cov(t).unwrap();
    assert!(
        s[(0, 1)].abs() > 1e-3,
        "the DOFs must be correlated for this test"
    );
    let (y0, sig) = (m[0] + 0.3, 1e-6);
    let via = ViaPoint {
        dofs: Some(vec![0]),
        pos: Some(Vector::from_element(1, y0)),
        vel: None,
        sigma: Accuracy::Scalar(sig),
    };
    let c = p.condition_on(t, &via).unwrap();
    // Gaussian conditioning of the 2-D marginal at t.
    let gain = s[(1, 0)] / (s[(0, 0)] + sig);
    let m1 = m[1] + gain * (y0 - m[0]);
    let v1 = s[(1, 1)] - gain * s[(0, 1)];
    assert!((c.mean(t).unwrap()[1] - m1).abs() < 1e-9);
    assert!((c.cov(t).unwrap()[(1, 1)] - v1).abs() < 1e-9);
}

// -------------------------------------------------------------- fitting ----

fn demos_from(p: &ProMp, n: usize, seed: u64) -> Vec<modpol::primitives::trajectory::Trajectory> {
    p.sample(n, &grid(100), &mut from_seed(seed)).unwrap()
}

#[test]
fn fit_recovers_the_generating_promp() {
    let truth = known(2, 6, 12, 0.0);
    let n = 400;
    let demos = demos_from(&truth, n, 13);
    let opts = FitOptions {
        basis: 6,
        ..FitOptions::default()
    };
    let f = fit(&demos, &opts).unwrap();
    let times = grid(50);
    let (mt, st) = (
        truth.mean_traj(&times).unwrap(),
        truth.std_traj(&times).unwrap(),
    );
    let (mf, sf) = (f.mean_traj(&times).unwrap(), f.std_traj(&times).unwrap());
    // Mean within 4 standard errors; std within 10 % (its standard error is
    // std/√(2N) ≈ 3.5 %).
    for r in 0..times.len() {
        for d in 0..2 {
            let se = st[(r, d)] / (n as f64).sqrt();
            assert!(
                (mf[(r, d)] - mt[(r, d)]).abs() < 4.0 * se + 1e-6,
                "mean r={r} d={d}"
            );
            assert!(
                (sf[(r, d)] / st[(r, d)] - 1.0).abs() < 0.1,
                "std r={r} d={d}"
            );
        }
    }
    assert!((f.duration() - 1.0).abs() < 1e-12);
}

#[test]
fn em_and_least_squares_agree_with_many_demos() {
    let truth = known(2, 6, 14, 0.0);
    let mut demos = demos_from(&truth, 200, 15);
    // Add observation noise so that EM has something to estimate.
    let mut rng = from_seed(16);
    demos = demos
        .into_iter()
        .map(|d| {
            let noise = Matrix::from_fn(d.len(), d.dof(), |_, _| {
                1e-3 * rand_distr::Distribution::<f64>::sample(
                    &rand_distr::StandardNormal,
                    &mut rng,
                )
            });
            modpol::primitives::trajectory::Trajectory::new(
                d.times().to_vec(),
                d.positions() + noise,
            )
            .unwrap()
        })
        .collect();
    let lsq = fit(
        &demos,
        &FitOptions {
            basis: 6,
            ..FitOptions::default()
        },
    )
    .unwrap();
    let em = fit(
        &demos,
        &FitOptions {
            basis: 6,
            method: FitMethod::Em,
            ..FitOptions::default()
        },
    )
    .unwrap();
    let times = grid(20);
    let dm = (lsq.mean_traj(&times).unwrap() - em.mean_traj(&times).unwrap()).amax();
    assert!(dm < 1e-3, "mean difference {dm}");
    let (sl, se) = (lsq.std_traj(&times).unwrap(), em.std_traj(&times).unwrap());
    for (a, b) in sl.iter().zip(se.iter()) {
        assert!((a / b - 1.0).abs() < 0.02, "std {a} vs {b}");
    }
    // Both estimate the added noise variance 1e-6 (to 20 %).
    for p in [&lsq, &em] {
        for v in p.noise().iter() {
            assert!((v / 1e-6 - 1.0).abs() < 0.2, "noise {v}");
        }
    }
}

#[test]
fn em_with_few_demos_stays_positive_definite_and_scores_demos_higher() {
    let truth = known(2, 6, 17, 0.0);
    let demos = demos_from(&truth, 4, 18);
    let em = fit(
        &demos,
        &FitOptions {
            basis: 6,
            method: FitMethod::Em,
            ..FitOptions::default()
        },
    )
    .unwrap();
    assert!(modpol::math::linalg::is_positive_definite(
        em.weights().cov()
    ));
    // A demonstration is more likely than the same one shifted away.
    let d = &demos[0];
    let shifted = modpol::primitives::trajectory::Trajectory::new(
        d.times().to_vec(),
        d.positions().add_scalar(0.5),
    )
    .unwrap();
    assert!(em.log_likelihood(d).unwrap() > em.log_likelihood(&shifted).unwrap());
}

#[test]
fn demos_of_different_durations_share_the_phase() {
    let truth = known(1, 5, 19, 0.0);
    let demos = demos_from(&truth, 20, 20);
    // Stretch half of them to 2 s: the shapes in phase are unchanged.
    let stretched: Vec<_> = demos
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let f = if i % 2 == 0 { 2.0 } else { 1.0 };
            modpol::primitives::trajectory::Trajectory::new(
                d.times().iter().map(|t| t * f).collect(),
                d.positions().clone(),
            )
            .unwrap()
        })
        .collect();
    let a = fit(
        &demos,
        &FitOptions {
            basis: 5,
            ..FitOptions::default()
        },
    )
    .unwrap();
    let b = fit(
        &stretched,
        &FitOptions {
            basis: 5,
            ..FitOptions::default()
        },
    )
    .unwrap();
    assert!((b.duration() - 1.5).abs() < 1e-12);
    assert!((a.weights().mean() - b.weights().mean()).amax() < 1e-9);
    // ψ̇ carries ż = 1/T: velocities scale with the duration.
    let va = a.mean_vel(0.5).unwrap()[0];
    let vb = b.mean_vel(0.75).unwrap()[0];
    assert!((va / vb - 1.5).abs() < 1e-6);
}

// ----------------------------------------------------------- controller ----

fn check_rollouts(dist: &TrajDist, ctrl: &FeedbackController, label: &str, vel: bool) {
    let n = 2000;
    // Positions: the acceptance's 5 % of the std (standard errors are 2.2 % for
    // the mean and 1.6 % for the std). Velocities, an extra check, get 8 %.
    let tol = if vel { 0.08 } else { 0.05 };
    let rolls = ctrl.simulate(n, None, 21).unwrap();
    let times = ctrl.times().to_vec();
    for &t in &[0.1, 0.5, 0.9] {
        let k = times.iter().position(|&s| (s - t).abs() < 1e-9).unwrap();
        let (m, s) = if vel {
            (dist.mean_vel(t).unwrap(), dist.std_vel(t).unwrap())
        } else {
            (dist.mean(t).unwrap(), dist.std(t).unwrap())
        };
        for d in 0..dist.dof() {
            let xs: Vec<f64> = rolls
                .iter()
                .map(|r| {
                    if vel {
                        r.given_velocities().unwrap()[(k, d)]
                    } else {
                        r.positions()[(k, d)]
                    }
                })
                .collect();
            let em = xs.iter().sum::<f64>() / n as f64;
            let es = (xs.iter().map(|x| (x - em).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
            assert!(
                (em - m[d]).abs() < tol * s[d],
                "{label} t={t} dof={d}: mean {em} vs {} (std {})",
                m[d],
                s[d]
            );
            assert!(
                (es - s[d]).abs() < tol * s[d],
                "{label} t={t} dof={d}: std {es} vs {}",
                s[d]
            );
        }
    }
}

#[test]
fn controller_reproduces_a_promp() {
    let p = known(2, 8, 22, 0.0);
    let ctrl = FeedbackController::for_promp(&p, 0.01, System::DoubleIntegrator).unwrap();
    let dist = p.trajdist(ctrl.times()).unwrap();
    check_rollouts(&dist, &ctrl, "single ProMP", false);
    check_rollouts(&dist, &ctrl, "single ProMP velocities", true);
}

/// The blended positions are reproduced (the blended velocity marginal is not
/// the velocity of any movement, see `trajdist.rs`, so it is not compared).
#[test]
fn controller_reproduces_a_blend() {
    let p = known(2, 8, 23, 0.0);
    let q = known(2, 8, 24, 0.8);
    let times = grid(100);
    let sig = |t: f64| 1.0 / (1.0 + (-(t - 0.5) / 0.1f64).exp());
    let a1: Vec<f64> = times.iter().map(|&t| 1.0 - sig(t)).collect();
    let a2: Vec<f64> = times.iter().map(|&t| sig(t)).collect();
    let d = blend(&[p, q], &[a1, a2], &times).unwrap();
    let ctrl = FeedbackController::new(&d, System::DoubleIntegrator).unwrap();
    check_rollouts(&d, &ctrl, "blend", false);
}

// ------------------------------------------------------------ bad input ----

#[test]
fn bad_input_is_a_clear_error() {
    let p = known(2, 5, 25, 0.0);
    let y = Vector::from_vec(vec![0.1, 0.2]);
    let msg = |r: modpol::Result<ProMp>| r.unwrap_err().to_string();
    assert!(
        msg(p.condition(0.5, &Vector::zeros(3), &Accuracy::Scalar(1e-4))).contains("2 positions")
    );
    assert!(msg(p.condition(1.5, &y, &Accuracy::Scalar(1e-4))).contains("within the movement"));
    assert!(msg(p.condition(0.5, &y, &Accuracy::Scalar(-1.0))).contains("positive"));
    let bad = Matrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
    assert!(msg(p.condition(0.5, &y, &Accuracy::Matrix(bad))).contains("positive-definite"));
    assert!(
        fit::<modpol::primitives::trajectory::Trajectory>(&[], &FitOptions::default())
            .unwrap_err()
            .to_string()
            .contains("at least one demonstration")
    );
    let mut demos = demos_from(&p, 2, 26);
    demos.push(
        known(3, 5, 27, 0.0)
            .sample(1, &grid(10), &mut from_seed(1))
            .unwrap()
            .remove(0),
    );
    assert!(fit(&demos, &FitOptions::default())
        .unwrap_err()
        .to_string()
        .contains("same number of DOFs"));
}

// ------------------------------------------------- fast paths and caches ----

#[test]
fn grid_queries_agree_with_pointwise_ones_and_survive_grid_changes() {
    let p = known(3, 8, 40, 0.2);
    let a = grid(25);
    let b: Vec<f64> = (0..13).map(|k| (k as f64 / 12.0).powi(2)).collect();
    // Fill the cache with grid a, then condition: q shares p's cache.
    let _ = p.mean_traj(&a).unwrap();
    let q = p
        .condition(
            0.4,
            &Vector::from_vec(vec![0.1, -0.2, 0.3]),
            &Accuracy::Scalar(1e-4),
        )
        .unwrap();
    for times in [&a, &b, &a] {
        let (m, s) = (q.mean_traj(times).unwrap(), q.std_traj(times).unwrap());
        let f = q.detached();
        assert_eq!(f, q);
        // Cached or not, the same bits.
        assert_eq!(m, f.mean_traj(times).unwrap());
        assert_eq!(s, f.std_traj(times).unwrap());
        // And the same values as the per-time queries (marginals of Ψ_tᵀ w).
        for (k, &t) in times.iter().enumerate() {
            let mt = q.mean(t).unwrap();
            let st = q.std(t).unwrap();
            let ct = q.cov(t).unwrap();
            for d in 0..3 {
                assert!((m[(k, d)] - mt[d]).abs() < 1e-12, "mean t={t} d={d}");
                assert!((s[(k, d)] - st[d]).abs() < 1e-12, "std t={t} d={d}");
                assert!((s[(k, d)].powi(2) - ct[(d, d)]).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn conditioning_matches_the_dense_observation_model() {
    // Σ' and μ' from the structured update equal Gaussian::condition with the
    // dense observation matrix H = Ψ_tᵀ (DOFs × DOFs·B).
    let (dof, nb) = (4, 7);
    let p = known(dof, nb, 41, -0.1);
    let t = 0.37;
    let psi = p.basis().eval(t / p.duration());
    let h = Matrix::from_fn(
        dof,
        dof * nb,
        |d, j| {
            if j / nb == d {
                psi[j % nb]
            } else {
                0.0
            }
        },
    );
    let y = Vector::from_vec(vec![0.3, -0.2, 0.1, 0.5]);
    let r = Matrix::from_fn(dof, dof, |i, j| if i == j { 2e-3 } else { 5e-4 });
    let want = p.weights().condition(&h, &y, &r).unwrap();
    let got = p.condition(t, &y, &Accuracy::Matrix(r)).unwrap();
    let scale = p.weights().cov().amax();
    assert!((got.weights().mean() - want.mean()).amax() < 1e-10);
    assert!((got.weights().cov() - want.cov()).amax() < 1e-12 * scale.max(1.0));
    // The updated covariance is exactly symmetric.
    assert_eq!(got.weights().cov(), &got.weights().cov().transpose());
}

#[test]
fn sampling_is_the_same_at_any_thread_count_and_for_any_count() {
    let p = known(3, 6, 42, 0.0);
    let times = grid(30);
    let draw = |threads: usize, n: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| p.sample(n, &times, &mut from_seed(5)).unwrap())
    };
    let one = draw(1, 37);
    let three = draw(3, 37);
    let fewer = draw(2, 20);
    for (a, b) in one.iter().zip(&three) {
        assert_eq!(a.positions(), b.positions());
        assert_eq!(a.velocities(), b.velocities());
    }
    // The first n draws do not depend on how many are asked for.
    for (a, b) in one.iter().zip(&fewer) {
        assert_eq!(a.positions(), b.positions());
    }
    // Positions only: the same draws.
    let pos = p.sample_positions(37, &times, &mut from_seed(5)).unwrap();
    for (a, b) in one.iter().zip(&pos) {
        assert_eq!(a.positions(), b.positions());
    }
}

#[test]
fn samples_have_the_promp_moments() {
    // 4000 draws: mean and std at three times within 5 % of the std (the
    // standard errors are 1.6 % and 1.1 % of it).
    let p = known(2, 6, 43, 0.3);
    let times = vec![0.1, 0.5, 0.9];
    let draws = p.sample(4000, &times, &mut from_seed(6)).unwrap();
    for (k, &t) in times.iter().enumerate() {
        let (m, s) = (p.mean(t).unwrap(), p.std(t).unwrap());
        let (mv, sv) = (p.mean_vel(t).unwrap(), p.std_vel(t).unwrap());
        for d in 0..2 {
            let xs: Vec<f64> = draws.iter().map(|x| x.positions()[(k, d)]).collect();
            let vs: Vec<f64> = draws.iter().map(|x| x.velocities()[(k, d)]).collect();
            for (vals, mu, sd) in [(&xs, m[d], s[d]), (&vs, mv[d], sv[d])] {
                let n = vals.len() as f64;
                let mean = vals.iter().sum::<f64>() / n;
                let var = vals.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
                assert!((mean - mu).abs() < 0.05 * sd, "mean t={t} d={d}");
                assert!((var.sqrt() - sd).abs() < 0.05 * sd, "std t={t} d={d}");
            }
        }
    }
}

// -------------------------------------------------------------- scripts ----

/// A runtime with `demos` (40 movements of a known 2-DOF ProMP) in its scope.
fn runtime_with_demos() -> (Runtime, ProMp) {
    let truth = known(2, 6, 30, 0.0);
    let demos = demos_from(&truth, 40, 31);
    let mut rt = Runtime::new();
    let arr: rhai::Array = demos.into_iter().map(rhai::Dynamic::from).collect();
    rt.scope_mut().push("demos", arr);
    (rt, truth)
}

fn script_err(rt: &mut Runtime, src: &str) -> String {
    match rt.eval(src) {
        Ok(v) => panic!("expected an error from `{src}`, got {v:?}"),
        Err(e) => e.message,
    }
}

#[test]
fn script_fit_query_condition_and_products() {
    let (mut rt, _) = runtime_with_demos();
    let _ = rt
        .eval(r#"let p = promp_fit(demos, #{ basis: 6, method: "em" });"#)
        .unwrap();
    assert_eq!(rt.eval("p.dof()").unwrap().as_int().unwrap(), 2);
    let m: Vector = rt.eval("p.mean(0.5)").unwrap().cast();
    let p: ProMp = rt.eval("p").unwrap().cast();
    assert!((m - p.mean(0.5).unwrap()).amax() < 1e-12);
    // Integers are accepted for times; mean_traj is rows = times.
    let mt: Matrix = rt.eval("p.mean_traj([0, 0.5, 1])").unwrap().cast();
    assert_eq!(mt.shape(), (3, 2));
    // Conditioning by positions and by a map agree.
    let a: Vector = rt
        .eval("p.condition(0.3, [0.2, -0.1], 1e-8).mean(0.3)")
        .unwrap()
        .cast();
    let b: Vector = rt
        .eval("p.condition(0.3, #{ pos: [0.2, -0.1], sigma: 1e-8 }).mean(0.3)")
        .unwrap()
        .cast();
    assert!((a.clone() - Vector::from_vec(vec![0.2, -0.1])).amax() < 1e-6);
    assert!((a - b).amax() < 1e-12);
    // p * p halves the covariance.
    let c: Matrix = rt
        .eval("(p * p).cov(0.5) * 2.0 - p.cov(0.5)")
        .unwrap()
        .cast();
    assert!(c.amax() < 1e-9);
    let c: ProMp = rt
        .eval("coactivate([p, p.condition(0.5, [0.0, 0.0], 1e-4)], [1, 0])")
        .unwrap()
        .cast();
    assert!((c.weights().mean() - p.weights().mean()).amax() < 1e-12);
    let n = rt
        .eval("p.sample(3, #{ seed: 1, times: [0.0, 0.5, 1.0] }).len()")
        .unwrap();
    assert_eq!(n.as_int().unwrap(), 3);
    let ll = rt
        .eval("p.log_likelihood(demos[0])")
        .unwrap()
        .as_float()
        .unwrap();
    assert!(ll.is_finite());
}

#[test]
fn script_blend_with_closures_and_sigmoids() {
    let (mut rt, _) = runtime_with_demos();
    let _ = rt
        .eval(
            r#"
        let p = promp_fit(demos, #{ basis: 6 });
        let q = p.condition(0.8, [0.5, 0.5], 1e-4);
        let s = sigmoid(0.5, 0.1);
        let d1 = blend([p, q], [|t| 1.0 - 1.0 / (1.0 + exp(-(t - 0.5) / 0.1)), s], #{ steps: 50 });
        let d2 = blend([p, q], [1.0 - s, s], #{ steps: 50 });
        "#,
        )
        .unwrap();
    let d1: TrajDist = rt.eval("d1").unwrap().cast();
    let d2: TrajDist = rt.eval("d2").unwrap().cast();
    for k in 0..d1.times().len() {
        assert!((d1.mean_at(k) - d2.mean_at(k)).amax() < 1e-9);
    }
    // The same as the Rust blend.
    let p: ProMp = rt.eval("p").unwrap().cast();
    let q: ProMp = rt.eval("q").unwrap().cast();
    let times = d1.times().to_vec();
    let sig = |t: f64| 1.0 / (1.0 + (-(t - 0.5) / 0.1f64).exp());
    let rust = blend(
        &[p, q],
        &[
            times.iter().map(|&t| 1.0 - sig(t)).collect(),
            times.iter().map(|&t| sig(t)).collect(),
        ],
        &times,
    )
    .unwrap();
    assert!((rust.mean(0.7).unwrap() - d1.mean(0.7).unwrap()).amax() < 1e-9);
    let s: Vector = rt.eval("d1.std(0.7)").unwrap().cast();
    assert!((s - rust.std(0.7).unwrap()).amax() < 1e-9);
    // Controller on the blend, gains as a map, rollouts as trajectories.
    let n = rt
        .eval("d1.controller().simulate(5, #{ seed: 3 }).len()")
        .unwrap();
    assert_eq!(n.as_int().unwrap(), 5);
    let k: Matrix = rt
        .eval("p.controller(#{ dt: 0.02 }).gains(0.5).K")
        .unwrap()
        .cast();
    assert_eq!(k.shape(), (2, 4));
    let e = script_err(&mut rt, "blend([p, q], [|t| \"x\", 1.0])");
    assert!(e.contains("activation 0"), "{e}");
}

#[test]
fn script_bad_input_errors() {
    let (mut rt, _) = runtime_with_demos();
    let _ = rt.eval("let p = promp_fit(demos, #{ basis: 6 });").unwrap();
    let cases = [
        ("p.condition(0.5, [1.0, 2.0, 3.0], 1e-4)", "2 positions"),
        ("p.condition(2.0, [1.0, 2.0], 1e-4)", "within the movement"),
        (
            "p.condition(-0.1, #{ pos: [1.0], dofs: [0] })",
            "within the movement",
        ),
        ("p.condition(0.5, [1.0, 2.0], -1.0)", "positive"),
        (
            "p.condition(0.5, [1.0, 2.0], [[1.0, 2.0], [2.0, 1.0]])",
            "positive-definite",
        ),
        (
            "p.condition(0.5, #{ pos: [1.0], dofs: [5] })",
            "out of range",
        ),
        (
            "p.condition(0.5, #{ pos: [1.0], wrong: 1 })",
            "accepted options are",
        ),
        ("promp_fit([])", "at least one demonstration"),
        (
            "promp_fit(demos, #{ basis: 6, method: \"magic\" })",
            "\"lsq\", \"em\"",
        ),
        (
            "promp_fit([demos[0], p.sample(1)[0], 3])",
            "must be a Trajectory",
        ),
        (
            "let bad = [demos[0], 3]; promp_fit(bad)",
            "demos[1] must be a Trajectory",
        ),
        (
            "let bad = [demos[0], 3]; promp_fit(bad, #{ basis: 6 })",
            "demos[1] must be a Trajectory",
        ),
        ("p.sample(3, #{ velocities: 1 })", "true or false"),
        ("coactivate([p, p], [1.0])", "one activation per ProMP"),
        ("coactivate([p, p], [0.0, 0.0])", "all are zero"),
        (
            "p.controller(#{ system: \"pendulum\" })",
            "double_integrator",
        ),
    ];
    for (src, want) in cases {
        let e = script_err(&mut rt, src);
        assert!(e.contains(want), "`{src}`: {e}");
        assert!(e.starts_with("<eval>:1:"), "`{src}` has no position: {e}");
    }
    // Demonstrations with different DOF counts.
    let other = known(3, 4, 32, 0.0)
        .sample(1, &grid(10), &mut from_seed(2))
        .unwrap();
    rt.scope_mut()
        .push("other", rhai::Dynamic::from(other[0].clone()));
    let e = script_err(&mut rt, "promp_fit([demos[0], other])");
    assert!(e.contains("same number of DOFs"), "{e}");
}

/// Options that used to be dropped or coerced without a word are errors that
/// say what was expected: `steps` next to `times`, DOF indices that are
/// negative or fractional (they were clamped to 0 or truncated), EM-only
/// options with the least-squares fit.
#[test]
fn script_options_are_never_silently_ignored_or_coerced() {
    let (mut rt, _) = runtime_with_demos();
    let dir = tempfile::tempdir().unwrap();
    rt.scope_mut()
        .push("png", dir.path().join("p.png").display().to_string());
    let _ = rt
        .eval(
            "let p = promp_fit(demos, #{ basis: 6 }); let q = p.condition(0.5, [0.3, 0.3], 1e-4);",
        )
        .unwrap();
    let cases = [
        (
            "blend([p, q], [0.5, 0.5], #{ times: [0.0, 0.5, 1.0], steps: 10 })",
            "blend: give either `times` (the grid itself) or `steps`",
        ),
        (
            "plot_promp(p, png, #{ dofs: [-1] })",
            "plot_promp: option `dofs` must hold DOF indices (whole numbers from 0), got -1 at position 0",
        ),
        (
            "plot_promp(p, png, #{ dofs: [0, 0.5] })",
            "plot_promp: option `dofs` must hold DOF indices (whole numbers from 0), got 0.5 at position 1",
        ),
        (
            "plot_promp(p, png, #{ via_points: [#{ t: 0.5, pos: [0.3], dofs: [-2] }] })",
            "plot_promp: via_points[0].dofs must hold DOF indices (whole numbers from 0), got -2",
        ),
        (
            "p.condition(0.5, #{ pos: [1.0], dofs: [1.5] })",
            "condition: option `dofs` must hold DOF indices (whole numbers from 0), got 1.5",
        ),
        (
            "promp_fit(demos, #{ basis: 6, prior: 2.0 })",
            "promp_fit: option `prior` applies to method: \"em\" only",
        ),
        (
            "promp_fit(demos, #{ basis: 6, iterations: 5 })",
            "promp_fit: option `iterations` applies to method: \"em\" only",
        ),
        (
            "promp_fit(demos, #{ basis: 6, method: \"em\", iterations: 0 })",
            "promp_fit: option `iterations` must be at least 1, got 0",
        ),
    ];
    for (src, want) in cases {
        let e = script_err(&mut rt, src);
        assert!(e.contains(want), "`{src}`: {e}");
        assert!(e.starts_with("<eval>:1:"), "`{src}` has no position: {e}");
    }
    // Nothing was drawn by the refused calls; the honest forms still work.
    assert!(!dir.path().join("p.png").exists());
    let _ = rt
        .eval("blend([p, q], [0.5, 0.5], #{ steps: 10 }); plot_promp(p, png, #{ dofs: [1.0] }); promp_fit(demos, #{ basis: 6, method: \"em\", iterations: 3, prior: 2.0 })")
        .unwrap();
}

#[test]
fn script_fit_reads_a_variable_in_place_and_samples_positions_only() {
    let (mut rt, _) = runtime_with_demos();
    // A variable (passed by reference) and a temporary array fit the same ProMP.
    let a: ProMp = rt.eval("promp_fit(demos, #{ basis: 6 })").unwrap().cast();
    let b: ProMp = rt
        .eval("promp_fit(demos.map(|d| d), #{ basis: 6 })")
        .unwrap()
        .cast();
    let c: ProMp = rt.eval("promp_fit(demos)").unwrap().cast();
    assert_eq!(a, b);
    assert_eq!(c.weights().dim(), 2 * 10);
    // The array is left as it was.
    assert_eq!(rt.eval("demos.len()").unwrap().as_int().unwrap(), 40);
    // Positions-only draws are the same draws as the full ones.
    let _ = rt.eval("let p = promp_fit(demos, #{ basis: 6 });").unwrap();
    let full: rhai::Array = rt
        .eval("p.sample(5, #{ seed: 9, times: [0.0, 0.25, 0.5, 0.75, 1.0] })")
        .unwrap()
        .cast();
    let pos: rhai::Array = rt
        .eval("p.sample(5, #{ seed: 9, times: [0.0, 0.25, 0.5, 0.75, 1.0], velocities: false })")
        .unwrap()
        .cast();
    for (f, q) in full.iter().zip(&pos) {
        let f = f
            .clone()
            .cast::<modpol::primitives::trajectory::Trajectory>();
        let q = q
            .clone()
            .cast::<modpol::primitives::trajectory::Trajectory>();
        assert_eq!(f.positions(), q.positions());
        assert_eq!(q.velocities().shape(), f.velocities().shape());
    }
}

#[test]
fn script_plot_and_save() {
    let (mut rt, _) = runtime_with_demos();
    let dir = tempfile::tempdir().unwrap();
    let svg = dir.path().join("p.svg");
    let png = dir.path().join("p.png");
    let json = dir.path().join("p.json");
    rt.scope_mut().push("svg", svg.display().to_string());
    rt.scope_mut().push("png", png.display().to_string());
    rt.scope_mut().push("json", json.display().to_string());
    let _ = rt
        .eval(
            r#"
        let p = promp_fit(demos, #{ basis: 6 });
        let q = p.condition(0.5, [0.3, 0.3], 1e-4);
        let d = blend([p, q], [1.0 - sigmoid(0.5, 0.1), sigmoid(0.5, 0.1)]);
        plot_promp([p, q, d], svg, #{ samples: 3, labels: ["p", "q", "blend"],
                   via_points: [#{ t: 0.5, pos: [0.3, 0.3] }] });
        plot_promp(q, png, #{ dofs: [1], samples: 2 });
        save(q, json);
        let back = load(json);
        "#,
        )
        .unwrap();
    let text = pictures::assert_svg(&svg, 10);
    assert!(text.contains("DOF 1") && text.contains("blend"));
    pictures::assert_drawn(&png, None);
    let q: ProMp = rt.eval("q").unwrap().cast();
    let back: ProMp = rt.eval("back").unwrap().cast();
    // JSON keeps every float to the last bit or the one next to it.
    assert!((q.weights().mean() - back.weights().mean()).amax() < 1e-14);
    assert!((q.weights().cov() - back.weights().cov()).amax() < 1e-14);
    assert_eq!(q.basis(), back.basis());
    let e = script_err(&mut rt, "plot_promp(p, \"x.gif\")");
    assert!(e.contains(".png or .svg"), "{e}");
}

// ------------------------------------------------------ via-point script ----

const VIA_SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/promp_via_points.rhai");

#[test]
fn via_point_script_compiles() {
    let src = std::fs::read_to_string(VIA_SCRIPT).unwrap();
    let errors = Runtime::new().check(&src, VIA_SCRIPT);
    assert!(errors.is_empty(), "{errors:?}");
}

/// Item 7: the co-activated ProMP passes both via-points within 1 cm, as the
/// script prints it when run as a user does; its pictures decode.
#[test]
fn via_point_script_quick() {
    let run = common::run_script("promp_via_points.rhai");
    let out = &run.stdout;
    let line = |start: &str| {
        out.lines()
            .find(|l| l.starts_with(start))
            .unwrap_or_else(|| panic!("no line `{start}…` in\n{out}"))
    };
    let co = line("co-activated ProMP:");
    let (err_a, err_b) = (
        number_before(co, " mm at via-point A"),
        number_before(co, " mm at via-point B"),
    );
    assert!(err_a < 10.0, "via-point A error {err_a} mm");
    assert!(err_b < 10.0, "via-point B error {err_b} mm");
    // Joint coupling: the end effector varies much less than the joints.
    let a = line("at via-point A:");
    let (ee_mm, joint_rad) = (number_before(a, " mm, joint std"), number_before(a, " rad"));
    assert!(ee_mm / 1000.0 < 0.2 * joint_rad, "{a}");
    for f in ["promp_via_points.png", "promp_via_points_arm.png"] {
        pictures::assert_drawn(&run.path().join(f), None);
    }
}

/// The number printed just before `key` in `line`.
fn number_before(line: &str, key: &str) -> f64 {
    let end = line
        .find(key)
        .unwrap_or_else(|| panic!("no `{key}` in {line}"));
    let start = line[..end].rfind(' ').map_or(0, |i| i + 1);
    line[start..end]
        .parse()
        .unwrap_or_else(|e| panic!("`{}` before `{key}`: {e}", &line[start..end]))
}

/// The via-point experiment in Rust (the script does the same through Rhai):
/// sets A (via-point at 0.25 s) and B (at 0.75 s) from the stochastic optimal
/// controller, 10 bases per joint (70-D weights), co-activated A × B passes both
/// via-points within 1 cm while the joints vary far more than the end effector.
#[test]
fn via_point_coactivation_passes_both_via_points() {
    use modpol::sim::planner::{via_point_demos, ViaPointSpec};
    use modpol::sim::robot::Robot;
    let robot = Robot::builtin("planar7").unwrap();
    let ee = |q: &Vector| {
        let v: Vec<f64> = q.iter().copied().collect();
        let x = robot.fk(&v).unwrap();
        [x.x, x.y]
    };
    let dist = |a: [f64; 2], b: [f64; 2]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
    // The via-points lie 7 cm off the path taken without via-points (through
    // (1.063, 0.939) at 0.25 s and (0.364, 1.203) at 0.75 s), so each set must
    // deviate from where the other one goes.
    let (via_a, via_b) = ([1.11, 0.89], [0.31, 1.15]);
    let spec = |t: f64, p: [f64; 2]| ViaPointSpec {
        noise: 1.0,
        via: vec![(t, p)],
        ..ViaPointSpec::default()
    };
    let da = via_point_demos(&robot, &spec(0.25, via_a), 20, &mut from_seed(7)).unwrap();
    let db = via_point_demos(&robot, &spec(0.75, via_b), 20, &mut from_seed(8)).unwrap();
    let o = FitOptions {
        basis: 10,
        ..FitOptions::default()
    };
    let (pa, pb) = (fit(&da, &o).unwrap(), fit(&db, &o).unwrap());
    assert_eq!(pa.weights().dim(), 70);
    let ab = pa.product(&pb).unwrap();
    let (ea, eb) = (
        dist(ee(&ab.mean(0.25).unwrap()), via_a),
        dist(ee(&ab.mean(0.75).unwrap()), via_b),
    );
    assert!(ea < 0.01 && eb < 0.01, "errors {ea} m and {eb} m");
    // Without co-activation each ProMP misses the other's via-point.
    assert!(dist(ee(&pa.mean(0.75).unwrap()), via_b) > 0.03);
    assert!(dist(ee(&pb.mean(0.25).unwrap()), via_a) > 0.03);
    // Coupling: at its via-point A's end effector varies far less than its joints.
    let samples = pa.sample(200, &[0.25], &mut from_seed(9)).unwrap();
    let pts: Vec<[f64; 2]> = samples
        .iter()
        .map(|s| ee(&s.positions().row(0).transpose()))
        .collect();
    let m = [
        pts.iter().map(|p| p[0]).sum::<f64>() / 200.0,
        pts.iter().map(|p| p[1]).sum::<f64>() / 200.0,
    ];
    let ee_std = (pts.iter().map(|p| dist(*p, m).powi(2)).sum::<f64>() / 199.0 / 2.0).sqrt();
    let joint_std = pa.std(0.25).unwrap().mean();
    assert!(
        ee_std < 0.2 * joint_std,
        "end-effector std {ee_std} vs joint std {joint_std}"
    );
}

/// A ProMP over `groups[i]`'s DOFs of an `n`-DOF space, in information form:
/// the embedding of `p` with zero precision on every other DOF.
fn embedded_information(p: &ProMp, group: &[usize], n: usize) -> (Matrix, Vector) {
    let nb = p.basis().len();
    // P maps the group's weights into the full weight vector.
    let mut pm = Matrix::zeros(n * nb, p.dof() * nb);
    for (a, &g) in group.iter().enumerate() {
        for b in 0..nb {
            pm[(g * nb + b, a * nb + b)] = 1.0;
        }
    }
    let lambda = p.weights().cov().clone().try_inverse().unwrap();
    let eta = &lambda * p.weights().mean();
    (&pm * &lambda * pm.transpose(), &pm * eta)
}

/// Stacking ProMPs over disjoint DOF groups is the product of their
/// embeddings (each with zero precision on the other DOFs), computed here in
/// information form by brute force; each group's marginal is its ProMP.
#[test]
fn stack_is_the_product_of_embeddings_and_keeps_each_marginal() {
    let (a, b) = (known(2, 5, 41, 0.3), known(1, 5, 42, -0.2));
    let groups = vec![vec![0, 2], vec![1]];
    let s = ProMp::stack(&[a.clone(), b.clone()], Some(&groups)).unwrap();
    assert_eq!(s.dof(), 3);
    let (la, ea) = embedded_information(&a, &groups[0], 3);
    let (lb, eb) = embedded_information(&b, &groups[1], 3);
    let cov = (la + lb).try_inverse().unwrap();
    let mean = &cov * (ea + eb);
    let scale = cov.amax();
    assert!((&cov - s.weights().cov()).amax() < 1e-9 * scale);
    assert!((mean - s.weights().mean()).amax() < 1e-9);
    for t in [0.0, 0.3, 0.7, 1.0] {
        let (m, c) = (s.mean(t).unwrap(), s.cov(t).unwrap());
        for (p, g) in [(&a, &groups[0]), (&b, &groups[1])] {
            let (pm, pc) = (p.mean(t).unwrap(), p.cov(t).unwrap());
            for (i, &gi) in g.iter().enumerate() {
                assert!((m[gi] - pm[i]).abs() < 1e-12, "mean at t = {t}");
                for (j, &gj) in g.iter().enumerate() {
                    assert!((c[(gi, gj)] - pc[(i, j)]).abs() < 1e-12, "cov at t = {t}");
                }
            }
        }
        // Independent groups: no covariance across them.
        assert_eq!(c[(0, 1)], 0.0);
        assert_eq!(c[(1, 2)], 0.0);
    }
    // Without `dofs` the groups follow one another.
    let d = ProMp::stack(&[a.clone(), b.clone()], None).unwrap();
    assert!((d.mean(0.5).unwrap().rows(0, 2) - a.mean(0.5).unwrap()).amax() < 1e-12);
    assert!((d.mean(0.5).unwrap()[2] - b.mean(0.5).unwrap()[0]).abs() < 1e-12);
    // The operators work on the stacked ProMP, group by group: a product of
    // stacks is the stack of the products.
    let (a2, b2) = (known(2, 5, 43, 0.1), known(1, 5, 44, 0.0));
    let left = s
        .product(&ProMp::stack(&[a2.clone(), b2.clone()], Some(&groups)).unwrap())
        .unwrap();
    let right = ProMp::stack(
        &[a.product(&a2).unwrap(), b.product(&b2).unwrap()],
        Some(&groups),
    )
    .unwrap();
    let scale = right.weights().cov().amax();
    assert!((left.weights().cov() - right.weights().cov()).amax() < 1e-9 * scale);
    assert!((left.weights().mean() - right.weights().mean()).amax() < 1e-8);
}

#[test]
fn stack_refuses_mismatched_promps_and_bad_groups() {
    let (a, b) = (known(2, 5, 41, 0.0), known(1, 5, 42, 0.0));
    let err = |ps: &[ProMp], g: Option<&[Vec<usize>]>| ProMp::stack(ps, g).unwrap_err().to_string();
    let other_basis = known(1, 6, 42, 0.0);
    assert!(err(&[a.clone(), other_basis], None).contains("same bases"));
    let longer = ProMp::new(
        b.basis().clone(),
        1,
        2.0,
        b.weights().clone(),
        b.noise().clone(),
    )
    .unwrap();
    assert!(err(&[a.clone(), longer], None).contains("equal duration"));
    let ab = [a.clone(), b.clone()];
    let e = err(&ab, Some(&[vec![0, 1], vec![1]]));
    assert!(e.contains("must not overlap") && e.contains("DOF 1"), "{e}");
    let e = err(&ab, Some(&[vec![0, 3], vec![1]]));
    assert!(e.contains("DOF 3") && e.contains("outside"), "{e}");
    let e = err(&ab, Some(&[vec![0], vec![1]]));
    assert!(e.contains("has 2 DOFs"), "{e}");
    let e = err(&ab, Some(&[vec![0, 1]]));
    assert!(e.contains("one group per ProMP"), "{e}");
    assert!(err(&[], None).contains("at least one"));
}

#[test]
fn script_stack() {
    let (mut rt, _) = runtime_with_demos();
    let _ = rt
        .eval(r#"let p = promp_fit(demos, #{ basis: 6 }); let q = p.condition(0.5, [0.1, 0.0], 1e-4);"#)
        .unwrap();
    let s: ProMp = rt
        .eval("stack([p, q], #{ dofs: [[0, 2], [1, 3]] })")
        .unwrap()
        .cast();
    let (p, q): (ProMp, ProMp) = (rt.eval("p").unwrap().cast(), rt.eval("q").unwrap().cast());
    let m = s.mean(0.4).unwrap();
    assert!((m[0] - p.mean(0.4).unwrap()[0]).abs() < 1e-12);
    assert!((m[3] - q.mean(0.4).unwrap()[1]).abs() < 1e-12);
    assert_eq!(rt.eval("stack([p, q]).dof()").unwrap().as_int().unwrap(), 4);
    let e = script_err(&mut rt, "stack([p, q], #{ dofs: [[0, 1], [1, 2]] })");
    assert!(e.contains("must not overlap"), "{e}");
    let e = script_err(&mut rt, "stack([p, q], #{ dof: [[0, 1], [2, 3]] })");
    assert!(e.contains("dof"), "{e}");
    let e = script_err(&mut rt, "stack([p, q], #{ demos: demos })");
    assert!(
        e.contains("all 4 stacked DOFs") && e.contains("has 2"),
        "{e}"
    );
    let e = script_err(&mut rt, "stack([p, q], #{ dofs: [0, 1] })");
    assert!(e.contains("dofs"), "{e}");
}

/// With demonstrations of both groups, stack learns how the groups covary:
/// each group's marginal stays its own ProMP, and conditioning one group's
/// DOF moves the other group's as the demonstrations did; blending and
/// products work on the result.
#[test]
fn stack_learns_the_cross_covariance_from_joint_demos() {
    use modpol::primitives::trajectory::Trajectory;
    let times: Vec<f64> = (0..=50).map(|k| k as f64 / 50.0).collect();
    let mut rng = from_seed(77);
    let mut demos = Vec::new();
    for _ in 0..30 {
        // DOF 1 follows DOF 0 (amplitude shared), DOF 2 on its own.
        let a: f64 = rand_distr::Distribution::sample(&rand_distr::StandardNormal, &mut rng);
        let c: f64 = rand_distr::Distribution::sample(&rand_distr::StandardNormal, &mut rng);
        let q = Matrix::from_fn(times.len(), 3, |k, j| {
            let s = (std::f64::consts::PI * times[k]).sin();
            match j {
                0 => 0.3 * a * s,
                1 => 0.3 * a * s + 0.01 * c,
                _ => 0.2 * c * s,
            }
        });
        demos.push(Trajectory::new(times.clone(), q).unwrap());
    }
    let part = |cols: &[usize]| {
        let ds: Vec<Trajectory> = demos
            .iter()
            .map(|d| {
                Trajectory::new(
                    times.clone(),
                    Matrix::from_fn(times.len(), cols.len(), |k, j| d.positions()[(k, cols[j])]),
                )
                .unwrap()
            })
            .collect();
        fit(
            &ds,
            &FitOptions {
                basis: 6,
                ..Default::default()
            },
        )
        .unwrap()
    };
    let (arm, base) = (part(&[0]), part(&[1, 2]));
    let groups = vec![vec![0], vec![1, 2]];
    let joint =
        ProMp::stack_correlated(&[arm.clone(), base.clone()], Some(&groups), &demos).unwrap();
    let independent = ProMp::stack(&[arm.clone(), base.clone()], Some(&groups)).unwrap();
    for t in [0.25, 0.5] {
        let c = joint.cov(t).unwrap();
        assert!((c[(0, 0)] - arm.cov(t).unwrap()[(0, 0)]).abs() < 1e-9 * c[(0, 0)]);
        let bc = base.cov(t).unwrap();
        for (i, j) in [(0, 0), (0, 1), (1, 1)] {
            assert!((c[(1 + i, 1 + j)] - bc[(i, j)]).abs() < 1e-9 * bc.amax());
        }
        // DOF 0 and DOF 1 covary as in the demos (correlation near 1).
        let rho = c[(0, 1)] / (c[(0, 0)] * c[(1, 1)]).sqrt();
        assert!(rho > 0.95, "correlation {rho} at t = {t}");
        assert_eq!(independent.cov(t).unwrap()[(0, 1)], 0.0);
    }
    // Pinning the arm's DOF at t = 0.5 moves the base's first DOF with it,
    // and only when the groups' covariance was learned.
    let via = |p: &ProMp| {
        p.condition_on(
            0.5,
            &ViaPoint {
                dofs: Some(vec![0]),
                pos: Some(Vector::from_vec(vec![0.25])),
                vel: None,
                sigma: Accuracy::Scalar(1e-8),
            },
        )
        .unwrap()
        .mean(0.5)
        .unwrap()
    };
    let (mj, mi) = (via(&joint), via(&independent));
    assert!((mj[1] - 0.25).abs() < 0.03, "base DOF follows: {}", mj[1]);
    assert!((mi[1] - independent.mean(0.5).unwrap()[1]).abs() < 1e-9);
    // The operators work on the stacked ProMP.
    let b = blend(
        &[joint.clone(), joint.clone()],
        &[vec![0.5; 3], vec![0.5; 3]],
        &[0.0, 0.5, 1.0],
    )
    .unwrap();
    assert!((b.mean_at(1).rows(0, 3) - joint.mean(0.5).unwrap()).amax() < 1e-9);
    assert!(joint.product(&independent).is_ok());
    // Demos of the wrong size are refused.
    let e = ProMp::stack_correlated(&[arm.clone(), base.clone()], Some(&groups), &demos[..1])
        .unwrap_err()
        .to_string();
    assert!(e.contains("at least two"), "{e}");
    let e = ProMp::stack_correlated(
        &[arm, base],
        None,
        &[
            demos[0].clone(),
            Trajectory::new(times.clone(), Matrix::zeros(51, 2)).unwrap(),
        ],
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("all 3 stacked DOFs"), "{e}");
}
