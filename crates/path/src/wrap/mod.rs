//! Wrapping of a path segment over one obstacle, in the obstacle's frame.
//!
//! Given the two path points `a` and `b` on either side of the obstacle,
//! find the shortest path from `a` to `b` that stays outside it:
//! ```text
//! a ──straight──▶ enter ──geodesic on the surface──▶ exit ──straight──▶ b
//! ```
//! with both straight parts tangent to the surface, or the straight line
//! a → b when that does not penetrate the obstacle. The length is C¹ in
//! `a` and `b` through touchdown and lift-off.
//!
//! * Sphere and cylinder: exact closed forms (great circle; the helix that
//!   unrolls to a straight line) in `sphere.rs`, `cylinder.rs`.
//! * Ellipsoid, torus and the capped ends of finite cylinders: true
//!   geodesics found by a minimum-length Newton method on the contact
//!   configuration (Scholz et al. 2015 natural geodesic variations, with the
//!   minimum-length safeguard) in `geodesic.rs`, `ellipsoid.rs`, `torus.rs`.
//! * Ring (pulley, sheath opening): the path passes through a disc
//!   (`ring.rs`).
//!
//! Every call is a pure function of its inputs; a warm start only makes it
//! faster. Failure to converge is an error, never a silent value.

mod cylinder;
mod ellipsoid;
pub mod geodesic;
mod ring;
mod sphere;
mod torus;

use crate::shape::Shape;
use digitus_math::{Real, Vec3};

pub use cylinder::wrap_cylinder;
pub use ellipsoid::wrap_ellipsoid;
pub use ring::wrap_ring;
pub use sphere::wrap_sphere;
pub use torus::wrap_torus;

/// One wrapping problem, all points in the obstacle's local frame [m].
#[derive(Clone, Debug)]
pub struct WrapQuery<'a> {
    /// The path point before the obstacle.
    pub a: Vec3,
    /// The path point after the obstacle.
    pub b: Vec3,
    /// Optional side hint: a point on the side of the obstacle the path
    /// should pass (see each shape for its meaning).
    pub hint: Option<Vec3>,
    /// Optional warm start from a previous, nearby solution.
    pub warm: Option<&'a WarmStart>,
}

/// State carried from one solution to the next nearby query. Opaque to
/// callers; it never changes the answer, only the number of iterations.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WarmStart {
    /// Whether the previous solution was in contact.
    pub in_contact: bool,
    /// Previous contact points (local frame).
    pub enter: Vec3,
    /// Previous exit point (local frame).
    pub exit: Vec3,
    /// Shape-specific solver parameters (e.g. geodesic length and angles).
    pub params: [Real; 4],
}

/// The solution of a [`WrapQuery`].
#[derive(Clone, Debug, PartialEq)]
pub struct Wrap {
    /// True if the path touches the obstacle (a wrap of zero length at the
    /// exact moment of touchdown counts as not in contact).
    pub in_contact: bool,
    /// Where the path meets the surface (= `a` side tangent point); equal to
    /// `exit` and to the closest point of the line a-b to the obstacle when
    /// not in contact.
    pub enter: Vec3,
    /// Where the path leaves the surface.
    pub exit: Vec3,
    /// Length of the path on the surface, enter → exit [m]. For a path
    /// that touches the obstacle twice (tori: `enter` is the first
    /// contact's enter point, `exit` the second's exit point) it is the
    /// whole stretch between them, geodesic₁ + the straight part between
    /// the contacts + geodesic₂, so that [`Wrap::length`] stays the path's
    /// length; all of it moves with the obstacle (the moment-arm formula
    /// treats enter → exit as one rigid stretch). Such a wrap has
    /// `surface_length > warm.params[3]` (the first geodesic's length).
    pub surface_length: Real,
    /// How much the path turns on the obstacle [rad]: the arc angle for
    /// spheres, the angle swept about the axis for cylinders, the total
    /// turning ∫|t′| ds of the geodesic (of both, for two contacts) for
    /// ellipsoids, tori and capsule ends, the deflection angle for rings.
    pub wrap_angle: Real,
    /// Solver iterations (0 for closed forms).
    pub iterations: usize,
    /// State for a warm start of the next query.
    pub warm: WarmStart,
}

impl Wrap {
    /// Total length a → enter → (surface) → exit → b [m].
    pub fn length(&self, a: &Vec3, b: &Vec3) -> Real {
        if self.in_contact {
            (self.enter - a).norm() + self.surface_length + (b - self.exit).norm()
        } else {
            (b - a).norm()
        }
    }

    /// A closed-form wrap (sphere, cylinder) in contact: the arc angle θ
    /// and the sense of rotation are kept for the warm start.
    pub(crate) fn closed_form(
        enter: Vec3,
        exit: Vec3,
        surface_length: Real,
        theta: Real,
        sense: Real,
    ) -> Wrap {
        Wrap {
            in_contact: true,
            enter,
            exit,
            surface_length,
            wrap_angle: theta,
            iterations: 0,
            warm: WarmStart {
                in_contact: true,
                enter,
                exit,
                params: [theta, sense, 0.0, 0.0],
            },
        }
    }

    /// The straight, contact-free solution a → b.
    pub fn straight(a: &Vec3, b: &Vec3, closest: Vec3) -> Wrap {
        let _ = (a, b);
        Wrap {
            in_contact: false,
            enter: closest,
            exit: closest,
            surface_length: 0.0,
            wrap_angle: 0.0,
            iterations: 0,
            warm: WarmStart::default(),
        }
    }
}

/// Which end of the path segment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum End {
    /// The point before the obstacle.
    A,
    /// The point after the obstacle.
    B,
}

/// Why a wrap has no answer.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum WrapError {
    /// A path point lies inside the obstacle: no path outside exists.
    #[error("path point {end:?} lies inside the obstacle ({depth:.3e} m deep)")]
    EndpointInside {
        /// Which point.
        end: End,
        /// How far inside [m].
        depth: Real,
    },
    /// The iterative solver did not converge.
    #[error("wrapping did not converge after {iterations} iterations (residual {residual:.3e})")]
    NotConverged {
        /// Iterations done.
        iterations: usize,
        /// Final residual (relative to the obstacle size).
        residual: Real,
    },
    /// The shape parameters are invalid.
    #[error("invalid obstacle: {0}")]
    InvalidShape(String),
    /// An input is NaN or infinite.
    #[error("non-finite path point or hint")]
    NonFinite,
}

/// Parameter t ∈ [0, 1] of the point a + t·d of a segment closest to the
/// origin (0 for a degenerate segment).
pub(crate) fn closest_parameter<const D: usize>(
    a: &nalgebra::SVector<Real, D>,
    d: &nalgebra::SVector<Real, D>,
) -> Real {
    let dd = d.norm_squared();
    if dd > 0.0 {
        (-a.dot(d) / dd).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// `EndpointInside` for the first end whose distance `dist` to the
/// obstacle's core is below `r`.
pub(crate) fn check_outside(dist: [(Real, End); 2], r: Real) -> Result<(), WrapError> {
    for (d, end) in dist {
        if d < r {
            return Err(WrapError::EndpointInside { end, depth: r - d });
        }
    }
    Ok(())
}

/// [`check_outside`] of the distances √x for squared distances x [m²]
/// (the same outcome and depth, the root taken only when needed).
pub(crate) fn check_outside_squared(squared: [(Real, End); 2], r: Real) -> Result<(), WrapError> {
    for (x, end) in squared {
        if root_below(x, r) {
            return check_outside([(x.sqrt(), end); 2], r);
        }
    }
    Ok(())
}

/// Relative margin about r² outside which `root_below` and
/// `root_at_least` decide without the root: far above the rounding of x,
/// r² and the root (a few 2⁻⁵³).
const ROOT_MARGIN: Real = 1e-9;

/// r² with the margins, if the comparison can go without the root (r² a
/// normal number well inside the range).
#[inline]
fn square_bounds(r: Real) -> Option<(Real, Real)> {
    let rr = r * r;
    (1e-290..=1e290)
        .contains(&rr)
        .then_some((rr * (1.0 - ROOT_MARGIN), rr * (1.0 + ROOT_MARGIN)))
}

/// `x.sqrt() < r`, exactly, for a squared distance x [m²] and a radius r
/// [m]: decided from x against r² (1 ∓ 10⁻⁹) where that is certain,
/// otherwise by the root (as for x = NaN).
#[inline]
pub(crate) fn root_below(x: Real, r: Real) -> bool {
    match square_bounds(r) {
        Some((lo, _)) if x < lo => true,
        Some((_, hi)) if x > hi => false,
        _ => x.sqrt() < r,
    }
}

/// `x.sqrt() >= r`, exactly, as [`root_below`].
#[inline]
pub(crate) fn root_at_least(x: Real, r: Real) -> bool {
    match square_bounds(r) {
        Some((lo, _)) if x < lo => false,
        Some((_, hi)) if x > hi => true,
        _ => x.sqrt() >= r,
    }
}

/// Wrap over any shape.
// (inlined into the path's two calls: the result, a Wrap, is then
// written where it is read instead of copied out of a call)
#[inline(always)]
pub fn wrap(shape: &Shape, q: &WrapQuery) -> Result<Wrap, WrapError> {
    if !(q.a.iter().chain(q.b.iter()).all(|x| x.is_finite())
        && q.hint.is_none_or(|h| h.iter().all(|x| x.is_finite())))
    {
        return Err(WrapError::NonFinite);
    }
    if !shape.is_valid() {
        shape.check().map_err(WrapError::InvalidShape)?;
    }
    match *shape {
        Shape::Sphere { radius } => wrap_sphere(radius, q),
        Shape::Cylinder {
            radius,
            half_length,
        } => cylinder::wrap_cylinder_checked(radius, half_length, q),
        Shape::Ellipsoid { semi_axes } => wrap_ellipsoid(&semi_axes, q),
        Shape::Torus {
            ring_radius,
            tube_radius,
            through,
        } => wrap_torus(ring_radius, tube_radius, through, q),
        Shape::Ring { radius } => wrap_ring(radius, q),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The squared comparisons decide as the roots do, near r² (to the
    /// last bits), far from it and for NaN, infinity and extreme radii.
    #[test]
    fn squared_comparisons_equal_the_roots() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let mut cases = vec![
            (Real::NAN, 1.0),
            (Real::INFINITY, 1.0),
            (0.0, 1.0),
            (1.0, 1.0),
            (1e300, 1e160),
            (1e-300, 1e-160),
        ];
        for _ in 0..100_000 {
            let r: Real = 10f64.powf(rng.random_range(-4.0..-1.0));
            let rr = r * r;
            let x = match rng.random_range(0..3) {
                // within a few units in the last place of r²
                0 => Real::from_bits(
                    rr.to_bits()
                        .wrapping_add_signed(rng.random_range(-40i64..=40)),
                ),
                1 => rr * (1.0 + rng.random_range(-3e-9..3e-9)),
                _ => rr * rng.random_range(0.0..4.0),
            };
            cases.push((x, r));
        }
        for (x, r) in cases {
            assert_eq!(root_below(x, r), x.sqrt() < r, "{x} {r}");
            assert_eq!(root_at_least(x, r), x.sqrt() >= r, "{x} {r}");
        }
    }
}
