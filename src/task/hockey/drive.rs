//! Executing a joint movement on the robot as the hockey tasks do: the URDF's
//! velocity limits (a rate limiter on the commanded posture), its position
//! limits (clamping), a braking continuation after a movement that ends moving
//! (a final-velocity DMP), and a floor the tool cannot pass below (the blade on
//! the ice). Everything is counted in the [`ArmPath`] so tasks can report it.

use super::arm::{Arm, ArmPath, Drive, Floor};
use crate::error::{Error, Result};
use crate::primitives::trajectory::Trajectory;
use nalgebra::{Point3, Vector3};

impl Arm {
    /// Execute `traj` (sampled every `drive.dt` from its first time, with its
    /// velocities) step by step: each commanded posture q_k is limited to
    /// |q_k − q_{k−1}| ≤ q̇_max dt per joint (the arm cannot move faster than
    /// the URDF allows; it lags and catches up), clamped into the position
    /// limits, and — with a floor — lifted onto the surface. After the last
    /// sample the arm does not stop dead: it continues with the movement's end
    /// velocity v_T and decelerates at the constant rate v_T / T_b to rest,
    /// T_b = `brake_time`, shortened to 2 d_j / |v_j| if joint j would
    /// otherwise pass its limit (d_j = distance to the limit it moves towards);
    /// all joints stop together, so the joint-space direction of motion is kept.
    pub fn drive(&self, traj: &Trajectory, drive: &Drive) -> Result<ArmPath> {
        let dof = self.robot.dof();
        if traj.dof() != dof {
            return Err(Error::invalid(format!(
                "the movement has {} joints but the robot {} has {dof}",
                traj.dof(),
                self.robot.name()
            )));
        }
        if !(drive.dt.is_finite() && drive.dt > 0.0 && drive.brake_time >= 0.0) {
            return Err(Error::invalid(format!(
                "arm drive: dt must be positive and brake_time non-negative, got {} and {}",
                drive.dt, drive.brake_time
            )));
        }
        let limits = self.robot.limits();
        let vmax = self.robot.velocity_limits();
        let pos = traj.positions();
        let m = pos.nrows();
        let q_end: Vec<f64> = pos.row(m - 1).iter().copied().collect();
        let v_end: Vec<f64> = traj.velocities().row(m - 1).iter().copied().collect();
        // Braking time: T_b, shortened so that each joint stops within its limits.
        let mut tb = drive.brake_time;
        for j in 0..dof {
            let v = v_end[j];
            let room = if v > 0.0 {
                limits[j].1 - q_end[j]
            } else {
                q_end[j] - limits[j].0
            };
            if v != 0.0 && 0.5 * v.abs() * tb > room {
                tb = (2.0 * room.max(0.0) / v.abs()).min(tb);
            }
        }
        let n_brake = if v_end.iter().all(|v| *v == 0.0) {
            0
        } else {
            (tb / drive.dt).ceil() as usize
        };
        let brake = |s: f64, j: usize| {
            let s = s.min(tb);
            let a = if tb > 0.0 { v_end[j] / tb } else { 0.0 };
            q_end[j] + v_end[j] * s - 0.5 * a * s * s
        };
        let n = m - 1 + n_brake;
        let mut out = ArmPath::with_capacity(n, dof);
        let mut prev: Vec<f64> = pos.row(0).iter().copied().collect();
        for k in 1..=n {
            let mut q: Vec<f64> = if k < m {
                pos.row(k).iter().copied().collect()
            } else {
                (0..dof)
                    .map(|j| brake((k - (m - 1)) as f64 * drive.dt, j))
                    .collect()
            };
            for j in 0..dof {
                let step = vmax[j] * drive.dt;
                let dq = q[j] - prev[j];
                // A relative margin: a command exactly at the limit is not "limited".
                if dq.abs() > step * (1.0 + 1e-9) {
                    out.speed_limited[j] += 1;
                    q[j] = prev[j] + step.copysign(dq);
                }
                let (lo, hi) = limits[j];
                if q[j] < lo || q[j] > hi {
                    out.clamped[j] += 1;
                    q[j] = q[j].clamp(lo, hi);
                }
            }
            if let Some(floor) = &drive.floor {
                let depth = self.onto_floor(&mut q, floor)?;
                if depth > 0.0 {
                    out.floor_steps += 1;
                    out.floor_depth = out.floor_depth.max(depth);
                }
            }
            out.poses.push(self.base * self.robot.fk_pose(&q)?);
            prev.clone_from(&q);
            out.joints.push(q);
        }
        Ok(out)
    }

    /// The lowest floor point of the tool at posture `q`: (height above the
    /// surface, the point in the base frame, the flange position in the base frame).
    fn lowest(&self, q: &[f64], floor: &Floor) -> Result<(f64, Vector3<f64>, Vector3<f64>)> {
        let f = self.robot.fk_pose(q)?;
        let up = self.base.rotation * Vector3::z();
        let mut best = (f64::INFINITY, Vector3::zeros());
        for p in &floor.points {
            let pb = (f * Point3::from(*p)).coords;
            let h = (self.base * Point3::from(pb)).coords.dot(&up) - floor.z;
            if h < best.0 {
                best = (h, pb);
            }
        }
        Ok((best.0, best.1, f.translation.vector))
    }

    /// Lift posture `q` so that no floor point lies below the surface, by the
    /// least-norm joint correction along the lowest point's vertical Jacobian
    /// row (the ice pushes the blade up; a compliant arm yields the shortest
    /// way in joint space), Gauss–Newton until the point is on the surface.
    /// Returns the depth the posture had below the surface (0 if none).
    fn onto_floor(&self, q: &mut [f64], floor: &Floor) -> Result<f64> {
        let (h0, _, _) = self.lowest(q, floor)?;
        if h0 >= 0.0 {
            return Ok(0.0);
        }
        let up = self.base.rotation.inverse() * Vector3::z();
        for _ in 0..8 {
            let (h, p, f) = self.lowest(q, floor)?;
            if h >= -1e-9 {
                break;
            }
            // ∂h/∂q_i = up · (J_v,i + J_ω,i × (p − f)).
            let jac = self.robot.jacobian(q)?;
            let r = p - f;
            let g: Vec<f64> = (0..q.len())
                .map(|i| {
                    let v = Vector3::new(jac[(0, i)], jac[(1, i)], jac[(2, i)]);
                    let w = Vector3::new(jac[(3, i)], jac[(4, i)], jac[(5, i)]);
                    up.dot(&(v + w.cross(&r)))
                })
                .collect();
            let gg: f64 = g.iter().map(|x| x * x).sum();
            if gg < 1e-12 {
                break;
            }
            for (qi, gi) in q.iter_mut().zip(&g) {
                *qi += gi * (-h) / gg;
            }
        }
        for (x, (lo, hi)) in q.iter_mut().zip(self.robot.limits()) {
            *x = x.clamp(*lo, *hi);
        }
        Ok(-h0)
    }
}
