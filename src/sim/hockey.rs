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
//!
//! The outcome is a smooth function of the stick's path: a step in which the
//! stick and a puck or two pucks meet is split at the time of impact, so that
//! rapier resolves each impact with the normal and the stick velocity of the
//! touch (see "contacts at impact" below).

use super::physics::{poses_finite, BodyId, BodySpec, Motion, Part, Shape, Tool, World};
use crate::error::{Error, Result};
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector2, Vector3};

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
    /// Hard time limit of one strike (s). The default outlasts the slowest
    /// stop: the fastest control puck that cross-entropy searches over a
    /// strike's joint goals launched within the joint velocity limits
    /// (4.46 m/s) slides 4.46 / (μ g) = 9.1 s on the ice.
    pub max_time: f64,
    /// Half the side of the square field (m), centred on the robot base. The
    /// default, 25 m, holds every puck those searches launched: the fastest
    /// slides 4.46² / (2 μ g) = 20.3 m, and a struck target puck travels less.
    pub field_half: f64,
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
            max_time: 12.0,
            field_half: 25.0,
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
            ("field_half", self.field_half),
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

// Collision groups (bit sets): the ice meets the pucks' cylinders, the
// stick meets the cylinders, and the pucks' balls meet each other.
const ICE: u32 = 1;
const CYLINDER: u32 = 2;
const BALL: u32 = 4;
const STICK: u32 = 8;

/// Build the field and the pucks; returns (world, control, target).
fn build(
    scene: &HockeyScene,
    control_xy: &Vector2<f64>,
    target_xy: Option<&Vector2<f64>>,
) -> (World, BodyId, Option<BodyId>) {
    let mut w = World::new(
        scene.dt,
        Vector3::new(0.0, 0.0, -scene.gravity),
        scene.solver_iterations,
    );
    // Every contact normal from the poses of its own step: parry keeps a
    // manifold's normal while the shapes turned by less than 1° and its points
    // drifted by less than 1 mm, so the blade's normal at the control puck
    // stood still for up to 14 ms and advanced in steps of 1.04° (−138.36°,
    // −137.32°, −136.00°, −134.97° while the blade turned smoothly). Over a
    // ±0.012-rad sweep of each θ entry in 0.001 steps, jumps beyond 1 cm fell
    // from 12 to 7 of 360 (largest 4.0 → 3.5 cm).
    w.set_fresh_contacts();
    // The field: a square slab of side 2 field_half whose top face is z = 0.
    w.add(
        &BodySpec::new(Motion::Fixed, Isometry3::translation(0.0, 0.0, -0.05)).part(
            Part::new(Shape::Cuboid {
                half: Vector3::new(scene.field_half, scene.field_half, 0.05),
            })
            .friction(scene.friction)
            .groups(ICE, CYLINDER),
        ),
    );
    let puck = |xy: &Vector2<f64>, mass: f64| {
        BodySpec::new(
            Motion::Dynamic,
            Isometry3::translation(xy.x, xy.y, scene.puck_z()),
        )
        // The cylinder (all the mass) rides on the ice and meets the stick.
        .part(
            Part::new(Shape::Cylinder {
                half_height: scene.puck_height / 2.0,
                radius: scene.puck_radius,
            })
            .friction(scene.friction)
            .restitution(scene.restitution)
            .mass(mass)
            .groups(CYLINDER, ICE | STICK),
        )
        // Two pucks on the ice meet side to side as two balls of their radius
        // at their centres would: the ball (massless) gives that contact's
        // normal exactly. parry's cylinder–cylinder normal is found on a
        // polytope: at 0.05 mm of gap it once came out at −24° instead of 40°
        // (a glancing hit lost its bounce and the target moved 21 instead of
        // 44 cm), and under 0.01 mm of overlap it is off by ±2.5°.
        .part(
            Part::new(Shape::Ball {
                radius: scene.puck_radius,
            })
            .friction(scene.friction)
            .restitution(scene.restitution)
            .mass(0.0)
            .groups(BALL, BALL),
        )
        .ccd(true)
        .soft_ccd(10.0 * scene.dt)
        // No rotation: a struck puck slides flat, it does not tip, and a spin
        // about z made rapier's friction turn a free slide by up to ±0.05°
        // (2.5 m slides launched 0.01° apart ended 0.07° apart in heading;
        // without spin they end within 0.001° of their launch heading).
        .rotations(false, false, false)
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
            spec = spec.part(p.clone().groups(STICK, CYLINDER));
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
    let stick_id = stick_body.as_ref().map(|(id, _, _)| *id);
    let decel = scene.friction * scene.gravity;
    for k in 0..max_steps {
        if k == moving_steps && sub > 1 {
            w.set_dt(scene.dt);
        }
        let inner = if k < moving_steps { sub } else { 1 };
        let len = if k < moving_steps { h } else { scene.dt };
        for _ in 0..inner {
            let mut movers = Vec::with_capacity(3);
            if let Some((id, _, poses)) = &stick_body {
                let now = w.pose(*id);
                let pose = |i: usize| poses.get(i).copied();
                let to = pose(physics_steps).unwrap_or(now);
                let com = w.local_com(*id);
                let this = screw(&now, &to, &com, len);
                let prev = match (
                    physics_steps.checked_sub(2).and_then(pose),
                    physics_steps.checked_sub(1).and_then(pose),
                ) {
                    (Some(a), Some(b)) => screw(&a, &b, &com, len),
                    _ => this,
                };
                let next = pose(physics_steps + 1)
                    .map_or((Vector3::zeros(), Vector3::zeros()), |b| {
                        screw(&to, &b, &com, len)
                    });
                movers.push(Mover {
                    id: *id,
                    bit: SOLVE_STICK,
                    to: Some(to),
                    vels: Some([prev, this, next]),
                });
            }
            movers.push(Mover {
                id: control,
                bit: SOLVE_CONTROL,
                to: None,
                vels: None,
            });
            if let Some(tg) = target {
                movers.push(Mover {
                    id: tg,
                    bit: SOLVE_TARGET,
                    to: None,
                    vels: None,
                });
            }
            // Time from the step count (the step length changes once).
            let now = if physics_steps < n_fine {
                (physics_steps + 1) as f64 * h
            } else {
                n_fine as f64 * h + (physics_steps + 1 - n_fine) as f64 * scene.dt
            };
            // Touches are looked for after every part of a split step: a
            // contact resolved at an impact may be over by the step's end.
            step_to_impacts(&mut w, len, &movers, decel, &mut |w: &World| {
                if let Some(id) = stick_id {
                    if w.touching(id, control) {
                        run.stick_hit.get_or_insert(now);
                        run.stick_last = Some(now);
                    }
                }
                if let Some(tg) = target {
                    if run.puck_hit.is_none() && w.touching(control, tg) {
                        run.puck_hit = Some(now);
                    }
                }
            });
            physics_steps += 1;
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

// ------------------------------------------------- contacts at impact ----
//
// Rapier resolves an impact in the first step whose starting gap is less than
// (1 + 1/N) times the step's approach, N the solver iterations (measured, two
// pucks closing head-on at 1 cm per step: N = 4 bounces when the gap is
// 1.24 cm, not when it is 1.26 cm; N = 8: 1.1 / 1.2; N = 1: 1.5 / 2.0), and
// it takes the contact normal from the poses at the start of that step: up to
// 1.25 steps before the touch. For two pucks that normal is off the centre
// line at the touch by up to the gap's share of it (several degrees for a
// glancing hit, 1.25 cm of approach), for the turning blade by its rotation
// over 1.25 steps (0.9° at 1.2 rad/s and 10 ms). Which step that is changes
// discretely with θ: the launch angle jumped by up to 0.64° and the outcome
// by up to 9.6 cm for 0.001-rad changes of a joint goal. Here no pair of the
// stick and pucks is solved while it is apart: a pair that does not touch at
// a step's start is kept out of the solver for the step (its predicted gap
// stays open, no force is lost), and a step in which a pair closes is split
// at the time of impact, where the predicted gap is `GAP`; the next part
// starts with the pair touching, and rapier resolves the impact with the
// normal of the touch. That part moves
// the stick at its velocity of the impact's time (see `velocity_at`): with
// the velocity of the step it falls in, the launch angle still jumped by
// 0.41° when the impact moved past a step's end.

// Solver-group bits of the bodies that meet (the ice keeps all bits).
const SOLVE_CONTROL: u32 = 2;
const SOLVE_TARGET: u32 = 4;
const SOLVE_STICK: u32 = 8;

/// The gap (m) at which a split step stops short of an impact: the impact is
/// then resolved with the normal of a 0.1 mm gap, the same for every θ (for
/// two pucks it is off the touch's by at most GAP / 2r = 0.07° times the
/// tangent of the cut angle), and the shapes are apart, where parry's
/// distance is exact (overlapping sharp cylinders' normals are off by ±2.5°).
const GAP: f64 = 1e-4;
/// A pair closer than this at a part's start counts as touching and is solved
/// (half of GAP of margin for the prediction's error).
const TOUCHING: f64 = 1.5 * GAP;
/// At most this many splits per step (each impact takes two: the approach
/// and the part that resolves it).
const MAX_SPLITS: usize = 6;
/// Bisection steps on the fraction s of a step (2⁻²⁴ of it).
const BISECT: usize = 24;

/// A body that may meet the others: its id, its solver-group bit, and for the
/// kinematic stick its pose at the end of the step.
#[derive(Clone, Copy)]
struct Mover {
    id: BodyId,
    bit: u32,
    to: Option<Isometry3<f64>>,
    /// For the stick: the screw velocities (of the centre of mass, and the
    /// turn rate) of the previous, this and the next step.
    vels: Option<[Screw; 3]>,
}

/// A rigid velocity: of the centre of mass (m/s) and the turn rate (rad/s).
type Screw = (Vector3<f64>, Vector3<f64>);

/// The screw velocity that takes a body with centre of mass `com` (body frame)
/// from pose `a` to pose `b` in `dt`, as rapier moves a kinematic body.
fn screw(a: &Isometry3<f64>, b: &Isometry3<f64>, com: &Vector3<f64>, dt: f64) -> Screw {
    let (ca, cb) = (a * Point3::from(*com), b * Point3::from(*com));
    let turn = (b.rotation * a.rotation.inverse()).scaled_axis();
    ((cb - ca) / dt, turn / dt)
}

/// The stick's velocity at a fraction `f` of the step: the step velocities
/// belong to the steps' midpoints and are interpolated linearly between them
/// (the derivative of the quadratic through the poses), so that the velocity
/// an impact meets is continuous in its time instead of jumping by the turn
/// of one step (0.7° at 1.2 rad/s) when the impact moves past a step's end.
fn velocity_at(v: &[Screw; 3], f: f64) -> Screw {
    let (a, b, u) = if f < 0.5 {
        (&v[0], &v[1], f + 0.5)
    } else {
        (&v[1], &v[2], f - 0.5)
    };
    (a.0 + (b.0 - a.0) * u, a.1 + (b.1 - a.1) * u)
}

/// A mover's pose a fraction `s` into a step of length `len`, as rapier will
/// move it: the kinematic stick turns about its centre of mass at a constant
/// rate while that point moves straight to where its target puts it; a puck
/// slides along its velocity, slowed by the ice's friction μ g in each of the
/// step's N solver substeps (semi-implicit: v·τ − μ g τ² (N + 1) / 2N).
fn predicted(w: &World, m: &Mover, len: f64, s: f64, decel: f64) -> Isometry3<f64> {
    let now = w.pose(m.id);
    match m.to {
        Some(to) => {
            let com = w.local_com(m.id);
            let (c0, c1) = (now * Point3::from(com), to * Point3::from(com));
            let turn = UnitQuaternion::identity().slerp(&(to.rotation * now.rotation.inverse()), s);
            let rot = turn * now.rotation;
            let c = c0 + (c1 - c0) * s;
            Isometry3::from_parts((c.coords - rot * com).into(), rot)
        }
        None => {
            let v = w.velocity(m.id);
            let speed = v.norm();
            let tau = s * len;
            let n = w.solver_iterations() as f64;
            let along = (speed * tau - decel * tau * tau * (n + 1.0) / (2.0 * n)).max(0.0);
            let d = if speed > 0.0 { v * (along / speed) } else { v };
            Isometry3::from_parts((now.translation.vector + d).into(), now.rotation)
        }
    }
}

/// How far a mover's points may travel in a step of length `len` (the stick
/// turns about points within 1.5 m of its frame's origin).
fn travel(w: &World, m: &Mover, len: f64) -> f64 {
    match m.to {
        Some(to) => {
            let now = w.pose(m.id);
            (to.translation.vector - now.translation.vector).norm()
                + now.rotation.angle_to(&to.rotation) * 1.5
        }
        None => w.velocity(m.id).norm() * len,
    }
}

/// What one part of a step does: its fraction of the step left, and the
/// pairs (indices into the movers) kept out of the solver during it.
struct Plan {
    s: f64,
    apart: Vec<(usize, usize)>,
}

/// Plan the next part of a step of length `len`: pairs touching now are
/// solved; a pair whose predicted gap stays above GAP is kept apart; the
/// earliest predicted impact, if any, ends the part (`split` allows it).
fn plan(w: &World, movers: &[Mover], len: f64, split: bool, decel: f64) -> Plan {
    let mut apart = Vec::new();
    let mut first: Option<f64> = None;
    for i in 0..movers.len() {
        for j in i + 1..movers.len() {
            let (a, b) = (&movers[i], &movers[j]);
            let reach = travel(w, a, len) + travel(w, b, len) + 2.0 * TOUCHING;
            let gap = |s: f64| {
                let (pa, pb) = (
                    predicted(w, a, len, s, decel),
                    predicted(w, b, len, s, decel),
                );
                w.gap_at(a.id, Some(&pa), b.id, Some(&pb), reach)
            };
            let Some(g0) = gap(0.0) else {
                // Farther apart than either can move.
                apart.push((i, j));
                continue;
            };
            if g0 <= TOUCHING {
                continue;
            }
            if gap(1.0).is_none_or(|g| g > GAP) {
                apart.push((i, j));
                continue;
            }
            // The gap closes to GAP inside the step: bisect the time.
            let (mut lo, mut hi) = (0.0, 1.0);
            for _ in 0..BISECT {
                let mid = 0.5 * (lo + hi);
                if gap(mid).is_some_and(|g| g <= GAP) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            apart.push((i, j));
            first = Some(first.map_or(lo, |f: f64| f.min(lo)));
        }
    }
    match first {
        Some(s) if split && s < 1.0 => Plan { s, apart },
        Some(_) => {
            // Out of splits: solve every pair that may close (rapier's own
            // prediction then keeps them from passing through each other).
            let apart = apart
                .into_iter()
                .filter(|&(i, j)| {
                    let (a, b) = (&movers[i], &movers[j]);
                    let reach = travel(w, a, len) + travel(w, b, len) + 2.0 * TOUCHING;
                    let (pa, pb) = (
                        predicted(w, a, len, 1.0, decel),
                        predicted(w, b, len, 1.0, decel),
                    );
                    w.gap_at(a.id, Some(&pa), b.id, Some(&pb), reach)
                        .is_none_or(|g| g > GAP)
                })
                .collect();
            Plan { s: 1.0, apart }
        }
        None => Plan { s: 1.0, apart },
    }
}

/// Advance `w` by one step of length `len`, the stick (a mover with a target
/// pose) moving to its target; split at the times of impact inside the step
/// (see the section's comment). `after` runs after every part.
fn step_to_impacts(
    w: &mut World,
    len: f64,
    movers: &[Mover],
    decel: f64,
    after: &mut dyn FnMut(&World),
) {
    let mut left = len;
    // True when the last part ended at an impact (and did not itself start
    // at one): the coming part resolves that impact.
    let mut impact = false;
    for split in 0..=MAX_SPLITS {
        let part = plan(w, movers, left, split < MAX_SPLITS, decel);
        let resolving = impact;
        impact = part.s < 1.0 && !resolving;
        for (i, m) in movers.iter().enumerate() {
            let mut filter = u32::MAX;
            for &(a, b) in &part.apart {
                if a == i {
                    filter &= !movers[b].bit;
                } else if b == i {
                    filter &= !movers[a].bit;
                }
            }
            w.set_solver_groups(m.id, m.bit, filter);
        }
        let last = part.s >= 1.0;
        for m in movers {
            if let Some(to) = m.to {
                let target = match m.vels {
                    // The part that resolves an impact: the stick moves at its
                    // velocity of the impact's time (and ends within 0.1 mm of
                    // its pose, which the next step's target restores).
                    Some(v) if resolving => {
                        let (vc, wr) = velocity_at(&v, 1.0 - left / len);
                        let tau = part.s * left;
                        let now = w.pose(m.id);
                        let com = w.local_com(m.id);
                        let c = now * Point3::from(com) + vc * tau;
                        let rot = UnitQuaternion::from_scaled_axis(wr * tau) * now.rotation;
                        Isometry3::from_parts((c.coords - rot * com).into(), rot)
                    }
                    _ if last => to,
                    _ => predicted(w, m, left, part.s, decel),
                };
                w.set_kinematic_target(m.id, &target);
            }
        }
        w.set_dt(part.s * left);
        w.step();
        after(w);
        if last {
            break;
        }
        left *= 1.0 - part.s;
    }
    w.set_dt(len);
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
