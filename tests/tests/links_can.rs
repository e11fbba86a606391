//! The CAN links (issue 5): `can-loopback` carries every sample through the real CAN codec and
//! the controller's embedded-can node, in-process.
//!
//! * **Quantisation bound.** can-loopback and inproc differ only by the protocol's fixed-point
//!   quantisation (`maglev_shared::can::scaling`: gap 0.1 µm, current 0.01 A, acceleration
//!   10 µm/s², truth 0.1 µm / 1 µm/s, voltage 0.02 V, force 0.1 N, each rounded to the nearest
//!   step). That this is the *only* difference is checked exactly: an in-process reference link
//!   that rounds the same fields with the same `Scale`s and calls the same `Controller` gives
//!   bit-identical samples, commands and summary to can-loopback. Per tick, the voltage the
//!   plant receives differs from the one the controller computed by at most half a voltage
//!   step (0.01 V), the force by at most 0.05 N (+ f32 rounding).
//!   Against plain (unrounded) inproc the rounding acts as a bounded measurement / actuation
//!   noise on a stable loop with integral action: the dominant term is the current step,
//!   whose half (0.005 A) is, in the PID's error e = γ0 − i/h, worth h0·0.005/i0 = 4 µm of gap
//!   for EMS-MG (h0 = 20 mm, i0 = 25 A). Measured on this scenario: gap extremes 13.9 µm apart,
//!   a_v,max 1.0 % apart. Asserted bound: gap extremes within 25 µm (≈ 6 × 4 µm), peak
//!   accelerations, deflection and force within 5 % + 1 mm/s²; the difference must be non-zero
//!   (identical to inproc would mean the codec was bypassed).
//! * **Faults.** A corrupt, a stale, a repeated and a dropped frame injected into the sensor
//!   direction are each counted once by the controller's assembler and rejected; the dropped
//!   frame makes the controller hold (`FAULT_STALE | HOLDING`) for that tick; the car keeps
//!   levitating and the trajectory stays within 20 µm of the clean run (measured 5.5 µm).
//! * **candump log.** Every frame is logged in candump -L format, one line per frame, time
//!   stamps = tick × 1 ms, and every logged frame decodes with the protocol decoder.
//! * **SocketCAN errors.** A missing interface is a clear error naming the link and the fix.

use std::path::Path;

use maglev_host_sim::link::can_loopback::{CanLoopback, Fault, LOOP_IFACE};
use maglev_host_sim::link::inproc::InprocLink;
use maglev_host_sim::output::Summary;
use maglev_scenario::ValidScenario;
use maglev_shared::can::frames::FD_LENGTHS;
use maglev_shared::status::command;
use maglev_tests::{hil_config, temp_dir};

mod can_common;

use can_common::{QuantisedInproc, assert_same_ticks, run_link, short_scenario};

#[test]
fn can_loopback_is_exactly_inproc_with_the_protocols_rounding() {
    for fd in ["can.fd=true", "can.fd=false"] {
        let s = short_scenario(&[fd]);
        let mut reference = QuantisedInproc::new(&s);
        let (a, _) = run_link(&s, &mut reference, |_, _| {}, |_| None);
        let mut can = CanLoopback::new(&s, None).expect("opens");
        let (b, _) = run_link(&s, &mut can, |_, _| {}, |_| None);
        assert_eq!((a.ticks, b.ticks), (400, 400), "{fd}");
        assert_same_ticks(&a, &b, fd);
        let (sa, sb) = (Summary::new(&s, &a), Summary::new(&s, &b));
        assert_eq!(
            sa.metrics.gap_min_m.to_bits(),
            sb.metrics.gap_min_m.to_bits(),
            "{fd}"
        );
        assert_eq!(
            sa.metrics.a_v_max_mps2.to_bits(),
            sb.metrics.a_v_max_mps2.to_bits(),
            "{fd}"
        );
    }
}

fn close(a: f64, b: f64, abs: f64, rel: f64) -> bool {
    (a - b).abs() <= abs + rel * a.abs().max(b.abs())
}

fn check_against_inproc(extra: &[&str]) {
    let s = short_scenario(extra);
    let mut inproc = InprocLink::new(&s);
    let (a, _) = run_link(&s, &mut inproc, |_, _| {}, |_| None);
    let mut can = CanLoopback::new(&s, None).expect("can-loopback opens");
    let (b, ctl) = run_link(&s, &mut can, |_, _| {}, |l| l.node().last_command());
    assert_eq!(a.error, None);
    assert_eq!(b.error, None, "can-loopback failed");
    assert_eq!(a.ticks, 400);
    assert_eq!(b.ticks, a.ticks);

    // Exact per-tick bound: what the plant got = the controller's command rounded to the step.
    let mut max_dv = 0.0f32;
    for (rec, c) in b.records.iter().zip(&ctl) {
        let c = c.expect("controller answered every tick");
        assert_eq!(rec.command.tick, c.tick);
        assert_eq!(
            rec.command.status & 0x7FFF,
            c.status & 0x7FFF,
            "status bits differ"
        );
        for k in 0..s.magnet_count() {
            let dv = (rec.command.voltage_v[k] - c.voltage_v[k]).abs();
            max_dv = max_dv.max(dv);
            assert!(
                dv <= 0.01 + 1e-6 * c.voltage_v[k].abs(),
                "tick {}: V{k} {} on the bus vs {} computed",
                c.tick,
                rec.command.voltage_v[k],
                c.voltage_v[k]
            );
        }
        let df = (rec.command.lqr_force_n - c.lqr_force_n).abs();
        assert!(
            df <= 0.05 + 1e-6 * c.lqr_force_n.abs(),
            "tick {}: force {df} N off",
            c.tick
        );
    }
    assert!(
        max_dv > 0.0,
        "voltages bit-identical: the codec was bypassed"
    );

    // The controller did real work.
    let active = b
        .records
        .iter()
        .filter(|r| r.command.voltage_v[0] != 0.0)
        .count();
    assert!(
        active > 300,
        "controller commanded 0 V in {} of 400 ticks",
        400 - active
    );

    // Summary: same events and ticks, values within the stated quantisation bound.
    let (sa, sb) = (Summary::new(&s, &a), Summary::new(&s, &b));
    assert_eq!(
        sa.metrics.events.len(),
        sb.metrics.events.len(),
        "events differ: {:?} vs {:?}",
        sa.metrics.events,
        sb.metrics.events
    );
    assert_eq!(sa.metrics.ticks, sb.metrics.ticks);
    let d_gap = (sa.metrics.gap_min_m - sb.metrics.gap_min_m)
        .abs()
        .max((sa.metrics.gap_max_m - sb.metrics.gap_max_m).abs());
    eprintln!(
        "{extra:?}: gap extremes differ by {:.3e} m, a_v_max {:.6} vs {:.6} m/s², max |dV| {max_dv:.4} V",
        d_gap, sa.metrics.a_v_max_mps2, sb.metrics.a_v_max_mps2
    );
    assert!(
        d_gap <= 25.0e-6,
        "gap extremes differ by {d_gap} m (> 25 µm)"
    );
    assert!(d_gap > 0.0 || max_dv > 0.0);
    for (name, x, y) in [
        (
            "a_v_max_mps2",
            sa.metrics.a_v_max_mps2,
            sb.metrics.a_v_max_mps2,
        ),
        (
            "a_car_mid_max_mps2",
            sa.metrics.a_car_mid_max_mps2,
            sb.metrics.a_car_mid_max_mps2,
        ),
        (
            "mid_disp_max_m",
            sa.metrics.mid_disp_max_m,
            sb.metrics.mid_disp_max_m,
        ),
        (
            "lqr_force_max_n",
            sa.metrics.lqr_force_max_n,
            sb.metrics.lqr_force_max_n,
        ),
    ] {
        assert!(
            close(x, y, 1e-3, 0.05),
            "{name}: inproc {x} vs can-loopback {y}"
        );
    }
    // Clean bus: nothing lost, repeated, stale or corrupt.
    assert_eq!(b.link_stats.lost + b.link_stats.repeated, 0);
    assert_eq!(b.link_stats.stale + b.link_stats.corrupt, 0);
    assert_eq!(b.link_stats.commands_received, 400);
}

#[test]
fn can_loopback_fd_matches_inproc_within_quantisation() {
    check_against_inproc(&["can.fd=true"]);
}

#[test]
fn can_loopback_classic_matches_inproc_within_quantisation() {
    check_against_inproc(&["can.fd=false"]);
}

#[test]
fn injected_faults_are_counted_rejected_and_the_car_keeps_levitating() {
    for fd in ["can.fd=true", "can.fd=false"] {
        let s = short_scenario(&[fd]);
        let mut clean = CanLoopback::new(&s, None).expect("opens");
        let (a, _) = run_link(&s, &mut clean, |_, _| {}, |_| None);
        let mut faulty = CanLoopback::new(&s, None).expect("opens");
        let (b, _) = run_link(
            &s,
            &mut faulty,
            |tick, l| match tick {
                100 => l.inject(Fault::Corrupt),
                150 => l.inject(Fault::Stale),
                200 => l.inject(Fault::Repeat),
                250 => l.inject(Fault::Drop),
                _ => {}
            },
            |_| None,
        );
        assert_eq!(b.error, None, "{fd}: run failed");
        assert_eq!(b.ticks, 400, "{fd}");
        let c = faulty.controller_counters();
        assert_eq!(c.bad_crc, 1, "{fd}: corrupt frames counted: {c:?}");
        assert_eq!(c.corrupt(), 1, "{fd}: {c:?}");
        assert_eq!(c.stale, 1, "{fd}: stale frames counted: {c:?}");
        assert_eq!(c.repeated, 1, "{fd}: repeated frames counted: {c:?}");
        assert_eq!(c.lost, 1, "{fd}: lost frames counted: {c:?}");
        assert_eq!(c.ticks_degraded, 1, "{fd}: {c:?}");
        assert_eq!(clean.controller_counters().corrupt(), 0);
        // The link's stats carry the same counts.
        assert_eq!(
            (
                b.link_stats.corrupt,
                b.link_stats.stale,
                b.link_stats.repeated,
                b.link_stats.lost
            ),
            (1, 1, 1, 1),
            "{fd}"
        );
        // Rejected frames change nothing: up to the drop, commands are identical to the clean run.
        for t in 0..250 {
            assert_eq!(
                a.records[t].command, b.records[t].command,
                "{fd}: tick {t} differs"
            );
        }
        // The dropped frame: the controller holds its last output for that tick.
        let st = b.records[250].command.status;
        assert!(
            st & command::FAULT_STALE != 0,
            "{fd}: tick 250 status {st:#x}"
        );
        assert!(st & command::HOLDING != 0, "{fd}: tick 250 status {st:#x}");
        assert_eq!(
            b.records[250].command.voltage_v,
            b.records[249].command.voltage_v
        );
        assert_eq!(
            b.records[251].command.status & command::ANY_FAULT,
            0,
            "{fd}: recovers"
        );
        // Still levitating, close to the clean run.
        let sb = Summary::new(&s, &b);
        assert!(
            sb.metrics.events.is_empty(),
            "{fd}: events {:?}",
            sb.metrics.events
        );
        let mut max_dh = 0.0f32;
        for (ra, rb) in a.records.iter().zip(&b.records) {
            for k in 0..s.magnet_count() {
                max_dh = max_dh.max((ra.sample.gap_m[k] - rb.sample.gap_m[k]).abs());
            }
        }
        // One held tick (1 ms of the previous voltages) is a small kick: measured 5.5 µm.
        assert!(
            max_dh < 20e-6,
            "{fd}: gaps deviate {max_dh} m from the clean run"
        );
        assert!(
            sb.metrics.gap_min_m > 0.5 * s.magnets.nominal_gap_m,
            "{fd}: gap_min {}",
            sb.metrics.gap_min_m
        );
    }
}

/// Parse `(s.us) iface ID#HEX` / `ID##FHEX`; returns (time, id, data, fd flags).
fn parse_candump(line: &str) -> Option<(f64, u32, Vec<u8>, Option<u8>)> {
    let rest = line.strip_prefix('(')?;
    let (ts, rest) = rest.split_once(") ")?;
    let (sec, us) = ts.split_once('.')?;
    if us.len() != 6 || !sec.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let t: f64 = ts.parse().ok()?;
    let (iface, frame) = rest.split_once(' ')?;
    if iface != LOOP_IFACE {
        return None;
    }
    let (id, fd, hex) = if let Some((id, rest)) = frame.split_once("##") {
        let flags = u8::from_str_radix(rest.get(..1)?, 16).ok()?;
        (id, Some(flags), rest.get(1..)?)
    } else {
        let (id, hex) = frame.split_once('#')?;
        (id, None, hex)
    };
    if !(id.len() == 3 || id.len() == 8) || hex.len() % 2 != 0 {
        return None;
    }
    let upper = |s: &str| {
        s.bytes()
            .all(|b| b.is_ascii_digit() || (b'A'..=b'F').contains(&b))
    };
    if !upper(id) || !upper(hex) {
        return None;
    }
    let id = u32::from_str_radix(id, 16).ok()?;
    let data: Option<Vec<u8>> = (0..hex.len() / 2)
        .map(|i| u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).ok())
        .collect();
    Some((t, id, data?, fd))
}

fn check_log(path: &Path, s: &ValidScenario, ticks: u64) {
    use maglev_host_sim::amplifier::{BusFrame, protocol_config};
    let text = std::fs::read_to_string(path).expect("log written");
    let cfg = protocol_config(s).expect("cfg");
    let per_tick = cfg.sensor_frame_lengths().len() + cfg.command_frame_lengths().len();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines.len() as u64,
        per_tick as u64 * ticks,
        "one line per frame"
    );
    for (i, line) in lines.iter().enumerate() {
        let (t, id, data, fd) =
            parse_candump(line).unwrap_or_else(|| panic!("line {i} not candump -L: {line:?}"));
        let tick = i / per_tick;
        assert!(
            (t - tick as f64 * 1e-3).abs() < 1e-6,
            "line {i}: time {t} for tick {tick}"
        );
        if s.can.fd {
            assert_eq!(fd, Some(5), "line {i}: FD frames carry FDF|BRS: {line}");
            assert!(FD_LENGTHS.contains(&data.len()));
        } else {
            assert_eq!(fd, None, "line {i}: classic frame expected: {line}");
            assert!(data.len() <= 8);
        }
        let sid = embedded_can::StandardId::new(id as u16).expect("standard id");
        let f = BusFrame::classic(sid, &data)
            .or_else(|| BusFrame::fd(sid, &data, Default::default()))
            .expect("frame");
        let d = maglev_shared::can::decode(&f)
            .unwrap_or_else(|e| panic!("line {i} does not decode: {e:?}: {line}"));
        assert_eq!(
            u32::from(d.counter),
            (tick as u32) & 0xFF,
            "line {i}: sequence counter"
        );
    }
}

#[test]
fn candump_log_of_can_loopback_has_the_candump_format() {
    for fd in ["can.fd=true", "can.fd=false"] {
        let s = short_scenario(&[fd, "sim.duration_s=0.05"]);
        let dir = temp_dir("canlog");
        let path = dir.join("bus.log");
        let mut link = CanLoopback::new(&s, Some(&path)).expect("opens");
        let (r, _) = run_link(&s, &mut link, |_, _| {}, |_| None);
        assert_eq!(r.error, None);
        assert_eq!(r.ticks, 50);
        drop(link);
        check_log(&path, &s, r.ticks);
    }
}

#[test]
fn socketcan_missing_interface_is_a_clear_error() {
    let s = short_scenario(&[]);
    let err = match maglev_host_sim::link::socketcan::open(
        "nocan7",
        &hil_config("ems-mg.toml"),
        &s,
        None,
        false,
    ) {
        Ok(_) => panic!("an interface named nocan7 should not exist"),
        Err(e) => e.to_string(),
    };
    assert!(err.contains("can:nocan7"), "names the link: {err}");
    assert!(
        err.contains("does not exist") && err.contains("ip link add"),
        "says what to do: {err}"
    );
}

#[test]
fn socketcan_on_a_non_can_interface_is_a_clear_error() {
    // `lo` exists everywhere: without AF_CAN the socket cannot be made; with it, a CAN socket
    // cannot bind to a non-CAN device. Either way the message names the link and a remedy.
    let s = short_scenario(&[]);
    let err = match maglev_host_sim::link::socketcan::open(
        "lo",
        &hil_config("ems-mg.toml"),
        &s,
        None,
        true,
    ) {
        Ok(_) => panic!("a CAN link on lo should not open"),
        Err(e) => e.to_string(),
    };
    assert!(err.contains("can:lo"), "names the link: {err}");
    assert!(
        err.contains("AF_CAN") || err.contains("does not exist") || err.contains("ip link"),
        "says what to do: {err}"
    );
}

#[test]
fn runner_can_loopback_with_can_log_matches_the_direct_loop() {
    // The path `host-sim run --link can-loopback --can-log FILE` takes: the runner opens the
    // link; its records must equal the direct loop's, and the log must hold every frame.
    use maglev_host_sim::runner::{LinkSpec, RunOptions, run_scenario};
    let s = short_scenario(&["can.fd=true"]);
    let dir = temp_dir("runner-canlog");
    let path = dir.join("bus.log");
    let mut o = RunOptions::new(LinkSpec::CanLoopback);
    o.can_log = Some(path.clone());
    let r = run_scenario(&s, &o).expect("run starts");
    assert_eq!(r.error, None);
    assert_eq!(r.ticks, 400);
    assert_eq!(r.link, "can-loopback");
    assert_eq!(r.link_stats.commands_received, 400);
    let mut direct = CanLoopback::new(&s, None).expect("opens");
    let (d, _) = run_link(&s, &mut direct, |_, _| {}, |_| None);
    for (i, (a, b)) in r.records.iter().zip(&d.records).enumerate() {
        assert_eq!(a.command, b.command, "tick {i}");
        assert_eq!(a.sample, b.sample, "tick {i}");
    }
    check_log(&path, &s, r.ticks);
}

/// Issue 12 item 4 over the CAN path: the configuration handshake (frames 0x700–0x703) runs
/// inside `open`, so a controller node of another configuration is refused before any tick,
/// with the first differing item named; an equal one agrees.
#[test]
fn can_loopback_refuses_a_mismatched_controller_before_the_first_tick() {
    use maglev_host_sim::link::LinkError;
    let plant = short_scenario(&[]);
    let two = maglev_host_sim::scenario::load(&hil_config("eds-mg.toml"), &[]).expect("eds-mg");
    let other_gain = short_scenario(&["controller.kp=2.5"]);
    let classic = short_scenario(&["can.fd=false"]);
    // The gap law's own numbers are items too (handshake version 2): another command limit,
    // or gains from another design, is refused like a PID gain.
    let other_limit = short_scenario(&["controller.gap.accel_limit_mps2=3.0"]);
    let other_design = short_scenario(&["controller.gap.bandwidth_hz=2.0"]);
    for (ctl, want) in [
        (&two, "magnet_count: plant 4, controller 2"),
        (&other_gain, "controller.kp: plant 1.2, controller 2.5"),
        (&classic, "can.fd: plant true, controller false"),
        (
            &other_limit,
            "controller.gap.accel_limit_mps2: plant 4.9, controller 3",
        ),
        (&other_design, "controller.gap.gains[0] (k_int): plant "),
    ] {
        match CanLoopback::with_controller(&plant, ctl, None) {
            Err(e @ LinkError::ConfigMismatch { .. }) => {
                let text = e.to_string();
                assert!(text.starts_with("link can-loopback: "), "{text}");
                assert!(text.contains(want), "expected `{want}` in: {text}");
            }
            Err(e) => panic!("expected a configuration mismatch, got {e}"),
            Ok(_) => panic!("a mismatched controller was accepted (`{want}`)"),
        }
    }
    assert!(CanLoopback::with_controller(&plant, &plant.clone(), None).is_ok());
}

/// The STM32G474 image compiles in `tests/vectors/k4_params.rs` (its default) and answers the
/// handshake with `ConfigSet::new(params with ideal_state cleared, FD + accelerometer, no truth)`
/// (`firmware/boards/stm32g474/src/app.rs`). Its README's rig command runs
/// `hil-configs/rig-can0.toml`: the two must agree, or the rig run stops before the first tick.
#[test]
fn the_board_images_default_parameters_agree_with_the_rig_scenario() {
    use maglev_shared::can::handshake::{ConfigSet, compare};
    use maglev_shared::can::{BusMode, ProtocolConfig};
    use maglev_shared::params::ControllerParams;
    let mut board: ControllerParams = include!("../vectors/k4_params.rs");
    board.ideal_state = false;
    let proto = ProtocolConfig::new(BusMode::Fd, board.magnet_count, true, false).expect("K");
    let board_set = ConfigSet::new(&board, &proto);
    let rig = maglev_host_sim::scenario::load(&hil_config("rig-can0.toml"), &[]).expect("rig");
    let rig_set = maglev_host_sim::amplifier::config_set(&rig).expect("rig set");
    assert_eq!(compare(&rig_set, &board_set), None);
    assert_eq!(rig_set.digest(), board_set.digest());
}
