//! Recorded coordinates: a motion table read into the model's coordinate
//! order (SI), then filtered and differentiated into (q, q̇, q̈) per frame.

use crate::InverseError;
use crate::derivative::{DEFAULT_POINTS, Differentiator};
use crate::filter::LowPass;
use digitus_body::{AxisMotion, CoordinateIndex};
use digitus_math::Real;
use digitus_model::{CompiledModel, suggestion};
use digitus_motion::Table;
use std::path::Path;

/// Coordinates over time in the model's coordinate order, SI (rad, m).
#[derive(Clone, Debug, PartialEq)]
pub struct Recorded {
    /// The file it came from, or `motion table`.
    pub source: String,
    /// Sample times [s], strictly increasing.
    pub time: Vec<Real>,
    /// q per frame, every model coordinate [rad | m]; coordinates absent
    /// from the file at their defaults, dependent ones from their couplers.
    pub q: Vec<Vec<Real>>,
    /// The model's coordinates given by the file (independent ones only).
    pub given: Vec<CoordinateIndex>,
    /// What was assumed (absent coordinates, ignored coupled columns).
    pub warnings: Vec<String>,
}

/// How q̇ and q̈ are obtained from the recorded q.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Smoothing {
    /// Zero-phase low-pass filter of q before differentiation; `None` to
    /// use the samples as they are.
    pub filter: Option<LowPass>,
    /// Finite-difference stencil width (see [`crate::derivative`]).
    pub points: usize,
}

impl Default for Smoothing {
    fn default() -> Self {
        Smoothing {
            filter: Some(LowPass::default()),
            points: DEFAULT_POINTS,
        }
    }
}

/// Kinematics per frame after smoothing: q, q̇, q̈ of every coordinate.
#[derive(Clone, Debug, PartialEq)]
pub struct Kinematics {
    /// Sample times [s].
    pub time: Vec<Real>,
    /// q per frame [rad | m] (filtered when a filter was given).
    pub q: Vec<Vec<Real>>,
    /// q̇ per frame [rad/s | m/s].
    pub qdot: Vec<Vec<Real>>,
    /// q̈ per frame [rad/s² | m/s²].
    pub qddot: Vec<Vec<Real>>,
}

/// Relative spread of sampling intervals accepted as uniform (files write
/// times with few decimals).
const UNIFORM_TOLERANCE: Real = 1e-4;

impl Recorded {
    /// The coordinates of `table` (its columns are model coordinate names;
    /// angles converted to rad as its header or units say) for `model`.
    /// `source` names the data in messages (a file path).
    ///
    /// # Errors
    /// [`InverseError::Input`] for a column that is no coordinate of the
    /// model (with the closest name), a table without time or with fewer
    /// than 3 rows, non-finite values, values outside a clamped
    /// coordinate's range (an impossible posture), or a unit that is not an
    /// angle for a rotational coordinate.
    pub fn from_table(
        model: &CompiledModel,
        table: &Table,
        source: &str,
    ) -> Result<Recorded, InverseError> {
        let sk = &model.skeleton;
        let input = |message: String| InverseError::Input {
            source_name: source.to_string(),
            message,
        };
        let names: Vec<&str> = sk.coordinates().iter().map(|c| c.name.as_str()).collect();
        let rotational: Vec<&str> = sk
            .coordinates()
            .iter()
            .filter(|c| c.motion == AxisMotion::Rotation)
            .map(|c| c.name.as_str())
            .collect();
        let table = digitus_motion::coordinates_si(table, &rotational)?;
        let time = table
            .time()
            .ok_or_else(|| input("no time column (expected a first column 'time' [s])".into()))?
            .to_vec();
        if time.len() < 3 {
            return Err(input(format!(
                "{} rows; inverse dynamics needs at least 3 (derivatives)",
                time.len()
            )));
        }
        let mut columns = Vec::new();
        let mut warnings = Vec::new();
        for label in table.labels() {
            let c = sk.coordinate(label).ok_or_else(|| {
                input(format!(
                    "column '{label}' is no coordinate of the model{} (expected one of: {})",
                    suggestion(label, &names),
                    names.join(", ")
                ))
            })?;
            if sk.coordinates()[c.index()].motion == AxisMotion::Rotation
                && table.unit(label).is_none()
            {
                return Err(input(format!(
                    "column '{label}': angles of unknown unit (the header states no inDegrees=yes/no)"
                )));
            }
            if let Some((independent, _)) = sk.coupler_of(c) {
                warnings.push(format!(
                    "column '{label}' ignored: the model couples it to '{}'",
                    names[independent.index()]
                ));
                continue;
            }
            columns.push((c, table.column(label).unwrap_or_default()));
        }
        for (c, spec) in sk.coordinates().iter().enumerate() {
            let given = columns.iter().any(|(g, _)| g.index() == c);
            if !given && sk.coupler_of(CoordinateIndex(c)).is_none() {
                warnings.push(format!(
                    "coordinate '{}' not in the file: held at its default {}",
                    spec.name,
                    match spec.motion {
                        AxisMotion::Rotation => format!("{} deg", spec.default.to_degrees()),
                        AxisMotion::Translation => format!("{} m", spec.default),
                    }
                ));
            }
        }
        let mut q = vec![sk.default_q(); time.len()];
        for (c, values) in &columns {
            for (i, v) in values.iter().enumerate() {
                if !v.is_finite() {
                    return Err(input(format!(
                        "column '{}', row {} (t = {} s): value {v} is not finite",
                        names[c.index()],
                        i + 1,
                        time[i]
                    )));
                }
                let spec = &sk.coordinates()[c.index()];
                let [lo, hi] = spec.range;
                if spec.clamped && !(lo..=hi).contains(v) {
                    let (shown, unit, scale) = match spec.motion {
                        AxisMotion::Rotation => (v.to_degrees(), "deg", Real::to_degrees(1.0)),
                        AxisMotion::Translation => (*v, "m", 1.0),
                    };
                    return Err(input(format!(
                        "column '{}', row {} (t = {} s): {shown} {unit} is outside the coordinate's range [{}, {}] {unit}",
                        names[c.index()],
                        i + 1,
                        time[i],
                        lo * scale,
                        hi * scale
                    )));
                }
                q[i][c.index()] = *v;
            }
        }
        for qi in &mut q {
            sk.apply_couplers(qi);
        }
        Ok(Recorded {
            source: source.to_string(),
            time,
            q,
            given: columns.iter().map(|(c, _)| *c).collect(),
            warnings,
        })
    }

    /// [`from_table`](Self::from_table) of the motion file at `path`
    /// (.mot, .sto or .csv).
    ///
    /// # Errors
    /// Those of [`digitus_motion::read_file`] and
    /// [`from_table`](Self::from_table).
    pub fn read(model: &CompiledModel, path: &Path) -> Result<Recorded, InverseError> {
        let table = digitus_motion::read_file(path)?;
        Recorded::from_table(model, &table, &path.display().to_string())
    }

    /// Filter (zero phase) and differentiate the given coordinates; the
    /// others are constant (default) or follow their couplers.
    ///
    /// # Errors
    /// [`InverseError::Input`] if filtering is asked for and the sampling
    /// is not uniform, or the filter does not fit the sampling rate.
    pub fn kinematics(
        &self,
        model: &CompiledModel,
        smoothing: &Smoothing,
    ) -> Result<Kinematics, InverseError> {
        let sk = &model.skeleton;
        let input = |message: String| InverseError::Input {
            source_name: self.source.clone(),
            message,
        };
        let n = self.time.len();
        let mut q = self.q.clone();
        let nc = sk.n_coordinates();
        let mut qdot = vec![vec![0.0; nc]; n];
        let mut qddot = vec![vec![0.0; nc]; n];
        if let Some(filter) = &smoothing.filter {
            let fs = self.uniform_rate().map_err(input)?;
            for c in &self.given {
                let x: Vec<Real> = q.iter().map(|r| r[c.index()]).collect();
                let y = filter
                    .filtfilt(&x, fs)
                    .map_err(|e| input(format!("filter: {e}")))?;
                for (r, v) in q.iter_mut().zip(y) {
                    r[c.index()] = v;
                }
            }
            for r in &mut q {
                sk.apply_couplers(r);
            }
        }
        let d = Differentiator::new(&self.time, smoothing.points).map_err(input)?;
        for c in &self.given {
            let x: Vec<Real> = q.iter().map(|r| r[c.index()]).collect();
            let (v, a) = d.apply(&x).map_err(input)?;
            for i in 0..n {
                qdot[i][c.index()] = v[i];
                qddot[i][c.index()] = a[i];
            }
        }
        for (r, v) in q.iter().zip(&mut qdot) {
            sk.apply_couplers_velocity(r, v);
        }
        Ok(Kinematics {
            time: self.time.clone(),
            q,
            qdot,
            qddot,
        })
    }

    /// The sampling rate [Hz] of uniformly spaced times.
    fn uniform_rate(&self) -> Result<Real, String> {
        let t = &self.time;
        let h = (t[t.len() - 1] - t[0]) / (t.len() - 1) as Real;
        for (i, w) in t.windows(2).enumerate() {
            if ((w[1] - w[0]) - h).abs() > UNIFORM_TOLERANCE * h {
                return Err(format!(
                    "rows {} and {}: time step {} s where the mean step is {h} s; the filter needs uniform sampling (or use no filter)",
                    i + 1,
                    i + 2,
                    w[1] - w[0]
                ));
            }
        }
        Ok(1.0 / h)
    }
}
