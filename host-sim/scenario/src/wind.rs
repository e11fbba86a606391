//! The oncoming turbulent wind (Eqs. 23–25, Section 6.4) and the aerodynamic forces of
//! Eqs. 26–29.

use crate::error::{ConfigError, Path, Problem};
use crate::section;
use crate::section::{Rules, any, closed, count, max_len, open};

/// Largest number of breakpoints of an aerodynamic coefficient table.
pub const MAX_TABLE_POINTS: usize = 32;

section! {
    /// A piecewise-linear aerodynamic coefficient table C(α) (Eq. 27).
    #[serde(default)]
    pub struct CoefficientTable names CoefficientTableNames {
        /// Breakpoints α [deg], strictly increasing.
        alpha_deg: Vec<f64> = Vec::new(), unit "deg", count(2, MAX_TABLE_POINTS);
        /// Coefficient at each breakpoint [-] (as many as `alpha_deg`).
        value: Vec<f64> = Vec::new(), unit "-", count(0, MAX_TABLE_POINTS);
        /// Where the table came from (e.g. "assumed: Fig. 13 is not in the text").
        source: String = String::new(), unit "-", max_len(96);
    }
}

impl Rules for CoefficientTable {
    /// As many values as breakpoints; breakpoints finite and strictly increasing; values finite.
    fn rules(&self, at: &Path) -> Result<(), ConfigError> {
        let alpha = at.field(Self::NAMES.alpha_deg);
        if self.alpha_deg.len() != self.value.len() {
            return Err(ConfigError::new(
                at.field(Self::NAMES.value),
                Problem::Count {
                    len: self.value.len(),
                    min: self.alpha_deg.len(),
                    max: self.alpha_deg.len(),
                },
            ));
        }
        for (i, (&a, &v)) in self.alpha_deg.iter().zip(&self.value).enumerate() {
            if !(a.is_finite() && (i == 0 || a > self.alpha_deg[i - 1])) {
                return Err(ConfigError::new(
                    alpha.index(i),
                    Problem::Violates {
                        value: a,
                        rule: "finite and strictly increasing",
                    },
                ));
            }
            if !v.is_finite() {
                return Err(ConfigError::new(
                    at.field(Self::NAMES.value).index(i),
                    Problem::Violates {
                        value: v,
                        rule: "finite",
                    },
                ));
            }
        }
        Ok(())
    }
}

section! {
    /// The oncoming turbulent wind and the quasi-steady aerodynamic forces. Default: Section 6.4
    /// (z = 5 m, z0 = 0.012 m, N_f = 1024, Δf = 0.002 Hz, Δt = 0.1 s, λ = 7, 101 points 6 m
    /// apart, U = 15 m/s, L_w = 12 L) with assumed coefficient tables; off.
    #[serde(default)]
    pub struct WindConfig names WindNames {
        /// false = calm air and no aerodynamic forces at all.
        enabled: bool = false, unit "-", any();
        /// Mean wind speed U at height z [m/s], oncoming (against the car's motion).
        mean_speed_mps: f64 = 15.0, unit "m/s", closed(0.0, 100.0);
        /// false = U only, no turbulence w.
        turbulence: bool = true, unit "-", any();
        /// Height z above ground [m].
        height_m: f64 = 5.0, unit "m", open(0.0, 1000.0);
        /// Ground roughness z0 [m] (below `height_m`).
        roughness_m: f64 = 0.012, unit "m", open(0.0, 1000.0);
        /// Number of frequencies N_f.
        frequencies: u32 = 1024, unit "-", closed(1.0, 65536.0);
        /// Frequency increment Δf [Hz] (the paper's "Δω = 0.002 Hz", NOTES #18).
        frequency_step_hz: f64 = 0.002, unit "Hz", open(0.0, 10.0);
        /// Time step of the generated series [s].
        time_step_s: f64 = 0.1, unit "s", open(0.0, 10.0);
        /// Coherence decay factor λ.
        coherence_decay: f64 = 7.0, unit "-", open(0.0, 100.0);
        /// Number of points N_s along the guideway.
        points: u32 = 101, unit "points", closed(2.0, 4096.0);
        /// Distance between successive points [m].
        point_spacing_m: f64 = 6.0, unit "m", open(0.0, 1e4);
        /// Transition length L_w as a multiple of the span length (Eq. 29).
        transition_length_spans: f64 = 12.0, unit "spans", closed(0.0, 1000.0);
        /// Air density ρ [kg/m³].
        air_density_kgpm3: f64 = 1.2, unit "kg/m³", open(0.0, 10.0);
        /// Initial angle of attack α0 [deg].
        alpha0_deg: f64 = 0.0, unit "deg", closed(-90.0, 90.0);
        /// Lift coefficient C_y(α).
        lift: CoefficientTable = CoefficientTable {
            alpha_deg: vec![-10.0, -0.4, 10.0],
            value: vec![-0.48, 0.0, 0.5],
            source: "assumed: Fig. 13 is not in the text; only C_y(-0.4 deg) = 0 is".into(),
        }, unit "-", any();
        /// Pitching-moment coefficient C_M(α).
        moment: CoefficientTable = CoefficientTable {
            alpha_deg: vec![-10.0, 0.0, 10.0],
            value: vec![-0.1, 0.0, 0.1],
            source: "assumed: Fig. 13 is not in the text".into(),
        }, unit "-", any();
    }
}

impl Rules for WindConfig {
    /// The log profile needs z0 < z.
    fn rules(&self, at: &Path) -> Result<(), ConfigError> {
        if self.roughness_m >= self.height_m {
            return Err(ConfigError::new(
                at.field(Self::NAMES.roughness_m),
                Problem::Violates {
                    value: self.roughness_m,
                    rule: "0 < z0 < wind.height_m",
                },
            ));
        }
        Ok(())
    }
}
