//! The native model file: TOML, versioned, units in the key names
//! (`_m`, `_deg`, `_kg`, `_kg_m2`, `_kg_m3`). See docs/model-format.md.
//!
//! Reading checks everything a model must satisfy and reports the file,
//! line, column and key of the first problem: TOML syntax, unknown keys,
//! wrong types, dangling names, unphysical values.

use crate::error::{Location, ModelError};
use crate::mechanism::{
    Bushing, CoordinateLimit, ForearmOrientation, Gravity, JointExponential, JointSpringDamper,
    Mechanism, MechanismKind, MusclePassive, SegmentFrame, Wrapping,
};
use crate::model::Model;
use crate::muscle::{MuscleDef, ObstacleDef, PointDef, PointDefKind, TendonOrigin};
use crate::scale::Subject;
use digitus_body::{
    AxisMotion, AxisSpec, BodyError, CoordinateSpec, CouplerSpec, ElementKind, JointSpec,
    LandmarkSpec, MassProperties, MassSpec, SegmentSpec, SkeletonSpec,
};
use digitus_math::function::Function;
use digitus_math::{Iso3, Mat3, Real, Vec3, pose, rotation_xyz, xyz_angles};
use digitus_muscle::MuscleTendon;
use digitus_path::Shape;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::ops::Range;
use std::path::Path;
use toml::Spanned;

/// The `format` value of a digitus model file.
pub const FORMAT: &str = "digitus-model";
/// The format version this build reads and writes.
pub const VERSION: i64 = 1;

type S<T> = Spanned<T>;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileModel {
    format: S<String>,
    version: S<i64>,
    name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    subject: Option<FileSubject>,
    #[serde(default, rename = "segment")]
    segments: Vec<FileSegment>,
    #[serde(default, rename = "coordinate")]
    coordinates: Vec<FileCoordinate>,
    #[serde(default, rename = "joint")]
    joints: Vec<FileJoint>,
    #[serde(default, rename = "landmark", skip_serializing_if = "Vec::is_empty")]
    landmarks: Vec<FileLandmark>,
    #[serde(default, rename = "mechanism", skip_serializing_if = "Vec::is_empty")]
    mechanisms: Vec<FileMechanism>,
    #[serde(default, rename = "obstacle", skip_serializing_if = "Vec::is_empty")]
    obstacles: Vec<FileObstacle>,
    #[serde(default, rename = "muscle", skip_serializing_if = "Vec::is_empty")]
    muscles: Vec<FileMuscle>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileObstacle {
    name: S<String>,
    segment: String,
    position_m: [Real; 3],
    #[serde(default)]
    rotation_deg: [Real; 3],
    /// sphere | cylinder | ellipsoid | torus | ring
    shape: S<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    radius_m: Option<Real>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    half_length_m: Option<Real>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    semi_axes_m: Option<[Real; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    ring_radius_m: Option<Real>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    tube_radius_m: Option<Real>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    through: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    hint_m: Option<[Real; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    skip_when_end_inside: Option<bool>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileMuscle {
    name: S<String>,
    #[serde(rename = "point")]
    points: Vec<FilePoint>,
    #[serde(default, rename = "wrap", skip_serializing_if = "Vec::is_empty")]
    wraps: Vec<FileWrap>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    origin_on: Option<FileTendonOrigin>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    hill: Option<MuscleTendon>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FilePoint {
    segment: String,
    position_m: [Real; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    active_when: Option<FileCondition>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    moving: Option<FileMoving>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileCondition {
    coordinate: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    range_deg: Option<[Real; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    range_m: Option<[Real; 2]>,
}

#[derive(Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct FileMoving {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    x: Option<FileMovingComponent>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    y: Option<FileMovingComponent>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    z: Option<FileMovingComponent>,
}

/// position component [m] = function(coordinate [rad or m])
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileMovingComponent {
    coordinate: String,
    function: Function,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileWrap {
    obstacle: String,
    /// 1-based number of the point the obstacle follows
    after_point: usize,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileTendonOrigin {
    muscle: String,
    distal_length_m: Real,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSubject {
    hand_length_m: S<Real>,
    hand_breadth_m: S<Real>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSegment {
    name: S<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    frustum: Option<FileFrustum>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    cuboid: Option<FileCuboid>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    inertial: Option<FileInertial>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileFrustum {
    length_m: Real,
    proximal_radius_m: Real,
    distal_radius_m: Real,
    density_kg_m3: Real,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileCuboid {
    length_m: Real,
    width_m: Real,
    depth_m: Real,
    density_kg_m3: Real,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileInertial {
    mass_kg: Real,
    com_m: [Real; 3],
    /// [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] about the centre of mass.
    inertia_kg_m2: [Real; 6],
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileCoordinate {
    name: S<String>,
    #[serde(rename = "type", default = "rotational")]
    kind: S<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    range_deg: Option<S<[Real; 2]>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    default_deg: Option<S<Real>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    range_m: Option<S<[Real; 2]>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    default_m: Option<S<Real>>,
    #[serde(default = "yes")]
    clamped: bool,
    #[serde(default)]
    locked: bool,
}

fn rotational() -> S<String> {
    Spanned::new(0..0, "rotational".into())
}
fn yes() -> bool {
    true
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileJoint {
    name: S<String>,
    #[serde(rename = "type")]
    kind: S<String>,
    parent: S<String>,
    child: S<String>,
    #[serde(default)]
    position_m: [Real; 3],
    #[serde(default)]
    rotation_deg: [Real; 3],
    #[serde(default, skip_serializing_if = "is_zero3")]
    child_position_m: [Real; 3],
    #[serde(default, skip_serializing_if = "is_zero3")]
    child_rotation_deg: [Real; 3],
    #[serde(default, rename = "axis", skip_serializing_if = "Vec::is_empty")]
    axes: Vec<FileAxis>,
}

fn is_zero3(v: &[Real; 3]) -> bool {
    v.iter().all(|x| *x == 0.0)
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileAxis {
    coordinate: S<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    rotation: Option<[Real; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    translation: Option<[Real; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    function: Option<Function>,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileLandmark {
    name: S<String>,
    segment: S<String>,
    position_m: [Real; 3],
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileMechanism {
    name: S<String>,
    kind: S<String>,
    #[serde(default = "yes")]
    enabled: bool,
    /// gravity: `pronated`, `supinated` or `neutral`
    #[serde(default, skip_serializing_if = "Option::is_none")]
    forearm: Option<S<String>>,
    /// gravity: any vector in the forearm frame
    #[serde(default, skip_serializing_if = "Option::is_none")]
    gravity_m_s2: Option<[Real; 3]>,
    #[serde(default, rename = "coupler", skip_serializing_if = "Option::is_none")]
    couplers: Option<Vec<FileCoupler>>,
    #[serde(default, rename = "joint", skip_serializing_if = "Option::is_none")]
    springs: Option<Vec<FileSpring>>,
    #[serde(default, rename = "limit", skip_serializing_if = "Option::is_none")]
    limits: Option<Vec<FileLimit>>,
    #[serde(default, rename = "bushing", skip_serializing_if = "Option::is_none")]
    bushings: Option<Vec<FileBushing>>,
    #[serde(
        default,
        rename = "exponential",
        skip_serializing_if = "Option::is_none"
    )]
    exponentials: Option<Vec<FileExponential>>,
    /// muscle_passive: the muscles (all with Hill models if omitted);
    /// wrapping: the muscles the switch applies to (all if omitted)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    muscles: Option<Vec<String>>,
    /// muscle_passive: false replaces the forces by single-joint curves
    #[serde(default, skip_serializing_if = "Option::is_none")]
    length_dependent: Option<bool>,
    /// muscle_passive: the posture the single-joint curves are sampled at
    /// (degrees; metres for translational coordinates)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    reference_deg: Option<std::collections::BTreeMap<String, Real>>,
    /// muscle_passive: scale of the torques (default 1)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    scale: Option<Real>,
}

/// τ = k₁(e^(−k₂(q − q₁)) − 1) − k₃(e^(k₄(q − q₂)) − 1) − c q̇
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileExponential {
    coordinate: S<String>,
    /// [k₁ N·m, k₂ 1/rad, q₁ deg]
    extension: [Real; 3],
    /// [k₃ N·m, k₄ 1/rad, q₂ deg]
    flexion: [Real; 3],
    #[serde(default)]
    damping_nms_per_rad: Real,
}

/// A coordinate-limit force: rotational keys with `range_deg`,
/// translational ones with `range_m`.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileLimit {
    coordinate: S<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    range_deg: Option<[Real; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    range_m: Option<[Real; 2]>,
    /// [below the lower limit, above the upper limit]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    stiffness_nm_per_rad: Option<[Real; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    stiffness_n_per_m: Option<[Real; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    damping_nms_per_rad: Option<Real>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    damping_ns_per_m: Option<Real>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    transition_deg: Option<Real>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    transition_m: Option<Real>,
}

/// A bushing: moments [N·m] as functions of the X-Y-Z deflection angles
/// [rad], forces [N] of the deflections [m].
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileBushing {
    name: String,
    segment1: String,
    position1_m: [Real; 3],
    #[serde(default)]
    rotation1_deg: [Real; 3],
    segment2: String,
    position2_m: [Real; 3],
    #[serde(default)]
    rotation2_deg: [Real; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    moment_x_nm: Option<Function>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    moment_y_nm: Option<Function>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    moment_z_nm: Option<Function>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    force_x_n: Option<Function>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    force_y_n: Option<Function>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    force_z_n: Option<Function>,
    #[serde(default, skip_serializing_if = "is_zero3")]
    rotational_damping_nms_per_rad: [Real; 3],
    #[serde(default, skip_serializing_if = "is_zero3")]
    translational_damping_ns_per_m: [Real; 3],
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileCoupler {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    name: Option<String>,
    dependent: S<String>,
    independent: S<String>,
    function: Function,
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSpring {
    coordinate: S<String>,
    stiffness_nm_per_rad: Real,
    damping_nms_per_rad: Real,
    #[serde(default)]
    rest_deg: Real,
}

/// Converts byte spans into line and column.
struct Source<'a> {
    text: &'a str,
    file: Option<&'a Path>,
}

impl Source<'_> {
    fn at(&self, span: Option<Range<usize>>) -> Location {
        let mut loc = Location {
            file: self.file.map(Path::to_path_buf),
            line: None,
            column: None,
        };
        if let Some(span) = span.filter(|s| {
            s.start < self.text.len() || (s.start == 0 && s.end == 0 && !self.text.is_empty())
        }) {
            let before = &self.text[..span.start.min(self.text.len())];
            let line = before.matches('\n').count() + 1;
            let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            loc.line = Some(line);
            loc.column = Some(col);
        }
        loc
    }
    fn error(&self, span: Option<Range<usize>>, message: String) -> ModelError {
        ModelError::File {
            location: self.at(span),
            message,
        }
    }
}

/// Spans of the elements' fields, to place skeleton errors on their line.
#[derive(Default)]
struct Spans(HashMap<(ElementKind, usize, &'static str), Range<usize>>);

impl Spans {
    fn put(&mut self, kind: ElementKind, index: usize, field: &'static str, span: Range<usize>) {
        self.0.insert((kind, index, field), span);
    }
    fn find(&self, kind: ElementKind, index: usize, field: &'static str) -> Option<Range<usize>> {
        self.0
            .get(&(kind, index, field))
            .or_else(|| self.0.get(&(kind, index, "name")))
            .cloned()
    }
}

fn vec3(v: [Real; 3]) -> Vec3 {
    Vec3::new(v[0], v[1], v[2])
}

fn frame(position: [Real; 3], rotation_deg: [Real; 3]) -> Iso3 {
    pose(
        vec3(position),
        rotation_xyz(rotation_deg.map(Real::to_radians)),
    )
}

/// Read a model from TOML text; `file` names the source in errors.
pub fn from_str(text: &str, file: Option<&Path>) -> Result<Model, ModelError> {
    let src = Source { text, file };
    let raw: FileModel =
        toml::from_str(text).map_err(|e| src.error(e.span(), e.message().trim().to_string()))?;
    if raw.format.get_ref() != FORMAT {
        return Err(src.error(
            Some(raw.format.span()),
            format!(
                "key 'format': expected \"{FORMAT}\", got \"{}\"",
                raw.format.get_ref()
            ),
        ));
    }
    if *raw.version.get_ref() != VERSION {
        return Err(src.error(
            Some(raw.version.span()),
            format!(
                "key 'version': this digitus reads model format version {VERSION}, the file has {}",
                raw.version.get_ref()
            ),
        ));
    }
    let mut spans = Spans::default();
    let subject = match &raw.subject {
        Some(s) => Some(
            Subject::new(*s.hand_length_m.get_ref(), *s.hand_breadth_m.get_ref())
                .map_err(|e| src.error(Some(s.hand_length_m.span()), format!("[subject]: {e}")))?,
        ),
        None => None,
    };

    let mut spec = SkeletonSpec::default();
    for (i, s) in raw.segments.iter().enumerate() {
        spans.put(ElementKind::Segment, i, "name", s.name.span());
        let name = s.name.get_ref();
        let mass = match (&s.frustum, &s.cuboid, &s.inertial) {
            (None, None, None) => MassSpec::None,
            (Some(f), None, None) => MassSpec::Frustum {
                length: f.length_m,
                proximal_radius: f.proximal_radius_m,
                distal_radius: f.distal_radius_m,
                density: f.density_kg_m3,
            },
            (None, Some(c), None) => MassSpec::Cuboid {
                length: c.length_m,
                width: c.width_m,
                depth: c.depth_m,
                density: c.density_kg_m3,
            },
            (None, None, Some(m)) => {
                let [xx, yy, zz, xy, xz, yz] = m.inertia_kg_m2;
                MassSpec::Explicit(MassProperties {
                    mass: m.mass_kg,
                    com: vec3(m.com_m),
                    inertia: Mat3::new(xx, xy, xz, xy, yy, yz, xz, yz, zz),
                })
            }
            _ => {
                return Err(src.error(
                    Some(s.name.span()),
                    format!(
                        "segment '{name}': give at most one of 'frustum', 'cuboid' or 'inertial'"
                    ),
                ));
            }
        };
        let dims_ok = match &mass {
            MassSpec::Frustum {
                length,
                proximal_radius,
                distal_radius,
                density,
            } => [*length, *proximal_radius, *distal_radius, *density]
                .iter()
                .all(|x| x.is_finite() && *x >= 0.0),
            MassSpec::Cuboid {
                length,
                width,
                depth,
                density,
            } => [*length, *width, *depth, *density]
                .iter()
                .all(|x| x.is_finite() && *x >= 0.0),
            _ => true,
        };
        if !dims_ok {
            return Err(src.error(
                Some(s.name.span()),
                format!(
                    "segment '{name}': solid dimensions and density must be finite and non-negative"
                ),
            ));
        }
        spec.segments.push(SegmentSpec {
            name: name.clone(),
            mass,
        });
    }

    for (i, c) in raw.coordinates.iter().enumerate() {
        spans.put(ElementKind::Coordinate, i, "name", c.name.span());
        let name = c.name.get_ref();
        let (motion, unit, range, default, to_si): (_, _, _, _, fn(Real) -> Real) = match c
            .kind
            .get_ref()
            .as_str()
        {
            "rotational" => (
                AxisMotion::Rotation,
                "deg",
                &c.range_deg,
                &c.default_deg,
                Real::to_radians,
            ),
            "translational" => (
                AxisMotion::Translation,
                "m",
                &c.range_m,
                &c.default_m,
                |x| x,
            ),
            other => {
                return Err(src.error(
                    Some(c.kind.span()),
                    format!("coordinate '{name}': key 'type': expected \"rotational\" or \"translational\", got \"{other}\""),
                ));
            }
        };
        let wrong = match motion {
            AxisMotion::Rotation => c.range_m.is_some() || c.default_m.is_some(),
            AxisMotion::Translation => c.range_deg.is_some() || c.default_deg.is_some(),
        };
        if wrong {
            return Err(src.error(
                Some(c.name.span()),
                format!(
                    "coordinate '{name}': a {} coordinate takes range_{unit} and default_{unit}",
                    c.kind.get_ref()
                ),
            ));
        }
        let range = range.as_ref().ok_or_else(|| {
            src.error(
                Some(c.name.span()),
                format!("coordinate '{name}': missing key 'range_{unit}' = [min, max]"),
            )
        })?;
        spans.put(ElementKind::Coordinate, i, "range", range.span());
        let r = range.get_ref().map(to_si);
        let d = match default {
            Some(d) => {
                spans.put(ElementKind::Coordinate, i, "default", d.span());
                to_si(*d.get_ref())
            }
            None => 0.0_f64.clamp(r[0].min(r[1]), r[1].max(r[0])),
        };
        spec.coordinates.push(CoordinateSpec {
            name: name.clone(),
            motion,
            range: r,
            default: d,
            clamped: c.clamped,
            locked: c.locked,
        });
    }

    for (i, j) in raw.joints.iter().enumerate() {
        spans.put(ElementKind::Joint, i, "name", j.name.span());
        spans.put(ElementKind::Joint, i, "parent", j.parent.span());
        spans.put(ElementKind::Joint, i, "child", j.child.span());
        let name = j.name.get_ref();
        let expected = match j.kind.get_ref().as_str() {
            "weld" => Some(0),
            "revolute" | "slider" => Some(1),
            "universal" => Some(2),
            "custom" => None,
            other => {
                return Err(src.error(
                    Some(j.kind.span()),
                    format!("joint '{name}': key 'type': expected weld, revolute, slider, universal or custom, got \"{other}\""),
                ));
            }
        };
        if let Some(n) = expected.filter(|n| *n != j.axes.len()) {
            return Err(src.error(
                Some(j.kind.span()),
                format!(
                    "joint '{name}': a {} joint has {n} [[joint.axis]] entries, found {}",
                    j.kind.get_ref(),
                    j.axes.len()
                ),
            ));
        }
        let mut axes = Vec::new();
        for (k, a) in j.axes.iter().enumerate() {
            if k == 0 {
                spans.put(ElementKind::Joint, i, "axes", a.coordinate.span());
            }
            let (motion, dir) = match (a.rotation, a.translation) {
                (Some(d), None) => (AxisMotion::Rotation, d),
                (None, Some(d)) => (AxisMotion::Translation, d),
                _ => {
                    return Err(src.error(
                        Some(a.coordinate.span()),
                        format!("joint '{name}' axis {}: give exactly one of 'rotation' or 'translation' (a direction)", k + 1),
                    ));
                }
            };
            if j.kind.get_ref() == "revolute" && motion != AxisMotion::Rotation
                || j.kind.get_ref() == "slider" && motion != AxisMotion::Translation
            {
                return Err(src.error(
                    Some(a.coordinate.span()),
                    format!(
                        "joint '{name}': a {} joint needs a {} axis",
                        j.kind.get_ref(),
                        if motion == AxisMotion::Rotation {
                            "translation"
                        } else {
                            "rotation"
                        }
                    ),
                ));
            }
            axes.push(AxisSpec {
                motion,
                direction: vec3(dir),
                coordinate: a.coordinate.get_ref().clone(),
                function: a.function.clone().unwrap_or_else(Function::identity),
            });
        }
        spec.joints.push(JointSpec {
            name: name.clone(),
            parent: j.parent.get_ref().clone(),
            child: j.child.get_ref().clone(),
            frame_in_parent: frame(j.position_m, j.rotation_deg),
            frame_in_child: frame(j.child_position_m, j.child_rotation_deg),
            axes,
        });
    }

    for (i, l) in raw.landmarks.iter().enumerate() {
        spans.put(ElementKind::Landmark, i, "name", l.name.span());
        spans.put(ElementKind::Landmark, i, "segment", l.segment.span());
        spec.landmarks.push(LandmarkSpec {
            name: l.name.get_ref().clone(),
            segment: l.segment.get_ref().clone(),
            position: vec3(l.position_m),
        });
    }

    let mut mechanisms = Vec::new();
    let mut coupler_count = 0;
    for m in &raw.mechanisms {
        let name = m.name.get_ref().clone();
        let fail = |span: Range<usize>, msg: String| {
            src.error(Some(span), format!("mechanism '{name}': {msg}"))
        };
        let kind = m.kind.get_ref().as_str();
        // each kind takes its own keys only
        let present = [
            (
                "forearm/gravity_m_s2",
                m.forearm.is_some() || m.gravity_m_s2.is_some(),
            ),
            ("joint", m.springs.is_some()),
            ("coupler", m.couplers.is_some()),
            ("limit", m.limits.is_some()),
            ("bushing", m.bushings.is_some()),
            ("exponential", m.exponentials.is_some()),
            ("muscles", m.muscles.is_some()),
            (
                "length_dependent/reference_deg/scale",
                m.length_dependent.is_some() || m.reference_deg.is_some() || m.scale.is_some(),
            ),
        ];
        let own: &[&str] = match kind {
            "gravity" => &["forearm/gravity_m_s2"],
            "joint_viscoelastic" => &["joint"],
            "coordinate_coupling" => &["coupler"],
            "coordinate_limit" => &["limit"],
            "bushing" => &["bushing"],
            "joint_exponential" => &["exponential"],
            "muscle_passive" => &["muscles", "length_dependent/reference_deg/scale"],
            "wrapping" => &["muscles"],
            _ => &[],
        };
        if let Some((key, _)) = present.iter().find(|(k, p)| *p && !own.contains(k)) {
            return Err(fail(
                m.kind.span(),
                format!("key '{key}' does not belong to a {kind} mechanism"),
            ));
        }
        let mk = match kind {
            "gravity" => {
                let g = match (&m.forearm, m.gravity_m_s2) {
                    (Some(f), None) => Gravity::Forearm(ForearmOrientation::parse(f.get_ref()).ok_or_else(|| {
                        fail(f.span(), format!("key 'forearm': expected pronated, supinated or neutral, got \"{}\"", f.get_ref()))
                    })?),
                    (None, Some(v)) => Gravity::Vector(vec3(v)),
                    _ => return Err(fail(m.kind.span(), "give exactly one of 'forearm' or 'gravity_m_s2'".into())),
                };
                MechanismKind::Gravity(g)
            }
            "joint_viscoelastic" => {
                let mut list = Vec::new();
                for s in m.springs.iter().flatten() {
                    if !spec
                        .coordinates
                        .iter()
                        .any(|c| &c.name == s.coordinate.get_ref())
                    {
                        return Err(fail(
                            s.coordinate.span(),
                            format!("unknown coordinate '{}'", s.coordinate.get_ref()),
                        ));
                    }
                    if !(s.stiffness_nm_per_rad >= 0.0
                        && s.damping_nms_per_rad >= 0.0
                        && s.rest_deg.is_finite())
                    {
                        return Err(fail(
                            s.coordinate.span(),
                            "stiffness and damping must be finite and >= 0".into(),
                        ));
                    }
                    list.push(JointSpringDamper {
                        coordinate: s.coordinate.get_ref().clone(),
                        stiffness: s.stiffness_nm_per_rad,
                        damping: s.damping_nms_per_rad,
                        rest: s.rest_deg.to_radians(),
                    });
                }
                MechanismKind::JointViscoelastic(list)
            }
            "coordinate_coupling" => {
                let mut list = Vec::new();
                for c in m.couplers.iter().flatten() {
                    if m.enabled {
                        spans.put(
                            ElementKind::Coupler,
                            coupler_count,
                            "dependent",
                            c.dependent.span(),
                        );
                        spans.put(
                            ElementKind::Coupler,
                            coupler_count,
                            "independent",
                            c.independent.span(),
                        );
                        spans.put(
                            ElementKind::Coupler,
                            coupler_count,
                            "name",
                            c.dependent.span(),
                        );
                        coupler_count += 1;
                    }
                    list.push(CouplerSpec {
                        name: c.name.clone().unwrap_or_else(|| {
                            format!("{}_from_{}", c.dependent.get_ref(), c.independent.get_ref())
                        }),
                        dependent: c.dependent.get_ref().clone(),
                        independent: c.independent.get_ref().clone(),
                        function: c.function.clone(),
                    });
                }
                MechanismKind::CoordinateCoupling(list)
            }
            "coordinate_limit" => {
                let mut list = Vec::new();
                for l in m.limits.iter().flatten() {
                    list.push(read_limit(l).map_err(|e| fail(l.coordinate.span(), e))?);
                }
                MechanismKind::CoordinateLimit(list)
            }
            "bushing" => MechanismKind::Bushing(
                m.bushings
                    .iter()
                    .flatten()
                    .map(|b| Bushing {
                        name: b.name.clone(),
                        frame1: SegmentFrame {
                            segment: b.segment1.clone(),
                            frame: frame(b.position1_m, b.rotation1_deg),
                        },
                        frame2: SegmentFrame {
                            segment: b.segment2.clone(),
                            frame: frame(b.position2_m, b.rotation2_deg),
                        },
                        moment: [&b.moment_x_nm, &b.moment_y_nm, &b.moment_z_nm].map(Clone::clone),
                        force: [&b.force_x_n, &b.force_y_n, &b.force_z_n].map(Clone::clone),
                        rotational_damping: vec3(b.rotational_damping_nms_per_rad),
                        translational_damping: vec3(b.translational_damping_ns_per_m),
                    })
                    .collect(),
            ),
            "joint_exponential" => MechanismKind::JointExponential(
                m.exponentials
                    .iter()
                    .flatten()
                    .map(|e| JointExponential {
                        coordinate: e.coordinate.get_ref().clone(),
                        extension: [e.extension[0], e.extension[1], e.extension[2].to_radians()],
                        flexion: [e.flexion[0], e.flexion[1], e.flexion[2].to_radians()],
                        damping: e.damping_nms_per_rad,
                    })
                    .collect(),
            ),
            "muscle_passive" => {
                let mut reference = Vec::new();
                for (name, v) in m.reference_deg.iter().flatten() {
                    let c = spec
                        .coordinates
                        .iter()
                        .find(|c| &c.name == name)
                        .ok_or_else(|| {
                            fail(
                                m.kind.span(),
                                format!("reference_deg: unknown coordinate '{name}'"),
                            )
                        })?;
                    let v = match c.motion {
                        AxisMotion::Rotation => v.to_radians(),
                        AxisMotion::Translation => *v,
                    };
                    reference.push((name.clone(), v));
                }
                MechanismKind::MusclePassive(MusclePassive {
                    muscles: m.muscles.clone().unwrap_or_default(),
                    length_dependent: m.length_dependent.unwrap_or(true),
                    reference,
                    scale: m.scale.unwrap_or(1.0),
                })
            }
            "wrapping" => MechanismKind::Wrapping(Wrapping {
                muscles: m.muscles.clone().unwrap_or_default(),
            }),
            other => {
                return Err(fail(
                    m.kind.span(),
                    format!(
                        "key 'kind': expected gravity, joint_viscoelastic, coordinate_coupling, coordinate_limit, bushing, joint_exponential, muscle_passive or wrapping, got \"{other}\""
                    ),
                ));
            }
        };
        mechanisms.push(Mechanism {
            name,
            enabled: m.enabled,
            kind: mk,
        });
    }

    let mut obstacles = Vec::new();
    for o in &raw.obstacles {
        let name = o.name.get_ref();
        let need = |v: Option<Real>, key: &str| {
            v.ok_or_else(|| {
                src.error(
                    Some(o.shape.span()),
                    format!("obstacle '{name}': a {} needs '{key}'", o.shape.get_ref()),
                )
            })
        };
        let shape = match o.shape.get_ref().as_str() {
            "sphere" => Shape::Sphere {
                radius: need(o.radius_m, "radius_m")?,
            },
            "cylinder" => Shape::Cylinder {
                radius: need(o.radius_m, "radius_m")?,
                half_length: o.half_length_m,
            },
            "ellipsoid" => Shape::Ellipsoid {
                semi_axes: vec3(o.semi_axes_m.ok_or_else(|| {
                    src.error(
                        Some(o.shape.span()),
                        format!("obstacle '{name}': an ellipsoid needs 'semi_axes_m'"),
                    )
                })?),
            },
            "torus" => Shape::Torus {
                ring_radius: need(o.ring_radius_m, "ring_radius_m")?,
                tube_radius: need(o.tube_radius_m, "tube_radius_m")?,
                through: o.through.unwrap_or(false),
            },
            "ring" => Shape::Ring {
                radius: need(o.radius_m, "radius_m")?,
            },
            other => {
                return Err(src.error(
                    Some(o.shape.span()),
                    format!("obstacle '{name}': key 'shape': expected sphere, cylinder, ellipsoid, torus or ring, got \"{other}\""),
                ));
            }
        };
        obstacles.push(ObstacleDef {
            name: name.clone(),
            segment: o.segment.clone(),
            frame: frame(o.position_m, o.rotation_deg),
            shape,
            hint: o.hint_m.map(vec3),
            skip_when_end_inside: o.skip_when_end_inside.unwrap_or(false),
        });
    }
    let mut muscles = Vec::new();
    for m in &raw.muscles {
        let name = m.name.get_ref();
        let mut points = Vec::new();
        for (i, p) in m.points.iter().enumerate() {
            let kind = match (&p.active_when, &p.moving) {
                (None, None) => PointDefKind::Fixed,
                (Some(c), None) => {
                    let range = match (c.range_deg, c.range_m) {
                        (Some(r), None) => r.map(Real::to_radians),
                        (None, Some(r)) => r,
                        _ => {
                            return Err(src.error(
                                Some(m.name.span()),
                                format!("muscle '{name}' point {}: active_when needs exactly one of range_deg or range_m", i + 1),
                            ));
                        }
                    };
                    PointDefKind::Conditional {
                        coordinate: c.coordinate.clone(),
                        range,
                    }
                }
                (None, Some(mv)) => PointDefKind::Moving([&mv.x, &mv.y, &mv.z].map(|c| {
                    c.as_ref()
                        .map(|c| (c.coordinate.clone(), c.function.clone()))
                })),
                (Some(_), Some(_)) => {
                    return Err(src.error(
                        Some(m.name.span()),
                        format!(
                            "muscle '{name}' point {}: a point is either conditional or moving",
                            i + 1
                        ),
                    ));
                }
            };
            points.push(PointDef {
                segment: p.segment.clone(),
                position: vec3(p.position_m),
                kind,
            });
        }
        let mut wraps = Vec::new();
        for w in &m.wraps {
            if w.after_point == 0 {
                return Err(src.error(
                    Some(m.name.span()),
                    format!("muscle '{name}': wrap 'after_point' counts points from 1"),
                ));
            }
            wraps.push((w.obstacle.clone(), w.after_point - 1));
        }
        let origin_on = m.origin_on.as_ref().map(|t| TendonOrigin {
            muscle: t.muscle.clone(),
            distal_length: t.distal_length_m,
        });
        muscles.push(MuscleDef {
            name: name.clone(),
            points,
            wraps,
            origin_on,
            hill: m.hill.clone(),
        });
    }

    let model = Model {
        name: raw.name.clone(),
        subject,
        skeleton: spec,
        mechanisms,
        obstacles,
        muscles,
    };
    // validate the whole model now, placing skeleton errors on their line
    model.compile().map_err(|e| match e {
        ModelError::Skeleton { error, .. } => {
            let span = element_of(&error).and_then(|(k, i, f)| spans.find(k, i, f));
            ModelError::Skeleton {
                location: src.at(span),
                error,
            }
        }
        ModelError::Muscle {
            element, message, ..
        } => {
            let span = if element.0 {
                raw.obstacles.get(element.1).map(|o| o.name.span())
            } else {
                raw.muscles.get(element.1).map(|m| m.name.span())
            };
            ModelError::Muscle {
                location: src.at(span),
                element,
                message,
            }
        }
        ModelError::Mechanism {
            mechanism, message, ..
        } => {
            let span = raw
                .mechanisms
                .iter()
                .find(|m| m.name.get_ref() == &mechanism)
                .map(|m| m.name.span());
            ModelError::Mechanism {
                location: src.at(span),
                mechanism,
                message,
            }
        }
        other => other,
    })?;
    Ok(model)
}

fn element_of(e: &BodyError) -> Option<(ElementKind, usize, &'static str)> {
    match e {
        BodyError::UnknownName { element, .. }
        | BodyError::Duplicate { element }
        | BodyError::Invalid { element, .. } => Some((element.kind, element.index, element.field)),
        _ => None,
    }
}

/// Read a model file.
pub fn read(path: &Path) -> Result<Model, ModelError> {
    let text = std::fs::read_to_string(path).map_err(|error| ModelError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    from_str(&text, Some(path))
}

fn sp<T>(v: T) -> S<T> {
    Spanned::new(0..0, v)
}

fn deg3(r: &Iso3) -> [Real; 3] {
    xyz_angles(&r.rotation.to_rotation_matrix()).map(|a| clean(a.to_degrees()))
}

/// Round off representation noise (|x| < 1e-12 → 0) so files read cleanly.
fn clean(x: Real) -> Real {
    if x.abs() < 1e-12 { 0.0 } else { x }
}

/// An angle in degrees with the noise of a degree → radian → degree round
/// trip removed (14.999999999999998 → 15): snapped to 1e-9° when that moves
/// it by less than 1e-12 relative.
fn tidy_deg(x: Real) -> Real {
    let r = (x * 1e9).round() / 1e9;
    if (r - x).abs() <= 1e-12 * x.abs().max(1.0) {
        clean(r)
    } else {
        clean(x)
    }
}

fn arr(v: &Vec3) -> [Real; 3] {
    [clean(v.x), clean(v.y), clean(v.z)]
}

/// Write a model as TOML text.
pub fn to_string(model: &Model) -> Result<String, ModelError> {
    let f = FileModel {
        format: sp(FORMAT.into()),
        version: sp(VERSION),
        name: model.name.clone(),
        subject: model.subject.map(|s| FileSubject {
            hand_length_m: sp(s.hand_length),
            hand_breadth_m: sp(s.hand_breadth),
        }),
        segments: model
            .skeleton
            .segments
            .iter()
            .map(|s| {
                let mut out = FileSegment {
                    name: sp(s.name.clone()),
                    frustum: None,
                    cuboid: None,
                    inertial: None,
                };
                match &s.mass {
                    MassSpec::None => {}
                    MassSpec::Frustum {
                        length,
                        proximal_radius,
                        distal_radius,
                        density,
                    } => {
                        out.frustum = Some(FileFrustum {
                            length_m: *length,
                            proximal_radius_m: *proximal_radius,
                            distal_radius_m: *distal_radius,
                            density_kg_m3: *density,
                        })
                    }
                    MassSpec::Cuboid {
                        length,
                        width,
                        depth,
                        density,
                    } => {
                        out.cuboid = Some(FileCuboid {
                            length_m: *length,
                            width_m: *width,
                            depth_m: *depth,
                            density_kg_m3: *density,
                        })
                    }
                    MassSpec::Explicit(p) => {
                        let i = p.inertia;
                        out.inertial = Some(FileInertial {
                            mass_kg: p.mass,
                            com_m: arr(&p.com),
                            inertia_kg_m2: [
                                i[(0, 0)],
                                i[(1, 1)],
                                i[(2, 2)],
                                i[(0, 1)],
                                i[(0, 2)],
                                i[(1, 2)],
                            ],
                        })
                    }
                }
                out
            })
            .collect(),
        coordinates: model
            .skeleton
            .coordinates
            .iter()
            .map(|c| {
                let rot = c.motion == AxisMotion::Rotation;
                let conv = |x: Real| if rot { tidy_deg(x.to_degrees()) } else { x };
                let range = sp(c.range.map(conv));
                let default = sp(conv(c.default));
                FileCoordinate {
                    name: sp(c.name.clone()),
                    kind: sp(if rot { "rotational" } else { "translational" }.into()),
                    range_deg: rot.then(|| range.clone()),
                    default_deg: rot.then(|| default.clone()),
                    range_m: (!rot).then_some(range),
                    default_m: (!rot).then_some(default),
                    clamped: c.clamped,
                    locked: c.locked,
                }
            })
            .collect(),
        joints: model
            .skeleton
            .joints
            .iter()
            .map(|j| {
                let all_rot = j.axes.iter().all(|a| a.motion == AxisMotion::Rotation);
                let kind = match j.axes.len() {
                    0 => "weld",
                    1 if all_rot => "revolute",
                    1 => "slider",
                    2 if all_rot => "universal",
                    _ => "custom",
                };
                FileJoint {
                    name: sp(j.name.clone()),
                    kind: sp(kind.into()),
                    parent: sp(j.parent.clone()),
                    child: sp(j.child.clone()),
                    position_m: arr(&j.frame_in_parent.translation.vector),
                    rotation_deg: deg3(&j.frame_in_parent),
                    child_position_m: arr(&j.frame_in_child.translation.vector),
                    child_rotation_deg: deg3(&j.frame_in_child),
                    axes: j
                        .axes
                        .iter()
                        .map(|a| {
                            let d = arr(&a.direction);
                            FileAxis {
                                coordinate: sp(a.coordinate.clone()),
                                rotation: (a.motion == AxisMotion::Rotation).then_some(d),
                                translation: (a.motion == AxisMotion::Translation).then_some(d),
                                function: (!a.function.is_identity()).then(|| a.function.clone()),
                            }
                        })
                        .collect(),
                }
            })
            .collect(),
        landmarks: model
            .skeleton
            .landmarks
            .iter()
            .map(|l| FileLandmark {
                name: sp(l.name.clone()),
                segment: sp(l.segment.clone()),
                position_m: arr(&l.position),
            })
            .collect(),
        mechanisms: model
            .mechanisms
            .iter()
            .map(|m| {
                let mut out = FileMechanism {
                    name: sp(m.name.clone()),
                    kind: sp(m.kind.keyword().into()),
                    enabled: m.enabled,
                    forearm: None,
                    gravity_m_s2: None,
                    couplers: None,
                    springs: None,
                    limits: None,
                    bushings: None,
                    exponentials: None,
                    muscles: None,
                    length_dependent: None,
                    reference_deg: None,
                    scale: None,
                };
                match &m.kind {
                    MechanismKind::Gravity(Gravity::Forearm(o)) => {
                        out.forearm = Some(sp(o.name().into()))
                    }
                    MechanismKind::Gravity(Gravity::Vector(v)) => out.gravity_m_s2 = Some(arr(v)),
                    MechanismKind::JointViscoelastic(list) => {
                        out.springs = Some(
                            list.iter()
                                .map(|s| FileSpring {
                                    coordinate: sp(s.coordinate.clone()),
                                    stiffness_nm_per_rad: s.stiffness,
                                    damping_nms_per_rad: s.damping,
                                    rest_deg: tidy_deg(s.rest.to_degrees()),
                                })
                                .collect(),
                        )
                    }
                    MechanismKind::CoordinateLimit(list) => {
                        out.limits = Some(
                            list.iter()
                                .map(|l| file_limit(l, &model.skeleton.coordinates))
                                .collect(),
                        )
                    }
                    MechanismKind::Bushing(list) => {
                        out.bushings = Some(
                            list.iter()
                                .map(|b| {
                                    let [mx, my, mz] = b.moment.clone();
                                    let [fx, fy, fz] = b.force.clone();
                                    FileBushing {
                                        name: b.name.clone(),
                                        segment1: b.frame1.segment.clone(),
                                        position1_m: arr(&b.frame1.frame.translation.vector),
                                        rotation1_deg: deg3(&b.frame1.frame),
                                        segment2: b.frame2.segment.clone(),
                                        position2_m: arr(&b.frame2.frame.translation.vector),
                                        rotation2_deg: deg3(&b.frame2.frame),
                                        moment_x_nm: mx,
                                        moment_y_nm: my,
                                        moment_z_nm: mz,
                                        force_x_n: fx,
                                        force_y_n: fy,
                                        force_z_n: fz,
                                        rotational_damping_nms_per_rad: arr(&b.rotational_damping),
                                        translational_damping_ns_per_m: arr(
                                            &b.translational_damping
                                        ),
                                    }
                                })
                                .collect(),
                        )
                    }
                    MechanismKind::JointExponential(list) => {
                        out.exponentials = Some(
                            list.iter()
                                .map(|e| FileExponential {
                                    coordinate: sp(e.coordinate.clone()),
                                    extension: [
                                        e.extension[0],
                                        e.extension[1],
                                        tidy_deg(e.extension[2].to_degrees()),
                                    ],
                                    flexion: [
                                        e.flexion[0],
                                        e.flexion[1],
                                        tidy_deg(e.flexion[2].to_degrees()),
                                    ],
                                    damping_nms_per_rad: e.damping,
                                })
                                .collect(),
                        )
                    }
                    MechanismKind::MusclePassive(mp) => {
                        out.muscles = Some(mp.muscles.clone());
                        out.length_dependent = Some(mp.length_dependent);
                        out.scale = (mp.scale != 1.0).then_some(mp.scale);
                        out.reference_deg = Some(
                            mp.reference
                                .iter()
                                .map(|(name, v)| {
                                    let rotational = model
                                        .skeleton
                                        .coordinates
                                        .iter()
                                        .find(|c| &c.name == name)
                                        .is_none_or(|c| c.motion == AxisMotion::Rotation);
                                    let v = if rotational {
                                        tidy_deg(v.to_degrees())
                                    } else {
                                        *v
                                    };
                                    (name.clone(), v)
                                })
                                .collect(),
                        );
                    }
                    MechanismKind::Wrapping(w) => out.muscles = Some(w.muscles.clone()),
                    MechanismKind::CoordinateCoupling(list) => {
                        out.couplers = Some(
                            list.iter()
                                .map(|c| FileCoupler {
                                    name: Some(c.name.clone()),
                                    dependent: sp(c.dependent.clone()),
                                    independent: sp(c.independent.clone()),
                                    function: c.function.clone(),
                                })
                                .collect(),
                        )
                    }
                }
                out
            })
            .collect(),
        obstacles: model.obstacles.iter().map(file_obstacle).collect(),
        muscles: model
            .muscles
            .iter()
            .map(|m| file_muscle(m, &model.skeleton.coordinates))
            .collect(),
    };
    let body = toml::to_string(&f).map_err(|e| ModelError::File {
        location: Location::default(),
        message: e.to_string(),
    })?;
    Ok(format!(
        "# digitus model file (docs/model-format.md). SI units as the key names say;\n# angles in degrees; frames: X volar, Y proximal, Z radial (right hand).\n{body}"
    ))
}

/// A limit from its file form: rotational (`range_deg` with the per-rad
/// keys) or translational (`range_m` with the per-m keys).
fn read_limit(l: &FileLimit) -> Result<CoordinateLimit, String> {
    let (range, stiffness, damping, transition, other) = match (l.range_deg, l.range_m) {
        (Some(r), None) => (
            r.map(Real::to_radians),
            l.stiffness_nm_per_rad,
            l.damping_nms_per_rad,
            l.transition_deg.map(Real::to_radians),
            l.stiffness_n_per_m.is_some()
                || l.damping_ns_per_m.is_some()
                || l.transition_m.is_some(),
        ),
        (None, Some(r)) => (
            r,
            l.stiffness_n_per_m,
            l.damping_ns_per_m,
            l.transition_m,
            l.stiffness_nm_per_rad.is_some()
                || l.damping_nms_per_rad.is_some()
                || l.transition_deg.is_some(),
        ),
        _ => return Err("a limit needs exactly one of range_deg or range_m".into()),
    };
    if other {
        return Err("mixes rotational (_deg, _per_rad) and translational (_m, _per_m) keys".into());
    }
    Ok(CoordinateLimit {
        coordinate: l.coordinate.get_ref().clone(),
        range,
        stiffness: stiffness.ok_or("a limit needs its stiffness ([lower, upper])")?,
        damping: damping.unwrap_or(0.0),
        transition: transition.ok_or("a limit needs its transition width")?,
    })
}

fn file_limit(l: &CoordinateLimit, coordinates: &[CoordinateSpec]) -> FileLimit {
    let rotational = coordinates
        .iter()
        .find(|c| c.name == l.coordinate)
        .is_none_or(|c| c.motion == AxisMotion::Rotation);
    let mut f = FileLimit {
        coordinate: sp(l.coordinate.clone()),
        range_deg: None,
        range_m: None,
        stiffness_nm_per_rad: None,
        stiffness_n_per_m: None,
        damping_nms_per_rad: None,
        damping_ns_per_m: None,
        transition_deg: None,
        transition_m: None,
    };
    if rotational {
        f.range_deg = Some(l.range.map(|x| tidy_deg(x.to_degrees())));
        f.stiffness_nm_per_rad = Some(l.stiffness);
        f.damping_nms_per_rad = Some(l.damping);
        f.transition_deg = Some(tidy_deg(l.transition.to_degrees()));
    } else {
        f.range_m = Some(l.range);
        f.stiffness_n_per_m = Some(l.stiffness);
        f.damping_ns_per_m = Some(l.damping);
        f.transition_m = Some(l.transition);
    }
    f
}

fn file_obstacle(o: &ObstacleDef) -> FileObstacle {
    let mut f = FileObstacle {
        name: sp(o.name.clone()),
        segment: o.segment.clone(),
        position_m: arr(&o.frame.translation.vector),
        rotation_deg: deg3(&o.frame),
        shape: sp(String::new()),
        radius_m: None,
        half_length_m: None,
        semi_axes_m: None,
        ring_radius_m: None,
        tube_radius_m: None,
        through: None,
        hint_m: o.hint.as_ref().map(arr),
        skip_when_end_inside: o.skip_when_end_inside.then_some(true),
    };
    let kind = match o.shape {
        Shape::Sphere { radius } => {
            f.radius_m = Some(radius);
            "sphere"
        }
        Shape::Cylinder {
            radius,
            half_length,
        } => {
            f.radius_m = Some(radius);
            f.half_length_m = half_length;
            "cylinder"
        }
        Shape::Ellipsoid { semi_axes } => {
            f.semi_axes_m = Some(arr(&semi_axes));
            "ellipsoid"
        }
        Shape::Torus {
            ring_radius,
            tube_radius,
            through,
        } => {
            f.ring_radius_m = Some(ring_radius);
            f.tube_radius_m = Some(tube_radius);
            f.through = Some(through);
            "torus"
        }
        Shape::Ring { radius } => {
            f.radius_m = Some(radius);
            "ring"
        }
    };
    f.shape = sp(kind.into());
    f
}

fn file_muscle(m: &MuscleDef, coordinates: &[CoordinateSpec]) -> FileMuscle {
    FileMuscle {
        name: sp(m.name.clone()),
        points: m
            .points
            .iter()
            .map(|p| {
                let mut out = FilePoint {
                    segment: p.segment.clone(),
                    position_m: arr(&p.position),
                    active_when: None,
                    moving: None,
                };
                match &p.kind {
                    PointDefKind::Fixed => {}
                    PointDefKind::Conditional { coordinate, range } => {
                        // degrees for rotational coordinates, metres for translational
                        let rotational = coordinates
                            .iter()
                            .find(|c| &c.name == coordinate)
                            .is_none_or(|c| c.motion == AxisMotion::Rotation);
                        let deg = range.map(|x| tidy_deg(x.to_degrees()));
                        out.active_when = Some(FileCondition {
                            coordinate: coordinate.clone(),
                            range_deg: rotational.then_some(deg),
                            range_m: (!rotational).then_some(*range),
                        })
                    }
                    PointDefKind::Moving(c) => {
                        let comp = |k: usize| {
                            c[k].as_ref().map(|(n, f)| FileMovingComponent {
                                coordinate: n.clone(),
                                function: f.clone(),
                            })
                        };
                        out.moving = Some(FileMoving {
                            x: comp(0),
                            y: comp(1),
                            z: comp(2),
                        })
                    }
                }
                out
            })
            .collect(),
        wraps: m
            .wraps
            .iter()
            .map(|(o, after)| FileWrap {
                obstacle: o.clone(),
                after_point: after + 1,
            })
            .collect(),
        origin_on: m.origin_on.as_ref().map(|t| FileTendonOrigin {
            muscle: t.muscle.clone(),
            distal_length_m: t.distal_length,
        }),
        hill: m.hill.clone(),
    }
}

/// Write a model file atomically (temporary file, then rename).
pub fn write(model: &Model, path: &Path) -> Result<(), ModelError> {
    let text = to_string(model)?;
    write_atomic(path, text.as_bytes())
}

/// Write bytes to `path` through a temporary file in the same folder, so a
/// reader never sees a half-written file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ModelError> {
    let io = |error| ModelError::Io {
        path: path.to_path_buf(),
        error,
    };
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    std::fs::write(&tmp, bytes).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io(e)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hand::default_hand;

    #[test]
    fn default_hand_round_trips_through_toml() {
        let m = default_hand();
        let text = to_string(&m).unwrap_or_else(|e| panic!("{e}"));
        let back = from_str(&text, None).unwrap_or_else(|e| panic!("{e}\n{text}"));
        let a = m.compile().unwrap_or_else(|e| panic!("{e}"));
        let b = back.compile().unwrap_or_else(|e| panic!("{e}"));
        let q: Vec<Real> = (0..a.skeleton.n_coordinates())
            .map(|i| 0.1 * (i as Real).sin())
            .collect();
        let pa = a.skeleton.poses(&q).unwrap_or_else(|e| panic!("{e}"));
        let pb = b.skeleton.poses(&q).unwrap_or_else(|e| panic!("{e}"));
        for l in 0..a.skeleton.landmarks().len() {
            let l = digitus_body::LandmarkIndex(l);
            let d = (a.skeleton.landmark_position(&pa, l) - b.skeleton.landmark_position(&pb, l))
                .norm();
            assert!(d < 1e-12, "landmark moved by {d} m");
        }
        assert!((a.skeleton.total_mass() - b.skeleton.total_mass()).abs() < 1e-15);
        assert_eq!(m.mechanisms, back.mechanisms);
    }

    #[test]
    fn muscles_and_obstacles_round_trip() {
        use crate::muscle::{MuscleDef, ObstacleDef, PointDef, PointDefKind, TendonOrigin};
        let mut m = crate::hand::skeleton();
        m.obstacles.push(ObstacleDef {
            name: "mcp2_head".into(),
            segment: "metacarpal2".into(),
            frame: pose(Vec3::new(0.0, -0.06, 0.001), rotation_xyz([0.1, 0.2, 0.3])),
            shape: Shape::Ellipsoid {
                semi_axes: Vec3::new(0.006, 0.007, 0.008),
            },
            hint: Some(Vec3::new(0.01, 0.0, 0.0)),
            skip_when_end_inside: false,
        });
        m.obstacles.push(ObstacleDef {
            name: "a1".into(),
            segment: "proximal2".into(),
            frame: Iso3::identity(),
            shape: Shape::Torus {
                ring_radius: 0.008,
                tube_radius: 0.002,
                through: true,
            },
            hint: None,
            skip_when_end_inside: false,
        });
        let p = |seg: &str, y: Real, kind: PointDefKind| PointDef {
            segment: seg.into(),
            position: Vec3::new(0.008, y, 0.0),
            kind,
        };
        m.muscles.push(MuscleDef {
            name: "FDP2".into(),
            points: vec![
                p("forearm", 0.2, PointDefKind::Fixed),
                p(
                    "carpals",
                    -0.01,
                    PointDefKind::Conditional {
                        coordinate: "wrist_flex".into(),
                        range: [0.2, 1.2],
                    },
                ),
                p(
                    "metacarpal2",
                    -0.03,
                    PointDefKind::Moving([
                        Some((
                            "wrist_flex".into(),
                            Function::Linear {
                                slope: 0.001,
                                intercept: 0.008,
                            },
                        )),
                        None,
                        None,
                    ]),
                ),
                p("distal2", -0.005, PointDefKind::Fixed),
            ],
            wraps: vec![("mcp2_head".into(), 2), ("a1".into(), 2)],
            origin_on: None,
            hill: Some(digitus_muscle::MuscleTendon {
                max_isometric_force: 91.0,
                optimal_fiber_length: 0.075,
                tendon_slack_length: 0.27,
                pennation_at_optimal: 0.122,
                max_contraction_velocity: 10.0,
                activation: Default::default(),
                model: digitus_muscle::HillModel::Millard2012(Default::default()),
            }),
        });
        m.muscles.push(MuscleDef {
            name: "LU2".into(),
            points: vec![
                p("metacarpal2", -0.03, PointDefKind::Fixed),
                p("proximal2", -0.01, PointDefKind::Fixed),
            ],
            wraps: vec![],
            origin_on: Some(TendonOrigin {
                muscle: "FDP2".into(),
                distal_length: 0.07,
            }),
            hill: None,
        });
        m.compile().unwrap_or_else(|e| panic!("{e}"));
        let text = to_string(&m).unwrap_or_else(|e| panic!("{e}"));
        let mut back = from_str(&text, None).unwrap_or_else(|e| panic!("{e}\n{text}"));
        // ranges pass through degrees: equal to round-off
        if let (
            PointDefKind::Conditional { range: a, .. },
            PointDefKind::Conditional { range: b, .. },
        ) = (
            &m.muscles[0].points[1].kind,
            &mut back.muscles[0].points[1].kind,
        ) {
            assert!((a[0] - b[0]).abs() < 1e-15 && (a[1] - b[1]).abs() < 1e-15);
            *b = *a;
        }
        // so do angles of the Hill model
        let (h, hb) = (m.muscles[0].hill.as_ref(), back.muscles[0].hill.as_mut());
        if let (Some(h), Some(hb)) = (h, hb) {
            assert!((h.pennation_at_optimal - hb.pennation_at_optimal).abs() < 1e-15);
            hb.pennation_at_optimal = h.pennation_at_optimal;
            if let (
                digitus_muscle::HillModel::Millard2012(a),
                digitus_muscle::HillModel::Millard2012(b),
            ) = (&h.model, &mut hb.model)
            {
                assert!((a.maximum_pennation - b.maximum_pennation).abs() < 1e-15);
                b.maximum_pennation = a.maximum_pennation;
            }
        }
        assert_eq!(back.muscles, m.muscles);
        assert_eq!(back.obstacles.len(), 2);
        for (a, b) in m.obstacles.iter().zip(&back.obstacles) {
            assert_eq!(a.shape, b.shape);
            assert!((a.frame.translation.vector - b.frame.translation.vector).norm() < 1e-15);
            assert!(a.frame.rotation.angle_to(&b.frame.rotation) < 1e-12);
        }
        // a dangling obstacle name is an error on the muscle's line
        let bad = text.replace("obstacle = \"a1\"", "obstacle = \"a2\"");
        let e = from_str(&bad, Some(Path::new("m.toml")))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            e.starts_with("m.toml:") && e.contains("unknown obstacle 'a2'"),
            "{e}"
        );
    }

    #[test]
    fn spline_couplers_read_and_bad_splines_are_located() {
        // ARMS 4.3's wrist_hand_r1_con: a SimmSpline through three points
        let mut m = default_hand();
        let spline = digitus_math::function::Spline::new(
            vec![-0.174533, 0.0, 0.436332],
            vec![-0.261799, 0.0, 0.436332],
        )
        .unwrap_or_else(|e| panic!("{e}"));
        m.mechanisms.push(Mechanism {
            name: "thumb_follows_wrist".into(),
            enabled: true,
            kind: MechanismKind::CoordinateCoupling(vec![CouplerSpec {
                name: "cmc1_abd_from_wrist_dev".into(),
                dependent: "cmc1_abd".into(),
                independent: "wrist_dev".into(),
                function: Function::Spline(Box::new(spline)),
            }]),
        });
        let text = to_string(&m).unwrap_or_else(|e| panic!("{e}"));
        let back = from_str(&text, None).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(back.mechanisms, m.mechanisms);
        let bad = text.replace(
            "x = [-0.174533, 0.0, 0.436332]",
            "x = [-0.174533, 0.5, 0.436332]",
        );
        assert!(text.contains("x = [-0.174533, 0.0, 0.436332]"), "{text}");
        assert_ne!(bad, text);
        let e = from_str(&bad, Some(Path::new("m.toml")))
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(
            e.starts_with("m.toml:") && e.contains("increase strictly"),
            "{e}"
        );
    }

    fn err(text: &str) -> String {
        match from_str(text, Some(Path::new("hand.toml"))) {
            Ok(_) => panic!("expected an error"),
            Err(e) => e.to_string(),
        }
    }

    const HEAD: &str = "format = \"digitus-model\"\nversion = 1\nname = \"t\"\n";

    #[test]
    fn unknown_key_names_file_line_and_key() {
        let e = err(&format!("{HEAD}[[segment]]\nname = \"a\"\nmas = 1\n"));
        assert!(e.starts_with("hand.toml:6:"), "{e}");
        assert!(e.contains("mas"), "{e}");
    }

    #[test]
    fn dangling_parent_names_its_line() {
        let text = format!(
            "{HEAD}[[segment]]\nname = \"a\"\n[[segment]]\nname = \"b\"\n[[coordinate]]\nname = \"q\"\nrange_deg = [-10, 10]\n\
             [[joint]]\nname = \"j\"\ntype = \"revolute\"\nparent = \"aa\"\nchild = \"b\"\n[[joint.axis]]\ncoordinate = \"q\"\nrotation = [0, 0, 1]\n"
        );
        let e = err(&text);
        assert!(e.starts_with("hand.toml:14:10:"), "{e}");
        assert!(e.contains("unknown segment 'aa'"), "{e}");
    }

    #[test]
    fn bad_values_are_errors() {
        let e = err(&format!(
            "{HEAD}[[segment]]\nname = \"a\"\n[segment.frustum]\nlength_m = -1\nproximal_radius_m = 0.01\ndistal_radius_m = 0.01\ndensity_kg_m3 = 1100\n"
        ));
        assert!(e.contains("non-negative"), "{e}");
        let e = err(&format!(
            "{HEAD}[subject]\nhand_length_m = 0.5\nhand_breadth_m = 0.08\n"
        ));
        assert!(
            e.contains("hand length") && e.starts_with("hand.toml:5:"),
            "{e}"
        );
        let e = err("format = \"digitus-model\"\nversion = 7\nname = \"t\"\n");
        assert!(e.contains("version"), "{e}");
        let e = err(&format!("{HEAD}[[segment\n"));
        assert!(e.starts_with("hand.toml:4:"), "{e}");
    }
}
