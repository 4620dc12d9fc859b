//! Parameter fits: passive tendon slack lengths from joint torques
//! ([`slack`], seed 002) on a bounded least-squares solver.
//!
//! The solver: minimise ½‖r(p)‖² over a box
//! lower ≤ p ≤ upper by Levenberg-Marquardt steps.
//!
//! Each step solves the damped normal equations
//! (JᵀJ + λD²) δ = −Jᵀr as the least-squares problem [J; √λ D] δ ≈ [−r; 0]
//! by a QR factorisation (faer), which never forms JᵀJ. The trial point is
//! projected onto the box and accepted when the actual decrease of the cost
//! is a fair share of the decrease the linear model predicts (gain ratio
//! ρ > 10⁻³); λ then shrinks by max(f, 1 − (2ρ − 1)³), otherwise it
//! grows by a doubling factor (Nielsen 1999, as in Madsen, Nielsen &
//! Tingleff 2004, "Methods for non-linear least squares problems", §3.2,
//! whose floor f is 1/3; the default 1/10 recovers faster after early
//! rejections, [`Options::shrink_floor`]). D
//! holds the column norms of J (Moré 1978), so the method is invariant to
//! the parameters' units; λ starts at 0.1 (relative to D²).
//!
//! A Jacobian that costs many residual evaluations (finite differences of
//! a simulation) can be updated instead of recomputed after an accepted
//! step, by Broyden's (1965) rank-one secant update
//! J ← J + (Δr − J δ) δᵀ/δᵀδ, for [`Options::broyden_updates`] steps
//! between two fresh ones, as levmar's finite-difference driver does
//! (Lourakis 2004). An updated Jacobian is replaced by a fresh one at the
//! current point before a step is rejected and before any convergence
//! test stops the fit, so the solution and its standard errors rest on a
//! fresh Jacobian.
//!
//! The result carries each parameter's standard error from the Jacobian at
//! the solution, σᵢ = √(s² [(JᵀJ)⁻¹]ᵢᵢ) with s² = ‖r‖²/(m − n).

use digitus_math::Real;
use faer::Mat;

pub mod slack;
pub mod torques;
use faer::prelude::SolveLstsq;

/// A least-squares problem: residuals and their Jacobian.
pub trait Problem {
    /// Number of parameters n.
    fn n_parameters(&self) -> usize;
    /// Number of residuals m.
    fn n_residuals(&self) -> usize;
    /// Residuals at `p` into `r` (length m) and, when asked, the Jacobian
    /// ∂r/∂p into `jacobian` (m × n). An error stops the fit.
    fn evaluate(
        &self,
        p: &[Real],
        r: &mut [Real],
        jacobian: Option<&mut Mat<Real>>,
    ) -> Result<(), String>;
    /// True when the Jacobian costs many residual evaluations (finite
    /// differences of a simulation): the solver then evaluates a trial
    /// point's residuals alone and the Jacobian only once the step is
    /// accepted, instead of both at once (which saves an evaluation per
    /// accepted step when the Jacobian comes cheap with the residuals).
    fn costly_jacobian(&self) -> bool {
        false
    }
}

/// Settings of a fit.
#[derive(Clone, Debug)]
pub struct Options {
    /// Largest number of fresh Jacobian evaluations.
    pub max_iterations: usize,
    /// Stop when the largest projected gradient component of ½‖r‖² is
    /// below this (in the residuals' units squared per parameter unit, after
    /// scaling by D: relative).
    pub gradient_tolerance: Real,
    /// Stop when a step changes every parameter by less than this times
    /// (|pᵢ| + this).
    pub step_tolerance: Real,
    /// Stop when an accepted step lowers the cost, or the linear model
    /// predicts it would lower it, by less than this fraction.
    pub cost_tolerance: Real,
    /// The smallest factor by which λ shrinks after an accepted step
    /// (default 1/10; Nielsen's own 1/3 keeps λ nearer the last accepted
    /// value, fewer rejections in a long curved valley).
    pub shrink_floor: Real,
    /// Accepted steps whose Jacobian is Broyden's rank-one update of the
    /// last instead of a fresh one, between two fresh ones (default 0:
    /// always fresh); see the module documentation.
    pub broyden_updates: usize,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            gradient_tolerance: 1e-12,
            step_tolerance: 1e-12,
            cost_tolerance: 1e-12,
            shrink_floor: 0.1,
            broyden_updates: 0,
        }
    }
}

/// Why the fit stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// The projected gradient vanished.
    Gradient,
    /// Steps became negligible.
    Step,
    /// The cost stopped decreasing.
    Cost,
    /// `max_iterations` reached.
    Iterations,
}

impl Stop {
    /// True for the three convergence tests.
    pub fn converged(self) -> bool {
        self != Stop::Iterations
    }
}

/// The result of a fit.
#[derive(Clone, Debug)]
pub struct Fit {
    /// The parameters found.
    pub parameters: Vec<Real>,
    /// Their standard errors from the Jacobian (NaN-free: infinite when a
    /// parameter is not determined by the data).
    pub standard_errors: Vec<Real>,
    /// ‖r‖² at the start.
    pub initial_sum_of_squares: Real,
    /// ‖r‖² at the solution.
    pub sum_of_squares: Real,
    /// Iterations: the start and each accepted step.
    pub iterations: usize,
    /// Fresh Jacobian evaluations (the iterations when
    /// [`Options::broyden_updates`] is 0).
    pub jacobians: usize,
    /// Residual evaluations.
    pub evaluations: usize,
    /// Why it stopped.
    pub stop: Stop,
    /// Parameters that ended on a bound.
    pub at_bound: Vec<bool>,
    /// The Jacobian ∂r/∂p at the solution (a fresh one, never an update).
    pub jacobian: Mat<Real>,
}

/// Errors of a fit.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FitError {
    /// Inconsistent dimensions, bounds or start.
    #[error("{0}")]
    Setup(String),
    /// The problem reported an error.
    #[error("evaluating the residuals failed: {0}")]
    Evaluation(String),
    /// A residual or Jacobian entry is not finite.
    #[error("the residuals or their Jacobian are not finite at p = {0:?}")]
    NonFinite(Vec<Real>),
}

fn sum_sq(r: &[Real]) -> Real {
    r.iter().map(|x| x * x).sum()
}

/// Minimise ½‖r(p)‖² from `start` within [lower, upper] (infinite bounds
/// allowed).
pub fn levenberg_marquardt(
    problem: &dyn Problem,
    start: &[Real],
    lower: &[Real],
    upper: &[Real],
    options: &Options,
) -> Result<Fit, FitError> {
    let (n, m) = (problem.n_parameters(), problem.n_residuals());
    if start.len() != n || lower.len() != n || upper.len() != n {
        return Err(FitError::Setup(format!(
            "{n} parameters, but start/lower/upper have {}/{}/{} values",
            start.len(),
            lower.len(),
            upper.len()
        )));
    }
    if m == 0 || n == 0 {
        return Err(FitError::Setup(format!(
            "a fit needs parameters and residuals, got {n} and {m}"
        )));
    }
    for i in 0..n {
        if lower[i].is_nan() || upper[i].is_nan() || lower[i] > upper[i] || !start[i].is_finite() {
            return Err(FitError::Setup(format!(
                "parameter {i}: need a finite start within lower <= upper, got {} in [{}, {}]",
                start[i], lower[i], upper[i]
            )));
        }
    }
    let clamp = |p: &mut [Real]| {
        for i in 0..n {
            p[i] = p[i].clamp(lower[i], upper[i]);
        }
    };
    let mut p = start.to_vec();
    clamp(&mut p);
    let mut r = vec![0.0; m];
    let mut j = Mat::<Real>::zeros(m, n);
    let evaluate =
        |p: &[Real], r: &mut [Real], j: Option<&mut Mat<Real>>| -> Result<(), FitError> {
            problem.evaluate(p, r, j).map_err(FitError::Evaluation)?;
            if r.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(FitError::NonFinite(p.to_vec()))
            }
        };
    evaluate(&p, &mut r, Some(&mut j))?;
    let initial = sum_sq(&r);
    let mut cost = initial;
    let mut evaluations = 1;
    let mut lambda: Real = -1.0; // set from the first Jacobian
    let mut nu = 2.0;
    let mut trial = vec![0.0; n];
    let mut r_trial = vec![0.0; m];
    let mut j_trial = Mat::<Real>::zeros(m, n);
    let mut stop = Stop::Iterations;
    let mut iterations = 1;
    // J δ row by row (a buffer kept across steps)
    let mut j_step = vec![0.0; m];
    let mut d: Vec<Real> = vec![0.0; n];
    // updates since the last fresh Jacobian; a fresh one at p when the
    // current is an update (true: evaluated)
    let updated = std::cell::Cell::new(0);
    let jacobians = std::cell::Cell::new(1);
    let refresh = |p: &[Real], r: &mut [Real], j: &mut Mat<Real>| -> Result<bool, FitError> {
        if updated.get() == 0 {
            return Ok(false);
        }
        evaluate(p, r, Some(j))?;
        updated.set(0);
        jacobians.set(jacobians.get() + 1);
        Ok(true)
    };
    'outer: while jacobians.get() <= options.max_iterations {
        if !(0..n).all(|k| j.col_as_slice(k).iter().all(|x| x.is_finite())) {
            return Err(FitError::NonFinite(p.clone()));
        }
        // scaling D: the column norms, kept from shrinking (Moré 1978,
        // MINPACK's lmder), a column zero from the start at the largest
        // norm; and the gradient Jᵀr
        let mut grad = vec![0.0; n];
        for k in 0..n {
            let (mut s, mut g) = (0.0, 0.0);
            for (x, ri) in j.col_as_slice(k).iter().zip(&r) {
                s += x * x;
                g += x * ri;
            }
            grad[k] = g;
            d[k] = d[k].max(s.sqrt());
        }
        let largest = d.iter().copied().fold(0.0, Real::max);
        for x in &mut d {
            if *x == 0.0 {
                *x = if largest > 0.0 { largest } else { 1.0 };
            }
        }
        // active set: a parameter on a bound whose descent direction
        // points out of the box is held there for this step
        let free: Vec<usize> = (0..n)
            .filter(|&k| {
                !((p[k] <= lower[k] && grad[k] > 0.0) || (p[k] >= upper[k] && grad[k] < 0.0))
            })
            .collect();
        let pg = free
            .iter()
            .map(|&k| grad[k].abs() / d[k])
            .fold(0.0, Real::max);
        if pg <= options.gradient_tolerance * cost.sqrt().max(Real::MIN_POSITIVE) {
            if refresh(&p, &mut r, &mut j)? {
                continue 'outer;
            }
            stop = Stop::Gradient;
            break;
        }
        if lambda < 0.0 {
            lambda = 0.1;
        }
        // inner loop: try steps until one is accepted
        loop {
            let nf = free.len();
            let mut a = Mat::<Real>::zeros(m + nf, nf);
            let mut rhs = Mat::<Real>::zeros(m + nf, 1);
            for (c, &k) in free.iter().enumerate() {
                a.col_as_slice_mut(c)[..m].copy_from_slice(j.col_as_slice(k));
            }
            for (x, ri) in rhs.col_as_slice_mut(0).iter_mut().zip(&r) {
                *x = -ri;
            }
            for (c, &k) in free.iter().enumerate() {
                a[(m + c, c)] = lambda.sqrt() * d[k];
            }
            let delta = a.qr().solve_lstsq(&rhs);
            trial.copy_from_slice(&p);
            for (c, &k) in free.iter().enumerate() {
                trial[k] = p[k] + delta[(c, 0)];
            }
            clamp(&mut trial);
            let step: Vec<Real> = (0..n).map(|k| trial[k] - p[k]).collect();
            // predicted decrease of ‖r‖²: −2 gᵀδ − ‖Jδ‖²
            // (column by column, each row's sum in the order of k)
            for (v, x) in j_step.iter_mut().zip(j.col_as_slice(0)) {
                *v = x * step[0];
            }
            for k in 1..n {
                for (v, x) in j_step.iter_mut().zip(j.col_as_slice(k)) {
                    *v += x * step[k];
                }
            }
            let jd2 = j_step.iter().fold(0.0, |s, v| s + v * v);
            let predicted = -2.0 * (0..n).map(|k| grad[k] * step[k]).sum::<Real>() - jd2;
            let small_step = (0..n).all(|k| {
                step[k].abs() <= options.step_tolerance * (p[k].abs() + options.step_tolerance)
            });
            // the linear model promises no worthwhile decrease: converged
            if predicted.abs() <= options.cost_tolerance * cost {
                if refresh(&p, &mut r, &mut j)? {
                    continue 'outer;
                }
                stop = Stop::Cost;
                break 'outer;
            }
            evaluations += 1;
            // the trial's Jacobian comes with its residuals (an accepted
            // trial then needs no second evaluation) unless it is costly
            let costly = problem.costly_jacobian();
            let trial_jacobian = if costly { None } else { Some(&mut j_trial) };
            let trial_cost = match evaluate(&trial, &mut r_trial, trial_jacobian) {
                Ok(()) => sum_sq(&r_trial),
                // a failed evaluation counts as a bad step: shrink it
                Err(FitError::Evaluation(_)) | Err(FitError::NonFinite(_)) => Real::INFINITY,
                Err(e) => return Err(e),
            };
            let rho = if predicted > 0.0 {
                (cost - trial_cost) / predicted
            } else {
                -1.0
            };
            if rho > 1e-3 {
                if updated.get() < options.broyden_updates {
                    // J += (Δr − J δ) δᵀ / δᵀδ (Broyden 1965): the secant
                    // condition J δ = Δr along the step taken
                    let dd: Real = step.iter().map(|x| x * x).sum();
                    for k in 0..n {
                        let w = step[k] / dd;
                        if w == 0.0 {
                            continue;
                        }
                        for (i, x) in j.col_as_slice_mut(k).iter_mut().enumerate() {
                            *x += (r_trial[i] - r[i] - j_step[i]) * w;
                        }
                    }
                    updated.set(updated.get() + 1);
                } else {
                    if costly {
                        evaluate(&trial, &mut r_trial, Some(&mut j_trial))?;
                    }
                    std::mem::swap(&mut j, &mut j_trial);
                    updated.set(0);
                    jacobians.set(jacobians.get() + 1);
                }
                let decrease = cost - trial_cost;
                p.copy_from_slice(&trial);
                iterations += 1;
                r.copy_from_slice(&r_trial);
                let old = cost;
                cost = trial_cost;
                lambda *= options.shrink_floor.max(1.0 - (2.0 * rho - 1.0).powi(3));
                nu = 2.0;
                if small_step || decrease <= options.cost_tolerance * old {
                    if refresh(&p, &mut r, &mut j)? {
                        continue 'outer;
                    }
                    stop = if small_step { Stop::Step } else { Stop::Cost };
                    break 'outer;
                }
                break;
            }
            // a rejected step on an updated Jacobian: first a fresh one
            if refresh(&p, &mut r, &mut j)? {
                continue 'outer;
            }
            if small_step {
                stop = Stop::Step;
                break 'outer;
            }
            lambda *= nu;
            nu *= 2.0;
            if !lambda.is_finite() || lambda > 1e300 {
                stop = Stop::Step;
                break 'outer;
            }
        }
    }
    // out of iterations on an updated Jacobian: a fresh one for the
    // standard errors
    if stop == Stop::Iterations {
        refresh(&p, &mut r, &mut j)?;
    }
    let standard_errors = standard_errors(&j, cost, m, n);
    Ok(Fit {
        at_bound: (0..n)
            .map(|k| p[k] <= lower[k] || p[k] >= upper[k])
            .collect(),
        parameters: p,
        standard_errors,
        initial_sum_of_squares: initial,
        sum_of_squares: cost,
        iterations,
        jacobians: jacobians.get(),
        evaluations,
        stop,
        jacobian: j,
    })
}

/// σᵢ = √(s² [(JᵀJ)⁻¹]ᵢᵢ), s² = ‖r‖²/(m − n), through JᵀJ = RᵀR; infinite
/// for a parameter the data do not determine.
pub fn standard_errors(j: &Mat<Real>, sum_of_squares: Real, m: usize, n: usize) -> Vec<Real> {
    let s2 = if m > n {
        sum_of_squares / (m - n) as Real
    } else {
        Real::INFINITY
    };
    let qr = j.qr();
    let r = qr.R();
    // (JᵀJ)⁻¹ = R⁻¹R⁻ᵀ: the diagonal is the squared norm of row i of R⁻¹
    let mut rinv = Mat::<Real>::zeros(n, n);
    let scale = (0..n).map(|k| r[(k, k)].abs()).fold(0.0, Real::max);
    for col in 0..n {
        // back substitution for column `col` of R⁻¹
        for i in (0..=col).rev() {
            let mut s = if i == col { 1.0 } else { 0.0 };
            for k in i + 1..=col {
                s -= r[(i, k)] * rinv[(k, col)];
            }
            let rii = r[(i, i)];
            rinv[(i, col)] = if rii.abs() > 1e-14 * scale {
                s / rii
            } else {
                Real::INFINITY
            };
        }
    }
    (0..n)
        .map(|i| {
            let v: Real = (i..n).map(|k| rinv[(i, k)] * rinv[(i, k)]).sum();
            let sigma = (s2 * v).sqrt();
            if sigma.is_nan() {
                Real::INFINITY
            } else {
                sigma
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exponential decay y = a e^(−b t) + c on exact data: the fit returns
    /// the generating parameters.
    struct Decay {
        t: Vec<Real>,
        y: Vec<Real>,
    }

    impl Problem for Decay {
        fn n_parameters(&self) -> usize {
            3
        }
        fn n_residuals(&self) -> usize {
            self.t.len()
        }
        fn evaluate(
            &self,
            p: &[Real],
            r: &mut [Real],
            j: Option<&mut Mat<Real>>,
        ) -> Result<(), String> {
            for (i, t) in self.t.iter().enumerate() {
                r[i] = p[0] * (-p[1] * t).exp() + p[2] - self.y[i];
            }
            if let Some(j) = j {
                for (i, t) in self.t.iter().enumerate() {
                    let e = (-p[1] * t).exp();
                    j[(i, 0)] = e;
                    j[(i, 1)] = -p[0] * t * e;
                    j[(i, 2)] = 1.0;
                }
            }
            Ok(())
        }
    }

    fn decay() -> Decay {
        let t: Vec<Real> = (0..40).map(|i| i as Real * 0.1).collect();
        let y = t.iter().map(|t| 2.5 * (-1.3 * t).exp() + 0.4).collect();
        Decay { t, y }
    }

    #[test]
    fn exact_data_recover_the_parameters() {
        let inf = Real::INFINITY;
        let fit = levenberg_marquardt(
            &decay(),
            &[1.0, 0.2, 0.0],
            &[-inf; 3],
            &[inf; 3],
            &Options::default(),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert!(fit.stop.converged(), "{:?}", fit.stop);
        for (p, e) in fit.parameters.iter().zip([2.5, 1.3, 0.4]) {
            assert!((p - e).abs() < 1e-9, "{:?}", fit.parameters);
        }
        assert!(fit.sum_of_squares < 1e-20);
    }

    /// The decay of [`decay`] with its Jacobian by forward differences, as
    /// a simulation's: costly, each column a residual evaluation.
    struct CostlyDecay {
        decay: Decay,
        residuals: std::cell::Cell<usize>,
    }

    impl Problem for CostlyDecay {
        fn n_parameters(&self) -> usize {
            3
        }
        fn n_residuals(&self) -> usize {
            self.decay.t.len()
        }
        fn costly_jacobian(&self) -> bool {
            true
        }
        fn evaluate(
            &self,
            p: &[Real],
            r: &mut [Real],
            j: Option<&mut Mat<Real>>,
        ) -> Result<(), String> {
            self.residuals.set(self.residuals.get() + 1);
            self.decay.evaluate(p, r, None)?;
            if let Some(j) = j {
                let h = 1e-7;
                let mut plus = vec![0.0; r.len()];
                for c in 0..3 {
                    let mut q = p.to_vec();
                    q[c] += h;
                    self.residuals.set(self.residuals.get() + 1);
                    self.decay.evaluate(&q, &mut plus, None)?;
                    for i in 0..r.len() {
                        j[(i, c)] = (plus[i] - r[i]) / h;
                    }
                }
            }
            Ok(())
        }
    }

    /// Broyden's updates reach the generating parameters as the fresh
    /// Jacobians do, on fewer residual evaluations; on noisy data both
    /// reach the same minimum and, the updated fit ending on a fresh
    /// Jacobian, the same standard errors (to the finite differences' own
    /// variation between the two nearby solutions).
    #[test]
    fn broyden_updates_find_the_minimum_on_fewer_evaluations() {
        let inf = Real::INFINITY;
        let run = |decay: Decay, updates: usize| {
            let problem = CostlyDecay {
                decay,
                residuals: std::cell::Cell::new(0),
            };
            let options = Options {
                broyden_updates: updates,
                ..Options::default()
            };
            let fit =
                levenberg_marquardt(&problem, &[1.0, 0.2, 0.0], &[-inf; 3], &[inf; 3], &options)
                    .unwrap_or_else(|e| panic!("{e}"));
            (fit, problem.residuals.get())
        };
        let (fresh, fresh_cost) = run(decay(), 0);
        let (updated, updated_cost) = run(decay(), 5);
        for fit in [&fresh, &updated] {
            assert!(fit.stop.converged(), "{:?}", fit.stop);
            for (p, e) in fit.parameters.iter().zip([2.5, 1.3, 0.4]) {
                assert!((p - e).abs() < 1e-7, "{:?}", fit.parameters);
            }
        }
        assert_eq!(fresh.jacobians, fresh.iterations);
        assert!(updated.jacobians < updated.iterations, "{updated:?}");
        assert!(
            updated_cost < fresh_cost,
            "{updated_cost} vs {fresh_cost} evaluations"
        );
        // ±0.02 alternating on the data: a minimum off the generating
        // parameters, standard errors of order 1e-2
        let noisy = || {
            let mut d = decay();
            for (i, y) in d.y.iter_mut().enumerate() {
                *y += if i % 2 == 0 { 0.02 } else { -0.02 };
            }
            d
        };
        let (fresh, _) = run(noisy(), 0);
        let (updated, _) = run(noisy(), 5);
        assert!(updated.jacobians < updated.iterations, "{updated:?}");
        for (a, b) in updated.parameters.iter().zip(&fresh.parameters) {
            assert!((a - b).abs() < 1e-7, "{a} vs {b}");
        }
        for (a, b) in updated.standard_errors.iter().zip(&fresh.standard_errors) {
            assert!(*b > 1e-4, "{b}");
            // 1.4e-8 measured (1e-9 before D was kept from shrinking; an
            // updated Jacobian at the end gave 2-4e-7 with that earlier D)
            assert!((a - b).abs() <= 5e-8 * b, "{a} vs {b}");
        }
    }

    /// The decay plus a parameter b that acts only below 0.5, as a torque
    /// bound that binds only when low: r += 3 t max(0, 0.5 − b).
    struct Switched(Decay);

    impl Problem for Switched {
        fn n_parameters(&self) -> usize {
            4
        }
        fn n_residuals(&self) -> usize {
            self.0.t.len()
        }
        fn evaluate(
            &self,
            p: &[Real],
            r: &mut [Real],
            j: Option<&mut Mat<Real>>,
        ) -> Result<(), String> {
            let mut j3 = Mat::<Real>::zeros(r.len(), 3);
            let want = j.is_some();
            self.0.evaluate(&p[..3], r, want.then_some(&mut j3))?;
            let active = p[3] < 0.5;
            for (ri, t) in r.iter_mut().zip(&self.0.t) {
                *ri += 3.0 * t * (0.5 - p[3]).max(0.0);
            }
            if let Some(j) = j {
                for (i, t) in self.0.t.iter().enumerate() {
                    for c in 0..3 {
                        j[(i, c)] = j3[(i, c)];
                    }
                    j[(i, 3)] = if active { -3.0 * t } else { 0.0 };
                }
            }
            Ok(())
        }
    }

    /// A parameter whose column is zero at the start (b above its switch)
    /// is not moved by the steps: the scaling D holds it (a zero column
    /// takes the largest norm) instead of letting the damping vanish on
    /// it. With D at the zero norm itself (the earlier code) the steps
    /// threw b to a bound and the fit crawled: after 100 Jacobians and 295
    /// evaluations the decay's parameters were still 5e-4 off.
    #[test]
    fn a_parameter_without_slope_is_left_where_it_is() {
        let inf = Real::INFINITY;
        let fit = levenberg_marquardt(
            &Switched(decay()),
            &[1.0, 0.2, 0.0, 1.0],
            &[-inf, -inf, -inf, 0.0],
            &[inf, inf, inf, 1.1],
            &Options::default(),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert!(fit.stop.converged(), "{:?}", fit.stop);
        for (p, e) in fit.parameters.iter().zip([2.5, 1.3, 0.4, 1.0]) {
            assert!((p - e).abs() < 1e-9, "{:?}", fit.parameters);
        }
        assert!(fit.standard_errors[3].is_infinite(), "{fit:?}");
        assert!(fit.evaluations < 40, "{} evaluations", fit.evaluations);
    }

    /// A bound that excludes the unconstrained optimum: the fit stops on
    /// it with zero projected gradient there.
    #[test]
    fn bounds_are_respected() {
        let inf = Real::INFINITY;
        let fit = levenberg_marquardt(
            &decay(),
            &[1.0, 0.2, 0.0],
            &[-inf, -inf, -inf],
            &[inf, inf, 0.3],
            &Options::default(),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(fit.parameters[2], 0.3);
        assert!(fit.at_bound[2] && !fit.at_bound[0]);
        assert!(fit.stop.converged());
    }

    /// Linear regression y = a + b x with known noise: the standard errors
    /// match the textbook formula σ_b = s/√Σ(x − x̄)².
    #[test]
    fn standard_errors_match_linear_regression() {
        struct Line {
            x: Vec<Real>,
            y: Vec<Real>,
        }
        impl Problem for Line {
            fn n_parameters(&self) -> usize {
                2
            }
            fn n_residuals(&self) -> usize {
                self.x.len()
            }
            fn evaluate(
                &self,
                p: &[Real],
                r: &mut [Real],
                j: Option<&mut Mat<Real>>,
            ) -> Result<(), String> {
                for i in 0..self.x.len() {
                    r[i] = p[0] + p[1] * self.x[i] - self.y[i];
                }
                if let Some(j) = j {
                    for i in 0..self.x.len() {
                        j[(i, 0)] = 1.0;
                        j[(i, 1)] = self.x[i];
                    }
                }
                Ok(())
            }
        }
        let x: Vec<Real> = (0..20).map(Real::from).collect();
        let y: Vec<Real> = x
            .iter()
            .enumerate()
            .map(|(i, x)| 1.0 + 0.5 * x + if i % 2 == 0 { 0.1 } else { -0.1 })
            .collect();
        let inf = Real::INFINITY;
        let fit = levenberg_marquardt(
            &Line { x: x.clone(), y },
            &[0.0, 0.0],
            &[-inf; 2],
            &[inf; 2],
            &Options::default(),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let s2 = fit.sum_of_squares / 18.0;
        let mean = x.iter().sum::<Real>() / 20.0;
        let sxx: Real = x.iter().map(|x| (x - mean).powi(2)).sum();
        let sigma_b = (s2 / sxx).sqrt();
        assert!(
            (fit.standard_errors[1] - sigma_b).abs() < 1e-12 * sigma_b,
            "{} vs {sigma_b}",
            fit.standard_errors[1]
        );
    }

    #[test]
    fn bad_setup_is_an_error() {
        let e = levenberg_marquardt(
            &decay(),
            &[1.0, 0.2],
            &[0.0; 2],
            &[1.0; 2],
            &Options::default(),
        );
        assert!(matches!(e, Err(FitError::Setup(_))));
    }
}
