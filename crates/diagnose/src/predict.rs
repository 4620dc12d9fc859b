//! Predictions of observations by a model, split into the contributions
//! of its mechanisms.
//!
//! Passive and joint torques are sums of generalised forces at rest,
//! `τ_c(q) = Σ_m a_m F_m,c(q)`, one term per mechanism m at amplitude a_m
//! (1 = nominal): gravity `F = −b(q, 0, g)` (the bias force of inverse
//! dynamics at rest), the intrinsic passive joint structures and the
//! muscles' passive forces through their moment arms (each from the model
//! with only that mechanism on), the skin webs in closed form. Moment arms
//! are the model's, `r = −∂L/∂q`, with the switches as linear blends
//! around it: `r(a) = r_model + Σ_m (a_m − a_m,model) (r_m,on − r_m,off)`,
//! and the segments' size error as a common scale `(1 + s) r`.
//!
//! Postures are the observations' `q.<coordinate>` columns (others at the
//! model's defaults) plus the fitted joint-angle offsets δ: every
//! prediction is taken at `q + δ`.

use crate::measure::{Kind, MeasurementSet};
use crate::mechanisms::SKIN_STIFFNESS;
use crate::series::{self, SeriesTrials};
use digitus_math::Real;
use digitus_model::{CompiledModel, Model, MuscleGeometry};
use digitus_model::{ForearmOrientation, Gravity, MechanismKind, MusclePassive};
use digitus_muscle::HillMuscle;
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::Arc;

/// Errors of prediction.
#[derive(Debug, thiserror::Error)]
pub enum PredictError {
    /// An observation names something the model does not have.
    #[error("{file}:{line}: {message}")]
    Unknown {
        /// Measurement file.
        file: String,
        /// Line.
        line: usize,
        /// What is unknown and what the model has.
        message: String,
    },
    /// The model cannot be built or evaluated.
    #[error("{0}")]
    Model(String),
}

/// The mechanisms a prediction is split into, in column order.
pub const MECHANISMS: [&str; 8] = [
    "gravity",
    "intrinsic_passive",
    "muscle_passive",
    "skin_ligaments",
    "wrapping",
    "lumbrical_origin",
    "segment_scaling",
    "joint_damping",
];

/// Index of a mechanism in [`MECHANISMS`].
pub fn column(name: &str) -> Option<usize> {
    MECHANISMS.iter().position(|m| *m == name)
}

/// One observation resolved against the model.
#[derive(Clone, Debug)]
struct Row {
    kind: Kind,
    coordinate: usize,
    muscle: Option<usize>,
    posture: usize,
    /// A joint angle of a time series (predicted by simulation, not at its
    /// posture's shape).
    series: bool,
}

/// A measurement set resolved against a model: coordinate and muscle
/// indices, the distinct postures.
#[derive(Clone, Debug)]
pub struct Design {
    rows: Vec<Row>,
    /// Distinct postures [rad] with their forearm orientation and the
    /// coordinates they list (only those get the offsets: the others sit
    /// at the model's defaults, not measured).
    postures: Vec<(Vec<Real>, Option<ForearmOrientation>, Vec<usize>)>,
    /// The distinct joint-angle states of the postures: postures that
    /// differ only in their forearm orientation share one, since nothing
    /// but gravity depends on the orientation. Everything else (the
    /// passive forces, the muscle geometry) is computed once per shape, and
    /// gravity once per posture at the shape's poses.
    shapes: Vec<Shape>,
    /// Each posture's shape (index in `shapes`).
    shape_of: Vec<usize>,
    /// Coordinates the postures list: those that get offsets; then, past
    /// the model's coordinates (index n + k), the k-th start of a time
    /// series' free coordinate (its first sample's error).
    pub offset_coordinates: Vec<usize>,
    /// The model restricted to the passive forces of the muscles that
    /// cross a coordinate whose torque is observed, compiled once with the
    /// model's tendon slack lengths: its paths give their geometry, which
    /// does not depend on the slack lengths (shared, not copied, by the
    /// design's copies at other slack lengths).
    muscle_passive: Option<Arc<CompiledModel>>,
    /// Those muscles' Hill units with the tendon slack lengths scaled by
    /// `slack`: (muscle index, unit, its mechanism's torque scale), in the
    /// model's order.
    passive_units: Vec<(usize, HillMuscle, Real)>,
    /// The slack-length scale of `passive_units`.
    pub slack: Real,
    torque_coordinates: Vec<usize>,
    /// Their names.
    pub offset_names: Vec<String>,
    /// The time-series trials (simulated), if any.
    series: Option<SeriesTrials>,
    /// The amplitudes (per mechanism of [`MECHANISMS`]) the time series are
    /// linearised at: their contributions are the simulation there and its
    /// derivatives, `ŷ(a) ≈ ŷ(a*) + Σ_m (a_m − a*_m) ∂ŷ/∂a_m`. The model's
    /// own amplitudes to begin with; a fit moves it to its result
    /// ([`Evaluator::set_series_point`]).
    pub series_at: Vec<Real>,
}

/// One joint-angle state of a design's postures.
#[derive(Clone, Debug)]
struct Shape {
    /// Angles as measured [rad] and the coordinates listed (that get the
    /// offsets), as in its postures.
    q: Vec<Real>,
    listed: Vec<usize>,
    /// Its postures with torque observations (gravity is computed for
    /// these, each in its forearm orientation).
    torque_postures: Vec<usize>,
    /// The muscles whose moment arms are observed at one of its postures.
    muscles: Vec<usize>,
}

impl Design {
    /// Number of observations.
    pub fn len(&self) -> usize {
        self.rows.len()
    }
    /// True if there are none.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }
    /// Each observation's angle of coordinate `c` as measured [rad] (the
    /// model default where the posture does not list it).
    pub fn row_angles(&self, c: usize) -> Vec<Real> {
        self.rows
            .iter()
            .map(|r| self.postures[r.posture].0[c])
            .collect()
    }
    /// Each observation's coordinate (index).
    pub fn row_coordinates(&self) -> Vec<usize> {
        self.rows.iter().map(|r| r.coordinate).collect()
    }
    /// True if it has time-series rows (predicted by simulation).
    pub fn has_series(&self) -> bool {
        self.series.is_some()
    }
    /// Offsets (one per [`Self::offset_coordinates`], rad) as (coordinate,
    /// δ) pairs, as the simulations take them.
    /// Per offset: whether it is a time series' start (a trial's own
    /// initial state, not a joint's calibration).
    pub fn starts(&self) -> Vec<bool> {
        let starts: Vec<usize> = self
            .series
            .iter()
            .flat_map(SeriesTrials::start_indices)
            .collect();
        self.offset_coordinates
            .iter()
            .map(|c| starts.contains(c))
            .collect()
    }

    fn shifts(&self, offsets: &[Real]) -> Vec<(usize, Real)> {
        self.offset_coordinates
            .iter()
            .copied()
            .zip(offsets.iter().copied())
            .collect()
    }
}

/// Every observation's prediction split by mechanism.
#[derive(Clone, Debug)]
pub struct Contributions {
    /// The model as it is (its own mechanisms at nominal).
    pub model: Vec<Real>,
    /// Per mechanism of [`MECHANISMS`]: ∂prediction/∂amplitude.
    pub columns: Vec<Vec<Real>>,
}

/// A model prepared for predictions: variants with one mechanism each.
pub struct Evaluator {
    model: CompiledModel,
    /// Only the intrinsic passive mechanisms on (those the model has).
    intrinsic: Option<CompiledModel>,
    /// Only the muscles' passive forces on (every muscle with a Hill
    /// model), not compiled: each design restricts it to its muscles.
    muscle_passive: Option<Model>,
    /// Wrapping switched the other way.
    wrap_switched: Option<CompiledModel>,
    /// Amplitudes of the model as it is, per mechanism of [`MECHANISMS`].
    pub present: [Real; MECHANISMS.len()],
    /// Which mechanisms this model can compute.
    pub available: [bool; MECHANISMS.len()],
    gravity_on: bool,
    skin: Vec<[usize; 2]>,
    abd_sign: Vec<Real>,
    /// The model as given, for the time series' simulations.
    base: Model,
}

/// The library mechanism (of [`MECHANISMS`]) a model mechanism of kind
/// `k` is part of: every passive joint structure (bushings, exponential
/// and linear springs, range limits) is `intrinsic_passive`, but linear
/// springs without stiffness are pure viscous dampers, `joint_damping`.
/// Couplings are kinematics, none of them.
pub fn library_name(k: &MechanismKind) -> Option<&'static str> {
    match k {
        MechanismKind::Gravity(_) => Some("gravity"),
        MechanismKind::JointViscoelastic(springs)
            if springs.iter().all(|s| s.stiffness == 0.0)
                && springs.iter().any(|s| s.damping > 0.0) =>
        {
            Some("joint_damping")
        }
        MechanismKind::Bushing(_)
        | MechanismKind::JointExponential(_)
        | MechanismKind::JointViscoelastic(_)
        | MechanismKind::CoordinateLimit(_) => Some("intrinsic_passive"),
        MechanismKind::MusclePassive(_) => Some("muscle_passive"),
        MechanismKind::Wrapping(_) => Some("wrapping"),
        MechanismKind::CoordinateCoupling(_) => None,
    }
}

fn intrinsic_kind(k: &MechanismKind) -> bool {
    library_name(k) == Some("intrinsic_passive")
}

/// A variant of `model` with only the mechanisms `keep` accepts among the
/// force mechanisms (couplings and wrapping as they are), or `None` if
/// none is accepted.
fn only(model: &Model, keep: &dyn Fn(&MechanismKind) -> bool) -> Option<Model> {
    let mut m = model.clone();
    let mut any = false;
    for x in &mut m.mechanisms {
        match x.kind {
            MechanismKind::CoordinateCoupling(_) | MechanismKind::Wrapping(_) => {}
            ref k => {
                x.enabled = keep(k);
                any |= x.enabled;
            }
        }
    }
    any.then_some(m)
}

impl Evaluator {
    /// Prepare `model`: compile it and its one-mechanism variants.
    pub fn new(model: &Model) -> Result<Self, PredictError> {
        let err = |e: digitus_model::ModelError| PredictError::Model(e.to_string());
        let compiled = model.compile().map_err(err)?;
        let enabled = |f: &dyn Fn(&MechanismKind) -> bool| {
            model.mechanisms.iter().any(|m| m.enabled && f(&m.kind))
        };
        let has = |f: &dyn Fn(&MechanismKind) -> bool| model.mechanisms.iter().any(|m| f(&m.kind));
        let gravity_on = enabled(&|k| library_name(k) == Some("gravity"));
        let intrinsic = only(model, &|k| intrinsic_kind(k))
            .map(|m| m.compile())
            .transpose()
            .map_err(err)?;
        // the muscles' passive forces: the model's mechanism, or one for
        // every muscle with a Hill model
        let mut with_passive = model.clone();
        if !has(&|k| matches!(k, MechanismKind::MusclePassive(_))) {
            with_passive.mechanisms.push(digitus_model::Mechanism {
                name: "muscle_passive".into(),
                enabled: true,
                kind: MechanismKind::MusclePassive(MusclePassive::all_muscles()),
            });
        }
        let any_hill = model.muscles.iter().any(|m| m.hill.is_some());
        let muscle_passive = if any_hill {
            only(
                &with_passive,
                &|k| matches!(k, MechanismKind::MusclePassive(p) if p.length_dependent),
            )
        } else {
            None
        };
        let wrapping = model
            .mechanisms
            .iter()
            .find(|m| matches!(m.kind, MechanismKind::Wrapping(_)));
        let wrap_switched = match wrapping {
            Some(w) => {
                let mut m = model.clone();
                m.set_enabled(&w.name.clone(), !w.enabled).map_err(err)?;
                Some(m.compile().map_err(err)?)
            }
            None => None,
        };
        let wrap_on = wrapping.is_none_or(|w| w.enabled) && !model.obstacles.is_empty();
        let lumbricals = model.muscles.iter().any(|m| m.origin_on.is_some());
        // skin webs between adjacent fingers' MCP abduction (radial
        // positive: digitus' mcp4/5 abduct ulnar)
        let sk = &compiled.skeleton;
        let abd: Vec<Option<usize>> = (2..=5)
            .map(|n| sk.coordinate(&format!("mcp{n}_abd")).map(|c| c.index()))
            .collect();
        let mut skin = Vec::new();
        for w in abd.windows(2) {
            if let [Some(a), Some(b)] = w {
                skin.push([*a, *b]);
            }
        }
        let mut abd_sign = vec![0.0; sk.n_coordinates()];
        for (k, c) in abd.iter().enumerate() {
            if let Some(c) = c {
                abd_sign[*c] = if k < 2 { 1.0 } else { -1.0 };
            }
        }
        let intrinsic_on = enabled(&|k| intrinsic_kind(k));
        let damping = |k: &MechanismKind| library_name(k) == Some("joint_damping");
        let damping_on = enabled(&damping);
        let passive_on =
            enabled(&|k| matches!(k, MechanismKind::MusclePassive(p) if p.length_dependent));
        let flag = |b: bool| if b { 1.0 } else { 0.0 };
        Ok(Self {
            present: [
                flag(gravity_on),
                flag(intrinsic_on),
                flag(passive_on),
                0.0,
                flag(wrap_on),
                flag(lumbricals),
                0.0,
                flag(damping_on),
            ],
            available: [
                true,
                intrinsic.is_some(),
                muscle_passive.is_some(),
                !skin.is_empty(),
                wrap_switched.is_some(),
                lumbricals,
                true,
                has(&damping),
            ],
            model: compiled,
            intrinsic,
            muscle_passive,
            wrap_switched,
            gravity_on,
            skin,
            abd_sign,
            base: model.clone(),
        })
    }

    /// Add mechanism `name` to the model being predicted (at nominal
    /// amplitude; a fit then frees it). An error if this model cannot
    /// compute it.
    pub fn include(&mut self, name: &str) -> Result<(), PredictError> {
        let m = column(name).filter(|&m| self.available[m]).ok_or_else(|| {
            let can: Vec<&str> = (0..MECHANISMS.len())
                .filter(|&m| self.available[m])
                .map(|m| MECHANISMS[m])
                .collect();
            PredictError::Model(format!(
                "cannot add '{name}' to this model: it can compute {}",
                can.join(", ")
            ))
        })?;
        self.present[m] = 1.0;
        Ok(())
    }

    /// Resolve a measurement set's names against the model.
    pub fn design(&self, set: &MeasurementSet) -> Result<Design, PredictError> {
        let sk = &self.model.skeleton;
        let names: Vec<&str> = sk.coordinates().iter().map(|c| c.name.as_str()).collect();
        let mut index: HashMap<Vec<u64>, usize> = HashMap::new();
        let mut postures = Vec::new();
        let mut rows = Vec::new();
        let mut offsets: Vec<usize> = Vec::new();
        let mut series_rows: HashMap<usize, usize> = HashMap::new();
        for (index_in_set, o) in set
            .observations
            .iter()
            .enumerate()
            .filter(|(_, o)| !o.masked)
        {
            let unknown = |message: String| PredictError::Unknown {
                file: o.file.clone(),
                line: o.line,
                message,
            };
            let coord_index = |name: &str| {
                sk.coordinate(name).map(|c| c.index()).ok_or_else(|| {
                    unknown(format!(
                        "unknown coordinate '{name}'{}",
                        digitus_model::suggestion(name, &names)
                    ))
                })
            };
            let coordinate = match &o.coordinate {
                Some(c) => coord_index(c)?,
                None => return Err(unknown("the observation names no coordinate".into())),
            };
            let muscle = match (&o.kind, &o.muscle) {
                (Kind::MomentArm | Kind::TendonExcursion, Some(m)) => {
                    Some(self.model.muscle(m).map_err(unknown)?)
                }
                (Kind::MomentArm | Kind::TendonExcursion, None) => {
                    return Err(unknown("a moment arm needs a muscle".into()));
                }
                (Kind::PassiveTorque | Kind::JointTorque, _) => None,
                (Kind::JointAngle, _) if set.trials[o.trial].motion.is_some() => None,
                (k, _) => {
                    return Err(unknown(format!(
                        "'{}' observations are not predicted yet (moment_arm and passive_torque are)",
                        k.name()
                    )));
                }
            };
            let mut q = sk.default_q();
            let mut listed = Vec::with_capacity(o.posture.len());
            for (name, v) in &o.posture {
                let c = coord_index(name)?;
                q[c] = *v;
                listed.push(c);
                if !offsets.contains(&c) {
                    offsets.push(c);
                }
            }
            listed.sort();
            let forearm = set.trials[o.trial]
                .forearm
                .as_deref()
                .map(|f| {
                    ForearmOrientation::parse(f).ok_or_else(|| {
                        unknown(format!(
                            "trial '{}': forearm '{f}' is not pronated, supinated or neutral",
                            set.trials[o.trial].id
                        ))
                    })
                })
                .transpose()?;
            let mut key: Vec<u64> = q.iter().map(|v| v.to_bits()).collect();
            key.push(forearm.map_or(9, |f| f as u64));
            key.extend(listed.iter().map(|&c| c as u64));
            let p = *index.entry(key).or_insert_with(|| {
                postures.push((q.clone(), forearm, listed));
                postures.len() - 1
            });
            let series = o.kind == Kind::JointAngle;
            if series {
                series_rows.insert(index_in_set, rows.len());
            }
            rows.push(Row {
                kind: o.kind,
                coordinate,
                muscle,
                posture: p,
                series,
            });
        }
        offsets.sort();
        let mut torque_coordinates: Vec<usize> = rows
            .iter()
            .filter(|r| r.muscle.is_none() && !r.series)
            .map(|r| r.coordinate)
            .collect();
        torque_coordinates.sort();
        torque_coordinates.dedup();
        let (shapes, shape_of) = shapes(&rows, &postures);
        // each time series' free coordinates' starts: offsets of their own
        // (indices past the coordinates')
        let mut offset_names: Vec<String> = offsets.iter().map(|&c| names[c].to_string()).collect();
        let first_start = sk.n_coordinates();
        let mut start_names = Vec::new();
        let series = SeriesTrials::new(
            &self.base,
            &self.model,
            set,
            &series_rows,
            &self.available,
            first_start,
            &mut start_names,
        )?;
        offsets.extend((0..start_names.len()).map(|k| first_start + k));
        offset_names.extend(start_names);
        let mut design = Design {
            rows,
            postures,
            shapes,
            shape_of,
            offset_names,
            offset_coordinates: offsets,
            muscle_passive: None,
            passive_units: Vec::new(),
            slack: 1.0,
            torque_coordinates,
            series,
            series_at: self.present.to_vec(),
        };
        design.muscle_passive = self.passive_variant(&design)?.map(Arc::new);
        self.set_slack(&mut design, 1.0)?;
        Ok(design)
    }

    /// The model with only the passive forces of the muscles that cross a
    /// coordinate whose torque `design` observes, compiled (`None` if the
    /// model has no passive muscle forces or no such muscle).
    fn passive_variant(&self, design: &Design) -> Result<Option<CompiledModel>, PredictError> {
        let Some(template) = &self.muscle_passive else {
            return Ok(None);
        };
        if design.torque_coordinates.is_empty() {
            return Ok(None);
        }
        let crossing: Vec<String> = (0..self.model.muscles.len())
            .filter(|&m| {
                self.model
                    .crossed_coordinates(m)
                    .iter()
                    .any(|c| design.torque_coordinates.contains(&c.index()))
            })
            .map(|m| self.model.muscles[m].name.clone())
            .collect();
        if crossing.is_empty() {
            return Ok(None);
        }
        let mut variant = template.clone();
        for x in &mut variant.mechanisms {
            if let MechanismKind::MusclePassive(p) = &mut x.kind {
                p.muscles.clone_from(&crossing);
            }
        }
        // without the other muscles, so that one pass over its muscles
        // (CompiledModel::muscles_geometry) evaluates these and no other,
        // a host's path once for itself and the muscles on its tendon
        if let Some(restricted) = restricted(&variant, &crossing)
            && let Ok(cm) = restricted.compile()
        {
            return Ok(Some(cm));
        }
        variant
            .compile()
            .map(Some)
            .map_err(|e| PredictError::Model(e.to_string()))
    }

    /// Set `design`'s passive muscle forces to the tendon slack lengths
    /// scaled by `slack` (the mechanism's shape parameter): their Hill
    /// units are rebuilt, the compiled paths kept (the geometry does not
    /// depend on the slack lengths).
    pub fn set_slack(&self, design: &mut Design, slack: Real) -> Result<(), PredictError> {
        design.slack = slack;
        design.passive_units.clear();
        let Some(cm) = &design.muscle_passive else {
            return Ok(());
        };
        for (m, _, scale) in cm.passive_muscles() {
            let muscle = &cm.muscles[m];
            let mut hill = muscle.hill.clone().ok_or_else(|| {
                PredictError::Model(format!("muscle '{}' has no Hill model", muscle.name))
            })?;
            hill.tendon_slack_length *= slack;
            let unit = HillMuscle::new(&hill)
                .map_err(|e| PredictError::Model(format!("muscle '{}': {e}", muscle.name)))?;
            design.passive_units.push((m, unit, scale));
        }
        Ok(())
    }

    /// Gravity in the forearm frame for a trial held `forearm` [m/s²]: its
    /// orientation, else the model's own gravity, else palm down.
    fn gravity(&self, forearm: Option<ForearmOrientation>) -> digitus_math::Vec3 {
        match forearm {
            Some(f) => Gravity::Forearm(f).vector(),
            None if self.gravity_on => self.model.gravity,
            None => Gravity::Forearm(ForearmOrientation::Pronated).vector(),
        }
    }

    /// Every observation's contributions at the postures shifted by
    /// `offsets` (one per [`Design::offset_coordinates`], rad).
    pub fn contributions(
        &self,
        design: &Design,
        offsets: &[Real],
    ) -> Result<Contributions, PredictError> {
        self.evaluate(design, offsets).map(|(c, _)| c)
    }

    /// [`Self::contributions`] with the passive muscles' geometry they were
    /// computed from, for [`Self::reshape`].
    pub fn evaluate(
        &self,
        design: &Design,
        offsets: &[Real],
    ) -> Result<(Contributions, MuscleLengths), PredictError> {
        self.evaluate_only(design, offsets, &[true; MECHANISMS.len()])
    }

    /// [`Self::evaluate`] of the mechanisms `only` keeps (per mechanism of
    /// [`MECHANISMS`]): the others' columns are zeros and cost nothing
    /// (the moment arms of the model as it is are always computed). The
    /// model's own predictions are right when `only` keeps the mechanisms
    /// it has. For the offsets' derivatives, of which a fit needs only the
    /// columns of the model's mechanisms and of those it frees.
    pub fn evaluate_only(
        &self,
        design: &Design,
        offsets: &[Real],
        only: &[bool],
    ) -> Result<(Contributions, MuscleLengths), PredictError> {
        let keep = |m: usize| only.get(m).copied().unwrap_or(false);
        let only: [bool; MECHANISMS.len()] = std::array::from_fn(keep);
        let per_shape: Vec<Result<ShapeValues, String>> = design
            .shapes
            .par_iter()
            .map(|shape| {
                let mut q = shape.q.clone();
                for (c, d) in design.offset_coordinates.iter().zip(offsets) {
                    if shape.listed.contains(c) {
                        q[*c] += d;
                    }
                }
                self.at(design, shape, &q, &only)
            })
            .collect();
        let mut values: Vec<ShapeValues> = per_shape
            .into_iter()
            .collect::<Result<_, _>>()
            .map_err(PredictError::Model)?;
        let mut c = self.assemble(design, &values);
        let mut lengths = MuscleLengths {
            per_shape: values
                .iter_mut()
                .map(|v| std::mem::take(&mut v.passive))
                .collect(),
            series_slack: None,
        };
        if let Some(series) = &design.series {
            lengths.series_slack = self.simulate(design, series, offsets, &only, &mut c)?;
        }
        Ok((c, lengths))
    }

    /// The time-series rows' contributions into `c`: the simulation at the
    /// design's point [`Design::series_at`] and, by forward differences
    /// ([`series::AMPLITUDE_STEP`]), the columns of the simulated mechanisms
    /// `only` keeps or the point moves from the model's; the intercept
    /// `c.model` such that [`Self::predict`] gives the linearisation at the
    /// point. Returns the rows' derivatives in the slack scale (forward
    /// difference, [`series::SLACK_STEP`]) when the point has the passive
    /// muscle forces on: [`Self::reshape`] moves the rows along them.
    fn simulate(
        &self,
        design: &Design,
        series: &SeriesTrials,
        offsets: &[Real],
        only: &[bool; MECHANISMS.len()],
        c: &mut Contributions,
    ) -> Result<Option<SeriesSlack>, PredictError> {
        let point = &design.series_at;
        let shifts = design.shifts(offsets);
        let moved: Vec<usize> = series
            .columns
            .iter()
            .copied()
            .filter(|&m| only[m] || point[m] != self.present[m])
            .collect();
        let mp = column_of("muscle_passive");
        let slack_too = series.columns.contains(&mp) && point[mp] != 0.0;
        let mut points = vec![(point.clone(), design.slack)];
        for &m in &moved {
            let mut p = point.clone();
            p[m] += series::AMPLITUDE_STEP;
            points.push((p, design.slack));
        }
        if slack_too {
            points.push((point.clone(), design.slack + series::SLACK_STEP));
        }
        let values = series
            .predict(&points, &shifts)
            .map_err(PredictError::Model)?;
        let difference = |k: usize, step: Real| -> Vec<(usize, Real)> {
            values[k]
                .iter()
                .zip(&values[0])
                .map(|((row, v), (_, b))| (*row, (v - b) / step))
                .collect()
        };
        for (k, &m) in moved.iter().enumerate() {
            for (row, d) in difference(k + 1, series::AMPLITUDE_STEP) {
                c.columns[m][row] = d;
            }
        }
        for &(row, b) in &values[0] {
            c.model[row] = b - moved
                .iter()
                .map(|&m| (point[m] - self.present[m]) * c.columns[m][row])
                .sum::<Real>();
        }
        Ok(slack_too.then(|| SeriesSlack {
            slack: design.slack,
            derivatives: difference(values.len() - 1, series::SLACK_STEP),
        }))
    }

    /// The time-series rows' simulated values at `design`'s point and the
    /// offsets: (row, angle [rad]).
    pub fn series_predictions(
        &self,
        design: &Design,
        offsets: &[Real],
    ) -> Result<Vec<(usize, Real)>, PredictError> {
        let Some(series) = &design.series else {
            return Ok(Vec::new());
        };
        let shifts = design.shifts(offsets);
        let mut v = series
            .predict(&[(design.series_at.clone(), design.slack)], &shifts)
            .map_err(PredictError::Model)?;
        Ok(v.pop().unwrap_or_default())
    }

    /// Set the amplitudes `design`'s time series are linearised at (per
    /// mechanism of [`MECHANISMS`]).
    pub fn set_series_point(&self, design: &mut Design, a: &[Real]) {
        design.series_at = a.to_vec();
    }

    /// The contributions `c` (an evaluation of `design` at other slack
    /// lengths, with the geometry `lengths` it returned) at `design`'s
    /// slack lengths: only the passive muscle forces change, recomputed
    /// from the cached lengths and moment arms, without evaluating a path.
    pub fn reshape(
        &self,
        design: &Design,
        c: &Contributions,
        lengths: &MuscleLengths,
    ) -> Result<Contributions, PredictError> {
        let mp = column_of("muscle_passive");
        let mut out = c.clone();
        if let Some(s) = &lengths.series_slack {
            for (row, d) in &s.derivatives {
                out.model[*row] += (design.slack - s.slack) * d;
            }
        }
        if design.muscle_passive.is_none() || lengths.per_shape.len() != design.shapes.len() {
            return Ok(out);
        }
        let n_c = self.model.skeleton.n_coordinates();
        let torques: Vec<Option<Vec<Real>>> = design
            .shapes
            .iter()
            .zip(&lengths.per_shape)
            .map(|(shape, geometry)| {
                if shape.torque_postures.is_empty() {
                    return Ok(None);
                }
                if geometry.len() != design.passive_units.len() {
                    return Err(
                        "the evaluation to reshape left out the passive muscle forces".to_string(),
                    );
                }
                self.passive_muscle_torque(design, geometry, n_c).map(Some)
            })
            .collect::<Result<_, _>>()
            .map_err(PredictError::Model)?;
        let shape_of = &design.shape_of;
        for (i, r) in design.rows.iter().enumerate() {
            if r.muscle.is_some() || r.series {
                continue;
            }
            let Some(t) = &torques[shape_of[r.posture]] else {
                continue;
            };
            out.columns[mp][i] = t[r.coordinate];
            out.model[i] = (0..MECHANISMS.len())
                .map(|m| self.present[m] * out.columns[m][i])
                .sum();
        }
        Ok(out)
    }

    /// Every row's contributions from the values at the shapes.
    fn assemble(&self, design: &Design, values: &[ShapeValues]) -> Contributions {
        let n_m = MECHANISMS.len();
        let shape_of = &design.shape_of;
        let mut model = Vec::with_capacity(design.len());
        let mut columns = vec![Vec::with_capacity(design.len()); n_m];
        for r in &design.rows {
            let mut col = [0.0; MECHANISMS.len()];
            if r.series {
                // filled by the simulations
                model.push(0.0);
                for m in 0..n_m {
                    columns[m].push(0.0);
                }
                continue;
            }
            let v = &values[shape_of[r.posture]];
            match r.muscle {
                None => {
                    for (m, t) in v.torque.iter().enumerate() {
                        col[m] = t.as_ref().map_or(0.0, |t| t[r.coordinate]);
                    }
                    col[column_of("gravity")] = v
                        .gravity
                        .iter()
                        .find(|(p, _)| *p == r.posture)
                        .map_or(0.0, |(_, g)| g[r.coordinate]);
                    model.push((0..n_m).map(|m| self.present[m] * col[m]).sum());
                }
                Some(mu) => {
                    let a = &v.arms[v.muscles.iter().position(|x| *x == mu).unwrap_or(0)];
                    let r_model = a.model[r.coordinate];
                    let sign = |present: Real| if present > 0.0 { 1.0 } else { -1.0 };
                    // on minus off, whichever the model has
                    col[column_of("wrapping")] = a.wrap_switched.as_ref().map_or(0.0, |s| {
                        sign(self.present[column_of("wrapping")]) * (r_model - s[r.coordinate])
                    });
                    col[column_of("lumbrical_origin")] =
                        a.held.as_ref().map_or(0.0, |h| r_model - h[r.coordinate]);
                    col[column_of("segment_scaling")] = r_model;
                    model.push(r_model);
                }
            }
            for m in 0..n_m {
                columns[m].push(col[m]);
            }
        }
        Contributions { model, columns }
    }

    /// The passive muscle forces' generalised forces from their geometry
    /// (one length and moment arms per unit of `design`), each unit's
    /// tendon force at static equilibrium through its moment arms, times
    /// its mechanism's torque scale.
    fn passive_muscle_torque(
        &self,
        design: &Design,
        geometry: &[(Real, Vec<Real>)],
        n_coordinates: usize,
    ) -> Result<Vec<Real>, String> {
        let mut tau = vec![0.0; n_coordinates];
        for ((m, unit, scale), (length, arms)) in design.passive_units.iter().zip(geometry) {
            let s = unit
                .equilibrium(*length, 0.0)
                .map_err(|e| format!("muscle '{}': {e}", self.model.muscles[*m].name))?;
            for (t, r) in tau.iter_mut().zip(arms) {
                *t += scale * s.tendon_force * r;
            }
        }
        Ok(tau)
    }

    /// The values at one shape, its angles shifted to `q`, of the
    /// mechanisms `only` keeps.
    fn at(
        &self,
        design: &Design,
        shape: &Shape,
        q: &[Real],
        only: &[bool; MECHANISMS.len()],
    ) -> Result<ShapeValues, String> {
        let on = |name: &str| only[column_of(name)];
        let sk = &self.model.skeleton;
        let poses = sk.poses(q).map_err(|e| e.to_string())?;
        let zeros = vec![0.0; sk.n_coordinates()];
        let mut out = ShapeValues {
            torque: vec![None; MECHANISMS.len()],
            gravity: Vec::new(),
            passive: Vec::new(),
            muscles: shape.muscles.clone(),
            arms: Vec::new(),
        };
        if !shape.torque_postures.is_empty() {
            for &p in shape.torque_postures.iter().filter(|_| on("gravity")) {
                let g = self.gravity(design.postures[p].1);
                let b = sk
                    .bias_forces(&poses, &zeros, &g)
                    .map_err(|e| e.to_string())?;
                out.gravity.push((p, b.iter().map(|x| -x).collect()));
            }
            if let Some(cm) = self.intrinsic.as_ref().filter(|_| on("intrinsic_passive")) {
                out.torque[column_of("intrinsic_passive")] =
                    Some(cm.passive_forces(q, &zeros).map_err(|e| e.to_string())?);
            }
            if let Some(cm) = design
                .muscle_passive
                .as_ref()
                .filter(|_| on("muscle_passive"))
            {
                let mut all: Vec<Option<MuscleGeometry>> = cm
                    .muscles_geometry(&poses)
                    .map_err(|e| format!("the passive muscles' paths: {e}"))?
                    .into_iter()
                    .map(Some)
                    .collect();
                for (m, _, _) in &design.passive_units {
                    let g = all
                        .get_mut(*m)
                        .and_then(Option::take)
                        .ok_or_else(|| format!("muscle '{}': no path", cm.muscles[*m].name))?;
                    out.passive.push((g.length, g.moment_arms));
                }
                out.torque[column_of("muscle_passive")] =
                    Some(self.passive_muscle_torque(design, &out.passive, zeros.len())?);
            }
            if !self.skin.is_empty() && on("skin_ligaments") {
                let mut t = zeros.clone();
                for [a, b] in &self.skin {
                    // radial angles φ = sign q; spread s = φ_a − φ_b
                    let spread =
                        self.abd_sign[*a] * poses.q()[*a] - self.abd_sign[*b] * poses.q()[*b];
                    let f = SKIN_STIFFNESS * spread.max(0.0);
                    t[*a] -= self.abd_sign[*a] * f;
                    t[*b] += self.abd_sign[*b] * f;
                }
                out.torque[column_of("skin_ligaments")] = Some(t);
            }
        }
        for &m in &shape.muscles {
            let geo = |cm: &CompiledModel, held: bool| -> Result<Vec<Real>, String> {
                let poses = cm.skeleton.poses(q).map_err(|e| e.to_string())?;
                let g = if held {
                    cm.muscle_geometry_origin_held(&poses, m)
                } else {
                    cm.muscle_geometry(&poses, m)
                };
                g.map(|g| g.moment_arms).map_err(|e| e.to_string())
            };
            let held = self.model.muscles[m].origin_on.is_some();
            out.arms.push(Arms {
                model: geo(&self.model, false)?,
                wrap_switched: self
                    .wrap_switched
                    .as_ref()
                    .filter(|_| on("wrapping"))
                    .map(|cm| geo(cm, false))
                    .transpose()?,
                held: (held && on("lumbrical_origin"))
                    .then(|| geo(&self.model, true))
                    .transpose()?,
            });
        }
        Ok(out)
    }

    /// Predictions for amplitudes `a` (per mechanism of [`MECHANISMS`]):
    /// `model + Σ (a_m − present_m) column_m`.
    pub fn predict(&self, c: &Contributions, a: &[Real]) -> Vec<Real> {
        (0..c.model.len())
            .map(|i| {
                c.model[i]
                    + (0..MECHANISMS.len())
                        .map(|m| (a[m] - self.present[m]) * c.columns[m][i])
                        .sum::<Real>()
            })
            .collect()
    }
}

fn column_of(name: &str) -> usize {
    column(name).unwrap_or(0)
}

/// Values at one shape.
#[derive(Clone, Debug)]
struct ShapeValues {
    /// Generalised forces per mechanism but gravity.
    torque: Vec<Option<Vec<Real>>>,
    /// Gravity's per posture with torques: (posture, generalised forces).
    gravity: Vec<(usize, Vec<Real>)>,
    /// The passive units' lengths and moment arms.
    passive: Vec<(Real, Vec<Real>)>,
    muscles: Vec<usize>,
    arms: Vec<Arms>,
}

/// The passive muscles' geometry behind an evaluation
/// ([`Evaluator::evaluate`]): per shape of the design, each passive unit's
/// length [m] and moment arms [m] at the evaluation's offsets. Kept so
/// that another slack length ([`Evaluator::reshape`]) costs the units'
/// equilibria, not the paths (most of an evaluation's time).
#[derive(Clone, Debug, Default)]
pub struct MuscleLengths {
    per_shape: Vec<Vec<(Real, Vec<Real>)>>,
    /// The time-series rows' slack derivatives, where the passive muscle
    /// forces were on.
    series_slack: Option<SeriesSlack>,
}

/// The time-series rows' derivatives in the slack scale at `slack`:
/// (row, ∂ŷ/∂slack [rad]).
#[derive(Clone, Debug)]
struct SeriesSlack {
    slack: Real,
    derivatives: Vec<(usize, Real)>,
}

/// `variant` without the muscles other than `keep` and the hosts on whose
/// tendons they originate (`None` if a wrapping switch lists only
/// muscles left out: without them its list would mean every muscle).
pub(crate) fn restricted(variant: &Model, keep: &[String]) -> Option<Model> {
    let mut keep = keep.to_vec();
    loop {
        let hosts: Vec<String> = variant
            .muscles
            .iter()
            .filter(|m| keep.contains(&m.name))
            .filter_map(|m| m.origin_on.as_ref().map(|o| o.muscle.clone()))
            .filter(|h| !keep.contains(h))
            .collect();
        if hosts.is_empty() {
            break;
        }
        keep.extend(hosts);
    }
    let mut out = variant.clone();
    out.muscles.retain(|m| keep.contains(&m.name));
    for x in &mut out.mechanisms {
        if let MechanismKind::Wrapping(w) = &mut x.kind
            && !w.muscles.is_empty()
        {
            w.muscles.retain(|n| keep.contains(n));
            if w.muscles.is_empty() {
                return None;
            }
        }
    }
    Some(out)
}

/// The distinct joint-angle states of `postures` (equal angles and listed
/// coordinates), with the postures with torque rows and the muscles with
/// moment-arm rows of each, and each posture's shape ([`NO_SHAPE`] for
/// the postures of time-series rows only: those are simulated).
fn shapes(
    rows: &[Row],
    postures: &[(Vec<Real>, Option<ForearmOrientation>, Vec<usize>)],
) -> (Vec<Shape>, Vec<usize>) {
    let mut index: HashMap<(Vec<u64>, &[usize]), usize> = HashMap::new();
    let mut shapes: Vec<Shape> = Vec::new();
    let mut shape_of = Vec::with_capacity(postures.len());
    let mut statics = vec![false; postures.len()];
    for r in rows.iter().filter(|r| !r.series) {
        statics[r.posture] = true;
    }
    for (p, (q, _, listed)) in postures.iter().enumerate() {
        if !statics[p] {
            shape_of.push(NO_SHAPE);
            continue;
        }
        let key = (q.iter().map(|v| v.to_bits()).collect(), listed.as_slice());
        let k = *index.entry(key).or_insert_with(|| {
            shapes.push(Shape {
                q: q.clone(),
                listed: listed.clone(),
                torque_postures: Vec::new(),
                muscles: Vec::new(),
            });
            shapes.len() - 1
        });
        shape_of.push(k);
    }
    for r in rows.iter().filter(|r| !r.series) {
        let shape = &mut shapes[shape_of[r.posture]];
        if matches!(r.kind, Kind::PassiveTorque | Kind::JointTorque)
            && !shape.torque_postures.contains(&r.posture)
        {
            shape.torque_postures.push(r.posture);
        }
        if let Some(m) = r.muscle
            && !shape.muscles.contains(&m)
        {
            shape.muscles.push(m);
        }
    }
    (shapes, shape_of)
}

/// The shape of a posture only time-series rows have.
const NO_SHAPE: usize = usize::MAX;

/// Moment arms of one muscle at one posture [m], per coordinate.
#[derive(Clone, Debug)]
struct Arms {
    model: Vec<Real>,
    wrap_switched: Option<Vec<Real>>,
    held: Option<Vec<Real>>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synth::{Experiment, Noise, Spec, synthesize};

    /// The cached quantities give what a full evaluation gives: each
    /// mechanism evaluated alone, and the passive muscle forces at another
    /// slack length from the kept geometry.
    #[test]
    fn partial_and_reshaped_evaluations_match_full_ones() {
        let model = digitus_model::hand::default_hand();
        let spec = Spec {
            experiment: Experiment::grid(
                &["pronated", "supinated"],
                &[-40.0, 30.0],
                &["mcp2_flex"],
            ),
            hidden: Some("muscle_passive".into()),
            amplitude: Some(1.0),
            noise: Noise::default(),
            nuisance: false,
            seed: 1,
        };
        let (set, _) = synthesize(&model, &spec).unwrap_or_else(|e| panic!("{e}"));
        let ev = Evaluator::new(&model).unwrap_or_else(|e| panic!("{e}"));
        let mut design = ev.design(&set).unwrap_or_else(|e| panic!("{e}"));
        // the two orientations share their joint-angle states
        assert_eq!(design.shapes.len() * 2, design.postures.len());
        let offsets = vec![0.02; design.offset_coordinates.len()];
        let (full, lengths) = ev
            .evaluate(&design, &offsets)
            .unwrap_or_else(|e| panic!("{e}"));
        for m in 0..MECHANISMS.len() {
            let only: Vec<bool> = (0..MECHANISMS.len()).map(|k| k == m).collect();
            let (alone, _) = ev
                .evaluate_only(&design, &offsets, &only)
                .unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(alone.columns[m], full.columns[m], "{}", MECHANISMS[m]);
        }
        let passive = column_of("muscle_passive");
        assert!(full.columns[passive].iter().any(|v| *v != 0.0));
        ev.set_slack(&mut design, 1.03)
            .unwrap_or_else(|e| panic!("{e}"));
        let fresh = ev
            .contributions(&design, &offsets)
            .unwrap_or_else(|e| panic!("{e}"));
        let reshaped = ev
            .reshape(&design, &full, &lengths)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(reshaped.columns, fresh.columns);
        assert_eq!(reshaped.model, fresh.model);
        assert_ne!(fresh.columns[passive], full.columns[passive]);
    }
}
