//! Shared numerics of digitus.
//!
//! * [`Real`] is `f64` everywhere; quantities are SI (m, kg, s, N, rad).
//! * Frame notation: a suffix names the frame a quantity is expressed in and,
//!   for poses, the pair of frames: `x_gb` is the pose of frame B in frame G
//!   (it maps B coordinates to G coordinates), `p_b` a point in B, `force_g`
//!   a force in G. G is the ground frame, which in digitus is the forearm frame.
//! * [`spatial`] holds 6-D motion and force vectors and rigid-body inertias in
//!   Featherstone's notation, referred to the origin of one fixed frame.
//! * [`function`] holds the scalar functions that drive joint axes and
//!   coordinate couplings (linear, constant, polynomial).
//!
//! This crate knows nothing of hands, muscles or files.
#![warn(missing_docs)]

pub mod function;
pub mod spatial;

/// The real type of all computations.
pub type Real = f64;
/// A 3-vector (point or direction).
pub type Vec3 = nalgebra::Vector3<Real>;
/// A 3x3 matrix.
pub type Mat3 = nalgebra::Matrix3<Real>;
/// A rotation.
pub type Rot3 = nalgebra::Rotation3<Real>;
/// A unit 3-vector.
pub type Unit3 = nalgebra::Unit<Vec3>;
/// A rigid pose (rotation then translation); `x_ab * p_b = p_a`.
pub type Iso3 = nalgebra::Isometry3<Real>;
/// A rigid pose with its rotation as a 3x3 matrix, p_a = R_ab p_b + t_ab:
/// 9 multiplications a point, against 18 for the unit quaternion of an
/// [`Iso3`] (nalgebra's q v = v + w t + q⃗ × t, t = 2 q⃗ × v); for frames
/// that map many points.
pub type IsoMat3 = nalgebra::IsometryMatrix3<Real>;

/// `x` with its rotation as a matrix, R = the rotation matrix of the unit
/// quaternion (the same pose to rounding).
#[inline]
pub fn iso_mat(x: &Iso3) -> IsoMat3 {
    IsoMat3::from_parts(x.translation, x.rotation.to_rotation_matrix())
}
/// A dense matrix.
pub type DMat = nalgebra::DMatrix<Real>;
/// A dense vector.
pub type DVec = nalgebra::DVector<Real>;

/// Degrees to radians.
pub fn deg(x: Real) -> Real {
    x.to_radians()
}

/// Build a pose from a translation and a rotation matrix.
pub fn pose(translation: Vec3, rotation: Rot3) -> Iso3 {
    Iso3::from_parts(
        nalgebra::Translation3::from(translation),
        nalgebra::UnitQuaternion::from_rotation_matrix(&rotation),
    )
}

/// Rotation from body-fixed X-Y-Z Euler angles (rad): `R = Rx(a)·Ry(b)·Rz(c)`.
///
/// This is the convention of OpenSim's `orientation` properties and of the
/// digitus model file's `rotation_deg`.
pub fn rotation_xyz(angles: [Real; 3]) -> Rot3 {
    Rot3::from_axis_angle(&Vec3::x_axis(), angles[0])
        * Rot3::from_axis_angle(&Vec3::y_axis(), angles[1])
        * Rot3::from_axis_angle(&Vec3::z_axis(), angles[2])
}

/// Inverse of [`rotation_xyz`]: body-fixed X-Y-Z Euler angles (rad) of `r`.
pub fn xyz_angles(r: &Rot3) -> [Real; 3] {
    let m = r.matrix();
    // R = Rx(a) Ry(b) Rz(c): m02 = sin b, (m12, m22) = cos b (−sin a, cos a),
    // (m01, m00) = cos b (−sin c, cos c); atan2 keeps full precision near b = ±90°
    let cb = m[(1, 2)].hypot(m[(2, 2)]);
    let b = m[(0, 2)].atan2(cb);
    if cb > 1e-12 {
        [
            (-m[(1, 2)]).atan2(m[(2, 2)]),
            b,
            (-m[(0, 1)]).atan2(m[(0, 0)]),
        ]
    } else {
        // gimbal lock: only a ± c is defined; put it all into a
        [m[(2, 1)].atan2(m[(1, 1)]), b, 0.0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xyz_angles_invert_rotation_xyz() {
        for a in [-2.0, -0.3, 0.0, 0.7, 2.5] {
            for b in [
                -1.2,
                0.0,
                0.4,
                1.5,
                std::f64::consts::FRAC_PI_2,
                -std::f64::consts::FRAC_PI_2,
            ] {
                for c in [-3.0, 0.1, 1.0] {
                    let r = rotation_xyz([a, b, c]);
                    let back = rotation_xyz(xyz_angles(&r));
                    assert!((r.matrix() - back.matrix()).norm() < 1e-12);
                }
            }
        }
    }
}
