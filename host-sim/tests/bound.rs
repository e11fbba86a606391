//! The rigid-car bound (host-sim/src/bound.rs) against closed forms.

use maglev_host_sim::bound::{BoundOptions, Track, curve, min_accel, min_half_band, min_last_mean};

const D: [f64; 4] = [9.375, 3.125, -3.125, -9.375];
const DT: f64 = 0.002;

fn track(n: usize, f: impl Fn(f64, f64) -> f64) -> Track {
    Track {
        step_s: DT,
        positions_m: D.to_vec(),
        rail_m: D
            .iter()
            .map(|&d| (0..n).map(|s| f(s as f64 * DT, d)).collect())
            .collect(),
    }
}

fn free() -> BoundOptions {
    BoundOptions {
        step_ticks: 1,
        start_at_rest: false,
    }
}

/// The discrete second difference of Z sin(ωt) peaks at Z (2 sin(ωΔt/2)/Δt)², which tends
/// to Z ω².
fn discrete_peak(z: f64, w: f64) -> f64 {
    z * (2.0 * (w * DT / 2.0).sin() / DT).powi(2)
}

#[test]
fn rigid_heave_track_is_followed_exactly_at_amplitude_times_omega_squared() {
    let (z, w) = (0.004, 2.0 * std::f64::consts::PI * 1.25); // 4 mm at 1.25 Hz
    let t = track(801, |t, _| z * (w * t).sin());
    // band 1e-10 m (not exactly 0: an interior-point method wants an interior); it lets the
    // acceleration drop by at most 4e-10/Δt² = 1e-4 m/s²
    let p = min_accel(&t, 1e-10, free()).unwrap();
    let expect = discrete_peak(z, w);
    assert!((expect - z * w * w).abs() / (z * w * w) < 1e-3);
    assert!(
        (p.a_v_max_mps2 - expect).abs() / expect < 5e-3,
        "a = {} vs Z ω² = {expect}",
        p.a_v_max_mps2
    );
    assert!(p.half_band_m < 1e-6, "band {}", p.half_band_m);
    // with a_v,max allowed at that value the band is zero
    let b = min_half_band(&t, expect * 1.01, free()).unwrap();
    assert!(b.half_band_m < 2e-6, "band {}", b.half_band_m);
    // and with half of it, not
    let b = min_half_band(&t, expect * 0.5, free()).unwrap();
    assert!(b.half_band_m > 1e-4, "band {}", b.half_band_m);
}

#[test]
fn rigid_pitch_track_needs_the_outer_magnets_acceleration() {
    let (th, w) = (2e-4, 2.0 * std::f64::consts::PI * 0.8); // pitch 0.2 mrad at 0.8 Hz
    let t = track(1251, |t, d| d * th * (w * t).sin());
    let p = min_accel(&t, 1e-10, free()).unwrap();
    let expect = discrete_peak(9.375 * th, w);
    assert!(
        (p.a_v_max_mps2 - expect).abs() / expect < 5e-3,
        "a = {} vs d θ ω² = {expect}",
        p.a_v_max_mps2
    );
}

#[test]
fn pure_bending_track_gives_the_minimax_line_fit() {
    // z_k = c d_k²: no heave or pitch fits it; the best line through (d_k, c d_k²) in the
    // max norm is the constant midway, residual c (9.375² − 3.125²)/2, whatever a_v,max.
    let c = 2e-5;
    let t = track(300, |_, d| c * d * d);
    let expect = c * (9.375f64.powi(2) - 3.125f64.powi(2)) / 2.0;
    for a in [1e-6, 0.1, 1.0] {
        let p = min_half_band(&t, a, free()).unwrap();
        assert!(
            (p.half_band_m - expect).abs() < 1e-4 * expect,
            "a ≤ {a}: band {} vs {expect}",
            p.half_band_m
        );
    }
    // bending plus rigid heave: the rigid part costs nothing when the acceleration allows it
    let (z, w) = (0.003, 2.0 * std::f64::consts::PI * 0.5);
    let t = track(1001, |t, d| c * d * d + z * (w * t).sin());
    let p = min_half_band(&t, discrete_peak(z, w) * 1.02, free()).unwrap();
    assert!(
        (p.half_band_m - expect).abs() < 2e-3 * expect,
        "band {} vs {expect}",
        p.half_band_m
    );
}

#[test]
fn curve_is_monotone_and_starting_at_rest_only_costs() {
    // a rough track: a few incommensurate sines per magnet plus bending
    let t = track(1500, |t, d| {
        0.002 * (3.1 * t).sin() + 0.001 * (11.0 * t + d).sin() + 3e-4 * (37.0 * t - 0.3 * d).cos()
    });
    let accels = [0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 3.0];
    let pts = curve(&t, &accels, free()).unwrap();
    for w in pts.windows(2) {
        assert!(
            w[1].half_band_m <= w[0].half_band_m + 1e-7,
            "not monotone: {w:?}"
        );
    }
    for (p, a) in pts.iter().zip(accels) {
        assert!(p.a_v_max_mps2 <= a * (1.0 + 1e-4) + 1e-9, "{p:?} above {a}");
    }
    let rest = curve(&t, &accels, BoundOptions::default()).unwrap();
    for (r, f) in rest.iter().zip(&pts) {
        assert!(r.half_band_m >= f.half_band_m - 1e-7, "{r:?} < {f:?}");
    }
    // the reverse LP agrees with the forward one
    let mid = pts[3];
    let back = min_accel(&t, mid.half_band_m, free()).unwrap();
    assert!(
        (back.a_v_max_mps2 - 0.2).abs() < 0.2 * 5e-3,
        "min a at band {} = {}",
        mid.half_band_m,
        back.a_v_max_mps2
    );
}

#[test]
fn bad_tracks_are_errors_not_panics() {
    let mut t = track(10, |_, _| 0.0);
    t.rail_m[2][3] = f64::NAN;
    assert!(min_half_band(&t, 0.1, free()).is_err());
    let t = track(2, |_, _| 0.0);
    assert!(min_half_band(&t, 0.1, free()).is_err());
}

fn at_rest() -> BoundOptions {
    BoundOptions {
        step_ticks: 1,
        start_at_rest: true,
    }
}

#[test]
fn last_mean_floor_of_a_rigid_track_is_zero() {
    // heave Z (1 − cos ωt) and pitch Θ (1 − cos ωt): starts at rest, peak acceleration Z ω²
    // (0.4 m/s²) and d_max Θ ω² (0.3 m/s²): reachable with A = 1.
    let w = 2.0 * std::f64::consts::PI * 0.5;
    let (z, th) = (0.04, 0.0032);
    let t = track(1500, |t, d| (z + d * th) * (1.0 - (w * t).cos()));
    let p = min_last_mean(&t, 1.0, 1.0, None, at_rest()).unwrap();
    assert!(p.mean_error_m < 1e-7, "floor {}", p.mean_error_m);
    assert!(p.a_v_max_mps2 <= 1.0 + 1e-6, "a {}", p.a_v_max_mps2);
}

#[test]
fn last_mean_floor_is_the_non_rigid_residual_of_the_window() {
    // A rigid heave wave plus a bending pattern p = (1, −1, −1, 1), orthogonal to 1 and d_k,
    // of amplitude 3ε before the last second and ε within it: no line ū + d_k θ̄ fits ε p
    // better than ε in the max norm (the outer pair's and the inner pair's mean residuals are
    // ε − ū and −ε − ū), so the floor is ε, whatever came before the window.
    let eps = 0.0004;
    let n = 1500;
    let window_start = (n - 500) as f64 * DT; // the last 500 samples = 1 s
    let w = 2.0 * std::f64::consts::PI * 0.3;
    let t = track(n, |t, d| {
        let bend = if d.abs() > 5.0 { 1.0 } else { -1.0 };
        let amp = if t >= window_start - 1e-12 {
            eps
        } else {
            3.0 * eps
        };
        0.005 * (1.0 - (w * t).cos()) + amp * bend
    });
    let p = min_last_mean(&t, 0.5, 1.0, None, at_rest()).unwrap();
    assert!(
        (p.mean_error_m - eps).abs() < 1e-6 * eps.max(1e-3),
        "floor {} vs {eps}",
        p.mean_error_m
    );
    // a loose band changes nothing; one below the bending before the window is infeasible
    let q = min_last_mean(&t, 0.5, 1.0, Some(0.01), at_rest()).unwrap();
    assert!((q.mean_error_m - eps).abs() < 1e-6 * eps.max(1e-3), "{q:?}");
    assert!(q.half_band_m <= 0.01 + 1e-6, "{q:?}");
    assert!(min_last_mean(&t, 0.5, 1.0, Some(2.0 * eps), at_rest()).is_err());
}

#[test]
fn last_mean_floor_of_an_unreachable_step_is_what_full_acceleration_leaves() {
    // The rail sits H above the car's start from t = 0. From rest with |Δ²u| ≤ A Δt² the
    // highest trajectory is u_s = A Δt² (s − 1) s / 2 (full acceleration throughout; every
    // other one lies below it pointwise), so when even its last-second mean is short of H the
    // floor is H minus that mean (pitch can only lower one end's mean).
    let (h, a, n, window) = (0.05, 0.01, 1500usize, 500usize);
    let t = track(n, |_, _| h);
    let mean_full: f64 = (n - window..n)
        .map(|s| a * DT * DT * ((s as f64 - 1.0) * s as f64) / 2.0)
        .sum::<f64>()
        / window as f64;
    assert!(mean_full < h);
    let expect = h - mean_full;
    let p = min_last_mean(&t, a, 1.0, None, at_rest()).unwrap();
    assert!(
        (p.mean_error_m - expect).abs() < 1e-5 * expect,
        "floor {} vs {expect}",
        p.mean_error_m
    );
    // four times the acceleration: the last-second mean can reach H, the floor is 0
    let q = min_last_mean(&t, 4.0 * a, 1.0, None, at_rest()).unwrap();
    assert!(q.mean_error_m < 1e-7, "{q:?}");
}
