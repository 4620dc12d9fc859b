//! `digitus path probe`: one path in world coordinates over obstacles from
//! a JSON file, for debugging wrapping. Units: metres.

use anyhow::{Context, Result, bail};
use digitus_body::{MassSpec, SegmentIndex, SegmentSpec, Skeleton, SkeletonSpec};
use digitus_math::{Iso3, Real, Rot3, Vec3, pose};
use digitus_path::{Obstacle, Path, PathObstacle, PathPoint, PathState, PointKind, Shape};
use serde::Deserialize;
use std::path::Path as FsPath;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ProbeFile {
    points: Vec<[Real; 3]>,
    #[serde(default)]
    obstacles: Vec<ProbeObstacle>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ProbeObstacle {
    shape: String,
    center: [Real; 3],
    #[serde(default)]
    axis: Option<[Real; 3]>,
    #[serde(default)]
    axes: Option<[[Real; 3]; 3]>,
    #[serde(default)]
    radius: Option<Real>,
    #[serde(default)]
    half_length: Option<Real>,
    #[serde(default)]
    semi_axes: Option<[Real; 3]>,
    #[serde(default)]
    ring_radius: Option<Real>,
    #[serde(default)]
    tube_radius: Option<Real>,
    #[serde(default)]
    through: Option<bool>,
    #[serde(default)]
    side: Option<[Real; 3]>,
    #[serde(default)]
    after: Option<usize>,
}

fn v(a: [Real; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

/// A frame whose Z axis is `axis`.
fn frame_along(center: Vec3, axis: Vec3) -> Result<Iso3> {
    let n = axis.norm();
    if !(n.is_finite() && n > 0.0) {
        bail!("'axis' must be a non-zero vector");
    }
    let r = Rot3::rotation_between(&Vec3::z(), &(axis / n))
        .unwrap_or_else(|| Rot3::from_axis_angle(&Vec3::x_axis(), std::f64::consts::PI));
    Ok(pose(center, r))
}

/// The probe: the path and its evaluated state.
pub struct Probe {
    /// The path.
    pub path: Path,
    /// The result.
    pub state: PathState,
    /// File index of each path obstacle.
    pub order: Vec<usize>,
}

/// Read and evaluate a probe file.
pub fn run(file: &FsPath) -> Result<Probe> {
    let text =
        std::fs::read_to_string(file).with_context(|| format!("cannot read {}", file.display()))?;
    let p: ProbeFile = serde_json::from_str(&text)
        .with_context(|| format!("{}: not a probe file", file.display()))?;
    if p.points.len() < 2 {
        bail!(
            "{}: 'points' needs at least two points, has {}",
            file.display(),
            p.points.len()
        );
    }
    let mut obstacles = Vec::new();
    for (i, o) in p.obstacles.iter().enumerate() {
        let what = || format!("{}: obstacle {i} ({})", file.display(), o.shape);
        let need =
            |x: Option<Real>, key: &str| x.with_context(|| format!("{}: needs \"{key}\"", what()));
        let center = v(o.center);
        let (shape, frame) = match o.shape.as_str() {
            "sphere" => (
                Shape::Sphere {
                    radius: need(o.radius, "radius")?,
                },
                pose(center, Rot3::identity()),
            ),
            "cylinder" => (
                Shape::Cylinder {
                    radius: need(o.radius, "radius")?,
                    half_length: o.half_length,
                },
                frame_along(
                    center,
                    v(o.axis
                        .with_context(|| format!("{}: needs \"axis\"", what()))?),
                )
                .with_context(what)?,
            ),
            "torus" => (
                Shape::Torus {
                    ring_radius: need(o.ring_radius, "ring_radius")?,
                    tube_radius: need(o.tube_radius, "tube_radius")?,
                    through: o.through.unwrap_or(false),
                },
                frame_along(
                    center,
                    v(o.axis
                        .with_context(|| format!("{}: needs \"axis\"", what()))?),
                )
                .with_context(what)?,
            ),
            "ring" => (
                Shape::Ring {
                    radius: need(o.radius, "radius")?,
                },
                frame_along(
                    center,
                    v(o.axis
                        .with_context(|| format!("{}: needs \"axis\"", what()))?),
                )
                .with_context(what)?,
            ),
            "ellipsoid" => {
                let rows = o
                    .axes
                    .unwrap_or([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
                // rows: the ellipsoid's local x, y, z axes in world coordinates
                let m = nalgebra::Matrix3::from_columns(&[v(rows[0]), v(rows[1]), v(rows[2])]);
                if (m.transpose() * m - nalgebra::Matrix3::identity()).amax() > 1e-9
                    || m.determinant() < 0.0
                {
                    bail!(
                        "{}: \"axes\" must be the rows of a rotation (orthonormal, right-handed)",
                        what()
                    );
                }
                let semi = o
                    .semi_axes
                    .with_context(|| format!("{}: needs \"semi_axes\"", what()))?;
                (
                    Shape::Ellipsoid { semi_axes: v(semi) },
                    pose(center, Rot3::from_matrix_unchecked(m)),
                )
            }
            other => bail!(
                "{}: unknown shape \"{other}\" (sphere, cylinder, ellipsoid, torus, ring)",
                what()
            ),
        };
        shape
            .check()
            .map_err(anyhow::Error::msg)
            .with_context(what)?;
        let after = o.after.unwrap_or(0);
        if after + 1 >= p.points.len() {
            bail!(
                "{}: \"after\" {after} leaves no point after it (points 0..{})",
                what(),
                p.points.len() - 1
            );
        }
        let hint = o.side.map(|s| {
            frame
                .inverse_transform_point(&nalgebra::Point3::from(v(s)))
                .coords
        });
        obstacles.push(PathObstacle {
            obstacle: Obstacle {
                name: format!("{i}:{}", o.shape),
                segment: SegmentIndex(0),
                frame,
                shape,
                hint,
                skip_when_end_inside: false,
            },
            after,
        });
    }
    // path order: by the point each follows, keeping the file order within
    // a stretch; `order[k]` is the file index of the k-th obstacle
    let mut order: Vec<usize> = (0..obstacles.len()).collect();
    order.sort_by_key(|&i| obstacles[i].after);
    let obstacles: Vec<PathObstacle> = order.iter().map(|&i| obstacles[i].clone()).collect();
    let skeleton = Skeleton::new(SkeletonSpec {
        segments: vec![SegmentSpec {
            name: "world".into(),
            mass: MassSpec::None,
        }],
        ..SkeletonSpec::default()
    })?;
    let path = Path {
        name: "probe".into(),
        points: p
            .points
            .iter()
            .map(|x| PathPoint {
                segment: SegmentIndex(0),
                position: v(*x),
                kind: PointKind::Fixed,
            })
            .collect(),
        obstacles,
    };
    let poses = skeleton.poses(&[])?;
    let state = path.evaluate(&skeleton, &poses, None)?;
    Ok(Probe { path, state, order })
}
