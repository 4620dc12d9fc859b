//! The diagnosis (issue 8): 2,025 passive torques (the index MCP, PIP and
//! DIP over 9 wrist × 25 MCP angles in three forearm orientations) with the
//! passive muscle forces hidden, against the embedded model's candidates:
//! the screening alone, and the whole diagnosis (screening plus three
//! confirming refits scored on held-out trials). Baselines in the same
//! process: one evaluation of every observation's contributions, and the
//! generation of the set.

use criterion::{Criterion, criterion_group, criterion_main};
use digitus_diagnose::diagnose::{Data, Options, diagnose_data};
use digitus_diagnose::predict::Evaluator;
use digitus_diagnose::synth::{Experiment, Noise, Spec, synthesize};
use digitus_model::hand;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let model = hand::default_hand();
    let experiment = Experiment::PassiveGrid {
        forearms: vec!["pronated".into(), "supinated".into(), "neutral".into()],
        wrist_deg: (0..9).map(|k| -60.0 + 15.0 * k as f64).collect(),
        mcp_deg: (0..25).map(|k| -20.0 + 4.5 * k as f64).collect(),
        torques: vec!["mcp2_flex".into(), "pip2_flex".into(), "dip2_flex".into()],
    };
    let spec = Spec {
        experiment,
        hidden: Some("muscle_passive".into()),
        amplitude: Some(1.0),
        noise: Noise::default(),
        nuisance: true,
        seed: 3,
    };
    let (set, _) = synthesize(&model, &spec).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(set.observations.len(), 2025);
    let ev = Evaluator::new(&model).unwrap_or_else(|e| panic!("{e}"));
    let data = Data::new(&ev, &set).unwrap_or_else(|e| panic!("{e}"));
    let mut g = c.benchmark_group("diagnose_2025_observations");
    g.sample_size(10);
    g.bench_function("screening", |b| {
        let options = Options {
            confirm: 0,
            ..Options::default()
        };
        b.iter(|| black_box(diagnose_data(&data, &options).unwrap_or_else(|e| panic!("{e}"))))
    });
    g.bench_function("screening_and_three_refits", |b| {
        b.iter(|| {
            black_box(diagnose_data(&data, &Options::default()).unwrap_or_else(|e| panic!("{e}")))
        })
    });
    g.bench_function("baseline_one_evaluation", |b| {
        let offsets = vec![0.0; data.design.offset_coordinates.len()];
        b.iter(|| {
            black_box(
                ev.contributions(&data.design, &offsets)
                    .unwrap_or_else(|e| panic!("{e}")),
            )
        })
    });
    g.bench_function("baseline_generate_set", |b| {
        b.iter(|| black_box(synthesize(&model, &spec).unwrap_or_else(|e| panic!("{e}"))))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
