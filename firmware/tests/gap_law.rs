//! The gap-holding law (`ControllerParams::gap_law`) on the heave-only test plant
//! (`common::Plant`: K exact coils on a rigid car): equilibrium holds, a steady lift leaves no
//! steady gap error, anti-windup keeps the integrators bounded while the amplifiers saturate,
//! and garbage samples give finite, limited outputs.
mod common;

use common::{Plant, run};
use maglev_firmware::Controller;
use maglev_scenario::{LawForm, ValidScenario};
use maglev_shared::status::{command, sensor};
use maglev_shared::{MAX_MAGNETS, SensorSample};

fn scenario() -> ValidScenario {
    common::gap_law_scenario()
}

#[test]
fn equilibrium_holds() {
    let s = scenario();
    let p = maglev_scenario::controller_params(&s);
    let v0 = p.bias_voltage_v;
    let plant = run(
        &s,
        2000,
        |_| 0.0,
        |n, _, c| {
            assert_eq!(c.status, command::ACTIVE, "tick {n}");
            // The force observer turns f32 rounding (|δ̂| ~ 1e-6 m/s²) into a chatter of a few
            // ulps of γ through the flux gain Γ0/τ_c: < 1e-3 V0, car still within 1e-6 m.
            for v in &c.voltage_v[..4] {
                assert!((v - v0).abs() < 2e-3 * v0, "tick {n}: {v} vs V0 {v0}");
            }
        },
    );
    assert!(plant.u.abs() < 1e-6, "drifted {}", plant.u);
}

#[test]
fn steady_lift_leaves_no_steady_gap_error() {
    // 5 % of the weight as a steady upward force from t = 0.1 s: the paper's law would drift
    // (NOTES #8); the gap law's integrator brings the gap back to h0.
    let s = scenario();
    let f0 = Plant::at_rest(&s).f0;
    let mut worst = 0.0f64;
    let plant = run(
        &s,
        20_000,
        |t| if t > 0.1 { 0.05 * f0 } else { 0.0 },
        |_, p, c| {
            worst = worst.max(p.u.abs());
            assert!(c.status & command::ANY_FAULT == 0);
        },
    );
    assert!(plant.u.abs() < 2e-5, "steady gap error {} m", plant.u);
    assert!(worst < 0.5 * plant.h0, "transient {worst} m");
}

#[test]
fn paper_law_drifts_under_the_same_lift() {
    // The contrast that motivates the law (NOTES #8): Eq. 5 holds the force, not the gap.
    let mut s = scenario().into_inner();
    s.controller.law = LawForm::Paper;
    let f0 = Plant::at_rest(&s).f0;
    let plant = run(
        &s,
        5_000,
        |t| if t > 0.1 { 0.02 * f0 } else { 0.0 },
        |_, _, _| {},
    );
    assert!(plant.u > 1e-3, "paper law drift {}", plant.u);
}

#[test]
fn anti_windup_bounds_the_integrators_while_saturated() {
    // Gaps stuck at 3 h0 (a sensor reading the car far too high) with the current rising: the
    // law wants full negative voltage; the voltages sit at the limit and the integrators stop.
    let s = scenario();
    let p = maglev_scenario::controller_params(&s);
    let mut c = Controller::new(p);
    let mut sample = SensorSample::zeroed(4);
    sample.status = sensor::ACCEL_VALID;
    let mut last_int = 0.0f32;
    let mut saturated = 0;
    for n in 0..3000u32 {
        sample.tick = n;
        for k in 0..4 {
            sample.gap_m[k] = 3.0 * p.nominal_gap_m;
            sample.current_a[k] = 60.0;
        }
        let out = c.step(&sample);
        if out.status & command::VOLTAGE_LIMITED != 0 {
            saturated += 1;
            let i = c.gap_law().modes()[0].integral;
            assert!(
                i.abs() <= last_int.abs() + 1e-9 || n < 2,
                "tick {n}: {i} after {last_int}"
            );
        }
        last_int = c.gap_law().modes()[0].integral;
        for v in &out.voltage_v[..4] {
            assert!(*v >= p.voltage_min_v && *v <= p.voltage_max_v);
        }
    }
    assert!(saturated > 2500, "saturated {saturated} of 3000 ticks");
}

#[test]
fn garbage_samples_give_finite_limited_outputs() {
    let s = scenario();
    let p = maglev_scenario::controller_params(&s);
    let mut c = Controller::new(p);
    // xorshift: reproducible garbage, including NaN/inf bit patterns.
    let mut x = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    for n in 0..20_000u32 {
        let mut smp = SensorSample::zeroed(4);
        smp.tick = n;
        smp.status = next() as u32 & (sensor::ACCEL_VALID | sensor::TRUTH_VALID);
        for k in 0..MAX_MAGNETS {
            // Half plausible values near equilibrium, half raw bit patterns.
            let r = next();
            smp.gap_m[k] = if r & 1 == 0 {
                p.nominal_gap_m * (0.5 + (r >> 40) as f32 / (1u64 << 24) as f32)
            } else {
                f32::from_bits((r >> 8) as u32)
            };
            let r = next();
            smp.current_a[k] = if r & 1 == 0 {
                50.0 * ((r >> 40) as f32 / (1u64 << 24) as f32)
            } else {
                f32::from_bits((r >> 8) as u32)
            };
        }
        smp.accel_mps2 = f32::from_bits(next() as u32);
        let out = c.step(&smp);
        for v in &out.voltage_v[..4] {
            assert!(
                v.is_finite() && *v >= p.voltage_min_v && *v <= p.voltage_max_v,
                "tick {n}: {v}"
            );
        }
        assert!(out.lqr_force_n.is_finite());
    }
    for m in c.gap_law().modes() {
        assert!(m.integral.is_finite() && m.prev_command.is_finite());
    }
}

/// Run the gap law against the test plant whose true mass is `mass_scale` × M0 and whose κ0 is
/// `kappa_scale` × the controller's, from equilibrium of the *design* values (so the error is a
/// step at t = 0, as `plant_error.*` gives the full plant). Returns the extreme and final
/// displacements [m], the force observer's estimate and whether the safety logic tripped.
fn plant_error_run(
    s: &ValidScenario,
    mass_scale: f64,
    kappa_scale: f64,
    ticks: u32,
) -> (f64, f64, f32, bool) {
    let mut plant = Plant::at_rest(s);
    plant.m0 *= mass_scale;
    plant.f0 *= mass_scale;
    plant.kappa0 *= kappa_scale;
    let mut ctl = Controller::new(maglev_scenario::controller_params(s));
    let (mut worst, mut trip) = (0.0f64, false);
    for n in 0..ticks {
        let cmd = ctl.step(&plant.sense(n));
        trip |= cmd.status & command::TRIP != 0;
        plant.apply(&cmd);
        plant.advance();
        if plant.u.abs() > worst.abs() {
            worst = plant.u;
        }
    }
    (worst, plant.u, ctl.gap_law().force_deficit_mps2(), trip)
}

#[test]
fn weight_and_kappa_errors_are_learnt_by_the_force_observer() {
    // ±20 % on the mass or on κ0 is a ±0.2 g force step at t = 0. With the force observer the
    // car loses less than a third of the gap  and returns to h0; the observer has learnt the
    // deficit: in steady state the measured forces are (M/M0)(κ̂/κ) f0 and the car does not
    // accelerate, so δ = (1 − (M/M0)(κ̂/κ)) g (`host-sim levitation` runs the full plant).
    let s = scenario();
    let h0 = Plant::at_rest(&s).h0;
    let g = maglev_shared::GRAVITY_MPS2;
    for (m, k) in [(1.2, 1.0), (0.8, 1.0), (1.0, 0.8), (1.0, 1.2)] {
        let (worst, last, deficit, trip) = plant_error_run(&s, m, k, 8000);
        assert!(!trip, "mass ×{m} κ ×{k}: safety trip");
        assert!(worst.abs() < h0 / 3.0, "mass ×{m} κ ×{k}: worst {worst} m");
        assert!(last.abs() < 2e-4, "mass ×{m} κ ×{k}: after 8 s {last} m");
        let expect = (1.0 - m / k) * g;
        assert!(
            (f64::from(deficit) - expect).abs() < 0.02 * g,
            "mass ×{m} κ ×{k}: δ̂ {deficit} vs {expect}"
        );
    }
}

#[test]
fn without_the_force_observer_a_heavy_car_sinks_far() {
    // The contrast: the same 20 % overweight with the observer off loses far more gap.
    let mut s = scenario().into_inner();
    s.controller.gap.force_observer_hz = 0.0;
    let s = s.validate().expect("valid scenario");
    let h0 = Plant::at_rest(&s).h0;
    let (worst, _, deficit, trip) = plant_error_run(&s, 1.2, 1.0, 2000);
    assert_eq!(deficit, 0.0);
    assert!(trip || worst < -0.5 * h0, "worst {worst} m");
}

/// The pitch force observer (`gap_law` module docs, item 5b): a step Δ in the measured pitch
/// acceleration a_p,m = (a_front − a_mid)/d_1 while the measured forces stay the same is learnt
/// as δ̂_p with the first-order response Δ (1 − (1 − α)ⁿ), α = 1 − e^{−2π f T} at
/// `gap_force_observer_hz` (closed form, computed here in f64); without a front reading δ̂_p
/// holds bit for bit, and the pitch estimator's bias (at 0.2 Hz, far slower) takes < 1 % of Δ
/// over the three time constants checked.
#[test]
fn pitch_observer_learns_a_step_in_the_measured_pitch_acceleration_at_its_time_constant() {
    use maglev_firmware::gap_law::GapLaw;
    let s = scenario();
    let p = maglev_scenario::controller_params(&s);
    let t = p.period_s;
    let mut law = GapLaw::new(&p, t, 4);
    let h0 = p.nominal_gap_m;
    let mut gap = [0.0f32; MAX_MAGNETS];
    let mut cur = [0.0f32; MAX_MAGNETS];
    // Unequal currents: a moment from the measured forces, which the observer must not learn.
    for k in 0..4 {
        gap[k] = h0;
        cur[k] = p.gamma0_apm * h0 * (1.0 + 0.01 * k as f32);
    }
    let moment: f64 = (0..4)
        .map(|k| {
            let g = f64::from(cur[k]) / f64::from(gap[k]);
            f64::from(p.magnet_positions_m[k]) * f64::from(p.kappa0) * g * g
        })
        .sum();
    let a_forces = moment / f64::from(p.pitch_inertia_kgm2);
    let mut v = [0.0f32; MAX_MAGNETS];
    // Settle with the measured pitch acceleration equal to the forces' (nothing to learn).
    for _ in 0..200 {
        law.step(
            0,
            &gap,
            &cur,
            [0.0, 0.0],
            Some(0.0),
            Some(a_forces as f32),
            &mut v,
        );
    }
    let d0 = f64::from(law.pitch_deficit_radps2());
    assert!(d0.abs() < 1e-4, "learnt {d0} rad/s² with nothing to learn");
    let step = 0.05f64;
    let alpha = 1.0
        - (-2.0 * std::f64::consts::PI * f64::from(p.gap_force_observer_hz) * f64::from(t)).exp();
    let tau_ticks = (1.0 / alpha).round() as u32;
    assert!(
        tau_ticks >= 4,
        "the observer is too fast for the check: {tau_ticks} ticks"
    );
    for n in 1..=3 * tau_ticks {
        let meas = (a_forces + step) as f32;
        law.step(0, &gap, &cur, [0.0, 0.0], Some(0.0), Some(meas), &mut v);
        let want = d0 + step * (1.0 - (1.0 - alpha).powi(n as i32));
        let got = f64::from(law.pitch_deficit_radps2());
        assert!(
            (got - want).abs() < 0.01 * step,
            "tick {n}: δ̂_p = {got}, first order {want}"
        );
    }
    let after = law.pitch_deficit_radps2();
    assert!(f64::from(after) > 0.9 * step, "{after}");
    // No front reading: the force model, δ̂_p held.
    for _ in 0..50 {
        law.step(0, &gap, &cur, [0.0, 0.0], Some(0.0), None, &mut v);
        assert_eq!(law.pitch_deficit_radps2().to_bits(), after.to_bits());
    }
}

/// Without a front accelerometer reading (flag clear, or flagged valid but NaN) the gap law says
/// so on every command (`PITCH_FORCE_MODEL`, not a fault); with it the bit is clear; the paper
/// law never sets it.
#[test]
fn a_missing_front_accelerometer_is_reported_not_a_fault() {
    let s = scenario();
    let p = maglev_scenario::controller_params(&s);
    let mut plant = Plant::at_rest(&s);
    let mut c = Controller::new(p);
    let mut paper_p = p;
    paper_p.gap_law = false;
    let mut paper = Controller::new(paper_p);
    for n in 0..400u32 {
        let mut smp = plant.sense(n);
        let front = !(100..300).contains(&n);
        if (100..200).contains(&n) {
            smp.status &= !sensor::ACCEL_FRONT_VALID;
        } else if !front {
            // Flagged valid but not a number: missing too, not a fault of the tick.
            smp.accel_front_mps2 = f32::NAN;
        }
        let out = c.step(&smp);
        assert_eq!(
            out.status & command::PITCH_FORCE_MODEL != 0,
            !front,
            "tick {n}: {:#x}",
            out.status
        );
        assert_eq!(out.status & command::TRIP, 0, "tick {n}");
        assert_eq!(paper.step(&smp).status & command::PITCH_FORCE_MODEL, 0);
        plant.apply(&out);
        plant.advance();
    }
    assert_eq!(c.diagnostics().accel_front_missing, 200);
}
