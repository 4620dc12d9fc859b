//! Errors of a recruitment: each names the muscle, coordinate or frame and
//! what was expected.

use digitus_math::Real;
use std::fmt;

/// The torque the muscles cannot deliver at one coordinate.
#[derive(Clone, Debug, PartialEq)]
pub struct Shortfall {
    /// Coordinate name.
    pub coordinate: String,
    /// The torque left unbalanced with every muscle at its best [N·m or N]:
    /// τ_required − Σ r F (positive: more flexion torque was needed).
    pub torque: Real,
    /// True if no muscle crosses the coordinate at all.
    pub uncrossed: bool,
}

/// Why one frame has no recruitment.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FrameError {
    /// An input vector has the wrong length or a value that is not finite.
    #[error("{0}")]
    Input(String),
    /// A muscle path could not be evaluated at the posture.
    #[error("muscle geometry: {0}")]
    Geometry(String),
    /// No activations in [0, 1] balance the torques: the torque missing at
    /// each coordinate that cannot be balanced, from the least-squares
    /// reserve problem (min Σ s² with the muscles anywhere in [0, 1]).
    #[error("{}", infeasible_message(.0))]
    Infeasible(Vec<Shortfall>),
    /// The solver stopped without a solution on a problem that is feasible
    /// (its status, and the balance residual of its last iterate when it
    /// has one).
    #[error("the optimiser stopped without a solution: {0}")]
    Solver(String),
}

fn infeasible_message(list: &[Shortfall]) -> String {
    let parts: Vec<String> = list
        .iter()
        .map(|s| {
            let why = if s.uncrossed {
                " (no muscle crosses it)"
            } else {
                ""
            };
            format!("{} short by {:+.6} N·m{why}", s.coordinate, s.torque)
        })
        .collect();
    format!(
        "the muscles cannot balance the joint torques: {}; enable reserve actuators to continue with reserve torques",
        parts.join(", ")
    )
}

/// An error of a recruitment run.
#[derive(Clone, Debug, PartialEq)]
pub enum RecruitError {
    /// The model or the options cannot be used (a muscle without a Hill
    /// model, an exponent below 1, a non-positive reserve torque).
    Setup(String),
    /// One frame failed.
    Frame {
        /// 0-based frame index.
        index: usize,
        /// Its time [s].
        time: Real,
        /// What failed.
        error: FrameError,
    },
}

impl fmt::Display for RecruitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RecruitError::Setup(m) => write!(f, "{m}"),
            RecruitError::Frame { index, time, error } => {
                write!(f, "frame {} (t = {time} s): {error}", index + 1)
            }
        }
    }
}

impl std::error::Error for RecruitError {}
