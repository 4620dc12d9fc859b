//! Run a protocol on a model: switch mechanisms, set gravity, find the
//! initial state (optionally the free coordinates' static equilibrium),
//! integrate, and return the trajectories.

use crate::ode::{AbsoluteTolerance, OdeOptions, Stats, integrate};
use crate::protocol::{GravitySetting, Protocol};
use crate::system::{Motion, MotionSystem};
use digitus_body::{CoordinateIndex, SegmentIndex};
use digitus_math::{Real, Vec3};
use digitus_model::{CompiledModel, MechanismKind, Model, STANDARD_GRAVITY};

/// The result of a simulation.
#[derive(Clone, Debug)]
pub struct Simulation {
    /// Output times [s].
    pub times: Vec<Real>,
    /// Coordinate names.
    pub names: Vec<String>,
    /// Coordinate values [rad or m], [time][coordinate].
    pub coordinates: Vec<Vec<Real>>,
    /// Passive generalised forces [N·m or N], [time][coordinate]: the
    /// joint mechanisms plus the muscles' tendon forces through their
    /// moment arms.
    pub passive_torques: Vec<Vec<Real>>,
    /// Names of the muscles of the `muscle_passive` mechanisms.
    pub muscle_names: Vec<String>,
    /// Their tendon forces [N], [time][muscle].
    pub muscle_forces: Vec<Vec<Real>>,
    /// Muscle state names (`<muscle>_fiber_length`, `<muscle>_activation`)
    /// and values [m or 1], [time][state], with dynamic muscle states.
    pub muscle_state_names: Vec<String>,
    /// Muscle state values, [time][state].
    pub muscle_states: Vec<Vec<Real>>,
    /// The gravity used, in the ground frame [m/s²].
    pub gravity: Vec3,
    /// Integrator statistics.
    pub stats: Stats,
}

fn coordinate(model: &CompiledModel, name: &str) -> Result<CoordinateIndex, String> {
    model.coordinate(name)
}

/// Gravity of magnitude g along the motion of the mass centre of the
/// segments that `c` moves, for a unit positive (sign +1) change of `c`.
fn assisting_gravity(
    model: &CompiledModel,
    q: &[Real],
    c: CoordinateIndex,
    sign: Real,
) -> Result<Vec3, String> {
    let sk = &model.skeleton;
    let poses = sk.poses(q).map_err(|e| e.to_string())?;
    let mut motion = Vec3::zeros();
    for s in 0..sk.segments().len() {
        let s = SegmentIndex(s);
        let m = sk.mass_properties(s).mass;
        if m > 0.0 {
            let j = sk.point_jacobian(&poses, s, &sk.mass_properties(s).com);
            motion += m * Vec3::new(j[(0, c.index())], j[(1, c.index())], j[(2, c.index())]);
        }
    }
    let n = motion.norm();
    if n == 0.0 {
        return Err(format!(
            "gravity assists '{}': the coordinate moves no mass",
            sk.coordinates()[c.index()].name
        ));
    }
    Ok(motion * (sign * STANDARD_GRAVITY / n))
}

/// Simulate `protocol` on `model`; `progress` receives the simulated time.
pub fn simulate(
    model: &Model,
    protocol: &Protocol,
    progress: Option<&mut dyn FnMut(Real)>,
) -> Result<Simulation, String> {
    let mut model = model.clone();
    for (name, on) in &protocol.mechanisms {
        model.set_enabled(name, *on).map_err(|e| e.to_string())?;
    }
    for (name, muscles, length_dependent) in &protocol.muscle_passive {
        let m = model
            .mechanisms
            .iter_mut()
            .find(|m| &m.name == name)
            .ok_or_else(|| format!("protocol: no mechanism '{name}'"))?;
        let MechanismKind::MusclePassive(mp) = &mut m.kind else {
            return Err(format!(
                "protocol: mechanism '{name}' is a {}, not muscle_passive: only muscle_passive takes muscles and length_dependent",
                m.kind.keyword()
            ));
        };
        if let Some(list) = muscles {
            mp.muscles = list.clone();
        }
        if let Some(ld) = length_dependent {
            mp.length_dependent = *ld;
        }
    }
    let mut compiled = model.compile().map_err(|e| e.to_string())?;
    let sk = compiled.skeleton.clone();
    // initial values: defaults, the protocol's, prescribed at t = 0
    let mut q0 = sk.default_q();
    for (name, v) in &protocol.initial {
        q0[coordinate(&compiled, name)?.index()] = *v;
    }
    // the hand orientation for `gravity.assists`: the posture before the
    // prescribed coordinates leave their defaults (seed 002's "hand
    // horizontal" is the neutral wrist, not the 60° extension it starts in)
    let mut q_orientation = q0.clone();
    sk.apply_couplers(&mut q_orientation);
    for p in &protocol.prescribed {
        q0[coordinate(&compiled, &p.coordinate)?.index()] = p.trajectory.at(0.0)[0];
    }
    sk.apply_couplers(&mut q0);
    compiled.gravity = match &protocol.gravity {
        GravitySetting::Model => compiled.gravity,
        GravitySetting::Off => Vec3::zeros(),
        GravitySetting::Vector(v) => Vec3::new(v[0], v[1], v[2]),
        GravitySetting::Assists {
            coordinate: c,
            sign,
        } => {
            let c = coordinate(&compiled, c)?;
            assisting_gravity(&compiled, &q_orientation, c, *sign)?
        }
    };
    // motions
    let mut motions = Vec::new();
    for k in 0..sk.n_coordinates() {
        let c = CoordinateIndex(k);
        if sk.is_coupled(c) {
            continue;
        }
        let name = &sk.coordinates()[k].name;
        let m = if protocol.free.iter().any(|f| f == name) {
            Motion::Free
        } else if let Some(p) = protocol.prescribed.iter().find(|p| &p.coordinate == name) {
            Motion::Prescribed(p.trajectory.clone())
        } else {
            Motion::Locked(q0[k])
        };
        motions.push((c, m));
    }
    for name in protocol
        .free
        .iter()
        .chain(protocol.prescribed.iter().map(|p| &p.coordinate))
    {
        let c = coordinate(&compiled, name)?;
        if sk.is_coupled(c) {
            return Err(format!(
                "coordinate '{name}' is driven by a coupler: it can be neither free nor prescribed"
            ));
        }
    }
    let system = MotionSystem::new(&compiled, motions, &protocol.muscle_states)?;
    let free: Vec<CoordinateIndex> = system.free().to_vec();
    let mut qf: Vec<Real> = free.iter().map(|c| q0[c.index()]).collect();
    if protocol.equilibrium {
        qf = static_equilibrium(&system, &qf)?;
    }
    let n = free.len();
    let mut y0 = qf.clone();
    y0.extend(std::iter::repeat_n(0.0, n));
    y0.extend(system.equilibrium_muscle_states(0.0, &qf)?);
    let steps = (protocol.duration / protocol.output_step).round() as usize;
    let times: Vec<Real> = (0..=steps)
        .map(|i| (i as Real * protocol.output_step).min(protocol.duration))
        .collect();
    let options = OdeOptions {
        relative_tolerance: protocol.tolerance,
        absolute_tolerance: AbsoluteTolerance::Uniform(protocol.tolerance * 1e-2),
        max_step: protocol.output_step.max(1e-3) * 10.0,
        // the passive forces come from inner solvers (wraps, muscle
        // equilibria): difference the Jacobian at least one tolerance unit
        // apart, above their noise; ten units made Newton fail at loose
        // tolerances on the tendons' curved toe regions (with fibre
        // states, ARMS tenodesis at rtol 1e-5: 19,962 steps against 664)
        min_jacobian_increment: 1.0,
        ..OdeOptions::default()
    };
    // nothing free: the prescribed motion is played back (outputs only)
    let sol = if y0.is_empty() {
        crate::ode::Solution {
            states: vec![Vec::new(); times.len()],
            times: times.clone(),
            stats: Stats::default(),
        }
    } else {
        integrate(&system, &y0, &times, &options, progress).map_err(|e| e.to_string())?
    };
    let mut coordinates = Vec::with_capacity(sol.times.len());
    let mut passive = Vec::with_capacity(sol.times.len());
    let mut muscle_forces = Vec::with_capacity(sol.times.len());
    for (t, y) in sol.times.iter().zip(&sol.states) {
        let out = system.outputs(*t, y)?;
        passive.push(out.passive_torques);
        muscle_forces.push(out.tendon_forces);
        coordinates.push(out.coordinates);
    }
    Ok(Simulation {
        times: sol.times.clone(),
        names: sk.coordinates().iter().map(|c| c.name.clone()).collect(),
        coordinates,
        passive_torques: passive,
        muscle_names: system.muscle_names(),
        muscle_forces,
        muscle_state_names: system.muscle_state_names(),
        muscle_states: sol.states.iter().map(|y| y[2 * n..].to_vec()).collect(),
        gravity: compiled.gravity,
        stats: sol.stats,
    })
}

/// How far the static-equilibrium search may leave a free coordinate's
/// nominal range [rad or m] (a finger at rest can sit slightly beyond it;
/// the dynamics do not clamp either).
const REST_MARGIN: Real = 0.5;

/// The free coordinates where the accelerations vanish at rest at t = 0
/// (passive torques balance gravity), by Levenberg-Marquardt from `start`
/// within the coordinates' ranges.
fn static_equilibrium(system: &MotionSystem, start: &[Real]) -> Result<Vec<Real>, String> {
    struct Rest<'a, 'b>(&'a MotionSystem<'b>);
    impl digitus_fit::Problem for Rest<'_, '_> {
        fn n_parameters(&self) -> usize {
            self.0.free().len()
        }
        fn n_residuals(&self) -> usize {
            self.0.free().len()
        }
        fn evaluate(
            &self,
            p: &[Real],
            r: &mut [Real],
            jacobian: Option<&mut faer::Mat<Real>>,
        ) -> Result<(), String> {
            // unbalanced generalised forces rather than accelerations,
            // which are badly scaled for light distal segments
            let a = self.0.rest_imbalance(0.0, p)?;
            r.copy_from_slice(&a);
            if let Some(j) = jacobian {
                let h = 1e-7;
                for k in 0..p.len() {
                    let mut pp = p.to_vec();
                    pp[k] += h;
                    let ap = self.0.rest_imbalance(0.0, &pp)?;
                    for i in 0..p.len() {
                        j[(i, k)] = (ap[i] - a[i]) / h;
                    }
                }
            }
            Ok(())
        }
    }
    let sk = &system.model.skeleton;
    let lower: Vec<Real> = system
        .free()
        .iter()
        .map(|c| sk.coordinates()[c.index()].range[0] - REST_MARGIN)
        .collect();
    let upper: Vec<Real> = system
        .free()
        .iter()
        .map(|c| sk.coordinates()[c.index()].range[1] + REST_MARGIN)
        .collect();
    let start: Vec<Real> = start
        .iter()
        .zip(lower.iter().zip(&upper))
        .map(|(s, (l, u))| s.clamp(*l, *u))
        .collect();
    let fit = digitus_fit::levenberg_marquardt(
        &Rest(system),
        &start,
        &lower,
        &upper,
        &digitus_fit::Options::default(),
    )
    .map_err(|e| format!("static equilibrium of the free coordinates: {e}"))?;
    Ok(fit.parameters)
}
