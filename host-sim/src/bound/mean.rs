//! The floor of the last-second mean (issue 10: "mean gap over the last second within 1 % of
//! h0"): the smallest worst per-magnet mean gap error over the run's last `window_s` that any
//! rigid car reaches on the recorded track, at a given a_v,max and optionally a given half-band.
//!
//! With the variables of the bound's LP ([`super`]: u, φ = d_ref θ in mm, and one column m):
//!
//! ```text
//! minimise  m   subject to  |(1/L) Σ_{s ∈ last L samples} (u_s + c_k φ_s − z_{k,s})| ≤ m   (every magnet k)
//!                           |Δ²(u + c_k φ)_s| / Δt² ≤ A                                 (outer magnets, every s)
//!                           |u_s + c_k φ_s − z_{k,s}| ≤ b                                (optional, every k, s)
//! ```
//!
//! L = round(window_s / Δt). Without the band rows and with A large enough for the car to get
//! anywhere in the run, the floor is the minimax residual of the last-window means z̄_k over a
//! line ū + d_k θ̄ (the non-rigid part of the track averaged over the window); a track that is a
//! rigid motion has floor 0 (`host-sim/tests/bound.rs` checks both). The mean is over the
//! solver's samples (every `step_ticks`-th tick), so with a coarse step it is the mean of
//! those samples, not of every tick.

use super::{
    BoundError, BoundOptions, Goal, Layout, MM, Track, accel_rows, gap_rows, solve_lp, start_rows,
};

/// One solution of the last-mean LP: the figures of the trajectory it found.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MeanPoint {
    /// Worst per-magnet |mean of (h_k − h0)| over the last window [m].
    pub mean_error_m: f64,
    /// a_v,max of the trajectory [m/s²] (Eq. 31, finite differences).
    pub a_v_max_mps2: f64,
    /// Its half-band max |h_k − h0| [m].
    pub half_band_m: f64,
}

/// The smallest worst last-`window_s` mean gap error of any rigid-car trajectory with
/// a_v,max ≤ `a_max_mps2` and, when `half_band_m` is given, every gap within h0 ± that
/// (module docs). An infeasible band is the solver's `PrimalInfeasible` error.
pub fn min_last_mean(
    track: &Track,
    a_max_mps2: f64,
    window_s: f64,
    half_band_m: Option<f64>,
    opts: BoundOptions,
) -> Result<MeanPoint, BoundError> {
    track.check()?;
    let t = track.every(opts.step_ticks);
    t.check()?;
    let at = Layout::new(&t);
    let window = window_samples(&t, window_s);
    let goal = Goal::LastMean {
        a_max_mps2,
        window_s,
    };
    let (mut lp, zero_rows) = start_rows(&at, opts);
    lp.row(&[(at.acc, 1.0)], a_max_mps2.max(0.0));
    mean_rows(&mut lp, &t, &at, window);
    if let Some(b) = half_band_m {
        gap_rows(&mut lp, &t, &at, Some(b.max(0.0) * MM));
    }
    accel_rows(&mut lp, &at);
    let x = solve_lp(lp, zero_rows, &at, goal)?;
    let p = super::trajectory_point(&t, &at, &x);
    Ok(MeanPoint {
        mean_error_m: last_mean_error(&t, &at, &x, window) / MM,
        a_v_max_mps2: p.a_v_max_mps2,
        half_band_m: p.half_band_m,
    })
}

/// Samples in the last `window_s` (at least 1, at most the track).
fn window_samples(t: &Track, window_s: f64) -> usize {
    let w = if window_s.is_finite() {
        (window_s / t.step_s).round()
    } else {
        1.0
    };
    (w.max(1.0) as usize).min(t.len())
}

/// ±((1/L) Σ (u + c_k φ) − z̄_k) ≤ m for each magnet, with m in the band column.
fn mean_rows(lp: &mut super::Lp, t: &Track, at: &Layout, window: usize) {
    let first = at.n - window;
    let inv = 1.0 / window as f64;
    for (k, rail) in t.rail_m.iter().enumerate() {
        let zbar = rail[first..].iter().sum::<f64>() * inv * MM;
        let mut pos: Vec<(usize, f64)> = Vec::with_capacity(2 * window + 1);
        for s in first..at.n {
            pos.push((at.u + s, inv));
            pos.push((at.phi + s, at.c[k] * inv));
        }
        let mut neg: Vec<(usize, f64)> = pos.iter().map(|&(j, v)| (j, -v)).collect();
        pos.push((at.band, -1.0));
        neg.push((at.band, -1.0));
        lp.row(&pos, zbar);
        lp.row(&neg, -zbar);
    }
}

/// The worst per-magnet |mean of (u + c_k φ − z_k)| over the last `window` samples of `x` [mm].
fn last_mean_error(t: &Track, at: &Layout, x: &[f64], window: usize) -> f64 {
    let first = at.n - window;
    t.rail_m
        .iter()
        .enumerate()
        .map(|(k, rail)| {
            let sum: f64 = (first..at.n)
                .map(|s| x[at.u + s] + at.c[k] * x[at.phi + s] - rail[s] * MM)
                .sum();
            (sum / window as f64).abs()
        })
        .fold(0.0f64, f64::max)
}
