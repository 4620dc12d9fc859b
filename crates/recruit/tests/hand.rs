//! Recruitment on the default hand (42 muscles, lumbricals on the FDP
//! tendons, the extensor mechanism): moment balance at random postures and
//! speeds for torques the muscles can deliver.

use digitus_math::Real;
use digitus_model::{CompiledModel, hand};
use digitus_muscle::HillMuscle;
use digitus_recruit::{Criterion, Frame, Options, Recruiter};
use rand::{Rng, SeedableRng};

/// Σᵢ rᵢⱼ Fᵢ(aᵢ) at (q, q̇) for given activations, each muscle's force
/// from the muscle crate directly (rigid tendon: fibre length from L − lₛᵀ,
/// F = (a F₀ f_L f_V + F₀ f_PE) cos α) and the moment arms from the model.
fn muscle_torque(cm: &CompiledModel, q: &[Real], qdot: &[Real], a: &[Real]) -> Vec<Real> {
    let poses = cm.skeleton.poses(q).unwrap_or_else(|e| panic!("{e}"));
    let geometry = cm
        .muscles_geometry(&poses)
        .unwrap_or_else(|e| panic!("{e}"));
    let mut tau = vec![0.0; q.len()];
    for (m, g) in geometry.iter().enumerate() {
        let hill = HillMuscle::new(
            cm.muscles[m]
                .hill
                .as_ref()
                .unwrap_or_else(|| panic!("hill")),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let l_dot: Real = -g
            .moment_arms
            .iter()
            .zip(qdot)
            .map(|(r, v)| r * v)
            .sum::<Real>();
        let lm = hill.rigid_tendon_fiber_length(g.length);
        let st = hill.state_at(g.length, lm, hill.rigid_fiber_velocity(lm, l_dot), a[m]);
        let f = (st.active_force + st.passive_force) * st.pennation.cos();
        for (t, r) in tau.iter_mut().zip(&g.moment_arms) {
            *t += r * f;
        }
    }
    tau
}

/// Σ r F of the recruited forces balances τ at every free coordinate to
/// 1e-8 N·m, for Σ a² and min/max, at random postures (within the middle
/// 70 % of every range), speeds up to 2 rad/s and torques from random
/// activations in [0.02, 0.4] (feasible by construction).
#[test]
fn moment_balance_on_the_default_hand() {
    let cm = hand::default_hand()
        .compile()
        .unwrap_or_else(|e| panic!("{e}"));
    let sk = &cm.skeleton;
    let n_m = cm.muscles.len();
    assert!(n_m >= 40);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let mut frames = Vec::new();
    let mut generating = Vec::new();
    for k in 0..8 {
        let q: Vec<Real> = sk
            .coordinates()
            .iter()
            .map(|c| {
                let (lo, hi) = (c.range[0], c.range[1]);
                let mid = 0.5 * (lo + hi);
                mid + 0.35 * (hi - lo) * rng.random_range(-1.0..1.0)
            })
            .collect();
        let qdot: Vec<Real> = (0..q.len()).map(|_| rng.random_range(-2.0..2.0)).collect();
        let a: Vec<Real> = (0..n_m).map(|_| rng.random_range(0.02..0.4)).collect();
        let torque = muscle_torque(&cm, &q, &qdot, &a);
        generating.push(a);
        frames.push(Frame {
            time: 0.01 * k as Real,
            q,
            qdot,
            torque,
        });
    }
    for criterion in [Criterion::Quadratic, Criterion::MinMax] {
        let mut r = Recruiter::new(
            &cm,
            Options {
                criterion,
                ..Options::default()
            },
        )
        .unwrap_or_else(|e| panic!("{e}"));
        // every free coordinate of the default hand is crossed by a muscle
        let free = (0..sk.n_coordinates())
            .filter(|&c| sk.is_free(digitus_body::CoordinateIndex(c)))
            .count();
        assert_eq!(r.balanced().len(), free);
        let sol = r.run(&frames).unwrap_or_else(|e| panic!("{e}"));
        for ((f, s), g) in frames.iter().zip(&sol.frames).zip(&generating) {
            assert!(s.activations.iter().all(|a| (0.0..=1.0).contains(a)));
            // the activations that made τ are one feasible point: the
            // optimum is no worse
            let (opt, feasible) = match criterion {
                Criterion::MinMax => (
                    s.max_activation(),
                    g.iter().fold(0.0, |m: Real, a| m.max(*a)) + 1e-6 * n_m as Real,
                ),
                _ => (
                    s.activations.iter().map(|a| a * a).sum(),
                    g.iter().map(|a| a * a).sum::<Real>(),
                ),
            };
            assert!(
                opt <= feasible,
                "{criterion:?}: optimum {opt} above a feasible {feasible}"
            );
            let achieved = muscle_torque(&cm, &f.q, &f.qdot, &s.activations);
            for (j, (t, m)) in f.torque.iter().zip(&achieved).enumerate() {
                assert!(
                    (t - m).abs() <= 1e-8,
                    "{criterion:?} t = {}: {} balance {m} against {t}",
                    f.time,
                    sk.coordinates()[j].name
                );
            }
        }
    }
}
