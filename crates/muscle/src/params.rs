//! Muscle-tendon parameters, with OpenSim 4's defaults.
//!
//! Sources of the defaults: the OpenSim 4 property defaults of
//! `Millard2012EquilibriumMuscle` and its curve classes
//! (`ActiveForceLengthCurve`, `ForceVelocityCurve`, `FiberForceLengthCurve`,
//! `TendonForceLengthCurve`; Millard et al. 2013, J Biomech Eng 135:021005),
//! of `Thelen2003Muscle` (Thelen 2003, J Biomech Eng 125:70-77) and of
//! `Schutte1993Muscle_Deprecated` (Schutte 1993, PhD thesis, Stanford).
//! File keys carry their units (`_N`, `_m`, `_deg`, `_s`); angles are
//! radians inside.

use digitus_math::Real;
use digitus_math::function::Function;
use serde::{Deserialize, Serialize};

/// Angles are degrees in files and radians inside.
mod degrees {
    use digitus_math::Real;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(rad: &Real, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(rad.to_degrees())
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Real, D::Error> {
        Real::deserialize(d).map(Real::to_radians)
    }
}

/// acos(0.1) = 84.26°: OpenSim's default maximum pennation angle of the
/// Millard and Thelen muscles [rad].
pub const DEFAULT_MAXIMUM_PENNATION: Real = 1.470_628_905_633_336_8;

/// A muscle-tendon unit: the parameters every Hill model shares, and the
/// model with its own.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuscleTendon {
    /// Maximum isometric force F₀ [N].
    #[serde(rename = "max_isometric_force_N")]
    pub max_isometric_force: Real,
    /// Optimal fibre length l₀ᴹ [m].
    #[serde(rename = "optimal_fiber_length_m")]
    pub optimal_fiber_length: Real,
    /// Tendon slack length lₛᵀ [m].
    #[serde(rename = "tendon_slack_length_m")]
    pub tendon_slack_length: Real,
    /// Pennation angle at the optimal fibre length α₀ [rad].
    #[serde(rename = "pennation_at_optimal_deg", with = "degrees", default)]
    pub pennation_at_optimal: Real,
    /// Maximum contraction velocity [l₀ᴹ/s] (OpenSim default 10).
    #[serde(rename = "max_contraction_velocity_per_s", default = "ten")]
    pub max_contraction_velocity: Real,
    /// Activation dynamics.
    #[serde(default)]
    pub activation: Activation,
    /// The model and its curves.
    pub model: HillModel,
}

fn ten() -> Real {
    10.0
}

/// First-order activation dynamics (Thelen 2003 / Millard 2012 form):
/// ȧ = (u − a)/τ(u, a) with τ = τₐ(0.5 + 1.5a) when u > a, τ_d/(0.5 + 1.5a)
/// otherwise; a is kept at or above `minimum`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Activation {
    /// Activation time constant τₐ [s] (Millard default 0.01).
    #[serde(rename = "activation_time_constant_s")]
    pub activation_time_constant: Real,
    /// Deactivation time constant τ_d [s] (Millard default 0.04).
    #[serde(rename = "deactivation_time_constant_s")]
    pub deactivation_time_constant: Real,
    /// Lowest activation (Millard default 0.01; 0 for purely passive
    /// muscles, as in seed 002).
    pub minimum: Real,
    /// Activation assumed when none is given (OpenSim default 0.05).
    pub default: Real,
    /// Activation follows the excitation instantly
    /// (`ignore_activation_dynamics`).
    pub instantaneous: bool,
}

impl Default for Activation {
    fn default() -> Self {
        Self {
            activation_time_constant: 0.01,
            deactivation_time_constant: 0.04,
            minimum: 0.01,
            default: 0.05,
            instantaneous: false,
        }
    }
}

/// Which Hill model, with its curve parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum HillModel {
    /// Millard et al. 2013 equilibrium model (quintic Bézier curves).
    Millard2012(Millard2012),
    /// Thelen 2003 (exponential and Gaussian curves).
    Thelen2003(Thelen2003),
    /// Schutte 1993 (spline curves).
    Schutte1993(Box<Schutte1993>),
    /// De Groote et al. 2016 closed-form (smooth) curves.
    DeGrooteFregly2016(DeGrooteFregly2016),
}

/// `DeGrooteFregly2016Muscle`'s parameters (De Groote et al. 2016, Ann
/// Biomed Eng 44:2922-2936; OpenSim 4 defaults).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DeGrooteFregly2016 {
    /// Normalised fibre damping (OpenSim default 0).
    pub fiber_damping: Real,
    /// Passive fibre strain at one normalised force (default 0.6).
    pub passive_fiber_strain_at_one_norm_force: Real,
    /// Tendon strain at one normalised force (default 0.049).
    pub tendon_strain_at_one_norm_force: Real,
    /// Scale of the widths of the active force-length Gaussians (default 1).
    pub active_force_width_scale: Real,
    /// Leave out the passive fibre force.
    pub ignore_passive_fiber_force: bool,
    /// Treat the tendon as rigid (`ignore_tendon_compliance`).
    pub rigid_tendon: bool,
}

impl Default for DeGrooteFregly2016 {
    fn default() -> Self {
        Self {
            fiber_damping: 0.0,
            passive_fiber_strain_at_one_norm_force: 0.6,
            tendon_strain_at_one_norm_force: 0.049,
            active_force_width_scale: 1.0,
            ignore_passive_fiber_force: false,
            rigid_tendon: false,
        }
    }
}

impl DeGrooteFregly2016 {
    fn check(&self) -> Result<(), String> {
        for (key, v) in [
            (
                "passive_fiber_strain_at_one_norm_force",
                self.passive_fiber_strain_at_one_norm_force,
            ),
            (
                "tendon_strain_at_one_norm_force",
                self.tendon_strain_at_one_norm_force,
            ),
            ("active_force_width_scale", self.active_force_width_scale),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "de_groote_fregly2016.{key} must be positive and finite, got {v}"
                ));
            }
        }
        if !(self.fiber_damping.is_finite() && self.fiber_damping >= 0.0) {
            return Err(format!(
                "de_groote_fregly2016.fiber_damping must be non-negative, got {}",
                self.fiber_damping
            ));
        }
        Ok(())
    }
}

/// `Millard2012EquilibriumMuscle`'s own parameters and its four curves.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Millard2012 {
    /// Fibre damping β, normalised (OpenSim default 0.1).
    pub fiber_damping: Real,
    /// Treat the tendon as rigid (`ignore_tendon_compliance`).
    pub rigid_tendon: bool,
    /// Largest pennation angle before the fibre is held at its minimum
    /// length [rad] (default acos 0.1).
    #[serde(rename = "maximum_pennation_deg", with = "degrees")]
    pub maximum_pennation: Real,
    /// Active force-length curve.
    pub active_force_length: ActiveForceLength,
    /// Force-velocity curve.
    pub force_velocity: ForceVelocity,
    /// Passive fibre force-length curve.
    pub fiber_force_length: FiberForceLength,
    /// Tendon force-length curve.
    pub tendon_force_length: TendonForceLength,
}

impl Default for Millard2012 {
    fn default() -> Self {
        Self {
            fiber_damping: 0.1,
            rigid_tendon: false,
            maximum_pennation: DEFAULT_MAXIMUM_PENNATION,
            active_force_length: ActiveForceLength::default(),
            force_velocity: ForceVelocity::default(),
            fiber_force_length: FiberForceLength::default(),
            tendon_force_length: TendonForceLength::default(),
        }
    }
}

/// `ActiveForceLengthCurve`: normalised active force against normalised
/// fibre length l̃ᴹ = lᴹ/l₀ᴹ; 1 at l̃ᴹ = 1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActiveForceLength {
    /// Shortest active length (default 0.4441).
    pub min_norm_active_fiber_length: Real,
    /// Start of the steep ascending limb (default 0.73).
    pub transition_norm_fiber_length: Real,
    /// Longest active length (default 1.8123).
    pub max_norm_active_fiber_length: Real,
    /// Slope of the shallow ascending limb (default 0.8616).
    pub shallow_ascending_slope: Real,
    /// Floor of the curve (default 0.1).
    pub minimum_value: Real,
}

impl Default for ActiveForceLength {
    fn default() -> Self {
        Self {
            min_norm_active_fiber_length: 0.4441,
            transition_norm_fiber_length: 0.73,
            max_norm_active_fiber_length: 1.8123,
            shallow_ascending_slope: 0.8616,
            minimum_value: 0.1,
        }
    }
}

/// `ForceVelocityCurve`: normalised force against normalised fibre velocity
/// (−1 at the maximum shortening velocity).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ForceVelocity {
    /// Slope at −v_max (default 0).
    pub concentric_slope_at_vmax: Real,
    /// Slope near −v_max (default 0.25).
    pub concentric_slope_near_vmax: Real,
    /// Slope at zero velocity (default 5).
    pub isometric_slope: Real,
    /// Slope at +v_max (default 0).
    pub eccentric_slope_at_vmax: Real,
    /// Slope near +v_max (default 0.15).
    pub eccentric_slope_near_vmax: Real,
    /// Force at +v_max (default 1.4).
    pub max_eccentric_velocity_force_multiplier: Real,
    /// Bézier curviness of the concentric branch, 0-1 (default 0.6).
    pub concentric_curviness: Real,
    /// Bézier curviness of the eccentric branch, 0-1 (default 0.9).
    pub eccentric_curviness: Real,
}

impl Default for ForceVelocity {
    fn default() -> Self {
        Self {
            concentric_slope_at_vmax: 0.0,
            concentric_slope_near_vmax: 0.25,
            isometric_slope: 5.0,
            eccentric_slope_at_vmax: 0.0,
            eccentric_slope_near_vmax: 0.15,
            max_eccentric_velocity_force_multiplier: 1.4,
            concentric_curviness: 0.6,
            eccentric_curviness: 0.9,
        }
    }
}

/// `FiberForceLengthCurve`: normalised passive fibre force against fibre
/// strain. The optional values are computed from the strains when absent
/// (OpenSim's optional properties).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FiberForceLength {
    /// Strain at which the force starts (default 0).
    pub strain_at_zero_force: Real,
    /// Strain at one normalised force (default 0.7).
    pub strain_at_one_norm_force: Real,
    /// Stiffness at low force (default 0.2).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stiffness_at_low_force: Option<Real>,
    /// Stiffness at one normalised force (default 2/(ε₁ − ε₀)).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stiffness_at_one_norm_force: Option<Real>,
    /// Curviness 0-1 (default 0.75).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub curviness: Option<Real>,
}

impl Default for FiberForceLength {
    fn default() -> Self {
        Self {
            strain_at_zero_force: 0.0,
            strain_at_one_norm_force: 0.7,
            stiffness_at_low_force: None,
            stiffness_at_one_norm_force: None,
            curviness: None,
        }
    }
}

/// `TendonForceLengthCurve`: normalised tendon force against tendon strain.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TendonForceLength {
    /// Strain at one normalised force (default 0.049).
    pub strain_at_one_norm_force: Real,
    /// Stiffness at one normalised force (default 1.375/ε₁).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stiffness_at_one_norm_force: Option<Real>,
    /// Normalised force at the end of the toe region (default 2/3).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub norm_force_at_toe_end: Option<Real>,
    /// Curviness 0-1 (default 0.5).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub curviness: Option<Real>,
}

impl Default for TendonForceLength {
    fn default() -> Self {
        Self {
            strain_at_one_norm_force: 0.049,
            stiffness_at_one_norm_force: None,
            norm_force_at_toe_end: None,
            curviness: None,
        }
    }
}

/// `Thelen2003Muscle`'s parameters (Thelen 2003 eqs. 1-6).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Thelen2003 {
    /// Tendon strain at F₀ (default 0.04).
    pub fmax_tendon_strain: Real,
    /// Passive fibre strain at F₀ (default 0.6).
    pub fmax_muscle_strain: Real,
    /// Width of the Gaussian active force-length curve (default 0.45).
    pub kshape_active: Real,
    /// Exponential shape of the passive curve (default 5).
    pub kshape_passive: Real,
    /// Force-velocity shape factor (default 0.25).
    pub af: Real,
    /// Normalised eccentric force at large lengthening velocity (default 1.4).
    pub flen: Real,
    /// Normalised force beyond which the force-velocity curve is linearly
    /// extrapolated (default 0.95).
    pub fv_linear_extrap_threshold: Real,
    /// Largest pennation angle [rad] (default acos 0.1).
    #[serde(rename = "maximum_pennation_deg", with = "degrees")]
    pub maximum_pennation: Real,
}

impl Default for Thelen2003 {
    fn default() -> Self {
        Self {
            fmax_tendon_strain: 0.04,
            fmax_muscle_strain: 0.6,
            kshape_active: 0.45,
            kshape_passive: 5.0,
            af: 0.25,
            flen: 1.4,
            fv_linear_extrap_threshold: 0.95,
            maximum_pennation: DEFAULT_MAXIMUM_PENNATION,
        }
    }
}

/// `Schutte1993Muscle_Deprecated`'s parameters: activation dynamics in
/// normalised time and three spline curves. Its force-velocity relation is
/// fixed in OpenSim's code (no curve property), so it has none here.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Schutte1993 {
    /// Time scale normalising the activation dynamics [s] (default 0.1).
    #[serde(rename = "time_scale_s")]
    pub time_scale: Real,
    /// Activation rise parameter (default 7.667).
    pub activation1: Real,
    /// Activation rise and decay parameter (default 1.459854).
    pub activation2: Real,
    /// Normalised fibre damping (default 0.1).
    pub damping: Real,
    /// Normalised tendon force against tendon strain.
    pub tendon_force_length: Function,
    /// Normalised active fibre force against normalised fibre length.
    pub active_force_length: Function,
    /// Normalised passive fibre force against normalised fibre length;
    /// `None` is OpenSim's built-in exp(8(l̃ − 1))/exp(4), which it uses
    /// whenever a file gives no passive curve.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub passive_force_length: Option<Function>,
}

impl Default for Schutte1993 {
    /// OpenSim 4's defaults (Schutte1993Muscle_Deprecated constructor).
    fn default() -> Self {
        let spline = |x: &[Real], y: &[Real]| -> Function {
            let s = digitus_math::function::Spline::new(x.to_vec(), y.to_vec())
                .unwrap_or_else(|e| unreachable!("the default Schutte curves are valid: {e}"));
            Function::Spline(Box::new(s))
        };
        Self {
            time_scale: 0.1,
            activation1: 7.667,
            activation2: 1.459854,
            damping: 0.1,
            tendon_force_length: spline(
                &[
                    -10.0, -0.002, -0.001, 0.0, 0.00131, 0.00281, 0.00431, 0.00581, 0.00731,
                    0.00881, 0.0103, 0.0118, 0.0123, 9.2, 9.201, 9.202, 20.0,
                ],
                &[
                    0.0, 0.0, 0.0, 0.0, 0.0108, 0.0257, 0.0435, 0.0652, 0.0915, 0.123, 0.161,
                    0.208, 0.227, 345.0, 345.0, 345.0, 345.0,
                ],
            ),
            active_force_length: spline(
                &[
                    -5.307692, -4.307692, -1.923077, -0.884615, -0.269231, 0.230769, 0.461538,
                    0.52725, 0.62875, 0.71875, 0.86125, 1.045, 1.2175, 1.43875, 1.5, 1.615385, 2.0,
                    2.961538, 3.692308, 5.461538, 9.901902,
                ],
                &[
                    0.012188, 0.021899, 0.036466, 0.052493, 0.075312, 0.114158, 0.157859, 0.226667,
                    0.636667, 0.856667, 0.95, 0.993333, 0.77, 0.246667, 0.193821, 0.133252,
                    0.072683, 0.044417, 0.036341, 0.021899, 0.007332,
                ],
            ),
            passive_force_length: None,
        }
    }
}

impl MuscleTendon {
    /// Check that the parameters describe a physical muscle: positive,
    /// finite lengths and force, a pennation below its maximum, time
    /// constants above zero, activations in [0, 1) and ordered curve
    /// landmarks. The message names the offending key.
    pub fn check(&self) -> Result<(), String> {
        let positive = |key: &str, v: Real| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("{key} must be positive and finite, got {v}"))
            }
        };
        positive("max_isometric_force_N", self.max_isometric_force)?;
        positive("optimal_fiber_length_m", self.optimal_fiber_length)?;
        positive("tendon_slack_length_m", self.tendon_slack_length)?;
        positive(
            "max_contraction_velocity_per_s",
            self.max_contraction_velocity,
        )?;
        let a = &self.activation;
        positive(
            "activation.activation_time_constant_s",
            a.activation_time_constant,
        )?;
        positive(
            "activation.deactivation_time_constant_s",
            a.deactivation_time_constant,
        )?;
        if !(0.0..1.0).contains(&a.minimum) {
            return Err(format!(
                "activation.minimum must lie in [0, 1), got {}",
                a.minimum
            ));
        }
        if !(0.0..=1.0).contains(&a.default) {
            return Err(format!(
                "activation.default must lie in [0, 1], got {}",
                a.default
            ));
        }
        let maximum = match &self.model {
            HillModel::Millard2012(m) => m.maximum_pennation,
            HillModel::Thelen2003(t) => t.maximum_pennation,
            HillModel::Schutte1993(_) | HillModel::DeGrooteFregly2016(_) => {
                std::f64::consts::FRAC_PI_2
            }
        };
        if !(0.0..maximum).contains(&self.pennation_at_optimal) {
            return Err(format!(
                "pennation_at_optimal_deg must lie in [0, {:.2}), got {}",
                maximum.to_degrees(),
                self.pennation_at_optimal.to_degrees()
            ));
        }
        match &self.model {
            HillModel::Millard2012(m) => m.check(),
            HillModel::Thelen2003(t) => t.check(),
            HillModel::Schutte1993(s) => positive("schutte1993.time_scale_s", s.time_scale),
            HillModel::DeGrooteFregly2016(d) => d.check(),
        }
    }
}

impl Millard2012 {
    fn check(&self) -> Result<(), String> {
        let c = &self.active_force_length;
        if !(c.min_norm_active_fiber_length < c.transition_norm_fiber_length
            && c.transition_norm_fiber_length < 1.0
            && c.max_norm_active_fiber_length > 1.0)
        {
            return Err(format!(
                "millard2012.active_force_length: need min_norm_active_fiber_length < transition_norm_fiber_length < 1 < max_norm_active_fiber_length, got {}, {}, {}",
                c.min_norm_active_fiber_length,
                c.transition_norm_fiber_length,
                c.max_norm_active_fiber_length
            ));
        }
        if !(0.0..1.0).contains(&c.minimum_value) {
            return Err(format!(
                "millard2012.active_force_length.minimum_value must lie in [0, 1), got {}",
                c.minimum_value
            ));
        }
        let p = &self.fiber_force_length;
        let span = p.strain_at_one_norm_force - p.strain_at_zero_force;
        if !(span.is_finite() && span > 0.0) {
            return Err(format!(
                "millard2012.fiber_force_length: strain_at_one_norm_force ({}) must exceed strain_at_zero_force ({})",
                p.strain_at_one_norm_force, p.strain_at_zero_force
            ));
        }
        let all_or_none = |a: bool, b: bool, c: bool| (a == b) && (b == c);
        if !all_or_none(
            p.stiffness_at_low_force.is_some(),
            p.stiffness_at_one_norm_force.is_some(),
            p.curviness.is_some(),
        ) {
            return Err("millard2012.fiber_force_length: stiffness_at_low_force, stiffness_at_one_norm_force and curviness must all be set or all be left out (OpenSim's rule)".into());
        }
        let t = &self.tendon_force_length;
        if !all_or_none(
            t.stiffness_at_one_norm_force.is_some(),
            t.norm_force_at_toe_end.is_some(),
            t.curviness.is_some(),
        ) {
            return Err("millard2012.tendon_force_length: stiffness_at_one_norm_force, norm_force_at_toe_end and curviness must all be set or all be left out (OpenSim's rule)".into());
        }
        if !(t.strain_at_one_norm_force.is_finite() && t.strain_at_one_norm_force > 0.0) {
            return Err(format!(
                "millard2012.tendon_force_length.strain_at_one_norm_force must be positive, got {}",
                t.strain_at_one_norm_force
            ));
        }
        if !(self.fiber_damping.is_finite() && self.fiber_damping >= 0.0) {
            return Err(format!(
                "millard2012.fiber_damping must be non-negative, got {}",
                self.fiber_damping
            ));
        }
        Ok(())
    }
}

impl Thelen2003 {
    fn check(&self) -> Result<(), String> {
        for (key, v) in [
            ("fmax_tendon_strain", self.fmax_tendon_strain),
            ("fmax_muscle_strain", self.fmax_muscle_strain),
            ("kshape_active", self.kshape_active),
            ("kshape_passive", self.kshape_passive),
            ("af", self.af),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "thelen2003.{key} must be positive and finite, got {v}"
                ));
            }
        }
        if !(self.flen.is_finite() && self.flen > 1.0) {
            return Err(format!("thelen2003.flen must exceed 1, got {}", self.flen));
        }
        Ok(())
    }
}
