//! A Hill muscle-tendon unit: fibre (active, passive, damping) at a
//! fixed-width pennation angle, in series with an elastic or rigid tendon.
//!
//! ```text
//! L = lᵀ + lᴹ cos α,     lᴹ sin α = h = l₀ᴹ sin α₀   (fixed-width pennation)
//! Fᵀ = F₀ f_T(lᵀ/lₛᵀ),  Fᴹ = F₀ (a f_L(l̃ᴹ) f_V(ṽᴹ) + f_PE(l̃ᴹ) + β ṽᴹ)
//! Fᵀ = Fᴹ cos α                                       (force balance)
//! ```
//! with l̃ᴹ = lᴹ/l₀ᴹ and ṽᴹ = l̇ᴹ/(l₀ᴹ v_max). The fibre is never shorter than
//! the larger of the active curve's shortest active length and the length at
//! which the pennation reaches its maximum (OpenSim's minimum-fibre-length
//! rule of Millard2012EquilibriumMuscle). Static equilibrium (ṽᴹ = 0) is a
//! scalar root of g(x) = Fᴹ(x) cos α − Fᵀ(L − x) in the fibre length along
//! the tendon x = lᴹ cos α, found by Newton steps kept inside a bracket
//! (bisection when a step leaves it).

use crate::curves::{DeGrooteCurves, Eval, MillardCurves, MuscleCurves};
use crate::params::{HillModel, MuscleTendon};
use digitus_math::Real;

/// OpenSim's threshold below which a Millard fibre damping counts as none
/// (Millard2012EquilibriumMuscle: damped model when β ≥ 0.001).
pub const MIN_DAMPING: Real = 0.001;

/// Residual bound of a converged equilibrium, in units of F₀.
pub const EQUILIBRIUM_TOLERANCE: Real = 1e-10;

/// Residual bound of the fibre velocity's force balance, in units of F₀:
/// near rounding, because forward dynamics differences the fibre velocity
/// for its Jacobian (with β = 0.1 a residual of 1e-10 would leave ṽ
/// uncertain by 1e-9, a tenth of what a √ε change of a slack fibre's
/// length moves it).
const VELOCITY_TOLERANCE: Real = 1e-14;

/// The curves of the implemented models.
#[derive(Clone, Debug)]
pub enum Curves {
    /// Millard 2012 quintic Bézier curves.
    Millard(Box<MillardCurves>),
    /// De Groote et al. 2016 closed forms.
    DeGroote(DeGrooteCurves),
}

impl Curves {
    /// The curve set behind the enum.
    fn get(&self) -> &dyn MuscleCurves {
        match self {
            Curves::Millard(c) => c.as_ref(),
            Curves::DeGroote(c) => c,
        }
    }
}

impl MuscleCurves for Curves {
    fn active_force_length(&self, l: Real) -> Eval {
        self.get().active_force_length(l)
    }
    fn fiber_force_length(&self, l: Real) -> Eval {
        self.get().fiber_force_length(l)
    }
    fn force_velocity(&self, v: Real) -> Eval {
        self.get().force_velocity(v)
    }
    fn force_velocity_inverse(&self, f: Real) -> Eval {
        self.get().force_velocity_inverse(f)
    }
    fn tendon_force_length(&self, l: Real) -> Eval {
        self.get().tendon_force_length(l)
    }
}

/// What an equilibrium solve found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// Force balance to [`EQUILIBRIUM_TOLERANCE`].
    Converged,
    /// The unit is so short that the fibre rests at its minimum length and
    /// the force is the tendon's at that length.
    FiberAtMinimum,
    /// The tendon (and, without activation, the fibre) is slack: no force.
    Slack,
}

/// The state of the unit at a length and activation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FiberState {
    /// How the state was found.
    pub status: Status,
    /// Muscle-tendon length L [m].
    pub mt_length: Real,
    /// Fibre length lᴹ [m].
    pub fiber_length: Real,
    /// lᴹ/l₀ᴹ.
    pub norm_fiber_length: Real,
    /// Pennation angle α [rad].
    pub pennation: Real,
    /// Tendon length lᵀ [m].
    pub tendon_length: Real,
    /// Tendon strain (lᵀ − lₛᵀ)/lₛᵀ.
    pub tendon_strain: Real,
    /// Normalised fibre velocity ṽᴹ (0 in static equilibrium).
    pub norm_fiber_velocity: Real,
    /// Active fibre force F₀ a f_L f_V [N].
    pub active_force: Real,
    /// Passive fibre force F₀ f_PE [N].
    pub passive_force: Real,
    /// Fibre damping force F₀ β ṽᴹ [N].
    pub damping_force: Real,
    /// Tendon force F₀ f_T [N] (the force the unit applies).
    pub tendon_force: Real,
    /// Force-balance residual (Fᴹ cos α − Fᵀ)/F₀.
    pub residual: Real,
    /// Newton/bisection iterations used.
    pub iterations: usize,
}

/// Errors of a muscle-tendon unit.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum UnitError {
    /// The parameters or the model are not usable.
    #[error("{0}")]
    Parameters(String),
    /// A length, velocity or activation is not finite or out of [0, 1].
    #[error("{0}")]
    Input(String),
    /// No force balance (should not happen inside the physiological range).
    #[error("equilibrium not found after {iterations} iterations (residual {residual:.3e} F0)")]
    NoConvergence {
        /// Iterations used.
        iterations: usize,
        /// Last residual [F₀].
        residual: Real,
    },
}

/// A muscle-tendon unit ready to compute.
#[derive(Clone, Debug)]
pub struct HillMuscle<C = Curves> {
    /// The parameters.
    pub params: MuscleTendon,
    curves: C,
    /// Fibre damping β (0 if below [`MIN_DAMPING`]).
    damping: Real,
    rigid_tendon: bool,
    /// Pennation width h = l₀ᴹ sin α₀ [m].
    width: Real,
    /// Shortest fibre length [m].
    min_fiber_length: Real,
}

impl HillMuscle<Curves> {
    /// Build the unit for a Millard 2012 or De Groote 2016 muscle.
    pub fn new(params: &MuscleTendon) -> Result<Self, UnitError> {
        params.check().map_err(UnitError::Parameters)?;
        let (curves, damping, rigid, min_active) = match &params.model {
            HillModel::Millard2012(p) => {
                let c = MillardCurves::new(p).map_err(UnitError::Parameters)?;
                let damping = if p.fiber_damping >= MIN_DAMPING {
                    p.fiber_damping
                } else {
                    0.0
                };
                (
                    Curves::Millard(Box::new(c)),
                    damping,
                    p.rigid_tendon,
                    p.active_force_length.min_norm_active_fiber_length,
                )
            }
            HillModel::DeGrooteFregly2016(p) => (
                Curves::DeGroote(DeGrooteCurves::new(p).map_err(UnitError::Parameters)?),
                p.fiber_damping,
                p.rigid_tendon,
                0.0,
            ),
            HillModel::Thelen2003(_) => {
                return Err(UnitError::Parameters(
                    "the Thelen 2003 force model is imported but not implemented; convert the muscle to millard2012".into(),
                ));
            }
            HillModel::Schutte1993(_) => {
                return Err(UnitError::Parameters(
                    "the Schutte 1993 force model is imported but not implemented; convert the muscle to millard2012".into(),
                ));
            }
        };
        let maximum_pennation = match &params.model {
            HillModel::Millard2012(p) => p.maximum_pennation,
            _ => crate::params::DEFAULT_MAXIMUM_PENNATION,
        };
        Ok(Self::with_curves(
            params,
            curves,
            damping,
            rigid,
            min_active,
            maximum_pennation,
        ))
    }
}

impl<C: MuscleCurves> HillMuscle<C> {
    /// A unit with any curves: fibre damping β, rigid tendon or not, the
    /// shortest active normalised fibre length and the maximum pennation.
    pub fn with_curves(
        params: &MuscleTendon,
        curves: C,
        damping: Real,
        rigid_tendon: bool,
        min_norm_active_length: Real,
        maximum_pennation: Real,
    ) -> Self {
        let l0 = params.optimal_fiber_length;
        let width = l0 * params.pennation_at_optimal.sin();
        let min_pennated = if width > 0.0 {
            width / maximum_pennation.sin()
        } else {
            0.0
        };
        let min_fiber_length = (min_norm_active_length * l0)
            .max(min_pennated)
            .max(1e-6 * l0);
        Self {
            params: params.clone(),
            curves,
            damping,
            rigid_tendon,
            width,
            min_fiber_length,
        }
    }

    /// The curves.
    pub fn curves(&self) -> &C {
        &self.curves
    }

    /// Shortest fibre length [m].
    pub fn min_fiber_length(&self) -> Real {
        self.min_fiber_length
    }

    /// Fibre length along the tendon x = lᴹ cos α = √(lᴹ² − h²) [m].
    fn along(&self, fiber_length: Real) -> Real {
        (fiber_length * fiber_length - self.width * self.width)
            .max(0.0)
            .sqrt()
    }

    /// Fibre length from its length along the tendon [m].
    fn fiber_from_along(&self, x: Real) -> Real {
        (x * x + self.width * self.width).sqrt()
    }

    /// The state at fibre length `fiber_length` and normalised fibre
    /// velocity `v` (forces from the curves; the residual says how far from
    /// balance it is). `status` is recorded as given.
    fn state(
        &self,
        status: Status,
        mt_length: Real,
        fiber_length: Real,
        v: Real,
        activation: Real,
        iterations: usize,
    ) -> FiberState {
        let p = &self.params;
        let f0 = p.max_isometric_force;
        let x = self.along(fiber_length);
        let cos = x / fiber_length;
        let tendon_length = if self.rigid_tendon {
            p.tendon_slack_length
        } else {
            mt_length - x
        };
        let lm = fiber_length / p.optimal_fiber_length;
        // a passive or static fibre needs neither curve: f_V(0) = 1 by
        // construction of both curve sets
        let active = if activation == 0.0 {
            0.0
        } else {
            let fv = if v == 0.0 {
                1.0
            } else {
                self.curves.force_velocity(v)[0]
            };
            f0 * activation * self.curves.active_force_length(lm)[0] * fv
        };
        let passive = f0 * self.curves.fiber_force_length(lm)[0];
        let damping = f0 * self.damping * v;
        let fiber_along = (active + passive + damping) * cos;
        let tendon_force = if self.rigid_tendon {
            fiber_along.max(0.0)
        } else {
            f0 * self
                .curves
                .tendon_force_length(tendon_length / p.tendon_slack_length)[0]
        };
        FiberState {
            status,
            mt_length,
            fiber_length,
            norm_fiber_length: lm,
            pennation: (self.width / fiber_length).clamp(-1.0, 1.0).asin(),
            tendon_length,
            tendon_strain: tendon_length / p.tendon_slack_length - 1.0,
            norm_fiber_velocity: v,
            active_force: active,
            passive_force: passive,
            damping_force: damping,
            tendon_force,
            residual: (fiber_along - tendon_force) / f0,
            iterations,
        }
    }

    /// The static fibre force along the tendon, φ(x) = (a f_L + f_PE) cos α
    /// [F₀], and dφ/dx [F₀/m], at fibre length along the tendon x: with
    /// l̃ᴹ = √(x² + h²)/l₀ᴹ, dl̃ᴹ/dx = cos α/l₀ᴹ and d(cos α)/dx = h²/lᴹ³.
    fn static_fiber_along(&self, x: Real, activation: Real) -> (Real, Real) {
        let l0 = self.params.optimal_fiber_length;
        let lm_abs = self.fiber_from_along(x);
        let lm = lm_abs / l0;
        let cos = x / lm_abs;
        let fpe = self.curves.fiber_force_length(lm);
        let (fl, dfl) = if activation > 0.0 {
            let fl = self.curves.active_force_length(lm);
            (activation * fl[0], activation * fl[1])
        } else {
            (0.0, 0.0)
        };
        let fiber = fl + fpe[0];
        let dfiber = (dfl + fpe[1]) * cos / l0;
        let dcos = self.width * self.width / (lm_abs * lm_abs * lm_abs);
        (fiber * cos, dfiber * cos + fiber * dcos)
    }

    /// Change the tendon slack length [m] (the curves do not depend on it).
    pub fn set_tendon_slack_length(&mut self, length: Real) -> Result<(), UnitError> {
        if !(length.is_finite() && length > 0.0) {
            return Err(UnitError::Parameters(format!(
                "tendon slack length must be positive and finite, got {length} m"
            )));
        }
        self.params.tendon_slack_length = length;
        Ok(())
    }

    /// ∂Fᵀ/∂lₛᵀ [N/m] of a static equilibrium `state` at fixed muscle-tendon
    /// length and activation, by implicit differentiation of the force
    /// balance g(x, lₛᵀ) = φ(x) − f_T((L − x)/lₛᵀ) = 0:
    /// dx/dlₛᵀ = −(∂g/∂lₛᵀ)/(∂g/∂x), dFᵀ/dlₛᵀ = F₀ φ'(x) dx/dlₛᵀ. A fibre
    /// held at its minimum has x fixed; a slack unit has none.
    pub fn tendon_force_slack_sensitivity(&self, state: &FiberState, activation: Real) -> Real {
        self.slack_sensitivities(state, activation)[0]
    }

    /// [∂Fᵀ/∂lₛᵀ [N/m], ∂lᴹ/∂lₛᵀ] of a static equilibrium state, from one
    /// implicit differentiation (see
    /// [`tendon_force_slack_sensitivity`](Self::tendon_force_slack_sensitivity));
    /// the second predicts the fibre length after a change of lₛᵀ (a warm
    /// start for the next solve), with dlᴹ/dx = x/lᴹ.
    pub fn slack_sensitivities(&self, state: &FiberState, activation: Real) -> [Real; 2] {
        let p = &self.params;
        let (f0, ls, l) = (
            p.max_isometric_force,
            p.tendon_slack_length,
            state.mt_length,
        );
        let x = self.along(state.fiber_length);
        let fiber_per_along = x / state.fiber_length;
        match (state.status, self.rigid_tendon) {
            // a slack unit rests with its tendon just taut: x = L − lₛᵀ
            (Status::Slack, _) => [0.0, -fiber_per_along],
            (Status::FiberAtMinimum, true) => [0.0, 0.0],
            (Status::FiberAtMinimum, false) => {
                let ft = self.curves.tendon_force_length((l - x) / ls);
                [-f0 * ft[1] * (l - x) / (ls * ls), 0.0]
            }
            (Status::Converged, true) => [
                -f0 * self.static_fiber_along(x, activation).1,
                -fiber_per_along,
            ],
            (Status::Converged, false) => {
                let (_, dphi) = self.static_fiber_along(x, activation);
                let ft = self.curves.tendon_force_length((l - x) / ls);
                let dg_dx = dphi + ft[1] / ls;
                let dg_dls = ft[1] * (l - x) / (ls * ls);
                let dx = -dg_dls / dg_dx;
                [f0 * dphi * dx, fiber_per_along * dx]
            }
        }
    }

    fn check_inputs(&self, mt_length: Real, activation: Real) -> Result<(), UnitError> {
        if !(mt_length.is_finite() && mt_length > 0.0) {
            return Err(UnitError::Input(format!(
                "muscle-tendon length must be positive and finite, got {mt_length} m"
            )));
        }
        if !(0.0..=1.0).contains(&activation) {
            return Err(UnitError::Input(format!(
                "activation must lie in [0, 1], got {activation}"
            )));
        }
        Ok(())
    }

    /// Static equilibrium (ṽᴹ = 0) at muscle-tendon length `mt_length` [m]
    /// and activation `activation` (0 for a passive muscle).
    ///
    /// Outside the physiological range the status says what happened: the
    /// fibre at its minimum length, or a slack unit (zero force, the fibre
    /// as long as a slack tendon allows).
    pub fn equilibrium(&self, mt_length: Real, activation: Real) -> Result<FiberState, UnitError> {
        self.equilibrium_near(mt_length, activation, None)
    }

    /// [`equilibrium`](Self::equilibrium) with Newton started from a fibre
    /// length guess [m] (e.g. the solution at a nearby length), when the
    /// guess lies inside the bracket; the result is the same root to the
    /// tolerance, found in fewer iterations.
    pub fn equilibrium_near(
        &self,
        mt_length: Real,
        activation: Real,
        fiber_length_guess: Option<Real>,
    ) -> Result<FiberState, UnitError> {
        self.check_inputs(mt_length, activation)?;
        let p = &self.params;
        let ls = p.tendon_slack_length;
        let x_min = self.along(self.min_fiber_length);
        if self.rigid_tendon {
            let x = mt_length - ls;
            let (status, lm) = if x <= x_min {
                (Status::FiberAtMinimum, self.min_fiber_length)
            } else {
                (Status::Converged, self.fiber_from_along(x))
            };
            let mut s = self.state(status, mt_length, lm, 0.0, activation, 0);
            s.residual = 0.0;
            if s.tendon_force <= 0.0 && status == Status::Converged {
                s.status = Status::Slack;
            }
            return Ok(s);
        }
        // residual g(x) = Fᴹ cos α − Fᵀ in units of F₀, with dg/dx
        let g = |x: Real| -> (Real, Real) {
            let (fiber, dfiber) = self.static_fiber_along(x, activation);
            let ft = self.curves.tendon_force_length((mt_length - x) / ls);
            (fiber - ft[0], dfiber + ft[1] / ls)
        };
        let x_max = mt_length - ls; // tendon exactly at slack length
        if x_max <= x_min {
            // tendon slack even with the fibre at its minimum
            let lm = self.min_fiber_length;
            let mut s = self.state(Status::Slack, mt_length, lm, 0.0, activation, 0);
            if s.tendon_force > 0.0 {
                s.status = Status::FiberAtMinimum;
            }
            return Ok(s);
        }
        // the state at a root x of g with residual r after `it` iterations
        let converged = |x: Real, r: Real, it: usize| {
            let mut s = self.state(
                Status::Converged,
                mt_length,
                self.fiber_from_along(x),
                0.0,
                activation,
                it,
            );
            s.residual = r;
            s
        };
        // a warm start (a nearby solution) usually converges in a couple of
        // Newton steps: try them before classifying the bracket's ends
        if let Some(lm) = fiber_length_guess.filter(|l| l.is_finite() && *l > self.min_fiber_length)
        {
            let mut x = self.along(lm);
            for it in 1..=4 {
                if !(x > x_min && x < x_max) {
                    break;
                }
                let (r, dr) = g(x);
                if dr.is_nan() || dr <= 0.0 {
                    // flat: a slack unit, which the bracket classifies
                    break;
                }
                if r.abs() < EQUILIBRIUM_TOLERANCE {
                    return Ok(converged(x, r, it));
                }
                x -= r / dr;
            }
        }
        let (g_max, _) = g(x_max);
        if g_max <= EQUILIBRIUM_TOLERANCE {
            // the fibre carries no force where the tendon becomes taut:
            // the whole unit is slack (checked first: the common case of
            // a passive muscle, one curve evaluation)
            let lm = self.fiber_from_along(x_max);
            let mut s = self.state(Status::Slack, mt_length, lm, 0.0, activation, 0);
            s.residual = g_max;
            return Ok(s);
        }
        let (g_min, _) = g(x_min);
        if g_min >= 0.0 {
            // the fibre pulls at least as hard as the tendon even at its
            // shortest: it rests there
            return Ok(self.state(
                Status::FiberAtMinimum,
                mt_length,
                self.min_fiber_length,
                0.0,
                activation,
                0,
            ));
        }
        // bracket [a, b] with g(a) < 0 < g(b); Newton from a tendon at 1 %
        // strain (near the rigid-tendon solution), bisection when a step
        // leaves the bracket
        let (mut a, mut b) = (x_min, x_max);
        let mut x = match fiber_length_guess {
            Some(lm) if lm.is_finite() && lm > self.min_fiber_length => self.along(lm),
            _ => x_max - 0.01 * ls,
        };
        if !(x > a && x < b) {
            x = 0.5 * (a + b);
        }
        for it in 1..=100 {
            let (r, dr) = g(x);
            if r.abs() < EQUILIBRIUM_TOLERANCE {
                return Ok(converged(x, r, it));
            }
            if r < 0.0 {
                a = x;
            } else {
                b = x;
            }
            let newton = x - r / dr;
            x = if dr > 0.0 && newton > a && newton < b {
                newton
            } else {
                0.5 * (a + b)
            };
            if b - a < 1e-15 * x_max.abs().max(1.0) {
                let (r, _) = g(x);
                if r.abs() < EQUILIBRIUM_TOLERANCE {
                    continue;
                }
                return Err(UnitError::NoConvergence {
                    iterations: it,
                    residual: r,
                });
            }
        }
        let (r, _) = g(x);
        Err(UnitError::NoConvergence {
            iterations: 100,
            residual: r,
        })
    }

    /// The normalised fibre velocity ṽᴹ that balances the forces at fibre
    /// length `fiber_length` (for the fibre-length state of forward
    /// dynamics): with damping, the root of a f_L f_V(ṽ) + f_PE + βṽ =
    /// f_T/cos α (monotone in ṽ, so unique; works at zero activation);
    /// without damping, ṽ = f_V⁻¹((f_T/cos α − f_PE)/(a f_L)), which needs
    /// a f_L > 0. A rigid tendon has no fibre-length state: its fibre
    /// velocity follows the muscle-tendon velocity (see
    /// [`rigid_fiber_velocity`](Self::rigid_fiber_velocity)).
    pub fn fiber_velocity(
        &self,
        mt_length: Real,
        fiber_length: Real,
        activation: Real,
    ) -> Result<Real, UnitError> {
        self.check_inputs(mt_length, activation)?;
        if !(fiber_length.is_finite() && fiber_length >= self.min_fiber_length) {
            return Err(UnitError::Input(format!(
                "fibre length {fiber_length} m is below the minimum {} m",
                self.min_fiber_length
            )));
        }
        let p = &self.params;
        let lm = fiber_length / p.optimal_fiber_length;
        let cos = self.along(fiber_length) / fiber_length;
        let ft = self
            .curves
            .tendon_force_length((mt_length - self.along(fiber_length)) / p.tendon_slack_length)[0];
        let fl = activation * self.curves.active_force_length(lm)[0];
        let fpe = self.curves.fiber_force_length(lm)[0];
        let target = ft / cos - fpe;
        if self.damping > 0.0 {
            let h = |v: Real| {
                let fv = self.curves.force_velocity(v);
                (
                    fl * fv[0] + self.damping * v - target,
                    fl * fv[1] + self.damping,
                )
            };
            // h is increasing; bracket by doubling, then Newton-bisection
            let (mut a, mut b) = (-1.0, 1.0);
            while h(a).0 > 0.0 {
                a *= 2.0;
                if a < -1e9 {
                    return Err(UnitError::NoConvergence {
                        iterations: 0,
                        residual: h(a).0,
                    });
                }
            }
            while h(b).0 < 0.0 {
                b *= 2.0;
                if b > 1e9 {
                    return Err(UnitError::NoConvergence {
                        iterations: 0,
                        residual: h(b).0,
                    });
                }
            }
            let mut v = 0.0_f64.clamp(a, b);
            for it in 0..100 {
                let (r, dr) = h(v);
                if r.abs() < VELOCITY_TOLERANCE {
                    return Ok(v);
                }
                if r < 0.0 {
                    a = v;
                } else {
                    b = v;
                }
                let newton = v - r / dr;
                v = if newton > a && newton < b {
                    newton
                } else {
                    0.5 * (a + b)
                };
                if b - a < 1e-15 {
                    return Ok(v);
                }
                if it == 99 {
                    return Err(UnitError::NoConvergence {
                        iterations: 100,
                        residual: r,
                    });
                }
            }
            Ok(v)
        } else {
            if fl <= 1e-12 {
                return Err(UnitError::Input(
                    "an undamped elastic-tendon muscle has no fibre velocity at zero active force (give it fibre damping, as seed 002 does)".into(),
                ));
            }
            Ok(self.curves.force_velocity_inverse(target / fl)[0])
        }
    }

    /// True if the tendon is treated as rigid: the fibre length follows
    /// the path, with no fibre-length state.
    pub fn has_rigid_tendon(&self) -> bool {
        self.rigid_tendon
    }

    /// Fibre velocity of a rigid-tendon unit from the muscle-tendon
    /// lengthening speed: l̇ᴹ = L̇ cos α [m/s].
    pub fn rigid_fiber_velocity(&self, fiber_length: Real, mt_velocity: Real) -> Real {
        mt_velocity * self.along(fiber_length) / fiber_length
    }

    /// Fibre length of the unit with its tendon taken as rigid at its
    /// slack length (static optimisation's rigid-tendon muscle):
    /// lᴹ = √((L − lₛᵀ)² + h²), h = l₀ᴹ sin α₀, and no shorter than the
    /// minimum fibre length [m].
    pub fn rigid_tendon_fiber_length(&self, mt_length: Real) -> Real {
        self.fiber_from_along((mt_length - self.params.tendon_slack_length).max(0.0))
            .max(self.min_fiber_length)
    }

    /// The unit's state at a given fibre length and fibre velocity [m/s]
    /// (for dynamics; `status` Converged, the residual is the imbalance).
    pub fn state_at(
        &self,
        mt_length: Real,
        fiber_length: Real,
        fiber_velocity: Real,
        activation: Real,
    ) -> FiberState {
        let v = fiber_velocity
            / (self.params.optimal_fiber_length * self.params.max_contraction_velocity);
        self.state(Status::Converged, mt_length, fiber_length, v, activation, 0)
    }

    /// Time derivative of the fibre length [m/s] for forward dynamics.
    pub fn fiber_length_derivative(
        &self,
        mt_length: Real,
        fiber_length: Real,
        activation: Real,
    ) -> Result<Real, UnitError> {
        let v = self.fiber_velocity(mt_length, fiber_length, activation)?;
        Ok(v * self.params.optimal_fiber_length * self.params.max_contraction_velocity)
    }

    /// Activation dynamics (Thelen 2003 / Millard 2012 first-order form):
    /// ȧ = (u − a)/τ, τ = τₐ (0.5 + 1.5a) when u > a, else τ_d/(0.5 + 1.5a),
    /// with a and u clamped to [minimum, 1] [1/s].
    pub fn activation_derivative(&self, excitation: Real, activation: Real) -> Real {
        let act = &self.params.activation;
        let u = excitation.clamp(act.minimum, 1.0);
        let a = activation.clamp(act.minimum, 1.0);
        let tau = if u > a {
            act.activation_time_constant * (0.5 + 1.5 * a)
        } else {
            act.deactivation_time_constant / (0.5 + 1.5 * a)
        };
        (u - a) / tau
    }
}
