//! `Controller::apply_params` (live tuning at a tick boundary) on the heave-only test plant:
//! re-applying the same parameters mid-run changes nothing bit for bit (the whole memory is
//! carried), a new voltage limit binds from the very next command, and a gain change starts
//! from the running state (no jump back to the rest command, no fault).
mod common;

use common::Plant;
use maglev_firmware::Controller;
use maglev_scenario::LawForm;
use maglev_shared::CommandSample;
use maglev_shared::status::command;

/// Gap law, EMS-MG designed gains, a 5 % lift from t = 0.05 s so the integrators are busy.
fn setup() -> (Plant, Controller) {
    let mut s = common::scenario(0.0, false);
    s.controller.law = LawForm::Gap;
    s.controller.gap.gains = Some([469.2, 370.4, 79.98, 4.99, 0.55]);
    let v = s.clone().validate().expect("valid scenario");
    (
        Plant::at_rest(&s),
        Controller::new(maglev_scenario::controller_params(&v)),
    )
}

/// Run `ticks` ticks from tick 0; `at(n, ctl)` may change the controller before tick n.
fn run(
    plant: &mut Plant,
    ctl: &mut Controller,
    ticks: u32,
    mut at: impl FnMut(u32, &mut Controller),
) -> Vec<CommandSample> {
    let f0 = plant.f0;
    let mut out = Vec::new();
    for n in 0..ticks {
        at(n, ctl);
        plant.ext_n = if n >= 50 { 0.05 * f0 } else { 0.0 };
        let c = ctl.step(&plant.sense(n));
        plant.apply(&c);
        plant.advance();
        out.push(c);
    }
    out
}

/// The commands of `ticks` ticks without and with `change` applied before tick `at`.
fn with_and_without(
    ticks: u32,
    at: u32,
    change: impl Fn(&mut maglev_shared::params::ControllerParams),
) -> (Vec<CommandSample>, Vec<CommandSample>) {
    let (mut p1, mut c1) = setup();
    let a = run(&mut p1, &mut c1, ticks, |_, _| {});
    let (mut p2, mut c2) = setup();
    let b = run(&mut p2, &mut c2, ticks, |n, c| {
        if n == at {
            let mut p = *c.params();
            change(&mut p);
            c.apply_params(p);
        }
    });
    (a, b)
}

#[test]
fn same_parameters_mid_run_are_bit_identical() {
    let (a, b) = with_and_without(600, 300, |_| {});
    assert_eq!(a, b);
}

#[test]
fn a_new_voltage_limit_binds_from_the_next_command() {
    let (mut plant, mut ctl) = setup();
    let v0 = ctl.params().bias_voltage_v;
    let limit = 0.5 * v0;
    let cmds = run(&mut plant, &mut ctl, 400, |n, c| {
        if n == 200 {
            let mut p = *c.params();
            p.voltage_max_v = limit;
            c.apply_params(p);
        }
    });
    // Before: the law holds the car near V0 (> limit); from tick 200 on: clamped to the limit.
    assert!(
        cmds[199].voltage_v[..4].iter().all(|v| *v > limit),
        "{:?}",
        cmds[199]
    );
    for (n, c) in cmds.iter().enumerate().skip(200) {
        assert!(
            c.voltage_v[..4].iter().all(|v| *v <= limit),
            "tick {n}: {c:?}"
        );
        assert_eq!(c.status & command::ANY_FAULT, 0, "tick {n}");
    }
}

#[test]
fn a_gain_change_continues_from_the_running_state() {
    // 200 ticks into the run (the 5 % lift acting), the same sample goes to: the unchanged
    // controller (a), the controller after apply_params with k_gap × 1.1 (b), and the law
    // started cold with the new parameters (r: a fresh controller given the sample as its tick
    // 0, i.e. without the join blend a restart mid-run adds, which holds R0·i at first and
    // would hide the law). The carried state keeps b nearer a than the cold law is; the change
    // still shows.
    let (mut plant, mut ctl) = setup();
    run(&mut plant, &mut ctl, 200, |_, _| {});
    let sample = plant.sense(200);
    let mut p = *ctl.params();
    p.gap_k_gap *= 1.1;
    let a = ctl.clone().step(&sample);
    let mut carried = ctl.clone();
    carried.apply_params(p);
    let b = carried.step(&sample);
    let mut first = sample;
    first.tick = 0;
    let r = Controller::new(p).step(&first);
    for k in 0..4 {
        let (da, dr) = (
            (b.voltage_v[k] - a.voltage_v[k]).abs(),
            (r.voltage_v[k] - a.voltage_v[k]).abs(),
        );
        assert!(
            da < dr,
            "magnet {k}: carried {} restart {} unchanged {}",
            b.voltage_v[k],
            r.voltage_v[k],
            a.voltage_v[k]
        );
    }
    assert_ne!(a.voltage_v, b.voltage_v);
    // Nor is it a restart: a fresh controller joining at this tick (the join blend) is what b
    // would be bit for bit had apply_params dropped the state.
    let joined = Controller::new(p).step(&sample);
    assert_ne!(joined.voltage_v, b.voltage_v);
    // It keeps levitating with the new gain: no fault over the next 300 ticks.
    plant.apply(&b);
    plant.advance();
    for n in 201..500 {
        let c = carried.step(&plant.sense(n));
        assert_eq!(c.status & command::ANY_FAULT, 0, "tick {n}: {c:?}");
        plant.apply(&c);
        plant.advance();
    }
}
