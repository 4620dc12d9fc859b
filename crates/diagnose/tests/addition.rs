//! Adding a mechanism (`digitus fit --add`): on sets generated with a
//! known hidden passive-muscle amplitude (no nuisance perturbations, so
//! that the truth is exactly the added mechanism at that amplitude), the
//! fitted amplitude's 95 % interval covers the truth, the error falls to
//! the noise, and the written model predicts what the fit predicted.

use digitus_diagnose::addition::add;
use digitus_diagnose::predict::Evaluator;
use digitus_diagnose::synth::{Experiment, Noise, Spec, synthesize};
use digitus_model::hand;

fn spec(amplitude: f64, seed: u64) -> Spec {
    Spec {
        experiment: Experiment::grid(
            &["pronated", "supinated"],
            &[-40.0, 0.0, 40.0],
            &["mcp2_flex"],
        ),
        hidden: Some("muscle_passive".into()),
        amplitude: Some(amplitude),
        noise: Noise::default(),
        nuisance: false,
        seed,
    }
}

#[test]
fn the_fitted_amplitude_covers_the_truth_and_the_written_model_reproduces_the_fit() {
    let model = hand::default_hand();
    let truth = 1.4;
    let mut covered = 0;
    let seeds = [31, 32, 33, 34];
    for (k, seed) in seeds.into_iter().enumerate() {
        let (set, _) = synthesize(&model, &spec(truth, seed)).unwrap_or_else(|e| panic!("{e}"));
        let a = add(&model, &set, "muscle_passive", None, 5).unwrap_or_else(|e| panic!("{e}"));
        let amp = a
            .parameters
            .iter()
            .find(|e| e.parameter == "muscle_passive.amplitude")
            .unwrap_or_else(|| panic!("no amplitude in {:?}", a.parameters));
        assert!(amp.determined, "{amp:?}");
        assert!(
            amp.standard_error > 0.0 && amp.standard_error < 0.2,
            "{amp:?}"
        );
        if amp.ci95[0] <= truth && truth <= amp.ci95[1] {
            covered += 1;
        }
        // the error falls to the noise (in noise SDs; held out: a whole
        // wrist angle predicted from the others)
        assert!(
            a.before.heldout_rmse_over_sigma > 10.0
                && a.after.heldout_rmse_over_sigma < 0.05 * a.before.heldout_rmse_over_sigma,
            "held-out {} -> {}",
            a.before.heldout_rmse_over_sigma,
            a.after.heldout_rmse_over_sigma
        );
        assert!(
            a.after.rmse_over_sigma < 1.3,
            "after {}",
            a.after.rmse_over_sigma
        );
        assert!(a.after.rmse < a.before.rmse);
        let slack = a
            .parameters
            .iter()
            .find(|e| e.parameter == "muscle_passive.slack_scale")
            .unwrap_or_else(|| panic!("no slack scale in {:?}", a.parameters));
        assert!((slack.value - 1.0).abs() < 0.02, "{slack:?}");
        if k == 0 {
            // the written model, through its file, predicts the fit's
            // values at the fitted offsets with nothing refitted
            let dir = std::env::temp_dir().join(format!("digitus-addition-{}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{e}"));
            let path = dir.join("after.toml");
            digitus_model::file::write(&a.model, &path).unwrap_or_else(|e| panic!("{e}"));
            let written = digitus_model::file::read(&path).unwrap_or_else(|e| panic!("{e}"));
            let _ = std::fs::remove_dir_all(&dir);
            let scale = written
                .mechanisms
                .iter()
                .find_map(|m| match &m.kind {
                    digitus_model::MechanismKind::MusclePassive(p) if m.enabled => Some(p.scale),
                    _ => None,
                })
                .unwrap_or(f64::NAN);
            assert!(
                (scale - amp.value).abs() < 1e-9,
                "written scale {scale} vs amplitude {}",
                amp.value
            );
            let ev = Evaluator::new(&written).unwrap_or_else(|e| panic!("{e}"));
            let design = ev.design(&set).unwrap_or_else(|e| panic!("{e}"));
            let c = ev
                .contributions(&design, &a.after.offsets)
                .unwrap_or_else(|e| panic!("{e}"));
            let sd = Noise::default().torque_sd;
            let d: Vec<f64> = c
                .model
                .iter()
                .zip(&a.after.predictions)
                .map(|(p, q)| p - q)
                .collect();
            let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
            let max = d.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            eprintln!(
                "written model vs fit: RMS {rms:.2e} N m, max {max:.2e} N m (noise SD {sd} N m)"
            );
            assert!(
                rms < 1e-3 * sd && max < 1e-2 * sd,
                "RMS {rms} N m, max {max} N m"
            );
        }
    }
    assert!(
        covered >= 3,
        "the 95 % interval covered the truth in {covered} of {}",
        seeds.len()
    );
}

#[test]
fn adding_names_what_is_wrong() {
    let model = hand::default_hand();
    let (set, _) = synthesize(&model, &spec(1.0, 5)).unwrap_or_else(|e| panic!("{e}"));
    let e = add(&model, &set, "tenodesis", None, 5)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(
        e.contains("unknown mechanism 'tenodesis'") && e.contains("muscle_passive"),
        "{e}"
    );
    let free = vec!["gravity".to_string()];
    let e = add(&model, &set, "muscle_passive", Some(&free), 5)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.contains("must include the added mechanism"), "{e}");
}
