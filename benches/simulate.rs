//! The 7-second pronated tenodesis simulation of the default digitus hand
//! (validation/tenodesis/digitus_pronated.toml) and of the ARMS hand-wrist
//! model 4.3 (validation/tenodesis/pronated.toml; the model from
//! `../shared` or `$DIGITUS_SHARED`, skipped without): wall time per run; the real-time
//! factor is 7 s over it. In the same process: the same protocol with the
//! muscles at static equilibrium (no fibre or activation states), and the
//! baseline with the extrinsic muscles replaced by single-joint curves (no
//! path evaluation during the run).

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::PathBuf;

fn bench(c: &mut Criterion) {
    let root = std::env::var_os("DIGITUS_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"));
    let file = root.join("models/arms-hand-wrist-4.3/Hand_Wrist_Model_for_development.osim");
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("validation/tenodesis");
    // the default hand needs nothing from ../shared
    let hand = digitus_model::hand::default_hand();
    let p = digitus_sim::protocol::read(&dir.join("digitus_pronated.toml"))
        .unwrap_or_else(|e| panic!("{e}"));
    let mut g = c.benchmark_group("tenodesis_7s");
    g.sample_size(10);
    g.bench_function("digitus_pronated", |b| {
        b.iter(|| {
            black_box(digitus_sim::run::simulate(&hand, &p, None).unwrap_or_else(|e| panic!("{e}")))
        })
    });
    let Ok(imp) = digitus_osim::import_file(&file) else {
        g.finish();
        eprintln!("simulate bench skipped: {} not found", file.display());
        return;
    };
    let read = |case: &str| {
        digitus_sim::protocol::read(&dir.join(format!("{case}.toml")))
            .unwrap_or_else(|e| panic!("{e}"))
    };
    let mut quasi_static = read("pronated");
    quasi_static.muscle_states = digitus_sim::system::MuscleStates::Equilibrium;
    for (case, p) in [
        ("pronated", read("pronated")),
        ("pronated_muscles_at_equilibrium", quasi_static),
        ("pronated_single_joint", read("pronated_single_joint")),
    ] {
        g.bench_function(case, |b| {
            b.iter(|| {
                black_box(
                    digitus_sim::run::simulate(&imp.model, &p, None)
                        .unwrap_or_else(|e| panic!("{e}")),
                )
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
