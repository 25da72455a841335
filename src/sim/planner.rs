//! Demonstrations for the via-point experiment: a stochastic optimal
//! controller for a (planar) arm that passes task-space via-points and reaches
//! a target.
//!
//! The arm is a joint-space double integrator with accelerations v_k as
//! controls (step dt):
//!   q_{k+1} = q_k + dt q̇_k + ½dt² v_k,   q̇_{k+1} = q̇_k + dt v_k,
//! so q_k = q_0 + k dt q̇_0 + Σ_{j<k} dt²(k − j − ½) v_j is linear in v.
//! Each demonstration draws a smooth control-noise sequence ε (the controls the
//! noise alone would apply) and solves
//!   min_v ½‖v − ε‖²  s.t.  fk_xy(q_{k_i}) = p_i (each via-point),
//!   fk_xy(q_N) = target,  q̇_N = 0,
//! by Gauss–Newton on the constraints (each step the minimum-norm correction
//! of the linearised constraints, J from the robot's Jacobian). The solution
//! follows the noise wherever the task does not care and corrects it only in
//! the directions that move the end effector — minimum intervention: joints
//! vary a lot across demonstrations while the end effector passes the
//! via-points exactly. Minimising ‖v − ε‖² with ε ~ N(0, Σ) is a
//! perturb-and-MAP draw from the Gaussian prior over controls conditioned on
//! the task, in the spirit of approximate inference control (Toussaint 2009).

use super::robot::Robot;
use crate::error::{Error, Result};
use crate::math::linalg::randn_vector;
use crate::math::Matrix;
use crate::primitives::trajectory::Trajectory;
use crate::rng::Rng;

/// The via-point task.
#[derive(Clone, Debug, PartialEq)]
pub struct ViaPointSpec {
    /// Movement duration T (s).
    pub duration: f64,
    /// Time step (s).
    pub dt: f64,
    /// Start posture (at rest); `None`: [`ViaPointSpec::default_q0`].
    pub q0: Option<Vec<f64>>,
    /// Via-points: (time in (0, T), end-effector x–y position).
    pub via: Vec<(f64, [f64; 2])>,
    /// End-effector x–y position at T (reached at rest).
    pub target: [f64; 2],
    /// Standard deviation of the control noise (joint accelerations, rad/s²).
    pub noise: f64,
    /// Correlation time of the noise (s): the width of the Gaussian bumps it is built from.
    pub noise_width: f64,
}

impl ViaPointSpec {
    /// The default start posture of `planar7`: a gentle curl, far from
    /// singular stretched postures.
    pub fn default_q0(dof: usize) -> Vec<f64> {
        (0..dof).map(|i| if i == 0 { -0.3 } else { 0.3 }).collect()
    }
}

impl Default for ViaPointSpec {
    /// The via-point experiment of tasks.md with the shipped `planar7`
    /// (links 0.25 m): from the default curl (end effector near (0.96, 1.07))
    /// through a via-point at t = 0.25 s to a target at T = 1 s.
    fn default() -> Self {
        ViaPointSpec {
            duration: 1.0,
            dt: 0.01,
            q0: None,
            via: vec![(0.25, [0.9, 0.6])],
            target: [0.2, 1.2],
            noise: 20.0,
            noise_width: 0.1,
        }
    }
}

/// Indices and targets of the task constraints.
struct Problem<'a> {
    robot: &'a Robot,
    q0: Vec<f64>,
    n: usize,
    dof: usize,
    dt: f64,
    /// (step index, x–y target).
    points: Vec<(usize, [f64; 2])>,
}

impl Problem<'_> {
    /// Positions q_k for all k = 0..=n and the final velocity.
    fn integrate(&self, v: &[f64]) -> (Vec<Vec<f64>>, Vec<f64>) {
        let (dof, dt) = (self.dof, self.dt);
        let mut q = self.q0.clone();
        let mut qd = vec![0.0; dof];
        let mut out = Vec::with_capacity(self.n + 1);
        out.push(q.clone());
        for k in 0..self.n {
            for i in 0..dof {
                let a = v[k * dof + i];
                q[i] += dt * qd[i] + 0.5 * dt * dt * a;
                qd[i] += dt * a;
            }
            out.push(q.clone());
        }
        (out, qd)
    }

    fn velocities(&self, v: &[f64]) -> Matrix {
        let (dof, dt) = (self.dof, self.dt);
        let mut m = Matrix::zeros(self.n + 1, dof);
        for k in 0..self.n {
            for i in 0..dof {
                m[(k + 1, i)] = m[(k, i)] + dt * v[k * dof + i];
            }
        }
        m
    }

    /// Constraint values c(v) and their Jacobian A = ∂c/∂v (m × n·dof).
    fn constraints(&self, v: &[f64]) -> Result<(Vec<f64>, Matrix)> {
        let (dof, dt, n) = (self.dof, self.dt, self.n);
        let (qs, qd) = self.integrate(v);
        let m = 2 * self.points.len() + dof;
        let mut c = vec![0.0; m];
        let mut a = Matrix::zeros(m, n * dof);
        for (p, (k, target)) in self.points.iter().enumerate() {
            let x = self.robot.fk(&qs[*k])?;
            let jac = self.robot.jacobian(&qs[*k])?;
            for r in 0..2 {
                c[2 * p + r] = x[r] - target[r];
                for j in 0..*k {
                    let w = dt * dt * ((*k - j) as f64 - 0.5);
                    for i in 0..dof {
                        a[(2 * p + r, j * dof + i)] = jac[(r, i)] * w;
                    }
                }
            }
        }
        let base = 2 * self.points.len();
        for i in 0..dof {
            c[base + i] = qd[i];
            for j in 0..n {
                a[(base + i, j * dof + i)] = dt;
            }
        }
        Ok((c, a))
    }

    /// Solve min ½‖v − ε‖² s.t. c(v) = 0, first directly from v = ε; if that
    /// stalls, by continuation in the noise: the noise-free solution first,
    /// then ε scaled by ¼, ½, ¾, 1, each stage started from the previous one.
    fn solve(&self, eps: &[f64]) -> Result<Vec<f64>> {
        if let Ok(v) = self.solve_from(eps, eps) {
            return Ok(v);
        }
        let zero = vec![0.0; eps.len()];
        let mut v = self.solve_from(&zero, &zero)?;
        for s in [0.25, 0.5, 0.75, 1.0] {
            let e: Vec<f64> = eps.iter().map(|x| s * x).collect();
            v = self.solve_from(&e, &v)?;
        }
        Ok(v)
    }

    /// The Gauss–Newton iteration for min ½‖v − ε‖² s.t. c(v) = 0 from `v0`.
    fn solve_from(&self, eps: &[f64], v0: &[f64]) -> Result<Vec<f64>> {
        let nv = eps.len();
        let mut v = v0.to_vec();
        let (mut c, mut a) = self.constraints(&v)?;
        let norm = |c: &[f64]| c.iter().map(|x| x * x).sum::<f64>().sqrt();
        let mut history = Vec::new();
        for it in 0..1000 {
            if norm(&c) < 1e-9 {
                return Ok(v);
            }
            // Give up when 50 iterations have not halved the violation (an
            // unreachable target stalls; a reachable one converges linearly).
            history.push(norm(&c));
            if it >= 50 && history[it] > 0.5 * history[it - 50] {
                break;
            }
            // Minimum-norm step: v⁺ − ε = −Aᵀ(AAᵀ + μI)⁻¹(c − A(v − ε)).
            let d = Matrix::from_fn(nv, 1, |i, _| v[i] - eps[i]);
            let cv = Matrix::from_column_slice(c.len(), 1, &c);
            let rhs = &cv - &a * &d;
            let mut gram = &a * a.transpose();
            let scale = gram.trace() / gram.nrows() as f64;
            for i in 0..gram.nrows() {
                gram[(i, i)] += 1e-12 * scale;
            }
            let lam = gram
                .cholesky()
                .ok_or_else(|| {
                    Error::numerical(
                        "the via-point constraints are degenerate (a singular posture?)",
                    )
                })?
                .solve(&rhs);
            let target = a.transpose() * lam * -1.0;
            // Backtracking on the constraint violation keeps the nonlinear kinematics in check.
            let mut step = 1.0;
            let before = norm(&c);
            loop {
                let trial: Vec<f64> = (0..nv)
                    .map(|i| v[i] + step * (eps[i] + target[i] - v[i]))
                    .collect();
                let (ct, at) = self.constraints(&trial)?;
                if norm(&ct) < before || step < 1e-3 {
                    v = trial;
                    c = ct;
                    a = at;
                    break;
                }
                step *= 0.5;
            }
        }
        if norm(&c) < 1e-6 {
            Ok(v)
        } else {
            Err(Error::numerical(format!(
                "the via-point controller did not meet its constraints (violation {:.2e}); are the via-points and target reachable?",
                norm(&c)
            )))
        }
    }
}

/// Smooth control noise: per joint, Gaussian bumps of width `width` every
/// `width` seconds with N(0, 1) amplitudes, normalised so that every sample has
/// standard deviation `sd`.
fn smooth_noise(n: usize, dof: usize, dt: f64, sd: f64, width: f64, rng: &mut Rng) -> Vec<f64> {
    let duration = n as f64 * dt;
    let nb = (duration / width).ceil() as usize + 3;
    let centres: Vec<f64> = (0..nb).map(|b| (b as f64 - 1.0) * width).collect();
    let amps: Vec<_> = (0..dof).map(|_| randn_vector(nb, rng)).collect();
    let mut out = vec![0.0; n * dof];
    for k in 0..n {
        let t = (k as f64 + 0.5) * dt;
        let phi: Vec<f64> = centres
            .iter()
            .map(|c| (-(t - c).powi(2) / (2.0 * width * width)).exp())
            .collect();
        let norm = phi.iter().map(|p| p * p).sum::<f64>().sqrt();
        for i in 0..dof {
            let s: f64 = phi.iter().zip(amps[i].iter()).map(|(p, a)| p * a).sum();
            out[k * dof + i] = sd * s / norm;
        }
    }
    out
}

/// `n` demonstrations of the via-point task by the stochastic optimal
/// controller (see the module text). The task space is the x–y plane of the
/// robot's base frame.
pub fn via_point_demos(
    robot: &Robot,
    spec: &ViaPointSpec,
    n: usize,
    rng: &mut Rng,
) -> Result<Vec<Trajectory>> {
    if n == 0 {
        return Err(Error::invalid(
            "via_point_demos needs n >= 1 demonstrations, got 0",
        ));
    }
    if !(spec.duration.is_finite() && spec.duration > 0.0 && spec.dt.is_finite() && spec.dt > 0.0) {
        return Err(Error::invalid(format!(
            "duration and dt must be positive, got {} and {}",
            spec.duration, spec.dt
        )));
    }
    let steps = (spec.duration / spec.dt).round() as usize;
    if !(2..=100_000).contains(&steps) {
        return Err(Error::invalid(format!(
            "duration / dt must give between 2 and 100000 steps, got {steps}"
        )));
    }
    if !(spec.noise.is_finite() && spec.noise >= 0.0) {
        return Err(Error::invalid(format!(
            "noise must be a non-negative number, got {}",
            spec.noise
        )));
    }
    if !(spec.noise_width.is_finite() && spec.noise_width > 0.0) {
        return Err(Error::invalid(format!(
            "noise_width must be positive, got {}",
            spec.noise_width
        )));
    }
    let dt = spec.duration / steps as f64;
    // The noise is a sum of Gaussian bumps `noise_width` apart: narrower than
    // one time step it is white noise at this resolution, and the number of
    // bumps (duration / width) would grow without bound.
    if spec.noise_width < dt {
        return Err(Error::invalid(format!(
            "noise_width must be at least the time step dt = {dt} s (the noise's correlation time), got {}",
            spec.noise_width
        )));
    }
    let dof = robot.dof();
    let q0 = spec
        .q0
        .clone()
        .unwrap_or_else(|| ViaPointSpec::default_q0(dof));
    if q0.len() != dof || q0.iter().any(|x| !x.is_finite()) {
        return Err(Error::invalid(format!(
            "q0 must hold {dof} finite joint angles, got {} entries",
            q0.len()
        )));
    }
    let mut points = Vec::new();
    for (t, p) in &spec.via {
        if !(t.is_finite() && *t > 0.0 && *t <= spec.duration) {
            return Err(Error::invalid(format!(
                "a via-point time must lie in (0, {}], got {t}",
                spec.duration
            )));
        }
        if p.iter().any(|x| !x.is_finite()) {
            return Err(Error::invalid("a via-point contains NaN or infinity"));
        }
        points.push((((t / dt).round() as usize).max(1), *p));
    }
    if spec.target.iter().any(|x| !x.is_finite()) {
        return Err(Error::invalid("the target contains NaN or infinity"));
    }
    points.push((steps, spec.target));
    let prob = Problem {
        robot,
        q0,
        n: steps,
        dof,
        dt,
        points,
    };
    let times: Vec<f64> = (0..=steps).map(|k| k as f64 * dt).collect();
    (0..n)
        .map(|_| {
            let eps = smooth_noise(steps, dof, dt, spec.noise, spec.noise_width, rng);
            let v = prob.solve(&eps)?;
            let (qs, _) = prob.integrate(&v);
            let pos = Matrix::from_fn(steps + 1, dof, |k, i| qs[k][i]);
            Trajectory::with_velocities(times.clone(), pos, Some(prob.velocities(&v)))
        })
        .collect()
}
