//! `digitus recruit`: muscle activations and forces over a motion, by
//! static optimisation on the inverse dynamics' active joint torques.

use crate::Report;
use crate::inverse::{Inputs, describe, torques, warnings};
use anyhow::{Context, Result};
use digitus_model::Model;
use digitus_recruit::{Criterion, Frame, Options, Reserves, recruit};
use serde_json::{Map, Value, json};
use std::fmt::Write as _;
use std::path::Path;

/// Run the inverse dynamics of `inputs.motion` on `model` and recruit its
/// muscles with `criterion` (`quadratic`, `minmax` or `power:P`), with
/// reserve actuators of optimal torque `reserves` [N·m] if given; write
/// `out/recruitment.sto` if `out` is given.
pub fn run(
    model: &Model,
    inputs: &Inputs,
    criterion: &str,
    reserves: Option<f64>,
    out: Option<&Path>,
) -> Result<Report> {
    let criterion = Criterion::parse(criterion).with_context(|| {
        format!("--criterion '{criterion}': expected quadratic, minmax or power:P (P >= 1)")
    })?;
    let reserves = reserves
        .map(|t| {
            if t.is_finite() && t > 0.0 {
                Ok(Reserves { optimal_torque: t })
            } else {
                anyhow::bail!("--reserves {t}: expected an optimal torque > 0 N·m")
            }
        })
        .transpose()?;
    let compiled = model.compile()?;
    let (id, smoothing, id_wall) = torques(&compiled, inputs)?;
    let frames: Vec<Frame> = id
        .frames
        .iter()
        .map(|f| Frame {
            time: f.time,
            q: f.q.clone(),
            qdot: f.qdot.clone(),
            torque: f.active.clone(),
        })
        .collect();
    let options = Options {
        criterion,
        reserves,
        ..Options::default()
    };
    let start = std::time::Instant::now();
    let r = recruit(&compiled, &frames, options)?;
    let wall = start.elapsed().as_secs_f64();
    let mut messages = warnings(&id);
    messages.push(format!(
        "{}: {} frames, inverse dynamics {:.3} s, recruitment {:.3} s",
        inputs.motion.display(),
        frames.len(),
        id_wall,
        wall
    ));
    let written = match out {
        Some(dir) => {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("{}: cannot create the folder", dir.display()))?;
            let path = dir.join("recruitment.sto");
            let text = digitus_motion::write_storage(&r.storage_table(&compiled)?)?;
            digitus_model::file::write_atomic(&path, text.as_bytes())?;
            messages.push(format!("wrote {}", path.display()));
            Some(path)
        }
        None => None,
    };
    let peak = |of: &dyn Fn(&digitus_recruit::FrameSolution) -> f64| {
        r.frames.iter().map(of).fold(0.0, f64::max)
    };
    let mut text = format!(
        "{} ({} frames; filter {}; criterion {}{})\n{:<8} {:>14} {:>12}\n",
        inputs.motion.display(),
        frames.len(),
        describe(&smoothing),
        r.options.criterion.name(),
        reserves.map_or(String::new(), |x| format!(
            ", reserves τ_opt {} N·m",
            x.optimal_torque
        )),
        "muscle",
        "peak force [N]",
        "peak activ."
    );
    let (mut forces, mut activations) = (Map::new(), Map::new());
    for (m, name) in r.muscles.iter().enumerate() {
        let f = peak(&|s| s.forces[m]);
        let a = peak(&|s| s.activations[m]);
        let _ = writeln!(text, "{name:<8} {f:>14.3} {a:>12.3}");
        forces.insert(name.clone(), r.frames.iter().map(|s| s.forces[m]).collect());
        activations.insert(
            name.clone(),
            r.frames.iter().map(|s| s.activations[m]).collect(),
        );
    }
    let max_residual = r.frames.iter().map(|s| s.residual).fold(0.0, f64::max);
    let max_reserve = r.frames.iter().map(|s| s.max_reserve()).fold(0.0, f64::max);
    let _ = writeln!(
        text,
        "largest moment imbalance {max_residual:.2e} N·m; largest reserve torque {max_reserve:.2e} N·m"
    );
    let mut reserve_json = Map::new();
    if reserves.is_some() {
        for &c in &r.balanced {
            reserve_json.insert(
                r.coordinates[c].clone(),
                r.frames.iter().map(|s| s.reserves[c]).collect(),
            );
        }
    }
    Ok(Report {
        text,
        json: json!({
            "criterion": r.options.criterion.name(),
            "muscles": r.muscles,
            "balanced_coordinates": r.balanced.iter().map(|&c| r.coordinates[c].clone()).collect::<Vec<_>>(),
            "time_s": r.frames.iter().map(|s| s.time).collect::<Vec<_>>(),
            "activations": Value::Object(activations),
            "forces_N": Value::Object(forces),
            "reserves_Nm": Value::Object(reserve_json),
            "max_residual_Nm": max_residual,
            "max_reserve_Nm": max_reserve,
            "warnings": id.warnings,
            "written": written,
            "wall_time_s": id_wall + wall,
        }),
        messages,
    })
}
