//! The vertical estimator (3rd-order complementary filter on accelerometer + gaps, see
//! `maglev_firmware::estimator`) and the `ideal_state` option.

use maglev_firmware::Controller;
use maglev_firmware::estimator::VerticalEstimator;
use maglev_scenario::{EstimatorForm, Scenario};
use maglev_shared::params::ControllerParams;
use maglev_shared::status::{command, sensor};
use maglev_shared::{MAX_MAGNETS, SensorSample};
use nalgebra::Matrix3;
use std::f64::consts::PI;

const T: f64 = 1.0e-3;

fn params(bandwidth_hz: f64) -> ControllerParams {
    let mut s = Scenario::default();
    s.controller.estimator = EstimatorForm::Measured;
    s.controller.estimator_bandwidth_hz = bandwidth_hz;
    s.controller.lqr.chi = 100.0;
    maglev_scenario::controller_params(&s.clone().validate().expect("valid"))
}

/// A sample at tick n: all four gaps h0 + y (no pitch), i = γ0 h so e = 0, accelerometer `a`.
fn sample(n: u32, y_m: f64, a_mps2: f64) -> SensorSample {
    let mut s = SensorSample::zeroed(4);
    s.tick = n;
    s.status = sensor::ACCEL_VALID;
    for k in 0..4 {
        let h = 0.02 + y_m;
        s.gap_m[k] = h as f32;
        s.current_a[k] = (1250.0 * h) as f32;
    }
    s.accel_mps2 = a_mps2 as f32;
    s
}

/// The error dynamics F(I − L C) have the designed triple pole p = exp(−2π f_e T): the
/// characteristic polynomial of N = F(I − LC) − I is (w + q)³, q = 1 − p.
#[test]
fn observer_has_a_triple_pole_at_the_bandwidth() {
    for f_e in [0.05, 0.2, 1.0, 5.0] {
        let mut pos = [0.0f32; MAX_MAGNETS];
        pos[..4].copy_from_slice(&[9.375, 3.125, -3.125, -9.375]);
        let est = VerticalEstimator::new(T as f32, f_e as f32, &pos, 4, 0.02);
        let [l1, l2, l3] = est.gains().map(|x| x as f64);
        let f = Matrix3::new(1.0, T, -T * T / 2.0, 0.0, 1.0, -T, 0.0, 0.0, 1.0);
        let i_lc = Matrix3::new(1.0 - l1, 0.0, 0.0, -l2, 1.0, 0.0, -l3, 0.0, 1.0);
        let n = f * i_lc - Matrix3::identity();
        let minors = n[(0, 0)] * n[(1, 1)] - n[(0, 1)] * n[(1, 0)] + n[(0, 0)] * n[(2, 2)]
            - n[(0, 2)] * n[(2, 0)]
            + n[(1, 1)] * n[(2, 2)]
            - n[(1, 2)] * n[(2, 1)];
        let (a2, a1, a0) = (-n.trace(), minors, -n.determinant());
        let q = 1.0 - (-2.0 * PI * f_e * T).exp();
        for (got, want, name) in [
            (a2, 3.0 * q, "a2"),
            (a1, 3.0 * q * q, "a1"),
            (a0, q * q * q, "a0"),
        ] {
            assert!(
                (got - want).abs() < 1e-4 * want,
                "f_e {f_e}: {name} {got:e} vs {want:e}"
            );
        }
        // The weights of a symmetric layout are 1/K.
        assert!(
            est.gap_weights()[..4]
                .iter()
                .all(|w| (*w - 0.25).abs() < 1e-7)
        );
    }
}

/// A constant accelerometer bias (car at rest) is estimated and rejected: b̂ → b, û → 0, v̂ → 0.
#[test]
fn accelerometer_bias_is_rejected() {
    let mut c = Controller::new(params(0.2));
    let bias = 0.05;
    for n in 0..60_000 {
        let cmd = c.step(&sample(n, 0.0, bias));
        assert_eq!(cmd.status & command::ANY_FAULT, 0);
    }
    let e = c.estimate();
    eprintln!("bias test: {e:?}");
    assert!(
        (e.accel_bias_mps2 as f64 - bias).abs() < 1e-3 * bias,
        "{e:?}"
    );
    assert!(e.disp_m.abs() < 1e-6 && e.vel_mps.abs() < 1e-5, "{e:?}");
}

/// Guideway deflection under the car (a gap term the accelerometer does not see), 1 mm at the
/// span-passing frequency 3.33 Hz, car at rest: the estimate follows it only by the filter's
/// gains (continuous equivalent of the triple pole at ω_e, derived from û' = v̂ + l1 r,
/// v̂' = −b̂ + l2 r, b̂' = −l3 r, r = y − û):
/// H_u(s) = (3ω_e s² + 3ω_e² s + ω_e³)/(s + ω_e)³ and H_v(s) = s (3ω_e² s + ω_e³)/(s + ω_e)³.
#[test]
fn guideway_deflection_is_attenuated_by_the_designed_gain() {
    let f_e = 0.2;
    let (we, w) = (2.0 * PI * f_e, 2.0 * PI * 3.33);
    let mut c = Controller::new(params(f_e));
    let amp = 1.0e-3;
    let (mut max_u, mut max_v) = (0.0f64, 0.0f64);
    for n in 0..40_000u32 {
        let t = n as f64 * T;
        c.step(&sample(n, -amp * (w * t).sin(), 0.0));
        if n > 30_000 {
            let e = c.estimate();
            max_u = max_u.max((e.disp_m as f64).abs());
            max_v = max_v.max((e.vel_mps as f64).abs());
        }
    }
    let den = (we * we + w * w).powf(1.5);
    let (nr, ni) = (we * we * we - 3.0 * we * w * w, 3.0 * we * we * w);
    let hu = (nr * nr + ni * ni).sqrt() / den;
    let hv = w * ((3.0 * we * we * w).powi(2) + we.powi(6)).sqrt() / den;
    eprintln!(
        "deflection: |u| {max_u:e} (A H_u {:e}), |v| {max_v:e} (A H_v {:e})",
        amp * hu,
        amp * hv
    );
    assert!(
        (max_u - amp * hu).abs() < 0.05 * amp * hu,
        "position {max_u:e} vs {:e}",
        amp * hu
    );
    assert!(
        (max_v - amp * hv).abs() < 0.05 * amp * hv,
        "velocity {max_v:e} vs {:e}",
        amp * hv
    );
    assert!(
        hu < 0.2,
        "f_e = 0.2 Hz must attenuate 3.33 Hz by at least 5x"
    );
}

/// A synthetic car trajectory (2 mm at 1.1 Hz + 1 mm at 0.3 Hz): with exact measurements it is
/// tracked to well below a micrometre (the trapezoidal accelerometer integration is exact for
/// piecewise-linear acceleration). With accelerometer white noise σ_a = 0.05 m/s² at 1 kHz
/// (two-sided PSD S = σ_a² T), bias 0.03 m/s² and gap noise 20 µm, the RMS error stays within
/// 1.5× the filter's theoretical noise response: the accelerometer-to-estimate transfer
/// functions are s/(s+ω_e)³ (position) and s(s+3ω_e)/(s+ω_e)³ (velocity), so
/// σ_u² = S/(16 ω_e³) and σ_v² = 3S/(4 ω_e) — far below differencing the gaps (σ_y √2/T ≈ 28 mm/s).
#[test]
fn tracks_a_trajectory_with_bounded_error() {
    let traj = |t: f64| {
        let (w1, w2) = (2.0 * PI * 1.1, 2.0 * PI * 0.3);
        let u = 2e-3 * (w1 * t).sin() + 1e-3 * (w2 * t + 1.0).sin();
        let v = 2e-3 * w1 * (w1 * t).cos() + 1e-3 * w2 * (w2 * t + 1.0).cos();
        let a = -2e-3 * w1 * w1 * (w1 * t).sin() - 1e-3 * w2 * w2 * (w2 * t + 1.0).sin();
        (u, v, a)
    };
    let mut x: u64 = 12345;
    let mut gauss = || {
        // Sum of 12 uniforms − 6: unit variance, deterministic.
        let mut s = 0.0;
        for _ in 0..12 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            s += (x >> 11) as f64 / (1u64 << 53) as f64;
        }
        s - 6.0
    };
    let f_e = 0.2;
    let we = 2.0 * PI * f_e;
    let sigma_a = 0.05;
    let psd = sigma_a * sigma_a * T;
    let (su_th, sv_th) = (
        (psd / (16.0 * we.powi(3))).sqrt(),
        (3.0 * psd / (4.0 * we)).sqrt(),
    );
    for noisy in [false, true] {
        let mut c = Controller::new(params(f_e));
        let (mut su, mut sv, mut cnt) = (0.0, 0.0, 0.0);
        for n in 0..80_000u32 {
            let t = n as f64 * T;
            let (u, v, a) = traj(t);
            let (ny, na, b) = if noisy {
                (20e-6 * gauss(), sigma_a * gauss(), 0.03)
            } else {
                (0.0, 0.0, 0.0)
            };
            c.step(&sample(n, u + ny, a + na + b));
            if n >= 20_000 {
                let e = c.estimate();
                su += (e.disp_m as f64 - u).powi(2);
                sv += (e.vel_mps as f64 - v).powi(2);
                cnt += 1.0;
            }
        }
        let (ru, rv) = ((su / cnt).sqrt(), (sv / cnt).sqrt());
        eprintln!(
            "trajectory (noisy {noisy}): rms error u {ru:e} m, v {rv:e} m/s (theory {su_th:e}, {sv_th:e})"
        );
        if noisy {
            assert!(ru < 1.5 * su_th && rv < 1.5 * sv_th, "u {ru:e} v {rv:e}");
        } else {
            assert!(ru < 1e-7 && rv < 5e-7, "u {ru:e} v {rv:e}");
        }
    }
}

/// `ideal_state`: the LQR uses the sample's truth fields (g = −(√(2 M0 χ) u̇ + χ u), Eq. 14);
/// without TRUTH_VALID it falls back to the estimate.
#[test]
fn ideal_state_uses_the_truth_fields() {
    let mut p = params(0.2);
    p.ideal_state = true;
    let mut c = Controller::new(p);
    let mut s = sample(0, 0.0, 0.0);
    s.status |= sensor::TRUTH_VALID;
    s.truth_disp_m = 2.0e-3;
    s.truth_vel_mps = -0.01;
    let cmd = c.step(&s);
    let want = -(p.lqr_k_vel_nspm * -0.01 + p.lqr_k_pos_npm * 2.0e-3);
    assert!(
        (cmd.lqr_force_n - want).abs() < 1e-3,
        "{} vs {want}",
        cmd.lqr_force_n
    );
    assert!(want.abs() > 10.0);
    s.tick = 1;
    s.status &= !sensor::TRUTH_VALID;
    let cmd = c.step(&s);
    assert_eq!(cmd.lqr_force_n, 0.0); // estimate: at rest
    assert_eq!(c.diagnostics().truth_missing, 1);
}

/// The LQR force is clamped to ±`lqr_force_limit_n` and FORCE_LIMITED is raised.
#[test]
fn lqr_force_is_clamped_and_flagged() {
    let mut p = params(0.2);
    p.ideal_state = true;
    p.lqr_force_limit_n = 5.0;
    let mut c = Controller::new(p);
    let mut s = sample(0, 0.0, 0.0);
    s.status |= sensor::TRUTH_VALID;
    for (n, (u, want)) in [(0.1f32, -5.0f32), (-0.1, 5.0), (0.01, -1.0)]
        .into_iter()
        .enumerate()
    {
        s.tick = n as u32;
        s.truth_disp_m = u;
        let cmd = c.step(&s);
        assert_eq!(cmd.lqr_force_n, want);
        let limited = cmd.status & command::FORCE_LIMITED != 0;
        assert_eq!(limited, want.abs() == 5.0, "u {u}");
    }
    assert_eq!(c.diagnostics().force_limited, 2);
}
