//! `host-sim levitation --out DIR [--quick] [--set …]`: the issue 10 "Done when" grid.
//!
//! EMS-MG, EDS-MG and TR06 (`hil-configs/*.toml`, with the `--set` overrides, e.g.
//! `controller.law=gap`) at 150–600 km/h in 10 km/h steps, U ∈ {0, 15, 40} m/s (U = 0: calm
//! air, the car's own speed only), 5 seeds, plus the robustness list (each `plant_error` ±20 %
//! one at a time and every ±20 % corner; sensor noise; 1 % CAN frame loss on `can-loopback`;
//! one amplifier dead for the K = 4 vehicle) at 300 and 600 km/h, U = 15, seed 1. Runs go in
//! parallel over threads; each is reduced to its [`checks::Figures`] in its worker; the runs
//! at U = 15 (first seed) of every vehicle also get the rigid-car bound ([`crate::bound`]) at
//! their own a_v,max and at 0.49 m/s², and the floor of the last-second mean at their a_v,max
//! ([`crate::bound::min_last_mean`], alone and within the run's half-band). Writes
//! `levitation.md` and `levitation.csv` (per vehicle × speed band × U, pass/fail against the
//! bands), `runs.csv` (every run), `robustness.csv` and `bound.csv` (the bound and the floor
//! beside each vehicle and speed).

pub mod checks;
mod report;

use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use maglev_scenario::{FaultConfig, FaultKind, Scenario, ValidScenario};

use crate::batch::default_jobs;
use crate::bound::{self, BoundOptions, Track};
use crate::runner::{LinkSpec, RunOptions, RunResult, run_scenario};
use checks::{Figures, RunFailure, Vehicle};

/// Arguments of `host-sim levitation`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output directory (created).
    #[arg(long)]
    pub out: PathBuf,
    /// A reduced grid: 150, 300, 450, 600 km/h, one seed, robustness at 300 km/h with two
    /// corners.
    #[arg(long)]
    pub quick: bool,
    /// Override a field of every scenario, e.g. `--set controller.law=gap` (repeatable).
    #[arg(long = "set")]
    pub sets: Vec<String>,
    /// Directory of `ems-mg.toml`, `eds-mg.toml`, `tr06.toml`.
    #[arg(long, default_value = "hil-configs")]
    pub configs: PathBuf,
    /// Speeds `start:stop:step` [km/h] (default: 150:600:10, quick: 150:600:150).
    #[arg(long)]
    pub speeds: Option<String>,
    /// Seeds per point (default 5, quick 1); seed s is the scenario's seed + s.
    #[arg(long)]
    pub seeds: Option<u64>,
    /// Only these vehicles (comma separated: ems-mg, eds-mg, tr06).
    #[arg(long, value_delimiter = ',')]
    pub vehicles: Vec<String>,
    /// Skip the robustness list.
    #[arg(long)]
    pub no_robustness: bool,
    /// Solve the bound on every N-th tick (1 = the control period; see `host-sim bound`).
    #[arg(long, default_value_t = 5)]
    pub bound_step_ticks: usize,
    /// Parallel runs (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
}

/// One run of the study.
#[derive(Clone, Debug)]
pub struct Case {
    /// Which vehicle.
    pub vehicle: Vehicle,
    /// "grid", or the robustness variant's name.
    pub variant: String,
    /// The scenario (speed, wind, seed and the variant applied), validated when the case is
    /// made.
    pub scenario: ValidScenario,
    /// The link (can-loopback for frame loss, inproc otherwise).
    pub link: LinkSpec,
    /// Compute the bound beside it.
    pub with_bound: bool,
}

impl Case {
    /// U [m/s] (0 in calm air).
    pub fn wind_mps(&self) -> f64 {
        let w = &self.scenario.wind;
        if w.enabled { w.mean_speed_mps } else { 0.0 }
    }
}

/// What one case gave.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The figures the bands are about.
    pub fig: Figures,
    /// EMS-MG with the bound: the bound's half-band at 0.49 m/s² [m].
    pub bound_at_ride_m: Option<f64>,
    /// Wall time [s].
    pub wall_s: f64,
}

/// Run the subcommand.
pub fn execute(args: Args) -> Result<()> {
    let start = Instant::now();
    let vehicles: Vec<Vehicle> = if args.vehicles.is_empty() {
        Vehicle::ALL.to_vec()
    } else {
        args.vehicles
            .iter()
            .map(|n| {
                Vehicle::ALL
                    .into_iter()
                    .find(|v| v.name() == n.trim())
                    .with_context(|| format!("--vehicles: unknown `{n}`"))
            })
            .collect::<Result<_>>()?
    };
    if args.bound_step_ticks == 0 {
        bail!("--bound-step-ticks must be ≥ 1");
    }
    let speeds =
        crate::commands::sweep::parse_speeds(args.speeds.as_deref().unwrap_or(if args.quick {
            "150:600:150"
        } else {
            "150:600:10"
        }))?;
    let seeds = args.seeds.unwrap_or(if args.quick { 1 } else { 5 }).max(1);
    let mut cases = Vec::new();
    for &v in &vehicles {
        let path = args.configs.join(format!("{}.toml", v.name()));
        let base = crate::scenario::load(&path, &args.sets)?;
        cases.extend(grid_cases(v, &base, &speeds, seeds)?);
        if !args.no_robustness {
            let at: &[f64] = if args.quick {
                &[300.0]
            } else {
                &[300.0, 600.0]
            };
            cases.extend(robustness_cases(v, &base, at, args.quick)?);
        }
    }
    let jobs = args.jobs.unwrap_or_else(default_jobs).max(1);
    eprintln!(
        "host-sim levitation: {} runs ({} vehicles, {} speeds, U ∈ {{0, 15, 40}}, {} seeds{}) on {} threads",
        cases.len(),
        vehicles.len(),
        speeds.len(),
        seeds,
        if args.no_robustness {
            ""
        } else {
            ", robustness list"
        },
        jobs
    );
    let opts = BoundOptions {
        step_ticks: args.bound_step_ticks,
        start_at_rest: true,
    };
    let outcomes = run_all(&cases, jobs, opts);
    let wall = start.elapsed().as_secs_f64();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create `{}`", args.out.display()))?;
    let text = report::write_all(&args.out, &cases, &outcomes, &args.sets, wall)?;
    println!("{text}");
    eprintln!(
        "host-sim levitation: {} runs in {:.0} s; wrote levitation.md, levitation.csv, runs.csv, robustness.csv, bound.csv in {}",
        cases.len(),
        wall,
        args.out.display()
    );
    Ok(())
}

/// The grid: every speed × U ∈ {0, 15, 40} × seed.
pub fn grid_cases(v: Vehicle, base: &Scenario, speeds: &[f64], seeds: u64) -> Result<Vec<Case>> {
    let mut out = Vec::new();
    for &speed in speeds {
        for u in [0.0, 15.0, 40.0] {
            for s in 0..seeds {
                let mut sc = base.clone();
                sc.speed_kmh = speed;
                sc.seed = base.seed.wrapping_add(s);
                set_wind(&mut sc, u);
                out.push(Case {
                    vehicle: v,
                    variant: "grid".into(),
                    scenario: sc
                        .validate()
                        .with_context(|| format!("{} grid", v.name()))?,
                    link: LinkSpec::Inproc,
                    // The bound's target speed (600 km/h, U = 15) is checked on every seed.
                    with_bound: u == 15.0
                        && (s == 0 || (speed - checks::BOUND_SPEED_KMH).abs() < 1e-9),
                });
            }
        }
    }
    Ok(out)
}

/// U = 0: the car's own speed only (no mean wind, no turbulence), as the reproduction's calm
/// runs; otherwise the scenario's turbulent wind at mean speed U.
fn set_wind(s: &mut Scenario, u: f64) {
    s.wind.enabled = true;
    s.wind.mean_speed_mps = u;
    s.wind.turbulence = u > 0.0;
}

/// The robustness list at each speed of `at`, U = 15, the scenario's seed.
pub fn robustness_cases(v: Vehicle, base: &Scenario, at: &[f64], quick: bool) -> Result<Vec<Case>> {
    let mut variants: Vec<(String, Scenario, LinkSpec)> = Vec::new();
    let nominal = base.clone();
    variants.push(("nominal".into(), nominal.clone(), LinkSpec::Inproc));
    let scale = |s: &mut Scenario, i: usize, x: f64| *error_scale(s, i) = x;
    let names = ["mass", "kappa", "resistance", "inductance"];
    for (i, name) in names.iter().enumerate() {
        for x in [0.8, 1.2] {
            let mut s = nominal.clone();
            scale(&mut s, i, x);
            variants.push((format!("{name} ×{x}"), s, LinkSpec::Inproc));
        }
    }
    let corners: Vec<u32> = if quick {
        vec![0b0010, 0b1101] // heavy, weak magnets, high R and L / the reverse
    } else {
        (0..16).collect()
    };
    for bits in corners {
        let mut s = nominal.clone();
        let mut label = String::from("corner");
        for (i, name) in names.iter().enumerate() {
            let x = if bits & (1 << i) != 0 { 1.2 } else { 0.8 };
            scale(&mut s, i, x);
            label.push_str(&format!(" {}{x}", &name[..1]));
        }
        variants.push((label, s, LinkSpec::Inproc));
    }
    let mut s = nominal.clone();
    s.sensors.gap_noise_m = 20e-6;
    s.sensors.current_noise_a = 0.1;
    s.sensors.accel_noise_mps2 = 0.05;
    s.sensors.accel_bias_mps2 = 0.02;
    s.sensors.accel_front_bias_mps2 = -0.02;
    variants.push((
        "sensor noise (20 µm, 0.1 A, 0.05 m/s², bias 0.02, front −0.02)".into(),
        s,
        LinkSpec::Inproc,
    ));
    let mut s = nominal.clone();
    s.faults
        .push(fault(FaultKind::CanFrameLoss, None, Some(0.01), 0));
    variants.push((
        "1 % CAN frame loss (can-loopback)".into(),
        s,
        LinkSpec::CanLoopback,
    ));
    if base.magnet_count() == 4 {
        let mut s = nominal.clone();
        s.faults
            .push(fault(FaultKind::AmplifierDead, Some(1), None, 500));
        variants.push(("amplifier 2 dead from 0.5 s".into(), s, LinkSpec::Inproc));
    }
    let mut out = Vec::new();
    for &speed in at {
        for (name, s, link) in &variants {
            let mut sc = s.clone();
            sc.speed_kmh = speed;
            set_wind(&mut sc, 15.0);
            out.push(Case {
                vehicle: v,
                variant: name.clone(),
                scenario: sc
                    .validate()
                    .with_context(|| format!("{} {name}", v.name()))?,
                link: link.clone(),
                with_bound: false,
            });
        }
    }
    Ok(out)
}

/// `plant_error` field i: mass, kappa, resistance, inductance.
fn error_scale(s: &mut Scenario, i: usize) -> &mut f64 {
    let e = &mut s.plant_error;
    match i {
        0 => &mut e.mass_scale,
        1 => &mut e.kappa_scale,
        2 => &mut e.resistance_scale,
        _ => &mut e.inductance_scale,
    }
}

fn fault(kind: FaultKind, magnet: Option<u32>, rate: Option<f64>, start_tick: u32) -> FaultConfig {
    FaultConfig {
        kind,
        start_tick,
        duration_ticks: None,
        magnet,
        rate,
        offset_m: None,
        rms_m: None,
        delay_ticks: None,
    }
}

/// Run every case on `jobs` threads (results in input order), printing progress.
fn run_all(cases: &[Case], jobs: usize, opts: BoundOptions) -> Vec<Outcome> {
    let n = cases.len();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Outcome>>> = Mutex::new(vec![None; n]);
    let start = Instant::now();
    std::thread::scope(|scope| {
        for _ in 0..jobs.min(n.max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= n {
                        break;
                    }
                    let o = run_case(&cases[i], opts);
                    let d = done.fetch_add(1, Ordering::Relaxed) + 1;
                    let c = &cases[i];
                    eprintln!(
                        "levitation: {d}/{n} ({:.0} s) {} {} km/h U={} seed {} {}: gaps {:.2}–{:.2} mm, a_v,max {:.3}{}",
                        start.elapsed().as_secs_f64(),
                        c.vehicle.name(),
                        c.scenario.speed_kmh,
                        c.wind_mps(),
                        c.scenario.seed,
                        c.variant,
                        o.fig.gap_min_m * 1e3,
                        o.fig.gap_max_m * 1e3,
                        o.fig.a_v_max_mps2,
                        if o.fig.contact { ", CONTACT" } else { "" }
                    );
                    if let Ok(mut v) = results.lock() {
                        v[i] = Some(o);
                    }
                }
            });
        }
    });
    results
        .into_inner()
        .unwrap_or_default()
        .into_iter()
        .map(|o| {
            o.unwrap_or_else(|| Outcome {
                fig: Figures {
                    error: Some(RunFailure::NotRun),
                    ..Figures::default()
                },
                bound_at_ride_m: None,
                wall_s: 0.0,
            })
        })
        .collect()
}

/// Run one case and reduce it to its figures (and the bound, when asked).
pub fn run_case(c: &Case, opts: BoundOptions) -> Outcome {
    let start = Instant::now();
    let s = &c.scenario;
    let h0 = s.magnets.nominal_gap_m;
    let mut fig = Figures {
        h0_m: h0,
        gap_min_m: f64::NAN,
        gap_max_m: f64::NAN,
        mean_last_s_m: f64::NAN,
        a_v_max_mps2: f64::NAN,
        half_band_m: f64::NAN,
        ..Figures::default()
    };
    let mut bound_at_ride_m = None;
    match run_scenario(s, &RunOptions::new(c.link.clone())) {
        Err(e) => fig.error = Some(RunFailure::Start(std::sync::Arc::new(e))),
        Ok(r) => {
            fill_figures(&mut fig, s, &r);
            if c.with_bound && fig.error.is_none() {
                bound_at_ride_m = bound_figures(&mut fig, s, &r, opts);
            }
        }
    }
    Outcome {
        fig,
        bound_at_ride_m,
        wall_s: start.elapsed().as_secs_f64(),
    }
}

/// The bound beside a finished run (`fig`'s bound and floors); returns the bound's half-band
/// at 0.49 m/s². A failed LP leaves its figure out (and says so on stderr).
fn bound_figures(
    fig: &mut Figures,
    s: &Scenario,
    r: &RunResult,
    opts: BoundOptions,
) -> Option<f64> {
    let d: Vec<f64> = s.vehicle.magnet_positions_m.to_vec();
    let rec = r.plant.recording();
    let track = match Track::from_recording(rec, fig.h0_m, &d, s.sim.control_period_s) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("levitation: bound: {e}");
            return None;
        }
    };
    let ok = |what: &str, x: Result<f64, bound::BoundError>| match x {
        Ok(v) => Some(v),
        Err(e) => {
            eprintln!("levitation: {} {} km/h: {what}: {e}", s.name, s.speed_kmh);
            None
        }
    };
    let a = fig.a_v_max_mps2;
    if a.is_finite() && a > 0.0 {
        fig.bound_half_band_m = ok(
            "bound",
            bound::min_half_band(&track, a, opts).map(|p| p.half_band_m),
        );
        fig.mean_floor_m = ok(
            "mean floor",
            bound::min_last_mean(&track, a, LAST_WINDOW_S, None, opts).map(|p| p.mean_error_m),
        );
        fig.mean_floor_band_m = ok(
            "mean floor within the band",
            bound::min_last_mean(&track, a, LAST_WINDOW_S, Some(fig.half_band_m), opts)
                .map(|p| p.mean_error_m),
        );
    }
    ok(
        "bound at 0.49",
        bound::min_half_band(&track, checks::RIDE_LIMIT_MPS2, opts).map(|p| p.half_band_m),
    )
}

/// The window of the "mean gap over the last second" [s].
const LAST_WINDOW_S: f64 = 1.0;

/// The figures of a finished run: gap extremes, last-second means, a_v,max, contact, trip.
fn fill_figures(fig: &mut Figures, s: &Scenario, r: &RunResult) {
    let rec = r.plant.recording();
    let m = rec.metrics();
    let h0 = fig.h0_m;
    fig.gap_min_m = m.gap_min_m;
    fig.gap_max_m = m.gap_max_m;
    fig.a_v_max_mps2 = m.a_v_max_mps2;
    fig.half_band_m = (m.gap_max_m - h0).abs().max((m.gap_min_m - h0).abs());
    fig.contact = m.contact();
    fig.error = r.error.clone().map(RunFailure::Run);
    let trip = maglev_shared::status::command::TRIP;
    fig.trip = r.records.iter().any(|t| t.command.status & trip != 0);
    let c = &rec.cols;
    let rows = rec.len();
    let last = ((LAST_WINDOW_S / s.sim.control_period_s).round() as usize).clamp(1, rows.max(1));
    fig.mean_last_s_m = (0..c.magnets)
        .map(|k| {
            let g = rec.col(c.gap + k);
            let tail = &g[g.len().saturating_sub(last)..];
            tail.iter().sum::<f64>() / tail.len().max(1) as f64
        })
        .fold(f64::NAN, |worst: f64, mean| {
            if worst.is_nan() || (mean - h0).abs() > (worst - h0).abs() {
                mean
            } else {
                worst
            }
        });
}
