//! Plain CSV tables: one line of labels (units in the labels), then rows of
//! comma-separated numbers.

use crate::ReadOptions;
use crate::error::{Location, MotionError};
use crate::storage::number;
use crate::table::{Metadata, Table, check_label};
use crate::text::{
    Header, Num, check_controls, check_header_meta, check_time, check_width, line_span, lines,
    parse_num, push_header, push_num, split_csv,
};
use std::path::Path;

/// The unit suffixes a CSV label may end in after an underscore
/// (`mcp2_flex_deg`), matched ignoring ASCII case, longest first: the
/// model file's convention (`_m`, `_deg`, `_m_s2`, ...).
pub const UNIT_SUFFIXES: [&str; 16] = [
    "deg_s2", "rad_s2", "deg_s", "rad_s", "mm_s", "m_s2", "m_s", "deg", "rad", "mm", "cm", "nm",
    "kg", "m", "s", "n",
];

/// Splits a CSV label into the column label and its unit, as written:
///
/// * `name [unit]`: a bracketed unit at the end (`mcp2_flex [deg]`,
///   `force [N]`); empty brackets (`wrist_dev_m []`) mean "no unit" and
///   keep a name that would otherwise read as suffixed;
/// * `name_<suffix>` for a suffix of [`UNIT_SUFFIXES`] (`mcp2_flex_deg`,
///   `time_s`, `tip_speed_m_s`);
/// * otherwise the label has no unit.
///
/// The name must stay non-empty (`[deg]` and `_deg` are names).
///
/// ```
/// use digitus_motion::split_unit;
/// assert_eq!(split_unit("mcp2_flex [deg]"), ("mcp2_flex".to_string(), Some("deg".to_string())));
/// assert_eq!(split_unit("mcp2_flex_deg"), ("mcp2_flex".to_string(), Some("deg".to_string())));
/// assert_eq!(split_unit("time_s"), ("time".to_string(), Some("s".to_string())));
/// assert_eq!(split_unit("wrist_dev"), ("wrist_dev".to_string(), None));
/// assert_eq!(split_unit("x_m []"), ("x_m".to_string(), None));
/// ```
pub fn split_unit(label: &str) -> (String, Option<String>) {
    let label = label.trim();
    if let Some(inner) = label.strip_suffix(']') {
        if let Some(open) = inner.rfind('[') {
            let name = inner[..open].trim();
            let unit = inner[open + 1..].trim();
            if !name.is_empty() {
                return (
                    name.to_string(),
                    (!unit.is_empty()).then(|| unit.to_string()),
                );
            }
        }
    }
    for suffix in UNIT_SUFFIXES {
        let Some(cut) = label.len().checked_sub(suffix.len() + 1) else {
            continue;
        };
        if cut == 0 || !label.is_char_boundary(cut) {
            continue;
        }
        let (name, tail) = label.split_at(cut);
        if tail
            .strip_prefix('_')
            .is_some_and(|u| u.eq_ignore_ascii_case(suffix))
        {
            return (name.to_string(), Some(tail[1..].to_string()));
        }
    }
    (label.to_string(), None)
}

/// Reads a CSV table from `text` with the default [`ReadOptions`] (a
/// missing value is an error). `file` only goes into error messages.
///
/// # Errors
/// See [`read_csv_with`].
pub fn read_csv(text: &str, file: Option<&Path>) -> Result<Table, MotionError> {
    read_csv_with(text, file, &ReadOptions::default())
}

/// Reads a CSV table from `text`.
///
/// ```text
/// # Pinch trial 3              <- optional `#` lines before the labels: the
/// # inDegrees=yes                 Storage header vocabulary (name, inDegrees,
/// # subject=S07                   units, key=value, comments)
/// time_s,mcp2_flex_deg,pip2_flex [deg],fdp2_force [N],note_free
/// 0.00,10.0,5.0,1.5,0
/// 0.01,11.0,5.5,1.6,0
/// ```
///
/// The first line that is neither blank nor starts with `#` holds the
/// labels, comma-separated (double quotes allowed, RFC 4180). Each label is
/// split into name and unit by [`split_unit`]; the units go to
/// [`Table::units`]. A column named `time` (any case) with unit `s` or
/// none (`time`, `time_s`, `time [s]`), anywhere, is the time column [s];
/// without one the table has no time. Blank lines and `#` lines after the
/// labels are skipped. A missing value (an empty field or a NaN literal)
/// is NaN if `options.allow_nan`, else an error.
///
/// # Errors
/// All with the line (1-based) and, for one bad field, its column:
/// * [`MotionError::Format`]: no label line, an unterminated quote, an
///   empty, repeated or reserved label, two time columns, a time column
///   not in seconds, a malformed `#` header entry, `columnUnits` (units
///   belong in the labels);
/// * [`MotionError::Count`]: `# nRows=` or `# nColumns=` contradicting the
///   data;
/// * [`MotionError::Ragged`], [`MotionError::Number`],
///   [`MotionError::NotANumber`], [`MotionError::Time`] as for
///   [`read_storage_with`](crate::read_storage_with).
pub fn read_csv_with(
    text: &str,
    file: Option<&Path>,
    options: &ReadOptions,
) -> Result<Table, MotionError> {
    let mut lines = lines(text);
    let mut header = Header::default();
    let mut last = 0;
    let mut label_line = None;
    for (no, raw) in lines.by_ref() {
        last = no;
        let body = raw.trim_start();
        if body.is_empty() {
            continue;
        }
        if body.starts_with('#') {
            header.line(file, no, raw, raw.len() - body.len() + 1)?;
            continue;
        }
        label_line = Some((no, raw));
        break;
    }
    if let Some((_, line)) = &header.column_units {
        return Err(MotionError::format(
            file,
            *line,
            None,
            "columnUnits is not read from CSV files: write units in the labels \
             ('mcp2_flex_deg' or 'mcp2_flex [deg]')",
        ));
    }
    let Some((label_no, raw)) = label_line else {
        return Err(MotionError::format(
            file,
            last + 1,
            None,
            "expected a line of comma-separated column labels, found the end of the file",
        ));
    };
    check_controls(file, label_no, raw)?;
    let fields = split_csv(raw)
        .map_err(|(column, message)| MotionError::format(file, label_no, Some(column), message))?;
    let mut time_index = None;
    let mut labels: Vec<String> = Vec::with_capacity(fields.len());
    let mut units = Vec::with_capacity(fields.len());
    let mut names: Vec<String> = Vec::with_capacity(fields.len());
    for (j, f) in fields.iter().enumerate() {
        let at = |message: String| MotionError::format(file, label_no, Some(f.column), message);
        let (name, unit) = split_unit(&f.text);
        if name.eq_ignore_ascii_case("time") {
            if let Some(k) = time_index {
                return Err(at(format!(
                    "a second time column (the first is field {})",
                    k + 1
                )));
            }
            if unit
                .as_deref()
                .is_some_and(|u| !u.eq_ignore_ascii_case("s"))
            {
                return Err(at(format!(
                    "expected the time column in seconds ('time', 'time_s' or 'time [s]'), found \
                     '{}'",
                    f.text
                )));
            }
            time_index = Some(j);
            names.push("time".to_string());
            continue;
        }
        if f.text.is_empty() {
            return Err(at(
                "expected a column label, found an empty field".to_string()
            ));
        }
        check_label(&name).map_err(at)?;
        if let Some(u) = &unit {
            crate::text::check_unit(u).map_err(at)?;
        }
        if let Some(k) = names.iter().position(|n| *n == name) {
            return Err(at(format!("label '{name}' repeats field {}", k + 1)));
        }
        labels.push(name.clone());
        names.push(name);
        units.push(unit);
    }
    if let Some((stated, line)) = header.n_columns {
        if stated != fields.len() {
            return Err(MotionError::Count {
                location: Location::new(file, line, None),
                key: "nColumns",
                stated,
                found: fields.len(),
                what: format!("columns on the label line {label_no}"),
            });
        }
    }

    // the rows
    let expected = fields.len();
    let mut time = Vec::new();
    let mut values = Vec::new();
    let mut n_rows = 0;
    let mut previous: Option<(f64, usize)> = None;
    let mut first_row = None;
    let mut last_row = None;
    for (no, raw) in lines {
        let body = raw.trim_start();
        if body.is_empty() || body.starts_with('#') {
            continue;
        }
        let fields = split_csv(raw)
            .map_err(|(column, message)| MotionError::format(file, no, Some(column), message))?;
        check_width(
            fields.len(),
            expected,
            fields.get(expected).map(|f| f.column),
            file,
            no,
        )?;
        for (j, f) in fields.iter().enumerate() {
            let label = || names[j].clone();
            let is_time = time_index == Some(j);
            let parsed = if f.text.is_empty() {
                Num::NaN
            } else {
                parse_num(&f.text)
            };
            let v = match parsed {
                Num::Value(v) => v,
                Num::NaN if is_time => {
                    return Err(number(
                        file,
                        no,
                        f.column,
                        j,
                        label(),
                        &f.text,
                        "a time [s]",
                    ));
                }
                Num::NaN if options.allow_nan => f64::NAN,
                Num::NaN => {
                    return Err(MotionError::NotANumber {
                        location: Location::new(file, no, Some(f.column)),
                        field: j + 1,
                        label: label(),
                        text: f.text.clone(),
                    });
                }
                Num::Bad(expected) => {
                    return Err(number(file, no, f.column, j, label(), &f.text, expected));
                }
            };
            if is_time {
                check_time(file, previous, v, no, f.column)?;
                previous = Some((v, no));
                time.push(v);
            } else {
                values.push(v);
            }
        }
        n_rows += 1;
        first_row.get_or_insert(no);
        last_row = Some(no);
    }
    if let Some((stated, line)) = header.n_rows {
        if stated != n_rows {
            return Err(MotionError::Count {
                location: Location::new(file, line, None),
                key: "nRows",
                stated,
                found: n_rows,
                what: format!("data rows ({})", line_span(first_row, last_row)),
            });
        }
    }
    let time = time_index.map(|_| time);
    let table = Table::from_parts(labels, units, time, n_rows, values)
        .map_err(|e| MotionError::format(file, label_no, None, e.to_string()))?;
    Ok(table.with_meta(header.meta))
}

/// The label field for column `label` of unit `unit`, such that
/// [`split_unit`] gives them back: `label_<unit>` when the unit is one of
/// [`UNIT_SUFFIXES`], else `label [unit]`; `label []` when a label without
/// unit would read as having one. Quoted when it holds `,` or `"` or starts
/// with `#`.
fn label_field(label: &str, unit: Option<&str>) -> String {
    let text = match unit {
        Some(u) => {
            let suffixed = format!("{label}_{u}");
            if split_unit(&suffixed) == (label.to_string(), Some(u.to_string())) {
                suffixed
            } else {
                format!("{label} [{u}]")
            }
        }
        None if split_unit(label) == (label.to_string(), None) => label.to_string(),
        None => format!("{label} []"),
    };
    if text.contains([',', '"']) || text.starts_with('#') {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text
    }
}

/// Writes `table` as CSV: the time column first (`time_s`) if the table has
/// one, labels with their units as [`split_unit`] reads them
/// (`mcp2_flex_deg`, `force [N]`), numbers in the shortest form that reads
/// back to the same bits, `NaN` for a missing value, `\n` line ends.
///
/// Metadata, when there is any, goes on `#` lines before the labels: the
/// name, `nRows`, `nColumns`, `inDegrees`, `units`, the other header entries
/// and the comments, as in an OpenSim Storage header. A table without
/// metadata is plain CSV.
///
/// [`read_csv`] of the result gives `table` back exactly (`==`, bit for
/// bit; [`read_csv_with`] and `allow_nan` if it holds NaN).
///
/// # Errors
/// [`MotionError::Invalid`] for metadata that would not read back the
/// same (see [`write_storage`](crate::write_storage)).
pub fn write_csv(table: &Table) -> Result<String, MotionError> {
    check_header_meta(&table.meta)?;
    let time = table.time();
    if time.is_none() && table.n_columns() == 0 {
        return Err(MotionError::Invalid(
            "cannot write a CSV file of no columns".to_string(),
        ));
    }
    let mut out = String::with_capacity(64 + 24 * (table.values().len() + table.n_rows()));
    if table.meta != Metadata::default() {
        let columns = table.n_columns() + usize::from(time.is_some());
        push_header(
            &mut out,
            "# ",
            &table.meta,
            &[
                ("nRows", table.n_rows().to_string()),
                ("nColumns", columns.to_string()),
            ],
            &[],
        );
    }
    let mut fields: Vec<String> = Vec::with_capacity(table.n_columns() + 1);
    if time.is_some() {
        fields.push("time_s".to_string());
    }
    for (l, u) in table.labels().iter().zip(table.units()) {
        fields.push(label_field(l, u.as_deref()));
    }
    out.push_str(&fields.join(","));
    out.push('\n');
    for (i, row) in table.rows().enumerate() {
        let mut first = true;
        if let Some(t) = time.and_then(|t| t.get(i)) {
            push_num(&mut out, *t, "NaN");
            first = false;
        }
        for v in row {
            if !first {
                out.push(',');
            }
            first = false;
            push_num(&mut out, *v, "NaN");
        }
        out.push('\n');
    }
    Ok(out)
}
