//! Moment-arm validation: a model's tendon-excursion moment arms against
//! cadaver tables.
//!
//! * Index finger: An et al. 1983 (J Biomech 16:419), mean moment arms over
//!   each joint's range with their SD, as tabulated in seed 003 (Engelhardt
//!   et al. 2020) Table 3 ('Exp.' rows), with the AnyBody model's 'Model'
//!   rows beside them (`validation/an1983_index_moment_arms.csv`).
//! * Wrist: Loren et al. 1996 (J Biomech 29:331) ranges of the mean moment
//!   arms, seed 003 Table 3 (`validation/loren1996_wrist_moment_arms.csv`).
//! * Thumb: Smutz et al. 1998 (J Biomech 31:565), means with SD, seed 003
//!   Table 3 (`validation/smutz1998_thumb_moment_arms.csv`; six of its seven
//!   columns, identified in the file).
//!
//! The mean moment arm of a muscle about a coordinate is the average of
//! r(q) = −∂L/∂q over the coordinate's range with every other coordinate at
//! its default, which equals the tendon excursion over the range divided by
//! the range (An et al.'s definition); it is integrated by Simpson's rule
//! on [`SIMPSON_INTERVALS`] intervals. A muscle that originates on a tendon
//! (a lumbrical on the FDP) is scored with its origin held on the bone
//! ([`CompiledModel::muscle_geometry_origin_held`]), as the cadaver
//! experiment loads each tendon alone.
//!
//! Signs follow digitus (flexion, radial abduction of the index and radial
//! deviation positive; r > 0 when the muscle shortens as the coordinate
//! grows). An 1983's abduction row counts adduction positive (seed 003's
//! Table 3: the first dorsal interosseous, the index abductor, is
//! negative), so it is read with its sign reversed.

#![warn(missing_docs)]

use digitus_body::CoordinateIndex;
use digitus_math::Real;
use digitus_model::CompiledModel;
use serde::Serialize;

/// An et al. 1983 as transcribed from seed 003 Table 3.
pub const AN_1983: &str = include_str!("../../../validation/an1983_index_moment_arms.csv");
/// Loren et al. 1996 ranges as transcribed from seed 003 Table 3.
pub const LOREN_1996: &str = include_str!("../../../validation/loren1996_wrist_moment_arms.csv");
/// Smutz et al. 1998 as transcribed from seed 003 Table 3 (columns
/// identified in the file's header).
pub const SMUTZ_1998: &str = include_str!("../../../validation/smutz1998_thumb_moment_arms.csv");

/// Simpson intervals over a coordinate's range for the mean moment arm.
pub const SIMPSON_INTERVALS: usize = 48;

/// How the experimental spread is given.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Spread {
    /// Mean ± one standard deviation.
    Sd,
    /// A range (min-max of the means); `sd_mm` is its half width.
    Range,
}

/// One experimental cell.
#[derive(Clone, Debug, PartialEq)]
pub struct Reference {
    /// Table joint key (`mcp_flex`, `mcp_abd`, `pip_flex`, `dip_flex`,
    /// `flex`, `dev`).
    pub joint: String,
    /// Table muscle key (`FDS`, `EC`, `ECRB`, ...).
    pub muscle: String,
    /// Experimental mean (range midpoint), digitus' signs [mm].
    pub exp_mm: Real,
    /// SD, or half the range [mm].
    pub sd_mm: Real,
    /// What `sd_mm` is.
    pub spread: Spread,
    /// The AnyBody detailed hand (seed 003 'Model' rows), digitus' signs [mm].
    pub anybody_mm: Option<Real>,
}

/// A table of experimental cells.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// Group name, e.g. "index finger".
    pub name: String,
    /// The experimental source.
    pub source: String,
    /// The cells.
    pub cells: Vec<Reference>,
}

/// Parse a CSV table: `#` comments, a header, then rows; `line` numbers in
/// errors count from 1.
fn rows(text: &str, what: &str, columns: usize) -> Result<Vec<Vec<String>>, String> {
    let mut out = Vec::new();
    let mut header = true;
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        if header {
            header = false;
            continue;
        }
        let f: Vec<String> = line.split(',').map(|s| s.trim().to_string()).collect();
        if f.len() != columns {
            return Err(format!(
                "{what}, line {}: expected {columns} columns, got {}",
                i + 1,
                f.len()
            ));
        }
        out.push(f);
    }
    Ok(out)
}

fn number(s: &str, what: &str, row: usize) -> Result<Real, String> {
    s.parse::<Real>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| format!("{what}, data row {row}: '{s}' is not a number"))
}

/// The index-finger table of An et al. 1983.
pub fn an_1983() -> Result<Table, String> {
    let what = "validation/an1983_index_moment_arms.csv";
    let mut cells = Vec::new();
    for (i, f) in rows(AN_1983, what, 5)?.into_iter().enumerate() {
        // the table counts adduction positive at the MCP
        let sign = if f[0] == "mcp_abd" { -1.0 } else { 1.0 };
        cells.push(Reference {
            exp_mm: sign * number(&f[2], what, i + 1)?,
            sd_mm: number(&f[3], what, i + 1)?,
            spread: Spread::Sd,
            anybody_mm: Some(sign * number(&f[4], what, i + 1)?),
            joint: f[0].clone(),
            muscle: f[1].clone(),
        });
    }
    Ok(Table {
        name: "index finger".into(),
        source: "An et al. 1983 (seed 003 Table 3)".into(),
        cells,
    })
}

/// The thumb table of Smutz et al. 1998.
pub fn smutz_1998() -> Result<Table, String> {
    let what = "validation/smutz1998_thumb_moment_arms.csv";
    let mut cells = Vec::new();
    for (i, f) in rows(SMUTZ_1998, what, 5)?.into_iter().enumerate() {
        cells.push(Reference {
            exp_mm: number(&f[2], what, i + 1)?,
            sd_mm: number(&f[3], what, i + 1)?,
            spread: Spread::Sd,
            anybody_mm: Some(number(&f[4], what, i + 1)?),
            joint: f[0].clone(),
            muscle: f[1].clone(),
        });
    }
    Ok(Table {
        name: "thumb".into(),
        source: "Smutz et al. 1998 (seed 003 Table 3)".into(),
        cells,
    })
}

/// The wrist table of Loren et al. 1996 (ranges of magnitudes, signed by
/// the action).
pub fn loren_1996() -> Result<Table, String> {
    let what = "validation/loren1996_wrist_moment_arms.csv";
    let mut cells = Vec::new();
    for (i, f) in rows(LOREN_1996, what, 6)?.into_iter().enumerate() {
        let (lo, hi) = (number(&f[2], what, i + 1)?, number(&f[3], what, i + 1)?);
        let sign = number(&f[5], what, i + 1)?.signum();
        cells.push(Reference {
            exp_mm: sign * 0.5 * (lo + hi),
            sd_mm: 0.5 * (hi - lo),
            spread: Spread::Range,
            anybody_mm: Some(sign * number(&f[4], what, i + 1)?),
            joint: f[0].clone(),
            muscle: f[1].clone(),
        });
    }
    Ok(Table {
        name: "wrist".into(),
        source: "Loren et al. 1996 (seed 003 Table 3)".into(),
        cells,
    })
}

/// How a model names the tables' joints and muscles.
#[derive(Clone, Debug, PartialEq)]
pub struct NameMap {
    /// Which naming this is.
    pub name: String,
    /// Table joint key → (model coordinate, sign that turns the model's
    /// positive direction into digitus').
    pub joints: Vec<(String, String, Real)>,
    /// Table muscle key → model muscles (their mean is scored, e.g. two
    /// heads of one muscle).
    pub muscles: Vec<(String, Vec<String>)>,
}

fn map(name: &str, joints: &[(&str, &str, Real)], muscles: &[(&str, &[&str])]) -> NameMap {
    NameMap {
        name: name.into(),
        joints: joints
            .iter()
            .map(|(a, b, s)| (a.to_string(), b.to_string(), *s))
            .collect(),
        muscles: muscles
            .iter()
            .map(|(a, b)| (a.to_string(), b.iter().map(|s| s.to_string()).collect()))
            .collect(),
    }
}

const THUMB_MUSCLES: [(&str, &[&str]); 6] = [
    ("FPL", &["FPL"]),
    ("EPL", &["EPL"]),
    ("EPB", &["EPB"]),
    ("ADPo", &["ADPo"]),
    ("OP", &["OP"]),
    ("APL", &["APL"]),
];

const WRIST_MUSCLES: [(&str, &[&str]); 5] = [
    ("ECRB", &["ECRB"]),
    ("ECRL", &["ECRL"]),
    ("ECU", &["ECU"]),
    ("FCR", &["FCR"]),
    ("FCU", &["FCU"]),
];

impl NameMap {
    /// digitus' standard names (the default hand).
    pub fn digitus() -> Self {
        let mut muscles: Vec<(&str, &[&str])> = vec![
            ("FDS", &["FDS2"]),
            ("FDP", &["FDP2"]),
            ("EC", &["EDC2"]),
            ("EI", &["EIP"]),
            ("RI", &["RI2"]),
            ("LU", &["LU2"]),
            ("UI", &["UI2"]),
        ];
        muscles.extend(WRIST_MUSCLES);
        muscles.extend(THUMB_MUSCLES);
        map(
            "digitus",
            &[
                ("mcp_flex", "mcp2_flex", 1.0),
                ("mcp_abd", "mcp2_abd", 1.0),
                ("pip_flex", "pip2_flex", 1.0),
                ("dip_flex", "dip2_flex", 1.0),
                ("flex", "wrist_flex", 1.0),
                ("dev", "wrist_dev", 1.0),
                ("cmc_flex", "cmc1_flex", 1.0),
                ("cmc_abd", "cmc1_abd", 1.0),
                ("thumb_mcp_flex", "mcp1_flex", 1.0),
                ("thumb_mcp_abd", "mcp1_abd", 1.0),
                ("ip_flex", "ip1_flex", 1.0),
            ],
            &muscles,
        )
    }

    /// The ARMS hand-wrist model 4.3 (McFarland et al. 2022): its index
    /// coordinates are radial-positive at the MCP; its `deviation` is
    /// positive ulnarly (ECU shortens as it grows), hence the sign. The
    /// first dorsal interosseous has two heads (1stDI_MC1, 1stDI_MC2).
    /// MoBL-ARMS 4.1 has the same wrist names.
    pub fn arms() -> Self {
        let mut muscles: Vec<(&str, &[&str])> = vec![
            ("FDS", &["FDSI"]),
            ("FDP", &["FDPI"]),
            ("EC", &["EDCI"]),
            ("EI", &["EIP"]),
            ("RI", &["1stDI_MC1", "1stDI_MC2"]),
            ("LU", &["LUMI"]),
            ("UI", &["1stPI"]),
        ];
        muscles.extend(WRIST_MUSCLES);
        map(
            "OpenSim ARMS / MoBL",
            &[
                ("mcp_flex", "2mcp_flexion", 1.0),
                ("mcp_abd", "2mcp_abduction", 1.0),
                ("pip_flex", "2pm_flexion", 1.0),
                ("dip_flex", "2md_flexion", 1.0),
                ("flex", "flexion", 1.0),
                ("dev", "deviation", -1.0),
            ],
            &muscles,
        )
    }

    /// The naming under which the model has the most of the tables' muscles.
    pub fn detect(model: &CompiledModel) -> Self {
        let count = |m: &NameMap| {
            m.muscles
                .iter()
                .filter(|(_, names)| names.iter().all(|n| model.muscle(n).is_ok()))
                .count()
        };
        let (a, b) = (Self::digitus(), Self::arms());
        if count(&b) > count(&a) { b } else { a }
    }
}

/// One scored cell.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Cell {
    /// Table muscle key.
    pub muscle: String,
    /// Table joint key.
    pub joint: String,
    /// The model's muscles and coordinate scored.
    pub model_muscles: Vec<String>,
    /// Model coordinate.
    pub coordinate: String,
    /// The model's mean moment arm [mm].
    pub model_mm: Real,
    /// Experimental mean (range midpoint) [mm].
    pub exp_mm: Real,
    /// SD or half range [mm].
    pub sd_mm: Real,
    /// What `sd_mm` is.
    pub spread: Spread,
    /// model − experiment [mm].
    pub error_mm: Real,
    /// |error| ≤ SD (inside the range).
    pub within_sd: bool,
    /// The AnyBody model's value [mm].
    pub anybody_mm: Option<Real>,
}

impl Cell {
    /// The cell as table text: joint, muscle, model, experiment, SD,
    /// error [mm, two decimals], "yes"/"no" within 1 SD, AnyBody ("-"
    /// without).
    pub fn columns(&self) -> [String; 8] {
        [
            self.joint.clone(),
            self.muscle.clone(),
            format!("{:.2}", self.model_mm),
            format!("{:.2}", self.exp_mm),
            format!("{:.2}", self.sd_mm),
            format!("{:+.2}", self.error_mm),
            if self.within_sd { "yes" } else { "no" }.into(),
            self.anybody_mm.map_or("-".into(), |a| format!("{a:.2}")),
        ]
    }
}

/// A scored group.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Group {
    /// Group name.
    pub name: String,
    /// Experimental source.
    pub source: String,
    /// RMS of the errors [mm].
    pub rmse_mm: Real,
    /// Cells within 1 SD (inside the range).
    pub within_sd: usize,
    /// Cells.
    pub n: usize,
    /// The AnyBody model on the same cells: RMSE [mm] and within-SD count.
    pub anybody_rmse_mm: Option<Real>,
    /// AnyBody's within-SD count.
    pub anybody_within_sd: Option<usize>,
    /// The cells.
    pub cells: Vec<Cell>,
}

/// RMS error and within-SD count of (error, sd) pairs.
pub fn summarise(errors: impl IntoIterator<Item = (Real, Real)>) -> (Real, usize, usize) {
    let (mut sum2, mut within, mut n) = (0.0, 0, 0);
    for (e, sd) in errors {
        sum2 += e * e;
        within += usize::from(e.abs() <= sd);
        n += 1;
    }
    (
        if n > 0 {
            (sum2 / n as Real).sqrt()
        } else {
            0.0
        },
        within,
        n,
    )
}

/// The mean moment arm of muscle `m` about coordinate `k` over its range,
/// every other coordinate at its default [m] (module doc).
pub fn mean_moment_arm(
    model: &CompiledModel,
    m: usize,
    k: CoordinateIndex,
) -> Result<Real, String> {
    let sk = &model.skeleton;
    let [lo, hi] = sk.coordinates()[k.index()].range;
    let n = SIMPSON_INTERVALS;
    let mut sum = 0.0;
    for i in 0..=n {
        let mut q = sk.default_q();
        q[k.index()] = lo + (hi - lo) * i as Real / n as Real;
        sk.apply_couplers(&mut q);
        let poses = sk.poses(&q).map_err(|e| e.to_string())?;
        let g = model
            .muscle_geometry_origin_held(&poses, m)
            .map_err(|e| format!("muscle '{}': {e}", model.muscles[m].name))?;
        let w = if i == 0 || i == n {
            1.0
        } else if i % 2 == 1 {
            4.0
        } else {
            2.0
        };
        sum += w * g.moment_arms[k.index()];
    }
    Ok(sum / (3.0 * n as Real))
}

/// The mean of [`mean_moment_arm`] over the muscles `muscles` (e.g. two
/// heads of one muscle) about `coordinate` [m]; errors name an unknown
/// muscle or coordinate.
pub fn muscles_mean_moment_arm<S: AsRef<str>>(
    model: &CompiledModel,
    muscles: &[S],
    coordinate: &str,
) -> Result<Real, String> {
    let k = model.coordinate(coordinate)?;
    let mut value = 0.0;
    for m in muscles {
        value += mean_moment_arm(model, model.muscle(m.as_ref())?, k)? / muscles.len() as Real;
    }
    Ok(value)
}

/// Score `table` on `model` under `names`; cells whose muscle or joint the
/// model lacks are left out (the result says how many were scored).
pub fn score(model: &CompiledModel, names: &NameMap, table: &Table) -> Result<Group, String> {
    let mut cells = Vec::new();
    for r in &table.cells {
        let Some((_, coordinate, sign)) = names.joints.iter().find(|(j, _, _)| *j == r.joint)
        else {
            continue;
        };
        let Some((_, muscles)) = names.muscles.iter().find(|(m, _)| *m == r.muscle) else {
            continue;
        };
        if model.coordinate(coordinate).is_err() || muscles.iter().any(|n| model.muscle(n).is_err())
        {
            continue;
        }
        let model_mm = sign * muscles_mean_moment_arm(model, muscles, coordinate)? * 1e3;
        let error_mm = model_mm - r.exp_mm;
        cells.push(Cell {
            muscle: r.muscle.clone(),
            joint: r.joint.clone(),
            model_muscles: muscles.clone(),
            coordinate: coordinate.clone(),
            model_mm,
            exp_mm: r.exp_mm,
            sd_mm: r.sd_mm,
            spread: r.spread,
            error_mm,
            within_sd: error_mm.abs() <= r.sd_mm,
            anybody_mm: r.anybody_mm,
        });
    }
    let (rmse_mm, within_sd, n) = summarise(cells.iter().map(|c| (c.error_mm, c.sd_mm)));
    let any: Vec<(Real, Real)> = cells
        .iter()
        .filter_map(|c| c.anybody_mm.map(|a| (a - c.exp_mm, c.sd_mm)))
        .collect();
    let (anybody_rmse_mm, anybody_within_sd) = if any.len() == n && n > 0 {
        let (r, w, _) = summarise(any);
        (Some(r), Some(w))
    } else {
        (None, None)
    };
    Ok(Group {
        name: table.name.clone(),
        source: table.source.clone(),
        rmse_mm,
        within_sd,
        n,
        anybody_rmse_mm,
        anybody_within_sd,
        cells,
    })
}

/// The moment-arm validation of a model: every table, scored.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Validation {
    /// The naming used.
    pub names: String,
    /// Scored groups (those with at least one cell the model has).
    pub groups: Vec<Group>,
}

/// Validate `model` against every table under the naming it uses.
pub fn validate(model: &CompiledModel) -> Result<Validation, String> {
    let names = NameMap::detect(model);
    let mut groups = Vec::new();
    for table in [an_1983()?, loren_1996()?, smutz_1998()?] {
        let g = score(model, &names, &table)?;
        if g.n > 0 {
            groups.push(g);
        }
    }
    Ok(Validation {
        names: names.name,
        groups,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The transcriptions reproduce seed 003's own scoring of the AnyBody
    /// model on An 1983 (RMSE 2.06 mm, 12 of 26 within 1 SD; the issue's
    /// anchor), which checks the table and the arithmetic.
    #[test]
    fn anybody_rows_score_as_seed_003_says() {
        let t = an_1983().unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(t.cells.len(), 26);
        let (rmse, within, n) = summarise(
            t.cells
                .iter()
                .map(|c| (c.anybody_mm.unwrap_or(Real::NAN) - c.exp_mm, c.sd_mm)),
        );
        assert_eq!((within, n), (12, 26));
        assert!((rmse - 2.06).abs() < 0.005, "{rmse}");
        let w = loren_1996().unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(w.cells.len(), 10);
    }

    #[test]
    fn malformed_rows_name_the_line() {
        let e = rows("# c\njoint,muscle\na,b\nc\n", "t.csv", 2).err();
        assert_eq!(
            e.as_deref(),
            Some("t.csv, line 4: expected 2 columns, got 1")
        );
    }
}
