//! Errors of URDF import and export.

use digitus_body::BodyError;
use std::path::PathBuf;

/// Errors of [`to_urdf`](crate::to_urdf), [`from_urdf`](crate::from_urdf)
/// and [`from_urdf_file`](crate::from_urdf_file).
///
/// `element` strings name the offending item as `kind 'name'`, e.g.
/// `joint 'mcp2'`, `link 'proximal2'`, `coupler 'dip2_pip2'`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum UrdfError {
    /// urdf-rs could not parse the text (malformed XML, a missing required
    /// element or attribute, a malformed number).
    #[error("cannot parse URDF: {message}")]
    Parse {
        /// The message from urdf-rs.
        message: String,
    },
    /// urdf-rs could not serialise the robot.
    #[error("cannot write URDF: {message}")]
    Write {
        /// The message from urdf-rs.
        message: String,
    },
    /// A file could not be read.
    #[error("cannot read {}: {message}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's message.
        message: String,
    },
    /// An error in the contents of a file read by
    /// [`from_urdf_file`](crate::from_urdf_file).
    #[error("{}: {error}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong in it.
        error: Box<UrdfError>,
    },
    /// A URDF that parses but does not describe a valid tree: unknown or
    /// duplicate names, a link with two parent joints, several roots,
    /// non-finite numbers, inverted limits.
    #[error("{element}: {reason}")]
    Invalid {
        /// The offending element, e.g. `joint 'mcp2'`.
        element: String,
        /// What is wrong.
        reason: String,
    },
    /// Something one side can hold and the other cannot: URDF `floating`,
    /// `planar` and `spherical` joints on import; non-identity axis
    /// functions, non-linear couplers, a coordinate driving several axes or
    /// colliding names on export.
    #[error("{element}: not representable: {reason}")]
    Unsupported {
        /// The offending element, e.g. `coupler 'dip2_pip2'`.
        element: String,
        /// Why it cannot be converted.
        reason: String,
    },
    /// The skeleton (given to the export, or built by the import) is not
    /// valid according to [`digitus_body::Skeleton::new`].
    #[error("invalid skeleton: {0}")]
    Skeleton(#[from] BodyError),
}

impl UrdfError {
    /// The error without its [`UrdfError::File`] wrapper (the error itself
    /// for every other variant).
    pub fn inner(&self) -> &UrdfError {
        match self {
            UrdfError::File { error, .. } => error.inner(),
            other => other,
        }
    }
}

/// `kind 'name'`, the element string of errors.
pub(crate) fn el(kind: &str, name: &str) -> String {
    format!("{kind} '{name}'")
}
