//! Runs the default EMS-MG (or EDS-MG with `eds`) in the paper loop and prints the metrics.
//! `cargo run --release -p maglev-plant --example quick -- [eds] [wind] [irr] [newmark] [modes] [speed_kmh] [spans]`
use maglev_plant::Plant;
use maglev_scenario::{LoopForm, Scenario};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mut s = Scenario::default();
    if args.iter().any(|a| a == "eds") {
        s.vehicle.magnet_positions_m.clear();
        s.vehicle.magnet_positions_m.push(12.5);
        s.vehicle.magnet_positions_m.push(-12.5);
        s.vehicle.magnet_mass_kg = 4000.0;
        s.magnets.nominal_gap_m = 0.15;
        s.controller.ki = 16.0;
        s.controller.kd = 0.036;
    }
    let nums: Vec<f64> = args.iter().skip(1).filter_map(|a| a.parse().ok()).collect();
    if let Some(m) = nums.first() {
        s.guideway.modes = *m as u32;
    }
    if let Some(v) = nums.get(1) {
        s.speed_kmh = *v;
    }
    if let Some(n) = nums.get(2) {
        s.guideway.spans = *n as u32;
    }
    s.controller.loop_form = LoopForm::Paper;
    s.wind.enabled = args.iter().any(|a| a == "wind");
    s.irregularity.enabled = args.iter().any(|a| a == "irr");
    let opts = maglev_plant::PlantOptions {
        modal_scheme: if args.iter().any(|a| a == "newmark") {
            maglev_plant::ModalScheme::Newmark
        } else {
            maglev_plant::ModalScheme::Exact
        },
        ..Default::default()
    };
    let mut p = match Plant::with_options(&s.clone().validate().expect("valid scenario"), opts) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("{e}");
            return;
        }
    };
    let t = std::time::Instant::now();
    while !p.is_finished() {
        match p.advance() {
            Ok(r) if r.stop => break,
            Ok(_) => {}
            Err(e) => {
                eprintln!("{e}");
                break;
            }
        }
    }
    let el = t.elapsed();
    let m = p.metrics();
    println!(
        "ticks {} in {:?} ({:.2} us/tick)",
        m.ticks,
        el,
        el.as_secs_f64() * 1e6 / m.ticks as f64
    );
    println!("{m:#?}");
    let rec = p.recording();
    let it = rec.column("iterations").unwrap_or(&[]);
    println!("max iterations {}", it.iter().cloned().fold(0.0, f64::max));
}
