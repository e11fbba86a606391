//! Time to generate the paper's wind field (Section 6.4: 101 points, 1024 frequencies) for the
//! longest run at 150 km/h, t_end = (24·25 + 25)/(150/3.6) = 15 s, by the FFT form, and the
//! literal double sum of Eq. 23 on the same field at a reduced number of time samples, scaled
//! to the 151 samples of the run (its cost is exactly linear in the number of samples).
use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use maglev_scenario::WindConfig;
use maglev_wind::WindField;
use maglev_wind::field::direct_sum;

const RUN_S: f64 = 15.0;
/// Time samples of the direct sum actually computed (of the 151 of the run).
const DIRECT_SAMPLES: usize = 4;

fn paper() -> WindConfig {
    WindConfig {
        enabled: true,
        ..WindConfig::default()
    }
}

fn bench(c: &mut Criterion) {
    let cfg = paper();
    let run_samples = (RUN_S / cfg.time_step_s).round() as usize + 1;
    let times: Vec<f64> = (0..DIRECT_SAMPLES)
        .map(|k| k as f64 * cfg.time_step_s)
        .collect();

    let mut g = c.benchmark_group("wind_field_101pts_1024f_15s");
    g.sample_size(20).measurement_time(Duration::from_secs(5));
    g.bench_function("fft", |b| {
        b.iter(|| WindField::generate(black_box(&cfg), RUN_S, 1))
    });
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    g.bench_function(
        format!("direct_{DIRECT_SAMPLES}_of_{run_samples}_samples"),
        |b| b.iter(|| direct_sum(black_box(&cfg), 1, black_box(&times))),
    );
    g.finish();

    // The plant's per-tick lookup: 1000 calls along a 150 km/h trajectory.
    let field = WindField::generate(&cfg, RUN_S, 1).ok();
    if let Some(field) = &field {
        c.bench_function("wind_field_at_x1000", |b| {
            b.iter(|| {
                let mut acc = 0.0;
                for k in 0..1000 {
                    let t = k as f64 * 1e-3 + 3.0;
                    acc += field.at(black_box(t * 150.0 / 3.6 + 12.5), black_box(t));
                }
                acc
            })
        });
    }

    // The ratio in the same run (median of a few timings each), direct scaled to 151 samples.
    let time = |f: &dyn Fn()| {
        let mut v: Vec<f64> = (0..5)
            .map(|_| {
                let t0 = Instant::now();
                f();
                t0.elapsed().as_secs_f64()
            })
            .collect();
        v.sort_by(f64::total_cmp);
        v[2]
    };
    let t_fft = time(&|| {
        black_box(WindField::generate(&cfg, RUN_S, 1).ok());
    });
    let t_dir = time(&|| {
        black_box(direct_sum(&cfg, 1, &times).ok());
    }) * run_samples as f64
        / DIRECT_SAMPLES as f64;
    println!(
        "wind field 101 pts × 1024 freq, {RUN_S} s: FFT {:.2} ms, direct sum (scaled from \
         {DIRECT_SAMPLES} to {run_samples} samples) {:.0} ms, ratio direct/FFT = {:.0}",
        t_fft * 1e3,
        t_dir * 1e3,
        t_dir / t_fft
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
