//! PNG plots of time histories (plotters, bitmap backend).

use std::path::Path;

use super::error::{PlotError, WriteError};
use plotters::prelude::*;

/// One line of a plot: its legend and its points `(t, y)` in time order.
pub struct Series {
    /// Legend text.
    pub name: String,
    /// Points, already reduced by a [`MinMax`] (bounded however long the run).
    pub points: Vec<(f64, f64)>,
}

/// Largest number of points kept per line; longer histories are reduced to the min and max of
/// each bucket, so peaks stay visible.
pub const MAX_POINTS: usize = 3000;

/// A bucket of consecutive samples: its lowest and highest point.
#[derive(Clone, Copy, Debug)]
struct Bucket {
    lo: (f64, f64),
    hi: (f64, f64),
}

impl Bucket {
    fn merge(self, o: Bucket) -> Bucket {
        Bucket {
            lo: if o.lo.1 < self.lo.1 { o.lo } else { self.lo },
            hi: if o.hi.1 > self.hi.1 { o.hi } else { self.hi },
        }
    }
}

/// Min/max decimation of a history of unknown length in bounded memory: samples fill buckets
/// of `bucket` samples; when [`MAX_POINTS`]/2 buckets are full, neighbours merge and buckets
/// double, so at most [`MAX_POINTS`] points are ever kept, and every extreme stays.
#[derive(Clone, Debug)]
pub struct MinMax {
    bucket: u64,
    filled: u64,
    cur: Option<Bucket>,
    done: Vec<Bucket>,
}

impl Default for MinMax {
    fn default() -> Self {
        Self {
            bucket: 1,
            filled: 0,
            cur: None,
            done: Vec::new(),
        }
    }
}

impl MinMax {
    /// Add one sample (non-finite values are skipped but count towards their bucket).
    pub fn push(&mut self, t: f64, y: f64) {
        if y.is_finite() {
            let b = Bucket {
                lo: (t, y),
                hi: (t, y),
            };
            self.cur = Some(self.cur.map_or(b, |c| c.merge(b)));
        }
        self.filled += 1;
        if self.filled < self.bucket {
            return;
        }
        if let Some(c) = self.cur.take() {
            self.done.push(c);
        }
        self.filled = 0;
        if self.done.len() >= MAX_POINTS / 2 {
            let merged: Vec<Bucket> = self
                .done
                .chunks(2)
                .map(|p| p.iter().copied().reduce(Bucket::merge).unwrap_or(p[0]))
                .collect();
            self.done = merged;
            self.bucket *= 2;
        }
    }

    /// The kept points in time order (each bucket's min and max).
    pub fn points(&self) -> Vec<(f64, f64)> {
        let mut out = Vec::with_capacity(2 * self.done.len() + 2);
        for b in self.done.iter().chain(self.cur.iter()) {
            let (a, z) = if b.lo.0 <= b.hi.0 {
                (b.lo, b.hi)
            } else {
                (b.hi, b.lo)
            };
            out.push(a);
            if z != a {
                out.push(z);
            }
        }
        out
    }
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

/// Draw `series` over the time axis `t_span_s` into a PNG at `path`.
pub fn time_history(
    path: &Path,
    title: &str,
    y_label: &str,
    t_span_s: (f64, f64),
    series: &[Series],
) -> Result<(), WriteError> {
    let lines: Vec<(&str, &[(f64, f64)])> = series
        .iter()
        .map(|s| (s.name.as_str(), s.points.as_slice()))
        .collect();
    let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, pts) in &lines {
        for &(_, y) in pts.iter() {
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
    let (x0, mut x1) = t_span_s;
    if x1 <= x0 {
        x1 = x0 + 1e-3;
    }
    let err = |error: PlotError| WriteError::Plot {
        path: path.to_path_buf(),
        error,
    };

    let root = BitMapBackend::new(path, (1100, 480)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(90)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(y_label)
        .y_label_formatter(&|v| label(*v, y1 - y0, y0.abs().max(y1.abs())))
        .label_style(("sans-serif", 15))
        .draw()
        .map_err(err)?;
    for (i, (name, pts)) in lines.into_iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(1)))
            .map_err(err)?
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
            .map_err(err)?;
    }
    root.present().map_err(err)?;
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
        let mut m = MinMax::default();
        for (t, y) in t.iter().zip(&y) {
            m.push(*t, *y);
        }
        let d = m.points();
        assert!(d.len() <= MAX_POINTS + 2, "{}", d.len());
        assert!(d.iter().any(|&(_, v)| v == 7.0));
        assert!(d.iter().any(|&(_, v)| v == -3.0));
        assert!(d.windows(2).all(|w| w[0].0 <= w[1].0), "time order");
        // 10⁷ samples: still bounded.
        let mut m = MinMax::default();
        for i in 0..10_000_000u64 {
            m.push(i as f64, (i % 977) as f64);
        }
        assert!(m.points().len() <= MAX_POINTS + 2);
    }
}
