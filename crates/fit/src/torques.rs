//! Passive joint-torque measurements: a CSV with one row per measurement.
//!
//! ```text
//! joint,torque_Nm,mcp2_flex_deg,wrist_flex_deg
//! mcp2_flex,-0.052,-45,-60
//! mcp2_flex,-0.047,-44,-60
//! ```
//! * `joint`: the coordinate the torque is about;
//! * `torque_Nm`: the measured passive torque [N·m], positive in the
//!   coordinate's positive direction (flexion);
//! * every other column names a coordinate, with its unit as a suffix or in
//!   brackets: `_deg` / `[deg]` for angles, `_rad`, `_m`, `_mm`; coordinates
//!   not listed stay at the model's defaults.
//!
//! Blank lines and lines starting with `#` are skipped. Errors name the file,
//! line and column.

use digitus_math::Real;
use std::path::Path;

/// One measurement.
#[derive(Clone, Debug, PartialEq)]
pub struct TorqueMeasurement {
    /// 1-based line in the file (0 when built in code).
    pub line: usize,
    /// The coordinate the torque is about.
    pub joint: String,
    /// Passive torque [N·m] (or force [N] about a translational coordinate).
    pub torque: Real,
    /// The posture: coordinate name and value [rad or m].
    pub posture: Vec<(String, Real)>,
}

/// A malformed torque file.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{file}line {line}: {message}")]
pub struct TorqueFileError {
    /// "path: " or empty.
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// What is wrong and what was expected.
    pub message: String,
}

/// A posture column's unit: the factor to SI.
fn unit_factor(unit: &str) -> Option<Real> {
    match unit.to_ascii_lowercase().as_str() {
        "deg" => Some(Real::to_radians(1.0)),
        "rad" | "m" => Some(1.0),
        "mm" => Some(1e-3),
        _ => None,
    }
}

/// Split `name_deg` or `name [deg]` into name and unit.
fn split(label: &str) -> (String, Option<String>) {
    let label = label.trim();
    if let Some(inner) = label.strip_suffix(']') {
        if let Some(open) = inner.rfind('[') {
            return (
                inner[..open].trim().to_string(),
                Some(inner[open + 1..].trim().to_string()),
            );
        }
    }
    for unit in ["deg", "rad", "mm", "m"] {
        if let Some(name) = label.strip_suffix(&format!("_{unit}")) {
            if !name.is_empty() {
                return (name.to_string(), Some(unit.to_string()));
            }
        }
    }
    (label.to_string(), None)
}

/// Parse the CSV text; `file` names the source in errors.
pub fn parse(text: &str, file: Option<&Path>) -> Result<Vec<TorqueMeasurement>, TorqueFileError> {
    let prefix = file
        .map(|p| format!("{}: ", p.display()))
        .unwrap_or_default();
    let fail = |line: usize, message: String| TorqueFileError {
        file: prefix.clone(),
        line,
        message,
    };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let (hline, header) = lines.next().ok_or_else(|| {
        fail(
            1,
            "empty file: expected a header 'joint,torque_Nm,<coordinate>_deg,...'".into(),
        )
    })?;
    let labels: Vec<&str> = header.split(',').map(str::trim).collect();
    if labels.len() < 2
        || labels[0] != "joint"
        || !matches!(labels[1], "torque_Nm" | "torque [N m]" | "torque [Nm]")
    {
        return Err(fail(
            hline,
            format!("header must start with 'joint,torque_Nm', got '{header}'"),
        ));
    }
    let mut columns = Vec::new();
    for (c, l) in labels.iter().enumerate().skip(2) {
        let (name, unit) = split(l);
        let factor = match unit.as_deref() {
            Some(u) => unit_factor(u).ok_or_else(|| {
                fail(
                    hline,
                    format!("column {}: unknown unit '{u}' (deg, rad, m or mm)", c + 1),
                )
            })?,
            None => {
                return Err(fail(
                    hline,
                    format!(
                        "column {} '{name}': give its unit, e.g. '{name}_deg'",
                        c + 1
                    ),
                ));
            }
        };
        if columns.iter().any(|(n, _): &(String, Real)| *n == name) {
            return Err(fail(hline, format!("column '{name}' appears twice")));
        }
        columns.push((name, factor));
    }
    let mut out = Vec::new();
    for (line, l) in lines {
        let cells: Vec<&str> = l.split(',').map(str::trim).collect();
        if cells.len() != labels.len() {
            return Err(fail(
                line,
                format!(
                    "{} values, the header has {} columns",
                    cells.len(),
                    labels.len()
                ),
            ));
        }
        let number = |c: usize| -> Result<Real, TorqueFileError> {
            cells[c]
                .parse::<Real>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    fail(
                        line,
                        format!(
                            "column {} ('{}'): '{}' is not a finite number",
                            c + 1,
                            labels[c],
                            cells[c]
                        ),
                    )
                })
        };
        if cells[0].is_empty() {
            return Err(fail(
                line,
                "column 1 ('joint'): a coordinate name is needed".into(),
            ));
        }
        let torque = number(1)?;
        let mut posture = Vec::with_capacity(columns.len());
        for (k, (name, factor)) in columns.iter().enumerate() {
            posture.push((name.clone(), number(k + 2)? * factor));
        }
        out.push(TorqueMeasurement {
            line,
            joint: cells[0].to_string(),
            torque,
            posture,
        });
    }
    if out.is_empty() {
        return Err(fail(hline, "no measurements after the header".into()));
    }
    Ok(out)
}

/// Read a torque file.
pub fn read(path: &Path) -> Result<Vec<TorqueMeasurement>, TorqueFileError> {
    let text = std::fs::read_to_string(path).map_err(|e| TorqueFileError {
        file: format!("{}: ", path.display()),
        line: 0,
        message: e.to_string(),
    })?;
    parse(&text, Some(path))
}

/// The CSV text of measurements (angles of the columns written in degrees
/// when `degrees` names them).
pub fn to_csv(data: &[TorqueMeasurement], degrees: &[&str]) -> String {
    let mut out = String::from("joint,torque_Nm");
    let Some(first) = data.first() else {
        return out + "\n";
    };
    for (name, _) in &first.posture {
        let unit = if degrees.contains(&name.as_str()) {
            "deg"
        } else {
            "rad"
        };
        out.push_str(&format!(",{name}_{unit}"));
    }
    out.push('\n');
    for d in data {
        out.push_str(&format!("{},{:?}", d.joint, d.torque));
        for (name, v) in &d.posture {
            let v = if degrees.contains(&name.as_str()) {
                v.to_degrees()
            } else {
                *v
            };
            out.push_str(&format!(",{v:?}"));
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_units_and_reports_lines() {
        let text = "# Knutson-style grid\njoint,torque_Nm,mcp2_flex_deg,wrist_flex [rad]\nmcp2_flex,-0.05,30,0.5\n\nmcp2_flex,0.02,-45,-1\n";
        let d = parse(text, None).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(d.len(), 2);
        assert_eq!(d[1].line, 5);
        assert_eq!(d[0].posture[0], ("mcp2_flex".into(), 30f64.to_radians()));
        assert_eq!(d[0].posture[1], ("wrist_flex".into(), 0.5));
        let e = parse(
            "joint,torque_Nm,mcp2_flex_deg\nmcp2_flex,x,3\n",
            Some(Path::new("t.csv")),
        )
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
        assert!(e.starts_with("t.csv: line 2: column 2"), "{e}");
        let e = parse("joint,torque_Nm,mcp2_flex\n", None)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("give its unit"), "{e}");
        // writing and reading back is exact
        let back = parse(&to_csv(&d, &["mcp2_flex"]), None).unwrap_or_else(|e| panic!("{e}"));
        for (a, b) in d.iter().zip(&back) {
            assert_eq!(a.torque, b.torque);
            assert!((a.posture[0].1 - b.posture[0].1).abs() < 1e-15);
            assert_eq!(a.posture[1], b.posture[1]);
        }
    }
}
