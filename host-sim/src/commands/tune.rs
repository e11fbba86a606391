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

mod oscillation;
mod procedure;

use std::path::PathBuf;

use anyhow::{Context, Result};
use maglev_scenario::Scenario;
use plotters::prelude::*;

pub use oscillation::{Oscillation, analyse};
pub use procedure::{
    PRun, Trace, TuneOptions, TuneReport, kp_grid, parse_kp_range, tune, tune_with_relay_trace,
};

/// Arguments of `host-sim tune`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The scenario file and its `--set` overrides.
    #[command(flatten)]
    pub input: super::scenario_args::ScenarioArgs,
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

impl Args {
    /// The procedure's options from the command line.
    pub fn options(&self) -> Result<TuneOptions> {
        Ok(TuneOptions {
            speed_kmh: self.speed_kmh,
            kp: parse_kp_range(&self.kp)?,
            duration_s: self.duration_s,
            relay_v: self.relay_v,
        })
    }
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

/// Print the P-only table, the critical points and the gains' linear stability.
fn print_report(report: &TuneReport, base: &Scenario, o: &TuneOptions) {
    println!(
        "Ziegler–Nichols (P only, {} km/h, wind off), average control error Σe_k/(Kγ0):",
        o.speed_kmh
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
    print_relay(report, o);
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
}

/// Print the relay test's result.
fn print_relay(report: &TuneReport, o: &TuneOptions) {
    let (Some((k, t)), Some(g)) = (report.relay_critical, report.relay_gains) else {
        println!("Relay: no limit cycle found");
        return;
    };
    println!(
        "Relay (Åström–Hägglund, d = {} V): K_u = {k:.3}, T_u = {t:.4} s  ->  Kp = {:.3}, Ki = {:.3}, Kd = {:.5}",
        o.relay_v, g.kp, g.ki, g.kd
    );
    if let Some((contact, emax)) = report.relay_gains_closed_loop {
        println!(
            "  sampled closed loop with these gains ({} s at {} km/h): {}, max |Σe_k/(Kγ0)| = {:.2e}",
            o.duration_s,
            o.speed_kmh,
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

/// Run the subcommand.
pub fn execute(args: Args) -> Result<()> {
    let base = args.input.load()?.with_paper_law(); // tunes Eq. 5
    let o = args.options()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create `{}`", args.out.display()))?;
    let (report, traces, relay) = tune_with_relay_trace(&base, &o)?;
    print_report(&report, &base, &o);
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
        &[(o.relay_v, relay.0, relay.1)],
        &args.out.join("tune-relay.png"),
        &format!(
            "{}: relay test (d = {} V), average control error",
            base.name, o.relay_v
        ),
    )?;
    println!(
        "wrote {}/tune.json, tune-zn.png, tune-relay.png",
        args.out.display()
    );
    Ok(())
}
