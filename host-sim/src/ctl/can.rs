//! `maglev-ctl --link can:<iface>`: the firmware [`Controller`] on a real SocketCAN interface.
//!
//! [`CtlNode`] is the controller side of the CAN protocol over any `embedded_can::nb::Can`
//! port: amplifier / accelerometer / truth frames go into the shared `SensorAssembler`
//! (which counts lost, repeated, stale and corrupt frames), each complete sample runs
//! [`Controller::step`] (PID Eq. 5, LQR Eq. 14, safety), and the command is encoded with the
//! shared codec and transmitted. The same node serves `can-loopback` (in-memory bus) and
//! [`run`] (SocketCAN). A sample that stays incomplete past [`TICK_EXPIRY`] is closed as
//! degraded (`LINK_DEGRADED`, last good values) and the controller's safety rules decide (hold,
//! ramp).
//!
//! [`run`] stops cleanly on SIGTERM / SIGINT (and when the runner that started it dies) and
//! prints one closing line, `maglev-ctl: can counters lost=… repeated=… stale=… corrupt=…
//! samples=… commands=…`, which the vcan guest test reads.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use embedded_can::Frame;
use maglev_firmware::Controller;
use maglev_shared::can::{self, LinkCounters, MAX_COMMAND_FRAMES, ProtocolConfig, SensorAssembler};
use maglev_shared::config::Scenario;
use maglev_shared::params::ControllerParams;
use maglev_shared::{CommandSample, SensorSample};

use crate::amplifier::{self, BusFrame};
use crate::link::socketcan::SocketPort;

/// A tick whose frames started arriving but did not complete within this time is closed as
/// degraded. Generous, because in lockstep a tick's frames are sent back to back and only a
/// really lost frame leaves a tick open; far below the runner's peer timeout.
pub const TICK_EXPIRY: Duration = Duration::from_millis(5);

/// The controller side of the CAN protocol, generic over the port.
pub struct CtlNode {
    cfg: ProtocolConfig,
    assembler: SensorAssembler,
    controller: Controller,
    /// Samples assembled and run through the controller.
    pub samples: u64,
    /// Commands transmitted (one per sample).
    pub commands: u64,
    /// Commands the port refused (transmit error or full mailbox).
    pub tx_errors: u64,
    /// The last command computed.
    pub last_command: Option<CommandSample>,
    accepted_at_answer: u32,
}

impl CtlNode {
    /// A node with a fresh controller for this scenario.
    pub fn new(scenario: &Scenario) -> Result<Self, String> {
        let cfg = amplifier::protocol_config(scenario)?;
        Ok(Self {
            cfg,
            assembler: SensorAssembler::new(cfg),
            controller: Controller::new(ControllerParams::from_scenario(scenario)),
            samples: 0,
            commands: 0,
            tx_errors: 0,
            last_command: None,
            accepted_at_answer: 0,
        })
    }

    /// The protocol configuration.
    pub fn config(&self) -> &ProtocolConfig {
        &self.cfg
    }

    /// The sensor assembler's counters (lost, repeated, stale, corrupt, …).
    pub fn counters(&self) -> &LinkCounters {
        self.assembler.counters()
    }

    /// The controller (diagnostics, mode).
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// Whether frames of a tick not yet answered have been accepted (a tick is open and
    /// [`CtlNode::expire`] would close it). Rejected frames (stale, corrupt) open nothing.
    pub fn tick_open(&self) -> bool {
        self.counters().accepted != self.accepted_at_answer
    }

    /// Feed one received frame.
    pub fn push<F: Frame>(&mut self, frame: &F) {
        self.assembler.push(frame);
    }

    /// Run the controller on every sample that is complete and transmit its command.
    /// Returns the number of commands sent.
    pub fn service<P>(&mut self, port: &mut P) -> u32
    where
        P: embedded_can::nb::Can<Frame = BusFrame>,
    {
        let mut sent = 0;
        while let Some(sample) = self.assembler.pop_ready() {
            self.answer(&sample, port);
            sent += 1;
        }
        sent
    }

    /// The current tick's deadline passed: close it as degraded, run the controller on it and
    /// transmit the command.
    pub fn expire<P>(&mut self, port: &mut P)
    where
        P: embedded_can::nb::Can<Frame = BusFrame>,
    {
        let sample = self.assembler.expire();
        self.answer(&sample, port);
    }

    fn answer<P>(&mut self, sample: &SensorSample, port: &mut P)
    where
        P: embedded_can::nb::Can<Frame = BusFrame>,
    {
        let cmd = self.controller.step(sample);
        self.samples += 1;
        self.accepted_at_answer = self.counters().accepted;
        self.last_command = Some(cmd);
        let mut out: heapless::Vec<BusFrame, MAX_COMMAND_FRAMES> = heapless::Vec::new();
        if can::encode_command_sample(&self.cfg, &cmd, &mut out).is_err() {
            self.tx_errors += 1;
            return;
        }
        for f in out.iter() {
            // A full mailbox is retried a bounded number of times, then counted.
            let mut tries = 0u32;
            loop {
                match port.transmit(f) {
                    Ok(_) => break,
                    Err(nb::Error::WouldBlock) if tries < 1000 => {
                        tries += 1;
                        std::hint::spin_loop();
                    }
                    Err(_) => {
                        self.tx_errors += 1;
                        break;
                    }
                }
            }
        }
        self.commands += 1;
    }

    /// The closing line of `maglev-ctl` (parsed by the vcan guest test).
    pub fn counters_line(&self) -> String {
        let c = self.counters();
        format!(
            "maglev-ctl: can counters lost={} repeated={} stale={} corrupt={} bad_crc={} \
             samples={} commands={} tx_errors={} degraded_ticks={}",
            c.lost,
            c.repeated,
            c.stale,
            c.corrupt(),
            c.bad_crc,
            self.samples,
            self.commands,
            self.tx_errors,
            c.ticks_degraded
        )
    }
}

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_sig: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

fn install_stop_handlers() {
    let handler: extern "C" fn(libc::c_int) = on_signal;
    // SAFETY: installing an async-signal-safe handler (it only stores an atomic) for SIGTERM and
    // SIGINT; the handler pointer is a valid `extern "C" fn(c_int)`.
    unsafe {
        libc::signal(libc::SIGTERM, handler as libc::sighandler_t);
        libc::signal(libc::SIGINT, handler as libc::sighandler_t);
    }
}

/// A `SocketPort` seen through `embedded_can::nb::Can`, as the node (and an MCU driver) sees it.
struct NbPort<'a> {
    port: &'a mut SocketPort,
    error: Option<String>,
}

/// Error of [`NbPort`]: the port's message is kept in `NbPort::error`.
#[derive(Debug)]
struct PortFailed;

impl embedded_can::Error for PortFailed {
    fn kind(&self) -> embedded_can::ErrorKind {
        embedded_can::ErrorKind::Other
    }
}

impl embedded_can::nb::Can for NbPort<'_> {
    type Frame = BusFrame;
    type Error = PortFailed;

    fn transmit(&mut self, frame: &BusFrame) -> nb::Result<Option<BusFrame>, PortFailed> {
        match self.port.transmit(frame) {
            Ok(()) => Ok(None),
            Err(e) => {
                self.error = Some(e.to_string());
                Err(nb::Error::Other(PortFailed))
            }
        }
    }

    fn receive(&mut self) -> nb::Result<BusFrame, PortFailed> {
        match self.port.receive_until(None) {
            Ok(Some(f)) => Ok(f),
            Ok(None) => Err(nb::Error::WouldBlock),
            Err(e) => {
                self.error = Some(e.to_string());
                Err(nb::Error::Other(PortFailed))
            }
        }
    }
}

/// The controller process loop on `iface` (CAN FD with BRS when the scenario's `can.fd`):
/// serve samples until SIGTERM / SIGINT, then print the closing counters line.
///
/// Errors (interface missing, permission, bus-off) name the link and what to do.
pub fn run(iface: &str, scenario: &Scenario) -> anyhow::Result<()> {
    install_stop_handlers();
    let link = format!("can:{iface}");
    let mut node = CtlNode::new(scenario).map_err(|e| anyhow::anyhow!("link {link}: {e}"))?;
    let mut port = SocketPort::open(iface, scenario.can.fd, None, &link)?;
    eprintln!(
        "maglev-ctl: on {link} ({}, K = {}), waiting for amplifier frames",
        if port.is_fd() {
            "CAN FD + BRS"
        } else {
            "classic CAN"
        },
        node.config().k()
    );
    let mut partial_since: Option<Instant> = None;
    let mut failure: Option<String> = None;
    while !STOP.load(Ordering::SeqCst) {
        // Wake at least every 50 ms to notice a stop request; sooner when a tick is open.
        let wait = match partial_since {
            Some(t) => (t + TICK_EXPIRY).max(Instant::now()),
            None => Instant::now() + Duration::from_millis(50),
        };
        match port.receive_until(Some(wait)) {
            Ok(Some(frame)) => {
                node.push(&frame);
                let mut nb = NbPort {
                    port: &mut port,
                    error: None,
                };
                node.service(&mut nb);
                if !node.tick_open() {
                    partial_since = None;
                } else if partial_since.is_none() {
                    partial_since = Some(Instant::now());
                }
                if let Some(e) = nb.error.take() {
                    failure = Some(e);
                    break;
                }
            }
            Ok(None) => {
                if let Some(t) = partial_since
                    && t.elapsed() >= TICK_EXPIRY
                    && node.tick_open()
                {
                    let mut nb = NbPort {
                        port: &mut port,
                        error: None,
                    };
                    node.expire(&mut nb);
                    partial_since = None;
                    if let Some(e) = nb.error.take() {
                        failure = Some(e);
                        break;
                    }
                }
            }
            Err(e) => {
                failure = Some(e.to_string());
                break;
            }
        }
    }
    eprintln!("{}", node.counters_line());
    match failure {
        Some(e) => Err(anyhow::anyhow!("{e}")),
        None => Ok(()),
    }
}
