//! Switchable physical mechanisms of a model.
//!
//! Each mechanism has a name, an on/off switch and named parameters. The
//! skeleton alone is pure rigid-body mechanics; mechanisms add gravity,
//! passive joint torques and kinematic couplings. Later issues add muscles'
//! passive forces, tendon compliance and the rest of the mechanism library.

use digitus_body::CouplerSpec;
use digitus_math::{Real, Vec3};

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

/// What a mechanism does.
#[derive(Clone, Debug, PartialEq)]
pub enum MechanismKind {
    /// Gravity on every segment.
    Gravity(Gravity),
    /// Intrinsic passive joint stiffness and damping, linear.
    JointViscoelastic(Vec<JointSpringDamper>),
    /// Coordinates driven by others (e.g. DIP = 2/3 PIP).
    CoordinateCoupling(Vec<CouplerSpec>),
}

impl MechanismKind {
    /// The file keyword of this kind.
    pub fn keyword(&self) -> &'static str {
        match self {
            MechanismKind::Gravity(_) => "gravity",
            MechanismKind::JointViscoelastic(_) => "joint_viscoelastic",
            MechanismKind::CoordinateCoupling(_) => "coordinate_coupling",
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
