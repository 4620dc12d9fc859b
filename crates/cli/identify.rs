//! `digitus identify`: seed 000's PD parameters (Kᵖ, Kᵈ, Mᵐᵃˣ per joint)
//! from recorded flexion profiles, one trial or a folder of trials (with
//! the variability analysis); `digitus synth --experiment grasp-cohort`:
//! the synthetic cohort; `digitus study identification`: both methods on
//! the cohort against its truth.

use crate::Report;
use crate::args::MethodArg;
use crate::plot::{Series, line_plot};
use anyhow::{Context, Result, bail};
use digitus_control::PdOptions;
use digitus_control::analysis::{
    self, JointResult, TrialResult, correlations, digit_totals, joint_inertias, variability,
};
use digitus_control::cohort::{
    self, CohortOptions, CohortTrial, Parameter, flexion_joint, seed000_variability,
};
use digitus_control::descriptors::{Descriptors, descriptors};
use digitus_control::identify::{
    Identified, LsqOptions, Measured, SearchOptions, descriptor_estimate, least_squares,
    paper_search,
};
use digitus_inverse::Recorded;
use digitus_model::file::write_atomic;
use digitus_model::{CompiledModel, Model, Subject, scale_model};
use digitus_motion::{Format, Metadata, Table};
use rayon::prelude::*;
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Fewest samples a trial must have: the descriptors need 5 % and 95 %
/// crossings and a speed peak resolved by a few samples each side, and the
/// fit has 3 parameters per joint (a digitus choice).
pub const MIN_SAMPLES: usize = 10;
/// Smallest total displacement [deg] for a joint to count as moving: twice
/// the synthetic cohort's 0.5° noise SD (a digitus choice); a smaller
/// displacement leaves the descriptors to the noise.
pub const MIN_DISPLACEMENT_DEG: f64 = 1.0;
/// z of a two-sided 95 % normal interval.
const Z95: f64 = 1.959_963_984_540_054;

/// The command's inputs.
#[derive(Debug)]
pub struct Inputs<'a> {
    /// A motion file, or a folder of trials.
    pub motion: &'a Path,
    /// The method.
    pub method: MethodArg,
    /// Only these coordinates (default: the flexion coordinates of digits
    /// 2-5 in the file).
    pub joints: Option<&'a [String]>,
    /// Scale the model to this hand (single trial; a manifest's sizes win).
    pub hand: Option<Subject>,
    /// Largest number of LM iterations.
    pub max_iterations: usize,
    /// Output folder.
    pub out: Option<&'a Path>,
}

/// One identified trial with everything the reports need.
struct Outcome {
    source: String,
    subject: String,
    trial: String,
    measured: Measured,
    identified: Identified,
    measured_descriptors: Vec<Descriptors>,
    simulated_descriptors: Vec<Option<Descriptors>>,
    inertias: Vec<f64>,
    warnings: Vec<String>,
    wall: f64,
}

impl Outcome {
    fn result(&self) -> TrialResult {
        TrialResult {
            subject: self.subject.clone(),
            trial: self.trial.clone(),
            joints: self
                .identified
                .joints
                .iter()
                .zip(&self.measured_descriptors)
                .zip(&self.inertias)
                .map(|((j, d), i)| JointResult {
                    control: j.clone(),
                    peak_velocity: d.peak_velocity,
                    inertia: *i,
                })
                .collect(),
        }
    }

    /// Overall RMSE over every joint and sample [rad].
    fn overall_rmse(&self) -> f64 {
        let n = self.identified.rmse.len().max(1) as f64;
        (self.identified.rmse.iter().map(|r| r * r).sum::<f64>() / n).sqrt()
    }
}

/// The model for a trial: scaled to `hand` if given.
fn trial_model(model: &Model, hand: Option<Subject>) -> Result<CompiledModel> {
    let m = match hand {
        Some(h) => scale_model(model, h)?,
        None => model.clone(),
    };
    Ok(m.compile()?)
}

/// Read `path`, choose the controlled joints, identify.
fn identify_file(
    model: &CompiledModel,
    path: &Path,
    inputs: &Inputs,
    (subject, trial): (String, String),
) -> Result<Outcome> {
    let source = path.display().to_string();
    let recorded = Recorded::read(model, path)?;
    let names: Vec<String> = model
        .skeleton
        .coordinates()
        .iter()
        .map(|c| c.name.clone())
        .collect();
    let given: Vec<&str> = recorded
        .given
        .iter()
        .map(|c| names[c.index()].as_str())
        .collect();
    let candidates: Vec<&str> = match inputs.joints {
        Some(list) => {
            for j in list {
                if !given.contains(&j.as_str()) {
                    bail!(
                        "{source}: --joints '{j}' is not a coordinate of the file (it has: {})",
                        given.join(", ")
                    );
                }
            }
            list.iter().map(String::as_str).collect()
        }
        None => given
            .iter()
            .copied()
            .filter(|n| flexion_joint(n).is_some())
            .collect(),
    };
    if candidates.is_empty() {
        bail!(
            "{source}: no flexion coordinate of digits 2-5 (mcp/pip/dip 2-5 _flex) in the file (it has: {})",
            given.join(", ")
        );
    }
    let n = recorded.time.len();
    if n < MIN_SAMPLES {
        bail!("{source}: {n} samples; the identification needs at least {MIN_SAMPLES}");
    }
    let mut warnings = Vec::new();
    let mut controlled = Vec::new();
    let mut angles = Vec::new();
    let mut still = Vec::new();
    for name in candidates {
        let c = model.coordinate(name).map_err(anyhow::Error::msg)?;
        let a: Vec<f64> = recorded.q.iter().map(|r| r[c.index()]).collect();
        let moved = (a[n - 1] - a[0]).to_degrees();
        if moved.abs() < MIN_DISPLACEMENT_DEG {
            still.push(format!("{name} ({moved:.2} deg)"));
            continue;
        }
        controlled.push(name.to_string());
        angles.push(a);
    }
    if controlled.is_empty() {
        bail!(
            "{source}: no movement: every joint's displacement from the first to the last sample is below {MIN_DISPLACEMENT_DEG} deg: {}",
            still.join(", ")
        );
    }
    if !still.is_empty() {
        warnings.push(format!(
            "{source}: held (displacement below {MIN_DISPLACEMENT_DEG} deg): {}",
            still.join(", ")
        ));
    }
    let measured = Measured {
        times: recorded.time.clone(),
        names: controlled,
        angles,
        terminal: None,
    };
    let base = recorded.q[0].clone();
    let start = std::time::Instant::now();
    let guess = descriptor_estimate(model, &measured, Some(&base))
        .with_context(|| format!("{source}: the start estimate"))?;
    let pd = PdOptions::default();
    let identified = match inputs.method {
        MethodArg::Paper => paper_search(
            model,
            &measured,
            &guess,
            Some(&base),
            &pd,
            &SearchOptions::default(),
        ),
        MethodArg::Lsq => least_squares(
            model,
            &measured,
            &guess,
            Some(&base),
            &pd,
            &LsqOptions {
                max_iterations: inputs.max_iterations,
                ..LsqOptions::default()
            },
        ),
    }
    .with_context(|| format!("{source}: identification"))?;
    let wall = start.elapsed().as_secs_f64();
    let measured_descriptors = measured
        .angles
        .iter()
        .zip(&measured.names)
        .map(|(a, n)| descriptors(&measured.times, a).with_context(|| format!("{source}: {n}")))
        .collect::<Result<Vec<_>>>()?;
    let simulated_descriptors = identified
        .simulated
        .angles
        .iter()
        .map(|a| descriptors(&identified.simulated.times, a).ok())
        .collect();
    let inertias = joint_inertias(model, &measured.names, &base)?;
    Ok(Outcome {
        source,
        subject,
        trial,
        measured,
        identified,
        measured_descriptors,
        simulated_descriptors,
        inertias,
        warnings,
        wall,
    })
}

fn descriptors_json(d: Option<&Descriptors>) -> Value {
    d.map_or(Value::Null, |d| {
        json!({
            "t_init_s": d.t_init,
            "t_rise_s": d.t_rise,
            "t_peak_s": d.t_peak,
            "peak_velocity_deg_s": d.peak_velocity.to_degrees(),
        })
    })
}

/// A 95 % interval from the log-parameter standard error (the fit works in
/// log-parameters): [p e^(−z σ/p), p e^(z σ/p)].
fn interval(p: f64, se: f64) -> Option<[f64; 2]> {
    let s = se / p;
    s.is_finite()
        .then(|| [p * (-Z95 * s).exp(), p * (Z95 * s).exp()])
}

fn outcome_json(o: &Outcome, method: MethodArg) -> Value {
    let id = &o.identified;
    let result = o.result();
    let joints: Vec<Value> = id
        .joints
        .iter()
        .enumerate()
        .map(|(k, j)| {
            let se = id.standard_errors.as_ref().map(|s| s[k]);
            let undetermined: Vec<&str> = Parameter::ALL
                .iter()
                .map(|p| p.name())
                .filter(|p| id.undetermined.contains(&format!("{}.{p}", j.coordinate)))
                .collect();
            let values = [j.kp, j.kd, j.m_max];
            let ci = se.map(|s| {
                let mut m = serde_json::Map::new();
                for (a, p) in Parameter::ALL.iter().enumerate() {
                    m.insert(p.name().into(), json!(interval(values[a], s[a])));
                }
                Value::Object(m)
            });
            let r = &result.joints[k];
            json!({
                "coordinate": j.coordinate,
                "kp_Nm_per_rad": j.kp,
                "kd_Nms_per_rad": j.kd,
                "m_max_Nm": j.m_max,
                "initial_deg": j.initial.to_degrees(),
                "terminal_deg": j.terminal.to_degrees(),
                "standard_errors": se.map(|s| json!({"kp": s[0], "kd": s[1], "m_max": s[2]})),
                "ci95": ci,
                "undetermined": undetermined,
                "rmse_deg": id.rmse[k].to_degrees(),
                "descriptors": {
                    "measured": descriptors_json(o.measured_descriptors.get(k)),
                    "simulated": descriptors_json(o.simulated_descriptors[k].as_ref()),
                },
                "inertia_kg_m2": r.inertia,
                "ke_J": r.kinetic_energy(),
                "wi_J": r.work(),
            })
        })
        .collect();
    let digits: Vec<Value> = digit_totals(&result)
        .into_iter()
        .map(|(d, tke, twi)| json!({"digit": d, "tke_J": tke, "twi_J": twi}))
        .collect();
    json!({
        "motion": o.source,
        "subject": o.subject,
        "trial": o.trial,
        "method": method_name(method),
        "joints": joints,
        "digits": digits,
        "rmse_deg": o.overall_rmse().to_degrees(),
        "iterations": id.iterations,
        "simulations": id.simulations,
        "wall_time_s": o.wall,
        "warnings": o.warnings,
    })
}

fn method_name(m: MethodArg) -> &'static str {
    match m {
        MethodArg::Paper => "paper",
        MethodArg::Lsq => "lsq",
    }
}

fn outcome_text(o: &Outcome, method: MethodArg) -> String {
    let id = &o.identified;
    let mut t = format!(
        "{} ({} method, {} joints, {} samples): RMSE {:.2} deg overall, {} iterations, {} simulations, {:.1} s\n",
        o.source,
        method_name(method),
        id.joints.len(),
        o.measured.times.len(),
        o.overall_rmse().to_degrees(),
        id.iterations,
        id.simulations,
        o.wall
    );
    let _ = writeln!(
        t,
        "{:<11} {:>12} {:>12} {:>12} {:>9}  descriptors T_init/T_rise/T_peak [ms] measured | simulated",
        "joint", "Kp [mNm/rad]", "Kd [mNms/rad]", "Mmax [mNm]", "RMSE [deg]"
    );
    for (k, j) in id.joints.iter().enumerate() {
        let se = id.standard_errors.as_ref().map(|s| s[k]);
        let cell = |v: f64, a: usize| {
            let flag =
                id.undetermined
                    .contains(&format!("{}.{}", j.coordinate, Parameter::ALL[a].name()));
            match se {
                _ if flag => format!("{:.3} (undet.)", v * 1e3),
                Some(s) => format!("{:.3}±{:.3}", v * 1e3, Z95 * s[a] * 1e3),
                None => format!("{:.3}", v * 1e3),
            }
        };
        let ms = |d: Option<&Descriptors>| {
            d.map_or("-".into(), |d| {
                format!(
                    "{:.0}/{:.0}/{:.0}",
                    d.t_init * 1e3,
                    d.t_rise * 1e3,
                    d.t_peak * 1e3
                )
            })
        };
        let _ = writeln!(
            t,
            "{:<11} {:>12} {:>12} {:>12} {:>9.2}  {} | {}",
            j.coordinate,
            cell(j.kp, 0),
            cell(j.kd, 1),
            cell(j.m_max, 2),
            id.rmse[k].to_degrees(),
            ms(o.measured_descriptors.get(k)),
            ms(o.simulated_descriptors[k].as_ref())
        );
    }
    if se_given(id) {
        let _ = writeln!(t, "(± : 95 % interval half-width from the fit's Jacobian)");
    }
    t
}

fn se_given(id: &Identified) -> bool {
    id.standard_errors.is_some()
}

/// Write the parameter table, the simulated .sto and one SVG per digit
/// into `dir`; the files written.
fn write_outcome(o: &Outcome, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let id = &o.identified;
    let mut written = Vec::new();
    // parameters
    let mut csv = String::from(
        "coordinate,kp [N m/rad],kp_se [N m/rad],kd [N m s/rad],kd_se [N m s/rad],m_max [N m],m_max_se [N m],initial [deg],terminal [deg],rmse [deg],undetermined\n",
    );
    for (k, j) in id.joints.iter().enumerate() {
        let se = id.standard_errors.as_ref().map_or([f64::NAN; 3], |s| s[k]);
        let und: Vec<&str> = Parameter::ALL
            .iter()
            .map(|p| p.name())
            .filter(|p| id.undetermined.contains(&format!("{}.{p}", j.coordinate)))
            .collect();
        let _ = writeln!(
            csv,
            "{},{:e},{:e},{:e},{:e},{:e},{:e},{},{},{},{}",
            j.coordinate,
            j.kp,
            se[0],
            j.kd,
            se[1],
            j.m_max,
            se[2],
            j.initial.to_degrees(),
            j.terminal.to_degrees(),
            id.rmse[k].to_degrees(),
            und.join(" ")
        );
    }
    let p = dir.join("parameters.csv");
    write_atomic(&p, csv.as_bytes())?;
    written.push(p);
    // simulated angles
    let g = &id.simulated;
    let rows: Vec<Vec<f64>> = (0..g.times.len())
        .map(|i| g.angles.iter().map(|a| a[i].to_degrees()).collect())
        .collect();
    let table = Table::new(g.names.clone(), Some(g.times.clone()), rows)?.with_meta(Metadata {
        name: Some(format!("{} simulated", o.source)),
        in_degrees: Some(true),
        ..Metadata::default()
    });
    let p = dir.join("simulated.sto");
    write_atomic(&p, Format::Storage.write(&table)?.as_bytes())?;
    written.push(p);
    // plots per digit (seed 000 Figs. 3-4: measured and simulated)
    let mut digits: Vec<usize> = Vec::new();
    for n in &g.names {
        let d = flexion_joint(n).map_or(0, |x| x.1);
        if !digits.contains(&d) {
            digits.push(d);
        }
    }
    for d in digits {
        let labels: Vec<(usize, String, String)> = g
            .names
            .iter()
            .enumerate()
            .filter(|(_, n)| flexion_joint(n).map_or(0, |x| x.1) == d)
            .map(|(k, n)| (k, format!("{n} measured"), format!("{n} simulated")))
            .collect();
        let mut series = Vec::new();
        for (k, lm, ls) in &labels {
            let pts = |a: &[f64]| -> Vec<(f64, f64)> {
                g.times
                    .iter()
                    .zip(a)
                    .map(|(t, v)| (*t, v.to_degrees()))
                    .collect()
            };
            series.push(Series {
                label: lm,
                points: pts(&o.measured.angles[*k]),
            });
            series.push(Series {
                label: ls,
                points: pts(&g.angles[*k]),
            });
        }
        let title = if d == 0 {
            "measured vs simulated".to_string()
        } else {
            format!("digit {d}: measured vs simulated")
        };
        let svg = line_plot(&title, "time [s]", "flexion [deg]", &series)?;
        let p = dir.join(if d == 0 {
            "angles.svg".to_string()
        } else {
            format!("angles_digit{d}.svg")
        });
        write_atomic(&p, svg.as_bytes())?;
        written.push(p);
    }
    Ok(written)
}

/// A trial of a batch: its file, subject and trial labels, hand size.
struct Entry {
    path: PathBuf,
    subject: String,
    trial: String,
    hand: Option<Subject>,
}

/// The manifest of a trial folder.
pub const MANIFEST: &str = "trials.csv";

/// The trials of `dir`: from `dir/trials.csv` (columns `file`, `subject`,
/// `trial`, optionally `hand_length [mm]` and `hand_breadth [mm]`), else
/// every .mot and .sto file named `SUBJECT_TRIAL`.
fn entries(dir: &Path) -> Result<Vec<Entry>> {
    let manifest = dir.join(MANIFEST);
    if manifest.is_file() {
        let text = std::fs::read_to_string(&manifest)
            .with_context(|| format!("reading {}", manifest.display()))?;
        let mut lines = text.lines().enumerate();
        let header: Vec<&str> = lines
            .next()
            .map(|(_, l)| l.split(',').map(str::trim).collect())
            .unwrap_or_default();
        let col = |name: &str| header.iter().position(|h| *h == name);
        let (Some(cf), Some(cs), Some(ct)) = (col("file"), col("subject"), col("trial")) else {
            bail!(
                "{}: line 1: expected the columns file, subject, trial",
                manifest.display()
            );
        };
        let (hl, hb) = (col("hand_length [mm]"), col("hand_breadth [mm]"));
        let mut out = Vec::new();
        for (i, line) in lines {
            if line.trim().is_empty() {
                continue;
            }
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            let get = |k: usize| {
                f.get(k).copied().with_context(|| {
                    format!("{}: line {}: too few fields", manifest.display(), i + 1)
                })
            };
            let hand = match (hl, hb) {
                (Some(a), Some(b)) => {
                    let mm = |k: usize| -> Result<f64> {
                        let v = get(k)?;
                        v.parse::<f64>().map_err(|_| {
                            anyhow::anyhow!(
                                "{}: line {}: '{v}' is not a number of millimetres",
                                manifest.display(),
                                i + 1
                            )
                        })
                    };
                    Some(
                        Subject::new(mm(a)? * 1e-3, mm(b)? * 1e-3)
                            .with_context(|| format!("{}: line {}", manifest.display(), i + 1))?,
                    )
                }
                _ => None,
            };
            out.push(Entry {
                path: dir.join(get(cf)?),
                subject: get(cs)?.to_string(),
                trial: get(ct)?.to_string(),
                hand,
            });
        }
        if out.is_empty() {
            bail!("{}: no trials listed", manifest.display());
        }
        return Ok(out);
    }
    let mut out = Vec::new();
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| e.eq_ignore_ascii_case("mot") || e.eq_ignore_ascii_case("sto"))
        })
        .collect();
    files.sort();
    for p in files {
        let stem = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let Some((s, t)) = stem.rsplit_once('_') else {
            bail!(
                "{}: no subject and trial in the name (expected SUBJECT_TRIAL.mot, or a {MANIFEST} manifest in the folder)",
                p.display()
            );
        };
        out.push(Entry {
            subject: s.to_string(),
            trial: t.to_string(),
            path: p.clone(),
            hand: None,
        });
    }
    if out.is_empty() {
        bail!(
            "{}: no .mot or .sto trials and no {MANIFEST}",
            dir.display()
        );
    }
    Ok(out)
}

fn progress(len: usize, what: &str) -> indicatif::ProgressBar {
    use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
    use std::io::IsTerminal;
    let bar = if std::io::stderr().is_terminal() {
        ProgressBar::with_draw_target(Some(len as u64), ProgressDrawTarget::stderr())
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(&format!(
            "{what} [{{bar:40}}] {{pos}}/{{len}} ({{elapsed}}, {{eta}} left)"
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// Run `digitus identify`.
pub fn run(model: &Model, inputs: &Inputs) -> Result<Report> {
    if inputs.motion.is_dir() {
        return batch(model, inputs);
    }
    let stem = inputs
        .motion
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    // the trial's entry in a manifest beside it: its labels and hand size
    let listed = inputs
        .motion
        .parent()
        .filter(|d| d.join(MANIFEST).is_file())
        .map(entries)
        .transpose()?
        .and_then(|list| {
            list.into_iter()
                .find(|e| e.path.file_name() == inputs.motion.file_name())
        });
    let mut messages = Vec::new();
    let hand = match (inputs.hand, listed.as_ref().and_then(|e| e.hand)) {
        (Some(h), _) => Some(h),
        (None, Some(h)) => {
            messages.push(format!(
                "the model scaled to hand length {:.1} mm, breadth {:.1} mm ({MANIFEST} beside the trial)",
                h.hand_length * 1e3,
                h.hand_breadth * 1e3
            ));
            Some(h)
        }
        (None, None) => None,
    };
    let labels = listed.map_or((String::new(), stem), |e| (e.subject, e.trial));
    let compiled = trial_model(model, hand)?;
    let o = identify_file(&compiled, inputs.motion, inputs, labels)?;
    messages.extend(o.warnings.iter().map(|w| format!("warning: {w}")));
    let mut json = outcome_json(&o, inputs.method);
    let mut written = Vec::new();
    if let Some(dir) = inputs.out {
        written = write_outcome(&o, dir)?;
        for p in &written {
            messages.push(format!("wrote {}", p.display()));
        }
    }
    json["written"] = json!(written);
    Ok(Report {
        text: outcome_text(&o, inputs.method),
        json,
        messages,
    })
}

fn batch(model: &Model, inputs: &Inputs) -> Result<Report> {
    let list = entries(inputs.motion)?;
    let bar = progress(list.len(), "identify");
    let outcomes: Vec<Outcome> = list
        .par_iter()
        .map(|e| {
            let compiled = trial_model(model, e.hand.or(inputs.hand))
                .with_context(|| format!("{}: the model", e.path.display()))?;
            let o = identify_file(
                &compiled,
                &e.path,
                inputs,
                (e.subject.clone(), e.trial.clone()),
            );
            bar.inc(1);
            o
        })
        .collect::<Result<Vec<_>>>()?;
    bar.finish_and_clear();
    let results: Vec<TrialResult> = outcomes.iter().map(Outcome::result).collect();
    let mut messages = Vec::new();
    for o in &outcomes {
        messages.extend(o.warnings.iter().map(|w| format!("warning: {w}")));
    }
    let var = match variability(&results) {
        Ok(v) => v,
        Err(e) => {
            messages.push(format!("warning: no variability analysis: {e}"));
            Vec::new()
        }
    };
    let corr = match correlations(&results) {
        Ok(c) => Some(c),
        Err(e) => {
            messages.push(format!("warning: no correlations: {e}"));
            None
        }
    };
    let mut written = Vec::new();
    if let Some(dir) = inputs.out {
        for o in &outcomes {
            let sub = dir.join(format!("{}_{}", o.subject, o.trial));
            written.extend(write_outcome(o, &sub)?);
        }
        let mut csv = String::from(
            "subject,trial,coordinate,kp [N m/rad],kd [N m s/rad],m_max [N m],initial [deg],terminal [deg],peak_velocity [deg/s],inertia [kg m2],ke [J],wi [J],rmse [deg]\n",
        );
        for (o, r) in outcomes.iter().zip(&results) {
            for (k, j) in r.joints.iter().enumerate() {
                let _ = writeln!(
                    csv,
                    "{},{},{},{:e},{:e},{:e},{},{},{},{:e},{:e},{:e},{}",
                    r.subject,
                    r.trial,
                    j.control.coordinate,
                    j.control.kp,
                    j.control.kd,
                    j.control.m_max,
                    j.control.initial.to_degrees(),
                    j.control.terminal.to_degrees(),
                    j.peak_velocity.to_degrees(),
                    j.inertia,
                    j.kinetic_energy(),
                    j.work(),
                    o.identified.rmse[k].to_degrees()
                );
            }
        }
        let p = dir.join("parameters.csv");
        write_atomic(&p, csv.as_bytes())?;
        written.push(p);
        let mut csv = String::from("subject,trial,digit,tke [J],twi [J]\n");
        for r in &results {
            for (d, tke, twi) in digit_totals(r) {
                let _ = writeln!(csv, "{},{},{d},{tke:e},{twi:e}", r.subject, r.trial);
            }
        }
        let p = dir.join("indices.csv");
        write_atomic(&p, csv.as_bytes())?;
        written.push(p);
        if !var.is_empty() {
            let mut csv = String::from(
                "coordinate,parameter,unit,v_intra,v_inter,v_inter/v_intra,seed000_v_inter/v_intra\n",
            );
            for v in &var {
                let _ = writeln!(
                    csv,
                    "{},{},{},{:e},{:e},{},{}",
                    v.coordinate,
                    v.parameter,
                    unit_of(&v.parameter),
                    v.intra,
                    v.inter,
                    v.inter / v.intra,
                    paper_ratio(&v.coordinate, &v.parameter)
                        .map_or(String::new(), |r| format!("{r:.3}"))
                );
            }
            let p = dir.join("variability.csv");
            write_atomic(&p, csv.as_bytes())?;
            written.push(p);
        }
        for p in &written {
            messages.push(format!("wrote {}", p.display()));
        }
    }
    let mut text = format!(
        "{} trials of {} subjects ({} method)\n",
        outcomes.len(),
        results
            .iter()
            .map(|r| r.subject.as_str())
            .collect::<std::collections::BTreeSet<_>>()
            .len(),
        method_name(inputs.method)
    );
    for o in &outcomes {
        let _ = writeln!(
            text,
            "  {} {}: RMSE {:.2} deg ({})",
            o.subject,
            o.trial,
            o.overall_rmse().to_degrees(),
            o.source
        );
    }
    if !var.is_empty() {
        let _ = writeln!(
            text,
            "variability (Kp, Kd normalised by peak speed squared; seed 000 eqs. 7-8):"
        );
        for v in &var {
            let _ = writeln!(
                text,
                "  {:<10} {:<6} V_intra {:.3e}  V_inter {:.3e}  ratio {:.2}{}",
                v.coordinate,
                v.parameter,
                v.intra,
                v.inter,
                v.inter / v.intra,
                paper_ratio(&v.coordinate, &v.parameter)
                    .map_or(String::new(), |r| format!(" (seed 000: {r:.2})"))
            );
        }
    }
    let json = json!({
        "method": method_name(inputs.method),
        "trials": outcomes.iter().map(|o| outcome_json(o, inputs.method)).collect::<Vec<_>>(),
        "variability": var.iter().map(|v| json!({
            "coordinate": v.coordinate,
            "parameter": v.parameter,
            "unit": unit_of(&v.parameter),
            "v_intra": v.intra,
            "v_inter": v.inter,
            "seed000_ratio": paper_ratio(&v.coordinate, &v.parameter),
        })).collect::<Vec<_>>(),
        "correlations": corr.as_ref().map(|(j, d)| json!({
            "joints": j,
            "tke_vs_twi": d.iter().map(|(d, r)| json!({"digit": d, "r": r})).collect::<Vec<_>>(),
        })),
        "written": written,
    });
    Ok(Report {
        text,
        json,
        messages,
    })
}

/// The unit of a parameter as the variability tables give it.
fn unit_of(parameter: &str) -> &'static str {
    match parameter {
        "kp" => "N m s2/rad3 (Kp / peak speed^2)",
        "kd" => "N m s3/rad3 (Kd / peak speed^2)",
        _ => "N m",
    }
}

/// Seed 000's V_inter/V_intra (Tables 2-4) for a coordinate and parameter.
fn paper_ratio(coordinate: &str, parameter: &str) -> Option<f64> {
    let (joint, digit) = flexion_joint(coordinate)?;
    let p = *Parameter::ALL.iter().find(|p| p.name() == parameter)?;
    seed000_variability(p, joint, digit).map(|(a, b)| b / a)
}

/// Hand sizes (length, breadth) of an ANSUR II-style CSV: columns
/// `handlength` and `handbreadth` [mm] (Gordon et al. 2014's names).
pub fn read_hand_sizes(path: &Path) -> Result<Vec<Subject>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines().enumerate();
    let header: Vec<&str> = lines
        .next()
        .map(|(_, l)| l.split(',').map(str::trim).collect())
        .unwrap_or_default();
    let col = |n: &str| header.iter().position(|h| h.eq_ignore_ascii_case(n));
    let (Some(cl), Some(cb)) = (col("handlength"), col("handbreadth")) else {
        bail!(
            "{}: line 1: expected the columns handlength and handbreadth [mm] (ANSUR II)",
            path.display()
        );
    };
    let mut out = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let mm = |k: usize| -> Result<f64> {
            f.get(k)
                .and_then(|v| v.parse::<f64>().ok())
                .with_context(|| {
                    format!(
                        "{}: line {}: column {} is not a number of millimetres",
                        path.display(),
                        i + 1,
                        header[k]
                    )
                })
        };
        out.push(
            Subject::new(mm(cl)? * 1e-3, mm(cb)? * 1e-3)
                .with_context(|| format!("{}: line {}", path.display(), i + 1))?,
        );
    }
    if out.is_empty() {
        bail!("{}: no subjects", path.display());
    }
    Ok(out)
}

/// The hand-size data: `given`, else `$DIGITUS_SHARED` or `../shared`
/// (from the working folder) `/data/ansur-ii/ANSUR_II_hand_subset.csv`.
pub fn hand_data_path(given: Option<&Path>) -> Result<PathBuf> {
    if let Some(p) = given {
        return Ok(p.to_path_buf());
    }
    let tail = Path::new("data/ansur-ii/ANSUR_II_hand_subset.csv");
    let root = std::env::var_os("DIGITUS_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("../shared"));
    let p = root.join(tail);
    if p.is_file() {
        Ok(p)
    } else {
        bail!(
            "no hand-size data at {}: give --hand-data FILE (a CSV with handlength and handbreadth [mm], e.g. ANSUR II's) or set DIGITUS_SHARED",
            p.display()
        )
    }
}

/// The cohort's options from the command line (see [`cohort_args`]).
pub struct CohortArgs<'a> {
    /// Subjects.
    pub subjects: usize,
    /// Trials per subject.
    pub trials: usize,
    /// Digits.
    pub digits: &'a [usize],
    /// Trial length [s].
    pub duration: f64,
    /// Hand-size data (CSV).
    pub hand_data: Option<&'a Path>,
    /// Random seed.
    pub seed: u64,
}

/// [`CohortArgs`] from its fields in order.
pub fn cohort_args<'a>(
    (subjects, trials): (usize, usize),
    digits: &'a [usize],
    duration: f64,
    hand_data: Option<&'a Path>,
    seed: u64,
) -> CohortArgs<'a> {
    CohortArgs {
        subjects,
        trials,
        digits,
        duration,
        hand_data,
        seed,
    }
}

fn cohort(model: &Model, a: &CohortArgs) -> Result<(Vec<CohortTrial>, PathBuf)> {
    let data = hand_data_path(a.hand_data)?;
    let all = read_hand_sizes(&data)?;
    let hands = cohort::sample_hands(&all, a.subjects, a.seed)?;
    let mut options = CohortOptions::seed000(hands, a.seed);
    options.trials = a.trials;
    options.digits = a.digits.to_vec();
    options.duration = a.duration;
    Ok((cohort::generate(model, &options)?, data))
}

/// `digitus synth --experiment grasp-cohort`: one .mot per trial, the
/// manifest and the truth table.
pub fn synth(model: &Model, a: &CohortArgs, out: &Path) -> Result<Report> {
    let start = std::time::Instant::now();
    let (trials, data) = cohort(model, a)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut manifest = String::from("file,subject,trial,hand_length [mm],hand_breadth [mm]\n");
    let mut truth = String::from(
        "subject,trial,coordinate,kp [N m/rad],kd [N m s/rad],m_max [N m],initial [deg],terminal [deg],onset_target,onset_reached\n",
    );
    for t in &trials {
        let file = format!("{}.mot", t.stem());
        let rows: Vec<Vec<f64>> = (0..t.times.len())
            .map(|i| t.measured.iter().map(|a| a[i].to_degrees()).collect())
            .collect();
        let table = Table::new(t.names.clone(), Some(t.times.clone()), rows)?.with_meta(Metadata {
            name: Some(format!("synthetic grasp {}", t.stem())),
            in_degrees: Some(true),
            ..Metadata::default()
        });
        write_atomic(&out.join(&file), Format::Storage.write(&table)?.as_bytes())?;
        let _ = writeln!(
            manifest,
            "{file},S{:02},T{},{},{}",
            t.subject,
            t.trial,
            t.hand.hand_length * 1e3,
            t.hand.hand_breadth * 1e3
        );
        for j in &t.truth {
            let digit = flexion_joint(&j.coordinate).map_or(0, |x| x.1);
            let onset = t.onsets.iter().find(|o| o.digit == digit);
            let _ = writeln!(
                truth,
                "S{:02},T{},{},{:e},{:e},{:e},{},{},{},{}",
                t.subject,
                t.trial,
                j.coordinate,
                j.kp,
                j.kd,
                j.m_max,
                j.initial.to_degrees(),
                j.terminal.to_degrees(),
                onset.map_or("", |o| o.target.as_str()),
                onset.map_or("", |o| o.reached.as_str()),
            );
        }
    }
    write_atomic(&out.join(MANIFEST), manifest.as_bytes())?;
    write_atomic(&out.join("truth.csv"), truth.as_bytes())?;
    let onsets: Vec<&cohort::Onset> = trials.iter().flat_map(|t| &t.onsets).collect();
    let dominant = onsets.iter().filter(|o| o.reached == "MCP-PIP-DIP").count();
    let missed = onsets.iter().filter(|o| o.reached != o.target).count();
    let text = format!(
        "grasp cohort: {} subjects x {} trials, digits {:?}, {} samples at {} Hz; onset MCP-PIP-DIP in {dominant} of {} digit-trials ({missed} off their target); hand sizes from {} ({:.1} s)\n",
        a.subjects,
        a.trials,
        a.digits,
        trials.first().map_or(0, |t| t.times.len()),
        cohort::SAMPLE_RATE,
        onsets.len(),
        data.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(Report {
        text,
        json: json!({
            "experiment": "grasp-cohort",
            "subjects": a.subjects,
            "trials": a.trials,
            "digits": a.digits,
            "samples": trials.first().map_or(0, |t| t.times.len()),
            "sample_rate_Hz": cohort::SAMPLE_RATE,
            "noise_sd_deg": cohort::NOISE_SD.to_degrees(),
            "onset_dominant": dominant,
            "onset_total": onsets.len(),
            "onset_off_target": missed,
            "hand_data": data,
            "written": [out.join(MANIFEST), out.join("truth.csv")],
        }),
        messages: vec![format!(
            "wrote {} trials, {MANIFEST} and truth.csv to {}",
            trials.len(),
            out.display()
        )],
    })
}

/// Summary of values: min, median, max, mean.
fn summary(v: &[f64]) -> Value {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    s.sort_by(f64::total_cmp);
    if s.is_empty() {
        return Value::Null;
    }
    let median = if s.len() % 2 == 1 {
        s[s.len() / 2]
    } else {
        0.5 * (s[s.len() / 2 - 1] + s[s.len() / 2])
    };
    json!({
        "min": s[0],
        "median": median,
        "max": s[s.len() - 1],
        "mean": s.iter().sum::<f64>() / s.len() as f64,
        "n": s.len(),
    })
}

/// `digitus study identification`: generate the cohort (a subset by the
/// options), identify each trial by both methods, compare with the truth.
pub fn study(
    model: &Model,
    a: &CohortArgs,
    methods: &[MethodArg],
    max_iterations: usize,
) -> Result<Report> {
    let start = std::time::Instant::now();
    let (trials, data) = cohort(model, a)?;
    // the truth as a result (its peak speeds are the measured profiles')
    let mut compiled = Vec::new();
    for t in trials.iter().filter(|t| t.trial == 1) {
        compiled.push(trial_model(model, Some(t.hand))?);
    }
    let truth: Vec<TrialResult> = trials
        .iter()
        .map(|t| truth_result(&compiled[t.subject - 1], t))
        .collect::<Result<_>>()?;
    // the noise floor per joint: the truth's gains with θ⁰ and θᶠ from the
    // first and last samples (as every fit takes them), against the data
    let floors: Vec<Vec<f64>> = trials
        .par_iter()
        .map(|t| {
            let c = &compiled[t.subject - 1];
            let controls: Vec<_> = t
                .truth
                .iter()
                .zip(&t.measured)
                .map(|(j, a)| digitus_control::JointControl {
                    initial: a[0],
                    terminal: a[a.len() - 1],
                    ..j.clone()
                })
                .collect();
            let g = digitus_control::simulate(c, &controls, &t.times, None, &PdOptions::default())?;
            g.angles
                .iter()
                .zip(&t.measured)
                .map(|(s, m)| digitus_control::descriptors::rmse(s, m))
                .collect()
        })
        .collect::<Result<_, digitus_control::ControlError>>()?;
    let jobs: Vec<(usize, MethodArg)> = (0..trials.len())
        .flat_map(|k| methods.iter().map(move |m| (k, *m)))
        .collect();
    let bar = progress(jobs.len(), "identification study");
    let found: Vec<(usize, MethodArg, Identified, f64)> = jobs
        .par_iter()
        .map(|&(k, m)| {
            let t = &trials[k];
            let c = &compiled[t.subject - 1];
            let measured = Measured {
                times: t.times.clone(),
                names: t.names.clone(),
                angles: t.measured.clone(),
                terminal: None,
            };
            let clock = std::time::Instant::now();
            let guess = descriptor_estimate(c, &measured, None)?;
            let pd = PdOptions::default();
            let id = match m {
                MethodArg::Paper => {
                    paper_search(c, &measured, &guess, None, &pd, &SearchOptions::default())?
                }
                MethodArg::Lsq => least_squares(
                    c,
                    &measured,
                    &guess,
                    None,
                    &pd,
                    &LsqOptions {
                        max_iterations,
                        ..LsqOptions::default()
                    },
                )?,
            };
            bar.inc(1);
            Ok((k, m, id, clock.elapsed().as_secs_f64()))
        })
        .collect::<Result<Vec<_>, digitus_control::ControlError>>()?;
    bar.finish_and_clear();
    let mut text = format!(
        "identification study: {} subjects x {} trials, digits {:?} ({} joints per trial), hand sizes from {}\n",
        a.subjects,
        a.trials,
        a.digits,
        trials[0].names.len(),
        data.display()
    );
    let _ = writeln!(
        text,
        "noise floor (the truth's gains, θ0 and θf from the first and last samples): RMSE per joint {} deg",
        fmt_summary(
            &summary(
                &floors
                    .iter()
                    .flatten()
                    .map(|x| x.to_degrees())
                    .collect::<Vec<_>>()
            ),
            2
        )
    );
    let mut per_method = Vec::new();
    for &m in methods {
        let rows: Vec<&(usize, MethodArg, Identified, f64)> =
            found.iter().filter(|r| r.1 == m).collect();
        let rmse: Vec<f64> = rows
            .iter()
            .flat_map(|r| r.2.rmse.iter().map(|x| x.to_degrees()))
            .collect();
        // recovered vs true per parameter: relative errors
        let mut rel: Vec<Vec<f64>> = vec![Vec::new(); 3];
        let mut recovered = Vec::new();
        for r in &rows {
            let t = &trials[r.0];
            let mut res = truth[r.0].clone();
            for (j, (f, tr)) in r.2.joints.iter().zip(&t.truth).enumerate() {
                rel[0].push(f.kp / tr.kp - 1.0);
                rel[1].push(f.kd / tr.kd - 1.0);
                rel[2].push(f.m_max / tr.m_max - 1.0);
                res.joints[j].control = f.clone();
            }
            recovered.push(res);
        }
        recovered.sort_by_key(|r| (r.subject.clone(), r.trial.clone()));
        let var_found = variability(&recovered).ok();
        let var_true = variability(&truth).ok();
        let corr_found = correlations(&recovered).ok();
        let corr_true = correlations(&truth).ok();
        let ratios: Vec<Value> = var_found
            .iter()
            .flatten()
            .map(|v| {
                let t = var_true.as_ref().and_then(|vt| {
                    vt.iter()
                        .find(|x| x.coordinate == v.coordinate && x.parameter == v.parameter)
                });
                json!({
                    "coordinate": v.coordinate,
                    "parameter": v.parameter,
                    "recovered_ratio": v.inter / v.intra,
                    "true_ratio": t.map(|t| t.inter / t.intra),
                    "seed000_ratio": paper_ratio(&v.coordinate, &v.parameter),
                    "recovered": {"v_intra": v.intra, "v_inter": v.inter},
                    "true": t.map(|t| json!({"v_intra": t.intra, "v_inter": t.inter})),
                })
            })
            .collect();
        let r_kp = |c: &Option<analysis::Correlations>| -> Value {
            c.as_ref().map_or(Value::Null, |(j, _)| {
                Value::Object(
                    j.iter()
                        .map(|x| (x.coordinate.clone(), json!(x.kp_vs_peak_velocity_squared)))
                        .collect(),
                )
            })
        };
        let rel_json = json!({
            "kp": summary(&rel[0].iter().map(|x| x.abs()).collect::<Vec<_>>()),
            "kd": summary(&rel[1].iter().map(|x| x.abs()).collect::<Vec<_>>()),
            "m_max": summary(&rel[2].iter().map(|x| x.abs()).collect::<Vec<_>>()),
        });
        let wall: Vec<f64> = rows.iter().map(|r| r.3).collect();
        let rm = summary(&rmse);
        // each joint's RMSE over the floor's
        let over_floor: Vec<f64> = rows
            .iter()
            .flat_map(|r| r.2.rmse.iter().zip(&floors[r.0]).map(|(e, f)| e / f))
            .collect();
        let at_floor = over_floor.iter().filter(|x| **x <= AT_FLOOR).count();
        let _ = writeln!(
            text,
            "{}: RMSE per joint {} deg; |relative error| median Kp {}, Kd {}, Mmax {}; {:.1} s per trial (median)",
            method_name(m),
            fmt_summary(&rm, 2),
            fmt_median(&rel_json["kp"]),
            fmt_median(&rel_json["kd"]),
            fmt_median(&rel_json["m_max"]),
            summary(&wall)["median"].as_f64().unwrap_or(f64::NAN)
        );
        let _ = writeln!(
            text,
            "  over the noise floor (the truth's RMSE): ratio {}; {} of {} joints within {AT_FLOOR}x",
            fmt_summary(&summary(&over_floor), 2),
            at_floor,
            over_floor.len()
        );
        for r in &ratios {
            let _ = writeln!(
                text,
                "  V_inter/V_intra {:<10} {:<6} recovered {:.2}  true {:.2}  seed 000 {}",
                r["coordinate"].as_str().unwrap_or(""),
                r["parameter"].as_str().unwrap_or(""),
                r["recovered_ratio"].as_f64().unwrap_or(f64::NAN),
                r["true_ratio"].as_f64().unwrap_or(f64::NAN),
                r["seed000_ratio"]
                    .as_f64()
                    .map_or("-".into(), |x| format!("{x:.2}"))
            );
        }
        if let Some((j, _)) = &corr_found {
            for c in j {
                let t = corr_true
                    .as_ref()
                    .and_then(|(tj, _)| tj.iter().find(|x| x.coordinate == c.coordinate));
                let _ = writeln!(
                    text,
                    "  R(Kp, peak speed^2) {:<10} recovered {:.3}  true {}  (seed 000 Table 1: 0.784-0.956)",
                    c.coordinate,
                    c.kp_vs_peak_velocity_squared,
                    t.map_or("-".into(), |t| format!(
                        "{:.3}",
                        t.kp_vs_peak_velocity_squared
                    ))
                );
            }
        }
        per_method.push(json!({
            "method": method_name(m),
            "rmse_deg": rm,
            "relative_error_abs": rel_json,
            "wall_time_s": summary(&wall),
            "rmse_over_floor": summary(&over_floor),
            "joints_at_floor": at_floor,
            "variability_ratios": ratios,
            "r_kp_peak_velocity_squared": {"recovered": r_kp(&corr_found), "true": r_kp(&corr_true)},
            "undetermined": rows.iter().flat_map(|r| r.2.undetermined.clone()).collect::<Vec<_>>(),
        }));
    }
    let wall = start.elapsed().as_secs_f64();
    let _ = writeln!(text, "({wall:.1} s)");
    Ok(Report {
        text,
        json: json!({
            "subjects": a.subjects,
            "trials": a.trials,
            "digits": a.digits,
            "seed": a.seed,
            "hand_data": data,
            "noise_floor_rmse_deg": summary(&floors.iter().flatten().map(|x| x.to_degrees()).collect::<Vec<_>>()),
            "methods": per_method,
            "seed000": {"rmse_deg": [2.70, 3.62], "rmse_grand_mean_deg": 3.25, "r_kp_peak_velocity_squared": [0.784, 0.956]},
            "wall_time_s": wall,
        }),
        messages: Vec::new(),
    })
}

/// A joint whose RMSE is at most this many times the truth's is at the
/// noise floor in the study's report (digitus choice: within 10 %).
const AT_FLOOR: f64 = 1.1;

fn fmt_summary(s: &Value, digits: usize) -> String {
    let g = |k: &str| s[k].as_f64().unwrap_or(f64::NAN);
    format!(
        "{:.d$}/{:.d$}/{:.d$} (min/median/max)",
        g("min"),
        g("median"),
        g("max"),
        d = digits
    )
}

fn fmt_median(s: &Value) -> String {
    s["median"]
        .as_f64()
        .map_or("-".into(), |x| format!("{:.1} %", 100.0 * x))
}

/// The truth of a synthetic trial as a [`TrialResult`] (peak speeds and
/// inertias from its measured profiles and start posture).
fn truth_result(model: &CompiledModel, t: &CohortTrial) -> Result<TrialResult> {
    let mut q = model.skeleton.default_q();
    for j in &t.truth {
        q[model
            .coordinate(&j.coordinate)
            .map_err(anyhow::Error::msg)?
            .index()] = j.initial;
    }
    let inertias = joint_inertias(model, &t.names, &q)?;
    let joints = t
        .truth
        .iter()
        .zip(&t.measured)
        .zip(inertias)
        .map(|((j, a), inertia)| {
            let d = descriptors(&t.times, a)?;
            Ok(JointResult {
                control: j.clone(),
                peak_velocity: d.peak_velocity,
                inertia,
            })
        })
        .collect::<Result<Vec<_>, digitus_control::ControlError>>()?;
    Ok(TrialResult {
        subject: format!("S{:02}", t.subject),
        trial: format!("T{}", t.trial),
        joints,
    })
}
