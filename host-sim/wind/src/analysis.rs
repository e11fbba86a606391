//! Sample statistics of a generated field, to check it against the targets of Eqs. 24–25:
//! one-sided periodograms, cross-periodograms and log-band averaging.

use rustfft::FftPlanner;
/// The complex type of the spectra (re-exported from `rustfft`).
pub use rustfft::num_complex::Complex;

/// The forward DFT X_k = Σ_p x_p e^{−2πi kp/M} of each series (all of length M).
pub fn spectra(series: &[&[f64]]) -> Vec<Vec<Complex<f64>>> {
    let m = series.first().map_or(0, |s| s.len());
    if m == 0 {
        return Vec::new();
    }
    let fft = FftPlanner::<f64>::new().plan_fft_forward(m);
    series
        .iter()
        .map(|s| {
            let mut buf: Vec<Complex<f64>> = s.iter().map(|&v| Complex::new(v, 0.0)).collect();
            buf.resize(m, Complex::new(0.0, 0.0));
            fft.process(&mut buf);
            buf
        })
        .collect()
}

/// One-sided cross-periodogram 2 X_a X_b* Δt / M at bins k = 1..⌊(M−1)/2⌋, frequency k/(M Δt).
/// For a full period of an Eq. 23 field each bin is one harmonic and E[Ŝ_aa] = S(n_k).
/// Returns (frequencies [Hz], values [m²/s²/Hz]).
pub fn cross_periodogram(
    xa: &[Complex<f64>],
    xb: &[Complex<f64>],
    dt_s: f64,
) -> (Vec<f64>, Vec<Complex<f64>>) {
    let m = xa.len().min(xb.len());
    let kmax = m.saturating_sub(1) / 2;
    let scale = 2.0 * dt_s / m as f64;
    let f = (1..=kmax).map(|k| k as f64 / (m as f64 * dt_s)).collect();
    let v = (1..=kmax).map(|k| xa[k] * xb[k].conj() * scale).collect();
    (f, v)
}

/// Log-spaced bands from `f_lo` to `f_hi` [Hz], `per_decade` per decade; each band with at
/// least one bin gets the mean frequency and the mean of every column of `values`
/// (`values[c][k]` at `freq[k]`). Returns (band centre frequencies, band means per column).
pub fn band_average(
    freq: &[f64],
    values: &[Vec<f64>],
    f_lo: f64,
    f_hi: f64,
    per_decade: usize,
) -> (Vec<f64>, Vec<Vec<f64>>) {
    let mut centres = Vec::new();
    let mut means: Vec<Vec<f64>> = vec![Vec::new(); values.len()];
    if !(f_lo > 0.0 && f_hi > f_lo) || per_decade == 0 {
        return (centres, means);
    }
    let ratio = 10f64.powf(1.0 / per_decade as f64);
    let mut lo = f_lo;
    while lo < f_hi {
        let hi = (lo * ratio).min(f_hi);
        let idx: Vec<usize> = (0..freq.len())
            .filter(|&k| freq[k] >= lo && freq[k] < hi)
            .collect();
        if !idx.is_empty() {
            let nb = idx.len() as f64;
            centres.push(idx.iter().map(|&k| freq[k]).sum::<f64>() / nb);
            for (c, col) in values.iter().enumerate() {
                means[c].push(idx.iter().map(|&k| col[k]).sum::<f64>() / nb);
            }
        }
        lo = hi;
    }
    (centres, means)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periodogram_of_a_cosine_is_its_power() {
        // x = A cos(2π k0 p / M + φ): Ŝ(k0) Δf = A²/2, 0 elsewhere (Parseval).
        let (m, dt, k0, amp) = (200usize, 0.1, 7usize, 1.7);
        let x: Vec<f64> = (0..m)
            .map(|p| amp * (2.0 * std::f64::consts::PI * (k0 * p) as f64 / m as f64 + 0.3).cos())
            .collect();
        let xs = spectra(&[&x]);
        let (f, s) = cross_periodogram(&xs[0], &xs[0], dt);
        let df = 1.0 / (m as f64 * dt);
        assert!((f[k0 - 1] - k0 as f64 * df).abs() < 1e-12);
        assert!((s[k0 - 1].re * df - amp * amp / 2.0).abs() < 1e-10);
        let rest: f64 = s
            .iter()
            .enumerate()
            .filter(|(k, _)| *k != k0 - 1)
            .map(|(_, v)| v.norm())
            .sum();
        assert!(rest < 1e-10);
    }
}
