//! `summary.json` of a sweep.

use crate::output::Status;

/// `summary.json` of a sweep (written last).
#[derive(Debug, serde::Serialize)]
pub struct SweepSummary {
    /// `ok` (every point ran without error), `failed` (some points failed) or `interrupted`.
    pub status: Status,
    /// Scenario name.
    pub scenario: String,
    /// Speeds planned.
    pub points_planned: u64,
    /// Points in sweep.csv.
    pub points_done: u64,
    /// Points whose row carries an error.
    pub points_failed: u64,
    /// Points taken over from an earlier sweep.csv (`--resume`).
    pub points_resumed: u64,
    /// Wall time of this invocation [s].
    pub wall_s: f64,
}
