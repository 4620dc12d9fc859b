//! Seed 002 (Binder-Markey & Murray 2017) Figure 3 with the default digitus
//! hand and with the ARMS hand-wrist model 4.3: the protocols of
//! validation/tenodesis/ (forearm pronated or supinated × extrinsic passive
//! forces length-dependent or replaced by single-joint curves; `digitus_*`
//! for the default hand), run with digitus-sim. Prints the Markdown table of
//! validation/tenodesis/README.md (with the convergence check: each case
//! rerun at half the tolerance) and writes one SVG plot of the angles per
//! case there, and one of the tendon forces for the cases with muscle
//! states.
//!
//! `cargo run --release --example tenodesis` (ARMS from `../shared`, or
//! `$DIGITUS_SHARED`; skipped without).

use digitus_cli::plot::{Series, line_plot};
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = std::env::var_os("DIGITUS_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared"));
    let file = root.join("models/arms-hand-wrist-4.3/Hand_Wrist_Model_for_development.osim");
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("validation/tenodesis");
    println!(
        "| model | case | MCP after the 1 s hold [deg] | MCP at 60° wrist flexion | PIP after the hold | PIP at the end | DIP after the hold | DIP at the end | wall time [s] | real-time factor | steps | largest change at half the tolerance [deg] |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    // the default digitus hand (embedded), then ARMS 4.3 if ../shared has it
    let cases = [
        "pronated",
        "supinated",
        "pronated_single_joint",
        "supinated_single_joint",
    ];
    let digitus = digitus_model::hand::default_hand();
    run_cases(
        "digitus",
        &digitus,
        &dir,
        &cases.map(|c| format!("digitus_{c}")),
        ["wrist_flex", "mcp2_flex", "pip2_flex", "dip2_flex"],
    )?;
    match digitus_osim::import_file(&file) {
        Ok(imp) => {
            let c = imp.model.compile()?;
            let wrist = c.coordinate("flexion")?;
            // the single-joint curves are sampled at the default posture:
            // the wrist's default must be seed 002's 0 deg
            assert!(c.skeleton.coordinates()[wrist.index()].default.abs() < 1e-6);
            run_cases(
                "ARMS 4.3",
                &imp.model,
                &dir,
                &cases.map(String::from),
                ["flexion", "2mcp_flexion", "2pm_flexion", "2md_flexion"],
            )?;
        }
        Err(e) => eprintln!("ARMS 4.3 skipped: {e}"),
    }
    Ok(())
}

/// Run the protocols `cases` (file stems in `dir`) on `model`, print one
/// table row each and write the plots; `coords` names the wrist, MCP, PIP
/// and DIP coordinates.
fn run_cases(
    label: &str,
    model: &digitus_model::Model,
    dir: &std::path::Path,
    cases: &[String],
    coords: [&str; 4],
) -> Result<(), Box<dyn std::error::Error>> {
    for case in cases {
        let case = case.as_str();
        let protocol = digitus_sim::protocol::read(&dir.join(format!("{case}.toml")))?;
        let t = std::time::Instant::now();
        let sim = digitus_sim::run::simulate(model, &protocol, None)?;
        let wall = t.elapsed().as_secs_f64();
        let mut finer = protocol.clone();
        finer.tolerance *= 0.5;
        let fine = digitus_sim::run::simulate(model, &finer, None)?;
        let k = |n: &str| sim.names.iter().position(|x| x == n).ok_or("coordinate");
        let (w, mcp, pip, dip) = (k(coords[0])?, k(coords[1])?, k(coords[2])?, k(coords[3])?);
        let at = |time: f64, c: usize| -> f64 {
            let i = sim
                .times
                .iter()
                .position(|t| *t >= time - 1e-9)
                .unwrap_or(sim.times.len() - 1);
            sim.coordinates[i][c].to_degrees()
        };
        let change = sim
            .coordinates
            .iter()
            .zip(&fine.coordinates)
            .flat_map(|(a, b)| [mcp, pip, dip].map(|c| (a[c] - b[c]).abs().to_degrees()))
            .fold(0.0, f64::max);
        println!(
            "| {label} | {case} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {wall:.2} | {:.1} | {} | {change:.1e} |",
            at(1.0, mcp),
            at(7.0, mcp),
            at(1.0, pip),
            at(7.0, pip),
            at(1.0, dip),
            at(7.0, dip),
            protocol.duration / wall,
            sim.stats.steps
        );
        let series = |label: &'static str, c: usize| Series {
            label,
            points: sim
                .times
                .iter()
                .zip(&sim.coordinates)
                .map(|(t, q)| (*t, q[c].to_degrees()))
                .collect(),
        };
        let svg = line_plot(
            &protocol.name,
            "time [s]",
            "angle [deg] (flexion positive)",
            &[
                series("wrist", w),
                series("MCP", mcp),
                series("PIP", pip),
                series("DIP", dip),
            ],
        )?;
        digitus_model::file::write_atomic(&dir.join(format!("{case}.svg")), svg.as_bytes())?;
        if !sim.muscle_state_names.is_empty() {
            let forces: Vec<Series> = sim
                .muscle_names
                .iter()
                .enumerate()
                .map(|(m, name)| Series {
                    label: name.as_str(),
                    points: sim
                        .times
                        .iter()
                        .zip(&sim.muscle_forces)
                        .map(|(t, f)| (*t, f[m]))
                        .collect(),
                })
                .collect();
            let svg = line_plot(
                &format!("{}: passive tendon forces", protocol.name),
                "time [s]",
                "tendon force [N]",
                &forces,
            )?;
            digitus_model::file::write_atomic(
                &dir.join(format!("{case}_forces.svg")),
                svg.as_bytes(),
            )?;
        }
    }
    Ok(())
}
