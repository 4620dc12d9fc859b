//! Switchable physical mechanisms of a model.
//!
//! Each mechanism has a name, an on/off switch and named parameters. The
//! skeleton alone is pure rigid-body mechanics; mechanisms add gravity,
//! passive joint torques, kinematic couplings, muscles' passive forces and
//! the switch between wrapped and via-point-only muscle paths. Later issues
//! add tendon compliance and the rest of the mechanism library.

use digitus_body::CouplerSpec;
use digitus_math::function::Function;
use digitus_math::{Iso3, Real, Vec3};

/// Standard gravity, 9.80665 m/s² (3rd CGPM, 1901).
pub const STANDARD_GRAVITY: Real = 9.806_65;

/// How the forearm is held, with the hand horizontal. The forearm frame has
/// X volar, Y proximal, Z radial (right hand, ISB: Wu et al. 2005).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ForearmOrientation {
    /// Palm down: gravity points volar, g = (+9.81, 0, 0); it opposes wrist
    /// extension (seed 002's pronated case).
    Pronated,
    /// Palm up: gravity points dorsal, g = (−9.81, 0, 0).
    Supinated,
    /// Thumb up: gravity points ulnar, g = (0, 0, −9.81).
    Neutral,
}

impl ForearmOrientation {
    /// Parse `pronated`, `supinated` or `neutral`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "pronated" => Some(Self::Pronated),
            "supinated" => Some(Self::Supinated),
            "neutral" => Some(Self::Neutral),
            _ => None,
        }
    }
    /// The file keyword.
    pub fn name(self) -> &'static str {
        match self {
            Self::Pronated => "pronated",
            Self::Supinated => "supinated",
            Self::Neutral => "neutral",
        }
    }
}

/// Gravity: from a forearm orientation or any vector in the forearm frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Gravity {
    /// One of the standard hand-horizontal postures.
    Forearm(ForearmOrientation),
    /// Gravitational acceleration in the forearm frame [m/s²].
    Vector(Vec3),
}

impl Gravity {
    /// Gravitational acceleration in the forearm (ground) frame [m/s²].
    pub fn vector(&self) -> Vec3 {
        match *self {
            Gravity::Forearm(ForearmOrientation::Pronated) => Vec3::new(STANDARD_GRAVITY, 0.0, 0.0),
            Gravity::Forearm(ForearmOrientation::Supinated) => {
                Vec3::new(-STANDARD_GRAVITY, 0.0, 0.0)
            }
            Gravity::Forearm(ForearmOrientation::Neutral) => Vec3::new(0.0, 0.0, -STANDARD_GRAVITY),
            Gravity::Vector(g) => g,
        }
    }
}

/// A linear torsional spring and damper on one coordinate (seed 004 eqs. 6-7):
/// `τ = −k (q − q₀) − β q̇`.
#[derive(Clone, Debug, PartialEq)]
pub struct JointSpringDamper {
    /// Coordinate name.
    pub coordinate: String,
    /// Stiffness k [N·m/rad].
    pub stiffness: Real,
    /// Damping β [N·m·s/rad].
    pub damping: Real,
    /// Rest angle q₀ [rad].
    pub rest: Real,
}

/// A one-sided stiffening spring at each end of a coordinate's range, with
/// damping there (OpenSim's `CoordinateLimitForce`). Beyond the upper limit
/// q_u the generalised force is τ = −K_u s_u(q) (q − q_u) − β s_u(q) q̇,
/// with s_u rising smoothly from 0 at q_u to 1 at q_u + w (and mirrored at
/// the lower limit). Rotational values in rad and N·m/rad, translational in
/// m and N/m.
#[derive(Clone, Debug, PartialEq)]
pub struct CoordinateLimit {
    /// Coordinate name.
    pub coordinate: String,
    /// Lower and upper limit [rad or m].
    pub range: [Real; 2],
    /// Stiffness below the lower and above the upper limit [N·m/rad or N/m].
    pub stiffness: [Real; 2],
    /// Damping beyond the limits [N·m·s/rad or N·s/m].
    pub damping: Real,
    /// Width w of the transition to full stiffness [rad or m].
    pub transition: Real,
}

/// A frame fixed on a segment: its pose in the segment frame.
#[derive(Clone, Debug, PartialEq)]
pub struct SegmentFrame {
    /// Segment name.
    pub segment: String,
    /// Pose in the segment frame.
    pub frame: Iso3,
}

/// A bushing between two frames whose restoring moments and forces are
/// functions of the deflection (OpenSim's `FunctionBasedBushingForce`, the
/// ARMS 4.3 passive joint torques). The deflection of frame 2 from frame 1
/// is θ = body-fixed X-Y-Z angles of R₁ᵀR₂ and δ = R₁ᵀ(o₂ − o₁); the
/// bushing applies the generalised forces Q = −J_θᵀ (m(θ) + D_r θ̇)
/// − J_δᵀ (f(δ) + D_t δ̇) with J = ∂(θ, δ)/∂q.
#[derive(Clone, Debug, PartialEq)]
pub struct Bushing {
    /// Name.
    pub name: String,
    /// First frame.
    pub frame1: SegmentFrame,
    /// Second frame.
    pub frame2: SegmentFrame,
    /// Moments about X, Y, Z as functions of θx, θy, θz [rad → N·m];
    /// `None` is zero.
    pub moment: [Option<Function>; 3],
    /// Forces along X, Y, Z as functions of δx, δy, δz [m → N].
    pub force: [Option<Function>; 3],
    /// Damping of the angle rates [N·m·s/rad].
    pub rotational_damping: Vec3,
    /// Damping of the deflection rates [N·s/m].
    pub translational_damping: Vec3,
}

/// A double-exponential elastic joint torque with linear damping, the form
/// Kamper et al. 2002 fitted to finger joints (seed 002 §2.3):
/// τ = k₁ (e^(−k₂ (q − q₁)) − 1) − k₃ (e^(k₄ (q − q₂)) − 1) − c q̇.
/// The first term resists extension below q₁, the second flexion beyond q₂.
/// No values are built in: a model file gives them per coordinate.
#[derive(Clone, Debug, PartialEq)]
pub struct JointExponential {
    /// Coordinate name.
    pub coordinate: String,
    /// Extension-side amplitude k₁ [N·m] and rate k₂ [1/rad], onset q₁ [rad].
    pub extension: [Real; 3],
    /// Flexion-side amplitude k₃ [N·m] and rate k₄ [1/rad], onset q₂ [rad].
    pub flexion: [Real; 3],
    /// Damping c [N·m·s/rad].
    pub damping: Real,
}

impl JointExponential {
    /// τ(q, q̇) [N·m].
    pub fn torque(&self, q: Real, qdot: Real) -> Real {
        let [k1, k2, q1] = self.extension;
        let [k3, k4, q2] = self.flexion;
        k1 * ((-k2 * (q - q1)).exp() - 1.0)
            - k3 * ((k4 * (q - q2)).exp() - 1.0)
            - self.damping * qdot
    }
}

/// The passive (zero-activation) forces of muscles with Hill models,
/// applied through their moment arms: τ_q = Σᵢ Fᵀᵢ rᵢ,q. With
/// `length_dependent` false they are replaced, as seed 002 does for its
/// comparison, by one torque-angle curve per crossed coordinate, equal to
/// the muscles' torque about it with the `reference` posture elsewhere.
#[derive(Clone, Debug, PartialEq)]
pub struct MusclePassive {
    /// The muscles; empty: every muscle with a Hill model digitus
    /// computes (Millard 2012, De Groote 2016).
    pub muscles: Vec<String>,
    /// Whether the torques depend on every crossed joint (true) or only on
    /// the joint they act about.
    pub length_dependent: bool,
    /// Coordinates held while the single-joint curves are sampled
    /// (others at their defaults), e.g. the wrist at 0 [rad or m].
    pub reference: Vec<(String, Real)>,
    /// Scale s of the torques, τ_q = s Σᵢ Fᵀᵢ rᵢ,q (default 1): a
    /// subject's passive muscle torques relative to the architecture's, as
    /// `digitus fit --add muscle_passive` fits it (an amplitude of the
    /// torques, not of the fibre force: a stronger fibre would stretch its
    /// compliant tendon and shorten itself, so its torque is not
    /// proportional). In forward dynamics with excitations it scales the
    /// units' whole tendon force.
    pub scale: Real,
}

impl MusclePassive {
    /// Every muscle with a Hill model digitus computes, length dependent,
    /// unscaled: what an OpenSim model's muscles always do.
    pub fn all_muscles() -> Self {
        Self {
            muscles: Vec::new(),
            length_dependent: true,
            reference: Vec::new(),
            scale: 1.0,
        }
    }
}

/// Whether muscle paths wrap over their obstacles: seed 003's WRAP versus
/// VIA switch (Engelhardt et al. 2020: the AnyBody detailed hand runs its
/// muscles over wrapping obstacles, WRAP, or over via points only, VIA).
/// Enabled (the default), the muscles wrap over their obstacles; disabled,
/// the listed muscles' paths keep only their points (the obstacles are
/// left out), seed 003's VIA configuration.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Wrapping {
    /// The muscles the switch applies to; empty: every muscle.
    pub muscles: Vec<String>,
}

/// What a mechanism does.
#[derive(Clone, Debug, PartialEq)]
pub enum MechanismKind {
    /// Gravity on every segment.
    Gravity(Gravity),
    /// Intrinsic passive joint stiffness and damping, linear.
    JointViscoelastic(Vec<JointSpringDamper>),
    /// Coordinates driven by others (e.g. DIP = 2/3 PIP).
    CoordinateCoupling(Vec<CouplerSpec>),
    /// Stiff springs at the ends of coordinate ranges.
    CoordinateLimit(Vec<CoordinateLimit>),
    /// Nonlinear bushings between segment frames (passive joint torques).
    Bushing(Vec<Bushing>),
    /// Double-exponential passive joint torques (Kamper et al. 2002 form).
    JointExponential(Vec<JointExponential>),
    /// Passive muscle forces through their moment arms (tenodesis).
    MusclePassive(MusclePassive),
    /// Muscle paths over their obstacles (enabled) or over their points
    /// only (disabled): seed 003's WRAP versus VIA.
    Wrapping(Wrapping),
}

impl MechanismKind {
    /// The file keyword of this kind.
    pub fn keyword(&self) -> &'static str {
        match self {
            MechanismKind::Gravity(_) => "gravity",
            MechanismKind::JointViscoelastic(_) => "joint_viscoelastic",
            MechanismKind::CoordinateCoupling(_) => "coordinate_coupling",
            MechanismKind::CoordinateLimit(_) => "coordinate_limit",
            MechanismKind::Bushing(_) => "bushing",
            MechanismKind::JointExponential(_) => "joint_exponential",
            MechanismKind::MusclePassive(_) => "muscle_passive",
            MechanismKind::Wrapping(_) => "wrapping",
        }
    }
}

/// A named, switchable mechanism.
#[derive(Clone, Debug, PartialEq)]
pub struct Mechanism {
    /// Unique name, e.g. `gravity`, `finger_rhythm`.
    pub name: String,
    /// Switched on?
    pub enabled: bool,
    /// What it does, with its parameters.
    pub kind: MechanismKind,
}
