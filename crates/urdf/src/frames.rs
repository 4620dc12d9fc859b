//! Poses and inertias between digitus and URDF conventions.
//!
//! URDF `<origin xyz rpy>` is the pose of a child frame in its parent frame:
//! translation `xyz`, rotation from fixed-axis roll-pitch-yaw,
//! `R = Rz(yaw)·Ry(pitch)·Rx(roll)` (nalgebra's `from_euler_angles`).

use digitus_math::{Iso3, Mat3, Vec3};
use nalgebra::{Translation3, UnitQuaternion};
use urdf_rs as u;

/// `<origin>` of a pose.
pub(crate) fn pose_to_urdf(x: &Iso3) -> u::Pose {
    let (roll, pitch, yaw) = x.rotation.euler_angles();
    let t = x.translation.vector;
    // `+ 0.0` turns −0 into 0 (no "-0" in the file)
    let clean = |v: [f64; 3]| u::Vec3(v.map(|x| x + 0.0));
    u::Pose {
        xyz: clean([t.x, t.y, t.z]),
        rpy: clean([roll, pitch, yaw]),
    }
}

/// Pose of an `<origin>`.
pub(crate) fn pose_from_urdf(p: &u::Pose) -> Iso3 {
    let [x, y, z] = p.xyz.0;
    let [roll, pitch, yaw] = p.rpy.0;
    Iso3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(roll, pitch, yaw),
    )
}

/// True if the origin is exactly the identity.
pub(crate) fn is_identity(p: &u::Pose) -> bool {
    p.xyz.0.iter().chain(p.rpy.0.iter()).all(|&v| v == 0.0)
}

/// True if every number of the origin is finite.
pub(crate) fn is_finite(p: &u::Pose) -> bool {
    p.xyz.0.iter().chain(p.rpy.0.iter()).all(|v| v.is_finite())
}

/// An inertia tensor given in axes B re-expressed in axes A, `R I Rᵀ` with
/// `r = R_ab`, symmetrised against rounding.
pub(crate) fn inertia_in(r: &Mat3, i: &Mat3) -> Mat3 {
    let x = r * i * r.transpose();
    (x + x.transpose()) * 0.5
}

/// The inertia tensor of an `<inertia>` element.
pub(crate) fn inertia_from_urdf(i: &u::Inertia) -> Mat3 {
    Mat3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    )
}

/// A vector of an urdf-rs triple.
pub(crate) fn vec3(v: &u::Vec3) -> Vec3 {
    Vec3::new(v.0[0], v.0[1], v.0[2])
}

#[cfg(test)]
mod tests {
    use super::*;
    use digitus_math::Rot3;

    #[test]
    fn rpy_is_fixed_axis_roll_pitch_yaw() {
        let (r, p, y) = (0.3, -0.7, 1.9);
        let x = pose_from_urdf(&u::Pose {
            xyz: u::Vec3([0.1, 0.2, 0.3]),
            rpy: u::Vec3([r, p, y]),
        });
        let expected = Rot3::from_axis_angle(&Vec3::z_axis(), y)
            * Rot3::from_axis_angle(&Vec3::y_axis(), p)
            * Rot3::from_axis_angle(&Vec3::x_axis(), r);
        assert!((x.rotation.to_rotation_matrix().matrix() - expected.matrix()).norm() < 1e-15);
        let back = pose_from_urdf(&pose_to_urdf(&x));
        assert!((back.to_homogeneous() - x.to_homogeneous()).norm() < 1e-15);
    }
}
