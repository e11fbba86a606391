//! What a fault case must show, and the checks that compare it with a run.

use maglev_shared::status::command;

use super::observe::{SAFETY_BITS, StatusTrace};
use crate::link::LinkStats;

/// A link counter a detection may name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Counter {
    /// Frames or samples lost (sequence gaps).
    Lost,
    /// Frames with a stale sequence counter.
    Stale,
    /// Frames rejected for a bad checksum or layout.
    Corrupt,
    /// Commands that arrived late or answered an old tick.
    CommandsLate,
    /// Ticks the bus was off.
    BusErrors,
    /// Times the plant side found its controller dead.
    PeerDeaths,
    /// Controllers started again (handshake agreed again).
    ControllerRestarts,
}

impl Counter {
    /// Its name in the verdict table (the `LinkStats` field).
    pub fn name(self) -> &'static str {
        match self {
            Self::Lost => "lost",
            Self::Stale => "stale",
            Self::Corrupt => "corrupt",
            Self::CommandsLate => "commands_late",
            Self::BusErrors => "bus_errors",
            Self::PeerDeaths => "peer_deaths",
            Self::ControllerRestarts => "controller_restarts",
        }
    }

    fn of(self, s: &LinkStats) -> u64 {
        match self {
            Self::Lost => s.lost,
            Self::Stale => s.stale,
            Self::Corrupt => s.corrupt,
            Self::CommandsLate => s.commands_late,
            Self::BusErrors => s.bus_errors,
            Self::PeerDeaths => s.peer_deaths,
            Self::ControllerRestarts => s.controller_restarts,
        }
    }
}

/// How a fault must be detected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Detect {
    /// A command carries a status bit of `mask` within `within_ticks` of the fault's start.
    Status {
        /// Fault bits (`maglev_shared::status::command`).
        mask: u32,
        /// Ticks from the fault's first tick.
        within_ticks: u32,
    },
    /// A link counter reaches at least `min` over the run.
    Counter {
        /// The counter.
        counter: Counter,
        /// Its least value.
        min: u64,
    },
}

/// What a fault case must show.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Expectation {
    /// Every one of these detections.
    pub detect: Vec<Detect>,
    /// The controller's safe reaction: a command with a bit of this mask (e.g. HOLDING or
    /// SAFE_RAMP) while the fault acts.
    pub reaction: Option<u32>,
    /// Back on the normal law (ACTIVE, no safety bit, to the end of the run) within this many
    /// ticks of the fault's end.
    pub recover_within_ticks: Option<u32>,
    /// The controller's safety logic never acts (a fault it is not meant to see, or one the
    /// protocol absorbs).
    pub unnoticed: bool,
    /// No magnet touches the guideway.
    pub no_contact: bool,
    /// The smallest gap of any magnet stays at or above this [m].
    pub min_gap_m: Option<f64>,
    /// The amplifiers hold the last command on every tick the fault acts after the first
    /// (the plant side's reaction to a silent controller).
    pub holds: bool,
    /// Bumpless resume: no magnet's command voltage steps by more than this from one tick to
    /// the next in the ticks given after the fault's end [V] (see [`Bumpless`]).
    pub bumpless: Option<Bumpless>,
    /// A status bit that must be gone again (e.g. a rejected sensor taken back; see
    /// [`Cleared`]).
    pub cleared: Option<Cleared>,
}

/// A status bit of `mask` on no command from `within_ticks` after the fault's end to the end
/// of the run (and the run reaches that tick).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Cleared {
    /// Status bits (`maglev_shared::status::command`).
    pub mask: u32,
    /// Ticks from the fault's end.
    pub within_ticks: u32,
}

/// What "bumpless" means for a resumed law: the largest tick-to-tick step of any magnet's
/// commanded voltage in `ticks` ticks from the fault's end (the resume, its first command
/// against the held one included) stays within `max_step_v`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bumpless {
    /// The largest allowed step [V].
    pub max_step_v: f64,
    /// Ticks from the fault's end checked.
    pub ticks: u32,
}

/// What a run showed, as the checks read it.
pub struct Observed<'a> {
    /// The status of every tick.
    pub trace: &'a StatusTrace,
    /// The link's counters.
    pub stats: LinkStats,
    /// A magnet touched the guideway.
    pub contact: bool,
    /// Smallest gap of any magnet [m].
    pub gap_min_m: f64,
    /// The fault's first tick.
    pub start_tick: u32,
    /// The fault's first tick after its end.
    pub end_tick: u32,
}

/// One checked statement of an expectation.
#[derive(Clone, Debug, PartialEq)]
pub struct Check {
    /// What was expected (e.g. `detected: FAULT_STALE within 5 ticks`).
    pub expected: String,
    /// What the run showed.
    pub observed: String,
    /// Whether they agree.
    pub passed: bool,
}

/// The names of the status bits of `mask`, `|`-joined.
pub fn bit_names(mask: u32) -> String {
    const NAMES: [(u32, &str); 13] = [
        (command::FAULT_GAP_IMPLAUSIBLE, "FAULT_GAP_IMPLAUSIBLE"),
        (
            command::FAULT_CURRENT_IMPLAUSIBLE,
            "FAULT_CURRENT_IMPLAUSIBLE",
        ),
        (command::FAULT_NON_FINITE, "FAULT_NON_FINITE"),
        (command::FAULT_TICK_JUMP, "FAULT_TICK_JUMP"),
        (command::FAULT_REPEATED, "FAULT_REPEATED"),
        (command::FAULT_STALE, "FAULT_STALE"),
        (command::FAULT_BAD_SAMPLE, "FAULT_BAD_SAMPLE"),
        (command::HOLDING, "HOLDING"),
        (command::SAFE_RAMP, "SAFE_RAMP"),
        (command::VOLTAGE_LIMITED, "VOLTAGE_LIMITED"),
        (command::FORCE_LIMITED, "FORCE_LIMITED"),
        (command::ACCEL_REJECTED, "ACCEL_REJECTED"),
        (command::PITCH_FORCE_MODEL, "PITCH_FORCE_MODEL"),
    ];
    let names: Vec<&str> = NAMES
        .iter()
        .filter(|(b, _)| mask & b != 0)
        .map(|(_, n)| *n)
        .collect();
    if names.is_empty() {
        format!("{mask:#x}")
    } else {
        names.join("|")
    }
}

impl Expectation {
    /// Every statement of the expectation checked against `o`, in a fixed order.
    pub fn check(&self, o: &Observed) -> Vec<Check> {
        let mut out: Vec<Check> = self.detect.iter().map(|d| check_detect(d, o)).collect();
        if let Some(mask) = self.reaction {
            let got = o
                .trace
                .first_with(mask, o.start_tick, o.end_tick.saturating_add(1));
            out.push(Check {
                expected: format!("safe reaction: {} while the fault acts", bit_names(mask)),
                observed: got.map_or("none".into(), |t| format!("tick {t}")),
                passed: got.is_some(),
            });
        }
        if let Some(n) = self.recover_within_ticks {
            let got = o.trace.settled_from(o.end_tick);
            let late = got.map(|t| t.saturating_sub(o.end_tick));
            out.push(Check {
                expected: format!("recovered within {n} ticks of the fault's end"),
                observed: late.map_or("never".into(), |d| format!("after {d} ticks")),
                passed: late.is_some_and(|d| d <= n),
            });
        }
        if self.unnoticed {
            let got = o.trace.first_with(SAFETY_BITS, 0, u32::MAX);
            out.push(Check {
                expected: "unnoticed: no safety bit in the run".into(),
                observed: got.map_or("none".into(), |t| {
                    format!(
                        "{} at tick {t}",
                        bit_names(o.trace.status[t as usize] & SAFETY_BITS)
                    )
                }),
                passed: got.is_none(),
            });
        }
        if self.holds {
            let from = o.start_tick.saturating_add(1);
            let fresh = o.trace.first_fresh(from, o.end_tick);
            out.push(Check {
                expected: "safe reaction: the amplifiers hold the last command while it acts"
                    .into(),
                observed: fresh.map_or("held on every tick".into(), |t| {
                    format!("a new command on tick {t}")
                }),
                passed: fresh.is_none() && o.end_tick > from,
            });
        }
        if let Some(b) = self.bumpless {
            let to = o.end_tick.saturating_add(b.ticks);
            let (step, at) = o.trace.largest_step(o.end_tick, to);
            out.push(Check {
                expected: format!(
                    "bumpless: voltage step ≤ {:.2} V in the {} ticks from the resume",
                    b.max_step_v, b.ticks
                ),
                observed: format!("largest {step:.3} V at tick {at}"),
                passed: f64::from(step) <= b.max_step_v && (to as usize) <= o.trace.status.len(),
            });
        }
        if let Some(c) = self.cleared {
            let from = o.end_tick.saturating_add(c.within_ticks);
            let last = o.trace.last_with(c.mask);
            out.push(Check {
                expected: format!(
                    "cleared: no {} from {} ticks after the fault's end",
                    bit_names(c.mask),
                    c.within_ticks
                ),
                observed: last.map_or("never set".into(), |t| {
                    format!(
                        "last on tick {t} (+{} from the end)",
                        i64::from(t) - i64::from(o.end_tick)
                    )
                }),
                passed: last.is_none_or(|t| t < from) && (from as usize) < o.trace.status.len(),
            });
        }
        if self.no_contact {
            out.push(Check {
                expected: "no contact".into(),
                observed: if o.contact { "contact" } else { "none" }.into(),
                passed: !o.contact,
            });
        }
        if let Some(min) = self.min_gap_m {
            out.push(Check {
                expected: format!("smallest gap ≥ {:.2} mm", min * 1e3),
                observed: format!("{:.2} mm", o.gap_min_m * 1e3),
                passed: o.gap_min_m >= min,
            });
        }
        out
    }
}

fn check_detect(d: &Detect, o: &Observed) -> Check {
    match *d {
        Detect::Status { mask, within_ticks } => {
            let to = o.start_tick.saturating_add(within_ticks);
            let got = o.trace.first_with(mask, o.start_tick, to.saturating_add(1));
            Check {
                expected: format!("detected: {} within {within_ticks} ticks", bit_names(mask)),
                observed: got.map_or("not within the window".into(), |t| {
                    format!("tick {t} (+{})", t - o.start_tick)
                }),
                passed: got.is_some(),
            }
        }
        Detect::Counter { counter, min } => {
            let v = counter.of(&o.stats);
            Check {
                expected: format!("detected: link counter {} ≥ {min}", counter.name()),
                observed: format!("{} = {v}", counter.name()),
                passed: v >= min,
            }
        }
    }
}
