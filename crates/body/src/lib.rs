//! Segments, joints and coordinates of a kinematic tree, their mass
//! properties, kinematics and rigid-body dynamics.
//!
//! Data flow:
//! ```text
//! SkeletonSpec (names, plain data) --Skeleton::new--> Skeleton (validated, compiled)
//! Skeleton + q [rad|m]             --poses-->         Poses (x_gb of every segment)
//! Skeleton + (q, q̇, q̈, g)         --inverse_dynamics--> τ [N·m|N]
//! Skeleton + q                     --mass_matrix-->    M(q)
//! Skeleton + (q, q̇, τ, g)         --forward_dynamics--> q̈
//! Skeleton + (q, q̇, q̈, g, loads)  --joint_reactions_at--> parent-on-child force, moment per joint
//! ```
//! The root segment (the forearm in a hand model) is fixed to the world:
//! its frame is the ground frame G of every result.
//!
//! Does not: know muscles, files or hand anatomy (see `digitus-model`).
#![warn(missing_docs)]

mod dynamics;
mod error;
mod kinematics;
pub mod mass;
mod reaction;
mod serial;
mod skeleton;

pub use dynamics::{DynamicsWorkspace, ForwardDynamics};
pub use error::{BodyError, ElementKind, ElementRef};
pub use kinematics::Poses;
pub use mass::MassProperties;
pub use reaction::{JointReaction, JointReactions, ReactionFrame};
pub use serial::{ChainMatrix, MAX_LINKS, SerialChain};
pub use skeleton::{
    AxisMotion, AxisSpec, CoordinateIndex, CoordinateSpec, CouplerSpec, JointSpec, LandmarkIndex,
    LandmarkSpec, MassSpec, SegmentIndex, SegmentSpec, Skeleton, SkeletonSpec,
};
