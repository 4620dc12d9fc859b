//! A stiff ODE integrator with error control: `dy/dt = f(t, y)`, `y(t₀) = y₀`.
//!
//! # Why implicit
//!
//! The hand is a low-mass, damped, stiff system. A phalanx of a few grams
//! and a couple of centimetres has a moment of inertia about its proximal
//! joint of I ≈ m L²/3 ≈ 3e-7 to 5e-6 kg m², while the passive joint damping
//! and stiffness are B ≈ 5e-5 to 1e-3 N m s/rad and K ≈ 2e-3 to 0.05 N m/rad
//! (the means of Tsakonas et al. 2023, `digitus_model::hand::TSAKONAS_2023_MEAN`).
//! For one joint, `I θ̈ + B θ̇ + K θ = 0` has the eigenvalues
//! `λ = (−B ± √(B² − 4 K I)) / (2 I)`: when damping dominates inertia the fast
//! one is ≈ −B/I (time constant I/B ≈ 1-5 ms; 5 ms for the reference finger
//! I = 5e-6, B = 1e-3) and the slow one ≈ −K/B (20-50 ms); the chain's mass
//! matrix, coordinate-limit springs, stiff tendons and the fibre-length
//! states of the Hill muscles add faster modes still. An explicit method
//! must keep `h |λ_fast|` inside its small stability region for the whole
//! run even after the fast modes have decayed; an L-stable implicit method
//! takes the steps that the accuracy of the slow motion needs, and damps
//! the fast modes completely (`R(−∞) = 0`).
//!
//! # The method
//!
//! ESDIRK3(2)4L\[2\]SA, the implicit (ESDIRK) half of the additive pair
//! ARK3(2)4L\[2\]SA of Kennedy & Carpenter, "Additive Runge-Kutta schemes for
//! convection-diffusion-reaction equations", Appl. Numer. Math. 44 (2003)
//! 139-181 (the coefficients of [`coefficients`] are the rational numbers
//! printed there; SUNDIALS ARKODE ships the same table as its default
//! third-order DIRK, `ARK324L2SA_DIRK_4_2_3`). Four stages, the first
//! explicit (it is the last stage of the previous step: first-same-as-last),
//! three implicit stages with one diagonal γ ≈ 0.43587, so one matrix
//! `I − hγJ` serves every stage. Properties, each checked by the tests from
//! its definition:
//!
//! * order 3, embedded order 2 (the error estimate);
//! * stage order 2 (`Σⱼ aᵢⱼ cⱼ = cᵢ²/2`), which limits order reduction on
//!   stiff problems;
//! * stiffly accurate (the last row of A is b, so y₁ is the last stage and
//!   `f(t₁, y₁)` is known at the end of each step) and L-stable: γ is the
//!   root of `6γ³ − 18γ² + 9γ − 1 = 0` in (1/3, 1/2) that makes the
//!   third-order stability function vanish at infinity (the γ of Alexander
//!   1977's SDIRK3).
//!
//! Why this one: among the methods the issue names it has the fewest
//! implicit stages for order 3 with an embedded estimate (3 solves a step,
//! against Radau IIA(5)'s 3-dimensional complex system and TR-BDF2's order
//! 2), and third order suits the accuracy asked of a hand simulation
//! (0.01° for tolerances of 1e-6): fewer right-hand-side evaluations than
//! TR-BDF2 at those tolerances, much simpler than Radau.
//!
//! # Stage equations and Newton
//!
//! Stage i solves `Yᵢ = ψᵢ + hγ f(tₙ + cᵢh, Yᵢ)`, `ψᵢ = yₙ + h Σ_{j<i} aᵢⱼ Fⱼ`,
//! by simplified Newton: `(I − hγJ) ΔY = ψᵢ + hγ f(Yᵢ) − Yᵢ`, one derivative
//! evaluation and one LU back-substitution an iteration. The iteration
//! starts from `yₙ + h ∫₀^{cᵢ} p`, p the polynomial through the stage
//! derivatives known so far (one of the stage-value predictors reviewed by
//! Kennedy & Carpenter 2016, NASA/TM-2016-219173; exact when f is a
//! polynomial in t of degree i − 1). After convergence the stage derivative
//! is taken from the stage equation, `Fᵢ = (Yᵢ − ψᵢ)/(hγ)`, not evaluated
//! again (Hairer & Wanner, Solving ODE II, §IV.8: this saves an evaluation
//! and does not amplify the Newton error by the stiff Lipschitz constant).
//! Convergence test of Hairer & Wanner §IV.8: with the rate
//! `θ = ‖Δₖ‖/‖Δₖ₋₁‖` and `η = θ/(1 − θ)`, stop when `η ‖Δₖ‖ ≤ κ = 0.05` in the
//! weighted norm below (a twentieth of the tolerance), or when a correction
//! is below 1e-3 κ (rounding level); give up when θ ≥ 1, when
//! `θ^(kmax−k)/(1 − θ) ‖Δₖ‖ > κ` predicts failure within kmax = 7
//! iterations, or on a non-finite value. η is known only once this step has
//! measured a rate: the first implicit stage of each step iterates at least
//! twice, the later ones may stop after one iteration with the η of the
//! earlier stages. (Carrying η from step to step, as RADAU5 does with
//! `η^0.8`, accepted unconverged stages with a stale Jacobian on Robertson's
//! problem and drove the solution to negative concentrations; a step of the
//! finger pendulum costs 4.5 evaluations, against 3.9 with it.)
//!
//! * **Jacobian**: forward differences column by column with CVODE's
//!   increment `δⱼ = max(√ε |yⱼ|, r₀ (atolⱼ + rtol |yⱼ|))`,
//!   `r₀ = 1000 |h| ε n ‖f‖` (Hindmarsh et al., SUNDIALS), rounded so that
//!   `yⱼ + δⱼ` is exact, differenced against a fresh `f(tₙ, yₙ)`: n + 1
//!   evaluations. It is kept across steps and recomputed only
//!   when Newton converged slowly in the last step (θ > 0.2), or failed with
//!   a Jacobian from an earlier point.
//! * **LU** of `I − hγJ` (partial pivoting, in buffers kept across
//!   steps; the crate's `iteration` module): kept while h is
//!   unchanged. The step-size controller keeps h when it would grow it by
//!   less than 20 % (RADAU5's `quot2 = 1.2`), so steady stretches reuse one
//!   factorisation.
//! * **Newton failure**: with a stale Jacobian, a fresh one and the same h;
//!   with a fresh one, the step is rejected and retried with h/4.
//!
//! # Error control
//!
//! Error estimate `e = h Σ (bᵢ − b̂ᵢ) Fᵢ` (local order 3), norm
//! `‖e‖ = √(Σ (eᵢ/wᵢ)²/n)` with `wᵢ = atolᵢ + rtol max(|yₙ,ᵢ|, |yₙ₊₁,ᵢ|)`;
//! a step is accepted when `‖e‖ ≤ 1`. New step: the PI controller of
//! Gustafsson, Lundh & Söderlind (BIT 28, 1988), `h·0.9·‖e‖^(−0.7/3)·‖e_prev‖^(0.4/3)`
//! (Hairer & Wanner, Solving ODE I §II.4 and II §IV.2), the elementary
//! `h·0.9·‖e‖^(−1/3)` after a rejection or on the first step; growth at
//! most ×5 (×1 right after a rejection), shrinking at most ×0.2. The first
//! step follows Hairer, Nørsett & Wanner, Solving ODE I §II.4 (one extra
//! evaluation) unless [`OdeOptions::initial_step`] is given. The step is
//! clipped to [`OdeOptions::max_step`] and to the last output time, which is
//! reached exactly.
//!
//! With error-per-step control and a local error estimate of order 3 for a
//! third-order method, the global error is roughly proportional to the
//! tolerance (tolerance proportionality): halving the tolerances halves
//! the error. The evidence (`tests/ode.rs`), for the finger of the issue
//! (I = 5e-6 kg m², K = 0.05 N m/rad, B = 1e-3 N m s/rad, θ₀ = 0.5 rad,
//! critically damped) and a lightly damped variant (B = 1e-4, ζ = 0.1),
//! over 2 s against the closed form:
//!
//! | case | tolerances | largest θ error | change on halving both tolerances | steps | evaluations |
//! |---|---|---|---|---|---|
//! | critically damped | defaults (1e-6, 1e-8) | 7.4e-6° | 3.8e-6° | 445 | 1994 |
//! | ζ = 0.1 | defaults | 3.3e-5° | 1.8e-5° | 3568 | 14574 |
//! | critically damped | 1e-8, 1e-10 | 1.6e-9 rad | | 1995 | 8032 |
//!
//! Over rtol 1e-4 … 5e-8 (atol = rtol/100) the error goes as tol^0.91.
//!
//! # Output
//!
//! The state at each requested time comes from the cubic Hermite
//! interpolant between accepted steps, built from the state and derivative
//! at both ends (the derivative at the end is the last stage's, available
//! because the method is stiffly accurate): third-order accurate like the
//! method, and C¹ across steps.
//!
//! # Defaults
//!
//! rtol 1e-6, atol 1e-8 for every component, no maximum step, 100 000 step
//! attempts. The absolute tolerance sets the size below which a component
//! counts as zero: choose it per component in the component's units
//! (e.g. 1e-8 rad for angles, 1e-6 rad/s for speeds, 1e-9 m for fibre
//! lengths).
//!
//! # Errors
//!
//! Never a panic and never a NaN in the result: bad inputs, a derivative
//! that returns `Err` (the integration stops with its message and time), a
//! non-finite initial derivative or Jacobian, a step size that underflows
//! (e.g. at a blow-up, where every step fails until h ≤ 16 ε |t|) and too
//! many steps are [`OdeError`]s naming the time.

use crate::iteration::IterationMatrix;
use digitus_math::Real;
use nalgebra::{DMatrix, DVector};

/// A system `dy/dt = f(t, y)` of fixed dimension.
pub trait OdeSystem {
    /// The number of state components.
    fn dimension(&self) -> usize;
    /// dy/dt at (t, y) into `dydt` (both of length [`OdeSystem::dimension`]);
    /// an `Err` stops the integration with that message.
    fn derivative(&self, t: Real, y: &[Real], dydt: &mut [Real]) -> Result<(), String>;
}

/// Absolute tolerance: one value for all components, or one per component.
#[derive(Debug, Clone, PartialEq)]
pub enum AbsoluteTolerance {
    /// The same absolute tolerance for every component.
    Uniform(Real),
    /// One absolute tolerance per component (length = dimension).
    PerComponent(Vec<Real>),
}

impl From<Real> for AbsoluteTolerance {
    fn from(value: Real) -> Self {
        AbsoluteTolerance::Uniform(value)
    }
}

impl From<Vec<Real>> for AbsoluteTolerance {
    fn from(value: Vec<Real>) -> Self {
        AbsoluteTolerance::PerComponent(value)
    }
}

/// Options of [`integrate`]. `OdeOptions::default()` gives the documented
/// defaults (module doc, "Defaults").
#[derive(Debug, Clone, PartialEq)]
pub struct OdeOptions {
    /// Relative tolerance (≥ 0). Default 1e-6.
    pub relative_tolerance: Real,
    /// Absolute tolerance in the units of each component (≥ 0; with rtol it
    /// must make every weight positive). Default 1e-8 for all.
    pub absolute_tolerance: AbsoluteTolerance,
    /// First step size [s]; `None` chooses it (Hairer, Nørsett & Wanner I §II.4).
    pub initial_step: Option<Real>,
    /// Largest step size [s] (> 0, may be infinite). Default infinite.
    pub max_step: Real,
    /// Largest number of step attempts, accepted and rejected. Default 100 000.
    pub max_steps: usize,
    /// Smallest finite-difference increment of the Jacobian, relative to
    /// each component's tolerance scale atolⱼ + rtol·|yⱼ| (default 0). A
    /// right-hand side computed by inner iterative solvers (wrapping
    /// geodesics, muscle equilibria) carries noise at their tolerance, which
    /// a √ε increment would magnify into the Jacobian; a floor of a few
    /// tolerance units keeps the differences above it.
    pub min_jacobian_increment: Real,
}

impl Default for OdeOptions {
    fn default() -> Self {
        OdeOptions {
            relative_tolerance: DEFAULT_RELATIVE_TOLERANCE,
            absolute_tolerance: AbsoluteTolerance::Uniform(DEFAULT_ABSOLUTE_TOLERANCE),
            initial_step: None,
            max_step: Real::INFINITY,
            max_steps: DEFAULT_MAX_STEPS,
            min_jacobian_increment: 0.0,
        }
    }
}

impl OdeOptions {
    /// The defaults with the given relative and absolute tolerances.
    pub fn with_tolerances(
        relative_tolerance: Real,
        absolute_tolerance: impl Into<AbsoluteTolerance>,
    ) -> Self {
        OdeOptions {
            relative_tolerance,
            absolute_tolerance: absolute_tolerance.into(),
            ..OdeOptions::default()
        }
    }
}

/// Default relative tolerance (module doc, "Defaults").
pub const DEFAULT_RELATIVE_TOLERANCE: Real = 1e-6;
/// Default absolute tolerance (module doc, "Defaults").
pub const DEFAULT_ABSOLUTE_TOLERANCE: Real = 1e-8;
/// Default largest number of step attempts.
pub const DEFAULT_MAX_STEPS: usize = 100_000;

/// Work counters of one integration.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Accepted steps.
    pub steps: usize,
    /// Rejected steps (error test failures and Newton failures).
    pub rejected: usize,
    /// Of the rejected steps, those whose Newton iteration failed.
    pub newton_failures: usize,
    /// Calls of [`OdeSystem::derivative`] (Jacobians and the start included).
    pub derivative_evaluations: usize,
    /// Jacobians: finite-difference ones (ESDIRK), approximate ones
    /// supplied by the system (Rosenbrock-W).
    pub jacobians: usize,
    /// LU factorisations of `I − hγJ`.
    pub factorisations: usize,
    /// Newton iterations (each one derivative evaluation and one solve).
    pub newton_iterations: usize,
}

/// The result of [`integrate`]: the states at the requested times.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// The requested output times [s].
    pub times: Vec<Real>,
    /// The state at each output time (`states[0]` is y₀).
    pub states: Vec<Vec<Real>>,
    /// Work counters.
    pub stats: Stats,
}

/// Why an integration stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OdeError {
    /// Bad input: dimension, initial state, output times or options.
    #[error("invalid ODE input: {0}")]
    InvalidInput(String),
    /// Every step failed down to a step size that no longer advances t.
    #[error(
        "step size underflow at t = {t} (h = {h:e}): the solution may blow up or be discontinuous there"
    )]
    StepSizeUnderflow {
        /// Time reached [s].
        t: Real,
        /// The step size that failed [s].
        h: Real,
    },
    /// [`OdeOptions::max_steps`] attempts did not reach the last output time.
    #[error("maximum number of steps ({max_steps}) exceeded at t = {t}")]
    MaxStepsExceeded {
        /// Time reached [s].
        t: Real,
        /// The limit.
        max_steps: usize,
    },
    /// The system's derivative returned an error.
    #[error("the derivative failed at t = {t}: {message}")]
    Derivative {
        /// Time of the failed evaluation [s].
        t: Real,
        /// The system's message.
        message: String,
    },
    /// A non-finite value where the integration cannot go on.
    #[error("non-finite {what} at t = {t}")]
    NonFinite {
        /// Time [s].
        t: Real,
        /// What was not finite.
        what: String,
    },
}

/// The Butcher table of ESDIRK3(2)4L\[2\]SA: Kennedy & Carpenter, Appl. Numer.
/// Math. 44 (2003) 139-181, the implicit table of ARK3(2)4L\[2\]SA, as the
/// rational numbers printed there (13-digit rationals of the exact method).
pub mod coefficients {
    use digitus_math::Real;

    /// The diagonal γ (K&C 2003): the root near 0.4359 of 6γ³ − 18γ² + 9γ − 1.
    pub const GAMMA: Real = 1767732205903.0 / 4055673282236.0;
    /// Number of stages.
    pub const STAGES: usize = 4;
    /// Abscissae c (K&C 2003): c₂ = 2γ, c₃ = 3/5, c₄ = 1.
    pub const C: [Real; STAGES] = [0.0, 1767732205903.0 / 2027836641118.0, 3.0 / 5.0, 1.0];
    /// The matrix A, lower triangular (K&C 2003); the first stage is explicit.
    pub const A: [[Real; STAGES]; STAGES] = [
        [0.0, 0.0, 0.0, 0.0],
        [GAMMA, GAMMA, 0.0, 0.0],
        [
            2746238789719.0 / 10658868560708.0,
            -640167445237.0 / 6845629431997.0,
            GAMMA,
            0.0,
        ],
        B,
    ];
    /// Weights b of the third-order solution (K&C 2003) = the last row of A.
    pub const B: [Real; STAGES] = [
        1471266399579.0 / 7840856788654.0,
        -4482444167858.0 / 7529755066697.0,
        11266239266428.0 / 11593286722821.0,
        GAMMA,
    ];
    /// Weights b̂ of the embedded second-order solution (K&C 2003).
    pub const B_HAT: [Real; STAGES] = [
        2756255671327.0 / 12835298489170.0,
        -10771552573575.0 / 22201958757719.0,
        9247589265047.0 / 10645013368117.0,
        2193209047091.0 / 5459859503100.0,
    ];
}

use coefficients::{A, B, B_HAT, C, GAMMA, STAGES};

/// Newton stops when η‖Δ‖ ≤ κ (Hairer & Wanner II §IV.8 suggest κ between
/// 0.01 and 0.1 of the tolerance; the weighted norm has tolerance 1).
const NEWTON_KAPPA: Real = 0.05;
/// A Newton correction this small (in the weighted norm, where the
/// tolerance is 1) is converged: its rate θ would only measure rounding.
const NEWTON_ROUNDOFF: Real = 1e-3 * NEWTON_KAPPA;
/// Newton iterations at most per stage (Hairer & Wanner's SDIRK4 uses 7).
const NEWTON_MAX_ITERATIONS: usize = 7;
/// A step whose slowest Newton rate exceeds this refreshes the Jacobian.
const THETA_REFRESH_JACOBIAN: Real = 0.2;
/// Step-size controller: safety factor (Hairer & Wanner I §II.4).
const SAFETY: Real = 0.9;
/// Largest growth of h in one step.
const GROWTH_MAX: Real = 5.0;
/// Largest shrinking of h after an error test failure.
const SHRINK_MIN: Real = 0.2;
/// Growth ratios in [1, KEEP_STEP_BELOW] keep h and so the LU (RADAU5's quot2).
const KEEP_STEP_BELOW: Real = 1.2;
/// Step reduction after a Newton failure with a fresh Jacobian.
const NEWTON_FAILURE_SHRINK: Real = 0.25;
/// Order of the error estimate's leading term, p̂ + 1.
const ERROR_ORDER: Real = 3.0;
/// PI controller exponents (Gustafsson, Lundh & Söderlind 1988; Hairer &
/// Wanner II §IV.2): α = 0.7/k, β = 0.4/k with k = p̂ + 1.
const PI_ALPHA: Real = 0.7 / ERROR_ORDER;
const PI_BETA: Real = 0.4 / ERROR_ORDER;

/// Integrate `dy/dt = f(t, y)` from `y(times[0]) = y0`, returning the state at
/// every time of `times` (strictly increasing, the first one t₀). `progress`,
/// if given, is called with t after every accepted step.
///
/// The method, its error control and its Newton strategy are in the module
/// documentation.
pub fn integrate(
    system: &dyn OdeSystem,
    y0: &[Real],
    times: &[Real],
    options: &OdeOptions,
    progress: Option<&mut dyn FnMut(Real)>,
) -> Result<Solution, OdeError> {
    let n = system.dimension();
    let atol = validate(n, y0, times, options)?;
    let mut solver = Solver {
        system,
        n,
        rtol: options.relative_tolerance,
        atol,
        stats: Stats::default(),
        min_increment: options.min_jacobian_increment,
        jacobian: DMatrix::zeros(n, n),
        iteration: IterationMatrix::new(n),
    };
    solver.run(y0, times, options, progress)
}

/// Check the inputs; return the absolute tolerance per component.
pub(crate) fn validate(
    n: usize,
    y0: &[Real],
    times: &[Real],
    options: &OdeOptions,
) -> Result<Vec<Real>, OdeError> {
    let bad = |m: String| Err(OdeError::InvalidInput(m));
    if n == 0 {
        return bad("the system has dimension 0".into());
    }
    if y0.len() != n {
        return bad(format!(
            "the initial state has {} components, the system {n}",
            y0.len()
        ));
    }
    if let Some(i) = y0.iter().position(|v| !v.is_finite()) {
        return bad(format!("initial state component {i} is {}", y0[i]));
    }
    if times.is_empty() {
        return bad("no output times (the first one is the initial time)".into());
    }
    if let Some(i) = times.iter().position(|v| !v.is_finite()) {
        return bad(format!("output time {i} is {}", times[i]));
    }
    if let Some(i) = times.windows(2).position(|w| w[1] <= w[0]) {
        return bad(format!(
            "output times must increase strictly: times[{}] = {} after times[{i}] = {}",
            i + 1,
            times[i + 1],
            times[i]
        ));
    }
    let rtol = options.relative_tolerance;
    if !(rtol.is_finite() && rtol >= 0.0) {
        return bad(format!(
            "relative tolerance {rtol} must be finite and non-negative"
        ));
    }
    let atol = match &options.absolute_tolerance {
        AbsoluteTolerance::Uniform(a) => vec![*a; n],
        AbsoluteTolerance::PerComponent(v) => {
            if v.len() != n {
                return bad(format!(
                    "{} absolute tolerances for a system of dimension {n}",
                    v.len()
                ));
            }
            v.clone()
        }
    };
    for (i, &a) in atol.iter().enumerate() {
        if !(a.is_finite() && a >= 0.0) {
            return bad(format!(
                "absolute tolerance of component {i} is {a}: it must be finite and non-negative"
            ));
        }
        if a == 0.0 && rtol == 0.0 {
            return bad(format!(
                "component {i} has zero absolute and relative tolerance"
            ));
        }
    }
    if options.max_step.is_nan() || options.max_step <= 0.0 {
        return bad(format!(
            "maximum step {} must be positive",
            options.max_step
        ));
    }
    if let Some(h) = options.initial_step {
        if !(h.is_finite() && h > 0.0) {
            return bad(format!("initial step {h} must be positive and finite"));
        }
    }
    if options.max_steps == 0 {
        return bad("the maximum number of steps is 0".into());
    }
    Ok(atol)
}

/// The outcome of one step attempt.
enum Attempt {
    /// Newton converged on every stage.
    Converged {
        y_new: DVector<Real>,
        f_new: DVector<Real>,
        error: Real,
        theta_max: Real,
    },
    /// Newton diverged, converged too slowly, met a non-finite value, or the
    /// matrix was singular.
    NewtonFailed,
}

struct Solver<'a> {
    system: &'a dyn OdeSystem,
    n: usize,
    rtol: Real,
    atol: Vec<Real>,
    stats: Stats,
    min_increment: Real,
    jacobian: DMatrix<Real>,
    /// LU of I − hγJ (for the hγ it records).
    iteration: IterationMatrix,
}

impl Solver<'_> {
    fn run(
        &mut self,
        y0: &[Real],
        times: &[Real],
        options: &OdeOptions,
        mut progress: Option<&mut dyn FnMut(Real)>,
    ) -> Result<Solution, OdeError> {
        let t0 = times[0];
        let t_end = times[times.len() - 1];
        let mut states = Vec::with_capacity(times.len());
        states.push(y0.to_vec());
        if times.len() == 1 {
            return Ok(Solution {
                times: times.to_vec(),
                states,
                stats: self.stats,
            });
        }
        let mut t = t0;
        let mut y = DVector::from_column_slice(y0);
        let mut f = self.eval(t, &y)?;
        if let Some(i) = f.iter().position(|v| !v.is_finite()) {
            return Err(OdeError::NonFinite {
                t,
                what: format!("initial derivative (component {i})"),
            });
        }
        let mut h = match options.initial_step {
            Some(h) => h,
            None => self.initial_step(t, &y, &f, t_end - t0)?,
        }
        .min(options.max_step);
        let mut next_output = 1;
        let mut jacobian_current = false;
        let mut need_jacobian = true;
        let mut error_previous: Option<Real> = None;
        let mut rejected_last = false;
        let mut attempts = 0usize;

        while t < t_end {
            attempts += 1;
            h = attempt_step(t, h, t_end, attempts, options)?;
            if need_jacobian {
                self.finite_difference_jacobian(t, h, &y)?;
                jacobian_current = true;
                need_jacobian = false;
                self.iteration.clear();
            }
            let factorised = self.iteration.scale() == Some(h * GAMMA) || self.factorise(h);
            let attempt = if factorised {
                self.step(t, h, &y, &f)?
            } else {
                Attempt::NewtonFailed
            };
            match attempt {
                Attempt::Converged {
                    y_new,
                    f_new,
                    error,
                    theta_max,
                } if error <= 1.0 => {
                    // accepted: dense output over [t, t + h]
                    let step = Step::new(t, h, t_end, [&y, &f, &y_new, &f_new]);
                    step.output(times, &mut next_output, &mut states);
                    t = step.t_new;
                    y = y_new;
                    f = f_new;
                    self.stats.steps += 1;
                    jacobian_current = false;
                    if theta_max > THETA_REFRESH_JACOBIAN {
                        need_jacobian = true;
                    }
                    let mut factor = match error_previous {
                        Some(e_prev) if !rejected_last => {
                            SAFETY * error.max(1e-10).powf(-PI_ALPHA) * e_prev.powf(PI_BETA)
                        }
                        _ => SAFETY * error.max(1e-10).powf(-1.0 / ERROR_ORDER),
                    };
                    factor = factor.clamp(SHRINK_MIN, if rejected_last { 1.0 } else { GROWTH_MAX });
                    if (1.0..=KEEP_STEP_BELOW).contains(&factor) {
                        factor = 1.0;
                    }
                    h *= factor;
                    error_previous = Some(error.max(1e-4));
                    rejected_last = false;
                    if let Some(p) = progress.as_mut() {
                        p(t);
                    }
                }
                Attempt::Converged { error, .. } => {
                    // error test failure (a NaN error counts as a failure)
                    self.stats.rejected += 1;
                    let factor = if error.is_finite() {
                        (SAFETY * error.powf(-1.0 / ERROR_ORDER)).clamp(SHRINK_MIN, 1.0)
                    } else {
                        NEWTON_FAILURE_SHRINK
                    };
                    h *= factor;
                    rejected_last = true;
                }
                Attempt::NewtonFailed => {
                    self.stats.rejected += 1;
                    self.stats.newton_failures += 1;
                    if jacobian_current {
                        h *= NEWTON_FAILURE_SHRINK;
                    } else {
                        need_jacobian = true;
                    }
                    rejected_last = true;
                }
            }
        }
        Ok(Solution {
            times: times.to_vec(),
            states,
            stats: self.stats,
        })
    }

    /// One call of the system's derivative, counted.
    fn eval(&mut self, t: Real, y: &DVector<Real>) -> Result<DVector<Real>, OdeError> {
        let mut dydt = DVector::zeros(self.n);
        self.stats.derivative_evaluations += 1;
        self.system
            .derivative(t, y.as_slice(), dydt.as_mut_slice())
            .map_err(|message| OdeError::Derivative { t, message })?;
        Ok(dydt)
    }

    /// Weights wᵢ = atolᵢ + rtol·max(|aᵢ|, |bᵢ|).
    fn weights(&self, a: &DVector<Real>, b: &DVector<Real>) -> DVector<Real> {
        let mut w = DVector::zeros(self.n);
        error_weights_into(&self.atol, self.rtol, a, b, &mut w);
        w
    }

    /// The first step (Hairer, Nørsett & Wanner, Solving ODE I §II.4,
    /// "Starting step size", with the order 3 of the method).
    fn initial_step(
        &mut self,
        t: Real,
        y: &DVector<Real>,
        f: &DVector<Real>,
        span: Real,
    ) -> Result<Real, OdeError> {
        let w = self.weights(y, y);
        starting_step(t, y, f, &w, span, ERROR_ORDER, |t, y| self.eval(t, y))
    }

    /// Forward-difference Jacobian at (t, y) for the step h: n + 1
    /// evaluations. The base value f(t, y) is evaluated afresh: the step's
    /// derivative at y, taken from the stage equation, differs from it by
    /// the Newton error over hγ, which divided by a small increment would
    /// spoil the columns of small components.
    ///
    /// Increment of CVODE's difference-quotient Jacobian (Hindmarsh et al.,
    /// SUNDIALS CVODE documentation, "Jacobian approximation"; from LSODE):
    /// `δⱼ = max(√ε |yⱼ|, r₀ sⱼ)` with the error scale `sⱼ = atolⱼ + rtol |yⱼ|`
    /// and `r₀ = 1000 |h| ε n ‖f‖` (1 if that is 0): relative to the
    /// component's own size, never below what a step changes it by, and
    /// small for a tiny component (a fixed floor such as RADAU5's
    /// `√(ε·1e-5)` would swamp a concentration of 1e-13).
    fn finite_difference_jacobian(
        &mut self,
        t: Real,
        h: Real,
        y: &DVector<Real>,
    ) -> Result<(), OdeError> {
        self.stats.jacobians += 1;
        let f = self.eval(t, y)?;
        let f = &f;
        let scale = self.weights(y, y);
        let r0 = 1000.0 * h.abs() * Real::EPSILON * self.n as Real * rms(f, &scale);
        let r0 = if r0 > 0.0 && r0.is_finite() { r0 } else { 1.0 };
        let mut yp = y.clone();
        for j in 0..self.n {
            let delta = (Real::EPSILON.sqrt() * y[j].abs())
                .max(r0 * scale[j])
                .max(self.min_increment * scale[j]);
            yp[j] = y[j] + delta;
            let delta = yp[j] - y[j];
            let fp = self.eval(t, &yp)?;
            yp[j] = y[j];
            for i in 0..self.n {
                let d = (fp[i] - f[i]) / delta;
                if !d.is_finite() {
                    return Err(OdeError::NonFinite {
                        t,
                        what: format!("finite-difference Jacobian entry ({i}, {j})"),
                    });
                }
                self.jacobian[(i, j)] = d;
            }
        }
        Ok(())
    }

    /// LU of I − hγJ; false if it is singular.
    fn factorise(&mut self, h: Real) -> bool {
        self.stats.factorisations += 1;
        self.iteration.factorise(&self.jacobian, h * GAMMA)
    }

    /// One step attempt from (t, y) with f = f(t, y) and the LU for h.
    fn step(
        &mut self,
        t: Real,
        h: Real,
        y: &DVector<Real>,
        f: &DVector<Real>,
    ) -> Result<Attempt, OdeError> {
        let n = self.n;
        let hg = h * GAMMA;
        let w = self.weights(y, y);
        let mut stages: Vec<DVector<Real>> = Vec::with_capacity(STAGES);
        stages.push(f.clone());
        let mut theta_max: Real = 0.0;
        let mut y_stage = y.clone();
        // Newton's η of this step: unknown until an iteration measured θ
        let mut eta_step: Option<Real> = None;
        for i in 1..STAGES {
            let mut psi = y.clone();
            for j in 0..i {
                psi.axpy(h * A[i][j], &stages[j], 1.0);
            }
            // predictor: yₙ + h ∫₀^{cᵢ} p, p the polynomial through the
            // stage derivatives known so far
            y_stage.copy_from(y);
            for (j, w_pred) in predictor_weights(i).iter().enumerate().take(i) {
                y_stage.axpy(h * w_pred, &stages[j], 1.0);
            }
            let t_stage = t + C[i] * h;
            let mut eta = eta_step.unwrap_or(Real::INFINITY);
            let mut previous_norm = Real::INFINITY;
            let mut converged = false;
            for k in 0..NEWTON_MAX_ITERATIONS {
                let fy = self.eval(t_stage, &y_stage)?;
                self.stats.newton_iterations += 1;
                // residual ψ + hγ f(Y) − Y, solved in place into Δ
                let mut delta = &psi + fy * hg - &y_stage;
                let solved = self.iteration.solve(delta.as_mut_slice());
                if !solved {
                    return Ok(Attempt::NewtonFailed);
                }
                y_stage += &delta;
                let norm = rms(&delta, &w);
                if !norm.is_finite() || y_stage.iter().any(|v| !v.is_finite()) {
                    return Ok(Attempt::NewtonFailed);
                }
                if norm <= NEWTON_ROUNDOFF {
                    // at the level of rounding errors: converged whatever θ
                    // says; a measured rate still informs the later stages
                    if k > 0 && norm < previous_norm {
                        let theta = norm / previous_norm;
                        eta = theta / (1.0 - theta);
                    }
                    converged = true;
                    break;
                }
                if k > 0 {
                    let theta = norm / previous_norm;
                    if theta >= 1.0 {
                        return Ok(Attempt::NewtonFailed);
                    }
                    theta_max = theta_max.max(theta);
                    eta = theta / (1.0 - theta);
                    let remaining = (NEWTON_MAX_ITERATIONS - 1 - k) as i32;
                    if eta * norm > NEWTON_KAPPA
                        && theta.powi(remaining) / (1.0 - theta) * norm > NEWTON_KAPPA
                    {
                        return Ok(Attempt::NewtonFailed);
                    }
                }
                if eta * norm <= NEWTON_KAPPA || norm == 0.0 {
                    converged = true;
                    break;
                }
                previous_norm = norm;
            }
            if !converged {
                return Ok(Attempt::NewtonFailed);
            }
            eta_step = Some(eta);
            let mut fi = &y_stage - &psi;
            fi /= hg;
            stages.push(fi);
        }
        // stiffly accurate: y₁ is the last stage, f(t₁, y₁) its derivative
        let y_new = y_stage;
        let f_new = stages[STAGES - 1].clone();
        let mut error = DVector::zeros(n);
        for (j, stage) in stages.iter().enumerate() {
            error.axpy(h * (B[j] - B_HAT[j]), stage, 1.0);
        }
        let error = if y_new.iter().all(|v| v.is_finite()) {
            rms(&error, &self.weights(y, &y_new))
        } else {
            Real::NAN
        };
        Ok(Attempt::Converged {
            y_new,
            f_new,
            error,
            theta_max,
        })
    }
}

/// Weights of the stage predictor `Yᵢ⁰ = yₙ + h Σ_{j<i} pⱼ Fⱼ`: the integral
/// from 0 to cᵢ of the Lagrange polynomial through (cⱼ, Fⱼ), j < i (exact
/// for a derivative polynomial of degree i − 1 in t).
fn predictor_weights(i: usize) -> [Real; STAGES] {
    let mut weights = [0.0; STAGES];
    for j in 0..i {
        // coefficients of L_j(s) = Π_{m≠j} (s − c_m)/(c_j − c_m), low first
        let mut poly = [0.0; STAGES];
        poly[0] = 1.0;
        let mut degree = 0;
        for m in 0..i {
            if m == j {
                continue;
            }
            let scale = 1.0 / (C[j] - C[m]);
            let mut next = [0.0; STAGES];
            for d in 0..=degree {
                next[d + 1] += poly[d] * scale;
                next[d] -= poly[d] * C[m] * scale;
            }
            poly = next;
            degree += 1;
        }
        weights[j] = (0..=degree)
            .map(|d| poly[d] * C[i].powi(d as i32 + 1) / (d as Real + 1.0))
            .sum();
    }
    weights
}

/// The step of attempt number `attempts` (from 1) at t: h clipped to the
/// maximum step and, when it would reach within 1 % of it, to the last
/// output time (reached exactly); an error after `max_steps` attempts or
/// when h no longer advances t.
pub(crate) fn attempt_step(
    t: Real,
    h: Real,
    t_end: Real,
    attempts: usize,
    options: &OdeOptions,
) -> Result<Real, OdeError> {
    if attempts > options.max_steps {
        return Err(OdeError::MaxStepsExceeded {
            t,
            max_steps: options.max_steps,
        });
    }
    let mut h = h.min(options.max_step);
    if t + 1.01 * h >= t_end {
        h = t_end - t;
    }
    if h <= 16.0 * Real::EPSILON * t.abs() || h < Real::MIN_POSITIVE {
        return Err(OdeError::StepSizeUnderflow { t, h });
    }
    Ok(h)
}

/// The starting step of Hairer, Nørsett & Wanner, Solving ODE I §II.4
/// ("Starting step size") for a method whose error estimate has order
/// `error_order` (p̂ + 1), with one evaluation of f at an Euler step.
pub(crate) fn starting_step(
    t: Real,
    y: &DVector<Real>,
    f: &DVector<Real>,
    w: &DVector<Real>,
    span: Real,
    error_order: Real,
    mut eval: impl FnMut(Real, &DVector<Real>) -> Result<DVector<Real>, OdeError>,
) -> Result<Real, OdeError> {
    let d0 = rms(y, w);
    let d1 = rms(f, w);
    let h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    }
    .min(span);
    let y1 = y + f * h0;
    let f1 = eval(t + h0, &y1)?;
    let d2 = rms(&(f1 - f), w) / h0;
    if !d2.is_finite() {
        return Ok(h0 * 1e-3);
    }
    let d = d1.max(d2);
    let h1 = if d <= 1e-15 {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / d).powf(1.0 / (error_order + 1.0))
    };
    Ok((100.0 * h0).min(h1).min(span))
}

/// The PI step-size controller of the explicit and Rosenbrock-W
/// integrators (Gustafsson, Lundh & Söderlind, BIT 28, 1988; Hairer,
/// Nørsett & Wanner I §II.4): after an accepted step of error e (weighted
/// norm, tolerance 1) h grows by safety·e^−α·e_prev^β within [shrink,
/// growth] (growth 1 right after a rejection); after a rejected one it
/// shrinks by safety·e^(−1/k) within [shrink, 1] (k the error's order;
/// by `shrink` for a non-finite e).
pub(crate) struct PiController {
    alpha: Real,
    beta: Real,
    error_order: Real,
    safety: Real,
    growth_max: Real,
    shrink_min: Real,
    error_previous: Real,
    rejected_last: bool,
}

impl PiController {
    /// A controller with these constants, no step taken yet.
    pub fn new(
        alpha: Real,
        beta: Real,
        error_order: Real,
        safety: Real,
        growth_max: Real,
        shrink_min: Real,
    ) -> Self {
        Self {
            alpha,
            beta,
            error_order,
            safety,
            growth_max,
            shrink_min,
            error_previous: 1e-4,
            rejected_last: false,
        }
    }

    /// The factor of h after an accepted step of error `error`.
    pub fn accepted(&mut self, error: Real) -> Real {
        let factor =
            self.safety * error.max(1e-10).powf(-self.alpha) * self.error_previous.powf(self.beta);
        let growth = if self.rejected_last {
            1.0
        } else {
            self.growth_max
        };
        self.error_previous = error.max(1e-4);
        self.rejected_last = false;
        factor.clamp(self.shrink_min, growth)
    }

    /// The factor of h after a rejected step of error `error`.
    pub fn rejected(&mut self, error: Real) -> Real {
        self.rejected_last = true;
        if error.is_finite() {
            (self.safety * error.powf(-1.0 / self.error_order)).clamp(self.shrink_min, 1.0)
        } else {
            self.shrink_min
        }
    }
}

/// The error weights wᵢ = atolᵢ + rtol·max(|aᵢ|, |bᵢ|) of a step from a
/// to b, into `w`.
pub(crate) fn error_weights_into(
    atol: &[Real],
    rtol: Real,
    a: &DVector<Real>,
    b: &DVector<Real>,
    w: &mut DVector<Real>,
) {
    for (i, w) in w.iter_mut().enumerate() {
        *w = atol[i] + rtol * a[i].abs().max(b[i].abs());
    }
}

/// The step of the next attempt: the next of the `replay`ed steps (the
/// `taken`-th; an error when they end before `t_end`) or, adaptive,
/// [`attempt_step`]'s.
pub(crate) fn next_step(
    replay: Option<&[Real]>,
    taken: usize,
    t: Real,
    h: Real,
    t_end: Real,
    attempts: usize,
    options: &OdeOptions,
) -> Result<Real, OdeError> {
    match replay {
        Some(steps) => steps.get(taken).copied().ok_or_else(|| {
            OdeError::InvalidInput(format!(
                "the {} replayed steps end at t = {t} s, before {t_end} s",
                steps.len()
            ))
        }),
        None => attempt_step(t, h, t_end, attempts, options),
    }
}

/// Weighted root mean square √(Σ (vᵢ/wᵢ)²/n).
pub(crate) fn rms(v: &DVector<Real>, w: &DVector<Real>) -> Real {
    let n = v.len() as Real;
    (v.iter()
        .zip(w.iter())
        .map(|(a, b)| (a / b) * (a / b))
        .sum::<Real>()
        / n)
        .sqrt()
}

/// The end of a step of length h from t: the last output time `t_end`
/// exactly when the step was cut to reach it ([`attempt_step`]).
pub(crate) fn step_end(t: Real, h: Real, t_end: Real) -> Real {
    if h == t_end - t { t_end } else { t + h }
}

/// An accepted step from (t, y, f) to (t_new, y_new, f_new) of length h.
pub(crate) struct Step<'a> {
    pub t: Real,
    pub h: Real,
    pub t_new: Real,
    pub y: &'a DVector<Real>,
    pub f: &'a DVector<Real>,
    pub y_new: &'a DVector<Real>,
    pub f_new: &'a DVector<Real>,
}

impl<'a> Step<'a> {
    /// The step of length h from t (to the last output time `t_end`
    /// exactly when it reaches it) between (y, f) and (y_new, f_new).
    pub fn new(t: Real, h: Real, t_end: Real, states: [&'a DVector<Real>; 4]) -> Self {
        let [y, f, y_new, f_new] = states;
        Step {
            t,
            h,
            t_new: step_end(t, h, t_end),
            y,
            f,
            y_new,
            f_new,
        }
    }

    /// Append the states at the output times the step covers (from
    /// `times[*next]`) by the cubic Hermite interpolant, advancing `next`.
    pub fn output(&self, times: &[Real], next: &mut usize, states: &mut Vec<Vec<Real>>) {
        while *next < times.len() && times[*next] <= self.t_new {
            let s = (times[*next] - self.t) / self.h;
            states.push(hermite(s, self.h, self.y, self.f, self.y_new, self.f_new));
            *next += 1;
        }
    }
}

/// Cubic Hermite interpolant at s = (t − t₀)/h ∈ [0, 1] from (y₀, f₀) and (y₁, f₁).
fn hermite(
    s: Real,
    h: Real,
    y0: &DVector<Real>,
    f0: &DVector<Real>,
    y1: &DVector<Real>,
    f1: &DVector<Real>,
) -> Vec<Real> {
    let s2 = s * s;
    let s3 = s2 * s;
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = -2.0 * s3 + 3.0 * s2;
    let h11 = s3 - s2;
    (0..y0.len())
        .map(|i| h00 * y0[i] + h10 * h * f0[i] + h01 * y1[i] + h11 * h * f1[i])
        .collect()
}
