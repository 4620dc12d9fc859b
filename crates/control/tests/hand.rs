//! PD-controlled grasps of the default hand and the identification of
//! their parameters from simulated profiles with known truth.

use digitus_control::descriptors::descriptors;
use digitus_control::identify::{
    Identified, LsqOptions, Measured, SearchOptions, descriptor_estimate, least_squares,
    paper_search, torque_estimate,
};
use digitus_control::{JointControl, PdMethod, PdOptions, simulate};
use digitus_math::Real;
use digitus_model::CompiledModel;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::time::Instant;

fn hand() -> CompiledModel {
    digitus_model::hand::default_hand()
        .compile()
        .unwrap_or_else(|e| panic!("{e}"))
}

/// Controls of the given digits' MCP/PIP/DIP flexion: gains from the joint's
/// effective inertia I (mass-matrix diagonal at the start) for
/// ωn = `wn` rad/s and ζ = 0.9, the torque bound at `bound` × the initial
/// PD torque (so it binds at the start).
fn controls(c: &CompiledModel, digits: &[usize], wn: Real, bound: Real) -> Vec<JointControl> {
    let sk = &c.skeleton;
    let mut q = sk.default_q();
    let mut joints = Vec::new();
    for d in digits {
        for (j, (from, to)) in [
            ("mcp", (0.05, 1.2)),
            ("pip", (0.1, 1.3)),
            ("dip", (0.05, 0.7)),
        ] {
            let name = format!("{j}{d}_flex");
            let i = c
                .coordinate(&name)
                .unwrap_or_else(|e| panic!("{e}"))
                .index();
            q[i] = from;
            joints.push((name, i, from, to));
        }
    }
    let m = sk.mass_matrix(&sk.poses(&q).unwrap_or_else(|e| panic!("{e}")));
    joints
        .into_iter()
        .enumerate()
        .map(|(k, (name, i, from, to))| {
            let inertia = m[(i, i)];
            // stagger the joints' speeds a little, as the paper's onsets are
            let w = wn * (1.0 + 0.1 * (k % 3) as Real);
            let kp = inertia * w * w;
            JointControl {
                coordinate: name,
                kp,
                kd: 2.0 * 0.9 * inertia * w,
                m_max: bound * kp * (to - from),
                initial: from,
                terminal: to,
            }
        })
        .collect()
}

fn grid(n: usize, dt: Real) -> Vec<Real> {
    (0..n).map(|k| k as Real * dt).collect()
}

#[test]
fn a_twelve_joint_grasp_reaches_its_grip_posture() {
    let c = hand();
    let joints = controls(&c, &[2, 3, 4, 5], 12.0, 0.5);
    let times = grid(121, 1.0 / 120.0);
    let start = Instant::now();
    let g = simulate(&c, &joints, &times, None, &PdOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "12-DOF 1 s grasp: {:.1} ms, {} evaluations",
        start.elapsed().as_secs_f64() * 1e3,
        g.evaluations
    );
    for (k, j) in joints.iter().enumerate() {
        let end = g.angles[k][times.len() - 1];
        // ωn ≥ 12 rad/s, ζ = 0.9: within 5 % of the displacement after 1 s
        // (the little finger's DIP lags: 2 % short)
        assert!(
            (end - j.terminal).abs() < 0.05 * (j.terminal - j.initial),
            "{}: {end} vs {}",
            j.coordinate,
            j.terminal
        );
        // distal joints are first pushed back by the proximal ones'
        // acceleration (the mass matrix couples them): T_peak may be negative
        let d = descriptors(&times, &g.angles[k]).unwrap_or_else(|e| panic!("{e}"));
        assert!(d.t_init > 0.0 && d.t_rise > 0.0, "{}: {d:?}", j.coordinate);
    }
}

#[test]
fn the_digits_on_their_own_skeletons_move_as_in_the_whole_hand() {
    // the chains (each digit on its held metacarpal, Dormand-Prince) against
    // the whole 23-coordinate skeleton (ESDIRK), gravity on (the pronated
    // forearm's, turned into each metacarpal's frame), the wrist flexed and
    // the metacarpals abducted so that no frame is trivial
    let c = hand();
    let joints = controls(&c, &[2, 3, 4, 5], 12.0, 0.5);
    let times = grid(61, 1.0 / 60.0);
    let mut base = c.skeleton.default_q();
    for (name, v) in [("wrist_flex", 0.3), ("wrist_dev", -0.1), ("mcp3_abd", 0.1)] {
        base[c.coordinate(name).unwrap_or_else(|e| panic!("{e}")).index()] = v;
    }
    // ESDIRK3(2) is of order 3: 1e-10 is what it reaches in a few seconds
    let tight = |method| PdOptions {
        gravity: true,
        relative_tolerance: 1e-10,
        absolute_tolerance: 1e-12,
        method,
        ..PdOptions::default()
    };
    let clock = Instant::now();
    let whole = simulate(
        &c,
        &joints,
        &times,
        Some(&base),
        &tight(PdMethod::WholeSkeleton),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let t_whole = clock.elapsed().as_secs_f64();
    let clock = Instant::now();
    let split = simulate(&c, &joints, &times, Some(&base), &tight(PdMethod::Chains))
        .unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "whole {t_whole:.3} s ({} evaluations), chains {:.4} s ({})",
        whole.evaluations,
        clock.elapsed().as_secs_f64(),
        split.evaluations
    );
    let mut worst: Real = 0.0;
    for k in 0..joints.len() {
        for (a, b) in whole.angles[k].iter().zip(&split.angles[k]) {
            worst = worst.max((a - b).abs());
        }
    }
    assert!(worst < 1e-8, "largest difference {worst} rad");
}

#[test]
fn gravity_and_passive_forces_change_the_grasp() {
    let c = hand();
    let joints = controls(&c, &[2], 12.0, 0.5);
    let times = grid(61, 1.0 / 60.0);
    let plain = simulate(&c, &joints, &times, None, &PdOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    let heavy = PdOptions {
        gravity: true,
        passive: true,
        ..PdOptions::default()
    };
    let g = simulate(&c, &joints, &times, None, &heavy).unwrap_or_else(|e| panic!("{e}"));
    let diff: Real = (0..3)
        .map(|k| (g.angles[k][30] - plain.angles[k][30]).abs())
        .sum();
    assert!(
        diff > 1e-4,
        "gravity (pronated forearm) moves the finger: {diff}"
    );
}

fn measured_from(c: &CompiledModel, truth: &[JointControl], times: &[Real]) -> Measured {
    let g =
        simulate(c, truth, times, None, &PdOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    Measured {
        times: times.to_vec(),
        names: g.names,
        angles: g.angles,
        terminal: Some(truth.iter().map(|j| j.terminal).collect()),
    }
}

fn truth_vector(truth: &[JointControl]) -> Vec<Real> {
    truth.iter().flat_map(|j| [j.kp, j.kd, j.m_max]).collect()
}

/// 0.5° Gaussian noise on every sample but the first (the start posture).
fn add_noise(measured: &mut Measured, seed: u64) -> Real {
    let sigma = 0.5_f64.to_radians();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, sigma).unwrap_or_else(|e| panic!("{e}"));
    for a in &mut measured.angles {
        for v in a.iter_mut().skip(1) {
            *v += noise.sample(&mut rng);
        }
    }
    sigma
}

/// The least-squares fit from the descriptor start, its time reported.
fn fit_from_descriptors(c: &CompiledModel, measured: &Measured, what: &str) -> Identified {
    fit_from_descriptors_with(c, measured, what, &LsqOptions::default())
}

/// [`fit_from_descriptors`] with these options.
fn fit_from_descriptors_with(
    c: &CompiledModel,
    measured: &Measured,
    what: &str,
    options: &LsqOptions,
) -> Identified {
    let start = descriptor_estimate(c, measured, None).unwrap_or_else(|e| panic!("{e}"));
    let clock = Instant::now();
    let fit = least_squares(c, measured, &start, None, &PdOptions::default(), options)
        .unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "{what}: {:.3} s, {} simulations, {} iterations, rmse {:?} rad",
        clock.elapsed().as_secs_f64(),
        fit.simulations,
        fit.iterations,
        fit.rmse
    );
    fit
}

/// Every parameter found within `tolerance` (relative) of the truth, none
/// undetermined.
fn assert_recovered(fit: &Identified, truth: &[JointControl], tolerance: Real) {
    let found = truth_vector(&fit.joints);
    for (k, (f, t)) in found.iter().zip(truth_vector(truth)).enumerate() {
        assert!((f - t).abs() < tolerance * t, "parameter {k}: {f} vs {t}");
    }
    assert!(fit.undetermined.is_empty(), "{:?}", fit.undetermined);
}

/// Every joint's residual RMS at the noise floor: σ√(1 − n/m) for n
/// parameters from m samples, ± ~15 % for 100 samples a joint.
fn assert_noise_floor(fit: &Identified, sigma: Real) {
    for (k, r) in fit.rmse.iter().enumerate() {
        assert!(
            *r < 1.15 * sigma && *r > 0.75 * sigma,
            "joint {k}: {r} vs {sigma}"
        );
    }
}

#[test]
fn least_squares_recovers_the_parameters_of_a_noise_free_grasp() {
    let c = hand();
    // one joint (MCP2; the others held)
    let truth = controls(&c, &[2], 10.0, 0.4)[..1].to_vec();
    let measured = measured_from(&c, &truth, &grid(101, 0.01));
    // the fit's simulations at rtol 1e-7 (its default 1e-3 puts their
    // integration error, ~1e-4 rad, into the parameters: 1.2e-3 here; the
    // default is checked against this tight fit with noise below)
    let tight = LsqOptions {
        fit_tolerances: Some((1e-7, 1e-9)),
        ..LsqOptions::default()
    };
    let fit = fit_from_descriptors_with(&c, &measured, "1-joint identification", &tight);
    assert_recovered(&fit, &truth, 1e-4);
}

#[test]
fn with_noise_the_fit_reaches_the_noise_floor() {
    let c = hand();
    let truth = controls(&c, &[2], 10.0, 0.4)[..1].to_vec();
    let mut measured = measured_from(&c, &truth, &grid(101, 0.01));
    let sigma = add_noise(&mut measured, 10);
    let fit = fit_from_descriptors(&c, &measured, "noisy 1-joint identification");
    assert_noise_floor(&fit, sigma);
}

#[test]
fn a_bound_the_controller_never_reaches_is_reported_undetermined() {
    let c = hand();
    let mut truth = controls(&c, &[2], 10.0, 0.4)[..1].to_vec();
    truth[0].m_max *= 1e3;
    let times = grid(101, 0.01);
    let measured = measured_from(&c, &truth, &times);
    let start: Vec<Real> = truth.iter().flat_map(|j| [j.kp, j.kd, j.m_max]).collect();
    let options = LsqOptions {
        max_iterations: 2,
        ..LsqOptions::default()
    };
    let fit = least_squares(&c, &measured, &start, None, &PdOptions::default(), &options)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(fit.undetermined, vec!["mcp2_flex.m_max".to_string()]);
}

#[test]
fn the_paper_search_improves_a_perturbed_start_below_three_degrees() {
    let c = hand();
    let truth = digit(&c, 2, 5.0);
    let times = grid(101, 0.01);
    let measured = measured_from(&c, &truth, &times);
    // 2.5 times too stiff, twice too damped, bounds half
    let start: Vec<Real> = truth
        .iter()
        .flat_map(|j| [2.5 * j.kp, 2.0 * j.kd, 0.5 * j.m_max])
        .collect();
    let first = simulate(
        &c,
        &measured_controls(&measured, &start),
        &times,
        None,
        &PdOptions::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let clock = Instant::now();
    let found = paper_search(
        &c,
        &measured,
        &start,
        None,
        &PdOptions::default(),
        &SearchOptions::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "paper search: {:.2} s, {} simulations, RMSE {:?} deg",
        clock.elapsed().as_secs_f64(),
        found.simulations,
        found
            .rmse
            .iter()
            .map(|r| r.to_degrees())
            .collect::<Vec<_>>()
    );
    // the start is 5.8° off at the MCP; the search must lower the summed
    // RMSE and bring every joint below seed 000's 3° (with controls()' own
    // gains the DIP of this digit is thrown to -2.4 rad and the search
    // stopped at 3.7° there)
    assert!(
        found.rmse.iter().all(|r| r.to_degrees() < 3.0),
        "{:?}",
        found.rmse
    );
    let before: Real = (0..3)
        .map(|k| {
            digitus_control::descriptors::rmse(&first.angles[k], &measured.angles[k])
                .unwrap_or_else(|e| panic!("{e}"))
        })
        .sum();
    let after: Real = found.rmse.iter().sum();
    assert!(after < before, "{after} vs {before}");
}

fn measured_controls(m: &Measured, p: &[Real]) -> Vec<JointControl> {
    m.names
        .iter()
        .zip(&m.angles)
        .enumerate()
        .map(|(k, (n, a))| JointControl {
            coordinate: n.clone(),
            kp: p[3 * k],
            kd: p[3 * k + 1],
            m_max: p[3 * k + 2],
            initial: a[0],
            terminal: m.terminal.as_ref().map_or(a[a.len() - 1], |t| t[k]),
        })
        .collect()
}

#[test]
fn least_squares_recovers_all_nine_parameters_of_a_digit() {
    let c = hand();
    let truth = digit(&c, 3, 5.0);
    let measured = measured_from(&c, &truth, &grid(101, 0.01));
    let fit = fit_from_descriptors(&c, &measured, "3-joint identification");
    assert_recovered(&fit, &truth, 1e-3);
}

#[test]
fn the_torque_start_is_near_the_truth_of_a_noise_free_digit() {
    // the low-passed start: the MCP within 5 %, the PIP and DIP (whose
    // torques are partly the differences of large inertial terms, which
    // the filter's distortion of the accelerations spoils) within 50 %
    let c = hand();
    let truth = digit(&c, 3, 5.0);
    let times = grid(101, 0.01);
    let measured = measured_from(&c, &truth, &times);
    let start = torque_estimate(&c, &measured, None, &PdOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    for (k, (f, t)) in start.iter().zip(truth_vector(&truth)).enumerate() {
        eprintln!("parameter {k}: {f} vs {t}");
    }
    for (k, (f, t)) in start.iter().zip(truth_vector(&truth)).enumerate() {
        let tolerance = if k < 3 { 0.05 } else { 0.5 };
        assert!((f - t).abs() < tolerance * t, "parameter {k}: {f} vs {t}");
    }
}

#[test]
fn a_noisy_digit_is_fitted_to_the_noise_floor() {
    let c = hand();
    let truth = digit(&c, 3, 5.0);
    let mut measured = measured_from(&c, &truth, &grid(101, 0.01));
    let sigma = add_noise(&mut measured, 11);
    let fit = fit_from_descriptors(&c, &measured, "noisy 3-joint identification");
    let se = fit.standard_errors.clone().unwrap_or_default();
    // each parameter within 4 standard errors of the truth
    for (k, (f, t)) in truth_vector(&fit.joints)
        .iter()
        .zip(truth_vector(&truth))
        .enumerate()
    {
        let e = se[k / 3][k % 3];
        assert!((f - t).abs() < 4.0 * e, "parameter {k}: {f} vs {t}, se {e}");
    }
    assert_noise_floor(&fit, sigma);
}

#[test]
fn the_fit_at_its_looser_tolerance_finds_the_tight_fit_parameters() {
    // the default fit (its simulations by Rosenbrock-W at rtol 1e-3, step
    // 1e-3) against the fit at the data's tolerance (Dormand-Prince at rtol
    // 1e-8, step 1e-4 ≈ √(2·1e-8)): every parameter within a tenth of its
    // standard error
    let c = hand();
    let truth = digit(&c, 3, 5.0);
    let mut measured = measured_from(&c, &truth, &grid(101, 0.01));
    add_noise(&mut measured, 11);
    let start = descriptor_estimate(&c, &measured, None).unwrap_or_else(|e| panic!("{e}"));
    let fit = |lsq: &LsqOptions| {
        least_squares(&c, &measured, &start, None, &PdOptions::default(), lsq)
            .unwrap_or_else(|e| panic!("{e}"))
    };
    let loose = fit(&LsqOptions::default());
    let tight = fit(&LsqOptions {
        step: 1e-4,
        fit_tolerances: None,
        fit_method: None,
        ..LsqOptions::default()
    });
    let se = tight.standard_errors.clone().unwrap_or_default();
    for (k, (a, b)) in truth_vector(&loose.joints)
        .iter()
        .zip(truth_vector(&tight.joints))
        .enumerate()
    {
        let e = se[k / 3][k % 3];
        eprintln!("parameter {k}: {a} vs {b}, se {e}");
        assert!((a - b).abs() < 0.1 * e, "parameter {k}: {a} vs {b}, se {e}");
    }
}

/// A digit's controls whose distal joints are not thrown by the proximal
/// ones: the PIP's and DIP's gains and bounds scaled up by `f` and `f²`
/// (ζ kept). With [`controls`]' gains alone (each joint's own inertia) the
/// MCP's acceleration throws the DIP of digit 3 to −2.4 rad and back even
/// at a bound of 0.9 times its initial PD torque; with f = 5 it dips 0.015
/// rad below its start and settles.
fn digit(c: &CompiledModel, d: usize, f: Real) -> Vec<JointControl> {
    let mut j = controls(c, &[d], 10.0, 0.5);
    for (k, s) in [(1, f), (2, f * f)] {
        j[k].kp *= s;
        j[k].kd *= s.sqrt();
        j[k].m_max *= s;
    }
    j
}
