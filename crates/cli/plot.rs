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
