//! The one boundary between modpol's math (nalgebra, f64) and rapier3d's (glam,
//! f32): conversions, and a small world-builder facade over rapier's
//! `PhysicsWorld` so the scenes (hockey, tetherball) never see a glam type.
//!
//! Frames: z is up everywhere (gravity −g e_z); rapier's cylinders and capsules,
//! which are built along y, are rotated here so that [`Shape::Cylinder`] stands
//! along z. Worlds are built fresh per rollout (rapier's world is not `Clone`),
//! and with `enhanced-determinism` the same inputs give bit-identical steps.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude as rp;

/// A rigid body in a [`World`] (a thin wrapper so that callers need no rapier import).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BodyId(rp::RigidBodyHandle);

// ---------------------------------------------------------- conversions ----

/// nalgebra f64 vector → rapier (glam f32) vector.
pub fn to_rapier_vec(v: &Vector3<f64>) -> rp::Vector {
    rp::Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

/// rapier (glam f32) vector → nalgebra f64 vector.
pub fn from_rapier_vec(v: rp::Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// nalgebra isometry → rapier pose.
pub fn to_rapier_pose(iso: &Isometry3<f64>) -> rp::Pose {
    let q = iso.rotation.quaternion();
    let rot = rp::Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize();
    rp::Pose::from_parts(to_rapier_vec(&iso.translation.vector), rot)
}

/// rapier pose → nalgebra isometry.
pub fn from_rapier_pose(p: &rp::Pose) -> Isometry3<f64> {
    let r = p.rotation;
    let q = UnitQuaternion::from_quaternion(Quaternion::new(
        r.w as f64, r.x as f64, r.y as f64, r.z as f64,
    ));
    Isometry3::from_parts(Translation3::from(from_rapier_vec(p.translation)), q)
}

// --------------------------------------------------------------- shapes ----

/// A collision shape in its body's frame (z up).
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A sphere.
    Ball {
        /// Radius (m).
        radius: f64,
    },
    /// A box with half-extents along x, y, z.
    Cuboid {
        /// Half-extents (m).
        half: Vector3<f64>,
    },
    /// A cylinder whose axis is z.
    Cylinder {
        /// Half of the height along z (m).
        half_height: f64,
        /// Radius (m).
        radius: f64,
    },
    /// A capsule between two points.
    Capsule {
        /// First end point (body frame).
        a: Vector3<f64>,
        /// Second end point (body frame).
        b: Vector3<f64>,
        /// Radius (m).
        radius: f64,
    },
}

/// One collider of a body: a shape placed in the body's frame, with its material.
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    /// The shape.
    pub shape: Shape,
    /// Where the shape sits in the body frame.
    pub offset: Isometry3<f64>,
    /// Coulomb friction coefficient μ (combined with the other collider's by averaging).
    pub friction: f64,
    /// Restitution e (combined by averaging).
    pub restitution: f64,
    /// Mass of this part (kg); `None` uses a density of 1000 kg/m³.
    pub mass: Option<f64>,
    /// Collision groups (memberships, filter) as bit sets: two parts collide
    /// when each one's memberships meet the other's filter; `None`: all.
    pub groups: Option<(u32, u32)>,
}

impl Part {
    /// A part at the body origin with μ = 0.5, e = 0 and default density.
    pub fn new(shape: Shape) -> Self {
        Part {
            shape,
            offset: Isometry3::identity(),
            friction: 0.5,
            restitution: 0.0,
            mass: None,
            groups: None,
        }
    }
    /// Place the part in the body frame.
    pub fn at(mut self, offset: Isometry3<f64>) -> Self {
        self.offset = offset;
        self
    }
    /// Set friction μ.
    pub fn friction(mut self, mu: f64) -> Self {
        self.friction = mu;
        self
    }
    /// Set restitution e.
    pub fn restitution(mut self, e: f64) -> Self {
        self.restitution = e;
        self
    }
    /// Set the part's mass (kg).
    pub fn mass(mut self, m: f64) -> Self {
        self.mass = Some(m);
        self
    }
    /// Let the part collide only with parts whose memberships meet `filter`
    /// and whose filter meets `memberships` (bit sets).
    pub fn groups(mut self, memberships: u32, filter: u32) -> Self {
        self.groups = Some((memberships, filter));
        self
    }

    fn collider(&self) -> rp::ColliderBuilder {
        let f = |x: f64| x as f32;
        // Rapier builds cylinders along y: a +90° turn about x stands them on z.
        let y_to_z = Isometry3::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2);
        let (builder, offset) = match &self.shape {
            Shape::Ball { radius } => (rp::ColliderBuilder::ball(f(*radius)), self.offset),
            Shape::Cuboid { half } => (
                rp::ColliderBuilder::cuboid(f(half.x), f(half.y), f(half.z)),
                self.offset,
            ),
            Shape::Cylinder {
                half_height,
                radius,
            } => (
                rp::ColliderBuilder::cylinder(f(*half_height), f(*radius)),
                self.offset * y_to_z,
            ),
            Shape::Capsule { a, b, radius } => (
                rp::ColliderBuilder::capsule_from_endpoints(
                    to_rapier_vec(a),
                    to_rapier_vec(b),
                    f(*radius),
                ),
                self.offset,
            ),
        };
        let mut c = builder
            .position(to_rapier_pose(&offset))
            .friction(f(self.friction))
            .restitution(f(self.restitution));
        if let Some(m) = self.mass {
            c = c.mass(f(m));
        }
        if let Some((m, filter)) = self.groups {
            c = c.collision_groups(rp::InteractionGroups::new(
                rp::Group::from_bits_truncate(m),
                rp::Group::from_bits_truncate(filter),
                rp::InteractionTestMode::And,
            ));
        }
        c
    }
}

/// How a body moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Motion {
    /// Never moves (field, pole, ceiling).
    Fixed,
    /// Moved by forces and contacts (pucks, ball, string segments).
    Dynamic,
    /// Moved along given poses; pushes dynamic bodies with infinite mass (stick, racket).
    Kinematic,
}

/// Everything needed to add one body to a [`World`].
#[derive(Clone, Debug, PartialEq)]
pub struct BodySpec {
    /// Fixed, dynamic or kinematic.
    pub motion: Motion,
    /// Initial pose in the world frame.
    pub pose: Isometry3<f64>,
    /// Its colliders.
    pub parts: Vec<Part>,
    /// Continuous collision detection (for fast bodies: no tunnelling).
    pub ccd: bool,
    /// Soft (predictive) CCD distance (m), 0 = off: contacts are predicted this far
    /// along the body's path. Needed for kinematic bodies, which rapier's swept CCD
    /// does not cover (it sweeps only fast dynamic bodies).
    pub soft_ccd: f64,
    /// Which rotations are free (about x, y, z); a puck keeps only z.
    pub rotations: [bool; 3],
    /// Linear damping (1/s), e.g. air drag on the string.
    pub linear_damping: f64,
    /// Angular damping (1/s).
    pub angular_damping: f64,
}

impl BodySpec {
    /// A body of the given motion at `pose`, without parts yet.
    pub fn new(motion: Motion, pose: Isometry3<f64>) -> Self {
        BodySpec {
            motion,
            pose,
            parts: Vec::new(),
            ccd: false,
            soft_ccd: 0.0,
            rotations: [true; 3],
            linear_damping: 0.0,
            angular_damping: 0.0,
        }
    }
    /// Add a collider.
    pub fn part(mut self, p: Part) -> Self {
        self.parts.push(p);
        self
    }
    /// Enable continuous collision detection.
    pub fn ccd(mut self, on: bool) -> Self {
        self.ccd = on;
        self
    }
    /// Enable soft (predictive) CCD up to `distance` metres per step.
    pub fn soft_ccd(mut self, distance: f64) -> Self {
        self.soft_ccd = distance;
        self
    }
    /// Choose which rotations stay free.
    pub fn rotations(mut self, x: bool, y: bool, z: bool) -> Self {
        self.rotations = [x, y, z];
        self
    }
    /// Set linear and angular damping.
    pub fn damping(mut self, linear: f64, angular: f64) -> Self {
        self.linear_damping = linear;
        self.angular_damping = angular;
        self
    }
}

/// A tool carried by a robot's flange (hockey stick, racket): its colliders in
/// the flange frame and the point whose path is recorded (blade or face centre).
#[derive(Clone, Debug, PartialEq)]
pub struct Tool {
    /// Colliders in the tool's (= flange) frame.
    pub parts: Vec<Part>,
    /// The recorded point in the tool frame.
    pub tip: Vector3<f64>,
}

/// The signed distance (m) between part `a` of a body at `pa` and part `b` of
/// a body at `pb` (their offsets included): negative when they overlap, `None`
/// when farther apart than `max`. For asking where a moving tool first comes
/// near a resting scene without stepping the physics.
pub fn part_gap(
    a: &Part,
    pa: &Isometry3<f64>,
    b: &Part,
    pb: &Isometry3<f64>,
    max: f64,
) -> Option<f64> {
    let (ca, cb) = (a.collider(), b.collider());
    let xa = to_rapier_pose(pa) * ca.position;
    let xb = to_rapier_pose(pb) * cb.position;
    match rapier3d::parry::query::contact(&xa, &*ca.shape, &xb, &*cb.shape, max as f32) {
        Ok(Some(c)) => Some(c.dist as f64),
        _ => None,
    }
}

/// True when every entry of every pose is finite.
pub fn poses_finite(poses: &[Isometry3<f64>]) -> bool {
    poses.iter().all(|p| {
        p.translation.vector.iter().all(|x| x.is_finite())
            && p.rotation.coords.iter().all(|x| x.is_finite())
    })
}

// ------------------------------------------------------- fresh contacts ----

use rapier3d::geometry::{ContactData, ContactManifold, ContactManifoldData};
use rapier3d::parry::query::{
    self as pq, ClosestPoints, Contact, ContactManifoldsWorkspace, DefaultQueryDispatcher,
    NonlinearRigidMotion, PersistentQueryDispatcher, QueryDispatcher, ShapeCastHit,
    ShapeCastOptions, Unsupported,
};
use rapier3d::parry::shape::Shape as PShape;

/// parry's dispatcher without its manifold coherence: parry keeps a convex
/// pair's manifold, normal included, while the shapes turn by less than 1°
/// relative to each other and the contact points drift by less than 1 mm, so
/// a blade approaching a puck face-on kept the normal of up to 14 ms earlier
/// and it advanced in steps of 1.04° (measured: −138.36°, −137.32°, −136.00°,
/// −134.97° while the blade turned smoothly), and which of those a strike met
/// depended on θ. Here every manifold is marked stale before parry updates
/// it, so each update computes the normal from the current poses.
struct FreshContacts;

impl QueryDispatcher for FreshContacts {
    fn intersection_test(
        &self,
        pos12: &rp::Pose,
        g1: &dyn PShape,
        g2: &dyn PShape,
    ) -> Result<pq::ShapeIntersection, Unsupported> {
        DefaultQueryDispatcher.intersection_test(pos12, g1, g2)
    }
    fn distance(
        &self,
        pos12: &rp::Pose,
        g1: &dyn PShape,
        g2: &dyn PShape,
    ) -> Result<pq::ShapeDistance, Unsupported> {
        DefaultQueryDispatcher.distance(pos12, g1, g2)
    }
    fn contact(
        &self,
        pos12: &rp::Pose,
        g1: &dyn PShape,
        g2: &dyn PShape,
        prediction: f32,
    ) -> Result<Option<Contact>, Unsupported> {
        DefaultQueryDispatcher.contact(pos12, g1, g2, prediction)
    }
    fn closest_points(
        &self,
        pos12: &rp::Pose,
        g1: &dyn PShape,
        g2: &dyn PShape,
        max_dist: f32,
    ) -> Result<ClosestPoints, Unsupported> {
        DefaultQueryDispatcher.closest_points(pos12, g1, g2, max_dist)
    }
    fn cast_shapes(
        &self,
        pos12: &rp::Pose,
        local_vel12: rp::Vector,
        g1: &dyn PShape,
        g2: &dyn PShape,
        options: ShapeCastOptions,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        DefaultQueryDispatcher.cast_shapes(pos12, local_vel12, g1, g2, options)
    }
    fn cast_shapes_nonlinear(
        &self,
        motion1: &NonlinearRigidMotion,
        g1: &dyn PShape,
        motion2: &NonlinearRigidMotion,
        g2: &dyn PShape,
        start_time: f32,
        end_time: f32,
        stop_at_penetration: bool,
    ) -> Result<Option<ShapeCastHit>, Unsupported> {
        DefaultQueryDispatcher.cast_shapes_nonlinear(
            motion1,
            g1,
            motion2,
            g2,
            start_time,
            end_time,
            stop_at_penetration,
        )
    }
}

impl PersistentQueryDispatcher<ContactManifoldData, ContactData> for FreshContacts {
    fn contact_manifolds(
        &self,
        pos12: &rp::Pose,
        g1: &dyn PShape,
        g2: &dyn PShape,
        prediction: f32,
        manifolds: &mut Vec<ContactManifold>,
        workspace: &mut Option<ContactManifoldsWorkspace>,
    ) -> Result<(), Unsupported> {
        for m in manifolds.iter_mut() {
            m.mark_shapes_deformed();
        }
        DefaultQueryDispatcher.contact_manifolds(pos12, g1, g2, prediction, manifolds, workspace)
    }
    fn contact_manifold_convex_convex(
        &self,
        pos12: &rp::Pose,
        g1: &dyn PShape,
        g2: &dyn PShape,
        normal_constraints1: Option<&dyn pq::details::NormalConstraints>,
        normal_constraints2: Option<&dyn pq::details::NormalConstraints>,
        prediction: f32,
        manifold: &mut ContactManifold,
    ) -> Result<(), Unsupported> {
        manifold.mark_shapes_deformed();
        DefaultQueryDispatcher.contact_manifold_convex_convex(
            pos12,
            g1,
            g2,
            normal_constraints1,
            normal_constraints2,
            prediction,
            manifold,
        )
    }
}

// ---------------------------------------------------------------- world ----

/// A rapier world seen through nalgebra types: add bodies, drive kinematic ones
/// along poses, step, read poses and velocities.
pub struct World {
    w: rp::PhysicsWorld,
    colliders: Vec<(BodyId, Vec<rp::ColliderHandle>)>,
    steps: u64,
}

impl World {
    /// An empty world with time step `dt` (s), gravity `gravity` (m/s²) and the
    /// given number of solver iterations (rapier's default is 4).
    pub fn new(dt: f64, gravity: Vector3<f64>, solver_iterations: usize) -> Self {
        let mut w = rp::PhysicsWorld::new();
        w.gravity = to_rapier_vec(&gravity);
        w.integration_parameters.dt = dt as f32;
        w.integration_parameters.num_solver_iterations = solver_iterations.max(1);
        World {
            w,
            colliders: Vec::new(),
            steps: 0,
        }
    }

    /// Add a body with its colliders.
    pub fn add(&mut self, spec: &BodySpec) -> BodyId {
        let b = match spec.motion {
            Motion::Fixed => rp::RigidBodyBuilder::fixed(),
            Motion::Dynamic => rp::RigidBodyBuilder::dynamic(),
            Motion::Kinematic => rp::RigidBodyBuilder::kinematic_position_based(),
        }
        .pose(to_rapier_pose(&spec.pose))
        .ccd_enabled(spec.ccd)
        .soft_ccd_prediction(spec.soft_ccd as f32)
        .enabled_rotations(spec.rotations[0], spec.rotations[1], spec.rotations[2])
        .linear_damping(spec.linear_damping as f32)
        .angular_damping(spec.angular_damping as f32)
        // Bodies must not fall asleep mid-rollout: our own rest test decides when to stop.
        .can_sleep(false);
        let h = self.w.insert_body(b);
        let id = BodyId(h);
        let cs = spec
            .parts
            .iter()
            .map(|p| self.w.insert_collider(p.collider(), Some(h)))
            .collect();
        self.colliders.push((id, cs));
        id
    }

    /// Where a kinematic body must be at the end of the next step.
    pub fn set_kinematic_target(&mut self, id: BodyId, pose: &Isometry3<f64>) {
        if let Some(b) = self.w.bodies.get_mut(id.0) {
            b.set_next_kinematic_position(to_rapier_pose(pose));
        }
    }

    /// Teleport a body (e.g. return the control puck to its start), zeroing its velocity.
    pub fn reset_body(&mut self, id: BodyId, pose: &Isometry3<f64>) {
        if let Some(b) = self.w.bodies.get_mut(id.0) {
            b.set_position(to_rapier_pose(pose), true);
            b.set_linvel(rp::Vector::ZERO, true);
            b.set_angvel(rp::Vector::ZERO, true);
        }
    }

    /// Move a dynamic body by `dx` (m) and change its velocity by `dv` (m/s),
    /// keeping its orientation and spin: a constraint's correction applied
    /// from outside rapier (the tetherball's string pulling the ball).
    pub fn shift(&mut self, id: BodyId, dx: &Vector3<f64>, dv: &Vector3<f64>) {
        if let Some(b) = self.w.bodies.get_mut(id.0) {
            let mut pose = *b.position();
            pose.translation += to_rapier_vec(dx);
            b.set_position(pose, true);
            let v = b.linvel() + to_rapier_vec(dv);
            b.set_linvel(v, true);
        }
    }

    /// Set a dynamic body's linear velocity (m/s).
    pub fn set_velocity(&mut self, id: BodyId, v: &Vector3<f64>) {
        if let Some(b) = self.w.bodies.get_mut(id.0) {
            b.set_linvel(to_rapier_vec(v), true);
        }
    }

    /// Apply a constant force (N) to a body until [`World::clear_force`].
    pub fn add_force(&mut self, id: BodyId, f: &Vector3<f64>) {
        if let Some(b) = self.w.bodies.get_mut(id.0) {
            b.add_force(to_rapier_vec(f), true);
        }
    }

    /// Remove the forces added by [`World::add_force`].
    pub fn clear_force(&mut self, id: BodyId) {
        if let Some(b) = self.w.bodies.get_mut(id.0) {
            b.reset_forces(true);
        }
    }

    /// A body's centre of mass in its own frame.
    pub fn local_com(&self, id: BodyId) -> Vector3<f64> {
        self.w
            .bodies
            .get(id.0)
            .map(|b| from_rapier_vec(b.local_center_of_mass()))
            .unwrap_or_else(Vector3::zeros)
    }

    /// Solver iterations (substeps) per step.
    pub fn solver_iterations(&self) -> usize {
        self.w.integration_parameters.num_solver_iterations
    }

    /// Set the solver groups of all colliders of body `id`: contacts between two
    /// colliders get forces only when each one's memberships meet the other's
    /// filter (contacts are still computed).
    pub fn set_solver_groups(&mut self, id: BodyId, memberships: u32, filter: u32) {
        let g = rp::InteractionGroups::new(
            rp::Group::from_bits_truncate(memberships),
            rp::Group::from_bits_truncate(filter),
            rp::InteractionTestMode::And,
        );
        if let Some((_, cs)) = self.colliders.iter().find(|(i, _)| *i == id) {
            for &h in cs {
                if let Some(c) = self.w.colliders.get_mut(h) {
                    if c.solver_groups() != g {
                        c.set_solver_groups(g);
                    }
                }
            }
        }
    }

    /// Recompute every contact manifold from the current poses at every step
    /// (see `FreshContacts`).
    pub fn set_fresh_contacts(&mut self) {
        self.w.narrow_phase.set_query_dispatcher(FreshContacts);
    }

    /// Advance by one time step.
    pub fn step(&mut self) {
        self.w.step();
        self.steps += 1;
    }

    /// Change the time step (s) for the following steps (e.g. finer while a
    /// kinematic body moves fast). [`World::time`] counts steps × the current
    /// step, so a caller that changes the step keeps its own clock.
    pub fn set_dt(&mut self, dt: f64) {
        self.w.integration_parameters.dt = dt as f32;
    }

    /// The time step (s).
    pub fn dt(&self) -> f64 {
        self.w.integration_parameters.dt as f64
    }

    /// Simulated time since the world was built (s).
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.dt()
    }

    /// A body's pose (identity for an unknown body).
    pub fn pose(&self, id: BodyId) -> Isometry3<f64> {
        self.w
            .bodies
            .get(id.0)
            .map(|b| from_rapier_pose(b.position()))
            .unwrap_or_else(Isometry3::identity)
    }

    /// A body's position (origin of its frame).
    pub fn position(&self, id: BodyId) -> Vector3<f64> {
        self.pose(id).translation.vector
    }

    /// A body's linear velocity (m/s).
    pub fn velocity(&self, id: BodyId) -> Vector3<f64> {
        self.w
            .bodies
            .get(id.0)
            .map(|b| from_rapier_vec(b.linvel()))
            .unwrap_or_else(Vector3::zeros)
    }

    /// A body's mass (kg).
    pub fn mass(&self, id: BodyId) -> f64 {
        self.w
            .bodies
            .get(id.0)
            .map(|b| b.mass() as f64)
            .unwrap_or(0.0)
    }

    /// True when some collider of `a` touches some collider of `b` (active contact).
    pub fn touching(&self, a: BodyId, b: BodyId) -> bool {
        let find = |id: BodyId| {
            self.colliders
                .iter()
                .find(|(i, _)| *i == id)
                .map(|(_, c)| c.as_slice())
                .unwrap_or(&[])
        };
        find(a).iter().any(|&ca| {
            find(b).iter().any(|&cb| {
                self.w
                    .contact_pair(ca, cb)
                    .is_some_and(|p| p.has_any_active_contact())
            })
        })
    }
}

impl World {
    /// The colliders of body `id` as (shape, world pose) were the body at `pose`.
    #[allow(clippy::type_complexity)]
    fn placed(
        &self,
        id: BodyId,
        pose: &rp::Pose,
    ) -> Vec<(
        &dyn rapier3d::parry::shape::Shape,
        rp::Pose,
        rp::InteractionGroups,
    )> {
        self.colliders
            .iter()
            .find(|(i, _)| *i == id)
            .map(|(_, cs)| {
                cs.iter()
                    .filter_map(|&h| self.w.colliders.get(h))
                    .map(|c| {
                        let local = c.position_wrt_parent().copied().unwrap_or_default();
                        (c.shape(), *pose * local, c.collision_groups())
                    })
                    .collect()
            })
            .unwrap_or_default()
    }

    /// The signed distance (m) between bodies `a` and `b` (their closest pair
    /// of colliders) were they at poses `pa`, `pb` (`None`: where they are):
    /// negative when they overlap, `None` when farther apart than `max`. For
    /// finding a contact's time of impact inside a step.
    pub fn gap_at(
        &self,
        a: BodyId,
        pa: Option<&Isometry3<f64>>,
        b: BodyId,
        pb: Option<&Isometry3<f64>>,
        max: f64,
    ) -> Option<f64> {
        let at = |id: BodyId, p: Option<&Isometry3<f64>>| match p {
            Some(p) => to_rapier_pose(p),
            None => self
                .w
                .bodies
                .get(id.0)
                .map(|b| *b.position())
                .unwrap_or_default(),
        };
        let (ca, cb) = (self.placed(a, &at(a, pa)), self.placed(b, &at(b, pb)));
        let mut best: Option<f64> = None;
        for (sa, xa, ga) in &ca {
            for (sb, xb, _) in cb.iter().filter(|(_, _, gb)| ga.test(*gb)) {
                if let Ok(Some(c)) = rapier3d::parry::query::contact(xa, *sa, xb, *sb, max as f32) {
                    let d = c.dist as f64;
                    best = Some(best.map_or(d, |x: f64| x.min(d)));
                }
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_round_trip_is_exact_to_f32() {
        let iso = Isometry3::new(Vector3::new(0.3, -1.2, 2.0), Vector3::new(0.1, -0.7, 0.4));
        let back = from_rapier_pose(&to_rapier_pose(&iso));
        assert!((back.translation.vector - iso.translation.vector).norm() < 1e-6);
        assert!(back.rotation.angle_to(&iso.rotation) < 1e-6);
        let p = Vector3::new(0.5, 0.2, -0.1);
        assert!((back * nalgebra::Point3::from(p) - iso * nalgebra::Point3::from(p)).norm() < 1e-6);
    }

    #[test]
    fn a_ball_falls_with_g_and_rests_on_a_cylinder_standing_on_z() {
        let mut w = World::new(1.0 / 240.0, Vector3::new(0.0, 0.0, -9.81), 4);
        // A flat disc (cylinder on z) of half height 0.05 centred at z = 0: top at 0.05.
        w.add(
            &BodySpec::new(Motion::Fixed, Isometry3::identity()).part(Part::new(Shape::Cylinder {
                half_height: 0.05,
                radius: 1.0,
            })),
        );
        let ball = w.add(
            &BodySpec::new(Motion::Dynamic, Isometry3::translation(0.0, 0.0, 1.0))
                .part(Part::new(Shape::Ball { radius: 0.1 })),
        );
        // Free fall for 0.25 s: z = 1 − g t²/2 (semi-implicit Euler is O(dt) off).
        for _ in 0..60 {
            w.step();
        }
        let z = w.position(ball).z;
        let expect = 1.0 - 0.5 * 9.81 * 0.25f64.powi(2);
        assert!((z - expect).abs() < 0.01, "z = {z}, expected {expect}");
        for _ in 0..480 {
            w.step();
        }
        // Rests on the disc's top (z = 0.05 + r), not on a y-axis cylinder.
        let z = w.position(ball).z;
        assert!((z - 0.15).abs() < 0.01, "resting z = {z}");
    }
}
