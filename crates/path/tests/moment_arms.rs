//! Moment arms three ways: analytic (envelope theorem), central finite
//! differences of the length, and virtual work of a unit tension through
//! inverse dynamics with external forces (an independent code path).

use digitus_body::{
    AxisMotion, AxisSpec, CoordinateSpec, JointSpec, MassSpec, SegmentIndex, SegmentSpec, Skeleton,
    SkeletonSpec,
};
use digitus_math::function::Function;
use digitus_math::spatial::Force;
use digitus_math::{Iso3, Real, Vec3, pose, rotation_xyz};
use digitus_path::wrap::wrap_torus;
use digitus_path::{
    Obstacle, Path, PathObstacle, PathPoint, PathState, PointKind, Shape, WrapQuery, tendon_point,
};
use rand::{Rng, SeedableRng};

/// A metacarpal (root) and three phalanges; MCP universal (flexion about Z
/// then abduction about −X), PIP and DIP revolute; lengths in m.
fn finger() -> Skeleton {
    let seg = |n: &str| SegmentSpec {
        name: n.into(),
        mass: MassSpec::Frustum {
            length: 0.03,
            proximal_radius: 0.009,
            distal_radius: 0.008,
            density: 1100.0,
        },
    };
    let coord = |n: &str| CoordinateSpec {
        name: n.into(),
        motion: AxisMotion::Rotation,
        range: [-1.0, 2.0],
        default: 0.0,
        clamped: true,
        locked: false,
    };
    let ax = |d: Vec3, c: &str| AxisSpec {
        motion: AxisMotion::Rotation,
        direction: d,
        coordinate: c.into(),
        function: Function::identity(),
    };
    let joint = |n: &str, p: &str, c: &str, at: Iso3, axes: Vec<AxisSpec>| JointSpec {
        name: n.into(),
        parent: p.into(),
        child: c.into(),
        frame_in_parent: at,
        frame_in_child: Iso3::identity(),
        axes,
    };
    let spec = SkeletonSpec {
        segments: vec![
            seg("metacarpal"),
            seg("proximal"),
            seg("middle"),
            seg("distal"),
        ],
        joints: vec![
            joint(
                "mcp",
                "metacarpal",
                "proximal",
                pose(Vec3::new(0.0, -0.06, 0.0), rotation_xyz([0.0, 0.1, 0.05])),
                vec![ax(Vec3::z(), "mcp_flex"), ax(-Vec3::x(), "mcp_abd")],
            ),
            joint(
                "pip",
                "proximal",
                "middle",
                pose(Vec3::new(0.0, -0.04, 0.0), rotation_xyz([0.0; 3])),
                vec![ax(Vec3::z(), "pip_flex")],
            ),
            joint(
                "dip",
                "middle",
                "distal",
                pose(Vec3::new(0.0, -0.025, 0.0), rotation_xyz([0.0; 3])),
                vec![ax(Vec3::z(), "dip_flex")],
            ),
        ],
        coordinates: vec![
            coord("mcp_flex"),
            coord("mcp_abd"),
            coord("pip_flex"),
            coord("dip_flex"),
        ],
        couplers: vec![],
        landmarks: vec![],
    };
    Skeleton::new(spec).unwrap_or_else(|e| panic!("{e}"))
}

fn point(seg: usize, x: Real, y: Real, z: Real) -> PathPoint {
    PathPoint {
        segment: SegmentIndex(seg),
        position: Vec3::new(x, y, z),
        kind: PointKind::Fixed,
    }
}

/// A flexor with volar via points, a moving point and a conditional point.
fn flexor() -> Path {
    let mut moving = point(1, 0.006, -0.02, 0.0);
    moving.kind = PointKind::Moving {
        components: [
            Some((
                digitus_body::CoordinateIndex(2),
                Function::Polynomial {
                    coefficients: vec![0.006, 0.002, -0.001],
                },
            )),
            None,
            None,
        ],
    };
    let mut conditional = point(2, 0.007, -0.005, 0.001);
    conditional.kind = PointKind::Conditional {
        coordinate: digitus_body::CoordinateIndex(3),
        range: [0.3, 2.0],
    };
    Path {
        name: "FDP".into(),
        points: vec![
            point(0, 0.008, 0.0, 0.002),
            point(0, 0.008, -0.05, 0.001),
            point(1, 0.007, -0.005, -0.001),
            moving,
            point(2, 0.006, -0.004, 0.0),
            conditional,
            point(2, 0.005, -0.02, 0.0),
            point(3, 0.004, -0.01, 0.0),
        ],
        obstacles: vec![],
    }
}

fn length(path: &Path, sk: &Skeleton, q: &[Real]) -> Real {
    let poses = sk.poses(q).unwrap_or_else(|e| panic!("{e}"));
    path.evaluate(sk, &poses, None)
        .unwrap_or_else(|e| panic!("{e}"))
        .length
}

/// Generalised forces of a unit tension through RNEA with external forces;
/// a moving point adds the work of its force through its own coordinate
/// function, f·R ∂p_b/∂q (the body cannot carry that part).
fn virtual_work(path: &Path, sk: &Skeleton, q: &[Real], state: &PathState) -> Vec<Real> {
    let n = sk.n_coordinates();
    let mut ext = Vec::new();
    let mut moving = vec![0.0; n];
    let nodes = &state.nodes;
    for k in 0..nodes.len() {
        let mut f = Vec3::zeros();
        if k > 0 && nodes[k - 1].surface_after == 0.0 {
            let d = nodes[k - 1].position - nodes[k].position;
            if d.norm() > 0.0 {
                f += d.normalize();
            }
        }
        if k + 1 < nodes.len() && nodes[k].surface_after == 0.0 {
            let d = nodes[k + 1].position - nodes[k].position;
            if d.norm() > 0.0 {
                f += d.normalize();
            }
        }
        ext.push((nodes[k].segment, Force::at_point(f, nodes[k].position)));
        if let Some(PointKind::Moving { components }) = nodes[k].point.map(|i| &path.points[i].kind)
        {
            let poses = sk.poses(q).unwrap_or_else(|e| panic!("{e}"));
            let rot = sk.segment_pose(&poses, nodes[k].segment).rotation;
            for (axis, comp) in components.iter().enumerate() {
                if let Some((c, fun)) = comp {
                    let mut d = Vec3::zeros();
                    d[axis] = fun.eval(q[c.index()]).1;
                    moving[c.index()] += f.dot(&(rot * d));
                }
            }
        }
    }
    let zero = vec![0.0; n];
    let tau = sk
        .inverse_dynamics(q, &zero, &zero, &Vec3::zeros(), &ext)
        .unwrap_or_else(|e| panic!("{e}"));
    tau.iter().zip(&moving).map(|(t, m)| -t + m).collect()
}

fn check_three_ways(path: &Path, sk: &Skeleton, q: &[Real], tol: Real) {
    let poses = sk.poses(q).unwrap_or_else(|e| panic!("{e}"));
    let state = path
        .evaluate(sk, &poses, None)
        .unwrap_or_else(|e| panic!("{e}"));
    let r = path.moment_arms(sk, &poses, &state);
    let vw = virtual_work(path, sk, q, &state);
    for c in 0..sk.n_coordinates() {
        let h = 1e-6;
        let (mut qp, mut qm) = (q.to_vec(), q.to_vec());
        qp[c] += h;
        qm[c] -= h;
        let fd = -(length(path, sk, &qp) - length(path, sk, &qm)) / (2.0 * h);
        assert!(
            (r[c] - fd).abs() < tol,
            "coordinate {c}: analytic {} vs finite difference {fd}",
            r[c]
        );
        assert!(
            (r[c] - vw[c]).abs() < 1e-12,
            "coordinate {c}: analytic {} vs virtual work {}",
            r[c],
            vw[c]
        );
    }
}

/// Via, moving and conditional points: the three agree to 1e-9 m (finite
/// differences with step 1e-6 rad have truncation error ~1e-13 m and
/// round-off ~1e-11 m); the conditional point's switch is kept away from.
#[test]
fn moment_arms_agree_three_ways_for_via_and_moving_points() {
    let sk = finger();
    let path = flexor();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for _ in 0..50 {
        let mut q: Vec<Real> = (0..4).map(|_| rng.random_range(-0.5..1.5)).collect();
        if (q[3] - 0.3).abs() < 1e-3 {
            q[3] += 0.01;
        }
        check_three_ways(&path, &sk, &q, 1e-9);
    }
}

/// An extensor tendon over a cylinder on the joint axis (dorsal side) has a
/// moment arm of minus the radius while it wraps, whatever the angle.
#[test]
fn pulley_on_the_joint_axis_has_moment_arm_equal_to_its_radius() {
    let sk = finger();
    let r = 0.007;
    // cylinder about the PIP flexion axis (the middle segment's Z at its origin)
    let cyl = Obstacle {
        name: "pip_pulley".into(),
        segment: SegmentIndex(2),
        frame: Iso3::identity(),
        shape: Shape::Cylinder {
            radius: r,
            half_length: None,
        },
        hint: Some(Vec3::new(-1.0, 0.0, 0.0)),
        skip_when_end_inside: false,
    };
    let path = Path {
        name: "extensor".into(),
        points: vec![point(1, -0.008, -0.025, 0.0), point(2, -0.008, -0.015, 0.0)],
        obstacles: vec![PathObstacle {
            obstacle: cyl,
            after: 0,
        }],
    };
    for pip in [0.3, 0.9, 1.5, 1.9] {
        let q = vec![0.3, 0.0, pip, 0.2];
        let poses = sk.poses(&q).unwrap_or_else(|e| panic!("{e}"));
        let state = path
            .evaluate(&sk, &poses, None)
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(state.contacts[0].in_contact, "wraps at PIP {pip}");
        let m = path.moment_arms(&sk, &poses, &state);
        assert!(
            (m[2] + r).abs() < 1e-12,
            "PIP {pip}: moment arm {} vs −radius {r}",
            m[2]
        );
        check_three_ways(&path, &sk, &q, 1e-9);
    }
}

/// Reversing the path (origin ↔ insertion) gives the same length.
#[test]
fn swapping_origin_and_insertion_gives_the_same_length() {
    let sk = finger();
    let mut path = flexor();
    path.points.retain(|p| matches!(p.kind, PointKind::Fixed));
    let mut rev = path.clone();
    rev.points.reverse();
    let q = vec![0.4, 0.1, 0.8, 0.5];
    assert!((length(&path, &sk, &q) - length(&rev, &sk, &q)).abs() < 1e-15);
}

/// The lumbrical's origin is the FDP material point at a fixed path length
/// from the FDP insertion: flexing a joint distal to it moves it along the
/// FDP by exactly the FDP length change distal to it, and its Jacobian
/// equals finite differences of its position.
#[test]
fn lumbrical_origin_slides_with_the_fdp_excursion() {
    let sk = finger();
    let mut fdp = flexor();
    fdp.points.retain(|p| matches!(p.kind, PointKind::Fixed));
    // the origin 20 mm proximal of MCP-level via point on the metacarpal stretch
    let q0 = vec![0.2, 0.0, 0.3, 0.3];
    let poses0 = sk.poses(&q0).unwrap_or_else(|e| panic!("{e}"));
    let s0 = fdp
        .evaluate(&sk, &poses0, None)
        .unwrap_or_else(|e| panic!("{e}"));
    let distal = s0.length - 0.03; // 30 mm distal of the FDP origin
    let x0 = tendon_point(&fdp, &sk, &poses0, &s0, distal).unwrap_or_else(|e| panic!("{e}"));
    assert!(x0.exact);
    // flex PIP and DIP (distal to the origin): the origin moves along the
    // metacarpal stretch by the FDP length change
    let q1 = vec![0.2, 0.0, 0.9, 0.7];
    let poses1 = sk.poses(&q1).unwrap_or_else(|e| panic!("{e}"));
    let s1 = fdp
        .evaluate(&sk, &poses1, None)
        .unwrap_or_else(|e| panic!("{e}"));
    let x1 = tendon_point(&fdp, &sk, &poses1, &s1, distal).unwrap_or_else(|e| panic!("{e}"));
    // the FDP shortens as the finger flexes: its origin-side material point
    // moves proximally (towards the FDP origin) by the shortening
    let moved = x1.position - x0.position;
    let excursion = s1.length - s0.length;
    assert!(excursion < -1e-3, "flexion shortens the FDP: {excursion}");
    assert!(
        (moved.norm() + excursion).abs() < 1e-15,
        "moved {} vs FDP excursion {excursion}",
        moved.norm()
    );
    let towards_origin = s1.nodes[0].position - x1.position;
    assert!(
        moved.dot(&towards_origin) > 0.0,
        "moves towards the FDP origin"
    );
    // Jacobian against central differences (1e-9 m/rad)
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    for _ in 0..20 {
        let q: Vec<Real> = (0..4).map(|_| rng.random_range(0.0..1.2)).collect();
        let poses = sk.poses(&q).unwrap_or_else(|e| panic!("{e}"));
        let st = fdp
            .evaluate(&sk, &poses, None)
            .unwrap_or_else(|e| panic!("{e}"));
        let tp = tendon_point(&fdp, &sk, &poses, &st, distal).unwrap_or_else(|e| panic!("{e}"));
        for c in 0..4 {
            let at = |dq: Real| {
                let mut q2 = q.clone();
                q2[c] += dq;
                let p = sk.poses(&q2).unwrap_or_else(|e| panic!("{e}"));
                let s = fdp
                    .evaluate(&sk, &p, None)
                    .unwrap_or_else(|e| panic!("{e}"));
                tendon_point(&fdp, &sk, &p, &s, distal)
                    .unwrap_or_else(|e| panic!("{e}"))
                    .position
            };
            let h = 1e-6;
            let fd = (at(h) - at(-h)) / (2.0 * h);
            let an = Vec3::new(
                tp.jacobian[(0, c)],
                tp.jacobian[(1, c)],
                tp.jacobian[(2, c)],
            );
            assert!((fd - an).norm() < 1e-9, "coordinate {c}: {fd:?} vs {an:?}");
        }
    }
}

/// A lumbrical from the FDP material point to the proximal phalanx: its
/// analytic moment arms (including the origin's sliding on the FDP) equal
/// central differences of its length to 1e-9 m, at every coordinate,
/// including those distal to its insertion that it crosses only through
/// the FDP.
#[test]
fn lumbrical_moment_arms_include_the_sliding_origin() {
    let sk = finger();
    let mut fdp = flexor();
    fdp.points.retain(|p| matches!(p.kind, PointKind::Fixed));
    let lu = Path {
        name: "LU".into(),
        points: vec![point(0, 0.008, -0.04, 0.0), point(1, 0.0, -0.01, 0.007)],
        obstacles: vec![],
    };
    let q0 = vec![0.2, 0.0, 0.3, 0.3];
    let p0 = sk.poses(&q0).unwrap_or_else(|e| panic!("{e}"));
    let distal = fdp
        .evaluate(&sk, &p0, None)
        .unwrap_or_else(|e| panic!("{e}"))
        .length
        - 0.03;
    let lu_length = |q: &[Real]| {
        let p = sk.poses(q).unwrap_or_else(|e| panic!("{e}"));
        let hs = fdp
            .evaluate(&sk, &p, None)
            .unwrap_or_else(|e| panic!("{e}"));
        let tp = tendon_point(&fdp, &sk, &p, &hs, distal).unwrap_or_else(|e| panic!("{e}"));
        lu.evaluate_from(&sk, &p, Some(tp.position), None)
            .unwrap_or_else(|e| panic!("{e}"))
            .length
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(8);
    for _ in 0..20 {
        let q: Vec<Real> = (0..4).map(|_| rng.random_range(0.0..1.2)).collect();
        let p = sk.poses(&q).unwrap_or_else(|e| panic!("{e}"));
        let hs = fdp
            .evaluate(&sk, &p, None)
            .unwrap_or_else(|e| panic!("{e}"));
        let tp = tendon_point(&fdp, &sk, &p, &hs, distal).unwrap_or_else(|e| panic!("{e}"));
        let st = lu
            .evaluate_from(&sk, &p, Some(tp.position), None)
            .unwrap_or_else(|e| panic!("{e}"));
        let r: Vec<Real> = lu
            .length_gradient_from(&sk, &p, &st, Some(&tp.jacobian))
            .iter()
            .map(|g| -g)
            .collect();
        for c in 0..4 {
            let h = 1e-6;
            let (mut qp, mut qm) = (q.clone(), q.clone());
            qp[c] += h;
            qm[c] -= h;
            let fd = -(lu_length(&qp) - lu_length(&qm)) / (2.0 * h);
            assert!((r[c] - fd).abs() < 1e-9, "coordinate {c}: {} vs {fd}", r[c]);
        }
        // the DIP is distal to the lumbrical's insertion: it acts there only
        // through the FDP, and pulling the FDP distally lengthens the lumbrical
        assert!(
            r[3].abs() > 1e-4,
            "lumbrical has a DIP moment arm through the FDP: {}",
            r[3]
        );
    }
}

/// A tendon over a torus on the proximal phalanx that touches it twice
/// (over the tube, across the hole, over the tube again): everything from
/// the first enter to the last exit moves with the torus, so the envelope
/// formula of `moment_arms` still holds; it agrees with central finite
/// differences of the length and with virtual work.
#[test]
fn double_torus_contact_moment_arms_agree_three_ways() {
    let sk = finger();
    let q0 = vec![0.3, 0.05, 0.4, 0.2];
    let poses = sk.poses(&q0).unwrap_or_else(|e| panic!("{e}"));
    // torus frame in the proximal segment: centre 20 mm down the bone, axis
    // along the segment's X
    let frame = pose(Vec3::new(0.0, -0.02, 0.0), rotation_xyz([0.0, 1.5, 0.2]));
    let torus_world = sk.segment_pose(&poses, SegmentIndex(1)) * frame;
    // the end points in the torus frame (a double contact there), then in
    // their own segments' frames
    let mm = 1e-3;
    let local = |seg: usize, x: Vec3| {
        let w = torus_world.transform_point(&nalgebra::Point3::from(x));
        let p = sk
            .segment_pose(&poses, SegmentIndex(seg))
            .inverse_transform_point(&w)
            .coords;
        point(seg, p.x, p.y, p.z)
    };
    let obstacle = Obstacle {
        name: "torus".into(),
        segment: SegmentIndex(1),
        frame,
        shape: Shape::Torus {
            ring_radius: 7.5 * mm,
            tube_radius: 3.5 * mm,
            through: false,
        },
        hint: None,
        skip_when_end_inside: false,
    };
    let path = Path {
        name: "double".into(),
        points: vec![
            local(0, Vec3::new(-8.0, 16.9, 1.0) * mm),
            local(2, Vec3::new(4.1, -10.9, 0.5) * mm),
        ],
        obstacles: vec![PathObstacle { obstacle, after: 0 }],
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for k in 0..6 {
        let q: Vec<Real> = if k == 0 {
            q0.clone()
        } else {
            q0.iter()
                .map(|x| x + rng.random_range(-0.02..0.02))
                .collect()
        };
        let poses = sk.poses(&q).unwrap_or_else(|e| panic!("{e}"));
        let state = path
            .evaluate(&sk, &poses, None)
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(state.contacts[0].in_contact);
        // a double contact: the wrap's stretch enter → exit is longer than
        // its first geodesic (`warm.params[3]`)
        let tw = sk.segment_pose(&poses, SegmentIndex(1)) * frame;
        let end = |p: &PathPoint| {
            let w = sk.segment_pose(&poses, p.segment) * nalgebra::Point3::from(p.position);
            tw.inverse_transform_point(&w).coords
        };
        let w = wrap_torus(
            7.5 * mm,
            3.5 * mm,
            false,
            &WrapQuery {
                a: end(&path.points[0]),
                b: end(&path.points[1]),
                hint: None,
                warm: None,
            },
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert!(w.surface_length > 1.5 * w.warm.params[3], "touches twice");
        let m = path.moment_arms(&sk, &poses, &state);
        assert!(m.iter().any(|x| x.abs() > 1e-4), "{m:?}");
        check_three_ways(&path, &sk, &q, 1e-9);
    }
}
