//! Measurement sets: a folder with a manifest `measurements.toml` and
//! long-format CSV files of observations (the format: docs/measurements.md).
//!
//! Everything in memory is SI: lengths [m], torques [N m], angles [rad],
//! forces [N], times [s]. Files may use other units (mm, N mm, deg); [`read`]
//! converts on the way in and [`write`] converts back, choosing per row a
//! unit in which the value round-trips exactly.
//!
//! A channel's file format follows its extension: `.csv` (or anything but
//! `.sto`/`.mot`) is the long CSV read here; a `.sto`/`.mot` channel is a
//! time-series trial's motion file (OpenSim Storage): the trial names its
//! prescribed and free coordinates, and every sample of a free coordinate
//! is a joint-angle [`Observation`] with its `time` [s] and the prescribed
//! coordinates' values as its posture (read and written, one motion file
//! per trial).

use std::collections::{BTreeMap, HashMap, HashSet};
use std::fmt;
use std::path::{Component, Path, PathBuf};

use digitus_math::Real;
use serde::Deserialize;
use toml::Spanned;

/// The manifest's file name inside a measurement-set folder.
pub const MANIFEST: &str = "measurements.toml";

/// The accepted values of a trial's `forearm` (the orientation that sets
/// the direction of gravity).
pub const FOREARM: [&str; 3] = ["pronated", "supinated", "neutral"];

// ---------------------------------------------------------------------------
// Kinds and units
// ---------------------------------------------------------------------------

/// The kind of an observation.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// Moment arm r = −dL/dq of a muscle about a coordinate [m]; positive
    /// when the muscle shortens as the coordinate grows.
    MomentArm,
    /// Tendon (muscle–tendon path) excursion of a muscle [m].
    TendonExcursion,
    /// Generalised force of the passive structures about a coordinate [N m].
    PassiveTorque,
    /// Net (active + passive) generalised force about a coordinate [N m].
    JointTorque,
    /// Value of a joint coordinate [rad].
    JointAngle,
    /// Fingertip force (a component or the magnitude) [N].
    FingertipForce,
}

/// How a file unit converts to SI.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scale {
    One,
    Milli,
    Centi,
    Deg,
}

impl Scale {
    fn to_si(self, v: Real) -> Real {
        match self {
            Scale::One => v,
            // division by an exact integer: 12.5 mm is exactly the double
            // nearest 0.0125 m
            Scale::Milli => v / 1000.0,
            Scale::Centi => v / 100.0,
            Scale::Deg => v.to_radians(),
        }
    }

    fn of_si(self, si: Real) -> Real {
        match self {
            Scale::One => si,
            Scale::Milli => si * 1000.0,
            Scale::Centi => si * 100.0,
            Scale::Deg => si.to_degrees(),
        }
    }
}

impl Kind {
    /// All kinds, in declaration order.
    pub const ALL: [Kind; 6] = [
        Kind::MomentArm,
        Kind::TendonExcursion,
        Kind::PassiveTorque,
        Kind::JointTorque,
        Kind::JointAngle,
        Kind::FingertipForce,
    ];

    /// The name used in manifests and CSV files (`moment_arm`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Kind::MomentArm => "moment_arm",
            Kind::TendonExcursion => "tendon_excursion",
            Kind::PassiveTorque => "passive_torque",
            Kind::JointTorque => "joint_torque",
            Kind::JointAngle => "joint_angle",
            Kind::FingertipForce => "fingertip_force",
        }
    }

    /// The kind of a name (exact, as [`Kind::name`] writes it).
    pub fn parse(name: &str) -> Option<Kind> {
        Kind::ALL.into_iter().find(|k| k.name() == name.trim())
    }

    /// The SI unit values are stored in (`m`, `N m`, `rad`, `N`).
    pub fn si_unit(self) -> &'static str {
        match self {
            Kind::MomentArm | Kind::TendonExcursion => "m",
            Kind::PassiveTorque | Kind::JointTorque => "N m",
            Kind::JointAngle => "rad",
            Kind::FingertipForce => "N",
        }
    }

    /// The unit reports show values in (`mm`, `N m`, `deg`, `N`).
    pub fn report_unit(self) -> &'static str {
        match self {
            Kind::MomentArm | Kind::TendonExcursion => "mm",
            Kind::PassiveTorque | Kind::JointTorque => "N m",
            Kind::JointAngle => "deg",
            Kind::FingertipForce => "N",
        }
    }

    /// An SI value in [`Kind::report_unit`].
    pub fn to_report(self, si: Real) -> Real {
        match self {
            Kind::MomentArm | Kind::TendonExcursion => si * 1000.0,
            Kind::JointAngle => si.to_degrees(),
            _ => si,
        }
    }

    /// The canonical spellings of the units a file may use for this kind
    /// (aliases such as `Nm`, `N·m`, `degrees` are accepted too).
    pub fn units(self) -> &'static [&'static str] {
        match self {
            Kind::MomentArm | Kind::TendonExcursion => &["mm", "m", "cm"],
            Kind::PassiveTorque | Kind::JointTorque => &["N m", "N mm"],
            Kind::JointAngle => &["deg", "rad"],
            Kind::FingertipForce => &["N"],
        }
    }

    fn scale(self, unit: &str) -> Option<Scale> {
        let u = unit
            .trim()
            .replace(['·', '*', '⋅'], " ")
            .split_whitespace()
            .collect::<Vec<_>>()
            .join(" ");
        match self {
            Kind::MomentArm | Kind::TendonExcursion => match u.as_str() {
                "m" => Some(Scale::One),
                "mm" => Some(Scale::Milli),
                "cm" => Some(Scale::Centi),
                _ => None,
            },
            Kind::PassiveTorque | Kind::JointTorque => match u.as_str() {
                "N m" | "Nm" | "N.m" => Some(Scale::One),
                "N mm" | "Nmm" | "N.mm" => Some(Scale::Milli),
                _ => None,
            },
            Kind::JointAngle => match u.as_str() {
                "rad" | "radian" | "radians" => Some(Scale::One),
                "deg" | "degree" | "degrees" | "°" => Some(Scale::Deg),
                _ => None,
            },
            Kind::FingertipForce => (u == "N").then_some(Scale::One),
        }
    }

    /// Whether `unit` is a unit of this kind.
    pub fn accepts_unit(self, unit: &str) -> bool {
        self.scale(unit).is_some()
    }

    /// A value in `unit` converted to SI; `None` if the unit does not fit
    /// the kind.
    pub fn to_si(self, value: Real, unit: &str) -> Option<Real> {
        self.scale(unit).map(|s| s.to_si(value))
    }

    /// An SI value converted to `unit`; `None` if the unit does not fit the
    /// kind.
    pub fn to_unit(self, si: Real, unit: &str) -> Option<Real> {
        self.scale(unit).map(|s| s.of_si(si))
    }

    /// Whether an observation of this kind must name a muscle.
    pub fn needs_muscle(self) -> bool {
        matches!(self, Kind::MomentArm | Kind::TendonExcursion)
    }

    /// Whether an observation of this kind must name a coordinate.
    pub fn needs_coordinate(self) -> bool {
        matches!(
            self,
            Kind::MomentArm | Kind::PassiveTorque | Kind::JointTorque | Kind::JointAngle
        )
    }
}

impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

// ---------------------------------------------------------------------------
// The set
// ---------------------------------------------------------------------------

/// A measurement set: trials, the channels (kind, file, unit, noise) and the
/// observations, all values SI.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MeasurementSet {
    /// Short name (`[set] name`).
    pub name: String,
    /// Free text (`[set] description`).
    pub description: String,
    /// Where the data come from (`[set] source`), e.g. a paper or
    /// "synthetic (digitus synth), seed 7".
    pub source: String,
    /// The folder the set was read from (empty for a set built in memory).
    pub dir: PathBuf,
    /// The trials, in manifest order.
    pub trials: Vec<Trial>,
    /// The channels, in manifest order.
    pub channels: Vec<Channel>,
    /// The observations, file by file (in the order the channels first name
    /// their files), each file's in row order.
    pub observations: Vec<Observation>,
}

/// A trial: one experimental condition (a posture sweep at one wrist angle
/// and forearm orientation, say).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Trial {
    /// Unique id, referred to by the CSV `trial` column.
    pub id: String,
    /// The group; whole groups are held out in validation and resampled in
    /// bootstraps. Defaults to the id.
    pub group: String,
    /// Forearm orientation for gravity: one of [`FOREARM`]; `None` = not
    /// given (the model's default).
    pub forearm: Option<String>,
    /// Named conditions (free-form; numbers are kept as their text, e.g.
    /// `wrist_deg = -30` gives `"-30"`).
    pub conditions: BTreeMap<String, String>,
    /// A time-series trial's motion: its file and which coordinates are
    /// inputs and which move freely (`None` for a static trial).
    pub motion: Option<TrialMotion>,
}

/// The motion of a time-series trial (a tenodesis trial: the wrist moved by
/// the experimenter, the relaxed fingers free).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct TrialMotion {
    /// The `.sto`/`.mot` file (relative to the set's folder) holding the
    /// coordinates over time.
    pub file: String,
    /// Coordinates that follow the file (the trial's inputs).
    pub prescribed: Vec<String>,
    /// Coordinates that move freely (their columns are the observations;
    /// the first sample is the initial state).
    pub free: Vec<String>,
}

/// A channel: one kind of observation in one file, with its unit and noise.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Channel {
    /// The kind of its observations.
    pub kind: Kind,
    /// The file, relative to the set's folder.
    pub file: String,
    /// The unit of the values in the file (e.g. `mm`), as written.
    pub unit: String,
    /// Noise standard deviation, SI; `None` = to be estimated.
    pub sd: Option<Real>,
}

/// One observation.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Observation {
    /// What was observed.
    pub kind: Kind,
    /// Index into [`MeasurementSet::trials`].
    pub trial: usize,
    /// The muscle, where the kind has one (moment arm, excursion).
    pub muscle: Option<String>,
    /// The joint coordinate the value belongs to (the torque's, the moment
    /// arm's, the angle's).
    pub coordinate: Option<String>,
    /// The value, SI ([`Kind::si_unit`]).
    pub value: Real,
    /// Noise SD, SI: the row's, else the channel's; `None` = to be estimated.
    pub sd: Option<Real>,
    /// Sample time [s], for time series.
    pub time: Option<Real>,
    /// The posture: (coordinate, value [rad]) for each coordinate given; the
    /// others are at the model default. In CSV column order.
    pub posture: Vec<(String, Real)>,
    /// A bad sample kept for the record but excluded from fits and scores.
    pub masked: bool,
    /// The channel's file (relative to the set's folder).
    pub file: String,
    /// 1-based line in the file (0 for an observation built in memory).
    pub line: usize,
}

impl Observation {
    /// The posture value [rad] of a coordinate, if given.
    pub fn q(&self, coordinate: &str) -> Option<Real> {
        self.posture
            .iter()
            .find(|(c, _)| c == coordinate)
            .map(|&(_, v)| v)
    }
}

impl Trial {
    /// A condition's text.
    pub fn condition(&self, key: &str) -> Option<&str> {
        self.conditions.get(key).map(String::as_str)
    }

    /// A condition as a number, if it is one.
    pub fn condition_number(&self, key: &str) -> Option<Real> {
        self.condition(key)?.trim().parse().ok()
    }
}

impl MeasurementSet {
    /// The distinct groups, in the order of their first trial.
    pub fn groups(&self) -> Vec<&str> {
        let mut out: Vec<&str> = Vec::new();
        for t in &self.trials {
            if !out.contains(&t.group.as_str()) {
                out.push(&t.group);
            }
        }
        out
    }

    /// Indices of the trials of a group.
    pub fn trials_in_group(&self, group: &str) -> Vec<usize> {
        (0..self.trials.len())
            .filter(|&i| self.trials[i].group == group)
            .collect()
    }

    /// The index of the trial with this id.
    pub fn trial_index(&self, id: &str) -> Option<usize> {
        self.trials.iter().position(|t| t.id == id)
    }

    /// The group of an observation's trial.
    pub fn group_of(&self, obs: &Observation) -> Option<&str> {
        self.trials.get(obs.trial).map(|t| t.group.as_str())
    }

    /// The channel an observation belongs to (same kind and file).
    pub fn channel_of(&self, obs: &Observation) -> Option<&Channel> {
        self.channels
            .iter()
            .find(|c| c.kind == obs.kind && c.file == obs.file)
    }

    /// The distinct kinds of the channels, sorted.
    pub fn kinds(&self) -> Vec<Kind> {
        let mut k: Vec<Kind> = self.channels.iter().map(|c| c.kind).collect();
        k.sort();
        k.dedup();
        k
    }

    /// The observations of a kind (masked ones included).
    pub fn of_kind(&self, kind: Kind) -> impl Iterator<Item = &Observation> + '_ {
        self.observations.iter().filter(move |o| o.kind == kind)
    }

    /// The observations not masked.
    pub fn unmasked(&self) -> impl Iterator<Item = &Observation> + '_ {
        self.observations.iter().filter(|o| !o.masked)
    }

    /// Equal data: like `==` but ignoring the provenance (`dir`, each
    /// observation's `line`) and the order of each posture's coordinates.
    /// `write` then `read` gives a set with the same data.
    pub fn same_data(&self, other: &MeasurementSet) -> bool {
        let sorted = |p: &[(String, Real)]| {
            let mut p = p.to_vec();
            p.sort_by(|a, b| a.0.cmp(&b.0));
            p
        };
        self.name == other.name
            && self.description == other.description
            && self.source == other.source
            && self.trials == other.trials
            && self.channels == other.channels
            && self.observations.len() == other.observations.len()
            && self
                .observations
                .iter()
                .zip(&other.observations)
                .all(|(a, b)| {
                    a.kind == b.kind
                        && a.trial == b.trial
                        && a.muscle == b.muscle
                        && a.coordinate == b.coordinate
                        && a.value == b.value
                        && a.sd == b.sd
                        && a.time == b.time
                        && sorted(&a.posture) == sorted(&b.posture)
                        && a.masked == b.masked
                        && a.file == b.file
                })
    }

    /// Check the invariants [`read`] guarantees (what [`write`] needs):
    /// trials, channels and observations present; unique trial ids and
    /// channels; units that fit the kinds; finite values; positive SDs;
    /// every observation in a channel of its kind and file, with a valid
    /// trial and the muscle/coordinate its kind needs; every channel used.
    pub fn validate(&self) -> Result<(), MeasureError> {
        let manifest = self.dir.join(MANIFEST);
        let err = |file: &Path, fault, message: String| MeasureError::Invalid {
            at: At::file(file),
            fault,
            message,
        };
        if self.trials.is_empty() {
            return Err(err(&manifest, Fault::Empty, "the set has no trials".into()));
        }
        let mut ids = HashSet::new();
        for (i, t) in self.trials.iter().enumerate() {
            check_name(&t.id)
                .and_then(|_| check_name(&t.group))
                .map_err(|m| err(&manifest, Fault::BadValue, format!("trial {i}: {m}")))?;
            if let Some(m) = &t.motion {
                check_file_name(&m.file)
                    .map_err(|(f, msg)| err(&manifest, f, format!("trial '{}': {msg}", t.id)))?;
                if !is_time_series_file(&m.file) || m.free.is_empty() {
                    return Err(err(
                        &manifest,
                        Fault::BadValue,
                        format!(
                            "trial '{}': a motion needs a .sto/.mot file and free coordinates",
                            t.id
                        ),
                    ));
                }
                if self
                    .trials
                    .iter()
                    .filter(|u| u.motion.as_ref().is_some_and(|n| n.file == m.file))
                    .count()
                    > 1
                {
                    return Err(err(
                        &manifest,
                        Fault::Unsupported,
                        format!(
                            "trial '{}': writing one motion file for several trials is not supported",
                            t.id
                        ),
                    ));
                }
            }
            if !ids.insert(t.id.as_str()) {
                return Err(err(
                    &manifest,
                    Fault::DuplicateTrial,
                    format!("duplicate trial id '{}'", t.id),
                ));
            }
            if let Some(f) = &t.forearm {
                check_forearm(f).map_err(|m| err(&manifest, Fault::BadValue, m))?;
            }
        }
        if self.channels.is_empty() {
            return Err(err(
                &manifest,
                Fault::Empty,
                "the set has no channels".into(),
            ));
        }
        for (i, c) in self.channels.iter().enumerate() {
            check_file_name(&c.file)
                .map_err(|(f, m)| err(&manifest, f, format!("channel {i}: {m}")))?;
            if is_time_series_file(&c.file)
                && (c.kind != Kind::JointAngle
                    || !self
                        .trials
                        .iter()
                        .any(|t| t.motion.as_ref().is_some_and(|m| m.file == c.file)))
            {
                return Err(err(
                    &manifest,
                    Fault::BadValue,
                    format!(
                        "channel {i}: '{}': a .sto/.mot channel holds a trial's motion (joint angles)",
                        c.file
                    ),
                ));
            }
            if !c.kind.accepts_unit(&c.unit) {
                return Err(err(
                    &manifest,
                    Fault::UnitMismatch,
                    unit_mismatch(c.kind, &c.unit),
                ));
            }
            if let Some(sd) = c.sd {
                check_sd(sd).map_err(|(f, m)| err(&manifest, f, format!("channel {i}: {m}")))?;
            }
            if self.channels[..i]
                .iter()
                .any(|d| d.kind == c.kind && d.file == c.file)
            {
                return Err(err(
                    &manifest,
                    Fault::DuplicateChannel,
                    format!("two channels of kind {} with file '{}'", c.kind, c.file),
                ));
            }
        }
        if self.observations.is_empty() {
            return Err(err(
                &manifest,
                Fault::Empty,
                "the set has no observations".into(),
            ));
        }
        for (i, o) in self.observations.iter().enumerate() {
            let file = self.dir.join(&o.file);
            let bad = |fault, m: String| err(&file, fault, format!("observation {i}: {m}"));
            let Some(c) = self.channel_of(o) else {
                return Err(bad(
                    Fault::UnknownChannel,
                    format!("no channel of kind {} with file '{}'", o.kind, o.file),
                ));
            };
            if o.trial >= self.trials.len() {
                return Err(bad(
                    Fault::UnknownTrial,
                    format!(
                        "trial index {} (the set has {})",
                        o.trial,
                        self.trials.len()
                    ),
                ));
            }
            for name in [&o.muscle, &o.coordinate].into_iter().flatten() {
                check_name(name).map_err(|m| bad(Fault::BadValue, m))?;
            }
            if o.kind.needs_muscle() && o.muscle.is_none() {
                return Err(bad(
                    Fault::MissingValue,
                    format!("a {} needs a muscle", o.kind),
                ));
            }
            if o.kind.needs_coordinate() && o.coordinate.is_none() {
                return Err(bad(
                    Fault::MissingValue,
                    format!("a {} needs a coordinate", o.kind),
                ));
            }
            if !o.value.is_finite() {
                return Err(bad(
                    Fault::NonFinite,
                    format!("value {} is not finite", o.value),
                ));
            }
            match (o.sd, c.sd) {
                (Some(sd), _) => check_sd(sd).map_err(|(f, m)| bad(f, m))?,
                (None, Some(_)) => {
                    return Err(bad(
                        Fault::MissingValue,
                        "no sd, but its channel has one (reading gives it the channel's)".into(),
                    ));
                }
                (None, None) => {}
            }
            if let Some(t) = o.time.filter(|t| !t.is_finite()) {
                return Err(bad(Fault::NonFinite, format!("time {t} is not finite")));
            }
            for (k, (name, q)) in o.posture.iter().enumerate() {
                check_name(name).map_err(|m| bad(Fault::BadValue, m))?;
                if name.contains(['[', ']']) {
                    return Err(bad(
                        Fault::BadValue,
                        format!("posture coordinate '{name}' contains a bracket"),
                    ));
                }
                if o.posture[..k].iter().any(|(n, _)| n == name) {
                    return Err(bad(
                        Fault::DuplicateColumn,
                        format!("posture gives coordinate '{name}' twice"),
                    ));
                }
                if !q.is_finite() {
                    return Err(bad(
                        Fault::NonFinite,
                        format!("posture {name} = {q} is not finite"),
                    ));
                }
            }
        }
        for c in &self.channels {
            if !self
                .observations
                .iter()
                .any(|o| o.kind == c.kind && o.file == c.file)
            {
                return Err(err(
                    &self.dir.join(&c.file),
                    Fault::Empty,
                    format!("channel {} has no observations", c.kind),
                ));
            }
        }
        Ok(())
    }
}

fn check_name(s: &str) -> Result<(), String> {
    if s.trim().is_empty() {
        Err("an empty name".into())
    } else if s.trim() != s {
        Err(format!("name '{s}' has leading or trailing spaces"))
    } else if s.chars().any(char::is_control) {
        Err(format!("name {s:?} contains a control character"))
    } else {
        Ok(())
    }
}

fn check_forearm(f: &str) -> Result<(), String> {
    if FOREARM.contains(&f) {
        Ok(())
    } else {
        Err(format!(
            "forearm = '{f}': expected one of {}",
            FOREARM.join(", ")
        ))
    }
}

fn check_sd(sd: Real) -> Result<(), (Fault, String)> {
    if !sd.is_finite() {
        Err((Fault::NonFinite, format!("sd {sd} is not finite")))
    } else if sd <= 0.0 {
        Err((Fault::BadValue, format!("sd {sd} is not positive")))
    } else {
        Ok(())
    }
}

fn is_time_series_file(file: &str) -> bool {
    let l = file.to_ascii_lowercase();
    l.ends_with(".sto") || l.ends_with(".mot")
}

fn check_file_name(file: &str) -> Result<(), (Fault, String)> {
    let p = Path::new(file);
    if file.trim().is_empty() {
        return Err((Fault::MissingValue, "an empty file name".into()));
    }
    if p.is_absolute()
        || p.components()
            .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return Err((
            Fault::BadValue,
            format!("file '{file}' must be a path inside the set's folder"),
        ));
    }
    if file == MANIFEST {
        return Err((
            Fault::BadValue,
            format!("a channel file cannot be {MANIFEST}"),
        ));
    }
    Ok(())
}

fn unit_mismatch(kind: Kind, unit: &str) -> String {
    format!(
        "unit '{unit}' does not fit {kind} (expected one of: {})",
        kind.units().join(", ")
    )
}

// ---------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------

/// What is wrong with a measurement set.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Fault {
    /// Malformed TOML or CSV (a bad quote, a row with the wrong number of
    /// cells, a manifest value of the wrong type).
    Syntax,
    /// A manifest key that the format does not have.
    UnknownKey,
    /// A required manifest key is absent.
    MissingKey,
    /// A trial id that the manifest does not declare.
    UnknownTrial,
    /// A kind name that does not exist.
    UnknownKind,
    /// A row whose kind has no channel for its file.
    UnknownChannel,
    /// Two trials with the same id.
    DuplicateTrial,
    /// Two channels with the same kind and file.
    DuplicateChannel,
    /// A CSV column (or posture coordinate) given twice.
    DuplicateColumn,
    /// A required CSV column is absent.
    MissingColumn,
    /// A CSV column that the format does not have.
    UnknownColumn,
    /// A required cell or name is empty.
    MissingValue,
    /// A cell that should be a number is not.
    BadNumber,
    /// A NaN or infinite number.
    NonFinite,
    /// A value outside what is allowed (forearm, mask, sd ≤ 0, a path).
    BadValue,
    /// A unit that does not fit the kind.
    UnitMismatch,
    /// No trials, channels or observations (or a channel without rows).
    Empty,
    /// A format not read yet (.sto time series).
    Unsupported,
}

/// Where an error is: file, 1-based line and CSV column, as far as known.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct At {
    /// The file (the set's folder joined with its name).
    pub file: PathBuf,
    /// 1-based line.
    pub line: Option<usize>,
    /// The CSV column (header name), or the key in the manifest.
    pub column: Option<String>,
}

impl At {
    fn file(file: &Path) -> At {
        At {
            file: file.to_path_buf(),
            line: None,
            column: None,
        }
    }

    fn line(file: &Path, line: usize) -> At {
        At {
            file: file.to_path_buf(),
            line: Some(line),
            column: None,
        }
    }

    fn cell(file: &Path, line: usize, column: &str) -> At {
        At {
            file: file.to_path_buf(),
            line: Some(line),
            column: Some(column.to_string()),
        }
    }
}

impl fmt::Display for At {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
        }
        if let Some(c) = &self.column {
            let what = if self.file.file_name() == Some(MANIFEST.as_ref()) {
                "key"
            } else {
                "column"
            };
            write!(f, ": {what} '{c}'")?;
        }
        f.write_str(": ")
    }
}

/// Errors of reading or writing a measurement set. The message names the
/// file, the line (and column) and what was expected.
#[derive(Debug, thiserror::Error)]
pub enum MeasureError {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// The set's content is invalid.
    #[error("{at}{message}")]
    Invalid {
        /// Where.
        at: At,
        /// What kind of problem.
        fault: Fault,
        /// What is wrong and what was expected.
        message: String,
    },
}

impl MeasureError {
    /// The kind of problem (`None` for I/O errors).
    pub fn fault(&self) -> Option<Fault> {
        match self {
            MeasureError::Io { .. } => None,
            MeasureError::Invalid { fault, .. } => Some(*fault),
        }
    }

    /// Where the problem is (`None` for I/O errors).
    pub fn at(&self) -> Option<&At> {
        match self {
            MeasureError::Io { .. } => None,
            MeasureError::Invalid { at, .. } => Some(at),
        }
    }
}

fn invalid(at: At, fault: Fault, message: impl Into<String>) -> MeasureError {
    MeasureError::Invalid {
        at,
        fault,
        message: message.into(),
    }
}

fn read_text(path: &Path) -> Result<String, MeasureError> {
    let mut text = std::fs::read_to_string(path).map_err(|source| MeasureError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    if text.starts_with('\u{feff}') {
        text.drain(..'\u{feff}'.len_utf8());
    }
    Ok(text)
}

// ---------------------------------------------------------------------------
// Reading: the manifest
// ---------------------------------------------------------------------------

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawManifest {
    set: RawSet,
    #[serde(default)]
    trial: Vec<RawTrial>,
    #[serde(default)]
    channel: Vec<RawChannel>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSet {
    name: String,
    #[serde(default)]
    description: String,
    #[serde(default)]
    source: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTrial {
    id: Spanned<String>,
    group: Option<Spanned<String>>,
    forearm: Option<Spanned<String>>,
    #[serde(default)]
    conditions: BTreeMap<String, Spanned<toml::Value>>,
    motion: Option<Spanned<String>>,
    #[serde(default)]
    prescribed: Vec<String>,
    #[serde(default)]
    free: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawChannel {
    kind: Spanned<String>,
    file: Spanned<String>,
    unit: Spanned<String>,
    sd: Option<Spanned<Real>>,
    sd_unit: Option<Spanned<String>>,
}

fn line_of(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// Reads a file's text (the file system, or memory in tests).
type Load<'a> = &'a mut dyn FnMut(&Path) -> Result<String, MeasureError>;

fn read_manifest(dir: &Path, load: Load) -> Result<MeasurementSet, MeasureError> {
    let path = dir.join(MANIFEST);
    let text = load(&path)?;
    let raw: RawManifest = toml::from_str(&text).map_err(|e| {
        let message = e.message().trim().to_string();
        let fault = if message.contains("unknown field") {
            Fault::UnknownKey
        } else if message.contains("missing field") {
            Fault::MissingKey
        } else {
            Fault::Syntax
        };
        let at = match e.span() {
            Some(s) => At::line(&path, line_of(&text, s.start)),
            None => At::file(&path),
        };
        invalid(at, fault, message)
    })?;
    let at = |offset: usize, key: &str| At::cell(&path, line_of(&text, offset), key);

    let mut trials: Vec<Trial> = Vec::new();
    let mut trial_lines: Vec<usize> = Vec::new();
    for t in raw.trial {
        let id_at = at(t.id.span().start, "id");
        let id = t.id.into_inner();
        check_name(&id).map_err(|m| invalid(id_at.clone(), Fault::MissingValue, m))?;
        if let Some(k) = trials.iter().position(|u| u.id == id) {
            return Err(invalid(
                id_at,
                Fault::DuplicateTrial,
                format!(
                    "duplicate trial id '{id}' (first declared at line {})",
                    trial_lines[k]
                ),
            ));
        }
        let group = match t.group {
            Some(g) => {
                let g_at = at(g.span().start, "group");
                let g = g.into_inner();
                check_name(&g).map_err(|m| invalid(g_at, Fault::MissingValue, m))?;
                g
            }
            None => id.clone(),
        };
        let forearm = match t.forearm {
            Some(f) => {
                let f_at = at(f.span().start, "forearm");
                let f = f.into_inner();
                check_forearm(&f).map_err(|m| invalid(f_at, Fault::BadValue, m))?;
                Some(f)
            }
            None => None,
        };
        let mut conditions = BTreeMap::new();
        for (key, v) in t.conditions {
            let v_at = at(v.span().start, &format!("conditions.{key}"));
            let s = match v.into_inner() {
                toml::Value::String(s) => s,
                toml::Value::Integer(i) => i.to_string(),
                toml::Value::Float(x) if x.is_finite() => fmt_num(x),
                toml::Value::Float(x) => {
                    return Err(invalid(
                        v_at,
                        Fault::NonFinite,
                        format!("{x} is not finite"),
                    ));
                }
                toml::Value::Boolean(b) => b.to_string(),
                other => {
                    return Err(invalid(
                        v_at,
                        Fault::BadValue,
                        format!(
                            "a condition must be a string, number or boolean, found a {}",
                            other.type_str()
                        ),
                    ));
                }
            };
            conditions.insert(key, s);
        }
        let motion = match t.motion {
            Some(m) => {
                let m_at = at(m.span().start, "motion");
                let file = m.into_inner();
                if !is_time_series_file(&file) {
                    return Err(invalid(
                        m_at,
                        Fault::BadValue,
                        format!("motion '{file}': expected a .sto or .mot file"),
                    ));
                }
                check_file_name(&file).map_err(|(f, msg)| invalid(m_at.clone(), f, msg))?;
                if t.free.is_empty() {
                    return Err(invalid(
                        m_at,
                        Fault::MissingKey,
                        "a trial with a motion needs `free`: the coordinates that move freely (its observations)",
                    ));
                }
                for c in &t.prescribed {
                    check_name(c).map_err(|msg| invalid(m_at.clone(), Fault::MissingValue, msg))?;
                    if t.free.contains(c) {
                        return Err(invalid(
                            m_at,
                            Fault::BadValue,
                            format!("coordinate '{c}' is both prescribed and free"),
                        ));
                    }
                }
                for c in &t.free {
                    check_name(c).map_err(|msg| invalid(m_at.clone(), Fault::MissingValue, msg))?;
                }
                Some(TrialMotion {
                    file,
                    prescribed: t.prescribed,
                    free: t.free,
                })
            }
            None if !t.prescribed.is_empty() || !t.free.is_empty() => {
                return Err(invalid(
                    id_at,
                    Fault::MissingKey,
                    "`prescribed` and `free` need a `motion` file",
                ));
            }
            None => None,
        };
        trial_lines.push(id_at.line.unwrap_or(0));
        trials.push(Trial {
            id,
            group,
            forearm,
            conditions,
            motion,
        });
    }
    if trials.is_empty() {
        return Err(invalid(
            At::file(&path),
            Fault::Empty,
            "the manifest declares no [[trial]]",
        ));
    }

    let mut channels: Vec<Channel> = Vec::new();
    for c in raw.channel {
        let kind_at = at(c.kind.span().start, "kind");
        let kind = Kind::parse(c.kind.get_ref()).ok_or_else(|| {
            invalid(
                kind_at.clone(),
                Fault::UnknownKind,
                unknown_kind(c.kind.get_ref()),
            )
        })?;
        let file_at = at(c.file.span().start, "file");
        let file = c.file.into_inner();
        check_read_file_name(&file).map_err(|(f, m)| invalid(file_at.clone(), f, m))?;
        if is_time_series_file(&file) {
            if kind != Kind::JointAngle {
                return Err(invalid(
                    file_at,
                    Fault::BadValue,
                    format!(
                        "'{file}': a .sto/.mot channel holds joint angles (kind joint_angle), not {kind}"
                    ),
                ));
            }
            if !trials
                .iter()
                .any(|t| t.motion.as_ref().is_some_and(|m| m.file == file))
            {
                return Err(invalid(
                    file_at,
                    Fault::BadValue,
                    format!(
                        "'{file}': no [[trial]] has motion = \"{file}\" (a time-series channel reads its trial's motion file)"
                    ),
                ));
            }
        }
        let unit_at = at(c.unit.span().start, "unit");
        let unit = c.unit.into_inner().trim().to_string();
        if !kind.accepts_unit(&unit) {
            return Err(invalid(
                unit_at,
                Fault::UnitMismatch,
                unit_mismatch(kind, &unit),
            ));
        }
        let sd_unit = match c.sd_unit {
            Some(u) => {
                let u_at = at(u.span().start, "sd_unit");
                let u = u.into_inner();
                if !kind.accepts_unit(&u) {
                    return Err(invalid(u_at, Fault::UnitMismatch, unit_mismatch(kind, &u)));
                }
                u
            }
            None => unit.clone(),
        };
        let sd = match c.sd {
            Some(s) => {
                let sd_at = at(s.span().start, "sd");
                let v = s.into_inner();
                check_sd(v).map_err(|(f, m)| invalid(sd_at, f, m))?;
                kind.to_si(v, &sd_unit)
            }
            None => None,
        };
        if channels.iter().any(|d| d.kind == kind && d.file == file) {
            return Err(invalid(
                kind_at,
                Fault::DuplicateChannel,
                format!("a second channel of kind {kind} with file '{file}'"),
            ));
        }
        channels.push(Channel {
            kind,
            file,
            unit,
            sd,
        });
    }
    if channels.is_empty() {
        return Err(invalid(
            At::file(&path),
            Fault::Empty,
            "the manifest declares no [[channel]]",
        ));
    }
    Ok(MeasurementSet {
        name: raw.set.name,
        description: raw.set.description,
        source: raw.set.source,
        dir: dir.to_path_buf(),
        trials,
        channels,
        observations: Vec::new(),
    })
}

fn check_read_file_name(file: &str) -> Result<(), (Fault, String)> {
    if file.trim().is_empty() {
        return Err((Fault::MissingValue, "an empty file name".into()));
    }
    Ok(())
}

fn unknown_kind(name: &str) -> String {
    let names: Vec<&str> = Kind::ALL.iter().map(|k| k.name()).collect();
    format!(
        "unknown kind '{name}' (expected one of: {})",
        names.join(", ")
    )
}

// ---------------------------------------------------------------------------
// Reading: CSV
// ---------------------------------------------------------------------------

/// Split one CSV line into trimmed cells. A cell may be quoted
/// (`"a, b"`, with `""` for a quote inside).
fn split_cells(line: &str) -> Result<Vec<String>, String> {
    let mut cells = Vec::new();
    let mut chars = line.chars().peekable();
    loop {
        while chars.peek().is_some_and(|c| c.is_whitespace()) {
            chars.next();
        }
        let mut cell = String::new();
        if chars.peek() == Some(&'"') {
            chars.next();
            loop {
                match chars.next() {
                    None => return Err("a quoted cell is not closed".into()),
                    Some('"') if chars.peek() == Some(&'"') => {
                        chars.next();
                        cell.push('"');
                    }
                    Some('"') => break,
                    Some(c) => cell.push(c),
                }
            }
            while chars.peek().is_some_and(|c| c.is_whitespace()) {
                chars.next();
            }
            let cell = cell.trim().to_string();
            match chars.next() {
                None => {
                    cells.push(cell);
                    return Ok(cells);
                }
                Some(',') => cells.push(cell),
                Some(c) => {
                    return Err(format!(
                        "'{c}' after a closing quote (expected a comma or the end of the line)"
                    ));
                }
            }
        } else {
            loop {
                match chars.next() {
                    None => {
                        cells.push(cell.trim().to_string());
                        return Ok(cells);
                    }
                    Some(',') => break,
                    Some('"') => {
                        return Err(
                            "a quote inside an unquoted cell (quote the whole cell: \"a, b\")"
                                .into(),
                        );
                    }
                    Some(c) => cell.push(c),
                }
            }
            cells.push(cell.trim().to_string());
        }
    }
}

/// A CSV column.
#[derive(Clone, Debug, PartialEq)]
enum Col {
    Kind,
    Trial,
    Muscle,
    Coordinate,
    Value,
    Unit,
    Sd,
    Mask,
    Time,
    /// A posture column: coordinate, in degrees (else radians).
    Q(String, bool),
}

const COLUMNS: [&str; 9] = [
    "kind",
    "trial",
    "muscle",
    "coordinate",
    "value",
    "unit",
    "sd",
    "mask",
    "time",
];

fn parse_column(name: &str) -> Result<Col, (Fault, String)> {
    Ok(match name {
        "kind" => Col::Kind,
        "trial" => Col::Trial,
        "muscle" => Col::Muscle,
        "coordinate" => Col::Coordinate,
        "value" => Col::Value,
        "unit" => Col::Unit,
        "sd" => Col::Sd,
        "mask" => Col::Mask,
        "time" => Col::Time,
        _ => {
            let Some(rest) = name.strip_prefix("q.") else {
                return Err((
                    Fault::UnknownColumn,
                    format!(
                        "unknown column '{name}' (expected {} or q.<coordinate>)",
                        COLUMNS.join(", ")
                    ),
                ));
            };
            let (coord, deg) = match rest.strip_suffix(']').and_then(|r| r.rsplit_once('[')) {
                Some((c, "deg")) => (c.trim(), true),
                Some((c, "rad")) => (c.trim(), false),
                Some((_, u)) => {
                    return Err((
                        Fault::UnitMismatch,
                        format!("posture unit '[{u}]' in '{name}' (expected [deg] or [rad])"),
                    ));
                }
                None => (rest.trim(), true),
            };
            if check_name(coord).is_err() || coord.contains(['[', ']']) {
                return Err((
                    Fault::UnknownColumn,
                    format!("posture column '{name}' does not name a coordinate (q.<coordinate>)"),
                ));
            }
            Col::Q(coord.to_string(), deg)
        }
    })
}

fn parse_number(cell: &str, at: &At) -> Result<Real, MeasureError> {
    match cell.parse::<Real>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(invalid(
            at.clone(),
            Fault::NonFinite,
            format!("'{cell}' is not a finite number"),
        )),
        Err(_) => Err(invalid(
            at.clone(),
            Fault::BadNumber,
            format!("expected a number, found '{cell}'"),
        )),
    }
}

fn parse_mask(cell: &str, at: &At) -> Result<bool, MeasureError> {
    match cell.to_ascii_lowercase().as_str() {
        "" | "0" | "false" | "no" => Ok(false),
        "1" | "true" | "yes" => Ok(true),
        _ => Err(invalid(
            at.clone(),
            Fault::BadValue,
            format!("expected 1/true (masked) or 0/false/empty, found '{cell}'"),
        )),
    }
}

/// Read one CSV file; `channels` are the indices of the set's channels that
/// name this file.
fn read_csv(
    set: &MeasurementSet,
    file: &str,
    channels: &[usize],
    trial_ids: &HashMap<&str, usize>,
    out: &mut Vec<Observation>,
    load: Load,
) -> Result<(), MeasureError> {
    let path = set.dir.join(file);
    let text = load(&path)?;
    let mut header: Option<(usize, Vec<(String, Col)>)> = None;
    let mut rows = 0usize;
    for (i, raw_line) in text.split('\n').enumerate() {
        let line_no = i + 1;
        let line = raw_line.strip_suffix('\r').unwrap_or(raw_line);
        if line.trim().is_empty() || line.trim_start().starts_with('#') {
            continue;
        }
        let cells =
            split_cells(line).map_err(|m| invalid(At::line(&path, line_no), Fault::Syntax, m))?;
        let Some((header_line, cols)) = &header else {
            header = Some((
                line_no,
                parse_header(&cells, &path, line_no, set, channels)?,
            ));
            continue;
        };
        if cells.len() != cols.len() {
            return Err(invalid(
                At::line(&path, line_no),
                Fault::Syntax,
                format!(
                    "{} cells, but the header (line {header_line}) has {} columns",
                    cells.len(),
                    cols.len()
                ),
            ));
        }
        out.push(read_row(
            set, file, &path, line_no, cols, &cells, channels, trial_ids,
        )?);
        rows += 1;
    }
    match header {
        None => Err(invalid(
            At::file(&path),
            Fault::Empty,
            "no header line and no observations",
        )),
        Some((h, _)) if rows == 0 => Err(invalid(
            At::line(&path, h),
            Fault::Empty,
            "no observations after the header",
        )),
        Some(_) => Ok(()),
    }
}

fn parse_header(
    cells: &[String],
    path: &Path,
    line: usize,
    set: &MeasurementSet,
    channels: &[usize],
) -> Result<Vec<(String, Col)>, MeasureError> {
    let mut cols: Vec<(String, Col)> = Vec::with_capacity(cells.len());
    for name in cells {
        if name.is_empty() {
            return Err(invalid(
                At::line(path, line),
                Fault::UnknownColumn,
                "an empty column name in the header",
            ));
        }
        let col = parse_column(name).map_err(|(f, m)| invalid(At::line(path, line), f, m))?;
        let dup = cols.iter().any(|(_, c)| match (c, &col) {
            (Col::Q(a, _), Col::Q(b, _)) => a == b,
            (a, b) => a == b,
        });
        if dup {
            return Err(invalid(
                At::line(path, line),
                Fault::DuplicateColumn,
                format!("column '{name}' repeats a column of the header"),
            ));
        }
        cols.push((name.clone(), col));
    }
    let has = |c: &Col| cols.iter().any(|(_, d)| d == c);
    let mut required = vec![("trial", Col::Trial), ("value", Col::Value)];
    if channels.len() > 1 {
        required.insert(0, ("kind", Col::Kind));
    }
    for (name, c) in required {
        if !has(&c) {
            let why = if c == Col::Kind {
                let kinds: Vec<&str> = channels
                    .iter()
                    .map(|&i| set.channels[i].kind.name())
                    .collect();
                format!(" (the file holds several kinds: {})", kinds.join(", "))
            } else {
                String::new()
            };
            return Err(invalid(
                At::line(path, line),
                Fault::MissingColumn,
                format!("missing required column '{name}'{why}"),
            ));
        }
    }
    Ok(cols)
}

fn read_row(
    set: &MeasurementSet,
    file: &str,
    path: &Path,
    line: usize,
    cols: &[(String, Col)],
    cells: &[String],
    channels: &[usize],
    trial_ids: &HashMap<&str, usize>,
) -> Result<Observation, MeasureError> {
    let cell_of = |c: &Col| {
        cols.iter()
            .position(|(_, d)| d == c)
            .map(|i| (cols[i].0.as_str(), cells[i].as_str()))
    };
    // kind and channel
    let (kind, channel) = {
        let given = cell_of(&Col::Kind).filter(|(_, v)| !v.is_empty());
        match given {
            Some((name, v)) => {
                let at = At::cell(path, line, name);
                let kind = Kind::parse(v)
                    .ok_or_else(|| invalid(at.clone(), Fault::UnknownKind, unknown_kind(v)))?;
                let Some(&ch) = channels.iter().find(|&&i| set.channels[i].kind == kind) else {
                    return Err(invalid(
                        at,
                        Fault::UnknownChannel,
                        format!(
                            "kind {kind} has no [[channel]] with file = \"{file}\" in {MANIFEST}"
                        ),
                    ));
                };
                (kind, ch)
            }
            None if channels.len() == 1 => (set.channels[channels[0]].kind, channels[0]),
            None => {
                return Err(invalid(
                    At::cell(path, line, "kind"),
                    Fault::MissingValue,
                    "an empty kind (the file holds several kinds)",
                ));
            }
        }
    };
    let channel = &set.channels[channel];
    // trial
    let (trial_col, trial_id) = cell_of(&Col::Trial).unwrap_or(("trial", ""));
    let trial_at = At::cell(path, line, trial_col);
    if trial_id.is_empty() {
        return Err(invalid(trial_at, Fault::MissingValue, "an empty trial id"));
    }
    let Some(&trial) = trial_ids.get(trial_id) else {
        let mut known: Vec<&str> = set.trials.iter().take(5).map(|t| t.id.as_str()).collect();
        if set.trials.len() > 5 {
            known.push("...");
        }
        return Err(invalid(
            trial_at,
            Fault::UnknownTrial,
            format!(
                "unknown trial '{trial_id}' ({MANIFEST} declares {}: {})",
                set.trials.len(),
                known.join(", ")
            ),
        ));
    };
    let name_cell = |c: &Col| {
        cell_of(c)
            .map(|(_, v)| v)
            .filter(|v| !v.is_empty())
            .map(str::to_string)
    };
    let muscle = name_cell(&Col::Muscle);
    let coordinate = name_cell(&Col::Coordinate);
    for (col, name) in [("muscle", &muscle), ("coordinate", &coordinate)] {
        if let Some(n) = name {
            check_name(n).map_err(|m| invalid(At::cell(path, line, col), Fault::BadValue, m))?;
        }
    }
    if kind.needs_muscle() && muscle.is_none() {
        return Err(invalid(
            At::cell(path, line, "muscle"),
            Fault::MissingValue,
            format!("a {kind} needs a muscle"),
        ));
    }
    if kind.needs_coordinate() && coordinate.is_none() {
        return Err(invalid(
            At::cell(path, line, "coordinate"),
            Fault::MissingValue,
            format!("a {kind} needs a coordinate"),
        ));
    }
    // unit
    let unit = match cell_of(&Col::Unit).filter(|(_, v)| !v.is_empty()) {
        Some((name, u)) => {
            if !kind.accepts_unit(u) {
                return Err(invalid(
                    At::cell(path, line, name),
                    Fault::UnitMismatch,
                    format!(
                        "{} (channel unit: {})",
                        unit_mismatch(kind, u),
                        channel.unit
                    ),
                ));
            }
            u
        }
        None => channel.unit.as_str(),
    };
    let to_si = |v: Real| kind.to_si(v, unit).unwrap_or(v);
    // value
    let (value_col, value_cell) = cell_of(&Col::Value).unwrap_or(("value", ""));
    let value_at = At::cell(path, line, value_col);
    if value_cell.is_empty() {
        return Err(invalid(
            value_at,
            Fault::MissingValue,
            "an empty value (keep a bad sample with a value and mask = 1)",
        ));
    }
    let value = to_si(parse_number(value_cell, &value_at)?);
    if !value.is_finite() {
        return Err(invalid(
            value_at,
            Fault::NonFinite,
            "the value overflows in SI units",
        ));
    }
    // sd
    let sd = match cell_of(&Col::Sd).filter(|(_, v)| !v.is_empty()) {
        Some((name, v)) => {
            let at = At::cell(path, line, name);
            let sd = to_si(parse_number(v, &at)?);
            check_sd(sd).map_err(|(f, m)| invalid(at, f, m))?;
            Some(sd)
        }
        None => channel.sd,
    };
    let masked = match cell_of(&Col::Mask) {
        Some((name, v)) => parse_mask(v, &At::cell(path, line, name))?,
        None => false,
    };
    let time = match cell_of(&Col::Time).filter(|(_, v)| !v.is_empty()) {
        Some((name, v)) => Some(parse_number(v, &At::cell(path, line, name))?),
        None => None,
    };
    let mut posture = Vec::new();
    for ((name, col), cell) in cols.iter().zip(cells) {
        if let Col::Q(coord, deg) = col {
            if cell.is_empty() {
                continue;
            }
            let v = parse_number(cell, &At::cell(path, line, name))?;
            posture.push((coord.clone(), if *deg { v.to_radians() } else { v }));
        }
    }
    Ok(Observation {
        kind,
        trial,
        muscle,
        coordinate,
        value,
        sd,
        time,
        posture,
        masked,
        file: file.to_string(),
        line,
    })
}

/// Read the measurement set in folder `dir` (its `measurements.toml` and the
/// CSV files the channels name). Values are converted to SI.
pub fn read(dir: &Path) -> Result<MeasurementSet, MeasureError> {
    read_with(dir, &mut |p: &Path| read_text(p))
}

fn read_with(dir: &Path, load: Load) -> Result<MeasurementSet, MeasureError> {
    let mut set = read_manifest(dir, load)?;
    let mut files: Vec<&str> = Vec::new();
    for c in &set.channels {
        if !files.contains(&c.file.as_str()) {
            files.push(&c.file);
        }
    }
    let trial_ids: HashMap<&str, usize> = set
        .trials
        .iter()
        .enumerate()
        .map(|(i, t)| (t.id.as_str(), i))
        .collect();
    let mut observations = Vec::new();
    for file in &files {
        let channels: Vec<usize> = (0..set.channels.len())
            .filter(|&i| set.channels[i].file == *file)
            .collect();
        if is_time_series_file(file) {
            read_motion(&set, file, channels[0], &mut observations, load)?;
        } else {
            read_csv(&set, file, &channels, &trial_ids, &mut observations, load)?;
        }
    }
    for c in &set.channels {
        if !observations
            .iter()
            .any(|o| o.kind == c.kind && o.file == c.file)
        {
            return Err(invalid(
                At::file(&set.dir.join(&c.file)),
                Fault::Empty,
                format!(
                    "no rows of kind {} (its [[channel]] names this file)",
                    c.kind
                ),
            ));
        }
    }
    set.observations = observations;
    Ok(set)
}

/// The observations of a time-series channel: its trial's motion file
/// (OpenSim Storage), one joint-angle observation per sample and free
/// coordinate, its posture the prescribed coordinates' values at that
/// sample [rad] and its time [s]. The channel's unit must agree with the
/// file's `inDegrees` header.
fn read_motion(
    set: &MeasurementSet,
    file: &str,
    channel: usize,
    out: &mut Vec<Observation>,
    load: Load,
) -> Result<(), MeasureError> {
    let path = set.dir.join(file);
    let text = load(&path)?;
    let table = digitus_motion::read_storage(&text, Some(&path))
        .map_err(|e| invalid(motion_at(&path, &e), Fault::Syntax, e.to_string()))?;
    let c = &set.channels[channel];
    let degrees = table.meta.in_degrees.unwrap_or(false);
    let unit_degrees = c.unit == "deg";
    if degrees != unit_degrees {
        return Err(invalid(
            At::file(&path),
            Fault::UnitMismatch,
            format!(
                "the header says inDegrees={}, the channel's unit is '{}'",
                if degrees { "yes" } else { "no" },
                c.unit
            ),
        ));
    }
    let Some(time) = table.time().map(|t| t.to_vec()) else {
        return Err(invalid(
            At::file(&path),
            Fault::MissingColumn,
            "no time column",
        ));
    };
    let column = |name: &str| -> Result<Vec<Real>, MeasureError> {
        let v = table.column(name).ok_or_else(|| {
            invalid(
                At::file(&path),
                Fault::MissingColumn,
                format!(
                    "no column '{name}' (the file has {})",
                    table.labels().join(", ")
                ),
            )
        })?;
        v.iter()
            .map(|x| {
                c.kind
                    .to_si(*x, &c.unit)
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        invalid(
                            At::file(&path),
                            Fault::NonFinite,
                            format!("column '{name}': {x} is not a finite angle"),
                        )
                    })
            })
            .collect()
    };
    // the data rows' lines: the non-blank lines after the column labels
    // (the line after `endheader`)
    let rows: Vec<usize> = {
        let lines: Vec<&str> = text.lines().collect();
        let end = lines
            .iter()
            .position(|l| l.trim().eq_ignore_ascii_case("endheader"))
            .unwrap_or(0);
        (end + 2..lines.len())
            .filter(|&i| !lines[i].trim().is_empty())
            .map(|i| i + 1)
            .collect()
    };
    // every trial that names this file as its motion
    for (ti, t) in set.trials.iter().enumerate() {
        let Some(m) = t.motion.as_ref().filter(|m| m.file == file) else {
            continue;
        };
        let prescribed: Vec<(String, Vec<Real>)> = m
            .prescribed
            .iter()
            .map(|n| Ok((n.clone(), column(n)?)))
            .collect::<Result<_, MeasureError>>()?;
        for name in &m.free {
            let values = column(name)?;
            for (k, v) in values.iter().enumerate() {
                out.push(Observation {
                    kind: Kind::JointAngle,
                    trial: ti,
                    muscle: None,
                    coordinate: Some(name.clone()),
                    value: *v,
                    sd: c.sd,
                    time: Some(time[k]),
                    posture: prescribed.iter().map(|(n, p)| (n.clone(), p[k])).collect(),
                    masked: false,
                    file: file.to_string(),
                    line: rows.get(k).copied().unwrap_or(0),
                });
            }
        }
    }
    Ok(())
}

/// Where a motion file's error is.
fn motion_at(path: &Path, e: &digitus_motion::MotionError) -> At {
    match e.line() {
        Some(l) => At::line(path, l),
        None => At::file(path),
    }
}

// ---------------------------------------------------------------------------
// Writing
// ---------------------------------------------------------------------------

/// A number as short text that parses back to the same double (no exponent
/// for integers below 1e15).
fn fmt_num(v: Real) -> String {
    if v == v.trunc() && v.abs() < 1e15 {
        format!("{v}")
    } else {
        format!("{v:?}")
    }
}

/// A float as a TOML float literal.
fn fmt_toml_float(v: Real) -> String {
    format!("{v:?}")
}

fn next_toward(x: Real, up: bool) -> Real {
    if x == 0.0 {
        let tiny = Real::from_bits(1);
        return if up { tiny } else { -tiny };
    }
    let b = x.to_bits();
    Real::from_bits(if (x > 0.0) == up { b + 1 } else { b - 1 })
}

/// The shortest text t in the file unit with `scale.to_si(t) == si`
/// exactly, if there is one.
fn exact_in(si: Real, scale: Scale) -> Option<String> {
    if scale == Scale::One {
        return Some(fmt_num(si));
    }
    let c = scale.of_si(si);
    if !c.is_finite() {
        return None;
    }
    for digits in 0..17 {
        let v: Real = format!("{c:.digits$e}").parse().ok()?;
        if scale.to_si(v) == si {
            return Some(fmt_num(v));
        }
    }
    let (mut up, mut down) = (c, c);
    for _ in 0..8 {
        up = next_toward(up, true);
        down = next_toward(down, false);
        for v in [up, down] {
            if v.is_finite() && scale.to_si(v) == si {
                return Some(fmt_num(v));
            }
        }
    }
    None
}

fn toml_str(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            '\t' => out.push_str("\\t"),
            c if c.is_control() => out.push_str(&format!("\\u{:04X}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn toml_key(s: &str) -> String {
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    {
        s.to_string()
    } else {
        toml_str(s)
    }
}

fn csv_cell(s: &str) -> String {
    if s.contains([',', '"']) || s.starts_with('#') {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn manifest_text(set: &MeasurementSet) -> String {
    let mut t = String::new();
    t.push_str("# digitus measurement set (format: docs/measurements.md)\n");
    t.push_str("[set]\n");
    t.push_str(&format!("name = {}\n", toml_str(&set.name)));
    t.push_str(&format!("description = {}\n", toml_str(&set.description)));
    t.push_str(&format!("source = {}\n", toml_str(&set.source)));
    for tr in &set.trials {
        t.push_str("\n[[trial]]\n");
        t.push_str(&format!("id = {}\n", toml_str(&tr.id)));
        t.push_str(&format!("group = {}\n", toml_str(&tr.group)));
        if let Some(f) = &tr.forearm {
            t.push_str(&format!("forearm = {}\n", toml_str(f)));
        }
        if !tr.conditions.is_empty() {
            let items: Vec<String> = tr
                .conditions
                .iter()
                .map(|(k, v)| format!("{} = {}", toml_key(k), toml_str(v)))
                .collect();
            t.push_str(&format!("conditions = {{ {} }}\n", items.join(", ")));
        }
        if let Some(m) = &tr.motion {
            let list = |v: &[String]| {
                let items: Vec<String> = v.iter().map(|s| toml_str(s)).collect();
                format!("[{}]", items.join(", "))
            };
            t.push_str(&format!("motion = {}\n", toml_str(&m.file)));
            t.push_str(&format!("prescribed = {}\n", list(&m.prescribed)));
            t.push_str(&format!("free = {}\n", list(&m.free)));
        }
    }
    for c in &set.channels {
        t.push_str("\n[[channel]]\n");
        t.push_str(&format!("kind = {}\n", toml_str(c.kind.name())));
        t.push_str(&format!("file = {}\n", toml_str(&c.file)));
        t.push_str(&format!("unit = {}\n", toml_str(&c.unit)));
        if let Some(sd) = c.sd {
            let scale = c.kind.scale(&c.unit).unwrap_or(Scale::One);
            match exact_in(sd, scale) {
                Some(s) => {
                    let v: Real = s.parse().unwrap_or(sd);
                    t.push_str(&format!("sd = {}\n", fmt_toml_float(v)));
                }
                None => {
                    t.push_str(&format!("sd = {}\n", fmt_toml_float(sd)));
                    t.push_str(&format!("sd_unit = {}\n", toml_str(c.kind.si_unit())));
                }
            }
        }
    }
    t
}

/// A time-series trial's motion file: OpenSim Storage with a time column,
/// the prescribed then the free coordinates, in the channel's unit
/// (`inDegrees` accordingly). Every sample needs every free coordinate.
fn motion_text(set: &MeasurementSet, file: &str) -> Result<String, MeasureError> {
    let at = || At::file(&set.dir.join(file));
    let fail = |fault, m: String| invalid(at(), fault, m);
    let (ti, motion) = set
        .trials
        .iter()
        .enumerate()
        .find_map(|(i, t)| t.motion.as_ref().filter(|m| m.file == file).map(|m| (i, m)))
        .ok_or_else(|| fail(Fault::UnknownTrial, format!("no trial has motion '{file}'")))?;
    let channel = set
        .channels
        .iter()
        .find(|c| c.file == file)
        .ok_or_else(|| {
            fail(
                Fault::UnknownChannel,
                format!("no channel of file '{file}'"),
            )
        })?;
    let degrees = channel.unit == "deg";
    let obs: Vec<&Observation> = set
        .observations
        .iter()
        .filter(|o| o.file == file && o.trial == ti)
        .collect();
    let mut times: Vec<Real> = obs.iter().filter_map(|o| o.time).collect();
    times.sort_by(Real::total_cmp);
    times.dedup();
    let labels: Vec<String> = motion
        .prescribed
        .iter()
        .chain(&motion.free)
        .cloned()
        .collect();
    let mut rows = vec![vec![Real::NAN; labels.len()]; times.len()];
    for o in &obs {
        let Some(k) = o.time.and_then(|t| times.iter().position(|x| *x == t)) else {
            return Err(fail(
                Fault::MissingValue,
                format!("an observation of '{file}' has no time"),
            ));
        };
        let mut put = |name: &str, v: Real| {
            if let Some(j) = labels.iter().position(|l| l == name) {
                rows[k][j] = if degrees { v.to_degrees() } else { v };
            }
        };
        if let Some(c) = o
            .coordinate
            .as_deref()
            .filter(|c| motion.free.iter().any(|f| f == c))
        {
            put(c, o.value);
        }
        for (name, v) in &o.posture {
            if motion.prescribed.contains(name) {
                put(name, *v);
            }
        }
    }
    if let Some((k, j)) = rows
        .iter()
        .enumerate()
        .find_map(|(k, r)| r.iter().position(|v| !v.is_finite()).map(|j| (k, j)))
    {
        return Err(fail(
            Fault::MissingValue,
            format!("no value of '{}' at {} s", labels[j], times[k]),
        ));
    }
    let table = digitus_motion::Table::new(labels, Some(times), rows)
        .map_err(|e| fail(Fault::BadValue, e.to_string()))?
        .with_meta(digitus_motion::Metadata {
            name: Some(set.trials[ti].id.clone()),
            in_degrees: Some(degrees),
            ..Default::default()
        });
    digitus_motion::write_storage(&table).map_err(|e| fail(Fault::BadValue, e.to_string()))
}

fn csv_text(set: &MeasurementSet, file: &str) -> Result<String, MeasureError> {
    let obs: Vec<&Observation> = set.observations.iter().filter(|o| o.file == file).collect();
    // every observation's channel (`write` validated the set: none is
    // missing, but a missing one is an error, not a panic)
    let channels = obs
        .iter()
        .map(|o| {
            set.channel_of(o).ok_or_else(|| {
                invalid(
                    At::file(&set.dir.join(file)),
                    Fault::UnknownChannel,
                    format!("no channel of kind {} with file '{}'", o.kind, o.file),
                )
            })
        })
        .collect::<Result<Vec<&Channel>, _>>()?;
    let with_sd = obs.iter().zip(&channels).any(|(o, c)| o.sd != c.sd);
    let with_mask = obs.iter().any(|o| o.masked);
    let with_time = obs.iter().any(|o| o.time.is_some());
    // posture columns: the coordinates in order of first appearance, in
    // degrees where every value round-trips exactly, else in radians
    let mut coords: Vec<&str> = Vec::new();
    for o in &obs {
        for (c, _) in &o.posture {
            if !coords.contains(&c.as_str()) {
                coords.push(c);
            }
        }
    }
    let q_cells: Vec<(bool, Vec<String>)> = coords
        .iter()
        .map(|c| {
            let deg: Option<Vec<String>> = obs
                .iter()
                .map(|o| match o.q(c) {
                    Some(v) => exact_in(v, Scale::Deg),
                    None => Some(String::new()),
                })
                .collect();
            match deg {
                Some(cells) => (true, cells),
                None => (
                    false,
                    obs.iter()
                        .map(|o| o.q(c).map(fmt_num).unwrap_or_default())
                        .collect(),
                ),
            }
        })
        .collect();

    let mut t = String::new();
    t.push_str(
        "# digitus measurements: value and sd in the row's unit; q.* posture in degrees ([rad] if marked); empty q = model default\n",
    );
    let mut header: Vec<String> = ["kind", "trial", "muscle", "coordinate", "value", "unit"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    if with_sd {
        header.push("sd".into());
    }
    if with_mask {
        header.push("mask".into());
    }
    if with_time {
        header.push("time".into());
    }
    for (c, (deg, _)) in coords.iter().zip(&q_cells) {
        let name = if *deg {
            format!("q.{c}")
        } else {
            format!("q.{c}[rad]")
        };
        header.push(csv_cell(&name));
    }
    t.push_str(&header.join(","));
    t.push('\n');
    for (r, (o, ch)) in obs.iter().zip(&channels).enumerate() {
        let scale = ch.kind.scale(&ch.unit).unwrap_or(Scale::One);
        let row_sd = if o.sd != ch.sd { o.sd } else { None };
        let in_channel_unit = exact_in(o.value, scale).and_then(|v| match row_sd {
            Some(sd) => exact_in(sd, scale).map(|s| (v, s)),
            None => Some((v, String::new())),
        });
        let (value, sd, unit) = match in_channel_unit {
            Some((v, s)) => (v, s, ch.unit.as_str()),
            None => (
                fmt_num(o.value),
                row_sd.map(fmt_num).unwrap_or_default(),
                o.kind.si_unit(),
            ),
        };
        let mut row = vec![
            o.kind.name().to_string(),
            csv_cell(&set.trials[o.trial].id),
            csv_cell(o.muscle.as_deref().unwrap_or("")),
            csv_cell(o.coordinate.as_deref().unwrap_or("")),
            value,
            csv_cell(unit),
        ];
        if with_sd {
            row.push(sd);
        }
        if with_mask {
            row.push(if o.masked { "1" } else { "0" }.into());
        }
        if with_time {
            row.push(o.time.map(fmt_num).unwrap_or_default());
        }
        for (_, cells) in &q_cells {
            row.push(cells[r].clone());
        }
        t.push_str(&row.join(","));
        t.push('\n');
    }
    Ok(t)
}

/// Write `text` to `path` through a temporary file in the same folder, then
/// rename, so a reader never sees a half-written file.
fn write_atomic(path: &Path, text: &str) -> Result<(), MeasureError> {
    use std::io::Write;
    let io = |source| MeasureError::Io {
        path: path.to_path_buf(),
        source,
    };
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent).map_err(io)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = parent.join(format!(".{name}.{}.tmp", std::process::id()));
    let result = std::fs::File::create(&tmp).and_then(|mut f| {
        f.write_all(text.as_bytes())?;
        f.sync_all()
    });
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(e));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(e)
    })
}

/// Write `set` into folder `dir` (created if needed): one CSV per distinct
/// channel file, then the manifest, each through a temporary file and a
/// rename. [`read`] of the folder gives a set with the same data
/// ([`MeasurementSet::same_data`]): values are written in the channel's unit
/// where that round-trips exactly, else in SI with the row's `unit` saying
/// so; postures in degrees, or `q.<c>[rad]` where degrees would not
/// round-trip. The set must pass [`MeasurementSet::validate`].
pub fn write(set: &MeasurementSet, dir: &Path) -> Result<(), MeasureError> {
    set.validate()?;
    let mut files: Vec<&str> = Vec::new();
    for c in &set.channels {
        if !files.contains(&c.file.as_str()) {
            files.push(&c.file);
        }
    }
    for file in files {
        let text = if is_time_series_file(file) {
            motion_text(set, file)?
        } else {
            csv_text(set, file)?
        };
        write_atomic(&dir.join(file), &text)?;
    }
    write_atomic(&dir.join(MANIFEST), &manifest_text(set))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_are_split_trimmed_and_unquoted() {
        assert_eq!(
            split_cells(" a , b,,\"c, d\" , \"say \"\"hi\"\"\"").unwrap(),
            vec!["a", "b", "", "c, d", "say \"hi\""]
        );
        assert_eq!(split_cells("a,").unwrap(), vec!["a", ""]);
        assert_eq!(split_cells("").unwrap(), vec![""]);
        assert!(split_cells("a\"b,c").is_err());
        assert!(split_cells("\"abc").is_err());
        assert!(split_cells("\"a\"b").is_err());
    }

    #[test]
    fn units_convert_to_si() {
        assert_eq!(Kind::MomentArm.to_si(12.5, "mm"), Some(0.0125));
        assert_eq!(Kind::TendonExcursion.to_si(0.5, "cm"), Some(0.005));
        assert_eq!(Kind::PassiveTorque.to_si(250.0, "N mm"), Some(0.25));
        assert_eq!(Kind::JointTorque.to_si(0.25, "N·m"), Some(0.25));
        assert_eq!(
            Kind::JointAngle.to_si(30.0, "deg"),
            Some(0.5235987755982988)
        );
        assert_eq!(Kind::FingertipForce.to_si(3.0, "N"), Some(3.0));
        assert_eq!(Kind::PassiveTorque.to_si(1.0, "mm"), None);
        assert_eq!(Kind::MomentArm.to_si(1.0, "Nm"), None);
        assert_eq!(Kind::MomentArm.to_unit(0.0125, "mm"), Some(12.5));
        assert_eq!(Kind::MomentArm.to_report(0.0125), 12.5);
        for k in Kind::ALL {
            assert_eq!(Kind::parse(k.name()), Some(k));
            assert!(k.accepts_unit(k.si_unit()), "{k}");
            assert!(k.accepts_unit(k.report_unit()), "{k}");
        }
        assert_eq!(Kind::parse("torque"), None);
    }

    #[test]
    fn exact_representations_round_trip() {
        // degrees: values that came from round numbers print as such
        assert_eq!(
            exact_in(30f64.to_radians(), Scale::Deg).as_deref(),
            Some("30")
        );
        assert_eq!(exact_in(0.0125, Scale::Milli).as_deref(), Some("12.5"));
        // many arbitrary values: whatever is returned converts back exactly
        let mut found = 0;
        let mut x = 0.123_456_789_f64;
        for _ in 0..2000 {
            x = (x * 9301.0 + 0.4929).fract();
            for scale in [Scale::Milli, Scale::Centi, Scale::Deg] {
                let si = x * 0.05 - 0.01;
                if let Some(s) = exact_in(si, scale) {
                    let v: Real = s.parse().unwrap();
                    assert_eq!(scale.to_si(v), si, "{s}");
                    found += 1;
                }
            }
        }
        assert!(found > 5000, "{found}");
    }

    #[test]
    fn posture_columns() {
        assert_eq!(
            parse_column("q.wrist_flex").unwrap(),
            Col::Q("wrist_flex".into(), true)
        );
        assert_eq!(parse_column("q.a[rad]").unwrap(), Col::Q("a".into(), false));
        assert_eq!(parse_column("q.a[deg]").unwrap(), Col::Q("a".into(), true));
        assert_eq!(parse_column("q.a[mm]").unwrap_err().0, Fault::UnitMismatch);
        assert_eq!(parse_column("q.").unwrap_err().0, Fault::UnknownColumn);
        assert_eq!(parse_column("angle").unwrap_err().0, Fault::UnknownColumn);
    }

    /// Mangled files (characters inserted, replaced, cut) give errors or
    /// sets, never panics.
    #[test]
    fn never_panics_on_mangled_input() {
        let manifest = include_str!("../tests/data/index_passive/measurements.toml");
        let torques = include_str!("../tests/data/index_passive/torques.csv");
        let arms = include_str!("../tests/data/index_passive/arms.csv");
        let dir = Path::new("set");
        let run = |m: &str, t: &str| {
            let mut load = |p: &Path| -> Result<String, MeasureError> {
                let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
                Ok(match name {
                    MANIFEST => m,
                    "torques.csv" => t,
                    _ => arms,
                }
                .to_string())
            };
            read_with(dir, &mut load).is_err()
        };
        assert!(!run(manifest, torques));
        let edits = [
            ",", "\"", "#", "\n", "x", "-", "e9999", "\r\n", "[", "=", "", "\u{feff}",
        ];
        let (mut n, mut errors) = (0, 0);
        for (text, is_manifest) in [(torques, false), (manifest, true)] {
            let cuts: Vec<usize> = text.char_indices().map(|(i, _)| i).collect();
            for (k, &i) in cuts.iter().enumerate() {
                let next = cuts.get(k + 1).copied().unwrap_or(text.len());
                for e in edits {
                    // insert before character k, and replace it
                    for t in [
                        format!("{}{e}{}", &text[..i], &text[i..]),
                        format!("{}{e}{}", &text[..i], &text[next..]),
                    ] {
                        let failed = if is_manifest {
                            run(&t, torques)
                        } else {
                            run(manifest, &t)
                        };
                        n += 1;
                        errors += failed as usize;
                    }
                }
                let failed = if is_manifest {
                    run(&text[..i], torques)
                } else {
                    run(manifest, &text[..i])
                };
                n += 1;
                errors += failed as usize;
            }
        }
        assert!(errors > n / 4, "{errors} of {n}");
    }

    /// A channel sd with no exact value in the channel's unit is written in
    /// SI with `sd_unit`, and reads back bit for bit.
    #[test]
    fn channel_sd_falls_back_to_sd_unit() {
        let mut sd = 0.001_234_567_f64;
        while exact_in(sd, Scale::Milli).is_some() {
            sd = next_toward(sd, true);
        }
        let set = MeasurementSet {
            name: "sd".into(),
            description: String::new(),
            source: String::new(),
            dir: PathBuf::new(),
            trials: vec![Trial {
                id: "t".into(),
                group: "t".into(),
                forearm: None,
                conditions: BTreeMap::new(),
                motion: None,
            }],
            channels: vec![Channel {
                kind: Kind::MomentArm,
                file: "a.csv".into(),
                unit: "mm".into(),
                sd: Some(sd),
            }],
            observations: vec![Observation {
                kind: Kind::MomentArm,
                trial: 0,
                muscle: Some("FDP2".into()),
                coordinate: Some("mcp2_flex".into()),
                value: 0.01,
                sd: Some(sd),
                time: None,
                posture: vec![],
                masked: false,
                file: "a.csv".into(),
                line: 0,
            }],
        };
        let manifest = manifest_text(&set);
        assert!(manifest.contains("sd_unit = \"m\""), "{manifest}");
        let csv = csv_text(&set, "a.csv").unwrap();
        let mut load = |p: &Path| -> Result<String, MeasureError> {
            Ok(if p.ends_with(MANIFEST) {
                manifest.clone()
            } else {
                csv.clone()
            })
        };
        let back = read_with(Path::new(""), &mut load).unwrap();
        assert_eq!(back.channels[0].sd.map(f64::to_bits), Some(sd.to_bits()));
        assert!(back.same_data(&set));
    }

    #[test]
    fn numbers_print_short_and_exact() {
        for v in [0.0, -0.0, 30.0, 0.0125, 1e-7, 1e300, -2.5e-12, 123456789.0] {
            assert_eq!(fmt_num(v).parse::<Real>().unwrap().to_bits(), v.to_bits());
            assert_eq!(
                fmt_toml_float(v).parse::<Real>().unwrap().to_bits(),
                v.to_bits()
            );
        }
        assert_eq!(fmt_num(30.0), "30");
        assert_eq!(fmt_toml_float(2.0), "2.0");
    }
}
