//! The muscle curves against independent references.
//!
//! The Millard 2012 references are written here from the published
//! construction (Millard et al. 2013, J Biomech Eng 135:021005, and OpenSim
//! 4's `SmoothSegmentedFunctionFactory`): control points from the corner
//! rule, and a Bézier evaluator that finds u by dense sampling of
//! u ∈ [0, 1] with cubic Hermite interpolation of u(x), evaluating the
//! Bernstein form directly. Nothing here calls the library's control points
//! or its Newton solve. The De Groote references are the closed forms of
//! De Groote et al. 2016 with OpenSim's constants.

use digitus_muscle::curves::MIN_NONZERO_DAMPING;
use digitus_muscle::{
    ActiveForceLength, DeGrooteCurves, DeGrooteFregly2016, Eval, FiberForceLength, ForceVelocity,
    Millard2012, MillardCurves, MuscleCurves, TendonForceLength,
};

type Seg = ([f64; 6], [f64; 6]);

// ---------------------------------------------------------------------------
// The reference: corner control points and a sampled Bézier evaluator
// ---------------------------------------------------------------------------

/// Corner control points (Millard 2013 appendix; OpenSim's
/// calcQuinticBezierCornerControlPoints) with *user* curviness k, mapped to
/// c = 0.1 + 0.8k.
fn ref_corner(p0: (f64, f64, f64), p1: (f64, f64, f64), k: f64) -> Seg {
    let c = 0.1 + 0.8 * k;
    let (x0, y0, m0) = p0;
    let (x1, y1, m1) = p1;
    // the tangent lines y = y0 + m0 (x - x0) and y = y1 + m1 (x - x1) meet at
    let xc = if (m0 - m1).abs() > f64::EPSILON.sqrt() {
        (y1 - m1 * x1 - y0 + m0 * x0) / (m0 - m1)
    } else {
        (x0 + x1) / 2.0
    };
    let yc = y1 + m1 * (xc - x1);
    let a = (x0 + c * (xc - x0), y0 + c * (yc - y0));
    let b = (x1 + c * (xc - x1), y1 + c * (yc - y1));
    ([x0, a.0, a.0, b.0, b.0, x1], [y0, a.1, a.1, b.1, b.1, y1])
}

const BINOM5: [f64; 6] = [1.0, 5.0, 10.0, 10.0, 5.0, 1.0];
const BINOM4: [f64; 5] = [1.0, 4.0, 6.0, 4.0, 1.0];
const BINOM3: [f64; 4] = [1.0, 3.0, 3.0, 1.0];

/// Bernstein form: value, first and second u-derivative of a quintic Bézier.
fn bern(p: &[f64; 6], u: f64) -> [f64; 3] {
    let b = |n: i32, i: i32| u.powi(i) * (1.0 - u).powi(n - i);
    let v: f64 = (0..6).map(|i| BINOM5[i] * b(5, i as i32) * p[i]).sum();
    let d1: f64 = 5.0
        * (0..5)
            .map(|i| BINOM4[i] * b(4, i as i32) * (p[i + 1] - p[i]))
            .sum::<f64>();
    let d2: f64 = 20.0
        * (0..4)
            .map(|i| BINOM3[i] * b(3, i as i32) * (p[i + 2] - 2.0 * p[i + 1] + p[i]))
            .sum::<f64>();
    [v, d1, d2]
}

/// (y, dy/dx, d²y/dx²) of a segment at u.
fn bern_eval(s: &Seg, u: f64) -> Eval {
    let [_, xd, xdd] = bern(&s.0, u);
    let [y, yd, ydd] = bern(&s.1, u);
    [y, yd / xd, (ydd * xd - yd * xdd) / xd.powi(3)]
}

/// Dense samples of one segment: u_k = k/N, x(u_k), dx/du(u_k).
struct Sampled {
    seg: Seg,
    x: Vec<f64>,
    dxdu: Vec<f64>,
}

const N: usize = 20_000;

struct Reference {
    segs: Vec<Sampled>,
}

impl Reference {
    fn new(segs: Vec<Seg>) -> Self {
        let segs = segs
            .into_iter()
            .map(|seg| {
                let (x, dxdu): (Vec<f64>, Vec<f64>) = (0..=N)
                    .map(|k| {
                        let r = bern(&seg.0, k as f64 / N as f64);
                        (r[0], r[1])
                    })
                    .unzip();
                Sampled { seg, x, dxdu }
            })
            .collect();
        Self { segs }
    }

    fn lo(&self) -> f64 {
        self.segs[0].seg.0[0]
    }
    fn hi(&self) -> f64 {
        self.segs.last().unwrap().seg.0[5]
    }

    /// y, dy/dx, d²y/dx² at x inside the Bézier domain.
    fn eval(&self, x: f64) -> Eval {
        let s = self
            .segs
            .iter()
            .find(|s| x <= s.seg.0[5])
            .unwrap_or(self.segs.last().unwrap());
        // the sample interval holding x
        let k = s.x.partition_point(|&xk| xk <= x).clamp(1, N) - 1;
        let (xa, xb) = (s.x[k], s.x[k + 1]);
        let h = 1.0 / N as f64;
        // cubic Hermite interpolation of u(x), du/dx = 1/(dx/du)
        let dx = xb - xa;
        let t = (x - xa) / dx;
        let (ma, mb) = (dx / s.dxdu[k] / h, dx / s.dxdu[k + 1] / h);
        let (t2, t3) = (t * t, t * t * t);
        let frac = (t3 - 2.0 * t2 + t) * ma + (-2.0 * t3 + 3.0 * t2) + (t3 - t2) * mb;
        let u = (k as f64 + frac) * h;
        bern_eval(&s.seg, u)
    }
}

// ---------------------------------------------------------------------------
// The reference constructions from the published parameter definitions
// ---------------------------------------------------------------------------

/// Active force-length: five corners with curviness 1; shoulder half-width
/// 0.05; ascending-limb midpoint slope 1.25 times the chord slope.
fn ref_active(p: &ActiveForceLength) -> Vec<Seg> {
    let (x0, x1, x3) = (
        p.min_norm_active_fiber_length,
        p.transition_norm_fiber_length,
        p.max_norm_active_fiber_length,
    );
    let (ymin, k) = (p.minimum_value, p.shallow_ascending_slope);
    let w = 0.05;
    let y1 = 1.0 - k * (1.0 - w - x1);
    let a = (0.5 * (x0 + x1), 0.5 * y1, 1.25 * y1 / (x1 - x0));
    let b = (0.5 * (x1 + 1.0 - w), 0.5 * (1.0 + y1), k);
    let top = (1.0, 1.0, 0.0);
    let d = (0.5 * (1.0 + w + x3), 0.5, -1.0 / (x3 - 1.0 - 2.0 * w));
    vec![
        ref_corner((x0, ymin, 0.0), a, 1.0),
        ref_corner(a, b, 1.0),
        ref_corner(b, top, 1.0),
        ref_corner(top, d, 1.0),
        ref_corner(d, (x3, ymin, 0.0), 1.0),
    ]
}

/// Force-velocity: corners through (−1, 0), (−0.9, ·), (0, 1), (0.9, ·),
/// (1, f_max), the near points on the mean of the two end slopes.
fn ref_fv(p: &ForceVelocity, kc: f64, ke: f64) -> Vec<Seg> {
    let fmax = p.max_eccentric_velocity_force_multiplier;
    let (knc, kne, kiso) = (
        p.concentric_slope_near_vmax,
        p.eccentric_slope_near_vmax,
        p.isometric_slope,
    );
    let nc = (-0.9, 0.1 * (knc + kc) / 2.0, knc);
    let ne = (0.9, fmax - 0.1 * (kne + ke) / 2.0, kne);
    let iso = (0.0, 1.0, kiso);
    vec![
        ref_corner((-1.0, 0.0, kc), nc, p.concentric_curviness),
        ref_corner(nc, iso, p.concentric_curviness),
        ref_corner(iso, ne, p.eccentric_curviness),
        ref_corner(ne, (1.0, fmax, ke), p.eccentric_curviness),
    ]
}

/// Passive fibre force-length: foot at 1 + e0, low-force point after
/// Δ = min(0.1/k_iso, 0.1(e1 − e0)) on slope k_low from Δ/2.
fn ref_passive(e0: f64, e1: f64, klow: f64, kiso: f64, curv: f64) -> Vec<Seg> {
    let d = (0.1 / kiso).min(0.1 * (e1 - e0));
    let low = (1.0 + e0 + d, klow * d / 2.0, klow);
    vec![
        ref_corner((1.0 + e0, 0.0, 0.0), low, curv),
        ref_corner(low, (1.0 + e1, 1.0, kiso), curv),
    ]
}

/// The toe end of the tendon curve: where the line of slope k through
/// (1 + e, 1) reaches the toe force.
fn ref_toe_end(e: f64, k: f64, ftoe: f64) -> f64 {
    1.0 + e - (1.0 - ftoe) / k
}

/// Tendon force-length: from (1, 0) flat to the toe end with slope k,
/// through a control point halfway from the foot (1 + (x_toe − 1)/10) to
/// the linear region's point at half the toe force.
fn ref_tendon(e: f64, k: f64, ftoe: f64, curv: f64) -> Vec<Seg> {
    let xtoe = ref_toe_end(e, k, ftoe);
    let foot = 1.0 + (xtoe - 1.0) / 10.0;
    let xmid = 1.0 + e - (1.0 - ftoe / 2.0) / k;
    let kmid = (ftoe / 2.0) / (xmid - foot);
    let xc = (foot + xmid) / 2.0;
    let ctrl = (xc, kmid * (xc - foot), kmid);
    vec![
        ref_corner((1.0, 0.0, 0.0), ctrl, curv),
        ref_corner(ctrl, (xtoe, ftoe, k), curv),
    ]
}

// ---------------------------------------------------------------------------
// Parameter sets
// ---------------------------------------------------------------------------

fn undamped(mut p: Millard2012) -> Millard2012 {
    p.fiber_damping = 0.0;
    p
}

/// Curve parameters of the kind ARMS 4.3 sets per muscle.
fn arms(damping: f64) -> Millard2012 {
    Millard2012 {
        fiber_damping: damping,
        active_force_length: ActiveForceLength {
            min_norm_active_fiber_length: 0.4327,
            transition_norm_fiber_length: 0.728,
            max_norm_active_fiber_length: 1.595,
            shallow_ascending_slope: 0.4613,
            minimum_value: 0.0,
        },
        fiber_force_length: FiberForceLength {
            strain_at_zero_force: 0.0,
            strain_at_one_norm_force: 0.6405,
            stiffness_at_low_force: Some(0.0751),
            stiffness_at_one_norm_force: Some(6.3163),
            curviness: Some(0.6658),
        },
        tendon_force_length: TendonForceLength {
            strain_at_one_norm_force: 0.033,
            stiffness_at_one_norm_force: Some(37.393),
            norm_force_at_toe_end: Some(0.2255),
            curviness: Some(0.4504),
        },
        ..Millard2012::default()
    }
}

/// A force-velocity curve with every slope non-zero, to see the rules act:
/// undamped, the concentric slope at v_max (0.2) stays above half its near
/// slope and the eccentric one (0.05) is raised to half its (0.1).
fn sloped(mut p: Millard2012) -> Millard2012 {
    p.force_velocity = ForceVelocity {
        concentric_slope_at_vmax: 0.2,
        concentric_slope_near_vmax: 0.3,
        isometric_slope: 4.0,
        eccentric_slope_at_vmax: 0.05,
        eccentric_slope_near_vmax: 0.2,
        max_eccentric_velocity_force_multiplier: 1.6,
        concentric_curviness: 0.5,
        eccentric_curviness: 0.7,
    };
    p
}

fn cases() -> Vec<(&'static str, Millard2012)> {
    let rigid_undamped = Millard2012 {
        rigid_tendon: true,
        ..undamped(Millard2012::default())
    };
    vec![
        ("default (damped)", Millard2012::default()),
        ("default undamped", undamped(Millard2012::default())),
        ("default rigid undamped", rigid_undamped),
        ("ARMS-like damped", arms(0.1)),
        ("ARMS-like undamped", arms(0.0)),
        ("sloped damped", sloped(Millard2012::default())),
        ("sloped undamped", sloped(undamped(Millard2012::default()))),
    ]
}

/// What OpenSim's extendFinalizeFromProperties makes of the parameters,
/// written from its rules: (minimum value, slope at −v_max, at +v_max).
fn expected_adjusted(p: &Millard2012) -> (f64, f64, f64) {
    let fv = &p.force_velocity;
    let damped = p.fiber_damping >= 0.001;
    if damped || p.rigid_tendon {
        (0.0, 0.0, 0.0)
    } else {
        (
            p.active_force_length.minimum_value.max(0.1),
            fv.concentric_slope_at_vmax
                .max(fv.concentric_slope_near_vmax / 2.0),
            fv.eccentric_slope_at_vmax
                .max(fv.eccentric_slope_near_vmax / 2.0),
        )
    }
}

/// The reference curves of a parameter set: active, fv, fv inverse
/// (swapped), passive, tendon, each with its Bézier segments.
struct RefCurves {
    active: Vec<Seg>,
    fv: Vec<Seg>,
    fv_inv: Vec<Seg>,
    passive: Vec<Seg>,
    tendon: Vec<Seg>,
    /// x_toe, k_iso, f_toe of the tendon; k_iso of the passive curve
    toe: (f64, f64, f64),
    passive_k: f64,
}

fn reference(p: &Millard2012) -> RefCurves {
    let (ymin, kc, ke) = expected_adjusted(p);
    let mut a = p.active_force_length.clone();
    a.minimum_value = ymin;
    let fv = ref_fv(&p.force_velocity, kc, ke);
    let inv = ref_fv(
        &p.force_velocity,
        p.force_velocity.concentric_slope_near_vmax / 2.0,
        p.force_velocity.eccentric_slope_near_vmax / 2.0,
    )
    .into_iter()
    .map(|(x, y)| (y, x))
    .collect();
    let f = &p.fiber_force_length;
    let (e0, e1) = (f.strain_at_zero_force, f.strain_at_one_norm_force);
    let (klow, kiso, curv) = match (
        f.stiffness_at_low_force,
        f.stiffness_at_one_norm_force,
        f.curviness,
    ) {
        (Some(a), Some(b), Some(c)) => (a, b, c),
        _ => (0.2, 2.0 / (e1 - e0), 0.75),
    };
    let t = &p.tendon_force_length;
    let e = t.strain_at_one_norm_force;
    let (tk, ftoe, tc) = match (
        t.stiffness_at_one_norm_force,
        t.norm_force_at_toe_end,
        t.curviness,
    ) {
        (Some(a), Some(b), Some(c)) => (a, b, c),
        _ => (1.375 / e, 2.0 / 3.0, 0.5),
    };
    RefCurves {
        active: ref_active(&a),
        fv,
        fv_inv: inv,
        passive: ref_passive(e0, e1, klow, kiso, curv),
        tendon: ref_tendon(e, tk, ftoe, tc),
        toe: (ref_toe_end(e, tk, ftoe), tk, ftoe),
        passive_k: kiso,
    }
}

type CurveFn = fn(&MillardCurves, f64) -> Eval;

fn curve_fns() -> [(&'static str, CurveFn); 5] {
    [
        ("active", |c, x| c.active_force_length(x)),
        ("fv", |c, x| c.force_velocity(x)),
        ("fv_inv", |c, x| c.force_velocity_inverse(x)),
        ("passive", |c, x| c.fiber_force_length(x)),
        ("tendon", |c, x| c.tendon_force_length(x)),
    ]
}

fn ref_segs(r: &RefCurves) -> [&Vec<Seg>; 5] {
    [&r.active, &r.fv, &r.fv_inv, &r.passive, &r.tendon]
}

fn close(what: &str, got: f64, want: f64, tol: f64) {
    assert!(
        (got - want).abs() <= tol,
        "{what}: got {got:.17e}, want {want:.17e} (difference {:.3e} > {tol:.1e})",
        (got - want).abs()
    );
}

// ---------------------------------------------------------------------------
// (a) landmarks from the parameter definitions
// ---------------------------------------------------------------------------

#[test]
fn adjustments_follow_opensim_rules() {
    for (name, p) in cases() {
        let c = MillardCurves::new(&p).unwrap();
        let q = c.parameters();
        let (ymin, kc, ke) = expected_adjusted(&p);
        assert_eq!(q.active_force_length.minimum_value, ymin, "{name}");
        assert_eq!(q.force_velocity.concentric_slope_at_vmax, kc, "{name}");
        assert_eq!(q.force_velocity.eccentric_slope_at_vmax, ke, "{name}");
        assert_eq!(c.is_damped(), p.fiber_damping >= 0.001, "{name}");
    }
    // just below OpenSim's threshold the model is undamped, damping zeroed
    let p = Millard2012 {
        fiber_damping: 0.5 * MIN_NONZERO_DAMPING,
        ..Millard2012::default()
    };
    let c = MillardCurves::new(&p).unwrap();
    assert!(!c.is_damped());
    assert_eq!(c.parameters().fiber_damping, 0.0);
    assert_eq!(c.parameters().active_force_length.minimum_value, 0.1);
    assert_eq!(
        c.parameters().force_velocity.concentric_slope_at_vmax,
        0.125
    );
    assert_eq!(c.parameters().force_velocity.eccentric_slope_at_vmax, 0.075);
}

#[test]
fn landmarks() {
    for (name, p) in cases() {
        let c = MillardCurves::new(&p).unwrap();
        let (ymin, kc, ke) = expected_adjusted(&p);
        let r = reference(&p);
        let a = &p.active_force_length;
        let tol = 1e-12;
        // active: 1 at the optimum with zero slope, the floor at both ends
        let [y, d, _] = c.active_force_length(1.0);
        close(&format!("{name}: f_L(1)"), y, 1.0, tol);
        close(&format!("{name}: f_L'(1)"), d, 0.0, tol);
        for x in [
            a.min_norm_active_fiber_length,
            a.max_norm_active_fiber_length,
        ] {
            let [y, d, dd] = c.active_force_length(x);
            close(&format!("{name}: f_L({x})"), y, ymin, tol);
            close(&format!("{name}: f_L'({x})"), d, 0.0, tol);
            close(&format!("{name}: f_L''({x})"), dd, 0.0, 1e-9);
        }
        for x in [0.0, 0.3, 2.0, 5.0] {
            close(
                &format!("{name}: f_L({x}) outside"),
                c.active_force_length(x)[0],
                ymin,
                tol,
            );
        }
        // passive: 0 at 1 + e0, 1 at 1 + e1 with slope k_iso, linear beyond
        let f = &p.fiber_force_length;
        let (e0, e1) = (f.strain_at_zero_force, f.strain_at_one_norm_force);
        let [y, d, _] = c.fiber_force_length(1.0 + e0);
        close(&format!("{name}: f_PE(1+e0)"), y, 0.0, tol);
        close(&format!("{name}: f_PE'(1+e0)"), d, 0.0, tol * r.passive_k);
        let [y, d, dd] = c.fiber_force_length(1.0 + e1);
        close(&format!("{name}: f_PE(1+e1)"), y, 1.0, tol);
        close(
            &format!("{name}: f_PE'(1+e1)"),
            d,
            r.passive_k,
            1e-12 * r.passive_k,
        );
        close(&format!("{name}: f_PE''(1+e1)"), dd, 0.0, 1e-8);
        let [y, d, _] = c.fiber_force_length(1.0 + e1 + 0.2);
        close(
            &format!("{name}: f_PE beyond"),
            y,
            1.0 + 0.2 * r.passive_k,
            1e-12,
        );
        close(&format!("{name}: f_PE' beyond"), d, r.passive_k, 1e-12);
        close(
            &format!("{name}: f_PE(0.8)"),
            c.fiber_force_length(0.8)[0],
            0.0,
            0.0,
        );
        // tendon: 0 at slack, the toe force at the toe end with slope k_iso,
        // 1 at 1 + e with slope k_iso
        let (xtoe, k, ftoe) = r.toe;
        let e = p.tendon_force_length.strain_at_one_norm_force;
        // (the zero end slopes carry the rounding of the corner
        // construction, scaled by the curve's stiffness)
        let [y, d, _] = c.tendon_force_length(1.0);
        close(&format!("{name}: f_T(1)"), y, 0.0, tol);
        close(&format!("{name}: f_T'(1)"), d, 0.0, tol * k);
        let [y, d, dd] = c.tendon_force_length(xtoe);
        close(&format!("{name}: f_T(toe)"), y, ftoe, tol);
        close(&format!("{name}: f_T'(toe)"), d, k, 1e-12 * k);
        close(&format!("{name}: f_T''(toe)"), dd, 0.0, 1e-6);
        let [y, d, _] = c.tendon_force_length(1.0 + e);
        close(&format!("{name}: f_T(1+e)"), y, 1.0, tol);
        close(&format!("{name}: f_T'(1+e)"), d, k, 1e-12 * k);
        close(
            &format!("{name}: f_T(0.99)"),
            c.tendon_force_length(0.99)[0],
            0.0,
            0.0,
        );
        // force-velocity: 0 at −1, 1 at 0 with the isometric slope, f_max
        // at 1, end slopes as adjusted, linear beyond
        let fv = &p.force_velocity;
        let fmax = fv.max_eccentric_velocity_force_multiplier;
        let [y, d, _] = c.force_velocity(-1.0);
        close(&format!("{name}: f_V(-1)"), y, 0.0, tol);
        close(&format!("{name}: f_V'(-1)"), d, kc, tol);
        let [y, d, _] = c.force_velocity(0.0);
        close(&format!("{name}: f_V(0)"), y, 1.0, tol);
        close(&format!("{name}: f_V'(0)"), d, fv.isometric_slope, 1e-12);
        let [y, d, _] = c.force_velocity(1.0);
        close(&format!("{name}: f_V(1)"), y, fmax, tol);
        close(&format!("{name}: f_V'(1)"), d, ke, tol);
        close(
            &format!("{name}: f_V(-1.5)"),
            c.force_velocity(-1.5)[0],
            -0.5 * kc,
            tol,
        );
        close(
            &format!("{name}: f_V(1.5)"),
            c.force_velocity(1.5)[0],
            fmax + 0.5 * ke,
            tol,
        );
        // near v_max: the mean of the two slopes, and the near slope
        let [y, d, _] = c.force_velocity(-0.9);
        close(
            &format!("{name}: f_V(-0.9)"),
            y,
            0.05 * (fv.concentric_slope_near_vmax + kc),
            tol,
        );
        close(
            &format!("{name}: f_V'(-0.9)"),
            d,
            fv.concentric_slope_near_vmax,
            1e-12,
        );
        let [y, d, _] = c.force_velocity(0.9);
        close(
            &format!("{name}: f_V(0.9)"),
            y,
            fmax - 0.05 * (fv.eccentric_slope_near_vmax + ke),
            tol,
        );
        close(
            &format!("{name}: f_V'(0.9)"),
            d,
            fv.eccentric_slope_near_vmax,
            1e-12,
        );
        // inverse: through (0, −1), (1, 0), (f_max, 1), end slopes 2/near
        let [v, d, _] = c.force_velocity_inverse(0.0);
        close(&format!("{name}: v(0)"), v, -1.0, tol);
        close(
            &format!("{name}: v'(0)"),
            d,
            2.0 / fv.concentric_slope_near_vmax,
            1e-9,
        );
        let [v, d, _] = c.force_velocity_inverse(1.0);
        close(&format!("{name}: v(1)"), v, 0.0, tol);
        close(
            &format!("{name}: v'(1)"),
            d,
            1.0 / fv.isometric_slope,
            1e-12,
        );
        let [v, d, _] = c.force_velocity_inverse(fmax);
        close(&format!("{name}: v(fmax)"), v, 1.0, tol);
        close(
            &format!("{name}: v'(fmax)"),
            d,
            2.0 / fv.eccentric_slope_near_vmax,
            1e-9,
        );
    }
}

// ---------------------------------------------------------------------------
// (b) against the independent Bézier reference
// ---------------------------------------------------------------------------

#[test]
fn against_sampled_bezier_reference() {
    let mut worst = [(0.0f64, 0.0f64, 0.0f64); 5];
    for (name, p) in cases() {
        let c = MillardCurves::new(&p).unwrap();
        let r = reference(&p);
        for (j, ((cname, f), segs)) in curve_fns().into_iter().zip(ref_segs(&r)).enumerate() {
            let reference = Reference::new(segs.clone());
            let (lo, hi) = (reference.lo(), reference.hi());
            let m = 3001;
            for i in 0..m {
                let x = lo + (hi - lo) * i as f64 / (m - 1) as f64;
                let want = reference.eval(x);
                let got = f(&c, x);
                let dy = (got[0] - want[0]).abs();
                let dd = (got[1] - want[1]).abs() / want[1].abs().max(1.0);
                let ddd = (got[2] - want[2]).abs() / want[2].abs().max(1.0);
                assert!(dy <= 1e-9, "{name} {cname} y at {x}: {got:?} vs {want:?}");
                assert!(
                    dd <= 1e-9,
                    "{name} {cname} dy/dx at {x}: {got:?} vs {want:?}"
                );
                assert!(
                    ddd <= 1e-6,
                    "{name} {cname} d2y/dx2 at {x}: {got:?} vs {want:?}"
                );
                worst[j].0 = worst[j].0.max(dy);
                worst[j].1 = worst[j].1.max(dd);
                worst[j].2 = worst[j].2.max(ddd);
            }
        }
    }
    for (j, (cname, _)) in curve_fns().into_iter().enumerate() {
        eprintln!(
            "{cname}: max |y - ref| {:.2e}, max slope error (rel) {:.2e}, max curvature error (rel) {:.2e}",
            worst[j].0, worst[j].1, worst[j].2
        );
    }
}

/// The library's segment joins are the reference's, and the reference
/// evaluator itself is exact at the control points' ends.
#[test]
fn segment_joins_match_reference() {
    for (name, p) in cases() {
        let c = MillardCurves::new(&p).unwrap();
        let r = reference(&p);
        let curves = [
            c.active_force_length_curve(),
            c.force_velocity_curve(),
            c.force_velocity_inverse_curve(),
            c.fiber_force_length_curve(),
            c.tendon_force_length_curve(),
        ];
        for (curve, segs) in curves.into_iter().zip(ref_segs(&r)) {
            let knots = curve.knots();
            assert_eq!(knots.len(), segs.len() + 1, "{name}");
            for (i, s) in segs.iter().enumerate() {
                close(&format!("{name} knot {i}"), knots[i], s.0[0], 1e-14);
            }
            close(
                &format!("{name} last knot"),
                knots[segs.len()],
                segs.last().unwrap().0[5],
                1e-14,
            );
        }
    }
}

// ---------------------------------------------------------------------------
// (c) C2 continuity at the joins
// ---------------------------------------------------------------------------

#[test]
fn c2_continuity_at_joins() {
    let mut worst = 0.0f64;
    let mut worst_exact = 0.0f64;
    for (name, p) in cases() {
        let c = MillardCurves::new(&p).unwrap();
        let r = reference(&p);
        for ((cname, f), segs) in curve_fns().into_iter().zip(ref_segs(&r)) {
            // exact: the reference's left and right limits at every join,
            // and the ends (where the linear extension has zero curvature)
            for w in segs.windows(2) {
                let left = bern_eval(&w[0], 1.0);
                let right = bern_eval(&w[1], 0.0);
                for k in 0..3 {
                    let tol = 1e-12 * left[k].abs().max(1.0);
                    worst_exact =
                        worst_exact.max((left[k] - right[k]).abs() / left[k].abs().max(1.0));
                    assert!(
                        (left[k] - right[k]).abs() <= tol,
                        "{name} {cname} join at {}: derivative {k}: {left:?} vs {right:?}",
                        w[1].0[0]
                    );
                }
                assert!(
                    left[2].abs() < 1e-9,
                    "{name} {cname}: curvature at a join {left:?}"
                );
            }
            let first = bern_eval(&segs[0], 0.0);
            let last = bern_eval(segs.last().unwrap(), 1.0);
            assert!(
                first[2].abs() < 1e-9 && last[2].abs() < 1e-9,
                "{name} {cname}"
            );
            // the library on both sides of every knot, ends included
            let mut xs: Vec<f64> = segs.iter().map(|s| s.0[0]).collect();
            xs.push(segs.last().unwrap().0[5]);
            // the jumps across x ± h must vanish linearly with h (the
            // third derivative is finite on each side but may itself jump,
            // and near the tendon's and the passive curve's feet it is of
            // order 1e6, so a fixed h says little)
            for x in xs {
                let jump = |h: f64| {
                    let (a, b) = (f(&c, x - h), f(&c, x + h));
                    [
                        (a[0] - b[0]).abs(),
                        (a[1] - b[1]).abs(),
                        (a[2] - b[2]).abs(),
                    ]
                };
                let scale = f(&c, x)[1].abs().max(1.0);
                let coarse = jump(1e-6);
                let fine = jump(1e-8);
                for k in 0..3 {
                    assert!(
                        fine[k] <= 0.02 * coarse[k] + 1e-10 * scale,
                        "{name} {cname} derivative {k} at {x}: jump {:.3e} at h = 1e-8, {:.3e} at 1e-6",
                        fine[k],
                        coarse[k]
                    );
                }
                worst = worst.max(fine[2] / coarse[2].max(1e-300));
            }
        }
    }
    eprintln!(
        "largest relative jump of y, dy/dx, d2y/dx2 at a join of the reference: {worst_exact:.2e}"
    );
    eprintln!("largest ratio of the d2y/dx2 jumps across a knot at h = 1e-8 and 1e-6: {worst:.2e}");
}

// ---------------------------------------------------------------------------
// (d) monotonicity
// ---------------------------------------------------------------------------

fn assert_monotone(name: &str, f: impl Fn(f64) -> Eval, lo: f64, hi: f64, increasing: bool) {
    let m = 40_001;
    let mut prev = f64::NEG_INFINITY;
    for i in 0..m {
        let x = lo + (hi - lo) * i as f64 / (m - 1) as f64;
        let [y, d, _] = f(x);
        let (y, d) = if increasing { (y, d) } else { (-y, -d) };
        assert!(
            y >= prev - 1e-15,
            "{name}: not monotone at {x}: {y} after {prev}"
        );
        assert!(d >= -1e-12, "{name}: slope {d} at {x}");
        prev = y;
    }
}

#[test]
fn monotone_curves() {
    for (name, p) in cases() {
        let c = MillardCurves::new(&p).unwrap();
        let fmax = p.force_velocity.max_eccentric_velocity_force_multiplier;
        assert_monotone(
            &format!("{name} passive"),
            |x| c.fiber_force_length(x),
            0.5,
            2.5,
            true,
        );
        assert_monotone(
            &format!("{name} tendon"),
            |x| c.tendon_force_length(x),
            0.9,
            1.2,
            true,
        );
        assert_monotone(
            &format!("{name} fv"),
            |x| c.force_velocity(x),
            -1.5,
            1.5,
            true,
        );
        assert_monotone(
            &format!("{name} fv inverse"),
            |x| c.force_velocity_inverse(x),
            -0.2,
            fmax + 0.2,
            true,
        );
        let a = &p.active_force_length;
        // the active curve rises to the plateau at 1 and falls after it
        assert_monotone(
            &format!("{name} active rising"),
            |x| c.active_force_length(x),
            0.0,
            1.0,
            true,
        );
        assert_monotone(
            &format!("{name} active falling"),
            |x| c.active_force_length(x),
            1.0,
            a.max_norm_active_fiber_length + 0.5,
            false,
        );
    }
}

// ---------------------------------------------------------------------------
// (e) the inverse force-velocity curve inverts the forward one
// ---------------------------------------------------------------------------

/// Exact inverse when the forward slopes at v_max are the halves of the
/// near slopes (undamped elastic model, slopes raised to those halves):
/// the two curves then share their control points, so f_V⁻¹(f_V(v)) = v
/// up to the two root solves, inside and outside [−1, 1].
#[test]
fn inverse_is_exact_when_end_slopes_agree() {
    for p in [undamped(Millard2012::default()), arms(0.0)] {
        let c = MillardCurves::new(&p).unwrap();
        let mut worst = 0.0f64;
        for i in 0..=6000 {
            let v = -1.5 + 3.0 * i as f64 / 6000.0;
            let [f, df, _] = c.force_velocity(v);
            let [w, dw, _] = c.force_velocity_inverse(f);
            worst = worst.max((w - v).abs());
            close(&format!("v({v})"), w, v, 1e-12);
            close(&format!("slopes at {v}"), df * dw, 1.0, 1e-9);
        }
        eprintln!("undamped: max |f_V^-1(f_V(v)) - v| = {worst:.2e}");
    }
}

/// With the damped model's zero slopes at v_max (or any slope at v_max
/// other than half the near slope) the inverse is built from other near
/// points (y_near = 0.05 (k_near + k_at) moves by 0.05 (k_near/2 − k_at)),
/// so the round trip is exact only at v = −1, 0 and 1, the points both
/// curves share. Elsewhere it is off by about that force shift divided by
/// the near slope, 0.025 over most of either branch with the defaults,
/// at most 0.039 (at v = 0.95); it vanishes towards v = 0. The test bound
/// is 0.05.
#[test]
fn inverse_round_trip_damped() {
    for (name, p) in [
        ("default", Millard2012::default()),
        ("sloped", sloped(Millard2012::default())),
        ("sloped undamped", sloped(undamped(Millard2012::default()))),
    ] {
        let c = MillardCurves::new(&p).unwrap();
        for v in [-1.0, 0.0, 1.0] {
            let [w, _, _] = c.force_velocity_inverse(c.force_velocity(v)[0]);
            close(&format!("{name}: round trip at {v}"), w, v, 1e-14);
        }
        let mut worst = 0.0f64;
        let mut worst_mid = 0.0f64;
        for i in 0..=4000 {
            let v = -1.0 + 2.0 * i as f64 / 4000.0;
            let e = (c.force_velocity_inverse(c.force_velocity(v)[0])[0] - v).abs();
            worst = worst.max(e);
            if v.abs() <= 0.5 {
                worst_mid = worst_mid.max(e);
            }
        }
        eprintln!(
            "{name}: max round-trip error over [-1, 1] {worst:.3e}, over [-0.5, 0.5] {worst_mid:.3e}"
        );
        assert!(worst < 0.05, "{name}: {worst}");
    }
}

// ---------------------------------------------------------------------------
// (f) derivatives against central differences
// ---------------------------------------------------------------------------

#[test]
fn derivatives_match_finite_differences() {
    for (name, p) in cases() {
        let c = MillardCurves::new(&p).unwrap();
        let r = reference(&p);
        for ((cname, f), segs) in curve_fns().into_iter().zip(ref_segs(&r)) {
            let (lo, hi) = (segs[0].0[0], segs.last().unwrap().0[5]);
            let span = hi - lo;
            let knots: Vec<f64> = segs.iter().map(|s| s.0[0]).chain([hi]).collect();
            for i in 0..=400 {
                let x = lo - 0.05 * span + 1.1 * span * i as f64 / 400.0;
                let h = 1e-6 * span;
                // the curves are C2, not C3, at their knots: the difference
                // quotient of the slope straddling a knot is off by
                // h·(jump of y''')/4, so curvature is checked away from them
                let near_knot = knots.iter().any(|k| (x - k).abs() < 10.0 * h);
                let [_, d, dd] = f(&c, x);
                let fd1 = (f(&c, x + h)[0] - f(&c, x - h)[0]) / (2.0 * h);
                let fd2 = (f(&c, x + h)[1] - f(&c, x - h)[1]) / (2.0 * h);
                assert!(
                    (fd1 - d).abs() <= 1e-6 * d.abs().max(1.0),
                    "{name} {cname} slope at {x}: {d} vs {fd1}"
                );
                assert!(
                    near_knot
                        || (fd2 - dd).abs()
                            <= 1e-4 * dd.abs().max(1.0) + 1e-6 * d.abs().max(1.0) / span,
                    "{name} {cname} curvature at {x}: {dd} vs {fd2}"
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------
// bad input
// ---------------------------------------------------------------------------

#[test]
fn bad_millard_parameters_are_errors_naming_the_key() {
    let base = Millard2012::default;
    let mut bad: Vec<(Millard2012, &str)> = Vec::new();
    let mut p = base();
    p.active_force_length.transition_norm_fiber_length = 1.2;
    bad.push((p, "active_force_length"));
    let mut p = base();
    p.active_force_length.min_norm_active_fiber_length = f64::NAN;
    bad.push((p, "min_norm_active_fiber_length"));
    let mut p = base();
    p.active_force_length.minimum_value = -0.1;
    bad.push((p, "minimum_value"));
    let mut p = base();
    p.active_force_length.shallow_ascending_slope = 5.0;
    bad.push((p, "shallow_ascending_slope"));
    let mut p = base();
    p.force_velocity.max_eccentric_velocity_force_multiplier = 0.9;
    bad.push((p, "max_eccentric_velocity_force_multiplier"));
    let mut p = base();
    p.force_velocity.isometric_slope = 0.5;
    bad.push((p, "isometric_slope"));
    let mut p = base();
    p.force_velocity.concentric_slope_near_vmax = 0.0;
    bad.push((p, "concentric_slope_near_vmax"));
    let mut p = base();
    p.force_velocity.eccentric_slope_near_vmax = 1e-9;
    bad.push((p, "eccentric_slope_near_vmax"));
    let mut p = base();
    p.force_velocity.eccentric_curviness = 1.5;
    bad.push((p, "eccentric_curviness"));
    let mut p = base();
    p.fiber_force_length.stiffness_at_low_force = Some(0.2);
    bad.push((p, "all be set"));
    let mut p = base();
    p.fiber_force_length.strain_at_one_norm_force = -0.1;
    bad.push((p, "strain_at_one_norm_force"));
    let mut p = arms(0.1);
    p.fiber_force_length.stiffness_at_one_norm_force = Some(1.0);
    bad.push((p, "stiffness_at_one_norm_force"));
    let mut p = arms(0.1);
    p.fiber_force_length.curviness = Some(-0.1);
    bad.push((p, "curviness"));
    let mut p = base();
    p.tendon_force_length.strain_at_one_norm_force = 0.0;
    bad.push((p, "tendon_force_length"));
    let mut p = arms(0.1);
    p.tendon_force_length.norm_force_at_toe_end = Some(1.2);
    bad.push((p, "norm_force_at_toe_end"));
    let mut p = arms(0.1);
    p.tendon_force_length.stiffness_at_one_norm_force = Some(10.0);
    bad.push((p, "stiffness_at_one_norm_force"));
    let mut p = base();
    p.tendon_force_length.curviness = Some(0.5);
    bad.push((p, "all be set"));
    let mut p = base();
    p.fiber_damping = -1.0;
    bad.push((p, "fiber_damping"));
    let mut p = base();
    p.fiber_damping = f64::INFINITY;
    bad.push((p, "fiber_damping"));
    for (p, key) in bad {
        match MillardCurves::new(&p) {
            Ok(_) => panic!("accepted bad parameters (expected an error naming {key})"),
            Err(e) => assert!(e.contains(key), "error `{e}` does not name {key}"),
        }
    }
}

#[test]
fn odd_inputs_do_not_panic() {
    let c = MillardCurves::new(&Millard2012::default()).unwrap();
    let d = DeGrooteCurves::new(&DeGrooteFregly2016::default()).unwrap();
    let curves: [&dyn MuscleCurves; 2] = [&c, &d];
    for m in curves {
        let x = f64::NAN;
        assert!(m.active_force_length(x)[0].is_nan());
        assert!(m.fiber_force_length(x)[0].is_nan());
        assert!(m.force_velocity(x)[0].is_nan());
        assert!(m.force_velocity_inverse(x)[0].is_nan());
        assert!(m.tendon_force_length(x)[0].is_nan());
        for x in [f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300] {
            let _ = m.active_force_length(x);
            let _ = m.fiber_force_length(x);
            let _ = m.force_velocity(x);
            let _ = m.force_velocity_inverse(x);
            let _ = m.tendon_force_length(x);
        }
    }
}

// ---------------------------------------------------------------------------
// (g) De Groote-Fregly 2016
// ---------------------------------------------------------------------------

/// The closed forms, written here from De Groote et al. 2016 with
/// OpenSim's constants.
mod dgf {
    pub const B: [[f64; 4]; 3] = [
        [
            0.8150671134243542,
            1.055033428970575,
            0.162384573599574,
            0.063303448465465,
        ],
        [
            0.433004984392647,
            0.716775413397760,
            -0.029947116970696,
            0.200356847296188,
        ],
        [0.1, 1.0, 0.353553390593274, 0.0],
    ];
    pub fn active(l: f64, scale: f64) -> f64 {
        let x = (l - 1.0) / scale + 1.0;
        B.iter()
            .map(|b| b[0] * (-0.5 * (x - b[1]).powi(2) / (b[2] + b[3] * x).powi(2)).exp())
            .sum()
    }
    pub fn passive(l: f64, e0: f64) -> f64 {
        let o = (4.0 * (0.2 - 1.0) / e0).exp();
        ((4.0 * (l - 1.0) / e0).exp() - o) / (4f64.exp() - o)
    }
    pub fn fv(v: f64) -> f64 {
        let (d1, d2, d3, d4) = (-0.3211346127989808, -8.149, -0.374, 0.8825327733249912);
        let t = d2 * v + d3;
        d1 * (t + (t * t + 1.0).sqrt()).ln() + d4
    }
    pub fn tendon(l: f64, e: f64) -> f64 {
        let kt = (1.2f64 / 0.2).ln() / e;
        0.2 * (kt * (l - 1.0)).exp() - 0.2
    }
}

#[test]
fn degroote_published_points() {
    let p = DeGrooteFregly2016::default();
    let c = DeGrooteCurves::new(&p).unwrap();
    // b11 was adjusted (OpenSim) so that f_L(1) = 1; the fit leaves 1e-6
    let [y, _, _] = c.active_force_length(1.0);
    close("f_L(1)", y, 1.0, 1e-6);
    let e0 = p.passive_fiber_strain_at_one_norm_force;
    close(
        "f_PE(1 + e0)",
        c.fiber_force_length(1.0 + e0)[0],
        1.0,
        1e-14,
    );
    close("f_PE(0.2)", c.fiber_force_length(0.2)[0], 0.0, 1e-16);
    let e = p.tendon_strain_at_one_norm_force;
    close("f_T(1)", c.tendon_force_length(1.0)[0], 0.0, 1e-16);
    close("f_T(1 + e)", c.tendon_force_length(1.0 + e)[0], 1.0, 1e-14);
    close("f_V(0)", c.force_velocity(0.0)[0], 1.0, 1e-12);
    close("f_V(-1)", c.force_velocity(-1.0)[0], 0.0, 1e-12);
    // OpenSim's own check: f_V(1) = 1.794 to 1e-3
    close("f_V(1)", c.force_velocity(1.0)[0], 1.794, 1.794e-3);
    // the closed forms and their derivatives at many points
    for scale in [1.0, 0.7, 1.3] {
        let q = DeGrooteFregly2016 {
            active_force_width_scale: scale,
            ..p.clone()
        };
        let c = DeGrooteCurves::new(&q).unwrap();
        for i in 0..=320 {
            let l = 0.2 + 1.6 * i as f64 / 320.0;
            let h = 1e-6;
            let [y, d, dd] = c.active_force_length(l);
            close("f_L", y, dgf::active(l, scale), 1e-15);
            let fd1 = (dgf::active(l + h, scale) - dgf::active(l - h, scale)) / (2.0 * h);
            let h2 = 2e-5;
            let fd2 =
                (dgf::active(l + h2, scale) - 2.0 * y + dgf::active(l - h2, scale)) / (h2 * h2);
            close(&format!("f_L' at {l}"), d, fd1, 1e-8);
            close(&format!("f_L'' at {l}"), dd, fd2, 2e-5 * dd.abs().max(1.0));
            let [y, d, dd] = c.fiber_force_length(l);
            close("f_PE", y, dgf::passive(l, e0), 1e-14);
            let fd1 = (dgf::passive(l + h, e0) - dgf::passive(l - h, e0)) / (2.0 * h);
            let fd2 = (dgf::passive(l + h2, e0) - 2.0 * y + dgf::passive(l - h2, e0)) / (h2 * h2);
            close("f_PE'", d, fd1, 1e-7 * d.abs().max(1.0));
            close("f_PE''", dd, fd2, 2e-5 * dd.abs().max(1.0));
        }
    }
    for i in 0..=400 {
        let v = -1.2 + 2.4 * i as f64 / 400.0;
        let h = 1e-5;
        let [y, d, dd] = c.force_velocity(v);
        close("f_V", y, dgf::fv(v), 1e-14);
        close(
            "f_V'",
            d,
            (dgf::fv(v + h) - dgf::fv(v - h)) / (2.0 * h),
            1e-7,
        );
        let h2 = 1e-4;
        close(
            "f_V''",
            dd,
            (dgf::fv(v + h2) - 2.0 * y + dgf::fv(v - h2)) / (h2 * h2),
            1e-5 * dd.abs().max(1.0),
        );
        // the inverse round trip
        let [w, dw, ddw] = c.force_velocity_inverse(y);
        close(&format!("f_V^-1(f_V({v}))"), w, v, 1e-12);
        close("inverse slope", dw * d, 1.0, 1e-12);
        // second derivative of an inverse: −f''/f'^3
        close(
            "inverse curvature",
            ddw,
            -dd / d.powi(3),
            1e-9 * ddw.abs().max(1.0),
        );
    }
    for i in 0..=200 {
        let l = 0.98 + 0.1 * i as f64 / 200.0;
        let [y, d, dd] = c.tendon_force_length(l);
        close("f_T", y, dgf::tendon(l, e), 1e-13);
        let h = 1e-6;
        close(
            "f_T'",
            d,
            (dgf::tendon(l + h, e) - dgf::tendon(l - h, e)) / (2.0 * h),
            1e-6 * d,
        );
        let kt = (6.0f64).ln() / e;
        close("f_T''", dd, kt * d, 1e-12 * dd);
        let [m, dm, ddm] = c.tendon_force_length_inverse(y).unwrap();
        close(&format!("f_T^-1(f_T({l}))"), m, l, 1e-12);
        close("tendon inverse slope", dm * d, 1.0, 1e-12);
        close(
            "tendon inverse curvature",
            ddm,
            -dd / d.powi(3),
            1e-9 * ddm.abs(),
        );
    }
}

#[test]
fn degroote_options_and_errors() {
    let p = DeGrooteFregly2016 {
        ignore_passive_fiber_force: true,
        ..DeGrooteFregly2016::default()
    };
    let c = DeGrooteCurves::new(&p).unwrap();
    assert_eq!(c.fiber_force_length(1.5), [0.0; 3]);
    // the paper's tendon constants: still 1 at 1 + ε, below 0 at slack
    let q = DeGrooteFregly2016::default();
    let c = DeGrooteCurves::with_published_tendon(&q).unwrap();
    let e = q.tendon_strain_at_one_norm_force;
    close(
        "published f_T(1 + e)",
        c.tendon_force_length(1.0 + e)[0],
        1.0,
        1e-14,
    );
    let kt = (1.25f64 / 0.2).ln() / (1.0 + e - 0.995);
    close("published k_T", c.tendon_stiffness_parameter(), kt, 1e-12);
    let f1 = 0.2 * (kt * 0.005).exp() - 0.25;
    close("published f_T(1)", c.tendon_force_length(1.0)[0], f1, 1e-15);
    assert!(f1 < 0.0);
    // inverse tendon below the asymptote is an error, not NaN
    let c = DeGrooteCurves::new(&q).unwrap();
    assert!(c.tendon_force_length_inverse(-0.3).is_err());
    assert!(c.tendon_force_length_inverse(f64::NAN).is_err());
    for (mut p, key) in [
        (
            DeGrooteFregly2016::default(),
            "passive_fiber_strain_at_one_norm_force",
        ),
        (
            DeGrooteFregly2016::default(),
            "tendon_strain_at_one_norm_force",
        ),
        (DeGrooteFregly2016::default(), "active_force_width_scale"),
    ] {
        match key {
            "passive_fiber_strain_at_one_norm_force" => {
                p.passive_fiber_strain_at_one_norm_force = 0.0
            }
            "tendon_strain_at_one_norm_force" => p.tendon_strain_at_one_norm_force = f64::NAN,
            _ => p.active_force_width_scale = -1.0,
        }
        let e = DeGrooteCurves::new(&p).unwrap_err();
        assert!(e.contains(key), "{e}");
    }
}
