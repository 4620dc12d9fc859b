//! Passive mechanisms against independent references: a bushing whose
//! moments and forces are linear in the deflection has the potential
//! V = ½ Σ kᵢθᵢ² + ½ Σ cᵢδᵢ², so its generalised forces must equal −∂V/∂q
//! by central differences; a coordinate-limit force must match its closed
//! form; damping must be linear in q̇.

use digitus_math::function::Function;
use digitus_math::{Iso3, Real, Vec3, pose, rotation_xyz, xyz_angles};
use digitus_model::{
    Bushing, CoordinateLimit, Mechanism, MechanismKind, Model, SegmentFrame, hand,
};

fn bushing() -> Bushing {
    let lin = |k: Real| {
        Some(Function::Linear {
            slope: k,
            intercept: 0.0,
        })
    };
    Bushing {
        name: "test".into(),
        frame1: SegmentFrame {
            segment: "metacarpal2".into(),
            frame: pose(
                Vec3::new(0.003, -0.05, 0.002),
                rotation_xyz([0.2, -0.3, 0.4]),
            ),
        },
        frame2: SegmentFrame {
            segment: "middle2".into(),
            frame: pose(
                Vec3::new(-0.002, 0.004, 0.001),
                rotation_xyz([-0.1, 0.5, 0.2]),
            ),
        },
        moment: [lin(0.3), lin(0.2), lin(0.5)],
        force: [lin(40.0), lin(70.0), lin(20.0)],
        rotational_damping: Vec3::new(0.01, 0.02, 0.03),
        translational_damping: Vec3::new(1.0, 2.0, 3.0),
    }
}

/// The hand with only `mechanisms` (couplers too, when asked).
fn model(keep_couplers: bool, extra: MechanismKind) -> Model {
    let mut m = hand::default_hand();
    m.mechanisms
        .retain(|k| keep_couplers && matches!(k.kind, MechanismKind::CoordinateCoupling(_)));
    m.mechanisms.push(Mechanism {
        name: "passive".into(),
        enabled: true,
        kind: extra,
    });
    m
}

/// The bushing's potential from first principles: relative pose of the two
/// frames, body-fixed XYZ angles and the origin offset in frame 1.
fn potential(m: &Model, q: &[Real]) -> Real {
    let c = m.compile().unwrap_or_else(|e| panic!("{e}"));
    let sk = &c.skeleton;
    let poses = sk.poses(q).unwrap_or_else(|e| panic!("{e}"));
    let b = bushing();
    let g = |f: &SegmentFrame| -> Iso3 {
        let s = sk.segment(&f.segment).unwrap_or_else(|| panic!("segment"));
        sk.segment_pose(&poses, s) * f.frame
    };
    let rel = g(&b.frame1).inverse() * g(&b.frame2);
    let th = xyz_angles(&rel.rotation.to_rotation_matrix());
    let d = rel.translation.vector;
    let (k, c) = ([0.3, 0.2, 0.5], [40.0, 70.0, 20.0]);
    (0..3)
        .map(|i| 0.5 * k[i] * th[i] * th[i] + 0.5 * c[i] * d[i] * d[i])
        .sum()
}

fn posture(m: &Model) -> Vec<Real> {
    let c = m.compile().unwrap_or_else(|e| panic!("{e}"));
    let sk = &c.skeleton;
    let mut q = sk.default_q();
    for (name, v) in [
        ("mcp2_flex", 0.6),
        ("mcp2_abd", 0.15),
        ("pip2_flex", 0.9),
        ("wrist_flex", 0.2),
    ] {
        q[sk.coordinate(name)
            .unwrap_or_else(|| panic!("{name}"))
            .index()] = v;
    }
    sk.apply_couplers(&mut q);
    q
}

#[test]
fn bushing_forces_are_the_negative_gradient_of_its_potential() {
    let m = model(false, MechanismKind::Bushing(vec![bushing()]));
    let c = m.compile().unwrap_or_else(|e| panic!("{e}"));
    let q = posture(&m);
    let zero = vec![0.0; q.len()];
    let tau = c
        .passive_forces(&q, &zero)
        .unwrap_or_else(|e| panic!("{e}"));
    let h = 1e-6;
    let mut nonzero = 0;
    for i in 0..q.len() {
        let (mut qp, mut qm) = (q.clone(), q.clone());
        qp[i] += h;
        qm[i] -= h;
        let fd = -(potential(&m, &qp) - potential(&m, &qm)) / (2.0 * h);
        assert!(
            (tau[i] - fd).abs() < 1e-7 * (1.0 + fd.abs()),
            "coordinate {i}: {} vs finite difference {fd}",
            tau[i]
        );
        if fd.abs() > 1e-6 {
            nonzero += 1;
        }
    }
    // the bushing spans the MCP (2 coordinates) and the PIP, and nothing else
    assert_eq!(nonzero, 3);
}

#[test]
fn bushing_forces_fold_onto_the_independent_coordinate_of_a_coupler() {
    let m = model(true, MechanismKind::Bushing(vec![bushing()]));
    let c = m.compile().unwrap_or_else(|e| panic!("{e}"));
    let sk = &c.skeleton;
    let q = posture(&m);
    let zero = vec![0.0; q.len()];
    let tau = c
        .passive_forces(&q, &zero)
        .unwrap_or_else(|e| panic!("{e}"));
    // the finger rhythm drives dip2 from pip2; the bushing ends on middle2,
    // proximal of the DIP, so only the PIP's own term appears; check that
    // the total derivative along the coupler matches anyway
    let pip = sk
        .coordinate("pip2_flex")
        .unwrap_or_else(|| panic!("pip"))
        .index();
    let h = 1e-6;
    let v = |x: Real| {
        let mut qq = q.clone();
        qq[pip] = x;
        sk.apply_couplers(&mut qq);
        potential(&m, &qq)
    };
    let fd = -(v(q[pip] + h) - v(q[pip] - h)) / (2.0 * h);
    assert!(
        (tau[pip] - fd).abs() < 1e-7 * (1.0 + fd.abs()),
        "{} vs {fd}",
        tau[pip]
    );
}

#[test]
fn bushing_damping_is_linear_in_velocity() {
    let mut b = bushing();
    b.moment = [None, None, None];
    b.force = [None, None, None];
    let m = model(false, MechanismKind::Bushing(vec![b]));
    let c = m.compile().unwrap_or_else(|e| panic!("{e}"));
    let q = posture(&m);
    let n = q.len();
    let v1: Vec<Real> = (0..n).map(|i| (i as Real * 0.37).sin()).collect();
    let v2: Vec<Real> = (0..n).map(|i| (i as Real * 0.91).cos()).collect();
    let sum: Vec<Real> = v1.iter().zip(&v2).map(|(a, b)| 2.0 * a - 3.0 * b).collect();
    let f = |v: &[Real]| c.passive_forces(&q, v).unwrap_or_else(|e| panic!("{e}"));
    let (t1, t2, ts) = (f(&v1), f(&v2), f(&sum));
    let mut power = 0.0;
    for i in 0..n {
        assert!((ts[i] - (2.0 * t1[i] - 3.0 * t2[i])).abs() < 1e-12);
        power += t1[i] * v1[i];
    }
    // damping dissipates: Q·q̇ ≤ 0
    assert!(power < 0.0, "{power}");
}

#[test]
fn coordinate_limit_in_a_model_pushes_back_into_range() {
    let lim = CoordinateLimit {
        coordinate: "mcp2_flex".into(),
        range: [-0.3, 1.2],
        stiffness: [5.0, 8.0],
        damping: 0.1,
        transition: 0.05,
    };
    let m = model(false, MechanismKind::CoordinateLimit(vec![lim]));
    let c = m.compile().unwrap_or_else(|e| panic!("{e}"));
    let i = c
        .coordinate("mcp2_flex")
        .unwrap_or_else(|e| panic!("{e}"))
        .index();
    let mut q = c.skeleton.default_q();
    let zero = vec![0.0; q.len()];
    q[i] = 1.5;
    let tau = c
        .passive_forces(&q, &zero)
        .unwrap_or_else(|e| panic!("{e}"));
    assert!((tau[i] - (-8.0 * 0.3)).abs() < 1e-12, "{}", tau[i]);
    assert!(tau.iter().enumerate().all(|(k, t)| k == i || *t == 0.0));
    q[i] = 0.5;
    let tau = c
        .passive_forces(&q, &zero)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(tau[i], 0.0);
}
