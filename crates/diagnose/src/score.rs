//! The statistics of model diagnosis.
//!
//! A model predicts observations `y_i` with noise SD `sigma_i`; everything
//! here works in *whitened* units (divided by `sigma_i`, or by the noise
//! model's [`Whitener`]), so the residual `e = (y - pred) / sigma` is
//! dimensionless and has unit variance when the noise model is right.
//!
//! * `X` (n x p): whitened Jacobian of the predictions with respect to the
//!   fitted (nuisance) parameters; `Z` (n x k): whitened sensitivity of the
//!   predictions to the parameters `theta` of a mechanism the model lacks,
//!   at their off value `theta = 0`.
//! * [`score_test`]: the score (Lagrange multiplier) test of `H0: theta = 0`,
//!   `S = eᵀ Z⊥ (Z⊥ᵀ Z⊥)⁺ Z⊥ᵀ e ~ χ²(k')` with `Z⊥ = (I - P_X) Z`; the
//!   projections are taken from QR factorisations, never normal equations.
//! * [`chi2_sf`], [`chi2_isf`], [`noncentral_chi2_sf`], [`power`]: the
//!   chi-square distribution (own code: incomplete gamma, Lanczos ln Γ).
//! * [`holm`]: Holm-Bonferroni adjusted p-values over many candidates.
//! * [`cosine_matrix`], [`ambiguity_groups`]: which candidates the data
//!   cannot tell apart (canonical correlations of their sensitivities).
//! * [`NoiseModel`], [`estimate_noise`], [`whiten`], [`huber_weights`]: noise
//!   made of per-trial offsets, AR(1) within trials and rare outliers.

use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

// ---------------------------------------------------------------------------
// chi-square distribution
// ---------------------------------------------------------------------------

/// Lanczos approximation, g = 7, 9 terms (relative error ~1e-15).
const LANCZOS_G: f64 = 7.0;
const LANCZOS: [f64; 9] = [
    0.999_999_999_999_809_9,
    676.520_368_121_885_1,
    -1_259.139_216_722_402_8,
    771.323_428_777_653_1,
    -176.615_029_162_140_6,
    12.507_343_278_686_905,
    -0.138_571_095_265_720_12,
    9.984_369_578_019_572e-6,
    1.505_632_735_149_311_6e-7,
];

/// ln Γ(z) for z > 0 (Lanczos; reflection Γ(z)Γ(1-z) = π / sin(πz) below 1/2).
fn ln_gamma(z: f64) -> f64 {
    if z < 0.5 {
        (PI / (PI * z).sin()).ln() - ln_gamma(1.0 - z)
    } else {
        let z = z - 1.0;
        let t = z + LANCZOS_G + 0.5;
        let a = LANCZOS[1..]
            .iter()
            .enumerate()
            .fold(LANCZOS[0], |a, (i, c)| a + c / (z + (i + 1) as f64));
        0.5 * (2.0 * PI).ln() + (z + 0.5) * t.ln() - t + a.ln()
    }
}

/// Regularised upper incomplete gamma `Q(a, x) = Γ(a, x) / Γ(a)`, a > 0.
///
/// Series for `P = 1 - Q` when `x < a + 1`, else the continued fraction for
/// `Q` by the modified Lentz method (Numerical Recipes §6.2).
fn gamma_q(a: f64, x: f64) -> f64 {
    const EPS: f64 = 1e-16;
    const TINY: f64 = 1e-300;
    const MAX_ITER: usize = 100_000;
    if x.is_nan() || a.is_nan() || a <= 0.0 {
        return f64::NAN;
    }
    if x <= 0.0 {
        return 1.0;
    }
    if x.is_infinite() {
        return 0.0;
    }
    // x^a e^-x / Γ(a)
    let prefactor = (a * x.ln() - x - ln_gamma(a)).exp();
    if x < a + 1.0 {
        let (mut ap, mut term) = (a, 1.0 / a);
        let mut sum = term;
        for _ in 0..MAX_ITER {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * EPS {
                break;
            }
        }
        (1.0 - sum * prefactor).max(0.0)
    } else {
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / TINY;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..MAX_ITER {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < TINY {
                d = TINY;
            }
            c = b + an / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < EPS {
                break;
            }
        }
        prefactor * h
    }
}

/// Chi-square survival function `P(χ²(k) > x) = Q(k/2, x/2)` (regularised
/// upper incomplete gamma). 1 for `x <= 0`, 0 for `x = ∞`, NaN for `k <= 0`
/// or NaN input; underflows to 0 (never NaN) for huge `x`. Relative accuracy
/// ~1e-13 for k in [1, 50], x in [0, 500].
pub fn chi2_sf(x: f64, k: f64) -> f64 {
    gamma_q(0.5 * k, 0.5 * x)
}

/// Inverse survival function: the `x` with `chi2_sf(x, k) = alpha`, i.e. the
/// critical value of a level-`alpha` test (bisection, relative tolerance
/// 1e-14). NaN unless `0 < alpha < 1` and `k > 0`.
pub fn chi2_isf(alpha: f64, k: f64) -> f64 {
    if !(alpha > 0.0 && alpha < 1.0 && k > 0.0) {
        return f64::NAN;
    }
    let mut hi = k.max(1.0);
    while chi2_sf(hi, k) > alpha {
        hi *= 2.0;
    }
    let mut lo = 0.0;
    while hi - lo > 1e-14 * hi {
        let mid = 0.5 * (lo + hi);
        if chi2_sf(mid, k) > alpha {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Non-central chi-square survival function `P(χ²(k, λ) > x)` as the Poisson
/// mixture `Σ_j Pois(j; λ/2) Q(k/2 + j, x/2)` (summed around the mode).
pub fn noncentral_chi2_sf(x: f64, k: f64, lambda: f64) -> f64 {
    if lambda.is_nan() || lambda < 0.0 {
        return f64::NAN;
    }
    if lambda == 0.0 {
        return chi2_sf(x, k);
    }
    let m = 0.5 * lambda;
    let mode = m.floor();
    let width = (12.0 * m.sqrt() + 30.0).ceil();
    let lo = (mode - width).max(0.0) as usize;
    let hi = (mode + width) as usize;
    let mut sum = 0.0;
    for j in lo..=hi {
        let j = j as f64;
        let log_w = -m + j * m.ln() - ln_gamma(j + 1.0);
        sum += log_w.exp() * gamma_q(0.5 * k + j, 0.5 * x);
    }
    sum.min(1.0)
}

/// Power of the level-`alpha` chi-square test with `dof` degrees of freedom
/// against the non-centrality `lambda` (see [`noncentrality`]):
/// `P(χ²(dof, λ) > χ²_{1-α}(dof))`. Equals `alpha` at `lambda = 0`; 0 when
/// `dof = 0` (nothing to test).
pub fn power(lambda: f64, dof: usize, alpha: f64) -> f64 {
    if dof == 0 {
        return 0.0;
    }
    let k = dof as f64;
    noncentral_chi2_sf(chi2_isf(alpha, k), k, lambda)
}

// ---------------------------------------------------------------------------
// projections and the score test
// ---------------------------------------------------------------------------

/// Numerical rank tolerance: a direction counts when its component
/// orthogonal to the others is larger than this fraction of its norm (columns
/// are scaled to unit norm first, so the units of the parameters don't
/// matter). ~sqrt(machine epsilon).
pub const RANK_TOL: f64 = 1e-8;

/// `a` with every column scaled to unit Euclidean norm (zero columns stay 0).
fn unit_columns(a: MatRef<f64>) -> Mat<f64> {
    let mut out = a.to_owned();
    for j in 0..out.ncols() {
        let norm = out.col(j).norm_l2();
        if norm > 0.0 && norm.is_finite() {
            for i in 0..out.nrows() {
                out[(i, j)] /= norm;
            }
        }
    }
    out
}

/// Orthonormal basis (n x r) of the numerical column space of `a`: the first
/// r columns of Q of a column-pivoted QR, r = number of |R_jj| > [`RANK_TOL`]
/// (absolute: scale the columns of `a` beforehand).
fn basis(a: MatRef<f64>) -> Mat<f64> {
    let (n, k) = a.shape();
    if n == 0 || k == 0 {
        return Mat::zeros(n, 0);
    }
    let qr = a.col_piv_qr();
    let r = qr.R();
    let rank = (0..n.min(k))
        .take_while(|&j| r[(j, j)].abs() > RANK_TOL)
        .count();
    qr.compute_thin_Q().subcols(0, rank).to_owned()
}

/// `a - Q (Qᵀ a)` for an orthonormal `q`, applied twice (re-orthogonalisation
/// keeps the result orthogonal to working precision).
fn project_out(q: MatRef<f64>, a: MatRef<f64>) -> Mat<f64> {
    let mut out = a.to_owned();
    if q.ncols() == 0 {
        return out;
    }
    for _ in 0..2 {
        let coef = q.transpose() * &out;
        out -= q * &coef;
    }
    out
}

/// Orthonormal basis of span(Z⊥), Z⊥ = (I - P_X) Z, with the rank measured
/// relative to the norms of Z's columns; also returns rank(X).
fn candidate_basis(x: MatRef<f64>, z: MatRef<f64>) -> (Mat<f64>, usize) {
    assert_eq!(x.nrows(), z.nrows(), "X and Z must have the same rows");
    let qx = basis(unit_columns(x).as_ref());
    let zp = project_out(qx.as_ref(), unit_columns(z).as_ref());
    (basis(zp.as_ref()), qx.ncols())
}

/// The candidate's sensitivity orthogonal to the fitted parameters,
/// `Z⊥ = (I - P_X) Z` (n x k, same units as `z`), with `P_X` the projection
/// onto the column space of `x` (from a column-pivoted QR; a rank-deficient
/// `x` is fine, and `x` may have no columns).
pub fn orthogonal_sensitivity(x: MatRef<f64>, z: MatRef<f64>) -> Mat<f64> {
    assert_eq!(x.nrows(), z.nrows(), "X and Z must have the same rows");
    let qx = basis(unit_columns(x).as_ref());
    project_out(qx.as_ref(), z)
}

/// Non-centrality of the score statistic for a hypothesised effect
/// `theta` (k values, the candidate's parameter units):
/// `λ = |Z⊥ θ|²` (whitened units). Under that effect `S ~ χ²(k', λ)`; the
/// chance of detecting it is [`power`]`(λ, k', α)`.
pub fn noncentrality(x: MatRef<f64>, z: MatRef<f64>, theta: &[f64]) -> f64 {
    assert_eq!(
        theta.len(),
        z.ncols(),
        "theta must have one value per column of Z"
    );
    let zp = orthogonal_sensitivity(x, z);
    (0..zp.nrows())
        .map(|i| {
            let v: f64 = theta.iter().enumerate().map(|(j, t)| zp[(i, j)] * t).sum();
            v * v
        })
        .sum()
}

/// Whitened residual predicted after adding the candidate and refitting
/// (one Gauss-Newton step from the fit): `e - P_{Z⊥} e`. Its squared norm is
/// `eᵀe - S`. Map it back to physical units with `sigma` (or
/// [`Whitener::color`] then `sigma`).
pub fn predicted_residual(e: &[f64], x: MatRef<f64>, z: MatRef<f64>) -> Vec<f64> {
    assert_eq!(e.len(), z.nrows(), "e and Z must have the same rows");
    let (qz, _) = candidate_basis(x, z);
    let ec = faer::ColRef::from_slice(e);
    let fitted = &qz * (qz.transpose() * ec);
    e.iter().enumerate().map(|(i, v)| v - fitted[i]).collect()
}

/// Result of the score test of one candidate mechanism (`H0: θ = 0`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScoreTest {
    /// `S = eᵀ Z⊥ (Z⊥ᵀ Z⊥)⁺ Z⊥ᵀ e` (whitened units: dimensionless); ~χ²(dof)
    /// under H0 with unit-variance white noise.
    pub statistic: f64,
    /// `S / s²`, `s² = eᵀe / (n - p)` with `p = rank(X)`: for a noise scale
    /// that was estimated or may be misspecified (use this one then).
    pub scaled_statistic: f64,
    /// Degrees of freedom `k'`: numerical rank of `Z⊥` (≤ k; less when some
    /// combinations of the candidate's parameters are absorbed by the fit).
    pub dof: usize,
    /// `P(χ²(dof) > statistic)`.
    pub p_value: f64,
    /// `P(χ²(dof) > scaled_statistic)`.
    pub scaled_p_value: f64,
    /// `s = sqrt(eᵀe / (n - p))`: the residual scale in whitened units (≈ 1
    /// when the noise SD is right).
    pub noise_scale: f64,
    /// Share of the residual sum of squares the candidate would explain,
    /// `S / eᵀe` in [0, 1].
    pub explained_share: f64,
    /// Current RMSE `sqrt(eᵀe / n)` (whitened units).
    pub rmse: f64,
    /// RMSE predicted after adding the candidate, `sqrt((eᵀe - S) / n)`
    /// (whitened units).
    pub predicted_rmse: f64,
    /// Current RMSE in physical units, `sqrt(mean((sigma_i e_i)²))` (only
    /// from [`score_test_with_sigma`]).
    pub rmse_physical: Option<f64>,
    /// Predicted RMSE in physical units, `sqrt(mean((sigma_i r_i)²))` with
    /// `r` the [`predicted_residual`] (only from [`score_test_with_sigma`]).
    pub predicted_rmse_physical: Option<f64>,
    /// `Z⊥` is numerically zero (the candidate lies in the span of the
    /// fitted parameters): statistic 0, p-values 1, dof 0.
    pub undetectable: bool,
}

/// Score (Lagrange multiplier) test of a candidate with whitened
/// sensitivity `z` (n x k) against the fit with whitened Jacobian `x`
/// (n x p, p may be 0) and whitened residual `e` (n).
///
/// `S = eᵀ Z⊥ (Z⊥ᵀ Z⊥)⁺ Z⊥ᵀ e = |Q_zᵀ e|²` with `Q_z` an orthonormal basis
/// of span(Z⊥) from QR; `S ~ χ²(k')` under H0, `k'` the numerical rank of
/// `Z⊥` (see [`RANK_TOL`]). In a linear model with known unit noise `S`
/// equals the drop in the residual sum of squares when `Z` is added to the
/// fit (LM = LR). Panics if the dimensions disagree.
pub fn score_test(e: &[f64], x: MatRef<f64>, z: MatRef<f64>) -> ScoreTest {
    assert_eq!(e.len(), x.nrows(), "e and X must have the same rows");
    assert_eq!(e.len(), z.nrows(), "e and Z must have the same rows");
    let n = e.len();
    let (qz, p) = candidate_basis(x, z);
    let dof = qz.ncols();
    let ee: f64 = e.iter().map(|v| v * v).sum();
    let ec = faer::ColRef::from_slice(e);
    let s = if dof == 0 {
        0.0
    } else {
        (qz.transpose() * ec).squared_norm_l2().min(ee)
    };
    let s2 = if n > p { ee / (n - p) as f64 } else { 0.0 };
    let scaled = if s > 0.0 && s2 > 0.0 { s / s2 } else { 0.0 };
    let (p_value, scaled_p_value) = if dof == 0 {
        (1.0, 1.0)
    } else {
        (chi2_sf(s, dof as f64), chi2_sf(scaled, dof as f64))
    };
    let nf = (n as f64).max(1.0);
    ScoreTest {
        statistic: s,
        scaled_statistic: scaled,
        dof,
        p_value,
        scaled_p_value,
        noise_scale: s2.sqrt(),
        explained_share: if ee > 0.0 { s / ee } else { 0.0 },
        rmse: (ee / nf).sqrt(),
        predicted_rmse: ((ee - s).max(0.0) / nf).sqrt(),
        rmse_physical: None,
        predicted_rmse_physical: None,
        undetectable: dof == 0,
    }
}

/// [`score_test`] plus the RMSEs in physical units, for a diagonal whitening
/// `e_i = (y_i - pred_i) / sigma_i` (`sigma` in the observations' units).
pub fn score_test_with_sigma(
    e: &[f64],
    x: MatRef<f64>,
    z: MatRef<f64>,
    sigma: &[f64],
) -> ScoreTest {
    assert_eq!(
        e.len(),
        sigma.len(),
        "e and sigma must have the same length"
    );
    let mut t = score_test(e, x, z);
    let r = predicted_residual(e, x, z);
    let rms = |v: &[f64]| {
        let ss: f64 = v.iter().zip(sigma).map(|(a, s)| (a * s) * (a * s)).sum();
        (ss / (v.len() as f64).max(1.0)).sqrt()
    };
    t.rmse_physical = Some(rms(e));
    t.predicted_rmse_physical = Some(rms(&r));
    t
}

// ---------------------------------------------------------------------------
// multiplicity
// ---------------------------------------------------------------------------

/// Holm-Bonferroni adjusted p-values, in the input order: with the p-values
/// sorted ascending `p_(1) <= ... <= p_(m)`,
/// `p̃_(i) = max_{j <= i} min(1, (m - j + 1) p_(j))` (monotone, capped at 1).
/// Reject `H_i` at family-wise level α when `p̃_i <= α`. NaN counts as 1.
pub fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let clean: Vec<f64> = p
        .iter()
        .map(|&v| if v.is_nan() { 1.0 } else { v.clamp(0.0, 1.0) })
        .collect();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| clean[a].total_cmp(&clean[b]));
    let mut out = vec![0.0; m];
    let mut running: f64 = 0.0;
    for (rank, &i) in order.iter().enumerate() {
        running = running.max(((m - rank) as f64 * clean[i]).min(1.0));
        out[i] = running;
    }
    out
}

// ---------------------------------------------------------------------------
// collinearity
// ---------------------------------------------------------------------------

/// Default |cos| above which two candidates are called indistinguishable.
pub const DEFAULT_AMBIGUITY_THRESHOLD: f64 = 0.95;

/// Largest canonical correlations between the column spaces of orthonormal
/// bases: `σ_max(Q_iᵀ Q_j)`; 0 against an empty basis; diagonal 1 (0 for an
/// empty basis).
fn canonical_cosines(bases: &[Mat<f64>]) -> Vec<Vec<f64>> {
    let m = bases.len();
    let mut cos = vec![vec![0.0; m]; m];
    for i in 0..m {
        cos[i][i] = if bases[i].ncols() > 0 { 1.0 } else { 0.0 };
        for j in i + 1..m {
            let (a, b) = (&bases[i], &bases[j]);
            assert_eq!(a.nrows(), b.nrows(), "candidates must have the same rows");
            if a.ncols() == 0 || b.ncols() == 0 {
                continue;
            }
            let c = a.transpose() * b;
            let s = c
                .singular_values()
                .ok()
                .and_then(|s| s.first().copied())
                .unwrap_or_else(|| c.norm_l2());
            cos[i][j] = s.clamp(0.0, 1.0);
            cos[j][i] = cos[i][j];
        }
    }
    cos
}

/// |cos| of the angles between candidates' sensitivities: for candidates
/// `Z_i` (n x k_i), the largest canonical correlation between their column
/// spaces, `σ_max(Q_iᵀ Q_j)` with `Q` from thin QRs (for single columns
/// `|z_iᵀ z_j| / (|z_i| |z_j|)`). Pass the *orthogonalised* sensitivities
/// ([`orthogonal_sensitivity`]) and leave out undetectable candidates (their
/// numerically-zero `Z⊥` has no meaningful direction), or use
/// [`orthogonal_cosine_matrix`], which does both.
pub fn cosine_matrix(zs: &[Mat<f64>]) -> Vec<Vec<f64>> {
    let bases: Vec<Mat<f64>> = zs
        .iter()
        .map(|z| basis(unit_columns(z.as_ref()).as_ref()))
        .collect();
    canonical_cosines(&bases)
}

/// [`cosine_matrix`] of the candidates' raw sensitivities `zs` after
/// projecting out the fitted parameters `x`; an undetectable candidate gets
/// 0 everywhere (including its diagonal).
pub fn orthogonal_cosine_matrix(x: MatRef<f64>, zs: &[Mat<f64>]) -> Vec<Vec<f64>> {
    let bases: Vec<Mat<f64>> = zs
        .iter()
        .map(|z| candidate_basis(x, z.as_ref()).0)
        .collect();
    canonical_cosines(&bases)
}

/// Groups of candidates the data cannot tell apart: connected components of
/// the graph with an edge where `|cos| > threshold` (usually
/// [`DEFAULT_AMBIGUITY_THRESHOLD`]). Every index is in exactly one group
/// (singletons included); groups are sorted, ordered by their first index.
pub fn ambiguity_groups(cos: &[Vec<f64>], threshold: f64) -> Vec<Vec<usize>> {
    let m = cos.len();
    let mut group = vec![usize::MAX; m];
    let mut groups = Vec::new();
    for start in 0..m {
        if group[start] != usize::MAX {
            continue;
        }
        let id = groups.len();
        let mut members = vec![start];
        group[start] = id;
        let mut stack = vec![start];
        while let Some(i) = stack.pop() {
            for j in 0..m {
                if group[j] == usize::MAX && j != i && cos[i][j].abs() > threshold {
                    group[j] = id;
                    members.push(j);
                    stack.push(j);
                }
            }
        }
        members.sort_unstable();
        groups.push(members);
    }
    groups
}

// ---------------------------------------------------------------------------
// noise model
// ---------------------------------------------------------------------------

/// Bound on |ρ| (the AR(1) whitening divides by sqrt(1 - ρ²)).
pub const RHO_MAX: f64 = 0.99;
/// Outliers: |residual - trial median| beyond this many robust SDs.
pub const OUTLIER_ROBUST_SDS: f64 = 5.0;
/// Huber tuning constant (in robust SDs of the whitened residual).
pub const HUBER_C: f64 = 2.5;
/// MAD to SD for Gaussian data.
const MAD_TO_SD: f64 = 1.482_602_218_505_602;

/// Noise of residuals grouped in trials (each trial in measurement order):
/// `e_it = u_i + w_it` with a per-trial offset `u_i ~ N(0, τ²)` and AR(1)
/// noise `w_t = ρ w_{t-1} + ε_t`, `Var(w) = sd²`, plus rare outliers. The
/// covariance of one trial is `C = τ² 11ᵀ + sd² R(ρ)`, `R_ij = ρ^|i-j|`.
/// Units: those of the residuals given to [`estimate_noise`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoiseModel {
    /// SD τ of the per-trial offset.
    pub tau: f64,
    /// Marginal SD of the within-trial noise, `sqrt(Var(w))`.
    pub sd: f64,
    /// Lag-1 autocorrelation ρ of the within-trial noise, |ρ| <= [`RHO_MAX`].
    pub rho: f64,
    /// Residuals farther than this from their trial's median were treated as
    /// outliers and left out of the estimate ([`OUTLIER_ROBUST_SDS`] robust
    /// SDs; ∞ when the robust SD is 0).
    pub outlier_threshold: f64,
}

impl NoiseModel {
    /// The dense covariance `C = τ² 11ᵀ + sd² R(ρ)` of a trial of `len` rows.
    pub fn covariance(&self, len: usize) -> Mat<f64> {
        let (t2, s2) = (self.tau * self.tau, self.sd * self.sd);
        Mat::from_fn(len, len, |i, j| {
            t2 + s2 * self.rho.powi(i.abs_diff(j) as i32)
        })
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_unstable_by(f64::total_cmp);
    let h = v.len() / 2;
    if v.len() % 2 == 1 {
        v[h]
    } else {
        0.5 * (v[h - 1] + v[h])
    }
}

/// Robust SD: 1.4826 x the median absolute deviation from the median.
pub fn robust_sd(v: &[f64]) -> f64 {
    let mut w = v.to_vec();
    let m = median(&mut w);
    let mut dev: Vec<f64> = v.iter().map(|x| (x - m).abs()).collect();
    MAD_TO_SD * median(&mut dev)
}

/// Expected within-trial moments of a trial of `t` rows of AR(1) noise with
/// unit variance after removing the trial mean (`d = M w`, `M = I - 11ᵀ/t`):
/// `(E dᵀd, E Σ d_t d_{t-1}, Var(w̄))` =
/// `(t - 1ᵀR1/t, (t-1)ρ - 2 (R1)·(A1)/t + (t-1) 1ᵀR1/t², 1ᵀR1/t²)` with
/// `A` the symmetric lag-1 matrix (1/2 off the diagonal).
fn ar1_moments(t: usize, rho: f64) -> (f64, f64, f64) {
    if t == 0 {
        return (0.0, 0.0, 0.0);
    }
    // (R1)_j = f_j + g_j - 1, f_j = 1 + ρ f_{j-1}, g_j = 1 + ρ g_{j+1}
    let mut r1 = vec![0.0; t];
    let mut f = 0.0;
    for v in r1.iter_mut() {
        f = 1.0 + rho * f;
        *v = f - 1.0;
    }
    let mut g = 0.0;
    for v in r1.iter_mut().rev() {
        g = 1.0 + rho * g;
        *v += g;
    }
    let tf = t as f64;
    let s_r: f64 = r1.iter().sum();
    let r1_a = if t == 1 {
        0.0
    } else {
        s_r - 0.5 * (r1[0] + r1[t - 1])
    };
    let e0 = tf - s_r / tf;
    let e1 = (tf - 1.0) * rho - 2.0 * r1_a / tf + (tf - 1.0) * s_r / (tf * tf);
    (e0, e1, s_r / (tf * tf))
}

/// Method-of-moments estimate of the [`NoiseModel`] from residuals grouped
/// by trial (each `Vec` one trial, in measurement order).
///
/// 1. Outliers: deviations from the trial median beyond 5 robust SDs
///    (1.4826 MAD, pooled) are dropped (the trial's sequence closes up).
/// 2. With trial means `ē_i` and deviations `d = e - ē_i`, pooled over
///    trials: `Q0 = Σ d²`, `Q1 = Σ d_t d_{t-1}`. ρ solves
///    `Q1/Q0 = Σ E1_i(ρ) / Σ E0_i(ρ)` (exact expectations under AR(1) with
///    the mean removed, so no small-sample bias), and `sd² = Q0 / Σ E0_i(ρ)`.
/// 3. `τ² = max(0, var(ē_i) - sd² mean_i(1ᵀR1/T_i²))`: the variance of the
///    trial means less the part the within-trial noise contributes.
///
/// Trials of one row inform only τ; τ = 0 with fewer than two trials. The
/// residuals' own fitted-parameter loss (p of n) is ignored.
pub fn estimate_noise(residuals_by_trial: &[Vec<f64>]) -> NoiseModel {
    let mut dev = Vec::new();
    for trial in residuals_by_trial {
        let m = median(&mut trial.clone());
        dev.extend(trial.iter().map(|v| v - m));
    }
    let rsd = robust_sd(&dev);
    let threshold = if rsd > 0.0 {
        OUTLIER_ROBUST_SDS * rsd
    } else {
        f64::INFINITY
    };
    let kept: Vec<Vec<f64>> = residuals_by_trial
        .iter()
        .map(|trial| {
            let m = median(&mut trial.clone());
            trial
                .iter()
                .copied()
                .filter(|v| v.is_finite() && (v - m).abs() <= threshold)
                .collect()
        })
        .filter(|t: &Vec<f64>| !t.is_empty())
        .collect();

    let means: Vec<f64> = kept
        .iter()
        .map(|t| t.iter().sum::<f64>() / t.len() as f64)
        .collect();
    let (mut q0, mut q1) = (0.0, 0.0);
    for (t, m) in kept.iter().zip(&means) {
        let d: Vec<f64> = t.iter().map(|v| v - m).collect();
        q0 += d.iter().map(|v| v * v).sum::<f64>();
        q1 += d.windows(2).map(|w| w[0] * w[1]).sum::<f64>();
    }
    let sums = |rho: f64| {
        kept.iter().fold((0.0, 0.0, 0.0), |(a, b, c), t| {
            let (e0, e1, v) = ar1_moments(t.len(), rho);
            (a + e0, b + e1, c + v)
        })
    };
    let rho = if q0 > 0.0 {
        let ratio = q1 / q0;
        let f = |rho: f64| {
            let (e0, e1, _) = sums(rho);
            e1 - ratio * e0
        };
        let (mut lo, mut hi) = (-RHO_MAX, RHO_MAX);
        let (flo, fhi) = (f(lo), f(hi));
        if flo >= 0.0 {
            lo
        } else if fhi <= 0.0 {
            hi
        } else {
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if f(mid) < 0.0 { lo = mid } else { hi = mid }
            }
            0.5 * (lo + hi)
        }
    } else {
        0.0
    };
    let (e0, _, var_mean) = sums(rho);
    let s2 = if e0 > 0.0 { q0 / e0 } else { 0.0 };
    let nt = means.len();
    let tau2 = if nt >= 2 {
        let grand = means.iter().sum::<f64>() / nt as f64;
        let v = means.iter().map(|m| (m - grand).powi(2)).sum::<f64>() / (nt - 1) as f64;
        (v - s2 * var_mean / nt as f64).max(0.0)
    } else {
        0.0
    };
    NoiseModel {
        tau: tau2.sqrt(),
        sd: s2.sqrt(),
        rho,
        outlier_threshold: threshold,
    }
}

/// Whitening for a [`NoiseModel`] over rows grouped in consecutive trials
/// (block diagonal). Per trial the transform is
/// `G = (1/sd) (I - κ b bᵀ/|b|²) W`: `W` the Prais-Winsten transform
/// (`(Wx)_1 = x_1`, `(Wx)_t = (x_t - ρ x_{t-1}) / sqrt(1-ρ²)`, so
/// `W R Wᵀ = I`), `b = W1`, and `κ = 1 - 1/sqrt(1 + (τ/sd)² |b|²)` the
/// rank-one update that removes the offset. Then `G C Gᵀ = I` exactly, in
/// O(rows). `G` is not the inverse Cholesky factor `L⁻¹` but differs from it
/// by an orthogonal factor, so every score statistic and least-squares fit
/// is the same.
#[derive(Debug, Clone, PartialEq)]
pub struct Whitener {
    model: NoiseModel,
    lengths: Vec<usize>,
}

/// The [`Whitener`] of `model` for trials of `trial_lengths` rows (in the
/// order of the rows). ρ is clamped to ±[`RHO_MAX`]. Panics unless
/// `model.sd > 0` and `model.tau >= 0` are finite.
pub fn whiten(model: &NoiseModel, trial_lengths: &[usize]) -> Whitener {
    assert!(
        model.sd > 0.0 && model.sd.is_finite(),
        "noise sd must be positive"
    );
    assert!(
        model.tau >= 0.0 && model.tau.is_finite(),
        "noise tau must be >= 0"
    );
    let mut model = *model;
    model.rho = model.rho.clamp(-RHO_MAX, RHO_MAX);
    Whitener {
        model,
        lengths: trial_lengths.to_vec(),
    }
}

impl Whitener {
    /// Number of rows (sum of the trial lengths).
    pub fn len(&self) -> usize {
        self.lengths.iter().sum()
    }

    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Per trial of `t` rows: `(sqrt(1-ρ²), β = (1-ρ)/sqrt(1-ρ²), |b|², κ)`.
    fn constants(&self, t: usize) -> (f64, f64, f64, f64) {
        let NoiseModel { tau, sd, rho, .. } = self.model;
        let c = (1.0 - rho * rho).sqrt();
        let beta = (1.0 - rho) / c;
        let bb = 1.0 + (t.saturating_sub(1)) as f64 * beta * beta;
        let kappa = 1.0 - 1.0 / (1.0 + (tau / sd).powi(2) * bb).sqrt();
        (c, beta, bb, kappa)
    }

    fn whiten_in_place(&self, v: &mut [f64]) {
        assert_eq!(v.len(), self.len(), "vector length must match the trials");
        let (rho, sd) = (self.model.rho, self.model.sd);
        let mut start = 0;
        for &t in &self.lengths {
            let x = &mut v[start..start + t];
            start += t;
            if t == 0 {
                continue;
            }
            let (c, beta, bb, kappa) = self.constants(t);
            for i in (1..t).rev() {
                x[i] = (x[i] - rho * x[i - 1]) / c;
            }
            let f = kappa * (x[0] + beta * x[1..].iter().sum::<f64>()) / bb;
            x[0] = (x[0] - f) / sd;
            for xi in &mut x[1..] {
                *xi = (*xi - f * beta) / sd;
            }
        }
    }

    /// `G v`: the whitened vector (e.g. residuals `r` -> `e`, unit variance
    /// and uncorrelated under the model). Panics on a length mismatch.
    pub fn apply(&self, v: &[f64]) -> Vec<f64> {
        let mut out = v.to_vec();
        self.whiten_in_place(&mut out);
        out
    }

    /// `G M`: every column whitened (e.g. the Jacobian `X` and sensitivity `Z`).
    pub fn apply_columns(&self, m: MatRef<f64>) -> Mat<f64> {
        let mut out = m.to_owned();
        let mut col = vec![0.0; m.nrows()];
        for j in 0..m.ncols() {
            for (i, c) in col.iter_mut().enumerate() {
                *c = m[(i, j)];
            }
            self.whiten_in_place(&mut col);
            for (i, c) in col.iter().enumerate() {
                out[(i, j)] = *c;
            }
        }
        out
    }

    /// `G⁻¹ v`: back from whitened to residual units (e.g. a
    /// [`predicted_residual`]).
    pub fn color(&self, v: &[f64]) -> Vec<f64> {
        assert_eq!(v.len(), self.len(), "vector length must match the trials");
        let (rho, sd) = (self.model.rho, self.model.sd);
        let mut out = v.to_vec();
        let mut start = 0;
        for &t in &self.lengths {
            let x = &mut out[start..start + t];
            start += t;
            if t == 0 {
                continue;
            }
            let (c, beta, bb, kappa) = self.constants(t);
            // (I - κP)⁻¹ = I + κ/(1-κ) P
            let f = kappa / (1.0 - kappa) * sd * (x[0] + beta * x[1..].iter().sum::<f64>()) / bb;
            x[0] = sd * x[0] + f;
            for xi in &mut x[1..] {
                *xi = sd * *xi + f * beta;
            }
            for i in 1..t {
                x[i] = rho * x[i - 1] + c * x[i];
            }
        }
        out
    }
}

/// Huber weights of whitened residuals, for downweighting outliers in the
/// score test and refits (this module's outlier rule downstream of
/// [`estimate_noise`], which excludes beyond 5 robust SDs). With
/// `u_i = (r_i - median(r)) / s`, `s` the robust SD (1.4826 MAD) of `r`:
/// `w_i = 1` for `|u_i| <= c`, else `c / |u_i|` (usually `c =`
/// [`HUBER_C`]). Multiply the rows of `e`, `X` and `Z` by `sqrt(w_i)`. All 1
/// when the robust SD is 0.
pub fn huber_weights(whitened: &[f64], c: f64) -> Vec<f64> {
    let s = robust_sd(whitened);
    let centre = median(&mut whitened.to_vec());
    whitened
        .iter()
        .map(|r| {
            let u = ((r - centre) / s).abs();
            if s > 0.0 && u > c { c / u } else { 1.0 }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_gamma_matches_factorials_and_half_integers() {
        let mut fact: f64 = 1.0;
        for n in 1..30 {
            // Γ(n) = (n-1)!
            assert!((ln_gamma(n as f64) - fact.ln()).abs() < 1e-13 * fact.ln().max(1.0));
            fact *= n as f64;
        }
        assert!((ln_gamma(0.5) - PI.sqrt().ln()).abs() < 1e-14);
        assert!((ln_gamma(0.25) - 3.625_609_908_221_908_f64.ln()).abs() < 1e-13);
    }

    #[test]
    fn ar1_moments_match_dense_traces() {
        for &(t, rho) in &[(1usize, 0.3f64), (2, 0.5), (7, -0.4), (25, 0.8)] {
            let tf = t as f64;
            let r = |i: usize, j: usize| rho.powi(i.abs_diff(j) as i32);
            let m = |i: usize, j: usize| if i == j { 1.0 } else { 0.0 } - 1.0 / tf;
            // M R M
            let mut mrm = vec![vec![0.0; t]; t];
            for i in 0..t {
                for j in 0..t {
                    mrm[i][j] = (0..t)
                        .flat_map(|a| (0..t).map(move |b| (a, b)))
                        .map(|(a, b)| m(i, a) * r(a, b) * m(b, j))
                        .sum();
                }
            }
            let e0: f64 = (0..t).map(|i| mrm[i][i]).sum();
            let e1: f64 = (1..t).map(|i| mrm[i][i - 1]).sum();
            let v: f64 = (0..t)
                .flat_map(|i| (0..t).map(move |j| r(i, j)))
                .sum::<f64>()
                / (tf * tf);
            let (a0, a1, av) = ar1_moments(t, rho);
            assert!((a0 - e0).abs() < 1e-12, "{t} {rho}: {a0} {e0}");
            assert!((a1 - e1).abs() < 1e-12, "{t} {rho}: {a1} {e1}");
            assert!((av - v).abs() < 1e-12);
        }
    }
}
