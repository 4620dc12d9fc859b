//! `digitus validate`: the moment-arm validation (digitus-validate) as text,
//! JSON and a self-contained HTML report: per joint the model's moment arm
//! over the angle against the experimental mean ± SD, the cells with error
//! bars, the table, the wrapping-versus-via-points comparison and a
//! three-view drawing of the model.

use crate::Report;
use crate::plot::{Series, band_plot};
use anyhow::Result;
use digitus_math::{Real, Vec3};
use digitus_model::{CompiledModel, Model};
use digitus_validate::{Group, NameMap, Validation, summarise};
use serde_json::json;
use std::fmt::Write as _;
use std::path::Path;

/// MyoHand (MuJoCo/MyoSuite, converted from the MoBL and 2nd-Hand OpenSim
/// models) on An 1983's 26 cells: RMSE [mm] and cells within 1 SD, as
/// issue 7 states them (not recomputed here: digitus reads no MJCF).
const MYOHAND_AN_1983: (Real, usize) = (1.92, 11);

/// Samples of a moment-arm curve over a coordinate's range.
const CURVE_SAMPLES: usize = 41;

/// The via-point-only configuration against the wrapping one.
struct WrapVersusVia {
    /// Per group: (name, RMSE [mm], within SD, n) with via points only.
    groups: Vec<(String, Real, usize, usize)>,
    /// Median time of all muscles' lengths and moment arms at one
    /// posture, wrapping and via points only [µs].
    wrap_us: Real,
    via_us: Real,
}

/// Median time [µs] of evaluating every muscle's geometry at two postures.
fn geometry_time(c: &CompiledModel) -> Result<Real> {
    let sk = &c.skeleton;
    let mut flexed = sk.default_q();
    for (k, coord) in sk.coordinates().iter().enumerate() {
        flexed[k] = 0.5 * (coord.range[0] + coord.range[1]);
    }
    sk.apply_couplers(&mut flexed);
    let postures = [sk.poses(&sk.default_q())?, sk.poses(&flexed)?];
    let mut batches = Vec::new();
    for _ in 0..7 {
        let start = std::time::Instant::now();
        let mut n = 0;
        while start.elapsed().as_secs_f64() < 0.01 {
            for p in &postures {
                std::hint::black_box(c.muscles_geometry(p)?);
                n += 1;
            }
        }
        batches.push(start.elapsed().as_secs_f64() / n as Real * 1e6);
    }
    batches.sort_by(|a, b| a.total_cmp(b));
    Ok(batches[batches.len() / 2])
}

fn wrap_versus_via(model: &Model, c: &CompiledModel) -> Result<Option<WrapVersusVia>> {
    let Some(w) = model.mechanism("wrapping") else {
        return Ok(None);
    };
    if !w.enabled {
        return Ok(None);
    }
    let mut via = model.clone();
    via.set_enabled("wrapping", false)?;
    let cv = via.compile()?;
    let v = digitus_validate::validate(&cv).map_err(anyhow::Error::msg)?;
    Ok(Some(WrapVersusVia {
        groups: v
            .groups
            .iter()
            .map(|g| (g.name.clone(), g.rmse_mm, g.within_sd, g.n))
            .collect(),
        wrap_us: geometry_time(c)?,
        via_us: geometry_time(&cv)?,
    }))
}

/// Run the validation; write the HTML report into `out` (a folder).
pub fn run(model: &Model, out: &Path) -> Result<Report> {
    let c = model.compile()?;
    let v = digitus_validate::validate(&c).map_err(anyhow::Error::msg)?;
    if v.groups.is_empty() {
        anyhow::bail!(
            "model '{}' has none of the validated muscles under digitus' or OpenSim ARMS names (e.g. FDP2 or FDPI about mcp2_flex or 2mcp_flexion)",
            model.name
        );
    }
    let wv = wrap_versus_via(model, &c)?;
    let html = html(model, &c, &v, wv.as_ref())?;
    std::fs::create_dir_all(out)
        .map_err(|e| anyhow::anyhow!("{}: cannot create the folder: {e}", out.display()))?;
    let file = out.join("index.html");
    digitus_model::file::write_atomic(&file, html.as_bytes())?;

    let mut text = String::new();
    for g in &v.groups {
        let _ = writeln!(text, "{} ({}), moment arms in mm:", g.name, g.source);
        let _ = writeln!(
            text,
            "{:<9} {:<6} {:>8} {:>8} {:>6} {:>8}  within",
            "joint", "muscle", "model", "exp", "SD", "error"
        );
        for cell in &g.cells {
            let [joint, muscle, model_mm, exp, sd, error, within, _] = cell.columns();
            let _ = writeln!(
                text,
                "{joint:<9} {muscle:<6} {model_mm:>8} {exp:>8} {sd:>6} {error:>8}  {within}"
            );
        }
        let _ = writeln!(text, "{}", summary_line(g));
        text.push('\n');
    }
    if let Some(w) = &wv {
        for (name, r, within, n) in &w.groups {
            let _ = writeln!(
                text,
                "via points only: {name} RMSE {r:.2} mm, {within} of {n} within 1 SD"
            );
        }
        let _ = writeln!(
            text,
            "all muscles at one posture: {:.1} us wrapping, {:.1} us via points only ({:.0} %)",
            w.wrap_us,
            w.via_us,
            100.0 * w.via_us / w.wrap_us
        );
    }
    let json = json!({
        "model": model.name,
        "names": v.names,
        "groups": v.groups,
        "wrap_vs_via": wv.as_ref().map(|w| json!({
            "via_groups": w.groups.iter().map(|(n, r, k, c)| json!({"name": n, "rmse_mm": r, "within_sd": k, "n": c})).collect::<Vec<_>>(),
            "wrap_us": w.wrap_us,
            "via_us": w.via_us,
            "via_over_wrap": w.via_us / w.wrap_us,
        })),
        "report": file,
    });
    Ok(Report {
        text,
        json,
        messages: vec![format!("wrote {}", file.display())],
    })
}

fn summary_line(g: &Group) -> String {
    let mut s = format!(
        "{}: RMSE {:.2} mm, {} of {} within 1 SD",
        g.name, g.rmse_mm, g.within_sd, g.n
    );
    if let (Some(r), Some(w)) = (g.anybody_rmse_mm, g.anybody_within_sd) {
        let _ = write!(s, "; AnyBody (seed 003) {r:.2} mm, {w} of {}", g.n);
    }
    if g.name == "index finger" && g.n == 26 {
        let _ = write!(
            s,
            "; MyoHand {:.2} mm, {} of 26",
            MYOHAND_AN_1983.0, MYOHAND_AN_1983.1
        );
    }
    s
}

/// The model's moment arm [mm] of the cell's muscles over its coordinate
/// (others at their defaults), in digitus' signs, with the origin of a
/// tendon-origin muscle held (as scored).
fn curve(
    c: &CompiledModel,
    names: &NameMap,
    muscles: &[String],
    coordinate: &str,
) -> Result<Vec<(Real, Real)>> {
    let sk = &c.skeleton;
    let k = c.coordinate(coordinate).map_err(anyhow::Error::msg)?;
    let sign = names
        .joints
        .iter()
        .find(|(_, m, _)| m == coordinate)
        .map_or(1.0, |j| j.2);
    let idx: Vec<usize> = muscles
        .iter()
        .map(|m| c.muscle(m))
        .collect::<Result<_, _>>()
        .map_err(anyhow::Error::msg)?;
    let [lo, hi] = sk.coordinates()[k.index()].range;
    let mut out = Vec::with_capacity(CURVE_SAMPLES);
    for i in 0..CURVE_SAMPLES {
        let v = lo + (hi - lo) * i as Real / (CURVE_SAMPLES - 1) as Real;
        let mut q = sk.default_q();
        q[k.index()] = v;
        sk.apply_couplers(&mut q);
        let poses = sk.poses(&q)?;
        let mut r = 0.0;
        for m in &idx {
            r += c.muscle_geometry_origin_held(&poses, *m)?.moment_arms[k.index()];
        }
        out.push((v.to_degrees(), sign * r / idx.len() as Real * 1e3));
    }
    Ok(out)
}

/// Cells of one group as an SVG error-bar chart: the experimental mean ±
/// SD (or range) as a grey bar, the model as a dot, AnyBody as a cross.
fn error_bars(g: &Group) -> String {
    let (w, h, left, bottom, top) = (760.0, 320.0, 50.0, 90.0, 20.0);
    let lo = g
        .cells
        .iter()
        .flat_map(|c| [c.model_mm, c.exp_mm - c.sd_mm, c.anybody_mm.unwrap_or(0.0)])
        .fold(0.0_f64, f64::min)
        - 1.0;
    let hi = g
        .cells
        .iter()
        .flat_map(|c| [c.model_mm, c.exp_mm + c.sd_mm, c.anybody_mm.unwrap_or(0.0)])
        .fold(0.0_f64, f64::max)
        + 1.0;
    let y = |v: Real| top + (hi - v) / (hi - lo) * (h - top - bottom);
    let step = (w - left - 10.0) / g.cells.len().max(1) as Real;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"11\">\
         <rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>\
         <line x1=\"{left}\" y1=\"{z:.1}\" x2=\"{x2}\" y2=\"{z:.1}\" stroke=\"#999\"/>\
         <text x=\"4\" y=\"{top}\">mm</text>",
        z = y(0.0),
        x2 = w - 10.0
    );
    for t in ((lo.ceil() as i64)..=(hi.floor() as i64)).filter(|t| t % 5 == 0) {
        let _ = write!(
            s,
            "<text x=\"{}\" y=\"{:.1}\" text-anchor=\"end\">{t}</text><line x1=\"{left}\" y1=\"{yy:.1}\" x2=\"{}\" y2=\"{yy:.1}\" stroke=\"#eee\"/>",
            left - 4.0,
            y(t as Real) + 4.0,
            w - 10.0,
            yy = y(t as Real)
        );
    }
    for (i, c) in g.cells.iter().enumerate() {
        let x = left + step * (i as Real + 0.5);
        let _ = write!(
            s,
            "<line x1=\"{x:.1}\" y1=\"{:.1}\" x2=\"{x:.1}\" y2=\"{:.1}\" stroke=\"#bbb\" stroke-width=\"7\"/>\
             <line x1=\"{:.1}\" y1=\"{e:.1}\" x2=\"{:.1}\" y2=\"{e:.1}\" stroke=\"#666\" stroke-width=\"2\"/>\
             <circle cx=\"{x:.1}\" cy=\"{:.1}\" r=\"4\" fill=\"{}\"/>",
            y(c.exp_mm - c.sd_mm),
            y(c.exp_mm + c.sd_mm),
            x - 5.0,
            x + 5.0,
            y(c.model_mm),
            if c.within_sd { "#1f77b4" } else { "#d62728" },
            e = y(c.exp_mm)
        );
        if let Some(a) = c.anybody_mm {
            let ya = y(a);
            let _ = write!(
                s,
                "<path d=\"M{:.1},{:.1}l6,6m0,-6l-6,6\" stroke=\"#ff7f0e\" stroke-width=\"1.5\"/>",
                x - 3.0,
                ya - 3.0
            );
        }
        let _ = write!(
            s,
            "<text transform=\"translate({x:.1},{:.1}) rotate(-60)\" text-anchor=\"end\">{} {}</text>",
            h - bottom + 12.0,
            c.muscle,
            c.joint
        );
    }
    s.push_str("</svg>");
    s
}

/// A three-view line drawing of the model at its default posture: the
/// bones as lines between joint centres (and to the fingertips), the
/// muscles as their paths through points and contact points.
fn drawing(c: &CompiledModel) -> Result<String> {
    let sk = &c.skeleton;
    let q = sk.default_q();
    let poses = sk.poses(&q)?;
    let origin = |name: &str| -> Option<Vec3> {
        sk.segment(name)
            .map(|s| sk.segment_pose(&poses, s).translation.vector)
    };
    let mut bones: Vec<(Vec3, Vec3)> = Vec::new();
    for j in &sk.spec().joints {
        if let (Some(a), Some(b)) = (origin(&j.parent), origin(&j.child)) {
            bones.push((a, b));
        }
    }
    for (k, l) in sk.landmarks().iter().enumerate() {
        if l.name.starts_with("fingertip")
            && let Some(a) = origin(&l.segment)
        {
            let b = sk.landmark_position(&poses, digitus_body::LandmarkIndex(k));
            bones.push((a, b));
        }
    }
    let paths: Vec<Vec<Vec3>> = c
        .muscles_geometry(&poses)?
        .iter()
        .map(|g| g.state.nodes.iter().map(|n| n.position).collect())
        .collect();
    // the hand's extent, so the forearm's far origins do not squeeze it
    let hand: Vec<Vec3> = bones.iter().flat_map(|(a, b)| [*a, *b]).collect();
    let (mut min, mut max) = (Vec3::repeat(Real::MAX), Vec3::repeat(Real::MIN));
    for p in &hand {
        min = min.inf(p);
        max = max.sup(p);
    }
    let pad = 0.02;
    min -= Vec3::repeat(pad);
    max += Vec3::repeat(pad);
    // views: (title, horizontal axis, vertical axis)
    let views = [
        ("palmar view (radial to the right)", 2usize, 1usize),
        ("radial side (volar to the right)", 0, 1),
        ("along the forearm (radial right, volar up)", 2, 0),
    ];
    let size = 240.0;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" font-family=\"sans-serif\" font-size=\"11\"><rect width=\"100%\" height=\"100%\" fill=\"white\"/>",
        3.0 * (size + 20.0),
        size + 40.0
    );
    let span = (max - min).max();
    for (v, (title, h, vv)) in views.iter().enumerate() {
        let ox = 10.0 + v as Real * (size + 20.0);
        let map = |p: &Vec3| -> (Real, Real) {
            let x = ox + (p[*h] - min[*h]) / span * size;
            let y = 30.0 + (max[*vv] - p[*vv]) / span * size;
            (x, y)
        };
        let _ = write!(
            s,
            "<text x=\"{ox}\" y=\"14\">{title}</text><g><rect x=\"{ox}\" y=\"30\" width=\"{size}\" height=\"{size}\" fill=\"none\" stroke=\"#ddd\"/>"
        );
        for (a, b) in &bones {
            let ((x1, y1), (x2, y2)) = (map(a), map(b));
            let _ = write!(
                s,
                "<line x1=\"{x1:.1}\" y1=\"{y1:.1}\" x2=\"{x2:.1}\" y2=\"{y2:.1}\" stroke=\"#444\" stroke-width=\"3\" stroke-linecap=\"round\"/>"
            );
        }
        for (i, p) in paths.iter().enumerate() {
            let pts: Vec<String> = p
                .iter()
                .filter(|x| (0..3).all(|k| x[k] >= min[k] - 0.05 && x[k] <= max[k] + 0.05))
                .map(|x| {
                    let (a, b) = map(x);
                    format!("{a:.1},{b:.1}")
                })
                .collect();
            let colour = [
                "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b",
            ][i % 6];
            let _ = write!(
                s,
                "<polyline points=\"{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.2\"><title>{}</title></polyline>",
                pts.join(" "),
                c.muscles[i].name
            );
        }
        s.push_str("</g>");
    }
    s.push_str("</svg>");
    Ok(s)
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn html(
    model: &Model,
    c: &CompiledModel,
    v: &Validation,
    wv: Option<&WrapVersusVia>,
) -> Result<String> {
    let names = NameMap::detect(c);
    let mut body = String::new();
    let _ = write!(
        body,
        "<h1>Moment-arm validation: {}</h1><p>Mean tendon-excursion moment arms over each coordinate's range (the other coordinates at their defaults), digitus' signs: flexion, radial abduction of the index and radial deviation positive. Model names: {}.</p>",
        escape(&model.name),
        escape(&v.names)
    );
    for g in &v.groups {
        let _ = write!(
            body,
            "<h2>{} ({})</h2><p>{}</p>",
            escape(&g.name),
            escape(&g.source),
            escape(&summary_line(g))
        );
        // curves per joint
        let mut joints: Vec<&str> = Vec::new();
        for cell in &g.cells {
            if !joints.contains(&cell.joint.as_str()) {
                joints.push(&cell.joint);
            }
        }
        body.push_str("<div class=\"plots\">");
        for joint in joints {
            let cells: Vec<_> = g.cells.iter().filter(|c| c.joint == joint).collect();
            let mut series = Vec::new();
            let mut bands = Vec::new();
            for (k, cell) in cells.iter().enumerate() {
                series.push(Series {
                    label: &cell.muscle,
                    points: curve(c, &names, &cell.model_muscles, &cell.coordinate)?,
                });
                bands.push((k, cell.exp_mm - cell.sd_mm, cell.exp_mm + cell.sd_mm));
            }
            let svg = band_plot(
                &format!("{} ({})", joint, cells[0].coordinate),
                "angle [deg]",
                "moment arm [mm]",
                &series,
                &bands,
            )?;
            body.push_str(&svg);
        }
        body.push_str(
            "</div><p>Lines: the model; bands: the experimental mean ± SD (or range).</p>",
        );
        let _ = write!(
            body,
            "<h3>Cells</h3>{}<p>Grey: experimental mean ± SD (range); dot: digitus (blue within, red outside); orange cross: AnyBody (seed 003).</p>",
            error_bars(g)
        );
        body.push_str("<table><tr><th>joint</th><th>muscle</th><th>model muscles</th><th>model [mm]</th><th>exp [mm]</th><th>SD [mm]</th><th>error [mm]</th><th>within 1 SD</th><th>AnyBody [mm]</th></tr>");
        for cell in &g.cells {
            let mut cols = cell.columns().map(|c| escape(&c));
            // the model's muscles after the table's muscle key
            let names = escape(&cell.model_muscles.join(", "));
            cols[1] = format!("{}</td><td>{names}", cols[1]);
            let _ = write!(
                body,
                "<tr class=\"{}\"><td>{}</td></tr>",
                if cell.within_sd { "in" } else { "out" },
                cols.join("</td><td>")
            );
        }
        body.push_str("</table>");
    }
    if let Some(w) = wv {
        body.push_str("<h2>Wrapping obstacles versus via points only</h2><p>The model with its <code>wrapping</code> mechanism switched off keeps only its path points (seed 003's VIA configuration).</p><table><tr><th>group</th><th>wrapping RMSE [mm]</th><th>within</th><th>via points RMSE [mm]</th><th>within</th></tr>");
        for (name, r, k, n) in &w.groups {
            if let Some(g) = v.groups.iter().find(|g| &g.name == name) {
                let _ = write!(
                    body,
                    "<tr><td>{}</td><td>{:.2}</td><td>{} of {}</td><td>{r:.2}</td><td>{k} of {n}</td></tr>",
                    escape(name),
                    g.rmse_mm,
                    g.within_sd,
                    g.n
                );
            }
        }
        let _ = write!(
            body,
            "</table><p>All {} muscles' lengths and moment arms at one posture (median): {:.1} µs with wrapping, {:.1} µs with via points only: via points take {:.0} % of the wrapping time (seed 003 Figure 7: 12-14 % in AnyBody).</p>",
            c.muscles.len(),
            w.wrap_us,
            w.via_us,
            100.0 * w.via_us / w.wrap_us
        );
    }
    let _ = write!(
        body,
        "<h2>The model</h2><p>Bones and muscle paths at the default posture.</p>{}",
        drawing(c)?
    );
    // a check that the numbers in the table and the summaries agree
    let (_, within, n) = summarise(
        v.groups
            .iter()
            .flat_map(|g| g.cells.iter().map(|c| (c.error_mm, c.sd_mm))),
    );
    let _ = write!(
        body,
        "<p class=\"foot\">{within} of {n} cells within 1 SD over all groups. Written by digitus {}.</p>",
        env!("CARGO_PKG_VERSION")
    );
    Ok(format!(
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>digitus validation: {}</title><style>body{{font-family:sans-serif;max-width:1320px;margin:1em auto;padding:0 1em}}table{{border-collapse:collapse;margin:0.5em 0}}td,th{{border:1px solid #ccc;padding:2px 6px;text-align:right}}tr.out td{{background:#fdecea}}.plots svg{{margin:4px}}.foot{{color:#777}}</style></head><body>{body}</body></html>",
        escape(&model.name)
    ))
}
