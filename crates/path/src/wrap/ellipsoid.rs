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
//! * Guesses: a fan of planar sections ([`section_guesses`]): for sides
//!   every 22.5° around the scaled segment (half round, on its side; all
//!   round for a segment near the centre), the tangent wrap round the
//!   circle in which the plane through the segment on that side cuts the
//!   unit ball (one of them is the scaled sphere's great circle), mapped
//!   back (`x = s ⊙ x'`): the tangent points lie on the ellipsoid with the
//!   straight parts from `a` and `b` exactly tangent to it; only the arc is
//!   not a geodesic (an ellipse section), which Newton corrects. The
//!   sections whose length is a local minimum over the fan (up to 3,
//!   shortest first) are solved; if none converges, the surface point
//!   nearest the segment's deepest point with a geodesic of zero length.
//! * The path must be a stable local minimum (see
//!   [`wrap_implicit`](super::geodesic::wrap_implicit)), and the shortest
//!   of the solutions is kept: the shortest path outside the ellipsoid,
//!   whose length is continuous in `a` and `b` even where it changes sides
//!   (round an elongated ellipsoid's tip, say, where two stable paths pass
//!   either side and the great circle the segment passes leads between
//!   them, to a saddle of the length, which is refused).
//! * Side hint: a tie-break only. Of solutions equally short (to 1e-9 of
//!   the smallest semi-axis) the one further towards the hint is kept; a
//!   line through the centre takes its fan from the hint's side. A hint
//!   does not hold the path on a side (as OpenSim's quadrant does): a
//!   hinted side that stops being a local minimum would make the length
//!   jump (the ARMS 4.3 flexors over the carpal ellipsoid did, by up to
//!   25 mm), and a hinted long way round is not a path a cable stays on.

use super::geodesic::wrap_implicit_collect;
use super::sphere::{Vec2, circle_wrap, least_aligned_perpendicular};
use super::{End, Wrap, WrapError, WrapQuery};
use crate::shape::EllipsoidSurface;
use digitus_math::{Real, Vec3};
use std::f64::consts::TAU;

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
    let size = semi_axes.min();
    let guesses = section_guesses(semi_axes, &a, &b, q.hint.as_ref());
    let free = WrapQuery {
        hint: None,
        ..q.clone()
    };
    let solve = |guesses: &[Option<(Vec3, Vec3)>]| {
        wrap_implicit_collect(
            &surface,
            size,
            &free,
            guesses,
            &|_| true,
            q.hint.as_ref(),
            &mut Vec::new(),
        )
    };
    solve(&guesses).or_else(|e| solve(&[None]).map_err(|_| e))
}

/// Sides of the fan of planar sections (every 22.5°).
const FAN: usize = 16;
/// Chords of a section's arc in its length estimate.
const ARC_CHORDS: usize = 8;
/// Depth of the segment's closest approach to the centre (scaled units: 0
/// at the centre, 1 at the surface) below which the fan goes all round;
/// above it, half round on the segment's side (from one side, through the
/// great circle the segment passes, to the other side: never the long way).
const FULL_FAN_DEPTH: Real = 0.05;
/// Most section guesses solved (the shortest local minima of the fan).
const MAX_SECTIONS: usize = 3;

/// Starting guesses: the planar sections of the fan whose length is a
/// local minimum over the fan (shortest first, at most [`MAX_SECTIONS`]).
///
/// In the scaled coordinates (`a`, `b`: the ends divided by the semi-axes)
/// let `d` be the unit direction of the segment and `ĥ` the unit vector
/// from the centre to the closest point of its line (for a line through
/// the centre: normal to `d` towards the hint, else the coordinate axis
/// least aligned with `d`). For each side `σ = ĥ cos φ + (d × ĥ) sin φ`,
/// `φ = 2πk/FAN` with `|φ| ≤ π/2` (all round if the line passes within
/// [`FULL_FAN_DEPTH`] of the centre), the plane through the line spanned by
/// `d` and `σ` cuts the unit ball in a circle (centre `δν`, `ν = d × σ`,
/// `δ = ν·a`, radius `√(1 − δ²)`, which the line crosses); the 2-D
/// tangent wrap round that circle on the `σ` side of the line (`σ = ĥ`:
/// the great circle the segment passes, the scaled sphere's wrap; `σ =
/// −ĥ`: its long way), mapped back (`x = s ⊙ x'`), is a path outside the
/// ellipsoid with both straight parts tangent to it (the map is affine)
/// and a planar arc on it: an upper bound of the length of a nearby
/// shortest path, estimated with [`ARC_CHORDS`] chords. Each local minimum
/// of that length over the fan marks a side the shortest path may take:
/// round either side of an elongated ellipsoid's tip, say, where the great
/// circle the segment passes leads between them (a saddle of the length).
fn section_guesses(
    semi_axes: &Vec3,
    a: &Vec3,
    b: &Vec3,
    hint: Option<&Vec3>,
) -> Vec<Option<(Vec3, Vec3)>> {
    let d = (b - a).normalize();
    let c0 = a - d * a.dot(&d);
    let h = c0.norm();
    let from_hint = hint.and_then(|h| {
        let h = h.component_div(semi_axes);
        (h - d * h.dot(&d)).try_normalize(1e-12)
    });
    let hhat = if h > 1e-12 {
        c0 / h
    } else {
        from_hint.unwrap_or_else(|| least_aligned_perpendicular(&d))
    };
    let e2 = d.cross(&hhat);
    let real = |p: &Vec3| p.component_mul(semi_axes);
    let (ar, br) = (real(a), real(b));
    // the half fan on the segment's side, or all round for a segment near
    // the centre (where the near side is ill-defined)
    let full = h < FULL_FAN_DEPTH;
    let count = if full { FAN } else { FAN / 2 + 1 };
    let sections: Vec<Option<(Real, Vec3, Vec3)>> = (0..count)
        .map(|k| {
            let phi = if full {
                TAU * k as Real / FAN as Real
            } else {
                TAU * (k as Real / FAN as Real - 0.25)
            };
            let sigma = hhat * phi.cos() + e2 * phi.sin();
            let nu = d.cross(&sigma);
            let delta = nu.dot(a);
            let rho = (1.0 - delta * delta).max(0.0).sqrt();
            let centre = nu * delta;
            let to2 = |p: &Vec3| Vec2::new((p - centre).dot(&d), (p - centre).dot(&sigma));
            // travel along +d with the circle below (on the right): clockwise
            let cw = circle_wrap(rho, &to2(a), &to2(b), -1.0);
            if !(cw.theta > 0.0 && rho > 0.0) {
                return None;
            }
            let at = |alpha: Real| real(&(centre + (d * alpha.cos() + sigma * alpha.sin()) * rho));
            let start = cw.t1.y.atan2(cw.t1.x);
            let mut arc = 0.0;
            let mut prev = at(start);
            let enter = prev;
            for j in 1..=ARC_CHORDS {
                let p = at(start - cw.theta * j as Real / ARC_CHORDS as Real);
                arc += (p - prev).norm();
                prev = p;
            }
            let length = (enter - ar).norm() + arc + (br - prev).norm();
            length.is_finite().then_some((length, enter, prev))
        })
        .collect();
    let len = |k: usize| sections[k].map_or(Real::INFINITY, |s| s.0);
    let (before, after): (Vec<Real>, Vec<Real>) = if full {
        (
            (0..count).map(|k| len((k + count - 1) % count)).collect(),
            (0..count).map(|k| len((k + 1) % count)).collect(),
        )
    } else {
        let at = |k: Option<usize>| k.filter(|&k| k < count).map_or(Real::INFINITY, len);
        (
            (0..count).map(|k| at(k.checked_sub(1))).collect(),
            (0..count).map(|k| at(Some(k + 1))).collect(),
        )
    };
    let mut minima: Vec<(Real, Vec3, Vec3)> = (0..count)
        .filter(|&k| {
            let l = len(k);
            l.is_finite() && l < before[k] && l <= after[k]
        })
        .filter_map(|k| sections[k])
        .collect();
    if minima.is_empty() {
        // a flat fan (a sphere with a and b opposite): its shortest
        minima.extend(
            sections
                .iter()
                .flatten()
                .min_by(|x, y| x.0.total_cmp(&y.0))
                .copied(),
        );
    }
    minima.sort_by(|x, y| x.0.total_cmp(&y.0));
    minima
        .into_iter()
        .take(MAX_SECTIONS)
        .map(|(_, p, q)| Some((p, q)))
        .collect()
}
