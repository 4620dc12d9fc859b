//! Tendon slack lengths from passive joint torques (seed 002, Binder-Markey
//! & Murray 2017, eqs. 1-8, in general form).
//!
//! The passive torque of the chosen muscles about a joint at a posture is
//! T_M = Σᵢ Fᵀᵢ(Lᵢ; lₛᵀᵢ) rᵢ (eq. 1), with the tendon force from the static
//! passive equilibrium of each muscle (activation 0; eqs. 4-7: zero below
//! slack, eq. 8) and the moment arm r = −∂L/∂q from its path. The fit
//! minimises Σₖ (T_M,k − T_E,k)² + w Σᵢ ((pᵢ − pᵢ⁰)/pᵢ⁰)² (eq. 2 with a
//! smooth regulariser in place of eq. 3's absolute differences of relative
//! changes, so that Levenberg-Marquardt applies; w in (N·m)²) over bounded
//! parameters. The Jacobian is analytic: ∂Fᵀ/∂lₛᵀ by implicit
//! differentiation of each equilibrium, ∂Fᵀ/∂F₀ = Fᵀ/F₀.
//!
//! Paths do not depend on the parameters, so lengths and moment arms are
//! computed once per posture.

use crate::torques::TorqueMeasurement;
use crate::{FitError, Options, Problem, Stop, levenberg_marquardt};
use digitus_math::Real;
use digitus_model::CompiledModel;
use digitus_muscle::{FiberState, HillMuscle, Status};
use faer::Mat;
use rayon::prelude::*;

/// A muscle parameter that can be fitted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Parameter {
    /// Tendon slack length lₛᵀ [m].
    TendonSlackLength,
    /// Maximum isometric force F₀ [N].
    MaxIsometricForce,
}

impl Parameter {
    /// Parse `tendon_slack_length` or `max_isometric_force`.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "tendon_slack_length" => Ok(Self::TendonSlackLength),
            "max_isometric_force" => Ok(Self::MaxIsometricForce),
            other => Err(format!(
                "unknown parameter '{other}' (tendon_slack_length, max_isometric_force)"
            )),
        }
    }
    /// Its name.
    pub fn name(self) -> &'static str {
        match self {
            Self::TendonSlackLength => "tendon_slack_length",
            Self::MaxIsometricForce => "max_isometric_force",
        }
    }
    /// Its unit.
    pub fn unit(self) -> &'static str {
        match self {
            Self::TendonSlackLength => "m",
            Self::MaxIsometricForce => "N",
        }
    }
}

/// What to fit.
#[derive(Clone, Debug)]
pub struct FitSpec {
    /// Muscle names.
    pub muscles: Vec<String>,
    /// Parameters fitted for every muscle (default: the tendon slack length).
    pub parameters: Vec<Parameter>,
    /// Regulariser weight w [(N·m)²] on the squared relative changes.
    pub regularisation: Real,
    /// Each parameter stays within this factor of its start (0.5: from half
    /// to twice).
    pub bound_factor: Real,
    /// Solver settings.
    pub options: Options,
}

impl FitSpec {
    /// Fit the tendon slack lengths of `muscles`, with a light regulariser
    /// (w = 10⁻⁶ (N·m)²: a 10 % change costs as much as a 0.1 mN·m torque
    /// error at one posture) and bounds of a factor 2.
    pub fn slack_lengths(muscles: &[&str]) -> Self {
        Self {
            muscles: muscles.iter().map(|m| m.to_string()).collect(),
            parameters: vec![Parameter::TendonSlackLength],
            regularisation: 1e-6,
            bound_factor: 0.5,
            // converged when a step would change the slack lengths by less
            // than 1e-10 of themselves or the torque error by less than
            // 1e-8 of itself: the equilibria's own tolerance (1e-10 F0)
            // sets a floor below which further steps only chase noise
            options: Options {
                step_tolerance: 1e-10,
                cost_tolerance: 1e-8,
                ..Options::default()
            },
        }
    }
}

/// One fitted value.
#[derive(Clone, Debug, PartialEq)]
pub struct Fitted {
    /// Muscle.
    pub muscle: String,
    /// Parameter.
    pub parameter: Parameter,
    /// Start value [m or N].
    pub start: Real,
    /// Fitted value [m or N].
    pub value: Real,
    /// Change from the start [%] (seed 002 Table 2).
    pub change_percent: Real,
    /// Standard error from the Jacobian [m or N].
    pub standard_error: Real,
    /// Ended on a bound.
    pub at_bound: bool,
}

/// The result of a passive-parameter fit.
#[derive(Clone, Debug)]
pub struct FitReport {
    /// Fitted values, muscle by muscle.
    pub fitted: Vec<Fitted>,
    /// Number of measurements.
    pub measurements: usize,
    /// RMS torque error at the start [N·m].
    pub rms_start: Real,
    /// RMS torque error at the solution [N·m].
    pub rms: Real,
    /// Jacobian evaluations.
    pub iterations: usize,
    /// Why the solver stopped.
    pub stop: Stop,
}

impl FitReport {
    /// True when the solver met a convergence test.
    pub fn converged(&self) -> bool {
        self.stop.converged()
    }
}

/// Errors of the fit's setup: unknown names, impossible postures, paths or
/// muscles that cannot be evaluated.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SlackError {
    /// A name, posture or parameter is wrong; the message says which
    /// measurement line or muscle.
    #[error("{0}")]
    Input(String),
    /// The solver failed.
    #[error(transparent)]
    Fit(#[from] FitError),
}

/// Lengths and moment arms of the chosen muscles at every measurement.
#[derive(Clone, Debug)]
pub struct Geometry {
    /// Muscle-tendon lengths [m], [measurement][muscle].
    pub lengths: Vec<Vec<Real>>,
    /// Moment arms about each measurement's joint [m], [measurement][muscle].
    pub moment_arms: Vec<Vec<Real>>,
}

/// The postures of `data` as full coordinate vectors, and the joint index.
fn postures(
    model: &CompiledModel,
    data: &[TorqueMeasurement],
) -> Result<Vec<(Vec<Real>, usize)>, SlackError> {
    let sk = &model.skeleton;
    data.iter()
        .map(|d| {
            let at = |m: String| SlackError::Input(format!("measurement on line {}: {m}", d.line));
            let joint = model.coordinate(&d.joint).map_err(at)?.index();
            let mut q = sk.default_q();
            for (name, v) in &d.posture {
                let k = model.coordinate(name).map_err(at)?.index();
                let c = &sk.coordinates()[k];
                let [lo, hi] = c.range;
                let tol = 1e-9 * (1.0 + lo.abs().max(hi.abs()));
                if *v < lo - tol || *v > hi + tol {
                    return Err(at(format!(
                        "{name} = {v} lies outside its range [{lo}, {hi}] (rad or m)"
                    )));
                }
                if sk.is_coupled(digitus_body::CoordinateIndex(k)) {
                    return Err(at(format!(
                        "{name} is driven by a coupler and cannot be set"
                    )));
                }
                q[k] = *v;
            }
            sk.apply_couplers(&mut q);
            Ok((q, joint))
        })
        .collect()
}

/// Paths of `muscles` at every measurement.
pub fn geometry(
    model: &CompiledModel,
    data: &[TorqueMeasurement],
    muscles: &[usize],
) -> Result<Geometry, SlackError> {
    let sk = &model.skeleton;
    let mut lengths = Vec::with_capacity(data.len());
    let mut moment_arms = Vec::with_capacity(data.len());
    for (d, (q, joint)) in data.iter().zip(postures(model, data)?) {
        let poses = sk
            .poses(&q)
            .map_err(|e| SlackError::Input(format!("measurement on line {}: {e}", d.line)))?;
        let mut l = Vec::with_capacity(muscles.len());
        let mut r = Vec::with_capacity(muscles.len());
        for &m in muscles {
            let g = model.muscle_geometry(&poses, m).map_err(|e| {
                SlackError::Input(format!(
                    "measurement on line {}: muscle '{}': {e}",
                    d.line, model.muscles[m].name
                ))
            })?;
            l.push(g.length);
            r.push(g.moment_arms[joint]);
        }
        lengths.push(l);
        moment_arms.push(r);
    }
    Ok(Geometry {
        lengths,
        moment_arms,
    })
}

/// The Hill units of `names` in `model`, with their indices.
pub fn units(
    model: &CompiledModel,
    names: &[String],
) -> Result<Vec<(usize, HillMuscle)>, SlackError> {
    names
        .iter()
        .map(|name| {
            let m = model.muscle(name).map_err(SlackError::Input)?;
            let hill = model.muscles[m].hill.as_ref().ok_or_else(|| {
                SlackError::Input(format!(
                    "muscle '{name}' has no Hill model (no [muscle.hill] parameters)"
                ))
            })?;
            let unit = HillMuscle::new(hill)
                .map_err(|e| SlackError::Input(format!("muscle '{name}': {e}")))?;
            Ok((m, unit))
        })
        .collect()
}

/// Net passive torque T = Σᵢ Fᵀᵢ rᵢ [N·m] of `units` at one measurement,
/// with each unit's equilibrium state.
pub fn passive_torque(
    units: &[HillMuscle],
    lengths: &[Real],
    moment_arms: &[Real],
) -> Result<(Real, Vec<FiberState>), String> {
    passive_torque_near(units, lengths, moment_arms, None)
}

/// [`passive_torque`] with each equilibrium started from a fibre-length
/// guess [m].
pub fn passive_torque_near(
    units: &[HillMuscle],
    lengths: &[Real],
    moment_arms: &[Real],
    guesses: Option<&[Real]>,
) -> Result<(Real, Vec<FiberState>), String> {
    let mut t = 0.0;
    let mut states = Vec::with_capacity(units.len());
    for (i, ((u, l), r)) in units.iter().zip(lengths).zip(moment_arms).enumerate() {
        let guess = guesses.map(|g| g[i]);
        let s = u
            .equilibrium_near(*l, 0.0, guess)
            .map_err(|e| e.to_string())?;
        t += s.tendon_force * r;
        states.push(s);
    }
    Ok((t, states))
}

/// The last evaluation's equilibria: the slack lengths they were solved
/// for, and per measurement and muscle the fibre length and ∂lᴹ/∂lₛᵀ.
#[derive(Clone, Debug, Default)]
struct Warm {
    slack: Vec<Real>,
    fibres: Vec<Vec<[Real; 2]>>,
}

struct SlackProblem<'a> {
    units: Vec<HillMuscle>,
    parameters: &'a [Parameter],
    start: Vec<Real>,
    geometry: &'a Geometry,
    measured: Vec<Real>,
    weight: Real,
    /// The last evaluation's equilibria (warm starts for the next).
    warm: std::sync::Mutex<Warm>,
}

impl SlackProblem<'_> {
    /// Units with parameters `p` (muscle-major: p[i·np + k]).
    fn units_at(&self, p: &[Real]) -> Result<Vec<HillMuscle>, String> {
        let np = self.parameters.len();
        let mut units = self.units.clone();
        for (i, u) in units.iter_mut().enumerate() {
            for (k, par) in self.parameters.iter().enumerate() {
                let v = p[i * np + k];
                match par {
                    Parameter::TendonSlackLength => {
                        u.set_tendon_slack_length(v).map_err(|e| e.to_string())?
                    }
                    Parameter::MaxIsometricForce => {
                        if !(v.is_finite() && v > 0.0) {
                            return Err(format!("max isometric force must be positive, got {v} N"));
                        }
                        u.params.max_isometric_force = v;
                    }
                }
            }
        }
        Ok(units)
    }
}

impl Problem for SlackProblem<'_> {
    fn n_parameters(&self) -> usize {
        self.start.len()
    }
    fn n_residuals(&self) -> usize {
        self.measured.len() + self.start.len()
    }
    fn evaluate(
        &self,
        p: &[Real],
        r: &mut [Real],
        mut jacobian: Option<&mut Mat<Real>>,
    ) -> Result<(), String> {
        let units = self.units_at(p)?;
        let n_data = self.measured.len();
        let want_jacobian = jacobian.is_some();
        // each measurement on its own (rayon): the torque residual and,
        // when asked, its Jacobian row. The last evaluation's fibre lengths,
        // moved by their sensitivity to the slack-length change, start this
        // one's equilibria (one Newton step usually suffices)
        let warm = self.warm.lock().map(|w| w.clone()).unwrap_or_default();
        let slack: Vec<Real> = units.iter().map(|u| u.params.tendon_slack_length).collect();
        let rows: Vec<(Real, Vec<Real>, Vec<[Real; 2]>)> = (0..n_data)
            .into_par_iter()
            .map(|k| {
                let arms = &self.geometry.moment_arms[k];
                let guess: Option<Vec<Real>> = warm.fibres.get(k).map(|f| {
                    f.iter()
                        .enumerate()
                        .map(|(i, [lm, slope])| lm + slope * (slack[i] - warm.slack[i]))
                        .collect()
                });
                let (t, states) =
                    passive_torque_near(&units, &self.geometry.lengths[k], arms, guess.as_deref())?;
                let mut row = Vec::new();
                let mut fibres = Vec::with_capacity(units.len());
                for (i, (u, s)) in units.iter().zip(&states).enumerate() {
                    let [dforce, dfibre] = if want_jacobian {
                        u.slack_sensitivities(s, 0.0)
                    } else {
                        [0.0, 0.0]
                    };
                    fibres.push([s.fiber_length, dfibre]);
                    if want_jacobian {
                        for par in self.parameters {
                            let d = match par {
                                Parameter::TendonSlackLength => dforce,
                                Parameter::MaxIsometricForce if s.status == Status::Slack => 0.0,
                                Parameter::MaxIsometricForce => {
                                    s.tendon_force / u.params.max_isometric_force
                                }
                            };
                            row.push(arms[i] * d);
                        }
                    }
                }
                Ok((t - self.measured[k], row, fibres))
            })
            .collect::<Result<_, String>>()?;
        let mut next = Warm {
            slack,
            fibres: Vec::with_capacity(n_data),
        };
        for (k, (res, row, fibres)) in rows.into_iter().enumerate() {
            next.fibres.push(fibres);
            r[k] = res;
            if let Some(j) = jacobian.as_deref_mut() {
                for (c, v) in row.into_iter().enumerate() {
                    j[(k, c)] = v;
                }
            }
        }
        if let Ok(mut w) = self.warm.lock() {
            *w = next;
        }
        let sw = self.weight.sqrt();
        for (i, (v, v0)) in p.iter().zip(&self.start).enumerate() {
            r[n_data + i] = sw * (v - v0) / v0;
            if let Some(j) = jacobian.as_deref_mut() {
                for c in 0..p.len() {
                    j[(n_data + i, c)] = if c == i { sw / v0 } else { 0.0 };
                }
            }
        }
        Ok(())
    }
}

/// Fit `spec.parameters` of `spec.muscles` to passive torques `data`,
/// starting from the model's values.
pub fn fit_passive(
    model: &CompiledModel,
    data: &[TorqueMeasurement],
    spec: &FitSpec,
) -> Result<FitReport, SlackError> {
    let found = units(model, &spec.muscles)?;
    let indices: Vec<usize> = found.iter().map(|(m, _)| *m).collect();
    let geometry = geometry(model, data, &indices)?;
    let units: Vec<HillMuscle> = found.into_iter().map(|(_, u)| u).collect();
    fit_with_geometry(units, &geometry, data, spec)
}

/// The fit itself, given the units (in `spec.muscles` order) and their
/// path geometry at every measurement (from [`geometry`]).
pub fn fit_with_geometry(
    units: Vec<HillMuscle>,
    geometry: &Geometry,
    data: &[TorqueMeasurement],
    spec: &FitSpec,
) -> Result<FitReport, SlackError> {
    if spec.muscles.is_empty() || spec.parameters.is_empty() {
        return Err(SlackError::Input(
            "name at least one muscle and one parameter".into(),
        ));
    }
    let valid = spec.bound_factor > 0.0 && spec.bound_factor < 1.0 && spec.regularisation >= 0.0;
    if !valid {
        return Err(SlackError::Input(format!(
            "bound factor must lie in (0, 1) and the regularisation be >= 0, got {} and {}",
            spec.bound_factor, spec.regularisation
        )));
    }
    if units.len() != spec.muscles.len() || geometry.lengths.len() != data.len() {
        return Err(SlackError::Input(format!(
            "{} units for {} muscles, geometry of {} measurements for {}",
            units.len(),
            spec.muscles.len(),
            geometry.lengths.len(),
            data.len()
        )));
    }
    let start: Vec<Real> = units
        .iter()
        .flat_map(|u| {
            spec.parameters.iter().map(move |p| match p {
                Parameter::TendonSlackLength => u.params.tendon_slack_length,
                Parameter::MaxIsometricForce => u.params.max_isometric_force,
            })
        })
        .collect();
    let problem = SlackProblem {
        units,
        parameters: &spec.parameters,
        start: start.clone(),
        geometry,
        measured: data.iter().map(|d| d.torque).collect(),
        weight: spec.regularisation,
        warm: std::sync::Mutex::new(Warm::default()),
    };
    let lower: Vec<Real> = start.iter().map(|v| v * spec.bound_factor).collect();
    let upper: Vec<Real> = start.iter().map(|v| v / spec.bound_factor).collect();
    let fit = levenberg_marquardt(&problem, &start, &lower, &upper, &spec.options)?;
    // torque RMS from the sums of squares, less the regulariser's share
    // (zero at the start)
    let regulariser: Real = fit
        .parameters
        .iter()
        .zip(&start)
        .map(|(v, v0)| spec.regularisation * ((v - v0) / v0).powi(2))
        .sum();
    let n = data.len() as Real;
    let rms_start = (fit.initial_sum_of_squares / n).sqrt();
    let rms = ((fit.sum_of_squares - regulariser).max(0.0) / n).sqrt();
    let np = spec.parameters.len();
    let fitted = (0..start.len())
        .map(|k| Fitted {
            muscle: spec.muscles[k / np].clone(),
            parameter: spec.parameters[k % np],
            start: start[k],
            value: fit.parameters[k],
            change_percent: 100.0 * (fit.parameters[k] - start[k]) / start[k],
            standard_error: fit.standard_errors[k],
            at_bound: fit.at_bound[k],
        })
        .collect();
    Ok(FitReport {
        fitted,
        measurements: data.len(),
        rms_start,
        rms,
        iterations: fit.iterations,
        stop: fit.stop,
    })
}
