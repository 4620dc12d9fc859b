//! `digitus simulate`: run a protocol, write the trajectories, report.

use crate::Report;
use anyhow::{Context, Result};
use digitus_model::Model;
use digitus_motion::{Format, Metadata, Table};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::{Map, Value, json};
use std::fmt::Write as _;
use std::path::Path;

/// Simulate `protocol` on `model`; a progress bar on a terminal's stderr.
pub fn run(model: &Model, protocol: &Path, out: Option<&Path>) -> Result<Report> {
    let p = digitus_sim::protocol::read(protocol).map_err(anyhow::Error::msg)?;
    let bar = ProgressBar::with_draw_target(
        Some((p.duration * 1000.0).round() as u64),
        ProgressDrawTarget::stderr(),
    );
    bar.set_style(
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} ms simulated ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message(p.name.clone());
    let mut tick = |t: f64| bar.set_position((t * 1000.0).round() as u64);
    let start = std::time::Instant::now();
    let sim = digitus_sim::run::simulate(model, &p, Some(&mut tick))
        .map_err(anyhow::Error::msg)
        .with_context(|| format!("simulating {}", protocol.display()))?;
    bar.finish_and_clear();
    let wall = start.elapsed().as_secs_f64();
    let deg: Vec<Vec<f64>> = sim
        .coordinates
        .iter()
        .map(|q| q.iter().map(|x| x.to_degrees()).collect())
        .collect();
    let mut messages = vec![format!(
        "{}: {:.2} s simulated in {:.3} s ({:.0}x real time; {} steps, {} rejected)",
        p.name,
        p.duration,
        wall,
        p.duration / wall,
        sim.stats.steps,
        sim.stats.rejected
    )];
    // the chosen outputs beside the coordinates
    let mut labels = sim.names.clone();
    let mut rows = deg.clone();
    let mut extra = Map::new();
    let mut add = |key: &str, names: Vec<String>, values: &[Vec<f64>], suffix: &str| {
        let mut block = Map::new();
        for (k, name) in names.iter().enumerate() {
            let column: Vec<f64> = values.iter().map(|r| r[k]).collect();
            block.insert(name.clone(), json!(column));
            labels.push(format!("{name}{suffix}"));
            for (row, v) in rows.iter_mut().zip(&column) {
                row.push(*v);
            }
        }
        extra.insert(key.to_string(), Value::Object(block));
    };
    if p.output_passive_torques {
        add(
            "passive_torques_Nm",
            sim.names.clone(),
            &sim.passive_torques,
            "_passive_moment",
        );
    }
    if p.output_muscle_forces && !sim.muscle_names.is_empty() {
        add(
            "muscle_forces_N",
            sim.muscle_names.clone(),
            &sim.muscle_forces,
            "_tendon_force",
        );
        if !sim.muscle_state_names.is_empty() {
            add(
                "muscle_states",
                sim.muscle_state_names.clone(),
                &sim.muscle_states,
                "",
            );
        }
    }
    if let Some(out) = out {
        let table = Table::new(labels, Some(sim.times.clone()), rows)?.with_meta(Metadata {
            name: Some(p.name.clone()),
            in_degrees: Some(true),
            ..Metadata::default()
        });
        let format = Format::from_path(out).unwrap_or(Format::Storage);
        let text = format.write(&table)?;
        digitus_model::file::write_atomic(out, text.as_bytes())?;
        messages.push(format!("wrote {}", out.display()));
    }
    let mut coordinates = Map::new();
    for (k, name) in sim.names.iter().enumerate() {
        coordinates.insert(
            name.clone(),
            json!(deg.iter().map(|r| r[k]).collect::<Vec<_>>()),
        );
    }
    let mut text = format!(
        "{} ({} outputs over {:.2} s)\n",
        p.name,
        sim.times.len(),
        p.duration
    );
    let moving: Vec<usize> = (0..sim.names.len())
        .filter(|&k| {
            let first = deg[0][k];
            deg.iter().any(|r| (r[k] - first).abs() > 1e-9)
        })
        .collect();
    let _ = writeln!(
        text,
        "{:>8} {}",
        "time [s]",
        moving
            .iter()
            .map(|&k| format!("{:>14}", sim.names[k]))
            .collect::<String>()
    );
    let every = (sim.times.len() / 14).max(1);
    for (i, t) in sim.times.iter().enumerate() {
        if i % every == 0 || i + 1 == sim.times.len() {
            let _ = writeln!(
                text,
                "{t:8.3} {}",
                moving
                    .iter()
                    .map(|&k| format!("{:>14.2}", deg[i][k]))
                    .collect::<String>()
            );
        }
    }
    let _ = writeln!(text, "(degrees; moving coordinates only)");
    Ok(Report {
        text,
        json: Value::Object(
            [
                ("protocol".to_string(), json!(p.name)),
                ("time_s".to_string(), json!(sim.times)),
                ("coordinates".to_string(), Value::Object(coordinates)),
                (
                    "gravity_m_s2".to_string(),
                    json!([sim.gravity.x, sim.gravity.y, sim.gravity.z]),
                ),
                ("steps".to_string(), json!(sim.stats.steps)),
                (
                    "integrator".to_string(),
                    json!({
                        "steps": sim.stats.steps,
                        "rejected": sim.stats.rejected,
                        "newton_failures": sim.stats.newton_failures,
                        "derivative_evaluations": sim.stats.derivative_evaluations,
                        "jacobians": sim.stats.jacobians,
                        "factorisations": sim.stats.factorisations,
                        "newton_iterations": sim.stats.newton_iterations,
                    }),
                ),
                ("outputs".to_string(), Value::Object(extra)),
                ("wall_time_s".to_string(), json!(wall)),
                ("written".to_string(), json!(out)),
            ]
            .into_iter()
            .collect(),
        ),
        messages,
    })
}
