//! The rigid-car bound (host-sim/src/bound.rs) against closed forms.

use maglev_host_sim::bound::{BoundOptions, Track, curve, min_accel, min_half_band};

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
