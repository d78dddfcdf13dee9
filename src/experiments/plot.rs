//! The figures of an experiment, as SVG and PNG, drawn with plotters and a bundled font (no
//! system library): mean `T` against `H_E` with a band of `+- 1.96 sem` around each line (the
//! paper's figures 1a, 2a, 3, 5), mean `T` against
//! its standard deviation (figures 1b, 2b, 4a, 6b), and for sweeps mean `T` against the swept
//! value (figures 4b, 6a).
//!
//! The charts themselves ([`charts`]: titles, axes, lines) are plain data and always available;
//! drawing them needs the `plot` feature (on by default, it brings in plotters). Without it
//! [`write_plots`] draws nothing and returns no files, so an experiment still writes its runs,
//! summary and table, and no plots.
//!
//! Text is set in DejaVu Sans (`assets/DejaVuSans.ttf`, Bitstream Vera license in
//! `assets/DejaVuSans-LICENSE.txt`), compiled into the crate and registered with plotters as
//! `sans-serif`.

use std::path::{Path, PathBuf};

use serde_json::Value;

use super::summary::{Summary, SummaryRow};
use crate::error::Result;

#[cfg(feature = "plot")]
mod draw;
#[cfg(feature = "plot")]
pub use draw::draw_file;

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
///
/// Without the `plot` feature this draws nothing and returns no files.
#[cfg(feature = "plot")]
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

/// Draw the charts of `summary` into `dir` as `NAME.svg` and `NAME.png`; returns the files.
///
/// Without the `plot` feature (this build) this draws nothing and returns no files.
#[cfg(not(feature = "plot"))]
pub fn write_plots(_summary: &Summary, _dir: &Path) -> Result<Vec<PathBuf>> {
    Ok(Vec::new())
}
