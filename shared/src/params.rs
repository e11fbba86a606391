//! Numbers derived from a [`Scenario`]: the vehicle's mass properties and the magnets'
//! equilibrium (Eqs. 1–4), and the LQR gains (Eq. 14, NOTES #10).

use crate::GRAVITY_MPS2;
use crate::config::{InertiaForm, Scenario};
use crate::sample::MAX_MAGNETS;

/// Mass properties and magnet equilibrium of one vehicle, in f64 (plant side).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VehicleDerived {
    /// Number of magnets K.
    pub magnet_count: usize,
    /// Total mass M0 = m_v l + K m_w [kg] (Eq. 1).
    pub total_mass_kg: f64,
    /// Pitch inertia I_vT [kg·m²] (Eq. 1, NOTES #3).
    pub pitch_inertia_kgm2: f64,
    /// Weight f0 = M0 g [N].
    pub weight_n: f64,
    /// γ0 = i0/h0 [A/m].
    pub gamma0_apm: f64,
    /// κ0 = f0 (h0/i0)²/K [N·m²/A²] (Eq. 3).
    pub kappa0: f64,
    /// Γ0 [H·m] (= 2κ0 unless overridden, Eq. 4).
    pub inductance_hm: f64,
    /// Bias voltage V0 = R0 i0 holding the equilibrium (NOTES #7) [V].
    pub bias_voltage_v: f64,
}

impl VehicleDerived {
    /// Derive from a (validated) scenario.
    pub fn from_scenario(s: &Scenario) -> Self {
        let v = &s.vehicle;
        let m = &s.magnets;
        let k = v.magnet_positions_m.len();
        let body = v.body_mass_per_m_kgpm * v.length_m;
        let total = body + k as f64 * v.magnet_mass_kg;
        let wheels: f64 = v
            .magnet_positions_m
            .iter()
            .map(|d| v.magnet_mass_kg * d * d)
            .sum();
        let body_inertia = match v.inertia {
            InertiaForm::Physical => body * v.length_m * v.length_m / 12.0,
            InertiaForm::PaperLiteral => v.body_mass_per_m_kgpm * v.length_m * v.length_m / 12.0,
        };
        let weight = total * GRAVITY_MPS2;
        let gamma0 = m.nominal_current_a / m.nominal_gap_m;
        let kappa0 = weight / (gamma0 * gamma0) / k.max(1) as f64;
        Self {
            magnet_count: k,
            total_mass_kg: total,
            pitch_inertia_kgm2: body_inertia + wheels,
            weight_n: weight,
            gamma0_apm: gamma0,
            kappa0,
            inductance_hm: m.inductance_override_hm.unwrap_or(2.0 * kappa0),
            bias_voltage_v: m.resistance_ohm * m.nominal_current_a,
        }
    }
}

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
    /// Coil resistance R0 [Ω] (Eq. 4).
    pub resistance_ohm: f32,
    /// Γ0 [H·m] (Eq. 4).
    pub inductance_hm: f32,
    /// κ0 [N·m²/A²]: G = κ0 (i/h)² (Eq. 3).
    pub kappa0: f32,
    /// Pitch inertia I_vT [kg·m²] (Eq. 1).
    pub pitch_inertia_kgm2: f32,
}

impl ControllerParams {
    /// Derive from a (validated) scenario.
    pub fn from_scenario(s: &Scenario) -> Self {
        let d = VehicleDerived::from_scenario(s);
        let c = &s.controller;
        let (k_pos, k_vel) = lqr_gains(d.total_mass_kg, c.lqr.chi);
        // The gap law's gains: `controller.gap.gains`, which the host fills from its design
        // (`host-sim design`) when a scenario is loaded; none → all 0 (the law then only holds
        // the weight through its flux loop).
        let gap = c.gap.gains.unwrap_or([0.0; 5]);
        let mut pos = [0.0f32; MAX_MAGNETS];
        for (p, d) in pos.iter_mut().zip(s.vehicle.magnet_positions_m.iter()) {
            *p = *d as f32;
        }
        Self {
            magnet_count: d.magnet_count,
            period_s: s.sim.control_period_s as f32,
            gamma0_apm: d.gamma0_apm as f32,
            nominal_gap_m: s.magnets.nominal_gap_m as f32,
            bias_voltage_v: d.bias_voltage_v as f32,
            kp: c.kp as f32,
            ki: c.ki as f32,
            kd: c.kd as f32,
            derivative_filter_s: c.derivative_filter_s as f32,
            voltage_min_v: s.magnets.voltage_min_v as f32,
            voltage_max_v: s.magnets.voltage_max_v as f32,
            magnet_positions_m: pos,
            total_mass_kg: d.total_mass_kg as f32,
            lqr_k_pos_npm: k_pos as f32,
            lqr_k_vel_nspm: k_vel as f32,
            lqr_force_limit_n: c.lqr.force_limit_n as f32,
            ideal_state: c.estimator == crate::config::EstimatorForm::Ideal,
            gap_min_m: c.safety.gap_min_m as f32,
            gap_max_m: c.safety.gap_max_m as f32,
            current_max_a: c.safety.current_max_a as f32,
            hold_ticks: c.safety.hold_ticks,
            safe_voltage_v: c.safety.safe_voltage_v as f32,
            ramp_s: c.safety.ramp_s as f32,
            recover_ticks: c.safety.recover_ticks,
            estimator_bandwidth_hz: c.estimator_bandwidth_hz as f32,
            gap_law: c.law == crate::config::LawForm::Gap,
            gap_k_int: gap[0] as f32,
            gap_k_gap: gap[1] as f32,
            gap_k_vel: gap[2] as f32,
            gap_k_acc: gap[3] as f32,
            gap_k_prev: gap[4] as f32,
            gap_flux_tau_s: c.gap.flux_tau_s as f32,
            gap_accel_limit_mps2: c.gap.accel_limit_mps2 as f32,
            gap_force_observer_hz: c.gap.force_observer_hz as f32,
            resistance_ohm: s.magnets.resistance_ohm as f32,
            inductance_hm: d.inductance_hm as f32,
            kappa0: d.kappa0 as f32,
            pitch_inertia_kgm2: d.pitch_inertia_kgm2 as f32,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ems_mg_numbers() {
        let d = VehicleDerived::from_scenario(&Scenario::default());
        assert!((d.total_mass_kg - 53_000.0).abs() < 1e-9);
        assert!(
            (d.pitch_inertia_kgm2
                - (45_000.0 * 625.0 / 12.0 + 2000.0 * 2.0 * (9.375f64.powi(2) + 3.125f64.powi(2))))
            .abs()
                < 1e-6
        );
        // κ0 = f0 (h0/i0)²/K, Γ0 = 2κ0 ≈ 0.166 (NOTES #19)
        assert!(
            (d.inductance_hm - 0.1664).abs() < 1e-3,
            "{}",
            d.inductance_hm
        );
        assert!((d.bias_voltage_v - 25.0).abs() < 1e-12);
    }
}
