//! Static equilibrium of Millard muscle-tendon units: force balance over a
//! dense grid of lengths and activations, the passive unit slack below
//! lₛᵀ + l₀ᴹ cos α₀ (seed 002 eq. 8) and monotone above, rigid and elastic
//! tendons agreeing as the tendon stiffens, the slack-length sensitivity
//! against finite differences, fibre velocities that balance the forces,
//! and activation dynamics against their closed form.

use digitus_muscle::{
    Activation, HillModel, HillMuscle, Millard2012, MuscleCurves, MuscleTendon, Status,
};

/// An index-finger flexor sized like ARMS 4.3's FDPI (F₀ 91 N, l₀ᴹ 7.5 cm,
/// lₛᵀ 30.6 cm, 7° pennation).
fn fdp(model: Millard2012, minimum_activation: f64) -> MuscleTendon {
    MuscleTendon {
        max_isometric_force: 91.0,
        optimal_fiber_length: 0.075,
        tendon_slack_length: 0.3062,
        pennation_at_optimal: 7f64.to_radians(),
        max_contraction_velocity: 10.0,
        activation: Activation {
            minimum: minimum_activation,
            ..Activation::default()
        },
        model: HillModel::Millard2012(model),
    }
}

fn unit(p: &MuscleTendon) -> HillMuscle {
    HillMuscle::new(p).unwrap_or_else(|e| panic!("{e}"))
}

/// Every converged state balances: F₀ f_T(lᵀ/lₛᵀ) = (Fᴬ + Fᴾ) cos α to
/// 1e-9 F₀, with L = lᵀ + lᴹ cos α and lᴹ sin α = l₀ᴹ sin α₀.
#[test]
fn equilibrium_balances_over_a_dense_grid() {
    let p = fdp(Millard2012::default(), 0.0);
    let u = unit(&p);
    let c = u.curves();
    let h = p.optimal_fiber_length * p.pennation_at_optimal.sin();
    let (mut converged, mut other) = (0, 0);
    for a in [0.0, 0.01, 0.1, 0.5, 1.0] {
        for i in 0..=400 {
            let l = 0.30 + 0.12 * i as f64 / 400.0;
            let s = u
                .equilibrium(l, a)
                .unwrap_or_else(|e| panic!("L {l}, a {a}: {e}"));
            let cos = s.pennation.cos();
            assert!((s.fiber_length * s.pennation.sin() - h).abs() < 1e-12);
            assert!((s.tendon_length + s.fiber_length * cos - l).abs() < 1e-12);
            let ft = p.max_isometric_force
                * c.tendon_force_length(s.tendon_length / p.tendon_slack_length)[0];
            let lm = s.fiber_length / p.optimal_fiber_length;
            let fm = p.max_isometric_force
                * (a * c.active_force_length(lm)[0] + c.fiber_force_length(lm)[0]);
            match s.status {
                Status::Converged => {
                    converged += 1;
                    assert!(
                        (ft - fm * cos).abs() < 1e-9 * p.max_isometric_force,
                        "L {l}, a {a}: {ft} vs {}",
                        fm * cos
                    );
                    assert!((s.tendon_force - ft).abs() < 1e-12);
                }
                Status::Slack => {
                    other += 1;
                    assert_eq!(s.tendon_force, 0.0);
                }
                Status::FiberAtMinimum => {
                    other += 1;
                    assert!((s.fiber_length - u.min_fiber_length()).abs() < 1e-15);
                }
            }
        }
    }
    // below lₛᵀ + l₀ᴹ cos α₀ ≈ 0.381 m the passive unit is slack; the
    // grid's upper 60 % converges at every activation
    assert!(
        converged > 1100,
        "{converged} converged, {other} at a limit"
    );
}

/// Passive (a = 0): zero force while L ≤ lₛᵀ + √(l₀ᴹ² − h²) (tendon slack and
/// fibre below its passive slack length), then positive and increasing.
#[test]
fn passive_force_is_zero_below_slack_and_monotone_above() {
    let p = fdp(Millard2012::default(), 0.0);
    let u = unit(&p);
    let l0 = p.optimal_fiber_length;
    let threshold = p.tendon_slack_length + l0 * p.pennation_at_optimal.cos();
    let mut last = 0.0;
    for i in 0..=2000 {
        let l = threshold - 0.02 + 0.08 * i as f64 / 2000.0;
        let s = u.equilibrium(l, 0.0).unwrap_or_else(|e| panic!("{e}"));
        if l <= threshold - 1e-12 {
            assert_eq!(s.tendon_force, 0.0, "L {l}");
            assert_eq!(s.status, Status::Slack);
        } else if l > threshold + 1e-6 {
            assert!(s.tendon_force > 0.0, "L {l}");
        }
        assert!(s.tendon_force >= last, "not monotone at L {l}");
        last = s.tendon_force;
    }
    assert!(last > 10.0, "{last} N at the longest length");
}

/// As the tendon stiffens (strain at F₀ 0.049 → 0.0005), the elastic
/// unit's force approaches the rigid-tendon unit's.
#[test]
fn rigid_and_elastic_tendon_agree_in_the_stiff_limit() {
    let mut stiff = Millard2012::default();
    stiff.tendon_force_length.strain_at_one_norm_force = 0.0005;
    let mut rigid = stiff.clone();
    rigid.rigid_tendon = true;
    let (pe, pr) = (fdp(stiff, 0.0), fdp(rigid, 0.0));
    let (ue, ur) = (unit(&pe), unit(&pr));
    for a in [0.0, 0.3, 1.0] {
        for l in [0.37, 0.38, 0.39, 0.40] {
            let e = ue.equilibrium(l, a).unwrap_or_else(|e| panic!("{e}"));
            let r = ur.equilibrium(l, a).unwrap_or_else(|e| panic!("{e}"));
            // a strain of at most 0.0005 lₛᵀ ≈ 0.15 mm changes the fibre
            // length by that much: force differences of order F₀·f'·Δl̃
            assert!(
                (e.tendon_force - r.tendon_force).abs() < 0.02 * pe.max_isometric_force,
                "a {a}, L {l}: {} vs {}",
                e.tendon_force,
                r.tendon_force
            );
            assert!((e.fiber_length - r.fiber_length).abs() < 2e-4);
        }
    }
}

/// ∂Fᵀ/∂lₛᵀ from implicit differentiation against central differences.
#[test]
fn slack_sensitivity_matches_finite_differences() {
    let p = fdp(Millard2012::default(), 0.0);
    for a in [0.0, 0.5] {
        for l in [0.385, 0.395, 0.41] {
            let mut u = unit(&p);
            let s = u.equilibrium(l, a).unwrap_or_else(|e| panic!("{e}"));
            let analytic = u.tendon_force_slack_sensitivity(&s, a);
            let h = 1e-7;
            let force = |u: &mut HillMuscle, ls: f64| {
                u.set_tendon_slack_length(ls)
                    .unwrap_or_else(|e| panic!("{e}"));
                u.equilibrium(l, a)
                    .unwrap_or_else(|e| panic!("{e}"))
                    .tendon_force
            };
            let fd = (force(&mut u, p.tendon_slack_length + h)
                - force(&mut u, p.tendon_slack_length - h))
                / (2.0 * h);
            assert!(
                (analytic - fd).abs() < 1e-4 * fd.abs().max(1.0),
                "a {a}, L {l}: {analytic} vs {fd}"
            );
            // passive, a longer tendon is slacker (active, on the
            // descending limb, it may pull harder)
            if a == 0.0 {
                assert!(
                    analytic < 0.0 || s.tendon_force == 0.0,
                    "{analytic} at {s:?}"
                );
            }
        }
    }
}

/// With fibre damping the fibre velocity exists at zero activation (seed
/// 002's passive muscles) and balances the forces; without damping and
/// without activation it is refused with a clear message.
#[test]
fn fiber_velocity_balances_forces_even_when_passive() {
    let p = fdp(Millard2012::default(), 0.0);
    let u = unit(&p);
    let l = 0.40;
    let eq = u.equilibrium(l, 0.0).unwrap_or_else(|e| panic!("{e}"));
    // at the equilibrium fibre length the velocity is zero
    let v0 = u
        .fiber_velocity(l, eq.fiber_length, 0.0)
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(v0.abs() < 1e-9, "{v0}");
    // a fibre longer than its equilibrium must shorten, and the forces at
    // that velocity balance
    for a in [0.0, 0.4] {
        let lm = eq.fiber_length * 1.02;
        let v = u
            .fiber_length_derivative(l, lm, a)
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(v < 0.0, "{v}");
        let s = u.state_at(l, lm, v, a);
        assert!(s.residual.abs() < 1e-9, "a {a}: residual {}", s.residual);
    }
    let undamped = Millard2012 {
        fiber_damping: 0.0,
        ..Millard2012::default()
    };
    let p = fdp(undamped, 0.01);
    let u = unit(&p);
    let e = u
        .fiber_velocity(l, eq.fiber_length, 0.0)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.contains("fibre damping"), "{e}");
}

/// ȧ = (u − a)/τ with τ = τₐ(0.5 + 1.5a) rising, τ_d/(0.5 + 1.5a) falling.
#[test]
fn activation_dynamics_closed_form() {
    let u = unit(&fdp(Millard2012::default(), 0.01));
    let rise = u.activation_derivative(1.0, 0.2);
    assert!((rise - 0.8 / (0.01 * (0.5 + 1.5 * 0.2))).abs() < 1e-9);
    let fall = u.activation_derivative(0.0, 0.6);
    // the excitation is clamped to the minimum activation 0.01
    assert!((fall - (0.01 - 0.6) / (0.04 / (0.5 + 1.5 * 0.6))).abs() < 1e-9);
}

/// Bad inputs are errors, not panics or NaN.
#[test]
fn bad_inputs_are_errors() {
    let u = unit(&fdp(Millard2012::default(), 0.0));
    assert!(u.equilibrium(f64::NAN, 0.0).is_err());
    assert!(u.equilibrium(0.4, 1.5).is_err());
    assert!(u.equilibrium(-0.1, 0.0).is_err());
    let mut p = fdp(Millard2012::default(), 0.0);
    p.tendon_slack_length = 0.0;
    assert!(HillMuscle::new(&p).is_err());
}

/// The De Groote 2016 curves in the same unit: the balance converges over
/// lengths and activations, and the passive force grows with length.
#[test]
fn de_groote_units_balance() {
    let p = MuscleTendon {
        model: HillModel::DeGrooteFregly2016(digitus_muscle::DeGrooteFregly2016 {
            fiber_damping: 0.01,
            ..Default::default()
        }),
        ..fdp(Millard2012::default(), 0.0)
    };
    let u = unit(&p);
    let mut last = 0.0;
    for i in 0..=200 {
        let l = 0.38 + 0.05 * i as f64 / 200.0;
        for a in [0.0, 0.5, 1.0] {
            let s = u
                .equilibrium(l, a)
                .unwrap_or_else(|e| panic!("L {l}, a {a}: {e}"));
            if s.status == Status::Converged {
                assert!(s.residual.abs() < 1e-9, "{s:?}");
            }
            if a == 0.0 {
                assert!(s.tendon_force >= last - 1e-12, "L {l}");
                last = s.tendon_force;
            }
        }
    }
    assert!(last > 1.0);
}

/// ∂lᴹ/∂lₛᵀ (the warm-start predictor of the slack fit) against central
/// differences of the equilibrium fibre length.
#[test]
fn fibre_length_slack_sensitivity_matches_finite_differences() {
    let p = fdp(Millard2012::default(), 0.0);
    for (l, a) in [(0.39, 0.0), (0.40, 0.0), (0.395, 0.6)] {
        let mut u = unit(&p);
        let s = u.equilibrium(l, a).unwrap_or_else(|e| panic!("{e}"));
        let [_, analytic] = u.slack_sensitivities(&s, a);
        let h = 1e-7;
        let mut fibre = |ls: f64| {
            u.set_tendon_slack_length(ls)
                .unwrap_or_else(|e| panic!("{e}"));
            u.equilibrium(l, a)
                .unwrap_or_else(|e| panic!("{e}"))
                .fiber_length
        };
        let fd = (fibre(p.tendon_slack_length + h) - fibre(p.tendon_slack_length - h)) / (2.0 * h);
        assert!(
            (analytic - fd).abs() < 1e-4 * fd.abs().max(1e-3),
            "L {l}, a {a}: {analytic} vs {fd}"
        );
    }
}

/// The rigid-tendon fibre length of static optimisation: the fibre spans
/// L − lₛᵀ along the tendon at the fixed-width pennation, so
/// lᴹ = √((L − lₛᵀ)² + (l₀ᴹ sin α₀)²), and no shorter than the minimum
/// fibre length when the unit is shorter than that.
#[test]
fn rigid_tendon_fibre_length_closed_form() {
    let p = fdp(Millard2012::default(), 0.0);
    let u = unit(&p);
    let h = p.optimal_fiber_length * p.pennation_at_optimal.sin();
    for along in [0.04, 0.05, 0.075, 0.1, 0.12] {
        let l = p.tendon_slack_length + along;
        let expected = (along * along + h * h).sqrt();
        let got = u.rigid_tendon_fiber_length(l);
        assert!((got - expected).abs() < 1e-15, "{got} against {expected}");
    }
    let short = u.rigid_tendon_fiber_length(p.tendon_slack_length - 0.01);
    assert_eq!(short, u.min_fiber_length());
}
