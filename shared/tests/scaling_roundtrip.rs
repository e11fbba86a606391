//! Property tests of the wire scaling (issue 12 item 7): encode → decode is the identity within
//! one quantisation step for every signal, at any bit position, for any value in the documented
//! range; out-of-range values saturate to the limit and non-finite ones decode as NaN; whole
//! sensor and command samples survive the frames and the assemblers the same way.

use heapless::Vec;
use maglev_shared::can::scaling::{self, Scale};
use maglev_shared::can::{
    BusMode, CommandAssembler, MAX_COMMAND_FRAMES, MAX_SENSOR_FRAMES, ProtocolConfig, RawFrame,
    SensorAssembler, encode_command_sample, encode_sensor_sample,
};
use maglev_shared::status::sensor;
use maglev_shared::{CommandSample, MAX_MAGNETS, SensorSample};
use proptest::prelude::*;

const SCALES: [(&str, Scale); 7] = [
    ("gap", scaling::GAP),
    ("current", scaling::CURRENT),
    ("accel", scaling::ACCEL),
    ("voltage", scaling::VOLTAGE),
    ("lqr_force", scaling::LQR_FORCE),
    ("truth_disp", scaling::TRUTH_DISP),
    ("truth_vel", scaling::TRUTH_VEL),
];

/// One quantisation step, plus the f32 rounding of the value itself.
fn within_step(sent: f32, got: f32, s: &Scale) -> bool {
    (sent - got).abs() <= s.factor + sent.abs() * f32::EPSILON * 4.0
}

/// A scale and a value inside its documented range.
fn scale_and_value() -> impl Strategy<Value = (usize, f32)> {
    (0..SCALES.len()).prop_flat_map(|i| {
        let s = SCALES[i].1;
        (Just(i), s.min()..=s.max())
    })
}

proptest! {
    #[test]
    fn in_range_values_round_trip_within_one_step(
        (i, v) in scale_and_value(),
        start in 0usize..32,
        fill in any::<u8>(),
    ) {
        let (name, s) = SCALES[i];
        let mut buf = [fill; 64];
        let q = s.encode_into(&mut buf, start, v).expect("fits in 64 bytes");
        prop_assert!(!q.saturated && !q.non_finite, "{name}: {v} flagged {q:?}");
        let got = s.decode_from(&buf, start).expect("fits");
        prop_assert!(within_step(v, got, &s), "{name}: sent {v}, got {got}");
        // The bytes outside the signal are untouched.
        let first = start / 8;
        let last = (start + s.bits as usize - 1) / 8;
        for (k, b) in buf.iter().enumerate() {
            if k < first || k > last {
                prop_assert_eq!(*b, fill);
            }
        }
    }

    #[test]
    fn raw_put_get_is_identity(i in 0..SCALES.len(), raw in any::<i32>(), start in 0usize..40) {
        let s = SCALES[i].1;
        let raw = raw.clamp(s.raw_min, s.raw_max);
        let mut buf = [0u8; 16];
        prop_assert!(s.put(&mut buf, start, raw));
        prop_assert_eq!(s.get(&buf, start), Some(raw));
    }

    #[test]
    fn out_of_range_saturates_and_non_finite_is_nan(i in 0..SCALES.len(), over in 1.0f32..1e6) {
        let (name, s) = SCALES[i];
        let mut buf = [0u8; 8];
        let hi = s.encode_into(&mut buf, 0, s.max() + over * s.factor * 2.0).unwrap();
        prop_assert!(hi.saturated, "{name}");
        prop_assert!(within_step(s.max(), s.decode_from(&buf, 0).unwrap(), &s));
        let lo = s.encode_into(&mut buf, 0, s.min() - over * s.factor * 2.0).unwrap();
        prop_assert!(lo.saturated, "{name}");
        prop_assert!(within_step(s.min(), s.decode_from(&buf, 0).unwrap(), &s));
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let q = s.encode_into(&mut buf, 0, bad).unwrap();
            prop_assert!(q.non_finite);
            prop_assert!(s.decode_from(&buf, 0).unwrap().is_nan(), "{name}");
        }
    }
}

fn in_range(s: Scale) -> core::ops::RangeInclusive<f32> {
    s.min()..=s.max()
}

/// A sensor sample of K magnets with every value in its signal's range.
fn sensor_sample(k: usize) -> impl Strategy<Value = SensorSample> {
    (
        prop::array::uniform8(in_range(scaling::GAP)),
        prop::array::uniform8(in_range(scaling::CURRENT)),
        in_range(scaling::ACCEL),
        in_range(scaling::TRUTH_DISP),
        in_range(scaling::TRUTH_VEL),
        // A fresh assembler places the frames' 8-bit tick counter in its first 256 ticks.
        0u32..256,
    )
        .prop_map(move |(gap, cur, acc, disp, vel, tick)| {
            let mut s = SensorSample::zeroed(k as u32);
            s.tick = tick;
            s.gap_m[..k].copy_from_slice(&gap[..k]);
            s.current_a[..k].copy_from_slice(&cur[..k]);
            s.accel_mps2 = acc;
            s.truth_disp_m = disp;
            s.truth_vel_mps = vel;
            s.status = sensor::ACCEL_VALID | sensor::TRUTH_VALID;
            s
        })
}

fn config() -> impl Strategy<Value = ProtocolConfig> {
    (any::<bool>(), 1..=MAX_MAGNETS).prop_map(|(fd, k)| {
        let mode = if fd { BusMode::Fd } else { BusMode::Classic };
        ProtocolConfig::new(mode, k, true, true).unwrap()
    })
}

proptest! {
    #[test]
    fn sensor_samples_round_trip_through_frames_and_assembler(
        (cfg, s) in config().prop_flat_map(|c| (Just(c), sensor_sample(c.k())))
    ) {
        let mut frames: Vec<RawFrame, MAX_SENSOR_FRAMES> = Vec::new();
        encode_sensor_sample(&cfg, &s, &mut frames).unwrap();
        let mut asm = SensorAssembler::new(cfg);
        for f in &frames {
            asm.push(f);
        }
        let r = asm.pop_ready().expect("one complete tick");
        prop_assert_eq!(r.tick, s.tick);
        for k in 0..cfg.k() {
            prop_assert!(within_step(s.gap_m[k], r.gap_m[k], &scaling::GAP));
            prop_assert!(within_step(s.current_a[k], r.current_a[k], &scaling::CURRENT));
        }
        prop_assert!(within_step(s.accel_mps2, r.accel_mps2, &scaling::ACCEL));
        prop_assert!(within_step(s.truth_disp_m, r.truth_disp_m, &scaling::TRUTH_DISP));
        prop_assert!(within_step(s.truth_vel_mps, r.truth_vel_mps, &scaling::TRUTH_VEL));
    }

    #[test]
    fn commands_round_trip_through_frames_and_assembler(
        cfg in config(),
        volts in prop::array::uniform8(in_range(scaling::VOLTAGE)),
        force in in_range(scaling::LQR_FORCE),
        tick in 0u32..256,
        status in 0u32..0x7FFF,
    ) {
        let k = cfg.k();
        let mut c = CommandSample::zeroed(k as u32);
        c.tick = tick;
        c.status = status;
        c.voltage_v[..k].copy_from_slice(&volts[..k]);
        c.lqr_force_n = force;
        let mut frames: Vec<RawFrame, MAX_COMMAND_FRAMES> = Vec::new();
        encode_command_sample(&cfg, &c, &mut frames).unwrap();
        let mut asm = CommandAssembler::new(cfg);
        for f in &frames {
            asm.push(f);
        }
        let r = asm.pop_ready().expect("one complete tick");
        prop_assert_eq!(r.sample.tick, tick);
        prop_assert_eq!(r.sample.status & 0x7FFF, status);
        prop_assert!(within_step(force, r.sample.lqr_force_n, &scaling::LQR_FORCE));
        for (sent, got) in volts.iter().zip(r.sample.voltage_v.iter()).take(k) {
            prop_assert!(within_step(*sent, *got, &scaling::VOLTAGE));
        }
    }
}
