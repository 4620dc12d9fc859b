//! Index-finger moment arms of the imported ARMS hand-wrist model 4.3
//! against An et al. 1983 (seed 003 Table 3), by tendon excursion over each
//! coordinate's range: the validation of validation/arms-4.3/.
//!
//! `cargo run --release --example validate_arms [-- ../shared]` prints a
//! Markdown report (per cell: model, experimental mean and SD, error,
//! within 1 SD; RMSE and count per joint and overall).

use std::path::PathBuf;

/// ARMS names of the coordinates and muscles of the table's rows and
/// columns. RI, the first dorsal interosseous, has two heads in ARMS
/// (1stDI_MC1, 1stDI_MC2): their mean moment arm is scored.
const COORDS: [(&str, &str); 4] = [
    ("mcp_flex", "2mcp_flexion"),
    ("mcp_abd", "2mcp_abduction"),
    ("pip_flex", "2pm_flexion"),
    ("dip_flex", "2md_flexion"),
];
const MUSCLES: [(&str, &[&str]); 7] = [
    ("FDS", &["FDSI"]),
    ("FDP", &["FDPI"]),
    ("EC", &["EDCI"]),
    ("EI", &["EIP"]),
    ("RI", &["1stDI_MC1", "1stDI_MC2"]),
    ("LU", &["LUMI"]),
    ("UI", &["1stPI"]),
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let shared = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("../shared"));
    let model_path =
        shared.join("models/arms-hand-wrist-4.3/Hand_Wrist_Model_for_development.osim");
    let imp = digitus_osim::import_file(&model_path)?;
    let c = imp.model.compile()?;
    let s = &c.skeleton;
    let table = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("validation/an1983_index_moment_arms.csv"),
    )?;
    // mean tendon-excursion moment arm over the coordinate's range, mm:
    // −(L(q_max) − L(q_min))/(q_max − q_min), the average of −dL/dq
    let mean_arm = |muscle: &str, coord: &str| -> Result<f64, Box<dyn std::error::Error>> {
        let m = c.muscle(muscle)?;
        let k = c.coordinate(coord)?;
        let [lo, hi] = s.coordinates()[k.index()].range;
        let length = |v: f64| -> Result<f64, Box<dyn std::error::Error>> {
            let mut q = s.default_q();
            q[k.index()] = v;
            s.apply_couplers(&mut q);
            Ok(c.muscle_geometry(&s.poses(&q)?, m)?.length)
        };
        Ok(-(length(hi)? - length(lo)?) / (hi - lo) * 1e3)
    };
    println!(
        "| joint | muscle | ARMS 4.3 [mm] | An 1983 [mm] | SD | error | within 1 SD | AnyBody (seed 003) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let (mut sum2, mut n, mut within) = (0.0, 0, 0);
    let (mut any2, mut any_within) = (0.0, 0);
    for line in table
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("joint"))
    {
        let f: Vec<&str> = line.split(',').collect();
        let (joint, muscle) = (f[0], f[1]);
        let (exp, sd, anybody): (f64, f64, f64) = (f[2].parse()?, f[3].parse()?, f[4].parse()?);
        let coord = COORDS
            .iter()
            .find(|c| c.0 == joint)
            .map(|c| c.1)
            .ok_or("unknown joint")?;
        let names = MUSCLES
            .iter()
            .find(|m| m.0 == muscle)
            .map(|m| m.1)
            .ok_or("unknown muscle")?;
        let mut value = 0.0;
        for name in names {
            value += mean_arm(name, coord)? / names.len() as f64;
        }
        // the table counts adduction positive at the MCP; ARMS's
        // 2mcp_abduction is positive radially (abduction of the index), so
        // the table's abduction row is compared with its sign reversed
        let exp = if joint == "mcp_abd" { -exp } else { exp };
        let anybody = if joint == "mcp_abd" {
            -anybody
        } else {
            anybody
        };
        let err = value - exp;
        let ok = err.abs() <= sd;
        sum2 += err * err;
        any2 += (anybody - exp).powi(2);
        n += 1;
        within += usize::from(ok);
        any_within += usize::from((anybody - exp).abs() <= sd);
        println!(
            "| {joint} | {muscle} | {value:.2} | {exp:.1} | {sd:.1} | {err:+.2} | {} | {anybody:.2} |",
            if ok { "yes" } else { "no" }
        );
    }
    println!();
    println!(
        "ARMS 4.3: RMSE {:.2} mm, {within} of {n} cells within 1 SD. AnyBody (seed 003 'Model' rows): RMSE {:.2} mm, {any_within} of {n}.",
        (sum2 / n as f64).sqrt(),
        (any2 / n as f64).sqrt()
    );
    wrist(&shared)
}

/// The wrist rows (Loren et al. 1996 ranges) on ARMS 4.3 and MoBL-ARMS 4.1:
/// each muscle's mean moment arm about `flexion` and `deviation`, its
/// magnitude against the experimental range, its sign against the action.
/// In both models `deviation` is positive ulnarly (ECU, the ulnar
/// deviator, shortens as it grows), so it is compared with its sign
/// reversed in digitus' radial-positive convention.
fn wrist(shared: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    let table = std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("validation/loren1996_wrist_moment_arms.csv"))?;
    for (label, file) in [
        ("ARMS 4.3", "models/arms-hand-wrist-4.3/Hand_Wrist_Model_for_development.osim"),
        ("MoBL-ARMS 4.1", "models/mobl-arms-4.1/MOBL_ARMS_41.osim"),
    ] {
        let c = digitus_osim::import_file(&shared.join(file))?.model.compile()?;
        let s = &c.skeleton;
        println!();
        println!("### Wrist, {label} (Loren et al. 1996 ranges)");
        println!();
        println!("| joint | muscle | {label} [mm] | Loren 1996 range [mm] | error to range | in range | sign of action | AnyBody [mm] |");
        println!("|---|---|---|---|---|---|---|---|");
        let (mut sum2, mut n, mut inside) = (0.0, 0, 0);
        for line in table.lines().filter(|l| !l.starts_with('#') && !l.starts_with("joint")) {
            let f: Vec<&str> = line.split(',').collect();
            let (joint, muscle) = (f[0], f[1]);
            let (lo, hi, anybody, sign): (f64, f64, f64, f64) = (f[2].parse()?, f[3].parse()?, f[4].parse()?, f[5].parse()?);
            let (coord, flip) = if joint == "flex" { ("flexion", 1.0) } else { ("deviation", -1.0) };
            let m = c.muscle(muscle)?;
            let k = c.coordinate(coord)?;
            let [a, b] = s.coordinates()[k.index()].range;
            let length = |v: f64| -> Result<f64, Box<dyn std::error::Error>> {
                let mut q = s.default_q();
                q[k.index()] = v;
                s.apply_couplers(&mut q);
                Ok(c.muscle_geometry(&s.poses(&q)?, m)?.length)
            };
            let value = flip * -(length(b)? - length(a)?) / (b - a) * 1e3;
            let mag = value.abs();
            let err = if mag < lo { mag - lo } else if mag > hi { mag - hi } else { 0.0 };
            sum2 += err * err;
            n += 1;
            inside += usize::from(err == 0.0);
            let sign_ok = value * sign > 0.0;
            println!(
                "| {joint} | {muscle} | {value:.2} | {lo:.2}-{hi:.2} | {err:+.2} | {} | {} | {anybody:.2} |",
                if err == 0.0 { "yes" } else { "no" },
                if sign_ok { "right" } else { "WRONG" }
            );
        }
        println!();
        println!("{label}: distance to the experimental range RMS {:.2} mm, {inside} of {n} in range.", (sum2 / n as f64).sqrt());
    }
    Ok(())
}
