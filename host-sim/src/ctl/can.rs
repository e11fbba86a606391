//! `maglev-ctl --link can:<iface>`: the firmware [`Controller`] on a real SocketCAN interface.
//!
//! [`CtlNode`] is the controller side of the CAN protocol over any `embedded_can::nb::Can`
//! port: the firmware's own `CanNode` (the code that runs on the MCU: shared `SensorAssembler`
//! counting lost, repeated, stale and corrupt frames → [`Controller::step`] (PID Eq. 5, LQR
//! Eq. 14, safety) → command frames through the shared codec), plus the host's notion of a
//! control period. The same node serves `can-loopback` (in-memory bus) and [`run`]
//! (SocketCAN). A tick that stays incomplete past [`TICK_EXPIRY`] is closed by the firmware's
//! deadline path as degraded (`LINK_DEGRADED`, last good values) and the controller's safety
//! rules decide (hold, ramp).
//!
//! [`run`] stops cleanly on SIGTERM / SIGINT (and when the runner that started it dies) and
//! prints one closing line, `maglev-ctl: can counters lost=… repeated=… stale=… corrupt=…
//! samples=… commands=…`, which the vcan guest test reads.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use maglev_firmware::Controller;
use maglev_firmware::can_node::{CanNode, NodeStats};
use maglev_firmware::handshake_can::HandshakeCan;
use maglev_scenario::ValidScenario;
use maglev_shared::CommandSample;
use maglev_shared::can::{LinkCounters, ProtocolConfig};

use crate::amplifier::{self, BusFrame, UnsupportedMagnetCount};
use crate::ctl::process::READY_LINE;
use crate::link::LinkError;
use crate::link::socketcan::SocketPort;

/// A tick whose frames started arriving but did not complete within this time is closed as
/// degraded. Generous on purpose: a tick's frames are sent back to back, but a loaded or
/// emulated machine (the vcan guest runs with a 4 ms scheduler tick) can pause the sender
/// between two of them for several ms, and 5 ms closed 115 of 1500 complete ticks there. It
/// never delays the plant: in realtime the runner replaces a command later than its 0.5 ms
/// budget anyway, and a frame of a newer tick closes the open tick at once. Far below the
/// runner's peer timeout.
pub const TICK_EXPIRY: Duration = Duration::from_millis(50);

/// The controller side of the CAN protocol on a host: the firmware's
/// [`maglev_firmware::can_node::CanNode`] behind its
/// [`maglev_firmware::handshake_can::HandshakeCan`] (the code that runs on the board) plus the
/// lockstep notion of a control period — a period ends when its command went out, or when a
/// tick stays open past its deadline ([`CtlNode::expire`]).
pub struct CtlNode<P: embedded_can::nb::Can<Frame = BusFrame>> {
    cfg: ProtocolConfig,
    node: CanNode<HandshakeCan<P>, true>,
    accepted_at_answer: u32,
}

impl<P: embedded_can::nb::Can<Frame = BusFrame>> CtlNode<P> {
    /// A node on `port` with a fresh controller for this scenario; it answers the configuration
    /// handshake with this scenario's set and serves ticks once the plant side agreed.
    pub fn new(scenario: &ValidScenario, port: P) -> Result<Self, UnsupportedMagnetCount> {
        let cfg = amplifier::protocol_config(scenario)?;
        let own = amplifier::config_set(scenario)?;
        let controller = Controller::new(maglev_scenario::controller_params(scenario));
        Ok(Self {
            cfg,
            node: CanNode::with_live_params(HandshakeCan::new(port, own), controller, cfg),
            accepted_at_answer: 0,
        })
    }

    /// The handshake adapter in front of the node (its outcome and counters).
    pub fn handshake(&mut self) -> &mut HandshakeCan<P> {
        self.node.can_mut()
    }

    /// The protocol configuration.
    pub fn config(&self) -> &ProtocolConfig {
        &self.cfg
    }

    /// The sensor assembler's counters (lost, repeated, stale, corrupt, …).
    pub fn counters(&self) -> &LinkCounters {
        self.node.link_counters()
    }

    /// The firmware node's counters (frames, driver errors, steps).
    pub fn stats(&self) -> &NodeStats {
        self.node.stats()
    }

    /// The controller (diagnostics, mode).
    pub fn controller(&self) -> &Controller {
        self.node.controller()
    }

    /// The last command the controller computed (before the wire's rounding).
    pub fn last_command(&self) -> Option<CommandSample> {
        self.node.last_command().copied()
    }

    /// The handshake adapter's counters (handshake and parameter-change frames).
    pub fn handshake_stats(&self) -> maglev_firmware::handshake_can::HandshakeStats {
        *self.node.can().stats()
    }

    /// The port.
    pub fn port_mut(&mut self) -> &mut P {
        self.node.can_mut().inner_mut()
    }

    /// Whether frames of a tick not yet answered have been accepted (a tick is open and
    /// [`CtlNode::expire`] would close it). Rejected frames (stale, corrupt) open nothing.
    pub fn tick_open(&self) -> bool {
        self.counters().accepted != self.accepted_at_answer
    }

    /// Receive what the port has, step the controller on each complete tick, transmit.
    /// Returns the last command produced, if any; a command ends the control period.
    pub fn poll(&mut self) -> Option<CommandSample> {
        let cmd = self.node.poll();
        // A verified live parameter change (`param_change`): the node applies it at its tick.
        if let Some(c) = self.node.can_mut().take_commit() {
            self.stage(c);
        }
        if cmd.is_some() {
            // The period is over: the firmware's deadline finds a command sent and only
            // re-arms (returns None).
            let _ = self.node.deadline();
            self.accepted_at_answer = self.counters().accepted;
        }
        cmd
    }

    #[cold]
    fn stage(&mut self, c: maglev_firmware::handshake_can::Commit) {
        // The adapter verified the set (digest, protocol items, decodable).
        if let Some(params) = c.set.params() {
            self.node
                .stage_params(maglev_firmware::can_node::StagedParams {
                    tick16: c.tick16,
                    params,
                });
        }
    }

    /// The open tick's deadline passed: the firmware closes it as degraded (`LINK_DEGRADED`
    /// → the controller's `FAULT_STALE` hold) and sends a command for it.
    pub fn expire(&mut self) -> Option<CommandSample> {
        let cmd = self.node.deadline();
        self.accepted_at_answer = self.counters().accepted;
        cmd
    }

    /// The closing line of `maglev-ctl` (parsed by the vcan guest test).
    pub fn counters_line(&self) -> String {
        let c = self.counters();
        let n = self.stats();
        format!(
            "maglev-ctl: can counters lost={} repeated={} stale={} corrupt={} bad_crc={} \
             rx_frames={} tx_frames={} steps_complete={} steps_deadline={} rx_errors={} \
             tx_errors={} tx_dropped={} params_applied={} param_commits={} \
             param_rejected={} param_corrupt={}",
            c.lost,
            c.repeated,
            c.stale,
            c.corrupt(),
            c.bad_crc,
            n.rx_frames,
            n.tx_frames,
            n.steps_complete,
            n.steps_deadline,
            n.rx_errors,
            n.tx_errors,
            n.tx_dropped,
            n.params_applied,
            self.node.can().stats().param_commits,
            self.node.can().stats().param_rejected,
            self.node.can().stats().param_corrupt,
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

/// A `SocketPort` seen through `embedded_can::nb::Can`, as the firmware node (and an MCU
/// driver) sees it. A port error is kept in `error` and ends the loop.
pub struct NbSocket {
    port: SocketPort,
    error: Option<LinkError>,
}

/// Error of [`NbSocket`]: the error itself is kept in the socket.
#[derive(Debug)]
pub struct PortFailed;

impl embedded_can::Error for PortFailed {
    fn kind(&self) -> embedded_can::ErrorKind {
        embedded_can::ErrorKind::Other
    }
}

impl NbSocket {
    fn fail(&mut self, e: LinkError) -> nb::Error<PortFailed> {
        self.error.get_or_insert(e);
        nb::Error::Other(PortFailed)
    }
}

impl embedded_can::nb::Can for NbSocket {
    type Frame = BusFrame;
    type Error = PortFailed;

    fn transmit(&mut self, frame: &BusFrame) -> nb::Result<Option<BusFrame>, PortFailed> {
        match self.port.transmit(frame) {
            Ok(()) => Ok(None),
            Err(e) => Err(self.fail(e)),
        }
    }

    fn receive(&mut self) -> nb::Result<BusFrame, PortFailed> {
        match self.port.receive_until(None) {
            Ok(Some(f)) => Ok(f),
            Ok(None) => Err(nb::Error::WouldBlock),
            Err(e) => Err(self.fail(e)),
        }
    }
}

/// Answer the plant side's handshake until it is decided (the firmware's `HandshakeCan` does
/// the exchange inside `poll`): `Ok` when both agree — the first tick's frames, if already
/// here, are then served by the same `poll` — the mismatch naming the first differing item, or
/// an error when no plant side asks within `timeout`.
fn serve_handshake(
    node: &mut CtlNode<NbSocket>,
    link: &str,
    timeout: Duration,
) -> Result<(), LinkError> {
    let start = Instant::now();
    let mut requested_at: Option<Instant> = None;
    loop {
        node.poll();
        if let Some(e) = node.port_mut().error.take() {
            return Err(e);
        }
        let hs = node.handshake();
        if hs.requested() {
            requested_at.get_or_insert_with(Instant::now);
        }
        let outcome = match requested_at {
            Some(t) if t.elapsed() > crate::link::can_handshake::ITEMS_TIMEOUT => hs.give_up(),
            _ => hs.outcome(),
        };
        if crate::link::can_handshake::settled(outcome, link)? {
            return Ok(());
        }
        if STOP.load(Ordering::SeqCst) {
            return Err(LinkError::PeerDead {
                link: link.to_string(),
                detail: "stopped by a signal before the plant side's handshake".into(),
            });
        }
        if requested_at.is_none() && start.elapsed() > timeout {
            return Err(LinkError::PeerDead {
                link: link.to_string(),
                detail: format!(
                    "no plant side asked for the configuration handshake within {timeout:?}; is \
                     `host-sim run --link {link} --external-controller` running?"
                ),
            });
        }
        node.port_mut()
            .port
            .wait_readable_until(Instant::now() + Duration::from_millis(50))?;
    }
}

/// The controller process loop on `iface` (CAN FD with BRS when the scenario's `can.fd`):
/// answer the plant side's configuration handshake (waiting up to `connect_timeout` for it),
/// serve samples until SIGTERM / SIGINT, then print the closing counters line.
///
/// Errors (interface missing, permission, bus-off, a mismatched plant side) name the link and
/// what to do.
pub fn run(
    iface: &str,
    scenario: &ValidScenario,
    connect_timeout: Duration,
) -> Result<(), LinkError> {
    install_stop_handlers();
    let link = format!("can:{iface}");
    let port = SocketPort::open(iface, scenario.can.fd, None, &link)?;
    let fd = port.is_fd();
    let protocol = |error| LinkError::Protocol {
        link: link.clone(),
        error,
    };
    let sock = NbSocket { port, error: None };
    let mut node = CtlNode::new(scenario, sock).map_err(protocol)?;
    eprintln!(
        "maglev-ctl: on {link} ({}, K = {}): {READY_LINE}",
        if fd { "CAN FD + BRS" } else { "classic CAN" },
        node.config().k(),
    );
    let served = serve_handshake(&mut node, &link, connect_timeout).and_then(|()| serve(&mut node));
    eprintln!("{}", node.counters_line());
    served
}

/// Serve ticks until SIGTERM / SIGINT or a port error.
fn serve(node: &mut CtlNode<NbSocket>) -> Result<(), LinkError> {
    let mut open_since: Option<Instant> = None;
    while !STOP.load(Ordering::SeqCst) {
        // Wake at least every 50 ms to notice a stop request; at the deadline of an open tick.
        let wake = match open_since {
            Some(t) => t + TICK_EXPIRY,
            None => Instant::now() + Duration::from_millis(50),
        };
        node.port_mut().port.wait_readable_until(wake)?;
        node.poll();
        if node.tick_open() {
            let since = *open_since.get_or_insert_with(Instant::now);
            if since.elapsed() >= TICK_EXPIRY {
                node.expire();
                open_since = None;
            }
        } else {
            open_since = None;
        }
        if let Some(e) = node.port_mut().error.take() {
            return Err(e);
        }
    }
    Ok(())
}
