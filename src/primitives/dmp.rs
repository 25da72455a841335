//! Dynamic movement primitives (Ijspeert et al. 2013): the discrete DMP with
//! goal g and temporal scaling τ; the final-velocity (hitting) variant of
//! Kober et al. 2010 / Mülling et al. 2013, whose attractor moves so that the
//! movement reaches g with velocity ġ; and the rhythmic DMP with von Mises
//! bases over a periodic phase. Several degrees of freedom share one phase.
//! Imitation fits the weights by ridge regression in one pass over the
//! demonstration, rollout integrates exactly (`dmp_rollout.rs`), and
//! [`Dmp::params`] / [`Dmp::with_params`] pack the parts a learner may adapt into θ.
//!
//! Transformation system per degree of freedom, with τₑ the time constant:
//!   τₑ ẏ = z,   τₑ ż = α(β(g_m − y) + τₑ ġ_m − z) + F + τₑ² g̈_m,
//! where g_m(t) is the goal path (`dmp_goal.rs`): g_m = g for the discrete and
//! rhythmic kinds; for the final-velocity kind the fifth-order polynomial of
//! Mülling et al. 2013 from y₀ (at rest, with the demonstration's start
//! acceleration) to g with velocity ġ and the demonstration's end
//! acceleration at t = τₑ.
//! Stroke movements: τₑ = τT (T the demonstration's duration), canonical phase
//! x = exp(−αₓ t/τₑ) with αₓ = α/3, f = ψ(s)·w · x with Gaussian bases ψ spread
//! evenly over s = −ln(x)/αₓ = t/τₑ ∈ [0, 1] (evenly spaced in time, which is
//! the usual exp(−αₓcᵢ) spacing over x). y₀ is the rollout's own start, and
//! [`DmpFormulation`] says how F follows a new start or goal:
//!   Ijspeert: F = f · (g − y₀)  (the movement is the demonstration mapped
//!             affinely: scaled, mirrored; it vanishes as g → y₀),
//!   Pastor:   F = f − αβ(g_m(0) − y₀) x  (Pastor et al. 2009: translated, never
//!             degenerate, but not scaled or mirrored; the final-velocity
//!             kind's g_m(0) = y₀ already, so there F = f).
//! Rhythmic movements: period τP, τₑ = τP/2π, von Mises bases over the phase
//! t/(τP) (one period = 1), forcing F = ψ·w.

use super::basis::BasisSet;
use super::trajectory::Trajectory;
use crate::error::{Error, Result};
use crate::math::linalg::spd_solve;
use crate::math::{Matrix, Vector};
use serde::{Deserialize, Serialize};

#[path = "dmp_params.rs"]
mod params;
pub use params::DmpParam;

#[path = "dmp_rollout.rs"]
mod rollout;

#[path = "dmp_goal.rs"]
mod goal;
use goal::{End, GoalPath};

/// The three DMP formulations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum DmpKind {
    /// Point-to-point movement that comes to rest at the goal.
    Discrete,
    /// Hitting/batting: reaches the goal g with the final velocity ġ at t = τT
    /// (Mülling et al. 2013: the attractor follows a fifth-order goal path).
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

/// How a stroke's forcing term follows a rollout's start y₀ and goal g (both
/// measured from the rollout's own start; rhythmic DMPs have no such scaling).
///
/// No formulation that is continuous in g can both mirror the stroke for a
/// goal across the start and keep a stroke for a goal at the start: between
/// the factors +1 (demonstration) and −1 (mirror) it must pass through 0.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum DmpFormulation {
    /// F = f·(g − y₀) (Ijspeert et al. 2013): the rollout is the demonstration
    /// mapped affinely onto [y₀, g], scaled and, for a goal on the other side
    /// of the start, mirrored. It shrinks to nothing as g → y₀. DOFs whose
    /// demonstration barely moves (start-to-goal distance under 10 % of the
    /// range) keep the demonstration's amplitude instead.
    #[default]
    Ijspeert,
    /// F = f − αβ(g_m(0) − y₀)x (Pastor et al. 2009): the attractor slides from
    /// y₀ to g with the phase, and f, not scaled, adds the demonstrated shape.
    /// The rollout is the demonstration translated, plus the spring's own
    /// transition for the change of start-to-goal offset: never degenerate,
    /// but a goal across the start does not mirror the stroke.
    Pastor,
}

impl DmpFormulation {
    /// The script name: "ijspeert" or "pastor".
    pub fn name(&self) -> &'static str {
        match self {
            DmpFormulation::Ijspeert => "ijspeert",
            DmpFormulation::Pastor => "pastor",
        }
    }

    /// Parse a script name.
    pub fn parse(s: &str) -> Result<DmpFormulation> {
        match s {
            "ijspeert" => Ok(DmpFormulation::Ijspeert),
            "pastor" => Ok(DmpFormulation::Pastor),
            other => Err(Error::invalid(format!(
                "DMP formulation must be \"ijspeert\" or \"pastor\", got \"{other}\""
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
    /// How a stroke's forcing term follows a new start or goal.
    pub formulation: DmpFormulation,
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
            formulation: DmpFormulation::default(),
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
    /// Files saved before the option existed used (g − y₀) scaling.
    #[serde(default)]
    formulation: DmpFormulation,
    alpha: f64,
    beta: f64,
    alpha_x: f64,
    basis: BasisSet,
    /// dof × bases.
    weights: Matrix,
    /// Whether each DOF's forcing term is scaled by (g − y₀) (Ijspeert only);
    /// off for DOFs whose demonstration barely moved from start to goal,
    /// where the scaling would blow the weights up.
    scaled: Vec<bool>,
    start: Vector,
    start_vel: Vector,
    goal: Vector,
    goal_vel: Vector,
    /// The demonstration's acceleration at its start and end (τ = 1): the
    /// boundary accelerations of a final-velocity DMP's goal path (zero for
    /// the other kinds, and in files saved before the goal path existed).
    #[serde(default)]
    start_acc: Vector,
    #[serde(default)]
    goal_acc: Vector,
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

impl Dmp {
    /// Check the parts of a DMP read from a file as fitting makes them: gains,
    /// τ, period, length and dt positive and finite, a valid basis, one weight
    /// column and one start, goal and velocity entry per DOF.
    pub fn validate(&self) -> Result<()> {
        self.basis.validate()?;
        for (name, v) in [
            ("alpha", self.alpha),
            ("beta", self.beta),
            ("alpha_x", self.alpha_x),
            ("tau", self.tau),
            ("period", self.period),
            ("length", self.length),
            ("dt", self.dt),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(format!(
                    "a DMP's {name} must be positive, got {v}"
                )));
            }
        }
        let dof = self.start.len();
        if dof == 0 || self.weights.shape() != (dof, self.basis.len()) || self.scaled.len() != dof {
            return Err(Error::invalid(format!(
                "a DMP over {dof} DOFs with {} bases needs a {dof} x {} weight matrix, got {} x {}",
                self.basis.len(),
                self.basis.len(),
                self.weights.nrows(),
                self.weights.ncols()
            )));
        }
        check_vec(&self.start_vel, dof, "start_vel")?;
        check_vec(&self.goal, dof, "goal")?;
        check_vec(&self.goal_vel, dof, "goal_vel")?;
        for (name, v) in [("start_acc", &self.start_acc), ("goal_acc", &self.goal_acc)] {
            // Files from before the final-velocity fix have none (serde default).
            if !v.is_empty() {
                check_vec(v, dof, name)?;
            }
        }
        Ok(())
    }
}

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

/// d/dt of each column of the column-major n × dof samples `x` at `times`:
/// the three-point formula inside (as `trajectory::finite_differences`) and
/// the second-order one-sided three-point formula at both ends.
///
/// The ends matter to a DMP: the final-velocity kind takes ġ from the last
/// sample, and a first-order end difference is off by h·ẍ/2 there (0.049 for
/// cos πt at h = 0.01), which the rollout then carries into its final velocity.
fn derivative(times: &[f64], x: &[f64], dof: usize) -> Vec<f64> {
    let n = times.len();
    debug_assert!(n >= 3 && x.len() == n * dof);
    let mut out = vec![0.0; n * dof];
    let (a1, a2) = (times[1] - times[0], times[2] - times[1]);
    let (b1, b2) = (times[n - 1] - times[n - 2], times[n - 2] - times[n - 3]);
    for d in 0..dof {
        let c = &x[d * n..(d + 1) * n];
        let o = &mut out[d * n..(d + 1) * n];
        o[0] = -(2.0 * a1 + a2) / (a1 * (a1 + a2)) * c[0] + (a1 + a2) / (a1 * a2) * c[1]
            - a1 / (a2 * (a1 + a2)) * c[2];
        o[n - 1] = (2.0 * b1 + b2) / (b1 * (b1 + b2)) * c[n - 1] - (b1 + b2) / (b1 * b2) * c[n - 2]
            + b1 / (b2 * (b1 + b2)) * c[n - 3];
        for i in 1..n - 1 {
            let hm = times[i] - times[i - 1];
            let hp = times[i + 1] - times[i];
            o[i] = (hm * hm * c[i + 1] - hp * hp * c[i - 1] + (hp * hp - hm * hm) * c[i])
                / (hm * hp * (hm + hp));
        }
    }
    out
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
        // The regression's design is steps × basis and its Gram basis × basis.
        crate::memory::check(
            "dmp_fit(#{ basis })",
            &[opts.basis, demo.len().saturating_add(opts.basis)],
            8,
        )?;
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
        let times = demo.times();
        let t0 = times[0];
        let n = demo.len();
        let dof = demo.dof();
        let duration = demo.duration();
        // Column-major n × dof: DOF d's samples are y[d·n .. (d+1)·n].
        let y = demo.positions().as_slice();
        let v_given = demo.given_velocities().map(|v| v.as_slice().to_vec());
        let v = v_given.unwrap_or_else(|| derivative(times, y, dof));
        let a = derivative(times, &v, dof);
        let (alpha, beta) = (opts.alpha, opts.beta);
        let row = |m: &[f64], k: usize| Vector::from_fn(dof, |d, _| m[d * n + k]);
        let start = row(y, 0);
        let kind = opts.kind;
        let (start_acc, goal_acc) = if kind == DmpKind::FinalVelocity {
            (row(&a, 0), row(&a, n - 1))
        } else {
            (Vector::zeros(dof), Vector::zeros(dof))
        };
        let (basis, period, goal, goal_vel, start_vel) = match kind {
            DmpKind::Discrete | DmpKind::FinalVelocity => {
                let goal_vel = if kind == DmpKind::FinalVelocity {
                    row(&v, n - 1)
                } else {
                    Vector::zeros(dof)
                };
                (
                    BasisSet::gaussian(opts.basis, None)?,
                    duration,
                    row(y, n - 1),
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
                    None => super::dmp_rhythmic::estimate_period(demo)?,
                };
                // The goal is the centre of the oscillation: the mean over whole periods.
                let whole = ((duration / p).floor() * p).max(p.min(duration));
                let within = times.iter().take_while(|t| **t - t0 <= whole).count();
                let g = Vector::from_fn(dof, |d, _| {
                    y[d * n..d * n + within].iter().sum::<f64>() / within as f64
                });
                (
                    BasisSet::von_mises(opts.basis, None)?,
                    p,
                    g,
                    Vector::zeros(dof),
                    row(&v, 0),
                )
            }
        };
        let mut dmp = Dmp {
            kind,
            formulation: opts.formulation,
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
            start_acc,
            goal_acc,
            tau: 1.0,
            period,
            length: duration,
            dt: duration / (n - 1) as f64,
        };
        if kind != DmpKind::Rhythmic && opts.formulation == DmpFormulation::Ijspeert {
            for d in 0..dof {
                let col = &y[d * n..(d + 1) * n];
                let (lo, hi) = col
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| {
                        (l.min(x), h.max(x))
                    });
                let amp = (dmp.goal[d] - dmp.start[d]).abs();
                dmp.scaled[d] = hi - lo > 0.0 && amp >= SCALE_THRESHOLD * (hi - lo);
            }
        }
        dmp.weights = dmp.regress(times, y, &v, &a, opts.ridge)?;
        Ok(dmp)
    }

    /// The weights by ridge regression of the target forcing term, in one pass
    /// over the demonstration: the bases are shared by all DOFs, so each
    /// sample adds its ψψᵀ (upper triangle) to one Gram matrix and ψ·F_d to
    /// each DOF's right-hand side, and one Cholesky factor solves for all DOFs.
    ///
    /// Target F = τₑ² ÿ − α(β(g_m − y) + τₑ(ġ_m − ẏ)) − τₑ² g̈_m, minus the
    /// formulation's own term (Pastor: + αβ(g_m(0) − y₀)x) and divided by its
    /// amplitude (Ijspeert: g − y₀ for scaled DOFs); regressors ψ_i·x
    /// (strokes) or ψ_i.
    fn regress(
        &self,
        times: &[f64],
        y: &[f64],
        v: &[f64],
        a: &[f64],
        ridge: f64,
    ) -> Result<Matrix> {
        let n = times.len();
        let dof = self.dof();
        let nb = self.basis.len();
        let te = self.time_constant(1.0);
        let (alpha, beta) = (self.alpha, self.beta);
        let t0 = times[0];
        let spacing = self.basis.uniform_spacing();
        let paths: Vec<GoalPath> = (0..dof)
            .map(|d| self.goal_path(d, self.start[d], self.goal[d], self.goal_vel[d], 1.0))
            .collect();
        let gm0: Vec<f64> = paths.iter().map(|p| p.at(0.0).0).collect();
        let inv_amp: Vec<f64> = (0..dof)
            .map(|d| 1.0 / self.amplitude(d, self.start[d], self.goal[d]))
            .collect();
        let pastor = self.formulation == DmpFormulation::Pastor && self.kind != DmpKind::Rhythmic;
        let mut gram = vec![0.0; nb * nb];
        let mut rhs = vec![0.0; dof * nb];
        let mut psi = vec![0.0; nb];
        let mut f = vec![0.0; dof];
        for (k, &tk) in times.iter().enumerate() {
            let t = tk - t0;
            let sc = self.features(t, 1.0, spacing, &mut psi);
            for (d, fd) in f.iter_mut().enumerate() {
                let i = d * n + k;
                let (gm, gmd, gmdd) = paths[d].at(t);
                let mut target =
                    te * te * (a[i] - gmdd) - alpha * (beta * (gm - y[i]) + te * (gmd - v[i]));
                if pastor {
                    target += alpha * beta * (gm0[d] - self.start[d]) * sc;
                }
                *fd = target * inv_amp[d];
            }
            for p in psi.iter_mut() {
                *p *= sc;
            }
            for i in 0..nb {
                let pi = psi[i];
                let g = &mut gram[i * nb..(i + 1) * nb];
                for j in i..nb {
                    g[j] += pi * psi[j];
                }
            }
            for (d, fd) in f.iter().enumerate() {
                for (r, p) in rhs[d * nb..(d + 1) * nb].iter_mut().zip(&psi) {
                    *r += p * fd;
                }
            }
        }
        let mut g = Matrix::from_fn(nb, nb, |i, j| gram[i.min(j) * nb + i.max(j)]);
        let mean_diag = g.trace() / nb as f64;
        let lambda = (ridge * mean_diag).max(1e-14 * mean_diag.max(1e-300));
        for i in 0..nb {
            g[(i, i)] += lambda;
        }
        let b = Matrix::from_column_slice(nb, dof, &rhs);
        let w = spd_solve(&g, &b, "the DMP weight regression matrix")?.transpose();
        if w.iter().any(|x| !x.is_finite()) {
            return Err(Error::numerical(
                "the DMP weight regression produced NaN; is the demonstration degenerate?",
            ));
        }
        Ok(w)
    }

    /// τₑ for temporal scaling `tau`.
    fn time_constant(&self, tau: f64) -> f64 {
        match self.kind {
            DmpKind::Rhythmic => tau * self.period / (2.0 * std::f64::consts::PI),
            _ => tau * self.period,
        }
    }

    /// The normalised bases ψ(z(t)) written into `psi` (the basis set's own
    /// evaluation: three exponentials for evenly spaced Gaussians), and the
    /// common factor of the forcing term: the canonical phase x for strokes,
    /// 1 for rhythmic movements. `spacing` is [`BasisSet::uniform_spacing`].
    fn features(&self, t: f64, tau: f64, spacing: Option<f64>, psi: &mut [f64]) -> f64 {
        let z = t / (tau * self.period);
        self.basis.eval_into_spaced(z, psi, None, spacing);
        match self.kind {
            DmpKind::Rhythmic => 1.0,
            _ => (-self.alpha_x * z).exp(),
        }
    }

    /// The goal path g_m(t) of DOF d for a rollout from y0 to `goal` with
    /// final velocity `goal_vel` at temporal scaling τ: fixed for the
    /// discrete and rhythmic kinds; for the final-velocity kind the quintic
    /// whose boundary accelerations are the demonstration's, time-scaled by
    /// 1/τ² and, for an amplitude-scaled DOF, scaled with (g − y₀) as the
    /// forcing term is (so the Ijspeert rollout stays the demonstration
    /// mapped affinely when ġ is mapped too).
    fn goal_path(&self, d: usize, y0: f64, goal: f64, goal_vel: f64, tau: f64) -> GoalPath {
        if self.kind != DmpKind::FinalVelocity {
            return GoalPath::fixed(goal);
        }
        let te = self.time_constant(tau);
        let scale = self.amplitude(d, y0, goal)
            / self.amplitude(d, self.start[d], self.goal[d])
            / (tau * tau);
        let acc = |v: &Vector| v.get(d).copied().unwrap_or(0.0) * scale;
        GoalPath::quintic(
            te,
            End {
                pos: y0,
                vel: 0.0,
                acc: acc(&self.start_acc),
            },
            End {
                pos: goal,
                vel: goal_vel,
                acc: acc(&self.goal_acc),
            },
        )
    }

    /// The factor of the forcing term for DOF d from start y0 to goal g:
    /// g − y₀ for an amplitude-scaled DOF of the Ijspeert formulation, else 1.
    fn amplitude(&self, d: usize, y0: f64, g: f64) -> f64 {
        if self.scaled[d] {
            g - y0
        } else {
            1.0
        }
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

    /// The kind: discrete, final-velocity or rhythmic.
    pub fn kind(&self) -> DmpKind {
        self.kind
    }

    /// How a stroke's forcing term follows a new start or goal.
    pub fn formulation(&self) -> DmpFormulation {
        self.formulation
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
    fn derivative_is_exact_for_quadratics_also_at_the_ends() {
        // Uneven steps; x = 3t² − t + 2 has ẋ = 6t − 1 everywhere, which every
        // three-point formula (inside and at both ends) reproduces exactly.
        let times = [0.0, 0.1, 0.25, 0.3, 0.5, 0.8, 0.85];
        let x: Vec<f64> = times.iter().map(|t| 3.0 * t * t - t + 2.0).collect();
        let two: Vec<f64> = x
            .iter()
            .chain(x.iter().map(|v| -v).collect::<Vec<_>>().iter())
            .copied()
            .collect();
        let d = derivative(&times, &two, 2);
        for (k, t) in times.iter().enumerate() {
            assert!((d[k] - (6.0 * t - 1.0)).abs() < 1e-12, "k={k}: {}", d[k]);
            assert!((d[times.len() + k] + (6.0 * t - 1.0)).abs() < 1e-12);
        }
        // A cubic is not: the ends carry the O(h²) term, which shows the
        // test distinguishes the end formulas from a plain one-sided difference.
        let c: Vec<f64> = times.iter().map(|t| t * t * t).collect();
        let d = derivative(&times, &c, 1);
        let n = times.len();
        assert!((d[n - 1] - 3.0 * 0.85f64.powi(2)).abs() > 1e-6);
        assert!((d[n - 1] - 3.0 * 0.85f64.powi(2)).abs() < 0.02);
    }
}
