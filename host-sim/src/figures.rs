//! Line charts for sweeps and the reproduction report (PNG, plotters' bitmap backend).

use std::path::Path;

use crate::output::error::WriteError;

type Result<T, E = WriteError> = std::result::Result<T, E>;
use plotters::prelude::*;

use crate::report::Figure;

/// One curve: a legend label and its (x, y) points (non-finite points are skipped).
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points.
    pub points: Vec<(f64, f64)>,
    /// Draw markers at the points as well as the line.
    pub markers: bool,
}

impl Series {
    /// A line with markers.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points,
            markers: true,
        }
    }

    /// A plain line (time histories).
    pub fn line(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        Self {
            label: label.into(),
            points,
            markers: false,
        }
    }
}

/// A horizontal reference line (e.g. the 0.05 g ride-comfort limit).
pub struct Reference {
    /// Legend label.
    pub label: String,
    /// Its y value.
    pub y: f64,
}

/// Draw `series` into a PNG at `path`, written under a temporary name and renamed into place
/// when complete ([`crate::output::outdir::write_via_partial`]), so an interrupted report never
/// leaves half a figure.
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    reference: Option<&Reference>,
) -> Result<()> {
    let chart = Chart {
        title,
        x_label,
        y_label,
        series,
        reference,
    };
    crate::output::outdir::write_via_partial(path, |partial| draw(partial, &chart))
}

/// What [`line_chart`] draws.
struct Chart<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    series: &'a [Series],
    reference: Option<&'a Reference>,
}

fn draw(path: &Path, chart_spec: &Chart<'_>) -> Result<()> {
    let Chart {
        title,
        x_label,
        y_label,
        series,
        reference,
    } = *chart_spec;
    let finite = |p: &&(f64, f64)| p.0.is_finite() && p.1.is_finite();
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.points.iter().filter(finite).copied())
        .collect();
    if pts.is_empty() {
        return Err(WriteError::NothingToPlot(path.to_path_buf()));
    }
    let (mut x0, mut x1) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        });
    let (mut y0, mut y1) = pts
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.1), b.max(p.1))
        });
    if let Some(r) = reference {
        y0 = y0.min(r.y);
        y1 = y1.max(r.y);
    }
    if x1 <= x0 {
        x0 -= 0.5;
        x1 += 0.5;
    }
    let pad = ((y1 - y0) * 0.08).max(1e-12 + y1.abs() * 1e-3);
    y0 -= pad;
    y1 += pad;
    let root = BitMapBackend::new(path, (1000, 620)).into_drawing_area();
    root.fill(&WHITE).map_err(WriteError::Figure)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(14)
        .x_label_area_size(44)
        .y_label_area_size(90)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(WriteError::Figure)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(WriteError::Figure)?;
    for (i, s) in series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let p: Vec<(f64, f64)> = s.points.iter().filter(finite).copied().collect();
        chart
            .draw_series(LineSeries::new(p.clone(), color.stroke_width(2)))
            .map_err(WriteError::Figure)?
            .label(s.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
        if s.markers {
            chart
                .draw_series(p.iter().map(|q| Circle::new(*q, 3, color.filled())))
                .map_err(WriteError::Figure)?;
        }
    }
    if let Some(r) = reference {
        let y = r.y;
        chart
            .draw_series(LineSeries::new(vec![(x0, y), (x1, y)], RED.stroke_width(1)))
            .map_err(WriteError::Figure)?
            .label(r.label.clone())
            .legend(move |(x, yy)| PathElement::new(vec![(x, yy), (x + 20, yy)], RED));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(WriteError::Figure)?;
    root.present().map_err(WriteError::Figure)?;
    Ok(())
}

/// Draw `series` into `dir/file` (see [`line_chart`]) and return it as a report figure titled
/// `title`.
pub fn figure(
    dir: &Path,
    file: &str,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    reference: Option<&Reference>,
) -> Result<Figure> {
    line_chart(&dir.join(file), title, x_label, y_label, series, reference)?;
    Ok(Figure::new(file, title))
}
