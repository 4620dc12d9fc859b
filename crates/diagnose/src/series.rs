//! Joint-angle time series predicted by forward dynamics.
//!
//! A time-series trial ([`TrialMotion`]) is simulated as it was measured:
//! its prescribed coordinates follow their samples (a cubic spline through
//! them), its free coordinates start at their first samples at rest and
//! move under the model's forces (gravity from the trial's forearm
//! orientation if the model has gravity on, the passive joint structures,
//! the muscles' passive forces at static equilibrium), every other
//! coordinate is held at the model's
//! default. The predictions are the free coordinates at the sample times
//! (digitus-sim's ESDIRK integrator, relative tolerance [`TOLERANCE`]).

use crate::measure::{Kind, MeasurementSet, TrialMotion};
use crate::predict::PredictError;
use digitus_math::Real;
use digitus_model::{CompiledModel, ForearmOrientation, Gravity, MechanismKind, Model};
use digitus_sim::system::{Motion, MotionSystem, MuscleStates};
use digitus_sim::trajectory::{Piece, Trajectory};
use digitus_sim::{AbsoluteTolerance, OdeOptions, integrate};
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

/// Relative tolerance of the integration: 1e-6, four orders below a
/// goniometer's 0.5° over a 1 rad swing (the diagnosis' differences in
/// the amplitudes, steps of [`AMPLITUDE_STEP`], see errors of 2e-5 rad per
/// unit amplitude at most).
pub const TOLERANCE: Real = 1e-6;

/// The predicted value [rad] of every unmasked joint-angle observation of
/// trial `trial` of `set`: (observation index, angle).
pub fn predict_trial(
    model: &CompiledModel,
    set: &MeasurementSet,
    trial: usize,
) -> Result<Vec<(usize, Real)>, PredictError> {
    predict_shifted(model, set, trial, &[])
}

/// [`predict_trial`] with joint-angle offsets: (coordinate index, δ [rad])
/// pairs. A prescribed coordinate's shifts its inputs (the true angle
/// being the measured one plus δ, the diagnosis' offsets); a free
/// coordinate's shifts its start from its first sample (that sample's
/// error, which a fit estimates per trial). Others are ignored.
pub fn predict_shifted(
    model: &CompiledModel,
    set: &MeasurementSet,
    trial: usize,
    offsets: &[(usize, Real)],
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
            let shift: Real = offsets
                .iter()
                .filter(|(k, _)| *k == c.index())
                .map(|(_, d)| d)
                .sum();
            let mut values = vec![Real::NAN; times.len()];
            for &i in &rows {
                let o = &set.observations[i];
                if let Some((_, v)) = o.posture.iter().find(|(n, _)| n == name) {
                    values[sample(i)?] = *v + shift;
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
    // the trial's forearm orientation turns the model's gravity (its
    // magnitude kept: none if the model has it off)
    let g = model.gravity.norm();
    if let Some(f) = t.forearm.as_deref().and_then(ForearmOrientation::parse)
        && g > 0.0
    {
        model.gravity = Gravity::Forearm(f).vector().normalize() * g;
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
        let shift: Real = offsets
            .iter()
            .filter(|(c, _)| *c == k)
            .map(|(_, d)| d)
            .sum();
        y0[f] = shift
            + match start {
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

/// The mechanisms of [`crate::predict::MECHANISMS`] whose amplitudes the
/// simulation of a time series varies: gravity (its vector scaled, the
/// segments' masses kept), the joints' intrinsic stiffness, the muscles'
/// passive forces, the joints' viscous damping, and a size error s (the
/// model scaled to a hand (1 + s) times as long and broad: segment
/// lengths, masses and inertias, muscle paths; for models with a subject).
/// The others (the skin webs, the wrapping and lumbrical switches) are not
/// simulated: their columns are zero on time-series rows.
pub const SIMULATED: [&str; 5] = [
    "gravity",
    "intrinsic_passive",
    "muscle_passive",
    "joint_damping",
    "segment_scaling",
];

/// Step of the amplitudes' forward differences on time series: 0.05 of
/// the nominal amplitude. The integration error ([`TOLERANCE`] relative,
/// about 1e-6 rad) over the step is about 2e-5 rad per unit amplitude, two
/// orders under a goniometer's 0.5° (8.7e-3 rad); the truncation error is
/// what the fit's re-linearisation at the fitted amplitudes removes.
pub const AMPLITUDE_STEP: Real = 0.05;

/// Step of the tendon slack scale's forward difference on time series:
/// 1e-3 (the slack search's resolution is 5e-4).
pub const SLACK_STEP: Real = 1e-3;

/// The time-series trials of a design, simulated at amplitude points with
/// a cache: the diagnosis evaluates the same point (amplitudes, slack
/// scale, the offsets of a trial's prescribed coordinates) many times over
/// (each offset's difference leaves the other trials' inputs as they were).
#[derive(Clone)]
pub(crate) struct SeriesTrials {
    /// The model the trials are simulated with: the evaluator's, its muscles
    /// restricted to those crossing a free coordinate.
    model: Arc<Model>,
    /// Which columns of [`crate::predict::MECHANISMS`] it can vary.
    pub(crate) columns: Vec<usize>,
    trials: Vec<SeriesTrial>,
    cache: Arc<Mutex<SimulationCache>>,
}

/// Simulated predictions by key (trial, slack scale, amplitudes, shifts as
/// bits).
type SimulationCache = HashMap<Vec<u64>, Arc<Vec<Real>>>;

impl std::fmt::Debug for SeriesTrials {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SeriesTrials")
            .field("trials", &self.trials.len())
            .field("columns", &self.columns)
            .finish_non_exhaustive()
    }
}

/// One time-series trial of a design.
#[derive(Clone)]
struct SeriesTrial {
    /// The trial alone (index 0), its joint-angle observations.
    set: Arc<MeasurementSet>,
    /// The design row of each of its observations' predictions, in the
    /// order [`predict_shifted`] gives them.
    rows: Vec<usize>,
    /// The coordinates it prescribes (their offsets shift its inputs).
    prescribed: Vec<usize>,
    /// Its free coordinates' starts: (the design's offset index, the
    /// coordinate) per free coordinate.
    starts: Vec<(usize, usize)>,
}

impl SeriesTrials {
    /// The offset indices (past the model's coordinates) of the trials'
    /// starts.
    pub(crate) fn start_indices(&self) -> impl Iterator<Item = usize> + '_ {
        self.trials
            .iter()
            .flat_map(|t| t.starts.iter().map(|&(k, _)| k))
    }

    /// The time-series trials of `set` whose observations are the design
    /// rows `row_of` gives (observation index → row), simulated with
    /// `model` restricted to the muscles crossing their free coordinates;
    /// `available` the columns the model can compute. Each trial's free
    /// coordinates' starts get offsets of their own, numbered from
    /// `first_start` on; their names are pushed to `start_names`.
    pub(crate) fn new(
        model: &Model,
        compiled: &CompiledModel,
        set: &MeasurementSet,
        row_of: &HashMap<usize, usize>,
        available: &[bool],
        first_start: usize,
        start_names: &mut Vec<String>,
    ) -> Result<Option<Self>, PredictError> {
        let sk = &compiled.skeleton;
        let mut trials = Vec::new();
        let mut free_coordinates = Vec::new();
        for (t, trial) in set.trials.iter().enumerate() {
            let Some(motion) = &trial.motion else {
                continue;
            };
            let observations: Vec<usize> = (0..set.observations.len())
                .filter(|i| row_of.contains_key(i) && set.observations[*i].trial == t)
                .collect();
            if observations.is_empty() {
                continue;
            }
            let alone = MeasurementSet {
                trials: vec![trial.clone()],
                observations: observations
                    .iter()
                    .map(|&i| {
                        let mut o = set.observations[i].clone();
                        o.trial = 0;
                        o
                    })
                    .collect(),
                channels: Vec::new(),
                name: set.name.clone(),
                description: String::new(),
                source: String::new(),
                dir: set.dir.clone(),
            };
            let index = |name: &String| {
                sk.coordinate(name).map(|c| c.index()).ok_or_else(|| {
                    PredictError::Model(format!(
                        "trial '{}': unknown coordinate '{name}'",
                        trial.id
                    ))
                })
            };
            let prescribed = motion
                .prescribed
                .iter()
                .map(index)
                .collect::<Result<_, _>>()?;
            let mut starts = Vec::new();
            for f in &motion.free {
                let c = index(f)?;
                free_coordinates.push(c);
                starts.push((first_start + start_names.len(), c));
                start_names.push(format!("{f}.start[{}]", trial.id));
            }
            // the predictions come in observation order
            trials.push(SeriesTrial {
                set: Arc::new(alone),
                rows: observations.iter().map(|i| row_of[i]).collect(),
                prescribed,
                starts,
            });
        }
        if trials.is_empty() {
            return Ok(None);
        }
        // only the muscles that cross a free coordinate pull on it
        let crossing: Vec<String> = (0..compiled.muscles.len())
            .filter(|&m| {
                compiled
                    .crossed_coordinates(m)
                    .iter()
                    .any(|c| free_coordinates.contains(&c.index()))
            })
            .map(|m| compiled.muscles[m].name.clone())
            .collect();
        let mut restricted =
            crate::predict::restricted(model, &crossing).unwrap_or_else(|| model.clone());
        for x in &mut restricted.mechanisms {
            if let MechanismKind::MusclePassive(p) = &mut x.kind {
                p.muscles.clone_from(&crossing);
            }
        }
        let size = crate::predict::column("segment_scaling");
        let columns = SIMULATED
            .iter()
            .filter_map(|n| crate::predict::column(n))
            .filter(|&m| available[m] && (Some(m) != size || model.subject.is_some()))
            .collect();
        Ok(Some(Self {
            model: Arc::new(restricted),
            columns,
            trials,
            cache: Arc::default(),
        }))
    }

    /// The simulation model at amplitudes `a` (per mechanism of
    /// [`crate::predict::MECHANISMS`]; 1 = the model file's values) and
    /// slack scale `slack`.
    fn compiled_at(&self, a: &[Real], slack: Real) -> Result<CompiledModel, String> {
        let gravity = crate::predict::column("gravity").unwrap_or(0);
        let size = crate::predict::column("segment_scaling").unwrap_or(0);
        let elements: Vec<usize> = self
            .columns
            .iter()
            .copied()
            .filter(|&m| m != gravity && m != size)
            .collect();
        let (mut model, _) = crate::amplitudes::with_amplitudes(&self.model, a, slack, &elements)
            .map_err(|e| e.to_string())?;
        if let Some(s) = model.subject
            && self.columns.contains(&size)
            && a[size] != 0.0
        {
            let k = 1.0 + a[size];
            let subject = digitus_model::Subject::new(s.hand_length * k, s.hand_breadth * k)
                .map_err(|e| e.to_string())?;
            model = digitus_model::scale_model(&model, subject).map_err(|e| e.to_string())?;
        }
        let mut compiled = model.compile().map_err(|e| e.to_string())?;
        // gravity: its vector × a (palm down where the model has it off);
        // the trial's forearm orientation turns it
        if self.columns.contains(&gravity) {
            let g = compiled.gravity;
            let direction = if g.norm() > 0.0 {
                g
            } else {
                Gravity::Forearm(ForearmOrientation::Pronated).vector()
            };
            compiled.gravity = direction * a[gravity];
        }
        Ok(compiled)
    }

    /// The design rows' predictions [rad] at each of `points` (amplitudes,
    /// slack scale), the offsets `offsets` ((coordinate, δ) pairs) applied:
    /// per point, (row, value) pairs. Trials run in parallel.
    pub(crate) fn predict(
        &self,
        points: &[(Vec<Real>, Real)],
        offsets: &[(usize, Real)],
    ) -> Result<Vec<Vec<(usize, Real)>>, String> {
        let jobs: Vec<(usize, usize)> = (0..points.len())
            .flat_map(|p| (0..self.trials.len()).map(move |t| (p, t)))
            .collect();
        let values: Vec<Result<Arc<Vec<Real>>, String>> = jobs
            .par_iter()
            .map(|&(p, t)| self.trial_at(t, &points[p].0, points[p].1, offsets))
            .collect();
        let mut out = vec![Vec::new(); points.len()];
        for (&(p, t), v) in jobs.iter().zip(values) {
            let v = v?;
            out[p].extend(self.trials[t].rows.iter().copied().zip(v.iter().copied()));
        }
        Ok(out)
    }

    /// Trial `t`'s predictions at a point, from the cache if it was
    /// simulated there.
    fn trial_at(
        &self,
        t: usize,
        a: &[Real],
        slack: Real,
        offsets: &[(usize, Real)],
    ) -> Result<Arc<Vec<Real>>, String> {
        let trial = &self.trials[t];
        let mut shifts: Vec<(usize, Real)> = offsets
            .iter()
            .copied()
            .filter(|(c, _)| trial.prescribed.contains(c))
            .collect();
        for &(k, c) in &trial.starts {
            if let Some(&(_, d)) = offsets.iter().find(|(o, _)| *o == k) {
                shifts.push((c, d));
            }
        }
        let mut key = vec![t as u64, slack.to_bits()];
        key.extend(self.columns.iter().map(|&m| a[m].to_bits()));
        key.extend(shifts.iter().flat_map(|(c, d)| [*c as u64, d.to_bits()]));
        if let Some(v) = self.cache.lock().ok().and_then(|c| c.get(&key).cloned()) {
            return Ok(v);
        }
        let compiled = self.compiled_at(a, slack)?;

        let p = predict_shifted(&compiled, &trial.set, 0, &shifts).map_err(|e| e.to_string())?;
        let v = Arc::new(p.into_iter().map(|(_, v)| v).collect::<Vec<_>>());
        if let Ok(mut c) = self.cache.lock() {
            c.insert(key, v.clone());
        }
        Ok(v)
    }
}
