//! # maglev-plant: the paper's maglev vehicle / guideway model (Sections 2–4, 6)
//!
//! The plant is plain data ([`PlantState`]) plus an integrator that owns only workspace.
//! The runner calls, once per control period: [`Plant::sense`] → (controller) →
//! [`Plant::apply`] → [`Plant::advance`].
//!
//! | file | one idea |
//! |---|---|
//! | [`state`] | the state as plain data: car, coils, spans, last step |
//! | `params` | the constants of one run, derived once from the scenario |
//! | `geometry` | where the magnets are: approach, spans, entry (NOTES #21) |
//! | `car` | the car (Eq. 1): predictor and Newmark step |
//! | `coils` | magnets and coils (Eqs. 2–4), trapezoidal, zero-order-hold voltage |
//! | [`span`] | one span in sine modes (Eqs. 18–22), exact or Newmark modal maps; the free bank of the spans the car has left |
//! | [`irregularity`] | the track irregularity r(x) (Eq. 30) |
//! | `wind_path` | the wind's relative speed sampled ahead along the car's path (Eqs. 23–29) |
//! | `iteration` | one plant step: predictor → corrector → equilibrium check (Section 4) |
//! | `loop_closure` | the seam: held command (sampled loop) or the paper's law |
//! | `paper_loop` | the paper's continuous-time law (Eqs. 5, 6, 14, 15), a second control law |
//! | `plant` | [`Plant`]: build, sense, apply, advance, events |
//! | `row` | one recording row per tick |
//! | [`recording`] | the recording, events and metrics |
//!
//! * **Car** (Eq. 1): rigid 2D body, vertical u_v and pitch θ_v, M0 = m_v l + K m_w, I_vT per
//!   NOTES #3; levitation forces G_k = κ0 γ_k², γ_k = i_k/h_k (Eqs. 2–3); aerodynamic F_y, M_z
//!   (Eq. 26, via `maglev_wind`) evaluated inside the iteration so they follow θ_v (Section 3.2);
//!   the LQR actuator force g (Eq. 14).
//! * **Coils** (Eq. 4): Γ0 dγ_k/dt + R0 γ_k h_k = V_k, Γ0 = 2κ0.
//! * **Gap** (Eq. 2): h_k = h0 + u_v + d_k θ_v − u_j(x_k) + r(x_k).
//! * **Guideway** (Eqs. 18–22): N simply supported spans in sine modes ([`span`]); each magnet
//!   loads the span it is on with G_k (or the paper's G_k + F_y/K + M_z/d_k, NOTES #11).
//! * **Entry** (NOTES #21): the nose reaches span 1 (at x = `approach_length_m`) at
//!   t = approach/v; before that every magnet is on rigid ground, so the run starts in the exact
//!   static equilibrium (γ_k = γ0, V_k = R0 γ0 h_k, u_v = θ_v = 0).
//! * **Integration** (Section 4): each plant step is one Newmark constant-average-acceleration
//!   step of the car, one trapezoidal step of the coils (the same rule for first-order
//!   equations) and, per mode, the exact solution of the modal equation for a load linear over
//!   the step (NOTES #20; Newmark per mode is selectable, [`span::ModalScheme`]). The end state
//!   is found by predictor → corrector → equilibrium check, repeated until the relative RMS
//!   unbalanced force is ≤ `sim.tolerance`. Only spans under the car take part in the
//!   iteration; the others evolve freely by their exact step map.
//! * **Loop forms**: `sampled` holds the command's voltages and LQR force over the control
//!   period (zero-order hold, as on the rig); `paper` evaluates the paper's continuous-time law
//!   (`paper_loop`) at the end of every plant step (implicitly), so [`Plant::apply`] is
//!   ignored. No voltage or force limits apply in that form.
mod car;
mod coils;
mod geometry;
pub mod irregularity;
mod iteration;
mod loop_closure;
mod paper_loop;
mod params;
mod plant;
pub mod plant_error;
pub mod recording;
mod row;
pub mod sensors;
pub mod span;
pub mod state;
mod wind_path;

pub use irregularity::Irregularity;
pub use plant::Plant;
pub use recording::{Channel, Columns, Event, EventKind, Metrics, Recording, Retention};
pub use span::{ModalScheme, SpanModel, SpanState};
pub use state::{CarState, PlantState, StepReport};

/// Modes above this frequency are left out of the "≤ 100 Hz" mid-span acceleration (NOTES #20).
pub const LOW_MODE_LIMIT_HZ: f64 = 100.0;

/// Errors building or stepping the plant.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    /// The scenario cannot be simulated.
    #[error("plant: {0}")]
    Invalid(#[from] Unusable),
    /// The scenario failed validation ([`Plant::from_scenario`]).
    #[error("plant: {0}")]
    Config(#[from] maglev_scenario::ConfigError),
    /// The wind field or the aerodynamics could not be built.
    #[error("plant: {0}")]
    Wind(#[from] maglev_wind::WindError),
    /// `advance` was called after the run finished or stopped.
    #[error("plant: the run is over (finished at t_end or stopped by an event) at tick {0}")]
    Finished(u32),
}

/// What makes numbers unusable to the plant (beyond the scenario's validation, or given
/// directly to a model's constructor).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Unusable {
    /// K outside 1..=MAX_MAGNETS.
    #[error("vehicle.magnet_positions_m: {0} magnets (1..={max})", max = maglev_shared::MAX_MAGNETS)]
    MagnetCount(usize),
    /// Eq. 18 as printed divides by d_k.
    #[error(
        "guideway.load_form = \"paper\" divides M_z by d_k (Eq. 18): no magnet may sit at d_k = 0"
    )]
    PaperLoadAtZero,
    /// The span model's constants are not positive and finite.
    #[error(
        "span model: L = {length_m}, EI = {flexural_rigidity_nm2}, m = {mass_per_m_kgpm}, \
         c = {damping_nspm2}, modes = {modes}, h = {step_s} must be positive and finite"
    )]
    SpanModel {
        /// L [m].
        length_m: f64,
        /// EI [N·m²].
        flexural_rigidity_nm2: f64,
        /// m [kg/m].
        mass_per_m_kgpm: f64,
        /// c [N·s/m²].
        damping_nspm2: f64,
        /// Modes.
        modes: usize,
        /// Step h [s].
        step_s: f64,
    },
    /// The irregularity's band or extent is empty.
    #[error(
        "irregularity: frequencies = {frequencies}, omega range [{omega_min_radpm}, \
         {omega_max_radpm}], extent {extent_m} m unusable"
    )]
    IrregularityBand {
        /// Spatial frequencies.
        frequencies: usize,
        /// Ω_min [rad/m].
        omega_min_radpm: f64,
        /// Ω_max [rad/m].
        omega_max_radpm: f64,
        /// Extent of the profile [m].
        extent_m: f64,
    },
    /// The irregularity's FFT grid beyond its bound.
    #[error(
        "irregularity: the FFT grid would need {0} points; reduce irregularity.frequencies or \
         raise omega_max_radpm/omega_min_radpm"
    )]
    IrregularityGrid(usize),
}

/// Options of the plant that are not part of the scenario file.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlantOptions {
    /// Modal integration scheme (NOTES #20).
    pub modal_scheme: ModalScheme,
    /// Treat the guideway as rigid (u_j ≡ 0): for tests and comparisons.
    pub rigid_guideway: bool,
}
