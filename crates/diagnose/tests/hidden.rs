//! Hidden-effect detection on synthetic sets (fixed seeds).

use digitus_diagnose::diagnose::{Options, Verdict, diagnose};
use digitus_diagnose::synth::{Experiment, Noise, Spec, base_model, synthesize};
use digitus_model::hand;

#[test]
fn main_job_names_the_passive_muscle_forces() {
    let mut model = hand::default_hand();
    model.set_enabled("intrinsic_passive", true).unwrap();
    let spec = Spec {
        experiment: Experiment::passive_grid(),
        hidden: Some("muscle_passive".into()),
        amplitude: None,
        noise: Noise::default(),
        nuisance: true,
        seed: 7,
    };
    let t = std::time::Instant::now();
    let (set, truth) = synthesize(&model, &spec).unwrap();
    eprintln!("synth {:?} n {}", t.elapsed(), set.observations.len());
    eprintln!("truth {truth:?}");
    let t = std::time::Instant::now();
    let d = diagnose(&model, &set, &Options::default()).unwrap();
    eprintln!("diagnose {:?}", t.elapsed());
    eprintln!("{}", serde_json::to_string_pretty(&d).unwrap());
    assert!(
        matches!(d.verdict, Verdict::Missing { ref mechanism, .. } if mechanism == "muscle_passive")
    );
    let _ = base_model;
}

#[test]
fn study_smoke() {
    let model = hand::default_hand();
    let t = std::time::Instant::now();
    let s = digitus_diagnose::study::study(&model, 12, 1, &|k, n| {
        eprintln!("{k}/{n} {:?}", std::time::Instant::now())
    })
    .unwrap();
    eprintln!("study {:?}", t.elapsed());
    for r in &s.replicates {
        eprintln!(
            "{:40} hidden {:18} reported {:18} set {:?} lambda {:.1} after {:?} n {}",
            r.scenario,
            r.hidden,
            r.reported,
            r.ambiguity_set,
            r.noncentrality,
            r.heldout_rmse_over_sigma_after,
            r.n
        );
    }
}
