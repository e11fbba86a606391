//! The CAN / CAN FD wire protocol between the onboard controller and the K magnet amplifiers
//! plus the accelerometer node (issue 2; the full description with tables is
//! `docs/can-protocol.md`, the machine-readable one `hil-configs/maglev.dbc`).
//!
//! * [`frames`] — identifiers, payload layouts, typed messages, [`frames::decode`].
//! * [`scaling`] — fixed-point scaling, ranges, saturation, the NaN marker.
//! * [`crc`] — the CRC-8 SAE J1850 end-to-end checksum in byte 0 of every frame.
//! * [`assembler`] — collect one tick's frames into a [`crate::SensorSample`] (controller side)
//!   or a [`crate::CommandSample`] (amplifier side), counting lost, repeated, stale and corrupt
//!   frames.
//! * [`busload`] — worst-case bus load at 1 kHz.
//! * [`layout`] — every frame's identifier, length and signals as data (the DBC files are
//!   generated from it: `host-sim dbc`).
//!
//! Everything goes through [`embedded_can::Frame`], so the same code serves `socketcan` frames
//! on Linux and an MCU's CAN peripheral. No heap, no panics: constructors and decoders return
//! `Option` / `Result`.

pub mod assembler;
pub mod busload;
pub mod crc;
pub mod frames;
pub mod handshake;
pub mod layout;
pub mod param_change;
pub mod queue;
pub mod scaling;

pub use assembler::{AssembledCommand, CommandAssembler, LinkCounters, SensorAssembler};
pub use frames::{DecodeError, Decoded, EncodeError, Encoded, FrameKind, Message, decode};

use core::mem::MaybeUninit;

use embedded_can::{ExtendedId, Frame, Id, StandardId};
use heapless::Vec;

use crate::status::sensor;
use crate::{CommandSample, MAX_MAGNETS, SensorSample};
use frames::{
    Accel, CommandStatus, CommandVoltages, FdCommand, FdSensor, MagnetSensor, STATUS_WIRE_MASK,
    SimTruth,
};

/// Which CAN flavour the bus runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BusMode {
    /// Classic CAN, ≤ 8-byte frames: one frame per amplifier, packed command frames.
    Classic,
    /// CAN FD (bit-rate switch), ≤ 64-byte frames: one frame per tick per direction
    /// (plus the simulation-only truth frame).
    Fd,
}

/// What is on the bus: mode, number of magnets and which optional nodes send.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ProtocolConfig {
    /// Classic or FD.
    pub mode: BusMode,
    /// Number of magnets K (1..=[`MAX_MAGNETS`]).
    pub magnet_count: u8,
    /// An accelerometer frame and a front accelerometer frame are expected every tick (classic
    /// mode, two accelerometer nodes; in FD mode both readings are part of the sensor frame).
    pub accel_node: bool,
    /// The simulation-only truth frame is expected every tick.
    pub sim_truth: bool,
}

/// Most frames one tick sends towards the controller (K classic + two accelerometers + truth).
pub const MAX_SENSOR_FRAMES: usize = MAX_MAGNETS + 3;
/// Most frames one tick sends towards the amplifiers (status + voltage groups).
pub const MAX_COMMAND_FRAMES: usize = 1 + frames::MAX_VOLTAGE_FRAMES;

impl ProtocolConfig {
    /// A configuration; None unless 1 ≤ `magnet_count` ≤ [`MAX_MAGNETS`].
    pub fn new(
        mode: BusMode,
        magnet_count: usize,
        accel_node: bool,
        sim_truth: bool,
    ) -> Option<Self> {
        (1..=MAX_MAGNETS).contains(&magnet_count).then_some(Self {
            mode,
            magnet_count: magnet_count as u8,
            accel_node,
            sim_truth,
        })
    }

    /// K as usize, clamped to 1..=[`MAX_MAGNETS`].
    pub fn k(&self) -> usize {
        (self.magnet_count as usize).clamp(1, MAX_MAGNETS)
    }

    /// Payload lengths of one tick's sensor-direction frames, in sending order.
    pub fn sensor_frame_lengths(&self) -> Vec<usize, MAX_SENSOR_FRAMES> {
        let mut v = Vec::new();
        match self.mode {
            BusMode::Classic => {
                for _ in 0..self.k() {
                    let _ = v.push(frames::LEN_MAGNET_SENSOR);
                }
                if self.accel_node {
                    let _ = v.push(frames::LEN_ACCEL);
                    let _ = v.push(frames::LEN_ACCEL);
                }
            }
            BusMode::Fd => {
                let _ = v.push(frames::fd_sensor_len(self.k()).unwrap_or(64));
            }
        }
        if self.sim_truth {
            let _ = v.push(frames::LEN_SIM_TRUTH);
        }
        v
    }

    /// Payload lengths of one tick's command-direction frames, in sending order.
    pub fn command_frame_lengths(&self) -> Vec<usize, MAX_COMMAND_FRAMES> {
        let mut v = Vec::new();
        match self.mode {
            BusMode::Classic => {
                let _ = v.push(frames::LEN_COMMAND_STATUS);
                for j in 0..frames::MAX_VOLTAGE_FRAMES {
                    if let Some(n) = frames::voltage_frame_len(j, self.k()) {
                        let _ = v.push(n);
                    }
                }
            }
            BusMode::Fd => {
                let _ = v.push(frames::fd_command_len(self.k()).unwrap_or(64));
            }
        }
        v
    }
}

/// Totals over all frames of one sample.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EncodeReport {
    /// Frames produced.
    pub frames: u8,
    /// Signals saturated to a range limit.
    pub saturated: u8,
    /// Signals sent as the invalid (NaN) marker.
    pub non_finite: u8,
}

impl EncodeReport {
    fn add<F>(&mut self, e: &Encoded<F>) {
        self.frames += 1;
        self.saturated += e.saturated;
        self.non_finite += e.non_finite;
    }
}

fn push<F: Frame, const N: usize>(
    out: &mut Vec<F, N>,
    rep: &mut EncodeReport,
    e: Encoded<F>,
) -> Result<(), EncodeError> {
    rep.add(&e);
    out.push(e.frame).map_err(|f| EncodeError::FrameRejected {
        id: match f.id() {
            Id::Standard(s) => s.as_raw(),
            Id::Extended(_) => 0,
        },
        len: f.data().len(),
    })
}

/// Encode one tick's sensor-direction frames (the amplifiers' / accelerometer's / simulator's
/// side) for `sample`, tick `sample.tick`, into `out` (cleared first). The truth frame is sent
/// whenever `cfg.sim_truth` (NaN values when the sample lacks [`sensor::TRUTH_VALID`]); the
/// accelerometer's valid flag follows [`sensor::ACCEL_VALID`], the front one's
/// [`sensor::ACCEL_FRONT_VALID`].
pub fn encode_sensor_sample<F: Frame>(
    cfg: &ProtocolConfig,
    sample: &SensorSample,
    out: &mut Vec<F, MAX_SENSOR_FRAMES>,
) -> Result<EncodeReport, EncodeError> {
    out.clear();
    let mut rep = EncodeReport::default();
    let k = cfg.k();
    let tick = sample.tick;
    let accel_valid = sample.status & sensor::ACCEL_VALID != 0;
    let front_valid = sample.status & sensor::ACCEL_FRONT_VALID != 0;
    match cfg.mode {
        BusMode::Classic => {
            let magnets = sample.gap_m.iter().zip(sample.current_a.iter());
            for (i, (g, c)) in magnets.enumerate().take(k) {
                let m = MagnetSensor::new(i, *g, *c).ok_or(EncodeError::BadMagnet { value: i })?;
                push(out, &mut rep, m.encode(tick)?)?;
            }
            if cfg.accel_node {
                push(
                    out,
                    &mut rep,
                    Accel::new(sample.accel_mps2, accel_valid).encode(tick)?,
                )?;
                push(
                    out,
                    &mut rep,
                    Accel::new(sample.accel_front_mps2, front_valid).encode_front(tick)?,
                )?;
            }
        }
        BusMode::Fd => {
            let f = FdSensor::new(
                k,
                sample.gap_m,
                sample.current_a,
                sample.accel_mps2,
                accel_valid,
            )
            .ok_or(EncodeError::BadMagnet { value: k })?
            .with_front(sample.accel_front_mps2, front_valid);
            push(out, &mut rep, f.encode(tick)?)?;
        }
    }
    if cfg.sim_truth {
        // Always sent when configured, so the tick completes; without TRUTH_VALID it carries
        // the Invalid marker and the receiver leaves TRUTH_VALID clear.
        let valid = sample.status & sensor::TRUTH_VALID != 0;
        let t = SimTruth {
            disp_m: if valid { sample.truth_disp_m } else { f32::NAN },
            vel_mps: if valid {
                sample.truth_vel_mps
            } else {
                f32::NAN
            },
        };
        push(out, &mut rep, t.encode(tick)?)?;
    }
    Ok(rep)
}

/// Encode one tick's command-direction frames (the controller's side) for `cmd`, tick
/// `cmd.tick`, into `out` (cleared first). Status bits above 14 are not carried.
pub fn encode_command_sample<F: Frame>(
    cfg: &ProtocolConfig,
    cmd: &CommandSample,
    out: &mut Vec<F, MAX_COMMAND_FRAMES>,
) -> Result<EncodeReport, EncodeError> {
    out.clear();
    // At most MAX_COMMAND_FRAMES frames come out, so the push cannot fail; a failure would
    // only drop a frame (no panic).
    encode_command_with(cfg, cmd, |f| {
        let _ = out.push(f);
    })
}

/// [`encode_command_sample`] handing each frame, in bus order, to `sink` instead of collecting
/// them (the MCU's node transmits or queues them directly: no intermediate copy). Every frame is
/// built before the first is handed over, so on an error `sink` is never called.
#[inline]
pub fn encode_command_with<F: Frame>(
    cfg: &ProtocolConfig,
    cmd: &CommandSample,
    mut sink: impl FnMut(F),
) -> Result<EncodeReport, EncodeError> {
    let mut rep = EncodeReport::default();
    let k = cfg.k();
    let tick = cmd.tick;
    let status = (cmd.status & STATUS_WIRE_MASK) as u16;
    match cfg.mode {
        BusMode::Classic => {
            let mut groups: Vec<Encoded<F>, { frames::MAX_VOLTAGE_FRAMES }> = Vec::new();
            let mut sat = false;
            for j in 0..frames::MAX_VOLTAGE_FRAMES {
                if let Some(g) = CommandVoltages::new(j, k, &cmd.voltage_v) {
                    let e = g.encode(tick)?;
                    sat |= e.saturated > 0;
                    let _ = groups.push(e);
                }
            }
            let s = CommandStatus {
                lqr_force_n: cmd.lqr_force_n,
                status,
            };
            let e = s.encode(tick, sat)?;
            rep.add(&e);
            sink(e.frame);
            for g in groups {
                rep.add(&g);
                sink(g.frame);
            }
        }
        BusMode::Fd => {
            let f = FdCommand::new(k, cmd.voltage_v, cmd.lqr_force_n, status)
                .ok_or(EncodeError::BadMagnet { value: k })?;
            let e = f.encode(tick)?;
            rep.add(&e);
            sink(e.frame);
        }
    }
    Ok(rep)
}

/// A plain, heap-free CAN / CAN FD frame (standard or extended id, ≤ 64 data bytes) implementing
/// [`embedded_can::Frame`], for tests, in-process loopback links and logs.
///
/// Stored without a niche (raw identifier + flag bytes, payload word-aligned): the
/// `embedded_can` receive path moves a frame by value inside a `Result`, which with a niche in
/// the frame (the `Id` tag, a `bool`) would keep its error in the frame's first bytes and turn
/// the move into a misaligned byte-wise copy; without one it is one aligned block copy.
///
/// Only the first `len` bytes of the buffer are ever written or read: building a frame does not
/// clear the other 64 − len (a 64-byte clear per frame had been ~75 instructions of the MCU's
/// control tick). Equality is over identifier, flags and [`Frame::data`].
#[derive(Clone, Copy)]
#[repr(C, align(4))]
pub struct RawFrame {
    /// The payload in its first `len` bytes (the rest is never read).
    data: [MaybeUninit<u8>; 64],
    /// Raw identifier (11 or 29 bits, by `extended`).
    id_raw: u32,
    /// 1: extended (29-bit) identifier.
    extended: u8,
    /// 1: remote frame.
    remote: u8,
    /// Payload length \[bytes\] (≤ 64; 0 for a remote frame, which carries no data).
    len: u8,
    /// The DLC a remote frame requests (0 for a data frame).
    remote_dlc: u8,
}

impl core::fmt::Debug for RawFrame {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("RawFrame")
            .field("id", &self.id())
            .field("len", &self.len)
            .field("remote", &(self.remote != 0))
            .field("remote_dlc", &self.remote_dlc)
            .field("data", &self.data())
            .finish()
    }
}

impl PartialEq for RawFrame {
    fn eq(&self, other: &Self) -> bool {
        (self.id_raw, self.extended, self.remote, self.remote_dlc)
            == (other.id_raw, other.extended, other.remote, other.remote_dlc)
            && self.data() == other.data()
    }
}

impl Eq for RawFrame {}

/// `(raw, extended)` of an identifier.
#[inline]
fn id_parts(id: Id) -> (u32, u8) {
    match id {
        Id::Standard(s) => (u32::from(s.as_raw()), 0),
        Id::Extended(e) => (e.as_raw(), 1),
    }
}

impl RawFrame {
    /// True if the payload is longer than 8 bytes (needs CAN FD).
    pub fn is_fd(&self) -> bool {
        self.len > 8
    }
}

impl Frame for RawFrame {
    /// A data frame; None if `data` is longer than 64 bytes or not a CAN FD DLC length.
    #[inline]
    fn new(id: impl Into<Id>, data: &[u8]) -> Option<Self> {
        if !frames::FD_LENGTHS.contains(&data.len()) {
            return None;
        }
        let mut d = [MaybeUninit::uninit(); 64];
        for (slot, b) in d.iter_mut().zip(data) {
            slot.write(*b);
        }
        let (id_raw, extended) = id_parts(id.into());
        Some(Self {
            id_raw,
            extended,
            remote: 0,
            len: data.len() as u8,
            remote_dlc: 0,
            data: d,
        })
    }

    /// A classic remote frame; None if `dlc` > 8.
    fn new_remote(id: impl Into<Id>, dlc: usize) -> Option<Self> {
        let (id_raw, extended) = id_parts(id.into());
        (dlc <= 8).then_some(Self {
            id_raw,
            extended,
            remote: 1,
            len: 0,
            remote_dlc: dlc as u8,
            data: [MaybeUninit::uninit(); 64],
        })
    }

    #[inline]
    fn is_extended(&self) -> bool {
        self.extended != 0
    }

    #[inline]
    fn is_remote_frame(&self) -> bool {
        self.remote != 0
    }

    /// The identifier (stored from a valid `Id`, so the range checks cannot fail; the zero
    /// identifier would be the defined fallback).
    #[inline]
    fn id(&self) -> Id {
        if self.extended != 0 {
            Id::Extended(ExtendedId::new(self.id_raw).unwrap_or(ExtendedId::ZERO))
        } else {
            Id::Standard(StandardId::new(self.id_raw as u16).unwrap_or(StandardId::ZERO))
        }
    }

    /// The DLC code (0–15; for FD lengths > 8 the code, not the length).
    fn dlc(&self) -> usize {
        if self.remote != 0 {
            return usize::from(self.remote_dlc);
        }
        frames::FD_LENGTHS
            .iter()
            .position(|&l| l == self.len as usize)
            .unwrap_or(0)
    }

    /// The payload (empty for a remote frame: its `len` is 0). One slice of the frame's own
    /// buffer whatever the frame, so a reader's loads need no choice of base pointer.
    #[inline]
    fn data(&self) -> &[u8] {
        let n = usize::from(self.len).min(self.data.len());
        let written = self.data.get(..n).unwrap_or(&[]);
        // SAFETY: the first `len` bytes are initialised: `new` writes all `len` of them (`len`
        // is `data.len()`, ≤ 64 by the DLC check), `new_remote` has `len` 0, and no method
        // changes `len` or the buffer afterwards. `MaybeUninit<u8>` has the layout of `u8`.
        unsafe { &*(core::ptr::from_ref(written) as *const [u8]) }
    }
}
