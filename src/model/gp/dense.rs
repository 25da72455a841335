//! Dense kernels for the GP: a blocked Cholesky factorisation, the inverse of
//! a lower-triangular factor and the lower triangle of (L Lᵀ)⁻¹, all built on
//! nalgebra's `gemm` (which hands large products to `matrixmultiply`).
//!
//! Why hand-written: nalgebra's own Cholesky and triangular solves work a
//! column at a time, and the marginal-likelihood gradient needs K⁻¹ at every
//! step of the optimiser. In blocks of [`NB`] columns almost all the work is
//! matrix products, which run several times faster. Every block size is a
//! constant, so the results do not depend on the machine's thread count.

use crate::math::Matrix;

/// The block size: 64 columns of f64 fit a core's L1/L2 caches comfortably.
const NB: usize = 64;

/// Factor the symmetric matrix `a` (only its lower triangle is read) as
/// L Lᵀ in place: on success `a` holds L with zeros above the diagonal.
/// Returns false when a pivot is not positive and finite (the matrix is not
/// numerically positive definite); `a` is then garbage.
pub(crate) fn cholesky_in_place(a: &mut Matrix) -> bool {
    let n = a.nrows();
    debug_assert_eq!(n, a.ncols());
    let mut k = 0;
    while k < n {
        let kb = NB.min(n - k);
        if !cholesky_block(a, k, kb) {
            return false;
        }
        let rest = n - k - kb;
        if rest > 0 {
            // A21 ← A21 L11⁻ᵀ through the small block's explicit inverse:
            // a product instead of a triangular solve with many right sides.
            let l11inv = small_lower_inverse(&a.view((k, k), (kb, kb)).into_owned());
            let a21 = a.view((k + kb, k), (rest, kb)).into_owned();
            let mut x = Matrix::zeros(rest, kb);
            x.gemm(1.0, &a21, &l11inv.transpose(), 0.0);
            a.view_mut((k + kb, k), (rest, kb)).copy_from(&x);
            // The trailing update A22 ← A22 − X Xᵀ, lower block columns only.
            let mut j = 0;
            while j < rest {
                let jb = NB.min(rest - j);
                let xt = x.rows(j, jb).transpose();
                let xs = x.rows(j, rest - j);
                a.view_mut((k + kb + j, k + kb + j), (rest - j, jb))
                    .gemm(-1.0, &xs, &xt, 1.0);
                j += jb;
            }
        }
        k += kb;
    }
    for j in 1..n {
        for i in 0..j {
            a[(i, j)] = 0.0;
        }
    }
    true
}

/// The unblocked Cholesky of the diagonal block at (k, k) of size kb.
fn cholesky_block(a: &mut Matrix, k: usize, kb: usize) -> bool {
    for j in k..k + kb {
        let mut d = a[(j, j)];
        for p in k..j {
            d -= a[(j, p)] * a[(j, p)];
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        a[(j, j)] = d;
        for i in j + 1..k + kb {
            let mut s = a[(i, j)];
            for p in k..j {
                s -= a[(i, p)] * a[(j, p)];
            }
            a[(i, j)] = s / d;
        }
    }
    true
}

/// The inverse of a small lower-triangular matrix by forward substitution.
fn small_lower_inverse(l: &Matrix) -> Matrix {
    let n = l.nrows();
    let mut x = Matrix::zeros(n, n);
    for c in 0..n {
        x[(c, c)] = 1.0 / l[(c, c)];
        for r in c + 1..n {
            let mut s = 0.0;
            for p in c..r {
                s += l[(r, p)] * x[(p, c)];
            }
            x[(r, c)] = -s / l[(r, r)];
        }
    }
    x
}

/// L⁻¹ for a lower-triangular L with a positive diagonal (a Cholesky
/// factor), by block rows: X_i = L_ii⁻¹ (I − Σ_{j<i} L_ij X_j).
pub(crate) fn lower_inverse(l: &Matrix) -> Matrix {
    let n = l.nrows();
    let mut x = Matrix::zeros(n, n);
    let mut i = 0;
    while i < n {
        let ib = NB.min(n - i);
        let dinv = small_lower_inverse(&l.view((i, i), (ib, ib)).into_owned());
        if i > 0 {
            let mut r = Matrix::zeros(ib, i);
            r.gemm(1.0, &l.view((i, 0), (ib, i)), &x.view((0, 0), (i, i)), 0.0);
            let mut xi = Matrix::zeros(ib, i);
            xi.gemm(-1.0, &dinv, &r, 0.0);
            x.view_mut((i, 0), (ib, i)).copy_from(&xi);
        }
        x.view_mut((i, i), (ib, ib)).copy_from(&dinv);
        i += ib;
    }
    x
}

/// The lower triangle (and diagonal) of XᵀX for a lower-triangular X, i.e.
/// K⁻¹ = L⁻ᵀ L⁻¹ from X = L⁻¹. Entries above the diagonal are left zero
/// where a block does not reach them; callers read the lower triangle only.
pub(crate) fn lower_gram_of_lower(x: &Matrix) -> Matrix {
    let n = x.nrows();
    let xt = x.transpose();
    let mut out = Matrix::zeros(n, n);
    let mut j = 0;
    while j < n {
        let jb = NB.min(n - j);
        // (XᵀX)[j.., j..j+jb] = X[j.., j..]ᵀ X[j.., j..j+jb]: rows above j
        // of X's columns ≥ j are zero.
        out.view_mut((j, j), (n - j, jb)).gemm(
            1.0,
            &xt.view((j, j), (n - j, n - j)),
            &x.view((j, j), (n - j, jb)),
            0.0,
        );
        j += jb;
    }
    out
}

/// y ← L⁻¹ y and then L⁻ᵀ, i.e. (L Lᵀ)⁻¹ y, for one right-hand side.
pub(crate) fn cholesky_solve(l: &Matrix, y: &crate::math::Vector) -> crate::math::Vector {
    let mut v = y.clone();
    let n = v.len();
    for i in 0..n {
        let mut s = v[i];
        for p in 0..i {
            s -= l[(i, p)] * v[p];
        }
        v[i] = s / l[(i, i)];
    }
    for i in (0..n).rev() {
        let mut s = v[i];
        for p in i + 1..n {
            s -= l[(p, i)] * v[p];
        }
        v[i] = s / l[(i, i)];
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spd(n: usize) -> Matrix {
        let a = Matrix::from_fn(n, n, |i, j| ((i * 7 + j * 13) % 11) as f64 / 11.0 - 0.4);
        &a * a.transpose() + Matrix::identity(n, n) * 0.5
    }

    #[test]
    fn blocked_cholesky_matches_nalgebra() {
        for n in [1, 5, 64, 65, 150] {
            let a = spd(n);
            let mut l = a.clone();
            assert!(cholesky_in_place(&mut l));
            let reference = a.clone().cholesky().unwrap().l();
            assert!((&l - &reference).amax() < 1e-10 * a.amax(), "n = {n}");
            let inv = lower_inverse(&l);
            assert!((&inv * &l - Matrix::identity(n, n)).amax() < 1e-9);
            let g = lower_gram_of_lower(&inv);
            let full = a.clone().try_inverse().unwrap();
            for j in 0..n {
                for i in j..n {
                    assert!((g[(i, j)] - full[(i, j)]).abs() < 1e-8 * full.amax());
                }
            }
        }
    }

    #[test]
    fn an_indefinite_matrix_is_refused() {
        let mut a = Matrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        assert!(!cholesky_in_place(&mut a));
        let mut nan = Matrix::from_row_slice(1, 1, &[f64::NAN]);
        assert!(!cholesky_in_place(&mut nan));
    }
}
