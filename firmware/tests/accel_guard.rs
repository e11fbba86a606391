//! A stuck accelerometer (`maglev_firmware::accel_guard`) on the heave-only test plant
//! (`common::Plant`) under the gap law: rejected once the measured forces move while the
//! reading does not, the car keeps its gap, the accelerometer is taken back when it moves
//! again; a reading that merely repeats while nothing moves is not rejected.
mod common;

use common::Plant;
use maglev_firmware::Controller;
use maglev_firmware::accel_guard::{ACCEL_RELEASE_TICKS, ACCEL_STUCK_TICKS};
use maglev_scenario::ValidScenario;
use maglev_shared::status::command;

fn scenario() -> ValidScenario {
    common::gap_law_scenario()
}

/// What a run showed.
struct Run {
    /// Largest |u_v| [m].
    worst_m: f64,
    /// First and last tick with `ACCEL_REJECTED`.
    first: Option<u32>,
    last: Option<u32>,
    /// Some command had a `TRIP` bit.
    trip: bool,
    /// The force observer's δ̂ at the first rejected tick [m/s²].
    deficit_at_reject_mps2: Option<f32>,
}

/// `ticks` ticks of the closed loop with the accelerometer reading held from `stuck.0` to
/// `stuck.1` (exclusive; the value of its first tick, as the runner's `accel_stuck` does) and
/// an external force `force_n(tick)` on the car.
fn run(s: &ValidScenario, ticks: u32, stuck: (u32, u32), force_n: impl Fn(u32) -> f64) -> Run {
    let mut plant = Plant::at_rest(s);
    let mut ctl = Controller::new(maglev_scenario::controller_params(s));
    let mut held = None;
    let mut r = Run {
        worst_m: 0.0,
        first: None,
        last: None,
        trip: false,
        deficit_at_reject_mps2: None,
    };
    for n in 0..ticks {
        plant.ext_n = force_n(n);
        let mut sample = plant.sense(n);
        if (stuck.0..stuck.1).contains(&n) {
            sample.accel_mps2 = *held.get_or_insert(sample.accel_mps2);
        } else {
            held = None;
        }
        let cmd = ctl.step(&sample);
        r.trip |= cmd.status & command::TRIP != 0;
        if cmd.status & command::ACCEL_REJECTED != 0 {
            if r.first.is_none() {
                r.deficit_at_reject_mps2 = Some(ctl.gap_law().force_deficit_mps2());
            }
            r.first.get_or_insert(n);
            r.last = Some(n);
        }
        plant.apply(&cmd);
        plant.advance();
        r.worst_m = r.worst_m.max(plant.u.abs());
    }
    r
}

/// The force step of the runs below, as a fraction of the weight.
const STEP: f64 = 0.01;

#[test]
fn a_stuck_accelerometer_under_a_force_step_is_rejected_and_the_car_keeps_its_gap() {
    // From tick 1000 the accelerometer is stuck and a downward force of 1 % of the weight acts
    // (a gust). The car accelerates, the measured forces answer, the reading does not: rejected
    // after ACCEL_STUCK_TICKS repeats, once a_F has moved by ACCEL_STUCK_MOVE_MPS2 (1 % of g
    // moves it by 0.1 m/s² within a few ticks).
    let s = scenario();
    let plant = Plant::at_rest(&s);
    let (h0, f0) = (plant.h0, plant.f0);
    let (start, end) = (1000u32, 3000u32);
    let r = run(&s, 5000, (start, end), |n| {
        if n >= start { -STEP * f0 } else { 0.0 }
    });
    let first = r.first.expect("the stuck accelerometer was never rejected");
    assert!(
        first >= start + ACCEL_STUCK_TICKS && first <= start + 3 * ACCEL_STUCK_TICKS,
        "rejected at tick {first}"
    );
    assert!(!r.trip, "a rejected accelerometer is not a trip");
    // The observer forgot what the stuck reading taught it: δ̂ is what the one sound reading
    // of tick 1000 (the step already acting) gave, α·(−0.01 g) ≈ −0.0116 m/s² at 20 Hz, not
    // what the repeats drove it to.
    let d = r.deficit_at_reject_mps2.expect("rejected");
    let one_step = 0.15 * STEP * maglev_shared::GRAVITY_MPS2;
    assert!(
        d < 0.0 && f64::from(d).abs() < one_step,
        "δ̂ at the rejection {d} m/s²"
    );
    // Gaps and currents hold the car (measured: 8.4 mm down while rejected, the ∫e slowly
    // taking the step; 9.6 mm up after the release, the observer's δ̂ and the ∫e both
    // compensating until the integral unwinds; the contrast below leaves the gap).
    assert!(r.worst_m < 0.6 * h0, "worst displacement {} m", r.worst_m);
    // Taken back once the reading moves again (after the fault's end, tick 3000).
    let last = r.last.expect("rejected");
    assert!(
        last >= end - 1 && last < end + ACCEL_RELEASE_TICKS + 2,
        "last rejected tick {last}"
    );
}

#[test]
fn without_the_check_the_stuck_reading_drives_the_car_off_its_gap() {
    // The contrast that makes the test above mean something: the same run with the reading's
    // bits made to change every tick by one ulp (so the check sees no repeat), i.e. the
    // force observer trusting a reading frozen to within 1e-7 relative.
    let s = scenario();
    let mut plant = Plant::at_rest(&s);
    let (h0, f0) = (plant.h0, plant.f0);
    let mut ctl = Controller::new(maglev_scenario::controller_params(&s));
    let (mut held, mut worst, mut rejected) = (None::<f32>, 0.0f64, false);
    for n in 0..3000u32 {
        if plant.u <= -h0 {
            break; // on the rail
        }
        plant.ext_n = if n >= 1000 { -STEP * f0 } else { 0.0 };
        let mut sample = plant.sense(n);
        if n >= 1000 {
            let a = *held.get_or_insert(sample.accel_mps2);
            // Alternate between the held value and its neighbour: never a bit-identical repeat.
            sample.accel_mps2 = if n % 2 == 0 {
                a
            } else {
                f32::from_bits(a.to_bits() ^ 1)
            };
        }
        let cmd = ctl.step(&sample);
        rejected |= cmd.status & command::ACCEL_REJECTED != 0;
        plant.apply(&cmd);
        plant.advance();
        worst = worst.max(plant.u.abs());
    }
    assert!(!rejected, "a changing reading is not rejected");
    assert!(worst > h0, "worst displacement {worst} m");
}

#[test]
fn a_repeating_reading_while_nothing_moves_is_kept() {
    // At rest at equilibrium a reading held for 300 ticks (as a quiet car on a coarsely
    // quantised bus might give) is kept: the measured forces do not move either, so nothing
    // says the sensor is wrong.
    let s = scenario();
    let r = run(&s, 2000, (500, 800), |_| 0.0);
    assert_eq!(
        r.first, None,
        "rejected a plausible reading at tick {:?}",
        r.first
    );
    assert!(!r.trip && r.worst_m < 1e-6, "{} m", r.worst_m);
}

#[test]
fn a_reading_stuck_at_rest_is_rejected_once_the_loop_around_it_moves() {
    // Held from tick 0 at rest, the observer's force integrator (module docs of accel_guard)
    // lets the measured forces creep: once they have moved by ACCEL_STUCK_MOVE_MPS2 the
    // reading is rejected, long before the car has moved by a millimetre.
    let s = scenario();
    let r = run(&s, 4000, (0, 4000), |_| 0.0);
    assert!(r.first.is_some(), "never rejected");
    assert!(!r.trip && r.worst_m < 1e-3, "{} m", r.worst_m);
}
