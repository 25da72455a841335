//! The tetherball world (Daniel et al. 2012: "a ball fixed with a string on
//! the ceiling, winding around a pole"): a floor, a ceiling, a vertical pole
//! from the floor to the ceiling, a ball on a string anchored to the ceiling
//! just beside the pole, and a racket that is a kinematic body driven along
//! given poses (the task computes them from the Barrett WAM's kinematics).
//!
//! The ball, the racket, the pole, the floor and the ceiling are rapier
//! bodies. The string is a chain of short links (point masses at their ends,
//! [`super::string::StringChain`]) from the ceiling anchor to the top of the
//! ball, solved directly after each rapier step with the ball as its last
//! mass, its pull handed back to the ball; its particles collide with the
//! pole (with friction), the floor and the ceiling, so it wraps around the
//! pole by contact: each turn lays about 2π(r_pole + r_string) of string on
//! the pole and the free length (from the last pole contact to the ball)
//! shortens, which spins the ball up (its angular momentum about the pole is
//! nearly kept). The chain must be fine against the pole's circumference
//! (default 2.5 cm links on a 19 cm circumference), or it wraps as a polygon
//! that catches. The string does not collide with the racket (the racket hits
//! the ball, below the string, and leaves upwards). Earlier versions made the
//! string of rapier capsules and ball joints: 3–6 % stretched and 40–100 ms
//! per rollout; see `string.rs` for why the chain is solved by hand.
//! Frame: z up, the floor at z = 0, the pole's axis is the z axis; the anchor
//! is at (pole_radius + string_radius + anchor_gap, 0, ceiling) and the ball
//! rests against the pole on the +x side. The winding angle φ(t) is the
//! unwrapped azimuth of the ball about the pole's axis; φ > 0 is anticlockwise
//! seen from above.
//!
//! Every run from rest starts from the settled scene (the string sagged under
//! its weight, the ball resting on the pole; computed once per scene), and
//! nothing happens before the racket comes near: the simulation starts two
//! steps before any racket part first comes within 5 cm of the resting string
//! or ball (until then the resting state is recorded), and it stops `window`
//! seconds after the first hit, once the winding speed over that window is
//! known. Runs without a racket start from a [`Launch`]: a push of the
//! resting ball, or a conical-pendulum orbit (the physics tests' steady
//! winding).

use super::physics::{part_gap, poses_finite, BodyId, BodySpec, Motion, Part, Shape, Tool, World};
use super::string::{Obstacles, StringChain};
use crate::error::{Error, Result};
use nalgebra::{Isometry3, Point3, Vector3};
use std::sync::{Arc, Mutex};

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
    /// Radius of the string (its contact skin with pole, floor and ceiling, m).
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
    /// Rapier solver iterations per step (the ball's contacts).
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
    /// The string's points (the anchor, then every link's end) per time.
    pub string: Vec<Vec<Vector3<f64>>>,
    /// Largest stretch of the string over the rollout: Σ of the links' lengths
    /// beyond their rest lengths / the string's length.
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

/// The bodies of a built scene: rapier's world (floor, pole, ceiling, the
/// ball and, once added, the racket) and the string, solved directly.
struct Rig {
    w: World,
    ball: BodyId,
    chain: StringChain,
}

/// Physics steps per recorded step (`dt`): the string moves at most a few
/// centimetres per step even at 8 m/s, never a pole's width.
const SUBSTEPS: usize = 2;

fn build(scene: &TetherScene, rest: Vector3<f64>) -> Rig {
    let mut w = World::new(
        scene.dt / SUBSTEPS as f64,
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
    // The ceiling: a slab whose bottom is z = ceiling.
    w.add(
        &BodySpec::new(
            Motion::Fixed,
            Isometry3::translation(0.0, 0.0, scene.ceiling + 0.05),
        )
        .part(
            Part::new(Shape::Cuboid {
                half: Vector3::new(4.0, 4.0, 0.05),
            })
            .friction(0.4),
        ),
    );
    let anchor = scene.anchor();
    let ball = w.add(
        &BodySpec::new(
            Motion::Dynamic,
            Isometry3::translation(rest.x, rest.y, rest.z),
        )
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
    // The string straight from the anchor to the top of the ball; its last
    // link, the ball's radius long, ends at the ball's centre, so the string
    // pulls through the centre and the ball's spin is its own.
    let top = rest + (anchor - rest).normalize() * scene.ball_radius;
    let points: Vec<Vector3<f64>> = (0..=scene.segments)
        .map(|i| anchor + (top - anchor) * (i as f64 / scene.segments as f64))
        .collect();
    let chain = StringChain::new(
        &points,
        (rest, scene.ball_radius),
        scene.string_mass,
        scene.string_radius,
        scene.damping,
    );
    Rig { w, ball, chain }
}

impl Rig {
    /// What the string's particles collide with.
    fn obstacles(scene: &TetherScene) -> Obstacles {
        Obstacles {
            pole_radius: scene.pole_radius,
            pole_height: scene.pole_height,
            floor: 0.0,
            ceiling: scene.ceiling,
            friction: STRING_FRICTION,
        }
    }

    /// One physics step: rapier moves the ball (gravity, racket, pole, floor,
    /// ceiling), then the string is solved with the ball as its last mass,
    /// and its pull (the correction to the ball) is given back to the ball.
    fn step(&mut self, scene: &TetherScene) {
        self.w.step();
        let h = self.w.dt();
        let c = self.w.position(self.ball);
        let g = Vector3::new(0.0, 0.0, -scene.gravity);
        let dx = self
            .chain
            .step(h, &g, &c, 1.0 / scene.ball_mass, &Self::obstacles(scene));
        self.w.shift(self.ball, &dx, &(dx / h));
    }

    /// The string's points (the anchor, then its particles) and its stretch:
    /// Σ of the segments' lengths beyond their rest lengths (m).
    fn string(&self) -> (Vec<Vector3<f64>>, f64) {
        let c = self.w.position(self.ball);
        (self.chain.x.clone(), self.chain.stretch(&c))
    }
}

/// Coulomb friction between string and pole.
const STRING_FRICTION: f64 = 0.3;

/// Free length: the string from its last contact with the pole to the ball
/// (m). A link touches the pole when its axis comes within 2 mm of the
/// pole's surface plus the string's radius (below the pole's top); the free
/// part starts at that closest point, so the figure does not jump by whole
/// links as long links lie on the pole as a polygon. The whole string if no
/// link touches.
fn free_length(scene: &TetherScene, pts: &[Vector3<f64>]) -> f64 {
    let touch = scene.pole_radius + scene.string_radius + 0.002;
    let l = scene.link();
    let n = pts.len().saturating_sub(1);
    for i in (0..n).rev() {
        let (a, b) = (pts[i], pts[i + 1]);
        let ab = (b - a).xy();
        let s = if ab.norm_squared() > 0.0 {
            (-a.xy().dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let c = a + (b - a) * s;
        if c.xy().norm() <= touch && c.z <= scene.pole_height {
            return (n - i - 1) as f64 * l + (1.0 - s) * l;
        }
    }
    scene.string_length
}

/// How the ball starts in a run without a racket (physics tests): the string
/// straight and tilted by `tilt` (rad) from the vertical towards +x (never
/// less than the resting tilt, where the ball touches the pole), every body
/// of the string and the ball turning at `spin` (rad/s) about the anchor's
/// vertical, and the ball pushed by `push` (m/s) on top.
#[derive(Clone, Debug, PartialEq)]
pub struct Launch {
    /// The string's angle from the vertical (rad).
    pub tilt: f64,
    /// Rigid turning rate about the vertical through the anchor (rad/s),
    /// positive = anticlockwise seen from above.
    pub spin: f64,
    /// Extra velocity of the ball (m/s).
    pub push: Vector3<f64>,
}

impl Launch {
    /// The resting ball pushed by `v` (m/s).
    pub fn push(v: Vector3<f64>) -> Self {
        Launch {
            tilt: 0.0,
            spin: 0.0,
            push: v,
        }
    }

    /// A conical pendulum about the anchor's vertical at string angle `tilt`:
    /// ω² = g / (L cos θ) with L the anchor–ball centre distance; `sign` < 0
    /// turns clockwise.
    pub fn conical(scene: &TetherScene, tilt: f64, sign: f64) -> Self {
        let reach = scene.string_length + scene.ball_radius;
        Launch {
            tilt,
            spin: sign.signum() * (scene.gravity / (reach * tilt.cos())).sqrt(),
            push: Vector3::zeros(),
        }
    }

    /// Where the ball's centre starts.
    pub fn ball(&self, scene: &TetherScene) -> Vector3<f64> {
        if self.at_rest(scene) {
            return scene.ball_rest();
        }
        let reach = scene.string_length + scene.ball_radius;
        scene.anchor() + reach * Vector3::new(self.tilt.sin(), 0.0, -self.tilt.cos())
    }

    /// True when the string starts hanging at rest (tilt no more than the
    /// resting tilt): the run then starts from the settled scene.
    pub fn at_rest(&self, scene: &TetherScene) -> bool {
        let (rest, a) = (scene.ball_rest(), scene.anchor());
        let reach = scene.string_length + scene.ball_radius;
        self.tilt <= ((rest.x - a.x) / reach).clamp(-1.0, 1.0).asin()
    }
}

/// Simulate one rollout: the racket follows `racket_poses` (pose at the end of
/// step k), then holds its last pose; without a racket the ball starts with
/// `ball_vel` (for physics tests) and the run lasts `duration`.
pub fn simulate(
    scene: &TetherScene,
    racket: Option<(&Tool, &[Isometry3<f64>])>,
    ball_vel: &Vector3<f64>,
) -> Result<TetherRun> {
    run(scene, racket, &Launch::push(*ball_vel))
}

/// Simulate a run without a racket from `launch`, for `duration`.
pub fn simulate_launch(scene: &TetherScene, launch: &Launch) -> Result<TetherRun> {
    run(scene, None, launch)
}

/// The settled scene, shared: the ball's pose and the string's particles.
type Rest = Arc<(Isometry3<f64>, Vec<Vector3<f64>>)>;

/// How long the built scene settles (s), with strong damping, into the rest
/// state every run from rest starts from.
const SETTLE: f64 = 1.5;

/// Linear and angular damping (1/s) while settling: the string's slowest
/// swing (about 0.5 Hz) decays by e^-{SETTLE·SETTLE_DAMPING} = e^-12.
const SETTLE_DAMPING: f64 = 8.0;

/// The scene at rest: the ball's pose and the string's particles. `build`
/// lays the string straight from the anchor to the ball beside the pole,
/// which is not an equilibrium: the string's own weight sags it and the ball
/// settles onto the pole. A run that starts from the built state therefore depends on when its
/// physics starts (a hit after the racket's whole approach, or only just
/// before the hit, differed by 9 % in reward); every run from rest starts from
/// this settled state instead. Memoised per scene: it costs as much as a
/// rollout.
fn settled(scene: &TetherScene) -> Rest {
    static CACHE: Mutex<Vec<(TetherScene, Rest)>> = Mutex::new(Vec::new());
    if let Some((_, p)) = CACHE
        .lock()
        .map(|c| c.iter().find(|(s, _)| s == scene).cloned())
        .ok()
        .flatten()
    {
        return p;
    }
    let calm = TetherScene {
        damping: SETTLE_DAMPING,
        ..scene.clone()
    };
    let mut rig = build(&calm, scene.ball_rest());
    for _ in 0..(SETTLE / scene.dt).round() as usize * SUBSTEPS {
        rig.step(&calm);
    }
    let poses: Rest = Arc::new((rig.w.pose(rig.ball), rig.chain.x.clone()));
    if let Ok(mut c) = CACHE.lock() {
        if c.len() >= 16 {
            c.remove(0);
        }
        c.push((scene.clone(), poses.clone()));
    }
    poses
}

/// How near (m) the racket may come to the resting string or ball before the
/// physics must run: rapier's contact prediction distance (2 cm) plus what a
/// racket at up to 6 m/s travels in a 5 ms step (3 cm).
const NEAR: f64 = 0.05;

fn run(
    scene: &TetherScene,
    racket: Option<(&Tool, &[Isometry3<f64>])>,
    launch: &Launch,
) -> Result<TetherRun> {
    scene.validate()?;
    let ball_vel = &launch.push;
    if !(ball_vel.iter().all(|x| x.is_finite())
        && launch.tilt.is_finite()
        && launch.spin.is_finite())
    {
        return Err(Error::invalid(
            "tetherball: the ball's launch (tilt, spin, velocity) must be finite",
        ));
    }
    if let Some((_, poses)) = racket {
        if !poses_finite(poses) {
            return Err(Error::invalid(
                "tetherball: the racket's poses contain NaN or infinity",
            ));
        }
    }
    let mut rig = build(scene, launch.ball(scene));
    if launch.at_rest(scene) {
        let rest = settled(scene);
        rig.w.reset_body(rig.ball, &rest.0);
        rig.chain.x.clone_from(&rest.1);
    }
    let a = scene.anchor();
    let turn = |p: &Vector3<f64>| {
        let r = p - a;
        Vector3::new(-r.y, r.x, 0.0) * launch.spin
    };
    for (x, v) in rig.chain.x.iter().zip(rig.chain.v.iter_mut()) {
        *v = turn(x);
    }
    let v0 = turn(&rig.w.position(rig.ball)) + ball_vel;
    rig.w.set_velocity(rig.ball, &v0);
    let steps = (scene.duration / scene.dt).round() as usize;
    // Until the racket first touches the string or the ball the scene rests,
    // so stepping it earlier changes nothing but the cost: physics starts two
    // steps before any part of the racket first comes within `NEAR` of the
    // resting string (straight from the anchor to the ball) or the ball. The
    // racket's tip is near the string for most of the swing-in (its handle
    // is not), so a tip-distance rule started 0.9 s too early: 45 % of the
    // demonstration's physics steps.
    let start = match racket {
        Some((tool, poses)) => {
            let string = Part::new(Shape::Capsule {
                a: scene.anchor(),
                b: launch.ball(scene)
                    + (scene.anchor() - launch.ball(scene)).normalize() * scene.ball_radius,
                radius: scene.string_radius,
            });
            let ball = Part::new(Shape::Ball {
                radius: scene.ball_radius,
            });
            let rest = Isometry3::translation(0.0, 0.0, 0.0);
            let at_ball = Isometry3::from(launch.ball(scene));
            let near = poses.iter().position(|p| {
                tool.parts.iter().any(|part| {
                    part_gap(part, p, &string, &rest, NEAR).is_some()
                        || part_gap(part, p, &ball, &at_ball, NEAR).is_some()
                })
            });
            near.unwrap_or(poses.len()).saturating_sub(2).min(steps)
        }
        None => 0,
    };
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
    let (pts0, _) = rig.string();
    let mut run = TetherRun {
        times: vec![0.0],
        ball: vec![p0],
        winding: vec![azimuth(&p0)],
        free_length: vec![free_length(scene, &pts0)],
        string: vec![pts0.clone()],
        max_stretch: 0.0,
        racket: Vec::new(),
        hit: if racket_body.is_none() && (ball_vel.norm() > 0.0 || launch.spin != 0.0) {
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
    let mut racket_at = racket_body.as_ref().map(|(id, _, _)| rig.w.pose(*id));
    for k in start..steps {
        let target = racket_body
            .as_ref()
            .and_then(|(_, _, poses)| poses.get(k).copied());
        for sub in 1..=SUBSTEPS {
            if let (Some((id, _, _)), Some(to), Some(from)) = (&racket_body, target, racket_at) {
                // The racket moves to the step's pose in equal substeps.
                let u = sub as f64 / SUBSTEPS as f64;
                rig.w.set_kinematic_target(*id, &from.lerp_slerp(&to, u));
            }
            rig.step(scene);
            if let Some((id, _, _)) = &racket_body {
                if run.hit.is_none() && rig.w.touching(*id, rig.ball) {
                    run.hit = Some((k + 1) as f64 * scene.dt);
                }
            }
        }
        if let Some(to) = target {
            racket_at = Some(to);
        }
        let t = (k + 1) as f64 * scene.dt;
        let p = rig.w.position(rig.ball);
        // Unwrap: add the smallest turn that takes the last angle to the new azimuth.
        let last = run.winding[run.winding.len() - 1];
        run.winding.push(last + wrap_pi(azimuth(&p) - last));
        run.times.push(t);
        run.ball.push(p);
        let (pts, gap) = rig.string();
        run.max_stretch = run.max_stretch.max(gap / scene.string_length);
        run.free_length.push(free_length(scene, &pts));
        run.string.push(pts);
        if let Some((id, tool, _)) = &racket_body {
            run.racket.push(tip_at(tool, &rig.w.pose(*id)));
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

/// An angle difference brought into [−π, π).
fn wrap_pi(d: f64) -> f64 {
    use std::f64::consts::PI;
    (d + PI).rem_euclid(2.0 * PI) - PI
}
