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
    wrist(&shared)?;
    sweep(&c)
}

/// Every ARMS muscle over every coordinate it crosses (a non-zero moment arm
/// somewhere in the coordinate's range), in 0.5° steps with the other
/// coordinates at their defaults: the largest jump of length between
/// neighbouring steps beyond what the analytic moment arms at both ends
/// predict, |ΔL + ½(r₁ + r₂)Δθ|, and any evaluation that fails.
fn sweep(c: &digitus_model::CompiledModel) -> Result<(), Box<dyn std::error::Error>> {
    let s = &c.skeleton;
    let step = 0.5_f64.to_radians();
    let (mut worst, mut worst_at, mut pairs, mut evaluations) = (0.0_f64, String::new(), 0, 0);
    let mut failures = Vec::new();
    let mut jumps = Vec::new();
    for (mi, m) in c.muscles.iter().enumerate() {
        for (k, coord) in s.coordinates().iter().enumerate() {
            if s.is_coupled(digitus_body::CoordinateIndex(k)) {
                continue;
            }
            let [lo, hi] = coord.range;
            let n = ((hi - lo) / step).ceil() as usize;

            let mut crossed = false;
            let mut samples = Vec::with_capacity(n + 1);
            for i in 0..=n {
                let v = (lo + step * i as f64).min(hi);
                let mut q = s.default_q();
                q[k] = v;
                s.apply_couplers(&mut q);
                evaluations += 1;
                match c.muscle_geometry(&s.poses(&q)?, mi) {
                    Ok(g) => {
                        crossed |= g.moment_arms[k].abs() > 1e-9;
                        samples.push((v, g.length, g.moment_arms[k]));
                    }
                    Err(e) => {
                        failures.push(format!(
                            "{} at {} = {:.1}°: {e}",
                            m.name,
                            coord.name,
                            v.to_degrees()
                        ));
                        samples.clear();
                        break;
                    }
                }
            }
            if !crossed {
                continue;
            }
            pairs += 1;
            for w in samples.windows(2) {
                let ((v1, l1, r1), (v2, l2, r2)) = (w[0], w[1]);
                let jump = (l2 - l1 + 0.5 * (r1 + r2) * (v2 - v1)).abs();
                if jump > worst {
                    worst = jump;
                    worst_at = format!("{} over {} at {:.1}°", m.name, coord.name, v1.to_degrees());
                }
                if jump > 1e-4 {
                    jumps.push(format!(
                        "{} over {} at {:.1}°: {:.3} mm",
                        m.name,
                        coord.name,
                        v1.to_degrees(),
                        jump * 1e3
                    ));
                }
            }
        }
    }
    println!();
    println!("### Sweeps of every ARMS 4.3 muscle over every coordinate it crosses (0.5° steps)");
    println!();
    println!(
        "{pairs} muscle-coordinate pairs, {evaluations} evaluations; length jumps beyond the moment-arm prediction larger than 0.1 mm: {}; largest {:.4} mm ({worst_at}); failed evaluations: {}.",
        jumps.len(),
        worst * 1e3,
        failures.len()
    );
    for j in jumps.iter().take(20) {
        println!("- jump: {j}");
    }
    for f in failures.iter().take(20) {
        println!("- failed: {f}");
    }
    Ok(())
}

/// The wrist rows (Loren et al. 1996 ranges) on ARMS 4.3 and MoBL-ARMS 4.1:
/// each muscle's mean moment arm about `flexion` and `deviation`, its
/// magnitude against the experimental range, its sign against the action.
/// In both models `deviation` is positive ulnarly (ECU, the ulnar
/// deviator, shortens as it grows), so it is compared with its sign
/// reversed in digitus' radial-positive convention.
fn wrist(shared: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    let table = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("validation/loren1996_wrist_moment_arms.csv"),
    )?;
    for (label, file) in [
        (
            "ARMS 4.3",
            "models/arms-hand-wrist-4.3/Hand_Wrist_Model_for_development.osim",
        ),
        ("MoBL-ARMS 4.1", "models/mobl-arms-4.1/MOBL_ARMS_41.osim"),
    ] {
        let c = digitus_osim::import_file(&shared.join(file))?
            .model
            .compile()?;
        let s = &c.skeleton;
        println!();
        println!("### Wrist, {label} (Loren et al. 1996 ranges)");
        println!();
        println!(
            "| joint | muscle | {label} [mm] | Loren 1996 range [mm] | error to range | in range | sign of action | AnyBody [mm] |"
        );
        println!("|---|---|---|---|---|---|---|---|");
        let (mut sum2, mut n, mut inside) = (0.0, 0, 0);
        for line in table
            .lines()
            .filter(|l| !l.starts_with('#') && !l.starts_with("joint"))
        {
            let f: Vec<&str> = line.split(',').collect();
            let (joint, muscle) = (f[0], f[1]);
            let (lo, hi, anybody, sign): (f64, f64, f64, f64) =
                (f[2].parse()?, f[3].parse()?, f[4].parse()?, f[5].parse()?);
            let (coord, flip) = if joint == "flex" {
                ("flexion", 1.0)
            } else {
                ("deviation", -1.0)
            };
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
            let err = if mag < lo {
                mag - lo
            } else if mag > hi {
                mag - hi
            } else {
                0.0
            };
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
        println!(
            "{label}: distance to the experimental range RMS {:.2} mm, {inside} of {n} in range.",
            (sum2 / n as f64).sqrt()
        );
    }
    Ok(())
}
