//! The frame type of host-sim's CAN buses, and the emulated bus nodes of the plant side: the K
//! magnet amplifiers and the two accelerometer nodes.
//!
//! On the real car each amplifier reports its magnet's gap h_k and coil current i_k (Eq. 2, Eq. 4)
//! and applies the coil voltage V_k commanded by the controller; the accelerometer nodes report
//! the car body's vertical acceleration at its midpoint and at the leading magnet; the LQR actuator takes the force g (Eq. 14). Here the
//! plant's [`SensorSample`] is turned into exactly those frames through the shared codec
//! (`maglev_shared::can`), and the controller's command frames are assembled back into a
//! [`CommandSample`]. The codec is not duplicated: every byte on the bus is the codec's.

use embedded_can::{Frame, Id};

use crate::canlog::FdFlags;
use maglev_scenario::{EstimatorForm, ValidScenario};
use maglev_shared::can::handshake::ConfigSet;
use maglev_shared::can::{
    self, AssembledCommand, BusMode, CommandAssembler, LinkCounters, MAX_SENSOR_FRAMES,
    ProtocolConfig,
};
use maglev_shared::{CommandSample, SensorSample};

/// The valid CAN FD payload lengths (ISO 11898-1:2015).
const FD_LENGTHS: [usize; 16] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64];

/// One CAN or CAN FD data frame as it travels on host-sim's buses (in-memory or SocketCAN).
///
/// `embedded_can::Frame::new` makes a classic frame for ≤ 8 bytes and an FD frame with BRS
/// above; a port in FD mode sends every frame as FD (see [`BusFrame::into_fd`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BusFrame {
    id: Id,
    len: u8,
    data: [u8; 64],
    fd: Option<FdFlags>,
}

impl BusFrame {
    /// A classic data frame (≤ 8 bytes).
    pub fn classic(id: impl Into<Id>, data: &[u8]) -> Option<Self> {
        if data.len() > 8 {
            return None;
        }
        let mut buf = [0u8; 64];
        buf.get_mut(..data.len())?.copy_from_slice(data);
        Some(Self {
            id: id.into(),
            len: data.len() as u8,
            data: buf,
            fd: None,
        })
    }

    /// A CAN FD frame (≤ 64 bytes, zero-padded up to the next valid FD length).
    pub fn fd(id: impl Into<Id>, data: &[u8], flags: FdFlags) -> Option<Self> {
        let len = FD_LENGTHS.iter().copied().find(|&l| l >= data.len())?;
        let mut buf = [0u8; 64];
        buf.get_mut(..data.len())?.copy_from_slice(data);
        Some(Self {
            id: id.into(),
            len: len as u8,
            data: buf,
            fd: Some(flags),
        })
    }

    /// The same frame as CAN FD with these flags (a classic frame keeps its bytes).
    pub fn into_fd(mut self, flags: FdFlags) -> Self {
        self.fd = Some(flags);
        self
    }

    /// `None` for classic CAN, the FD flags for CAN FD.
    pub fn fd_flags(&self) -> Option<FdFlags> {
        self.fd
    }

    /// Whether this is a CAN FD frame.
    pub fn is_fd(&self) -> bool {
        self.fd.is_some()
    }

    /// The payload, mutable (fault injection in tests: flip a byte to corrupt a frame).
    pub fn data_mut(&mut self) -> &mut [u8] {
        let n = self.len as usize;
        self.data.get_mut(..n).unwrap_or(&mut [])
    }

    /// The raw 11- or 29-bit identifier.
    pub fn raw_id(&self) -> u32 {
        match self.id {
            Id::Standard(s) => u32::from(s.as_raw()),
            Id::Extended(e) => e.as_raw(),
        }
    }
}

impl Frame for BusFrame {
    fn new(id: impl Into<Id>, data: &[u8]) -> Option<Self> {
        if data.len() <= 8 {
            Self::classic(id, data)
        } else {
            Self::fd(
                id,
                data,
                FdFlags {
                    brs: true,
                    esi: false,
                },
            )
        }
    }

    fn new_remote(_id: impl Into<Id>, _dlc: usize) -> Option<Self> {
        // The protocol has no remote frames; a codec asking for one gets `None`.
        None
    }

    fn is_extended(&self) -> bool {
        matches!(self.id, Id::Extended(_))
    }

    fn is_remote_frame(&self) -> bool {
        false
    }

    fn id(&self) -> Id {
        self.id
    }

    fn dlc(&self) -> usize {
        let len = self.len as usize;
        if len <= 8 {
            len
        } else {
            FD_LENGTHS.iter().position(|&l| l == len).unwrap_or(15)
        }
    }

    fn data(&self) -> &[u8] {
        self.data.get(..self.len as usize).unwrap_or(&[])
    }
}

/// A scenario the CAN protocol cannot carry.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "vehicle.magnet_positions_m: {magnets} magnets cannot be carried on the CAN protocol \
     (1..={} allowed)",
    maglev_shared::MAX_MAGNETS
)]
pub struct UnsupportedMagnetCount {
    /// The scenario's magnet count.
    pub magnets: usize,
}

/// The protocol configuration a scenario implies: FD or classic from `can.fd`, K from the
/// vehicle's magnet layout, the accelerometer node always present, and the simulation-only truth
/// frame exactly when the controller uses the plant's true state (`controller.estimator =
/// "ideal"`, the paper's assumption).
pub fn protocol_config(scenario: &ValidScenario) -> Result<ProtocolConfig, UnsupportedMagnetCount> {
    let mode = if scenario.can.fd {
        BusMode::Fd
    } else {
        BusMode::Classic
    };
    let k = scenario.magnet_count();
    let sim_truth = scenario.controller.estimator == EstimatorForm::Ideal;
    ProtocolConfig::new(mode, k, true, sim_truth).ok_or(UnsupportedMagnetCount { magnets: k })
}

/// What the plant side and a controller built from `scenario` must agree on before the first
/// tick (`maglev_shared::can::handshake`): its `ControllerParams` and protocol configuration.
pub fn config_set(scenario: &ValidScenario) -> Result<ConfigSet, UnsupportedMagnetCount> {
    let cfg = protocol_config(scenario)?;
    Ok(ConfigSet::new(
        &maglev_scenario::controller_params(scenario),
        &cfg,
    ))
}

/// The shared encoder refused a sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("encoding the sensor frames of tick {tick}: {error}")]
pub struct EncodeFailed {
    /// The sample's tick.
    pub tick: u32,
    /// The encoder's error.
    pub error: can::EncodeError,
}

/// The plant side of the bus: the K magnet amplifiers, the accelerometer node and (simulation
/// only) the truth node, as one emulated set of nodes.
///
/// [`Amplifiers::encode`] turns the plant's [`SensorSample`] into the tick's frames with the
/// shared codec (`maglev_shared::can::encode_sensor_sample`); [`Amplifiers::push`] feeds every
/// frame seen on the bus to the shared `CommandAssembler`, which rebuilds the controller's
/// [`CommandSample`] (Eqs. 4–5 voltages, Eq. 14 force) and counts lost / repeated / stale /
/// corrupt command frames.
pub struct Amplifiers {
    cfg: ProtocolConfig,
    assembler: CommandAssembler,
    /// Frames encoded so far.
    pub frames_encoded: u64,
    /// Values saturated to their range by the encoder so far.
    pub values_saturated: u64,
    /// Values sent as the invalid (NaN) marker so far.
    pub values_non_finite: u64,
}

impl Amplifiers {
    /// Nodes for this protocol configuration.
    pub fn new(cfg: ProtocolConfig) -> Self {
        Self {
            cfg,
            assembler: CommandAssembler::new(cfg),
            frames_encoded: 0,
            values_saturated: 0,
            values_non_finite: 0,
        }
    }

    /// The protocol configuration.
    pub fn config(&self) -> &ProtocolConfig {
        &self.cfg
    }

    /// The frames the nodes send for the plant's sample of tick `sample.tick`, in sending order
    /// (in FD mode every frame goes out as FD with BRS).
    pub fn encode(
        &mut self,
        sample: &SensorSample,
    ) -> Result<heapless::Vec<BusFrame, MAX_SENSOR_FRAMES>, EncodeFailed> {
        let mut out: heapless::Vec<BusFrame, MAX_SENSOR_FRAMES> = heapless::Vec::new();
        let rep = can::encode_sensor_sample(&self.cfg, sample, &mut out).map_err(|error| {
            EncodeFailed {
                tick: sample.tick,
                error,
            }
        })?;
        if self.cfg.mode == BusMode::Fd {
            for f in out.iter_mut() {
                *f = f.clone().into_fd(FdFlags {
                    brs: true,
                    esi: false,
                });
            }
        }
        self.frames_encoded += u64::from(rep.frames);
        self.values_saturated += u64::from(rep.saturated);
        self.values_non_finite += u64::from(rep.non_finite);
        Ok(out)
    }

    /// Feed one frame seen on the bus (sensor-direction frames are counted as foreign).
    pub fn push<F: Frame>(&mut self, frame: &F) {
        self.assembler.push(frame);
    }

    /// The oldest complete command, if any.
    pub fn pop_ready(&mut self) -> Option<AssembledCommand> {
        self.assembler.pop_ready()
    }

    /// Close the tick being assembled (its deadline passed) and return it, degraded.
    pub fn expire(&mut self) -> AssembledCommand {
        self.assembler.expire()
    }

    /// The tick the command assembler is waiting for.
    pub fn current_tick(&self) -> u32 {
        self.assembler.current_tick()
    }

    /// The command assembler's counters.
    pub fn counters(&self) -> &LinkCounters {
        self.assembler.counters()
    }
}

/// The command a link hands the runner: the assembled sample with the layout version and
/// magnet count filled in (they are not on the wire).
pub fn command_of(cmd: &AssembledCommand, magnet_count: usize) -> CommandSample {
    let mut c = cmd.sample;
    c.version = maglev_shared::SAMPLE_VERSION;
    c.magnet_count = magnet_count as u32;
    c
}

#[cfg(test)]
mod frame_tests {
    use super::*;
    use embedded_can::StandardId;

    #[test]
    fn fd_lengths_pad_to_valid_dlc() {
        let id = StandardId::ZERO;
        let f = BusFrame::fd(id, &[1u8; 9], FdFlags::default());
        let f = f.as_ref().map(|f| (f.data().len(), f.dlc()));
        assert_eq!(f, Some((12, 9)));
        let f = BusFrame::fd(id, &[1u8; 49], FdFlags::default()).map(|f| (f.data().len(), f.dlc()));
        assert_eq!(f, Some((64, 15)));
        assert!(BusFrame::fd(id, &[0u8; 65], FdFlags::default()).is_none());
        assert!(BusFrame::classic(id, &[0u8; 9]).is_none());
        let c = BusFrame::new(id, &[7u8; 8]);
        assert_eq!(c.as_ref().map(|c| c.is_fd()), Some(false));
        let d = BusFrame::new(id, &[7u8; 20]);
        assert_eq!(
            d.as_ref().and_then(|d| d.fd_flags()).map(|f| f.brs),
            Some(true)
        );
    }
}
