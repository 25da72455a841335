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
    /// Physics steps per time step while the stick moves (the stick's poses
    /// are given this finely): the contact with a puck then starts within
    /// dt / substeps of the continuous time of impact.
    pub stick_substeps: usize,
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
            stick_substeps: 1,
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
        if !(1..=100).contains(&self.stick_substeps) {
            return Err(Error::invalid(format!(
                "hockey scene option `stick_substeps` must lie in [1, 100], got {}",
                self.stick_substeps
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
    /// Control-puck velocities (ẋ, ẏ), one per recorded state.
    pub control_vel: Vec<Vector2<f64>>,
    /// Target-puck positions (x, y); empty if there was no target puck.
    pub target: Vec<Vector2<f64>>,
    /// Target-puck velocities, one per recorded state (empty without a target puck).
    pub target_vel: Vec<Vector2<f64>>,
    /// Stick tip positions (x, y, z).
    pub stick: Vec<Vector3<f64>>,
    /// Time of the first stick–control-puck contact.
    pub stick_hit: Option<f64>,
    /// Time of the last physics step with a stick–control-puck contact.
    pub stick_last: Option<f64>,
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
    simulate_strike(scene, control_xy, target_xy, stick, 1, control_vel)
}

/// [`simulate`] with the stick's motion resolved finer than the recording:
/// `stick_poses` are `substeps` per time step `scene.dt` (pose k at the end of
/// physics step k of length dt / substeps), and while they last the world
/// steps at dt / substeps, so that the stick moves little per physics step and
/// its contact with a puck begins at nearly the continuous time of impact
/// (with the face's normal of that instant) instead of at the end of a coarse
/// step. States are recorded every dt; once the stick holds still the world
/// steps at dt.
pub fn simulate_strike(
    scene: &HockeyScene,
    control_xy: &Vector2<f64>,
    target_xy: Option<&Vector2<f64>>,
    stick: Option<(&Stick, &[Isometry3<f64>])>,
    substeps: usize,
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
    let sub = substeps.max(1);
    let (mut w, control, target) = build(scene, control_xy, target_xy);
    w.set_velocity(control, &Vector3::new(control_vel.x, control_vel.y, 0.0));
    let h = scene.dt / sub as f64;
    let stick_body = stick.map(|(s, poses)| {
        let start = poses.first().copied().unwrap_or_else(Isometry3::identity);
        // Swept CCD does not cover kinematic bodies: predict contacts along the
        // stick's path instead, as far as it may move in one step (10 m/s).
        let mut spec = BodySpec::new(Motion::Kinematic, start)
            .ccd(true)
            .soft_ccd(10.0 * h);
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
    let vel = |w: &World, id| xy(w.velocity(id));
    let mut run = HockeyRun {
        times: vec![0.0],
        control: vec![xy(w.position(control))],
        control_vel: vec![vel(&w, control)],
        target: target.map(|t| vec![xy(w.position(t))]).unwrap_or_default(),
        target_vel: target.map(|t| vec![vel(&w, t)]).unwrap_or_default(),
        stick: if stick_body.is_some() {
            vec![tip_of(&w)]
        } else {
            Vec::new()
        },
        stick_hit: None,
        stick_last: None,
        puck_hit: None,
        rested: false,
    };
    let n_poses = stick_body.as_ref().map(|(_, _, p)| p.len()).unwrap_or(0);
    // Recorded steps while the stick moves, then until the time limit.
    let moving_steps = n_poses.div_ceil(sub);
    let max_steps = ((scene.max_time / scene.dt).ceil() as usize).max(moving_steps + 1);
    if sub > 1 && moving_steps > 0 {
        w.set_dt(h);
    }
    let n_fine = if sub > 1 { moving_steps * sub } else { 0 };
    let mut quiet = 0usize;
    let mut physics_steps = 0usize;
    for k in 0..max_steps {
        if k == moving_steps && sub > 1 {
            w.set_dt(scene.dt);
        }
        let inner = if k < moving_steps { sub } else { 1 };
        for _ in 0..inner {
            if let Some((id, _, poses)) = &stick_body {
                if let Some(p) = poses.get(physics_steps) {
                    w.set_kinematic_target(*id, p);
                }
            }
            w.step();
            physics_steps += 1;
            // Time from the step count (the step length changes once).
            let now = if physics_steps <= n_fine {
                physics_steps as f64 * h
            } else {
                n_fine as f64 * h + (physics_steps - n_fine) as f64 * scene.dt
            };
            if let Some((id, _, _)) = &stick_body {
                if w.touching(*id, control) {
                    run.stick_hit.get_or_insert(now);
                    run.stick_last = Some(now);
                }
            }
            if let Some(tg) = target {
                if run.puck_hit.is_none() && w.touching(control, tg) {
                    run.puck_hit = Some(now);
                }
            }
        }
        let t = (k + 1) as f64 * scene.dt;
        run.times.push(t);
        run.control.push(xy(w.position(control)));
        run.control_vel.push(vel(&w, control));
        if let Some(tg) = target {
            run.target.push(xy(w.position(tg)));
            run.target_vel.push(vel(&w, tg));
        }
        if stick_body.is_some() {
            run.stick.push(tip_of(&w));
        }
        let speed = |id| vel(&w, id).norm();
        let resting = speed(control) < scene.rest_speed
            && target.is_none_or(|tg| speed(tg) < scene.rest_speed);
        quiet = if resting { quiet + 1 } else { 0 };
        if k + 1 >= moving_steps && quiet >= scene.rest_steps {
            run.rested = true;
            break;
        }
    }
    let bad = run
        .control
        .iter()
        .chain(run.target.iter())
        .chain(run.control_vel.iter())
        .chain(run.target_vel.iter())
        .any(|p| !p.iter().all(|x| x.is_finite()));
    if bad {
        return Err(Error::numerical(
            "hockey: the simulation produced a non-finite puck state",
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
