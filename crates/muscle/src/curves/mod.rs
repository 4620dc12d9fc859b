//! The normalised curves of Hill muscles: active and passive fibre
//! force-length, force-velocity and its inverse, tendon force-length.
//!
//! * [`MillardCurves`]: Millard et al. 2013's quintic Bézier curves as
//!   OpenSim 4's `Millard2012EquilibriumMuscle` builds them
//!   ([`millard`] for the constructions, [`bezier`] for the curves).
//! * [`DeGrooteCurves`]: De Groote et al. 2016's closed forms as OpenSim 4's
//!   `DeGrooteFregly2016Muscle` evaluates them ([`degroote`]).
//!
//! Every curve returns its value with its first two derivatives
//! ([`Eval`]). Inputs are normalised: fibre length by the optimal fibre
//! length, fibre velocity by the maximum contraction velocity (−1 is the
//! fastest shortening), tendon length by the tendon slack length, forces
//! by the maximum isometric force. The evaluations do not fail: a
//! not-a-number input gives not-a-number values, and outside the Bézier
//! domains the Millard curves continue linearly.

pub mod bezier;
pub mod degroote;
pub mod millard;

pub use bezier::QuinticBezierCurve;
pub use degroote::DeGrooteCurves;

use crate::params::Millard2012;
use digitus_math::Real;

/// A normalised curve value with its first two derivatives.
pub type Eval = [Real; 3]; // y, dy/dx, d²y/dx²

/// The normalised curves a Hill muscle needs.
pub trait MuscleCurves {
    /// f_L(l̃ᴹ): active force against normalised fibre length.
    fn active_force_length(&self, norm_fiber_length: Real) -> Eval;
    /// f_PE(l̃ᴹ): passive fibre force against normalised fibre length.
    fn fiber_force_length(&self, norm_fiber_length: Real) -> Eval;
    /// f_V(ṽᴹ): force-velocity multiplier against normalised fibre velocity (−1 = max shortening).
    fn force_velocity(&self, norm_fiber_velocity: Real) -> Eval;
    /// ṽᴹ(f_V): the inverse force-velocity curve.
    fn force_velocity_inverse(&self, multiplier: Real) -> Eval;
    /// f_T(l̃ᵀ): tendon force against normalised tendon length l̃ᵀ = lᵀ/lₛᵀ (1 + strain).
    fn tendon_force_length(&self, norm_tendon_length: Real) -> Eval;
}

/// OpenSim's `MIN_NONZERO_DAMPING_COEFFICIENT`: below this fibre damping
/// the Millard muscle is the undamped (classic Hill) model.
pub const MIN_NONZERO_DAMPING: Real = 0.001;

/// The five Bézier curves of a Millard 2012 muscle.
#[derive(Clone, Debug, PartialEq)]
pub struct MillardCurves {
    parameters: Millard2012,
    active_force_length: QuinticBezierCurve,
    force_velocity: QuinticBezierCurve,
    force_velocity_inverse: QuinticBezierCurve,
    fiber_force_length: QuinticBezierCurve,
    tendon_force_length: QuinticBezierCurve,
}

impl MillardCurves {
    /// The curves of a Millard 2012 muscle, after the parameter
    /// adjustments of OpenSim 4's
    /// `Millard2012EquilibriumMuscle::extendFinalizeFromProperties`:
    ///
    /// * The model is *damped* when `fiber_damping` ≥ 0.001
    ///   ([`MIN_NONZERO_DAMPING`]); below that it is the undamped model
    ///   (OpenSim then also sets the damping to 0).
    /// * Damped model, or rigid tendon (either damping): the active curve's
    ///   `minimum_value` becomes 0 and the force-velocity slopes at ±v_max
    ///   (`concentric_slope_at_vmax`, `eccentric_slope_at_vmax`) become 0
    ///   if they were positive.
    /// * Elastic tendon without damping: `minimum_value` is raised to at
    ///   least 0.1, and each slope at v_max to at least half its slope near
    ///   v_max (these keep the classic model's fibre-velocity solve away
    ///   from its singularities).
    /// * Both: the slopes near v_max must be at least √ε ≈ 1.49e-8.
    /// * The inverse force-velocity curve is always built from the
    ///   force-velocity parameters with slopes at v_max of half the slopes
    ///   near v_max (so its end slopes, their reciprocals, are finite).
    ///   It is therefore the exact inverse of the forward curve only when
    ///   the forward slopes at v_max are those halves (the undamped
    ///   elastic model with slopes at v_max not above them); otherwise the
    ///   two curves' near-v_max points differ, and the round trip
    ///   f_V⁻¹(f_V(ṽ)) is exact only at ṽ = −1, 0, 1; with the default
    ///   (damped) parameters it is off by about 0.025 over most of either
    ///   branch and by at most 0.039 (at ṽ = 0.95). OpenSim's damped model
    ///   uses the inverse only for a first guess.
    ///
    /// The adjusted parameters are kept ([`parameters`](Self::parameters)).
    /// Errors name the offending key; nothing panics.
    pub fn new(p: &Millard2012) -> Result<Self, String> {
        let mut q = p.clone();
        if !q.fiber_damping.is_finite() || q.fiber_damping < 0.0 {
            return Err(format!(
                "millard2012.fiber_damping must be non-negative and finite, got {}",
                q.fiber_damping
            ));
        }
        let damped = q.fiber_damping >= MIN_NONZERO_DAMPING;
        if !damped {
            q.fiber_damping = 0.0;
        }
        let root_eps = Real::EPSILON.sqrt();
        let fv = &mut q.force_velocity;
        for (k, v) in [
            ("concentric_slope_near_vmax", fv.concentric_slope_near_vmax),
            ("eccentric_slope_near_vmax", fv.eccentric_slope_near_vmax),
        ] {
            if v.is_nan() || v < root_eps {
                return Err(format!(
                    "millard2012.force_velocity.{k} must be at least sqrt(eps) = 1.49e-8, got {v}"
                ));
            }
        }
        let afl = &mut q.active_force_length;
        if !q.rigid_tendon && !damped {
            if afl.minimum_value < 0.1 {
                afl.minimum_value = 0.1;
            }
            if fv.concentric_slope_at_vmax < 0.5 * fv.concentric_slope_near_vmax {
                fv.concentric_slope_at_vmax = 0.5 * fv.concentric_slope_near_vmax;
            }
            if fv.eccentric_slope_at_vmax < 0.5 * fv.eccentric_slope_near_vmax {
                fv.eccentric_slope_at_vmax = 0.5 * fv.eccentric_slope_near_vmax;
            }
        } else {
            if afl.minimum_value > 0.0 {
                afl.minimum_value = 0.0;
            }
            if fv.concentric_slope_at_vmax > 0.0 {
                fv.concentric_slope_at_vmax = 0.0;
            }
            if fv.eccentric_slope_at_vmax > 0.0 {
                fv.eccentric_slope_at_vmax = 0.0;
            }
        }
        let mut inv = q.force_velocity.clone();
        inv.concentric_slope_at_vmax = 0.5 * inv.concentric_slope_near_vmax;
        inv.eccentric_slope_at_vmax = 0.5 * inv.eccentric_slope_near_vmax;

        let active_force_length = millard::curve(
            "millard2012.active_force_length",
            millard::active_force_length_points(&q.active_force_length)?,
        )?;
        let force_velocity = millard::curve(
            "millard2012.force_velocity",
            millard::force_velocity_points(&q.force_velocity, false)?,
        )?;
        // the inverse: the forward construction with x and y exchanged,
        // extended with the reciprocal end slopes
        const INVERSE: &str = "millard2012.force_velocity (inverse curve)";
        let (points, [kc, ke]) = millard::force_velocity_points(&inv, true)?;
        let force_velocity_inverse = millard::curve(
            INVERSE,
            (
                points.into_iter().map(|(x, y)| (y, x)).collect(),
                [1.0 / kc, 1.0 / ke],
            ),
        )?;
        let fiber_force_length = millard::curve(
            "millard2012.fiber_force_length",
            millard::fiber_force_length_points(&q.fiber_force_length)?,
        )?;
        let tendon_force_length = millard::curve(
            "millard2012.tendon_force_length",
            millard::tendon_force_length_points(&q.tendon_force_length)?,
        )?;
        Ok(Self {
            parameters: q,
            active_force_length,
            force_velocity,
            force_velocity_inverse,
            fiber_force_length,
            tendon_force_length,
        })
    }

    /// The parameters in use, after OpenSim's adjustments (see
    /// [`new`](Self::new)); the optional passive and tendon values stay as
    /// given (see [`millard::fiber_force_length_in_use`] and
    /// [`millard::tendon_force_length_in_use`] for the values used).
    pub fn parameters(&self) -> &Millard2012 {
        &self.parameters
    }

    /// Whether this is the damped model (fibre damping ≥ 0.001).
    pub fn is_damped(&self) -> bool {
        self.parameters.fiber_damping >= MIN_NONZERO_DAMPING
    }

    /// The active force-length Bézier curve.
    pub fn active_force_length_curve(&self) -> &QuinticBezierCurve {
        &self.active_force_length
    }
    /// The force-velocity Bézier curve.
    pub fn force_velocity_curve(&self) -> &QuinticBezierCurve {
        &self.force_velocity
    }
    /// The inverse force-velocity Bézier curve.
    pub fn force_velocity_inverse_curve(&self) -> &QuinticBezierCurve {
        &self.force_velocity_inverse
    }
    /// The passive fibre force-length Bézier curve.
    pub fn fiber_force_length_curve(&self) -> &QuinticBezierCurve {
        &self.fiber_force_length
    }
    /// The tendon force-length Bézier curve.
    pub fn tendon_force_length_curve(&self) -> &QuinticBezierCurve {
        &self.tendon_force_length
    }
}

impl MuscleCurves for MillardCurves {
    fn active_force_length(&self, norm_fiber_length: Real) -> Eval {
        self.active_force_length.eval(norm_fiber_length)
    }
    fn fiber_force_length(&self, norm_fiber_length: Real) -> Eval {
        self.fiber_force_length.eval(norm_fiber_length)
    }
    fn force_velocity(&self, norm_fiber_velocity: Real) -> Eval {
        self.force_velocity.eval(norm_fiber_velocity)
    }
    fn force_velocity_inverse(&self, multiplier: Real) -> Eval {
        self.force_velocity_inverse.eval(multiplier)
    }
    fn tendon_force_length(&self, norm_tendon_length: Real) -> Eval {
        self.tendon_force_length.eval(norm_tendon_length)
    }
}
