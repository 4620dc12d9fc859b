//! Cylinder wrapping: the exact helix for an infinite cylinder, the
//! capsule (finite cylinder with hemispherical caps) when the path reaches
//! a cap.
//!
//! # Infinite cylinder (radius R about local Z)
//!
//! Projected along the axis, the path is the 2-D shortest path around the
//! circle of radius R (tangent from a₂ to T₁, arc of angle θ, tangent from
//! T₂ to b₂, see `sphere.rs`), of 2-D length
//! ```text
//! L₂ = √(|a₂|² − R²) + R θ + √(|b₂|² − R²)
//! ```
//! Unrolling the cylinder turns the whole path into a straight line in the
//! (2-D arc length, z) plane: z varies linearly with the 2-D arc length
//! (a helix on the surface), so
//! ```text
//! L = √(L₂² + Δz²),   Δz = b_z − a_z,
//! z(T₁) = a_z + Δz l_a / L₂,   z(T₂) = a_z + Δz (l_a + R θ) / L₂,
//! surface length = (R θ / L₂) L = √((R θ)² + Δz_arc²)
//! ```
//! This is the shortest path in its class: any other has 2-D length ≥ L₂
//! and the same Δz.

use super::sphere::{Vec2, check_inputs, circle_wrap, cross2, hint_sense, straight};
use super::{
    End, Wrap, WrapError, WrapQuery, check_outside_squared, closest_parameter, root_at_least,
};
use crate::shape::CapsuleSurface;
use digitus_math::{Real, Vec3};

/// Shortest path from `q.a` to `q.b` outside a cylinder of radius `radius`
/// \[m\] about local Z through the origin; infinite for `half_length = None`,
/// otherwise a capsule: straight for |z| ≤ h, closed by hemispherical caps
/// of radius R centred at z = ±h (as [`crate::Shape::Cylinder`]).
///
/// # Infinite
///
/// * A point strictly inside (√(x² + y²) < R): [`WrapError::EndpointInside`]
///   with depth R − √(x² + y²).
/// * Without a hint: the straight line if the segment's projection a₂–b₂
///   does not cross the open disc, else the helix on the side it passes
///   (the shorter; a line through the axis: counter-clockwise about +Z).
/// * With a hint: the path passes the cylinder on the hint's side (a
///   homotopy side, so the length stays continuous as the points move):
///   the side of the line through the axis parallel to a₂ → b₂ on which
///   the hint's projection lies (a hint on that line: as without). If the
///   straight line passes on that side without touching: straight; if it
///   crosses the disc: the helix on the hint's side; if it passes on the
///   other side: the helix around the hint's side (the long way, θ up to
///   2π). The side is judged against the axis, not against the line a₂–b₂
///   itself, so that a hint placed on the surface between the line and the
///   axis still means that side of the cylinder.
/// * a₂ = b₂ (the segment parallel to the axis): the straight line (the
///   points are outside); a hint does not apply (no side is defined).
///
/// Result: `enter` = (T₁, z(T₁)), `exit` = (T₂, z(T₂)) (module doc),
/// `surface_length` = √((Rθ)² + Δz_arc²) \[m\], `wrap_angle` = θ, the angle
/// swept about the axis \[rad\] (the turning of the 2-D projection, not of
/// the 3-D direction, which turns by less on a helix), `iterations` 0,
/// `warm.params` = [θ, sense (+1 counter-clockwise about +Z), 0, 0].
/// Straight: `enter = exit` = the point of the segment closest to the axis.
///
/// # Finite (capsule)
///
/// * A point closer than R to the axis segment z ∈ [−h, h]:
///   [`WrapError::EndpointInside`].
/// * The segment a–b not closer than R to the axis segment: the straight
///   line (`enter = exit` = its point closest to the axis segment); a hint
///   does not force a wrap (a path beside a finite body may slide off its
///   end).
/// * Otherwise the infinite-cylinder solution (with the hint as above) if
///   its helix lies within |z| ≤ h: it is then exact for the capsule (the
///   capsule lies inside the infinite cylinder and the path is outside
///   both). Else the path reaches a cap: the geodesic solver
///   [`super::geodesic::wrap_implicit`] on the [`CapsuleSurface`], started
///   from the infinite-cylinder contact points moved onto the capsule.
pub fn wrap_cylinder(
    radius: Real,
    half_length: Option<Real>,
    q: &WrapQuery,
) -> Result<Wrap, WrapError> {
    check_inputs(radius, q)?;
    match half_length {
        None => infinite(radius, q),
        Some(h) if h.is_finite() && h >= 0.0 => capsule(radius, h, q),
        Some(h) => Err(WrapError::InvalidShape(format!(
            "half length must be finite and non-negative, got {h} m"
        ))),
    }
}

/// [`wrap_cylinder`] for inputs already checked: finite points and hint,
/// a valid shape (as [`super::wrap`] checks them).
pub(super) fn wrap_cylinder_checked(
    radius: Real,
    half_length: Option<Real>,
    q: &WrapQuery,
) -> Result<Wrap, WrapError> {
    match half_length {
        None => infinite(radius, q),
        Some(h) => capsule(radius, h, q),
    }
}

/// The infinite cylinder (module doc).
#[inline(always)]
fn infinite(r: Real, q: &WrapQuery) -> Result<Wrap, WrapError> {
    let (a, b) = (q.a, q.b);
    let (a2, b2) = (Vec2::new(a.x, a.y), Vec2::new(b.x, b.y));
    check_outside_squared(
        [(a2.norm_squared(), End::A), (b2.norm_squared(), End::B)],
        r,
    )?;
    let d2 = b2 - a2;
    let dd = d2.norm_squared();
    // the point of the segment closest to the axis, for a straight answer
    let closest = || a + (b - a) * closest_parameter(&a2, &d2);
    if dd == 0.0 {
        return Ok(straight(&a, &b, closest()));
    }
    let near = if cross2(&a2, &b2) >= 0.0 { 1.0 } else { -1.0 };
    let h2 = q.hint.map(|h| Vec2::new(h.x, h.y));
    let sense = hint_sense(&a2, &b2, h2.as_ref(), near);
    let cw = circle_wrap(r, &a2, &b2, sense);
    if cw.theta <= 0.0 {
        return Ok(straight(&a, &b, closest()));
    }
    let arc = r * cw.theta;
    let l2 = cw.la + arc + cw.lb;
    let dz = b.z - a.z;
    let z1 = a.z + dz * (cw.la / l2);
    let z2 = a.z + dz * ((cw.la + arc) / l2);
    let enter = Vec3::new(cw.t1.x, cw.t1.y, z1);
    let exit = Vec3::new(cw.t2.x, cw.t2.y, z2);
    Ok(Wrap::closed_form(
        enter,
        exit,
        (arc / l2) * (l2 * l2 + dz * dz).sqrt(),
        cw.theta,
        sense,
    ))
}

/// The capsule of half length `h` (see [`wrap_cylinder`]).
fn capsule(r: Real, h: Real, q: &WrapQuery) -> Result<Wrap, WrapError> {
    let (a, b) = (q.a, q.b);
    let axis = |p: &Vec3| Vec3::new(0.0, 0.0, p.z.clamp(-h, h));
    check_outside_squared(
        [
            ((a - axis(&a)).norm_squared(), End::A),
            ((b - axis(&b)).norm_squared(), End::B),
        ],
        r,
    )?;
    let (on_path, on_axis) =
        closest_segment_points(&a, &b, &Vec3::new(0.0, 0.0, -h), &Vec3::new(0.0, 0.0, h));
    if root_at_least((on_path - on_axis).norm_squared(), r) {
        return Ok(straight(&a, &b, on_path));
    }
    // the infinite cylinder's result is returned as it is (not taken
    // apart and put back together: a copy of the whole wrap)
    let result = infinite(r, q);
    let inf = match &result {
        Ok(inf) if inf.in_contact && !(inf.enter.z.abs() <= h && inf.exit.z.abs() <= h) => inf,
        _ => return result,
    };
    // onto the capsule: away from the nearest axis point
    let onto = |p: &Vec3| {
        let c = axis(p);
        let v = p - c;
        let n = v.norm();
        if n > 0.0 {
            c + v * (r / n)
        } else {
            c + Vec3::new(r, 0.0, 0.0)
        }
    };
    let surface = CapsuleSurface {
        radius: r,
        half_length: h,
    };
    let guess = Some((onto(&inf.enter), onto(&inf.exit)));
    match super::geodesic::wrap_implicit(&surface, r, q, guess) {
        // the helix guess can be poor when a point lies beyond a cap: retry
        // from the solver's own start (the segment)
        Err(WrapError::NotConverged { .. }) => super::geodesic::wrap_implicit(&surface, r, q, None),
        result => result,
    }
}

/// Closest points of the segments p₁–q₁ and p₂–q₂ (Ericson, Real-Time
/// Collision Detection, 5.1.9): minimise |p₁ + s d₁ − p₂ − t d₂|² over
/// s, t ∈ [0, 1]; degenerate (point) segments and parallel ones included.
fn closest_segment_points(p1: &Vec3, q1: &Vec3, p2: &Vec3, q2: &Vec3) -> (Vec3, Vec3) {
    let (d1, d2) = (q1 - p1, q2 - p2);
    let r = p1 - p2;
    let (a, e, f) = (d1.norm_squared(), d2.norm_squared(), d2.dot(&r));
    let (s, t) = if a == 0.0 && e == 0.0 {
        (0.0, 0.0)
    } else if a == 0.0 {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = d1.dot(&r);
        if e == 0.0 {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = d1.dot(&d2);
            let denom = a * e - b * b;
            let s = if denom > 0.0 {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let t = (b * s + f) / e;
            if t < 0.0 {
                ((-c / a).clamp(0.0, 1.0), 0.0)
            } else if t > 1.0 {
                (((b - c) / a).clamp(0.0, 1.0), 1.0)
            } else {
                (s, t)
            }
        }
    };
    (p1 + d1 * s, p2 + d2 * t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segment_closest_points_match_sampling() {
        let cases = [
            (
                Vec3::new(0.01, 0.02, -0.03),
                Vec3::new(-0.02, 0.01, 0.05),
                0.004,
            ),
            (
                Vec3::new(0.01, 0.0, 0.03),
                Vec3::new(0.01, 0.0, 0.05),
                0.004,
            ),
            (Vec3::new(0.01, 0.02, 0.0), Vec3::new(0.01, 0.02, 0.0), 0.0),
            (
                Vec3::new(0.0, 0.02, 0.01),
                Vec3::new(0.0, -0.02, 0.01),
                0.002,
            ),
        ];
        for (p, q, h) in cases {
            let (lo, hi) = (Vec3::new(0.0, 0.0, -h), Vec3::new(0.0, 0.0, h));
            let (x, y) = closest_segment_points(&p, &q, &lo, &hi);
            let mut best = Real::INFINITY;
            for i in 0..=400 {
                for j in 0..=40 {
                    let u = p + (q - p) * (i as Real / 400.0);
                    let v = lo + (hi - lo) * (j as Real / 40.0);
                    best = best.min((u - v).norm());
                }
            }
            assert!((x - y).norm() <= best + 1e-15 && (x - y).norm() > best - 2e-4);
        }
    }
}
