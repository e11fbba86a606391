//! The controller closed around ideal coils (Eq. 4) and a rigid car (Eq. 1, vertical only) of the
//! default EMS-MG scenario, integrated finely (RK4, 10 sub-steps per 1 ms tick).

mod common;

use common::{run, scenario};
use maglev_scenario::VehicleDerived;
use maglev_shared::status::command;

const TEN_S: u32 = 10_000;

fn hold_equilibrium(chi: f64, ideal: bool) {
    let s = scenario(chi, ideal);
    let mut worst = 0.0f64;
    let mut all_active = true;
    let p = run(
        &s,
        TEN_S,
        |_| 0.0,
        |_, p, c| {
            worst = worst.max((p.gap(p.u) - p.h0).abs());
            all_active &= c.status == command::ACTIVE;
        },
    );
    worst = worst.max((p.gap(p.u) - p.h0).abs());
    eprintln!("equilibrium chi {chi} ideal {ideal}: worst |h - h0| = {worst:e} m");
    assert!(all_active, "every tick must be a plain ACTIVE tick");
    assert!(
        worst < 1.0e-6,
        "gap left h0 by {worst:e} m (chi {chi}, ideal {ideal})"
    );
}

#[test]
fn holds_h0_within_1um_for_10s() {
    hold_equilibrium(0.0, true);
}

#[test]
fn holds_h0_within_1um_for_10s_with_lqr_and_measured_state() {
    hold_equilibrium(100.0, false);
    hold_equilibrium(100.0, true);
}

/// NOTES #8: the law holds the force, not the gap. A steady force F makes the car drift at
/// du/dt = K_i F / (2 f0 R0) (from Eq. 6 with γ held at γ0 √(1 − F/f0) and Eq. 16).
#[test]
fn step_force_without_lqr_drifts_at_the_closed_form_velocity() {
    let s = scenario(0.0, true);
    let d = VehicleDerived::from_scenario(&s);
    let f = 50.0;
    let mut u6 = 0.0;
    let p = run(
        &s,
        TEN_S,
        |t| if t >= 1.0 { f } else { 0.0 },
        |n, p, _| {
            if n == 6000 {
                u6 = p.u;
            }
        },
    );
    let slope = (p.u - u6) / (p.dt * 4000.0);
    eprintln!("drift: u(10 s) = {:e} m, slope {slope:e} m/s", p.u);
    let e_ss = d.gamma0_apm * (1.0 - (1.0 - f / d.weight_n).sqrt());
    let expect = s.controller.ki * e_ss / (s.magnets.resistance_ohm * d.gamma0_apm);
    assert!(
        (slope - expect).abs() < 0.02 * expect,
        "drift {slope:e} m/s, closed form {expect:e} m/s"
    );
    assert!((expect - s.controller.ki * f / (2.0 * d.weight_n)).abs() < 1e-3 * expect);
}

/// A force pulse (impulse J) without LQR: the car moves and comes to rest at the offset
/// J K_i / (2 f0 R0) (final-value theorem on the linearised loop, NOTES #19).
#[test]
fn force_pulse_settles_at_the_closed_form_offset() {
    let s = scenario(0.0, true);
    let d = VehicleDerived::from_scenario(&s);
    let (f, dur) = (1000.0, 0.1);
    let mut peak = 0.0f64;
    let p = run(
        &s,
        15_000,
        |t| {
            if (1.0..1.0 + dur).contains(&t) {
                f
            } else {
                0.0
            }
        },
        |_, p, _| {
            peak = peak.max(p.u.abs());
        },
    );
    let expect = f * dur * s.controller.ki / (2.0 * d.weight_n * s.magnets.resistance_ohm);
    eprintln!(
        "pulse: final u {:e} m, v {:e} m/s, closed form {expect:e} m",
        p.u, p.v
    );
    assert!(p.v.abs() < 1e-6, "still moving at {} m/s", p.v);
    assert!(
        (p.u - expect).abs() < 0.03 * expect,
        "offset {} m, closed form {expect} m",
        p.u
    );
    assert!(peak < 1.5 * expect, "overshoot to {peak} m");
}

/// With the LQR (χ = 1e6 N/m, measured state) a step force is bounded and the car settles at
/// u = F/χ (static balance: the integrator drives e → 0, so Σ G = f0 and g = −F).
#[test]
fn step_force_with_lqr_is_bounded_and_settles_at_f_over_chi() {
    for ideal in [true, false] {
        let chi = 1.0e6;
        let s = scenario(chi, ideal);
        let f = 500.0;
        let mut peak = 0.0f64;
        let p = run(
            &s,
            20_000,
            |t| if t >= 1.0 { f } else { 0.0 },
            |_, p, c| {
                peak = peak.max(p.u.abs());
                assert!(c.status & command::ANY_FAULT == 0);
            },
        );
        let expect = f / chi;
        eprintln!(
            "lqr step (ideal {ideal}): final u {:e} m, peak {peak:e} m, F/chi {expect:e}",
            p.u
        );
        assert!(peak < 2.0 * expect, "peak {peak} m (ideal {ideal})");
        assert!(
            (p.u - expect).abs() < 0.05 * expect,
            "final {} m, F/chi {expect} m (ideal {ideal})",
            p.u
        );
    }
}
