//! Torus wrapping: the true geodesic over the tube, found by
//! [`wrap_implicit`](super::geodesic::wrap_implicit).
//!
//! The torus about local Z has ring radius R (the tube's centre circle in
//! the plane z = 0) and tube radius r < R: `F = (ρ − R)² + z² − r²` with
//! `ρ = √(x² + y²)`; the distance of a point from the ring circle is
//! `d(x) = √((ρ − R)² + z²)`, and the solid torus is `d < r`.
//!
//! * Contact: the segment a–b penetrates the solid torus iff
//!   `min_{u∈[0,1]} d(a + u (b − a)) < r`. `d` is not convex along a line
//!   (up to four crossings of the surface), so the minimum is found by
//!   sampling (every r/4, 16 to 4096 samples) and golden-section refinement
//!   of every sampled local minimum.
//! * Guess: near the azimuth φ of the contact the tube is close to the
//!   cylinder of radius r whose axis is the ring's tangent line at
//!   `C = R (cos φ, sin φ, 0)`; the exact cylinder wrap
//!   ([`super::cylinder::wrap_cylinder`]) in that cylinder's frame gives the
//!   tangent points. Should it report no contact, the 2-D circle wrap in the
//!   meridian plane at φ (the tube's cross-section) is used instead.
//! * `through = false` (over the tube): φ is the azimuth of the segment's
//!   deepest point, the side is the cylinder's (the side the segment
//!   passes, or the hint's side, `q.hint` being passed to the cylinder in
//!   its frame). The path may pass any side of the tube, including through
//!   the hole if that is where the segment cuts the tube.
//! * `through = true` (threading the hole, like a tendon through a pulley
//!   ring): a and b must lie on opposite sides of the plane z = 0 (one of
//!   them in it is allowed). Straight if the segment crosses the plane
//!   inside the hole, `ρ < R − r`, without penetrating the tube. Otherwise
//!   the path wraps the inner side of the tube (the side facing the axis):
//!   at the azimuth of the rim point of [`super::ring::wrap_ring`] with the
//!   hole's radius `R − r` when the segment crosses the plane outside the
//!   hole, or of the segment's deepest point when it crosses inside but
//!   clips the tube; the cylinder guess then gets a hint on the axis side
//!   (`q.hint` is not used: the side is the hole's). The solution is accepted only if the path does thread the hole: it
//!   crosses z = 0, and every crossing has ρ < R.
//!
//! A path that would touch the torus twice (a straight part re-entering it,
//! or the contact reaching where the surface curves away from the path,
//! `κ < 0`, on the inner, saddle-shaped side) is not modelled: the solver
//! reports [`WrapError::NotConverged`].

use super::cylinder::wrap_cylinder;
use super::geodesic::{min_along, step_points, wrap_implicit_checked};
use super::ring::wrap_ring;
use super::{End, Wrap, WrapError, WrapQuery};
use crate::shape::TorusSurface;
use digitus_math::{Mat3, Real, Vec3};

/// Shortest path from `q.a` to `q.b` over (`through = false`) or through
/// (`through = true`) the torus about local Z with ring radius
/// `ring_radius` = R [m] and tube radius `tube_radius` = r [m] (see the
/// module doc for the contact test, the guess and the side).
///
/// Straight (not in contact): `enter = exit` is the point of the segment
/// nearest the ring circle. In contact: the geodesic wrap with the size r;
/// `wrap_angle = ∫|t'| ds` along the geodesic.
///
/// Errors: [`WrapError::InvalidShape`] unless `0 < r < R` (finite), or,
/// with `through`, when a and b lie strictly on the same side of z = 0 or
/// both in it ("a path through a torus must cross its plane");
/// [`WrapError::NonFinite`]; [`WrapError::EndpointInside`] with the depth
/// `r − d(x)` [m]; [`WrapError::NotConverged`] from the solver, also for
/// paths that would touch the torus twice or that fail to thread it.
pub fn wrap_torus(
    ring_radius: Real,
    tube_radius: Real,
    through: bool,
    q: &WrapQuery,
) -> Result<Wrap, WrapError> {
    let (big, r) = (ring_radius, tube_radius);
    if !(big.is_finite() && r.is_finite() && r > 0.0 && r < big) {
        return Err(WrapError::InvalidShape(format!(
            "torus needs 0 < tube_radius < ring_radius, got {r} and {big} m"
        )));
    }
    let finite = |v: &Vec3| v.iter().all(|x| x.is_finite());
    if !(finite(&q.a) && finite(&q.b) && q.hint.is_none_or(|h| finite(&h))) {
        return Err(WrapError::NonFinite);
    }
    let ring_distance = |x: &Vec3| ((x.x * x.x + x.y * x.y).sqrt() - big).hypot(x.z);
    for (end, x) in [(End::A, &q.a), (End::B, &q.b)] {
        let d = ring_distance(x);
        if d <= r {
            return Err(WrapError::EndpointInside { end, depth: r - d });
        }
    }
    if through && (q.a.z * q.b.z > 0.0 || (q.a.z == 0.0 && q.b.z == 0.0)) {
        return Err(WrapError::InvalidShape(
            "a path through a torus must cross its plane z = 0".into(),
        ));
    }
    let (a, b) = (q.a, q.b);
    let d = b - a;
    let samples = ((d.norm() / (0.25 * r)).ceil() as usize).clamp(16, 4096);
    let (u, d2) = min_along(&|u| (ring_distance(&(a + d * u))).powi(2), samples);
    let closest = a + d * u;
    let penetrates = d2.sqrt() < r;
    let surface = TorusSurface {
        ring_radius: big,
        tube_radius: r,
    };

    if !through {
        if !penetrates {
            return Ok(Wrap::straight(&a, &b, closest));
        }
        let phi = closest.y.atan2(closest.x);
        let guess = local_guess(big, r, phi, q, q.hint);
        return wrap_implicit_checked(&surface, r, q, &[guess], &|_| true);
    }

    // through the hole
    let u0 = a.z / (a.z - b.z);
    let x0 = a + d * u0;
    let rho0 = x0.x.hypot(x0.y);
    let hole = big - r;
    if rho0 < hole && !penetrates {
        return Ok(Wrap::straight(&a, &b, closest));
    }
    let phi = if rho0 < hole {
        closest.y.atan2(closest.x)
    } else {
        let ring = WrapQuery {
            a,
            b,
            hint: None,
            warm: None,
        };
        match wrap_ring(hole, &ring) {
            Ok(w) if w.in_contact && w.enter.x.hypot(w.enter.y) > 0.0 => w.enter.y.atan2(w.enter.x),
            _ => x0.y.atan2(x0.x),
        }
    };
    // a hint on the axis side of the tube at φ
    let inner = Vec3::new(phi.cos(), phi.sin(), 0.0) * (big - 2.0 * r);
    let guess = local_guess(big, r, phi, q, Some(inner));
    let threads = |w: &Wrap| threads_hole(&surface, big, &a, &b, w);
    // the side is the hole's: the hint is not used
    let free = WrapQuery {
        hint: None,
        ..q.clone()
    };
    wrap_implicit_checked(&surface, r, &free, &[guess], &threads)
}

/// Whether the path of `w` crosses z = 0, and only at ρ < R.
fn threads_hole(surface: &TorusSurface, big: Real, a: &Vec3, b: &Vec3, w: &Wrap) -> bool {
    let mut path = vec![*a];
    if w.in_contact {
        let r = surface.tube_radius;
        let t0 = Vec3::new(w.warm.params[0], w.warm.params[1], w.warm.params[2]);
        match step_points(surface, r, &w.enter, &t0, w.surface_length) {
            Ok(points) => path.extend(points),
            Err(_) => return false,
        }
    }
    path.push(*b);
    let mut crossings = 0;
    for s in path.windows(2) {
        let (p, q) = (s[0], s[1]);
        if p.z * q.z > 0.0 || (p.z == 0.0 && q.z == 0.0) {
            continue;
        }
        let x = p + (q - p) * (p.z / (p.z - q.z));
        if x.x.hypot(x.y) >= big {
            return false;
        }
        crossings += 1;
    }
    crossings > 0
}

/// Guess `(enter, exit)` from the cylinder of radius r along the ring's
/// tangent at azimuth `phi`, or from the tube's cross-section circle.
fn local_guess(
    big: Real,
    r: Real,
    phi: Real,
    q: &WrapQuery,
    hint: Option<Vec3>,
) -> Option<(Vec3, Vec3)> {
    let radial = Vec3::new(phi.cos(), phi.sin(), 0.0);
    let up = Vec3::z();
    let centre = radial * big;
    // rows: local x = radial, y = up, z = radial × up (the ring tangent)
    let m = Mat3::from_rows(&[
        radial.transpose(),
        up.transpose(),
        radial.cross(&up).transpose(),
    ]);
    let to_local = |x: &Vec3| m * (x - centre);
    let to_world = |x: &Vec3| centre + m.transpose() * x;
    let local = WrapQuery {
        a: to_local(&q.a),
        b: to_local(&q.b),
        hint: hint.map(|h| to_local(&h)),
        warm: None,
    };
    if let Ok(w) = wrap_cylinder(r, None, &local) {
        if w.in_contact {
            return Some((to_world(&w.enter), to_world(&w.exit)));
        }
    }
    // cross-section circle in the meridian plane (coordinates radial, up)
    let a2 = (local.a.x, local.a.y);
    let b2 = (local.b.x, local.b.y);
    let side = match local.hint {
        Some(h) => (h.x, h.y),
        None => {
            // the side of the chord's point nearest the centre
            let (dx, dy) = (b2.0 - a2.0, b2.1 - a2.1);
            let dd = dx * dx + dy * dy;
            let u = if dd > 0.0 {
                (-(a2.0 * dx + a2.1 * dy) / dd).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (a2.0 + u * dx, a2.1 + u * dy)
        }
    };
    let cross = (b2.0 - a2.0) * side.1 - (b2.1 - a2.1) * side.0;
    // passing the side's point: counter-clockwise (+1) when it is on the right
    let sense = if cross > 0.0 { -1.0 } else { 1.0 };
    let tangent_point = |p: (Real, Real), s: Real| -> Option<(Real, Real)> {
        let p2 = p.0 * p.0 + p.1 * p.1;
        let l = (p2 - r * r).sqrt();
        if l.is_nan() || l <= 0.0 {
            return None;
        }
        let k = r / p2;
        Some((k * (r * p.0 - s * l * p.1), k * (r * p.1 + s * l * p.0)))
    };
    let t1 = tangent_point(a2, sense)?;
    let t2 = tangent_point(b2, -sense)?;
    let back = |t: (Real, Real)| to_world(&Vec3::new(t.0, t.1, 0.0));
    Some((back(t1), back(t2)))
}
