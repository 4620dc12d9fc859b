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
//!   (`q.hint` is not used: the side is the hole's). The solution is
//!   accepted only if the path does thread the hole: it crosses z = 0,
//!   and every crossing has ρ < R. If neither that start nor the double
//!   contacts below give a path, the single
//!   contacts that cross the neck (the inner equator) are found by a scan
//!   of the crossing angle there ([`neck_starts`]): where the hole is
//!   small the saddle at the neck makes the geodesic shot from the enter
//!   point swing round the hole for tiny changes of its direction, so that
//!   Newton from the local-cylinder guess stalls (ARMS 4.3's EDCR torus:
//!   a 0.5 mm hole in a 10.5 mm tube).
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
    min_along, shoot, step_points, wrap_implicit_collect, wrap_implicit_double_checked,
    wrap_implicit_geodesics,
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
    let threads_double = |_: &Wrap, points: &[Vec3]| {
        let mut path = vec![a];
        path.extend_from_slice(points);
        path.push(b);
        threads_polyline(big, &path)
    };
    let found = if guesses.is_empty() {
        single
    } else {
        let double = wrap_implicit_double_checked(&surface, r, &free, &guesses, &threads_double);
        shorter(&a, &b, single, double)
    };
    // nothing threads the hole from these starts: a single contact across
    // the neck, from the scan of its crossing angle (the costlier search)
    match found {
        Ok(w) => Ok(w),
        Err(e) => {
            let starts = neck_starts(&surface, &a, &b);
            if starts.is_empty() {
                return Err(e);
            }
            let mut ignored = Vec::new();
            wrap_implicit_geodesics(&surface, r, &free, &starts, &threads, &mut ignored)
                .map_err(|_| e)
        }
    }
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

/// Where a geodesic from the neck reaches an end's ray: arc length s,
/// the azimuth α of the ray's point at the end's height, the point x(s)
/// and the tangent t(s).
type Hit = (Real, Real, Vec3, Vec3);

/// Most refinements of the neck scan's bracket.
const NECK_REFINE: usize = 40;
/// Samples of the crossing angle ψ on each side of the meridian.
const NECK_SAMPLES: usize = 8;

/// Starting geodesics `(P, t₀, ℓ)` of single contacts through the hole
/// that cross the neck, the inner equator `ρ = R − r, z = 0` (every
/// geodesic that threads the hole crosses it), found by a scan of the
/// crossing angle ψ from the meridian.
///
/// Shot from the enter point, the end of such a geodesic swings round the
/// hole for tiny changes of the start direction where the hole is small
/// (the saddle at the neck spreads neighbouring geodesics apart: Newton's
/// basin shrinks to ~1e-3 rad). Shot from the neck both ways it is far
/// better conditioned, and the torus's symmetry turns the search into one
/// equation in ψ: the geodesic from `N = (R − r, 0, 0)` along
/// `(0, sin ψ, σ cos ψ)` (σ the sign of `b_z − a_z`) meets the ray to `b`
/// where its tangent line reaches b's height at b's distance from the axis,
/// at some azimuth `α_b(ψ)`; the backward half is the mirror image
/// (z → −z) of the forward geodesic for −ψ, meeting a's ray at `α_a(ψ)`;
/// the torus turned by `φ_N` carries both onto a and b when
/// `α_b(ψ) − α_a(ψ) ≡ φ_b − φ_a (mod 2π)`. ψ is scanned over the angles
/// at which the cable presses on the neck (`tan²ψ ≤ (R − r)/r`, κ ≥ 0), the
/// roots bracketed and refined (regula falsi), and each root gives the
/// start: P, its direction and ℓ = s_a + s_b.
fn neck_starts(surface: &TorusSurface, a: &Vec3, b: &Vec3) -> Vec<(Vec3, Vec3, Real)> {
    let (big, r) = (surface.ring_radius, surface.tube_radius);
    let hole = big - r;
    let sigma = if b.z >= a.z { 1.0 } else { -1.0 };
    let psi_max = (hole / r).sqrt().atan();
    let target_a = (a.x.hypot(a.y), -a.z);
    let target_b = (b.x.hypot(b.y), b.z);
    let (phi_a, phi_b) = (a.y.atan2(a.x), b.y.atan2(b.x));
    // the forward geodesic for ψ meets both rays: (s, α) for each target
    let hits = |psi: Real| -> Option<[Hit; 2]> {
        let n = Vec3::new(hole, 0.0, 0.0);
        let t = Vec3::new(0.0, psi.sin(), sigma * psi.cos());
        let fwd = neck_hits(surface, &n, &t, &[target_b])?;
        let mirrored = Vec3::new(0.0, -psi.sin(), sigma * psi.cos());
        let back = neck_hits(surface, &n, &mirrored, &[target_a])?;
        Some([back[0], fwd[0]])
    };
    // F(ψ) = α_b(ψ) − α_a(ψ) − (φ_b − φ_a)
    let f = |h: &[Hit; 2]| h[1].1 - h[0].1 - (phi_b - phi_a);
    let mut samples: Vec<(Real, Real, [Hit; 2])> = Vec::new();
    let mut last: Option<(Real, bool)> = None;
    for k in 0..=2 * NECK_SAMPLES {
        let psi = psi_max * (k as Real / NECK_SAMPLES as Real - 1.0);
        let h = hits(psi);
        // where the crossing stops existing (an end ray already reached at
        // the neck), the edge of the valid angles, found by bisection
        if let Some((prev, valid)) = last {
            if valid != h.is_some() {
                let (mut ok, mut bad) = if valid { (prev, psi) } else { (psi, prev) };
                let mut edge = None;
                for _ in 0..50 {
                    let mid = 0.5 * (ok + bad);
                    match hits(mid) {
                        Some(hm) => {
                            ok = mid;
                            edge = Some((mid, hm));
                        }
                        None => bad = mid,
                    }
                    if (ok - bad).abs() < 1e-12 {
                        break;
                    }
                }
                if let Some((pe, he)) = edge {
                    samples.push((pe, f(&he), he));
                }
            }
        }
        last = Some((psi, h.is_some()));
        if let Some(h) = h {
            samples.push((psi, f(&h), h));
        }
    }
    samples.sort_by(|x, y| x.0.total_cmp(&y.0));
    let wrap_angle = |x: Real| {
        (x + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
    };
    let mut out = Vec::new();
    for w in samples.windows(2) {
        let (p0, f0, _) = w[0];
        let (p1, f1, _) = w[1];
        // the root of F − 2πm nearest this interval: unwrap F1 against F0
        let g0 = wrap_angle(f0);
        let g1 = g0 + wrap_angle(f1 - f0);
        if g0 * g1 > 0.0 || (g1 - g0).abs() > 1.0 {
            continue;
        }
        let shift = f0 - g0;
        let (mut lo, mut glo, mut hi, mut ghi) = (p0, g0, p1, g1);
        let mut best = None;
        let mut side = 0;
        for _ in 0..NECK_REFINE {
            let mid = if (ghi - glo).abs() > 0.0 {
                lo - glo * (hi - lo) / (ghi - glo)
            } else {
                0.5 * (lo + hi)
            };
            let Some(h) = hits(mid) else { break };
            let g = f(&h) - shift;
            let g = wrap_angle(g - glo) + glo;
            best = Some((mid, h));
            if g.abs() < 1e-10 || (hi - lo).abs() < 1e-13 {
                break;
            }
            // Illinois: halve the stale end's value
            if (g < 0.0) == (glo < 0.0) {
                lo = mid;
                glo = g;
                if side == -1 {
                    ghi *= 0.5;
                }
                side = -1;
            } else {
                hi = mid;
                ghi = g;
                if side == 1 {
                    glo *= 0.5;
                }
                side = 1;
            }
        }
        let Some((_, h)) = best else { continue };
        let [(sa, aa, xa, ta), (sb, _, _, _)] = h;
        // the torus turned by φ_N = φ_a − α_a, the backward half mirrored
        let phi_n = phi_a - aa;
        let (sn, cn) = phi_n.sin_cos();
        let turn = |v: &Vec3| Vec3::new(cn * v.x - sn * v.y, sn * v.x + cn * v.y, v.z);
        let mirror = |v: &Vec3| Vec3::new(v.x, v.y, -v.z);
        let p = turn(&mirror(&xa));
        let t = -turn(&mirror(&ta));
        out.push((p, t, sa + sb));
    }
    out
}

/// Where the geodesic from `start` along `tangent` (on the torus) first
/// has a tangent ray (forwards) reaching each target `(ρ, z)`: the height
/// z at the distance ρ from the axis. For each target `(s, α, x(s), t(s))`
/// with α the azimuth of the ray's point at that height. None if a ray
/// is never reached within half a turn round the tube, or already passed
/// at the start.
fn neck_hits(
    surface: &TorusSurface,
    start: &Vec3,
    tangent: &Vec3,
    targets: &[(Real, Real)],
) -> Option<Vec<Hit>> {
    let r = surface.tube_radius;
    // g = (distance of the ray's point at the target height) − ρ
    let g = |x: &Vec3, t: &Vec3, (rho, z): (Real, Real)| -> Option<(Real, Real)> {
        let lambda = (z - x.z) / t.z;
        if !(lambda > 0.0 && lambda.is_finite()) {
            return None;
        }
        let y = x + t * lambda;
        Some((y.x.hypot(y.y) - rho, y.y.atan2(y.x)))
    };
    let step = 0.125 * r;
    let max_len = 1.5 * std::f64::consts::PI * r;
    let mut out = Vec::with_capacity(targets.len());
    for &target in targets {
        let (mut x, mut t, mut s) = (*start, *tangent, 0.0);
        match g(&x, &t, target) {
            Some((v, _)) if v < 0.0 => {}
            _ => return None,
        }
        let mut found = None;
        while s < max_len {
            let geo = shoot(surface, r, &x, &t, step).ok()?;
            let next = g(&geo.end, &geo.end_tangent, target);
            if let Some((v, _)) = next.filter(|n| n.0 >= 0.0) {
                // refine s in [s, s + step] by secant steps on g
                let (mut lo, mut hi) = (0.0, step);
                let (mut glo, mut ghi) = (g(&x, &t, target)?.0, v);
                let mut hit = (s + step, next?.1, geo.end, geo.end_tangent);
                for _ in 0..30 {
                    let mid = if ghi > glo {
                        lo - glo * (hi - lo) / (ghi - glo)
                    } else {
                        0.5 * (lo + hi)
                    };
                    let mid = mid.clamp(lo + 0.01 * (hi - lo), hi - 0.01 * (hi - lo));
                    let gm = shoot(surface, r, &x, &t, mid).ok()?;
                    let Some((v, alpha)) = g(&gm.end, &gm.end_tangent, target) else {
                        lo = mid;
                        continue;
                    };
                    hit = (s + mid, alpha, gm.end, gm.end_tangent);
                    if v.abs() < 1e-12 * r || hi - lo < 1e-12 * r {
                        break;
                    }
                    if v < 0.0 {
                        lo = mid;
                        glo = v;
                    } else {
                        hi = mid;
                        ghi = v;
                    }
                }
                found = Some(hit);
                break;
            }
            x = geo.end;
            t = geo.end_tangent;
            s += step;
        }
        out.push(found?);
    }
    Some(out)
}
