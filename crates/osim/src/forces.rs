//! Passive forces of the ForceSet: `CoordinateLimitForce`,
//! `FunctionBasedBushingForce` and `SpringGeneralizedForce` become digitus
//! mechanisms (`coordinate_limit`, `bushing`, `joint_viscoelastic`).
//!
//! Units: OpenSim gives a rotational `CoordinateLimitForce` its limits and
//! transition in degrees and its stiffness and damping per degree; they are
//! converted to radians here (exactly as OpenSim converts them).

use crate::{Ctx, OsimError, child, flag, function_in, number, socket_frame, vec3};
use digitus_body::{AxisMotion, SkeletonSpec};
use digitus_math::Real;
use digitus_math::function::Function;
use digitus_model::{Bushing, CoordinateLimit, JointSpringDamper, SegmentFrame};
use roxmltree::Node;

/// A force with its element name and `appliesForce` switch.
pub(crate) struct Tagged<T> {
    pub(crate) name: String,
    pub(crate) enabled: bool,
    pub(crate) item: T,
}

fn tagged<T>(o: Node, item: T) -> Tagged<T> {
    Tagged {
        name: o.attribute("name").unwrap_or("").to_string(),
        enabled: flag(o, "appliesForce", true),
        item,
    }
}

/// The passive forces found so far.
#[derive(Default)]
pub(crate) struct Forces {
    pub(crate) limits: Vec<Tagged<CoordinateLimit>>,
    pub(crate) bushings: Vec<Tagged<Bushing>>,
    pub(crate) springs: Vec<Tagged<JointSpringDamper>>,
}

/// What happened to a force element.
pub(crate) enum Outcome {
    /// Imported (switched off if its `appliesForce` is false).
    Imported,
    /// Not one of the classes this module reads.
    Unsupported,
}

impl Forces {
    /// Import force element `o` if it is one of the supported classes.
    pub(crate) fn import(
        &mut self,
        ctx: &Ctx,
        o: Node,
        ground: &str,
        spec: &SkeletonSpec,
    ) -> Result<Outcome, OsimError> {
        let class = o.tag_name().name();
        if !matches!(
            class,
            "CoordinateLimitForce" | "FunctionBasedBushingForce" | "SpringGeneralizedForce"
        ) {
            return Ok(Outcome::Unsupported);
        }
        let num = |tag: &str, default| number(ctx, o, tag, default);
        let coordinate = |spec: &SkeletonSpec| -> Result<(String, AxisMotion), OsimError> {
            let name = crate::text(o, "coordinate").unwrap_or("");
            spec.coordinates
                .iter()
                .find(|c| c.name == name)
                .map(|c| (c.name.clone(), c.motion))
                .ok_or_else(|| {
                    ctx.fail(o, format!("<coordinate> names unknown coordinate '{name}'"))
                })
        };
        match class {
            "CoordinateLimitForce" => {
                let (name, motion) = coordinate(spec)?;
                // OpenSim: rotational limits in degrees, stiffness per degree
                let w: Real = match motion {
                    AxisMotion::Rotation => Real::to_radians(1.0),
                    AxisMotion::Translation => 1.0,
                };
                let lower = num("lower_limit", 0.0)? * w;
                let upper = num("upper_limit", 0.0)? * w;
                if lower > upper {
                    return Err(ctx.fail(
                        o,
                        "lower_limit exceeds upper_limit (OpenSim needs lower <= upper)",
                    ));
                }
                self.limits.push(tagged(
                    o,
                    CoordinateLimit {
                        coordinate: name,
                        range: [lower, upper],
                        stiffness: [
                            num("lower_stiffness", 1.0)? / w,
                            num("upper_stiffness", 1.0)? / w,
                        ],
                        damping: num("damping", 0.001)? / w,
                        transition: num("transition", 0.1)? * w,
                    },
                ));
            }
            "SpringGeneralizedForce" => {
                let (name, _) = coordinate(spec)?;
                self.springs.push(tagged(
                    o,
                    JointSpringDamper {
                        coordinate: name,
                        stiffness: num("stiffness", 0.0)?,
                        damping: num("viscosity", 0.0)?,
                        rest: num("rest_length", 0.0)?,
                    },
                ));
            }
            _ => {
                let frame = |socket: &str| -> Result<SegmentFrame, OsimError> {
                    let (segment, frame) = socket_frame(ctx, o, socket, ground)?;
                    Ok(SegmentFrame { segment, frame })
                };
                let f = |tag: &str| -> Result<Option<Function>, OsimError> {
                    match child(o, tag) {
                        None => Ok(None),
                        Some(n) => Ok(Some(function_in(ctx, n)?)
                            .filter(|f| *f != Function::Constant { value: 0.0 })),
                    }
                };
                self.bushings.push(tagged(
                    o,
                    Bushing {
                        name: o.attribute("name").unwrap_or("").to_string(),
                        frame1: frame("socket_frame1")?,
                        frame2: frame("socket_frame2")?,
                        moment: [
                            f("m_x_theta_x_function")?,
                            f("m_y_theta_y_function")?,
                            f("m_z_theta_z_function")?,
                        ],
                        force: [
                            f("f_x_delta_x_function")?,
                            f("f_y_delta_y_function")?,
                            f("f_z_delta_z_function")?,
                        ],
                        rotational_damping: vec3(ctx, o, "rotational_damping")?,
                        translational_damping: vec3(ctx, o, "translational_damping")?,
                    },
                ));
            }
        }
        Ok(Outcome::Imported)
    }
}
