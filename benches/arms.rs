//! The imported ARMS hand-wrist model 4.3 (McFarland et al. 2022; read from
//! `../shared/models`, or `$DIGITUS_SHARED/models`): all 43 muscle lengths
//! and moment arms at one posture, and a sweep of every muscle over every
//! coordinate it crosses at 61 angles. Baseline in the same process: the
//! same muscles with their wrap obstacles removed (via points only).
//!
//! Skipped with a message when the shared models are not there.

use criterion::{Criterion, criterion_group, criterion_main};
use digitus_model::CompiledModel;
use std::hint::black_box;
use std::path::PathBuf;

fn arms() -> Option<CompiledModel> {
    let root = std::env::var_os("DIGITUS_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"));
    let file = root.join("models/arms-hand-wrist-4.3/Hand_Wrist_Model_for_development.osim");
    match digitus_osim::import_file(&file) {
        Ok(imp) => Some(imp.model.compile().unwrap_or_else(|e| panic!("{e}"))),
        Err(e) => {
            eprintln!("arms bench skipped: {e}");
            None
        }
    }
}

/// Lengths and moment arms of every muscle at `q`; failed wraps count as
/// evaluations (the sweep's result is what matters, not its success).
fn all_muscles(c: &CompiledModel, q: &[f64]) -> f64 {
    let poses = c.skeleton.poses(q).unwrap_or_else(|e| panic!("{e}"));
    (0..c.muscles.len())
        .filter_map(|m| c.muscle_geometry(&poses, m).ok())
        .map(|g| g.length + g.moment_arms.iter().sum::<f64>())
        .sum()
}

fn bench(cr: &mut Criterion) {
    let Some(c) = arms() else { return };
    let sk = &c.skeleton;
    let mut via_only = c.clone();
    for m in &mut via_only.muscles {
        m.path.obstacles.clear();
    }
    let q = sk.default_q();
    let mut g = cr.benchmark_group("arms");
    g.bench_function("43_muscles_lengths_and_moment_arms", |b| {
        b.iter(|| black_box(all_muscles(&c, black_box(&q))))
    });
    g.bench_function("43_muscles_via_points_only_baseline", |b| {
        b.iter(|| black_box(all_muscles(&via_only, black_box(&q))))
    });
    // the sweep: every (muscle, crossed coordinate) pair, 61 angles over
    // the coordinate's range, the others at their defaults
    let pairs: Vec<(usize, usize)> = (0..c.muscles.len())
        .flat_map(|m| {
            c.crossed_coordinates(m)
                .into_iter()
                .map(move |k| (m, k.index()))
        })
        .collect();
    eprintln!(
        "arms sweep: {} muscle-coordinate pairs x 61 angles",
        pairs.len()
    );
    let sweep = |model: &CompiledModel| -> f64 {
        let mut total = 0.0;
        for &(m, k) in &pairs {
            let [lo, hi] = sk.coordinates()[k].range;
            for i in 0..61 {
                let mut q = sk.default_q();
                q[k] = lo + (hi - lo) * i as f64 / 60.0;
                sk.apply_couplers(&mut q);
                let poses = sk.poses(&q).unwrap_or_else(|e| panic!("{e}"));
                if let Ok(geo) = model.muscle_geometry(&poses, m) {
                    total += geo.length + geo.moment_arms[k];
                }
            }
        }
        total
    };
    g.sample_size(10);
    g.bench_function("sweep_61_angles", |b| b.iter(|| black_box(sweep(&c))));
    g.bench_function("sweep_61_angles_via_points_only_baseline", |b| {
        b.iter(|| black_box(sweep(&via_only)))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
