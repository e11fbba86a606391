//! Live parameter changes over the CAN links (issue 5's live parameters): a change travels as
//! a transfer of the configuration set's items and a commit naming the tick, applied whole by
//! the firmware node at that tick; a corrupt transfer changes nothing and is counted; a
//! restarted node is brought to the running set.

use std::time::Instant;

use maglev_host_sim::link::ControllerLink;
use maglev_host_sim::link::can_loopback::CanLoopback;
use maglev_plant::Plant;

mod can_common;

use can_common::{QuantisedInproc, assert_same_ticks, run_link, short_scenario};

/// The live change the tests below make: the gap law's bandwidth doubled (the scenario
/// reloaded with it, its gains redesigned: several configuration items change).
fn live_change(extra: &[&str]) -> maglev_host_sim::live::params::ParamChange {
    let mut sets: Vec<&str> = extra.to_vec();
    sets.push("controller.gap.bandwidth_hz=2.0");
    let changed = short_scenario(&sets);
    maglev_host_sim::live::params::ParamChange {
        name: "controller.gap.bandwidth_hz".into(),
        old: 1.0,
        new: 2.0,
        set: "controller.gap.bandwidth_hz=2.0".into(),
        params: maglev_scenario::controller_params(&changed),
    }
}

/// Asked at tick 150, a live change over CAN (items a few per tick, then the commit) applies at
/// the tick the link announces: can-loopback's commands equal, bit for bit, those of the
/// quantised in-process reference whose controller takes the same parameters
/// (`Controller::apply_params`) before stepping that tick — and differ from the unchanged run
/// from that tick on. Both bus modes.
#[test]
fn a_live_change_over_can_is_the_quantised_reference_changed_at_the_announced_tick() {
    for fd in ["can.fd=true", "can.fd=false"] {
        let s = short_scenario(&[fd]);
        let change = live_change(&[fd]);
        let mut at = None;
        let mut can = CanLoopback::new(&s, None).expect("opens");
        let (b, _) = run_link(
            &s,
            &mut can,
            |tick, l| {
                if tick == 150 {
                    at = Some(l.apply_params(&change, 150).expect("accepted"));
                }
            },
            |_| None,
        );
        assert_eq!(b.error, None, "{fd}: can-loopback failed");
        let at = at.expect("asked");
        assert!(at > 152 && at < 170, "{fd}: announced tick {at}");
        assert_eq!(can.node().stats().params_applied, 1, "{fd}");
        assert_eq!(can.node().handshake_stats().param_rejected, 0, "{fd}");
        assert_eq!(
            can.node().controller().params(),
            &change.params,
            "{fd}: the node runs the new set"
        );
        let reference = |apply: bool| {
            let mut r = QuantisedInproc::new(&s);
            let (a, _) = run_link(
                &s,
                &mut r,
                |tick, l: &mut QuantisedInproc| {
                    if apply && u64::from(tick) == at {
                        l.controller.apply_params(change.params);
                    }
                },
                |_| None,
            );
            a
        };
        let (a, plain) = (reference(true), reference(false));
        assert_eq!((a.ticks, b.ticks), (400, 400), "{fd}");
        assert_same_ticks(&a, &b, fd);
        let first = plain
            .records
            .iter()
            .zip(&b.records)
            .position(|(x, y)| x.command != y.command);
        assert_eq!(first, Some(at as usize), "{fd}: the change acts from {at}");
    }
}

/// A transfer with a corrupt item frame (one bit flipped: its CRC fails) is rejected at the
/// commit: counted, acknowledged as rejected, nothing applied — the node still runs the
/// scenario's parameters and its commands equal the unchanged run's — and the plant side
/// ends the run with an error naming the rejection.
#[test]
fn a_corrupt_live_change_over_can_changes_nothing_and_is_counted() {
    let s = short_scenario(&["can.fd=false"]);
    let change = live_change(&["can.fd=false"]);
    let mut clean = CanLoopback::new(&s, None).expect("opens");
    let (a, _) = run_link(&s, &mut clean, |_, _| {}, |_| None);
    let mut can = CanLoopback::new(&s, None).expect("opens");
    let (b, _) = run_link(
        &s,
        &mut can,
        |tick, l| {
            if tick == 150 {
                l.corrupt_next_param_frame();
                l.apply_params(&change, 150).expect("accepted");
            }
        },
        |_| None,
    );
    let err = b
        .error
        .clone()
        .expect("the rejection ends the run")
        .to_string();
    assert!(err.contains("rejected"), "{err}");
    let h = can.node().handshake_stats();
    assert_eq!(
        (h.param_corrupt, h.param_rejected, h.param_commits),
        (1, 1, 0)
    );
    assert_eq!(can.node().stats().params_applied, 0);
    assert_eq!(
        can.node().controller().params(),
        &maglev_scenario::controller_params(&s),
        "nothing applied"
    );
    assert!(b.ticks > 150, "{}", b.ticks);
    for (t, (ra, rb)) in a.records.iter().zip(&b.records).enumerate() {
        assert_eq!(
            ra.command, rb.command,
            "tick {t} differs from the unchanged run"
        );
    }
    // The sensor frames were not disturbed: the assembler counted nothing.
    assert_eq!(can.controller_counters().corrupt(), 0);
}

/// A node restarted after a live change (a `controller_restart`: killed at tick 250, a fresh
/// one at 270 from the scenario's parameters) is brought to the changed set before its first
/// tick: the plant side sends the whole transfer with tick 270's frames, the fresh node applies
/// it at 270 and acknowledges (else the link errors), and then runs the changed parameters.
#[test]
fn a_restarted_node_is_brought_to_the_live_change() {
    for fd in ["can.fd=true", "can.fd=false"] {
        let s = short_scenario(&[fd]);
        let change = live_change(&[fd]);
        let mut plant = Plant::new(&s).expect("plant builds");
        let mut can = CanLoopback::new(&s, None).expect("opens");
        let mut held = None;
        for _ in 0..400 {
            let sample = plant.sense();
            let tick = sample.tick;
            if tick == 150 {
                can.apply_params(&change, 150).expect("accepted");
            }
            if tick == 250 {
                can.kill_controller().expect("killed");
            }
            if tick == 270 {
                can.restart_controller().expect("restarted");
                assert_eq!(can.node().stats().params_applied, 0, "{fd}: a fresh node");
            }
            let cmd = if (250..270).contains(&tick) {
                held.expect("a command before the kill")
            } else {
                can.send(&sample).expect("send");
                let c = can.receive(tick, Instant::now()).expect("no link error");
                c.expect("a command")
            };
            held = Some(cmd);
            plant.apply(&cmd);
            plant.advance().expect("advance");
            if tick == 270 {
                assert_eq!(can.node().stats().params_applied, 1, "{fd}: applied at 270");
            }
        }
        assert_eq!(can.node().controller().params(), &change.params, "{fd}");
        assert_eq!(can.node().handshake_stats().param_rejected, 0, "{fd}");
    }
}
