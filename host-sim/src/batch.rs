//! Many in-process runs in parallel (sweeps, the reproduction report): a job queue over
//! `--jobs` worker threads, each run lockstep through the `inproc` link, with a progress bar.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::Result;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use maglev_plant::Metrics;
use maglev_shared::config::Scenario;

use crate::runner::{LinkSpec, RunOptions, run_scenario};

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
    pub error: Option<String>,
    /// Time of the first tick on which the controller's safety logic acted (a fault bit, hold
    /// or ramp in its command), if any [s].
    pub safety_trip_s: Option<f64>,
    /// Selected time histories `(name, t, values)`, when asked for.
    pub histories: Vec<(String, Vec<f64>, Vec<f64>)>,
}

/// Run one scenario in process; `keep` names recording columns to keep as time histories.
pub fn run_point(s: &Scenario, keep: &[&str]) -> Result<PointResult> {
    let start = Instant::now();
    let opts = RunOptions::new(LinkSpec::Inproc);
    let r = run_scenario(s, &opts)?;
    let fault_bits = maglev_shared::status::command::ANY_FAULT
        | maglev_shared::status::command::HOLDING
        | maglev_shared::status::command::SAFE_RAMP;
    let safety_trip_s = r
        .records
        .iter()
        .position(|t| t.command.status & fault_bits != 0)
        .map(|i| i as f64 * s.sim.control_period_s);
    let rec = r.plant.recording();
    let metrics = rec.metrics();
    let t = rec.column("t_s").map(|c| c.to_vec()).unwrap_or_default();
    let histories = keep
        .iter()
        .filter_map(|name| {
            rec.column(name)
                .map(|c| (name.to_string(), t.clone(), c.to_vec()))
        })
        .collect();
    Ok(PointResult {
        scenario: s.clone(),
        metrics,
        wall_s: start.elapsed().as_secs_f64(),
        stopped_by_event: r.stopped_by_event,
        error: r.error.clone(),
        safety_trip_s,
        histories,
    })
}

/// Run every scenario on `jobs` threads; results come back in input order. `label` heads the
/// progress bar (drawn on stderr when it is a terminal, otherwise one line per 10 %).
pub fn run_many(
    scenarios: &[Scenario],
    keep: &[&str],
    jobs: usize,
    label: &str,
) -> Vec<Result<PointResult>> {
    let n = scenarios.len();
    let jobs = jobs.clamp(1, n.max(1));
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<PointResult>>>> =
        Mutex::new((0..n).map(|_| None).collect());
    let bar = ProgressBar::with_draw_target(Some(n as u64), ProgressDrawTarget::stderr());
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix:>12} [{bar:40}] {pos}/{len} runs, {elapsed} elapsed, eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_prefix(label.to_string());
    let tty = std::io::IsTerminal::is_terminal(&std::io::stderr());
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= n {
                        break;
                    }
                    let r = run_point(&scenarios[i], keep);
                    if let Ok(mut v) = results.lock() {
                        v[i] = Some(r);
                    }
                    let d = done.fetch_add(1, Ordering::Relaxed) + 1;
                    bar.inc(1);
                    if !tty && (d * 10 / n.max(1) != (d - 1) * 10 / n.max(1) || d == n) {
                        eprintln!("{label}: {d}/{n} runs");
                    }
                }
            });
        }
    });
    bar.finish_and_clear();
    results
        .into_inner()
        .unwrap_or_default()
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err(anyhow::anyhow!("run did not complete"))))
        .collect()
}

/// The default number of worker threads: the machine's cores.
pub fn default_jobs() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}
