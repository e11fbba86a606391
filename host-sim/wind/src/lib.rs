//! # maglev-wind
//!
//! The oncoming turbulent wind w_j(t) at N_s points along the guideway (Eqs. 23–25, Section 3,
//! Section 6.4) and the quasi-steady lift and pitching moment on the car (Eqs. 26–29,
//! Sections 3.1–3.3).
//!
//! - [`spectrum`]: Eq. 24 as a density per Hz (NOTES #18), the coherence and the factor G of
//!   Eq. 25 (exactly the Cholesky factor of the exponential coherence matrix; NOTES #17).
//! - [`field`]: [`WindField::generate`] (FFT form) and [`field::direct_sum`] (the literal double
//!   sum of Eq. 23, the reference), and the O(1) bilinear lookup [`WindField::at`].
//! - [`aero`]: [`Aerodynamics::forces`] (Eqs. 26, 27, 29).
//! - [`analysis`]: periodograms and band averages to check a field against its targets.
pub mod aero;
pub mod analysis;
pub mod field;
pub mod memo;
pub mod spectrum;

pub use aero::{AeroForces, Aerodynamics, CoefficientCurve, transition_factor};
pub use field::WindField;
pub use spectrum::WindSpectrum;

/// Errors building a wind field or the aerodynamics; the message names the config field.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum WindError {
    /// A parameter is outside what generation accepts.
    #[error("wind: `{field}` = {value} is invalid: allowed {allowed}")]
    Value {
        /// Its TOML path.
        field: String,
        /// Its value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
    /// One period of the turbulence would hold too many samples.
    #[error(
        "wind: wind.frequency_step_hz × wind.time_step_s = {product:e} gives {samples:e} samples \
         per period (limit {limit}); increase one of them"
    )]
    PeriodTooLong {
        /// Δf·Δt.
        product: f64,
        /// Samples per period, 1/(Δf·Δt).
        samples: f64,
        /// The limit.
        limit: usize,
    },
    /// The stored field would hold too many values.
    #[error(
        "wind: wind field too large: {points} points × {samples} samples, {frequencies} \
         frequencies (limit {limit} values); reduce wind.points, wind.frequencies or the duration"
    )]
    FieldTooLarge {
        /// Points along the guideway.
        points: usize,
        /// Stored samples per point.
        samples: usize,
        /// Frequencies.
        frequencies: usize,
        /// The limit.
        limit: usize,
    },
    /// A coefficient table has too few breakpoints or not one value per breakpoint.
    #[error(
        "wind: `{field}`: {breakpoints} breakpoints (alpha_deg) and {values} values; need at \
         least 2 and as many values as breakpoints"
    )]
    TableShape {
        /// The table's TOML path.
        field: String,
        /// Breakpoints given.
        breakpoints: usize,
        /// Values given.
        values: usize,
    },
    /// A breakpoint is not finite or not above the one before.
    #[error(
        "wind: `{field}.alpha_deg[{index}]` = {value} is invalid: breakpoints must be finite and \
         strictly increasing"
    )]
    Breakpoint {
        /// The table's TOML path.
        field: String,
        /// Which breakpoint.
        index: usize,
        /// Its value [°].
        value: f64,
    },
    /// A coefficient is not finite.
    #[error("wind: `{field}.value[{index}]` = {value} is invalid: must be finite")]
    TableValue {
        /// The table's TOML path.
        field: String,
        /// Which value.
        index: usize,
        /// The value.
        value: f64,
    },
}
