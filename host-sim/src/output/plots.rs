//! PNG plots of time histories (plotters, bitmap backend).

use std::path::Path;

use anyhow::{Result, anyhow};
use plotters::prelude::*;

/// One line of a plot: its legend and its values (same length as the time axis).
pub struct Series<'a> {
    /// Legend text.
    pub name: String,
    /// Values, one per time point.
    pub values: &'a [f64],
}

/// Largest number of points drawn per line; longer series are reduced to the min and max of
/// each bucket, so peaks stay visible.
const MAX_POINTS: usize = 3000;

fn decimate(t: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    let n = t.len().min(y.len());
    if n <= MAX_POINTS {
        return (0..n)
            .filter(|&i| y[i].is_finite())
            .map(|i| (t[i], y[i]))
            .collect();
    }
    let bucket = n.div_ceil(MAX_POINTS / 2);
    let mut out = Vec::with_capacity(MAX_POINTS + 2);
    let mut i = 0;
    while i < n {
        let end = (i + bucket).min(n);
        let mut lo: Option<usize> = None;
        let mut hi: Option<usize> = None;
        for j in i..end {
            if !y[j].is_finite() {
                continue;
            }
            if lo.is_none_or(|l| y[j] < y[l]) {
                lo = Some(j);
            }
            if hi.is_none_or(|h| y[j] > y[h]) {
                hi = Some(j);
            }
        }
        if let (Some(a), Some(b)) = (lo, hi) {
            let (a, b) = if a <= b { (a, b) } else { (b, a) };
            out.push((t[a], y[a]));
            if b != a {
                out.push((t[b], y[b]));
            }
        }
        i = end;
    }
    out
}

/// Tick label: fixed decimals fitted to the axis span, or exponent form for tiny/huge axes.
fn label(v: f64, span: f64, max_abs: f64) -> String {
    if span >= 1e-3 && max_abs < 1e6 {
        let decimals = (2.0 - span.log10().floor()).clamp(0.0, 5.0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.2e}")
    }
}

/// Draw `series` against `t_s` into a PNG at `path`.
pub fn time_history(
    path: &Path,
    title: &str,
    y_label: &str,
    t_s: &[f64],
    series: &[Series<'_>],
) -> Result<()> {
    let lines: Vec<(String, Vec<(f64, f64)>)> = series
        .iter()
        .map(|s| (s.name.clone(), decimate(t_s, s.values)))
        .collect();
    let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, pts) in &lines {
        for &(_, y) in pts {
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if !y0.is_finite() || !y1.is_finite() {
        (y0, y1) = (-1.0, 1.0);
    }
    let span = (y1 - y0).abs();
    let pad = if span > 0.0 {
        0.05 * span
    } else {
        (y0.abs() * 0.05).max(1e-9)
    };
    let (y0, y1) = (y0 - pad, y1 + pad);
    let x0 = t_s.first().copied().unwrap_or(0.0);
    let mut x1 = t_s.last().copied().unwrap_or(1.0);
    if x1 <= x0 {
        x1 = x0 + 1e-3;
    }
    let err = |e: &dyn std::fmt::Debug| anyhow!("plot `{}`: {e:?}", path.display());

    let root = BitMapBackend::new(path, (1100, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(90)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(y_label)
        .y_label_formatter(&|v| label(*v, y1 - y0, y0.abs().max(y1.abs())))
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(|e| err(&e))?;
    for (i, (name, pts)) in lines.into_iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(1)))
            .map_err(|e| err(&e))?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    if series.iter().any(|s| !s.name.is_empty()) {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_extremes() {
        let t: Vec<f64> = (0..100_000).map(|i| i as f64 * 1e-3).collect();
        let mut y = vec![0.0; t.len()];
        y[54_321] = 7.0;
        y[12_345] = -3.0;
        let d = decimate(&t, &y);
        assert!(d.len() <= MAX_POINTS + 2, "{}", d.len());
        assert!(d.iter().any(|&(_, v)| v == 7.0));
        assert!(d.iter().any(|&(_, v)| v == -3.0));
    }
}
