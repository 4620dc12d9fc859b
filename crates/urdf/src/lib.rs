//! URDF import and export of digitus skeletons, through `urdf-rs`.
//!
//! ```text
//! SkeletonSpec --to_urdf-->   URDF text (one <link> per segment, <joint>s, <mimic>s)
//! URDF text    --from_urdf--> SkeletonSpec (checked with Skeleton::new)
//! ```
//! Units are SI on both sides (m, kg, kg·m², rad). URDF `rpy` is fixed-axis
//! roll-pitch-yaw, `R = Rz(yaw)·Ry(pitch)·Rx(roll)`.
//!
//! Mapping:
//! * segment ↔ link (inertial at the centre of mass, inertia about it);
//! * weld ↔ `fixed` joint; one rotation or translation axis ↔ `revolute` or
//!   `prismatic` joint named after the coordinate, limits ↔ coordinate range;
//! * a joint of N > 1 axes ↔ N URDF joints joined by massless links named
//!   `<child>__<coordinate>` ([`intermediate_link_name`]), collapsed back on
//!   import;
//! * linear coupler ↔ `<mimic multiplier offset>`.
//!
//! URDF cannot hold, so export loses: landmarks, the names of moving joints
//! (URDF joints are named after their coordinates), coupler names,
//! coordinate defaults and the clamped and locked flags, solid mass kinds
//! (written as explicit inertials), and the segment frame of a child whose
//! joint has a non-identity frame in the child (URDF link frames are joint
//! frames; the inertial and child joints are re-expressed, so kinematics and
//! dynamics are unchanged). Export refuses ([`UrdfError::Unsupported`]) axis
//! functions other than the identity, non-linear couplers and a coordinate
//! that drives several axes.
//!
//! Import ignores visual and collision geometry, materials, effort and
//! velocity limits, joint dynamics, calibration and safety controllers, and
//! refuses `floating`, `planar` and `spherical` joints. Export then import
//! gives the same segments, joint tree, axes, coordinates (names, order,
//! ranges) and couplers, and the same kinematics and dynamics.
#![warn(missing_docs)]

mod error;
mod export;
mod frames;
mod import;

pub use error::UrdfError;
pub use export::to_urdf;
pub use import::{from_urdf, from_urdf_file};

/// The `effort` (N·m or N) written into every `<limit>`: URDF requires the
/// attribute, digitus has no actuator limits, so 0 stands for "unspecified".
pub const EXPORT_EFFORT: f64 = 0.0;

/// The `velocity` (rad/s or m/s) written into every `<limit>`: URDF requires
/// the attribute, digitus has no velocity limits, so 0 stands for
/// "unspecified".
pub const EXPORT_VELOCITY: f64 = 0.0;

/// The half-range (m) given on import to a `prismatic` joint whose limit is
/// missing (infinite, URDF 1.2): digitus coordinates need a finite range.
/// Rotations without limits get ±π rad.
pub const UNLIMITED_TRANSLATION: f64 = 1.0;

/// Name of the massless intermediate link after the axis driven by
/// `coordinate` in a multi-axis joint to segment `child`:
/// `<child>__<coordinate>` (two underscores).
///
/// A universal joint `wrist` (palm, axes `wrist_flex` then `wrist_dev`) is
/// exported as URDF joint `wrist_flex` (forearm → `palm__wrist_flex`), then
/// `wrist_dev` (`palm__wrist_flex` → `palm`).
pub fn intermediate_link_name(child: &str, coordinate: &str) -> String {
    format!("{child}__{coordinate}")
}
