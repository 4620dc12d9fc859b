//! Hill muscle-tendon units: one static equilibrium solve (passive and
//! active, elastic tendon) against the rigid-tendon solve as the baseline in
//! the same process; and, on ARMS 4.3 (from `../shared` or
//! `$DIGITUS_SHARED`, skipped without), one passive-torque grid of FDSI,
//! FDPI, EDCI and EIP about the index MCP over MCP −45..90° × wrist −60..60°
//! (136 × 121 postures, paths precomputed) and the whole tendon-slack fit
//! on that grid from the MoBL-ARMS 4.1 values.

use criterion::{Criterion, criterion_group, criterion_main};
use digitus_fit::slack::{FitSpec, fit_with_geometry, geometry, passive_torque, units};
use digitus_fit::torques::TorqueMeasurement;
use digitus_muscle::{Activation, HillModel, HillMuscle, Millard2012, MuscleTendon};
use std::hint::black_box;
use std::path::PathBuf;

fn fdp(rigid: bool) -> HillMuscle {
    HillMuscle::new(&MuscleTendon {
        max_isometric_force: 91.0,
        optimal_fiber_length: 0.075,
        tendon_slack_length: 0.3062,
        pennation_at_optimal: 0.122,
        max_contraction_velocity: 10.0,
        activation: Activation {
            minimum: 0.0,
            ..Activation::default()
        },
        model: HillModel::Millard2012(Millard2012 {
            rigid_tendon: rigid,
            ..Millard2012::default()
        }),
    })
    .unwrap_or_else(|e| panic!("{e}"))
}

fn bench(c: &mut Criterion) {
    let (elastic, rigid) = (fdp(false), fdp(true));
    let mut g = c.benchmark_group("muscle");
    g.bench_function("equilibrium_passive", |b| {
        b.iter(|| black_box(elastic.equilibrium(black_box(0.395), 0.0)))
    });
    g.bench_function("equilibrium_active", |b| {
        b.iter(|| black_box(elastic.equilibrium(black_box(0.395), 0.5)))
    });
    g.bench_function("equilibrium_rigid_tendon_baseline", |b| {
        b.iter(|| black_box(rigid.equilibrium(black_box(0.395), 0.5)))
    });
    g.finish();

    let root = std::env::var_os("DIGITUS_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"));
    let file = root.join("models/arms-hand-wrist-4.3/Hand_Wrist_Model_for_development.osim");
    let Ok(imp) = digitus_osim::import_file(&file) else {
        eprintln!("ARMS benches skipped: {} not found", file.display());
        return;
    };
    let model = imp.model.compile().unwrap_or_else(|e| panic!("{e}"));
    let names: Vec<String> = ["FDSI", "FDPI", "EDCI", "EIP"].map(String::from).to_vec();
    let mut data = Vec::new();
    for mcp in -45..=90 {
        for wrist in -60..=60 {
            data.push(TorqueMeasurement {
                line: 0,
                joint: "2mcp_flexion".into(),
                torque: 0.0,
                posture: vec![
                    ("2mcp_flexion".into(), f64::from(mcp).to_radians()),
                    ("flexion".into(), f64::from(wrist).to_radians()),
                ],
            });
        }
    }
    let found = units(&model, &names).unwrap_or_else(|e| panic!("{e}"));
    let indices: Vec<usize> = found.iter().map(|(m, _)| *m).collect();
    let truth: Vec<HillMuscle> = found.into_iter().map(|(_, u)| u).collect();
    let t = std::time::Instant::now();
    let geo = geometry(&model, &data, &indices).unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "ARMS grid: {} postures, paths in {:?}",
        data.len(),
        t.elapsed()
    );
    let n = data.len();
    let grid = |units: &[HillMuscle]| -> f64 {
        (0..n)
            .map(|k| {
                passive_torque(units, &geo.lengths[k], &geo.moment_arms[k])
                    .map(|(t, _)| t)
                    .unwrap_or(f64::NAN)
            })
            .sum()
    };
    for (k, d) in data.iter_mut().enumerate() {
        d.torque = passive_torque(&truth, &geo.lengths[k], &geo.moment_arms[k])
            .unwrap_or_else(|e| panic!("{e}"))
            .0;
    }
    let mut start = truth.clone();
    for (u, ls) in start.iter_mut().zip([0.275, 0.3015, 0.365, 0.21]) {
        u.set_tendon_slack_length(ls)
            .unwrap_or_else(|e| panic!("{e}"));
    }
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let spec = FitSpec::slack_lengths(&refs);
    let mut g = c.benchmark_group("arms_passive");
    g.sample_size(10);
    g.bench_function("torque_grid_4_muscles_136x121", |b| {
        b.iter(|| black_box(grid(black_box(&truth))))
    });
    g.bench_function("slack_fit_136x121_from_mobl", |b| {
        b.iter(|| {
            black_box(
                fit_with_geometry(start.clone(), &geo, &data, &spec)
                    .unwrap_or_else(|e| panic!("{e}")),
            )
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
