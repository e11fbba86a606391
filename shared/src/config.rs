//! The scenario: every parameter of one run, as read from a `hil-configs/*.toml` file.
//!
//! All quantities are SI, and the unit is in the field name where it could be ambiguous.
//! Defaults (`Default`) are the paper's EMS-MG vehicle on the Table 1 guideway in calm air.
//! [`Scenario::validate`] checks every numeric field against its allowed range and names the
//! offending field, its value and the range in the [`ConfigError`].

use core::fmt;
use heapless::{String, Vec};
#[cfg(feature = "serde")]
use serde::{Deserialize, Serialize};

use crate::sample::MAX_MAGNETS;

/// Largest number of breakpoints of an aerodynamic coefficient table.
pub const MAX_TABLE_POINTS: usize = 32;

/// One complete scenario.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct Scenario {
    /// Short name used in output files and reports.
    pub name: String<64>,
    /// Constant running speed v [km/h].
    pub speed_kmh: f64,
    /// Seed of every random process (irregularity, wind phases).
    pub seed: u64,
    /// The car body and its magnet layout.
    pub vehicle: VehicleConfig,
    /// The levitation magnets and their coils (all K identical).
    pub magnets: MagnetConfig,
    /// The onboard controller.
    pub controller: ControllerConfig,
    /// The multi-span guideway.
    pub guideway: GuidewayConfig,
    /// The random vertical track irregularity r(x).
    pub irregularity: IrregularityConfig,
    /// The oncoming wind and the quasi-steady aerodynamic forces.
    pub wind: WindConfig,
    /// Integration and run control.
    pub sim: SimConfig,
    /// CAN bus settings (used by the CAN links).
    pub can: CanConfig,
    /// The true plant's parameters apart from the design values (issue 10 robustness).
    pub plant_error: PlantErrorConfig,
    /// Sensor noise and bias on what the plant reports (issue 10 robustness).
    pub sensors: SensorsConfig,
    /// Faults injected during the run (`[[faults]]`, issue 10 robustness / issue 12).
    pub faults: Vec<FaultConfig, MAX_FAULTS>,
}

/// How the car body's pitch inertia is computed (NOTES #3).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum InertiaForm {
    /// (m_v l) l²/12 + Σ m_w d_k² — dimensionally right.
    Physical,
    /// m_v l²/12 + Σ m_w d_k² — Eq. 1 as printed (m_v per metre), for reproduction only.
    PaperLiteral,
}

/// The rigid 2D car body (Eq. 1, Table 2).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct VehicleConfig {
    /// Car length l [m].
    pub length_m: f64,
    /// Distributed car-body mass m_v [kg/m].
    pub body_mass_per_m_kgpm: f64,
    /// Lumped mass of one magnet wheel m_w [kg].
    pub magnet_mass_kg: f64,
    /// Signed distance d_k of each magnet from the car's midpoint [m], positive towards the nose.
    /// The number of entries is K.
    pub magnet_positions_m: Vec<f64, MAX_MAGNETS>,
    /// Top surface area A used in Eq. 26 [m²].
    pub top_area_m2: f64,
    /// Reference height h_v of the mass centre in Eq. 26 [m].
    pub reference_height_m: f64,
    /// Which pitch inertia to use.
    pub inertia: InertiaForm,
}

/// The K identical levitation magnets (Eqs. 2–4, Table 2).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct MagnetConfig {
    /// Nominal gap h0 [m].
    pub nominal_gap_m: f64,
    /// Nominal current i0 [A].
    pub nominal_current_a: f64,
    /// Coil resistance R0 [Ω].
    pub resistance_ohm: f64,
    /// Override of the initial inductance Γ0 [H·m]; `None` uses Γ0 = 2κ0 (Eq. 4).
    pub inductance_override_hm: Option<f64>,
    /// Lowest voltage the amplifier can deliver [V].
    pub voltage_min_v: f64,
    /// Highest voltage the amplifier can deliver [V].
    pub voltage_max_v: f64,
}

/// How the control loop is closed (issue 3).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum LoopForm {
    /// The firmware `Controller` runs once per 1 ms tick; its command is held for the tick.
    Sampled,
    /// The paper's continuous-time law (Eqs. 6, 16–17) inside the plant's iteration.
    Paper,
}

/// Where the controller's vertical state (u_v, du_v/dt) for the LQR comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum EstimatorForm {
    /// Estimated from the accelerometer and the gaps, as a real car must.
    Measured,
    /// The plant's true state (simulation only), as the paper assumes.
    Ideal,
}

/// The onboard controller: per-magnet PID (Eq. 5) plus the LQR actuator (Eqs. 9–15).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct ControllerConfig {
    /// Proportional gain K_p [V·m/A].
    pub kp: f64,
    /// Integral gain K_i [V·m/(A·s)].
    pub ki: f64,
    /// Derivative gain K_d [V·m·s/A].
    pub kd: f64,
    /// Time constant of the first-order filter on the derivative term [s] (0 = unfiltered).
    pub derivative_filter_s: f64,
    /// How the loop is closed.
    #[cfg_attr(feature = "serde", serde(rename = "loop"))]
    pub loop_form: LoopForm,
    /// Source of the LQR's state.
    pub estimator: EstimatorForm,
    /// Bandwidth of the measured vertical estimator (accelerometer + gaps): its three observer
    /// poles sit at exp(−2π f T) [Hz]. Used only with `estimator = "measured"`.
    pub estimator_bandwidth_hz: f64,
    /// The LQR actuator.
    pub lqr: LqrConfig,
    /// Safety thresholds and reactions.
    pub safety: SafetyConfig,
    /// Which levitation law runs (`"paper"`: Eq. 5 per magnet; `"gap"`: the gap-holding law).
    pub law: LawForm,
    /// The gap-holding law's design (used with `law = "gap"`).
    pub gap: GapLawConfig,
}

// ---- The gap-holding law's fields (issue 10): one block, ported as a unit. ----

/// The levitation law the controller runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum LawForm {
    /// The paper's per-magnet PID on γ = i/h (Eq. 5): holds the force, not the gap (NOTES #8).
    Paper,
    /// Heave/pitch state feedback on the gaps with integral action and skyhook damping, through
    /// an exact flux loop (`maglev_firmware::gap_law`); gains from `host-sim design`.
    Gap,
}

/// Design weights of the gap-holding law (`host-sim design` turns them into gains by a
/// discrete LQR on each rigid mode; `gains` overrides the result).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct GapLawConfig {
    /// Gap bandwidth f_g: the car follows the rail below it, rides over it above [Hz].
    pub bandwidth_hz: f64,
    /// Integral weight: the ∫e state is weighted as e at this frequency [Hz] (0 = none).
    pub integral_hz: f64,
    /// Ride-comfort weight on the modal acceleration, relative to (2π f_g)²·gap error [-].
    pub comfort_weight: f64,
    /// Skyhook weight on the absolute modal velocity, relative to (2π f_g)·gap error [-].
    pub skyhook_weight: f64,
    /// Weight on the modal acceleration command, relative to the comfort term [-].
    pub control_weight: f64,
    /// Time constant τ_c of the inner flux loop V = R0 i + Γ0 (γ_ref − γ)/τ_c [s].
    pub flux_tau_s: f64,
    /// Command delay in the design model [ticks].
    pub delay_ticks: u32,
    /// Limit of each modal acceleration command (heave; pitch: divided by max |d_k|) [m/s²].
    pub accel_limit_mps2: f64,
    /// Bandwidth of the heave force observer (accelerometer vs the measured forces; it learns
    /// a weight or κ0 error, or a steady lift, within ~1/(2π f) s) [Hz] (0 = off).
    pub force_observer_hz: f64,
    /// Gains (k_int, k_gap, k_vel, k_acc, k_prev) given directly instead of designed.
    pub gains: Option<[f64; 5]>,
}

impl Default for GapLawConfig {
    fn default() -> Self {
        Self {
            bandwidth_hz: 1.0,
            integral_hz: 0.3,
            comfort_weight: 1.0,
            skyhook_weight: 1.0,
            control_weight: 0.01,
            flux_tau_s: 0.01,
            delay_ticks: 1,
            accel_limit_mps2: 4.9,
            force_observer_hz: 20.0,
            gains: None,
        }
    }
}

impl Scenario {
    /// This scenario on the paper's law with the paper's ideal LQR state (`law = "paper"`,
    /// `estimator = "ideal"`): what the reproduction's paper studies run.
    pub fn with_paper_law(mut self) -> Self {
        self.controller.law = LawForm::Paper;
        self.controller.estimator = EstimatorForm::Ideal;
        self
    }
}

impl GapLawConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        range_open(
            "controller.gap.bandwidth_hz",
            self.bandwidth_hz,
            0.0,
            50.0,
            "0 < f_g <= 50 Hz",
        )?;
        range(
            "controller.gap.integral_hz",
            self.integral_hz,
            0.0,
            50.0,
            "0 <= f_i <= 50 Hz",
        )?;
        range_open(
            "controller.gap.comfort_weight",
            self.comfort_weight,
            0.0,
            1e6,
            "0 < w_a <= 1e6",
        )?;
        range(
            "controller.gap.skyhook_weight",
            self.skyhook_weight,
            0.0,
            1e6,
            "0 <= w_v <= 1e6",
        )?;
        range_open(
            "controller.gap.control_weight",
            self.control_weight,
            0.0,
            1e6,
            "0 < w_u <= 1e6",
        )?;
        range_open(
            "controller.gap.flux_tau_s",
            self.flux_tau_s,
            0.0,
            1.0,
            "0 < τ_c <= 1 s",
        )?;
        range(
            "controller.gap.delay_ticks",
            self.delay_ticks as f64,
            0.0,
            1.0,
            "0 or 1 tick",
        )?;
        range_open(
            "controller.gap.accel_limit_mps2",
            self.accel_limit_mps2,
            0.0,
            9.81,
            "0 < a_max <= g",
        )?;
        range(
            "controller.gap.force_observer_hz",
            self.force_observer_hz,
            0.0,
            100.0,
            "0 <= f <= 100 Hz (0 = off)",
        )?;
        for v in self.gains.iter().flatten() {
            range("controller.gap.gains", *v, -1e9, 1e9, "finite, |k| <= 1e9")?;
        }
        Ok(())
    }
}

/// The LQR actuator on the car's vertical motion (Eqs. 9–15).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct LqrConfig {
    /// χ = √(k_w/R) [N/m]; 0 switches the actuator off (Eq. 15).
    pub chi: f64,
    /// Largest force the actuator can deliver, either sign [N].
    pub force_limit_n: f64,
}

/// Plausibility limits and the reaction to a persistent fault.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct SafetyConfig {
    /// A measured gap below this is implausible [m].
    pub gap_min_m: f64,
    /// A measured gap above this is implausible [m].
    pub gap_max_m: f64,
    /// A measured |current| above this is implausible [A].
    pub current_max_a: f64,
    /// Consecutive faulty ticks the controller holds its last output before ramping.
    pub hold_ticks: u32,
    /// Voltage the outputs ramp to on a persistent fault [V].
    pub safe_voltage_v: f64,
    /// Duration of the ramp to the safe voltage [s].
    pub ramp_s: f64,
    /// Consecutive good samples needed to leave the safe ramp and resume the normal law.
    pub recover_ticks: u32,
}

/// What each magnet's reaction loads on the girder (NOTES #11).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum GuidewayLoadForm {
    /// Only the magnets' reactions G_k load the girder.
    Physical,
    /// Eq. 18 as printed: G_k + F_y/K + M_z/d_k.
    Paper,
}

/// The guideway: N identical simply supported spans (Table 1, Eqs. 18–22).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct GuidewayConfig {
    /// Span length L [m].
    pub span_length_m: f64,
    /// Number of spans N.
    pub spans: u32,
    /// Flexural rigidity EI [N·m²].
    pub flexural_rigidity_nm2: f64,
    /// Mass per unit length m [kg/m].
    pub mass_per_m_kgpm: f64,
    /// Viscous damping per unit length c [N·s/m²].
    pub damping_nspm2: f64,
    /// Sine modes per span n.
    pub modes: u32,
    /// What loads the girder.
    pub load_form: GuidewayLoadForm,
    /// Rigid ground before the first span [m] (the car starts there, NOTES #21).
    pub approach_length_m: f64,
}

/// The random vertical irregularity r(x) with the PSD of Eq. 30.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct IrregularityConfig {
    /// false = smooth guideway.
    pub enabled: bool,
    /// A_v [m] (Eq. 30; the paper's unit).
    pub a_v_m: f64,
    /// Ω_r [rad/m] (paper: 2.06e-6; a common alternative: 0.0206, NOTES #6).
    pub omega_r_radpm: f64,
    /// Ω_c [rad/m].
    pub omega_c_radpm: f64,
    /// Lowest spatial frequency generated [rad/m].
    pub omega_min_radpm: f64,
    /// Highest spatial frequency generated [rad/m].
    pub omega_max_radpm: f64,
    /// Number of spatial frequencies in the spectral sum.
    pub frequencies: u32,
}

/// A piecewise-linear aerodynamic coefficient table C(α) (Eq. 27).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct CoefficientTable {
    /// Breakpoints α [deg], strictly increasing.
    pub alpha_deg: Vec<f64, MAX_TABLE_POINTS>,
    /// Coefficient at each breakpoint [-].
    pub value: Vec<f64, MAX_TABLE_POINTS>,
    /// Where the table came from (e.g. "assumed: Fig. 13 is not in the text").
    pub source: String<96>,
}

/// The oncoming turbulent wind (Eqs. 23–25, Section 6.4) and the forces of Eqs. 26–29.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct WindConfig {
    /// false = calm air and no aerodynamic forces at all.
    pub enabled: bool,
    /// Mean wind speed U at height z [m/s], oncoming (against the car's motion).
    pub mean_speed_mps: f64,
    /// false = U only, no turbulence w.
    pub turbulence: bool,
    /// Height z above ground [m].
    pub height_m: f64,
    /// Ground roughness z0 [m].
    pub roughness_m: f64,
    /// Number of frequencies N_f.
    pub frequencies: u32,
    /// Frequency increment Δf [Hz] (the paper's "Δω = 0.002 Hz", NOTES #18).
    pub frequency_step_hz: f64,
    /// Time step of the generated series [s].
    pub time_step_s: f64,
    /// Coherence decay factor λ.
    pub coherence_decay: f64,
    /// Number of points N_s along the guideway.
    pub points: u32,
    /// Distance between successive points [m].
    pub point_spacing_m: f64,
    /// Transition length L_w as a multiple of the span length (Eq. 29).
    pub transition_length_spans: f64,
    /// Air density ρ [kg/m³].
    pub air_density_kgpm3: f64,
    /// Initial angle of attack α0 [deg].
    pub alpha0_deg: f64,
    /// Lift coefficient C_y(α).
    pub lift: CoefficientTable,
    /// Pitching-moment coefficient C_M(α).
    pub moment: CoefficientTable,
}

/// What a run does when an event (contact, gap band, divergence) happens.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum EventAction {
    /// Stop the run at the first event of a stopping kind, keeping what was recorded.
    Stop,
    /// Record the event and go on.
    Continue,
}

/// How each guideway modal equation is advanced over a plant step (NOTES #20).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum ModalIntegration {
    /// Exact solution of each modal equation for a load linear over the step (default).
    Exact,
    /// Newmark constant average acceleration, as in Section 4 of the paper.
    Newmark,
}

/// Integration and run control (Section 4).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct SimConfig {
    /// Control period = recording period [s] (the paper's Δt = 0.001 s).
    pub control_period_s: f64,
    /// Plant sub-steps per control period.
    pub substeps: u32,
    /// Relative RMS unbalanced-force tolerance of the corrector iteration.
    pub tolerance: f64,
    /// Largest number of corrector iterations per step.
    pub max_iterations: u32,
    /// Lower edge of the allowed gap band [m]; leaving it is an event.
    pub gap_band_min_m: f64,
    /// Upper edge of the allowed gap band [m].
    pub gap_band_max_m: f64,
    /// What to do on contact (h ≤ 0) or a non-finite state.
    pub on_contact: EventAction,
    /// What to do when the gap leaves its band.
    pub on_gap_band: EventAction,
    /// Run length override [s]; `None` runs to t_end = (N L + l)/v.
    pub duration_s: Option<f64>,
    /// Integration of the guideway's modal equations (NOTES #20).
    pub modal_scheme: ModalIntegration,
}

/// CAN bus settings.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct CanConfig {
    /// Use CAN FD (one frame per tick per direction) instead of classic CAN.
    pub fd: bool,
    /// Nominal (arbitration) bit rate [bit/s].
    pub bitrate_bps: u32,
    /// CAN FD data-phase bit rate [bit/s].
    pub data_bitrate_bps: u32,
    /// SocketCAN interface used by `--link can` when none is named (`vcan0` desktop, `can0` rig).
    pub interface: String<16>,
}

/// A field that failed validation: which one, its value, and what is allowed.
#[derive(Clone, Debug, PartialEq)]
pub struct ConfigError {
    /// TOML path of the field, e.g. `guideway.spans` or `vehicle.magnet_positions_m[2]`.
    pub field: String<64>,
    /// The offending value (NaN where it is not a number).
    pub value: f64,
    /// The allowed range or rule, in words.
    pub allowed: &'static str,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "scenario field `{}` = {} is invalid: allowed {}",
            self.field, self.value, self.allowed
        )
    }
}

#[cfg(feature = "std")]
impl std::error::Error for ConfigError {}

fn path(s: &str) -> String<64> {
    let mut out = String::new();
    for c in s.chars() {
        if out.push(c).is_err() {
            break;
        }
    }
    out
}

fn indexed(base: &str, i: usize) -> String<64> {
    use core::fmt::Write;
    let mut out = String::new();
    let _ = write!(out, "{base}[{i}]");
    out
}

/// Check `lo <= v <= hi` (and finiteness); names the field on failure.
fn range(field: &str, v: f64, lo: f64, hi: f64, allowed: &'static str) -> Result<(), ConfigError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(ConfigError {
            field: path(field),
            value: v,
            allowed,
        })
    }
}

/// Check `lo < v <= hi`.
fn range_open(
    field: &str,
    v: f64,
    lo: f64,
    hi: f64,
    allowed: &'static str,
) -> Result<(), ConfigError> {
    if v.is_finite() && v > lo && v <= hi {
        Ok(())
    } else {
        Err(ConfigError {
            field: path(field),
            value: v,
            allowed,
        })
    }
}

impl Scenario {
    /// Number of magnets K.
    pub fn magnet_count(&self) -> usize {
        self.vehicle.magnet_positions_m.len()
    }

    /// The running speed v [m/s].
    pub fn speed_mps(&self) -> f64 {
        self.speed_kmh / 3.6
    }

    /// The run length: `sim.duration_s`, or t_end = (approach + N L + l)/v (NOTES #16, #21).
    pub fn duration_s(&self) -> f64 {
        match self.sim.duration_s {
            Some(d) => d,
            None => {
                (self.guideway.approach_length_m
                    + self.guideway.spans as f64 * self.guideway.span_length_m
                    + self.vehicle.length_m)
                    / self.speed_mps()
            }
        }
    }

    /// Check every field; the first offending one is reported.
    pub fn validate(&self) -> Result<(), ConfigError> {
        range_open(
            "speed_kmh",
            self.speed_kmh,
            0.0,
            1500.0,
            "0 < v <= 1500 km/h",
        )?;
        let v = &self.vehicle;
        range_open("vehicle.length_m", v.length_m, 0.0, 500.0, "0 < l <= 500 m")?;
        range_open(
            "vehicle.body_mass_per_m_kgpm",
            v.body_mass_per_m_kgpm,
            0.0,
            1e6,
            "0 < m_v <= 1e6 kg/m",
        )?;
        range(
            "vehicle.magnet_mass_kg",
            v.magnet_mass_kg,
            0.0,
            1e6,
            "0 <= m_w <= 1e6 kg",
        )?;
        if v.magnet_positions_m.is_empty() {
            return Err(ConfigError {
                field: path("vehicle.magnet_positions_m"),
                value: 0.0,
                allowed: "1 to 8 magnet positions",
            });
        }
        for (i, d) in v.magnet_positions_m.iter().enumerate() {
            let half = v.length_m / 2.0;
            if !(d.is_finite() && d.abs() <= half) {
                return Err(ConfigError {
                    field: indexed("vehicle.magnet_positions_m", i),
                    value: *d,
                    allowed: "|d_k| <= l/2 (on the car)",
                });
            }
        }
        range(
            "vehicle.top_area_m2",
            v.top_area_m2,
            0.0,
            1e4,
            "0 <= A <= 1e4 m²",
        )?;
        range(
            "vehicle.reference_height_m",
            v.reference_height_m,
            0.0,
            100.0,
            "0 <= h_v <= 100 m",
        )?;

        let m = &self.magnets;
        range_open(
            "magnets.nominal_gap_m",
            m.nominal_gap_m,
            0.0,
            1.0,
            "0 < h0 <= 1 m",
        )?;
        range_open(
            "magnets.nominal_current_a",
            m.nominal_current_a,
            0.0,
            1e5,
            "0 < i0 <= 1e5 A",
        )?;
        range_open(
            "magnets.resistance_ohm",
            m.resistance_ohm,
            0.0,
            1e4,
            "0 < R0 <= 1e4 Ω",
        )?;
        if let Some(g) = m.inductance_override_hm {
            range_open(
                "magnets.inductance_override_hm",
                g,
                0.0,
                1e6,
                "0 < Γ0 <= 1e6 H·m",
            )?;
        }
        range(
            "magnets.voltage_min_v",
            m.voltage_min_v,
            -1e5,
            0.0,
            "-1e5 <= V_min <= 0 V",
        )?;
        range_open(
            "magnets.voltage_max_v",
            m.voltage_max_v,
            0.0,
            1e5,
            "0 < V_max <= 1e5 V",
        )?;
        let v0 = m.resistance_ohm * m.nominal_current_a;
        if v0 >= m.voltage_max_v {
            return Err(ConfigError {
                field: path("magnets.voltage_max_v"),
                value: m.voltage_max_v,
                allowed: "above the bias voltage V0 = R0 i0 (NOTES #7)",
            });
        }

        let c = &self.controller;
        range("controller.kp", c.kp, 0.0, 1e6, "0 <= K_p <= 1e6")?;
        range("controller.ki", c.ki, 0.0, 1e6, "0 <= K_i <= 1e6")?;
        range("controller.kd", c.kd, 0.0, 1e6, "0 <= K_d <= 1e6")?;
        range(
            "controller.derivative_filter_s",
            c.derivative_filter_s,
            0.0,
            1.0,
            "0 <= τ_d <= 1 s",
        )?;
        range_open(
            "controller.estimator_bandwidth_hz",
            c.estimator_bandwidth_hz,
            0.0,
            50.0,
            "0 < f_e <= 50 Hz",
        )?;
        range(
            "controller.lqr.chi",
            c.lqr.chi,
            0.0,
            1e9,
            "0 <= χ <= 1e9 N/m",
        )?;
        range_open(
            "controller.lqr.force_limit_n",
            c.lqr.force_limit_n,
            0.0,
            1e9,
            "0 < g_max <= 1e9 N",
        )?;
        c.gap.validate()?;
        if c.law == LawForm::Gap && c.loop_form == LoopForm::Paper {
            return Err(ConfigError {
                field: path("controller.law"),
                value: f64::NAN,
                allowed: "\"paper\" with controller.loop = \"paper\" (the plant's continuous law is Eq. 5)",
            });
        }
        let s = &c.safety;
        range_open(
            "controller.safety.gap_min_m",
            s.gap_min_m,
            -1.0,
            1.0,
            "-1 < h_min <= 1 m",
        )?;
        if !(s.gap_max_m.is_finite() && s.gap_max_m > s.gap_min_m && s.gap_max_m <= 10.0) {
            return Err(ConfigError {
                field: path("controller.safety.gap_max_m"),
                value: s.gap_max_m,
                allowed: "gap_min_m < h_max <= 10 m",
            });
        }
        range_open(
            "controller.safety.current_max_a",
            s.current_max_a,
            0.0,
            1e6,
            "0 < i_max <= 1e6 A",
        )?;
        range(
            "controller.safety.hold_ticks",
            s.hold_ticks as f64,
            0.0,
            10_000.0,
            "0..=10000 ticks",
        )?;
        range(
            "controller.safety.safe_voltage_v",
            s.safe_voltage_v,
            m.voltage_min_v,
            m.voltage_max_v,
            "within [magnets.voltage_min_v, magnets.voltage_max_v]",
        )?;
        range_open(
            "controller.safety.ramp_s",
            s.ramp_s,
            0.0,
            60.0,
            "0 < ramp <= 60 s",
        )?;
        range(
            "controller.safety.recover_ticks",
            s.recover_ticks as f64,
            1.0,
            100_000.0,
            "1..=100000 ticks",
        )?;

        let g = &self.guideway;
        range_open(
            "guideway.span_length_m",
            g.span_length_m,
            0.0,
            1000.0,
            "0 < L <= 1000 m",
        )?;
        range(
            "guideway.spans",
            g.spans as f64,
            1.0,
            1000.0,
            "1..=1000 spans",
        )?;
        range_open(
            "guideway.flexural_rigidity_nm2",
            g.flexural_rigidity_nm2,
            0.0,
            1e15,
            "0 < EI <= 1e15 N·m²",
        )?;
        range_open(
            "guideway.mass_per_m_kgpm",
            g.mass_per_m_kgpm,
            0.0,
            1e7,
            "0 < m <= 1e7 kg/m",
        )?;
        range(
            "guideway.damping_nspm2",
            g.damping_nspm2,
            0.0,
            1e9,
            "0 <= c <= 1e9 N·s/m²",
        )?;
        range(
            "guideway.modes",
            g.modes as f64,
            1.0,
            200.0,
            "1..=200 modes",
        )?;
        range(
            "guideway.approach_length_m",
            g.approach_length_m,
            0.0,
            1e4,
            "0 <= approach <= 1e4 m",
        )?;

        let r = &self.irregularity;
        range_open("irregularity.a_v_m", r.a_v_m, 0.0, 1.0, "0 < A_v <= 1 m")?;
        range_open(
            "irregularity.omega_r_radpm",
            r.omega_r_radpm,
            0.0,
            100.0,
            "0 < Ω_r <= 100 rad/m",
        )?;
        range_open(
            "irregularity.omega_c_radpm",
            r.omega_c_radpm,
            0.0,
            100.0,
            "0 < Ω_c <= 100 rad/m",
        )?;
        range_open(
            "irregularity.omega_min_radpm",
            r.omega_min_radpm,
            0.0,
            100.0,
            "0 < Ω_min <= 100 rad/m",
        )?;
        if !(r.omega_max_radpm.is_finite()
            && r.omega_max_radpm > r.omega_min_radpm
            && r.omega_max_radpm <= 1000.0)
        {
            return Err(ConfigError {
                field: path("irregularity.omega_max_radpm"),
                value: r.omega_max_radpm,
                allowed: "omega_min_radpm < Ω_max <= 1000 rad/m",
            });
        }
        range(
            "irregularity.frequencies",
            r.frequencies as f64,
            1.0,
            1e6,
            "1..=1e6",
        )?;

        let w = &self.wind;
        range(
            "wind.mean_speed_mps",
            w.mean_speed_mps,
            0.0,
            100.0,
            "0 <= U <= 100 m/s",
        )?;
        range_open("wind.height_m", w.height_m, 0.0, 1000.0, "0 < z <= 1000 m")?;
        if !(w.roughness_m.is_finite() && w.roughness_m > 0.0 && w.roughness_m < w.height_m) {
            return Err(ConfigError {
                field: path("wind.roughness_m"),
                value: w.roughness_m,
                allowed: "0 < z0 < wind.height_m",
            });
        }
        range(
            "wind.frequencies",
            w.frequencies as f64,
            1.0,
            65536.0,
            "1..=65536",
        )?;
        range_open(
            "wind.frequency_step_hz",
            w.frequency_step_hz,
            0.0,
            10.0,
            "0 < Δf <= 10 Hz",
        )?;
        range_open(
            "wind.time_step_s",
            w.time_step_s,
            0.0,
            10.0,
            "0 < Δt <= 10 s",
        )?;
        range_open(
            "wind.coherence_decay",
            w.coherence_decay,
            0.0,
            100.0,
            "0 < λ <= 100",
        )?;
        range(
            "wind.points",
            w.points as f64,
            2.0,
            4096.0,
            "2..=4096 points",
        )?;
        range_open(
            "wind.point_spacing_m",
            w.point_spacing_m,
            0.0,
            1e4,
            "0 < spacing <= 1e4 m",
        )?;
        range(
            "wind.transition_length_spans",
            w.transition_length_spans,
            0.0,
            1000.0,
            "0 <= L_w/L <= 1000",
        )?;
        range_open(
            "wind.air_density_kgpm3",
            w.air_density_kgpm3,
            0.0,
            10.0,
            "0 < ρ <= 10 kg/m³",
        )?;
        range("wind.alpha0_deg", w.alpha0_deg, -90.0, 90.0, "-90..=90 deg")?;
        validate_table("wind.lift", &w.lift)?;
        validate_table("wind.moment", &w.moment)?;

        let s = &self.sim;
        range_open(
            "sim.control_period_s",
            s.control_period_s,
            0.0,
            0.1,
            "0 < Δt <= 0.1 s",
        )?;
        range("sim.substeps", s.substeps as f64, 1.0, 1000.0, "1..=1000")?;
        range_open("sim.tolerance", s.tolerance, 0.0, 1e-3, "0 < tol <= 1e-3")?;
        range(
            "sim.max_iterations",
            s.max_iterations as f64,
            1.0,
            1000.0,
            "1..=1000",
        )?;
        range(
            "sim.gap_band_min_m",
            s.gap_band_min_m,
            -1.0,
            10.0,
            "-1..=10 m",
        )?;
        if !(s.gap_band_max_m.is_finite() && s.gap_band_max_m > s.gap_band_min_m) {
            return Err(ConfigError {
                field: path("sim.gap_band_max_m"),
                value: s.gap_band_max_m,
                allowed: "> sim.gap_band_min_m",
            });
        }
        if let Some(d) = s.duration_s {
            range_open("sim.duration_s", d, 0.0, 1e5, "0 < duration <= 1e5 s")?;
        }

        let b = &self.can;
        range(
            "can.bitrate_bps",
            b.bitrate_bps as f64,
            10_000.0,
            1_000_000.0,
            "10 kbit/s ..= 1 Mbit/s",
        )?;
        range(
            "can.data_bitrate_bps",
            b.data_bitrate_bps as f64,
            b.bitrate_bps as f64,
            8_000_000.0,
            "can.bitrate_bps ..= 8 Mbit/s",
        )?;
        self.validate_robustness()
    }
}

fn validate_table(field: &str, t: &CoefficientTable) -> Result<(), ConfigError> {
    use core::fmt::Write;
    let mut name: String<64> = String::new();
    if t.alpha_deg.len() < 2 || t.alpha_deg.len() != t.value.len() {
        let _ = write!(name, "{field}.alpha_deg");
        return Err(ConfigError {
            field: name,
            value: t.alpha_deg.len() as f64,
            allowed: "at least 2 breakpoints, as many as `value` entries",
        });
    }
    for i in 0..t.alpha_deg.len() {
        let a = t.alpha_deg[i];
        let ok = a.is_finite() && (i == 0 || a > t.alpha_deg[i - 1]);
        if !ok {
            name.clear();
            let _ = write!(name, "{field}.alpha_deg[{i}]");
            return Err(ConfigError {
                field: name,
                value: a,
                allowed: "finite and strictly increasing",
            });
        }
        if !t.value[i].is_finite() {
            name.clear();
            let _ = write!(name, "{field}.value[{i}]");
            return Err(ConfigError {
                field: name,
                value: t.value[i],
                allowed: "finite",
            });
        }
    }
    Ok(())
}

fn vec_of<const N: usize>(xs: &[f64]) -> Vec<f64, N> {
    let mut v = Vec::new();
    for &x in xs {
        let _ = v.push(x);
    }
    v
}

fn string_of<const N: usize>(s: &str) -> String<N> {
    let mut out = String::new();
    for c in s.chars() {
        if out.push(c).is_err() {
            break;
        }
    }
    out
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: string_of("ems-mg"),
            speed_kmh: 300.0,
            seed: 1,
            vehicle: VehicleConfig::default(),
            magnets: MagnetConfig::default(),
            controller: ControllerConfig::default(),
            guideway: GuidewayConfig::default(),
            irregularity: IrregularityConfig::default(),
            wind: WindConfig::default(),
            sim: SimConfig::default(),
            can: CanConfig::default(),
            plant_error: PlantErrorConfig::default(),
            sensors: SensorsConfig::default(),
            faults: Vec::new(),
        }
    }
}

impl Default for VehicleConfig {
    /// EMS-MG of Table 2: l = 25 m, K = 4 magnets uniformly distributed (at ±3.125 m, ±9.375 m).
    fn default() -> Self {
        Self {
            length_m: 25.0,
            body_mass_per_m_kgpm: 1800.0,
            magnet_mass_kg: 2000.0,
            magnet_positions_m: vec_of(&[9.375, 3.125, -3.125, -9.375]),
            top_area_m2: 75.0,
            reference_height_m: 1.5,
            inertia: InertiaForm::Physical,
        }
    }
}

impl Default for MagnetConfig {
    /// Table 2 (with NOTES #1): h0 = 0.02 m, i0 = 25 A, R0 = 1 Ω.
    fn default() -> Self {
        Self {
            nominal_gap_m: 0.02,
            nominal_current_a: 25.0,
            resistance_ohm: 1.0,
            inductance_override_hm: None,
            voltage_min_v: -500.0,
            voltage_max_v: 500.0,
        }
    }
}

impl Default for ControllerConfig {
    /// Table 3 EMS-MG gains.
    fn default() -> Self {
        Self {
            kp: 1.2,
            ki: 15.0,
            kd: 0.040,
            derivative_filter_s: 0.0,
            loop_form: LoopForm::Sampled,
            estimator: EstimatorForm::Ideal,
            estimator_bandwidth_hz: 0.2,
            lqr: LqrConfig::default(),
            safety: SafetyConfig::default(),
            law: LawForm::Paper,
            gap: GapLawConfig::default(),
        }
    }
}

impl Default for LqrConfig {
    fn default() -> Self {
        Self {
            chi: 0.0,
            force_limit_n: 1.0e5,
        }
    }
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            gap_min_m: 0.0,
            gap_max_m: 0.5,
            current_max_a: 500.0,
            hold_ticks: 5,
            safe_voltage_v: 0.0,
            ramp_s: 0.5,
            recover_ticks: 10,
        }
    }
}

impl Default for GuidewayConfig {
    /// Table 1.
    fn default() -> Self {
        Self {
            span_length_m: 25.0,
            spans: 24,
            flexural_rigidity_nm2: 2.5e10,
            mass_per_m_kgpm: 3760.0,
            damping_nspm2: 15_400.0,
            modes: 20,
            load_form: GuidewayLoadForm::Physical,
            approach_length_m: 0.0,
        }
    }
}

impl Default for IrregularityConfig {
    /// Eq. 30 with the paper's numbers (NOTES #6), off by default.
    fn default() -> Self {
        Self {
            enabled: false,
            a_v_m: 1.5e-7,
            omega_r_radpm: 2.06e-6,
            omega_c_radpm: 0.825,
            omega_min_radpm: 0.01,
            omega_max_radpm: 20.0,
            frequencies: 2048,
        }
    }
}

impl Default for CoefficientTable {
    fn default() -> Self {
        Self {
            alpha_deg: Vec::new(),
            value: Vec::new(),
            source: String::new(),
        }
    }
}

impl Default for WindConfig {
    /// Section 6.4 (z = 5 m, z0 = 0.012 m, N_f = 1024, Δf = 0.002 Hz, Δt = 0.1 s, λ = 7,
    /// 101 points 6 m apart, U = 15 m/s, L_w = 12 L) with assumed coefficient tables.
    fn default() -> Self {
        Self {
            enabled: false,
            mean_speed_mps: 15.0,
            turbulence: true,
            height_m: 5.0,
            roughness_m: 0.012,
            frequencies: 1024,
            frequency_step_hz: 0.002,
            time_step_s: 0.1,
            coherence_decay: 7.0,
            points: 101,
            point_spacing_m: 6.0,
            transition_length_spans: 12.0,
            air_density_kgpm3: 1.2,
            alpha0_deg: 0.0,
            lift: CoefficientTable {
                alpha_deg: vec_of(&[-10.0, -0.4, 10.0]),
                value: vec_of(&[-0.48, 0.0, 0.5]),
                source: string_of("assumed: Fig. 13 is not in the text; only C_y(-0.4 deg) = 0 is"),
            },
            moment: CoefficientTable {
                alpha_deg: vec_of(&[-10.0, 0.0, 10.0]),
                value: vec_of(&[-0.1, 0.0, 0.1]),
                source: string_of("assumed: Fig. 13 is not in the text"),
            },
        }
    }
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            control_period_s: 1.0e-3,
            substeps: 1,
            tolerance: 1.0e-6,
            max_iterations: 20,
            gap_band_min_m: 0.0,
            gap_band_max_m: 1.0,
            on_contact: EventAction::Stop,
            on_gap_band: EventAction::Continue,
            duration_s: None,
            modal_scheme: ModalIntegration::Exact,
        }
    }
}

impl Default for CanConfig {
    fn default() -> Self {
        Self {
            fd: true,
            bitrate_bps: 1_000_000,
            data_bitrate_bps: 5_000_000,
            interface: string_of("vcan0"),
        }
    }
}

// ---- Robustness (issue 10): plant ≠ model, sensor noise, faults. One block, to port as is. ----

/// Largest number of `[[faults]]` entries.
pub const MAX_FAULTS: usize = 16;

/// The TRUE plant's parameters as multiples of the scenario's (design) values; the controller
/// keeps the design values. 1 = no error.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct PlantErrorConfig {
    /// Car mass and pitch inertia (M0, I_vT) [-].
    pub mass_scale: f64,
    /// Magnet force constant κ0 (G = κ0 (i/h)², Eq. 3) [-].
    pub kappa_scale: f64,
    /// Coil resistance R0 (Eq. 4) [-].
    pub resistance_scale: f64,
    /// Coil inductance Γ0 (Eq. 4) [-].
    pub inductance_scale: f64,
}

impl Default for PlantErrorConfig {
    fn default() -> Self {
        Self {
            mass_scale: 1.0,
            kappa_scale: 1.0,
            resistance_scale: 1.0,
            inductance_scale: 1.0,
        }
    }
}

/// Noise and bias on the sensor readings the plant reports (seeded from `seed`, deterministic);
/// the plant's truth and its recording are untouched. 0 = ideal sensors.
#[derive(Clone, Debug, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct SensorsConfig {
    /// RMS of white noise on each gap reading [m] (e.g. 20e-6).
    pub gap_noise_m: f64,
    /// RMS of white noise on each current reading [A] (e.g. 0.1).
    pub current_noise_a: f64,
    /// RMS of white noise on the accelerometer [m/s²] (e.g. 0.05).
    pub accel_noise_mps2: f64,
    /// Constant accelerometer bias [m/s²].
    pub accel_bias_mps2: f64,
}

/// Which fault a `[[faults]]` entry injects (its parameters are fields of [`FaultConfig`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum FaultKind {
    /// Magnet `magnet`'s amplifier delivers 0 V whatever it is commanded.
    AmplifierDead,
    /// Each CAN frame of the `can-loopback` link (both directions) is lost with probability
    /// `rate` (seeded); `rate = 1` over a short window is a burst.
    CanFrameLoss,
    /// Magnet `magnet`'s amplifier delivers its upper voltage limit whatever it is commanded.
    AmplifierSaturated,
    /// Magnet `magnet`'s gap reading stays at its value of the fault's first tick.
    GapStuck,
    /// Magnet `magnet`'s gap reading is off by `offset_m`.
    GapOffset,
    /// White noise of RMS `rms_m` on magnet `magnet`'s gap reading (seeded).
    GapNoise,
    /// Magnet `magnet`'s gap sensor gives no reading (NaN).
    GapDropout,
    /// The accelerometer reading stays at its value of the fault's first tick.
    AccelStuck,
    /// Every CAN frame (both directions) arrives `delay_ticks` ticks late (`can-loopback`).
    CanDelay,
    /// Each CAN frame has one payload bit flipped with probability `rate` (seeded;
    /// `can-loopback`).
    CanBitFlip,
    /// A foreign node sends a frame with an identifier outside the protocol's with probability
    /// `rate` per received frame slot (seeded; `can-loopback`).
    CanBabble,
    /// The plant side stalls: no sample is sent for the fault's ticks and the amplifiers hold
    /// the last command (a late tick as the controller sees it).
    PlantStall,
}

/// One `[[faults]]` entry: a kind, its parameters, and when it acts.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(Serialize, Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct FaultConfig {
    /// The fault.
    pub kind: FaultKind,
    /// First tick it acts on.
    #[cfg_attr(feature = "serde", serde(default))]
    pub start_tick: u32,
    /// Ticks it lasts; absent = to the end of the run.
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub duration_ticks: Option<u32>,
    /// `amplifier_dead`: the magnet (0-based, nose first).
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub magnet: Option<u32>,
    /// `can_frame_loss`, `can_bit_flip`, `can_babble`: probability per frame (0..=1).
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub rate: Option<f64>,
    /// `gap_offset`: the offset added to the gap reading [m].
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub offset_m: Option<f64>,
    /// `gap_noise`: RMS of the white noise on the gap reading [m].
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub rms_m: Option<f64>,
    /// `can_delay`: how many ticks every frame is held back.
    #[cfg_attr(
        feature = "serde",
        serde(default, skip_serializing_if = "Option::is_none")
    )]
    pub delay_ticks: Option<u32>,
}

/// Which parameters a fault kind takes (each required for it and refused for the others).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FaultParams {
    /// `magnet`.
    pub magnet: bool,
    /// `rate`.
    pub rate: bool,
    /// `offset_m`.
    pub offset_m: bool,
    /// `rms_m`.
    pub rms_m: bool,
    /// `delay_ticks`.
    pub delay_ticks: bool,
}

impl FaultKind {
    /// The parameters this kind takes.
    pub fn params(self) -> FaultParams {
        let none = FaultParams::default();
        let magnet = FaultParams {
            magnet: true,
            ..none
        };
        let rate = FaultParams { rate: true, ..none };
        match self {
            Self::AmplifierDead | Self::AmplifierSaturated | Self::GapStuck | Self::GapDropout => {
                magnet
            }
            Self::GapOffset => FaultParams {
                offset_m: true,
                ..magnet
            },
            Self::GapNoise => FaultParams {
                rms_m: true,
                ..magnet
            },
            Self::CanFrameLoss | Self::CanBitFlip | Self::CanBabble => rate,
            Self::CanDelay => FaultParams {
                delay_ticks: true,
                ..none
            },
            Self::AccelStuck | Self::PlantStall => none,
        }
    }

    /// Whether it acts on the CAN bus (only the `can-loopback` link has one to act on).
    pub fn is_can(self) -> bool {
        matches!(
            self,
            Self::CanFrameLoss | Self::CanDelay | Self::CanBitFlip | Self::CanBabble
        )
    }
}

/// One kind-specific value check: field, wanted, value, lower and upper limit, allowed text.
type ValueCheck = (&'static str, bool, Option<f64>, f64, f64, &'static str);

impl FaultConfig {
    /// The kind-specific values other than `magnet` and `rate`: present exactly when `wants`
    /// says so, and in range; the error is (field, value, allowed).
    fn validate_values(&self, wants: FaultParams) -> Result<(), (&'static str, f64, &'static str)> {
        let checks: [ValueCheck; 3] = [
            (
                "offset_m",
                wants.offset_m,
                self.offset_m,
                -0.05,
                0.05,
                "-0.05..=0.05 m",
            ),
            (
                "rms_m",
                wants.rms_m,
                self.rms_m,
                0.0,
                0.01,
                "0..=0.01 m RMS",
            ),
            (
                "delay_ticks",
                wants.delay_ticks,
                self.delay_ticks.map(f64::from),
                1.0,
                1000.0,
                "1..=1000 ticks",
            ),
        ];
        for (name, wanted, value, lo, hi, allowed) in checks {
            match (wanted, value) {
                (true, None) => return Err((name, f64::NAN, allowed)),
                (true, Some(v)) if !(lo..=hi).contains(&v) => return Err((name, v, allowed)),
                (false, Some(v)) => return Err((name, v, "absent for this kind")),
                _ => {}
            }
        }
        Ok(())
    }
}

fn fault_field(i: usize, name: &str) -> String<64> {
    use core::fmt::Write;
    let mut out = String::new();
    let _ = write!(out, "faults[{i}].{name}");
    out
}

impl Scenario {
    fn validate_robustness(&self) -> Result<(), ConfigError> {
        let e = &self.plant_error;
        for (f, v) in [
            ("plant_error.mass_scale", e.mass_scale),
            ("plant_error.kappa_scale", e.kappa_scale),
            ("plant_error.resistance_scale", e.resistance_scale),
            ("plant_error.inductance_scale", e.inductance_scale),
        ] {
            range(f, v, 0.5, 2.0, "0.5..=2 (a multiple of the design value)")?;
        }
        let n = &self.sensors;
        range(
            "sensors.gap_noise_m",
            n.gap_noise_m,
            0.0,
            1e-3,
            "0..=1e-3 m RMS",
        )?;
        range(
            "sensors.current_noise_a",
            n.current_noise_a,
            0.0,
            10.0,
            "0..=10 A RMS",
        )?;
        range(
            "sensors.accel_noise_mps2",
            n.accel_noise_mps2,
            0.0,
            10.0,
            "0..=10 m/s² RMS",
        )?;
        range(
            "sensors.accel_bias_mps2",
            n.accel_bias_mps2,
            -10.0,
            10.0,
            "-10..=10 m/s²",
        )?;
        let k = self.magnet_count() as f64;
        for (i, f) in self.faults.iter().enumerate() {
            let err = |name: &str, value: f64, allowed: &'static str| ConfigError {
                field: fault_field(i, name),
                value,
                allowed,
            };
            if let Some(d) = f.duration_ticks
                && d == 0
            {
                return Err(err(
                    "duration_ticks",
                    0.0,
                    ">= 1 tick, or absent (to the end)",
                ));
            }
            let wants = f.kind.params();
            let (magnet, rate) = (wants.magnet, wants.rate);
            match (magnet, f.magnet) {
                (true, None) => return Err(err("magnet", f64::NAN, "required: 0..K-1")),
                (true, Some(m)) if m as f64 >= k => {
                    return Err(err(
                        "magnet",
                        m as f64,
                        "0..K-1 (vehicle.magnet_positions_m)",
                    ));
                }
                (false, Some(m)) => {
                    return Err(err("magnet", m as f64, "absent for this kind"));
                }
                _ => {}
            }
            match (rate, f.rate) {
                (true, None) => return Err(err("rate", f64::NAN, "required: 0..=1")),
                (true, Some(r)) if !(0.0..=1.0).contains(&r) => {
                    return Err(err("rate", r, "0..=1"));
                }
                (false, Some(r)) => return Err(err("rate", r, "absent for this kind")),
                _ => {}
            }
            f.validate_values(wants)
                .map_err(|(name, value, allowed)| err(name, value, allowed))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid() {
        Scenario::default().validate().unwrap();
    }

    #[test]
    fn bad_field_is_named() {
        let mut s = Scenario::default();
        s.guideway.spans = 0;
        let e = s.validate().unwrap_err();
        assert_eq!(e.field.as_str(), "guideway.spans");
        let mut s = Scenario::default();
        s.wind.lift.alpha_deg = vec_of(&[0.0, -1.0, 2.0]);
        let e = s.validate().unwrap_err();
        assert_eq!(e.field.as_str(), "wind.lift.alpha_deg[1]");
    }
}
