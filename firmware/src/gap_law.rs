//! The gap-holding law (`controller.law = "gap"`, issue 10): rigid-mode state feedback on the
//! measured gaps with integral action and skyhook damping, through an exact inner flux loop.
//!
//! # Why this structure
//! The paper's Eq. 5 regulates γ_k = i_k/h_k, i.e. the force G_k = κ0 γ_k² (Eq. 3), not the gap
//! (NOTES #8, #19): any steady lift makes the car drift. A rigid car (Eq. 1) has two degrees of
//! freedom under its magnets, heave u_v and pitch θ_v; per-magnet gap integrators fight over
//! the remaining K − 2 "bending" directions the car cannot move in. So the law works on modes:
//!
//! 1. **Projection** (Eq. 2: h_k − h0 = u_v + d_k θ_v − u_j(x_k) + r(x_k)): least squares over
//!    the magnet positions gives the heave gap error e_h = Σ w_k (h_k − h0) (intercept) and the
//!    pitch gap error e_p = Σ s_k (h_k − h0) (slope), s_k = (d_k − d̄)/Σ(d_j − d̄)².
//! 2. **Modal state feedback** per mode (normalised: a commanded modal acceleration u, heave
//!    [m/s²], pitch [rad/s²]):
//!    u = −(k_int ∫e + k_gap e + k_vel v + k_acc a + k_prev u⁻), clamped to ±a_max.
//!    v is the *absolute* modal velocity (skyhook: damping the car, not the gap, so the rail's
//!    roughness is not differentiated into the ride); a the modal acceleration the magnets
//!    produce now, from the measured forces (a_h = Σ G_k/M0 − g, a_p = Σ d_k G_k / I_vT); u⁻ the
//!    previous command (the one-tick delay state). The gains are a discrete LQR at the control
//!    period on the model q⁺ = q + T e, ė = v, v̇ = a, ȧ = (u(t − delay) − a)/τ_c
//!    (`host-sim design`, `host-sim/src/design/`): with the rail as the disturbance, k_gap
//!    sets how closely the car follows the rail (the gap bandwidth) and k_vel the skyhook; ∫e
//!    removes any steady gap error (steady lift, mass or κ errors).
//! 3. **Force split**: modal force F = M0 (g + u_h) and moment M = I_vT u_p go to the magnets
//!    by the minimum-norm solution of Σ G_k = F, Σ d_k G_k = M: G_ref,k = a_k F + b_k M
//!    (no bending load).
//! 4. **Flux loop** (Eq. 4, Γ0 γ̇ + R0 h γ = V, exactly linearised with the measured i, h):
//!    γ_ref = √(G_ref/κ0) (= γ0 √(G_ref/f0k)) and V = R0 i + Γ0 (γ_ref − γ)/τ_c, so
//!    γ̇ = (γ_ref − γ)/τ_c; clamped to the amplifier's limits.
//!
//! 5. **Heave force observer** (a disturbance observer on Eq. 1's heave row, M0 ü_v = Σ G_k −
//!    M0 g + external forces): δ = (a_m − b̂) − (Σ G_k/M0 − g), the accelerometer reading (bias b̂
//!    from [`crate::estimator`]) minus the acceleration the measured forces G_k = κ0 (i_k/h_k)²
//!    should give, low-passed at `gap_force_observer_hz`: δ̂⁺ = δ̂ + α (δ − δ̂), α = 1 − e^{−2π f T}.
//!    A mass or κ0 error, or a steady aerodynamic lift, is a step in δ; the force feed-forward
//!    becomes F = M0 (g + u_h − δ̂) and the modal acceleration state a_h = Σ G_k/M0 − g + δ̂, so
//!    the design model (ȧ = (w − a)/τ_c, with a the car's *true* acceleration) holds again within
//!    ~1/(2π f) s. Without it a 20 % weight error is a 0.2 g step that the gap loop's static
//!    stiffness k_gap/(1 + k_acc + k_prev) (≈ 57 s⁻² on EMS-MG) would only stop at a 34 mm
//!    deflection, and the integral (f_i ≈ 0.3 Hz) is too slow: contact in ~0.15 s. The ∫e still
//!    removes what δ̂ leaves (an accelerometer bias b̂ has not learnt yet).
//!
//! 5b. **Pitch force observer** (the same on Eq. 1's pitch row, I_vT θ̈_v = Σ d_k G_k + external
//!    moments), from the **front accelerometer** at the leading magnet's position d_1 (the first
//!    entry of `magnet_positions_m`, reading ü_v + d_1 θ̈_v): the measured pitch acceleration
//!    a_p,m = (a_front − a_mid)/d_1 minus the one the measured forces give, a_p(F) = Σ d_k G_k /
//!    I_vT, low-passed at the same `gap_force_observer_hz`: δ̂_p⁺ = δ̂_p + α (a_p,m − a_p(F) − δ̂_p).
//!    The pitch estimator ([`crate::estimator`], y = e_p) takes a_p(F) + δ̂_p — the measured
//!    pitch acceleration below the observer's bandwidth, the force model above it — so its bias
//!    state b̂_p learns the accelerometers' differential bias; the pitch modal acceleration state
//!    becomes a_p(F) + δ̂_p − b̂_p and the moment feed-forward M = I_vT (u_p − (δ̂_p − b̂_p)).
//!    A gap sensor offset on an end magnet makes that magnet's force larger than the measured
//!    forces say (the flux loop regulates i/h with the offset h): an unseen moment, which δ̂_p
//!    learns within ~1/(2π f) s instead of the estimator's bias state within ~1/(2π f_e)
//!    (issue 10, fourth and fifth sessions of `docs/gap-law-measurements.md`).
//!
//!    **Start-up calibration:** a differential bias b of the two accelerometers is a pitch
//!    acceleration b/d_1 the car does not have; learnt by b̂_p alone (0.2 Hz) it drove the
//!    skyhook for the first second like the offset did (TR06 with the robustness list's 0.02 /
//!    −0.02 m/s² biases reached contact). So the first [`FRONT_CAL_TICKS`] front readings
//!    (100 ms, the car at its start) are averaged while the pitch mode still runs on the force
//!    model (as without the front accelerometer, δ̂_p = 0; not reported as a fallback), and the
//!    mean of a_p,m − a_p(F) then becomes both δ̂_p and b̂_p, so the estimator's net input is
//!    the force model's at the hand-over (one division, out of line, once). A controller
//!    that starts while an unseen moment acts takes it for a bias, which b̂_p unlearns at f_e —
//!    the behaviour without the front accelerometer.
//!
//!    Without a front reading (`ACCEL_FRONT_VALID` clear, out of range, rejected as stuck by
//!    [`crate::accel_guard::FrontGuard`], the midpoint reading missing or rejected by
//!    [`crate::accel_guard`], K = 1 or d_1 = 0) the pitch mode runs as it did before the front
//!    accelerometer: δ̂_p holds, the estimator takes a_p(F) + δ̂_p and the acceleration state
//!    and the feed-forward use δ̂_p (not less b̂_p, which then learns the force model's own
//!    bias); with no front reading ever δ̂_p = 0: bit for bit the law without it. Each such tick
//!    sets `command::PITCH_FORCE_MODEL` and counts `Diagnostics::accel_front_missing`.
//!
//! 6. **Rail preview** ([`crate::preview`]): the leading magnet records the rail height under it
//!    (ẑ = û_v + d_1 θ̂ − (h_1 − h0)); every magnet behind it regulates its gap against the rail
//!    it will meet τ_p later, z(x_k + v τ_p), τ_p ≈ k_vel/k_gap (the modal loop's rail-tracking
//!    lag), capped at what the leading magnet has already seen. `gap_preview_speed_mps = 0`
//!    switches it off (then every magnet uses h_k − h0).
//!
//! 7. **Own-deflection preview** ([`crate::span_bowl`], `gap_bowl_preview_s > 0`, off by
//!    default): every magnet, the leading one too, regulates against the car's own static
//!    deflection of the simply supported spans τ_p ahead, e'_k = (h_k − h0) + z_k(now) −
//!    α z_k(now + τ_p) (α = `gap_bowl_follow`: 1 follows the bowl without lag, 0 rides level
//!    over it), computed from the span length, E I, the speed and the car's position (tick ×
//!    v T from its known start). It replaces item 6 when on (the record carries the bowl the car
//!    dragged when it was recorded; both would count it twice; the record is then off). A
//!    controller that joins a running plant drops it for good (its tick is the link's
//!    reconstruction, on CAN ≡ the plant's mod 256: no position). Chosen over a learned
//!    span-periodic map after measuring (sixth session of `docs/gap-law-measurements.md`).
//!
//! Anti-windup: when a modal command is at its limit, or so many voltages are that fewer than
//! two magnets are free (K = 2: any), an integrator is not moved further from zero. The paper's LQR actuator (χ, Eq. 14) runs beside it unchanged
//! ([`crate::controller`]).
//!
//! The absolute velocities come from estimators, not the plant: heave from the accelerometer and
//! e_h ([`crate::estimator`]); pitch from the same filter with y = e_p and the measured pitch
//! acceleration a_p,m of the two accelerometers (item 5b; its bias state absorbs their
//! differential bias; below the estimator bandwidth the gap slope wins). Without the front
//! accelerometer the pitch filter's "accelerometer" is Σ d_k G_k / I_vT from the measured
//! currents and gaps, which a force-model error (an offset gap sensor) biases: the skyhook
//! k_vel v̂_p then pushed the car the way the disturbance did (the end-magnet offset reached
//! contact).

use maglev_shared::MAX_MAGNETS;
use maglev_shared::params::ControllerParams;

use crate::estimator::VerticalEstimator;
use crate::pid::{clampf, finite_or};
use crate::preview::RailPreview;
use crate::span_bowl::{BowlParams, SpanBowl};

/// Front accelerometer readings of the start-up calibration of the two accelerometers'
/// differential bias (module docs, item 5b): 100 ms.
pub const FRONT_CAL_TICKS: u32 = 100;

/// Standard gravity [m/s²], as the plant uses (`maglev_shared::GRAVITY_MPS2`).
const GRAVITY_MPS2: f32 = maglev_shared::GRAVITY_MPS2 as f32;

/// One mode's memory: integrator ∫e and the previous command u⁻.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ModeState {
    /// ∫e dt [m·s] or [rad·s].
    pub integral: f32,
    /// Previous modal command u⁻ [m/s²] or [rad/s²].
    pub prev_command: f32,
}

/// What one tick of the law computed (for diagnostics and tests).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GapLawOutput {
    /// Heave and pitch gap errors (e_h [m], e_p [rad]).
    pub gap_error: [f32; 2],
    /// Heave and pitch commands (u_h [m/s²], u_p [rad/s²]).
    pub command: [f32; 2],
    /// Some voltage or modal command hit its limit.
    pub limited: bool,
}

/// The gap-holding law's constants and memory (module docs). `Copy`, allocation-free.
/// `#[repr(C)]`: the rail preview (its 512-byte ring) last, so every field a tick reads stays
/// within VLDR's immediate offset range of the controller (`Controller`'s layout note).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct GapLaw {
    k: usize,
    period_s: f32,
    gains: [f32; 5],
    nominal_gap_m: f32,
    kappa0: f32,
    inv_kappa0: f32,
    resistance_ohm: f32,
    flux_gain: f32,
    voltage_min_v: f32,
    voltage_max_v: f32,
    total_mass_kg: f32,
    inv_mass: f32,
    pitch_inertia: f32,
    inv_inertia: f32,
    limit: [f32; 2],
    positions: [f32; MAX_MAGNETS],
    heave_w: [f32; MAX_MAGNETS],
    slope_w: [f32; MAX_MAGNETS],
    split_f: [f32; MAX_MAGNETS],
    split_m: [f32; MAX_MAGNETS],
    pitch: VerticalEstimator,
    modes: [ModeState; 2],
    /// Force observer gain α (module docs, item 5); 0 = off.
    observer_gain: f32,
    /// Force observer state δ̂ [m/s²].
    deficit_mps2: f32,
    /// Pitch force observer state δ̂_p [rad/s²] (module docs, item 5b).
    pitch_deficit_radps2: f32,
    /// Front readings taken into the start-up bias calibration so far (item 5b).
    front_cal_ticks: u32,
    /// Their sum of a_p,m − a_p(F) [rad/s²].
    front_cal_sum: f32,
    /// 1/d_1, the front accelerometer's lever arm (0: no pitch measurement, item 5b) [1/m].
    inv_front_m: f32,
    /// a_F of the last tick (`force_accel_mps2`).
    accel_forces_mps2: f32,
    /// The leading magnet's rail record (module docs, item 6).
    preview: RailPreview,
    /// The car's own-deflection model (module docs, item 7; its 2 kB table last).
    bowl: SpanBowl,
}

impl GapLaw {
    /// Keep `old`'s memory (modal integrators and previous commands, the pitch estimator's
    /// state, the force observer's δ̂, the rail preview's record) under this law's constants: a live parameter change
    /// without a bump (`Controller::apply_params`).
    pub fn carry_state_from(&mut self, old: &GapLaw) {
        self.modes = old.modes;
        self.pitch.carry_state_from(&old.pitch);
        self.deficit_mps2 = old.deficit_mps2;
        self.pitch_deficit_radps2 = old.pitch_deficit_radps2;
        self.front_cal_ticks = old.front_cal_ticks;
        self.front_cal_sum = old.front_cal_sum;
        self.preview.carry_state_from(&old.preview);
        self.bowl.carry_state_from(&old.bowl);
    }

    /// Precompute from the parameters (non-finite values → 0; a non-positive τ_c → 10 ms).
    pub fn new(p: &ControllerParams, period_s: f32, k: usize) -> Self {
        let k = k.min(MAX_MAGNETS);
        let mut positions = [0.0f32; MAX_MAGNETS];
        for (o, d) in positions
            .iter_mut()
            .zip(p.magnet_positions_m.iter())
            .take(k)
        {
            *o = finite_or(*d, 0.0);
        }
        let (heave_w, slope_w, split_f, split_m) = projections(&positions, k);
        let kappa0 = finite_or(p.kappa0, 0.0).max(0.0);
        let mass = finite_or(p.total_mass_kg, 0.0).max(0.0);
        let inertia = finite_or(p.pitch_inertia_kgm2, 0.0).max(0.0);
        let tau = finite_or(p.gap_flux_tau_s, 0.0);
        let tau = if tau > 0.0 { tau } else { 0.01 };
        let d_max = positions.iter().fold(0.0f32, |m, d| m.max(d.abs()));
        let a_max = finite_or(p.gap_accel_limit_mps2, 0.0).abs();
        let (lo, hi) = (
            finite_or(p.voltage_min_v, 0.0),
            finite_or(p.voltage_max_v, 0.0),
        );
        let (lo, hi) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        let bowl = SpanBowl::new(
            &positions,
            &split_f.map(|f| f * mass * GRAVITY_MPS2),
            k,
            BowlParams {
                span_length_m: p.gap_bowl_span_length_m,
                spans: p.gap_bowl_spans,
                flexural_rigidity_nm2: p.gap_bowl_flexural_rigidity_nm2,
                start_m: p.gap_bowl_start_m,
                follow: p.gap_bowl_follow,
            },
            p.gap_preview_speed_mps,
            p.gap_bowl_preview_s,
            period_s,
        );
        Self {
            k,
            period_s,
            gains: [
                finite_or(p.gap_k_int, 0.0),
                finite_or(p.gap_k_gap, 0.0),
                finite_or(p.gap_k_vel, 0.0),
                finite_or(p.gap_k_acc, 0.0),
                finite_or(p.gap_k_prev, 0.0),
            ],
            nominal_gap_m: finite_or(p.nominal_gap_m, 0.0),
            kappa0,
            inv_kappa0: if kappa0 > 0.0 { 1.0 / kappa0 } else { 0.0 },
            resistance_ohm: finite_or(p.resistance_ohm, 0.0),
            flux_gain: finite_or(p.inductance_hm, 0.0) / tau,
            voltage_min_v: lo,
            voltage_max_v: hi,
            total_mass_kg: mass,
            inv_mass: if mass > 0.0 { 1.0 / mass } else { 0.0 },
            pitch_inertia: inertia,
            inv_inertia: if inertia > 0.0 { 1.0 / inertia } else { 0.0 },
            limit: [a_max, if d_max > 0.0 { a_max / d_max } else { 0.0 }],
            positions,
            heave_w,
            slope_w,
            split_f,
            split_m,
            pitch: VerticalEstimator::new(
                period_s,
                p.estimator_bandwidth_hz,
                &positions,
                k,
                p.nominal_gap_m,
            ),
            modes: [ModeState::default(); 2],
            observer_gain: observer_gain(p.gap_force_observer_hz, period_s),
            deficit_mps2: 0.0,
            pitch_deficit_radps2: 0.0,
            front_cal_ticks: 0,
            front_cal_sum: 0.0,
            inv_front_m: if k >= 2 && positions[0].abs() > 1.0e-3 {
                1.0 / positions[0]
            } else {
                0.0
            },
            accel_forces_mps2: 0.0,
            bowl,
            preview: RailPreview::new(
                &positions,
                k,
                p.gap_preview_speed_mps,
                // The bowl replaces the rail record (module docs, item 7): off when it is on,
                // so the record's path is tested first and pays nothing for the bowl.
                if bowl.active() { 0.0 } else { p.gap_preview_s },
                period_s,
            ),
        }
    }

    /// The heave force observer's estimate δ̂ [m/s²] (module docs, item 5): the car's true heave
    /// acceleration minus the one the measured forces give for the design mass M0.
    pub fn force_deficit_mps2(&self) -> f32 {
        self.deficit_mps2
    }

    /// The pitch force observer's state δ̂_p [rad/s²] (module docs, item 5b): the pitch
    /// acceleration from the two accelerometers minus the one the measured forces give,
    /// low-passed (the accelerometers' differential bias included; the pitch estimator's bias
    /// `pitch_estimate().accel_bias_mps2` is that bias).
    pub fn pitch_deficit_radps2(&self) -> f32 {
        self.pitch_deficit_radps2
    }

    /// Set the pitch force observer's δ̂_p [rad/s²] (kept within ± the pitch command limit; a
    /// non-finite value leaves it unchanged): [`crate::accel_guard::FrontGuard`] drops what a
    /// stuck front accelerometer taught it.
    pub fn set_pitch_deficit_radps2(&mut self, deficit_radps2: f32) {
        if deficit_radps2.is_finite() {
            self.pitch_deficit_radps2 = clampf(deficit_radps2, -self.limit[1], self.limit[1]);
        }
    }

    /// 1/d_1 [1/m], the front accelerometer's lever arm; 0 when the layout gives no pitch
    /// measurement (K = 1 or d_1 = 0; module docs, item 5b).
    pub fn inv_front_lever_m(&self) -> f32 {
        self.inv_front_m
    }

    /// Set the force observer's δ̂ [m/s²] (kept within ± the heave command limit; a non-finite
    /// value leaves it unchanged): [`crate::accel_guard`] drops what a stuck accelerometer
    /// taught it.
    pub fn set_force_deficit_mps2(&mut self, deficit_mps2: f32) {
        if deficit_mps2.is_finite() {
            self.deficit_mps2 = clampf(deficit_mps2, -self.limit[0], self.limit[0]);
        }
    }

    /// The heave acceleration the measured forces gave on the last tick for the design mass
    /// M0, a_F = Σ κ0 (i_k/h_k)² / M0 − g (Eqs. 1, 3) [m/s²] (0 before the first tick), for
    /// [`crate::accel_guard`].
    pub fn force_accel_mps2(&self) -> f32 {
        self.accel_forces_mps2
    }

    /// The modal memories (heave, pitch).
    pub fn modes(&self) -> &[ModeState; 2] {
        &self.modes
    }

    /// The pitch estimate (θ_v relative to the rail's slope at low frequency, θ̇_v absolute).
    pub fn pitch_estimate(&self) -> crate::estimator::VerticalEstimate {
        self.pitch.estimate()
    }

    /// Forget the previous commands (after a hold or a ramp); integrators are kept.
    pub fn reseed(&mut self) {
        for m in self.modes.iter_mut() {
            m.prev_command = 0.0;
        }
    }

    /// The leading magnet's rail record (module docs, item 6).
    pub fn preview(&self) -> &RailPreview {
        &self.preview
    }

    /// The own-deflection model (module docs, item 7).
    pub fn bowl(&self) -> &SpanBowl {
        &self.bowl
    }

    /// The car's position is unknown (a controller joining a running plant): the own-deflection
    /// model goes off for good (module docs, item 7; [`SpanBowl::lose_position`]).
    pub fn lose_position(&mut self) {
        self.bowl.lose_position();
    }

    /// One tick on sample tick `tick` (the own-deflection model's position, item 7): gaps `gap_m` and currents `current_a` (first K finite and plausible, checked
    /// by the caller), estimated heave `heave_disp_m` and absolute heave velocity
    /// `heave_vel_mps`, the accelerometer reading less its estimated bias `accel_mps2` (None:
    /// missing, the force observer holds), the measured pitch acceleration of the two
    /// accelerometers a_p,m = (a_front − a_mid)/d_1 `pitch_accel_radps2` (None: no front reading,
    /// the pitch mode falls back to the force model, module docs item 5b); writes the voltages.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        tick: u32,
        gap_m: &[f32; MAX_MAGNETS],
        current_a: &[f32; MAX_MAGNETS],
        [heave_disp_m, heave_vel_mps]: [f32; 2],
        accel_mps2: Option<f32>,
        pitch_accel_radps2: Option<f32>,
        voltage_v: &mut [f32; MAX_MAGNETS],
    ) -> GapLawOutput {
        let mut gamma = [0.0f32; MAX_MAGNETS];
        let (mut e_h, mut e_p, mut force, mut moment) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
        for ((((g, h), i), (hw, sw)), d) in gamma
            .iter_mut()
            .zip(gap_m.iter())
            .zip(current_a.iter())
            .zip(self.heave_w.iter().zip(self.slope_w.iter()))
            .zip(self.positions.iter())
            .take(self.k)
        {
            // The caller guarantees h ≥ GAP_FLOOR_M > 0.
            *g = *i / *h;
            let f = self.kappa0 * *g * *g;
            let e = *h - self.nominal_gap_m;
            e_h += hw * e;
            e_p += sw * e;
            force += f;
            moment += d * f;
        }
        let acc_p_forces = moment * self.inv_inertia;
        let (acc_p, pitch_ff) = self.observe_pitch(e_p, acc_p_forces, pitch_accel_radps2);
        let [e_h, e_p] = if self.preview.active() {
            self.previewed_errors(gap_m, [e_h, e_p], heave_disp_m)
        } else if self.bowl.active() {
            self.bowl_errors(tick, [e_h, e_p])
        } else {
            [e_h, e_p]
        };
        let acc_forces = force * self.inv_mass - GRAVITY_MPS2;
        self.accel_forces_mps2 = acc_forces;
        let deficit = self.observe_deficit(acc_forces, accel_mps2);
        let acc_h = acc_forces + deficit;
        let [heave, pitch] = self.modes;
        let (u_h, lim_h) = self.mode_command(&heave, e_h, heave_vel_mps, acc_h, self.limit[0]);
        let vel_p = self.pitch.estimate().vel_mps;
        let (u_p, lim_p) = self.mode_command(&pitch, e_p, vel_p, acc_p, self.limit[1]);
        let f_total = self.total_mass_kg * (GRAVITY_MPS2 + u_h - deficit);
        let m_total = self.pitch_inertia * (u_p - pitch_ff);
        let mut saturated = 0usize;
        for (((v, g), i), (af, bm)) in voltage_v
            .iter_mut()
            .zip(gamma.iter())
            .zip(current_a.iter())
            .zip(self.split_f.iter().zip(self.split_m.iter()))
            .take(self.k)
        {
            let g_ref = (af * f_total + bm * m_total).max(0.0);
            let gamma_ref = sqrt_f32(g_ref * self.inv_kappa0);
            let raw = self.resistance_ohm * *i + self.flux_gain * (gamma_ref - *g);
            let out = clampf(raw, self.voltage_min_v, self.voltage_max_v);
            saturated += usize::from(out != raw);
            *v = if out.is_nan() { 0.0 } else { out };
        }
        let v_limited = saturated > 0;
        // The two rigid modes stay controllable while two magnets are free: stop the
        // integrators only when fewer are (one dead or saturated amplifier of K = 4 must not
        // freeze them, or the car sinks as that magnet's flux decays).
        let modes_limited = saturated > self.k.saturating_sub(2);
        let dt = self.period_s;
        let [heave, pitch] = &mut self.modes;
        advance(heave, e_h, u_h, dt, modes_limited || lim_h);
        advance(pitch, e_p, u_p, dt, modes_limited || lim_p);
        GapLawOutput {
            gap_error: [e_h, e_p],
            command: [u_h, u_p],
            limited: v_limited || lim_h || lim_p,
        }
    }

    /// Record the leading magnet's rail and shift each previewed magnet's gap error by the rail
    /// it will meet (module docs, item 6): e'_k = e_k + z_k − z_ref,k with z_k = û_v + d_k θ̂ − e_k;
    /// returns the projected (heave, pitch) errors.
    #[inline]
    fn previewed_errors(
        &mut self,
        gap_m: &[f32; MAX_MAGNETS],
        e: [f32; 2],
        disp_m: f32,
    ) -> [f32; 2] {
        let theta = self.pitch.estimate().disp_m;
        // z_k = û_v + d_k θ̂ − (h_k − h0) = base + d_k θ̂ − h_k.
        let base = disp_m + self.nominal_gap_m;
        // Always < MAX_MAGNETS (`RailPreview::new`); the modulo (a mask: MAX_MAGNETS is a power
        // of two) lets the compiler drop the bounds checks.
        let lead = self.preview.lead() % MAX_MAGNETS;
        let (d_lead, h_lead) = (self.positions[lead], gap_m[lead]);
        self.preview.record(base + d_lead * theta - h_lead);
        let [mut e_h, mut e_p] = e;
        for (((h, d), (hw, sw)), lag) in gap_m
            .iter()
            .zip(self.positions.iter())
            .zip(self.heave_w.iter().zip(self.slope_w.iter()))
            .zip(self.preview.lag_ticks().iter())
            .take(self.k)
        {
            if let Some(z_ref) = self.preview.rail_at_lag(*lag) {
                let shift = base + d * theta - h - z_ref;
                e_h += hw * shift;
                e_p += sw * shift;
            }
        }
        // A non-finite estimate must not reach the integrators: keep the measured errors (one
        // test for both: the sum is finite only if both are, or — harmlessly — overflows).
        if (e_h + e_p).is_finite() {
            [e_h, e_p]
        } else {
            e
        }
    }

    /// Shift each magnet's gap error by the car's own deflection bowl under it, less α times
    /// the bowl it meets after the preview time (module docs, item 7): e'_k = e_k + z_k(now) −
    /// α z_k(now + τ_p); returns the projected (heave, pitch) errors. Finite for finite `e`:
    /// the bowl is on only with a finite table (`SpanBowl::new`) of a few mm.
    #[inline(always)]
    fn bowl_errors(&self, tick: u32, e: [f32; 2]) -> [f32; 2] {
        self.bowl.project(tick, &self.heave_w, &self.slope_w, e)
    }

    /// Advance the force observer δ̂ (module docs, item 5) with the acceleration the measured
    /// forces give, `acc_forces_mps2`, and the bias-corrected accelerometer reading; returns δ̂,
    /// kept within ± the heave command limit (a NaN input leaves it unchanged).
    #[inline]
    fn observe_deficit(&mut self, acc_forces_mps2: f32, accel_mps2: Option<f32>) -> f32 {
        if let Some(a) = accel_mps2 {
            let next =
                self.deficit_mps2 + self.observer_gain * (a - acc_forces_mps2 - self.deficit_mps2);
            if next.is_finite() {
                self.deficit_mps2 = clampf(next, -self.limit[0], self.limit[0]);
            }
        }
        self.deficit_mps2
    }

    /// The pitch estimator's tick and the pitch force observer δ̂_p (module docs, item 5b) on the
    /// pitch gap error `e_p`, the force model's pitch acceleration `acc_forces_radps2` and the
    /// measured one (None: fall back to the force model, δ̂_p held); returns the pitch modal
    /// acceleration state a_p = Σ d_k G_k / I_vT + δ̂_p − b̂_p (fallback: + δ̂_p) and the
    /// feed-forward's δ̂_p − b̂_p (fallback: δ̂_p).
    #[inline]
    fn observe_pitch(
        &mut self,
        e_p: f32,
        acc_forces_radps2: f32,
        measured_radps2: Option<f32>,
    ) -> (f32, f32) {
        let d = self.pitch_deficit_radps2;
        let used = match measured_radps2 {
            Some(a) if self.front_cal_ticks >= FRONT_CAL_TICKS => {
                let next = d + self.observer_gain * (a - acc_forces_radps2 - d);
                if next.is_finite() {
                    self.pitch_deficit_radps2 = clampf(next, -self.limit[1], self.limit[1]);
                }
                true
            }
            Some(a) => {
                let x = a - acc_forces_radps2;
                if x.is_finite() {
                    self.front_cal_sum += x;
                    self.front_cal_ticks += 1;
                    if self.front_cal_ticks == FRONT_CAL_TICKS {
                        self.finish_front_calibration();
                    }
                }
                false
            }
            None => false,
        };
        let d = self.pitch_deficit_radps2;
        self.pitch.update_measured(e_p, Some(acc_forces_radps2 + d));
        let d = if used {
            d - self.pitch.estimate().accel_bias_mps2
        } else {
            d
        };
        (acc_forces_radps2 + d, d)
    }

    /// The end of the start-up calibration of the accelerometers' differential bias (module
    /// docs, item 5b): the mean of the first [`FRONT_CAL_TICKS`] discrepancies a_p,m − a_p(F)
    /// becomes both δ̂_p and the pitch estimator's bias b̂_p, so the estimator's net input is
    /// still the force model's when the measured path takes over.
    #[cold]
    #[inline(never)]
    fn finish_front_calibration(&mut self) {
        let mean = self.front_cal_sum / FRONT_CAL_TICKS as f32;
        self.pitch_deficit_radps2 = clampf(mean, -self.limit[1], self.limit[1]);
        self.pitch.set_accel_bias_mps2(self.pitch_deficit_radps2);
    }

    /// u = −(k_int ∫e + k_gap e + k_vel v + k_acc a + k_prev u⁻) clamped to ±`limit`; returns
    /// it and whether it was limited (a NaN from overflowing inputs gives 0, limited).
    #[inline]
    fn mode_command(&self, st: &ModeState, e: f32, v: f32, a: f32, limit: f32) -> (f32, bool) {
        let [ki, kg, kv, ka, kp] = self.gains;
        let raw = -(ki * st.integral + kg * e + kv * v + ka * a + kp * st.prev_command);
        let c = clampf(raw, -limit, limit);
        if c.is_nan() {
            (0.0, true)
        } else {
            (c, c != raw)
        }
    }
}

/// √x, correctly rounded (IEEE 754) — the same bits on every target: on a hard-float Arm core
/// (Cortex-M4F/M7) the FPU's `VSQRT.F32`, one instruction where libm's generic software root
/// costs ~45 (it has no Arm-specific path); libm's (itself correctly rounded) elsewhere.
#[inline(always)]
fn sqrt_f32(x: f32) -> f32 {
    #[cfg(all(target_arch = "arm", target_abi = "eabihf", target_feature = "fpregs"))]
    {
        let r: u32;
        // SAFETY: only registers: s0 is saved in a core register and restored (the FPU
        // register classes of `asm!` are not available on a single-precision-only FPU), the
        // operand goes in and the root comes out through core registers. VSQRT.F32 touches no
        // memory and no condition flags (only the FPSCR's cumulative exception bits).
        unsafe {
            core::arch::asm!(
                "vmov {t}, s0",
                "vmov s0, {x}",
                "vsqrt.f32 s0, s0",
                "vmov {r}, s0",
                "vmov s0, {t}",
                x = in(reg) x.to_bits(),
                r = lateout(reg) r,
                t = out(reg) _,
                options(pure, nomem, nostack, preserves_flags)
            );
        }
        f32::from_bits(r)
    }
    #[cfg(not(all(target_arch = "arm", target_abi = "eabihf", target_feature = "fpregs")))]
    {
        libm::sqrtf(x)
    }
}

/// α = 1 − e^{−2π f T} of a first-order low-pass at `bandwidth_hz` (non-finite or ≤ 0: 0, off).
fn observer_gain(bandwidth_hz: f32, period_s: f32) -> f32 {
    let f = finite_or(bandwidth_hz, 0.0);
    if f > 0.0 && period_s > 0.0 {
        -libm::expm1f(-2.0 * core::f32::consts::PI * f * period_s)
    } else {
        0.0
    }
}

/// Integrate e (conditional anti-windup: not further from zero while `limited`) and keep u.
#[inline]
fn advance(st: &mut ModeState, e: f32, u: f32, dt: f32, limited: bool) {
    if !(limited && e * st.integral > 0.0) {
        st.integral += dt * e;
    }
    st.prev_command = u;
}

type Weights = [f32; MAX_MAGNETS];

/// Least-squares intercept/slope weights and the minimum-norm force/moment split over the
/// first `k` positions (module docs). Coincident magnets (or K = 1): heave only.
fn projections(d: &Weights, k: usize) -> (Weights, Weights, Weights, Weights) {
    let (mut hw, mut sw, mut sf, mut sm) = (
        [0.0; MAX_MAGNETS],
        [0.0; MAX_MAGNETS],
        [0.0; MAX_MAGNETS],
        [0.0; MAX_MAGNETS],
    );
    if k == 0 {
        return (hw, sw, sf, sm);
    }
    let n = k as f32;
    let s1: f32 = d.iter().take(k).sum();
    let s2: f32 = d.iter().take(k).map(|x| x * x).sum();
    let mean = s1 / n;
    let var = s2 - s1 * mean; // Σ (d − d̄)²
    // Minimum-norm split: G = Aᵀ (A Aᵀ)⁻¹ [F; M], A = [1ᵀ; dᵀ], det = K s2 − s1² = K var.
    let det = n * var;
    for j in 0..k.min(MAX_MAGNETS) {
        let dj = d.get(j).copied().unwrap_or(0.0);
        let (h, s, f, m) = if var > 1.0e-9 {
            let slope = (dj - mean) / var;
            (
                1.0 / n - mean * slope,
                slope,
                (s2 - s1 * dj) / det,
                (n * dj - s1) / det,
            )
        } else {
            (1.0 / n, 0.0, 1.0 / n, 0.0)
        };
        if let (Some(a), Some(b), Some(c), Some(e)) =
            (hw.get_mut(j), sw.get_mut(j), sf.get_mut(j), sm.get_mut(j))
        {
            (*a, *b, *c, *e) = (h, s, f, m);
        }
    }
    (hw, sw, sf, sm)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projections_invert_the_rigid_modes() {
        let mut d = [0.0f32; MAX_MAGNETS];
        d[..4].copy_from_slice(&[9.0, 3.0, -2.0, -9.0]);
        let (hw, sw, sf, sm) = projections(&d, 4);
        // A pure heave u and pitch θ gap pattern is recovered exactly.
        let (u, th) = (0.003f32, -0.0004f32);
        let e: [f32; 4] = core::array::from_fn(|k| u + d[k] * th);
        let eh: f32 = (0..4).map(|k| hw[k] * e[k]).sum();
        let ep: f32 = (0..4).map(|k| sw[k] * e[k]).sum();
        assert!((eh - u).abs() < 1e-6 && (ep - th).abs() < 1e-7, "{eh} {ep}");
        // The split produces exactly F and M.
        let (f, m) = (5.0e5f32, 2.0e5f32);
        let g: [f32; 4] = core::array::from_fn(|k| sf[k] * f + sm[k] * m);
        let fs: f32 = g.iter().sum();
        let ms: f32 = (0..4).map(|k| d[k] * g[k]).sum();
        assert!((fs - f).abs() < 0.5 && (ms - m).abs() < 1.0, "{fs} {ms}");
    }
}
