//! Seed 001 (a 16-DOF SimMechanics hand; /work/shared/seeds/001_*.txt)
//! reproduced with digitus' inverse dynamics:
//!
//! 1. writes `validation/seed001-hand.toml` (forearm pronated) and
//!    `validation/seed001-hand-neutral.toml` (forearm neutral, thumb up):
//!    the default hand's skeleton with the paper's anthropometry: Table 2
//!    segment lengths, masses and inertias (centres of mass at mid-length,
//!    as the paper assumes) and Table 3's palm; no passive joint
//!    mechanisms, no couplings and no muscles (the paper's model is rigid
//!    bodies on revolute joints);
//! 2. writes the motions of `validation/seed001/` built from the paper's
//!    description (minimum-jerk moves between the postures it names; the
//!    durations, which it does not give, are chosen and stated in
//!    docs/inverse-dynamics.md), sampled at 100 Hz;
//! 3. runs the inverse dynamics (20 Hz zero-phase filter, 9-point
//!    differences) and prints the Markdown table of docs/inverse-dynamics.md
//!    beside Table 4, and writes docs/figures/seed001_grip_torques.svg.
//!
//! `cargo run --release --example seed001`

use digitus_body::{MassProperties, MassSpec};
use digitus_cli::plot::{Series, line_plot};
use digitus_inverse::{Recorded, Smoothing, solve};
use digitus_math::{Mat3, Real, Vec3};
use digitus_model::{ForearmOrientation, Gravity, MechanismKind, Model, hand};
use digitus_motion::{Metadata, Table};
use std::path::{Path, PathBuf};

/// One row of Table 2 (see [`TABLE2`]).
type Row = (
    &'static str,
    &'static str,
    Real,
    Real,
    Real,
    Real,
    Real,
    Real,
);

/// Seed 001 Table 2: (digitus segment, paper's name, length [cm],
/// proximal and distal diameter [cm], mass [g], Ixx (about the long axis),
/// Iyy = Izz [g·cm²]).
const TABLE2: [Row; 15] = [
    ("distal1", "D1 DP", 3.26, 2.06, 2.06, 11.72, 6.219, 13.49),
    ("proximal1", "D1 PP", 2.01, 2.06, 2.06, 7.23, 3.384, 4.351),
    (
        "metacarpal1",
        "D1 metacarpal",
        6.42,
        2.06,
        2.06,
        23.08,
        12.24,
        85.42,
    ),
    ("distal2", "D2 DP", 2.69, 1.64, 1.64, 6.13, 2.061, 4.728),
    ("middle2", "D2 MP", 2.18, 1.64, 1.97, 6.03, 2.492, 3.615),
    ("proximal2", "D2 PP", 5.68, 1.97, 1.97, 19.27, 9.349, 59.82),
    ("distal3", "D3 DP", 2.69, 1.65, 1.65, 6.20, 2.112, 4.798),
    ("middle3", "D3 MP", 2.57, 1.65, 2.0, 7.27, 3.076, 5.504),
    ("proximal3", "D3 PP", 5.22, 2.0, 2.0, 17.69, 8.847, 44.60),
    ("distal4", "D4 DP", 2.78, 1.54, 1.54, 5.58, 1.656, 4.427),
    ("middle4", "D4 MP", 2.35, 1.54, 1.87, 5.80, 2.143, 3.718),
    ("proximal4", "D4 PP", 5.06, 1.87, 1.87, 14.99, 6.554, 35.27),
    ("distal5", "D5 DP", 2.55, 1.40, 1.40, 4.23, 1.038, 2.814),
    ("middle5", "D5 MP", 1.69, 1.40, 1.65, 3.34, 0.981, 1.279),
    ("proximal5", "D5 PP", 3.96, 1.65, 1.65, 9.13, 3.109, 13.49),
];

/// Seed 001 Table 3: length from the wrist to MCP 2-5 [cm].
const WRIST_TO_MCP: [Real; 4] = [7.18, 8.13, 7.48, 7.09];
/// Seed 001 Table 3: palm mass [g].
const PALM_MASS: Real = 181.0;
/// Seed 001 Table 3: palm inertia [g·cm²] in the paper's axes (x along
/// the palm, y across it, z normal to it: a 7.5 × 8.4 × 3.0 cm plate of
/// 181 g has about 940, 980 and 1640 g·cm² about those axes): Ixx 945.9,
/// Iyy 995.9, Izz 1666, Ixy 53.60.
const PALM_INERTIA: [Real; 4] = [945.9, 995.9, 1666.0, 53.60];

/// g·cm² → kg·m².
const G_CM2: Real = 1e-7;

/// Seed 001 Table 4, flexion/extension column [N·m] (fingers from the
/// cylindrical grip, the wrist from its flexion/extension), and the wrist
/// abduction/adduction entry.
const TABLE4: [(&str, Real); 16] = [
    ("ip1_flex", 0.0014),
    ("mcp1_flex", 0.0036),
    ("cmc1_flex", 0.0175),
    ("dip2_flex", 0.000785),
    ("pip2_flex", 0.0027),
    ("mcp2_flex", 0.0149),
    ("dip3_flex", 0.000798),
    ("pip3_flex", 0.0032),
    ("mcp3_flex", 0.0143),
    ("dip4_flex", 0.000749),
    ("pip4_flex", 0.0027),
    ("mcp4_flex", 0.0117),
    ("dip5_flex", 0.000512),
    ("pip5_flex", 0.0014),
    ("mcp5_flex", 0.0061),
    ("wrist_flex", 0.225),
];
/// Seed 001 Table 4: wrist abduction/adduction [N·m].
const TABLE4_WRIST_DEV: Real = 0.218;

/// The default hand's skeleton with seed 001's anthropometry.
fn seed_model(forearm: ForearmOrientation) -> Result<Model, Box<dyn std::error::Error>> {
    let mut m = hand::default_hand();
    m.name = format!("seed 001 hand (Tables 2-3), forearm {}", forearm.name());
    m.subject = None;
    m.muscles.clear();
    m.obstacles.clear();
    m.mechanisms
        .retain(|k| matches!(k.kind, MechanismKind::Gravity(_)));
    for k in &mut m.mechanisms {
        k.kind = MechanismKind::Gravity(Gravity::Forearm(forearm));
        k.enabled = true;
    }
    let sk = &mut m.skeleton;
    for &(seg, _, l, _, _, mass, ia, it) in &TABLE2 {
        let s = sk
            .segments
            .iter_mut()
            .find(|s| s.name == seg)
            .ok_or("segment")?;
        // long axis Y: the paper's Ixx is digitus' Iyy
        s.mass = MassSpec::Explicit(MassProperties {
            mass: mass * 1e-3,
            com: Vec3::new(0.0, -0.5 * l * 1e-2, 0.0),
            inertia: Mat3::from_diagonal(&Vec3::new(it, ia, it)) * G_CM2,
        });
        // the next joint (or the fingertip) at the segment's length
        let end = Vec3::new(0.0, -l * 1e-2, 0.0);
        for j in sk.joints.iter_mut().filter(|j| j.parent == seg) {
            j.frame_in_parent.translation.vector = end;
        }
        for lm in sk.landmarks.iter_mut().filter(|lm| lm.segment == seg) {
            lm.position = end;
        }
    }
    // the palm: one rigid body on the carpals, centre of mass half-way to
    // the MCPs (the paper's SolidWorks value is not given), the
    // metacarpals 2-5 massless, the MCPs at Table 3's distances
    let palm_length = WRIST_TO_MCP.iter().sum::<Real>() / 4.0 * 1e-2;
    let [ixx, iyy, izz, ixy] = PALM_INERTIA;
    // paper (x along, y across, z normal) → digitus (Y proximal, Z radial, X volar)
    let inertia = Mat3::new(izz, 0.0, 0.0, 0.0, ixx, ixy, 0.0, ixy, iyy) * G_CM2;
    for s in &mut sk.segments {
        if s.name == "carpals" {
            s.mass = MassSpec::Explicit(MassProperties {
                mass: PALM_MASS * 1e-3,
                com: Vec3::new(0.0, -0.5 * palm_length, 0.0),
                inertia,
            });
        } else if s.name.starts_with("metacarpal") && s.name != "metacarpal1" {
            s.mass = MassSpec::None;
        }
    }
    for (k, d) in WRIST_TO_MCP.iter().enumerate() {
        let cmc = sk
            .joints
            .iter()
            .find(|j| j.name == format!("cmc{}", k + 2))
            .ok_or("cmc joint")?
            .frame_in_parent;
        // |t + L u| = d along the metacarpal's axis u = R (0, −1, 0)
        let (t, u) = (
            cmc.translation.vector,
            cmc.rotation * Vec3::new(0.0, -1.0, 0.0),
        );
        let tu = t.dot(&u);
        let length = -tu + (tu * tu - t.norm_squared() + (d * 1e-2).powi(2)).sqrt();
        let mcp = sk
            .joints
            .iter_mut()
            .find(|j| j.name == format!("mcp{}", k + 2))
            .ok_or("mcp joint")?;
        mcp.frame_in_parent.translation.vector = Vec3::new(0.0, -length, 0.0);
    }
    m.compile()?;
    Ok(m)
}

/// The model file with the sources of its numbers as comments.
fn annotated(m: &Model) -> Result<String, Box<dyn std::error::Error>> {
    let mut text = String::from(
        "# Seed 001's hand (16-DOF SimMechanics model) on digitus' default skeleton,\n\
         # written by `cargo run --release --example seed001`.\n\
         # Segment lengths, masses and inertias: seed 001 Table 2 (centres of mass at\n\
         # mid-length, as the paper assumes; its Ixx about the long axis is digitus' Iyy).\n\
         # Palm (carpals): Table 3 mass 181.0 g, inertia Ixx 945.9, Iyy 995.9, Izz 1666,\n\
         # Ixy 53.60 g cm^2 in the paper's (along, across, normal) axes = digitus (Y, Z, X);\n\
         # centre of mass half-way to the MCPs (assumed); MCP 2-5 at Table 3's wrist-MCP\n\
         # lengths 7.18, 8.13, 7.48, 7.09 cm; metacarpals 2-5 massless (inside the palm).\n\
         # Table 3's wrist width 6.22, palm width 8.41 and thickness 3.02 cm enter only\n\
         # through its inertia; joint directions and the thumb's CMC position are digitus'.\n\
         # No passive joint mechanisms, couplings or muscles (the paper's rigid model).\n",
    );
    let body = digitus_model::file::to_string(m)?;
    for line in body.lines() {
        if let Some(name) = line
            .strip_prefix("name = \"")
            .and_then(|r| r.strip_suffix('"'))
            && let Some(&(_, paper, l, dp, dd, mass, ia, it)) = TABLE2.iter().find(|r| r.0 == name)
        {
            text.push_str(&format!(
                "# seed 001 Table 2, {paper}: length {l} cm, diameters {dp}/{dd} cm, mass {mass} g, Ixx {ia}, Iyy = Izz {it} g cm^2\n"
            ));
        }
        text.push_str(line);
        text.push('\n');
    }
    Ok(text)
}

/// Minimum-jerk blend 10s³ − 15s⁴ + 6s⁵ on s ∈ [0, 1].
fn blend(s: Real) -> Real {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
}

/// A posture: coordinate names and degrees.
fn posture(p: &[(&str, Real)]) -> Vec<(String, Real)> {
    p.iter().map(|(n, v)| (n.to_string(), *v)).collect()
}

/// A motion through `postures` (coordinate, degrees) reached at the given
/// times [s] by minimum-jerk moves, sampled at 100 Hz.
fn motion(
    keys: &[(Real, Vec<(String, Real)>)],
    end: Real,
) -> Result<Table, digitus_motion::MotionError> {
    let mut names: Vec<&str> = keys
        .iter()
        .flat_map(|(_, p)| p.iter().map(|(n, _)| n.as_str()))
        .collect();
    names.sort_unstable();
    names.dedup();
    let value = |k: usize, n: &str| {
        keys[k]
            .1
            .iter()
            .find(|(m, _)| m == n)
            .map_or(0.0, |(_, v)| *v)
    };
    let steps = (end * 100.0).round() as usize;
    let time: Vec<Real> = (0..=steps).map(|i| i as Real / 100.0).collect();
    let rows = time
        .iter()
        .map(|&t| {
            names
                .iter()
                .map(|n| {
                    let k = keys.iter().rposition(|(tk, _)| *tk <= t).unwrap_or(0);
                    match keys.get(k + 1) {
                        Some((t1, _)) if k + 1 < keys.len() => {
                            let (t0, a, b) = (keys[k].0, value(k, n), value(k + 1, n));
                            a + (b - a) * blend((t - t0) / (t1 - t0))
                        }
                        _ => value(k, n),
                    }
                })
                .collect()
        })
        .collect();
    Ok(Table::new(
        names.iter().map(|n| n.to_string()).collect(),
        Some(time),
        rows,
    )?
    .with_meta(Metadata {
        name: Some("seed 001 reconstruction".into()),
        in_degrees: Some(true),
        ..Metadata::default()
    }))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = root.join("validation/seed001");
    std::fs::create_dir_all(&dir)?;
    let pronated = seed_model(ForearmOrientation::Pronated)?;
    let neutral = seed_model(ForearmOrientation::Neutral)?;
    let write = |path: &Path, text: &str| digitus_model::file::write_atomic(path, text.as_bytes());
    write(
        &root.join("validation/seed001-hand.toml"),
        &annotated(&pronated)?,
    )?;
    write(
        &root.join("validation/seed001-hand-neutral.toml"),
        &annotated(&neutral)?,
    )?;
    // cylindrical grip on a 42 mm cylinder: PIP about 65° (Fig. 5); MCP,
    // DIP and thumb angles chosen for that grip
    let rest = posture(&[("mcp2_flex", 0.0)]);
    let mut grip_pose = Vec::new();
    for f in 2..=5 {
        for (j, deg) in [("mcp", 45.0), ("pip", 65.0), ("dip", 30.0)] {
            grip_pose.push((format!("{j}{f}_flex"), deg));
        }
    }
    grip_pose.extend(posture(&[
        ("cmc1_flex", 15.0),
        ("cmc1_abd", 20.0),
        ("mcp1_flex", 30.0),
        ("ip1_flex", 30.0),
    ]));
    let grip = motion(
        &[
            (0.0, rest.clone()),
            (0.5, rest.clone()),
            (1.5, grip_pose.clone()),
            (2.0, grip_pose),
            (3.0, rest.clone()),
            (3.5, rest),
        ],
        3.5,
    )?;
    // a single coordinate through (time [s], degrees) keys
    let one = |name: &str, keys: &[(Real, Real)]| {
        let keys: Vec<(Real, Vec<(String, Real)>)> = keys
            .iter()
            .map(|&(t, v)| (t, posture(&[(name, v)])))
            .collect();
        motion(&keys, keys.last().map_or(0.0, |k| k.0))
    };
    // wrist: extension first, then flexion, then neutral (40°: the paper's
    // ADL range, its ref. 21); fingers straight
    let wrist_flex = one(
        "wrist_flex",
        &[
            (0.0, 0.0),
            (0.25, 0.0),
            (1.25, -40.0),
            (1.5, -40.0),
            (3.0, 40.0),
            (3.25, 40.0),
            (4.25, 0.0),
            (4.5, 0.0),
        ],
    )?;
    // wrist: abduction (radial) first, then adduction (ulnar); the default
    // skeleton's range is 10° radial, 25° ulnar
    let wrist_dev = one(
        "wrist_dev",
        &[
            (0.0, 0.0),
            (0.25, 0.0),
            (1.25, 10.0),
            (1.5, 10.0),
            (2.75, -20.0),
            (3.0, -20.0),
            (4.0, 0.0),
            (4.25, 0.0),
        ],
    )?;
    let smoothing = Smoothing::default();
    let mut results = Vec::new();
    for (file, table, model) in [
        ("grip.mot", &grip, &pronated),
        ("wrist_flexion.mot", &wrist_flex, &pronated),
        ("wrist_deviation.mot", &wrist_dev, &neutral),
    ] {
        let path = dir.join(file);
        write(&path, &digitus_motion::write_storage(table)?)?;
        let c = model.compile()?;
        let rec = Recorded::read(&c, &path)?;
        let id = solve(&c, &rec, &smoothing, None)?;
        results.push((file, id));
    }
    let peak = |k: usize, coordinate: &str| -> Real {
        let id = &results[k].1;
        let c = id
            .coordinates
            .iter()
            .position(|n| n == coordinate)
            .unwrap_or(0);
        id.frames
            .iter()
            .map(|f| f.net[c].abs())
            .fold(0.0, Real::max)
    };
    println!("| joint | seed 001 Table 4 [N·m] | digitus [N·m] | digitus / seed | motion |");
    println!("|---|---|---|---|---|");
    for (coordinate, seed) in TABLE4 {
        let k = usize::from(coordinate == "wrist_flex");
        let ours = peak(k, coordinate);
        println!(
            "| {coordinate} | {seed} | {ours:.5} | {:.2} | {} |",
            ours / seed,
            results[k].0
        );
    }
    let ours = peak(2, "wrist_dev");
    println!(
        "| wrist_dev | {TABLE4_WRIST_DEV} | {ours:.4} | {:.2} | {} |",
        ours / TABLE4_WRIST_DEV,
        results[2].0
    );
    let grip_id = &results[0].1;
    let series: Vec<Series> = ["mcp2_flex", "pip2_flex", "dip2_flex", "mcp5_flex"]
        .iter()
        .map(|name| {
            let c = grip_id
                .coordinates
                .iter()
                .position(|n| n == name)
                .unwrap_or(0);
            Series {
                label: name,
                points: grip_id
                    .frames
                    .iter()
                    .map(|f| (f.time, f.net[c] * 1e3))
                    .collect(),
            }
        })
        .collect();
    let svg = line_plot(
        "Seed 001 cylindrical grip (reconstruction): net joint torques",
        "time [s]",
        "torque [mN·m]",
        &series,
    )?;
    write(&root.join("docs/figures/seed001_grip_torques.svg"), &svg)?;
    Ok(())
}
