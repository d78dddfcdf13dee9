//! The figures of an experiment, as SVG and PNG, drawn with plotters and a bundled font (no
//! system library): mean `T` against `H_E` with a band of `+- 1.96 sem` around each line (the
//! paper's figures 1a, 2a, 3, 5), mean `T` against
//! its standard deviation (figures 1b, 2b, 4a, 6b), and for sweeps mean `T` against the swept
//! value (figures 4b, 6a).
//!
//! Text is set in DejaVu Sans (`assets/DejaVuSans.ttf`, Bitstream Vera license in
//! `assets/DejaVuSans-LICENSE.txt`), compiled into the crate and registered with plotters as
//! `sans-serif`.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use serde_json::Value;

use super::ExperimentError;
use super::summary::{Summary, SummaryRow};
use crate::error::Result;

/// Pixels kept right of the plot for the legend.
const LEGEND_WIDTH: u32 = 260;

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");

/// Distinct colours (Tableau 10), one per line in order.
const COLORS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// One line of a chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// The legend.
    pub label: String,
    /// The points, joined in order.
    pub points: Vec<(f64, f64)>,
    /// Drawn dashed (a reference line).
    pub dashed: bool,
    /// A shaded band `(x, low, high)` around the line (empty: none): `mean +- 1.96 sem` on the
    /// mean-`T` chart.
    pub band: Vec<(f64, f64, f64)>,
}

/// A chart: a title, axis names, lines; `x_labels` makes the x axis categorical (position `i`
/// labelled `x_labels[i]`).
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    /// The caption.
    pub title: String,
    /// The x axis' name.
    pub x_desc: String,
    /// The y axis' name.
    pub y_desc: String,
    /// The lines.
    pub lines: Vec<Line>,
    /// Category names of a categorical x axis.
    pub x_labels: Option<Vec<String>>,
}

fn register_font() -> std::result::Result<(), String> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err("the bundled font cannot be read".into())
    }
}

/// The charts of `summary`: `mean_t`, `std_vs_mean` and, with sweeps, `sweep`.
pub fn charts(summary: &Summary) -> Vec<(&'static str, Chart)> {
    let name = &summary.experiment;
    let mut labels: Vec<String> = Vec::new();
    for r in &summary.results {
        let l = r.label();
        if !labels.contains(&l) {
            labels.push(l);
        }
    }
    let rows_of = |l: &String| -> Vec<&SummaryRow> {
        summary
            .results
            .iter()
            .filter(|r| &r.label() == l && r.mean_t.is_some())
            .collect()
    };
    let mean = Chart {
        title: format!("{name}: mean T against H_E"),
        x_desc: "H_E (expert trajectory length)".into(),
        y_desc: "mean T".into(),
        lines: labels
            .iter()
            .map(|l| Line {
                label: l.clone(),
                points: rows_of(l)
                    .iter()
                    .map(|r| (r.h_e as f64, r.mean_t.unwrap_or(0.0)))
                    .collect(),
                dashed: false,
                band: rows_of(l)
                    .iter()
                    .filter_map(|r| {
                        let (m, e) = (r.mean_t?, 1.96 * r.sem?);
                        Some((r.h_e as f64, m - e, m + e))
                    })
                    .collect(),
            })
            .collect(),
        x_labels: None,
    };
    let spread = Chart {
        title: format!("{name}: mean T against its standard deviation"),
        x_desc: "std of T".into(),
        y_desc: "mean T".into(),
        lines: labels
            .iter()
            .map(|l| Line {
                label: l.clone(),
                points: rows_of(l)
                    .iter()
                    .map(|r| (r.std_t.unwrap_or(0.0), r.mean_t.unwrap_or(0.0)))
                    .collect(),
                dashed: false,
                band: Vec::new(),
            })
            .collect(),
        x_labels: None,
    };
    let mut out = vec![("mean_t", mean), ("std_vs_mean", spread)];
    if let Some(sweep) = summary.config.sweeps.first() {
        out.push(("sweep", sweep_chart(summary, &sweep.key, &sweep.values)));
    }
    out
}

/// Mean `T` against the first swept key's values: one line per algorithm, other swept values and
/// `H_E`; algorithms the key does not apply to are dashed flat reference lines.
fn sweep_chart(summary: &Summary, key: &str, values: &[Value]) -> Chart {
    let horizons = &summary.config.horizons;
    let n = values.len();
    let mut lines: Vec<Line> = Vec::new();
    for r in &summary.results {
        let Some(m) = r.mean_t else { continue };
        let mut rest = r.clone();
        let x = rest.sweep.remove(key);
        let mut label = rest.label();
        if horizons.len() > 1 {
            label.push_str(&format!(" H_E={}", r.h_e));
        }
        let (points, dashed) = match x {
            Some(v) => match values.iter().position(|w| *w == v) {
                Some(i) => (vec![(i as f64, m)], false),
                None => continue,
            },
            None => (vec![(0.0, m), ((n.max(2) - 1) as f64, m)], true),
        };
        match lines.iter_mut().find(|l| l.label == label) {
            Some(l) => l.points.extend(points),
            None => lines.push(Line {
                label,
                points,
                dashed,
                band: Vec::new(),
            }),
        }
    }
    Chart {
        title: format!("{}: mean T against {key}", summary.experiment),
        x_desc: key.to_string(),
        y_desc: "mean T".into(),
        lines,
        x_labels: Some(values.iter().map(|v| v.to_string()).collect()),
    }
}

/// Draw the charts of `summary` into `dir` as `NAME.svg` and `NAME.png`; returns the files.
pub fn write_plots(summary: &Summary, dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for (name, chart) in charts(summary) {
        let svg = dir.join(format!("{name}.svg"));
        let png = dir.join(format!("{name}.png"));
        draw_file(&chart, &svg, true)?;
        draw_file(&chart, &png, false)?;
        files.push(svg);
        files.push(png);
    }
    Ok(files)
}

/// Draw `chart` into `path`, as SVG or PNG.
pub fn draw_file(chart: &Chart, path: &Path, svg: bool) -> Result<()> {
    let err = |message: String| ExperimentError::Plot {
        path: path.display().to_string(),
        message,
    };
    register_font().map_err(err)?;
    let size = (1200, 640);
    // Drawn into a temporary file beside the target (same extension), renamed over it.
    let file = crate::outfile::AtomicFile::create(path)?;
    let temp = file.temp_path().to_path_buf();
    let drawn = if svg {
        draw(SVGBackend::new(&temp, size).into_drawing_area(), chart)
    } else {
        draw(BitMapBackend::new(&temp, size).into_drawing_area(), chart)
    };
    drawn.map_err(err)?;
    file.commit()?;
    Ok(())
}

fn bounds(values: impl Iterator<Item = f64>, from_zero: bool) -> (f64, f64) {
    let (mut lo, mut hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !lo.is_finite() {
        (lo, hi) = (0.0, 1.0);
    }
    if from_zero {
        lo = lo.min(0.0);
    }
    let pad = if hi > lo {
        0.06 * (hi - lo)
    } else {
        0.1 * hi.abs().max(1e-3)
    };
    (
        if from_zero && lo >= 0.0 {
            0.0
        } else {
            lo - pad
        },
        hi + pad,
    )
}

/// A number for an axis: an integer when it is one, else at most 4 significant digits.
fn tick(x: f64) -> String {
    if (x - x.round()).abs() < 1e-9 * x.abs().max(1.0) {
        format!("{}", x.round())
    } else {
        let t = format!("{x:.4}");
        let t = t.trim_end_matches('0');
        t.trim_end_matches('.').to_string()
    }
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    chart: &Chart,
) -> std::result::Result<(), String> {
    let s = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    root.fill(&WHITE).map_err(s)?;
    let (width, _) = root.dim_in_pixel();
    let (plot_area, legend_area) = root.split_horizontally(width.saturating_sub(LEGEND_WIDTH));
    let points = || chart.lines.iter().flat_map(|l| l.points.iter());
    let (x0, x1) = match &chart.x_labels {
        Some(l) => (-0.5, l.len().max(1) as f64 - 0.5),
        None => bounds(points().map(|p| p.0), chart.x_desc.starts_with("std")),
    };
    let band_ys = chart
        .lines
        .iter()
        .flat_map(|l| l.band.iter().flat_map(|b| [b.1, b.2]));
    let (y0, y1) = bounds(points().map(|p| p.1).chain(band_ys), true);
    let mut c = ChartBuilder::on(&plot_area)
        .caption(&chart.title, ("sans-serif", 24))
        .margin(18)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(s)?;
    let categories = chart.x_labels.clone().unwrap_or_default();
    let categorical = |x: &f64| -> String {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < categories.len() {
            categories[i as usize].clone()
        } else {
            String::new()
        }
    };
    let numeric = |x: &f64| tick(*x);
    let mut mesh = c.configure_mesh();
    mesh.x_desc(chart.x_desc.as_str())
        .y_desc(chart.y_desc.as_str())
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(RGBColor(242, 242, 242))
        .y_label_formatter(&numeric);
    if chart.x_labels.is_some() {
        mesh.x_labels(categories.len().max(1) + 1)
            .x_label_formatter(&categorical);
    } else {
        mesh.x_label_formatter(&numeric);
    }
    mesh.draw().map_err(s)?;
    // The bands first, so that every line is drawn over them.
    for (i, line) in chart.lines.iter().enumerate() {
        if line.band.len() >= 2 {
            let color = COLORS[i % COLORS.len()];
            let mut outline: Vec<(f64, f64)> = line.band.iter().map(|b| (b.0, b.2)).collect();
            outline.extend(line.band.iter().rev().map(|b| (b.0, b.1)));
            c.draw_series(std::iter::once(Polygon::new(
                outline,
                color.mix(0.15).filled(),
            )))
            .map_err(s)?;
        }
    }
    for (i, line) in chart.lines.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        let style = color.stroke_width(2);
        let pts = line.points.clone();
        if line.dashed {
            c.draw_series(DashedLineSeries::new(pts, 8, 6, style))
                .map_err(s)?;
        } else {
            // One path per segment: plotters' bitmap backend draws the join of a wide polyline
            // that turns back on itself as a spike across the image; markers cover the joints.
            c.draw_series(
                pts.windows(2)
                    .map(|w| PathElement::new(vec![w[0], w[1]], style)),
            )
            .map_err(s)?;
            c.draw_series(
                line.points
                    .iter()
                    .map(|&p| Circle::new(p, 4, color.filled())),
            )
            .map_err(s)?;
        }
    }
    // The legend, beside the plot so that it never hides a line.
    let top = 60;
    for (i, line) in chart.lines.iter().enumerate() {
        let color = COLORS[i % COLORS.len()];
        let y = top + 24 * i as i32;
        let path = vec![(8, y), (36, y)];
        if line.dashed {
            legend_area
                .draw(&DashedPathElement::new(path, 6, 4, color.stroke_width(2)))
                .map_err(s)?;
        } else {
            legend_area
                .draw(&PathElement::new(path, color.stroke_width(2)))
                .map_err(s)?;
            legend_area
                .draw(&Circle::new((22, y), 4, color.filled()))
                .map_err(s)?;
        }
        legend_area
            .draw(&Text::new(
                line.label.clone(),
                (44, y - 8),
                ("sans-serif", 15).into_font(),
            ))
            .map_err(s)?;
    }
    root.present().map_err(s)?;
    Ok(())
}
