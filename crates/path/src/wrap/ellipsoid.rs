//! Ellipsoid wrapping: the true geodesic, found by
//! [`wrap_implicit`](super::geodesic::wrap_implicit).
//!
//! The ellipsoid `F = (x/a)² + (y/b)² + (z/c)² − 1` with semi-axes
//! `s = (a, b, c)` [m] is the unit sphere in the scaled coordinates
//! `x' = x ⊘ s` (component-wise division). The scaling is affine, so it
//! keeps straight lines straight and tangent lines tangent:
//!
//! * Contact: the segment a–b enters the open ellipsoid iff the scaled
//!   segment enters the open unit ball, `min_{u∈[0,1]} |a' + u (b' − a')|
//!   < 1` (exact, closed form).
//! * Guess: the great-circle wrap of the scaled points over the unit
//!   sphere ([`super::sphere::wrap_sphere`]); its tangent points, mapped
//!   back (`x = s ⊙ x'`), lie on the ellipsoid with the straight parts
//!   from `a` and `b` exactly tangent to it. Only the arc between them is
//!   not a geodesic of the ellipsoid (an ellipse section), which Newton
//!   corrects.
//! * Side: the side hint `q.hint` is scaled the same way and passed to the
//!   sphere, so it means what it means for a sphere (the path passes on
//!   the hint's side of the centre), judged in the scaled coordinates. A
//!   hinted path is a constrained one (it may not be a free local minimum:
//!   the cable is held on that side).
//! * Without a hint the path must be a stable local minimum (see
//!   [`wrap_implicit`](super::geodesic::wrap_implicit)). Two cold starts
//!   are solved and the shorter stable solution kept: the scaled sphere's,
//!   and the surface point nearest the segment's deepest point with a
//!   geodesic of zero length (the side of least deviation; on a flat
//!   ellipsoid, over the nearer face where the sphere's plane may lead
//!   round the rim, a path the cable would slide off). If neither gives a
//!   stable path (a and b nearly opposite, where the great-circle plane is
//!   ill-defined), the guesses from the six axis sides (±X, ±Y, ±Z hints to
//!   the sphere) are tried and the shortest stable solution kept.

use super::geodesic::wrap_implicit_checked;
use super::sphere::wrap_sphere;
use super::{End, Wrap, WrapError, WrapQuery};
use crate::shape::EllipsoidSurface;
use digitus_math::Vec3;

/// Shortest path from `q.a` to `q.b` over the ellipsoid with semi-axes
/// `semi_axes = (a, b, c)` [m] along local X, Y, Z, centred at the origin.
///
/// Straight (not in contact) when the segment does not enter the open
/// ellipsoid; `enter = exit` is then the point of the segment with the
/// smallest scaled radius `|x ⊘ s|` (the point that would touch first if
/// the ellipsoid grew about its centre). In contact: the geodesic wrap of
/// [`wrap_implicit`](super::geodesic::wrap_implicit) with the size
/// `min(a, b, c)` and the guesses of the module doc; `wrap_angle = ∫|t'| ds` along the geodesic.
///
/// Errors: [`WrapError::InvalidShape`] unless all semi-axes are finite and
/// positive; [`WrapError::NonFinite`]; [`WrapError::EndpointInside`] when
/// `F(a) ≤ 0` or `F(b) ≤ 0`, with the depth measured along the ray from
/// the centre, `|x| (1/|x'| − 1)` [m]; [`WrapError::NotConverged`] from the
/// solver.
pub fn wrap_ellipsoid(semi_axes: &Vec3, q: &WrapQuery) -> Result<Wrap, WrapError> {
    if !semi_axes.iter().all(|&x| x.is_finite() && x > 0.0) {
        return Err(WrapError::InvalidShape(format!(
            "ellipsoid semi-axes must be positive, got {semi_axes:?} m"
        )));
    }
    let finite = |v: &Vec3| v.iter().all(|x| x.is_finite());
    if !(finite(&q.a) && finite(&q.b) && q.hint.is_none_or(|h| finite(&h))) {
        return Err(WrapError::NonFinite);
    }
    let a = q.a.component_div(semi_axes);
    let b = q.b.component_div(semi_axes);
    for (end, x, xs) in [(End::A, &q.a, &a), (End::B, &q.b, &b)] {
        let r = xs.norm();
        if r <= 1.0 {
            let depth = if r > 0.0 {
                x.norm() * (1.0 / r - 1.0)
            } else {
                semi_axes.min()
            };
            return Err(WrapError::EndpointInside { end, depth });
        }
    }
    // closest approach of the scaled segment to the centre
    let d = b - a;
    let u = super::closest_parameter(&a, &d);
    if (a + d * u).norm_squared() >= 1.0 {
        return Ok(Wrap::straight(&q.a, &q.b, q.a + (q.b - q.a) * u));
    }
    let surface = EllipsoidSurface {
        semi_axes: *semi_axes,
    };
    let sphere_guess = |hint: Option<Vec3>| {
        let scaled = WrapQuery {
            a,
            b,
            hint,
            warm: None,
        };
        wrap_sphere(1.0, &scaled)
            .ok()
            .filter(|w| w.in_contact)
            .map(|w| {
                (
                    w.enter.component_mul(semi_axes),
                    w.exit.component_mul(semi_axes),
                )
            })
    };
    let size = semi_axes.min();
    if let Some(h) = q.hint {
        let guess = sphere_guess(Some(h.component_div(semi_axes)));
        return wrap_implicit_checked(&surface, size, q, &[guess], &|_| true);
    }
    // the scaled sphere's plane, and the surface point nearest the
    // segment's deepest point (the side of least deviation: on a flat
    // ellipsoid, over the nearer face)
    match wrap_implicit_checked(&surface, size, q, &[sphere_guess(None), None], &|_| true) {
        Err(e @ WrapError::NotConverged { .. }) => {
            // neither is a stable path (a and b nearly opposite): try the
            // planes of the six axis sides
            let guesses: Vec<_> = (0..6)
                .map(|k| {
                    let mut h = Vec3::zeros();
                    h[k / 2] = if k % 2 == 0 { 2.0 } else { -2.0 };
                    sphere_guess(Some(h))
                })
                .filter(Option::is_some)
                .collect();
            let cold = WrapQuery {
                warm: None,
                ..q.clone()
            };
            wrap_implicit_checked(&surface, size, &cold, &guesses, &|_| true).map_err(|_| e)
        }
        r => r,
    }
}
