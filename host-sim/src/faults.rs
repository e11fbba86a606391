//! Faults injected into a run (issue 10 robustness; the list issue 12's fault campaign extends).
//!
//! The scenario's `[[faults]]` entries (`maglev_scenario::FaultConfig`: a kind, its
//! parameters, a start tick and an optional duration) are parsed once into a [`FaultPlan`] of
//! typed [`Fault`]s. Each kind acts where the hardware it models sits:
//!
//! | kind | acts in | effect |
//! |---|---|---|
//! | `amplifier_dead { magnet }` | the runner, between link and plant ([`FaultPlan::applied`]) | that magnet's coil gets 0 V whatever is commanded |
//! | `can_frame_loss { rate }` | the `can-loopback` bus ([`FrameLoss`]) | every frame, both directions, lost with probability `rate` (seeded) |
//!
//! A new kind is a new [`Fault`] variant (and its `FaultKind` + parameter fields in the config),
//! handled where it acts; the plan, the windows and the seeding stay as they are. The paper
//! loop form (`controller.loop = "paper"`) has no command and no link, so no fault acts there.

use maglev_scenario::{FaultKind, Scenario};
use maglev_shared::CommandSample;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Mixed into the scenario seed for the frame-loss draws.
const LOSS_SALT: u64 = 0xca4_1055;

/// One fault, with its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fault {
    /// Magnet `magnet`'s amplifier delivers 0 V.
    AmplifierDead {
        /// Magnet index (0-based, nose first).
        magnet: usize,
    },
    /// Each CAN frame is lost with probability `rate`.
    CanFrameLoss {
        /// Loss probability per frame (0..=1).
        rate: f64,
    },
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
}

impl FaultPlan {
    /// The plan of a validated scenario (`Scenario::validate` checked every parameter; a
    /// missing one here falls back to a harmless value rather than panicking).
    pub fn from_scenario(s: &Scenario) -> Self {
        let faults = s
            .faults
            .iter()
            .map(|f| Scheduled {
                fault: match f.kind {
                    FaultKind::AmplifierDead => Fault::AmplifierDead {
                        magnet: f.magnet.unwrap_or(u32::MAX) as usize,
                    },
                    FaultKind::CanFrameLoss => Fault::CanFrameLoss {
                        rate: f.rate.unwrap_or(0.0),
                    },
                },
                start_tick: f.start_tick,
                end_tick: f.duration_ticks.map(|d| f.start_tick.saturating_add(d)),
            })
            .collect();
        Self {
            faults,
            seed: s.seed,
        }
    }

    /// No faults at all.
    pub fn is_empty(&self) -> bool {
        self.faults.is_empty()
    }

    /// The command the plant's amplifiers actually deliver on `tick`: dead amplifiers give 0 V.
    pub fn applied(&self, tick: u32, cmd: &CommandSample) -> CommandSample {
        let mut out = *cmd;
        for f in self.faults.iter().filter(|f| f.active(tick)) {
            if let Fault::AmplifierDead { magnet } = f.fault
                && let Some(v) = out.voltage_v.get_mut(magnet)
            {
                *v = 0.0;
            }
        }
        out
    }

    /// The frame-loss process of the CAN links, if the plan loses frames.
    pub fn frame_loss(&self) -> Option<FrameLoss> {
        let windows: Vec<(Scheduled, f64)> = self
            .faults
            .iter()
            .filter_map(|f| match f.fault {
                Fault::CanFrameLoss { rate } if rate > 0.0 => Some((*f, rate)),
                _ => None,
            })
            .collect();
        (!windows.is_empty()).then(|| FrameLoss {
            windows,
            rng: ChaCha8Rng::seed_from_u64(self.seed ^ LOSS_SALT),
            lost: 0,
        })
    }
}

/// Seeded random loss of CAN frames (deterministic for a scenario: the draws follow the order
/// the frames cross the bus).
#[derive(Clone, Debug)]
pub struct FrameLoss {
    windows: Vec<(Scheduled, f64)>,
    rng: ChaCha8Rng,
    /// Frames dropped so far.
    pub lost: u64,
}

impl FrameLoss {
    /// Whether the next frame crossing the bus on `tick` is lost.
    pub fn drops(&mut self, tick: u32) -> bool {
        let rate = self
            .windows
            .iter()
            .filter(|(w, _)| w.active(tick))
            .fold(0.0f64, |p, (_, r)| 1.0 - (1.0 - p) * (1.0 - r));
        if rate <= 0.0 {
            return false;
        }
        let lost = self.rng.random::<f64>() < rate;
        self.lost += u64::from(lost);
        lost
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
            assert!(format!("{e:#}").contains(field), "{toml}: {e:#}");
        }
        let e =
            crate::scenario::from_toml_str("[[faults]]\nkind = \"gremlin\"\n", &[]).unwrap_err();
        assert!(format!("{e:#}").contains("gremlin"), "{e:#}");
    }
}
