//! Linear algebra with numerical safeguards: symmetric positive-definite
//! factorisations that add jitter instead of failing on round-off, solves in
//! place of explicit inverses, eigenvalue floors, and sampling from N(μ, Σ).

use super::{Matrix, Vector};
use crate::error::{Error, Result};
use crate::rng::Rng;
use nalgebra::Cholesky;
use rand_distr::{Distribution, StandardNormal};

/// Make `m` exactly symmetric: (M + Mᵀ)/2. Round-off in products such as
/// Ψᵀ Σ Ψ breaks symmetry and then Cholesky fails spuriously.
pub fn symmetrize(m: &Matrix) -> Matrix {
    (m + m.transpose()) * 0.5
}

/// (A + Aᵀ)/2 in place, for a square A: removes the round-off asymmetry that a
/// difference of products leaves, without a temporary.
pub fn symmetrize_in_place(m: &mut Matrix) {
    let n = m.nrows();
    debug_assert_eq!(n, m.ncols());
    for j in 0..n {
        for i in (j + 1)..n {
            let v = 0.5 * (m[(i, j)] + m[(j, i)]);
            m[(i, j)] = v;
            m[(j, i)] = v;
        }
    }
}

/// Σ − A Bᵀ for a symmetric Σ (n × n) and a product A Bᵀ (A, B: n × m) that
/// is symmetric too, such as the conditioning update K (Σ Hᵀ)ᵀ. Only the
/// lower triangle is computed and then mirrored, so the result is exactly
/// symmetric.
///
/// Written by hand rather than with `gemm`: for the small inner dimension m
/// of a via-point (a few observed values) a general product spends most of
/// its time on the edges of its micro-kernel, and it cannot use the symmetry
/// that halves the work here. It is compiled for AVX2 too and picks that
/// version at run time (`multiversion`); Rust never fuses a multiply and an
/// add, so both versions give the same bits.
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
pub fn symmetric_downdate(sigma: &Matrix, a: &Matrix, b: &Matrix) -> Matrix {
    let n = sigma.nrows();
    let m = a.ncols();
    debug_assert!(sigma.ncols() == n && a.nrows() == n && b.shape() == (n, m));
    let mut out = sigma.clone();
    let data = out.as_mut_slice();
    let a_cols: Vec<&[f64]> = a.as_slice().chunks_exact(n).collect();
    let b_data = b.as_slice();
    let mut coef = vec![0.0; m];
    for j in 0..n {
        // x − c·a equals x + (−c)·a bit for bit.
        for (r, c) in coef.iter_mut().enumerate() {
            *c = -b_data[r * n + j];
        }
        accumulate_weighted(&mut data[j * n + j..(j + 1) * n], &coef, &a_cols, j);
    }
    for j in 0..n {
        for i in (j + 1)..n {
            data[i * n + j] = data[j * n + i];
        }
    }
    out
}

/// y[t] += Σ_r c_r · x_r[offset + t] for every t < y.len(), with x_r = `xs[r]`.
///
/// The partial sums of a block of times stay in registers while the terms are
/// added (blocks of 16, then 4, then single times), so each x value is loaded
/// once and each y value stored once. At every t the terms are added in the
/// order of r, so the blocking never changes the result. Inlined into the
/// callers' multiversioned kernels so that it is vectorised for their target.
#[inline(always)]
pub(crate) fn accumulate_weighted(y: &mut [f64], coef: &[f64], xs: &[&[f64]], offset: usize) {
    #[inline(always)]
    fn block<const L: usize>(y: &mut [f64], coef: &[f64], xs: &[&[f64]], at: usize) {
        let mut acc: [f64; L] = y.try_into().expect("a block of L values");
        for (c, x) in coef.iter().zip(xs) {
            let x: &[f64; L] = x[at..at + L].try_into().expect("a block of L values");
            for l in 0..L {
                acc[l] += c * x[l];
            }
        }
        y.copy_from_slice(&acc);
    }
    let len = y.len();
    let mut t = 0;
    while t + 16 <= len {
        block::<16>(&mut y[t..t + 16], coef, xs, offset + t);
        t += 16;
    }
    while t + 4 <= len {
        block::<4>(&mut y[t..t + 4], coef, xs, offset + t);
        t += 4;
    }
    while t < len {
        block::<1>(&mut y[t..t + 1], coef, xs, offset + t);
        t += 1;
    }
}

/// Cholesky factor of a symmetric positive (semi-)definite matrix.
///
/// Tries the matrix as it is, then adds growing jitter `δ·mean(diag)·I`
/// (δ = 1e-12 … 1e-4) so that matrices that are positive definite up to
/// round-off still factor. Fails with a clear error otherwise.
pub fn cholesky_jitter(m: &Matrix, what: &str) -> Result<Cholesky<f64, nalgebra::Dyn>> {
    if m.nrows() != m.ncols() {
        return Err(Error::invalid(format!(
            "{what} must be square, got {}x{}",
            m.nrows(),
            m.ncols()
        )));
    }
    if m.iter().any(|x| !x.is_finite()) {
        return Err(Error::numerical(format!("{what} contains NaN or infinity")));
    }
    let s = symmetrize(m);
    if let Some(c) = Cholesky::new(s.clone()) {
        return Ok(c);
    }
    let n = s.nrows().max(1);
    let scale = (s.trace() / n as f64).abs().max(1e-300);
    let mut delta = 1e-12;
    while delta <= 1e-4 {
        let j = &s + Matrix::identity(s.nrows(), s.ncols()) * (delta * scale);
        if let Some(c) = Cholesky::new(j) {
            return Ok(c);
        }
        delta *= 10.0;
    }
    Err(Error::numerical(format!("{what} is not positive definite")))
}

/// True when `m` is symmetric (to a relative 1e-9) and its Cholesky factor exists.
pub fn is_positive_definite(m: &Matrix) -> bool {
    if m.nrows() != m.ncols() || m.iter().any(|x| !x.is_finite()) {
        return false;
    }
    let scale = m.amax().max(1e-300);
    if (m - m.transpose()).amax() > 1e-9 * scale {
        return false;
    }
    Cholesky::new(symmetrize(m)).is_some()
}

/// Solve A X = B for symmetric positive-definite A (with jitter if needed).
pub fn spd_solve(a: &Matrix, b: &Matrix, what: &str) -> Result<Matrix> {
    Ok(cholesky_jitter(a, what)?.solve(b))
}

/// Clamp the eigenvalues of a symmetric matrix from below at `floor`, which keeps
/// a covariance estimate positive definite after a weighted ML update.
pub fn floor_eigenvalues(m: &Matrix, floor: f64) -> Matrix {
    let eig = nalgebra::SymmetricEigen::new(symmetrize(m));
    let vals = eig
        .eigenvalues
        .map(|l| if l.is_finite() { l.max(floor) } else { floor });
    let v = &eig.eigenvectors;
    symmetrize(&(v * Matrix::from_diagonal(&vals) * v.transpose()))
}

/// log det of an SPD matrix from its Cholesky factor: 2 Σ log L_ii.
pub fn log_det_chol(c: &Cholesky<f64, nalgebra::Dyn>) -> f64 {
    2.0 * c.l_dirty().diagonal().iter().map(|x| x.ln()).sum::<f64>()
}

/// A vector of independent standard normal draws.
pub fn randn_vector(n: usize, rng: &mut Rng) -> Vector {
    Vector::from_fn(n, |_, _| StandardNormal.sample(rng))
}

/// One draw from N(mean, L Lᵀ) given the lower Cholesky factor `l`.
pub fn sample_mvn(mean: &Vector, l: &Matrix, rng: &mut Rng) -> Vector {
    mean + l * randn_vector(mean.len(), rng)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symmetric_downdate_matches_the_dense_product() {
        let mut rng = crate::rng::from_seed(7);
        for (n, m) in [(1, 1), (5, 3), (16, 2), (17, 7), (33, 4), (70, 7)] {
            let g = |r: usize, c: usize, rng: &mut crate::rng::Rng| {
                Matrix::from_fn(r, c, |_, _| {
                    rand_distr::Distribution::<f64>::sample(&rand_distr::StandardNormal, rng)
                })
            };
            let x = g(n, n, &mut rng);
            let sigma = &x * x.transpose();
            let a = g(n, m, &mut rng);
            let c = g(m, m, &mut rng);
            let c = &c * c.transpose();
            // B = A C with C symmetric, so A Bᵀ = A C Aᵀ is symmetric.
            let b = &a * &c;
            let want = &sigma - &a * b.transpose();
            let got = symmetric_downdate(&sigma, &a, &b);
            assert!(
                (&got - &want).amax() < 1e-12 * want.amax().max(1.0),
                "n={n} m={m}"
            );
            assert_eq!(got, got.transpose(), "n={n} m={m}");
        }
    }

    #[test]
    fn accumulate_weighted_is_the_plain_sum_bit_for_bit() {
        let mut rng = crate::rng::from_seed(8);
        let mut r =
            || rand_distr::Distribution::<f64>::sample(&rand_distr::StandardNormal, &mut rng);
        for len in 0..41 {
            for offset in [0, 3] {
                let coef: Vec<f64> = (0..5).map(|_| r()).collect();
                let cols: Vec<Vec<f64>> = (0..5)
                    .map(|_| (0..len + offset).map(|_| r()).collect())
                    .collect();
                let xs: Vec<&[f64]> = cols.iter().map(|c| c.as_slice()).collect();
                let y0: Vec<f64> = (0..len).map(|_| r()).collect();
                let mut y = y0.clone();
                accumulate_weighted(&mut y, &coef, &xs, offset);
                for t in 0..len {
                    let mut want = y0[t];
                    for (c, x) in coef.iter().zip(&cols) {
                        want += c * x[offset + t];
                    }
                    assert_eq!(y[t], want, "len={len} offset={offset} t={t}");
                }
            }
        }
    }

    #[test]
    fn jitter_rescues_semidefinite() {
        // Rank-1 matrix: positive semi-definite, not definite.
        let v = Vector::from_vec(vec![1.0, 2.0, 3.0]);
        let m = &v * v.transpose();
        assert!(Cholesky::new(m.clone()).is_none());
        assert!(cholesky_jitter(&m, "m").is_ok());
        let neg = Matrix::from_diagonal(&Vector::from_vec(vec![1.0, -1.0]));
        assert!(cholesky_jitter(&neg, "m").is_err());
    }

    #[test]
    fn eigen_floor_makes_pd() {
        let m = Matrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]); // eigenvalues 3, -1
        let f = floor_eigenvalues(&m, 1e-3);
        assert!(is_positive_definite(&f));
        let e = nalgebra::SymmetricEigen::new(f).eigenvalues;
        assert!((e.min() - 1e-3).abs() < 1e-9 && (e.max() - 3.0).abs() < 1e-9);
    }

    #[test]
    fn log_det_matches() {
        let m = Matrix::from_row_slice(2, 2, &[4.0, 1.0, 1.0, 3.0]);
        let c = cholesky_jitter(&m, "m").unwrap();
        assert!((log_det_chol(&c) - 11f64.ln()).abs() < 1e-12);
    }
}
