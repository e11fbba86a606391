//! FDCAN acceptance filters: exactly the protocol identifiers the controller receives for a bus
//! layout (`maglev_shared::can`, docs/can-protocol.md), everything else rejected in hardware
//! (global filter: non-matching standard and all extended and remote frames rejected).
use heapless::Vec;
use maglev_shared::MAX_MAGNETS;
use maglev_shared::can::frames::{
    ID_ACCEL, ID_ACCEL_FRONT, ID_FD_SENSOR, ID_MAGNET_SENSOR_BASE, ID_SIM_TRUTH,
};
use maglev_shared::can::handshake::{ID_CFG_ITEM_PLANT, ID_CFG_REQUEST};
use maglev_shared::can::{BusMode, ProtocolConfig};

/// One standard-identifier filter element (RM0440 "standard message ID filter element", SFT),
/// storing matches in RX FIFO 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RxFilter {
    /// SFT = 01: either of two identifiers (the same twice for one).
    Dual(u16, u16),
    /// SFT = 00: identifiers `from..=to`.
    Range {
        /// First identifier.
        from: u16,
        /// Last identifier.
        to: u16,
    },
}

/// Most filter elements [`rx_filters`] returns (the G474 has 28 per FDCAN).
pub const MAX_RX_FILTERS: usize = 4;

/// The filters for the frames a controller on a bus with layout `cfg` receives:
/// * always the plant side's configuration handshake, `0x700` (request) and `0x702` (its items)
///   as one dual-ID element (`maglev_firmware::handshake_can` answers them); the controller's
///   own `0x701`/`0x703` are not received;
/// * FD: the sensor frame `0x170`, and the simulation truth frame `0x1F0` if configured;
/// * classic: the K amplifier frames `0x180..0x180+K` as one range, then the two accelerometers
///   `0x190` (midpoint) and `0x191` (front) as one range if configured, and the truth frame
///   `0x1F0` if configured.
pub fn rx_filters(cfg: &ProtocolConfig) -> Vec<RxFilter, MAX_RX_FILTERS> {
    let mut v = Vec::new();
    let _ = v.push(RxFilter::Dual(ID_CFG_REQUEST, ID_CFG_ITEM_PLANT));
    let truth = cfg.sim_truth.then_some(ID_SIM_TRUTH);
    match cfg.mode {
        BusMode::Fd => {
            let _ = v.push(RxFilter::Dual(ID_FD_SENSOR, truth.unwrap_or(ID_FD_SENSOR)));
        }
        BusMode::Classic => {
            let k = cfg.k().min(MAX_MAGNETS) as u16;
            let _ = v.push(RxFilter::Range {
                from: ID_MAGNET_SENSOR_BASE,
                to: ID_MAGNET_SENSOR_BASE + k - 1,
            });
            if cfg.accel_node {
                let _ = v.push(RxFilter::Range {
                    from: ID_ACCEL,
                    to: ID_ACCEL_FRONT,
                });
            }
            if let Some(t) = truth {
                let _ = v.push(RxFilter::Dual(t, t));
            }
        }
    }
    v
}

/// Whether the filter list passes a standard identifier (what the hardware does with them).
pub fn accepts(filters: &[RxFilter], id: u16) -> bool {
    filters.iter().any(|f| match *f {
        RxFilter::Dual(a, b) => id == a || id == b,
        RxFilter::Range { from, to } => (from..=to).contains(&id),
    })
}

/// The standard filter element word (RM0440 §44.3.? "Standard message ID filter element"):
/// SFT[31:30], SFEC[29:27] = 001 (store in RX FIFO 0), SFID1[26:16], SFID2[10:0].
pub fn filter_word(f: &RxFilter) -> u32 {
    const STORE_FIFO0: u32 = 0b001 << 27;
    let (sft, a, b) = match *f {
        RxFilter::Range { from, to } => (0b00, from, to),
        RxFilter::Dual(a, b) => (0b01, a, b),
    };
    sft << 30 | STORE_FIFO0 | (u32::from(a) & 0x7FF) << 16 | (u32::from(b) & 0x7FF)
}
