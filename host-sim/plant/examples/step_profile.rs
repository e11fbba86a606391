//! The `step` bench's loop (EMS-MG 24 spans × 20 modes, wind off, sampled loop, the bias
//! command held, every row kept) as a plain binary, for `valgrind --tool=callgrind` and
//! `perf stat` (issue 16): one whole run per repetition, then a digest of every recorded value.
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
    let mut digest = 0xcbf2_9ce4_8422_2325u64;
    for _ in 0..reps {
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
        while !plant.is_finished() {
            let sample = plant.sense();
            std::hint::black_box(&sample);
            cmd.tick = sample.tick;
            plant.apply(&cmd);
            let _ = std::hint::black_box(plant.advance());
            ticks += 1;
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
    println!("ticks {ticks}, digest of the last run's recording {digest:016x}");
}
