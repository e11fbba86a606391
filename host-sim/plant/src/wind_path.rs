//! The wind on the car's path, sampled ahead of time (issue 16).
//!
//! The relative speed U_r = φ(vt/L_w)(v + U + w(x_mid(t), t)) (Eqs. 23, 26, 29) does not depend
//! on the car's state, only on the time, so it is computed for the end time of every plant step
//! of the next [`CHUNK_TICKS`] ticks at once, with exactly the times the integrator will use
//! (t = n·Δt, then + h per sub-step). The iteration then needs only C_y(α), C_M(α) at its trial
//! pitch. The buffer is allocated once; refilling it does not allocate.

use maglev_wind::{AeroForces, Aerodynamics, WindField};

use crate::geometry::Geometry;

/// Ticks sampled per refill.
pub const CHUNK_TICKS: u32 = 1024;

/// The wind field and the aerodynamics, with U_r pre-sampled on the path.
#[derive(Clone, Debug)]
pub(crate) struct WindPath {
    field: WindField,
    aero: Aerodynamics,
    period_s: f64,
    step_s: f64,
    substeps: u32,
    /// Tick whose first sub-step is `t_s[0]`.
    first_tick: u32,
    /// Plant-step end times of the chunk [s].
    t_s: Vec<f64>,
    /// U_r at those times [m/s].
    u_r_mps: Vec<f64>,
}

impl WindPath {
    pub fn new(
        field: WindField,
        aero: Aerodynamics,
        period_s: f64,
        step_s: f64,
        substeps: u32,
    ) -> Self {
        let cap = (CHUNK_TICKS * substeps.max(1)) as usize;
        Self {
            field,
            aero,
            period_s,
            step_s,
            substeps: substeps.max(1),
            first_tick: u32::MAX,
            t_s: Vec::with_capacity(cap),
            u_r_mps: Vec::with_capacity(cap),
        }
    }

    /// U_r at time t computed directly (Eqs. 26, 29).
    #[inline]
    fn relative_speed_direct(&self, geo: &Geometry, t: f64) -> f64 {
        let w = self.field.at(geo.midpoint_on_guideway_m(t), t);
        self.aero.relative_speed_mps(geo.v, geo.v * t, w)
    }

    fn refill(&mut self, geo: &Geometry, tick: u32) {
        self.first_tick = tick;
        self.t_s.clear();
        self.u_r_mps.clear();
        for n in tick..tick.saturating_add(CHUNK_TICKS) {
            let mut t = n as f64 * self.period_s;
            for _ in 0..self.substeps {
                t += self.step_s;
                self.t_s.push(t);
                let u = self.relative_speed_direct(geo, t);
                self.u_r_mps.push(u);
            }
        }
    }

    /// F_y, M_z at the end time `t` of sub-step `sub` of `tick`, at pitch θ (Eq. 26). Takes the
    /// pre-sampled U_r when `t` is the time it was sampled at (always, in a run), else computes.
    #[inline]
    pub fn forces_at_step_end(
        &mut self,
        geo: &Geometry,
        tick: u32,
        sub: u32,
        t: f64,
        pitch_rad: f64,
    ) -> AeroForces {
        if !self.aero.is_enabled() {
            return AeroForces::default();
        }
        let u_r = self.relative_speed_at_step_end(geo, tick, sub, t);
        self.aero.forces_at_relative_speed(u_r, pitch_rad)
    }

    /// The pre-sampled U_r of sub-step `sub` of `tick` (refilled when the chunk is used up).
    #[inline]
    pub fn relative_speed_at_step_end(
        &mut self,
        geo: &Geometry,
        tick: u32,
        sub: u32,
        t: f64,
    ) -> f64 {
        let in_chunk = tick >= self.first_tick && tick - self.first_tick < CHUNK_TICKS;
        if !in_chunk {
            self.refill(geo, tick);
        }
        let idx = ((tick - self.first_tick) * self.substeps + sub) as usize;
        match (self.t_s.get(idx), self.u_r_mps.get(idx)) {
            (Some(&ts), Some(&u)) if ts == t => u,
            _ => self.relative_speed_direct(geo, t),
        }
    }

    /// F_y, M_z at an arbitrary time (the initial state).
    pub fn forces_at(&self, geo: &Geometry, t: f64, pitch_rad: f64) -> AeroForces {
        let w = self.field.at(geo.midpoint_on_guideway_m(t), t);
        self.aero.forces(geo.v, geo.v * t, w, pitch_rad)
    }
}
