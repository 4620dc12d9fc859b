//! Scalar functions y = f(x) with first and second derivatives.
//!
//! They map a coordinate to a joint-axis value (OpenSim's TransformAxis
//! functions) or an independent coordinate to a dependent one (coordinate
//! couplers such as the DIP-PIP finger rhythm). Units follow the quantities
//! they map (rad→rad for couplers, rad→m for translations).

use crate::Real;
use serde::{Deserialize, Serialize};

/// A scalar function of one variable.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Function {
    /// y = slope·x + intercept.
    Linear {
        /// dy/dx.
        slope: Real,
        /// y at x = 0.
        #[serde(default)]
        intercept: Real,
    },
    /// y = value.
    Constant {
        /// The value.
        value: Real,
    },
    /// y = Σ cₖ xᵏ, coefficients from the constant term up.
    Polynomial {
        /// c₀, c₁, c₂, ...
        coefficients: Vec<Real>,
    },
    /// A cubic spline through points (OpenSim's SimmSpline), linear beyond
    /// the end points.
    Spline(Box<Spline>),
    /// Straight lines between points, continued with the end slopes beyond
    /// them (OpenSim's PiecewiseLinearFunction); x strictly increasing.
    PiecewiseLinear {
        /// Abscissae.
        x: Vec<Real>,
        /// Ordinates.
        y: Vec<Real>,
    },
}

impl Function {
    /// The identity y = x.
    pub fn identity() -> Self {
        Function::Linear {
            slope: 1.0,
            intercept: 0.0,
        }
    }

    /// True for y = x exactly.
    pub fn is_identity(&self) -> bool {
        matches!(self, Function::Linear { slope, intercept } if *slope == 1.0 && *intercept == 0.0)
    }

    /// Value, first and second derivative at `x`.
    pub fn eval(&self, x: Real) -> (Real, Real, Real) {
        match self {
            Function::Linear { slope, intercept } => (slope * x + intercept, *slope, 0.0),
            Function::Constant { value } => (*value, 0.0, 0.0),
            Function::Polynomial { coefficients } => {
                // Horner for y, y', y''
                let (mut y, mut d1, mut d2) = (0.0, 0.0, 0.0);
                for &c in coefficients.iter().rev() {
                    d2 = d2 * x + 2.0 * d1;
                    d1 = d1 * x + y;
                    y = y * x + c;
                }
                (y, d1, d2)
            }
            Function::Spline(s) => s.eval(x),
            Function::PiecewiseLinear { x: xs, y: ys } => {
                let n = xs.len().min(ys.len());
                if n < 2 {
                    return (ys.first().copied().unwrap_or(0.0), 0.0, 0.0);
                }
                // segment k with xs[k] <= x < xs[k+1], the end segments beyond
                let k = xs[..n - 1]
                    .partition_point(|&xi| xi <= x)
                    .saturating_sub(1)
                    .min(n - 2);
                let slope = (ys[k + 1] - ys[k]) / (xs[k + 1] - xs[k]);
                (ys[k] + slope * (x - xs[k]), slope, 0.0)
            }
        }
    }

    /// Value at `x`.
    pub fn value(&self, x: Real) -> Real {
        self.eval(x).0
    }

    /// Every parameter is finite.
    pub fn is_finite(&self) -> bool {
        match self {
            Function::Linear { slope, intercept } => slope.is_finite() && intercept.is_finite(),
            Function::Constant { value } => value.is_finite(),
            Function::Polynomial { coefficients } => coefficients.iter().all(|c| c.is_finite()),
            Function::Spline(s) => s.x.iter().chain(&s.y).all(|v| v.is_finite()),
            Function::PiecewiseLinear { x, y } => {
                x.len() >= 2
                    && x.len() == y.len()
                    && x.iter().chain(y).all(|v| v.is_finite())
                    && x.windows(2).all(|w| w[1] > w[0])
            }
        }
    }

    /// The function scaled by `k`: y = k·f(x) (used when a translation axis
    /// is stretched with its segment).
    pub fn scaled(&self, k: Real) -> Self {
        match self {
            Function::Linear { slope, intercept } => Function::Linear {
                slope: slope * k,
                intercept: intercept * k,
            },
            Function::Constant { value } => Function::Constant { value: value * k },
            Function::Polynomial { coefficients } => Function::Polynomial {
                coefficients: coefficients.iter().map(|c| c * k).collect(),
            },
            Function::Spline(s) => Function::Spline(Box::new(s.scaled(k))),
            Function::PiecewiseLinear { x, y } => Function::PiecewiseLinear {
                x: x.clone(),
                y: y.iter().map(|v| v * k).collect(),
            },
        }
    }
}

/// A cubic spline through points (xᵢ, yᵢ), x strictly increasing: OpenSim's
/// SimmSpline, i.e. the spline of Forsythe, Malcolm & Moler (1977,
/// *Computer Methods for Mathematical Computations*, §4.4), whose end
/// conditions make s‴ at each end equal to the third derivative of the cubic
/// through the four end points (so cubics are reproduced exactly); with three
/// points the end intervals are parabolic, with two the spline is a line.
/// Beyond the end points it continues linearly with the end slopes.
/// ```text
/// s(x) = yₖ + t (bₖ + t (cₖ + t dₖ)),   t = x − xₖ,  xₖ ≤ x ≤ xₖ₊₁
/// hᵢ₋₁σᵢ₋₁ + 2(hᵢ₋₁ + hᵢ)σᵢ + hᵢσᵢ₊₁ = Δᵢ − Δᵢ₋₁,   σ = s″/6,  Δᵢ = (yᵢ₊₁ − yᵢ)/hᵢ
/// ends: −h₀σ₀ + h₀σ₁ = h₀² f[x₀..x₃],   hₙ₋₂σₙ₋₂ − hₙ₋₂σₙ₋₁ = −hₙ₋₂² f[xₙ₋₄..xₙ₋₁]
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SplinePoints", into = "SplinePoints")]
pub struct Spline {
    x: Vec<Real>,
    y: Vec<Real>,
    b: Vec<Real>,
    c: Vec<Real>,
    d: Vec<Real>,
}

/// The file form of a spline: its points.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct SplinePoints {
    x: Vec<Real>,
    y: Vec<Real>,
}

impl TryFrom<SplinePoints> for Spline {
    type Error = String;
    fn try_from(p: SplinePoints) -> Result<Self, String> {
        Spline::new(p.x, p.y)
    }
}

impl From<Spline> for SplinePoints {
    fn from(s: Spline) -> Self {
        SplinePoints { x: s.x, y: s.y }
    }
}

impl Spline {
    /// The spline through the points; x must be finite and strictly
    /// increasing, with at least two points.
    pub fn new(x: Vec<Real>, y: Vec<Real>) -> Result<Spline, String> {
        let n = x.len();
        if n < 2 || y.len() != n {
            return Err(format!(
                "a spline needs at least two points and as many x as y values (got {} x, {} y)",
                n,
                y.len()
            ));
        }
        if !x.iter().chain(&y).all(|v| v.is_finite()) {
            return Err("spline points must be finite".into());
        }
        if let Some(i) = (1..n).find(|&i| x[i] <= x[i - 1]) {
            return Err(format!(
                "spline x values must increase strictly (x[{}] = {} after {})",
                i,
                x[i],
                x[i - 1]
            ));
        }
        let h: Vec<Real> = (0..n - 1).map(|i| x[i + 1] - x[i]).collect();
        let delta: Vec<Real> = (0..n - 1).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
        if n == 2 {
            return Ok(Spline {
                x,
                y,
                b: vec![delta[0]; 2],
                c: vec![0.0; 2],
                d: vec![0.0; 2],
            });
        }
        // tridiagonal system for σ: diagonal, off-diagonal h, right-hand side
        let mut diag = vec![0.0; n];
        let mut rhs = vec![0.0; n];
        diag[0] = -h[0];
        diag[n - 1] = -h[n - 2];
        for i in 1..n - 1 {
            diag[i] = 2.0 * (h[i - 1] + h[i]);
            rhs[i] = delta[i] - delta[i - 1];
        }
        if n > 3 {
            let dd = |i: usize| (delta[i + 1] - delta[i]) / (x[i + 2] - x[i]);
            rhs[0] = h[0] * h[0] * (dd(1) - dd(0)) / (x[3] - x[0]);
            rhs[n - 1] = -h[n - 2] * h[n - 2] * (dd(n - 3) - dd(n - 4)) / (x[n - 1] - x[n - 4]);
        }
        // Thomas algorithm (off-diagonal entries h[i] between rows i, i+1)
        for i in 1..n {
            let t = h[i - 1] / diag[i - 1];
            diag[i] -= t * h[i - 1];
            rhs[i] -= t * rhs[i - 1];
        }
        let mut sigma = vec![0.0; n];
        sigma[n - 1] = rhs[n - 1] / diag[n - 1];
        for i in (0..n - 1).rev() {
            sigma[i] = (rhs[i] - h[i] * sigma[i + 1]) / diag[i];
        }
        let mut b = vec![0.0; n];
        let mut c = vec![0.0; n];
        let mut d = vec![0.0; n];
        for i in 0..n - 1 {
            b[i] = delta[i] - h[i] * (sigma[i + 1] + 2.0 * sigma[i]);
            c[i] = 3.0 * sigma[i];
            d[i] = (sigma[i + 1] - sigma[i]) / h[i];
        }
        b[n - 1] = delta[n - 2] + h[n - 2] * (sigma[n - 2] + 2.0 * sigma[n - 1]);
        c[n - 1] = 3.0 * sigma[n - 1];
        d[n - 1] = d[n - 2];
        if !b.iter().chain(&c).chain(&d).all(|v| v.is_finite()) {
            return Err("spline coefficients are not finite (points too close?)".into());
        }
        Ok(Spline { x, y, b, c, d })
    }

    /// The x values.
    pub fn x(&self) -> &[Real] {
        &self.x
    }

    /// The y values.
    pub fn y(&self) -> &[Real] {
        &self.y
    }

    /// Value, first and second derivative at `x`.
    pub fn eval(&self, x: Real) -> (Real, Real, Real) {
        let n = self.x.len();
        if x < self.x[0] {
            return (self.y[0] + (x - self.x[0]) * self.b[0], self.b[0], 0.0);
        }
        if x > self.x[n - 1] {
            return (
                self.y[n - 1] + (x - self.x[n - 1]) * self.b[n - 1],
                self.b[n - 1],
                0.0,
            );
        }
        // interval k with x[k] <= x <= x[k+1]
        let k = self.x[..n - 1]
            .partition_point(|&xi| xi <= x)
            .saturating_sub(1);
        let t = x - self.x[k];
        let (b, c, d) = (self.b[k], self.c[k], self.d[k]);
        (
            self.y[k] + t * (b + t * (c + t * d)),
            b + t * (2.0 * c + 3.0 * t * d),
            2.0 * c + 6.0 * t * d,
        )
    }

    /// The spline of k·y (linear in y, so its coefficients scale by k).
    pub fn scaled(&self, k: Real) -> Spline {
        let m = |v: &Vec<Real>| v.iter().map(|a| a * k).collect();
        Spline {
            x: self.x.clone(),
            y: m(&self.y),
            b: m(&self.b),
            c: m(&self.c),
            d: m(&self.d),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cubic(x: Real) -> (Real, Real, Real) {
        // y = 0.3 − 1.2x + 0.7x² + 2.1x³
        (
            0.3 - 1.2 * x + 0.7 * x * x + 2.1 * x * x * x,
            -1.2 + 1.4 * x + 6.3 * x * x,
            1.4 + 12.6 * x,
        )
    }

    #[test]
    fn piecewise_linear_interpolates_and_extrapolates_with_end_slopes() {
        let f = Function::PiecewiseLinear {
            x: vec![0.0, 1.0, 3.0],
            y: vec![1.0, 3.0, 2.0],
        };
        assert_eq!(f.eval(0.5), (2.0, 2.0, 0.0));
        assert_eq!(f.eval(2.0), (2.5, -0.5, 0.0));
        assert_eq!(f.eval(-1.0), (-1.0, 2.0, 0.0));
        assert_eq!(f.eval(5.0), (1.0, -0.5, 0.0));
        assert!(f.is_finite());
        assert!(
            !Function::PiecewiseLinear {
                x: vec![0.0, 0.0],
                y: vec![1.0, 2.0]
            }
            .is_finite(),
            "x must increase"
        );
    }

    #[test]
    fn spline_reproduces_cubics_exactly() {
        // the end conditions match the third derivative of the cubic through
        // the end points, so any cubic is reproduced (1e-11, values ~1)
        for xs in [
            vec![-1.0, -0.2, 0.3, 1.1],
            vec![-1.0, -0.7, 0.0, 0.25, 0.9, 1.3, 2.0],
            vec![0.0, 0.1, 0.15, 0.6, 0.61, 1.0],
        ] {
            let ys: Vec<Real> = xs.iter().map(|&x| cubic(x).0).collect();
            let s = Spline::new(xs.clone(), ys).unwrap_or_else(|e| panic!("{e}"));
            for i in 0..=100 {
                let x = xs[0] + (xs[xs.len() - 1] - xs[0]) * i as Real / 100.0;
                let (a, b) = (s.eval(x), cubic(x));
                assert!(
                    (a.0 - b.0).abs() < 1e-11
                        && (a.1 - b.1).abs() < 1e-10
                        && (a.2 - b.2).abs() < 1e-9,
                    "{x}: {a:?} vs {b:?}"
                );
            }
        }
    }

    #[test]
    fn three_point_spline_reproduces_a_parabola_and_two_points_a_line() {
        let p = |x: Real| 1.0 + 0.5 * x - 2.0 * x * x;
        let s = Spline::new(vec![0.0, 0.4, 1.0], vec![p(0.0), p(0.4), p(1.0)])
            .unwrap_or_else(|e| panic!("{e}"));
        for x in [0.0, 0.1, 0.5, 0.77, 1.0] {
            assert!((s.eval(x).0 - p(x)).abs() < 1e-14);
            assert!((s.eval(x).2 + 4.0).abs() < 1e-12);
        }
        let l = Spline::new(vec![-0.174533, 0.0], vec![-0.261799, 0.0])
            .unwrap_or_else(|e| panic!("{e}"));
        assert!((l.eval(-0.1).0 - (-0.1 * 0.261799 / 0.174533)).abs() < 1e-15);
    }

    #[test]
    fn spline_is_c2_interpolating_and_linear_outside() {
        let xs = vec![0.0, 0.3, 0.5, 1.2, 1.4, 2.0];
        let ys = vec![0.0, 1.0, 0.2, -0.5, 0.4, 0.1];
        let s = Spline::new(xs.clone(), ys.clone()).unwrap_or_else(|e| panic!("{e}"));
        for (x, y) in xs.iter().zip(&ys) {
            assert!((s.eval(*x).0 - y).abs() < 1e-14, "interpolates");
        }
        for &x in &xs[1..xs.len() - 1] {
            let (l, r) = (s.eval(x - 1e-9), s.eval(x + 1e-9));
            assert!(
                (l.0 - r.0).abs() < 1e-8 && (l.1 - r.1).abs() < 1e-7 && (l.2 - r.2).abs() < 1e-6,
                "C2 at {x}: {l:?} {r:?}"
            );
        }
        let (e0, e1) = (s.eval(0.0), s.eval(2.0));
        assert!((s.eval(-0.5).0 - (e0.0 - 0.5 * e0.1)).abs() < 1e-14 && s.eval(-0.5).2 == 0.0);
        assert!((s.eval(2.5).0 - (e1.0 + 0.5 * e1.1)).abs() < 1e-14);
        assert!(Spline::new(vec![0.0, 0.0], vec![1.0, 2.0]).is_err());
        assert!(Spline::new(vec![0.0], vec![1.0]).is_err());
        assert!(Spline::new(vec![0.0, 1.0], vec![1.0, Real::NAN]).is_err());
    }

    #[test]
    fn polynomial_derivatives_match_closed_form() {
        // y = 1 + 2x − 3x² + 0.5x³
        let f = Function::Polynomial {
            coefficients: vec![1.0, 2.0, -3.0, 0.5],
        };
        for x in [-1.5, 0.0, 0.3, 2.0] {
            let (y, d1, d2) = f.eval(x);
            assert!((y - (1.0 + 2.0 * x - 3.0 * x * x + 0.5 * x * x * x)).abs() < 1e-12);
            assert!((d1 - (2.0 - 6.0 * x + 1.5 * x * x)).abs() < 1e-12);
            assert!((d2 - (-6.0 + 3.0 * x)).abs() < 1e-12);
        }
    }
}
