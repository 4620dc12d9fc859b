//! Lines, fields, numbers and header lines shared by the readers and
//! writers. Nothing here knows a file format.

use crate::error::{Location, MotionError};
use crate::table::Metadata;
use std::fmt::Write as _;
use std::path::Path;

/// The lines of `text` with their 1-based numbers: a leading byte-order mark
/// is dropped, `\n` and `\r\n` end lines.
pub(crate) fn lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_end_matches('\r')))
}

/// Checks that a header or label line holds no control characters but
/// tabs (a lone carriage return, a NUL): they would end up in names, keys
/// and labels.
pub(crate) fn check_controls(file: Option<&Path>, no: usize, raw: &str) -> Result<(), MotionError> {
    match raw
        .char_indices()
        .find(|(_, c)| c.is_control() && *c != '\t')
    {
        Some((i, c)) => Err(MotionError::format(
            file,
            no,
            Some(column_of(raw, i)),
            format!(
                "unexpected control character U+{:04X} in a header or label line",
                u32::from(c)
            ),
        )),
        None => Ok(()),
    }
}

/// One field of a line.
#[derive(Clone, Debug)]
pub(crate) struct Field<'a> {
    /// The text, without surrounding blanks.
    pub text: &'a str,
    /// Byte offset of the text in its line.
    pub start: usize,
    /// 1-based character column of the text in its line.
    pub column: usize,
}

/// A data row of `found` fields must have exactly `expected`: `Ragged`
/// otherwise, at `column`, the first surplus field's (or the line's end).
pub(crate) fn check_width(
    found: usize,
    expected: usize,
    column: Option<usize>,
    file: Option<&Path>,
    line: usize,
) -> Result<(), MotionError> {
    if found == expected {
        return Ok(());
    }
    Err(MotionError::Ragged {
        location: Location::new(file, line, column),
        expected,
        found,
    })
}

/// The 1-based character column of byte offset `byte` in `line`.
pub(crate) fn column_of(line: &str, byte: usize) -> usize {
    line.get(..byte).map_or(1, |s| s.chars().count() + 1)
}

fn field(line: &str, start: usize, end: usize) -> Field<'_> {
    Field {
        text: line.get(start..end).unwrap_or(""),
        start,
        column: column_of(line, start),
    }
}

/// Fields separated by runs of blanks (spaces, tabs); no empty fields.
pub(crate) fn split_blanks(line: &str) -> Vec<Field<'_>> {
    let mut out = Vec::new();
    let mut start: Option<usize> = None;
    for (i, c) in line.char_indices() {
        if c.is_whitespace() {
            if let Some(s) = start.take() {
                out.push(field(line, s, i));
            }
        } else if start.is_none() {
            start = Some(i);
        }
    }
    if let Some(s) = start {
        out.push(field(line, s, line.len()));
    }
    out
}

/// Fields separated by single tabs, each trimmed of blanks; empty fields
/// are kept (a tab-separated file marks a missing value by an empty field).
pub(crate) fn split_tabs(line: &str) -> Vec<Field<'_>> {
    let mut out = Vec::new();
    let mut start = 0;
    for piece in line.split('\t') {
        let lead = piece.len() - piece.trim_start().len();
        let text = piece.trim();
        out.push(Field {
            text,
            start: start + lead,
            column: column_of(line, start + lead),
        });
        start += piece.len() + 1;
    }
    out
}

/// Tab-separated fields if the line has a tab (labels may then hold
/// spaces), else blank-separated ones; empty fields dropped.
pub(crate) fn split_labels(line: &str) -> Vec<Field<'_>> {
    if line.contains('\t') {
        split_tabs(line)
            .into_iter()
            .filter(|f| !f.text.is_empty())
            .collect()
    } else {
        split_blanks(line)
    }
}

/// One field of a CSV line, unquoted.
#[derive(Clone, Debug)]
pub(crate) struct CsvField {
    /// The text, unquoted (`""` inside quotes read as `"`), trimmed of
    /// blanks outside quotes.
    pub text: String,
    /// 1-based character column where the field starts.
    pub column: usize,
}

fn skip_blanks(chars: &mut std::iter::Peekable<std::str::CharIndices<'_>>) {
    while chars.next_if(|&(_, c)| c == ' ' || c == '\t').is_some() {}
}

/// The comma-separated fields of `line`, with RFC 4180 double quotes.
/// `Err((column, message))` for an unterminated quote or text after a
/// closing quote.
pub(crate) fn split_csv(line: &str) -> Result<Vec<CsvField>, (usize, &'static str)> {
    let mut out = Vec::new();
    let mut chars = line.char_indices().peekable();
    loop {
        skip_blanks(&mut chars);
        let start = chars.peek().map_or(line.len(), |&(i, _)| i);
        let column = column_of(line, start);
        if chars.next_if(|&(_, c)| c == '"').is_some() {
            // quoted: up to the closing quote, "" is a quote
            let mut text = String::new();
            let mut closed = false;
            while let Some((_, c)) = chars.next() {
                if c == '"' {
                    if chars.next_if(|&(_, c)| c == '"').is_some() {
                        text.push('"');
                    } else {
                        closed = true;
                        break;
                    }
                } else {
                    text.push(c);
                }
            }
            if !closed {
                return Err((column, "expected a closing '\"' for the quote opened here"));
            }
            out.push(CsvField { text, column });
            skip_blanks(&mut chars);
            match chars.next() {
                None => return Ok(out),
                Some((_, ',')) => continue,
                Some((i, _)) => {
                    return Err((
                        column_of(line, i),
                        "expected ',' or the end of the line after a closing '\"'",
                    ));
                }
            }
        }
        // unquoted: up to the next comma
        let mut end = line.len();
        let mut comma = false;
        for (i, c) in chars.by_ref() {
            if c == ',' {
                end = i;
                comma = true;
                break;
            }
        }
        let text = line.get(start..end).unwrap_or("").trim().to_string();
        out.push(CsvField { text, column });
        if !comma {
            return Ok(out);
        }
    }
}

/// A field read as a number.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Num {
    /// A finite number.
    Value(f64),
    /// A NaN literal: `nan`, `NaN`, `-nan`, `nan(ind)`, `-1.#IND`,
    /// `1.#QNAN` (what C libraries print for NaN).
    NaN,
    /// Not a finite number; the text says what was expected.
    Bad(&'static str),
}

/// Reads one field as a number.
pub(crate) fn parse_num(s: &str) -> Num {
    let body = s.strip_prefix(['+', '-']).unwrap_or(s);
    let lower_starts = |p: &str| {
        body.get(..p.len())
            .is_some_and(|h| h.eq_ignore_ascii_case(p))
    };
    if body.eq_ignore_ascii_case("nan")
        || (lower_starts("nan(") && body.ends_with(')'))
        || lower_starts("1.#ind")
        || lower_starts("1.#qnan")
        || lower_starts("1.#snan")
    {
        return Num::NaN;
    }
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() => Num::Value(v),
        Ok(_) => Num::Bad("a finite number"),
        Err(_) => Num::Bad("a number"),
    }
}

/// Appends `x` in the shortest form that reads back to the same bits
/// (Rust's float formatting), `nan` for NaN.
pub(crate) fn push_num(out: &mut String, x: f64, nan: &str) {
    if x.is_nan() {
        out.push_str(nan);
    } else {
        // writing into a String cannot fail
        let _ = write!(out, "{x:?}");
    }
}

/// The header keys a table's metadata cannot hold as plain key=value pairs:
/// the readers take them into [`Metadata`] fields or check them.
pub(crate) const RESERVED_KEYS: [&str; 6] = [
    "version",
    "nRows",
    "nColumns",
    "inDegrees",
    "units",
    "columnUnits",
];

/// A header of key=value lines as in OpenSim Storage files (and the `#`
/// lines of CSV files): what it stated beyond the [`Metadata`].
#[derive(Debug, Default)]
pub(crate) struct Header {
    /// Name, inDegrees, units, other pairs and comment lines.
    pub meta: Metadata,
    /// `nRows` and the line stating it.
    pub n_rows: Option<(usize, usize)>,
    /// `nColumns` and the line stating it.
    pub n_columns: Option<(usize, usize)>,
    /// `columnUnits` (tab-separated, raw) and its line.
    pub column_units: Option<(String, usize)>,
    /// Lines of the keys seen, for duplicates: (lower-case key, line).
    seen: Vec<(String, usize)>,
    /// Whether a content line has been seen (the first names the table).
    started: bool,
}

impl Header {
    /// Reads one header line: `raw` is the whole line, `start` the byte
    /// offset of the header content in it (after a `#` in CSV).
    pub(crate) fn line(
        &mut self,
        file: Option<&Path>,
        no: usize,
        raw: &str,
        start: usize,
    ) -> Result<(), MotionError> {
        check_controls(file, no, raw)?;
        let content = raw.get(start..).unwrap_or("");
        let text = content.trim();
        if text.is_empty() {
            return Ok(());
        }
        let first = !self.started;
        self.started = true;
        let Some(eq) = content.find('=') else {
            if first {
                self.meta.name = Some(text.to_string());
            } else {
                self.meta.comments.push(text.to_string());
            }
            return Ok(());
        };
        let key = content.get(..eq).unwrap_or("").trim();
        let raw_value = content.get(eq + 1..).unwrap_or("");
        let value = raw_value.trim();
        let key_column = column_of(raw, start + (content.len() - content.trim_start().len()));
        let value_column = column_of(
            raw,
            start + eq + 1 + (raw_value.len() - raw_value.trim_start().len()),
        );
        let at = |column, message: String| MotionError::format(file, no, Some(column), message);
        if key.is_empty() {
            return Err(at(
                key_column,
                format!("expected key=value, found nothing before '=' in '{text}'"),
            ));
        }
        let lower = key.to_ascii_lowercase();
        if RESERVED_KEYS.iter().any(|k| k.eq_ignore_ascii_case(key)) {
            if let Some((_, line)) = self.seen.iter().find(|(k, _)| *k == lower) {
                return Err(at(
                    key_column,
                    format!("'{key}' is given twice (first on line {line})"),
                ));
            }
            self.seen.push((lower.clone(), no));
        }
        match lower.as_str() {
            "version" => {
                if value.parse::<u32>().is_err() {
                    return Err(at(
                        value_column,
                        format!("expected version=<integer>, found '{value}'"),
                    ));
                }
            }
            "nrows" | "ncolumns" => {
                let n = value.parse::<usize>().map_err(|_| {
                    at(
                        value_column,
                        format!("expected {key}=<count>, found '{value}'"),
                    )
                })?;
                if lower == "nrows" {
                    self.n_rows = Some((n, no));
                } else {
                    self.n_columns = Some((n, no));
                }
            }
            "indegrees" => {
                self.meta.in_degrees = Some(match value.to_ascii_lowercase().as_str() {
                    "yes" | "true" => true,
                    "no" | "false" => false,
                    _ => {
                        return Err(at(
                            value_column,
                            format!("expected inDegrees=yes or inDegrees=no, found '{value}'"),
                        ));
                    }
                });
            }
            "units" => self.meta.units = Some(value.to_string()),
            "columnunits" => self.column_units = Some((raw_value.to_string(), no)),
            _ => {
                if lower == "datatype" && !value.eq_ignore_ascii_case("double") {
                    return Err(at(
                        value_column,
                        format!(
                            "expected DataType=double (tables of numbers), found '{value}'; \
                             tables of vectors are not read"
                        ),
                    ));
                }
                self.meta.header.push((key.to_string(), value.to_string()));
            }
        }
        Ok(())
    }

    /// The per-column units stated by `columnUnits` (tab-separated, empty
    /// for none; missing trailing entries are none), checked against the
    /// number of data columns.
    pub(crate) fn units(
        &self,
        file: Option<&Path>,
        n_columns: usize,
    ) -> Result<Vec<Option<String>>, MotionError> {
        let mut units = vec![None; n_columns];
        let Some((raw, line)) = &self.column_units else {
            return Ok(units);
        };
        let given: Vec<&str> = raw.split('\t').map(str::trim).collect();
        let used = given
            .iter()
            .rposition(|u| !u.is_empty())
            .map_or(0, |i| i + 1);
        if used > n_columns {
            return Err(MotionError::format(
                file,
                *line,
                None,
                format!(
                    "columnUnits gives {used} units (tab-separated), but there are only \
                     {n_columns} data columns"
                ),
            ));
        }
        for (slot, u) in units.iter_mut().zip(&given) {
            if !u.is_empty() {
                if let Err(e) = check_unit(u) {
                    return Err(MotionError::format(file, *line, None, e));
                }
                *slot = Some((*u).to_string());
            }
        }
        Ok(units)
    }
}

/// Checks a free-text header string (name, key, value, comment): no line
/// breaks or other control characters except tabs, no blanks at either end.
pub(crate) fn check_text(what: &str, s: &str) -> Result<(), String> {
    if s.chars().any(|c| c.is_control() && c != '\t') {
        return Err(format!(
            "{what} '{}' holds a line break or another control character",
            s.escape_debug()
        ));
    }
    if s.trim() != s {
        return Err(format!("{what} '{s}' starts or ends with blanks"));
    }
    Ok(())
}

/// Checks a unit string: non-empty, plain text, no brackets (CSV labels
/// write units in brackets).
pub(crate) fn check_unit(u: &str) -> Result<(), String> {
    check_text("unit", u)?;
    if u.is_empty() || u.contains(['[', ']', '\t']) {
        return Err(format!(
            "unit '{}' is empty or holds '[', ']' or a tab",
            u.escape_debug()
        ));
    }
    Ok(())
}

/// Checks metadata for a key=value header (Storage, CSV `#` lines) so that
/// reading the written header gives the same metadata back.
pub(crate) fn check_header_meta(meta: &Metadata) -> Result<(), MotionError> {
    let invalid = |m: String| MotionError::Invalid(format!("cannot write the header: {m}"));
    if let Some(name) = &meta.name {
        check_text("name", name).map_err(invalid)?;
        if name.is_empty() || name.contains('=') || name.eq_ignore_ascii_case("endheader") {
            return Err(invalid(format!(
                "name '{name}' is empty, holds '=' or is 'endheader'"
            )));
        }
    }
    if let Some(u) = &meta.units {
        check_text("units", u).map_err(invalid)?;
    }
    for (k, v) in &meta.header {
        check_text("key", k).map_err(invalid)?;
        check_text("value", v).map_err(invalid)?;
        if k.is_empty() || k.contains('=') {
            return Err(invalid(format!("key '{k}' is empty or holds '='")));
        }
        if RESERVED_KEYS.iter().any(|r| r.eq_ignore_ascii_case(k)) {
            return Err(invalid(format!(
                "key '{k}' is reserved (set Metadata::in_degrees, Metadata::units or the \
                 column units instead)"
            )));
        }
        if k.eq_ignore_ascii_case("DataType") && !v.eq_ignore_ascii_case("double") {
            return Err(invalid(format!(
                "DataType={v}: only double tables are written"
            )));
        }
    }
    for c in &meta.comments {
        check_text("comment", c).map_err(invalid)?;
        if c.is_empty() || c.contains('=') || c.eq_ignore_ascii_case("endheader") {
            return Err(invalid(format!(
                "comment '{c}' is empty, holds '=' (it would read back as key=value) or is \
                 'endheader'"
            )));
        }
    }
    Ok(())
}

/// Appends the key=value header lines of `meta` after `prefix` (empty for
/// Storage, `"# "` for CSV): name, inDegrees, units, columnUnits, pairs,
/// comments. `counts` are written after the name (Storage's version, nRows,
/// nColumns).
pub(crate) fn push_header(
    out: &mut String,
    prefix: &str,
    meta: &Metadata,
    counts: &[(&str, String)],
    units: &[Option<String>],
) {
    let mut line = |s: &str| {
        out.push_str(prefix);
        out.push_str(s);
        out.push('\n');
    };
    if let Some(name) = &meta.name {
        line(name);
    }
    for (k, v) in counts {
        line(&format!("{k}={v}"));
    }
    if let Some(d) = meta.in_degrees {
        line(if d { "inDegrees=yes" } else { "inDegrees=no" });
    }
    if let Some(u) = &meta.units {
        line(&format!("units={u}"));
    }
    if units.iter().any(Option::is_some) {
        let list: Vec<&str> = units.iter().map(|u| u.as_deref().unwrap_or("")).collect();
        line(&format!("columnUnits={}", list.join("\t")));
    }
    for (k, v) in &meta.header {
        line(&format!("{k}={v}"));
    }
    for c in &meta.comments {
        line(c);
    }
}

/// The check of strictly increasing time shared by the readers.
pub(crate) fn check_time(
    file: Option<&Path>,
    previous: Option<(f64, usize)>,
    time: f64,
    line: usize,
    column: usize,
) -> Result<(), MotionError> {
    if let Some((prev, prev_line)) = previous {
        if time <= prev {
            return Err(MotionError::Time {
                location: Location::new(file, line, Some(column)),
                time,
                previous: prev,
                previous_line: prev_line,
            });
        }
    }
    Ok(())
}

/// "lines a to b" / "line a" / "no lines" for count messages.
pub(crate) fn line_span(first: Option<usize>, last: Option<usize>) -> String {
    match (first, last) {
        (Some(a), Some(b)) if a == b => format!("line {a}"),
        (Some(a), Some(b)) => format!("lines {a} to {b}"),
        _ => "none".to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_and_columns() {
        let f = split_blanks("  a\t bé  c");
        let cols: Vec<_> = f.iter().map(|f| (f.text, f.column)).collect();
        assert_eq!(cols, vec![("a", 3), ("bé", 6), ("c", 10)]);
        let t = split_tabs("a\t\t c ");
        let cols: Vec<_> = t.iter().map(|f| (f.text, f.column)).collect();
        assert_eq!(cols, vec![("a", 1), ("", 3), ("c", 5)]);
        let c = split_csv(" \"x, \"\"y\"\"\" , 2,,3").unwrap_or_default();
        let cols: Vec<_> = c.iter().map(|f| (f.text.as_str(), f.column)).collect();
        assert_eq!(cols, vec![("x, \"y\"", 2), ("2", 15), ("", 17), ("3", 18)]);
        assert_eq!(split_csv("\"open").err().map(|e| e.0), Some(1));
        assert_eq!(split_csv("\"a\" b").err().map(|e| e.0), Some(5));
    }

    #[test]
    fn numbers() {
        assert_eq!(parse_num("1.5e-3"), Num::Value(1.5e-3));
        assert_eq!(parse_num("-0"), Num::Value(-0.0));
        for nan in ["nan", "NaN", "-nan", "-nan(ind)", "-1.#IND", "1.#QNAN"] {
            assert_eq!(parse_num(nan), Num::NaN, "{nan}");
        }
        assert_eq!(parse_num("inf"), Num::Bad("a finite number"));
        assert_eq!(parse_num("1e999"), Num::Bad("a finite number"));
        assert_eq!(parse_num("1,5"), Num::Bad("a number"));
        assert_eq!(parse_num(""), Num::Bad("a number"));
        let mut s = String::new();
        for x in [0.1, -0.0, 5e-324, f64::MAX, 1.0 / 3.0, 1e16, 123.0] {
            s.clear();
            push_num(&mut s, x, "nan");
            assert_eq!(s.parse::<f64>().map(f64::to_bits), Ok(x.to_bits()), "{s}");
        }
    }
}
