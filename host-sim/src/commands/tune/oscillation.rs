//! The oscillation of a signal: period, envelope growth and amplitude (the Ziegler–Nichols and
//! relay readings of Section 6.1).

use serde::Serialize;

/// The oscillation found in one signal.
#[derive(Clone, Debug, Serialize)]
pub struct Oscillation {
    /// Mean period between successive peaks of the same sign [s] (NaN if < 2 peaks).
    pub period_s: f64,
    /// Envelope growth rate fitted to ln|peaks| [1/s] (> 0 growing).
    pub growth_per_s: f64,
    /// Half the peak-to-peak amplitude over the last two periods.
    pub amplitude: f64,
    /// Number of peaks used.
    pub peaks: usize,
}

/// Period, growth and amplitude of the oscillation of `y(t)` after `skip_s`.
///
/// The signal is detrended (mean removed), then cut into half-cycles at zero crossings with a
/// hysteresis of 10 % of its RMS, so sample-to-sample noise does not count as an oscillation.
/// The period is the mean spacing of upward crossings, the growth rate a least-squares fit of
/// ln(peak |y|) of each half-cycle against its time.
pub fn analyse(t: &[f64], y: &[f64], skip_s: f64) -> Oscillation {
    let none = Oscillation {
        period_s: f64::NAN,
        growth_per_s: f64::NAN,
        amplitude: 0.0,
        peaks: 0,
    };
    let start = t.iter().position(|x| *x >= skip_s).unwrap_or(t.len());
    if y.len() < start + 8 {
        return none;
    }
    let (t, y) = (&t[start..], &y[start..]);
    let n = y.len() as f64;
    let mean = y.iter().sum::<f64>() / n;
    let rms = (y.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt();
    if !(rms > 0.0 && rms.is_finite()) {
        return none;
    }
    let band = 0.1 * rms;
    let mut sign = 0i8;
    let mut ups: Vec<f64> = Vec::new();
    let mut peaks: Vec<(f64, f64)> = Vec::new();
    let mut cur: Option<(f64, f64)> = None;
    for (ti, yi) in t.iter().zip(y) {
        let d = yi - mean;
        let s = if d > band {
            1
        } else if d < -band {
            -1
        } else {
            sign
        };
        if s != sign && sign != 0 {
            if let Some(p) = cur.take() {
                peaks.push(p);
            }
            if s > 0 {
                ups.push(*ti);
            }
        }
        if s != 0 {
            cur = match cur {
                Some((pt, pv)) if pv >= d.abs() => Some((pt, pv)),
                _ => Some((*ti, d.abs())),
            };
        }
        sign = s;
    }
    let period_s = if ups.len() >= 2 {
        (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64
    } else {
        f64::NAN
    };
    let growth_per_s = if peaks.len() >= 3 {
        let n = peaks.len() as f64;
        let (mx, my) = peaks
            .iter()
            .fold((0.0, 0.0), |(a, b), (x, p)| (a + x / n, b + p.ln() / n));
        let (mut num, mut den) = (0.0, 0.0);
        for (x, p) in &peaks {
            num += (x - mx) * (p.ln() - my);
            den += (x - mx) * (x - mx);
        }
        if den > 0.0 { num / den } else { f64::NAN }
    } else {
        f64::NAN
    };
    let amplitude = peaks.iter().rev().take(4).map(|p| p.1).fold(0.0, f64::max);
    Oscillation {
        period_s,
        growth_per_s,
        amplitude,
        peaks: peaks.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn analyse_finds_period_and_growth() {
        let t: Vec<f64> = (0..5000).map(|i| i as f64 * 1e-3).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|t| (0.5 * t).exp() * (2.0 * std::f64::consts::PI * t / 0.25).sin())
            .collect();
        let o = analyse(&t, &y, 0.0);
        assert!((o.period_s - 0.25).abs() < 2e-3, "{o:?}");
        assert!((o.growth_per_s - 0.5).abs() < 0.02, "{o:?}");
    }
}
