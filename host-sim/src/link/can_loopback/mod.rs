//! The `can-loopback` link: every sample crosses the real CAN codec and the controller's
//! embedded-can code path, in-process, on an in-memory bus — no kernel, so it runs everywhere.
//!
//! Per tick: the emulated amplifiers / accelerometer / truth node ([`Amplifiers`]) encode the
//! plant's `SensorSample` into frames (shared codec), the frames cross a [`MemBus`] (which
//! implements `embedded_can::nb::Can` and `blocking::Can` for both ends, as a board's FDCAN
//! driver would), the controller node ([`CtlNode`]: sensor assembler → `Controller::step`
//! (Eqs. 5, 14) → command encoder) answers on the same bus, and the amplifiers assemble the
//! command. The only change to the numbers is the protocol's fixed-point quantisation (gap
//! 0.1 µm, current 0.01 A, acceleration 10 µm/s², truth 0.1 µm and 1 µm/s, voltage 0.02 V,
//! force 0.1 N; `maglev_shared::can::scaling`).
//!
//! Faults can be injected ([`CanLoopback::inject`]) to test that both sides count and reject
//! them. `--can-log` writes every frame with the simulated time (tick × 1 ms) as time stamp, on
//! interface `loop0`, so a log of a lockstep run is deterministic.

use std::cell::RefCell;
use std::collections::VecDeque;
use std::path::Path;
use std::rc::Rc;
use std::time::{Duration, Instant};

use maglev_scenario::ValidScenario;
use maglev_shared::can::LinkCounters;
use maglev_shared::{CommandSample, SensorSample};

use maglev_shared::can::handshake::ConfigSet;

use super::can_handshake::{self, HandshakePort};
use super::can_params::ParamSender;
use super::{ControllerLink, LinkError, LinkStats};
use crate::amplifier::{self, Amplifiers, BusFrame};
use crate::canlog::CanLog;
use crate::ctl::can::CtlNode;

mod bus;

pub use bus::{MemBus, MemBusError, MemPort, QUEUE_FRAMES, Side};

/// Interface name written in the `--can-log` of a `can-loopback` run.
pub const LOOP_IFACE: &str = "loop0";

/// A fault to inject into the sensor frames of the next tick (towards the controller).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// A copy of the tick's first frame with payload byte 5 flipped (checksum mismatch), sent
    /// before the good frames: counted as corrupt.
    Corrupt,
    /// The first frame of two ticks ago sent again before the tick's frames (valid checksum,
    /// old sequence counter): counted as stale.
    Stale,
    /// The tick's first frame sent twice: counted as repeated.
    Repeat,
    /// The tick's first frame not sent: counted as lost; the controller closes the tick as
    /// degraded and its safety rules react.
    Drop,
}

/// The `can-loopback` link (see the module doc). Its [`LinkStats`] `lost`, `repeated`,
/// `stale` and `corrupt` are the sums of both sides' assembler counters (sensor frames at the
/// controller, command frames at the amplifiers); each side's own are
/// [`CanLoopback::controller_counters`] and [`CanLoopback::amplifier_counters`].
pub struct CanLoopback {
    bus: Rc<RefCell<MemBus>>,
    amp_port: MemPort,
    amps: Amplifiers,
    node: CtlNode<MemPort>,
    k: usize,
    period: Duration,
    faults: VecDeque<Fault>,
    history: VecDeque<BusFrame>,
    stats: LinkStats,
    /// The last command the amplifiers assembled (held when a tick's command is missing).
    held: Option<CommandSample>,
    /// The plant side's scenario and the controller node's (a restarted node is built from
    /// the latter and agrees with the former again).
    scenarios: Box<(ValidScenario, ValidScenario)>,
    /// Killed (a `controller_restart` fault): the node is silent from this tick on.
    killed_at: Option<u32>,
    /// Live parameter changes in flight (`--live-params`).
    params: ParamSender,
}

const LINK: &str = "can-loopback";

/// The plant side's end of the in-memory bus during the handshake; the controller node
/// (its firmware `HandshakeCan`) answers in the same thread, polled while the plant side waits
/// (nothing else runs on this bus).
struct LoopbackHandshake<'a> {
    amp: &'a mut MemPort,
    ctl: &'a mut CtlNode<MemPort>,
}

impl HandshakePort for LoopbackHandshake<'_> {
    fn send(&mut self, frame: &BusFrame) -> Result<(), LinkError> {
        embedded_can::blocking::Can::transmit(&mut *self.amp, frame).map_err(|_| bus_full())
    }

    fn recv_until(&mut self, _deadline: Instant) -> Result<Option<BusFrame>, LinkError> {
        use embedded_can::nb::Can;
        self.ctl.poll();
        Ok(self.amp.receive().ok())
    }
}

fn bus_full() -> LinkError {
    LinkError::Transport {
        link: LINK.into(),
        detail: "the in-memory bus refused a frame".into(),
    }
}

impl CanLoopback {
    /// A loopback bus with fresh amplifiers and a fresh controller node for the scenario.
    pub fn new(scenario: &ValidScenario, can_log: Option<&Path>) -> Result<Self, LinkError> {
        Self::with_controller(scenario, scenario, can_log)
    }

    /// The plant side of `scenario` against a controller node built from `controller`: the
    /// configuration handshake runs first, so a controller of another configuration is
    /// [`LinkError::ConfigMismatch`] naming the first differing item. The `--can-log` starts
    /// after the handshake (a lockstep log is the tick stream, tick 0 first).
    pub fn with_controller(
        scenario: &ValidScenario,
        controller: &ValidScenario,
        can_log: Option<&Path>,
    ) -> Result<Self, LinkError> {
        let protocol = |error| LinkError::Protocol {
            link: LINK.into(),
            error,
        };
        let cfg = amplifier::protocol_config(scenario).map_err(protocol)?;
        let bus = MemBus::new(None);
        bus.borrow_mut().faults = crate::faults::FaultPlan::from_scenario(scenario).bus_faults();
        bus.borrow_mut().fd = scenario.can.fd.then_some(crate::canlog::FdFlags {
            brs: true,
            esi: false,
        });
        let mut amp_port = MemPort::new(&bus, Side::Amplifiers);
        let node = start_node(&bus, &mut amp_port, scenario, controller)?;
        let agreed = amplifier::config_set(scenario).map_err(protocol)?;
        if let Some(p) = can_log {
            let log = CanLog::create(p, LOOP_IFACE).map_err(|error| LinkError::CanLog {
                link: LINK.into(),
                error,
            })?;
            bus.borrow_mut().set_log(log);
        }
        let period_s = scenario.sim.control_period_s;
        let period = if period_s.is_finite() && period_s > 0.0 {
            Duration::from_secs_f64(period_s)
        } else {
            Duration::from_millis(1)
        };
        Ok(Self {
            amp_port,
            bus,
            amps: Amplifiers::new(cfg),
            node,
            k: cfg.k(),
            period,
            faults: VecDeque::new(),
            history: VecDeque::new(),
            stats: LinkStats::default(),
            held: None,
            scenarios: Box::new((scenario.clone(), controller.clone())),
            killed_at: None,
            params: ParamSender::new(LINK, agreed, scenario.can.fd),
        })
    }

    /// Inject `fault` into the next tick's sensor frames.
    pub fn inject(&mut self, fault: Fault) {
        self.faults.push_back(fault);
    }

    /// The controller side's counters (sensor frames: lost, repeated, stale, corrupt).
    pub fn controller_counters(&self) -> LinkCounters {
        *self.node.counters()
    }

    /// The amplifier side's counters (command frames).
    pub fn amplifier_counters(&self) -> LinkCounters {
        *self.amps.counters()
    }

    /// Flip a bit in the next live-parameter frame sent (the controller must reject the
    /// transfer and count it).
    pub fn corrupt_next_param_frame(&mut self) {
        self.params.corrupt_next_frame();
    }

    /// The live-parameter frames of tick `tick`, before its sensor frames.
    #[cold]
    fn send_param_frames(&mut self, tick: u32) {
        use embedded_can::nb::Can;
        let mut out = Vec::new();
        self.params.frames_for(u64::from(tick), &mut out);
        for f in &out {
            let _ = self.amp_port.transmit(f);
        }
        // The node takes them before the tick's sensor frames are on the bus (a commit for
        // this very tick — a restarted node's — is staged in time; none of its ticks steps).
        if self.killed_at.is_none() {
            while self.bus.borrow().pending(Side::Controller) > 0 {
                self.node.poll();
            }
        }
    }

    /// The controller node (its controller's diagnostics).
    pub fn node(&self) -> &CtlNode<MemPort> {
        &self.node
    }

    fn send_frames(&mut self, frames: &[BusFrame]) {
        use embedded_can::nb::Can;
        let mut out: Vec<BusFrame> = frames.to_vec();
        while let Some(fault) = self.faults.pop_front() {
            let Some(first) = frames.first() else { break };
            match fault {
                Fault::Corrupt => {
                    let mut bad = first.clone();
                    if let Some(b) = bad.data_mut().get_mut(5) {
                        *b ^= 0x80;
                    }
                    out.insert(0, bad);
                }
                Fault::Stale => {
                    // history holds the first frames of the last ticks, newest last.
                    if let Some(old) = self.history.iter().rev().nth(1) {
                        out.insert(0, old.clone());
                    }
                }
                Fault::Repeat => out.insert(1, first.clone()),
                Fault::Drop => {
                    if !out.is_empty() {
                        out.remove(0);
                    }
                }
            }
        }
        for f in &out {
            let _ = self.amp_port.transmit(f);
        }
        if let Some(first) = frames.first() {
            self.history.push_back(first.clone());
            if self.history.len() > 4 {
                self.history.pop_front();
            }
        }
    }
}

/// A fresh controller node for `controller` on `bus`, after the configuration handshake with
/// the plant side of `scenario` (its firmware `HandshakeCan` answers in this thread).
fn start_node(
    bus: &Rc<RefCell<MemBus>>,
    amp_port: &mut MemPort,
    scenario: &ValidScenario,
    controller: &ValidScenario,
) -> Result<CtlNode<MemPort>, LinkError> {
    let protocol = |error| LinkError::Protocol {
        link: LINK.into(),
        error,
    };
    let mut node =
        CtlNode::new(controller, MemPort::new(bus, Side::Controller)).map_err(protocol)?;
    let own: ConfigSet = amplifier::config_set(scenario).map_err(protocol)?;
    let mut hs = LoopbackHandshake {
        amp: amp_port,
        ctl: &mut node,
    };
    can_handshake::plant_side(&mut hs, &own, LINK, Duration::from_secs(1), "in-process")?;
    Ok(node)
}

/// Open the `can-loopback` link for a scenario (`can_log`: write every frame, candump -L).
pub fn open(
    scenario: &ValidScenario,
    can_log: Option<&Path>,
) -> Result<Box<dyn ControllerLink>, LinkError> {
    Ok(Box::new(CanLoopback::new(scenario, can_log)?))
}

impl ControllerLink for CanLoopback {
    fn name(&self) -> &str {
        "can-loopback"
    }

    fn send(&mut self, sample: &SensorSample) -> Result<(), LinkError> {
        self.bus.borrow_mut().set_time(self.period * sample.tick);
        self.bus.borrow_mut().set_tick(sample.tick);
        let frames = self
            .amps
            .encode(sample)
            .map_err(|error| LinkError::Encode {
                link: LINK.into(),
                error,
            })?;
        if self.params.busy() {
            self.send_param_frames(sample.tick);
        }
        self.send_frames(&frames);
        self.stats.samples_sent += 1;
        if self.killed_at.is_some() {
            // A dead node takes nothing off the bus.
            while self.bus.borrow_mut().take(Side::Controller).is_some() {}
            return Ok(());
        }
        // The firmware node: receive everything, answer every complete tick.
        let mut answered = false;
        while self.bus.borrow().pending(Side::Controller) > 0 {
            answered |= self.node.poll().is_some();
        }
        // In-process nothing else can arrive: the period's deadline has passed. An open tick is
        // closed as degraded; a period in which no frame arrived at all (a lost FD frame) is
        // stepped as missing, as the firmware's deadline timer does.
        if self.node.tick_open() || !answered {
            self.node.expire();
        }
        Ok(())
    }

    fn receive(
        &mut self,
        tick: u32,
        _deadline: Instant,
    ) -> Result<Option<CommandSample>, LinkError> {
        use embedded_can::nb::Can;
        if let Some(at) = self.killed_at {
            // In-process the period's deadline has passed: no command frame came.
            return Err(LinkError::PeerDead {
                link: LINK.into(),
                detail: format!("no command frame since tick {at} (the controller node is silent)"),
            });
        }
        while let Ok(f) = self.amp_port.receive() {
            if self.params.busy() && self.params.on_frame(&f)? {
                continue;
            }
            self.amps.push(&f);
        }
        if self.params.busy() {
            self.params.check(u64::from(tick))?;
        }
        let mut answer = None;
        while let Some(c) = self.amps.pop_ready() {
            if c.sample.tick == tick {
                answer = Some(amplifier::command_of(&c, self.k));
            } else {
                self.stats.commands_late += 1;
            }
        }
        if answer.is_some() {
            self.stats.commands_received += 1;
            self.held = answer;
        } else if self.held.is_some() {
            // In-process nothing else can arrive: the command frames of this tick were lost or
            // held back on the bus, and the amplifiers keep driving their last command, as real
            // ones do (counted as an answer to an old tick).
            self.stats.commands_late += 1;
            answer = self.held;
        }
        let (c, a) = (self.node.counters(), self.amps.counters());
        self.stats.lost = u64::from(c.lost) + u64::from(a.lost);
        self.stats.repeated = u64::from(c.repeated) + u64::from(a.repeated);
        self.stats.stale = u64::from(c.stale) + u64::from(a.stale);
        self.stats.corrupt = u64::from(c.corrupt()) + u64::from(a.corrupt());
        self.stats.bus_errors = self
            .bus
            .borrow()
            .faults
            .as_ref()
            .map_or(0, |f| f.counts.bus_off_ticks);
        Ok(answer)
    }

    fn kill_controller(&mut self) -> Result<(), LinkError> {
        self.killed_at = Some(self.stats.samples_sent as u32);
        Ok(())
    }

    /// A fresh controller node (every state reset, as after a power cycle of the board) that
    /// runs the handshake again before it takes ticks.
    fn restart_controller(&mut self) -> Result<(), LinkError> {
        while self.bus.borrow_mut().take(Side::Controller).is_some() {}
        let (plant, controller) = &*self.scenarios;
        self.node = start_node(&self.bus, &mut self.amp_port, plant, controller)?;
        self.killed_at = None;
        // The live changes so far go to the fresh node before its first tick (the frames at
        // once, taken in this thread), so it runs what the killed one ran (as inproc's).
        let running = *self.params.running();
        let agreed = amplifier::config_set(plant).map_err(|error| LinkError::Protocol {
            link: LINK.into(),
            error,
        })?;
        self.params = ParamSender::new(LINK, agreed, plant.can.fd);
        if running != agreed {
            self.params.resync(running);
        }
        Ok(())
    }

    /// The change travels as a transfer ([`ParamSender`]): a few frames per tick next to the
    /// sensor frames, then the commit; the node applies it at the tick returned.
    fn apply_params(
        &mut self,
        change: &crate::live::params::ParamChange,
        tick: u64,
    ) -> Result<u64, LinkError> {
        Ok(self.params.plan(&change.params, tick))
    }

    fn stats(&self) -> LinkStats {
        self.stats
    }

    fn shutdown(&mut self) -> Result<(), LinkError> {
        self.bus
            .borrow_mut()
            .flush_log()
            .map_err(|error| LinkError::CanLog {
                link: LINK.into(),
                error,
            })
    }
}
