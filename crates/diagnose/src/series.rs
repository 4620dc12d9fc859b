//! Joint-angle time series predicted by forward dynamics.
//!
//! A time-series trial ([`TrialMotion`]) is simulated as it was measured:
//! its prescribed coordinates follow their samples (a cubic spline through
//! them), its free coordinates start at their first samples at rest and
//! move under the model's forces (gravity from the trial's forearm
//! orientation, the passive joint structures, the muscles' passive forces
//! at static equilibrium), every other coordinate is held at the model's
//! default. The predictions are the free coordinates at the sample times
//! (digitus-sim's ESDIRK integrator, relative tolerance [`TOLERANCE`]).

use crate::measure::{Kind, MeasurementSet, TrialMotion};
use crate::predict::PredictError;
use digitus_math::Real;
use digitus_model::{CompiledModel, ForearmOrientation, Gravity};
use digitus_sim::system::{Motion, MotionSystem, MuscleStates};
use digitus_sim::trajectory::{Piece, Trajectory};
use digitus_sim::{AbsoluteTolerance, OdeOptions, integrate};

/// Relative tolerance of the integration: 1e-7, two orders below a
/// goniometer's 0.5° over a 1 rad swing.
pub const TOLERANCE: Real = 1e-7;

/// The predicted value [rad] of every unmasked joint-angle observation of
/// trial `trial` of `set`: (observation index, angle).
pub fn predict_trial(
    model: &CompiledModel,
    set: &MeasurementSet,
    trial: usize,
) -> Result<Vec<(usize, Real)>, PredictError> {
    let t = &set.trials[trial];
    let Some(motion) = &t.motion else {
        return Err(PredictError::Model(format!(
            "trial '{}' has no motion file: it is not a time series",
            t.id
        )));
    };
    let rows: Vec<usize> = (0..set.observations.len())
        .filter(|&i| {
            let o = &set.observations[i];
            o.trial == trial && o.kind == Kind::JointAngle && !o.masked
        })
        .collect();
    let first = rows.first().map(|&i| &set.observations[i]);
    let unknown = |message: String| PredictError::Unknown {
        file: first.map_or(motion.file.clone(), |o| o.file.clone()),
        line: first.map_or(0, |o| o.line),
        message,
    };
    let Some(first) = first else {
        return Ok(Vec::new());
    };
    // the sample times (every free coordinate has every sample) and the
    // prescribed coordinates' values at them
    let mut times: Vec<Real> = rows
        .iter()
        .filter(|&&i| set.observations[i].coordinate == first.coordinate)
        .filter_map(|&i| set.observations[i].time)
        .collect();
    times.sort_by(Real::total_cmp);
    times.dedup();
    if times.len() < 2 {
        return Err(unknown(format!(
            "trial '{}': a time series needs at least two samples",
            t.id
        )));
    }
    let t0 = times[0];
    let relative: Vec<Real> = times.iter().map(|x| x - t0).collect();
    let sample = |i: usize| -> Result<usize, PredictError> {
        let o = &set.observations[i];
        o.time
            .and_then(|x| times.iter().position(|y| *y == x))
            .ok_or_else(|| unknown(format!("observation at line {} has no sample time", o.line)))
    };
    let sk = &model.skeleton;
    let index = |name: &str| {
        sk.coordinate(name)
            .ok_or_else(|| unknown(format!("unknown coordinate '{name}'")))
    };
    let motion_of = |m: &TrialMotion| -> Result<Vec<(usize, Motion)>, PredictError> {
        let mut out = Vec::new();
        for name in &m.prescribed {
            let c = index(name)?;
            let mut values = vec![Real::NAN; times.len()];
            for &i in &rows {
                let o = &set.observations[i];
                if let Some((_, v)) = o.posture.iter().find(|(n, _)| n == name) {
                    values[sample(i)?] = *v;
                }
            }
            if values.iter().any(|v| !v.is_finite()) {
                return Err(unknown(format!(
                    "prescribed coordinate '{name}' lacks a sample"
                )));
            }
            let piece = Piece::Spline {
                times: relative.clone(),
                values: values.clone(),
            };
            let tr = Trajectory::new(values[0], &[piece], 0.0)
                .map_err(|e| unknown(format!("prescribed '{name}': {e}")))?;
            out.push((c.index(), Motion::Prescribed(tr)));
        }
        for name in &m.free {
            out.push((index(name)?.index(), Motion::Free));
        }
        Ok(out)
    };
    let given = motion_of(motion)?;
    let mut model = model.clone();
    if let Some(f) = t.forearm.as_deref().and_then(ForearmOrientation::parse) {
        model.gravity = Gravity::Forearm(f).vector();
    }
    let sk = &model.skeleton;
    let default = sk.default_q();
    let mut motions = Vec::new();
    let mut free = Vec::new();
    for k in 0..sk.n_coordinates() {
        let c = digitus_body::CoordinateIndex(k);
        if sk.is_coupled(c) {
            continue;
        }
        let m = match given.iter().find(|(g, _)| *g == k) {
            Some((_, m)) => m.clone(),
            None => Motion::Locked(default[k]),
        };
        if matches!(m, Motion::Free) {
            free.push(k);
        }
        motions.push((c, m));
    }
    let system = MotionSystem::new(&model, motions, &MuscleStates::Equilibrium)
        .map_err(|e| unknown(format!("trial '{}': {e}", t.id)))?;
    // the free coordinates' first samples, at rest
    let mut y0 = vec![0.0; 2 * free.len()];
    for (f, &k) in free.iter().enumerate() {
        let name = &sk.coordinates()[k].name;
        let start = rows.iter().find(|&&i| {
            let o = &set.observations[i];
            o.coordinate.as_deref() == Some(name.as_str()) && o.time == Some(t0)
        });
        y0[f] = match start {
            Some(&i) => set.observations[i].value,
            None => {
                return Err(unknown(format!(
                    "free coordinate '{name}' has no sample at the start ({t0} s)"
                )));
            }
        };
    }
    let options = OdeOptions {
        relative_tolerance: TOLERANCE,
        absolute_tolerance: AbsoluteTolerance::Uniform(TOLERANCE * 1e-2),
        ..OdeOptions::default()
    };
    let sol = integrate(&system, &y0, &relative, &options, None)
        .map_err(|e| unknown(format!("trial '{}': the simulation failed: {e}", t.id)))?;
    let mut out = Vec::with_capacity(rows.len());
    for &i in &rows {
        let o = &set.observations[i];
        let name = o.coordinate.as_deref().unwrap_or_default();
        let f = free
            .iter()
            .position(|&k| sk.coordinates()[k].name == name)
            .ok_or_else(|| unknown(format!("'{name}' is not a free coordinate of the trial")))?;
        out.push((i, sol.states[sample(i)?][f]));
    }
    Ok(out)
}
