//! Seed 000's PD-controlled grasp (issue 10): a 12-joint, 1 s grasp of the
//! default hand (MCP, PIP and DIP flexion of digits 2-5, sampled at 100 Hz)
//! simulated digit by digit on their own skeletons by Dormand-Prince 5(4)
//! (`PdMethod::Chains`, the default) and, as the in-process baseline, on the
//! whole 23-coordinate skeleton by ESDIRK3(2) (`PdMethod::WholeSkeleton`,
//! the first implementation); the least-squares identification of one
//! trial (4 digits × 9 parameters, from the descriptor start) and the
//! paper's search (Fig. 2) on the same trial. Default tolerances (rtol
//! 1e-8, atol 1e-10; the least-squares fit's own simulations at its
//! default, Rosenbrock-W chains at rtol 1e-3, atol 1e-5, and also by
//! Dormand-Prince at the data's 1e-8). The fit's simulations alone:
//! Rosenbrock-W at rtol 1e-3 against Dormand-Prince at rtol 1e-6 (the
//! fit's before).

use criterion::{Criterion, criterion_group, criterion_main};
use digitus_control::identify::{
    LsqOptions, Measured, SearchOptions, descriptor_estimate, least_squares, paper_search,
};
use digitus_control::{JointControl, PdMethod, PdOptions, simulate};
use digitus_math::Real;
use std::hint::black_box;

/// The trial of the tests (crates/control/tests/hand.rs, `digit`): gains
/// for ωₙ = 10 rad/s and ζ = 0.9 of each joint's mass-matrix diagonal, the
/// bound at half the initial PD torque, the PIP's and DIP's scaled by 5 and
/// 25 so that the MCP's acceleration does not throw them.
fn trial(c: &digitus_model::CompiledModel) -> Vec<JointControl> {
    let sk = &c.skeleton;
    let mut q = sk.default_q();
    let mut spec = Vec::new();
    for d in 2..=5 {
        for (j, from, to, scale) in [
            ("mcp", 0.05, 1.2, 1.0),
            ("pip", 0.1, 1.3, 5.0),
            ("dip", 0.05, 0.7, 25.0),
        ] {
            let name = format!("{j}{d}_flex");
            let i = c
                .coordinate(&name)
                .unwrap_or_else(|e| panic!("{e}"))
                .index();
            q[i] = from;
            spec.push((name, i, from, to, scale));
        }
    }
    let m = sk.mass_matrix(&sk.poses(&q).unwrap_or_else(|e| panic!("{e}")));
    spec.into_iter()
        .enumerate()
        .map(|(k, (name, i, from, to, s))| {
            let w = 10.0 * (1.0 + 0.1 * (k % 3) as Real);
            let kp = m[(i, i)] * w * w * s;
            JointControl {
                coordinate: name,
                kp,
                kd: 1.8 * m[(i, i)] * w * (s as Real).sqrt(),
                m_max: 0.5 * kp * (to - from),
                initial: from,
                terminal: to,
            }
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let hand = digitus_model::hand::default_hand()
        .compile()
        .unwrap_or_else(|e| panic!("{e}"));
    let joints = trial(&hand);
    let times: Vec<Real> = (0..=100).map(|k| k as Real * 0.01).collect();
    let chains = PdOptions::default();
    let whole = PdOptions {
        method: PdMethod::WholeSkeleton,
        ..PdOptions::default()
    };
    let mut g = c.benchmark_group("grasp_12dof_1s");
    g.sample_size(10);
    g.bench_function("chains_dopri5", |b| {
        b.iter(|| black_box(simulate(&hand, &joints, &times, None, &chains).unwrap()))
    });
    g.bench_function("whole_skeleton_esdirk", |b| {
        b.iter(|| black_box(simulate(&hand, &joints, &times, None, &whole).unwrap()))
    });
    // the fit's own simulations: Rosenbrock-W at its rtol 1e-3 against
    // Dormand-Prince at the fit's previous rtol 1e-6
    let loose = |method, rtol: Real| PdOptions {
        method,
        relative_tolerance: rtol,
        absolute_tolerance: 1e-2 * rtol,
        ..PdOptions::default()
    };
    // (the speeds' absolute tolerance 30 s⁻¹ times the angles', as the fit's)
    let fit_w = PdOptions {
        velocity_tolerance: Some(3e-4),
        ..loose(PdMethod::StiffChains, 1e-3)
    };
    let fit_dp = loose(PdMethod::Chains, 1e-6);
    g.bench_function("stiff_chains_rosenbrock_w_rtol_1e-3", |b| {
        b.iter(|| black_box(simulate(&hand, &joints, &times, None, &fit_w).unwrap()))
    });
    g.bench_function("chains_dopri5_rtol_1e-6", |b| {
        b.iter(|| black_box(simulate(&hand, &joints, &times, None, &fit_dp).unwrap()))
    });
    g.finish();

    let g0 = simulate(&hand, &joints, &times, None, &chains).unwrap_or_else(|e| panic!("{e}"));
    let measured = Measured {
        times: times.clone(),
        names: g0.names,
        angles: g0.angles,
        terminal: Some(joints.iter().map(|j| j.terminal).collect()),
    };
    let start = descriptor_estimate(&hand, &measured, None).unwrap_or_else(|e| panic!("{e}"));
    // the default fit (its simulations by Rosenbrock-W at rtol 1e-3, atol
    // 1e-5, a finite-difference step of 1e-3) and the fit at the data's
    // tolerance (Dormand-Prince at rtol 1e-8, step 1e-4)
    let tight = LsqOptions {
        step: 1e-4,
        fit_tolerances: None,
        fit_method: None,
        ..LsqOptions::default()
    };
    let fit_with = |lsq: &LsqOptions| {
        least_squares(&hand, &measured, &start, None, &chains, lsq)
            .unwrap_or_else(|e| panic!("{e}"))
    };
    // one fit each outside the timing: how well it recovers the trial
    for (what, lsq) in [
        ("default", &LsqOptions::default()),
        ("at the data's tolerance", &tight),
    ] {
        let fit = fit_with(lsq);
        let worst = fit
            .joints
            .iter()
            .zip(&joints)
            .flat_map(|(f, t)| {
                [
                    (f.kp - t.kp) / t.kp,
                    (f.kd - t.kd) / t.kd,
                    (f.m_max - t.m_max) / t.m_max,
                ]
            })
            .fold(0.0, |m: Real, e| m.max(e.abs()));
        eprintln!(
            "least squares, 12 joints, {what}: largest relative parameter error {worst:.1e}, {} iterations, {} simulations",
            fit.iterations, fit.simulations
        );
    }
    let mut g = c.benchmark_group("identify_12_joints");
    g.sample_size(10);
    g.bench_function("least_squares", |b| {
        b.iter(|| black_box(fit_with(&LsqOptions::default())))
    });
    g.bench_function("least_squares_rtol_1e-8", |b| {
        b.iter(|| black_box(fit_with(&tight)))
    });
    g.bench_function("paper_search", |b| {
        b.iter(|| {
            black_box(
                paper_search(
                    &hand,
                    &measured,
                    &start,
                    None,
                    &chains,
                    &SearchOptions::default(),
                )
                .unwrap(),
            )
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
