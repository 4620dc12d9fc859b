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
    let mut m = hand::skeleton();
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

/// A flexor and an extensor of the index finger from the forearm to the
/// middle phalanx, with passive Millard models.
fn hand_with_extrinsics(mp: digitus_model::MusclePassive) -> Model {
    use digitus_model::muscle::{MuscleDef, PointDef, PointDefKind};
    use digitus_muscle::{Activation, HillModel, MuscleTendon};
    let mut m = model(false, MechanismKind::MusclePassive(mp));
    let p = |seg: &str, x: f64, y: f64| PointDef {
        segment: seg.into(),
        position: Vec3::new(x, y, 0.0),
        kind: PointDefKind::Fixed,
    };
    for (name, side, ls) in [("FLEX", 1.0, 0.20), ("EXT", -1.0, 0.21)] {
        m.muscles.push(MuscleDef {
            name: name.into(),
            points: vec![
                p("forearm", 0.008 * side, 0.20),
                p("forearm", 0.010 * side, 0.02),
                p("metacarpal2", 0.010 * side, -0.02),
                p("metacarpal2", 0.009 * side, -0.060),
                p("proximal2", 0.007 * side, -0.01),
                p("middle2", 0.005 * side, -0.005),
            ],
            wraps: vec![],
            origin_on: None,
            hill: Some(MuscleTendon {
                max_isometric_force: 80.0,
                optimal_fiber_length: 0.07,
                tendon_slack_length: ls,
                pennation_at_optimal: 0.1,
                max_contraction_velocity: 10.0,
                activation: Activation {
                    minimum: 0.0,
                    ..Activation::default()
                },
                model: HillModel::Millard2012(Default::default()),
            }),
        });
    }
    m
}

/// The passive muscle torques are the negative gradient of the muscles'
/// elastic energy V = Σ ∫ Fᵀ(L) dL times the mechanism's scale (Simpson quadrature of the tendon force
/// over the muscle-tendon length), by central differences in q.
#[test]
fn muscle_passive_torques_are_the_gradient_of_their_elastic_energy() {
    // the mechanism's torque scale s multiplies the energy: τ = −s ∂V/∂q
    let scale = 1.6;
    let m = hand_with_extrinsics(digitus_model::MusclePassive {
        scale,
        muscles: vec![],
        length_dependent: true,
        reference: vec![],
    });
    let c = m.compile().unwrap_or_else(|e| panic!("{e}"));
    let sk = &c.skeleton;
    let units: Vec<digitus_muscle::HillMuscle> = c
        .muscles
        .iter()
        .map(|mu| {
            digitus_muscle::HillMuscle::new(mu.hill.as_ref().unwrap_or_else(|| panic!()))
                .unwrap_or_else(|e| panic!("{e}"))
        })
        .collect();
    let energy = |q: &[f64]| -> f64 {
        let poses = sk.poses(q).unwrap_or_else(|e| panic!("{e}"));
        (0..c.muscles.len())
            .map(|i| {
                let l = c
                    .muscle_geometry(&poses, i)
                    .unwrap_or_else(|e| panic!("{e}"))
                    .length;
                let f = |x: f64| {
                    units[i]
                        .equilibrium(x, 0.0)
                        .unwrap_or_else(|e| panic!("{e}"))
                        .tendon_force
                };
                let a = 0.25; // below every slack length + fibre: no force
                let n = 400;
                let h = (l - a) / n as f64;
                (0..=n)
                    .map(|k| {
                        let w = if k == 0 || k == n {
                            1.0
                        } else if k % 2 == 1 {
                            4.0
                        } else {
                            2.0
                        };
                        w * f(a + h * k as f64)
                    })
                    .sum::<f64>()
                    * h
                    / 3.0
            })
            .sum()
    };
    let mut q = sk.default_q();
    let set = |q: &mut Vec<f64>, n: &str, v: f64| {
        q[sk.coordinate(n).unwrap_or_else(|| panic!("{n}")).index()] = v
    };
    set(&mut q, "wrist_flex", -0.8);
    set(&mut q, "mcp2_flex", 0.9);
    set(&mut q, "pip2_flex", 0.6);
    let zero = vec![0.0; q.len()];
    let tau = c
        .passive_forces(&q, &zero)
        .unwrap_or_else(|e| panic!("{e}"));
    let h = 1e-5;
    for name in ["wrist_flex", "mcp2_flex", "pip2_flex", "mcp2_abd"] {
        let k = sk.coordinate(name).unwrap_or_else(|| panic!()).index();
        let (mut qp, mut qm) = (q.clone(), q.clone());
        qp[k] += h;
        qm[k] -= h;
        let fd = -scale * (energy(&qp) - energy(&qm)) / (2.0 * h);
        assert!(
            (tau[k] - fd).abs() < 1e-5 + 1e-4 * fd.abs(),
            "{name}: {} vs {fd}",
            tau[k]
        );
    }
    // the flexor is stretched by wrist extension and MCP extension:
    // a flexion torque at the MCP
    let k = sk
        .coordinate("mcp2_flex")
        .unwrap_or_else(|| panic!())
        .index();
    assert!(tau[k].abs() > 1e-3, "{}", tau[k]);
}

/// With the length dependence off, each joint's torque is its curve at
/// the reference posture: equal to the length-dependent torque there, and
/// no longer changed by the wrist.
#[test]
fn single_joint_replacement_matches_at_the_reference_and_ignores_the_wrist() {
    let dependent = hand_with_extrinsics(digitus_model::MusclePassive {
        scale: 1.0,
        muscles: vec!["FLEX".into(), "EXT".into()],
        length_dependent: true,
        reference: vec![],
    })
    .compile()
    .unwrap_or_else(|e| panic!("{e}"));
    let single = hand_with_extrinsics(digitus_model::MusclePassive {
        scale: 1.0,
        muscles: vec!["FLEX".into(), "EXT".into()],
        length_dependent: false,
        reference: vec![("wrist_flex".into(), 0.0)],
    })
    .compile()
    .unwrap_or_else(|e| panic!("{e}"));
    let sk = &dependent.skeleton;
    let mcp = sk
        .coordinate("mcp2_flex")
        .unwrap_or_else(|| panic!())
        .index();
    let wrist = sk
        .coordinate("wrist_flex")
        .unwrap_or_else(|| panic!())
        .index();
    let zero = vec![0.0; sk.n_coordinates()];
    for angle in [-0.3, 0.2, 0.7, 1.2] {
        let mut q = sk.default_q();
        q[mcp] = angle;
        let a = dependent
            .passive_forces(&q, &zero)
            .unwrap_or_else(|e| panic!("{e}"));
        let b = single
            .passive_forces(&q, &zero)
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(
            (a[mcp] - b[mcp]).abs() < 1e-4 * (1.0 + a[mcp].abs()),
            "{angle}: {} vs {}",
            a[mcp],
            b[mcp]
        );
        q[wrist] = -0.9;
        let a2 = dependent
            .passive_forces(&q, &zero)
            .unwrap_or_else(|e| panic!("{e}"));
        let b2 = single
            .passive_forces(&q, &zero)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(b2[mcp], b[mcp]);
        // the wrist is the reference coordinate: it gets no replacement torque
        assert_eq!(b2[wrist], 0.0);
        if angle > 0.5 {
            assert!(
                (a2[mcp] - a[mcp]).abs() > 1e-3,
                "the wrist changes the length-dependent torque"
            );
        }
    }
}

/// τ = k₁(e^(−k₂(q − q₁)) − 1) − k₃(e^(k₄(q − q₂)) − 1) − c q̇ at sample points.
#[test]
fn joint_exponential_closed_form() {
    let j = digitus_model::JointExponential {
        coordinate: "pip2_flex".into(),
        extension: [0.01, 8.0, 0.1],
        flexion: [0.02, 6.0, 1.5],
        damping: 0.002,
    };
    let m = model(false, MechanismKind::JointExponential(vec![j]));
    let c = m.compile().unwrap_or_else(|e| panic!("{e}"));
    let k = c
        .coordinate("pip2_flex")
        .unwrap_or_else(|e| panic!("{e}"))
        .index();
    let mut q = c.skeleton.default_q();
    let mut u = vec![0.0; q.len()];
    q[k] = 0.5;
    u[k] = 1.5;
    let t = c.passive_forces(&q, &u).unwrap_or_else(|e| panic!("{e}"))[k];
    let expected =
        0.01 * ((-8.0f64 * 0.4).exp() - 1.0) - 0.02 * ((6.0f64 * (0.5 - 1.5)).exp() - 1.0) - 0.003;
    assert!((t - expected).abs() < 1e-15, "{t} vs {expected}");
}
