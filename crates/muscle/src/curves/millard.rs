//! The Millard 2012 curves built from quintic Bézier corners.
//!
//! Source of every construction here: Millard et al. 2013 (J Biomech Eng
//! 135:021005) as implemented in OpenSim 4's
//! `SmoothSegmentedFunctionFactory` (`createFiberActiveForceLengthCurve`,
//! `createFiberForceVelocityCurve`, `createFiberForceVelocityInverseCurve`,
//! `createFiberForceLengthCurve`, `createTendonForceLengthCurve`) and
//! `SegmentedQuinticBezierToolkit::calcQuinticBezierCornerControlPoints`;
//! the default parameters of the curve classes are in `params.rs`. The
//! input checks are OpenSim's, returned as errors that name the key.

use super::bezier::QuinticBezierCurve;
use crate::params::{ActiveForceLength, FiberForceLength, ForceVelocity, TendonForceLength};
use digitus_math::Real;

/// Control points (x, y) of one segment.
pub type ControlPoints = ([Real; 6], [Real; 6]);

/// A curve's construction: its segments' control points and the nominal
/// slopes of its linear extensions to the left and right.
pub type Construction = (Vec<ControlPoints>, [Real; 2]);

/// OpenSim's map from the user's curviness k ∈ [0, 1] to the fraction c of
/// the way from each end point towards the corner at which the inner
/// control points sit: c = 0.1 + 0.8 k (`scaleCurviness`).
pub fn scale_curviness(curviness: Real) -> Real {
    0.1 + 0.8 * curviness
}

/// The control points of a C-shaped corner from (x0, y0) with slope dydx0
/// to (x1, y1) with slope dydx1, with scaled curviness c ∈ [0, 1]
/// (`calcQuinticBezierCornerControlPoints`): the tangent lines meet at the
/// corner C (at the mid x if the slopes are equal within √ε); the control
/// points are P₀, P₀ + c(C − P₀) twice, P₁ + c(C − P₁) twice, P₁. The corner
/// must be C-shaped: the chord longer than either end's distance to C,
/// else the curve would be S-shaped and the construction is refused.
pub fn corner(
    (x0, y0, dydx0): (Real, Real, Real),
    (x1, y1, dydx1): (Real, Real, Real),
    c: Real,
) -> Result<ControlPoints, String> {
    if !(0.0..=1.0).contains(&c) {
        return Err(format!("scaled curviness must lie in [0, 1], got {c}"));
    }
    let xc = if (dydx0 - dydx1).abs() > Real::EPSILON.sqrt() {
        (y1 - y0 - x1 * dydx1 + x0 * dydx0) / (dydx0 - dydx1)
    } else {
        0.5 * (x0 + x1)
    };
    let yc = (xc - x1) * dydx1 + y1;
    let d0 = (xc - x0).powi(2) + (yc - y0).powi(2);
    let d1 = (xc - x1).powi(2) + (yc - y1).powi(2);
    let chord = (x1 - x0).powi(2) + (y1 - y0).powi(2);
    if !(chord > d0 && chord > d1) {
        return Err(format!(
            "the tangents at ({x0}, {y0}) slope {dydx0} and ({x1}, {y1}) slope {dydx1} do not form a C-shaped corner"
        ));
    }
    let (xa, ya) = (x0 + c * (xc - x0), y0 + c * (yc - y0));
    let (xb, yb) = (x1 + c * (xc - x1), y1 + c * (yc - y1));
    Ok(([x0, xa, xa, xb, xb, x1], [y0, ya, ya, yb, yb, y1]))
}

fn in_unit(key: &str, v: Real) -> Result<(), String> {
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(format!("{key} must lie in [0, 1], got {v}"))
    }
}

fn finite(key: &str, v: Real) -> Result<(), String> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(format!("{key} must be finite, got {v}"))
    }
}

/// Wrap a construction error with the curve's key.
fn named<T>(key: &str, r: Result<T, String>) -> Result<T, String> {
    r.map_err(|e| format!("{key}: {e}"))
}

/// The control points of the active force-length curve: five corners
/// through (x₀, y_min), the ascending-limb midpoint, the start of the
/// shallow limb, the plateau (1, 1), the descending-limb midpoint and
/// (x₃, y_min), with curviness 1 (c = 0.9), as OpenSim's
/// `ActiveForceLengthCurve` builds it. The shoulder half-width is
/// 0.05·x₂ with x₂ = 1 (OpenSim's widening of the 0.0259 sarcomere value to
/// match Winters et al. 2011).
pub fn active_force_length_points(p: &ActiveForceLength) -> Result<Construction, String> {
    const KEY: &str = "millard2012.active_force_length";
    let x0 = p.min_norm_active_fiber_length;
    let x1 = p.transition_norm_fiber_length;
    let x2 = 1.0;
    let x3 = p.max_norm_active_fiber_length;
    let ylow = p.minimum_value;
    let dydx = p.shallow_ascending_slope;
    for (k, v) in [
        ("min_norm_active_fiber_length", x0),
        ("transition_norm_fiber_length", x1),
        ("max_norm_active_fiber_length", x3),
        ("minimum_value", ylow),
        ("shallow_ascending_slope", dydx),
    ] {
        finite(&format!("{KEY}.{k}"), v)?;
    }
    let root_eps = Real::EPSILON.sqrt();
    if !(x0 >= 0.0 && x1 > x0 + root_eps && x2 > x1 + root_eps && x3 > x2 + root_eps) {
        return Err(format!(
            "{KEY}: need 0 <= min_norm_active_fiber_length < transition_norm_fiber_length < 1 < max_norm_active_fiber_length, got {x0}, {x1}, {x3}"
        ));
    }
    if ylow < 0.0 {
        return Err(format!("{KEY}.minimum_value must be >= 0, got {ylow}"));
    }
    let upper = (1.0 - ylow) / (x2 - x1);
    if !(dydx >= 0.0 && dydx < upper) {
        return Err(format!(
            "{KEY}.shallow_ascending_slope must lie in [0, (1 - minimum_value)/(1 - transition_norm_fiber_length)) = [0, {upper}), got {dydx}"
        ));
    }
    let c = scale_curviness(1.0);
    let x_delta = 0.05 * x2;
    let xs = x2 - x_delta;
    let y0 = 0.0;
    let y1 = 1.0 - dydx * (xs - x1);
    let dydx01 = 1.25 * (y1 - y0) / (x1 - x0);
    let x01 = x0 + 0.5 * (x1 - x0);
    let y01 = y0 + 0.5 * (y1 - y0);
    let x1s = x1 + 0.5 * (xs - x1);
    let y1s = y1 + 0.5 * (1.0 - y1);
    let (y2, y3) = (1.0, 0.0);
    let x23 = (x2 + x_delta) + 0.5 * (x3 - (x2 + x_delta));
    let y23 = y2 + 0.5 * (y3 - y2);
    let dydx23 = (y3 - y2) / ((x3 - x_delta) - (x2 + x_delta));
    let points = named(
        KEY,
        [
            corner((x0, ylow, 0.0), (x01, y01, dydx01), c),
            corner((x01, y01, dydx01), (x1s, y1s, dydx), c),
            corner((x1s, y1s, dydx), (x2, y2, 0.0), c),
            corner((x2, y2, 0.0), (x23, y23, dydx23), c),
            corner((x23, y23, dydx23), (x3, ylow, 0.0), c),
        ]
        .into_iter()
        .collect(),
    )?;
    Ok((points, [0.0, 0.0]))
}

/// The control points of the force-velocity curve: four corners through
/// (−1, 0), (−0.9, y_nearC), (0, 1), (0.9, y_nearE), (1, f_maxE), where the
/// near points lie on the mean of the two end slopes
/// (y_nearC = 0.05 (k_nearC + k_C), y_nearE = f_maxE − 0.05 (k_nearE + k_E)),
/// concentric corners with the concentric curviness, eccentric with the
/// eccentric one. `inverse` applies OpenSim's stricter checks of the
/// inverse curve (end slopes above zero, so that 1/slope is finite).
pub fn force_velocity_points(p: &ForceVelocity, inverse: bool) -> Result<Construction, String> {
    const KEY: &str = "millard2012.force_velocity";
    let fmax = p.max_eccentric_velocity_force_multiplier;
    let kc = p.concentric_slope_at_vmax;
    let knc = p.concentric_slope_near_vmax;
    let kiso = p.isometric_slope;
    let ke = p.eccentric_slope_at_vmax;
    let kne = p.eccentric_slope_near_vmax;
    for (k, v) in [
        ("max_eccentric_velocity_force_multiplier", fmax),
        ("concentric_slope_at_vmax", kc),
        ("concentric_slope_near_vmax", knc),
        ("isometric_slope", kiso),
        ("eccentric_slope_at_vmax", ke),
        ("eccentric_slope_near_vmax", kne),
    ] {
        finite(&format!("{KEY}.{k}"), v)?;
    }
    in_unit(
        &format!("{KEY}.concentric_curviness"),
        p.concentric_curviness,
    )?;
    in_unit(&format!("{KEY}.eccentric_curviness"), p.eccentric_curviness)?;
    if fmax <= 1.0 {
        return Err(format!(
            "{KEY}.max_eccentric_velocity_force_multiplier must exceed 1, got {fmax}"
        ));
    }
    // SimTK::SignificantReal = ε^(7/8): the inverse needs 1/slope finite
    let least = if inverse {
        Real::EPSILON.powf(0.875)
    } else {
        0.0
    };
    let strict = inverse;
    if !(kc >= least && (!strict || kc > least) && kc < 1.0) {
        return Err(format!(
            "{KEY}.concentric_slope_at_vmax must lie in {}0, 1), got {kc}",
            if strict { "(" } else { "[" }
        ));
    }
    if !(knc > kc && (knc < 1.0 || (!inverse && knc <= 1.0))) {
        return Err(format!(
            "{KEY}.concentric_slope_near_vmax must exceed concentric_slope_at_vmax ({kc}) and be at most 1, got {knc}"
        ));
    }
    if kiso <= 1.0 {
        return Err(format!("{KEY}.isometric_slope must exceed 1, got {kiso}"));
    }
    if !(ke >= least && (!strict || ke > least) && ke < fmax - 1.0) {
        return Err(format!(
            "{KEY}.eccentric_slope_at_vmax must lie in {}0, max_eccentric_velocity_force_multiplier - 1 = {}), got {ke}",
            if strict { "(" } else { "[" },
            fmax - 1.0
        ));
    }
    if !(kne >= ke && kne < fmax - 1.0) {
        return Err(format!(
            "{KEY}.eccentric_slope_near_vmax must lie in [eccentric_slope_at_vmax, max_eccentric_velocity_force_multiplier - 1) = [{ke}, {}), got {kne}",
            fmax - 1.0
        ));
    }
    let cc = scale_curviness(p.concentric_curviness);
    let ce = scale_curviness(p.eccentric_curviness);
    let (xc, yc) = (-1.0, 0.0);
    let x_near_c = -0.9;
    let y_near_c = yc + 0.5 * knc * (x_near_c - xc) + 0.5 * kc * (x_near_c - xc);
    let (xiso, yiso) = (0.0, 1.0);
    let (xe, ye) = (1.0, fmax);
    let x_near_e = 0.9;
    let y_near_e = ye + 0.5 * kne * (x_near_e - xe) + 0.5 * ke * (x_near_e - xe);
    let points = named(
        KEY,
        [
            corner((xc, yc, kc), (x_near_c, y_near_c, knc), cc),
            corner((x_near_c, y_near_c, knc), (xiso, yiso, kiso), cc),
            corner((xiso, yiso, kiso), (x_near_e, y_near_e, kne), ce),
            corner((x_near_e, y_near_e, kne), (xe, ye, ke), ce),
        ]
        .into_iter()
        .collect(),
    )?;
    Ok((points, [kc, ke]))
}

/// The passive fibre force-length parameters in use: the given optional
/// values, or OpenSim's computed defaults when all three are absent
/// (k_low = 0.2, k_iso = 2/(ε₁ − ε₀), curviness 0.75;
/// `FiberForceLengthCurve::ensureCurveUpToDate`). Setting some but not all
/// of them is an error, as in OpenSim.
pub fn fiber_force_length_in_use(p: &FiberForceLength) -> Result<(Real, Real, Real), String> {
    const KEY: &str = "millard2012.fiber_force_length";
    match (
        p.stiffness_at_low_force,
        p.stiffness_at_one_norm_force,
        p.curviness,
    ) {
        (Some(a), Some(b), Some(c)) => Ok((a, b, c)),
        (None, None, None) => Ok((
            0.2,
            2.0 / (p.strain_at_one_norm_force - p.strain_at_zero_force),
            0.75,
        )),
        _ => Err(format!(
            "{KEY}: stiffness_at_low_force, stiffness_at_one_norm_force and curviness must all be set or all be left out"
        )),
    }
}

/// The control points of the passive fibre force-length curve: two corners
/// from (1 + ε₀, 0) with slope 0 through the low-force point to
/// (1 + ε₁, 1) with slope k_iso. The low-force point sits at
/// x_low = 1 + ε₀ + Δ with Δ = min(0.1/k_iso, 0.1(ε₁ − ε₀)), on the line of
/// slope k_low through the foot (1 + ε₀ + Δ/2, 0).
pub fn fiber_force_length_points(p: &FiberForceLength) -> Result<Construction, String> {
    const KEY: &str = "millard2012.fiber_force_length";
    let (klow, kiso, curviness) = fiber_force_length_in_use(p)?;
    let (e0, e1) = (p.strain_at_zero_force, p.strain_at_one_norm_force);
    for (k, v) in [
        ("strain_at_zero_force", e0),
        ("strain_at_one_norm_force", e1),
        ("stiffness_at_low_force", klow),
        ("stiffness_at_one_norm_force", kiso),
    ] {
        finite(&format!("{KEY}.{k}"), v)?;
    }
    in_unit(&format!("{KEY}.curviness"), curviness)?;
    if e1 <= e0 {
        return Err(format!(
            "{KEY}: strain_at_one_norm_force ({e1}) must exceed strain_at_zero_force ({e0})"
        ));
    }
    if kiso <= 1.0 / (e1 - e0) {
        return Err(format!(
            "{KEY}.stiffness_at_one_norm_force must exceed 1/(strain_at_one_norm_force - strain_at_zero_force) = {}, got {kiso}",
            1.0 / (e1 - e0)
        ));
    }
    if !(klow > 0.0 && klow < 1.0 / (e1 - e0)) {
        return Err(format!(
            "{KEY}.stiffness_at_low_force must lie in (0, 1/(strain_at_one_norm_force - strain_at_zero_force)) = (0, {}), got {klow}",
            1.0 / (e1 - e0)
        ));
    }
    let c = scale_curviness(curviness);
    let x_zero = 1.0 + e0;
    let x_iso = 1.0 + e1;
    let delta = (0.1 / kiso).min(0.1 * (x_iso - x_zero));
    let x_low = x_zero + delta;
    let x_foot = x_zero + 0.5 * (x_low - x_zero);
    let y_low = klow * (x_low - x_foot);
    let points = named(
        KEY,
        [
            corner((x_zero, 0.0, 0.0), (x_low, y_low, klow), c),
            corner((x_low, y_low, klow), (x_iso, 1.0, kiso), c),
        ]
        .into_iter()
        .collect(),
    )?;
    Ok((points, [0.0, kiso]))
}

/// The tendon force-length parameters in use: the given optional values,
/// or OpenSim's defaults when all three are absent (k_iso = 1.375/ε₀,
/// toe force 2/3, curviness 0.5; `TendonForceLengthCurve`). Setting some
/// but not all of them is an error, as in OpenSim.
pub fn tendon_force_length_in_use(p: &TendonForceLength) -> Result<(Real, Real, Real), String> {
    const KEY: &str = "millard2012.tendon_force_length";
    match (
        p.stiffness_at_one_norm_force,
        p.norm_force_at_toe_end,
        p.curviness,
    ) {
        (Some(a), Some(b), Some(c)) => Ok((a, b, c)),
        (None, None, None) => Ok((1.375 / p.strain_at_one_norm_force, 2.0 / 3.0, 0.5)),
        _ => Err(format!(
            "{KEY}: stiffness_at_one_norm_force, norm_force_at_toe_end and curviness must all be set or all be left out"
        )),
    }
}

/// The normalised tendon length where the toe region ends and the curve
/// becomes the straight line of slope k_iso through (1 + ε₀, 1):
/// x_toe = 1 + ε₀ − (1 − f_toe)/k_iso.
pub fn tendon_toe_end(strain: Real, stiffness: Real, toe_force: Real) -> Real {
    (toe_force - 1.0) / stiffness + 1.0 + strain
}

/// The control points of the tendon force-length curve: two corners from
/// (1, 0) with slope 0 to the toe end (x_toe, f_toe) with slope k_iso,
/// joined at a control point on the line from the foot
/// x_foot = 1 + (x_toe − 1)/10 to the point of the linear region at half
/// the toe force, halfway along.
pub fn tendon_force_length_points(p: &TendonForceLength) -> Result<Construction, String> {
    const KEY: &str = "millard2012.tendon_force_length";
    let (kiso, ftoe, curviness) = tendon_force_length_in_use(p)?;
    let e_iso = p.strain_at_one_norm_force;
    for (k, v) in [
        ("strain_at_one_norm_force", e_iso),
        ("stiffness_at_one_norm_force", kiso),
        ("norm_force_at_toe_end", ftoe),
    ] {
        finite(&format!("{KEY}.{k}"), v)?;
    }
    in_unit(&format!("{KEY}.curviness"), curviness)?;
    if e_iso <= 0.0 {
        return Err(format!(
            "{KEY}.strain_at_one_norm_force must be positive, got {e_iso}"
        ));
    }
    if !(ftoe > 0.0 && ftoe < 1.0) {
        return Err(format!(
            "{KEY}.norm_force_at_toe_end must lie in (0, 1), got {ftoe}"
        ));
    }
    if kiso <= 1.0 / e_iso {
        return Err(format!(
            "{KEY}.stiffness_at_one_norm_force must exceed 1/strain_at_one_norm_force = {}, got {kiso}",
            1.0 / e_iso
        ));
    }
    let c = scale_curviness(curviness);
    let x_iso = 1.0 + e_iso;
    let x_toe = tendon_toe_end(e_iso, kiso, ftoe);
    let x_foot = 1.0 + (x_toe - 1.0) / 10.0;
    let y_toe_mid = 0.5 * ftoe;
    let x_toe_mid = (y_toe_mid - 1.0) / kiso + x_iso;
    let k_toe_mid = y_toe_mid / (x_toe_mid - x_foot);
    let x_ctrl = x_foot + 0.5 * (x_toe_mid - x_foot);
    let y_ctrl = k_toe_mid * (x_ctrl - x_foot);
    let points = named(
        KEY,
        [
            corner((1.0, 0.0, 0.0), (x_ctrl, y_ctrl, k_toe_mid), c),
            corner((x_ctrl, y_ctrl, k_toe_mid), (x_toe, ftoe, kiso), c),
        ]
        .into_iter()
        .collect(),
    )?;
    Ok((points, [0.0, kiso]))
}

/// The curve of a construction, with the curve's key on errors.
pub fn curve(
    key: &str,
    (points, [left, right]): Construction,
) -> Result<QuinticBezierCurve, String> {
    QuinticBezierCurve::new(points)
        .and_then(|c| c.with_end_slopes(left, right))
        .map_err(|e| format!("{key}: {e}"))
}
