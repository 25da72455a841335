//! The one-point prediction of a small multi-output GP with its outputs in
//! SIMD lanes: a model rollout asks a stage's GP one point at a time, about a
//! hundred times per rollout and a million times per GPREPS update, and
//! there the basis is small (hockey: 21 strike points, FITC's 30 inducing
//! points for the slide), so the per-output triangular products of
//! [`super::posterior::Posterior::predict_point`] are too short to keep the
//! vector units busy: a 30 × 30 product is seven four-column passes with
//! scalar heads and remainders.
//!
//! Here the p outputs are grouped four at a time, and entry (i, t) of the
//! four outputs' A (and C) are stored next to each other, rows packed (row i
//! holds t = 0..=i): u_i = Σ_{t ≤ i} A_it k*_t is then one four-wide
//! multiply-add per (i, t) for all four outputs at once, whatever nb is,
//! with no remainder. Lanes past the last output hold zeros (σ_f² = 0, so
//! their k* is 0) and are dropped. The mean and k* are the point path's own
//! sums in its order; only the variance's sums are regrouped (by row instead
//! of by column), so it agrees with the batch path to rounding, as the point
//! path does.

use super::kernel::Theta;
use super::posterior::Posterior;
use crate::math::Matrix;

/// Outputs per group: four f64, one AVX2 register.
const WIDTH: usize = 4;

/// The largest basis the lanes are built for: a larger one's triangular
/// products are long enough to vectorise per output, and its packed copy
/// (nb²/2 × 4 numbers per group) would no longer be small.
pub(crate) const MAX_BASIS: usize = 256;

type Lane = [f64; WIDTH];

/// Up to four outputs' posteriors, interleaved.
#[derive(Clone, Debug)]
struct Group {
    /// Real outputs in the group (the rest are zero padding).
    outputs: usize,
    /// 1/ℓ_t per input dimension, exp(−log ℓ_t) as the point path computes it.
    inv_ell: Vec<Lane>,
    /// σ_f².
    sf2: Lane,
    /// α per basis point.
    alpha: Vec<Lane>,
    /// A, lower triangle, rows packed.
    minus: Vec<Lane>,
    /// C (FITC), lower triangle, rows packed.
    plus: Option<Vec<Lane>>,
}

/// Every output of one GP, grouped four at a time (see the module documentation).
#[derive(Clone, Debug)]
pub(crate) struct Lanes {
    groups: Vec<Group>,
}

/// The lower triangles of `parts` (one per output), rows packed, interleaved.
fn packed(parts: &[&Matrix], nb: usize) -> Vec<Lane> {
    let mut out = Vec::with_capacity(nb * (nb + 1) / 2);
    for i in 0..nb {
        for t in 0..=i {
            let mut lane = [0.0; WIDTH];
            for (l, m) in lane.iter_mut().zip(parts) {
                *l = m[(i, t)];
            }
            out.push(lane);
        }
    }
    out
}

impl Lanes {
    /// The lanes of the outputs `(θ, posterior)` over `nb` basis points, or
    /// `None` when the basis is larger than [`MAX_BASIS`] or empty.
    pub fn new(outputs: &[(&Theta, &Posterior)], nb: usize) -> Option<Lanes> {
        if nb == 0 || nb > MAX_BASIS || outputs.is_empty() {
            return None;
        }
        let d = outputs[0].0.log_ell.len();
        let groups = outputs
            .chunks(WIDTH)
            .map(|chunk| {
                let lane = |f: &dyn Fn(&Theta, &Posterior) -> f64| {
                    let mut l = [0.0; WIDTH];
                    for (x, (th, post)) in l.iter_mut().zip(chunk) {
                        *x = f(th, post);
                    }
                    l
                };
                let inv_ell = (0..d)
                    .map(|t| lane(&|th, _| (-th.log_ell[t]).exp()))
                    .collect();
                let alpha = (0..nb).map(|b| lane(&|_, p| p.alpha[b])).collect();
                let minus: Vec<&Matrix> = chunk.iter().map(|(_, p)| &p.minus).collect();
                let plus: Option<Vec<&Matrix>> =
                    chunk.iter().map(|(_, p)| p.plus.as_ref()).collect();
                Group {
                    outputs: chunk.len(),
                    inv_ell,
                    sf2: lane(&|th, _| th.sf2()),
                    alpha,
                    minus: packed(&minus, nb),
                    plus: plus.map(|c| packed(&c, nb)),
                }
            })
            .collect();
        Some(Lanes { groups })
    }

    /// Mean and latent variance of every output at the standardised point
    /// `q` (`basis`: nb × d, column-major), written to `mean` and `var`
    /// (standardised units, before the prior mean and the output scales).
    pub fn predict(&self, basis: &Matrix, q: &[f64], mean: &mut [f64], var: &mut [f64]) {
        let mut o = 0;
        for g in &self.groups {
            let (m, v) = group_predict(g, basis, q);
            mean[o..o + g.outputs].copy_from_slice(&m[..g.outputs]);
            var[o..o + g.outputs].copy_from_slice(&v[..g.outputs]);
            o += g.outputs;
        }
    }
}

/// One group's mean and variance, with k* in this thread's scratch buffer.
fn group_predict(g: &Group, basis: &Matrix, q: &[f64]) -> (Lane, Lane) {
    SCRATCH.with(|scratch| {
        let mut ks = scratch.borrow_mut();
        ks.clear();
        ks.resize(basis.nrows(), [0.0; WIDTH]);
        group_predict_in(g, basis, q, &mut ks)
    })
}

thread_local! {
    /// k* of the current point (nb entries), kept per thread: this runs a
    /// million times per GPREPS update, and allocating it is not free.
    static SCRATCH: std::cell::RefCell<Vec<Lane>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Σ_i (Σ_{t ≤ i} M_it k_t)², lane by lane, for M packed by rows.
#[inline(always)]
fn sum_of_squares(m: &[Lane], ks: &[Lane]) -> Lane {
    let mut sq = [0.0; WIDTH];
    let mut rest = m;
    for i in 0..ks.len() {
        let (row, tail) = rest.split_at(i + 1);
        rest = tail;
        let mut u = [0.0; WIDTH];
        for (a, k) in row.iter().zip(ks) {
            for l in 0..WIDTH {
                u[l] += a[l] * k[l];
            }
        }
        for l in 0..WIDTH {
            sq[l] += u[l] * u[l];
        }
    }
    sq
}

/// k* (into `ks`, zeroed, nb entries), the mean and the variance. The
/// build targets baseline x86-64 (two f64 per instruction); this is
/// compiled for AVX-512 and AVX2 too and the widest version the CPU has
/// runs (`multiversion`). Every version does the same multiplies and adds
/// in the same order, unfused (Rust does not contract a·b + c), so all give
/// the same bits.
#[multiversion::multiversion(targets("x86_64+avx512f", "x86_64+avx+avx2"))]
fn group_predict_in(g: &Group, basis: &Matrix, q: &[f64], ks: &mut [Lane]) -> (Lane, Lane) {
    for ((t, &qt), it) in q.iter().enumerate().zip(&g.inv_ell) {
        for (s, &b) in ks.iter_mut().zip(basis.column(t).iter()) {
            for l in 0..WIDTH {
                let z = (b - qt) * it[l];
                s[l] += z * z;
            }
        }
    }
    let mut mean = [0.0; WIDTH];
    for (k, a) in ks.iter_mut().zip(&g.alpha) {
        for l in 0..WIDTH {
            k[l] = g.sf2[l] * (-0.5 * k[l]).exp();
            mean[l] += k[l] * a[l];
        }
    }
    let minus = sum_of_squares(&g.minus, ks);
    let plus = g.plus.as_ref().map(|c| sum_of_squares(c, ks));
    let mut var = [0.0; WIDTH];
    for l in 0..WIDTH {
        let v = g.sf2[l] - minus[l] + plus.map_or(0.0, |p| p[l]);
        // The difference of two sums of squares can round below zero at a
        // training point of a nearly noise-free GP.
        var[l] = v.max(0.0);
    }
    (mean, var)
}
