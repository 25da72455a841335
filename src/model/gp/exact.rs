//! The exact GP of one output in standardised units: the negative log
//! marginal likelihood with its analytic gradient (GPML eq. 5.9), and the
//! cached posterior (Cholesky factor L of K + σ_n²I, α = K⁻¹y, L⁻¹).

use super::dense::{
    cholesky_in_place, cholesky_solve, lower_gram_of_lower, lower_inverse, mirror_lower,
};
use super::kernel::{gram, scaled_rows, Theta};
use super::posterior::Posterior;
use crate::error::{Error, Result};
use crate::math::{Matrix, Vector};

/// The relative jitters tried, in turn, when a kernel matrix is not
/// numerically positive definite: multiples of its mean diagonal added to the
/// diagonal. 1e-10 only repairs round-off; 1e-4 already changes the model a
/// little, so the ladder stops there and the caller gets an error.
pub(crate) const JITTERS: [f64; 5] = [0.0, 1e-10, 1e-8, 1e-6, 1e-4];

/// The Cholesky factor of the symmetric `k`, with the smallest jitter of
/// [`JITTERS`] that makes it positive definite (returned with it, as the
/// absolute amount added to the diagonal).
/// `floor` bounds the scale of the jitter from below (a posterior
/// covariance whose diagonal is all but zero still gets a usable jitter).
pub(crate) fn factor_with_jitter(k: &Matrix, floor: f64, what: &str) -> Result<(Matrix, f64)> {
    let n = k.nrows();
    if k.iter().any(|v| !v.is_finite()) {
        return Err(Error::numerical(format!(
            "{what}: the kernel matrix has non-finite entries (hyper-parameters out of range)"
        )));
    }
    let mean_diag = if n == 0 {
        1.0
    } else {
        k.diagonal().mean().abs().max(floor).max(f64::MIN_POSITIVE)
    };
    for rel in JITTERS {
        let mut l = k.clone();
        let add = rel * mean_diag;
        for i in 0..n {
            l[(i, i)] += add;
        }
        if cholesky_in_place(&mut l) {
            return Ok((l, add));
        }
    }
    Err(Error::numerical(format!(
        "{what}: the {n} × {n} kernel matrix is not positive definite even with a jitter of 1e-4 × its mean diagonal; the data are singular for this model (e.g. repeated inputs with no noise)"
    )))
}

/// What the likelihood and the posterior both start from.
struct Factored {
    /// The inputs scaled by 1/ℓ, row-major.
    xs: Vec<f64>,
    /// The noise-free kernel matrix K_f.
    kf: Matrix,
    /// The Cholesky factor of K_f + σ_n²I (with jitter if needed).
    l: Matrix,
    /// α = (K_f + σ_n²I)⁻¹ y.
    alpha: Vector,
    /// −log p(y | X, θ).
    value: f64,
}

/// Factor K_f + σ_n²I at θ and evaluate −log p(y | X, θ) =
/// ½ yᵀα + Σ log L_ii + (n/2) log 2π.
fn factor(x: &Matrix, y: &Vector, theta: &Theta) -> Result<Factored> {
    let (n, d) = x.shape();
    let xs = scaled_rows(x, &theta.inv_ell());
    let kf = gram(&xs, n, d, theta.sf2());
    let sn2 = theta.sn2();
    let with_noise = || {
        let mut k = kf.clone();
        for i in 0..n {
            k[(i, i)] += sn2;
        }
        k
    };
    // Factor a copy in place, and only if that fails go down the jitter
    // ladder (which needs K again): an evaluation of the optimiser then
    // copies the n × n matrix once, not twice.
    let mut l = with_noise();
    let finite = sn2.is_finite() && kf.iter().all(|v| v.is_finite());
    if !(finite && cholesky_in_place(&mut l)) {
        l = factor_with_jitter(&with_noise(), 0.0, "GP fit")?.0;
    }
    let alpha = cholesky_solve(&l, y);
    let log_det: f64 = (0..n).map(|i| l[(i, i)].ln()).sum();
    let value = 0.5 * y.dot(&alpha) + log_det + 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();
    Ok(Factored {
        xs,
        kf,
        l,
        alpha,
        value,
    })
}

/// The negative log marginal likelihood −log p(y | X, θ) of standardised
/// data, and its gradient with respect to [log ℓ, log σ_f, log σ_n] when
/// `want_grad`.
///
/// The gradient is ½ tr((K⁻¹ − ααᵀ) ∂K/∂θ) with ∂K/∂log ℓ_d = K_f ∘ D_d/ℓ_d²,
/// ∂K/∂log σ_f = 2K_f and ∂K/∂log σ_n = 2σ_n² I (K_f the noise-free kernel,
/// D_d the squared distances in dimension d); it needs the whole of K⁻¹,
/// which is what makes it cost a few matrix products.
pub(crate) fn nll(
    x: &Matrix,
    y: &Vector,
    theta: &Theta,
    want_grad: bool,
) -> Result<(f64, Option<Vec<f64>>)> {
    let (n, d) = x.shape();
    let Factored {
        xs,
        kf,
        l,
        alpha,
        value,
    } = factor(x, y, theta)?;
    let sn2 = theta.sn2();
    if !want_grad {
        return Ok((value, None));
    }
    let kinv = lower_gram_of_lower(&lower_inverse(&l));
    // M = (K⁻¹ − ααᵀ) ∘ K_f off the diagonal, made whole from the lower
    // triangle. Then ½ Σ_ij M_ij (x_it − x_jt)² = Σ_i x_it² r_i − x_tᵀ M x_t
    // with r = M 1: every length-scale's term from one product M X instead
    // of a loop over n² pairs and d dimensions.
    let mut m = Matrix::zeros(n, n);
    let mut g_sf = 0.0;
    let mut trace_w = 0.0;
    for j in 0..n {
        let aj = alpha[j];
        let w_jj = kinv[(j, j)] - aj * aj;
        g_sf += w_jj * kf[(j, j)];
        trace_w += w_jj;
        for i in j + 1..n {
            m[(i, j)] = (kinv[(i, j)] - alpha[i] * aj) * kf[(i, j)];
        }
    }
    mirror_lower(&mut m);
    g_sf += m.sum();
    let xm = Matrix::from_fn(n, d, |i, t| xs[i * d + t]);
    let mx = &m * &xm;
    let r = m.column_sum();
    let mut g = vec![0.0; d + 2];
    for (t, gt) in g.iter_mut().take(d).enumerate() {
        let mut s = 0.0;
        for i in 0..n {
            let xi = xm[(i, t)];
            s += xi * (xi * r[i] - mx[(i, t)]);
        }
        *gt = s;
    }
    g[d] = g_sf;
    g[d + 1] = sn2 * trace_w;
    Ok((value, Some(g)))
}

/// The exact posterior of standardised data at fixed θ, and its negative
/// log marginal likelihood.
pub(crate) fn posterior(x: &Matrix, y: &Vector, theta: &Theta) -> Result<(f64, Posterior)> {
    let n = x.nrows();
    crate::memory::check(
        "a GP fit (the n × n kernel matrix, several copies)",
        &[n, n, 4],
        8,
    )?;
    let Factored {
        l, alpha, value, ..
    } = factor(x, y, theta)?;
    if !value.is_finite() || alpha.iter().any(|a| !a.is_finite()) {
        return Err(Error::numerical(
            "GP fit: the marginal likelihood is not finite (the data are singular for this model)",
        ));
    }
    Ok((
        value,
        Posterior {
            alpha,
            minus: lower_inverse(&l),
            plus: None,
        },
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ∂(−log p)/∂θ against central differences with h = 1e-5 on the
    /// log-parameters: the truncation error is O(h²) ≈ 1e-10 and the
    /// round-off about ε·|f|/h ≈ 1e-10 for |f| ≈ 10, so 1e-6 relative (of
    /// the largest gradient component) leaves a wide margin and still
    /// catches any missing factor or term.
    #[test]
    fn the_gradient_matches_central_differences() {
        let n = 40;
        let x = Matrix::from_fn(n, 3, |i, j| {
            ((i * (j + 3) * 7919) % 101) as f64 / 50.0 - 1.0
        });
        let y = Vector::from_fn(n, |i, _| {
            (2.0 * x[(i, 0)]).sin() + 0.3 * x[(i, 1)] + 0.05 * ((i * 31) % 7) as f64
        });
        for theta in [
            Theta {
                log_ell: vec![-0.3, 0.4, 1.5],
                log_sf: 0.2,
                log_sn: -1.5,
            },
            Theta {
                log_ell: vec![0.0, -1.0, 2.0],
                log_sf: -0.5,
                log_sn: -3.0,
            },
        ] {
            let (_, g) = nll(&x, &y, &theta, true).unwrap();
            let g = g.unwrap();
            let p = theta.to_vec();
            let h = 1e-5;
            let scale = g.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            for k in 0..p.len() {
                let mut a = p.clone();
                let mut b = p.clone();
                a[k] += h;
                b[k] -= h;
                let fa = nll(&x, &y, &Theta::from_slice(&a), false).unwrap().0;
                let fb = nll(&x, &y, &Theta::from_slice(&b), false).unwrap().0;
                let fd = (fa - fb) / (2.0 * h);
                assert!(
                    (fd - g[k]).abs() <= 1e-6 * scale,
                    "parameter {k}: analytic {} vs central difference {fd}",
                    g[k]
                );
            }
        }
    }
}
