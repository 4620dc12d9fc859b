//! The mechanisms library: every physical effect digitus can add to a
//! model, with its parameters, physics and reference, and the inputs its
//! error depends on.
//!
//! Each mechanism's first parameter is its amplitude: the value that
//! switches it off is 0, the nominal value 1 is the effect as the default
//! hand models it, and the prior range is what a subject may plausibly
//! have. On static observations (moment arms, passive torques at rest) a
//! mechanism that acts through speeds or time (damping, activation
//! dynamics, the DIP-PIP coupling of a movement) has no sensitivity: the
//! diagnosis reports it as undetectable by the design, not as absent.

use crate::measure::Kind;
use digitus_math::Real;
use serde::Serialize;

/// One parameter of a mechanism.
#[derive(Clone, Debug, Serialize)]
pub struct Parameter {
    /// Name.
    pub name: &'static str,
    /// The value that switches the mechanism off.
    pub off: Real,
    /// The default hand's value.
    pub nominal: Real,
    /// Plausible range for a subject (the synthetic studies draw from it).
    pub prior: [Real; 2],
    /// Unit (`1` for a dimensionless scale).
    pub unit: &'static str,
}

/// A mechanism of the library.
#[derive(Clone, Debug, Serialize)]
pub struct Mechanism {
    /// Name (also the model mechanism it switches, where it has one).
    pub name: &'static str,
    /// One-paragraph physics.
    pub physics: &'static str,
    /// Where its form and numbers come from.
    pub reference: &'static str,
    /// Parameters, the amplitude first.
    pub parameters: Vec<Parameter>,
    /// What its error depends on: the inputs a design must vary to see it
    /// (the same phrase for the same input across mechanisms, so that two
    /// mechanisms' lists show what one has and the other not).
    pub depends_on: &'static [&'static str],
    /// The observation kinds on which it can be screened.
    pub observable_in: &'static [Kind],
}

fn amplitude(prior: [Real; 2]) -> Parameter {
    Parameter {
        name: "amplitude",
        off: 0.0,
        nominal: 1.0,
        prior,
        unit: "1",
    }
}

/// The library, in a fixed order.
pub fn library() -> Vec<Mechanism> {
    use Kind::*;
    vec![
        Mechanism {
            name: "gravity",
            physics: "The weight of the hand's segments acting at their centres of mass: the generalised force Q = -Σ m_i J_iᵀ g, which depends on the posture and on how the forearm is held (it reverses between palm down and palm up).",
            reference: "segment masses from Buchholz et al. 1992 frusta at 1.1 g/cm³ (the foundation issue); standard gravity 9.80665 m/s²",
            parameters: vec![amplitude([0.7, 1.3])],
            depends_on: &[
                "the forearm orientation",
                "the joint's own angle",
                "the angles of the joints distal to it",
            ],
            observable_in: &[PassiveTorque, JointTorque, JointAngle],
        },
        Mechanism {
            name: "intrinsic_passive",
            physics: "The joint capsules, ligaments and skin of each finger joint resist motion with a torque that depends on that joint's own angle only: stiff towards the ends of the range, nearly free in between (ARMS 4.3's MCP, PIP and DIP bushing curves).",
            reference: "McFarland et al. 2022 (ARMS hand-wrist 4.3) after Knutson et al. 2015 and Kamper et al. 2002; seed 002 §2.3",
            parameters: vec![amplitude([0.5, 2.0])],
            depends_on: &["the joint's own angle"],
            observable_in: &[PassiveTorque, JointTorque, JointAngle],
        },
        Mechanism {
            name: "muscle_passive",
            physics: "The extrinsic finger muscles' fibres resist stretch (Millard 2012 passive force-length): their force acts through the moment arms at every joint they cross, so a finger joint's passive torque depends on the wrist angle (tenodesis).",
            reference: "Millard et al. 2013 curves, ARMS 4.3 architecture (Saul et al. 2015, McFarland et al. 2022); seed 002",
            parameters: vec![amplitude([0.5, 2.0])],
            depends_on: &[
                "the wrist angle",
                "the joint's own angle",
                "the angles of the other joints the muscles cross",
            ],
            observable_in: &[PassiveTorque, JointTorque, JointAngle],
        },
        Mechanism {
            name: "skin_ligaments",
            physics: "The skin webs between adjacent fingers resist spreading them apart: a one-sided spring on the difference of adjacent MCP abduction angles (radial positive), τ = -k max(φ_i - φ_(i+1), 0) on the radial finger and the opposite on its neighbour.",
            reference: "seed 003 (Engelhardt et al. 2020) after Gallagher et al. 2012; stiffness assumed (0.05 N m/rad nominal)",
            parameters: vec![Parameter {
                name: "stiffness",
                off: 0.0,
                nominal: SKIN_STIFFNESS,
                prior: [0.02, 0.1],
                unit: "N m/rad",
            }],
            depends_on: &[
                "the joint's own angle",
                "the MCP abduction of adjacent fingers",
            ],
            observable_in: &[PassiveTorque, JointTorque, JointAngle],
        },
        Mechanism {
            name: "wrapping",
            physics: "Muscle paths wrap over bone and pulleys (cylinders, ellipsoids) instead of running straight between via points, which changes how moment arms grow with the joint angle (seed 003's WRAP versus VIA).",
            reference: "Engelhardt et al. 2020 (seed 003); the default hand's joint crossings (models/README.md)",
            parameters: vec![amplitude([0.5, 1.0])],
            depends_on: &["the crossed joint's angle, away from its straight position"],
            observable_in: &[MomentArm, TendonExcursion, PassiveTorque],
        },
        Mechanism {
            name: "lumbrical_origin",
            physics: "The lumbricals originate on the FDP tendon and slide with it, so their length changes also with the joints the FDP crosses distal to their origin.",
            reference: "seed 003 (AnyBody fixes the origin at the FDP's neutral position); An et al. 1983 measured with the origin freed",
            parameters: vec![amplitude([0.5, 1.0])],
            depends_on: &["the PIP and DIP angles (the FDP's sliding)"],
            observable_in: &[MomentArm, TendonExcursion],
        },
        Mechanism {
            name: "finger_rhythm",
            physics: "The extensor mechanism couples the DIP to the PIP (DIP = 2/3 PIP in free movement): a kinematic constraint, seen only where the DIP is not prescribed.",
            reference: "van Zwieten et al. 2015, seed 003",
            parameters: vec![amplitude([0.5, 1.0])],
            depends_on: &["free movement of the PIP with the DIP unconstrained"],
            observable_in: &[JointAngle],
        },
        Mechanism {
            name: "tendon_compliance",
            physics: "Elastic tendons stretch under the passive muscle force, so the fibres stretch less and the passive torque rises later than with rigid tendons.",
            reference: "Millard et al. 2013 tendon force-strain (4.9 % strain at F0)",
            parameters: vec![amplitude([0.5, 1.5])],
            depends_on: &["the passive muscle force (large stretches)"],
            observable_in: &[PassiveTorque, JointAngle],
        },
        Mechanism {
            name: "joint_damping",
            physics: "Viscous damping of the finger joints, τ = -β q̇: acts only while a joint moves.",
            reference: "Tsakonas et al. 2023 in-vivo finger damping (../shared/data); seed 004",
            parameters: vec![Parameter {
                name: "damping",
                off: 0.0,
                nominal: 0.001,
                prior: [0.0002, 0.005],
                unit: "N m s/rad",
            }],
            depends_on: &["the joint speed"],
            observable_in: &[JointAngle, JointTorque],
        },
        Mechanism {
            name: "fibre_damping",
            physics: "Damping of the muscle fibres (Millard's damped equilibrium): force proportional to fibre velocity, only in movement.",
            reference: "Millard et al. 2013, damping 0.1 (seed 002)",
            parameters: vec![amplitude([0.5, 2.0])],
            depends_on: &["the joint speed"],
            observable_in: &[JointAngle],
        },
        Mechanism {
            name: "activation_dynamics",
            physics: "First-order activation dynamics delay muscle force after excitation: only visible in time series of active movements.",
            reference: "Millard et al. 2013; OpenSim's first-order activation (10 ms / 40 ms)",
            parameters: vec![amplitude([0.5, 2.0])],
            depends_on: &["the time after a change of excitation"],
            observable_in: &[JointAngle, FingertipForce],
        },
        Mechanism {
            name: "segment_scaling",
            physics: "Error in the segments' size: moment arms and gravity lever arms scale with the bones (a nuisance the fit absorbs through a size scale, listed so that a set can test it).",
            reference: "Buchholz et al. 1992 ratios; ANSUR II hand sizes (../shared/data)",
            parameters: vec![Parameter {
                name: "size_error",
                off: 0.0,
                nominal: 0.05,
                prior: [-0.05, 0.05],
                unit: "1",
            }],
            depends_on: &["every moment arm alike (a common scale)"],
            observable_in: &[MomentArm, TendonExcursion],
        },
    ]
}

/// Nominal stiffness of the inter-finger skin webs [N m/rad]. Assumed:
/// seed 003 takes its values from Gallagher et al. 2012's skin
/// measurements, which the paper does not tabulate; 0.05 N m/rad is of the
/// order of the MCP abduction stiffness of Tsakonas et al. 2023.
pub const SKIN_STIFFNESS: Real = 0.05;

/// The library entry named `name`.
pub fn find(name: &str) -> Option<Mechanism> {
    library().into_iter().find(|m| m.name == name)
}
