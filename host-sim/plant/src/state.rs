//! The plant's state as plain data: the car, the coils, the spans, and what the last step did.

use maglev_wind::AeroForces;

use crate::recording::Event;
use crate::span::SpanState;

/// Rigid-body state of the car at its midpoint (Eq. 1).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CarState {
    /// u_v: vertical displacement from equilibrium, positive up [m].
    pub u_m: f64,
    /// du_v/dt [m/s].
    pub du_mps: f64,
    /// d²u_v/dt² [m/s²].
    pub ddu_mps2: f64,
    /// θ_v: pitch, nose up [rad].
    pub theta_rad: f64,
    /// dθ_v/dt [rad/s].
    pub dtheta_radps: f64,
    /// d²θ_v/dt² [rad/s²].
    pub ddtheta_radps2: f64,
}

/// The plant's state (plain data): everything needed to continue the run.
#[derive(Clone, Debug, Default)]
pub struct PlantState {
    /// Control ticks completed (state time = tick · control period + substep time).
    pub tick: u32,
    /// Time [s].
    pub t_s: f64,
    /// The car.
    pub car: CarState,
    /// γ_k = i_k/h_k of each coil [A/m] (Eq. 4).
    pub gamma_apm: Vec<f64>,
    /// Paper loop: ∫ e_k dt of each PID [A·s/m] (Eq. 5).
    pub pid_integral: Vec<f64>,
    /// Gap h_k now [m] (Eq. 2).
    pub gap_m: Vec<f64>,
    /// G_k now [N] (Eq. 2).
    pub force_n: Vec<f64>,
    /// Coil voltage in effect now [V].
    pub voltage_v: Vec<f64>,
    /// Sampled loop: voltages held for the next control period [V].
    pub held_voltage_v: Vec<f64>,
    /// Sampled loop: LQR force held for the next control period [N].
    pub held_lqr_n: f64,
    /// LQR force in effect now [N].
    pub lqr_force_n: f64,
    /// F_y, M_z now (Eq. 26).
    pub aero: AeroForces,
    /// Modal state of every span (Eq. 20). Of a span the car has left, the odd modes advance in
    /// the plant's free bank (`span::FreeBank`, stale here meanwhile) and the even modes (they
    /// vanish at mid-span, so no recorded figure needs them) lag `even_lag_steps[j]` free steps
    /// behind; [`crate::Plant::catch_up_spans`] (called when the run ends) brings both level.
    pub spans: Vec<SpanState>,
    /// Free steps the even modes of each span have not taken yet (see `spans`).
    pub even_lag_steps: Vec<u32>,
    /// Whether a span has ever been loaded (untouched spans are exactly at rest).
    pub span_touched: Vec<bool>,
    /// Corrector iterations of the last plant step.
    pub last_iterations: u32,
    /// Relative RMS unbalanced force of the last plant step.
    pub last_residual: f64,
    /// The run was stopped by an event.
    pub stopped: bool,
    pub(crate) in_contact: Vec<bool>,
    pub(crate) out_of_band: Vec<bool>,
    pub(crate) not_converged_run: bool,
}

/// What one call of [`crate::Plant::advance`] did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepReport {
    /// The tick now reached.
    pub tick: u32,
    /// Largest number of corrector iterations among the plant sub-steps.
    pub iterations: u32,
    /// Largest final residual among the sub-steps.
    pub residual: f64,
    /// Events since the previous report (this period's, and bad commands given to `apply`).
    pub events: Vec<Event>,
    /// The run must stop (an event configured to stop, or a non-finite state).
    pub stop: bool,
    /// The run reached t_end (or stopped): do not call `advance` again.
    pub finished: bool,
}
