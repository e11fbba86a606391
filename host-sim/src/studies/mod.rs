//! The paper's studies as typed units. Each [`Study`] declares the runs it needs ([`Job`]s,
//! tagged with a [`RunKind`]) and the time histories it reads ([`History`]), then turns the
//! finished [`ResultSet`] into a report [`Section`] and [`Finding`]s (claim, observed, verdict),
//! judged against named threshold constants in its own module.
//!
//! `reproduce` is only the orchestration: [`paper`] lists the studies, their jobs run in one
//! batch (`crate::batch`), each study evaluates, [`assemble`] orders sections and findings, and
//! `crate::report` renders Markdown and HTML.
//!
//! **Adding a study** is one new file `studies/<name>.rs` holding a unit struct that implements
//! [`Study`] (jobs + evaluate + a unit test on a synthetic [`ResultSet`]), plus its line in
//! [`paper`] (and `mod <name>;` below). If it needs runs of a new kind, add a [`RunKind`] variant.
//!
//! The paper's studies run the paper's law (Eq. 5); [`gap_law`] runs the gap-holding law
//! (`controller.law = "gap"`) on the same grids beside it (issue 10 item 6). Its runs are kinds
//! of their own ([`RunKind::paper_study`] is false), so the paper studies' verdicts stay about
//! the paper: [`ResultSet::ok`] and [`ResultSet::ok_of`] see only the paper studies' runs.

mod chi;
pub mod gap_law;
mod histories;
pub mod history;
mod no_wind;
mod stability;
pub mod stats;
mod tr06;
mod transition;
mod tuning;
mod wind_lqr;
mod wind_speed;

#[cfg(test)]
pub(crate) mod testing;

use std::path::Path;

type Result<T, E = StudyError> = std::result::Result<T, E>;
use maglev_scenario::{Scenario, ValidScenario};
use maglev_shared::GRAVITY_MPS2;

use crate::batch::{PointError, PointResult};
use crate::figures::{Reference, Series, figure};
use crate::report::Figure;
pub use crate::report::{Finding, Section, Verdict};
pub use history::History;

/// The 0.05 g ride-comfort limit [m/s²] (Section 6, Figs. 11, 16, 17).
pub const COMFORT_MPS2: f64 = 0.05 * GRAVITY_MPS2;

/// The 0.05 g line drawn on acceleration figures.
pub fn comfort_line() -> Reference {
    Reference {
        label: "0.05 g".into(),
        y: COMFORT_MPS2,
    }
}

/// The figure of a_v,max of the compared vehicles ([`Vehicle::COMPARED`], one curve each, in
/// that order) against `x_label`, with the 0.05 g line when `comfort`.
pub fn compared_a_v_figure(
    out: &Path,
    file: &str,
    title: &str,
    x_label: &str,
    curves: &[Vec<(f64, f64)>; 2],
    comfort: bool,
) -> Result<Figure> {
    let series: Vec<Series> = (Vehicle::COMPARED.iter().zip(curves))
        .map(|(v, c)| Series::new(v.name(), c.clone()))
        .collect();
    let line = comfort_line();
    let reference = comfort.then_some(&line);
    Ok(figure(
        out,
        file,
        title,
        x_label,
        "a_v,max [m/s²]",
        &series,
        reference,
    )?)
}

/// Why a study could not evaluate its runs: its figures or CSV files could not be written (a
/// missing run or result is not an error: it becomes a finding's verdict).
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// A figure or CSV file of the study.
    #[error(transparent)]
    Write(#[from] crate::output::error::WriteError),
}

/// The vehicles of the studies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Vehicle {
    /// Electromagnetic suspension, magnetic guidance (`ems-mg.toml`).
    EmsMg,
    /// Electrodynamic suspension, magnetic guidance (`eds-mg.toml`).
    EdsMg,
    /// The Transrapid TR06 of the verification (Section 5, `tr06.toml`).
    Tr06,
}

impl Vehicle {
    /// The two vehicles compared in Section 6, in the report's order.
    pub const COMPARED: [Vehicle; 2] = [Vehicle::EmsMg, Vehicle::EdsMg];

    /// Its name in the report.
    pub fn name(self) -> &'static str {
        match self {
            Vehicle::EmsMg => "EMS-MG",
            Vehicle::EdsMg => "EDS-MG",
            Vehicle::Tr06 => "TR06",
        }
    }

    /// Lower-case name used in file names (`ems-mg`).
    pub fn stem(self) -> &'static str {
        match self {
            Vehicle::EmsMg => "ems-mg",
            Vehicle::EdsMg => "eds-mg",
            Vehicle::Tr06 => "tr06",
        }
    }

    /// Its scenario file in the configs directory.
    pub fn config_file(self) -> String {
        format!("{}.toml", self.stem())
    }
}

/// The tag of a group of runs. A study may read another study's runs (the wind study compares
/// with the no-wind runs) by this tag.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunKind {
    /// TR06 at its own speed.
    Tr06,
    /// No wind, no LQR, over the speed grid.
    NoWind,
    /// 600 km/h, calm air, over transition lengths L_w/L.
    Transition,
    /// 600 km/h over mean wind speeds U.
    WindSpeed,
    /// U = 15 m/s, no LQR, over the speed grid.
    WindNoLqr,
    /// U = 15 m/s, LQR χ = 100, over the speed grid.
    WindLqr,
    /// 350 km/h, U = 15 m/s, with and without the LQR, histories kept.
    History,
    /// 600 km/h, U = 15 m/s, over LQR weights χ.
    Chi,
    /// Gap law, no wind, over the speed grid.
    GapNoWind,
    /// Gap law, U = 15 m/s, over the speed grid (forces, gaps and magnet displacements kept).
    GapWind15,
    /// Gap law, U = 40 m/s, over the speed grid.
    GapWind40,
    /// Paper law (PID only), U = 40 m/s, over the speed grid (no paper study runs it).
    PaperWind40,
    /// Gap law, U = 15 m/s, at the history speeds (x = speed), gaps kept.
    GapHistory,
    /// Paper law (PID only), U = 15 m/s, at the history speeds (x = speed), gaps kept.
    PaperHistory,
}

impl RunKind {
    /// Whether the paper's studies run it (false: the gap-law section's runs, paper-law
    /// comparison runs included).
    pub fn paper_study(self) -> bool {
        !matches!(
            self,
            RunKind::GapNoWind
                | RunKind::GapWind15
                | RunKind::GapWind40
                | RunKind::PaperWind40
                | RunKind::GapHistory
                | RunKind::PaperHistory
        )
    }
}

/// One run a study needs.
#[derive(Clone, Debug)]
pub struct Job {
    /// Its group.
    pub kind: RunKind,
    /// Which vehicle.
    pub vehicle: Vehicle,
    /// The study's abscissa (speed, L_w/L, U, χ).
    pub x: f64,
    /// The scenario to run: the study's edit of one of the plan's validated scenarios,
    /// validated when the job is made ([`Plan::job_on`]).
    pub scenario: ValidScenario,
}

/// A study's edit of a plan scenario that does not validate (a bug in the study; the error
/// names the scenario, the run and the field).
#[derive(Debug, thiserror::Error)]
#[error("{name}: {error}")]
pub struct JobError {
    /// The scenario's name.
    pub name: String,
    /// The run's group.
    pub kind: RunKind,
    /// The run's abscissa.
    pub x: f64,
    /// The field and what is wrong with it.
    pub error: maglev_scenario::ConfigError,
}

/// What the studies run on: the vehicles' scenarios (validated once, when loaded; a job's edit
/// of one is validated when it is run) and the grids.
#[derive(Clone, Debug)]
pub struct Plan {
    /// EMS-MG scenario (with `--set` applied), on the paper's law.
    pub ems: ValidScenario,
    /// EDS-MG scenario, on the paper's law.
    pub eds: ValidScenario,
    /// TR06 scenario, on the paper's law.
    pub tr06: ValidScenario,
    /// EMS-MG scenario on the gap-holding law (the shipped estimator and designed gains).
    pub ems_gap: ValidScenario,
    /// EDS-MG scenario on the gap-holding law.
    pub eds_gap: ValidScenario,
    /// Speed grid of the speed studies [km/h].
    pub speeds_kmh: Vec<f64>,
    /// Mean wind speeds of the wind-speed study [m/s].
    pub winds_mps: Vec<f64>,
    /// Coarse grids (`--quick`): also fewer tuning gains.
    pub quick: bool,
    /// Threads a study may use for its own procedure (`--jobs`; the bound's LPs).
    pub jobs: usize,
}

impl Plan {
    /// The scenario of `vehicle`.
    pub fn scenario(&self, vehicle: Vehicle) -> &ValidScenario {
        match vehicle {
            Vehicle::EmsMg => &self.ems,
            Vehicle::EdsMg => &self.eds,
            Vehicle::Tr06 => &self.tr06,
        }
    }

    /// The gap-law scenario of `vehicle` (TR06: its paper-law scenario; no study asks).
    pub fn gap_scenario(&self, vehicle: Vehicle) -> &ValidScenario {
        match vehicle {
            Vehicle::EmsMg => &self.ems_gap,
            Vehicle::EdsMg => &self.eds_gap,
            Vehicle::Tr06 => &self.tr06,
        }
    }

    /// A job of `kind` for `vehicle` at abscissa `x`: the vehicle's scenario changed by `edit`.
    pub fn job(
        &self,
        kind: RunKind,
        vehicle: Vehicle,
        x: f64,
        edit: impl FnOnce(&mut Scenario),
    ) -> Result<Job, JobError> {
        Self::job_on(self.scenario(vehicle), kind, vehicle, x, edit)
    }

    /// A job of `kind` for `vehicle` at abscissa `x`: `base` (one of the plan's scenarios, e.g.
    /// [`Plan::gap_scenario`]) changed by `edit` and validated: the one validation of a job.
    pub fn job_on(
        base: &ValidScenario,
        kind: RunKind,
        vehicle: Vehicle,
        x: f64,
        edit: impl FnOnce(&mut Scenario),
    ) -> Result<Job, JobError> {
        let mut scenario = base.scenario().clone();
        edit(&mut scenario);
        let name = scenario.name.to_string();
        let scenario = scenario.validate().map_err(|error| JobError {
            name,
            kind,
            x,
            error,
        })?;
        Ok(Job {
            kind,
            vehicle,
            x,
            scenario,
        })
    }
}

/// One finished job.
#[derive(Debug)]
pub struct Run {
    /// What was asked.
    pub job: Job,
    /// What came back.
    pub result: Result<PointResult, PointError>,
}

/// Every finished job of a reproduction.
#[derive(Debug, Default)]
pub struct ResultSet {
    /// The runs, in job order.
    pub runs: Vec<Run>,
}

impl ResultSet {
    /// Pair `jobs` with their `results` (same order).
    pub fn new(jobs: Vec<Job>, results: Vec<Result<PointResult, PointError>>) -> Self {
        let runs = jobs
            .into_iter()
            .zip(results)
            .map(|(job, result)| Run { job, result })
            .collect();
        Self { runs }
    }

    /// (x, result) of the successful runs of `kind` for `vehicle`, in job order.
    pub fn points(&self, kind: RunKind, vehicle: Vehicle) -> Vec<(f64, &PointResult)> {
        self.runs
            .iter()
            .filter(|r| r.job.kind == kind && r.job.vehicle == vehicle)
            .filter_map(|r| r.result.as_ref().ok().map(|p| (r.job.x, p)))
            .collect()
    }

    /// (x, metric) of the successful runs of `kind` for `vehicle`.
    pub fn curve(
        &self,
        kind: RunKind,
        vehicle: Vehicle,
        metric: impl Fn(&PointResult) -> f64,
    ) -> Vec<(f64, f64)> {
        self.points(kind, vehicle)
            .into_iter()
            .map(|(x, p)| (x, metric(p)))
            .collect()
    }

    /// Every successful run of the paper's studies ([`RunKind::paper_study`]).
    pub fn ok(&self) -> impl Iterator<Item = &PointResult> {
        self.runs
            .iter()
            .filter(|r| r.job.kind.paper_study())
            .filter_map(|r| r.result.as_ref().ok())
    }

    /// Every successful run of the paper's studies for `vehicle`, whatever its kind.
    pub fn ok_of(&self, vehicle: Vehicle) -> impl Iterator<Item = &PointResult> {
        self.runs
            .iter()
            .filter(move |r| r.job.vehicle == vehicle && r.job.kind.paper_study())
            .filter_map(|r| r.result.as_ref().ok())
    }

    /// Every successful run of one of `kinds` for `vehicle` (None: either vehicle).
    pub fn ok_in<'a>(
        &'a self,
        kinds: &'a [RunKind],
        vehicle: Option<Vehicle>,
    ) -> impl Iterator<Item = (&'a Job, &'a PointResult)> {
        self.runs
            .iter()
            .filter(move |r| {
                kinds.contains(&r.job.kind) && vehicle.is_none_or(|v| v == r.job.vehicle)
            })
            .filter_map(|r| r.result.as_ref().ok().map(|p| (&r.job, p)))
    }

    /// One line per failed run: scenario, kind, abscissa, error.
    pub fn failures(&self) -> Vec<String> {
        self.runs
            .iter()
            .filter_map(|r| {
                let j = &r.job;
                r.result.as_ref().err().map(|e| {
                    let e = crate::error_chain(e);
                    format!("{} {:?} x={}: {e}", j.scenario.name, j.kind, j.x)
                })
            })
            .collect()
    }
}

/// What a study contributes to the report.
#[derive(Clone, Debug, Default)]
pub struct Outcome {
    /// Its section.
    pub section: Section,
    /// Its rows of the findings table.
    pub findings: Vec<Finding>,
}

/// A study of the paper: the runs it needs and how it judges them.
pub trait Study {
    /// The runs it needs (none when it runs its own procedure, like the tuning).
    fn jobs(&self, _plan: &Plan) -> Result<Vec<Job>, JobError> {
        Ok(Vec::new())
    }

    /// The time histories its runs must keep.
    fn histories(&self) -> Vec<History> {
        Vec::new()
    }

    /// Its section (figures drawn into `out`) and findings, from the whole result set.
    fn evaluate(&self, plan: &Plan, runs: &ResultSet, out: &Path) -> Result<Outcome>;

    /// Its section opens the report (before the others), while its findings keep their place
    /// in the table. The linear stability does: it explains the EDS-MG results below it, and
    /// its verdict counts contacts over every study's runs.
    fn opens_report(&self) -> bool {
        false
    }

    /// Its runs go in a batch of their own, keeping its histories on its runs only (the gap-law
    /// studies: their force and displacement histories on every run would cost memory). The
    /// others share one batch keeping the union of their histories.
    fn own_batch(&self) -> bool {
        false
    }
}

/// The paper's studies, in the order of the findings table.
pub fn paper() -> Vec<Box<dyn Study>> {
    vec![
        Box::new(tr06::Tr06),
        Box::new(tuning::Tuning),
        Box::new(no_wind::NoWind),
        Box::new(transition::Transition),
        Box::new(wind_speed::WindSpeed),
        Box::new(wind_lqr::WindLqr),
        Box::new(chi::Chi),
        Box::new(histories::Histories),
        Box::new(stability::Stability),
    ]
}

/// Every study of `host-sim reproduce`: the paper's, then the gap law's beside them.
pub fn all() -> Vec<Box<dyn Study>> {
    let mut all = paper();
    all.extend(gap_law::studies());
    all
}

/// One batch of runs: jobs and the recording columns they keep.
pub struct Batch {
    /// The jobs, in study order.
    pub jobs: Vec<Job>,
    /// The columns kept as histories ([`history::columns`]).
    pub keep: Vec<String>,
}

/// The batches of `studies`: the shared one (every study without [`Study::own_batch`], the
/// union of their histories), then one per study with its own; empty batches are left out.
pub fn batches(studies: &[Box<dyn Study>], plan: &Plan) -> Result<Vec<Batch>, JobError> {
    let (own, shared): (Vec<&dyn Study>, Vec<&dyn Study>) = studies
        .iter()
        .map(|s| s.as_ref())
        .partition(|s| s.own_batch());
    let batch = |group: &[&dyn Study]| {
        let mut hs: Vec<History> = Vec::new();
        for h in group.iter().flat_map(|s| s.histories()) {
            if !hs.contains(&h) {
                hs.push(h);
            }
        }
        let mut jobs = Vec::new();
        for s in group {
            jobs.extend(s.jobs(plan)?);
        }
        Ok(Batch {
            jobs,
            keep: history::columns(&hs),
        })
    };
    let all = std::iter::once(batch(&shared)).chain(own.iter().map(|s| batch(&[*s])));
    let mut batches = Vec::new();
    for b in all {
        let b = b?;
        if !b.jobs.is_empty() {
            batches.push(b);
        }
    }
    Ok(batches)
}

/// Every study's jobs, in study order.
pub fn jobs(studies: &[Box<dyn Study>], plan: &Plan) -> Result<Vec<Job>, JobError> {
    let mut jobs = Vec::new();
    for s in studies {
        jobs.extend(s.jobs(plan)?);
    }
    Ok(jobs)
}

/// The union of the studies' histories, in first-asked order.
pub fn histories(studies: &[Box<dyn Study>]) -> Vec<History> {
    let mut all: Vec<History> = Vec::new();
    for h in studies.iter().flat_map(|s| s.histories()) {
        if !all.contains(&h) {
            all.push(h);
        }
    }
    all
}

/// Sections (those that open the report first, then the rest, each in study order) and the
/// findings (in study order).
pub fn assemble(
    studies: &[Box<dyn Study>],
    outcomes: Vec<Outcome>,
) -> (Vec<Section>, Vec<Finding>) {
    let mut first = Vec::new();
    let mut rest = Vec::new();
    let mut findings = Vec::new();
    for (s, o) in studies.iter().zip(outcomes) {
        if s.opens_report() {
            first.push(o.section);
        } else {
            rest.push(o.section);
        }
        findings.extend(o.findings);
    }
    first.extend(rest);
    (first, findings)
}
