//! The guideway (Table 1, Eqs. 18–22) and its random vertical irregularity (Eq. 30).

use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, Path, Problem};
use crate::section::{Rules, any, closed, open};
use crate::{no_check, section};

/// What each magnet's reaction loads on the girder (NOTES #11).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GuidewayLoadForm {
    /// Only the magnets' reactions G_k load the girder.
    Physical,
    /// Eq. 18 as printed: G_k + F_y/K + M_z/d_k.
    Paper,
}

no_check!(GuidewayLoadForm);

section! {
    /// The guideway: N identical simply supported spans (Table 1, Eqs. 18–22).
    #[serde(default)]
    pub struct GuidewayConfig names GuidewayNames {
        /// Span length L [m].
        span_length_m: f64 = 25.0, unit "m", open(0.0, 1000.0);
        /// Number of spans N.
        spans: u32 = 24, unit "spans", closed(1.0, 1000.0);
        /// Flexural rigidity EI [N·m²].
        flexural_rigidity_nm2: f64 = 2.5e10, unit "N·m²", open(0.0, 1e15);
        /// Mass per unit length m [kg/m].
        mass_per_m_kgpm: f64 = 3760.0, unit "kg/m", open(0.0, 1e7);
        /// Viscous damping per unit length c [N·s/m²].
        damping_nspm2: f64 = 15_400.0, unit "N·s/m²", closed(0.0, 1e9);
        /// Sine modes per span n.
        modes: u32 = 20, unit "modes", closed(1.0, 200.0);
        /// What loads the girder.
        load_form: GuidewayLoadForm = GuidewayLoadForm::Physical, unit "-", any();
        /// Rigid ground before the first span [m] (the car starts there, NOTES #21).
        approach_length_m: f64 = 0.0, unit "m", closed(0.0, 1e4);
    }
}

impl Rules for GuidewayConfig {}

section! {
    /// The random vertical irregularity r(x) with the PSD of Eq. 30 (the paper's numbers,
    /// NOTES #6; off by default).
    #[serde(default)]
    pub struct IrregularityConfig names IrregularityNames {
        /// false = smooth guideway.
        enabled: bool = false, unit "-", any();
        /// A_v [m] (Eq. 30; the paper's unit).
        a_v_m: f64 = 1.5e-7, unit "m", open(0.0, 1.0);
        /// Ω_r [rad/m] (paper: 2.06e-6; a common alternative: 0.0206, NOTES #6).
        omega_r_radpm: f64 = 2.06e-6, unit "rad/m", open(0.0, 100.0);
        /// Ω_c [rad/m].
        omega_c_radpm: f64 = 0.825, unit "rad/m", open(0.0, 100.0);
        /// Lowest spatial frequency generated [rad/m].
        omega_min_radpm: f64 = 0.01, unit "rad/m", open(0.0, 100.0);
        /// Highest spatial frequency generated [rad/m] (above `omega_min_radpm`).
        omega_max_radpm: f64 = 20.0, unit "rad/m", open(0.0, 1000.0);
        /// Number of spatial frequencies in the spectral sum.
        frequencies: u32 = 2048, unit "-", closed(1.0, 1e6);
    }
}

impl Rules for IrregularityConfig {
    /// The generated band is not empty.
    fn rules(&self, at: &Path) -> Result<(), ConfigError> {
        if self.omega_max_radpm <= self.omega_min_radpm {
            return Err(ConfigError::new(
                at.field(Self::NAMES.omega_max_radpm),
                Problem::Violates {
                    value: self.omega_max_radpm,
                    rule: "omega_min_radpm < Ω_max <= 1000 rad/m",
                },
            ));
        }
        Ok(())
    }
}
