//! Moment arms of the imported ARMS hand-wrist model 4.3 against the
//! cadaver tables (crates/validate: An et al. 1983 for the index finger,
//! Loren et al. 1996 for the wrist, as in seed 003 Table 3), the wrist also
//! on MoBL-ARMS 4.1, and a sweep of every ARMS muscle over every coordinate
//! it crosses: the validation of validation/arms-4.3/.
//!
//! `cargo run --release --example validate_arms [-- ../shared]` prints a
//! Markdown report (per cell: model, experimental mean and SD, error,
//! within 1 SD, AnyBody; RMSE and count per group).

use digitus_validate::{NameMap, an_1983, loren_1996, score};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let shared = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("../shared"));
    let arms = digitus_osim::import_file(
        &shared.join("models/arms-hand-wrist-4.3/Hand_Wrist_Model_for_development.osim"),
    )?
    .model
    .compile()?;
    let mobl = digitus_osim::import_file(&shared.join("models/mobl-arms-4.1/MOBL_ARMS_41.osim"))?
        .model
        .compile()?;
    let names = NameMap::arms();
    for (label, model, table) in [
        ("ARMS 4.3", &arms, an_1983()?),
        ("ARMS 4.3", &arms, loren_1996()?),
        ("MoBL-ARMS 4.1", &mobl, loren_1996()?),
    ] {
        let g = score(model, &names, &table)?;
        println!();
        println!("### {}, {label} ({})", g.name, g.source);
        println!();
        println!(
            "| joint | muscle | {label} [mm] | experiment [mm] | SD or half range | error | within | AnyBody (seed 003) |"
        );
        println!("|---|---|---|---|---|---|---|---|");
        for c in &g.cells {
            println!("| {} |", c.columns().join(" | "));
        }
        println!();
        println!(
            "{label}: RMSE {:.2} mm, {} of {} within 1 SD (inside the range).{}",
            g.rmse_mm,
            g.within_sd,
            g.n,
            match (g.anybody_rmse_mm, g.anybody_within_sd) {
                (Some(r), Some(w)) => format!(" AnyBody: RMSE {r:.2} mm, {w} of {}.", g.n),
                _ => String::new(),
            }
        );
    }
    sweep(&arms)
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
