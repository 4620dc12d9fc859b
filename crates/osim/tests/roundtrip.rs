//! Export to .osim and import again: the same mechanics.
//!
//! The reference is the original model's own evaluation: segment poses,
//! mass properties, passive forces, gravity, muscle lengths and moment arms
//! of the re-imported model must equal those of the model that was
//! exported, at random postures within the coordinate ranges.

use digitus_body::{AxisMotion, MassProperties, MassSpec};
use digitus_math::function::{Function, Spline};
use digitus_math::{Iso3, Real, Vec3, pose, rotation_xyz};
use digitus_model::muscle::{MuscleDef, ObstacleDef, PointDef, PointDefKind, TendonOrigin};
use digitus_model::{
    Bushing, CompiledModel, CoordinateLimit, Mechanism, MechanismKind, Model, SegmentFrame, hand,
};
use digitus_muscle::{HillModel, Millard2012, MuscleTendon, Schutte1993, Thelen2003};
use digitus_osim::{ExportItem, export, import};
use digitus_path::Shape;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn round_trip(m: &Model) -> (Vec<ExportItem>, Model) {
    let e = export(m).unwrap_or_else(|err| panic!("export: {err}"));
    let back = import(&e.xml, None).unwrap_or_else(|err| panic!("re-import: {err}\n{}", e.xml));
    (e.report, back.model)
}

/// Largest differences over the compared postures.
#[derive(Debug, Default)]
struct Diff {
    postures: usize,
    position: Real,
    rotation: Real,
    passive: Real,
    length: Real,
    moment_arm: Real,
    /// Muscle evaluations compared, and those the original model failed.
    evaluated: usize,
    failed: usize,
    /// Wraps in contact in those evaluations.
    contacts: usize,
}

/// A posture of `a` uniform within the ranges, and the same posture as a
/// vector of `b`'s coordinates (matched by name).
fn posture(rng: &mut ChaCha8Rng, a: &CompiledModel, b: &CompiledModel) -> (Vec<Real>, Vec<Real>) {
    let sa = &a.skeleton;
    let mut qa: Vec<Real> = sa
        .coordinates()
        .iter()
        .map(|c| {
            if c.range[1] > c.range[0] {
                rng.random_range(c.range[0]..=c.range[1])
            } else {
                c.range[0]
            }
        })
        .collect();
    sa.apply_couplers(&mut qa);
    (qa.clone(), to_b(a, b, &qa))
}

fn to_b(a: &CompiledModel, b: &CompiledModel, va: &[Real]) -> Vec<Real> {
    let sb = &b.skeleton;
    let mut vb = sb.default_q();
    vb.iter_mut().for_each(|x| *x = 0.0);
    for (i, c) in a.skeleton.coordinates().iter().enumerate() {
        let j = sb
            .coordinate(&c.name)
            .unwrap_or_else(|| panic!("coordinate {} lost", c.name));
        vb[j.index()] = va[i];
    }
    vb
}

fn compare(a: &CompiledModel, b: &CompiledModel, n: usize, seed: u64) -> Diff {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut d = Diff::default();
    let (sa, sb) = (&a.skeleton, &b.skeleton);
    let coord_b: Vec<usize> = sa
        .coordinates()
        .iter()
        .map(|c| {
            sb.coordinate(&c.name)
                .map(|i| i.index())
                .unwrap_or(usize::MAX)
        })
        .collect();
    for _ in 0..n {
        let (qa, qb) = posture(&mut rng, a, b);
        let (pa, pb) = (
            sa.poses(&qa).expect("poses of the original"),
            sb.poses(&qb).expect("poses of the re-import"),
        );
        for (i, s) in sa.segments().iter().enumerate() {
            let j = sb
                .segment(&s.name)
                .unwrap_or_else(|| panic!("segment {} lost", s.name));
            let (xa, xb) = (
                sa.segment_pose(&pa, digitus_body::SegmentIndex(i)),
                sb.segment_pose(&pb, j),
            );
            d.position = d
                .position
                .max((xa.translation.vector - xb.translation.vector).norm());
            d.rotation = d.rotation.max(xa.rotation.angle_to(&xb.rotation));
        }
        let qdot_a: Vec<Real> = qa.iter().map(|_| rng.random_range(-3.0..3.0)).collect();
        let qdot_b = to_b(a, b, &qdot_a);
        let (fa, fb) = (
            a.passive_forces(&qa, &qdot_a).expect("passive forces"),
            b.passive_forces(&qb, &qdot_b).expect("passive forces"),
        );
        for (i, f) in fa.iter().enumerate() {
            d.passive = d.passive.max((f - fb[coord_b[i]]).abs());
        }
        for (i, m) in a.muscles.iter().enumerate() {
            let Ok(j) = b.muscle(&m.name) else { continue };
            let Ok(ga) = a.muscle_geometry(&pa, i) else {
                d.failed += 1;
                continue;
            };
            let gb = b.muscle_geometry(&pb, j).unwrap_or_else(|e| {
                panic!("{}: the original evaluates, the re-import not: {e}", m.name)
            });
            d.evaluated += 1;
            d.contacts += ga.state.contacts.iter().filter(|c| c.in_contact).count();
            d.length = d.length.max((ga.length - gb.length).abs());
            for (k, r) in ga.moment_arms.iter().enumerate() {
                d.moment_arm = d.moment_arm.max((r - gb.moment_arms[coord_b[k]]).abs());
            }
        }
        d.postures += 1;
    }
    d
}

fn rel(a: &MassProperties, b: &MassProperties) -> Real {
    let scale = a.mass.abs().max(1e-300);
    let iscale = a.inertia.norm().max(1e-300);
    let cscale = a.com.norm().max(1e-3);
    ((a.mass - b.mass).abs() / scale)
        .max((a.com - b.com).norm() / cscale)
        .max((a.inertia - b.inertia).norm() / iscale)
}

/// Same coordinates, masses, gravity and mechanisms (by name); a
/// `wrapping` mechanism is not written but its paths are: the muscles a
/// switched-off one lists (all if it lists none) come back without wraps.
fn assert_same_structure(m: &Model, back: &Model) {
    for c in &m.skeleton.coordinates {
        let d = back
            .skeleton
            .coordinates
            .iter()
            .find(|d| d.name == c.name)
            .unwrap_or_else(|| panic!("coordinate {} lost", c.name));
        assert_eq!(c, d, "coordinate {}", c.name);
    }
    assert_eq!(
        m.skeleton.coordinates.len(),
        back.skeleton.coordinates.len()
    );
    for s in &m.skeleton.segments {
        let t = back
            .skeleton
            .segments
            .iter()
            .find(|t| t.name == s.name)
            .unwrap_or_else(|| panic!("segment {} lost", s.name));
        let (a, b) = (s.mass.properties(), t.mass.properties());
        assert!(rel(&a, &b) <= 1e-12, "segment {}: {a:?} vs {b:?}", s.name);
    }
    for l in &m.skeleton.landmarks {
        assert!(
            back.skeleton.landmarks.contains(l),
            "landmark {} lost",
            l.name
        );
    }
    let (ca, cb) = (
        m.compile().expect("compiles"),
        back.compile().expect("compiles"),
    );
    assert_eq!(ca.gravity, cb.gravity);
    for mech in &m.mechanisms {
        let other = back.mechanism(&mech.name);
        match &mech.kind {
            MechanismKind::Gravity(_) | MechanismKind::Wrapping(_) => {}
            kind => {
                let other = other.unwrap_or_else(|| panic!("mechanism {} lost", mech.name));
                assert_eq!(other.enabled, mech.enabled, "mechanism {}", mech.name);
                match (kind, &other.kind) {
                    // limits pass through OpenSim's degrees: equal to rounding
                    (MechanismKind::CoordinateLimit(x), MechanismKind::CoordinateLimit(y)) => {
                        assert_eq!(x.len(), y.len());
                        for (p, q) in x.iter().zip(y) {
                            assert_eq!(p.coordinate, q.coordinate);
                            let close =
                                |u: Real, v: Real| (u - v).abs() <= 1e-12 * u.abs().max(1.0);
                            assert!(close(p.range[0], q.range[0]) && close(p.range[1], q.range[1]));
                            assert!(
                                close(p.stiffness[0], q.stiffness[0])
                                    && close(p.stiffness[1], q.stiffness[1])
                            );
                            assert!(
                                close(p.damping, q.damping) && close(p.transition, q.transition)
                            );
                        }
                    }
                    // bushing frames pass through X-Y-Z angles
                    (MechanismKind::Bushing(x), MechanismKind::Bushing(y)) => {
                        assert_eq!(x.len(), y.len());
                        for (p, q) in x.iter().zip(y) {
                            assert_eq!(
                                (&p.name, &p.moment, &p.force),
                                (&q.name, &q.moment, &q.force)
                            );
                            for (f, g) in [(&p.frame1, &q.frame1), (&p.frame2, &q.frame2)] {
                                assert_eq!(f.segment, g.segment);
                                assert!(frame_diff(&f.frame, &g.frame) < 1e-14);
                            }
                        }
                    }
                    (x, y) => assert_eq!(x, y, "mechanism {}", mech.name),
                }
            }
        }
    }
    for mu in m.muscles.iter().filter(|mu| mu.origin_on.is_none()) {
        let other = back
            .muscles
            .iter()
            .find(|o| o.name == mu.name)
            .unwrap_or_else(|| panic!("muscle {} lost", mu.name));
        assert_eq!(mu.hill, other.hill, "muscle {}: Hill model", mu.name);
        assert_eq!(mu.points, other.points, "muscle {}: points", mu.name);
        let unwrapped = m.mechanisms.iter().any(|k| match &k.kind {
            MechanismKind::Wrapping(w) => {
                !k.enabled && (w.muscles.is_empty() || w.muscles.contains(&mu.name))
            }
            _ => false,
        });
        if unwrapped {
            assert!(other.wraps.is_empty(), "muscle {}: wraps", mu.name);
        } else {
            assert_eq!(mu.wraps, other.wraps, "muscle {}: wraps", mu.name);
        }
    }
    assert!(back.mechanism("wrapping").is_none());
}

fn frame_diff(a: &Iso3, b: &Iso3) -> Real {
    (a.translation.vector - b.translation.vector)
        .norm()
        .max(a.rotation.angle_to(&b.rotation))
}

fn check(d: &Diff) {
    eprintln!("{d:?}");
    assert!(d.position <= 1e-9 && d.rotation <= 1e-9, "{d:?}");
    assert!(d.passive <= 1e-9, "{d:?}");
    assert!(d.length <= 1e-9 && d.moment_arm <= 1e-9, "{d:?}");
}

/// The default hand without what OpenSim cannot hold: the lumbrical's
/// origin on the FDP tendon, and muscle passive forces switched off
/// (OpenSim's are always on).
fn exportable_default_hand() -> Model {
    let mut m = hand::default_hand();
    m.muscles.retain(|mu| mu.origin_on.is_none());
    m.set_enabled("muscle_passive", true).unwrap();
    // under the name the import gives OpenSim's muscle passive forces
    for k in &mut m.mechanisms {
        if let MechanismKind::MusclePassive(mp) = &mut k.kind {
            k.name = "osim_muscle_passive".into();
            // the single-joint reference posture matters only without
            // length dependence, which OpenSim cannot hold
            mp.reference.clear();
        }
    }
    m
}

#[test]
fn default_hand_round_trips() {
    let m = exportable_default_hand();
    let (report, back) = round_trip(&m);
    // solids become explicit values, the subject is left out: nothing that
    // changes the mechanics
    assert!(report.iter().all(|r| !r.mechanics), "{report:?}");
    assert!(report.iter().any(|r| r.element == "model"));
    assert_same_structure(&m, &back);
    let (a, b) = (m.compile().unwrap(), back.compile().unwrap());
    check(&compare(&a, &b, 100, 0x05e1_0001));
    // a second export of the re-import is the same text (a fixed point)
    let (_, again) = round_trip(&back);
    assert_eq!(
        export(&again).unwrap().xml,
        export(&back).unwrap().xml,
        "export of the re-import is stable"
    );
}

/// The default hand with its muscles over their via points only (the
/// `wrapping` mechanism off, seed 003's VIA): exported without PathWraps,
/// re-imported with the same lengths and moment arms, none of them
/// wrapping; with only EDC2 listed, the others keep their wraps.
#[test]
fn default_hand_without_wrapping_round_trips() {
    let mut m = exportable_default_hand();
    m.set_enabled("wrapping", false).unwrap();
    let e = export(&m).unwrap_or_else(|err| panic!("export: {err}"));
    assert!(e.report.iter().all(|r| !r.mechanics), "{:?}", e.report);
    assert!(!e.xml.contains("<PathWrap "), "no PathWrap written");
    // the obstacles themselves are still written
    assert!(e.xml.contains("<WrapCylinder "));
    let (_, back) = round_trip(&m);
    assert!(back.muscles.iter().all(|mu| mu.wraps.is_empty()));
    assert_same_structure(&m, &back);
    let (a, b) = (m.compile().unwrap(), back.compile().unwrap());
    let d = compare(&a, &b, 100, 0x05e1_0003);
    check(&d);
    assert_eq!(d.failed, 0);
    assert_eq!(d.evaluated, 100 * m.muscles.len());
    assert_eq!(d.contacts, 0, "{d:?}");
    // the original with wrapping on differs: the switch is exported
    let on = hand::default_hand().compile().unwrap();
    let q = {
        let mut q = vec![0.0; on.skeleton.n_coordinates()];
        q[on.coordinate("mcp2_flex").unwrap().index()] = 60f64.to_radians();
        q
    };
    let (pa, pb) = (
        on.skeleton.poses(&q).unwrap(),
        b.skeleton.poses(&to_b(&on, &b, &q)).unwrap(),
    );
    let edc = |c: &CompiledModel| c.muscle("EDC2").unwrap();
    let l_on = on.muscle_geometry(&pa, edc(&on)).unwrap().length;
    let l_back = b.muscle_geometry(&pb, edc(&b)).unwrap().length;
    assert!(l_on - l_back > 1e-4, "{l_on} vs {l_back}");

    // a partial list: only EDC2 loses its PathWraps
    for k in &mut m.mechanisms {
        if let MechanismKind::Wrapping(w) = &mut k.kind {
            w.muscles = vec!["EDC2".into()];
        }
    }
    let (report, back) = round_trip(&m);
    assert!(report.iter().all(|r| !r.mechanics), "{report:?}");
    for mu in &back.muscles {
        assert_eq!(mu.wraps.is_empty(), mu.name == "EDC2", "{}", mu.name);
    }
    assert_same_structure(&m, &back);
    let (a, b) = (m.compile().unwrap(), back.compile().unwrap());
    let d = compare(&a, &b, 100, 0x05e1_0004);
    check(&d);
    assert!(d.contacts > 0, "{d:?}");
}

#[test]
fn switched_on_mechanisms_round_trip() {
    let mut m = hand::skeleton();
    m.set_enabled("joint_viscoelasticity", true).unwrap();
    m.set_enabled("finger_rhythm", true).unwrap();
    m.set_enabled("gravity", false).unwrap();
    let (report, back) = round_trip(&m);
    assert!(
        report
            .iter()
            .any(|r| r.element == "mechanism" && r.name == "gravity")
    );
    assert_same_structure(&m, &back);
    let (a, b) = (m.compile().unwrap(), back.compile().unwrap());
    assert!(a.has_passive_forces());
    check(&compare(&a, &b, 100, 0x05e1_0002));
}

/// The default hand with index-finger muscles over every exportable
/// obstacle, conditional and moving points, the three Hill models, a path
/// without a force model, coordinate limits and a bushing.
fn hand_with_muscles() -> Model {
    let mut m = hand::skeleton();
    let at = |j: &str| {
        m.skeleton
            .joints
            .iter()
            .find(|x| x.name == j)
            .unwrap()
            .frame_in_parent
            .translation
            .vector
    };
    let (mcp, pip, dip) = (at("mcp2"), at("pip2"), at("dip2"));
    let obstacle =
        |name: &str, segment: &str, frame: Iso3, shape: Shape, hint: Option<Vec3>| ObstacleDef {
            name: name.into(),
            segment: segment.into(),
            frame,
            shape,
            hint,
            skip_when_end_inside: true,
        };
    let r = 0.006;
    m.obstacles = vec![
        // centred on the joint axes, so no path point ever enters them
        obstacle(
            "mcp2_volar",
            "metacarpal2",
            pose(mcp, rotation_xyz([0.0, 0.0, 0.0])),
            Shape::Cylinder {
                radius: r,
                half_length: Some(0.01),
            },
            Some(Vec3::new(10.0 * r, 0.0, 0.0)),
        ),
        obstacle(
            "mcp2_dorsal",
            "metacarpal2",
            pose(mcp, rotation_xyz([0.1, -0.05, 0.0])),
            Shape::Sphere { radius: 0.007 },
            Some(Vec3::new(-0.07, 0.0, 0.0)),
        ),
        obstacle(
            "pip2_volar",
            "proximal2",
            pose(pip, rotation_xyz([0.0, 0.0, 0.2])),
            Shape::Cylinder {
                radius: 0.005,
                half_length: None,
            },
            None,
        ),
        obstacle(
            "dip2_ellipsoid",
            "middle2",
            pose(dip, rotation_xyz([0.0, 0.0, 0.3])),
            Shape::Ellipsoid {
                semi_axes: Vec3::new(0.005, 0.004, 0.006),
            },
            None,
        ),
        obstacle(
            "pulley_a2",
            "proximal2",
            pose(
                pip * 0.5 + Vec3::new(0.007, 0.0, 0.0),
                rotation_xyz([std::f64::consts::FRAC_PI_2, 0.0, 0.0]),
            ),
            Shape::Torus {
                ring_radius: 0.006,
                tube_radius: 0.001,
                through: true,
            },
            None,
        ),
    ];
    let p = |segment: &str, position: Vec3| PointDef {
        segment: segment.into(),
        position,
        kind: PointDefKind::Fixed,
    };
    let spline = |x: &[Real], y: &[Real]| {
        Function::Spline(Box::new(Spline::new(x.to_vec(), y.to_vec()).unwrap()))
    };
    let mut millard = Millard2012 {
        fiber_damping: 0.07,
        ..Default::default()
    };
    // OpenSim's optional curve properties are all set or all left out
    millard.fiber_force_length.stiffness_at_low_force = Some(0.2);
    millard.fiber_force_length.stiffness_at_one_norm_force = Some(3.1);
    millard.fiber_force_length.curviness = Some(0.6);
    millard.tendon_force_length.stiffness_at_one_norm_force = Some(37.4);
    millard.tendon_force_length.norm_force_at_toe_end = Some(0.6);
    millard.tendon_force_length.curviness = Some(0.45);
    let hill = |model| MuscleTendon {
        max_isometric_force: 201.3,
        optimal_fiber_length: 0.0749,
        tendon_slack_length: 0.27,
        pennation_at_optimal: 0.1221,
        max_contraction_velocity: 10.0,
        activation: Default::default(),
        model,
    };
    let schutte = Schutte1993 {
        damping: 0.05,
        ..Default::default()
    };
    let schutte_passive = Schutte1993 {
        passive_force_length: Some(spline(&[0.9, 1.0, 1.3, 1.6], &[0.0, 0.01, 0.3, 1.0])),
        ..Default::default()
    };
    let mut thelen = hill(HillModel::Thelen2003(Thelen2003 {
        kshape_passive: 4.0,
        ..Default::default()
    }));
    thelen.activation.activation_time_constant = 0.015;
    thelen.activation.minimum = 0.02;
    let fdp = MuscleDef {
        name: "FDP2".into(),
        points: vec![
            p("carpals", Vec3::new(0.012, -0.01, 0.0)),
            p("metacarpal2", Vec3::new(0.012, mcp.y * 0.5, 0.0)),
            p("proximal2", Vec3::new(0.009, pip.y * 0.3, 0.0)),
            PointDef {
                kind: PointDefKind::Conditional {
                    coordinate: "pip2_flex".into(),
                    range: [0.4, 2.0],
                },
                ..p("proximal2", Vec3::new(0.008, pip.y * 0.8, 0.0))
            },
            PointDef {
                kind: PointDefKind::Moving([
                    Some((
                        "pip2_flex".into(),
                        Function::PiecewiseLinear {
                            x: vec![0.0, 1.8],
                            y: vec![0.007, 0.009],
                        },
                    )),
                    None,
                    Some((
                        "pip2_flex".into(),
                        spline(&[0.0, 0.6, 1.2, 1.8], &[0.0, 0.0004, 0.0006, 0.001]),
                    )),
                ]),
                ..p("middle2", Vec3::new(0.0, dip.y * 0.4, 0.0))
            },
            p("distal2", Vec3::new(0.004, -0.004, 0.0)),
        ],
        wraps: vec![
            ("mcp2_volar".into(), 1),
            ("pulley_a2".into(), 2),
            ("pip2_volar".into(), 2),
        ],
        origin_on: None,
        hill: Some(hill(HillModel::Millard2012(millard))),
    };
    let edc = MuscleDef {
        name: "EDC2".into(),
        points: vec![
            p("carpals", Vec3::new(-0.012, -0.01, 0.0)),
            p("metacarpal2", Vec3::new(-0.012, mcp.y * 0.6, 0.0)),
            p("proximal2", Vec3::new(-0.008, pip.y * 0.4, 0.0)),
            p("middle2", Vec3::new(-0.004, dip.y * 0.3, 0.0)),
        ],
        wraps: vec![("mcp2_dorsal".into(), 1)],
        origin_on: None,
        hill: Some(thelen),
    };
    let fds = MuscleDef {
        name: "FDS2".into(),
        points: vec![
            p("proximal2", Vec3::new(0.008, pip.y * 0.7, 0.0)),
            p("middle2", Vec3::new(0.008, dip.y * 0.4, 0.0)),
            p("distal2", Vec3::new(0.005, -0.003, 0.0)),
        ],
        wraps: vec![("dip2_ellipsoid".into(), 1)],
        origin_on: None,
        hill: Some(hill(HillModel::Schutte1993(Box::new(schutte)))),
    };
    let path_only = MuscleDef {
        name: "path_only".into(),
        points: vec![
            p("metacarpal2", Vec3::new(0.01, mcp.y * 0.5, 0.004)),
            p("proximal2", Vec3::new(0.009, pip.y * 0.5, 0.004)),
        ],
        wraps: vec![("mcp2_volar".into(), 0)],
        origin_on: None,
        hill: None,
    };
    let schutte_p = MuscleDef {
        name: "schutte_passive".into(),
        hill: Some(hill(HillModel::Schutte1993(Box::new(schutte_passive)))),
        ..path_only.clone()
    };
    m.muscles = vec![fdp, edc, fds, path_only, schutte_p];
    let limit = |c: &str, lo: Real, hi: Real| CoordinateLimit {
        coordinate: c.into(),
        range: [lo, hi],
        stiffness: [20.0, 31.7],
        damping: 0.013,
        transition: 0.0871,
    };
    m.mechanisms.push(Mechanism {
        name: "ligaments".into(),
        enabled: true,
        kind: MechanismKind::CoordinateLimit(vec![
            limit("mcp2_flex", -0.3, 1.2),
            limit("pip2_flex", 0.0, 1.5),
        ]),
    });
    m.mechanisms.push(Mechanism {
        name: "capsule".into(),
        enabled: true,
        kind: MechanismKind::Bushing(vec![Bushing {
            name: "mcp2_capsule".into(),
            frame1: SegmentFrame {
                segment: "metacarpal2".into(),
                frame: pose(mcp, rotation_xyz([0.1, 0.2, 0.3])),
            },
            frame2: SegmentFrame {
                segment: "proximal2".into(),
                frame: pose(Vec3::zeros(), rotation_xyz([0.1, 0.2, 0.3])),
            },
            moment: [
                None,
                None,
                Some(spline(&[-1.0, 0.0, 0.5, 1.5], &[0.3, 0.0, -0.1, -0.8])),
            ],
            force: [
                Some(Function::Linear {
                    slope: -50.0,
                    intercept: 0.0,
                }),
                None,
                None,
            ],
            rotational_damping: Vec3::new(0.0, 0.0, 0.01),
            translational_damping: Vec3::zeros(),
        }]),
    });
    m.mechanisms.push(Mechanism {
        name: "spare_limits".into(),
        enabled: false,
        kind: MechanismKind::CoordinateLimit(vec![limit("dip2_flex", 0.0, 1.2)]),
    });
    m
}

#[test]
fn muscles_obstacles_and_passive_forces_round_trip() {
    let m = hand_with_muscles();
    m.compile().expect("the test model compiles");
    let (report, back) = round_trip(&m);
    assert!(
        report.iter().all(|r| !r.mechanics),
        "everything of this model is representable: {report:#?}"
    );
    // the infinite cylinder is noted
    assert!(report.iter().any(|r| r.name == "pip2_volar"));
    assert_same_structure(&m, &back);
    let (a, b) = (m.compile().unwrap(), back.compile().unwrap());
    let d = compare(&a, &b, 100, 0x05e1_0003);
    check(&d);
    assert!(d.evaluated >= 4 * 100, "{d:?}");
    assert!(d.contacts >= 100, "the wraps are exercised: {d:?}");
}

#[test]
fn what_opensim_cannot_hold_is_reported() {
    let mut m = hand_with_muscles();
    // a lumbrical on the FDP tendon, a pulley ring, a torus passed over,
    // a hint off the axes, an obstacle that fails with a point inside
    let mut lumbrical = m.muscles[3].clone();
    lumbrical.name = "LU2".into();
    lumbrical.hill = None;
    lumbrical.origin_on = Some(TendonOrigin {
        muscle: "FDP2".into(),
        distal_length: 0.05,
    });
    lumbrical.wraps.clear();
    m.muscles.push(lumbrical);
    m.obstacles.push(ObstacleDef {
        name: "ring".into(),
        segment: "proximal2".into(),
        frame: Iso3::identity(),
        shape: Shape::Ring { radius: 0.004 },
        hint: None,
        skip_when_end_inside: false,
    });
    m.obstacles[1].hint = Some(Vec3::new(-0.07, 0.01, 0.0));
    if let Shape::Torus { through, .. } = &mut m.obstacles[4].shape {
        *through = false;
    }
    let e = export(&m).unwrap();
    let find = |name: &str| {
        e.report
            .iter()
            .find(|r| r.name == name)
            .unwrap_or_else(|| panic!("{name} not reported: {:#?}", e.report))
    };
    assert!(find("LU2").mechanics);
    assert!(find("ring").mechanics);
    assert!(find("mcp2_dorsal").mechanics);
    assert!(find("pulley_a2").mechanics);
    assert!(e.is_partial());
    // still a readable model
    let back = import(&e.xml, None).unwrap();
    assert!(back.model.muscles.iter().all(|m| m.name != "LU2"));
}

#[test]
fn joint_chains_beyond_a_custom_joint_are_split() {
    let mut m = hand::skeleton();
    // a translation after the rotations of the wrist, and a fourth rotation
    let j = m
        .skeleton
        .joints
        .iter_mut()
        .find(|j| j.name == "wrist")
        .unwrap();
    j.axes.push(digitus_body::AxisSpec {
        motion: AxisMotion::Translation,
        direction: Vec3::new(0.0, 1.0, 0.0),
        coordinate: String::new(),
        function: Function::Constant { value: 0.002 },
    });
    j.axes.push(digitus_body::AxisSpec {
        motion: AxisMotion::Rotation,
        direction: Vec3::new(0.0, 1.0, 0.0),
        coordinate: String::new(),
        function: Function::Constant { value: 0.05 },
    });
    m.skeleton
        .segments
        .iter_mut()
        .find(|s| s.name == "forearm")
        .unwrap()
        .mass = MassSpec::None;
    let (report, back) = round_trip(&m);
    assert!(
        report
            .iter()
            .any(|r| r.element == "joint" && r.name == "wrist")
    );
    assert!(
        back.skeleton
            .segments
            .iter()
            .any(|s| s.name == "wrist_frame1")
    );
    assert_same_structure(&m, &back);
    let (a, b) = (m.compile().unwrap(), back.compile().unwrap());
    check(&compare(&a, &b, 100, 0x05e1_0004));
}
