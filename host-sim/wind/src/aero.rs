//! Quasi-steady lift and pitching moment on the car (Eqs. 26, 27, 29; Sections 3.1–3.3).

use maglev_scenario::{CoefficientTable, VehicleConfig, WindConfig};

use crate::WindError;

/// Lift force and pitching moment on the car's mass centre (Eq. 26).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AeroForces {
    /// Lift F_y, positive up [N].
    pub lift_n: f64,
    /// Pitching moment M_z, positive nose up [N·m].
    pub moment_nm: f64,
}

/// A piecewise-linear aerodynamic coefficient C(α) (Eq. 27) over breakpoints in degrees.
///
/// Between breakpoints: linear interpolation (the segment constants f_q,k, κ_q,k of Eq. 27);
/// at a breakpoint: the tabulated value; outside the table: clamped to the end value
/// (C(α) = C(α_first) below, C(α_last) above). NaN α gives NaN.
#[derive(Clone, Debug, PartialEq)]
pub struct CoefficientCurve {
    alpha_deg: Vec<f64>,
    value: Vec<f64>,
}

impl CoefficientCurve {
    /// Build from a scenario table; `field` (e.g. `wind.lift`) names it in errors. Requires ≥ 2
    /// breakpoints, as many values as breakpoints, finite and strictly increasing α, finite C.
    pub fn from_table(field: &str, t: &CoefficientTable) -> Result<Self, WindError> {
        let (a, v) = (t.alpha_deg.as_slice(), t.value.as_slice());
        if a.len() < 2 || a.len() != v.len() {
            return Err(WindError::TableShape {
                field: field.to_string(),
                breakpoints: a.len(),
                values: v.len(),
            });
        }
        for i in 0..a.len() {
            if !a[i].is_finite() || (i > 0 && a[i] <= a[i - 1]) {
                return Err(WindError::Breakpoint {
                    field: field.to_string(),
                    index: i,
                    value: a[i],
                });
            }
            if !v[i].is_finite() {
                return Err(WindError::TableValue {
                    field: field.to_string(),
                    index: i,
                    value: v[i],
                });
            }
        }
        Ok(Self {
            alpha_deg: a.to_vec(),
            value: v.to_vec(),
        })
    }

    /// C(α) at `alpha_deg` (Eq. 27), clamped to the end values outside the table.
    pub fn eval(&self, alpha_deg: f64) -> f64 {
        let (a, v) = (&self.alpha_deg, &self.value);
        let last = a.len() - 1;
        if alpha_deg.is_nan() {
            return f64::NAN;
        }
        if alpha_deg <= a[0] {
            return v[0];
        }
        if alpha_deg >= a[last] {
            return v[last];
        }
        // First breakpoint > α; 1 ≤ k ≤ last here.
        let k = a.partition_point(|&b| b <= alpha_deg).clamp(1, last);
        let s = (alpha_deg - a[k - 1]) / (a[k] - a[k - 1]);
        v[k - 1] + s * (v[k] - v[k - 1])
    }
}

/// The cubic transition of Eq. 29: φ(s) = 3s² − 2s³ for s = d/L_w in [0, 1], 1 beyond, 0 for
/// d < 0 (before the left reference point). L_w = 0 means the full force at once (φ = 1 for
/// d ≥ 0, the paper's L_w/L = 0 case of Section 6.3). U_r = φ U_R.
pub fn transition_factor(distance_m: f64, transition_length_m: f64) -> f64 {
    if distance_m.is_nan() {
        return f64::NAN;
    }
    if distance_m < 0.0 {
        return 0.0;
    }
    if transition_length_m.is_nan()
        || transition_length_m <= 0.0
        || distance_m >= transition_length_m
    {
        return 1.0;
    }
    let s = distance_m / transition_length_m;
    s * s * (3.0 - 2.0 * s)
}

/// Quasi-steady aerodynamics of one car (Eqs. 26, 27, 29).
#[derive(Clone, Debug)]
pub struct Aerodynamics {
    enabled: bool,
    /// ½ ρ A [kg/m].
    half_rho_a: f64,
    /// h_v [m].
    height_m: f64,
    /// U [m/s].
    mean_speed_mps: f64,
    /// α0 [deg].
    alpha0_deg: f64,
    /// L_w [m].
    transition_length_m: f64,
    lift: CoefficientCurve,
    moment: CoefficientCurve,
}

fn check(field: &str, v: f64, ok: bool, allowed: &'static str) -> Result<(), WindError> {
    if ok {
        Ok(())
    } else {
        Err(WindError::Value {
            field: field.to_string(),
            value: v,
            allowed,
        })
    }
}

impl Aerodynamics {
    /// Build from the wind and vehicle config; L_w = `transition_length_spans` × span length
    /// (Eq. 29). Validates the tables and the numbers of Eq. 26 even when the wind is disabled.
    pub fn new(
        wind: &WindConfig,
        vehicle: &VehicleConfig,
        span_length_m: f64,
    ) -> Result<Self, WindError> {
        let fin = |v: f64| v.is_finite();
        check(
            "wind.air_density_kgpm3",
            wind.air_density_kgpm3,
            fin(wind.air_density_kgpm3) && wind.air_density_kgpm3 > 0.0,
            "finite, > 0",
        )?;
        check(
            "vehicle.top_area_m2",
            vehicle.top_area_m2,
            fin(vehicle.top_area_m2) && vehicle.top_area_m2 >= 0.0,
            "finite, >= 0",
        )?;
        check(
            "vehicle.reference_height_m",
            vehicle.reference_height_m,
            fin(vehicle.reference_height_m),
            "finite",
        )?;
        check(
            "wind.mean_speed_mps",
            wind.mean_speed_mps,
            fin(wind.mean_speed_mps),
            "finite",
        )?;
        check(
            "wind.alpha0_deg",
            wind.alpha0_deg,
            fin(wind.alpha0_deg),
            "finite",
        )?;
        check(
            "wind.transition_length_spans",
            wind.transition_length_spans,
            fin(wind.transition_length_spans) && wind.transition_length_spans >= 0.0,
            "finite, >= 0",
        )?;
        check(
            "guideway.span_length_m",
            span_length_m,
            fin(span_length_m) && span_length_m > 0.0,
            "finite, > 0",
        )?;
        Ok(Self {
            enabled: wind.enabled,
            half_rho_a: 0.5 * wind.air_density_kgpm3 * vehicle.top_area_m2,
            height_m: vehicle.reference_height_m,
            mean_speed_mps: wind.mean_speed_mps,
            alpha0_deg: wind.alpha0_deg,
            transition_length_m: wind.transition_length_spans * span_length_m,
            lift: CoefficientCurve::from_table("wind.lift", &wind.lift)?,
            moment: CoefficientCurve::from_table("wind.moment", &wind.moment)?,
        })
    }

    /// The transition length L_w [m].
    pub fn transition_length_m(&self) -> f64 {
        self.transition_length_m
    }

    /// C_y(α) with α = α0 + θ_v (Eq. 27).
    pub fn lift_coefficient(&self, pitch_rad: f64) -> f64 {
        self.lift.eval(self.alpha0_deg + pitch_rad.to_degrees())
    }

    /// C_M(α) with α = α0 + θ_v (Eq. 27).
    pub fn moment_coefficient(&self, pitch_rad: f64) -> f64 {
        self.moment.eval(self.alpha0_deg + pitch_rad.to_degrees())
    }

    /// F_y and M_z (Eq. 26) for car speed v, distance travelled `distance_m` = v t (Eq. 29),
    /// turbulence `w_mps` at the car, and pitch θ_v [rad] (α = α0 + θ_v):
    /// U_r = φ(vt/L_w)·(v + U + w), F_y = ½ρA U_r² C_y(α), M_z = ½ρA h_v U_r² C_M(α).
    /// Zero when the wind is disabled. Non-finite input gives non-finite output (so the
    /// plant's divergence check sees it), never a panic. O(log Q), no allocation.
    pub fn forces(
        &self,
        speed_mps: f64,
        distance_m: f64,
        w_mps: f64,
        pitch_rad: f64,
    ) -> AeroForces {
        if !self.enabled {
            return AeroForces::default();
        }
        self.forces_at_relative_speed(
            self.relative_speed_mps(speed_mps, distance_m, w_mps),
            pitch_rad,
        )
    }

    /// Whether the wind acts at all (`wind.enabled`).
    pub fn is_enabled(&self) -> bool {
        self.enabled
    }

    /// U_r = φ(vt/L_w)·(v + U + w) (Eqs. 26, 29): the part of [`Aerodynamics::forces`] that does
    /// not depend on the pitch, so it can be sampled along the car's path ahead of time.
    #[inline]
    pub fn relative_speed_mps(&self, speed_mps: f64, distance_m: f64, w_mps: f64) -> f64 {
        transition_factor(distance_m, self.transition_length_m)
            * (speed_mps + self.mean_speed_mps + w_mps)
    }

    /// F_y, M_z for a relative speed U_r from [`Aerodynamics::relative_speed_mps`] and pitch
    /// θ_v; `forces(v, vt, w, θ)` is exactly `forces_at_relative_speed(relative_speed_mps(v,
    /// vt, w), θ)` when the wind is enabled.
    #[inline]
    pub fn forces_at_relative_speed(&self, u_r_mps: f64, pitch_rad: f64) -> AeroForces {
        let q = self.half_rho_a * u_r_mps * u_r_mps;
        AeroForces {
            lift_n: q * self.lift_coefficient(pitch_rad),
            moment_nm: q * self.height_m * self.moment_coefficient(pitch_rad),
        }
    }
}
