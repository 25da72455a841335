//! Dynamic movement primitives (Ijspeert et al. 2013): the discrete DMP with
//! goal g, temporal scaling τ and the (g − y₀) amplitude scaling; the
//! final-velocity (hitting) variant of Kober et al. 2010 / Mülling et al. 2013,
//! whose attractor moves so that the movement reaches g with velocity ġ; and
//! the rhythmic DMP with von Mises bases over a periodic phase. Several degrees
//! of freedom share one phase. Imitation fits the weights by ridge regression,
//! rollout integrates exactly (see [`Dmp::rollout`]), and [`Dmp::params`] /
//! [`Dmp::with_params`] pack the parts a learner may adapt into θ.
//!
//! Transformation system per degree of freedom, with τₑ the time constant:
//!   τₑ ẏ = z,   τₑ ż = α(β(g_m − y) + τₑ ġ − z) + f,
//! where g_m = g − ġ(τₑ − t) moves linearly and reaches g at t = τₑ (ġ = 0 and
//! g_m = g for the discrete and rhythmic kinds).
//! Stroke movements: τₑ = τT (T the demonstration's duration), canonical phase
//! x = exp(−αₓ t/τₑ) with αₓ = α/3, forcing f = ψ(s)·w · x · (g − y₀) where the
//! Gaussian bases ψ are spread evenly over s = −ln(x)/αₓ = t/τₑ ∈ [0, 1]
//! (evenly spaced in time, which is the usual exp(−αₓcᵢ) spacing over x).
//! Rhythmic movements: period τP, τₑ = τP/2π, von Mises bases over the phase
//! t/(τP) (one period = 1), forcing f = ψ·w.

use super::basis::{BasisKind, BasisSet};
use super::trajectory::{finite_differences, Trajectory};
use crate::error::{Error, Result};
use crate::math::linalg::spd_solve;
use crate::math::{Matrix, Vector};
use serde::{Deserialize, Serialize};

#[path = "dmp_params.rs"]
mod params;
pub use params::DmpParam;

/// The three DMP formulations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum DmpKind {
    /// Point-to-point movement that comes to rest at the goal.
    Discrete,
    /// Hitting/batting: reaches the goal g with the final velocity ġ at t = τT.
    FinalVelocity,
    /// Periodic movement around the goal (the centre of the oscillation).
    Rhythmic,
}

impl DmpKind {
    /// The script name: "discrete", "final_velocity" or "rhythmic".
    pub fn name(&self) -> &'static str {
        match self {
            DmpKind::Discrete => "discrete",
            DmpKind::FinalVelocity => "final_velocity",
            DmpKind::Rhythmic => "rhythmic",
        }
    }

    /// Parse a script name.
    pub fn parse(s: &str) -> Result<DmpKind> {
        match s {
            "discrete" => Ok(DmpKind::Discrete),
            "final_velocity" => Ok(DmpKind::FinalVelocity),
            "rhythmic" => Ok(DmpKind::Rhythmic),
            other => Err(Error::invalid(format!(
                "DMP kind must be \"discrete\", \"final_velocity\" or \"rhythmic\", got \"{other}\""
            ))),
        }
    }
}

/// Options of [`Dmp::fit`].
#[derive(Clone, Debug, PartialEq)]
pub struct DmpOptions {
    /// Number of basis functions per degree of freedom.
    pub basis: usize,
    /// Which formulation.
    pub kind: DmpKind,
    /// Spring gain α (also sets the canonical decay αₓ = α/3).
    pub alpha: f64,
    /// Damping ratio β; β = α/4 is critically damped.
    pub beta: f64,
    /// Ridge λ of the weight regression, relative to the mean diagonal of ΦᵀΦ.
    pub ridge: f64,
}

impl Default for DmpOptions {
    fn default() -> Self {
        DmpOptions {
            basis: 10,
            kind: DmpKind::Discrete,
            alpha: 25.0,
            beta: 25.0 / 4.0,
            ridge: 1e-8,
        }
    }
}

/// What a rollout should do differently from the fitted movement; `None`
/// keeps the DMP's own value.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RolloutSpec {
    /// Start position y₀ (default: the demonstration's start).
    pub start: Option<Vector>,
    /// Goal g.
    pub goal: Option<Vector>,
    /// Final velocity ġ (final-velocity DMPs only).
    pub goal_vel: Option<Vector>,
    /// Temporal scaling τ (2 = twice as slow).
    pub tau: Option<f64>,
    /// Output time step (default: the demonstration's mean step); adjusted so
    /// that a whole number of steps spans the duration.
    pub dt: Option<f64>,
    /// How long to integrate (default: τ times the demonstration's duration).
    pub duration: Option<f64>,
}

/// A (multi-DOF) dynamic movement primitive. Immutable: every change returns a new one.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dmp {
    kind: DmpKind,
    alpha: f64,
    beta: f64,
    alpha_x: f64,
    basis: BasisSet,
    /// dof × bases.
    weights: Matrix,
    /// Whether each DOF's forcing term is scaled by (g − y₀); off for DOFs
    /// whose demonstration barely moved from start to goal, where the scaling
    /// would blow the weights up.
    scaled: Vec<bool>,
    start: Vector,
    start_vel: Vector,
    goal: Vector,
    goal_vel: Vector,
    tau: f64,
    /// Stroke: the demonstration's duration T; rhythmic: the period P.
    period: f64,
    /// Default rollout duration at τ = 1 (the demonstration's duration).
    length: f64,
    /// Default output step (the demonstration's mean step).
    dt: f64,
}

/// A DOF is amplitude-scaled when its start-to-goal distance is at least this
/// fraction of its range in the demonstration.
const SCALE_THRESHOLD: f64 = 0.1;

fn check_vec(v: &Vector, n: usize, what: &str) -> Result<()> {
    if v.len() != n {
        return Err(Error::invalid(format!(
            "{what} must have one entry per degree of freedom ({n}), got {}",
            v.len()
        )));
    }
    if v.iter().any(|x| !x.is_finite()) {
        return Err(Error::invalid(format!("{what} contains NaN or infinity")));
    }
    Ok(())
}

impl Dmp {
    /// Imitate a demonstration. Rhythmic DMPs estimate the period from the
    /// demonstration's autocorrelation (use [`Dmp::fit_rhythmic`] to give it).
    pub fn fit(demo: &Trajectory, opts: &DmpOptions) -> Result<Dmp> {
        Self::fit_with_period(demo, opts, None)
    }

    /// Imitate a periodic demonstration whose period is known (`None`: estimate it).
    pub fn fit_rhythmic(demo: &Trajectory, opts: &DmpOptions, period: Option<f64>) -> Result<Dmp> {
        let o = DmpOptions {
            kind: DmpKind::Rhythmic,
            ..opts.clone()
        };
        Self::fit_with_period(demo, &o, period)
    }

    fn fit_with_period(demo: &Trajectory, opts: &DmpOptions, period: Option<f64>) -> Result<Dmp> {
        if !(opts.alpha.is_finite() && opts.alpha > 0.0 && opts.beta.is_finite() && opts.beta > 0.0)
        {
            return Err(Error::invalid(format!(
                "DMP gains alpha and beta must be positive, got {} and {}",
                opts.alpha, opts.beta
            )));
        }
        if !(opts.ridge.is_finite() && opts.ridge >= 0.0) {
            return Err(Error::invalid(format!(
                "DMP ridge must be a non-negative number, got {}",
                opts.ridge
            )));
        }
        if demo.len() < 3 {
            return Err(Error::invalid(format!(
                "a DMP needs a demonstration with at least 3 samples, got {}",
                demo.len()
            )));
        }
        let demo = demo.from_zero();
        let times = demo.times();
        let n = demo.len();
        let dof = demo.dof();
        let duration = demo.duration();
        let y = demo.positions();
        let v = demo.velocities();
        let a = finite_differences(times, &v);
        let (alpha, beta) = (opts.alpha, opts.beta);
        let start = y.row(0).transpose();
        let kind = opts.kind;
        let (basis, period, goal, goal_vel, start_vel) = match kind {
            DmpKind::Discrete | DmpKind::FinalVelocity => {
                let goal = y.row(n - 1).transpose();
                let goal_vel = if kind == DmpKind::FinalVelocity {
                    v.row(n - 1).transpose()
                } else {
                    Vector::zeros(dof)
                };
                (
                    BasisSet::gaussian(opts.basis, None)?,
                    duration,
                    goal,
                    goal_vel,
                    Vector::zeros(dof),
                )
            }
            DmpKind::Rhythmic => {
                let p = match period {
                    Some(p) if p.is_finite() && p > 0.0 => p,
                    Some(p) => {
                        return Err(Error::invalid(format!(
                            "a rhythmic DMP's period must be positive, got {p}"
                        )))
                    }
                    None => super::dmp_rhythmic::estimate_period(&demo)?,
                };
                // The goal is the centre of the oscillation: the mean over whole periods.
                let whole = ((duration / p).floor() * p).max(p.min(duration));
                let mut g = Vector::zeros(dof);
                let mut cnt = 0.0;
                for (i, t) in times.iter().enumerate() {
                    if *t <= whole {
                        g += y.row(i).transpose();
                        cnt += 1.0;
                    }
                }
                g /= cnt;
                (
                    BasisSet::von_mises(opts.basis, None)?,
                    p,
                    g,
                    Vector::zeros(dof),
                    v.row(0).transpose(),
                )
            }
        };
        let mut dmp = Dmp {
            kind,
            alpha,
            beta,
            alpha_x: alpha / 3.0,
            basis,
            weights: Matrix::zeros(dof, opts.basis),
            scaled: vec![false; dof],
            start,
            start_vel,
            goal,
            goal_vel,
            tau: 1.0,
            period,
            length: duration,
            dt: duration / (n - 1) as f64,
        };
        if kind != DmpKind::Rhythmic {
            for d in 0..dof {
                let col = y.column(d);
                let range = col.max() - col.min();
                let amp = (dmp.goal[d] - dmp.start[d]).abs();
                dmp.scaled[d] = range > 0.0 && amp >= SCALE_THRESHOLD * range;
            }
        }
        // Target forcing term F = τₑ² ÿ − α(β(g_m − y) + τₑ(ġ − ẏ)), divided by
        // the DOF's amplitude scale; regressors Φ_ti = ψ_i(t)·x(t) (stroke) or ψ_i(t).
        let te = dmp.time_constant(1.0);
        let nb = opts.basis;
        // Normal equations accumulated row by row over each sample's window of
        // non-negligible bases (Φ is banded), then a ridge and a Cholesky solve.
        let mut gram = Matrix::zeros(nb, nb);
        let mut rhs = Matrix::zeros(nb, dof);
        let mut psi = vec![0.0; nb];
        let amp: Vec<f64> = (0..dof).map(|d| dmp.amplitude(d, &dmp.goal)).collect();
        let mut f = vec![0.0; dof];
        for (k, &t) in times.iter().enumerate() {
            let (lo, hi, sc) = dmp.features_into(t, 1.0, &mut psi);
            for (d, fd) in f.iter_mut().enumerate() {
                let gm = dmp.moving_goal(d, t, 1.0);
                *fd = (te * te * a[(k, d)]
                    - alpha * (beta * (gm - y[(k, d)]) + te * (dmp.goal_vel[d] - v[(k, d)])))
                    / amp[d];
            }
            for i in lo..hi {
                let pi = psi[i] * sc;
                if pi == 0.0 {
                    continue;
                }
                for j in lo..hi {
                    gram[(i, j)] += pi * psi[j] * sc;
                }
                for (d, fd) in f.iter().enumerate() {
                    rhs[(i, d)] += pi * fd;
                }
            }
        }
        let mean_diag = gram.trace() / nb as f64;
        let lambda = (opts.ridge * mean_diag).max(1e-14 * mean_diag.max(1e-300));
        for i in 0..nb {
            gram[(i, i)] += lambda;
        }
        let w = spd_solve(&gram, &rhs, "the DMP weight regression matrix")?;
        dmp.weights = w.transpose();
        if dmp.weights.iter().any(|x| !x.is_finite()) {
            return Err(Error::numerical(
                "the DMP weight regression produced NaN; is the demonstration degenerate?",
            ));
        }
        Ok(dmp)
    }

    /// τₑ for temporal scaling `tau`.
    fn time_constant(&self, tau: f64) -> f64 {
        match self.kind {
            DmpKind::Rhythmic => tau * self.period / (2.0 * std::f64::consts::PI),
            _ => tau * self.period,
        }
    }

    /// The normalised bases ψ(z(t)) written into `psi`, the index range
    /// [lo, hi) outside which they are exactly 0, and the common factor of the
    /// forcing term (the canonical phase x for strokes, 1 for rhythmic movements).
    ///
    /// Same values as [`BasisSet::eval`] (a softmax over log φ_i), except that
    /// bases below e⁻⁴⁰ of the largest are set to 0 instead of exponentiated:
    /// their share is under 1e-17, and skipping them makes a 50-basis
    /// evaluation cost about ten exponentials.
    fn features_into(&self, t: f64, tau: f64, psi: &mut [f64]) -> (usize, usize, f64) {
        let z = t / (tau * self.period);
        let centres = self.basis.centres();
        let h = self.basis.width();
        let n = centres.len();
        let periodic = self.basis.kind() == BasisKind::VonMises;
        let mut m = f64::NEG_INFINITY;
        for (p, &c) in psi.iter_mut().zip(centres) {
            *p = if periodic {
                h * (2.0 * std::f64::consts::PI * (z - c)).cos()
            } else {
                -(z - c) * (z - c) / (2.0 * h)
            };
            m = m.max(*p);
        }
        let (mut lo, mut hi, mut sum) = (n, 0, 0.0);
        for (i, p) in psi.iter_mut().enumerate() {
            let d = *p - m;
            if d < -40.0 {
                *p = 0.0;
            } else {
                *p = d.exp();
                sum += *p;
                lo = lo.min(i);
                hi = i + 1;
            }
        }
        for p in psi[lo..hi].iter_mut() {
            *p /= sum;
        }
        let sc = if periodic {
            1.0
        } else {
            (-self.alpha_x * z).exp()
        };
        (lo, hi, sc)
    }

    /// g_m(t) = g − ġ(τₑ − t) for DOF d (just g when ġ = 0).
    fn moving_goal(&self, d: usize, t: f64, tau: f64) -> f64 {
        self.goal[d] - self.goal_vel[d] * (self.time_constant(tau) - t)
    }

    /// The forcing term's amplitude factor for DOF d with goal `goal`.
    fn amplitude(&self, d: usize, goal: &Vector) -> f64 {
        if self.scaled[d] {
            goal[d] - self.start[d]
        } else {
            1.0
        }
    }

    /// Integrate the DMP and return the movement, velocities filled in.
    ///
    /// The transformation system is linear in (y, ẏ) with a known input
    /// u(t) = (αβ g_m(t) + ατₑ ġ + f(t))/τₑ², so each step is taken exactly
    /// with the matrix exponential of the augmented system (first-order hold
    /// on u between grid points): no integration drift, stable for any step.
    /// Steps coarser than the bases are subdivided internally.
    pub fn rollout(&self, spec: &RolloutSpec) -> Result<Trajectory> {
        let dof = self.dof();
        let start = spec.start.clone().unwrap_or_else(|| self.start.clone());
        check_vec(&start, dof, "rollout start")?;
        let goal = spec.goal.clone().unwrap_or_else(|| self.goal.clone());
        check_vec(&goal, dof, "rollout goal")?;
        let goal_vel = match &spec.goal_vel {
            Some(gv) => {
                if self.kind != DmpKind::FinalVelocity {
                    return Err(Error::invalid(format!(
                        "goal_vel needs a final_velocity DMP, but this one is {}",
                        self.kind.name()
                    )));
                }
                gv.clone()
            }
            None => self.goal_vel.clone(),
        };
        check_vec(&goal_vel, dof, "rollout goal_vel")?;
        let tau = spec.tau.unwrap_or(self.tau);
        if !(tau.is_finite() && tau > 0.0) {
            return Err(Error::invalid(format!(
                "temporal scaling tau must be positive, got {tau}"
            )));
        }
        let duration = spec.duration.unwrap_or(self.length * tau);
        if !(duration.is_finite() && duration > 0.0) {
            return Err(Error::invalid(format!(
                "rollout duration must be positive, got {duration}"
            )));
        }
        let dt = spec.dt.unwrap_or(self.dt * tau);
        if !(dt.is_finite() && dt > 0.0) {
            return Err(Error::invalid(format!(
                "rollout dt must be positive, got {dt}"
            )));
        }
        let steps_f = (duration / dt).round().max(1.0);
        if steps_f > 1e7 {
            return Err(Error::invalid(format!(
                "a rollout of {duration} s with dt = {dt} would take {steps_f} steps; at most 10 million are allowed"
            )));
        }
        let steps = steps_f as usize;
        let h_out = duration / steps as f64;
        // Internal steps no coarser than an eighth of the basis spacing in time.
        let spacing = tau * self.period / self.basis.len().max(1) as f64;
        let sub = (h_out / (spacing / 8.0)).ceil().max(1.0) as usize;
        let h = h_out / sub as f64;

        let dmp = Dmp {
            goal,
            goal_vel,
            ..self.clone()
        };
        let te = dmp.time_constant(tau);
        let (alpha, beta) = (dmp.alpha, dmp.beta);
        let k = alpha * beta / (te * te);
        let c = alpha / te;
        // exp of the augmented system [y, v, u, u̇]:
        // ẏ = v, v̇ = −k y − c v + u, u̇ = const.
        let mut m = Matrix::zeros(4, 4);
        m[(0, 1)] = 1.0;
        m[(1, 0)] = -k;
        m[(1, 1)] = -c;
        m[(1, 2)] = 1.0;
        m[(2, 3)] = 1.0;
        let e = (m * h).exp();
        let amp: Vec<f64> = (0..dof).map(|d| dmp.amplitude(d, &dmp.goal)).collect();
        let nb = dmp.basis.len();
        let mut psi = vec![0.0; nb];
        let w = &dmp.weights;
        let mut input = |t: f64, out: &mut [f64]| {
            let (lo, hi, sc) = dmp.features_into(t, tau, &mut psi);
            for d in 0..dof {
                let mut f = 0.0;
                for i in lo..hi {
                    f += w[(d, i)] * psi[i];
                }
                let gm = dmp.goal[d] - dmp.goal_vel[d] * (te - t);
                out[d] = (alpha * beta * gm + alpha * te * dmp.goal_vel[d] + f * sc * amp[d])
                    / (te * te);
            }
        };
        let rows = steps + 1;
        let mut pos = Matrix::zeros(rows, dof);
        let mut vel = Matrix::zeros(rows, dof);
        let mut yv: Vec<f64> = start.iter().copied().collect();
        let mut vv: Vec<f64> = match dmp.kind {
            DmpKind::Rhythmic => dmp.start_vel.iter().map(|x| x / tau).collect(),
            _ => vec![0.0; dof],
        };
        let mut u0 = vec![0.0; dof];
        let mut u1 = vec![0.0; dof];
        input(0.0, &mut u0);
        for d in 0..dof {
            pos[(0, d)] = yv[d];
            vel[(0, d)] = vv[d];
        }
        let mut times = Vec::with_capacity(rows);
        times.push(0.0);
        for s in 1..rows {
            for j in 1..=sub {
                let t1 = ((s - 1) * sub + j) as f64 * h;
                input(t1, &mut u1);
                for d in 0..dof {
                    let du = (u1[d] - u0[d]) / h;
                    let y1 =
                        e[(0, 0)] * yv[d] + e[(0, 1)] * vv[d] + e[(0, 2)] * u0[d] + e[(0, 3)] * du;
                    let v1 =
                        e[(1, 0)] * yv[d] + e[(1, 1)] * vv[d] + e[(1, 2)] * u0[d] + e[(1, 3)] * du;
                    yv[d] = y1;
                    vv[d] = v1;
                }
                std::mem::swap(&mut u0, &mut u1);
            }
            times.push(s as f64 * h_out);
            for d in 0..dof {
                pos[(s, d)] = yv[d];
                vel[(s, d)] = vv[d];
            }
        }
        if pos.iter().any(|x| !x.is_finite()) {
            return Err(Error::numerical(
                "the DMP rollout diverged to NaN or infinity",
            ));
        }
        Trajectory::with_velocities(times, pos, Some(vel))
    }

    /// Number of degrees of freedom.
    pub fn dof(&self) -> usize {
        self.start.len()
    }

    /// The start position y₀.
    pub fn start(&self) -> &Vector {
        &self.start
    }

    /// The goal g (for rhythmic DMPs the centre of the oscillation).
    pub fn goal(&self) -> &Vector {
        &self.goal
    }

    /// The final velocity ġ (zero unless final-velocity).
    pub fn goal_vel(&self) -> &Vector {
        &self.goal_vel
    }

    /// The temporal scaling τ (1 after fitting).
    pub fn tau(&self) -> f64 {
        self.tau
    }

    /// The movement's duration at the current τ: τ times the demonstration's duration.
    pub fn duration(&self) -> f64 {
        self.tau * self.length
    }

    /// The period at the current τ (rhythmic DMPs; for strokes the duration τT).
    pub fn period(&self) -> f64 {
        self.tau * self.period
    }

    /// The formulation.
    pub fn kind(&self) -> DmpKind {
        self.kind
    }

    /// Number of basis functions per degree of freedom.
    pub fn basis_count(&self) -> usize {
        self.basis.len()
    }

    /// The weights, dof × bases.
    pub fn weights(&self) -> &Matrix {
        &self.weights
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windowed_bases_match_the_basis_set() {
        let n = 101;
        let times: Vec<f64> = (0..n).map(|i| i as f64 / 50.0).collect();
        let pos = Matrix::from_fn(n, 1, |i, _| (3.0 * times[i]).sin() + times[i]);
        let demo = Trajectory::new(times, pos).unwrap();
        for kind in [DmpKind::Discrete, DmpKind::Rhythmic] {
            for nb in [1, 5, 50] {
                let o = DmpOptions {
                    basis: nb,
                    kind,
                    ..Default::default()
                };
                let d = Dmp::fit_with_period(&demo, &o, Some(0.7)).unwrap();
                let mut psi = vec![0.0; nb];
                for k in 0..40 {
                    let t = k as f64 * 0.07;
                    let (lo, hi, _) = d.features_into(t, 1.3, &mut psi);
                    let want = d.basis.eval(t / (1.3 * d.period));
                    assert!(lo < hi);
                    for i in 0..nb {
                        // BasisSet evaluates evenly spaced Gaussians by a
                        // recurrence (a few ulps per basis of distance).
                        assert!(
                            (psi[i] - want[i]).abs() < 1e-14,
                            "{kind:?} {nb} t={t} i={i}: {} vs {}",
                            psi[i],
                            want[i]
                        );
                        if i < lo || i >= hi {
                            assert_eq!(psi[i], 0.0);
                        }
                    }
                }
            }
        }
    }
}
