//! Statistical and exactness tests of the generated wind field (Eqs. 23–25, NOTES #17, #18).

use maglev_scenario::WindConfig;
use maglev_wind::analysis::{band_average, cross_periodogram, spectra};
use maglev_wind::field::{direct_sum, grid};
use maglev_wind::{WindField, WindSpectrum};

fn paper() -> WindConfig {
    WindConfig {
        enabled: true,
        ..WindConfig::default()
    }
}

/// Full-period fields of the paper's config for `seeds` seeds.
fn ensemble(cfg: &WindConfig, seeds: u64) -> Vec<WindField> {
    let (m, dt) = grid(cfg).unwrap();
    (0..seeds)
        .map(|seed| {
            let f = WindField::generate(cfg, m as f64 * dt, 1000 + seed).unwrap();
            assert!(f.is_full_period());
            f
        })
        .collect()
}

#[test]
fn fft_equals_direct_double_sum() {
    // (a) paper's Δf and Δt (M = 5000), 6 points, all 1024 frequencies, 40 grid times.
    // (b) folding: N_f = 700 > M = 500 (frequencies beyond Nyquist alias, the sum stays exact).
    let cases = [
        WindConfig {
            points: 6,
            ..paper()
        },
        WindConfig {
            points: 5,
            frequencies: 700,
            frequency_step_hz: 0.02,
            point_spacing_m: 2.0,
            ..paper()
        },
    ];
    for cfg in &cases {
        let (m, dt) = grid(cfg).unwrap();
        let field = WindField::generate(cfg, m as f64 * dt, 42).unwrap();
        let idx: Vec<usize> = (0..40).map(|k| (k * 997 + 3) % m).collect();
        let times: Vec<f64> = idx.iter().map(|&p| p as f64 * dt).collect();
        let direct = direct_sum(cfg, 42, &times).unwrap();
        let mut worst: f64 = 0.0;
        let mut rms: f64 = 0.0;
        for (j, direct_j) in direct.iter().enumerate().take(cfg.points as usize) {
            for (k, &p) in idx.iter().enumerate() {
                worst = worst.max((field.series[j][p] - direct_j[k]).abs());
                rms = rms.max(direct_j[k].abs());
            }
        }
        println!("FFT vs direct: max |Δw| = {worst:e} m/s (max |w| = {rms:.3})");
        assert!(rms > 0.1, "field is trivially zero");
        assert!(worst < 1e-9, "FFT and direct sum differ by {worst:e} m/s");
    }
}

/// NOTES #18: the variance is ∫ S dn over Hz up to N_f Δf (≈ 0.907 × 6 u*² = 5.39 m²/s²),
/// not 2π times that.
#[test]
fn variance_is_integral_of_spectrum_per_hz() {
    let cfg = paper();
    let spec = WindSpectrum::from_config(&cfg);
    let target = spec.variance_up_to(cfg.frequencies as f64 * cfg.frequency_step_hz);
    let discrete: f64 = (1..=cfg.frequencies)
        .map(|i| spec.psd_per_hz(i as f64 * cfg.frequency_step_hz) * cfg.frequency_step_hz)
        .sum();
    let fields = ensemble(&cfg, 24);
    let mut sum = 0.0;
    let mut count = 0.0;
    for f in &fields {
        for s in &f.series {
            sum += s.iter().map(|w| w * w).sum::<f64>();
            count += s.len() as f64;
        }
    }
    let var = sum / count;
    println!(
        "variance: sample {var:.3}, Σ S_i Δf {discrete:.3}, ∫₀^2.048 S dn {target:.3}, \
         6u*² {:.3} m²/s²",
        spec.variance_up_to(f64::INFINITY)
    );
    assert!(
        (var / discrete - 1.0).abs() < 0.05,
        "sample {var} vs Σ S Δf {discrete}"
    );
    assert!(
        (var / target - 1.0).abs() < 0.06,
        "sample {var} vs ∫S {target}"
    );
    // The classic slip (S integrated over ω in rad/s) is 2π× off and must fail this test.
    assert!((var / (2.0 * std::f64::consts::PI * target) - 1.0).abs() > 0.5);
}

#[test]
fn ensemble_psd_matches_kaimal_in_energetic_band() {
    let cfg = paper();
    let fields = ensemble(&cfg, 32);
    let mut acc: Vec<f64> = Vec::new();
    let mut freq = Vec::new();
    let mut count = 0.0;
    for f in &fields {
        let refs: Vec<&[f64]> = f.series.iter().map(|s| s.as_slice()).collect();
        for x in spectra(&refs) {
            let (fr, s) = cross_periodogram(&x, &x, f.dt_s);
            if acc.is_empty() {
                acc = vec![0.0; s.len()];
                freq = fr;
            }
            acc.iter_mut().zip(&s).for_each(|(a, v)| *a += v.re);
            count += 1.0;
        }
    }
    acc.iter_mut().for_each(|a| *a /= count);
    // Target written out independently of the crate (Eq. 24 per Hz, NOTES #18).
    let us = 0.4 * cfg.mean_speed_mps / (cfg.height_m / cfg.roughness_m).ln();
    let zu = cfg.height_m / cfg.mean_speed_mps;
    let target: Vec<f64> = freq
        .iter()
        .map(|&n| 200.0 * us * us * zu / (1.0 + 50.0 * n * zu).powf(5.0 / 3.0))
        .collect();
    let (centres, means) = band_average(&freq, &[acc, target], 0.02, 1.0, 5);
    let mut worst: f64 = 0.0;
    for (k, n) in centres.iter().enumerate() {
        let ratio = means[0][k] / means[1][k];
        println!("PSD band {n:.4} Hz: sample/target = {ratio:.4}");
        worst = worst.max((ratio - 1.0).abs());
    }
    println!("PSD: worst band deviation {:.2} %", 100.0 * worst);
    assert!(centres.len() >= 8);
    assert!(
        worst < 0.10,
        "ensemble PSD off the Kaimal target by {worst}"
    );
}

#[test]
fn ensemble_coherence_matches_target() {
    let cfg = paper();
    let fields = ensemble(&cfg, 16);
    for lag in [1usize, 5] {
        let d = lag as f64 * cfg.point_spacing_m;
        let (mut co, mut paa, mut pbb) = (Vec::new(), Vec::new(), Vec::new());
        let mut freq = Vec::new();
        for f in &fields {
            let refs: Vec<&[f64]> = f.series.iter().map(|s| s.as_slice()).collect();
            let xs = spectra(&refs);
            for a in 0..xs.len() - lag {
                let (fr, sab) = cross_periodogram(&xs[a], &xs[a + lag], f.dt_s);
                let (_, saa) = cross_periodogram(&xs[a], &xs[a], f.dt_s);
                let (_, sbb) = cross_periodogram(&xs[a + lag], &xs[a + lag], f.dt_s);
                if co.is_empty() {
                    co = vec![0.0; sab.len()];
                    paa = co.clone();
                    pbb = co.clone();
                    freq = fr;
                }
                for k in 0..sab.len() {
                    co[k] += sab[k].re;
                    paa[k] += saa[k].re;
                    pbb[k] += sbb[k].re;
                }
            }
        }
        // Target written out independently of the crate: Davenport exp(−λ n ℓ / U), n in Hz.
        let target: Vec<f64> = freq
            .iter()
            .map(|&n| (-cfg.coherence_decay * n * d / cfg.mean_speed_mps).exp())
            .collect();
        let (centres, m) = band_average(&freq, &[co, paa, pbb, target], 0.01, 1.0, 5);
        let mut worst: f64 = 0.0;
        for k in 0..centres.len() {
            let sample = m[0][k] / (m[1][k] * m[2][k]).sqrt();
            println!(
                "coherence {d} m, {:.4} Hz: sample {sample:.3}, target {:.3}",
                centres[k], m[3][k]
            );
            worst = worst.max((sample - m[3][k]).abs());
        }
        println!("coherence {d} m: worst |Δ| = {worst:.3}");
        assert!(worst < 0.05, "coherence at {d} m off by {worst}");
    }
}

#[test]
fn robust_for_400_points_near_unit_coherence_and_calm_air() {
    // Close points and a strong wind: C = exp(−7·n·0.05/40) > 0.99 over most of the band.
    let cfg = WindConfig {
        points: 400,
        point_spacing_m: 0.05,
        mean_speed_mps: 40.0,
        frequencies: 256,
        ..paper()
    };
    let f = WindField::generate(&cfg, 10.0, 7).unwrap();
    assert_eq!(f.series.len(), 400);
    assert!(f.series.iter().flatten().all(|w| w.is_finite()));
    // Neighbours 5 cm apart must be almost identical, and the field is not trivially zero.
    let s0 = &f.series[200];
    let s1 = &f.series[201];
    let d: f64 = s0
        .iter()
        .zip(s1)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let amp: f64 = s0.iter().map(|a| a.abs()).fold(0.0, f64::max);
    assert!(amp > 0.5 && d < 0.05 * amp, "amp {amp}, neighbour diff {d}");

    // U = 0: no turbulence, no NaN.
    let calm = WindConfig {
        mean_speed_mps: 0.0,
        ..paper()
    };
    let f = WindField::generate(&calm, 15.0, 3).unwrap();
    assert!(f.series.iter().flatten().all(|&w| w == 0.0));
    assert_eq!(f.at(123.0, 4.5), 0.0);
}

#[test]
fn lookup_interpolates_clamps_and_wraps() {
    let cfg = paper();
    let (m, dt) = grid(&cfg).unwrap();
    assert_eq!(m, 5000);
    assert!((dt - 0.1).abs() < 1e-15);
    let full = WindField::generate(&cfg, 600.0, 9).unwrap();
    assert!((full.period_s - 500.0).abs() < 1e-9);
    let s = &full.series;
    // Grid points.
    assert_eq!(full.at(120.0, 3.0), s[20][30]);
    // Bilinear midpoint of four samples.
    let mid = 0.25 * (s[20][30] + s[20][31] + s[21][30] + s[21][31]);
    assert!((full.at(123.0, 3.05) - mid).abs() < 1e-12);
    // Clamped in space.
    assert_eq!(full.at(-50.0, 3.0), s[0][30]);
    assert_eq!(full.at(1e4, 3.0), s[100][30]);
    // Periodic in time with period 1/Δf, including the wrap between the last and first sample.
    assert!((full.at(300.0, 3.04 + 500.0) - full.at(300.0, 3.04)).abs() < 1e-9);
    let wrap = 0.5 * (s[50][m - 1] + s[50][0]);
    assert!((full.at(300.0, 499.95) - wrap).abs() < 1e-9);
    assert!(full.at(f64::NAN, 1.0).is_nan());

    // A 15 s run stores ⌈15/0.1⌉ + 1 samples, equal to the full field's, and clamps after.
    let short = WindField::generate(&cfg, 15.0, 9).unwrap();
    assert!(!short.is_full_period());
    assert_eq!(short.series[0].len(), 151);
    assert_eq!(short.series[7][..], full.series[7][..151]);
    assert_eq!(short.at(42.0, 20.0), short.at(42.0, 15.0));

    // Disabled wind or no turbulence: calm.
    for c in [
        WindConfig::default(),
        WindConfig {
            turbulence: false,
            ..paper()
        },
    ] {
        let f = WindField::generate(&c, 15.0, 1).unwrap();
        assert_eq!(f.at(100.0, 2.0), 0.0);
    }
}

#[test]
fn bad_config_is_a_clear_error() {
    let e = WindField::generate(
        &WindConfig {
            frequency_step_hz: f64::NAN,
            ..paper()
        },
        15.0,
        1,
    )
    .unwrap_err();
    assert!(e.to_string().contains("wind.frequency_step_hz"), "{e}");
    let e = WindField::generate(
        &WindConfig {
            frequency_step_hz: 1e-9,
            ..paper()
        },
        15.0,
        1,
    )
    .unwrap_err();
    assert!(e.to_string().contains("samples per period"), "{e}");
    let e = WindField::generate(&paper(), -1.0, 1).unwrap_err();
    assert!(e.to_string().contains("duration_s"), "{e}");
}
