//! Events: what happened during a run, with its tick and magnet.

/// What happened (each [`Event`] also carries its tick and magnet).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// The gap of a magnet reached h ≤ 0 (assumption 2 of Section 2 violated).
    Contact,
    /// The gap of a magnet left `[sim.gap_band_min_m, sim.gap_band_max_m]`.
    GapBand,
    /// The corrector iteration of Section 4 did not reach `sim.tolerance` in
    /// `sim.max_iterations` (first step of a run of such steps; the plant goes on).
    NotConverged,
    /// The state became NaN or infinite; the run stops.
    NonFinite,
    /// A command carried a non-finite voltage or force; the previous value was held.
    BadCommand,
}

/// One event.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Event {
    /// Tick at whose end it was detected (t = tick · control period).
    pub tick: u32,
    /// Time [s].
    pub t_s: f64,
    /// What happened.
    pub kind: EventKind,
    /// Magnet index k (0-based, nose first as in `vehicle.magnet_positions_m`), if any.
    pub magnet: Option<u32>,
    /// The offending value: the gap [m] for contact/gap band, the residual for non-convergence.
    pub value: f64,
}
