//! The standard fault matrix: one case per fault kind of issue 12 item 6, each with what the
//! controller and the protocol must make of it on the default scenario's timing (fault from
//! [`START_TICK`], most lasting [`WINDOW_TICKS`]). Expectations are stated for what this
//! controller can do: faults it has no means of seeing (a stuck or offset gap — there is no
//! cross-check of redundant sensors) must at least leave the car off the guideway; a stuck
//! accelerometer is seen against the measured forces (`maglev_firmware::accel_guard`); faults it can see must raise the named bit or counter, make the safe
//! reaction, and recover.

use maglev_scenario::{FaultConfig, FaultKind};
use maglev_shared::status::command as bit;

use super::Case;
use super::expect::{Bumpless, Cleared, Counter, Detect, Expectation};

/// Tick every fault starts on (the car has settled by then).
pub const START_TICK: u32 = 1000;
/// Ticks most faults last.
pub const WINDOW_TICKS: u32 = 200;
/// Run length the cases are stated for [s] (the fault's end plus room to recover).
pub const DURATION_S: f64 = 2.5;
/// The magnet the amplifier faults act on (the second, nose first), and the gap faults' case
/// without a magnet suffix (`gap_offset` …).
pub const MAGNET: u32 = 1;
/// The magnets every gap-sensor fault acts on, one case each (`gap_offset` on [`MAGNET`],
/// `gap_offset_m0`, `gap_offset_m2`, … on the others): both end magnets and the inner ones of
/// a K = 4 car (issue 10: an offset on an end magnet reached contact while the second magnet's
/// case passed). Cases on a magnet the scenario does not have are left out of the matrix.
pub const GAP_FAULT_MAGNETS: [u32; 4] = [0, 1, 2, 3];

/// A `[[faults]]` entry of `kind` over `duration` ticks from [`START_TICK`], no parameters.
pub fn fault(kind: FaultKind, duration: u32) -> FaultConfig {
    FaultConfig {
        kind,
        start_tick: START_TICK,
        duration_ticks: Some(duration),
        magnet: None,
        rate: None,
        offset_m: None,
        rms_m: None,
        delay_ticks: None,
    }
}

fn on_magnet(kind: FaultKind, duration: u32) -> FaultConfig {
    FaultConfig {
        magnet: Some(MAGNET),
        ..fault(kind, duration)
    }
}

/// The gap-sensor cases of one magnet: `suffix` after each name, the magnet's 1-based number in
/// the descriptions.
fn gap_cases(magnet: u32) -> Vec<Case> {
    let on = |kind, duration| FaultConfig {
        magnet: Some(magnet),
        ..fault(kind, duration)
    };
    let suffix = if magnet == MAGNET {
        String::new()
    } else {
        format!("_m{magnet}")
    };
    let n = magnet + 1;
    vec![
        case(
            &format!("gap_stuck{suffix}"),
            &format!("gap sensor of magnet {n} stuck for 50 ticks"),
            on(FaultKind::GapStuck, 50),
            unseen(),
        ),
        case(
            &format!("gap_offset{suffix}"),
            &format!("gap reading of magnet {n} off by +1 mm for 200 ticks"),
            FaultConfig {
                offset_m: Some(1e-3),
                ..on(FaultKind::GapOffset, WINDOW_TICKS)
            },
            unseen(),
        ),
        case(
            &format!("gap_noise{suffix}"),
            &format!("0.2 mm RMS noise on magnet {n}'s gap for 200 ticks"),
            FaultConfig {
                rms_m: Some(2e-4),
                ..on(FaultKind::GapNoise, WINDOW_TICKS)
            },
            unseen(),
        ),
        case(
            &format!("gap_dropout{suffix}"),
            &format!("gap sensor of magnet {n} gives no reading (NaN) for 20 ticks"),
            on(FaultKind::GapDropout, 20),
            seen(bit::FAULT_NON_FINITE | bit::FAULT_GAP_IMPLAUSIBLE, 1, 500),
        ),
    ]
}

fn with_rate(kind: FaultKind, duration: u32, rate: f64) -> FaultConfig {
    FaultConfig {
        rate: Some(rate),
        ..fault(kind, duration)
    }
}

fn case(name: &str, description: &str, fault: FaultConfig, expect: Expectation) -> Case {
    Case {
        name: name.into(),
        description: description.into(),
        can_only: fault.kind.is_can(),
        fault,
        expect,
    }
}

/// Smallest gap every case must keep [m] (the default scenario's gap band, 5 mm).
pub const MIN_GAP_M: f64 = 0.005;

/// Not seen by the controller: it must at least keep the car off the guideway and the gaps in
/// the band.
fn unseen() -> Expectation {
    Expectation {
        no_contact: true,
        min_gap_m: Some(MIN_GAP_M),
        ..Expectation::default()
    }
}

/// Ticks from a stuck accelerometer's first repeated reading until `ACCEL_REJECTED` must be on
/// a command: the firmware's `ACCEL_STUCK_TICKS` plus room for the car to move the measured
/// forces by `ACCEL_STUCK_MOVE_MPS2` (measured on ems-mg: docs/fault-matrix.md).
pub const ACCEL_DETECT_TICKS: u32 = 50;

/// A stuck accelerometer: seen (`ACCEL_REJECTED`) within [`ACCEL_DETECT_TICKS`], no hold or
/// ramp (the law keeps levitating on gaps and currents, so no safety bit at all), the
/// accelerometer taken back once its reading moves again, no contact.
fn accel_rejected() -> Expectation {
    Expectation {
        detect: vec![Detect::Status {
            mask: bit::ACCEL_REJECTED,
            within_ticks: ACCEL_DETECT_TICKS,
        }],
        unnoticed: true,
        cleared: Some(Cleared {
            mask: bit::ACCEL_REJECTED,
            within_ticks: 100,
        }),
        ..unseen()
    }
}

/// The front accelerometer missing: the gap law's pitch mode falls back to the force model and
/// says so (`PITCH_FORCE_MODEL`) from the first tick, no hold or trip, the bit gone within a
/// tick of the reading's return, no contact.
fn front_fallback() -> Expectation {
    Expectation {
        detect: vec![Detect::Status {
            mask: bit::PITCH_FORCE_MODEL,
            within_ticks: 1,
        }],
        unnoticed: true,
        cleared: Some(Cleared {
            mask: bit::PITCH_FORCE_MODEL,
            within_ticks: 1,
        }),
        ..unseen()
    }
}

/// Ticks from a stuck front accelerometer's first repeated reading until `PITCH_FORCE_MODEL`
/// must be on a command: the firmware's `ACCEL_STUCK_TICKS` misses plus room for the midpoint
/// reading to move by `ACCEL_STUCK_MOVE_MPS2` (measured on ems-mg without sensor noise: +61
/// ticks; docs/fault-matrix.md).
pub const FRONT_DETECT_TICKS: u32 = 100;

/// A stuck front accelerometer: rejected by the firmware's `FrontGuard` (the pitch mode on the
/// force model, `PITCH_FORCE_MODEL`) within [`FRONT_DETECT_TICKS`], no hold or trip, taken back
/// once its reading moves again, no contact.
fn front_rejected() -> Expectation {
    Expectation {
        detect: vec![Detect::Status {
            mask: bit::PITCH_FORCE_MODEL,
            within_ticks: FRONT_DETECT_TICKS,
        }],
        cleared: Some(Cleared {
            mask: bit::PITCH_FORCE_MODEL,
            within_ticks: 100,
        }),
        ..front_fallback()
    }
}

/// Seen through `mask` within `within` ticks, held/ramped, recovered within `recover` ticks.
fn seen(mask: u32, within: u32, recover: u32) -> Expectation {
    Expectation {
        detect: vec![Detect::Status {
            mask,
            within_ticks: within,
        }],
        reaction: Some(bit::HOLDING | bit::SAFE_RAMP),
        recover_within_ticks: Some(recover),
        no_contact: true,
        min_gap_m: Some(MIN_GAP_M),
        ..Expectation::default()
    }
}

/// Reacts (held/ramped by the fault's end), recovers within `recover` ticks, no contact; the
/// detection is stated separately (e.g. [`counted`]).
fn reacts(recover: u32) -> Expectation {
    Expectation {
        detect: Vec::new(),
        ..seen(0, 0, recover)
    }
}

fn counted(counter: Counter, mut e: Expectation) -> Expectation {
    e.detect.push(Detect::Counter { counter, min: 1 });
    e
}

/// Ticks the controller is down in `controller_restart` (a process start + handshake).
pub const RESTART_DOWN_TICKS: u32 = 50;

/// Bumpless resume of a restarted controller: no command voltage step larger than this in
/// the ticks after the restart [V], 15 % of the amplifiers' 500 V range. Measured on
/// ems-mg (docs/fault-matrix.md): the undisturbed law's own largest step is 11.9 V; a fresh
/// law started cold at the restart stepped by 489 V (to the limit and back, every tick); with
/// the firmware's join blend (`maglev_firmware::controller::JOIN_BLEND_TICKS`) the largest
/// step is 23 V on inproc/iceoryx2 and 50 V on can-loopback (its first command three ticks
/// later, against an older held command). The first tick's step cannot be zero: the new
/// controller does not know the held voltage, only R0·i.
pub const BUMPLESS_STEP_V: f64 = 75.0;

/// The controller killed and restarted: seen dead (counted), held meanwhile, started again
/// (handshake), resumed bumplessly, back to its normal law within 500 ticks.
fn restarted() -> Expectation {
    let mut e = counted(Counter::PeerDeaths, unseen());
    e.detect.push(Detect::Counter {
        counter: Counter::ControllerRestarts,
        min: 1,
    });
    Expectation {
        holds: true,
        bumpless: Some(Bumpless {
            max_step_v: BUMPLESS_STEP_V,
            ticks: 100,
        }),
        recover_within_ticks: Some(500),
        ..e
    }
}

/// The sensor, amplifier and plant-side cases (every link).
fn plant_side_cases() -> Vec<Case> {
    let mut v = gap_cases(MAGNET);
    v.extend(
        GAP_FAULT_MAGNETS
            .iter()
            .filter(|m| **m != MAGNET)
            .flat_map(|m| gap_cases(*m)),
    );
    v.extend([
        case(
            "accel_stuck",
            "accelerometer stuck for 200 ticks",
            fault(FaultKind::AccelStuck, WINDOW_TICKS),
            accel_rejected(),
        ),
        case(
            "accel_front_dropout",
            "front accelerometer gives no reading for 200 ticks",
            fault(FaultKind::AccelFrontDropout, WINDOW_TICKS),
            front_fallback(),
        ),
        case(
            "accel_front_stuck",
            "front accelerometer stuck for 200 ticks",
            fault(FaultKind::AccelFrontStuck, WINDOW_TICKS),
            front_rejected(),
        ),
        case(
            "amplifier_saturated",
            "amplifier of magnet 2 at its upper limit for 10 ticks",
            on_magnet(FaultKind::AmplifierSaturated, 10),
            unseen(),
        ),
        case(
            "amplifier_dead",
            "amplifier of magnet 2 delivers 0 V for 50 ticks",
            on_magnet(FaultKind::AmplifierDead, 50),
            unseen(),
        ),
        case(
            "plant_stall",
            "plant side sends no sample for 5 ticks (a late tick)",
            fault(FaultKind::PlantStall, 5),
            seen(bit::FAULT_TICK_JUMP, 5, 500),
        ),
        case(
            "controller_restart",
            "controller killed, a new one started 50 ticks later (handshake again)",
            fault(FaultKind::ControllerRestart, RESTART_DOWN_TICKS),
            restarted(),
        ),
    ]);
    v
}

/// The CAN cases (`can-loopback` only).
fn can_cases() -> Vec<Case> {
    vec![
        case(
            "can_loss_random",
            "5 % of CAN frames lost for 200 ticks",
            with_rate(FaultKind::CanFrameLoss, WINDOW_TICKS, 0.05),
            counted(Counter::Lost, unseen()),
        ),
        case(
            "can_loss_burst",
            "every CAN frame lost for 10 ticks",
            with_rate(FaultKind::CanFrameLoss, 10, 1.0),
            // The controller's own FAULT_STALE commands are lost too: the plant side sees the
            // lost frames counted, then the controller still holding when the bus is back.
            counted(Counter::Lost, reacts(500)),
        ),
        case(
            "can_delay",
            "every CAN frame 2 ticks late for 20 ticks",
            FaultConfig {
                delay_ticks: Some(2),
                ..fault(FaultKind::CanDelay, 20)
            },
            // Held-back frames arrive with old counters (stale, rejected); the controller's
            // commands are late with them, so the plant side sees it holding afterwards.
            counted(Counter::Stale, reacts(500)),
        ),
        case(
            "can_bit_flip",
            "one payload bit flipped in 5 % of CAN frames for 200 ticks",
            with_rate(FaultKind::CanBitFlip, WINDOW_TICKS, 0.05),
            counted(Counter::Corrupt, unseen()),
        ),
        case(
            "can_babble",
            "a foreign node sends a frame before half of the frames for 200 ticks",
            with_rate(FaultKind::CanBabble, WINDOW_TICKS, 0.5),
            Expectation {
                unnoticed: true,
                ..unseen()
            },
        ),
        case(
            "can_bus_off",
            "the bus is off for 20 ticks, then recovers",
            fault(FaultKind::CanBusOff, 20),
            // No frame crosses: the amplifiers hold their last command, the controller sees
            // no sample and holds; both come back when the bus does.
            counted(
                Counter::BusErrors,
                Expectation {
                    holds: true,
                    ..reacts(500)
                },
            ),
        ),
    ]
}

/// The whole standard matrix.
pub fn standard() -> Vec<Case> {
    let mut v = plant_side_cases();
    v.extend(can_cases());
    v
}

/// A case whose expectation must fail (the matrix's negative control): a 20-tick gap
/// dropout that is claimed to go unnoticed.
pub fn negative_control() -> Case {
    case(
        "negative_control",
        "gap dropout claimed unnoticed (this expectation must fail)",
        on_magnet(FaultKind::GapDropout, 20),
        Expectation {
            unnoticed: true,
            ..unseen()
        },
    )
}
