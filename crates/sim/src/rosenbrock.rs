//! A linearly implicit integrator with error control for mildly stiff
//! systems that can approximate their own Jacobian: the Rosenbrock-W method
//! ROS34PW2.
//!
//! A PD-controlled finger is stiff in one mode: the distal joint's damping
//! Kᵈ acting on its small inertia (with the proximal joints free) gives
//! eigenvalues near −1000 s⁻¹ beside the movement's 10-30 s⁻¹, so
//! Dormand-Prince's steps stay at its stability limit (≈ 3.3/1000 s)
//! whatever the tolerance. The controller's Jacobian is known in closed
//! form (−M⁻¹Kᵖ, −M⁻¹Kᵈ): a W-method takes it as the approximation J̃
//! and solves one small linear system per stage, with no Newton iteration
//! and no finite-difference Jacobian.
//!
//! # The method
//!
//! Each step of length h from (t, y) solves, for i = 1..4,
//!
//! ```text
//! (I − hγJ̃) kᵢ = h f(t + αᵢh, y + Σⱼ<ᵢ αᵢⱼ kⱼ) + h J̃ Σⱼ<ᵢ γᵢⱼ kⱼ
//! yₙ₊₁ = y + Σ bᵢ kᵢ,   error estimate Σ (bᵢ − b̂ᵢ) kᵢ
//! ```
//!
//! with J̃ = [`ApproximateJacobian::approximate_jacobian`] at (t, y). The
//! coefficients are ROS34PW2 of Rang & Angermann, "New Rosenbrock
//! W-methods of order 3 for partial differential algebraic equations of
//! index 1", BIT 45 (2005) 761-787: order 3 for *any* J̃ (a W-method:
//! the order conditions hold without J̃ = ∂f/∂y, so an approximate, or
//! even zero, Jacobian costs stability, not accuracy), embedded order 2,
//! L-stable and stiffly accurate with the exact Jacobian. ∂f/∂t is
//! approximated by zero (the time a state component with a zero column
//! of J̃: again a W-method's freedom). The tests check the order with the
//! exact, a wrong and a zero J̃, on a linear and a nonlinear system, and
//! the step count on a stiff one.
//!
//! # Error control and output
//!
//! As [`crate::explicit`]: the weighted RMS norm with weights
//! atolᵢ + rtol·max(|yₙ,ᵢ|, |yₙ₊₁,ᵢ|), accept when ≤ 1; the PI controller
//! of [`crate::ode`] for an error of order 3 (α = 0.7/3, β = 0.4/3),
//! safety 0.9, growth at most ×5 (×1 after a rejection), shrinking at most
//! ×0.2. States at the output times by the cubic Hermite interpolant of
//! each step (f at the new point is the next step's first stage). An
//! accepted step costs four evaluations of f (stages 2-4 and the new
//! point), one of J̃ and the LU factorisation of I − hγJ̃ (n × n); a
//! rejected one three evaluations and a factorisation (J̃ is kept).

use crate::iteration::IterationMatrix;
use crate::ode::{
    OdeError, OdeOptions, OdeSystem, PiController, Solution, Stats, Step, error_weights_into,
    next_step, starting_step, step_end,
};
use digitus_math::Real;
use nalgebra::{DMatrix, DVector};

/// A system that supplies an approximation of its Jacobian ∂f/∂y.
pub trait ApproximateJacobian: OdeSystem {
    /// J̃ ≈ ∂f/∂y at (t, y) into `jacobian` (n × n, zeroed on entry). Any
    /// matrix keeps the method's order; the closer to the stiff part of
    /// the true Jacobian, the longer the stable steps. An `Err` stops the
    /// integration with that message.
    fn approximate_jacobian(
        &self,
        t: Real,
        y: &[Real],
        jacobian: &mut DMatrix<Real>,
    ) -> Result<(), String>;
}

/// The coefficients of ROS34PW2 (Rang & Angermann, BIT 45, 2005, Table
/// "ROS34PW2"), in the form of Hairer & Wanner II §IV.7: stage arguments
/// αᵢⱼ, Jacobian couplings γᵢⱼ (strictly lower; the diagonal is
/// [`GAMMA`]), weights b and the embedded b̂.
pub mod coefficients {
    use digitus_math::Real;

    /// Number of stages.
    pub const STAGES: usize = 4;
    /// The diagonal γ: the root near 0.4359 of 6γ³ − 18γ² + 9γ − 1 (as for
    /// L-stable 3-stage SDIRKs).
    pub const GAMMA: Real = 4.358_665_215_084_59e-1;
    /// αᵢⱼ, strictly lower triangular.
    pub const ALPHA: [[Real; STAGES]; STAGES] = [
        [0.0; STAGES],
        [8.717_330_430_169_18e-1, 0.0, 0.0, 0.0],
        [
            8.445_706_001_536_942e-1,
            -1.129_906_423_648_419e-1,
            0.0,
            0.0,
        ],
        [0.0, 0.0, 1.0, 0.0],
    ];
    /// γᵢⱼ below the diagonal.
    pub const COUPLING: [[Real; STAGES]; STAGES] = [
        [0.0; STAGES],
        [-8.717_330_430_169_18e-1, 0.0, 0.0, 0.0],
        [
            -9.033_805_701_304_408e-1,
            5.418_067_238_809_533e-2,
            0.0,
            0.0,
        ],
        [
            2.421_238_070_609_535e-1,
            -1.223_250_583_904_515,
            5.452_602_553_351_021e-1,
            0.0,
        ],
    ];
    /// Weights b of the third-order solution.
    pub const B: [Real; STAGES] = [
        2.421_238_070_609_535e-1,
        -1.223_250_583_904_515,
        1.545_260_255_335_102,
        4.358_665_215_084_59e-1,
    ];
    /// Weights b̂ of the embedded second-order solution.
    pub const B_HAT: [Real; STAGES] = [
        3.781_090_314_581_937e-1,
        -9.604_229_221_242_318e-2,
        0.5,
        2.179_332_607_542_295e-1,
    ];
}

use coefficients::{ALPHA, B, B_HAT, COUPLING, GAMMA, STAGES};

/// Step-size controller: safety factor (Hairer & Wanner II §IV.2).
const SAFETY: Real = 0.9;
/// Largest growth of h in one step.
const GROWTH_MAX: Real = 5.0;
/// Largest shrinking of h in one step.
const SHRINK_MIN: Real = 0.2;
/// Order of the error estimate's leading term, p̂ + 1.
const ERROR_ORDER: Real = 3.0;
/// PI controller exponents (Gustafsson, Lundh & Söderlind 1988), as the
/// ESDIRK of [`crate::ode`]: α = 0.7/k, β = 0.4/k, k = p̂ + 1.
const PI_ALPHA: Real = 0.7 / ERROR_ORDER;
const PI_BETA: Real = 0.4 / ERROR_ORDER;

/// Integrate `dy/dt = f(t, y)` by ROS34PW2 from `y(times[0]) = y0`,
/// returning the state at every time of `times` (strictly increasing, the
/// first one t₀) and the accepted step sizes [s]; with `replay` (the steps
/// of an earlier run), on those steps without the error test (the
/// discrete solution then is a smooth function of the system's
/// parameters: see [`crate::explicit::integrate_explicit_replayed`]).
/// Options, solution and errors as [`crate::ode::integrate`] (the
/// Jacobian increment unused; `Stats::jacobians` counts J̃,
/// `factorisations` the LUs).
///
/// # Errors
/// As [`crate::ode::integrate`]; [`OdeError::InvalidInput`] when the
/// replayed steps do not reach the last output time; a J̃ that is not
/// finite or an I − hγJ̃ that is singular on a replayed step.
pub fn integrate_rosenbrock_w(
    system: &dyn ApproximateJacobian,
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
    let mut accepted = Vec::new();
    if times.len() == 1 {
        let solution = Solution {
            times: times.to_vec(),
            states,
            stats,
        };
        return Ok((solution, accepted));
    }
    let t_end = times[times.len() - 1];
    let mut t = times[0];
    let eval_into = |t: Real, y: &DVector<Real>, dydt: &mut DVector<Real>, stats: &mut Stats| {
        stats.derivative_evaluations += 1;
        system
            .derivative(t, y.as_slice(), dydt.as_mut_slice())
            .map_err(|message| OdeError::Derivative { t, message })
    };
    let weights_into = |a: &DVector<Real>, b: &DVector<Real>, w: &mut DVector<Real>| {
        error_weights_into(&atol, rtol, a, b, w)
    };
    let mut y = DVector::from_column_slice(y0);
    let mut f = DVector::zeros(n);
    eval_into(t, &y, &mut f, &mut stats)?;
    if let Some(i) = f.iter().position(|v| !v.is_finite()) {
        return Err(OdeError::NonFinite {
            t,
            what: format!("initial derivative (component {i})"),
        });
    }
    let mut w = DVector::zeros(n);
    let mut h = match (replay, options.initial_step) {
        (Some(_), _) => 0.0,
        (None, Some(h)) => h,
        (None, None) => {
            weights_into(&y, &y, &mut w);
            starting_step(t, &y, &f, &w, t_end - t, ERROR_ORDER, |t, y| {
                let mut d = DVector::zeros(n);
                eval_into(t, y, &mut d, &mut stats)?;
                Ok(d)
            })?
        }
    }
    .min(options.max_step);
    let mut jacobian = DMatrix::zeros(n, n);
    let mut iteration = IterationMatrix::new(n);
    let mut jacobian_at = None;
    let mut k: Vec<DVector<Real>> = vec![DVector::zeros(n); STAGES];
    let (mut yi, mut fi, mut coupled) = (DVector::zeros(n), DVector::zeros(n), DVector::zeros(n));
    let (mut y_new, mut f_new, mut e) = (DVector::zeros(n), DVector::zeros(n), DVector::zeros(n));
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
    while t < t_end {
        attempts += 1;
        h = next_step(replay, accepted.len(), t, h, t_end, attempts, options)?;
        if jacobian_at != Some(t) {
            jacobian.fill(0.0);
            system
                .approximate_jacobian(t, y.as_slice(), &mut jacobian)
                .map_err(|message| OdeError::Derivative { t, message })?;
            stats.jacobians += 1;
            if jacobian.iter().any(|v| !v.is_finite()) {
                return Err(OdeError::NonFinite {
                    t,
                    what: "approximate Jacobian".into(),
                });
            }
            jacobian_at = Some(t);
        }
        let factorised = iteration.factorise(&jacobian, h * GAMMA);
        stats.factorisations += 1;
        let mut solved = true;
        for i in 0..STAGES {
            if i == 0 {
                fi.copy_from(&f);
            } else {
                yi.copy_from(&y);
                for (j, kj) in k.iter().enumerate().take(i) {
                    if ALPHA[i][j] != 0.0 {
                        yi.axpy(ALPHA[i][j], kj, 1.0);
                    }
                }
                let c: Real = ALPHA[i].iter().sum();
                eval_into(t + c * h, &yi, &mut fi, &mut stats)?;
            }
            // right-hand side h fᵢ + h J̃ Σ γᵢⱼ kⱼ, solved in place
            coupled.fill(0.0);
            for (j, kj) in k.iter().enumerate().take(i) {
                coupled.axpy(COUPLING[i][j], kj, 1.0);
            }
            let ki = &mut k[i];
            ki.gemv(h, &jacobian, &coupled, 0.0);
            ki.axpy(h, &fi, 1.0);
            if !(factorised && iteration.solve(ki.as_mut_slice()))
                || ki.iter().any(|v| !v.is_finite())
            {
                solved = false;
                break;
            }
        }
        let mut error = Real::INFINITY;
        if solved {
            y_new.copy_from(&y);
            e.fill(0.0);
            for (i, ki) in k.iter().enumerate() {
                y_new.axpy(B[i], ki, 1.0);
                e.axpy(B[i] - B_HAT[i], ki, 1.0);
            }
            weights_into(&y, &y_new, &mut w);
            error = crate::ode::rms(&e, &w);
        }
        if replay.is_some() && !(solved && error.is_finite()) {
            return Err(OdeError::NonFinite {
                t,
                what: "the replayed step's state".into(),
            });
        }
        if replay.is_some() || error <= 1.0 {
            eval_into(step_end(t, h, t_end), &y_new, &mut f_new, &mut stats)?;
            let step = Step::new(t, h, t_end, [&y, &f, &y_new, &f_new]);
            step.output(times, &mut next_output, &mut states);
            accepted.push(h);
            t = step.t_new;
            std::mem::swap(&mut y, &mut y_new);
            std::mem::swap(&mut f, &mut f_new);
            stats.steps += 1;
            h *= controller.accepted(error);
        } else {
            stats.rejected += 1;
            h *= controller.rejected(error);
        }
    }
    let solution = Solution {
        times: times.to_vec(),
        states,
        stats,
    };
    Ok((solution, accepted))
}
