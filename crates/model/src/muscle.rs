//! Muscle-tendon units of a model: their paths (points, obstacles) by name,
//! compiled into `digitus_path::Path`s with segment indices.
//!
//! A muscle may carry the parameters of its Hill model
//! (`digitus_muscle::MuscleTendon`).

use digitus_body::{CoordinateIndex, Skeleton};
use digitus_math::function::Function;
use digitus_math::{Iso3, Real, Vec3};
use digitus_muscle::MuscleTendon;
use digitus_path::{Obstacle, Path, PathObstacle, PathPoint, PointKind, Shape};

/// An obstacle attached to a segment, by name.
#[derive(Clone, Debug, PartialEq)]
pub struct ObstacleDef {
    /// Unique name.
    pub name: String,
    /// Segment it moves with.
    pub segment: String,
    /// Its frame in the segment frame.
    pub frame: Iso3,
    /// Shape in its own frame.
    pub shape: Shape,
    /// Optional side hint in the obstacle frame [m].
    pub hint: Option<Vec3>,
    /// Skip the wrap while a neighbouring path point lies inside the
    /// obstacle, instead of failing (OpenSim's behaviour; set on import).
    pub skip_when_end_inside: bool,
}

/// When a point is on the path, or how it moves.
#[derive(Clone, Debug, PartialEq)]
pub enum PointDefKind {
    /// Always.
    Fixed,
    /// While `coordinate` is within `range` [rad or m].
    Conditional {
        /// Coordinate name.
        coordinate: String,
        /// [min, max].
        range: [Real; 2],
    },
    /// Components x, y, z as functions of coordinates.
    Moving([Option<(String, Function)>; 3]),
}

/// A path point by segment name.
#[derive(Clone, Debug, PartialEq)]
pub struct PointDef {
    /// Segment name.
    pub segment: String,
    /// Position in the segment frame [m].
    pub position: Vec3,
    /// Fixed, conditional or moving.
    pub kind: PointDefKind,
}

/// A muscle whose origin is a material point of another muscle's tendon
/// (a lumbrical on the FDP tendon).
#[derive(Clone, Debug, PartialEq)]
pub struct TendonOrigin {
    /// The host muscle (e.g. `FDP2`).
    pub muscle: String,
    /// Path length from the origin to the host's insertion [m].
    pub distal_length: Real,
}

/// A muscle-tendon unit.
#[derive(Clone, Debug, PartialEq)]
pub struct MuscleDef {
    /// Unique name, e.g. `FDP2`.
    pub name: String,
    /// Points from origin to insertion (with an `origin_on`, the first point
    /// is replaced by the tendon point and only marks the origin segment).
    pub points: Vec<PointDef>,
    /// Obstacles in path order: (obstacle name, index of the point it follows).
    pub wraps: Vec<(String, usize)>,
    /// Origin on another muscle's tendon.
    pub origin_on: Option<TendonOrigin>,
    /// The Hill model of its force, if it has one (a path alone can still
    /// be measured: lengths, moment arms).
    pub hill: Option<MuscleTendon>,
}

/// A compiled muscle path.
#[derive(Clone, Debug, PartialEq)]
pub struct MusclePath {
    /// Name.
    pub name: String,
    /// The path with indices.
    pub path: Path,
    /// For a muscle originating on a tendon: the host's index among the
    /// model's muscles and the distal length [m].
    pub origin_on: Option<(usize, Real)>,
    /// Its Hill model, if it has one.
    pub hill: Option<MuscleTendon>,
}

/// An error in a muscle or obstacle definition.
#[derive(Clone, Debug, PartialEq)]
pub struct MuscleError {
    /// True for an obstacle, false for a muscle.
    pub obstacle: bool,
    /// Its position in the model's list.
    pub index: usize,
    /// The message (names the element and what was expected).
    pub message: String,
}

/// Compile muscle definitions against a skeleton. Errors name the muscle,
/// point or obstacle and what was expected.
pub fn compile_muscles(
    sk: &Skeleton,
    obstacles: &[ObstacleDef],
    muscles: &[MuscleDef],
) -> Result<Vec<MusclePath>, MuscleError> {
    for (i, o) in obstacles.iter().enumerate() {
        check_obstacle(sk, obstacles, i, o).map_err(|message| MuscleError {
            obstacle: true,
            index: i,
            message,
        })?;
    }
    let mut out: Vec<MusclePath> = Vec::with_capacity(muscles.len());
    for (mi, m) in muscles.iter().enumerate() {
        out.push(
            compile_muscle(sk, obstacles, muscles, mi, m).map_err(|message| MuscleError {
                obstacle: false,
                index: mi,
                message,
            })?,
        );
    }
    Ok(out)
}

fn check_obstacle(
    sk: &Skeleton,
    obstacles: &[ObstacleDef],
    i: usize,
    o: &ObstacleDef,
) -> Result<(), String> {
    if obstacles[..i].iter().any(|p| p.name == o.name) {
        return Err(format!("obstacle '{}': duplicate name", o.name));
    }
    o.shape
        .check()
        .map_err(|m| format!("obstacle '{}': {m}", o.name))?;
    sk.segment(&o.segment)
        .ok_or_else(|| format!("obstacle '{}': unknown segment '{}'", o.name, o.segment))?;
    Ok(())
}

fn compile_muscle(
    sk: &Skeleton,
    obstacles: &[ObstacleDef],
    muscles: &[MuscleDef],
    mi: usize,
    m: &MuscleDef,
) -> Result<MusclePath, String> {
    let seg = |what: &str, name: &str| {
        sk.segment(name)
            .ok_or_else(|| format!("{what}: unknown segment '{name}'"))
    };
    let coord = |what: &str, name: &str| -> Result<CoordinateIndex, String> {
        sk.coordinate(name)
            .ok_or_else(|| format!("{what}: unknown coordinate '{name}'"))
    };
    {
        if muscles[..mi].iter().any(|p| p.name == m.name) {
            return Err(format!("muscle '{}': duplicate name", m.name));
        }
        if let Some(h) = &m.hill {
            h.check()
                .map_err(|e| format!("muscle '{}': hill.{e}", m.name))?;
        }
        let mut points = Vec::with_capacity(m.points.len());
        for (pi, p) in m.points.iter().enumerate() {
            let what = format!("muscle '{}' point {}", m.name, pi + 1);
            let kind = match &p.kind {
                PointDefKind::Fixed => PointKind::Fixed,
                PointDefKind::Conditional { coordinate, range } => PointKind::Conditional {
                    coordinate: coord(&what, coordinate)?,
                    range: *range,
                },
                PointDefKind::Moving(components) => {
                    let mut c: [Option<(CoordinateIndex, Function)>; 3] = [None, None, None];
                    for (k, comp) in components.iter().enumerate() {
                        if let Some((name, f)) = comp {
                            c[k] = Some((coord(&what, name)?, f.clone()));
                        }
                    }
                    PointKind::Moving { components: c }
                }
            };
            points.push(PathPoint {
                segment: seg(&what, &p.segment)?,
                position: p.position,
                kind,
            });
        }
        let mut wraps = Vec::with_capacity(m.wraps.len());
        for (name, after) in &m.wraps {
            let o = obstacles
                .iter()
                .find(|o| &o.name == name)
                .ok_or_else(|| format!("muscle '{}': unknown obstacle '{name}'", m.name))?;
            wraps.push(PathObstacle {
                obstacle: Obstacle {
                    name: o.name.clone(),
                    segment: seg("obstacle", &o.segment)?,
                    frame: o.frame,
                    shape: o.shape.clone(),
                    hint: o.hint,
                    skip_when_end_inside: o.skip_when_end_inside,
                },
                after: *after,
            });
        }
        let path = Path {
            name: m.name.clone(),
            points,
            obstacles: wraps,
        };
        path.check(sk).map_err(|e| e.to_string())?;
        let origin_on = match &m.origin_on {
            None => None,
            Some(t) => {
                let host = muscles
                    .iter()
                    .position(|h| h.name == t.muscle)
                    .ok_or_else(|| {
                        format!(
                            "muscle '{}': origin_on names unknown muscle '{}'",
                            m.name, t.muscle
                        )
                    })?;
                if muscles[host].origin_on.is_some() {
                    return Err(format!(
                        "muscle '{}': its host '{}' itself originates on a tendon",
                        m.name, t.muscle
                    ));
                }
                if !(t.distal_length.is_finite() && t.distal_length > 0.0) {
                    return Err(format!(
                        "muscle '{}': origin_on distal_length_m must be positive",
                        m.name
                    ));
                }
                Some((host, t.distal_length))
            }
        };
        Ok(MusclePath {
            name: m.name.clone(),
            path,
            origin_on,
            hill: m.hill.clone(),
        })
    }
}
