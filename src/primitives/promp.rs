//! Probabilistic movement primitives (Paraschos et al. 2013): the type and its
//! queries. A ProMP is a Gaussian over the weights w = [w_1; …; w_n] of all n
//! degrees of freedom together (so the coupling between joints is kept); the
//! observation at time t is y_t = Ψ_tᵀ w with Ψ_t stacking ψ(z_t) (positions)
//! and ψ̇(z_t) = ψ'(z_t)·ż (velocities, ż = 1/T) block-diagonally over DOFs.
//!
//! Marginals: p(y_t) = N(Ψ_tᵀ μ_w, Ψ_tᵀ Σ_w Ψ_t) for the movement itself; the
//! observation noise Σ_y (estimated when fitting) is added only where data are
//! scored (`log_likelihood`). Fitting lives in `promp_fit.rs`, the operators
//! (conditioning, products, blending) in `promp_ops.rs`.
//!
//! Ψ_t is never formed: each observed quantity is a row (DOF d, coefficients
//! over d's block of B weights), so Σ_w Ψ_t costs n·B per row instead of n².
//!
//! Queries over a time grid need the basis matrix Φ of that grid. Evaluating
//! it (K·B exponentials) costs more than the products that use it, and an
//! experiment asks for the same grid again and again (a via-point loop, a
//! plot, the samples of every iteration), so the Φ and Φ̇ of the last few
//! grids are kept in a [`GridCache`] that ProMPs derived from one another (by
//! conditioning or co-activation: same bases, same duration) share.

use super::basis::BasisSet;
use super::trajdist::TrajDist;
use super::trajectory::Trajectory;
use crate::error::{Error, Result};
use crate::math::gaussian::Gaussian;
use crate::math::{Matrix, Vector};
use crate::rng::Rng;
use serde::{Deserialize, Serialize};
use std::sync::{Arc, Mutex};

/// A probabilistic movement primitive over `dof` degrees of freedom.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProMp {
    basis: BasisSet,
    dof: usize,
    duration: f64,
    weights: Gaussian,
    noise: Vector,
    #[serde(skip)]
    grid: GridCache,
}

/// The basis matrices of the last [`CACHED_GRIDS`] time grids a ProMP was
/// queried on, most recently used first, shared (through an `Arc`) by ProMPs
/// with the same bases and duration. It never changes a result, only whether
/// Φ is recomputed, so it takes no part in equality or serialisation.
#[derive(Clone, Default)]
pub(crate) struct GridCache(Arc<Mutex<Vec<Arc<Design>>>>);

/// How many grids a [`GridCache`] keeps. An experiment usually alternates
/// between a few (a plot's grid, the samples' grid, a controller's steps), and
/// one entry would make each of them evict the other.
pub(crate) const CACHED_GRIDS: usize = 4;

impl PartialEq for GridCache {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for GridCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("GridCache")
    }
}

/// How many draws [`ProMp::sample`] makes from one random stream; batches run
/// in parallel.
pub const SAMPLE_BATCH: usize = 8;

/// Basis matrices over a time grid (rows = times).
pub(crate) struct Design {
    /// The grid's times.
    times: Vec<f64>,
    /// Φ: ψ(z_k) in row k.
    pub(crate) phi: Matrix,
    /// Φ̇: ψ'(z_k) ż in row k, when asked for.
    pub(crate) dphi: Option<Matrix>,
    /// The products Φ_i∘Φ_j (i ≥ j) of basis columns over the grid, made on
    /// the first `std_traj` (see [`grid_stds`]).
    pair_products: std::sync::OnceLock<PairProducts>,
}

/// Φ_i∘Φ_j for every pair i ≥ j, each a column of K values.
struct PairProducts {
    pairs: Vec<(usize, usize)>,
    values: Vec<f64>,
}

impl PairProducts {
    fn of(phi: &Matrix) -> Self {
        let (k, b) = phi.shape();
        let phi = phi.as_slice();
        let pairs: Vec<(usize, usize)> = (0..b).flat_map(|j| (j..b).map(move |i| (i, j))).collect();
        let mut values = vec![0.0; pairs.len() * k];
        for (p, &(i, j)) in values.chunks_exact_mut(k).zip(&pairs) {
            let (ci, cj) = (&phi[i * k..(i + 1) * k], &phi[j * k..(j + 1) * k]);
            for ((x, a), c) in p.iter_mut().zip(ci).zip(cj) {
                *x = a * c;
            }
        }
        PairProducts { pairs, values }
    }
}

/// Which derivative of a DOF an observation row reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Deriv {
    /// The position q_d.
    Pos,
    /// The velocity q̇_d.
    Vel,
}

/// One observed quantity: coefficients over the weight block of DOF `dof`.
#[derive(Clone, Debug)]
pub(crate) struct ObsRow {
    pub(crate) dof: usize,
    pub(crate) coef: Vector,
}

impl ProMp {
    /// A ProMP from its parts. `weights` has dimension `dof · basis.len()`,
    /// ordered DOF by DOF; `noise` holds the observation noise variance of each
    /// DOF's position.
    pub fn new(
        basis: BasisSet,
        dof: usize,
        duration: f64,
        weights: Gaussian,
        noise: Vector,
    ) -> Result<Self> {
        if dof == 0 {
            return Err(Error::invalid(
                "a ProMP needs at least one degree of freedom",
            ));
        }
        if weights.dim() != dof * basis.len() {
            return Err(Error::invalid(format!(
                "a ProMP with {dof} DOFs and {} bases needs {} weights, got {}",
                basis.len(),
                dof * basis.len(),
                weights.dim()
            )));
        }
        if !(duration.is_finite() && duration > 0.0) {
            return Err(Error::invalid(format!(
                "a ProMP's duration must be positive, got {duration}"
            )));
        }
        if noise.len() != dof || noise.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(Error::invalid(format!(
                "a ProMP needs {dof} non-negative noise variances, got {:?}",
                noise.as_slice()
            )));
        }
        Ok(ProMp {
            basis,
            dof,
            duration,
            weights,
            noise,
            grid: GridCache::default(),
        })
    }

    /// Check what [`ProMp::new`] checks (and the basis its constructors
    /// check), on a value read from a file.
    pub fn validate(&self) -> Result<()> {
        self.basis.validate()?;
        Self::new(
            self.basis.clone(),
            self.dof,
            self.duration,
            self.weights.clone(),
            self.noise.clone(),
        )
        .map(|_| ())
    }

    /// Number of degrees of freedom.
    pub fn dof(&self) -> usize {
        self.dof
    }

    /// The basis functions (shared by every DOF).
    pub fn basis(&self) -> &BasisSet {
        &self.basis
    }

    /// The movement's duration T (the mean duration of the demonstrations).
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// The weight Gaussian N(μ_w, Σ_w).
    pub fn weights(&self) -> &Gaussian {
        &self.weights
    }

    /// The observation noise variance of each DOF's position (diagonal of Σ_y).
    pub fn noise(&self) -> &Vector {
        &self.noise
    }

    /// A copy with its own, empty basis-matrix cache. Copies made by `clone`
    /// share the cache, which holds a few grids (`CACHED_GRIDS`); threads
    /// that query many different grids through copies of one ProMP should
    /// detach them so that they do not keep evicting each other's entries.
    pub fn detached(&self) -> ProMp {
        ProMp {
            grid: GridCache::default(),
            ..self.clone()
        }
    }

    /// The same ProMP with other weights (same basis, DOFs, duration, noise).
    pub(crate) fn with_weights(&self, weights: Gaussian, noise: Vector) -> Result<Self> {
        let mut p = ProMp::new(self.basis.clone(), self.dof, self.duration, weights, noise)?;
        p.grid = self.grid.clone();
        Ok(p)
    }

    /// The phase z = t/T, or an error when t lies outside [0, T].
    pub fn phase(&self, t: f64) -> Result<f64> {
        let slack = 1e-9 * self.duration;
        if !t.is_finite() || t < -slack || t > self.duration + slack {
            return Err(Error::invalid(format!(
                "t must lie within the movement [0, {}], got {t}",
                self.duration
            )));
        }
        Ok((t / self.duration).clamp(0.0, 1.0))
    }

    /// The observation rows for the given (DOF, derivative) pairs at time t.
    pub(crate) fn rows(&self, t: f64, items: &[(usize, Deriv)]) -> Result<Vec<ObsRow>> {
        let z = self.phase(t)?;
        let (psi, dpsi) = self.basis.eval_with_derivative(z);
        let zdot = 1.0 / self.duration;
        items
            .iter()
            .map(|&(d, k)| {
                if d >= self.dof {
                    return Err(Error::invalid(format!(
                        "DOF index {d} is out of range for a ProMP with {} DOFs",
                        self.dof
                    )));
                }
                Ok(ObsRow {
                    dof: d,
                    coef: match k {
                        Deriv::Pos => psi.clone(),
                        Deriv::Vel => &dpsi * zdot,
                    },
                })
            })
            .collect()
    }

    /// The state rows [q_1..q_n, q̇_1..q̇_n] at time t.
    pub(crate) fn state_rows(&self, t: f64) -> Result<Vec<ObsRow>> {
        let items: Vec<(usize, Deriv)> = (0..self.dof)
            .map(|d| (d, Deriv::Pos))
            .chain((0..self.dof).map(|d| (d, Deriv::Vel)))
            .collect();
        self.rows(t, &items)
    }

    /// Σ_w Hᵀ (n × m) for the observation operator H of `rows`: each row of H
    /// has B non-zeros (its DOF's block), so column r is Σ_w[:, block_r] · coef_r,
    /// a product with B contiguous columns of the column-major Σ_w.
    fn sigma_ht(&self, rows: &[ObsRow]) -> Matrix {
        let b = self.basis.len();
        let cov = self.weights.cov();
        let mut sh = Matrix::zeros(cov.nrows(), rows.len());
        for (r, row) in rows.iter().enumerate() {
            sh.column_mut(r)
                .gemv(1.0, &cov.columns(row.dof * b, b), &row.coef, 0.0);
        }
        sh
    }

    /// H μ_w and H Σ_w Hᵀ from Σ_w Hᵀ.
    fn finish(&self, rows: &[ObsRow], sh: &Matrix) -> (Vector, Matrix) {
        let b = self.basis.len();
        let mu = self.weights.mean();
        let m = rows.len();
        let hmu = Vector::from_fn(m, |r, _| rows[r].coef.dot(&mu.rows(rows[r].dof * b, b)));
        let mut hsh = Matrix::from_fn(m, m, |r, s| {
            rows[r].coef.dot(&sh.view((rows[r].dof * b, s), (b, 1)))
        });
        crate::math::linalg::symmetrize_in_place(&mut hsh);
        (hmu, hsh)
    }

    /// H μ_w, Σ_w Hᵀ and H Σ_w Hᵀ for the observation operator H given by `rows`.
    pub(crate) fn project(&self, rows: &[ObsRow]) -> (Vector, Matrix, Matrix) {
        let sh = self.sigma_ht(rows);
        let (hmu, hsh) = self.finish(rows, &sh);
        (hmu, sh, hsh)
    }

    /// Mean and covariance of H w for the rows.
    fn marginal(&self, rows: &[ObsRow]) -> (Vector, Matrix) {
        self.finish(rows, &self.sigma_ht(rows))
    }

    /// Mean positions at time t.
    pub fn mean(&self, t: f64) -> Result<Vector> {
        self.marginal_means(t, Deriv::Pos)
    }

    /// Mean velocities at time t.
    pub fn mean_vel(&self, t: f64) -> Result<Vector> {
        self.marginal_means(t, Deriv::Vel)
    }

    fn marginal_means(&self, t: f64, k: Deriv) -> Result<Vector> {
        let items: Vec<_> = (0..self.dof).map(|d| (d, k)).collect();
        let rows = self.rows(t, &items)?;
        let b = self.basis.len();
        let mu = self.weights.mean();
        Ok(Vector::from_fn(self.dof, |d, _| {
            rows[d].coef.dot(&mu.rows(d * b, b))
        }))
    }

    /// Covariance of the positions at time t (dof × dof).
    pub fn cov(&self, t: f64) -> Result<Matrix> {
        let items: Vec<_> = (0..self.dof).map(|d| (d, Deriv::Pos)).collect();
        Ok(self.marginal(&self.rows(t, &items)?).1)
    }

    /// Standard deviation of each position at time t.
    pub fn std(&self, t: f64) -> Result<Vector> {
        self.marginal_stds(t, Deriv::Pos)
    }

    /// Standard deviation of each velocity at time t.
    pub fn std_vel(&self, t: f64) -> Result<Vector> {
        self.marginal_stds(t, Deriv::Vel)
    }

    fn marginal_stds(&self, t: f64, k: Deriv) -> Result<Vector> {
        let items: Vec<_> = (0..self.dof).map(|d| (d, k)).collect();
        let rows = self.rows(t, &items)?;
        let b = self.basis.len();
        let cov = self.weights.cov();
        Ok(Vector::from_fn(self.dof, |d, _| {
            let block = cov.view((d * b, d * b), (b, b));
            rows[d].coef.dot(&(block * &rows[d].coef)).max(0.0).sqrt()
        }))
    }

    /// Mean and covariance of the full state [q; q̇] (2·dof) at time t.
    pub fn state(&self, t: f64) -> Result<(Vector, Matrix)> {
        Ok(self.marginal(&self.state_rows(t)?))
    }

    /// Joint mean and covariance of the states at t0 and t1 (4·dof): the
    /// cross-covariance C = Ψ_{t0}ᵀ Σ_w Ψ_{t1} that the controller needs.
    pub fn state_pair(&self, t0: f64, t1: f64) -> Result<(Vector, Matrix)> {
        let mut rows = self.state_rows(t0)?;
        rows.extend(self.state_rows(t1)?);
        Ok(self.marginal(&rows))
    }

    /// Mean positions at each time (rows = times, columns = DOFs): one product
    /// Φ M with M = [μ_1 … μ_n] (B × n), which is μ_w's storage read as a matrix.
    pub fn mean_traj(&self, times: &[f64]) -> Result<Matrix> {
        let grid = self.design(times, false)?;
        let b = self.basis.len();
        let mu = self.weights.mean();
        let m = nalgebra::DMatrixView::from_slice(mu.as_slice(), b, self.dof);
        Ok(&grid.phi * m)
    }

    /// Position standard deviations at each time (rows = times, columns =
    /// DOFs): sqrt(φ_kᵀ Σ_dd φ_k) (see [`grid_stds`]).
    pub fn std_traj(&self, times: &[f64]) -> Result<Matrix> {
        let k = times.len();
        if k == 0 {
            return Ok(Matrix::zeros(0, self.dof));
        }
        let grid = self.design(times, false)?;
        let products = grid
            .pair_products
            .get_or_init(|| PairProducts::of(&grid.phi));
        let mut out = Matrix::zeros(k, self.dof);
        grid_stds(
            products,
            k,
            self.basis.len(),
            self.weights.cov(),
            out.as_mut_slice(),
        );
        Ok(out)
    }

    /// `n + 1` evenly spaced times over [0, T].
    pub fn default_times(&self, n: usize) -> Vec<f64> {
        let n = n.max(1);
        (0..=n)
            .map(|k| self.duration * k as f64 / n as f64)
            .collect()
    }

    /// The basis matrices Φ (K×B) and, when `with_vel`, Φ̇ = Ψ'(z) ż (K×B)
    /// at the given times: from the grid cache when the times are the cached
    /// ones (compared exactly), else computed and cached.
    pub(crate) fn design(&self, times: &[f64], with_vel: bool) -> Result<Arc<Design>> {
        let mut grids = self.grid.0.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(i) = grids.iter().position(|d| d.times == times) {
            let d = grids.remove(i);
            if d.dphi.is_some() || !with_vel {
                grids.insert(0, d.clone());
                return Ok(d);
            }
        }
        let d = Arc::new(self.compute_design(times, with_vel)?);
        grids.insert(0, d.clone());
        grids.truncate(CACHED_GRIDS);
        Ok(d)
    }

    /// Φ (and Φ̇) computed afresh. The bases of one time step are written
    /// contiguously (into Φᵀ) and transposed once.
    fn compute_design(&self, times: &[f64], with_vel: bool) -> Result<Design> {
        let b = self.basis.len();
        let k = times.len();
        let mut phit = Matrix::zeros(b, k);
        let mut dphit = Matrix::zeros(if with_vel { b } else { 0 }, k);
        let zdot = 1.0 / self.duration;
        let spacing = self.basis.uniform_spacing();
        for (j, &t) in times.iter().enumerate() {
            let z = self.phase(t)?;
            let psi = &mut phit.as_mut_slice()[j * b..(j + 1) * b];
            if with_vel {
                let dpsi = &mut dphit.as_mut_slice()[j * b..(j + 1) * b];
                self.basis.eval_into_spaced(z, psi, Some(dpsi), spacing);
                dpsi.iter_mut().for_each(|x| *x *= zdot);
            } else {
                self.basis.eval_into_spaced(z, psi, None, spacing);
            }
        }
        Ok(Design {
            times: times.to_vec(),
            phi: phit.transpose(),
            dphi: with_vel.then(|| dphit.transpose()),
            pair_products: std::sync::OnceLock::new(),
        })
    }

    /// `n` movements drawn from the ProMP (w ~ N(μ_w, Σ_w), y = Ψᵀ w), with
    /// their velocities, at the given times.
    ///
    /// Draws are made in batches of [`SAMPLE_BATCH`], each from its own
    /// ChaCha stream derived from one number drawn from `rng`, so batches run
    /// in parallel (rayon). Every draw goes through the same arithmetic
    /// (w = μ_w + L ε by row blocks of the triangular factor, then Φ w_d per
    /// DOF, see [`weights_from_normals`] and [`project_weights`]), so the
    /// result depends neither on the thread count nor on n: the first n draws
    /// are the same whatever n is.
    pub fn sample(&self, n: usize, times: &[f64], rng: &mut Rng) -> Result<Vec<Trajectory>> {
        self.sample_each(n, times, rng, true, |t| t)
    }

    /// `n` movements drawn as by [`ProMp::sample`] (the same draws for the same
    /// generator), positions only: the trajectories' velocities are then
    /// finite differences. This is half the work, for plots and statistics of
    /// many draws.
    pub fn sample_positions(
        &self,
        n: usize,
        times: &[f64],
        rng: &mut Rng,
    ) -> Result<Vec<Trajectory>> {
        self.sample_each(n, times, rng, false, |t| t)
    }

    /// The draws of [`ProMp::sample`] (`with_vel`) or
    /// [`ProMp::sample_positions`], each passed through `wrap` on the worker
    /// thread that made it. The script layer wraps each trajectory as a Rhai
    /// value there, so that boxing 100 draws is not left to one thread after
    /// the parallel part.
    pub(crate) fn sample_each<T: Send>(
        &self,
        n: usize,
        times: &[f64],
        rng: &mut Rng,
        with_vel: bool,
        wrap: impl Fn(Trajectory) -> T + Sync,
    ) -> Result<Vec<T>> {
        use rand::RngCore;
        use rayon::prelude::*;
        if times.is_empty() {
            return Err(Error::invalid("sampling needs at least one time"));
        }
        // `partial_cmp` is not Greater also for NaN.
        if let Some(i) = times
            .windows(2)
            .position(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
        {
            return Err(Error::invalid(format!(
                "sampling times must increase (a trajectory's do): t[{}] = {} after t[{i}] = {}",
                i + 1,
                times[i + 1],
                times[i]
            )));
        }
        if let Some(t) = times.iter().find(|t| !t.is_finite()) {
            return Err(Error::invalid(format!(
                "sampling times must be finite, got {t}"
            )));
        }
        // Each draw keeps its times, positions and (with_vel) velocities.
        let per_draw = times.len() * (1 + self.dof * (1 + with_vel as usize));
        crate::memory::check(&format!("sample({n})"), &[n, per_draw], 8)?;
        let grid = self.design(times, with_vel)?;
        let dphi = match (&grid.dphi, with_vel) {
            (Some(d), true) => Some(d),
            (None, true) => {
                return Err(Error::numerical(
                    "internal: a velocity design was asked for but not built",
                ))
            }
            _ => None,
        };
        let l = self.weights.factor()?;
        let mean = self.weights.mean().as_slice();
        let dof = self.dof;
        let nw = mean.len();
        let phi = PackedBasis::new(&grid.phi);
        let dphi = dphi.map(PackedBasis::new);
        let base = rng.next_u64();
        let shared_times: std::sync::Arc<[f64]> = times.into();
        let batches: Vec<Vec<T>> = (0..n.div_ceil(SAMPLE_BATCH))
            .into_par_iter()
            .map(|batch| {
                let m = SAMPLE_BATCH.min(n - batch * SAMPLE_BATCH);
                let mut stream = crate::rng::stream(base, 0, batch as u64);
                let eps: Vec<f64> = (0..nw * m)
                    .map(|_| {
                        rand_distr::Distribution::<f64>::sample(
                            &rand_distr::StandardNormal,
                            &mut stream,
                        )
                    })
                    .collect();
                let w = weights_from_normals(mean, l, &eps);
                Ok(w.chunks_exact(nw)
                    .map(|wi| {
                        let pos = project_weights(&phi, wi, dof);
                        let vel = dphi.as_ref().map(|d| project_weights(d, wi, dof));
                        wrap(Trajectory::trusted(shared_times.clone(), pos, vel))
                    })
                    .collect())
            })
            .collect::<Result<_>>()?;
        Ok(batches.into_iter().flatten().collect())
    }

    /// The state distribution on a time grid with the exact transitions between
    /// consecutive steps (for the feedback controller and plotting).
    pub fn trajdist(&self, times: &[f64]) -> Result<TrajDist> {
        if times.len() < 2 {
            return Err(Error::invalid(
                "a trajectory distribution needs at least two times",
            ));
        }
        let n = 2 * self.dof;
        let mut means = Vec::with_capacity(times.len());
        let mut covs = Vec::with_capacity(times.len());
        let mut trans = Vec::with_capacity(times.len() - 1);
        for k in 0..times.len() {
            if k + 1 < times.len() {
                let (m, c) = self.state_pair(times[k], times[k + 1])?;
                let sa = c.view((0, 0), (n, n)).into_owned();
                let cross = c.view((0, n), (n, n)).into_owned();
                trans.push(super::trajdist::regression(&sa, &cross)?);
                means.push(m.rows(0, n).into_owned());
                covs.push(sa);
            } else {
                let (m, c) = self.state(times[k])?;
                means.push(m);
                covs.push(c);
            }
        }
        let process = super::trajdist::Process {
            means: means.clone(),
            covs: covs.clone(),
            transitions: trans,
        };
        TrajDist::new(self.dof, times.to_vec(), means, covs, Some(process))
    }
}

/// The position standard deviations sqrt(φ_kᵀ Σ_dd φ_k) of every time k and
/// DOF d, written into `out` (K × DOFs, column-major) from the grid's basis
/// products and the diagonal blocks Σ_dd of Σ_w (`cov`).
///
/// With the columns Φ_i of Φ (one basis over all times) and Σ_dd symmetric,
/// var_d = Σ_i Σ_dd,ii Φ_i∘Φ_i + 2 Σ_{i<j} Σ_dd,ij Φ_i∘Φ_j: the B(B+1)/2
/// products Φ_i∘Φ_j are formed once per grid (and kept with it), and each
/// DOF is then a sum of scaled copies of them, contiguous over the times. This halves the work
/// of (Φ Σ_dd) ∘ Φ and vectorises, where a general matrix product with the
/// small inner dimension B does not.
#[multiversion::multiversion(targets("x86_64+avx+avx2+fma"))]
fn grid_stds(products: &PairProducts, k: usize, b: usize, cov: &Matrix, out: &mut [f64]) {
    /// Times per tile: the tile's products (B(B+1)/2 × 32 values, 14 KB for
    /// 10 bases) stay in the L1 cache while every DOF uses them, where whole
    /// columns (44 KB for 100 times) would stream from L2 once per DOF.
    const TILE: usize = 32;
    let product_cols: Vec<&[f64]> = products.values.chunks_exact(k.max(1)).collect();
    let n_pairs = products.pairs.len();
    let dof = out.len() / k.max(1);
    // The coefficients of every DOF's sum, DOF after DOF.
    let mut coef = Vec::with_capacity(dof * n_pairs);
    for d in 0..dof {
        coef.extend(
            products
                .pairs
                .iter()
                .map(|&(i, j)| cov[(d * b + i, d * b + j)] * if i == j { 1.0 } else { 2.0 }),
        );
    }
    out.iter_mut().for_each(|v| *v = 0.0);
    for t0 in (0..k).step_by(TILE) {
        let len = TILE.min(k - t0);
        for (var, coef) in out
            .chunks_exact_mut(k)
            .zip(coef.chunks_exact(n_pairs.max(1)))
        {
            let var = &mut var[t0..t0 + len];
            crate::math::linalg::accumulate_weighted(var, coef, &product_cols, t0);
            // Standard deviations (round-off may leave a variance at −0).
            for v in var.iter_mut() {
                *v = v.max(0.0).sqrt();
            }
        }
    }
}

/// w_i = μ + L ε_i for every draw i (ε: n_w × m, column-major; the result
/// the same shape), as one blocked product (see
/// [`crate::math::linalg::accumulate_product`]). L is lower triangular, so a
/// block of rows [i0, i0 + R) needs only the terms r < i0 + R: about 55 % of a
/// dense product for 70 weights. Terms are added in the order of r.
#[multiversion::multiversion(targets("x86_64+avx+avx2+fma"))]
fn weights_from_normals(mean: &[f64], l: &Matrix, eps: &[f64]) -> Vec<f64> {
    let n = mean.len();
    let l_cols = matrix_columns(l);
    let eps_cols: Vec<&[f64]> = eps.chunks_exact(n.max(1)).collect();
    let mut w: Vec<f64> = Vec::with_capacity(eps.len());
    for _ in 0..eps_cols.len() {
        w.extend_from_slice(mean);
    }
    crate::math::linalg::accumulate_product(&mut w, &l_cols, &eps_cols, |i0, rows| {
        (i0 + rows).min(n)
    });
    w
}

/// The widest block of times in [`PackedBasis`]: 16 times of two DOFs are 8
/// AVX registers of partial sums, enough independent multiply-add chains
/// (24 measured no faster).
const WIDE: usize = 16;

/// Φ (or Φ̇) packed for [`project_weights`]: the K times cut into blocks
/// of [`WIDE`], then of 4, then of 1 (as many of each as fit, in this order),
/// and each block's B basis columns stored one after another, so that the
/// kernel reads one contiguous stream of fixed-size pieces instead of B
/// slices with a bounds check each. Built once per `sample` call (K·B values).
struct PackedBasis {
    /// Times K.
    k: usize,
    /// Bases B.
    b: usize,
    /// Blocks of WIDE times, then of 4 (the rest are single times).
    n_wide: usize,
    n4: usize,
    /// Block after block, basis after basis within a block.
    data: Vec<f64>,
}

impl PackedBasis {
    fn new(phi: &Matrix) -> Self {
        let (k, b) = phi.shape();
        let (n_wide, n4) = (k / WIDE, k % WIDE / 4);
        let cols = matrix_columns(phi);
        let mut data = Vec::with_capacity(k * b);
        let mut t = 0;
        for len in std::iter::repeat_n(WIDE, n_wide)
            .chain(std::iter::repeat_n(4, n4))
            .chain(std::iter::repeat_n(1, k % 4))
        {
            for col in &cols {
                data.extend_from_slice(&col[t..t + len]);
            }
            t += len;
        }
        Self {
            k,
            b,
            n_wide,
            n4,
            data,
        }
    }

    /// The blocks of L times (L one of WIDE, 4, 1), each with its first time
    /// and its B × L values.
    fn blocks<const L: usize>(&self) -> impl Iterator<Item = (usize, &[f64])> {
        let (t0, n) = match L {
            WIDE => (0, self.n_wide),
            4 => (WIDE * self.n_wide, self.n4),
            _ => (WIDE * self.n_wide + 4 * self.n4, self.k % 4),
        };
        let start = t0 * self.b;
        self.data[start..start + n * L * self.b]
            .chunks_exact((L * self.b).max(1))
            .enumerate()
            .map(move |(j, x)| (t0 + j * L, x))
    }
}

/// Φ w_d for D DOFs over one block of L times (`x`: the block's B × L packed
/// values, `w[d]`: DOF d's B weights), each entry the terms in the order of
/// the basis, fused. The D columns share every loaded value of Φ.
#[inline(always)]
fn dofs_block<const L: usize, const D: usize>(x: &[f64], w: [&[f64]; D]) -> [[f64; L]; D] {
    let mut acc = [[0.0; L]; D];
    let (x, _) = x.as_chunks::<L>();
    for (i, x) in x.iter().enumerate() {
        for d in 0..D {
            let u = w[d][i];
            for l in 0..L {
                acc[d][l] = u.mul_add(x[l], acc[d][l]);
            }
        }
    }
    acc
}

/// The columns of D consecutive DOFs (`cols`: D × K entries, not yet
/// initialised; `w`: their D × B weights), written block by block over all
/// the times: blocks of WIDE, then 4, then 1, as `basis` packs them.
#[inline(always)]
fn project_dofs<const D: usize>(
    basis: &PackedBasis,
    cols: &mut [std::mem::MaybeUninit<f64>],
    w: &[f64],
) {
    #[inline(always)]
    fn blocks<const L: usize, const D: usize>(
        basis: &PackedBasis,
        cols: &mut [std::mem::MaybeUninit<f64>],
        w: [&[f64]; D],
    ) {
        for (t, x) in basis.blocks::<L>() {
            for (d, acc) in dofs_block::<L, D>(x, w).iter().enumerate() {
                let at = d * basis.k + t;
                put(&mut cols[at..at + L], acc);
            }
        }
    }
    let w: [&[f64]; D] = std::array::from_fn(|d| &w[d * basis.b..(d + 1) * basis.b]);
    blocks::<WIDE, D>(basis, cols, w);
    blocks::<4, D>(basis, cols, w);
    blocks::<1, D>(basis, cols, w);
}

/// Write `src` into the not yet initialised `dst` (the same length).
#[inline(always)]
fn put(dst: &mut [std::mem::MaybeUninit<f64>], src: &[f64]) {
    for (d, &s) in dst.iter_mut().zip(src) {
        d.write(s);
    }
}

/// The columns of a column-major matrix as slices.
fn matrix_columns(m: &Matrix) -> Vec<&[f64]> {
    m.as_slice().chunks_exact(m.nrows().max(1)).collect()
}

/// y_d = Φ w_d for every DOF d of one draw, as the K × DOFs matrix of a
/// trajectory: `w` holds the DOFs' weight blocks of B entries one after
/// another, and `basis` is Φ (or Φ̇) packed by blocks of times.
/// Two DOFs at a time ([`project_dofs`]), 16 times of each in registers (8
/// multiply-add chains sharing every loaded value of Φ), each entry the terms in the order of the
/// basis, fused: with only B terms per entry this beats both single long
/// columns and the square blocks of `accumulate_product`, and a general
/// product for one draw's 7 columns would spend most of its time packing Φ.
/// Every entry is written once, straight into the new matrix's storage, so
/// the storage is not zeroed first.
#[multiversion::multiversion(targets("x86_64+avx+avx2+fma"))]
fn project_weights(basis: &PackedBasis, w: &[f64], dof: usize) -> Matrix {
    let (k, b) = (basis.k, basis.b);
    assert_eq!(w.len(), b * dof, "one block of B weights per DOF");
    // With no basis function the packed blocks would be empty and not cover
    // the times (a BasisSet always has one, so this never fires).
    assert!(
        b > 0 || k * dof == 0,
        "a basis set has at least one function"
    );
    let mut y: Vec<f64> = Vec::with_capacity(k * dof);
    let out = &mut y.spare_capacity_mut()[..k * dof];
    // Two DOFs at a time; an odd last one alone.
    for (cols, wd) in out.chunks_mut(2 * k.max(1)).zip(w.chunks(2 * b.max(1))) {
        if cols.len() == 2 * k {
            project_dofs::<2>(basis, cols, wd);
        } else {
            project_dofs::<1>(basis, cols, wd);
        }
    }
    // SAFETY: with B > 0 the blocks of WIDE, 4 and 1 times tile 0..K
    // (PackedBasis::new), the chunks of `out` and `w` pair up every DOF, and
    // `project_dofs` wrote each DOF's column over all the blocks, so all
    // K · DOFs entries of the capacity are initialised.
    unsafe { y.set_len(k * dof) };
    Matrix::from_vec(k, dof, y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::primitives::promp_ops::Accuracy;

    #[test]
    fn the_grid_cache_keeps_the_last_few_grids() {
        let p = ProMp::new(
            BasisSet::gaussian(5, None).expect("5 bases"),
            2,
            1.0,
            Gaussian::new(Vector::zeros(10), Matrix::identity(10, 10)).expect("N(0, I)"),
            Vector::from_element(2, 1e-6),
        )
        .expect("a valid ProMP");
        let grids: Vec<Vec<f64>> = (0..=CACHED_GRIDS)
            .map(|g| (0..10 + g).map(|k| k as f64 / (9 + g) as f64).collect())
            .collect();
        let first: Vec<Arc<Design>> = grids[..CACHED_GRIDS]
            .iter()
            .map(|ts| p.design(ts, false).expect("a design"))
            .collect();
        // Alternating between the cached grids evaluates nothing anew, also
        // through a clone (which shares the cache) and after conditioning.
        let q = p
            .condition(0.5, &Vector::zeros(2), &Accuracy::Scalar(1e-4))
            .expect("conditioning");
        for _ in 0..2 {
            for (ts, d) in grids[..CACHED_GRIDS].iter().zip(&first) {
                assert!(Arc::ptr_eq(d, &p.clone().design(ts, false).unwrap()));
                assert!(Arc::ptr_eq(d, &q.design(ts, false).unwrap()));
            }
        }
        // Asking for velocities replaces a grid's entry by one that has them,
        // which then serves position-only queries as well.
        let with_vel = p.design(&grids[0], true).unwrap();
        assert!(!Arc::ptr_eq(&with_vel, &first[0]) && with_vel.dphi.is_some());
        assert!(Arc::ptr_eq(&with_vel, &p.design(&grids[0], false).unwrap()));
        // One grid more evicts the least recently used one (grids[1]), only it.
        let _ = p.design(&grids[CACHED_GRIDS], false).unwrap();
        assert!(!Arc::ptr_eq(
            &first[1],
            &p.design(&grids[1], false).unwrap()
        ));
        assert!(Arc::ptr_eq(&first[3], &p.design(&grids[3], false).unwrap()));
        // A detached copy starts with nothing cached.
        assert!(!Arc::ptr_eq(
            &first[3],
            &p.detached().design(&grids[3], false).unwrap()
        ));
    }

    #[test]
    fn project_weights_is_the_fused_sum_bit_for_bit() {
        let mut rng = crate::rng::from_seed(11);
        let mut r =
            || rand_distr::Distribution::<f64>::sample(&rand_distr::StandardNormal, &mut rng);
        // Odd and even DOF counts, and grids with every kind of tail.
        for (k, b, dof) in [
            (1, 1, 1),
            (7, 3, 2),
            (21, 5, 3),
            (100, 10, 7),
            (37, 4, 4),
            (19, 2, 5),
            (4, 6, 1),
            (3, 3, 3),
        ] {
            let phi = Matrix::from_fn(k, b, |_, _| r());
            let w: Vec<f64> = (0..b * dof).map(|_| r()).collect();
            let y = project_weights(&PackedBasis::new(&phi), &w, dof);
            assert_eq!(y.shape(), (k, dof));
            for d in 0..dof {
                for t in 0..k {
                    let mut want = 0.0;
                    for i in 0..b {
                        want = w[d * b + i].mul_add(phi[(t, i)], want);
                    }
                    assert_eq!(y[(t, d)], want, "k={k} b={b} dof={dof} ({t}, {d})");
                }
            }
        }
    }
}
