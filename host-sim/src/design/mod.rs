//! The gap-holding law's design (`host-sim design`, issue 10): a discrete-time LQR on one rigid
//! mode (heave or pitch, normalised to a commanded modal acceleration), its closed-loop poles
//! and margins, and the plain numbers the firmware receives (`controller.gap.gains`).
//!
//! # Design model (per tick T, the firmware's own discretisation)
//! State x = (q, e, v, a[, u⁻]): q = ∫e (the firmware's rectangle sum q⁺ = q + T e), e the
//! projected gap error, v the absolute modal velocity, a the modal acceleration the magnets
//! produce, u⁻ the previous command (present when `delay_ticks` = 1). With the exact flux loop
//! of `maglev_firmware::gap_law`, Γ0 γ̇ = Γ0 (γ_ref − γ_n)/τ_c holds over each tick, so γ (and,
//! linearised, a) moves linearly within a tick: a⁺ = p a + (1 − p) w, p = 1 − T/τ_c, and
//! v⁺ = v + T a + T²/2·(1−p)(w − a)/T, e⁺ = e + T v + T² a/2 + T²(1−p)(w − a)/6, with w the
//! command acting in this tick (u, or u⁻ with one tick of transport delay). The rail is the
//! disturbance (e = z − rail); with it at rest e and the absolute position coincide, so the
//! gain on e is the spring to the rail and the gain on v the skyhook damper.
//!
//! # Weights (stated, per unit gap error)
//! ω_g = 2π f_g (gap bandwidth), ω_i = 2π f_i:
//! J = Σ (ω_i q)² + e² + w_v (v/ω_g)² + w_a (a/ω_g²)² + w_u w_a (u/ω_g²)²:
//! a gap error of 1 costs as much as an acceleration of ω_g² (ride comfort, `comfort_weight`).
//! The Riccati equation is solved by the structured doubling algorithm ([`lqr::dare`]).

pub mod lqr;
pub mod margins;
pub mod tracking;

use maglev_scenario::VehicleDerived;
use maglev_scenario::{Scenario, ValidScenario};
use nalgebra::{DMatrix, DVector};

pub use lqr::{Lqr, dare};
pub use margins::{Margins, margins};
pub use tracking::{TrackingLoop, TrackingPeak};

/// Typed design failures.
#[derive(Debug, thiserror::Error)]
pub enum DesignError {
    /// The Riccati iteration did not converge (the weights or the model are degenerate).
    #[error("the discrete Riccati equation did not converge ({0} doublings)")]
    NoConvergence(usize),
    /// A matrix to be inverted was singular.
    #[error("singular matrix in the Riccati iteration")]
    Singular,
    /// `delay_ticks` beyond what the firmware implements.
    #[error("controller.gap.delay_ticks = {0}: the firmware implements 0 or 1")]
    Delay(u32),
    /// The designed gains break the field's declared range.
    #[error(transparent)]
    Gains(#[from] maglev_scenario::ConfigError),
}

/// The discrete model of one normalised rigid mode (module docs).
#[derive(Clone, Debug)]
pub struct ModeModel {
    /// State transition A.
    pub a: DMatrix<f64>,
    /// Input B.
    pub b: DVector<f64>,
    /// Control period T [s].
    pub period_s: f64,
}

impl ModeModel {
    /// The model for period `period_s`, flux time constant `tau_s` and `delay_ticks` (0 or 1).
    pub fn new(period_s: f64, tau_s: f64, delay_ticks: u32) -> Result<Self, DesignError> {
        let t = period_s;
        let c = t / tau_s; // 1 − p
        let n = match delay_ticks {
            0 => 4,
            1 => 5,
            d => return Err(DesignError::Delay(d)),
        };
        // [q, e, v, a] driven by w:
        #[rustfmt::skip]
        let chain = [
            [1.0, t, 0.0, 0.0],
            [0.0, 1.0, t, t * t / 2.0 - t * t * c / 6.0],
            [0.0, 0.0, 1.0, t - t * c / 2.0],
            [0.0, 0.0, 0.0, 1.0 - c],
        ];
        let w_in = [0.0, t * t * c / 6.0, t * c / 2.0, c];
        let mut a = DMatrix::zeros(n, n);
        let mut b = DVector::zeros(n);
        for i in 0..4 {
            for j in 0..4 {
                a[(i, j)] = chain[i][j];
            }
        }
        if n == 5 {
            for i in 0..4 {
                a[(i, 4)] = w_in[i];
            }
            b[4] = 1.0;
        } else {
            for i in 0..4 {
                b[i] = w_in[i];
            }
        }
        Ok(Self { a, b, period_s })
    }
}

/// The design's result for one scenario.
#[derive(Clone, Debug)]
pub struct Design {
    /// The model it was designed on.
    pub model: ModeModel,
    /// The LQR solution.
    pub lqr: Lqr,
    /// Gains in the firmware's order (k_int, k_gap, k_vel, k_acc, k_prev).
    pub gains: [f64; 5],
    /// Loop margins at the plant input.
    pub margins: Margins,
    /// Weights Q (diagonal) and R used.
    pub q_diag: Vec<f64>,
    /// R.
    pub r: f64,
}

/// Design the gap law for scenario `s` (module docs).
pub fn design(s: &Scenario) -> Result<Design, DesignError> {
    let g = &s.controller.gap;
    let model = ModeModel::new(s.sim.control_period_s, g.flux_tau_s, g.delay_ticks)?;
    let wg = 2.0 * core::f64::consts::PI * g.bandwidth_hz;
    let wi = 2.0 * core::f64::consts::PI * g.integral_hz;
    let mut q_diag = vec![
        wi * wi,
        1.0,
        g.skyhook_weight / (wg * wg),
        g.comfort_weight / wg.powi(4),
    ];
    if g.delay_ticks == 1 {
        q_diag.push(0.0);
    }
    let r = g.control_weight * g.comfort_weight / wg.powi(4);
    let q = DMatrix::from_diagonal(&DVector::from_vec(q_diag.clone()));
    let lqr = dare(&model.a, &model.b, &q, r)?;
    let k = &lqr.gain;
    let gains = [k[0], k[1], k[2], k[3], if k.len() > 4 { k[4] } else { 0.0 }];
    let margins = margins(&model, k);
    Ok(Design {
        model,
        lqr,
        gains,
        margins,
        q_diag,
        r,
    })
}

/// The scenario with `controller.gap.gains` filled from its design when not given (the run
/// path's hook: every host-side `maglev_scenario::controller_params` then sees the designed
/// gains).
pub fn with_designed_gains(s: ValidScenario) -> Result<ValidScenario, DesignError> {
    if s.controller.gap.gains.is_some() {
        return Ok(s);
    }
    let gains = design(&s)?.gains;
    Ok(s.with_gap_gains(gains)?)
}

/// The rail → car tracking loop of design `d` for scenario `s` ([`tracking`]): with the
/// scenario's estimator (`measured`: the complementary filter at `estimator_bandwidth_hz`;
/// `ideal`: the true velocity, the design model's assumption).
pub fn tracking_loop(s: &Scenario, d: &Design) -> TrackingLoop {
    let c = &s.controller;
    let est = match c.estimator {
        maglev_scenario::EstimatorForm::Measured => Some(c.estimator_bandwidth_hz),
        _ => None,
    };
    TrackingLoop::new(d, c.gap.flux_tau_s, c.gap.delay_ticks, est)
}

/// The modal masses the gains act through: heave M0 [kg], pitch I_vT [kg·m²].
pub fn modal_masses(s: &Scenario) -> (f64, f64) {
    let d = VehicleDerived::from_scenario(s);
    (d.total_mass_kg, d.pitch_inertia_kgm2)
}

/// Closed-loop response of the design model to a unit step of the rail (gap error e = z − 1 at
/// t = 0 with the car at rest): the gap error per tick, `ticks` long. Independent of the
/// firmware; the tests compare the firmware's law against it.
pub fn rail_step_response(d: &Design, ticks: usize) -> Vec<f64> {
    let n = d.model.a.nrows();
    let mut x = DVector::zeros(n);
    x[1] = -1.0; // the rail rose by 1: e = z − r = −1
    let mut out = Vec::with_capacity(ticks);
    for _ in 0..ticks {
        out.push(x[1]);
        let u = -(d.lqr.gain.transpose() * &x)[0];
        x = &d.model.a * &x + &d.model.b * u;
    }
    out
}

#[cfg(test)]
mod tests;
