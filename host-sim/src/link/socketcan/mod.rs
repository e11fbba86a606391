//! The `can:<iface>` link: host-sim emulates the K magnet amplifiers and the accelerometer node
//! on a real SocketCAN interface (vcan on a desktop or in the CI guest, `can0` on the rig), and a
//! `maglev-ctl --link can:<iface>` process on the other end runs the firmware's `can_node`.
//!
//! [`SocketPort`] (`port.rs`) is the one SocketCAN endpoint both sides use; this file is the
//! plant side's link around it: spawning `maglev-ctl`, the handshake, the tick exchange and
//! live parameter changes.
//!
//! Every failure is a [`LinkError`] that names the link and what to do: interface missing, no
//! AF_CAN in the kernel, permission denied, interface down, bus-off, a classic-only interface
//! asked for FD, and a controller that sends no command within the peer timeout.

use std::path::Path;
use std::time::{Duration, Instant};

use maglev_scenario::ValidScenario;
use maglev_shared::{CommandSample, SensorSample};

use maglev_shared::can::handshake;

use super::can_handshake::{self, HandshakePort};
use super::{ControllerLink, LinkError, LinkStats};
use crate::amplifier::{Amplifiers, BusFrame};
use crate::ctl::process::{CtlArgs, CtlLink, CtlProcess, CtlSpawn};

mod port;
pub use port::{SocketPort, explain_io};

/// How long host-sim waits for the first command after the controller process started (it has
/// to load the scenario and open its socket) [s].
const CONNECT_TIMEOUT: Duration = Duration::from_secs(20);

/// Interval of re-sending the first tick's frames while no controller has answered yet.
const CONNECT_RESEND: Duration = Duration::from_millis(200);

/// The `can:<iface>` link: emulated amplifiers on a SocketCAN interface (see the module doc).
/// Its [`LinkStats`] frame counters are the amplifier side's (command frames); the controller
/// process counts the sensor frames and prints them when it stops (`maglev-ctl: can counters`).
pub struct SocketCanLink {
    name: String,
    port: SocketPort,
    amps: Amplifiers,
    k: usize,
    child: Option<CtlProcess>,
    opened_at: Instant,
    answered: bool,
    last_frames: Vec<BusFrame>,
    accepted_at_answer: u32,
    stats: LinkStats,
    /// Commands closed as degraded by the amplifiers (a frame of the tick missing at the
    /// deadline; the missing voltages are the last good ones).
    pub degraded_commands: u64,
    /// How the controller was started (None: external).
    restart: Option<CtlSpawn>,
    /// Live parameter changes in flight (`--live-params`).
    params: super::can_params::ParamSender,
}

impl HandshakePort for SocketCanLink {
    fn send(&mut self, frame: &BusFrame) -> Result<(), LinkError> {
        self.port.transmit(frame)
    }

    fn recv_until(&mut self, deadline: Instant) -> Result<Option<BusFrame>, LinkError> {
        self.port.receive_until(Some(deadline))
    }

    fn check_peer(&mut self) -> Result<(), LinkError> {
        match self.child_exit() {
            Some(why) => Err(self.dead(why)),
            None => Ok(()),
        }
    }
}

/// Open the `can:<iface>` link. Unless `spawn_controller` is false, start
/// `maglev-ctl --link can:<iface>` through the one controller lifecycle ([`CtlProcess`]: the
/// scenario as loaded is handed over, the process is ready once its socket is open). Then the
/// configuration handshake (a mismatched controller is [`LinkError::ConfigMismatch`], before
/// any tick). `scenario_path` names the original in messages; `can_log`: candump -L log of
/// every frame host-sim sends and receives.
pub fn open(
    iface: &str,
    scenario_path: &Path,
    scenario: &ValidScenario,
    can_log: Option<&Path>,
    spawn_controller: bool,
) -> Result<Box<dyn ControllerLink>, LinkError> {
    let name = format!("can:{iface}");
    let protocol = |error| LinkError::Protocol {
        link: name.clone(),
        error,
    };
    let cfg = crate::amplifier::protocol_config(scenario).map_err(protocol)?;
    let own = crate::amplifier::config_set(scenario).map_err(protocol)?;
    let port = SocketPort::open(iface, scenario.can.fd, can_log, &name)?;
    let mut link = SocketCanLink {
        name: name.clone(),
        port,
        amps: Amplifiers::new(cfg),
        k: cfg.k(),
        child: None,
        opened_at: Instant::now(),
        answered: false,
        last_frames: Vec::new(),
        accepted_at_answer: 0,
        stats: LinkStats::default(),
        degraded_commands: 0,
        restart: None,
        params: super::can_params::ParamSender::new(&name, own, scenario.can.fd),
    };
    if spawn_controller {
        let spec = CtlSpawn {
            exe: None,
            scenario: scenario.clone(),
            args: CtlArgs::new(CtlLink::Can(iface.to_string()), scenario_path.to_path_buf()),
        };
        link.restart = Some(spec);
        link.spawn_child()?;
    }
    link.agree(&own)?;
    Ok(Box::new(link))
}

impl SocketCanLink {
    /// Start the controller process of `self.restart` and wait for its ready line (keeps the
    /// controller's start-up out of the first tick: a realtime run's clock starts after).
    fn spawn_child(&mut self) -> Result<(), LinkError> {
        let Some(spec) = &self.restart else {
            return Ok(());
        };
        let process = |error| LinkError::Process {
            link: self.name.clone(),
            error,
        };
        let mut child = CtlProcess::spawn(spec).map_err(process)?;
        let ready = child.wait_ready(CONNECT_TIMEOUT).map_err(process);
        self.child = Some(child);
        ready
    }

    /// The configuration handshake; the tick stream starts afresh after it.
    fn agree(&mut self, own: &maglev_shared::can::handshake::ConfigSet) -> Result<(), LinkError> {
        let hint = format!(
            "is `maglev-ctl --link {}` running on the same interface (can.fd = {})?",
            self.name,
            self.port.is_fd()
        );
        let name = self.name.clone();
        can_handshake::plant_side(self, own, &name, CONNECT_TIMEOUT, &hint)?;
        self.opened_at = Instant::now();
        self.answered = false;
        Ok(())
    }

    fn dead(&self, detail: impl Into<String>) -> LinkError {
        LinkError::PeerDead {
            link: self.name.clone(),
            detail: detail.into(),
        }
    }

    /// If the controller process this link started has exited, why.
    fn child_exit(&mut self) -> Option<String> {
        let status = self.child.as_mut()?.exited()?;
        Some(format!(
            "maglev-ctl exited ({status}); see its message above"
        ))
    }

    fn update_stats(&mut self) {
        let a = self.amps.counters();
        self.stats.lost = u64::from(a.lost);
        self.stats.repeated = u64::from(a.repeated);
        self.stats.stale = u64::from(a.stale);
        self.stats.corrupt = u64::from(a.corrupt());
    }

    fn take_answer(&mut self, tick: u32) -> Option<CommandSample> {
        let mut answer = None;
        while let Some(c) = self.amps.pop_ready() {
            if c.sample.tick == tick {
                answer = Some(crate::amplifier::command_of(&c, self.k));
            } else {
                self.stats.commands_late += 1;
            }
        }
        if answer.is_some() {
            self.accepted_at_answer = self.amps.counters().accepted;
        }
        answer
    }

    /// The live-parameter frames of tick `tick`, before its sensor frames.
    #[cold]
    fn send_param_frames(&mut self, tick: u32) -> Result<(), LinkError> {
        let mut out = Vec::new();
        self.params.frames_for(u64::from(tick), &mut out);
        for f in &out {
            self.port.transmit(f)?;
        }
        Ok(())
    }

    /// The process lifecycle's stop: SIGTERM at once (there is no stop message on the bus).
    fn stop_child(&mut self) -> Result<(), LinkError> {
        match self.child.take() {
            Some(mut p) => p.stop(Duration::ZERO).map_err(|error| LinkError::Process {
                link: self.name.clone(),
                error,
            }),
            None => Ok(()),
        }
    }
}

impl ControllerLink for SocketCanLink {
    fn name(&self) -> &str {
        &self.name
    }

    fn send(&mut self, sample: &SensorSample) -> Result<(), LinkError> {
        let frames = self
            .amps
            .encode(sample)
            .map_err(|error| LinkError::Encode {
                link: self.name.clone(),
                error,
            })?;
        if self.params.busy() {
            self.send_param_frames(sample.tick)?;
        }
        for f in frames.iter() {
            self.port.transmit(f)?;
        }
        self.last_frames.clear();
        self.last_frames.extend(frames.iter().cloned());
        self.stats.samples_sent += 1;
        Ok(())
    }

    fn receive(
        &mut self,
        tick: u32,
        deadline: Instant,
    ) -> Result<Option<CommandSample>, LinkError> {
        // Until the controller first answers, wait up to the connect timeout and re-send.
        let connecting = !self.answered;
        let deadline = if connecting {
            deadline.max(self.opened_at + CONNECT_TIMEOUT)
        } else {
            deadline
        };
        let mut next_resend = Instant::now() + CONNECT_RESEND;
        loop {
            // Everything already queued first, so a process descheduled past its deadline
            // still finds an answer that did arrive.
            while let Some(f) = self.port.receive_until(None)? {
                // A repeated handshake answer is no command frame, nor is a live parameter
                // change's acknowledgement.
                if handshake::is_handshake(&f)
                    || (self.params.busy() && self.params.on_frame(&f)?)
                {
                    continue;
                }
                self.amps.push(&f);
            }
            if let Some(c) = self.take_answer(tick) {
                if self.params.busy() {
                    self.params.check(u64::from(tick))?;
                }
                self.answered = true;
                self.stats.commands_received += 1;
                self.update_stats();
                return Ok(Some(c));
            }
            let now = Instant::now();
            if now >= deadline {
                break;
            }
            let wait_until = if connecting {
                deadline.min(next_resend)
            } else {
                deadline
            };
            self.port.wait_readable_until(wait_until)?;
            if connecting && Instant::now() >= next_resend {
                if let Some(why) = self.child_exit() {
                    return Err(self.dead(why));
                }
                let frames = self.last_frames.clone();
                for f in &frames {
                    self.port.transmit(f)?;
                }
                next_resend = Instant::now() + CONNECT_RESEND;
            }
        }
        self.update_stats();
        if let Some(why) = self.child_exit() {
            return Err(self.dead(why));
        }
        if connecting {
            return Err(self.dead(format!(
                "no command within {} s of start; is `maglev-ctl --link {}` running on the same \
                 interface and bus mode (can.fd = {})?",
                CONNECT_TIMEOUT.as_secs(),
                self.name,
                self.port.is_fd()
            )));
        }
        // Frames of this tick arrived but not all of them: the amplifiers close the tick and
        // hold the last good voltages for the missing ones.
        if self.amps.counters().accepted != self.accepted_at_answer
            && self.amps.current_tick() == tick
        {
            let c = self.amps.expire();
            self.accepted_at_answer = self.amps.counters().accepted;
            self.degraded_commands += 1;
            self.stats.commands_received += 1;
            self.update_stats();
            return Ok(Some(crate::amplifier::command_of(&c, self.k)));
        }
        Ok(None)
    }

    fn stats(&self) -> LinkStats {
        self.stats
    }

    /// SIGKILL to the `maglev-ctl` this link started (a crash: it just stops answering).
    fn kill_controller(&mut self) -> Result<(), LinkError> {
        super::kill_spawned(self.child.as_mut(), &self.name)
    }

    /// Incomplete over SocketCAN: a new `maglev-ctl` spawned here agrees on the handshake,
    /// but in the vcan guest its first command never arrived (20 s); not diagnosed yet
    /// (docs/fault-matrix.md). Until it is, a restart is refused with a clear error.
    fn restart_controller(&mut self) -> Result<(), LinkError> {
        Err(LinkError::Unsupported {
            link: self.name.clone(),
            what: "restarting the controller (incomplete over SocketCAN, see docs/fault-matrix.md)",
        })
    }

    /// The change travels as a CAN transfer (`can_params::ParamSender`, as on can-loopback):
    /// `maglev-ctl`'s firmware node applies it at the tick returned.
    fn apply_params(
        &mut self,
        change: &crate::live::params::ParamChange,
        tick: u64,
    ) -> Result<u64, LinkError> {
        Ok(self.params.plan(&change.params, tick))
    }

    fn shutdown(&mut self) -> Result<(), LinkError> {
        let stopped = self.stop_child();
        let logged = self.port.flush_log().map_err(|error| LinkError::CanLog {
            link: self.name.clone(),
            error,
        });
        stopped.and(logged)
    }
}

impl Drop for SocketCanLink {
    fn drop(&mut self) {
        let _ = self.stop_child();
    }
}
