//! Links carry samples between the runner (plant side) and a controller. The runner is written
//! once against [`ControllerLink`]; each transport implements it.

use std::time::Instant;

use maglev_shared::{CommandSample, SensorSample};

/// A link failure: names the link and what to do.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The peer process is gone or silent past the liveness timeout.
    #[error(
        "link {link}: controller peer is dead or silent ({detail}); restart it or check its log"
    )]
    PeerDead {
        /// Link name.
        link: String,
        /// What was observed.
        detail: String,
    },
    /// The controller's configuration differs from the plant side's (the handshake before the
    /// first tick, `maglev_shared::can::handshake`).
    #[error(
        "link {link}: the controller's configuration differs from the plant's: {mismatch}; \
         start maglev-ctl with the runner's scenario and --set overrides"
    )]
    ConfigMismatch {
        /// Link name.
        link: String,
        /// The first differing item.
        mismatch: maglev_shared::can::handshake::Mismatch,
    },
    /// Starting, stopping or watching the controller process failed.
    #[error("link {link}: {error}")]
    Process {
        /// Link name.
        link: String,
        /// What failed.
        error: crate::ctl::process::CtlProcessError,
    },
    /// An iceoryx2 call failed.
    #[error("link {link}: {error}")]
    Iceoryx {
        /// Link name.
        link: String,
        /// The call and iceoryx2's error.
        error: crate::link::iceoryx::IoxError,
    },
    /// The scenario cannot be carried by the CAN protocol.
    #[error("link {link}: {error}")]
    Protocol {
        /// Link name.
        link: String,
        /// Why.
        error: crate::amplifier::UnsupportedMagnetCount,
    },
    /// The shared encoder refused a sample.
    #[error("link {link}: {error}")]
    Encode {
        /// Link name.
        link: String,
        /// The tick and the encoder's error.
        error: crate::amplifier::EncodeFailed,
    },
    /// The `--can-log` cannot be written.
    #[error("link {link}: {error}")]
    CanLog {
        /// Link name.
        link: String,
        /// The file and the OS error.
        error: crate::canlog::CanLogError,
    },
    /// A live parameter change did not take: the controller rejected it or acknowledged
    /// another configuration or tick than the one sent.
    #[error("link {link}: live parameter change for tick {tick}: {detail}")]
    ParamChange {
        /// Link name.
        link: String,
        /// The tick the change was to apply at.
        tick: u64,
        /// What the controller answered.
        detail: String,
    },
    /// The link cannot do what a fault asks of it (e.g. restart an external controller).
    #[error("link {link}: {what} is not supported on this link")]
    Unsupported {
        /// Link name.
        link: String,
        /// What was asked.
        what: &'static str,
    },
    /// Setting up or using the transport failed.
    #[error("link {link}: {detail}")]
    Transport {
        /// Link name.
        link: String,
        /// What failed and what to do.
        detail: String,
    },
}

/// Counters every link keeps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct LinkStats {
    /// Samples sent.
    pub samples_sent: u64,
    /// Commands received that answered the expected tick.
    pub commands_received: u64,
    /// Commands that arrived after their deadline or answered an old tick.
    pub commands_late: u64,
    /// Frames or samples lost (sequence gaps).
    pub lost: u64,
    /// Frames or samples repeated.
    pub repeated: u64,
    /// Frames with a stale sequence counter.
    pub stale: u64,
    /// Frames rejected for a bad checksum or layout.
    pub corrupt: u64,
    /// Ticks the bus was in an error state (bus-off) as the CAN controller reports it.
    pub bus_errors: u64,
    /// Times the plant side found its controller dead (a `controller_restart` fault).
    pub peer_deaths: u64,
    /// Controllers started again after a death (handshake agreed again).
    pub controller_restarts: u64,
}

/// One way of reaching a controller.
pub trait ControllerLink {
    /// The link's name as given on the command line (`inproc`, `iceoryx2`, `can:vcan0`, …).
    fn name(&self) -> &str;
    /// Deliver the sample of this tick to the controller.
    fn send(&mut self, sample: &SensorSample) -> Result<(), LinkError>;
    /// Wait until `deadline` for the command answering `tick`. `Ok(None)`: nothing in time.
    fn receive(&mut self, tick: u32, deadline: Instant)
    -> Result<Option<CommandSample>, LinkError>;
    /// Counters so far.
    fn stats(&self) -> LinkStats;
    /// Give the controller a new configuration from tick `tick` on (a live parameter change,
    /// `--live-params`), asked before that tick's sample is sent. Returns the tick from which
    /// the controller runs it — `tick` where the change travels with the sample (inproc,
    /// iceoryx2), a later announced tick where it needs several ticks on the wire (CAN,
    /// `maglev_shared::can::param_change`). Links that cannot carry one refuse.
    fn apply_params(
        &mut self,
        _change: &crate::live::params::ParamChange,
        _tick: u64,
    ) -> Result<u64, LinkError> {
        Err(LinkError::Unsupported {
            link: self.name().to_string(),
            what: "live parameter changes (--live-params)",
        })
    }
    /// Kill the controller (a `controller_restart` fault): from now on it answers nothing
    /// until [`ControllerLink::restart_controller`]; the plant side finds out as it would
    /// find out about a crash (an error from [`ControllerLink::send`]/`receive`, or missing
    /// commands).
    fn kill_controller(&mut self) -> Result<(), LinkError> {
        Err(LinkError::Unsupported {
            link: self.name().to_string(),
            what: "killing the controller",
        })
    }
    /// Start a fresh controller in place of a killed one and agree on the configuration
    /// again (the handshake) before the next tick.
    fn restart_controller(&mut self) -> Result<(), LinkError> {
        Err(LinkError::Unsupported {
            link: self.name().to_string(),
            what: "restarting the controller",
        })
    }
    /// Stop the peer (if this link started it) and release resources.
    fn shutdown(&mut self) -> Result<(), LinkError> {
        Ok(())
    }
}

/// SIGKILL to the controller process a link spawned (a `controller_restart` fault); an
/// external controller (`--external-controller`) is not this process's to kill.
pub(crate) fn kill_spawned(
    child: Option<&mut crate::ctl::process::CtlProcess>,
    link: &str,
) -> Result<(), LinkError> {
    match child {
        Some(p) => p.kill().map_err(|error| LinkError::Process {
            link: link.to_string(),
            error,
        }),
        None => Err(LinkError::Unsupported {
            link: link.to_string(),
            what: "killing an external controller (--external-controller)",
        }),
    }
}

pub mod can_handshake;
pub mod can_loopback;
pub mod can_params;
pub mod iceoryx;
pub mod inproc;
pub mod socketcan;
