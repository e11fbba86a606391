//! `host-sim reproduce --out DIR`: the paper's studies in one command, written to
//! `DIR/REPORT.md` and a self-contained `DIR/report.html`, with PNG figures. Beside each figure:
//! the paper's claim in one line, what this run found, and whether they agree (the verdicts are
//! computed from the runs, not written in).
//!
//! This is only the orchestration: the studies (`crate::studies`: the paper's, then the gap law's
//! beside them) declare their jobs, the jobs run in parallel batches (`crate::batch`; the paper
//! studies share one, each gap-law study has its own, see `studies::batches`), each study
//! evaluates the whole result set into a section and findings, and `crate::report` renders them.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Result, anyhow};
use maglev_scenario::{GuidewayLoadForm, LawForm, ValidScenario};

use crate::batch::{PointError, default_jobs, run_many_until};
use crate::campaign::cpu::process_cpu_s;
use crate::commands::sweep::parse_speeds;
use crate::output::outdir::OutDir;
use crate::output::{RunExit, Status};
use crate::report::{Block, Findings, Report, markdown};
use crate::runner::interrupt::Interrupt;
use crate::studies::{self, COMFORT_MPS2, Plan, ResultSet, Vehicle};

/// Arguments of `host-sim reproduce`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output directory (REPORT.md, report.html, PNGs, CSVs).
    #[arg(long)]
    pub out: PathBuf,
    /// Directory holding ems-mg.toml, eds-mg.toml and tr06.toml.
    #[arg(long, default_value = "hil-configs")]
    pub configs: PathBuf,
    /// Speed grid `start:stop:step` [km/h] of the speed studies (paper: 150:600:10).
    #[arg(long, default_value = "150:600:10")]
    pub speeds: String,
    /// A coarse grid for a quick look (150:600:50, fewer wind speeds and tuning gains).
    #[arg(long)]
    pub quick: bool,
    /// Parallel runs (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Override a field of every scenario (repeatable), e.g. `--set guideway.modes=10`.
    #[arg(long = "set")]
    pub sets: Vec<String>,
    /// Use a non-empty `--out`, removing the files `reproduce` writes there first (REPORT.md,
    /// report.html, summary.json, its PNG and CSV files); nothing else is touched.
    #[arg(long)]
    pub force: bool,
}

/// `summary.json` of a reproduction, written last (the commit point): what ran, and whether
/// the report beside it is complete.
#[derive(Debug, serde::Serialize)]
pub struct ReproduceSummary {
    /// `ok` (every run finished, report written), `failed` (some runs failed; the report says
    /// which) or `interrupted` (SIGINT/SIGTERM: no report, its findings would judge a part of
    /// the grid).
    pub status: Status,
    /// Runs planned.
    pub runs_planned: u64,
    /// Runs that ran to their end (with or without an error).
    pub runs_done: u64,
    /// Runs that ended with an error (not counting runs the interrupt kept from starting).
    pub runs_failed: u64,
    /// Whether REPORT.md and report.html beside this summary belong to it.
    pub report_written: bool,
    /// Wall time [s].
    pub wall_s: f64,
}

/// The files of a previous reproduction in `dir` (what `--force` may remove): the fixed names
/// and every PNG and CSV there.
fn own_files(dir: &std::path::Path) -> Vec<String> {
    let mut own: Vec<String> = ["REPORT.md", "report.html", "summary.json"]
        .map(String::from)
        .to_vec();
    if let Ok(entries) = std::fs::read_dir(dir) {
        own.extend(entries.flatten().filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            (name.ends_with(".png") || name.ends_with(".csv")).then_some(name)
        }));
    }
    own
}

/// The scenarios and grids of the arguments.
fn plan(args: &Args) -> Result<Plan> {
    let load_as_shipped =
        |v: Vehicle| crate::scenario::load(&args.configs.join(v.config_file()), &args.sets);
    // The paper's studies run the paper's law (Eq. 5), whatever the shipped default is.
    let load = |v: Vehicle| load_as_shipped(v).map(ValidScenario::with_paper_law);
    // The gap-law section runs the gap law with the scenario's estimator and designed gains.
    let load_gap = |v: Vehicle| -> Result<ValidScenario> {
        let mut s = load_as_shipped(v)?.into_inner();
        s.controller.law = LawForm::Gap;
        s.validate()
            .map_err(|e| anyhow!("{} on the gap law: {e}", v.config_file()))
    };
    let speeds = if args.quick {
        "150:600:50"
    } else {
        &args.speeds
    };
    let winds_mps = if args.quick {
        vec![0.0, 10.0, 20.0, 30.0, 40.0]
    } else {
        (0..=8).map(|i| 5.0 * i as f64).collect()
    };
    Ok(Plan {
        ems: load(Vehicle::EmsMg)?,
        eds: load(Vehicle::EdsMg)?,
        tr06: load(Vehicle::Tr06)?,
        ems_gap: load_gap(Vehicle::EmsMg)?,
        eds_gap: load_gap(Vehicle::EdsMg)?,
        speeds_kmh: parse_speeds(speeds)?,
        winds_mps,
        quick: args.quick,
        jobs: args.jobs.unwrap_or_else(default_jobs).max(1),
    })
}

/// What was run (and what failed), before the findings.
fn preamble(plan: &Plan, runs: &ResultSet, jobs: usize, sim_wall_s: f64) -> Vec<Block> {
    let s = &plan.ems;
    let speeds = &plan.speeds_kmh;
    let mut blocks = vec![Block::Paragraph(format!(
        "Generated by `host-sim reproduce` ({} runs, {} speeds from {} to {} km/h, {} jobs, {:.1} s wall). \
         Loop of the paper's studies (the gap-law sections at the end state theirs): the firmware controller sampled at 1 kHz with a zero-order hold (`controller.loop = sampled`), \
         ideal LQR state, guideway load form `{}`, {} modes per span, irregularity {}. Coefficient tables are \
         **assumed** (Fig. 13 is not in the text; only C_y(−0.4°) = 0 is). The 0.05 g ride-comfort limit is {:.2} m/s².",
        runs.runs.len(),
        speeds.len(),
        speeds.first().copied().unwrap_or(0.0),
        speeds.last().copied().unwrap_or(0.0),
        jobs,
        sim_wall_s,
        if s.guideway.load_form == GuidewayLoadForm::Paper {
            "paper (Eq. 18)"
        } else {
            "physical"
        },
        s.guideway.modes,
        if s.irregularity.enabled {
            "on (Eq. 30, paper's parameters)"
        } else {
            "off"
        },
        COMFORT_MPS2
    ))];
    let failures = runs.failures();
    if !failures.is_empty() {
        blocks.push(Block::Paragraph(format!(
            "**{} runs failed:**",
            failures.len()
        )));
        blocks.push(Block::Bullets(failures));
    }
    blocks
}

/// Run every study and write the report; `summary.json` last.
pub fn execute(args: Args) -> Result<()> {
    let start = Instant::now();
    let inputs: Vec<PathBuf> = [Vehicle::EmsMg, Vehicle::EdsMg, Vehicle::Tr06]
        .iter()
        .map(|v| args.configs.join(v.config_file()))
        .collect();
    let input_refs: Vec<&std::path::Path> = inputs.iter().map(PathBuf::as_path).collect();
    let own = own_files(&args.out);
    let own: Vec<&str> = own.iter().map(String::as_str).collect();
    let out = OutDir::prepare(&args.out, &own, args.force, &input_refs)?;
    let plan = plan(&args)?;
    let jobs_n = plan.jobs;
    let studies = studies::all();
    let batches = studies::batches(&studies, &plan)?;
    let scenarios: Vec<Vec<ValidScenario>> = batches
        .iter()
        .map(|b| b.jobs.iter().map(|j| j.scenario.clone()).collect())
        .collect();
    let n: usize = scenarios.iter().map(Vec::len).sum();
    let interrupt = Interrupt::install()?;
    eprintln!(
        "reproduce: {n} runs in {} batches on {jobs_n} jobs",
        batches.len()
    );
    let (mut jobs, mut results) = (Vec::new(), Vec::new());
    for (b, s) in batches.into_iter().zip(&scenarios) {
        let keep: Vec<&str> = b.keep.iter().map(String::as_str).collect();
        results.extend(run_many_until(
            s,
            &keep,
            jobs_n,
            "reproduce",
            &interrupt.flag(),
        ));
        jobs.extend(b.jobs);
    }
    let sim_wall_s = start.elapsed().as_secs_f64();
    let runs = ResultSet::new(jobs, results);
    let mut summary = ReproduceSummary {
        status: Status::Ok,
        runs_planned: runs.runs.len() as u64,
        runs_done: runs.runs.iter().filter(|r| finished(&r.result)).count() as u64,
        runs_failed: runs
            .runs
            .iter()
            .filter(|r| {
                r.result
                    .as_ref()
                    .is_err_and(|e| !matches!(e, PointError::NotRun(_)))
            })
            .count() as u64,
        report_written: false,
        wall_s: sim_wall_s,
    };
    if interrupt.raised() && summary.runs_done < summary.runs_planned {
        summary.status = Status::Interrupted;
        write_summary(&out, &summary)?;
        return Err(RunExit::Interrupted {
            done: summary.runs_done,
            planned: summary.runs_planned,
            unit: "runs",
            dir: args.out.display().to_string(),
        }
        .into());
    }
    let written = write_report(&plan, &studies, &runs, &args.out, jobs_n, sim_wall_s, start)?;
    summary.report_written = true;
    summary.wall_s = start.elapsed().as_secs_f64();
    let failed = summary.runs_failed;
    if failed > 0 {
        summary.status = Status::Failed;
    }
    write_summary(&out, &summary)?;
    let cpu_s = process_cpu_s();
    println!(
        "reproduce: {} runs ({failed} failed) in {:.1} s wall, {cpu_s:.1} CPU-s ({:.2} runs per CPU-second); wrote {}, {} and summary.json",
        runs.runs.len(),
        summary.wall_s,
        runs.runs.len() as f64 / cpu_s.max(1e-9),
        written.markdown.display(),
        written.html.display()
    );
    if failed > 0 {
        return Err(anyhow!(
            "{failed} runs failed; see {}",
            written.markdown.display()
        ));
    }
    Ok(())
}

/// A run that reached its end (an error included), not one stopped by the interrupt or never
/// started.
fn finished(r: &Result<crate::batch::PointResult, crate::batch::PointError>) -> bool {
    r.as_ref().is_ok_and(|p| !p.interrupted)
}

fn write_summary(out: &OutDir, summary: &ReproduceSummary) -> Result<()> {
    let json = serde_json::to_string_pretty(summary)? + "\n";
    out.write_atomic("summary.json", json.as_bytes())?;
    Ok(())
}

/// Evaluate every study on the finished runs and write REPORT.md and report.html.
fn write_report(
    plan: &Plan,
    studies: &[Box<dyn studies::Study>],
    runs: &ResultSet,
    dir: &std::path::Path,
    jobs_n: usize,
    sim_wall_s: f64,
    start: Instant,
) -> Result<crate::report::Written> {
    let outcomes = studies
        .iter()
        .map(|s| s.evaluate(plan, runs, dir))
        .collect::<Result<Vec<_>, _>>()?;
    let (sections, findings) = studies::assemble(studies, outcomes);
    let findings = Findings {
        title: "The paper's claims and this run's findings (rows \"Gap law\": the gap-holding law against issue 10's targets)".into(),
        rows: findings,
    };
    println!("{}", markdown::findings(&findings).trim_end());
    let report = Report {
        title: "Reproduction of Yau's maglev/guideway/wind study".into(),
        preamble: preamble(plan, runs, jobs_n, sim_wall_s),
        findings: Some(findings),
        sections,
        footer: Some(format!(
            "Total wall time {:.1} s.",
            start.elapsed().as_secs_f64()
        )),
    };
    Ok(crate::report::write(&report, dir, "REPORT.md")?)
}
