//! The equations of motion of a compiled model with some coordinates free,
//! some prescribed as functions of time and the rest locked, as a
//! first-order system for the integrator.
//!
//! State y = (q_f, q̇_f) of the free coordinates. At (t, y): prescribed
//! coordinates take (q, q̇, q̈) from their trajectories, locked ones their
//! values with zero speed; the passive mechanisms give τ(q, q̇); and
//! `M_ff q̈_f = τ_f − b_f − M_fp q̈_p` gives the free accelerations
//! (`Skeleton::forward_dynamics_prescribed`). Muscle passive forces are
//! evaluated at each muscle's static equilibrium (tendon and fibre in
//! balance at every instant; no fibre-length state yet).

use crate::ode::OdeSystem;
use crate::trajectory::Trajectory;
use digitus_body::CoordinateIndex;
use digitus_math::Real;
use digitus_model::CompiledModel;

/// What happens to each coordinate.
#[derive(Clone, Debug)]
pub enum Motion {
    /// Moves under the forces.
    Free,
    /// Held at a value [rad or m].
    Locked(Real),
    /// Follows a trajectory.
    Prescribed(Trajectory),
}

/// A model with the motion of each independent coordinate.
pub struct MotionSystem<'a> {
    /// The model.
    pub model: &'a CompiledModel,
    motions: Vec<(CoordinateIndex, Motion)>,
    free: Vec<CoordinateIndex>,
}

impl<'a> MotionSystem<'a> {
    /// `motions` gives every independent coordinate its motion (coupled
    /// coordinates follow their couplers); errors name what is wrong.
    pub fn new(
        model: &'a CompiledModel,
        motions: Vec<(CoordinateIndex, Motion)>,
    ) -> Result<Self, String> {
        let sk = &model.skeleton;
        for k in 0..sk.n_coordinates() {
            let c = CoordinateIndex(k);
            let given = motions.iter().filter(|(m, _)| *m == c).count();
            let name = &sk.coordinates()[k].name;
            match (sk.is_coupled(c), given) {
                (true, 0) | (false, 1) => {}
                (true, _) => {
                    return Err(format!(
                        "coordinate '{name}' is driven by a coupler: it cannot be given a motion"
                    ));
                }
                (false, 0) => {
                    return Err(format!(
                        "coordinate '{name}' has no motion (free, locked or prescribed)"
                    ));
                }
                (false, _) => {
                    return Err(format!("coordinate '{name}' is given more than one motion"));
                }
            }
        }
        let free = motions
            .iter()
            .filter(|(_, m)| matches!(m, Motion::Free))
            .map(|(c, _)| *c)
            .collect();
        Ok(Self {
            model,
            motions,
            free,
        })
    }

    /// The free coordinates, in state order.
    pub fn free(&self) -> &[CoordinateIndex] {
        &self.free
    }

    /// Full (q, q̇) and the prescribed accelerations at time t for free
    /// values `qf`, `uf`.
    pub fn full_state(
        &self,
        t: Real,
        qf: &[Real],
        uf: &[Real],
    ) -> (Vec<Real>, Vec<Real>, Vec<(CoordinateIndex, Real)>) {
        let sk = &self.model.skeleton;
        let n = sk.n_coordinates();
        let (mut q, mut u) = (sk.default_q(), vec![0.0; n]);
        let mut prescribed = Vec::new();
        let mut f = 0;
        for (c, m) in &self.motions {
            let k = c.index();
            match m {
                Motion::Free => {
                    q[k] = qf[f];
                    u[k] = uf[f];
                    f += 1;
                }
                Motion::Locked(v) => {
                    q[k] = *v;
                    prescribed.push((*c, 0.0));
                }
                Motion::Prescribed(tr) => {
                    let [x, v, a] = tr.at(t);
                    q[k] = x;
                    u[k] = v;
                    prescribed.push((*c, a));
                }
            }
        }
        sk.apply_couplers(&mut q);
        sk.apply_couplers_velocity(&q, &mut u);
        (q, u, prescribed)
    }

    /// The generalised forces left unbalanced on the free coordinates at
    /// rest at time t, τ_passive − τ_needed with τ_needed from inverse
    /// dynamics for zero free accelerations [N·m or N]; zero at a static
    /// equilibrium. Better scaled than the accelerations for light distal
    /// segments.
    pub fn rest_imbalance(&self, t: Real, qf: &[Real]) -> Result<Vec<Real>, String> {
        let zero = vec![0.0; qf.len()];
        let (q, u, prescribed) = self.full_state(t, qf, &zero);
        let tau = self
            .model
            .passive_forces(&q, &u)
            .map_err(|e| e.to_string())?;
        let mut qddot = vec![0.0; q.len()];
        for (c, a) in &prescribed {
            qddot[c.index()] = *a;
        }
        let sk = &self.model.skeleton;
        let needed = sk
            .inverse_dynamics(&q, &u, &qddot, &self.model.gravity, &[])
            .map_err(|e| e.to_string())?;
        Ok(self
            .free
            .iter()
            .map(|c| tau[c.index()] - needed[c.index()])
            .collect())
    }

    /// Free accelerations at (t, q_f, q̇_f).
    pub fn accelerations(&self, t: Real, qf: &[Real], uf: &[Real]) -> Result<Vec<Real>, String> {
        let (q, u, prescribed) = self.full_state(t, qf, uf);
        let tau = self
            .model
            .passive_forces(&q, &u)
            .map_err(|e| e.to_string())?;
        let fd = self
            .model
            .skeleton
            .forward_dynamics_prescribed(&q, &u, &tau, &self.model.gravity, &prescribed)
            .map_err(|e| e.to_string())?;
        Ok(self.free.iter().map(|c| fd.qddot[c.index()]).collect())
    }
}

impl OdeSystem for MotionSystem<'_> {
    fn dimension(&self) -> usize {
        2 * self.free.len()
    }

    fn derivative(&self, t: Real, y: &[Real], dydt: &mut [Real]) -> Result<(), String> {
        let n = self.free.len();
        let (qf, uf) = y.split_at(n);
        let a = self.accelerations(t, qf, uf)?;
        dydt[..n].copy_from_slice(uf);
        dydt[n..].copy_from_slice(&a);
        Ok(())
    }
}
