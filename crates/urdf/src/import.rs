//! URDF → SkeletonSpec.

use crate::error::{UrdfError, el};
use crate::frames::{inertia_from_urdf, inertia_in, is_finite, is_identity, pose_from_urdf, vec3};
use crate::{UNLIMITED_TRANSLATION, intermediate_link_name};
use digitus_body::{
    AxisMotion, AxisSpec, CoordinateSpec, CouplerSpec, JointSpec, MassProperties, MassSpec,
    SegmentSpec, Skeleton, SkeletonSpec,
};
use digitus_math::function::Function;
use digitus_math::{Iso3, Real};
use std::collections::HashMap;
use std::f64::consts::PI;
use std::path::Path;
use urdf_rs as u;

/// Read a skeleton from URDF text.
///
/// * Every `<link>` becomes a segment of the same name whose frame is the
///   link frame, except the intermediate links of multi-axis joints (below).
///   Its mass is [`MassSpec::Explicit`] with the centre of mass at the
///   inertial origin and the inertia rotated by the inertial `rpy` into link
///   axes; a link with mass 0 (or without `<inertial>`) is [`MassSpec::None`]
///   (any inertia it states is ignored). Visual and collision geometry and
///   materials are ignored.
/// * `revolute` and `continuous` URDF joints become a rotation axis,
///   `prismatic` a translation axis, `fixed` a weld; `floating`, `planar` and
///   `spherical` are [`UrdfError::Unsupported`]. The joint frame in the
///   parent is the URDF `<origin>`, the joint frame in the child the identity.
/// * Every moving URDF joint has a coordinate named after it, with the range
///   `[lower, upper]` of its `<limit>` and `clamped = true`. `continuous`
///   joints get `[-π, π]` and `clamped = false`; a missing (infinite, URDF
///   1.2) bound is `∓π` rad for rotations and `∓`[`UNLIMITED_TRANSLATION`]
///   for translations, also unclamped. A joint without any `<limit>`
///   element gets urdf-rs' default limit, `[0, 0]`. Defaults are 0 clamped to the range;
///   nothing is locked. Effort, velocity, dynamics, calibration and safety
///   controllers are ignored.
/// * `<mimic joint multiplier offset>` becomes a coupler named after the
///   mimicking joint: `q_this = multiplier·q_joint + offset`.
/// * A link named `<child>__<coordinate>` (see
///   [`intermediate_link_name`]) that has mass 0, a moving parent URDF joint
///   named `<coordinate>`, and exactly one child URDF joint that is moving
///   with an identity `<origin>`, with `<child>` further down that chain, is
///   an intermediate link written by [`to_urdf`](crate::to_urdf): the URDF
///   joints through such links collapse into one multi-axis joint named
///   after the last of them (the one whose child is the segment).
///
/// The root is the link that is no joint's child. The result is checked with
/// [`Skeleton::new`], so it always compiles.
///
/// Errors: [`UrdfError::Parse`] (urdf-rs' message) for text that is not
/// URDF; [`UrdfError::Invalid`] for unknown or duplicate names, a link with
/// two parent joints, several or no roots, non-finite numbers, inverted
/// limits, a mimic of a fixed or unknown joint; [`UrdfError::Unsupported`]
/// for joint types without a digitus equivalent; [`UrdfError::Skeleton`] if
/// the skeleton does not compile (e.g. unphysical inertia).
pub fn from_urdf(text: &str) -> Result<SkeletonSpec, UrdfError> {
    let robot = u::read_from_string(text).map_err(|e| UrdfError::Parse {
        message: e.to_string(),
    })?;
    from_robot(&robot)
}

/// [`from_urdf`] of a file. Errors in its contents come wrapped in
/// [`UrdfError::File`] with the path (see [`UrdfError::inner`]); a file
/// that cannot be read is [`UrdfError::Io`].
pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<SkeletonSpec, UrdfError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|e| UrdfError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    from_urdf(&text).map_err(|e| UrdfError::File {
        path: path.to_path_buf(),
        error: Box::new(e),
    })
}

fn invalid(kind: &str, name: &str, reason: impl Into<String>) -> UrdfError {
    UrdfError::Invalid {
        element: el(kind, name),
        reason: reason.into(),
    }
}

fn is_moving(t: &u::JointType) -> bool {
    matches!(
        t,
        u::JointType::Revolute | u::JointType::Continuous | u::JointType::Prismatic
    )
}

/// Check the numbers and the type of a URDF joint.
fn check_joint(j: &u::Joint) -> Result<(), UrdfError> {
    let kind = match j.joint_type {
        u::JointType::Revolute
        | u::JointType::Continuous
        | u::JointType::Prismatic
        | u::JointType::Fixed => None,
        u::JointType::Floating => Some("floating"),
        u::JointType::Planar => Some("planar"),
        u::JointType::Spherical => Some("spherical"),
    };
    if let Some(kind) = kind {
        return Err(UrdfError::Unsupported {
            element: el("joint", &j.name),
            reason: format!(
                "URDF '{kind}' joints are not supported (digitus joints are chains of revolute and prismatic axes)"
            ),
        });
    }
    if !is_finite(&j.origin) {
        return Err(invalid("joint", &j.name, "<origin> must be finite"));
    }
    if is_moving(&j.joint_type) && !j.axis.xyz.0.iter().all(|v| v.is_finite()) {
        return Err(invalid("joint", &j.name, "<axis> must be finite"));
    }
    if let Some(m) = &j.mimic {
        if !m.multiplier.unwrap_or(1.0).is_finite() || !m.offset.unwrap_or(0.0).is_finite() {
            return Err(invalid(
                "joint",
                &j.name,
                "<mimic> multiplier and offset must be finite",
            ));
        }
    }
    Ok(())
}

/// Range and clamped flag of the coordinate of a moving URDF joint.
fn coordinate_range(j: &u::Joint) -> Result<([Real; 2], bool), UrdfError> {
    let (rotation, continuous) = match j.joint_type {
        u::JointType::Continuous => (true, true),
        u::JointType::Revolute => (true, false),
        _ => (false, false),
    };
    if continuous {
        return Ok(([-PI, PI], false));
    }
    let (lo, hi) = (j.limit.lower, j.limit.upper);
    if lo.is_nan() || hi.is_nan() || lo == Real::INFINITY || hi == Real::NEG_INFINITY {
        return Err(invalid(
            "joint",
            &j.name,
            format!("<limit> lower {lo} and upper {hi} are not a range"),
        ));
    }
    if lo.is_finite() && hi.is_finite() {
        if lo > hi {
            return Err(invalid(
                "joint",
                &j.name,
                format!("<limit> lower {lo} exceeds upper {hi}"),
            ));
        }
        return Ok(([lo, hi], true));
    }
    let big = if rotation { PI } else { UNLIMITED_TRANSLATION };
    let lo = if lo.is_finite() {
        lo
    } else if hi.is_finite() {
        (-big).min(hi)
    } else {
        -big
    };
    let hi = if hi.is_finite() { hi } else { big.max(lo) };
    Ok(([lo, hi], false))
}

/// Mass of a link, in its frame.
fn link_mass(l: &u::Link) -> Result<MassSpec, UrdfError> {
    let i = &l.inertial;
    let m = i.mass.value;
    let inertia = inertia_from_urdf(&i.inertia);
    if !m.is_finite() || !is_finite(&i.origin) || !inertia.iter().all(|v| v.is_finite()) {
        return Err(invalid("link", &l.name, "<inertial> must be finite"));
    }
    if m == 0.0 {
        return Ok(MassSpec::None);
    }
    let x = pose_from_urdf(&i.origin);
    let r = x.rotation.to_rotation_matrix();
    Ok(MassSpec::Explicit(MassProperties {
        mass: m,
        com: x.translation.vector,
        inertia: inertia_in(r.matrix(), &inertia),
    }))
}

/// The URDF tree: links, their parent and child joints.
struct Tree<'a> {
    robot: &'a u::Robot,
    link: HashMap<&'a str, usize>,
    parent_joint: Vec<Option<usize>>,
    child_joints: Vec<Vec<usize>>,
}

impl Tree<'_> {
    fn child_link(&self, j: usize) -> usize {
        self.link[self.robot.joints[j].child.link.as_str()]
    }

    /// Massless, moving parent joint, exactly one child joint that is moving
    /// and has an identity origin: the shape of an intermediate link.
    fn is_chain_link(&self, l: usize) -> bool {
        let joints = &self.robot.joints;
        self.robot.links[l].inertial.mass.value == 0.0
            && self.parent_joint[l].is_some_and(|p| is_moving(&joints[p].joint_type))
            && matches!(self.child_joints[l].as_slice(),
                [c] if is_moving(&joints[*c].joint_type) && is_identity(&joints[*c].origin))
    }

    /// An intermediate link: chain-shaped and named `<d>__<parent joint>`
    /// for a link `d` further down the chain.
    fn is_intermediate(&self, l: usize) -> bool {
        let (Some(pj), true) = (self.parent_joint[l], self.is_chain_link(l)) else {
            return false;
        };
        let name = self.robot.links[l].name.as_str();
        let coordinate = self.robot.joints[pj].name.as_str();
        let mut d = l;
        for _ in 0..self.robot.links.len() {
            let [c] = self.child_joints[d].as_slice() else {
                return false;
            };
            d = self.child_link(*c);
            if name == intermediate_link_name(&self.robot.links[d].name, coordinate) {
                return true;
            }
            if !self.is_chain_link(d) {
                return false;
            }
        }
        false
    }
}

/// The skeleton of a URDF robot (see [`from_urdf`]).
pub(crate) fn from_robot(robot: &u::Robot) -> Result<SkeletonSpec, UrdfError> {
    if robot.links.is_empty() {
        return Err(invalid("robot", &robot.name, "has no links"));
    }
    let mut link = HashMap::new();
    for (i, l) in robot.links.iter().enumerate() {
        if link.insert(l.name.as_str(), i).is_some() {
            return Err(invalid("link", &l.name, "duplicate link name"));
        }
    }
    let mut joint = HashMap::new();
    for (i, j) in robot.joints.iter().enumerate() {
        if joint.insert(j.name.as_str(), i).is_some() {
            return Err(invalid("joint", &j.name, "duplicate joint name"));
        }
    }
    let mut parent_joint: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut child_joints: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    for (i, j) in robot.joints.iter().enumerate() {
        check_joint(j)?;
        let p = *link.get(j.parent.link.as_str()).ok_or_else(|| {
            invalid(
                "joint",
                &j.name,
                format!("unknown parent link '{}'", j.parent.link),
            )
        })?;
        let c = *link.get(j.child.link.as_str()).ok_or_else(|| {
            invalid(
                "joint",
                &j.name,
                format!("unknown child link '{}'", j.child.link),
            )
        })?;
        if let Some(other) = parent_joint[c] {
            return Err(invalid(
                "joint",
                &j.name,
                format!(
                    "link '{}' already has the parent joint '{}'",
                    j.child.link, robot.joints[other].name
                ),
            ));
        }
        parent_joint[c] = Some(i);
        child_joints[p].push(i);
    }
    let roots: Vec<&str> = (0..robot.links.len())
        .filter(|&l| parent_joint[l].is_none())
        .map(|l| robot.links[l].name.as_str())
        .collect();
    match roots.as_slice() {
        [_] => {}
        [] => {
            return Err(invalid(
                "robot",
                &robot.name,
                "every link is a joint's child: the joints form a loop",
            ));
        }
        [..] => {
            return Err(invalid(
                "robot",
                &robot.name,
                format!(
                    "several links are no joint's child (a URDF tree has one root): {}",
                    roots.join(", ")
                ),
            ));
        }
    }

    let tree = Tree {
        robot,
        link,
        parent_joint,
        child_joints,
    };
    let intermediate: Vec<bool> = (0..robot.links.len())
        .map(|l| tree.is_intermediate(l))
        .collect();

    let mut spec = SkeletonSpec::default();
    for (l, ul) in robot.links.iter().enumerate() {
        if !intermediate[l] {
            spec.segments.push(SegmentSpec {
                name: ul.name.clone(),
                mass: link_mass(ul)?,
            });
        }
    }

    // joints: walk up from every segment through intermediate links; in the
    // order of the URDF joint into the segment
    let mut joints = Vec::new();
    for (l, ul) in robot.links.iter().enumerate() {
        let Some(last) = tree.parent_joint[l] else {
            continue;
        };
        if intermediate[l] {
            continue;
        }
        let mut chain = vec![last];
        let mut p = tree.link[robot.joints[last].parent.link.as_str()];
        while intermediate[p] {
            if chain.len() > robot.links.len() {
                return Err(invalid("link", &ul.name, "its parent joints form a loop"));
            }
            let Some(pj) = tree.parent_joint[p] else {
                break;
            };
            chain.push(pj);
            p = tree.link[robot.joints[pj].parent.link.as_str()];
        }
        chain.reverse();
        let first = &robot.joints[chain[0]];
        let axes = chain
            .iter()
            .map(|&j| &robot.joints[j])
            .filter(|j| is_moving(&j.joint_type))
            .map(|j| AxisSpec {
                motion: match j.joint_type {
                    u::JointType::Prismatic => AxisMotion::Translation,
                    _ => AxisMotion::Rotation,
                },
                direction: vec3(&j.axis.xyz),
                coordinate: j.name.clone(),
                function: Function::identity(),
            })
            .collect();
        joints.push((
            last,
            JointSpec {
                name: robot.joints[last].name.clone(),
                parent: first.parent.link.clone(),
                child: ul.name.clone(),
                frame_in_parent: pose_from_urdf(&first.origin),
                frame_in_child: Iso3::identity(),
                axes,
            },
        ));
    }
    joints.sort_by_key(|(last, _)| *last);
    spec.joints = joints.into_iter().map(|(_, j)| j).collect();

    // coordinates and couplers, in URDF joint order
    for j in robot.joints.iter().filter(|j| is_moving(&j.joint_type)) {
        let (range, clamped) = coordinate_range(j)?;
        spec.coordinates.push(CoordinateSpec {
            name: j.name.clone(),
            motion: match j.joint_type {
                u::JointType::Prismatic => AxisMotion::Translation,
                _ => AxisMotion::Rotation,
            },
            range,
            default: 0.0_f64.clamp(range[0], range[1]),
            clamped,
            locked: false,
        });
        if let Some(m) = &j.mimic {
            match joint.get(m.joint.as_str()).map(|&i| &robot.joints[i]) {
                Some(ind) if is_moving(&ind.joint_type) => {}
                Some(_) => {
                    return Err(invalid(
                        "joint",
                        &j.name,
                        format!("<mimic> of the fixed joint '{}'", m.joint),
                    ));
                }
                None => {
                    return Err(invalid(
                        "joint",
                        &j.name,
                        format!("<mimic> of the unknown joint '{}'", m.joint),
                    ));
                }
            }
            spec.couplers.push(CouplerSpec {
                name: j.name.clone(),
                dependent: j.name.clone(),
                independent: m.joint.clone(),
                function: Function::Linear {
                    slope: m.multiplier.unwrap_or(1.0),
                    intercept: m.offset.unwrap_or(0.0),
                },
            });
        }
    }
    for j in robot.joints.iter().filter(|j| !is_moving(&j.joint_type)) {
        if j.mimic.is_some() {
            return Err(invalid(
                "joint",
                &j.name,
                "a fixed joint cannot mimic another",
            ));
        }
    }

    Skeleton::new(spec.clone())?;
    Ok(spec)
}
