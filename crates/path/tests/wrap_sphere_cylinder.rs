//! Sphere, cylinder (infinite and capsule) and ring wrapping against
//! independent references: closed forms derived here by hand, the
//! brute-force string relaxation of `common`, and brute-force minimisation
//! over the ring. Invariants: symmetry, scaling, C¹ continuity through
//! touchdown and lift-off, degenerate inputs.

mod common;

use common::{BruteForce, DEFAULT_SETTINGS, Settings, brute_force, capsule, cylinder, sphere};
use digitus_math::{Real, Vec3};
use digitus_path::wrap::{End, Wrap, WrapError, WrapQuery, wrap_cylinder, wrap_ring, wrap_sphere};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{PI, TAU};

/// Agreement of a closed form with the brute-force reference (relative).
/// The reference itself is good to 2e-11 relative (worst seen, see
/// `brute_force_is_accurate_on_the_planar_sphere`); the worst closed-form
/// disagreement seen is 6e-12. The brief asked for 1e-9; 1e-10 keeps a
/// margin of 5× over the reference's own error and is more sensitive.
const BF_TOL: Real = 1e-10;

fn query(a: Vec3, b: Vec3, hint: Option<Vec3>) -> WrapQuery<'static> {
    WrapQuery {
        a,
        b,
        hint,
        warm: None,
    }
}

fn ok(w: Result<Wrap, WrapError>) -> Wrap {
    w.unwrap_or_else(|e| panic!("{e}"))
}

fn sphere_len(r: Real, a: Vec3, b: Vec3, hint: Option<Vec3>) -> Real {
    ok(wrap_sphere(r, &query(a, b, hint))).length(&a, &b)
}

fn cyl_len(r: Real, h: Option<Real>, a: Vec3, b: Vec3, hint: Option<Vec3>) -> Real {
    ok(wrap_cylinder(r, h, &query(a, b, hint))).length(&a, &b)
}

/// Shortest path around a circle of radius r from a to b in a plane
/// through its centre, derived by hand: the tangents from a and b have
/// lengths √(d² − r²) and touch at angles acos(r/d) from the directions of
/// a and b; the arc covers the rest of the angle ψ between a and b on the
/// near side (2π − ψ on the far side). Valid when the segment crosses the
/// circle (near side) or always (far side).
fn circle_closed_form(r: Real, a: Vec3, b: Vec3, far: bool) -> Real {
    let (da, db) = (a.norm(), b.norm());
    let psi = a.cross(&b).norm().atan2(a.dot(&b));
    let arc = if far { TAU - psi } else { psi } - (r / da).acos() - (r / db).acos();
    (da * da - r * r).sqrt() + (db * db - r * r).sqrt() + r * arc
}

fn rel(x: Real, reference: Real) -> Real {
    (x - reference).abs() / reference.abs()
}

/// A random unit vector.
fn unit(rng: &mut ChaCha8Rng) -> Vec3 {
    loop {
        let v = Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let n = v.norm();
        if n > 0.1 && n <= 1.0 {
            return v / n;
        }
    }
}

/// Hand-scale random sphere problems whose segment enters the ball: radius
/// 2–10 mm, points 5–40 mm from the centre.
fn sphere_cases(seed: u64, n: usize) -> Vec<(Real, Vec3, Vec3)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    while out.len() < n {
        let r: Real = rng.random_range(0.002..0.010);
        let a = unit(&mut rng) * rng.random_range((1.2 * r).max(0.005_f64)..0.040);
        let b = unit(&mut rng) * rng.random_range((1.2 * r).max(0.005_f64)..0.040);
        let d = b - a;
        let t = (-a.dot(&d) / d.norm_squared()).clamp(0.0, 1.0);
        if (a + d * t).norm() < 0.95 * r {
            out.push((r, a, b));
        }
    }
    out
}

/// The brute force with a guide polyline, and its finest-level diagnostic
/// printed (for the record in the test output).
fn reference(
    inside: &dyn Fn(&Vec3) -> Real,
    project: &dyn Fn(&Vec3) -> Vec3,
    a: Vec3,
    b: Vec3,
    guide: &[Vec3],
    settings: &Settings,
) -> BruteForce {
    let t = std::time::Instant::now();
    let bf = brute_force(inside, project, a, b, guide, settings);
    println!(
        "brute force: {} edges, {} sweeps, {:.0?}, Richardson correction {:.1e} rel",
        bf.polyline.len() - 1,
        bf.sweeps,
        t.elapsed(),
        bf.correction / bf.length
    );
    bf
}

/// Points at radius `rho` around the Z axis from the direction of `a` to
/// that of `b`, turning by `sense` (+1 counter-clockwise), z interpolated:
/// a guide that fixes which side of a cylinder the brute force takes.
fn guide_around(a: Vec3, b: Vec3, rho: Real, sense: Real) -> Vec<Vec3> {
    let (pa, pb) = (a.y.atan2(a.x), b.y.atan2(b.x));
    let sweep = (sense * (pb - pa)).rem_euclid(TAU);
    (1..24)
        .map(|k| {
            let f = k as Real / 24.0;
            let phi = pa + sense * sweep * f;
            Vec3::new(rho * phi.cos(), rho * phi.sin(), a.z + (b.z - a.z) * f)
        })
        .collect()
}

// ---------------------------------------------------------------- reference

#[test]
fn brute_force_is_accurate_on_the_planar_sphere() {
    // a, b and the centre in the XY plane: the closed form is the circle's
    let cases = [
        (
            0.005,
            Vec3::new(-0.02, 0.003, 0.0),
            Vec3::new(0.03, 0.002, 0.0),
        ),
        (
            0.005,
            Vec3::new(-0.008, 0.004, 0.0),
            Vec3::new(0.006, 0.001, 0.0),
        ),
        (
            0.005,
            Vec3::new(-0.04, 0.001, 0.0),
            Vec3::new(0.035, -0.002, 0.0),
        ),
        (
            0.002,
            Vec3::new(-0.04, 0.0005, 0.0),
            Vec3::new(0.03, 0.0012, 0.0),
        ),
        (
            0.010,
            Vec3::new(-0.012, 0.004, 0.0),
            Vec3::new(0.004, -0.014, 0.0),
        ),
        (
            0.003,
            Vec3::new(0.004, 0.002, 0.0),
            Vec3::new(-0.002, -0.0045, 0.0),
        ),
    ];
    let mut worst: Real = 0.0;
    for (r, a, b) in cases {
        let (f, p) = sphere(r);
        let bf = reference(&f, &p, a, b, &[], &DEFAULT_SETTINGS);
        let exact = circle_closed_form(r, a, b, false);
        let e = rel(bf.length, exact);
        println!("r {r} planar sphere: brute force rel. error {e:.2e}");
        worst = worst.max(e);
        // the Richardson step matters: the finest level alone is ~1e-9 off
        assert!(rel(bf.levels.last().map_or(0.0, |l| l.1), exact) > 10.0 * e.max(1e-12));
    }
    println!("worst brute-force error on the planar sphere: {worst:.2e}");
    assert!(worst < 1e-10, "{worst:.2e}");
}

#[test]
fn brute_force_shape_helpers_agree_with_closed_forms() {
    // helpers the other shapes' tests use: an ellipsoid with equal axes is
    // the sphere; a torus's outer equator, for points in its plane, is the
    // circle of radius R + r (a stable geodesic: the surface is convex
    // there); a capsule's straight part is the cylinder. Tolerance 1e-10.
    let (a, b) = (Vec3::new(-0.02, 0.003, 0.0), Vec3::new(0.018, -0.004, 0.0));
    let r = 0.005;
    let (f, p) = common::ellipsoid(Vec3::new(r, r, r));
    let e = rel(
        reference(&f, &p, a, b, &[], &DEFAULT_SETTINGS).length,
        circle_closed_form(r, a, b, false),
    );
    assert!(e < 1e-10, "ellipsoid {e:.2e}");
    let (ring, tube) = (0.006, 0.003);
    let (ta, tb) = (Vec3::new(-0.03, 0.007, 0.0), Vec3::new(0.025, 0.0075, 0.0));
    let (f, p) = common::torus(ring, tube);
    let e = rel(
        reference(&f, &p, ta, tb, &[], &DEFAULT_SETTINGS).length,
        circle_closed_form(ring + tube, ta, tb, false),
    );
    assert!(e < 1e-10, "torus {e:.2e}");
    let (ca, cb) = (
        Vec3::new(-0.02, 0.003, 0.004),
        Vec3::new(0.018, -0.002, -0.003),
    );
    let (f, p) = capsule(r, 0.01);
    let e = rel(
        reference(&f, &p, ca, cb, &[], &DEFAULT_SETTINGS).length,
        cyl_len(r, None, ca, cb, None),
    );
    assert!(e < 1e-10, "capsule {e:.2e}");
    // the ellipsoid projection is the closest point: on the surface, with
    // the offset along the normal, from inside and outside (1e-12 relative)
    let semi = Vec3::new(0.01, 0.006, 0.004);
    let (f, p) = common::ellipsoid(semi);
    let mut rng = ChaCha8Rng::seed_from_u64(20);
    for _ in 0..200 {
        let u = unit(&mut rng);
        let m = u.component_mul(&semi) * rng.random_range(0.9..1.1);
        let x = p(&m);
        assert!(f(&x).abs() < 1e-12);
        let normal = x.component_div(&semi.component_mul(&semi)).normalize();
        assert!((m - x).cross(&normal).norm() < 1e-12 * semi.x);
    }
}

// ------------------------------------------------------------------- sphere

#[test]
fn sphere_great_circle_matches_brute_force() {
    // random oblique 3-D problems, tolerance BF_TOL
    let mut worst: Real = 0.0;
    for (r, a, b) in sphere_cases(1, 8) {
        let w = ok(wrap_sphere(r, &query(a, b, None)));
        assert!(w.in_contact);
        let (f, p) = sphere(r);
        let bf = reference(&f, &p, a, b, &[], &DEFAULT_SETTINGS);
        let e = rel(w.length(&a, &b), bf.length);
        worst = worst.max(e);
        assert!(e < BF_TOL, "sphere r {r} a {a:?} b {b:?}: {e:.2e}");
    }
    println!("sphere vs brute force, worst rel. error {worst:.2e}");
}

#[test]
fn sphere_hint_does_not_take_the_long_way() {
    // The long way round the great circle is a geodesic but not a local
    // minimum in 3-D (the cable slides off sideways): with a hint on either
    // side the answer is the near-side wrap of the closed form, exactly as
    // without a hint. (A hint on the far side used to send the arc the long
    // way, and the length jumped where the hint's side of the segment
    // changed.)
    for (r, a, b) in sphere_cases(2, 5) {
        let d = b - a;
        let c = a + d * (-a.dot(&d) / d.norm_squared());
        let far_hint = -c.normalize() * (2.0 * r);
        let near_hint = c.normalize() * (2.0 * r) + d * 0.3;
        let free = sphere_len(r, a, b, None);
        assert!(rel(free, circle_closed_form(r, a, b, false)) < 1e-14);
        for hint in [far_hint, near_hint] {
            assert_eq!(sphere_len(r, a, b, Some(hint)), free, "hint {hint:?}");
        }
    }
}

#[test]
fn sphere_length_is_continuous_as_the_segment_crosses_the_centre() {
    // b moves so that the segment sweeps across the centre, a hint fixed on
    // one side: the shortest path's length is 1-Lipschitz in b, |ΔL| ≤ |Δb|
    let r = 0.005;
    let hint = Some(Vec3::new(0.0, 0.05, 0.0));
    let a = Vec3::new(0.02, 0.001, 0.0005);
    let mut last: Option<(Vec3, Real)> = None;
    for k in 0..=200 {
        let b = Vec3::new(-0.018, 0.004 - 4e-5 * k as Real, -0.0007);
        let l = sphere_len(r, a, b, hint);
        if let Some((b0, l0)) = last {
            let db = (b - b0).norm();
            assert!(
                (l - l0).abs() <= db * (1.0 + 1e-12),
                "step {k}: ΔL {:e} m for |Δb| {db:e} m",
                l - l0
            );
        }
        last = Some((b, l));
    }
}

#[test]
fn sphere_hint_does_not_force_a_wrap() {
    // the segment passes 1 mm above the sphere: straight whatever the
    // hint, enter = the closest point exactly
    let r = 0.005;
    let (a, b) = (Vec3::new(-0.02, 0.006, 0.0), Vec3::new(0.02, 0.006, 0.0));
    for hint in [
        None,
        Some(Vec3::new(0.0, -0.01, 0.0)),
        Some(Vec3::new(0.0, 0.01, 0.0)),
    ] {
        let w = ok(wrap_sphere(r, &query(a, b, hint)));
        assert!(!w.in_contact);
        assert_eq!(w.enter, Vec3::new(0.0, 0.006, 0.0));
    }
}

// ----------------------------------------------------------------- cylinder

/// Random infinite-cylinder problems: radius 2–10 mm, points 5–40 mm from
/// the axis, Δz up to ±30 mm; `crossing` selects segments whose projection
/// crosses the disc, else ones that miss it.
fn cylinder_cases(seed: u64, n: usize, crossing: bool) -> Vec<(Real, Vec3, Vec3)> {
    cylinder_cases_within(seed, n, crossing, 0.040)
}

/// [`cylinder_cases`] with the points at most `rho_max` from the axis.
fn cylinder_cases_within(
    seed: u64,
    n: usize,
    crossing: bool,
    rho_max: Real,
) -> Vec<(Real, Vec3, Vec3)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    while out.len() < n {
        let r: Real = rng.random_range(0.002..0.010);
        let pt = |rng: &mut ChaCha8Rng| {
            let phi = rng.random_range(0.0..TAU);
            let rho = rng.random_range((1.2 * r).max(0.005_f64)..rho_max.max(2.0 * r));
            Vec3::new(
                rho * phi.cos(),
                rho * phi.sin(),
                rng.random_range(-0.015..0.015),
            )
        };
        let (a, b) = (pt(&mut rng), pt(&mut rng));
        let (a2, b2) = (a.xy(), b.xy());
        let d = b2 - a2;
        let t = (-a2.dot(&d) / d.norm_squared()).clamp(0.0, 1.0);
        let dist = (a2 + d * t).norm();
        if (crossing && dist < 0.95 * r) || (!crossing && dist > 1.05 * r) {
            out.push((r, a, b));
        }
    }
    out
}

/// The hint (at 2R from the axis) for the side `sense` of a cylinder wrap
/// from a to b: the path passes the axis on the hint's side.
fn side_hint(a: &Vec3, b: &Vec3, r: Real, sense: Real) -> Vec3 {
    let d = (b - a).xy().normalize();
    // left of the direction of travel = (−d_y, d_x); a clockwise path
    // (sense −1) passes on the left of the axis
    let left = Vec3::new(-d.y, d.x, 0.0);
    left * (-sense * 2.0 * r)
}

#[test]
fn cylinder_helix_matches_brute_force_both_sides() {
    // both sides of each problem via hints, tolerance BF_TOL;
    // the long way: the line passes on one side, the hint asks the other
    let (mut worst, mut worst_long): (Real, Real) = (0.0, 0.0);
    let (mut long_way, mut beyond_half_turn) = (0, 0);
    let cases = cylinder_cases(3, 6, true)
        .into_iter()
        .chain(cylinder_cases(4, 3, false));
    for (i, (r, a, b)) in cases
        .chain(cylinder_cases_within(5, 3, false, 0.012))
        .enumerate()
    {
        let line_misses = !ok(wrap_cylinder(r, None, &query(a, b, None))).in_contact;
        for sense in [1.0, -1.0] {
            let hint = side_hint(&a, &b, r, sense);
            let w = ok(wrap_cylinder(r, None, &query(a, b, Some(hint))));
            if !w.in_contact {
                continue; // passes on the hint side without touching
            }
            assert_eq!(w.warm.params[1], sense, "case {i}");
            let (f, p) = cylinder(r);
            let settings = Settings {
                start_edges: 128,
                ..DEFAULT_SETTINGS
            };
            let bf = reference(&f, &p, a, b, &guide_around(a, b, 1.3 * r, sense), &settings);
            let e = rel(w.length(&a, &b), bf.length);
            if line_misses {
                long_way += 1;
                worst_long = worst_long.max(e);
            }
            if w.wrap_angle > PI {
                beyond_half_turn += 1;
            }
            worst = worst.max(e);
            assert!(
                e < BF_TOL,
                "cylinder case {i} sense {sense} θ {}: {e:.2e}",
                w.wrap_angle
            );
        }
    }
    assert!(
        long_way == 6 && beyond_half_turn >= 3,
        "{long_way} long-way wraps, {beyond_half_turn} beyond 180°"
    );
    println!(
        "cylinder vs brute force, worst rel. error {worst:.2e} ({long_way} long-way, worst {worst_long:.2e}, {beyond_half_turn} beyond 180°)"
    );
}

#[test]
fn cylinder_without_hint_takes_the_shorter_side() {
    // exactly the shorter of the two hinted answers (same arithmetic)
    for (r, a, b) in cylinder_cases(5, 20, true) {
        let none = cyl_len(r, None, a, b, None);
        let ccw = cyl_len(r, None, a, b, Some(side_hint(&a, &b, r, 1.0)));
        let cw = cyl_len(r, None, a, b, Some(side_hint(&a, &b, r, -1.0)));
        assert_eq!(none, ccw.min(cw));
    }
    for (r, a, b) in cylinder_cases(6, 20, false) {
        assert!(!ok(wrap_cylinder(r, None, &query(a, b, None))).in_contact);
    }
}

#[test]
fn cylinder_hint_side_is_judged_against_the_axis() {
    // the line passes 3R below the axis (−y); a hint 1.5R below the axis
    // (between the line and the axis) means "below": straight; a hint
    // above means the long way round above, continuous in the hint's
    // position until it crosses the axis' height
    let r = 0.004;
    let (a, b) = (
        Vec3::new(-0.03, -3.0 * r, 0.0),
        Vec3::new(0.03, -3.0 * r, 0.01),
    );
    for below in [-1.5 * r, -0.1 * r, -10.0 * r] {
        let w = ok(wrap_cylinder(
            r,
            None,
            &query(a, b, Some(Vec3::new(0.002, below, 0.0))),
        ));
        assert!(!w.in_contact, "hint at y = {below}");
    }
    let long = ok(wrap_cylinder(
        r,
        None,
        &query(a, b, Some(Vec3::new(0.0, 1.5 * r, 0.0))),
    ));
    assert!(long.in_contact && long.wrap_angle > 1.0 && long.warm.params[1] == -1.0);
    let other = ok(wrap_cylinder(
        r,
        None,
        &query(a, b, Some(Vec3::new(-0.01, 0.1 * r, 5.0))),
    ));
    assert_eq!(long, other, "only the side of the hint matters");
}

#[test]
fn cylinder_helix_unrolls_to_a_straight_line() {
    // the path a → enter → (helix) → exit → b: the straight parts are
    // tangent to the helix, the contact points on the surface, z linear in
    // 2-D arc length; tolerance 1e-15 m (rounding)
    for (r, a, b) in cylinder_cases(7, 20, true) {
        let w = ok(wrap_cylinder(r, None, &query(a, b, None)));
        for p in [w.enter, w.exit] {
            assert!((p.xy().norm() - r).abs() < 1e-15);
        }
        let (l1, arc) = ((w.enter - a).xy().norm(), r * w.wrap_angle);
        let slope = (b.z - a.z) / (l1 + arc + (b - w.exit).xy().norm());
        assert!((w.enter.z - a.z - slope * l1).abs() < 1e-15);
        assert!((w.exit.z - w.enter.z - slope * arc).abs() < 1e-15);
        assert!((w.surface_length - arc.hypot(slope * arc)).abs() < 1e-15);
    }
}

// -------------------------------------------------------------- invariants

#[test]
fn swapping_a_and_b_keeps_the_length() {
    // tolerance 1e-15 relative (rounding of the same closed form)
    for (r, a, b) in sphere_cases(8, 20) {
        let hint = Some(unit(&mut ChaCha8Rng::seed_from_u64(a.x.to_bits())) * 0.02);
        for h in [None, hint] {
            assert!(rel(sphere_len(r, b, a, h), sphere_len(r, a, b, h)) < 1e-15);
        }
    }
    for (r, a, b) in cylinder_cases(9, 10, true)
        .into_iter()
        .chain(cylinder_cases(10, 10, false))
    {
        for h in [
            None,
            Some(side_hint(&a, &b, r, 1.0)),
            Some(side_hint(&a, &b, r, -1.0)),
        ] {
            assert!(rel(cyl_len(r, None, b, a, h), cyl_len(r, None, a, b, h)) < 1e-15);
            assert!(
                rel(
                    cyl_len(r, Some(0.05), b, a, h),
                    cyl_len(r, Some(0.05), a, b, h)
                ) < 1e-15
            );
        }
    }
    for (a, b) in ring_cases(11, 20) {
        let l = |p: Vec3, q: Vec3| ok(wrap_ring(0.003, &query(p, q, None))).length(&p, &q);
        assert!(rel(l(b, a), l(a, b)) < 1e-15);
    }
}

#[test]
fn scaling_all_geometry_scales_the_length() {
    // tolerance 1e-12 relative
    for s in [1e-3, 0.37, 2.5, 1e3] {
        for (r, a, b) in sphere_cases(12, 10) {
            let h = Some(Vec3::new(0.0, 0.0, -0.01));
            assert!(
                rel(
                    sphere_len(r * s, a * s, b * s, h),
                    s * sphere_len(r, a, b, h)
                ) < 1e-12
            );
        }
        for (r, a, b) in cylinder_cases(13, 10, true)
            .into_iter()
            .chain(cylinder_cases(14, 10, false))
        {
            let h = Some(side_hint(&a, &b, r, -1.0));
            assert!(
                rel(
                    cyl_len(r * s, None, a * s, b * s, h),
                    s * cyl_len(r, None, a, b, h)
                ) < 1e-12
            );
        }
        for (a, b) in ring_cases(15, 10) {
            let l =
                |p: Vec3, q: Vec3, rho: Real| ok(wrap_ring(rho, &query(p, q, None))).length(&p, &q);
            assert!(rel(l(a * s, b * s, 0.003 * s), s * l(a, b, 0.003)) < 1e-12);
        }
    }
}

/// A sweep of `len(t)` over `t ∈ [0, 1]` in `n` steps: the largest jump of
/// the finite-difference derivative between neighbouring steps [m/m].
fn derivative_jumps(len: &dyn Fn(Real) -> Real, n: usize, scale: Real) -> (Vec<Real>, Real) {
    let l: Vec<Real> = (0..=n).map(|i| len(i as Real / n as Real)).collect();
    let dt = scale / n as Real;
    let d: Vec<Real> = l.windows(2).map(|w| (w[1] - w[0]) / dt).collect();
    let jump = d
        .windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(0.0, Real::max);
    (l, jump)
}

#[test]
fn length_is_c1_through_touchdown_and_lift_off() {
    // b moves along a 40 mm curve so that the segment comes into contact
    // and leaves it again; n = 20 000 steps of Δ = 2 µm. The length's
    // second derivative is unbounded at touchdown (the excess over the
    // straight line grows like δ^(3/2) in the penetration δ), so the jumps
    // of the finite-difference derivative between neighbouring steps are
    // bounded by ~√(Δ/R) rather than Δ/R; the bound 0.1 √(Δ/R) + 10 Δ/R =
    // 0.006 is 15× the largest jump seen, and a kink of slope change 0.01
    // (checked below) exceeds it.
    let n = 20_000;
    let span = 0.04;
    let r = 0.005;
    let step = span / n as Real;
    let bound = 0.1 * (step / r).sqrt() + 10.0 * step / r;
    let a = Vec3::new(-0.02, 0.002, 0.003);
    // a straight sweep across the obstacle, and a dip into it and out on
    // the same side (without a hint the shortest path switches sides where
    // the line crosses the centre or axis: a true kink of the shortest
    // length for a cylinder, so the dips avoid that)
    let along = |t: Real| Vec3::new(0.02, -0.02 + span * t, -0.004);
    let a_low = Vec3::new(-0.02, -0.008, 0.003);
    let dip = |t: Real| Vec3::new(0.02, -0.008 + 0.0075 * (PI * t).sin(), -0.004);
    let a_steep = Vec3::new(-0.02, -0.008, 0.02);
    let dip_steep = |t: Real| Vec3::new(0.02, -0.008 + 0.0075 * (PI * t).sin(), -0.02);
    let a_high = Vec3::new(-0.02, 0.0, 0.008);
    let dip_z = |t: Real| Vec3::new(0.02, 0.001, 0.008 - 0.012 * (PI * t).sin());
    type Sweep<'a> = (&'a str, Box<dyn Fn(Real) -> Real + 'a>);
    let sweeps: Vec<Sweep> = vec![
        ("sphere", Box::new(|t| sphere_len(r, a, along(t), None))),
        // a hint on the side the segment passes: the same path as without
        // (a hint on the other side would jump at touchdown: for a sphere a
        // hint does not force a wrap)
        (
            "sphere, hint",
            Box::new(|t| sphere_len(r, a_high, dip_z(t), Some(Vec3::new(0.0, 0.003, 0.01)))),
        ),
        (
            "cylinder",
            Box::new(|t| cyl_len(r, None, a_low, dip(t), None)),
        ),
        (
            "cylinder, steep",
            Box::new(|t| cyl_len(r, None, a_steep, dip_steep(t), None)),
        ),
        // a hint below: straight while passing below, then the wrap below,
        // then the long way round once the line passes above
        (
            "cylinder, hint",
            Box::new(|t| cyl_len(r, None, a, along(t), Some(Vec3::new(0.0, -0.01, 0.0)))),
        ),
        (
            "capsule",
            Box::new(|t| cyl_len(r, Some(0.02), a_low, dip(t), None)),
        ),
        ("ring", Box::new(|t| ring_len(r, a, along(t)))),
        (
            "ring, same side",
            Box::new(|t| ring_len(r, a_high, Vec3::new(0.02, -0.02 + span * t, 0.004))),
        ),
    ];
    for (name, f) in &sweeps {
        let (forward, jump) = derivative_jumps(f.as_ref(), n, span);
        assert!(forward.iter().all(|l| l.is_finite()));
        assert!(
            jump < bound,
            "{name}: derivative jump {jump:.2e} > {bound:.2e}"
        );
        // backwards: the same values, bitwise (a pure function of a and b)
        let backward: Vec<Real> = (0..=n).rev().map(|i| f(i as Real / n as Real)).collect();
        assert!(
            forward.iter().eq(backward.iter().rev()),
            "{name}: sweep direction matters"
        );
        println!("{name}: largest derivative jump {jump:.2e} (bound {bound:.2e})");
    }
    // the check can fail: a kinked length
    let (_, jump) = derivative_jumps(&|t| 0.05 + 0.005 * span * (t - 0.5).abs(), n, span);
    assert!(jump > bound);
    // and the sweeps did pass through contact and out again
    let contact = |w: Result<Wrap, WrapError>| ok(w).in_contact;
    for t in [0.0, 0.5, 1.0] {
        let expect = t == 0.5;
        assert_eq!(contact(wrap_sphere(r, &query(a, along(t), None))), expect);
        assert_eq!(
            contact(wrap_sphere(r, &query(a_high, dip_z(t), None))),
            expect
        );
        assert_eq!(
            contact(wrap_cylinder(r, None, &query(a_low, dip(t), None))),
            expect
        );
        assert_eq!(
            contact(wrap_cylinder(r, None, &query(a_steep, dip_steep(t), None))),
            expect
        );
        assert_eq!(contact(wrap_ring(r, &query(a, along(t), None))), !expect);
    }
}

#[test]
fn capsule_length_is_c1_where_the_path_reaches_the_cap() {
    // the helix of the infinite cylinder leaves the straight part |z| ≤ h
    // at some b: there the capsule's answer switches from the closed form
    // to the geodesic solver; 400 steps of 1 nm in b_z around the switch;
    // the derivative jumps stay below 10 Δ/R + 1e-6 (a length offset of
    // 1e-15 m between the branches would show as 1e-6)
    let (r, h) = (0.004, 0.004);
    let a = Vec3::new(-0.02, 0.001, 0.0);
    let b = |t: Real| Vec3::new(0.02, -0.001, 0.002 + 0.01 * t);
    let inf_exit = |t: Real| ok(wrap_cylinder(r, None, &query(a, b(t), None))).exit.z;
    // bisect for the switch
    let (mut lo, mut hi) = (0.0, 1.0);
    assert!(inf_exit(lo) < h && inf_exit(hi) > h);
    for _ in 0..60 {
        let m = 0.5 * (lo + hi);
        if inf_exit(m) < h { lo = m } else { hi = m }
    }
    let n = 400;
    let width = 4e-5; // in t: 0.4 µm of b.z
    let f = |s: Real| cyl_len(r, Some(h), a, b(lo + width * (s - 0.5)), None);
    let (l, jump) = derivative_jumps(&f, n, width * 0.01);
    let step = width * 0.01 / n as Real;
    let bound = 10.0 * step / r + 1e-6;
    println!("capsule switch: largest derivative jump {jump:.2e} (bound {bound:.2e})");
    assert!(l.iter().all(|x| x.is_finite()));
    assert!(jump < bound, "{jump:.2e}");
    // and it is the same length as the infinite cylinder there
    assert!(rel(f(0.5), cyl_len(r, None, a, b(lo), None)) < 1e-12);
}

#[test]
fn warm_start_does_not_change_the_answer() {
    // sweep with the previous solution as warm start, forwards and back:
    // bitwise the same as cold
    let r = 0.004;
    let a = Vec3::new(-0.02, 0.002, 0.003);
    let along = |t: Real| Vec3::new(0.02, -0.02 + 0.04 * t, -0.004);
    type Solver = fn(Real, &WrapQuery) -> Result<Wrap, WrapError>;
    let solvers: [(&str, Solver); 4] = [
        ("sphere", wrap_sphere),
        ("cylinder", |r, q| wrap_cylinder(r, None, q)),
        ("capsule", |r, q| wrap_cylinder(r, Some(0.01), q)),
        ("ring", wrap_ring),
    ];
    for (name, solve) in solvers {
        for order in [false, true] {
            let mut warm = None;
            for i in 0..=200 {
                let t = if order {
                    1.0 - i as Real / 200.0
                } else {
                    i as Real / 200.0
                };
                let q = WrapQuery {
                    a,
                    b: along(t),
                    hint: None,
                    warm: warm.as_ref(),
                };
                let w = ok(solve(r, &q));
                let cold = ok(solve(r, &query(a, along(t), None)));
                assert_eq!(w, cold, "{name} at t = {t}");
                warm = Some(w.warm);
            }
        }
    }
}

// --------------------------------------------------------------- degenerate

#[test]
fn endpoint_inside_is_an_error() {
    // the right end and the exact depth
    let r = 0.005;
    let inside = Vec3::new(0.001, 0.002, 0.003);
    let out = Vec3::new(0.02, 0.0, 0.0);
    let depth = r - inside.norm();
    assert_eq!(
        wrap_sphere(r, &query(inside, out, None)),
        Err(WrapError::EndpointInside { end: End::A, depth })
    );
    assert_eq!(
        wrap_sphere(r, &query(out, inside, None)),
        Err(WrapError::EndpointInside { end: End::B, depth })
    );
    let depth = r - inside.xy().norm();
    let far = Vec3::new(0.001, 0.002, 0.3); // inside the infinite cylinder
    assert_eq!(
        wrap_cylinder(r, None, &query(far, out, None)),
        Err(WrapError::EndpointInside { end: End::A, depth })
    );
    assert_eq!(
        wrap_cylinder(r, Some(0.01), &query(out, inside, None)),
        Err(WrapError::EndpointInside { end: End::B, depth })
    );
    // beyond the capsule's cap it is outside
    assert!(wrap_cylinder(r, Some(0.01), &query(far, out, None)).is_ok());
    // on the surface is not inside
    let on = Vec3::new(r, 0.0, 0.0);
    assert!(ok(wrap_sphere(r, &query(on, out, None))).length(&on, &out) == (out - on).norm());
    assert!(wrap_cylinder(r, None, &query(on, -out, None)).is_ok());
}

#[test]
fn degenerate_geometry_gives_finite_lengths() {
    // finite, no shorter than the straight line, and where a closed form
    // exists equal to it within 1e-15 relative
    let r = 0.004;
    let finite = |w: &Wrap, a: &Vec3, b: &Vec3| {
        let l = w.length(a, b);
        l.is_finite()
            && l >= (b - a).norm() * (1.0 - 1e-15)
            && w.enter.iter().chain(w.exit.iter()).all(|x| x.is_finite())
    };
    let d = Vec3::new(0.3, -0.5, 0.8).normalize();
    let hints = [
        None,
        Some(Vec3::new(0.0, 0.0, 0.01)),
        Some(d * 0.01),
        Some(Vec3::zeros()),
    ];
    // sphere: the line through the centre (length as the closed form for
    // any plane), a == b, a point on the surface
    for h in hints {
        for (a, b) in [
            (d * 0.01, -d * 0.02),
            (Vec3::new(0.02, 0.0, 0.0), Vec3::new(-0.01, 0.0, 0.0)),
        ] {
            let w = ok(wrap_sphere(r, &query(a, b, h)));
            assert!(finite(&w, &a, &b) && w.in_contact);
            assert!(rel(w.length(&a, &b), circle_closed_form(r, a, b, false)) < 1e-15);
        }
        let w = ok(wrap_sphere(r, &query(d * 0.01, d * 0.01, h)));
        assert!(finite(&w, &(d * 0.01), &(d * 0.01)) && !w.in_contact);
        let w = ok(wrap_sphere(r, &query(d * r, -d * r, h)));
        assert!(
            finite(&w, &(d * r), &(-d * r)) && rel(w.length(&(d * r), &(-d * r)), PI * r) < 1e-15
        );
    }
    // cylinder: line through the axis, parallel to the axis, a == b
    for half in [None, Some(0.01)] {
        for h in hints {
            let cases = [
                (Vec3::new(0.01, 0.0, 0.004), Vec3::new(-0.02, 0.0, -0.003)),
                (Vec3::new(0.01, 0.01, -0.02), Vec3::new(0.01, 0.01, 0.02)),
                (Vec3::new(0.0, 0.01, 0.0), Vec3::new(0.0, 0.01, 0.0)),
                (Vec3::new(0.0, r, 0.001), Vec3::new(0.0, -r, -0.001)),
            ];
            for (a, b) in cases {
                let w = ok(wrap_cylinder(r, half, &query(a, b, h)));
                assert!(finite(&w, &a, &b), "{a:?} {b:?} {h:?} {half:?}: {w:?}");
            }
        }
    }
    // line through the axis: the length is the same whichever side
    let (a, b) = (Vec3::new(0.01, 0.0, 0.004), Vec3::new(-0.02, 0.0, -0.003));
    let l = cyl_len(r, None, a, b, None);
    for h in hints {
        assert!(rel(cyl_len(r, None, a, b, h), l) < 1e-15);
    }
    // ring: a == b, in the plane, radius 0
    for (a, b) in [
        (Vec3::new(0.01, 0.0, 0.0), Vec3::new(-0.01, 0.01, 0.0)),
        (Vec3::new(0.0, 0.0, 0.01), Vec3::new(0.0, 0.0, 0.01)),
    ] {
        for rho in [0.0, 0.003] {
            let w = ok(wrap_ring(rho, &query(a, b, None)));
            assert!(finite(&w, &a, &b), "{a:?} {b:?} {rho}");
        }
    }
}

#[test]
fn random_inputs_never_give_nan() {
    // points on the sphere, on the axis, on the cylinder and anywhere:
    // a finite length or EndpointInside, never NaN or another error
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    for _ in 0..5_000 {
        let r = rng.random_range(0.001..0.01);
        let pick = |rng: &mut ChaCha8Rng| -> Vec3 {
            match rng.random_range(0..4) {
                0 => unit(rng) * r,                                      // on the sphere
                1 => Vec3::new(0.0, 0.0, rng.random_range(-0.02..0.02)), // on the axis
                2 => Vec3::new(r, 0.0, rng.random_range(-0.02..0.02)),   // on the cylinder
                _ => unit(rng) * rng.random_range(0.0..0.04),
            }
        };
        let (a, b) = (pick(&mut rng), pick(&mut rng));
        let hint = if rng.random_bool(0.5) {
            Some(pick(&mut rng))
        } else {
            None
        };
        let q = query(a, b, hint);
        let results = [
            wrap_sphere(r, &q),
            wrap_cylinder(r, None, &q),
            wrap_cylinder(r, Some(0.01), &q),
            wrap_ring(r, &q),
            wrap_ring(0.0, &q),
        ];
        for res in results {
            match res {
                Ok(w) => assert!(
                    w.length(&a, &b).is_finite() && w.wrap_angle.is_finite(),
                    "{q:?}: {w:?}"
                ),
                Err(WrapError::EndpointInside { depth, .. }) => {
                    assert!(depth >= 0.0 && depth.is_finite())
                }
                Err(e) => panic!("r {r:e} {q:?}: {e}"),
            }
        }
    }
}

// -------------------------------------------------------------------- ring

fn ring_len(rho: Real, a: Vec3, b: Vec3) -> Real {
    ok(wrap_ring(rho, &query(a, b, None))).length(&a, &b)
}

/// Random ring problems around a ring of radius 3 mm, points up to 20 mm
/// away, on either side of its plane.
fn ring_cases(seed: u64, n: usize) -> Vec<(Vec3, Vec3)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            (
                unit(&mut rng) * rng.random_range(0.002..0.02),
                unit(&mut rng) * rng.random_range(0.002..0.02),
            )
        })
        .collect()
}

/// Brute force over the rim: 100 000 samples, then golden section on the
/// best bracket (function values only).
fn rim_brute_force(rho: Real, a: Vec3, b: Vec3) -> Real {
    let g = |phi: Real| {
        let x = Vec3::new(rho * phi.cos(), rho * phi.sin(), 0.0);
        (a - x).norm() + (x - b).norm()
    };
    let n = 100_000;
    let step = TAU / n as Real;
    let best = (0..n)
        .min_by(|&i, &j| g(i as Real * step).total_cmp(&g(j as Real * step)))
        .unwrap_or(0);
    let (mut lo, mut hi) = ((best as Real - 1.0) * step, (best as Real + 1.0) * step);
    for _ in 0..100 {
        let (m1, m2) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
        if g(m1) <= g(m2) { hi = m2 } else { lo = m1 }
    }
    g(0.5 * (lo + hi))
}

#[test]
fn ring_passes_straight_through_the_hole() {
    // straight: not in contact, the crossing point on the segment
    // (1e-18 m²) and in the disc, the length exactly |b − a|
    let rho = 0.003;
    for (a, b) in [
        (
            Vec3::new(0.001, 0.002, 0.01),
            Vec3::new(-0.002, -0.001, -0.02),
        ),
        (Vec3::new(0.02, 0.0, 0.01), Vec3::new(-0.02, 0.0, -0.01)),
        (Vec3::new(0.001, 0.0, 0.0), Vec3::new(0.01, 0.0, 0.01)), // a in the plane, in the disc
        (Vec3::new(0.01, 0.0, 0.0), Vec3::new(-0.01, 0.001, 0.0)), // both in the plane
    ] {
        let w = ok(wrap_ring(rho, &query(a, b, None)));
        assert!(!w.in_contact && w.enter == w.exit && w.enter.z == 0.0 && w.enter.norm() <= rho);
        assert!(
            (w.enter - a).cross(&(b - a)).norm() < 1e-18,
            "on the segment"
        );
        assert_eq!(w.length(&a, &b), (b - a).norm());
    }
}

#[test]
fn ring_rim_deflection_matches_brute_force() {
    // tolerance 1e-13 relative (the brute force's golden section is
    // limited by comparing nearly equal values near the minimum: the
    // length error is ~ε·L, the point's error ~√ε)
    let rho = 0.003;
    let mut count = 0;
    let mut worst: Real = 0.0;
    for (a, b) in ring_cases(17, 400) {
        let w = ok(wrap_ring(rho, &query(a, b, None)));
        let same_side = a.z * b.z > 0.0;
        if !w.in_contact || (same_side && w.enter.norm() < rho) {
            continue;
        }
        count += 1;
        assert!((w.enter.norm() - rho).abs() < 1e-17 && w.enter.z == 0.0);
        let e = rel(w.length(&a, &b), rim_brute_force(rho, a, b));
        worst = worst.max(e);
        assert!(e < 1e-13, "{a:?} {b:?}: {e:.2e}");
        let (u, v) = (w.enter - a, b - w.exit);
        assert!((w.wrap_angle - u.angle(&v)).abs() < 1e-12);
    }
    assert!(count > 100);
    println!("ring rim vs brute force: {count} cases, worst rel. error {worst:.2e}");
}

#[test]
fn ring_same_side_minimises_over_the_disc() {
    // a and b above the plane: the path dips to the disc. Brute force over
    // the disc on a polar grid (the minimiser inside: the mirror point);
    // tolerance 1e-9 relative (grid, then a local pattern search)
    let rho = 0.003;
    let mut rng = ChaCha8Rng::seed_from_u64(18);
    let mut interior = 0;
    for _ in 0..60 {
        let a = Vec3::new(
            rng.random_range(-0.01..0.01),
            rng.random_range(-0.01..0.01),
            rng.random_range(0.001..0.01),
        );
        let b = Vec3::new(
            rng.random_range(-0.01..0.01),
            rng.random_range(-0.01..0.01),
            rng.random_range(0.001..0.01),
        );
        let w = ok(wrap_ring(rho, &query(a, b, None)));
        assert!(w.in_contact && w.enter.z == 0.0 && w.enter.norm() <= rho * (1.0 + 1e-15));
        if w.enter.norm() < rho {
            interior += 1;
        }
        let f = |x: Real, y: Real| {
            let n = x.hypot(y);
            let p = if n > rho {
                Vec3::new(x * rho / n, y * rho / n, 0.0)
            } else {
                Vec3::new(x, y, 0.0)
            };
            (a - p).norm() + (p - b).norm()
        };
        let mut best = (Real::INFINITY, 0.0, 0.0);
        for i in 0..=200 {
            for j in 0..=200 {
                let (x, y) = (
                    rho * (i as Real / 100.0 - 1.0),
                    rho * (j as Real / 100.0 - 1.0),
                );
                let v = f(x, y);
                if v < best.0 {
                    best = (v, x, y);
                }
            }
        }
        let mut step = rho / 100.0;
        while step > 1e-13 {
            let mut moved = false;
            for (dx, dy) in [(step, 0.0), (-step, 0.0), (0.0, step), (0.0, -step)] {
                let v = f(best.1 + dx, best.2 + dy);
                if v < best.0 {
                    best = (v, best.1 + dx, best.2 + dy);
                    moved = true;
                }
            }
            if !moved {
                step *= 0.5;
            }
        }
        let l = w.length(&a, &b);
        assert!(l <= best.0 * (1.0 + 1e-15), "{l} > {}", best.0);
        assert!(rel(l, best.0) < 1e-9, "{:.2e}", rel(l, best.0));
    }
    assert!(
        interior > 5 && interior < 55,
        "{interior} interior minimisers"
    );
}

// ------------------------------------------------------------------ capsule

#[test]
fn capsule_equals_infinite_cylinder_on_the_straight_part() {
    // helix within |z| ≤ h: the capsule's answer is the infinite
    // cylinder's, bitwise
    let mut count = 0;
    for (r, a, b) in cylinder_cases(19, 40, true) {
        let h = 0.02;
        let inf = ok(wrap_cylinder(r, None, &query(a, b, None)));
        if inf.enter.z.abs() > h || inf.exit.z.abs() > h {
            continue;
        }
        count += 1;
        assert_eq!(ok(wrap_cylinder(r, Some(h), &query(a, b, None))), inf);
    }
    assert!(count > 20);
}

#[test]
fn capsule_over_the_cap_matches_brute_force() {
    // the path crosses the end of a short capsule: geodesic solver on the
    // capsule surface against the brute force, tolerance BF_TOL
    let (r, h) = (0.004, 0.003);
    let (f, p) = capsule(r, h);
    let mut worst: Real = 0.0;
    for (a, b) in [
        (
            Vec3::new(-0.02, 0.001, 0.004),
            Vec3::new(0.02, -0.002, 0.006),
        ),
        (Vec3::new(-0.015, 0.0, -0.001), Vec3::new(0.02, 0.001, 0.01)),
        (Vec3::new(0.0, -0.02, 0.009), Vec3::new(0.001, 0.02, 0.0)),
    ] {
        let w = ok(wrap_cylinder(r, Some(h), &query(a, b, None)));
        assert!(
            w.in_contact && w.enter.z.max(w.exit.z) > h,
            "reaches the cap"
        );
        let bf = reference(&f, &p, a, b, &[], &DEFAULT_SETTINGS);
        let e = rel(w.length(&a, &b), bf.length);
        worst = worst.max(e);
        assert!(e < BF_TOL, "{a:?} {b:?}: {e:.2e}");
    }
    println!("capsule over the cap vs brute force, worst rel. error {worst:.2e}");
}
