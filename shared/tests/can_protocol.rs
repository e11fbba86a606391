//! Protocol tests: round trips at the range limits, saturation, NaN marker, rejection of corrupt,
//! stale and repeated frames, loss counting, garbage input, bus load against hand-counted bits.
#![allow(clippy::needless_range_loop)]

use embedded_can::{ExtendedId, Frame, StandardId};
use heapless::Vec;
use maglev_shared::can::busload::{bus_load, classic_frame_bits, fd_frame_bits};
use maglev_shared::can::frames::{
    self, Accel, CommandStatus, CommandVoltages, FdCommand, FdSensor, MagnetSensor, SimTruth,
};
use maglev_shared::can::scaling::{self, Scale};
use maglev_shared::can::{
    BusMode, CommandAssembler, DecodeError, FrameKind, MAX_COMMAND_FRAMES, MAX_SENSOR_FRAMES,
    Message, ProtocolConfig, RawFrame, SensorAssembler, decode, encode_command_sample,
    encode_sensor_sample,
};
use maglev_shared::status::sensor;
use maglev_shared::{CommandSample, MAX_MAGNETS, SensorSample};

/// Deterministic xorshift64* generator (no dev-dependency needed).
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn unit(&mut self) -> f32 {
        (self.next() >> 40) as f32 / (1u64 << 24) as f32
    }
    fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.unit()
    }
}

const ALL_SCALES: [(&str, Scale); 7] = [
    ("gap", scaling::GAP),
    ("current", scaling::CURRENT),
    ("accel", scaling::ACCEL),
    ("voltage", scaling::VOLTAGE),
    ("lqr_force", scaling::LQR_FORCE),
    ("truth_disp", scaling::TRUTH_DISP),
    ("truth_vel", scaling::TRUTH_VEL),
];

/// Values worth sending for one scale: both limits, one step inside them, zero, random.
fn probe_values(s: &Scale, rng: &mut Rng) -> [f32; 7] {
    [
        s.min(),
        s.max(),
        s.min() + s.factor,
        s.max() - s.factor,
        if s.min() <= 0.0 { 0.0 } else { s.min() },
        rng.range(s.min(), s.max()),
        rng.range(s.min(), s.max()),
    ]
}

/// |decoded − sent| within half a step plus f32 rounding of the value itself.
fn assert_close(name: &str, sent: f32, got: f32, s: &Scale) {
    let tol = 0.5 * s.factor + 2.0 * f32::EPSILON * sent.abs().max(s.max().abs());
    assert!(
        (got - sent).abs() <= tol,
        "{name}: sent {sent}, decoded {got}, error {} > {tol}",
        (got - sent).abs()
    );
}

fn dec(f: &RawFrame) -> Message {
    match decode(f) {
        Ok(d) => d.message,
        Err(e) => panic!("decode failed: {e}"),
    }
}

#[test]
fn scales_are_consistent() {
    for (name, s) in ALL_SCALES {
        let half = 1i64 << (s.bits - 1);
        let (lo, hi) = if s.signed {
            (-half, half - 1)
        } else {
            (0, (1i64 << s.bits) - 1)
        };
        assert!(
            s.raw_min as i64 >= lo && s.raw_max as i64 <= hi,
            "{name} range fits bits"
        );
        let inv = s.invalid_raw() as i64;
        assert!(
            inv < s.raw_min as i64 || inv > s.raw_max as i64,
            "{name} marker outside range"
        );
        assert!(s.physical(s.invalid_raw()).is_nan());
    }
    // Documented ranges (docs/can-protocol.md).
    assert!((scaling::GAP.max() - 0.5).abs() < 1e-6);
    assert!(scaling::VOLTAGE.max() >= 500.0 && scaling::VOLTAGE.min() <= -500.0);
}

#[test]
fn magnet_and_accel_and_truth_round_trip_at_limits() {
    let mut rng = Rng(0x1234_5678_9ABC_DEF1);
    for k in 0..MAX_MAGNETS {
        for (gap, cur) in probe_values(&scaling::GAP, &mut rng)
            .into_iter()
            .zip(probe_values(&scaling::CURRENT, &mut rng))
        {
            let m = MagnetSensor::new(k, gap, cur).unwrap();
            let e = m.encode::<RawFrame>(0x1_0000 + k as u32).unwrap();
            assert_eq!(e.saturated, 0);
            let d = decode(&e.frame).unwrap();
            assert_eq!(d.kind, FrameKind::MagnetSensor(k as u8));
            assert_eq!(d.counter, k as u8);
            let Message::MagnetSensor(r) = d.message else {
                panic!("wrong message")
            };
            assert_eq!(r.magnet as usize, k);
            assert_close("gap", gap, r.gap_m, &scaling::GAP);
            assert_close("current", cur, r.current_a, &scaling::CURRENT);
            assert_eq!(r.flags, 0);
        }
    }
    for a in probe_values(&scaling::ACCEL, &mut rng) {
        let e = Accel::new(a, true).encode::<RawFrame>(7).unwrap();
        let Message::Accel(r) = dec(&e.frame) else {
            panic!()
        };
        assert_close("accel", a, r.accel_mps2, &scaling::ACCEL);
        assert!(r.valid);
    }
    for (d, v) in probe_values(&scaling::TRUTH_DISP, &mut rng)
        .into_iter()
        .zip(probe_values(&scaling::TRUTH_VEL, &mut rng))
    {
        let e = SimTruth {
            disp_m: d,
            vel_mps: v,
        }
        .encode::<RawFrame>(9)
        .unwrap();
        let Message::SimTruth(r) = dec(&e.frame) else {
            panic!()
        };
        assert_close("truth_disp", d, r.disp_m, &scaling::TRUTH_DISP);
        assert_close("truth_vel", v, r.vel_mps, &scaling::TRUTH_VEL);
    }
}

#[test]
fn command_frames_round_trip_at_limits() {
    let mut rng = Rng(77);
    let vs = probe_values(&scaling::VOLTAGE, &mut rng);
    let fs = probe_values(&scaling::LQR_FORCE, &mut rng);
    for k in 1..=MAX_MAGNETS {
        let mut v = [0.0f32; MAX_MAGNETS];
        for (i, x) in v.iter_mut().enumerate() {
            *x = vs[i % vs.len()];
        }
        for &force in &fs {
            // FD.
            let e = FdCommand::new(k, v, force, 0x0ABC)
                .unwrap()
                .encode::<RawFrame>(300)
                .unwrap();
            assert_eq!(e.frame.data().len(), frames::fd_command_len(k).unwrap());
            let d = decode(&e.frame).unwrap();
            assert_eq!(d.counter, 300u32 as u8);
            let Message::FdCommand(r) = d.message else {
                panic!()
            };
            assert_eq!(r.magnet_count as usize, k);
            assert_eq!(r.status, 0x0ABC);
            assert_close("force", force, r.lqr_force_n, &scaling::LQR_FORCE);
            for i in 0..k {
                assert_close("voltage", v[i], r.voltage_v[i], &scaling::VOLTAGE);
            }
            // Classic.
            let e = CommandStatus {
                lqr_force_n: force,
                status: 0x0123,
            }
            .encode::<RawFrame>(5, false)
            .unwrap();
            let Message::CommandStatus(r) = dec(&e.frame) else {
                panic!()
            };
            assert_eq!(r.status, 0x0123);
            assert_close("force", force, r.lqr_force_n, &scaling::LQR_FORCE);
            for j in 0..frames::MAX_VOLTAGE_FRAMES {
                let Some(g) = CommandVoltages::new(j, k, &v) else {
                    assert!(j * 3 >= k);
                    continue;
                };
                let e = g.encode::<RawFrame>(5).unwrap();
                let Message::CommandVoltages(r) = dec(&e.frame) else {
                    panic!()
                };
                assert_eq!(r.group as usize, j);
                for i in 0..r.count as usize {
                    assert_close("voltage", v[3 * j + i], r.voltage_v[i], &scaling::VOLTAGE);
                }
            }
        }
    }
}

#[test]
fn fd_sensor_round_trip_every_k_and_lengths() {
    let mut rng = Rng(99);
    let expected_len = [0, 20, 24, 32, 32, 48, 48, 48, 64];
    for k in 1..=MAX_MAGNETS {
        let mut g = [0.0; MAX_MAGNETS];
        let mut c = [0.0; MAX_MAGNETS];
        let gv = probe_values(&scaling::GAP, &mut rng);
        let cv = probe_values(&scaling::CURRENT, &mut rng);
        for i in 0..MAX_MAGNETS {
            g[i] = gv[i % 7];
            c[i] = cv[(i + 3) % 7];
        }
        let a = scaling::ACCEL.min();
        let front = scaling::ACCEL.max();
        let e = FdSensor::new(k, g, c, a, true)
            .unwrap()
            .with_front(front, true)
            .encode::<RawFrame>(1000)
            .unwrap();
        assert_eq!(e.frame.data().len(), expected_len[k], "K={k}");
        let Message::FdSensor(r) = dec(&e.frame) else {
            panic!()
        };
        assert_eq!(r.magnet_count as usize, k);
        assert!(r.accel_valid);
        assert_close("accel", a, r.accel_mps2, &scaling::ACCEL);
        assert!(r.accel_front_valid);
        assert_close("front accel", front, r.accel_front_mps2, &scaling::ACCEL);
        for i in 0..k {
            assert_close("gap", g[i], r.gap_m[i], &scaling::GAP);
            assert_close("current", c[i], r.current_a[i], &scaling::CURRENT);
        }
        assert_eq!(r.saturated_mask, 0);
    }
}

#[test]
fn saturation_is_flagged_and_nan_is_marked() {
    // Above / below range: value clamps to the limit and the flag says so.
    let e = MagnetSensor::new(2, 0.75, -1000.0)
        .unwrap()
        .encode::<RawFrame>(1)
        .unwrap();
    assert_eq!(e.saturated, 2);
    let Message::MagnetSensor(r) = dec(&e.frame) else {
        panic!()
    };
    assert_eq!(r.gap_m, scaling::GAP.max());
    assert_eq!(r.current_a, scaling::CURRENT.min());
    assert_eq!(
        r.flags,
        frames::FLAG_GAP_SATURATED | frames::FLAG_CURRENT_SATURATED
    );
    // Negative gap (contact) saturates at 0.
    let e = MagnetSensor::new(0, -0.001, 1.0)
        .unwrap()
        .encode::<RawFrame>(1)
        .unwrap();
    let Message::MagnetSensor(r) = dec(&e.frame) else {
        panic!()
    };
    assert_eq!((r.gap_m, r.flags), (0.0, frames::FLAG_GAP_SATURATED));
    // Half a step above the limit is still in range.
    let e = MagnetSensor::new(0, 0.1, 520.0004)
        .unwrap()
        .encode::<RawFrame>(1)
        .unwrap();
    assert_eq!(e.saturated, 0);
    let e = MagnetSensor::new(0, 0.1, 520.0006)
        .unwrap()
        .encode::<RawFrame>(1)
        .unwrap();
    assert_eq!(e.saturated, 1);
    // Saturated voltage sets the status bit of the FD command.
    let mut v = [0.0; MAX_MAGNETS];
    v[3] = 900.0;
    let e = FdCommand::new(4, v, 0.0, 0)
        .unwrap()
        .encode::<RawFrame>(1)
        .unwrap();
    let Message::FdCommand(r) = dec(&e.frame) else {
        panic!()
    };
    assert_eq!(r.voltage_v[3], scaling::VOLTAGE.max());
    assert_ne!(r.status & frames::STATUS_ENCODE_SATURATED, 0);
    // Classic: the saturated voltage in a voltage frame is flagged in the status frame.
    let mut cmd = CommandSample::zeroed(4);
    cmd.voltage_v[3] = -900.0;
    cmd.lqr_force_n = 1.0;
    let cfg = ProtocolConfig::new(BusMode::Classic, 4, true, false).unwrap();
    let mut out: Vec<RawFrame, MAX_COMMAND_FRAMES> = Vec::new();
    let rep = encode_command_sample(&cfg, &cmd, &mut out).unwrap();
    assert_eq!((rep.frames, rep.saturated), (3, 1));
    let Message::CommandStatus(s) = dec(&out[0]) else {
        panic!()
    };
    assert_ne!(s.status & frames::STATUS_ENCODE_SATURATED, 0);
    // Non-finite values travel as the invalid marker and decode to NaN.
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let e = MagnetSensor::new(1, bad, bad)
            .unwrap()
            .encode::<RawFrame>(1)
            .unwrap();
        assert_eq!((e.non_finite, e.saturated), (2, 0));
        let Message::MagnetSensor(r) = dec(&e.frame) else {
            panic!()
        };
        assert!(r.gap_m.is_nan() && r.current_a.is_nan());
        assert_eq!(&e.frame.data()[2..7], &[0xFF, 0xFF, 0x0F, 0x00, 0x80]);
    }
}

fn frame(id: u16, data: &[u8]) -> RawFrame {
    RawFrame::new(StandardId::new(id).unwrap(), data).unwrap()
}

#[test]
fn corrupt_frames_are_rejected() {
    let good = MagnetSensor::new(3, 0.02, 25.0)
        .unwrap()
        .encode::<RawFrame>(42)
        .unwrap()
        .frame;
    let id = frames::ID_MAGNET_SENSOR_BASE + 3;
    // Every single-bit error in the payload is caught by the CRC.
    for byte in 0..8 {
        for bit in 0..8 {
            let mut d = [0u8; 8];
            d.copy_from_slice(good.data());
            d[byte] ^= 1 << bit;
            assert!(
                matches!(decode(&frame(id, &d)), Err(DecodeError::BadCrc { .. })),
                "byte {byte} bit {bit}"
            );
        }
    }
    // The identifier is inside the CRC: magnet 3's frame relabelled as magnet 4 is rejected.
    assert!(matches!(
        decode(&frame(id + 1, good.data())),
        Err(DecodeError::BadCrc { .. })
    ));
    // Wrong length.
    assert_eq!(
        decode(&frame(id, &good.data()[..7])),
        Err(DecodeError::BadLength {
            id,
            len: 7,
            expected: 8
        })
    );
    assert!(matches!(
        decode(&frame(frames::ID_ACCEL, &[0; 8])),
        Err(DecodeError::BadLength { .. })
    ));
    assert!(matches!(
        decode(&frame(frames::ID_FD_SENSOR, &[0; 4])),
        Err(DecodeError::BadLength { .. })
    ));
    // An FD sensor frame whose length does not match its magnet count.
    let mut fd = [0u8; 48];
    fd[2] = 4;
    fd[0] = maglev_shared::can::crc::frame_crc(frames::ID_FD_SENSOR, &fd);
    assert_eq!(
        decode(&frame(frames::ID_FD_SENSOR, &fd)),
        Err(DecodeError::BadLength {
            id: frames::ID_FD_SENSOR,
            len: 48,
            expected: 32
        })
    );
    fd[2] = 9;
    fd[0] = maglev_shared::can::crc::frame_crc(frames::ID_FD_SENSOR, &fd);
    assert!(matches!(
        decode(&frame(frames::ID_FD_SENSOR, &fd)),
        Err(DecodeError::BadContent { .. })
    ));
    // Unknown, extended and remote.
    assert!(matches!(
        decode(&frame(0x7FF, good.data())),
        Err(DecodeError::UnknownId { id: 0x7FF })
    ));
    let ext = RawFrame::new(ExtendedId::new(0x180).unwrap(), good.data()).unwrap();
    assert!(matches!(decode(&ext), Err(DecodeError::UnknownId { .. })));
    let rtr = RawFrame::new_remote(StandardId::new(id).unwrap(), 8).unwrap();
    assert!(matches!(decode(&rtr), Err(DecodeError::UnknownId { .. })));
}

fn sensor_sample(k: usize, tick: u32, rng: &mut Rng) -> SensorSample {
    let mut s = SensorSample::zeroed(k as u32);
    s.tick = tick;
    for i in 0..k {
        s.gap_m[i] = rng.range(0.0, 0.5);
        s.current_a[i] = rng.range(-520.0, 520.0);
    }
    s.accel_mps2 = rng.range(-80.0, 80.0);
    s.truth_disp_m = rng.range(-0.8, 0.8);
    s.truth_vel_mps = rng.range(-8.0, 8.0);
    s.accel_front_mps2 = rng.range(-80.0, 80.0);
    s.status = sensor::ACCEL_VALID | sensor::ACCEL_FRONT_VALID | sensor::TRUTH_VALID;
    s
}

fn encode_s(cfg: &ProtocolConfig, s: &SensorSample) -> Vec<RawFrame, MAX_SENSOR_FRAMES> {
    let mut out = Vec::new();
    encode_sensor_sample(cfg, s, &mut out).unwrap();
    out
}

#[test]
fn sensor_assembler_round_trip_all_configs() {
    let mut rng = Rng(5);
    for mode in [BusMode::Classic, BusMode::Fd] {
        for k in 1..=MAX_MAGNETS {
            for (accel, truth) in [(true, true), (true, false), (false, false)] {
                let cfg = ProtocolConfig::new(mode, k, accel, truth).unwrap();
                let mut asm = SensorAssembler::new(cfg);
                for tick in 0..300u32 {
                    let s = sensor_sample(k, tick, &mut rng);
                    for f in encode_s(&cfg, &s).iter() {
                        asm.push(f);
                    }
                    let r = asm.pop_ready().expect("tick complete");
                    assert!(asm.pop_ready().is_none());
                    assert_eq!(r.tick, tick);
                    assert_eq!(r.magnet_count as usize, k);
                    for i in 0..k {
                        assert_close("gap", s.gap_m[i], r.gap_m[i], &scaling::GAP);
                        assert_close("current", s.current_a[i], r.current_a[i], &scaling::CURRENT);
                    }
                    let mut want = ((1u32 << k) - 1) << sensor::MAGNET_VALID_SHIFT;
                    if accel || mode == BusMode::Fd {
                        want |= sensor::ACCEL_VALID | sensor::ACCEL_FRONT_VALID;
                        assert_close("accel", s.accel_mps2, r.accel_mps2, &scaling::ACCEL);
                        let (a, b) = (s.accel_front_mps2, r.accel_front_mps2);
                        assert_close("front accel", a, b, &scaling::ACCEL);
                    }
                    if truth {
                        want |= sensor::TRUTH_VALID;
                        assert_close("disp", s.truth_disp_m, r.truth_disp_m, &scaling::TRUTH_DISP);
                        assert_close("vel", s.truth_vel_mps, r.truth_vel_mps, &scaling::TRUTH_VEL);
                    }
                    assert_eq!(r.status, want, "{mode:?} K={k} tick {tick}");
                }
                let c = asm.counters();
                assert_eq!(c.ticks_complete, 300);
                assert_eq!(
                    c.lost + c.repeated + c.stale + c.corrupt() + c.ticks_degraded,
                    0
                );
            }
        }
    }
}

#[test]
fn sensor_assembler_counts_lost_repeated_stale() {
    let mut rng = Rng(6);
    let cfg = ProtocolConfig::new(BusMode::Classic, 4, true, false).unwrap();
    let mut asm = SensorAssembler::new(cfg);
    let ticks: std::vec::Vec<_> = (0..8u32)
        .map(|t| encode_s(&cfg, &sensor_sample(4, t, &mut rng)))
        .collect();
    let first = sensor_sample(4, 0, &mut Rng(6));
    // Tick 0 complete; then a duplicate of its magnet-1 frame → repeated.
    for f in ticks[0].iter() {
        asm.push(f);
    }
    assert_eq!(asm.pop_ready().unwrap().status & sensor::LINK_DEGRADED, 0);
    asm.push(&ticks[0][1]);
    assert_eq!(asm.counters().repeated, 1);
    // Tick 1 without magnet 2; a duplicate within the tick → repeated.
    for (i, f) in ticks[1].iter().enumerate() {
        if i != 2 {
            asm.push(f);
        }
    }
    asm.push(&ticks[1][0]);
    assert_eq!(asm.counters().repeated, 2);
    assert!(asm.pop_ready().is_none(), "tick 1 incomplete");
    // Tick 2's first frame closes tick 1: degraded, magnet 2 holds its tick-0 value.
    asm.push(&ticks[2][0]);
    let r1 = asm.pop_ready().unwrap();
    assert_eq!(r1.tick, 1);
    assert_ne!(r1.status & sensor::LINK_DEGRADED, 0);
    assert_eq!(
        (r1.status & sensor::MAGNET_VALID_MASK) >> sensor::MAGNET_VALID_SHIFT,
        0b1011
    );
    assert_close("held gap", first.gap_m[2], r1.gap_m[2], &scaling::GAP);
    assert_eq!(asm.counters().lost, 1);
    // The missing frame arrives late → stale, not accepted.
    asm.push(&ticks[1][2]);
    assert_eq!(asm.counters().stale, 1);
    for f in ticks[2].iter().skip(1) {
        asm.push(f);
    }
    assert_eq!(asm.pop_ready().unwrap().tick, 2);
    // Ticks 3 and 4 lost entirely; tick 5 arrives → 2 lost ticks × 6 frames.
    for f in ticks[5].iter() {
        asm.push(f);
    }
    let r5 = asm.pop_ready().unwrap();
    assert_eq!(r5.tick, 5);
    assert_eq!(r5.status & sensor::LINK_DEGRADED, 0);
    let c = *asm.counters();
    assert_eq!((c.lost, c.lost_ticks), (1 + 12, 2));
    // A deadline with only 2 frames of tick 6: expire emits tick 6 degraded.
    asm.push(&ticks[6][0]);
    asm.push(&ticks[6][4]);
    let r6 = asm.expire();
    assert_eq!(r6.tick, 6);
    assert_ne!(r6.status & sensor::LINK_DEGRADED, 0);
    assert_ne!(r6.status & sensor::ACCEL_VALID, 0);
    assert_eq!(asm.counters().lost, 13 + 4);
    // A deadline with nothing: tick 7 emitted degraded with no fresh bits.
    let r7 = asm.expire();
    assert_eq!(r7.tick, 7);
    assert_eq!(r7.status, sensor::LINK_DEGRADED);
    assert_eq!(asm.counters().lost_ticks, 3);
    // Tick 7's frames now are stale; command frames on the bus are foreign.
    asm.push(&ticks[7][0]);
    assert_eq!(asm.counters().stale, 2);
    let mut cmds: Vec<RawFrame, MAX_COMMAND_FRAMES> = Vec::new();
    encode_command_sample(&cfg, &CommandSample::zeroed(4), &mut cmds).unwrap();
    asm.push(&cmds[0]);
    assert_eq!(asm.counters().foreign, 1);
    // A magnet beyond K is an unexpected id.
    let m7 = MagnetSensor::new(7, 0.02, 1.0)
        .unwrap()
        .encode::<RawFrame>(8)
        .unwrap()
        .frame;
    asm.push(&m7);
    assert_eq!(asm.counters().unknown_id, 1);
    assert_eq!(asm.counters().ticks_degraded, 3);
}

#[test]
fn truth_frame_without_truth_completes_the_tick() {
    let mut rng = Rng(12);
    for mode in [BusMode::Classic, BusMode::Fd] {
        let cfg = ProtocolConfig::new(mode, 4, true, true).unwrap();
        let mut asm = SensorAssembler::new(cfg);
        let mut s = sensor_sample(4, 0, &mut rng);
        s.status &= !sensor::TRUTH_VALID;
        let frames = encode_s(&cfg, &s);
        assert_eq!(frames.len(), cfg.sensor_frame_lengths().len());
        for f in frames.iter() {
            asm.push(f);
        }
        let r = asm.pop_ready().expect("complete without truth");
        assert_eq!(r.status & (sensor::TRUTH_VALID | sensor::LINK_DEGRADED), 0);
        assert_eq!(
            (r.truth_disp_m, r.truth_vel_mps),
            (0.0, 0.0),
            "last good (none yet)"
        );
    }
}

#[test]
fn counter_wraps_across_256_ticks() {
    let mut rng = Rng(8);
    let cfg = ProtocolConfig::new(BusMode::Fd, 8, true, true).unwrap();
    let mut asm = SensorAssembler::new(cfg);
    for tick in 0..1000u32 {
        if tick % 97 == 13 {
            continue; // a lost tick now and then
        }
        for f in encode_s(&cfg, &sensor_sample(8, tick, &mut rng)).iter() {
            asm.push(f);
        }
        while let Some(r) = asm.pop_ready() {
            assert_eq!(r.tick, tick);
        }
    }
    let c = asm.counters();
    let skipped = (0..1000u32).filter(|t| t % 97 == 13).count() as u32;
    assert_eq!(c.lost_ticks, skipped);
    assert_eq!(c.lost, 2 * skipped);
    assert_eq!(c.ticks_complete, 1000 - skipped);
}

#[test]
fn command_assembler_round_trip_and_loss() {
    let mut rng = Rng(9);
    for mode in [BusMode::Classic, BusMode::Fd] {
        for k in 1..=MAX_MAGNETS {
            let cfg = ProtocolConfig::new(mode, k, true, true).unwrap();
            let mut asm = CommandAssembler::new(cfg);
            let mut lost_frames = 0;
            for tick in 10..200u32 {
                let mut c = CommandSample::zeroed(k as u32);
                c.tick = tick;
                for i in 0..k {
                    c.voltage_v[i] = rng.range(-650.0, 650.0);
                }
                c.lqr_force_n = rng.range(-8.0e5, 8.0e5);
                c.status = tick & 0x7FF;
                let mut out: Vec<RawFrame, MAX_COMMAND_FRAMES> = Vec::new();
                encode_command_sample(&cfg, &c, &mut out).unwrap();
                let drop = mode == BusMode::Classic && k > 3 && tick % 10 == 0;
                for (i, f) in out.iter().enumerate() {
                    if drop && i == 2 {
                        lost_frames += 1;
                        continue;
                    }
                    asm.push(f);
                    asm.push(f); // every frame twice: the copy is a repeat
                }
                let r = if drop {
                    asm.expire()
                } else {
                    asm.pop_ready().unwrap()
                };
                assert_eq!(r.sample.tick, tick);
                assert_eq!(r.degraded, drop);
                assert!(r.status_fresh);
                assert_eq!(r.sample.status, c.status);
                assert_close(
                    "force",
                    c.lqr_force_n,
                    r.sample.lqr_force_n,
                    &scaling::LQR_FORCE,
                );
                for i in 0..k {
                    if drop && (3..6).contains(&i) {
                        assert_eq!(r.voltage_fresh_mask & (1 << i), 0);
                        continue;
                    }
                    assert_ne!(r.voltage_fresh_mask & (1 << i), 0);
                    assert_close(
                        "voltage",
                        c.voltage_v[i],
                        r.sample.voltage_v[i],
                        &scaling::VOLTAGE,
                    );
                }
            }
            let n = asm.counters();
            assert_eq!(n.lost, lost_frames, "{mode:?} K={k}");
            assert_eq!(n.repeated, n.accepted, "{mode:?} K={k}");
        }
    }
}

#[test]
fn garbage_never_panics_and_every_frame_is_counted() {
    let mut rng = Rng(0xDEAD_BEEF);
    for mode in [BusMode::Classic, BusMode::Fd] {
        let cfg = ProtocolConfig::new(mode, 4, true, true).unwrap();
        let mut sa = SensorAssembler::new(cfg);
        let mut ca = CommandAssembler::new(cfg);
        let good = encode_s(&cfg, &sensor_sample(4, 3, &mut rng));
        let n = 60_000u32;
        for i in 0..n {
            let f = match i % 3 {
                // Random id near the protocol's range, random length and bytes.
                0 => {
                    let id = 0x0E0 + (rng.next() % 0x140) as u16;
                    let len = frames::FD_LENGTHS[(rng.next() % 16) as usize];
                    let mut d = [0u8; 64];
                    for b in d.iter_mut() {
                        *b = rng.next() as u8;
                    }
                    frame(id, &d[..len])
                }
                // A valid frame with a few random bytes changed (or its counter).
                1 => {
                    let g = &good[(rng.next() % good.len() as u64) as usize];
                    let mut d = [0u8; 64];
                    let len = g.data().len();
                    d[..len].copy_from_slice(g.data());
                    for _ in 0..(rng.next() % 3) {
                        d[(rng.next() % len as u64) as usize] = rng.next() as u8;
                    }
                    frame(g.id_raw(), &d[..len])
                }
                // A valid frame with a correct CRC but random content (counter, values).
                _ => {
                    let g = &good[(rng.next() % good.len() as u64) as usize];
                    let len = g.data().len();
                    let mut d = [0u8; 64];
                    for b in d.iter_mut().take(len) {
                        *b = rng.next() as u8;
                    }
                    d[0] = maglev_shared::can::crc::frame_crc(g.id_raw(), &d[..len]);
                    frame(g.id_raw(), &d[..len])
                }
            };
            sa.push(&f);
            ca.push(&f);
            let _ = sa.pop_ready();
            let _ = ca.pop_ready();
            if i % 1000 == 0 {
                let s = sa.expire();
                assert!(s.magnet_count == 4);
                let _ = ca.expire();
            }
        }
        for c in [sa.counters(), ca.counters()] {
            let total = c.accepted + c.repeated + c.stale + c.corrupt() + c.foreign;
            assert_eq!(
                total, n,
                "{mode:?}: every frame lands in exactly one counter"
            );
            assert!(
                c.bad_crc > n / 10 && c.unknown_id > n / 10,
                "{mode:?}: {c:?}"
            );
        }
    }
}

/// The FD bus's in-place paths (FD sensor and truth frames read without `decode`) count every
/// frame as `decode` judges it: a frame `decode` rejects raises exactly its error's counter, a
/// frame it accepts is placed (accepted, repeated or stale) or counted foreign / bad content.
#[test]
fn in_place_paths_count_each_frame_as_decode_judges_it() {
    use maglev_shared::can::LinkCounters;
    let mut seen = [0u32; 6];
    let mut rng = Rng(0x5EED_F00D);
    let cfg = ProtocolConfig::new(BusMode::Fd, 4, true, true).unwrap();
    let mut sa = SensorAssembler::new(cfg);
    let good = encode_s(&cfg, &sensor_sample(4, 3, &mut rng));
    let tally = |c: &LinkCounters| {
        [
            c.bad_crc,
            c.bad_length,
            c.unknown_id,
            c.bad_content,
            c.foreign,
            c.accepted + c.repeated + c.stale,
        ]
    };
    for i in 0..60_000u32 {
        let g = &good[(rng.next() % good.len() as u64) as usize];
        // Mostly the bus's own identifiers; every fifth frame any id near the protocol's.
        let id = if i % 5 == 4 {
            0x0E0 + (rng.next() % 0x140) as u16
        } else {
            g.id_raw()
        };
        let mut d = [0u8; 64];
        let len = match i % 4 {
            0 => frames::FD_LENGTHS[(rng.next() % 16) as usize],
            _ => g.data().len(),
        };
        for b in d.iter_mut().take(len) {
            *b = rng.next() as u8;
        }
        if i % 4 == 1 {
            d[..len].copy_from_slice(g.data());
            d[1] = rng.next() as u8 % 8;
            d[(rng.next() % len as u64) as usize] ^= (rng.next() % 2) as u8;
        }
        if i % 4 == 2 && len > frames::BYTE_FD_SENSOR_K {
            d[frames::BYTE_FD_SENSOR_K] = (rng.next() % 10) as u8;
        }
        if i % 8 != 7 {
            d[0] = maglev_shared::can::crc::frame_crc(id, &d[..len]);
        }
        let f = frame(id, &d[..len]);
        let before = tally(sa.counters());
        sa.push(&f);
        let _ = sa.pop_ready();
        let after = tally(sa.counters());
        let slot = match decode(&f) {
            Err(DecodeError::BadCrc { .. }) => 0,
            Err(DecodeError::BadLength { .. }) => 1,
            Err(DecodeError::UnknownId { .. }) => 2,
            Err(DecodeError::BadContent { .. }) => 3,
            Ok(m) if m.kind.direction() == frames::Direction::Command => 4,
            Ok(m) => match m.message {
                Message::FdSensor(s) if s.magnet_count != 4 => 3,
                _ if matches!(m.kind, FrameKind::FdSensor | FrameKind::SimTruth) => 5,
                _ => 2,
            },
        };
        for (j, (b, a)) in before.iter().zip(after).enumerate() {
            assert_eq!(
                a - b,
                u32::from(j == slot),
                "frame {i} ({f:?}): counter {j}"
            );
        }
        seen[slot] += 1;
    }
    // Every verdict occurred.
    for (j, n) in seen.iter().enumerate() {
        assert!(*n > 30, "verdict {j} seen {n} times: {seen:?}");
    }
}

trait IdRaw {
    fn id_raw(&self) -> u16;
}
impl IdRaw for RawFrame {
    fn id_raw(&self) -> u16 {
        match self.id() {
            embedded_can::Id::Standard(s) => s.as_raw(),
            embedded_can::Id::Extended(_) => 0,
        }
    }
}

#[test]
fn bus_load_matches_hand_counted_frames() {
    // Classic, 8 data bytes, 11-bit id: 111 bits + 24 stuff bits = 135 (Davis et al. 2007).
    assert_eq!(classic_frame_bits(8), 135);
    assert_eq!(classic_frame_bits(0), 55);
    // FD 64 bytes: 34 nominal; data 1+4+512 + (⌊533/4⌋−4 = 129) + 4 + 21 + 7 = 678.
    assert_eq!(fd_frame_bits(64), (34, 678));
    // FD 8 bytes: data 1+4+64 + (⌊85/4⌋−4 = 17) + 4 + 17 + 6 = 113.
    assert_eq!(fd_frame_bits(8), (34, 113));
    let load = |mode, k, truth, d| {
        let cfg = ProtocolConfig::new(mode, k, true, truth).unwrap();
        bus_load(&cfg, 1_000_000, d, 1e-3).load
    };
    // Classic K=2: 2·135 + 2·115 (accel and front accel, 6 B) + 125 (status, 7 B) + 115
    // (voltages, 6 B) = 740 µs.
    assert!((load(BusMode::Classic, 2, false, 0) - 0.740).abs() < 1e-9);
    // Classic 1 Mbit/s cannot carry K = 4 or 8 at 1 kHz.
    assert!(load(BusMode::Classic, 4, false, 0) > 1.0);
    assert!(load(BusMode::Classic, 8, false, 0) > 1.5);
    // FD 1M/5M, K = 8 with the sim truth frame: comfortably below 50 %.
    let fd8 = load(BusMode::Fd, 8, true, 5_000_000);
    assert!(fd8 < 0.35, "{fd8}");
    // 2 Mbit/s data still fits K = 8 below 65 % (63.6 %: the 64-byte sensor frame of 12 + 5·8).
    assert!(load(BusMode::Fd, 8, true, 2_000_000) < 0.65);
    // The default bus (FD 1M/5M, the scenario's `[can]` defaults) with the default K = 4.
    let cfg = ProtocolConfig::new(BusMode::Fd, 4, true, true).unwrap();
    assert!(bus_load(&cfg, 1_000_000, 5_000_000, 1e-3).load < 0.3);
}

#[cfg(target_os = "linux")]
#[test]
fn works_with_socketcan_frames() {
    use socketcan::{CanAnyFrame, CanDataFrame, CanFdFrame};
    let mut rng = Rng(11);
    let s = sensor_sample(8, 77, &mut rng);
    // Classic over socketcan's classic frames.
    let cfg = ProtocolConfig::new(BusMode::Classic, 8, true, true).unwrap();
    let mut out: Vec<CanDataFrame, MAX_SENSOR_FRAMES> = Vec::new();
    encode_sensor_sample(&cfg, &s, &mut out).unwrap();
    let mut asm = SensorAssembler::new(cfg);
    for f in out.iter() {
        asm.push(f);
    }
    let r = asm.pop_ready().unwrap();
    assert_eq!(r.tick, 77);
    assert_close("gap", s.gap_m[7], r.gap_m[7], &scaling::GAP);
    // FD does not fit a classic frame type: an error, not a panic.
    let fd = ProtocolConfig::new(BusMode::Fd, 8, true, true).unwrap();
    assert!(matches!(
        encode_sensor_sample(&fd, &s, &mut out),
        Err(maglev_shared::can::EncodeError::FrameRejected { id: 0x170, len: 64 })
    ));
    // FD over CanFdFrame and CanAnyFrame.
    let mut fdo: Vec<CanFdFrame, MAX_SENSOR_FRAMES> = Vec::new();
    encode_sensor_sample(&fd, &s, &mut fdo).unwrap();
    let mut anyo: Vec<CanAnyFrame, MAX_SENSOR_FRAMES> = Vec::new();
    encode_sensor_sample(&fd, &s, &mut anyo).unwrap();
    let mut a1 = SensorAssembler::new(fd);
    let mut a2 = SensorAssembler::new(fd);
    for f in fdo.iter() {
        a1.push(f);
    }
    for f in anyo.iter() {
        a2.push(f);
    }
    let (r1, r2) = (a1.pop_ready().unwrap(), a2.pop_ready().unwrap());
    assert_eq!(r1, r2);
    assert_close(
        "current",
        s.current_a[5],
        r1.current_a[5],
        &scaling::CURRENT,
    );
}

/// A replayed frame more than 128 ticks old reads, with the 8-bit counter, as a frame from the
/// future: it must be rejected as stale (not make the assembler jump and stall the loop);
/// a sender that really jumped ahead is followed after a few consistent ticks.
#[test]
fn replayed_old_frame_is_rejected_and_a_real_jump_resyncs() {
    let mut rng = Rng(9);
    let cfg = ProtocolConfig::new(BusMode::Fd, 4, true, false).unwrap();
    let mut asm = SensorAssembler::new(cfg);
    let old = encode_s(&cfg, &sensor_sample(4, 0, &mut rng));
    for tick in 0..300u32 {
        for f in encode_s(&cfg, &sensor_sample(4, tick, &mut rng)).iter() {
            asm.push(f);
        }
        assert_eq!(asm.pop_ready().unwrap().tick, tick);
        if tick == 200 {
            // tick 0's frame replayed at tick 200: counter 0 = 200 + 56 (mod 256) reads "ahead"
            asm.push(&old[0]);
            assert!(asm.pop_ready().is_none());
            assert_eq!(asm.counters().stale, 1);
        }
    }
    let c = *asm.counters();
    assert_eq!(
        (c.lost, c.lost_ticks, c.ticks_degraded, c.ticks_complete),
        (0, 0, 0, 300)
    );
    // The sender jumps 100 ticks ahead (e.g. restarted): after RESYNC_TICKS ticks we follow it.
    let mut resynced = None;
    for tick in 400..410u32 {
        for f in encode_s(&cfg, &sensor_sample(4, tick, &mut rng)).iter() {
            asm.push(f);
        }
        if let Some(r) = asm.pop_ready() {
            resynced.get_or_insert(r.tick);
        }
    }
    let first = resynced.expect("resync after a real jump");
    assert!(
        (400..400 + maglev_shared::can::assembler::RESYNC_TICKS + 1).contains(&first),
        "resynced at tick {first}"
    );
}
