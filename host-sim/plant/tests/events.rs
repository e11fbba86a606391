//! Events (issue 3): contact, gap band, non-convergence, non-finite state, bad commands — each
//! with its tick and magnet, stop or continue as configured, the recording kept, no panic.
use maglev_plant::{EventKind, Plant, PlantError};
use maglev_scenario::{EventAction, LoopForm, Scenario};
use maglev_shared::CommandSample;

fn eds_paper(speed_kmh: f64) -> Scenario {
    let mut s = Scenario::default();
    s.speed_kmh = speed_kmh;
    s.controller.loop_form = LoopForm::Paper;
    s.vehicle.magnet_positions_m.clear();
    s.vehicle.magnet_positions_m.push(12.5);
    s.vehicle.magnet_positions_m.push(-12.5);
    s.vehicle.magnet_mass_kg = 4000.0;
    s.magnets.nominal_gap_m = 0.15;
    s.controller.ki = 16.0;
    s.controller.kd = 0.036;
    s
}

fn run(plant: &mut Plant) -> u32 {
    let mut stops = 0;
    while !plant.is_finished() {
        match plant.advance() {
            Ok(r) => {
                if r.stop {
                    stops += 1;
                }
            }
            Err(e) => panic!("{e}"),
        }
    }
    stops
}

#[test]
fn contact_stops_the_run_and_keeps_the_recording() {
    // NOTES #19: the literal EDS-MG loop reaches contact at 150 km/h
    let mut plant = Plant::from_scenario(eds_paper(150.0).clone()).unwrap();
    assert_eq!(run(&mut plant), 1);
    let m = plant.metrics();
    let c: Vec<_> = m
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Contact)
        .collect();
    assert_eq!(c.len(), 1, "{:?}", m.events);
    let e = c[0];
    assert!(e.magnet.is_some() && e.value <= 0.0);
    assert_eq!(e.tick, plant.tick());
    assert!((e.t_s - e.tick as f64 * 1e-3).abs() < 1e-9);
    // everything up to and including the contact tick is recorded
    let rec = plant.recording();
    assert_eq!(rec.len(), plant.tick() as usize + 1);
    let k = e.magnet.unwrap() as usize;
    assert!(rec.col(rec.cols.gap + k)[rec.len() - 1] <= 0.0);
    assert!(rec.col(rec.cols.gap + k)[rec.len() - 2] > 0.0);
    assert!(plant.tick() < plant.total_ticks());
    // no further steps, no panic
    assert!(matches!(plant.advance(), Err(PlantError::Finished(_))));
}

#[test]
fn contact_continue_runs_to_the_end() {
    let mut s = eds_paper(150.0);
    s.sim.on_contact = EventAction::Continue;
    let mut plant = Plant::from_scenario(s.clone()).unwrap();
    assert_eq!(run(&mut plant), 0);
    assert_eq!(plant.tick(), plant.total_ticks());
    let m = plant.metrics();
    assert!(m.events.iter().any(|e| e.kind == EventKind::Contact));
    assert!(m.gap_min_m <= 0.0);
}

#[test]
fn gap_band_events_name_the_magnet_once_per_excursion() {
    let mut s = Scenario::default();
    s.controller.loop_form = LoopForm::Paper;
    s.guideway.spans = 2;
    s.sim.gap_band_min_m = 0.0195;
    s.sim.gap_band_max_m = 0.0205;
    let mut plant = Plant::from_scenario(s.clone()).unwrap();
    run(&mut plant);
    let m = plant.metrics();
    let band: Vec<_> = m
        .events
        .iter()
        .filter(|e| e.kind == EventKind::GapBand)
        .collect();
    assert!(!band.is_empty());
    let rec = plant.recording();
    for e in &band {
        let k = e.magnet.unwrap() as usize;
        let g = rec.col(rec.cols.gap + k);
        let i = e.tick as usize;
        assert!((g[i] - e.value).abs() < 1e-15);
        assert!(!(0.0195..=0.0205).contains(&g[i]));
        // an excursion starts here: the tick before was inside the band
        assert!((0.0195..=0.0205).contains(&g[i - 1]));
    }
    // stop on the first excursion
    s.sim.on_gap_band = EventAction::Stop;
    let mut plant = Plant::from_scenario(s.clone()).unwrap();
    assert_eq!(run(&mut plant), 1);
    assert_eq!(plant.tick(), band[0].tick);
}

#[test]
fn non_convergence_is_reported_and_counted() {
    let mut s = Scenario::default();
    s.controller.loop_form = LoopForm::Paper;
    s.guideway.spans = 1;
    s.sim.max_iterations = 1;
    s.sim.tolerance = 1e-12;
    let mut plant = Plant::from_scenario(s.clone()).unwrap();
    run(&mut plant);
    let m = plant.metrics();
    assert!(m.not_converged_steps > 0);
    let nc = m
        .events
        .iter()
        .filter(|e| e.kind == EventKind::NotConverged)
        .count();
    assert!(nc >= 1 && (nc as u64) <= m.not_converged_steps);
    assert_eq!(
        plant.tick(),
        plant.total_ticks(),
        "non-convergence does not stop the run"
    );
}

#[test]
fn non_finite_state_stops_without_panic() {
    let mut s = Scenario::default();
    s.controller.loop_form = LoopForm::Paper;
    let mut plant = Plant::from_scenario(s.clone()).unwrap();
    for _ in 0..10 {
        plant.advance().unwrap();
    }
    plant.state.car.du_mps = f64::NAN;
    let r = plant.advance().unwrap();
    assert!(r.stop && r.finished);
    assert_eq!(r.events.len(), 1);
    assert_eq!(r.events[0].kind, EventKind::NonFinite);
    // the non-finite tick is not recorded; what was recorded is kept
    assert_eq!(plant.recording().len(), 11);
    assert!(plant.advance().is_err());
    let m = plant.metrics();
    assert!(m.a_v_max_mps2.is_finite());
}

#[test]
fn bad_commands_hold_the_previous_value() {
    let s = Scenario::default(); // sampled loop
    let mut plant = Plant::from_scenario(s.clone()).unwrap();
    let mut cmd = CommandSample::zeroed(4);
    for (v, b) in cmd.voltage_v.iter_mut().zip(plant.bias_voltages_v()) {
        *v = *b as f32;
    }
    cmd.voltage_v[2] = 1.0e9; // clamped to the amplifier range
    plant.apply(&cmd);
    assert_eq!(plant.state.held_voltage_v[2], s.magnets.voltage_max_v);
    cmd.voltage_v[2] = f32::NAN;
    plant.apply(&cmd);
    assert_eq!(plant.state.held_voltage_v[2], s.magnets.voltage_max_v);
    let wrong = CommandSample::zeroed(3);
    plant.apply(&wrong);
    assert_eq!(plant.state.held_voltage_v[0], plant.bias_voltages_v()[0]);
    let r = plant.advance().unwrap();
    assert_eq!(
        r.events
            .iter()
            .filter(|e| e.kind == EventKind::BadCommand)
            .count(),
        2
    );
    assert!(!r.stop);
}

#[test]
fn invalid_scenarios_are_errors_not_panics() {
    let mut s = Scenario::default();
    s.guideway.modes = 0;
    assert!(Plant::from_scenario(s.clone()).is_err());
    let mut s = Scenario::default();
    s.guideway.load_form = maglev_scenario::GuidewayLoadForm::Paper;
    s.vehicle.magnet_positions_m[1] = 0.0;
    let e = Plant::from_scenario(s.clone())
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.contains("d_k"), "{e}");
}
