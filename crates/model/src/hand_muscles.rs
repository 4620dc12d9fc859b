//! The default hand's muscles: paths built from joint crossings, Hill
//! parameters from ARMS 4.3.
//!
//! # Paths
//! Every muscle is an origin, a sequence of joint crossings and an
//! insertion (a lumbrical's origin is a material point of the FDP tendon).
//! At a crossing of joint J the tendon passes two via points at (x, ±a, z)
//! in the joint frame, a proximal and distal of the joint centre (`x` from
//! the flexion axis, volar positive; `z` across it, radial positive; a from
//! [`via_distance`]), and a cylinder of radius |x| on the flexion axis on
//! its side. Bending the joint towards the tendon's side (a flexor in
//! flexion) lets it bowstring between the via points: the moment arm grows
//! from |x| as the chord moves away from the axis (Landsmeer's model II).
//! Bending it away (an extensor in flexion, over the joint head; a flexor
//! in hyperextension, on the volar plate) wraps it over the cylinder: the
//! moment arm is |x| (model III). The abduction (deviation) moment arm
//! about the floating axis is about `z`. The mean moment arm of
//! each crossing over its coordinate's range is set, to 1e-3 mm, by the
//! crossing's (x, z), calibrated by `cargo run --release --example
//! design_hand_paths` (which also derives the targets: see models/README.md).
//! The long flexors' wrist crossing wraps the volar carpus, an ellipsoid,
//! instead of a cylinder (`joint_head`).
//!
//! # The extensor mechanism
//! Distal to the MCP the extensors (EDC2, EIP) run in the central slip over
//! the PIP and in the terminal tendon over the DIP; the lumbrical and the
//! palmar interosseous join the lateral bands, which run along the sides
//! of the proximal phalanx and pass dorsal to the PIP and DIP axes to the
//! terminal tendon. So the intrinsics extend the PIP and DIP as the
//! cadavers show (An et al. 1983), which models without an extensor
//! mechanism (AnyBody, seed 003; ARMS 4.3; MyoHand) cannot. The first
//! dorsal interosseous inserts on the proximal phalanx.
//!
//! # Hill parameters
//! Maximum isometric force, optimal fibre length, pennation and tendon
//! slack length from the ARMS hand-wrist model 4.3 (McFarland et al. 2022,
//! after Saul et al. 2015 and the architecture of Lieber et al. 1990,
//! 1992, and Jacobson et al. 1992), Millard 2012 curves with OpenSim's
//! defaults and fibre damping 0.1 (seed 002). Optimal fibre and tendon
//! slack lengths are scaled by the ratio of digitus' muscle-tendon length
//! to ARMS's at the neutral posture (as scaling a model does), so that each
//! fibre works at the same normalised length. The first dorsal
//! interosseous combines ARMS's two heads (forces summed, lengths
//! force-weighted).

use crate::mechanism::MusclePassive;
use crate::model::Model;
use crate::muscle::{MuscleDef, ObstacleDef, PointDef, PointDefKind, TendonOrigin};
use digitus_math::{Iso3, Real, Vec3};
use digitus_muscle::{Activation, HillModel, Millard2012, MuscleTendon};
use digitus_path::Shape;

/// One joint crossing: the joint, and the tendon's offsets there in the
/// joint frame [mm]: `flex` from the flexion axis (volar positive), `lateral`
/// across it (radial positive).
#[derive(Clone, Debug, PartialEq)]
pub struct Crossing {
    /// Joint name (`wrist`, `mcp2`, `pip2`, `dip2`).
    pub joint: &'static str,
    /// Offset from the flexion axis, volar positive [mm].
    pub flex_mm: Real,
    /// Offset across the flexion axis, radial positive [mm].
    pub lateral_mm: Real,
}

/// Hill parameters of a muscle: ARMS 4.3's, or those scaled from them in
/// [`HILL`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmsHill {
    /// F₀ [N].
    pub max_isometric_force: Real,
    /// l₀ᴹ [m].
    pub optimal_fiber_length: Real,
    /// lₛᵀ [m].
    pub tendon_slack_length: Real,
    /// α₀ [rad].
    pub pennation: Real,
}

/// A muscle of the default hand.
#[derive(Clone, Debug, PartialEq)]
pub struct MuscleDesign {
    /// digitus name.
    pub name: &'static str,
    /// The ARMS 4.3 muscle(s) its parameters come from.
    pub arms: &'static [&'static str],
    /// Origin: segment and position [mm] (or, with `origin_on`, the
    /// segment whose side the origin lies on).
    pub origin: (&'static str, [Real; 3]),
    /// Origin on a host tendon: host and the host's path length from the
    /// origin to its insertion [mm].
    pub origin_on: Option<(&'static str, Real)>,
    /// Points between crossings: (after crossing k, segment, position [mm]).
    pub extra: &'static [(usize, &'static str, [Real; 3])],
    /// Joint crossings in path order.
    pub crossings: Vec<Crossing>,
    /// Insertion: segment and position [mm].
    pub insertion: (&'static str, [Real; 3]),
    /// Hill parameters (`None`: unknown, an error when the muscle is added).
    pub hill: Option<ArmsHill>,
}

/// Distance a [m] of a crossing's via points from the joint centre along
/// the bone, for a tendon at (x, ·, z) crossing a joint whose flexion
/// coordinate spans `flex` (and, at a universal joint, whose second
/// coordinate spans `lateral`). Bending towards the tendon's side by q
/// turns the distal via point towards the proximal one; they would pass
/// each other (the tendon then lengthening as the joint bends on) at
/// q = 2 atan(a/|x|): so a ≥ |x| tan((q_t + 10°)/2), q_t the range's
/// extreme on that side. (Bending away wraps the tendon over the cylinder,
/// its side held by the cylinder's side hint however far it turns.) At a
/// universal joint the second rotation towards the tendon's side (up to φ)
/// carries the distal via point proximally by up to |z| sin φ: a also
/// exceeds 1.2 |z| tan(φ/2). At least 1.2 |x|, so that the tendon meets
/// the cylinder soon after the joint leaves its straight position.
fn via_distance(x: Real, z: Real, flex: [Real; 2], lateral: Option<[Real; 2]>) -> Real {
    let toward = if x > 0.0 { flex[1] } else { -flex[0] };
    let bend = x.abs() * (0.5 * (toward.max(0.0) + 10f64.to_radians())).tan();
    let turn = lateral.map_or(0.0, |r| {
        // radial (positive) rotation brings a radial tendon's ends together
        let phi = if z > 0.0 { r[1].abs() } else { r[0].abs() };
        1.2 * z.abs() * (0.5 * phi).tan()
    });
    bend.max(turn).max(1.2 * x.abs())
}

/// Half length of the crossings' cylinders [m]: wider than any tendon's
/// lateral offset plus its sideways travel.
const CYLINDER_HALF_LENGTH: Real = 0.05;

/// Half width of the volar carpus under the carpal tunnel, the ellipsoid's
/// semi-axis along the flexion axis [m]: MoBL-ARMS 4.1's FDS and FDP
/// wrist ellipsoids (Saul et al. 2015) have 25 mm.
const CARPAL_HALF_WIDTH: Real = 0.025;

/// The long flexors of the fingers and thumb.
fn long_flexor(muscle: &str) -> bool {
    ["FDS", "FDP", "FPL"].iter().any(|p| muscle.starts_with(p))
}

/// The joint head a crossing's tendon wraps when the joint bends away from
/// it, in the joint frame: the volar carpus for the long flexors at the
/// wrist (an ellipsoid, as MoBL-ARMS 4.1 has), otherwise the joint's head
/// as a cylinder on the flexion axis (Landsmeer's model III).
fn joint_head(muscle: &str, joint: &str, x: Real) -> Shape {
    if joint == "wrist" && long_flexor(muscle) {
        Shape::Ellipsoid {
            semi_axes: Vec3::new(x.abs(), x.abs(), CARPAL_HALF_WIDTH),
        }
    } else {
        // a capsule as wide as the joint (the tendon never reaches its caps)
        Shape::Cylinder {
            radius: x.abs(),
            half_length: Some(CYLINDER_HALF_LENGTH),
        }
    }
}

fn mm(v: [Real; 3]) -> Vec3 {
    Vec3::new(v[0], v[1], v[2]) * 1e-3
}

fn fixed(segment: &str, position: Vec3) -> PointDef {
    PointDef {
        segment: segment.into(),
        position,
        kind: PointDefKind::Fixed,
    }
}

/// The muscles' paths and obstacles, and the `muscle_passive` mechanism's
/// muscle list, added to a model that has the default hand's skeleton.
pub fn add_muscles(model: &mut Model, designs: &[MuscleDesign]) -> Result<(), String> {
    for d in designs {
        let mut points = vec![fixed(d.origin.0, mm(d.origin.1))];
        let mut wraps = Vec::new();
        for (k, c) in d.crossings.iter().enumerate() {
            let joint = model
                .skeleton
                .joints
                .iter()
                .find(|j| j.name == c.joint)
                .ok_or_else(|| format!("muscle '{}': no joint '{}'", d.name, c.joint))?;
            let (x, z) = (c.flex_mm * 1e-3, c.lateral_mm * 1e-3);
            let range = |axis: usize| {
                joint
                    .axes
                    .get(axis)
                    .and_then(|ax| {
                        model
                            .skeleton
                            .coordinates
                            .iter()
                            .find(|k| k.name == ax.coordinate)
                    })
                    .map(|k| k.range)
            };
            let flex_range = range(0).unwrap_or([0.0, 0.0]);
            let a = via_distance(x, z, flex_range, range(1));
            if x.abs() < 1e-4 {
                return Err(format!(
                    "muscle '{}' at '{}': the offset from the flexion axis must be at least 0.1 mm",
                    d.name, c.joint
                ));
            }
            let frame: Iso3 = joint.frame_in_parent;
            points.push(fixed(
                &joint.parent,
                frame.transform_point(&Vec3::new(x, a, z).into()).coords,
            ));
            let obstacle = format!("{}_{}", d.name, c.joint);
            wraps.push((obstacle.clone(), points.len() - 1));
            model.obstacles.push(ObstacleDef {
                name: obstacle,
                segment: joint.parent.clone(),
                frame,
                shape: joint_head(d.name, c.joint, x),
                hint: Some(Vec3::new(x.signum() * 0.01, 0.0, 0.0)),
                skip_when_end_inside: false,
            });
            points.push(fixed(&joint.child, Vec3::new(x, -a, z)));
            for (after, segment, p) in d.extra {
                if *after == k {
                    points.push(fixed(segment, mm(*p)));
                }
            }
        }
        points.push(fixed(d.insertion.0, mm(d.insertion.1)));
        let h = d.hill.as_ref().ok_or_else(|| {
            format!(
                "muscle '{}': no Hill parameters (not in HILL, and ARMS 4.3 has none of {:?})",
                d.name, d.arms
            )
        })?;
        model.muscles.push(MuscleDef {
            name: d.name.into(),
            points,
            wraps,
            origin_on: d.origin_on.map(|(host, distal)| TendonOrigin {
                muscle: host.into(),
                distal_length: distal * 1e-3,
            }),
            hill: Some(MuscleTendon {
                max_isometric_force: h.max_isometric_force,
                optimal_fiber_length: h.optimal_fiber_length,
                tendon_slack_length: h.tendon_slack_length,
                pennation_at_optimal: h.pennation,
                max_contraction_velocity: 10.0,
                activation: Activation::default(),
                model: HillModel::Millard2012(Millard2012::default()),
            }),
        });
    }
    Ok(())
}

/// The `muscle_passive` mechanism of the default hand (off by default):
/// every muscle's passive force through its moment arms.
pub fn muscle_passive() -> MusclePassive {
    MusclePassive {
        muscles: Vec::new(),
        length_dependent: true,
        reference: vec![("wrist_dev".into(), 0.0), ("wrist_flex".into(), 0.0)],
        scale: 1.0,
    }
}

/// Calibrated crossing offsets (muscle, joint, flex [mm], lateral [mm]),
/// written by `cargo run --release --example design_hand_paths`; a
/// crossing not listed keeps its initial offsets of [`designs`].
pub const CALIBRATED: &[(&str, &str, Real, Real)] = &[
    ("FDS2", "wrist", 11.6276, 4.3336),
    ("FDS2", "mcp2", 9.1451, -0.2256),
    ("FDS2", "pip2", 4.9145, 0.0000),
    ("FDP2", "wrist", 10.1188, 4.3910),
    ("FDP2", "mcp2", 8.1757, 0.6462),
    ("FDP2", "pip2", 5.4120, 0.0000),
    ("FDP2", "dip2", 3.2062, 0.0000),
    ("EDC2", "wrist", -13.6139, 2.9719),
    ("EDC2", "mcp2", -7.9900, 0.1955),
    ("EDC2", "pip2", -3.1003, 0.0000),
    ("EDC2", "dip2", -2.1425, 0.0000),
    ("EIP", "wrist", -9.8077, 1.7130),
    ("EIP", "mcp2", -7.1760, -1.1717),
    ("EIP", "pip2", -2.7042, 0.0000),
    ("EIP", "dip2", -1.8688, 0.0000),
    ("LU2", "mcp2", 6.4772, 4.5858),
    ("LU2", "pip2", -1.2557, 4.0000),
    ("LU2", "dip2", -0.8678, 0.0000),
    ("RI2", "mcp2", 2.4752, 6.3655),
    ("UI2", "mcp2", 5.3577, -5.8934),
    ("UI2", "pip2", -2.4434, -4.0000),
    ("UI2", "dip2", -1.6885, 0.0000),
    ("FDS3", "wrist", 12.0148, 2.7517),
    ("FDS3", "mcp3", 8.9408, 0.2177),
    ("FDS3", "pip3", 6.6059, 0.0000),
    ("FDP3", "wrist", 10.1415, 0.3907),
    ("FDP3", "mcp3", 7.7808, 0.1721),
    ("FDP3", "pip3", 6.0974, 0.0000),
    ("FDP3", "dip3", 4.2741, 0.0000),
    ("EDC3", "wrist", -13.5649, -1.7599),
    ("EDC3", "mcp3", -5.8445, -0.7092),
    ("EDC3", "pip3", -3.1475, 0.0000),
    ("EDC3", "dip3", -2.1752, 0.0000),
    ("LU3", "mcp3", 6.2692, 5.6864),
    ("LU3", "pip3", -1.2748, 4.0000),
    ("LU3", "dip3", -0.8810, 0.0000),
    ("RI3", "mcp3", 1.3539, 7.0805),
    ("RI3", "pip3", -2.4806, 4.0000),
    ("RI3", "dip3", -1.7143, 0.0000),
    ("UI3", "mcp3", 1.2488, -6.1956),
    ("UI3", "pip3", -2.4806, -4.0000),
    ("UI3", "dip3", -1.7143, 0.0000),
    ("FDS4", "wrist", 12.1549, -2.8914),
    ("FDS4", "mcp4", 8.4284, -0.0967),
    ("FDS4", "pip4", 3.1747, 0.0000),
    ("FDP4", "wrist", 10.4303, -1.6966),
    ("FDP4", "mcp4", 7.8231, -0.6817),
    ("FDP4", "pip4", 4.4794, 0.0000),
    ("FDP4", "dip4", 3.0455, 0.0000),
    ("EDC4", "wrist", -12.5649, -9.2047),
    ("EDC4", "mcp4", -4.3230, 1.3938),
    ("EDC4", "pip4", -2.9429, 0.0000),
    ("EDC4", "dip4", -2.0338, 0.0000),
    ("LU4", "mcp4", 7.6019, 3.9353),
    ("LU4", "pip4", -1.1920, 4.0000),
    ("LU4", "dip4", -0.8237, 0.0000),
    ("RI4", "mcp4", 3.0898, 6.1161),
    ("RI4", "pip4", -2.3193, 4.0000),
    ("RI4", "dip4", -1.6028, 0.0000),
    ("UI4", "mcp4", 1.8588, -5.6585),
    ("UI4", "pip4", -2.3193, -4.0000),
    ("UI4", "dip4", -1.6028, 0.0000),
    ("FDS5", "wrist", 12.4048, -4.2847),
    ("FDS5", "mcp5", 6.8744, -1.6617),
    ("FDS5", "pip5", 4.9682, 0.0000),
    ("FDP5", "wrist", 10.7525, -3.1762),
    ("FDP5", "mcp5", 5.4173, -1.4290),
    ("FDP5", "pip5", 4.9130, 0.0000),
    ("FDP5", "dip5", 3.5811, 0.0000),
    ("EDC5", "wrist", -9.6519, -10.7436),
    ("EDC5", "mcp5", -5.6751, 0.9532),
    ("EDC5", "pip5", -2.5967, 0.0000),
    ("EDC5", "dip5", -1.7945, 0.0000),
    ("LU5", "mcp5", 6.2822, 3.7938),
    ("LU5", "pip5", -1.0517, 4.0000),
    ("LU5", "dip5", -0.7268, 0.0000),
    ("RI5", "mcp5", 1.7542, 6.1299),
    ("RI5", "pip5", -2.0465, 4.0000),
    ("RI5", "dip5", -1.4143, 0.0000),
    ("UI5", "mcp5", 5.1103, -4.5057),
    ("EDM", "wrist", -6.6055, -12.0012),
    ("EDM", "mcp5", -5.5318, -0.1384),
    ("EDM", "pip5", -2.5967, 0.0000),
    ("EDM", "dip5", -1.7945, 0.0000),
    ("FDM", "mcp5", 5.1103, -4.5057),
    ("FPL", "wrist", 15.5079, 11.1113),
    ("FPL", "cmc1", 15.6269, -0.0177),
    ("FPL", "mcp1", 10.0802, 0.0000),
    ("FPL", "ip1", 6.6153, 0.0000),
    ("EPL", "wrist", -4.7003, 9.3954),
    ("EPL", "cmc1", -4.3509, -8.8362),
    ("EPL", "mcp1", -8.3486, 0.0000),
    ("EPL", "ip1", -4.4366, 0.0000),
    ("EPB", "wrist", 2.6268, 22.2224),
    ("EPB", "cmc1", -12.2634, 2.8884),
    ("EPB", "mcp1", -8.2672, 0.0000),
    ("APL", "wrist", 11.4137, 22.2788),
    ("APL", "cmc1", -1.9343, 6.2237),
    ("FPB", "cmc1", 8.0553, -1.7197),
    ("FPB", "mcp1", 4.6116, 3.0000),
    ("APB", "cmc1", -0.5636, 5.8740),
    ("APB", "mcp1", -2.3336, 6.0000),
    ("OP", "cmc1", 3.7586, 1.2192),
    ("ADPt", "cmc1", 9.5204, -6.9583),
    ("ADPt", "mcp1", 6.5150, -8.0000),
    ("ADPo", "cmc1", 8.0887, -4.9619),
    ("ADPo", "mcp1", 6.6616, -8.0000),
    ("ECRL", "wrist", -8.9968, 18.3173),
    ("ECRB", "wrist", -11.5080, 10.3879),
    ("ECU", "wrist", -3.5090, -22.6194),
    ("FCR", "wrist", 12.5096, 8.9699),
    ("FCU", "wrist", 12.8861, -17.7964),
    ("PL", "wrist", 18.2958, 7.2847),
];

/// Hill parameters (muscle, F₀ [N], l₀ᴹ [m], lₛᵀ [m], α₀ [rad]) with the
/// lengths scaled to digitus' paths, written by the same example.
pub const HILL: &[(&str, Real, Real, Real, Real)] = &[
    ("FDS2", 162.5000, 0.088782, 0.294675, 0.104720), // ARMS FDSI x 1.0633
    ("FDP2", 197.3000, 0.067325, 0.275263, 0.122173), // ARMS FDPI x 0.8989
    ("EDC2", 48.8000, 0.068409, 0.340658, 0.052360),  // ARMS EDCI x 0.9773
    ("EIP", 47.3000, 0.058768, 0.190671, 0.104720),   // ARMS EIP x 0.9978
    ("LU2", 5.5900, 0.092094, 0.001602, 0.020944),    // ARMS LUMI x 1.3545
    ("RI2", 76.2100, 0.021111, 0.031005, 0.160570),   // ARMS 1stDI_MC1+1stDI_MC2 x 0.8203
    ("UI2", 38.1000, 0.067619, 0.043814, 0.109956),   // ARMS 1stPI x 2.2039
    ("FDS3", 258.8000, 0.080316, 0.309233, 0.122173), // ARMS FDSM x 1.0723
    ("FDP3", 212.4000, 0.076955, 0.272085, 0.104720), // ARMS FDPM x 0.9216
    ("EDC3", 94.4000, 0.070987, 0.335681, 0.052360),  // ARMS EDCM x 0.9805
    ("LU3", 4.0600, 0.099882, 0.003710, 0.027925),    // ARMS LUMM x 1.4664
    ("RI3", 68.1000, 0.065853, 0.050272, 0.143117),   // ARMS 2ndDI x 2.1378
    ("UI3", 48.3000, 0.065521, 0.050984, 0.171042),   // ARMS 3rdDI x 2.0693
    ("FDS4", 171.2000, 0.072573, 0.309074, 0.069813), // ARMS FDSR x 0.9860
    ("FDP4", 172.9000, 0.073116, 0.267773, 0.122173), // ARMS FDPR x 0.9162
    ("EDC4", 109.2000, 0.061509, 0.335486, 0.052360), // ARMS EDCR x 0.9826
    ("LU4", 4.0600, 0.099072, 0.001063, 0.019199),    // ARMS LUMR x 1.4364
    ("RI4", 33.0000, 0.066958, 0.038873, 0.134390),   // ARMS 2ndPI x 2.0984
    ("UI4", 46.2300, 0.060117, 0.045570, 0.164061),   // ARMS 4thDI x 1.8986
    ("FDS5", 75.3000, 0.051439, 0.320752, 0.087266),  // ARMS FDSL x 0.9988
    ("FDP5", 236.8000, 0.066171, 0.259077, 0.139626), // ARMS FDPL x 0.8835
    ("EDC5", 39.4000, 0.062325, 0.316180, 0.034907),  // ARMS EDCL x 0.9588
    ("LU5", 3.0500, 0.083803, 0.000606, 0.012217),    // ARMS LUML x 1.3630
    ("RI5", 31.0000, 0.054241, 0.032031, 0.143117),   // ARMS 3rdPI x 1.8727
    ("UI5", 45.2000, 0.061107, 0.009287, 0.068068),   // ARMS ADM x 1.0777
    ("EDM", 72.4000, 0.063992, 0.313569, 0.052360),   // ARMS EDM x 0.9480
    ("FDM", 27.4000, 0.054901, 0.007027, 0.062832),   // ARMS FDM x 1.1018
    ("FPL", 201.0000, 0.068052, 0.242865, 0.122173),  // ARMS FPL x 1.2328
    ("EPL", 88.3000, 0.041777, 0.178327, 0.104720),   // ARMS EPL x 0.7737
    ("EPB", 46.0000, 0.070234, 0.120179, 0.122173),   // ARMS EPB x 1.0405
    ("APL", 116.7000, 0.058739, 0.106686, 0.139626),  // ARMS APL x 0.8238
    ("FPB", 33.5300, 0.068645, 0.009165, 0.108210),   // ARMS FPB x 1.3486
    ("APB", 34.5400, 0.038598, 0.018407, 0.080285),   // ARMS APB x 0.7553
    ("OP", 51.8200, 0.039683, 0.002312, 0.085521),    // ARMS OPP x 0.9102
    ("ADPt", 59.9440, 0.072128, 0.039988, 0.301942),  // ARMS ADPt x 1.7297
    ("ADPo", 102.1080, 0.040041, 0.043589, 0.301942), // ARMS ADPo x 1.1515
    ("ECRL", 337.3000, 0.083566, 0.251730, 0.000000), // ARMS ECRL x 1.0317
    ("ECRB", 252.5000, 0.059878, 0.227537, 0.157080), // ARMS ECRB x 1.0236
    ("ECU", 192.9000, 0.059133, 0.217232, 0.069813),  // ARMS ECU x 0.9507
    ("FCR", 407.9000, 0.061047, 0.237187, 0.052360),  // ARMS FCR x 0.9721
    ("FCU", 479.8000, 0.048943, 0.254812, 0.209440),  // ARMS FCU x 0.9616
    ("PL", 101.0000, 0.058739, 0.248028, 0.069813),   // ARMS PL x 0.9207
];

fn crossing(muscle: &str, joint: &'static str, flex_mm: Real, lateral_mm: Real) -> Crossing {
    let (flex_mm, lateral_mm) = CALIBRATED
        .iter()
        .find(|(m, j, _, _)| *m == muscle && *j == joint)
        .map_or((flex_mm, lateral_mm), |(_, _, x, z)| (*x, *z));
    Crossing {
        joint,
        flex_mm,
        lateral_mm,
    }
}

/// ARMS 4.3's Hill parameters (McFarland et al. 2022) of the muscles the
/// default hand takes them from: (ARMS name, F₀ [N], l₀ᴹ [m], lₛᵀ [m],
/// α₀ [rad]).
pub const ARMS_HILL: &[(&str, Real, Real, Real, Real)] = &[
    ("FDSI", 162.5, 0.0835, 0.277144648, 0.10471976),
    ("FDPI", 197.3, 0.0749, 0.306233827, 0.12217305),
    ("EDCI", 48.8, 0.0700, 0.34858342, 0.05235988),
    ("EIP", 47.3, 0.0589, 0.1911, 0.10471976),
    ("LUMI", 5.59, 0.067990909, 0.001182965, 0.020943951),
    ("1stDI_MC1", 60.7, 0.022370114, 0.0417197, 0.160570291),
    ("1stDI_MC2", 15.51, 0.038904545, 0.022443526, 0.160570291),
    ("1stPI", 38.1, 0.030681818, 0.01988032, 0.109955743),
    ("FDSM", 258.8, 0.0749, 0.288379277, 0.12217305),
    ("FDSR", 171.2, 0.0736, 0.313447034, 0.06981317),
    ("FDSL", 75.3, 0.0515, 0.321134775, 0.08726646),
    ("FDPM", 212.4, 0.0835, 0.295225965, 0.10471976),
    ("FDPR", 172.9, 0.0798, 0.292249581, 0.12217305),
    ("FDPL", 236.8, 0.0749, 0.29325278, 0.13962634),
    ("EDCM", 94.4, 0.0724, 0.342362993, 0.05235988),
    ("EDCR", 109.2, 0.0626, 0.341437552, 0.05235988),
    ("EDCL", 39.4, 0.065, 0.329752755, 0.03490659),
    ("EDM", 72.4, 0.0675, 0.330756541, 0.05235988),
    ("LUMM", 4.06, 0.068113636, 0.00253032, 0.027925268),
    ("LUMR", 4.06, 0.068972727, 0.000740062, 0.019198622),
    ("LUML", 3.05, 0.061486364, 0.000444845, 0.012217305),
    ("2ndDI", 68.1, 0.030804545, 0.02351616, 0.143116999),
    ("3rdDI", 48.3, 0.031663636, 0.024638241, 0.171042267),
    ("4thDI", 46.23, 0.031663636, 0.024001779, 0.16406095),
    ("2ndPI", 33.0, 0.031909091, 0.018525196, 0.134390352),
    ("3rdPI", 31.0, 0.028963636, 0.017104241, 0.143116999),
    ("ADM", 45.2, 0.0567, 0.008617426, 0.068067841),
    ("FDM", 27.4, 0.049827273, 0.006377202, 0.062831853),
    ("FPL", 201.0, 0.0552, 0.197, 0.12217305),
    ("EPL", 88.3, 0.054, 0.2305, 0.10471976),
    ("EPB", 46.0, 0.0675, 0.1155, 0.122173),
    ("APL", 116.7, 0.0713, 0.1295, 0.1396263),
    ("FPB", 33.53, 0.0509, 0.006795853, 0.10821041),
    ("APB", 34.54, 0.0511, 0.024369215, 0.08028515),
    ("OPP", 51.82, 0.0436, 0.002540121, 0.08552113),
    ("ADPt", 59.944, 0.0417, 0.023118916, 0.30194196),
    ("ADPo", 102.108, 0.034772727, 0.037853304, 0.30194196),
    ("ECRL", 337.3, 0.081, 0.244, 0.0),
    ("ECRB", 252.5, 0.0585, 0.2223, 0.1570796),
    ("ECU", 192.9, 0.0622, 0.2285, 0.0698132),
    ("FCR", 407.9, 0.0628, 0.244, 0.0523599),
    ("FCU", 479.8, 0.0509, 0.265, 0.2094395),
    ("PL", 101.0, 0.0638, 0.2694, 0.06981317),
];

/// ARMS's parameters of `names` combined (one muscle: itself; two heads:
/// forces summed, lengths and pennation force-weighted); an error names a
/// muscle [`ARMS_HILL`] does not have.
pub fn arms_hill(names: &[&str]) -> Result<ArmsHill, String> {
    let rows = names
        .iter()
        .map(|n| {
            ARMS_HILL
                .iter()
                .find(|r| r.0 == *n)
                .ok_or_else(|| format!("no ARMS 4.3 Hill parameters for '{n}'"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let f: Real = rows.iter().map(|r| r.1).sum();
    if rows.is_empty() || f <= 0.0 {
        return Err("no ARMS 4.3 muscle named".into());
    }
    let w = |k: fn(&(&str, Real, Real, Real, Real)) -> Real| -> Real {
        rows.iter().map(|r| r.1 * k(r)).sum::<Real>() / f
    };
    Ok(ArmsHill {
        max_isometric_force: f,
        optimal_fiber_length: w(|r| r.2),
        tendon_slack_length: w(|r| r.3),
        pennation: w(|r| r.4),
    })
}

/// The muscle's parameters from [`HILL`], else ARMS's unscaled (before the
/// design example has run); `None` if neither has them.
fn hill(name: &str, arms: &[&str]) -> Option<ArmsHill> {
    match HILL.iter().find(|r| r.0 == name) {
        Some((_, f, l0, ls, pen)) => Some(ArmsHill {
            max_isometric_force: *f,
            optimal_fiber_length: *l0,
            tendon_slack_length: *ls,
            pennation: *pen,
        }),
        None => arms_hill(arms).ok(),
    }
}

/// The default hand's muscles: the index finger's seven and the six wrist
/// muscles. Positions [mm] in segment frames (X volar, Y proximal, Z
/// radial); origins after the anatomy (humeral epicondyles about 26 cm
/// proximal of the wrist centre, the supracondylar ridge 29 cm, the ulna's
/// shaft for FDP and EIP), insertions on the phalanx or metacarpal bases.
/// The crossings' initial offsets are ARMS 4.3's mean moment arms; the
/// calibrated ones are in [`CALIBRATED`]. The origins' and insertions'
/// exact places (approximate anatomy, not measured) set only the
/// muscle-tendon lengths, and the ratio of those to ARMS's scales the
/// fibre and tendon lengths, so normalised fibre lengths and moment arms do
/// not depend on them; the lumbricals' origins lie on the FDP tendon in the
/// palm, proximal of the MCP crossing (a point on a wrap would be an error).
pub fn designs() -> Vec<MuscleDesign> {
    let d = |name: &'static str,
             arms: &'static [&'static str],
             origin: (&'static str, [Real; 3]),
             crossings: Vec<Crossing>,
             insertion: (&'static str, [Real; 3])| MuscleDesign {
        name,
        arms,
        origin,
        origin_on: None,
        extra: &[],
        crossings,
        insertion,
        hill: hill(name, arms),
    };
    let mut out = vec![
        d(
            "FDS2",
            &["FDSI"],
            ("forearm", [10.0, 260.0, -20.0]),
            vec![
                crossing("FDS2", "wrist", 14.0, 1.0),
                crossing("FDS2", "mcp2", 11.3, -0.2),
                crossing("FDS2", "pip2", 7.2, 0.0),
            ],
            ("middle2", [5.0, -15.0, 0.0]),
        ),
        d(
            "FDP2",
            &["FDPI"],
            ("forearm", [8.0, 200.0, -15.0]),
            vec![
                crossing("FDP2", "wrist", 12.0, 1.0),
                crossing("FDP2", "mcp2", 10.1, 0.6),
                crossing("FDP2", "pip2", 7.9, 0.0),
                crossing("FDP2", "dip2", 4.2, 0.0),
            ],
            ("distal2", [3.5, -8.0, 0.0]),
        ),
        d(
            "EDC2",
            &["EDCI"],
            ("forearm", [-10.0, 260.0, 20.0]),
            vec![
                crossing("EDC2", "wrist", -10.0, 2.0),
                crossing("EDC2", "mcp2", -8.5, 0.2),
                crossing("EDC2", "pip2", -2.8, 0.0),
                crossing("EDC2", "dip2", -2.2, 0.0),
            ],
            ("distal2", [-3.0, -8.0, 0.0]),
        ),
        d(
            "EIP",
            &["EIP"],
            ("forearm", [-8.0, 100.0, -10.0]),
            vec![
                crossing("EIP", "wrist", -10.0, -2.0),
                crossing("EIP", "mcp2", -7.7, -1.2),
                crossing("EIP", "pip2", -2.6, 0.0),
                crossing("EIP", "dip2", -1.9, 0.0),
            ],
            ("distal2", [-3.0, -8.0, 0.0]),
        ),
        MuscleDesign {
            name: "LU2",
            arms: &["LUMI"],
            origin: ("metacarpal2", [6.0, -40.0, 3.0]),
            origin_on: Some(("FDP2", 90.0)),
            extra: &[(0, "proximal2", [0.0, -18.0, 8.0])],
            crossings: vec![
                crossing("LU2", "mcp2", 8.0, 4.6),
                crossing("LU2", "pip2", -1.8, 4.0),
                crossing("LU2", "dip2", -0.7, 0.0),
            ],
            insertion: ("distal2", [-3.0, -8.0, 0.0]),
            hill: hill("LU2", &["LUMI"]),
        },
        d(
            "RI2",
            &["1stDI_MC1", "1stDI_MC2"],
            ("metacarpal2", [0.0, -20.0, 9.0]),
            vec![crossing("RI2", "mcp2", 3.0, 6.4)],
            ("proximal2", [1.0, -8.0, 8.0]),
        ),
        MuscleDesign {
            name: "UI2",
            arms: &["1stPI"],
            origin: ("metacarpal2", [4.0, -20.0, -9.0]),
            origin_on: None,
            extra: &[(0, "proximal2", [0.0, -18.0, -8.0])],
            crossings: vec![
                crossing("UI2", "mcp2", 6.6, -5.9),
                crossing("UI2", "pip2", -2.6, -4.0),
                crossing("UI2", "dip2", -1.6, 0.0),
            ],
            insertion: ("distal2", [-3.0, -8.0, 0.0]),
            hill: hill("UI2", &["1stPI"]),
        },
    ];
    for f in &FINGERS {
        out.extend(finger_muscles(f));
    }
    out.extend(thumb_muscles());
    let wrist = |name: &'static str,
                 arms: &'static [&'static str],
                 origin: [Real; 3],
                 flex: Real,
                 dev: Real,
                 insertion: (&'static str, [Real; 3])| {
        d(
            name,
            arms,
            ("forearm", origin),
            vec![crossing(name, "wrist", flex, dev)],
            insertion,
        )
    };
    out.extend([
        wrist(
            "ECRL",
            &["ECRL"],
            [-5.0, 290.0, 25.0],
            -9.7,
            22.0,
            ("metacarpal2", [-8.0, -4.0, 0.0]),
        ),
        wrist(
            "ECRB",
            &["ECRB"],
            [-8.0, 260.0, 20.0],
            -15.0,
            14.9,
            ("metacarpal3", [-8.0, -4.0, 0.0]),
        ),
        wrist(
            "ECU",
            &["ECU"],
            [-8.0, 260.0, -20.0],
            -5.3,
            -27.7,
            ("metacarpal5", [-6.0, -4.0, -6.0]),
        ),
        wrist(
            "FCR",
            &["FCR"],
            [10.0, 260.0, -15.0],
            15.6,
            5.6,
            ("metacarpal2", [8.0, -4.0, 0.0]),
        ),
        wrist(
            "FCU",
            &["FCU"],
            [8.0, 260.0, -25.0],
            14.2,
            -21.7,
            ("carpals", [10.0, -5.0, -20.0]),
        ),
        wrist(
            "PL",
            &["PL"],
            [10.0, 260.0, -18.0],
            16.0,
            0.5,
            ("carpals", [14.0, -15.0, 0.0]),
        ),
    ]);
    out
}

/// The names of one of fingers 3-5 and its muscles (static, so that designs
/// can name them like the index's), with their ARMS 4.3 counterparts.
struct Finger {
    mcp: &'static str,
    pip: &'static str,
    dip: &'static str,
    metacarpal: &'static str,
    proximal: &'static str,
    middle: &'static str,
    distal: &'static str,
    /// (digitus name, ARMS names) of FDS, FDP, EDC, LU, RI, UI.
    muscles: [(&'static str, &'static [&'static str]); 6],
    /// The lumbrical's origin: its host's path length to its insertion [mm].
    lumbrical_origin_mm: Real,
    /// Radial offset of the tendons at the wrist, relative to the index's [mm].
    wrist_shift_mm: Real,
}

/// Fingers 3-5. The interossei by the side of the finger they act on: the
/// middle finger's second (RI3) and third (UI3) dorsal interossei, the
/// ring's second palmar (RI4) and fourth dorsal (UI4) interossei, the
/// little finger's third palmar interosseous (RI5) and abductor digiti
/// minimi (UI5).
const FINGERS: [Finger; 3] = [
    Finger {
        mcp: "mcp3",
        pip: "pip3",
        dip: "dip3",
        metacarpal: "metacarpal3",
        proximal: "proximal3",
        middle: "middle3",
        distal: "distal3",
        muscles: [
            ("FDS3", &["FDSM"]),
            ("FDP3", &["FDPM"]),
            ("EDC3", &["EDCM"]),
            ("LU3", &["LUMM"]),
            ("RI3", &["2ndDI"]),
            ("UI3", &["3rdDI"]),
        ],
        lumbrical_origin_mm: 100.0,
        wrist_shift_mm: -4.0,
    },
    Finger {
        mcp: "mcp4",
        pip: "pip4",
        dip: "dip4",
        metacarpal: "metacarpal4",
        proximal: "proximal4",
        middle: "middle4",
        distal: "distal4",
        muscles: [
            ("FDS4", &["FDSR"]),
            ("FDP4", &["FDPR"]),
            ("EDC4", &["EDCR"]),
            ("LU4", &["LUMR"]),
            ("RI4", &["2ndPI"]),
            ("UI4", &["4thDI"]),
        ],
        lumbrical_origin_mm: 95.0,
        wrist_shift_mm: -8.0,
    },
    Finger {
        mcp: "mcp5",
        pip: "pip5",
        dip: "dip5",
        metacarpal: "metacarpal5",
        proximal: "proximal5",
        middle: "middle5",
        distal: "distal5",
        muscles: [
            ("FDS5", &["FDSL"]),
            ("FDP5", &["FDPL"]),
            ("EDC5", &["EDCL"]),
            ("LU5", &["LUML"]),
            ("RI5", &["3rdPI"]),
            ("UI5", &["ADM"]),
        ],
        lumbrical_origin_mm: 80.0,
        wrist_shift_mm: -12.0,
    },
];

/// A finger's muscles by analogy with the index: the extrinsic flexors and
/// extensor from the forearm over the wrist, MCP, PIP (and DIP), the
/// lumbrical from the FDP tendon, the interossei from the metacarpal shafts
/// into the lateral bands (the little finger's abductor from the pisiform
/// to the proximal phalanx), and for the little finger EDM and FDM.
fn finger_muscles(f: &Finger) -> Vec<MuscleDesign> {
    let [fds, fdp, edc, lu, ri, ui] = f.muscles;
    let w = f.wrist_shift_mm;
    let simple = |(name, arms): (&'static str, &'static [&'static str]),
                  origin: (&'static str, [Real; 3]),
                  crossings: Vec<Crossing>,
                  insertion: (&'static str, [Real; 3])| MuscleDesign {
        name,
        arms,
        origin,
        origin_on: None,
        extra: &[],
        crossings,
        insertion,
        hill: hill(name, arms),
    };
    let band = |side: Real| -> &'static [(usize, &'static str, [Real; 3])] {
        // the lateral bands along the side of the proximal phalanx
        match (f.proximal, side > 0.0) {
            ("proximal3", true) => &[(0, "proximal3", [0.0, -18.0, 8.0])],
            ("proximal3", false) => &[(0, "proximal3", [0.0, -18.0, -8.0])],
            ("proximal4", true) => &[(0, "proximal4", [0.0, -17.0, 8.0])],
            ("proximal4", false) => &[(0, "proximal4", [0.0, -17.0, -8.0])],
            (_, true) => &[(0, "proximal5", [0.0, -14.0, 7.0])],
            (_, false) => &[(0, "proximal5", [0.0, -14.0, -7.0])],
        }
    };
    let mut out = vec![
        simple(
            fds,
            ("forearm", [10.0, 260.0, -20.0 + w]),
            vec![
                crossing(fds.0, "wrist", 14.0, w),
                crossing(fds.0, f.mcp, 11.0, 0.0),
                crossing(fds.0, f.pip, 7.0, 0.0),
            ],
            (f.middle, [5.0, -15.0, 0.0]),
        ),
        simple(
            fdp,
            ("forearm", [8.0, 200.0, -15.0 + w]),
            vec![
                crossing(fdp.0, "wrist", 12.0, w),
                crossing(fdp.0, f.mcp, 10.0, 0.0),
                crossing(fdp.0, f.pip, 7.5, 0.0),
                crossing(fdp.0, f.dip, 4.0, 0.0),
            ],
            (f.distal, [3.5, -8.0, 0.0]),
        ),
        simple(
            edc,
            ("forearm", [-10.0, 260.0, 20.0 + w]),
            vec![
                crossing(edc.0, "wrist", -12.0, w),
                crossing(edc.0, f.mcp, -8.0, 0.0),
                crossing(edc.0, f.pip, -3.0, 0.0),
                crossing(edc.0, f.dip, -2.0, 0.0),
            ],
            (f.distal, [-3.0, -8.0, 0.0]),
        ),
        MuscleDesign {
            name: lu.0,
            arms: lu.1,
            origin: (f.metacarpal, [6.0, -35.0, 3.0]),
            origin_on: Some((fdp.0, f.lumbrical_origin_mm)),
            extra: band(1.0),
            crossings: vec![
                crossing(lu.0, f.mcp, 8.0, 4.0),
                crossing(lu.0, f.pip, -1.3, 4.0),
                crossing(lu.0, f.dip, -0.9, 0.0),
            ],
            insertion: (f.distal, [-3.0, -8.0, 0.0]),
            hill: hill(lu.0, lu.1),
        },
        MuscleDesign {
            name: ri.0,
            arms: ri.1,
            origin: (f.metacarpal, [3.0, -20.0, 9.0]),
            origin_on: None,
            extra: band(1.0),
            crossings: vec![
                crossing(ri.0, f.mcp, 4.0, 5.0),
                crossing(ri.0, f.pip, -2.0, 4.0),
                crossing(ri.0, f.dip, -1.3, 0.0),
            ],
            insertion: (f.distal, [-3.0, -8.0, 0.0]),
            hill: hill(ri.0, ri.1),
        },
    ];
    if ui.0 == "UI5" {
        // the abductor digiti minimi: from the pisiform to the proximal
        // phalanx's ulnar base
        out.push(simple(
            ui,
            ("carpals", [8.0, -8.0, -25.0]),
            vec![crossing(ui.0, f.mcp, 4.0, -6.0)],
            (f.proximal, [1.0, -8.0, -8.0]),
        ));
        out.push(simple(
            ("EDM", &["EDM"]),
            ("forearm", [-10.0, 260.0, 5.0]),
            vec![
                crossing("EDM", "wrist", -10.0, -20.0),
                crossing("EDM", f.mcp, -8.0, -1.0),
                crossing("EDM", f.pip, -3.0, 0.0),
                crossing("EDM", f.dip, -2.0, 0.0),
            ],
            (f.distal, [-3.0, -8.0, 0.0]),
        ));
        out.push(simple(
            ("FDM", &["FDM"]),
            ("carpals", [12.0, -15.0, -20.0]),
            vec![crossing("FDM", f.mcp, 7.0, -3.0)],
            (f.proximal, [4.0, -8.0, -5.0]),
        ));
    } else {
        out.push(MuscleDesign {
            name: ui.0,
            arms: ui.1,
            origin: (f.metacarpal, [3.0, -20.0, -9.0]),
            origin_on: None,
            extra: band(-1.0),
            crossings: vec![
                crossing(ui.0, f.mcp, 4.0, -5.0),
                crossing(ui.0, f.pip, -2.0, -4.0),
                crossing(ui.0, f.dip, -1.3, 0.0),
            ],
            insertion: (f.distal, [-3.0, -8.0, 0.0]),
            hill: hill(ui.0, ui.1),
        });
    }
    out
}

/// The thumb's nine: the extrinsics FPL, EPL, EPB and APL from the forearm
/// over the wrist, the thenar muscles FPB, APB and OP from the trapezium
/// and flexor retinaculum (the carpals), and the adductor's transverse
/// (ADPt, from the third metacarpal) and oblique (ADPo, from the capitate)
/// heads, inserting on the proximal phalanx's ulnar base.
fn thumb_muscles() -> Vec<MuscleDesign> {
    let m = |name: &'static str,
             arms: &'static [&'static str],
             origin: (&'static str, [Real; 3]),
             crossings: Vec<Crossing>,
             insertion: (&'static str, [Real; 3])| MuscleDesign {
        name,
        arms,
        origin,
        origin_on: None,
        extra: &[],
        crossings,
        insertion,
        hill: hill(name, arms),
    };
    vec![
        m(
            "FPL",
            &["FPL"],
            ("forearm", [8.0, 180.0, 10.0]),
            vec![
                crossing("FPL", "wrist", 12.0, 8.0),
                crossing("FPL", "cmc1", 10.0, 0.0),
                crossing("FPL", "mcp1", 9.0, 0.0),
                crossing("FPL", "ip1", 7.0, 0.0),
            ],
            ("distal1", [4.0, -8.0, 0.0]),
        ),
        m(
            "EPL",
            &["EPL"],
            ("forearm", [-8.0, 120.0, -5.0]),
            vec![
                crossing("EPL", "wrist", -8.0, 10.0),
                crossing("EPL", "cmc1", -8.0, 5.0),
                crossing("EPL", "mcp1", -9.0, 0.0),
                crossing("EPL", "ip1", -4.0, 0.0),
            ],
            ("distal1", [-3.0, -8.0, 0.0]),
        ),
        m(
            "EPB",
            &["EPB"],
            ("forearm", [-5.0, 100.0, 15.0]),
            vec![
                crossing("EPB", "wrist", -5.0, 20.0),
                crossing("EPB", "cmc1", -12.0, 0.0),
                crossing("EPB", "mcp1", -9.0, 0.0),
            ],
            ("proximal1", [-4.0, -8.0, 0.0]),
        ),
        m(
            "APL",
            &["APL"],
            ("forearm", [-5.0, 130.0, 15.0]),
            vec![
                crossing("APL", "wrist", -3.0, 22.0),
                crossing("APL", "cmc1", -12.0, 5.0),
            ],
            ("metacarpal1", [-2.0, -8.0, 8.0]),
        ),
        m(
            "FPB",
            &["FPB"],
            ("carpals", [12.0, -15.0, 12.0]),
            vec![
                crossing("FPB", "cmc1", 20.0, 10.0),
                crossing("FPB", "mcp1", 8.0, 3.0),
            ],
            ("proximal1", [3.0, -8.0, 4.0]),
        ),
        m(
            "APB",
            &["APB"],
            ("carpals", [10.0, -12.0, 15.0]),
            vec![
                crossing("APB", "cmc1", 15.0, 15.0),
                crossing("APB", "mcp1", 5.0, 6.0),
            ],
            ("proximal1", [1.0, -8.0, 7.0]),
        ),
        m(
            "OP",
            &["OPP"],
            ("carpals", [12.0, -15.0, 15.0]),
            vec![crossing("OP", "cmc1", 15.0, 5.0)],
            ("metacarpal1", [4.0, -25.0, 6.0]),
        ),
        m(
            "ADPt",
            &["ADPt"],
            ("metacarpal3", [8.0, -30.0, 0.0]),
            vec![
                crossing("ADPt", "cmc1", 25.0, -10.0),
                crossing("ADPt", "mcp1", 2.0, -8.0),
            ],
            ("proximal1", [1.0, -8.0, -7.0]),
        ),
        m(
            "ADPo",
            &["ADPo"],
            ("carpals", [10.0, -18.0, 0.0]),
            vec![
                crossing("ADPo", "cmc1", 25.0, -8.0),
                crossing("ADPo", "mcp1", 1.5, -8.0),
            ],
            ("proximal1", [1.0, -8.0, -7.0]),
        ),
    ]
}
