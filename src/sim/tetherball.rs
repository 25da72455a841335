//! The tetherball world: a vertical pole, a ball on a string that hangs from the
//! ceiling beside it, and a racket that is a kinematic body driven along given
//! poses (the task computes them from the Barrett WAM's forward kinematics).
//!
//! The string is a chain of short capsules joined by ball-and-socket (impulse)
//! joints, rooted at the ceiling, so it wraps around the pole by contact, not
//! by a distance rule. Impulse joints are 20× cheaper here than rapier's
//! reduced-coordinate multibodies; with a string of 0.1 kg and 12 solver
//! iterations it stretches by less than 2 % even at 8 m/s (tested).
//! Frame: z up, the pole's axis is the z axis through the origin. The pole ends
//! below the ceiling; the string is anchored to the ceiling at (anchor_offset,
//! 0, ceiling), just above the pole, runs past the pole's top edge and down its
//! side, and the ball starts beside the pole on the +x side (as a tetherball
//! hangs). A tangential hit makes the string wrap around the pole. The winding angle φ(t) is the
//! unwrapped azimuth of the ball about the pole's axis; φ > 0 is anticlockwise
//! seen from above.

use super::physics::{poses_finite, BodyId, BodySpec, Motion, Part, Shape, Tool, World};
use crate::error::{Error, Result};
use nalgebra::{Isometry3, Point3, Vector3};

/// Scene options of the tetherball setup (SI units).
#[derive(Clone, Debug, PartialEq)]
pub struct TetherScene {
    /// Simulation time step (s).
    pub dt: f64,
    /// How long one rollout is simulated (s).
    pub duration: f64,
    /// Pole radius (m).
    pub pole_radius: f64,
    /// Height of the pole's top above the floor (m).
    pub pole_height: f64,
    /// Height of the ceiling above the floor (m).
    pub ceiling: f64,
    /// Horizontal distance of the string's ceiling anchor from the pole's axis (m),
    /// in [0, pole_radius + ball_radius).
    pub anchor_offset: f64,
    /// Length of the string (m).
    pub string_length: f64,
    /// Number of segments of the string.
    pub segments: usize,
    /// Total mass of the string (kg).
    pub string_mass: f64,
    /// Radius of the string's capsules (m).
    pub string_radius: f64,
    /// Ball radius (m).
    pub ball_radius: f64,
    /// Ball mass (kg).
    pub ball_mass: f64,
    /// Restitution of ball–racket contacts.
    pub restitution: f64,
    /// Air drag as linear damping (1/s) on ball and string.
    pub damping: f64,
    /// Gravity g (m/s²).
    pub gravity: f64,
    /// Rapier solver iterations per step.
    pub solver_iterations: usize,
}

impl Default for TetherScene {
    fn default() -> Self {
        TetherScene {
            dt: 1.0 / 200.0,
            duration: 3.0,
            pole_radius: 0.03,
            ceiling: 2.0,
            pole_height: 1.6,
            anchor_offset: 0.0,
            string_length: 1.1,
            segments: 10,
            string_mass: 0.1,
            string_radius: 0.006,
            ball_radius: 0.07,
            ball_mass: 0.25,
            restitution: 0.5,
            damping: 0.05,
            gravity: 9.81,
            solver_iterations: 12,
        }
    }
}

impl TetherScene {
    /// Check that every option is physically meaningful.
    pub fn validate(&self) -> Result<()> {
        let pos = [
            ("dt", self.dt),
            ("duration", self.duration),
            ("pole_radius", self.pole_radius),
            ("ceiling", self.ceiling),
            ("pole_height", self.pole_height),
            ("string_length", self.string_length),
            ("string_mass", self.string_mass),
            ("string_radius", self.string_radius),
            ("ball_radius", self.ball_radius),
            ("ball_mass", self.ball_mass),
            ("gravity", self.gravity),
        ];
        for (name, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(format!(
                    "tetherball scene option `{name}` must be a positive number, got {v}"
                )));
            }
        }
        if self.dt > 0.02 {
            return Err(Error::invalid(format!(
                "tetherball scene option `dt` must be at most 0.02 s, got {}",
                self.dt
            )));
        }
        if !(2..=60).contains(&self.segments) {
            return Err(Error::invalid(format!(
                "tetherball scene option `segments` must be between 2 and 60, got {}",
                self.segments
            )));
        }
        let hi = self.pole_radius + self.ball_radius;
        if !(self.anchor_offset >= 0.0 && self.anchor_offset < hi) {
            return Err(Error::invalid(format!(
                "tetherball scene option `anchor_offset` must lie in [0, pole_radius + ball_radius) = [0, {hi:.3}) m, got {}",
                self.anchor_offset
            )));
        }
        if !(self.pole_height < self.ceiling - 0.05
            && self.ceiling - self.pole_height < 0.7 * self.string_length)
        {
            return Err(Error::invalid(format!(
                "tetherball: the pole's top ({} m) must lie below the ceiling ({} m) by at least 0.05 m and by less than 0.7 string_length",
                self.pole_height, self.ceiling
            )));
        }
        if self.string_length + self.ball_radius >= self.ceiling {
            return Err(Error::invalid(format!(
                "tetherball: string_length + ball_radius ({:.3} m) must be less than the ceiling height {} m",
                self.string_length + self.ball_radius,
                self.ceiling
            )));
        }
        if !(0.0..=1.0).contains(&self.restitution) || self.damping.is_nan() || self.damping < 0.0 {
            return Err(Error::invalid(
                "tetherball scene options: `restitution` must lie in [0, 1] and `damping` be ≥ 0",
            ));
        }
        Ok(())
    }

    /// The string's ceiling anchor.
    pub fn anchor(&self) -> Vector3<f64> {
        Vector3::new(self.anchor_offset, 0.0, self.ceiling)
    }

    /// Where the ball's centre starts: on +x at string_length + ball_radius from
    /// the anchor, as close to the pole as lets the straight string clear the
    /// pole's top edge by 2 mm (it then settles against the pole).
    pub fn ball_rest(&self) -> Vector3<f64> {
        let reach = self.string_length + self.ball_radius;
        let clear = self.pole_radius + self.string_radius + 0.002;
        let drop_top = self.ceiling - self.pole_height;
        let mut rho = self.pole_radius + self.ball_radius + 0.002;
        for _ in 0..500 {
            let h = rho - self.anchor_offset;
            let drop = (reach * reach - h * h).max(1e-9).sqrt();
            if self.anchor_offset + h * drop_top / drop >= clear {
                break;
            }
            rho += 0.001;
        }
        let h = rho - self.anchor_offset;
        Vector3::new(
            rho,
            0.0,
            self.ceiling - (reach * reach - h * h).max(0.0).sqrt(),
        )
    }
}

/// What one rollout produced.
#[derive(Clone, Debug, PartialEq)]
pub struct TetherRun {
    /// Sample times (s).
    pub times: Vec<f64>,
    /// Ball centre per time.
    pub ball: Vec<Vector3<f64>>,
    /// Unwrapped winding angle φ of the ball about the pole (rad) per time.
    pub winding: Vec<f64>,
    /// Racket tip per time (empty without a racket).
    pub racket: Vec<Vector3<f64>>,
    /// Time of the first racket–ball contact.
    pub hit: Option<f64>,
}

impl TetherRun {
    /// Total winding φ(T) − φ(0) (rad); positive = anticlockwise from above.
    pub fn total_winding(&self) -> f64 {
        match (self.winding.first(), self.winding.last()) {
            (Some(a), Some(b)) => b - a,
            _ => 0.0,
        }
    }

    /// Mean winding speed after the hit, (φ(T) − φ(t_hit)) / (T − t_hit) (rad/s);
    /// 0 if the ball was never hit.
    pub fn winding_speed(&self) -> f64 {
        let Some(h) = self.hit else {
            return 0.0;
        };
        let k = self.times.iter().position(|&t| t >= h).unwrap_or(0);
        let n = self.times.len() - 1;
        if n <= k {
            return 0.0;
        }
        (self.winding[n] - self.winding[k]) / (self.times[n] - self.times[k])
    }
}

/// Simulate one rollout: the racket follows `racket_poses` (pose at the end of
/// step k), then holds its last pose; without a racket the ball starts with
/// `ball_vel` (for physics tests).
pub fn simulate(
    scene: &TetherScene,
    racket: Option<(&Tool, &[Isometry3<f64>])>,
    ball_vel: &Vector3<f64>,
) -> Result<TetherRun> {
    scene.validate()?;
    if !ball_vel.iter().all(|x| x.is_finite()) {
        return Err(Error::invalid(
            "tetherball: the ball's velocity must be finite",
        ));
    }
    if let Some((_, poses)) = racket {
        if !poses_finite(poses) {
            return Err(Error::invalid(
                "tetherball: the racket's poses contain NaN or infinity",
            ));
        }
    }
    let mut w = World::new(
        scene.dt,
        Vector3::new(0.0, 0.0, -scene.gravity),
        scene.solver_iterations,
    );
    // The pole, from the floor to below the ceiling.
    w.add(
        &BodySpec::new(
            Motion::Fixed,
            Isometry3::translation(0.0, 0.0, scene.pole_height / 2.0),
        )
        .part(
            Part::new(Shape::Cylinder {
                half_height: scene.pole_height / 2.0,
                radius: scene.pole_radius,
            })
            .friction(0.2),
        ),
    );
    let anchor = scene.anchor();
    let rest = scene.ball_rest();
    // Every link's local +z points up the string, towards the anchor.
    let down = (rest - anchor).normalize();
    let tilt = nalgebra::UnitQuaternion::rotation_between(&Vector3::z(), &(-down))
        .unwrap_or_else(nalgebra::UnitQuaternion::identity);
    let at = |c: Vector3<f64>| Isometry3::from_parts(nalgebra::Translation3::from(c), tilt);
    let root = w.add(&BodySpec::new(Motion::Fixed, at(anchor)));
    let l = scene.string_length / scene.segments as f64;
    let half = (l / 2.0 - scene.string_radius).max(l / 8.0);
    let seg_mass = scene.string_mass / scene.segments as f64;
    let mut parent: BodyId = root;
    let mut parent_anchor = Vector3::zeros();
    for i in 0..scene.segments {
        let c = anchor + down * (l * (i as f64 + 0.5));
        let seg = w.add(
            &BodySpec::new(Motion::Dynamic, at(c))
                .part(
                    Part::new(Shape::Capsule {
                        a: Vector3::new(0.0, 0.0, -half),
                        b: Vector3::new(0.0, 0.0, half),
                        radius: scene.string_radius,
                    })
                    .friction(0.3)
                    .mass(seg_mass),
                )
                .damping(scene.damping, scene.damping),
        );
        w.spherical_joint(parent, parent_anchor, seg, Vector3::new(0.0, 0.0, l / 2.0));
        parent = seg;
        parent_anchor = Vector3::new(0.0, 0.0, -l / 2.0);
    }
    let ball = w.add(
        &BodySpec::new(Motion::Dynamic, at(rest))
            .part(
                Part::new(Shape::Ball {
                    radius: scene.ball_radius,
                })
                .friction(0.3)
                .restitution(scene.restitution)
                .mass(scene.ball_mass),
            )
            .damping(scene.damping, scene.damping),
    );
    w.spherical_joint(
        parent,
        parent_anchor,
        ball,
        Vector3::new(0.0, 0.0, scene.ball_radius),
    );
    // Give the ball its initial velocity as an impulse m Δv spread over the
    // first step (the joints then act on it at once).
    let kick = ball_vel * (scene.ball_mass / scene.dt);
    let racket_body = racket.map(|(tool, poses)| {
        let start = poses.first().copied().unwrap_or_else(Isometry3::identity);
        let mut spec = BodySpec::new(Motion::Kinematic, start).soft_ccd(10.0 * scene.dt);
        for p in &tool.parts {
            spec = spec.part(p.clone());
        }
        (w.add(&spec), tool, poses)
    });
    let tip_of = |w: &World| match &racket_body {
        Some((id, t, _)) => (w.pose(*id) * Point3::from(t.tip)).coords,
        None => Vector3::zeros(),
    };
    let azimuth = |p: &Vector3<f64>| p.y.atan2(p.x);
    let p0 = w.position(ball);
    let mut run = TetherRun {
        times: vec![0.0],
        ball: vec![p0],
        winding: vec![azimuth(&p0)],
        racket: if racket_body.is_some() {
            vec![tip_of(&w)]
        } else {
            Vec::new()
        },
        hit: if racket_body.is_none() && ball_vel.norm() > 0.0 {
            Some(0.0)
        } else {
            None
        },
    };
    let steps = (scene.duration / scene.dt).round() as usize;
    for k in 0..steps {
        if let Some((id, _, poses)) = &racket_body {
            if let Some(p) = poses.get(k) {
                w.set_kinematic_target(*id, p);
            }
        }
        if k == 0 && kick.norm() > 0.0 {
            w.add_force(ball, &kick);
        }
        w.step();
        if k == 0 {
            w.clear_force(ball);
        }
        let p = w.position(ball);
        // Unwrap: add the smallest turn that takes the last angle to the new azimuth.
        let last = run.winding[run.winding.len() - 1];
        run.winding.push(last + wrap_pi(azimuth(&p) - last));
        run.times.push(w.time());
        run.ball.push(p);
        if let Some((id, _, _)) = &racket_body {
            run.racket.push(tip_of(&w));
            if run.hit.is_none() && w.touching(*id, ball) {
                run.hit = Some(w.time());
            }
        }
    }
    if run.ball.iter().any(|p| !p.iter().all(|x| x.is_finite())) {
        return Err(Error::numerical(
            "tetherball: the simulation produced a non-finite ball position",
        ));
    }
    Ok(run)
}

/// An angle difference brought into [−π, π).
fn wrap_pi(d: f64) -> f64 {
    use std::f64::consts::PI;
    (d + PI).rem_euclid(2.0 * PI) - PI
}
