//! Drawing a [`Chart`] with plotters (feature `plot`).

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use super::Chart;
use crate::error::Result;
use crate::experiments::ExperimentError;

/// Pixels kept right of the plot for the legend.
const LEGEND_WIDTH: u32 = 260;

static FONT: &[u8] = include_bytes!("../../../assets/DejaVuSans.ttf");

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

/// Draw `chart` into `path`, as SVG or PNG (feature `plot`).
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
