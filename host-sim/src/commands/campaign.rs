//! `host-sim campaign plan|run|merge`: Monte Carlo campaigns, sharded for Slurm job arrays or
//! Kubernetes Indexed Jobs, merged with percentiles (see [`crate::campaign`]).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};

use crate::batch::default_jobs;
use crate::campaign::{Campaign, Shard, merge, report, run_shard, shard, stats};

/// Arguments of `host-sim campaign`.
#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(clap::Subcommand, Debug)]
enum Cmd {
    /// Print the case count and a CPU-time estimate from a short calibration.
    Plan {
        /// Campaign spec TOML.
        spec: PathBuf,
        /// Cases timed for the estimate (spread evenly over the campaign).
        #[arg(long, default_value_t = 8)]
        calibrate: u64,
    },
    /// Run the cases k with k mod N = I (resumes: finished cases are skipped).
    Run {
        /// Campaign spec TOML.
        spec: PathBuf,
        /// `I/N`, or `auto` (Slurm array or Kubernetes Indexed Job environment).
        #[arg(long, default_value = "0/1")]
        shard: String,
        /// Campaign directory (shared by all shards; on a cluster, on a shared filesystem).
        #[arg(long)]
        out: PathBuf,
        /// Parallel cases in this process (default: the machine's cores).
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Check every shard under DIR and write the campaign table, percentiles, plot and report.
    Merge {
        /// Campaign directory.
        dir: PathBuf,
    },
}

/// Run the subcommand.
pub fn execute(args: Args) -> Result<()> {
    match args.cmd {
        Cmd::Plan { spec, calibrate } => plan(&spec, calibrate),
        Cmd::Run {
            spec,
            shard,
            out,
            jobs,
        } => {
            let campaign = Campaign::load(&spec)?;
            let shard = Shard::parse(&shard)?;
            let jobs = jobs.unwrap_or_else(default_jobs).max(1);
            let r = run_shard(&campaign, shard, &out, jobs)?;
            println!(
                "campaign {} shard {}/{}: {} cases owned, {} finished earlier, {} run now in {:.2} s on {} jobs ({:.1} cases per CPU-second, {:.1} CPU-s; campaign machinery {:.1} % of the CPU time); {}",
                campaign.name,
                shard.index,
                shard.count,
                r.owned,
                r.resumed,
                r.ran,
                r.wall_s,
                jobs,
                r.cases_per_cpu_s(),
                r.process_cpu_s,
                100.0 * r.overhead(),
                r.dir.display()
            );
            Ok(())
        }
        Cmd::Merge { dir } => {
            let merged = merge::collect(&dir)?;
            let groups = stats::groups(&merged);
            report::write_all(&dir, &merged, &groups)?;
            println!(
                "campaign {}: merged {} cases from {} shard(s) into {} groups; wrote {}",
                merged.manifest.campaign,
                merged.rows.len(),
                merged.shards.len(),
                groups.len(),
                report::FILES.join(", ")
            );
            Ok(())
        }
    }
}

fn plan(spec: &std::path::Path, calibrate: u64) -> Result<()> {
    let campaign = Campaign::load(spec)?;
    let n = campaign.case_count();
    println!(
        "campaign {}: {} cases, digest {}",
        campaign.name, n, campaign.digest
    );
    for a in &campaign.axes {
        println!("  axis {} : {} values", a.key, a.values.len());
    }
    println!(
        "  scenarios: {}",
        campaign
            .scenarios
            .iter()
            .map(|s| s.label.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    );
    let k = calibrate.clamp(1, n);
    let start = Instant::now();
    let mut times = Vec::new();
    for j in 0..k {
        let id = j * n / k;
        let case = campaign.case(id).context("case id out of range")?;
        let (_, time) = shard::run_case(&campaign, &case);
        times.push(time.cpu_s);
    }
    let mean = times.iter().sum::<f64>() / times.len() as f64;
    let cpu_s = mean * n as f64;
    let cores = default_jobs();
    println!(
        "  calibration: {k} cases in {:.2} s wall, {:.4} CPU-s per case (min {:.4}, max {:.4})",
        start.elapsed().as_secs_f64(),
        mean,
        times.iter().copied().fold(f64::INFINITY, f64::min),
        times.iter().copied().fold(0.0, f64::max)
    );
    println!(
        "  estimate: {:.0} CPU-s ({:.2} CPU-h); {:.0} s wall on this machine's {cores} cores",
        cpu_s,
        cpu_s / 3600.0,
        cpu_s / cores as f64
    );
    Ok(())
}
