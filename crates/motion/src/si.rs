//! Conversion of a table's columns to SI units (rad, m).

use crate::error::MotionError;
use crate::table::Table;

/// The endings a rate unit may have after its base: none, per second, per
/// second squared.
const RATES: [&str; 6] = ["", "/s", "_s", "/s^2", "/s2", "_s2"];

/// `(base, rest)` when `unit` is one of `bases` followed by one of [`RATES`].
fn split_base<'a>(unit: &'a str, bases: &[&str]) -> Option<(&'a str, &'a str)> {
    bases.iter().find_map(|b| {
        let rest = unit.strip_prefix(b)?;
        RATES
            .contains(&rest)
            .then(|| (unit.get(..b.len()).unwrap_or(""), rest))
    })
}

const DEGREES: [&str; 4] = ["degrees", "degree", "deg", "°"];
const RADIANS: [&str; 3] = ["radians", "radian", "rad"];

/// What converting a column does.
enum Conversion {
    /// Degrees (or deg/s, deg/s²) to radians; the new unit.
    ToRadians(String),
    /// Divide by the factor (mm, cm to m); the new unit.
    Divide(f64, String),
    /// Nothing; the new unit.
    Keep(Option<String>),
}

/// The table with its columns in SI units: angles in radians (and angular
/// speeds in rad/s, rad/s²), lengths in metres.
///
/// `rotational` lists the labels of the *rotational* coordinates (and their
/// speeds) among the columns: OpenSim's `inDegrees=yes` says that those are
/// in degrees and nothing about the others, since translations are in
/// metres whatever `inDegrees` says (OpenSim Storage files carry no units
/// per column). The caller therefore passes which labels are rotational,
/// e.g. every coordinate of the model whose axis is a rotation; labels not
/// in the table are ignored.
///
/// Column by column, the first rule that applies:
/// 1. a column with a unit in degrees (`deg`, `degree`, `degrees`, `°`,
///    with `/s`, `_s`, `/s^2`, `/s2` or `_s2`) is multiplied by π/180 and
///    its unit becomes `rad` with the same ending;
/// 2. a rotational column with a unit other than radians is an error;
/// 3. a column in `mm` or `cm` (same endings) is divided by 1000 or 100
///    and its unit becomes `m` with the same ending;
/// 4. a rotational column without a unit is converted by rule 1 if
///    [`Metadata::in_degrees`](crate::Metadata::in_degrees) is `Some(true)`
///    and gets the unit `rad`; it is taken to be in radians (OpenSim's
///    default) and gets the unit `rad` if `Some(false)`, and is left as it
///    is (unit unknown) if `None`;
/// 5. any other column is left as it is.
///
/// The result's `in_degrees` is `Some(false)` where it was `Some(true)`.
/// Time [s] is not touched. An explicit column unit wins over `inDegrees`.
///
/// # Errors
/// [`MotionError::Invalid`] for a rotational column whose unit is not an
/// angle (e.g. `m`).
///
/// # Example
/// ```
/// use digitus_motion::{coordinates_si, read_storage};
/// let mot = "Coordinates\nversion=1\nnRows=1\nnColumns=3\ninDegrees=yes\nendheader\n\
///            time\tmcp2_flex\tradius_tx\n0\t90\t0.01\n";
/// let t = coordinates_si(&read_storage(mot, None)?, &["mcp2_flex"])?;
/// assert_eq!(t.column("mcp2_flex"), Some(vec![std::f64::consts::FRAC_PI_2]));
/// assert_eq!(t.column("radius_tx"), Some(vec![0.01])); // a translation: metres already
/// assert_eq!(t.meta.in_degrees, Some(false));
/// # Ok::<(), digitus_motion::MotionError>(())
/// ```
pub fn coordinates_si<S: AsRef<str>>(
    table: &Table,
    rotational: &[S],
) -> Result<Table, MotionError> {
    let in_degrees = table.meta.in_degrees;
    let mut plan = Vec::with_capacity(table.n_columns());
    for (label, unit) in table.labels().iter().zip(table.units()) {
        let is_rotational = rotational.iter().any(|r| r.as_ref() == label);
        let conversion = match unit.as_deref() {
            Some(u) => {
                if let Some((_, rest)) = split_base(u, &DEGREES) {
                    Conversion::ToRadians(format!("rad{rest}"))
                } else if is_rotational && split_base(u, &RADIANS).is_none() {
                    return Err(MotionError::Invalid(format!(
                        "column '{label}' is a rotational coordinate but its unit is '{u}', not \
                         an angle"
                    )));
                } else if let Some((base, rest)) = split_base(u, &["mm", "cm"]) {
                    let factor = if base == "mm" { 1000.0 } else { 100.0 };
                    Conversion::Divide(factor, format!("m{rest}"))
                } else {
                    Conversion::Keep(Some(u.to_string()))
                }
            }
            None if is_rotational => match in_degrees {
                Some(true) => Conversion::ToRadians("rad".to_string()),
                Some(false) => Conversion::Keep(Some("rad".to_string())),
                None => Conversion::Keep(None),
            },
            None => Conversion::Keep(None),
        };
        plan.push(conversion);
    }
    let mut out = table.clone();
    for (j, conversion) in plan.into_iter().enumerate() {
        match conversion {
            Conversion::ToRadians(unit) => out.map_column(j, Some(unit), f64::to_radians),
            Conversion::Divide(factor, unit) => out.map_column(j, Some(unit), |x| x / factor),
            Conversion::Keep(unit) => out.map_column(j, unit, |x| x),
        }
    }
    if in_degrees == Some(true) {
        out.meta.in_degrees = Some(false);
    }
    Ok(out)
}
