//! Fixed-point scaling of every signal: physical = raw · factor, Intel (little-endian) bit order.
//!
//! Each signal has a documented physical range `[raw_min·factor, raw_max·factor]`. The encoder
//! rounds to the nearest step; a value outside the range is **saturated** to the nearest limit
//! and reported (the frame's saturation flag, and the encoder's [`super::EncodeReport`]). A
//! non-finite value (NaN, ±∞) is sent as the signal's reserved *invalid* raw value (all ones for
//! unsigned signals, the most negative number for signed ones), which decodes to `f32::NAN`, so
//! the controller's non-finite safety reaction works across the bus.

/// 0.5 − ε/4 (`0x3EFF_FFFF`, the largest f32 below 0.5): `libm::roundf`'s offset.
const HALF_BELOW: f32 = 0.5 - 0.25 * f32::EPSILON;
/// The sign bit of an f32.
const SIGN_BIT: u32 = 0x8000_0000;

/// Scaling of one signal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scale {
    /// Physical value of one raw step (the quantisation step, the DBC factor).
    pub factor: f32,
    /// Width on the wire \[bits\] (1..=32).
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
    #[inline]
    pub fn min(&self) -> f32 {
        self.raw_min as f32 * self.factor
    }

    /// Upper limit of the documented physical range.
    #[inline]
    pub fn max(&self) -> f32 {
        self.raw_max as f32 * self.factor
    }

    /// The reserved raw value meaning "not a number / not available".
    #[inline]
    pub const fn invalid_raw(&self) -> i32 {
        if self.signed {
            -(1i32 << (self.bits - 1))
        } else {
            ((1u32 << self.bits) - 1) as i32
        }
    }

    /// Quantise a physical value: round to the nearest step, saturate to the range, map
    /// non-finite values to the invalid marker.
    #[inline]
    pub fn quantise(&self, value: f32) -> Quantised {
        if !value.is_finite() {
            return Quantised {
                raw: self.invalid_raw(),
                saturated: false,
                non_finite: true,
            };
        }
        // `libm::roundf(q)` is `trunc(q + copysign(0.5 − ε/4, q))`: the same sum here, with
        // the truncation done by the FPU's conversion to an integer (VCVT, toward zero,
        // saturating) instead of a software `truncf`, and the range compared as integers — a
        // truncation beyond i32 saturates to a value beyond the range, as the float did. Equal to
        // the `roundf` form for every f32 (`rounding_equals_roundf_for_every_f32`, all 2³²
        // inputs, every scale).
        let q = value / self.factor;
        let half = f32::from_bits(HALF_BELOW.to_bits() | (q.to_bits() & SIGN_BIT));
        let r = (q + half) as i32;
        if r > self.raw_max {
            Quantised {
                raw: self.raw_max,
                saturated: true,
                non_finite: false,
            }
        } else if r < self.raw_min {
            Quantised {
                raw: self.raw_min,
                saturated: true,
                non_finite: false,
            }
        } else {
            Quantised {
                raw: r,
                saturated: false,
                non_finite: false,
            }
        }
    }

    /// Physical value of a raw value (sign-extended already); the invalid marker gives NaN.
    #[inline]
    pub fn physical(&self, raw: i32) -> f32 {
        if raw == self.invalid_raw() {
            f32::NAN
        } else {
            raw as f32 * self.factor
        }
    }

    /// The bytes `buf[first..first + n]` holding bits `start .. start + bits`, the shift of the
    /// signal inside them and its mask; None if out of range.
    #[inline]
    fn window(&self, len: usize, start: usize) -> Option<(usize, usize, u32, u64)> {
        let bits = self.bits as usize;
        if bits == 0 || bits > 32 || start + bits > len * 8 {
            return None;
        }
        let shift = start % 8;
        let n = (shift + bits).div_ceil(8);
        Some((start / 8, n, shift as u32, (1u64 << bits) - 1))
    }

    /// Write the low `bits` bits of `raw` at bit `start` (Intel / little-endian bit order, DBC
    /// `@1`: bit b is bit b % 8 of byte b / 8); false if it does not fit.
    #[inline]
    pub fn put(&self, buf: &mut [u8], start: usize, raw: i32) -> bool {
        let Some((first, n, shift, mask)) = self.window(buf.len(), start) else {
            return false;
        };
        let Some(dst) = buf.get_mut(first..first + n) else {
            return false;
        };
        let mut w = 0u64;
        for (i, b) in dst.iter().enumerate() {
            w |= u64::from(*b) << (8 * i);
        }
        w = (w & !(mask << shift)) | ((u64::from(raw as u32) & mask) << shift);
        for (i, b) in dst.iter_mut().enumerate() {
            *b = (w >> (8 * i)) as u8;
        }
        true
    }

    /// Read `bits` bits at bit `start` (bit order as [`Scale::put`]), sign-extended for signed
    /// signals.
    #[inline]
    pub fn get(&self, buf: &[u8], start: usize) -> Option<i32> {
        let (first, n, shift, mask) = self.window(buf.len(), start)?;
        let src = buf.get(first..first + n)?;
        let mut w = 0u64;
        for (i, b) in src.iter().enumerate() {
            w |= u64::from(*b) << (8 * i);
        }
        let u = ((w >> shift) & mask) as u32;
        let s = 32 - u32::from(self.bits);
        Some(if self.signed {
            ((u << s) as i32) >> s
        } else {
            u as i32
        })
    }

    /// Quantise and write at bit `start`; the quantisation result, or None if it does not fit.
    #[inline]
    pub fn encode_into(&self, buf: &mut [u8], start: usize, value: f32) -> Option<Quantised> {
        let q = self.quantise(value);
        if self.put(buf, start, q.raw) {
            Some(q)
        } else {
            None
        }
    }

    /// Read at bit `start` and convert to a physical value.
    #[inline]
    pub fn decode_from(&self, buf: &[u8], start: usize) -> Option<f32> {
        self.get(buf, start).map(|r| self.physical(r))
    }
}

/// Levitation gap h_k (Eq. 2): 0.5 µm steps over 0 … 0.5 m, unsigned 20 bit.
pub const GAP: Scale = Scale {
    factor: 5.0e-7,
    bits: 20,
    signed: false,
    raw_min: 0,
    raw_max: 1_000_000,
};

/// Coil current i_k: 1 mA steps over ±520 A (covers the controller's default 500 A
/// plausibility limit and the 500 A a ±500 V amplifier drives through R0 = 1 Ω), signed 20 bit.
pub const CURRENT: Scale = Scale {
    factor: 1.0e-3,
    bits: 20,
    signed: true,
    raw_min: -520_000,
    raw_max: 520_000,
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The quantisation as it was before the integer rounding: `libm::roundf` of the quotient,
    /// compared in f32 with the range limits.
    fn quantise_by_roundf(s: &Scale, value: f32) -> Quantised {
        if !value.is_finite() {
            return Quantised {
                raw: s.invalid_raw(),
                saturated: false,
                non_finite: true,
            };
        }
        let r = libm::roundf(value / s.factor);
        let (raw, saturated) = if r > s.raw_max as f32 {
            (s.raw_max, true)
        } else if r < s.raw_min as f32 {
            (s.raw_min, true)
        } else {
            (r as i32, false)
        };
        Quantised {
            raw,
            saturated,
            non_finite: false,
        }
    }

    const ALL: [Scale; 7] = [
        GAP, CURRENT, ACCEL, VOLTAGE, LQR_FORCE, TRUTH_DISP, TRUTH_VEL,
    ];

    #[test]
    fn rounding_equals_roundf_near_every_half_step_and_on_a_lattice_of_all_f32() {
        for s in &ALL {
            // Every f32 within 64 ulps of each half step and each step of the whole raw range
            // (where the two roundings could part), and of the range limits.
            let check = |v: f32| {
                assert_eq!(s.quantise(v), quantise_by_roundf(s, v), "{s:?} at {v:e}");
            };
            let step = (s.raw_max - s.raw_min) as usize / 4096 + 1;
            let limits = [s.raw_min - 2, s.raw_min, s.raw_max, s.raw_max + 2];
            let grid = (s.raw_min..=s.raw_max).step_by(step).chain(limits);
            for n in grid.chain(-40..40) {
                for half in [0.0f32, 0.5] {
                    let q = n as f32 + half;
                    let v = q * s.factor;
                    for d in -64i32..=64 {
                        let b = (v.to_bits() as i32).wrapping_add(d) as u32;
                        check(f32::from_bits(b));
                        check(f32::from_bits(b) / s.factor * s.factor);
                    }
                }
            }
            // A lattice over all 2³² bit patterns (NaN, ±∞, subnormals, huge values included).
            for i in 0..(1u32 << 22) {
                check(f32::from_bits(i.wrapping_mul(1031) ^ (i << 10)));
            }
        }
    }

    /// Every f32, every scale (≈ 5 min in the test profile on 2 loaded cores):
    /// `cargo test -p maglev-shared --lib rounding_equals_roundf_for_every_f32 -- --ignored`.
    #[test]
    #[ignore = "exhaustive, 2^32 inputs per scale: run in release"]
    fn rounding_equals_roundf_for_every_f32() {
        for s in &ALL {
            for b in 0..=u32::MAX {
                let v = f32::from_bits(b);
                assert_eq!(
                    s.quantise(v),
                    quantise_by_roundf(s, v),
                    "{s:?} at {b:#010x}"
                );
            }
        }
    }

    #[test]
    fn bit_packing_is_intel_order_and_leaves_neighbours_alone() {
        // A 20-bit signal at bit 36: low nibble in byte 4's high half, then bytes 5 and 6.
        let mut b = [0xAAu8; 8];
        assert!(CURRENT.put(&mut b, 36, -2));
        assert_eq!(b, [0xAA, 0xAA, 0xAA, 0xAA, 0xEA, 0xFF, 0xFF, 0xAA]);
        assert_eq!(CURRENT.get(&b, 36), Some(-2));
        // Unsigned 20 bits at bit 16.
        assert!(GAP.put(&mut b, 16, 0x12345));
        assert_eq!(&b[2..5], &[0x45, 0x23, 0xE1]);
        assert_eq!(GAP.get(&b, 16), Some(0x12345));
        assert_eq!(CURRENT.get(&b, 36), Some(-2));
        // Out of range.
        assert!(!CURRENT.put(&mut b, 45, 0));
        assert_eq!(CURRENT.get(&b, 45), None);
        assert_eq!(ACCEL.get(&b, 48), None);
    }
}
