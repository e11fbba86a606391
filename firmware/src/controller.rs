//! The levitation controller: a levitation law — the paper's per-magnet PID (Eq. 5,
//! [`crate::pid`]) or the gap-holding law ([`crate::gap_law`], `ControllerParams::gap_law`) —
//! plus the LQR actuator (Eq. 14, [`crate::lqr`]), the vertical estimator
//! ([`crate::estimator`]) and the safety state machine (the same for both laws; on recovery the gap law keeps its
//! integrators and forgets its previous command, the PID takes the bumpless transfer below).
//!
//! # Safety state machine
//! Every call of [`Controller::step`] classifies its sample:
//!
//! | check | fault bit | sample data used? | kind |
//! |---|---|---|---|
//! | `version != SAMPLE_VERSION` or `magnet_count != K` | `FAULT_BAD_SAMPLE` | no, tick not recorded (the next good sample after it is a tick jump unless it reuses that tick) | data |
//! | tick = last tick, or older (wrapping u32 difference ≥ 2³¹) | `FAULT_REPEATED` | no, tick not recorded | transport |
//! | tick > last tick + 1 (samples missing) | `FAULT_TICK_JUMP` | no (tick recorded) | transport |
//! | sensor `LINK_DEGRADED` bit (values are the last good ones) | `FAULT_STALE` | no | transport |
//! | no sample by the deadline ([`Controller::step_missing`]) | `FAULT_STALE` | — | transport |
//! | gap outside [max(gap_min, 1 µm), gap_max] | `FAULT_GAP_IMPLAUSIBLE` | no | data |
//! | \|current\| > current_max | `FAULT_CURRENT_IMPLAUSIBLE` | no | data |
//! | NaN/inf in a gap or current (also sets the matching bit above), in the accelerometer reading when `ACCEL_VALID`, or in the truth fields when `ideal_state` and `TRUTH_VALID` | `FAULT_NON_FINITE` | no | data |
//!
//! A non-finite or out-of-range *front* accelerometer reading is not a fault of the tick: the
//! gap law's pitch mode treats it as missing (`PITCH_FORCE_MODEL`, [`crate::gap_law`] item 5b).
//!
//! The per-magnet `MAGNET_VALID` bits are not required (a plant may leave them clear); a CAN
//! receiver reports a missing or rejected frame through `LINK_DEGRADED`, which is enough.
//!
//! A tick with any fault bit is *faulty*; the controller's memory (PID, estimator) is not
//! advanced by it. Modes (bit in `CommandSample::status`):
//!
//! * **Normal** (`ACTIVE`): the law runs; its output becomes the *last good output*.
//! * **Hold** (`HOLDING`): consecutive faulty ticks 1..=`hold_ticks` repeat the last good output
//!   (voltages and LQR force). The first good sample returns to Normal at once: the integrators
//!   are kept, the derivative memory is re-seeded (no kick).
//! * **Ramp** (`SAFE_RAMP`): from faulty tick `hold_ticks + 1` on, the outputs move linearly from
//!   the last good output to `safe_voltage_v` (LQR force to 0 N) over ceil(`ramp_s`/T) ticks,
//!   then stay there.
//!   The ramp keeps progressing on good ticks too; `recover_ticks` consecutive good samples end
//!   it: a bumpless transfer (each integrator set so that the law's output equals the ramp's
//!   present output, [`crate::pid::PidGains::bumpless`]) and back to Normal.
//!
//! # Joining a running plant
//! A controller whose first good sample is not tick 0 (restarted mid-run: a new `maglev-ctl`
//! after a crash, a board reset) starts its law from no history while the car is wherever the
//! held command has taken it; started cold, the gap law stepped from the held 10–20 V to the
//! 500 V limit and back. For [`JOIN_BLEND_TICKS`] ticks its output moves linearly from
//! V = R0·i (Eq. 4 with d(i/h)/dt = 0) to the law's own output. A run that starts at tick 0
//! is unchanged.
//!
//! # What is a trip (`maglev_shared::status::command::TRIP`)
//! The reaction is the same for every fault kind; what differs is whether the tick counts as a
//! *safety trip* (the run's `safety_trip`, a campaign's trip column):
//!
//! | faulty tick | output | trip? |
//! |---|---|---|
//! | transport fault, run ≤ `hold_ticks` (a lost CAN frame, a late sample) | last good output (**bridged**) | no |
//! | data fault (implausible, non-finite or malformed sample), any run length | last good output | yes |
//! | any fault, run > `hold_ticks` | safe ramp | yes |
//!
//! A bridged tick costs one period of the last command: the gap law keeps its previous command
//! u⁻ (it *is* the command that was held), its integrators and its force observer. So 1 % of
//! frames lost at random is ridden through (`hold_ticks` + 1 losses in a row trip); a link that
//! stays silent for more than `hold_ticks` periods is not.
//!
//! Before the first good sample the "last good output" is the equilibrium command V0 on every
//! magnet and 0 N. Every output is finite and within the amplifier's limits in every mode.

use maglev_shared::params::ControllerParams;
use maglev_shared::status::{command, sensor};
use maglev_shared::{CommandSample, MAX_MAGNETS, SAMPLE_VERSION, SensorSample};

use crate::accel_guard::{AccelGuard, FrontGuard};
use crate::estimator::{VerticalEstimate, VerticalEstimator};
use crate::gap_law::GapLaw;
use crate::lqr::LqrGains;
use crate::pid::{PidGains, PidState, clampf, finite_or};

/// Smallest gap the controller accepts whatever `gap_min_m` says [m]; keeps i/h finite.
pub const GAP_FLOOR_M: f32 = 1.0e-6;

/// The safety mode (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// The normal law runs.
    Normal,
    /// The last good output is held.
    Hold,
    /// The outputs ramp to (or stay at) the safe voltage.
    Ramp,
}

/// Counters for diagnostics (all saturating).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Diagnostics {
    /// Calls of `step` and `step_missing`.
    pub ticks: u32,
    /// Ticks on which the normal law ran.
    pub good_ticks: u32,
    /// Faulty ticks.
    pub faulty_ticks: u32,
    /// Ticks with `FAULT_GAP_IMPLAUSIBLE`.
    pub gap_faults: u32,
    /// Ticks with `FAULT_CURRENT_IMPLAUSIBLE`.
    pub current_faults: u32,
    /// Ticks with `FAULT_NON_FINITE`.
    pub non_finite_faults: u32,
    /// Ticks with `FAULT_TICK_JUMP`.
    pub tick_jumps: u32,
    /// Samples missed, summed over all tick jumps.
    pub missed_samples: u32,
    /// Ticks with `FAULT_REPEATED`.
    pub repeated: u32,
    /// Ticks with `FAULT_STALE`.
    pub stale: u32,
    /// Ticks with `FAULT_BAD_SAMPLE`.
    pub bad_samples: u32,
    /// Ticks on which a voltage hit an amplifier limit.
    pub voltage_limited: u32,
    /// Ticks on which the LQR force hit its limit.
    pub force_limited: u32,
    /// `ideal_state` ticks without `TRUTH_VALID` (the estimate was used instead).
    pub truth_missing: u32,
    /// Ticks whose accelerometer reading was missing or implausible.
    pub accel_missing: u32,
    /// Gap-law ticks without a usable front accelerometer reading: the pitch mode ran on the
    /// force model (`command::PITCH_FORCE_MODEL`).
    pub accel_front_missing: u32,
    /// Entries into the safe ramp.
    pub ramps: u32,
    /// Recoveries from the safe ramp.
    pub recoveries: u32,
}

/// Per-magnet PID + LQR + estimator + safety (module docs). Allocation-free; `step` is
/// deterministic and never panics.
///
/// Field order is part of the instruction budget (`scripts/mcu/budget.sh`): `#[repr(C)]` keeps
/// what every tick reads or writes first, within the ±1 020-byte immediate offset of the
/// Cortex-M4's VLDR/VSTR from `self` (a hot f32 beyond it costs an address computation at each
/// use); the gap law's rail preview ring (512 B) is the last hot-path member, and what only the
/// PID law, the safety ramp, the join blend or a reset reads (the PID gains and memories, the
/// join voltages, `params`, 200 B) comes after it.
#[derive(Clone, Debug)]
#[repr(C)]
pub struct Controller {
    // Read or written on every tick.
    k: usize,
    last_tick: u32,
    fault_run: u32,
    good_run: u32,
    /// Ticks of the join blend left (module docs, "Joining a running plant").
    join_left: u32,
    gamma0_apm: f32,
    gap_lo_m: f32,
    gap_hi_m: f32,
    current_max_a: f32,
    last_force_n: f32,
    mode: Mode,
    have_tick: bool,
    law_started: bool,
    ideal_state: bool,
    gap_law: bool,
    diag: Diagnostics,
    /// The accelerometer's plausibility (a stuck reading is rejected).
    accel: AccelGuard,
    /// The front accelerometer's plausibility (a stuck reading is rejected).
    front: FrontGuard,
    lqr: LqrGains,
    last_voltage_v: [f32; MAX_MAGNETS],
    estimator: VerticalEstimator,
    gap: GapLaw,
    // Cold: the PID law, the safety ramp, the join blend, `reset`/`apply_params`.
    pid: PidGains,
    pids: [PidState; MAX_MAGNETS],
    safe_voltage_v: f32,
    ramp_ticks: u32,
    ramp_step: f32,
    hold_ticks: u32,
    recover_ticks: u32,
    ramp_n: u32,
    ramp_frac: f32,
    /// The voltages the join blend starts from: R0·i per magnet at the joining tick.
    join_hold_v: [f32; MAX_MAGNETS],
    params: ControllerParams,
}

/// Ticks over which a controller that joins a running plant blends from holding the present
/// flux (V = R0·i, Eq. 4 with d(i/h)/dt = 0) to the law's output.
pub const JOIN_BLEND_TICKS: u32 = 40;

impl Controller {
    /// A controller at rest (equilibrium command, no history) for these parameters. Everything
    /// per-tick is precomputed here; parameters are sanitised (non-finite → 0, K capped at
    /// [`MAX_MAGNETS`], a non-positive period → 1 ms) so `step` cannot produce NaN.
    pub fn new(params: ControllerParams) -> Self {
        let k = params.magnet_count.min(MAX_MAGNETS);
        let t = if params.period_s.is_finite() && params.period_s > 0.0 {
            params.period_s
        } else {
            1.0e-3
        };
        let pid = PidGains::new(
            params.kp,
            params.ki,
            params.kd,
            params.derivative_filter_s,
            t,
            params.bias_voltage_v,
            params.voltage_min_v,
            params.voltage_max_v,
        );
        let lqr = LqrGains::from_gains(
            params.lqr_k_pos_npm,
            params.lqr_k_vel_nspm,
            params.lqr_force_limit_n,
        );
        let estimator = VerticalEstimator::new(
            t,
            params.estimator_bandwidth_hz,
            &params.magnet_positions_m,
            k,
            params.nominal_gap_m,
        );
        let ramp_s = finite_or(params.ramp_s, 0.0);
        // ceil(ramp_s / T) ticks, at least 1 (f32 → u32 casts saturate).
        let ramp_ticks = (libm::ceilf(ramp_s / t - 1.0e-3) as u32).max(1);
        let mut last_voltage_v = [0.0f32; MAX_MAGNETS];
        for v in last_voltage_v.iter_mut().take(k) {
            *v = pid.bias_v;
        }
        Self {
            k,
            gamma0_apm: finite_or(params.gamma0_apm, 0.0),
            gap_lo_m: finite_or(params.gap_min_m, 0.0).max(GAP_FLOOR_M),
            gap_hi_m: finite_or(params.gap_max_m, 0.0),
            current_max_a: finite_or(params.current_max_a, 0.0),
            pid,
            lqr,
            estimator,
            safe_voltage_v: clampf(
                finite_or(params.safe_voltage_v, 0.0),
                pid.voltage_min_v,
                pid.voltage_max_v,
            ),
            ramp_ticks,
            ramp_step: 1.0 / ramp_ticks as f32,
            hold_ticks: params.hold_ticks,
            recover_ticks: params.recover_ticks.max(1),
            ideal_state: params.ideal_state,
            gap_law: params.gap_law,
            gap: GapLaw::new(&params, t, k),
            pids: [PidState::default(); MAX_MAGNETS],
            last_voltage_v,
            last_force_n: 0.0,
            mode: Mode::Normal,
            fault_run: 0,
            good_run: 0,
            ramp_n: 0,
            ramp_frac: 0.0,
            last_tick: 0,
            have_tick: false,
            law_started: false,
            join_left: 0,
            join_hold_v: [0.0; MAX_MAGNETS],
            diag: Diagnostics::default(),
            accel: AccelGuard::default(),
            front: FrontGuard::default(),
            params,
        }
    }

    /// Back to the state of [`Controller::new`] with the same parameters.
    pub fn reset(&mut self) {
        *self = Self::new(self.params);
    }

    /// Take new parameters at a tick boundary without a bump (live tuning): the constants are
    /// recomputed as [`Controller::new`] does, the memory — PID and modal integrators, estimator
    /// states, last outputs, safety mode and counters, tick history — is kept, so the next
    /// `step` continues from where this one left off with the new gains and limits. A change of
    /// K or of the law (gap ↔ paper) cannot carry the state and starts the law at rest.
    /// Allocation-free, no panic path.
    pub fn apply_params(&mut self, params: ControllerParams) {
        let mut next = Self::new(params);
        if next.k == self.k && next.gap_law == self.gap_law {
            next.gap.carry_state_from(&self.gap);
            next.estimator.carry_state_from(&self.estimator);
            next.pids = self.pids;
            next.last_voltage_v = self.last_voltage_v;
            next.last_force_n = self.last_force_n;
            next.mode = self.mode;
            next.fault_run = self.fault_run;
            next.good_run = self.good_run;
            next.ramp_n = self.ramp_n;
            next.ramp_frac = self.ramp_frac;
            next.last_tick = self.last_tick;
            next.have_tick = self.have_tick;
            next.law_started = self.law_started;
            next.join_left = self.join_left;
            next.join_hold_v = self.join_hold_v;
            next.diag = self.diag;
            next.accel = self.accel;
            next.front = self.front;
        }
        *self = next;
    }

    /// The parameters this controller was built from.
    pub fn params(&self) -> &ControllerParams {
        &self.params
    }

    /// Counters since `new`/`reset`.
    pub fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }

    /// The current safety mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The measured vertical estimate (u_v, u̇_v, accelerometer bias) after the last good tick.
    pub fn estimate(&self) -> VerticalEstimate {
        self.estimator.estimate()
    }

    /// The discrete PID coefficients in use (Eq. 5, see [`crate::pid`]).
    pub fn pid_gains(&self) -> &PidGains {
        &self.pid
    }

    /// The front accelerometer's stuck check.
    pub fn front_guard(&self) -> &FrontGuard {
        &self.front
    }

    /// The gap-holding law's state (used when `ControllerParams::gap_law`).
    pub fn gap_law(&self) -> &GapLaw {
        &self.gap
    }

    /// The LQR gains in use (Eq. 14).
    pub fn lqr_gains(&self) -> &LqrGains {
        &self.lqr
    }

    /// One control period: the command answering `sample` (module docs for the faults).
    pub fn step(&mut self, sample: &SensorSample) -> CommandSample {
        self.diag.ticks = self.diag.ticks.saturating_add(1);
        let mut faults = 0u32;
        if sample.version != SAMPLE_VERSION || sample.magnet_count as usize != self.k || self.k == 0
        {
            faults |= command::FAULT_BAD_SAMPLE;
        } else {
            let d = sample.tick.wrapping_sub(self.last_tick);
            if self.have_tick && (d == 0 || d > i32::MAX as u32) {
                faults |= command::FAULT_REPEATED;
            } else {
                if self.have_tick && d > 1 {
                    faults |= command::FAULT_TICK_JUMP;
                    self.diag.missed_samples = self.diag.missed_samples.saturating_add(d - 1);
                }
                self.last_tick = sample.tick;
                self.have_tick = true;
                faults |= self.check_data(sample);
            }
        }
        if faults == 0 {
            self.good_tick(sample)
        } else {
            self.faulty_tick(sample.tick, faults)
        }
    }

    /// No sample arrived by the deadline: a `FAULT_STALE` tick answering the expected tick
    /// (last + 1), which is then taken as seen, so a late sample for it counts as repeated.
    pub fn step_missing(&mut self) -> CommandSample {
        self.diag.ticks = self.diag.ticks.saturating_add(1);
        let tick = self.last_tick.wrapping_add(1);
        if self.have_tick {
            self.last_tick = tick;
        }
        self.faulty_tick(tick, command::FAULT_STALE)
    }

    /// Plausibility and finiteness of the data. The tick tests each magnet once (a gap within
    /// [gap_lo, gap_hi] and a current within ±current_max are finite: the limits are, `new`);
    /// any failed test reruns the full check out of line ([`Self::data_faults`]), which names
    /// every fault.
    #[inline]
    fn check_data(&self, s: &SensorSample) -> u32 {
        let mut sound = s.status & sensor::LINK_DEGRADED == 0;
        for (h, i) in s.gap_m.iter().zip(s.current_a.iter()).take(self.k) {
            let (h, i) = (*h, *i);
            // Written so that NaN fails the test.
            if !(h >= self.gap_lo_m && h <= self.gap_hi_m && i.abs() <= self.current_max_a) {
                sound = false;
            }
        }
        if s.status & sensor::ACCEL_VALID != 0 && !s.accel_mps2.is_finite() {
            sound = false;
        }
        if self.ideal_state
            && s.status & sensor::TRUTH_VALID != 0
            && !(s.truth_disp_m.is_finite() && s.truth_vel_mps.is_finite())
        {
            sound = false;
        }
        if sound { 0 } else { self.data_faults(s) }
    }

    /// The faults of a sample that failed [`Self::check_data`]'s tests, each named (module docs).
    #[cold]
    #[inline(never)]
    fn data_faults(&self, s: &SensorSample) -> u32 {
        let mut faults = 0u32;
        if s.status & sensor::LINK_DEGRADED != 0 {
            faults |= command::FAULT_STALE;
        }
        for (h, i) in s.gap_m.iter().zip(s.current_a.iter()).take(self.k) {
            let (h, i) = (*h, *i);
            if !(h.is_finite() && i.is_finite()) {
                faults |= command::FAULT_NON_FINITE;
            }
            // Written so that NaN fails the test.
            if !(h >= self.gap_lo_m && h <= self.gap_hi_m) {
                faults |= command::FAULT_GAP_IMPLAUSIBLE;
                continue;
            }
            if i.is_nan() || i.abs() > self.current_max_a {
                faults |= command::FAULT_CURRENT_IMPLAUSIBLE;
            }
        }
        if s.status & sensor::ACCEL_VALID != 0 && !s.accel_mps2.is_finite() {
            faults |= command::FAULT_NON_FINITE;
        }
        if self.ideal_state
            && s.status & sensor::TRUTH_VALID != 0
            && !(s.truth_disp_m.is_finite() && s.truth_vel_mps.is_finite())
        {
            faults |= command::FAULT_NON_FINITE;
        }
        faults
    }

    /// The vertical estimator's tick on the gaps and the accelerometer reading if it is valid,
    /// in range and not rejected as stuck ([`crate::accel_guard`]; while it is rejected, the
    /// replacement [`Controller::accel_substitute`]); returns whether the reading was used.
    #[inline]
    fn update_estimator(&mut self, s: &SensorSample) -> bool {
        let accel_ok = s.status & sensor::ACCEL_VALID != 0
            && s.accel_mps2.abs() <= crate::estimator::ACCEL_PLAUSIBLE_MPS2
            && self
                .accel
                .admit(s.accel_mps2, &mut self.gap, &mut self.estimator);
        if !accel_ok {
            self.diag.accel_missing = self.diag.accel_missing.saturating_add(1);
        }
        let reading = if accel_ok {
            Some(s.accel_mps2)
        } else if self.accel.status() != 0 {
            self.accel_substitute()
        } else {
            None
        };
        self.estimator.update(&s.gap_m, reading);
        accel_ok
    }

    /// The PID law's errors e_k = γ0 − i_k/h_k of a sample that passed [`Self::check_data`]
    /// (only the PID law and the safe ramp's recovery read them; the gap law forms i_k/h_k
    /// itself).
    #[inline]
    fn pid_errors(&self, s: &SensorSample) -> [f32; MAX_MAGNETS] {
        let mut errors = [0.0f32; MAX_MAGNETS];
        for ((e, h), i) in errors
            .iter_mut()
            .zip(s.gap_m.iter())
            .zip(s.current_a.iter())
            .take(self.k)
        {
            *e = self.gamma0_apm - *i / *h;
        }
        errors
    }

    /// A good tick while ramping down after a fault: keep ramping (the PIDs' memories kept
    /// current) until `recover_ticks` good ticks in a row, then hand over bumplessly from the
    /// ramp's present output and return to normal operation.
    #[inline(always)]
    fn ramp_tick(&mut self, s: &SensorSample, mut out: CommandSample) -> CommandSample {
        let errors = self.pid_errors(s);
        self.good_run = self.good_run.saturating_add(1);
        if self.good_run < self.recover_ticks {
            // Still ramping; keep the derivative memory current for a clean restart.
            for (p, e) in self.pids.iter_mut().zip(errors.iter()).take(self.k) {
                self.pid.reseed(p, *e);
            }
            return self.ramp_output(out, 0);
        }
        // Recover: bumpless transfer from the ramp's present output.
        self.advance_ramp();
        let frac = self.ramp_frac;
        for ((p, e), v_last) in self
            .pids
            .iter_mut()
            .zip(errors.iter())
            .zip(self.last_voltage_v.iter_mut())
            .take(self.k)
        {
            let v = *v_last + (self.safe_voltage_v - *v_last) * frac;
            self.pid.bumpless(p, *e, v);
            *v_last = v;
        }
        self.last_force_n *= 1.0 - frac;
        self.gap.reseed();
        self.mode = Mode::Normal;
        self.ramp_n = 0;
        self.ramp_frac = 0.0;
        self.good_run = 0;
        self.law_started = true;
        self.diag.recoveries = self.diag.recoveries.saturating_add(1);
        self.diag.good_ticks = self.diag.good_ticks.saturating_add(1);
        out.voltage_v = self.last_voltage_v;
        out.lqr_force_n = self.last_force_n;
        out.status = command::ACTIVE | self.accel.status();
        out
    }

    /// The paper law's voltages (Eq. 5 per magnet) into `voltage_v`, the PIDs reseeded first
    /// when `reseed`; whether any was limited.
    #[inline(always)]
    fn paper_voltages(
        &mut self,
        s: &SensorSample,
        reseed: bool,
        voltage_v: &mut [f32; MAX_MAGNETS],
    ) -> bool {
        let errors = self.pid_errors(s);
        let mut limited = false;
        for ((p, e), v) in self
            .pids
            .iter_mut()
            .zip(errors.iter())
            .zip(voltage_v.iter_mut())
            .take(self.k)
        {
            if reseed {
                self.pid.reseed(p, *e);
            }
            let (volt, lim) = self.pid.update(p, *e);
            *v = volt;
            limited |= lim;
        }
        limited
    }

    fn good_tick(&mut self, s: &SensorSample) -> CommandSample {
        let accel_ok = self.update_estimator(s);
        self.fault_run = 0;
        let mut out = CommandSample::zeroed(self.k as u32);
        out.tick = s.tick;

        if self.mode == Mode::Ramp {
            return self.ramp_tick(s, out);
        }

        let started = self.law_started;
        if !started && s.tick != 0 {
            self.start_join(s);
        }
        let reseed = !started || self.mode == Mode::Hold;
        self.mode = Mode::Normal;
        self.law_started = true;
        self.good_run = 0;
        let (disp, vel) = if self.ideal_state && s.status & sensor::TRUTH_VALID != 0 {
            (s.truth_disp_m, s.truth_vel_mps)
        } else {
            if self.ideal_state {
                self.diag.truth_missing = self.diag.truth_missing.saturating_add(1);
            }
            let est = self.estimator.estimate();
            (est.disp_m, est.vel_mps)
        };
        let limited;
        let mut pitch_status = 0u32;
        if self.gap_law {
            // After a bridged hold u⁻ is still the command the held output came from.
            if !started {
                self.gap.reseed();
            }
            let est = self.estimator.estimate();
            let accel = if accel_ok {
                Some(s.accel_mps2 - est.accel_bias_mps2)
            } else {
                None
            };
            let pitch = self.pitch_accel(s, accel_ok);
            if pitch.is_none() {
                pitch_status = command::PITCH_FORCE_MODEL;
                self.diag.accel_front_missing = self.diag.accel_front_missing.saturating_add(1);
            }
            limited = self
                .gap
                .step(
                    s.tick,
                    &s.gap_m,
                    &s.current_a,
                    [disp, vel],
                    accel,
                    pitch,
                    &mut out.voltage_v,
                )
                .limited;
        } else {
            limited = self.paper_voltages(s, reseed, &mut out.voltage_v);
        }
        if self.join_left != 0 {
            self.join_blend(&mut out.voltage_v);
        }
        let (force, force_lim) = self.lqr.force(disp, vel);
        out.lqr_force_n = force;
        out.status = command::ACTIVE | self.accel.status() | pitch_status;
        if limited {
            out.status |= command::VOLTAGE_LIMITED;
            self.diag.voltage_limited = self.diag.voltage_limited.saturating_add(1);
        }
        if force_lim {
            out.status |= command::FORCE_LIMITED;
            self.diag.force_limited = self.diag.force_limited.saturating_add(1);
        }
        self.last_voltage_v = out.voltage_v;
        self.last_force_n = force;
        self.diag.good_ticks = self.diag.good_ticks.saturating_add(1);
        out
    }

    /// Joining a running plant (a restarted controller, first sample tick ≠ 0): the law's
    /// estimators and integrators start from nothing, so for [`JOIN_BLEND_TICKS`] ticks the
    /// output moves linearly from V = R0·i per magnet at the joining tick (the voltage that
    /// holds the present flux, Eq. 4 with d(i/h)/dt = 0, i.e. what the amplifiers' held command
    /// is doing in steady state) to the law's own, while the law runs and settles. Both halves
    /// are out of line and cold: the tick of a controller that started with the plant pays only
    /// the callers' tests (the K = 4 step budget has no room for more).
    #[cold]
    #[inline(never)]
    fn start_join(&mut self, s: &SensorSample) {
        let r = finite_or(self.params.resistance_ohm, 0.0);
        for (hold, i) in self
            .join_hold_v
            .iter_mut()
            .zip(s.current_a.iter())
            .take(self.k)
        {
            *hold = clampf(r * *i, self.pid.voltage_min_v, self.pid.voltage_max_v);
        }
        self.join_left = JOIN_BLEND_TICKS;
        // Its tick is the link's reconstruction, not the plant's (CAN: mod 256): no position.
        self.gap.lose_position();
    }

    /// The measured pitch acceleration a_p,m = (a_front − a_mid)/d_1 [rad/s²] (`gap_law` module
    /// docs, item 5b), if both readings are usable: the front one valid, in range and not
    /// rejected as stuck ([`FrontGuard`]), the midpoint one admitted this tick (`accel_ok`),
    /// and the layout has a lever arm.
    #[inline]
    fn pitch_accel(&mut self, s: &SensorSample, accel_ok: bool) -> Option<f32> {
        let inv_d = self.gap.inv_front_lever_m();
        let ok = accel_ok
            && inv_d != 0.0
            && s.status & sensor::ACCEL_FRONT_VALID != 0
            && s.accel_front_mps2.abs() <= crate::estimator::ACCEL_PLAUSIBLE_MPS2
            && self
                .front
                .admit(s.accel_front_mps2, s.accel_mps2, &mut self.gap);
        ok.then_some((s.accel_front_mps2 - s.accel_mps2) * inv_d)
    }

    /// While the accelerometer is rejected: what a sound one would read if the frozen force
    /// observer holds, a_F + δ̂ + b̂ (`accel_guard`).
    #[cold]
    #[inline(never)]
    fn accel_substitute(&self) -> Option<f32> {
        let a = self.gap.force_accel_mps2()
            + self.gap.force_deficit_mps2()
            + self.estimator.estimate().accel_bias_mps2;
        (a.abs() <= crate::estimator::ACCEL_PLAUSIBLE_MPS2).then_some(a)
    }

    /// One tick of the join blend (see [`Controller::start_join`]).
    #[cold]
    #[inline(never)]
    fn join_blend(&mut self, voltage_v: &mut [f32; MAX_MAGNETS]) {
        let a = 1.0 - self.join_left as f32 / (JOIN_BLEND_TICKS + 1) as f32;
        for (v, hold) in voltage_v
            .iter_mut()
            .zip(self.join_hold_v.iter())
            .take(self.k)
        {
            *v = *hold + (*v - *hold) * a;
        }
        self.join_left -= 1;
    }

    fn faulty_tick(&mut self, tick: u32, faults: u32) -> CommandSample {
        self.count_faults(faults);
        self.fault_run = self.fault_run.saturating_add(1);
        self.good_run = 0;
        let mut out = CommandSample::zeroed(self.k as u32);
        out.tick = tick;
        match self.mode {
            Mode::Normal | Mode::Hold if self.fault_run <= self.hold_ticks => {
                self.mode = Mode::Hold;
                out.voltage_v = self.last_voltage_v;
                out.lqr_force_n = self.last_force_n;
                out.status = faults | command::HOLDING | self.accel.status();
                out
            }
            Mode::Normal | Mode::Hold => {
                self.mode = Mode::Ramp;
                self.ramp_n = 0;
                self.ramp_frac = 0.0;
                self.diag.ramps = self.diag.ramps.saturating_add(1);
                self.ramp_output(out, faults)
            }
            Mode::Ramp => self.ramp_output(out, faults),
        }
    }

    fn advance_ramp(&mut self) {
        self.ramp_n = self.ramp_n.saturating_add(1);
        self.ramp_frac = if self.ramp_n >= self.ramp_ticks {
            1.0
        } else {
            self.ramp_n as f32 * self.ramp_step
        };
    }

    /// Advance the ramp one tick and write its output.
    fn ramp_output(&mut self, mut out: CommandSample, faults: u32) -> CommandSample {
        self.advance_ramp();
        let frac = self.ramp_frac;
        for (o, v) in out
            .voltage_v
            .iter_mut()
            .zip(self.last_voltage_v.iter())
            .take(self.k)
        {
            *o = *v + (self.safe_voltage_v - *v) * frac;
        }
        out.lqr_force_n = self.last_force_n * (1.0 - frac);
        out.status = faults | command::SAFE_RAMP | self.accel.status();
        out
    }

    fn count_faults(&mut self, f: u32) {
        let d = &mut self.diag;
        let inc = |c: &mut u32, bit: u32| {
            if f & bit != 0 {
                *c = c.saturating_add(1);
            }
        };
        d.faulty_ticks = d.faulty_ticks.saturating_add(1);
        inc(&mut d.gap_faults, command::FAULT_GAP_IMPLAUSIBLE);
        inc(&mut d.current_faults, command::FAULT_CURRENT_IMPLAUSIBLE);
        inc(&mut d.non_finite_faults, command::FAULT_NON_FINITE);
        inc(&mut d.tick_jumps, command::FAULT_TICK_JUMP);
        inc(&mut d.repeated, command::FAULT_REPEATED);
        inc(&mut d.stale, command::FAULT_STALE);
        inc(&mut d.bad_samples, command::FAULT_BAD_SAMPLE);
    }
}
