//! The exact bits of a [`SensorSample`] / [`CommandSample`] as 32-bit words, for the
//! `/sensor_raw` and `/command_raw` channels of `samples.mcap` that `host-sim replay` reads.
//!
//! The JSON numbers of `/sensor` and `/command` are for people and plots; a decimal round trip
//! through a JSON parser is not guaranteed to give back the same `f32` (nor NaN payloads), so the
//! bit-for-bit replay reads these words instead: every field in `#[repr(C)]` order, an `f32` as
//! its bits (`f32::to_bits`), no `unsafe`.

use maglev_shared::{CommandSample, MAX_MAGNETS, SensorSample};

/// Words of a [`SensorSample`] (96 bytes).
pub const SENSOR_WORDS: usize = 4 + 2 * MAX_MAGNETS + 4;
/// Words of a [`CommandSample`] (64 bytes).
pub const COMMAND_WORDS: usize = 4 + MAX_MAGNETS + 4;

/// A word list of the wrong length.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("raw sample: {got} words, expected {expected}")]
pub struct WordCount {
    /// Words given.
    pub got: usize,
    /// Words the sample has.
    pub expected: usize,
}

/// The words of a sensor sample.
pub fn sensor_words(s: &SensorSample) -> [u32; SENSOR_WORDS] {
    let mut w = [0u32; SENSOR_WORDS];
    w[..4].copy_from_slice(&[s.version, s.tick, s.magnet_count, s.status]);
    for (i, (g, c)) in s.gap_m.iter().zip(&s.current_a).enumerate() {
        w[4 + i] = g.to_bits();
        w[4 + MAX_MAGNETS + i] = c.to_bits();
    }
    let tail = 4 + 2 * MAX_MAGNETS;
    w[tail..].copy_from_slice(&[
        s.accel_mps2.to_bits(),
        s.truth_disp_m.to_bits(),
        s.truth_vel_mps.to_bits(),
        s.accel_front_mps2.to_bits(),
    ]);
    w
}

/// A sensor sample from its words.
pub fn sensor_from_words(w: &[u32]) -> Result<SensorSample, WordCount> {
    if w.len() != SENSOR_WORDS {
        return Err(WordCount {
            got: w.len(),
            expected: SENSOR_WORDS,
        });
    }
    let mut s = SensorSample::zeroed(w[2]);
    (s.version, s.tick, s.status) = (w[0], w[1], w[3]);
    let magnets = s.gap_m.iter_mut().zip(s.current_a.iter_mut());
    for (i, (g, c)) in magnets.enumerate() {
        *g = f32::from_bits(w[4 + i]);
        *c = f32::from_bits(w[4 + MAX_MAGNETS + i]);
    }
    let tail = 4 + 2 * MAX_MAGNETS;
    s.accel_mps2 = f32::from_bits(w[tail]);
    s.truth_disp_m = f32::from_bits(w[tail + 1]);
    s.truth_vel_mps = f32::from_bits(w[tail + 2]);
    s.accel_front_mps2 = f32::from_bits(w[tail + 3]);
    Ok(s)
}

/// The words of a command sample.
pub fn command_words(c: &CommandSample) -> [u32; COMMAND_WORDS] {
    let mut w = [0u32; COMMAND_WORDS];
    w[..4].copy_from_slice(&[c.version, c.tick, c.magnet_count, c.status]);
    for (i, v) in c.voltage_v.iter().enumerate() {
        w[4 + i] = v.to_bits();
    }
    w[4 + MAX_MAGNETS] = c.lqr_force_n.to_bits();
    for (i, r) in c.reserved.iter().enumerate() {
        w[5 + MAX_MAGNETS + i] = r.to_bits();
    }
    w
}

/// A command sample from its words.
pub fn command_from_words(w: &[u32]) -> Result<CommandSample, WordCount> {
    if w.len() != COMMAND_WORDS {
        return Err(WordCount {
            got: w.len(),
            expected: COMMAND_WORDS,
        });
    }
    let mut c = CommandSample::zeroed(w[2]);
    (c.version, c.tick, c.status) = (w[0], w[1], w[3]);
    for (i, v) in c.voltage_v.iter_mut().enumerate() {
        *v = f32::from_bits(w[4 + i]);
    }
    c.lqr_force_n = f32::from_bits(w[4 + MAX_MAGNETS]);
    for (i, r) in c.reserved.iter_mut().enumerate() {
        *r = f32::from_bits(w[5 + MAX_MAGNETS + i]);
    }
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_round_trip_every_bit() {
        let mut s = SensorSample::zeroed(4);
        s.tick = 77;
        s.status = 0xDEAD;
        s.gap_m[3] = f32::from_bits(0x7FC0_1234); // a NaN with a payload
        s.accel_mps2 = -0.0;
        let back = sensor_from_words(&sensor_words(&s)).unwrap();
        assert_eq!(sensor_words(&back), sensor_words(&s));
        let mut c = CommandSample::zeroed(8);
        c.voltage_v[7] = 1.0e-40; // subnormal
        c.lqr_force_n = 12.5;
        let back = command_from_words(&command_words(&c)).unwrap();
        assert_eq!(command_words(&back), command_words(&c));
        assert!(sensor_from_words(&[0; 3]).is_err());
    }
}
