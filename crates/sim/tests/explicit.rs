//! The explicit Dormand-Prince integrator against its order conditions
//! (from their definitions) and the closed form of a harmonic oscillator.

mod common;

use common::slope;
use digitus_math::Real;
use digitus_sim::explicit::coefficients::{A, B, B_HAT, C, STAGES};
use digitus_sim::{
    OdeError, OdeOptions, OdeSystem, integrate_explicit, integrate_explicit_recorded,
    integrate_explicit_replayed,
};

fn dot(a: &[Real], b: &[Real]) -> Real {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
fn mul(a: &[Real], b: &[Real]) -> Vec<Real> {
    a.iter().zip(b).map(|(x, y)| x * y).collect()
}
fn apply(v: &[Real]) -> Vec<Real> {
    (0..STAGES).map(|i| dot(&A[i], v)).collect()
}
fn pow(k: i32) -> Vec<Real> {
    C.iter().map(|c| c.powi(k)).collect()
}

/// The order conditions Σ b Φ(τ) = 1/γ(τ) of every rooted tree up to
/// `order` (Butcher; Hairer, Nørsett & Wanner I §II.2, Table 2.2), as
/// (value, 1/γ) pairs.
fn conditions(b: &[Real; STAGES], order: usize) -> Vec<(Real, Real)> {
    let one = vec![1.0; STAGES];
    let c = pow(1);
    let ac = apply(&c);
    let mut out = vec![(dot(b, &one), 1.0)];
    if order >= 2 {
        out.push((dot(b, &c), 0.5));
    }
    if order >= 3 {
        out.push((dot(b, &pow(2)), 1.0 / 3.0));
        out.push((dot(b, &ac), 1.0 / 6.0));
    }
    if order >= 4 {
        out.push((dot(b, &pow(3)), 0.25));
        out.push((dot(b, &mul(&c, &ac)), 1.0 / 8.0));
        out.push((dot(b, &apply(&pow(2))), 1.0 / 12.0));
        out.push((dot(b, &apply(&ac)), 1.0 / 24.0));
    }
    if order >= 5 {
        out.push((dot(b, &pow(4)), 0.2));
        out.push((dot(b, &mul(&pow(2), &ac)), 0.1));
        out.push((dot(b, &mul(&c, &apply(&pow(2)))), 1.0 / 15.0));
        out.push((dot(b, &mul(&c, &apply(&ac))), 1.0 / 30.0));
        out.push((dot(b, &mul(&ac, &ac)), 1.0 / 20.0));
        out.push((dot(b, &apply(&pow(3))), 1.0 / 20.0));
        out.push((dot(b, &apply(&mul(&c, &ac))), 1.0 / 40.0));
        out.push((dot(b, &apply(&apply(&pow(2)))), 1.0 / 60.0));
        out.push((dot(b, &apply(&apply(&ac))), 1.0 / 120.0));
    }
    out
}

#[test]
fn the_table_has_orders_five_and_four() {
    for i in 0..STAGES {
        let row: Real = A[i].iter().sum();
        assert!((row - C[i]).abs() < 1e-15, "row {i}: {row} vs {}", C[i]);
        assert!(A[i][i..].iter().all(|a| *a == 0.0), "row {i} is explicit");
    }
    for (k, (v, e)) in conditions(&B, 5).into_iter().enumerate() {
        assert!((v - e).abs() < 1e-14, "b, condition {k}: {v} vs {e}");
    }
    for (k, (v, e)) in conditions(&B_HAT, 4).into_iter().enumerate() {
        assert!((v - e).abs() < 1e-14, "b̂, condition {k}: {v} vs {e}");
    }
    // the embedded solution is not of order 5 (else no error estimate)
    let fifth = conditions(&B_HAT, 5);
    assert!(fifth[8..].iter().any(|(v, e)| (v - e).abs() > 1e-6));
    // first same as last
    assert_eq!(A[STAGES - 1], B);
}

/// y'' = −ω² y, y(0) = 1, y'(0) = 0: y = cos ωt.
struct Oscillator {
    omega: Real,
}

impl OdeSystem for Oscillator {
    fn dimension(&self) -> usize {
        2
    }
    fn derivative(&self, _t: Real, y: &[Real], dydt: &mut [Real]) -> Result<(), String> {
        dydt[0] = y[1];
        dydt[1] = -self.omega * self.omega * y[0];
        Ok(())
    }
}

#[test]
fn fixed_steps_converge_at_order_five() {
    let sys = Oscillator { omega: 10.0 };
    let t_end = 2.0;
    let (mut hs, mut errors) = (Vec::new(), Vec::new());
    for n in [100usize, 141, 200, 283, 400] {
        let h = t_end / n as Real;
        // loose tolerances and max step h: every step has length h
        let options = OdeOptions {
            initial_step: Some(h),
            max_step: h,
            ..OdeOptions::with_tolerances(1.0, 1e3)
        };
        let s = integrate_explicit(&sys, &[1.0, 0.0], &[0.0, t_end], &options).unwrap();
        assert_eq!(s.stats.rejected, 0);
        let e = (s.states[1][0] - (10.0 * t_end).cos()).abs();
        hs.push(h.ln());
        errors.push(e.ln());
    }
    let p = slope(&hs, &errors);
    assert!((4.7..5.3).contains(&p), "order {p}");
}

#[test]
fn the_error_follows_the_tolerance() {
    let sys = Oscillator { omega: 10.0 };
    let times: Vec<Real> = (0..=200).map(|k| k as Real * 0.01).collect();
    let (mut tols, mut errors) = (Vec::new(), Vec::new());
    for k in 0..8 {
        let rtol = 1e-5 * 0.25f64.powi(k);
        let options = OdeOptions::with_tolerances(rtol, rtol);
        let s = integrate_explicit(&sys, &[1.0, 0.0], &times, &options).unwrap();
        let e = times
            .iter()
            .zip(&s.states)
            .map(|(t, y)| (y[0] - (10.0 * t).cos()).abs())
            .fold(0.0, Real::max);
        // the output interpolant is cubic: its error stays below the method's
        assert!(e < 200.0 * rtol, "rtol {rtol}: error {e}");
        tols.push(rtol.ln());
        errors.push(e.ln());
    }
    let p = slope(&tols, &errors);
    assert!((0.6..1.3).contains(&p), "error ∝ tol^{p}");
}

struct Failing;

impl OdeSystem for Failing {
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

#[test]
fn errors_are_reported_not_panics() {
    let o = OdeOptions::default();
    let e = integrate_explicit(&Failing, &[0.0], &[0.0, 1.0], &o);
    assert!(matches!(e, Err(OdeError::Derivative { .. })), "{e:?}");
    let e = integrate_explicit(&Failing, &[Real::NAN], &[0.0, 1.0], &o);
    assert!(matches!(e, Err(OdeError::InvalidInput(_))), "{e:?}");
    let e = integrate_explicit(&Failing, &[0.0], &[1.0, 0.0], &o);
    assert!(matches!(e, Err(OdeError::InvalidInput(_))), "{e:?}");
}

/// ∂y/∂ω of y = cos ωt by central differences, δω = 1e-4 ω: on the
/// recorded steps replayed both differences are smooth (error: the
/// truncation's δω²/6 ∂³y/∂ω³ ≈ 1e-6 and the method's own); two adaptive
/// runs choose their own steps, and the difference inherits the change of
/// their errors, up to ~rtol/δω.
#[test]
fn differences_on_replayed_steps_follow_the_closed_form_derivative() {
    let (omega, rtol) = (10.0, 1e-7);
    let times: Vec<Real> = (0..=100).map(|k| k as Real * 0.02).collect();
    let options = OdeOptions::with_tolerances(rtol, rtol);
    let y0 = [1.0, 0.0];
    let (nominal, steps) =
        integrate_explicit_recorded(&Oscillator { omega }, &y0, &times, &options).unwrap();
    let plain = integrate_explicit(&Oscillator { omega }, &y0, &times, &options).unwrap();
    assert_eq!(plain, nominal);
    assert_eq!(steps.len(), nominal.stats.steps);
    // replaying the steps at the same ω gives the same solution
    let same =
        integrate_explicit_replayed(&Oscillator { omega }, &y0, &times, &options, &steps).unwrap();
    assert_eq!(same.states, nominal.states);
    let d = 1e-4 * omega;
    let run = |w: Real, replay: bool| {
        let sys = Oscillator { omega: w };
        if replay {
            integrate_explicit_replayed(&sys, &y0, &times, &options, &steps).unwrap()
        } else {
            integrate_explicit(&sys, &y0, &times, &options).unwrap()
        }
    };
    let error = |replay: bool| {
        let (plus, minus) = (run(omega + d, replay), run(omega - d, replay));
        times
            .iter()
            .enumerate()
            .map(|(k, t)| {
                let fd = (plus.states[k][0] - minus.states[k][0]) / (2.0 * d);
                (fd - (-t * (omega * t).sin())).abs()
            })
            .fold(0.0, Real::max)
    };
    let (e_replayed, e_adaptive) = (error(true), error(false));
    assert!(e_replayed < 1e-5, "replayed: {e_replayed:e}");
    assert!(
        e_adaptive > 5.0 * e_replayed,
        "adaptive: {e_adaptive:e}, replayed {e_replayed:e}"
    );
    // too few steps are an error
    let e = integrate_explicit_replayed(&Oscillator { omega }, &y0, &times, &options, &steps[..3]);
    assert!(matches!(e, Err(OdeError::InvalidInput(_))), "{e:?}");
}
