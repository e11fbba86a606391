//! Worst-case bus load of the protocol at the 1 kHz control rate.
//!
//! Frame lengths are counted for 11-bit identifiers with worst-case bit stuffing and the 3-bit
//! interframe space:
//! * **classic CAN**: 34 stuffable header/CRC bits + 8n data bits, stuff bits ⌊(34 + 8n − 1)/4⌋,
//!   13 fixed bits (CRC delimiter, ACK, EOF, IFS): 8n + 47 + ⌊(33 + 8n)/4⌋ (135 bits for n = 8).
//! * **CAN FD with bit-rate switch**: at the nominal rate SOF … BRS (17 bits) with their
//!   ⌊16/4⌋ = 4 worst-case stuff bits, the CRC delimiter, ACK slot and delimiter, EOF and IFS
//!   (13 bits) — 34 bits; at the data rate ESI + DLC + 8n data bits with the remaining dynamic
//!   stuff bits (⌊(22 + 8n − 1)/4⌋ − 4), the 4-bit stuff count, the CRC (17 bits for n ≤ 16,
//!   21 above) and its fixed stuff bits (⌈(4 + CRC)/4⌉). Counting the CRC delimiter at the slow
//!   rate is conservative.

use super::{BusMode, ProtocolConfig};

/// Worst-case length of a classic CAN data frame with an 11-bit id and `n` data bytes,
/// including the interframe space \[bits\].
pub const fn classic_frame_bits(n: usize) -> u32 {
    let n = n as u32;
    8 * n + 47 + (33 + 8 * n) / 4
}

/// Worst-case CAN FD frame (11-bit id, bit-rate switch) with `n` data bytes: bits sent at the
/// nominal rate and bits sent at the data rate.
pub const fn fd_frame_bits(n: usize) -> (u32, u32) {
    let n = n as u32;
    let nominal = 17 + 4 + 1 + 12;
    let crc: u32 = if n <= 16 { 17 } else { 21 };
    let dyn_stuff = (22 + 8 * n - 1) / 4 - 4;
    let fixed_stuff = (4 + crc).div_ceil(4);
    let data = 1 + 4 + 8 * n + dyn_stuff + 4 + crc + fixed_stuff;
    (nominal, data)
}

/// Bus time of one frame \[s\] for the given mode and bit rates.
pub fn frame_time_s(mode: BusMode, n: usize, nominal_bps: u32, data_bps: u32) -> f64 {
    match mode {
        BusMode::Classic => classic_frame_bits(n) as f64 / nominal_bps.max(1) as f64,
        BusMode::Fd => {
            let (a, d) = fd_frame_bits(n);
            a as f64 / nominal_bps.max(1) as f64 + d as f64 / data_bps.max(1) as f64
        }
    }
}

/// Bus occupancy of one control period, both directions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BusLoad {
    /// Frames towards the controller per tick.
    pub sensor_frames: usize,
    /// Frames towards the amplifiers per tick.
    pub command_frames: usize,
    /// Bus time of the sensor frames \[s\].
    pub sensor_time_s: f64,
    /// Bus time of the command frames \[s\].
    pub command_time_s: f64,
    /// (sensor + command time) / period: the fraction of the period the bus is busy (> 1: does
    /// not fit).
    pub load: f64,
}

/// Worst-case bus load for `cfg` at `nominal_bps` (and `data_bps` for FD) with one exchange per
/// `period_s` (1 ms at 1 kHz).
pub fn bus_load(cfg: &ProtocolConfig, nominal_bps: u32, data_bps: u32, period_s: f64) -> BusLoad {
    let s = cfg.sensor_frame_lengths();
    let c = cfg.command_frame_lengths();
    let t = |n: &usize| frame_time_s(cfg.mode, *n, nominal_bps, data_bps);
    let sensor_time_s: f64 = s.iter().map(t).sum();
    let command_time_s: f64 = c.iter().map(t).sum();
    BusLoad {
        sensor_frames: s.len(),
        command_frames: c.len(),
        sensor_time_s,
        command_time_s,
        load: (sensor_time_s + command_time_s) / period_s,
    }
}
