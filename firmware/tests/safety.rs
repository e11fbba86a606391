//! Every safety reaction of the controller (see `maglev_firmware::controller` docs): the fault
//! bit, hold, ramp to the safe voltage, recovery — and never a panic or a NaN.

use maglev_firmware::{Controller, Mode};
use maglev_scenario::Scenario;
use maglev_shared::params::ControllerParams;
use maglev_shared::status::{command, sensor};
use maglev_shared::{CommandSample, SAMPLE_VERSION, SensorSample};

const K: usize = 4;
const V0: f32 = 25.0;

fn params() -> ControllerParams {
    let mut s = Scenario::default();
    s.controller.lqr.chi = 1.0e4;
    s.controller.safety.hold_ticks = 5;
    s.controller.safety.ramp_s = 0.1; // 100 ticks
    s.controller.safety.safe_voltage_v = -20.0;
    s.controller.safety.recover_ticks = 10;
    maglev_scenario::controller_params(&s.clone().validate().expect("valid"))
}

/// Equilibrium sample (h0 = 0.02 m, i0 = 25 A) with a small truth displacement so the LQR
/// force is non-zero.
fn good(tick: u32) -> SensorSample {
    let mut s = SensorSample::zeroed(K as u32);
    s.tick = tick;
    s.status = sensor::ACCEL_VALID | sensor::TRUTH_VALID;
    for k in 0..K {
        s.gap_m[k] = 0.02;
        s.current_a[k] = 25.0;
    }
    s.truth_disp_m = 1.0e-3;
    s
}

/// A controller that has run `n` good ticks (0..n), with a slightly perturbed current so that
/// the held output is not just V0.
fn warmed(n: u32) -> (Controller, CommandSample) {
    let mut c = Controller::new(params());
    let mut last = CommandSample::zeroed(K as u32);
    for t in 0..n {
        let mut s = good(t);
        s.current_a[1] = 24.9;
        last = c.step(&s);
        assert_eq!(last.status, command::ACTIVE);
    }
    (c, last)
}

fn assert_holds(cmd: &CommandSample, last: &CommandSample, fault: u32) {
    assert_eq!(
        cmd.status,
        fault | command::HOLDING,
        "status {:#x}",
        cmd.status
    );
    assert_eq!(cmd.voltage_v, last.voltage_v);
    assert_eq!(cmd.lqr_force_n, last.lqr_force_n);
}

fn assert_sane(cmd: &CommandSample) {
    for v in cmd.voltage_v {
        assert!(
            v.is_finite() && (-500.0..=500.0).contains(&v),
            "voltage {v}"
        );
    }
    assert!(cmd.lqr_force_n.is_finite() && cmd.lqr_force_n.abs() <= 1.0e5);
}

/// One bad sample at tick 20 → the given fault bits, hold; the good sample at 21 → ACTIVE.
fn single_fault(bad: SensorSample, fault: u32) {
    single_fault_then(bad, fault, 21);
}

/// As `single_fault`, the next good sample at `next`.
fn single_fault_then(bad: SensorSample, fault: u32, next: u32) {
    let (mut c, last) = warmed(20);
    assert!(
        last.voltage_v[1] > V0,
        "warm-up must move the output off V0"
    );
    assert!(last.lqr_force_n < 0.0);
    let cmd = c.step(&bad);
    assert_holds(&cmd, &last, fault);
    assert_eq!(c.mode(), Mode::Hold);
    let cmd = c.step(&good(next));
    assert_eq!(cmd.status, command::ACTIVE);
    assert_eq!(c.mode(), Mode::Normal);
    assert_eq!(c.diagnostics().faulty_ticks, 1);
}

#[test]
fn implausible_gap_holds() {
    for gap in [0.6f32, -0.001, 0.0, 1.0e-7] {
        let mut s = good(20);
        s.gap_m[2] = gap;
        single_fault(s, command::FAULT_GAP_IMPLAUSIBLE);
    }
}

#[test]
fn implausible_current_holds() {
    for i in [500.5f32, -600.0] {
        let mut s = good(20);
        s.current_a[3] = i;
        single_fault(s, command::FAULT_CURRENT_IMPLAUSIBLE);
    }
}

#[test]
fn non_finite_values_hold() {
    let mut s = good(20);
    s.gap_m[0] = f32::NAN;
    single_fault(
        s,
        command::FAULT_NON_FINITE | command::FAULT_GAP_IMPLAUSIBLE,
    );
    let mut s = good(20);
    s.current_a[1] = f32::INFINITY;
    single_fault(
        s,
        command::FAULT_NON_FINITE | command::FAULT_CURRENT_IMPLAUSIBLE,
    );
    let mut s = good(20);
    s.accel_mps2 = f32::NAN;
    single_fault(s, command::FAULT_NON_FINITE);
    let mut s = good(20);
    s.truth_vel_mps = f32::NEG_INFINITY;
    single_fault(s, command::FAULT_NON_FINITE);
}

#[test]
fn unused_fields_do_not_fault() {
    // NaN accelerometer without ACCEL_VALID, NaN beyond K, NaN truth without TRUTH_VALID.
    let (mut c, _) = warmed(20);
    let mut s = good(20);
    s.status = 0;
    s.accel_mps2 = f32::NAN;
    s.truth_disp_m = f32::NAN;
    s.gap_m[6] = f32::NAN;
    let cmd = c.step(&s);
    assert_eq!(cmd.status, command::ACTIVE);
    assert_eq!(c.diagnostics().truth_missing, 1);
    assert_eq!(c.diagnostics().accel_missing, 1);
}

#[test]
fn tick_jump_holds_and_counts_missed_samples() {
    let (mut c, last) = warmed(20);
    let cmd = c.step(&good(23));
    assert_holds(&cmd, &last, command::FAULT_TICK_JUMP);
    assert_eq!(cmd.tick, 23);
    assert_eq!(c.diagnostics().missed_samples, 3);
    assert_eq!(c.step(&good(24)).status, command::ACTIVE);
}

#[test]
fn repeated_and_older_samples_hold_and_are_not_used() {
    let (mut c, last) = warmed(20);
    let mut s = good(19);
    s.gap_m[0] = 0.03; // would change the output if used
    let cmd = c.step(&s);
    assert_holds(&cmd, &last, command::FAULT_REPEATED);
    assert_eq!(cmd.tick, 19);
    let cmd = c.step(&good(5));
    assert_holds(&cmd, &last, command::FAULT_REPEATED);
    // The tick after the last accepted one (20) is good: the repeats did not move `last tick`.
    assert_eq!(c.step(&good(20)).status, command::ACTIVE);
    assert_eq!(c.diagnostics().repeated, 2);
}

/// A sample of another layout is not understood at all, so its tick is not taken as seen: a
/// good sample may reuse tick 20, and tick 21 after it is a jump.
#[test]
fn wrong_version_or_magnet_count_holds() {
    let mut s = good(20);
    s.version = SAMPLE_VERSION + 1;
    single_fault_then(s, command::FAULT_BAD_SAMPLE, 20);
    let mut s = good(20);
    s.magnet_count = 3;
    single_fault_then(s, command::FAULT_BAD_SAMPLE, 20);
    let mut s = good(20);
    s.magnet_count = 200;
    single_fault_then(s, command::FAULT_BAD_SAMPLE, 20);
    let (mut c, last) = warmed(20);
    let mut s = good(20);
    s.version = 0;
    assert_holds(&c.step(&s), &last, command::FAULT_BAD_SAMPLE);
    assert_holds(&c.step(&good(21)), &last, command::FAULT_TICK_JUMP);
}

#[test]
fn stale_link_and_missing_sample_hold() {
    let mut s = good(20);
    s.status |= sensor::LINK_DEGRADED;
    single_fault(s, command::FAULT_STALE);

    let (mut c, last) = warmed(20);
    let cmd = c.step_missing();
    assert_holds(&cmd, &last, command::FAULT_STALE);
    assert_eq!(cmd.tick, 20);
    // The late sample for tick 20 is now old.
    assert_holds(&c.step(&good(20)), &last, command::FAULT_REPEATED);
    assert_eq!(c.step(&good(21)).status, command::ACTIVE);
}

/// A persistent fault: hold for hold_ticks = 5, then a linear ramp from the last good output to
/// the safe voltage −20 V (LQR force to 0) over ramp_s = 0.1 s = 100 ticks, then stay there.
#[test]
fn persistent_fault_holds_then_ramps_to_safe_voltage() {
    let (mut c, last) = warmed(20);
    let mut bad = good(0);
    bad.gap_m[0] = f32::NAN;
    for n in 1..=5u32 {
        bad.tick = 19 + n;
        assert_holds(
            &c.step(&bad),
            &last,
            command::FAULT_NON_FINITE | command::FAULT_GAP_IMPLAUSIBLE,
        );
    }
    for j in 1..=150u32 {
        bad.tick = 24 + j;
        let cmd = c.step(&bad);
        assert_eq!(
            cmd.status,
            command::FAULT_NON_FINITE | command::FAULT_GAP_IMPLAUSIBLE | command::SAFE_RAMP
        );
        let frac = (j as f64 / 100.0).min(1.0);
        for k in 0..K {
            let want = last.voltage_v[k] as f64 + (-20.0 - last.voltage_v[k] as f64) * frac;
            assert!(
                (cmd.voltage_v[k] as f64 - want).abs() < 1e-3,
                "j {j} k {k}: {} vs {want}",
                cmd.voltage_v[k]
            );
        }
        let want_f = last.lqr_force_n as f64 * (1.0 - frac);
        assert!((cmd.lqr_force_n as f64 - want_f).abs() < 1e-2 * last.lqr_force_n.abs() as f64);
        if j >= 100 {
            assert_eq!(cmd.voltage_v[..K], [-20.0; K]);
            assert_eq!(cmd.lqr_force_n, 0.0);
        }
    }
    assert_eq!(c.mode(), Mode::Ramp);
    assert_eq!(c.diagnostics().ramps, 1);
}

/// Recovery from the ramp: 9 good samples keep ramping (no fault bits, SAFE_RAMP), the 10th
/// resumes the law with a bumpless transfer: its output equals the ramp's present output, and
/// the next tick moves it only by the law's own small step.
#[test]
fn recovers_after_recover_ticks_good_samples_bumplessly() {
    let (mut c, last) = warmed(20);
    let mut bad = good(0);
    bad.current_a[2] = 1.0e4;
    let mut tick = 20;
    for _ in 0..(5 + 30) {
        c.step(&{
            bad.tick = tick;
            bad
        });
        tick += 1;
    }
    // 30 ramp ticks done: frac = 0.30.
    for g in 1..=10u32 {
        let cmd = c.step(&good(tick));
        tick += 1;
        let frac = (30.0 + g as f64) / 100.0;
        let want = last.voltage_v[0] as f64 + (-20.0 - last.voltage_v[0] as f64) * frac;
        assert!(
            (cmd.voltage_v[0] as f64 - want).abs() < 1e-3,
            "g {g}: {} vs {want}",
            cmd.voltage_v[0]
        );
        if g < 10 {
            assert_eq!(cmd.status, command::SAFE_RAMP, "g {g}");
        } else {
            assert_eq!(cmd.status, command::ACTIVE);
        }
    }
    let before = c.step(&good(tick)).voltage_v[0];
    let want = last.voltage_v[0] as f64 + (-20.0 - last.voltage_v[0] as f64) * 0.40;
    assert!(
        (before as f64 - want).abs() < 0.05,
        "bump: {before} vs {want}"
    );
    assert_eq!(c.mode(), Mode::Normal);
    assert_eq!(c.diagnostics().recoveries, 1);
    // A fault during recovery restarts the count.
    let (mut c, _) = warmed(20);
    let mut t = 20;
    for _ in 0..6 {
        c.step(&{
            bad.tick = t;
            bad
        });
        t += 1;
    }
    for _ in 0..9 {
        c.step(&good(t));
        t += 1;
    }
    c.step(&{
        bad.tick = t;
        bad
    });
    t += 1;
    for _ in 0..9 {
        assert!(c.step(&good(t)).status & command::SAFE_RAMP != 0);
        t += 1;
    }
    assert_eq!(c.step(&good(t)).status, command::ACTIVE);
}

#[test]
fn first_sample_bad_holds_the_equilibrium_command() {
    let mut c = Controller::new(params());
    let mut s = good(0);
    s.gap_m[0] = 5.0;
    let cmd = c.step(&s);
    assert_eq!(
        cmd.status,
        command::FAULT_GAP_IMPLAUSIBLE | command::HOLDING
    );
    assert_eq!(cmd.voltage_v[..K], [V0; K]);
    assert_eq!(cmd.voltage_v[K..], [0.0; 4]);
    assert_eq!(cmd.lqr_force_n, 0.0);
}

#[test]
fn tick_counter_wraps() {
    let mut c = Controller::new(params());
    assert_eq!(c.step(&good(u32::MAX - 1)).status, command::ACTIVE);
    assert_eq!(c.step(&good(u32::MAX)).status, command::ACTIVE);
    assert_eq!(c.step(&good(0)).status, command::ACTIVE);
    assert!(c.step(&good(u32::MAX)).status & command::FAULT_REPEATED != 0);
}

#[test]
fn reset_forgets_history() {
    let (mut c, _) = warmed(20);
    c.reset();
    assert_eq!(c.diagnostics().ticks, 0);
    // Tick 3 after a reset is a first sample, not a repeat.
    assert_eq!(c.step(&good(3)).status, command::ACTIVE);
}

/// Garbage in (random bit patterns, including NaN/inf/denormals, random ticks and counts):
/// no panic, every output finite and within the amplifier and force limits.
#[test]
fn garbage_never_panics_or_produces_nan() {
    let mut c = Controller::new(params());
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    for n in 0..20_000u32 {
        let mut s = good(n);
        let r = next();
        if r % 3 == 0 {
            for k in 0..8 {
                s.gap_m[k] = f32::from_bits(next() as u32);
                s.current_a[k] = f32::from_bits(next() as u32);
            }
            s.accel_mps2 = f32::from_bits(next() as u32);
            s.truth_disp_m = f32::from_bits(next() as u32);
            s.truth_vel_mps = f32::from_bits(next() as u32);
            s.status = next() as u32;
        }
        if r % 7 == 0 {
            s.tick = next() as u32;
        }
        if r % 11 == 0 {
            s.magnet_count = (next() % 10) as u32;
        }
        if r % 13 == 0 {
            // Plausible but extreme values.
            s.gap_m[0] = 1.0e-6;
            s.current_a[0] = 500.0;
            s.accel_mps2 = 99.0;
            s.truth_disp_m = 3.0e38;
            s.truth_vel_mps = -3.0e38;
        }
        let cmd = if r % 17 == 0 {
            c.step_missing()
        } else {
            c.step(&s)
        };
        assert_sane(&cmd);
    }
    assert!(c.diagnostics().faulty_ticks > 1000);
}

/// The trip policy (`controller` docs, "What is a trip"): up to hold_ticks = 5 missing samples
/// in a row are bridged (HOLDING with FAULT_STALE only, not a `TRIP`); the 6th starts the ramp,
/// which is one. A data fault is a trip even on its first tick.
#[test]
fn lost_samples_are_bridged_up_to_hold_ticks_then_trip() {
    let (mut c, last) = warmed(20);
    for n in 1..=5u32 {
        let cmd = c.step_missing();
        assert_holds(&cmd, &last, command::FAULT_STALE);
        assert_eq!(
            cmd.status & command::TRIP,
            0,
            "missing sample {n} is bridged"
        );
    }
    let cmd = c.step_missing();
    assert_ne!(cmd.status & command::SAFE_RAMP, 0);
    assert_ne!(cmd.status & command::TRIP, 0, "6th missing sample trips");

    let (mut c, last) = warmed(20);
    let mut s = good(20);
    s.status |= sensor::LINK_DEGRADED;
    let cmd = c.step(&s);
    assert_holds(&cmd, &last, command::FAULT_STALE);
    assert_eq!(
        cmd.status & command::TRIP,
        0,
        "a degraded (lost-frame) tick is bridged"
    );
    assert_eq!(c.step(&good(21)).status, command::ACTIVE);

    let (mut c, last) = warmed(20);
    let mut s = good(20);
    s.gap_m[2] = 10.0;
    let cmd = c.step(&s);
    assert_holds(&cmd, &last, command::FAULT_GAP_IMPLAUSIBLE);
    assert_ne!(
        cmd.status & command::TRIP,
        0,
        "an implausible gap is a trip"
    );
}

/// The per-magnet data check at its edges (every limit exactly, one ulp either side, ±0,
/// subnormals, ±∞, NaN of either sign): the fault bits equal the module docs' table, formed
/// here independently of the controller's fast test and its out-of-line naming of the faults.
#[test]
fn data_check_matches_the_fault_table_at_the_edges() {
    let mut p = params();
    p.gap_min_m = 0.004;
    let (lo, hi, i_max) = (p.gap_min_m, p.gap_max_m, p.current_max_a);
    assert!(lo < 0.02 && 0.02 < hi && 25.0 < i_max, "{lo} {hi} {i_max}");
    let ulp = |x: f32, d: i32| f32::from_bits(x.to_bits().wrapping_add_signed(d));
    let nan_neg = f32::from_bits(f32::NAN.to_bits() | 0x8000_0000);
    let specials = [
        0.0,
        -0.0,
        f32::MIN_POSITIVE / 4.0,
        f32::INFINITY,
        f32::NEG_INFINITY,
    ];
    let mut gaps = vec![
        lo,
        ulp(lo, -1),
        ulp(lo, 1),
        hi,
        ulp(hi, -1),
        ulp(hi, 1),
        0.02,
        -0.02,
    ];
    gaps.extend(specials.iter().chain([f32::NAN, nan_neg].iter()));
    let mut currents = vec![
        25.0,
        i_max,
        ulp(i_max, -1),
        ulp(i_max, 1),
        -i_max,
        ulp(-i_max, 1),
    ];
    currents.extend(specials.iter().chain([f32::NAN, nan_neg].iter()));
    let mask = command::FAULT_NON_FINITE
        | command::FAULT_GAP_IMPLAUSIBLE
        | command::FAULT_CURRENT_IMPLAUSIBLE;
    for &h in &gaps {
        for &i in &currents {
            let mut expected = 0;
            if !(h.is_finite() && i.is_finite()) {
                expected |= command::FAULT_NON_FINITE;
            }
            if !(lo <= h && h <= hi) {
                expected |= command::FAULT_GAP_IMPLAUSIBLE;
            } else if i.is_nan() || i.abs() > i_max {
                expected |= command::FAULT_CURRENT_IMPLAUSIBLE;
            }
            let mut c = Controller::new(p);
            for t in 0..20 {
                assert_eq!(c.step(&good(t)).status, command::ACTIVE);
            }
            let mut s = good(20);
            s.gap_m[2] = h;
            s.current_a[2] = i;
            let cmd = c.step(&s);
            assert_eq!(
                cmd.status & mask,
                expected,
                "h {h:e} ({:#x}), i {i:e}",
                h.to_bits()
            );
            let holding = cmd.status & command::HOLDING != 0;
            assert_eq!(
                holding,
                expected != 0,
                "h {h:e}, i {i:e}: status {:#x}",
                cmd.status
            );
            assert_sane(&cmd);
        }
    }
}
