//! Inverse kinematics of a [`Robot`] for the end-effector position: damped
//! least squares with Levenberg–Marquardt damping, an active set for joints
//! at their limits, and a null-space drift towards the middle of the ranges.

use super::Robot;
use crate::error::{Error, Result};
use crate::math::Matrix;
use nalgebra::Vector3;

/// Options of [`Robot::ik`].
#[derive(Clone, Debug, PartialEq)]
pub struct IkOptions {
    /// Stop when the position error is below this (metres).
    pub tolerance: f64,
    /// Give up after this many iterations.
    pub max_iterations: usize,
    /// Initial damping λ of the damped least-squares step (adapted as in
    /// Levenberg–Marquardt: shrunk after a good step, grown after a bad one).
    pub damping: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            tolerance: 1e-5,
            max_iterations: 500,
            damping: 1e-2,
        }
    }
}

/// What [`Robot::ik`] found.
#[derive(Clone, Debug, PartialEq)]
pub struct IkResult {
    /// The joint angles (always within the joint limits).
    pub q: Vec<f64>,
    /// The remaining end-effector position error ‖fk(q) − target‖ (metres).
    pub error: f64,
    /// True when `error` is below the tolerance.
    pub converged: bool,
    /// Iterations used.
    pub iterations: usize,
}

impl Robot {
    /// Clamp q into the joint limits.
    pub fn clamp(&self, q: &mut [f64]) {
        for (x, (lo, hi)) in q.iter_mut().zip(&self.limits) {
            *x = x.clamp(*lo, *hi);
        }
    }

    /// Inverse kinematics for the end-effector position: damped least squares
    /// Δq = Jᵀ(J Jᵀ + λ²I)⁻¹ e with Levenberg–Marquardt adaptation of λ, each
    /// iterate clamped into the joint limits. An unreachable target is not an
    /// error: the result says `converged: false` and how far it stayed.
    pub fn ik(&self, target: &Vector3<f64>, q0: &[f64], opts: &IkOptions) -> Result<IkResult> {
        self.check_q(q0)?;
        if target.iter().any(|x| !x.is_finite()) {
            return Err(Error::invalid("the IK target contains NaN or infinity"));
        }
        if !(opts.tolerance > 0.0 && opts.damping > 0.0) {
            return Err(Error::invalid(format!(
                "IK tolerance and damping must be positive, got {} and {}",
                opts.tolerance, opts.damping
            )));
        }
        let mut q = q0.to_vec();
        self.clamp(&mut q);
        let mut e = target - self.fk(&q)?;
        let mut err = e.norm();
        let mut lambda = opts.damping;
        let mut it = 0;
        while it < opts.max_iterations && err > opts.tolerance {
            it += 1;
            let jac = self.jacobian(&q)?;
            let mut jl = jac.rows(0, 3).into_owned();
            let ev = Matrix::from_column_slice(3, 1, e.as_slice());
            // Active set: a joint at a limit whose step would push it outwards is
            // frozen (its column zeroed) and the step re-solved, so clamping does
            // not stall the other joints.
            let mut dq = Matrix::zeros(self.dof(), 1);
            let mut solved = false;
            for _ in 0..=self.dof() {
                let a = &jl * jl.transpose() + Matrix::identity(3, 3) * (lambda * lambda);
                let Some(chol) = a.cholesky() else {
                    break;
                };
                dq = jl.transpose() * chol.solve(&ev);
                // Secondary task in the null space of J, (I − Jᵀ(JJᵀ+λ²I)⁻¹J)·κ(q_c − q):
                // drift towards the middle of the joint ranges, which keeps the
                // chain away from folded, limit-bound local minima.
                let null =
                    Matrix::identity(self.dof(), self.dof()) - jl.transpose() * chol.solve(&jl);
                let centre = Matrix::from_fn(self.dof(), 1, |i, _| {
                    let (lo, hi) = self.limits[i];
                    let c = if lo.is_finite() && hi.is_finite() {
                        0.5 * (lo + hi)
                    } else {
                        0.0
                    };
                    if jl.column(i).amax() > 0.0 {
                        0.1 * (c - q[i])
                    } else {
                        0.0
                    }
                });
                dq += null * centre;
                // Trust region: at most 0.3 rad (or m) per joint per iteration.
                let big = dq.amax();
                if big > 0.3 {
                    dq *= 0.3 / big;
                }
                solved = true;
                let mut frozen = false;
                for i in 0..self.dof() {
                    let (lo, hi) = self.limits[i];
                    let blocked = (q[i] <= lo && dq[i] < 0.0) || (q[i] >= hi && dq[i] > 0.0);
                    if blocked && jl.column(i).amax() > 0.0 {
                        jl.column_mut(i).fill(0.0);
                        frozen = true;
                    }
                }
                if !frozen {
                    break;
                }
            }
            if !solved {
                lambda *= 10.0;
                continue;
            }
            let mut q_new: Vec<f64> = q.iter().zip(dq.iter()).map(|(a, b)| a + b).collect();
            self.clamp(&mut q_new);
            let e_new = target - self.fk(&q_new)?;
            if e_new.norm() < err {
                q = q_new;
                e = e_new;
                err = e.norm();
                lambda = (lambda * 0.5).max(1e-6);
            } else {
                lambda *= 4.0;
                if lambda > 1e6 {
                    break;
                }
            }
        }
        Ok(IkResult {
            q,
            error: err,
            converged: err <= opts.tolerance,
            iterations: it,
        })
    }
}
