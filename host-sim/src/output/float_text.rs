//! Floats as text, fast, in exactly the form Rust's formatter prints them: `{}` ([`push_display`])
//! and `{:e}` ([`push_exp`]) of an `f64`. Both are the shortest digits that round-trip; `ryu`
//! computes them (≈ 4× cheaper than `core::fmt`'s Grisu/Dragon path), and this module lays them
//! out the way `core::fmt` does (no `.0` for integers, no `+` or padding in the exponent,
//! `-0` for negative zero). The tests compare both against `format!` on millions of values.

/// Digits of `|v|` (finite, non-zero): `v = ±0.d₁d₂…dₙ × 10^exp`, no leading or trailing zeros.
#[derive(Clone, Copy)]
struct Decimal {
    digits: [u8; 32],
    n: usize,
    exp: i32,
}

fn decimal(v: f64) -> Decimal {
    let mut buf = ryu::Buffer::new();
    // `format` (not `format_finite`): non-finite values are handled by the callers.
    let s = buf.format(v).as_bytes();
    let mut d = Decimal {
        digits: [0; 32],
        n: 0,
        exp: 0,
    };
    let mut int_len: i32 = 0;
    let mut seen_point = false;
    let mut i = usize::from(s.first() == Some(&b'-'));
    while i < s.len() {
        match s[i] {
            b'.' => seen_point = true,
            b'e' | b'E' => break,
            c => {
                if d.n == 0 && c == b'0' {
                    // A leading zero: before the point it carries no weight, after it shifts.
                    if seen_point {
                        int_len -= 1;
                    }
                } else if d.n < d.digits.len() {
                    d.digits[d.n] = c;
                    d.n += 1;
                    if !seen_point {
                        int_len += 1;
                    }
                }
            }
        }
        i += 1;
    }
    let mut e10: i32 = 0;
    if i < s.len() {
        let (neg, mut j) = match s.get(i + 1) {
            Some(b'-') => (true, i + 2),
            _ => (false, i + 1),
        };
        while j < s.len() {
            e10 = e10 * 10 + i32::from(s[j] - b'0');
            j += 1;
        }
        if neg {
            e10 = -e10;
        }
    }
    while d.n > 1 && d.digits[d.n - 1] == b'0' {
        d.n -= 1;
    }
    d.exp = int_len + e10;
    d
}

/// Whether `|v|`'s exact decimal expansion has `n + 1` significant digits, where `n` is the
/// length of its shortest round-trip form: then two `n`-digit forms may be equally close (an
/// exact tie), which `ryu` breaks to even and `core::fmt` upwards, so the caller defers to
/// `core::fmt`. Also true when the expansion is too long to check cheaply but could be short
/// (|v| ≥ 2⁷⁴·2⁵³). With `v = m·2^e` (m odd): for e < −32 the expansion `m·5^−e` has ≥ 23
/// digits, more than `17 + 1`, so no tie is possible.
fn tie_possible(v: f64, n: usize) -> bool {
    let bits = v.to_bits();
    let exp_bits = ((bits >> 52) & 0x7ff) as i32;
    let frac = bits & ((1u64 << 52) - 1);
    let (mut m, mut e2) = if exp_bits == 0 {
        (frac, -1074)
    } else {
        (frac | (1u64 << 52), exp_bits - 1075)
    };
    let tz = m.trailing_zeros();
    m >>= tz;
    e2 += tz as i32;
    let mut big: u128 = if e2 >= 0 {
        if e2 > 74 {
            return true;
        }
        u128::from(m) << e2
    } else if e2 >= -32 {
        u128::from(m) * 5u128.pow(e2.unsigned_abs())
    } else {
        return false;
    };
    while big.is_multiple_of(10) {
        big /= 10;
    }
    let lo = 10u128.pow(n as u32);
    n < 38 && big >= lo && big / 10 < lo
}

fn push_zeros(out: &mut String, k: i32) {
    for _ in 0..k {
        out.push('0');
    }
}

fn push_ascii(out: &mut String, b: &[u8]) {
    // The digits are ASCII by construction: one byte per char.
    out.extend(b.iter().map(|&c| char::from(c)));
}

/// One value's shortest round-trip form, computed once and printable both ways (the CSV and
/// `/plant` print every row's values once each).
#[derive(Clone, Copy)]
pub struct Shortest {
    v: f64,
    d: Decimal,
    /// Non-finite, zero or a possible tie: printed by `core::fmt` itself.
    by_core_fmt: bool,
}

impl Shortest {
    /// The digits of `v`.
    pub fn of(v: f64) -> Self {
        if !v.is_finite() || v == 0.0 {
            return Self {
                v,
                d: Decimal {
                    digits: [0; 32],
                    n: 0,
                    exp: 0,
                },
                by_core_fmt: true,
            };
        }
        let d = decimal(v);
        Self {
            v,
            by_core_fmt: tie_possible(v, d.n),
            d,
        }
    }

    /// The value.
    pub fn value(&self) -> f64 {
        self.v
    }

    /// Append it as `format!("{v}")` prints it (non-finite: `NaN`, `inf`, `-inf`).
    pub fn push_display(&self, out: &mut String) {
        let v = self.v;
        if self.by_core_fmt {
            use std::fmt::Write as _;
            let _ = write!(out, "{v}");
            return;
        }
        if v.is_sign_negative() {
            out.push('-');
        }
        let d = &self.d;
        let digits = &d.digits[..d.n];
        let n = d.n as i32;
        if d.exp <= 0 {
            out.push_str("0.");
            push_zeros(out, -d.exp);
            push_ascii(out, digits);
        } else if d.exp < n {
            let (a, b) = digits.split_at(d.exp as usize);
            push_ascii(out, a);
            out.push('.');
            push_ascii(out, b);
        } else {
            push_ascii(out, digits);
            push_zeros(out, d.exp - n);
        }
    }

    /// Append it as `format!("{v:e}")` prints it (non-finite: `NaN`, `inf`, `-inf`).
    pub fn push_exp(&self, out: &mut String) {
        let v = self.v;
        if self.by_core_fmt {
            use std::fmt::Write as _;
            let _ = write!(out, "{v:e}");
            return;
        }
        if v.is_sign_negative() {
            out.push('-');
        }
        let d = &self.d;
        push_ascii(out, &d.digits[..1]);
        if d.n > 1 {
            out.push('.');
            push_ascii(out, &d.digits[1..d.n]);
        }
        out.push('e');
        let e = d.exp - 1;
        if e < 0 {
            out.push('-');
        }
        // |e| ≤ 324: at most three digits.
        let a = e.unsigned_abs();
        if a >= 100 {
            out.push(char::from(b'0' + (a / 100) as u8));
        }
        if a >= 10 {
            out.push(char::from(b'0' + (a / 10 % 10) as u8));
        }
        out.push(char::from(b'0' + (a % 10) as u8));
    }
}

/// Append `v` as `format!("{v}")` prints it (non-finite: `NaN`, `inf`, `-inf`).
pub fn push_display(out: &mut String, v: f64) {
    Shortest::of(v).push_display(out);
}

/// Append `v` as `format!("{v:e}")` prints it (non-finite: `NaN`, `inf`, `-inf`).
pub fn push_exp(out: &mut String, v: f64) {
    Shortest::of(v).push_exp(out);
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn check(v: f64) {
        let mut a = String::new();
        push_display(&mut a, v);
        assert_eq!(a, format!("{v}"), "{{}} of {:#x}", v.to_bits());
        let mut b = String::new();
        push_exp(&mut b, v);
        assert_eq!(b, format!("{v:e}"), "{{:e}} of {:#x}", v.to_bits());
    }

    #[test]
    fn matches_core_fmt_on_edge_cases() {
        for v in [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1,
            0.5,
            1e-4,
            9.999e-5,
            1e15,
            1e16,
            1e21,
            1e22,
            1e23,
            123456789012345.0,
            1234567890123456.0,
            0.3,
            2.0 / 3.0,
            5e-324,
            -5e-324,
            f64::MIN_POSITIVE,
            f64::MAX,
            f64::MIN,
            f64::EPSILON,
            100.0,
            1e-7,
            1.5e-7,
            9007199254740993.0,
            0.000123,
            17.25,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            29.0951690673828125, // an f32 whose 17-digit forms tie (…812 | …813)
        ] {
            check(v);
        }
        for k in -324..=308 {
            check(10f64.powi(k));
            check(-3.7 * 10f64.powi(k));
        }
    }

    #[test]
    fn matches_core_fmt_on_random_bits_and_run_like_values() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(16);
        for _ in 0..300_000 {
            check(f64::from_bits(rng.random::<u64>()));
            // Values like a run's columns: modest magnitudes, short and long digit strings.
            let m: f64 = rng.random_range(-1.0..1.0);
            let e: i32 = rng.random_range(-12..12);
            check(m * 10f64.powi(e));
            check((m * 1e6).round() / 1e3);
            check(f64::from(rng.random::<f32>()));
            check(f64::from(rng.random_range(-1e3f32..1e3)));
            check(f64::from_bits(rng.random::<u64>() & !0xffff_ffff) * 1e-3);
        }
    }
}
