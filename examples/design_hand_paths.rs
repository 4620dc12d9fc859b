//! Design of the default hand's muscle paths (models/README.md): the
//! target mean moment arm of every joint crossing, and the calibration of
//! the crossings' offsets so that the model meets them.
//!
//! Targets:
//! * every crossing: the mean moment arm of the ARMS hand-wrist model 4.3
//!   (McFarland et al. 2022) counterpart over the same coordinate, with the
//!   other coordinates at their defaults (the prior);
//! * fitted to An et al. 1983 (seed 003 Table 3), because ARMS lacks the
//!   structure: the extensor mechanism's crossings of the PIP and DIP (EDC2,
//!   EIP, LU2, UI2) by a rank-one tendon-network model r_mj = α_m e_j
//!   (each muscle takes a share α_m of the dorsal apparatus' moment arm e_j
//!   at joint j; α = 1 for EDC), and the palmar interosseous' MCP flexion
//!   (ARMS routes it almost on the axis).
//!
//! It prints the calibrated offsets and the Hill parameters as Rust
//! constants for crates/model/src/hand_muscles.rs, the validation of the
//! result, and the leave-one-joint-out score: each of the table's four
//! joints held out in turn, its fitted cells predicted from the other
//! joints' rows (the network shares α across joints; a held-out joint's
//! apparatus moment arm e_j and the held-out UI MCP cell fall back to ARMS).
//!
//! `cargo run --release --example design_hand_paths [-- ../shared]`

use digitus_math::Real;
use digitus_model::CompiledModel;
use digitus_model::hand_muscles::{MuscleDesign, designs};
use digitus_validate::{an_1983, summarise};
use std::path::PathBuf;

type Error = Box<dyn std::error::Error>;

/// digitus coordinate → ARMS coordinate and the sign into digitus'
/// convention; the MCP abduction signs of fingers 3-5 come from `abd_sign`.
fn arms_coordinate(ours: &str, abd_sign: &[Real; 6]) -> Option<(String, Real)> {
    let digit = |s: &str| {
        s.chars()
            .find(|c| c.is_ascii_digit())
            .and_then(|c| c.to_digit(10))
    };
    Some(match ours {
        "wrist_flex" => ("flexion".into(), 1.0),
        "wrist_dev" => ("deviation".into(), -1.0),
        "cmc1_flex" => ("cmc_flexion".into(), abd_sign[0]),
        "cmc1_abd" => ("cmc_abduction".into(), abd_sign[1]),
        "mcp1_flex" => ("mp_flexion".into(), abd_sign[2]),
        "ip1_flex" => ("ip_flexion".into(), 1.0),
        // ARMS's thumb MCP has no abduction
        "mcp1_abd" => return None,
        o if o.starts_with("mcp") && o.ends_with("_flex") => {
            (format!("{}mcp_flexion", digit(o)?), 1.0)
        }
        o if o.starts_with("mcp") && o.ends_with("_abd") => {
            let n = digit(o)?;
            (format!("{n}mcp_abduction"), abd_sign[n as usize])
        }
        o if o.starts_with("pip") => (format!("{}pm_flexion", digit(o)?), 1.0),
        o if o.starts_with("dip") => (format!("{}md_flexion", digit(o)?), 1.0),
        _ => return None,
    })
}

/// A joint's flexion coordinate and, for universal joints, the lateral one.
fn coordinates(joint: &str) -> (String, Option<String>) {
    match joint {
        "wrist" => ("wrist_flex".into(), Some("wrist_dev".into())),
        j if j.starts_with("mcp") || j == "cmc1" => (format!("{j}_flex"), Some(format!("{j}_abd"))),
        j => (format!("{j}_flex"), None),
    }
}

/// The response of a crossing's lateral moment arm to its radial offset:
/// +1 where the second coordinate is radial-positive (wrist, MCP 2-3),
/// −1 where it is ulnar-positive (MCP 4-5).
fn lateral_response(joint: &str) -> Real {
    if joint == "mcp4" || joint == "mcp5" {
        -1.0
    } else {
        1.0
    }
}

/// The table's muscle keys of the extensor-mechanism muscles.
const NETWORK: [(&str, &str); 4] = [("EDC2", "EC"), ("EIP", "EI"), ("LU2", "LU"), ("UI2", "UI")];
const NETWORK_JOINTS: [(&str, &str); 2] = [("pip2", "pip_flex"), ("dip2", "dip_flex")];

/// Fingers 3-5 by analogy: (muscle, its share from the index's network:
/// 0 EDC, 2 LU, 3 the interossei) per finger, with the finger's joints.
const ANALOGUES: [(&str, usize, &str, &str); 12] = [
    ("EDC3", 0, "pip3", "dip3"),
    ("LU3", 2, "pip3", "dip3"),
    ("RI3", 3, "pip3", "dip3"),
    ("UI3", 3, "pip3", "dip3"),
    ("EDC4", 0, "pip4", "dip4"),
    ("LU4", 2, "pip4", "dip4"),
    ("RI4", 3, "pip4", "dip4"),
    ("UI4", 3, "pip4", "dip4"),
    ("EDC5", 0, "pip5", "dip5"),
    ("EDM", 0, "pip5", "dip5"),
    ("LU5", 2, "pip5", "dip5"),
    ("RI5", 3, "pip5", "dip5"),
];

/// Mean moment arm [mm] of the model's muscles `names` (their mean) about
/// `coord`.
fn arm(c: &CompiledModel, names: &[&str], coord: &str) -> Result<Real, Error> {
    Ok(digitus_validate::muscles_mean_moment_arm(c, names, coord)? * 1e3)
}

/// Weighted least squares of r_mj = α_m e_j over the given (m, j, y, sd)
/// with α_0 = 1, by alternating updates; e for joints without data stays
/// at `e_prior`. Returns (α, e).
fn rank_one(data: &[(usize, usize, Real, Real)], e_prior: [Real; 2]) -> ([Real; 4], [Real; 2]) {
    let (mut alpha, mut e) = ([1.0; 4], e_prior);
    for _ in 0..200 {
        for j in 0..2 {
            let (num, den) =
                data.iter()
                    .filter(|d| d.1 == j)
                    .fold((0.0, 0.0), |(n, dd), &(m, _, y, sd)| {
                        (
                            n + alpha[m] * y / (sd * sd),
                            dd + alpha[m] * alpha[m] / (sd * sd),
                        )
                    });
            if den > 0.0 {
                e[j] = num / den;
            }
        }
        for m in 1..4 {
            let (num, den) = data
                .iter()
                .filter(|d| d.0 == m)
                .fold((0.0, 0.0), |(n, dd), &(_, j, y, sd)| {
                    (n + e[j] * y / (sd * sd), dd + e[j] * e[j] / (sd * sd))
                });
            if den > 0.0 {
                alpha[m] = num / den;
            }
        }
    }
    (alpha, e)
}

fn main() -> Result<(), Error> {
    let shared = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("../shared"));
    let arms_model = digitus_osim::import_file(
        &shared.join("models/arms-hand-wrist-4.3/Hand_Wrist_Model_for_development.osim"),
    )?
    .model
    .compile()?;
    let mut designs: Vec<MuscleDesign> = designs();
    // the prior: ARMS's mean moment arms at every crossing
    // ARMS's MCP abduction signs: the muscle that abducts each finger to
    // digitus' positive side (radial for 2-3, ulnar for 4-5) must get a
    // positive moment arm
    let mut abd_sign = [1.0; 6];
    for (n, muscle) in [(3, "2ndDI"), (4, "4thDI"), (5, "ADM")] {
        let a = arm(&arms_model, &[muscle], &format!("{n}mcp_abduction"))?;
        abd_sign[n] = a.signum();
        eprintln!(
            "ARMS {n}mcp_abduction: {muscle} {a:.2} mm, sign {}",
            abd_sign[n]
        );
    }
    // the thumb's: FPL flexes the CMC and the MCP, APB abducts the CMC
    // (slots 0-2 of the same array)
    for (slot, muscle, coord) in [
        (0, "FPL", "cmc_flexion"),
        (1, "APB", "cmc_abduction"),
        (2, "FPL", "mp_flexion"),
    ] {
        let a = arm(&arms_model, &[muscle], coord)?;
        abd_sign[slot] = a.signum();
        eprintln!("ARMS {coord}: {muscle} {a:.2} mm, sign {}", abd_sign[slot]);
    }
    let arms_coord = |ours: &str| arms_coordinate(ours, &abd_sign);
    let mut targets: Vec<Vec<(Real, Option<Real>, &str)>> = Vec::new();
    for d in &designs {
        let mut row = Vec::new();
        for c in &d.crossings {
            let (flex, lateral) = coordinates(c.joint);
            let (af, sf) = arms_coord(&flex).ok_or("coordinate")?;
            let tf = sf * arm(&arms_model, d.arms, &af)?;
            // no ARMS counterpart (the thumb's MCP abduction): the design's
            // own offset stays
            let tl = match lateral.as_deref().and_then(arms_coord) {
                Some((al, sl)) => Some(sl * arm(&arms_model, d.arms, &al)?),
                None => None,
            };
            row.push((tf, tl, "ARMS 4.3"));
        }
        targets.push(row);
    }
    let an = an_1983()?;
    let exp = |muscle: &str, joint: &str| {
        an.cells
            .iter()
            .find(|c| c.muscle == muscle && c.joint == joint)
            .map(|c| (c.exp_mm, c.sd_mm))
            .ok_or("An 1983 cell")
    };
    let index = |name: &str| designs.iter().position(|d| d.name == name).ok_or("design");
    let crossing_index = |d: &MuscleDesign, joint: &str| {
        d.crossings
            .iter()
            .position(|c| c.joint == joint)
            .ok_or("crossing")
    };
    // the network fit on all PIP and DIP rows, and its held-out variants
    let mut data = Vec::new();
    for (m, (_, key)) in NETWORK.iter().enumerate() {
        for (j, (_, jkey)) in NETWORK_JOINTS.iter().enumerate() {
            let (y, sd) = exp(key, jkey)?;
            data.push((m, j, y, sd));
        }
    }
    let edc = index("EDC2")?;
    let e_prior = [
        targets[edc][crossing_index(&designs[edc], "pip2")?].0,
        targets[edc][crossing_index(&designs[edc], "dip2")?].0,
    ];
    let (alpha, e) = rank_one(&data, e_prior);
    println!("network fit: alpha (EDC, EIP, LU, UI) = {alpha:.3?}, e (PIP, DIP) = {e:.3?} mm");
    for (m, (name, _)) in NETWORK.iter().enumerate() {
        let i = index(name)?;
        for (j, (joint, _)) in NETWORK_JOINTS.iter().enumerate() {
            let k = crossing_index(&designs[i], joint)?;
            targets[i][k].0 = alpha[m] * e[j];
            targets[i][k].2 = "An 1983 (network fit)";
        }
    }
    // fingers 3-5: the index network's shares, its apparatus moment arms
    // scaled by the finger's proximal-phalanx radius over the index's
    let template = digitus_model::hand::skeleton();
    let radius = |segment: &str| -> Result<Real, Error> {
        let s = template
            .skeleton
            .segments
            .iter()
            .find(|s| s.name == segment)
            .ok_or("segment")?;
        match s.mass {
            digitus_body::MassSpec::Frustum {
                proximal_radius, ..
            } => Ok(proximal_radius),
            _ => Err("a finger phalanx is a frustum".into()),
        }
    };
    for (name, share, pip, dip) in &ANALOGUES {
        let n = &pip[3..];
        let ratio = radius(&format!("proximal{n}"))? / radius("proximal2")?;
        let i = index(name)?;
        for (j, joint) in [pip, dip].iter().enumerate() {
            let k = crossing_index(&designs[i], joint)?;
            targets[i][k].0 = alpha[*share] * e[j] * ratio;
            targets[i][k].2 = "index network x breadth ratio";
        }
    }
    let ui = index("UI2")?;
    let ui_mcp = crossing_index(&designs[ui], "mcp2")?;
    let ui_prior = targets[ui][ui_mcp].0;
    targets[ui][ui_mcp].0 = exp("UI", "mcp_flex")?.0;
    targets[ui][ui_mcp].2 = "An 1983 (UI MCP flexion)";

    // calibration: offsets scaled (flexion) and shifted (lateral) until the
    // model's mean moment arms meet the targets
    for iteration in 0..30 {
        let model = digitus_model::hand::with_muscles(&designs)?.compile()?;
        let mut worst: Real = 0.0;
        let mut worst_at = String::new();
        for (i, d) in designs.iter_mut().enumerate() {
            for (k, c) in d.crossings.iter_mut().enumerate() {
                let (flex, lateral) = coordinates(c.joint);
                let (tf, tl, _) = targets[i][k];
                let got = arm(&model, &[d.name], &flex)?;
                if (got - tf).abs() > worst {
                    worst = (got - tf).abs();
                    worst_at = format!("{} {} flexion", d.name, c.joint);
                }
                if got * tf > 0.0 {
                    c.flex_mm *= tf / got;
                } else {
                    c.flex_mm = tf;
                }
                if let (Some(l), Some(tl)) = (lateral, tl) {
                    let got = arm(&model, &[d.name], &l)?;
                    if (got - tl).abs() > worst {
                        worst = (got - tl).abs();
                        worst_at = format!("{} {} lateral", d.name, c.joint);
                    }
                    // damped: near a universal joint's range ends the
                    // response to the lateral offset is weaker
                    c.lateral_mm = (c.lateral_mm + 0.8 * lateral_response(c.joint) * (tl - got))
                        .clamp(-40.0, 40.0);
                }
            }
        }
        eprintln!("calibration {iteration}: largest miss {worst:.5} mm ({worst_at})");
        if worst < 1e-4 {
            break;
        }
    }
    // Hill lengths scaled by the muscle-tendon length ratio at neutral
    let model = digitus_model::hand::with_muscles(&designs)?.compile()?;
    let neutral = |c: &CompiledModel, names: &[&str]| -> Result<Real, Error> {
        let poses = c.skeleton.poses(&c.skeleton.default_q())?;
        let mut l = 0.0;
        for n in names {
            l += c.muscle_geometry(&poses, c.muscle(n)?)?.length / names.len() as Real;
        }
        Ok(l)
    };
    println!("pub const CALIBRATED: &[(&str, &str, Real, Real)] = &[");
    for d in &designs {
        for c in &d.crossings {
            println!(
                "    (\"{}\", \"{}\", {:.4}, {:.4}),",
                d.name, c.joint, c.flex_mm, c.lateral_mm
            );
        }
    }
    println!("];");
    println!("pub const HILL: &[(&str, Real, Real, Real, Real)] = &[");
    for d in &designs {
        let base = digitus_model::hand_muscles::arms_hill(d.arms)?;
        let ratio = neutral(&model, &[d.name])? / neutral(&arms_model, d.arms)?;
        println!(
            "    (\"{}\", {:.4}, {:.6}, {:.6}, {:.6}), // ARMS {} x {:.4}",
            d.name,
            base.max_isometric_force,
            base.optimal_fiber_length * ratio,
            base.tendon_slack_length * ratio,
            base.pennation,
            d.arms.join("+"),
            ratio
        );
    }
    println!("];");
    // the targets and their sources
    println!();
    println!("| muscle | joint | target flexion [mm] | target lateral [mm] | source |");
    println!("|---|---|---|---|---|");
    for (i, d) in designs.iter().enumerate() {
        for (k, c) in d.crossings.iter().enumerate() {
            let (tf, tl, src) = targets[i][k];
            println!(
                "| {} | {} | {tf:.2} | {} | {src} |",
                d.name,
                c.joint,
                tl.map_or("-".into(), |v| format!("{v:.2}"))
            );
        }
    }
    // validation in-sample and leave one joint out
    let v = digitus_validate::validate(&model)?;
    for g in &v.groups {
        println!(
            "{}: RMSE {:.2} mm, {} of {} within 1 SD",
            g.name, g.rmse_mm, g.within_sd, g.n
        );
    }
    let index_group = v
        .groups
        .iter()
        .find(|g| g.name == "index finger")
        .ok_or("group")?;
    let mut lojo = Vec::new();
    for held in ["mcp_flex", "mcp_abd", "pip_flex", "dip_flex"] {
        // refit the network without the held-out joint's rows
        let kept: Vec<_> = data
            .iter()
            .copied()
            .filter(|d| NETWORK_JOINTS[d.1].1 != held)
            .collect();
        let (a, mut e_fit) = rank_one(&kept, e_prior);
        if let Some(j) = NETWORK_JOINTS.iter().position(|(_, k)| *k == held) {
            e_fit[j] = e_prior[j];
        }
        for c in index_group.cells.iter().filter(|c| c.joint == held) {
            let mut value = c.model_mm;
            if let Some(m) = NETWORK.iter().position(|(_, k)| *k == c.muscle)
                && let Some(j) = NETWORK_JOINTS.iter().position(|(_, k)| *k == held)
            {
                value = a[m] * e_fit[j];
            }
            if held == "mcp_flex" && c.muscle == "UI" {
                value = ui_prior;
            }
            lojo.push((value - c.exp_mm, c.sd_mm));
            println!(
                "LOJO {held} {}: {value:.2} (exp {:.1} ± {:.1})",
                c.muscle, c.exp_mm, c.sd_mm
            );
        }
    }
    let (r, w, n) = summarise(lojo);
    println!("index finger, leave one joint out: RMSE {r:.2} mm, {w} of {n} within 1 SD");
    Ok(())
}
