//! Seed 000's PD controller (§2.2, eq. 1) with the maximum-torque limit
//! (§2.3, eq. 2), driving flexion coordinates of a compiled model by
//! forward dynamics.
//!
//! Per controlled joint i:
//!
//! ```text
//! τᵢ = −Kᵖᵢ (θᵢ − θᵢᶠ) − Kᵈᵢ (θ̇ᵢ − θ̇ᵢᶠ)        (seed 000 eq. 1)
//! |τᵢ| ≤ Mᵢᵐᵃˣ                                  (seed 000 eq. 2)
//! ```
//!
//! with θᶠ the terminal (grip) posture and θ̇ᶠ = 0 there. Eq. 2 is printed
//! as the vector inequality τ ≤ Mᵐᵃˣ, elementwise, with one Mᵐᵃˣᵢ per joint
//! of a digit (DIP, PIP, MCP). Section 2.3 calls Mᵐᵃˣ a "maximum torque
//! ratio vector" representing the *relative* magnitudes of the three joint
//! torques, but it is applied to the torques directly, the paper gives no
//! normalisation within a digit, and Table 4 reports Mᵐᵃˣ in N m
//! (×10⁻³ N m). So it is implemented as written: an absolute bound [N m]
//! per joint, no scaling within a digit; the ratio is whatever the three
//! bounds' proportions are. The bound is applied symmetrically (|τᵢ| ≤
//! Mᵐᵃˣᵢ) so that the extension torques of an overshoot are bounded too
//! (the paper's movements are flexions, where the two readings agree).
//!
//! The controlled coordinates are the free ones; every other independent
//! coordinate is held at its value in the start posture (zero speed,
//! zero acceleration). Gravity (the model's `gravity` mechanism) and the
//! model's passive joint forces (springs, dampers, limits, passive
//! muscles) are optional. Forward dynamics: `Skeleton::
//! forward_dynamics_prescribed`. Integration ([`PdMethod`]): by default
//! each independent chain of controlled joints (a digit on its held
//! metacarpal) on a skeleton of its own, by digitus-sim's explicit
//! Dormand-Prince 5(4), its forward dynamics by digitus-body's
//! `SerialChain` when its joints are hinges on one path (a digit: a few
//! hundred flops per call, the tree's otherwise); with passive forces, or
//! on request, the whole skeleton by digitus-sim's ESDIRK3(2).

use crate::ControlError;
use crate::chain::chains;
use digitus_body::{
    ChainMatrix, CoordinateIndex, DynamicsWorkspace, MAX_LINKS, SerialChain, Skeleton,
};
use digitus_math::{Real, Vec3};
use digitus_model::CompiledModel;
use digitus_sim::{
    AbsoluteTolerance, ApproximateJacobian, OdeOptions, OdeSystem, Solution, integrate,
    integrate_explicit_recorded, integrate_explicit_replayed, integrate_rosenbrock_w,
};
use nalgebra::DMatrix;
use std::cell::RefCell;

/// One controlled joint: its coordinate, gains, torque bound and postures.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct JointControl {
    /// The model coordinate, e.g. `mcp2_flex`.
    pub coordinate: String,
    /// Proportional gain Kᵖ [N m/rad] (seed 000 eq. 1), ≥ 0.
    pub kp: Real,
    /// Derivative gain Kᵈ [N m s/rad] (seed 000 eq. 1), ≥ 0.
    pub kd: Real,
    /// Maximum torque Mᵐᵃˣ [N m] (seed 000 eq. 2), > 0; infinite: no limit.
    pub m_max: Real,
    /// Initial angle θ⁰ [rad] (the start posture, speed zero).
    pub initial: Real,
    /// Terminal angle θᶠ [rad] (the grip posture of eq. 1).
    pub terminal: Real,
}

impl JointControl {
    /// The controller's torque at (θ, θ̇) [N m]: eq. 1 clamped by eq. 2.
    pub fn torque(&self, theta: Real, theta_dot: Real) -> Real {
        self.pd_torque(theta, theta_dot)
            .clamp(-self.m_max, self.m_max)
    }

    /// Eq. 1 alone, −Kᵖ (θ − θᶠ) − Kᵈ θ̇ [N m].
    fn pd_torque(&self, theta: Real, theta_dot: Real) -> Real {
        -self.kp * (theta - self.terminal) - self.kd * theta_dot
    }

    fn check(&self) -> Result<(), ControlError> {
        let bad = |what: &str| {
            Err(ControlError::Input(format!(
                "joint '{}': {what}",
                self.coordinate
            )))
        };
        if !(self.kp.is_finite() && self.kp >= 0.0) {
            return bad(&format!("Kp must be finite and >= 0, not {}", self.kp));
        }
        if !(self.kd.is_finite() && self.kd >= 0.0) {
            return bad(&format!("Kd must be finite and >= 0, not {}", self.kd));
        }
        if self.m_max.is_nan() || self.m_max <= 0.0 {
            return bad(&format!("M_max must be > 0, not {}", self.m_max));
        }
        if !(self.initial.is_finite() && self.terminal.is_finite()) {
            return bad("the initial and terminal angles must be finite");
        }
        Ok(())
    }
}

/// What else acts besides the controller, and the integration accuracy.
#[derive(Clone, Debug, PartialEq)]
pub struct PdOptions {
    /// Apply the model's gravity (its `gravity` mechanism, if enabled).
    pub gravity: bool,
    /// Apply the model's enabled passive joint forces.
    pub passive: bool,
    /// Relative tolerance of the integrator.
    pub relative_tolerance: Real,
    /// Absolute tolerance of the integrator on the angles [rad] (and the
    /// speeds [rad/s] unless `velocity_tolerance` is given).
    pub absolute_tolerance: Real,
    /// Absolute tolerance of the integrator on the speeds [rad/s]; None:
    /// `absolute_tolerance`.
    pub velocity_tolerance: Option<Real>,
    /// How the movement is integrated (default: chains, explicit).
    pub method: PdMethod,
}

impl Default for PdOptions {
    fn default() -> Self {
        Self {
            gravity: false,
            passive: false,
            relative_tolerance: 1e-8,
            absolute_tolerance: 1e-10,
            velocity_tolerance: None,
            method: PdMethod::default(),
        }
    }
}

/// A simulated movement: per joint, the sampled angle, speed and torque.
#[derive(Clone, Debug, PartialEq)]
pub struct Grasp {
    /// Sample times [s].
    pub times: Vec<Real>,
    /// The controlled coordinates, in the order given.
    pub names: Vec<String>,
    /// Angles [joint][sample] [rad].
    pub angles: Vec<Vec<Real>>,
    /// Angular speeds [joint][sample] [rad/s].
    pub velocities: Vec<Vec<Real>>,
    /// Controller torques [joint][sample] [N m] (eqs. 1-2).
    pub torques: Vec<Vec<Real>>,
    /// Derivative evaluations the integrator used.
    pub evaluations: usize,
}

/// How [`simulate`] integrates the movement.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PdMethod {
    /// Each independent chain of controlled joints (a digit on its held
    /// metacarpal) on a skeleton of its own, by digitus-sim's explicit
    /// Dormand-Prince 5(4) (fifth order for the data's tight tolerances;
    /// the distal damping mode holds its steps near its stability limit,
    /// see [`PdMethod::StiffChains`]). Falls back to the whole skeleton when the
    /// passive forces are on (they are the whole model's: stiff, and may
    /// span chains) or the controlled joints do not split into chains.
    #[default]
    Chains,
    /// The chains of [`PdMethod::Chains`] by digitus-sim's Rosenbrock-W
    /// method ROS34PW2 (order 3) with the controller's Jacobian
    /// (−M⁻¹Kᵖ, −M⁻¹Kᵈ, M the chain's mass matrix at the step's start):
    /// stable in the distal joint's damping mode (Kᵈ on its small inertia,
    /// eigenvalues near −1000 s⁻¹ on the synthetic cohort), where
    /// Dormand-Prince's steps stay at its stability limit whatever the
    /// tolerance. For loose tolerances (the least-squares fit's); at tight
    /// ones its third order takes more steps than Dormand-Prince's fifth.
    StiffChains,
    /// The whole skeleton in one system, digitus-sim's ESDIRK3(2) (the
    /// first implementation; the reference of the tests and benches).
    WholeSkeleton,
}

struct Plant<'a> {
    model: &'a CompiledModel,
    skeleton: &'a Skeleton,
    joints: Vec<JointControl>,
    controlled: Vec<CoordinateIndex>,
    held: Vec<(CoordinateIndex, Real)>,
    q0: Vec<Real>,
    gravity: Vec3,
    passive: bool,
    /// The controlled joints as a serial chain (a digit on its held
    /// metacarpal): its own forward dynamics instead of the tree's.
    serial: Option<SerialChain>,
    /// Keep the serial chain's mass matrix of the last right-hand side
    /// (for the Rosenbrock-W method's approximate Jacobian).
    keep_mass: bool,
    /// The right-hand side's buffers (reused: no allocation per call).
    work: RefCell<PlantWork>,
}

/// Buffers of [`Plant`]'s right-hand side.
#[derive(Default)]
struct PlantWork {
    q: Vec<Real>,
    u: Vec<Real>,
    tau: Vec<Real>,
    dynamics: DynamicsWorkspace,
    /// The serial chain's mass matrix at the angles `mass_at` of the last
    /// right-hand side.
    mass_at: Vec<Real>,
    mass: ChainMatrix,
}

impl OdeSystem for Plant<'_> {
    fn dimension(&self) -> usize {
        2 * self.joints.len()
    }

    fn derivative(&self, _t: Real, y: &[Real], dydt: &mut [Real]) -> Result<(), String> {
        let n = self.joints.len();
        if let Some(serial) = &self.serial {
            let mut tau = [0.0; MAX_LINKS];
            for (k, j) in self.joints.iter().enumerate() {
                tau[k] = j.torque(y[k], y[n + k]);
            }
            dydt[..n].copy_from_slice(&y[n..]);
            let (q, u) = y.split_at(n);
            let (tau, gravity, qddot) = (&tau[..n], &self.gravity, &mut dydt[n..]);
            if !self.keep_mass {
                return serial
                    .forward_dynamics(q, u, tau, gravity, qddot)
                    .map_err(|e| e.to_string());
            }
            // M kept for the approximate Jacobian at this posture (the
            // Rosenbrock-W step asks for it at the point just evaluated)
            let mut work = self.work.borrow_mut();
            let work = &mut *work;
            work.mass_at.clear();
            let evaluated =
                serial.forward_dynamics_and_mass(q, u, tau, gravity, qddot, &mut work.mass);
            if evaluated.is_ok() {
                work.mass_at.extend_from_slice(q);
            }
            return evaluated.map_err(|e| e.to_string());
        }
        let mut work = self.work.borrow_mut();
        let PlantWork {
            q,
            u,
            tau,
            dynamics,
            ..
        } = &mut *work;
        q.clear();
        q.extend_from_slice(&self.q0);
        u.clear();
        u.resize(q.len(), 0.0);
        for (k, c) in self.controlled.iter().enumerate() {
            q[c.index()] = y[k];
            u[c.index()] = y[n + k];
        }
        tau.clear();
        if self.passive {
            tau.extend(self.model.passive_forces(q, u).map_err(|e| e.to_string())?);
        } else {
            tau.resize(q.len(), 0.0);
        }
        for (k, (c, j)) in self.controlled.iter().zip(&self.joints).enumerate() {
            tau[c.index()] += j.torque(y[k], y[n + k]);
        }
        let qddot = self
            .skeleton
            .forward_dynamics_into(q, u, tau, &self.gravity, &self.held, dynamics)
            .map_err(|e| e.to_string())?;
        dydt[..n].copy_from_slice(&y[n..]);
        for (d, c) in dydt[n..].iter_mut().zip(&self.controlled) {
            *d = qddot[c.index()];
        }
        Ok(())
    }
}

/// J̃ = [[0, I], [−M⁻¹Kᵖ, −M⁻¹Kᵈ]]: the controller's part of the
/// Jacobian, M the controlled joints' mass matrix at q, a clamped joint's
/// gains zero (its torque does not depend on the state; with them the
/// clamped start of a movement took 2.3-2.7 times the evaluations). Gravity and the
/// velocity terms are left out: any J̃ keeps a W-method's order.
impl ApproximateJacobian for Plant<'_> {
    fn approximate_jacobian(
        &self,
        _t: Real,
        y: &[Real],
        jacobian: &mut DMatrix<Real>,
    ) -> Result<(), String> {
        let n = self.joints.len();
        let mass = self.mass_matrix(&y[..n])?;
        let Some(cholesky) = mass.cholesky() else {
            return Err("the mass matrix of the controlled joints is not positive definite".into());
        };
        let inverse = cholesky.inverse();
        for (k, j) in self.joints.iter().enumerate() {
            jacobian[(k, n + k)] = 1.0;
            if j.pd_torque(y[k], y[n + k]).abs() >= j.m_max {
                continue;
            }
            for i in 0..n {
                jacobian[(n + i, k)] = -inverse[(i, k)] * j.kp;
                jacobian[(n + i, n + k)] = -inverse[(i, k)] * j.kd;
            }
        }
        Ok(())
    }
}

impl Plant<'_> {
    /// The mass matrix of the controlled joints at their angles `q` (the
    /// others held) [kg m²].
    fn mass_matrix(&self, q: &[Real]) -> Result<DMatrix<Real>, String> {
        let n = self.joints.len();
        if let Some(serial) = &self.serial {
            let work = self.work.borrow();
            let m = if work.mass_at == q {
                work.mass
            } else {
                serial.mass_matrix(q).map_err(|e| e.to_string())?
            };
            return Ok(DMatrix::from_fn(n, n, |i, k| m[i][k]));
        }
        let mut full = self.q0.clone();
        for (c, v) in self.controlled.iter().zip(q) {
            full[c.index()] = *v;
        }
        let poses = self.skeleton.poses(&full).map_err(|e| e.to_string())?;
        let m = self.skeleton.mass_matrix(&poses);
        let c = &self.controlled;
        Ok(DMatrix::from_fn(n, n, |i, k| {
            m[(c[i].index(), c[k].index())]
        }))
    }

    /// Integrate from the controls' initial angles at rest; with `replay`,
    /// on those steps (the chains' methods; the whole skeleton's ESDIRK
    /// ignores it); the steps taken come back (empty for the ESDIRK).
    fn run(
        &self,
        times: &[Real],
        options: &PdOptions,
        replay: Option<&[Real]>,
    ) -> Result<(Solution, Vec<Real>), ControlError> {
        let n = self.joints.len();
        let mut y0 = vec![0.0; 2 * n];
        for (y, j) in y0.iter_mut().zip(&self.joints) {
            *y = j.initial;
        }
        let (angle, speed) = (
            options.absolute_tolerance,
            options
                .velocity_tolerance
                .unwrap_or(options.absolute_tolerance),
        );
        let ode = OdeOptions::with_tolerances(
            options.relative_tolerance,
            AbsoluteTolerance::PerComponent(
                (0..2 * n)
                    .map(|i| if i < n { angle } else { speed })
                    .collect(),
            ),
        );
        match (options.method, replay) {
            (PdMethod::Chains, None) => integrate_explicit_recorded(self, &y0, times, &ode),
            (PdMethod::StiffChains, steps) => integrate_rosenbrock_w(self, &y0, times, &ode, steps),
            (PdMethod::Chains, Some(steps)) => {
                integrate_explicit_replayed(self, &y0, times, &ode, steps)
                    .map(|s| (s, steps.to_vec()))
            }
            (PdMethod::WholeSkeleton, _) => {
                integrate(self, &y0, times, &ode, None).map(|s| (s, Vec::new()))
            }
        }
        .map_err(|e| ControlError::Simulation(e.to_string()))
    }
}

/// Simulate the PD-controlled movement of `joints` from their initial
/// angles at rest, sampled at `times` (strictly increasing; the first is
/// the start). Other independent coordinates are held at `base` (None: the
/// model's defaults).
///
/// # Errors
/// [`ControlError::Input`] naming the joint for unknown, coupled or
/// repeated coordinates and bad gains; [`ControlError::Simulation`] if the
/// integration fails.
pub fn simulate(
    model: &CompiledModel,
    joints: &[JointControl],
    times: &[Real],
    base: Option<&[Real]>,
    options: &PdOptions,
) -> Result<Grasp, ControlError> {
    simulate_on(model, joints, times, base, options, None).map(|(g, _)| g)
}

/// The accepted step sizes [s] of each independent chain's integration.
pub(crate) type Schedule = Vec<Vec<Real>>;

/// [`simulate`], also returning its step sizes; with `replay` (the
/// schedule of an earlier run with the same joints and times), on those
/// steps without error control: the simulated angles are then a smooth
/// function of the gains, for finite differences (digitus-sim's
/// `integrate_explicit_replayed`, `integrate_rosenbrock_w`).
pub(crate) fn simulate_on(
    model: &CompiledModel,
    joints: &[JointControl],
    times: &[Real],
    base: Option<&[Real]>,
    options: &PdOptions,
    replay: Option<&Schedule>,
) -> Result<(Grasp, Schedule), ControlError> {
    let sk = &model.skeleton;
    if joints.is_empty() {
        return Err(ControlError::Input("no joint to control".into()));
    }
    let mut controlled = Vec::with_capacity(joints.len());
    for j in joints {
        j.check()?;
        let c = model
            .coordinate(&j.coordinate)
            .map_err(|e| ControlError::Input(format!("joint '{}': {e}", j.coordinate)))?;
        if sk.is_coupled(c) {
            return Err(ControlError::Input(format!(
                "joint '{}' follows a coupler: control its independent coordinate",
                j.coordinate
            )));
        }
        if controlled.contains(&c) {
            return Err(ControlError::Input(format!(
                "joint '{}' is given twice",
                j.coordinate
            )));
        }
        controlled.push(c);
    }
    let mut q0 = match base {
        Some(b) if b.len() == sk.n_coordinates() && b.iter().all(|v| v.is_finite()) => b.to_vec(),
        Some(b) => {
            return Err(ControlError::Input(format!(
                "the held posture has {} values (finite), the model {} coordinates",
                b.len(),
                sk.n_coordinates()
            )));
        }
        None => sk.default_q(),
    };
    for (c, j) in controlled.iter().zip(joints) {
        q0[c.index()] = j.initial;
    }
    let gravity = if options.gravity {
        model.gravity
    } else {
        Vec3::zeros()
    };
    let n = joints.len();
    let mut grasp = Grasp {
        times: times.to_vec(),
        names: joints.iter().map(|j| j.coordinate.clone()).collect(),
        angles: vec![Vec::with_capacity(times.len()); n],
        velocities: vec![Vec::with_capacity(times.len()); n],
        torques: vec![Vec::with_capacity(times.len()); n],
        evaluations: 0,
    };
    let split = match options.method {
        PdMethod::Chains | PdMethod::StiffChains if !options.passive => chains(sk, &controlled),
        _ => None,
    };
    let whole_options;
    let (plants, options) = match &split {
        Some(chains) => {
            let mut plants = Vec::with_capacity(chains.len());
            for chain in chains {
                let local = chain.local(&q0);
                let plant = Plant {
                    model,
                    skeleton: &chain.skeleton,
                    joints: chain.joints.iter().map(|&k| joints[k].clone()).collect(),
                    controlled: chain.controlled.clone(),
                    held: chain.held.iter().map(|c| (*c, 0.0)).collect(),
                    serial: chain.skeleton.serial_chain(&local, &chain.controlled),
                    keep_mass: options.method == PdMethod::StiffChains,
                    q0: local,
                    gravity: chain
                        .gravity(sk, &q0, &gravity)
                        .map_err(ControlError::Simulation)?,
                    passive: false,
                    work: RefCell::default(),
                };
                plants.push((plant, chain.joints.clone()));
            }
            (plants, options)
        }
        None => {
            let held = (0..sk.n_coordinates())
                .map(CoordinateIndex)
                .filter(|c| !sk.is_coupled(*c) && !controlled.contains(c))
                .map(|c| (c, 0.0))
                .collect();
            let plant = Plant {
                model,
                skeleton: sk,
                joints: joints.to_vec(),
                controlled,
                held,
                q0,
                gravity,
                passive: options.passive,
                serial: None,
                keep_mass: false,
                work: RefCell::default(),
            };
            whole_options = PdOptions {
                method: PdMethod::WholeSkeleton,
                ..options.clone()
            };
            (vec![(plant, (0..n).collect())], &whole_options)
        }
    };
    if replay.is_some_and(|r| r.len() != plants.len()) {
        return Err(ControlError::Simulation(
            "the replayed schedule is of another split into chains".into(),
        ));
    }
    let mut schedule = Vec::with_capacity(plants.len());
    for (k, (plant, members)) in plants.iter().enumerate() {
        let (solution, steps) = plant.run(times, options, replay.map(|r| &r[k][..]))?;
        schedule.push(steps);
        grasp.evaluations += solution.stats.derivative_evaluations;
        let m = members.len();
        for y in &solution.states {
            for (k, (&i, j)) in members.iter().zip(&plant.joints).enumerate() {
                grasp.angles[i].push(y[k]);
                grasp.velocities[i].push(y[m + k]);
                grasp.torques[i].push(j.torque(y[k], y[m + k]));
            }
        }
    }
    Ok((grasp, schedule))
}

#[cfg(test)]
mod tests {
    use super::*;
    use digitus_body::{AxisSpec, CoordinateSpec, JointSpec, MassSpec, SegmentSpec, SkeletonSpec};
    use digitus_math::Iso3;
    use digitus_model::Model;

    /// A cuboid link (length L along −Y, depth D along X, width W along Z,
    /// density ρ) on a revolute joint about Z through its proximal end,
    /// without gravity: I = m(L² + D²)/12 + m(L/2)², m = ρ L W D.
    const L: Real = 0.05;
    const W: Real = 0.02;
    const D: Real = 0.015;
    const RHO: Real = 1100.0;

    fn inertia() -> Real {
        let m = RHO * L * W * D;
        m * (L * L + D * D) / 12.0 + m * 0.25 * L * L
    }

    fn pendulum() -> CompiledModel {
        let spec = SkeletonSpec {
            segments: vec![
                SegmentSpec::new("base", MassSpec::None),
                SegmentSpec::new(
                    "link",
                    MassSpec::Cuboid {
                        length: L,
                        width: W,
                        depth: D,
                        density: RHO,
                    },
                ),
            ],
            joints: vec![JointSpec {
                name: "hinge".into(),
                parent: "base".into(),
                child: "link".into(),
                frame_in_parent: Iso3::identity(),
                frame_in_child: Iso3::identity(),
                axes: vec![AxisSpec::rotation(Vec3::z(), "theta")],
            }],
            coordinates: vec![CoordinateSpec::rotational("theta", [-3.0, 3.0])],
            couplers: vec![],
            landmarks: vec![],
        };
        let model = Model {
            name: "pendulum".into(),
            subject: None,
            skeleton: spec,
            mechanisms: vec![],
            obstacles: vec![],
            muscles: vec![],
        };
        model.compile().unwrap_or_else(|e| panic!("{e}"))
    }

    fn tight() -> PdOptions {
        PdOptions {
            relative_tolerance: 1e-11,
            absolute_tolerance: 1e-13,
            ..PdOptions::default()
        }
    }

    #[test]
    fn a_pd_pendulum_follows_the_second_order_step_response() {
        let c = pendulum();
        let i = inertia();
        // ωn = 15 rad/s, ζ = 0.4: under-damped
        let (wn, zeta) = (15.0, 0.4);
        let joint = JointControl {
            coordinate: "theta".into(),
            kp: i * wn * wn,
            kd: 2.0 * zeta * wn * i,
            m_max: Real::INFINITY,
            initial: 0.2,
            terminal: 1.2,
        };
        let times: Vec<Real> = (0..=100).map(|k| k as Real * 0.01).collect();
        let g = simulate(&c, std::slice::from_ref(&joint), &times, None, &tight())
            .unwrap_or_else(|e| panic!("{e}"));
        let sigma = zeta * wn;
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        for (k, &t) in times.iter().enumerate() {
            let e0 = joint.initial - joint.terminal;
            let e = e0 * (-sigma * t).exp() * ((wd * t).cos() + sigma / wd * (wd * t).sin());
            let theta = joint.terminal + e;
            let theta_dot = -e0 * (-sigma * t).exp() * (wn * wn / wd) * (wd * t).sin();
            assert!(
                (g.angles[0][k] - theta).abs() < 1e-6,
                "t {t}: {} vs {theta}",
                g.angles[0][k]
            );
            assert!((g.velocities[0][k] - theta_dot).abs() < 1e-5, "t {t}");
        }
    }

    #[test]
    fn a_saturated_controller_gives_constant_acceleration() {
        let c = pendulum();
        let i = inertia();
        // the PD torque starts at Kp·1 rad = 50 M: the limit binds until
        // Kp(θf − θ) − Kd θ̇ falls to M
        let m = 1e-4;
        let joint = JointControl {
            coordinate: "theta".into(),
            kp: 50.0 * m,
            kd: 0.1 * m,
            m_max: m,
            initial: 0.0,
            terminal: 1.0,
        };
        // θ = M t²/(2I), θ̇ = M t / I in the saturated phase
        let pd_torque = |t: Real| {
            let (th, w) = (m * t * t / (2.0 * i), m * t / i);
            joint.kp * (joint.terminal - th) - joint.kd * w
        };
        // the switch time by bisection of the closed form
        let (mut lo, mut hi) = (0.0, 10.0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if pd_torque(mid) > m {
                lo = mid
            } else {
                hi = mid
            }
        }
        let t_switch = lo;
        let times: Vec<Real> = (0..=20).map(|k| k as Real * 0.045 * t_switch).collect();
        let g = simulate(&c, std::slice::from_ref(&joint), &times, None, &tight())
            .unwrap_or_else(|e| panic!("{e}"));
        for (k, &t) in times.iter().enumerate() {
            let theta = m * t * t / (2.0 * i);
            assert!((g.angles[0][k] - theta).abs() < 1e-8, "t {t}");
            assert!((g.torques[0][k] - m).abs() < 1e-15, "t {t}");
        }
    }

    #[test]
    fn bad_controls_are_errors_naming_the_joint() {
        let c = pendulum();
        let mut j = JointControl {
            coordinate: "theta".into(),
            kp: 1.0,
            kd: 0.1,
            m_max: 1.0,
            initial: 0.0,
            terminal: 1.0,
        };
        let times = [0.0, 0.1];
        j.kp = -1.0;
        let e = simulate(&c, std::slice::from_ref(&j), &times, None, &tight());
        assert!(
            matches!(&e, Err(ControlError::Input(m)) if m.contains("theta")),
            "{e:?}"
        );
        j.kp = 1.0;
        j.coordinate = "phi".into();
        assert!(simulate(&c, std::slice::from_ref(&j), &times, None, &tight()).is_err());
        assert!(simulate(&c, &[], &times, None, &tight()).is_err());
    }
}
