//! A model (skeleton + mechanisms + reference subject) and its compiled form.

use crate::error::{Location, ModelError};
use crate::geometry::{FramePlan, GeometryBuffers};
use crate::mechanism::{Mechanism, MechanismKind};
use crate::muscle::{MuscleDef, MusclePath, ObstacleDef, compile_muscles};
use crate::passive::{MusclePassiveForces, PassiveForces};
use crate::scale::Subject;
use digitus_body::Poses;
use digitus_body::{CoordinateIndex, SegmentIndex, Skeleton, SkeletonSpec};
use digitus_math::{Real, Vec3};
use digitus_muscle::HillMuscle;
use digitus_path::{PathError, PathState, PointKind};

/// A model as written in a file: names and plain values.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// Model name.
    pub name: String,
    /// The hand size the geometry describes (needed to scale the model).
    pub subject: Option<Subject>,
    /// Segments, joints, coordinates and landmarks. Couplers come from
    /// enabled `coordinate_coupling` mechanisms, not from here.
    pub skeleton: SkeletonSpec,
    /// Switchable mechanisms.
    pub mechanisms: Vec<Mechanism>,
    /// Wrapping obstacles attached to segments.
    pub obstacles: Vec<ObstacleDef>,
    /// Muscle-tendon units (their paths).
    pub muscles: Vec<MuscleDef>,
}

/// A model ready for computation.
#[derive(Clone, Debug)]
pub struct CompiledModel {
    /// The tree with the enabled couplers.
    pub skeleton: Skeleton,
    /// Gravity in the forearm frame [m/s²]; zero when gravity is off.
    pub gravity: Vec3,
    /// Muscle paths, in the model's order.
    pub muscles: Vec<MusclePath>,
    passive: PassiveForces,
    muscle_passive: Vec<MusclePassiveForces>,
    /// The muscles' obstacle frames, each distinct one once.
    pub(crate) frame_plan: FramePlan,
}

/// Length and moment arms of one muscle at one posture (`Default`: empty,
/// to evaluate into).
#[derive(Clone, Debug, Default)]
pub struct MuscleGeometry {
    /// Muscle-tendon length L [m].
    pub length: Real,
    /// Moment arms r = −∂L/∂q [m], per coordinate.
    pub moment_arms: Vec<Real>,
    /// The evaluated path (nodes, contacts).
    pub state: PathState,
}

impl Model {
    /// A mechanism by name.
    pub fn mechanism(&self, name: &str) -> Option<&Mechanism> {
        self.mechanisms.iter().find(|m| m.name == name)
    }

    /// Switch a mechanism on or off; errors list the known names.
    pub fn set_enabled(&mut self, name: &str, enabled: bool) -> Result<(), ModelError> {
        let known: Vec<String> = self.mechanisms.iter().map(|m| m.name.clone()).collect();
        let m = self
            .mechanisms
            .iter_mut()
            .find(|m| m.name == name)
            .ok_or_else(|| ModelError::Mechanism {
                location: Location::default(),
                mechanism: name.to_string(),
                message: format!("no such mechanism; the model has: {}", known.join(", ")),
            })?;
        m.enabled = enabled;
        Ok(())
    }

    /// The skeleton spec with the couplers of enabled coupling mechanisms.
    pub fn skeleton_spec(&self) -> SkeletonSpec {
        let mut spec = self.skeleton.clone();
        spec.couplers = self
            .mechanisms
            .iter()
            .filter(|m| m.enabled)
            .filter_map(|m| match &m.kind {
                MechanismKind::CoordinateCoupling(c) => Some(c.clone()),
                _ => None,
            })
            .flatten()
            .collect();
        spec
    }

    /// Validate and compile.
    pub fn compile(&self) -> Result<CompiledModel, ModelError> {
        self.check_mechanisms()?;
        let skeleton = Skeleton::new(self.skeleton_spec()).map_err(|e| ModelError::Skeleton {
            location: Location::default(),
            error: Box::new(e),
        })?;
        let mut gravity = Vec3::zeros();
        let mut passive = PassiveForces::default();
        for m in self.mechanisms.iter().filter(|m| m.enabled) {
            let error = |message| mechanism_error(&m.name, message);
            match &m.kind {
                MechanismKind::Gravity(g) => gravity += g.vector(),
                MechanismKind::JointViscoelastic(list) => {
                    for s in list {
                        passive.add_spring(&skeleton, s).map_err(error)?;
                    }
                }
                MechanismKind::CoordinateLimit(list) => {
                    for l in list {
                        passive.add_limit(&skeleton, l).map_err(error)?;
                    }
                }
                MechanismKind::Bushing(list) => {
                    for b in list {
                        passive.add_bushing(&skeleton, b).map_err(error)?;
                    }
                }
                MechanismKind::JointExponential(list) => {
                    for j in list {
                        passive.add_exponential(&skeleton, j).map_err(error)?;
                    }
                }
                MechanismKind::CoordinateCoupling(_)
                | MechanismKind::MusclePassive(_)
                | MechanismKind::Wrapping(_) => {}
            }
        }
        let mut muscles =
            compile_muscles(&skeleton, &self.obstacles, &self.muscles).map_err(|e| {
                ModelError::Muscle {
                    location: Location::default(),
                    element: (e.obstacle, e.index),
                    message: e.message,
                }
            })?;
        // a disabled `wrapping` mechanism leaves its muscles' wraps out
        // (seed 003's VIA configuration); they are compiled, and so
        // checked, all the same: a model that compiles with it off also
        // compiles with it on
        for mu in &mut muscles {
            if self.wraps_left_out(&mu.name) {
                mu.path.obstacles.clear();
            }
        }
        let frame_plan = FramePlan::new(muscles.iter().map(|m| &m.path));
        let mut compiled = CompiledModel {
            skeleton,
            gravity,
            muscles,
            passive,
            muscle_passive: Vec::new(),
            frame_plan,
        };
        // muscle passive forces need the compiled paths (and, for the
        // single-joint replacement, their torques sampled over each joint)
        for m in self.mechanisms.iter().filter(|m| m.enabled) {
            if let MechanismKind::MusclePassive(mp) = &m.kind {
                let c = MusclePassiveForces::compile(&compiled, mp)
                    .map_err(|message| mechanism_error(&m.name, message))?;
                compiled.muscle_passive.push(c);
            }
        }
        Ok(compiled)
    }

    /// True if muscle `name` is compiled without its wraps: a disabled
    /// `wrapping` mechanism lists it or lists no muscle (then it applies to
    /// all). Its path then runs straight through its points.
    pub fn wraps_left_out(&self, name: &str) -> bool {
        self.mechanisms.iter().any(|m| match &m.kind {
            MechanismKind::Wrapping(w) => {
                !m.enabled && (w.muscles.is_empty() || w.muscles.iter().any(|x| x == name))
            }
            _ => false,
        })
    }

    /// Names unique, parameters finite and physical, references resolvable
    /// (couplers are checked by the skeleton).
    fn check_mechanisms(&self) -> Result<(), ModelError> {
        for (i, m) in self.mechanisms.iter().enumerate() {
            if self.mechanisms[..i].iter().any(|o| o.name == m.name) {
                return Err(mechanism_error(&m.name, "duplicate mechanism name".into()));
            }
            match &m.kind {
                MechanismKind::Gravity(g) => {
                    if !g.vector().iter().all(|x| x.is_finite()) {
                        return Err(mechanism_error(&m.name, "gravity must be finite".into()));
                    }
                }
                MechanismKind::JointViscoelastic(list) => {
                    for s in list {
                        self.check_coordinate(&m.name, &s.coordinate)?;
                        if !(s.stiffness.is_finite()
                            && s.stiffness >= 0.0
                            && s.damping.is_finite()
                            && s.damping >= 0.0
                            && s.rest.is_finite())
                        {
                            return Err(mechanism_error(
                                &m.name,
                                format!(
                                    "coordinate '{}': stiffness and damping must be finite and >= 0",
                                    s.coordinate
                                ),
                            ));
                        }
                    }
                }
                MechanismKind::CoordinateLimit(list) => {
                    for l in list {
                        self.check_coordinate(&m.name, &l.coordinate)?;
                        let [lo, hi] = l.range;
                        let finite_nonneg = |v: Real| v.is_finite() && v >= 0.0;
                        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                            return Err(mechanism_error(
                                &m.name,
                                format!(
                                    "coordinate '{}': limits must be finite with lower <= upper, got [{lo}, {hi}]",
                                    l.coordinate
                                ),
                            ));
                        }
                        if !(l.stiffness.iter().all(|k| finite_nonneg(*k))
                            && finite_nonneg(l.damping)
                            && finite_nonneg(l.transition))
                        {
                            return Err(mechanism_error(
                                &m.name,
                                format!(
                                    "coordinate '{}': stiffness, damping and transition must be finite and >= 0",
                                    l.coordinate
                                ),
                            ));
                        }
                    }
                }
                MechanismKind::Bushing(list) => {
                    for b in list {
                        for f in [&b.frame1, &b.frame2] {
                            if !self.skeleton.segments.iter().any(|s| s.name == f.segment) {
                                return Err(mechanism_error(
                                    &m.name,
                                    format!(
                                        "bushing '{}': unknown segment '{}'",
                                        b.name, f.segment
                                    ),
                                ));
                            }
                        }
                        let damping = b
                            .rotational_damping
                            .iter()
                            .chain(b.translational_damping.iter());
                        if !damping.into_iter().all(|d| d.is_finite() && *d >= 0.0) {
                            return Err(mechanism_error(
                                &m.name,
                                format!("bushing '{}': damping must be finite and >= 0", b.name),
                            ));
                        }
                        let functions = b.moment.iter().chain(b.force.iter()).flatten();
                        if !functions.into_iter().all(|f| f.is_finite()) {
                            return Err(mechanism_error(
                                &m.name,
                                format!("bushing '{}': a stiffness function is not finite", b.name),
                            ));
                        }
                    }
                }
                MechanismKind::JointExponential(list) => {
                    for j in list {
                        self.check_coordinate(&m.name, &j.coordinate)?;
                        let finite = j.extension.iter().chain(&j.flexion).all(|v| v.is_finite());
                        let valid = finite
                            && j.damping.is_finite()
                            && j.damping >= 0.0
                            && j.extension[0] >= 0.0
                            && j.flexion[0] >= 0.0;
                        if !valid {
                            return Err(mechanism_error(
                                &m.name,
                                format!(
                                    "coordinate '{}': amplitudes and damping must be finite and >= 0, rates and onsets finite",
                                    j.coordinate
                                ),
                            ));
                        }
                    }
                }
                MechanismKind::MusclePassive(mp) => {
                    for name in &mp.muscles {
                        let muscle = self.muscles.iter().find(|x| &x.name == name);
                        match muscle {
                            None => {
                                let known: Vec<&str> =
                                    self.muscles.iter().map(|x| x.name.as_str()).collect();
                                return Err(mechanism_error(
                                    &m.name,
                                    format!("unknown muscle '{name}'{}", suggestion(name, &known)),
                                ));
                            }
                            Some(x) if x.hill.is_none() => {
                                return Err(mechanism_error(
                                    &m.name,
                                    format!("muscle '{name}' has no Hill model"),
                                ));
                            }
                            Some(_) => {}
                        }
                    }
                    if !(mp.scale.is_finite() && mp.scale >= 0.0) {
                        return Err(mechanism_error(
                            &m.name,
                            format!("scale must be finite and >= 0, got {}", mp.scale),
                        ));
                    }
                    for (c, v) in &mp.reference {
                        self.check_coordinate(&m.name, c)?;
                        if !v.is_finite() {
                            return Err(mechanism_error(
                                &m.name,
                                format!("reference value of '{c}' must be finite"),
                            ));
                        }
                    }
                }
                MechanismKind::Wrapping(w) => {
                    for name in &w.muscles {
                        if !self.muscles.iter().any(|x| &x.name == name) {
                            let known: Vec<&str> =
                                self.muscles.iter().map(|x| x.name.as_str()).collect();
                            return Err(mechanism_error(
                                &m.name,
                                format!("unknown muscle '{name}'{}", suggestion(name, &known)),
                            ));
                        }
                    }
                }
                MechanismKind::CoordinateCoupling(_) => {}
            }
        }
        Ok(())
    }

    fn check_coordinate(&self, mechanism: &str, name: &str) -> Result<(), ModelError> {
        if self.skeleton.coordinates.iter().any(|c| c.name == name) {
            Ok(())
        } else {
            Err(mechanism_error(
                mechanism,
                format!("unknown coordinate '{name}'"),
            ))
        }
    }
}

fn mechanism_error(name: &str, message: String) -> ModelError {
    ModelError::Mechanism {
        location: Location::default(),
        mechanism: name.to_string(),
        message,
    }
}

impl CompiledModel {
    /// Generalised passive forces of the enabled mechanisms [N·m or N], per
    /// coordinate: joint springs and dampers τ = −k (q − q₀) − β q̇,
    /// coordinate-limit springs and bushings (see [`CoordinateLimit`] and
    /// [`Bushing`](crate::mechanism::Bushing)).
    ///
    /// [`CoordinateLimit`]: crate::mechanism::CoordinateLimit
    pub fn passive_forces(&self, q: &[Real], qdot: &[Real]) -> Result<Vec<Real>, ModelError> {
        let sk = &self.skeleton;
        let skeleton_error = |e| ModelError::Skeleton {
            location: Location::default(),
            error: Box::new(e),
        };
        sk.check_input("qdot", qdot).map_err(skeleton_error)?;
        let poses = sk.poses(q).map_err(skeleton_error)?;
        let mut tau = vec![0.0; sk.n_coordinates()];
        self.passive.add_to(sk, &poses, q, qdot, &mut tau);
        for mp in &self.muscle_passive {
            mp.add_to(self, &poses, &mut tau)?;
        }
        Ok(tau)
    }

    /// Add to `tau` the generalised forces of the passive mechanisms that
    /// depend on the posture and speeds alone [N·m or N]: joint springs,
    /// limits, bushings, exponentials and single-joint replacement curves.
    /// [`passive_forces`](Self::passive_forces) is these plus the
    /// length-dependent muscle forces of [`passive_muscles`](Self::passive_muscles)
    /// at static equilibrium; forward dynamics with fibre-length states
    /// computes those from its own states.
    pub fn joint_passive_forces(&self, poses: &Poses, qdot: &[Real], tau: &mut [Real]) {
        self.passive
            .add_to(&self.skeleton, poses, poses.q(), qdot, tau);
        for mp in &self.muscle_passive {
            mp.add_replacement(poses, tau);
        }
    }

    /// The muscles whose length-dependent passive forces the enabled
    /// `muscle_passive` mechanisms apply: (muscle index, Hill unit, the
    /// mechanism's torque scale).
    pub fn passive_muscles(&self) -> impl Iterator<Item = (usize, &HillMuscle, Real)> {
        self.muscle_passive.iter().flat_map(|mp| {
            mp.length_dependent_units()
                .iter()
                .map(move |(m, u)| (*m, u, mp.scale()))
        })
    }

    /// True if the model has passive joint forces switched on.
    pub fn has_passive_forces(&self) -> bool {
        !self.passive.is_empty() || !self.muscle_passive.is_empty()
    }

    /// Forward dynamics with gravity and passive joint forces plus the
    /// applied generalised forces `tau`.
    pub fn accelerations(
        &self,
        q: &[Real],
        qdot: &[Real],
        tau: &[Real],
    ) -> Result<Vec<Real>, ModelError> {
        let passive = self.passive_forces(q, qdot)?;
        let total: Vec<Real> = tau.iter().zip(&passive).map(|(a, b)| a + b).collect();
        self.skeleton
            .forward_dynamics(q, qdot, &total, &self.gravity)
            .map(|f| f.qddot)
            .map_err(|e| ModelError::Skeleton {
                location: Location::default(),
                error: Box::new(e),
            })
    }

    /// Muscle index by name, with an error naming the closest match.
    pub fn muscle(&self, name: &str) -> Result<usize, String> {
        let names = self.muscles.iter().map(|m| m.name.as_str());
        self.muscles
            .iter()
            .position(|m| m.name == name)
            .ok_or_else(|| unknown("muscle", name, names))
    }

    /// Length and moment arms of muscle `m` at `poses`. A muscle that
    /// originates on a tendon starts at the host's material point and its
    /// moment arms include that point's sliding.
    pub fn muscle_geometry(&self, poses: &Poses, m: usize) -> Result<MuscleGeometry, PathError> {
        self.muscle_geometry_with(poses, m, true)
    }

    /// [`muscle_geometry`](Self::muscle_geometry) with the origin of a
    /// muscle that originates on a tendon held where it is, on the bone:
    /// its moment arms leave out the host tendon's sliding (what a cadaver
    /// experiment measures with the lumbrical's origin freed from the FDP
    /// tendon and loaded on its own). Other muscles are unaffected.
    pub fn muscle_geometry_origin_held(
        &self,
        poses: &Poses,
        m: usize,
    ) -> Result<MuscleGeometry, PathError> {
        self.muscle_geometry_with(poses, m, false)
    }

    /// Length and moment arms of every muscle at `poses`, in the model's
    /// order: [`muscle_geometry`](Self::muscle_geometry) of each, with each
    /// path evaluated once (a muscle that originates on a tendon reuses
    /// its host's evaluated path). An error is that of the first muscle,
    /// in the model's order, whose geometry fails.
    pub fn muscles_geometry(&self, poses: &Poses) -> Result<Vec<MuscleGeometry>, PathError> {
        self.muscles_geometry_with(poses, true)
    }

    /// [`muscles_geometry`](Self::muscles_geometry) with the origins of the
    /// muscles that originate on a tendon held where they are, as
    /// [`muscle_geometry_origin_held`](Self::muscle_geometry_origin_held).
    pub fn muscles_geometry_origin_held(
        &self,
        poses: &Poses,
    ) -> Result<Vec<MuscleGeometry>, PathError> {
        self.muscles_geometry_with(poses, false)
    }

    fn muscles_geometry_with(
        &self,
        poses: &Poses,
        origin_slides: bool,
    ) -> Result<Vec<MuscleGeometry>, PathError> {
        let mut buffers = GeometryBuffers::default();
        self.geometries_into(poses, &mut buffers, origin_slides)?;
        Ok(buffers.into_geometries())
    }

    fn muscle_geometry_with(
        &self,
        poses: &Poses,
        m: usize,
        origin_slides: bool,
    ) -> Result<MuscleGeometry, PathError> {
        let mut g = MuscleGeometry::default();
        match self.muscles[m].origin_on {
            None => self.plain_geometry_into(poses, m, None, &mut g)?,
            Some((host, distal)) => {
                let hs = self.muscles[host]
                    .path
                    .evaluate(&self.skeleton, poses, None)?;
                self.tendon_origin_geometry_into(
                    poses,
                    (m, None),
                    (host, distal, &hs),
                    origin_slides,
                    &mut g,
                )?;
            }
        }
        Ok(g)
    }

    /// The free coordinates muscle `m` crosses: those of the joints between
    /// the segments its points and obstacles ride on, and those driving its
    /// moving and conditional points (with its host's, for a muscle that
    /// originates on a tendon). Its moment arms about all other free
    /// coordinates are zero.
    pub fn crossed_coordinates(&self, m: usize) -> Vec<CoordinateIndex> {
        let sk = &self.skeleton;
        let mut segments = Vec::new();
        let mut driving = Vec::new();
        let mut muscle = Some(m);
        while let Some(i) = muscle {
            let path = &self.muscles[i].path;
            segments.extend(path.points.iter().map(|p| p.segment));
            segments.extend(path.obstacles.iter().map(|o| o.obstacle.segment));
            for p in &path.points {
                match &p.kind {
                    PointKind::Fixed => {}
                    PointKind::Conditional { coordinate, .. } => driving.push(*coordinate),
                    PointKind::Moving { components } => {
                        driving.extend(components.iter().flatten().map(|(c, _)| *c))
                    }
                }
            }
            muscle = self.muscles[i].origin_on.map(|(host, _)| host);
        }
        let mut out = sk.coordinates_between(&segments);
        for c in driving {
            let free = sk.coupler_of(c).map_or(c, |(independent, _)| independent);
            if !out.contains(&free) {
                out.push(free);
            }
        }
        out.sort_by_key(|c| c.index());
        out
    }

    /// Segment index by name, with an error naming the closest match.
    pub fn segment(&self, name: &str) -> Result<SegmentIndex, String> {
        let names = self.skeleton.segments().iter().map(|s| s.name.as_str());
        self.skeleton
            .segment(name)
            .ok_or_else(|| unknown("segment", name, names))
    }

    /// Coordinate index by name, with an error naming the closest match.
    pub fn coordinate(&self, name: &str) -> Result<CoordinateIndex, String> {
        let names = self.skeleton.coordinates().iter().map(|c| c.name.as_str());
        self.skeleton
            .coordinate(name)
            .ok_or_else(|| unknown("coordinate", name, names))
    }
}

/// "unknown WHAT 'name', did you mean 'x'?"
fn unknown<'a>(what: &str, name: &str, known: impl Iterator<Item = &'a str>) -> String {
    let known: Vec<&str> = known.collect();
    format!("unknown {what} '{name}'{}", suggestion(name, &known))
}

/// ", did you mean 'x'?" for the closest known name (edit distance ≤ 3).
pub fn suggestion(name: &str, known: &[&str]) -> String {
    let best = known.iter().map(|k| (edit_distance(name, k), *k)).min();
    match best {
        Some((d, k)) if d <= 3 => format!(", did you mean '{k}'?"),
        _ => String::new(),
    }
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hand;
    use rand::{Rng, SeedableRng};

    fn random_postures(sk: &Skeleton, n: usize, seed: u64) -> Vec<Vec<Real>> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut out = vec![sk.default_q()];
        for _ in 0..n {
            let mut q: Vec<Real> = sk
                .coordinates()
                .iter()
                .map(|c| rng.random_range(c.range[0]..=c.range[1]))
                .collect();
            sk.apply_couplers(&mut q);
            out.push(q);
        }
        out
    }

    fn same(a: &MuscleGeometry, b: &MuscleGeometry) -> bool {
        a.length.to_bits() == b.length.to_bits()
            && a.moment_arms.len() == b.moment_arms.len()
            && a.moment_arms
                .iter()
                .zip(&b.moment_arms)
                .all(|(x, y)| x.to_bits() == y.to_bits())
            && a.state == b.state
    }

    /// All muscles at once are each muscle on its own, bit for bit (the
    /// lumbricals reuse their host's path, the obstacles share their world
    /// frames), with the origins on tendons sliding and held, with wrapping
    /// and without, allocating and into buffers kept across postures and
    /// models; also for a compiled model whose muscles changed after
    /// compiling (wraps removed from some: their frames are not shared).
    #[test]
    fn all_muscles_at_once_equal_one_at_a_time() {
        let wrap = hand::default_hand();
        let mut via = wrap.clone();
        via.set_enabled("wrapping", false)
            .unwrap_or_else(|e| panic!("{e}"));
        let mut changed = wrap.compile().unwrap_or_else(|e| panic!("{e}"));
        for mp in changed.muscles.iter_mut().step_by(3) {
            mp.path.obstacles.pop();
        }
        let compiled = [wrap, via].map(|m| m.compile().unwrap_or_else(|e| panic!("{e}")));
        let mut buffers = GeometryBuffers::default();
        for c in compiled.iter().chain([&changed]) {
            assert!(c.muscles.iter().any(|mp| mp.origin_on.is_some()));
            let sk = &c.skeleton;
            for q in random_postures(sk, 20, 5) {
                let poses = sk.poses(&q).unwrap_or_else(|e| panic!("{e}"));
                let one = |m| c.muscle_geometry(&poses, m);
                let held = |m| c.muscle_geometry_origin_held(&poses, m);
                let into = c
                    .muscles_geometry_into(&poses, &mut buffers)
                    .map(|g| g.to_vec());
                let held_into = c
                    .muscles_geometry_origin_held_into(&poses, &mut buffers)
                    .map(|g| g.to_vec());
                for (all, each) in [
                    (c.muscles_geometry(&poses), &one as &dyn Fn(usize) -> _),
                    (c.muscles_geometry_origin_held(&poses), &held),
                    (into, &one),
                    (held_into, &held),
                ] {
                    // the first failure in the model's order, or all
                    let expected: Result<Vec<_>, _> = (0..c.muscles.len()).map(each).collect();
                    match (all, expected) {
                        (Ok(all), Ok(expected)) => {
                            assert_eq!(all.len(), expected.len());
                            assert!(all.iter().zip(&expected).all(|(a, b)| same(a, b)));
                        }
                        (Err(a), Err(b)) => assert_eq!(a, b),
                        (a, b) => panic!("{:?} against {:?}", a.err(), b.err()),
                    }
                }
            }
        }
    }

    /// The one pass up the tree of `add_points_jacobian_transpose` (on
    /// the nodes of the loads only, or, for loads on many segments, on the
    /// whole tree) is Σ Jᵀw of the point Jacobians.
    #[test]
    fn points_jacobian_transpose_equals_point_jacobians() {
        let c = hand::default_hand()
            .compile()
            .unwrap_or_else(|e| panic!("{e}"));
        let sk = &c.skeleton;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let n_seg = sk.segments().len();
        for q in random_postures(sk, 10, 7) {
            let poses = sk.poses(&q).unwrap_or_else(|e| panic!("{e}"));
            for count in [1, 3, 8, 12, 40] {
                let loads: Vec<(SegmentIndex, Vec3, Vec3)> = (0..count)
                    .map(|_| {
                        let s = SegmentIndex(rng.random_range(0..n_seg));
                        let mut v = || Vec3::from_fn(|_, _| rng.random_range(-0.1..0.1));
                        let (p_b, w) = (v(), v());
                        (s, sk.point_position(&poses, s, &p_b), w)
                    })
                    .collect();
                let mut grad = vec![0.0; sk.n_coordinates()];
                sk.add_points_jacobian_transpose(&poses, loads.iter().copied(), &mut grad);
                let mut expected = vec![0.0; sk.n_coordinates()];
                for (s, p, w) in &loads {
                    let x = sk.segment_pose(&poses, *s);
                    let p_b = x
                        .inverse_transform_point(&nalgebra::Point3::from(*p))
                        .coords;
                    let j = sk.point_jacobian(&poses, *s, &p_b);
                    for (k, e) in expected.iter_mut().enumerate() {
                        *e += w.x * j[(0, k)] + w.y * j[(1, k)] + w.z * j[(2, k)];
                    }
                }
                for (g, e) in grad.iter().zip(&expected) {
                    assert!((g - e).abs() <= 1e-12 * (1.0 + e.abs()), "{g} against {e}");
                }
            }
        }
    }
}
