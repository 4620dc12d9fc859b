//! Motion and data files: OpenSim Storage (`.sto`, `.mot`), `.trc` marker
//! trajectories and plain CSV, read into and written from one [`Table`].
//!
//! ```text
//! .sto / .mot text --read_storage--> Table { labels, units, time [s], rows, Metadata }
//! .trc text        --read_trc------> Table (marker X Y Z in m; file's unit in Metadata::units)
//! .csv text        --read_csv------> Table (units parsed from the labels)
//! file path        --read_file-----> by extension, the path in every error
//! Table            --coordinates_si(rotational labels)--> Table in rad and m
//! Table            --write_storage / write_trc / write_csv--> String
//! ```
//!
//! Inside digitus everything is SI (m, s, rad); files state their units and
//! this crate keeps what they state: [`Metadata::in_degrees`] (OpenSim's
//! `inDegrees`, which applies to rotational coordinates only), per-column
//! units from CSV labels (`mcp2_flex_deg`, `mcp2_flex [deg]`, see
//! [`split_unit`]) and the file-wide unit ([`Metadata::units`]). Values
//! stay in the file's units except `.trc` positions, which are read into
//! metres; [`coordinates_si`] converts the rest, given which labels are
//! rotational.
//!
//! Every writer produces a string (callers write files, through a
//! temporary file and a rename) in which every number is written in the
//! shortest form that reads back to the same bits, so reading what a writer
//! wrote gives the table back exactly; each writer lists what its format
//! cannot hold.
//!
//! Errors ([`MotionError`]) name the file (when known), the 1-based line
//! and, for one bad field, its column, and say what was expected.
//!
//! What this crate does not do: resample, filter or differentiate (that is
//! for the simulation and fitting crates), read tables of vectors
//! (`DataType=Vec3`), C3D, or OpenSim's XML (`.osim`) files.
//!
//! # Example
//! ```
//! use digitus_motion::{read_storage, write_storage};
//! let sto = "Coordinates\nversion=1\nnRows=2\nnColumns=2\ninDegrees=yes\nendheader\n\
//!            time\tmcp2_flex\n0.0\t10\n0.01\t12.5\n";
//! let table = read_storage(sto, None)?;
//! assert_eq!(table.meta.name.as_deref(), Some("Coordinates"));
//! assert_eq!(table.meta.in_degrees, Some(true));
//! assert_eq!(table.time(), Some(&[0.0, 0.01][..]));
//! assert_eq!(table.column("mcp2_flex"), Some(vec![10.0, 12.5]));
//! assert_eq!(read_storage(&write_storage(&table)?, None)?, table);
//! # Ok::<(), digitus_motion::MotionError>(())
//! ```
#![warn(missing_docs)]

mod csv;
mod error;
mod si;
mod storage;
mod table;
mod text;
mod trc;

pub use csv::{UNIT_SUFFIXES, read_csv, read_csv_with, split_unit, write_csv};
pub use error::{Location, MotionError};
pub use si::coordinates_si;
pub use storage::{read_storage, read_storage_with, write_storage};
pub use table::{Metadata, Table};
pub use trc::{MARKER_AXES, read_trc, write_trc};

use std::path::Path;

/// How the readers treat missing values.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReadOptions {
    /// Keep NaN literals (`nan`, which OpenSim writes for missing values,
    /// `NaN`, `-nan(ind)`, `1.#QNAN`) and, in CSV, empty fields as NaN
    /// instead of reporting an error. Default `false`. Time is never NaN.
    /// `.trc` files always read missing markers as NaN.
    pub allow_nan: bool,
}

/// The file formats, by extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Format {
    /// OpenSim Storage, `.sto` or `.mot`.
    Storage,
    /// Marker trajectories, `.trc`.
    Trc,
    /// Plain CSV, `.csv`.
    Csv,
}

impl Format {
    /// The format of `path` by its extension (ASCII case ignored): `.sto`
    /// and `.mot` → Storage, `.trc` → Trc, `.csv` → Csv.
    pub fn from_path(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "sto" | "mot" => Some(Format::Storage),
            "trc" => Some(Format::Trc),
            "csv" => Some(Format::Csv),
            _ => None,
        }
    }

    /// Reads `text` in this format (`file` only goes into error messages).
    ///
    /// # Errors
    /// Those of [`read_storage_with`], [`read_trc`] or [`read_csv_with`].
    pub fn read(
        self,
        text: &str,
        file: Option<&Path>,
        options: &ReadOptions,
    ) -> Result<Table, MotionError> {
        match self {
            Format::Storage => read_storage_with(text, file, options),
            Format::Trc => read_trc(text, file),
            Format::Csv => read_csv_with(text, file, options),
        }
    }

    /// Writes `table` in this format.
    ///
    /// # Errors
    /// Those of [`write_storage`], [`write_trc`] or [`write_csv`].
    pub fn write(self, table: &Table) -> Result<String, MotionError> {
        match self {
            Format::Storage => write_storage(table),
            Format::Trc => write_trc(table),
            Format::Csv => write_csv(table),
        }
    }
}

/// Reads the file at `path`, choosing the format by its extension
/// ([`Format::from_path`]), with the default [`ReadOptions`].
///
/// # Errors
/// See [`read_file_with`].
pub fn read_file(path: impl AsRef<Path>) -> Result<Table, MotionError> {
    read_file_with(path, &ReadOptions::default())
}

/// Reads the file at `path`, choosing the format by its extension
/// ([`Format::from_path`]); every error found in the file names `path`.
///
/// # Errors
/// [`MotionError::UnknownFormat`] for another extension,
/// [`MotionError::Io`] if the file cannot be read (or is not UTF-8), and
/// the errors of the format's reader.
pub fn read_file_with(path: impl AsRef<Path>, options: &ReadOptions) -> Result<Table, MotionError> {
    let path = path.as_ref();
    let format = Format::from_path(path).ok_or_else(|| MotionError::UnknownFormat {
        path: path.to_path_buf(),
    })?;
    let text = std::fs::read_to_string(path).map_err(|e| MotionError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    format.read(&text, Some(path), options)
}
