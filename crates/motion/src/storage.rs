//! OpenSim Storage files (`.sto`, `.mot`): a header closed by `endheader`,
//! a label line starting with `time`, rows of numbers.

use crate::ReadOptions;
use crate::error::{Location, MotionError};
use crate::table::{Table, check_label};
use crate::text::{
    Header, Num, check_controls, check_header_meta, check_time, check_width, line_span, lines,
    parse_num, push_header, push_num, split_blanks, split_labels,
};
use std::path::Path;

/// Reads an OpenSim Storage file (`.sto`, `.mot`) from `text`, with the
/// default [`ReadOptions`] (a NaN value is an error). `file` only goes
/// into error messages.
///
/// # Errors
/// See [`read_storage_with`].
pub fn read_storage(text: &str, file: Option<&Path>) -> Result<Table, MotionError> {
    read_storage_with(text, file, &ReadOptions::default())
}

/// Reads an OpenSim Storage file (`.sto`, `.mot`) from `text`.
///
/// The header runs up to a line `endheader`. Both header styles are read:
///
/// ```text
/// Coordinates            <- old style (version=1): the first line names the table
/// version=1
/// nRows=2
/// nColumns=3             <- counts the time column
/// inDegrees=yes
/// Units are S.I. units (second, meters, Newtons, ...)
/// endheader
/// time    mcp2_flex   pip2_flex
/// 0.00    10.0        5.0
/// 0.01    11.0        5.5
///
/// inDegrees=no           <- new style (OpenSim 4, version=3): no name line
/// DataType=double
/// version=3
/// OpenSimVersion=4.5
/// endheader
/// ```
///
/// Header lines: the first line, if it has no `=`, is the name
/// ([`Metadata::name`](crate::Metadata::name)); `inDegrees=yes|no` goes to
/// [`Metadata::in_degrees`](crate::Metadata::in_degrees), `units=` to
/// [`Metadata::units`](crate::Metadata::units), `columnUnits=` (tab-separated,
/// written by [`write_storage`]) to the column units; `version` is checked
/// to be an integer and dropped; `nRows` (data rows) and `nColumns` (columns
/// including time) are checked against the data; `DataType` must be
/// `double`; every other `key=value` is kept in order in
/// [`Metadata::header`](crate::Metadata::header) and every other line in
/// [`Metadata::comments`](crate::Metadata::comments). Keys are matched
/// ignoring ASCII case.
///
/// The label line is split at tabs if it has any (labels may then hold
/// spaces), else at blanks; its first label must be `time` [s]. Data rows
/// are split at runs of tabs and spaces; blank lines are skipped.
///
/// # Errors
/// All with the line (1-based) and, for one bad field, its column:
/// * [`MotionError::Format`]: no `endheader`, a malformed header entry,
///   `DataType` other than `double`, no label line, a first label other
///   than `time`, a repeated or reserved label, bad `columnUnits`;
/// * [`MotionError::Count`]: `nRows` or `nColumns` contradicting the data
///   (at the header line stating it);
/// * [`MotionError::Ragged`]: a row with too few or too many fields;
/// * [`MotionError::Number`]: a field that is not a finite number;
/// * [`MotionError::NotANumber`]: a NaN literal (`nan`, as OpenSim writes
///   it) unless `options.allow_nan` (a NaN time is always an error);
/// * [`MotionError::Time`]: a time not after the previous row's.
pub fn read_storage_with(
    text: &str,
    file: Option<&Path>,
    options: &ReadOptions,
) -> Result<Table, MotionError> {
    let mut lines = lines(text);
    let mut header = Header::default();
    let mut end = None;
    let mut last = 0;
    for (no, raw) in lines.by_ref() {
        last = no;
        if raw.trim().eq_ignore_ascii_case("endheader") {
            end = Some(no);
            break;
        }
        header.line(file, no, raw, 0)?;
    }
    let Some(end) = end else {
        return Err(MotionError::format(
            file,
            last.max(1),
            None,
            "expected a line 'endheader' closing the header of an OpenSim Storage file \
             (.sto, .mot), found the end of the file",
        ));
    };

    // the label line
    let Some((label_line, raw)) = lines.by_ref().find(|(_, l)| !l.trim().is_empty()) else {
        return Err(MotionError::format(
            file,
            end + 1,
            None,
            "expected the column labels ('time', then one label per column) after \
             'endheader', found the end of the file",
        ));
    };
    check_controls(file, label_line, raw)?;
    let fields = split_labels(raw);
    let first_ok = fields
        .first()
        .is_some_and(|f| f.text.eq_ignore_ascii_case("time"));
    if !first_ok {
        let found = fields.first().map_or("", |f| f.text);
        return Err(MotionError::format(
            file,
            label_line,
            Some(fields.first().map_or(1, |f| f.column)),
            format!("expected the first column label to be 'time', found '{found}'"),
        ));
    }
    let mut labels: Vec<String> = Vec::with_capacity(fields.len() - 1);
    for f in &fields[1..] {
        let bad = check_label(f.text).err().or_else(|| {
            labels
                .iter()
                .position(|l| l == f.text)
                .map(|k| format!("label '{}' repeats column {}", f.text, k + 2))
        });
        if let Some(message) = bad {
            return Err(MotionError::format(
                file,
                label_line,
                Some(f.column),
                message,
            ));
        }
        labels.push(f.text.to_string());
    }
    if let Some((stated, line)) = header.n_columns {
        if stated != fields.len() {
            return Err(MotionError::Count {
                location: Location::new(file, line, None),
                key: "nColumns",
                stated,
                found: fields.len(),
                what: format!("columns (time and data) on the label line {label_line}"),
            });
        }
    }
    let units = header.units(file, labels.len())?;

    // the rows
    let expected = fields.len();
    let mut time = Vec::new();
    let mut values = Vec::new();
    let mut previous: Option<(f64, usize)> = None;
    let mut first_row = None;
    for (no, raw) in lines {
        let fields = split_blanks(raw);
        if fields.is_empty() {
            continue;
        }
        check_width(
            fields.len(),
            expected,
            fields.get(expected).map(|f| f.column),
            file,
            no,
        )?;
        for (j, f) in fields.iter().enumerate() {
            let label = || {
                if j == 0 {
                    "time".to_string()
                } else {
                    labels[j - 1].clone()
                }
            };
            let v = match parse_num(f.text) {
                Num::Value(v) => v,
                Num::NaN if options.allow_nan && j > 0 => f64::NAN,
                Num::NaN if j > 0 => {
                    return Err(MotionError::NotANumber {
                        location: Location::new(file, no, Some(f.column)),
                        field: j + 1,
                        label: label(),
                        text: f.text.to_string(),
                    });
                }
                Num::NaN => {
                    return Err(number(
                        file,
                        no,
                        f.column,
                        j,
                        label(),
                        f.text,
                        "a finite time [s]",
                    ));
                }
                Num::Bad(expected) => {
                    return Err(number(file, no, f.column, j, label(), f.text, expected));
                }
            };
            if j == 0 {
                check_time(file, previous, v, no, f.column)?;
                previous = Some((v, no));
                time.push(v);
            } else {
                values.push(v);
            }
        }
        first_row.get_or_insert(no);
    }
    if let Some((stated, line)) = header.n_rows {
        if stated != time.len() {
            return Err(MotionError::Count {
                location: Location::new(file, line, None),
                key: "nRows",
                stated,
                found: time.len(),
                what: format!(
                    "data rows ({})",
                    line_span(first_row, previous.map(|p| p.1))
                ),
            });
        }
    }
    let n_rows = time.len();
    let table = Table::from_parts(labels, units, Some(time), n_rows, values)
        .map_err(|e| MotionError::format(file, label_line, None, e.to_string()))?;
    Ok(table.with_meta(header.meta))
}

/// A [`MotionError::Number`].
pub(crate) fn number(
    file: Option<&Path>,
    line: usize,
    column: usize,
    index: usize,
    label: String,
    text: &str,
    expected: &'static str,
) -> MotionError {
    MotionError::Number {
        location: Location::new(file, line, Some(column)),
        field: index + 1,
        label,
        text: text.to_string(),
        expected,
    }
}

/// Writes `table` as an OpenSim Storage file (old-style header,
/// `version=1`), tab-separated, every number in the shortest form that
/// reads back to the same bits (`nan` for a missing value, as OpenSim
/// writes it):
///
/// ```text
/// <name>                 (if Metadata::name is set)
/// version=1
/// nRows=<rows>
/// nColumns=<data columns + 1>
/// inDegrees=yes|no       (if Metadata::in_degrees is set)
/// units=<units>          (if Metadata::units is set)
/// columnUnits=<u1>\t<u2>...  (if any column has a unit; not an OpenSim key, which OpenSim ignores)
/// <key>=<value>          (Metadata::header, in order)
/// <comment>              (Metadata::comments, in order)
/// endheader
/// time\t<label1>\t<label2>...
/// <t>\t<v1>\t<v2>...
/// ```
///
/// [`read_storage`] of the result gives `table` back exactly (`==`, bit for
/// bit). Set a name for tools that expect the old style's name line (a
/// table read from a new-style file has none).
///
/// # Errors
/// [`MotionError::Invalid`] for a table without a time column, or metadata
/// that would not read back the same: a name holding `=` or line breaks,
/// header keys that are empty, hold `=` or are reserved (`version`,
/// `nRows`, `nColumns`, `inDegrees`, `units`, `columnUnits`), `DataType`
/// other than `double`, comments holding `=`, text with control
/// characters or blanks at either end.
pub fn write_storage(table: &Table) -> Result<String, MotionError> {
    let Some(time) = table.time() else {
        return Err(MotionError::Invalid(
            "cannot write an OpenSim Storage file: the table has no time column".to_string(),
        ));
    };
    check_header_meta(&table.meta)?;
    let mut out = String::with_capacity(64 + 24 * table.values().len() + 24 * time.len());
    push_header(
        &mut out,
        "",
        &table.meta,
        &[
            ("version", "1".to_string()),
            ("nRows", table.n_rows().to_string()),
            ("nColumns", (table.n_columns() + 1).to_string()),
        ],
        table.units(),
    );
    out.push_str("endheader\ntime");
    for l in table.labels() {
        out.push('\t');
        out.push_str(l);
    }
    out.push('\n');
    for (t, row) in time.iter().zip(table.rows()) {
        push_num(&mut out, *t, "nan");
        for v in row {
            out.push('\t');
            push_num(&mut out, *v, "nan");
        }
        out.push('\n');
    }
    Ok(out)
}
