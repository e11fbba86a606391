//! The PID (Eq. 5 + V0, NOTES #7) against hand-computed discrete step responses.

use maglev_firmware::Controller;
use maglev_shared::SensorSample;
use maglev_shared::params::ControllerParams;
use maglev_shared::status::{command, sensor};

/// γ0 = 100 A/m, h = 0.25 m, so i = 25 A gives e = 0 and i = 24.5 A gives e = 2 A/m exactly.
fn params(kp: f32, ki: f32, kd: f32, tau: f32) -> ControllerParams {
    let mut p = maglev_scenario::controller_params(&maglev_scenario::ValidScenario::default());
    p.gamma0_apm = 100.0;
    p.nominal_gap_m = 0.25;
    p.bias_voltage_v = 25.0;
    p.kp = kp;
    p.ki = ki;
    p.kd = kd;
    p.derivative_filter_s = tau;
    p.period_s = 1.0e-3;
    p.lqr_k_pos_npm = 0.0;
    p.lqr_k_vel_nspm = 0.0;
    p
}

fn sample(tick: u32, current_a: f32) -> SensorSample {
    let mut s = SensorSample::zeroed(4);
    s.tick = tick;
    s.status = sensor::ACCEL_VALID;
    for k in 0..4 {
        s.gap_m[k] = 0.25;
        s.current_a[k] = current_a;
    }
    s
}

fn close(a: f32, b: f64, what: &str) {
    assert!(
        ((a as f64) - b).abs() < 1e-4 * b.abs().max(1.0),
        "{what}: got {a}, expected {b}"
    );
}

/// K_p = 1.5, K_i = 10, K_d = 0.25, τ = 4 ms, T = 1 ms: α = 0.8, β = 50 V·m/A.
/// e: 0 at tick 0, 2 A/m from tick 1 on. By hand, for n ≥ 1:
/// P = 3, I_n = 10·0.001·(2 + 0)/2 + 10·0.001·2·(n − 1) = 0.01 + 0.02 (n − 1),
/// D_n = 50·2·0.8^(n−1) = 100·0.8^(n−1); V_n = 25 + P + I_n + D_n:
/// V_1 = 128.01, V_2 = 108.03, V_3 = 92.05, V_4 = 79.27.
#[test]
fn filtered_pid_step_response_matches_hand_computation() {
    let mut c = Controller::new(params(1.5, 10.0, 0.25, 0.004));
    let v0 = c.step(&sample(0, 25.0));
    for k in 0..4 {
        close(v0.voltage_v[k], 25.0, "V_0 (feed-forward only)");
    }
    let hand = [128.01, 108.03, 92.05, 79.27];
    for (n, want) in hand.iter().enumerate() {
        let cmd = c.step(&sample(n as u32 + 1, 24.5));
        assert_eq!(cmd.status, command::ACTIVE);
        for k in 0..4 {
            close(cmd.voltage_v[k], *want, "V_n");
        }
    }
    for n in 5..200u32 {
        let cmd = c.step(&sample(n, 24.5));
        let want = 25.0 + 3.0 + 0.01 + 0.02 * (n as f64 - 1.0) + 100.0 * 0.8f64.powi(n as i32 - 1);
        close(cmd.voltage_v[0], want, "V_n formula");
    }
}

/// τ = 0: plain backward difference, D_1 = K_d·2/T = 0.04·2/0.001 = 80, D_n = 0 after.
/// V_1 = 25 + 3 + 0.01 + 80 = 108.01, V_2 = 25 + 3 + 0.03 = 28.03.
#[test]
fn unfiltered_derivative_is_the_backward_difference() {
    let mut c = Controller::new(params(1.5, 10.0, 0.04, 0.0));
    c.step(&sample(0, 25.0));
    close(c.step(&sample(1, 24.5)).voltage_v[2], 108.01, "V_1");
    close(c.step(&sample(2, 24.5)).voltage_v[2], 28.03, "V_2");
    close(c.step(&sample(3, 24.5)).voltage_v[2], 28.05, "V_3");
    // Error back to 0: derivative −80, integrator +0.01 (trapezoid half step).
    close(
        c.step(&sample(4, 25.0)).voltage_v[2],
        25.0 + 0.06 - 80.0,
        "V_4",
    );
}

/// Saturation: e = 100 A/m (i = 0) gives 25 + 150 > V_max = 100; the output is clamped,
/// VOLTAGE_LIMITED set, and conditional integration keeps I at 0, so when e returns to 0 the
/// output is V0 + the trapezoid's half step K_i T (0 + 100)/2 = 25.5 V at once (a wound-up
/// integrator would be 2 s · K_i · 100 = 2000 V and keep the output saturated).
#[test]
fn voltage_limit_and_anti_windup() {
    let mut p = params(1.5, 10.0, 0.0, 0.0);
    p.voltage_min_v = -100.0;
    p.voltage_max_v = 100.0;
    let mut c = Controller::new(p);
    c.step(&sample(0, 25.0));
    for n in 1..2000 {
        let cmd = c.step(&sample(n, 0.0));
        assert_eq!(cmd.voltage_v[1], 100.0);
        assert_eq!(cmd.status, command::ACTIVE | command::VOLTAGE_LIMITED);
    }
    let cmd = c.step(&sample(2000, 25.0));
    assert_eq!(cmd.status, command::ACTIVE);
    close(cmd.voltage_v[1], 25.5, "after saturation");
    // Lower limit: e = −100 A/m (i = 50 A): 25 − 150 < −100.
    for n in 2001..3000 {
        let cmd = c.step(&sample(n, 50.0));
        assert_eq!(cmd.voltage_v[3], -100.0);
        assert!(cmd.status & command::VOLTAGE_LIMITED != 0);
    }
    // I stayed at 0.5 during the negative saturation; the half step −0.5 brings it to 0.
    close(
        c.step(&sample(3000, 25.0)).voltage_v[3],
        25.0,
        "after negative saturation",
    );
    assert_eq!(c.diagnostics().voltage_limited, 1999 + 999);
}

/// The integrator alone (K_i = 10): a constant e = 2 ramps V by K_i T e = 0.02 V per tick.
#[test]
fn integrator_ramps_at_ki_e() {
    let mut c = Controller::new(params(0.0, 10.0, 0.0, 0.0));
    c.step(&sample(0, 24.5));
    // First sample: trapezoid seeded with e_{-1} = e_0, so I_0 = K_i T e = 0.02.
    let v1 = c.step(&sample(1, 24.5)).voltage_v[0];
    let v1000 = c.step(&sample(1000, 24.5));
    assert!(v1000.status & command::FAULT_TICK_JUMP != 0);
    let mut last = 0.0;
    for n in 1001..1100 {
        last = c.step(&sample(n, 24.5)).voltage_v[0];
    }
    close(v1, 25.04, "I_1");
    // 99 more law ticks after the jump (the jump tick itself holds).
    close(last, 25.04 + 0.02 * 99.0, "I after 99 ticks");
}
