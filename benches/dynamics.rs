//! Rigid-body dynamics of the whole default hand (21 segments, 23
//! coordinates): one forward-dynamics evaluation (kinematics, mass matrix by
//! CRBA, bias forces by RNEA, Cholesky solve), and its parts.
//!
//! Baseline in the same process: the mass matrix built column by column
//! from n inverse-dynamics calls (the unit-acceleration method), which CRBA
//! replaces.
//!
//! One digit (MCP, PIP, DIP flexion of the index, every other coordinate
//! held): the accelerations by its `SerialChain` (the PD grasp's
//! right-hand side, issue 10) against the tree's allocation-free
//! `forward_dynamics_into` with the other coordinates prescribed; at a
//! random posture (its MCP abducted: the general chain) and with the held
//! coordinates at their defaults (parallel hinges: the planar chain).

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

    let digit: Vec<_> = ["mcp2_flex", "pip2_flex", "dip2_flex"]
        .iter()
        .map(|c| s.coordinate(c).unwrap_or_else(|| panic!("{c}")))
        .collect();
    let held: Vec<_> = (0..n)
        .map(digitus_body::CoordinateIndex)
        .filter(|c| !s.is_coupled(*c) && !digit.contains(c))
        .map(|c| (c, 0.0))
        .collect();
    let mut u = vec![0.0; n];
    let (mut qd, mut ud, mut td) = ([0.0; 3], [0.0; 3], [0.0; 3]);
    for (k, c) in digit.iter().enumerate() {
        u[c.index()] = qdot[c.index()];
        (qd[k], ud[k], td[k]) = (q[c.index()], qdot[c.index()], tau[c.index()]);
    }
    let chain = s
        .serial_chain(&q, &digit)
        .unwrap_or_else(|| panic!("the index is a chain"));
    let mut work = digitus_body::DynamicsWorkspace::default();
    let mut out = [0.0; 3];
    // the two agree (crates/body/src/serial.rs tests the chain in general)
    chain
        .forward_dynamics(&qd, &ud, &td, &g, &mut out)
        .unwrap_or_else(|e| panic!("{e}"));
    let tree = s
        .forward_dynamics_into(&q, &u, &tau, &g, &held, &mut work)
        .unwrap_or_else(|e| panic!("{e}"));
    for (k, c) in digit.iter().enumerate() {
        let e = tree[c.index()];
        assert!(
            (out[k] - e).abs() < 1e-9 * e.abs().max(1.0),
            "{} vs {e}",
            out[k]
        );
    }
    c.bench_function("digit/serial_chain", |b| {
        b.iter(|| {
            chain
                .forward_dynamics(black_box(&qd), black_box(&ud), &td, &g, &mut out)
                .unwrap_or_else(|e| panic!("{e}"));
            black_box(out)
        })
    });
    // the same digit with its MCP abduction (and every other held
    // coordinate) at the default posture: its hinges are parallel, the
    // chain runs in its plane
    let mut q_flat = s.default_q();
    for (k, c) in digit.iter().enumerate() {
        q_flat[c.index()] = qd[k];
    }
    let flat = s
        .serial_chain(&q_flat, &digit)
        .unwrap_or_else(|| panic!("the index is a chain"));
    c.bench_function("digit/serial_chain_planar", |b| {
        b.iter(|| {
            flat.forward_dynamics(black_box(&qd), black_box(&ud), &td, &g, &mut out)
                .unwrap_or_else(|e| panic!("{e}"));
            black_box(out)
        })
    });
    c.bench_function("digit/tree_held_baseline", |b| {
        b.iter(|| {
            black_box(
                s.forward_dynamics_into(black_box(&q), black_box(&u), &tau, &g, &held, &mut work)
                    .unwrap_or_else(|e| panic!("{e}"))[0],
            )
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
