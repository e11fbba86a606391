//! The `step` bench's loop (EMS-MG 24 spans × 20 modes, wind off, sampled loop, the bias
//! command held, every row kept) as a plain binary, for `valgrind --tool=callgrind` and
//! `perf stat` (issue 16): one whole run per repetition, then a digest of every recorded value,
//! and the tick loop's wall per tick (min and median over the runs: the minimum is the figure
//! least disturbed by a loaded machine).
//! `cargo run --release -p maglev-plant --example step_profile -- [reps] [streamed]`
use maglev_plant::{Plant, Retention};
use maglev_scenario::{LoopForm, Scenario};
use maglev_shared::CommandSample;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let reps: usize = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(1);
    let streamed = args.iter().any(|a| a == "streamed");
    let mut s = Scenario::default();
    s.controller.loop_form = LoopForm::Sampled;
    s.irregularity.enabled = false;
    let mut ticks = 0u64;
    let mut per_tick_ns = Vec::with_capacity(reps);
    let mut digest = 0xcbf2_9ce4_8422_2325u64;
    for rep in 0..reps {
        let mut plant = match Plant::from_scenario(s.clone()) {
            Ok(p) => p,
            Err(e) => {
                eprintln!("{e}");
                return;
            }
        };
        if streamed {
            plant.set_retention(Retention::LastRow);
        }
        let mut cmd = CommandSample::zeroed(plant.magnet_count() as u32);
        for (v, b) in cmd.voltage_v.iter_mut().zip(plant.bias_voltages_v()) {
            *v = *b as f32;
        }
        let t0 = std::time::Instant::now();
        let ticks0 = ticks;
        while !plant.is_finished() {
            let sample = plant.sense();
            std::hint::black_box(&sample);
            cmd.tick = sample.tick;
            plant.apply(&cmd);
            let _ = std::hint::black_box(plant.advance());
            ticks += 1;
        }
        per_tick_ns.push(t0.elapsed().as_nanos() as f64 / (ticks - ticks0).max(1) as f64);
        if rep + 1 < reps {
            continue;
        }
        let rec = plant.recording();
        digest = 0xcbf2_9ce4_8422_2325;
        for i in 0..rec.names().len() {
            for v in rec.col(i) {
                for b in v.to_bits().to_le_bytes() {
                    digest = (digest ^ b as u64).wrapping_mul(0x0100_0000_01b3);
                }
            }
        }
        for b in rec.last_row() {
            for x in b.to_bits().to_le_bytes() {
                digest = (digest ^ x as u64).wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    per_tick_ns.sort_by(|a, b| a.total_cmp(b));
    println!(
        "ticks {ticks}, digest of the last run's recording {digest:016x}; tick loop wall per tick: \
         min {:.0} ns, median {:.0} ns over {reps} runs",
        per_tick_ns.first().copied().unwrap_or(f64::NAN),
        per_tick_ns.get(reps / 2).copied().unwrap_or(f64::NAN)
    );
}
