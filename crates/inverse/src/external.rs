//! External point forces on segments, read from an OpenSim Storage file.
//!
//! Layout (docs/inverse-dynamics.md): per force NAME the header holds a
//! line `NAME.segment=SEGMENT` and the columns `NAME_vx NAME_vy NAME_vz`
//! (the force on the segment [N], in the forearm (ground) frame) and
//! `NAME_px NAME_py NAME_pz` (its point of application [m], fixed in the
//! segment's frame), after OpenSim's ExternalForce with the force expressed
//! in ground and the point in the body. Between sample times the values
//! are interpolated linearly; a motion frame outside the file's time span
//! is an error.

use crate::InverseError;
use digitus_body::{Poses, SegmentIndex, Skeleton};
use digitus_math::spatial::Force;
use digitus_math::{Real, Vec3};
use digitus_model::{CompiledModel, suggestion};
use digitus_motion::Table;
use std::path::Path;

/// One point force over time.
#[derive(Clone, Debug, PartialEq)]
pub struct PointForce {
    /// Its name (the column prefix).
    pub name: String,
    /// The segment it acts on.
    pub segment: SegmentIndex,
    /// Sample times [s].
    pub time: Vec<Real>,
    /// Force on the segment per sample, in the forearm frame [N].
    pub force: Vec<Vec3>,
    /// Point of application per sample, in the segment's frame [m].
    pub point: Vec<Vec3>,
}

/// All external point forces of a motion.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExternalLoads {
    /// The file it came from, or `external loads`.
    pub source: String,
    /// The forces.
    pub forces: Vec<PointForce>,
}

const AXES: [&str; 3] = ["x", "y", "z"];
/// Column endings of a force's components and its point's coordinates.
const SUFFIXES: [&str; 6] = ["_vx", "_vy", "_vz", "_px", "_py", "_pz"];

impl ExternalLoads {
    /// The point forces of `table` (layout in the module doc).
    ///
    /// # Errors
    /// [`InverseError::Input`] for a force without its `.segment` header
    /// line, an unknown segment, a missing or surplus column, no time
    /// column or a non-finite value.
    pub fn from_table(
        model: &CompiledModel,
        table: &Table,
        source: &str,
    ) -> Result<ExternalLoads, InverseError> {
        let input = |message: String| InverseError::Input {
            source_name: source.to_string(),
            message,
        };
        let time = table
            .time()
            .ok_or_else(|| input("no time column (expected a first column 'time' [s])".into()))?
            .to_vec();
        let mut names: Vec<String> = Vec::new();
        for label in table.labels() {
            let prefix = SUFFIXES
                .iter()
                .find_map(|suffix| label.strip_suffix(suffix))
                .filter(|p| !p.is_empty())
                .ok_or_else(|| {
                    input(format!(
                        "column '{label}': expected NAME_vx/vy/vz (force [N]) or NAME_px/py/pz (point [m])"
                    ))
                })?;
            if !names.iter().any(|n| n == prefix) {
                names.push(prefix.to_string());
            }
        }
        let segments: Vec<&str> = model
            .skeleton
            .segments()
            .iter()
            .map(|s| s.name.as_str())
            .collect();
        let mut forces = Vec::new();
        for name in names {
            let key = format!("{name}.segment");
            let seg_name = table.meta.get(&key).ok_or_else(|| {
                input(format!(
                    "force '{name}': no header line '{key}=SEGMENT' naming the segment it acts on"
                ))
            })?;
            let segment = model.skeleton.segment(seg_name).ok_or_else(|| {
                input(format!(
                    "force '{name}': unknown segment '{seg_name}'{}",
                    suggestion(seg_name, &segments)
                ))
            })?;
            let vectors = |kind: &str| -> Result<Vec<Vec3>, InverseError> {
                let mut cols = Vec::new();
                for a in AXES {
                    let label = format!("{name}_{kind}{a}");
                    let col = table
                        .column(&label)
                        .ok_or_else(|| input(format!("force '{name}': no column '{label}'")))?;
                    if let Some(i) = col.iter().position(|v| !v.is_finite()) {
                        return Err(input(format!(
                            "column '{label}', row {}: value {} is not finite",
                            i + 1,
                            col[i]
                        )));
                    }
                    cols.push(col);
                }
                Ok((0..time.len())
                    .map(|i| Vec3::new(cols[0][i], cols[1][i], cols[2][i]))
                    .collect())
            };
            forces.push(PointForce {
                segment,
                force: vectors("v")?,
                point: vectors("p")?,
                time: time.clone(),
                name,
            });
        }
        Ok(ExternalLoads {
            source: source.to_string(),
            forces,
        })
    }

    /// [`from_table`](Self::from_table) of the .sto file at `path`.
    ///
    /// # Errors
    /// Those of [`digitus_motion::read_file`] and
    /// [`from_table`](Self::from_table).
    pub fn read(model: &CompiledModel, path: &Path) -> Result<ExternalLoads, InverseError> {
        let table = digitus_motion::read_file(path)?;
        ExternalLoads::from_table(model, &table, &path.display().to_string())
    }

    /// The spatial forces at time `t` [s] on the segments at `poses`, in
    /// the forearm frame about its origin (what RNEA takes).
    ///
    /// # Errors
    /// A message if `t` is outside a force's time span.
    pub fn spatial_forces(
        &self,
        sk: &Skeleton,
        poses: &Poses,
        t: Real,
    ) -> Result<Vec<(SegmentIndex, Force)>, String> {
        self.forces
            .iter()
            .map(|f| {
                let (first, last) = (f.time[0], f.time[f.time.len() - 1]);
                if !(first..=last).contains(&t) {
                    return Err(format!(
                        "{}: force '{}' is given over [{first}, {last}] s, not at t = {t} s",
                        self.source, f.name
                    ));
                }
                let (force, point) = if f.time.len() == 1 {
                    (f.force[0], f.point[0])
                } else {
                    let k = f
                        .time
                        .partition_point(|&x| x <= t)
                        .clamp(1, f.time.len() - 1);
                    let w = (t - f.time[k - 1]) / (f.time[k] - f.time[k - 1]);
                    (
                        f.force[k - 1].lerp(&f.force[k], w),
                        f.point[k - 1].lerp(&f.point[k], w),
                    )
                };
                let p_g = sk.point_position(poses, f.segment, &point);
                Ok((f.segment, Force::at_point(force, p_g)))
            })
            .collect()
    }
}
