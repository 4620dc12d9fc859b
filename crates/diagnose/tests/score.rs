//! Tests of the diagnosis statistics (crates/diagnose/src/score.rs): the
//! chi-square distribution against closed forms and numerical integration,
//! the score test against brute-force least squares and by Monte Carlo, Holm,
//! collinearity, and the trial noise model.

use digitus_diagnose::score::*;
use faer::Mat;
use faer::prelude::SolveLstsq;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample(StandardNormal)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

// ---------------------------------------------------------------------------
// chi-square
// ---------------------------------------------------------------------------

/// ln Γ(k/2) exactly from Γ(1) = 1, Γ(1/2) = √π and Γ(a+1) = a Γ(a).
fn ln_gamma_half(k: u32) -> f64 {
    let (mut a, mut lg) = if k % 2 == 0 {
        (1.0, 0.0)
    } else {
        (0.5, 0.5 * std::f64::consts::PI.ln())
    };
    while a < k as f64 / 2.0 - 0.25 {
        lg += a.ln();
        a += 1.0;
    }
    lg
}

#[test]
fn chi2_sf_known_quantiles() {
    assert!(rel(chi2_sf(3.841458820694124, 1.0), 0.05) < 1e-11);
    assert!(rel(chi2_sf(5.991464547107979, 2.0), 0.05) < 1e-11);
    assert!(rel(chi2_sf(18.307038053275146, 10.0), 0.05) < 1e-11);
    assert!(rel(chi2_isf(0.05, 1.0), 3.841458820694124) < 1e-12);
    assert!(rel(chi2_isf(0.05, 10.0), 18.307038053275146) < 1e-12);
}

#[test]
fn chi2_sf_edges() {
    for k in [1.0, 2.0, 7.0, 50.0] {
        assert_eq!(chi2_sf(0.0, k), 1.0);
        assert_eq!(chi2_sf(-3.0, k), 1.0);
        assert_eq!(chi2_sf(f64::INFINITY, k), 0.0);
        for x in [500.0, 2000.0, 1e5, 1e300] {
            let q = chi2_sf(x, k);
            assert!(q.is_finite() && (0.0..1e-70).contains(&q), "{x} {k}: {q}");
        }
    }
    assert!(chi2_sf(1.0, 0.0).is_nan());
    assert!(chi2_sf(f64::NAN, 3.0).is_nan());
    // k = 2: exp(-x/2), tiny but positive at x = 500
    assert!(rel(chi2_sf(500.0, 2.0), (-250.0f64).exp()) < 1e-12);
}

#[test]
fn chi2_sf_even_k_closed_form() {
    // Q(m, y) = e^-y Σ_{j<m} y^j / j!  for integer m = k/2
    let mut worst: f64 = 0.0;
    for m in 1..=25u32 {
        for i in 0..=500 {
            let x = i as f64;
            let y = x / 2.0;
            let exact: f64 = if x == 0.0 {
                1.0
            } else {
                let mut ln_fact = 0.0;
                (0..m)
                    .map(|j| {
                        if j > 0 {
                            ln_fact += (j as f64).ln();
                        }
                        (-y + j as f64 * y.ln() - ln_fact).exp()
                    })
                    .sum()
            };
            worst = worst.max(rel(chi2_sf(x, 2.0 * m as f64), exact));
        }
    }
    assert!(worst < 1e-10, "worst relative error {worst:e}");
}

#[test]
fn chi2_sf_odd_k_recurrence() {
    // Q(a+1, y) = Q(a, y) + y^a e^-y / Γ(a+1), a = k/2: ties odd k together
    // across the series / continued-fraction switch
    let mut worst: f64 = 0.0;
    for k in (1..=49u32).step_by(2) {
        for i in 1..=250 {
            let x = 2.0 * i as f64;
            let y = x / 2.0;
            let a = k as f64 / 2.0;
            let step = (a * y.ln() - y - ln_gamma_half(k + 2)).exp();
            worst = worst.max(rel(chi2_sf(x, k as f64 + 2.0), chi2_sf(x, k as f64) + step));
        }
    }
    assert!(worst < 1e-10, "worst relative error {worst:e}");
}

#[test]
fn chi2_sf_matches_integrated_density() {
    // sf(a) - sf(b) = ∫_a^b t^{k/2-1} e^{-t/2} / (2^{k/2} Γ(k/2)) dt (Simpson)
    for &(k, a, b) in &[
        (1u32, 0.5, 6.0),
        (3, 1.0, 20.0),
        (10, 2.0, 40.0),
        (50, 30.0, 90.0),
        (4, 100.0, 160.0),
    ] {
        let kf = k as f64;
        let ln_norm = 0.5 * kf * 2f64.ln() + ln_gamma_half(k);
        let f = |t: f64| ((0.5 * kf - 1.0) * t.ln() - 0.5 * t - ln_norm).exp();
        let n = 200_000;
        let h = (b - a) / n as f64;
        let mut s = f(a) + f(b);
        for i in 1..n {
            s += if i % 2 == 1 { 4.0 } else { 2.0 } * f(a + i as f64 * h);
        }
        let integral = s * h / 3.0;
        let diff = chi2_sf(a, kf) - chi2_sf(b, kf);
        assert!(
            rel(diff, integral) < 1e-9,
            "k {k}: {diff:e} vs {integral:e}"
        );
    }
}

#[test]
fn power_is_alpha_at_zero_and_rises() {
    for dof in [1, 2, 5] {
        assert!(rel(power(0.0, dof, 0.05), 0.05) < 1e-9);
        let mut last = 0.05;
        for lambda in [0.5, 2.0, 8.0, 30.0] {
            let p = power(lambda, dof, 0.05);
            assert!(p > last && p < 1.0);
            last = p;
        }
    }
    // textbook: λ = 7.85 gives 80 % power for one dof at α = 0.05
    assert!((power(7.849, 1, 0.05) - 0.80).abs() < 1e-3);
    assert_eq!(power(5.0, 0, 0.05), 0.0);
    // non-central mixture agrees with the central one at k + 2j shifts
    assert!(noncentral_chi2_sf(3.0, 2.0, 1e-300) - chi2_sf(3.0, 2.0) < 1e-12);
}

// ---------------------------------------------------------------------------
// score test
// ---------------------------------------------------------------------------

fn random_mat(rng: &mut ChaCha8Rng, n: usize, k: usize) -> Mat<f64> {
    Mat::from_fn(n, k, |_, _| normal(rng))
}

/// Residual of the least-squares fit of `y` on `x` (faer QR).
fn ols_residual(x: &Mat<f64>, y: &[f64]) -> Vec<f64> {
    if x.ncols() == 0 {
        return y.to_vec();
    }
    let ym = Mat::from_fn(y.len(), 1, |i, _| y[i]);
    let b = x.qr().solve_lstsq(&ym);
    let fit = x * &b;
    y.iter().enumerate().map(|(i, v)| v - fit[(i, 0)]).collect()
}

/// Residual sum of squares of `y` on the columns `a` by the normal equations
/// and Gaussian elimination with partial pivoting (independent of QR).
fn rss_normal_equations(a: &[Vec<f64>], y: &[f64]) -> f64 {
    let p = a.len();
    let dot = |u: &[f64], v: &[f64]| u.iter().zip(v).map(|(x, y)| x * y).sum::<f64>();
    let mut m: Vec<Vec<f64>> = (0..p)
        .map(|i| {
            let mut row: Vec<f64> = (0..p).map(|j| dot(&a[i], &a[j])).collect();
            row.push(dot(&a[i], y));
            row
        })
        .collect();
    for c in 0..p {
        let piv = (c..p)
            .max_by(|&i, &j| m[i][c].abs().total_cmp(&m[j][c].abs()))
            .unwrap();
        m.swap(c, piv);
        for r in c + 1..p {
            let f = m[r][c] / m[c][c];
            for j in c..=p {
                m[r][j] -= f * m[c][j];
            }
        }
    }
    let mut b = vec![0.0; p];
    for c in (0..p).rev() {
        b[c] = (m[c][p] - (c + 1..p).map(|j| m[c][j] * b[j]).sum::<f64>()) / m[c][c];
    }
    (0..y.len())
        .map(|i| {
            let r = y[i] - (0..p).map(|j| a[j][i] * b[j]).sum::<f64>();
            r * r
        })
        .sum()
}

fn columns(m: &Mat<f64>) -> Vec<Vec<f64>> {
    (0..m.ncols())
        .map(|j| (0..m.nrows()).map(|i| m[(i, j)]).collect())
        .collect()
}

#[test]
fn score_equals_drop_in_rss_linear_model() {
    let mut r = rng(1);
    for &(n, p, k, effect) in &[
        (60, 3, 1, 0.0),
        (60, 3, 2, 0.3),
        (40, 0, 2, 0.2),
        (100, 5, 3, 0.0),
    ] {
        let x = random_mat(&mut r, n, p);
        let z = random_mat(&mut r, n, k);
        let y: Vec<f64> = (0..n)
            .map(|i| {
                (0..p).map(|j| x[(i, j)] * (j as f64 + 1.0)).sum::<f64>()
                    + (0..k).map(|j| z[(i, j)] * effect).sum::<f64>()
                    + normal(&mut r)
            })
            .collect();
        let e = ols_residual(&x, &y);
        let t = score_test(&e, x.as_ref(), z.as_ref());
        let cols_x = columns(&x);
        let mut cols_xz = cols_x.clone();
        cols_xz.extend(columns(&z));
        let rss_x = rss_normal_equations(&cols_x, &y);
        let rss_xz = rss_normal_equations(&cols_xz, &y);
        assert!(
            rel(t.statistic, rss_x - rss_xz) < 1e-9,
            "{} vs {}",
            t.statistic,
            rss_x - rss_xz
        );
        assert_eq!(t.dof, k);
        assert!(!t.undetectable);
        let ee: f64 = e.iter().map(|v| v * v).sum();
        assert!(rel(t.explained_share, (rss_x - rss_xz) / ee) < 1e-9);
        assert!(rel(t.predicted_rmse, (rss_xz / n as f64).sqrt()) < 1e-9);
        assert!(rel(t.rmse, (ee / n as f64).sqrt()) < 1e-12);
        let s2 = ee / (n - p) as f64;
        assert!(rel(t.scaled_statistic, t.statistic / s2) < 1e-12);
        assert!(rel(t.p_value, chi2_sf(t.statistic, k as f64)) < 1e-12);
        // predicted residual is the residual of the refit with Z
        let xz = Mat::from_fn(
            n,
            p + k,
            |i, j| if j < p { x[(i, j)] } else { z[(i, j - p)] },
        );
        let refit = ols_residual(&xz, &y);
        let pred = predicted_residual(&e, x.as_ref(), z.as_ref());
        for (a, b) in pred.iter().zip(&refit) {
            assert!((a - b).abs() < 1e-10);
        }
        // physical units: sigma = 2 everywhere doubles the RMSEs
        let sigma = vec![2.0; n];
        let tp = score_test_with_sigma(&e, x.as_ref(), z.as_ref(), &sigma);
        assert!(rel(tp.rmse_physical.unwrap(), 2.0 * t.rmse) < 1e-12);
        assert!(rel(tp.predicted_rmse_physical.unwrap(), 2.0 * t.predicted_rmse) < 1e-9);
    }
}

#[test]
fn score_is_invariant_to_parameter_units() {
    let mut r = rng(2);
    let (n, p, k) = (80, 3, 2);
    let x = random_mat(&mut r, n, p);
    let z = random_mat(&mut r, n, k);
    let y: Vec<f64> = (0..n)
        .map(|i| x[(i, 0)] + 0.2 * z[(i, 1)] + normal(&mut r))
        .collect();
    let e = ols_residual(&x, &y);
    let t = score_test(&e, x.as_ref(), z.as_ref());
    let xs = Mat::from_fn(n, p, |i, j| x[(i, j)] * [1e-6, 1.0, 1e5][j]);
    let zs = Mat::from_fn(n, k, |i, j| z[(i, j)] * [1e7, 1e-4][j]);
    let ts = score_test(&e, xs.as_ref(), zs.as_ref());
    assert!(rel(ts.statistic, t.statistic) < 1e-9);
    assert_eq!(ts.dof, k);
}

/// Polynomial nuisance columns (1, s, s²) on s in [-1/2, 1/2].
fn poly_design(n: usize) -> Mat<f64> {
    Mat::from_fn(n, 3, |i, j| {
        (i as f64 / (n - 1) as f64 - 0.5).powi(j as i32)
    })
}

fn wave_design(n: usize, k: usize) -> Mat<f64> {
    Mat::from_fn(n, k, |i, j| {
        let s = i as f64 / (n - 1) as f64;
        if j == 0 {
            (2.0 * std::f64::consts::PI * 3.0 * s).sin()
        } else {
            (2.0 * std::f64::consts::PI * 5.0 * s).cos()
        }
    })
}

/// Rejection rates (unscaled, scaled) at level 0.05 over `reps` replicates of
/// y = X b + Z θ + N(0, 1).
fn rejection_rates(
    x: &Mat<f64>,
    z: &Mat<f64>,
    theta: &[f64],
    reps: usize,
    seed: u64,
) -> (f64, f64) {
    let mut r = rng(seed);
    let n = x.nrows();
    let (mut rej, mut rej_scaled) = (0, 0);
    for _ in 0..reps {
        let y: Vec<f64> = (0..n)
            .map(|i| {
                1.0 + 0.5 * x[(i, 1)]
                    + (0..z.ncols()).map(|j| z[(i, j)] * theta[j]).sum::<f64>()
                    + normal(&mut r)
            })
            .collect();
        let e = ols_residual(x, &y);
        let t = score_test(&e, x.as_ref(), z.as_ref());
        rej += usize::from(t.p_value < 0.05);
        rej_scaled += usize::from(t.scaled_p_value < 0.05);
    }
    (rej as f64 / reps as f64, rej_scaled as f64 / reps as f64)
}

#[test]
fn score_test_has_its_size_under_h0() {
    let x = poly_design(200);
    for k in [1, 2] {
        let z = wave_design(200, k);
        let (rate, scaled) = rejection_rates(&x, &z, &vec![0.0; k], 2000, 10 + k as u64);
        assert!((0.035..=0.065).contains(&rate), "k {k}: rate {rate}");
        assert!(
            (0.035..=0.065).contains(&scaled),
            "k {k}: scaled rate {scaled}"
        );
    }
}

#[test]
fn power_rises_with_the_effect_as_predicted() {
    let x = poly_design(200);
    let z = wave_design(200, 1);
    let mut last = 0.0;
    for (i, theta) in [0.0, 0.15, 0.3, 0.45].into_iter().enumerate() {
        let (rate, _) = rejection_rates(&x, &z, &[theta], 2000, 20 + i as u64);
        let lambda = noncentrality(x.as_ref(), z.as_ref(), &[theta]);
        let predicted = power(lambda, 1, 0.05);
        assert!(rate > last, "theta {theta}: rate {rate} after {last}");
        assert!(
            (rate - predicted).abs() < 0.035,
            "theta {theta}: rate {rate}, theory {predicted}"
        );
        last = rate;
    }
    assert!(last > 0.8);
}

#[test]
fn candidate_inside_the_fit_is_undetectable() {
    let mut r = rng(3);
    let n = 50;
    let x = random_mat(&mut r, n, 3);
    let e: Vec<f64> = (0..n).map(|_| normal(&mut r)).collect();
    // Z = combinations of X's columns
    let z = Mat::from_fn(n, 2, |i, j| x[(i, 0)] * 2.0 - x[(i, 2)] * (j as f64 + 0.5));
    let t = score_test(&e, x.as_ref(), z.as_ref());
    assert!(t.undetectable);
    assert_eq!(
        (t.statistic, t.p_value, t.scaled_p_value, t.dof),
        (0.0, 1.0, 1.0, 0)
    );
    assert_eq!(t.predicted_rmse, t.rmse);
    // all-zero and empty Z
    for z in [Mat::<f64>::zeros(n, 2), Mat::<f64>::zeros(n, 0)] {
        let t = score_test(&e, x.as_ref(), z.as_ref());
        assert!(t.undetectable && t.p_value == 1.0);
    }
    // one column inside, one outside: one testable direction
    let w = random_mat(&mut r, n, 1);
    let z = Mat::from_fn(n, 2, |i, j| if j == 0 { x[(i, 1)] } else { w[(i, 0)] });
    let t = score_test(&e, x.as_ref(), z.as_ref());
    assert!(!t.undetectable);
    assert_eq!(t.dof, 1);
    let t1 = score_test(&e, x.as_ref(), w.as_ref());
    assert!(rel(t.statistic, t1.statistic) < 1e-9);
    // a rank-deficient X (duplicated column) projects as its span
    let xd = Mat::from_fn(n, 4, |i, j| x[(i, j.min(2))]);
    let td = score_test(&e, xd.as_ref(), w.as_ref());
    assert!(rel(td.statistic, t1.statistic) < 1e-9);
}

#[test]
fn orthogonal_sensitivity_and_noncentrality() {
    let mut r = rng(4);
    let n = 30;
    let x = random_mat(&mut r, n, 2);
    let z = random_mat(&mut r, n, 2);
    let zp = orthogonal_sensitivity(x.as_ref(), z.as_ref());
    let xtz = x.transpose() * &zp;
    assert!(xtz.norm_l2() < 1e-12 * z.norm_l2());
    // Z - Z⊥ lies in span(X): adding it changes nothing
    let theta = [0.7, -1.3];
    let lambda: f64 = (0..n)
        .map(|i| (zp[(i, 0)] * theta[0] + zp[(i, 1)] * theta[1]).powi(2))
        .sum();
    assert!(rel(noncentrality(x.as_ref(), z.as_ref(), &theta), lambda) < 1e-12);
    // no nuisance parameters: Z⊥ = Z
    let none = Mat::<f64>::zeros(n, 0);
    let zp0 = orthogonal_sensitivity(none.as_ref(), z.as_ref());
    assert!((&zp0 - &z).norm_l2() < 1e-15);
}

// ---------------------------------------------------------------------------
// Holm
// ---------------------------------------------------------------------------

#[test]
fn holm_hand_worked() {
    // sorted: 0.005 (x4) 0.02, 0.01 (x3) 0.03, 0.03 (x2) 0.06, 0.04 (x1) 0.04 -> 0.06
    let adj = holm(&[0.01, 0.04, 0.03, 0.005]);
    let want = [0.03, 0.06, 0.06, 0.02];
    for (a, w) in adj.iter().zip(want) {
        assert!((a - w).abs() < 1e-15, "{adj:?}");
    }
    assert_eq!(holm(&[0.6, 0.7]), vec![1.0, 1.0]);
    assert_eq!(holm(&[0.5, 0.3]), vec![0.6, 0.6]);
    assert_eq!(holm(&[0.2]), vec![0.2]);
    assert!(holm(&[]).is_empty());
    assert_eq!(holm(&[f64::NAN, 0.01]), vec![1.0, 0.02]);
}

// ---------------------------------------------------------------------------
// collinearity
// ---------------------------------------------------------------------------

fn unit(n: usize, i: usize) -> Vec<f64> {
    (0..n).map(|j| if i == j { 1.0 } else { 0.0 }).collect()
}

fn from_cols(cols: &[Vec<f64>]) -> Mat<f64> {
    Mat::from_fn(cols[0].len(), cols.len(), |i, j| cols[j][i])
}

#[test]
fn cosines_of_known_angles() {
    let n = 6;
    let phi: f64 = 0.3;
    let (e1, e2, e3) = (unit(n, 0), unit(n, 1), unit(n, 2));
    let mix = |a: &[f64], b: &[f64], s: f64| -> Vec<f64> {
        a.iter()
            .zip(b)
            .map(|(x, y)| s * (phi.cos() * x + phi.sin() * y))
            .collect()
    };
    let zs = vec![
        from_cols(std::slice::from_ref(&e1)),
        from_cols(&[mix(&e1, &e2, -5.0)]), // angle φ to e1 (sign, scale ignored)
        from_cols(&[e1.clone(), e2.clone()]), // plane (e1, e2)
        from_cols(&[mix(&e1, &e3, 1e3), e3.clone()]), // plane (e1, e3): meets the above along e1
        from_cols(&[unit(n, 4)]),
    ];
    let c = cosine_matrix(&zs);
    let want01 = phi.cos();
    assert!((c[0][1] - want01).abs() < 1e-14);
    assert!((c[1][0] - want01).abs() < 1e-14);
    assert!((c[0][2] - 1.0).abs() < 1e-14); // e1 in the plane
    assert!((c[1][2] - 1.0).abs() < 1e-14);
    assert!((c[2][3] - 1.0).abs() < 1e-14); // planes share e1
    assert!(c[0][4].abs() < 1e-15 && c[3][4].abs() < 1e-15);
    for i in 0..5 {
        assert_eq!(c[i][i], 1.0);
    }
    // a 2-D plane against a line at angle φ out of it
    let zs = vec![
        from_cols(&[e1.clone(), e2.clone()]),
        from_cols(&[mix(&e1, &e3, 1.0)]),
    ];
    assert!((cosine_matrix(&zs)[0][1] - phi.cos()).abs() < 1e-14);
}

#[test]
fn orthogonal_cosines_remove_the_fit() {
    // z1 = x + a, z2 = x + b with a ⟂ b: raw cos high, orthogonalised 0
    let n = 5;
    let x = from_cols(&[unit(n, 0)]);
    let z1 = from_cols(&[vec![10.0, 1.0, 0.0, 0.0, 0.0]]);
    let z2 = from_cols(&[vec![10.0, 0.0, 1.0, 0.0, 0.0]]);
    let inside = from_cols(&[vec![3.0, 0.0, 0.0, 0.0, 0.0]]);
    let zs = vec![z1, z2, inside];
    assert!(cosine_matrix(&zs)[0][1] > 0.98);
    let c = orthogonal_cosine_matrix(x.as_ref(), &zs);
    assert!(c[0][1].abs() < 1e-15);
    assert_eq!(c[2], vec![0.0, 0.0, 0.0]);
}

#[test]
fn ambiguity_groups_are_connected_components() {
    let m = 5;
    let mut c = vec![vec![0.0; m]; m];
    let mut set = |i: usize, j: usize, v: f64| {
        c[i][j] = v;
        c[j][i] = v;
    };
    set(0, 3, 0.97);
    set(3, 1, -0.99); // sign ignored; chains 0-3-1
    set(0, 1, 0.5);
    set(2, 4, 0.95); // not above the threshold
    for i in 0..m {
        c[i][i] = 1.0;
    }
    let g = ambiguity_groups(&c, DEFAULT_AMBIGUITY_THRESHOLD);
    assert_eq!(g, vec![vec![0, 1, 3], vec![2], vec![4]]);
    assert_eq!(ambiguity_groups(&c, 0.9), vec![vec![0, 1, 3], vec![2, 4]]);
    assert!(ambiguity_groups(&[], 0.95).is_empty());
}

// ---------------------------------------------------------------------------
// noise model
// ---------------------------------------------------------------------------

/// Trials of offset + AR(1) noise, with `outliers` probability of a ±10 sd
/// gross error per row.
fn simulate(
    r: &mut ChaCha8Rng,
    model: &NoiseModel,
    trials: usize,
    len: usize,
    outliers: f64,
) -> Vec<Vec<f64>> {
    let innovation = model.sd * (1.0 - model.rho * model.rho).sqrt();
    (0..trials)
        .map(|_| {
            let u = model.tau * normal(r);
            let mut w = model.sd * normal(r);
            (0..len)
                .map(|t| {
                    if t > 0 {
                        w = model.rho * w + innovation * normal(r);
                    }
                    let gross = if r.random::<f64>() < outliers {
                        10.0 * model.sd * if r.random::<bool>() { 1.0 } else { -1.0 }
                    } else {
                        0.0
                    };
                    u + w + gross
                })
                .collect()
        })
        .collect()
}

const TRUTH: NoiseModel = NoiseModel {
    tau: 0.5,
    sd: 1.0,
    rho: 0.6,
    outlier_threshold: f64::INFINITY,
};

#[test]
fn noise_estimate_recovers_the_truth() {
    let mut r = rng(5);
    // 50 trials x 40 rows pin sd and rho; tau rests on the 50 trial means
    // (its SD is ~14 % there), so it is checked on 400 trials
    let m = estimate_noise(&simulate(&mut r, &TRUTH, 50, 40, 0.01));
    assert!(rel(m.sd, 1.0) < 0.15 && rel(m.rho, 0.6) < 0.15, "{m:?}");
    assert!(rel(m.outlier_threshold, 5.0) < 0.2, "{m:?}");
    let m = estimate_noise(&simulate(&mut r, &TRUTH, 400, 40, 0.01));
    assert!(
        rel(m.tau, 0.5) < 0.15 && rel(m.sd, 1.0) < 0.05 && rel(m.rho, 0.6) < 0.05,
        "{m:?}"
    );
}

#[test]
fn noise_estimate_is_unbiased() {
    // averages over 100 data sets of 50 trials x 40 rows: the moment
    // equations correct the mean removal (naive estimates are ~10 % low)
    let mut r = rng(6);
    let (mut rho, mut s2, mut t2) = (0.0, 0.0, 0.0);
    let reps = 100;
    for _ in 0..reps {
        let m = estimate_noise(&simulate(&mut r, &TRUTH, 50, 40, 0.01));
        rho += m.rho / reps as f64;
        s2 += m.sd * m.sd / reps as f64;
        t2 += m.tau * m.tau / reps as f64;
    }
    assert!(rel(rho, 0.6) < 0.03, "rho {rho}");
    assert!(rel(s2, 1.0) < 0.03, "sd² {s2}");
    assert!(rel(t2, 0.25) < 0.1, "tau² {t2}");
}

#[test]
fn whitener_inverts_the_covariance() {
    let model = NoiseModel {
        tau: 0.7,
        sd: 1.3,
        rho: 0.55,
        outlier_threshold: 5.0,
    };
    let lengths = [1, 0, 4, 12];
    let w = whiten(&model, &lengths);
    assert_eq!(w.len(), 17);
    // block-diagonal covariance
    let n = w.len();
    let mut c = Mat::<f64>::zeros(n, n);
    let mut start = 0;
    for &t in &lengths {
        let ct = model.covariance(t);
        for i in 0..t {
            for j in 0..t {
                c[(start + i, start + j)] = ct[(i, j)];
            }
        }
        start += t;
    }
    let gc = w.apply_columns(c.as_ref());
    let gcg = w.apply_columns(gc.transpose());
    let eye = Mat::<f64>::identity(n, n);
    assert!((&gcg - &eye).norm_l2() < 1e-12, "{:?}", gcg);
    let v: Vec<f64> = (0..n).map(|i| (i as f64).sin() + 0.3).collect();
    let back = w.color(&w.apply(&v));
    for (a, b) in back.iter().zip(&v) {
        assert!((a - b).abs() < 1e-13);
    }
    // tau = 0, rho = 0 is plain scaling
    let plain = whiten(
        &NoiseModel {
            tau: 0.0,
            sd: 2.0,
            rho: 0.0,
            outlier_threshold: 5.0,
        },
        &[3],
    );
    assert_eq!(plain.apply(&[2.0, -4.0, 1.0]), vec![1.0, -2.0, 0.5]);
}

/// Pooled within-trial lag-1 autocorrelation, variance, and variance of
/// trial sums / sqrt(len) of whitened rows.
fn whitened_stats(w: &Whitener, data: &[Vec<f64>]) -> (f64, f64, f64) {
    let flat: Vec<f64> = data.iter().flatten().copied().collect();
    let e = w.apply(&flat);
    let len = data[0].len();
    let (mut s0, mut s1, mut sums) = (0.0, 0.0, 0.0);
    for trial in e.chunks(len) {
        s0 += trial.iter().map(|v| v * v).sum::<f64>();
        s1 += trial.windows(2).map(|p| p[0] * p[1]).sum::<f64>();
        sums += trial.iter().sum::<f64>().powi(2) / len as f64;
    }
    let n = e.len() as f64;
    (s1 / s0, s0 / n, sums / data.len() as f64)
}

#[test]
fn whitened_noise_is_white() {
    let mut r = rng(7);
    let data = simulate(&mut r, &TRUTH, 1000, 40, 0.0);
    let lengths = vec![40; 1000];
    let estimated = estimate_noise(&data);
    for model in [TRUTH, estimated] {
        let (lag1, var, trial_var) = whitened_stats(&whiten(&model, &lengths), &data);
        assert!(lag1.abs() < 0.05, "{model:?}: lag-1 {lag1}");
        assert!((var - 1.0).abs() < 0.05, "{model:?}: variance {var}");
        // the offsets are gone too: trial sums have variance len, not ~len (1 + 4 + 10)
        assert!(
            (trial_var - 1.0).abs() < 0.2,
            "{model:?}: trial variance {trial_var}"
        );
    }
    // unwhitened, for contrast
    let raw = whiten(
        &NoiseModel {
            tau: 0.0,
            sd: 1.0,
            rho: 0.0,
            outlier_threshold: 5.0,
        },
        &lengths,
    );
    let (lag1, _, trial_var) = whitened_stats(&raw, &data);
    assert!(lag1 > 0.5 && trial_var > 5.0);
}

#[test]
fn whitened_score_test_keeps_its_size_under_correlated_noise() {
    // 20 trials x 30 rows of a sweep q in [0, 1]; nuisance (1, q), candidate
    // sin(π q). The noise model is estimated in every replicate from the
    // OLS residuals. The unwhitened test (scaled, so the marginal variance
    // is right) ignores the autocorrelation and over-rejects.
    let (trials, len) = (20, 30);
    let n = trials * len;
    let q = |i: usize| (i % len) as f64 / (len - 1) as f64;
    let x = Mat::from_fn(n, 2, |i, j| if j == 0 { 1.0 } else { q(i) });
    let z = Mat::from_fn(n, 1, |i, _| (std::f64::consts::PI * q(i)).sin());
    let lengths = vec![len; trials];
    let mut r = rng(8);
    let reps = 2000;
    let (mut white, mut raw) = (0, 0);
    for _ in 0..reps {
        let noise: Vec<f64> = simulate(&mut r, &TRUTH, trials, len, 0.0).concat();
        let y: Vec<f64> = (0..n).map(|i| 1.0 + 2.0 * q(i) + noise[i]).collect();
        let e = ols_residual(&x, &y);
        raw += usize::from(score_test(&e, x.as_ref(), z.as_ref()).scaled_p_value < 0.05);
        let by_trial: Vec<Vec<f64>> = e.chunks(len).map(<[f64]>::to_vec).collect();
        let w = whiten(&estimate_noise(&by_trial), &lengths);
        let (xw, zw, yw) = (
            w.apply_columns(x.as_ref()),
            w.apply_columns(z.as_ref()),
            w.apply(&y),
        );
        let ew = ols_residual(&xw, &yw);
        white += usize::from(score_test(&ew, xw.as_ref(), zw.as_ref()).scaled_p_value < 0.05);
    }
    let (white, raw) = (white as f64 / reps as f64, raw as f64 / reps as f64);
    assert!((0.03..=0.07).contains(&white), "whitened rate {white}");
    assert!(
        raw > white + 0.05,
        "unwhitened rate {raw} vs whitened {white}"
    );
}

#[test]
fn huber_weights_downweight_outliers() {
    let mut r = rng(9);
    let mut e: Vec<f64> = (0..10_000).map(|_| normal(&mut r)).collect();
    e[10] = 25.0;
    e[20] = -10.0;
    let w = huber_weights(&e, HUBER_C);
    assert!(w.iter().all(|&v| v > 0.0 && v <= 1.0));
    assert!(rel(w[10], HUBER_C / 25.0) < 0.05);
    assert!(rel(w[20], HUBER_C / 10.0) < 0.05);
    let downweighted = w.iter().filter(|&&v| v < 1.0).count();
    // |N(0,1)| > 2.5 about 1.2 % of the time, plus the two outliers
    assert!((80..=170).contains(&downweighted), "{downweighted}");
    assert_eq!(huber_weights(&[0.0; 4], HUBER_C), vec![1.0; 4]);
}
