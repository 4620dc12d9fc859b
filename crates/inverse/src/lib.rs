//! Inverse dynamics of recorded motions: the joint torques that produce a
//! motion of the hand, net and active.
//!
//! ```text
//! .mot/.sto/.csv --Recorded::read-->    Recorded { time, q (model order, SI), warnings }
//! Recorded       --kinematics(Smoothing)--> Kinematics { q, q̇, q̈ }   (filter::LowPass, derivative)
//! Kinematics + ExternalLoads --torques--> [Frame { time, q, q̇, q̈, net τ, passive τ_p, active τ − τ_p }]
//! solve = kinematics + torques  -->     InverseDynamics (peaks, table in OpenSim's ID layout)
//! ```
//! * [`filter`]: zero-phase low-pass Butterworth (filtfilt), 20 Hz and
//!   order 2 by default (seed 000; Winter 2009).
//! * [`derivative`]: q̇, q̈ by finite differences of high order (9-point
//!   stencils by default) of the filtered q.
//! * [`external`]: point forces on segments from a .sto file.
//! * [`dynamics`]: RNEA (`digitus-body`) with the model's gravity, minus the
//!   model's passive joint torques.
//!
//! Does not: recruit muscles (the active torques are its input), print, or
//! write files.
#![warn(missing_docs)]

pub mod derivative;
pub mod dynamics;
mod error;
pub mod external;
pub mod filter;
pub mod motion;

pub use dynamics::{CoordinatePeak, Frame, InverseDynamics, Peak, solve, torques};
pub use error::InverseError;
pub use external::{ExternalLoads, PointForce};
pub use filter::LowPass;
pub use motion::{Kinematics, Recorded, Smoothing};
