//! Errors of skeleton construction and evaluation.

use std::fmt;

/// The kind of model element an error refers to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ElementKind {
    /// A segment (rigid body).
    Segment,
    /// A joint.
    Joint,
    /// A coordinate.
    Coordinate,
    /// A coordinate coupler.
    Coupler,
    /// A landmark (named point on a segment).
    Landmark,
}

impl fmt::Display for ElementKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ElementKind::Segment => "segment",
            ElementKind::Joint => "joint",
            ElementKind::Coordinate => "coordinate",
            ElementKind::Coupler => "coupler",
            ElementKind::Landmark => "landmark",
        })
    }
}

/// Which element (and which of its fields) an error is about. `index` is the
/// element's position in its list of the spec, so that a file reader can
/// point at its line.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ElementRef {
    /// Element kind.
    pub kind: ElementKind,
    /// Position in the spec's list of that kind.
    pub index: usize,
    /// Element name (may be empty for unnamed elements).
    pub name: String,
    /// The offending field, e.g. `"parent"`.
    pub field: &'static str,
}

impl fmt::Display for ElementRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} '{}'", self.kind, self.name)?;
        if !self.field.is_empty() {
            write!(f, ", field '{}'", self.field)?;
        }
        Ok(())
    }
}

/// Errors of `digitus-body`.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum BodyError {
    /// A name that refers to nothing.
    #[error("{element}: unknown {what} '{name}'")]
    UnknownName {
        /// Where the reference is.
        element: ElementRef,
        /// What kind of thing was looked for.
        what: ElementKind,
        /// The name that was not found.
        name: String,
    },
    /// Two elements of one kind share a name.
    #[error("{element}: duplicate {} name '{}'", element.kind, element.name)]
    Duplicate {
        /// The second element with that name.
        element: ElementRef,
    },
    /// A value or structure that is not allowed.
    #[error("{element}: {message}")]
    Invalid {
        /// The element.
        element: ElementRef,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A vector passed to an evaluation has the wrong length.
    #[error("{what} has {got} entries, expected {expected}")]
    Dimension {
        /// Which argument.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The expected length.
        expected: usize,
    },
    /// An input or result is NaN or infinite.
    #[error("non-finite value in {what}")]
    NonFinite {
        /// Where.
        what: String,
    },
    /// The mass matrix of the free coordinates is not positive definite.
    #[error(
        "mass matrix of the free coordinates is singular (a free coordinate moves no mass?): {coordinates}"
    )]
    SingularMassMatrix {
        /// Names of the free coordinates.
        coordinates: String,
    },
}
