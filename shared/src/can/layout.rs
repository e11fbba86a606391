//! The protocol's frames as data: for K magnets on one bus mode, which messages are on the bus,
//! their identifiers, lengths, senders and every signal's start bit, width and scaling.
//!
//! Built from the same constants and [`Scale`]s the codec ([`super::frames`],
//! [`super::handshake`]) packs with, so a description rendered from it (the DBC files that
//! `host-sim dbc` writes) cannot drift from what is sent. No heap: a message's signals are a
//! fixed-capacity list.

use heapless::Vec;

use super::BusMode;
use super::frames::{self, FrameKind};
use super::handshake;
use super::param_change;
use super::scaling::{self, Scale};
use crate::MAX_MAGNETS;

/// Most signals of one message (the FD sensor frame at K = 8: 10 + 2·8).
pub const MAX_SIGNALS: usize = 26;
/// Most messages of one description ([`Bus::Reference`] at K = 8).
pub const MAX_MESSAGES: usize = 28;

/// Which bus a description is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bus {
    /// What one bus in this mode carries: every frame in that mode's format.
    Mode(BusMode),
    /// Every message of both modes (the protocol reference): classic layouts as classic
    /// frames, FD layouts and the mode-independent frames as FD frames.
    Reference,
}

/// A node of the bus.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Node {
    /// The onboard controller.
    Controller,
    /// Magnet amplifier k (classic sensor frames).
    Amp(u8),
    /// The accelerometer node (classic).
    AccelNode,
    /// The front accelerometer node, at the leading magnet (classic).
    AccelFrontNode,
    /// The magnet control unit (FD sensor frame).
    MagnetUnit,
    /// The LQR actuator.
    LqrActuator,
    /// The simulator / host.
    PlantSim,
}

/// Who reads a message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Receivers {
    /// The controller.
    Controller,
    /// The K amplifiers and the LQR actuator.
    Actuators,
    /// The simulator / host.
    PlantSim,
}

/// How a signal's raw value is read.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Value {
    /// A physical value with its scaling, range and invalid marker.
    Scaled(Scale),
    /// An unsigned integer of `bits` bits: physical = raw · `factor`, documented range
    /// `[0, max]` (raw units).
    Raw {
        /// Width \[bits\].
        bits: u8,
        /// Physical value of one raw step.
        factor: u32,
        /// Largest raw value of the documented range.
        max: u32,
    },
}

impl Value {
    /// Width on the wire \[bits\].
    pub fn bits(&self) -> u8 {
        match self {
            Self::Scaled(s) => s.bits,
            Self::Raw { bits, .. } => *bits,
        }
    }
}

/// One signal: name (with the magnet or voltage index appended when `index` is set), start bit
/// (Intel order), value, unit and a comment (`{k}` stands for the index).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Signal {
    /// Base name, e.g. `Gap`.
    pub name: &'static str,
    /// Index appended to the name (`Gap3`), if any.
    pub index: Option<u8>,
    /// Start bit, Intel (little-endian) order.
    pub start_bit: u16,
    /// Scaling.
    pub value: Value,
    /// Unit.
    pub unit: &'static str,
    /// Comment; `{k}` is replaced by the index.
    pub comment: &'static str,
}

/// One message: identifier, name, payload length, sender, receivers, frame format, signals.
#[derive(Clone, Debug, PartialEq)]
pub struct Message {
    /// 11-bit identifier.
    pub id: u16,
    /// Name; `{k}` is replaced by `index`.
    pub name: &'static str,
    /// Index of the amplifier / voltage group the message belongs to, if any.
    pub index: Option<u8>,
    /// Payload length \[bytes\].
    pub len: usize,
    /// Sender.
    pub sender: Node,
    /// Readers.
    pub receivers: Receivers,
    /// Sent as a CAN FD frame.
    pub fd: bool,
    /// What the message is.
    pub comment: &'static str,
    /// Signals in start-bit order.
    pub signals: Vec<Signal, MAX_SIGNALS>,
}

const CRC_COMMENT: &str =
    "CRC-8 SAE J1850 (poly 0x1D, init 0xFF, xorout 0xFF) over [id & 0xFF, id >> 8, bytes 1..]";
const COUNTER_COMMENT: &str = "Rolling counter = tick mod 256";

const fn raw(bits: u8, max: u32) -> Value {
    Value::Raw {
        bits,
        factor: 1,
        max,
    }
}

const fn sig(name: &'static str, start: usize, value: Value, unit: &'static str) -> Signal {
    Signal {
        name,
        index: None,
        start_bit: start as u16,
        value,
        unit,
        comment: "",
    }
}

impl Signal {
    fn about(mut self, comment: &'static str) -> Self {
        self.comment = comment;
        self
    }

    fn at(mut self, index: usize) -> Self {
        self.index = Some(index as u8);
        self
    }
}

impl Message {
    fn new(id: u16, name: &'static str, len: usize, sender: Node, receivers: Receivers) -> Self {
        Self {
            id,
            name,
            index: None,
            len,
            sender,
            receivers,
            fd: false,
            comment: "",
            signals: Vec::new(),
        }
    }

    /// Add a signal (a full list only drops it; [`MAX_SIGNALS`] covers every message).
    fn with(mut self, s: Signal) -> Self {
        let _ = self.signals.push(s);
        self
    }

    /// The CRC and rolling counter every protocol frame starts with.
    fn header(self) -> Self {
        self.with(sig("CRC", 0, raw(8, 255), "").about(CRC_COMMENT))
            .with(sig("Counter", 8, raw(8, 255), "").about(COUNTER_COMMENT))
    }

    fn about(mut self, comment: &'static str) -> Self {
        self.comment = comment;
        self
    }
}

fn flag(name: &'static str, bit: usize, comment: &'static str) -> Signal {
    sig(name, bit, raw(1, 1), "").about(comment)
}

fn magnet_sensor(k: usize) -> Message {
    let mut m = Message::new(
        frames::ID_MAGNET_SENSOR_BASE + k as u16,
        "MAG{k}_SENSOR",
        frames::LEN_MAGNET_SENSOR,
        Node::Amp(k as u8),
        Receivers::Controller,
    )
    .about("Classic: amplifier {k} reading (gap, coil current)")
    .header()
    .with(
        sig("Gap", frames::BIT_GAP, Value::Scaled(scaling::GAP), "m")
            .about("Levitation gap h_k (Eq. 2)"),
    )
    .with(
        sig(
            "Current",
            frames::BIT_CURRENT,
            Value::Scaled(scaling::CURRENT),
            "A",
        )
        .about("Coil current i_k"),
    )
    .with(flag(
        "GapSat",
        8 * frames::BYTE_MAGNET_FLAGS,
        "Gap saturated on encode",
    ))
    .with(flag(
        "CurrentSat",
        8 * frames::BYTE_MAGNET_FLAGS + 1,
        "Current saturated on encode",
    ));
    m.index = Some(k as u8);
    m
}

fn accel() -> Message {
    Message::new(
        frames::ID_ACCEL,
        "ACCEL",
        frames::LEN_ACCEL,
        Node::AccelNode,
        Receivers::Controller,
    )
    .about("Classic: car-body vertical acceleration (positive up, gravity removed)")
    .header()
    .with(
        sig(
            "Accel",
            frames::BIT_ACCEL,
            Value::Scaled(scaling::ACCEL),
            "m/s^2",
        )
        .about("Car-body vertical acceleration"),
    )
    .with(flag(
        "AccelSat",
        8 * frames::BYTE_ACCEL_FLAGS,
        "Acceleration saturated on encode",
    ))
    .with(flag(
        "AccelValid",
        8 * frames::BYTE_ACCEL_FLAGS + 1,
        "Reading valid",
    ))
}

fn accel_front() -> Message {
    Message::new(
        frames::ID_ACCEL_FRONT,
        "ACCEL_FRONT",
        frames::LEN_ACCEL,
        Node::AccelFrontNode,
        Receivers::Controller,
    )
    .about("Classic: car-body vertical acceleration at the leading magnet d_1 (u_v'' + d_1 theta_v'', positive up, gravity removed)")
    .header()
    .with(
        sig(
            "AccelFront",
            frames::BIT_ACCEL,
            Value::Scaled(scaling::ACCEL),
            "m/s^2",
        )
        .about("Car-body vertical acceleration at the leading magnet"),
    )
    .with(flag(
        "AccelFrontSat",
        8 * frames::BYTE_ACCEL_FLAGS,
        "Acceleration saturated on encode",
    ))
    .with(flag(
        "AccelFrontValid",
        8 * frames::BYTE_ACCEL_FLAGS + 1,
        "Reading valid",
    ))
}

fn sim_truth() -> Message {
    Message::new(
        frames::ID_SIM_TRUTH,
        "SIM_TRUTH",
        frames::LEN_SIM_TRUTH,
        Node::PlantSim,
        Receivers::Controller,
    )
    .about(
        "SIMULATION ONLY: plant truth for the ideal-state estimator; never sent by real hardware",
    )
    .header()
    .with(
        sig(
            "TruthDisp",
            frames::BIT_TRUTH_DISP,
            Value::Scaled(scaling::TRUTH_DISP),
            "m",
        )
        .about("SIMULATION ONLY: car midpoint displacement u_v"),
    )
    .with(
        sig(
            "TruthVel",
            frames::BIT_TRUTH_VEL,
            Value::Scaled(scaling::TRUTH_VEL),
            "m/s",
        )
        .about("SIMULATION ONLY: car midpoint velocity du_v/dt"),
    )
}

fn controller_status() -> Message {
    let cycles = Value::Raw {
        bits: 16,
        factor: frames::CYCLES_PER_COUNT,
        max: u16::MAX as u32,
    };
    let at = |i: usize| 8 * (frames::BYTE_CYCLES + 2 * i);
    Message::new(frames::ID_CONTROLLER_STATUS, "CONTROLLER_STATUS", frames::LEN_CONTROLLER_STATUS, Node::Controller, Receivers::PlantSim)
        .about("Diagnostics, board images only: core cycles per control tick (DWT CYCCNT) over the last 100 ticks, sent at 10 Hz; classic-sized so it fits either bus mode")
        .header()
        .with(sig("CyclesMin", at(0), cycles, "cycles").about("Fewest core cycles of one control tick in the window (rounded up to 4, saturated)"))
        .with(sig("CyclesMean", at(1), cycles, "cycles").about("Mean core cycles per control tick in the window (rounded up to 4, saturated)"))
        .with(sig("CyclesMax", at(2), cycles, "cycles").about("Most core cycles of one control tick in the window (rounded up to 4, saturated)"))
}

/// The 16-bit status word at `bit`: bits 0–14 and the encode-saturated bit 15.
fn status_word(m: Message, bit: usize, sat_comment: &'static str) -> Message {
    m.with(sig("Status", bit, raw(15, 0x7FFF), "").about("CommandSample.status bits 0-14"))
        .with(flag("EncodeSat", bit + 15, sat_comment))
}

fn command_status() -> Message {
    let m = Message::new(
        frames::ID_COMMAND_STATUS,
        "CMD_STATUS",
        frames::LEN_COMMAND_STATUS,
        Node::Controller,
        Receivers::Actuators,
    )
    .about("Classic: LQR actuator force and controller status")
    .header()
    .with(
        sig(
            "LqrForce",
            frames::BIT_STATUS_FORCE,
            Value::Scaled(scaling::LQR_FORCE),
            "N",
        )
        .about("LQR actuator force g (Eq. 14), positive up"),
    );
    status_word(
        m,
        8 * frames::BYTE_STATUS_WORD,
        "A value of this tick's command was saturated on encode",
    )
}

fn command_voltages(group: usize, k: usize) -> Option<Message> {
    let len = frames::voltage_frame_len(group, k)?;
    let mut m = Message::new(
        frames::ID_COMMAND_VOLTAGE_BASE + group as u16,
        "CMD_VOLTAGE_{k}",
        len,
        Node::Controller,
        Receivers::Actuators,
    )
    .about("Classic: coil voltages of one group of three magnets")
    .header();
    m.index = Some(group as u8);
    for i in 0..(len - 2) / 2 {
        let v = sig(
            "Voltage",
            frames::BIT_GROUP_VOLTAGE + 16 * i,
            Value::Scaled(scaling::VOLTAGE),
            "V",
        );
        m = m.with(
            v.at(group * frames::VOLTAGES_PER_FRAME + i)
                .about("Coil voltage V_{k} (Eqs. 4-5)"),
        );
    }
    Some(m)
}

fn fd_sensor(k: usize) -> Option<Message> {
    let len = frames::fd_sensor_len(k)?;
    let mut m = Message::new(
        frames::ID_FD_SENSOR,
        "FD_SENSOR",
        len,
        Node::MagnetUnit,
        Receivers::Controller,
    )
    .about("CAN FD: all magnets + both accelerometers; length 12+5K padded to a DLC length")
    .header()
    .with(
        sig(
            "MagnetCount",
            8 * frames::BYTE_FD_SENSOR_K,
            raw(8, MAX_MAGNETS as u32),
            "",
        )
        .about("K"),
    )
    .with(flag(
        "AccelSat",
        8 * frames::BYTE_FD_ACCEL_FLAGS,
        "Acceleration saturated on encode",
    ))
    .with(flag(
        "AccelValid",
        8 * frames::BYTE_FD_ACCEL_FLAGS + 1,
        "Reading valid",
    ))
    .with(
        sig(
            "Accel",
            frames::BIT_FD_ACCEL,
            Value::Scaled(scaling::ACCEL),
            "m/s^2",
        )
        .about("Car-body vertical acceleration"),
    )
    .with(
        sig("SatMask", 8 * frames::BYTE_FD_SAT_MASK, raw(8, 255), "")
            .about("Bit k: magnet k had a saturated value"),
    )
    .with(
        sig(
            "AccelFront",
            frames::BIT_FD_ACCEL_FRONT,
            Value::Scaled(scaling::ACCEL),
            "m/s^2",
        )
        .about("Car-body vertical acceleration at the leading magnet"),
    )
    .with(flag(
        "AccelFrontSat",
        8 * frames::BYTE_FD_ACCEL_FRONT_FLAGS,
        "Front acceleration saturated on encode",
    ))
    .with(flag(
        "AccelFrontValid",
        8 * frames::BYTE_FD_ACCEL_FRONT_FLAGS + 1,
        "Front reading valid",
    ));
    m.fd = true;
    for i in 0..k {
        let off = 8 * (frames::FD_SENSOR_HEADER_LEN + frames::FD_SENSOR_BLOCK * i);
        let gap = sig("Gap", off, Value::Scaled(scaling::GAP), "m")
            .at(i)
            .about("Gap h_{k}");
        let cur = sig(
            "Current",
            off + frames::FD_CURRENT_OFFSET,
            Value::Scaled(scaling::CURRENT),
            "A",
        );
        m = m.with(gap).with(cur.at(i).about("Coil current i_{k}"));
    }
    Some(m)
}

fn fd_command(k: usize) -> Option<Message> {
    let len = frames::fd_command_len(k)?;
    let m = Message::new(
        frames::ID_FD_COMMAND,
        "FD_COMMAND",
        len,
        Node::Controller,
        Receivers::Actuators,
    )
    .about("CAN FD: all coil voltages + LQR force + status; length 8+2K padded to a DLC length")
    .header();
    let mut m = status_word(
        m,
        8 * frames::BYTE_FD_STATUS,
        "A value was saturated on encode",
    )
    .with(
        sig(
            "LqrForce",
            frames::BIT_FD_FORCE,
            Value::Scaled(scaling::LQR_FORCE),
            "N",
        )
        .about("LQR actuator force g (Eq. 14)"),
    )
    .with(
        sig(
            "MagnetCount",
            8 * frames::BYTE_FD_COMMAND_K,
            raw(8, MAX_MAGNETS as u32),
            "",
        )
        .about("K"),
    );
    m.fd = true;
    for i in 0..k {
        let bit = 8 * (frames::FD_HEADER_LEN + frames::FD_COMMAND_BLOCK * i);
        let v = sig("Voltage", bit, Value::Scaled(scaling::VOLTAGE), "V");
        m = m.with(v.at(i).about("Coil voltage V_{k}"));
    }
    Some(m)
}

/// The four handshake frames ([`handshake::encode_summary`], [`handshake::encode_item`]).
fn handshake_frames() -> [Message; 4] {
    let summary = |id, name, sender, receivers, comment| {
        Message::new(id, name, handshake::LEN_CFG, sender, receivers)
            .about(comment)
            .with(sig("CRC", 0, raw(8, 255), "").about(CRC_COMMENT))
            .with(sig("Version", 8, raw(8, 255), ""))
            .with(sig("MagnetCount", 16, raw(8, 255), ""))
            .with(sig("ItemCount", 24, raw(8, 255), ""))
            .with(sig("Digest", 32, raw(32, u32::MAX), "").about("FNV-1a 32 over the handshake version and the configuration items (ControllerParams + protocol configuration + sample version)"))
    };
    let item = |id, name, sender, receivers, comment| {
        Message::new(id, name, handshake::LEN_CFG, sender, receivers)
            .about(comment)
            .with(sig("CRC", 0, raw(8, 255), "").about(CRC_COMMENT))
            .with(sig("Index", 8, raw(8, 255), ""))
            .with(sig("ItemCount", 16, raw(8, 255), ""))
            .with(sig("Reserved", 24, raw(8, 0), ""))
            .with(sig("Value", 32, raw(32, u32::MAX), ""))
    };
    [
        summary(
            handshake::ID_CFG_REQUEST,
            "CFG_REQUEST",
            Node::PlantSim,
            Receivers::Controller,
            "Handshake before the first tick: the plant side's configuration summary (shared/src/can/handshake.rs), repeated every 200 ms until answered",
        ),
        summary(
            handshake::ID_CFG_RESPONSE,
            "CFG_RESPONSE",
            Node::Controller,
            Receivers::PlantSim,
            "Handshake: the controller's configuration summary, answering CFG_REQUEST",
        ),
        item(
            handshake::ID_CFG_ITEM_PLANT,
            "CFG_ITEM_PLANT",
            Node::PlantSim,
            Receivers::Controller,
            "Handshake after a digest mismatch: one item of the plant side's configuration (Index in handshake::Item::ALL order; Value = f32 bits or integer)",
        ),
        item(
            handshake::ID_CFG_ITEM_CONTROLLER,
            "CFG_ITEM_CONTROLLER",
            Node::Controller,
            Receivers::PlantSim,
            "Handshake after a digest mismatch: one item of the controller's configuration",
        ),
    ]
}

/// The three live parameter-change frames ([`param_change::encode_item`],
/// [`param_change::encode_commit`], [`param_change::encode_ack`]).
fn param_frames() -> [Message; 3] {
    let len = param_change::LEN_PARAM;
    let crc = || sig("CRC", 0, raw(8, 255), "").about(CRC_COMMENT);
    let tick = || {
        sig("Tick", 16, raw(16, u32::from(u16::MAX)), "")
            .about("Low 16 bits of the tick the change applies at")
    };
    let digest = |about| sig("Digest", 32, raw(32, u32::MAX), "").about(about);
    [
        Message::new(
            param_change::ID_PARAM_ITEM,
            "PARAM_ITEM",
            len,
            Node::PlantSim,
            Receivers::Controller,
        )
        .about("Live parameter change (shared/src/can/param_change.rs): one changed item of the new configuration set (Index in handshake::Item::ALL order; Value = f32 bits or integer), a few per tick next to the sensor frames")
        .with(crc())
        .with(sig("Index", 8, raw(8, 255), ""))
        .with(sig("ItemCount", 16, raw(8, 255), ""))
        .with(sig("Seq", 24, raw(8, 255), "").about("Transfer number (the commit's)"))
        .with(sig("Value", 32, raw(32, u32::MAX), "")),
        Message::new(
            param_change::ID_PARAM_COMMIT,
            "PARAM_COMMIT",
            len,
            Node::PlantSim,
            Receivers::Controller,
        )
        .about("Live parameter change: the transfer is complete; the controller applies the staged set before stepping Tick, or rejects it (digest mismatch: an item lost or corrupt) and changes nothing")
        .with(crc())
        .with(sig("Seq", 8, raw(8, 255), "").about("Transfer number (its items')"))
        .with(tick())
        .with(digest("FNV-1a 32 of the whole new configuration set (as CFG_REQUEST's)")),
        Message::new(
            param_change::ID_PARAM_ACK,
            "PARAM_ACK",
            len,
            Node::Controller,
            Receivers::PlantSim,
        )
        .about("Live parameter change: the controller's answer to PARAM_COMMIT")
        .with(crc())
        .with(sig("Status", 8, raw(8, 1), "").about("0 applied at Tick, 1 rejected (nothing changed)"))
        .with(tick())
        .with(digest("FNV-1a 32 of the configuration set the controller runs now")),
    ]
}

/// Every message on `bus` with `k` magnets, in identifier order within the sensor, status,
/// command and handshake groups; None unless 1 ≤ `k` ≤ [`MAX_MAGNETS`].
pub fn messages(k: usize, bus: Bus) -> Option<Vec<Message, MAX_MESSAGES>> {
    if !(1..=MAX_MAGNETS).contains(&k) {
        return None;
    }
    let classic = matches!(bus, Bus::Mode(BusMode::Classic) | Bus::Reference);
    let fd = matches!(bus, Bus::Mode(BusMode::Fd) | Bus::Reference);
    let mut out: Vec<Message, MAX_MESSAGES> = Vec::new();
    let mut add = |m: Message| {
        let _ = out.push(m);
    };
    if classic {
        (0..k).for_each(|i| add(magnet_sensor(i)));
        add(accel());
        add(accel_front());
    }
    let shared = [sim_truth(), controller_status()];
    let shared_fd = bus != Bus::Mode(BusMode::Classic);
    for mut m in shared {
        m.fd = shared_fd;
        add(m);
    }
    if classic {
        add(command_status());
        (0..frames::MAX_VOLTAGE_FRAMES)
            .filter_map(|j| command_voltages(j, k))
            .for_each(&mut add);
    }
    if fd {
        add(fd_sensor(k)?);
        add(fd_command(k)?);
    }
    for mut m in handshake_frames().into_iter().chain(param_frames()) {
        m.fd = shared_fd;
        add(m);
    }
    Some(out)
}

/// The frame kind of a message's identifier ([`None`] for the handshake and parameter-change
/// frames).
pub fn frame_kind(m: &Message) -> Option<FrameKind> {
    FrameKind::from_id(m.id)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_signal_fits_its_frame_and_none_overlap() {
        for k in 1..=MAX_MAGNETS {
            for bus in [
                Bus::Mode(BusMode::Classic),
                Bus::Mode(BusMode::Fd),
                Bus::Reference,
            ] {
                for m in messages(k, bus).unwrap() {
                    let mut used = [false; 512];
                    for s in &m.signals {
                        let (a, n) = (s.start_bit as usize, s.value.bits() as usize);
                        assert!(a + n <= 8 * m.len, "{} {} k={k}", m.name, s.name);
                        for b in &mut used[a..a + n] {
                            assert!(!*b, "{} {} overlaps, k={k}", m.name, s.name);
                            *b = true;
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn fd_lengths_follow_the_codec() {
        let m = messages(4, Bus::Mode(BusMode::Fd)).unwrap();
        let len = |id| m.iter().find(|m| m.id == id).map(|m| m.len);
        assert_eq!(len(frames::ID_FD_SENSOR), Some(32));
        assert_eq!(len(frames::ID_FD_COMMAND), Some(16));
        assert!(m.iter().all(|m| m.fd));
        assert!(
            m.iter()
                .all(|m| frames::FrameKind::from_id(m.id).is_none_or(|k| k != FrameKind::Accel))
        );
    }
}
