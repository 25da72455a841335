//! The tetherball world (Daniel et al. 2012: "a ball fixed with a string on
//! the ceiling, winding around a pole"): a floor, a ceiling, a vertical pole
//! from the floor to the ceiling, a ball on a string anchored to the ceiling
//! just beside the pole, and a racket that is a kinematic body driven along
//! given poses (the task computes them from the Barrett WAM's kinematics).
//!
//! The string is a chain of short capsules joined by ball-and-socket (impulse)
//! joints, rooted at the ceiling; it collides with the pole, the ceiling, the
//! floor and the racket, so it wraps around the pole by contact: each turn
//! lays about 2π(r_pole + r_string) of string on the pole and the free length
//! (from the last pole contact to the ball) shortens, which spins the ball up
//! (its angular momentum about the pole is nearly kept). The chain must be
//! fine against the pole's circumference (default 2.5 cm links on a 19 cm
//! circumference), or it wraps as a polygon that catches. Impulse joints are
//! about 20× cheaper here than rapier's reduced-coordinate multibodies.
//! Frame: z up, the floor at z = 0, the pole's axis is the z axis; the anchor
//! is at (pole_radius + string_radius + anchor_gap, 0, ceiling) and the ball
//! rests against the pole on the +x side. The winding angle φ(t) is the
//! unwrapped azimuth of the ball about the pole's axis; φ > 0 is anticlockwise
//! seen from above.
//!
//! Nothing happens before the racket comes near: the simulation starts a
//! little before the racket first comes within reach of the string or ball
//! (until then the resting state is recorded), and it stops `window` seconds
//! after the first hit, once the winding speed over that window is known.

use super::physics::{poses_finite, BodyId, BodySpec, Motion, Part, Shape, Tool, World};
use crate::error::{Error, Result};
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};

/// Scene options of the tetherball setup (SI units).
#[derive(Clone, Debug, PartialEq)]
pub struct TetherScene {
    /// Simulation time step (s).
    pub dt: f64,
    /// The longest a rollout is simulated (s), if the ball is never hit.
    pub duration: f64,
    /// How long after the first hit the winding speed is measured (s); the
    /// rollout ends then.
    pub window: f64,
    /// Pole radius (m).
    pub pole_radius: f64,
    /// Height of the pole's top above the floor (m), at most the ceiling.
    pub pole_height: f64,
    /// Height of the ceiling above the floor (m).
    pub ceiling: f64,
    /// Gap between the pole's surface and the string where it is anchored (m).
    pub anchor_gap: f64,
    /// Length of the string (m).
    pub string_length: f64,
    /// Number of links of the string.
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
            window: 1.0,
            pole_radius: 0.03,
            ceiling: 2.0,
            pole_height: 2.0,
            anchor_gap: 0.004,
            string_length: 1.1,
            segments: 44,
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
            ("window", self.window),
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
        if !(2..=120).contains(&self.segments) {
            return Err(Error::invalid(format!(
                "tetherball scene option `segments` must be between 2 and 120, got {}",
                self.segments
            )));
        }
        if !(self.anchor_gap.is_finite()
            && self.anchor_gap >= 0.0
            && self.anchor_gap < self.ball_radius)
        {
            return Err(Error::invalid(format!(
                "tetherball scene option `anchor_gap` must lie in [0, ball_radius) = [0, {}) m, got {}",
                self.ball_radius, self.anchor_gap
            )));
        }
        if self.pole_height > self.ceiling {
            return Err(Error::invalid(format!(
                "tetherball: the pole's top ({} m) must not lie above the ceiling ({} m)",
                self.pole_height, self.ceiling
            )));
        }
        if self.string_length + 2.0 * self.ball_radius >= self.ceiling {
            return Err(Error::invalid(format!(
                "tetherball: string_length + the ball's diameter ({:.3} m) must be less than the ceiling height {} m, or the ball rests on the floor",
                self.string_length + 2.0 * self.ball_radius,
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

    /// The string's ceiling anchor (its axis just beside the pole's surface).
    pub fn anchor(&self) -> Vector3<f64> {
        Vector3::new(
            self.pole_radius + self.string_radius + self.anchor_gap,
            0.0,
            self.ceiling,
        )
    }

    /// Where the ball's centre starts: against the pole (2 mm off) on +x, the
    /// string straight from the anchor through the ball's centre.
    pub fn ball_rest(&self) -> Vector3<f64> {
        let reach = self.string_length + self.ball_radius;
        let rho = self.pole_radius + self.ball_radius + 0.002;
        let h = rho - self.anchor().x;
        Vector3::new(
            rho,
            0.0,
            self.ceiling - (reach * reach - h * h).max(0.0).sqrt(),
        )
    }

    /// Length of one link of the string (m).
    pub fn link(&self) -> f64 {
        self.string_length / self.segments as f64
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
    /// Free length of the string per time: along the chain from the last
    /// link end touching the pole (or the anchor) to the ball (m).
    pub free_length: Vec<f64>,
    /// The string's joint points (anchor, link ends, ball attachment) per time.
    pub string: Vec<Vec<Vector3<f64>>>,
    /// Largest stretch of the string over the rollout: Σ joint gaps / length.
    pub max_stretch: f64,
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

    /// Mean winding speed after the hit, (φ(T) − φ(t_hit)) / (T − t_hit) (rad/s),
    /// T the end of the rollout (t_hit + window once hit); 0 if never hit.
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

/// The bodies of a built scene.
struct Rig {
    w: World,
    ball: BodyId,
    links: Vec<BodyId>,
}

fn build(scene: &TetherScene) -> Rig {
    let mut w = World::new(
        scene.dt,
        Vector3::new(0.0, 0.0, -scene.gravity),
        scene.solver_iterations,
    );
    // The floor: a slab whose top is z = 0.
    w.add(
        &BodySpec::new(Motion::Fixed, Isometry3::translation(0.0, 0.0, -0.05)).part(
            Part::new(Shape::Cuboid {
                half: Vector3::new(4.0, 4.0, 0.05),
            })
            .friction(0.4),
        ),
    );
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
    let tilt = UnitQuaternion::rotation_between(&Vector3::z(), &(-down))
        .unwrap_or_else(UnitQuaternion::identity);
    let at = |c: Vector3<f64>| Isometry3::from_parts(nalgebra::Translation3::from(c), tilt);
    // The root is the ceiling slab (bottom at z = ceiling): the first link is
    // jointed to it, so only that pair does not collide.
    let root = w.add(
        &BodySpec::new(Motion::Fixed, at(anchor)).part(
            Part::new(Shape::Cuboid {
                half: Vector3::new(4.0, 4.0, 0.05),
            })
            .at(tilt.inverse() * Isometry3::translation(0.0, 0.0, 0.05))
            .friction(0.4),
        ),
    );
    let l = scene.link();
    let half = (l / 2.0 - scene.string_radius).max(l / 8.0);
    let seg_mass = scene.string_mass / scene.segments as f64;
    let mut parent: BodyId = root;
    let mut parent_anchor = Vector3::zeros();
    let mut links = Vec::with_capacity(scene.segments);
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
        links.push(seg);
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
    Rig { w, ball, links }
}

impl Rig {
    /// The string's joint points: anchor, the end of every link on each side
    /// of a joint (taken as the midpoint), and the ball's attachment; and the
    /// sum of the joint gaps (the string's stretch).
    fn string(&self, scene: &TetherScene) -> (Vec<Vector3<f64>>, f64) {
        let l = scene.link();
        let up = Point3::new(0.0, 0.0, l / 2.0);
        let dn = Point3::new(0.0, 0.0, -l / 2.0);
        let mut pts = vec![scene.anchor()];
        let mut gap = 0.0;
        let mut prev = scene.anchor();
        for &id in &self.links {
            let p = self.w.pose(id);
            let top = (p * up).coords;
            gap += (top - prev).norm();
            let i = pts.len() - 1;
            pts[i] = 0.5 * (pts[i] + top);
            pts.push((p * dn).coords);
            prev = (p * dn).coords;
        }
        let b = self.w.pose(self.ball);
        let att = (b * Point3::new(0.0, 0.0, scene.ball_radius)).coords;
        gap += (att - prev).norm();
        let i = pts.len() - 1;
        pts[i] = 0.5 * (pts[i] + att);
        (pts, gap)
    }
}

/// Free length: the chain beyond the last joint point that touches the pole
/// (within 2 mm of its surface, below its top), or the whole string.
fn free_length(scene: &TetherScene, pts: &[Vector3<f64>]) -> f64 {
    let touch = scene.pole_radius + scene.string_radius + 0.002;
    let last = pts
        .iter()
        .enumerate()
        .skip(1)
        .filter(|(_, p)| p.xy().norm() <= touch && p.z <= scene.pole_height)
        .map(|(i, _)| i)
        .next_back()
        .unwrap_or(0);
    (scene.segments - last.min(scene.segments)) as f64 * scene.link()
}

/// Simulate one rollout: the racket follows `racket_poses` (pose at the end of
/// step k), then holds its last pose; without a racket the ball starts with
/// `ball_vel` (for physics tests) and the run lasts `duration`.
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
    let mut rig = build(scene);
    let steps = (scene.duration / scene.dt).round() as usize;
    // The first step at which the racket's tip comes within reach (0.35 m) of
    // the resting string's lower half or the ball; physics starts 0.1 s earlier.
    let start = match racket {
        Some((tool, poses)) => {
            let a = 0.5 * (scene.anchor() + scene.ball_rest());
            let b = scene.ball_rest();
            let near = poses.iter().position(|p| {
                let tip = (p * Point3::from(tool.tip)).coords;
                segment_distance(&tip, &a, &b) < 0.35 + scene.ball_radius
            });
            near.unwrap_or(poses.len())
                .saturating_sub((0.1 / scene.dt).round() as usize)
                .min(steps)
        }
        None => 0,
    };
    let kick = ball_vel * (scene.ball_mass / scene.dt);
    let racket_body = racket.map(|(tool, poses)| {
        let first = if start == 0 { 0 } else { start - 1 };
        let pose = poses
            .get(first)
            .or(poses.last())
            .copied()
            .unwrap_or_else(Isometry3::identity);
        let mut spec = BodySpec::new(Motion::Kinematic, pose).soft_ccd(10.0 * scene.dt);
        for p in &tool.parts {
            spec = spec.part(p.clone());
        }
        (rig.w.add(&spec), tool, poses)
    });
    let tip_at = |t: &Tool, p: &Isometry3<f64>| (p * Point3::from(t.tip)).coords;
    let azimuth = |p: &Vector3<f64>| p.y.atan2(p.x);
    let p0 = rig.w.position(rig.ball);
    let (pts0, _) = rig.string(scene);
    let mut run = TetherRun {
        times: vec![0.0],
        ball: vec![p0],
        winding: vec![azimuth(&p0)],
        free_length: vec![free_length(scene, &pts0)],
        string: vec![pts0.clone()],
        max_stretch: 0.0,
        racket: Vec::new(),
        hit: if racket_body.is_none() && ball_vel.norm() > 0.0 {
            Some(0.0)
        } else {
            None
        },
    };
    if let Some((_, t, poses)) = &racket_body {
        run.racket
            .push(tip_at(t, poses.first().unwrap_or(&Isometry3::identity())));
    }
    // Before `start` the scene rests: record it without stepping.
    for k in 0..start {
        run.times.push((k + 1) as f64 * scene.dt);
        run.ball.push(p0);
        run.winding.push(run.winding[0]);
        run.free_length.push(run.free_length[0]);
        run.string.push(pts0.clone());
        if let Some((_, t, poses)) = &racket_body {
            run.racket.push(tip_at(t, &poses[k.min(poses.len() - 1)]));
        }
    }
    for k in start..steps {
        if let Some((id, _, poses)) = &racket_body {
            if let Some(p) = poses.get(k) {
                rig.w.set_kinematic_target(*id, p);
            }
        }
        if k == 0 && kick.norm() > 0.0 {
            rig.w.add_force(rig.ball, &kick);
        }
        rig.w.step();
        if k == 0 {
            rig.w.clear_force(rig.ball);
        }
        let t = (k + 1) as f64 * scene.dt;
        let p = rig.w.position(rig.ball);
        // Unwrap: add the smallest turn that takes the last angle to the new azimuth.
        let last = run.winding[run.winding.len() - 1];
        run.winding.push(last + wrap_pi(azimuth(&p) - last));
        run.times.push(t);
        run.ball.push(p);
        let (pts, gap) = rig.string(scene);
        run.max_stretch = run.max_stretch.max(gap / scene.string_length);
        run.free_length.push(free_length(scene, &pts));
        run.string.push(pts);
        if let Some((id, tool, _)) = &racket_body {
            run.racket.push(tip_at(tool, &rig.w.pose(*id)));
            if run.hit.is_none() && rig.w.touching(*id, rig.ball) {
                run.hit = Some(t);
            }
        }
        if racket_body.is_some() && run.hit.is_some_and(|h| t >= h + scene.window - 1e-9) {
            break;
        }
    }
    if run.ball.iter().any(|p| !p.iter().all(|x| x.is_finite())) {
        return Err(Error::numerical(
            "tetherball: the simulation produced a non-finite ball position",
        ));
    }
    Ok(run)
}

/// Distance from `p` to the segment [a, b].
fn segment_distance(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let ab = b - a;
    let s = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
    (p - (a + ab * s)).norm()
}

/// An angle difference brought into [−π, π).
fn wrap_pi(d: f64) -> f64 {
    use std::f64::consts::PI;
    (d + PI).rem_euclid(2.0 * PI) - PI
}
