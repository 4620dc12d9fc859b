//! The default digitus hand: forearm, carpals, five metacarpals and fourteen
//! phalanges of a right hand, built for the reference subject (HL 182 mm,
//! HB 85 mm, the 50th-percentile male of seed 003); other subjects come from
//! [`crate::scale_model`].
//!
//! # Frames
//! Every segment frame follows ISB (Wu et al. 2005) for a right hand: origin
//! at the proximal joint centre, X volar, Y along the long axis pointing
//! proximally, Z radial. The forearm frame (the ground frame) has its origin
//! at the wrist rotation centre.
//!
//! # Sources
//! * Segment lengths: seed 003 (Engelhardt et al. 2020) Table 1, share of HL.
//! * MCP 2-5 and thumb CMC positions: Buchholz, Armstrong & Goldstein 1992,
//!   Table 5 (as transcribed in AnyBody AMMR `HandSeg.any`), coefficients of
//!   HL (proximal-distal) and HB (radial-ulnar) from the wrist centre.
//! * Segment diameters: seed 001 (Table 2) at its palm width 84.1 mm
//!   (Table 3), scaled with HB; palm thickness 30.2 mm and wrist width
//!   62.2 mm from seed 001 Table 3.
//! * Density 1.1 g/cm³: seed 000 (after Dempster 1955).
//! * Coordinate ranges: the ARMS hand-wrist model 4.3 (McFarland et al. 2022).
//! * Passive joint stiffness and damping: means of the in-vivo values of
//!   Tsakonas et al. 2023 (n = 18-23 per finger).
//! * DIP-PIP coupling θ_DIP = ⅔ θ_PIP: Rijpkema & Girard 1991 (the finger
//!   rhythm seed 003 implements after van Zwieten et al. 2015).

use crate::mechanism::{
    ForearmOrientation, Gravity, JointSpringDamper, Mechanism, MechanismKind, Wrapping,
};
use crate::model::Model;
use crate::scale::Subject;
use digitus_body::mass::HAND_DENSITY;
use digitus_body::{
    AxisMotion, AxisSpec, CoordinateSpec, CouplerSpec, JointSpec, LandmarkSpec, MassSpec,
    SegmentSpec, SkeletonSpec,
};
use digitus_math::function::Function;
use digitus_math::{Iso3, Real, Rot3, Vec3, deg, pose};

/// Digit names, thumb first (keys of fingertip outputs).
pub const DIGITS: [&str; 5] = ["thumb", "index", "middle", "ring", "little"];

/// Seed 003 Table 1: segment lengths as a share of hand length,
/// `[distal, middle, proximal, metacarpal]` (the thumb has no middle phalanx).
pub const SEGMENT_SHARE: [[Real; 4]; 5] = [
    [0.1152, 0.0, 0.1576, 0.2338],
    [0.0882, 0.1175, 0.2027, 0.3482],
    [0.0930, 0.1431, 0.2254, 0.3341],
    [0.0954, 0.1362, 0.2105, 0.2948],
    [0.0843, 0.0956, 0.1672, 0.2711],
];

/// Buchholz et al. 1992 Table 5: thumb CMC and MCP 2-5 positions from the
/// wrist centre as `(a, b)`: distal offset a·HL (negative = distal) and
/// radial offset b·HB.
pub const JOINT_POSITION: [(Real, Real); 5] = [
    (-0.073, 0.196),
    (-0.447, 0.251),
    (-0.446, 0.0),
    (-0.409, -0.206),
    (-0.368, -0.402),
];

/// Seed 001 Table 2 diameters [m] `[proximal phalanx (thumb: metacarpal),
/// middle (proximal end), distal]` at its palm width 84.1 mm. The middle
/// phalanx is a cone from the proximal to the distal phalanx diameter
/// (Table 2 lists its two end diameters in the opposite order, which would
/// leave a step at both joints; the masses are the same either way).
pub const DIAMETER: [[Real; 3]; 5] = [
    [0.0206, 0.0206, 0.0206],
    [0.0197, 0.0197, 0.0164],
    [0.0200, 0.0200, 0.0165],
    [0.0187, 0.0187, 0.0154],
    [0.0165, 0.0165, 0.0140],
];

/// Seed 001 Table 3: palm width across MCP 2-5 [m], the breadth its
/// diameters belong to.
pub const SEED001_PALM_WIDTH: Real = 0.0841;
/// Seed 001 Table 3: palm thickness [m].
pub const SEED001_PALM_THICKNESS: Real = 0.0302;
/// Seed 001 Table 3: wrist width [m].
pub const SEED001_WRIST_WIDTH: Real = 0.0622;

/// Rest direction of the thumb ray: rotated radially in the palm plane by
/// this angle from the hand's long axis, then pronated 90° about its own
/// axis so that thumb flexion moves the tip across the palm. A geometric
/// placeholder for the anatomical thumb of the hand-model issue (#7).
pub const THUMB_RAY_ANGLE_DEG: Real = 40.0;

/// Means of Tsakonas et al. 2023 in-vivo passive stiffness K [N·m/rad] and
/// damping B [N·m·s/rad] per finger (index..little):
/// `[K_MCP, B_MCP, K_PIP, B_PIP, K_DIP, B_DIP, K_abd, B_abd]`.
pub const TSAKONAS_2023_MEAN: [[Real; 8]; 4] = [
    [
        0.03662, 0.001028, 0.01438, 0.0003939, 0.002904, 7.995e-05, 0.1154, 0.002948,
    ],
    [
        0.03917, 0.001219, 0.01881, 0.0005465, 0.003253, 8.828e-05, 0.1218, 0.00355,
    ],
    [
        0.02663, 0.0008123, 0.0126, 0.0003526, 0.002635, 6.869e-05, 0.09524, 0.002548,
    ],
    [
        0.01375, 0.0004411, 0.005115, 0.0001291, 0.001817, 4.566e-05, 0.03852, 0.001084,
    ],
];

/// DIP-PIP finger rhythm θ_DIP = ⅔ θ_PIP (Rijpkema & Girard 1991).
pub const DIP_PIP_RATIO: Real = 2.0 / 3.0;

/// Coordinate ranges [deg] from ARMS 4.3 (McFarland et al. 2022). The wrist
/// deviation range there is −10..25° with ulnar positive (Holzbaur et al.
/// 2005 lineage); here radial is positive. The thumb MCP abduction, absent
/// from ARMS, borrows the finger MCP abduction range.
mod range {
    pub const WRIST_FLEX: [f64; 2] = [-70.0, 70.0];
    pub const WRIST_DEV: [f64; 2] = [-25.0, 10.0];
    pub const CMC1_FLEX: [f64; 2] = [-45.0, 15.0];
    pub const CMC1_ABD: [f64; 2] = [-25.0, 25.0];
    pub const MCP1_FLEX: [f64; 2] = [-40.0, 45.0];
    pub const IP1_FLEX: [f64; 2] = [-25.0, 75.0];
    pub const MCP_FLEX: [f64; 2] = [-45.0, 90.0];
    pub const MCP_ABD: [f64; 2] = [-15.0, 15.0];
    pub const PIP_FLEX: [f64; 2] = [0.0, 100.0];
    pub const DIP_FLEX: [f64; 2] = [0.0, 80.0];
}

struct Builder {
    spec: SkeletonSpec,
    springs: Vec<JointSpringDamper>,
    couplers: Vec<CouplerSpec>,
}

fn flexion() -> Vec3 {
    Vec3::z()
}

impl Builder {
    fn segment(&mut self, name: &str, mass: MassSpec) {
        self.spec.segments.push(SegmentSpec {
            name: name.into(),
            mass,
        });
    }
    fn coordinate(&mut self, name: &str, range_deg: [Real; 2]) {
        self.spec.coordinates.push(CoordinateSpec {
            name: name.into(),
            motion: AxisMotion::Rotation,
            range: [deg(range_deg[0]), deg(range_deg[1])],
            default: deg(0.0_f64.clamp(range_deg[0], range_deg[1])),
            clamped: true,
            locked: false,
        });
    }
    /// A joint whose frame in the parent is `at` and which coincides with the
    /// child's frame; `axes` are (coordinate, direction) pairs in order.
    fn joint(&mut self, name: &str, parent: &str, child: &str, at: Iso3, axes: &[(&str, Vec3)]) {
        self.spec.joints.push(JointSpec {
            name: name.into(),
            parent: parent.into(),
            child: child.into(),
            frame_in_parent: at,
            frame_in_child: Iso3::identity(),
            axes: axes
                .iter()
                .map(|(c, d)| AxisSpec {
                    motion: AxisMotion::Rotation,
                    direction: *d,
                    coordinate: (*c).into(),
                    function: Function::identity(),
                })
                .collect(),
        });
    }
    fn landmark(&mut self, name: &str, segment: &str, position: Vec3) {
        self.spec.landmarks.push(LandmarkSpec {
            name: name.into(),
            segment: segment.into(),
            position,
        });
    }
    fn spring(&mut self, coordinate: &str, k: Real, b: Real) {
        self.springs.push(JointSpringDamper {
            coordinate: coordinate.into(),
            stiffness: k,
            damping: b,
            rest: 0.0,
        });
    }
}

/// A frustum along the segment of length `l` between two diameters.
fn frustum(l: Real, d_prox: Real, d_dist: Real, breadth_scale: Real) -> MassSpec {
    MassSpec::Frustum {
        length: l,
        proximal_radius: 0.5 * d_prox * breadth_scale,
        distal_radius: 0.5 * d_dist * breadth_scale,
        density: HAND_DENSITY,
    }
}

/// The default right hand for the reference subject (HL 182 mm, HB 85 mm).
pub fn default_hand() -> Model {
    // built-in data, checked by every test that builds the default hand
    with_muscles(&crate::hand_muscles::designs())
        .unwrap_or_else(|e| unreachable!("the built-in muscle designs: {e}"))
}

/// The default skeleton with the given muscle designs (the design example
/// calibrates them; [`default_hand`] uses the calibrated ones). An error
/// names a design whose joint does not exist or whose offset is too small.
pub fn with_muscles(designs: &[crate::hand_muscles::MuscleDesign]) -> Result<Model, String> {
    let mut model = skeleton();
    crate::hand_muscles::add_muscles(&mut model, designs)?;
    model.mechanisms.push(Mechanism {
        name: "intrinsic_passive".into(),
        enabled: false,
        kind: MechanismKind::Bushing(crate::hand_passive::intrinsic_passive(&model)?),
    });
    model.mechanisms.push(Mechanism {
        name: "muscle_passive".into(),
        enabled: false,
        kind: MechanismKind::MusclePassive(crate::hand_muscles::muscle_passive()),
    });
    // switched off: every muscle runs over its via points only (seed 003's VIA)
    model.mechanisms.push(Mechanism {
        name: "wrapping".into(),
        enabled: true,
        kind: MechanismKind::Wrapping(Wrapping { muscles: vec![] }),
    });
    Ok(model)
}

/// The default hand's skeleton and joint mechanisms, without muscles.
pub fn skeleton() -> Model {
    let Subject {
        hand_length: hl,
        hand_breadth: hb,
    } = Subject::REFERENCE;
    let ks = hb / SEED001_PALM_WIDTH;
    let palm_depth = SEED001_PALM_THICKNESS * ks;
    let mut b = Builder {
        spec: SkeletonSpec::default(),
        springs: Vec::new(),
        couplers: Vec::new(),
    };

    // forearm (fixed) and carpals, wrist: flexion about Z then radial
    // deviation about the floating −X axis (ISB Z-X sequence)
    b.segment("forearm", MassSpec::None);
    let carpal_length = (-JOINT_POSITION[2].0 - SEGMENT_SHARE[2][3]) * hl;
    b.segment(
        "carpals",
        MassSpec::Cuboid {
            length: carpal_length,
            width: SEED001_WRIST_WIDTH * ks,
            depth: palm_depth,
            density: HAND_DENSITY,
        },
    );
    b.coordinate("wrist_flex", range::WRIST_FLEX);
    b.coordinate("wrist_dev", range::WRIST_DEV);
    b.joint(
        "wrist",
        "forearm",
        "carpals",
        Iso3::identity(),
        &[("wrist_flex", flexion()), ("wrist_dev", -Vec3::x())],
    );

    // the wrist crease closes the hand length along the middle ray:
    // HL = crease..wrist centre + wrist centre..MCP3 + PP3 + MP3 + DP3
    let middle_ray =
        -JOINT_POSITION[2].0 + SEGMENT_SHARE[2][0] + SEGMENT_SHARE[2][1] + SEGMENT_SHARE[2][2];
    b.landmark(
        "wrist_crease",
        "forearm",
        Vec3::new(0.0, (1.0 - middle_ray) * hl, 0.0),
    );

    for d in 0..DIGITS.len() {
        let n = d + 1;
        let [dp, mp, pp, mc] = SEGMENT_SHARE[d].map(|s| s * hl);
        let (a, bb) = JOINT_POSITION[d];
        let diam = DIAMETER[d];
        let mcp_name = format!("mcp{n}");
        let (meta, prox, mid, dist) = (
            format!("metacarpal{n}"),
            format!("proximal{n}"),
            format!("middle{n}"),
            format!("distal{n}"),
        );
        if d == 0 {
            // thumb: CMC1 universal (flexion across the palm, then palmar abduction)
            let cmc = Vec3::new(0.0, a * hl, bb * hb);
            let orientation = Rot3::from_axis_angle(&Vec3::x_axis(), -deg(THUMB_RAY_ANGLE_DEG))
                * Rot3::from_axis_angle(&Vec3::y_axis(), deg(90.0));
            b.segment(&meta, frustum(mc, diam[0], diam[0], ks));
            b.coordinate("cmc1_flex", range::CMC1_FLEX);
            b.coordinate("cmc1_abd", range::CMC1_ABD);
            b.joint(
                "cmc1",
                "carpals",
                &meta,
                pose(cmc, orientation),
                &[("cmc1_flex", flexion()), ("cmc1_abd", -Vec3::x())],
            );
            b.segment(&prox, frustum(pp, diam[1], diam[1], ks));
            b.coordinate("mcp1_flex", range::MCP1_FLEX);
            b.coordinate("mcp1_abd", range::MCP_ABD);
            b.joint(
                &mcp_name,
                &meta,
                &prox,
                pose(Vec3::new(0.0, -mc, 0.0), Rot3::identity()),
                &[("mcp1_flex", flexion()), ("mcp1_abd", -Vec3::x())],
            );
            b.segment(&dist, frustum(dp, diam[2], diam[2], ks));
            b.coordinate("ip1_flex", range::IP1_FLEX);
            b.joint(
                "ip1",
                &prox,
                &dist,
                pose(Vec3::new(0.0, -pp, 0.0), Rot3::identity()),
                &[("ip1_flex", flexion())],
            );
            b.landmark("fingertip1", &dist, Vec3::new(0.0, -dp, 0.0));
            continue;
        }
        // fingers: the metacarpal lies on the line from its MCP head to the
        // wrist centre, fixed to the carpals (CMC 2-5 weld)
        let mcp_pos = Vec3::new(0.0, a * hl, bb * hb);
        let toward_wrist = -mcp_pos.normalize();
        let cmc_pos = mcp_pos + toward_wrist * mc;
        // rotation about X taking the metacarpal's −Y onto the ray direction
        let ray = -toward_wrist;
        let phi = (-ray.z).atan2(-ray.y);
        b.segment(
            &meta,
            MassSpec::Cuboid {
                length: mc,
                width: 0.25 * hb,
                depth: palm_depth,
                density: HAND_DENSITY,
            },
        );
        b.joint(
            &format!("cmc{n}"),
            "carpals",
            &meta,
            pose(cmc_pos, Rot3::from_axis_angle(&Vec3::x_axis(), phi)),
            &[],
        );
        // MCP: flexion about Z, then abduction about the floating axis;
        // abduction is radial for index and middle, ulnar for ring and little
        let abd_axis = if d <= 2 { -Vec3::x() } else { Vec3::x() };
        let (flex, abd) = (format!("mcp{n}_flex"), format!("mcp{n}_abd"));
        b.segment(&prox, frustum(pp, diam[0], diam[0], ks));
        b.coordinate(&flex, range::MCP_FLEX);
        b.coordinate(&abd, range::MCP_ABD);
        b.joint(
            &mcp_name,
            &meta,
            &prox,
            pose(Vec3::new(0.0, -mc, 0.0), Rot3::identity()),
            &[(&flex, flexion()), (&abd, abd_axis)],
        );
        let pip = format!("pip{n}_flex");
        b.segment(&mid, frustum(mp, diam[1], diam[2], ks));
        b.coordinate(&pip, range::PIP_FLEX);
        b.joint(
            &format!("pip{n}"),
            &prox,
            &mid,
            pose(Vec3::new(0.0, -pp, 0.0), Rot3::identity()),
            &[(&pip, flexion())],
        );
        let dip = format!("dip{n}_flex");
        b.segment(&dist, frustum(dp, diam[2], diam[2], ks));
        b.coordinate(&dip, range::DIP_FLEX);
        b.joint(
            &format!("dip{n}"),
            &mid,
            &dist,
            pose(Vec3::new(0.0, -mp, 0.0), Rot3::identity()),
            &[(&dip, flexion())],
        );
        b.landmark(&format!("fingertip{n}"), &dist, Vec3::new(0.0, -dp, 0.0));

        let t = TSAKONAS_2023_MEAN[d - 1];
        b.spring(&flex, t[0], t[1]);
        b.spring(&pip, t[2], t[3]);
        b.spring(&dip, t[4], t[5]);
        b.spring(&abd, t[6], t[7]);
        b.couplers.push(CouplerSpec {
            name: format!("dip{n}_pip{n}"),
            dependent: dip.clone(),
            independent: pip.clone(),
            function: Function::Linear {
                slope: DIP_PIP_RATIO,
                intercept: 0.0,
            },
        });
    }

    Model {
        name: "digitus default hand".into(),
        subject: Some(Subject::REFERENCE),
        skeleton: b.spec,
        mechanisms: vec![
            Mechanism {
                name: "gravity".into(),
                enabled: true,
                kind: MechanismKind::Gravity(Gravity::Forearm(ForearmOrientation::Pronated)),
            },
            Mechanism {
                name: "joint_viscoelasticity".into(),
                enabled: false,
                kind: MechanismKind::JointViscoelastic(b.springs.clone()),
            },
            // the same in-vivo damping without the stiffness: switchable apart
            // from it (the diagnosis' joint_damping)
            Mechanism {
                name: "joint_damping".into(),
                enabled: false,
                kind: MechanismKind::JointViscoelastic(
                    b.springs
                        .iter()
                        .map(|s| JointSpringDamper {
                            stiffness: 0.0,
                            ..s.clone()
                        })
                        .collect(),
                ),
            },
            Mechanism {
                name: "finger_rhythm".into(),
                enabled: false,
                kind: MechanismKind::CoordinateCoupling(b.couplers),
            },
        ],
        obstacles: Vec::new(),
        muscles: Vec::new(),
    }
}

/// Name of digit `n` (1 = thumb … 5 = little).
pub fn digit_name(n: usize) -> Option<&'static str> {
    DIGITS.get(n.wrapping_sub(1)).copied()
}

#[cfg(test)]
mod tests {
    use super::*;
    use digitus_body::Skeleton;

    #[test]
    fn default_hand_compiles_with_the_conventional_names() {
        let m = default_hand();
        let c = m.compile().expect("default hand compiles");
        let s = &c.skeleton;
        assert_eq!(s.segments().len(), 21);
        assert_eq!(s.n_coordinates(), 23);
        for name in [
            "forearm",
            "carpals",
            "metacarpal5",
            "proximal1",
            "middle2",
            "distal5",
        ] {
            assert!(s.segment(name).is_some(), "{name}");
        }
        assert!(s.segment("middle1").is_none());
        for name in [
            "wrist_flex",
            "wrist_dev",
            "cmc1_flex",
            "cmc1_abd",
            "mcp1_abd",
            "ip1_flex",
            "pip5_flex",
            "dip2_flex",
        ] {
            assert!(s.coordinate(name).is_some(), "{name}");
        }
    }

    #[test]
    fn positive_flexion_moves_fingertips_volar_and_index_abduction_radial() {
        let c = default_hand().compile().unwrap_or_else(|e| panic!("{e}"));
        let s: &Skeleton = &c.skeleton;
        let tip = s.landmark("fingertip2").unwrap_or_else(|| panic!("tip"));
        let q0 = s.default_q();
        let p0 = s.landmark_position(&s.poses(&q0).unwrap_or_else(|e| panic!("{e}")), tip);
        let mut q = q0.clone();
        q[s.coordinate("mcp2_flex").map(|c| c.index()).unwrap_or(0)] = 0.3;
        let p = s.landmark_position(&s.poses(&q).unwrap_or_else(|e| panic!("{e}")), tip);
        assert!(p.x > p0.x + 0.005, "flexion moves the tip volar (+X)");
        let mut q = q0;
        q[s.coordinate("mcp2_abd").map(|c| c.index()).unwrap_or(0)] = 0.2;
        let p = s.landmark_position(&s.poses(&q).unwrap_or_else(|e| panic!("{e}")), tip);
        assert!(
            p.z > p0.z + 0.005,
            "index abduction moves the tip radial (+Z)"
        );
    }
}
