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
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
