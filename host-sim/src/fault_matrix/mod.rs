//! The fault matrix (`host-sim faults`, issue 12 item 6): each [`Case`] is one `[[faults]]`
//! entry and the [`Expectation`] it must meet (detected with which fault bit or counter, the
//! safe reaction, recovery within how long, no contact); [`run_matrix`] runs every case on
//! every link it applies to and checks the run against the expectation, giving one
//! [`CaseResult`] per case × link, which [`report`] writes as Markdown and JUnit XML.

pub mod cases;
pub mod expect;
pub mod observe;
pub mod report;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use maglev_plant::Retention;
use maglev_scenario::{FaultConfig, Scenario};

pub use expect::{Check, Counter, Detect, Expectation, Observed};
use observe::StatusTrace;

use crate::output::Summary;
use crate::runner::{LinkSpec, RunError, RunOptions, StartError, run_scenario_into};

/// One fault case: a fault, where it can act, and what it must do.
#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    /// Short name (`gap_dropout_m1`), unique in a matrix.
    pub name: String,
    /// What it models, one line.
    pub description: String,
    /// The fault (start tick and duration included).
    pub fault: FaultConfig,
    /// It acts on the CAN bus, so it only runs on `can-loopback`.
    pub can_only: bool,
    /// What must happen.
    pub expect: Expectation,
}

/// How a matrix is run.
#[derive(Clone, Debug)]
pub struct MatrixOptions {
    /// The links to run every case on (CAN-only cases run on `can-loopback` only).
    pub links: Vec<LinkSpec>,
    /// Path of `maglev-ctl` for the `iceoryx2` link (None: found beside this executable).
    pub controller_exe: Option<PathBuf>,
}

/// Why a case could not be checked (the report's `ERROR`).
#[derive(Clone, Debug, thiserror::Error)]
pub enum CaseError {
    /// No room left in `[[faults]]` for the case's fault.
    #[error("the scenario already has the most [[faults]] entries")]
    TooManyFaults,
    /// The scenario with the case's fault failed validation.
    #[error("the case's fault: {0}")]
    Fault(maglev_scenario::ConfigError),
    /// The run could not start (the error with its causes).
    #[error("{}", crate::error_chain(.0.as_ref()))]
    Start(Arc<StartError>),
    /// The run failed mid-way.
    #[error("run failed at tick {ticks}: {error}")]
    Run {
        /// Ticks completed.
        ticks: u64,
        /// The failure.
        error: RunError,
    },
}

/// The verdict of one case on one link.
#[derive(Clone, Debug)]
pub struct CaseResult {
    /// The case's name.
    pub case: String,
    /// Its description.
    pub description: String,
    /// The link.
    pub link: String,
    /// Each statement of the expectation, checked (empty when the run failed).
    pub checks: Vec<Check>,
    /// The run could not start or failed mid-way.
    pub error: Option<CaseError>,
    /// Wall time of the case [s].
    pub wall_s: f64,
}

impl CaseResult {
    /// The case ran and every check passed.
    pub fn passed(&self) -> bool {
        self.error.is_none() && self.checks.iter().all(|c| c.passed)
    }
}

/// Whether `case` runs on `link`.
pub fn applies(case: &Case, link: &LinkSpec) -> bool {
    !case.can_only || *link == LinkSpec::CanLoopback
}

/// Run `case` on `link` over `base` (the fault appended to its `[[faults]]`) and check it.
pub fn run_case(base: &Scenario, case: &Case, link: &LinkSpec, opts: &MatrixOptions) -> CaseResult {
    let start = Instant::now();
    let mut result = CaseResult {
        case: case.name.clone(),
        description: case.description.clone(),
        link: link.to_string(),
        checks: Vec::new(),
        error: None,
        wall_s: 0.0,
    };
    match run_and_check(base, case, link, opts) {
        Ok(checks) => result.checks = checks,
        Err(e) => result.error = Some(e),
    }
    result.wall_s = start.elapsed().as_secs_f64();
    result
}

fn run_and_check(
    base: &Scenario,
    case: &Case,
    link: &LinkSpec,
    opts: &MatrixOptions,
) -> Result<Vec<Check>, CaseError> {
    let mut scenario = base.clone();
    if scenario.faults.len() >= maglev_scenario::MAX_FAULTS {
        return Err(CaseError::TooManyFaults);
    }
    scenario.faults.push(case.fault.clone());
    // The checks read every tick's status.
    scenario.sim.record_every = 1;
    let scenario = scenario.validate().map_err(CaseError::Fault)?;
    let mut run_opts = RunOptions::new(link.clone());
    run_opts.controller_exe = opts.controller_exe.clone();
    let mut trace = StatusTrace::default();
    let r = run_scenario_into(&scenario, &run_opts, Retention::LastRow, &mut trace)
        .map_err(|e| CaseError::Start(Arc::new(e)))?;
    if let Some(error) = &r.error {
        return Err(CaseError::Run {
            ticks: r.ticks,
            error: error.clone(),
        });
    }
    let summary = Summary::new(&scenario, &r);
    let start_tick = case.fault.start_tick;
    let end_tick = case
        .fault
        .duration_ticks
        .map_or(trace.status.len() as u32, |d| start_tick.saturating_add(d));
    let observed = Observed {
        trace: &trace,
        stats: r.link_stats,
        contact: summary.metrics.contact(),
        gap_min_m: summary.metrics.gap_min_m,
        start_tick,
        end_tick,
    };
    Ok(case.expect.check(&observed))
}

/// Every case on every link it applies to, in case-major order; `progress` is told each
/// result as it is done.
pub fn run_matrix(
    base: &Scenario,
    cases: &[Case],
    opts: &MatrixOptions,
    mut progress: impl FnMut(&CaseResult),
) -> Vec<CaseResult> {
    let mut out = Vec::new();
    for case in cases {
        for link in opts.links.iter().filter(|l| applies(case, l)) {
            let r = run_case(base, case, link, opts);
            progress(&r);
            out.push(r);
        }
    }
    out
}
