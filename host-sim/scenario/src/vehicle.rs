//! The car body and its magnets (Eqs. 1–4, Table 2).

use maglev_shared::MAX_MAGNETS;
use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, Path, Problem};
use crate::section::{Rules, any, closed, count, open};
use crate::{no_check, section};

/// How the car body's pitch inertia is computed (NOTES #3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InertiaForm {
    /// (m_v l) l²/12 + Σ m_w d_k² — dimensionally right.
    Physical,
    /// m_v l²/12 + Σ m_w d_k² — Eq. 1 as printed (m_v per metre), for reproduction only.
    PaperLiteral,
}

no_check!(InertiaForm);

section! {
    /// The rigid 2D car body (Eq. 1, Table 2). Default: EMS-MG of Table 2, l = 25 m, K = 4
    /// magnets uniformly distributed (at ±3.125 m, ±9.375 m).
    #[serde(default)]
    pub struct VehicleConfig names VehicleNames {
        /// Car length l [m].
        length_m: f64 = 25.0, unit "m", open(0.0, 500.0);
        /// Distributed car-body mass m_v [kg/m].
        body_mass_per_m_kgpm: f64 = 1800.0, unit "kg/m", open(0.0, 1e6);
        /// Lumped mass of one magnet wheel m_w [kg].
        magnet_mass_kg: f64 = 2000.0, unit "kg", closed(0.0, 1e6);
        /// Signed distance d_k of each magnet from the car's midpoint [m], positive towards the
        /// nose. The number of entries is K.
        magnet_positions_m: Vec<f64> = vec![9.375, 3.125, -3.125, -9.375], unit "m",
            count(1, MAX_MAGNETS);
        /// Top surface area A used in Eq. 26 [m²].
        top_area_m2: f64 = 75.0, unit "m²", closed(0.0, 1e4);
        /// Reference height h_v of the mass centre in Eq. 26 [m].
        reference_height_m: f64 = 1.5, unit "m", closed(0.0, 100.0);
        /// Which pitch inertia to use.
        inertia: InertiaForm = InertiaForm::Physical, unit "-", any();
    }
}

impl Rules for VehicleConfig {
    /// Every magnet sits on the car: |d_k| ≤ l/2.
    fn rules(&self, at: &Path) -> Result<(), ConfigError> {
        let half = self.length_m / 2.0;
        let at = at.field(Self::NAMES.magnet_positions_m);
        for (i, d) in self.magnet_positions_m.iter().enumerate() {
            if !(d.is_finite() && d.abs() <= half) {
                return Err(ConfigError::new(
                    at.index(i),
                    Problem::Violates {
                        value: *d,
                        rule: "|d_k| <= vehicle.length_m / 2 (on the car)",
                    },
                ));
            }
        }
        Ok(())
    }
}

section! {
    /// The K identical levitation magnets (Eqs. 2–4, Table 2). Default: Table 2 (with
    /// NOTES #1), h0 = 0.02 m, i0 = 25 A, R0 = 1 Ω.
    #[serde(default)]
    pub struct MagnetConfig names MagnetNames {
        /// Nominal gap h0 [m].
        nominal_gap_m: f64 = 0.02, unit "m", open(0.0, 1.0);
        /// Nominal current i0 [A].
        nominal_current_a: f64 = 25.0, unit "A", open(0.0, 1e5);
        /// Coil resistance R0 [Ω].
        resistance_ohm: f64 = 1.0, unit "Ω", open(0.0, 1e4);
        /// Override of the initial inductance Γ0 [H·m]; `None` uses Γ0 = 2κ0 (Eq. 4).
        inductance_override_hm: Option<f64> = None, unit "H·m", open(0.0, 1e6);
        /// Lowest voltage the amplifier can deliver [V].
        voltage_min_v: f64 = -500.0, unit "V", closed(-1e5, 0.0);
        /// Highest voltage the amplifier can deliver [V].
        voltage_max_v: f64 = 500.0, unit "V", open(0.0, 1e5);
    }
}

impl Rules for MagnetConfig {
    /// The amplifier can hold the equilibrium: V_max above the bias voltage V0 = R0 i0.
    fn rules(&self, at: &Path) -> Result<(), ConfigError> {
        let v0 = self.resistance_ohm * self.nominal_current_a;
        if v0 >= self.voltage_max_v {
            return Err(ConfigError::new(
                at.field(Self::NAMES.voltage_max_v),
                Problem::Violates {
                    value: self.voltage_max_v,
                    rule: "above the bias voltage V0 = R0 i0 (NOTES #7)",
                },
            ));
        }
        Ok(())
    }
}
