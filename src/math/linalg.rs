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
/// that halves the work here. It is compiled for AVX2 with FMA too and picks
/// that version at run time (`multiversion`); every multiply-add is fused in
/// both versions (see [`accumulate_weighted`]), so they give the same bits.
#[multiversion::multiversion(targets("x86_64+avx+avx2+fma"))]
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
        // fma(−c, a, x) is x − c·a rounded once.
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
/// added (blocks of 32, 16, 4, then single times), so each x value is loaded
/// once and each y value stored once. At every t the terms are added in the
/// order of r, each by one fused multiply-add (`mul_add`, rounded once), so
/// neither the blocking nor the instruction set changes the result: the FMA
/// build of a kernel and the portable one (which calls the correctly rounded
/// libm `fma`) give the same bits. Inlined into the callers' multiversioned
/// kernels so that it is vectorised for their target.
#[inline(always)]
pub(crate) fn accumulate_weighted(y: &mut [f64], coef: &[f64], xs: &[&[f64]], offset: usize) {
    /// Blocks of L times from `t` on while they fit.
    #[inline(always)]
    fn blocks<const L: usize>(
        y: &mut [f64],
        coef: &[f64],
        xs: &[&[f64]],
        offset: usize,
        t: &mut usize,
    ) {
        while *t + L <= y.len() {
            let block = &mut y[*t..*t + L];
            let acc = weighted_block::<L>(
                (&*block).try_into().expect("a block of L values"),
                coef,
                xs,
                offset + *t,
            );
            block.copy_from_slice(&acc);
            *t += L;
        }
    }
    let mut t = 0;
    // 32 times are 8 AVX registers of partial sums: enough independent
    // multiply-add chains to hide the instruction's latency.
    blocks::<32>(y, coef, xs, offset, &mut t);
    blocks::<16>(y, coef, xs, offset, &mut t);
    blocks::<4>(y, coef, xs, offset, &mut t);
    blocks::<1>(y, coef, xs, offset, &mut t);
}

/// acc[l] + Σ_r c_r · x_r[at + l], the terms fused in the order of r.
#[inline(always)]
fn weighted_block<const L: usize>(
    mut acc: [f64; L],
    coef: &[f64],
    xs: &[&[f64]],
    at: usize,
) -> [f64; L] {
    for (c, x) in coef.iter().zip(xs) {
        let x: &[f64; L] = x[at..at + L].try_into().expect("a block of L values");
        for l in 0..L {
            acc[l] = c.mul_add(x[l], acc[l]);
        }
    }
    acc
}

/// C += A·B for column-major C (m × n, `c`), A given by its columns
/// (`a_cols`, m values each) and B by its columns (`b_cols`), where the rows
/// [i0, i0 + R) of C take only the terms r < `terms(i0, R)`: all of them for
/// a full product, fewer when A is lower triangular (the rest of the row is
/// zero).
///
/// Blocks of 8 rows × 4 columns of C stay in 8 AVX registers while the terms
/// are added, so each loaded value of A serves 4 columns and each of B 8
/// rows (then narrower blocks at the edges). Every entry is its initial
/// value plus the terms in the order of r, each fused (`mul_add`), so the
/// result depends neither on the blocking nor on the number of columns nor on
/// the instruction set (see [`accumulate_weighted`]). Inlined into the
/// callers' multiversioned kernels.
#[inline(always)]
pub(crate) fn accumulate_product(
    c: &mut [f64],
    a_cols: &[&[f64]],
    b_cols: &[&[f64]],
    terms: impl Fn(usize, usize) -> usize,
) {
    let m = a_cols.first().map_or(0, |a| a.len());
    debug_assert_eq!(c.len(), m * b_cols.len());
    let mut j = 0;
    while j < b_cols.len() {
        let width = match b_cols.len() - j {
            w if w >= 4 => 4,
            w if w >= 2 => 2,
            _ => 1,
        };
        let mut i = 0;
        while i < m {
            let rows = product_block_rows(m - i);
            let n_terms = terms(i, rows);
            match (rows, width) {
                (8, 4) => product_block::<8, 4>(c, m, a_cols, b_cols, i, j, n_terms),
                (8, 2) => product_block::<8, 2>(c, m, a_cols, b_cols, i, j, n_terms),
                (8, _) => product_block::<8, 1>(c, m, a_cols, b_cols, i, j, n_terms),
                (4, 4) => product_block::<4, 4>(c, m, a_cols, b_cols, i, j, n_terms),
                (4, 2) => product_block::<4, 2>(c, m, a_cols, b_cols, i, j, n_terms),
                (4, _) => product_block::<4, 1>(c, m, a_cols, b_cols, i, j, n_terms),
                (_, 4) => product_block::<1, 4>(c, m, a_cols, b_cols, i, j, n_terms),
                (_, 2) => product_block::<1, 2>(c, m, a_cols, b_cols, i, j, n_terms),
                _ => product_block::<1, 1>(c, m, a_cols, b_cols, i, j, n_terms),
            }
            i += rows;
        }
        j += width;
    }
}

/// The height of [`accumulate_product`]'s next row block when `remaining`
/// rows are left (it decides a triangular product's term count per row).
fn product_block_rows(remaining: usize) -> usize {
    match remaining {
        h if h >= 8 => 8,
        h if h >= 4 => 4,
        _ => 1,
    }
}

/// One R × D block of [`accumulate_product`] at row i0 and column j0.
#[inline(always)]
fn product_block<const R: usize, const D: usize>(
    c: &mut [f64],
    m: usize,
    a_cols: &[&[f64]],
    b_cols: &[&[f64]],
    i0: usize,
    j0: usize,
    n_terms: usize,
) {
    let mut acc = [[0.0; R]; D];
    let mut b: [&[f64]; D] = [&[]; D];
    for (d, b) in b.iter_mut().enumerate() {
        *b = &b_cols[j0 + d][..n_terms];
    }
    for (d, acc) in acc.iter_mut().enumerate() {
        let at = (j0 + d) * m + i0;
        acc.copy_from_slice(&c[at..at + R]);
    }
    for (r, a) in a_cols[..n_terms].iter().enumerate() {
        let a: &[f64; R] = a[i0..i0 + R].try_into().expect("a block of R rows");
        for d in 0..D {
            let coef = b[d][r];
            for l in 0..R {
                acc[d][l] = coef.mul_add(a[l], acc[d][l]);
            }
        }
    }
    for (d, acc) in acc.iter().enumerate() {
        let at = (j0 + d) * m + i0;
        c[at..at + R].copy_from_slice(acc);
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
            // The kernel the dispatcher picks (AVX2 + FMA on most machines)
            // gives the bits of the portable scalar recurrence: each term
            // fused in the order of r.
            for j in 0..n {
                for i in j..n {
                    let mut want = sigma[(i, j)];
                    for r in 0..m {
                        want = (-b[(j, r)]).mul_add(a[(i, r)], want);
                    }
                    assert_eq!(got[(i, j)], want, "n={n} m={m} ({i}, {j})");
                }
            }
        }
    }

    #[test]
    fn accumulate_weighted_is_the_fused_sum_bit_for_bit() {
        let mut rng = crate::rng::from_seed(8);
        let mut r =
            || rand_distr::Distribution::<f64>::sample(&rand_distr::StandardNormal, &mut rng);
        for len in 0..75 {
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
                        want = c.mul_add(x[offset + t], want);
                    }
                    assert_eq!(y[t], want, "len={len} offset={offset} t={t}");
                }
            }
        }
    }

    #[test]
    fn accumulate_product_is_the_fused_sum_bit_for_bit() {
        let mut rng = crate::rng::from_seed(9);
        let mut r =
            || rand_distr::Distribution::<f64>::sample(&rand_distr::StandardNormal, &mut rng);
        for (m, k, n) in [
            (1, 1, 1),
            (3, 2, 5),
            (8, 10, 4),
            (13, 7, 7),
            (70, 70, 8),
            (100, 10, 3),
        ] {
            let a: Vec<Vec<f64>> = (0..k).map(|_| (0..m).map(|_| r()).collect()).collect();
            let b: Vec<Vec<f64>> = (0..n).map(|_| (0..k).map(|_| r()).collect()).collect();
            let c0: Vec<f64> = (0..m * n).map(|_| r()).collect();
            let a_cols: Vec<&[f64]> = a.iter().map(|x| x.as_slice()).collect();
            let b_cols: Vec<&[f64]> = b.iter().map(|x| x.as_slice()).collect();
            // A triangular term count, as for w = μ + Lε.
            let terms = |i0: usize, rows: usize| (i0 + rows).min(k);
            for full in [true, false] {
                let mut c = c0.clone();
                if full {
                    accumulate_product(&mut c, &a_cols, &b_cols, |_, _| k);
                } else {
                    accumulate_product(&mut c, &a_cols, &b_cols, terms);
                }
                for j in 0..n {
                    // Which block row i falls in decides its term count.
                    let mut i0 = 0;
                    while i0 < m {
                        let rows = product_block_rows(m - i0);
                        let used = if full { k } else { terms(i0, rows) };
                        for i in i0..i0 + rows {
                            let mut want = c0[j * m + i];
                            for t in 0..used {
                                want = b[j][t].mul_add(a[t][i], want);
                            }
                            assert_eq!(c[j * m + i], want, "m={m} k={k} n={n} ({i}, {j})");
                        }
                        i0 += rows;
                    }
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
