//! Simulation over time for digitus.
//!
//! * [`ode`] integrates a stiff system `dy/dt = f(t, y)` with error control:
//!   an L-stable, stiffly accurate ESDIRK of order 3 with an embedded order-2
//!   error estimate (Kennedy & Carpenter 2003), Newton on the stages with a
//!   finite-difference Jacobian that is reused across steps, and dense output
//!   at requested times.
//!
//! * [`explicit`] integrates a non-stiff system by Dormand-Prince 5(4)
//!   with error control.
//!
//! * [`rosenbrock`] integrates a mildly stiff system that approximates its
//!   own Jacobian by the Rosenbrock-W method ROS34PW2 (a PD-controlled
//!   finger: the controller's gains give J̃ in closed form).
//!
//! The musculoskeletal system (free coordinates, speeds, fibre lengths) is
//! built on this integrator; this crate's solver itself knows nothing of hands.
#![warn(missing_docs)]

pub mod explicit;
mod iteration;
pub mod ode;
pub mod protocol;
pub mod rosenbrock;
pub mod run;
pub mod system;
pub mod trajectory;

pub use explicit::{integrate_explicit, integrate_explicit_recorded, integrate_explicit_replayed};
pub use ode::{AbsoluteTolerance, OdeError, OdeOptions, OdeSystem, Solution, Stats, integrate};
pub use rosenbrock::{ApproximateJacobian, integrate_rosenbrock_w};
