//! Rigid-body dynamics of the whole default hand (21 segments, 23
//! coordinates): one forward-dynamics evaluation (kinematics, mass matrix by
//! CRBA, bias forces by RNEA, Cholesky solve), and its parts.
//!
//! Baseline in the same process: the mass matrix built column by column
//! from n inverse-dynamics calls (the unit-acceleration method), which CRBA
//! replaces.

use criterion::{Criterion, criterion_group, criterion_main};
use digitus_model::hand;
use rand::{Rng, SeedableRng};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let model = hand::default_hand()
        .compile()
        .unwrap_or_else(|e| panic!("{e}"));
    let s = &model.skeleton;
    let n = s.n_coordinates();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let q: Vec<f64> = s
        .coordinates()
        .iter()
        .map(|c| rng.random_range(c.range[0]..=c.range[1]))
        .collect();
    let qdot: Vec<f64> = (0..n).map(|_| rng.random_range(-3.0..3.0)).collect();
    let tau: Vec<f64> = (0..n).map(|_| rng.random_range(-0.01..0.01)).collect();
    let g = model.gravity;

    c.bench_function("hand/poses", |b| b.iter(|| s.poses(black_box(&q))));
    let poses = s.poses(&q).unwrap_or_else(|e| panic!("{e}"));
    c.bench_function("hand/mass_matrix_crba", |b| {
        b.iter(|| s.mass_matrix(black_box(&poses)))
    });
    c.bench_function("hand/mass_matrix_baseline_n_rnea", |b| {
        let zero = vec![0.0; n];
        b.iter(|| {
            let mut cols = Vec::with_capacity(n);
            for k in 0..n {
                let mut e = vec![0.0; n];
                e[k] = 1.0;
                let col =
                    s.inverse_dynamics_at(&poses, &zero, &e, &nalgebra::Vector3::zeros(), &[]);
                cols.push(col);
            }
            black_box(cols)
        })
    });
    c.bench_function("hand/bias_forces_rnea", |b| {
        b.iter(|| s.bias_forces(black_box(&poses), black_box(&qdot), &g))
    });
    c.bench_function("hand/forward_dynamics", |b| {
        b.iter(|| s.forward_dynamics(black_box(&q), black_box(&qdot), black_box(&tau), &g))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
