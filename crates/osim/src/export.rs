//! OpenSim 4 model (.osim) export: a digitus [`Model`] as an OpenSim model
//! that the importer of this crate reads back into the same mechanics.
//!
//! ```text
//! Model --export--> Export { xml, report }      (report: what OpenSim cannot hold)
//! ```
//! * Segments → `Body` (mass properties of any [`MassSpec`] as explicit
//!   values); the root segment is OpenSim's `Ground` when it is named
//!   `ground`, else a body welded to it.
//! * Joints → `WeldJoint` or `CustomJoint` (translations, then up to three
//!   rotations; a chain in another order is split into several joints
//!   through massless bodies), frames as `PhysicalOffsetFrame`s.
//! * Coordinates, functions, couplers (`CoordinateCouplerConstraint`),
//!   springs (`SpringGeneralizedForce`), coordinate limits
//!   (`CoordinateLimitForce`, degrees for rotations), bushings
//!   (`FunctionBasedBushingForce`), gravity, muscles (`GeometryPath` with
//!   path points and wraps, none for the muscles a switched-off `wrapping`
//!   mechanism unwraps, Hill models with all their parameters),
//!   obstacles (`WrapObject`s), landmarks (`Marker`s).
//! * Mechanism names travel as `ObjectGroup`s of the ForceSet and the
//!   ConstraintSet; switched-off mechanisms are written with
//!   `appliesForce`/`isEnforced` false.
//!
//! Numbers are written in Rust's shortest round-trip form, so every value
//! reads back bit for bit. docs/opensim.md lists what maps to what.

use crate::OsimError;
use digitus_body::{AxisMotion, AxisSpec, MassSpec, SegmentSpec};
use digitus_math::function::Function;
use digitus_math::{Iso3, Real, Vec3, xyz_angles};
use digitus_model::muscle::{MuscleDef, ObstacleDef, PointDefKind};
use digitus_model::{Bushing, CoordinateLimit, JointSpringDamper, MechanismKind, Model};
use digitus_muscle::{HillModel, Millard2012, MuscleTendon, Schutte1993, Thelen2003};
use digitus_path::Shape;
use std::collections::{HashMap, HashSet};
use std::fmt::Write as _;
use std::path::Path;

/// Something of the model that the .osim file cannot hold exactly.
#[derive(Clone, Debug, PartialEq)]
pub struct ExportItem {
    /// The digitus element kind (`segment`, `joint`, `obstacle`, `muscle`,
    /// `mechanism`, `model`).
    pub element: String,
    /// Its name.
    pub name: String,
    /// What was written instead, or left out.
    pub note: String,
    /// True if the difference changes the model's mechanics.
    pub mechanics: bool,
}

/// The result of an export.
#[derive(Clone, Debug)]
pub struct Export {
    /// The .osim text (OpenSim 4.0 document).
    pub xml: String,
    /// What could not be written exactly.
    pub report: Vec<ExportItem>,
}

impl Export {
    /// True if anything written inexactly changes the mechanics.
    pub fn is_partial(&self) -> bool {
        self.report.iter().any(|r| r.mechanics)
    }
}

/// Export a model and write it to `path` atomically (temporary file, then
/// rename).
pub fn export_file(model: &Model, path: &Path) -> Result<Export, OsimError> {
    let e = export(model)?;
    digitus_model::file::write_atomic(path, e.xml.as_bytes()).map_err(|error| {
        OsimError::Model {
            file: format!("{}: ", path.display()),
            error: Box::new(error),
        }
    })?;
    Ok(e)
}

/// The OpenSim 4 text of a model and the report of what it cannot hold.
/// The model is validated first (its compile errors are returned).
pub fn export(model: &Model) -> Result<Export, OsimError> {
    model.compile().map_err(|error| OsimError::Model {
        file: String::new(),
        error: Box::new(error),
    })?;
    let mut x = Exporter::new(model)?;
    x.model();
    Ok(Export {
        xml: x.w.s,
        report: x.report,
    })
}

/// Shortest text that parses back to exactly `v`.
fn num(v: Real) -> String {
    if v == 0.0 {
        // "-0.0" and "0.0" both read back; keep the sign
        return if v.is_sign_negative() {
            "-0".into()
        } else {
            "0".into()
        };
    }
    format!("{v:?}")
}

fn nums(v: &[Real]) -> String {
    v.iter().map(|x| num(*x)).collect::<Vec<_>>().join(" ")
}

fn vec3(v: &Vec3) -> String {
    nums(&[v.x, v.y, v.z])
}

/// XML escaping for text and attribute values.
fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c => o.push(c),
        }
    }
    o
}

/// `x` with `x · w == v` exactly when such a neighbour of `v / w` exists
/// (so that the importer's multiplication by `w` gives `v` back).
fn unscale(v: Real, w: Real) -> Real {
    let x = v / w;
    if x * w == v || !x.is_finite() || x == 0.0 {
        return x;
    }
    let step = |x: Real, up: bool| {
        let b = x.to_bits();
        // one ulp away from zero or towards it
        let away = (x > 0.0) == up;
        Real::from_bits(if away { b + 1 } else { b - 1 })
    };
    for c in [step(x, true), step(x, false)] {
        if c * w == v {
            return c;
        }
    }
    x
}

/// `x` with `x / w == v` exactly when a neighbour of `v · w` has it.
fn unscale_div(v: Real, w: Real) -> Real {
    let x = v * w;
    if x / w == v || !x.is_finite() || x == 0.0 {
        return x;
    }
    let b = x.to_bits();
    for c in [Real::from_bits(b + 1), Real::from_bits(b - 1)] {
        if c / w == v {
            return c;
        }
    }
    x
}

/// An indenting XML writer.
struct W {
    s: String,
    depth: usize,
}

impl W {
    fn indent(&mut self) {
        for _ in 0..self.depth {
            self.s.push('\t');
        }
    }
    fn open(&mut self, tag: &str, name: Option<&str>) {
        self.indent();
        match name {
            Some(n) => {
                let _ = writeln!(self.s, "<{tag} name=\"{}\">", esc(n));
            }
            None => {
                let _ = writeln!(self.s, "<{tag}>");
            }
        }
        self.depth += 1;
    }
    fn close(&mut self, tag: &str) {
        self.depth -= 1;
        self.indent();
        let _ = writeln!(self.s, "</{tag}>");
    }
    fn leaf(&mut self, tag: &str, text: &str) {
        self.indent();
        let _ = writeln!(self.s, "<{tag}>{}</{tag}>", esc(text));
    }
    fn num(&mut self, tag: &str, v: Real) {
        self.leaf(tag, &num(v));
    }
    fn flag(&mut self, tag: &str, v: bool) {
        self.leaf(tag, if v { "true" } else { "false" });
    }
    /// `<Set name><objects>` … (closed by [`W::close_set`]).
    fn open_set(&mut self, tag: &str, name: &str) {
        self.open(tag, Some(name));
        self.open("objects", None);
    }
    fn close_set(&mut self, tag: &str, groups: &[(String, Vec<String>)]) {
        self.close("objects");
        if groups.is_empty() {
            self.indent();
            self.s.push_str("<groups />\n");
        } else {
            self.open("groups", None);
            for (g, members) in groups {
                self.open("ObjectGroup", Some(g));
                self.leaf("members", &members.join(" "));
                self.close("ObjectGroup");
            }
            self.close("groups");
        }
        self.close(tag);
    }
}

/// Unique names within one OpenSim set.
#[derive(Default)]
struct Names(HashSet<String>);

impl Names {
    fn take(&mut self, want: &str) -> String {
        let mut n = want.to_string();
        let mut k = 1;
        while !self.0.insert(n.clone()) {
            k += 1;
            n = format!("{want}_{k}");
        }
        n
    }
}

/// One OpenSim joint: a digitus joint or one part of a split one.
struct OsimJoint<'a> {
    name: String,
    parent: (String, Iso3),
    child: (String, Iso3),
    axes: &'a [AxisSpec],
    coordinates: Vec<String>,
}

struct Exporter<'a> {
    m: &'a Model,
    w: W,
    report: Vec<ExportItem>,
    /// The segment that is OpenSim's Ground ("ground" itself, or none).
    ground_segment: Option<String>,
    /// Joints as written (after splitting), and the joint owning each
    /// coordinate.
    joints: Vec<OsimJoint<'a>>,
    owner: HashMap<String, String>,
    /// Massless bodies added for split joints.
    extra_bodies: Vec<String>,
}

impl<'a> Exporter<'a> {
    fn new(m: &'a Model) -> Result<Self, OsimError> {
        let spec = &m.skeleton;
        let root = spec
            .segments
            .iter()
            .find(|s| !spec.joints.iter().any(|j| j.child == s.name))
            .map(|s| s.name.clone())
            .unwrap_or_default();
        if let Some(s) = spec
            .segments
            .iter()
            .find(|s| s.name == "ground" && s.name != root)
        {
            return Err(OsimError::Element {
                file: String::new(),
                line: 0,
                element: "segment".into(),
                name: s.name.clone(),
                message: "only the root segment may be named 'ground' (OpenSim's Ground always is)"
                    .into(),
            });
        }
        let mut x = Exporter {
            m,
            w: W {
                s: String::new(),
                depth: 0,
            },
            report: Vec::new(),
            ground_segment: (root == "ground").then_some(root),
            joints: Vec::new(),
            owner: HashMap::new(),
            extra_bodies: Vec::new(),
        };
        x.plan_joints();
        Ok(x)
    }

    fn note(&mut self, element: &str, name: &str, note: impl Into<String>, mechanics: bool) {
        self.report.push(ExportItem {
            element: element.into(),
            name: name.into(),
            note: note.into(),
            mechanics,
        });
    }

    /// Socket path of a segment's frame.
    fn frame_path(&self, segment: &str) -> String {
        if self.ground_segment.as_deref() == Some(segment) {
            "/ground".into()
        } else {
            format!("/bodyset/{segment}")
        }
    }

    /// Split joints whose axis chain is not "translations, then up to three
    /// rotations" and assign each coordinate to the first joint using it.
    fn plan_joints(&mut self) {
        let spec = &self.m.skeleton;
        // the root as a body welded to ground
        let mut planned: Vec<OsimJoint<'a>> = Vec::new();
        if self.ground_segment.is_none()
            && let Some(root) = spec
                .segments
                .iter()
                .find(|s| !spec.joints.iter().any(|j| j.child == s.name))
        {
            planned.push(OsimJoint {
                name: format!("ground_{}", root.name),
                parent: ("ground".into(), Iso3::identity()),
                child: (root.name.clone(), Iso3::identity()),
                axes: &[],
                coordinates: Vec::new(),
            });
        }
        let mut split_notes = Vec::new();
        for j in &self.m.skeleton.joints {
            let parts = split_axes(&j.axes);
            if parts.len() > 1 {
                split_notes.push((j.name.clone(), parts.len()));
            }
            let n = parts.len();
            for (k, axes) in parts.into_iter().enumerate() {
                let name = if n == 1 {
                    j.name.clone()
                } else {
                    format!("{}_part{}", j.name, k + 1)
                };
                let parent = if k == 0 {
                    (j.parent.clone(), j.frame_in_parent)
                } else {
                    (format!("{}_frame{}", j.name, k), Iso3::identity())
                };
                let child = if k + 1 == n {
                    (j.child.clone(), j.frame_in_child)
                } else {
                    let b = format!("{}_frame{}", j.name, k + 1);
                    self.extra_bodies.push(b.clone());
                    (b, Iso3::identity())
                };
                planned.push(OsimJoint {
                    name,
                    parent,
                    child,
                    axes,
                    coordinates: Vec::new(),
                });
            }
        }
        for (name, n) in split_notes {
            self.note(
                "joint",
                &name,
                format!(
                    "its axes are not 'translations, then up to three rotations': written as {n} CustomJoints through massless bodies {name}_frame1..; re-import has those extra segments"
                ),
                false,
            );
        }
        // coordinate ownership, in the model's coordinate order
        let mut shared = Vec::new();
        for c in &spec.coordinates {
            let users: Vec<usize> = planned
                .iter()
                .enumerate()
                .filter(|(_, j)| j.axes.iter().any(|a| a.coordinate == c.name))
                .map(|(i, _)| i)
                .collect();
            if let Some(&first) = users.first() {
                planned[first].coordinates.push(c.name.clone());
                self.owner
                    .insert(c.name.clone(), planned[first].name.clone());
            }
            if users.len() > 1 {
                shared.push(c.name.clone());
            }
        }
        for c in shared {
            self.note(
                "coordinate",
                &c,
                "drives axes of several joints; OpenSim gives a coordinate to one joint (the others name it anyway: digitus reads the file back, OpenSim refuses it)",
                true,
            );
        }
        self.joints = planned;
    }

    fn model(&mut self) {
        let m = self.m;
        self.w
            .s
            .push_str("<?xml version=\"1.0\" encoding=\"UTF-8\" ?>\n");
        self.w.open("OpenSimDocument Version=\"40000\"", None);
        self.w.open("Model", Some(&m.name));
        self.w.leaf(
            "credits",
            "written by digitus export-osim (docs/opensim.md)",
        );
        self.gravity();
        self.w.leaf("length_units", "meters");
        self.w.leaf("force_units", "N");
        self.ground();
        self.bodies();
        self.joint_set();
        self.constraints();
        self.forces();
        self.markers();
        self.w.close("Model");
        self.w.depth -= 1;
        self.w.s.push_str("</OpenSimDocument>\n");
        if m.subject.is_some() {
            self.note(
                "model",
                &m.name,
                "the reference subject (hand length and breadth) has no OpenSim property: left out (the model cannot be scaled by subject after re-import)",
                false,
            );
        }
    }

    fn gravity(&mut self) {
        let mut g = Vec3::zeros();
        let mut enabled = Vec::new();
        for mech in &self.m.mechanisms {
            if let MechanismKind::Gravity(v) = &mech.kind {
                if mech.enabled {
                    g += v.vector();
                    enabled.push(mech.name.clone());
                } else if v.vector().norm() > 0.0 {
                    self.report.push(ExportItem {
                        element: "mechanism".into(),
                        name: mech.name.clone(),
                        note: "switched-off gravity: OpenSim has one gravity vector, written as 0 0 0; re-import has gravity switched off without a vector to switch on".into(),
                        mechanics: false,
                    });
                }
            }
        }
        if enabled.len() > 1 {
            self.note(
                "mechanism",
                &enabled.join(", "),
                "several gravity mechanisms: written as their sum, one mechanism on re-import",
                false,
            );
        }
        self.w.leaf("gravity", &vec3(&g));
    }

    fn ground(&mut self) {
        self.w.open("Ground", Some("ground"));
        let root = self.ground_segment.clone();
        if let Some(r) = &root {
            let s = self
                .m
                .skeleton
                .segments
                .iter()
                .find(|s| &s.name == r)
                .cloned();
            if let Some(s) = s
                && s.mass.properties().mass > 0.0
            {
                self.note(
                    "segment",
                    r,
                    "OpenSim's Ground has no mass: the fixed root's mass is left out",
                    false,
                );
            }
            self.wrap_objects(r);
        }
        self.w.close("Ground");
    }

    fn bodies(&mut self) {
        self.w.open_set("BodySet", "bodyset");
        let segments: Vec<&SegmentSpec> = self
            .m
            .skeleton
            .segments
            .iter()
            .filter(|s| Some(&s.name) != self.ground_segment.as_ref())
            .collect();
        let solids: Vec<String> = segments
            .iter()
            .filter(|s| matches!(s.mass, MassSpec::Frustum { .. } | MassSpec::Cuboid { .. }))
            .map(|s| s.name.clone())
            .collect();
        for s in segments {
            self.body(s);
        }
        if !solids.is_empty() {
            self.note(
                "segment",
                &solids.join(" "),
                "solids (frusta, cuboids) written as their mass properties: scaling the re-imported model stretches them as explicit values",
                false,
            );
        }
        for b in self.extra_bodies.clone() {
            self.w.open("Body", Some(&b));
            self.w.num("mass", 0.0);
            self.w.leaf("mass_center", "0 0 0");
            self.w.leaf("inertia", "0 0 0 0 0 0");
            self.w.close("Body");
        }
        self.w.close_set("BodySet", &[]);
    }

    fn body(&mut self, s: &SegmentSpec) {
        let p = s.mass.properties();
        self.w.open("Body", Some(&s.name));
        self.w.num("mass", p.mass);
        self.w.leaf("mass_center", &vec3(&p.com));
        let i = p.inertia;
        self.w.leaf(
            "inertia",
            &nums(&[
                i[(0, 0)],
                i[(1, 1)],
                i[(2, 2)],
                i[(0, 1)],
                i[(0, 2)],
                i[(1, 2)],
            ]),
        );
        self.wrap_objects(&s.name);
        self.w.close("Body");
    }

    /// The obstacles on a segment as wrap objects.
    fn wrap_objects(&mut self, segment: &str) {
        let obstacles: Vec<&ObstacleDef> = self
            .m
            .obstacles
            .iter()
            .filter(|o| o.segment == segment)
            .collect();
        if obstacles.is_empty() {
            return;
        }
        self.w.open_set("WrapObjectSet", "wrapobjectset");
        for o in obstacles {
            self.wrap_object(o);
        }
        self.w.close_set("WrapObjectSet", &[]);
    }

    fn wrap_object(&mut self, o: &ObstacleDef) {
        let (tag, params): (&str, Vec<(&str, String)>) = match o.shape {
            Shape::Sphere { radius } => ("WrapSphere", vec![("radius", num(radius))]),
            Shape::Cylinder {
                radius,
                half_length,
            } => {
                let length = match half_length {
                    Some(h) => 2.0 * h,
                    None => {
                        self.note(
                            "obstacle",
                            &o.name,
                            format!("infinite cylinder written with length {} m (a capsule on re-import; equal wherever the path touches it within ±{} m of its centre)", num(INFINITE_CYLINDER_LENGTH), num(0.5 * INFINITE_CYLINDER_LENGTH)),
                            false,
                        );
                        INFINITE_CYLINDER_LENGTH
                    }
                };
                (
                    "WrapCylinder",
                    vec![("radius", num(radius)), ("length", num(length))],
                )
            }
            Shape::Ellipsoid { semi_axes } => {
                ("WrapEllipsoid", vec![("dimensions", vec3(&semi_axes))])
            }
            Shape::Torus {
                ring_radius,
                tube_radius,
                through,
            } => {
                if !through {
                    self.note(
                        "obstacle",
                        &o.name,
                        "torus passed over its tube: OpenSim's WrapTorus threads the hole, written as one (re-import threads it)",
                        true,
                    );
                }
                (
                    "WrapTorus",
                    vec![
                        ("inner_radius", num(tube_radius)),
                        ("outer_radius", num(ring_radius)),
                    ],
                )
            }
            Shape::Ring { .. } => {
                self.note(
                    "obstacle",
                    &o.name,
                    "pulley ring: no OpenSim wrap object; left out with its wraps",
                    true,
                );
                return;
            }
        };
        let quadrant = self.quadrant(o);
        self.w.open(tag, Some(&o.name));
        self.w.flag("active", true);
        let r = xyz_angles(&o.frame.rotation.to_rotation_matrix());
        self.w.leaf("xyz_body_rotation", &nums(&r));
        self.w
            .leaf("translation", &vec3(&o.frame.translation.vector));
        self.w.leaf("quadrant", quadrant);
        for (k, v) in params {
            self.w.leaf(k, &v);
        }
        self.w.close(tag);
        if !o.skip_when_end_inside {
            self.note(
                "obstacle",
                &o.name,
                "fails when a path point lies inside it; OpenSim (and the re-import) skip the wrap instead",
                false,
            );
        }
    }

    /// The quadrant of an obstacle's side hint; hints off the axes are
    /// reported.
    fn quadrant(&mut self, o: &ObstacleDef) -> &'static str {
        let Some(h) = o.hint else { return "all" };
        let far = 10.0 * o.shape.size();
        let axes = [
            (Vec3::x(), "+x", "-x"),
            (Vec3::y(), "+y", "-y"),
            (Vec3::z(), "+z", "-z"),
        ];
        for (k, (_, plus, minus)) in axes.iter().enumerate() {
            let others_zero = (0..3).filter(|&i| i != k).all(|i| h[i] == 0.0);
            if others_zero && h[k] != 0.0 {
                let q = if h[k] > 0.0 { *plus } else { *minus };
                if h[k].abs() != far {
                    self.note(
                        "obstacle",
                        &o.name,
                        format!(
                            "side hint {} m written as quadrant {q}; re-import puts the hint at {} m on that axis (the side is kept)",
                            vec3(&h),
                            num(far)
                        ),
                        false,
                    );
                }
                return q;
            }
        }
        // the axis the hint leans towards most
        let k = (0..3)
            .max_by(|&a, &b| h[a].abs().total_cmp(&h[b].abs()))
            .unwrap_or(0);
        let q = if h[k] >= 0.0 { axes[k].1 } else { axes[k].2 };
        self.note(
            "obstacle",
            &o.name,
            format!(
                "side hint {} m is off the obstacle's axes: written as quadrant {q} (the nearest axis)",
                vec3(&h)
            ),
            true,
        );
        q
    }

    fn joint_set(&mut self) {
        self.w.open_set("JointSet", "jointset");
        let joints = std::mem::take(&mut self.joints);
        for j in &joints {
            self.joint(j);
        }
        self.joints = joints;
        self.w.close_set("JointSet", &[]);
    }

    fn joint(&mut self, j: &OsimJoint) {
        let tag = if j.axes.is_empty() {
            "WeldJoint"
        } else {
            "CustomJoint"
        };
        let (pf, cf) = (
            format!("{}_offset", j.parent.0),
            format!("{}_offset", j.child.0),
        );
        let cf = if cf == pf { format!("{cf}_child") } else { cf };
        self.w.open(tag, Some(&j.name));
        self.w.leaf("socket_parent_frame", &pf);
        self.w.leaf("socket_child_frame", &cf);
        if !j.coordinates.is_empty() {
            self.w.open("coordinates", None);
            for name in &j.coordinates {
                if let Some(c) = self.m.skeleton.coordinates.iter().find(|c| &c.name == name) {
                    self.w.open("Coordinate", Some(&c.name));
                    self.w.num("default_value", c.default);
                    self.w.num("default_speed_value", 0.0);
                    self.w.leaf("range", &nums(&c.range));
                    self.w.flag("clamped", c.clamped);
                    self.w.flag("locked", c.locked);
                    self.w.close("Coordinate");
                }
            }
            self.w.close("coordinates");
        }
        self.w.open("frames", None);
        self.offset_frame(&pf, &j.parent.0, &j.parent.1);
        self.offset_frame(&cf, &j.child.0, &j.child.1);
        self.w.close("frames");
        if !j.axes.is_empty() {
            self.spatial_transform(j.axes);
        }
        self.w.close(tag);
    }

    fn offset_frame(&mut self, name: &str, segment: &str, x: &Iso3) {
        self.w.open("PhysicalOffsetFrame", Some(name));
        let path = self.frame_path(segment);
        self.w.leaf("socket_parent", &path);
        self.w.leaf("translation", &vec3(&x.translation.vector));
        let r = xyz_angles(&x.rotation.to_rotation_matrix());
        self.w.leaf("orientation", &nums(&r));
        self.w.close("PhysicalOffsetFrame");
    }

    /// rotation1-3 and translation1-3; unused axes are zero constants along
    /// directions completing a basis (OpenSim needs independent axes).
    fn spatial_transform(&mut self, axes: &[AxisSpec]) {
        let rot: Vec<&AxisSpec> = axes
            .iter()
            .filter(|a| a.motion == AxisMotion::Rotation)
            .collect();
        let tra: Vec<&AxisSpec> = axes
            .iter()
            .filter(|a| a.motion == AxisMotion::Translation)
            .collect();
        self.w.open("SpatialTransform", None);
        for (prefix, used) in [("rotation", rot), ("translation", tra)] {
            let dirs: Vec<Vec3> = used.iter().map(|a| a.direction).collect();
            let fill = complete_basis(&dirs);
            for k in 0..3 {
                self.w
                    .open("TransformAxis", Some(&format!("{prefix}{}", k + 1)));
                match used.get(k) {
                    Some(a) => {
                        self.w.leaf("coordinates", &a.coordinate);
                        self.w.leaf("axis", &vec3(&a.direction));
                        self.function(&a.function, Some("function"));
                    }
                    None => {
                        self.w.leaf("coordinates", "");
                        self.w.leaf("axis", &vec3(&fill[k - used.len()]));
                        self.function(&Function::Constant { value: 0.0 }, Some("function"));
                    }
                }
                self.w.close("TransformAxis");
            }
        }
        self.w.close("SpatialTransform");
    }

    /// A function element.
    fn function(&mut self, f: &Function, name: Option<&str>) {
        match f {
            Function::Linear { slope, intercept } => {
                self.w.open("LinearFunction", name);
                self.w.leaf("coefficients", &nums(&[*slope, *intercept]));
                self.w.close("LinearFunction");
            }
            Function::Constant { value } => {
                self.w.open("Constant", name);
                self.w.num("value", *value);
                self.w.close("Constant");
            }
            Function::Polynomial { coefficients } => {
                // OpenSim lists the highest power first
                let c: Vec<Real> = coefficients.iter().rev().copied().collect();
                self.w.open("PolynomialFunction", name);
                self.w.leaf("coefficients", &nums(&c));
                self.w.close("PolynomialFunction");
            }
            Function::Spline(s) => {
                self.w.open("SimmSpline", name);
                self.w.leaf("x", &nums(s.x()));
                self.w.leaf("y", &nums(s.y()));
                self.w.close("SimmSpline");
            }
            Function::PiecewiseLinear { x, y } => {
                self.w.open("PiecewiseLinearFunction", name);
                self.w.leaf("x", &nums(x));
                self.w.leaf("y", &nums(y));
                self.w.close("PiecewiseLinearFunction");
            }
        }
    }

    /// A property holding a function: `<tag><Function/></tag>`.
    fn function_property(&mut self, tag: &str, f: &Function) {
        self.w.open(tag, None);
        self.function(f, None);
        self.w.close(tag);
    }

    fn constraints(&mut self) {
        let mut names = Names::default();
        let mut groups = Vec::new();
        self.w.open_set("ConstraintSet", "constraintset");
        for mech in &self.m.mechanisms {
            let MechanismKind::CoordinateCoupling(list) = &mech.kind else {
                continue;
            };
            let mut members = Vec::new();
            for c in list {
                let name = names.take(&c.name);
                if name != c.name {
                    self.note(
                        "mechanism",
                        &mech.name,
                        format!(
                            "coupler '{}' renamed '{name}' (names must be unique)",
                            c.name
                        ),
                        false,
                    );
                }
                self.w.open("CoordinateCouplerConstraint", Some(&name));
                self.w.flag("isEnforced", mech.enabled);
                self.w.open("coupled_coordinates_function", None);
                self.function(&c.function, Some("function"));
                self.w.close("coupled_coordinates_function");
                self.w.leaf("independent_coordinate_names", &c.independent);
                self.w.leaf("dependent_coordinate_name", &c.dependent);
                self.w.num("scale_factor", 1.0);
                self.w.close("CoordinateCouplerConstraint");
                members.push(name);
            }
            groups.push((mech.name.clone(), members));
        }
        self.w.close_set("ConstraintSet", &groups);
    }

    fn forces(&mut self) {
        let mut names = Names::default();
        let mut groups = Vec::new();
        self.w.open_set("ForceSet", "forceset");
        let muscles = &self.m.muscles;
        for mu in muscles {
            names.take(&mu.name);
        }
        for mu in muscles {
            self.muscle(mu);
        }
        for mech in &self.m.mechanisms {
            let mut members = Vec::new();
            match &mech.kind {
                MechanismKind::JointViscoelastic(list) => {
                    for s in list {
                        let n = names.take(&format!("{}_{}", mech.name, s.coordinate));
                        self.spring(&n, s, mech.enabled);
                        members.push(n);
                    }
                }
                MechanismKind::CoordinateLimit(list) => {
                    for l in list {
                        let n = names.take(&format!("{}_{}", mech.name, l.coordinate));
                        self.limit(&n, l, mech.enabled);
                        members.push(n);
                    }
                }
                MechanismKind::Bushing(list) => {
                    for b in list {
                        let n = names.take(&b.name);
                        if n != b.name {
                            self.note(
                                "mechanism",
                                &mech.name,
                                format!(
                                    "bushing '{}' renamed '{n}' (names must be unique)",
                                    b.name
                                ),
                                false,
                            );
                        }
                        self.bushing(&n, b, mech.enabled);
                        members.push(n);
                    }
                }
                MechanismKind::JointExponential(_) => {
                    // OpenSim's ExpressionBasedCoordinateForce could hold
                    // it, but the importer does not read expressions
                    self.note(
                        "mechanism",
                        &mech.name,
                        "double-exponential joint torques are not written (no OpenSim element digitus reads back)",
                        mech.enabled,
                    );
                    continue;
                }
                MechanismKind::MusclePassive(mp) => {
                    // OpenSim muscles always carry their passive forces:
                    // all muscles, length dependent and on is what an
                    // OpenSim model is, so nothing needs writing
                    let exact = mech.enabled
                        && mp.length_dependent
                        && mp.muscles.is_empty()
                        && mp.scale == 1.0;
                    if !exact {
                        self.note(
                            "mechanism",
                            &mech.name,
                            "OpenSim muscles always pull passively, all of them, length-dependently and unscaled: a switched-off, partial, single-joint or scaled muscle_passive mechanism cannot be written",
                            true,
                        );
                    }
                    continue;
                }
                // the paths are written as the switch sets them (a disabled
                // one's muscles without PathWraps): exact, nothing to write
                MechanismKind::Gravity(_)
                | MechanismKind::CoordinateCoupling(_)
                | MechanismKind::Wrapping(_) => continue,
            }
            groups.push((mech.name.clone(), members));
        }
        self.w.close_set("ForceSet", &groups);
    }

    fn spring(&mut self, name: &str, s: &JointSpringDamper, enabled: bool) {
        self.w.open("SpringGeneralizedForce", Some(name));
        self.w.flag("appliesForce", enabled);
        self.w.leaf("coordinate", &s.coordinate);
        self.w.num("stiffness", s.stiffness);
        self.w.num("rest_length", s.rest);
        self.w.num("viscosity", s.damping);
        self.w.close("SpringGeneralizedForce");
    }

    /// OpenSim's rotational limits are in degrees, stiffness and damping
    /// per degree; written so that the importer's conversion gives the
    /// values back exactly.
    fn limit(&mut self, name: &str, l: &CoordinateLimit, enabled: bool) {
        let rotational = self
            .m
            .skeleton
            .coordinates
            .iter()
            .find(|c| c.name == l.coordinate)
            .is_none_or(|c| c.motion == AxisMotion::Rotation);
        let w: Real = if rotational {
            Real::to_radians(1.0)
        } else {
            1.0
        };
        self.w.open("CoordinateLimitForce", Some(name));
        self.w.flag("appliesForce", enabled);
        self.w.leaf("coordinate", &l.coordinate);
        self.w
            .num("upper_stiffness", unscale_div(l.stiffness[1], w));
        self.w.num("upper_limit", unscale(l.range[1], w));
        self.w
            .num("lower_stiffness", unscale_div(l.stiffness[0], w));
        self.w.num("lower_limit", unscale(l.range[0], w));
        self.w.num("damping", unscale_div(l.damping, w));
        self.w.num("transition", unscale(l.transition, w));
        self.w.flag("compute_dissipation_energy", false);
        self.w.close("CoordinateLimitForce");
    }

    fn bushing(&mut self, name: &str, b: &Bushing, enabled: bool) {
        self.w.open("FunctionBasedBushingForce", Some(name));
        self.w.flag("appliesForce", enabled);
        let (f1, f2) = (format!("{name}_frame1"), format!("{name}_frame2"));
        self.w.leaf("socket_frame1", &f1);
        self.w.leaf("socket_frame2", &f2);
        self.w.open("frames", None);
        self.offset_frame(&f1, &b.frame1.segment, &b.frame1.frame);
        self.offset_frame(&f2, &b.frame2.segment, &b.frame2.frame);
        self.w.close("frames");
        let zero = Function::Constant { value: 0.0 };
        for (tag, f) in [
            ("m_x_theta_x_function", &b.moment[0]),
            ("m_y_theta_y_function", &b.moment[1]),
            ("m_z_theta_z_function", &b.moment[2]),
            ("f_x_delta_x_function", &b.force[0]),
            ("f_y_delta_y_function", &b.force[1]),
            ("f_z_delta_z_function", &b.force[2]),
        ] {
            self.function_property(tag, f.as_ref().unwrap_or(&zero));
        }
        self.w
            .leaf("rotational_damping", &vec3(&b.rotational_damping));
        self.w
            .leaf("translational_damping", &vec3(&b.translational_damping));
        self.w.close("FunctionBasedBushingForce");
    }

    fn muscle(&mut self, mu: &MuscleDef) {
        if mu.origin_on.is_some() {
            self.note(
                "muscle",
                &mu.name,
                "originates on another muscle's tendon, which OpenSim cannot express: left out",
                true,
            );
            return;
        }
        let (tag, hill) = match &mu.hill {
            Some(h) => (
                match h.model {
                    HillModel::Millard2012(_) => "Millard2012EquilibriumMuscle",
                    HillModel::Thelen2003(_) => "Thelen2003Muscle",
                    HillModel::Schutte1993(_) => "Schutte1993Muscle_Deprecated",
                    HillModel::DeGrooteFregly2016(_) => "DeGrooteFregly2016Muscle",
                },
                Some(h),
            ),
            None => ("Millard2012EquilibriumMuscle", None),
        };
        self.w.open(tag, Some(&mu.name));
        // a path without a force model: a muscle that applies no force
        self.w.flag("appliesForce", hill.is_some());
        self.geometry_path(mu);
        if let Some(h) = hill {
            self.hill(&mu.name, h);
        }
        self.w.close(tag);
    }

    fn geometry_path(&mut self, mu: &MuscleDef) {
        self.w.open("GeometryPath", Some("geometrypath"));
        self.w.open("PathPointSet", None);
        self.w.open("objects", None);
        for (k, p) in mu.points.iter().enumerate() {
            let name = format!("{}-P{}", mu.name, k + 1);
            let tag = match p.kind {
                PointDefKind::Fixed => "PathPoint",
                PointDefKind::Conditional { .. } => "ConditionalPathPoint",
                PointDefKind::Moving(_) => "MovingPathPoint",
            };
            self.w.open(tag, Some(&name));
            let path = self.frame_path(&p.segment);
            self.w.leaf("socket_parent_frame", &path);
            self.w.leaf("location", &vec3(&p.position));
            match &p.kind {
                PointDefKind::Fixed => {}
                PointDefKind::Conditional { coordinate, range } => {
                    let c = self.coordinate_path(coordinate);
                    self.w.leaf("socket_coordinate", &c);
                    self.w.leaf("range", &nums(range));
                }
                PointDefKind::Moving(components) => {
                    for (k, comp) in components.iter().enumerate() {
                        if let Some((c, _)) = comp {
                            let c = self.coordinate_path(c);
                            self.w
                                .leaf(&format!("socket_{}_coordinate", ["x", "y", "z"][k]), &c);
                        }
                    }
                    for (k, comp) in components.iter().enumerate() {
                        if let Some((_, f)) = comp {
                            self.function_property(&format!("{}_location", ["x", "y", "z"][k]), f);
                        }
                    }
                }
            }
            self.w.close(tag);
        }
        self.w.close("objects");
        self.w.close("PathPointSet");
        self.w.open("PathWrapSet", None);
        self.w.open("objects", None);
        let mut names = Names::default();
        // a disabled `wrapping` mechanism compiles the muscle without its
        // wraps: so is it written
        let wraps: &[(String, usize)] = if self.m.wraps_left_out(&mu.name) {
            &[]
        } else {
            &mu.wraps
        };
        for (obstacle, after) in wraps {
            let ring = self
                .m
                .obstacles
                .iter()
                .any(|o| &o.name == obstacle && matches!(o.shape, Shape::Ring { .. }));
            if ring {
                continue;
            }
            let n = names.take("pathwrap");
            self.w.open("PathWrap", Some(&n));
            self.w.leaf("wrap_object", obstacle);
            self.w.leaf("method", "hybrid");
            // exactly the stretch after point `after` (1-based range)
            self.w
                .leaf("range", &format!("{} {}", after + 1, after + 2));
            self.w.close("PathWrap");
        }
        self.w.close("objects");
        self.w.close("PathWrapSet");
        self.w.close("GeometryPath");
    }

    fn coordinate_path(&self, coordinate: &str) -> String {
        match self.owner.get(coordinate) {
            Some(j) => format!("/jointset/{j}/{coordinate}"),
            None => coordinate.to_string(),
        }
    }

    /// The Muscle properties of a Hill model, then the class's own.
    fn hill(&mut self, name: &str, h: &MuscleTendon) {
        self.w.num("max_isometric_force", h.max_isometric_force);
        self.w.num("optimal_fiber_length", h.optimal_fiber_length);
        self.w.num("tendon_slack_length", h.tendon_slack_length);
        self.w
            .num("pennation_angle_at_optimal", h.pennation_at_optimal);
        self.w
            .num("max_contraction_velocity", h.max_contraction_velocity);
        let a = &h.activation;
        self.w.flag("ignore_activation_dynamics", a.instantaneous);
        self.w.num("default_activation", a.default);
        match &h.model {
            HillModel::Millard2012(m) => {
                self.activation_constants(h);
                self.w.num("minimum_activation", a.minimum);
                self.millard(name, m);
            }
            HillModel::Thelen2003(t) => {
                self.activation_constants(h);
                self.w.num("minimum_activation", a.minimum);
                self.thelen(t);
            }
            HillModel::DeGrooteFregly2016(g) => {
                self.activation_constants(h);
                self.w.num("minimum_activation", a.minimum);
                self.w.num("fiber_damping", g.fiber_damping);
                self.w.num(
                    "passive_fiber_strain_at_one_norm_force",
                    g.passive_fiber_strain_at_one_norm_force,
                );
                self.w.num(
                    "tendon_strain_at_one_norm_force",
                    g.tendon_strain_at_one_norm_force,
                );
                self.w
                    .num("active_force_width_scale", g.active_force_width_scale);
                self.w
                    .flag("ignore_passive_fiber_force", g.ignore_passive_fiber_force);
                self.w.flag("ignore_tendon_compliance", g.rigid_tendon);
            }
            HillModel::Schutte1993(s) => {
                // OpenSim's Schutte muscle has no time constants: written
                // only when they differ from what the importer assumes
                let d = digitus_muscle::Activation::default();
                if a.activation_time_constant != d.activation_time_constant
                    || a.deactivation_time_constant != d.deactivation_time_constant
                {
                    self.activation_constants(h);
                    self.note(
                        "muscle",
                        name,
                        "Schutte1993 muscle with activation time constants: written as activation_time_constant and deactivation_time_constant, which digitus reads back and OpenSim ignores",
                        false,
                    );
                }
                self.w.num("min_control", a.minimum);
                self.schutte(s);
            }
        }
    }

    fn activation_constants(&mut self, h: &MuscleTendon) {
        let a = &h.activation;
        self.w
            .num("activation_time_constant", a.activation_time_constant);
        self.w
            .num("deactivation_time_constant", a.deactivation_time_constant);
    }

    fn millard(&mut self, name: &str, m: &Millard2012) {
        self.w.flag("ignore_tendon_compliance", m.rigid_tendon);
        self.w.num("fiber_damping", m.fiber_damping);
        self.w.num("maximum_pennation_angle", m.maximum_pennation);
        let opt = |w: &mut W, tag: &str, v: Option<Real>| {
            if let Some(v) = v {
                w.num(tag, v);
            }
        };
        let a = &m.active_force_length;
        self.w.open(
            "ActiveForceLengthCurve",
            Some(&format!("{name}_ActiveForceLengthCurve")),
        );
        self.w.num(
            "min_norm_active_fiber_length",
            a.min_norm_active_fiber_length,
        );
        self.w.num(
            "transition_norm_fiber_length",
            a.transition_norm_fiber_length,
        );
        self.w.num(
            "max_norm_active_fiber_length",
            a.max_norm_active_fiber_length,
        );
        self.w
            .num("shallow_ascending_slope", a.shallow_ascending_slope);
        self.w.num("minimum_value", a.minimum_value);
        self.w.close("ActiveForceLengthCurve");
        let v = &m.force_velocity;
        self.w.open(
            "ForceVelocityCurve",
            Some(&format!("{name}_ForceVelocityCurve")),
        );
        self.w
            .num("concentric_slope_at_vmax", v.concentric_slope_at_vmax);
        self.w
            .num("concentric_slope_near_vmax", v.concentric_slope_near_vmax);
        self.w.num("isometric_slope", v.isometric_slope);
        self.w
            .num("eccentric_slope_at_vmax", v.eccentric_slope_at_vmax);
        self.w
            .num("eccentric_slope_near_vmax", v.eccentric_slope_near_vmax);
        self.w.num(
            "max_eccentric_velocity_force_multiplier",
            v.max_eccentric_velocity_force_multiplier,
        );
        self.w.num("concentric_curviness", v.concentric_curviness);
        self.w.num("eccentric_curviness", v.eccentric_curviness);
        self.w.close("ForceVelocityCurve");
        let p = &m.fiber_force_length;
        self.w.open(
            "FiberForceLengthCurve",
            Some(&format!("{name}_FiberForceLengthCurve")),
        );
        self.w.num("strain_at_zero_force", p.strain_at_zero_force);
        self.w
            .num("strain_at_one_norm_force", p.strain_at_one_norm_force);
        opt(
            &mut self.w,
            "stiffness_at_low_force",
            p.stiffness_at_low_force,
        );
        opt(
            &mut self.w,
            "stiffness_at_one_norm_force",
            p.stiffness_at_one_norm_force,
        );
        opt(&mut self.w, "curviness", p.curviness);
        self.w.close("FiberForceLengthCurve");
        let t = &m.tendon_force_length;
        self.w.open(
            "TendonForceLengthCurve",
            Some(&format!("{name}_TendonForceLengthCurve")),
        );
        self.w
            .num("strain_at_one_norm_force", t.strain_at_one_norm_force);
        opt(
            &mut self.w,
            "stiffness_at_one_norm_force",
            t.stiffness_at_one_norm_force,
        );
        opt(
            &mut self.w,
            "norm_force_at_toe_end",
            t.norm_force_at_toe_end,
        );
        opt(&mut self.w, "curviness", t.curviness);
        self.w.close("TendonForceLengthCurve");
    }

    fn thelen(&mut self, t: &Thelen2003) {
        self.w.num("FmaxTendonStrain", t.fmax_tendon_strain);
        self.w.num("FmaxMuscleStrain", t.fmax_muscle_strain);
        self.w.num("KshapeActive", t.kshape_active);
        self.w.num("KshapePassive", t.kshape_passive);
        self.w.num("Af", t.af);
        self.w.num("Flen", t.flen);
        self.w
            .num("fv_linear_extrap_threshold", t.fv_linear_extrap_threshold);
        self.w.num("maximum_pennation_angle", t.maximum_pennation);
    }

    fn schutte(&mut self, s: &Schutte1993) {
        self.w.num("time_scale", s.time_scale);
        self.w.num("activation1", s.activation1);
        self.w.num("activation2", s.activation2);
        self.w.num("damping", s.damping);
        self.function(&s.tendon_force_length, Some("tendon_force_length_curve"));
        self.function(&s.active_force_length, Some("active_force_length_curve"));
        // None: OpenSim's built-in exponential, which it uses without a curve
        if let Some(p) = &s.passive_force_length {
            self.function(p, Some("passive_force_length_curve"));
        }
    }

    fn markers(&mut self) {
        self.w.open_set("MarkerSet", "markerset");
        for l in &self.m.skeleton.landmarks {
            self.w.open("Marker", Some(&l.name));
            let path = self.frame_path(&l.segment);
            self.w.leaf("socket_parent_frame", &path);
            self.w.leaf("location", &vec3(&l.position));
            self.w.flag("fixed", false);
            self.w.close("Marker");
        }
        self.w.close_set("MarkerSet", &[]);
    }
}

/// Length written for an infinite digitus cylinder [m]: far beyond any
/// hand or arm path, so the capsule it becomes on re-import is touched
/// only on its straight part.
pub const INFINITE_CYLINDER_LENGTH: Real = 1000.0;

/// The axis chain in parts that each fit a CustomJoint: translations
/// first (at most three), then at most three rotations.
fn split_axes(axes: &[AxisSpec]) -> Vec<&[AxisSpec]> {
    let mut parts = Vec::new();
    let mut start = 0;
    let (mut nt, mut nr) = (0, 0);
    for (i, a) in axes.iter().enumerate() {
        let fits = match a.motion {
            AxisMotion::Translation => nr == 0 && nt < 3,
            AxisMotion::Rotation => nr < 3,
        };
        if !fits {
            parts.push(&axes[start..i]);
            start = i;
            nt = 0;
            nr = 0;
        }
        match a.motion {
            AxisMotion::Translation => nt += 1,
            AxisMotion::Rotation => nr += 1,
        }
    }
    parts.push(&axes[start..]);
    parts
}

/// Unit directions that, with `used`, span space (for unused axes).
fn complete_basis(used: &[Vec3]) -> Vec<Vec3> {
    let mut basis: Vec<Vec3> = Vec::new();
    for u in used {
        let mut v = *u;
        for b in &basis {
            v -= b * b.dot(&v);
        }
        if v.norm() > 1e-9 {
            basis.push(v.normalize());
        }
    }
    let mut out = Vec::new();
    for e in [Vec3::x(), Vec3::y(), Vec3::z()] {
        if basis.len() >= 3 {
            break;
        }
        let mut v = e;
        for b in &basis {
            v -= b * b.dot(&v);
        }
        if v.norm() > 1e-6 {
            let v = v.normalize();
            basis.push(v);
            out.push(v);
        }
    }
    // enough directions for every unused slot (dependent used axes leave
    // more slots than the basis needs)
    while out.len() + used.len() < 3 {
        out.push(out.last().copied().unwrap_or(Vec3::z()));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_back_exactly() {
        for v in [0.1, -0.0, 1e-300, 9.806_65, std::f64::consts::PI, 1.0 / 3.0] {
            assert_eq!(num(v).parse::<Real>().unwrap().to_bits(), v.to_bits());
        }
    }

    /// Not every value is reachable (x·w skips some doubles), but the
    /// chosen x lands on it or next to it.
    #[test]
    fn degree_conversion_is_inverted_to_the_last_bit() {
        let w = Real::to_radians(1.0);
        let (mut exact, mut n) = (0, 0);
        for k in 1..2000 {
            let v = k as Real * 0.000_731;
            let ulp = Real::from_bits(v.to_bits() + 1) - v;
            for back in [unscale(v, w) * w, unscale_div(v, w) / w] {
                assert!((back - v).abs() <= ulp, "{v}: {back}");
                exact += usize::from(back == v);
                n += 1;
            }
        }
        assert!(exact * 10 >= n * 8, "{exact} of {n} exact");
    }

    #[test]
    fn axis_chains_split_into_custom_joints() {
        let ax = |motion| AxisSpec {
            motion,
            direction: Vec3::z(),
            coordinate: String::new(),
            function: Function::identity(),
        };
        let (t, r) = (AxisMotion::Translation, AxisMotion::Rotation);
        let chain = [ax(t), ax(r), ax(r), ax(t), ax(r), ax(r), ax(r), ax(r)];
        let lens: Vec<usize> = split_axes(&chain).iter().map(|p| p.len()).collect();
        assert_eq!(lens, [3, 4, 1]);
        assert_eq!(split_axes(&[]).len(), 1);
    }

    #[test]
    fn escaping() {
        assert_eq!(esc("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
    }

    #[test]
    fn basis_completion_is_orthogonal_to_the_used_axes() {
        let u = [Vec3::new(0.0, 0.0, 1.0), Vec3::new(-1.0, 0.0, 0.0)];
        let f = complete_basis(&u);
        assert_eq!(f.len(), 1);
        assert!(f[0].dot(&u[0]).abs() < 1e-15 && f[0].dot(&u[1]).abs() < 1e-15);
    }
}
