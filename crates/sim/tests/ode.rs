//! The stiff integrator against closed forms and published reference values.
//!
//! Every expected value is independent of the integrator: analytic solutions
//! of linear problems, the Butcher table's order conditions from their
//! definitions, and the reference solutions of Robertson's problem published
//! by Hairer & Wanner and the Bari test set.

use digitus_math::Real;
use digitus_sim::ode::coefficients::{A, B, B_HAT, C, GAMMA, STAGES};
use digitus_sim::{OdeError, OdeOptions, OdeSystem, Solution, integrate};

/// A one-joint finger segment with a linear spring-damper, small angles:
/// `I θ̈ = −k θ − c θ̇`, state (θ, θ̇).
struct Pendulum {
    inertia: Real,
    stiffness: Real,
    damping: Real,
}

impl OdeSystem for Pendulum {
    fn dimension(&self) -> usize {
        2
    }
    fn derivative(&self, _t: Real, y: &[Real], dydt: &mut [Real]) -> Result<(), String> {
        dydt[0] = y[1];
        dydt[1] = (-self.stiffness * y[0] - self.damping * y[1]) / self.inertia;
        Ok(())
    }
}

/// The finger-like numbers: I = 5e-6 kg m², k = 0.05 N m/rad,
/// c = 1e-3 N m s/rad. Then ω₀ = √(k/I) = 100 rad/s and ζ = c/(2√(kI)) = 1:
/// critically damped.
const FINGER: Pendulum = Pendulum {
    inertia: 5e-6,
    stiffness: 0.05,
    damping: 1e-3,
};
const THETA0: Real = 0.5;

/// Closed form of `I θ̈ + c θ̇ + k θ = 0`, θ(0) = θ₀, θ̇(0) = 0, for any
/// damping ratio (under-, critically and over-damped).
fn pendulum_exact(p: &Pendulum, theta0: Real, t: Real) -> (Real, Real) {
    let w0 = (p.stiffness / p.inertia).sqrt();
    let zeta = p.damping / (2.0 * (p.stiffness * p.inertia).sqrt());
    let decay = (-zeta * w0 * t).exp();
    if (zeta - 1.0).abs() < 1e-12 {
        // θ = θ₀ (1 + ω₀t) e^{−ω₀t}
        let e = (-w0 * t).exp();
        (theta0 * (1.0 + w0 * t) * e, -theta0 * w0 * w0 * t * e)
    } else if zeta < 1.0 {
        let wd = w0 * (1.0 - zeta * zeta).sqrt();
        let s = zeta * w0 / wd;
        let theta = theta0 * decay * ((wd * t).cos() + s * (wd * t).sin());
        // derivative of the above
        let omega = theta0 * decay * (-(w0 * w0) / wd) * (wd * t).sin();
        (theta, omega)
    } else {
        let r = w0 * (zeta * zeta - 1.0).sqrt();
        let (l1, l2) = (-zeta * w0 + r, -zeta * w0 - r);
        // θ = a e^{l1 t} + b e^{l2 t}, a + b = θ₀, a l1 + b l2 = 0
        let a = theta0 * l2 / (l2 - l1);
        let b = theta0 - a;
        (
            a * (l1 * t).exp() + b * (l2 * t).exp(),
            a * l1 * (l1 * t).exp() + b * l2 * (l2 * t).exp(),
        )
    }
}

fn grid(t0: Real, t1: Real, n: usize) -> Vec<Real> {
    (0..=n)
        .map(|i| t0 + (t1 - t0) * i as Real / n as Real)
        .collect()
}

/// Largest |θ − θ_exact| over the output times.
fn pendulum_error(p: &Pendulum, s: &Solution) -> Real {
    s.times
        .iter()
        .zip(&s.states)
        .map(|(&t, y)| (y[0] - pendulum_exact(p, THETA0, t).0).abs())
        .fold(0.0, Real::max)
}

#[test]
fn tableau_satisfies_its_order_conditions_from_the_definitions() {
    // γ: the root of 6γ³ − 18γ² + 9γ − 1 that makes the order-3 stability
    // function of a stiffly accurate ESDIRK vanish at infinity
    let g = GAMMA;
    assert!((6.0 * g * g * g - 18.0 * g * g + 9.0 * g - 1.0).abs() < 1e-12);
    assert!((g - 0.435_866_521_508_459).abs() < 1e-12);
    for i in 0..STAGES {
        let row: Real = A[i].iter().sum();
        assert!((row - C[i]).abs() < 1e-12, "row {i}: {row} vs c = {}", C[i]);
        if i > 0 {
            assert_eq!(A[i][i], g, "singly diagonal");
        }
        for j in i + 1..STAGES {
            assert_eq!(A[i][j], 0.0);
        }
        // stage order 2: Σ_j a_ij c_j = c_i²/2
        let q: Real = (0..STAGES).map(|j| A[i][j] * C[j]).sum();
        assert!(
            (q - C[i] * C[i] / 2.0).abs() < 1e-12,
            "stage order, row {i}"
        );
    }
    assert_eq!(A[0][0], 0.0, "explicit first stage");
    assert_eq!(A[STAGES - 1], B, "stiffly accurate");
    let dot = |w: &[Real; STAGES], v: &[Real; STAGES]| -> Real {
        w.iter().zip(v).map(|(a, b)| a * b).sum::<Real>()
    };
    let ones = [1.0; STAGES];
    let c2 = C.map(|c| c * c);
    let ac: [Real; STAGES] = std::array::from_fn(|i| (0..STAGES).map(|j| A[i][j] * C[j]).sum());
    // order 3 (Butcher's four conditions)
    assert!((dot(&B, &ones) - 1.0).abs() < 1e-12);
    assert!((dot(&B, &C) - 0.5).abs() < 1e-12);
    assert!((dot(&B, &c2) - 1.0 / 3.0).abs() < 1e-12);
    assert!((dot(&B, &ac) - 1.0 / 6.0).abs() < 1e-12);
    // embedded order 2, and not 3 (else the estimate would vanish)
    assert!((dot(&B_HAT, &ones) - 1.0).abs() < 1e-12);
    assert!((dot(&B_HAT, &C) - 0.5).abs() < 1e-12);
    assert!((dot(&B_HAT, &c2) - 1.0 / 3.0).abs() > 1e-3);
}

/// Stability function R(z) = 1 + z bᵀ (I − zA)⁻¹ 1 (complex z as (re, im)).
fn stability(b: &[Real; STAGES], z: (Real, Real)) -> Real {
    type Cx = (Real, Real);
    let mul = |a: Cx, b: Cx| (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0);
    let div = |a: Cx, b: Cx| {
        let d = b.0 * b.0 + b.1 * b.1;
        ((a.0 * b.0 + a.1 * b.1) / d, (a.1 * b.0 - a.0 * b.1) / d)
    };
    // forward substitution of (I − zA) k = 1
    let mut k = [(0.0, 0.0); STAGES];
    for i in 0..STAGES {
        let mut rhs = (1.0, 0.0);
        for j in 0..i {
            let t = mul(mul(z, (A[i][j], 0.0)), k[j]);
            rhs = (rhs.0 + t.0, rhs.1 + t.1);
        }
        let diag = (1.0 - z.0 * A[i][i], -z.1 * A[i][i]);
        k[i] = div(rhs, diag);
    }
    let mut s = (0.0, 0.0);
    for i in 0..STAGES {
        s = (s.0 + b[i] * k[i].0, s.1 + b[i] * k[i].1);
    }
    let r = mul(z, s);
    let r = (1.0 + r.0, r.1);
    (r.0 * r.0 + r.1 * r.1).sqrt()
}

#[test]
fn method_is_l_stable() {
    // |R(z)| ≤ 1 on the imaginary axis (with R analytic in the left half
    // plane, its poles at 1/γ > 0, that is A-stability) and R(−∞) = 0
    for k in 0..2000 {
        let y = 10f64.powf(-3.0 + 9.0 * k as Real / 2000.0);
        assert!(stability(&B, (0.0, y)) <= 1.0 + 1e-12, "|R(i{y})| > 1");
    }
    // R(−x) = O(1/x): |x R(−x)| stays bounded, so R(−∞) = 0 (larger x
    // only measure the rounding of the evaluation)
    for x in [1e2, 1e3, 1e4, 1e5, 1e6] {
        let r = stability(&B, (-x, 0.0));
        assert!(x * r < 5.0, "R(−{x}) = {r}");
    }
    // the embedded method is A-stable as well
    for k in 0..2000 {
        let y = 10f64.powf(-3.0 + 9.0 * k as Real / 2000.0);
        assert!(stability(&B_HAT, (0.0, y)) <= 1.0 + 1e-12);
    }
}

#[test]
fn finger_pendulum_matches_the_closed_form() {
    let times = grid(0.0, 2.0, 2000);
    let options = OdeOptions::with_tolerances(1e-8, 1e-10);
    let s = integrate(&FINGER, &[THETA0, 0.0], &times, &options, None).unwrap();
    let err = pendulum_error(&FINGER, &s);
    let omega_err = s
        .times
        .iter()
        .zip(&s.states)
        .map(|(&t, y)| (y[1] - pendulum_exact(&FINGER, THETA0, t).1).abs())
        .fold(0.0, Real::max);
    println!(
        "critically damped finger: max |θ error| = {err:.3e} rad, |θ̇ error| = {omega_err:.3e} rad/s, {:?}",
        s.stats
    );
    assert!(err < 1e-6, "{err}");
    // θ̇ peaks at θ₀ω₀/e ≈ 18 rad/s
    assert!(omega_err < 1e-4, "{omega_err}");
    assert_eq!(s.states.len(), times.len());
}

#[test]
fn lightly_damped_finger_matches_the_closed_form() {
    // ζ = 0.1: 32 oscillations over 2 s, a test of the dense output too
    let p = Pendulum {
        damping: 1e-4,
        ..FINGER
    };
    let times = grid(0.0, 2.0, 4000);
    let options = OdeOptions::with_tolerances(1e-8, 1e-10);
    let s = integrate(&p, &[THETA0, 0.0], &times, &options, None).unwrap();
    let err = pendulum_error(&p, &s);
    println!(
        "lightly damped finger: max |θ error| = {err:.3e} rad, {:?}",
        s.stats
    );
    assert!(err < 1e-6, "{err}");
}

#[test]
fn overdamped_closed_form_is_consistent() {
    // the closed form itself: the over-damped branch near ζ = 1 meets the
    // critically damped one (guards the reference used above)
    let p = Pendulum {
        damping: 1e-3 * (1.0 + 1e-7),
        ..FINGER
    };
    for t in [0.001, 0.01, 0.05] {
        let a = pendulum_exact(&p, THETA0, t);
        let b = pendulum_exact(&FINGER, THETA0, t);
        assert!((a.0 - b.0).abs() < 1e-6 && (a.1 - b.1).abs() < 1e-4);
    }
}

/// y' = −λ (y − cos t) − sin t, y(0) = 1: the solution is cos t for any λ.
struct StiffCosine {
    lambda: Real,
}

impl OdeSystem for StiffCosine {
    fn dimension(&self) -> usize {
        1
    }
    fn derivative(&self, t: Real, y: &[Real], dydt: &mut [Real]) -> Result<(), String> {
        dydt[0] = -self.lambda * (y[0] - t.cos()) - t.sin();
        Ok(())
    }
}

#[test]
fn very_stiff_linear_problem_takes_few_steps() {
    let system = StiffCosine { lambda: 1e6 };
    let times = grid(0.0, 2.0, 200);
    let options = OdeOptions::with_tolerances(1e-7, 1e-8);
    let s = integrate(&system, &[1.0], &times, &options, None).unwrap();
    let err = s
        .times
        .iter()
        .zip(&s.states)
        .map(|(&t, y)| (y[0] - t.cos()).abs())
        .fold(0.0, Real::max);
    println!("stiff cosine (λ = 1e6): max error {err:.3e}, {:?}", s.stats);
    // an explicit method is stable only for h ≲ 3/λ: ≳ 6e5 steps over [0, 2]
    assert!(s.stats.steps < 200, "{:?}", s.stats);
    assert!(err < 1e-6, "{err}");
    // linear with constant Jacobian: one Jacobian for the whole run
    assert_eq!(s.stats.jacobians, 1);
}

/// Robertson's chemical kinetics (Robertson 1966; Hairer & Wanner II §IV.1).
struct Robertson;

impl OdeSystem for Robertson {
    fn dimension(&self) -> usize {
        3
    }
    fn derivative(&self, _t: Real, y: &[Real], dydt: &mut [Real]) -> Result<(), String> {
        let r1 = 0.04 * y[0];
        let r2 = 1e4 * y[1] * y[2];
        let r3 = 3e7 * y[1] * y[1];
        dydt[0] = -r1 + r2;
        dydt[1] = r1 - r2 - r3;
        dydt[2] = r3;
        Ok(())
    }
}

#[test]
fn robertson_matches_the_published_reference_values() {
    // Hairer & Wanner, Solving ODE II, §IV.1 (Fig. 1.3's values):
    // y(40) = (0.7158270687, 9.185534764e-6, 0.2841637457);
    // Mazzia & Magherini, Test Set for IVP Solvers (Bari), problem ROBER:
    // y(1e11) = (0.2083340149701255e-7, 0.8333360770334713e-13, 0.999_999_979_166_505)
    let options = OdeOptions::with_tolerances(1e-9, vec![1e-12, 1e-16, 1e-12]);
    let times = [0.0, 40.0, 1e11];
    let s = integrate(&Robertson, &[1.0, 0.0, 0.0], &times, &options, None).unwrap();
    let y40 = &s.states[1];
    let y_end = &s.states[2];
    println!(
        "Robertson: y(40) = {y40:?}, y(1e11) = {y_end:?}, {:?}",
        s.stats
    );
    let ref40 = [0.7158270687, 9.185534764e-6, 0.2841637457];
    assert!((y40[0] - ref40[0]).abs() < 1e-9, "{}", y40[0]);
    assert!((y40[1] - ref40[1]).abs() < 1e-14, "{}", y40[1]);
    assert!((y40[2] - ref40[2]).abs() < 1e-9, "{}", y40[2]);
    let ref_end = [
        0.2083340149701255e-7,
        0.8333360770334713e-13,
        0.999_999_979_166_505,
    ];
    assert!((y_end[0] - ref_end[0]).abs() < 1e-11, "{}", y_end[0]);
    assert!((y_end[1] - ref_end[1]).abs() < 1e-16, "{}", y_end[1]);
    assert!((y_end[2] - ref_end[2]).abs() < 1e-10, "{}", y_end[2]);
    // Runge-Kutta methods keep linear invariants: y₁ + y₂ + y₃ = 1
    for y in &s.states {
        assert!((y.iter().sum::<Real>() - 1.0).abs() < 1e-12);
    }
    // 11 decades of time: the step grows with the slow dynamics however
    // stiff the system is (an explicit method would need h ≲ 1e-4 throughout)
    assert!(s.stats.steps < 20_000, "{:?}", s.stats);
    assert!(s.stats.jacobians < 100, "{:?}", s.stats);
}

#[test]
fn robertson_at_a_loose_tolerance_stays_on_the_physical_solution() {
    // Loose tolerances are where a stiff solver drifts to negative
    // concentrations, after which the true ODE blows up (Hairer & Wanner
    // II §IV.1): the solution must stay near the reference, with few steps.
    let options = OdeOptions::with_tolerances(1e-4, vec![1e-6, 1e-10, 1e-6]);
    let s = integrate(
        &Robertson,
        &[1.0, 0.0, 0.0],
        &[0.0, 40.0, 1e11],
        &options,
        None,
    )
    .unwrap();
    println!("Robertson, rtol 1e-4: {:?}, {:?}", s.states, s.stats);
    assert!((s.states[1][0] - 0.7158270687).abs() < 1e-4);
    assert!((s.states[2][0] - 0.2083340149701255e-7).abs() < 1e-6);
    assert!((s.states[2][2] - 0.999_999_979_166_505).abs() < 1e-6);
    assert!(s.states.iter().flatten().all(|&v| v > -1e-6));
    assert!(s.stats.steps < 400, "{:?}", s.stats);
}

#[test]
fn halving_the_tolerance_converges_at_the_methods_rate() {
    // Error-per-step control on an order-3 method with an order-2 estimate
    // (local error ∝ h⁴, estimate ∝ h³ ≈ tol) gives a global error ∝ tol:
    // the error against the closed form must fall by about 2 per halving.
    // The end state at 2 s is e^{−200} ≈ 0, so the trajectory's largest
    // deviation (over 1 ms output steps) is the measure.
    let times = grid(0.0, 2.0, 2000);
    let mut errors = Vec::new();
    let mut states = Vec::new();
    let tolerances: Vec<Real> = (0..12).map(|k| 1e-4 * 0.5f64.powi(k)).collect();
    for &rtol in &tolerances {
        let options = OdeOptions::with_tolerances(rtol, rtol * 1e-2);
        let s = integrate(&FINGER, &[THETA0, 0.0], &times, &options, None).unwrap();
        println!(
            "rtol {rtol:.3e}: max |θ error| {:.3e} rad, {} steps, {} evaluations",
            pendulum_error(&FINGER, &s),
            s.stats.steps,
            s.stats.derivative_evaluations
        );
        errors.push(pendulum_error(&FINGER, &s));
        states.push(s.states);
    }
    // least-squares slope of log(error) against log(tol)
    let xs: Vec<Real> = tolerances.iter().map(|t| t.ln()).collect();
    let ys: Vec<Real> = errors.iter().map(|e| e.ln()).collect();
    let (mx, my) = (
        xs.iter().sum::<Real>() / xs.len() as Real,
        ys.iter().sum::<Real>() / ys.len() as Real,
    );
    let slope = xs
        .iter()
        .zip(&ys)
        .map(|(x, y)| (x - mx) * (y - my))
        .sum::<Real>()
        / xs.iter().map(|x| (x - mx) * (x - mx)).sum::<Real>();
    println!("error ∝ tol^{slope:.3}");
    assert!((0.75..=1.25).contains(&slope), "slope {slope}");
    // the change on halving is the error's size: consistent with the error
    for k in 0..tolerances.len() - 1 {
        let change = states[k]
            .iter()
            .zip(&states[k + 1])
            .map(|(a, b)| (a[0] - b[0]).abs())
            .fold(0.0, Real::max);
        assert!(
            change < 3.0 * errors[k],
            "k = {k}: {change} vs {}",
            errors[k]
        );
    }
}

#[test]
fn at_the_default_tolerances_halving_changes_the_motion_by_under_a_hundredth_degree() {
    let times = grid(0.0, 2.0, 2000);
    let default = OdeOptions::default();
    let half = OdeOptions::with_tolerances(
        default.relative_tolerance / 2.0,
        digitus_sim::ode::DEFAULT_ABSOLUTE_TOLERANCE / 2.0,
    );
    for p in [
        FINGER,
        Pendulum {
            damping: 1e-4,
            ..FINGER
        },
    ] {
        let a = integrate(&p, &[THETA0, 0.0], &times, &default, None).unwrap();
        let b = integrate(&p, &[THETA0, 0.0], &times, &half, None).unwrap();
        let change = a
            .states
            .iter()
            .zip(&b.states)
            .map(|(x, y)| (x[0] - y[0]).abs())
            .fold(0.0, Real::max)
            .to_degrees();
        let error = pendulum_error(&p, &a).to_degrees();
        println!(
            "damping {}: halving the default tolerances changes θ by {change:.2e}°, error {error:.2e}°, {:?}",
            p.damping, a.stats
        );
        assert!(change < 0.01, "{change}°");
        assert!(error < 0.01, "{error}°");
    }
}

/// A system whose derivative fails after t = 0.5.
struct FailsLater;

impl OdeSystem for FailsLater {
    fn dimension(&self) -> usize {
        1
    }
    fn derivative(&self, t: Real, y: &[Real], dydt: &mut [Real]) -> Result<(), String> {
        if t > 0.5 {
            return Err("muscle FDP2 lost its path".into());
        }
        dydt[0] = -y[0];
        Ok(())
    }
}

#[test]
fn a_derivative_error_stops_with_its_message_and_time() {
    let err = integrate(
        &FailsLater,
        &[1.0],
        &[0.0, 1.0],
        &OdeOptions::default(),
        None,
    )
    .unwrap_err();
    match &err {
        OdeError::Derivative { t, message } => {
            assert!(*t > 0.5 && *t <= 1.0, "{t}");
            assert_eq!(message, "muscle FDP2 lost its path");
        }
        other => panic!("{other:?}"),
    }
    assert!(err.to_string().contains("FDP2"));
}

/// y' = y², y(0) = 1: y = 1/(1 − t) blows up at t = 1.
struct BlowUp;

impl OdeSystem for BlowUp {
    fn dimension(&self) -> usize {
        1
    }
    fn derivative(&self, _t: Real, y: &[Real], dydt: &mut [Real]) -> Result<(), String> {
        dydt[0] = y[0] * y[0];
        Ok(())
    }
}

#[test]
fn a_blow_up_is_reported_near_its_time() {
    let err = integrate(&BlowUp, &[1.0], &[0.0, 2.0], &OdeOptions::default(), None).unwrap_err();
    println!("{err}");
    let t = match err {
        OdeError::StepSizeUnderflow { t, .. } | OdeError::NonFinite { t, .. } => t,
        other => panic!("{other:?}"),
    };
    assert!((t - 1.0).abs() < 1e-3, "{t}");
}

#[test]
fn max_steps_is_an_error_with_the_time() {
    let options = OdeOptions {
        max_steps: 5,
        ..OdeOptions::default()
    };
    let err = integrate(&FINGER, &[THETA0, 0.0], &[0.0, 2.0], &options, None).unwrap_err();
    match err {
        OdeError::MaxStepsExceeded { t, max_steps } => {
            assert_eq!(max_steps, 5);
            assert!(t > 0.0 && t < 2.0);
        }
        other => panic!("{other:?}"),
    }
}

/// Returns a NaN derivative at the start.
struct NanAtStart;

impl OdeSystem for NanAtStart {
    fn dimension(&self) -> usize {
        1
    }
    fn derivative(&self, _t: Real, _y: &[Real], dydt: &mut [Real]) -> Result<(), String> {
        dydt[0] = Real::NAN;
        Ok(())
    }
}

#[test]
fn bad_inputs_are_errors_not_panics() {
    let o = OdeOptions::default();
    let invalid = |r: Result<Solution, OdeError>| matches!(r, Err(OdeError::InvalidInput(_)));
    assert!(invalid(integrate(&FINGER, &[1.0], &[0.0, 1.0], &o, None)));
    assert!(invalid(integrate(
        &FINGER,
        &[Real::NAN, 0.0],
        &[0.0, 1.0],
        &o,
        None
    )));
    assert!(invalid(integrate(&FINGER, &[1.0, 0.0], &[], &o, None)));
    assert!(invalid(integrate(
        &FINGER,
        &[1.0, 0.0],
        &[0.0, 1.0, 1.0],
        &o,
        None
    )));
    assert!(invalid(integrate(
        &FINGER,
        &[1.0, 0.0],
        &[1.0, 0.0],
        &o,
        None
    )));
    assert!(invalid(integrate(
        &FINGER,
        &[1.0, 0.0],
        &[0.0, Real::INFINITY],
        &o,
        None
    )));
    let zero = OdeOptions::with_tolerances(0.0, 0.0);
    assert!(invalid(integrate(
        &FINGER,
        &[1.0, 0.0],
        &[0.0, 1.0],
        &zero,
        None
    )));
    let wrong_len = OdeOptions::with_tolerances(1e-6, vec![1e-8]);
    assert!(invalid(integrate(
        &FINGER,
        &[1.0, 0.0],
        &[0.0, 1.0],
        &wrong_len,
        None
    )));
    let negative = OdeOptions::with_tolerances(-1e-6, 1e-8);
    assert!(invalid(integrate(
        &FINGER,
        &[1.0, 0.0],
        &[0.0, 1.0],
        &negative,
        None
    )));
    let h0 = OdeOptions {
        initial_step: Some(0.0),
        ..OdeOptions::default()
    };
    assert!(invalid(integrate(
        &FINGER,
        &[1.0, 0.0],
        &[0.0, 1.0],
        &h0,
        None
    )));
    let hmax = OdeOptions {
        max_step: Real::NAN,
        ..OdeOptions::default()
    };
    assert!(invalid(integrate(
        &FINGER,
        &[1.0, 0.0],
        &[0.0, 1.0],
        &hmax,
        None
    )));
    match integrate(&NanAtStart, &[1.0], &[0.0, 1.0], &o, None) {
        Err(OdeError::NonFinite { t, .. }) => assert_eq!(t, 0.0),
        other => panic!("{other:?}"),
    }
    // a single output time is the initial state
    let s = integrate(&FINGER, &[1.0, 0.0], &[3.0], &o, None).unwrap();
    assert_eq!(s.states, vec![vec![1.0, 0.0]]);
}

#[test]
fn progress_reports_increasing_times_up_to_the_end() {
    let mut seen = Vec::new();
    let mut record = |t: Real| seen.push(t);
    let s = integrate(
        &FINGER,
        &[THETA0, 0.0],
        &[0.0, 0.5],
        &OdeOptions::default(),
        Some(&mut record),
    )
    .unwrap();
    assert_eq!(seen.len(), s.stats.steps);
    assert!(seen.windows(2).all(|w| w[1] > w[0]));
    assert_eq!(*seen.last().unwrap(), 0.5);
}

#[test]
fn max_step_and_initial_step_are_honoured() {
    let options = OdeOptions {
        max_step: 0.01,
        initial_step: Some(1e-6),
        ..OdeOptions::default()
    };
    let mut last = 0.0;
    let mut largest: Real = 0.0;
    let mut first = None;
    let mut record = |t: Real| {
        first.get_or_insert(t);
        largest = largest.max(t - last);
        last = t;
    };
    integrate(
        &FINGER,
        &[THETA0, 0.0],
        &[0.0, 1.0],
        &options,
        Some(&mut record),
    )
    .unwrap();
    assert!(largest <= 0.01 * (1.0 + 1e-12), "{largest}");
    assert_eq!(first, Some(1e-6));
}
