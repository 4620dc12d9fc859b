//! Ring wrapping: the path passes through a disc (a pulley ring, a sheath
//! opening; radius 0: a single via point).
//!
//! The path is a → X → b with X in the closed disc D = {|x| ≤ ρ, z = 0}
//! minimising `f(X) = |a − X| + |X − b|`. `f` is convex and, restricted to
//! the plane z = 0, strictly convex except along the line a–b when that
//! lies in the plane, so the minimiser is unique whenever the path is not
//! straight:
//! * a and b on opposite sides of the plane (or one in it): the global
//!   minimum of f over the plane is the crossing X₀ of the segment with
//!   z = 0 (f = |a − b|). X₀ in D: the straight line. Else X is on the rim.
//! * both in the plane: the same with X₀ the point of the segment closest
//!   to the centre.
//! * both strictly on the same side: the minimum of f over the plane is
//!   the reflection point X₀ (where the segment from a to b mirrored in the
//!   plane crosses it). X₀ in D: X = X₀, in contact (the ring pulls the
//!   path down to the plane). Else X is on the rim.
//!
//! On the rim, `X(φ) = ρ (cos φ, sin φ, 0)` and `g(φ) = f(X(φ))` is
//! minimised globally: 72 samples, every sampled local minimum refined by
//! golden section and then by Newton's method on g′ inside a sign-change
//! bracket (bisection fallback) to 1e-14 rad, the smallest refined value
//! kept:
//! ```text
//! g′ = Σₚ (X − p)·X′ / |X − p|,
//! g″ = Σₚ [(ρ² + (X − p)·X″) − ((X − p)·X′)² / |X − p|²] / |X − p|,
//! X′ = ρ (−sin φ, cos φ, 0),  X″ = −X          (p ∈ {a, b})
//! ```

use super::closest_parameter;
use super::sphere::{check_finite, straight};
use super::{WarmStart, Wrap, WrapError, WrapQuery};
use digitus_math::{Real, Vec3};
use std::f64::consts::TAU;

/// Rim samples of the global search.
const SAMPLES: usize = 72;

/// Shortest path from `q.a` through the disc of radius `radius` \[m\] in the
/// local XY plane centred at the origin, to `q.b` (see the module doc).
///
/// * The straight segment crosses (or touches, or lies in) the plane
///   within the disc: the straight line, `in_contact` false,
///   `enter = exit` = the crossing point (segment in the plane: its point
///   closest to the centre).
/// * Otherwise `in_contact` true, `enter = exit = X` (on the rim, or, with
///   a and b on the same side of the plane, possibly inside the disc: the
///   minimiser over the disc still defines the path), `surface_length` 0,
///   `wrap_angle` = ∠(X − a, b − X) \[rad\] (0 if X coincides with a or b),
///   `iterations` = Newton steps of the rim refinement,
///   `warm.params` = [φ, 0, 0, 0] with X = ρ(cos φ, sin φ, 0).
///
/// The hint is not used (the minimiser is unique) and neither is the warm
/// start (the global search is cheap and keeps the result a pure function
/// of a and b). Never fails for finite input and radius ≥ 0.
pub fn wrap_ring(radius: Real, q: &WrapQuery) -> Result<Wrap, WrapError> {
    if !(radius.is_finite() && radius >= 0.0) {
        return Err(WrapError::InvalidShape(format!(
            "ring radius must be finite and non-negative, got {radius} m"
        )));
    }
    check_finite(q)?;
    let (a, b, rho) = (q.a, q.b, radius);
    let same_side = (a.z > 0.0 && b.z > 0.0) || (a.z < 0.0 && b.z < 0.0);
    // the minimiser of f over the whole plane
    let x0 = if a.z == 0.0 && b.z == 0.0 {
        let d = b - a;
        a + d * closest_parameter(&a, &d)
    } else {
        let bz = if same_side { -b.z } else { b.z };
        let t = a.z / (a.z - bz);
        let mut x = a + (Vec3::new(b.x, b.y, bz) - a) * t;
        x.z = 0.0;
        x
    };
    if x0.norm() <= rho {
        if !same_side {
            return Ok(straight(&a, &b, x0));
        }
        return Ok(through(&a, &b, x0, Real::NAN, 0));
    }
    if rho == 0.0 {
        return Ok(through(&a, &b, Vec3::zeros(), 0.0, 0));
    }
    let (phi, iterations) = rim_minimum(&a, &b, rho);
    Ok(through(
        &a,
        &b,
        Vec3::new(rho * phi.cos(), rho * phi.sin(), 0.0),
        phi,
        iterations,
    ))
}

/// The deflected path a → x → b.
fn through(a: &Vec3, b: &Vec3, x: Vec3, phi: Real, iterations: usize) -> Wrap {
    let (u, v) = (x - a, b - x);
    let angle = u.cross(&v).norm().atan2(u.dot(&v));
    Wrap {
        in_contact: true,
        enter: x,
        exit: x,
        surface_length: 0.0,
        wrap_angle: angle,
        iterations,
        warm: WarmStart {
            in_contact: true,
            enter: x,
            exit: x,
            params: [if phi.is_nan() { 0.0 } else { phi }, 0.0, 0.0, 0.0],
        },
    }
}

/// g(φ), g′(φ), g″(φ) on the rim (module doc).
fn rim(a: &Vec3, b: &Vec3, rho: Real, phi: Real) -> (Real, Real, Real) {
    let (s, c) = phi.sin_cos();
    let x = Vec3::new(rho * c, rho * s, 0.0);
    let dx = Vec3::new(-rho * s, rho * c, 0.0);
    let (mut g, mut dg, mut ddg) = (0.0, 0.0, 0.0);
    for p in [a, b] {
        let v = x - p;
        let u = v.norm();
        g += u;
        if u > 0.0 {
            let du = v.dot(&dx) / u;
            dg += du;
            ddg += (rho * rho - v.dot(&x) - du * du) / u;
        }
    }
    (g, dg, ddg)
}

/// The global minimiser φ of g on the rim and the Newton steps taken.
fn rim_minimum(a: &Vec3, b: &Vec3, rho: Real) -> (Real, usize) {
    let step = TAU / SAMPLES as Real;
    let g: Vec<Real> = (0..SAMPLES)
        .map(|i| rim(a, b, rho, step * i as Real).0)
        .collect();
    let mut best = (Real::INFINITY, 0.0);
    let mut iterations = 0;
    for i in 0..SAMPLES {
        let (prev, next) = (g[(i + SAMPLES - 1) % SAMPLES], g[(i + 1) % SAMPLES]);
        if !(g[i] <= prev && g[i] <= next) {
            continue;
        }
        let centre = step * i as Real;
        let (phi, n) = refine(a, b, rho, centre - step, centre + step);
        iterations += n;
        let value = rim(a, b, rho, phi).0;
        if value < best.0 {
            best = (value, phi);
        }
    }
    (best.1.rem_euclid(TAU), iterations)
}

/// The minimiser of g in [lo, hi]: golden section, then safeguarded Newton
/// on g′ in a bracket where g′ changes sign.
fn refine(a: &Vec3, b: &Vec3, rho: Real, lo: Real, hi: Real) -> (Real, usize) {
    let f = |phi: Real| rim(a, b, rho, phi);
    let ratio = 0.5 * (5.0_f64.sqrt() - 1.0);
    let (mut lo_g, mut hi_g) = (lo, hi);
    let mut x1 = hi_g - ratio * (hi_g - lo_g);
    let mut x2 = lo_g + ratio * (hi_g - lo_g);
    let (mut f1, mut f2) = (f(x1).0, f(x2).0);
    for _ in 0..40 {
        if f1 <= f2 {
            hi_g = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi_g - ratio * (hi_g - lo_g);
            f1 = f(x1).0;
        } else {
            lo_g = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo_g + ratio * (hi_g - lo_g);
            f2 = f(x2).0;
        }
    }
    let mut x = if f1 <= f2 { x1 } else { x2 };
    // a sign-change bracket of g′ around x, widened as needed
    let mut w = 1e-9_f64.max(hi_g - lo_g);
    let (mut l, mut h) = loop {
        let (l, h) = ((x - w).max(lo), (x + w).min(hi));
        if f(l).1 <= 0.0 && f(h).1 >= 0.0 {
            break (l, h);
        }
        if l <= lo && h >= hi {
            // no sign change (a minimum at a kink or at the bracket's end)
            return (x, 0);
        }
        w *= 4.0;
    };
    let mut iterations = 0;
    while h - l > 1e-14 && iterations < 100 {
        iterations += 1;
        let (_, dg, ddg) = f(x);
        if dg == 0.0 {
            break;
        }
        if dg < 0.0 {
            l = x;
        } else {
            h = x;
        }
        let newton = x - dg / ddg;
        let next = if ddg > 0.0 && newton > l && newton < h {
            newton
        } else {
            0.5 * (l + h)
        };
        if (next - x).abs() < 1e-16 {
            x = next;
            break;
        }
        x = next;
    }
    (x, iterations)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn q(a: Vec3, b: Vec3) -> WrapQuery<'static> {
        WrapQuery {
            a,
            b,
            hint: None,
            warm: None,
        }
    }

    #[test]
    fn rim_point_is_stationary_and_minimal() {
        let rho = 0.003;
        let (a, b) = (
            Vec3::new(0.01, 0.004, 0.02),
            Vec3::new(0.006, -0.002, -0.015),
        );
        let w = wrap_ring(rho, &q(a, b)).unwrap();
        assert!(w.in_contact);
        assert!((w.enter.norm() - rho).abs() < 1e-17);
        let phi = w.warm.params[0];
        let (g, dg, _) = rim(&a, &b, rho, phi);
        assert!(dg.abs() < 1e-14, "g' = {dg}");
        for k in 0..3600 {
            assert!(rim(&a, &b, rho, k as Real * TAU / 3600.0).0 >= g - 1e-18);
        }
    }

    #[test]
    fn straight_through_the_hole() {
        let (a, b) = (Vec3::new(0.001, 0.0, 0.01), Vec3::new(-0.001, 0.001, -0.01));
        let w = wrap_ring(0.002, &q(a, b)).unwrap();
        assert!(!w.in_contact && w.enter.z == 0.0 && w.enter.norm() < 0.002);
    }
}
