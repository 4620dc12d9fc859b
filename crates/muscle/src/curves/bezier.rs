//! Piecewise quintic Bézier curves y(x).
//!
//! Each segment is a planar quintic Bézier curve (x(u), y(u)), u ∈ [0, 1],
//! given by six control points (Bézier 1962; the segmented form of
//! Millard et al. 2013, J Biomech Eng 135:021005, Appendix, as in OpenSim's
//! `SegmentedQuinticBezierToolkit`). A value y(x) is found by solving
//! x(u) = x on the segment that holds x, with Newton's method safeguarded by
//! bisection (x(u) is strictly increasing on every segment, which the
//! constructor checks), and the derivatives follow from the chain rule:
//!
//! * dy/dx = y'(u) / x'(u),
//! * d²y/dx² = (y''(u) x'(u) − y'(u) x''(u)) / x'(u)³.
//!
//! Outside its domain the curve continues as the straight line through its
//! end point with its end slope, as OpenSim's `SmoothSegmentedFunction` does.

use super::Eval;
use digitus_math::Real;

/// Samples of x(u) per segment used to start Newton's method: with a guess
/// from a table of 16 intervals the iteration converges in two to four
/// steps on the muscle curves.
const TABLE: usize = 64;

/// Newton iterations before giving up on quadratic convergence; bisection
/// guarantees progress, so this only bounds the work.
const MAX_ITERATIONS: usize = 60;

/// One segment: power-basis coefficients of x(u) and y(u)
/// (c₀ + c₁u + … + c₅u⁵) and a table of x at u = k/TABLE.
#[derive(Clone, Debug, PartialEq)]
struct Segment {
    x: [Real; 6],
    y: [Real; 6],
    x_table: [Real; TABLE + 1],
}

/// Power-basis coefficients of a quintic Bézier polynomial from its six
/// control values: b(u) = Σ C(5,i) uⁱ(1−u)⁵⁻ⁱ pᵢ expanded in powers of u.
fn power_basis(p: &[Real; 6]) -> [Real; 6] {
    [
        p[0],
        5.0 * (p[1] - p[0]),
        10.0 * (p[2] - 2.0 * p[1] + p[0]),
        10.0 * (p[3] - 3.0 * p[2] + 3.0 * p[1] - p[0]),
        5.0 * (p[4] - 4.0 * p[3] + 6.0 * p[2] - 4.0 * p[1] + p[0]),
        p[5] - 5.0 * p[4] + 10.0 * p[3] - 10.0 * p[2] + 5.0 * p[1] - p[0],
    ]
}

/// Value, first and second derivative of a quintic in power basis.
#[inline]
fn horner(c: &[Real; 6], u: Real) -> [Real; 3] {
    let v = ((((c[5] * u + c[4]) * u + c[3]) * u + c[2]) * u + c[1]) * u + c[0];
    let d1 = (((5.0 * c[5] * u + 4.0 * c[4]) * u + 3.0 * c[3]) * u + 2.0 * c[2]) * u + c[1];
    let d2 = ((20.0 * c[5] * u + 12.0 * c[4]) * u + 6.0 * c[3]) * u + 2.0 * c[2];
    [v, d1, d2]
}

#[inline]
fn value(c: &[Real; 6], u: Real) -> Real {
    ((((c[5] * u + c[4]) * u + c[3]) * u + c[2]) * u + c[1]) * u + c[0]
}

impl Segment {
    /// The parameter u ∈ [0, 1] with x(u) = x, for x inside the segment.
    fn solve_u(&self, x: Real) -> Real {
        let t = &self.x_table;
        // the table interval holding x (t is strictly increasing)
        let k = t[1..TABLE].partition_point(|&xk| xk <= x);
        let (mut lo, mut hi) = (k as Real / TABLE as Real, (k + 1) as Real / TABLE as Real);
        let (x_lo, x_hi) = (t[k], t[k + 1]);
        if x <= x_lo {
            return lo;
        }
        if x >= x_hi {
            return hi;
        }
        let mut u = lo + (hi - lo) * (x - x_lo) / (x_hi - x_lo);
        let scale = x_lo.abs().max(x_hi.abs()).max(1.0);
        for _ in 0..MAX_ITERATIONS {
            let [xu, dxdu, d2xdu2] = horner(&self.x, u);
            let r = xu - x;
            if r.abs() <= 2.0 * Real::EPSILON * scale {
                return u;
            }
            // keep the bracket: x(lo) < x < x(hi)
            if r < 0.0 {
                lo = u;
            } else {
                hi = u;
            }
            // Halley's step (cubic convergence; x'' is free from Horner)
            let newton = u - 2.0 * r * dxdu / (2.0 * dxdu * dxdu - r * d2xdu2);
            let next = if newton > lo && newton < hi {
                newton
            } else {
                0.5 * (lo + hi)
            };
            if (next - u).abs() <= Real::EPSILON * u.abs().max(Real::EPSILON) {
                return next;
            }
            u = next;
        }
        u
    }
}

/// A C²-continuous piecewise quintic Bézier curve y(x), linear beyond its
/// ends.
#[derive(Clone, Debug, PartialEq)]
pub struct QuinticBezierCurve {
    /// Control points of each segment, kept for inspection: (x, y).
    control_points: Vec<([Real; 6], [Real; 6])>,
    segments: Vec<Segment>,
    /// x at the start of each segment and at the end of the last.
    knots: Vec<Real>,
    /// (x, y, dy/dx) at the left and right ends.
    left: [Real; 3],
    right: [Real; 3],
}

impl QuinticBezierCurve {
    /// A curve from the control points of its segments, left to right:
    /// `(x₀..x₅, y₀..y₅)` each. Every segment must be a function of x that
    /// can be inverted everywhere: its x control points non-decreasing with
    /// x₁ > x₀ and x₅ > x₄ (then x'(u) > 0 on [0, 1]); consecutive segments
    /// must share their end point. The end slopes of the linear extensions
    /// are those of the Bézier ends, (y₁ − y₀)/(x₁ − x₀) and
    /// (y₅ − y₄)/(x₅ − x₄).
    pub fn new(control_points: Vec<([Real; 6], [Real; 6])>) -> Result<Self, String> {
        if control_points.is_empty() {
            return Err("a Bézier curve needs at least one segment".into());
        }
        let mut segments = Vec::with_capacity(control_points.len());
        let mut knots = Vec::with_capacity(control_points.len() + 1);
        for (i, (px, py)) in control_points.iter().enumerate() {
            if px.iter().chain(py.iter()).any(|v| !v.is_finite()) {
                return Err(format!(
                    "Bézier segment {i} has a control point that is not finite: x {px:?}, y {py:?}"
                ));
            }
            let increasing = px.windows(2).all(|w| w[1] >= w[0]);
            if !(increasing && px[1] > px[0] && px[5] > px[4]) {
                return Err(format!(
                    "Bézier segment {i}: the x control points must be non-decreasing with x1 > x0 and x5 > x4 (x strictly increasing in u), got {px:?}"
                ));
            }
            if let Some((qx, qy)) = i.checked_sub(1).map(|j| &control_points[j]) {
                let tol = 8.0 * Real::EPSILON * (1.0 + px[0].abs() + py[0].abs());
                if (qx[5] - px[0]).abs() > tol || (qy[5] - py[0]).abs() > tol {
                    return Err(format!(
                        "Bézier segments {} and {i} do not meet: ({}, {}) against ({}, {})",
                        i - 1,
                        qx[5],
                        qy[5],
                        px[0],
                        py[0]
                    ));
                }
            }
            let x = power_basis(px);
            let y = power_basis(py);
            let mut x_table = [0.0; TABLE + 1];
            for (k, t) in x_table.iter_mut().enumerate() {
                *t = value(&x, k as Real / TABLE as Real);
            }
            // exact ends so that lookups at the knots are exact
            x_table[0] = px[0];
            x_table[TABLE] = px[5];
            segments.push(Segment { x, y, x_table });
            knots.push(px[0]);
        }
        let (lx, ly) = &control_points[0];
        let (rx, ry) = &control_points[control_points.len() - 1];
        knots.push(rx[5]);
        let left = [lx[0], ly[0], (ly[1] - ly[0]) / (lx[1] - lx[0])];
        let right = [rx[5], ry[5], (ry[5] - ry[4]) / (rx[5] - rx[4])];
        Ok(Self {
            control_points,
            segments,
            knots,
            left,
            right,
        })
    }

    /// The same curve with the slopes of its linear extensions set to the
    /// nominal end slopes of its construction (OpenSim extends its curves
    /// with the slopes it was asked for, not with the Bézier end slopes,
    /// which carry the construction's rounding: a flat end then stays
    /// exactly flat). The values at the ends stay the Bézier end points.
    pub fn with_end_slopes(mut self, left: Real, right: Real) -> Result<Self, String> {
        if !(left.is_finite() && right.is_finite()) {
            return Err(format!(
                "the end slopes of a Bézier curve must be finite, got {left} and {right}"
            ));
        }
        self.left[2] = left;
        self.right[2] = right;
        Ok(self)
    }

    /// The slopes of the linear extensions beyond the left and right ends.
    pub fn end_slopes(&self) -> (Real, Real) {
        (self.left[2], self.right[2])
    }

    /// The control points of every segment, (x, y).
    pub fn control_points(&self) -> &[([Real; 6], [Real; 6])] {
        &self.control_points
    }

    /// The x values where segments start, and the end of the last one.
    pub fn knots(&self) -> &[Real] {
        &self.knots
    }

    /// The x range covered by Bézier segments; outside it the curve is
    /// linear.
    pub fn domain(&self) -> (Real, Real) {
        (self.left[0], self.right[0])
    }

    /// y, dy/dx and d²y/dx² at x. Not-a-number in gives not-a-number out.
    pub fn eval(&self, x: Real) -> Eval {
        if x.is_nan() {
            return [Real::NAN; 3];
        }
        let [x0, y0, k0] = self.left;
        if x <= x0 {
            return [y0 + k0 * (x - x0), k0, 0.0];
        }
        let [x1, y1, k1] = self.right;
        if x >= x1 {
            return [y1 + k1 * (x - x1), k1, 0.0];
        }
        // the segment holding x: the last knot at or below it
        let i = self.knots[1..self.segments.len()].partition_point(|&k| k <= x);
        let s = &self.segments[i];
        let u = s.solve_u(x);
        let [_, xd, xdd] = horner(&s.x, u);
        let [y, yd, ydd] = horner(&s.y, u);
        let dydx = yd / xd;
        let d2ydx2 = (ydd * xd - yd * xdd) / (xd * xd * xd);
        [y, dydx, d2ydx2]
    }

    /// x, y, dx/du, dy/du of segment `segment` at parameter u (for tests
    /// and diagnostics); `None` if there is no such segment.
    pub fn point_at(&self, segment: usize, u: Real) -> Option<[Real; 4]> {
        let s = self.segments.get(segment)?;
        let [x, xd, _] = horner(&s.x, u);
        let [y, yd, _] = horner(&s.y, u);
        Some([x, y, xd, yd])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight line as a Bézier curve is the line.
    #[test]
    fn line() {
        let xs = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0];
        let ys = xs.map(|x| 2.0 * x + 1.0);
        let c = QuinticBezierCurve::new(vec![(xs, ys)]).unwrap();
        for x in [-1.0, 0.0, 0.3, 0.77, 1.0, 3.0] {
            let [y, d, dd] = c.eval(x);
            assert!((y - (2.0 * x + 1.0)).abs() < 1e-14, "{x}: {y}");
            assert!((d - 2.0).abs() < 1e-13);
            assert!(dd.abs() < 1e-10);
        }
    }

    /// Power basis agrees with the Bernstein form at a few u.
    #[test]
    fn basis() {
        let p = [0.3, -1.0, 2.0, 0.5, 4.0, -2.5];
        let c = power_basis(&p);
        for u in [0.0f64, 0.1, 0.5, 0.93, 1.0] {
            let binom = [1.0, 5.0, 10.0, 10.0, 5.0, 1.0];
            let b: Real = (0..6)
                .map(|i| binom[i] * u.powi(i as i32) * (1.0 - u).powi(5 - i as i32) * p[i])
                .sum();
            assert!((value(&c, u) - b).abs() < 1e-13);
        }
    }

    #[test]
    fn rejects_bad_points() {
        let xs = [0.0, 0.0, 0.4, 0.6, 0.8, 1.0];
        assert!(QuinticBezierCurve::new(vec![(xs, xs)]).is_err());
        let xs = [0.0, 0.2, 0.1, 0.6, 0.8, 1.0];
        assert!(QuinticBezierCurve::new(vec![(xs, xs)]).is_err());
        let xs = [0.0, 0.2, Real::NAN, 0.6, 0.8, 1.0];
        assert!(QuinticBezierCurve::new(vec![(xs, xs)]).is_err());
        assert!(QuinticBezierCurve::new(vec![]).is_err());
        let a = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0];
        let b = [1.1, 1.2, 1.4, 1.6, 1.8, 2.0];
        assert!(QuinticBezierCurve::new(vec![(a, a), (b, b)]).is_err());
        let c = QuinticBezierCurve::new(vec![(a, a)]).unwrap();
        assert!(c.eval(Real::NAN)[0].is_nan());
    }
}
