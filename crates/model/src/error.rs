//! Errors of model assembly, scaling and files.

use std::fmt;
use std::path::PathBuf;

/// Where in a file an error is.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct Location {
    /// The file, if the model came from one.
    pub file: Option<PathBuf>,
    /// 1-based line.
    pub line: Option<usize>,
    /// 1-based column.
    pub column: Option<usize>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (&self.file, self.line) {
            (Some(p), Some(l)) => write!(f, "{}:{}:{}: ", p.display(), l, self.column.unwrap_or(1)),
            (Some(p), None) => write!(f, "{}: ", p.display()),
            (None, Some(l)) => write!(f, "line {}:{}: ", l, self.column.unwrap_or(1)),
            (None, None) => Ok(()),
        }
    }
}

/// Errors of `digitus-model`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// A model file that is not valid TOML or does not follow the format.
    #[error("{location}{message}")]
    File {
        /// Where.
        location: Location,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The model is not a valid skeleton (names, tree, values).
    #[error("{location}{error}")]
    Skeleton {
        /// Where, if known.
        location: Location,
        /// The skeleton error.
        error: Box<digitus_body::BodyError>,
    },
    /// A mechanism refers to something that does not exist or has bad values.
    #[error("{location}mechanism '{mechanism}': {message}")]
    Mechanism {
        /// Where, if known.
        location: Location,
        /// Mechanism name.
        mechanism: String,
        /// What is wrong.
        message: String,
    },
    /// A muscle or obstacle that refers to something unknown or is malformed.
    #[error("{location}{message}")]
    Muscle {
        /// Where, if known.
        location: Location,
        /// The element: (is an obstacle, index in the model's list).
        element: (bool, usize),
        /// What is wrong.
        message: String,
    },
    /// A subject size outside the physical range.
    #[error("{0}")]
    Subject(String),
    /// A computation on a valid model failed at a state (a path that
    /// cannot be wrapped, a muscle without equilibrium); the message says
    /// which element.
    #[error("{0}")]
    Evaluation(String),
    /// Reading or writing a file failed.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        error: std::io::Error,
    },
}
