//! The table every format reads into and writes from.

use crate::error::MotionError;
use crate::text::{check_text, check_unit};

/// What a file says about its table beyond labels and numbers.
///
/// Which entries each format holds is listed at the format's writer; the
/// readers fill what the file states and leave the rest empty.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Metadata {
    /// The table's name: the first header line of an OpenSim Storage file
    /// (old format, e.g. `Coordinates`), the file name on a `.trc`
    /// `PathFileType` line, the first `#` line without `=` of a CSV file.
    pub name: Option<String>,
    /// OpenSim's `inDegrees`: `Some(true)` when the file says its
    /// *rotational* coordinates (and their speeds) are in degrees,
    /// `Some(false)` radians, `None` when it does not say. It never applies
    /// to translations, which are in metres either way; see
    /// [`coordinates_si`](crate::coordinates_si).
    pub in_degrees: Option<bool>,
    /// The file-wide unit statement, as written: the `Units` of a `.trc`
    /// file (the unit the markers were in before [`read_trc`](crate::read_trc)
    /// converted them to metres), a `units=` header line.
    pub units: Option<String>,
    /// The other `key=value` header entries, in file order (e.g.
    /// `DataType=double`, `OpenSimVersion=4.5`, `DataRate=100`).
    pub header: Vec<(String, String)>,
    /// Free-text header lines, in file order (e.g. OpenSim's "Units are S.I.
    /// units (second, meters, Newtons, ...)").
    pub comments: Vec<String>,
}

impl Metadata {
    /// The value of the first header entry `key` (ASCII case ignored).
    pub fn get(&self, key: &str) -> Option<&str> {
        self.header
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(key))
            .map(|(_, v)| v.as_str())
    }
}

/// A table of numbers over time: labelled data columns, an optional time
/// column [s] and rows of `f64`, with the file's [`Metadata`].
///
/// Invariants, checked by every constructor:
/// * labels are non-empty, unique, free of control characters (tabs, line
///   breaks) and of blanks at either end, and none is `time` (any case);
/// * every row has one value per label; values are finite or NaN (a
///   missing value; every NaN is stored as the one canonical `f64::NAN`);
/// * time, when present, has one finite entry per row, strictly increasing;
/// * units are non-empty plain strings without `[` or `]`.
///
/// Values are in the unit the file states (column units, or
/// [`Metadata::in_degrees`] for rotational coordinates) except `.trc`
/// marker positions, which are read into metres;
/// [`coordinates_si`](crate::coordinates_si) converts the rest to SI.
///
/// Two tables are equal (`==`) when labels, units, metadata and every
/// number are identical bit for bit: NaN equals NaN, `0.0` differs from
/// `-0.0`.
#[derive(Clone, Debug)]
pub struct Table {
    labels: Vec<String>,
    units: Vec<Option<String>>,
    time: Option<Vec<f64>>,
    n_rows: usize,
    /// row-major, n_rows × labels.len()
    values: Vec<f64>,
    /// Name, inDegrees, units, header entries and comments of the file.
    pub meta: Metadata,
}

fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

impl PartialEq for Table {
    fn eq(&self, other: &Self) -> bool {
        self.labels == other.labels
            && self.units == other.units
            && self.n_rows == other.n_rows
            && match (&self.time, &other.time) {
                (Some(a), Some(b)) => same_bits(a, b),
                (None, None) => true,
                _ => false,
            }
            && same_bits(&self.values, &other.values)
            && self.meta == other.meta
    }
}

/// Checks a column label (see [`Table`]'s invariants).
pub(crate) fn check_label(label: &str) -> Result<(), String> {
    check_text("label", label)?;
    if label.is_empty() {
        return Err("a column label is empty".to_string());
    }
    if label.contains('\t') {
        return Err(format!("label '{}' holds a tab", label.escape_debug()));
    }
    if label.eq_ignore_ascii_case("time") {
        return Err(format!(
            "a data column is labelled '{label}'; that label is reserved for the time column"
        ));
    }
    Ok(())
}

impl Table {
    /// A table of `labels`, `time` [s] (or none) and `rows`, one value per
    /// label in each, with no units and empty metadata.
    ///
    /// # Errors
    /// [`MotionError::Invalid`] when the invariants listed at [`Table`]
    /// fail.
    ///
    /// # Example
    /// ```
    /// use digitus_motion::Table;
    /// let t = Table::new(
    ///     vec!["mcp2_flex".into(), "pip2_flex".into()],
    ///     Some(vec![0.0, 0.01]),
    ///     vec![vec![0.1, 0.2], vec![0.3, 0.4]],
    /// )?;
    /// assert_eq!(t.n_rows(), 2);
    /// assert_eq!(t.column("pip2_flex"), Some(vec![0.2, 0.4]));
    /// # Ok::<(), digitus_motion::MotionError>(())
    /// ```
    pub fn new(
        labels: Vec<String>,
        time: Option<Vec<f64>>,
        rows: Vec<Vec<f64>>,
    ) -> Result<Self, MotionError> {
        let n = labels.len();
        for (i, r) in rows.iter().enumerate() {
            if r.len() != n {
                return Err(MotionError::Invalid(format!(
                    "row {} has {} values for {} labels",
                    i + 1,
                    r.len(),
                    n
                )));
            }
        }
        let n_rows = match &time {
            Some(t) => t.len(),
            None => rows.len(),
        };
        let values = rows.into_iter().flatten().collect();
        Self::from_parts(labels, vec![None; n], time, n_rows, values)
    }

    /// A table of `labels`, `time` [s] (or none) and `columns`, one per
    /// label, all of the same length.
    ///
    /// # Errors
    /// [`MotionError::Invalid`] when the invariants listed at [`Table`]
    /// fail.
    pub fn from_columns(
        labels: Vec<String>,
        time: Option<Vec<f64>>,
        columns: Vec<Vec<f64>>,
    ) -> Result<Self, MotionError> {
        if columns.len() != labels.len() {
            return Err(MotionError::Invalid(format!(
                "{} columns for {} labels",
                columns.len(),
                labels.len()
            )));
        }
        let n_rows = match (&time, columns.first()) {
            (Some(t), _) => t.len(),
            (None, Some(c)) => c.len(),
            (None, None) => 0,
        };
        if let Some((j, c)) = columns.iter().enumerate().find(|(_, c)| c.len() != n_rows) {
            return Err(MotionError::Invalid(format!(
                "column '{}' has {} values for {} rows",
                labels.get(j).map_or("", String::as_str),
                c.len(),
                n_rows
            )));
        }
        let mut values = Vec::with_capacity(n_rows * columns.len());
        for i in 0..n_rows {
            values.extend(columns.iter().map(|c| c[i]));
        }
        let n = labels.len();
        Self::from_parts(labels, vec![None; n], time, n_rows, values)
    }

    /// The checked constructor every other one ends in.
    pub(crate) fn from_parts(
        labels: Vec<String>,
        units: Vec<Option<String>>,
        time: Option<Vec<f64>>,
        n_rows: usize,
        mut values: Vec<f64>,
    ) -> Result<Self, MotionError> {
        let invalid = MotionError::Invalid;
        for (j, l) in labels.iter().enumerate() {
            check_label(l).map_err(invalid)?;
            if let Some(k) = labels[..j].iter().position(|m| m == l) {
                return Err(invalid(format!(
                    "label '{l}' names columns {} and {}",
                    k + 1,
                    j + 1
                )));
            }
        }
        if units.len() != labels.len() {
            return Err(invalid(format!(
                "{} units for {} labels",
                units.len(),
                labels.len()
            )));
        }
        for u in units.iter().flatten() {
            check_unit(u).map_err(invalid)?;
        }
        if values.len() != n_rows * labels.len() {
            return Err(invalid(format!(
                "{} values for {} rows of {} columns",
                values.len(),
                n_rows,
                labels.len()
            )));
        }
        if let Some(t) = &time {
            if t.len() != n_rows {
                return Err(invalid(format!("{} times for {} rows", t.len(), n_rows)));
            }
            if let Some((i, x)) = t.iter().enumerate().find(|(_, x)| !x.is_finite()) {
                return Err(invalid(format!("time of row {} is {x}", i + 1)));
            }
            for (i, w) in t.windows(2).enumerate() {
                if w[1] <= w[0] {
                    return Err(invalid(format!(
                        "time {} s of row {} is not after {} s of row {}; time must increase \
                         strictly",
                        w[1],
                        i + 2,
                        w[0],
                        i + 1
                    )));
                }
            }
        }
        for (k, v) in values.iter_mut().enumerate() {
            if v.is_nan() {
                *v = f64::NAN;
            } else if v.is_infinite() {
                let n = labels.len().max(1);
                return Err(invalid(format!(
                    "value {v} in row {}, column '{}' is not finite (missing values are NaN)",
                    k / n + 1,
                    labels.get(k % n).map_or("", String::as_str)
                )));
            }
        }
        Ok(Table {
            labels,
            units,
            time,
            n_rows,
            values,
            meta: Metadata::default(),
        })
    }

    /// The table with per-column `units` (one entry per label, `None` for
    /// no stated unit), e.g. `Some("deg")`, `Some("m")`.
    ///
    /// # Errors
    /// [`MotionError::Invalid`] for a wrong count or a unit that is empty or
    /// holds control characters, `[` or `]`.
    pub fn with_units(mut self, units: Vec<Option<String>>) -> Result<Self, MotionError> {
        if units.len() != self.labels.len() {
            return Err(MotionError::Invalid(format!(
                "{} units for {} labels",
                units.len(),
                self.labels.len()
            )));
        }
        for u in units.iter().flatten() {
            check_unit(u).map_err(MotionError::Invalid)?;
        }
        self.units = units;
        Ok(self)
    }

    /// The table with metadata `meta`.
    pub fn with_meta(mut self, meta: Metadata) -> Self {
        self.meta = meta;
        self
    }

    /// The data column labels, in order (the time column is not one).
    pub fn labels(&self) -> &[String] {
        &self.labels
    }

    /// The unit of each data column as the file states it (`None`: not
    /// stated), in label order.
    pub fn units(&self) -> &[Option<String>] {
        &self.units
    }

    /// The unit of column `label`, if the column exists and has one.
    pub fn unit(&self, label: &str) -> Option<&str> {
        self.column_index(label)
            .and_then(|j| self.units[j].as_deref())
    }

    /// The time column [s], strictly increasing, if the table has one.
    pub fn time(&self) -> Option<&[f64]> {
        self.time.as_deref()
    }

    /// Number of rows.
    pub fn n_rows(&self) -> usize {
        self.n_rows
    }

    /// Number of data columns (the time column not counted).
    pub fn n_columns(&self) -> usize {
        self.labels.len()
    }

    /// The index of column `label` (exact match).
    pub fn column_index(&self, label: &str) -> Option<usize> {
        self.labels.iter().position(|l| l == label)
    }

    /// The values of column `label`, one per row.
    pub fn column(&self, label: &str) -> Option<Vec<f64>> {
        self.column_index(label).and_then(|j| self.column_at(j))
    }

    /// The values of the column at `index`, one per row.
    pub fn column_at(&self, index: usize) -> Option<Vec<f64>> {
        (index < self.labels.len()).then(|| self.rows().map(|r| r[index]).collect())
    }

    /// Row `index`: one value per label.
    pub fn row(&self, index: usize) -> Option<&[f64]> {
        let n = self.labels.len();
        (index < self.n_rows).then(|| &self.values[index * n..(index + 1) * n])
    }

    /// The rows in order, one value per label each.
    pub fn rows(&self) -> impl Iterator<Item = &[f64]> + '_ {
        let n = self.labels.len();
        (0..self.n_rows).map(move |i| &self.values[i * n..(i + 1) * n])
    }

    /// The value in row `row` of the column at `column`.
    pub fn value(&self, row: usize, column: usize) -> Option<f64> {
        self.row(row).and_then(|r| r.get(column).copied())
    }

    /// All values, row after row (`n_rows × n_columns`).
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Replaces column `index` with `f(value)` for every row and sets its
    /// unit (crate use: unit conversion).
    pub(crate) fn map_column(
        &mut self,
        index: usize,
        unit: Option<String>,
        f: impl Fn(f64) -> f64,
    ) {
        let n = self.labels.len();
        if index >= n {
            return;
        }
        for i in 0..self.n_rows {
            let v = &mut self.values[i * n + index];
            let w = f(*v);
            *v = if w.is_nan() { f64::NAN } else { w };
        }
        self.units[index] = unit;
    }
}
