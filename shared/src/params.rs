//! What the controller is configured with: [`ControllerParams`], plain data (derived from a
//! scenario on the host by `maglev_scenario::controller_params`, or compiled into an image), and
//! the LQR gains of Eq. 14 (NOTES #10).

use crate::sample::MAX_MAGNETS;

/// LQR gains of Eq. 14: g = −(k_vel u̇_v + k_pos u_v), k_pos = χ, k_vel = √(2 M0 χ).
pub fn lqr_gains(total_mass_kg: f64, chi: f64) -> (f64, f64) {
    let chi = if chi > 0.0 { chi } else { 0.0 };
    (chi, libm::sqrt(2.0 * total_mass_kg * chi))
}

/// Everything the controller needs, in f32 (controller side). Plain data, `Copy`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerParams {
    /// Number of magnets K.
    pub magnet_count: usize,
    /// Control period [s].
    pub period_s: f32,
    /// γ0 = i0/h0, the PID set point [A/m].
    pub gamma0_apm: f32,
    /// Nominal gap h0 [m].
    pub nominal_gap_m: f32,
    /// Bias voltage V0 = R0 i0 [V], the PID feed-forward (NOTES #7).
    pub bias_voltage_v: f32,
    /// K_p.
    pub kp: f32,
    /// K_i.
    pub ki: f32,
    /// K_d.
    pub kd: f32,
    /// Derivative filter time constant [s].
    pub derivative_filter_s: f32,
    /// Amplifier voltage limits [V].
    pub voltage_min_v: f32,
    /// Amplifier voltage limits [V].
    pub voltage_max_v: f32,
    /// Signed magnet positions d_k [m].
    pub magnet_positions_m: [f32; MAX_MAGNETS],
    /// Total mass M0 [kg].
    pub total_mass_kg: f32,
    /// LQR position gain χ [N/m] (0 = off).
    pub lqr_k_pos_npm: f32,
    /// LQR velocity gain √(2 M0 χ) [N·s/m].
    pub lqr_k_vel_nspm: f32,
    /// LQR force limit [N].
    pub lqr_force_limit_n: f32,
    /// Use the plant's true state (sample's truth fields) for the LQR.
    pub ideal_state: bool,
    /// Plausible gap range [m].
    pub gap_min_m: f32,
    /// Plausible gap range [m].
    pub gap_max_m: f32,
    /// Plausible |current| [A].
    pub current_max_a: f32,
    /// Faulty ticks held before ramping.
    pub hold_ticks: u32,
    /// Safe voltage [V].
    pub safe_voltage_v: f32,
    /// Ramp time to the safe voltage [s].
    pub ramp_s: f32,
    /// Consecutive good samples that end a safe ramp (the controller resumes its law).
    pub recover_ticks: u32,
    /// Bandwidth of the measured vertical estimator [Hz] (observer poles at exp(−2π f T)).
    pub estimator_bandwidth_hz: f32,
    // ---- the gap-holding law (`maglev_firmware::gap_law`, issue 10) ----
    /// Run the gap-holding law instead of the paper's Eq. 5 PID.
    pub gap_law: bool,
    /// Modal gains (normalised, per unit modal acceleration) from `host-sim design`:
    /// u = −(k_int ∫e + k_gap e + k_vel v + k_acc a + k_prev u⁻); k_int [1/s³].
    pub gap_k_int: f32,
    /// k_gap [1/s²] on the projected gap error e (heave [m], pitch [rad]).
    pub gap_k_gap: f32,
    /// k_vel [1/s] on the absolute modal velocity (skyhook).
    pub gap_k_vel: f32,
    /// k_acc [-] on the modal acceleration from the measured forces.
    pub gap_k_acc: f32,
    /// k_prev [-] on the previous (delayed) command.
    pub gap_k_prev: f32,
    /// Inner flux loop time constant τ_c [s].
    pub gap_flux_tau_s: f32,
    /// Heave acceleration command limit [m/s²] (pitch: divided by max |d_k|).
    pub gap_accel_limit_mps2: f32,
    /// Bandwidth of the heave force observer [Hz] (0 = off).
    pub gap_force_observer_hz: f32,
    /// Vehicle speed v for the rail preview from the leading magnet [m/s] (0 = no preview).
    pub gap_preview_speed_mps: f32,
    /// Preview time τ_p of the magnets behind the leading one [s] (0 = no preview).
    pub gap_preview_s: f32,
    /// Span length L of the guideway's simply supported spans, for the own-deflection preview
    /// (`maglev_firmware::span_bowl`) [m] (0 = off).
    pub gap_bowl_span_length_m: f32,
    /// Number of spans N (rigid ground outside [0, N L)).
    pub gap_bowl_spans: u32,
    /// Flexural rigidity E I of a span [N·m²] (0 = off).
    pub gap_bowl_flexural_rigidity_nm2: f32,
    /// The car midpoint's position relative to the first span's start at tick 0 [m].
    pub gap_bowl_start_m: f32,
    /// Preview time τ_p of the own-deflection preview, every magnet [s] (0 = off; the speed is
    /// `gap_preview_speed_mps`).
    pub gap_bowl_preview_s: f32,
    /// α ∈ [0, 1]: how much of the bowl the car follows (1: all, τ_p ahead; 0: rides level).
    pub gap_bowl_follow: f32,
    /// Coil resistance R0 [Ω] (Eq. 4).
    pub resistance_ohm: f32,
    /// Γ0 [H·m] (Eq. 4).
    pub inductance_hm: f32,
    /// κ0 [N·m²/A²]: G = κ0 (i/h)² (Eq. 3).
    pub kappa0: f32,
    /// Pitch inertia I_vT [kg·m²] (Eq. 1).
    pub pitch_inertia_kgm2: f32,
}
