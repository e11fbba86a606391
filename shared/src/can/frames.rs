//! Frame identifiers, payload layouts and the typed messages, encoded and decoded through
//! [`embedded_can::Frame`].
//!
//! Every payload starts with the same two bytes: byte 0 = CRC-8 SAE J1850 over
//! `[id_lo, id_hi, payload[1..]]` ([`super::crc::frame_crc`]), byte 1 = rolling counter = the
//! low 8 bits of the tick the frame belongs to. Multi-byte signals are little-endian (DBC `@1`).

use embedded_can::{Frame, Id, StandardId};

use super::crc::frame_crc;
use super::scaling::{self, Quantised, Scale};
use crate::MAX_MAGNETS;

/// FD command frame, controller → amplifiers + LQR actuator (all magnets).
pub const ID_FD_COMMAND: u16 = 0x0F0;
/// Classic command status frame, controller → LQR actuator + amplifiers: force and status.
pub const ID_COMMAND_STATUS: u16 = 0x100;
/// Classic command voltage frames, controller → amplifiers: `0x101 + j` carries magnets 3j … 3j+2.
pub const ID_COMMAND_VOLTAGE_BASE: u16 = 0x101;
/// FD sensor frame, magnet control unit → controller (all magnets + accelerometer).
pub const ID_FD_SENSOR: u16 = 0x170;
/// Classic sensor frames, amplifier k → controller: `0x180 + k`.
pub const ID_MAGNET_SENSOR_BASE: u16 = 0x180;
/// Classic accelerometer frame, accelerometer node → controller.
pub const ID_ACCEL: u16 = 0x190;
/// Classic front accelerometer frame (the reading at the leading magnet, d_1), second
/// accelerometer node → controller; the same layout as [`ID_ACCEL`].
pub const ID_ACCEL_FRONT: u16 = 0x191;
/// **Simulation only**: plant truth (u_v, du_v/dt) for the ideal-state estimator option.
pub const ID_SIM_TRUTH: u16 = 0x1F0;
/// Controller status frame, controller → host (diagnostics): control-tick cycle statistics.
/// The lowest-priority protocol identifier, so it never delays a control frame.
pub const ID_CONTROLLER_STATUS: u16 = 0x1F8;

/// Voltages per classic command voltage frame.
pub const VOLTAGES_PER_FRAME: usize = 3;
/// Number of classic command voltage frames needed for [`MAX_MAGNETS`].
pub const MAX_VOLTAGE_FRAMES: usize = MAX_MAGNETS.div_ceil(VOLTAGES_PER_FRAME);

/// Start bit of the gap in the classic magnet sensor frame (u20, bytes 2–4.5).
pub const BIT_GAP: usize = 16;
/// Start bit of the current in the classic magnet sensor frame (i20, bytes 4.5–6).
pub const BIT_CURRENT: usize = 36;
/// Byte of the flags in the classic magnet sensor frame.
pub const BYTE_MAGNET_FLAGS: usize = 7;
/// Start bit of the acceleration in the classic accelerometer frame (i24).
pub const BIT_ACCEL: usize = 16;
/// Byte of the flags in the classic accelerometer frame.
pub const BYTE_ACCEL_FLAGS: usize = 5;
/// Start bit of u_v in the simulation truth frame (i24).
pub const BIT_TRUTH_DISP: usize = 16;
/// Start bit of du_v/dt in the simulation truth frame (i24).
pub const BIT_TRUTH_VEL: usize = 40;
/// Start bit of the LQR force in the classic command status frame (i24).
pub const BIT_STATUS_FORCE: usize = 16;
/// First byte of the 16-bit status word in the classic command status frame.
pub const BYTE_STATUS_WORD: usize = 5;
/// Start bit of the first voltage in a classic command voltage frame (i16 each, 16 bits apart).
pub const BIT_GROUP_VOLTAGE: usize = 16;
/// Byte of the magnet count K in the FD sensor frame.
pub const BYTE_FD_SENSOR_K: usize = 2;
/// Byte of the accelerometer flags in the FD sensor frame.
pub const BYTE_FD_ACCEL_FLAGS: usize = 3;
/// Start bit of the acceleration in the FD sensor frame (i24).
pub const BIT_FD_ACCEL: usize = 32;
/// Start bit of the front acceleration in the FD sensor frame (i24, bytes 8–10).
pub const BIT_FD_ACCEL_FRONT: usize = 64;
/// Byte of the front accelerometer's flags in the FD sensor frame.
pub const BYTE_FD_ACCEL_FRONT_FLAGS: usize = 11;
/// Byte of the saturated-magnet mask in the FD sensor frame.
pub const BYTE_FD_SAT_MASK: usize = 7;
/// Offset of the current inside an FD sensor magnet block \[bits\] (the gap is at 0).
pub const FD_CURRENT_OFFSET: usize = 20;
/// First byte of the 16-bit status word in the FD command frame.
pub const BYTE_FD_STATUS: usize = 2;
/// Start bit of the LQR force in the FD command frame (i24).
pub const BIT_FD_FORCE: usize = 32;
/// Byte of the magnet count K in the FD command frame.
pub const BYTE_FD_COMMAND_K: usize = 7;
/// First byte of the three u16 cycle fields (min, mean, max) of the controller status frame.
pub const BYTE_CYCLES: usize = 2;
/// Classic magnet sensor payload length \[bytes\].
pub const LEN_MAGNET_SENSOR: usize = 8;
/// Accelerometer payload length \[bytes\].
pub const LEN_ACCEL: usize = 6;
/// Simulation truth payload length \[bytes\].
pub const LEN_SIM_TRUTH: usize = 8;
/// Classic command status payload length \[bytes\].
pub const LEN_COMMAND_STATUS: usize = 7;
/// Controller status payload length \[bytes\] (classic-sized, so it fits either bus mode).
pub const LEN_CONTROLLER_STATUS: usize = 8;
/// Cycles per count of the [`ControllerStatus`] cycle fields (u16 × 4 covers 262 140 cycles,
/// more than the 170 000 of one 1 ms period at 170 MHz).
pub const CYCLES_PER_COUNT: u32 = 4;
/// Bytes before the per-magnet blocks of the FD command frame (and the first 8 of the FD
/// sensor frame's header).
pub const FD_HEADER_LEN: usize = 8;
/// Bytes before the per-magnet blocks of the FD sensor frame: [`FD_HEADER_LEN`] + the front
/// accelerometer (i24 + its flags byte).
pub const FD_SENSOR_HEADER_LEN: usize = 12;
/// Bytes per magnet in the FD sensor frame (gap u20 + current i20).
pub const FD_SENSOR_BLOCK: usize = 5;
/// Bytes per magnet in the FD command frame (voltage i16).
pub const FD_COMMAND_BLOCK: usize = 2;

/// Flag bit (magnet sensor byte 7): the gap was saturated on encode.
pub const FLAG_GAP_SATURATED: u8 = 1 << 0;
/// Flag bit (magnet sensor byte 7): the current was saturated on encode.
pub const FLAG_CURRENT_SATURATED: u8 = 1 << 1;
/// Flag bit (accelerometer flags byte): the acceleration was saturated on encode.
pub const FLAG_ACCEL_SATURATED: u8 = 1 << 0;
/// Flag bit (accelerometer flags byte): the accelerometer reading is valid.
pub const FLAG_ACCEL_VALID: u8 = 1 << 1;
/// Bit 15 of the 16-bit command status word: a value of this command was saturated on encode.
pub const STATUS_ENCODE_SATURATED: u16 = 1 << 15;
/// Bits of [`crate::CommandSample::status`] carried on the wire (bits 0–14).
pub const STATUS_WIRE_MASK: u32 = 0x7FFF;

/// The CAN FD payload lengths a DLC can express.
pub const FD_LENGTHS: [usize; 16] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64];

/// Smallest CAN FD payload length ≥ `n` (None above 64): the smallest entry of [`FD_LENGTHS`]
/// ≥ `n`, in closed form (no table search on the control tick).
#[inline]
pub fn fd_padded_len(n: usize) -> Option<usize> {
    match n {
        0..=8 => Some(n),
        9..=24 => Some(n.div_ceil(4) * 4),
        25..=32 => Some(32),
        33..=48 => Some(48),
        49..=64 => Some(64),
        _ => None,
    }
}

/// True if `n` is a payload length a CAN FD DLC can express (an entry of [`FD_LENGTHS`]).
#[inline]
pub fn is_fd_len(n: usize) -> bool {
    fd_padded_len(n) == Some(n)
}

/// FD sensor payload length for `k` magnets (12 + 5k, padded to a DLC length).
pub fn fd_sensor_len(k: usize) -> Option<usize> {
    fd_padded_len(FD_SENSOR_HEADER_LEN + FD_SENSOR_BLOCK * k)
}

/// FD command payload length for `k` magnets (8 + 2k, padded to a DLC length).
pub fn fd_command_len(k: usize) -> Option<usize> {
    fd_padded_len(FD_HEADER_LEN + FD_COMMAND_BLOCK * k)
}

/// Classic command voltage payload length of group `j` for `k` magnets (2 + 2·n_j).
pub fn voltage_frame_len(group: usize, k: usize) -> Option<usize> {
    let n = k
        .checked_sub(group * VOLTAGES_PER_FRAME)?
        .min(VOLTAGES_PER_FRAME);
    if n == 0 { None } else { Some(2 + 2 * n) }
}

/// Which frame an identifier names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FrameKind {
    /// [`ID_FD_COMMAND`].
    FdCommand,
    /// [`ID_COMMAND_STATUS`].
    CommandStatus,
    /// [`ID_COMMAND_VOLTAGE_BASE`] + group.
    CommandVoltages(u8),
    /// [`ID_FD_SENSOR`].
    FdSensor,
    /// [`ID_MAGNET_SENSOR_BASE`] + magnet.
    MagnetSensor(u8),
    /// [`ID_ACCEL`].
    Accel,
    /// [`ID_ACCEL_FRONT`].
    AccelFront,
    /// [`ID_SIM_TRUTH`] (simulation only).
    SimTruth,
    /// [`ID_CONTROLLER_STATUS`] (diagnostics, controller → host).
    ControllerStatus,
}

/// Direction of a frame on the bus.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// Amplifiers / accelerometer / simulator → controller.
    Sensor,
    /// Controller → amplifiers / actuator.
    Command,
}

impl FrameKind {
    /// The frame kind an 11-bit identifier names, if any.
    pub fn from_id(id: u16) -> Option<Self> {
        match id {
            ID_FD_COMMAND => Some(Self::FdCommand),
            ID_COMMAND_STATUS => Some(Self::CommandStatus),
            ID_FD_SENSOR => Some(Self::FdSensor),
            ID_ACCEL => Some(Self::Accel),
            ID_ACCEL_FRONT => Some(Self::AccelFront),
            ID_SIM_TRUTH => Some(Self::SimTruth),
            ID_CONTROLLER_STATUS => Some(Self::ControllerStatus),
            _ if (ID_COMMAND_VOLTAGE_BASE..ID_COMMAND_VOLTAGE_BASE + MAX_VOLTAGE_FRAMES as u16)
                .contains(&id) =>
            {
                Some(Self::CommandVoltages((id - ID_COMMAND_VOLTAGE_BASE) as u8))
            }
            _ if (ID_MAGNET_SENSOR_BASE..ID_MAGNET_SENSOR_BASE + MAX_MAGNETS as u16)
                .contains(&id) =>
            {
                Some(Self::MagnetSensor((id - ID_MAGNET_SENSOR_BASE) as u8))
            }
            _ => None,
        }
    }

    /// The raw 11-bit identifier.
    pub fn raw_id(self) -> u16 {
        match self {
            Self::FdCommand => ID_FD_COMMAND,
            Self::CommandStatus => ID_COMMAND_STATUS,
            Self::CommandVoltages(j) => ID_COMMAND_VOLTAGE_BASE + j as u16,
            Self::FdSensor => ID_FD_SENSOR,
            Self::MagnetSensor(k) => ID_MAGNET_SENSOR_BASE + k as u16,
            Self::Accel => ID_ACCEL,
            Self::AccelFront => ID_ACCEL_FRONT,
            Self::SimTruth => ID_SIM_TRUTH,
            Self::ControllerStatus => ID_CONTROLLER_STATUS,
        }
    }

    /// Which way the frame travels.
    pub fn direction(self) -> Direction {
        match self {
            Self::FdCommand
            | Self::CommandStatus
            | Self::CommandVoltages(_)
            | Self::ControllerStatus => Direction::Command,
            _ => Direction::Sensor,
        }
    }
}

/// Why a frame could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EncodeError {
    /// `Frame::new` refused the identifier/length (e.g. a classic-only frame type given a
    /// 12…64-byte FD payload).
    FrameRejected {
        /// Identifier of the refused frame.
        id: u16,
        /// Its payload length \[bytes\].
        len: usize,
    },
    /// Magnet index or magnet count outside 1..=[`MAX_MAGNETS`] (or the group it implies).
    BadMagnet {
        /// The offending index or count.
        value: usize,
    },
}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::FrameRejected { id, len } => write!(
                f,
                "CAN frame 0x{id:03X} with {len} bytes refused by the frame type"
            ),
            Self::BadMagnet { value } => write!(
                f,
                "magnet index/count {value} outside 0..{MAX_MAGNETS} (or 1..={MAX_MAGNETS})"
            ),
        }
    }
}

/// Why a received frame was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DecodeError {
    /// An extended (29-bit) identifier, a remote frame, or an identifier not in the protocol.
    UnknownId {
        /// The raw identifier (29-bit for extended frames).
        id: u32,
    },
    /// The payload length does not match the frame's layout.
    BadLength {
        /// Identifier.
        id: u16,
        /// Received length \[bytes\].
        len: usize,
        /// Expected length \[bytes\].
        expected: usize,
    },
    /// The checksum in byte 0 does not match.
    BadCrc {
        /// Identifier.
        id: u16,
        /// CRC carried in the frame.
        received: u8,
        /// CRC computed over the frame.
        computed: u8,
    },
    /// A field has an impossible value (e.g. an FD magnet count of 0 or > 8).
    BadContent {
        /// Identifier.
        id: u16,
    },
}

impl core::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::UnknownId { id } => write!(f, "CAN id 0x{id:X} is not part of the protocol"),
            Self::BadLength { id, len, expected } => write!(
                f,
                "CAN frame 0x{id:03X}: length {len} bytes, layout needs {expected}"
            ),
            Self::BadCrc {
                id,
                received,
                computed,
            } => write!(
                f,
                "CAN frame 0x{id:03X}: CRC 0x{received:02X} received, 0x{computed:02X} computed"
            ),
            Self::BadContent { id } => write!(f, "CAN frame 0x{id:03X}: impossible field value"),
        }
    }
}

/// An encoded frame and what the encoder had to clamp.
#[derive(Clone, Debug)]
pub struct Encoded<F> {
    /// The frame.
    pub frame: F,
    /// Number of signals saturated to their range limit.
    pub saturated: u8,
    /// Number of signals sent as the invalid (NaN) marker.
    pub non_finite: u8,
}

/// Saturation bookkeeping while packing one payload.
#[derive(Clone, Copy, Debug, Default)]
struct Tally {
    saturated: u8,
    non_finite: u8,
}

impl Tally {
    #[inline]
    fn add(&mut self, q: Quantised) -> bool {
        self.saturated += q.saturated as u8;
        self.non_finite += q.non_finite as u8;
        q.saturated
    }
}

/// Quantise `v` into `buf` at bit `bit` (Intel order).
#[inline]
fn put(buf: &mut [u8], bit: usize, s: &Scale, v: f32, t: &mut Tally) -> bool {
    // Offsets are compile-time layout constants within the buffer, so this never fails; a
    // failure would only drop the value (no panic).
    match s.encode_into(buf, bit, v) {
        Some(q) => t.add(q),
        None => false,
    }
}

/// Physical value at bit `bit` (Intel order).
#[inline]
fn get(buf: &[u8], bit: usize, s: &Scale) -> f32 {
    s.decode_from(buf, bit).unwrap_or(f32::NAN)
}

/// Physical value of the signed 24-bit signal `s` at the byte-aligned bit `bit` (the value
/// [`get`] reads, by three byte reads instead of the general bit window).
#[inline(always)]
fn get_i24(buf: &[u8], bit: usize, s: &Scale) -> f32 {
    debug_assert!(bit.is_multiple_of(8) && s.bits == 24 && s.signed);
    s.physical(i24_at(buf, bit / 8))
}

/// [`finish`] on the first `N` bytes of `buf`.
#[inline(always)]
fn finish_fixed<F: Frame, const N: usize>(
    id: u16,
    buf: &mut [u8],
    tick: u32,
    t: Tally,
) -> Result<Encoded<F>, EncodeError> {
    match buf.first_chunk_mut::<N>() {
        Some(p) => finish(id, p, tick, t),
        None => Err(EncodeError::FrameRejected { id, len: N }),
    }
}

#[inline]
fn finish<F: Frame>(
    id: u16,
    payload: &mut [u8],
    tick: u32,
    t: Tally,
) -> Result<Encoded<F>, EncodeError> {
    let len = payload.len();
    if let Some(c) = payload.get_mut(1) {
        *c = tick as u8;
    }
    let crc = frame_crc(id, payload);
    if let Some(c) = payload.get_mut(0) {
        *c = crc;
    }
    let sid = StandardId::new(id).ok_or(EncodeError::FrameRejected { id, len })?;
    let frame = F::new(sid, payload).ok_or(EncodeError::FrameRejected { id, len })?;
    Ok(Encoded {
        frame,
        saturated: t.saturated,
        non_finite: t.non_finite,
    })
}

/// Classic sensor frame of one magnet amplifier (`0x180 + k`, 8 bytes):
/// `[0] CRC, [1] counter, bits 16–35 gap u20 (GAP), bits 36–55 current i20 (CURRENT), [7] flags`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MagnetSensor {
    /// Magnet index k (0-based).
    pub magnet: u8,
    /// Gap h_k \[m\].
    pub gap_m: f32,
    /// Coil current i_k \[A\].
    pub current_a: f32,
    /// Flags ([`FLAG_GAP_SATURATED`], [`FLAG_CURRENT_SATURATED`]); set by the encoder.
    pub flags: u8,
}

impl MagnetSensor {
    /// A magnet reading; None if `magnet` ≥ [`MAX_MAGNETS`].
    pub fn new(magnet: usize, gap_m: f32, current_a: f32) -> Option<Self> {
        (magnet < MAX_MAGNETS).then_some(Self {
            magnet: magnet as u8,
            gap_m,
            current_a,
            flags: 0,
        })
    }

    /// Encode for `tick`.
    pub fn encode<F: Frame>(&self, tick: u32) -> Result<Encoded<F>, EncodeError> {
        if self.magnet as usize >= MAX_MAGNETS {
            return Err(EncodeError::BadMagnet {
                value: self.magnet as usize,
            });
        }
        let id = ID_MAGNET_SENSOR_BASE + self.magnet as u16;
        let mut p = [0u8; LEN_MAGNET_SENSOR];
        let mut t = Tally::default();
        let mut flags = 0;
        if put(&mut p, BIT_GAP, &scaling::GAP, self.gap_m, &mut t) {
            flags |= FLAG_GAP_SATURATED;
        }
        if put(
            &mut p,
            BIT_CURRENT,
            &scaling::CURRENT,
            self.current_a,
            &mut t,
        ) {
            flags |= FLAG_CURRENT_SATURATED;
        }
        p[BYTE_MAGNET_FLAGS] = flags;
        finish(id, &mut p, tick, t)
    }

    fn decode(magnet: u8, p: &[u8]) -> Self {
        Self {
            magnet,
            gap_m: get(p, BIT_GAP, &scaling::GAP),
            current_a: get(p, BIT_CURRENT, &scaling::CURRENT),
            flags: p.get(BYTE_MAGNET_FLAGS).copied().unwrap_or(0),
        }
    }
}

/// Classic accelerometer frame (`0x190`, 6 bytes):
/// `[0] CRC, [1] counter, [2..5] accel i24 (ACCEL), [5] flags`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Accel {
    /// Car-body vertical acceleration, positive up, gravity removed \[m/s²\].
    pub accel_mps2: f32,
    /// The reading is valid ([`FLAG_ACCEL_VALID`]).
    pub valid: bool,
    /// Flags as received ([`FLAG_ACCEL_SATURATED`], [`FLAG_ACCEL_VALID`]); set by the encoder.
    pub flags: u8,
}

impl Accel {
    /// An accelerometer reading.
    pub fn new(accel_mps2: f32, valid: bool) -> Self {
        Self {
            accel_mps2,
            valid,
            flags: 0,
        }
    }

    /// Encode for `tick`.
    pub fn encode<F: Frame>(&self, tick: u32) -> Result<Encoded<F>, EncodeError> {
        self.encode_as(ID_ACCEL, tick)
    }

    /// Encode for `tick` as the front accelerometer's frame ([`ID_ACCEL_FRONT`]).
    pub fn encode_front<F: Frame>(&self, tick: u32) -> Result<Encoded<F>, EncodeError> {
        self.encode_as(ID_ACCEL_FRONT, tick)
    }

    fn encode_as<F: Frame>(&self, id: u16, tick: u32) -> Result<Encoded<F>, EncodeError> {
        let mut p = [0u8; LEN_ACCEL];
        let mut t = Tally::default();
        let mut flags = if self.valid { FLAG_ACCEL_VALID } else { 0 };
        if put(&mut p, BIT_ACCEL, &scaling::ACCEL, self.accel_mps2, &mut t) {
            flags |= FLAG_ACCEL_SATURATED;
        }
        p[BYTE_ACCEL_FLAGS] = flags;
        finish(id, &mut p, tick, t)
    }

    fn decode(p: &[u8]) -> Self {
        let flags = p.get(BYTE_ACCEL_FLAGS).copied().unwrap_or(0);
        Self {
            accel_mps2: get_i24(p, BIT_ACCEL, &scaling::ACCEL),
            valid: flags & FLAG_ACCEL_VALID != 0,
            flags,
        }
    }
}

/// Controller status frame (`0x1F8`, 8 bytes), sent by a board image every
/// [`STATUS_PERIOD_TICKS`] ticks: `[0] CRC, [1] counter, [2..4] cycles_min u16, [4..6] cycles_mean
/// u16, [6..8] cycles_max u16`, each in units of [`CYCLES_PER_COUNT`] core cycles (rounded up,
/// saturated at 0xFFFF), over the control ticks since the previous status frame (DWT CYCCNT
/// around the whole control interrupt).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ControllerStatus {
    /// Fewest core cycles of one control tick in the window.
    pub cycles_min: u32,
    /// Mean core cycles per control tick in the window.
    pub cycles_mean: u32,
    /// Most core cycles of one control tick in the window.
    pub cycles_max: u32,
}

/// Control ticks between two [`ControllerStatus`] frames (10 Hz at the 1 kHz control rate).
pub const STATUS_PERIOD_TICKS: u32 = 100;

impl ControllerStatus {
    fn counts(cycles: u32) -> u16 {
        cycles.div_ceil(CYCLES_PER_COUNT).min(u32::from(u16::MAX)) as u16
    }

    /// Encode for `tick`.
    pub fn encode<F: Frame>(&self, tick: u32) -> Result<Encoded<F>, EncodeError> {
        let mut p = [0u8; LEN_CONTROLLER_STATUS];
        let fields = [self.cycles_min, self.cycles_mean, self.cycles_max];
        for (b, c) in p[BYTE_CYCLES..].chunks_exact_mut(2).zip(fields) {
            b.copy_from_slice(&Self::counts(c).to_le_bytes());
        }
        finish(ID_CONTROLLER_STATUS, &mut p, tick, Tally::default())
    }

    fn decode(p: &[u8]) -> Self {
        let at = |i: usize| {
            let lo = p.get(i).copied().unwrap_or(0);
            let hi = p.get(i + 1).copied().unwrap_or(0);
            u32::from(u16::from_le_bytes([lo, hi])) * CYCLES_PER_COUNT
        };
        Self {
            cycles_min: at(BYTE_CYCLES),
            cycles_mean: at(BYTE_CYCLES + 2),
            cycles_max: at(BYTE_CYCLES + 4),
        }
    }
}

/// **Simulation-only** plant-truth frame (`0x1F0`, 8 bytes), never sent by real hardware:
/// `[0] CRC, [1] counter, [2..5] u_v i24 (TRUTH_DISP), [5..8] du_v/dt i24 (TRUTH_VEL)`.
/// A saturated value arrives at its range limit (no flag byte; the encoder reports it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimTruth {
    /// True car midpoint displacement u_v from equilibrium \[m\].
    pub disp_m: f32,
    /// True car midpoint vertical velocity \[m/s\].
    pub vel_mps: f32,
}

impl SimTruth {
    /// Encode for `tick`.
    pub fn encode<F: Frame>(&self, tick: u32) -> Result<Encoded<F>, EncodeError> {
        let mut p = [0u8; LEN_SIM_TRUTH];
        let mut t = Tally::default();
        put(
            &mut p,
            BIT_TRUTH_DISP,
            &scaling::TRUTH_DISP,
            self.disp_m,
            &mut t,
        );
        put(
            &mut p,
            BIT_TRUTH_VEL,
            &scaling::TRUTH_VEL,
            self.vel_mps,
            &mut t,
        );
        finish(ID_SIM_TRUTH, &mut p, tick, t)
    }

    /// The values of a checked payload ([`check_fixed`]).
    #[inline(always)]
    pub fn decode(p: &[u8]) -> Self {
        Self {
            disp_m: get_i24(p, BIT_TRUTH_DISP, &scaling::TRUTH_DISP),
            vel_mps: get_i24(p, BIT_TRUTH_VEL, &scaling::TRUTH_VEL),
        }
    }
}

/// Classic command status frame (`0x100`, 7 bytes):
/// `[0] CRC, [1] counter, [2..5] LQR force i24 (LQR_FORCE), [5..7] status u16`
/// (bits 0–14 = [`crate::status::command`] bits 0–14, bit 15 = [`STATUS_ENCODE_SATURATED`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommandStatus {
    /// LQR actuator force g \[N\] (Eq. 14).
    pub lqr_force_n: f32,
    /// 16-bit status word as on the wire.
    pub status: u16,
}

impl CommandStatus {
    /// Encode for `tick`. `saturated_elsewhere` sets [`STATUS_ENCODE_SATURATED`] for a voltage
    /// saturated in the companion voltage frames.
    pub fn encode<F: Frame>(
        &self,
        tick: u32,
        saturated_elsewhere: bool,
    ) -> Result<Encoded<F>, EncodeError> {
        let mut p = [0u8; LEN_COMMAND_STATUS];
        let mut t = Tally::default();
        let sat = put(
            &mut p,
            BIT_STATUS_FORCE,
            &scaling::LQR_FORCE,
            self.lqr_force_n,
            &mut t,
        );
        let mut status = self.status & !STATUS_ENCODE_SATURATED;
        if sat || saturated_elsewhere {
            status |= STATUS_ENCODE_SATURATED;
        }
        p[BYTE_STATUS_WORD..BYTE_STATUS_WORD + 2].copy_from_slice(&status.to_le_bytes());
        finish(ID_COMMAND_STATUS, &mut p, tick, t)
    }

    fn decode(p: &[u8]) -> Self {
        Self {
            lqr_force_n: get_i24(p, BIT_STATUS_FORCE, &scaling::LQR_FORCE),
            status: u16::from_le_bytes([
                p.get(BYTE_STATUS_WORD).copied().unwrap_or(0),
                p.get(BYTE_STATUS_WORD + 1).copied().unwrap_or(0),
            ]),
        }
    }
}

/// Classic command voltage frame of group j (`0x101 + j`, 2 + 2n bytes, n ≤ 3):
/// `[0] CRC, [1] counter, [2+2i..4+2i] V_{3j+i} i16 (VOLTAGE)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommandVoltages {
    /// Group j: magnets 3j … 3j + count − 1.
    pub group: u8,
    /// Number of voltages carried (1..=3).
    pub count: u8,
    /// Coil voltages \[V\].
    pub voltage_v: [f32; VOLTAGES_PER_FRAME],
}

impl CommandVoltages {
    /// Group `group` of a command for `magnet_count` magnets taken from `voltage_v`; None if the
    /// group is beyond the magnets.
    pub fn new(group: usize, magnet_count: usize, voltage_v: &[f32]) -> Option<Self> {
        if magnet_count > MAX_MAGNETS {
            return None;
        }
        let len = voltage_frame_len(group, magnet_count)?;
        let count = (len - 2) / 2;
        let mut v = [0.0; VOLTAGES_PER_FRAME];
        for (i, slot) in v.iter_mut().enumerate().take(count) {
            *slot = *voltage_v.get(group * VOLTAGES_PER_FRAME + i)?;
        }
        Some(Self {
            group: group as u8,
            count: count as u8,
            voltage_v: v,
        })
    }

    /// Encode for `tick`.
    pub fn encode<F: Frame>(&self, tick: u32) -> Result<Encoded<F>, EncodeError> {
        let n = self.count as usize;
        if n == 0 || n > VOLTAGES_PER_FRAME || self.group as usize >= MAX_VOLTAGE_FRAMES {
            return Err(EncodeError::BadMagnet {
                value: self.group as usize * VOLTAGES_PER_FRAME + n,
            });
        }
        let mut buf = [0u8; 2 + 2 * VOLTAGES_PER_FRAME];
        let mut t = Tally::default();
        for (i, v) in self.voltage_v.iter().enumerate().take(n) {
            put(
                &mut buf,
                BIT_GROUP_VOLTAGE + 16 * i,
                &scaling::VOLTAGE,
                *v,
                &mut t,
            );
        }
        let id = ID_COMMAND_VOLTAGE_BASE + self.group as u16;
        let len = 2 + 2 * n;
        let payload = buf
            .get_mut(..len)
            .ok_or(EncodeError::FrameRejected { id, len })?;
        finish(id, payload, tick, t)
    }

    fn decode(group: u8, p: &[u8]) -> Self {
        let count = (p.len().saturating_sub(2) / 2).min(VOLTAGES_PER_FRAME);
        let mut v = [0.0; VOLTAGES_PER_FRAME];
        for (i, slot) in v.iter_mut().enumerate().take(count) {
            *slot = get(p, BIT_GROUP_VOLTAGE + 16 * i, &scaling::VOLTAGE);
        }
        Self {
            group,
            count: count as u8,
            voltage_v: v,
        }
    }
}

/// CAN FD sensor frame (`0x170`, 12 + 5K bytes padded to a DLC length: K=2 → 24, 4 → 32, 8 → 64):
/// `[0] CRC, [1] counter, [2] K, [3] accel flags, [4..7] accel i24 (ACCEL),
/// [7] saturated-magnet mask (bit k), [8..11] front accel i24 (ACCEL), [11] front accel flags,
/// then per magnet k at byte 12+5k: gap u20 (GAP) in its first 20 bits, current i20 (CURRENT)
/// in the next 20`; padding bytes are zero.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FdSensor {
    /// Number of magnets K.
    pub magnet_count: u8,
    /// Gaps h_k \[m\].
    pub gap_m: [f32; MAX_MAGNETS],
    /// Coil currents i_k \[A\].
    pub current_a: [f32; MAX_MAGNETS],
    /// Car-body vertical acceleration \[m/s²\].
    pub accel_mps2: f32,
    /// The accelerometer reading is valid.
    pub accel_valid: bool,
    /// Accelerometer flags byte as received.
    pub accel_flags: u8,
    /// Front accelerometer (at the leading magnet) reading \[m/s²\].
    pub accel_front_mps2: f32,
    /// The front accelerometer reading is valid.
    pub accel_front_valid: bool,
    /// Front accelerometer flags byte as received.
    pub accel_front_flags: u8,
    /// Bit k: magnet k had a saturated value on encode.
    pub saturated_mask: u8,
}

impl FdSensor {
    /// An FD sensor frame for `magnet_count` magnets; None unless 1 ≤ K ≤ [`MAX_MAGNETS`].
    pub fn new(
        magnet_count: usize,
        gap_m: [f32; MAX_MAGNETS],
        current_a: [f32; MAX_MAGNETS],
        accel_mps2: f32,
        accel_valid: bool,
    ) -> Option<Self> {
        (1..=MAX_MAGNETS).contains(&magnet_count).then_some(Self {
            magnet_count: magnet_count as u8,
            gap_m,
            current_a,
            accel_mps2,
            accel_valid,
            accel_flags: 0,
            accel_front_mps2: 0.0,
            accel_front_valid: false,
            accel_front_flags: 0,
            saturated_mask: 0,
        })
    }

    /// With the front accelerometer's reading.
    pub fn with_front(mut self, accel_front_mps2: f32, valid: bool) -> Self {
        self.accel_front_mps2 = accel_front_mps2;
        self.accel_front_valid = valid;
        self
    }

    /// Encode for `tick`.
    pub fn encode<F: Frame>(&self, tick: u32) -> Result<Encoded<F>, EncodeError> {
        let k = self.magnet_count as usize;
        let len = fd_sensor_len(k)
            .filter(|_| (1..=MAX_MAGNETS).contains(&k))
            .ok_or(EncodeError::BadMagnet { value: k })?;
        let mut buf = [0u8; 64];
        let mut t = Tally::default();
        buf[BYTE_FD_SENSOR_K] = k as u8;
        let mut flags = if self.accel_valid {
            FLAG_ACCEL_VALID
        } else {
            0
        };
        if put(
            &mut buf,
            BIT_FD_ACCEL,
            &scaling::ACCEL,
            self.accel_mps2,
            &mut t,
        ) {
            flags |= FLAG_ACCEL_SATURATED;
        }
        buf[BYTE_FD_ACCEL_FLAGS] = flags;
        let mut front = if self.accel_front_valid {
            FLAG_ACCEL_VALID
        } else {
            0
        };
        if put(
            &mut buf,
            BIT_FD_ACCEL_FRONT,
            &scaling::ACCEL,
            self.accel_front_mps2,
            &mut t,
        ) {
            front |= FLAG_ACCEL_SATURATED;
        }
        buf[BYTE_FD_ACCEL_FRONT_FLAGS] = front;
        let mut mask = 0u8;
        let magnets = self.gap_m.iter().zip(self.current_a.iter());
        for (i, (gap, cur)) in magnets.enumerate().take(k) {
            let off = 8 * (FD_SENSOR_HEADER_LEN + FD_SENSOR_BLOCK * i);
            let g = put(&mut buf, off, &scaling::GAP, *gap, &mut t);
            let c = put(
                &mut buf,
                off + FD_CURRENT_OFFSET,
                &scaling::CURRENT,
                *cur,
                &mut t,
            );
            if g || c {
                mask |= 1 << i;
            }
        }
        buf[BYTE_FD_SAT_MASK] = mask;
        let payload = buf.get_mut(..len).ok_or(EncodeError::FrameRejected {
            id: ID_FD_SENSOR,
            len,
        })?;
        finish(ID_FD_SENSOR, payload, tick, t)
    }

    /// The magnet count K of a payload whose CRC was checked, if its length is K's layout
    /// length (the content checks of [`decode`] after the CRC, in its order).
    #[inline(always)]
    fn checked_k(p: &[u8]) -> Result<usize, DecodeError> {
        let bad = DecodeError::BadContent { id: ID_FD_SENSOR };
        let k = *p.get(BYTE_FD_SENSOR_K).ok_or(bad)? as usize;
        if !(1..=MAX_MAGNETS).contains(&k) {
            return Err(bad);
        }
        let expected = fd_sensor_len(k).ok_or(bad)?;
        if p.len() != expected {
            return Err(DecodeError::BadLength {
                id: ID_FD_SENSOR,
                len: p.len(),
                expected,
            });
        }
        Ok(k)
    }

    #[inline(always)]
    fn decode(p: &[u8]) -> Result<Self, DecodeError> {
        let k = Self::checked_k(p)?;
        let h = FdSensorHeader::read(p);
        let mut s = Self {
            magnet_count: k as u8,
            gap_m: [0.0; MAX_MAGNETS],
            current_a: [0.0; MAX_MAGNETS],
            accel_mps2: h.accel_mps2,
            accel_valid: h.accel_flags & FLAG_ACCEL_VALID != 0,
            accel_flags: h.accel_flags,
            accel_front_mps2: h.accel_front_mps2,
            accel_front_valid: h.accel_front_flags & FLAG_ACCEL_VALID != 0,
            accel_front_flags: h.accel_front_flags,
            saturated_mask: h.saturated_mask,
        };
        let magnets = s.gap_m.iter_mut().zip(s.current_a.iter_mut());
        for ((gap, cur), (g, c)) in magnets.zip(fd_sensor_magnets(p, k)) {
            *gap = g;
            *cur = c;
        }
        Ok(s)
    }
}

/// The header fields of the FD sensor frame (bytes 2 … [`FD_SENSOR_HEADER_LEN`] − 1), as received.
/// One line per signal: a signal added to the header is one field and one line here.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FdSensorHeader {
    /// Car-body vertical acceleration \[m/s²\] (NaN for the invalid marker).
    pub accel_mps2: f32,
    /// Accelerometer flags byte ([`FLAG_ACCEL_VALID`], [`FLAG_ACCEL_SATURATED`]).
    pub accel_flags: u8,
    /// Front accelerometer reading \[m/s²\] (NaN for the invalid marker).
    pub accel_front_mps2: f32,
    /// Front accelerometer flags byte ([`FLAG_ACCEL_VALID`], [`FLAG_ACCEL_SATURATED`]).
    pub accel_front_flags: u8,
    /// Bit k: magnet k had a saturated value on encode.
    pub saturated_mask: u8,
}

impl FdSensorHeader {
    /// Read the header of an FD sensor payload (missing bytes read as zero; the caller checked
    /// the length).
    #[inline(always)]
    pub fn read(p: &[u8]) -> Self {
        Self {
            accel_mps2: get_i24(p, BIT_FD_ACCEL, &scaling::ACCEL),
            accel_flags: byte_at(p, BYTE_FD_ACCEL_FLAGS),
            accel_front_mps2: get_i24(p, BIT_FD_ACCEL_FRONT, &scaling::ACCEL),
            accel_front_flags: byte_at(p, BYTE_FD_ACCEL_FRONT_FLAGS),
            saturated_mask: byte_at(p, BYTE_FD_SAT_MASK),
        }
    }
}

/// Byte `i` of `p`, 0 if absent.
#[inline(always)]
fn byte_at(p: &[u8], i: usize) -> u8 {
    p.get(i).copied().unwrap_or(0)
}

/// The signed 24-bit little-endian value at byte `i` (bits 8·i … 8·i + 23), sign-extended.
#[inline(always)]
fn i24_at(p: &[u8], i: usize) -> i32 {
    let w = u32::from_le_bytes([byte_at(p, i), byte_at(p, i + 1), byte_at(p, i + 2), 0]);
    ((w << 8) as i32) >> 8
}

/// The K magnet blocks of an FD sensor payload whose length was checked ([`fd_sensor_len`]):
/// `(gap [m], current [A])` per magnet. A 5-byte block at byte `FD_SENSOR_HEADER_LEN + 5k` holds the
/// gap u20 in its bits 0..20 and the current i20 in bits 20..40 — the bits [`Scale::get`]
/// reads at 8·(FD_SENSOR_HEADER_LEN + 5k) and 8·(FD_SENSOR_HEADER_LEN + 5k) + [`FD_CURRENT_OFFSET`]. Read as
/// two little-endian words inside the block: bytes 0..4 (gap = low 20 bits) and bytes 1..5
/// (current = the word's bits 12..32, an arithmetic shift), so no load leaves the block.
///
/// [`Scale::get`]: scaling::Scale::get
#[inline(always)]
pub fn fd_sensor_magnets(p: &[u8], k: usize) -> impl Iterator<Item = (f32, f32)> + '_ {
    let blocks = p.get(FD_SENSOR_HEADER_LEN..).unwrap_or(&[]);
    blocks.chunks_exact(FD_SENSOR_BLOCK).take(k).map(|b| {
        let word = |i: usize| {
            let w = b.get(i..).and_then(|r| r.first_chunk::<4>());
            w.map_or(0, |w| u32::from_le_bytes(*w))
        };
        let (g, c) = (
            word(0) & 0xF_FFFF,
            (word(1) as i32) >> (FD_CURRENT_OFFSET - 8),
        );
        (
            scaling::GAP.physical(g as i32),
            scaling::CURRENT.physical(c),
        )
    })
}

/// A received payload of the fixed-length frame `id` (`len` bytes, e.g. [`ID_SIM_TRUTH`] /
/// [`LEN_SIM_TRUTH`]) checked as [`decode`] checks it — the length, then the CRC, giving the
/// same errors — without decoding it: its rolling counter.
#[inline(always)]
pub fn check_fixed(id: u16, len: usize, p: &[u8]) -> Result<u8, DecodeError> {
    let bad_len = |expected| DecodeError::BadLength {
        id,
        len: p.len(),
        expected,
    };
    if p.len() != len {
        return Err(bad_len(len));
    }
    let (Some(&received), Some(&counter)) = (p.first(), p.get(1)) else {
        return Err(bad_len(2));
    };
    let computed = frame_crc(id, p);
    if computed != received {
        return Err(DecodeError::BadCrc {
            id,
            received,
            computed,
        });
    }
    Ok(counter)
}

/// A received FD sensor payload checked as [`decode`] checks it — the minimum length, the CRC
/// over identifier [`ID_FD_SENSOR`] and payload, then K and the length K implies, in that
/// order, giving the same errors — without decoding its values: `(rolling counter, K)`. For a
/// receiver that then reads the header ([`FdSensorHeader::read`]) and the magnets
/// ([`fd_sensor_magnets`]) straight into its own storage.
#[inline(always)]
pub fn check_fd_sensor(p: &[u8]) -> Result<(u8, usize), DecodeError> {
    const MIN: usize = FD_SENSOR_HEADER_LEN + FD_SENSOR_BLOCK;
    let bad_len = |expected| DecodeError::BadLength {
        id: ID_FD_SENSOR,
        len: p.len(),
        expected,
    };
    if p.len() < MIN {
        return Err(bad_len(MIN));
    }
    let (Some(&received), Some(&counter)) = (p.first(), p.get(1)) else {
        return Err(bad_len(2));
    };
    let computed = frame_crc(ID_FD_SENSOR, p);
    if computed != received {
        return Err(DecodeError::BadCrc {
            id: ID_FD_SENSOR,
            received,
            computed,
        });
    }
    Ok((counter, FdSensor::checked_k(p)?))
}

/// CAN FD command frame (`0x0F0`, 8 + 2K bytes padded: K=2 → 12, 4 → 16, 8 → 24):
/// `[0] CRC, [1] counter, [2..4] status u16 (as [`CommandStatus`]), [4..7] LQR force i24
/// (LQR_FORCE), [7] K, then per magnet k at 8+2k: voltage i16 (VOLTAGE)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FdCommand {
    /// Number of magnets K.
    pub magnet_count: u8,
    /// Coil voltages V_k \[V\].
    pub voltage_v: [f32; MAX_MAGNETS],
    /// LQR actuator force g \[N\].
    pub lqr_force_n: f32,
    /// 16-bit status word as on the wire.
    pub status: u16,
}

impl FdCommand {
    /// An FD command for `magnet_count` magnets; None unless 1 ≤ K ≤ [`MAX_MAGNETS`].
    pub fn new(
        magnet_count: usize,
        voltage_v: [f32; MAX_MAGNETS],
        lqr_force_n: f32,
        status: u16,
    ) -> Option<Self> {
        (1..=MAX_MAGNETS).contains(&magnet_count).then_some(Self {
            magnet_count: magnet_count as u8,
            voltage_v,
            lqr_force_n,
            status,
        })
    }

    /// Encode for `tick`.
    pub fn encode<F: Frame>(&self, tick: u32) -> Result<Encoded<F>, EncodeError> {
        let k = self.magnet_count as usize;
        let len = fd_command_len(k)
            .filter(|_| (1..=MAX_MAGNETS).contains(&k))
            .ok_or(EncodeError::BadMagnet { value: k })?;
        let mut buf = [0u8; FD_HEADER_LEN + FD_COMMAND_BLOCK * MAX_MAGNETS];
        let mut t = Tally::default();
        let mut sat = put(
            &mut buf,
            BIT_FD_FORCE,
            &scaling::LQR_FORCE,
            self.lqr_force_n,
            &mut t,
        );
        buf[BYTE_FD_COMMAND_K] = k as u8;
        // Voltages i16 little-endian at bytes 8 + 2k (byte-aligned: what `Scale::put` writes
        // there, without its bit window).
        let blocks = buf
            .get_mut(FD_HEADER_LEN..)
            .unwrap_or(&mut [])
            .chunks_exact_mut(FD_COMMAND_BLOCK);
        for (v, b) in self.voltage_v.iter().zip(blocks).take(k) {
            let q = scaling::VOLTAGE.quantise(*v);
            sat |= t.add(q);
            if let [lo, hi] = b {
                [*lo, *hi] = (q.raw as u16).to_le_bytes();
            }
        }
        let mut status = self.status & !STATUS_ENCODE_SATURATED;
        if sat {
            status |= STATUS_ENCODE_SATURATED;
        }
        buf[BYTE_FD_STATUS..BYTE_FD_STATUS + 2].copy_from_slice(&status.to_le_bytes());
        // The command's lengths for K = 1..=8 as fixed-size payloads: the frame copy and the
        // CRC walk then have a known length (no call into `memcpy`).
        match len {
            12 => finish_fixed::<F, 12>(ID_FD_COMMAND, &mut buf, tick, t),
            16 => finish_fixed::<F, 16>(ID_FD_COMMAND, &mut buf, tick, t),
            20 => finish_fixed::<F, 20>(ID_FD_COMMAND, &mut buf, tick, t),
            24 => finish_fixed::<F, 24>(ID_FD_COMMAND, &mut buf, tick, t),
            _ => {
                let payload = buf.get_mut(..len).ok_or(EncodeError::FrameRejected {
                    id: ID_FD_COMMAND,
                    len,
                })?;
                finish(ID_FD_COMMAND, payload, tick, t)
            }
        }
    }

    fn decode(p: &[u8]) -> Result<Self, DecodeError> {
        let bad = DecodeError::BadContent { id: ID_FD_COMMAND };
        let k = *p.get(BYTE_FD_COMMAND_K).ok_or(bad)? as usize;
        if !(1..=MAX_MAGNETS).contains(&k) {
            return Err(bad);
        }
        let expected = fd_command_len(k).ok_or(bad)?;
        if p.len() != expected {
            return Err(DecodeError::BadLength {
                id: ID_FD_COMMAND,
                len: p.len(),
                expected,
            });
        }
        let mut c = Self {
            magnet_count: k as u8,
            voltage_v: [0.0; MAX_MAGNETS],
            lqr_force_n: get_i24(p, BIT_FD_FORCE, &scaling::LQR_FORCE),
            status: u16::from_le_bytes([
                p.get(BYTE_FD_STATUS).copied().unwrap_or(0),
                p.get(BYTE_FD_STATUS + 1).copied().unwrap_or(0),
            ]),
        };
        for (i, v) in c.voltage_v.iter_mut().enumerate().take(k) {
            *v = get(
                p,
                8 * (FD_HEADER_LEN + FD_COMMAND_BLOCK * i),
                &scaling::VOLTAGE,
            );
        }
        Ok(c)
    }
}

/// A decoded protocol message.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Message {
    /// Classic amplifier reading.
    MagnetSensor(MagnetSensor),
    /// Classic accelerometer reading.
    Accel(Accel),
    /// Classic front accelerometer reading (the same layout).
    AccelFront(Accel),
    /// Simulation-only plant truth.
    SimTruth(SimTruth),
    /// Classic command force + status.
    CommandStatus(CommandStatus),
    /// Classic command voltages of one group.
    CommandVoltages(CommandVoltages),
    /// FD sensor frame (all magnets + accelerometer).
    FdSensor(FdSensor),
    /// FD command frame (all magnets + force + status).
    FdCommand(FdCommand),
    /// Controller status (tick cycle statistics).
    ControllerStatus(ControllerStatus),
}

/// A checked frame: its kind, rolling counter and content.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decoded {
    /// Which frame.
    pub kind: FrameKind,
    /// Rolling counter (low 8 bits of the tick).
    pub counter: u8,
    /// Content.
    pub message: Message,
}

/// Check identifier, length and CRC of any frame and decode it. Never panics, whatever the bytes.
/// (Always inlined: the assemblers then take the decoded fields without copying a `Decoded`.)
#[inline(always)]
pub fn decode<F: Frame>(frame: &F) -> Result<Decoded, DecodeError> {
    let raw = match frame.id() {
        Id::Standard(s) => s.as_raw(),
        Id::Extended(e) => return Err(DecodeError::UnknownId { id: e.as_raw() }),
    };
    if frame.is_remote_frame() {
        return Err(DecodeError::UnknownId { id: raw as u32 });
    }
    let kind = FrameKind::from_id(raw).ok_or(DecodeError::UnknownId { id: raw as u32 })?;
    let p = frame.data();
    let fixed = match kind {
        FrameKind::MagnetSensor(_) => Some(LEN_MAGNET_SENSOR),
        FrameKind::Accel | FrameKind::AccelFront => Some(LEN_ACCEL),
        FrameKind::SimTruth => Some(LEN_SIM_TRUTH),
        FrameKind::CommandStatus => Some(LEN_COMMAND_STATUS),
        FrameKind::ControllerStatus => Some(LEN_CONTROLLER_STATUS),
        _ => None,
    };
    let bad_len = |expected| DecodeError::BadLength {
        id: raw,
        len: p.len(),
        expected,
    };
    match (kind, fixed) {
        (_, Some(n)) if p.len() != n => return Err(bad_len(n)),
        // 1..=3 voltages: 4, 6 or 8 bytes.
        (FrameKind::CommandVoltages(_), _)
            if !(p.len() >= 4
                && p.len() <= 2 + 2 * VOLTAGES_PER_FRAME
                && p.len().is_multiple_of(2)) =>
        {
            return Err(bad_len(2 + 2 * VOLTAGES_PER_FRAME));
        }
        (FrameKind::FdSensor, _) if p.len() < FD_SENSOR_HEADER_LEN + FD_SENSOR_BLOCK => {
            return Err(bad_len(FD_SENSOR_HEADER_LEN + FD_SENSOR_BLOCK));
        }
        (FrameKind::FdCommand, _) if p.len() < FD_HEADER_LEN + FD_COMMAND_BLOCK => {
            return Err(bad_len(FD_HEADER_LEN + FD_COMMAND_BLOCK));
        }
        _ => {}
    }
    let (Some(&received), Some(&counter)) = (p.first(), p.get(1)) else {
        return Err(bad_len(2));
    };
    let computed = frame_crc(raw, p);
    if computed != received {
        return Err(DecodeError::BadCrc {
            id: raw,
            received,
            computed,
        });
    }
    let message = match kind {
        FrameKind::MagnetSensor(k) => Message::MagnetSensor(MagnetSensor::decode(k, p)),
        FrameKind::Accel => Message::Accel(Accel::decode(p)),
        FrameKind::AccelFront => Message::AccelFront(Accel::decode(p)),
        FrameKind::SimTruth => Message::SimTruth(SimTruth::decode(p)),
        FrameKind::CommandStatus => Message::CommandStatus(CommandStatus::decode(p)),
        FrameKind::CommandVoltages(j) => Message::CommandVoltages(CommandVoltages::decode(j, p)),
        FrameKind::FdSensor => Message::FdSensor(FdSensor::decode(p)?),
        FrameKind::FdCommand => Message::FdCommand(FdCommand::decode(p)?),
        FrameKind::ControllerStatus => Message::ControllerStatus(ControllerStatus::decode(p)),
    };
    Ok(Decoded {
        kind,
        counter,
        message,
    })
}

#[cfg(feature = "std")]
impl std::error::Error for EncodeError {}

#[cfg(feature = "std")]
impl std::error::Error for DecodeError {}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small deterministic generator for payload bytes (xorshift32).
    fn bytes(seed: &mut u32, out: &mut [u8]) {
        for b in out.iter_mut() {
            *seed ^= *seed << 13;
            *seed ^= *seed >> 17;
            *seed ^= *seed << 5;
            *b = *seed as u8;
        }
    }

    #[test]
    fn word_reads_of_the_fd_sensor_frame_equal_the_generic_bit_extraction() {
        // Independent reference: `Scale::get` at the layout's bit positions (its own windowed
        // bit extraction), on arbitrary bytes — every raw value, the invalid markers included.
        let mut seed = 0x1234_5678;
        for k in 1..=MAX_MAGNETS {
            let len = fd_sensor_len(k).unwrap();
            for round in 0..2000 {
                let mut p = [0u8; 64];
                bytes(&mut seed, &mut p[..len]);
                if round % 7 == 0 {
                    // All-ones / minimum fields: the invalid markers.
                    p[..len].fill(if round % 2 == 0 { 0xFF } else { 0x00 });
                    p[6] = 0x80;
                }
                let p = &p[..len];
                let h = FdSensorHeader::read(p);
                let accel = scaling::ACCEL.decode_from(p, BIT_FD_ACCEL).unwrap();
                assert_eq!(
                    h.accel_mps2.to_bits(),
                    accel.to_bits(),
                    "k {k} round {round}"
                );
                assert_eq!(h.accel_flags, p[BYTE_FD_ACCEL_FLAGS]);
                let front = scaling::ACCEL.decode_from(p, BIT_FD_ACCEL_FRONT).unwrap();
                assert_eq!(
                    h.accel_front_mps2.to_bits(),
                    front.to_bits(),
                    "k {k} round {round}"
                );
                assert_eq!(h.accel_front_flags, p[BYTE_FD_ACCEL_FRONT_FLAGS]);
                assert_eq!(h.saturated_mask, p[BYTE_FD_SAT_MASK]);
                let mut n = 0;
                for (i, (g, c)) in fd_sensor_magnets(p, k).enumerate() {
                    let off = 8 * (FD_SENSOR_HEADER_LEN + FD_SENSOR_BLOCK * i);
                    let want_g = scaling::GAP.decode_from(p, off).unwrap();
                    let want_c = scaling::CURRENT
                        .decode_from(p, off + FD_CURRENT_OFFSET)
                        .unwrap();
                    assert_eq!(g.to_bits(), want_g.to_bits(), "k {k} magnet {i}");
                    assert_eq!(c.to_bits(), want_c.to_bits(), "k {k} magnet {i}");
                    n += 1;
                }
                assert_eq!(n, k);
            }
        }
    }

    #[test]
    fn byte_aligned_24_bit_reads_equal_the_generic_bit_extraction() {
        // Every byte offset of the 24-bit signals read by `get_i24` (accelerations, truth, the
        // LQR force), arbitrary bytes: the value `Scale::get` reads there, bit for bit.
        let mut seed = 0x0BAD_5EED;
        let scales = [
            scaling::ACCEL,
            scaling::TRUTH_DISP,
            scaling::TRUTH_VEL,
            scaling::LQR_FORCE,
        ];
        for round in 0..4000 {
            let mut p = [0u8; 12];
            bytes(&mut seed, &mut p);
            if round % 5 == 0 {
                p = [0, 0, 0, 0x80, 0, 0, 0x80, 0, 0, 0x80, 0, 0];
            }
            for byte in 0..=p.len() - 3 {
                for s in &scales {
                    let want = s.decode_from(&p, 8 * byte).unwrap();
                    assert_eq!(get_i24(&p, 8 * byte, s).to_bits(), want.to_bits());
                }
            }
        }
    }

    #[test]
    fn the_fd_sensor_check_gives_the_errors_of_decode() {
        // Frames of every length 0..=64 with a right or wrong CRC, right or wrong K: the
        // check without decoding and `decode` agree on the verdict.
        let mut seed = 0x9E37_79B9;
        for len in 0..=64usize {
            for round in 0..64 {
                let mut p = [0u8; 64];
                bytes(&mut seed, &mut p[..len]);
                if len > BYTE_FD_SENSOR_K && round % 2 == 0 {
                    p[BYTE_FD_SENSOR_K] = (round as u8 / 2) % 10;
                }
                if len > 0 && round % 4 != 3 {
                    p[0] = frame_crc(ID_FD_SENSOR, &p[..len]);
                }
                let Some(f) =
                    crate::can::RawFrame::new(StandardId::new(ID_FD_SENSOR).unwrap(), &p[..len])
                else {
                    continue;
                };
                let full = decode(&f);
                let checked = check_fd_sensor(f.data());
                match (full, checked) {
                    (Ok(d), Ok((counter, k))) => {
                        assert_eq!(d.counter, counter);
                        let Message::FdSensor(s) = d.message else {
                            panic!("not an FD sensor message")
                        };
                        assert_eq!(s.magnet_count as usize, k);
                    }
                    (Err(a), Err(b)) => assert_eq!(a, b, "len {len}"),
                    (a, b) => panic!("len {len}: decode {a:?}, check {b:?}"),
                }
            }
        }
    }

    #[test]
    fn closed_form_padding_equals_the_dlc_table() {
        for n in 0..=80 {
            let by_table = FD_LENGTHS.iter().copied().find(|&l| l >= n);
            assert_eq!(fd_padded_len(n), by_table, "n = {n}");
            assert_eq!(is_fd_len(n), FD_LENGTHS.contains(&n), "n = {n}");
        }
    }
}
