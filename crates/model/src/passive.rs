//! Passive generalised forces of the mechanisms: linear joint springs and
//! dampers, coordinate-limit springs and function-based bushings, compiled
//! against a skeleton.
//!
//! The bushing and limit forms follow OpenSim 4 (`FunctionBasedBushingForce`
//! with the damping fix of opensim-core PR #2514, `CoordinateLimitForce`),
//! so that imported models keep their passive joint torques.

use crate::error::ModelError;
use crate::mechanism::{
    Bushing, CoordinateLimit, JointExponential, JointSpringDamper, MusclePassive,
};
use crate::model::CompiledModel;
use digitus_body::{CoordinateIndex, Poses, SegmentIndex, Skeleton};
use digitus_math::function::Function;
use digitus_math::{Iso3, Mat3, Real, Vec3, xyz_angles};
use digitus_muscle::HillMuscle;

/// A linear spring-damper on one coordinate.
#[derive(Clone, Debug)]
pub(crate) struct CompiledSpring {
    coordinate: CoordinateIndex,
    stiffness: Real,
    damping: Real,
    rest: Real,
}

/// A coordinate-limit force on one coordinate.
#[derive(Clone, Debug)]
pub(crate) struct CompiledLimit {
    coordinate: CoordinateIndex,
    limit: CoordinateLimit,
}

/// A bushing between two segment frames.
#[derive(Clone, Debug)]
pub(crate) struct CompiledBushing {
    segments: [SegmentIndex; 2],
    frames: [Iso3; 2],
    moment: [Option<Function>; 3],
    force: [Option<Function>; 3],
    rotational_damping: Vec3,
    translational_damping: Vec3,
}

/// All passive elements of a compiled model.
#[derive(Clone, Debug, Default)]
pub(crate) struct PassiveForces {
    pub(crate) springs: Vec<CompiledSpring>,
    pub(crate) limits: Vec<CompiledLimit>,
    pub(crate) bushings: Vec<CompiledBushing>,
    pub(crate) exponentials: Vec<(CoordinateIndex, JointExponential)>,
}

fn coordinate(sk: &Skeleton, name: &str) -> Result<CoordinateIndex, String> {
    sk.coordinate(name)
        .ok_or_else(|| format!("unknown coordinate '{name}'"))
}

impl PassiveForces {
    pub(crate) fn add_spring(
        &mut self,
        sk: &Skeleton,
        s: &JointSpringDamper,
    ) -> Result<(), String> {
        self.springs.push(CompiledSpring {
            coordinate: coordinate(sk, &s.coordinate)?,
            stiffness: s.stiffness,
            damping: s.damping,
            rest: s.rest,
        });
        Ok(())
    }

    pub(crate) fn add_limit(&mut self, sk: &Skeleton, l: &CoordinateLimit) -> Result<(), String> {
        self.limits.push(CompiledLimit {
            coordinate: coordinate(sk, &l.coordinate)?,
            limit: l.clone(),
        });
        Ok(())
    }

    pub(crate) fn add_bushing(&mut self, sk: &Skeleton, b: &Bushing) -> Result<(), String> {
        let segment = |name: &str| {
            sk.segment(name)
                .ok_or_else(|| format!("bushing '{}': unknown segment '{name}'", b.name))
        };
        self.bushings.push(CompiledBushing {
            segments: [segment(&b.frame1.segment)?, segment(&b.frame2.segment)?],
            frames: [b.frame1.frame, b.frame2.frame],
            moment: b.moment.clone(),
            force: b.force.clone(),
            rotational_damping: b.rotational_damping,
            translational_damping: b.translational_damping,
        });
        Ok(())
    }

    pub(crate) fn add_exponential(
        &mut self,
        sk: &Skeleton,
        j: &JointExponential,
    ) -> Result<(), String> {
        self.exponentials
            .push((coordinate(sk, &j.coordinate)?, j.clone()));
        Ok(())
    }

    pub(crate) fn is_empty(&self) -> bool {
        self.springs.is_empty()
            && self.limits.is_empty()
            && self.bushings.is_empty()
            && self.exponentials.is_empty()
    }

    /// Add the generalised forces at (q, q̇) to `tau` [N·m or N]. `poses`
    /// are the skeleton's poses at q (needed by bushings only).
    pub(crate) fn add_to(
        &self,
        sk: &Skeleton,
        poses: &Poses,
        q: &[Real],
        qdot: &[Real],
        tau: &mut [Real],
    ) {
        for s in &self.springs {
            let c = s.coordinate.index();
            tau[c] -= s.stiffness * (q[c] - s.rest) + s.damping * qdot[c];
        }
        for l in &self.limits {
            let c = l.coordinate.index();
            tau[c] += l.limit.force(q[c], qdot[c]);
        }
        for b in &self.bushings {
            b.add_to(sk, poses, qdot, tau);
        }
        for (c, j) in &self.exponentials {
            let c = c.index();
            tau[c] += j.torque(q[c], qdot[c]);
        }
    }
}

/// Simbody's `Function::Step` shape S(t) = 10t³ − 15t⁴ + 6t⁵ on t ∈ [0, 1],
/// 0 below and 1 above.
fn smooth_step(t: Real) -> Real {
    let t = t.clamp(0.0, 1.0);
    t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
}

impl CoordinateLimit {
    /// The generalised force at (q, q̇):
    /// τ = −K_u s_u (q − q_u) + K_l s_l (q_l − q) − β (s_u + s_l) q̇,
    /// where s_u = S((q − q_u)/w) and s_l = S((q_l − q)/w) (OpenSim's
    /// CoordinateLimitForce; its damping weight k/K is s, written here so
    /// that a zero stiffness cannot give 0/0).
    pub fn force(&self, q: Real, qdot: Real) -> Real {
        let [lower, upper] = self.range;
        let [k_lower, k_upper] = self.stiffness;
        let w = self.transition;
        let ramp = |beyond: Real| {
            if w > 0.0 {
                smooth_step(beyond / w)
            } else if beyond > 0.0 {
                1.0
            } else {
                0.0
            }
        };
        let (s_up, s_low) = (ramp(q - upper), ramp(lower - q));
        -k_upper * s_up * (q - upper) + k_lower * s_low * (lower - q)
            - self.damping * (s_up + s_low) * qdot
    }
}

/// N such that θ̇ = N ω for body-fixed X-Y-Z angles θ, with ω the angular
/// velocity of frame 2 relative to frame 1 expressed in frame 2 (Simbody's
/// `calcNForBodyXYZInBodyFrame`). Singular at θy = ±90°.
fn body_xyz_rate_matrix(theta: &Vec3) -> Mat3 {
    let (s1, c1) = theta[1].sin_cos();
    let (s2, c2) = theta[2].sin_cos();
    Mat3::new(
        c2 / c1,
        -s2 / c1,
        0.0,
        s2,
        c2,
        0.0,
        -s1 * c2 / c1,
        s1 * s2 / c1,
        1.0,
    )
}

impl CompiledBushing {
    /// Q += −J_θᵀ (m(θ) + D_r θ̇) − J_δᵀ (f(δ) + D_t δ̇).
    fn add_to(&self, sk: &Skeleton, poses: &Poses, qdot: &[Real], tau: &mut [Real]) {
        let [s1, s2] = self.segments;
        let g1 = sk.segment_pose(poses, s1) * self.frames[0];
        let g2 = sk.segment_pose(poses, s2) * self.frames[1];
        let rel = g1.inverse() * g2;
        let theta = Vec3::from(xyz_angles(&rel.rotation.to_rotation_matrix()));
        let delta = rel.translation.vector;
        // Jacobians: angular velocities and frame-origin velocities in ground
        let j1 = sk.spatial_jacobian(poses, s1);
        let j2 = sk.spatial_jacobian(poses, s2);
        let (o1, o2) = (g1.translation.vector, g2.translation.vector);
        let r1 = g1.rotation.to_rotation_matrix().into_inner();
        let r2 = g2.rotation.to_rotation_matrix().into_inner();
        let n = body_xyz_rate_matrix(&theta);
        let rot_map = n * r2.transpose(); // θ̇ = N R₂ᵀ (ω₂ − ω₁)
        let d = o2 - o1;
        let n_q = tau.len();
        let mut j_theta = vec![Vec3::zeros(); n_q];
        let mut j_delta = vec![Vec3::zeros(); n_q];
        for c in 0..n_q {
            let w1 = Vec3::new(j1[(0, c)], j1[(1, c)], j1[(2, c)]);
            let w2 = Vec3::new(j2[(0, c)], j2[(1, c)], j2[(2, c)]);
            // velocity of the body point at the frame origin: v_O + ω × o
            let v1 = Vec3::new(j1[(3, c)], j1[(4, c)], j1[(5, c)]) + w1.cross(&o1);
            let v2 = Vec3::new(j2[(3, c)], j2[(4, c)], j2[(5, c)]) + w2.cross(&o2);
            j_theta[c] = rot_map * (w2 - w1);
            // δ̇ = R₁ᵀ (ḋ − ω₁ × d)
            j_delta[c] = r1.transpose() * (v2 - v1 - w1.cross(&d));
        }
        let rate = |j: &[Vec3]| -> Vec3 {
            j.iter()
                .zip(qdot)
                .fold(Vec3::zeros(), |acc, (jc, v)| acc + jc * *v)
        };
        let value = |f: &Option<Function>, x: Real| f.as_ref().map_or(0.0, |f| f.value(x));
        let (theta_dot, delta_dot) = (rate(&j_theta), rate(&j_delta));
        let mut m = Vec3::zeros();
        let mut f = Vec3::zeros();
        for k in 0..3 {
            m[k] = value(&self.moment[k], theta[k]) + self.rotational_damping[k] * theta_dot[k];
            f[k] = value(&self.force[k], delta[k]) + self.translational_damping[k] * delta_dot[k];
        }
        for c in 0..n_q {
            tau[c] -= j_theta[c].dot(&m) + j_delta[c].dot(&f);
        }
    }
}

/// Passive muscle forces of a compiled model: each muscle's tendon force
/// at zero activation (static equilibrium: the tendon is treated as in
/// equilibrium with the fibre at every instant) through its moment arms,
/// or the single-joint replacement curves.
#[derive(Clone, Debug)]
pub(crate) struct MusclePassiveForces {
    units: Vec<(usize, HillMuscle)>,
    /// Scale of the torques (the mechanism's `scale`).
    scale: Real,
    /// Single-joint torque-angle curves replacing the length-dependent
    /// forces: (coordinate, τ(q) [N·m]).
    replacement: Option<Vec<(CoordinateIndex, Function)>>,
}

/// Samples per coordinate range for the single-joint replacement curves:
/// 1.5° apart over a 180° range; the cubic spline through them agrees with
/// the directly computed torque to 1e-4 N·m (plus 1e-4 relative) at the
/// angles crates/model/tests/passive_forces.rs checks.
const REPLACEMENT_SAMPLES: usize = 121;

impl MusclePassiveForces {
    pub(crate) fn compile(model: &CompiledModel, mp: &MusclePassive) -> Result<Self, String> {
        let mut units = Vec::new();
        for (i, m) in model.muscles.iter().enumerate() {
            // all muscles: those with a force model digitus computes
            // (Thelen and Schutte parameters are kept but not computed)
            let chosen = if mp.muscles.is_empty() {
                m.hill.as_ref().is_some_and(|h| {
                    matches!(
                        h.model,
                        digitus_muscle::HillModel::Millard2012(_)
                            | digitus_muscle::HillModel::DeGrooteFregly2016(_)
                    )
                })
            } else {
                mp.muscles.contains(&m.name)
            };
            if !chosen {
                continue;
            }
            let hill = m
                .hill
                .as_ref()
                .ok_or_else(|| format!("muscle '{}' has no Hill model", m.name))?;
            let unit = HillMuscle::new(hill).map_err(|e| format!("muscle '{}': {e}", m.name))?;
            units.push((i, unit));
        }
        let mut out = Self {
            units,
            scale: mp.scale,
            replacement: None,
        };
        if mp.length_dependent {
            return Ok(out);
        }
        // the torque about each crossed coordinate, that coordinate swept
        // over its range, the reference posture elsewhere
        let sk = &model.skeleton;
        let mut base = sk.default_q();
        for (name, v) in &mp.reference {
            let c = sk
                .coordinate(name)
                .ok_or_else(|| format!("unknown coordinate '{name}'"))?;
            base[c.index()] = *v;
        }
        sk.apply_couplers(&mut base);
        let mut crossed: Vec<CoordinateIndex> = Vec::new();
        for (m, _) in &out.units {
            for c in model.crossed_coordinates(*m) {
                if !crossed.contains(&c)
                    && !mp
                        .reference
                        .iter()
                        .any(|(n, _)| sk.coordinates()[c.index()].name == *n)
                {
                    crossed.push(c);
                }
            }
        }
        crossed.sort_by_key(|c| c.index());
        let mut curves = Vec::new();
        for c in crossed {
            let [lo, hi] = sk.coordinates()[c.index()].range;
            let mut x = Vec::with_capacity(REPLACEMENT_SAMPLES);
            let mut y = Vec::with_capacity(REPLACEMENT_SAMPLES);
            for k in 0..REPLACEMENT_SAMPLES {
                let v = lo + (hi - lo) * k as Real / (REPLACEMENT_SAMPLES - 1) as Real;
                let mut q = base.clone();
                q[c.index()] = v;
                sk.apply_couplers(&mut q);
                let poses = sk.poses(&q).map_err(|e| e.to_string())?;
                let mut tau = vec![0.0; q.len()];
                out.add_length_dependent(model, &poses, &mut tau)
                    .map_err(|e| e.to_string())?;
                x.push(v);
                y.push(tau[c.index()]);
            }
            let spline = digitus_math::function::Spline::new(x, y)?;
            curves.push((c, Function::Spline(Box::new(spline))));
        }
        out.replacement = Some(curves);
        Ok(out)
    }

    fn add_length_dependent(
        &self,
        model: &CompiledModel,
        poses: &Poses,
        tau: &mut [Real],
    ) -> Result<(), ModelError> {
        for (m, unit) in &self.units {
            let name = &model.muscles[*m].name;
            let g = model
                .muscle_geometry(poses, *m)
                .map_err(|e| ModelError::Evaluation(format!("muscle '{name}': {e}")))?;
            let s = unit
                .equilibrium(g.length, 0.0)
                .map_err(|e| ModelError::Evaluation(format!("muscle '{name}': {e}")))?;
            for (t, r) in tau.iter_mut().zip(&g.moment_arms) {
                *t += self.scale * s.tendon_force * r;
            }
        }
        Ok(())
    }

    pub(crate) fn add_to(
        &self,
        model: &CompiledModel,
        poses: &Poses,
        tau: &mut [Real],
    ) -> Result<(), ModelError> {
        match &self.replacement {
            None => self.add_length_dependent(model, poses, tau),
            Some(_) => {
                self.add_replacement(poses, tau);
                Ok(())
            }
        }
    }

    /// Add the single-joint replacement torques, if this mechanism has them.
    pub(crate) fn add_replacement(&self, poses: &Poses, tau: &mut [Real]) {
        for (c, f) in self.replacement.iter().flatten() {
            tau[c.index()] += f.value(poses.q()[c.index()]);
        }
    }

    /// The units whose length-dependent forces this mechanism applies
    /// (none when single-joint curves replace them): (muscle index, unit).
    pub(crate) fn length_dependent_units(&self) -> &[(usize, HillMuscle)] {
        match self.replacement {
            None => &self.units,
            Some(_) => &[],
        }
    }

    /// The mechanism's torque scale.
    pub(crate) fn scale(&self) -> Real {
        self.scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The limit force against the closed form at sample points: zero
    /// inside, K(q − q_u) beyond the transition, the quintic ramp between.
    #[test]
    fn limit_force_closed_form() {
        let l = CoordinateLimit {
            coordinate: "q".into(),
            range: [-0.5, 0.8],
            stiffness: [30.0, 20.0],
            damping: 0.7,
            transition: 0.1,
        };
        assert_eq!(l.force(0.0, 3.0), 0.0);
        // fully beyond the upper limit
        let f = l.force(1.0, 0.0);
        assert!((f - (-20.0 * 0.2)).abs() < 1e-12, "{f}");
        // half-way through the upper transition: S(1/2) = 1/2
        let f = l.force(0.85, 2.0);
        assert!(
            (f - (-20.0 * 0.5 * 0.05 - 0.7 * 0.5 * 2.0)).abs() < 1e-12,
            "{f}"
        );
        // below the lower limit, pushing back up
        let f = l.force(-0.7, -1.0);
        assert!((f - (30.0 * 0.2 + 0.7)).abs() < 1e-12, "{f}");
    }

    /// N maps ω (in frame 2) to body-XYZ angle rates: check against finite
    /// differences of the angles of R(θ)·exp(ε ω̂).
    #[test]
    fn rate_matrix_matches_finite_differences() {
        let theta = Vec3::new(0.3, -0.4, 0.9);
        let r = digitus_math::rotation_xyz([theta[0], theta[1], theta[2]]);
        let n = body_xyz_rate_matrix(&theta);
        for k in 0..3 {
            let mut w = Vec3::zeros();
            w[k] = 1.0;
            let h = 1e-6;
            let rp = r * digitus_math::Rot3::from_scaled_axis(w * h);
            let rm = r * digitus_math::Rot3::from_scaled_axis(-w * h);
            let fd = (Vec3::from(xyz_angles(&rp)) - Vec3::from(xyz_angles(&rm))) / (2.0 * h);
            assert!((fd - n * w).norm() < 1e-8, "{k}: {fd} vs {}", n * w);
        }
    }
}
