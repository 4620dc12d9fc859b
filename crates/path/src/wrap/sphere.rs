//! Sphere wrapping: the exact great-circle solution.
//!
//! The shortest path from `a` to `b` outside a sphere of radius R at the
//! origin lies in the plane through `a`, `b` and the centre. In that plane
//! it is the 2-D circle problem solved by [`circle_wrap`]: the straight
//! tangent from `a` to T₁, the arc T₁ → T₂ of angle θ, the tangent from T₂
//! to `b`:
//! ```text
//! L = √(|a|² − R²) + R θ + √(|b|² − R²),
//! θ = ψ − α_a − α_b                (the side the segment passes)
//! θ = 2π − ψ − α_a − α_b           (the other side)
//! ψ = ∠(a, b) ∈ [0, π],  α_p = acos(R / |p|)
//! ```
//! θ > 0 on the near side exactly when the segment a–b enters the open
//! ball, so the length is C¹ through touchdown (θ → 0, the two tangent
//! points merge with the closest point of the segment).

use super::{End, Wrap, WrapError, WrapQuery, check_outside, closest_parameter};
use digitus_math::{Real, Vec3};
use nalgebra::Vector2;
use std::f64::consts::TAU;

/// A 2-D vector (in-plane coordinates) \[m\].
pub(super) type Vec2 = Vector2<Real>;

/// `a × b` of two 2-D vectors (z component) \[m²\].
pub(super) fn cross2(a: &Vec2, b: &Vec2) -> Real {
    a.x * b.y - a.y * b.x
}

/// The tangent construction of the shortest path from A to B around a
/// circle of radius r at the origin, in a given sense.
#[derive(Clone, Copy, Debug)]
pub(super) struct CircleWrap {
    /// Tangent point of the straight part from A \[m\].
    pub t1: Vec2,
    /// Tangent point of the straight part to B \[m\].
    pub t2: Vec2,
    /// |A − T₁| = √(|A|² − r²) \[m\].
    pub la: Real,
    /// |T₂ − B| = √(|B|² − r²) \[m\].
    pub lb: Real,
    /// Arc angle T₁ → T₂ \[rad\]; ≤ 0 when the straight line A–B passes on
    /// this side without touching (then the arc and the tangent points are
    /// not a path: use the straight line).
    pub theta: Real,
}

/// Shortest path from `a` to `b` (both at least `r` from the origin)
/// around the circle of radius `r`, going counter-clockwise (circle on the
/// left of the direction of travel) for `sense = +1`, clockwise for −1.
///
/// ```text
/// T₁ = r/|A|² (r A + s l_A A⊥),   T₂ = r/|B|² (r B − s l_B B⊥),
/// l_P = √(|P|² − r²),  A⊥ = (−A_y, A_x),
/// θ = ψ − α_A − α_B  if s = sign(A × B) (the near side), else 2π − ψ − α_A − α_B,
/// ψ = arg(A·B + i|A × B|) ∈ [0, π],  α_P = arg(r + i l_P) ∈ [0, π/2)
/// ```
/// (`A × B = 0`: the near side is counter-clockwise.) The angles are added
/// as arguments of complex numbers, which multiply, so that one atan2
/// gives the sum: ψ − α_A − α_B = arg(z_ψ z̄_A z̄_B) on the near side (in
/// (−π, π], atan2's range), and φ = arg(z_ψ z_A z_B) ≡ ψ + α_A + α_B
/// (mod 2π) on the other, θ = 2π − φ for φ ≥ 0, −φ for φ < 0 (the sum lies
/// in [0, 2π)).
#[inline(always)]
pub(super) fn circle_wrap(r: Real, a: &Vec2, b: &Vec2, sense: Real) -> CircleWrap {
    let da2 = a.norm_squared();
    let db2 = b.norm_squared();
    let la = (da2 - r * r).max(0.0).sqrt();
    let lb = (db2 - r * r).max(0.0).sqrt();
    let perp = |v: &Vec2| Vec2::new(-v.y, v.x);
    let t1 = (a * r + perp(a) * (sense * la)) * (r / da2);
    let t2 = (b * r - perp(b) * (sense * lb)) * (r / db2);
    let c = cross2(a, b);
    let near = if c >= 0.0 { 1.0 } else { -1.0 };
    // z_ψ (z̄_A z̄_B on the near side, z_A z_B on the other): s = −1 conjugates
    let s = if sense == near { -1.0 } else { 1.0 };
    let times = |(x, y): (Real, Real), l: Real| (x * r - y * (s * l), y * r + x * (s * l));
    let (x, y) = times(times((a.dot(b), c.abs()), la), lb);
    let phi = y.atan2(x);
    let theta = if s < 0.0 {
        phi
    } else if phi >= 0.0 {
        TAU - phi
    } else {
        -phi
    };
    CircleWrap {
        t1,
        t2,
        la,
        lb,
        theta,
    }
}

/// Sense (+1 counter-clockwise, −1 clockwise) of the path from A to B that
/// passes the centre on the side of the hint H (2-D, in-plane).
///
/// The side of H is that of the line through the centre parallel to A → B:
/// `sign((B − A) × H)`; a hint on the left of it asks the path to pass on
/// the left of the centre, so the circle is on the right of the travel
/// (clockwise). A hint on that line, or none: `default`.
pub(super) fn hint_sense(a: &Vec2, b: &Vec2, hint: Option<&Vec2>, default: Real) -> Real {
    match hint.map(|h| cross2(&(b - a), h)) {
        Some(side) if side > 0.0 => -1.0,
        Some(side) if side < 0.0 => 1.0,
        _ => default,
    }
}

/// Validity of a radius and of the query's numbers.
pub(super) fn check_inputs(radius: Real, q: &WrapQuery) -> Result<(), WrapError> {
    if !(radius.is_finite() && radius > 0.0) {
        return Err(WrapError::InvalidShape(format!(
            "radius must be positive, got {radius} m"
        )));
    }
    check_finite(q)
}

/// All of the query's points (a, b, hint) finite.
pub(super) fn check_finite(q: &WrapQuery) -> Result<(), WrapError> {
    let finite = q.a.iter().chain(q.b.iter()).all(|x| x.is_finite());
    if !finite || q.hint.is_some_and(|h| !h.iter().all(|x| x.is_finite())) {
        return Err(WrapError::NonFinite);
    }
    Ok(())
}

/// Shortest path from `q.a` to `q.b` outside the sphere of radius `radius`
/// \[m\] centred at the origin (exact great-circle solution, no iterations).
///
/// * Either point strictly inside (|p| < R): [`WrapError::EndpointInside`]
///   with depth R − |p|. A point on the surface is fine.
/// * The segment a–b does not enter the open ball: the straight line,
///   `enter = exit` = the point of the segment closest to the centre. A
///   hint does not force a wrap then (for a sphere a path passing beside
///   it on either side is free to slide off).
/// * Otherwise the great-circle wrap in the plane through a, b and the
///   centre: `enter` = T₁, `exit` = T₂ (see the module doc),
///   `surface_length` = R θ \[m\], `wrap_angle` = θ \[rad\] (on a great circle
///   the arc angle is the turning of the path direction), `iterations` 0.
///   The arc is on the side the segment passes (the shorter wrap, the
///   only stable one: a cable round the long way slides off), with or
///   without a hint, so the length is continuous in a and b. (A hint used
///   to choose the arc, which made the length jump where the hint's side
///   of the segment changed.)
/// * a, b and the centre collinear (|b⊥| ≤ 10⁻¹⁴ |b|, b⊥ the part of b
///   normal to a): every plane through the line is a solution; the plane
///   containing the hint is taken (the arc passes the hint's side: the
///   hint's only effect on a sphere, a tie-break), else
///   the plane spanned by the line and the coordinate axis least aligned
///   with it, the arc passing on that axis' positive side.
///
/// `warm.params` = [θ, sense (+1 counter-clockwise about a × b), 0, 0].
pub fn wrap_sphere(radius: Real, q: &WrapQuery) -> Result<Wrap, WrapError> {
    check_inputs(radius, q)?;
    let (a, b, r) = (q.a, q.b, radius);
    check_outside([(a.norm(), End::A), (b.norm(), End::B)], r)?;
    let d = b - a;
    let t = closest_parameter(&a, &d);
    let closest = a + d * t;
    if closest.norm_squared() >= r * r {
        return Ok(straight(&a, &b, closest));
    }
    // in-plane orthonormal basis (e1, e2) with a on +e1 and b in the upper half
    let e1 = a / a.norm();
    let b_perp = b - e1 * b.dot(&e1);
    let degenerate = b_perp.norm() <= 1e-14 * b.norm();
    let e2 = if !degenerate {
        b_perp / b_perp.norm()
    } else {
        let from_hint = q.hint.and_then(|h| {
            let hp = h - e1 * h.dot(&e1);
            (hp.norm() > 1e-14 * h.norm()).then(|| hp / hp.norm())
        });
        from_hint.unwrap_or_else(|| least_aligned_perpendicular(&e1))
    };
    let to2 = |p: &Vec3| Vec2::new(p.dot(&e1), p.dot(&e2));
    let (a2, b2) = (to2(&a), to2(&b));
    let near = if cross2(&a2, &b2) >= 0.0 { 1.0 } else { -1.0 };
    // the shorter arc, on the side the segment passes; collinear: through
    // +e2 (the hint's side, if any), counter-clockwise from a (on +e1) to b
    // (near −e1)
    let sense = if degenerate { 1.0 } else { near };
    let cw = circle_wrap(r, &a2, &b2, sense);
    if cw.theta <= 0.0 {
        // touchdown to rounding: not in contact
        return Ok(straight(&a, &b, closest));
    }
    let to3 = |p: &Vec2| e1 * p.x + e2 * p.y;
    let (enter, exit) = (to3(&cw.t1), to3(&cw.t2));
    Ok(Wrap::closed_form(
        enter,
        exit,
        r * cw.theta,
        cw.theta,
        sense,
    ))
}

/// The straight solution with the warm start filled.
pub(super) fn straight(a: &Vec3, b: &Vec3, closest: Vec3) -> Wrap {
    let mut w = Wrap::straight(a, b, closest);
    w.warm.enter = closest;
    w.warm.exit = closest;
    w
}

/// A unit vector normal to the unit vector `u`: the coordinate axis least
/// aligned with `u`, made normal to it (deterministic).
pub(super) fn least_aligned_perpendicular(u: &Vec3) -> Vec3 {
    let k = if u.x.abs() <= u.y.abs() && u.x.abs() <= u.z.abs() {
        0
    } else if u.y.abs() <= u.z.abs() {
        1
    } else {
        2
    };
    let mut e = Vec3::zeros();
    e[k] = 1.0;
    let p = e - u * u[k];
    p / p.norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q(a: Vec3, b: Vec3, hint: Option<Vec3>) -> WrapQuery<'static> {
        WrapQuery {
            a,
            b,
            hint,
            warm: None,
        }
    }

    #[test]
    fn tangent_points_are_tangent_and_on_the_sphere() {
        let r = 0.005;
        let (a, b) = (
            Vec3::new(-0.02, 0.003, 0.001),
            Vec3::new(0.015, -0.001, 0.004),
        );
        for hint in [
            None,
            Some(Vec3::new(0.0, 0.0, 1.0)),
            Some(Vec3::new(0.0, 0.0, -1.0)),
        ] {
            let w = wrap_sphere(r, &q(a, b, hint)).unwrap();
            assert!(w.in_contact);
            for (p, t) in [(a, w.enter), (b, w.exit)] {
                assert!((t.norm() - r).abs() < 1e-15, "on the sphere");
                assert!((p - t).dot(&t).abs() < 1e-17, "tangent");
            }
            let chord = (w.exit - w.enter).norm();
            assert!((2.0 * r * (w.wrap_angle / 2.0).sin() - chord).abs() < 1e-15);
        }
    }

    #[test]
    fn collinear_and_coincident_points_are_finite() {
        let r = 0.004;
        let a = Vec3::new(0.01, 0.01, 0.01);
        for hint in [None, Some(Vec3::new(0.0, 0.01, -0.01)), Some(a)] {
            let w = wrap_sphere(r, &q(a, -a * 2.0, hint)).unwrap();
            let l = w.length(&a, &(-a * 2.0));
            let d = a.norm();
            let db = 2.0 * d;
            let expect = (d * d - r * r).sqrt()
                + (db * db - r * r).sqrt()
                + r * (std::f64::consts::PI - (r / d).acos() - (r / db).acos());
            assert!((l - expect).abs() < 1e-15, "{l} {expect}");
        }
        let w = wrap_sphere(r, &q(a, a, None)).unwrap();
        assert!(!w.in_contact && w.length(&a, &a) == 0.0);
    }
}
