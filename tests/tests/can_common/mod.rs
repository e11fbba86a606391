//! What the CAN link tests share (`links_can.rs`, `links_can_params.rs`; `links_ipc.rs` takes
//! the reference): the short scenario, a lockstep loop over any link, and the quantised
//! in-process reference.
#![allow(dead_code)]

use std::sync::Arc;
use std::time::{Duration, Instant};

use maglev_host_sim::link::{ControllerLink, LinkError, LinkStats};
use maglev_host_sim::runner::{Mode, RunError, RunResult, TickError, TickRecord};
use maglev_plant::Plant;
use maglev_scenario::ValidScenario;
use maglev_tests::hil_config;

/// EMS-MG at 300 km/h, 0.4 s (400 ticks), wind and irregularity as in the file, CAN FD.
pub fn short_scenario(extra: &[&str]) -> ValidScenario {
    let mut sets = vec!["sim.duration_s=0.4".to_string(), "seed=7".to_string()];
    sets.extend(extra.iter().map(|s| s.to_string()));
    maglev_host_sim::scenario::load(&hil_config("ems-mg.toml"), &sets).expect("ems-mg.toml loads")
}

/// A lockstep loop over any link, returning what the runner would (so `Summary` applies).
/// `hook(tick, link)` runs before each tick's sample is sent. Also returns, per tick, the
/// controller's own (unquantised) command when `ctl_cmd` can see it.
pub fn run_link<L: ControllerLink>(
    scenario: &ValidScenario,
    link: &mut L,
    mut hook: impl FnMut(u32, &mut L),
    mut ctl_cmd: impl FnMut(&L) -> Option<maglev_shared::CommandSample>,
) -> (RunResult, Vec<Option<maglev_shared::CommandSample>>) {
    let mut plant = Plant::new(scenario).expect("plant builds");
    let planned = u64::from(plant.total_ticks());
    let mut records = Vec::new();
    let mut ctl = Vec::new();
    let start = Instant::now();
    let mut error = None;
    for _ in 0..planned {
        let sample = plant.sense();
        hook(sample.tick, link);
        link.send(&sample).expect("send");
        // No command ends the run with the error the runner's lockstep loop gives.
        let tick = u64::from(sample.tick);
        let cmd = match link.receive(sample.tick, Instant::now() + Duration::from_millis(100)) {
            Ok(Some(c)) => c,
            Ok(None) => {
                let source = LinkError::PeerDead {
                    link: link.name().to_string(),
                    detail: format!("no command for tick {tick} in time"),
                };
                error = Some(RunError::Tick(Arc::new(TickError::NoCommand(Box::new(
                    source,
                )))));
                break;
            }
            Err(source) => {
                let source = Box::new(source);
                error = Some(RunError::Tick(Arc::new(TickError::Link { tick, source })));
                break;
            }
        };
        ctl.push(ctl_cmd(link));
        plant.apply(&cmd);
        let report = plant.advance().expect("advance");
        records.push(TickRecord {
            sample,
            command: cmd,
            lateness_ns: 0,
            command_late: false,
        });
        if report.stop || report.finished || plant.is_finished() {
            break;
        }
    }
    let wall_s = start.elapsed().as_secs_f64();
    let link_stats: LinkStats = link.stats();
    link.shutdown().expect("shutdown");
    let r = RunResult {
        plant,
        ticks: records.len() as u64,
        records,
        ticks_planned: planned,
        wall_s,
        link: link.name().to_string(),
        link_stats,
        mode: Mode::Lockstep,
        lateness: None,
        service: None,
        error,
        stopped_by_event: false,
        interrupted: false,
        safety_trip_tick: None,
    };
    (r, ctl)
}

/// Every tick of `b` equals the reference `a`: the same sample, and commands equal bit for bit
/// (voltages, LQR force, status); `label` names the case in a failure.
pub fn assert_same_ticks(a: &RunResult, b: &RunResult, label: &str) {
    for (i, (ra, rb)) in a.records.iter().zip(&b.records).enumerate() {
        assert_eq!(ra.sample, rb.sample, "{label}: tick {i}: plant diverged");
        let (ca, cb) = (&ra.command, &rb.command);
        assert!(
            ca.voltage_v.map(f32::to_bits) == cb.voltage_v.map(f32::to_bits)
                && ca.lqr_force_n.to_bits() == cb.lqr_force_n.to_bits()
                && ca.status == cb.status,
            "{label}: tick {i}: reference {ca:?} vs can-loopback {cb:?}"
        );
    }
}

/// The reference for can-loopback: the same `Controller`, in-process, with every field the CAN
/// protocol carries rounded by the protocol's own `Scale`s (no frames, no assembler).
pub struct QuantisedInproc {
    pub controller: maglev_firmware::Controller,
    pub pending: Option<maglev_shared::CommandSample>,
    pub k: usize,
}

impl QuantisedInproc {
    /// The scenario's controller behind the CAN codec's rounding.
    pub fn new(s: &ValidScenario) -> Self {
        Self {
            controller: maglev_firmware::Controller::new(maglev_scenario::controller_params(s)),
            pending: None,
            k: s.magnet_count(),
        }
    }
}

fn q(scale: &maglev_shared::can::scaling::Scale, v: f32) -> f32 {
    scale.physical(scale.quantise(v).raw)
}

impl ControllerLink for QuantisedInproc {
    fn name(&self) -> &str {
        "inproc-quantised"
    }
    fn send(
        &mut self,
        sample: &maglev_shared::SensorSample,
    ) -> Result<(), maglev_host_sim::link::LinkError> {
        use maglev_shared::can::scaling::*;
        use maglev_shared::status::sensor;
        let mut s = *sample;
        for k in 0..self.k {
            s.gap_m[k] = q(&GAP, s.gap_m[k]);
            s.current_a[k] = q(&CURRENT, s.current_a[k]);
        }
        s.accel_mps2 = q(&ACCEL, s.accel_mps2);
        s.accel_front_mps2 = q(&ACCEL, s.accel_front_mps2);
        s.truth_disp_m = q(&TRUTH_DISP, s.truth_disp_m);
        s.truth_vel_mps = q(&TRUTH_VEL, s.truth_vel_mps);
        // What the assembler marks fresh: every magnet, and the accelerometer / truth flags.
        let accel_bits = sensor::ACCEL_VALID | sensor::ACCEL_FRONT_VALID | sensor::TRUTH_VALID;
        s.status = (sample.status & accel_bits)
            | ((((1u32 << self.k) - 1) << sensor::MAGNET_VALID_SHIFT) & sensor::MAGNET_VALID_MASK);
        let mut c = self.controller.step(&s);
        for k in 0..self.k {
            c.voltage_v[k] = q(&VOLTAGE, c.voltage_v[k]);
        }
        c.lqr_force_n = q(&LQR_FORCE, c.lqr_force_n);
        c.status &= 0x7FFF;
        self.pending = Some(c);
        Ok(())
    }
    fn receive(
        &mut self,
        _tick: u32,
        _deadline: Instant,
    ) -> Result<Option<maglev_shared::CommandSample>, maglev_host_sim::link::LinkError> {
        Ok(self.pending.take())
    }
    fn stats(&self) -> LinkStats {
        LinkStats::default()
    }
}
