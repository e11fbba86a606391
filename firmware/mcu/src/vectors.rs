//! Test vectors replayed by the image: the host's closed loop (plant → host `Controller::step`)
//! recorded tick by tick by `tests/src/bin/mcu_vectors.rs`.
//!
//! Layout (little-endian `u32` words, f32 as bits): `MAGIC, FORMAT_VERSION, SAMPLE_VERSION, K,
//! ticks, size_of::<SensorSample>(), size_of::<CommandSample>(), bus`, then per tick the
//! `#[repr(C)]` bytes of the plant's [`SensorSample`] and of the host's [`CommandSample`] for it
//! (the host passed the sample through the CAN protocol first, as the image does). `bus`: bit 0
//! CAN FD, bit 1 accelerometer node, bit 2 simulation truth frame ([`ProtocolConfig`]), bit 3 the
//! host got the same commands over classic CAN (so the image replays the case on both buses);
//! then `outage` (the tick at which the bus stays silent, `u32::MAX` = none) and the host node's
//! deadline steps and lost ticks at the end, which the image's node must reproduce.
use maglev_shared::can::{BusMode, ProtocolConfig};
use maglev_shared::{CommandSample, SAMPLE_VERSION, SensorSample};

/// First word of a vector file ("MGV1").
pub const MAGIC: u32 = u32::from_le_bytes(*b"MGV1");
/// Layout version this decoder reads.
pub const FORMAT_VERSION: u32 = 3;
const HEADER_BYTES: usize = 11 * 4;
const SAMPLE_BYTES: usize = core::mem::size_of::<SensorSample>();
const COMMAND_BYTES: usize = core::mem::size_of::<CommandSample>();
const RECORD_BYTES: usize = SAMPLE_BYTES + COMMAND_BYTES;

/// Why a vector file was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VectorError {
    /// Shorter than its header says.
    Truncated,
    /// The first word is not [`MAGIC`].
    BadMagic,
    /// Another [`FORMAT_VERSION`] (the value found).
    FormatVersion(u32),
    /// Written for another [`SAMPLE_VERSION`] (the value found).
    SampleVersion(u32),
    /// The record sizes differ from this build's sample sizes.
    SampleSize,
    /// K outside 1..=MAX_MAGNETS.
    MagnetCount(u32),
}

/// A parsed vector file, borrowed from flash.
#[derive(Clone, Copy, Debug)]
pub struct Vectors {
    records: &'static [u8],
    /// Number of magnets K of the case.
    pub magnet_count: u32,
    /// Number of ticks recorded.
    pub ticks: u32,
    /// The bus the samples travel on.
    pub protocol: ProtocolConfig,
    /// The host found that classic CAN gives the same commands (bus bit 3): replay on both.
    pub classic_too: bool,
    /// The tick at which no sensor frame is sent (`u32::MAX`: none).
    pub outage_tick: u32,
    /// The host node's deadline steps at the end of the case.
    pub host_deadline_steps: u32,
    /// The host node's lost ticks at the end of the case.
    pub host_lost_ticks: u32,
}

fn word(bytes: &[u8], i: usize) -> Option<u32> {
    let b = bytes.get(4 * i..4 * i + 4)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

impl Vectors {
    /// Check the header of `bytes` and borrow its records.
    pub fn parse(bytes: &'static [u8]) -> Result<Self, VectorError> {
        let w = |i| word(bytes, i).ok_or(VectorError::Truncated);
        if w(0)? != MAGIC {
            return Err(VectorError::BadMagic);
        }
        let format = w(1)?;
        if format != FORMAT_VERSION {
            return Err(VectorError::FormatVersion(format));
        }
        let version = w(2)?;
        if version != SAMPLE_VERSION {
            return Err(VectorError::SampleVersion(version));
        }
        if w(5)? as usize != SAMPLE_BYTES || w(6)? as usize != COMMAND_BYTES {
            return Err(VectorError::SampleSize);
        }
        let ticks = w(4)?;
        let records = bytes
            .get(HEADER_BYTES..HEADER_BYTES + ticks as usize * RECORD_BYTES)
            .ok_or(VectorError::Truncated)?;
        let k = w(3)?;
        let bus = w(7)?;
        let mode = if bus & 1 != 0 {
            BusMode::Fd
        } else {
            BusMode::Classic
        };
        let protocol = ProtocolConfig::new(mode, k as usize, bus & 2 != 0, bus & 4 != 0)
            .ok_or(VectorError::MagnetCount(k))?;
        Ok(Self {
            records,
            magnet_count: k,
            ticks,
            protocol,
            classic_too: bus & 8 != 0,
            outage_tick: w(8)?,
            host_deadline_steps: w(9)?,
            host_lost_ticks: w(10)?,
        })
    }

    /// Tick `i`'s sensor sample and the host's command for it.
    pub fn get(&self, i: u32) -> Option<(SensorSample, CommandSample)> {
        let at = (i as usize).checked_mul(RECORD_BYTES)?;
        let rec = self.records.get(at..at + RECORD_BYTES)?;
        // SAFETY: `rec` holds RECORD_BYTES bytes (checked by `get`); both types are `#[repr(C)]`
        // structs of u32/f32 fields only (no padding, every bit pattern valid), the file was
        // written from the same layout (SAMPLE_VERSION and sizes checked in `parse`), and
        // `read_unaligned` does not need alignment.
        let (s, c) = unsafe {
            (
                core::ptr::read_unaligned(rec.as_ptr().cast::<SensorSample>()),
                core::ptr::read_unaligned(rec.as_ptr().add(SAMPLE_BYTES).cast::<CommandSample>()),
            )
        };
        Some((s, c))
    }
}
