//! The study's tables: Markdown + CSV.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};

use super::checks::{self, Failure, Vehicle};
use super::{Case, Outcome};

fn mm(x: f64) -> String {
    if x.is_finite() {
        format!("{:.2}", x * 1e3)
    } else {
        "–".into()
    }
}

fn num(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.3}")
    } else {
        "–".into()
    }
}

/// One row of the grid table: the worst figures of the runs of a vehicle × speed band × U.
#[derive(Default)]
struct Row {
    runs: usize,
    h0: f64,
    gap_min: f64,
    gap_max: f64,
    mean_worst: f64,
    a_max: f64,
    contacts: usize,
    trips: usize,
    failed_runs: usize,
    reasons: BTreeMap<String, usize>,
}

fn reason_kind(f: &Failure) -> String {
    match f {
        Failure::RunFailed(_) => "run failed",
        Failure::Contact => "contact",
        Failure::Trip => "trip",
        Failure::GapBelowHalf(_) => "gap < 0.5 h0",
        Failure::MeanOff(_) => "mean off > 1 %",
        Failure::MeanOutOfReach(..) => "mean off > 1 %, out of reach for any rigid car",
        Failure::Ride(_) => "a_v,max > 0.49",
        Failure::Band25(..) => "outside h0 ± 25 %",
        Failure::EdsAccel(_) => "a_v,max > 0.15",
        Failure::OverBound(_) => "> 1.5× bound",
        Failure::NoBound => "no bound",
    }
    .to_string()
}

fn write_file(dir: &Path, name: &str, text: &str) -> Result<()> {
    let p = dir.join(name);
    std::fs::write(&p, text).with_context(|| format!("cannot write `{}`", p.display()))
}

/// Write every table; returns the Markdown report.
pub fn write_all(
    dir: &Path,
    cases: &[Case],
    out: &[Outcome],
    sets: &[String],
    wall_s: f64,
) -> Result<String> {
    let mut md = String::new();
    let law = if sets.is_empty() {
        "the scenarios' own".to_string()
    } else {
        format!("`--set {}`", sets.join(" --set "))
    };
    let _ = writeln!(
        md,
        "# Levitation grid (issue 10 \"Done when\")\n\n{} runs in {:.0} s wall; settings: {law}.\n",
        cases.len(),
        wall_s
    );
    md.push_str(&grid_table(dir, cases, out)?);
    md.push_str(&bound_table(dir, cases, out)?);
    md.push_str(&robustness_table(dir, cases, out)?);
    runs_csv(dir, cases, out)?;
    write_file(dir, "levitation.md", &md)?;
    Ok(md)
}

fn grid_table(dir: &Path, cases: &[Case], out: &[Outcome]) -> Result<String> {
    let mut rows: BTreeMap<(Vehicle, i64, i64), Row> = BTreeMap::new();
    for (c, o) in cases.iter().zip(out).filter(|(c, _)| c.variant == "grid") {
        let (lo, _) = checks::speed_band(c.scenario.speed_kmh);
        let u = c.wind_mps();
        let r = rows
            .entry((c.vehicle, lo as i64, u as i64))
            .or_insert_with(|| Row {
                gap_min: f64::INFINITY,
                gap_max: f64::NEG_INFINITY,
                mean_worst: f64::NAN,
                ..Row::default()
            });
        let f = &o.fig;
        r.runs += 1;
        r.h0 = f.h0_m;
        r.gap_min = r.gap_min.min(f.gap_min_m);
        r.gap_max = r.gap_max.max(f.gap_max_m);
        if r.mean_worst.is_nan() || (f.mean_last_s_m - f.h0_m).abs() > (r.mean_worst - f.h0_m).abs()
        {
            r.mean_worst = f.mean_last_s_m;
        }
        r.a_max = r.a_max.max(f.a_v_max_mps2);
        r.contacts += usize::from(f.contact);
        r.trips += usize::from(f.trip);
        let fails = checks::check(c.vehicle, c.scenario.speed_kmh, u, f, false);
        r.failed_runs += usize::from(!fails.is_empty());
        for k in fails.iter().map(reason_kind) {
            *r.reasons.entry(k).or_default() += 1;
        }
    }
    let mut md = String::from(
        "## Grid: worst over speeds in the band, seeds\n\n\
         | vehicle | speed band [km/h] | U [m/s] | runs | h0 [mm] | smallest gap [mm] | largest gap [mm] | last-second mean (worst) [mm] | a_v,max [m/s²] | contacts | trips | failing runs | verdict | why (runs) |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut csv = String::from(
        "vehicle,band_lo_kmh,band_hi_kmh,wind_mps,runs,h0_m,gap_min_m,gap_max_m,mean_last_s_worst_m,a_v_max_mps2,contacts,trips,failing_runs,pass,reasons\n",
    );
    for ((v, lo, u), r) in &rows {
        let hi = checks::speed_band(*lo as f64).1;
        let why: Vec<String> = r
            .reasons
            .iter()
            .map(|(k, n)| format!("{k} ({n})"))
            .collect();
        let pass = r.failed_runs == 0;
        let _ = writeln!(
            md,
            "| {} | {lo}–{hi} | {u} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            v.name(),
            r.runs,
            mm(r.h0),
            mm(r.gap_min),
            mm(r.gap_max),
            mm(r.mean_worst),
            num(r.a_max),
            r.contacts,
            r.trips,
            r.failed_runs,
            if pass { "PASS" } else { "FAIL" },
            why.join(", ")
        );
        let _ = writeln!(
            csv,
            "{},{lo},{hi},{u},{},{:e},{:e},{:e},{:e},{:e},{},{},{},{},\"{}\"",
            v.name(),
            r.runs,
            r.h0,
            r.gap_min,
            r.gap_max,
            r.mean_worst,
            r.a_max,
            r.contacts,
            r.trips,
            r.failed_runs,
            pass,
            why.join("; ")
        );
    }
    write_file(dir, "levitation.csv", &csv)?;
    md.push('\n');
    Ok(md)
}

fn bound_table(dir: &Path, cases: &[Case], out: &[Outcome]) -> Result<String> {
    let mut md = String::from(
        "## Beside the rigid-car bound (U = 15 m/s, first seed; every seed at 600 km/h)\n\n\
         The half-band bound, and the floor of the last-second mean: the smallest worst \
         per-magnet |mean gap over the last second − h0| any rigid car reaches on the run's own \
         track at the run's a_v,max (`bound::min_last_mean`), alone and with every gap also \
         within the run's half-band. \"out of reach\" only where that floor is over 1 % of h0.\n\n\
         | vehicle | speed [km/h] | seed | run half-band [mm] | run a_v,max [m/s²] | bound at the run's a_v,max [mm] | run / bound | bound at 0.49 m/s² [mm] | run last-second mean − h0 [mm] | floor [mm] | floor within the run's band [mm] | 1 % of h0 [mm] | last-second mean |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut csv = String::from(
        "vehicle,speed_kmh,seed,run_half_band_m,run_a_v_max_mps2,bound_at_run_accel_m,ratio,bound_at_0p49_m,run_mean_off_m,mean_floor_m,mean_floor_in_band_m,one_percent_h0_m\n",
    );
    for (c, o) in cases.iter().zip(out).filter(|(c, _)| c.with_bound) {
        let f = &o.fig;
        let b = f.bound_half_band_m.unwrap_or(f64::NAN);
        let r = f.half_band_m / b;
        let b49 = o.bound_at_ride_m.unwrap_or(f64::NAN);
        let off = f.mean_last_s_m - f.h0_m;
        let floor = f.mean_floor_m.unwrap_or(f64::NAN);
        let floor_band = f.mean_floor_band_m.unwrap_or(f64::NAN);
        let tol = 0.01 * f.h0_m;
        let verdict = if off.abs() <= tol {
            "within 1 %"
        } else if floor > tol {
            "out of reach for any rigid car"
        } else if floor.is_finite() {
            "missed, reachable"
        } else {
            "missed (no floor)"
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {verdict} |",
            c.vehicle.name(),
            c.scenario.speed_kmh,
            c.scenario.seed,
            mm(f.half_band_m),
            num(f.a_v_max_mps2),
            mm(b),
            num(r),
            mm(b49),
            mm(off),
            mm(floor),
            mm(floor_band),
            mm(tol),
        );
        let _ = writeln!(
            csv,
            "{},{},{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
            c.vehicle.name(),
            c.scenario.speed_kmh,
            c.scenario.seed,
            f.half_band_m,
            f.a_v_max_mps2,
            b,
            r,
            b49,
            off,
            floor,
            floor_band,
            tol
        );
    }
    write_file(dir, "bound.csv", &csv)?;
    md.push('\n');
    Ok(md)
}

fn robustness_table(dir: &Path, cases: &[Case], out: &[Outcome]) -> Result<String> {
    let mut md = String::from(
        "## Robustness (U = 15 m/s; pass = no contact, no trip; cost = half-band − nominal's)\n\n\
         | vehicle | speed [km/h] | variant | gaps [mm] | half-band [mm] | cost [mm] | a_v,max [m/s²] | contact | trip | verdict |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut csv = String::from(
        "vehicle,speed_kmh,variant,gap_min_m,gap_max_m,half_band_m,cost_m,a_v_max_mps2,contact,trip,pass,error\n",
    );
    let nominal: BTreeMap<(Vehicle, i64), f64> = cases
        .iter()
        .zip(out)
        .filter(|(c, _)| c.variant == "nominal")
        .map(|(c, o)| ((c.vehicle, c.scenario.speed_kmh as i64), o.fig.half_band_m))
        .collect();
    for (c, o) in cases.iter().zip(out).filter(|(c, _)| c.variant != "grid") {
        let f = &o.fig;
        let v = c.scenario.speed_kmh;
        let cost = nominal
            .get(&(c.vehicle, v as i64))
            .map(|n| f.half_band_m - n)
            .unwrap_or(f64::NAN);
        let fails = checks::check(c.vehicle, v, c.wind_mps(), f, true);
        let pass = fails.is_empty();
        let _ = writeln!(
            md,
            "| {} | {v} | {} | {}–{} | {} | {} | {} | {} | {} | {} |",
            c.vehicle.name(),
            c.variant,
            mm(f.gap_min_m),
            mm(f.gap_max_m),
            mm(f.half_band_m),
            mm(cost),
            num(f.a_v_max_mps2),
            f.contact,
            f.trip,
            if pass { "PASS" } else { "FAIL" }
        );
        let _ = writeln!(
            csv,
            "{},{v},\"{}\",{:e},{:e},{:e},{:e},{:e},{},{},{},\"{}\"",
            c.vehicle.name(),
            c.variant,
            f.gap_min_m,
            f.gap_max_m,
            f.half_band_m,
            cost,
            f.a_v_max_mps2,
            f.contact,
            f.trip,
            pass,
            f.error
                .as_ref()
                .map(ToString::to_string)
                .unwrap_or_default()
                .replace('"', "'")
        );
    }
    write_file(dir, "robustness.csv", &csv)?;
    md.push('\n');
    Ok(md)
}

fn runs_csv(dir: &Path, cases: &[Case], out: &[Outcome]) -> Result<()> {
    let mut csv = String::from(
        "vehicle,variant,speed_kmh,wind_mps,seed,link,h0_m,gap_min_m,gap_max_m,mean_last_s_m,a_v_max_mps2,half_band_m,contact,trip,bound_half_band_m,bound_at_0p49_m,mean_floor_m,mean_floor_in_band_m,wall_s,failures\n",
    );
    for (c, o) in cases.iter().zip(out) {
        let f = &o.fig;
        let fails: Vec<String> = checks::check(
            c.vehicle,
            c.scenario.speed_kmh,
            c.wind_mps(),
            f,
            c.variant != "grid",
        )
        .iter()
        .map(|x| x.to_string().replace('"', "'"))
        .collect();
        let _ = writeln!(
            csv,
            "{},\"{}\",{},{},{},{},{:e},{:e},{:e},{:e},{:e},{:e},{},{},{:e},{:e},{:e},{:e},{:.2},\"{}\"",
            c.vehicle.name(),
            c.variant,
            c.scenario.speed_kmh,
            c.wind_mps(),
            c.scenario.seed,
            c.link,
            f.h0_m,
            f.gap_min_m,
            f.gap_max_m,
            f.mean_last_s_m,
            f.a_v_max_mps2,
            f.half_band_m,
            f.contact,
            f.trip,
            f.bound_half_band_m.unwrap_or(f64::NAN),
            o.bound_at_ride_m.unwrap_or(f64::NAN),
            f.mean_floor_m.unwrap_or(f64::NAN),
            f.mean_floor_band_m.unwrap_or(f64::NAN),
            o.wall_s,
            fails.join("; ")
        );
    }
    write_file(dir, "runs.csv", &csv)
}
