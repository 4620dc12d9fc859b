//! Obstacle shapes in their own (local) frame: centre at the origin,
//! cylinder and torus axes along local Z, ellipsoid semi-axes along local
//! X, Y, Z.
//!
//! Each shape gives an implicit function `F(x)` that is negative inside,
//! zero on the surface and positive outside, with its gradient and Hessian,
//! which the geodesic solver uses; and a characteristic size (for
//! tolerances relative to the obstacle).

use digitus_math::{Mat3, Real, Vec3};

/// An obstacle shape, lengths in m.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// A sphere of radius r.
    Sphere {
        /// Radius r [m].
        radius: Real,
    },
    /// A cylinder of radius r about local Z. Infinite when `half_length` is
    /// `None`; otherwise it spans z ∈ [−h, h] and is closed by hemispherical
    /// caps (a capsule), so that a path never falls off a sharp end.
    Cylinder {
        /// Radius r [m].
        radius: Real,
        /// Half length h of the straight part [m], or infinite.
        half_length: Option<Real>,
    },
    /// An ellipsoid with semi-axes (a, b, c) along local X, Y, Z.
    Ellipsoid {
        /// Semi-axes [m].
        semi_axes: Vec3,
    },
    /// A torus about local Z: ring radius R (centre of the tube), tube
    /// radius r < R. With `through`, the path must thread the hole (a
    /// tendon through a pulley ring); without, it passes over the outside
    /// of the tube.
    Torus {
        /// Ring radius R [m].
        ring_radius: Real,
        /// Tube radius r [m].
        tube_radius: Real,
        /// The path threads the hole.
        through: bool,
    },
    /// A pulley ring or sheath opening: the path must pass through the disc
    /// of this radius in the local XY plane (radius 0: a single point).
    Ring {
        /// Disc radius [m].
        radius: Real,
    },
}

impl Shape {
    /// A length that sets the scale of tolerances [m].
    pub fn size(&self) -> Real {
        match *self {
            Shape::Sphere { radius } | Shape::Cylinder { radius, .. } => radius,
            Shape::Ellipsoid { semi_axes } => semi_axes.min(),
            Shape::Torus { tube_radius, .. } => tube_radius,
            Shape::Ring { radius } => radius.max(1e-3),
        }
    }

    /// True if the parameters are valid (what [`Self::check`] checks,
    /// without the message): finite positive radii and semi-axes, a finite
    /// non-negative half length and ring radius, 0 < tube < ring radius.
    #[inline]
    pub fn is_valid(&self) -> bool {
        let pos = |x: Real| x.is_finite() && x > 0.0;
        match *self {
            Shape::Sphere { radius } => pos(radius),
            Shape::Cylinder {
                radius,
                half_length,
            } => pos(radius) && half_length.is_none_or(|h| h.is_finite() && h >= 0.0),
            Shape::Ellipsoid { semi_axes } => semi_axes.iter().all(|&x| pos(x)),
            Shape::Torus {
                ring_radius,
                tube_radius,
                ..
            } => pos(ring_radius) && pos(tube_radius) && tube_radius < ring_radius,
            Shape::Ring { radius } => radius.is_finite() && radius >= 0.0,
        }
    }

    /// Validity of the parameters (finite, positive, r < R for tori).
    pub fn check(&self) -> Result<(), String> {
        if self.is_valid() {
            return Ok(());
        }
        let pos = |x: Real| x.is_finite() && x > 0.0;
        match *self {
            Shape::Sphere { radius } if !pos(radius) => {
                Err(format!("sphere radius must be positive, got {radius} m"))
            }
            Shape::Cylinder {
                radius,
                half_length,
            } => {
                if !pos(radius) {
                    Err(format!("cylinder radius must be positive, got {radius} m"))
                } else if half_length.is_some_and(|h| !(h.is_finite() && h >= 0.0)) {
                    Err("cylinder half_length must be finite and non-negative".into())
                } else {
                    Ok(())
                }
            }
            Shape::Ellipsoid { semi_axes } if !semi_axes.iter().all(|&x| pos(x)) => {
                Err("ellipsoid semi-axes must be positive".into())
            }
            Shape::Torus {
                ring_radius,
                tube_radius,
                ..
            } => {
                if !(pos(ring_radius) && pos(tube_radius) && tube_radius < ring_radius) {
                    Err(format!(
                        "torus needs 0 < tube_radius < ring_radius, got {tube_radius} and {ring_radius} m"
                    ))
                } else {
                    Ok(())
                }
            }
            Shape::Ring { radius } if !(radius.is_finite() && radius >= 0.0) => {
                Err("ring radius must be finite and non-negative".into())
            }
            _ => Ok(()),
        }
    }

    /// The shape scaled by `s` in every direction (for subject scaling of
    /// a uniform stretch and for tests).
    pub fn scaled(&self, s: Real) -> Shape {
        match *self {
            Shape::Sphere { radius } => Shape::Sphere { radius: radius * s },
            Shape::Cylinder {
                radius,
                half_length,
            } => Shape::Cylinder {
                radius: radius * s,
                half_length: half_length.map(|h| h * s),
            },
            Shape::Ellipsoid { semi_axes } => Shape::Ellipsoid {
                semi_axes: semi_axes * s,
            },
            Shape::Torus {
                ring_radius,
                tube_radius,
                through,
            } => Shape::Torus {
                ring_radius: ring_radius * s,
                tube_radius: tube_radius * s,
                through,
            },
            Shape::Ring { radius } => Shape::Ring { radius: radius * s },
        }
    }
}

/// A smooth surface given implicitly: `F(x) < 0` inside, `= 0` on it,
/// `> 0` outside. Gradients need not be unit length.
pub trait ImplicitSurface {
    /// F(x) [m, or m² — any smooth function with the sign convention].
    fn value(&self, x: &Vec3) -> Real;
    /// ∇F(x).
    fn gradient(&self, x: &Vec3) -> Vec3;
    /// ∇²F(x).
    fn hessian(&self, x: &Vec3) -> Mat3;
}

/// Ellipsoid `F = (x/a)² + (y/b)² + (z/c)² − 1`.
#[derive(Clone, Copy, Debug)]
pub struct EllipsoidSurface {
    /// Semi-axes (a, b, c) [m].
    pub semi_axes: Vec3,
}

impl ImplicitSurface for EllipsoidSurface {
    fn value(&self, x: &Vec3) -> Real {
        x.component_div(&self.semi_axes).norm_squared() - 1.0
    }
    fn gradient(&self, x: &Vec3) -> Vec3 {
        let d = self.semi_axes.component_mul(&self.semi_axes);
        Vec3::new(2.0 * x.x / d.x, 2.0 * x.y / d.y, 2.0 * x.z / d.z)
    }
    fn hessian(&self, _x: &Vec3) -> Mat3 {
        let d = self.semi_axes.component_mul(&self.semi_axes);
        Mat3::from_diagonal(&Vec3::new(2.0 / d.x, 2.0 / d.y, 2.0 / d.z))
    }
}

/// Torus about Z: `F = (√(x² + y²) − R)² + z² − r²`.
#[derive(Clone, Copy, Debug)]
pub struct TorusSurface {
    /// Ring radius R [m].
    pub ring_radius: Real,
    /// Tube radius r [m].
    pub tube_radius: Real,
}

impl ImplicitSurface for TorusSurface {
    fn value(&self, x: &Vec3) -> Real {
        let rho = (x.x * x.x + x.y * x.y).sqrt();
        (rho - self.ring_radius).powi(2) + x.z * x.z - self.tube_radius * self.tube_radius
    }
    fn gradient(&self, x: &Vec3) -> Vec3 {
        let rho = (x.x * x.x + x.y * x.y).sqrt().max(1e-300);
        let k = 2.0 * (rho - self.ring_radius) / rho;
        Vec3::new(k * x.x, k * x.y, 2.0 * x.z)
    }
    fn hessian(&self, x: &Vec3) -> Mat3 {
        // F = (ρ − R)² + z² − r²;  ∂²F/∂xᵢ∂xⱼ (i, j ∈ {x, y}) =
        // 2 [ (1 − R/ρ) δᵢⱼ + R xᵢ xⱼ / ρ³ ]
        let rho = (x.x * x.x + x.y * x.y).sqrt().max(1e-300);
        let r = self.ring_radius;
        let a = 1.0 - r / rho;
        let b = r / (rho * rho * rho);
        Mat3::new(
            2.0 * (a + b * x.x * x.x),
            2.0 * b * x.x * x.y,
            0.0,
            2.0 * b * x.x * x.y,
            2.0 * (a + b * x.y * x.y),
            0.0,
            0.0,
            0.0,
            2.0,
        )
    }
}

/// Capsule (cylinder of radius r about Z, straight for |z| ≤ h, with
/// hemispherical caps): `F = |x − clamp_z(x)|² − r²`, C¹ across the seams.
#[derive(Clone, Copy, Debug)]
pub struct CapsuleSurface {
    /// Radius r [m].
    pub radius: Real,
    /// Half length h of the straight part [m].
    pub half_length: Real,
}

impl CapsuleSurface {
    fn axis_point(&self, x: &Vec3) -> Vec3 {
        Vec3::new(0.0, 0.0, x.z.clamp(-self.half_length, self.half_length))
    }
}

impl ImplicitSurface for CapsuleSurface {
    fn value(&self, x: &Vec3) -> Real {
        (x - self.axis_point(x)).norm_squared() - self.radius * self.radius
    }
    fn gradient(&self, x: &Vec3) -> Vec3 {
        (x - self.axis_point(x)) * 2.0
    }
    fn hessian(&self, x: &Vec3) -> Mat3 {
        if x.z.abs() <= self.half_length {
            Mat3::from_diagonal(&Vec3::new(2.0, 2.0, 0.0))
        } else {
            Mat3::identity() * 2.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_derivatives(s: &dyn ImplicitSurface, x: Vec3) {
        let h = 1e-6;
        for k in 0..3 {
            let mut e = Vec3::zeros();
            e[k] = h;
            let fd = (s.value(&(x + e)) - s.value(&(x - e))) / (2.0 * h);
            assert!(
                (fd - s.gradient(&x)[k]).abs() < 1e-7 * (1.0 + fd.abs()),
                "gradient {k}"
            );
            let gd = (s.gradient(&(x + e)) - s.gradient(&(x - e))) / (2.0 * h);
            let hk = s.hessian(&x).column(k).into_owned();
            assert!(
                (gd - hk).norm() < 1e-5 * (1.0 + hk.norm()),
                "hessian column {k}: {gd:?} vs {hk:?}"
            );
        }
    }

    #[test]
    fn implicit_derivatives_match_finite_differences() {
        let x = Vec3::new(0.011, -0.004, 0.003);
        check_derivatives(
            &EllipsoidSurface {
                semi_axes: Vec3::new(0.01, 0.007, 0.005),
            },
            x,
        );
        check_derivatives(
            &TorusSurface {
                ring_radius: 0.012,
                tube_radius: 0.003,
            },
            x,
        );
        check_derivatives(
            &CapsuleSurface {
                radius: 0.004,
                half_length: 0.002,
            },
            x,
        );
        check_derivatives(
            &CapsuleSurface {
                radius: 0.004,
                half_length: 0.005,
            },
            x,
        );
    }
}
