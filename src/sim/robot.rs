//! Robots from URDF: a serial kinematic chain from the root link to a tip link
//! (the deepest leaf, or one named by the caller), with forward kinematics,
//! the geometric Jacobian and damped-least-squares inverse kinematics.
//!
//! Only kinematics live here (no masses, no collision shapes): the chain is a
//! list of fixed origin transforms, each followed by the motion of one joint
//! (a rotation about its axis, a translation along it, or nothing). The shipped
//! robots (`planar7`, `kuka_lwr4`, `barrett_wam`) are compiled into the binary.

use crate::error::{Error, Result};
use crate::math::Matrix;
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;

#[path = "robot_ik.rs"]
mod ik;
pub use ik::{IkOptions, IkResult};

/// The URDF sources of the built-in robots: (name, XML).
pub const BUILTIN: &[(&str, &str)] = &[
    ("planar7", include_str!("../../robots/planar7.urdf")),
    ("kuka_lwr4", include_str!("../../robots/kuka_lwr4.urdf")),
    ("barrett_wam", include_str!("../../robots/barrett_wam.urdf")),
];

/// How a chain step moves.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
enum Motion {
    /// A fixed joint: the origin transform only.
    Fixed,
    /// Rotation by q about the unit axis (in the joint frame).
    Revolute(Vector3<f64>),
    /// Translation by q along the unit axis (in the joint frame).
    Prismatic(Vector3<f64>),
}

/// One joint of the chain: its origin in the parent link's frame, then its motion.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Step {
    origin: Isometry3<f64>,
    motion: Motion,
}

/// A serial kinematic chain read from a URDF.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Robot {
    name: String,
    base_link: String,
    tip_link: String,
    steps: Vec<Step>,
    joint_names: Vec<String>,
    limits: Vec<(f64, f64)>,
    velocity_limits: Vec<f64>,
}

/// URDF messages quote names and parser text from the file: cut to
/// [`crate::error::PARSER_MESSAGE_CHARS`] characters, so an error never shows
/// more than that of a file.
fn parse_err(source: &str, msg: impl Into<String>) -> Error {
    Error::Parse {
        file: source.to_string(),
        line: 0,
        msg: crate::error::bounded(&msg.into(), crate::error::PARSER_MESSAGE_CHARS),
    }
}

/// A URDF error at the element `<tag ... name="name">` (its 1-based line in
/// `xml`; urdf-rs keeps no positions, so the element is found in the text).
fn parse_err_at(source: &str, xml: &str, tag: &str, name: &str, msg: impl Into<String>) -> Error {
    let open = format!("<{tag}");
    let (dq, sq) = (format!("name=\"{name}\""), format!("name='{name}'"));
    let line = xml
        .lines()
        .position(|l| l.contains(&open) && (l.contains(&dq) || l.contains(&sq)))
        .map_or(0, |i| i + 1);
    Error::Parse {
        file: source.to_string(),
        line,
        msg: crate::error::bounded(&msg.into(), crate::error::PARSER_MESSAGE_CHARS),
    }
}

/// The 1-based line an XML parser's message names (`... line 3 ...`), if any.
fn line_in_message(msg: &str) -> usize {
    let lower = msg.to_lowercase();
    lower
        .match_indices("line")
        .find_map(|(i, _)| {
            let digits: String = lower[i + 4..]
                .trim_start_matches([' ', ':', '='])
                .chars()
                .take_while(|c| c.is_ascii_digit())
                .collect();
            digits.parse().ok()
        })
        .unwrap_or(0)
}

fn pose_to_isometry(p: &urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = p.xyz.0;
    let [r, pi, ya] = p.rpy.0;
    // URDF rpy: fixed-axis roll about x, then pitch about y, then yaw about z,
    // i.e. R = Rz(yaw) Ry(pitch) Rx(roll) — exactly nalgebra's from_euler_angles.
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, pi, ya),
    )
}

impl Robot {
    /// Load a URDF file; the chain runs from the root link to the deepest leaf.
    pub fn from_urdf_file(path: &Path) -> Result<Robot> {
        let xml = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_urdf_str(&xml, &path.display().to_string())
    }

    /// Parse URDF text (`source_name` names it in error messages); the chain
    /// runs from the root link to the deepest leaf.
    pub fn from_urdf_str(xml: &str, source_name: &str) -> Result<Robot> {
        Self::from_urdf_str_to(xml, source_name, None)
    }

    /// A built-in robot by name: "planar7", "kuka_lwr4" or "barrett_wam".
    pub fn builtin(name: &str) -> Result<Robot> {
        match BUILTIN.iter().find(|(n, _)| *n == name) {
            Some((n, xml)) => Self::from_urdf_str(xml, &format!("robots/{n}.urdf")),
            None => Err(Error::invalid(format!(
                "unknown built-in robot \"{name}\"; built-in robots are: {}",
                BUILTIN
                    .iter()
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", ")
            ))),
        }
    }

    /// A built-in name or a path to a URDF file.
    pub fn open(name_or_path: &str) -> Result<Robot> {
        if BUILTIN.iter().any(|(n, _)| *n == name_or_path) {
            Self::builtin(name_or_path)
        } else {
            Self::from_urdf_file(Path::new(name_or_path))
        }
    }

    /// Parse URDF text with the chain ending at `tip` (a link name), or at the
    /// deepest leaf (most movable joints from the root) when `tip` is `None`.
    pub fn from_urdf_str_to(xml: &str, source_name: &str, tip: Option<&str>) -> Result<Robot> {
        let urdf = urdf_rs::read_from_string(xml).map_err(|e| {
            let msg = e.to_string();
            Error::Parse {
                file: source_name.to_string(),
                line: line_in_message(&msg),
                msg: format!(
                    "not a valid URDF: {}",
                    crate::error::bounded(&msg, crate::error::PARSER_MESSAGE_CHARS)
                ),
            }
        })?;
        Self::from_urdf(&urdf, source_name, xml, tip)
    }

    fn from_urdf(urdf: &urdf_rs::Robot, src: &str, xml: &str, tip: Option<&str>) -> Result<Robot> {
        if urdf.links.is_empty() {
            return Err(parse_err(src, "the URDF has no links"));
        }
        let links: HashMap<&str, usize> = urdf
            .links
            .iter()
            .enumerate()
            .map(|(i, l)| (l.name.as_str(), i))
            .collect();
        // parent link of each child, through which joint.
        let mut parent_joint: HashMap<&str, usize> = HashMap::new();
        let mut children: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
        for (j, joint) in urdf.joints.iter().enumerate() {
            for (role, link) in [("parent", &joint.parent.link), ("child", &joint.child.link)] {
                if !links.contains_key(link.as_str()) {
                    return Err(parse_err_at(
                        src,
                        xml,
                        "joint",
                        &joint.name,
                        format!(
                            "joint \"{}\" names {role} link \"{link}\", which is not defined",
                            joint.name
                        ),
                    ));
                }
            }
            if let Some(&other) = parent_joint.get(joint.child.link.as_str()) {
                return Err(parse_err_at(
                    src,
                    xml,
                    "joint",
                    &joint.name,
                    format!(
                        "link \"{}\" is the child of two joints (\"{}\" and \"{}\"): a URDF must be a tree",
                        joint.child.link, urdf.joints[other].name, joint.name
                    ),
                ));
            }
            parent_joint.insert(joint.child.link.as_str(), j);
            children
                .entry(joint.parent.link.as_str())
                .or_default()
                .push(j);
        }
        let roots: Vec<&str> = urdf
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|l| !parent_joint.contains_key(l))
            .collect();
        let root = match roots.as_slice() {
            [r] => *r,
            [] => {
                return Err(parse_err(
                    src,
                    "every link is some joint's child, so the joints form a loop and there is no root link",
                ))
            }
            many => {
                return Err(parse_err_at(
                    src,
                    xml,
                    "link",
                    many[1],
                    format!(
                        "the URDF has {} root links ({}); a robot needs exactly one",
                        many.len(),
                        many.join(", ")
                    ),
                ))
            }
        };
        // Walk the tree from the root (depth-first); a loop not through the
        // root would leave links unvisited.
        let mut depth: HashMap<&str, (usize, usize)> = HashMap::new(); // (movable, all)
        depth.insert(root, (0, 0));
        let mut stack = vec![root];
        let mut order = vec![root];
        while let Some(l) = stack.pop() {
            let (m, a) = depth[l];
            for &j in children.get(l).map(|v| v.as_slice()).unwrap_or(&[]) {
                let joint = &urdf.joints[j];
                let movable = !matches!(joint.joint_type, urdf_rs::JointType::Fixed);
                let c = joint.child.link.as_str();
                if depth.contains_key(c) {
                    return Err(parse_err_at(
                        src,
                        xml,
                        "joint",
                        &joint.name,
                        format!("joint \"{}\" closes a loop at link \"{c}\"", joint.name),
                    ));
                }
                depth.insert(c, (m + movable as usize, a + 1));
                order.push(c);
                stack.push(c);
            }
        }
        if depth.len() != urdf.links.len() {
            let lost: Vec<&str> = urdf
                .links
                .iter()
                .map(|l| l.name.as_str())
                .filter(|l| !depth.contains_key(l))
                .collect();
            return Err(parse_err_at(
                src,
                xml,
                "link",
                lost[0],
                format!(
                    "links {} are not connected to the root link \"{root}\" (a loop?)",
                    lost.join(", ")
                ),
            ));
        }
        let tip_link: &str = match tip {
            Some(t) => {
                if !links.contains_key(t) {
                    return Err(parse_err(
                        src,
                        format!("the tip link \"{t}\" is not defined in the URDF"),
                    ));
                }
                t
            }
            None => {
                // The deepest leaf: most movable joints, then most joints, then
                // first in file order.
                let mut best = root;
                for l in &order {
                    if depth[l] > depth[best] {
                        best = l;
                    }
                }
                best
            }
        };
        // The chain: walk up from the tip.
        let mut chain: Vec<usize> = Vec::new();
        let mut cur = tip_link;
        while let Some(&j) = parent_joint.get(cur) {
            chain.push(j);
            cur = urdf.joints[j].parent.link.as_str();
        }
        chain.reverse();
        let mut steps = Vec::new();
        let mut joint_names = Vec::new();
        let mut limits = Vec::new();
        let mut velocity_limits = Vec::new();
        for &j in &chain {
            let joint = &urdf.joints[j];
            let origin = pose_to_isometry(&joint.origin);
            let axis = || -> Result<Vector3<f64>> {
                let a = Vector3::from(joint.axis.xyz.0);
                if !(a.iter().all(|x| x.is_finite()) && a.norm() > 1e-12) {
                    return Err(parse_err(
                        src,
                        format!(
                            "joint \"{}\" has a zero or invalid axis {:?}",
                            joint.name,
                            a.as_slice()
                        ),
                    ));
                }
                Ok(a.normalize())
            };
            let motion = match joint.joint_type {
                urdf_rs::JointType::Fixed => Motion::Fixed,
                urdf_rs::JointType::Revolute => Motion::Revolute(axis()?),
                urdf_rs::JointType::Continuous => Motion::Revolute(axis()?),
                urdf_rs::JointType::Prismatic => Motion::Prismatic(axis()?),
                ref other => {
                    return Err(parse_err(
                        src,
                        format!(
                            "joint \"{}\" is of type {other:?}, which a serial chain cannot use (revolute, continuous, prismatic and fixed joints are supported)",
                            joint.name
                        ),
                    ))
                }
            };
            if joint.mimic.is_some() && motion != Motion::Fixed {
                return Err(parse_err(
                    src,
                    format!(
                        "joint \"{}\" mimics another joint, which is not supported",
                        joint.name
                    ),
                ));
            }
            if motion != Motion::Fixed {
                let lim = &joint.limit;
                let (lo, hi) = if joint.joint_type == urdf_rs::JointType::Continuous {
                    (f64::NEG_INFINITY, f64::INFINITY)
                } else {
                    if !(lim.lower.is_finite() && lim.upper.is_finite() && lim.lower < lim.upper) {
                        return Err(parse_err(
                            src,
                            format!(
                                "joint \"{}\" needs limits with lower < upper, got lower = {} and upper = {}",
                                joint.name, lim.lower, lim.upper
                            ),
                        ));
                    }
                    (lim.lower, lim.upper)
                };
                joint_names.push(joint.name.clone());
                limits.push((lo, hi));
                velocity_limits.push(if lim.velocity > 0.0 {
                    lim.velocity
                } else {
                    f64::INFINITY
                });
            }
            steps.push(Step { origin, motion });
        }
        if joint_names.is_empty() {
            return Err(parse_err(
                src,
                format!("the chain from \"{root}\" to \"{tip_link}\" has no movable joint"),
            ));
        }
        Ok(Robot {
            name: urdf.name.clone(),
            base_link: root.to_string(),
            tip_link: tip_link.to_string(),
            steps,
            joint_names,
            limits,
            velocity_limits,
        })
    }

    /// The robot's name from the URDF.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The root link (the base frame).
    pub fn base_link(&self) -> &str {
        &self.base_link
    }

    /// The link whose frame is the end effector.
    pub fn tip_link(&self) -> &str {
        &self.tip_link
    }

    /// Number of movable joints.
    pub fn dof(&self) -> usize {
        self.joint_names.len()
    }

    /// The movable joints' names, base to tip.
    pub fn joint_names(&self) -> &[String] {
        &self.joint_names
    }

    /// (lower, upper) position limits per joint (rad or m; ±∞ for continuous joints).
    pub fn limits(&self) -> &[(f64, f64)] {
        &self.limits
    }

    /// Velocity limits per joint (∞ where the URDF gives none).
    pub fn velocity_limits(&self) -> &[f64] {
        &self.velocity_limits
    }

    fn check_q(&self, q: &[f64]) -> Result<()> {
        if q.len() != self.dof() {
            return Err(Error::invalid(format!(
                "robot \"{}\" has {} joints, but q has {} entries",
                self.name,
                self.dof(),
                q.len()
            )));
        }
        if q.iter().any(|x| !x.is_finite()) {
            return Err(Error::invalid("joint angles q contain NaN or infinity"));
        }
        Ok(())
    }

    /// Walk the chain: calls `visit(frame, motion)` for each movable joint with
    /// the joint's frame in the base frame (before its own motion) and returns
    /// the tip frame.
    fn walk(&self, q: &[f64], mut visit: impl FnMut(&Isometry3<f64>, &Motion)) -> Isometry3<f64> {
        let mut t = Isometry3::identity();
        let mut k = 0;
        for s in &self.steps {
            t *= s.origin;
            match s.motion {
                Motion::Fixed => {}
                Motion::Revolute(a) => {
                    visit(&t, &s.motion);
                    t *= UnitQuaternion::from_axis_angle(&Unit::new_unchecked(a), q[k]);
                    k += 1;
                }
                Motion::Prismatic(a) => {
                    visit(&t, &s.motion);
                    t *= Translation3::from(a * q[k]);
                    k += 1;
                }
            }
        }
        t
    }

    /// The end-effector frame in the base frame.
    pub fn fk_pose(&self, q: &[f64]) -> Result<Isometry3<f64>> {
        self.check_q(q)?;
        Ok(self.walk(q, |_, _| {}))
    }

    /// The end-effector position in the base frame.
    pub fn fk(&self, q: &[f64]) -> Result<Vector3<f64>> {
        Ok(self.fk_pose(q)?.translation.vector)
    }

    /// Points for drawing: the base, each movable joint's origin, the tip
    /// (dof + 2 points).
    pub fn link_positions(&self, q: &[f64]) -> Result<Vec<Vector3<f64>>> {
        self.check_q(q)?;
        let mut pts = vec![Vector3::zeros()];
        let tip = self.walk(q, |t, _| pts.push(t.translation.vector));
        pts.push(tip.translation.vector);
        Ok(pts)
    }

    /// The geometric Jacobian of the end effector, 6 × dof: rows 0..3 the
    /// linear velocity, rows 3..6 the angular velocity, both in the base frame.
    ///
    /// Revolute joint i with world axis zᵢ at pᵢ: [zᵢ × (p_e − pᵢ); zᵢ];
    /// prismatic: [zᵢ; 0].
    pub fn jacobian(&self, q: &[f64]) -> Result<Matrix> {
        self.check_q(q)?;
        let mut axes: Vec<(Vector3<f64>, Vector3<f64>, bool)> = Vec::with_capacity(self.dof());
        let tip = self.walk(q, |t, m| match m {
            Motion::Revolute(a) => axes.push((t.translation.vector, t.rotation * a, true)),
            Motion::Prismatic(a) => axes.push((t.translation.vector, t.rotation * a, false)),
            Motion::Fixed => {}
        });
        let pe = tip.translation.vector;
        let mut j = Matrix::zeros(6, self.dof());
        for (i, (p, z, rev)) in axes.iter().enumerate() {
            let (lin, ang) = if *rev {
                (z.cross(&(pe - p)), *z)
            } else {
                (*z, Vector3::zeros())
            };
            for r in 0..3 {
                j[(r, i)] = lin[r];
                j[(r + 3, i)] = ang[r];
            }
        }
        Ok(j)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtins_load() {
        for (n, _) in BUILTIN {
            let r = Robot::builtin(n).unwrap();
            assert_eq!(r.dof(), 7, "{n}");
        }
    }

    #[test]
    fn rpy_convention_matches_urdf() {
        // rpy = (0, 0, π/2) rotates x onto y.
        let p = urdf_rs::Pose {
            xyz: urdf_rs::Vec3([0.0; 3]),
            rpy: urdf_rs::Vec3([0.0, 0.0, std::f64::consts::FRAC_PI_2]),
        };
        let v = pose_to_isometry(&p) * nalgebra::Point3::new(1.0, 0.0, 0.0);
        assert!((v - nalgebra::Point3::new(0.0, 1.0, 0.0)).norm() < 1e-12);
        // roll then pitch (fixed axes): Rz Ry Rx applied to z with roll=π/2 → -y, then pitch about y keeps -y.
        let p = urdf_rs::Pose {
            xyz: urdf_rs::Vec3([0.0; 3]),
            rpy: urdf_rs::Vec3([
                std::f64::consts::FRAC_PI_2,
                std::f64::consts::FRAC_PI_2,
                0.0,
            ]),
        };
        let v = pose_to_isometry(&p) * nalgebra::Point3::new(0.0, 0.0, 1.0);
        assert!((v - nalgebra::Point3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
    }
}
