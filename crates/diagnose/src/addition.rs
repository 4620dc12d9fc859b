//! Adding a mechanism to a model (`digitus fit --add`): switch it on, fit
//! its parameters together with the baseline's, give every fitted
//! parameter a confidence interval, and write the model with the fitted
//! values where the model file can hold them.
//!
//! The fit is the diagnosis' ([`Data::fitted`]): an amplitude per free
//! mechanism (1 = the model file's values), the passive muscle forces'
//! tendon slack scale when they are free, and a joint-angle offset per
//! measured coordinate with its 5° prior ([`OFFSET_PRIOR_SD`]).
//!
//! Confidence intervals are Gauss-Newton's at the fit: the Jacobian J of
//! the standardised predictions (amplitude columns exact, the offsets' and
//! the slack scale's by central differences), whitened by the noise model
//! estimated from the fit's residuals (a per-trial offset plus AR(1)
//! within a trial, [`score::estimate_noise`]), with the offsets' prior as
//! rows of their own; σ_k = √(s² [(JᵀJ)⁻¹]_kk) with s² = ‖r‖²/(m − n),
//! and the 95 % interval ±1.96 σ_k. A parameter whose interval is wider
//! than its mechanism's prior range (an offset: whose SD is nearly its
//! prior's) is reported as not determined by the data.

use crate::amplitudes::{self, Written};
use crate::diagnose::{Data, DiagnoseError, Fitted, OFFSET_PRIOR_SD, noise_model, trial_runs};
use crate::mechanisms;
use crate::predict::{Evaluator, MECHANISMS, column};
use crate::score;
use digitus_math::Real;
use digitus_model::Model;
use faer::Mat;
use serde::Serialize;

/// z of a two-sided 95 % interval.
const Z95: Real = 1.959_963_984_540_054;

/// Central-difference step of the offsets [rad]: 0.05°, the diagnosis'
/// forward-difference step.
const OFFSET_STEP: Real = 0.05 * std::f64::consts::PI / 180.0;

/// Central-difference step of the slack scale (dimensionless): 1e-4, a
/// fifth of the diagnosis' golden-section tolerance on it (5e-4), so the
/// derivative is taken within the fit's own resolution, and far above the
/// rounding of a tendon force.
const SLACK_STEP: Real = 1e-4;

/// One fitted parameter.
#[derive(Clone, Debug, Serialize)]
pub struct Estimate {
    /// Name: `<mechanism>.<parameter>` (the library's parameter names),
    /// `muscle_passive.slack_scale`, or `offset.<coordinate>`.
    pub parameter: String,
    /// Fitted value, in `unit`.
    pub value: Real,
    /// Standard error, in `unit` (infinite if the data do not determine it).
    pub standard_error: Real,
    /// 95 % confidence interval, in `unit`.
    pub ci95: [Real; 2],
    /// Unit (`1` for a scale, `deg` for an offset).
    pub unit: String,
    /// Whether the data determine it (its interval is narrower than its
    /// prior range).
    pub determined: bool,
    /// Where the written model holds it, or why it does not.
    pub written: String,
}

/// The result of adding a mechanism.
#[derive(Clone, Debug, Serialize)]
pub struct Addition {
    /// The mechanism added.
    pub mechanism: String,
    /// The mechanisms whose amplitudes were fitted.
    pub free: Vec<String>,
    /// The model as given, its own free parameters fitted.
    pub before: Fitted,
    /// With the mechanism added and fitted.
    pub after: Fitted,
    /// Every fitted parameter of `after`, with its interval.
    pub parameters: Vec<Estimate>,
    /// The model with the fitted values written in.
    #[serde(skip)]
    pub model: Model,
}

/// Add `mechanism` (a name of [`MECHANISMS`]) to `model`, fit it with the
/// baseline's free mechanisms (or exactly those `free` names, which must
/// include it) on `set`, write the fitted values into the model, and score
/// before and after on `folds` held-out folds of trial groups.
///
/// The fit is repeated on the written model until every written amplitude
/// is 1 to [`SETTLED`] (at most [`ROUNDS`] rounds): the check that the
/// written model is the fitted one (the offsets and the slack scale move
/// the linearisation a little between rounds). `after` is the last
/// round's fit.
pub fn add(
    model: &Model,
    set: &crate::measure::MeasurementSet,
    mechanism: &str,
    free: Option<&[String]>,
    folds: usize,
) -> Result<Addition, DiagnoseError> {
    let added = column(mechanism).ok_or_else(|| unknown(mechanism))?;
    let before_ev = Evaluator::new(model)?;
    let before_data = Data::new(&before_ev, set)?;
    let zero = vec![0.0; before_data.design.offset_coordinates.len()];
    let c0 = before_ev.contributions(&before_data.design, &zero)?;
    let base = before_data.base_free(&c0);
    let before = before_data.fitted(&base, folds)?;
    let mut probe = Evaluator::new(model)?;
    probe.include(mechanism)?;
    let free: Vec<usize> = match free {
        None => {
            let mut f = base.clone();
            if !f.contains(&added) {
                f.push(added);
            }
            f.sort();
            f
        }
        Some(names) => {
            let mut f = Vec::new();
            for n in names {
                let m = column(n).ok_or_else(|| unknown(n))?;
                if !probe.available[m] {
                    return Err(DiagnoseError::Data(format!(
                        "--free {n}: this model cannot compute '{n}'"
                    )));
                }
                if !f.contains(&m) {
                    f.push(m);
                }
            }
            if !f.contains(&added) {
                return Err(DiagnoseError::Data(format!(
                    "--free must include the added mechanism '{mechanism}'"
                )));
            }
            f.sort();
            f
        }
    };
    let mut current = model.clone();
    // the written factors so far, per mechanism column, and the slack scale
    let mut total = [1.0; MECHANISMS.len()];
    let mut total_slack = 1.0;
    for round in 0..ROUNDS {
        let mut ev = Evaluator::new(&current)?;
        ev.include(mechanism)?;
        let data = Data::new(&ev, set)?;
        let fit = data.fitted(&free, folds)?;
        let (next, written) = write_fitted(&current, &fit, &free)?;
        let settled = written
            .iter()
            .all(|w| w.factor.is_none_or(|f| (f - 1.0).abs() < SETTLED))
            && (fit.slack - 1.0).abs() < SETTLED;
        if round == 0 || !settled {
            for w in &written {
                if let Some(f) = w.factor {
                    total[w.column] *= f;
                }
            }
            total_slack *= fit.slack;
            current = next;
        }
        if (round > 0 && settled) || round + 1 == ROUNDS {
            let mut parameters = estimates(&data, &fit, &free, &total, total_slack)?;
            // the original model with the factors of every round at once
            let mut whole = fit.clone();
            for w in &written {
                if w.factor.is_some() {
                    whole.amplitudes[w.column] = total[w.column];
                }
            }
            whole.slack = total_slack;
            let (model_out, notes) = write_fitted(model, &whole, &free)?;
            for e in &mut parameters {
                let key = e.parameter.split('.').next().unwrap_or_default();
                if let Some(w) = notes.iter().find(|w| MECHANISMS[w.column] == key)
                    && e.written.is_empty()
                {
                    e.written.clone_from(&w.note);
                }
            }
            return Ok(Addition {
                mechanism: mechanism.to_string(),
                free: free.iter().map(|&m| MECHANISMS[m].to_string()).collect(),
                before,
                after: fit,
                parameters,
                model: model_out,
            });
        }
    }
    Err(DiagnoseError::Fit(format!("no fit in {ROUNDS} rounds")))
}

/// A written amplitude within this of 1 has settled (relative): 1e-3, a
/// twentieth of the passive-muscle amplitude's standard error on the
/// bundled example (0.019 of 1.45, docs/cli.md).
pub const SETTLED: Real = 1e-3;

/// Most rounds of fit-and-write.
pub const ROUNDS: usize = 5;

fn unknown(name: &str) -> DiagnoseError {
    DiagnoseError::Data(format!(
        "unknown mechanism '{name}': the fit can add {}",
        MECHANISMS.join(", ")
    ))
}

/// The library's parameter of mechanism column `m` (its first, the
/// amplitude or the quantity the amplitude scales) and the factor from
/// the fitted amplitude to it.
fn parameter_of(m: usize) -> (String, String, Real, [Real; 2]) {
    let name = MECHANISMS[m];
    match mechanisms::find(name).and_then(|x| x.parameters.first().cloned()) {
        // the fitted amplitude is a multiple of the nominal value, except
        // for a size error, which is fitted as itself
        Some(p) => {
            let factor = if p.nominal == 0.0 || name == "segment_scaling" {
                1.0
            } else {
                p.nominal
            };
            (
                format!("{name}.{}", p.name),
                p.unit.to_string(),
                factor,
                p.prior,
            )
        }
        None => (format!("{name}.amplitude"), "1".into(), 1.0, [0.0, 2.0]),
    }
}

/// The fit's parameters with their standard errors and intervals.
/// `total` and `total_slack` are the factors already written into the
/// model the fit started from: the values are reported relative to the
/// original model (amplitude × total).
fn estimates(
    data: &Data,
    fit: &Fitted,
    free: &[usize],
    total: &[Real],
    total_slack: Real,
) -> Result<Vec<Estimate>, DiagnoseError> {
    let ev = data.evaluator;
    let shaped = data.with_slack(fit.slack)?;
    let c = ev.contributions(&shaped.design, &fit.offsets)?;
    let amplitudes: Vec<usize> = free
        .iter()
        .copied()
        .filter(|&m| c.columns[m].iter().any(|v| *v != 0.0))
        .collect();
    let slack_free = column("muscle_passive").is_some_and(|m| amplitudes.contains(&m));
    let n_off = fit.offsets.len();
    let rows = data.y.len();
    let predict_at = |d: &Data, offsets: &[Real]| -> Result<Vec<Real>, DiagnoseError> {
        Ok(ev.predict(&ev.contributions(&d.design, offsets)?, &fit.amplitudes))
    };
    // columns of ∂prediction/∂parameter [SI per unit]
    let mut columns: Vec<Vec<Real>> = amplitudes.iter().map(|&m| c.columns[m].clone()).collect();
    if slack_free {
        let up = data.with_slack(fit.slack + SLACK_STEP)?;
        let down = data.with_slack(fit.slack - SLACK_STEP)?;
        let (pu, pd) = (
            predict_at(&up, &fit.offsets)?,
            predict_at(&down, &fit.offsets)?,
        );
        columns.push(difference(&pu, &pd, 2.0 * SLACK_STEP));
    }
    for k in 0..n_off {
        let mut o = fit.offsets.clone();
        o[k] += OFFSET_STEP;
        let pu = predict_at(&shaped, &o)?;
        o[k] -= 2.0 * OFFSET_STEP;
        let pd = predict_at(&shaped, &o)?;
        columns.push(difference(&pu, &pd, 2.0 * OFFSET_STEP));
    }
    let n = columns.len();
    // standardised residuals in trial order, whitened by the noise model
    let runs = trial_runs(&data.trial);
    let order: Vec<usize> = runs.iter().flatten().copied().collect();
    let e: Vec<Real> = order
        .iter()
        .map(|&i| (data.y[i] - fit.predictions[i]) / data.sigma[i])
        .collect();
    let mut start = 0;
    let by_trial: Vec<Vec<Real>> = runs
        .iter()
        .map(|r| {
            let v = e[start..start + r.len()].to_vec();
            start += r.len();
            v
        })
        .collect();
    let noise = noise_model(&by_trial);
    let lengths: Vec<usize> = runs.iter().map(|r| r.len()).collect();
    let whitener = score::whiten(&noise, &lengths);
    let ew = whitener.apply(&e);
    let j_raw = Mat::from_fn(rows, n, |i, k| columns[k][order[i]] / data.sigma[order[i]]);
    let jw = whitener.apply_columns(j_raw.as_ref());
    // the offsets' prior rows
    let m = rows + n_off;
    let first_offset = n - n_off;
    let j = Mat::from_fn(m, n, |i, k| {
        if i < rows {
            jw[(i, k)]
        } else if k == first_offset + (i - rows) {
            1.0 / OFFSET_PRIOR_SD
        } else {
            0.0
        }
    });
    let rss: Real = ew.iter().map(|x| x * x).sum::<Real>()
        + fit
            .offsets
            .iter()
            .map(|d| (d / OFFSET_PRIOR_SD).powi(2))
            .sum::<Real>();
    let se = digitus_fit::standard_errors(&j, rss, m, n);
    let mut out = Vec::with_capacity(n);
    for (k, &mech) in amplitudes.iter().enumerate() {
        let (parameter, unit, factor, prior) = parameter_of(mech);
        let value = fit.amplitudes[mech] * factor * total[mech];
        let s = se[k] * factor * total[mech];
        out.push(estimate(
            parameter,
            value,
            s,
            unit,
            2.0 * Z95 * s < prior[1] - prior[0],
        ));
    }
    if slack_free {
        let range = crate::diagnose::SLACK_RANGE;
        let s = se[amplitudes.len()] * total_slack;
        out.push(estimate(
            "muscle_passive.slack_scale".into(),
            fit.slack * total_slack,
            s,
            "1".into(),
            2.0 * Z95 * s < range[1] - range[0],
        ));
    }
    // free mechanisms these observations do not see at all
    for &mech in free.iter().filter(|m| !amplitudes.contains(m)) {
        let (parameter, unit, factor, _) = parameter_of(mech);
        let value = fit.amplitudes[mech] * factor * total[mech];
        out.push(estimate(parameter, value, Real::INFINITY, unit, false));
    }
    let names = &data.design.offset_names;
    for k in 0..n_off {
        let s = se[first_offset + k];
        let mut e = estimate(
            format!("offset.{}", names[k]),
            fit.offsets[k].to_degrees(),
            s.to_degrees(),
            "deg".into(),
            s < 0.9 * OFFSET_PRIOR_SD,
        );
        e.written = "not written (the measurement's calibration)".into();
        out.push(e);
    }
    Ok(out)
}

fn difference(up: &[Real], down: &[Real], h: Real) -> Vec<Real> {
    up.iter().zip(down).map(|(u, d)| (u - d) / h).collect()
}

fn estimate(parameter: String, value: Real, se: Real, unit: String, narrow: bool) -> Estimate {
    let determined = se.is_finite() && narrow;
    Estimate {
        parameter,
        value,
        standard_error: se,
        ci95: [value - Z95 * se, value + Z95 * se],
        unit,
        determined,
        written: String::new(),
    }
}

/// `model` with the fitted amplitudes of the mechanisms `free` (columns of
/// [`MECHANISMS`]) and the slack scale written in, and per mechanism what
/// was written ([`amplitudes::with_amplitudes`]).
pub fn write_fitted(
    model: &Model,
    fit: &Fitted,
    free: &[usize],
) -> Result<(Model, Vec<Written>), DiagnoseError> {
    amplitudes::with_amplitudes(model, &fit.amplitudes, fit.slack, free)
}
