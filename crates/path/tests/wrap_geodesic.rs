//! Geodesic wraps (ellipsoid, torus over and through, capsule ends) against
//! the independent brute-force reference of `common` and against closed
//! forms; warm starts, symmetry, scaling, touchdown and degenerate inputs.
mod common;

use common::{Settings, brute_force};
use digitus_math::Vec3;
use digitus_path::shape::{CapsuleSurface, EllipsoidSurface, ImplicitSurface, TorusSurface};
use digitus_path::wrap::geodesic::{shoot, trace, wrap_implicit};
use digitus_path::wrap::{End, wrap_ellipsoid, wrap_sphere, wrap_torus};
use digitus_path::{Wrap, WrapError, WrapQuery};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const MM: f64 = 1e-3;

fn query(a: Vec3, b: Vec3) -> WrapQuery<'static> {
    WrapQuery {
        a,
        b,
        hint: None,
        warm: None,
    }
}

fn rel(x: f64, y: f64) -> f64 {
    (x - y).abs() / y.abs()
}

/// Whether a wrap touches twice: its stretch enter → exit is longer than
/// its first geodesic (`warm.params[3]`).
fn is_double(w: &Wrap) -> bool {
    w.in_contact && w.surface_length > w.warm.params[3] * (1.0 + 1e-9) + 1e-15
}

/// The contact part of a solution as points (enter, geodesic, exit), to seed
/// the brute force in the solution's homotopy class (a coarse seed can
/// tunnel through a thin tube between its vertices). A double contact is
/// rebuilt from its first geodesic (enter, `warm.params`), the middle
/// straight part along that geodesic's end tangent up to where the ray
/// touches the surface (the minimum of |F| along it) and the second
/// geodesic, which continues the ray for the rest of `surface_length`.
fn contact_points<S: ImplicitSurface>(s: &S, size: f64, w: &Wrap) -> Vec<Vec3> {
    if !w.in_contact {
        return vec![w.enter];
    }
    let t0 = Vec3::new(w.warm.params[0], w.warm.params[1], w.warm.params[2]);
    if !is_double(w) {
        return trace(s, size, &w.enter, &t0, w.surface_length, 64).unwrap();
    }
    let l1 = w.warm.params[3];
    let mut out = trace(s, size, &w.enter, &t0, l1, 64).unwrap();
    let g = shoot(s, size, &w.enter, &t0, l1).unwrap();
    let rest = w.surface_length - l1;
    let f = |u: f64| s.value(&(g.end + g.end_tangent * (u * rest))).abs();
    let n = 4000;
    let k = (1..n)
        .min_by(|&i, &j| f(i as f64 / n as f64).total_cmp(&f(j as f64 / n as f64)))
        .unwrap();
    let (mut lo, mut hi) = ((k - 1) as f64 / n as f64, (k + 1) as f64 / n as f64);
    for _ in 0..100 {
        let (m1, m2) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
        if f(m1) < f(m2) { hi = m2 } else { lo = m1 }
    }
    let lm = 0.5 * (lo + hi) * rest;
    let p2 = g.end + g.end_tangent * lm;
    let second = trace(s, size, &p2, &g.end_tangent, rest - lm, 64).unwrap();
    assert!(
        (second[second.len() - 1] - w.exit).norm() < 1e-3 * size,
        "the rebuilt second contact ends at the exit"
    );
    out.extend(second);
    out
}

/// Brute-force length seeded with the solution's path.
fn reference(
    inside: &dyn Fn(&Vec3) -> f64,
    project: &dyn Fn(&Vec3) -> Vec3,
    a: Vec3,
    b: Vec3,
    seed: &[Vec3],
) -> f64 {
    let settings = Settings {
        start_edges: 256,
        ..common::DEFAULT_SETTINGS
    };
    brute_force(inside, project, a, b, seed, &settings).length
}

fn random_dir(rng: &mut ChaCha8Rng) -> Vec3 {
    loop {
        let v = Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if v.norm() > 0.2 && v.norm() < 1.0 {
            return v.normalize();
        }
    }
}

/// Exact sphere wrap (a, b, centre define the plane).
fn sphere_exact(r: f64, a: Vec3, b: Vec3) -> (f64, f64) {
    let (da, db) = (a.norm(), b.norm());
    let psi = a.cross(&b).norm().atan2(a.dot(&b));
    let theta = psi - (r / da).acos() - (r / db).acos();
    (
        (da * da - r * r).sqrt() + (db * db - r * r).sqrt() + r * theta,
        theta,
    )
}

/// Exact infinite-cylinder wrap about the axis `axis` through `c`, in the
/// unrolled-helix closed form, for a segment that penetrates it.
fn cylinder_exact(r: f64, c: Vec3, axis: Vec3, a: Vec3, b: Vec3) -> f64 {
    let e3 = axis.normalize();
    let e1 = (a - c - e3 * e3.dot(&(a - c))).normalize();
    let e2 = e3.cross(&e1);
    let p2 = |x: Vec3| (e1.dot(&(x - c)), e2.dot(&(x - c)));
    let (a2, b2) = (p2(a), p2(b));
    let (da, db) = (a2.0.hypot(a2.1), b2.0.hypot(b2.1));
    let psi = (a2.0 * b2.1 - a2.1 * b2.0)
        .abs()
        .atan2(a2.0 * b2.0 + a2.1 * b2.1);
    let theta = psi - (r / da).acos() - (r / db).acos();
    assert!(theta > 0.0);
    let l2 = (da * da - r * r).sqrt() + (db * db - r * r).sqrt() + r * theta;
    l2.hypot(e3.dot(&(b - a)))
}

/// Random pairs at 5–40 mm from the centre whose segment passes within
/// `pass` of the centre.
fn random_pairs(seed: u64, n: usize, accept: &dyn Fn(&Vec3, &Vec3) -> bool) -> Vec<(Vec3, Vec3)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    while out.len() < n {
        let a = random_dir(&mut rng) * rng.random_range(5.0..40.0) * MM;
        let b = random_dir(&mut rng) * rng.random_range(5.0..40.0) * MM;
        if accept(&a, &b) {
            out.push((a, b));
        }
    }
    out
}

fn ellipsoid_penetrates(s: &Vec3, a: &Vec3, b: &Vec3) -> bool {
    let (a, b) = (a.component_div(s), b.component_div(s));
    let d = b - a;
    let u = (-a.dot(&d) / d.norm_squared()).clamp(0.0, 1.0);
    a.norm() > 1.05 && b.norm() > 1.05 && (a + d * u).norm() < 0.98
}

#[test]
fn ellipsoid_matches_brute_force() {
    let mut worst: f64 = 0.0;
    for (k, semi) in [
        Vec3::new(8.0, 5.0, 3.0),
        Vec3::new(10.0, 4.0, 2.0),
        Vec3::new(3.0, 6.0, 4.0),
        Vec3::new(2.0, 2.5, 7.0),
    ]
    .into_iter()
    .enumerate()
    {
        let semi = semi * MM;
        let (inside, project) = common::ellipsoid(semi);
        for (a, b) in random_pairs(10 + k as u64, 4, &|a, b| ellipsoid_penetrates(&semi, a, b)) {
            let w = wrap_ellipsoid(&semi, &query(a, b))
                .unwrap_or_else(|e| panic!("{semi:?} {a:?} {b:?}: {e:?}"));
            assert!(w.in_contact);
            let s = EllipsoidSurface { semi_axes: semi };
            let bf = reference(&inside, &project, a, b, &contact_points(&s, semi.min(), &w));
            let e = rel(w.length(&a, &b), bf);
            worst = worst.max(e);
            assert!(
                e < 1e-7,
                "ellipsoid {semi:?} a {a:?} b {b:?}: {} vs brute force {bf} ({e:e})",
                w.length(&a, &b)
            );
        }
    }
    println!("ellipsoid vs brute force: worst {worst:.1e}");
}

/// The global brute-force shortest path: strings seeded by bulges on 12
/// sides around the segment a–b (each pushed out 3·`reach` at its middle),
/// relaxed, the shortest kept. Independent of the solver's guesses.
fn global_reference(
    inside: &dyn Fn(&Vec3) -> f64,
    project: &dyn Fn(&Vec3) -> Vec3,
    a: Vec3,
    b: Vec3,
    reach: f64,
) -> f64 {
    let d = (b - a).normalize();
    let e1 = d.cross(&Vec3::new(0.3, 0.5, 0.7)).normalize();
    let e2 = d.cross(&e1);
    let settings = Settings {
        start_edges: 64,
        ..common::DEFAULT_SETTINGS
    };
    (0..12)
        .map(|k| {
            let phi = std::f64::consts::TAU * k as f64 / 12.0;
            let side = (e1 * phi.cos() + e2 * phi.sin()) * (3.0 * reach);
            let seed: Vec<Vec3> = (1..32)
                .map(|i| {
                    let u = i as f64 / 32.0;
                    a + (b - a) * u + side * (std::f64::consts::PI * u).sin()
                })
                .collect();
            brute_force(inside, project, a, b, &seed, &settings).length
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn ellipsoid_hint_does_not_hold_the_path_on_a_side() {
    // a hint on either side: the answer is the shortest path outside (the
    // global brute force), the same for both; formerly a hint on the far
    // side held the path there, the long way round
    let semi = Vec3::new(8.0, 5.0, 3.0) * MM;
    let (inside, project) = common::ellipsoid(semi);
    let (a, b) = (
        Vec3::new(20.0, 1.0, 1.0) * MM,
        Vec3::new(-15.0, 2.0, -1.0) * MM,
    );
    let bf = global_reference(&inside, &project, a, b, semi.max());
    for hint in [
        None,
        Some(Vec3::new(0.0, 10.0, 0.0) * MM),
        Some(Vec3::new(0.0, -10.0, 0.0) * MM),
    ] {
        let q = WrapQuery {
            a,
            b,
            hint,
            warm: None,
        };
        let w = wrap_ellipsoid(&semi, &q).unwrap_or_else(|e| panic!("{hint:?}: {e}"));
        assert!(
            rel(w.length(&a, &b), bf) < 1e-7,
            "hint {hint:?}: {} vs brute force {bf}",
            w.length(&a, &b)
        );
    }
}

#[test]
fn ellipsoid_between_two_sides_of_a_tip_is_the_shortest() {
    // ARMS/MoBL-ARMS ECRL over Elbow_PT_ECRL (wrist flexion 0, obstacle
    // frame): a prolate ellipsoid, a close to it near the +z end; stable
    // paths pass either side of the tip (brute force 0.18774 m and
    // 0.18893 m) and the great circle the scaled segment passes leads
    // between them, to a saddle (0.18903 m) the stability check refuses.
    // Formerly: no stable path found (an error), or with the quadrant +x
    // hint a path held the long way round (0.2337 m).
    let semi = Vec3::new(0.018, 0.025, 0.035);
    let (inside, project) = common::ellipsoid(semi);
    let a = Vec3::new(
        0.006932288277515387,
        0.023739375351777118,
        0.0210277301947894,
    );
    let b = Vec3::new(
        -0.05850405255167796,
        -0.1474419805389705,
        0.013856873145596763,
    );
    let bf = global_reference(&inside, &project, a, b, semi.max());
    for hint in [None, Some(Vec3::new(0.18, 0.0, 0.0))] {
        let q = WrapQuery {
            a,
            b,
            hint,
            warm: None,
        };
        let w = wrap_ellipsoid(&semi, &q).unwrap_or_else(|e| panic!("{hint:?}: {e}"));
        assert!(
            rel(w.length(&a, &b), bf) < 1e-7,
            "hint {hint:?}: {} vs brute force {bf}",
            w.length(&a, &b)
        );
    }
}

#[test]
fn ellipsoid_length_is_continuous_where_a_hinted_arc_switched() {
    // b moves so that the segment passes the centre from the hint's side
    // to the other: the shortest path's length is 1-Lipschitz in b,
    // |ΔL| ≤ |Δb| (with equality only for a straight part along Δb). With
    // the old hint semantics the path jumped to the long way round (ΔL of
    // millimetres in a 0.05 mm step).
    let hint = Some(Vec3::new(0.0, 50.0, 0.0) * MM);
    let a = Vec3::new(20.0, 1.0, 0.5) * MM;
    for semi in [
        Vec3::new(8.0, 5.0, 3.0),
        Vec3::new(5.0, 5.0, 5.0),
        Vec3::new(4.0, 9.0, 6.0),
    ] {
        let semi = semi * MM;
        let mut last: Option<(Vec3, f64)> = None;
        for k in 0..=200 {
            let b = Vec3::new(-18.0, 5.0 - 0.05 * k as f64, -0.7) * MM;
            let q = WrapQuery {
                a,
                b,
                hint,
                warm: None,
            };
            let w = wrap_ellipsoid(&semi, &q).unwrap_or_else(|e| panic!("{semi:?} {k}: {e}"));
            assert!(w.in_contact);
            let l = w.length(&a, &b);
            if let Some((b0, l0)) = last {
                let db = (b - b0).norm();
                assert!(
                    (l - l0).abs() <= db * (1.0 + 1e-9),
                    "{semi:?} step {k}: ΔL {:e} m for |Δb| {db:e} m",
                    l - l0
                );
            }
            last = Some((b, l));
        }
    }
}

#[test]
fn equal_axes_ellipsoid_is_the_sphere() {
    for (k, r) in [2.0, 5.0, 10.0].into_iter().enumerate() {
        let r = r * MM;
        let semi = Vec3::new(r, r, r);
        let pairs = random_pairs(20 + k as u64, 8, &|a, b| ellipsoid_penetrates(&semi, a, b));
        for (a, b) in pairs {
            let w = wrap_ellipsoid(&semi, &query(a, b)).unwrap();
            let (exact, theta) = sphere_exact(r, a, b);
            assert!(
                rel(w.length(&a, &b), exact) < 1e-9,
                "{} vs {exact}",
                w.length(&a, &b)
            );
            assert!(
                (w.wrap_angle - theta).abs() < 1e-9,
                "angle {} vs {theta}",
                w.wrap_angle
            );
            assert!(rel(w.surface_length, r * theta) < 1e-9);
        }
    }
}

fn torus_pairs(seed: u64, n: usize, big: f64, r: f64, through: bool) -> Vec<(Vec3, Vec3)> {
    let dist = move |x: &Vec3| (x.x.hypot(x.y) - big).hypot(x.z);
    random_pairs(seed, n, &move |a, b| {
        if dist(a) < 1.1 * r || dist(b) < 1.1 * r || (through && a.z * b.z >= 0.0) {
            return false;
        }
        // touches the solid torus (or, through, misses the hole)
        let d = b - a;
        let touches = (0..=400).any(|k| dist(&(a + d * (k as f64 / 400.0))) < 0.97 * r);
        let u0 = a.z / (a.z - b.z);
        let x0 = a + d * u0;
        touches || (through && x0.x.hypot(x0.y) > big - r)
    })
}

/// Torus cases against the brute force; returns (solved, refused).
fn torus_against_brute_force(through: bool, seed: u64) -> (usize, usize) {
    let mut worst: f64 = 0.0;
    let (mut solved, mut refused) = (0, 0);
    for (k, (big, r)) in [(8.0, 3.0), (5.0, 2.0), (12.0, 4.0), (10.0, 2.0)]
        .into_iter()
        .enumerate()
    {
        let (big, r) = (big * MM, r * MM);
        let (inside, project) = common::torus(big, r);
        let s = TorusSurface {
            ring_radius: big,
            tube_radius: r,
        };
        for (a, b) in torus_pairs(seed + k as u64, 6, big, r, through) {
            match wrap_torus(big, r, through, &query(a, b)) {
                Ok(w) => {
                    let bf = reference(&inside, &project, a, b, &contact_points(&s, r, &w));
                    let e = rel(w.length(&a, &b), bf);
                    worst = worst.max(e);
                    assert!(
                        e < 1e-7,
                        "torus {big} {r} {through} a {a:?} b {b:?}: {} vs {bf} ({e:e})",
                        w.length(&a, &b)
                    );
                    solved += 1;
                }
                // (paths touching twice used to be refused; none is now)
                Err(WrapError::NotConverged { .. }) => refused += 1,
                Err(e) => panic!("unexpected {e:?}"),
            }
        }
    }
    println!(
        "torus through={through} vs brute force: worst {worst:.1e}, {solved} solved, {refused} refused"
    );
    (solved, refused)
}

#[test]
fn torus_over_the_tube_matches_brute_force() {
    let (solved, refused) = torus_against_brute_force(false, 30);
    assert!(
        solved == 24 && refused == 0,
        "{solved} solved, {refused} refused"
    );
}

#[test]
fn torus_through_the_hole_matches_brute_force() {
    let (solved, refused) = torus_against_brute_force(true, 40);
    assert!(
        solved == 24 && refused == 0,
        "{solved} solved, {refused} refused"
    );
}

#[test]
fn torus_through_threads_the_hole() {
    let (big, r) = (8.0 * MM, 3.0 * MM);
    // crossing the plane outside the torus: pulled into the hole
    let (a, b) = (
        Vec3::new(20.0, 3.0, 12.0) * MM,
        Vec3::new(10.0, -4.0, -15.0) * MM,
    );
    let w = wrap_torus(big, r, true, &query(a, b)).unwrap();
    assert!(w.in_contact);
    assert!(w.enter.z > 0.0 && w.exit.z < 0.0);
    assert!(
        w.enter.x.hypot(w.enter.y) < big && w.exit.x.hypot(w.exit.y) < big,
        "on the inner side"
    );
    // through the hole without touching: straight
    let (a, b) = (
        Vec3::new(1.0, 0.5, 10.0) * MM,
        Vec3::new(-1.0, 0.0, -12.0) * MM,
    );
    let w = wrap_torus(big, r, true, &query(a, b)).unwrap();
    assert!(!w.in_contact);
    // over the tube, the same points wrap the outside instead
    let (a, b) = (
        Vec3::new(20.0, 3.0, 12.0) * MM,
        Vec3::new(10.0, -4.0, -15.0) * MM,
    );
    let over = wrap_torus(big, r, false, &query(a, b)).unwrap();
    assert!(over.enter.x.hypot(over.enter.y) > big);
    // both on one side: a typed error
    let e = wrap_torus(
        big,
        r,
        true,
        &query(Vec3::new(0.0, 0.0, 0.01), Vec3::new(0.02, 0.0, 0.005)),
    );
    assert!(matches!(e, Err(WrapError::InvalidShape(_))), "{e:?}");
}

#[test]
fn huge_ring_torus_is_the_cylinder() {
    // Near the contact the tube of a torus with ring radius R deviates from
    // the cylinder along the ring's tangent at C = (R, 0, 0) by the ring's
    // sagitta y²/(2R) at the distance y along the axis. The length is
    // stationary in the path, so to first order it changes by the surface
    // displacement weighted by the normal curvature along the contact:
    // |ΔL| ≤ max(y²)/(2R) ∫κ ds ≤ max(y²)/(2R) · wrap_angle. With R = 10⁴ m
    // and |y| ≤ 3 mm that is below 5e-10 m (2e-8 relative), the bound is
    // asserted with a factor 2 for the higher orders. The coordinates near
    // 10⁴ m are rounded to ulp(R) = 1.8e-12 m; allowed: 50 ulp (7e-9
    // relative at 13 mm).
    let (big, r) = (1.0e4, 3.0 * MM);
    let c = Vec3::new(big, 0.0, 0.0);
    let mut rng = ChaCha8Rng::seed_from_u64(50);
    let mut n = 0;
    while n < 8 {
        let ang_a: f64 = rng.random_range(0.2..1.3);
        let ang_b: f64 = rng.random_range(1.9..2.9);
        let (da, db) = (
            rng.random_range(6.0..30.0) * MM,
            rng.random_range(6.0..30.0) * MM,
        );
        let (ya, yb) = (
            rng.random_range(-8.0..8.0) * MM,
            rng.random_range(-8.0..8.0) * MM,
        );
        let a = c + Vec3::new(da * ang_a.cos(), ya, da * ang_a.sin());
        let b = c + Vec3::new(db * ang_b.cos(), yb, db * ang_b.sin());
        let w = match wrap_torus(big, r, false, &query(a, b)) {
            Ok(w) if w.in_contact => w,
            Ok(_) => continue,
            Err(e) => panic!("{e:?}"),
        };
        let exact = cylinder_exact(r, c, Vec3::y(), a, b);
        let ymax = w.enter.y.abs().max(w.exit.y.abs());
        let ulp = big * f64::EPSILON;
        let bound = 2.0 * ymax * ymax / (2.0 * big) * w.wrap_angle + 50.0 * ulp;
        let err = (w.length(&a, &b) - exact).abs();
        assert!(
            err <= bound,
            "{} vs {exact}: {err:e} > {bound:e}",
            w.length(&a, &b)
        );
        n += 1;
    }
}

#[test]
fn capsule_end_matches_brute_force() {
    let (r, h) = (4.0 * MM, 5.0 * MM);
    let s = CapsuleSurface {
        radius: r,
        half_length: h,
    };
    let (inside, project) = common::capsule(r, h);
    let cap = Vec3::new(0.0, 0.0, h);
    for (a, b) in [
        // over the cap only
        (Vec3::new(12.0, 2.0, 6.0), Vec3::new(-10.0, -3.0, 8.0)),
        (Vec3::new(6.0, 8.0, 12.0), Vec3::new(-7.0, -9.0, 3.0)),
        // from beside the straight part over the seam onto the cap
        (Vec3::new(10.0, 0.0, -3.0), Vec3::new(-2.0, 1.0, 14.0)),
        (Vec3::new(9.0, -9.0, -2.0), Vec3::new(-6.0, 4.0, 16.0)),
    ] {
        let (a, b) = (a * MM, b * MM);
        assert!(
            (0..=1000).any(|k| inside(&(a + (b - a) * (k as f64 / 1000.0))) < 0.0),
            "penetrates"
        );
        // guess: the cap's sphere
        let g = wrap_sphere(r, &query(a - cap, b - cap)).unwrap();
        let guess = g.in_contact.then_some((g.enter + cap, g.exit + cap));
        let w = wrap_implicit(&s, r, &query(a, b), guess).unwrap();
        let bf = reference(&inside, &project, a, b, &contact_points(&s, r, &w));
        let e = rel(w.length(&a, &b), bf);
        assert!(
            e < 1e-7,
            "capsule a {a:?} b {b:?}: {} vs {bf} ({e:e})",
            w.length(&a, &b)
        );
        // without a guess (from the deepest point of the segment)
        let w0 = wrap_implicit(&s, r, &query(a, b), None).unwrap();
        assert!(rel(w0.length(&a, &b), w.length(&a, &b)) < 1e-12);
    }
}

/// A solver of one shape for the generic property tests.
type Solve = Box<dyn Fn(&WrapQuery) -> Result<Wrap, WrapError>>;

fn shapes() -> Vec<(&'static str, Solve, Vec3, Vec3)> {
    let semi = Vec3::new(8.0, 5.0, 3.0) * MM;
    vec![
        (
            "ellipsoid",
            Box::new(move |q: &WrapQuery| wrap_ellipsoid(&semi, q)) as Solve,
            Vec3::new(20.0, 3.0, 1.0) * MM,
            Vec3::new(-15.0, 4.0, -2.0) * MM,
        ),
        (
            "torus over",
            Box::new(|q: &WrapQuery| wrap_torus(8.0 * MM, 3.0 * MM, false, q)),
            Vec3::new(8.0, 20.0, 4.0) * MM,
            Vec3::new(8.0, -20.0, 1.0) * MM,
        ),
        (
            "torus through",
            Box::new(|q: &WrapQuery| wrap_torus(8.0 * MM, 3.0 * MM, true, q)),
            Vec3::new(20.0, 3.0, 12.0) * MM,
            Vec3::new(10.0, -4.0, -15.0) * MM,
        ),
        (
            "capsule",
            Box::new(|q: &WrapQuery| {
                let s = CapsuleSurface {
                    radius: 4.0 * MM,
                    half_length: 5.0 * MM,
                };
                wrap_implicit(&s, 4.0 * MM, q, None)
            }),
            Vec3::new(10.0, 0.0, -3.0) * MM,
            Vec3::new(-2.0, 1.0, 14.0) * MM,
        ),
    ]
}

#[test]
fn warm_and_cold_starts_agree() {
    for (name, solve, a0, b) in shapes() {
        let mut prev = solve(&query(a0, b)).unwrap();
        assert!(prev.in_contact, "{name}");
        let (mut warm_it, mut cold_it) = (0, 0);
        for k in 1..=20 {
            // a moves along a small circle, 10 µm steps
            let t = k as f64 * 0.05;
            let a = a0 + Vec3::new(t.cos() - 1.0, t.sin(), 0.3 * t.sin()) * (0.2 * MM);
            let cold = solve(&query(a, b)).unwrap();
            let warm = solve(&WrapQuery {
                a,
                b,
                hint: None,
                warm: Some(&prev.warm),
            })
            .unwrap();
            let (lw, lc) = (warm.length(&a, &b), cold.length(&a, &b));
            assert!(rel(lw, lc) < 1e-12, "{name}: warm {lw} cold {lc}");
            assert!((warm.enter - cold.enter).norm() < 1e-9 * MM, "{name}");
            assert!(
                warm.iterations <= cold.iterations.max(2),
                "{name}: warm {} cold {}",
                warm.iterations,
                cold.iterations
            );
            warm_it += warm.iterations;
            cold_it += cold.iterations;
            prev = warm;
        }
        println!("{name}: warm {warm_it} iterations, cold {cold_it} over 20 steps");
        assert!(warm_it < cold_it, "{name}: warm {warm_it} cold {cold_it}");
    }
}

#[test]
fn swapping_a_and_b_gives_the_same_length() {
    for (name, solve, a, b) in shapes() {
        let ab = solve(&query(a, b)).unwrap();
        let ba = solve(&query(b, a)).unwrap();
        assert!(rel(ab.length(&a, &b), ba.length(&b, &a)) < 1e-12, "{name}");
        assert!(
            (ab.enter - ba.exit).norm() < 1e-9 * MM && (ab.exit - ba.enter).norm() < 1e-9 * MM,
            "{name}"
        );
        assert!((ab.wrap_angle - ba.wrap_angle).abs() < 1e-9, "{name}");
    }
}

#[test]
fn scaling_the_geometry_scales_the_length() {
    let semi = Vec3::new(8.0, 5.0, 3.0) * MM;
    let (a, b) = (
        Vec3::new(20.0, 3.0, 1.0) * MM,
        Vec3::new(-15.0, 4.0, -2.0) * MM,
    );
    let (ta, tb) = (
        Vec3::new(20.0, 3.0, 12.0) * MM,
        Vec3::new(10.0, -4.0, -15.0) * MM,
    );
    let l1 = wrap_ellipsoid(&semi, &query(a, b)).unwrap().length(&a, &b);
    let t1 = wrap_torus(8.0 * MM, 3.0 * MM, true, &query(ta, tb))
        .unwrap()
        .length(&ta, &tb);
    for s in [0.3, 2.0, 7.0] {
        let ls = wrap_ellipsoid(&(semi * s), &query(a * s, b * s))
            .unwrap()
            .length(&(a * s), &(b * s));
        assert!(
            rel(ls, s * l1) < 1e-12,
            "ellipsoid ×{s}: {ls} vs {}",
            s * l1
        );
        let w = wrap_torus(8.0 * MM * s, 3.0 * MM * s, true, &query(ta * s, tb * s)).unwrap();
        assert!(
            rel(w.length(&(ta * s), &(tb * s)), s * t1) < 1e-12,
            "torus ×{s}"
        );
    }
}

/// Lengths along a sweep of b, warm-starting each from the previous.
fn sweep(solve: &Solve, a: Vec3, bs: &[Vec3]) -> Vec<(f64, bool)> {
    let mut prev: Option<Wrap> = None;
    bs.iter()
        .map(|b| {
            let q = WrapQuery {
                a,
                b: *b,
                hint: None,
                warm: prev.as_ref().map(|w| &w.warm),
            };
            let w = solve(&q).unwrap();
            let out = (w.length(&a, b), w.in_contact);
            prev = Some(w);
            out
        })
        .collect()
}

#[test]
fn touchdown_and_lift_off_are_smooth() {
    let semi = Vec3::new(8.0, 5.0, 3.0) * MM;
    let torus = |q: &WrapQuery| wrap_torus(8.0 * MM, 3.0 * MM, false, q);
    let cases: Vec<(Solve, Vec3, Vec3, Vec3)> = vec![
        // b moves down through the plane z = c (touchdown over the top)
        (
            Box::new(move |q: &WrapQuery| wrap_ellipsoid(&semi, q)),
            Vec3::new(20.0, 0.5, 3.0) * MM,
            Vec3::new(-20.0, -0.5, 3.0) * MM,
            Vec3::new(0.0, 0.0, -1.0),
        ),
        // over the outer side of the tube
        (
            Box::new(torus),
            Vec3::new(11.0, 20.0, 0.5) * MM,
            Vec3::new(11.0, -20.0, 0.2) * MM,
            Vec3::new(-1.0, 0.0, 0.0),
        ),
    ];
    let h = 1e-6;
    for (solve, a, b_touch, dir) in cases {
        // find the touchdown roughly, then sweep ±60 µm around it
        let contact = |s: f64| solve(&query(a, b_touch + dir * s)).unwrap().in_contact;
        let (mut lo, mut hi) = (-5.0 * MM, 5.0 * MM);
        assert!(!contact(lo) && contact(hi));
        for _ in 0..60 {
            let m = 0.5 * (lo + hi);
            if contact(m) { hi = m } else { lo = m }
        }
        let bs: Vec<Vec3> = (-60..=60)
            .map(|k| b_touch + dir * (lo + (k as f64 + 0.5) * h))
            .collect();
        let fwd = sweep(&solve, a, &bs);
        let mut back = sweep(&solve, a, &bs.iter().rev().copied().collect::<Vec<_>>());
        back.reverse();
        assert!(
            fwd.iter().any(|x| x.1) && fwd.iter().any(|x| !x.1),
            "crosses touchdown"
        );
        for (f, b) in fwd.iter().zip(&back) {
            assert!(
                rel(f.0, b.0) < 1e-12 && f.1 == b.1,
                "forward {f:?} backward {b:?}"
            );
        }
        let d: Vec<f64> = fwd.windows(2).map(|w| (w[1].0 - w[0].0) / h).collect();
        for k in 1..d.len() {
            // |L'| ≤ 1 and L'' bounded (~1/|b − exit| + 1/|a − enter|)
            assert!(d[k].abs() <= 1.0 + 1e-6, "{}", d[k]);
            assert!(
                (d[k] - d[k - 1]).abs() < 200.0 * h,
                "derivative jumps by {:e} at {k}",
                d[k] - d[k - 1]
            );
        }
    }
}

#[test]
fn degenerate_inputs_give_typed_errors_or_values() {
    let semi = Vec3::new(8.0, 5.0, 3.0) * MM;
    let far = Vec3::new(20.0, 1.0, 1.0) * MM;
    let check = |r: Result<Wrap, WrapError>, what: &str| match r {
        Ok(w) => {
            assert!(
                w.enter.iter().chain(w.exit.iter()).all(|x| x.is_finite()),
                "{what}"
            );
            assert!(
                w.surface_length.is_finite() && w.wrap_angle.is_finite(),
                "{what}"
            );
        }
        Err(e) => assert!(
            matches!(
                e,
                WrapError::EndpointInside { .. }
                    | WrapError::NonFinite
                    | WrapError::InvalidShape(_)
                    | WrapError::NotConverged { .. }
            ),
            "{what}: {e:?}"
        ),
    };
    // NaN and infinity
    let nan = Vec3::new(f64::NAN, 0.0, 0.0);
    assert_eq!(
        wrap_ellipsoid(&semi, &query(nan, far)),
        Err(WrapError::NonFinite)
    );
    assert_eq!(
        wrap_torus(0.008, 0.003, false, &query(far, nan)),
        Err(WrapError::NonFinite)
    );
    let s = EllipsoidSurface { semi_axes: semi };
    assert_eq!(
        wrap_implicit(
            &s,
            0.003,
            &query(far, Vec3::new(f64::INFINITY, 0.0, 0.0)),
            None
        ),
        Err(WrapError::NonFinite)
    );
    // invalid shapes
    assert!(matches!(
        wrap_ellipsoid(&Vec3::new(0.01, 0.0, 0.01), &query(far, -far)),
        Err(WrapError::InvalidShape(_))
    ));
    assert!(matches!(
        wrap_torus(0.003, 0.008, false, &query(far, -far)),
        Err(WrapError::InvalidShape(_))
    ));
    assert!(matches!(
        wrap_implicit(&s, 0.0, &query(far, -far), None),
        Err(WrapError::InvalidShape(_))
    ));
    // endpoints inside, at the centre, on the surface
    let e = wrap_ellipsoid(&semi, &query(Vec3::zeros(), far));
    assert!(
        matches!(e, Err(WrapError::EndpointInside { end: End::A, depth }) if depth > 0.0),
        "{e:?}"
    );
    let e = wrap_torus(0.008, 0.003, false, &query(far, Vec3::new(0.009, 0.0, 0.0)));
    assert!(
        matches!(e, Err(WrapError::EndpointInside { end: End::B, depth }) if (depth - 0.002).abs() < 1e-12),
        "{e:?}"
    );
    check(
        wrap_ellipsoid(&semi, &query(Vec3::new(8.0, 0.0, 0.0) * MM, -far)),
        "a on the surface",
    );
    check(
        wrap_torus(
            0.008,
            0.003,
            false,
            &query(Vec3::new(0.011, 0.0, 0.0), -far),
        ),
        "a on the torus",
    );
    // a = b, a and b on a line through the centre (every plane is one)
    check(wrap_ellipsoid(&semi, &query(far, far)), "a = b");
    let (xa, xb) = (
        Vec3::new(20.0, 0.0, 0.0) * MM,
        Vec3::new(-20.0, 0.0, 0.0) * MM,
    );
    let w = wrap_ellipsoid(&semi, &query(xa, xb)).unwrap();
    assert!(w.in_contact);
    // the shortest way round is over the narrowest side (the Z semi-axis)
    assert!(
        w.enter.y.abs() < 1e-9 * MM && w.exit.y.abs() < 1e-9 * MM,
        "over the narrow side: {:?}",
        w.enter
    );
    let (inside, project) = common::ellipsoid(semi);
    let bf = reference(
        &inside,
        &project,
        xa,
        xb,
        &contact_points(&s, semi.min(), &w),
    );
    assert!(rel(w.length(&xa, &xb), bf) < 1e-7);
    // through the torus axis, and a path lying in the torus plane
    check(
        wrap_torus(
            0.008,
            0.003,
            true,
            &query(Vec3::new(0.0, 0.0, 0.01), Vec3::new(0.0, 0.0, -0.01)),
        ),
        "axis",
    );
    check(
        wrap_torus(
            0.008,
            0.003,
            false,
            &query(Vec3::new(0.02, 0.0, 0.0), Vec3::new(-0.02, 0.0, 0.0)),
        ),
        "in plane",
    );
    check(
        wrap_torus(
            0.008,
            0.003,
            true,
            &query(Vec3::new(0.02, 0.0, 0.0), Vec3::new(0.0, 0.0, -0.01)),
        ),
        "a in plane",
    );
    // a warm start from another shape or garbage does not change the answer
    let good = wrap_ellipsoid(&semi, &query(far, -far)).unwrap();
    let mut junk = good.warm.clone();
    junk.params = [f64::NAN, 1.0, 0.0, -3.0];
    let w = wrap_ellipsoid(
        &semi,
        &WrapQuery {
            a: far,
            b: -far,
            hint: None,
            warm: Some(&junk),
        },
    )
    .unwrap();
    assert!(rel(w.length(&far, &-far), good.length(&far, &-far)) < 1e-12);
    junk.params = [0.0, 0.0, 1.0, 0.5];
    junk.enter = Vec3::new(0.0, 0.0, 1.0);
    let w = wrap_ellipsoid(
        &semi,
        &WrapQuery {
            a: far,
            b: -far,
            hint: None,
            warm: Some(&junk),
        },
    )
    .unwrap();
    assert!(rel(w.length(&far, &-far), good.length(&far, &-far)) < 1e-12);
}

fn torus_reference(big: f64, r: f64, a: Vec3, b: Vec3, w: &Wrap) -> f64 {
    let (inside, project) = common::torus(big, r);
    let s = TorusSurface {
        ring_radius: big,
        tube_radius: r,
    };
    reference(&inside, &project, a, b, &contact_points(&s, r, w))
}

#[test]
fn torus_double_contact_matches_brute_force() {
    // both points near the torus plane on opposite sides of the axis: the
    // segment cuts the tube twice, the path goes over the tube, across the
    // hole and over the tube again (formerly refused)
    let (big, r) = (7.5 * MM, 3.5 * MM);
    let mut worst: f64 = 0.0;
    for (za, zb) in [(0.0, 0.0), (1.0, 0.0), (-1.0, 0.0), (1.0, 1.0), (0.0, -1.0)] {
        let a = Vec3::new(-8.0, 16.9, za) * MM;
        let b = Vec3::new(4.1, -10.9, zb) * MM;
        let w = wrap_torus(big, r, false, &query(a, b)).unwrap();
        assert!(is_double(&w), "{za} {zb}: touches twice");
        let bf = torus_reference(big, r, a, b, &w);
        let e = rel(w.length(&a, &b), bf);
        worst = worst.max(e);
        assert!(e < 1e-7, "{za} {zb}: {} vs {bf} ({e:e})", w.length(&a, &b));
        // swapping a and b
        let ba = wrap_torus(big, r, false, &query(b, a)).unwrap();
        assert!(rel(ba.length(&b, &a), w.length(&a, &b)) < 1e-12);
        if (za, zb) != (0.0, 0.0) {
            // (in the plane, over the top and under the bottom tie)
            assert!((ba.enter - w.exit).norm() < 1e-9 * MM, "{za} {zb}");
            assert!((ba.exit - w.enter).norm() < 1e-9 * MM, "{za} {zb}");
            assert!((ba.wrap_angle - w.wrap_angle).abs() < 1e-9);
        }
    }
    println!("torus double contact example vs brute force: worst {worst:.1e}");
}

#[test]
fn torus_random_double_contacts_match_brute_force() {
    // over: a and b near the plane on opposite sides of the axis; through:
    // a above, b below, on opposite sides, the segment clipping the inner
    // tube on both
    let mut rng = ChaCha8Rng::seed_from_u64(60);
    let mut worst: f64 = 0.0;
    for through in [false, true] {
        let mut doubles = 0;
        for (big, r) in [(7.5, 3.5), (8.0, 3.0), (10.0, 2.5), (6.0, 2.0)] {
            let (big, r) = (big * MM, r * MM);
            let theta: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let delta: f64 = rng.random_range(-0.15..0.15);
            let (ra, rb) = (
                rng.random_range(1.3..2.2) * big,
                rng.random_range(1.3..2.2) * big,
            );
            let (za, zb) = if through {
                (
                    rng.random_range(0.3..1.0) * r,
                    -rng.random_range(0.3..1.0) * r,
                )
            } else {
                (
                    rng.random_range(-0.4..0.4) * r,
                    rng.random_range(-0.4..0.4) * r,
                )
            };
            let phi = theta + std::f64::consts::PI + delta;
            let a = Vec3::new(ra * theta.cos(), ra * theta.sin(), za);
            let b = Vec3::new(rb * phi.cos(), rb * phi.sin(), zb);
            let w = wrap_torus(big, r, through, &query(a, b))
                .unwrap_or_else(|e| panic!("{through} {a:?} {b:?}: {e:?}"));
            doubles += usize::from(is_double(&w));
            let bf = torus_reference(big, r, a, b, &w);
            let e = rel(w.length(&a, &b), bf);
            worst = worst.max(e);
            assert!(
                e < 1e-7,
                "{through} a {a:?} b {b:?}: {} vs {bf} ({e:e})",
                w.length(&a, &b)
            );
            let ba = wrap_torus(big, r, through, &query(b, a)).unwrap();
            assert!(rel(ba.length(&b, &a), w.length(&a, &b)) < 1e-12);
        }
        assert!(
            doubles >= 3,
            "through {through}: {doubles} of 4 touch twice"
        );
    }
    println!("torus random double contacts vs brute force: worst {worst:.1e}");
}

#[test]
fn torus_single_to_double_contact_is_smooth() {
    // b moves down until the straight part after the first contact meets
    // the tube on the other side of the axis (over), or until the path
    // threading the hole meets the inner tube a second time (through)
    let (big, r) = (7.5 * MM, 3.5 * MM);
    let cases: Vec<(Solve, Vec3, Vec3, f64, f64)> = vec![
        (
            Box::new(move |q: &WrapQuery| wrap_torus(big, r, false, q)),
            Vec3::new(-8.0, 16.9, 1.0) * MM,
            Vec3::new(4.1, -10.9, 0.0) * MM,
            3.0 * MM,
            3.6 * MM,
        ),
        (
            Box::new(move |q: &WrapQuery| wrap_torus(big, r, true, q)),
            Vec3::new(-8.0, 16.9, 6.0) * MM,
            Vec3::new(4.1, -10.9, 0.0) * MM,
            -6.0 * MM,
            -7.0 * MM,
        ),
    ];
    let h = 1e-6;
    for (solve, a, b0, double_at, single_at) in cases {
        let at = |z: f64| b0 + Vec3::z() * z;
        let double =
            |z: f64| is_double(&solve(&query(a, at(z))).unwrap_or_else(|e| panic!("{z}: {e:?}")));
        let (mut lo, mut hi) = (single_at, double_at);
        assert!(!double(lo) && double(hi));
        for _ in 0..60 {
            let m = 0.5 * (lo + hi);
            if double(m) { hi = m } else { lo = m }
        }
        let step = h * (double_at - single_at).signum();
        let bs: Vec<Vec3> = (-60..=60)
            .map(|k| at(lo + (k as f64 + 0.5) * step))
            .collect();
        let kinds: Vec<bool> = bs
            .iter()
            .map(|b| is_double(&solve(&query(a, *b)).unwrap()))
            .collect();
        assert!(kinds.iter().any(|&x| x) && kinds.iter().any(|&x| !x));
        // warm-started sweeps both ways agree with each other
        let fwd = sweep(&solve, a, &bs);
        let mut back = sweep(&solve, a, &bs.iter().rev().copied().collect::<Vec<_>>());
        back.reverse();
        for (f, b) in fwd.iter().zip(&back) {
            assert!(rel(f.0, b.0) < 1e-12, "forward {f:?} backward {b:?}");
        }
        let d: Vec<f64> = fwd.windows(2).map(|w| (w[1].0 - w[0].0) / h).collect();
        // C¹: L'' jumps where the second contact appears (here from about
        // 50 to 240 /m, 1/L'' of the order of the middle straight part),
        // but L' does not: a kink would jump by O(1), not O(h)
        for k in 1..d.len() {
            assert!(d[k].abs() <= 1.0 + 1e-6, "{}", d[k]);
            assert!(
                (d[k] - d[k - 1]).abs() < 1000.0 * h,
                "derivative jumps by {:e} at {k}",
                d[k] - d[k - 1]
            );
        }
    }
}

/// The length of the taut string from `a` to `b` through the hole of the
/// torus (ring radius `big`, tube radius `r`): a polyline seeded a → the
/// hole's centre → b (64 pieces, fine enough not to tunnel through the
/// tube), relaxed by Gauss-Seidel sweeps that move every inner node to the
/// midpoint of its neighbours and push it out of the solid tube onto the
/// nearest surface point; refined by halving the pieces, and the last two
/// levels Richardson-extrapolated (the polyline's error is O(h²)).
fn string_through_torus(big: f64, r: f64, a: Vec3, b: Vec3) -> f64 {
    let push = |x: Vec3| {
        let rho = x.x.hypot(x.y);
        if rho == 0.0 {
            return x;
        }
        let c = Vec3::new(x.x / rho * big, x.y / rho * big, 0.0);
        let d = x - c;
        if d.norm() < r {
            c + d * (r / d.norm())
        } else {
            x
        }
    };
    let mid = Vec3::zeros();
    let mut x: Vec<Vec3> = (0..32)
        .map(|k| a + (mid - a) * (k as f64 / 32.0))
        .chain((0..=32).map(|k| mid + (b - mid) * (k as f64 / 32.0)))
        .collect();
    let mut lengths = Vec::new();
    for level in 0..4 {
        if level > 0 {
            let mut finer = Vec::with_capacity(2 * x.len());
            for w in x.windows(2) {
                finer.extend([w[0], (w[0] + w[1]) * 0.5]);
            }
            finer.push(b);
            x = finer;
        }
        let n = x.len();
        for _ in 0..20 * n {
            for i in 1..n - 1 {
                x[i] = push((x[i - 1] + x[i + 1]) * 0.5);
            }
        }
        // threads the hole: crosses z = 0 once, inside the ring
        let crossings: Vec<f64> = x
            .windows(2)
            .filter(|w| w[0].z * w[1].z <= 0.0 && w[0].z != w[1].z)
            .map(|w| {
                let p = w[0] + (w[1] - w[0]) * (w[0].z / (w[0].z - w[1].z));
                p.x.hypot(p.y)
            })
            .collect();
        assert!(
            crossings.len() == 1 && crossings[0] < big,
            "the string left the hole: {crossings:?}"
        );
        lengths.push(common::polygon_length(&x));
    }
    let (l1, l2) = (lengths[2], lengths[3]);
    l2 + (l2 - l1) / 3.0
}

/// ARMS 4.3's EDCR torus (ring 11 mm, tube 10.5 mm: a hole of 0.5 mm)
/// with the path points of the wrist flexed 52.5° and 60° (µm): the path
/// crosses the narrow neck, where the saddle spreads the geodesics so
/// fast that from the enter point's side Newton's basin is ~1e-3 rad wide
/// (the local-cylinder start stalled); the scan of the crossing angle at
/// the neck finds it.
#[test]
fn torus_through_a_narrow_hole_matches_the_taut_string() {
    let (big, r) = (11.0 * MM, 10.5 * MM);
    for (a, b) in [
        (
            Vec3::new(-5.099, -22.742, -31.901),
            Vec3::new(-8.415, 3.865, 70.163),
        ),
        (
            Vec3::new(-5.570, -24.311, -31.808),
            Vec3::new(-10.837, 0.411, 70.676),
        ),
    ] {
        let (a, b) = (a * MM, b * MM);
        let w = wrap_torus(big, r, true, &query(a, b))
            .unwrap_or_else(|e| panic!("a {a:?} b {b:?}: {e}"));
        let string = string_through_torus(big, r, a, b);
        let e = rel(w.length(&a, &b), string);
        assert!(
            e < 2e-7,
            "a {a:?} b {b:?}: {} vs the string's {string} ({e:e})",
            w.length(&a, &b)
        );
        // the contact runs through the neck
        assert!(w.in_contact && !is_double(&w));
        assert!(w.enter.z < 0.0 && w.exit.z > 0.0);
    }
}
