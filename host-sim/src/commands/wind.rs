//! `host-sim wind <scenario.toml> [--duration-s S] --out DIR`: generate the scenario's turbulent
//! wind field (Eqs. 23–25, Section 6.4) and write `DIR/wind.csv` (column `t_s`, then one
//! column `x_<metres>` per point) and `DIR/wind.png` (sample PSD vs the Kaimal target of Eq. 24
//! at two points, sample coherence vs the target of Eq. 25 at two separations).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use maglev_scenario::WindConfig;
use maglev_wind::analysis::{Complex, band_average, cross_periodogram, spectra};
use maglev_wind::field::grid;
use maglev_wind::{WindField, WindSpectrum};
use plotters::prelude::*;

/// Arguments of `host-sim wind`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The scenario file and its `--set` overrides.
    #[command(flatten)]
    pub input: super::scenario_args::ScenarioArgs,
    /// Length of the series written to wind.csv [s]; default: the scenario's run length.
    #[arg(long = "duration-s", allow_hyphen_values = true)]
    pub duration_s: Option<f64>,
    /// Output directory (created if missing).
    #[arg(long)]
    pub out: PathBuf,
}

/// Run the subcommand.
pub fn execute(args: Args) -> Result<()> {
    let scenario = args.input.load()?;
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

/// `wind.png`: the sample PSD against Eq. 24 (left) and the sample co-coherence against Eq. 25
/// (right), one realisation over the field's full period.
fn plot(
    path: &Path,
    field: &WindField,
    cfg: &WindConfig,
    spec: &WindSpectrum,
    seed: u64,
) -> Result<()> {
    let pe = |e: &dyn std::fmt::Display| anyhow!("plotting `{}`: {e}", path.display());
    let refs: Vec<&[f64]> = field.series.iter().map(|s| s.as_slice()).collect();
    let spectra = spectra(&refs);
    let bands = Bands {
        f_lo: cfg.frequency_step_hz,
        f_hi: cfg.frequencies as f64 * cfg.frequency_step_hz * 1.0001,
    };
    let psd = psd_at_two_points(field, &spectra, spec, &bands);
    psd.check_positive().map_err(|e| pe(&e))?;

    let root = BitMapBackend::new(path, (1400, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| pe(&e))?;
    let root = root
        .titled(&title(field, cfg, seed), ("sans-serif", 18))
        .map_err(|e| pe(&e))?;
    let panels = root.split_evenly((1, 2));
    draw_psd(&panels[0], &psd, field, &bands).map_err(|e| pe(&e))?;
    draw_coherence(&panels[1], field, &spectra, cfg, spec, &bands).map_err(|e| pe(&e))?;
    root.present().map_err(|e| pe(&e))?;
    Ok(())
}

type Panel<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;
type PlotError = DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>;

const COLOURS: [RGBColor; 2] = [RGBColor(200, 30, 30), RGBColor(30, 90, 200)];

/// The frequency range of both panels and their averaging (10 log bands per decade).
struct Bands {
    f_lo: f64,
    f_hi: f64,
}

impl Bands {
    const PER_DECADE: usize = 10;
}

fn title(field: &WindField, cfg: &WindConfig, seed: u64) -> String {
    format!(
        "Turbulent wind (Eqs. 23–25): U = {} m/s, z = {} m, z0 = {} m, λ = {}, \
         {} points × {} m, seed {} — one realisation, full period {} s",
        cfg.mean_speed_mps,
        cfg.height_m,
        cfg.roughness_m,
        cfg.coherence_decay,
        field.series.len(),
        cfg.point_spacing_m,
        seed,
        field.period_s
    )
}

/// Band-averaged PSDs at two points along the line, and the target in the same bands.
struct PsdBands {
    points: [usize; 2],
    centres_hz: Vec<f64>,
    /// `[point 1, point 2, target]`.
    means: Vec<Vec<f64>>,
}

fn positive(v: &f64) -> bool {
    v.is_finite() && *v > 0.0
}

impl PsdBands {
    fn y_range(&self) -> (f64, f64) {
        let all = self.means.iter().flatten().copied().filter(positive);
        let (lo, hi) = all.fold((f64::INFINITY, 0.0_f64), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
        (lo / 2.0, hi * 2.0)
    }

    fn check_positive(&self) -> std::result::Result<(), &'static str> {
        let (y_lo, y_hi) = self.y_range();
        if y_lo.is_finite() && y_hi > y_lo {
            Ok(())
        } else {
            Err("the spectrum has no positive values")
        }
    }
}

fn psd_at_two_points(
    field: &WindField,
    spectra: &[Vec<Complex<f64>>],
    spec: &WindSpectrum,
    bands: &Bands,
) -> PsdBands {
    let ns = field.series.len();
    let points = if ns > 5 {
        [(ns - 1) / 5, (ns - 1) / 2]
    } else {
        [0, ns - 1]
    };
    let mut sets = Vec::new();
    let mut freq = Vec::new();
    for &j in &points {
        let (f, s) = cross_periodogram(&spectra[j], &spectra[j], field.dt_s);
        sets.push(s.iter().map(|v| v.re).collect::<Vec<f64>>());
        freq = f;
    }
    sets.push(freq.iter().map(|&n| spec.psd_per_hz(n)).collect());
    let (centres_hz, means) = band_average(&freq, &sets, bands.f_lo, bands.f_hi, Bands::PER_DECADE);
    PsdBands {
        points,
        centres_hz,
        means,
    }
}

fn draw_psd(
    panel: &Panel<'_>,
    psd: &PsdBands,
    field: &WindField,
    bands: &Bands,
) -> std::result::Result<(), PlotError> {
    let (y_lo, y_hi) = psd.y_range();
    let mut chart = ChartBuilder::on(panel)
        .caption(
            "Sample PSD vs Kaimal target (Eq. 24, per Hz)",
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(
            (bands.f_lo..bands.f_hi).log_scale(),
            (y_lo..y_hi).log_scale(),
        )?;
    chart
        .configure_mesh()
        .x_desc("frequency n [Hz]")
        .y_desc("S_w(n) [m²/s²/Hz]")
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()?;
    for (k, &j) in psd.points.iter().enumerate() {
        let c = COLOURS[k];
        let pts: Vec<(f64, f64)> = psd
            .centres_hz
            .iter()
            .zip(&psd.means[k])
            .filter(|(_, v)| positive(v))
            .map(|(&f, &v)| (f, v))
            .collect();
        chart
            .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))?
            .label(format!("sample, x = {} m", field.x_m[j]))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))?;
    }
    let target: Vec<(f64, f64)> = psd
        .centres_hz
        .iter()
        .zip(&psd.means[2])
        .map(|(&f, &v)| (f, v))
        .collect();
    chart
        .draw_series(LineSeries::new(target, BLACK.stroke_width(2)))?
        .label("target S_w (Eq. 24)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2)));
    draw_legend(&mut chart)
}

fn draw_legend<'a>(
    chart: &mut ChartContext<'a, BitMapBackend<'a>, impl CoordTranslate>,
) -> std::result::Result<(), PlotError> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .label_font(("sans-serif", 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
}

/// Co-coherence of the points `lag` apart, averaged over every such pair and in log bands:
/// `(band centres, coherence)`.
fn coherence_bands(
    field: &WindField,
    spectra: &[Vec<Complex<f64>>],
    lag: usize,
    bands: &Bands,
) -> Vec<(f64, f64)> {
    let ns = field.series.len();
    let mut co = Vec::new();
    let (mut paa, mut pbb) = (Vec::new(), Vec::new());
    let mut freq = Vec::new();
    for a in 0..ns - lag {
        let (f, sab) = cross_periodogram(&spectra[a], &spectra[a + lag], field.dt_s);
        let (_, saa) = cross_periodogram(&spectra[a], &spectra[a], field.dt_s);
        let (_, sbb) = cross_periodogram(&spectra[a + lag], &spectra[a + lag], field.dt_s);
        if co.is_empty() {
            (co, paa, pbb) = (vec![0.0; f.len()], vec![0.0; f.len()], vec![0.0; f.len()]);
            freq = f;
        }
        for i in 0..freq.len() {
            co[i] += sab[i].re;
            paa[i] += saa[i].re;
            pbb[i] += sbb[i].re;
        }
    }
    let (centres, mm) = band_average(
        &freq,
        &[co, paa, pbb],
        bands.f_lo,
        bands.f_hi,
        Bands::PER_DECADE,
    );
    centres
        .iter()
        .enumerate()
        .map(|(i, &f)| (f, mm[0][i] / (mm[1][i] * mm[2][i]).sqrt()))
        .filter(|(_, v)| v.is_finite())
        .collect()
}

fn draw_coherence(
    panel: &Panel<'_>,
    field: &WindField,
    spectra: &[Vec<Complex<f64>>],
    cfg: &WindConfig,
    spec: &WindSpectrum,
    bands: &Bands,
) -> std::result::Result<(), PlotError> {
    let ns = field.series.len();
    let mut lags = if ns > 5 { vec![1, 5] } else { vec![1, ns - 1] };
    lags.dedup();
    let (f_lo, f_hi) = (bands.f_lo, bands.f_hi);
    let mut chart = ChartBuilder::on(panel)
        .caption(
            "Sample coherence vs target exp(−λ n ℓ / U) (Eq. 25)",
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d((f_lo..f_hi).log_scale(), -0.2f64..1.05f64)?;
    chart
        .configure_mesh()
        .x_desc("frequency n [Hz]")
        .y_desc("co-coherence [-]")
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .draw()?;
    for (k, &lag) in lags.iter().enumerate() {
        if lag == 0 || lag >= ns {
            continue;
        }
        let d = lag as f64 * cfg.point_spacing_m;
        let c = COLOURS[k];
        let pts = coherence_bands(field, spectra, lag, bands);
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))?
            .label(format!("sample, ℓ = {d} m"))
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled()));
        let line: Vec<(f64, f64)> = (0..=200)
            .map(|i| {
                let f = f_lo * (f_hi / f_lo).powf(i as f64 / 200.0);
                (f, spec.coherence(f, d))
            })
            .collect();
        chart
            .draw_series(LineSeries::new(line, c.stroke_width(2)))?
            .label(format!("target, ℓ = {d} m"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    draw_legend(&mut chart)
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
