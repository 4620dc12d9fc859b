//! Identification of the control parameters (Kᵖ, Kᵈ, Mᵐᵃˣ per joint) from
//! measured joint-angle profiles.
//!
//! * [`paper_search`]: seed 000's rule-based search (§2.4, Fig. 2).
//! * [`least_squares`]: digitus' own, a bounded Levenberg-Marquardt fit of
//!   the simulated to the measured angles at every sample (digitus-fit),
//!   one independent chain (digit) at a time, with finite-difference
//!   sensitivities of the simulated trajectory (on the nominal run's
//!   integration steps), fitted from the given start (e.g.
//!   [`descriptor_estimate`]) and, unless that fit reaches the noise floor,
//!   from two [`torque_estimate`]s, the best kept, with standard errors and
//!   the parameters the data cannot determine named.

use crate::ControlError;
use crate::descriptors::{Descriptors, descriptors, rmse};
use crate::pd::{Grasp, JointControl, PdMethod, PdOptions, Schedule, simulate, simulate_on};
use digitus_body::CoordinateIndex;
use digitus_fit::{Options, Problem, levenberg_marquardt, standard_errors};
use digitus_math::Real;
use digitus_model::CompiledModel;
use faer::Mat;

/// Measured profiles of the controlled joints.
#[derive(Clone, Debug, PartialEq)]
pub struct Measured {
    /// Sample times [s], strictly increasing.
    pub times: Vec<Real>,
    /// Coordinate names.
    pub names: Vec<String>,
    /// Angles [joint][sample] [rad].
    pub angles: Vec<Vec<Real>>,
    /// The terminal (grip) posture θᶠ of eq. 1 per joint [rad]; None: the
    /// last sample (biased when the movement has not settled or is noisy).
    pub terminal: Option<Vec<Real>>,
}

impl Measured {
    fn check(&self) -> Result<Vec<Descriptors>, ControlError> {
        if let Some(t) = &self.terminal
            && (t.len() != self.names.len() || t.iter().any(|v| !v.is_finite()))
        {
            return Err(ControlError::Input(format!(
                "{} terminal angles (finite) for {} joints",
                t.len(),
                self.names.len()
            )));
        }
        if self.names.len() != self.angles.len() || self.names.is_empty() {
            return Err(ControlError::Input(format!(
                "{} joint names but {} angle profiles",
                self.names.len(),
                self.angles.len()
            )));
        }
        self.names
            .iter()
            .zip(&self.angles)
            .map(|(n, a)| {
                descriptors(&self.times, a)
                    .map_err(|e| ControlError::Input(format!("joint '{n}': {e}")))
            })
            .collect()
    }

    /// The controllers with these gains and the measured start and end as
    /// initial and terminal angles.
    fn controls(&self, p: &[Real]) -> Vec<JointControl> {
        self.names
            .iter()
            .zip(&self.angles)
            .enumerate()
            .map(|(k, (name, a))| JointControl {
                coordinate: name.clone(),
                kp: p[3 * k],
                kd: p[3 * k + 1],
                m_max: p[3 * k + 2],
                initial: a[0],
                terminal: self
                    .terminal
                    .as_ref()
                    .and_then(|t| t.get(k).copied())
                    .unwrap_or(a[a.len() - 1]),
            })
            .collect()
    }
}

/// The result of an identification.
#[derive(Clone, Debug, PartialEq)]
pub struct Identified {
    /// The controllers found.
    pub joints: Vec<JointControl>,
    /// RMSE per joint between simulated and measured angles [rad].
    pub rmse: Vec<Real>,
    /// Standard errors per joint of (Kᵖ, Kᵈ, Mᵐᵃˣ) [their units]; infinite
    /// for a parameter the data do not determine; None for the paper's
    /// search, which gives none.
    pub standard_errors: Option<Vec<[Real; 3]>>,
    /// Parameters the data do not determine, as `joint.parameter` (e.g. an
    /// Mᵐᵃˣ the controller never reaches).
    pub undetermined: Vec<String>,
    /// Iterations of the method.
    pub iterations: usize,
    /// Forward simulations run.
    pub simulations: usize,
    /// The simulated movement at the solution.
    pub simulated: Grasp,
}

/// The start posture (the held one with the measured joints at their first
/// samples) and the measured joints' coordinate indices.
fn start_posture(
    model: &CompiledModel,
    measured: &Measured,
    base: Option<&[Real]>,
) -> Result<(Vec<Real>, Vec<usize>), ControlError> {
    let sk = &model.skeleton;
    let mut q = base.map_or_else(|| sk.default_q(), <[Real]>::to_vec);
    let mut idx = Vec::new();
    for (n, a) in measured.names.iter().zip(&measured.angles) {
        let c = model
            .coordinate(n)
            .map_err(|e| ControlError::Input(format!("joint '{n}': {e}")))?;
        if c.index() >= q.len() {
            return Err(ControlError::Input("the held posture is too short".into()));
        }
        q[c.index()] = a[0];
        idx.push(c.index());
    }
    Ok((q, idx))
}

/// Effective inertia of each controlled joint at the initial posture: the
/// diagonal of the mass matrix of the held skeleton [kg m²].
fn effective_inertias(
    model: &CompiledModel,
    measured: &Measured,
    base: Option<&[Real]>,
) -> Result<Vec<Real>, ControlError> {
    let sk = &model.skeleton;
    let (q, idx) = start_posture(model, measured, base)?;
    let poses = sk
        .poses(&q)
        .map_err(|e| ControlError::Input(e.to_string()))?;
    let m = sk.mass_matrix(&poses);
    Ok(idx.iter().map(|&i| m[(i, i)]).collect())
}

/// ωₙ·t at 5 % and 95 % of a critically damped second-order step
/// response, 1 − (1 + x)e⁻ˣ = f: the closed form the start estimate
/// inverts.
const CRITICAL_X05: Real = 0.355_361_510_698_661_8;
const CRITICAL_X95: Real = 4.743_864_518_390_575;

/// A start from the descriptors: each joint as a critically damped
/// second-order system of its effective inertia I (mass-matrix diagonal at
/// the initial posture), ωₙ = (x₉₅ − x₀₅)/T_rise, Kᵖ = I ωₙ², Kᵈ = 2 I ωₙ,
/// and Mᵐᵃˣ at half the initial PD torque Kᵖ|θᶠ − θ⁰| (so the limit binds
/// and its effect on T_init is visible to the fit). Parameters per joint
/// (Kᵖ, Kᵈ, Mᵐᵃˣ).
///
/// # Errors
/// Bad profiles or unknown coordinates.
pub fn descriptor_estimate(
    model: &CompiledModel,
    measured: &Measured,
    base: Option<&[Real]>,
) -> Result<Vec<Real>, ControlError> {
    let d = measured.check()?;
    let inertia = effective_inertias(model, measured, base)?;
    let mut p = Vec::with_capacity(3 * d.len());
    for ((d, i), a) in d.iter().zip(&inertia).zip(&measured.angles) {
        let omega = (CRITICAL_X95 - CRITICAL_X05) / d.t_rise.max(1e-6);
        let kp = i * omega * omega;
        p.extend([
            kp,
            2.0 * i * omega,
            0.5 * kp * (a[a.len() - 1] - a[0]).abs(),
        ]);
    }
    Ok(p)
}

/// Low-pass of the angles before they are differentiated for
/// [`torque_estimate`]: 4th-order zero-phase Butterworth at 15 Hz. Not from
/// the paper: seed 000's movements last ~0.3-0.5 s (ωₙ of 10-30 rad/s,
/// below 5 Hz), so 15 Hz keeps them and removes most of a 100 Hz camera's
/// noise before the second derivative amplifies it.
const ESTIMATE_LOW_PASS: digitus_inverse::LowPass = digitus_inverse::LowPass {
    order: 4,
    cutoff_hz: 15.0,
};
/// Stencil of the angle derivatives of [`torque_estimate`] (digitus-inverse's
/// interpolating finite differences; 5 points: O(h⁴) first and O(h³) second
/// derivatives on smooth data).
const ESTIMATE_STENCIL: usize = 5;
/// Samples whose torque is below this fraction of the estimated bound are
/// taken as unclamped by [`torque_estimate`]'s regression of Kᵖ and Kᵈ.
const UNCLAMPED_FRACTION: Real = 0.8;

/// A start from the joint torques: the measured angles low-passed (when
/// sampled uniformly above 30 Hz; mirrored about the start, at rest) and
/// differentiated, the torques that produce them by the inverse dynamics
/// of the held skeleton (gravity and passive forces as in `pd`; by each
/// digit's serial chain when there are no passive forces), then per
/// joint Mᵐᵃˣ = the plateau of eq. 2 (the median |τ| of the samples above
/// half the largest) and Kᵖ, Kᵈ by linear least squares of eq. 1,
/// τ = −Kᵖ (θ − θᶠ) − Kᵈ θ̇, on the samples below 0.8 Mᵐᵃˣ. Unlike
/// [`descriptor_estimate`], the inertial coupling within a digit (a DIP
/// first thrown back by the MCP's acceleration) is in the torques. A joint
/// whose regression is not positive falls back to [`descriptor_estimate`].
///
/// # Errors
/// Bad profiles, unknown coordinates, too few samples.
pub fn torque_estimate(
    model: &CompiledModel,
    measured: &Measured,
    base: Option<&[Real]>,
    pd: &PdOptions,
) -> Result<Vec<Real>, ControlError> {
    torque_regression(model, measured, base, pd, true)
}

/// [`torque_estimate`], the low-pass optional: on noise-free or lightly
/// noisy data the unfiltered angles give the better start (the DIP's small
/// torque is the difference of large inertial terms that the filter's
/// distortion of the proximal accelerations swamps).
fn torque_regression(
    model: &CompiledModel,
    measured: &Measured,
    base: Option<&[Real]>,
    pd: &PdOptions,
    filter: bool,
) -> Result<Vec<Real>, ControlError> {
    let fallback = descriptor_estimate(model, measured, base)?;
    let times = &measured.times;
    let steps: Vec<Real> = times.windows(2).map(|w| w[1] - w[0]).collect();
    let uniform = steps
        .iter()
        .all(|h| (h - steps[0]).abs() < 1e-9 * steps[0].abs().max(1e-300));
    let fs = 1.0 / steps[0];
    let smooth = |a: &[Real]| -> Vec<Real> {
        if filter
            && uniform
            && ESTIMATE_LOW_PASS.check(fs).is_ok()
            && fs > 2.0 * ESTIMATE_LOW_PASS.cutoff_hz
        {
            // mirrored evenly about the start, where the movement is at
            // rest (θ̇ = 0): the filter's own odd reflection there would
            // bend the saturated start's constant acceleration to zero
            let mirrored: Vec<Real> = a.iter().skip(1).rev().chain(a).copied().collect();
            ESTIMATE_LOW_PASS
                .filtfilt(&mirrored, fs)
                .map_or_else(|_| a.to_vec(), |f| f[a.len() - 1..].to_vec())
        } else {
            a.to_vec()
        }
    };
    let diff = digitus_inverse::derivative::Differentiator::new(times, ESTIMATE_STENCIL)
        .map_err(|e| ControlError::Input(format!("the sample times: {e}")))?;
    let (q0, idx) = start_posture(model, measured, base)?;
    let mut kin = Vec::new();
    for (name, a) in measured.names.iter().zip(&measured.angles) {
        let s = smooth(a);
        let (v, acc) = diff
            .apply(&s)
            .map_err(|e| ControlError::Input(format!("joint '{name}': {e}")))?;
        kin.push((s, v, acc));
    }
    let tau = joint_torques(model, &q0, &idx, &kin, pd)?;
    let controls = measured.controls(&fallback);
    let mut p = fallback.clone();
    for (k, j) in controls.iter().enumerate() {
        // the plateau: the median |τ| of the samples above half the
        // largest (noise inflates the largest itself)
        let largest = tau[k].iter().fold(0.0, |m: Real, t| m.max(t.abs()));
        let mut high: Vec<Real> = tau[k]
            .iter()
            .map(|t| t.abs())
            .filter(|t| *t >= 0.5 * largest)
            .collect();
        high.sort_by(Real::total_cmp);
        let bound = high.get(high.len() / 2).copied().unwrap_or(largest);
        // τ = −Kp e − Kd θ̇ on the unclamped samples: 2 × 2 normal equations
        let (mut see, mut sev, mut svv, mut set, mut svt, mut used) = (0.0, 0.0, 0.0, 0.0, 0.0, 0);
        for i in 0..times.len() {
            if tau[k][i].abs() >= UNCLAMPED_FRACTION * bound {
                continue;
            }
            let (e, v, t) = (kin[k].0[i] - j.terminal, kin[k].1[i], tau[k][i]);
            see += e * e;
            sev += e * v;
            svv += v * v;
            set -= e * t;
            svt -= v * t;
            used += 1;
        }
        let det = see * svv - sev * sev;
        let kp = (set * svv - svt * sev) / det;
        let kd = (svt * see - set * sev) / det;
        if used >= 4 && kp.is_finite() && kd.is_finite() && kp > 0.0 && kd > 0.0 && bound > 0.0 {
            p[3 * k..3 * k + 3].copy_from_slice(&[kp, kd, bound]);
        }
    }
    Ok(p)
}

/// The measured joints' generalised forces [joint][sample] [N m] at the
/// angles, speeds and accelerations `kin` (per joint), every other
/// coordinate held at `q0`: by each independent chain's
/// [`digitus_body::SerialChain`] (a digit: a few hundred flops per sample)
/// when there are no passive forces and the joints split into such
/// chains, else by the held skeleton's inverse dynamics (the passive
/// forces subtracted: the controller's part).
fn joint_torques(
    model: &CompiledModel,
    q0: &[Real],
    idx: &[usize],
    kin: &[(Vec<Real>, Vec<Real>, Vec<Real>)],
    pd: &PdOptions,
) -> Result<Vec<Vec<Real>>, ControlError> {
    let sk = &model.skeleton;
    let gravity = if pd.gravity {
        model.gravity
    } else {
        digitus_math::Vec3::zeros()
    };
    let samples = kin.first().map_or(0, |k| k.0.len());
    let mut tau = vec![vec![0.0; samples]; idx.len()];
    let sample_error =
        |i: usize, e: &dyn std::fmt::Display| ControlError::Input(format!("sample {i}: {e}"));
    let controlled: Vec<CoordinateIndex> = idx.iter().map(|&c| CoordinateIndex(c)).collect();
    let serial = (!pd.passive)
        .then(|| crate::chain::chains(sk, &controlled))
        .flatten()
        .and_then(|chains| {
            chains
                .into_iter()
                .map(|chain| {
                    let serial = chain
                        .skeleton
                        .serial_chain(&chain.local(q0), &chain.controlled)?;
                    let g = chain.gravity(sk, q0, &gravity).ok()?;
                    Some((serial, g, chain.joints))
                })
                .collect::<Option<Vec<_>>>()
        });
    if let Some(chains) = serial {
        for (chain, g, joints) in &chains {
            let n = joints.len();
            let (mut q, mut u, mut a, mut t) =
                (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            for i in 0..samples {
                for (l, &k) in joints.iter().enumerate() {
                    (q[l], u[l], a[l]) = (kin[k].0[i], kin[k].1[i], kin[k].2[i]);
                }
                chain
                    .inverse_dynamics(&q, &u, &a, g, &mut t)
                    .map_err(|e| sample_error(i, &e))?;
                for (l, &k) in joints.iter().enumerate() {
                    tau[k][i] = t[l];
                }
            }
        }
        return Ok(tau);
    }
    let (mut q, mut u, mut a) = (q0.to_vec(), vec![0.0; q0.len()], vec![0.0; q0.len()]);
    for i in 0..samples {
        for (k, &c) in idx.iter().enumerate() {
            (q[c], u[c], a[c]) = (kin[k].0[i], kin[k].1[i], kin[k].2[i]);
        }
        let mut t = sk
            .inverse_dynamics(&q, &u, &a, &gravity, &[])
            .map_err(|e| sample_error(i, &e))?;
        if pd.passive {
            let passive = model
                .passive_forces(&q, &u)
                .map_err(|e| sample_error(i, &e))?;
            for (t, p) in t.iter_mut().zip(passive) {
                *t -= p;
            }
        }
        for (k, &c) in idx.iter().enumerate() {
            tau[k][i] = t[c];
        }
    }
    Ok(tau)
}

/// Settings of [`paper_search`] (seed 000 §2.4, Fig. 2).
#[derive(Clone, Debug, PartialEq)]
pub struct SearchOptions {
    /// Stop when every joint's RMSE is below this [rad] (seed 000 §2.4: 3°).
    pub rmse_threshold: Real,
    /// Stop after this many iterations without a lower RMSE (seed 000
    /// §2.4: three).
    pub patience: usize,
    /// Kᵖ and Kᵈ change by this fraction per iteration (Fig. 2: 5 %).
    pub gain_step: Real,
    /// Mᵐᵃˣ changes by this fraction per iteration (Fig. 2: 3 %).
    pub torque_step: Real,
    /// Largest number of iterations (not in the paper; a safeguard).
    pub max_iterations: usize,
}

impl Default for SearchOptions {
    fn default() -> Self {
        Self {
            rmse_threshold: 3.0_f64.to_radians(),
            patience: 3,
            gain_step: 0.05,
            torque_step: 0.03,
            max_iterations: 200,
        }
    }
}

/// Seed 000's iterative search (§2.4, Fig. 2) from `start` (per joint
/// Kᵖ, Kᵈ, Mᵐᵃˣ). Each iteration simulates, takes the descriptors of every
/// joint and moves each parameter one step:
///
/// * Kᵖ up 5 % if the simulated T_rise is longer than the measured one,
///   down otherwise (Fig. 2);
/// * Kᵈ by 5 % on T_peak; Fig. 2 does not give the direction. More
///   damping brings the speed peak earlier in a second-order step response
///   (under-damped: t = atan(ω_d/σ)/ω_d falls as σ rises; over-damped: the
///   slow pole's ln(p₂/p₁)/(p₂ − p₁) falls as Kᵈ rises), so Kᵈ goes up when
///   the simulated T_peak is longer;
/// * Mᵐᵃˣ up 3 % if the simulated T_init is longer (Fig. 2's example),
///   down otherwise.
///
/// It stops when every joint's RMSE is below the threshold (3°), or after
/// three iterations without a lower total (summed) RMSE, and returns the
/// best parameters seen.
///
/// # Errors
/// Bad profiles, unknown coordinates, a failed simulation.
pub fn paper_search(
    model: &CompiledModel,
    measured: &Measured,
    start: &[Real],
    base: Option<&[Real]>,
    pd: &PdOptions,
    options: &SearchOptions,
) -> Result<Identified, ControlError> {
    let target = measured.check()?;
    check_start(measured, start)?;
    let mut p = start.to_vec();
    let mut best: Option<(Real, Vec<Real>, Grasp, Vec<Real>)> = None;
    let mut stale = 0;
    let mut iterations = 0;
    let mut simulations = 0;
    while iterations < options.max_iterations {
        iterations += 1;
        let controls = measured.controls(&p);
        let grasp = simulate(model, &controls, &measured.times, base, pd)?;
        simulations += 1;
        let errors = joint_rmse(&grasp, measured)?;
        let total: Real = errors.iter().sum();
        let improved = best.as_ref().is_none_or(|b| total < b.0);
        let done = errors.iter().all(|e| *e < options.rmse_threshold);
        if improved {
            best = Some((total, p.clone(), grasp.clone(), errors));
            stale = 0;
        } else {
            stale += 1;
        }
        if done || stale >= options.patience {
            break;
        }
        for (k, t) in target.iter().enumerate() {
            let d = descriptors(&grasp.times, &grasp.angles[k]).map_err(|e| {
                ControlError::Simulation(format!("joint '{}': {e}", measured.names[k]))
            })?;
            let step = |slower: bool, s: Real| if slower { 1.0 + s } else { 1.0 - s };
            if d.t_rise != t.t_rise {
                p[3 * k] *= step(d.t_rise > t.t_rise, options.gain_step);
            }
            if d.t_peak != t.t_peak {
                p[3 * k + 1] *= step(d.t_peak > t.t_peak, options.gain_step);
            }
            if d.t_init != t.t_init {
                p[3 * k + 2] *= step(d.t_init > t.t_init, options.torque_step);
            }
        }
    }
    let Some((_, p, simulated, errors)) = best else {
        return Err(ControlError::Input("no iteration was run".into()));
    };
    Ok(Identified {
        joints: measured.controls(&p),
        rmse: errors,
        standard_errors: None,
        undetermined: Vec::new(),
        iterations,
        simulations,
        simulated,
    })
}

fn check_start(measured: &Measured, start: &[Real]) -> Result<(), ControlError> {
    if start.len() != 3 * measured.names.len() {
        return Err(ControlError::Input(format!(
            "{} start values for {} joints (3 each: Kp, Kd, M_max)",
            start.len(),
            measured.names.len()
        )));
    }
    if let Some(k) = start.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
        return Err(ControlError::Input(format!(
            "start value {k} ({}) must be finite and > 0",
            start[k]
        )));
    }
    Ok(())
}

fn joint_rmse(grasp: &Grasp, measured: &Measured) -> Result<Vec<Real>, ControlError> {
    grasp
        .angles
        .iter()
        .zip(&measured.angles)
        .map(|(s, m)| rmse(s, m))
        .collect()
}

/// (variables, residuals, steps) of the last simulation.
type LastResiduals = (Vec<Real>, Vec<Real>, Schedule);

/// The angle residuals as a least-squares problem in the variables
/// log Kᵖ, log Kᵈ, log(Mᵐᵃˣ/(Kᵖ |θᶠ − θ⁰|)) per joint (every parameter
/// positive; relative finite-difference steps; the bound relative to the
/// initial PD torque).
struct AngleFit<'a> {
    model: &'a CompiledModel,
    measured: &'a Measured,
    base: Option<&'a [Real]>,
    pd: &'a PdOptions,
    step: Real,
    central: bool,
    /// Finite differences on the nominal simulation's steps.
    replay: bool,
    simulations: std::cell::Cell<usize>,
    /// The last residuals simulated.
    last: std::cell::RefCell<Option<LastResiduals>>,
}

impl AngleFit<'_> {
    /// The parameters (Kᵖ, Kᵈ, Mᵐᵃˣ per joint) at the fit's variables.
    fn parameters(&self, x: &[Real]) -> Vec<Real> {
        let mut p: Vec<Real> = x.iter().map(|v| v.exp()).collect();
        for (k, d) in self.displacements().into_iter().enumerate() {
            p[3 * k + 2] *= p[3 * k] * d;
        }
        p
    }

    /// The fit's variables at the parameters.
    fn variables(&self, p: &[Real]) -> Vec<Real> {
        let mut x: Vec<Real> = p.iter().map(|v| v.ln()).collect();
        for (k, d) in self.displacements().into_iter().enumerate() {
            x[3 * k + 2] -= (p[3 * k] * d).ln();
        }
        x
    }

    /// |θᶠ − θ⁰| per joint [rad] (at least 1e-9).
    fn displacements(&self) -> Vec<Real> {
        self.measured
            .controls(&vec![1.0; 3 * self.measured.names.len()])
            .iter()
            .map(|j| (j.terminal - j.initial).abs().max(1e-9))
            .collect()
    }

    /// The residuals at `x` and the steps their simulation took.
    fn residuals(&self, x: &[Real], r: &mut [Real]) -> Result<Schedule, String> {
        // the solver asks for the residuals of an accepted trial again with
        // its Jacobian: the last simulation is kept
        if let Some((last_x, last_r, steps)) = self.last.borrow().as_ref()
            && last_x == x
        {
            r.copy_from_slice(last_r);
            return Ok(steps.clone());
        }
        let steps = self.simulate_residuals(x, r, None)?;
        *self.last.borrow_mut() = Some((x.to_vec(), r.to_vec(), steps.clone()));
        Ok(steps)
    }

    /// Simulate at `x` (on the steps `replay`, if given) into the
    /// residuals `r`; the steps taken come back.
    fn simulate_residuals(
        &self,
        x: &[Real],
        r: &mut [Real],
        replay: Option<&Schedule>,
    ) -> Result<Schedule, String> {
        let p = self.parameters(x);
        let controls = self.measured.controls(&p);
        let (grasp, steps) = simulate_on(
            self.model,
            &controls,
            &self.measured.times,
            self.base,
            self.pd,
            replay,
        )
        .map_err(|e| e.to_string())?;
        self.simulations.set(self.simulations.get() + 1);
        let n = self.measured.times.len();
        for (k, (s, m)) in grasp.angles.iter().zip(&self.measured.angles).enumerate() {
            for i in 0..n {
                r[k * n + i] = s[i] - m[i];
            }
        }
        Ok(steps)
    }
}

impl Problem for AngleFit<'_> {
    fn n_parameters(&self) -> usize {
        3 * self.measured.names.len()
    }

    fn costly_jacobian(&self) -> bool {
        true
    }

    fn n_residuals(&self) -> usize {
        self.measured.names.len() * self.measured.times.len()
    }

    fn evaluate(
        &self,
        p: &[Real],
        r: &mut [Real],
        jacobian: Option<&mut Mat<Real>>,
    ) -> Result<(), String> {
        let steps = self.residuals(p, r)?;
        if let Some(j) = jacobian {
            // the differences on the nominal run's steps: smooth in p
            let replay = self.replay.then_some(&steps);
            let m = r.len();
            let (mut plus, mut minus) = (vec![0.0; m], vec![0.0; m]);
            let mut q = p.to_vec();
            for c in 0..p.len() {
                q[c] = p[c] + self.step;
                self.simulate_residuals(&q, &mut plus, replay)?;
                if self.central {
                    q[c] = p[c] - self.step;
                    self.simulate_residuals(&q, &mut minus, replay)?;
                } else {
                    minus.copy_from_slice(r);
                }
                q[c] = p[c];
                let width = if self.central { 2.0 } else { 1.0 } * self.step;
                for i in 0..m {
                    j[(i, c)] = (plus[i] - minus[i]) / width;
                }
            }
        }
        Ok(())
    }
}

/// The largest torque bound the fit tries, relative to the initial PD
/// torque Kᵖ|θᶠ − θ⁰| (not from the paper: above 1 the bound does not bind
/// in a flexion from rest; 10 % more lets the fit reach "never binds").
const RELATIVE_BOUND_MAX: Real = 1.1;

/// The largest torque bound the fit's starts from the torque regressions
/// take, relative to the initial PD torque Kᵖ|θᶠ − θ⁰| (not from the
/// paper; the caller's start is taken as given). A bound that does
/// not bind (relative ≥ 1) leaves the angles unchanged when it moves: the
/// fit sees no slope towards a binding one. The torque regressions' bounds
/// came out at the 1.1 limit for most noisy distal joints (the DIP's
/// plateau is lost in the noise of its small torque), and their fits
/// stayed there, while the synthetic cohort's bounds bind (nominally 0.6,
/// 0.4 and 0.25 of the initial torque at MCP, PIP and DIP). 0.5 is the
/// descriptor start's own choice. Full cohort (docs/identification.md),
/// against starts up to 1.1: 564 instead of 494 of 672 joints at the
/// noise floor, largest RMSE 2.26° instead of 2.54°, 44 s instead of 78 s.
const TORQUE_START_RELATIVE_BOUND_MAX: Real = 0.5;

/// The absolute tolerance of the speeds in the fit's own simulations, per
/// unit of the angles' [1/s]. Not from the paper: a speed error δv at a
/// critically damped joint of natural frequency ωₙ displaces its angle by
/// at most δv/(e ωₙ) (the response δv t e^(−ωₙ t)), so e ωₙ times the
/// angles' tolerance costs the angles no more than their own; 30 s⁻¹ is
/// e ωₙ for ωₙ = 11 rad/s, the slowest of movements with T_rise under
/// 0.4 s (seed 000's last 0.3-0.5 s; the synthetic cohort's nominal ωₙ
/// are 12-20 rad/s). The speeds' tolerance binds only near rest (at the
/// start and once settled), where the angles' own 1e-5 rad made the steps
/// grow slowest: 79 instead of 106 steps per simulation on cohort trials.
const FIT_SPEED_TOLERANCE_RATE: Real = 30.0;

/// The fit's smallest shrinking of the LM damping after an accepted step
/// (digitus-fit's `Options::shrink_floor`): Nielsen's 1/3 instead of
/// digitus-fit's default 1/10. The digits' fits crawl along curved
/// valleys where the full Gauss-Newton step is rejected; after a tenfold
/// shrink the next trial was often rejected again, each rejection a
/// simulation. Full cohort, against 1/10: 44 s instead of 48 s, largest
/// RMSE 2.26° instead of 2.64°, 564 joints at the floor against 561.
const LAMBDA_SHRINK_FLOOR: Real = 1.0 / 3.0;

/// A digit's fit from one start is kept without trying the others when its
/// cost is at most this many times [`noise_floor`]. Not from the paper: on
/// the synthetic cohort (docs/identification.md) the fits started at the
/// truth end at 1.0-5.5 times the floor (the θ⁰ and θᶠ taken from single
/// noisy samples add offsets the settled tail's variance does not see),
/// the local minima the other starts fall into at 9-180 times.
const ACCEPT_FLOOR_FACTOR: Real = 8.0;
/// A digit's fit stops when a step lowers the cost, or the linear model
/// promises to lower it, by less than this share of the residual variance
/// s² = cost/(m − n) (digitus-fit's `cost_tolerance` = this/(m − n)). Not
/// from the paper: a parameter k standard errors from the minimum raises
/// the cost by k² s², so the fit stops within about 0.1 standard error of
/// it. The earlier 1e-14 (relative) went on into the integration's own
/// noise (the cost moving by 1e-5 relative from step to step at rtol 1e-3):
/// on 8 cohort trials, 4,086 instead of 6,437 simulations for the same
/// costs to four digits.
const STATIONARY_VARIANCE_SHARE: Real = 0.01;
/// Two starts whose fits end at costs within this fraction of each other
/// have found one minimum: the remaining start is skipped. Not from the
/// paper: the cost tolerance above leaves the fits of one minimum within
/// about 1e-4 of each other (2e-5 measured on a cohort digit), distinct
/// minima differ by far more.
const SAME_MINIMUM: Real = 1e-3;
/// The share of a trial's samples at its end taken as settled (the grip
/// held) by [`noise_floor`]; seed 000's trials end on the grip.
const SETTLED_TAIL: Real = 0.2;
/// Fewer settled samples than this give no noise floor.
const MIN_SETTLED_SAMPLES: usize = 10;

/// The cost of the measurement noise alone, Σⱼ N sⱼ² [rad²]: sⱼ² the
/// variance of joint j's last [`SETTLED_TAIL`] of samples about their
/// least-squares line (N samples per joint); None for fewer than
/// [`MIN_SETTLED_SAMPLES`] settled samples (0 for noise-free data). A movement that has not
/// settled by then inflates it (the search then stops earlier).
fn noise_floor(measured: &Measured) -> Option<Real> {
    let n = measured.times.len();
    let k = (SETTLED_TAIL * n as Real) as usize;
    if k < MIN_SETTLED_SAMPLES {
        return None;
    }
    let t = &measured.times[n - k..];
    let t_mean = t.iter().sum::<Real>() / k as Real;
    let stt: Real = t.iter().map(|x| (x - t_mean).powi(2)).sum();
    let mut floor = 0.0;
    for a in &measured.angles {
        let y = &a[n - k..];
        let y_mean = y.iter().sum::<Real>() / k as Real;
        let sty: Real = t
            .iter()
            .zip(y)
            .map(|(t, y)| (t - t_mean) * (y - y_mean))
            .sum();
        let slope = sty / stt;
        let ss: Real = t
            .iter()
            .zip(y)
            .map(|(t, y)| (y - y_mean - slope * (t - t_mean)).powi(2))
            .sum();
        floor += n as Real * ss / (k - 2) as Real;
    }
    floor.is_finite().then_some(floor)
}

/// Settings of [`least_squares`].
#[derive(Clone, Debug, PartialEq)]
pub struct LsqOptions {
    /// Finite-difference step in log-parameter (relative) [1]. Default
    /// 1e-3: the simulated angles are smooth in the parameters only to the
    /// integration error ε ≈ rtol (relative), so a forward difference errs
    /// by ≈ ε/h from the integration and ≈ h/2 (relative) from its
    /// truncation; h ≈ √(2ε) balances them for adaptive differences (1.4e-3
    /// at rtol 1e-6). The default differences replay the nominal run's
    /// steps ([`LsqOptions::replayed_differences`]), smooth in the
    /// parameters: only the truncation's h/2 remains, a Jacobian good to
    /// ~1e-3 whatever the fit's tolerance. (At rtol 1e-6 without replay a
    /// step of 1e-4 left the Jacobian good to ~1e-2 only: 47 iterations
    /// instead of 36 on the 12-joint bench trial.)
    pub step: Real,
    /// Tolerances (relative [1], absolute [rad, rad/s]) of the fit's own
    /// simulations (the trial steps, Jacobians and standard errors); None:
    /// those of the caller's [`PdOptions`], which the returned simulation
    /// and RMSE always use. Default (1e-3, 1e-5) with
    /// [`LsqOptions::fit_method`]'s Rosenbrock-W chains, the speeds'
    /// absolute tolerance 30 s⁻¹ times the angles' (`FIT_SPEED_TOLERANCE_RATE`):
    /// their angles are within 1.1e-4 rad (0.006°) of the exact ones on
    /// four synthetic cohort trials (6-8e-5 with the speeds at 1e-5 rad/s,
    /// on a quarter more evaluations; ROS34PW2's error 10 times below its
    /// rtol there), about 1 % of the measurement noise's SD (0.5°), so the
    /// fit's minimum is the exact one's to a small fraction of the standard
    /// errors (test
    /// `the_fit_at_its_looser_tolerance_finds_the_tight_fit_parameters`).
    /// The full cohort's fits with it against the previous (1e-6, 1e-8)
    /// Dormand-Prince: RMSE median 0.43° vs 0.45°, largest 2.44° vs 2.67°,
    /// in 56 s vs 81 s (docs/identification.md).
    pub fit_tolerances: Option<(Real, Real)>,
    /// Central differences (2 simulations per parameter) instead of the
    /// default forward ones (1). The trajectory's error control makes it
    /// smooth in the parameters only to the tolerance: the forward
    /// Jacobian's error is ~1e-3 relative at the default step and fit
    /// tolerance (see [`LsqOptions::step`]), which the LM does not notice
    /// (with the earlier step 1e-4 and rtol 1e-8 the tests' fits reached
    /// the same solutions with either, forward in 114-174 simulations per
    /// digit against 242-248).
    pub central_differences: bool,
    /// The differences simulated on the steps of the nominal simulation
    /// (digitus-sim's `integrate_explicit_replayed` or
    /// `integrate_rosenbrock_w` with the steps given, without error
    /// control): smooth in the parameters, so the Jacobian loses the
    /// integration's step-size noise. Default true: on the synthetic
    /// cohort's trials it found lower minima (docs/identification.md).
    /// Without effect for the whole-skeleton method (implicit).
    pub replayed_differences: bool,
    /// How the fit's own simulations integrate (None: as the caller's
    /// [`PdOptions`]). Default `PdMethod::StiffChains`: the digit's
    /// distal damping mode (eigenvalues near −1000 s⁻¹) holds
    /// Dormand-Prince at its stability limit, ~400 steps per digit and
    /// 1.5 s at any tolerance; the Rosenbrock-W method with the
    /// controller's Jacobian takes the steps rtol 1e-3 needs (a third of
    /// the simulation time of Dormand-Prince at rtol 1e-6 on a cohort
    /// trial).
    pub fit_method: Option<PdMethod>,
    /// Accepted LM steps on Broyden's rank-one update of the Jacobian
    /// between two finite-difference ones (digitus-fit's
    /// `Options::broyden_updates`; 0: a fresh Jacobian, one simulation
    /// per parameter, at every step). Default 4. Full cohort, against 0:
    /// 44 s instead of 53 s, largest RMSE per joint 2.26° instead of
    /// 3.40°, 564 joints at the noise floor instead of 586
    /// (docs/identification.md).
    pub broyden_updates: usize,
    /// Largest number of finite-difference Jacobians per start.
    pub max_iterations: usize,
    /// Bounds on every parameter as factors of the start: [start/f, start·f].
    pub bound_factor: Real,
    /// A parameter whose relative standard error exceeds this is reported
    /// as undetermined.
    pub undetermined_relative_error: Real,
}

impl Default for LsqOptions {
    fn default() -> Self {
        Self {
            step: 1e-3,
            fit_tolerances: Some((1e-3, 1e-5)),
            central_differences: false,
            replayed_differences: true,
            fit_method: Some(PdMethod::StiffChains),
            broyden_updates: 4,
            max_iterations: 50,
            bound_factor: 100.0,
            undetermined_relative_error: 1.0,
        }
    }
}

/// Bounded Levenberg-Marquardt on the angle profiles: minimise
/// Σⱼ Σₖ (θⱼ,sim(tₖ) − θⱼ,meas(tₖ))² with finite-difference sensitivities of
/// the simulated trajectory.
///
/// * The joints are split into the independent chains [`simulate`] uses
///   (a digit on its held metacarpal; one chain for the whole skeleton
///   with passive forces or `PdMethod::WholeSkeleton`), each fitted alone:
///   its residuals depend on its own parameters only.
/// * Starts: `start` (e.g. [`descriptor_estimate`] or the paper's
///   search) and the [`torque_estimate`]s without and with low-pass, their
///   bounds at most half the initial PD torque (a bound that does not bind
///   has no slope for the fit to follow); a fit from each in the order of
///   their costs, the one of lowest cost kept, the later starts skipped
///   once a fit's cost is within 8 times the noise floor (the variance of
///   the settled last fifth of each joint's samples: at the truth's minimum
///   then, no other start does better) or two fits have ended at one cost
///   (within 0.1 %: one minimum).
/// * Each fit stops when a step gains less than 1 % of the residual
///   variance s² (within about 0.1 standard error of the minimum).
/// * Jacobian: forward differences in the variables, each simulated on the
///   steps of the nominal simulation ([`LsqOptions::replayed_differences`]),
///   Broyden-updated between them ([`LsqOptions::broyden_updates`]).
/// * Variables per joint: log Kᵖ, log Kᵈ and log(Mᵐᵃˣ/(Kᵖ|θᶠ − θ⁰|)),
///   within a factor f of `start` and the last below log 1.1: above the
///   initial PD torque the bound never binds in a flexion from rest, a
///   flat direction where the noisy fits stopped with the plain logarithm.
///
/// Standard errors come from the fit's fresh Jacobian at the solution,
/// taken to log Kᵖ, log Kᵈ, log Mᵐᵃˣ by the chain rule
/// (digitus-fit's σᵢ = √(s² [(JᵀJ)⁻¹]ᵢᵢ)), mapped back to
/// the parameters (σ_p = p σ_log p); a parameter whose relative error
/// exceeds the option (or is infinite: an Mᵐᵃˣ never reached leaves the
/// angles unchanged) is reported undetermined.
///
/// # Errors
/// Bad profiles or start, unknown coordinates, a failed simulation or fit.
pub fn least_squares(
    model: &CompiledModel,
    measured: &Measured,
    start: &[Real],
    base: Option<&[Real]>,
    pd: &PdOptions,
    options: &LsqOptions,
) -> Result<Identified, ControlError> {
    measured.check()?;
    check_start(measured, start)?;
    // independent chains (digits) are fitted one at a time: their
    // residuals depend on their own parameters only
    let n = measured.names.len();
    let mut p = start.to_vec();
    let mut se = vec![[0.0; 3]; n];
    let mut undetermined = Vec::new();
    let (mut iterations, mut simulations) = (0, 0);
    for group in crate::chain::groups(model, &measured.names, pd) {
        let part = Measured {
            times: measured.times.clone(),
            names: group.iter().map(|&k| measured.names[k].clone()).collect(),
            angles: group.iter().map(|&k| measured.angles[k].clone()).collect(),
            terminal: measured
                .terminal
                .as_ref()
                .map(|t| group.iter().map(|&k| t[k]).collect()),
        };
        let part_start: Vec<Real> = group
            .iter()
            .flat_map(|&k| start[3 * k..3 * k + 3].to_vec())
            .collect();
        let fit = fit_chain(model, &part, &part_start, base, pd, options)?;
        for (g, &k) in group.iter().enumerate() {
            p[3 * k..3 * k + 3].copy_from_slice(&fit.parameters[3 * g..3 * g + 3]);
            se[k] = fit.standard_errors[g];
        }
        undetermined.extend(fit.undetermined);
        iterations += fit.iterations;
        simulations += fit.simulations;
    }
    let controls = measured.controls(&p);
    let simulated = simulate(model, &controls, &measured.times, base, pd)?;
    let errors = joint_rmse(&simulated, measured)?;
    Ok(Identified {
        joints: controls,
        rmse: errors,
        standard_errors: Some(se),
        undetermined,
        iterations,
        simulations: simulations + 1,
        simulated,
    })
}

/// The fit of one chain's parameters.
struct ChainFit {
    parameters: Vec<Real>,
    standard_errors: Vec<[Real; 3]>,
    undetermined: Vec<String>,
    iterations: usize,
    simulations: usize,
}

/// [`least_squares`] on the joints of one chain.
fn fit_chain(
    model: &CompiledModel,
    measured: &Measured,
    start: &[Real],
    base: Option<&[Real]>,
    pd: &PdOptions,
    options: &LsqOptions,
) -> Result<ChainFit, ControlError> {
    let mut fit_pd = pd.clone();
    if let Some((relative_tolerance, absolute_tolerance)) = options.fit_tolerances {
        fit_pd.relative_tolerance = relative_tolerance;
        fit_pd.absolute_tolerance = absolute_tolerance;
        fit_pd.velocity_tolerance = Some(FIT_SPEED_TOLERANCE_RATE * absolute_tolerance);
    }
    if let Some(method) = options.fit_method {
        fit_pd.method = method;
    }
    let pd = &fit_pd;
    // the fit's variables: the bound relative to the initial PD torque
    // Kᵖ|θᶠ − θ⁰|, the largest the controller asks for in a flexion, and
    // kept below 1.1 times it: above it the bound never binds and its
    // direction is flat (in plain log-parameters a noisy 3-joint fit
    // drifted there and stopped with the bounds far off)
    let problem = AngleFit {
        model,
        measured,
        base,
        pd,
        step: options.step,
        central: options.central_differences,
        replay: options.replayed_differences,
        simulations: std::cell::Cell::new(0),
        last: std::cell::RefCell::new(None),
    };
    let x_given = problem.variables(start);
    let width = options.bound_factor.max(1.0).ln();
    let mut lower: Vec<Real> = x_given.iter().map(|v| v - width).collect();
    let mut upper: Vec<Real> = x_given.iter().map(|v| v + width).collect();
    for k in 0..measured.names.len() {
        let i = 3 * k + 2;
        upper[i] = RELATIVE_BOUND_MAX.ln();
        lower[i] = lower[i].min(upper[i] - width);
    }
    let (n, m) = (problem.n_parameters(), problem.n_residuals());
    let fit_options = |iterations: usize| Options {
        max_iterations: iterations,
        gradient_tolerance: 1e-14,
        step_tolerance: 1e-10,
        cost_tolerance: STATIONARY_VARIANCE_SHARE / m.saturating_sub(n).max(1) as Real,
        shrink_floor: LAMBDA_SHRINK_FLOOR,
        broyden_updates: options.broyden_updates,
    };
    // a fit from each start (the given one, then the torque regressions
    // unfiltered and filtered, within the bounds, theirs binding at most
    // at TORQUE_START_RELATIVE_BOUND_MAX), in the order of their costs, the
    // fit of lowest cost kept: the fit is local, and from the start of
    // lowest cost alone the full synthetic cohort (docs/identification.md)
    // ended in local minima up to 32° RMSE per joint (median 0.94°). A fit
    // within ACCEPT_FLOOR_FACTOR of the noise floor ends the search: it is
    // at the truth's minimum, no start does better; the order by cost
    // reaches it sooner (full cohort: 44 s instead of 63 s, 564 joints at
    // the floor against 590, largest RMSE 2.26° either way). (noise-free
    // data: the floor is the fit's own integration error, rtol per radian
    // at every residual)
    let integration = problem.n_residuals() as Real * pd.relative_tolerance.powi(2);
    let accept = noise_floor(measured).map(|f| ACCEPT_FLOOR_FACTOR * f.max(integration));
    let mut starts = Vec::with_capacity(3);
    let mut r = vec![0.0; problem.n_residuals()];
    for filter in [None, Some(false), Some(true)] {
        let candidate = match filter {
            None => start.to_vec(),
            Some(filter) => torque_regression(model, measured, base, pd, filter)?,
        };
        let mut x: Vec<Real> = problem
            .variables(&candidate)
            .iter()
            .zip(lower.iter().zip(&upper))
            .map(|(v, (lo, hi))| v.clamp(*lo, *hi))
            .collect();
        if filter.is_some() {
            for k in 0..measured.names.len() {
                x[3 * k + 2] = x[3 * k + 2].min(TORQUE_START_RELATIVE_BOUND_MAX.ln());
            }
        }
        // a start that cannot be simulated goes last (its fit then fails)
        let cost = problem
            .residuals(&x, &mut r)
            .map_or(Real::INFINITY, |_| r.iter().map(|v| v * v).sum());
        starts.push((cost, x));
    }
    starts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut fit: Option<digitus_fit::Fit> = None;
    let mut failure = None;
    // the costs the fits ended at
    let mut ends = Vec::with_capacity(3);
    for (_, x) in starts {
        let res = levenberg_marquardt(
            &problem,
            &x,
            &lower,
            &upper,
            &fit_options(options.max_iterations),
        );
        let mut agreed = false;
        match res {
            Ok(f) => {
                let cost = f.sum_of_squares;
                agreed = ends
                    .iter()
                    .any(|e: &Real| (cost - e).abs() <= SAME_MINIMUM * e);
                ends.push(cost);
                if fit.as_ref().is_none_or(|b| cost < b.sum_of_squares) {
                    fit = Some(f);
                }
            }
            Err(e) => failure = Some(e),
        }
        if agreed || matches!((&fit, accept), (Some(f), Some(a)) if f.sum_of_squares <= a) {
            break;
        }
    }
    let fit = fit.ok_or_else(|| {
        ControlError::Fit(failure.map_or_else(|| "no start".to_string(), |e| e.to_string()))
    })?;
    let iterations = fit.iterations;
    let p = problem.parameters(&fit.parameters);
    // standard errors at the solution in log Kᵖ, log Kᵈ, log Mᵐᵃˣ, from
    // the fit's own fresh Jacobian in its variables: with
    // x₃ = log Mᵐᵃˣ − log Kᵖ − log|θᶠ − θ⁰|, ∂r/∂log Kᵖ = ∂r/∂x₁ − ∂r/∂x₃
    // and ∂r/∂log Mᵐᵃˣ = ∂r/∂x₃
    let mut j = fit.jacobian;
    for k in 0..measured.names.len() {
        for i in 0..m {
            j[(i, 3 * k)] -= j[(i, 3 * k + 2)];
        }
    }
    let ss = fit.sum_of_squares;
    // a column the residuals do not depend on (an Mᵐᵃˣ never reached) is
    // undetermined; the others' errors come from the remaining columns
    // (a zero column would spoil the whole of (JᵀJ)⁻¹)
    let norms: Vec<Real> = (0..n)
        .map(|c| (0..m).map(|i| j[(i, c)] * j[(i, c)]).sum::<Real>().sqrt())
        .collect();
    let largest = norms.iter().copied().fold(0.0, Real::max);
    let kept: Vec<usize> = (0..n).filter(|&c| norms[c] > 1e-9 * largest).collect();
    let sub = Mat::<Real>::from_fn(m, kept.len(), |i, c| j[(i, kept[c])]);
    let se_kept = standard_errors(&sub, ss, m, kept.len());
    let mut se_log = vec![Real::INFINITY; n];
    for (c, s) in kept.iter().zip(se_kept) {
        se_log[*c] = s;
    }
    let names = ["kp", "kd", "m_max"];
    let mut se = Vec::with_capacity(measured.names.len());
    let mut undetermined = Vec::new();
    for (k, joint) in measured.names.iter().enumerate() {
        let mut row = [0.0; 3];
        for a in 0..3 {
            let s = se_log[3 * k + a];
            row[a] = p[3 * k + a] * s;
            if s.is_nan() || s > options.undetermined_relative_error {
                undetermined.push(format!("{joint}.{}", names[a]));
            }
        }
        se.push(row);
    }
    Ok(ChainFit {
        parameters: p,
        standard_errors: se,
        undetermined,
        iterations,
        simulations: problem.simulations.get(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A settled tail of a line plus ±σ alternating (k even samples): the
    /// least-squares line takes the slope −6σ/(k² − 1) per sample out of
    /// it, leaving Σe² = σ²(k − 3k/(k² − 1)).
    #[test]
    fn the_noise_floor_of_an_alternating_tail_has_its_closed_form() {
        let n = 100;
        let k = (SETTLED_TAIL * n as Real) as usize;
        let times: Vec<Real> = (0..n).map(|i| 0.01 * i as Real).collect();
        let sigma = [0.01, 0.003];
        let angles: Vec<Vec<Real>> = sigma
            .iter()
            .map(|s| {
                (0..n)
                    .map(|i| {
                        let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
                        0.3 + 0.2 * times[i] + s * sign
                    })
                    .collect()
            })
            .collect();
        let measured = Measured {
            times,
            names: vec!["a".into(), "b".into()],
            angles,
            terminal: None,
        };
        let kf = k as Real;
        let expected: Real = sigma
            .iter()
            .map(|s| n as Real * s * s * (kf - 3.0 * kf / (kf * kf - 1.0)) / (kf - 2.0))
            .sum();
        let floor = noise_floor(&measured).unwrap_or_else(|| panic!("no floor"));
        assert!(
            (floor - expected).abs() < 1e-12 * expected,
            "{floor} vs {expected}"
        );
        // too short a tail: no floor
        let short = Measured {
            times: measured.times[..40].to_vec(),
            angles: measured.angles.iter().map(|a| a[..40].to_vec()).collect(),
            ..measured
        };
        assert_eq!(noise_floor(&short), None);
    }

    /// The torques by the digits' serial chains against the whole hand's
    /// inverse dynamics (every other coordinate held), with gravity, for
    /// two digits at once on a moving posture.
    #[test]
    fn the_chains_torques_are_the_held_skeletons() {
        let model = digitus_model::hand::default_hand()
            .compile()
            .unwrap_or_else(|e| panic!("{e}"));
        let sk = &model.skeleton;
        let names = [
            "mcp2_flex",
            "pip2_flex",
            "dip2_flex",
            "mcp4_flex",
            "pip4_flex",
        ];
        let idx: Vec<usize> = names
            .iter()
            .map(|n| model.coordinate(n).map(|c| c.index()))
            .collect::<Result<_, _>>()
            .unwrap_or_else(|e| panic!("{e}"));
        let mut q0 = sk.default_q();
        q0[model
            .coordinate("wrist_flex")
            .unwrap_or_else(|e| panic!("{e}"))
            .index()] = 0.4;
        let samples = 7;
        let wave = |k: usize, f: Real| -> Vec<Real> {
            (0..samples)
                .map(|i| f * (0.3 * i as Real + k as Real).sin())
                .collect()
        };
        let kin: Vec<_> = (0..names.len())
            .map(|k| (wave(k, 0.6), wave(k + 1, 4.0), wave(k + 2, 90.0)))
            .collect();
        assert!(model.gravity.norm() > 9.0, "{}", model.gravity);
        let pd = PdOptions {
            gravity: true,
            ..PdOptions::default()
        };
        let tau = joint_torques(&model, &q0, &idx, &kin, &pd).unwrap_or_else(|e| panic!("{e}"));
        let mut worst: Real = 0.0;
        for i in 0..samples {
            let (mut q, mut u, mut a) = (q0.clone(), vec![0.0; q0.len()], vec![0.0; q0.len()]);
            for (k, &c) in idx.iter().enumerate() {
                (q[c], u[c], a[c]) = (kin[k].0[i], kin[k].1[i], kin[k].2[i]);
            }
            let t = sk
                .inverse_dynamics(&q, &u, &a, &model.gravity, &[])
                .unwrap_or_else(|e| panic!("{e}"));
            let scale = idx.iter().fold(0.0, |m: Real, &c| m.max(t[c].abs()));
            for (k, &c) in idx.iter().enumerate() {
                worst = worst.max((tau[k][i] - t[c]).abs() / scale);
            }
        }
        assert!(worst < 1e-10, "largest relative difference {worst:e}");
    }

    #[test]
    fn the_critically_damped_levels_solve_their_equation() {
        for (x, f) in [(CRITICAL_X05, 0.05), (CRITICAL_X95, 0.95)] {
            let g: Real = 1.0 - (1.0 + x) * (-x as Real).exp();
            assert!((g - f).abs() < 1e-15, "{x}: {g}");
        }
    }
}
