//! One plant step (Section 4): predictor → corrector (girder, gaps, coils, aerodynamics at the
//! trial pitch, car) → equilibrium check, repeated until the relative RMS unbalanced force is
//! ≤ `sim.tolerance`. Only spans under the car take part; the others evolve freely.
//!
//! What does not change within a step is computed once per step, not per iteration: where each
//! magnet is, the irregularity under it, its mode shapes sin(nπξ/L) (one recurrence per magnet),
//! the wind's relative speed ([`crate::wind_path`]) and the active spans' step without the end
//! load, A x₀ + b₀ f₀ (each trial adds b₁ f₁: the same sum in the same order as a whole step). Spans the car has left advance only
//! their odd modes (the mid-span figures need no more); the even ones catch up on demand.

use core::ops::Range;

use maglev_wind::AeroForces;

use crate::car::force_and_moment;
use crate::coils::CoilStart;
use crate::geometry::active_range;
use crate::span::SpanState;
use crate::span::lanes::{self, LANES};
use crate::state::CarState;
use crate::{LOW_MODE_LIMIT_HZ, Plant};

/// Scratch buffers of the integrator (no state lives here), sized once in `Plant::new`.
#[derive(Clone, Debug, Default)]
pub(crate) struct Workspace {
    /// Trial end states of the active spans.
    pub trial: Vec<SpanState>,
    /// The active spans' end states without the end load (A x₀ + b₀ f₀), once per step.
    pub unforced: Vec<SpanState>,
    /// Modal loads of the active spans at the end of the step.
    pub load: Vec<Vec<f64>>,
    /// Span and local position of each magnet at the start and the end of the step.
    pub span0: Vec<Option<(usize, f64)>>,
    pub span1: Vec<Option<(usize, f64)>>,
    /// Mode shapes of each magnet at the end of the step, `modes` per magnet.
    pub shape1: Vec<f64>,
    /// Whether magnet k is on its span (its shapes are valid).
    pub on_span1: Vec<bool>,
    /// r(x_k) at the end of the step.
    pub irr1: Vec<f64>,
    /// Trial gaps, and the coils' trial end state.
    pub gap1: Vec<f64>,
    pub gamma1: Vec<f64>,
    pub integ1: Vec<f64>,
    pub volt1: Vec<f64>,
    /// G_k the step used, and G_k from the trial end state.
    pub g1: Vec<f64>,
    pub g_new: Vec<f64>,
    /// One recording row.
    pub row: Vec<f64>,
}

/// Outcome of one plant step.
pub(crate) struct SubstepOutcome {
    pub iterations: u32,
    pub residual: f64,
    pub converged: bool,
}

impl Plant {
    /// One plant step of length h from `state.t_s` (sub-step `sub` of the current tick).
    pub(crate) fn substep(&mut self, sub: u32) -> SubstepOutcome {
        let h = self.p.h;
        let t0 = self.state.t_s;
        let t1 = t0 + h;
        let active = self.locate_magnets(t0, t1);
        self.step_free_spans(&active);
        for j in active.clone() {
            let slot = j - active.start;
            self.span
                .unforced_step(&self.state.spans[j], &mut self.ws.unforced[slot]);
        }

        let c0 = self.state.car;
        let mut car1 = c0.extrapolated(h);
        self.ws.g1.copy_from_slice(&self.state.force_n);
        let mut aero1 = self.state.aero;
        let mut lqr1 = self.state.lqr_force_n;
        let mut iterations = 0;
        let mut residual = f64::INFINITY;
        let mut converged = false;
        while iterations < self.p.max_iter {
            iterations += 1;
            self.girder_trial(&active, &aero1, false);
            self.trial_gaps(&active, &car1);
            self.coils();
            let aero_new = self.aero_at_step_end(sub, t1, car1.theta_rad);
            let (car_new, lqr_new) = self.car_step(&c0, &aero_new);
            residual = self.unbalance(&aero_new, &aero1);
            self.ws.g1.copy_from_slice(&self.ws.g_new);
            aero1 = aero_new;
            car1 = car_new;
            lqr1 = lqr_new;
            if residual <= self.p.tol || !residual.is_finite() {
                converged = residual.is_finite();
                break;
            }
        }
        // the girder with the final forces, then commit
        self.girder_trial(&active, &aero1, true);
        for j in active.clone() {
            core::mem::swap(
                &mut self.state.spans[j],
                &mut self.ws.trial[j - active.start],
            );
        }
        self.commit(car1, aero1, lqr1, t1);
        self.state.last_iterations = iterations;
        self.state.last_residual = residual;
        SubstepOutcome {
            iterations,
            residual,
            converged,
        }
    }

    /// Where each magnet is at both ends of the step, its shapes and irregularity at the end;
    /// returns the active spans (marked touched).
    fn locate_magnets(&mut self, t0: f64, t1: f64) -> Range<usize> {
        let modes = self.span.modes();
        let (mut theta, mut rows, mut count) = ([0.0; LANES], [0usize; LANES], 0);
        for i in 0..self.p.k {
            self.ws.span0[i] = self.p.geo.locate(self.p.geo.magnet_x(i, t0));
            let x1 = self.p.geo.magnet_x(i, t1);
            self.ws.span1[i] = self.p.geo.locate(x1);
            self.ws.irr1[i] = self.irregularity.at(x1);
            // the shapes of `SpanModel::shape_at`, LANES magnets at a time
            let angle = self.ws.span1[i].and_then(|(_, xi)| self.span.shape_angle(xi));
            self.ws.on_span1[i] = angle.is_some();
            if let Some(th) = angle {
                (theta[count], rows[count]) = (th, i);
                count += 1;
            }
            if count == LANES || (i + 1 == self.p.k && count > 0) {
                lanes::sines_rows(&theta, &rows, count, modes, &mut self.ws.shape1);
                count = 0;
            }
        }
        let active = active_range(&self.ws.span0, &self.ws.span1, self.ws.trial.len());
        for j in active.clone() {
            if !self.state.span_touched[j] {
                self.state.span_touched[j] = true;
            } else if self.state.even_lag_steps[j] > 0 {
                // a span the car left and comes back to: its odd modes back from the free
                // bank, its even modes take part again
                self.free.release(j, &mut self.state.spans[j]);
                let lag = core::mem::take(&mut self.state.even_lag_steps[j]);
                self.span.catch_up_even(&mut self.state.spans[j], lag);
            }
        }
        active
    }

    /// Spans not under the car evolve freely (exactly): odd modes now, even modes lag. A span
    /// the car has just left takes its first free step (the one with its last load) on its own
    /// and joins the free bank, which steps all the others together.
    fn step_free_spans(&mut self, active: &Range<usize>) {
        self.free.step(&self.span);
        for j in 0..self.p.geo.spans {
            if self.state.span_touched[j] && !active.contains(&j) {
                if !self.free.is_held(j) {
                    self.span.step_free_odd(&mut self.state.spans[j]);
                    self.free
                        .hold(&self.span, j, &self.state.spans[j], LOW_MODE_LIMIT_HZ);
                }
                self.state.even_lag_steps[j] += 1;
            }
        }
    }

    /// Trial gaps at t1 (Eq. 2) from the trial girder and the trial car.
    fn trial_gaps(&mut self, active: &Range<usize>, car1: &CarState) {
        let modes = self.span.modes();
        for i in 0..self.p.k {
            let uj = match self.ws.span1[i] {
                Some((j, _)) if active.contains(&j) && self.ws.on_span1[i] => {
                    self.span.deflection_from_shape(
                        &self.ws.trial[j - active.start],
                        &self.ws.shape1[i * modes..(i + 1) * modes],
                    )
                }
                _ => 0.0,
            };
            self.ws.gap1[i] =
                self.p.coil.h0 + car1.u_m + self.p.geo.d[i] * car1.theta_rad - uj + self.ws.irr1[i];
        }
    }

    /// Trial end state of the active spans for the current force guesses `ws.g1` (Eq. 22),
    /// from their unforced parts `ws.unforced` (the same numbers as a full `step_into`): the
    /// whole state when `whole` (the committed step), else the displacements the trial gaps
    /// need.
    fn girder_trial(&mut self, active: &Range<usize>, aero: &AeroForces, whole: bool) {
        let k = self.p.k;
        let modes = self.span.modes();
        for j in active.clone() {
            let slot = j - active.start;
            self.ws.load[slot].iter_mut().for_each(|v| *v = 0.0);
        }
        for i in 0..k {
            if let Some((j, _)) = self.ws.span1[i]
                && active.contains(&j)
                && self.ws.on_span1[i]
            {
                let mut p = self.ws.g1[i];
                if self.p.paper_load {
                    p += aero.lift_n / k as f64 + aero.moment_nm / self.p.geo.d[i];
                }
                let slot = j - active.start;
                self.span.add_shaped_load(
                    &self.ws.shape1[i * modes..(i + 1) * modes],
                    p,
                    &mut self.ws.load[slot],
                );
            }
        }
        for j in active.clone() {
            let slot = j - active.start;
            let (unforced, load) = (&self.ws.unforced[slot], &self.ws.load[slot]);
            if whole {
                self.span
                    .forced_step(unforced, load, &mut self.ws.trial[slot]);
            } else {
                self.span
                    .forced_displacement(unforced, load, &mut self.ws.trial[slot]);
            }
        }
    }

    /// Coil step (Eq. 4) to the trial gaps `ws.gap1`; fills γ, ∫e, V and G = κ0γ².
    fn coils(&mut self) {
        let h = self.p.h;
        for i in 0..self.p.k {
            let start = CoilStart {
                gamma_apm: self.state.gamma_apm[i],
                integral: self.state.pid_integral[i],
                gap0_m: self.state.gap_m[i],
                gap1_m: self.ws.gap1[i],
            };
            let end = self.closure.coil_step(
                &self.p.coil,
                h,
                &start,
                self.state.held_voltage_v[i],
                self.p.v_bias[i],
            );
            self.ws.gamma1[i] = end.gamma_apm;
            self.ws.integ1[i] = end.integral;
            self.ws.volt1[i] = end.voltage_v;
            self.ws.g_new[i] = self.p.coil.force_n(end.gamma_apm);
        }
    }

    /// Aerodynamics at the end of sub-step `sub` at the trial pitch (Section 3.2).
    #[inline]
    fn aero_at_step_end(&mut self, sub: u32, t1: f64, theta: f64) -> AeroForces {
        match &mut self.wind {
            None => AeroForces::default(),
            Some(w) => w.forces_at_step_end(&self.p.geo, self.state.tick, sub, t1, theta),
        }
    }

    /// Newmark step of the car (Eq. 1; Eq. 15 in the paper loop) with the end-of-step forces
    /// `ws.g_new` and `aero`; returns the end state and the LQR force in effect.
    fn car_step(&self, c0: &CarState, aero: &AeroForces) -> (CarState, f64) {
        let p = &self.p;
        let (sum_g, sum_gd) = force_and_moment(&self.ws.g_new, &p.geo.d);
        let f_ext = -p.car.f0 + aero.lift_n + sum_g;
        let (ddu1, lqr) =
            self.closure
                .vertical_acceleration(c0, f_ext, self.state.held_lqr_n, p.car.m0, p.h);
        let ddth1 = (aero.moment_nm + sum_gd) / p.car.inertia;
        (c0.newmark(p.h, ddu1, ddth1), lqr)
    }

    /// Equilibrium check: relative RMS change of G_k plus the relative change of F_y, M_z.
    fn unbalance(&self, aero_new: &AeroForces, aero_used: &AeroForces) -> f64 {
        let k = self.p.k;
        let mut sum2 = 0.0;
        for i in 0..k {
            let dg = self.ws.g_new[i] - self.ws.g1[i];
            sum2 += dg * dg;
        }
        let f0 = self.p.car.f0;
        let scale = f0 / k as f64;
        let da = (aero_new.lift_n - aero_used.lift_n).abs() / f0
            + (aero_new.moment_nm - aero_used.moment_nm).abs() / (f0 * self.p.geo.car_length / 2.0);
        (sum2 / k as f64).sqrt() / scale + da
    }

    /// Final gaps consistent with the committed girder, and the end state of the step.
    fn commit(&mut self, car1: CarState, aero1: AeroForces, lqr1: f64, t1: f64) {
        let modes = self.span.modes();
        for i in 0..self.p.k {
            let uj = match self.ws.span1[i] {
                Some((j, _)) if self.ws.on_span1[i] => self.span.deflection_from_shape(
                    &self.state.spans[j],
                    &self.ws.shape1[i * modes..(i + 1) * modes],
                ),
                _ => 0.0,
            };
            self.state.gap_m[i] =
                self.p.coil.h0 + car1.u_m + self.p.geo.d[i] * car1.theta_rad - uj + self.ws.irr1[i];
        }
        self.state.car = car1;
        self.state.gamma_apm.copy_from_slice(&self.ws.gamma1);
        self.state.pid_integral.copy_from_slice(&self.ws.integ1);
        self.state.force_n.copy_from_slice(&self.ws.g1);
        self.state.voltage_v.copy_from_slice(&self.ws.volt1);
        self.state.aero = aero1;
        self.state.lqr_force_n = lqr1;
        self.state.t_s = t1;
    }
}

impl Workspace {
    /// Buffers for K magnets, `modes` modes and up to `active_max` active spans.
    pub fn sized(k: usize, modes: usize, active_max: usize, recording: &crate::Recording) -> Self {
        Self {
            trial: vec![SpanState::at_rest(modes); active_max],
            unforced: vec![SpanState::at_rest(modes); active_max],
            load: vec![vec![0.0; modes]; active_max],
            span0: vec![None; k],
            span1: vec![None; k],
            shape1: vec![0.0; k * modes],
            on_span1: vec![false; k],
            irr1: vec![0.0; k],
            gap1: vec![0.0; k],
            gamma1: vec![0.0; k],
            integ1: vec![0.0; k],
            volt1: vec![0.0; k],
            g1: vec![0.0; k],
            g_new: vec![0.0; k],
            row: vec![0.0; recording.cols.count],
        }
    }
}
