//! Many in-process runs in parallel (sweeps, the reproduction report): a job queue over
//! `--jobs` worker threads, each run lockstep through the `inproc` link, with a progress bar.
//! A run keeps in memory only the channels asked for (no per-tick records), so a batch's memory
//! does not grow with the runs' length unless histories are requested. A stop flag ends the
//! queue: finished points are kept, points not started are reported as not run.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use maglev_plant::{Channel, Metrics, Retention};
use maglev_scenario::{Scenario, ValidScenario};

use crate::progress::Progress;
use crate::runner::{DiscardSink, LinkSpec, RunError, RunOptions, StartError, run_scenario_into};

/// What one batch run keeps.
#[derive(Clone, Debug)]
pub struct PointResult {
    /// The scenario that ran.
    pub scenario: Scenario,
    /// Its figures.
    pub metrics: Metrics,
    /// Wall time [s].
    pub wall_s: f64,
    /// The run stopped early on a stopping event (contact, non-finite state).
    pub stopped_by_event: bool,
    /// Set when the run failed (the metrics cover what was recorded).
    pub error: Option<RunError>,
    /// Time of the first tick whose command was a safety trip (`status::command::TRIP`: a
    /// data fault or the safe ramp, not a bridged hold), if any [s].
    pub safety_trip_s: Option<f64>,
    /// Selected time histories `(name, t, values)`, when asked for.
    pub histories: Vec<(String, Vec<f64>, Vec<f64>)>,
    /// The run was stopped by the batch's stop flag before its end.
    pub interrupted: bool,
}

impl PointResult {
    /// The kept history of one channel: `(t, values)`.
    pub fn history(&self, c: Channel) -> Option<(&[f64], &[f64])> {
        let name = c.csv_name();
        self.histories
            .iter()
            .find(|h| h.0 == name)
            .map(|h| (h.1.as_slice(), h.2.as_slice()))
    }
}

/// The result of a batch point the stop flag kept from starting.
#[derive(Debug, thiserror::Error)]
#[error("run did not complete (stopped before it started)")]
pub struct NotRun;

/// Why a batch point has no [`PointResult`] (a run that started and failed has one, with its
/// [`PointResult::error`]).
#[derive(Debug, thiserror::Error)]
pub enum PointError {
    /// The stop flag kept it from starting.
    #[error(transparent)]
    NotRun(#[from] NotRun),
    /// Its scenario could not be built (campaign cases are built from text as they run; the
    /// error with its causes).
    #[error("{}", crate::error_chain(.0))]
    Scenario(crate::scenario::LoadError),
    /// It could not start: its plant or link.
    #[error(transparent)]
    Start(#[from] StartError),
}

/// Run one scenario in process; `keep` names recording columns (CSV names, e.g. `gap1_m`) to
/// keep as time histories.
pub fn run_point(s: &ValidScenario, keep: &[&str]) -> Result<PointResult, PointError> {
    run_point_keeping(s, &kept_channels(s, keep), None)
}

/// Run one scenario in process keeping the histories of `keep`; `stop` ends it early.
pub fn run_point_keeping(
    s: &ValidScenario,
    keep: &[Channel],
    stop: Option<&Arc<AtomicBool>>,
) -> Result<PointResult, PointError> {
    let start = Instant::now();
    let mut opts = RunOptions::new(LinkSpec::Inproc);
    opts.stop = stop.cloned();
    let mut retained = keep.to_vec();
    if !keep.is_empty() {
        retained.push(Channel::Time);
    }
    let r = run_scenario_into(s, &opts, Retention::Channels(retained), &mut DiscardSink)?;
    let rec = r.plant.recording();
    let t = rec
        .channel(Channel::Time)
        .map(|c| c.to_vec())
        .unwrap_or_default();
    let histories = keep
        .iter()
        .filter_map(|c| {
            rec.channel(*c)
                .map(|v| (c.csv_name(), t.clone(), v.to_vec()))
        })
        .collect();
    Ok(PointResult {
        scenario: s.scenario().clone(),
        metrics: rec.metrics(),
        wall_s: start.elapsed().as_secs_f64(),
        stopped_by_event: r.stopped_by_event,
        error: r.error.clone(),
        safety_trip_s: r
            .safety_trip_tick
            .map(|i| i as f64 * s.sim.control_period_s),
        histories,
        interrupted: r.interrupted,
    })
}

/// Run every scenario on `jobs` threads; results come back in input order. `label` heads the
/// progress bar (drawn on stderr when it is a terminal, otherwise one line per 10 %).
pub fn run_many(
    scenarios: &[ValidScenario],
    keep: &[&str],
    jobs: usize,
    label: &str,
) -> Vec<Result<PointResult, PointError>> {
    run_queue(
        scenarios,
        jobs,
        label,
        None,
        &|s| run_point(s, keep),
        &mut |_, _| {},
    )
}

/// [`run_many`] with a stop flag (`reproduce`'s SIGINT): runs in progress stop after their
/// current tick and come back with [`PointResult::interrupted`]; runs not started are `Err`.
pub fn run_many_until(
    scenarios: &[ValidScenario],
    keep: &[&str],
    jobs: usize,
    label: &str,
    stop: &Arc<AtomicBool>,
) -> Vec<Result<PointResult, PointError>> {
    let run = |s: &ValidScenario| {
        let channels = kept_channels(s, keep);
        run_point_keeping(s, &channels, Some(stop))
    };
    run_queue(scenarios, jobs, label, Some(stop), &run, &mut |_, _| {})
}

/// The recording channels of `s` named in `keep` (CSV names, e.g. `gap1_m`).
fn kept_channels(s: &ValidScenario, keep: &[&str]) -> Vec<Channel> {
    Channel::layout(s.magnet_count(), s.guideway.spans as usize)
        .into_iter()
        .filter(|c| keep.contains(&c.csv_name().as_str()))
        .collect()
}

/// [`run_many`] without histories, with a stop flag (runs in progress stop after their
/// current tick and come back with [`PointResult::interrupted`]; runs not started are `Err`),
/// calling `done(i, result)` as each point finishes, in completion order.
pub fn run_many_with(
    scenarios: &[ValidScenario],
    jobs: usize,
    label: &str,
    stop: &Arc<AtomicBool>,
    done: &mut (dyn FnMut(usize, &Result<PointResult, PointError>) + Send),
) -> Vec<Result<PointResult, PointError>> {
    let run = |s: &ValidScenario| run_point_keeping(s, &[], Some(stop));
    run_queue(scenarios, jobs, label, Some(stop), &run, done)
}

fn run_queue(
    scenarios: &[ValidScenario],
    jobs: usize,
    label: &str,
    stop: Option<&Arc<AtomicBool>>,
    run: &(dyn Fn(&ValidScenario) -> Result<PointResult, PointError> + Sync),
    done: &mut (dyn FnMut(usize, &Result<PointResult, PointError>) + Send),
) -> Vec<Result<PointResult, PointError>> {
    let n = scenarios.len();
    let jobs = jobs.clamp(1, n.max(1));
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<PointResult, PointError>>>> =
        Mutex::new((0..n).map(|_| None).collect());
    let done = Mutex::new(done);
    let progress = Progress::new(label, "runs", n);
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                while !stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= n {
                        break;
                    }
                    let r = run(&scenarios[i]);
                    if let Ok(mut d) = done.lock() {
                        (*d)(i, &r);
                    }
                    if let Ok(mut v) = results.lock() {
                        v[i] = Some(r);
                    }
                    progress.inc();
                }
            });
        }
    });
    progress.finish();
    results
        .into_inner()
        .unwrap_or_default()
        .into_iter()
        .map(|r| r.unwrap_or(Err(PointError::NotRun(NotRun))))
        .collect()
}

/// The default number of worker threads: the machine's cores.
pub fn default_jobs() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}
