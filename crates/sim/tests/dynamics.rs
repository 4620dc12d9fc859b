//! Forward simulation of models against closed forms: a one-joint pendulum
//! with a linear spring-damper (no gravity) is a damped oscillator; with
//! damping off a finger swinging under gravity keeps its energy; a
//! prescribed coordinate follows its trajectory exactly.

use digitus_body::{
    AxisMotion, AxisSpec, CoordinateSpec, JointSpec, MassProperties, MassSpec, SegmentSpec,
    SkeletonSpec,
};
use digitus_math::function::Function;
use digitus_math::{Iso3, Mat3, Real, Vec3};
use digitus_model::{Gravity, JointSpringDamper, Mechanism, MechanismKind, Model, hand};
use digitus_sim::ode::{AbsoluteTolerance, OdeOptions, integrate};
use digitus_sim::system::{Motion, MotionSystem, MuscleStates};
use digitus_sim::trajectory::{Piece, Trajectory};

/// A phalanx-sized body (5 g, mass centre 2 cm from the axis) on a hinge
/// about Z with a torsional spring-damper.
fn pendulum(k: Real, c: Real) -> (Model, Real) {
    let (m, d, icom) = (0.005, 0.02, 2e-7);
    let spec = SkeletonSpec {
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
        name: "pendulum".into(),
        subject: None,
        skeleton: spec,
        mechanisms: vec![
            Mechanism {
                name: "gravity".into(),
                enabled: false,
                kind: MechanismKind::Gravity(Gravity::Vector(Vec3::new(0.0, -9.81, 0.0))),
            },
            Mechanism {
                name: "spring".into(),
                enabled: true,
                kind: MechanismKind::JointViscoelastic(vec![JointSpringDamper {
                    coordinate: "theta".into(),
                    stiffness: k,
                    damping: c,
                    rest: 0.0,
                }]),
            },
        ],
        obstacles: vec![],
        muscles: vec![],
    };
    (model, icom + m * d * d)
}

#[test]
fn spring_damper_pendulum_matches_the_damped_oscillator() {
    let (k, c) = (0.05, 2e-4);
    let (model, inertia) = pendulum(k, c);
    let compiled = model.compile().unwrap_or_else(|e| panic!("{e}"));
    let theta = compiled
        .coordinate("theta")
        .unwrap_or_else(|e| panic!("{e}"));
    let system = MotionSystem::new(
        &compiled,
        vec![(theta, Motion::Free)],
        &MuscleStates::Equilibrium,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let times: Vec<Real> = (0..=200).map(|i| i as Real * 0.005).collect();
    let options = OdeOptions {
        relative_tolerance: 1e-9,
        absolute_tolerance: AbsoluteTolerance::Uniform(1e-11),
        ..OdeOptions::default()
    };
    let sol =
        integrate(&system, &[0.5, 0.0], &times, &options, None).unwrap_or_else(|e| panic!("{e}"));
    // I θ̈ + c θ̇ + k θ = 0, θ(0) = 0.5, θ̇(0) = 0 (underdamped)
    let (w0, zeta) = ((k / inertia).sqrt(), c / (2.0 * (k * inertia).sqrt()));
    assert!(zeta < 1.0, "{zeta}");
    let wd = w0 * (1.0 - zeta * zeta).sqrt();
    let mut worst: Real = 0.0;
    for (t, y) in sol.times.iter().zip(&sol.states) {
        let exact =
            0.5 * (-zeta * w0 * t).exp() * ((wd * t).cos() + zeta * w0 / wd * (wd * t).sin());
        worst = worst.max((y[0] - exact).abs());
    }
    assert!(worst < 1e-6, "largest error {worst:e} rad");
}

/// The default hand's index finger swinging about its MCP under gravity
/// (PIP, DIP, wrist and the rest locked), no damping and no muscles:
/// kinetic plus potential energy stays within 1e-6 of the energy exchanged
/// over 10 s (about 25 swings).
#[test]
fn undamped_finger_keeps_its_energy() {
    let mut m = hand::default_hand();
    for mech in &mut m.mechanisms {
        mech.enabled = matches!(mech.kind, MechanismKind::Gravity(_));
    }
    let c = m.compile().unwrap_or_else(|e| panic!("{e}"));
    let sk = &c.skeleton;
    let free = ["mcp2_flex"];
    let motions = (0..sk.n_coordinates())
        .map(|k| {
            let ck = digitus_body::CoordinateIndex(k);
            let name = sk.coordinates()[k].name.as_str();
            (
                ck,
                if free.contains(&name) {
                    Motion::Free
                } else {
                    Motion::Locked(sk.default_q()[k])
                },
            )
        })
        .collect();
    let system = MotionSystem::new(&c, motions, &MuscleStates::Equilibrium)
        .unwrap_or_else(|e| panic!("{e}"));
    let times: Vec<Real> = (0..=500).map(|i| i as Real * 0.02).collect();
    let options = OdeOptions {
        relative_tolerance: 1e-9,
        absolute_tolerance: AbsoluteTolerance::Uniform(1e-11),
        max_steps: 400_000,
        ..OdeOptions::default()
    };
    let y0 = [0.8, 0.0];
    let sol = integrate(&system, &y0, &times, &options, None).unwrap_or_else(|e| panic!("{e}"));
    let energy = |y: &[Real]| {
        let (q, u, _) = system.full_state(0.0, &y[..1], &y[1..]);
        let poses = sk.poses(&q).unwrap_or_else(|e| panic!("{e}"));
        let t = sk
            .kinetic_energy(&poses, &u)
            .unwrap_or_else(|e| panic!("{e}"));
        (t, sk.potential_energy(&poses, &c.gravity))
    };
    let e0 = energy(&sol.states[0]);
    let (mut drift, mut range): (Real, Real) = (0.0, 0.0);
    for y in &sol.states {
        let (t, u) = energy(y);
        drift = drift.max((t + u - e0.0 - e0.1).abs());
        range = range.max(t);
    }
    assert!(range > 1e-5, "the finger must swing: {range} J");
    assert!(
        drift < 1e-6 * range,
        "energy drift {drift:e} J of {range:e} J exchanged"
    );
}

/// A prescribed coordinate follows its trajectory exactly, and its motion
/// drives the free ones (the inertial coupling M_fp q̈_p).
#[test]
fn prescribed_coordinate_follows_its_trajectory() {
    let mut m = hand::default_hand();
    for mech in &mut m.mechanisms {
        mech.enabled = !matches!(mech.kind, MechanismKind::CoordinateCoupling(_));
    }
    let c = m.compile().unwrap_or_else(|e| panic!("{e}"));
    let sk = &c.skeleton;
    let tr = Trajectory::new(
        -0.5,
        &[
            Piece::Hold { duration: 0.2 },
            Piece::Ramp { rate: 1.0, to: 0.5 },
        ],
        0.05,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let run = |wrist: Motion| {
        let motions = (0..sk.n_coordinates())
            .map(|k| {
                let ck = digitus_body::CoordinateIndex(k);
                let motion = match sk.coordinates()[k].name.as_str() {
                    "wrist_flex" => wrist.clone(),
                    "mcp2_flex" | "pip2_flex" => Motion::Free,
                    _ => Motion::Locked(sk.default_q()[k]),
                };
                (ck, motion)
            })
            .collect();
        let system = MotionSystem::new(&c, motions, &MuscleStates::Equilibrium)
            .unwrap_or_else(|e| panic!("{e}"));
        let times: Vec<Real> = (0..=60).map(|i| i as Real * 0.02).collect();
        let sol = integrate(
            &system,
            &[0.2, 0.3, 0.0, 0.0],
            &times,
            &OdeOptions::default(),
            None,
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let w = sk
            .coordinate("wrist_flex")
            .unwrap_or_else(|| panic!())
            .index();
        let wrist_path: Vec<(Real, Real, Real)> = sol
            .times
            .iter()
            .zip(&sol.states)
            .map(|(t, y)| {
                let (q, u, _) = system.full_state(*t, &y[..2], &y[2..]);
                (*t, q[w], u[w])
            })
            .collect();
        (wrist_path, sol.states[sol.states.len() - 1].clone())
    };
    let (wrist, last) = run(Motion::Prescribed(tr));
    // the hold and the ramp written out: −0.5 rad until 0.2 s, then 1 rad/s
    // (outside the 0.05 s corner blends)
    for (t, q, u) in wrist {
        let (q_exact, u_exact) = if t < 0.175 {
            (-0.5, 0.0)
        } else if t > 0.225 {
            (-0.5 + (t - 0.2), 1.0)
        } else {
            continue;
        };
        assert!(
            (q - q_exact).abs() < 1e-12 && (u - u_exact).abs() < 1e-12,
            "t {t}: {q}, {u}"
        );
    }
    // the moving wrist drives the free joints through M_fp q̈_p and the
    // turning gravity: they end elsewhere than with the wrist held
    let (_, held) = run(Motion::Locked(-0.5));
    assert!(last.iter().all(|v| v.is_finite()));
    assert!(
        (last[0] - held[0]).abs() > 1e-3,
        "{} vs {}",
        last[0],
        held[0]
    );
}

/// The pendulum with a passive muscle from a base point O to a link point
/// P(θ) = Rz(θ)·(0, −d, 0) (a straight path: L = |P − O|, r = −dL/dθ in
/// closed form), its fibre length and activation as states. Started away
/// from rest, it settles where the spring balances the muscle,
/// k θ = r(θ) Fᵀ(L(θ)), found here by bisection on that closed form with
/// the muscle unit's own static equilibrium; the fibre-length state ends at
/// that equilibrium's fibre length.
#[test]
fn muscle_states_settle_at_the_closed_form_balance() {
    let (k, c) = (0.05, 2e-3);
    let (mut model, _) = pendulum(k, c);
    let (origin, d) = (Vec3::new(0.01, 0.08, 0.0), 0.02);
    let hill = digitus_muscle::MuscleTendon {
        max_isometric_force: 100.0,
        optimal_fiber_length: 0.03,
        tendon_slack_length: 0.06,
        pennation_at_optimal: 0.0,
        max_contraction_velocity: 10.0,
        activation: digitus_muscle::Activation::default(),
        model: digitus_muscle::HillModel::Millard2012(Default::default()),
    };
    let point = |segment: &str, p: Vec3| digitus_model::muscle::PointDef {
        segment: segment.into(),
        position: p,
        kind: digitus_model::muscle::PointDefKind::Fixed,
    };
    model.muscles.push(digitus_model::muscle::MuscleDef {
        name: "M".into(),
        points: vec![
            point("base", origin),
            point("link", Vec3::new(0.0, -d, 0.0)),
        ],
        wraps: vec![],
        origin_on: None,
        hill: Some(hill.clone()),
    });
    model.mechanisms.push(Mechanism {
        name: "muscle_passive".into(),
        enabled: true,
        kind: MechanismKind::MusclePassive(digitus_model::MusclePassive {
            scale: 1.0,
            muscles: vec![],
            length_dependent: true,
            reference: vec![],
        }),
    });
    let protocol = digitus_sim::protocol::parse(
        r#"
format = "digitus-protocol"
version = 1
duration_s = 3.0
output_step_s = 0.5
free = ["theta"]
[initial]
coordinates_deg = { theta = 30.0 }
[muscles]
states = "dynamic"
minimum_activation = 0.0
"#,
        None,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let sim = digitus_sim::run::simulate(&model, &protocol, None).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sim.muscle_state_names, ["M_fiber_length", "M_activation"]);
    let unit = digitus_muscle::HillMuscle::new(&hill).unwrap_or_else(|e| panic!("{e}"));
    let geometry = |theta: Real| {
        let p = Vec3::new(d * theta.sin(), -d * theta.cos(), 0.0);
        let dp = Vec3::new(d * theta.cos(), d * theta.sin(), 0.0);
        let l = (p - origin).norm();
        (l, -(p - origin).dot(&dp) / l)
    };
    let imbalance = |theta: Real| {
        let (l, r) = geometry(theta);
        let f = unit
            .equilibrium(l, 0.0)
            .unwrap_or_else(|e| panic!("{e}"))
            .tendon_force;
        r * f - k * theta
    };
    let (mut lo, mut hi) = (-1.5, 1.5);
    assert!(imbalance(lo) > 0.0 && imbalance(hi) < 0.0);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if imbalance(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let rest = 0.5 * (lo + hi);
    let (l_rest, r_rest) = geometry(rest);
    let f_rest = unit
        .equilibrium(l_rest, 0.0)
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        f_rest.tendon_force > 1.0 && r_rest.abs() > 1e-3,
        "the muscle must matter: {} N, {r_rest} m",
        f_rest.tendon_force
    );
    let last = sim.coordinates.len() - 1;
    let theta = sim.coordinates[last][0];
    assert!(
        (theta - rest).abs() < 1e-6,
        "rest {theta} rad, closed form {rest} rad"
    );
    let fiber = sim.muscle_states[last][0];
    assert!(
        (fiber - f_rest.fiber_length).abs() < 1e-7,
        "fibre {fiber} m, equilibrium {} m",
        f_rest.fiber_length
    );
    assert!((sim.muscle_forces[last][0] - f_rest.tendon_force).abs() < 1e-3 * f_rest.tendon_force);
    // it started away from rest and moved
    assert!((sim.coordinates[0][0] - rest).abs() > 0.1);
}

/// A coordinate prescribed from a .mot column (degrees, as its header
/// says) passes through the file's samples at the file's times.
#[test]
fn prescribed_from_a_motion_file_passes_through_its_samples() {
    let dir = std::env::temp_dir().join(format!("digitus-mot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
    let samples = [
        (0.5, 0.0),
        (0.75, 20.0),
        (1.0, 35.0),
        (1.25, 30.0),
        (1.5, 10.0),
    ];
    let mut mot = String::from(
        "wrist\nversion=1\nnRows=5\nnColumns=2\ninDegrees=yes\nendheader\ntime\tangle\n",
    );
    for (t, v) in samples {
        mot.push_str(&format!("{t}\t{v}\n"));
    }
    std::fs::write(dir.join("wrist.mot"), mot).unwrap_or_else(|e| panic!("{e}"));
    let text = r#"
format = "digitus-protocol"
version = 1
duration_s = 1.0
output_step_s = 0.25
free = []
[[prescribed]]
coordinate = "theta"
motion = "wrist.mot"
column = "angle"
"#;
    let path = dir.join("p.toml");
    std::fs::write(&path, text).unwrap_or_else(|e| panic!("{e}"));
    let protocol = digitus_sim::protocol::read(&path).unwrap_or_else(|e| panic!("{e}"));
    let (model, _) = pendulum(0.05, 1e-3);
    let sim = digitus_sim::run::simulate(&model, &protocol, None).unwrap_or_else(|e| panic!("{e}"));
    for (t, q) in sim.times.iter().zip(&sim.coordinates) {
        let (_, v) = samples
            .iter()
            .find(|(ts, _)| (ts - 0.5 - t).abs() < 1e-12)
            .unwrap_or_else(|| panic!("no sample at {t}"));
        assert!(
            (q[0].to_degrees() - v).abs() < 1e-9,
            "t {t}: {} deg, file {v}",
            q[0].to_degrees()
        );
    }
    // a missing column is named
    let bad = text.replace("column = \"angle\"", "column = \"angel\"");
    std::fs::write(&path, bad).unwrap_or_else(|e| panic!("{e}"));
    let e = digitus_sim::protocol::read(&path).err().unwrap_or_default();
    assert!(
        e.contains("no column 'angel'") && e.contains("angle"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// Bad muscle settings in a protocol are errors that say what is wrong: an
/// unknown muscle state mode (with its line), an excitation for a muscle
/// the model's muscle_passive mechanisms do not have, an excitation out of
/// [0, 1], a minimum activation out of [0, 1).
#[test]
fn bad_muscle_settings_are_named() {
    let base = |muscles: &str| {
        format!(
            "format = \"digitus-protocol\"\nversion = 1\nduration_s = 0.1\nfree = []\n[muscles]\n{muscles}\n"
        )
    };
    let e = digitus_sim::protocol::parse(&base("states = \"static\""), None)
        .err()
        .unwrap_or_default();
    assert!(
        e.contains("expected \"dynamic\" or \"equilibrium\"") && e.contains("static"),
        "{e}"
    );
    let e = digitus_sim::protocol::parse(&base("minimum_activation = 1.5"), None)
        .err()
        .unwrap_or_default();
    assert!(e.contains("minimum_activation must lie in [0, 1)"), "{e}");
    let e = digitus_sim::protocol::parse(&base("excitation = 0.2"), None)
        .err()
        .unwrap_or_default();
    assert!(e.contains("line 6"), "{e}");
    let mut model = digitus_model::hand::default_hand();
    model
        .set_enabled("muscle_passive", true)
        .unwrap_or_else(|e| panic!("{e}"));
    for (setting, expected) in [
        ("excitation = { FDP9 = 0.1 }", "excitation of 'FDP9'"),
        ("excitation = { FDP2 = 1.5 }", "must lie in [0, 1]"),
    ] {
        let p =
            digitus_sim::protocol::parse(&base(setting), None).unwrap_or_else(|e| panic!("{e}"));
        let e = digitus_sim::run::simulate(&model, &p, None)
            .err()
            .unwrap_or_default();
        assert!(e.contains(expected), "{setting}: {e}");
    }
}
