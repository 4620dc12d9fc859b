//! An explicit Runge-Kutta integrator with error control for non-stiff
//! systems: Dormand-Prince 5(4).
//!
//! For systems whose fastest mode is resolved anyway by the accuracy asked,
//! an explicit method costs a handful of right-hand-side evaluations per
//! step, with no Jacobian and no Newton iteration, and its fifth order
//! takes long steps at tight tolerances. (A PD-controlled finger is mildly
//! stiff, its distal damping mode near −1000 s⁻¹: at tight tolerances
//! this method still wins; at loose ones [`crate::rosenbrock`] does.)
//! Stiff systems (the passive hand, Hill muscles) belong to
//! [`crate::ode::integrate`]; here a stiff system shows as many steps, and
//! ends in [`OdeError::MaxStepsExceeded`] rather than a wrong answer.
//!
//! # The method
//!
//! The seven-stage, first-same-as-last pair of Dormand & Prince, "A family
//! of embedded Runge-Kutta formulae", J. Comput. Appl. Math. 6 (1980) 19-26
//! (the table of [`coefficients`]; Hairer, Nørsett & Wanner, Solving ODE I,
//! Table II.5.2): order 5 propagated (local extrapolation), order 4
//! embedded for the error estimate. The tests check the order conditions
//! from their definitions and the rate of convergence on a harmonic
//! oscillator.
//!
//! # Error control
//!
//! As [`crate::ode`]: `‖e‖ = √(Σ (eᵢ/wᵢ)²/n)`, `wᵢ = atolᵢ + rtol
//! max(|yₙ,ᵢ|, |yₙ₊₁,ᵢ|)`, accept when ‖e‖ ≤ 1; the PI controller of
//! Gustafsson, Lundh & Söderlind (BIT 28, 1988) with Hairer's DOPRI5
//! exponents α = 0.7/5 − 0.75·0.04, β = 0.04 (Hairer, Nørsett & Wanner I
//! §II.4 and the code DOPRI5), safety 0.9, growth at most ×10 (×1 after a
//! rejection), shrinking at most ×0.2. A kink of the right-hand side (a
//! torque clamp) shows as a rejected step or two there.
//!
//! # Output
//!
//! States at the requested times from the cubic Hermite interpolant of each
//! accepted step (value and derivative at both ends; the end derivative is
//! the first-same-as-last stage).

use crate::ode::{
    OdeError, OdeOptions, OdeSystem, PiController, Solution, Stats, Step, error_weights_into,
    next_step, starting_step,
};
use digitus_math::Real;
use nalgebra::DVector;

/// The Butcher table of Dormand & Prince 5(4) (J. Comput. Appl. Math. 6,
/// 1980; Hairer, Nørsett & Wanner I, Table II.5.2).
pub mod coefficients {
    use digitus_math::Real;

    /// Number of stages (the last is f at the new point: first-same-as-last).
    pub const STAGES: usize = 7;
    /// Abscissae c.
    pub const C: [Real; STAGES] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
    /// The strictly lower-triangular matrix A.
    pub const A: [[Real; STAGES]; STAGES] = [
        [0.0; STAGES],
        [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0, 0.0],
        [
            19372.0 / 6561.0,
            -25360.0 / 2187.0,
            64448.0 / 6561.0,
            -212.0 / 729.0,
            0.0,
            0.0,
            0.0,
        ],
        [
            9017.0 / 3168.0,
            -355.0 / 33.0,
            46732.0 / 5247.0,
            49.0 / 176.0,
            -5103.0 / 18656.0,
            0.0,
            0.0,
        ],
        B,
    ];
    /// Weights b of the fifth-order solution (= the last row of A).
    pub const B: [Real; STAGES] = [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
        0.0,
    ];
    /// Weights b̂ of the embedded fourth-order solution.
    pub const B_HAT: [Real; STAGES] = [
        5179.0 / 57600.0,
        0.0,
        7571.0 / 16695.0,
        393.0 / 640.0,
        -92097.0 / 339200.0,
        187.0 / 2100.0,
        1.0 / 40.0,
    ];
}

use coefficients::{A, B, B_HAT, C, STAGES};

/// Step-size controller: safety factor (Hairer, Nørsett & Wanner I §II.4).
const SAFETY: Real = 0.9;
/// Largest growth of h in one step (DOPRI5's facmax 10).
const GROWTH_MAX: Real = 10.0;
/// Largest shrinking of h in one step (DOPRI5's facmin 0.2).
const SHRINK_MIN: Real = 0.2;
/// Order of the error estimate's leading term, p̂ + 1.
const ERROR_ORDER: Real = 5.0;
/// PI exponents of DOPRI5 (Hairer, Nørsett & Wanner I §II.4): β = 0.04,
/// α = 1/5 − 0.75 β.
const PI_BETA: Real = 0.04;
const PI_ALPHA: Real = 1.0 / ERROR_ORDER - 0.75 * PI_BETA;

/// Integrate `dy/dt = f(t, y)` by Dormand-Prince 5(4) from `y(times[0]) =
/// y0`, returning the state at every time of `times` (strictly increasing,
/// the first one t₀). Same options (the Jacobian increment unused),
/// solution and errors as [`crate::ode::integrate`]; `Stats` counts steps,
/// rejections and evaluations (no Jacobians or Newton iterations).
pub fn integrate_explicit(
    system: &dyn OdeSystem,
    y0: &[Real],
    times: &[Real],
    options: &OdeOptions,
) -> Result<Solution, OdeError> {
    dormand_prince(system, y0, times, options, None).map(|(s, _)| s)
}

/// [`integrate_explicit`], also returning the accepted step sizes [s] in
/// order, for [`integrate_explicit_replayed`].
pub fn integrate_explicit_recorded(
    system: &dyn OdeSystem,
    y0: &[Real],
    times: &[Real],
    options: &OdeOptions,
) -> Result<(Solution, Vec<Real>), OdeError> {
    dormand_prince(system, y0, times, options, None)
}

/// Dormand-Prince 5(4) on the given step sizes `steps` (those an
/// [`integrate_explicit_recorded`] run accepted), every step taken without
/// the error test: the discrete solution is then a smooth function of the
/// system's parameters, so finite differences of it against the recorded
/// run are as accurate as their own truncation allows ("internal numerical
/// differentiation", Bock 1981; the adaptive run's step-size changes would
/// otherwise add noise of the order of the tolerance divided by the
/// difference step). `options` is checked as for [`integrate_explicit`].
///
/// # Errors
/// As [`integrate_explicit`]; [`OdeError::InvalidInput`] when the steps do
/// not reach the last output time.
pub fn integrate_explicit_replayed(
    system: &dyn OdeSystem,
    y0: &[Real],
    times: &[Real],
    options: &OdeOptions,
    steps: &[Real],
) -> Result<Solution, OdeError> {
    dormand_prince(system, y0, times, options, Some(steps)).map(|(s, _)| s)
}

/// The integrator: steps chosen by the error control, or replayed.
fn dormand_prince(
    system: &dyn OdeSystem,
    y0: &[Real],
    times: &[Real],
    options: &OdeOptions,
    replay: Option<&[Real]>,
) -> Result<(Solution, Vec<Real>), OdeError> {
    let n = system.dimension();
    let atol = crate::ode::validate(n, y0, times, options)?;
    let rtol = options.relative_tolerance;
    let mut stats = Stats::default();
    let mut states = Vec::with_capacity(times.len());
    states.push(y0.to_vec());
    let t_end = times[times.len() - 1];
    let mut t = times[0];
    let eval_into = |t: Real, y: &DVector<Real>, dydt: &mut DVector<Real>, stats: &mut Stats| {
        stats.derivative_evaluations += 1;
        system
            .derivative(t, y.as_slice(), dydt.as_mut_slice())
            .map_err(|message| OdeError::Derivative { t, message })
    };
    let eval = |t: Real, y: &DVector<Real>, stats: &mut Stats| {
        let mut dydt = DVector::zeros(n);
        eval_into(t, y, &mut dydt, stats)?;
        Ok::<_, OdeError>(dydt)
    };
    let weights_into = |a: &DVector<Real>, b: &DVector<Real>, w: &mut DVector<Real>| {
        error_weights_into(&atol, rtol, a, b, w)
    };
    let weights = |a: &DVector<Real>, b: &DVector<Real>| {
        let mut w = DVector::zeros(n);
        weights_into(a, b, &mut w);
        w
    };
    let mut y = DVector::from_column_slice(y0);
    let mut accepted = Vec::new();
    if times.len() == 1 {
        return Ok((
            Solution {
                times: times.to_vec(),
                states,
                stats,
            },
            accepted,
        ));
    }
    let mut f = eval(t, &y, &mut stats)?;
    if let Some(i) = f.iter().position(|v| !v.is_finite()) {
        return Err(OdeError::NonFinite {
            t,
            what: format!("initial derivative (component {i})"),
        });
    }
    let mut h = match (replay, options.initial_step) {
        (Some(_), _) => 0.0,
        (None, Some(h)) => h,
        (None, None) => {
            let w = weights(&y, &y);
            starting_step(t, &y, &f, &w, t_end - t, ERROR_ORDER, |t, y| {
                eval(t, y, &mut stats)
            })?
        }
    }
    .min(options.max_step);
    let mut next_output = 1;
    let mut controller = PiController::new(
        PI_ALPHA,
        PI_BETA,
        ERROR_ORDER,
        SAFETY,
        GROWTH_MAX,
        SHRINK_MIN,
    );
    let mut attempts = 0usize;
    let mut k: Vec<DVector<Real>> = vec![DVector::zeros(n); STAGES];
    // the step's buffers, reused: no allocation per step
    let mut yi = DVector::zeros(n);
    let mut y_new = DVector::zeros(n);
    let mut e = DVector::zeros(n);
    let mut w = DVector::zeros(n);
    while t < t_end {
        attempts += 1;
        h = next_step(replay, accepted.len(), t, h, t_end, attempts, options)?;
        k[0].copy_from(&f);
        for i in 1..STAGES {
            yi.copy_from(&y);
            for (j, kj) in k.iter().enumerate().take(i) {
                if A[i][j] != 0.0 {
                    yi.axpy(h * A[i][j], kj, 1.0);
                }
            }
            eval_into(t + C[i] * h, &yi, &mut k[i], &mut stats)?;
        }
        y_new.copy_from(&y);
        e.fill(0.0);
        for (i, ki) in k.iter().enumerate() {
            if B[i] != 0.0 {
                y_new.axpy(h * B[i], ki, 1.0);
            }
            e.axpy(h * (B[i] - B_HAT[i]), ki, 1.0);
        }
        weights_into(&y, &y_new, &mut w);
        let error = crate::ode::rms(&e, &w);
        let finite = y_new.iter().all(|v| v.is_finite());
        if replay.is_some() && !finite {
            return Err(OdeError::NonFinite {
                t,
                what: "the replayed step's state".into(),
            });
        }
        if (error <= 1.0 || replay.is_some()) && finite {
            accepted.push(h);
            let f_new = &k[STAGES - 1];
            let step = Step::new(t, h, t_end, [&y, &f, &y_new, f_new]);
            step.output(times, &mut next_output, &mut states);
            t = step.t_new;
            std::mem::swap(&mut y, &mut y_new);
            f.copy_from(f_new);
            stats.steps += 1;
            h *= controller.accepted(error);
        } else {
            stats.rejected += 1;
            h *= controller.rejected(error);
        }
    }
    Ok((
        Solution {
            times: times.to_vec(),
            states,
            stats,
        },
        accepted,
    ))
}
