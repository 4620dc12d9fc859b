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
//! * Other side (`through = false`, no hint): if the segment passes within
//!   r/2 of the tube's centre circle, or the first side fails, the other
//!   way around the cross-section is solved too and the shorter kept.
//!
//! Two contacts: when the shortest path touches the torus twice (e.g. both
//! points near the plane on opposite sides of the axis, the segment
//! cutting the tube twice; or a path through the hole past the inner tube
//! on both sides), `a → P₁ → Q₁ → P₂ → Q₂ → b` is solved by
//! [`wrap_implicit_double`](super::geodesic::wrap_implicit_double) (Newton
//! on both geodesics together) from the splits of [`double_guesses`]: the
//! segment's two stretches inside the tube (both sides of the tube for
//! each, or the hint's), a single contact whose straight part re-enters
//! the torus (with a new contact where it does), and, through the hole
//! when no single contact threads it, the legs a → rim point → b of the
//! ring wrap. The shortest accepted single or double contact is returned;
//! for a double one `enter = P₁`, `exit = Q₂` and `surface_length` spans
//! everything between them (see [`Wrap`]). Paths touching three times, or
//! reaching where the surface curves away from the path (`κ < 0`, on the
//! inner, saddle-shaped side), are refused with
//! [`WrapError::NotConverged`].

use super::cylinder::wrap_cylinder;
use super::geodesic::{
    min_along, step_points, wrap_implicit_collect, wrap_implicit_double_checked,
};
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
/// `wrap_angle = ∫|t'| ds` along the geodesic (both geodesics of a double
/// contact, whose `surface_length` is `ℓ₁ + |P₂ − Q₁| + ℓ₂`; it is longer
/// than `warm.params[3] = ℓ₁`, which tells the two kinds apart).
///
/// Errors: [`WrapError::InvalidShape`] unless `0 < r < R` (finite), or,
/// with `through`, when a and b lie strictly on the same side of z = 0 or
/// both in it ("a path through a torus must cross its plane");
/// [`WrapError::NonFinite`]; [`WrapError::EndpointInside`] with the depth
/// `r − d(x)` [m]; [`WrapError::NotConverged`] from the solver, also for
/// paths that would touch the torus three times or that fail to thread it.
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
        let mut reentering = Vec::new();
        let mut single =
            wrap_implicit_collect(&surface, r, q, &[guess], &|_| true, None, &mut reentering);
        if q.hint.is_none() {
            // the other way around the tube's cross-section, if the segment
            // passes near the tube's centre line or the first side fails
            let centre = Vec3::new(phi.cos(), phi.sin(), 0.0) * big;
            let centred = (closest - centre).norm() < 0.5 * r;
            if let (true, [_, Some(other)]) = (
                centred || single.is_err(),
                &sides(big, r, phi, &closest, q)[..],
            ) {
                let guess = local_guess(big, r, phi, q, Some(*other));
                let other = wrap_implicit_collect(
                    &surface,
                    r,
                    q,
                    &[guess],
                    &|_| true,
                    None,
                    &mut reentering,
                );
                single = shorter(&a, &b, single, other);
            }
        }
        let guesses = double_guesses(big, r, q, q.hint, None, &reentering);
        if guesses.is_empty() {
            return single;
        }
        let double = wrap_implicit_double_checked(&surface, r, q, &guesses, &|_, _| true);
        return shorter(&a, &b, single, double);
    }

    // through the hole
    let u0 = a.z / (a.z - b.z);
    let x0 = a + d * u0;
    let rho0 = x0.x.hypot(x0.y);
    let hole = big - r;
    if rho0 < hole && !penetrates {
        return Ok(Wrap::straight(&a, &b, closest));
    }
    // where the path crosses the plane: x₀, or the hole's rim point
    let mut pivot = None;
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
            Ok(w) if w.in_contact && w.enter.x.hypot(w.enter.y) > 0.0 => {
                pivot = Some(w.enter);
                w.enter.y.atan2(w.enter.x)
            }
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
    let mut reentering = Vec::new();
    let single = wrap_implicit_collect(
        &surface,
        r,
        &free,
        &[guess],
        &threads,
        None,
        &mut reentering,
    );
    // the split at the pivot only if no single contact threads the hole
    let pivot = pivot.filter(|_| single.is_err());
    let guesses = double_guesses(big, r, &free, None, pivot, &reentering);
    if guesses.is_empty() {
        return single;
    }
    let threads_double = |_: &Wrap, points: &[Vec3]| {
        let mut path = vec![a];
        path.extend_from_slice(points);
        path.push(b);
        threads_polyline(big, &path)
    };
    let double = wrap_implicit_double_checked(&surface, r, &free, &guesses, &threads_double);
    shorter(&a, &b, single, double)
}

/// The shorter of two answers (an error only if both are).
fn shorter(
    a: &Vec3,
    b: &Vec3,
    single: Result<Wrap, WrapError>,
    double: Result<Wrap, WrapError>,
) -> Result<Wrap, WrapError> {
    match (single, double) {
        (Ok(s), Ok(d)) => {
            let iterations = s.iterations + d.iterations;
            let mut w = if d.length(a, b) < s.length(a, b) {
                d
            } else {
                s
            };
            w.iterations = iterations;
            Ok(w)
        }
        (Ok(mut s), Err(WrapError::NotConverged { iterations, .. })) => {
            s.iterations += iterations;
            Ok(s)
        }
        (Ok(s), Err(_)) => Ok(s),
        (Err(_), Ok(d)) => Ok(d),
        (Err(e), Err(_)) => Err(e),
    }
}

/// Starting splits `[(P₁, Q₁), (P₂, Q₂)]` for a double contact:
/// * where the segment a–b cuts the tube twice (two separate stretches
///   with `d < r`): a contact at the deepest point of each, guessed by
///   [`local_guess`] on the segment's part before and after the outside
///   stretch between them (split at its point farthest from the ring),
///   on both sides of the tube for each contact (or the hint's side);
/// * for every single contact `(P, Q)` whose straight part re-enters the
///   torus (`reentering`): that contact and a new one at the deepest point
///   of the offending straight part, on the side it passes (or the
///   hint's).
fn double_guesses(
    big: Real,
    r: Real,
    q: &WrapQuery,
    hint: Option<Vec3>,
    pivot: Option<Vec3>,
    reentering: &[(Vec3, Vec3)],
) -> Vec<[(Vec3, Vec3); 2]> {
    let ring_distance = |x: &Vec3| ((x.x * x.x + x.y * x.y).sqrt() - big).hypot(x.z);
    let sub = |a: Vec3, b: Vec3| WrapQuery {
        a,
        b,
        hint: None,
        warm: None,
    };
    let azimuth = |x: &Vec3| x.y.atan2(x.x);
    let mut out = Vec::new();
    let (a, b) = (q.a, q.b);
    // contacts [(deepest point, the part of the path it lies on)]
    let mut splits: Vec<[(Vec3, WrapQuery); 2]> = Vec::new();
    // the segment's stretches inside the tube
    let d = b - a;
    let n = ((d.norm() / (0.125 * r)).ceil() as usize).clamp(32, 8192);
    let at = |k: usize| a + d * (k as Real / n as Real);
    let dist: Vec<Real> = (0..=n).map(|k| ring_distance(&at(k))).collect();
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for k in 0..=n {
        if dist[k] < r {
            match runs.last_mut() {
                Some(run) if run.1 + 1 == k => run.1 = k,
                _ => runs.push((k, k)),
            }
        }
    }
    if let [first, .., last] = runs[..] {
        let deepest = |(i, j): (usize, usize)| {
            (i..=j)
                .min_by(|&x, &y| dist[x].total_cmp(&dist[y]))
                .unwrap_or(i)
        };
        let split = (first.1..=last.0)
            .max_by(|&x, &y| dist[x].total_cmp(&dist[y]))
            .unwrap_or(first.1);
        let m = at(split);
        splits.push([
            (at(deepest(first)), sub(a, m)),
            (at(deepest(last)), sub(m, b)),
        ]);
    }
    // the two legs a → pivot → b, if both cut the tube
    if let Some(m) = pivot {
        let deepest = |from: Vec3, to: Vec3| {
            let dd = to - from;
            let samples = ((dd.norm() / (0.25 * r)).ceil() as usize).clamp(16, 4096);
            let (u, d2) = min_along(&|u| ring_distance(&(from + dd * u)).powi(2), samples);
            (d2.sqrt() < r).then_some(from + dd * u)
        };
        if let (Some(c1), Some(c2)) = (deepest(a, m), deepest(m, b)) {
            splits.push([(c1, sub(a, m)), (c2, sub(m, b))]);
        }
    }
    for parts in splits {
        let options = parts.map(|(c, part)| {
            let phi = azimuth(&c);
            let sides = match hint {
                Some(h) => vec![Some(h)],
                None => sides(big, r, phi, &c, &part),
            };
            sides
                .into_iter()
                .filter_map(|h| local_guess(big, r, phi, &part, h))
                .collect::<Vec<_>>()
        });
        for g1 in &options[0] {
            for g2 in &options[1] {
                out.push([*g1, *g2]);
            }
        }
    }
    // single contacts whose straight parts re-enter
    for &(p, e) in reentering {
        for (from, to, before) in [(a, p, true), (e, b, false)] {
            let dd = to - from;
            let samples = ((dd.norm() / (0.25 * r)).ceil() as usize).clamp(16, 4096);
            let (u, d2) = min_along(&|u| ring_distance(&(from + dd * u)).powi(2), samples);
            if d2.sqrt() >= r {
                continue;
            }
            let c = from + dd * u;
            if let Some(g) = local_guess(big, r, azimuth(&c), &sub(from, to), hint) {
                out.push(if before { [g, (p, e)] } else { [(p, e), g] });
            }
        }
    }
    out
}

/// Side hints for both ways around the tube's cross-section at azimuth
/// `phi` for the segment `part` whose deepest point is `c`: a point 2r
/// from the tube's centre towards `c` (off the ring's tangent) and one
/// opposite; for a segment through the centre line, both sides of its
/// direction in the cross-section.
fn sides(big: Real, r: Real, phi: Real, c: &Vec3, part: &WrapQuery) -> Vec<Option<Vec3>> {
    let centre = Vec3::new(phi.cos(), phi.sin(), 0.0) * big;
    let tangent = Vec3::new(-phi.sin(), phi.cos(), 0.0);
    let off = |v: Vec3| v - tangent * tangent.dot(&v);
    let o = off(c - centre);
    let dir = if o.norm() > 1e-6 * r {
        o.normalize()
    } else {
        match tangent.cross(&off(part.b - part.a)).try_normalize(0.0) {
            Some(s) => s,
            None => return vec![None],
        }
    };
    vec![
        Some(centre + dir * (2.0 * r)),
        Some(centre - dir * (2.0 * r)),
    ]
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
    threads_polyline(big, &path)
}

/// Whether the polyline crosses z = 0, and only at ρ < R.
fn threads_polyline(big: Real, path: &[Vec3]) -> bool {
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
