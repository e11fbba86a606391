//! Numbers derived from a scenario: the vehicle's mass properties and the magnets' equilibrium
//! (Eqs. 1–4, plant side, f64), and the controller's [`ControllerParams`] (f32).

use maglev_shared::params::{ControllerParams, lqr_gains};
use maglev_shared::{GRAVITY_MPS2, MAX_MAGNETS};

use crate::controller::{EstimatorForm, LawForm};
use crate::scenario::{Scenario, ValidScenario};
use crate::vehicle::InertiaForm;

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
    /// Derive from a scenario (meaningful for a valid one).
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

/// Everything the controller needs, in f32, from a valid scenario.
///
/// The gap law's gains are `controller.gap.gains`, which the host fills from its design
/// (`host-sim design`) when a scenario is loaded; none → all 0 (the law then only holds the
/// weight through its flux loop).
pub fn controller_params(s: &ValidScenario) -> ControllerParams {
    let s: &Scenario = s;
    let d = VehicleDerived::from_scenario(s);
    let c = &s.controller;
    let (k_pos, k_vel) = lqr_gains(d.total_mass_kg, c.lqr.chi);
    let gap = c.gap.gains.unwrap_or([0.0; 5]);
    // Rail preview (maglev_firmware::preview): τ_p = scale · k_vel/k_gap, the modal loop's lag.
    let lag_s = if gap[1] > 0.0 { gap[2] / gap[1] } else { 0.0 };
    let preview_s = c.gap.preview_scale * lag_s.max(0.0);
    // Own-deflection preview (maglev_firmware::span_bowl): the same lag, every magnet.
    let bowl_s = c.gap.bowl_preview_scale * lag_s.max(0.0);
    let preview_speed_mps = if preview_s > 0.0 || bowl_s > 0.0 {
        s.speed_mps()
    } else {
        0.0
    };
    let g = &s.guideway;
    let bowl_on = bowl_s > 0.0;
    let on_or_0 = |x: f64| if bowl_on { x as f32 } else { 0.0 };
    let mut pos = [0.0f32; MAX_MAGNETS];
    for (p, d) in pos.iter_mut().zip(s.vehicle.magnet_positions_m.iter()) {
        *p = *d as f32;
    }
    ControllerParams {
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
        ideal_state: c.estimator == EstimatorForm::Ideal,
        gap_min_m: c.safety.gap_min_m as f32,
        gap_max_m: c.safety.gap_max_m as f32,
        current_max_a: c.safety.current_max_a as f32,
        hold_ticks: c.safety.hold_ticks,
        safe_voltage_v: c.safety.safe_voltage_v as f32,
        ramp_s: c.safety.ramp_s as f32,
        recover_ticks: c.safety.recover_ticks,
        estimator_bandwidth_hz: c.estimator_bandwidth_hz as f32,
        gap_law: c.law == LawForm::Gap,
        gap_k_int: gap[0] as f32,
        gap_k_gap: gap[1] as f32,
        gap_k_vel: gap[2] as f32,
        gap_k_acc: gap[3] as f32,
        gap_k_prev: gap[4] as f32,
        gap_flux_tau_s: c.gap.flux_tau_s as f32,
        gap_accel_limit_mps2: c.gap.accel_limit_mps2 as f32,
        gap_force_observer_hz: c.gap.force_observer_hz as f32,
        gap_preview_speed_mps: preview_speed_mps as f32,
        gap_preview_s: preview_s as f32,
        gap_bowl_span_length_m: on_or_0(g.span_length_m),
        gap_bowl_spans: if bowl_on { g.spans } else { 0 },
        gap_bowl_flexural_rigidity_nm2: on_or_0(g.flexural_rigidity_nm2),
        gap_bowl_start_m: on_or_0(-(s.vehicle.length_m / 2.0 + g.approach_length_m)),
        gap_bowl_preview_s: bowl_s as f32,
        gap_bowl_follow: c.gap.bowl_follow as f32,
        resistance_ohm: s.magnets.resistance_ohm as f32,
        inductance_hm: d.inductance_hm as f32,
        kappa0: d.kappa0 as f32,
        pitch_inertia_kgm2: d.pitch_inertia_kgm2 as f32,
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
