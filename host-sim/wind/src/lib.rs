//! # maglev-wind (skeleton; filled in by issue 4)
//!
//! The oncoming turbulent wind w_j(t) at N_s points along the guideway (Eqs. 23–25) and the
//! quasi-steady lift and pitching moment on the car (Eqs. 26–29).
use maglev_shared::config::{VehicleConfig, WindConfig};

/// Errors building a wind field.
#[derive(Debug, thiserror::Error)]
pub enum WindError {
    /// A parameter is unusable.
    #[error("wind: {0}")]
    Invalid(String),
}

/// A generated turbulence field w(x, t), sampled on a grid of points × time steps.
#[derive(Clone, Debug)]
pub struct WindField {
    /// Point positions along the guideway [m].
    pub x_m: Vec<f64>,
    /// Time step [s].
    pub dt_s: f64,
    /// `series[j][n]` = w at point j, time n·dt [m/s].
    pub series: Vec<Vec<f64>>,
}

impl WindField {
    /// Generate the field for `duration_s` with the seeded random phases.
    pub fn generate(cfg: &WindConfig, duration_s: f64, seed: u64) -> Result<Self, WindError> {
        let _ = (cfg, duration_s, seed);
        Err(WindError::Invalid("not yet implemented".into()))
    }

    /// A field that is zero everywhere (calm air or turbulence off).
    pub fn calm() -> Self {
        Self {
            x_m: vec![0.0, 1.0],
            dt_s: 1.0,
            series: vec![vec![0.0; 2]; 2],
        }
    }

    /// w at position `x_m` and time `t_s`, interpolated linearly in space and time
    /// (clamped at the ends) [m/s].
    pub fn at(&self, x_m: f64, t_s: f64) -> f64 {
        let _ = (x_m, t_s);
        0.0
    }
}

/// Lift force and pitching moment on the car's mass centre.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AeroForces {
    /// Lift F_y, positive up [N].
    pub lift_n: f64,
    /// Pitching moment M_z, positive nose up [N·m].
    pub moment_nm: f64,
}

/// Quasi-steady aerodynamics of one car (Eqs. 26, 27, 29).
#[derive(Clone, Debug)]
pub struct Aerodynamics {
    enabled: bool,
}

impl Aerodynamics {
    /// Build from the wind and vehicle config.
    pub fn new(
        wind: &WindConfig,
        vehicle: &VehicleConfig,
        span_length_m: f64,
    ) -> Result<Self, WindError> {
        let _ = (vehicle, span_length_m);
        Ok(Self {
            enabled: wind.enabled,
        })
    }

    /// F_y and M_z (Eq. 26) for car speed v, distance travelled `distance_m` = v t (Eq. 29),
    /// turbulence `w_mps` at the car, and pitch θ_v [rad] (α = α0 + θ_v).
    pub fn forces(
        &self,
        speed_mps: f64,
        distance_m: f64,
        w_mps: f64,
        pitch_rad: f64,
    ) -> AeroForces {
        let _ = (speed_mps, distance_m, w_mps, pitch_rad, self.enabled);
        AeroForces::default()
    }
}
