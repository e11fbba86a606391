//! Outputs of a run: `summary.json`, `timeseries.csv`, `samples.mcap`, PNG plots, and the
//! one-line result.
//!
//! A run streams its rows to disk as it goes ([`stream::Streamer`]); every file is written
//! under a temporary name in a checked directory ([`outdir::OutDir`]) and renamed into place
//! when complete; [`commit_run`] renames the data files, draws the plots from bounded
//! (decimated) histories, and writes `summary.json` last: it is the commit point, and it says
//! what happened (`ok`, `failed` with the error, or `interrupted` with the ticks done).

pub mod error;
pub mod float_text;
pub mod mcap_log;
pub mod outdir;
pub mod plots;
pub mod raw_sample;
pub mod stream;
pub mod topics;

use std::path::{Path, PathBuf};

use error::WriteError;

type Result<T, E = WriteError> = std::result::Result<T, E>;
use maglev_plant::{EventKind, Metrics};
use maglev_scenario::{EstimatorForm, GuidewayLoadForm, LoopForm, ModalIntegration, Scenario};

use crate::link::LinkStats;
use crate::runner::{Lateness, Mode, RunError, RunResult};
use outdir::OutDir;
use stream::{PlotHistories, Streamed, Streamer};

/// A run or sweep that wrote complete outputs but must not exit 0.
#[derive(Debug, thiserror::Error)]
pub enum RunExit {
    /// SIGINT/SIGTERM stopped it (exit code 130).
    #[error("interrupted after {done} of {planned} {unit}; what ran is written in {dir}")]
    Interrupted {
        /// Ticks (run) or points (sweep) done.
        done: u64,
        /// Planned.
        planned: u64,
        /// `ticks` or `points`.
        unit: &'static str,
        /// The output directory.
        dir: String,
    },
    /// An outcome named by `--fail-on` happened (exit code 3).
    #[error("{reason} (outputs complete in {dir})")]
    FailOn {
        /// Which outcomes.
        reason: Failure,
        /// The output directory.
        dir: String,
    },
    /// Fault-matrix cases failed (exit code 3).
    #[error("{} fault case(s) failed: {} (outputs complete in {dir})", cases.len(), cases.join(", "))]
    CasesFailed {
        /// `case on link` of each.
        cases: Vec<String>,
        /// The output directory.
        dir: String,
    },
}

impl RunExit {
    /// The process exit code.
    pub fn exit_code(&self) -> u8 {
        match self {
            RunExit::Interrupted { .. } => 130,
            RunExit::FailOn { .. } | RunExit::CasesFailed { .. } => 3,
        }
    }
}

/// The files a run writes (what `--force` may remove).
pub const RUN_FILES: &[&str] = &[
    "summary.json",
    "timeseries.csv",
    "samples.mcap",
    "car_acceleration.png",
    "gaps.png",
    "midspan_deflection.png",
    "lateness.png",
];

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// It ran to its end (or to a stopping event it was configured to stop on) without error
    /// and without an outcome named by `--fail-on`.
    Ok,
    /// An error ended it, or an outcome named by `--fail-on` happened (see `error`).
    Failed,
    /// SIGINT/SIGTERM stopped it after `ticks` ticks; everything up to there is written.
    Interrupted,
}

/// Something a run can end with that CI may want to fail on (`--fail-on`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// A magnet touched the guideway (a contact event).
    Contact,
    /// The controller's safety logic acted (a command with a fault bit, hold or safe ramp).
    Trip,
    /// A gap left `[sim.gap_band_min_m, sim.gap_band_max_m]` (a gap-band event).
    GapBand,
    /// Realtime: a tick started more than one control period late.
    MissedTicks,
}

/// Why a run's `status` is `failed`: `summary.json`'s `error` is its text.
#[derive(Clone, Debug, thiserror::Error)]
pub enum Failure {
    /// The run itself failed (the link, the plant, the sink).
    #[error(transparent)]
    Run(#[from] RunError),
    /// It ended with outcomes `--fail-on` names.
    #[error("--fail-on: the run ended with {}", outcome_names(.0))]
    FailOn(Vec<Outcome>),
}

/// `o1, o2, …` by their command-line names.
fn outcome_names(outcomes: &[Outcome]) -> String {
    let names: Vec<String> = outcomes.iter().map(|o| outcome_name(*o)).collect();
    names.join(", ")
}

/// Serialise an optional value as its [`Display`](std::fmt::Display) text (`null` when absent):
/// how typed errors are written into JSON.
pub fn serialize_display<T: std::fmt::Display, S: serde::Serializer>(
    value: &Option<T>,
    serializer: S,
) -> Result<S::Ok, S::Error> {
    match value {
        Some(v) => serializer.collect_str(v),
        None => serializer.serialize_none(),
    }
}

/// The content of `summary.json`.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Summary {
    /// How the run ended.
    pub status: Status,
    /// The failure, when `status` is `failed` (also set for an interrupted run whose link
    /// failed while it stopped).
    #[serde(serialize_with = "serialize_display")]
    pub error: Option<Failure>,
    /// Scenario name.
    pub scenario: String,
    /// Running speed v [km/h].
    pub speed_kmh: f64,
    /// Seed of the random processes.
    pub seed: u64,
    /// The figures, events and ticks of the run (one declaration: [`Metrics`]).
    #[serde(flatten)]
    pub metrics: Metrics,
    /// Ticks of the whole run.
    pub ticks_planned: u64,
    /// The run stopped early on a stopping event.
    pub stopped_by_event: bool,
    /// What the run ended with (always recorded, whether or not `--fail-on` names it).
    pub outcomes: Vec<Outcome>,
    /// The outcomes `--fail-on` named that happened (then `status` is `failed`).
    pub failed_on: Vec<Outcome>,
    /// Time of the first command on which the controller's safety logic acted [s].
    pub safety_trip_s: Option<f64>,
    /// Link used.
    pub link: String,
    /// Lockstep or realtime.
    pub mode: Mode,
    /// Wall time of the tick loop [s].
    pub wall_s: f64,
    /// Simulated time per wall time of the tick loop.
    pub realtime_factor: f64,
    /// Wall time the streamed files (`timeseries.csv`, `samples.mcap`) took after the tick
    /// loop ended [s] (absent when nothing was streamed).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub files_after_s: Option<f64>,
    /// The link's counters.
    pub link_stats: LinkStats,
    /// Realtime only: lateness and missed ticks.
    pub lateness: Option<Lateness>,
    /// iceoryx2 service name, when used.
    pub service: Option<String>,
    /// How the loop was closed.
    pub loop_form: LoopForm,
    /// What loaded the girder (Eq. 18, NOTES #11).
    pub guideway_load_form: GuidewayLoadForm,
    /// Modal integration scheme (NOTES #20).
    pub modal_scheme: ModalIntegration,
    /// Plant integration step [s].
    pub plant_step_s: f64,
    /// Source of the LQR's state.
    pub estimator: EstimatorForm,
    /// χ of the LQR (0 = off) [N/m] (Eq. 15).
    pub lqr_chi: f64,
    /// Wind and aerodynamic forces on.
    pub wind_enabled: bool,
    /// Track irregularity on.
    pub irregularity_enabled: bool,
    /// `--live`: what the live stream published and dropped (absent without `--live`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub live: Option<crate::live::LiveStats>,
}

/// The outcomes a run ended with.
pub fn outcomes(m: &Metrics, r: &RunResult) -> Vec<Outcome> {
    let mut v = Vec::new();
    if m.contact() {
        v.push(Outcome::Contact);
    }
    if r.safety_trip_tick.is_some() {
        v.push(Outcome::Trip);
    }
    if m.has(EventKind::GapBand) {
        v.push(Outcome::GapBand);
    }
    if r.lateness.is_some_and(|l| l.missed_ticks > 0) {
        v.push(Outcome::MissedTicks);
    }
    v
}

impl Summary {
    /// The summary of a run of `scenario`.
    pub fn new(scenario: &Scenario, r: &RunResult) -> Self {
        let mut metrics: Metrics = r.plant.metrics();
        metrics.ticks = r.ticks;
        let rec = r.plant.recording();
        let period = scenario.sim.control_period_s;
        let sim_s = r.ticks as f64 * period;
        let status = if r.interrupted {
            Status::Interrupted
        } else if r.error.is_some() {
            Status::Failed
        } else {
            Status::Ok
        };
        Self {
            status,
            error: r.error.clone().map(Failure::Run),
            scenario: scenario.name.as_str().to_string(),
            speed_kmh: scenario.speed_kmh,
            seed: scenario.seed,
            outcomes: outcomes(&metrics, r),
            failed_on: Vec::new(),
            safety_trip_s: r.safety_trip_tick.map(|t| t as f64 * period),
            metrics,
            ticks_planned: r.ticks_planned,
            stopped_by_event: r.stopped_by_event,
            link: r.link.clone(),
            mode: r.mode,
            wall_s: r.wall_s,
            realtime_factor: if r.wall_s > 0.0 {
                sim_s / r.wall_s
            } else {
                0.0
            },
            files_after_s: None,
            link_stats: r.link_stats,
            lateness: r.lateness,
            service: r.service.clone(),
            loop_form: scenario.controller.loop_form,
            guideway_load_form: rec.load_form,
            modal_scheme: rec.modal_scheme,
            plant_step_s: rec.plant_step_s,
            estimator: scenario.controller.estimator,
            lqr_chi: scenario.controller.lqr.chi,
            wind_enabled: scenario.wind.enabled,
            irregularity_enabled: scenario.irregularity.enabled,
            live: None,
        }
    }

    /// Fail the run on the outcomes in `fail_on` that happened: `status` becomes `failed` (an
    /// interrupted run stays `interrupted`) and `error` names them.
    pub fn apply_fail_on(&mut self, fail_on: &[Outcome]) {
        self.failed_on = self
            .outcomes
            .iter()
            .copied()
            .filter(|o| fail_on.contains(o))
            .collect();
        if self.failed_on.is_empty() {
            return;
        }
        if self.status == Status::Ok {
            self.status = Status::Failed;
        }
        if self.error.is_none() {
            self.error = Some(Failure::FailOn(self.failed_on.clone()));
        }
    }

    /// The one-line result printed at the end of a run.
    pub fn one_line(&self) -> String {
        let status = match (&self.status, &self.error) {
            (Status::Ok, _) => "ok".to_string(),
            (Status::Interrupted, _) => "INTERRUPTED".to_string(),
            (Status::Failed, Some(e)) => format!("FAILED ({e})"),
            (Status::Failed, None) => "FAILED".to_string(),
        };
        let m = &self.metrics;
        let mut line = format!(
            "{} {:.0} km/h {} {}: {status}; {}/{} ticks in {:.2} s ({:.0}x real time); \
             a_v,max {:.4} m/s² ({:.4} g); gap {:.2}..{:.2} mm; mid-span disp {:.2} mm, acc {:.3} m/s²; \
             {} events",
            self.scenario,
            self.speed_kmh,
            self.link,
            self.mode.as_str(),
            m.ticks,
            self.ticks_planned,
            self.wall_s,
            self.realtime_factor,
            m.a_v_max_mps2,
            m.a_v_max_mps2 / maglev_shared::GRAVITY_MPS2,
            m.gap_min_m * 1e3,
            m.gap_max_m * 1e3,
            m.mid_disp_max_m * 1e3,
            m.a_mid_max_mps2,
            m.events.len()
        );
        if let Some(after) = self.files_after_s {
            line.push_str(&format!("; files done {after:.2} s after the last tick"));
        }
        if !self.outcomes.is_empty() {
            let names: Vec<String> = self.outcomes.iter().map(|o| outcome_name(*o)).collect();
            line.push_str(&format!(" ({})", names.join(", ")));
        }
        if let Some(l) = &self.lateness {
            line.push_str(&format!(
                "; lateness p50 {:.1} µs p99 {:.1} µs max {:.0} µs, {} missed ticks, {} late commands",
                l.p50_us, l.p99_us, l.max_us, l.missed_ticks, l.late_commands
            ));
        }
        line
    }
}

/// The `--fail-on` spelling of an outcome (`gap-band`).
pub fn outcome_name(o: Outcome) -> String {
    clap::ValueEnum::to_possible_value(&o)
        .map(|v| v.get_name().to_string())
        .unwrap_or_else(|| format!("{o:?}"))
}

/// Files written by [`write_run`] / [`commit_run`].
#[derive(Clone, Debug)]
pub struct Written {
    /// summary.json
    pub summary: PathBuf,
    /// timeseries.csv
    pub timeseries: PathBuf,
    /// PNG plots.
    pub plots: Vec<PathBuf>,
    /// samples.mcap
    pub mcap: PathBuf,
}

/// Write an in-memory run ([`crate::runner::run_scenario`]) into `dir` (created; existing
/// files of the same names are replaced): the rows go through the same [`Streamer`] as a
/// streamed run, then [`commit_run`].
pub fn write_run(dir: &Path, scenario: &Scenario, r: &RunResult) -> Result<(Summary, Written)> {
    let out = OutDir::existing(dir)?;
    let rec = r.plant.recording();
    let mut s = Streamer::new(&out, scenario.sim.control_period_s, r.lateness.is_some());
    s.open(&rec.cols, rec.names())?;
    let cols = rec.columns();
    let mut row = vec![0.0; cols.len()];
    for i in 0..rec.len() {
        for (v, c) in row.iter_mut().zip(cols) {
            *v = c.get(i).copied().unwrap_or(f64::NAN);
        }
        let record = i.checked_sub(1).and_then(|n| r.records.get(n));
        if s.push_row(&row, record).is_err() {
            break;
        }
    }
    let streamed = s.finish()?;
    commit_run(&out, scenario, r, streamed, &[], None)
}

/// Finish the outputs of a run whose rows were streamed: rename the data files into place,
/// draw the plots, then write `summary.json` (the commit point). Plot failures do not lose the
/// data: they are reported after the summary is written.
pub fn commit_run(
    dir: &OutDir,
    scenario: &Scenario,
    r: &RunResult,
    streamed: Streamed,
    fail_on: &[Outcome],
    live: Option<crate::live::LiveStats>,
) -> Result<(Summary, Written)> {
    let timeseries = dir.commit(&streamed.timeseries_partial, "timeseries.csv")?;
    let mcap = dir.commit(&streamed.mcap_partial, "samples.mcap")?;
    let plots = write_plots(dir, &streamed.plots);
    let mut summary = Summary::new(scenario, r);
    summary.files_after_s = Some(streamed.wait_s);
    summary.live = live;
    summary.apply_fail_on(fail_on);
    let json = serde_json::to_string_pretty(&summary).map_err(|source| WriteError::Json {
        what: "summary.json",
        source,
    })?;
    let summary_path = dir.write_atomic("summary.json", (json + "\n").as_bytes())?;
    let plots = plots?;
    Ok((
        summary,
        Written {
            summary: summary_path,
            timeseries,
            plots,
            mcap,
        },
    ))
}

/// The PNG plots: car midpoint acceleration and Eq. 31 magnet accelerations, gaps, mid-span
/// deflections (and, for realtime runs, tick lateness), from the decimated histories.
pub fn write_plots(dir: &OutDir, h: &PlotHistories) -> Result<Vec<PathBuf>> {
    use plots::{Series, time_history};
    let mut out = Vec::new();
    if h.rows < 2 {
        return Ok(out);
    }
    let lines = |v: &[plots::MinMax], name: &dyn Fn(usize) -> String| -> Vec<Series> {
        v.iter()
            .enumerate()
            .map(|(i, m)| Series {
                name: name(i),
                points: m.points(),
            })
            .collect()
    };
    let mut draw = |file: &str, title: &str, y: &str, s: &[Series]| -> Result<()> {
        let partial = dir.partial_path(file);
        let _ = std::fs::remove_file(&partial);
        time_history(&partial, title, y, h.t_span_s, s)?;
        out.push(dir.commit(&partial, file)?);
        Ok(())
    };
    let car = lines(&h.car_accel, &|i| match i {
        0 => "midpoint ü_v".into(),
        k => format!("magnet {k} (Eq. 31)"),
    });
    draw(
        "car_acceleration.png",
        "Car-body vertical acceleration",
        "a [m/s²]",
        &car,
    )?;
    let gaps = lines(&h.gaps_mm, &|k| format!("h{} ", k + 1));
    draw("gaps.png", "Levitation gaps h_k (Eq. 2)", "gap [mm]", &gaps)?;
    if !h.mid_disp_mm.is_empty() {
        let n = h.mid_disp_mm.len();
        let disp = lines(&h.mid_disp_mm, &|j| {
            if n <= 8 {
                format!("span {}", j + 1)
            } else {
                String::new()
            }
        });
        draw(
            "midspan_deflection.png",
            "Mid-span deflection of every span (u_j at L/2, positive up)",
            "deflection [mm]",
            &disp,
        )?;
    }
    if let Some(l) = &h.lateness_us {
        let s = [Series {
            name: String::new(),
            points: l.points(),
        }];
        draw(
            "lateness.png",
            "Realtime: tick start lateness past the deadline",
            "lateness [µs]",
            &s,
        )?;
    }
    Ok(out)
}
