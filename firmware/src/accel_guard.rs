//! Accelerometer plausibility: a stuck accelerometer is detected and left out.
//!
//! The gap law's heave force observer ([`crate::gap_law`], module docs item 5) compares the
//! accelerometer with the acceleration the measured magnet forces give,
//! a_F = Σ κ0 (i_k/h_k)² / M0 − g (Eqs. 1, 3). A reading frozen at a_s turns it into a force
//! integrator: δ̂ → a_s − b̂ − a_F, so the commanded force F = M0 (g + u_h − δ̂) becomes the
//! measured force plus M0 (u_h − a_s + b̂), and the car leaves its gap within a fraction of a
//! second (the fault matrix's `accel_stuck`, which touched down on every link).
//!
//! # The check
//! A real accelerometer's reading moves every sample (MEMS noise, and the car is never still
//! to 10 µm/s², the CAN step); a simulated one without noise moves with the car. A reading that
//! stays the same **bit for bit** carries no information by itself (a quiet car, a coarse
//! quantisation), so a repeat alone is not a fault: the reading is *rejected* only when it has
//! stayed bit-identical for [`ACCEL_STUCK_TICKS`] ticks **while a_F moved** by at least
//! [`ACCEL_STUCK_MOVE_MPS2`] from its value at the run's start — the car's acceleration
//! changed and the sensor did not see it. The move also bounds what the stuck reading can
//! have taught the observer by then (and that is undone, below). With noisy current readings
//! a_F moves by that much within the 8 ticks (ems-mg with `sensors.current_noise_a = 0.1`:
//! rejected 8 ticks after the fault's start); without noise the car's own motion takes longer
//! (28 ticks on ems-mg at 300 km/h).
//!
//! On rejection ([`maglev_shared::status::command::ACCEL_REJECTED`] on every command while it
//! lasts): the force observer's δ̂ goes back to its value before the repeats began (what it
//! learnt from the stuck value is dropped) and holds; the vertical estimator takes, instead of
//! the reading, what a sound accelerometer would read if that δ̂ holds, a_F + δ̂ + b̂ (a_F of
//! the tick before, b̂ its own bias estimate: the heave acceleration of the measured forces, as
//! the pitch estimator always does with the moment), and its bias state absorbs what δ̂ no
//! longer follows; the law keeps levitating on gaps and currents. The rejection ends once the
//! reading has changed on [`ACCEL_RELEASE_TICKS`] consecutive ticks; the estimator's bias goes
//! back to its value at the rejection (what it absorbed meanwhile was not the sensor's bias).
//!
//! Measured on the heave-only test plant (`firmware/tests/accel_guard.rs`, EMS-MG gains):
//! predicting with no acceleration at all instead (gaps only, at the estimator's bandwidth) left
//! the skyhook velocity lagging so far that the loop oscillated with a growing amplitude after
//! a 3 % weight step; with the replacement the loop stays stable, but the ∫e and the bias
//! state are slow: a 1 % weight step *while rejected* costs ≈ 8 mm of gap and 3 % reaches the
//! rail. The check protects against the stuck reading itself (which on its own drives the car
//! to the rail, the fault matrix's `accel_stuck`), not against every disturbance during it.
//!
//! Only the gap law forms a_F (`GapLaw::force_accel_mps2`); under the paper law (whose PID
//! does not use the accelerometer; only the LQR actuator's estimate does) a_F stays 0 and a
//! stuck reading is not rejected.
//!
//! Cost on the tick: one comparison of the reading's bits with the previous one and a flag
//! test; everything else runs only on a repeated reading ([`AccelGuard::judge`], cold).

use maglev_shared::status::command;

use crate::estimator::VerticalEstimator;
use crate::gap_law::GapLaw;

/// Bit-identical readings in a row (after the first) before a stuck accelerometer is rejected.
pub const ACCEL_STUCK_TICKS: u32 = 8;
/// Least move of the force-implied acceleration a_F over the repeated readings [m/s²].
pub const ACCEL_STUCK_MOVE_MPS2: f32 = 0.05;
/// Consecutive changing readings that end a rejection.
pub const ACCEL_RELEASE_TICKS: u32 = 20;

/// The check's memory (module docs). `#[repr(C)]`: the two words the tick reads first.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct AccelGuard {
    /// Bits of the last accepted-or-judged reading.
    prev_bits: u32,
    /// [`command::ACCEL_REJECTED`] while rejected, else 0 (OR-ed into the command status).
    status: u32,
    /// A repeat run or a rejection is under way: every reading goes through [`Self::judge`].
    watching: bool,
    /// Bit-identical readings so far in this run.
    repeats: u32,
    /// Consecutive changed readings while rejected.
    changes: u32,
    /// a_F at the run's first repeat [m/s²].
    anchor_mps2: f32,
    /// Largest |a_F − anchor| over the run [m/s²].
    moved_mps2: f32,
    /// The force observer's δ̂ before the run began [m/s²].
    deficit_mps2: f32,
    /// The estimator's accelerometer bias when the reading was rejected [m/s²].
    bias_mps2: f32,
    /// Ticks on which the reading was rejected (saturating).
    rejected_ticks: u32,
}

impl Default for AccelGuard {
    /// No reading seen: the previous bits are a NaN's, which no admitted (finite) reading has.
    fn default() -> Self {
        Self {
            prev_bits: NO_READING,
            status: 0,
            watching: false,
            repeats: 0,
            changes: 0,
            anchor_mps2: 0.0,
            moved_mps2: 0.0,
            deficit_mps2: 0.0,
            bias_mps2: 0.0,
            rejected_ticks: 0,
        }
    }
}

/// The bits of a quiet NaN: never equal to a finite reading's.
const NO_READING: u32 = 0x7FC0_0001;

impl AccelGuard {
    /// [`command::ACCEL_REJECTED`] while the accelerometer is rejected, else 0.
    #[inline]
    pub fn status(&self) -> u32 {
        self.status
    }

    /// Ticks on which the reading was rejected.
    pub fn rejected_ticks(&self) -> u32 {
        self.rejected_ticks
    }

    /// Whether this tick's valid, in-range reading `accel_mps2` may be used (module docs);
    /// `law` gives a_F (of the tick before: the law runs after the estimator has taken the
    /// reading) and holds the force observer.
    #[inline]
    pub fn admit(
        &mut self,
        accel_mps2: f32,
        law: &mut GapLaw,
        estimator: &mut VerticalEstimator,
    ) -> bool {
        let bits = accel_mps2.to_bits();
        if bits != self.prev_bits && !self.watching {
            self.prev_bits = bits;
            return true;
        }
        self.judge(bits, law, estimator)
    }

    /// A repeated reading, or any reading during a run or a rejection (module docs).
    #[cold]
    #[inline(never)]
    fn judge(&mut self, bits: u32, law: &mut GapLaw, estimator: &mut VerticalEstimator) -> bool {
        let rejected = self.status != 0;
        if bits == self.prev_bits {
            let a_f = law.force_accel_mps2();
            if self.repeats == 0 {
                self.anchor_mps2 = a_f;
                self.moved_mps2 = 0.0;
                self.deficit_mps2 = law.force_deficit_mps2();
            }
            self.repeats = self.repeats.saturating_add(1);
            let moved = (a_f - self.anchor_mps2).abs();
            // Written so that a NaN move does not count.
            if moved > self.moved_mps2 {
                self.moved_mps2 = moved;
            }
            self.changes = 0;
            if !rejected
                && self.repeats >= ACCEL_STUCK_TICKS
                && self.moved_mps2 >= ACCEL_STUCK_MOVE_MPS2
            {
                self.status = command::ACCEL_REJECTED;
                law.set_force_deficit_mps2(self.deficit_mps2);
                self.bias_mps2 = estimator.estimate().accel_bias_mps2;
            }
        } else {
            self.prev_bits = bits;
            self.repeats = 0;
            if rejected {
                self.changes = self.changes.saturating_add(1);
                if self.changes >= ACCEL_RELEASE_TICKS {
                    self.status = 0;
                    self.changes = 0;
                    estimator.set_accel_bias_mps2(self.bias_mps2);
                }
            }
        }
        self.watching = self.status != 0 || self.repeats != 0;
        if self.status == 0 {
            return true;
        }
        self.rejected_ticks = self.rejected_ticks.saturating_add(1);
        false
    }
}

/// The front accelerometer's stuck check (the gap law's pitch mode, `gap_law` module docs item
/// 5b), against the midpoint reading instead of the measured forces: a tick on which the
/// (admitted) midpoint reading changed while the front one stayed bit for bit the same is a
/// *miss*; the front reading is *rejected* once [`ACCEL_STUCK_TICKS`] misses in a row (no front
/// change in between; ticks on which neither reading changed do not count either way) have
/// seen the midpoint move by at least [`ACCEL_STUCK_MOVE_MPS2`] from its value before the first
/// miss: the car body moved and the front sensor did not see it. On rejection the pitch force
/// observer's δ̂_p goes back to its value before the misses began and the pitch mode runs on the
/// force model (`command::PITCH_FORCE_MODEL`, as for a missing reading) until the front reading
/// has changed on [`ACCEL_RELEASE_TICKS`] consecutive ticks.
///
/// Cost on the tick: two bit comparisons and two stores; the bookkeeping runs out of line, only
/// on a miss or while rejected — never on a tick where the midpoint reading repeats, the one
/// on which [`AccelGuard`]'s own check runs out of line (the two do not add up on the worst
/// tick; a car at rest repeats both readings and runs neither).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct FrontGuard {
    /// Bits of the last front reading seen.
    prev_bits: u32,
    /// Bits of the midpoint reading of the same tick.
    prev_mid_bits: u32,
    /// The reading is rejected.
    rejected: bool,
    /// Misses in a row so far.
    misses: u32,
    /// Consecutive changed readings while rejected.
    changes: u32,
    /// The midpoint reading before the first miss [m/s²].
    anchor_mps2: f32,
    /// Largest |midpoint − anchor| over the misses [m/s²].
    moved_mps2: f32,
    /// The pitch force observer's δ̂_p before the first miss [rad/s²].
    deficit_radps2: f32,
    /// Ticks on which the front reading was rejected (saturating).
    rejected_ticks: u32,
}

impl Default for FrontGuard {
    fn default() -> Self {
        Self {
            prev_bits: NO_READING,
            prev_mid_bits: NO_READING,
            rejected: false,
            misses: 0,
            changes: 0,
            anchor_mps2: 0.0,
            moved_mps2: 0.0,
            deficit_radps2: 0.0,
            rejected_ticks: 0,
        }
    }
}

impl FrontGuard {
    /// Ticks on which the front reading was rejected as stuck.
    pub fn rejected_ticks(&self) -> u32 {
        self.rejected_ticks
    }

    /// Whether this tick's valid, in-range front reading `front_mps2` may be used, given this
    /// tick's admitted midpoint reading `mid_mps2`; `law` holds the pitch force observer.
    #[inline]
    pub fn admit(&mut self, front_mps2: f32, mid_mps2: f32, law: &mut GapLaw) -> bool {
        let (bits, mid_bits) = (front_mps2.to_bits(), mid_mps2.to_bits());
        let same = bits == self.prev_bits;
        let mid_moved = mid_bits != self.prev_mid_bits;
        let prev_mid = f32::from_bits(self.prev_mid_bits);
        self.prev_bits = bits;
        self.prev_mid_bits = mid_bits;
        if !self.rejected && !(same && mid_moved) {
            if !same {
                self.misses = 0;
            }
            return true;
        }
        self.judge(same, prev_mid, mid_mps2, law)
    }

    /// A miss, or any reading while rejected (type docs).
    #[cold]
    #[inline(never)]
    fn judge(&mut self, same: bool, prev_mid: f32, mid_mps2: f32, law: &mut GapLaw) -> bool {
        if same {
            if !self.rejected {
                if self.misses == 0 {
                    self.anchor_mps2 = prev_mid;
                    self.moved_mps2 = 0.0;
                    self.deficit_radps2 = law.pitch_deficit_radps2();
                }
                self.misses = self.misses.saturating_add(1);
                let moved = (mid_mps2 - self.anchor_mps2).abs();
                // Written so that a NaN move does not count.
                if moved > self.moved_mps2 {
                    self.moved_mps2 = moved;
                }
                if self.misses >= ACCEL_STUCK_TICKS && self.moved_mps2 >= ACCEL_STUCK_MOVE_MPS2 {
                    self.rejected = true;
                    law.set_pitch_deficit_radps2(self.deficit_radps2);
                }
            }
            self.changes = 0;
        } else {
            self.misses = 0;
            self.changes = self.changes.saturating_add(1);
            if self.changes >= ACCEL_RELEASE_TICKS {
                self.rejected = false;
                self.changes = 0;
            }
        }
        if self.rejected {
            self.rejected_ticks = self.rejected_ticks.saturating_add(1);
        }
        !self.rejected
    }
}
