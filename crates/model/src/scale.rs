//! Subject scaling from hand length and hand breadth.
//!
//! Hand length HL: distal wrist crease to the tip of the middle finger, hand
//! extended; hand breadth HB: across the MCP joints 2-5 (ANSUR II, Gordon et
//! al. 2014; seed 003). Every segment frame is stretched by
//! ```text
//! s = (HB/HB₀, HL/HL₀, HB/HB₀)      along (X volar, Y long axis, Z radial)
//! ```
//! so lengths along the long axis follow HL (the shares of seed 003 Table 1
//! stay exact) and everything off the axis (widths, depths, radial offsets
//! of joints and, later, of path points and obstacles) follows HB. Every
//! quantity attached to a segment is scaled with that segment's factors:
//! joint frame origins, landmarks, translation axes, mass geometry, path
//! points and obstacle frames; obstacle sizes follow HB;
//! masses and inertias are recomputed from the scaled solids (explicit
//! inertias are stretched affinely, see `MassProperties::scaled`). Joint
//! orientations are kept. A muscle's optimal fibre length and tendon slack
//! length scale with its muscle-tendon length at the default posture,
//! l₀ᴹ' = l₀ᴹ L'/L and lₛᵀ' = lₛᵀ L'/L, as OpenSim's scale tool does
//! (Muscle::postScale), so the fibre works at the same normalised length.

use crate::error::ModelError;
use crate::model::Model;
use crate::muscle::PointDefKind;
use digitus_body::{AxisMotion, SkeletonSpec};
use digitus_math::{Iso3, Real, Vec3};
use std::collections::HashMap;

/// A subject's hand size [m].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Subject {
    /// Hand length HL [m].
    pub hand_length: Real,
    /// Hand breadth HB [m].
    pub hand_breadth: Real,
}

/// Accepted hand lengths [m]: 100-300 mm (ANSUR II spans 150-230 mm).
pub const HAND_LENGTH_RANGE: [Real; 2] = [0.100, 0.300];
/// Accepted hand breadths [m]: 50-150 mm (ANSUR II spans 64-108 mm).
pub const HAND_BREADTH_RANGE: [Real; 2] = [0.050, 0.150];

impl Subject {
    /// The 50th-percentile male of seed 003: HL 182 mm, HB 85 mm.
    pub const REFERENCE: Subject = Subject {
        hand_length: 0.182,
        hand_breadth: 0.085,
    };

    /// A validated subject: HL in 100-300 mm, HB in 50-150 mm.
    pub fn new(hand_length: Real, hand_breadth: Real) -> Result<Subject, ModelError> {
        let check = |what: &str, v: Real, [lo, hi]: [Real; 2]| {
            if !v.is_finite() || v <= 0.0 {
                return Err(ModelError::Subject(format!(
                    "{what} must be a positive number of millimetres, got {} mm",
                    v * 1e3
                )));
            }
            if v < lo || v > hi {
                return Err(ModelError::Subject(format!(
                    "{what} {:.1} mm is outside the human range {:.0}-{:.0} mm",
                    v * 1e3,
                    lo * 1e3,
                    hi * 1e3
                )));
            }
            Ok(())
        };
        check("hand length", hand_length, HAND_LENGTH_RANGE)?;
        check("hand breadth", hand_breadth, HAND_BREADTH_RANGE)?;
        Ok(Subject {
            hand_length,
            hand_breadth,
        })
    }
}

fn stretch(v: &Vec3, s: &Vec3) -> Vec3 {
    v.component_mul(s)
}

fn stretch_pose(x: &Iso3, s: &Vec3) -> Iso3 {
    let mut y = *x;
    y.translation.vector = stretch(&x.translation.vector, s);
    y
}

/// Scale the skeleton spec by per-segment stretch factors.
fn scale_spec(spec: &SkeletonSpec, factor: &HashMap<String, Vec3>) -> SkeletonSpec {
    let one = Vec3::new(1.0, 1.0, 1.0);
    let f = |name: &str| factor.get(name).copied().unwrap_or(one);
    let mut out = spec.clone();
    for seg in &mut out.segments {
        seg.mass = seg.mass.scaled(&f(&seg.name));
    }
    for j in &mut out.joints {
        let sp = f(&j.parent);
        let sc = f(&j.child);
        j.frame_in_parent = stretch_pose(&j.frame_in_parent, &sp);
        j.frame_in_child = stretch_pose(&j.frame_in_child, &sc);
        for ax in &mut j.axes {
            if ax.motion == AxisMotion::Translation {
                // the translation direction is stretched like the parent's frame
                let u = ax.direction.normalize();
                let k = stretch(&u, &sp).norm();
                ax.function = ax.function.scaled(k);
            }
        }
    }
    for l in &mut out.landmarks {
        l.position = stretch(&l.position, &f(&l.segment));
    }
    out
}

/// The model scaled to `subject`. The model must state the subject its
/// geometry describes (`[subject]` in the file).
pub fn scale_model(model: &Model, subject: Subject) -> Result<Model, ModelError> {
    let reference = model.subject.ok_or_else(|| {
        ModelError::Subject(format!(
            "model '{}' does not state the hand size its geometry describes ([subject] hand_length_m, hand_breadth_m), so it cannot be scaled",
            model.name
        ))
    })?;
    let sl = subject.hand_length / reference.hand_length;
    let sb = subject.hand_breadth / reference.hand_breadth;
    let s = Vec3::new(sb, sl, sb);
    let factor: HashMap<String, Vec3> = model
        .skeleton
        .segments
        .iter()
        .map(|seg| (seg.name.clone(), s))
        .collect();
    let mut out = model.clone();
    out.skeleton = scale_spec(&model.skeleton, &factor);
    out.subject = Some(subject);
    // obstacles: origins stretch with their segment, sizes follow HB
    for o in &mut out.obstacles {
        o.frame = stretch_pose(&o.frame, &s);
        o.shape = o.shape.scaled(sb);
        o.hint = o.hint.map(|h| h * sb);
    }
    // path points stretch with their segment; moving components scale
    // their functions with the component's factor; a tendon origin's
    // distance along the finger follows HL
    for m in &mut out.muscles {
        for p in &mut m.points {
            p.position = stretch(&p.position, &s);
            if let PointDefKind::Moving(components) = &mut p.kind {
                for (k, c) in components.iter_mut().enumerate() {
                    if let Some((_, f)) = c {
                        *f = f.scaled(s[k]);
                    }
                }
            }
        }
        if let Some(t) = &mut m.origin_on {
            t.distal_length *= sl;
        }
    }
    // Hill models: optimal fibre and tendon slack lengths keep their share
    // of the muscle-tendon length at the default posture (OpenSim's
    // Muscle::postScale)
    if out.muscles.iter().any(|m| m.hill.is_some()) {
        let before = model.compile()?;
        let after = out.compile()?;
        let length = |c: &crate::model::CompiledModel, m: usize| -> Result<Real, ModelError> {
            let sk = &c.skeleton;
            let poses = sk
                .poses(&sk.default_q())
                .map_err(|e| ModelError::Subject(e.to_string()))?;
            c.muscle_geometry(&poses, m).map(|g| g.length).map_err(|e| {
                ModelError::Subject(format!(
                    "muscle '{}': its length at the default posture is needed to scale its Hill model: {e}",
                    c.muscles[m].name
                ))
            })
        };
        for (i, m) in out.muscles.iter_mut().enumerate() {
            if let Some(h) = &mut m.hill {
                let k = length(&after, i)? / length(&before, i)?;
                h.optimal_fiber_length *= k;
                h.tendon_slack_length *= k;
            }
        }
    }
    // mechanisms relate angles and joint torques: they do not change with size
    Ok(out)
}
