//! Marker trajectories in `.trc` files (Motion Analysis "track row
//! column", as OpenSim reads them): five header lines, then one row per
//! frame of frame number, time and X Y Z per marker.

use crate::error::{Location, MotionError};
use crate::storage::number;
use crate::table::{Metadata, Table};
use crate::text::{
    Field, Num, check_controls, check_text, check_time, check_width, line_span, lines, parse_num,
    push_num, split_blanks, split_labels, split_tabs,
};
use std::path::Path;

/// The suffixes of the three columns of a marker in a [`Table`] read from
/// a `.trc` file: marker `RMC2` gives columns `RMC2_x`, `RMC2_y`, `RMC2_z`.
pub const MARKER_AXES: [&str; 3] = ["_x", "_y", "_z"];

/// The header keys of line 2, in the order [`write_trc`] writes them.
const KEYS: [&str; 8] = [
    "DataRate",
    "CameraRate",
    "NumFrames",
    "NumMarkers",
    "Units",
    "OrigDataRate",
    "OrigDataStartFrame",
    "OrigNumFrames",
];

/// The length units a `.trc` file may state, with the divisor to metres.
fn divisor(units: &str) -> Option<f64> {
    match units.to_ascii_lowercase().as_str() {
        "mm" => Some(1000.0),
        "cm" => Some(100.0),
        "m" => Some(1.0),
        _ => None,
    }
}

/// Reads a `.trc` marker file from `text` into a [`Table`] in metres.
/// `file` only goes into error messages.
///
/// ```text
/// PathFileType  4  (X/Y/Z)  pinch.trc
/// DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
/// 100       100         2          2           mm     100           1                   2
/// Frame#  Time   RMC2            RFT2
///                X1   Y1   Z1    X2   Y2   Z2
///
/// 1       0.00   1.0  2.0  3.0   4.0  5.0  6.0
/// 2       0.01   1.5  2.5  3.5             <- marker 2 missing: empty fields
/// ```
///
/// Fields are tab-separated (a line without a tab is split at blanks).
/// Every marker gives three columns labelled with [`MARKER_AXES`]
/// (`RMC2_x`, `RMC2_y`, `RMC2_z`) of unit `m`: positions stated in `mm`,
/// `cm` or `m` (`Units`) are divided by 1000, 100 or 1, and the unit the
/// file stated is kept in [`Metadata::units`]. A missing value (an empty
/// field, or a NaN literal) is NaN; trailing empty fields beyond the last
/// marker are ignored. The file name on line 1 goes to
/// [`Metadata::name`], the other header entries (DataRate, CameraRate,
/// OrigDataRate, OrigDataStartFrame, OrigNumFrames and any others) to
/// [`Metadata::header`] as written; `NumFrames` and `NumMarkers` are checked
/// against the data. Frame numbers must be numbers and are not kept.
///
/// # Errors
/// All with the line (1-based) and, for one bad field, its column:
/// * [`MotionError::Format`]: a header line missing or malformed
///   (`PathFileType` other than 4, a format other than `(X/Y/Z)`, keys and
///   values not matching, `NumFrames`, `NumMarkers` or `Units` missing, a
///   unit other than mm, cm or m, labels other than `Frame#` `Time`, the
///   coordinate line not `X1 Y1 Z1 X2 ...`, repeated marker names);
/// * [`MotionError::Count`]: `NumMarkers` or `NumFrames` contradicting the
///   marker names or the data (at line 3);
/// * [`MotionError::Ragged`], [`MotionError::Number`], [`MotionError::Time`]
///   as for [`read_storage`](crate::read_storage).
pub fn read_trc(text: &str, file: Option<&Path>) -> Result<Table, MotionError> {
    let all: Vec<(usize, &str)> = lines(text).collect();
    let err = |line, column, message: String| MotionError::format(file, line, column, message);
    let line = |k: usize, expected: &str| {
        let l = all.get(k - 1).map(|&(_, l)| l).ok_or_else(|| {
            err(
                k,
                None,
                format!(
                    "expected {expected} on line {k} of a .trc file, found the end of the file"
                ),
            )
        })?;
        check_controls(file, k, l)?;
        Ok::<_, MotionError>(l)
    };

    // line 1: PathFileType 4 (X/Y/Z) <file name>
    let l1 = line(1, "'PathFileType<tab>4<tab>(X/Y/Z)<tab><file name>'")?;
    let f1 = split_labels(l1);
    let word = |k: usize| f1.get(k).map_or("", |f| f.text);
    if !word(0).eq_ignore_ascii_case("PathFileType") {
        return Err(err(
            1,
            Some(1),
            format!(
                "expected 'PathFileType' (a .trc marker file), found '{}'",
                word(0)
            ),
        ));
    }
    if word(1) != "4" {
        return Err(err(
            1,
            f1.get(1).map(|f| f.column),
            format!("expected PathFileType 4, found '{}'", word(1)),
        ));
    }
    if f1.len() > 2 && !word(2).eq_ignore_ascii_case("(X/Y/Z)") {
        return Err(err(
            1,
            f1.get(2).map(|f| f.column),
            format!("expected the data format '(X/Y/Z)', found '{}'", word(2)),
        ));
    }
    let mut meta = Metadata {
        name: f1
            .get(3)
            .map(|f| l1.get(f.start..).unwrap_or("").trim().to_string())
            .filter(|n| !n.is_empty()),
        ..Metadata::default()
    };

    // lines 2 and 3: keys and values
    let l2 = line(
        2,
        "the header keys (DataRate CameraRate NumFrames NumMarkers Units ...)",
    )?;
    let l3 = line(3, "the header values")?;
    let keys = split_labels(l2);
    let vals = split_labels(l3);
    if keys.len() != vals.len() {
        return Err(err(
            3,
            vals.get(keys.len()).map(|f| f.column),
            format!(
                "expected {} header values, one per key on line 2, found {}",
                keys.len(),
                vals.len()
            ),
        ));
    }
    let mut num_frames = None;
    let mut num_markers = None;
    let mut factor = None;
    for (k, v) in keys.iter().zip(&vals) {
        let count = || {
            v.text.parse::<usize>().map_err(|_| {
                err(
                    3,
                    Some(v.column),
                    format!("expected {} to be a count, found '{}'", k.text, v.text),
                )
            })
        };
        if k.text.eq_ignore_ascii_case("NumFrames") {
            num_frames = Some(count()?);
        } else if k.text.eq_ignore_ascii_case("NumMarkers") {
            num_markers = Some(count()?);
        } else if k.text.eq_ignore_ascii_case("Units") {
            factor = Some(divisor(v.text).ok_or_else(|| {
                err(
                    3,
                    Some(v.column),
                    format!("expected Units mm, cm or m, found '{}'", v.text),
                )
            })?);
            meta.units = Some(v.text.to_string());
        } else {
            meta.header.push((k.text.to_string(), v.text.to_string()));
        }
    }
    let missing = |what: &str| err(2, None, format!("expected a header key {what} on line 2"));
    let num_frames = num_frames.ok_or_else(|| missing("NumFrames"))?;
    let num_markers = num_markers.ok_or_else(|| missing("NumMarkers"))?;
    let factor = factor.ok_or_else(|| missing("Units"))?;

    // line 4: Frame# Time <marker names>
    let l4 = line(4, "'Frame#<tab>Time' and the marker names")?;
    let f4 = split_labels(l4);
    for (k, want) in ["Frame#", "Time"].iter().enumerate() {
        let found = f4.get(k).map_or("", |f| f.text);
        if !found.eq_ignore_ascii_case(want) {
            return Err(err(
                4,
                Some(f4.get(k).map_or(1, |f| f.column)),
                format!("expected the column label '{want}', found '{found}'"),
            ));
        }
    }
    let markers: &[Field<'_>] = f4.get(2..).unwrap_or(&[]);
    for (j, m) in markers.iter().enumerate() {
        let bad = check_text("marker name", m.text).err().or_else(|| {
            markers[..j]
                .iter()
                .position(|n| n.text == m.text)
                .map(|k| format!("marker '{}' repeats marker {}", m.text, k + 1))
        });
        if let Some(message) = bad {
            return Err(err(4, Some(m.column), message));
        }
    }
    if markers.len() != num_markers {
        return Err(MotionError::Count {
            location: Location::new(file, 3, None),
            key: "NumMarkers",
            stated: num_markers,
            found: markers.len(),
            what: "marker names on line 4".to_string(),
        });
    }

    // line 5: X1 Y1 Z1 X2 Y2 Z2 ...
    let l5 = line(5, "the coordinate labels X1 Y1 Z1 X2 ...")?;
    let f5 = split_labels(l5);
    if f5.len() != 3 * markers.len() {
        return Err(err(
            5,
            f5.get(3 * markers.len()).map(|f| f.column),
            format!(
                "expected {} coordinate labels (X1 Y1 Z1 X2 ..., three per marker), found {}",
                3 * markers.len(),
                f5.len()
            ),
        ));
    }
    for (k, f) in f5.iter().enumerate() {
        let axis = ["X", "Y", "Z"][k % 3];
        if !f
            .text
            .get(..1)
            .is_some_and(|a| a.eq_ignore_ascii_case(axis))
        {
            return Err(err(
                5,
                Some(f.column),
                format!(
                    "expected the coordinate label {axis}{} (X, Y, Z of each marker), found '{}'",
                    k / 3 + 1,
                    f.text
                ),
            ));
        }
    }

    // the frames
    let expected = 2 + 3 * markers.len();
    let mut labels = Vec::with_capacity(3 * markers.len());
    for m in markers {
        for axis in MARKER_AXES {
            labels.push(format!("{}{axis}", m.text));
        }
    }
    let mut time = Vec::new();
    let mut values = Vec::new();
    let mut previous: Option<(f64, usize)> = None;
    let mut first_row = None;
    for &(no, raw) in all.get(5..).unwrap_or(&[]) {
        if raw.trim().is_empty() {
            continue;
        }
        let mut fields = if raw.contains('\t') {
            split_tabs(raw)
        } else {
            split_blanks(raw)
        };
        while fields.len() > expected && fields.last().is_some_and(|f| f.text.is_empty()) {
            fields.pop();
        }
        check_width(
            fields.len(),
            expected,
            fields.get(expected).map(|f| f.column),
            file,
            no,
        )?;
        for (j, f) in fields.iter().enumerate() {
            let label = || match j {
                0 => "Frame#".to_string(),
                1 => "Time".to_string(),
                _ => labels[j - 2].clone(),
            };
            let parsed = parse_num(f.text);
            match (j, parsed) {
                (0, Num::Value(_)) => {}
                (0, _) => {
                    return Err(number(
                        file,
                        no,
                        f.column,
                        j,
                        label(),
                        f.text,
                        "a frame number",
                    ));
                }
                (1, Num::Value(t)) => {
                    check_time(file, previous, t, no, f.column)?;
                    previous = Some((t, no));
                    time.push(t);
                }
                (1, _) => {
                    return Err(number(file, no, f.column, j, label(), f.text, "a time [s]"));
                }
                (_, Num::Value(v)) => values.push(v / factor),
                (_, Num::NaN) => values.push(f64::NAN),
                (_, Num::Bad(_)) if f.text.is_empty() => values.push(f64::NAN),
                (_, Num::Bad(expected)) => {
                    return Err(number(file, no, f.column, j, label(), f.text, expected));
                }
            }
        }
        first_row.get_or_insert(no);
    }
    if time.len() != num_frames {
        return Err(MotionError::Count {
            location: Location::new(file, 3, None),
            key: "NumFrames",
            stated: num_frames,
            found: time.len(),
            what: format!("frames ({})", line_span(first_row, previous.map(|p| p.1))),
        });
    }
    let n_rows = time.len();
    let units = vec![Some("m".to_string()); labels.len()];
    let table = Table::from_parts(labels, units, Some(time), n_rows, values)
        .map_err(|e| err(4, None, e.to_string()))?;
    Ok(table.with_meta(meta))
}

/// Writes `table` as a `.trc` marker file in metres (`Units` `m`), tab
/// separated, numbers in the shortest form that reads back to the same
/// bits, missing values (NaN) as empty fields, frames numbered from 1.
///
/// The columns must come in marker triplets `<name>_x`, `<name>_y`,
/// `<name>_z` ([`MARKER_AXES`]) of unit `m` or none, as [`read_trc`] gives
/// them. Line 1 names [`Metadata::name`] as the file name; DataRate,
/// CameraRate, OrigDataRate, OrigDataStartFrame and OrigNumFrames come from
/// [`Metadata::header`] when there, else they are derived (rate =
/// (rows − 1) / time span [Hz], start frame 1, frame count = rows); other
/// header entries follow them on lines 2 and 3. Not written: comments,
/// `in_degrees`, [`Metadata::units`] (the values are metres).
///
/// So [`read_trc`] of the result gives `table` back exactly (`==`, bit for
/// bit) when `table` holds the five header entries (any table read from a
/// `.trc` file written in this order does) and `Metadata::units` is `m`.
///
/// # Errors
/// [`MotionError::Invalid`] for a table without a time column, columns not
/// in marker triplets, a column unit other than `m`, header keys or values
/// that are empty, hold tabs or control characters or start or end with
/// blanks, a header key
/// NumFrames, NumMarkers or Units, a name with control characters.
pub fn write_trc(table: &Table) -> Result<String, MotionError> {
    let invalid = |m: String| MotionError::Invalid(format!("cannot write a .trc file: {m}"));
    let Some(time) = table.time() else {
        return Err(invalid("the table has no time column".to_string()));
    };
    let labels = table.labels();
    if labels.len() % 3 != 0 {
        return Err(invalid(format!(
            "{} columns are not triplets <marker>_x, <marker>_y, <marker>_z",
            labels.len()
        )));
    }
    let mut markers = Vec::with_capacity(labels.len() / 3);
    for (k, triplet) in labels.chunks(3).enumerate() {
        let stem = triplet[0].strip_suffix(MARKER_AXES[0]).unwrap_or("");
        let ok = !stem.is_empty()
            && triplet
                .iter()
                .zip(MARKER_AXES)
                .all(|(l, axis)| l.strip_suffix(axis) == Some(stem));
        if !ok {
            return Err(invalid(format!(
                "columns {} to {} ('{}') are not a triplet <marker>_x, <marker>_y, <marker>_z",
                3 * k + 1,
                3 * k + 3,
                triplet.join("', '")
            )));
        }
        markers.push(stem);
    }
    if let Some((l, u)) = labels
        .iter()
        .zip(table.units())
        .find(|(_, u)| u.as_deref().is_some_and(|u| u != "m"))
    {
        return Err(invalid(format!(
            "column '{l}' is in {}; .trc files are written in metres (convert first)",
            u.as_deref().unwrap_or("")
        )));
    }
    let meta = &table.meta;
    if let Some(name) = &meta.name {
        check_text("name", name).map_err(invalid)?;
    }
    for (k, v) in &meta.header {
        let bad = |s: &str| s.is_empty() || s.trim() != s || s.chars().any(char::is_control);
        if bad(k) || bad(v) {
            return Err(invalid(format!(
                "header entry '{}'='{}' is empty, starts or ends with blanks or holds a tab",
                k.escape_debug(),
                v.escape_debug()
            )));
        }
        if ["NumFrames", "NumMarkers", "Units"]
            .iter()
            .any(|r| r.eq_ignore_ascii_case(k))
        {
            return Err(invalid(format!(
                "header key '{k}' is written from the table itself"
            )));
        }
    }

    // header values: the table's, else derived
    let n = table.n_rows();
    let rate = match (time.first(), time.last()) {
        (Some(a), Some(b)) if n > 1 && b > a => (n - 1) as f64 / (b - a),
        _ => 0.0,
    };
    let mut rate_text = String::new();
    push_num(&mut rate_text, rate, "0");
    let derived = |key: &str| -> String {
        match key {
            "NumFrames" | "OrigNumFrames" => n.to_string(),
            "NumMarkers" => markers.len().to_string(),
            "Units" => "m".to_string(),
            "OrigDataStartFrame" => "1".to_string(),
            _ => rate_text.clone(),
        }
    };
    let mut keys: Vec<String> = Vec::new();
    let mut vals: Vec<String> = Vec::new();
    for key in KEYS {
        let given = if ["NumFrames", "NumMarkers", "Units"].contains(&key) {
            None
        } else {
            meta.get(key)
        };
        keys.push(key.to_string());
        vals.push(given.map_or_else(|| derived(key), str::to_string));
    }
    for (k, v) in &meta.header {
        if !KEYS.iter().any(|key| key.eq_ignore_ascii_case(k)) {
            keys.push(k.clone());
            vals.push(v.clone());
        }
    }

    let mut out = String::with_capacity(256 + 24 * (table.values().len() + 2 * n));
    out.push_str("PathFileType\t4\t(X/Y/Z)");
    if let Some(name) = &meta.name {
        out.push('\t');
        out.push_str(name);
    }
    out.push('\n');
    out.push_str(&keys.join("\t"));
    out.push('\n');
    out.push_str(&vals.join("\t"));
    out.push_str("\nFrame#\tTime");
    for m in &markers {
        out.push('\t');
        out.push_str(m);
        out.push_str("\t\t");
    }
    out.push_str("\n\t");
    for k in 1..=markers.len() {
        out.push_str(&format!("\tX{k}\tY{k}\tZ{k}"));
    }
    out.push_str("\n\n");
    for (i, (t, row)) in time.iter().zip(table.rows()).enumerate() {
        out.push_str(&(i + 1).to_string());
        out.push('\t');
        push_num(&mut out, *t, "");
        for v in row {
            out.push('\t');
            push_num(&mut out, *v, "");
        }
        out.push('\n');
    }
    Ok(out)
}
