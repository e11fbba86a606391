//! `host-sim faults SCENARIO --out DIR`: the fault matrix (issue 12 item 6). Every case of
//! [`crate::fault_matrix::cases::standard`] (or those `--cases` names) runs on every link of
//! `--links` it applies to (CAN faults on `can-loopback` only), each checked against its
//! expectation; writes `faults.md` (the case × link verdict table and every check), the same
//! as a self-contained `report.html` (both rendered from one [`crate::report::Report`]) and
//! `faults.xml` (JUnit), prints the table, and exits 3 when a case fails.

use std::path::PathBuf;

use anyhow::{Result, bail};

use crate::fault_matrix::{self, Case, MatrixOptions, cases, report};
use crate::output::RunExit;
use crate::output::outdir::OutDir;
use crate::runner::LinkSpec;

/// The files `host-sim faults` writes (what `--force` may remove).
pub const FAULT_FILES: &[&str] = &["faults.md", "faults.xml", "report.html"];

/// Arguments of `host-sim faults`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The scenario file and its `--set` overrides.
    #[command(flatten)]
    pub input: super::scenario_args::ScenarioArgs,
    /// Output directory (new or empty; see `--force`).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace the files an earlier `host-sim faults` wrote in `--out`.
    #[arg(long)]
    pub force: bool,
    /// Links to run the matrix on, comma separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "inproc,iceoryx2,can-loopback"
    )]
    pub links: Vec<LinkSpec>,
    /// Only these cases (by name), comma separated (default: the whole matrix).
    #[arg(long, value_delimiter = ',')]
    pub cases: Vec<String>,
    /// Run length of each case [s] (the cases' faults start at tick 1000).
    #[arg(long, default_value_t = cases::DURATION_S)]
    pub duration_s: f64,
    /// Add the negative control, a case whose expectation must fail (its failure is the pass).
    #[arg(long)]
    pub negative_control: bool,
    /// Path of `maglev-ctl` for the iceoryx2 link (default: beside this executable).
    #[arg(long)]
    pub controller_exe: Option<PathBuf>,
}

/// The cases `names` selects from the standard matrix (all when empty).
fn select(names: &[String]) -> Result<Vec<Case>> {
    let all = cases::standard();
    if names.is_empty() {
        return Ok(all);
    }
    names
        .iter()
        .map(|n| {
            all.iter().find(|c| &c.name == n).cloned().ok_or_else(|| {
                let known: Vec<&str> = all.iter().map(|c| c.name.as_str()).collect();
                anyhow::anyhow!("--cases: no case `{n}` (known: {})", known.join(", "))
            })
        })
        .collect()
}

/// Run the subcommand.
pub fn execute(args: Args) -> Result<()> {
    if !(args.duration_s.is_finite() && args.duration_s > 0.0) {
        bail!("--duration-s must be a positive number of seconds");
    }
    let mut sets = args.input.sets.clone();
    sets.push(format!("sim.duration_s={}", args.duration_s));
    let scenario = crate::scenario::load(&args.input.scenario, &sets)?;
    let mut cases = select(&args.cases)?;
    if args.cases.is_empty() {
        // The per-magnet gap cases cover magnets 0..4; a smaller car has fewer.
        let k = scenario.vehicle.magnet_positions_m.len() as u32;
        cases.retain(|c| c.fault.magnet.is_none_or(|m| m < k));
    }
    if args.negative_control {
        cases.push(cases::negative_control());
    }
    let out = OutDir::prepare(&args.out, FAULT_FILES, args.force, &[&args.input.scenario])?;
    let opts = MatrixOptions {
        links: args.links.clone(),
        controller_exe: args.controller_exe.clone(),
    };
    let results = fault_matrix::run_matrix(&scenario, &cases, &opts, |r| {
        eprintln!(
            "host-sim faults: {:<22} {:<13} {} ({:.1} s)",
            r.case,
            r.link,
            report::verdict(r),
            r.wall_s
        );
    });
    let doc = report::report(scenario.name.as_str(), &results);
    let md = crate::report::markdown::render(&doc);
    out.write_atomic("faults.xml", report::junit(&results).as_bytes())?;
    out.write_atomic("faults.md", md.as_bytes())?;
    let html = crate::report::html::render(&doc, out.path());
    out.write_atomic("report.html", html.as_bytes())?;
    println!("{}", md.split("\n## Checks").next().unwrap_or(&md));
    let failed: Vec<String> = results
        .iter()
        .filter(|r| !r.passed() && r.case != "negative_control")
        .map(|r| format!("{} on {}", r.case, r.link))
        .collect();
    let control_passed = results
        .iter()
        .any(|r| r.case == "negative_control" && r.passed());
    if control_passed {
        bail!("the negative control passed: the matrix cannot tell a failing expectation");
    }
    if !failed.is_empty() {
        return Err(RunExit::CasesFailed {
            cases: failed,
            dir: args.out.display().to_string(),
        }
        .into());
    }
    Ok(())
}
