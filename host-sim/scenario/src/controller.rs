//! The onboard controller: its law, gains, LQR actuator, estimator and safety reactions.

use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, Path, Problem};
use crate::section::{Rules, any, closed, open};
use crate::{no_check, section};

/// How the control loop is closed (issue 3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LoopForm {
    /// The firmware `Controller` runs once per 1 ms tick; its command is held for the tick.
    Sampled,
    /// The paper's continuous-time law (Eqs. 6, 16–17) inside the plant's iteration.
    Paper,
}

/// Where the controller's vertical state (u_v, du_v/dt) for the LQR comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorForm {
    /// Estimated from the accelerometer and the gaps, as a real car must.
    Measured,
    /// The plant's true state (simulation only), as the paper assumes.
    Ideal,
}

/// The levitation law the controller runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LawForm {
    /// The paper's per-magnet PID on γ = i/h (Eq. 5): holds the force, not the gap (NOTES #8).
    Paper,
    /// Heave/pitch state feedback on the gaps with integral action and skyhook damping, through
    /// an exact flux loop (`maglev_firmware::gap_law`); gains from `host-sim design`.
    Gap,
}

no_check!(LoopForm, EstimatorForm, LawForm);

section! {
    /// The onboard controller: per-magnet PID (Eq. 5) plus the LQR actuator (Eqs. 9–15), or the
    /// gap-holding law. Default: Table 3 EMS-MG gains.
    #[serde(default)]
    pub struct ControllerConfig names ControllerNames {
        /// Proportional gain K_p [V·m/A].
        kp: f64 = 1.2, unit "V·m/A", closed(0.0, 1e6);
        /// Integral gain K_i [V·m/(A·s)].
        ki: f64 = 15.0, unit "V·m/(A·s)", closed(0.0, 1e6);
        /// Derivative gain K_d [V·m·s/A].
        kd: f64 = 0.040, unit "V·m·s/A", closed(0.0, 1e6);
        /// Time constant of the first-order filter on the derivative term [s] (0 = unfiltered).
        derivative_filter_s: f64 = 0.0, unit "s", closed(0.0, 1.0);
        /// How the loop is closed.
        loop_form as "loop": LoopForm = LoopForm::Sampled, unit "-", any();
        /// Source of the LQR's state.
        estimator: EstimatorForm = EstimatorForm::Ideal, unit "-", any();
        /// Bandwidth of the measured vertical estimator (accelerometer + gaps): its three
        /// observer poles sit at exp(−2π f T) [Hz]. Used only with `estimator = "measured"`.
        estimator_bandwidth_hz: f64 = 0.2, unit "Hz", open(0.0, 50.0);
        /// The LQR actuator.
        lqr: LqrConfig = LqrConfig::default(), unit "-", any();
        /// Safety thresholds and reactions.
        safety: SafetyConfig = SafetyConfig::default(), unit "-", any();
        /// Which levitation law runs (`"paper"`: Eq. 5 per magnet; `"gap"`: the gap-holding law).
        law: LawForm = LawForm::Paper, unit "-", any();
        /// The gap-holding law's design (used with `law = "gap"`).
        gap: GapLawConfig = GapLawConfig::default(), unit "-", any();
    }
}

impl Rules for ControllerConfig {
    /// The plant's continuous loop runs the paper's law only.
    fn rules(&self, at: &Path) -> Result<(), ConfigError> {
        if self.law == LawForm::Gap && self.loop_form == LoopForm::Paper {
            return Err(ConfigError::new(
                at.field(Self::NAMES.law),
                Problem::NotAllowed {
                    rule: "\"gap\" with controller.loop = \"paper\": the plant's continuous law \
                           is Eq. 5 (use \"paper\")",
                },
            ));
        }
        Ok(())
    }
}

section! {
    /// The LQR actuator on the car's vertical motion (Eqs. 9–15).
    #[serde(default)]
    pub struct LqrConfig names LqrNames {
        /// χ = √(k_w/R) [N/m]; 0 switches the actuator off (Eq. 15).
        chi: f64 = 0.0, unit "N/m", closed(0.0, 1e9);
        /// Largest force the actuator can deliver, either sign [N].
        force_limit_n: f64 = 1.0e5, unit "N", open(0.0, 1e9);
    }
}

impl Rules for LqrConfig {}

section! {
    /// Design weights of the gap-holding law (`host-sim design` turns them into gains by a
    /// discrete LQR on each rigid mode; `gains` overrides the result).
    #[serde(default)]
    pub struct GapLawConfig names GapLawNames {
        /// Gap bandwidth f_g: the car follows the rail below it, rides over it above [Hz].
        bandwidth_hz: f64 = 1.0, unit "Hz", open(0.0, 50.0);
        /// Integral weight: the ∫e state is weighted as e at this frequency [Hz] (0 = none).
        integral_hz: f64 = 0.3, unit "Hz", closed(0.0, 50.0);
        /// Ride-comfort weight on the modal acceleration, relative to (2π f_g)²·gap error [-].
        comfort_weight: f64 = 1.0, unit "-", open(0.0, 1e6);
        /// Skyhook weight on the absolute modal velocity, relative to (2π f_g)·gap error [-].
        skyhook_weight: f64 = 1.0, unit "-", closed(0.0, 1e6);
        /// Weight on the modal acceleration command, relative to the comfort term [-].
        control_weight: f64 = 0.01, unit "-", open(0.0, 1e6);
        /// Time constant τ_c of the inner flux loop V = R0 i + Γ0 (γ_ref − γ)/τ_c [s].
        flux_tau_s: f64 = 0.01, unit "s", open(0.0, 1.0);
        /// Command delay in the design model [ticks] (0 or 1).
        delay_ticks: u32 = 1, unit "ticks", closed(0.0, 1.0);
        /// Limit of each modal acceleration command (heave; pitch: divided by max |d_k|) [m/s²].
        accel_limit_mps2: f64 = 4.9, unit "m/s²", open(0.0, 9.81);
        /// Bandwidth of the heave force observer (accelerometer vs the measured forces; it learns
        /// a weight or κ0 error, or a steady lift, within ~1/(2π f) s) [Hz] (0 = off).
        force_observer_hz: f64 = 20.0, unit "Hz", closed(0.0, 100.0);
        /// Rail preview of the magnets behind the leading one, in units of the modal loop's lag k_vel/k_gap; 0 = off; 1, the default (as in every shipped `hil-configs` file): with the front accelerometer a 1 mm gap-sensor offset no longer defeats it, and it fits the Cortex-M4F budget (K = 4 step 968, tick 1901 instructions) [-].
        preview_scale: f64 = 1.0, unit "-", closed(0.0, 10.0);
        /// Own-deflection preview for every magnet (maglev_firmware::span_bowl: the car's static weight on the simply supported spans of `[guideway]`, quasi-static), preview time in units of k_vel/k_gap; 0 = off, the default; on, it replaces `preview_scale`'s record preview [-].
        bowl_preview_scale: f64 = 0.0, unit "-", closed(0.0, 10.0);
        /// How much of its own deflection bowl the car follows with the own-deflection preview: 1 = all (τ_p ahead), 0 = none, the default (it rides level at the supports' height: the bowl can only widen the gaps; the grid's best) [-].
        bowl_follow: f64 = 0.0, unit "-", closed(0.0, 1.0);
        /// Gains (k_int, k_gap, k_vel, k_acc, k_prev) given directly instead of designed.
        gains: Option<[f64; 5]> = None, unit "-", closed(-1e9, 1e9);
    }
}

impl Rules for GapLawConfig {}

section! {
    /// Plausibility limits and the reaction to a persistent fault.
    #[serde(default)]
    pub struct SafetyConfig names SafetyNames {
        /// A measured gap below this is implausible [m].
        gap_min_m: f64 = 0.0, unit "m", open(-1.0, 1.0);
        /// A measured gap above this is implausible [m] (above `gap_min_m`).
        gap_max_m: f64 = 0.5, unit "m", closed(-1.0, 10.0);
        /// A measured |current| above this is implausible [A].
        current_max_a: f64 = 500.0, unit "A", open(0.0, 1e6);
        /// Consecutive faulty ticks the controller holds its last output before ramping.
        hold_ticks: u32 = 5, unit "ticks", closed(0.0, 10_000.0);
        /// Voltage the outputs ramp to on a persistent fault [V] (within the amplifier's
        /// `magnets.voltage_min_v ..= voltage_max_v`, checked by the scenario).
        safe_voltage_v: f64 = 0.0, unit "V", any();
        /// Duration of the ramp to the safe voltage [s].
        ramp_s: f64 = 0.5, unit "s", open(0.0, 60.0);
        /// Consecutive good samples needed to leave the safe ramp and resume the normal law.
        recover_ticks: u32 = 10, unit "ticks", closed(1.0, 100_000.0);
    }
}

impl Rules for SafetyConfig {
    /// The plausible gap range is not empty.
    fn rules(&self, at: &Path) -> Result<(), ConfigError> {
        if self.gap_max_m <= self.gap_min_m {
            return Err(ConfigError::new(
                at.field(Self::NAMES.gap_max_m),
                Problem::Violates {
                    value: self.gap_max_m,
                    rule: "gap_min_m < h_max <= 10 m",
                },
            ));
        }
        Ok(())
    }
}
