//! Compare a model with measurements as it is: every observation's
//! prediction and residual, RMSEs by channel, coordinate, muscle, trial
//! and condition, the worst observations, and the trends of the residuals
//! with each posture coordinate (where the model fails systematically).

use crate::measure::{Kind, MeasurementSet};
use crate::predict::{Evaluator, PredictError};
use crate::series;
use digitus_math::Real;
use digitus_model::Model;
use serde::Serialize;
use std::collections::BTreeMap;

/// The model's prediction [SI] of every unmasked observation, in order:
/// the static ones from the [`Evaluator`] (the model as it is, no
/// offsets), the joint angles of time-series trials by forward dynamics
/// ([`series::predict_trial`]).
pub fn predictions(model: &Model, set: &MeasurementSet) -> Result<Vec<Real>, PredictError> {
    let timed = |o: &crate::measure::Observation| {
        o.kind == Kind::JointAngle && set.trials[o.trial].motion.is_some()
    };
    let used: Vec<usize> = (0..set.observations.len())
        .filter(|&i| !set.observations[i].masked)
        .collect();
    let mut out = vec![Real::NAN; set.observations.len()];
    let mut still = set.clone();
    still.observations.retain(|o| !o.masked && !timed(o));
    if !still.observations.is_empty() {
        let ev = Evaluator::new(model)?;
        let design = ev.design(&still)?;
        let c = ev.contributions(&design, &vec![0.0; design.offset_coordinates.len()])?;
        let rows = used.iter().filter(|&&i| !timed(&set.observations[i]));
        for (&i, p) in rows.zip(&c.model) {
            out[i] = *p;
        }
    }
    if used.iter().any(|&i| timed(&set.observations[i])) {
        let compiled = model
            .compile()
            .map_err(|e| PredictError::Model(e.to_string()))?;
        for (t, trial) in set.trials.iter().enumerate() {
            if trial.motion.is_some() {
                for (i, p) in series::predict_trial(&compiled, set, t)? {
                    out[i] = p;
                }
            }
        }
    }
    Ok(used.iter().map(|&i| out[i]).collect())
}

/// Each observation's measured speed [deg/s] if it is a sample of a time
/// series: θ̇ᵢ ≈ (θᵢ₊₁ − θᵢ₋₁)/(tᵢ₊₁ − tᵢ₋₁) over its trial's samples of
/// the same coordinate in time order (one-sided at the ends).
fn speeds(set: &MeasurementSet) -> Vec<Option<Real>> {
    let mut out = vec![None; set.observations.len()];
    let mut series: BTreeMap<(usize, &str), Vec<usize>> = BTreeMap::new();
    for (i, o) in set.observations.iter().enumerate() {
        if let (Some(_), Some(c)) = (o.time, &o.coordinate)
            && o.kind == Kind::JointAngle
        {
            series.entry((o.trial, c.as_str())).or_default().push(i);
        }
    }
    for idx in series.values_mut() {
        let time = |i: usize| set.observations[i].time.unwrap_or(0.0);
        idx.sort_by(|&a, &b| time(a).total_cmp(&time(b)));
        if idx.len() < 2 {
            continue;
        }
        for k in 0..idx.len() {
            let (a, b) = (idx[k.saturating_sub(1)], idx[(k + 1).min(idx.len() - 1)]);
            let dt = time(b) - time(a);
            if dt > 0.0 {
                let dq = set.observations[b].value - set.observations[a].value;
                out[idx[k]] = Some((dq / dt).to_degrees());
            }
        }
    }
    out
}

/// One observation against the model.
#[derive(Clone, Debug, Serialize)]
pub struct Point {
    /// Kind.
    pub kind: Kind,
    /// Trial id.
    pub trial: String,
    /// Muscle, if any.
    pub muscle: Option<String>,
    /// Coordinate.
    pub coordinate: String,
    /// Posture [deg] of the listed coordinates.
    pub posture_deg: BTreeMap<String, Real>,
    /// Measured, in the kind's report unit (mm, N m).
    pub measured: Real,
    /// Predicted, report unit.
    pub predicted: Real,
    /// Measured − predicted, report unit.
    pub residual: Real,
    /// Residual over the noise SD (NaN if no SD is given).
    pub residual_over_sd: Real,
    /// A time series' measured speed at the sample [deg/s] (central
    /// differences of its coordinate's samples in the trial, one-sided at
    /// the ends); `None` for a static observation.
    pub velocity_deg_s: Option<Real>,
    /// Where it comes from.
    pub file: String,
    /// Line.
    pub line: usize,
}

/// RMSE of a subset.
#[derive(Clone, Debug, Serialize)]
pub struct Rmse {
    /// What the subset is (e.g. `coordinate mcp2_flex`).
    pub subset: String,
    /// Kind of its observations.
    pub kind: Kind,
    /// RMSE in the kind's report unit.
    pub rmse: Real,
    /// Mean residual (bias), report unit.
    pub bias: Real,
    /// RMS of residual over SD.
    pub rmse_over_sd: Real,
    /// Observations.
    pub n: usize,
}

/// A systematic trend: the residuals' correlation with a coordinate.
#[derive(Clone, Debug, Serialize)]
pub struct Trend {
    /// Kind of the residuals.
    pub kind: Kind,
    /// The coordinate whose angle they follow.
    pub coordinate: String,
    /// Pearson correlation of residual and angle.
    pub correlation: Real,
    /// Least-squares slope [report unit per degree].
    pub slope_per_deg: Real,
    /// Observations.
    pub n: usize,
}

/// The comparison.
#[derive(Clone, Debug, Serialize)]
pub struct Comparison {
    /// Every observation.
    pub points: Vec<Point>,
    /// RMSE per kind (overall per channel).
    pub by_kind: Vec<Rmse>,
    /// RMSE per (kind, coordinate), (kind, muscle), trial and condition.
    pub by_subset: Vec<Rmse>,
    /// The worst observations (largest |residual / SD|, else |residual|).
    pub worst: Vec<Point>,
    /// Trends, strongest first (|r| ≥ 0.3 with at least 8 observations).
    pub trends: Vec<Trend>,
}

/// Compare `model` with `set` as it is (no parameter fitted).
pub fn compare(model: &Model, set: &MeasurementSet) -> Result<Comparison, PredictError> {
    let predicted = predictions(model, set)?;
    let speeds = speeds(set);
    let observations: Vec<_> = (0..set.observations.len())
        .filter(|&i| !set.observations[i].masked)
        .map(|i| (i, &set.observations[i]))
        .collect();
    let points: Vec<Point> = observations
        .iter()
        .zip(&predicted)
        .map(|((i, o), p)| {
            let measured = o.kind.to_report(o.value);
            let predicted = o.kind.to_report(*p);
            let residual = measured - predicted;
            Point {
                kind: o.kind,
                trial: set.trials[o.trial].id.clone(),
                muscle: o.muscle.clone(),
                coordinate: o.coordinate.clone().unwrap_or_default(),
                posture_deg: o
                    .posture
                    .iter()
                    .map(|(k, v)| (k.clone(), v.to_degrees()))
                    .collect(),
                measured,
                predicted,
                residual,
                residual_over_sd: o.sd.map_or(Real::NAN, |sd| (o.value - p) / sd),
                velocity_deg_s: speeds[*i],
                file: o.file.clone(),
                line: o.line,
            }
        })
        .collect();
    let mut groups: BTreeMap<(String, Kind), Vec<usize>> = BTreeMap::new();
    let mut kinds: BTreeMap<Kind, Vec<usize>> = BTreeMap::new();
    for (i, p) in points.iter().enumerate() {
        kinds.entry(p.kind).or_default().push(i);
        let mut add = |label: String| groups.entry((label, p.kind)).or_default().push(i);
        add(format!("coordinate {}", p.coordinate));
        if let Some(m) = &p.muscle {
            add(format!("muscle {m}"));
        }
        add(format!("trial {}", p.trial));
        if let Some(t) = set.trials.iter().find(|t| t.id == p.trial) {
            for (k, v) in &t.conditions {
                add(format!("{k} = {v}"));
            }
        }
    }
    let rmse = |label: String, kind: Kind, idx: &[usize]| {
        let n = idx.len().max(1) as Real;
        Rmse {
            subset: label,
            kind,
            rmse: (idx
                .iter()
                .map(|&i| points[i].residual.powi(2))
                .sum::<Real>()
                / n)
                .sqrt(),
            bias: idx.iter().map(|&i| points[i].residual).sum::<Real>() / n,
            rmse_over_sd: (idx
                .iter()
                .map(|&i| points[i].residual_over_sd.powi(2))
                .sum::<Real>()
                / n)
                .sqrt(),
            n: idx.len(),
        }
    };
    let by_kind = kinds
        .iter()
        .map(|(k, idx)| rmse(format!("all {}", k.name()), *k, idx))
        .collect();
    let mut by_subset: Vec<Rmse> = groups
        .iter()
        .map(|((label, kind), idx)| rmse(label.clone(), *kind, idx))
        .collect();
    by_subset.sort_by(|a, b| {
        b.rmse_over_sd
            .total_cmp(&a.rmse_over_sd)
            .then(b.rmse.total_cmp(&a.rmse))
    });
    let mut worst = points.clone();
    let key = |p: &Point| {
        if p.residual_over_sd.is_finite() {
            p.residual_over_sd.abs()
        } else {
            p.residual.abs()
        }
    };
    worst.sort_by(|a, b| key(b).total_cmp(&key(a)));
    worst.truncate(10);
    let mut trends = Vec::new();
    for (kind, idx) in &kinds {
        let mut coords: Vec<&String> = idx
            .iter()
            .flat_map(|&i| points[i].posture_deg.keys())
            .collect();
        coords.sort();
        coords.dedup();
        for c in coords {
            let xy: Vec<(Real, Real)> = idx
                .iter()
                .filter_map(|&i| {
                    points[i]
                        .posture_deg
                        .get(c)
                        .map(|x| (*x, points[i].residual))
                })
                .collect();
            if xy.len() < 8 {
                continue;
            }
            let n = xy.len() as Real;
            let (mx, my) = (
                xy.iter().map(|p| p.0).sum::<Real>() / n,
                xy.iter().map(|p| p.1).sum::<Real>() / n,
            );
            let sxy: Real = xy.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
            let sxx: Real = xy.iter().map(|p| (p.0 - mx).powi(2)).sum();
            let syy: Real = xy.iter().map(|p| (p.1 - my).powi(2)).sum();
            if sxx <= 0.0 || syy <= 0.0 {
                continue;
            }
            let r = sxy / (sxx * syy).sqrt();
            if r.abs() >= 0.3 {
                trends.push(Trend {
                    kind: *kind,
                    coordinate: c.clone(),
                    correlation: r,
                    slope_per_deg: sxy / sxx,
                    n: xy.len(),
                });
            }
        }
    }
    trends.sort_by(|a, b| b.correlation.abs().total_cmp(&a.correlation.abs()));
    Ok(Comparison {
        points,
        by_kind,
        by_subset,
        worst,
        trends,
    })
}
