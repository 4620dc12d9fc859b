//! OpenSim model (.osim, format 4.0) import and export.
//!
//! ```text
//! .osim text --roxmltree--> DOM --import--> Import { model, report }
//! Model --export--> Export { xml, report }   (export.rs)
//! ```
//! Import:
//! * Bodies: mass, mass centre, inertia (about the mass centre, body axes).
//! * Joints: `CustomJoint` (SpatialTransform: translations in the parent
//!   frame, then rotation1·rotation2·rotation3 about axes in successively
//!   rotated frames, as Simbody's function-based mobiliser composes them),
//!   `WeldJoint`, `PinJoint` (about the joint frame's Z), `UniversalJoint`
//!   (X then Y); joint frames through `PhysicalOffsetFrame`s.
//! * Functions: `LinearFunction`, `Constant`, `SimmSpline`,
//!   `PiecewiseLinearFunction`, `PolynomialFunction`, `MultiplierFunction`.
//! * Muscles: `GeometryPath`s (path, conditional and moving points; wrap
//!   objects of bodies and Ground as obstacles) and their Hill models
//!   (hill.rs); passive forces (forces.rs); markers as landmarks.
//! * Couplers and passive forces become mechanisms named after the
//!   `ObjectGroup` that lists them (default `osim_couplers`, `osim_springs`,
//!   `osim_limits`, `osim_bushings`); those the file does not enforce or
//!   apply become switched-off mechanisms; gravity a gravity mechanism.
//!
//! Everything else (other forces, contact geometry, controllers) is listed
//! in the [`Import::report`] with element, name and line, marked when it
//! changes the mechanics. Nothing is dropped silently.
//!
//! Export ([`export`], [`export_file`]) writes all of a model that OpenSim
//! can hold, so that importing it gives the same model, and lists the rest
//! in [`Export::report`] (docs/opensim.md, "Export").
#![warn(missing_docs)]

use digitus_body::{
    AxisMotion, AxisSpec, CoordinateSpec, CouplerSpec, JointSpec, LandmarkSpec, MassProperties,
    MassSpec, SegmentSpec, SkeletonSpec,
};
use digitus_math::function::{Function, Spline};
use digitus_math::{Iso3, Mat3, Real, Vec3, pose, rotation_xyz};
use digitus_model::muscle::{MuscleDef, ObstacleDef, PointDef, PointDefKind};
use digitus_model::{CompiledModel, Gravity, Mechanism, MechanismKind, Model};
use digitus_path::{Shape, WrapError, WrapQuery, wrap};
use roxmltree::{Document, Node};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

mod export;
mod forces;
mod hill;

pub use export::{Export, ExportItem, INFINITE_CYLINDER_LENGTH, export, export_file};

/// Something of the .osim file that the import did not turn into the model.
#[derive(Clone, Debug, PartialEq)]
pub struct ReportItem {
    /// The XML element (OpenSim class), e.g. `Millard2012EquilibriumMuscle`.
    pub element: String,
    /// Its name attribute.
    pub name: String,
    /// 1-based line in the file.
    pub line: u32,
    /// What happened to it.
    pub note: String,
    /// True if leaving it out changes the model's mechanics.
    pub mechanics: bool,
}

/// The result of an import.
#[derive(Clone, Debug)]
pub struct Import {
    /// The digitus model.
    pub model: Model,
    /// Elements not imported.
    pub report: Vec<ReportItem>,
}

impl Import {
    /// True if anything left out changes the mechanics.
    pub fn is_partial(&self) -> bool {
        self.report.iter().any(|r| r.mechanics)
    }
}

/// Errors of the import.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OsimError {
    /// The file is not well-formed XML.
    #[error("{file}line {line}, column {column}: malformed XML: {message}")]
    Xml {
        /// "path: " or empty.
        file: String,
        /// 1-based line.
        line: u32,
        /// 1-based column.
        column: u32,
        /// The parser's message.
        message: String,
    },
    /// An element that is required is missing or has a bad value.
    #[error("{file}line {line}: {element} '{name}': {message}")]
    Element {
        /// "path: " or empty.
        file: String,
        /// 1-based line.
        line: u32,
        /// Element type.
        element: String,
        /// Its name.
        name: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The imported skeleton is invalid.
    #[error("{file}{error}")]
    Model {
        /// "path: " or empty.
        file: String,
        /// The model error.
        error: Box<digitus_model::ModelError>,
    },
    /// The file cannot be read.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        error: std::io::Error,
    },
}

struct Ctx<'a> {
    doc: &'a Document<'a>,
    file: String,
}

impl Ctx<'_> {
    fn line(&self, n: Node) -> u32 {
        self.doc.text_pos_at(n.range().start).row
    }
    fn fail(&self, n: Node, message: impl Into<String>) -> OsimError {
        OsimError::Element {
            file: self.file.clone(),
            line: self.line(n),
            element: n.tag_name().name().to_string(),
            name: n.attribute("name").unwrap_or("").to_string(),
            message: message.into(),
        }
    }
}

fn child<'a, 'i>(n: Node<'a, 'i>, tag: &str) -> Option<Node<'a, 'i>> {
    n.children()
        .find(|c| c.is_element() && c.tag_name().name() == tag)
}

fn elements<'a, 'i>(n: Node<'a, 'i>) -> impl Iterator<Item = Node<'a, 'i>> {
    n.children().filter(|c| c.is_element())
}

fn text<'a>(n: Node<'a, '_>, tag: &str) -> Option<&'a str> {
    child(n, tag).and_then(|c| c.text()).map(str::trim)
}

fn numbers(ctx: &Ctx, n: Node, tag: &str) -> Result<Vec<Real>, OsimError> {
    let t = text(n, tag).unwrap_or("");
    t.split_whitespace()
        .map(|w| {
            w.parse::<Real>()
                .map_err(|_| ctx.fail(n, format!("<{tag}>: '{w}' is not a number")))
        })
        .collect()
}

fn vec3(ctx: &Ctx, n: Node, tag: &str) -> Result<Vec3, OsimError> {
    let v = numbers(ctx, n, tag)?;
    match v.as_slice() {
        [x, y, z] => Ok(Vec3::new(*x, *y, *z)),
        [] => Ok(Vec3::zeros()),
        _ => Err(ctx.fail(n, format!("<{tag}> needs 3 numbers, has {}", v.len()))),
    }
}

fn number(ctx: &Ctx, n: Node, tag: &str, default: Real) -> Result<Real, OsimError> {
    match text(n, tag) {
        None | Some("") => Ok(default),
        Some(t) => t
            .parse()
            .map_err(|_| ctx.fail(n, format!("<{tag}>: '{t}' is not a number"))),
    }
}

fn flag(n: Node, tag: &str, default: bool) -> bool {
    match text(n, tag) {
        Some("true") => true,
        Some("false") => false,
        _ => default,
    }
}

/// An OpenSim function element (the child of a `<function>`-like node).
fn function(ctx: &Ctx, f: Node) -> Result<Function, OsimError> {
    match f.tag_name().name() {
        "Constant" => Ok(Function::Constant { value: number(ctx, f, "value", 0.0)? }),
        "LinearFunction" => match numbers(ctx, f, "coefficients")?.as_slice() {
            [slope, intercept] => Ok(Function::Linear { slope: *slope, intercept: *intercept }),
            v => Err(ctx.fail(f, format!("<coefficients> needs slope and intercept, has {} numbers", v.len()))),
        },
        "SimmSpline" => {
            let (x, y) = (numbers(ctx, f, "x")?, numbers(ctx, f, "y")?);
            Spline::new(x, y).map(|s| Function::Spline(Box::new(s))).map_err(|m| ctx.fail(f, m))
        }
        "PiecewiseLinearFunction" => {
            let (x, y) = (numbers(ctx, f, "x")?, numbers(ctx, f, "y")?);
            let g = Function::PiecewiseLinear { x, y };
            if g.is_finite() { Ok(g) } else { Err(ctx.fail(f, "needs at least two finite points with strictly increasing x")) }
        }
        "PolynomialFunction" => {
            // OpenSim (SimTK::Function::Polynomial) lists the highest power first
            let mut c = numbers(ctx, f, "coefficients")?;
            c.reverse();
            Ok(Function::Polynomial { coefficients: c })
        }
        "MultiplierFunction" => {
            let scale = number(ctx, f, "scale", 1.0)?;
            let inner = child(f, "function").and_then(|g| elements(g).next()).ok_or_else(|| ctx.fail(f, "needs an inner <function>"))?;
            Ok(function(ctx, inner)?.scaled(scale))
        }
        other => Err(ctx.fail(f, format!("function type {other} is not supported (Constant, LinearFunction, SimmSpline, PiecewiseLinearFunction, PolynomialFunction, MultiplierFunction)"))),
    }
}

/// The function element inside `n` (any child element that is a function).
fn function_in(ctx: &Ctx, n: Node) -> Result<Function, OsimError> {
    let f = elements(n)
        .find(|c| {
            matches!(
                c.tag_name().name(),
                "Constant"
                    | "LinearFunction"
                    | "SimmSpline"
                    | "PolynomialFunction"
                    | "MultiplierFunction"
                    | "PiecewiseLinearFunction"
                    | "NaturalCubicSpline"
                    | "GCVSpline"
                    | "PiecewiseConstantFunction"
            )
        })
        .or_else(|| child(n, "function").and_then(|g| elements(g).next()))
        .or_else(|| child(n, "coupled_coordinates_function").and_then(|g| elements(g).next()))
        .ok_or_else(|| ctx.fail(n, "needs a function"))?;
    function(ctx, f)
}

/// An inertia tensor whose principal moments obey the triangle inequality
/// (I₁ + I₂ ≥ I₃, which every physical body satisfies): if the file's does
/// not, the largest moment is lowered to the sum of the other two, keeping
/// the principal axes. Returns the old and new largest moment when changed.
fn triangle_inequality(i: &Mat3) -> (Mat3, Option<(Real, Real)>) {
    let eig = i.symmetric_eigen();
    let mut m = eig.eigenvalues;
    let (mut k, mut a, mut b) = (0, 1, 2);
    if m[1] > m[k] {
        k = 1;
        a = 0;
        b = 2;
    }
    if m[2] > m[k] {
        k = 2;
        a = 0;
        b = 1;
    }
    if m[a] + m[b] >= m[k] {
        return (*i, None);
    }
    let old = m[k];
    m[k] = m[a] + m[b];
    let v = eig.eigenvectors;
    (
        v * Mat3::from_diagonal(&m) * v.transpose(),
        Some((old, m[k])),
    )
}

fn body_name(path: &str) -> &str {
    path.trim_start_matches('/')
        .rsplit('/')
        .next()
        .unwrap_or(path)
}

/// Read an .osim file.
pub fn import_file(path: &Path) -> Result<Import, OsimError> {
    let source = std::fs::read_to_string(path).map_err(|error| OsimError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    import(&source, Some(path))
}

/// Import .osim text; `file` names the source in errors.
pub fn import(source: &str, file: Option<&Path>) -> Result<Import, OsimError> {
    let file_prefix = file
        .map(|p| format!("{}: ", p.display()))
        .unwrap_or_default();
    let doc = Document::parse(source).map_err(|e| {
        let pos = e.pos();
        OsimError::Xml {
            file: file_prefix.clone(),
            line: pos.row,
            column: pos.col,
            message: e.to_string(),
        }
    })?;
    let ctx = Ctx {
        doc: &doc,
        file: file_prefix.clone(),
    };
    let root = doc.root_element();
    let model_node = if root.tag_name().name() == "Model" {
        Some(root)
    } else {
        child(root, "Model")
    };
    let model_node = model_node
        .ok_or_else(|| ctx.fail(root, "no <Model> element: not an OpenSim model file"))?;
    let name = model_node
        .attribute("name")
        .unwrap_or("osim model")
        .to_string();
    let mut report = Vec::new();
    let mut spec = SkeletonSpec::default();

    // ground and bodies
    let ground = child(model_node, "Ground")
        .and_then(|g| g.attribute("name"))
        .unwrap_or("ground")
        .to_string();
    let mut obstacles: Vec<ObstacleDef> = Vec::new();
    spec.segments.push(SegmentSpec {
        name: ground.clone(),
        mass: MassSpec::None,
    });
    if let Some(g) = child(model_node, "Ground") {
        wrap_objects(&ctx, g, &ground, &mut obstacles, &mut report)?;
    }
    if let Some(set) = child(model_node, "BodySet").and_then(|s| child(s, "objects")) {
        for b in elements(set).filter(|b| b.tag_name().name() == "Body") {
            let bname = b
                .attribute("name")
                .ok_or_else(|| ctx.fail(b, "a Body needs a name"))?;
            let mass = number(&ctx, b, "mass", 0.0)?;
            let com = vec3(&ctx, b, "mass_center")?;
            let i = numbers(&ctx, b, "inertia")?;
            let inertia = match i.as_slice() {
                [xx, yy, zz, xy, xz, yz] => Mat3::new(*xx, *xy, *xz, *xy, *yy, *yz, *xz, *yz, *zz),
                [] => Mat3::zeros(),
                _ => {
                    return Err(ctx.fail(
                        b,
                        format!(
                            "<inertia> needs 6 numbers (Ixx Iyy Izz Ixy Ixz Iyz), has {}",
                            i.len()
                        ),
                    ));
                }
            };
            let (inertia, fixed) = triangle_inequality(&inertia);
            if let Some((from, to)) = fixed {
                report.push(ReportItem {
                    element: "Body".into(),
                    name: bname.into(),
                    line: ctx.line(b),
                    note: format!(
                        "inertia violates the triangle inequality of principal moments; largest moment lowered from {from:.6e} to {to:.6e} kg·m²"
                    ),
                    mechanics: false,
                });
            }
            let m = if mass > 0.0 {
                MassSpec::Explicit(MassProperties { mass, com, inertia })
            } else {
                MassSpec::None
            };
            spec.segments.push(SegmentSpec {
                name: bname.to_string(),
                mass: m,
            });
            wrap_objects(&ctx, b, bname, &mut obstacles, &mut report)?;
        }
    }

    // joints
    if let Some(set) = child(model_node, "JointSet").and_then(|s| child(s, "objects")) {
        for j in elements(set) {
            import_joint(&ctx, j, &ground, &mut spec)?;
        }
    }

    // couplers
    let mut couplers = Vec::new();
    if let Some(set) = child(model_node, "ConstraintSet").and_then(|s| child(s, "objects")) {
        for c in elements(set) {
            let cname = c.attribute("name").unwrap_or("").to_string();
            if c.tag_name().name() != "CoordinateCouplerConstraint" {
                report.push(ReportItem {
                    element: c.tag_name().name().into(),
                    name: cname,
                    line: ctx.line(c),
                    note: "constraint type not supported".into(),
                    mechanics: true,
                });
                continue;
            }
            let enabled = flag(c, "isEnforced", true);
            let independent = text(c, "independent_coordinate_names").unwrap_or("");
            if independent.split_whitespace().count() != 1 {
                return Err(ctx.fail(
                    c,
                    format!("needs exactly one independent coordinate, has '{independent}'"),
                ));
            }
            let dependent = text(c, "dependent_coordinate_name")
                .ok_or_else(|| ctx.fail(c, "needs <dependent_coordinate_name>"))?;
            let f = function_in(
                &ctx,
                child(c, "coupled_coordinates_function")
                    .ok_or_else(|| ctx.fail(c, "needs <coupled_coordinates_function>"))?,
            )?;
            let scale = number(&ctx, c, "scale_factor", 1.0)?;
            couplers.push(forces::Tagged {
                name: cname.clone(),
                enabled,
                item: CouplerSpec {
                    name: cname,
                    dependent: dependent.to_string(),
                    independent: independent.trim().to_string(),
                    function: f.scaled(scale),
                },
            });
        }
    }

    // muscles: paths and Hill models
    let mut muscles = Vec::new();
    if let Some(set) = child(model_node, "ForceSet").and_then(|s| child(s, "objects")) {
        for o in elements(set) {
            if let Some(gp) = child(o, "GeometryPath") {
                let mut m = muscle_path(&ctx, o, gp, &ground)?;
                let item = |note: String, mechanics| ReportItem {
                    element: o.tag_name().name().into(),
                    name: o.attribute("name").unwrap_or("").into(),
                    line: ctx.line(o),
                    note,
                    mechanics,
                };
                match hill::hill(&ctx, o)? {
                    Some(_) if !flag(o, "appliesForce", true) => report.push(item(
                        "appliesForce is false: imported as a path without a force model".into(),
                        false,
                    )),
                    Some(h) => m.0.hill = Some(h),
                    None => report.push(item(
                        format!(
                            "path imported; its force model is not supported (muscles: {})",
                            hill::MUSCLE_CLASSES.join(", ")
                        ),
                        true,
                    )),
                }
                muscles.push(m);
            }
        }
    }

    // passive forces
    let mut forces = forces::Forces::default();
    if let Some(set) = child(model_node, "ForceSet").and_then(|s| child(s, "objects")) {
        for o in elements(set).filter(|o| child(*o, "GeometryPath").is_none()) {
            if let forces::Outcome::Unsupported = forces.import(&ctx, o, &ground, &spec)? {
                report.push(ReportItem {
                    element: o.tag_name().name().into(),
                    name: o.attribute("name").unwrap_or("").into(),
                    line: ctx.line(o),
                    note: "ForceSet element not imported".into(),
                    mechanics: true,
                });
            }
        }
    }

    // markers become landmarks
    if let Some(set) = child(model_node, "MarkerSet").and_then(|s| child(s, "objects")) {
        for o in elements(set).filter(|o| o.tag_name().name() == "Marker") {
            let parent = text(o, "socket_parent_frame")
                .ok_or_else(|| ctx.fail(o, "a Marker needs <socket_parent_frame>"))?;
            let seg = body_name(parent);
            spec.landmarks.push(LandmarkSpec {
                name: o.attribute("name").unwrap_or("").to_string(),
                segment: if seg == "ground" {
                    ground.clone()
                } else {
                    seg.to_string()
                },
                position: vec3(&ctx, o, "location")?,
            });
        }
    }

    // what else the model holds: report it
    for set_name in [
        "MarkerSet",
        "ContactGeometrySet",
        "ControllerSet",
        "ComponentSet",
        "ProbeSet",
    ] {
        if let Some(set) = child(model_node, set_name).and_then(|s| child(s, "objects")) {
            let skip =
                |o: &Node| child(*o, "GeometryPath").is_some() || o.tag_name().name() == "Marker";
            for o in elements(set).filter(|o| !skip(o)) {
                let mechanics = !matches!(set_name, "MarkerSet" | "ProbeSet");
                report.push(ReportItem {
                    element: o.tag_name().name().into(),
                    name: o.attribute("name").unwrap_or("").into(),
                    line: ctx.line(o),
                    note: format!("{set_name} element not imported"),
                    mechanics,
                });
            }
        }
    }

    let mut mechanisms = Vec::new();
    let g = vec3(&ctx, model_node, "gravity")?;
    mechanisms.push(Mechanism {
        name: "gravity".into(),
        enabled: g.norm() > 0.0,
        kind: MechanismKind::Gravity(Gravity::Vector(g)),
    });
    // mechanisms by ObjectGroup (default names without one), switched off
    // where the file does not enforce or apply them
    let constraint_groups = groups(child(model_node, "ConstraintSet"));
    let force_groups = groups(child(model_node, "ForceSet"));
    let mut add = |list: Vec<(String, bool, MechanismKind)>| {
        for (name, enabled, kind) in list {
            let name = if mechanisms.iter().any(|m: &Mechanism| m.name == name) {
                format!("{name}_{}", kind.keyword())
            } else {
                name
            };
            mechanisms.push(Mechanism {
                name,
                enabled,
                kind,
            });
        }
    };
    add(grouped(
        couplers,
        &constraint_groups,
        "osim_couplers",
        MechanismKind::CoordinateCoupling,
    ));
    add(grouped(
        forces.springs,
        &force_groups,
        "osim_springs",
        MechanismKind::JointViscoelastic,
    ));
    add(grouped(
        forces.limits,
        &force_groups,
        "osim_limits",
        MechanismKind::CoordinateLimit,
    ));
    add(grouped(
        forces.bushings,
        &force_groups,
        "osim_bushings",
        MechanismKind::Bushing,
    ));
    // OpenSim muscles always pull passively: one mechanism for all
    // muscles with a Hill model (switch it off, or name fewer muscles, to
    // simulate without them)
    if muscles.iter().any(|m| m.0.hill.is_some()) {
        mechanisms.push(Mechanism {
            name: "osim_muscle_passive".into(),
            enabled: true,
            kind: MechanismKind::MusclePassive(digitus_model::MusclePassive::all_muscles()),
        });
    }
    let mut model = Model {
        name,
        subject: None,
        skeleton: spec,
        mechanisms,
        obstacles,
        muscles: Vec::new(),
    };
    // place each wrap on the stretch of its point range that passes closest
    // to the obstacle at the default posture
    let skeleton_only = model.compile().map_err(|e| OsimError::Model {
        file: file_prefix.clone(),
        error: Box::new(e),
    })?;
    model.muscles = muscles
        .into_iter()
        .map(|m| place_wraps(m, &skeleton_only, &model.obstacles))
        .collect();
    model.compile().map_err(|e| OsimError::Model {
        file: file_prefix,
        error: Box::new(e),
    })?;
    Ok(Import { model, report })
}

/// Member name → the first `ObjectGroup` of a set that lists it.
fn groups(set: Option<Node>) -> HashMap<String, String> {
    let mut out = HashMap::new();
    if let Some(g) = set.and_then(|s| child(s, "groups")) {
        for og in elements(g).filter(|o| o.tag_name().name() == "ObjectGroup") {
            let name = og.attribute("name").unwrap_or("").trim();
            if name.is_empty() {
                continue;
            }
            for m in text(og, "members").unwrap_or("").split_whitespace() {
                out.entry(m.to_string()).or_insert_with(|| name.to_string());
            }
        }
    }
    out
}

/// Elements of one kind as mechanisms: one per group (or `default` for
/// those in none) and switch; a group whose members are partly switched
/// off gives `NAME` and `NAME_disabled`. In order of first appearance.
fn grouped<T>(
    items: Vec<forces::Tagged<T>>,
    groups: &HashMap<String, String>,
    default: &str,
    kind: fn(Vec<T>) -> MechanismKind,
) -> Vec<(String, bool, MechanismKind)> {
    let group_of = |t: &forces::Tagged<T>| {
        groups
            .get(&t.name)
            .cloned()
            .unwrap_or_else(|| default.to_string())
    };
    let mut mixed: HashMap<String, (bool, bool)> = HashMap::new();
    for t in &items {
        let e = mixed.entry(group_of(t)).or_default();
        if t.enabled {
            e.0 = true;
        } else {
            e.1 = true;
        }
    }
    let mut out: Vec<(String, bool, Vec<T>)> = Vec::new();
    for t in items {
        let g = group_of(&t);
        let name = match mixed.get(&g) {
            Some((true, true)) if !t.enabled => format!("{g}_disabled"),
            _ => g,
        };
        match out.iter_mut().find(|(n, _, _)| *n == name) {
            Some((_, _, list)) => list.push(t.item),
            None => out.push((name, t.enabled, vec![t.item])),
        }
    }
    out.into_iter()
        .map(|(n, e, list)| (n, e, kind(list)))
        .collect()
}

/// The wrap objects of a body (or of Ground) as obstacles; inactive ones
/// are reported.
fn wrap_objects(
    ctx: &Ctx,
    b: Node,
    bname: &str,
    obstacles: &mut Vec<ObstacleDef>,
    report: &mut Vec<ReportItem>,
) -> Result<(), OsimError> {
    if let Some(w) = child(b, "WrapObjectSet").and_then(|s| child(s, "objects")) {
        for o in elements(w) {
            match wrap_object(ctx, o, bname)? {
                Some(def) => obstacles.push(def),
                None => report.push(ReportItem {
                    element: o.tag_name().name().into(),
                    name: o.attribute("name").unwrap_or("").into(),
                    line: ctx.line(o),
                    note: format!("inactive wrap object on body '{bname}': left out"),
                    mechanics: false,
                }),
            }
        }
    }
    Ok(())
}

/// The frame a joint socket names: (segment, pose in the segment).
fn socket_frame(
    ctx: &Ctx,
    j: Node,
    socket: &str,
    ground: &str,
) -> Result<(String, Iso3), OsimError> {
    let target = text(j, socket).ok_or_else(|| ctx.fail(j, format!("needs <{socket}>")))?;
    let frames: HashMap<&str, Node> = child(j, "frames")
        .map(|f| {
            elements(f)
                .filter_map(|o| o.attribute("name").map(|n| (n, o)))
                .collect()
        })
        .unwrap_or_default();
    let local = target
        .trim_start_matches("./")
        .trim_start_matches("frames/");
    if let Some(f) = frames.get(local) {
        let parent =
            text(*f, "socket_parent").ok_or_else(|| ctx.fail(*f, "needs <socket_parent>"))?;
        let seg = body_name(parent);
        let seg = if seg == "ground" { ground } else { seg };
        let t = vec3(ctx, *f, "translation")?;
        let o = vec3(ctx, *f, "orientation")?;
        return Ok((seg.to_string(), pose(t, rotation_xyz([o.x, o.y, o.z]))));
    }
    let seg = body_name(target);
    let seg = if seg == "ground" { ground } else { seg };
    Ok((seg.to_string(), Iso3::identity()))
}

fn import_joint(
    ctx: &Ctx,
    j: Node,
    ground: &str,
    spec: &mut SkeletonSpec,
) -> Result<(), OsimError> {
    let kind = j.tag_name().name();
    let jname = j.attribute("name").unwrap_or("").to_string();
    let (parent, frame_in_parent) = socket_frame(ctx, j, "socket_parent_frame", ground)?;
    let (child_seg, frame_in_child) = socket_frame(ctx, j, "socket_child_frame", ground)?;
    // coordinates of this joint
    let mut names = Vec::new();
    if let Some(cs) = child(j, "coordinates") {
        for c in elements(cs).filter(|c| c.tag_name().name() == "Coordinate") {
            let cname = c
                .attribute("name")
                .ok_or_else(|| ctx.fail(c, "a Coordinate needs a name"))?;
            let r = numbers(ctx, c, "range")?;
            let range = match r.as_slice() {
                [a, b] => [*a, *b],
                _ => return Err(ctx.fail(c, "<range> needs two numbers")),
            };
            let default = number(ctx, c, "default_value", 0.0)?
                .clamp(range[0].min(range[1]), range[1].max(range[0]));
            names.push(cname.to_string());
            spec.coordinates.push(CoordinateSpec {
                name: cname.into(),
                motion: AxisMotion::Rotation, // set from the axes below
                range,
                default,
                clamped: flag(c, "clamped", true),
                locked: flag(c, "locked", false),
            });
        }
    }
    let rot = |d: Vec3, c: &str| AxisSpec {
        motion: AxisMotion::Rotation,
        direction: d,
        coordinate: c.into(),
        function: Function::identity(),
    };
    let axes = match kind {
        "WeldJoint" => Vec::new(),
        "PinJoint" => vec![rot(Vec3::z(), names.first().map_or("", |s| s))],
        "UniversalJoint" => vec![rot(Vec3::x(), names.first().map_or("", |s| s)), rot(Vec3::y(), names.get(1).map_or("", |s| s))],
        "CustomJoint" => {
            let st = child(j, "SpatialTransform").ok_or_else(|| ctx.fail(j, "needs <SpatialTransform>"))?;
            let axis = |tag: &str| elements(st).find(|t| t.attribute("name") == Some(tag));
            let mut out = Vec::new();
            // translations first (in the parent frame), then the rotations
            for (tag, motion) in [
                ("translation1", AxisMotion::Translation),
                ("translation2", AxisMotion::Translation),
                ("translation3", AxisMotion::Translation),
                ("rotation1", AxisMotion::Rotation),
                ("rotation2", AxisMotion::Rotation),
                ("rotation3", AxisMotion::Rotation),
            ] {
                let Some(t) = axis(tag) else { continue };
                let coords: Vec<&str> = text(t, "coordinates").unwrap_or("").split_whitespace().collect();
                if coords.len() > 1 {
                    return Err(ctx.fail(t, "a transform axis driven by several coordinates is not supported"));
                }
                let f = function_in(ctx, t)?;
                let coordinate = coords.first().map_or(String::new(), |c| c.to_string());
                if coordinate.is_empty() && f == (Function::Constant { value: 0.0 }) {
                    continue; // a zero constant does nothing
                }
                out.push(AxisSpec { motion, direction: vec3(ctx, t, "axis")?, coordinate, function: f });
            }
            out
        }
        other => return Err(ctx.fail(j, format!("joint type {other} is not supported (CustomJoint, WeldJoint, PinJoint, UniversalJoint)"))),
    };
    // a coordinate's motion type follows the axes it drives
    for a in &axes {
        if let Some(c) = spec.coordinates.iter_mut().find(|c| c.name == a.coordinate) {
            c.motion = a.motion;
        }
    }
    spec.joints.push(JointSpec {
        name: jname,
        parent,
        child: child_seg,
        frame_in_parent,
        frame_in_child,
        axes,
    });
    Ok(())
}

/// A wrap object as an obstacle; None if inactive. OpenSim's quadrant
/// (`+x`, `-y`, ...) becomes a side hint on that axis; `all` none.
fn wrap_object(ctx: &Ctx, o: Node, body: &str) -> Result<Option<ObstacleDef>, OsimError> {
    if !flag(o, "active", true) {
        return Ok(None);
    }
    let shape = match o.tag_name().name() {
        "WrapSphere" => Shape::Sphere {
            radius: number(ctx, o, "radius", 0.0)?,
        },
        "WrapCylinder" => Shape::Cylinder {
            radius: number(ctx, o, "radius", 0.0)?,
            half_length: Some(0.5 * number(ctx, o, "length", 0.0)?),
        },
        "WrapEllipsoid" => Shape::Ellipsoid {
            semi_axes: vec3(ctx, o, "dimensions")?,
        },
        // OpenSim: inner_radius = tube radius, outer_radius = ring radius;
        // the path threads the hole
        "WrapTorus" => Shape::Torus {
            ring_radius: number(ctx, o, "outer_radius", 0.0)?,
            tube_radius: number(ctx, o, "inner_radius", 0.0)?,
            through: true,
        },
        other => return Err(ctx.fail(o, format!("wrap object type {other} is not supported"))),
    };
    shape.check().map_err(|m| ctx.fail(o, m))?;
    let r = vec3(ctx, o, "xyz_body_rotation")?;
    let t = vec3(ctx, o, "translation")?;
    let quadrant = text(o, "quadrant").unwrap_or("all").to_ascii_lowercase();
    let far = 10.0 * shape.size();
    let hint = match quadrant.as_str() {
        "x" | "+x" => Some(Vec3::new(far, 0.0, 0.0)),
        "-x" => Some(Vec3::new(-far, 0.0, 0.0)),
        "y" | "+y" => Some(Vec3::new(0.0, far, 0.0)),
        "-y" => Some(Vec3::new(0.0, -far, 0.0)),
        "z" | "+z" => Some(Vec3::new(0.0, 0.0, far)),
        "-z" => Some(Vec3::new(0.0, 0.0, -far)),
        _ => None,
    };
    Ok(Some(ObstacleDef {
        name: o.attribute("name").unwrap_or(body).to_string(),
        segment: body.to_string(),
        frame: pose(t, rotation_xyz([r.x, r.y, r.z])),
        shape,
        hint,
        // OpenSim does not wrap while a path point lies inside the object
        skip_when_end_inside: true,
    }))
}

/// A muscle's path and its wraps with their OpenSim point ranges (placed
/// on stretches later).
type PathWithRanges = (MuscleDef, Vec<(String, [i64; 2])>);

/// A muscle's GeometryPath: points (fixed, conditional, moving) and wraps.
fn muscle_path(ctx: &Ctx, m: Node, gp: Node, ground: &str) -> Result<PathWithRanges, OsimError> {
    let name = m.attribute("name").unwrap_or("").to_string();
    let seg_of = |p: Node| -> Result<String, OsimError> {
        let s = text(p, "socket_parent_frame")
            .ok_or_else(|| ctx.fail(p, "needs <socket_parent_frame>"))?;
        let b = body_name(s);
        Ok(if b == "ground" {
            ground.to_string()
        } else {
            b.to_string()
        })
    };
    let coord_of = |p: Node, tag: &str| text(p, tag).map(|s| body_name(s).to_string());
    let mut points = Vec::new();
    if let Some(set) = child(gp, "PathPointSet").and_then(|s| child(s, "objects")) {
        for p in elements(set) {
            let kind = match p.tag_name().name() {
                "PathPoint" => PointDefKind::Fixed,
                "ConditionalPathPoint" => {
                    let c = coord_of(p, "socket_coordinate")
                        .ok_or_else(|| ctx.fail(p, "needs <socket_coordinate>"))?;
                    let r = numbers(ctx, p, "range")?;
                    let [lo, hi] = r.as_slice() else {
                        return Err(ctx.fail(p, "<range> needs two numbers"));
                    };
                    PointDefKind::Conditional {
                        coordinate: c,
                        range: [*lo, *hi],
                    }
                }
                "MovingPathPoint" => {
                    let mut comps: [Option<(String, Function)>; 3] = [None, None, None];
                    let axes = [
                        ("x_location", "socket_x_coordinate"),
                        ("y_location", "socket_y_coordinate"),
                        ("z_location", "socket_z_coordinate"),
                    ];
                    for (k, (loc, sock)) in axes.iter().enumerate() {
                        if let (Some(l), Some(c)) = (child(p, loc), coord_of(p, sock)) {
                            comps[k] = Some((c, function_in(ctx, l)?));
                        }
                    }
                    PointDefKind::Moving(comps)
                }
                other => {
                    return Err(ctx.fail(p, format!("path point type {other} is not supported")));
                }
            };
            let location = if child(p, "location").is_some() {
                vec3(ctx, p, "location")?
            } else {
                Vec3::zeros()
            };
            points.push(PointDef {
                segment: seg_of(p)?,
                position: location,
                kind,
            });
        }
    }
    if points.len() < 2 {
        return Err(ctx.fail(m, "a muscle path needs at least two path points"));
    }
    let mut wraps = Vec::new();
    if let Some(set) = child(gp, "PathWrapSet").and_then(|s| child(s, "objects")) {
        for w in elements(set) {
            let obj = text(w, "wrap_object").ok_or_else(|| ctx.fail(w, "needs <wrap_object>"))?;
            let r = numbers(ctx, w, "range")?;
            let range = match r.as_slice() {
                [a, b] => [*a as i64, *b as i64],
                _ => [-1, -1],
            };
            wraps.push((obj.to_string(), range));
        }
    }
    Ok((
        MuscleDef {
            name,
            points,
            wraps: Vec::new(),
            origin_on: None,
            hill: None,
        },
        wraps,
    ))
}

/// Give each wrap the stretch (point k → k+1) within its OpenSim point range
/// (1-based, −1 = first or last point) whose straight line passes closest
/// to the obstacle's surface at the default posture, among the stretches
/// with both ends outside it: OpenSim tries the wrap on every stretch of the
/// range, digitus fixes one (docs/opensim.md).
fn place_wraps(m: PathWithRanges, model: &CompiledModel, obstacles: &[ObstacleDef]) -> MuscleDef {
    let (mut def, wraps) = m;
    let sk = &model.skeleton;
    let n = def.points.len();
    let poses = sk.poses(&sk.default_q()).ok();
    let world = |seg: &str, p: &Vec3| -> Option<Vec3> {
        Some(sk.point_position(poses.as_ref()?, sk.segment(seg)?, p))
    };
    for (obj, [a, b]) in wraps {
        let first = if a < 1 {
            0
        } else {
            (a as usize - 1).min(n - 2)
        };
        let last = if b < 1 {
            n - 2
        } else {
            (b as usize).saturating_sub(2).clamp(first, n - 2)
        };
        let after = obstacles
            .iter()
            .find(|o| o.name == obj)
            .and_then(|o| {
                let c = world(&o.segment, &o.frame.translation.vector)?;
                (first..=last)
                    .filter_map(|k| {
                        let p = world(&def.points[k].segment, &def.points[k].position)?;
                        let q = world(&def.points[k + 1].segment, &def.points[k + 1].position)?;
                        // a stretch with an end inside the obstacle cannot carry it
                        let x = sk.segment_pose(poses.as_ref()?, sk.segment(&o.segment)?) * o.frame;
                        let local = |v: &Vec3| {
                            x.inverse_transform_point(&nalgebra::Point3::from(*v))
                                .coords
                        };
                        let query = WrapQuery {
                            a: local(&p),
                            b: local(&q),
                            hint: o.hint,
                            warm: None,
                        };
                        if matches!(
                            wrap(&o.shape, &query),
                            Err(WrapError::EndpointInside { .. })
                        ) {
                            return None;
                        }
                        let d = q - p;
                        let t = if d.norm_squared() > 0.0 {
                            ((c - p).dot(&d) / d.norm_squared()).clamp(0.0, 1.0)
                        } else {
                            0.0
                        };
                        Some((k, ((p + d * t) - c).norm() - o.shape.size()))
                    })
                    .min_by(|x, y| x.1.total_cmp(&y.1))
                    .map(|(k, _)| k)
            })
            .unwrap_or(first);
        def.wraps.push((obj, after));
    }
    def.wraps.sort_by_key(|w| w.1);
    def
}
