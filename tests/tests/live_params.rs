//! Live parameter changes (`--live-params`, issue 13 item 2) over every link that carries one.
//!
//! A change is asked (through the same `Tuner` the Foxglove Parameters capability uses: the
//! scenario reloaded with the value, validated, the gap law redesigned) right after tick N − 1
//! finished, so the runner hands it to the link at the start of tick N:
//! * **inproc** (the reference) runs it from tick N, and the sink is told tick N;
//! * **iceoryx2** sends the new configuration set with the sample of tick N (`CONTROL_PARAMS`),
//!   `maglev-ctl` applies it before stepping that sample and acknowledges with its set: every
//!   sample and command equals inproc's bit for bit, and differs from the run without the
//!   change from tick N on;
//! * **can-loopback** moves the changed items a few frames per tick and commits them for a
//!   later tick N' it announces (> N), which the sink records; up to N' the commands equal the
//!   run without the change bit for bit, from N' on they differ. (That they equal the
//!   quantised in-process reference with the change at N' bit for bit is
//!   `links_can.rs::a_live_change_over_can_is_the_quantised_reference_changed_at_the_announced_tick`.)

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use maglev_host_sim::live::params::{ParamChange, ParamInbox, Tuner};
use maglev_host_sim::runner::{LinkSpec, RunOptions, TickRecord, TickSink, run_scenario_into};
use maglev_plant::{Recording, Retention};
use maglev_scenario::ValidScenario;
use maglev_tests::{hil_config, host_sim_bins, temp_dir};

/// The tick the change is asked for.
const N: u64 = 150;
const NAME: &str = "controller.gap.bandwidth_hz";
const VALUE: f64 = 2.0;

fn short_scenario() -> (PathBuf, Vec<String>, ValidScenario) {
    let sets = vec!["sim.duration_s=0.4".to_string(), "seed=7".to_string()];
    let path = hil_config("ems-mg.toml");
    let s = maglev_host_sim::scenario::load(&path, &sets).expect("ems-mg.toml loads");
    (path, sets, s)
}

/// Keeps every tick; asks the tuner for the change after tick N − 1 (if given one); keeps the
/// ticks the runner reports changes at.
struct ChangeAt {
    tuner: Option<Arc<Tuner>>,
    records: Vec<TickRecord>,
    changes: Vec<(u64, String, f64)>,
}

impl TickSink for ChangeAt {
    fn start(&mut self, _recording: &Recording) -> Result<(), maglev_host_sim::runner::SinkError> {
        Ok(())
    }
    fn tick(
        &mut self,
        _row: &[f64],
        record: &TickRecord,
    ) -> Result<(), maglev_host_sim::runner::SinkError> {
        self.records.push(*record);
        if u64::from(record.sample.tick) + 1 == N
            && let Some(t) = &self.tuner
        {
            t.set_one(NAME, VALUE)
                .map_err(|e| maglev_host_sim::runner::SinkError::Other(Box::new(e)))?;
        }
        Ok(())
    }
    fn parameter_change(
        &mut self,
        tick: u64,
        change: &ParamChange,
    ) -> Result<(), maglev_host_sim::runner::SinkError> {
        self.changes.push((tick, change.name.clone(), change.new));
        Ok(())
    }
}

/// The tick the controller is killed at in [`run_restarted`] (a new one starts 20 ticks later).
const RESTART: u32 = 250;

fn run(link: LinkSpec, change: bool) -> ChangeAt {
    run_with(link, change, false)
}

/// [`run`] with the controller killed at [`RESTART`] and a fresh one started 20 ticks later.
fn run_restarted(link: LinkSpec, change: bool) -> ChangeAt {
    run_with(link, change, true)
}

fn run_with(link: LinkSpec, change: bool, restart: bool) -> ChangeAt {
    let (_, ctl) = host_sim_bins().expect("binaries");
    let (path, sets, s) = short_scenario();
    let s = if restart {
        let mut sc = s.into_inner();
        sc.faults.push(maglev_scenario::FaultConfig {
            kind: maglev_scenario::FaultKind::ControllerRestart,
            start_tick: RESTART,
            duration_ticks: Some(20),
            magnet: None,
            rate: None,
            offset_m: None,
            rms_m: None,
            delay_ticks: None,
        });
        sc.validate().expect("valid with the restart")
    } else {
        s
    };
    let mut opts = RunOptions::new(link);
    opts.scenario_path = Some(path.clone());
    opts.sets = sets.clone();
    opts.controller_exe = Some(ctl);
    opts.peer_timeout = Duration::from_millis(2000);
    let inbox = Arc::new(ParamInbox::default());
    opts.live_params = Some(inbox.clone());
    let tuner = change.then(|| Arc::new(Tuner::new(path, sets, &s, inbox).expect("tuner")));
    let mut sink = ChangeAt {
        tuner,
        records: Vec::new(),
        changes: Vec::new(),
    };
    let r = run_scenario_into(&s, &opts, Retention::LastRow, &mut sink).expect("run starts");
    assert_eq!(r.error, None, "{}: run failed", opts.link);
    assert_eq!(sink.records.len(), 400, "{}", opts.link);
    sink
}

fn command_bits(r: &TickRecord) -> Vec<u32> {
    let c = &r.command;
    let mut v = vec![c.tick, c.status, c.lqr_force_n.to_bits()];
    v.extend(c.voltage_v.iter().map(|x| x.to_bits()));
    v
}

/// The first tick whose command differs between two runs.
fn first_difference(a: &ChangeAt, b: &ChangeAt) -> Option<u64> {
    a.records
        .iter()
        .zip(&b.records)
        .position(|(x, y)| command_bits(x) != command_bits(y))
        .map(|i| i as u64)
}

#[test]
fn inproc_and_iceoryx2_run_a_live_change_from_the_same_tick_bit_for_bit() {
    let plain = run(LinkSpec::Inproc, false);
    let inproc = run(LinkSpec::Inproc, true);
    let iox = run(LinkSpec::Iceoryx2, true);
    assert_eq!(inproc.changes, vec![(N, NAME.to_string(), VALUE)]);
    assert_eq!(
        iox.changes, inproc.changes,
        "iceoryx2 records the same tick"
    );
    // The change acts from tick N on: the commands equal the unchanged run before it.
    assert_eq!(first_difference(&plain, &inproc), Some(N));
    // iceoryx2 equals inproc: every sample and command, bit for bit.
    for (i, (a, b)) in inproc.records.iter().zip(&iox.records).enumerate() {
        assert_eq!(a.sample, b.sample, "tick {i}: samples differ");
        assert_eq!(
            command_bits(a),
            command_bits(b),
            "tick {i}: commands differ"
        );
    }
    // The control: without the change iceoryx2 is the unchanged run, not this one.
    let iox_plain = run(LinkSpec::Iceoryx2, false);
    assert_eq!(first_difference(&iox_plain, &iox), Some(N));
}

#[test]
fn can_loopback_applies_a_live_change_at_the_tick_it_announces() {
    let plain = run(LinkSpec::CanLoopback, false);
    let changed = run(LinkSpec::CanLoopback, true);
    let [(at, name, new)] = changed.changes.as_slice() else {
        panic!("one change expected: {:?}", changed.changes)
    };
    assert_eq!((name.as_str(), *new), (NAME, VALUE));
    // Several gains change (the gap law is redesigned), two frames a tick, a margin of two.
    assert!(*at > N + 2 && *at < N + 20, "announced tick {at}");
    assert_eq!(first_difference(&plain, &changed), Some(*at));
}

/// A controller restarted after a live change runs the changed configuration, as inproc's
/// restarted controller does: iceoryx2 sends the changed set to the fresh `maglev-ctl` with its
/// first sample, can-loopback moves it to the fresh node before its first tick. Every command
/// equals inproc's (iceoryx2) / the same link's run is the unchanged run's until the change and
/// differs after the restart (can-loopback, the controller's parameters checked directly in
/// links_can.rs).
#[test]
fn a_restarted_controller_keeps_the_live_change() {
    let inproc = run_restarted(LinkSpec::Inproc, true);
    let iox = run_restarted(LinkSpec::Iceoryx2, true);
    assert_eq!(iox.changes, inproc.changes);
    for (i, (a, b)) in inproc.records.iter().zip(&iox.records).enumerate() {
        assert_eq!(a.sample, b.sample, "tick {i}: samples differ");
        assert_eq!(
            command_bits(a),
            command_bits(b),
            "tick {i}: commands differ"
        );
    }
    // The control: a restart without the change gives other commands after the restart.
    let plain = run_restarted(LinkSpec::Inproc, false);
    assert_eq!(first_difference(&plain, &inproc), Some(N));
    let can = run_restarted(LinkSpec::CanLoopback, true);
    let can_plain = run_restarted(LinkSpec::CanLoopback, false);
    let at = can.changes[0].0;
    assert_eq!(first_difference(&can_plain, &can), Some(at));
    let after = u64::from(RESTART) + 21;
    assert!(
        (after as usize..400)
            .any(|t| command_bits(&can.records[t]) != command_bits(&can_plain.records[t])),
        "can-loopback: the restarted node runs the unchanged configuration"
    );
}

/// `host-sim run --param-at 200:magnets.voltage_max_v=40` over each link: `samples.mcap` holds
/// one `/parameter_changes` message with the tick the change took effect at (200 on inproc and
/// iceoryx2, the announced later tick on can-loopback), and the recorded commands obey the new
/// limit from that tick on while one before it exceeded it.
#[test]
fn the_mcap_records_each_links_change_at_the_tick_it_takes_effect() {
    let (host_sim, _) = host_sim_bins().expect("binaries");
    for link in ["inproc", "iceoryx2", "can-loopback"] {
        let dir = temp_dir(&format!("param-at-{link}"));
        let status = std::process::Command::new(&host_sim)
            .args(["run"])
            .arg(hil_config("ems-mg.toml"))
            .args(["--link", link, "--set", "sim.duration_s=0.4", "--quiet"])
            .args(["--param-at", "200:magnets.voltage_max_v=40", "--out"])
            .arg(&dir)
            .status()
            .expect("host-sim runs");
        assert!(status.success(), "{link}: host-sim run failed");
        let bytes = std::fs::read(dir.join("samples.mcap")).expect("samples.mcap");
        let mut changes = Vec::new();
        let mut max_v = std::collections::BTreeMap::new();
        for m in mcap::MessageStream::new(&bytes).expect("mcap") {
            let m = m.expect("message");
            let j: serde_json::Value = serde_json::from_slice(&m.data).expect("json");
            match m.channel.topic.as_str() {
                "/parameter_changes" => changes.push(j),
                "/command" => {
                    let v = j["voltage_v"].as_array().expect("voltages");
                    let top = v.iter().filter_map(|x| x.as_f64()).fold(f64::MIN, f64::max);
                    max_v.insert(j["tick"].as_u64().expect("tick"), top);
                }
                _ => {}
            }
        }
        assert_eq!(changes.len(), 1, "{link}: {changes:?}");
        assert_eq!(changes[0]["name"], "magnets.voltage_max_v", "{link}");
        assert_eq!(changes[0]["new"].as_f64(), Some(40.0), "{link}");
        let at = changes[0]["tick"].as_u64().expect("tick");
        match link {
            "can-loopback" => assert!(at > 200 && at < 210, "{link}: tick {at}"),
            _ => assert_eq!(at, 200, "{link}"),
        }
        assert!(
            max_v.range(at..).all(|(_, v)| *v <= 40.0),
            "{link}: a command above 40 V from tick {at}"
        );
        assert!(
            max_v.range(..at).any(|(_, v)| *v > 40.0),
            "{link}: no command above 40 V before tick {at}: the limit proves nothing"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
