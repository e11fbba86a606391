//! The configuration handshake: before the first tick the plant side and the controller prove
//! that they agree on everything the control loop depends on (issue 12 item 4).
//!
//! What must agree is one [`ConfigSet`]: the sample layout version, the protocol configuration
//! (magnet count, bus mode, which optional nodes send) and every [`ControllerParams`] field
//! (magnet positions d_k, control period, γ0, h0, V0, the PID gains of Eq. 5, the LQR gains of
//! Eq. 14, the safety limits, the estimator). Each item is one 32-bit word (an `f32`'s bits, an
//! integer or a flag), in the fixed order of [`Item::ALL`]; the set's [`ConfigSet::digest`] is
//! FNV-1a over the version and the words.
//!
//! On CAN (`docs/can-protocol.md`, `hil-configs/maglev.dbc`):
//! 1. the plant side sends [`ID_CFG_REQUEST`] `{version, K, item count, digest}` (repeated every
//!    200 ms until answered, as a controller may not be listening yet);
//! 2. the controller answers [`ID_CFG_RESPONSE`] with its own `{version, K, count, digest}`;
//! 3. equal digests: agreed, the first tick follows. Different: both sides send every item
//!    ([`ID_CFG_ITEM_PLANT`], [`ID_CFG_ITEM_CONTROLLER`]: `{index, count, value}`), and each names
//!    the first differing item ([`Mismatch`], e.g. `magnet_count: plant 4, controller 2`).
//!
//! iceoryx2 carries the whole [`ConfigSet`] in one payload each way (the same comparison).
//! The state machines ([`Initiator`], [`Responder`]) do no I/O, allocate nothing and never panic,
//! so the same code can run on the MCU.

use embedded_can::{Frame, Id, StandardId};

use super::ProtocolConfig;
use super::crc::frame_crc;
use crate::params::ControllerParams;
use crate::{MAX_MAGNETS, SAMPLE_VERSION};

/// Plant side → controller: the plant's summary `{version, K, count, digest}`.
pub const ID_CFG_REQUEST: u16 = 0x700;
/// Controller → plant side: the controller's summary.
pub const ID_CFG_RESPONSE: u16 = 0x701;
/// Plant side → controller: one item of the plant's set (after a digest mismatch).
pub const ID_CFG_ITEM_PLANT: u16 = 0x702;
/// Controller → plant side: one item of the controller's set (after a digest mismatch).
pub const ID_CFG_ITEM_CONTROLLER: u16 = 0x703;
/// Length of every handshake frame [bytes] (classic-sized; FD buses carry it as an FD frame).
pub const LEN_CFG: usize = 8;

/// Version of the handshake and its item list; bump when [`Item::ALL`] changes.
pub const HANDSHAKE_VERSION: u8 = 4;

/// How an item's word is read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// `f32` bits.
    F32,
    /// An unsigned integer.
    U32,
    /// 0 or 1.
    Flag,
    /// [`super::BusMode`]: 0 classic, 1 FD.
    Mode,
}

macro_rules! items {
    ($($variant:ident = $name:literal, $kind:ident;)*) => {
        /// One thing both ends must agree on, named by its scenario path where it has one.
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        #[repr(u8)]
        pub enum Item { $(#[doc = $name] $variant,)* }

        impl Item {
            /// Every item, in wire order (the index is the position here).
            pub const ALL: &'static [Item] = &[$(Item::$variant,)*];

            /// The name used in a mismatch error.
            pub const fn name(self) -> &'static str {
                match self { $(Item::$variant => $name,)* }
            }

            /// How its word is read.
            pub const fn kind(self) -> Kind {
                match self { $(Item::$variant => Kind::$kind,)* }
            }
        }
    };
}

items! {
    SampleVersion = "sample_version", U32;
    MagnetCount = "magnet_count", U32;
    BusMode = "can.fd", Mode;
    AccelNode = "can.accel_node", Flag;
    SimTruth = "can.sim_truth (controller.estimator = ideal)", Flag;
    ControlPeriod = "sim.control_period_s", F32;
    Position0 = "vehicle.magnet_positions_m[0]", F32;
    Position1 = "vehicle.magnet_positions_m[1]", F32;
    Position2 = "vehicle.magnet_positions_m[2]", F32;
    Position3 = "vehicle.magnet_positions_m[3]", F32;
    Position4 = "vehicle.magnet_positions_m[4]", F32;
    Position5 = "vehicle.magnet_positions_m[5]", F32;
    Position6 = "vehicle.magnet_positions_m[6]", F32;
    Position7 = "vehicle.magnet_positions_m[7]", F32;
    Gamma0 = "gamma0_apm (i0/h0)", F32;
    NominalGap = "magnets.nominal_gap_m", F32;
    BiasVoltage = "bias_voltage_v (V0 = R0 i0)", F32;
    Kp = "controller.kp", F32;
    Ki = "controller.ki", F32;
    Kd = "controller.kd", F32;
    DerivativeFilter = "controller.derivative_filter_s", F32;
    VoltageMin = "magnets.voltage_min_v", F32;
    VoltageMax = "magnets.voltage_max_v", F32;
    TotalMass = "total_mass_kg (M0)", F32;
    LqrKPos = "controller.lqr.chi (LQR position gain)", F32;
    LqrKVel = "LQR velocity gain sqrt(2 M0 chi)", F32;
    LqrForceLimit = "controller.lqr.force_limit_n", F32;
    IdealState = "controller.estimator (ideal)", Flag;
    GapMin = "controller.safety.gap_min_m", F32;
    GapMax = "controller.safety.gap_max_m", F32;
    CurrentMax = "controller.safety.current_max_a", F32;
    HoldTicks = "controller.safety.hold_ticks", U32;
    SafeVoltage = "controller.safety.safe_voltage_v", F32;
    Ramp = "controller.safety.ramp_s", F32;
    RecoverTicks = "controller.safety.recover_ticks", U32;
    EstimatorBandwidth = "controller.estimator_bandwidth_hz", F32;
    GapLaw = "controller.law (gap)", Flag;
    GapKInt = "controller.gap.gains[0] (k_int)", F32;
    GapKGap = "controller.gap.gains[1] (k_gap)", F32;
    GapKVel = "controller.gap.gains[2] (k_vel)", F32;
    GapKAcc = "controller.gap.gains[3] (k_acc)", F32;
    GapKPrev = "controller.gap.gains[4] (k_prev)", F32;
    GapFluxTau = "controller.gap.flux_tau_s", F32;
    GapAccelLimit = "controller.gap.accel_limit_mps2", F32;
    Resistance = "magnets.resistance_ohm", F32;
    Inductance = "inductance_hm (Gamma0)", F32;
    Kappa0 = "kappa0 (f0 (h0/i0)^2 / K)", F32;
    PitchInertia = "pitch_inertia_kgm2 (I_vT)", F32;
    GapForceObserver = "controller.gap.force_observer_hz", F32;
    GapPreviewSpeed = "speed_kmh (controller.gap.preview_scale > 0 or bowl_preview_scale > 0)", F32;
    GapPreviewTime = "controller.gap.preview_scale (k_vel/k_gap)", F32;
    GapBowlSpanLength = "guideway.span_length_m (controller.gap.bowl_preview_scale > 0)", F32;
    GapBowlSpans = "guideway.spans (controller.gap.bowl_preview_scale > 0)", U32;
    GapBowlRigidity = "guideway.flexural_rigidity_nm2 (controller.gap.bowl_preview_scale > 0)", F32;
    GapBowlStart = "-(vehicle.length_m/2 + guideway.approach_length_m) (controller.gap.bowl_preview_scale > 0)", F32;
    GapBowlPreviewTime = "controller.gap.bowl_preview_scale (k_vel/k_gap)", F32;
    GapBowlFollow = "controller.gap.bowl_follow", F32;
}

/// Number of items of [`HANDSHAKE_VERSION`].
pub const ITEM_COUNT: usize = 57;
const _: () = assert!(Item::ALL.len() == ITEM_COUNT);
const _: () = assert!(ITEM_COUNT < 64, "the item collector is a u64 bit set");
const _: () = assert!(MAX_MAGNETS == 8, "one position item per magnet slot");

/// A word of `item`, formatted by its kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Value {
    /// The item.
    pub item: Item,
    /// Its raw word.
    pub word: u32,
}

impl core::fmt::Display for Value {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.item.kind() {
            Kind::F32 => write!(f, "{}", f32::from_bits(self.word)),
            Kind::U32 => write!(f, "{}", self.word),
            Kind::Flag => f.write_str(if self.word != 0 { "true" } else { "false" }),
            Kind::Mode => f.write_str(if self.word != 0 { "true" } else { "false" }),
        }
    }
}

/// Everything both ends must agree on, one word per [`Item`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(C)]
pub struct ConfigSet {
    /// [`HANDSHAKE_VERSION`] of the sender.
    pub version: u32,
    /// The words, in [`Item::ALL`] order.
    pub words: [u32; ITEM_COUNT],
}

impl ConfigSet {
    /// The set of a controller built from `p` on a bus configured as `cfg`.
    pub fn new(p: &ControllerParams, cfg: &ProtocolConfig) -> Self {
        let mut words = [0u32; ITEM_COUNT];
        for (w, item) in words.iter_mut().zip(Item::ALL.iter()) {
            *w = word_of(*item, p, cfg);
        }
        Self {
            version: u32::from(HANDSHAKE_VERSION),
            words,
        }
    }

    /// FNV-1a (32 bit) over the version and the words, little-endian.
    pub fn digest(&self) -> u32 {
        let mut h: u32 = 0x811C_9DC5;
        let mut feed = |w: u32| {
            for b in w.to_le_bytes() {
                h ^= u32::from(b);
                h = h.wrapping_mul(0x0100_0193);
            }
        };
        feed(self.version);
        for w in self.words {
            feed(w);
        }
        h
    }

    /// The magnet count item.
    pub fn magnet_count(&self) -> u32 {
        self.words
            .get(Item::MagnetCount as usize)
            .copied()
            .unwrap_or(0)
    }

    /// `self` with the controller parameters of `p` (the protocol items — sample version,
    /// magnet count, bus mode, optional nodes — kept): the set a controller runs after a live
    /// parameter change ([`super::param_change`]).
    pub fn with_params(&self, p: &ControllerParams) -> Self {
        let mut next = *self;
        for (w, item) in next.words.iter_mut().zip(Item::ALL.iter()) {
            if let (false, Some(v)) = (is_protocol_item(*item), param_word(*item, p)) {
                *w = v;
            }
        }
        next
    }

    /// The [`ControllerParams`] these words encode (the inverse of [`ConfigSet::new`] for
    /// every parameter item); None if the version is not [`HANDSHAKE_VERSION`] or the magnet
    /// count is outside 1..=[`MAX_MAGNETS`].
    pub fn params(&self) -> Option<ControllerParams> {
        if self.version != u32::from(HANDSHAKE_VERSION) {
            return None;
        }
        let w = |i: Item| self.words.get(i as usize).copied().unwrap_or(0);
        let f = |i: Item| f32::from_bits(w(i));
        let k = w(Item::MagnetCount) as usize;
        if !(1..=MAX_MAGNETS).contains(&k) {
            return None;
        }
        let positions = [
            Item::Position0,
            Item::Position1,
            Item::Position2,
            Item::Position3,
            Item::Position4,
            Item::Position5,
            Item::Position6,
            Item::Position7,
        ];
        let mut magnet_positions_m = [0.0f32; MAX_MAGNETS];
        for (d, i) in magnet_positions_m.iter_mut().zip(positions) {
            *d = f(i);
        }
        Some(ControllerParams {
            magnet_count: k,
            period_s: f(Item::ControlPeriod),
            gamma0_apm: f(Item::Gamma0),
            nominal_gap_m: f(Item::NominalGap),
            bias_voltage_v: f(Item::BiasVoltage),
            kp: f(Item::Kp),
            ki: f(Item::Ki),
            kd: f(Item::Kd),
            derivative_filter_s: f(Item::DerivativeFilter),
            voltage_min_v: f(Item::VoltageMin),
            voltage_max_v: f(Item::VoltageMax),
            magnet_positions_m,
            total_mass_kg: f(Item::TotalMass),
            lqr_k_pos_npm: f(Item::LqrKPos),
            lqr_k_vel_nspm: f(Item::LqrKVel),
            lqr_force_limit_n: f(Item::LqrForceLimit),
            ideal_state: w(Item::IdealState) != 0,
            gap_min_m: f(Item::GapMin),
            gap_max_m: f(Item::GapMax),
            current_max_a: f(Item::CurrentMax),
            hold_ticks: w(Item::HoldTicks),
            safe_voltage_v: f(Item::SafeVoltage),
            ramp_s: f(Item::Ramp),
            recover_ticks: w(Item::RecoverTicks),
            estimator_bandwidth_hz: f(Item::EstimatorBandwidth),
            gap_law: w(Item::GapLaw) != 0,
            gap_k_int: f(Item::GapKInt),
            gap_k_gap: f(Item::GapKGap),
            gap_k_vel: f(Item::GapKVel),
            gap_k_acc: f(Item::GapKAcc),
            gap_k_prev: f(Item::GapKPrev),
            gap_flux_tau_s: f(Item::GapFluxTau),
            gap_accel_limit_mps2: f(Item::GapAccelLimit),
            resistance_ohm: f(Item::Resistance),
            inductance_hm: f(Item::Inductance),
            kappa0: f(Item::Kappa0),
            pitch_inertia_kgm2: f(Item::PitchInertia),
            gap_force_observer_hz: f(Item::GapForceObserver),
            gap_preview_speed_mps: f(Item::GapPreviewSpeed),
            gap_preview_s: f(Item::GapPreviewTime),
            gap_bowl_span_length_m: f(Item::GapBowlSpanLength),
            gap_bowl_spans: w(Item::GapBowlSpans),
            gap_bowl_flexural_rigidity_nm2: f(Item::GapBowlRigidity),
            gap_bowl_start_m: f(Item::GapBowlStart),
            gap_bowl_preview_s: f(Item::GapBowlPreviewTime),
            gap_bowl_follow: f(Item::GapBowlFollow),
        })
    }

    /// The summary both sides send first.
    pub fn summary(&self) -> Summary {
        Summary {
            version: self.version as u8,
            magnet_count: self.magnet_count() as u8,
            item_count: ITEM_COUNT as u8,
            digest: self.digest(),
        }
    }
}

/// The word of `item`. `p` is taken apart field by field (no `..`): a `ControllerParams` field
/// added without a handshake item fails to compile here, so nothing the controller runs on can
/// differ between the two ends unnoticed.
fn word_of(item: Item, p: &ControllerParams, cfg: &ProtocolConfig) -> u32 {
    match item {
        Item::SampleVersion => SAMPLE_VERSION,
        Item::BusMode => u32::from(cfg.mode == super::BusMode::Fd),
        Item::AccelNode => u32::from(cfg.accel_node),
        Item::SimTruth => u32::from(cfg.sim_truth),
        _ => param_word(item, p).unwrap_or(0),
    }
}

/// Whether `item` describes the protocol (sample version, magnet count, bus mode, optional
/// nodes) rather than a tunable parameter: a live parameter change never alters these.
pub const fn is_protocol_item(item: Item) -> bool {
    matches!(
        item,
        Item::SampleVersion | Item::MagnetCount | Item::BusMode | Item::AccelNode | Item::SimTruth
    )
}

/// The word of an item taken from `p` (None for the items `p` does not hold: sample version,
/// bus mode, optional nodes).
fn param_word(item: Item, p: &ControllerParams) -> Option<u32> {
    let ControllerParams {
        magnet_count,
        period_s,
        gamma0_apm,
        nominal_gap_m,
        bias_voltage_v,
        kp,
        ki,
        kd,
        derivative_filter_s,
        voltage_min_v,
        voltage_max_v,
        magnet_positions_m,
        total_mass_kg,
        lqr_k_pos_npm,
        lqr_k_vel_nspm,
        lqr_force_limit_n,
        ideal_state,
        gap_min_m,
        gap_max_m,
        current_max_a,
        hold_ticks,
        safe_voltage_v,
        ramp_s,
        recover_ticks,
        estimator_bandwidth_hz,
        gap_law,
        gap_k_int,
        gap_k_gap,
        gap_k_vel,
        gap_k_acc,
        gap_k_prev,
        gap_flux_tau_s,
        gap_accel_limit_mps2,
        resistance_ohm,
        inductance_hm,
        kappa0,
        pitch_inertia_kgm2,
        gap_force_observer_hz,
        gap_preview_speed_mps,
        gap_preview_s,
        gap_bowl_span_length_m,
        gap_bowl_spans,
        gap_bowl_flexural_rigidity_nm2,
        gap_bowl_start_m,
        gap_bowl_preview_s,
        gap_bowl_follow,
    } = *p;
    let pos = |k: usize| magnet_positions_m.get(k).copied().unwrap_or(0.0).to_bits();
    Some(match item {
        Item::SampleVersion | Item::BusMode | Item::AccelNode | Item::SimTruth => return None,
        Item::MagnetCount => magnet_count as u32,
        Item::ControlPeriod => period_s.to_bits(),
        Item::Position0 => pos(0),
        Item::Position1 => pos(1),
        Item::Position2 => pos(2),
        Item::Position3 => pos(3),
        Item::Position4 => pos(4),
        Item::Position5 => pos(5),
        Item::Position6 => pos(6),
        Item::Position7 => pos(7),
        Item::Gamma0 => gamma0_apm.to_bits(),
        Item::NominalGap => nominal_gap_m.to_bits(),
        Item::BiasVoltage => bias_voltage_v.to_bits(),
        Item::Kp => kp.to_bits(),
        Item::Ki => ki.to_bits(),
        Item::Kd => kd.to_bits(),
        Item::DerivativeFilter => derivative_filter_s.to_bits(),
        Item::VoltageMin => voltage_min_v.to_bits(),
        Item::VoltageMax => voltage_max_v.to_bits(),
        Item::TotalMass => total_mass_kg.to_bits(),
        Item::LqrKPos => lqr_k_pos_npm.to_bits(),
        Item::LqrKVel => lqr_k_vel_nspm.to_bits(),
        Item::LqrForceLimit => lqr_force_limit_n.to_bits(),
        Item::IdealState => u32::from(ideal_state),
        Item::GapMin => gap_min_m.to_bits(),
        Item::GapMax => gap_max_m.to_bits(),
        Item::CurrentMax => current_max_a.to_bits(),
        Item::HoldTicks => hold_ticks,
        Item::SafeVoltage => safe_voltage_v.to_bits(),
        Item::Ramp => ramp_s.to_bits(),
        Item::RecoverTicks => recover_ticks,
        Item::EstimatorBandwidth => estimator_bandwidth_hz.to_bits(),
        Item::GapLaw => u32::from(gap_law),
        Item::GapKInt => gap_k_int.to_bits(),
        Item::GapKGap => gap_k_gap.to_bits(),
        Item::GapKVel => gap_k_vel.to_bits(),
        Item::GapKAcc => gap_k_acc.to_bits(),
        Item::GapKPrev => gap_k_prev.to_bits(),
        Item::GapFluxTau => gap_flux_tau_s.to_bits(),
        Item::GapAccelLimit => gap_accel_limit_mps2.to_bits(),
        Item::Resistance => resistance_ohm.to_bits(),
        Item::Inductance => inductance_hm.to_bits(),
        Item::Kappa0 => kappa0.to_bits(),
        Item::PitchInertia => pitch_inertia_kgm2.to_bits(),
        Item::GapForceObserver => gap_force_observer_hz.to_bits(),
        Item::GapPreviewSpeed => gap_preview_speed_mps.to_bits(),
        Item::GapPreviewTime => gap_preview_s.to_bits(),
        Item::GapBowlSpanLength => gap_bowl_span_length_m.to_bits(),
        Item::GapBowlSpans => gap_bowl_spans,
        Item::GapBowlRigidity => gap_bowl_flexural_rigidity_nm2.to_bits(),
        Item::GapBowlStart => gap_bowl_start_m.to_bits(),
        Item::GapBowlPreviewTime => gap_bowl_preview_s.to_bits(),
        Item::GapBowlFollow => gap_bowl_follow.to_bits(),
    })
}

/// Why the two ends do not agree. `Display` names the first differing item, plant side first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mismatch {
    /// The ends speak different handshake versions (their item lists differ).
    Version {
        /// The plant side's.
        plant: u8,
        /// The controller's.
        controller: u8,
    },
    /// The first differing item.
    Item {
        /// The plant side's value.
        plant: Value,
        /// The controller's value.
        controller: Value,
    },
    /// The digests differ but the items could not be compared (the peer sent none in time).
    Digest {
        /// The plant side's digest.
        plant: u32,
        /// The controller's digest.
        controller: u32,
        /// The magnet counts of the summaries.
        magnet_count: (u8, u8),
    },
}

impl core::fmt::Display for Mismatch {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Mismatch::Version { plant, controller } => write!(
                f,
                "handshake version: plant {plant}, controller {controller}; use one build of \
                 host-sim and maglev-ctl"
            ),
            Mismatch::Item { plant, controller } => write!(
                f,
                "{}: plant {plant}, controller {controller}",
                plant.item.name()
            ),
            Mismatch::Digest {
                plant,
                controller,
                magnet_count,
            } => write!(
                f,
                "configuration digest: plant 0x{plant:08X} (K = {}), controller 0x{controller:08X} \
                 (K = {}); the controller sent no items to name the difference",
                magnet_count.0, magnet_count.1
            ),
        }
    }
}

impl core::error::Error for Mismatch {}

/// Compare two sets; the first differing item, if any.
pub fn compare(plant: &ConfigSet, controller: &ConfigSet) -> Option<Mismatch> {
    if plant.version != controller.version {
        return Some(Mismatch::Version {
            plant: plant.version as u8,
            controller: controller.version as u8,
        });
    }
    Item::ALL
        .iter()
        .zip(plant.words.iter().zip(controller.words.iter()))
        .find(|(_, (a, b))| a != b)
        .map(|(item, (a, b))| Mismatch::Item {
            plant: Value {
                item: *item,
                word: *a,
            },
            controller: Value {
                item: *item,
                word: *b,
            },
        })
}

/// The first handshake frame of each side.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Summary {
    /// [`HANDSHAKE_VERSION`].
    pub version: u8,
    /// Magnet count K.
    pub magnet_count: u8,
    /// Items the sender's version has.
    pub item_count: u8,
    /// [`ConfigSet::digest`].
    pub digest: u32,
}

/// A decoded handshake frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Message {
    /// [`ID_CFG_REQUEST`].
    Request(Summary),
    /// [`ID_CFG_RESPONSE`].
    Response(Summary),
    /// [`ID_CFG_ITEM_PLANT`]: `(index, word)`.
    PlantItem(u8, u32),
    /// [`ID_CFG_ITEM_CONTROLLER`]: `(index, word)`.
    ControllerItem(u8, u32),
}

/// Whether `frame` carries a handshake identifier (the tick assemblers never see these).
pub fn is_handshake<F: Frame>(frame: &F) -> bool {
    matches!(frame.id(), Id::Standard(s) if (ID_CFG_REQUEST..=ID_CFG_ITEM_CONTROLLER).contains(&s.as_raw()))
}

fn finish<F: Frame>(id: u16, mut p: [u8; LEN_CFG]) -> Option<F> {
    p[0] = frame_crc(id, &p);
    F::new(StandardId::new(id)?, &p)
}

/// Encode a summary frame (`id` = [`ID_CFG_REQUEST`] or [`ID_CFG_RESPONSE`]).
///
/// Layout: byte 0 CRC-8, 1 version, 2 K, 3 item count, 4..8 digest (u32 LE).
pub fn encode_summary<F: Frame>(id: u16, s: &Summary) -> Option<F> {
    let d = s.digest.to_le_bytes();
    finish(
        id,
        [
            0,
            s.version,
            s.magnet_count,
            s.item_count,
            d[0],
            d[1],
            d[2],
            d[3],
        ],
    )
}

/// Encode item `index` of `set` (`id` = [`ID_CFG_ITEM_PLANT`] or [`ID_CFG_ITEM_CONTROLLER`]).
///
/// Layout: byte 0 CRC-8, 1 index, 2 item count, 3 zero, 4..8 the word (u32 LE).
pub fn encode_item<F: Frame>(id: u16, set: &ConfigSet, index: usize) -> Option<F> {
    let w = set.words.get(index)?.to_le_bytes();
    finish(
        id,
        [0, index as u8, ITEM_COUNT as u8, 0, w[0], w[1], w[2], w[3]],
    )
}

/// Decode a handshake frame; None for other identifiers, bad length or bad CRC.
pub fn decode<F: Frame>(frame: &F) -> Option<Message> {
    let Id::Standard(sid) = frame.id() else {
        return None;
    };
    let id = sid.as_raw();
    let d = frame.data();
    let p: &[u8; LEN_CFG] = d.get(..LEN_CFG)?.try_into().ok()?;
    if !(d.len() == LEN_CFG || d.get(LEN_CFG..)?.iter().all(|b| *b == 0))
        || p[0] != frame_crc(id, p)
    {
        return None;
    }
    let word = u32::from_le_bytes([p[4], p[5], p[6], p[7]]);
    let summary = Summary {
        version: p[1],
        magnet_count: p[2],
        item_count: p[3],
        digest: word,
    };
    match id {
        ID_CFG_REQUEST => Some(Message::Request(summary)),
        ID_CFG_RESPONSE => Some(Message::Response(summary)),
        ID_CFG_ITEM_PLANT => Some(Message::PlantItem(p[1], word)),
        ID_CFG_ITEM_CONTROLLER => Some(Message::ControllerItem(p[1], word)),
        _ => None,
    }
}

/// Collects the peer's items after a digest mismatch.
#[derive(Clone, Copy, Debug)]
struct Collector {
    set: ConfigSet,
    seen: u64,
}

impl Collector {
    fn new(version: u8) -> Self {
        Self {
            set: ConfigSet {
                version: u32::from(version),
                words: [0; ITEM_COUNT],
            },
            seen: 0,
        }
    }

    /// Add one item; the whole set once every item arrived.
    fn push(&mut self, index: u8, word: u32) -> Option<ConfigSet> {
        let slot = self.set.words.get_mut(index as usize)?;
        *slot = word;
        self.seen |= 1u64 << index;
        (self.seen == (1u64 << ITEM_COUNT) - 1).then_some(self.set)
    }
}

/// What a side's state machine decided.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Still exchanging.
    Pending,
    /// Both ends agree: the first tick may follow.
    Agreed,
    /// They do not.
    Mismatch(Mismatch),
}

/// Frames a state machine wants sent (at most a summary and every item).
pub type Outgoing<F> = heapless::Vec<F, { ITEM_COUNT + 1 }>;

fn items<F: Frame>(id: u16, set: &ConfigSet) -> Outgoing<F> {
    let mut out = Outgoing::new();
    for i in 0..ITEM_COUNT {
        if let Some(f) = encode_item(id, set, i) {
            let _ = out.push(f);
        }
    }
    out
}

fn summary_mismatch(own: &ConfigSet, peer: &Summary, own_is_plant: bool) -> Option<Mismatch> {
    if u32::from(peer.version) == own.version {
        return None;
    }
    let (plant, controller) = if own_is_plant {
        (own.version as u8, peer.version)
    } else {
        (peer.version, own.version as u8)
    };
    Some(Mismatch::Version { plant, controller })
}

/// The plant side: sends [`Initiator::request`] (again while unanswered), reads the answer.
#[derive(Clone, Copy, Debug)]
pub struct Initiator {
    own: ConfigSet,
    peer: Option<Summary>,
    collector: Collector,
    outcome: Outcome,
}

impl Initiator {
    /// The plant side with its own set.
    pub fn new(own: ConfigSet) -> Self {
        Self {
            own,
            peer: None,
            collector: Collector::new(own.version as u8),
            outcome: Outcome::Pending,
        }
    }

    /// The request frame (send it first, and again while [`Initiator::answered`] is false).
    pub fn request<F: Frame>(&self) -> Option<F> {
        encode_summary(ID_CFG_REQUEST, &self.own.summary())
    }

    /// Whether the controller has answered.
    pub fn answered(&self) -> bool {
        self.peer.is_some()
    }

    /// The decision so far.
    pub fn outcome(&self) -> Outcome {
        self.outcome
    }

    /// The decision when the controller's items never came: a digest-only mismatch.
    pub fn give_up(&mut self) -> Outcome {
        if let (Outcome::Pending, Some(peer)) = (self.outcome, self.peer) {
            self.outcome = Outcome::Mismatch(Mismatch::Digest {
                plant: self.own.digest(),
                controller: peer.digest,
                magnet_count: (self.own.magnet_count() as u8, peer.magnet_count),
            });
        }
        self.outcome
    }

    /// Feed one frame seen on the bus; returns the frames to send.
    pub fn on_frame<F: Frame>(&mut self, frame: &F) -> Outgoing<F> {
        let mut out = Outgoing::new();
        if self.outcome != Outcome::Pending {
            return out;
        }
        match decode(frame) {
            Some(Message::Response(s)) if self.peer.is_none() => {
                self.peer = Some(s);
                if let Some(m) = summary_mismatch(&self.own, &s, true) {
                    self.outcome = Outcome::Mismatch(m);
                } else if s.digest == self.own.digest() {
                    self.outcome = Outcome::Agreed;
                } else {
                    out = items(ID_CFG_ITEM_PLANT, &self.own);
                }
            }
            Some(Message::ControllerItem(i, w)) if self.peer.is_some() => {
                if let Some(peer) = self.collector.push(i, w) {
                    self.outcome = match compare(&self.own, &peer) {
                        Some(m) => Outcome::Mismatch(m),
                        None => Outcome::Agreed,
                    };
                }
            }
            _ => {}
        }
        out
    }
}

/// The controller side: answers every request, and on a digest mismatch sends its items and
/// collects the plant's.
#[derive(Clone, Copy, Debug)]
pub struct Responder {
    own: ConfigSet,
    collector: Collector,
    outcome: Outcome,
    requested: bool,
    plant: Option<Summary>,
}

impl Responder {
    /// The controller side with its own set.
    pub fn new(own: ConfigSet) -> Self {
        Self {
            own,
            collector: Collector::new(own.version as u8),
            outcome: Outcome::Pending,
            requested: false,
            plant: None,
        }
    }

    /// The decision so far.
    pub fn outcome(&self) -> Outcome {
        self.outcome
    }

    /// Whether a request arrived.
    pub fn requested(&self) -> bool {
        self.requested
    }

    /// The set this end answers with.
    pub fn own(&self) -> &ConfigSet {
        &self.own
    }

    /// Answer with `own` from now on (a live parameter change took), keeping the decision:
    /// an agreed exchange stays agreed, and a request of the same plant side is answered with
    /// the new summary.
    pub fn set_own(&mut self, own: ConfigSet) {
        self.own = own;
    }

    /// The summary of the plant side being answered (None before its first request).
    pub fn plant(&self) -> Option<Summary> {
        self.plant
    }

    /// The decision when the plant's items never came: a digest-only mismatch.
    pub fn give_up(&mut self) -> Outcome {
        if let (Outcome::Pending, Some(plant)) = (self.outcome, self.plant) {
            self.outcome = Outcome::Mismatch(Mismatch::Digest {
                plant: plant.digest,
                controller: self.own.digest(),
                magnet_count: (plant.magnet_count, self.own.magnet_count() as u8),
            });
        }
        self.outcome
    }

    /// Feed one frame; returns the frames to send. A repeated request is answered again; a
    /// request with another summary than the one already seen is a new plant side (a controller
    /// on a board outlives many runs): the exchange starts over.
    pub fn on_frame<F: Frame>(&mut self, frame: &F) -> Outgoing<F> {
        let mut out = Outgoing::new();
        let message = decode(frame);
        if let Some(Message::Request(s)) = message
            && self.requested
            && self.plant != Some(s)
        {
            *self = Responder::new(self.own);
        }
        match message {
            Some(Message::Request(s)) => {
                if let Some(f) = encode_summary(ID_CFG_RESPONSE, &self.own.summary()) {
                    let _ = out.push(f);
                }
                if self.requested {
                    return out;
                }
                self.requested = true;
                self.plant = Some(s);
                if let Some(m) = summary_mismatch(&self.own, &s, false) {
                    self.outcome = Outcome::Mismatch(m);
                } else if s.digest == self.own.digest() {
                    self.outcome = Outcome::Agreed;
                } else {
                    for f in items::<F>(ID_CFG_ITEM_CONTROLLER, &self.own) {
                        let _ = out.push(f);
                    }
                }
            }
            Some(Message::PlantItem(i, w)) if self.outcome == Outcome::Pending => {
                if let Some(plant) = self.collector.push(i, w) {
                    self.outcome = match compare(&plant, &self.own) {
                        Some(m) => Outcome::Mismatch(m),
                        None => Outcome::Agreed,
                    };
                }
            }
            _ => {}
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::can::{BusMode, RawFrame};

    /// The K = 4 parameters the MCU vectors use (the default scenario with designed gains).
    fn k4() -> ControllerParams {
        include!("../../../tests/vectors/k4_params.rs")
    }

    fn set_of(p: &ControllerParams) -> ConfigSet {
        let cfg = ProtocolConfig::new(BusMode::Fd, p.magnet_count, true, p.ideal_state);
        ConfigSet::new(p, &cfg.expect("config"))
    }

    /// Run both machines against each other over an ideal bus.
    fn exchange(plant: ConfigSet, ctl: ConfigSet) -> (Outcome, Outcome) {
        let mut a = Initiator::new(plant);
        let mut b = Responder::new(ctl);
        let mut to_ctl: heapless::Deque<RawFrame, 128> = heapless::Deque::new();
        let mut to_plant: heapless::Deque<RawFrame, 128> = heapless::Deque::new();
        let req: RawFrame = a.request().expect("request");
        let _ = to_ctl.push_back(req);
        while !(to_ctl.is_empty() && to_plant.is_empty()) {
            while let Some(f) = to_ctl.pop_front() {
                for g in b.on_frame(&f) {
                    let _ = to_plant.push_back(g);
                }
            }
            while let Some(f) = to_plant.pop_front() {
                for g in a.on_frame(&f) {
                    let _ = to_ctl.push_back(g);
                }
            }
        }
        (a.outcome(), b.outcome())
    }

    #[test]
    fn equal_sets_agree_on_the_digest_alone() {
        let s = set_of(&k4());
        assert_eq!(exchange(s, s), (Outcome::Agreed, Outcome::Agreed));
    }

    #[test]
    fn a_differing_gain_is_named_on_both_sides() {
        let plant = set_of(&k4());
        let mut sc = k4();
        sc.kp *= 2.0;
        let ctl = set_of(&sc);
        assert_ne!(plant.digest(), ctl.digest());
        let (a, b) = exchange(plant, ctl);
        assert_eq!(a, b);
        let Outcome::Mismatch(m) = a else {
            panic!("expected a mismatch, got {a:?}")
        };
        let text = format!("{m}");
        assert!(text.starts_with("controller.kp: plant "), "{text}");
        assert!(text.contains(&format!("controller {}", sc.kp)), "{text}");
    }

    #[test]
    fn frames_round_trip_and_a_flipped_bit_is_rejected() {
        let set = set_of(&k4());
        let f: RawFrame = encode_summary(ID_CFG_REQUEST, &set.summary()).expect("frame");
        assert_eq!(f.data().len(), LEN_CFG);
        assert!(is_handshake(&f));
        assert_eq!(decode(&f), Some(Message::Request(set.summary())));
        let mut bytes = [0u8; LEN_CFG];
        bytes.copy_from_slice(f.data());
        bytes[5] ^= 0x10;
        let bad = RawFrame::new(StandardId::new(ID_CFG_REQUEST).expect("id"), &bytes);
        assert_eq!(bad.and_then(|b| decode(&b)), None);
        for i in 0..ITEM_COUNT {
            let f: RawFrame = encode_item(ID_CFG_ITEM_CONTROLLER, &set, i).expect("item");
            assert_eq!(
                decode(&f),
                Some(Message::ControllerItem(i as u8, set.words[i]))
            );
        }
    }

    #[test]
    fn mismatch_text_names_the_magnet_count() {
        let plant = set_of(&k4());
        let mut ctl = plant;
        ctl.words[Item::MagnetCount as usize] = 2;
        let m = compare(&plant, &ctl).expect("differs");
        assert_eq!(
            format!("{m}"),
            format!("magnet_count: plant {}, controller 2", plant.magnet_count())
        );
    }
}
