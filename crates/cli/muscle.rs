//! Muscle commands: the equilibrium state of one muscle at a posture, its
//! normalised curves (JSON and SVG plots), and the tendon-slack fit.

use crate::Report;
use crate::commands::posture;
use crate::plot::{Series, line_plot};
use anyhow::{Context, Result, bail};
use digitus_fit::slack::{FitSpec, Parameter, fit_passive};
use digitus_model::{CompiledModel, Model};
use digitus_muscle::{HillModel, HillMuscle, Millard2012, MuscleCurves, MuscleTendon, Status};
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::Path;

/// Sampled x and y of a curve.
type Samples = (Vec<f64>, Vec<f64>);

/// The Hill unit of muscle `name`.
fn unit(model: &CompiledModel, name: &str) -> Result<(usize, HillMuscle)> {
    let m = model.muscle(name).map_err(anyhow::Error::msg)?;
    let hill = model.muscles[m].hill.as_ref().with_context(|| {
        format!("muscle '{name}' has no Hill model ([muscle.hill] in the model file)")
    })?;
    Ok((
        m,
        HillMuscle::new(hill).with_context(|| format!("muscle '{name}'"))?,
    ))
}

/// `digitus muscle`: the static equilibrium at a posture.
pub fn state(model: &CompiledModel, name: &str, set: &[String], activation: f64) -> Result<Report> {
    let (m, u) = unit(model, name)?;
    let q = posture(model, set)?;
    let poses = model.skeleton.poses(&q)?;
    let g = model
        .muscle_geometry(&poses, m)
        .with_context(|| format!("muscle '{name}'"))?;
    let s = u
        .equilibrium(g.length, activation)
        .with_context(|| format!("muscle '{name}'"))?;
    let status = match s.status {
        Status::Converged => "converged",
        Status::FiberAtMinimum => "fibre at its minimum length",
        Status::Slack => "slack",
    };
    let mut text = String::new();
    let p = &u.params;
    let _ = writeln!(text, "{name} at activation {activation} ({status}):");
    let _ = writeln!(
        text,
        "  muscle-tendon length   {:8.2} mm",
        s.mt_length * 1e3
    );
    let _ = writeln!(
        text,
        "  fibre length           {:8.2} mm  ({:.3} optimal, optimal {:.1} mm)",
        s.fiber_length * 1e3,
        s.norm_fiber_length,
        p.optimal_fiber_length * 1e3
    );
    let _ = writeln!(
        text,
        "  pennation              {:8.2} deg",
        s.pennation.to_degrees()
    );
    let _ = writeln!(
        text,
        "  tendon length          {:8.2} mm  (strain {:.4}, slack {:.1} mm)",
        s.tendon_length * 1e3,
        s.tendon_strain,
        p.tendon_slack_length * 1e3
    );
    let _ = writeln!(text, "  fibre velocity         {:8.2} mm/s (static)", 0.0);
    let _ = writeln!(text, "  active fibre force     {:8.3} N", s.active_force);
    let _ = writeln!(text, "  passive fibre force    {:8.3} N", s.passive_force);
    let _ = writeln!(
        text,
        "  tendon force           {:8.3} N  (of F0 = {:.1} N)",
        s.tendon_force, p.max_isometric_force
    );
    Ok(Report {
        text,
        json: json!({
            "muscle": name,
            "activation": activation,
            "status": status,
            "mt_length_m": s.mt_length,
            "fiber_length_m": s.fiber_length,
            "norm_fiber_length": s.norm_fiber_length,
            "pennation_rad": s.pennation,
            "tendon_length_m": s.tendon_length,
            "tendon_strain": s.tendon_strain,
            "fiber_velocity_m_s": 0.0,
            "active_force_n": s.active_force,
            "passive_force_n": s.passive_force,
            "tendon_force_n": s.tendon_force,
            "residual_f0": s.residual,
        }),
        messages: vec![],
    })
}

/// `digitus muscle curves`: the four normalised curves sampled at
/// `points` points; SVG plots into `out` when given.
pub fn curves(
    model: &Model,
    name: Option<&str>,
    points: usize,
    out: Option<&Path>,
) -> Result<Report> {
    if points < 2 {
        bail!("--points must be at least 2, got {points}");
    }
    let (label, params) = match name {
        Some(n) => {
            let c = model.compile()?;
            let (_, u) = unit(&c, n)?;
            (n.to_string(), u.params)
        }
        None => (
            "OpenSim default Millard 2012".to_string(),
            MuscleTendon {
                max_isometric_force: 1.0,
                optimal_fiber_length: 0.1,
                tendon_slack_length: 0.2,
                pennation_at_optimal: 0.0,
                max_contraction_velocity: 10.0,
                activation: Default::default(),
                model: HillModel::Millard2012(Millard2012::default()),
            },
        ),
    };
    let u = HillMuscle::new(&params)?;
    let c = u.curves();
    let strain = match &params.model {
        HillModel::Millard2012(p) => p.tendon_force_length.strain_at_one_norm_force,
        HillModel::DeGrooteFregly2016(p) => p.tendon_strain_at_one_norm_force,
        _ => 0.049,
    };
    let sample = |lo: f64, hi: f64, f: &dyn Fn(f64) -> f64| -> (Vec<f64>, Vec<f64>) {
        (0..points)
            .map(|i| {
                let x = lo + (hi - lo) * i as f64 / (points - 1) as f64;
                (x, f(x))
            })
            .unzip()
    };
    // (JSON key, x label, y label, samples)
    let curves: [(&str, &str, &str, Samples); 4] = [
        (
            "active_force_length",
            "normalised fibre length",
            "active force / F0",
            sample(0.4, 1.9, &|x| c.active_force_length(x)[0]),
        ),
        (
            "passive_force_length",
            "normalised fibre length",
            "passive force / F0",
            sample(0.8, 1.9, &|x| c.fiber_force_length(x)[0]),
        ),
        (
            "force_velocity",
            "normalised fibre velocity (v / v_max, lengthening positive)",
            "force multiplier",
            sample(-1.0, 1.0, &|x| c.force_velocity(x)[0]),
        ),
        (
            "tendon_force_strain",
            "tendon strain",
            "tendon force / F0",
            sample(0.0, 1.3 * strain, &|x| c.tendon_force_length(1.0 + x)[0]),
        ),
    ];
    let mut json_out = serde_json::Map::new();
    let mut messages = Vec::new();
    for (key, xl, yl, (x, y)) in &curves {
        json_out.insert(key.to_string(), json!({"x": x, "y": y}));
        if let Some(dir) = out {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
            let svg = line_plot(
                &format!("{label}: {}", key.replace('_', " ")),
                xl,
                yl,
                &[Series {
                    label: key,
                    points: x.iter().copied().zip(y.iter().copied()).collect(),
                }],
            )?;
            let file = dir.join(format!("{key}.svg"));
            digitus_model::file::write_atomic(&file, svg.as_bytes())?;
            messages.push(format!("wrote {}", file.display()));
        }
    }
    let mut text = format!("normalised curves of {label} ({points} points each):\n");
    for (key, _, _, (x, y)) in &curves {
        let ymax = y.iter().copied().fold(f64::MIN, f64::max);
        let _ = writeln!(
            text,
            "  {key:22} x {:.3}..{:.3}, y up to {ymax:.3}",
            x[0],
            x[x.len() - 1]
        );
    }
    Ok(Report {
        text,
        json: Value::Object(json_out),
        messages,
    })
}

/// `digitus fit-slack`: tendon slack lengths (and optional other
/// parameters) from a passive-torque CSV.
pub fn fit_slack(
    model: &Model,
    data_file: &Path,
    muscles: &[String],
    parameters: &[String],
    regularisation: f64,
    out: Option<&Path>,
) -> Result<Report> {
    let data = digitus_fit::torques::read(data_file)?;
    let compiled = model.compile()?;
    let names: Vec<&str> = muscles.iter().map(String::as_str).collect();
    let mut spec = FitSpec::slack_lengths(&names);
    if !parameters.is_empty() {
        spec.parameters = parameters
            .iter()
            .map(|p| Parameter::parse(p).map_err(anyhow::Error::msg))
            .collect::<Result<_>>()?;
    }
    spec.regularisation = regularisation;
    let r = fit_passive(&compiled, &data, &spec)?;
    let mut text = format!(
        "{} measurements; RMS torque error {:.4} -> {:.4} N m; {} iterations, {}\n",
        r.measurements,
        r.rms_start,
        r.rms,
        r.iterations,
        if r.converged() {
            "converged"
        } else {
            "NOT converged (iteration limit)"
        }
    );
    let _ = writeln!(
        text,
        "| muscle | parameter | start | fitted | change [%] | ± SE |"
    );
    let _ = writeln!(text, "|---|---|---|---|---|---|");
    for f in &r.fitted {
        let (scale, unit) = match f.parameter {
            Parameter::TendonSlackLength => (1e3, "mm"),
            Parameter::MaxIsometricForce => (1.0, "N"),
        };
        let _ = writeln!(
            text,
            "| {} | {} | {:.2} {unit} | {:.2} {unit} | {:+.2} | {:.2} {unit}{} |",
            f.muscle,
            f.parameter.name(),
            f.start * scale,
            f.value * scale,
            f.change_percent,
            f.standard_error * scale,
            if f.at_bound { " (at bound)" } else { "" }
        );
    }
    let mut messages = Vec::new();
    if !r.converged() {
        messages.push("warning: the fit stopped at its iteration limit".to_string());
    }
    if let Some(out) = out {
        let mut fitted = model.clone();
        for f in &r.fitted {
            let h = fitted
                .muscles
                .iter_mut()
                .find(|m| m.name == f.muscle)
                .and_then(|m| m.hill.as_mut())
                .with_context(|| format!("muscle '{}'", f.muscle))?;
            match f.parameter {
                Parameter::TendonSlackLength => h.tendon_slack_length = f.value,
                Parameter::MaxIsometricForce => h.max_isometric_force = f.value,
            }
        }
        digitus_model::file::write(&fitted, out)?;
        messages.push(format!("wrote {}", out.display()));
    }
    Ok(Report {
        text,
        json: json!({
            "measurements": r.measurements,
            "rms_start_nm": r.rms_start,
            "rms_nm": r.rms,
            "iterations": r.iterations,
            "converged": r.converged(),
            "fitted": r.fitted.iter().map(|f| json!({
                "muscle": f.muscle,
                "parameter": f.parameter.name(),
                "unit": f.parameter.unit(),
                "start": f.start,
                "value": f.value,
                "change_percent": f.change_percent,
                "standard_error": f.standard_error,
                "at_bound": f.at_bound,
            })).collect::<Vec<_>>(),
            "written": out,
        }),
        messages,
    })
}
