//! SVG line plots (plotters), returned as text for atomic writing.

use anyhow::{Result, anyhow};
use plotters::prelude::*;

/// One curve of a plot.
pub struct Series<'a> {
    /// Legend label.
    pub label: &'a str,
    /// Points (x, y).
    pub points: Vec<(f64, f64)>,
}

const COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// A 640 × 420 line plot with axis labels and a legend, as SVG text.
pub fn line_plot(title: &str, x_label: &str, y_label: &str, series: &[Series]) -> Result<String> {
    band_plot(title, x_label, y_label, series, &[])
}

/// [`line_plot`] with a shaded horizontal band [y_lo, y_hi] across the x
/// range behind series k, in its colour, for each `(k, y_lo, y_hi)` of
/// `bands` (an experimental mean ± SD).
pub fn band_plot(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    bands: &[(usize, f64, f64)],
) -> Result<String> {
    draw(title, x_label, y_label, series, bands, None, false)
}

/// [`line_plot`] over a given y range (so that plots set side by side
/// share their scale); `None` fits the range to the points.
pub fn line_plot_in(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    y_range: Option<(f64, f64)>,
) -> Result<String> {
    draw(title, x_label, y_label, series, &[], y_range, false)
}

/// A 640 × 420 scatter plot (one colour and legend entry per series), as
/// SVG text.
pub fn scatter_plot(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<String> {
    draw(title, x_label, y_label, series, &[], None, true)
}

fn draw(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    bands: &[(usize, f64, f64)],
    y_range: Option<(f64, f64)>,
    points: bool,
) -> Result<String> {
    let band_points: Vec<(f64, f64)> = bands
        .iter()
        .flat_map(|&(k, lo, hi)| {
            let x = series
                .get(k)
                .and_then(|s| s.points.first())
                .map_or(0.0, |p| p.0);
            [(x, lo), (x, hi)]
        })
        .collect();
    let all = || {
        series
            .iter()
            .flat_map(|s| s.points.iter())
            .chain(band_points.iter())
    };
    let finite = |v: f64| v.is_finite();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in all() {
        if finite(x) && finite(y) {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if x0 > x1 {
        return Err(anyhow!("plot '{title}': no finite points"));
    }
    let pad = |a: f64, b: f64| {
        let d = (b - a).abs().max(1e-12) * 0.05;
        (a - d, b + d)
    };
    let (y0, y1) = match y_range {
        Some((lo, hi)) if lo.is_finite() && hi.is_finite() && lo < hi => (lo, hi),
        _ => (y0, y1),
    };
    let ((x0, x1), (y0, y1)) = (pad(x0, x1), pad(y0, y1));
    let mut svg = String::new();
    {
        let err = |e: &dyn std::fmt::Display| anyhow!("plot '{title}': {e}");
        let root = SVGBackend::with_string(&mut svg, (640, 420)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .draw()
            .map_err(|e| err(&e))?;
        for &(k, lo, hi) in bands {
            let colour = COLOURS[k % COLOURS.len()];
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(x0, lo), (x1, hi)],
                    colour.mix(0.15).filled(),
                )))
                .map_err(|e| err(&e))?;
        }
        for (i, s) in series.iter().enumerate() {
            let colour = COLOURS[i % COLOURS.len()];
            if points {
                chart
                    .draw_series(
                        s.points
                            .iter()
                            .copied()
                            .filter(|(x, y)| finite(*x) && finite(*y))
                            .map(|p| Circle::new(p, 3, colour.mix(0.8).filled())),
                    )
                    .map_err(|e| err(&e))?
                    .label(s.label)
                    .legend(move |(x, y)| Circle::new((x + 10, y), 3, colour.filled()));
                continue;
            }
            chart
                .draw_series(LineSeries::new(
                    s.points
                        .iter()
                        .copied()
                        .filter(|(x, y)| finite(*x) && finite(*y)),
                    colour.stroke_width(2),
                ))
                .map_err(|e| err(&e))?
                .label(s.label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
    }
    Ok(svg)
}

/// One bar of [`bar_plot`].
pub struct Bar<'a> {
    /// Label under the bar.
    pub label: &'a str,
    /// Height (must be positive on a log scale; others are drawn at the
    /// bottom).
    pub value: f64,
    /// A short horizontal tick across the bar at this height (a per-bar
    /// threshold).
    pub marker: Option<f64>,
    /// Drawn in the accent colour.
    pub highlight: bool,
}

/// A bar chart as hand-written SVG text: one bar per entry with its label
/// rotated below, optional per-bar ticks, and labelled dashed horizontal
/// lines across (`(label, y)`, e.g. a noise SD or a critical value). `log`:
/// a log₁₀ axis.
pub fn bar_plot(
    title: &str,
    y_label: &str,
    bars: &[Bar],
    lines: &[(&str, f64)],
    log: bool,
) -> String {
    use std::fmt::Write as _;
    let escape = |t: &str| {
        t.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
    };
    let (w, left, bottom, top) = (
        (90.0 + 46.0 * bars.len() as f64).clamp(420.0, 1100.0),
        64.0,
        130.0,
        34.0,
    );
    let h = 420.0;
    let usable = |v: f64| v.is_finite() && (!log || v > 0.0);
    let values: Vec<f64> = bars
        .iter()
        .flat_map(|b| [Some(b.value), b.marker])
        .flatten()
        .chain(lines.iter().map(|l| l.1))
        .filter(|v| usable(*v))
        .collect();
    let t = |v: f64| if log { v.log10() } else { v };
    let (mut lo, mut hi) = values.iter().fold((f64::MAX, f64::MIN), |(a, b), &v| {
        (a.min(t(v)), b.max(t(v)))
    });
    if lo > hi {
        (lo, hi) = (0.0, 1.0);
    }
    if log {
        lo = lo.floor().min(hi.floor() - 1.0);
        hi = hi.ceil().max(lo + 1.0);
    } else {
        lo = lo.min(0.0);
        hi = if hi > lo { hi * 1.08 } else { lo + 1.0 };
    }
    let y = |v: f64| {
        let tv = if usable(v) { t(v) } else { lo };
        top + (hi - tv.clamp(lo, hi)) / (hi - lo) * (h - top - bottom)
    };
    let x_end = w - 12.0;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"11\">\
         <rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>\
         <text x=\"{cx:.1}\" y=\"18\" text-anchor=\"middle\" font-size=\"15\">{}</text>\
         <text transform=\"translate(14,{cy:.1}) rotate(-90)\" text-anchor=\"middle\">{}</text>",
        escape(title),
        escape(y_label),
        cx = w / 2.0,
        cy = (top + h - bottom) / 2.0
    );
    // grid lines and tick labels
    let ticks: Vec<f64> = if log {
        ((lo as i64)..=(hi as i64))
            .map(|e| 10f64.powi(e as i32))
            .collect()
    } else {
        let raw = (hi - lo) / 5.0;
        let mag = 10f64.powf(raw.log10().floor());
        let step = [1.0, 2.0, 5.0, 10.0]
            .iter()
            .map(|m| m * mag)
            .find(|st| *st >= raw)
            .unwrap_or(raw);
        let mut v = (lo / step).ceil() * step;
        let mut out = Vec::new();
        while v <= hi + 1e-12 * step {
            out.push(v);
            v += step;
        }
        out
    };
    for tv in ticks {
        let yy = y(tv);
        let label = if log {
            format!("1e{}", tv.log10().round())
        } else {
            format!("{}", (tv * 1e6).round() / 1e6)
        };
        let _ = write!(
            s,
            "<line x1=\"{left}\" y1=\"{yy:.1}\" x2=\"{x_end}\" y2=\"{yy:.1}\" stroke=\"#eee\"/>\
             <text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{label}</text>",
            left - 4.0,
            yy + 4.0
        );
    }
    let _ = write!(
        s,
        "<line x1=\"{left}\" y1=\"{top}\" x2=\"{left}\" y2=\"{b:.1}\" stroke=\"#444\"/>\
         <line x1=\"{left}\" y1=\"{b:.1}\" x2=\"{x_end}\" y2=\"{b:.1}\" stroke=\"#444\"/>",
        b = h - bottom
    );
    let step = (x_end - left) / bars.len().max(1) as f64;
    for (i, b) in bars.iter().enumerate() {
        let x = left + step * (i as f64 + 0.5);
        let bw = (step * 0.6).min(40.0);
        let (yt, yb) = (y(b.value), h - bottom);
        let colour = if b.highlight { "#d62728" } else { "#1f77b4" };
        let _ = write!(
            s,
            "<rect x=\"{:.1}\" y=\"{yt:.1}\" width=\"{bw:.1}\" height=\"{:.1}\" fill=\"{colour}\"><title>{}: {}</title></rect>",
            x - bw / 2.0,
            (yb - yt).max(0.0),
            escape(b.label),
            b.value
        );
        if let Some(m) = b.marker.filter(|m| usable(*m)) {
            let ym = y(m);
            let _ = write!(
                s,
                "<line x1=\"{:.1}\" y1=\"{ym:.1}\" x2=\"{:.1}\" y2=\"{ym:.1}\" stroke=\"#000\" stroke-width=\"2\"/>",
                x - bw / 2.0 - 3.0,
                x + bw / 2.0 + 3.0
            );
        }
        let _ = write!(
            s,
            "<text transform=\"translate({x:.1},{:.1}) rotate(-50)\" text-anchor=\"end\">{}</text>",
            h - bottom + 12.0,
            escape(b.label)
        );
    }
    for (k, (label, v)) in lines.iter().enumerate() {
        if !usable(*v) {
            continue;
        }
        let yy = y(*v);
        let colour = ["#ff7f0e", "#2ca02c", "#9467bd"][k % 3];
        let _ = write!(
            s,
            "<line x1=\"{left}\" y1=\"{yy:.1}\" x2=\"{x_end}\" y2=\"{yy:.1}\" stroke=\"{colour}\" stroke-width=\"1.5\" stroke-dasharray=\"6,4\"/>\
             <text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\" fill=\"{colour}\">{}</text>",
            x_end - 2.0,
            yy - 4.0,
            escape(label)
        );
    }
    s.push_str("</svg>");
    s
}
