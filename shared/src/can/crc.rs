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
        for &b in bytes {
            self.state = TABLE[(self.state ^ b) as usize];
        }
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
    let mut c = Crc8::new();
    c.update(&id.to_le_bytes());
    if let Some(rest) = payload.get(1..) {
        c.update(rest);
    }
    c.finish()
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

    #[test]
    fn table_walk_equals_the_bitwise_definition() {
        // Independent reference: the polynomial division bit by bit, no table.
        fn bitwise(bytes: &[u8]) -> u8 {
            let mut c = CRC8_INIT;
            for &b in bytes {
                c ^= b;
                for _ in 0..8 {
                    c = if c & 0x80 != 0 {
                        (c << 1) ^ CRC8_POLY
                    } else {
                        c << 1
                    };
                }
            }
            c ^ CRC8_XOR_OUT
        }
        let data: [u8; 67] = core::array::from_fn(|i| (i as u8).wrapping_mul(37) ^ 0x5A);
        for n in 0..=data.len() {
            assert_eq!(crc8_sae_j1850(&data[..n]), bitwise(&data[..n]), "n = {n}");
        }
    }
}
