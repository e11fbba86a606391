//! Loop margins of the state feedback at the plant input: the return ratio
//! L(z) = Kᵀ (zI − A)⁻¹ B on the unit circle z = e^{jωT}, ω from 1 mHz to Nyquist.
//! Gain margins (below and above 1) where L crosses the negative real axis, phase margin
//! where |L| = 1, delay margin = phase margin / ω_c (in seconds and in ticks).

use nalgebra::{Complex, DMatrix, DVector};

use super::ModeModel;

/// Margins of one loop.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Margins {
    /// Smallest gain factor > 1 that destabilises (∞ if none) [-].
    pub gain_up: f64,
    /// Largest gain factor < 1 that destabilises (0 if none) [-].
    pub gain_down: f64,
    /// Phase margin at the gain crossover [deg] (180 if |L| < 1 everywhere).
    pub phase_deg: f64,
    /// Gain crossover frequency [Hz].
    pub crossover_hz: f64,
    /// Delay margin [s].
    pub delay_s: f64,
}

/// L(e^{jωT}) = Kᵀ (e^{jωT} I − A)⁻¹ B.
pub fn return_ratio(model: &ModeModel, k: &DVector<f64>, omega: f64) -> Complex<f64> {
    let n = model.a.nrows();
    let z = Complex::from_polar(1.0, omega * model.period_s);
    let m = DMatrix::<Complex<f64>>::from_fn(n, n, |i, j| {
        let d = if i == j { z } else { Complex::new(0.0, 0.0) };
        d - Complex::new(model.a[(i, j)], 0.0)
    });
    let b = model.b.map(|x| Complex::new(x, 0.0));
    match m.lu().solve(&b) {
        Some(x) => k
            .iter()
            .zip(x.iter())
            .map(|(ki, xi)| xi * *ki)
            .fold(Complex::new(0.0, 0.0), |s, v| s + v),
        None => Complex::new(f64::INFINITY, 0.0),
    }
}

/// Margins by a logarithmic frequency sweep (4000 points) with linear refinement.
pub fn margins(model: &ModeModel, k: &DVector<f64>) -> Margins {
    let nyq = core::f64::consts::PI / model.period_s;
    let (lo, n) = (2.0 * core::f64::consts::PI * 1e-3, 4000);
    let w = |i: usize| lo * (nyq / lo).powf(i as f64 / n as f64) * (1.0 - 1e-9);
    let mut m = Margins {
        gain_up: f64::INFINITY,
        gain_down: 0.0,
        phase_deg: 180.0,
        crossover_hz: 0.0,
        delay_s: f64::INFINITY,
    };
    let mut prev = (w(0), return_ratio(model, k, w(0)));
    let mut best_pm = f64::INFINITY;
    for i in 1..=n {
        let wi = w(i);
        let l = return_ratio(model, k, wi);
        let (w0, l0) = prev;
        // Crossing of the real axis (sign change of Im L) on its negative side.
        if l0.im.signum() != l.im.signum() {
            let f = l0.im / (l0.im - l.im);
            let re = l0.re + f * (l.re - l0.re);
            if re < 0.0 {
                let g = 1.0 / -re;
                if g > 1.0 {
                    m.gain_up = m.gain_up.min(g);
                } else {
                    m.gain_down = m.gain_down.max(g);
                }
            }
        }
        // Gain crossover |L| = 1.
        if (l0.norm() - 1.0).signum() != (l.norm() - 1.0).signum() {
            let f = (l0.norm() - 1.0) / (l0.norm() - l.norm());
            let wc = w0 + f * (wi - w0);
            let lc = return_ratio(model, k, wc);
            // Phase margin: angle between L and −1.
            let pm = (lc / Complex::new(-1.0, 0.0)).arg().abs();
            if pm.to_degrees() < best_pm {
                best_pm = pm.to_degrees();
                m.phase_deg = best_pm;
                m.crossover_hz = wc / (2.0 * core::f64::consts::PI);
                m.delay_s = pm / wc;
            }
        }
        prev = (wi, l);
    }
    m
}
