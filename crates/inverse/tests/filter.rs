//! The Butterworth filter and the finite differences against closed forms:
//! the bilinear Butterworth magnitude |H|² = 1 / (1 + (tan(πf/fs) /
//! tan(πfc/fs))^{2N}), −3 dB (|H|² = 1/2) at the cut-off for one pass,
//! unit DC gain, zero phase of the forward-backward pass, and exact
//! derivatives of polynomials up to the stencil's degree.

use digitus_inverse::LowPass;
use digitus_inverse::derivative::Differentiator;
use std::f64::consts::PI;

fn closed_form_gain2(order: usize, fc: f64, fs: f64, f: f64) -> f64 {
    let r = (PI * f / fs).tan() / (PI * fc / fs).tan();
    1.0 / (1.0 + r.powi(2 * order as i32))
}

#[test]
fn one_pass_gain_is_the_butterworth_closed_form() {
    let fs = 250.0;
    for order in 1..=8 {
        let lp = LowPass {
            order,
            cutoff_hz: 20.0,
        };
        let sections = lp.sections(fs).unwrap();
        assert_eq!(sections.len(), order.div_ceil(2));
        let gain2 = |f: f64| -> f64 {
            sections
                .iter()
                .map(|s| s.gain2(2.0 * PI * f / fs))
                .product()
        };
        assert!(
            (gain2(20.0) - 0.5).abs() < 1e-12,
            "order {order}: -3 dB at fc"
        );
        assert!(
            (gain2(0.0) - 1.0).abs() < 1e-12,
            "order {order}: unit DC gain"
        );
        for f in [1.0, 7.5, 15.0, 30.0, 60.0, 110.0] {
            let want = closed_form_gain2(order, 20.0, fs, f);
            assert!(
                (gain2(f) - want).abs() < 1e-12 * want.max(1e-3),
                "order {order} at {f} Hz: {} vs {want}",
                gain2(f)
            );
        }
    }
}

#[test]
fn filtfilt_halves_a_sine_at_the_cutoff_without_phase_shift() {
    let (fs, fc) = (1000.0, 20.0);
    let t: Vec<f64> = (0..4000).map(|i| i as f64 / fs).collect();
    for (order, f) in [(2, 20.0), (4, 20.0), (3, 8.0), (2, 45.0)] {
        let lp = LowPass {
            order,
            cutoff_hz: fc,
        };
        let x: Vec<f64> = t.iter().map(|t| (2.0 * PI * f * t + 0.3).sin()).collect();
        let y = lp.filtfilt(&x, fs).unwrap();
        // two passes: gain |H|² in phase with the input
        let g = closed_form_gain2(order, fc, fs, f);
        if f == fc {
            assert!((g - 0.5).abs() < 1e-12);
        }
        let worst = (1000..3000)
            .map(|i| (y[i] - g * x[i]).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-6, "order {order}, {f} Hz: max error {worst}");
    }
}

#[test]
fn filtfilt_passes_constants_and_lines_and_keeps_edges_close() {
    let fs = 100.0;
    let lp = LowPass::default();
    let y = lp.filtfilt(&[0.7; 50], fs).unwrap();
    assert!(y.iter().all(|v| (v - 0.7).abs() < 1e-14), "{y:?}");
    // a line: unit gain and zero phase; only the start-up transient of the
    // padding (three time constants) is left
    let line: Vec<f64> = (0..200).map(|i| 0.3 + 0.01 * i as f64).collect();
    let y = lp.filtfilt(&line, fs).unwrap();
    for (a, b) in y.iter().zip(&line) {
        assert!((a - b).abs() < 1e-7, "{a} vs {b}");
    }
    // a slow sine keeps its values at the very ends (odd reflection)
    let x: Vec<f64> = (0..200)
        .map(|i| (2.0 * PI * 1.0 * i as f64 / fs).sin())
        .collect();
    let y = lp.filtfilt(&x, fs).unwrap();
    let worst = y
        .iter()
        .zip(&x)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 2e-3, "edge error {worst}");
}

#[test]
fn bad_filters_are_refused() {
    let too_high = LowPass {
        order: 2,
        cutoff_hz: 60.0,
    };
    let e = too_high.filtfilt(&[0.0; 10], 100.0).unwrap_err();
    assert!(e.contains("Nyquist"), "{e}");
    let zero = LowPass {
        order: 0,
        cutoff_hz: 6.0,
    };
    assert!(
        zero.filtfilt(&[0.0; 10], 100.0)
            .unwrap_err()
            .contains("order")
    );
}

#[test]
fn nine_point_stencils_differentiate_octics_exactly_on_uneven_grids() {
    // t_i uneven, p(t) = Σ c_k t^k, k ≤ 8: ṗ and p̈ in closed form
    let t: Vec<f64> = (0..30)
        .map(|i| 0.01 * i as f64 + 0.002 * (i as f64 * 1.7).sin())
        .collect();
    let c = [0.3, -1.2, 2.0, 0.7, -3.0, 1.1, 4.0, -2.5, 1.9];
    let p = |t: f64| c.iter().rev().fold(0.0, |a, ck| a * t + ck);
    let dp = |t: f64| {
        (1..9)
            .map(|k| k as f64 * c[k] * t.powi(k as i32 - 1))
            .sum::<f64>()
    };
    let ddp = |t: f64| {
        (2..9)
            .map(|k| (k * (k - 1)) as f64 * c[k] * t.powi(k as i32 - 2))
            .sum::<f64>()
    };
    let d = Differentiator::new(&t, 9).unwrap();
    let x: Vec<f64> = t.iter().map(|&t| p(t)).collect();
    let (v, a) = d.apply(&x).unwrap();
    for (i, &ti) in t.iter().enumerate() {
        assert!(
            (v[i] - dp(ti)).abs() < 1e-7,
            "ṗ at {ti}: {} vs {}",
            v[i],
            dp(ti)
        );
        assert!(
            (a[i] - ddp(ti)).abs() < 1e-5,
            "p̈ at {ti}: {} vs {}",
            a[i],
            ddp(ti)
        );
    }
    // a degree-9 term is not exact: the test can fail
    let x9: Vec<f64> = t.iter().map(|&t| p(t) + 1e3 * t.powi(9)).collect();
    let (v9, _) = d.apply(&x9).unwrap();
    let worst = t
        .iter()
        .enumerate()
        .map(|(i, &ti)| (v9[i] - dp(ti) - 9e3 * ti.powi(8)).abs())
        .fold(0.0, f64::max);
    assert!(worst > 1e-9, "degree 9 should leave an error, got {worst}");
}
