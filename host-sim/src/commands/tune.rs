//! `host-sim tune`: PID tuning of the levitation loop (Section 6.1, Table 3).
//!
//! Three views of the same question, side by side:
//! 1. **Ziegler–Nichols as in the paper**: K_i = K_d = 0, raise K_p and watch the average control
//!    error ē = Σ e_k / (K γ0) (Fig. 10) for a steady oscillation; K_cr is the first K_p whose
//!    oscillation neither decays nor grows, T_cr its period; then K_p = 0.6 K_cr,
//!    K_i = 1.2 K_cr/T_cr, K_d = K_cr T_cr/8. Each K_p is a closed-loop run of the plant with the
//!    firmware controller (sampled, 1 kHz), wind off as in Section 6.1; the envelope growth rate is
//!    fitted to the peaks of ē.
//! 2. **The linear model** (`analysis`): the same loop linearised (NOTES #19). P-only has a zero
//!    s¹ coefficient, so it is unstable for every K_p: there is no K_cr in this model.
//! 3. **Relay feedback (Åström–Hägglund)**: V_k = V0 ± d on the sign of e_k; the limit cycle's
//!    amplitude a and period T_u give K_u = 4 d/(π a), then the same rule. This is what a rig
//!    would do, and it finds the loop's real critical point (set by the coil and the 1 ms sample
//!    delay).
//!
//! Writes `DIR/tune.json` and `DIR/tune-zn.png` (ē against time for a few K_p, like Fig. 10).

use std::path::PathBuf;

use anyhow::{Context, Result, anyhow};
use maglev_firmware::Controller;
use maglev_plant::Plant;
use maglev_shared::config::{LoopForm, Scenario};
use maglev_shared::params::{ControllerParams, VehicleDerived};
use maglev_shared::{CommandSample, SensorSample};
use plotters::prelude::*;
use serde::Serialize;

use crate::analysis::{Gains, LinearStability, linear_stability, ziegler_nichols};

/// Arguments of `host-sim tune`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Scenario TOML.
    pub scenario: PathBuf,
    /// Override a scenario field by its TOML path (repeatable).
    #[arg(long = "set")]
    pub sets: Vec<String>,
    /// Running speed of the tuning runs [km/h] (Section 6.1: 600).
    #[arg(long, default_value_t = 600.0)]
    pub speed_kmh: f64,
    /// Proportional gains tried, `start:stop:step`.
    #[arg(long, default_value = "0.5:4:0.5")]
    pub kp: String,
    /// Length of each run [s].
    #[arg(long, default_value_t = 3.0)]
    pub duration_s: f64,
    /// Relay amplitude d [V] (around the bias V0).
    #[arg(long, default_value_t = 25.0)]
    pub relay_v: f64,
    /// Output directory.
    #[arg(long, default_value = "out/tune")]
    pub out: PathBuf,
}

/// The oscillation found in one signal.
#[derive(Clone, Debug, Serialize)]
pub struct Oscillation {
    /// Mean period between successive peaks of the same sign [s] (NaN if < 2 peaks).
    pub period_s: f64,
    /// Envelope growth rate fitted to ln|peaks| [1/s] (> 0 growing).
    pub growth_per_s: f64,
    /// Half the peak-to-peak amplitude over the last two periods.
    pub amplitude: f64,
    /// Number of peaks used.
    pub peaks: usize,
}

/// One P-only run.
#[derive(Clone, Debug, Serialize)]
pub struct PRun {
    /// K_p.
    pub kp: f64,
    /// What ē did.
    pub oscillation: Oscillation,
    /// Whether a gap reached 0 (run stopped there).
    pub contact: bool,
    /// Seconds simulated.
    pub simulated_s: f64,
    /// Linear-model largest real part [1/s].
    pub linear_growth_per_s: f64,
}

/// The report written to tune.json.
#[derive(Clone, Debug, Serialize)]
pub struct TuneReport {
    /// Scenario name.
    pub scenario: String,
    /// P-only runs.
    pub p_only: Vec<PRun>,
    /// K_cr, T_cr from the P-only runs, if a steady oscillation was found.
    pub zn_critical: Option<(f64, f64)>,
    /// Gains from the rule applied to `zn_critical`.
    pub zn_gains: Option<Gains>,
    /// Relay test: (K_u, T_u).
    pub relay_critical: Option<(f64, f64)>,
    /// Gains from the rule applied to the relay result.
    pub relay_gains: Option<Gains>,
    /// Linear stability with the scenario's own gains (Table 3 in the shipped files).
    pub scenario_gains_stability: LinearStability,
    /// Linear stability with the relay-derived gains.
    pub relay_gains_stability: Option<LinearStability>,
    /// The relay-derived gains tried in the sampled closed loop: (contact, largest |ē|).
    pub relay_gains_closed_loop: Option<(bool, f64)>,
}

fn parse_range(s: &str) -> Result<Vec<f64>> {
    let parts: Vec<&str> = s.split(':').collect();
    let bad = || anyhow!("--kp `{s}`: expected start:stop:step with step > 0");
    if parts.len() != 3 {
        return Err(bad());
    }
    let v: Vec<f64> = parts
        .iter()
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad())?;
    let (a, b, st) = (v[0], v[1], v[2]);
    if !(a.is_finite() && b.is_finite() && st.is_finite() && st > 0.0 && b >= a && a >= 0.0) {
        return Err(bad());
    }
    let n = ((b - a) / st + 1e-9).floor() as usize + 1;
    if n > 1000 {
        return Err(anyhow!("--kp `{s}`: {n} values, at most 1000"));
    }
    Ok((0..n).map(|i| a + i as f64 * st).collect())
}

/// ē = Σ e_k / (K γ0) with e_k = γ0 − i_k/h_k.
fn average_error(s: &SensorSample, k: usize, gamma0: f64) -> f64 {
    let mut sum = 0.0;
    for m in 0..k {
        let h = s.gap_m[m] as f64;
        let e = if h != 0.0 {
            gamma0 - s.current_a[m] as f64 / h
        } else {
            0.0
        };
        sum += e;
    }
    sum / (k as f64 * gamma0)
}

/// The law used for one tuning run.
enum Law {
    Pid(Box<Controller>),
    Relay {
        amplitude_v: f64,
        bias_v: f64,
        gamma0: f64,
        state: [f64; 8],
    },
}

impl Law {
    fn step(&mut self, s: &SensorSample, k: usize) -> CommandSample {
        match self {
            Law::Pid(c) => c.step(s),
            Law::Relay {
                amplitude_v,
                bias_v,
                gamma0,
                state,
            } => {
                let mut cmd = CommandSample::zeroed(k as u32);
                cmd.tick = s.tick;
                for (m, st) in state.iter_mut().enumerate().take(k) {
                    let h = s.gap_m[m] as f64;
                    let e = if h > 0.0 {
                        *gamma0 - s.current_a[m] as f64 / h
                    } else {
                        0.0
                    };
                    // relay with a small hysteresis (1e-4 of γ0) against chattering on noise
                    let eps = 1e-4 * *gamma0;
                    if e > eps {
                        *st = 1.0;
                    } else if e < -eps {
                        *st = -1.0;
                    }
                    cmd.voltage_v[m] = (*bias_v + *amplitude_v * *st) as f32;
                }
                cmd
            }
        }
    }
}

/// Run `law` on the plant of `s` for `duration_s`; returns (t, ē) and whether contact happened.
fn simulate(s: &Scenario, mut law: Law, duration_s: f64) -> Result<(Vec<f64>, Vec<f64>, bool)> {
    let mut plant = Plant::new(s).map_err(|e| anyhow!("{e}"))?;
    let d = VehicleDerived::from_scenario(s);
    let k = d.magnet_count;
    let dt = s.sim.control_period_s;
    let n = (duration_s.min(s.duration_s()) / dt).round() as usize;
    let mut t = Vec::with_capacity(n);
    let mut e = Vec::with_capacity(n);
    let mut contact = false;
    for i in 0..n {
        let sample = plant.sense();
        t.push(i as f64 * dt);
        e.push(average_error(&sample, k, d.gamma0_apm));
        if sample
            .gap_m
            .iter()
            .take(k)
            .any(|g| g.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater))
        {
            contact = true;
            break;
        }
        let cmd = law.step(&sample, k);
        plant.apply(&cmd);
        if let Err(err) = plant.advance() {
            let _ = err;
            contact = true;
            break;
        }
    }
    Ok((t, e, contact))
}

/// Period, growth and amplitude of the oscillation of `y(t)` after `skip_s`.
///
/// The signal is detrended (mean removed), then cut into half-cycles at zero crossings with a
/// hysteresis of 10 % of its RMS, so sample-to-sample noise does not count as an oscillation.
/// The period is the mean spacing of upward crossings, the growth rate a least-squares fit of
/// ln(peak |y|) of each half-cycle against its time.
pub fn analyse(t: &[f64], y: &[f64], skip_s: f64) -> Oscillation {
    let none = Oscillation {
        period_s: f64::NAN,
        growth_per_s: f64::NAN,
        amplitude: 0.0,
        peaks: 0,
    };
    let start = t.iter().position(|x| *x >= skip_s).unwrap_or(t.len());
    if y.len() < start + 8 {
        return none;
    }
    let (t, y) = (&t[start..], &y[start..]);
    let n = y.len() as f64;
    let mean = y.iter().sum::<f64>() / n;
    let rms = (y.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt();
    if !(rms > 0.0 && rms.is_finite()) {
        return none;
    }
    let band = 0.1 * rms;
    let mut sign = 0i8;
    let mut ups: Vec<f64> = Vec::new();
    let mut peaks: Vec<(f64, f64)> = Vec::new();
    let mut cur: Option<(f64, f64)> = None;
    for (ti, yi) in t.iter().zip(y) {
        let d = yi - mean;
        let s = if d > band {
            1
        } else if d < -band {
            -1
        } else {
            sign
        };
        if s != sign && sign != 0 {
            if let Some(p) = cur.take() {
                peaks.push(p);
            }
            if s > 0 {
                ups.push(*ti);
            }
        }
        if s != 0 {
            cur = match cur {
                Some((pt, pv)) if pv >= d.abs() => Some((pt, pv)),
                _ => Some((*ti, d.abs())),
            };
        }
        sign = s;
    }
    let period_s = if ups.len() >= 2 {
        (ups[ups.len() - 1] - ups[0]) / (ups.len() - 1) as f64
    } else {
        f64::NAN
    };
    let growth_per_s = if peaks.len() >= 3 {
        let n = peaks.len() as f64;
        let (mx, my) = peaks
            .iter()
            .fold((0.0, 0.0), |(a, b), (x, p)| (a + x / n, b + p.ln() / n));
        let (mut num, mut den) = (0.0, 0.0);
        for (x, p) in &peaks {
            num += (x - mx) * (p.ln() - my);
            den += (x - mx) * (x - mx);
        }
        if den > 0.0 { num / den } else { f64::NAN }
    } else {
        f64::NAN
    };
    let amplitude = peaks.iter().rev().take(4).map(|p| p.1).fold(0.0, f64::max);
    Oscillation {
        period_s,
        growth_per_s,
        amplitude,
        peaks: peaks.len(),
    }
}

fn tuning_scenario(base: &Scenario, speed_kmh: f64) -> Scenario {
    let mut s = base.clone();
    s.speed_kmh = speed_kmh;
    s.wind.enabled = false; // Section 6.1: aerodynamic forces excluded
    s.controller.lqr.chi = 0.0;
    s.controller.loop_form = LoopForm::Sampled;
    s.sim.on_contact = maglev_shared::config::EventAction::Stop;
    s
}

/// One P-only trace: (K_p, t [s], ē).
pub type Trace = (f64, Vec<f64>, Vec<f64>);

/// Run the whole procedure.
pub fn tune(base: &Scenario, args: &Args) -> Result<(TuneReport, Vec<Trace>)> {
    let (r, traces, _) = tune_with_relay_trace(base, args)?;
    Ok((r, traces))
}

/// [`tune`], also returning the relay test's (t, ē).
pub fn tune_with_relay_trace(
    base: &Scenario,
    args: &Args,
) -> Result<(
    TuneReport,
    Vec<(f64, Vec<f64>, Vec<f64>)>,
    (Vec<f64>, Vec<f64>),
)> {
    let kps = parse_range(&args.kp)?;
    let s0 = tuning_scenario(base, args.speed_kmh);
    s0.validate().map_err(|e| anyhow!("{e}"))?;
    let mut p_only = Vec::new();
    let mut traces = Vec::new();
    for &kp in &kps {
        let mut s = s0.clone();
        s.controller.kp = kp;
        s.controller.ki = 0.0;
        s.controller.kd = 0.0;
        let law = Law::Pid(Box::new(Controller::new(ControllerParams::from_scenario(
            &s,
        ))));
        let (t, e, contact) = simulate(&s, law, args.duration_s)?;
        let osc = analyse(&t, &e, 0.2);
        let lin = linear_stability(
            &s,
            Gains {
                kp,
                ki: 0.0,
                kd: 0.0,
            },
        );
        p_only.push(PRun {
            kp,
            oscillation: osc,
            contact,
            simulated_s: t.last().copied().unwrap_or(0.0),
            linear_growth_per_s: lin.max_growth_per_s(),
        });
        traces.push((kp, t, e));
    }
    // K_cr: the first K_p whose envelope neither decays nor grows faster than 5 %/period.
    let zn_critical = p_only.iter().find_map(|r| {
        let o = &r.oscillation;
        // at least three cycles, no faster than 10 ticks, envelope within ±5 % per second
        let steady = o.period_s.is_finite()
            && o.period_s > 10.0 * s0.sim.control_period_s
            && o.peaks >= 6
            && o.growth_per_s.abs() < 0.05
            && !r.contact;
        steady.then_some((r.kp, o.period_s))
    });
    let zn_gains = zn_critical.map(|(k, t)| ziegler_nichols(k, t));

    // Relay test.
    let d = VehicleDerived::from_scenario(&s0);
    let law = Law::Relay {
        amplitude_v: args.relay_v,
        bias_v: d.bias_voltage_v,
        gamma0: d.gamma0_apm,
        state: [1.0; 8],
    };
    let (t, e, _contact) = simulate(&s0, law, args.duration_s)?;
    // ē is normalised by γ0: the amplitude of e itself is a·γ0.
    let osc = analyse(&t, &e, 0.5);
    let relay_critical = (osc.period_s.is_finite() && osc.amplitude > 0.0).then(|| {
        let a_e = osc.amplitude * d.gamma0_apm;
        (
            4.0 * args.relay_v / (std::f64::consts::PI * a_e),
            osc.period_s,
        )
    });
    let relay_gains = relay_critical.map(|(k, t)| ziegler_nichols(k, t));
    let relay_gains_stability = relay_gains.map(|g| linear_stability(&s0, g));
    let relay_gains_closed_loop = match relay_gains {
        Some(g) => {
            let mut s = s0.clone();
            s.controller.kp = g.kp;
            s.controller.ki = g.ki;
            s.controller.kd = g.kd;
            let law = Law::Pid(Box::new(Controller::new(ControllerParams::from_scenario(
                &s,
            ))));
            let (_, e, contact) = simulate(&s, law, args.duration_s)?;
            Some((contact, e.iter().fold(0.0f64, |m, v| m.max(v.abs()))))
        }
        None => None,
    };
    let own = Gains {
        kp: base.controller.kp,
        ki: base.controller.ki,
        kd: base.controller.kd,
    };
    Ok((
        TuneReport {
            scenario: base.name.to_string(),
            p_only,
            zn_critical,
            zn_gains,
            relay_critical,
            relay_gains,
            scenario_gains_stability: linear_stability(&s0, own),
            relay_gains_stability,
            relay_gains_closed_loop,
        },
        traces,
        (t, e),
    ))
}

fn plot(traces: &[Trace], path: &std::path::Path, title: &str) -> Result<()> {
    let root = BitMapBackend::new(path, (1000, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let tmax = traces
        .iter()
        .filter_map(|t| t.1.last())
        .fold(0.0f64, |a, b| a.max(*b))
        .max(1e-3);
    let ymax = traces
        .iter()
        .flat_map(|t| t.2.iter())
        .fold(0.0f64, |a, b| a.max(b.abs()))
        .max(1e-9);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..tmax, -ymax..ymax)?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc("Σe_k/(Kγ0) [-]")
        .draw()?;
    for (i, (kp, t, e)) in traces.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(
                t.iter().copied().zip(e.iter().copied()),
                color.stroke_width(2),
            ))?
            .label(format!("Kp = {kp:.2}"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

/// Run the subcommand.
pub fn execute(args: Args) -> Result<()> {
    let base = crate::scenario::load(&args.scenario, &args.sets)?.with_paper_law(); // tunes Eq. 5
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create `{}`", args.out.display()))?;
    let (report, traces, relay) = tune_with_relay_trace(&base, &args)?;
    println!(
        "Ziegler–Nichols (P only, {} km/h, wind off), average control error Σe_k/(Kγ0):",
        args.speed_kmh
    );
    println!(
        "  {:>6}  {:>10}  {:>12}  {:>12}  {:>8}",
        "Kp", "period_s", "growth_1/s", "linear_1/s", "contact"
    );
    for r in &report.p_only {
        println!(
            "  {:>6.2}  {:>10.3}  {:>12.3}  {:>12.3}  {:>8}",
            r.kp,
            r.oscillation.period_s,
            r.oscillation.growth_per_s,
            r.linear_growth_per_s,
            r.contact
        );
    }
    match (report.zn_critical, report.zn_gains) {
        (Some((k, t)), Some(g)) => println!(
            "  K_cr = {k:.3}, T_cr = {t:.3} s  ->  Kp = {:.3}, Ki = {:.3}, Kd = {:.4}",
            g.kp, g.ki, g.kd
        ),
        _ => println!(
            "  no steady oscillation: P-only control of this model has no stable region (the s^1 term vanishes, NOTES #19), so K_cr is undefined here"
        ),
    }
    println!(
        "  paper (Table 3): K_cr = 2.0, T_cr = 0.16 s (EMS-MG) / 0.15 s (EDS-MG) -> Kp 1.2, Ki 15/16, Kd 0.040/0.036"
    );
    match (report.relay_critical, report.relay_gains) {
        (Some((k, t)), Some(g)) => {
            println!(
                "Relay (Åström–Hägglund, d = {} V): K_u = {k:.3}, T_u = {t:.4} s  ->  Kp = {:.3}, Ki = {:.3}, Kd = {:.5}",
                args.relay_v, g.kp, g.ki, g.kd
            );
            if let Some((contact, emax)) = report.relay_gains_closed_loop {
                println!(
                    "  sampled closed loop with these gains ({} s at {} km/h): {}, max |Σe_k/(Kγ0)| = {:.2e}",
                    args.duration_s,
                    args.speed_kmh,
                    if contact { "CONTACT" } else { "no contact" },
                    emax
                );
            }
            if let Some(st) = &report.relay_gains_stability {
                println!(
                    "  linear model with these gains: {} (largest real part {:.3e} 1/s)",
                    if st.is_stable() { "stable" } else { "UNSTABLE" },
                    st.max_growth_per_s()
                );
            }
        }
        _ => println!("Relay: no limit cycle found"),
    }
    let st = &report.scenario_gains_stability;
    println!(
        "Scenario's own gains (Kp {}, Ki {}, Kd {}): linear model {} (largest real part {:.3} 1/s, Routh margin {:.3e})",
        base.controller.kp,
        base.controller.ki,
        base.controller.kd,
        if st.is_stable() { "stable" } else { "UNSTABLE" },
        st.max_growth_per_s(),
        st.routh_margin
    );
    let json = serde_json::to_string_pretty(&report)?;
    std::fs::write(args.out.join("tune.json"), json)?;
    let pick: Vec<_> = traces
        .iter()
        .step_by((traces.len() / 4).max(1))
        .cloned()
        .collect();
    plot(
        &pick,
        &args.out.join("tune-zn.png"),
        &format!("{}: P-only, average control error (cf. Fig. 10)", base.name),
    )?;
    plot(
        &[(args.relay_v, relay.0, relay.1)],
        &args.out.join("tune-relay.png"),
        &format!(
            "{}: relay test (d = {} V), average control error",
            base.name, args.relay_v
        ),
    )?;
    println!(
        "wrote {}/tune.json, tune-zn.png, tune-relay.png",
        args.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn analyse_finds_period_and_growth() {
        let t: Vec<f64> = (0..5000).map(|i| i as f64 * 1e-3).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|t| (0.5 * t).exp() * (2.0 * std::f64::consts::PI * t / 0.25).sin())
            .collect();
        let o = analyse(&t, &y, 0.0);
        assert!((o.period_s - 0.25).abs() < 2e-3, "{o:?}");
        assert!((o.growth_per_s - 0.5).abs() < 0.02, "{o:?}");
    }

    #[test]
    fn kp_range_parsing() {
        assert_eq!(parse_range("0.5:2:0.5").unwrap(), vec![0.5, 1.0, 1.5, 2.0]);
        assert!(parse_range("1:0:1").is_err());
        assert!(parse_range("a:b").is_err());
        assert!(parse_range("0:1:0").is_err());
    }
}
