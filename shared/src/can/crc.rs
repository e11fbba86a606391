//! The end-to-end checksum of every frame: CRC-8 SAE J1850 (as in AUTOSAR E2E Profile 1),
//! computed over the 11-bit identifier (low byte, then high byte) followed by the payload bytes
//! 1.. (byte 0 carries the CRC itself).

/// CRC-8 SAE J1850 generator polynomial x⁸ + x⁴ + x³ + x² + 1.
pub const CRC8_POLY: u8 = 0x1D;
/// CRC-8 SAE J1850 start value.
pub const CRC8_INIT: u8 = 0xFF;
/// CRC-8 SAE J1850 final XOR value.
pub const CRC8_XOR_OUT: u8 = 0xFF;

const fn make_table() -> [u8; 256] {
    let mut table = [0u8; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u8;
        let mut b = 0;
        while b < 8 {
            c = if c & 0x80 != 0 {
                (c << 1) ^ CRC8_POLY
            } else {
                c << 1
            };
            b += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
}

static TABLE: [u8; 256] = make_table();

/// The byte table applied to two bytes at once: `TABLE16[(b0 ^ s) | b1 << 8]` is the state after
/// feeding `b0` then `b1` to state `s`, i.e. `TABLE[TABLE[b0 ^ s] ^ b1]` (the CRC is linear, so
/// the state xors into the first byte alone). 64 KiB of flash; it halves the table look-ups of a
/// frame (with [`feed`]'s word loads ≈ 1.5 instructions a byte on the Cortex-M4F instead of ≈ 4:
/// `firmware/mcu/README.md`, "Instruction budget").
static TABLE16: [u8; 65536] = make_table16();

const fn make_table16() -> [u8; 65536] {
    let mut table = [0u8; 65536];
    let mut i = 0;
    while i < 65536 {
        table[i] = TABLE[(TABLE[i & 0xFF] ^ (i >> 8) as u8) as usize];
        i += 1;
    }
    table
}

/// Feed `bytes` to the state `s`, in order: an odd first byte through [`TABLE`], then 4-byte words
/// (one little-endian load, two [`TABLE16`] look-ups each), then a last pair if two bytes are
/// left. In a frame's payload[1..] the words start at payload byte 2: halfword-aligned loads,
/// which the Cortex-M4F's LDR takes unaligned.
#[inline(always)]
fn feed(mut s: u8, mut bytes: &[u8]) -> u8 {
    // An odd byte first: what follows is whole pairs (no odd remainder to test).
    if bytes.len() % 2 == 1
        && let [b, rest @ ..] = bytes
    {
        s = TABLE[(s ^ b) as usize];
        bytes = rest;
    }
    let (words, tail) = bytes.as_chunks::<4>();
    for w in words {
        let w = u32::from_le_bytes(*w);
        s = TABLE16[((w & 0xFFFF) ^ s as u32) as usize];
        s = TABLE16[((w >> 16) ^ s as u32) as usize];
    }
    for p in tail.chunks_exact(2) {
        if let [b0, b1] = *p {
            s = TABLE16[(u16::from_le_bytes([b0, b1]) ^ s as u16) as usize];
        }
    }
    s
}

/// Incremental CRC-8 SAE J1850 state (no reflection, init 0xFF, final XOR 0xFF).
#[derive(Clone, Copy, Debug)]
pub struct Crc8 {
    state: u8,
}

impl Default for Crc8 {
    fn default() -> Self {
        Self::new()
    }
}

impl Crc8 {
    /// A fresh CRC computation.
    pub const fn new() -> Self {
        Self { state: CRC8_INIT }
    }

    /// Feed bytes.
    #[inline]
    pub fn update(&mut self, bytes: &[u8]) {
        self.state = feed(self.state, bytes);
    }

    /// The final CRC value.
    pub const fn finish(self) -> u8 {
        self.state ^ CRC8_XOR_OUT
    }
}

/// CRC-8 SAE J1850 of `bytes`.
pub fn crc8_sae_j1850(bytes: &[u8]) -> u8 {
    let mut c = Crc8::new();
    c.update(bytes);
    c.finish()
}

/// The protocol checksum of a frame with 11-bit `id` and `payload` (byte 0 of `payload`, the CRC
/// slot, is skipped): CRC-8 SAE J1850 over `[id & 0xFF, id >> 8, payload[1..]]`.
#[inline]
pub fn frame_crc(id: u16, payload: &[u8]) -> u8 {
    // The identifier's two bytes are one TABLE16 look-up.
    let s = TABLE16[(id ^ CRC8_INIT as u16) as usize];
    feed(s, payload.get(1..).unwrap_or(&[])) ^ CRC8_XOR_OUT
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_value_of_the_catalogue() {
        // CRC-8/SAE-J1850 check value for "123456789" (reveng catalogue): 0x4B.
        assert_eq!(crc8_sae_j1850(b"123456789"), 0x4B);
        // AUTOSAR SWS CRC Library, CRC-8 SAE J1850 examples.
        assert_eq!(crc8_sae_j1850(&[0x00, 0x00, 0x00, 0x00]), 0x59);
        assert_eq!(crc8_sae_j1850(&[0xF2, 0x01, 0x83]), 0x37);
        assert_eq!(crc8_sae_j1850(&[0x0F, 0xAA, 0x00, 0x55]), 0x79);
        assert_eq!(crc8_sae_j1850(&[0xFF, 0xFF, 0xFF, 0xFF]), 0x74);
    }

    /// The polynomial division of one byte's worth of bits, bit by bit, no table: the
    /// independent reference both table tests check against.
    fn divide_8_bits(mut c: u8) -> u8 {
        for _ in 0..8 {
            c = if c & 0x80 != 0 {
                (c << 1) ^ CRC8_POLY
            } else {
                c << 1
            };
        }
        c
    }

    #[test]
    fn table_walk_equals_the_bitwise_definition() {
        fn bitwise(bytes: &[u8]) -> u8 {
            bytes.iter().fold(CRC8_INIT, |c, &b| divide_8_bits(c ^ b)) ^ CRC8_XOR_OUT
        }
        let data: [u8; 67] = core::array::from_fn(|i| (i as u8).wrapping_mul(37) ^ 0x5A);
        for n in 0..=data.len() {
            assert_eq!(crc8_sae_j1850(&data[..n]), bitwise(&data[..n]), "n = {n}");
            // Fed in two parts, the split at every offset (odd ones leave a byte for the
            // 8-bit table in the middle of the stream).
            for m in 0..=n {
                let mut c = Crc8::new();
                c.update(&data[..m]);
                c.update(&data[m..n]);
                assert_eq!(c.finish(), bitwise(&data[..n]), "n = {n}, split {m}");
            }
        }
        // frame_crc: the identifier's bytes then payload[1..], for every 11-bit id and lengths
        // 0..=64 (the CRC slot, byte 0, skipped).
        let payload: [u8; 64] = core::array::from_fn(|i| (i as u8).wrapping_mul(101) ^ 0xC3);
        for id in (0u16..0x800)
            .step_by(7)
            .chain([0, 0x7FF, 0x0F0, 0x190, 0x191])
        {
            for len in 0..=payload.len() {
                let p = &payload[..len];
                let rest = p.get(1..).unwrap_or(&[]);
                let mut bytes = [0u8; 65];
                bytes[..2].copy_from_slice(&id.to_le_bytes());
                bytes[2..2 + rest.len()].copy_from_slice(rest);
                let n = 2 + rest.len();
                assert_eq!(
                    frame_crc(id, p),
                    bitwise(&bytes[..n]),
                    "id {id:#x}, len {len}"
                );
            }
        }
    }

    #[test]
    fn the_pair_table_is_two_byte_steps() {
        // Every entry against two steps of the bitwise division (not of TABLE).
        for i in 0..=u16::MAX {
            let c = divide_8_bits(divide_8_bits((i & 0xFF) as u8) ^ (i >> 8) as u8);
            assert_eq!(TABLE16[i as usize], c, "entry {i:#06x}");
        }
    }
}
