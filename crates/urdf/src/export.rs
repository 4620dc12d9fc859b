//! SkeletonSpec → URDF.

use crate::error::{UrdfError, el};
use crate::frames::{inertia_in, pose_to_urdf};
use crate::{EXPORT_EFFORT, EXPORT_VELOCITY, intermediate_link_name};
use digitus_body::{AxisMotion, JointSpec, MassProperties, SegmentIndex, Skeleton, SkeletonSpec};
use digitus_math::Iso3;
use digitus_math::function::Function;
use std::collections::{HashMap, HashSet};
use urdf_rs as u;

/// Write a skeleton as URDF text (URDF 1.0, no `version` attribute).
///
/// * One `<link>` per segment, named after it, with an `<inertial>`: the
///   mass, `<origin>` at the centre of mass with `rpy="0 0 0"`, and the
///   inertia about the centre of mass in link axes. A massless segment gets
///   an all-zero `<inertial>` (mass 0, inertia 0), which [`from_urdf`]
///   reads back as [`MassSpec::None`](digitus_body::MassSpec::None).
/// * A joint without axes becomes a `fixed` URDF joint named after the
///   joint (urdf-rs also writes its default `<axis xyz="1 0 0"/>` and an
///   all-zero `<limit>`, which URDF readers ignore for fixed joints); a joint with one axis a `revolute` (rotation) or `prismatic`
///   (translation) URDF joint named after the axis' coordinate, with
///   `<axis>` (unit direction) and `<limit lower upper>` from the
///   coordinate's range; `effort` and `velocity` (required by URDF, unknown
///   to digitus) are the placeholders [`EXPORT_EFFORT`] and
///   [`EXPORT_VELOCITY`].
/// * A joint with N > 1 axes becomes a chain of N URDF joints, one per axis
///   and named after its coordinate, joined by N − 1 massless links named
///   by [`intermediate_link_name`] (`<child>__<coordinate>`, after the axis
///   that moves them). Only the first URDF joint of the chain carries the
///   joint frame in the parent; the others have identity origins.
/// * URDF puts a child link's frame at its joint frame, so a non-identity
///   `frame_in_child` F_c is folded in: the link frame is the segment frame
///   moved by F_c, and the link's inertial and the origins of the joints to
///   its children are re-expressed in it.
/// * A coupler with a `Linear` function becomes `<mimic joint multiplier
///   offset>` on the URDF joint of the dependent coordinate.
///
/// URDF joints are written in coordinate order, then the fixed joints, so
/// that [`from_urdf`] gives the coordinates in their original order.
///
/// Lost: landmarks, joint names of moving joints, coupler names, coordinate
/// defaults and the clamped and locked flags, the kind of mass (frusta and
/// cuboids become explicit inertials), the segment frames of children with a
/// non-identity `frame_in_child` (the physics is unchanged).
///
/// Errors: [`UrdfError::Skeleton`] if the spec does not compile;
/// [`UrdfError::Unsupported`] for axis functions other than the identity,
/// coupler functions other than `Linear`, a coordinate that drives more than
/// one axis (URDF has one joint per coordinate), or names that collide in
/// URDF (a weld named like a coordinate, a segment named like an
/// intermediate link).
///
/// [`from_urdf`]: crate::from_urdf
pub fn to_urdf(spec: &SkeletonSpec, robot_name: &str) -> Result<String, UrdfError> {
    let robot = to_robot(spec, robot_name)?;
    u::write_to_string(&robot).map_err(|e| UrdfError::Write {
        message: e.to_string(),
    })
}

/// An `<inertial>` of zero mass and inertia at the link origin.
fn zero_inertial() -> u::Inertial {
    u::Inertial::default()
}

/// The `<inertial>` of mass properties given in the segment frame, in a link
/// frame whose pose in the segment frame is `link_in_segment`.
fn inertial(m: &MassProperties, link_in_segment: &Iso3) -> u::Inertial {
    if m.mass == 0.0 {
        return zero_inertial();
    }
    let to_link = link_in_segment.inverse();
    let com = to_link.transform_point(&m.com.into());
    let r = to_link.rotation.to_rotation_matrix();
    let i = inertia_in(r.matrix(), &m.inertia);
    u::Inertial {
        origin: u::Pose {
            xyz: u::Vec3([com.x, com.y, com.z]),
            rpy: u::Vec3([0.0; 3]),
        },
        mass: u::Mass { value: m.mass },
        inertia: u::Inertia {
            ixx: i[(0, 0)],
            ixy: i[(0, 1)],
            ixz: i[(0, 2)],
            iyy: i[(1, 1)],
            iyz: i[(1, 2)],
            izz: i[(2, 2)],
        },
    }
}

fn urdf_joint(
    name: &str,
    joint_type: u::JointType,
    origin: &Iso3,
    parent: &str,
    child: &str,
) -> u::Joint {
    u::Joint {
        name: name.to_string(),
        joint_type,
        origin: pose_to_urdf(origin),
        parent: u::LinkName {
            link: parent.to_string(),
        },
        child: u::LinkName {
            link: child.to_string(),
        },
        axis: u::Axis::default(),
        limit: u::JointLimit::default(),
        calibration: None,
        dynamics: None,
        mimic: None,
        safety_controller: None,
    }
}

fn check_unique<'a>(names: impl Iterator<Item = &'a str>, kind: &str) -> Result<(), UrdfError> {
    let mut seen = HashSet::new();
    for n in names {
        if !seen.insert(n) {
            return Err(UrdfError::Unsupported {
                element: el(kind, n),
                reason: format!(
                    "two URDF {kind}s would be named '{n}' (URDF {kind} names must be unique)"
                ),
            });
        }
    }
    Ok(())
}

/// The URDF robot of a spec (see [`to_urdf`]).
pub(crate) fn to_robot(spec: &SkeletonSpec, robot_name: &str) -> Result<u::Robot, UrdfError> {
    let skeleton = Skeleton::new(spec.clone())?;
    let n_coord = spec.coordinates.len();
    let coord_index: HashMap<&str, usize> = spec
        .coordinates
        .iter()
        .enumerate()
        .map(|(i, c)| (c.name.as_str(), i))
        .collect();

    // every coordinate must drive exactly one identity axis
    let mut axis_count = vec![0usize; n_coord];
    for j in &spec.joints {
        for ax in &j.axes {
            if !ax.function.is_identity() {
                return Err(UrdfError::Unsupported {
                    element: el("joint", &j.name),
                    reason: format!(
                        "the axis driven by '{}' has the function {:?}; URDF axes move by the coordinate itself \
                         (only the identity function is representable)",
                        ax.coordinate, ax.function
                    ),
                });
            }
            if let Some(&c) = coord_index.get(ax.coordinate.as_str()) {
                axis_count[c] += 1;
            }
        }
    }
    for (c, &n) in axis_count.iter().enumerate() {
        if n > 1 {
            return Err(UrdfError::Unsupported {
                element: el("coordinate", &spec.coordinates[c].name),
                reason: format!(
                    "it drives {n} joint axes; a URDF joint has exactly one coordinate of its own"
                ),
            });
        }
    }

    // couplers → mimic (multiplier, offset) by dependent coordinate
    let mut mimic: HashMap<&str, u::Mimic> = HashMap::new();
    for cp in &spec.couplers {
        match cp.function {
            Function::Linear { slope, intercept } => {
                mimic.insert(
                    cp.dependent.as_str(),
                    u::Mimic {
                        joint: cp.independent.clone(),
                        multiplier: Some(slope),
                        offset: Some(intercept),
                    },
                );
            }
            ref f => {
                return Err(UrdfError::Unsupported {
                    element: el("coupler", &cp.name),
                    reason: format!(
                        "URDF <mimic> is linear (multiplier, offset); the function {f:?} is not"
                    ),
                });
            }
        }
    }

    // pose of each URDF link frame in its segment frame: F_c of the parent joint
    let mut link_in_segment: HashMap<&str, Iso3> = HashMap::new();
    for j in &spec.joints {
        link_in_segment.insert(j.child.as_str(), j.frame_in_child);
    }
    let link_pose = |segment: &str| {
        link_in_segment
            .get(segment)
            .copied()
            .unwrap_or_else(Iso3::identity)
    };

    let mut links: Vec<u::Link> = spec
        .segments
        .iter()
        .enumerate()
        .map(|(i, s)| u::Link {
            name: s.name.clone(),
            inertial: inertial(
                skeleton.mass_properties(SegmentIndex(i)),
                &link_pose(&s.name),
            ),
            visual: Vec::new(),
            collision: Vec::new(),
        })
        .collect();

    // URDF joints with their sort key (coordinate index, then fixed joints)
    let mut joints: Vec<(usize, u::Joint)> = Vec::new();
    for (ji, j) in spec.joints.iter().enumerate() {
        let origin = link_pose(&j.parent).inverse() * j.frame_in_parent;
        push_joint(
            j,
            ji,
            &origin,
            n_coord,
            &coord_index,
            &mut mimic,
            spec,
            &mut links,
            &mut joints,
        );
    }
    joints.sort_by_key(|(k, _)| *k);
    let joints: Vec<u::Joint> = joints.into_iter().map(|(_, j)| j).collect();

    check_unique(links.iter().map(|l| l.name.as_str()), "link")?;
    check_unique(joints.iter().map(|j| j.name.as_str()), "joint")?;

    Ok(u::Robot {
        name: robot_name.to_string(),
        version: None,
        links,
        joints,
        materials: Vec::new(),
    })
}

/// The URDF joints (and intermediate links) of one joint.
fn push_joint(
    j: &JointSpec,
    ji: usize,
    origin: &Iso3,
    n_coord: usize,
    coord_index: &HashMap<&str, usize>,
    mimic: &mut HashMap<&str, u::Mimic>,
    spec: &SkeletonSpec,
    links: &mut Vec<u::Link>,
    joints: &mut Vec<(usize, u::Joint)>,
) {
    if j.axes.is_empty() {
        joints.push((
            n_coord + ji,
            urdf_joint(&j.name, u::JointType::Fixed, origin, &j.parent, &j.child),
        ));
        return;
    }
    let mut parent = j.parent.clone();
    let last = j.axes.len() - 1;
    for (k, ax) in j.axes.iter().enumerate() {
        let child = if k == last {
            j.child.clone()
        } else {
            let name = intermediate_link_name(&j.child, &ax.coordinate);
            links.push(u::Link {
                name: name.clone(),
                inertial: zero_inertial(),
                visual: Vec::new(),
                collision: Vec::new(),
            });
            name
        };
        let joint_type = match ax.motion {
            AxisMotion::Rotation => u::JointType::Revolute,
            AxisMotion::Translation => u::JointType::Prismatic,
        };
        let here = if k == 0 { *origin } else { Iso3::identity() };
        let mut uj = urdf_joint(&ax.coordinate, joint_type, &here, &parent, &child);
        let d = ax.direction / ax.direction.norm();
        uj.axis = u::Axis {
            xyz: u::Vec3([d.x, d.y, d.z]),
        };
        let c = coord_index
            .get(ax.coordinate.as_str())
            .copied()
            .unwrap_or(0);
        let [lower, upper] = spec.coordinates.get(c).map_or([0.0, 0.0], |c| c.range);
        uj.limit = u::JointLimit {
            lower,
            upper,
            effort: EXPORT_EFFORT,
            velocity: EXPORT_VELOCITY,
            ..u::JointLimit::default()
        };
        uj.mimic = mimic.remove(ax.coordinate.as_str());
        joints.push((c, uj));
        parent = child;
    }
}
