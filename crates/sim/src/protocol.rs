//! Simulation protocols (TOML, docs/protocol.md): duration, which
//! coordinates move freely, which follow prescribed trajectories, the rest
//! locked; gravity; mechanism switches; the initial state; outputs.
//!
//! ```toml
//! format = "digitus-protocol"
//! version = 1
//! duration_s = 7.0
//! output_step_s = 0.01
//! free = ["2mcp_flexion", "2pm_flexion", "2md_flexion"]
//! [gravity]
//! assists = "flexion"          # or "-flexion", or vector_m_s2 = [..], or off = true
//! [mechanisms]
//! muscle_passive = true        # switch model mechanisms by name
//! [initial]
//! equilibrium = true           # free coordinates start at their static equilibrium
//! coordinates_deg = { "2mcp_flexion" = 40.0 }
//! [[prescribed]]
//! coordinate = "flexion"
//! start_deg = -60.0
//! blend_s = 0.1
//! pieces = [{ hold_s = 1.0 }, { ramp_deg_s = 20.0, to_deg = 60.0 }]
//! ```

use crate::system::MuscleStates;
use crate::trajectory::{Piece, Trajectory};
use digitus_math::Real;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The `format` value of a protocol file.
pub const FORMAT: &str = "digitus-protocol";

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileProtocol {
    format: String,
    version: i64,
    #[serde(default)]
    name: Option<String>,
    duration_s: Real,
    #[serde(default = "default_output_step")]
    output_step_s: Real,
    #[serde(default)]
    free: Vec<String>,
    #[serde(default)]
    gravity: Option<FileGravity>,
    #[serde(default)]
    mechanisms: BTreeMap<String, FileSwitch>,
    #[serde(default)]
    initial: FileInitial,
    #[serde(default)]
    prescribed: Vec<FilePrescribed>,
    #[serde(default)]
    tolerance: Option<Real>,
    #[serde(default)]
    muscles: FileMuscles,
    #[serde(default)]
    outputs: FileOutputs,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct FileMuscles {
    #[serde(default)]
    states: Option<String>,
    #[serde(default)]
    excitation: BTreeMap<String, Real>,
    #[serde(default)]
    minimum_activation: Option<Real>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileOutputs {
    #[serde(default = "yes")]
    passive_torques: bool,
    #[serde(default = "yes")]
    muscle_forces: bool,
}

impl Default for FileOutputs {
    fn default() -> Self {
        Self {
            passive_torques: true,
            muscle_forces: true,
        }
    }
}

/// A mechanism switch: on/off, or for a `muscle_passive` mechanism also
/// its muscles and length dependence.
#[derive(Deserialize)]
#[serde(untagged)]
enum FileSwitch {
    On(bool),
    Muscles {
        #[serde(default = "yes")]
        enabled: bool,
        #[serde(default)]
        muscles: Option<Vec<String>>,
        #[serde(default)]
        length_dependent: Option<bool>,
    },
}

fn yes() -> bool {
    true
}

fn default_output_step() -> Real {
    0.01
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileGravity {
    #[serde(default)]
    assists: Option<String>,
    #[serde(default)]
    vector_m_s2: Option<[Real; 3]>,
    #[serde(default)]
    off: bool,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct FileInitial {
    #[serde(default)]
    equilibrium: bool,
    #[serde(default)]
    coordinates_deg: BTreeMap<String, Real>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FilePrescribed {
    coordinate: String,
    #[serde(default)]
    start_deg: Option<Real>,
    #[serde(default = "default_blend")]
    blend_s: Real,
    #[serde(default)]
    pieces: Vec<FilePiece>,
    #[serde(default)]
    motion: Option<String>,
    #[serde(default)]
    column: Option<String>,
}

fn default_blend() -> Real {
    0.1
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FilePiece {
    #[serde(default)]
    hold_s: Option<Real>,
    #[serde(default)]
    ramp_deg_s: Option<Real>,
    #[serde(default)]
    to_deg: Option<Real>,
    #[serde(default)]
    spline: Option<FileSpline>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSpline {
    time_s: Vec<Real>,
    value_deg: Vec<Real>,
}

/// How gravity is set for the run.
#[derive(Clone, Debug, PartialEq)]
pub enum GravitySetting {
    /// The model's own gravity mechanisms.
    Model,
    /// None.
    Off,
    /// A vector in the ground frame [m/s²].
    Vector([Real; 3]),
    /// 9.80665 m/s² along the motion that the coordinate's positive
    /// (`sign` +1) or negative (−1) direction gives the mass centre of the
    /// segments it moves, at the model's default posture with the
    /// protocol's initial coordinates (prescribed coordinates at their
    /// defaults): a hand held so that gravity assists (say) wrist flexion,
    /// whatever the model's ground.
    Assists {
        /// Coordinate name.
        coordinate: String,
        /// +1 or −1.
        sign: Real,
    },
}

/// A prescribed coordinate.
#[derive(Clone, Debug)]
pub struct Prescribed {
    /// Coordinate name.
    pub coordinate: String,
    /// Its trajectory [rad].
    pub trajectory: Trajectory,
}

/// A parsed protocol.
#[derive(Clone, Debug)]
pub struct Protocol {
    /// Name.
    pub name: String,
    /// Duration [s].
    pub duration: Real,
    /// Output interval [s].
    pub output_step: Real,
    /// Free coordinates.
    pub free: Vec<String>,
    /// Gravity.
    pub gravity: GravitySetting,
    /// Mechanisms switched on (true) or off.
    pub mechanisms: Vec<(String, bool)>,
    /// For `muscle_passive` mechanisms: their muscles and length
    /// dependence, when the protocol sets them.
    pub muscle_passive: Vec<(String, Option<Vec<String>>, Option<bool>)>,
    /// Start the free coordinates at static equilibrium.
    pub equilibrium: bool,
    /// Initial (and locked) coordinate values [deg as given, rad inside].
    pub initial: Vec<(String, Real)>,
    /// Prescribed coordinates.
    pub prescribed: Vec<Prescribed>,
    /// Relative tolerance of the integrator (default 1e-6).
    pub tolerance: Real,
    /// Muscle states: equilibrium or dynamic, with excitations.
    pub muscle_states: MuscleStates,
    /// Write the passive generalised forces.
    pub output_passive_torques: bool,
    /// Write the muscles' tendon forces.
    pub output_muscle_forces: bool,
}

/// Parse protocol text; `file` names the source in errors.
pub fn parse(text: &str, file: Option<&Path>) -> Result<Protocol, String> {
    let at = file
        .map(|p| format!("{}: ", p.display()))
        .unwrap_or_default();
    let raw: FileProtocol = toml::from_str(text).map_err(|e| {
        let line = e
            .span()
            .map(|s| text[..s.start].lines().count().max(1))
            .map(|l| format!("line {l}: "))
            .unwrap_or_default();
        format!("{at}{line}{}", e.message())
    })?;
    let fail = |m: String| format!("{at}{m}");
    if raw.format != FORMAT || raw.version != 1 {
        return Err(fail(format!(
            "expected format = \"{FORMAT}\" and version = 1, got \"{}\" {}",
            raw.format, raw.version
        )));
    }
    let positive = |v: Real| v.is_finite() && v > 0.0;
    if !(positive(raw.duration_s) && positive(raw.output_step_s)) {
        return Err(fail("duration_s and output_step_s must be positive".into()));
    }
    let gravity = match raw.gravity {
        None => GravitySetting::Model,
        Some(FileGravity {
            off: true,
            assists: None,
            vector_m_s2: None,
        }) => GravitySetting::Off,
        Some(FileGravity {
            off: false,
            assists: Some(a),
            vector_m_s2: None,
        }) => {
            let (sign, name) = match a.strip_prefix('-') {
                Some(n) => (-1.0, n.to_string()),
                None => (1.0, a.trim_start_matches('+').to_string()),
            };
            GravitySetting::Assists {
                coordinate: name,
                sign,
            }
        }
        Some(FileGravity {
            off: false,
            assists: None,
            vector_m_s2: Some(v),
        }) => GravitySetting::Vector(v),
        Some(_) => {
            return Err(fail(
                "[gravity]: give exactly one of assists, vector_m_s2 or off = true".into(),
            ));
        }
    };
    let mut prescribed = Vec::new();
    for p in raw.prescribed {
        if let Some(motion) = &p.motion {
            if !p.pieces.is_empty() || p.start_deg.is_some() {
                return Err(fail(format!(
                    "prescribed '{}': give either motion (with column) or start_deg with pieces, not both",
                    p.coordinate
                )));
            }
            let column = p.column.as_deref().unwrap_or(&p.coordinate);
            let trajectory = from_motion(file, motion, column)
                .map_err(|e| fail(format!("prescribed '{}': {e}", p.coordinate)))?;
            prescribed.push(Prescribed {
                coordinate: p.coordinate,
                trajectory,
            });
            continue;
        }
        let Some(start_deg) = p.start_deg else {
            return Err(fail(format!(
                "prescribed '{}': give start_deg and pieces, or motion = \"file.mot\"",
                p.coordinate
            )));
        };
        let mut pieces = Vec::new();
        for (i, fp) in p.pieces.iter().enumerate() {
            let piece = match (fp.hold_s, fp.ramp_deg_s, fp.to_deg, &fp.spline) {
                (Some(d), None, None, None) => Piece::Hold { duration: d },
                (None, Some(r), Some(to), None) => Piece::Ramp {
                    rate: r.to_radians(),
                    to: to.to_radians(),
                },
                (None, None, None, Some(s)) => Piece::Spline {
                    times: s.time_s.clone(),
                    values: s.value_deg.iter().map(|v| v.to_radians()).collect(),
                },
                _ => {
                    return Err(fail(format!(
                        "prescribed '{}' piece {}: give hold_s, or ramp_deg_s with to_deg, or spline = {{ time_s, value_deg }}",
                        p.coordinate,
                        i + 1
                    )));
                }
            };
            pieces.push(piece);
        }
        let trajectory = Trajectory::new(start_deg.to_radians(), &pieces, p.blend_s)
            .map_err(|e| fail(format!("prescribed '{}': {e}", p.coordinate)))?;
        prescribed.push(Prescribed {
            coordinate: p.coordinate,
            trajectory,
        });
    }
    let tolerance = raw.tolerance.unwrap_or(1e-6);
    if !(tolerance > 0.0 && tolerance < 0.1) {
        return Err(fail(format!(
            "tolerance must lie in (0, 0.1), got {tolerance}"
        )));
    }
    let muscle_states = match raw.muscles.states.as_deref() {
        None | Some("dynamic") => MuscleStates::Dynamic {
            excitations: raw.muscles.excitation.into_iter().collect(),
            minimum_activation: raw.muscles.minimum_activation,
        },
        Some("equilibrium") => {
            if !raw.muscles.excitation.is_empty() || raw.muscles.minimum_activation.is_some() {
                return Err(fail(
                    "[muscles]: states = \"equilibrium\" is passive (zero activation): it takes no excitation or minimum_activation".into(),
                ));
            }
            MuscleStates::Equilibrium
        }
        Some(other) => {
            return Err(fail(format!(
                "[muscles] states: expected \"dynamic\" or \"equilibrium\", got \"{other}\""
            )));
        }
    };
    if let Some(a) = raw.muscles.minimum_activation
        && !(0.0..1.0).contains(&a)
    {
        return Err(fail(format!(
            "[muscles] minimum_activation must lie in [0, 1), got {a}"
        )));
    }
    Ok(Protocol {
        name: raw.name.unwrap_or_else(|| "protocol".into()),
        duration: raw.duration_s,
        output_step: raw.output_step_s,
        free: raw.free,
        gravity,
        mechanisms: raw
            .mechanisms
            .iter()
            .map(|(k, v)| {
                let on = match v {
                    FileSwitch::On(b) => *b,
                    FileSwitch::Muscles { enabled, .. } => *enabled,
                };
                (k.clone(), on)
            })
            .collect(),
        muscle_passive: raw
            .mechanisms
            .into_iter()
            .filter_map(|(k, v)| match v {
                FileSwitch::Muscles {
                    muscles,
                    length_dependent,
                    ..
                } => Some((k, muscles, length_dependent)),
                FileSwitch::On(_) => None,
            })
            .collect(),
        equilibrium: raw.initial.equilibrium,
        initial: raw
            .initial
            .coordinates_deg
            .into_iter()
            .map(|(k, v)| (k, v.to_radians()))
            .collect(),
        prescribed,
        tolerance,
        muscle_states,
        output_passive_torques: raw.outputs.passive_torques,
        output_muscle_forces: raw.outputs.muscle_forces,
    })
}

/// A trajectory through the samples of one column of a motion file
/// (.mot/.sto/.csv; angles converted as its header says), the protocol's
/// t = 0 at the file's first row; `motion` is relative to the protocol
/// file's folder.
fn from_motion(protocol: Option<&Path>, motion: &str, column: &str) -> Result<Trajectory, String> {
    let path = match protocol.and_then(Path::parent) {
        Some(dir) => dir.join(motion),
        None => Path::new(motion).to_path_buf(),
    };
    let table = digitus_motion::read_file(&path).map_err(|e| e.to_string())?;
    let table = digitus_motion::coordinates_si(&table, &[column]).map_err(|e| e.to_string())?;
    let time = table
        .time()
        .ok_or_else(|| format!("{}: no time column", path.display()))?
        .to_vec();
    let values = table.column(column).ok_or_else(|| {
        format!(
            "{}: no column '{column}' (columns: {})",
            path.display(),
            table.labels().join(", ")
        )
    })?;
    if time.len() < 2 {
        return Err(format!("{}: needs at least two rows", path.display()));
    }
    let t0 = time[0];
    let times: Vec<Real> = time.iter().map(|t| t - t0).collect();
    Trajectory::new(
        values[0],
        &[Piece::Spline {
            times,
            values: values.clone(),
        }],
        0.0,
    )
    .map_err(|e| format!("{}: column '{column}': {e}", path.display()))
}

/// Read a protocol file.
pub fn read(path: &Path) -> Result<Protocol, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    parse(&text, Some(path))
}
