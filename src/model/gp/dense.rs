//! Dense kernels for the GP: a blocked Cholesky factorisation, the inverse of
//! a lower-triangular factor and the lower triangle of (L Lᵀ)⁻¹, all built on
//! `matrixmultiply`'s dgemm (nalgebra's own backend for large products).
//!
//! Why hand-written: nalgebra's own Cholesky and triangular solves work a
//! column at a time, and the marginal-likelihood gradient needs K⁻¹ at every
//! step of the optimiser. In blocks of [`NB`] columns almost all the work is
//! matrix products, which run several times faster. dgemm is called on
//! strided parts of the matrices directly (a transposed part is a swap of
//! strides), so no block is copied, and every product skips the triangles
//! that are known to be zero: each of the three steps is n³/6 multiply-adds
//! (LAPACK's potrf, trtri and lauum), where whole-block products of
//! triangular factors would do twice that for the last two. Every block size
//! is a constant and dgemm runs on the calling thread, so the results do not
//! depend on the machine's thread count.

use crate::math::Matrix;

/// The block size: 64 columns of f64 fit a core's L1/L2 caches comfortably.
const NB: usize = 64;

/// A rectangular part of a column-major matrix: its first element's offset
/// and its row and column strides (swapped for a transposed part).
#[derive(Clone, Copy, Debug)]
struct Part {
    offset: usize,
    rows: usize,
    cols: usize,
    row_stride: usize,
    col_stride: usize,
}

impl Part {
    /// Rows `r..r + rows`, columns `c..c + cols` of a matrix with `ld` rows.
    fn of(ld: usize, (r, c): (usize, usize), (rows, cols): (usize, usize)) -> Part {
        Part {
            offset: r + c * ld,
            rows,
            cols,
            row_stride: 1,
            col_stride: ld,
        }
    }

    /// The same elements, transposed.
    fn t(self) -> Part {
        Part {
            rows: self.cols,
            cols: self.rows,
            row_stride: self.col_stride,
            col_stride: self.row_stride,
            ..self
        }
    }

    /// True when every element lies inside a buffer of `len` numbers.
    fn inside(&self, len: usize) -> bool {
        self.rows == 0
            || self.cols == 0
            || self.offset + (self.rows - 1) * self.row_stride + (self.cols - 1) * self.col_stride
                < len
    }
}

/// C ← α A B + β C for parts A of `a`, B of `b` and C of `c` (β = 0: C is
/// only written). Panics when a part is out of its buffer or the shapes do
/// not chain: both are bugs in this file, not something data can cause.
fn gemm(alpha: f64, a: (&[f64], Part), b: (&[f64], Part), beta: f64, c: (&mut [f64], Part)) {
    let ((ad, ap), (bd, bp), (cd, cp)) = (a, b, c);
    assert!(ap.cols == bp.rows && ap.rows == cp.rows && bp.cols == cp.cols);
    assert!(ap.inside(ad.len()) && bp.inside(bd.len()) && cp.inside(cd.len()));
    if cp.rows == 0 || cp.cols == 0 {
        return;
    }
    // SAFETY: every element of the three parts is inside its buffer (checked
    // above), and C's buffer is borrowed mutably, so it overlaps neither A's
    // nor B's.
    unsafe {
        matrixmultiply::dgemm(
            ap.rows,
            ap.cols,
            bp.cols,
            alpha,
            ad.as_ptr().add(ap.offset),
            ap.row_stride as isize,
            ap.col_stride as isize,
            bd.as_ptr().add(bp.offset),
            bp.row_stride as isize,
            bp.col_stride as isize,
            beta,
            cd.as_mut_ptr().add(cp.offset),
            cp.row_stride as isize,
            cp.col_stride as isize,
        );
    }
}

/// Factor the symmetric matrix `a` (only its lower triangle is read) as
/// L Lᵀ in place: on success `a` holds L with zeros above the diagonal.
/// Returns false when a pivot is not positive and finite (the matrix is not
/// numerically positive definite); `a` is then garbage.
///
/// Left-looking by block columns: block column k is first updated by all
/// the columns left of it at once, A[k.., k] −= L[k.., ..k] L[k, ..k]ᵀ (one
/// product whose inner dimension is k, where a right-looking update makes
/// n/NB products of inner dimension NB), then its diagonal block is
/// factored and the part below it solved, A21 ← A21 L11⁻ᵀ.
pub(crate) fn cholesky_in_place(a: &mut Matrix) -> bool {
    let n = a.nrows();
    debug_assert_eq!(n, a.ncols());
    let mut k = 0;
    while k < n {
        let kb = NB.min(n - k);
        if k > 0 {
            // The columns left of k are read, columns k..k + kb written:
            // split the buffer between them.
            let (left, right) = a.as_mut_slice().split_at_mut(k * n);
            gemm(
                -1.0,
                (left, Part::of(n, (k, 0), (n - k, k))),
                (left, Part::of(n, (k, 0), (kb, k)).t()),
                1.0,
                (right, Part::of(n, (k, 0), (n - k, kb))),
            );
        }
        if !cholesky_block(a, k, kb) {
            return false;
        }
        let rest = n - k - kb;
        if rest > 0 {
            // A21 ← A21 L11⁻ᵀ through the small block's explicit inverse:
            // a product instead of a triangular solve with many right sides.
            let l11inv = small_lower_inverse(&a.view((k, k), (kb, kb)).into_owned());
            let a21 = a.view((k + kb, k), (rest, kb)).into_owned();
            gemm(
                1.0,
                (a21.as_slice(), Part::of(rest, (0, 0), (rest, kb))),
                (l11inv.as_slice(), Part::of(kb, (0, 0), (kb, kb)).t()),
                0.0,
                (a.as_mut_slice(), Part::of(n, (k + kb, k), (rest, kb))),
            );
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

/// The inverse of a small lower-triangular matrix by forward substitution,
/// a column of L at a time (contiguous; each x_rc still sums its terms
/// l_rp x_pc in the order p = c, c + 1, …).
fn small_lower_inverse(l: &Matrix) -> Matrix {
    let n = l.nrows();
    let mut x = Matrix::zeros(n, n);
    let mut acc = vec![0.0; n];
    for c in 0..n {
        acc[c..].fill(0.0);
        for p in c..n {
            let xp = if p == c {
                1.0 / l[(c, c)]
            } else {
                -acc[p] / l[(p, p)]
            };
            x[(p, c)] = xp;
            for (a, &lr) in acc[p + 1..]
                .iter_mut()
                .zip(&l.column(p).as_slice()[p + 1..])
            {
                *a += lr * xp;
            }
        }
    }
    x
}

/// L⁻¹ for a lower-triangular L with a positive diagonal (a Cholesky
/// factor), block by block: X_ii = L_ii⁻¹, and below the diagonal
/// X_ic = −L_ii⁻¹ Σ_{c ≤ p < i} L_ip X_pc, where X's blocks above row i in
/// column c are known from the rows before (and X is zero above p = c).
pub(crate) fn lower_inverse(l: &Matrix) -> Matrix {
    let n = l.nrows();
    let mut x = Matrix::zeros(n, n);
    let starts: Vec<usize> = (0..n).step_by(NB).collect();
    let size = |s: usize| NB.min(n - s);
    let dinv: Vec<Matrix> = starts
        .iter()
        .map(|&s| small_lower_inverse(&l.view((s, s), (size(s), size(s))).into_owned()))
        .collect();
    let mut sum = Matrix::zeros(NB, NB);
    for (bi, &i) in starts.iter().enumerate() {
        let ib = size(i);
        x.view_mut((i, i), (ib, ib)).copy_from(&dinv[bi]);
        for &c in starts.iter().take(bi) {
            let cb = size(c);
            // sum = L[i, c..i] X[c..i, c], then X[i, c] = −L_ii⁻¹ sum.
            gemm(
                1.0,
                (l.as_slice(), Part::of(n, (i, c), (ib, i - c))),
                (x.as_slice(), Part::of(n, (c, c), (i - c, cb))),
                0.0,
                (sum.as_mut_slice(), Part::of(NB, (0, 0), (ib, cb))),
            );
            gemm(
                -1.0,
                (dinv[bi].as_slice(), Part::of(ib, (0, 0), (ib, ib))),
                (sum.as_slice(), Part::of(NB, (0, 0), (ib, cb))),
                0.0,
                (x.as_mut_slice(), Part::of(n, (i, c), (ib, cb))),
            );
        }
    }
    x
}

/// The lower triangle (and diagonal) of XᵀX for a lower-triangular X, i.e.
/// K⁻¹ = L⁻ᵀ L⁻¹ from X = L⁻¹. Row block i (rows i..i + ib) is
/// X[i.., i..i + ib]ᵀ X[i.., ..i + ib]: X is zero above its diagonal, so no
/// row above i contributes. Entries above the diagonal blocks are left zero;
/// callers read the lower triangle only.
pub(crate) fn lower_gram_of_lower(x: &Matrix) -> Matrix {
    let n = x.nrows();
    let mut out = Matrix::zeros(n, n);
    let mut i = 0;
    while i < n {
        let ib = NB.min(n - i);
        gemm(
            1.0,
            (x.as_slice(), Part::of(n, (i, i), (n - i, ib)).t()),
            (x.as_slice(), Part::of(n, (i, 0), (n - i, i + ib))),
            0.0,
            (out.as_mut_slice(), Part::of(n, (i, 0), (ib, i + ib))),
        );
        i += ib;
    }
    out
}

/// Copy the strict lower triangle of the square `a` onto its upper one, in
/// square tiles so that the transposed writes stay in cache (a row of a
/// column-major matrix is n numbers apart).
pub(crate) fn mirror_lower(a: &mut Matrix) {
    const TILE: usize = 32;
    let n = a.nrows();
    for jb in (0..n).step_by(TILE) {
        for ib in (jb..n).step_by(TILE) {
            for j in jb..(jb + TILE).min(n) {
                for i in ib.max(j + 1)..(ib + TILE).min(n) {
                    a[(j, i)] = a[(i, j)];
                }
            }
        }
    }
}

/// y ← L⁻¹ y and then L⁻ᵀ, i.e. (L Lᵀ)⁻¹ y, for one right-hand side.
pub(crate) fn cholesky_solve(l: &Matrix, y: &crate::math::Vector) -> crate::math::Vector {
    let mut v = y.clone();
    let n = v.len();
    // Forward by columns of L (contiguous): v_i still subtracts l_ip v_p in
    // the order p = 0, 1, … as a row-by-row substitution does.
    for p in 0..n {
        let vp = v[p] / l[(p, p)];
        v[p] = vp;
        for (vi, &lip) in v.as_mut_slice()[p + 1..]
            .iter_mut()
            .zip(&l.column(p).as_slice()[p + 1..])
        {
            *vi -= lip * vp;
        }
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
    fn mirroring_the_lower_triangle_makes_the_matrix_symmetric() {
        for n in [1, 31, 32, 33, 100] {
            let lower =
                Matrix::from_fn(n, n, |i, j| if i >= j { (i * n + j) as f64 } else { -1.0 });
            let mut a = lower.clone();
            mirror_lower(&mut a);
            for j in 0..n {
                for i in 0..n {
                    assert_eq!(a[(i, j)], lower[(i.max(j), i.min(j))], "n {n} ({i}, {j})");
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
