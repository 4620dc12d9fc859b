//! The De Groote et al. 2016 closed-form curves (Ann Biomed Eng
//! 44:2922-2936, supplement), with the corrections OpenSim 4's
//! `DeGrooteFregly2016Muscle` makes to them; each constant below names
//! which.

use super::{Eval, MuscleCurves};
use crate::params::DeGrooteFregly2016;
use digitus_math::Real;

/// Active force-length Gaussian-like terms (b₁, b₂, b₃, b₄) of
/// b₁ exp(−½ (x − b₂)² / (b₃ + b₄x)²). Values of OpenSim's
/// `DeGrooteFregly2016Muscle` (taken there from
/// simtk.org/projects/optcntrlmuscle rather than the paper supplement, with
/// b₁₁ adjusted so that the sum is 1 at x = 1); b₃₃ = 0.5 √0.5.
pub const ACTIVE_TERMS: [[Real; 4]; 3] = [
    [
        0.815_067_113_424_354_2,
        1.055_033_428_970_575,
        0.162_384_573_599_574,
        0.063_303_448_465_465,
    ],
    [
        0.433_004_984_392_647,
        0.716_775_413_397_760,
        -0.029_947_116_970_696,
        0.200_356_847_296_188,
    ],
    [0.1, 1.0, 0.353_553_390_593_274, 0.0],
];

/// Passive exponential shape factor k_PE = 4 (De Groote et al. 2016
/// supplement; OpenSim's `kPE`).
pub const K_PE: Real = 4.0;

/// Normalised fibre length at which OpenSim's passive curve is zero (its
/// `m_minNormFiberLength`, also the lower bound of the fibre length).
pub const PASSIVE_ZERO_LENGTH: Real = 0.2;

/// Force-velocity constants d₁..d₄ of d₁ asinh(d₂ṽ + d₃) + d₄. d₂ = −8.149
/// and d₃ = −0.374 are the paper's; d₁ and d₄ are OpenSim's re-solved values
/// that put the curve exactly through (−1, 0) and (0, 1) (the paper's
/// rounded −0.318 and 0.886 miss both).
pub const FV_D: [Real; 4] = [
    -0.321_134_612_798_980_8,
    -8.149,
    -0.374,
    0.882_532_773_324_991_2,
];

/// Tendon constants (c₁, c₂, c₃) of c₁ exp(k_T (l̃ᵀ − c₂)) − c₃ as OpenSim
/// uses them: c₁ = 0.2 (paper), c₂ = 1 and c₃ = 0.2 (the paper's 0.995 and
/// 0.250 give a negative force at zero strain; with c₂ = 1, c₃ = c₁ the
/// curve passes through (1, 0)).
pub const TENDON_OPENSIM: [Real; 3] = [0.2, 1.0, 0.2];

/// The paper's tendon constants c₁ = 0.200, c₂ = 0.995, c₃ = 0.250
/// (De Groote et al. 2016 supplement), for
/// [`DeGrooteCurves::with_published_tendon`].
pub const TENDON_PUBLISHED: [Real; 3] = [0.2, 0.995, 0.25];

/// The De Groote-Fregly 2016 curves of one muscle.
#[derive(Clone, Debug, PartialEq)]
pub struct DeGrooteCurves {
    width_scale: Real,
    passive_strain: Real,
    passive_offset: Real,
    passive_denominator: Real,
    ignore_passive: bool,
    tendon: [Real; 3],
    k_t: Real,
}

/// One Gaussian-like term b₁ exp(−½ r²), r = (x − b₂)/(b₃ + b₄x), with its
/// first two derivatives in x. Where the denominator vanishes (or the term
/// has underflowed) the term and its derivatives are zero, their limit.
fn gaussian_like([b1, b2, b3, b4]: [Real; 4], x: Real) -> Eval {
    let s = b3 + b4 * x;
    let r = (x - b2) / s;
    if !r.is_finite() || r * r > 1400.0 {
        return [0.0; 3];
    }
    let g = b1 * (-0.5 * r * r).exp();
    // r' = (b₃ + b₄b₂)/s², r'' = −2b₄ r'/s
    let r1 = (b3 + b4 * b2) / (s * s);
    let r2 = -2.0 * b4 * r1 / s;
    let g1 = -g * r * r1;
    let g2 = -g1 * r * r1 - g * (r1 * r1 + r * r2);
    [g, g1, g2]
}

impl DeGrooteCurves {
    /// The curves of OpenSim's `DeGrooteFregly2016Muscle`: tendon constants
    /// [`TENDON_OPENSIM`], k_T = ln((1 + c₃)/c₁)/(1 + ε_T − c₂) so that
    /// f_T(1 + ε_T) = 1, and the passive curve
    /// (exp(k_PE(l̃ − 1)/e₀) − o)/(exp(k_PE) − o), o = exp(k_PE(0.2 − 1)/e₀),
    /// which is 0 at l̃ = 0.2 and 1 at l̃ = 1 + e₀. With
    /// `ignore_passive_fiber_force` the passive curve is zero.
    pub fn new(p: &DeGrooteFregly2016) -> Result<Self, String> {
        Self::with_tendon_constants(p, TENDON_OPENSIM)
    }

    /// As [`new`](Self::new) but with the paper's tendon constants
    /// [`TENDON_PUBLISHED`]; with them f_T(1) = 0.2 exp(0.005 k_T) − 0.25 is
    /// negative (−0.013 at ε_T = 0.049).
    pub fn with_published_tendon(p: &DeGrooteFregly2016) -> Result<Self, String> {
        Self::with_tendon_constants(p, TENDON_PUBLISHED)
    }

    fn with_tendon_constants(p: &DeGrooteFregly2016, tendon: [Real; 3]) -> Result<Self, String> {
        const KEY: &str = "de_groote_fregly2016";
        for (k, v) in [
            (
                "passive_fiber_strain_at_one_norm_force",
                p.passive_fiber_strain_at_one_norm_force,
            ),
            (
                "tendon_strain_at_one_norm_force",
                p.tendon_strain_at_one_norm_force,
            ),
            ("active_force_width_scale", p.active_force_width_scale),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{KEY}.{k} must be positive and finite, got {v}"));
            }
        }
        let [c1, c2, c3] = tendon;
        let denominator = 1.0 + p.tendon_strain_at_one_norm_force - c2;
        if denominator <= 0.0 {
            return Err(format!(
                "{KEY}.tendon_strain_at_one_norm_force must exceed {} with these tendon constants, got {}",
                c2 - 1.0,
                p.tendon_strain_at_one_norm_force
            ));
        }
        let k_t = ((1.0 + c3) / c1).ln() / denominator;
        let e0 = p.passive_fiber_strain_at_one_norm_force;
        let passive_offset = (K_PE * (PASSIVE_ZERO_LENGTH - 1.0) / e0).exp();
        let passive_denominator = K_PE.exp() - passive_offset;
        Ok(Self {
            width_scale: p.active_force_width_scale,
            passive_strain: e0,
            passive_offset,
            passive_denominator,
            ignore_passive: p.ignore_passive_fiber_force,
            tendon,
            k_t,
        })
    }

    /// The tendon stiffness parameter k_T in use.
    pub fn tendon_stiffness_parameter(&self) -> Real {
        self.k_t
    }

    /// The tendon constants (c₁, c₂, c₃) in use.
    pub fn tendon_constants(&self) -> [Real; 3] {
        self.tendon
    }

    /// l̃ᵀ(f_T): the inverse tendon curve c₂ + ln((f + c₃)/c₁)/k_T with its
    /// first two derivatives in f; an error for f ≤ −c₃, below the curve's
    /// asymptote, and for a force that is not a number.
    pub fn tendon_force_length_inverse(&self, norm_tendon_force: Real) -> Result<Eval, String> {
        let [c1, c2, c3] = self.tendon;
        let f = norm_tendon_force + c3;
        if !(f > 0.0 && f.is_finite()) {
            return Err(format!(
                "the normalised tendon force must exceed {} (the curve's asymptote) and be finite, got {norm_tendon_force}",
                -c3
            ));
        }
        let k = self.k_t;
        Ok([c2 + (f / c1).ln() / k, 1.0 / (k * f), -1.0 / (k * f * f)])
    }
}

impl MuscleCurves for DeGrooteCurves {
    /// Σ of the three Gaussian-like terms at x = (l̃ᴹ − 1)/s + 1, s the width
    /// scale.
    fn active_force_length(&self, norm_fiber_length: Real) -> Eval {
        if norm_fiber_length.is_nan() {
            return [Real::NAN; 3];
        }
        let s = self.width_scale;
        let x = (norm_fiber_length - 1.0) / s + 1.0;
        let mut out = [0.0; 3];
        for b in ACTIVE_TERMS {
            let g = gaussian_like(b, x);
            out[0] += g[0];
            out[1] += g[1] / s;
            out[2] += g[2] / (s * s);
        }
        out
    }

    fn fiber_force_length(&self, norm_fiber_length: Real) -> Eval {
        if self.ignore_passive {
            return [0.0; 3];
        }
        let a = K_PE / self.passive_strain;
        let e = (a * (norm_fiber_length - 1.0)).exp();
        let d = self.passive_denominator;
        [(e - self.passive_offset) / d, a * e / d, a * a * e / d]
    }

    /// d₁ asinh(d₂ṽ + d₃) + d₄.
    fn force_velocity(&self, norm_fiber_velocity: Real) -> Eval {
        let [d1, d2, d3, d4] = FV_D;
        let t = d2 * norm_fiber_velocity + d3;
        let q = (t * t + 1.0).sqrt();
        [
            d1 * t.asinh() + d4,
            d1 * d2 / q,
            -d1 * d2 * d2 * t / (q * q * q),
        ]
    }

    /// (sinh((f − d₄)/d₁) − d₃)/d₂ (the supplement omits the −d₃).
    fn force_velocity_inverse(&self, multiplier: Real) -> Eval {
        let [d1, d2, d3, d4] = FV_D;
        let z = (multiplier - d4) / d1;
        [
            (z.sinh() - d3) / d2,
            z.cosh() / (d1 * d2),
            z.sinh() / (d1 * d1 * d2),
        ]
    }

    fn tendon_force_length(&self, norm_tendon_length: Real) -> Eval {
        let [c1, c2, c3] = self.tendon;
        let k = self.k_t;
        let e = c1 * (k * (norm_tendon_length - c2)).exp();
        [e - c3, k * e, k * k * e]
    }
}
