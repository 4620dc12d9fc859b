//! Zero-phase low-pass Butterworth filtering of uniformly sampled signals.
//!
//! The digital filter of order N is the analog Butterworth prototype
//! |H(jΩ)|² = 1 / (1 + (Ω/Ω_c)^{2N}) mapped by the bilinear transform with
//! the cut-off pre-warped, Ω_c = tan(π f_c / f_s), so that the one-pass
//! digital filter has |H|² = 1/2 (−3 dB) exactly at f_c and unit gain at DC.
//! It runs as a cascade of second-order sections (one first-order section
//! for odd N), section k from the analog pole pair
//! s² + 2 sin((2k − 1)π / 2N) s + 1.
//!
//! [`LowPass::filtfilt`] runs it forward and then backward (zero phase lag,
//! the practice Winter recommends for kinematic data, Winter 2009,
//! *Biomechanics and Motor Control of Human Movement*, 4th ed., §3.4): the
//! two-pass gain is |H|², so 1/2 at f_c, and the two-pass filter is of
//! order 2N. Edges: the signal is extended at both ends by its odd
//! reflection about the end value (2 x₀ − x_k), and each pass starts from
//! the steady state of its first input, so that a constant or a straight
//! line passes through unchanged and edge transients stay small.

use digitus_math::Real;

/// Seed 000's (and the issue's) default cut-off for hand kinematics [Hz].
pub const DEFAULT_CUTOFF_HZ: Real = 20.0;
/// Default one-pass order: Winter's (2009, §3.4) second-order filter run
/// twice, a fourth-order zero-lag filter.
pub const DEFAULT_ORDER: usize = 2;
/// Highest order accepted (higher orders gain nothing for kinematics and
/// lose precision in the sections' coefficients).
pub const MAX_ORDER: usize = 12;

/// A low-pass Butterworth design: one-pass order and cut-off.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LowPass {
    /// One-pass order N (1..=[`MAX_ORDER`]).
    pub order: usize,
    /// Cut-off f_c [Hz]: |H|² = 1/2 for one pass.
    pub cutoff_hz: Real,
}

impl Default for LowPass {
    fn default() -> Self {
        LowPass {
            order: DEFAULT_ORDER,
            cutoff_hz: DEFAULT_CUTOFF_HZ,
        }
    }
}

/// One second-order section y = (b₀ + b₁z⁻¹ + b₂z⁻²) / (1 + a₁z⁻¹ + a₂z⁻²) x
/// (a first-order one has b₂ = a₂ = 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Section {
    /// Numerator b₀, b₁, b₂.
    pub b: [Real; 3],
    /// Denominator a₁, a₂ (a₀ = 1).
    pub a: [Real; 2],
}

impl Section {
    /// Complex gain at normalised frequency ω = 2π f / f_s [rad/sample]: |H(e^{jω})|².
    pub fn gain2(&self, omega: Real) -> Real {
        let (c1, s1) = (omega.cos(), -omega.sin());
        let (c2, s2) = ((2.0 * omega).cos(), -(2.0 * omega).sin());
        let num = (
            self.b[0] + self.b[1] * c1 + self.b[2] * c2,
            self.b[1] * s1 + self.b[2] * s2,
        );
        let den = (
            1.0 + self.a[0] * c1 + self.a[1] * c2,
            self.a[0] * s1 + self.a[1] * s2,
        );
        (num.0 * num.0 + num.1 * num.1) / (den.0 * den.0 + den.1 * den.1)
    }

    /// Run the section over `x` in place (transposed direct form II), starting
    /// from the steady state of a constant input x[0].
    fn run(&self, x: &mut [Real]) {
        let Some(&x0) = x.first() else { return };
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        // steady state: unit DC gain, y = x = x0
        let mut s2 = (b2 - a2) * x0;
        let mut s1 = (b1 - a1) * x0 + s2;
        for v in x.iter_mut() {
            let u = *v;
            let y = b0 * u + s1;
            s1 = b1 * u - a1 * y + s2;
            s2 = b2 * u - a2 * y;
            *v = y;
        }
    }
}

impl LowPass {
    /// Check the design against the sampling rate `fs` [Hz].
    ///
    /// # Errors
    /// A message if the order is outside 1..=[`MAX_ORDER`] or the cut-off is
    /// not in (0, f_s/2).
    pub fn check(&self, fs: Real) -> Result<(), String> {
        if self.order == 0 || self.order > MAX_ORDER {
            return Err(format!(
                "filter order {} is outside 1..={MAX_ORDER}",
                self.order
            ));
        }
        if !(self.cutoff_hz > 0.0 && self.cutoff_hz < 0.5 * fs) {
            return Err(format!(
                "cut-off {} Hz must lie between 0 and the Nyquist frequency {} Hz (sampling at {} Hz)",
                self.cutoff_hz,
                0.5 * fs,
                fs
            ));
        }
        Ok(())
    }

    /// The second-order sections at sampling rate `fs` [Hz].
    ///
    /// # Errors
    /// Those of [`check`](Self::check).
    pub fn sections(&self, fs: Real) -> Result<Vec<Section>, String> {
        self.check(fs)?;
        let n = self.order;
        let k = (std::f64::consts::PI * self.cutoff_hz / fs).tan();
        let k2 = k * k;
        let mut out = Vec::with_capacity(n.div_ceil(2));
        for i in 1..=n / 2 {
            // analog section s² + α s + 1, α = 2 sin((2i − 1)π / 2N)
            let alpha = 2.0 * ((2 * i - 1) as Real * std::f64::consts::PI / (2 * n) as Real).sin();
            let d0 = 1.0 + alpha * k + k2;
            out.push(Section {
                b: [k2 / d0, 2.0 * k2 / d0, k2 / d0],
                a: [(2.0 * k2 - 2.0) / d0, (1.0 - alpha * k + k2) / d0],
            });
        }
        if n % 2 == 1 {
            let d0 = 1.0 + k;
            out.push(Section {
                b: [k / d0, k / d0, 0.0],
                a: [(k - 1.0) / d0, 0.0],
            });
        }
        Ok(out)
    }

    /// Samples of odd-reflection padding at each end: three time constants
    /// of the slowest section, ≈ 3 f_s / f_c, at least 3 (N + 1), at most
    /// n − 1.
    fn padding(&self, fs: Real, n: usize) -> usize {
        let pad = (3.0 * fs / self.cutoff_hz).ceil() as usize;
        pad.max(3 * (self.order + 1)).min(n.saturating_sub(1))
    }

    /// Zero-phase filtering of `x` sampled at `fs` [Hz] (forward and
    /// backward passes; the module doc gives the edge handling).
    ///
    /// # Errors
    /// Those of [`check`](Self::check).
    pub fn filtfilt(&self, x: &[Real], fs: Real) -> Result<Vec<Real>, String> {
        let sections = self.sections(fs)?;
        let n = x.len();
        if n < 2 {
            return Ok(x.to_vec());
        }
        let pad = self.padding(fs, n);
        let mut ext = Vec::with_capacity(n + 2 * pad);
        ext.extend((1..=pad).rev().map(|k| 2.0 * x[0] - x[k]));
        ext.extend_from_slice(x);
        ext.extend((1..=pad).map(|k| 2.0 * x[n - 1] - x[n - 1 - k]));
        for s in &sections {
            s.run(&mut ext);
        }
        ext.reverse();
        for s in &sections {
            s.run(&mut ext);
        }
        ext.reverse();
        Ok(ext[pad..pad + n].to_vec())
    }
}
