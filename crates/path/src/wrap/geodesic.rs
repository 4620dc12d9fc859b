//! Geodesics on implicit surfaces and the wrap over a smooth obstacle.
//!
//! # Geodesic
//!
//! A unit-speed curve `x(s)` on `F(x) = 0` with tangent `t = x'` is a
//! geodesic when its acceleration is normal to the surface. Differentiating
//! `∇F·t = 0` once more gives the acceleration:
//! ```text
//! x' = t,   t' = −κ n,   n = ∇F/|∇F|,   κ = tᵀ H t / |∇F|     (H = ∇²F)
//! ```
//! `κ` is the normal curvature along `t` [1/m] (positive where the surface
//! bends away from the curve, e.g. `1/r` on a sphere of radius `r`). Along
//! the curve, the parallel unit binormal `β = n × t` carries the scalar
//! Jacobi fields `J` (the sideways spreading of neighbouring geodesics,
//! [`Geodesic::jacobi`]):
//! ```text
//! J'' + K J = 0,   K = κ κ_β − τ²,   κ_β = βᵀHβ/|∇F|,   τ = tᵀHβ/|∇F|
//! ```
//! with `K` the Gaussian curvature [1/m²]: `J_A(0) = 1, J_A'(0) = 0` (a
//! sideways shift of the start) and `J_B(0) = 0, J_B'(0) = 1` [m] (a
//! rotation of the start direction). A zero of `J_B` on `(0, ℓ]` is a
//! conjugate point: past it the geodesic is no longer the shortest curve
//! between its ends.
//!
//! The state (x, t, J_A, J_A', J_B, J_B', ∫|κ| ds) is integrated by
//! Gragg–Bulirsch–Stoer extrapolation of the modified midpoint rule
//! (substeps 2, 4, …, 12: up to order 12, stopping at the first of the
//! 3rd to 6th extrapolations whose error estimate meets the tolerance) on
//! steps of
//! `min(size, 0.8/κ̄)`, `κ̄ = ‖H‖_F/|∇F|` a bound of the principal
//! curvatures at the step's start, the last step ending exactly at `ℓ` (so
//! the end moves continuously with `ℓ`). A step whose error estimate (the
//! last two extrapolations; position relative to `size`, and tangent)
//! exceeds 1e-12 (or the rounding of the coordinates, for obstacles far
//! from their origin) is halved, recursively: this also localises the
//! seams of surfaces that are only C¹ (the capsule's, where the curvature
//! jumps). After every step the point is projected back onto `F = 0`
//! (Newton along ∇F) and the tangent onto the tangent plane (and
//! renormalised). Measured errors: 1e-14 of the radius per radian on a
//! sphere; 1e-13 of the size over 5 sizes on a torus and an ellipsoid with
//! axes 10:4:2.
//!
//! # Wrap
//!
//! The path `a → P → (geodesic of length ℓ) → Q → b` is a shortest path
//! outside the obstacle when the straight parts continue the geodesic at
//! both ends. With `e_a = (P − a)/|P − a|`, `e_b = (b − Q)/|b − Q|` and the
//! frames `(t, n, β)` at `P` (index 0) and `Q` (index 1), the four
//! conditions (Scholz et al. 2015) are the residual angles [rad]
//! ```text
//! r = (atan2(e_a·n₀, e_a·t₀), atan2(e_a·β₀, e_a·t₀),
//!      atan2(e_b·n₁, e_b·t₁), atan2(e_b·β₁, e_b·t₁)) = 0
//! ```
//! (the atan2 form, unlike the plain components, is not zero for a
//! straight part pointing backwards, `e = −t`), in the four unknowns of the
//! geodesic: the start point `P` (2 dof on the surface), the start
//! direction `t₀` (1) and the length `ℓ` (1). Newton's method works on the
//! four natural geodesic variations
//! ```text
//! δ₁ slide along itself:  dP = t₀,  dt₀ = t₀',  dQ = t₁,  dt₁ = t₁'  (ℓ fixed)
//! δ₂ shift sideways:      dP = β₀,  dQ = J_A(ℓ) β₁,  D t₁ = J_A'(ℓ) β₁
//! δ₃ turn the start:      dt₀ = β₀, dQ = J_B(ℓ) β₁,  D t₁ = J_B'(ℓ) β₁
//! δ₄ lengthen:            dQ = t₁,  dt₁ = t₁',  dℓ = 1
//! ```
//! whose effect on `r` is exact to first order: the Jacobian is analytic,
//! from the Jacobi fields, the shape operator `dn = (I − nnᵀ) H dx/|∇F|`
//! (`D` is the tangential part of `dt`; its normal part follows from
//! `t·n = 0`: `n·dt = −tᵀH dx/|∇F|`) and `dβ = dn × t + n × dt`. A step is
//! applied as `P ← proj(P + δ₁t₀ + δ₂β₀)`, `t₀ ←` the start direction
//! turned by `δ₃` about `n₀` and projected onto the new tangent plane,
//! `ℓ ← ℓ + δ₄`. Converged when `|r|∞ ≤ 1e-12` rad (or the rounding of the
//! coordinates); as the length is stationary, it is then exact to far
//! below the integration error. Newton converges quadratically: 2 steps
//! from a warm start 10 µm away, 2–5 from a good cold guess.
//!
//! Safeguards, so that Newton neither wanders off nor stops on a longer
//! path than necessary:
//! * a trust region (each step at most `size` in the shifts and
//!   lengthening, 0.5 rad in the turn) and a backtracking line search on
//!   `|r|²`; a start whose residual has not halved in 4 iterations is
//!   given up (Newton converges quadratically near a regular solution: it
//!   is wandering), and so is a double contact whose residual, below
//!   1e-4, fell by less than 10× in 2 iterations (linear convergence,
//!   towards a degenerate solution with a vanishing contact, which would
//!   be refused);
//! * a converged solution is accepted only if the geodesic has no
//!   conjugate point and the whole path is a local minimum of length for
//!   sideways variations: the Jacobi field of the whole path from `a`
//!   (`J(a) = 0, J'(a) = 1`: `J = |P − a| J_A + J_B` on the surface, linear
//!   along the straight parts) stays positive up to `Q` and does not become
//!   negative at `b` (a path over a wide side, which the cable would slide
//!   off, fails this). Skipped with a side hint, which holds the path on a
//!   side whether or not it would stay there freely;
//! * the cable must press on the surface, `κ ≥ 0` along the geodesic, and
//!   the straight parts must not re-enter the obstacle (sampled every
//!   size/4 with golden-section refinement): otherwise the shortest path
//!   touches the obstacle more than once (see *Two contacts*);
//! * the front ends may give several guesses: every one is solved from
//!   cold and the shortest accepted solution kept. A warm solution stands
//!   for the cold starts it lies near (within 2·size, plus half the guessed
//!   length; so a warm start cannot carry the path to another side of the
//!   obstacle); the starts it is not near are still solved and the shortest
//!   kept, as cold. (If two different local minima lie within that
//!   distance of one start, warm and cold can pick different ones; that
//!   needs two solutions within a few sizes of each other.)
//!
//! # Two contacts
//!
//! [`wrap_implicit_double`]: `a → P₁ → (ℓ₁) → Q₁ → P₂ → (ℓ₂) → Q₂ → b`,
//! all three straight parts tangent. Contact 1 has the residuals above with
//! `b` replaced by `P₂`, contact 2 with `a` replaced by `Q₁`: 8 residual
//! angles in the 8 unknowns of both geodesics. The Jacobian is block
//! diagonal (the single-contact blocks) plus the coupling through the
//! middle straight part: contact 1's exit residuals move with `dP₂` of
//! contact 2's variations, contact 2's enter residuals with `dQ₁` of
//! contact 1's (the residuals' gradients with respect to the far ends are
//! analytic, `de = ∓(I − e eᵀ) dx / l`). Trust region and line search per
//! contact as above. Accepted only if both lengths are positive (at zero
//! the path is a single contact whose straight part just touches, which
//! the single-contact solver accepts: the length is C¹ through the
//! change), all straight parts point forwards and stay outside, `κ ≥ 0` on
//! both geodesics and (without a hint) the sideways Jacobi field of the
//! whole path from `a`, carried through both geodesics and the middle
//! straight part, stays positive up to `Q₂` and is not negative at `b`.
//! Always solved from cold (a warm start holds one contact).

use super::{End, WarmStart, Wrap, WrapError, WrapQuery};
use crate::shape::ImplicitSurface;
use digitus_math::{Mat3, Real, Vec3};
use nalgebra::{Matrix4, Vector4};

/// Length of the ODE state: x (3), t (3), J_A, J_A', J_B, J_B', turning.
const N: usize = 11;
type State = [Real; N];

/// Modified-midpoint substep counts of one extrapolation step.
const SEQ: [usize; 6] = [2, 4, 6, 8, 10, 12];
/// Fewest extrapolation stages of one step (the error estimate compares
/// the last two).
const MIN_STAGES: usize = 3;
/// Error tolerance of one macro step (position / size and tangent).
const STEP_TOL: Real = 1e-12;
/// Longest macro step, in units of `size`.
const MAX_STEP: Real = 1.0;
/// Macro step times the local curvature bound `‖H‖_F/|∇F|`.
const STEP_CURVATURE: Real = 0.8;
/// Deepest halving of a macro step.
const MAX_DEPTH: u32 = 44;
/// Most extrapolation steps of one geodesic (a budget against surfaces on
/// which the error estimate never falls below the tolerance).
const MAX_STEPS: usize = 20_000;
/// Convergence tolerance of the four direction residuals [rad].
const RESIDUAL_TOL: Real = 1e-12;
/// Newton iterations before giving up (per attempt).
const MAX_ITERATIONS: usize = 40;
/// Trust region: largest shift or lengthening per step, in units of `size`.
const MAX_SHIFT: Real = 1.0;
/// Trust region: largest turn of the start direction per step [rad].
const MAX_TURN: Real = 0.5;
/// Solutions whose lengths differ by at most this (times `size`) are
/// equally short: a side preference decides between them.
const TIE: Real = 1e-9;
/// An endpoint closer than this (times `size`) to the surface counts as on
/// it (and is reported as inside: the straight part has no direction).
const ON_SURFACE: Real = 1e-9;

/// The end of a geodesic shot from a start point and direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Geodesic {
    /// Start point on the surface [m].
    pub start: Vec3,
    /// Unit tangent at the start.
    pub start_tangent: Vec3,
    /// End point [m].
    pub end: Vec3,
    /// Unit tangent at the end.
    pub end_tangent: Vec3,
    /// Signed length ℓ [m] (negative: shot backwards).
    pub length: Real,
    /// Total turning of the tangent, `∫₀^ℓ |t'| ds = ∫ |κ| ds` [rad].
    pub turning: Real,
    /// Jacobi fields at the end: `[J_A, J_A' [1/m], J_B [m], J_B']` with
    /// `J_A(0) = 1, J_A'(0) = 0, J_B(0) = 0, J_B'(0) = 1`.
    pub jacobi: [Real; 4],
    /// Whether `J_B` changes sign on `(0, ℓ]` (a conjugate point: the
    /// geodesic is not locally shortest).
    pub conjugate: bool,
    /// Smallest normal curvature `κ` [1/m] seen along it (at the ends of
    /// the integration steps).
    pub min_curvature: Real,
}

/// Shoot the geodesic from `start` (projected onto the surface) in the
/// direction `tangent` (projected onto the tangent plane and normalised)
/// for the signed arc length `length` [m]. `size` [m] sets the step length
/// and tolerances (a curvature radius of the surface, e.g. the smallest
/// semi-axis or the tube radius).
pub fn shoot<S: ImplicitSurface>(
    surface: &S,
    size: Real,
    start: &Vec3,
    tangent: &Vec3,
    length: Real,
) -> Result<Geodesic, WrapError> {
    let p = project(surface, start, size).ok_or(not_converged(0, Real::INFINITY))?;
    let t = tangent_at(surface, &p, tangent).ok_or(not_converged(0, Real::INFINITY))?;
    integrate(surface, size, &p, &t, length)
}

/// Points of the geodesic of [`shoot`], `count + 1` of them equally spaced
/// in arc length from the start to the end (for drawing the path).
pub fn trace<S: ImplicitSurface>(
    surface: &S,
    size: Real,
    start: &Vec3,
    tangent: &Vec3,
    length: Real,
    count: usize,
) -> Result<Vec<Vec3>, WrapError> {
    let count = count.max(1);
    let mut p = project(surface, start, size).ok_or(not_converged(0, Real::INFINITY))?;
    let mut t = tangent_at(surface, &p, tangent).ok_or(not_converged(0, Real::INFINITY))?;
    let mut out = Vec::with_capacity(count + 1);
    out.push(p);
    for _ in 0..count {
        let g = integrate(surface, size, &p, &t, length / count as Real)?;
        p = g.end;
        t = g.end_tangent;
        out.push(p);
    }
    Ok(out)
}

/// The shortest path `a → enter → geodesic → exit → b` over a smooth
/// obstacle `surface` (negative inside), both straight parts tangent to it.
///
/// Assumes contact: the caller has decided that the segment a–b penetrates
/// the obstacle. `size` [m] is the obstacle's smallest curvature radius
/// scale (tolerances and steps are relative to it). `guess` is an
/// approximate `(enter, exit)` pair (e.g. from a sphere or cylinder that
/// approximates the obstacle) and fixes the side the path takes; without
/// it the solver starts from the surface point nearest the deepest point
/// of the segment, with a geodesic of zero length (enough for shallow
/// penetrations of convex shapes). `q.hint` only tells whether the path is
/// held on a side (each shape turns the hint into the guess): with a hint
/// the stability checks of the module doc are skipped, without one the
/// path must be a free local minimum. A warm start (`q.warm` in contact) starts
/// Newton at the previous solution; the answer is the same as without it,
/// to the solver tolerance (residual angles below 1e-12 rad).
///
/// Result: `surface_length = ℓ` [m]; `wrap_angle = ∫|t'| ds` [rad], the
/// total turning of the tangent along the geodesic (for a plane geodesic on
/// a convex surface, e.g. a great circle, the angle between the incoming
/// and outgoing straight parts; larger on a twisted one); `iterations` =
/// Newton steps (all attempts); `warm.enter = P`, `warm.exit = Q`,
/// `warm.params = [t₀ₓ, t₀ᵧ, t₀_z, ℓ]` (the start direction and the
/// length). A converged solution of zero length (within 1e-9·size:
/// touchdown) is returned as the straight path.
///
/// Errors: [`WrapError::EndpointInside`] if `a` or `b` is inside or on the
/// surface (closer than 1e-9·size); [`WrapError::NotConverged`] if Newton
/// does not reach the tolerance or its solution fails the checks: a
/// straight part pointing backwards, an unstable path (a conjugate point,
/// or a sideways Jacobi field vanishing before `b`), negative normal
/// curvature `κ < 0` somewhere on the geodesic (a taut path would lift off
/// there: the shortest path touches the obstacle more than once) or a
/// straight part re-entering the obstacle (also a second contact: see
/// [`wrap_implicit_double`]);
/// [`WrapError::NonFinite`] for non-finite input.
pub fn wrap_implicit<S: ImplicitSurface>(
    surface: &S,
    size: Real,
    q: &WrapQuery,
    guess: Option<(Vec3, Vec3)>,
) -> Result<Wrap, WrapError> {
    wrap_implicit_checked(surface, size, q, &[guess], &|_| true)
}

/// [`wrap_implicit`] from several starting guesses (`None`: the surface
/// point nearest the segment's deepest point), with an extra acceptance
/// test of the solution (e.g. that a path through a torus threads its
/// hole). Cold: every guess is solved and the shortest accepted solution
/// kept. Warm: if the warm solution passes the checks and lies near some of
/// the cold starts, it stands for them; the other starts are still solved
/// and the shortest kept (so the answer is the cold one); if it lies near
/// none, the cold solve follows.
pub(crate) fn wrap_implicit_checked<S: ImplicitSurface>(
    surface: &S,
    size: Real,
    q: &WrapQuery,
    guesses: &[Option<(Vec3, Vec3)>],
    check: &dyn Fn(&Wrap) -> bool,
) -> Result<Wrap, WrapError> {
    wrap_implicit_collect(surface, size, q, guesses, check, None, &mut Vec::new())
}

/// [`wrap_implicit_checked`] with a side preference `prefer` (a point in
/// the obstacle frame) among equally short solutions (lengths within
/// 1e-9·size: the one whose `enter + exit` lies further towards it), also
/// collecting into `reentering` the
/// `(enter, exit)` of every converged solution from a cold start that was
/// refused only because a straight part re-enters the obstacle (the single
/// contact of a path that touches it twice: the starting split for
/// [`wrap_implicit_double`]).
pub(crate) fn wrap_implicit_collect<S: ImplicitSurface>(
    surface: &S,
    size: Real,
    q: &WrapQuery,
    guesses: &[Option<(Vec3, Vec3)>],
    check: &dyn Fn(&Wrap) -> bool,
    prefer: Option<&Vec3>,
    reentering: &mut Vec<(Vec3, Vec3)>,
) -> Result<Wrap, WrapError> {
    let guess_points: Vec<Vec3> = guesses
        .iter()
        .flatten()
        .flat_map(|(p, r)| [*p, *r])
        .collect();
    let problem = Problem::checked(surface, size, q, &guess_points)?;
    let starts: Vec<Config> = guesses
        .iter()
        .filter_map(|g| match g {
            Some((p, r)) => problem.start_guess(p, r),
            None => problem.start_segment(),
        })
        .collect();
    solve_starts(&problem, q, starts, check, prefer, reentering)
}

/// [`wrap_implicit_collect`] from starting geodesics `(start point,
/// unit start direction, length)` instead of guessed contact points (a
/// front end that has traced the geodesic, e.g. through a torus's neck).
pub(crate) fn wrap_implicit_geodesics<S: ImplicitSurface>(
    surface: &S,
    size: Real,
    q: &WrapQuery,
    geodesics: &[(Vec3, Vec3, Real)],
    check: &dyn Fn(&Wrap) -> bool,
    reentering: &mut Vec<(Vec3, Vec3)>,
) -> Result<Wrap, WrapError> {
    let points: Vec<Vec3> = geodesics.iter().flat_map(|g| [g.0, g.1]).collect();
    let problem = Problem::checked(surface, size, q, &points)?;
    let starts: Vec<Config> = geodesics
        .iter()
        .filter(|g| g.2.is_finite())
        .filter_map(|(p, t, len)| {
            let p = project(surface, p, size)?;
            let t = tangent_at(surface, &p, t)?;
            Some(Config { p, t, len: *len })
        })
        .collect();
    solve_starts(&problem, q, starts, check, None, reentering)
}

/// Solve from every start (after the warm start, which stands for the
/// starts it lies near) and keep the shortest accepted solution.
fn solve_starts<S: ImplicitSurface>(
    problem: &Problem<'_, S>,
    q: &WrapQuery,
    starts: Vec<Config>,
    check: &dyn Fn(&Wrap) -> bool,
    prefer: Option<&Vec3>,
    reentering: &mut Vec<(Vec3, Vec3)>,
) -> Result<Wrap, WrapError> {
    let size = problem.size;
    let mut iterations = 0;

    // solve from one start, with the checks
    let attempt = |start: Config, iterations: &mut usize| {
        problem.solve(start, iterations).and_then(|s| {
            let w = problem.finish(&s, *iterations)?;
            if check(&w) {
                Ok(w)
            } else {
                Err(not_converged(
                    *iterations,
                    s.eval.r.amax().max(RESIDUAL_TOL),
                ))
            }
        })
    };
    // shorter; or as short (within TIE·size) and further towards `prefer`
    let shorter = |w: &Wrap, than: &Option<Wrap>| {
        than.as_ref().is_none_or(|b| {
            let (lw, lb) = (w.length(&q.a, &q.b), b.length(&q.a, &q.b));
            match prefer {
                Some(h) if (lw - lb).abs() <= TIE * size => {
                    h.dot(&(w.enter + w.exit)) > h.dot(&(b.enter + b.exit))
                }
                _ => lw < lb,
            }
        })
    };
    let mut best: Option<Wrap> = None;
    let mut pending: Vec<Config> = starts;
    let warm = q
        .warm
        .filter(|w| w.in_contact)
        .and_then(|w| problem.start_warm(w));
    if let Some(start) = warm {
        if let Ok(sol) = attempt(start, &mut iterations) {
            if pending.iter().any(|c| problem.near_start(&sol, c)) {
                // the starts near the warm solution are taken to lead to it;
                // the others are still solved, as a cold solve would
                pending.retain(|c| !problem.near_start(&sol, c));
                best = Some(sol);
            }
        }
    }
    let mut error = not_converged(iterations, Real::INFINITY);
    for start in pending {
        let solved = problem.solve(start, &mut iterations);
        if let Ok(s) = &solved {
            let e = &s.eval;
            if e.cfg.len > ON_SURFACE * size
                && !(problem.clear(&q.a, &e.cfg.p) && problem.clear(&e.geo.end, &q.b))
            {
                reentering.push((e.cfg.p, e.geo.end));
                error = not_converged(iterations, e.r.amax().max(RESIDUAL_TOL));
                continue;
            }
        }
        let result = solved.and_then(|s| {
            let w = problem.finish(&s, iterations)?;
            if check(&w) {
                Ok(w)
            } else {
                Err(not_converged(iterations, s.eval.r.amax().max(RESIDUAL_TOL)))
            }
        });
        match result {
            Ok(w) => {
                if shorter(&w, &best) {
                    best = Some(w);
                }
            }
            Err(e) => error = e,
        }
    }
    match best {
        Some(mut w) => {
            w.iterations = iterations;
            Ok(w)
        }
        None => Err(match error {
            WrapError::NotConverged { residual, .. } => not_converged(iterations, residual),
            e => e,
        }),
    }
}

/// Iterations over which Newton's progress is judged.
const STALL_SPAN: usize = 4;
/// Newton has stalled when its residual fell by less than this factor over
/// the last [`STALL_SPAN`] iterations.
const STALL_FACTOR: Real = 0.5;

/// Record the residual of iteration `k` and tell whether Newton has
/// stalled: with an exact Jacobian it converges quadratically near a
/// regular solution, so a start whose residual has not halved in
/// [`STALL_SPAN`] iterations is wandering far from one (or creeping
/// towards a degenerate one) and is given up.
fn stalled(history: &mut [Real; STALL_SPAN], k: usize, res: Real) -> bool {
    let before = history[k % STALL_SPAN];
    history[k % STALL_SPAN] = res;
    k >= STALL_SPAN && res > STALL_FACTOR * before
}

/// Below this residual [rad] a double contact's Newton iteration should
/// converge fast.
const CREEP_BELOW: Real = 1e-4;

/// Whether a double contact's Newton iteration creeps (its residual,
/// already small, fell by less than 10× over the last two iterations):
/// linear convergence, the mark of a degenerate solution (one contact's
/// length or the middle straight part vanishing), which would be refused.
/// `history` has been updated by [`stalled`] for iteration `k`.
fn creeping(history: &[Real; STALL_SPAN], k: usize, res: Real) -> bool {
    let two_back = history[(k + STALL_SPAN - 2) % STALL_SPAN];
    k >= 2 && res < CREEP_BELOW && res > 0.1 * two_back
}

fn not_converged(iterations: usize, residual: Real) -> WrapError {
    WrapError::NotConverged {
        iterations,
        residual,
    }
}

/// First-order signed distance `F/|∇F|` [m], or `F` itself where the
/// gradient vanishes.
fn signed_distance<S: ImplicitSurface>(surface: &S, x: &Vec3) -> Real {
    let f = surface.value(x);
    let g = surface.gradient(x).norm();
    if g > 0.0 { f / g } else { f }
}

/// The global minimum `(u, f(u))` of `f` on `[0, 1]`: `samples + 1` equally
/// spaced samples, then golden-section refinement of every sampled local
/// minimum within its neighbouring samples (for functions that are not
/// convex, such as the distance of a line to a torus's ring).
pub(crate) fn min_along(f: &dyn Fn(Real) -> Real, samples: usize) -> (Real, Real) {
    let n = samples.max(2);
    let h = 1.0 / n as Real;
    let v: Vec<Real> = (0..=n).map(|k| f(k as Real * h)).collect();
    let mut best = (0.0, Real::INFINITY);
    for k in 0..=n {
        let left = if k > 0 { v[k - 1] } else { Real::INFINITY };
        let right = if k < n { v[k + 1] } else { Real::INFINITY };
        // a local minimum (the first sample of a plateau)
        if !(v[k] < left && v[k] <= right) {
            continue;
        }
        let (mut lo, mut hi) = (
            ((k as Real) - 1.0).max(0.0) * h,
            ((k as Real) + 1.0).min(n as Real) * h,
        );
        let gr = 0.5 * (5.0_f64.sqrt() - 1.0);
        let (mut m1, mut m2) = (hi - gr * (hi - lo), lo + gr * (hi - lo));
        let (mut f1, mut f2) = (f(m1), f(m2));
        for _ in 0..80 {
            if f1 < f2 {
                hi = m2;
                m2 = m1;
                f2 = f1;
                m1 = hi - gr * (hi - lo);
                f1 = f(m1);
            } else {
                lo = m1;
                m1 = m2;
                f1 = f2;
                m2 = lo + gr * (hi - lo);
                f2 = f(m2);
            }
            if hi - lo < 1e-14 {
                break;
            }
        }
        for (u, fu) in [(k as Real * h, v[k]), (m1, f1), (m2, f2)] {
            if fu < best.1 {
                best = (u, fu);
            }
        }
    }
    best
}

/// Closest-point-like projection onto `F = 0`: Newton along the gradient,
/// `x ← x − F ∇F/|∇F|²` (steps limited to `size`), until the step is below
/// 1e-15·size (or the rounding of the coordinates).
pub(crate) fn project<S: ImplicitSurface>(surface: &S, x: &Vec3, size: Real) -> Option<Vec3> {
    let mut x = *x;
    for _ in 0..60 {
        let f = surface.value(&x);
        let g = surface.gradient(&x);
        let g2 = g.norm_squared();
        if !(g2 > 0.0 && f.is_finite()) {
            return None;
        }
        let mut step = g * (f / g2);
        let s = step.norm();
        if s > size {
            step *= size / s;
        }
        x -= step;
        if s <= 1e-15 * size + 4.0 * Real::EPSILON * x.amax() {
            return Some(x);
        }
    }
    (signed_distance(surface, &x).abs() < 1e-12 * size + 64.0 * Real::EPSILON * x.amax())
        .then_some(x)
}

/// `v` projected onto the tangent plane at `p` and normalised.
fn tangent_at<S: ImplicitSurface>(surface: &S, p: &Vec3, v: &Vec3) -> Option<Vec3> {
    let n = surface.gradient(p).try_normalize(0.0)?;
    (v - n * n.dot(v)).try_normalize(1e-300)
}

fn vec(y: &State, i: usize) -> Vec3 {
    Vec3::new(y[i], y[i + 1], y[i + 2])
}

/// Normal curvature `κ = tᵀHt/|∇F|` [1/m] at `x` along `t`.
fn normal_curvature<S: ImplicitSurface>(surface: &S, x: &Vec3, t: &Vec3) -> Real {
    t.dot(&(surface.hessian(x) * t)) / surface.gradient(x).norm()
}

/// Right-hand side of the geodesic, Jacobi and turning equations.
fn rhs<S: ImplicitSurface>(surface: &S, y: &State) -> State {
    let x = vec(y, 0);
    let t = vec(y, 3);
    let g = surface.gradient(&x);
    let h = surface.hessian(&x);
    let gn = g.norm();
    let n = g / gn;
    let kappa = t.dot(&(h * t)) / gn;
    let beta = n.cross(&t);
    let hb = h * beta;
    let gauss = (kappa * beta.dot(&hb) - t.dot(&hb).powi(2) / gn) / gn;
    let a = n * -kappa;
    [
        t.x,
        t.y,
        t.z,
        a.x,
        a.y,
        a.z,
        y[7],
        -gauss * y[6],
        y[9],
        -gauss * y[8],
        kappa.abs(),
    ]
}

fn axpy(y: &State, h: Real, f: &State) -> State {
    let mut out = *y;
    for i in 0..N {
        out[i] += h * f[i];
    }
    out
}

/// One Gragg–Bulirsch–Stoer step of length `h` from `y0` (with `f0 =
/// rhs(y0)`): the extrapolated state and its error estimate (position /
/// size and tangent, max norm).
fn gbs_step<S: ImplicitSurface>(
    surface: &S,
    y0: &State,
    f0: &State,
    h: Real,
    size: Real,
    tol: Real,
) -> (State, Real) {
    let mut rows: [State; SEQ.len()] = [[0.0; N]; SEQ.len()];
    for (j, &m) in SEQ.iter().enumerate() {
        let hs = h / m as Real;
        let mut z0 = *y0;
        let mut z1 = axpy(y0, hs, f0);
        for _ in 1..m {
            let f = rhs(surface, &z1);
            let z2 = axpy(&z0, 2.0 * hs, &f);
            z0 = z1;
            z1 = z2;
        }
        let f = rhs(surface, &z1);
        let mut t = [0.0; N];
        for i in 0..N {
            t[i] = 0.5 * (z1[i] + z0[i] + hs * f[i]);
        }
        // Neville: rows[k] holds T_{j-1,k}; build T_{j,k} in place
        let mut prev = rows[0];
        rows[0] = t;
        for k in 1..=j {
            let ratio = (m as Real / SEQ[j - k] as Real).powi(2) - 1.0;
            let mut next = [0.0; N];
            for i in 0..N {
                next[i] = rows[k - 1][i] + (rows[k - 1][i] - prev[i]) / ratio;
            }
            prev = rows[k];
            rows[k] = next;
        }
        if j >= MIN_STAGES - 1 {
            let mut err: Real = 0.0;
            for i in 0..6 {
                let d = (rows[j][i] - rows[j - 1][i]).abs();
                err = err.max(if i < 3 { d / size } else { d });
            }
            if !err.is_finite() {
                return (rows[j], Real::INFINITY);
            }
            if err <= tol || j == SEQ.len() - 1 {
                return (rows[j], err);
            }
        }
    }
    (rows[SEQ.len() - 1], Real::INFINITY)
}

/// Put a state back on the surface and its tangent into the tangent plane.
fn restore<S: ImplicitSurface>(surface: &S, y: &mut State, size: Real) -> bool {
    let Some(x) = project(surface, &vec(y, 0), size) else {
        return false;
    };
    let Some(t) = tangent_at(surface, &x, &vec(y, 3)) else {
        return false;
    };
    y[..3].copy_from_slice(x.as_slice());
    y[3..6].copy_from_slice(t.as_slice());
    y.iter().all(|v| v.is_finite())
}

/// What is watched along a geodesic, at the end of every accepted step.
struct Tracker {
    /// Sign of the length; `J_B` must keep it on (0, ℓ].
    sign: Real,
    conjugate: bool,
    min_curvature: Real,
    /// Extrapolation steps tried.
    steps: usize,
    /// The points at the ends of the steps, if wanted.
    points: Option<Vec<Vec3>>,
}

fn advance<S: ImplicitSurface>(
    surface: &S,
    y: &State,
    h: Real,
    size: Real,
    depth: u32,
    tr: &mut Tracker,
) -> Option<State> {
    tr.steps += 1;
    if tr.steps > MAX_STEPS {
        return None;
    }
    let f0 = rhs(surface, y);
    // the rounding of the coordinates bounds the attainable accuracy
    let tol = STEP_TOL + 64.0 * Real::EPSILON * vec(y, 0).amax() / size;
    let (mut y1, err) = gbs_step(surface, y, &f0, h, size, tol);
    if err > tol && depth < MAX_DEPTH {
        let mid = advance(surface, y, 0.5 * h, size, depth + 1, tr)?;
        return advance(surface, &mid, 0.5 * h, size, depth + 1, tr);
    }
    if !restore(surface, &mut y1, size) {
        return None;
    }
    if y1[8] * tr.sign <= 0.0 {
        tr.conjugate = true;
    }
    tr.min_curvature = tr
        .min_curvature
        .min(normal_curvature(surface, &vec(&y1, 0), &vec(&y1, 3)));
    if let Some(points) = tr.points.as_mut() {
        points.push(vec(&y1, 0));
    }
    Some(y1)
}

/// Integrate from `(p, t)` (on the surface, unit tangent) for signed
/// length `len`: steps of `min(MAX_STEP·size, STEP_CURVATURE/κ̄)` with the
/// curvature bound `κ̄ = ‖H‖_F/|∇F|` at the step's start, the last one
/// ending exactly at `len` (so the end moves continuously with `len`).
fn integrate<S: ImplicitSurface>(
    surface: &S,
    size: Real,
    p: &Vec3,
    t: &Vec3,
    len: Real,
) -> Result<Geodesic, WrapError> {
    integrate_with(surface, size, p, t, len, None).map(|(g, _)| g)
}

/// The points of the geodesic from `p` along `t` (unit tangent on the
/// surface) at the ends of its integration steps, `p` first (a polyline
/// within about size/100 of the curve, for checks).
pub(crate) fn step_points<S: ImplicitSurface>(
    surface: &S,
    size: Real,
    p: &Vec3,
    t: &Vec3,
    len: Real,
) -> Result<Vec<Vec3>, WrapError> {
    integrate_with(surface, size, p, t, len, Some(vec![*p])).map(|(_, pts)| pts)
}

fn integrate_with<S: ImplicitSurface>(
    surface: &S,
    size: Real,
    p: &Vec3,
    t: &Vec3,
    len: Real,
    points: Option<Vec<Vec3>>,
) -> Result<(Geodesic, Vec<Vec3>), WrapError> {
    if !(len.is_finite() && len.abs() <= 1e6 * size) {
        return Err(not_converged(0, Real::INFINITY));
    }
    let mut y: State = [p.x, p.y, p.z, t.x, t.y, t.z, 1.0, 0.0, 0.0, 1.0, 0.0];
    let mut tr = Tracker {
        sign: len.signum(),
        conjugate: false,
        min_curvature: normal_curvature(surface, p, t),
        steps: 0,
        points,
    };
    let mut remaining = len.abs();
    while remaining > 0.0 {
        let x = vec(&y, 0);
        let bound = surface.hessian(&x).norm() / surface.gradient(&x).norm();
        let mut h = (MAX_STEP * size).min(STEP_CURVATURE / bound);
        if h.is_nan() || h <= 0.0 {
            return Err(not_converged(0, Real::INFINITY));
        }
        if h >= remaining * (1.0 - 1e-12) {
            h = remaining;
        }
        remaining -= h;
        y = advance(surface, &y, h * tr.sign, size, 0, &mut tr)
            .ok_or(not_converged(0, Real::INFINITY))?;
    }
    let geo = Geodesic {
        start: *p,
        start_tangent: *t,
        end: vec(&y, 0),
        end_tangent: vec(&y, 3),
        length: len,
        turning: y[10],
        jacobi: [y[6], y[7], y[8], y[9]],
        conjugate: tr.conjugate,
        min_curvature: tr.min_curvature,
    };
    Ok((geo, tr.points.unwrap_or_default()))
}

/// A contact configuration: start point, start direction, length.
#[derive(Clone, Copy, Debug)]
struct Config {
    p: Vec3,
    t: Vec3,
    len: Real,
}

/// A configuration with its geodesic, residual and Jacobian.
#[derive(Clone, Debug)]
struct Eval {
    cfg: Config,
    geo: Geodesic,
    r: Vector4<Real>,
    jac: Matrix4<Real>,
    /// Binormal β₀ at the start.
    b0: Vec3,
    /// e_a·t₀ and e_b·t₁.
    forward: (Real, Real),
    /// The sideways Jacobi field of the whole path from `a`
    /// (`J(a) = 0, J'(a) = 1`) at `Q` and at `b` [m].
    spread: (Real, Real),
    /// Gradients of the residuals `r₀, r₁` with respect to `a` and of
    /// `r₂, r₃` with respect to `b` [rad/m] (the coupling of two contacts).
    dr_da: [Vec3; 2],
    dr_db: [Vec3; 2],
    /// `dP` and `dQ` of the four natural variations.
    dps: [Vec3; 4],
    dqs: [Vec3; 4],
}

/// A converged solution.
#[derive(Clone, Debug)]
struct Solution {
    eval: Eval,
}

struct Problem<'s, S> {
    surface: &'s S,
    size: Real,
    a: Vec3,
    b: Vec3,
    /// Whether the path must be a free local minimum (no side hint).
    free: bool,
}

impl<'s, S: ImplicitSurface> Problem<'s, S> {
    /// A problem after checking its inputs: a positive size, finite end
    /// points and guesses, and both end points outside the surface.
    fn checked(
        surface: &'s S,
        size: Real,
        q: &WrapQuery,
        guesses: &[Vec3],
    ) -> Result<Self, WrapError> {
        if !(size.is_finite() && size > 0.0) {
            return Err(WrapError::InvalidShape(format!(
                "size must be positive, got {size} m"
            )));
        }
        let finite = |v: &Vec3| v.iter().all(|x| x.is_finite());
        if !(finite(&q.a) && finite(&q.b) && guesses.iter().all(finite)) {
            return Err(WrapError::NonFinite);
        }
        for (end, x) in [(End::A, &q.a), (End::B, &q.b)] {
            let d = signed_distance(surface, x);
            if d.is_nan() || d <= ON_SURFACE * size {
                return Err(WrapError::EndpointInside {
                    end,
                    depth: (-d).max(0.0),
                });
            }
        }
        Ok(Problem {
            surface,
            size,
            a: q.a,
            b: q.b,
            free: q.hint.is_none(),
        })
    }
}

/// Surface frame data at a point: normal, `|∇F|` and the Hessian.
struct Frame {
    n: Vec3,
    gn: Real,
    h: Mat3,
}

impl<'s, S: ImplicitSurface> Problem<'s, S> {
    fn frame(&self, x: &Vec3) -> Option<Frame> {
        let g = self.surface.gradient(x);
        let gn = g.norm();
        (gn > 0.0 && gn.is_finite()).then(|| Frame {
            n: g / gn,
            gn,
            h: self.surface.hessian(x),
        })
    }

    /// Shape operator applied to a surface displacement: `dn = (I − nnᵀ) H dx / |∇F|`.
    fn dn(f: &Frame, dx: &Vec3) -> Vec3 {
        let v = f.h * dx / f.gn;
        v - f.n * f.n.dot(&v)
    }

    fn evaluate(&self, cfg: Config) -> Option<Eval> {
        let geo = integrate(self.surface, self.size, &cfg.p, &cfg.t, cfg.len).ok()?;
        let f0 = self.frame(&cfg.p)?;
        let f1 = self.frame(&geo.end)?;
        let (t0, t1) = (cfg.t, geo.end_tangent);
        let (n0, n1) = (f0.n, f1.n);
        let b0 = n0.cross(&t0);
        let b1 = n1.cross(&t1);
        let da = cfg.p - self.a;
        let la = da.norm();
        let db = self.b - geo.end;
        let lb = db.norm();
        if !(la > 0.0 && lb > 0.0) {
            return None;
        }
        let ea = da / la;
        let eb = db / lb;
        // residual angles atan2(e·n, e·t), atan2(e·β, e·t): zero only when
        // the straight part continues the geodesic forwards
        let (xa, xb) = (ea.dot(&t0), eb.dot(&t1));
        let ys = [ea.dot(&n0), ea.dot(&b0), eb.dot(&n1), eb.dot(&b1)];
        let xs = [xa, xa, xb, xb];
        let r = Vector4::from_fn(|i, _| ys[i].atan2(xs[i]));

        let k0 = t0.dot(&(f0.h * t0)) / f0.gn;
        let k1 = t1.dot(&(f1.h * t1)) / f1.gn;
        let [ja, dja, jb, djb] = geo.jacobi;
        // normal part of dt at the end for an end displacement dq (t·n = 0)
        let dt_end = |dq: &Vec3, tangential: Vec3| tangential - n1 * (t1.dot(&(f1.h * dq)) / f1.gn);
        let zero = Vec3::zeros();
        // (dP, dt₀, dQ, dt₁) of the four natural variations
        let variations = [
            (t0, n0 * -k0, t1, n1 * -k1),
            (
                b0,
                n0 * -(t0.dot(&(f0.h * b0)) / f0.gn),
                b1 * ja,
                dt_end(&(b1 * ja), b1 * dja),
            ),
            (zero, b0, b1 * jb, dt_end(&(b1 * jb), b1 * djb)),
            (zero, zero, t1, n1 * -k1),
        ];
        let mut jac = Matrix4::zeros();
        for (k, (dp, dt0, dq, dt1)) in variations.iter().enumerate() {
            let dea = (dp - ea * ea.dot(dp)) / la;
            let dn0 = Self::dn(&f0, dp);
            let db0 = dn0.cross(&t0) + n0.cross(dt0);
            let deb = -(dq - eb * eb.dot(dq)) / lb;
            let dn1 = Self::dn(&f1, dq);
            let db1 = dn1.cross(&t1) + n1.cross(dt1);
            let dxa = dea.dot(&t0) + ea.dot(dt0);
            let dxb = deb.dot(&t1) + eb.dot(dt1);
            let dys = [
                dea.dot(&n0) + ea.dot(&dn0),
                dea.dot(&b0) + ea.dot(&db0),
                deb.dot(&n1) + eb.dot(&dn1),
                deb.dot(&b1) + eb.dot(&db1),
            ];
            let dxs = [dxa, dxa, dxb, dxb];
            for i in 0..4 {
                // d atan2(y, x) = (x dy − y dx)/(x² + y²)
                jac[(i, k)] = (xs[i] * dys[i] - ys[i] * dxs[i]) / (xs[i] * xs[i] + ys[i] * ys[i]);
            }
        }
        // d atan2(y, x) for moves of the far ends of the straight parts:
        // de_a = −(I − e_a e_aᵀ) da / |P − a|, de_b = (I − e_b e_bᵀ) db / |b − Q|
        let grad = |e: &Vec3, l: Real, x: Real, y: Real, ny: &Vec3, nx: &Vec3| {
            let gy = (ny - e * e.dot(ny)) / l;
            let gx = (nx - e * e.dot(nx)) / l;
            (gy * x - gx * y) / (x * x + y * y)
        };
        let dr_da = [
            -grad(&ea, la, xa, ys[0], &n0, &t0),
            -grad(&ea, la, xa, ys[1], &b0, &t0),
        ];
        let dr_db = [
            grad(&eb, lb, xb, ys[2], &n1, &t1),
            grad(&eb, lb, xb, ys[3], &b1, &t1),
        ];
        let dps = variations.map(|v| v.0);
        let dqs = variations.map(|v| v.2);
        r.iter()
            .chain(jac.iter())
            .chain(dr_da.iter().chain(&dr_db).flat_map(|v| v.iter()))
            .all(|v| v.is_finite())
            .then_some(Eval {
                cfg,
                dr_da,
                dr_db,
                dps,
                dqs,
                forward: (xa, xb),
                spread: (la * ja + jb, la * ja + jb + lb * (la * dja + djb)),
                geo,
                r,
                jac,
                b0,
            })
    }

    /// Apply a Newton step `δ` to the configuration of `e`.
    fn step(&self, e: &Eval, d: &Vector4<Real>) -> Option<Config> {
        let c = &e.cfg;
        let p = project(self.surface, &(c.p + c.t * d[0] + e.b0 * d[1]), self.size)?;
        let turned = c.t * d[2].cos() + e.b0 * d[2].sin();
        let t = tangent_at(self.surface, &p, &turned)?;
        Some(Config {
            p,
            t,
            len: c.len + d[3],
        })
    }

    /// Newton's method from `start`; counts iterations into `iterations`.
    fn solve(&self, start: Config, iterations: &mut usize) -> Result<Solution, WrapError> {
        let mut e = self
            .evaluate(start)
            .ok_or(not_converged(*iterations, Real::INFINITY))?;
        let mut history = [Real::INFINITY; STALL_SPAN];
        for k in 0..MAX_ITERATIONS {
            let res = e.r.amax();
            if res <= self.residual_tol(&e) {
                return self.accept(e, *iterations);
            }
            if stalled(&mut history, k, res) {
                return Err(not_converged(*iterations, res));
            }
            *iterations += 1;
            let rhs = -e.r;
            let d = match e.jac.lu().solve(&rhs) {
                Some(d) if d.iter().all(|v| v.is_finite()) => d,
                _ => e
                    .jac
                    .svd(true, true)
                    .solve(&rhs, 1e-14)
                    .map_err(|_| not_converged(*iterations, res))?,
            };
            // trust region
            let scale = [
                MAX_SHIFT * self.size,
                MAX_SHIFT * self.size,
                MAX_TURN,
                MAX_SHIFT * self.size.max(0.5 * e.cfg.len.abs()),
            ];
            let worst = (0..4).map(|k| d[k].abs() / scale[k]).fold(0.0, Real::max);
            let mut d = if worst > 1.0 { d / worst } else { d };
            // backtracking line search on |r|²
            let merit = e.r.norm_squared();
            let mut next = None;
            for _ in 0..16 {
                if let Some(n) = self.step(&e, &d).and_then(|c| self.evaluate(c)) {
                    if n.r.norm_squared() < merit {
                        next = Some(n);
                        break;
                    }
                }
                d *= 0.5;
            }
            match next {
                Some(n) => e = n,
                None => return Err(not_converged(*iterations, res)),
            }
        }
        Err(not_converged(*iterations, e.r.amax()))
    }

    /// The residual tolerance: [`RESIDUAL_TOL`], or the rounding of the
    /// coordinates if that is larger (obstacles far from their origin):
    /// `16 ε |x|_max (1/|P − a| + 1/|b − Q| + 2/size)`.
    fn residual_tol(&self, e: &Eval) -> Real {
        let big = self
            .a
            .amax()
            .max(self.b.amax())
            .max(e.cfg.p.amax())
            .max(e.geo.end.amax());
        let la = (e.cfg.p - self.a).norm();
        let lb = (self.b - e.geo.end).norm();
        RESIDUAL_TOL.max(16.0 * Real::EPSILON * big * (1.0 / la + 1.0 / lb + 2.0 / self.size))
    }

    /// Checks of a converged configuration (see the module doc).
    fn accept(&self, e: Eval, iterations: usize) -> Result<Solution, WrapError> {
        let total = (e.cfg.p - self.a).norm() + e.cfg.len.abs() + (self.b - e.geo.end).norm();
        let stable = !e.geo.conjugate && e.spread.0 > 0.0 && e.spread.1 >= -ON_SURFACE * total;
        let ok = e.forward.0 > 0.0
            && e.forward.1 > 0.0
            && (stable || !self.free)
            && e.cfg.len >= -ON_SURFACE * self.size
            && (e.cfg.len <= 0.0 || e.geo.min_curvature >= -ON_SURFACE / self.size);
        if ok {
            Ok(Solution { eval: e })
        } else {
            Err(not_converged(iterations, e.r.amax().max(RESIDUAL_TOL)))
        }
    }

    /// Whether a warm solution's contact points lie near a cold start (its
    /// start point and the end of its initial geodesic); a warm solution
    /// that lifted off (touchdown) stands for none.
    fn near_start(&self, w: &Wrap, c: &Config) -> bool {
        let end = c.p + c.t * c.len;
        let tol = 2.0 * self.size + 0.5 * c.len.abs();
        w.in_contact && (w.enter - c.p).norm() <= tol && (w.exit - end).norm() <= tol
    }

    /// Whether the straight segment `from → to` stays outside (to 1e-9·size).
    fn clear(&self, from: &Vec3, to: &Vec3) -> bool {
        let d = to - from;
        let samples = ((d.norm() / (0.25 * self.size)).ceil() as usize).clamp(8, 512);
        let (_, m) = min_along(&|u| signed_distance(self.surface, &(from + d * u)), samples);
        m >= -ON_SURFACE * self.size - 64.0 * Real::EPSILON * from.amax().max(to.amax())
    }

    fn start_warm(&self, w: &WarmStart) -> Option<Config> {
        let t = Vec3::new(w.params[0], w.params[1], w.params[2]);
        let len = w.params[3];
        if !(len.is_finite()
            && t.iter().all(|v| v.is_finite())
            && w.enter.iter().all(|v| v.is_finite()))
        {
            return None;
        }
        let p = project(self.surface, &w.enter, self.size)?;
        let t = tangent_at(self.surface, &p, &t)?;
        Some(Config { p, t, len })
    }

    /// Start at the guessed enter point, heading along the incoming
    /// straight part, with the length estimated from the chord to the
    /// guessed exit and the angle between the normals there.
    fn start_guess(&self, enter: &Vec3, exit: &Vec3) -> Option<Config> {
        let p = project(self.surface, enter, self.size)?;
        let q = project(self.surface, exit, self.size).unwrap_or(*exit);
        let t = [p - self.a, q - p, self.b - self.a].iter().find_map(|v| {
            let t = tangent_at(self.surface, &p, v)?;
            // a direction with a usable tangential part
            (t.dot(&v.normalize()).abs() > 1e-3).then_some(t)
        })?;
        let chord = (q - p).norm();
        let n0 = self.frame(&p)?.n;
        let n1 = self.frame(&q).map_or(n0, |f| f.n);
        let phi = n0.angle(&n1);
        let len = if phi > 1e-6 {
            chord * 0.5 * phi / (0.5 * phi).sin()
        } else {
            chord
        };
        Some(Config { p, t, len })
    }

    /// No guess: the surface point nearest the deepest point of the segment,
    /// a geodesic of zero length along the segment.
    fn start_segment(&self) -> Option<Config> {
        let d = self.b - self.a;
        let (u, _) = min_along(&|u| self.surface.value(&(self.a + d * u)), 64);
        let p = project(self.surface, &(self.a + d * u), self.size)?;
        let t = tangent_at(self.surface, &p, &d)?;
        Some(Config { p, t, len: 0.0 })
    }

    fn finish(&self, s: &Solution, iterations: usize) -> Result<Wrap, WrapError> {
        let e = &s.eval;
        if e.cfg.len <= ON_SURFACE * self.size {
            let mut w = Wrap::straight(&self.a, &self.b, e.cfg.p);
            w.iterations = iterations;
            return Ok(w);
        }
        if !(self.clear(&self.a, &e.cfg.p) && self.clear(&e.geo.end, &self.b)) {
            return Err(not_converged(iterations, e.r.amax().max(RESIDUAL_TOL)));
        }
        let t = e.cfg.t;
        Ok(Wrap {
            in_contact: true,
            enter: e.cfg.p,
            exit: e.geo.end,
            surface_length: e.cfg.len,
            wrap_angle: e.geo.turning,
            iterations,
            warm: WarmStart {
                in_contact: true,
                enter: e.cfg.p,
                exit: e.geo.end,
                params: [t.x, t.y, t.z, e.cfg.len],
            },
        })
    }
}

/// The shortest path that touches the obstacle twice,
/// `a → P₁ → (geodesic ℓ₁) → Q₁ → P₂ → (geodesic ℓ₂) → Q₂ → b`, all three
/// straight parts tangent (see the module doc: Newton's method on both
/// contacts together, 8 unknowns and 8 residual angles).
///
/// `guesses` are approximate `[(P₁, Q₁), (P₂, Q₂)]` pairs (they fix the
/// sides); every one is solved from cold and the shortest accepted path
/// kept. `q.warm` is not used. `q.hint` only tells whether the path is held
/// on a side (the stability check is then skipped), as in
/// [`wrap_implicit`].
///
/// Result: `enter = P₁`, `exit = Q₂`, `surface_length = ℓ₁ + |P₂ − Q₁| +
/// ℓ₂` (everything between enter and exit, so that [`Wrap::length`] is the
/// path's length), `wrap_angle` the total turning of both geodesics,
/// `warm.params = [t₀ of contact 1, ℓ₁]` (so `surface_length >
/// warm.params[3]` tells a double contact from a single one).
///
/// Errors: as [`wrap_implicit`]; a path whose second contact vanishes
/// (`ℓ₁` or `ℓ₂ ≤ 0`: a single contact, to be solved as such) or
/// whose straight parts re-enter the obstacle is refused with
/// [`WrapError::NotConverged`].
pub fn wrap_implicit_double<S: ImplicitSurface>(
    surface: &S,
    size: Real,
    q: &WrapQuery,
    guesses: &[[(Vec3, Vec3); 2]],
) -> Result<Wrap, WrapError> {
    wrap_implicit_double_checked(surface, size, q, guesses, &|_, _| true)
}

/// [`wrap_implicit_double`] with an extra acceptance test of the solution,
/// given the path's points from `enter` to `exit` (the integration points
/// of both geodesics; the middle straight part joins the two runs).
pub(crate) fn wrap_implicit_double_checked<S: ImplicitSurface>(
    surface: &S,
    size: Real,
    q: &WrapQuery,
    guesses: &[[(Vec3, Vec3); 2]],
    check: &dyn Fn(&Wrap, &[Vec3]) -> bool,
) -> Result<Wrap, WrapError> {
    let guess_points: Vec<Vec3> = guesses
        .iter()
        .flatten()
        .flat_map(|(p, r)| [*p, *r])
        .collect();
    let problem = Problem::checked(surface, size, q, &guess_points)?;
    let mut iterations = 0;
    let mut best: Option<Wrap> = None;
    let mut error = not_converged(0, Real::INFINITY);
    for [(p1, q1), (p2, q2)] in guesses {
        let starts = (
            problem.with_ends(q.a, *p2).start_guess(p1, q1),
            problem.with_ends(*q1, q.b).start_guess(p2, q2),
        );
        let (Some(c1), Some(c2)) = starts else {
            continue;
        };
        let result = problem
            .solve_double([c1, c2], &mut iterations)
            .and_then(|d| problem.finish_double(&d, iterations));
        match result {
            Ok((w, points)) if check(&w, &points) => {
                if best
                    .as_ref()
                    .is_none_or(|b| w.length(&q.a, &q.b) < b.length(&q.a, &q.b))
                {
                    best = Some(w);
                }
            }
            Ok(_) => error = not_converged(iterations, RESIDUAL_TOL),
            Err(e) => error = e,
        }
    }
    match best {
        Some(mut w) => {
            w.iterations = iterations;
            Ok(w)
        }
        None => Err(match error {
            WrapError::NotConverged { residual, .. } => not_converged(iterations, residual),
            e => e,
        }),
    }
}

type Vector8 = nalgebra::SVector<Real, 8>;
type Matrix8 = nalgebra::SMatrix<Real, 8, 8>;

/// Two contacts with their geodesics, the residual and the Jacobian.
#[derive(Clone, Debug)]
struct DoubleEval {
    /// Contact 1 with the straight parts `a → P₁` and `Q₁ → P₂`.
    first: Eval,
    /// Contact 2 with the straight parts `Q₁ → P₂` and `Q₂ → b`.
    second: Eval,
    r: Vector8,
    jac: Matrix8,
}

impl<'s, S: ImplicitSurface> Problem<'s, S> {
    /// The same obstacle with other ends of the straight parts.
    fn with_ends(&self, a: Vec3, b: Vec3) -> Problem<'s, S> {
        Problem {
            surface: self.surface,
            size: self.size,
            a,
            b,
            free: self.free,
        }
    }

    /// Both contacts: contact 1 sees `P₂` as its far end, contact 2 sees
    /// `Q₁`; the coupling blocks of the Jacobian are the residuals'
    /// gradients with respect to those ends times the variations' `dP₂`
    /// and `dQ₁`.
    fn evaluate_double(&self, c: [Config; 2]) -> Option<DoubleEval> {
        let first = self.with_ends(self.a, c[1].p).evaluate(c[0])?;
        let second = self.with_ends(first.geo.end, self.b).evaluate(c[1])?;
        let mut r = Vector8::zeros();
        let mut jac = Matrix8::zeros();
        for i in 0..4 {
            r[i] = first.r[i];
            r[i + 4] = second.r[i];
            for k in 0..4 {
                jac[(i, k)] = first.jac[(i, k)];
                jac[(i + 4, k + 4)] = second.jac[(i, k)];
            }
        }
        for i in 0..2 {
            for k in 0..4 {
                // contact 1's exit residuals move with P₂
                jac[(i + 2, k + 4)] = first.dr_db[i].dot(&second.dps[k]);
                // contact 2's enter residuals move with Q₁
                jac[(i + 4, k)] = second.dr_da[i].dot(&first.dqs[k]);
            }
        }
        jac.iter().all(|v| v.is_finite()).then_some(DoubleEval {
            first,
            second,
            r,
            jac,
        })
    }

    fn residual_tol_double(&self, e: &DoubleEval) -> Real {
        let q1 = e.first.geo.end;
        self.with_ends(self.a, e.second.cfg.p)
            .residual_tol(&e.first)
            .max(self.with_ends(q1, self.b).residual_tol(&e.second))
    }

    /// Newton's method on both contacts (trust region and line search as
    /// in [`Self::solve`], per contact).
    fn solve_double(
        &self,
        start: [Config; 2],
        iterations: &mut usize,
    ) -> Result<DoubleEval, WrapError> {
        let mut e = self
            .evaluate_double(start)
            .ok_or(not_converged(*iterations, Real::INFINITY))?;
        let mut history = [Real::INFINITY; STALL_SPAN];
        for k in 0..MAX_ITERATIONS {
            let res = e.r.amax();
            if res <= self.residual_tol_double(&e) {
                return self.accept_double(e, *iterations);
            }
            if stalled(&mut history, k, res) || creeping(&history, k, res) {
                return Err(not_converged(*iterations, res));
            }
            *iterations += 1;
            let rhs = -e.r;
            let d = match e.jac.lu().solve(&rhs) {
                Some(d) if d.iter().all(|v| v.is_finite()) => d,
                _ => e
                    .jac
                    .svd(true, true)
                    .solve(&rhs, 1e-14)
                    .map_err(|_| not_converged(*iterations, res))?,
            };
            let mut worst: Real = 0.0;
            for (j, c) in [&e.first.cfg, &e.second.cfg].into_iter().enumerate() {
                let scale = [
                    MAX_SHIFT * self.size,
                    MAX_SHIFT * self.size,
                    MAX_TURN,
                    MAX_SHIFT * self.size.max(0.5 * c.len.abs()),
                ];
                for k in 0..4 {
                    worst = worst.max(d[4 * j + k].abs() / scale[k]);
                }
            }
            let mut d = if worst > 1.0 { d / worst } else { d };
            let merit = e.r.norm_squared();
            let mut next = None;
            for _ in 0..16 {
                let d1 = Vector4::new(d[0], d[1], d[2], d[3]);
                let d2 = Vector4::new(d[4], d[5], d[6], d[7]);
                let trial = self
                    .step(&e.first, &d1)
                    .zip(self.step(&e.second, &d2))
                    .and_then(|(c1, c2)| self.evaluate_double([c1, c2]));
                if let Some(n) = trial {
                    if n.r.norm_squared() < merit {
                        next = Some(n);
                        break;
                    }
                }
                d *= 0.5;
            }
            match next {
                Some(n) => e = n,
                None => return Err(not_converged(*iterations, res)),
            }
        }
        Err(not_converged(*iterations, e.r.amax()))
    }

    /// Checks of a converged double contact: both straight parts of each
    /// contact forwards, both lengths positive, `κ ≥ 0` on both geodesics,
    /// and (without a hint) no conjugate point and the sideways Jacobi field
    /// of the whole path from `a` positive at `Q₁`, `P₂`, `Q₂` and not
    /// negative at `b`.
    fn accept_double(&self, e: DoubleEval, iterations: usize) -> Result<DoubleEval, WrapError> {
        let (g1, g2) = (&e.first.geo, &e.second.geo);
        let la = (e.first.cfg.p - self.a).norm();
        let lm = (e.second.cfg.p - g1.end).norm();
        let lb = (self.b - g2.end).norm();
        let total = la + e.first.cfg.len + lm + e.second.cfg.len + lb;
        // (J, J') along the path: straight parts add l·J', a geodesic maps
        // (J, J') to (J J_A + J' J_B, J J_A' + J' J_B')
        let through = |(j, dj): (Real, Real), g: &Geodesic| {
            let [ja, dja, jb, djb] = g.jacobi;
            (j * ja + dj * jb, j * dja + dj * djb)
        };
        let at_q1 = through((la, 1.0), g1);
        let at_p2 = (at_q1.0 + lm * at_q1.1, at_q1.1);
        let at_q2 = through(at_p2, g2);
        let at_b = at_q2.0 + lb * at_q2.1;
        let stable = !g1.conjugate
            && !g2.conjugate
            && at_q1.0 > 0.0
            && at_p2.0 > 0.0
            && at_q2.0 > 0.0
            && at_b >= -ON_SURFACE * total;
        let contact_ok = |x: &Eval| {
            x.forward.0 > 0.0
                && x.forward.1 > 0.0
                && x.cfg.len > 0.0
                && x.geo.min_curvature >= -ON_SURFACE / self.size
        };
        if contact_ok(&e.first) && contact_ok(&e.second) && (stable || !self.free) {
            Ok(e)
        } else {
            Err(not_converged(iterations, e.r.amax().max(RESIDUAL_TOL)))
        }
    }

    /// The wrap of a double contact and its points from `P₁` to `Q₂`.
    fn finish_double(
        &self,
        e: &DoubleEval,
        iterations: usize,
    ) -> Result<(Wrap, Vec<Vec3>), WrapError> {
        let refused = || not_converged(iterations, e.r.amax().max(RESIDUAL_TOL));
        let (c1, c2) = (&e.first.cfg, &e.second.cfg);
        let (q1, q2) = (e.first.geo.end, e.second.geo.end);
        if !(self.clear(&self.a, &c1.p) && self.clear(&q1, &c2.p) && self.clear(&q2, &self.b)) {
            return Err(refused());
        }
        let mut points = step_points(self.surface, self.size, &c1.p, &c1.t, c1.len)?;
        points.extend(step_points(self.surface, self.size, &c2.p, &c2.t, c2.len)?);
        let t = c1.t;
        let w = Wrap {
            in_contact: true,
            enter: c1.p,
            exit: q2,
            surface_length: c1.len + (c2.p - q1).norm() + c2.len,
            wrap_angle: e.first.geo.turning + e.second.geo.turning,
            iterations,
            warm: WarmStart {
                in_contact: true,
                enter: c1.p,
                exit: q2,
                params: [t.x, t.y, t.z, c1.len],
            },
        };
        Ok((w, points))
    }
}
