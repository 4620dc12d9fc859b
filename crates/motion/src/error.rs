//! Errors of reading and writing motion and data files.
//!
//! Every error found in a file carries a [`Location`]: the file (when the
//! caller gave one), the 1-based line and, where one field is at fault, the
//! 1-based character column where that field starts. The message says what
//! was expected.

use std::fmt;
use std::path::{Path, PathBuf};

/// Where in a file an error is.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct Location {
    /// The file, if the text came from one.
    pub file: Option<PathBuf>,
    /// 1-based line. A line one past the end of the file means "the file
    /// ended where this line was expected".
    pub line: usize,
    /// 1-based character column where the offending field starts, when one
    /// field is at fault.
    pub column: Option<usize>,
}

impl Location {
    /// A location in `file` (if any) at `line`, `column` (both 1-based).
    pub fn new(file: Option<&Path>, line: usize, column: Option<usize>) -> Self {
        Location {
            file: file.map(Path::to_path_buf),
            line,
            column,
        }
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (&self.file, self.column) {
            (Some(p), Some(c)) => write!(f, "{}:{}:{}: ", p.display(), self.line, c),
            (Some(p), None) => write!(f, "{}:{}: ", p.display(), self.line),
            (None, Some(c)) => write!(f, "line {}, column {}: ", self.line, c),
            (None, None) => write!(f, "line {}: ", self.line),
        }
    }
}

/// Errors of `digitus-motion`.
///
/// The variants found in a file carry a [`Location`]; [`MotionError::line`],
/// [`MotionError::column`] and [`MotionError::file`] read it whatever the
/// variant.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum MotionError {
    /// A header, label line or structure that does not follow the format.
    #[error("{location}{message}")]
    Format {
        /// Where.
        location: Location,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A field that should be a number is not one (or is infinite).
    #[error("{location}field {field} ('{label}'): expected {expected}, found '{text}'")]
    Number {
        /// Where (the column is that of the field).
        location: Location,
        /// 1-based index of the field in its line.
        field: usize,
        /// The label of the field's column (`time`, `Frame#` or a data label).
        label: String,
        /// The text found.
        text: String,
        /// What was expected, e.g. "a number" or "a finite number".
        expected: &'static str,
    },
    /// A missing value (`nan`, `NaN`, `-nan(ind)` or, in CSV, an empty field)
    /// where the caller did not allow one.
    #[error(
        "{location}field {field} ('{label}'): missing value '{text}'; read with \
         ReadOptions {{ allow_nan: true }} to keep missing values as NaN"
    )]
    NotANumber {
        /// Where (the column is that of the field).
        location: Location,
        /// 1-based index of the field in its line.
        field: usize,
        /// The label of the field's column.
        label: String,
        /// The text found.
        text: String,
    },
    /// A data row with a different number of fields than there are columns.
    #[error("{location}expected {expected} fields (one per column label), found {found}")]
    Ragged {
        /// Where (the column is that of the first extra field, if any).
        location: Location,
        /// Fields expected (time and frame columns included).
        expected: usize,
        /// Fields found.
        found: usize,
    },
    /// A time that does not increase strictly.
    #[error(
        "{location}time {time} s is not after the previous row's time {previous} s \
         (line {previous_line}); time must increase strictly"
    )]
    Time {
        /// Where (the column is that of the time field).
        location: Location,
        /// The time of this row [s].
        time: f64,
        /// The time of the previous row [s].
        previous: f64,
        /// The line of the previous row (1-based).
        previous_line: usize,
    },
    /// A count stated in the header (`nRows`, `nColumns`, `NumFrames`,
    /// `NumMarkers`) that the data contradict. The location is the header
    /// line that states the count.
    #[error("{location}{key}={stated}, but the file has {found} {what}")]
    Count {
        /// Where the count is stated.
        location: Location,
        /// The header key.
        key: &'static str,
        /// The count stated.
        stated: usize,
        /// The count found.
        found: usize,
        /// What was counted, e.g. "data rows (lines 9 to 12)".
        what: String,
    },
    /// A table that cannot be built, converted or written as asked (not
    /// from a file: no location).
    #[error("{0}")]
    Invalid(String),
    /// A file that could not be read.
    #[error("cannot read {}: {message}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's message.
        message: String,
    },
    /// A file whose extension names no format this crate reads.
    #[error(
        "{}: unknown file type; expected .sto or .mot (OpenSim Storage), .trc (markers) or .csv",
        path.display()
    )]
    UnknownFormat {
        /// The file.
        path: PathBuf,
    },
}

impl MotionError {
    /// The location in the file, for the variants found in a file.
    pub fn location(&self) -> Option<&Location> {
        match self {
            MotionError::Format { location, .. }
            | MotionError::Number { location, .. }
            | MotionError::NotANumber { location, .. }
            | MotionError::Ragged { location, .. }
            | MotionError::Time { location, .. }
            | MotionError::Count { location, .. } => Some(location),
            MotionError::Invalid(_)
            | MotionError::Io { .. }
            | MotionError::UnknownFormat { .. } => None,
        }
    }

    /// The 1-based line of the error, if it was found in a file.
    pub fn line(&self) -> Option<usize> {
        self.location().map(|l| l.line)
    }

    /// The 1-based character column of the offending field, if one field is
    /// at fault.
    pub fn column(&self) -> Option<usize> {
        self.location().and_then(|l| l.column)
    }

    /// The file the error is in, if known.
    pub fn file(&self) -> Option<&Path> {
        match self {
            MotionError::Io { path, .. } | MotionError::UnknownFormat { path } => Some(path),
            _ => self.location().and_then(|l| l.file.as_deref()),
        }
    }

    /// A [`MotionError::Format`] at `line`, `column` of `file`.
    pub(crate) fn format(
        file: Option<&Path>,
        line: usize,
        column: Option<usize>,
        message: impl Into<String>,
    ) -> Self {
        MotionError::Format {
            location: Location::new(file, line, column),
            message: message.into(),
        }
    }
}
