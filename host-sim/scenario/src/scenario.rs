//! The whole scenario, its cross-section rules, and [`ValidScenario`], the only proof that a
//! scenario passed validation.

use std::ops::Deref;

use serde::Serialize;

use crate::controller::{ControllerConfig, EstimatorForm, LawForm};
use crate::error::{ConfigError, Path, Problem};
use crate::guideway::{GuidewayConfig, IrregularityConfig};
use crate::robustness::{FaultConfig, MAX_FAULTS, PlantErrorConfig, SensorsConfig};
use crate::section;
use crate::section::{Check, Field, Rules, any, count, max_len, open};
use crate::sim::{CanConfig, SimConfig};
use crate::vehicle::{MagnetConfig, VehicleConfig};
use crate::wind::WindConfig;

/// Most control ticks one run may take (10⁵ s at 1 kHz): what `run` accepts, so what `check`
/// accepts.
pub const MAX_TICKS: u64 = 100_000_000;

section! {
    /// One complete scenario: every parameter of one run, as read from a `hil-configs/*.toml`
    /// file. All quantities SI, the unit in the field name where it could be ambiguous. Defaults
    /// are the paper's EMS-MG vehicle on the Table 1 guideway in calm air.
    #[serde(default)]
    pub struct Scenario names ScenarioNames {
        /// Short name used in output files and reports.
        name: String = "ems-mg".into(), unit "-", max_len(64);
        /// Constant running speed v [km/h].
        speed_kmh: f64 = 300.0, unit "km/h", open(0.0, 1500.0);
        /// Seed of every random process (irregularity, wind phases).
        seed: u64 = 1, unit "-", any();
        /// The car body and its magnet layout.
        vehicle: VehicleConfig = VehicleConfig::default(), unit "-", any();
        /// The levitation magnets and their coils (all K identical).
        magnets: MagnetConfig = MagnetConfig::default(), unit "-", any();
        /// The onboard controller.
        controller: ControllerConfig = ControllerConfig::default(), unit "-", any();
        /// The multi-span guideway.
        guideway: GuidewayConfig = GuidewayConfig::default(), unit "-", any();
        /// The random vertical track irregularity r(x).
        irregularity: IrregularityConfig = IrregularityConfig::default(), unit "-", any();
        /// The oncoming wind and the quasi-steady aerodynamic forces.
        wind: WindConfig = WindConfig::default(), unit "-", any();
        /// Integration and run control.
        sim: SimConfig = SimConfig::default(), unit "-", any();
        /// CAN bus settings (used by the CAN links).
        can: CanConfig = CanConfig::default(), unit "-", any();
        /// The true plant's parameters apart from the design values (issue 10 robustness).
        plant_error: PlantErrorConfig = PlantErrorConfig::default(), unit "-", any();
        /// Sensor noise and bias on what the plant reports (issue 10 robustness).
        sensors: SensorsConfig = SensorsConfig::default(), unit "-", any();
        /// Faults injected during the run (`[[faults]]`, issue 10 robustness / issue 12).
        faults: Vec<FaultConfig> = Vec::new(), unit "-", count(0, MAX_FAULTS);
    }
}

impl Rules for Scenario {
    /// The rules across sections: the safe voltage within the amplifier's range, fault magnets
    /// among the K, a run the plant can count, generated inputs within their memory bounds.
    fn rules(&self, at: &Path) -> Result<(), ConfigError> {
        self.safe_voltage_rule(at)?;
        self.fault_magnet_rule(at)?;
        self.tick_count_rule(at)?;
        self.generated_inputs_rule(at)
    }
}

impl Scenario {
    /// The generated inputs of a run fit their bounds (only those the run generates: turbulence
    /// with `wind.enabled` and `wind.turbulence`, the profile with `irregularity.enabled`).
    fn generated_inputs_rule(&self, at: &Path) -> Result<(), ConfigError> {
        let s = self;
        if s.wind.enabled && s.wind.turbulence {
            crate::bounds::wind_fits(&s.wind, s.duration_s(), &at.field(Scenario::NAMES.wind))?;
        }
        if s.irregularity.enabled {
            let m = crate::bounds::irregularity_grid_points(&s.irregularity);
            if m > crate::bounds::MAX_IRREGULARITY_POINTS {
                return Err(ConfigError::new(
                    at.field(Scenario::NAMES.irregularity)
                        .field(IrregularityConfig::NAMES.frequencies),
                    Problem::TooLarge {
                        what: "irregularity FFT grid points (frequencies and the Ω range)",
                        size: m as f64,
                        max: crate::bounds::MAX_IRREGULARITY_POINTS,
                    },
                ));
            }
        }
        Ok(())
    }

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

    /// Control ticks of the run: ⌈duration / period⌉ (what the plant runs).
    pub fn tick_count(&self) -> f64 {
        ((self.duration_s() / self.sim.control_period_s) - 1e-9).ceil()
    }

    /// This scenario on the paper's law with the paper's ideal LQR state (`law = "paper"`,
    /// `estimator = "ideal"`): what the reproduction's paper studies run.
    pub fn with_paper_law(mut self) -> Self {
        self.controller.law = LawForm::Paper;
        self.controller.estimator = EstimatorForm::Ideal;
        self
    }

    /// Check every field (each against its declaration, then the rules relating fields); the
    /// first offending one is reported. The only way to a [`ValidScenario`].
    pub fn validate(self) -> Result<ValidScenario, ConfigError> {
        let root = Field {
            name: "",
            unit: "-",
            rule: any(),
        };
        self.check(&Path::root(), &root)?;
        Ok(ValidScenario(self))
    }

    fn safe_voltage_rule(&self, at: &Path) -> Result<(), ConfigError> {
        let v = self.controller.safety.safe_voltage_v;
        let m = &self.magnets;
        if !(v.is_finite() && v >= m.voltage_min_v && v <= m.voltage_max_v) {
            let path = at
                .field(Self::NAMES.controller)
                .field(ControllerConfig::NAMES.safety)
                .field(crate::controller::SafetyConfig::NAMES.safe_voltage_v);
            return Err(ConfigError::new(
                path,
                Problem::Violates {
                    value: v,
                    rule: "within [magnets.voltage_min_v, magnets.voltage_max_v]",
                },
            ));
        }
        Ok(())
    }

    fn fault_magnet_rule(&self, at: &Path) -> Result<(), ConfigError> {
        let k = self.magnet_count();
        for (i, f) in self.faults.iter().enumerate() {
            if let Some(m) = f.magnet
                && m as usize >= k
            {
                let path = at
                    .field(Self::NAMES.faults)
                    .index(i)
                    .field(FaultConfig::NAMES.magnet);
                return Err(ConfigError::new(
                    path,
                    Problem::Violates {
                        value: f64::from(m),
                        rule: "0..K-1 (vehicle.magnet_positions_m)",
                    },
                ));
            }
        }
        Ok(())
    }

    /// A run has 1 ≤ ticks ≤ [`MAX_TICKS`]; the field named is the one that sets the length
    /// (`sim.duration_s` when given, else `speed_kmh`).
    fn tick_count_rule(&self, at: &Path) -> Result<(), ConfigError> {
        let ticks = self.tick_count();
        if (1.0..=MAX_TICKS as f64).contains(&ticks) {
            return Ok(());
        }
        let path = match self.sim.duration_s {
            Some(_) => at.field(Self::NAMES.sim).field(SimConfig::NAMES.duration_s),
            None => at.field(Self::NAMES.speed_kmh),
        };
        Err(ConfigError::new(
            path,
            Problem::TickCount {
                ticks,
                max: MAX_TICKS,
            },
        ))
    }
}

/// A scenario that passed [`Scenario::validate`]; nothing else makes one, so code that takes a
/// `&ValidScenario` never validates again. Reads as a [`Scenario`] (`Deref`); to change it, take
/// it apart with [`ValidScenario::into_inner`] and validate the result.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(transparent)]
pub struct ValidScenario(Scenario);

impl ValidScenario {
    /// The scenario, to change (and validate again).
    pub fn into_inner(self) -> Scenario {
        self.0
    }

    /// The scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.0
    }

    /// [`Scenario::with_paper_law`], still valid (no rule forbids the paper's law with the
    /// ideal state).
    pub fn with_paper_law(self) -> Self {
        Self(self.0.with_paper_law())
    }

    /// This scenario with `controller.gap.gains` set (the host's designed gains), checked
    /// against that field's declaration.
    pub fn with_gap_gains(mut self, gains: [f64; 5]) -> Result<Self, ConfigError> {
        use crate::controller::GapLawConfig;
        let field = GapLawConfig::FIELDS
            .iter()
            .find(|f| f.name == GapLawConfig::NAMES.gains)
            .expect("declared");
        let at = Path::root()
            .field(Scenario::NAMES.controller)
            .field(ControllerConfig::NAMES.gap)
            .field(field.name);
        gains.check(&at, field)?;
        self.0.controller.gap.gains = Some(gains);
        Ok(self)
    }
}

impl Deref for ValidScenario {
    type Target = Scenario;
    fn deref(&self) -> &Scenario {
        &self.0
    }
}

impl AsRef<Scenario> for ValidScenario {
    fn as_ref(&self) -> &Scenario {
        &self.0
    }
}

impl Default for ValidScenario {
    /// The default scenario (valid: tested).
    fn default() -> Self {
        Scenario::default()
            .validate()
            .expect("the default scenario is valid")
    }
}
