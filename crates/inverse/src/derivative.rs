//! First and second time derivatives of sampled signals by finite
//! differences of high order.
//!
//! At sample i the derivative is Σⱼ wⱼ x_{i+j} over the `points` samples
//! nearest to i (centred in the interior; shifted inwards at the ends, so
//! one-sided there), with the weights wⱼ of the interpolating polynomial
//! through those samples (Fornberg 1988, "Generation of finite difference
//! formulas on arbitrarily spaced grids", Math. Comp. 51:699-706). The
//! samples need not be uniform. With p points the error is O(h^{p−1}) for
//! the first derivative and O(h^{p−2}) for the second (one order better at
//! centred odd stencils), so 9 points recover a smooth motion sampled at
//! 1 kHz to ~1e-12; the one-sided end stencils are less accurate (their
//! error constants are larger), which is why tests compare interior
//! samples. Differentiation amplifies noise: filter recorded data first.

use digitus_math::Real;

/// Default stencil: 9 points (8th order centred).
pub const DEFAULT_POINTS: usize = 9;

/// Fornberg's weights for derivatives 0..=2 at `z` from the nodes `x`:
/// `w[m][j]` multiplies f(x_j) in the m-th derivative.
pub fn fornberg_weights(z: Real, x: &[Real]) -> [Vec<Real>; 3] {
    let n = x.len();
    let mut c = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
    if n == 0 {
        return c;
    }
    let mut c1 = 1.0;
    let mut c4 = x[0] - z;
    c[0][0] = 1.0;
    for i in 1..n {
        let mn = i.min(2);
        let mut c2 = 1.0;
        let c5 = c4;
        c4 = x[i] - z;
        for j in 0..i {
            let c3 = x[i] - x[j];
            c2 *= c3;
            if j == i - 1 {
                for k in (1..=mn).rev() {
                    c[k][i] = c1 * (k as Real * c[k - 1][i - 1] - c5 * c[k][i - 1]) / c2;
                }
                c[0][i] = -c1 * c5 * c[0][i - 1] / c2;
            }
            for k in (1..=mn).rev() {
                c[k][j] = (c4 * c[k][j] - k as Real * c[k - 1][j]) / c3;
            }
            c[0][j] = c4 * c[0][j] / c3;
        }
        c1 = c2;
    }
    c
}

/// The finite-difference weights of first and second derivatives at every
/// sample of one time grid, computed once and applied to any number of
/// signals sampled on it.
#[derive(Clone, Debug)]
pub struct Differentiator {
    /// First sample of each sample's stencil.
    start: Vec<usize>,
    /// Stencil width.
    points: usize,
    /// Weights of d/dt, per sample, `points` each [1/s].
    first: Vec<Real>,
    /// Weights of d²/dt², per sample, `points` each [1/s²].
    second: Vec<Real>,
}

impl Differentiator {
    /// The weights for sample times `t` [s] (increasing) with a stencil of
    /// `points` samples (fewer if the grid is shorter).
    ///
    /// # Errors
    /// A message if `t` holds fewer than 3 samples or `points` < 3.
    pub fn new(t: &[Real], points: usize) -> Result<Differentiator, String> {
        let n = t.len();
        if n < 3 {
            return Err(format!("{n} samples; derivatives need at least 3"));
        }
        if points < 3 {
            return Err(format!(
                "a stencil of {points} points; at least 3 are needed"
            ));
        }
        let p = points.min(n);
        let mut out = Differentiator {
            start: Vec::with_capacity(n),
            points: p,
            first: Vec::with_capacity(n * p),
            second: Vec::with_capacity(n * p),
        };
        for i in 0..n {
            // the p samples nearest to i: centred, shifted inwards at the ends
            let s = i.saturating_sub(p / 2).min(n - p);
            let [_, w1, w2] = fornberg_weights(t[i], &t[s..s + p]);
            out.start.push(s);
            out.first.extend(w1);
            out.second.extend(w2);
        }
        Ok(out)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.start.len()
    }

    /// True for an empty grid (never: [`new`](Self::new) needs 3 samples).
    pub fn is_empty(&self) -> bool {
        self.start.is_empty()
    }

    /// First and second derivatives of `x` (one value per sample) at every
    /// sample, `(ẋ, ẍ)`.
    ///
    /// # Errors
    /// A message if `x` has another number of samples than the grid.
    pub fn apply(&self, x: &[Real]) -> Result<(Vec<Real>, Vec<Real>), String> {
        if x.len() != self.len() {
            return Err(format!("{} samples against {} times", x.len(), self.len()));
        }
        let p = self.points;
        let dot =
            |w: &[Real], s: usize| -> Real { w.iter().zip(&x[s..s + p]).map(|(a, b)| a * b).sum() };
        Ok(self
            .start
            .iter()
            .enumerate()
            .map(|(i, &s)| {
                (
                    dot(&self.first[i * p..(i + 1) * p], s),
                    dot(&self.second[i * p..(i + 1) * p], s),
                )
            })
            .unzip())
    }
}
