//! Plant ≠ model (issue 10 robustness): the TRUE plant's parameters are the design values
//! scaled by `plant_error.*`; the controller keeps the design values (it is built from the
//! unscaled scenario). Applied in one place, where the plant derives its constants.

use maglev_scenario::PlantErrorConfig;
use maglev_scenario::VehicleDerived;

/// The true mass properties, force constant, inductance and equilibrium (γ0 such that the
/// K magnets carry the true weight at h0 with the true κ0, Eq. 3), and the true R0.
pub fn true_plant(
    design: VehicleDerived,
    resistance_ohm: f64,
    e: &PlantErrorConfig,
) -> (VehicleDerived, f64) {
    let mut t = design;
    t.total_mass_kg *= e.mass_scale;
    t.pitch_inertia_kgm2 *= e.mass_scale;
    t.weight_n *= e.mass_scale;
    t.kappa0 *= e.kappa_scale;
    t.inductance_hm *= e.inductance_scale;
    let k = t.magnet_count.max(1) as f64;
    t.gamma0_apm = (t.weight_n / (k * t.kappa0)).sqrt();
    let r0 = resistance_ohm * e.resistance_scale;
    t.bias_voltage_v = r0 * t.gamma0_apm * (design.bias_voltage_v / resistance_ohm.max(1e-300))
        / design.gamma0_apm.max(1e-300);
    (t, r0)
}
