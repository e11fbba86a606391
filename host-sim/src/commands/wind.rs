//! `host-sim wind <scenario.toml> [--duration-s S] --out DIR`: generate the scenario's turbulent
//! wind field (Eqs. 23–25, Section 6.4) and write `DIR/wind.csv` (column `t_s`, then one
//! column `x_<metres>` per point) and `DIR/wind.png` (sample PSD vs the Kaimal target of Eq. 24
//! at two points, sample coherence vs the target of Eq. 25 at two separations).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use maglev_scenario::WindConfig;
use maglev_wind::analysis::{band_average, cross_periodogram, spectra};
use maglev_wind::field::grid;
use maglev_wind::{WindField, WindSpectrum};
use plotters::prelude::*;

/// Arguments of `host-sim wind`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Scenario TOML (its `[wind]` table and `seed` are used).
    pub scenario: PathBuf,
    /// Length of the series written to wind.csv [s]; default: the scenario's run length.
    #[arg(long = "duration-s", allow_hyphen_values = true)]
    pub duration_s: Option<f64>,
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Override a field by its TOML path, e.g. `--set wind.mean_speed_mps=25`.
    #[arg(long = "set")]
    pub sets: Vec<String>,
}

/// Run the subcommand.
pub fn execute(args: Args) -> Result<()> {
    let scenario = crate::scenario::load(&args.scenario, &args.sets)?;
    let duration_s = args.duration_s.unwrap_or_else(|| scenario.duration_s());
    if !(duration_s.is_finite() && duration_s > 0.0 && duration_s <= 1e5) {
        bail!("--duration-s = {duration_s} is invalid: allowed 0 < duration <= 1e5 s");
    }
    let mut cfg = scenario.wind.clone();
    if !cfg.enabled || !cfg.turbulence {
        eprintln!(
            "host-sim wind: note: the scenario has wind.enabled = {}, wind.turbulence = {}; \
             generating the turbulence anyway for inspection",
            cfg.enabled, cfg.turbulence
        );
        cfg.enabled = true;
        cfg.turbulence = true;
    }
    let (m, dt) = grid(&cfg).map_err(|e| anyhow!("{e}"))?;
    let period_s = m as f64 * dt;
    if duration_s > period_s {
        eprintln!(
            "host-sim wind: note: duration {duration_s} s exceeds the period 1/Δf = {period_s} s; \
             the series repeats"
        );
    }
    // Generate the whole period (its first `duration_s` are the run's series): the plot needs it.
    let field = WindField::generate(&cfg, period_s, scenario.seed).map_err(|e| anyhow!("{e}"))?;

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create output directory `{}`", args.out.display()))?;
    let csv_path = args.out.join("wind.csv");
    let rows = write_csv(&csv_path, &field, duration_s)?;
    let png_path = args.out.join("wind.png");
    let spec = WindSpectrum::from_config(&cfg);
    let var: f64 = field
        .series
        .iter()
        .map(|s| s.iter().map(|w| w * w).sum::<f64>() / s.len() as f64)
        .sum::<f64>()
        / field.series.len() as f64;
    let cut = cfg.frequencies as f64 * cfg.frequency_step_hz;
    println!(
        "wind: {} points × {rows} samples (Δt = {dt} s, {duration_s} s) → {}",
        field.series.len(),
        csv_path.display()
    );
    println!(
        "wind: variance over the period {var:.3} m²/s² (target ∫₀^{cut} S dn = {:.3}, \
         6 u*² = {:.3}; u* = {:.4} m/s)",
        spec.variance_up_to(cut),
        spec.variance_up_to(f64::INFINITY),
        spec.shear_velocity_mps()
    );
    if spec.shear_velocity_mps() == 0.0 {
        println!("wind: U = 0: no turbulence, no PSD/coherence plot written");
        return Ok(());
    }
    plot(&png_path, &field, &cfg, &spec, scenario.seed)?;
    println!("wind: PSD and coherence plot → {}", png_path.display());
    Ok(())
}

/// `x_<metres>` with at most 6 decimals and no trailing zeros (`x_0`, `x_6`, `x_2.5`).
fn column_name(x_m: f64) -> String {
    let r = (x_m * 1e6).round() / 1e6;
    format!("x_{}", if r == 0.0 { 0.0 } else { r })
}

fn write_csv(path: &Path, field: &WindField, duration_s: f64) -> Result<usize> {
    let file = File::create(path).with_context(|| format!("cannot create `{}`", path.display()))?;
    let mut w = csv::Writer::from_writer(BufWriter::new(file));
    let mut header = vec!["t_s".to_string()];
    header.extend(field.x_m.iter().map(|&x| column_name(x)));
    w.write_record(&header)?;
    let n = (duration_s / field.dt_s + 1e-9).floor() as usize + 1;
    let m = field.series.first().map_or(0, Vec::len);
    if m == 0 {
        bail!("internal: empty wind field");
    }
    let mut rec = Vec::with_capacity(header.len());
    for p in 0..n {
        rec.clear();
        rec.push(format!("{}", (p as f64 * field.dt_s * 1e9).round() / 1e9));
        rec.extend(field.series.iter().map(|s| format!("{:.6}", s[p % m])));
        w.write_record(&rec)?;
    }
    w.flush()
        .with_context(|| format!("cannot write `{}`", path.display()))?;
    Ok(n)
}

fn plot(
    path: &Path,
    field: &WindField,
    cfg: &WindConfig,
    spec: &WindSpectrum,
    seed: u64,
) -> Result<()> {
    let pe = |e: &dyn std::fmt::Display| anyhow!("plotting `{}`: {e}", path.display());
    let ns = field.series.len();
    let refs: Vec<&[f64]> = field.series.iter().map(|s| s.as_slice()).collect();
    let xs = spectra(&refs);
    let f_lo = cfg.frequency_step_hz;
    let f_hi = cfg.frequencies as f64 * cfg.frequency_step_hz * 1.0001;

    let root = BitMapBackend::new(path, (1400, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| pe(&e))?;
    let root = root
        .titled(
            &format!(
                "Turbulent wind (Eqs. 23–25): U = {} m/s, z = {} m, z0 = {} m, λ = {}, \
                 {} points × {} m, seed {} — one realisation, full period {} s",
                cfg.mean_speed_mps,
                cfg.height_m,
                cfg.roughness_m,
                cfg.coherence_decay,
                ns,
                cfg.point_spacing_m,
                seed,
                field.period_s
            ),
            ("sans-serif", 18),
        )
        .map_err(|e| pe(&e))?;
    let panels = root.split_evenly((1, 2));

    // Left: PSD at two points, log-band averaged (10 bands per decade).
    let (j1, j2) = if ns > 5 {
        ((ns - 1) / 5, (ns - 1) / 2)
    } else {
        (0, ns - 1)
    };
    let mut psd_sets = Vec::new();
    let mut freq = Vec::new();
    for &j in &[j1, j2] {
        let (f, s) = cross_periodogram(&xs[j], &xs[j], field.dt_s);
        psd_sets.push(s.iter().map(|v| v.re).collect::<Vec<f64>>());
        freq = f;
    }
    let target: Vec<f64> = freq.iter().map(|&n| spec.psd_per_hz(n)).collect();
    psd_sets.push(target);
    let (centres, means) = band_average(&freq, &psd_sets, f_lo, f_hi, 10);
    let positive = |v: &f64| v.is_finite() && *v > 0.0;
    let all: Vec<f64> = means.iter().flatten().copied().filter(positive).collect();
    let y_lo = all.iter().copied().fold(f64::INFINITY, f64::min) / 2.0;
    let y_hi = all.iter().copied().fold(0.0, f64::max) * 2.0;
    if !(y_lo.is_finite() && y_hi > y_lo) {
        bail!(
            "plotting `{}`: the spectrum has no positive values",
            path.display()
        );
    }
    let mut chart = ChartBuilder::on(&panels[0])
        .caption(
            "Sample PSD vs Kaimal target (Eq. 24, per Hz)",
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), (y_lo..y_hi).log_scale())
        .map_err(|e| pe(&e))?;
    chart
        .configure_mesh()
        .x_desc("frequency n [Hz]")
        .y_desc("S_w(n) [m²/s²/Hz]")
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(|e| pe(&e))?;
    let colours = [RGBColor(200, 30, 30), RGBColor(30, 90, 200)];
    for (k, &j) in [j1, j2].iter().enumerate() {
        let c = colours[k];
        let pts: Vec<(f64, f64)> = centres
            .iter()
            .zip(&means[k])
            .filter(|(_, v)| positive(v))
            .map(|(&f, &v)| (f, v))
            .collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
            .map_err(|e| pe(&e))?
            .label(format!("sample, x = {} m", field.x_m[j]))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))
            .map_err(|e| pe(&e))?;
    }
    let tgt: Vec<(f64, f64)> = centres
        .iter()
        .zip(&means[2])
        .map(|(&f, &v)| (f, v))
        .collect();
    chart
        .draw_series(LineSeries::new(tgt, BLACK.stroke_width(2)))
        .map_err(|e| pe(&e))?
        .label("target S_w (Eq. 24)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .label_font(("sans-serif", 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| pe(&e))?;

    // Right: co-coherence for two separations, averaged over every pair and 10 bands/decade.
    let mut lags = if ns > 5 { vec![1, 5] } else { vec![1, ns - 1] };
    lags.dedup();
    let mut chart = ChartBuilder::on(&panels[1])
        .caption(
            "Sample coherence vs target exp(−λ n ℓ / U) (Eq. 25)",
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), -0.2f64..1.05f64)
        .map_err(|e| pe(&e))?;
    chart
        .configure_mesh()
        .x_desc("frequency n [Hz]")
        .y_desc("co-coherence [-]")
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()
        .map_err(|e| pe(&e))?;
    for (k, &lag) in lags.iter().enumerate() {
        if lag == 0 || lag >= ns {
            continue;
        }
        let d = lag as f64 * cfg.point_spacing_m;
        let nb = freq.len();
        let (mut co, mut paa, mut pbb) = (vec![0.0; nb], vec![0.0; nb], vec![0.0; nb]);
        for a in 0..ns - lag {
            let (_, sab) = cross_periodogram(&xs[a], &xs[a + lag], field.dt_s);
            let (_, saa) = cross_periodogram(&xs[a], &xs[a], field.dt_s);
            let (_, sbb) = cross_periodogram(&xs[a + lag], &xs[a + lag], field.dt_s);
            for i in 0..nb {
                co[i] += sab[i].re;
                paa[i] += saa[i].re;
                pbb[i] += sbb[i].re;
            }
        }
        let (cent, mm) = band_average(&freq, &[co, paa, pbb], f_lo, f_hi, 10);
        let c = colours[k];
        let pts: Vec<(f64, f64)> = cent
            .iter()
            .enumerate()
            .map(|(i, &f)| (f, mm[0][i] / (mm[1][i] * mm[2][i]).sqrt()))
            .filter(|(_, v)| v.is_finite())
            .collect();
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))
            .map_err(|e| pe(&e))?
            .label(format!("sample, ℓ = {d} m"))
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled()));
        let line: Vec<(f64, f64)> = (0..=200)
            .map(|i| {
                let f = f_lo * (f_hi / f_lo).powf(i as f64 / 200.0);
                (f, spec.coherence(f, d))
            })
            .collect();
        chart
            .draw_series(LineSeries::new(line, c.stroke_width(2)))
            .map_err(|e| pe(&e))?
            .label(format!("target, ℓ = {d} m"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .label_font(("sans-serif", 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| pe(&e))?;
    root.present().map_err(|e| pe(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn column_names_are_metres() {
        assert_eq!(column_name(0.0), "x_0");
        assert_eq!(column_name(6.0), "x_6");
        assert_eq!(column_name(600.0), "x_600");
        assert_eq!(column_name(0.1 * 3.0), "x_0.3");
        assert_eq!(column_name(2.5), "x_2.5");
    }
}
