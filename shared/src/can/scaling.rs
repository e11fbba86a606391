//! Fixed-point scaling of every signal: physical = raw · factor, little-endian, byte-aligned.
//!
//! Each signal has a documented physical range `[raw_min·factor, raw_max·factor]`. The encoder
//! rounds to the nearest step; a value outside the range is **saturated** to the nearest limit
//! and reported (the frame's saturation flag, and the encoder's [`super::EncodeReport`]). A
//! non-finite value (NaN, ±∞) is sent as the signal's reserved *invalid* raw value (all ones for
//! unsigned signals, the most negative number for signed ones), which decodes to `f32::NAN`, so
//! the controller's non-finite safety reaction works across the bus.

/// Scaling of one signal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scale {
    /// Physical value of one raw step (the quantisation step, the DBC factor).
    pub factor: f32,
    /// Width on the wire \[bits\]: 8, 16 or 24.
    pub bits: u8,
    /// Two's-complement signed raw value.
    pub signed: bool,
    /// Smallest raw value of the documented range.
    pub raw_min: i32,
    /// Largest raw value of the documented range.
    pub raw_max: i32,
}

/// A quantised value ready to be packed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Quantised {
    /// Raw value (two's complement for signed signals, masked to `bits` when packed).
    pub raw: i32,
    /// The value lay outside the documented range and was clamped to its limit.
    pub saturated: bool,
    /// The value was NaN or infinite and was sent as the invalid marker.
    pub non_finite: bool,
}

impl Scale {
    /// Lower limit of the documented physical range.
    pub fn min(&self) -> f32 {
        self.raw_min as f32 * self.factor
    }

    /// Upper limit of the documented physical range.
    pub fn max(&self) -> f32 {
        self.raw_max as f32 * self.factor
    }

    /// The reserved raw value meaning "not a number / not available".
    pub const fn invalid_raw(&self) -> i32 {
        if self.signed {
            -(1i32 << (self.bits - 1))
        } else {
            ((1u32 << self.bits) - 1) as i32
        }
    }

    /// Quantise a physical value: round to the nearest step, saturate to the range, map
    /// non-finite values to the invalid marker.
    pub fn quantise(&self, value: f32) -> Quantised {
        if !value.is_finite() {
            return Quantised {
                raw: self.invalid_raw(),
                saturated: false,
                non_finite: true,
            };
        }
        let r = libm::roundf(value / self.factor);
        if r > self.raw_max as f32 {
            Quantised {
                raw: self.raw_max,
                saturated: true,
                non_finite: false,
            }
        } else if r < self.raw_min as f32 {
            Quantised {
                raw: self.raw_min,
                saturated: true,
                non_finite: false,
            }
        } else {
            Quantised {
                raw: r as i32,
                saturated: false,
                non_finite: false,
            }
        }
    }

    /// Physical value of a raw value (sign-extended already); the invalid marker gives NaN.
    pub fn physical(&self, raw: i32) -> f32 {
        if raw == self.invalid_raw() {
            f32::NAN
        } else {
            raw as f32 * self.factor
        }
    }

    /// Write `raw` little-endian at `buf[offset..offset + bits/8]`; false if it does not fit.
    pub fn put(&self, buf: &mut [u8], offset: usize, raw: i32) -> bool {
        let n = (self.bits / 8) as usize;
        let bytes = (raw as u32).to_le_bytes();
        match (buf.get_mut(offset..offset + n), bytes.get(..n)) {
            (Some(dst), Some(src)) => {
                dst.copy_from_slice(src);
                true
            }
            _ => false,
        }
    }

    /// Read a raw value little-endian from `buf[offset..]` (sign-extended for signed signals).
    pub fn get(&self, buf: &[u8], offset: usize) -> Option<i32> {
        let n = (self.bits / 8) as usize;
        let src = buf.get(offset..offset + n)?;
        let mut b = [0u8; 4];
        b.get_mut(..n)?.copy_from_slice(src);
        let u = u32::from_le_bytes(b);
        let shift = 32 - self.bits as u32;
        Some(if self.signed {
            ((u << shift) as i32) >> shift
        } else {
            u as i32
        })
    }

    /// Quantise and write; returns the quantisation result, or None if it does not fit.
    pub fn encode_into(&self, buf: &mut [u8], offset: usize, value: f32) -> Option<Quantised> {
        let q = self.quantise(value);
        if self.put(buf, offset, q.raw) {
            Some(q)
        } else {
            None
        }
    }

    /// Read and convert to a physical value.
    pub fn decode_from(&self, buf: &[u8], offset: usize) -> Option<f32> {
        self.get(buf, offset).map(|r| self.physical(r))
    }
}

/// Levitation gap h_k (Eq. 2): 0.1 µm steps over 0 … 0.5 m, unsigned 24 bit.
pub const GAP: Scale = Scale {
    factor: 1.0e-7,
    bits: 24,
    signed: false,
    raw_min: 0,
    raw_max: 5_000_000,
};

/// Coil current i_k: 0.01 A steps over −320 … +320 A, signed 16 bit.
pub const CURRENT: Scale = Scale {
    factor: 0.01,
    bits: 16,
    signed: true,
    raw_min: -32_000,
    raw_max: 32_000,
};

/// Car-body vertical acceleration: 10 µm/s² steps over ±80 m/s², signed 24 bit.
pub const ACCEL: Scale = Scale {
    factor: 1.0e-5,
    bits: 24,
    signed: true,
    raw_min: -8_000_000,
    raw_max: 8_000_000,
};

/// Coil voltage V_k (Eqs. 4–5): 0.02 V steps over ±650 V (amplifier limit ±500 V fits), signed 16 bit.
pub const VOLTAGE: Scale = Scale {
    factor: 0.02,
    bits: 16,
    signed: true,
    raw_min: -32_500,
    raw_max: 32_500,
};

/// LQR actuator force g (Eq. 14): 0.1 N steps over ±800 kN, signed 24 bit.
pub const LQR_FORCE: Scale = Scale {
    factor: 0.1,
    bits: 24,
    signed: true,
    raw_min: -8_000_000,
    raw_max: 8_000_000,
};

/// Plant truth u_v (simulation only): 0.1 µm steps over ±0.8 m, signed 24 bit.
pub const TRUTH_DISP: Scale = Scale {
    factor: 1.0e-7,
    bits: 24,
    signed: true,
    raw_min: -8_000_000,
    raw_max: 8_000_000,
};

/// Plant truth du_v/dt (simulation only): 1 µm/s steps over ±8 m/s, signed 24 bit.
pub const TRUTH_VEL: Scale = Scale {
    factor: 1.0e-6,
    bits: 24,
    signed: true,
    raw_min: -8_000_000,
    raw_max: 8_000_000,
};
