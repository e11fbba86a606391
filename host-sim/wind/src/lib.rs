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
#[derive(Debug, thiserror::Error)]
pub enum WindError {
    /// A parameter is unusable.
    #[error("wind: {0}")]
    Invalid(String),
}
