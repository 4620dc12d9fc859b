//! The Rosenbrock-W integrator ROS34PW2 against closed forms: its order
//! with the exact, a wrong and a zero Jacobian (the W-method property), on
//! a linear and a nonlinear system; its steps on a stiff system against
//! Dormand-Prince's; its error against the tolerance; replay and errors.

mod common;

use common::slope;
use digitus_math::Real;
use digitus_sim::rosenbrock::coefficients::{ALPHA, B, B_HAT, COUPLING, GAMMA, STAGES};
use digitus_sim::{
    ApproximateJacobian, OdeError, OdeOptions, OdeSystem, integrate_explicit,
    integrate_rosenbrock_w,
};
use nalgebra::DMatrix;

/// Which J̃ a test system hands the integrator.
#[derive(Clone, Copy, Debug)]
enum Approximation {
    Exact,
    /// The exact Jacobian scaled by 0.5 plus an off-diagonal it lacks.
    Wrong,
    Zero,
}

/// y'' + 2ζω y' + ω² y = 0, y(0) = 1, y'(0) = 0 (under-damped).
struct Damped {
    omega: Real,
    zeta: Real,
    jacobian: Approximation,
}

impl Damped {
    fn exact(&self, t: Real) -> Real {
        let (w, z) = (self.omega, self.zeta);
        let wd = w * (1.0 - z * z).sqrt();
        (-z * w * t).exp() * ((wd * t).cos() + z * w / wd * (wd * t).sin())
    }
}

impl OdeSystem for Damped {
    fn dimension(&self) -> usize {
        2
    }
    fn derivative(&self, _t: Real, y: &[Real], dydt: &mut [Real]) -> Result<(), String> {
        dydt[0] = y[1];
        dydt[1] = -self.omega * self.omega * y[0] - 2.0 * self.zeta * self.omega * y[1];
        Ok(())
    }
}

impl ApproximateJacobian for Damped {
    fn approximate_jacobian(
        &self,
        _t: Real,
        _y: &[Real],
        j: &mut DMatrix<Real>,
    ) -> Result<(), String> {
        let (w, z) = (self.omega, self.zeta);
        match self.jacobian {
            Approximation::Exact => {
                j[(0, 1)] = 1.0;
                j[(1, 0)] = -w * w;
                j[(1, 1)] = -2.0 * z * w;
            }
            Approximation::Wrong => {
                j[(0, 0)] = 3.0;
                j[(0, 1)] = 0.5;
                j[(1, 0)] = -0.5 * w * w;
                j[(1, 1)] = -z * w;
            }
            Approximation::Zero => {}
        }
        Ok(())
    }
}

/// y' = −y² + g(t), g = yₑ' + yₑ² for yₑ = 1 + ½ sin t, y(0) = 1: y = yₑ
/// (nonlinear and non-autonomous).
struct Riccati {
    jacobian: Approximation,
}

impl Riccati {
    fn exact(t: Real) -> Real {
        1.0 + 0.5 * t.sin()
    }
}

impl OdeSystem for Riccati {
    fn dimension(&self) -> usize {
        1
    }
    fn derivative(&self, t: Real, y: &[Real], dydt: &mut [Real]) -> Result<(), String> {
        let e = Self::exact(t);
        dydt[0] = -y[0] * y[0] + 0.5 * t.cos() + e * e;
        Ok(())
    }
}

impl ApproximateJacobian for Riccati {
    fn approximate_jacobian(
        &self,
        _t: Real,
        y: &[Real],
        j: &mut DMatrix<Real>,
    ) -> Result<(), String> {
        j[(0, 0)] = match self.jacobian {
            Approximation::Exact => -2.0 * y[0],
            Approximation::Wrong => -7.0,
            Approximation::Zero => 0.0,
        };
        Ok(())
    }
}

/// The global error at t_end on `n` equal steps (replayed: no error test;
/// the last one to t_end from the sum of the others, as the integrator
/// accumulates t).
fn fixed_step_error(
    system: &dyn ApproximateJacobian,
    y0: &[Real],
    t_end: Real,
    n: usize,
    exact: Real,
) -> Real {
    let h = t_end / n as Real;
    let mut steps = vec![h; n - 1];
    let reached = steps.iter().fold(0.0, |t, h| t + h);
    steps.push(t_end - reached);
    let (s, _) = integrate_rosenbrock_w(
        system,
        y0,
        &[0.0, t_end],
        &OdeOptions::default(),
        Some(&steps),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    (s.states[1][0] - exact).abs()
}

#[test]
fn the_order_is_three_whatever_the_jacobian() {
    for jacobian in [
        Approximation::Exact,
        Approximation::Wrong,
        Approximation::Zero,
    ] {
        let damped = Damped {
            omega: 10.0,
            zeta: 0.3,
            jacobian,
        };
        let riccati = Riccati { jacobian };
        let cases: [(&dyn ApproximateJacobian, Vec<Real>, Real, Real); 2] = [
            (&damped, vec![1.0, 0.0], 1.0, damped.exact(1.0)),
            (&riccati, vec![1.0], 3.0, Riccati::exact(3.0)),
        ];
        for (k, (system, y0, t_end, exact)) in cases.iter().enumerate() {
            let (mut hs, mut errors) = (Vec::new(), Vec::new());
            for n in [200usize, 283, 400, 566, 800] {
                hs.push((t_end / n as Real).ln());
                errors.push(fixed_step_error(*system, y0, *t_end, n, *exact).ln());
            }
            let p = slope(&hs, &errors);
            assert!(
                (2.8..3.3).contains(&p),
                "system {k}, {jacobian:?} Jacobian: order {p}"
            );
        }
    }
}

/// The coefficients' consistency: Σb = Σb̂ = 1, the W-method's order-2
/// conditions Σ bᵢαᵢ = ½ and Σ bᵢGᵢ = 0 (Gᵢ = γ + Σⱼ γᵢⱼ; Hairer & Wanner
/// II §IV.7), the embedded ones likewise, and stiff accuracy bᵢ = α₄ᵢ + γ₄ᵢ
/// (b₄ = γ).
#[test]
fn the_table_is_consistent_and_stiffly_accurate() {
    let alpha: Vec<Real> = ALPHA.iter().map(|r| r.iter().sum()).collect();
    let g: Vec<Real> = COUPLING
        .iter()
        .map(|r| GAMMA + r.iter().sum::<Real>())
        .collect();
    let dot = |a: &[Real], b: &[Real]| a.iter().zip(b).map(|(x, y)| x * y).sum::<Real>();
    for (name, w) in [("b", &B), ("b̂", &B_HAT)] {
        assert!((w.iter().sum::<Real>() - 1.0).abs() < 1e-14, "{name}");
        assert!((dot(w, &alpha) - 0.5).abs() < 1e-14, "{name}: Σ b α");
        assert!(dot(w, &g).abs() < 1e-14, "{name}: Σ b G");
    }
    for i in 0..STAGES {
        let last = ALPHA[STAGES - 1][i] + COUPLING[STAGES - 1][i];
        let expected = if i == STAGES - 1 { B[i] - GAMMA } else { B[i] };
        assert!((last - expected).abs() < 1e-14, "stiff accuracy, stage {i}");
    }
    // γ is the L-stable root of 6γ³ − 18γ² + 9γ − 1
    let p = 6.0 * GAMMA.powi(3) - 18.0 * GAMMA.powi(2) + 9.0 * GAMMA - 1.0;
    assert!(p.abs() < 1e-14, "{p}");
}

/// y' = −λ (y − cos t) − sin t, y(0) = 1: y = cos t for any λ; at
/// λ = 10⁵ Dormand-Prince's steps stay at its stability limit ≈ 3.3/λ,
/// the W-method's follow the accuracy of cos t.
struct Stiff {
    lambda: Real,
}

impl OdeSystem for Stiff {
    fn dimension(&self) -> usize {
        1
    }
    fn derivative(&self, t: Real, y: &[Real], dydt: &mut [Real]) -> Result<(), String> {
        dydt[0] = -self.lambda * (y[0] - t.cos()) - t.sin();
        Ok(())
    }
}

impl ApproximateJacobian for Stiff {
    fn approximate_jacobian(
        &self,
        _t: Real,
        _y: &[Real],
        j: &mut DMatrix<Real>,
    ) -> Result<(), String> {
        j[(0, 0)] = -self.lambda;
        Ok(())
    }
}

#[test]
fn a_stiff_system_takes_the_steps_its_accuracy_needs() {
    let system = Stiff { lambda: 1e5 };
    let times: Vec<Real> = (0..=20).map(|k| 0.1 * k as Real).collect();
    let options = OdeOptions::with_tolerances(1e-6, 1e-8);
    let (w, steps) = integrate_rosenbrock_w(&system, &[1.0], &times, &options, None)
        .unwrap_or_else(|e| panic!("{e}"));
    let error = times
        .iter()
        .zip(&w.states)
        .map(|(t, y)| (y[0] - t.cos()).abs())
        .fold(0.0, Real::max);
    assert!(error < 1e-5, "error {error}");
    assert_eq!(steps.len(), w.stats.steps);
    let explicit =
        integrate_explicit(&system, &[1.0], &times, &options).unwrap_or_else(|e| panic!("{e}"));
    // 2 s at h ≤ 3.3e-5: at least 6e4 explicit steps
    assert!(explicit.stats.steps > 50_000, "{:?}", explicit.stats);
    assert!(w.stats.steps < 400, "{:?}", w.stats);
    assert_eq!(
        w.stats.derivative_evaluations,
        1 + 4 * w.stats.steps + 3 * w.stats.rejected + 1
    );
}

#[test]
fn the_error_follows_the_tolerance() {
    let system = Damped {
        omega: 10.0,
        zeta: 0.1,
        jacobian: Approximation::Exact,
    };
    let times: Vec<Real> = (0..=200).map(|k| k as Real * 0.01).collect();
    let (mut tols, mut errors) = (Vec::new(), Vec::new());
    for k in 0..6 {
        let rtol = 1e-4 * 0.25f64.powi(k);
        let options = OdeOptions::with_tolerances(rtol, rtol);
        let (s, _) = integrate_rosenbrock_w(&system, &[1.0, 0.0], &times, &options, None)
            .unwrap_or_else(|e| panic!("{e}"));
        let e = times
            .iter()
            .zip(&s.states)
            .map(|(t, y)| (y[0] - system.exact(*t)).abs())
            .fold(0.0, Real::max);
        assert!(e < 100.0 * rtol, "rtol {rtol}: error {e}");
        tols.push(rtol.ln());
        errors.push(e.ln());
    }
    let p = slope(&tols, &errors);
    assert!((0.6..1.3).contains(&p), "error ∝ tol^{p}");
}

#[test]
fn a_replayed_run_repeats_the_recorded_one() {
    let system = Damped {
        omega: 10.0,
        zeta: 0.3,
        jacobian: Approximation::Exact,
    };
    let times: Vec<Real> = (0..=50).map(|k| k as Real * 0.02).collect();
    let options = OdeOptions::with_tolerances(1e-7, 1e-9);
    let (nominal, steps) = integrate_rosenbrock_w(&system, &[1.0, 0.0], &times, &options, None)
        .unwrap_or_else(|e| panic!("{e}"));
    let (again, same) =
        integrate_rosenbrock_w(&system, &[1.0, 0.0], &times, &options, Some(&steps))
            .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(again.states, nominal.states);
    assert_eq!(same, steps);
    // too few steps to reach the end: an error naming it
    let e = integrate_rosenbrock_w(&system, &[1.0, 0.0], &times, &options, Some(&steps[..3]));
    assert!(matches!(e, Err(OdeError::InvalidInput(_))), "{e:?}");
}

/// f fails after t = 0.5; J̃ turns NaN after t = 0.25 if `bad_jacobian`.
struct Broken {
    bad_jacobian: bool,
}

impl OdeSystem for Broken {
    fn dimension(&self) -> usize {
        1
    }
    fn derivative(&self, t: Real, _y: &[Real], dydt: &mut [Real]) -> Result<(), String> {
        if t > 0.5 {
            return Err("broken".into());
        }
        dydt[0] = 1.0;
        Ok(())
    }
}

impl ApproximateJacobian for Broken {
    fn approximate_jacobian(
        &self,
        t: Real,
        _y: &[Real],
        j: &mut DMatrix<Real>,
    ) -> Result<(), String> {
        j[(0, 0)] = if self.bad_jacobian && t > 0.25 {
            Real::NAN
        } else {
            0.0
        };
        Ok(())
    }
}

#[test]
fn errors_are_reported_not_panics() {
    let o = OdeOptions::default();
    let (f, j) = (
        Broken {
            bad_jacobian: false,
        },
        Broken { bad_jacobian: true },
    );
    let e = integrate_rosenbrock_w(&f, &[0.0], &[0.0, 1.0], &o, None);
    assert!(
        matches!(e, Err(OdeError::Derivative { t, .. }) if t > 0.5),
        "{e:?}"
    );
    let e = integrate_rosenbrock_w(&j, &[0.0], &[0.0, 1.0], &o, None);
    assert!(
        matches!(e, Err(OdeError::NonFinite { t, .. }) if t > 0.25 && t <= 0.5),
        "{e:?}"
    );
    let e = integrate_rosenbrock_w(&f, &[Real::NAN], &[0.0, 1.0], &o, None);
    assert!(matches!(e, Err(OdeError::InvalidInput(_))), "{e:?}");
    let e = integrate_rosenbrock_w(&f, &[0.0], &[1.0, 0.0], &o, None);
    assert!(matches!(e, Err(OdeError::InvalidInput(_))), "{e:?}");
}
