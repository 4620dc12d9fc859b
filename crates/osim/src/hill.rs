//! Muscle force models: `Millard2012EquilibriumMuscle` (with its four curve
//! blocks), `Thelen2003Muscle`, `DeGrooteFregly2016Muscle` and `Schutte1993Muscle_Deprecated` (with its
//! spline curves; a file without a passive curve keeps OpenSim's built-in
//! exponential) become a [`MuscleTendon`]; properties a file leaves out
//! take OpenSim 4's defaults.

use crate::{Ctx, OsimError, child, flag, function, number};
use digitus_muscle::{
    Activation, ActiveForceLength, DeGrooteFregly2016, FiberForceLength, ForceVelocity, HillModel,
    Millard2012, MuscleTendon, Schutte1993, TendonForceLength, Thelen2003,
};
use roxmltree::Node;

/// The muscle classes this module reads.
pub(crate) const MUSCLE_CLASSES: [&str; 4] = [
    "Millard2012EquilibriumMuscle",
    "Thelen2003Muscle",
    "Schutte1993Muscle_Deprecated",
    "DeGrooteFregly2016Muscle",
];

/// The Hill model of muscle element `m`, or `None` for another class.
pub(crate) fn hill(ctx: &Ctx, m: Node) -> Result<Option<MuscleTendon>, OsimError> {
    let class = m.tag_name().name();
    let num = |tag: &str, default| number(ctx, m, tag, default);
    let model = match class {
        "Millard2012EquilibriumMuscle" => HillModel::Millard2012(millard(ctx, m)?),
        "Thelen2003Muscle" => HillModel::Thelen2003(thelen(ctx, m)?),
        "Schutte1993Muscle_Deprecated" => HillModel::Schutte1993(Box::new(schutte(ctx, m)?)),
        "DeGrooteFregly2016Muscle" => HillModel::DeGrooteFregly2016(de_groote(ctx, m)?),
        _ => return Ok(None),
    };
    // activation dynamics: each class has its own defaults
    let mut activation = Activation::default();
    match &model {
        HillModel::Millard2012(_) => {}
        HillModel::Thelen2003(_) => {
            activation.activation_time_constant = 0.015;
            activation.deactivation_time_constant = 0.05;
        }
        HillModel::DeGrooteFregly2016(_) => {
            activation.activation_time_constant = 0.015;
            activation.deactivation_time_constant = 0.060;
        }
        HillModel::Schutte1993(_) => {
            // Schutte's dynamics are set by time_scale and activation1/2;
            // its minimum activation is its min_control
            activation.minimum = num("min_control", 0.0)?;
        }
    }
    activation.activation_time_constant = num(
        "activation_time_constant",
        activation.activation_time_constant,
    )?;
    activation.deactivation_time_constant = num(
        "deactivation_time_constant",
        activation.deactivation_time_constant,
    )?;
    if !matches!(model, HillModel::Schutte1993(_)) {
        activation.minimum = num("minimum_activation", activation.minimum)?;
    }
    activation.default = num("default_activation", activation.default)?;
    activation.instantaneous = flag(m, "ignore_activation_dynamics", false);
    let h = MuscleTendon {
        max_isometric_force: num("max_isometric_force", 1000.0)?,
        optimal_fiber_length: num("optimal_fiber_length", 0.1)?,
        tendon_slack_length: num("tendon_slack_length", 0.2)?,
        pennation_at_optimal: num("pennation_angle_at_optimal", 0.0)?,
        max_contraction_velocity: num("max_contraction_velocity", 10.0)?,
        activation,
        model,
    };
    h.check().map_err(|e| ctx.fail(m, e))?;
    Ok(Some(h))
}

fn millard(ctx: &Ctx, m: Node) -> Result<Millard2012, OsimError> {
    let d = Millard2012::default();
    let block = |tag: &str| child(m, tag);
    let num_in = |n: Option<Node>, tag: &str, default| match n {
        Some(n) => number(ctx, n, tag, default),
        None => Ok(default),
    };
    // OpenSim's optional properties: absent or empty (`<curviness></curviness>`,
    // as ARMS 4.3 writes them) means unset
    let opt_in = |n: Option<Node>, tag: &str| -> Result<Option<f64>, OsimError> {
        match n.and_then(|n| crate::text(n, tag)) {
            Some(t) if !t.is_empty() => Ok(Some(number(ctx, n.unwrap_or(m), tag, 0.0)?)),
            _ => Ok(None),
        }
    };
    let a = block("ActiveForceLengthCurve");
    let da = &d.active_force_length;
    let active_force_length = ActiveForceLength {
        min_norm_active_fiber_length: num_in(
            a,
            "min_norm_active_fiber_length",
            da.min_norm_active_fiber_length,
        )?,
        transition_norm_fiber_length: num_in(
            a,
            "transition_norm_fiber_length",
            da.transition_norm_fiber_length,
        )?,
        max_norm_active_fiber_length: num_in(
            a,
            "max_norm_active_fiber_length",
            da.max_norm_active_fiber_length,
        )?,
        shallow_ascending_slope: num_in(a, "shallow_ascending_slope", da.shallow_ascending_slope)?,
        minimum_value: num_in(a, "minimum_value", da.minimum_value)?,
    };
    let v = block("ForceVelocityCurve");
    let dv = &d.force_velocity;
    let force_velocity = ForceVelocity {
        concentric_slope_at_vmax: num_in(
            v,
            "concentric_slope_at_vmax",
            dv.concentric_slope_at_vmax,
        )?,
        concentric_slope_near_vmax: num_in(
            v,
            "concentric_slope_near_vmax",
            dv.concentric_slope_near_vmax,
        )?,
        isometric_slope: num_in(v, "isometric_slope", dv.isometric_slope)?,
        eccentric_slope_at_vmax: num_in(v, "eccentric_slope_at_vmax", dv.eccentric_slope_at_vmax)?,
        eccentric_slope_near_vmax: num_in(
            v,
            "eccentric_slope_near_vmax",
            dv.eccentric_slope_near_vmax,
        )?,
        max_eccentric_velocity_force_multiplier: num_in(
            v,
            "max_eccentric_velocity_force_multiplier",
            dv.max_eccentric_velocity_force_multiplier,
        )?,
        concentric_curviness: num_in(v, "concentric_curviness", dv.concentric_curviness)?,
        eccentric_curviness: num_in(v, "eccentric_curviness", dv.eccentric_curviness)?,
    };
    let p = block("FiberForceLengthCurve");
    let dp = &d.fiber_force_length;
    let fiber_force_length = FiberForceLength {
        strain_at_zero_force: num_in(p, "strain_at_zero_force", dp.strain_at_zero_force)?,
        strain_at_one_norm_force: num_in(
            p,
            "strain_at_one_norm_force",
            dp.strain_at_one_norm_force,
        )?,
        stiffness_at_low_force: opt_in(p, "stiffness_at_low_force")?,
        stiffness_at_one_norm_force: opt_in(p, "stiffness_at_one_norm_force")?,
        curviness: opt_in(p, "curviness")?,
    };
    let t = block("TendonForceLengthCurve");
    let dt = &d.tendon_force_length;
    let tendon_force_length = TendonForceLength {
        strain_at_one_norm_force: num_in(
            t,
            "strain_at_one_norm_force",
            dt.strain_at_one_norm_force,
        )?,
        stiffness_at_one_norm_force: opt_in(t, "stiffness_at_one_norm_force")?,
        norm_force_at_toe_end: opt_in(t, "norm_force_at_toe_end")?,
        curviness: opt_in(t, "curviness")?,
    };
    Ok(Millard2012 {
        fiber_damping: number(ctx, m, "fiber_damping", d.fiber_damping)?,
        rigid_tendon: flag(m, "ignore_tendon_compliance", false),
        maximum_pennation: number(ctx, m, "maximum_pennation_angle", d.maximum_pennation)?,
        active_force_length,
        force_velocity,
        fiber_force_length,
        tendon_force_length,
    })
}

fn thelen(ctx: &Ctx, m: Node) -> Result<Thelen2003, OsimError> {
    let d = Thelen2003::default();
    let num = |tag: &str, default| number(ctx, m, tag, default);
    Ok(Thelen2003 {
        fmax_tendon_strain: num("FmaxTendonStrain", d.fmax_tendon_strain)?,
        fmax_muscle_strain: num("FmaxMuscleStrain", d.fmax_muscle_strain)?,
        kshape_active: num("KshapeActive", d.kshape_active)?,
        kshape_passive: num("KshapePassive", d.kshape_passive)?,
        af: num("Af", d.af)?,
        flen: num("Flen", d.flen)?,
        fv_linear_extrap_threshold: num(
            "fv_linear_extrap_threshold",
            d.fv_linear_extrap_threshold,
        )?,
        maximum_pennation: num("maximum_pennation_angle", d.maximum_pennation)?,
    })
}

fn schutte(ctx: &Ctx, m: Node) -> Result<Schutte1993, OsimError> {
    let d = Schutte1993::default();
    let num = |tag: &str, default| number(ctx, m, tag, default);
    // curves are function elements named after the property (OpenSim 4
    // files), or a property element wrapping a function (older files)
    let find = |name: &str| {
        m.children()
            .filter(|c| c.is_element())
            .find(|c| c.attribute("name") == Some(name) || c.tag_name().name() == name)
    };
    let read = |n: Node, name: &str| {
        if n.tag_name().name() == name {
            crate::function_in(ctx, n)
        } else {
            function(ctx, n)
        }
    };
    let curve = |name: &str, default: &digitus_math::function::Function| match find(name) {
        None => Ok(default.clone()),
        Some(n) => read(n, name),
    };
    Ok(Schutte1993 {
        time_scale: num("time_scale", d.time_scale)?,
        activation1: num("activation1", d.activation1)?,
        activation2: num("activation2", d.activation2)?,
        damping: num("damping", d.damping)?,
        tendon_force_length: curve("tendon_force_length_curve", &d.tendon_force_length)?,
        active_force_length: curve("active_force_length_curve", &d.active_force_length)?,
        passive_force_length: match find("passive_force_length_curve") {
            None => None,
            Some(n) => Some(read(n, "passive_force_length_curve")?),
        },
    })
}

fn de_groote(ctx: &Ctx, m: Node) -> Result<DeGrooteFregly2016, OsimError> {
    let d = DeGrooteFregly2016::default();
    let num = |tag: &str, default| number(ctx, m, tag, default);
    Ok(DeGrooteFregly2016 {
        fiber_damping: num("fiber_damping", d.fiber_damping)?,
        passive_fiber_strain_at_one_norm_force: num(
            "passive_fiber_strain_at_one_norm_force",
            d.passive_fiber_strain_at_one_norm_force,
        )?,
        tendon_strain_at_one_norm_force: num(
            "tendon_strain_at_one_norm_force",
            d.tendon_strain_at_one_norm_force,
        )?,
        active_force_width_scale: num("active_force_width_scale", d.active_force_width_scale)?,
        ignore_passive_fiber_force: flag(m, "ignore_passive_fiber_force", false),
        rigid_tendon: flag(m, "ignore_tendon_compliance", false),
    })
}
