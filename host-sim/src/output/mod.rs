//! Outputs of a run: `summary.json`, `timeseries.csv`, PNG plots, and the one-line result.
//!
//! [`write_run`] writes everything a [`RunResult`] holds, also for a failed run (the summary then
//! says `"status": "failed"` and carries the error), so nothing recorded is lost.

pub mod mcap_log;
pub mod plots;

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use maglev_plant::{Event, Metrics};
use maglev_shared::config::{EstimatorForm, LoopForm, Scenario};

use crate::link::LinkStats;
use crate::runner::{Lateness, RunResult};

/// The content of `summary.json`.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Summary {
    /// `ok` or `failed`.
    pub status: &'static str,
    /// The failure, when `status` is `failed`.
    pub error: Option<String>,
    /// Scenario name.
    pub scenario: String,
    /// Running speed v [km/h].
    pub speed_kmh: f64,
    /// Seed of the random processes.
    pub seed: u64,
    /// a_v,max = max |ü_v + d_k θ̈_v| over ticks and magnets [m/s²] (Eq. 31).
    pub a_v_max_mps2: f64,
    /// Largest |mid-span acceleration| of any span, all modes [m/s²] (NOTES #20).
    pub a_mid_max_mps2: f64,
    /// The same, modes ≤ 100 Hz only [m/s²] (NOTES #20).
    pub a_mid_max_le100hz_mps2: f64,
    /// Largest |ü_v| at the car's midpoint [m/s²] (Figs. 20–21).
    pub a_car_mid_max_mps2: f64,
    /// Largest |mid-span deflection| of any span [m].
    pub mid_disp_max_m: f64,
    /// Smallest gap of any magnet [m].
    pub gap_min_m: f64,
    /// Largest gap of any magnet [m].
    pub gap_max_m: f64,
    /// Largest |LQR force| [N].
    pub lqr_force_max_n: f64,
    /// g_max/f0 (Fig. 19).
    pub g_max_over_f0: f64,
    /// Plant events (contact, gap band, non-convergence, non-finite, bad command).
    pub events: Vec<Event>,
    /// Plant steps whose corrector did not converge.
    pub not_converged_steps: u64,
    /// Ticks completed.
    pub ticks: u64,
    /// Ticks of the whole run.
    pub ticks_planned: u64,
    /// The run stopped early on a stopping event.
    pub stopped_by_event: bool,
    /// Link used.
    pub link: String,
    /// `lockstep` or `realtime`.
    pub mode: &'static str,
    /// Wall time of the tick loop [s].
    pub wall_s: f64,
    /// Simulated time per wall time.
    pub realtime_factor: f64,
    /// The link's counters.
    pub link_stats: LinkStats,
    /// Realtime only: lateness and missed ticks.
    pub lateness: Option<Lateness>,
    /// iceoryx2 service name, when used.
    pub service: Option<String>,
    /// How the loop was closed: `sampled` or `paper`.
    pub loop_form: &'static str,
    /// What loaded the girder: `physical` or `paper` (Eq. 18, NOTES #11).
    pub guideway_load_form: &'static str,
    /// Modal integration scheme (NOTES #20).
    pub modal_scheme: &'static str,
    /// Plant integration step [s].
    pub plant_step_s: f64,
    /// Source of the LQR's state: `measured` or `ideal`.
    pub estimator: &'static str,
    /// χ of the LQR (0 = off) [N/m] (Eq. 15).
    pub lqr_chi: f64,
    /// Wind and aerodynamic forces on.
    pub wind_enabled: bool,
    /// Track irregularity on.
    pub irregularity_enabled: bool,
}

impl Summary {
    /// The summary of a run of `scenario`.
    pub fn new(scenario: &Scenario, r: &RunResult) -> Self {
        let m: Metrics = r.plant.metrics();
        let rec = r.plant.recording();
        let sim_s = r.ticks as f64 * scenario.sim.control_period_s;
        Self {
            status: if r.error.is_some() { "failed" } else { "ok" },
            error: r.error.clone(),
            scenario: scenario.name.as_str().to_string(),
            speed_kmh: scenario.speed_kmh,
            seed: scenario.seed,
            a_v_max_mps2: m.a_v_max_mps2,
            a_mid_max_mps2: m.a_mid_max_mps2,
            a_mid_max_le100hz_mps2: m.a_mid_max_le100hz_mps2,
            a_car_mid_max_mps2: m.a_mid_max_midpoint_mps2,
            mid_disp_max_m: m.mid_disp_max_m,
            gap_min_m: m.gap_min_m,
            gap_max_m: m.gap_max_m,
            lqr_force_max_n: m.lqr_force_max_n,
            g_max_over_f0: m.g_max_over_f0,
            events: m.events,
            not_converged_steps: m.not_converged_steps,
            ticks: r.ticks,
            ticks_planned: r.ticks_planned,
            stopped_by_event: r.stopped_by_event,
            link: r.link.clone(),
            mode: r.mode.as_str(),
            wall_s: r.wall_s,
            realtime_factor: if r.wall_s > 0.0 {
                sim_s / r.wall_s
            } else {
                0.0
            },
            link_stats: r.link_stats,
            lateness: r.lateness,
            service: r.service.clone(),
            loop_form: match scenario.controller.loop_form {
                LoopForm::Sampled => "sampled",
                LoopForm::Paper => "paper",
            },
            guideway_load_form: rec.load_form,
            modal_scheme: rec.modal_scheme,
            plant_step_s: rec.plant_step_s,
            estimator: match scenario.controller.estimator {
                EstimatorForm::Measured => "measured",
                EstimatorForm::Ideal => "ideal",
            },
            lqr_chi: scenario.controller.lqr.chi,
            wind_enabled: scenario.wind.enabled,
            irregularity_enabled: scenario.irregularity.enabled,
        }
    }

    /// The one-line result printed at the end of a run.
    pub fn one_line(&self) -> String {
        let status = match &self.error {
            None => "ok".to_string(),
            Some(e) => format!("FAILED ({e})"),
        };
        let mut line = format!(
            "{} {:.0} km/h {} {}: {status}; {}/{} ticks in {:.2} s ({:.0}x real time); \
             a_v,max {:.4} m/s² ({:.4} g); gap {:.2}..{:.2} mm; mid-span disp {:.2} mm, acc {:.3} m/s²; \
             {} events",
            self.scenario,
            self.speed_kmh,
            self.link,
            self.mode,
            self.ticks,
            self.ticks_planned,
            self.wall_s,
            self.realtime_factor,
            self.a_v_max_mps2,
            self.a_v_max_mps2 / maglev_shared::GRAVITY_MPS2,
            self.gap_min_m * 1e3,
            self.gap_max_m * 1e3,
            self.mid_disp_max_m * 1e3,
            self.a_mid_max_mps2,
            self.events.len()
        );
        if let Some(l) = &self.lateness {
            line.push_str(&format!(
                "; lateness p50 {:.1} µs p99 {:.1} µs max {:.0} µs, {} missed ticks, {} late commands",
                l.p50_us, l.p99_us, l.max_us, l.missed_ticks, l.late_commands
            ));
        }
        line
    }
}

/// Files written by [`write_run`].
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

/// Write `summary.json`, `timeseries.csv`, `samples.mcap` and the plots of a run into `dir`
/// (created).
/// Plot failures do not lose the data: they are reported after the data files are written.
pub fn write_run(dir: &Path, scenario: &Scenario, r: &RunResult) -> Result<(Summary, Written)> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create output directory `{}`", dir.display()))?;
    let summary = Summary::new(scenario, r);
    let summary_path = dir.join("summary.json");
    let json = serde_json::to_string_pretty(&summary).context("serialising summary.json")?;
    std::fs::write(&summary_path, json + "\n")
        .with_context(|| format!("cannot write `{}`", summary_path.display()))?;
    let ts_path = dir.join("timeseries.csv");
    write_timeseries(&ts_path, r)
        .with_context(|| format!("cannot write `{}`", ts_path.display()))?;
    let mcap = dir.join("samples.mcap");
    mcap_log::write(&mcap, &r.records, scenario.sim.control_period_s)?;
    let plots = write_plots(dir, r)?;
    Ok((
        summary,
        Written {
            summary: summary_path,
            timeseries: ts_path,
            plots,
            mcap,
        },
    ))
}

/// `timeseries.csv`: every column of the plant's recording (row i at t = i·Δt), then the
/// link-side columns of the command that drove the step ending at row i: its status bits, its
/// LQR force, the lateness of its tick [µs] and whether it was late (replaced by the previous).
/// Row 0 (t = 0) has no command: those cells are empty. Floats are written in Rust's
/// shortest round-trip form, so equal files mean bit-identical runs.
pub fn write_timeseries(path: &Path, r: &RunResult) -> Result<()> {
    let rec = r.plant.recording();
    let mut w = BufWriter::new(File::create(path)?);
    let names = rec.names();
    let cols = rec.columns();
    let mut header = names.join(",");
    header.push_str(",cmd_tick,cmd_status,cmd_lqr_force_n,lateness_us,command_late\n");
    w.write_all(header.as_bytes())?;
    let rows = rec.len();
    let mut line = String::with_capacity(64 * names.len());
    for i in 0..rows {
        line.clear();
        for (j, c) in cols.iter().enumerate() {
            if j > 0 {
                line.push(',');
            }
            if let Some(v) = c.get(i) {
                push_f64(&mut line, *v);
            }
        }
        match i.checked_sub(1).and_then(|n| r.records.get(n)) {
            Some(t) => {
                use std::fmt::Write as _;
                let _ = write!(
                    line,
                    ",{},{},{},{},{}",
                    t.command.tick,
                    t.command.status,
                    t.command.lqr_force_n,
                    t.lateness_ns as f64 / 1000.0,
                    u8::from(t.command_late)
                );
            }
            None => line.push_str(",,,,,"),
        }
        line.push('\n');
        w.write_all(line.as_bytes())?;
    }
    w.flush()?;
    Ok(())
}

fn push_f64(s: &mut String, v: f64) {
    use std::fmt::Write as _;
    if v.is_finite() {
        // Both forms are Rust's shortest round-trip representation; the exponent form keeps
        // tiny and huge values short.
        let a = v.abs();
        if a == 0.0 || (1e-4..1e15).contains(&a) {
            let _ = write!(s, "{v}");
        } else {
            let _ = write!(s, "{v:e}");
        }
    } else {
        s.push_str("nan");
    }
}

/// The PNG plots: car midpoint acceleration and Eq. 31 magnet accelerations, gaps, mid-span
/// deflections (and, for realtime runs, tick lateness).
pub fn write_plots(dir: &Path, r: &RunResult) -> Result<Vec<PathBuf>> {
    use plots::{Series, time_history};
    let rec = r.plant.recording();
    let c = &rec.cols;
    let t = rec.col(c.t);
    let mut out = Vec::new();
    if t.len() < 2 {
        return Ok(out);
    }
    let p = dir.join("car_acceleration.png");
    let mut s = vec![Series {
        name: "midpoint ü_v".into(),
        values: rec.col(c.u[2]),
    }];
    for k in 0..c.magnets {
        s.push(Series {
            name: format!("magnet {} (Eq. 31)", k + 1),
            values: rec.col(c.accel_magnet + k),
        });
    }
    time_history(&p, "Car-body vertical acceleration", "a [m/s²]", t, &s)?;
    out.push(p);

    let p = dir.join("gaps.png");
    let mm = |col: usize| -> Vec<f64> { rec.col(col).iter().map(|v| v * 1e3).collect() };
    let gaps_mm: Vec<Vec<f64>> = (0..c.magnets).map(|k| mm(c.gap + k)).collect();
    let s: Vec<Series> = gaps_mm
        .iter()
        .enumerate()
        .map(|(k, v)| Series {
            name: format!("h{} ", k + 1),
            values: v,
        })
        .collect();
    time_history(&p, "Levitation gaps h_k (Eq. 2)", "gap [mm]", t, &s)?;
    out.push(p);

    if c.spans > 0 {
        let p = dir.join("midspan_deflection.png");
        let disp_mm: Vec<Vec<f64>> = (0..c.spans).map(|j| mm(c.mid_disp + j)).collect();
        let s: Vec<Series> = disp_mm
            .iter()
            .enumerate()
            .map(|(j, v)| Series {
                name: if c.spans <= 8 {
                    format!("span {}", j + 1)
                } else {
                    String::new()
                },
                values: v,
            })
            .collect();
        time_history(
            &p,
            "Mid-span deflection of every span (u_j at L/2, positive up)",
            "deflection [mm]",
            t,
            &s,
        )?;
        out.push(p);
    }

    if r.lateness.is_some() && !r.records.is_empty() {
        let p = dir.join("lateness.png");
        let lt: Vec<f64> = (0..r.records.len()).map(|i| i as f64 * 1e-3).collect();
        let lv: Vec<f64> = r
            .records
            .iter()
            .map(|x| x.lateness_ns as f64 / 1e3)
            .collect();
        time_history(
            &p,
            "Realtime: tick start lateness past the deadline",
            "lateness [µs]",
            &lt,
            &[Series {
                name: String::new(),
                values: &lv,
            }],
        )?;
        out.push(p);
    }
    Ok(out)
}
