//! Cost of one 1 ms control period of the plant (issue 3): EMS-MG on 24 spans × 20 modes,
//! wind off, smooth guideway. `cargo bench -p maglev-plant --bench step`
//!
//! Each sample runs a batch of consecutive ticks of a 300 km/h run (sense + apply + advance,
//! i.e. including the recording); a run that reaches t_end is rebuilt outside the timing.
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use maglev_plant::Plant;
use maglev_scenario::{LoopForm, Scenario};
use maglev_shared::CommandSample;

fn scenario(loop_form: LoopForm, irregular: bool) -> Scenario {
    let mut s = Scenario::default();
    s.controller.loop_form = loop_form;
    s.irregularity.enabled = irregular;
    s
}

fn bench_loop(c: &mut Criterion, name: &str, s: Scenario) {
    let mut plant = match Plant::from_scenario(s.clone()) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("{name}: {e}");
            return;
        }
    };
    let mut cmd = CommandSample::zeroed(plant.magnet_count() as u32);
    for (v, b) in cmd.voltage_v.iter_mut().zip(plant.bias_voltages_v()) {
        *v = *b as f32;
    }
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut done = 0;
            while done < iters {
                if plant.is_finished() {
                    match Plant::from_scenario(s.clone()) {
                        Ok(p) => plant = p,
                        Err(_) => break,
                    }
                }
                let t = Instant::now();
                while done < iters && !plant.is_finished() {
                    let sample = plant.sense();
                    std::hint::black_box(&sample);
                    cmd.tick = sample.tick;
                    plant.apply(&cmd);
                    let _ = std::hint::black_box(plant.advance());
                    done += 1;
                }
                total += t.elapsed();
            }
            total
        })
    });
}

fn benches(c: &mut Criterion) {
    bench_loop(
        c,
        "ems_mg_24x20_sampled_tick",
        scenario(LoopForm::Sampled, false),
    );
    bench_loop(
        c,
        "ems_mg_24x20_paper_tick",
        scenario(LoopForm::Paper, false),
    );
    bench_loop(
        c,
        "ems_mg_24x20_paper_irregular_tick",
        scenario(LoopForm::Paper, true),
    );
}

criterion_group! {
    name = plant;
    config = Criterion::default().sample_size(50).measurement_time(Duration::from_secs(5));
    targets = benches
}
criterion_main!(plant);
