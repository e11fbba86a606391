//! Faults injected into a run (issue 10 robustness; issue 12's fault campaign, `host-sim faults`).
//!
//! The scenario's `[[faults]]` entries (`maglev_scenario::FaultConfig`: a kind, its
//! parameters, a start tick and an optional duration) are parsed once into a [`FaultPlan`] of
//! typed [`Fault`]s. Each kind acts where the hardware it models sits:
//!
//! | kind | acts in | effect |
//! |---|---|---|
//! | `amplifier_dead { magnet }` | the runner, between link and plant ([`FaultPlan::applied`]) | that magnet's coil gets 0 V whatever is commanded |
//! | `amplifier_saturated { magnet }` | the same | that magnet's coil gets the upper voltage limit |
//! | `gap_stuck`, `gap_offset`, `gap_noise`, `gap_dropout { magnet }`, `accel_stuck` | the runner, between plant and link ([`SensorFaults`]) | the reading the controller gets |
//! | `plant_stall` | the runner ([`FaultPlan::stalled`]) | no sample is sent; the amplifiers hold the last command |
//! | `can_frame_loss`, `can_bit_flip { rate }`, `can_delay { delay_ticks }`, `can_babble { rate }` | the `can-loopback` bus ([`BusFaults`]) | frames lost, flipped, held back, or foreign frames added |
//! | `can_bus_off` | the `can-loopback` bus ([`BusFaults`]) | no frame crosses while it acts; each tick is counted as a bus error (`LinkStats::bus_errors`) |
//! | `controller_restart` | the runner ([`FaultPlan::restart`]) and the link (`ControllerLink::kill_controller` / `restart_controller`) | the controller is killed on its first tick, the amplifiers hold the last command, a fresh controller is started (handshake again) on its end |
//!
//! A new kind is a new [`Fault`] variant (and its `FaultKind` + parameter fields in the config),
//! handled where it acts; the plan, the windows and the seeding stay as they are. The paper
//! loop form (`controller.loop = "paper"`) has no command and no link, so no fault acts there.

mod bus;
mod sensor;

pub use bus::{BusFaultCounts, BusFaults, BusVerdict, FrameLoss};
pub use sensor::SensorFaults;

use maglev_scenario::{FaultConfig, FaultKind, Scenario};
use maglev_shared::CommandSample;

/// One fault, with its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fault {
    /// Magnet `magnet`'s amplifier delivers 0 V.
    AmplifierDead {
        /// Magnet index (0-based, nose first).
        magnet: usize,
    },
    /// Magnet `magnet`'s amplifier delivers its upper voltage limit.
    AmplifierSaturated {
        /// Magnet index.
        magnet: usize,
    },
    /// Each CAN frame is lost with probability `rate`.
    CanFrameLoss {
        /// Loss probability per frame (0..=1).
        rate: f64,
    },
    /// Each CAN frame gets one payload bit flipped with probability `rate`.
    CanBitFlip {
        /// Probability per frame (0..=1).
        rate: f64,
    },
    /// Every CAN frame is held back `ticks` ticks.
    CanDelay {
        /// The delay [ticks].
        ticks: u32,
    },
    /// A foreign frame is added before each frame with probability `rate`.
    CanBabble {
        /// Probability per frame (0..=1).
        rate: f64,
    },
    /// Magnet `magnet`'s gap reading is held at its value of the first faulty tick.
    GapStuck {
        /// Magnet index.
        magnet: usize,
    },
    /// Magnet `magnet`'s gap reading is off by `offset_m`.
    GapOffset {
        /// Magnet index.
        magnet: usize,
        /// The offset [m].
        offset_m: f32,
    },
    /// White noise on magnet `magnet`'s gap reading.
    GapNoise {
        /// Magnet index.
        magnet: usize,
        /// RMS [m].
        rms_m: f32,
    },
    /// Magnet `magnet`'s gap sensor gives NaN.
    GapDropout {
        /// Magnet index.
        magnet: usize,
    },
    /// The accelerometer reading is held at its value of the first faulty tick.
    AccelStuck,
    /// The front accelerometer's reading is held at its value of the first faulty tick.
    AccelFrontStuck,
    /// The front accelerometer gives no reading (`ACCEL_FRONT_VALID` cleared).
    AccelFrontDropout,
    /// No sample is sent; the amplifiers hold the last command.
    PlantStall,
    /// The bus is off: no frame crosses.
    CanBusOff,
    /// The controller is killed on the first tick and restarted after the last.
    ControllerRestart,
}

impl Fault {
    /// The typed fault of a validated `[[faults]]` entry (a missing parameter falls back to a
    /// harmless value rather than panicking).
    fn of(f: &FaultConfig) -> Self {
        let magnet = f.magnet.unwrap_or(u32::MAX) as usize;
        let rate = f.rate.unwrap_or(0.0);
        match f.kind {
            FaultKind::AmplifierDead => Self::AmplifierDead { magnet },
            FaultKind::AmplifierSaturated => Self::AmplifierSaturated { magnet },
            FaultKind::CanFrameLoss => Self::CanFrameLoss { rate },
            FaultKind::CanBitFlip => Self::CanBitFlip { rate },
            FaultKind::CanBabble => Self::CanBabble { rate },
            FaultKind::CanDelay => Self::CanDelay {
                ticks: f.delay_ticks.unwrap_or(0),
            },
            FaultKind::GapStuck => Self::GapStuck { magnet },
            FaultKind::GapOffset => Self::GapOffset {
                magnet,
                offset_m: f.offset_m.unwrap_or(0.0) as f32,
            },
            FaultKind::GapNoise => Self::GapNoise {
                magnet,
                rms_m: f.rms_m.unwrap_or(0.0) as f32,
            },
            FaultKind::GapDropout => Self::GapDropout { magnet },
            FaultKind::AccelStuck => Self::AccelStuck,
            FaultKind::AccelFrontStuck => Self::AccelFrontStuck,
            FaultKind::AccelFrontDropout => Self::AccelFrontDropout,
            FaultKind::PlantStall => Self::PlantStall,
            FaultKind::CanBusOff => Self::CanBusOff,
            FaultKind::ControllerRestart => Self::ControllerRestart,
        }
    }
}

/// The step of a `controller_restart` due on a tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RestartStep {
    /// Kill the controller (its window starts).
    Kill,
    /// Start a fresh controller (its window has ended).
    Start,
}

/// A fault and the ticks it acts on: `start_tick ≤ tick < end_tick` (no end = to the end).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scheduled {
    /// The fault.
    pub fault: Fault,
    /// First tick.
    pub start_tick: u32,
    /// First tick it no longer acts on (None: to the end of the run).
    pub end_tick: Option<u32>,
}

impl Scheduled {
    /// Whether it acts on `tick`.
    pub fn active(&self, tick: u32) -> bool {
        tick >= self.start_tick && self.end_tick.is_none_or(|e| tick < e)
    }
}

/// Every fault of a run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FaultPlan {
    /// In scenario order.
    pub faults: Vec<Scheduled>,
    /// The scenario seed (for the seeded kinds).
    pub seed: u64,
    /// The amplifiers' upper voltage limit [V] (`amplifier_saturated`).
    pub voltage_max_v: f32,
}

impl FaultPlan {
    /// The plan of a validated scenario (`Scenario::validate` checked every parameter).
    pub fn from_scenario(s: &Scenario) -> Self {
        let faults = s
            .faults
            .iter()
            .map(|f| Scheduled {
                fault: Fault::of(f),
                start_tick: f.start_tick,
                end_tick: f.duration_ticks.map(|d| f.start_tick.saturating_add(d)),
            })
            .collect();
        Self {
            faults,
            seed: s.seed,
            voltage_max_v: s.magnets.voltage_max_v as f32,
        }
    }

    /// No faults at all.
    pub fn is_empty(&self) -> bool {
        self.faults.is_empty()
    }

    /// The faults acting on `tick`.
    fn active(&self, tick: u32) -> impl Iterator<Item = &Scheduled> {
        self.faults.iter().filter(move |f| f.active(tick))
    }

    /// The command the plant's amplifiers actually deliver on `tick`: dead amplifiers give 0 V,
    /// saturated ones their upper limit.
    pub fn applied(&self, tick: u32, cmd: &CommandSample) -> CommandSample {
        let mut out = *cmd;
        for f in self.active(tick) {
            let (magnet, volts) = match f.fault {
                Fault::AmplifierDead { magnet } => (magnet, 0.0),
                Fault::AmplifierSaturated { magnet } => (magnet, self.voltage_max_v),
                _ => continue,
            };
            if let Some(v) = out.voltage_v.get_mut(magnet) {
                *v = volts;
            }
        }
        out
    }

    /// Whether the plant side stalls on `tick` (`plant_stall`: no sample sent).
    pub fn stalled(&self, tick: u32) -> bool {
        self.active(tick)
            .any(|f| matches!(f.fault, Fault::PlantStall))
    }

    /// What a `controller_restart` does on `tick`: kill the controller on the first tick of
    /// its window, start a fresh one on the first tick after it (None otherwise).
    pub fn restart(&self, tick: u32) -> Option<RestartStep> {
        self.faults.iter().find_map(|f| match f.fault {
            Fault::ControllerRestart if f.start_tick == tick => Some(RestartStep::Kill),
            Fault::ControllerRestart if f.end_tick == Some(tick) => Some(RestartStep::Start),
            _ => None,
        })
    }

    /// Whether a `controller_restart` window covers `tick` (the controller is down).
    pub fn controller_down(&self, tick: u32) -> bool {
        self.active(tick)
            .any(|f| matches!(f.fault, Fault::ControllerRestart))
    }

    /// The sensor faults of the plan, if it has any.
    pub fn sensor_faults(&self) -> Option<SensorFaults> {
        SensorFaults::new(self)
    }

    /// The frame-loss process of the CAN links, if the plan loses frames.
    pub fn frame_loss(&self) -> Option<FrameLoss> {
        FrameLoss::new(self)
    }

    /// Everything the plan does on a CAN bus, if it does anything there.
    pub fn bus_faults<D: Copy>(&self) -> Option<BusFaults<D>> {
        BusFaults::new(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(faults: &str) -> Scenario {
        crate::scenario::from_toml_str(faults, &[])
            .unwrap()
            .into_inner()
    }

    #[test]
    fn dead_amplifier_gives_zero_volts_in_its_window_only() {
        let s = scenario(
            "[[faults]]\nkind = \"amplifier_dead\"\nmagnet = 2\nstart_tick = 10\nduration_ticks = 5\n",
        );
        let plan = FaultPlan::from_scenario(&s);
        let mut cmd = CommandSample::zeroed(4);
        cmd.voltage_v[..4].copy_from_slice(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(plan.applied(9, &cmd), cmd);
        assert_eq!(
            &plan.applied(10, &cmd).voltage_v[..4],
            &[1.0, 2.0, 0.0, 4.0]
        );
        assert_eq!(
            &plan.applied(14, &cmd).voltage_v[..4],
            &[1.0, 2.0, 0.0, 4.0]
        );
        assert_eq!(plan.applied(15, &cmd), cmd);
        assert!(plan.frame_loss().is_none());
    }

    #[test]
    fn frame_loss_rate_is_met_and_seeded() {
        let s = scenario("[[faults]]\nkind = \"can_frame_loss\"\nrate = 0.01\n");
        let plan = FaultPlan::from_scenario(&s);
        let mut a = plan.frame_loss().unwrap();
        let mut b = plan.frame_loss().unwrap();
        let n = 200_000;
        let draws: Vec<bool> = (0..n).map(|i| a.drops(i)).collect();
        let again: Vec<bool> = (0..n).map(|i| b.drops(i)).collect();
        assert_eq!(draws, again);
        let rate = a.lost as f64 / n as f64;
        // binomial: σ = √(p(1−p)/n) ≈ 2.2e-4; 5σ
        assert!((rate - 0.01).abs() < 1.1e-3, "rate {rate}");
    }

    #[test]
    fn bad_fault_parameters_name_the_field() {
        for (toml, field) in [
            (
                "[[faults]]\nkind = \"amplifier_dead\"\n",
                "faults[0].magnet",
            ),
            (
                "[[faults]]\nkind = \"amplifier_dead\"\nmagnet = 4\n",
                "faults[0].magnet",
            ),
            (
                "[[faults]]\nkind = \"can_frame_loss\"\nrate = 1.5\n",
                "faults[0].rate",
            ),
            (
                "[[faults]]\nkind = \"can_frame_loss\"\nrate = 0.1\nmagnet = 1\n",
                "faults[0].magnet",
            ),
            (
                "[[faults]]\nkind = \"can_frame_loss\"\nrate = 0.1\n[[faults]]\nkind = \"can_frame_loss\"\nrate = 0.1\nduration_ticks = 0\n",
                "faults[1].duration_ticks",
            ),
            (
                "[plant_error]\nmass_scale = 3.0\n",
                "plant_error.mass_scale",
            ),
            ("[sensors]\ngap_noise_m = -1e-6\n", "sensors.gap_noise_m"),
        ] {
            let e = crate::scenario::from_toml_str(toml, &[]).unwrap_err();
            assert!(
                crate::error_chain(&e).contains(field),
                "{toml}: {}",
                crate::error_chain(&e)
            );
        }
        let e =
            crate::scenario::from_toml_str("[[faults]]\nkind = \"gremlin\"\n", &[]).unwrap_err();
        assert!(
            crate::error_chain(&e).contains("gremlin"),
            "{}",
            crate::error_chain(&e)
        );
    }

    #[test]
    fn sensor_faults_alter_only_their_magnet_in_their_window() {
        let s = scenario(
            "[[faults]]\nkind = \"gap_stuck\"\nmagnet = 1\nstart_tick = 2\nduration_ticks = 2\n\
             [[faults]]\nkind = \"gap_offset\"\nmagnet = 2\noffset_m = 0.001\nstart_tick = 2\n\
             [[faults]]\nkind = \"gap_dropout\"\nmagnet = 3\nstart_tick = 3\nduration_ticks = 1\n\
             [[faults]]\nkind = \"accel_stuck\"\nstart_tick = 2\n",
        );
        let plan = FaultPlan::from_scenario(&s);
        let mut f = plan.sensor_faults().unwrap();
        let mut seen = Vec::new();
        for tick in 0..5u32 {
            let mut x = maglev_shared::SensorSample::zeroed(4);
            x.tick = tick;
            x.gap_m[..4].fill(0.01 + tick as f32 * 1e-4);
            x.accel_mps2 = tick as f32;
            f.apply(&mut x);
            seen.push(x);
        }
        // stuck: the value of tick 2 on ticks 2 and 3, free again on 4
        assert_eq!(seen[3].gap_m[1], seen[2].gap_m[1]);
        assert_eq!(seen[4].gap_m[1], 0.01 + 4.0 * 1e-4);
        assert_eq!(seen[1].gap_m[2], 0.01 + 1e-4);
        assert_eq!(seen[4].gap_m[2], 0.01 + 4.0 * 1e-4 + 0.001);
        assert!(seen[3].gap_m[3].is_nan() && seen[4].gap_m[3].is_finite());
        assert_eq!(seen[4].accel_mps2, 2.0);
        assert_eq!(seen[0].gap_m[0], 0.01);
        assert!(!plan.stalled(3));
    }

    #[test]
    fn saturated_amplifier_gives_the_limit_and_stall_is_windowed() {
        let s = scenario(
            "[[faults]]\nkind = \"amplifier_saturated\"\nmagnet = 0\n\
             [[faults]]\nkind = \"plant_stall\"\nstart_tick = 5\nduration_ticks = 2\n",
        );
        let plan = FaultPlan::from_scenario(&s);
        let cmd = CommandSample::zeroed(4);
        assert_eq!(
            plan.applied(0, &cmd).voltage_v[0],
            s.magnets.voltage_max_v as f32
        );
        assert_eq!(
            (4..8).map(|t| plan.stalled(t)).collect::<Vec<_>>(),
            [false, true, true, false]
        );
    }

    #[test]
    fn bus_faults_flip_delay_and_babble() {
        use crate::amplifier::BusFrame;
        use embedded_can::{Frame, StandardId};
        let s = scenario(
            "[[faults]]\nkind = \"can_bit_flip\"\nrate = 1.0\nduration_ticks = 1\n\
             [[faults]]\nkind = \"can_delay\"\ndelay_ticks = 2\nstart_tick = 1\nduration_ticks = 1\n\
             [[faults]]\nkind = \"can_babble\"\nrate = 1.0\nstart_tick = 3\nduration_ticks = 1\n",
        );
        let mut bus = FaultPlan::from_scenario(&s).bus_faults::<u8>().unwrap();
        let frame = BusFrame::new(StandardId::new(0x101).unwrap(), &[0u8; 8]).unwrap();
        let BusVerdict::Deliver {
            frame: flipped,
            foreign: None,
        } = bus.on_frame(0, &frame)
        else {
            panic!("tick 0 delivers");
        };
        assert_eq!(
            flipped.data().iter().map(|b| b.count_ones()).sum::<u32>(),
            1
        );
        bus.set_tick(1);
        assert_eq!(bus.on_frame(7, &frame), BusVerdict::Held);
        bus.set_tick(2);
        assert!(bus.release().is_empty());
        bus.set_tick(3);
        assert_eq!(bus.release(), vec![(7, frame.clone())]);
        let BusVerdict::Deliver {
            frame: same,
            foreign: Some(f),
        } = bus.on_frame(0, &frame)
        else {
            panic!("tick 3 babbles");
        };
        assert_eq!(same, frame);
        assert!(maglev_shared::can::FrameKind::from_id(f.raw_id() as u16).is_none());
        assert!((0x600..0x700).contains(&f.raw_id()));
        assert_eq!(
            (bus.counts.flipped, bus.counts.delayed, bus.counts.babbled),
            (1, 1, 1)
        );
    }

    #[test]
    fn new_fault_parameters_name_the_field() {
        for (toml, field) in [
            (
                "[[faults]]\nkind = \"gap_offset\"\nmagnet = 1\n",
                "faults[0].offset_m",
            ),
            (
                "[[faults]]\nkind = \"gap_noise\"\nmagnet = 1\nrms_m = -1.0\n",
                "faults[0].rms_m",
            ),
            (
                "[[faults]]\nkind = \"can_delay\"\n",
                "faults[0].delay_ticks",
            ),
            ("[[faults]]\nkind = \"gap_stuck\"\n", "faults[0].magnet"),
            (
                "[[faults]]\nkind = \"accel_stuck\"\nrate = 0.5\n",
                "faults[0].rate",
            ),
            (
                "[[faults]]\nkind = \"plant_stall\"\ndelay_ticks = 3\n",
                "faults[0].delay_ticks",
            ),
        ] {
            let e = crate::scenario::from_toml_str(toml, &[]).unwrap_err();
            assert!(
                crate::error_chain(&e).contains(field),
                "{toml}: {}",
                crate::error_chain(&e)
            );
        }
    }
}
