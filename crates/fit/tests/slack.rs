//! The tendon-slack fit on a hand with a flexor and an extensor of the
//! index finger crossing the wrist and the MCP: torques computed with known
//! slack lengths are fitted back from 5 % off, to 1e-6 relative without
//! noise; with noise the truth lies within a few standard errors.

use digitus_fit::slack::{FitSpec, fit_passive, geometry, passive_torque, units};
use digitus_fit::torques::TorqueMeasurement;
use digitus_math::Vec3;
use digitus_model::muscle::{MuscleDef, PointDef, PointDefKind};
use digitus_model::{CompiledModel, Model, hand};
use digitus_muscle::{Activation, HillModel, Millard2012, MuscleTendon};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Via-point flexor (volar, +X) and extensor (dorsal, −X) from the forearm
/// to the middle phalanx.
fn model() -> Model {
    let mut m = hand::default_hand();
    let p = |seg: &str, x: f64, y: f64| PointDef {
        segment: seg.into(),
        position: Vec3::new(x, y, 0.0),
        kind: PointDefKind::Fixed,
    };
    for (name, side, f0, ls) in [("FLEX", 1.0, 90.0, 0.21), ("EXT", -1.0, 40.0, 0.22)] {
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
                max_isometric_force: f0,
                optimal_fiber_length: 0.07,
                tendon_slack_length: ls,
                pennation_at_optimal: 0.1,
                max_contraction_velocity: 10.0,
                activation: Activation {
                    minimum: 0.0,
                    ..Activation::default()
                },
                model: HillModel::Millard2012(Millard2012::default()),
            }),
        });
    }
    m
}

/// Torques about mcp2_flex over MCP × wrist, with the model's own slack
/// lengths.
fn data(c: &CompiledModel) -> Vec<TorqueMeasurement> {
    let mut d = Vec::new();
    for mcp in (-30..=90).step_by(10) {
        for wrist in (-60..=60).step_by(10) {
            d.push(TorqueMeasurement {
                line: d.len() + 2,
                joint: "mcp2_flex".into(),
                torque: 0.0,
                posture: vec![
                    ("mcp2_flex".into(), (mcp as f64).to_radians()),
                    ("wrist_flex".into(), (wrist as f64).to_radians()),
                ],
            });
        }
    }
    let names = ["FLEX".to_string(), "EXT".to_string()];
    let found = units(c, &names).unwrap_or_else(|e| panic!("{e}"));
    let idx: Vec<usize> = found.iter().map(|(m, _)| *m).collect();
    let u: Vec<_> = found.into_iter().map(|(_, u)| u).collect();
    let g = geometry(c, &d, &idx).unwrap_or_else(|e| panic!("{e}"));
    for (k, m) in d.iter_mut().enumerate() {
        m.torque = passive_torque(&u, &g.lengths[k], &g.moment_arms[k])
            .unwrap_or_else(|e| panic!("{e}"))
            .0;
    }
    d
}

fn perturbed(by: f64) -> CompiledModel {
    let mut m = model();
    for mu in &mut m.muscles {
        if let Some(h) = mu.hill.as_mut() {
            h.tendon_slack_length *= 1.0 + by;
        }
    }
    m.compile().unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn slack_lengths_are_recovered_from_exact_torques() {
    let truth = model().compile().unwrap_or_else(|e| panic!("{e}"));
    let d = data(&truth);
    // the data exercise both muscles: flexion torque at extended wrists,
    // extension torque at flexed MCPs
    assert!(d.iter().any(|m| m.torque > 0.01) && d.iter().any(|m| m.torque < -0.01));
    let mut spec = FitSpec::slack_lengths(&["FLEX", "EXT"]);
    spec.regularisation = 0.0;
    for by in [0.05, -0.04] {
        let r = fit_passive(&perturbed(by), &d, &spec).unwrap_or_else(|e| panic!("{e}"));
        assert!(r.converged(), "{:?}", r.stop);
        for (f, truth) in r.fitted.iter().zip([0.21, 0.22]) {
            assert!((f.value - truth).abs() < 1e-6 * truth, "{f:?}");
            assert!((f.change_percent - 100.0 * (truth / f.start - 1.0)).abs() < 1e-3);
        }
        assert!(
            r.rms < 1e-8 && r.rms_start > 1e-3,
            "{} -> {}",
            r.rms_start,
            r.rms
        );
    }
}

#[test]
fn noisy_torques_give_estimates_within_their_standard_errors() {
    let truth = model().compile().unwrap_or_else(|e| panic!("{e}"));
    let mut d = data(&truth);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let noise = Normal::new(0.0, 0.002).unwrap_or_else(|e| panic!("{e}"));
    for m in &mut d {
        m.torque += noise.sample(&mut rng);
    }
    let r = fit_passive(
        &perturbed(0.05),
        &d,
        &FitSpec::slack_lengths(&["FLEX", "EXT"]),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(r.converged());
    for (f, truth) in r.fitted.iter().zip([0.21, 0.22]) {
        assert!(f.standard_error > 0.0 && f.standard_error < 1e-3, "{f:?}");
        assert!((f.value - truth).abs() < 4.0 * f.standard_error, "{f:?}");
    }
    // the noise floor: the residual RMS is the noise level
    assert!((r.rms - 0.002).abs() < 0.0005, "{}", r.rms);
}

#[test]
fn bad_names_and_postures_are_errors() {
    let c = model().compile().unwrap_or_else(|e| panic!("{e}"));
    let mut d = data(&c);
    let e = fit_passive(&c, &d, &FitSpec::slack_lengths(&["FLX"]))
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.contains("did you mean 'FLEX'"), "{e}");
    d[3].posture[0].1 = 3.0;
    let e = fit_passive(&c, &d, &FitSpec::slack_lengths(&["FLEX"]))
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(
        e.contains("line 5") && e.contains("outside its range"),
        "{e}"
    );
}
