//! Inverse dynamics of 1,000 frames of the whole default hand (23
//! coordinates, every passive joint mechanism on): zero-phase 20 Hz
//! filter, 9-point finite differences, RNEA and passive joint torques per
//! frame (`digitus_inverse::solve`), and the per-frame part alone.

use criterion::{Criterion, criterion_group, criterion_main};
use digitus_inverse::{Recorded, Smoothing, solve, torques};
use digitus_model::hand;
use digitus_motion::{Metadata, Table};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut m = hand::default_hand();
    for name in [
        "joint_viscoelasticity",
        "joint_damping",
        "intrinsic_passive",
    ] {
        m.set_enabled(name, true).unwrap_or_else(|e| panic!("{e}"));
    }
    let model = m.compile().unwrap_or_else(|e| panic!("{e}"));
    let sk = &model.skeleton;
    // 10 s at 100 Hz: every coordinate sweeps its range at its own rate
    let names: Vec<String> = sk.coordinates().iter().map(|c| c.name.clone()).collect();
    let time: Vec<f64> = (0..1000).map(|i| i as f64 * 0.01).collect();
    let rows = time
        .iter()
        .map(|t| {
            sk.coordinates()
                .iter()
                .enumerate()
                .map(|(k, c)| {
                    let mid = 0.5 * (c.range[0] + c.range[1]);
                    let half = 0.4 * (c.range[1] - c.range[0]);
                    mid + half * (2.0 * std::f64::consts::PI * (0.3 + 0.05 * k as f64) * t).sin()
                })
                .collect()
        })
        .collect();
    let table = Table::new(names, Some(time), rows)
        .unwrap_or_else(|e| panic!("{e}"))
        .with_meta(Metadata {
            in_degrees: Some(false),
            ..Metadata::default()
        });
    let rec = Recorded::from_table(&model, &table, "bench").unwrap_or_else(|e| panic!("{e}"));
    let smoothing = Smoothing::default();
    c.bench_function("inverse/hand_1000_frames", |b| {
        b.iter(|| solve(&model, black_box(&rec), &smoothing, None))
    });
    let kin = rec
        .kinematics(&model, &smoothing)
        .unwrap_or_else(|e| panic!("{e}"));
    c.bench_function("inverse/hand_1000_frames_rnea_passive", |b| {
        b.iter(|| torques(&model, black_box(&kin), None, "bench"))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
