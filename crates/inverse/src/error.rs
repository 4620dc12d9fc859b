//! Errors of inverse dynamics: bad files, names, options and states.

use digitus_motion::MotionError;

/// Errors of `digitus-inverse`. Every message names the file (or `motion
/// table` / `external loads` when the data came from memory) and the
/// element at fault.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum InverseError {
    /// A file that cannot be read or parsed (its own message names it).
    #[error(transparent)]
    Motion(#[from] MotionError),
    /// Data that was read but does not fit the model or the method.
    #[error("{source_name}: {message}")]
    Input {
        /// The file, or what the data is.
        source_name: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The dynamics failed at one frame (a posture outside the model's
    /// reach, a non-finite value).
    #[error("{source_name}: frame {frame} (t = {time} s): {message}")]
    Frame {
        /// The motion file, or `motion table`.
        source_name: String,
        /// 0-based frame index.
        frame: usize,
        /// Time of the frame [s].
        time: f64,
        /// What failed.
        message: String,
    },
}
