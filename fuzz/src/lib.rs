//! What the fuzz targets share: turning fuzzer bytes into CAN frames, protocol configurations,
//! sensor samples and controllers, and the checks every controller output must pass.

use embedded_can::{ExtendedId, Frame, Id, StandardId};
use maglev_firmware::controller::Controller;
use maglev_scenario::{LawForm, Scenario};
use maglev_shared::can::frames::FD_LENGTHS;
use maglev_shared::can::{BusMode, ProtocolConfig, RawFrame};
use maglev_shared::params::ControllerParams;
use maglev_shared::{CommandSample, MAX_MAGNETS, SensorSample};

/// A cursor over the fuzzer's bytes; reads past the end give zeros.
pub struct Bytes<'a> {
    data: &'a [u8],
}

impl<'a> Bytes<'a> {
    /// A cursor at the start of `data`.
    pub fn new(data: &'a [u8]) -> Self {
        Self { data }
    }

    /// Whether every byte was read.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// The next byte (0 past the end).
    pub fn u8(&mut self) -> u8 {
        let (first, rest) = self
            .data
            .split_first()
            .map_or((0, &[][..]), |(f, r)| (*f, r));
        self.data = rest;
        first
    }

    /// The next little-endian u16.
    pub fn u16(&mut self) -> u16 {
        u16::from_le_bytes([self.u8(), self.u8()])
    }

    /// The next little-endian u32.
    pub fn u32(&mut self) -> u32 {
        u32::from_le_bytes([self.u8(), self.u8(), self.u8(), self.u8()])
    }

    /// The next f32 bit pattern (NaN, ∞ and subnormals included).
    pub fn f32(&mut self) -> f32 {
        f32::from_bits(self.u32())
    }

    /// The next `n` bytes (fewer at the end).
    pub fn take(&mut self, n: usize) -> &'a [u8] {
        let (head, tail) = self.data.split_at(n.min(self.data.len()));
        self.data = tail;
        head
    }
}

/// A protocol configuration from two bytes: mode, K in 1..=8, accelerometer and truth nodes.
pub fn protocol(b: &mut Bytes) -> ProtocolConfig {
    let flags = b.u8();
    let mode = if flags & 1 != 0 {
        BusMode::Fd
    } else {
        BusMode::Classic
    };
    let k = 1 + usize::from(b.u8()) % MAX_MAGNETS;
    ProtocolConfig::new(mode, k, flags & 2 != 0, flags & 4 != 0)
        .unwrap_or_else(|| unreachable!("k is in 1..=MAX_MAGNETS"))
}

/// A frame: a header byte (extended id, remote, length code), an identifier and a payload.
/// Identifiers are steered towards the protocol's range (0x100..0x200) half of the time.
pub fn frame(b: &mut Bytes) -> RawFrame {
    let head = b.u8();
    let extended = head & 0x80 != 0;
    let remote = head & 0x40 != 0;
    let raw = b.u32();
    let id: Id = if extended {
        Id::Extended(ExtendedId::new(raw & 0x1FFF_FFFF).unwrap_or(ExtendedId::ZERO))
    } else {
        let std = if head & 0x20 != 0 {
            0x100 | (raw as u16 & 0xFF)
        } else {
            raw as u16 & 0x7FF
        };
        Id::Standard(StandardId::new(std).unwrap_or(StandardId::ZERO))
    };
    if remote {
        return RawFrame::new_remote(id, usize::from(head & 0x07))
            .unwrap_or_else(|| unreachable!("dlc <= 8"));
    }
    let len = FD_LENGTHS[usize::from(head & 0x0F)];
    let mut data = [0u8; 64];
    let got = b.take(len);
    data[..got.len()].copy_from_slice(got);
    RawFrame::new(id, &data[..len]).unwrap_or_else(|| unreachable!("an FD length"))
}

/// A controller for the default scenario: the paper law, or the gap law with non-zero gains.
pub fn controller(b: &mut Bytes) -> (Controller, ControllerParams) {
    let mut s = Scenario::default();
    if b.u8() & 1 != 0 {
        s.controller.law = LawForm::Gap;
        s.controller.gap.gains = Some([40.0, 2.0e4, 600.0, 5.0, 0.3]);
    }
    let s = s
        .validate()
        .unwrap_or_else(|e| unreachable!("the fuzz controller's scenario is valid: {e}"));
    let p = maglev_scenario::controller_params(&s);
    (Controller::new(p), p)
}

/// A sensor sample near equilibrium, perturbed by the fuzzer (or, for a flag byte, raw).
pub fn sample(b: &mut Bytes, p: &ControllerParams, tick: u32) -> SensorSample {
    let mode = b.u8();
    let mut s = SensorSample::zeroed(p.magnet_count as u32);
    s.tick = if mode & 1 != 0 { b.u32() } else { tick };
    if mode & 2 != 0 {
        s.magnet_count = b.u32();
        s.version = b.u32();
    }
    s.status = if mode & 4 != 0 { b.u32() } else { 0 };
    let raw = mode & 8 != 0;
    let i0 = p.nominal_gap_m * p.gamma0_apm;
    for k in 0..MAX_MAGNETS {
        let (dg, di) = (b.u16() as i16, b.u16() as i16);
        s.gap_m[k] = if raw {
            b.f32()
        } else {
            p.nominal_gap_m * (1.0 + f32::from(dg) / 40_000.0)
        };
        s.current_a[k] = if raw {
            b.f32()
        } else {
            i0 * (1.0 + f32::from(di) / 40_000.0)
        };
    }
    s.accel_mps2 = if raw {
        b.f32()
    } else {
        f32::from(b.u16() as i16) / 1000.0
    };
    s.truth_disp_m = b.f32();
    s.truth_vel_mps = b.f32();
    s.accel_front_mps2 = if raw {
        b.f32()
    } else {
        f32::from(b.u16() as i16) / 1000.0
    };
    s
}

/// Panics unless every voltage of `cmd` is finite and within the amplifier limits.
pub fn check_command(cmd: &CommandSample, p: &ControllerParams) {
    for (k, v) in cmd.voltage_v.iter().enumerate() {
        assert!(
            v.is_finite(),
            "magnet {k}: voltage {v} not finite ({cmd:?})"
        );
        if k < p.magnet_count {
            assert!(
                (p.voltage_min_v..=p.voltage_max_v).contains(v),
                "magnet {k}: {v} V outside {}..={} V",
                p.voltage_min_v,
                p.voltage_max_v
            );
        }
    }
    assert!(
        cmd.lqr_force_n.is_finite(),
        "LQR force {} not finite",
        cmd.lqr_force_n
    );
}
