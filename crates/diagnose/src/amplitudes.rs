//! Mechanism amplitudes written into a model's elements.
//!
//! An amplitude multiplies a mechanism's values as the model file gives
//! them (1 = the file's values, 0 = off): what a fit writes
//! ([`crate::addition::write_fitted`]) and what the time series are
//! simulated with ([`crate::series`]).

use crate::diagnose::DiagnoseError;
use crate::predict::{MECHANISMS, library_name};
use digitus_body::MassSpec;
use digitus_math::Real;
use digitus_model::{Mechanism, MechanismKind, Model, MusclePassive};

/// What [`with_amplitudes`] wrote of one mechanism.
#[derive(Clone, Debug)]
pub struct Written {
    /// The mechanism's column in [`MECHANISMS`].
    pub column: usize,
    /// The factor its parameters were multiplied by (none: not written,
    /// or written as a switch).
    pub factor: Option<Real>,
    /// What was written, or why not.
    pub note: String,
}

/// `model` with the amplitudes `a` (per mechanism of [`MECHANISMS`]) of
/// the mechanisms `which` and the slack scale `slack` written in, and per
/// mechanism what was written. An amplitude of 0 switches a mechanism off;
/// otherwise:
///
/// * gravity: every segment's density (or explicit mass and inertia) × a,
///   the gravity mechanisms switched on;
/// * intrinsic_passive: every intrinsic passive mechanism switched on, its
///   stiffnesses × a (spring and limit stiffness, the double exponential's
///   amplitudes k₁ and k₃, the bushing curves); damping as it was;
/// * joint_damping: the joint-damping mechanisms (viscous dampers without
///   stiffness) switched on, their damping × a;
/// * muscle_passive: switched on (added for every Hill muscle if the model
///   has none), its torque scale × a and its muscles' tendon slack lengths
///   × the slack scale;
/// * wrapping: switched on at an amplitude of at least 0.5, off below (a
///   model holds wrapping on or off, not between);
/// * skin_ligaments, lumbrical_origin, segment_scaling: not written (the
///   model file has no skin-web element; the lumbricals' origin is part of
///   their paths; a size error is the specimen's, `digitus scale` applies
///   one).
pub fn with_amplitudes(
    model: &Model,
    a: &[Real],
    slack: Real,
    which: &[usize],
) -> Result<(Model, Vec<Written>), DiagnoseError> {
    let mut out = model.clone();
    let mut notes = Vec::new();
    let kind_of = |k: &MechanismKind| library_name(k);
    for &m in which {
        let a = a[m];
        let on = a != 0.0;
        let name = MECHANISMS[m];
        let mut factor = None;
        let note = match name {
            "gravity" => {
                if on {
                    for s in &mut out.skeleton.segments {
                        scale_mass(&mut s.mass, a);
                    }
                }
                let mut any = false;
                for x in &mut out.mechanisms {
                    if kind_of(&x.kind) == Some("gravity") {
                        x.enabled = on;
                        any = true;
                    }
                }
                if !any && on {
                    out.mechanisms.push(Mechanism {
                        name: "gravity".into(),
                        enabled: true,
                        kind: MechanismKind::Gravity(digitus_model::Gravity::Forearm(
                            digitus_model::ForearmOrientation::Pronated,
                        )),
                    });
                }
                factor = Some(a);
                if on {
                    format!("segment densities and masses × {a:.4}; gravity on")
                } else {
                    "gravity off".into()
                }
            }
            "intrinsic_passive" | "joint_damping" => {
                let mut n = 0;
                for x in &mut out.mechanisms {
                    if kind_of(&x.kind) == Some(name) {
                        x.enabled = on;
                        if name == "joint_damping" {
                            scale_damping(&mut x.kind, a);
                        } else {
                            scale_stiffness(&mut x.kind, a);
                        }
                        n += 1;
                    }
                }
                factor = Some(a);
                let what = if name == "joint_damping" {
                    format!("damping of {n} joint-damping")
                } else {
                    format!("stiffness of {n} intrinsic passive")
                };
                if on {
                    format!("{what} mechanisms × {a:.4}; switched on")
                } else {
                    format!("{n} {name} mechanisms switched off")
                }
            }
            "muscle_passive" => {
                let mut listed: Option<Vec<String>> = None;
                let mut any = false;
                for x in &mut out.mechanisms {
                    if let MechanismKind::MusclePassive(p) = &x.kind
                        && p.length_dependent
                    {
                        x.enabled = on;
                        any = true;
                        if !p.muscles.is_empty() {
                            listed.get_or_insert_with(Vec::new).extend(p.muscles.clone());
                        } else {
                            listed = None;
                            break;
                        }
                    }
                }
                if !any && on {
                    out.mechanisms.push(Mechanism {
                        name: "muscle_passive".into(),
                        enabled: true,
                        kind: MechanismKind::MusclePassive(MusclePassive::all_muscles()),
                    });
                }
                let mut n = 0;
                for x in &mut out.mechanisms {
                    if let MechanismKind::MusclePassive(p) = &mut x.kind
                        && p.length_dependent
                    {
                        p.scale *= a;
                    }
                }
                for mu in &mut out.muscles {
                    let chosen = listed.as_ref().is_none_or(|l| l.contains(&mu.name));
                    if let (true, Some(h)) = (chosen, &mut mu.hill) {
                        h.tendon_slack_length *= slack;
                        n += 1;
                    }
                }
                if n == 0 {
                    return Err(DiagnoseError::Data(
                        "muscle_passive: the model has no muscle with a Hill model to write it to"
                            .into(),
                    ));
                }
                factor = Some(a);
                format!(
                    "torque scale × {a:.4} and tendon slack lengths × {slack:.4} of {n} muscles; switched {}",
                    if on { "on" } else { "off" }
                )
            }
            "wrapping" => {
                let on = a >= 0.5;
                for x in &mut out.mechanisms {
                    if kind_of(&x.kind) == Some("wrapping") {
                        x.enabled = on;
                    }
                }
                format!(
                    "wrapping switched {} (a model holds it on or off, not at {a:.3})",
                    if on { "on" } else { "off" }
                )
            }
            "skin_ligaments" => {
                "not written: the model file has no skin-web element (the fitted stiffness is reported only)".into()
            }
            "lumbrical_origin" => {
                "not written: the lumbricals' origin on the FDP tendon is part of their paths (the fitted blend is reported only)".into()
            }
            "segment_scaling" => {
                "not written: a size error is the specimen's; `digitus scale` scales a model to a hand size".into()
            }
            other => format!("not written: no model element for '{other}'"),
        };
        notes.push(Written {
            column: m,
            factor,
            note,
        });
    }
    Ok((out, notes))
}

/// Mass properties × k: density for the shapes, mass and inertia for an
/// explicit one (the centre of mass unchanged).
fn scale_mass(mass: &mut MassSpec, k: Real) {
    match mass {
        MassSpec::None => {}
        MassSpec::Explicit(p) => {
            p.mass *= k;
            p.inertia *= k;
        }
        MassSpec::Frustum { density, .. } | MassSpec::Cuboid { density, .. } => *density *= k,
    }
}

/// The viscous part of a joint mechanism × k.
fn scale_damping(kind: &mut MechanismKind, k: Real) {
    if let MechanismKind::JointViscoelastic(springs) = kind {
        for s in springs {
            s.damping *= k;
        }
    }
}

/// The elastic part of an intrinsic passive mechanism × k.
fn scale_stiffness(kind: &mut MechanismKind, k: Real) {
    match kind {
        MechanismKind::JointViscoelastic(springs) => {
            for s in springs {
                s.stiffness *= k;
            }
        }
        MechanismKind::CoordinateLimit(limits) => {
            for l in limits {
                l.stiffness = l.stiffness.map(|s| s * k);
            }
        }
        MechanismKind::JointExponential(joints) => {
            for j in joints {
                j.extension[0] *= k;
                j.flexion[0] *= k;
            }
        }
        MechanismKind::Bushing(bushings) => {
            for b in bushings {
                for f in b.moment.iter_mut().chain(b.force.iter_mut()).flatten() {
                    *f = f.scaled(k);
                }
            }
        }
        _ => {}
    }
}
