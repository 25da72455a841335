//! The robot-hockey world: a flat field with friction, a control puck and a
//! target puck (cylinders that slide until friction stops them) and a stick that
//! is a kinematic body driven along given poses (the task computes them from the
//! arm's forward kinematics). Contacts stick ↔ puck ↔ puck are rapier's, not
//! scripted; the fast bodies use continuous collision detection.
//!
//! Frame: the robot base is the origin, z up, the field's surface is z = 0.
//! One [`simulate`] call builds a fresh world, runs the stick's poses, lets the
//! pucks slide until both rest (speed below `rest_speed` for `rest_steps`
//! steps) or `max_time` passes, and returns the sampled paths.

use super::physics::{poses_finite, BodySpec, Motion, Part, Shape, Tool, World};
use crate::error::{Error, Result};
use nalgebra::{Isometry3, Point3, Vector2, Vector3};

/// Scene options of the hockey field (SI units).
#[derive(Clone, Debug, PartialEq)]
pub struct HockeyScene {
    /// Simulation time step (s).
    pub dt: f64,
    /// Coulomb friction μ between pucks and field (both colliders get μ, so the
    /// averaged coefficient is μ): a free puck slows at μ g.
    pub friction: f64,
    /// Restitution e of puck–puck and puck–stick contacts.
    pub restitution: f64,
    /// Puck radius (m); an ice-hockey puck is 0.038 m.
    pub puck_radius: f64,
    /// Puck height (m); an ice-hockey puck is 0.025 m.
    pub puck_height: f64,
    /// Mass of the control puck (kg); an ice-hockey puck is 0.17 kg.
    pub control_mass: f64,
    /// Mass of the target puck (kg).
    pub target_mass: f64,
    /// Gravity g (m/s²).
    pub gravity: f64,
    /// A puck slower than this (m/s) counts as resting.
    pub rest_speed: f64,
    /// Both pucks must rest this many consecutive steps to stop the simulation.
    pub rest_steps: usize,
    /// Hard time limit of one strike (s).
    pub max_time: f64,
    /// Rapier solver iterations per step.
    pub solver_iterations: usize,
}

impl Default for HockeyScene {
    fn default() -> Self {
        HockeyScene {
            dt: 0.01,
            friction: 0.05,
            restitution: 0.6,
            puck_radius: 0.04,
            puck_height: 0.025,
            control_mass: 0.17,
            target_mass: 0.17,
            gravity: 9.81,
            rest_speed: 0.01,
            rest_steps: 5,
            max_time: 8.0,
            solver_iterations: 4,
        }
    }
}

impl HockeyScene {
    /// Check that every option is physically meaningful.
    pub fn validate(&self) -> Result<()> {
        let pos = [
            ("dt", self.dt),
            ("friction", self.friction),
            ("puck_radius", self.puck_radius),
            ("puck_height", self.puck_height),
            ("control_mass", self.control_mass),
            ("target_mass", self.target_mass),
            ("gravity", self.gravity),
            ("rest_speed", self.rest_speed),
            ("max_time", self.max_time),
        ];
        for (name, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(format!(
                    "hockey scene option `{name}` must be a positive number, got {v}"
                )));
            }
        }
        if !(0.0..=1.0).contains(&self.restitution) {
            return Err(Error::invalid(format!(
                "hockey scene option `restitution` must lie in [0, 1], got {}",
                self.restitution
            )));
        }
        if self.dt > 0.05 {
            return Err(Error::invalid(format!(
                "hockey scene option `dt` must be at most 0.05 s for stable contacts, got {}",
                self.dt
            )));
        }
        Ok(())
    }

    /// The height of a puck's centre above the field.
    pub fn puck_z(&self) -> f64 {
        self.puck_height / 2.0
    }
}

/// The stick: a [`Tool`] carried by the KUKA's flange.
pub type Stick = Tool;

/// What one strike produced: paths sampled every step (rows t, x, y) and facts.
#[derive(Clone, Debug, PartialEq)]
pub struct HockeyRun {
    /// Times (s), one per recorded state (the first is 0).
    pub times: Vec<f64>,
    /// Control-puck positions (x, y).
    pub control: Vec<Vector2<f64>>,
    /// Target-puck positions (x, y); empty if there was no target puck.
    pub target: Vec<Vector2<f64>>,
    /// Stick tip positions (x, y, z).
    pub stick: Vec<Vector3<f64>>,
    /// Time of the first stick–control-puck contact.
    pub stick_hit: Option<f64>,
    /// Time of the first control–target contact.
    pub puck_hit: Option<f64>,
    /// True if both pucks came to rest before `max_time`.
    pub rested: bool,
}

impl HockeyRun {
    /// The target puck's final position, if there is one.
    pub fn target_final(&self) -> Option<Vector2<f64>> {
        self.target.last().copied()
    }
    /// The control puck's final position.
    pub fn control_final(&self) -> Vector2<f64> {
        self.control.last().copied().unwrap_or_else(Vector2::zeros)
    }
}

/// Build the field and the pucks; returns (world, control, target).
fn build(
    scene: &HockeyScene,
    control_xy: &Vector2<f64>,
    target_xy: Option<&Vector2<f64>>,
) -> (
    World,
    super::physics::BodyId,
    Option<super::physics::BodyId>,
) {
    let mut w = World::new(
        scene.dt,
        Vector3::new(0.0, 0.0, -scene.gravity),
        scene.solver_iterations,
    );
    // The field: a 20 m × 20 m slab whose top face is z = 0.
    w.add(
        &BodySpec::new(Motion::Fixed, Isometry3::translation(0.0, 0.0, -0.05)).part(
            Part::new(Shape::Cuboid {
                half: Vector3::new(10.0, 10.0, 0.05),
            })
            .friction(scene.friction),
        ),
    );
    let puck = |xy: &Vector2<f64>, mass: f64| {
        // Only the spin about z is free: a struck puck slides flat, it does not tip.
        BodySpec::new(
            Motion::Dynamic,
            Isometry3::translation(xy.x, xy.y, scene.puck_z()),
        )
        .part(
            Part::new(Shape::Cylinder {
                half_height: scene.puck_height / 2.0,
                radius: scene.puck_radius,
            })
            .friction(scene.friction)
            .restitution(scene.restitution)
            .mass(mass),
        )
        .ccd(true)
        .soft_ccd(10.0 * scene.dt)
        .rotations(false, false, true)
    };
    let control = w.add(&puck(control_xy, scene.control_mass));
    let target = target_xy.map(|t| w.add(&puck(t, scene.target_mass)));
    (w, control, target)
}

fn xy(v: Vector3<f64>) -> Vector2<f64> {
    Vector2::new(v.x, v.y)
}

/// Simulate one strike: the stick follows `stick_poses` (the pose at the end of
/// step k, k = 0, 1, ...), then holds its last pose while the pucks slide until
/// they rest or `scene.max_time` passes. Without a stick (`None`) the pucks just
/// slide from their initial velocities (`control_vel`, for physics tests).
pub fn simulate(
    scene: &HockeyScene,
    control_xy: &Vector2<f64>,
    target_xy: Option<&Vector2<f64>>,
    stick: Option<(&Stick, &[Isometry3<f64>])>,
    control_vel: &Vector2<f64>,
) -> Result<HockeyRun> {
    scene.validate()?;
    let finite = |v: &Vector2<f64>| v.iter().all(|x| x.is_finite());
    if !finite(control_xy) || !target_xy.is_none_or(finite) || !finite(control_vel) {
        return Err(Error::invalid(
            "hockey: puck positions and velocities must be finite numbers",
        ));
    }
    if let Some((_, poses)) = stick {
        if !poses_finite(poses) {
            return Err(Error::invalid(
                "hockey: the stick's poses contain NaN or infinity",
            ));
        }
    }
    let (mut w, control, target) = build(scene, control_xy, target_xy);
    w.set_velocity(control, &Vector3::new(control_vel.x, control_vel.y, 0.0));
    let stick_body = stick.map(|(s, poses)| {
        let start = poses.first().copied().unwrap_or_else(Isometry3::identity);
        // Swept CCD does not cover kinematic bodies: predict contacts along the
        // stick's path instead, as far as it may move in one step (10 m/s).
        let mut spec = BodySpec::new(Motion::Kinematic, start)
            .ccd(true)
            .soft_ccd(10.0 * scene.dt);
        for p in &s.parts {
            spec = spec.part(p.clone());
        }
        (w.add(&spec), s, poses)
    });
    let tip_of = |w: &World| -> Vector3<f64> {
        match &stick_body {
            Some((id, s, _)) => (w.pose(*id) * Point3::from(s.tip)).coords,
            None => Vector3::zeros(),
        }
    };
    let mut run = HockeyRun {
        times: vec![0.0],
        control: vec![xy(w.position(control))],
        target: target.map(|t| vec![xy(w.position(t))]).unwrap_or_default(),
        stick: if stick_body.is_some() {
            vec![tip_of(&w)]
        } else {
            Vec::new()
        },
        stick_hit: None,
        puck_hit: None,
        rested: false,
    };
    let n_poses = stick_body.as_ref().map(|(_, _, p)| p.len()).unwrap_or(0);
    let max_steps = ((scene.max_time / scene.dt).ceil() as usize).max(n_poses + 1);
    let mut quiet = 0usize;
    for k in 0..max_steps {
        if let Some((id, _, poses)) = &stick_body {
            if let Some(p) = poses.get(k) {
                w.set_kinematic_target(*id, p);
            }
        }
        w.step();
        let t = w.time();
        run.times.push(t);
        run.control.push(xy(w.position(control)));
        if let Some(tg) = target {
            run.target.push(xy(w.position(tg)));
            if run.puck_hit.is_none() && w.touching(control, tg) {
                run.puck_hit = Some(t);
            }
        }
        if let Some((id, _, _)) = &stick_body {
            run.stick.push(tip_of(&w));
            if run.stick_hit.is_none() && w.touching(*id, control) {
                run.stick_hit = Some(t);
            }
        }
        let speed = |id| xy(w.velocity(id)).norm();
        let resting = speed(control) < scene.rest_speed
            && target.is_none_or(|tg| speed(tg) < scene.rest_speed);
        quiet = if resting { quiet + 1 } else { 0 };
        if k + 1 >= n_poses && quiet >= scene.rest_steps {
            run.rested = true;
            break;
        }
    }
    let bad = run
        .control
        .iter()
        .chain(run.target.iter())
        .any(|p| !p.iter().all(|x| x.is_finite()));
    if bad {
        return Err(Error::numerical(
            "hockey: the simulation produced a non-finite puck position",
        ));
    }
    Ok(run)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scene_rejects_bad_options() {
        let s = HockeyScene {
            friction: -0.1,
            ..Default::default()
        };
        assert!(s.validate().unwrap_err().to_string().contains("friction"));
        let s = HockeyScene {
            restitution: 1.5,
            ..Default::default()
        };
        assert!(s.validate().is_err());
    }
}
