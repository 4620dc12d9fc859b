//! Helpers shared by the integrators' tests.

use digitus_math::Real;

/// The least-squares slope of ys on xs (a convergence order from log-log
/// pairs).
pub fn slope(xs: &[Real], ys: &[Real]) -> Real {
    let n = xs.len() as Real;
    let (mx, my) = (xs.iter().sum::<Real>() / n, ys.iter().sum::<Real>() / n);
    xs.iter()
        .zip(ys)
        .map(|(x, y)| (x - mx) * (y - my))
        .sum::<Real>()
        / xs.iter().map(|x| (x - mx) * (x - mx)).sum::<Real>()
}
