//! Joint-angle time series predicted by forward dynamics: a released
//! spring-damper pendulum against the damped oscillator's closed form, and
//! the tenodesis effect on the default hand (extending the wrist flexes
//! the relaxed fingers through the finger flexors' passive forces).

use digitus_body::{
    AxisMotion, AxisSpec, CoordinateSpec, JointSpec, MassProperties, MassSpec, SegmentSpec,
    SkeletonSpec,
};
use digitus_diagnose::measure::{self, Kind, MeasurementSet, Observation, Trial, TrialMotion};
use digitus_diagnose::predict::library_name;
use digitus_diagnose::series::predict_trial;
use digitus_math::function::Function;
use digitus_math::{Iso3, Mat3, Real, Vec3};
use digitus_model::{JointSpringDamper, Mechanism, MechanismKind, Model, hand};
use std::path::Path;

/// A 5 g body 2 cm from a hinge about Z, on a torsional spring-damper
/// (no gravity): I θ̈ + c θ̇ + k θ = 0.
fn oscillator(k: Real, c: Real) -> (Model, Real) {
    let (m, d, icom) = (0.005, 0.02, 2e-7);
    let skeleton = SkeletonSpec {
        segments: vec![
            SegmentSpec {
                name: "base".into(),
                mass: MassSpec::None,
            },
            SegmentSpec {
                name: "link".into(),
                mass: MassSpec::Explicit(MassProperties {
                    mass: m,
                    com: Vec3::new(0.0, -d, 0.0),
                    inertia: Mat3::from_diagonal(&Vec3::new(icom, icom, icom)),
                }),
            },
        ],
        joints: vec![JointSpec {
            name: "hinge".into(),
            parent: "base".into(),
            child: "link".into(),
            frame_in_parent: Iso3::identity(),
            frame_in_child: Iso3::identity(),
            axes: vec![AxisSpec {
                motion: AxisMotion::Rotation,
                direction: Vec3::z(),
                coordinate: "theta".into(),
                function: Function::Linear {
                    slope: 1.0,
                    intercept: 0.0,
                },
            }],
        }],
        coordinates: vec![CoordinateSpec {
            name: "theta".into(),
            motion: AxisMotion::Rotation,
            range: [-3.0, 3.0],
            default: 0.0,
            clamped: false,
            locked: false,
        }],
        ..SkeletonSpec::default()
    };
    let model = Model {
        name: "oscillator".into(),
        subject: None,
        skeleton,
        mechanisms: vec![Mechanism {
            name: "spring".into(),
            enabled: true,
            kind: MechanismKind::JointViscoelastic(vec![JointSpringDamper {
                coordinate: "theta".into(),
                stiffness: k,
                damping: c,
                rest: 0.0,
            }]),
        }],
        obstacles: vec![],
        muscles: vec![],
    };
    (model, icom + m * d * d)
}

#[test]
fn a_released_oscillator_follows_its_closed_form() {
    let (k, c) = (0.05, 2e-4);
    let (model, inertia) = oscillator(k, c);
    let compiled = model.compile().unwrap_or_else(|e| panic!("{e}"));
    let times: Vec<Real> = (0..=100).map(|i| 0.3 + i as Real * 0.005).collect();
    let observation = |t: Real, value: Real| Observation {
        kind: Kind::JointAngle,
        trial: 0,
        muscle: None,
        coordinate: Some("theta".into()),
        value,
        sd: Some(0.01),
        time: Some(t),
        posture: vec![],
        masked: false,
        file: "release.sto".into(),
        line: 0,
    };
    let set = MeasurementSet {
        name: "release".into(),
        description: String::new(),
        source: String::new(),
        dir: Default::default(),
        trials: vec![Trial {
            id: "release".into(),
            group: "release".into(),
            forearm: None,
            conditions: Default::default(),
            motion: Some(TrialMotion {
                file: "release.sto".into(),
                prescribed: vec![],
                free: vec!["theta".into()],
            }),
        }],
        channels: vec![],
        // released from 0.5 rad at the first sample (t = 0.3 s); the other
        // samples' values do not enter the prediction
        observations: times
            .iter()
            .map(|&t| observation(t, if t == 0.3 { 0.5 } else { 0.0 }))
            .collect(),
    };
    let p = predict_trial(&compiled, &set, 0).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(p.len(), times.len());
    let (w0, zeta) = ((k / inertia).sqrt(), c / (2.0 * (k * inertia).sqrt()));
    let wd = w0 * (1.0 - zeta * zeta).sqrt();
    let mut worst: Real = 0.0;
    for (i, v) in p {
        let t = times[i] - 0.3;
        let exact =
            0.5 * (-zeta * w0 * t).exp() * ((wd * t).cos() + zeta * w0 / wd * (wd * t).sin());
        worst = worst.max((v - exact).abs());
    }
    assert!(worst < 1e-5, "largest error {worst:e} rad");
}

/// The tenodesis reader set on the default hand: the wrist goes from 40°
/// flexion to 40° extension in 1 s; with the muscles' passive forces on,
/// the relaxed index MCP flexes further than with them off (the joints'
/// intrinsic structures on in both).
#[test]
fn extending_the_wrist_flexes_the_relaxed_fingers() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tenodesis");
    let set = measure::read(&dir).unwrap_or_else(|e| panic!("{e}"));
    let mcp_end = |passive: bool| -> Real {
        let mut model = hand::default_hand();
        for m in &mut model.mechanisms {
            match &mut m.kind {
                // the index finger's extrinsic muscles only (and quicker)
                MechanismKind::MusclePassive(p) => {
                    m.enabled = passive;
                    p.muscles = ["FDS2", "FDP2", "EDC2", "EIP"].map(String::from).to_vec();
                }
                // the joints' own structures always
                k if library_name(k) == Some("intrinsic_passive") => m.enabled = true,
                _ => {}
            }
        }
        let compiled = model.compile().unwrap_or_else(|e| panic!("{e}"));
        let p = predict_trial(&compiled, &set, 0).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(p.len(), 15);
        let last = p
            .iter()
            .filter(|(i, _)| {
                let o = &set.observations[*i];
                o.coordinate.as_deref() == Some("mcp2_flex") && o.time == Some(1.0)
            })
            .map(|(_, v)| *v)
            .next()
            .unwrap_or(Real::NAN);
        assert!(last.is_finite());
        last
    };
    let (with, without) = (mcp_end(true), mcp_end(false));
    assert!(
        with > without + 5f64.to_radians(),
        "MCP at the end: {:.1}° with passive muscle forces, {:.1}° without",
        with.to_degrees(),
        without.to_degrees()
    );
}

/// `compare` predicts a time-series trial's angles by forward dynamics:
/// each point carries its own sample's prediction (the first sample is the
/// initial state, so its residual is zero), and the joints' structures
/// keep the relaxed finger within its range.
#[test]
fn compare_predicts_time_series_by_simulation() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/tenodesis");
    let set = measure::read(&dir).unwrap_or_else(|e| panic!("{e}"));
    let mut model = hand::default_hand();
    for m in &mut model.mechanisms {
        if library_name(&m.kind) == Some("intrinsic_passive") {
            m.enabled = true;
        }
    }
    let c = digitus_diagnose::compare::compare(&model, &set).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(c.points.len(), 15);
    for (p, o) in c.points.iter().zip(&set.observations) {
        assert_eq!(Some(&p.coordinate), o.coordinate.as_ref());
        assert!(p.predicted.is_finite(), "{p:?}");
        assert!((-30.0..120.0).contains(&p.predicted), "{p:?}");
        if o.time == Some(0.0) {
            assert!(p.residual.abs() < 1e-9, "{p:?}");
        }
    }
}
