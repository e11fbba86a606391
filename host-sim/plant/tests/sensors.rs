//! Sensor noise (host-sim/plant/src/sensors.rs) and plant ≠ model (plant_error.rs).

use maglev_plant::Plant;
use maglev_plant::sensors::SensorNoise;
use maglev_scenario::{Scenario, SensorsConfig};
use maglev_shared::SensorSample;

fn cfg() -> SensorsConfig {
    SensorsConfig {
        gap_noise_m: 20e-6,
        current_noise_a: 0.1,
        accel_noise_mps2: 0.05,
        accel_bias_mps2: 0.03,
        accel_front_bias_mps2: -0.04,
    }
}

/// Mean and RMS deviation of the noise each channel got over `n` ticks.
fn stats(noise: &SensorNoise, n: u32) -> [(f64, f64); 4] {
    let mut sum = [0.0f64; 4];
    let mut sq = [0.0f64; 4];
    let mut cross = 0.0f64;
    for tick in 0..n {
        let mut s = SensorSample::zeroed(4);
        s.tick = tick;
        s.gap_m[..4].fill(0.02);
        s.current_a[..4].fill(25.0);
        noise.corrupt(&mut s);
        let d = [
            s.gap_m[1] as f64 - 0.02f32 as f64,
            s.current_a[3] as f64 - 25.0,
            s.accel_mps2 as f64,
            s.accel_front_mps2 as f64,
        ];
        for i in 0..4 {
            sum[i] += d[i];
            sq[i] += d[i] * d[i];
        }
        cross += (d[2] - 0.03) * (d[3] + 0.04);
    }
    let n = n as f64;
    // The two accelerometers' noise is independent (own streams): correlation ≈ 0 within a few
    // 1/√N.
    let corr = cross / n / (0.05 * 0.05);
    assert!(
        corr.abs() < 5.0 / n.sqrt(),
        "accelerometer noise correlation {corr}"
    );
    std::array::from_fn(|i| {
        let mean = sum[i] / n;
        (mean, (sq[i] / n - mean * mean).sqrt())
    })
}

#[test]
fn noise_has_the_configured_rms_and_bias() {
    let n = 40_000;
    let [gap, cur, acc, front] = stats(&SensorNoise::new(&cfg(), 7), n);
    // RMS of N draws is within a few 1/√(2N) ≈ 0.35 % of σ; f32 rounding of a 20 mm gap is
    // ~2 nm, small beside 20 µm.
    assert!((gap.1 - 20e-6).abs() < 0.03 * 20e-6, "gap rms {}", gap.1);
    assert!((cur.1 - 0.1).abs() < 0.03 * 0.1, "current rms {}", cur.1);
    assert!((acc.1 - 0.05).abs() < 0.03 * 0.05, "accel rms {}", acc.1);
    assert!(
        (front.1 - 0.05).abs() < 0.03 * 0.05,
        "front accel rms {}",
        front.1
    );
    assert!(
        (front.0 + 0.04).abs() < 5.0 * 0.05 / (n as f64).sqrt(),
        "front accel mean {}",
        front.0
    );
    assert!(
        gap.0.abs() < 5.0 * 20e-6 / (n as f64).sqrt(),
        "gap mean {}",
        gap.0
    );
    assert!(
        (acc.0 - 0.03).abs() < 5.0 * 0.05 / (n as f64).sqrt(),
        "accel mean {}",
        acc.0
    );
}

#[test]
fn noise_is_seeded_and_independent_between_ticks_and_seeds() {
    let a = SensorNoise::new(&cfg(), 1);
    let b = SensorNoise::new(&cfg(), 1);
    let c = SensorNoise::new(&cfg(), 2);
    let read = |n: &SensorNoise, tick| {
        let mut s = SensorSample::zeroed(4);
        s.tick = tick;
        n.corrupt(&mut s);
        s
    };
    assert_eq!(read(&a, 5), read(&b, 5));
    assert_ne!(read(&a, 5), read(&c, 5));
    assert_ne!(read(&a, 5).gap_m, read(&a, 6).gap_m);
    // The front accelerometer has its own stream: with it ideal (no bias; the noise RMS is
    // shared) every other channel reads bit for bit what it read before it existed, i.e. what
    // a key without the front channel gives.
    let mut no_front = cfg();
    no_front.accel_front_bias_mps2 = 0.0;
    let (x, y) = (read(&a, 9), read(&SensorNoise::new(&no_front, 1), 9));
    assert_eq!(
        (x.gap_m, x.current_a, x.accel_mps2),
        (y.gap_m, y.current_a, y.accel_mps2)
    );
    let bias = f64::from(x.accel_front_mps2) - f64::from(y.accel_front_mps2);
    assert!((bias + 0.04).abs() < 1e-7, "front bias {bias}");
    // ideal sensors leave the sample bit for bit
    let ideal = SensorNoise::new(&SensorsConfig::default(), 1);
    assert!(ideal.is_ideal());
    let mut untouched = SensorSample::zeroed(4);
    untouched.tick = 3;
    assert_eq!(read(&ideal, 3), untouched);
}

fn short(mut s: Scenario) -> Scenario {
    s.sim.duration_s = Some(0.02);
    s.guideway.spans = 2;
    s
}

#[test]
fn the_plant_reports_noisy_readings_but_keeps_its_truth() {
    let mut s = short(Scenario::default());
    s.sensors = cfg();
    let mut noisy = Plant::from_scenario(s.clone()).unwrap();
    let mut clean = Plant::from_scenario(short(Scenario::default()).clone()).unwrap();
    for _ in 0..5 {
        let (a, b) = (noisy.sense(), clean.sense());
        assert_ne!(a.gap_m, b.gap_m);
        assert_eq!(a.truth_disp_m, b.truth_disp_m);
        assert_eq!(a.truth_vel_mps, b.truth_vel_mps);
        let cmd = maglev_shared::CommandSample {
            voltage_v: [25.0; maglev_shared::sample::MAX_MAGNETS],
            ..maglev_shared::CommandSample::zeroed(4)
        };
        noisy.apply(&cmd);
        clean.apply(&cmd);
        noisy.advance().unwrap();
        clean.advance().unwrap();
    }
    // same commands, same physics: the recordings (truth) are identical
    assert_eq!(noisy.recording().columns(), clean.recording().columns());
}

#[test]
fn plant_error_moves_the_true_equilibrium_not_the_scenario() {
    let mut s = short(Scenario::default());
    s.plant_error.mass_scale = 1.2;
    s.plant_error.kappa_scale = 1.5;
    let p = Plant::from_scenario(s.clone()).unwrap();
    // the true magnets carry the true weight at h0: i = i0 √(m/κ) (Eq. 3)
    let i = p.sense().current_a[0] as f64;
    let expect = 25.0 * (1.2f64 / 1.5).sqrt();
    assert!(
        (i - expect).abs() < 1e-4 * expect,
        "i = {i}, expected {expect}"
    );
    // and start at rest
    assert!(
        p.state.car.ddu_mps2.abs() < 1e-9,
        "{}",
        p.state.car.ddu_mps2
    );
    let w = p.recording().weight_n;
    let w0 = Plant::from_scenario(short(Scenario::default()).clone())
        .unwrap()
        .recording()
        .weight_n;
    assert!((w / w0 - 1.2).abs() < 1e-12);
    // resistance: the equilibrium voltage is the true R0 γ0 h
    let mut s = short(Scenario::default());
    s.plant_error.resistance_scale = 0.8;
    let p = Plant::from_scenario(s.clone()).unwrap();
    let v0 = Plant::from_scenario(short(Scenario::default()).clone())
        .unwrap()
        .bias_voltages_v()[0];
    assert!((p.bias_voltages_v()[0] / v0 - 0.8).abs() < 1e-12);
}
