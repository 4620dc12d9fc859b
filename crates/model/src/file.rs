//! The native model file: TOML, versioned, units in the key names
//! (`_m`, `_deg`, `_kg`, `_kg_m2`, `_kg_m3`). See docs/model-format.md.
//!
//! Reading checks everything a model must satisfy and reports the file,
//! line, column and key of the first problem: TOML syntax, unknown keys,
//! wrong types, dangling names, unphysical values.

use crate::error::{Location, ModelError};
use crate::mechanism::{ForearmOrientation, Gravity, JointSpringDamper, Mechanism, MechanismKind};
use crate::model::Model;
use crate::scale::Subject;
use digitus_body::{
    AxisMotion, AxisSpec, BodyError, CoordinateSpec, CouplerSpec, ElementKind, JointSpec,
    LandmarkSpec, MassProperties, MassSpec, SegmentSpec, SkeletonSpec,
};
use digitus_math::function::Function;
use digitus_math::{Iso3, Mat3, Real, Vec3, pose, rotation_xyz, xyz_angles};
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
        let extra = |present: bool, key: &str| -> Result<(), ModelError> {
            if present {
                Err(fail(
                    m.kind.span(),
                    format!("key '{key}' does not belong to a {kind} mechanism"),
                ))
            } else {
                Ok(())
            }
        };
        let mk = match kind {
            "gravity" => {
                extra(m.couplers.is_some(), "coupler")?;
                extra(m.springs.is_some(), "joint")?;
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
                extra(m.couplers.is_some(), "coupler")?;
                extra(
                    m.forearm.is_some() || m.gravity_m_s2.is_some(),
                    "forearm/gravity_m_s2",
                )?;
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
                extra(m.springs.is_some(), "joint")?;
                extra(
                    m.forearm.is_some() || m.gravity_m_s2.is_some(),
                    "forearm/gravity_m_s2",
                )?;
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
            other => {
                return Err(fail(
                    m.kind.span(),
                    format!(
                        "key 'kind': expected gravity, joint_viscoelastic or coordinate_coupling, got \"{other}\""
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

    let model = Model {
        name: raw.name.clone(),
        subject,
        skeleton: spec,
        mechanisms,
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
                let conv = |x: Real| if rot { clean(x.to_degrees()) } else { x };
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
                                    rest_deg: clean(s.rest.to_degrees()),
                                })
                                .collect(),
                        )
                    }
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
    };
    let body = toml::to_string_pretty(&f).map_err(|e| ModelError::File {
        location: Location::default(),
        message: e.to_string(),
    })?;
    Ok(format!(
        "# digitus model file (docs/model-format.md). SI units as the key names say;\n# angles in degrees; frames: X volar, Y proximal, Z radial (right hand).\n{body}"
    ))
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
