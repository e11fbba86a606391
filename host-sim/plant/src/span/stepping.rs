//! Advancing a span's modal state by the step maps x₁ = A x₀ + b₀ f₀ + b₁ f₁: whole, split
//! into its unforced and forced parts (the corrector), free (no load), and the lazy even modes.

use super::mode_map::{apply2, mul2};
use super::{SpanModel, SpanState};

impl SpanModel {
    /// Advance `state` by one step to the new modal load `load_end` (per unit mass) at the end
    /// of the step; `state.load_mps2` is the load at the start. Writes the end state to `out`.
    #[inline]
    #[allow(clippy::needless_range_loop)]
    pub fn step_into(&self, state: &SpanState, load_end: &[f64], out: &mut SpanState) {
        for n in 0..self.maps.len() {
            let m = &self.maps[n];
            let q = state.q_m[n];
            let v = state.qd_mps[n];
            let f0 = state.load_mps2[n];
            let f1 = load_end[n];
            out.q_m[n] = m.a[0][0] * q + m.a[0][1] * v + m.b0[0] * f0 + m.b1[0] * f1;
            out.qd_mps[n] = m.a[1][0] * q + m.a[1][1] * v + m.b0[1] * f0 + m.b1[1] * f1;
            out.load_mps2[n] = f1;
        }
    }

    /// The part of [`SpanModel::step_into`] that does not depend on the end load,
    /// A x₀ + b₀ f₀, into `unforced` (q and q̇; its loads untouched). The iteration computes it
    /// once per step and [`SpanModel::forced_step`] adds b₁ f₁ per trial load.
    #[inline]
    pub fn unforced_step(&self, state: &SpanState, unforced: &mut SpanState) {
        let n = self.maps.len();
        let (q0, v0, f0) = (&state.q_m[..n], &state.qd_mps[..n], &state.load_mps2[..n]);
        let (q1, v1) = (&mut unforced.q_m[..n], &mut unforced.qd_mps[..n]);
        let m = &self.soa;
        let (a00, a01, b0q) = (&m.a00[..n], &m.a01[..n], &m.b0q[..n]);
        let (a10, a11, b0v) = (&m.a10[..n], &m.a11[..n], &m.b0v[..n]);
        for i in 0..n {
            q1[i] = a00[i] * q0[i] + a01[i] * v0[i] + b0q[i] * f0[i];
            v1[i] = a10[i] * q0[i] + a11[i] * v0[i] + b0v[i] * f0[i];
        }
    }

    /// [`SpanModel::step_into`] from its unforced part: x₁ = (A x₀ + b₀ f₀) + b₁ f₁, the same
    /// sum in the same order, so the same numbers bit for bit.
    #[inline]
    pub fn forced_step(&self, unforced: &SpanState, load_end: &[f64], out: &mut SpanState) {
        let n = self.maps.len();
        let (u, w, f1) = (&unforced.q_m[..n], &unforced.qd_mps[..n], &load_end[..n]);
        let (q1, v1, l1) = (
            &mut out.q_m[..n],
            &mut out.qd_mps[..n],
            &mut out.load_mps2[..n],
        );
        let (b1q, b1v) = (&self.soa.b1q[..n], &self.soa.b1v[..n]);
        for i in 0..n {
            q1[i] = u[i] + b1q[i] * f1[i];
            v1[i] = w[i] + b1v[i] * f1[i];
        }
        l1.copy_from_slice(f1);
    }

    /// The displacement part of [`SpanModel::forced_step`] only (q₁; q̇₁ and the load are left
    /// as they are): what a corrector trial needs for the gaps, the same numbers.
    #[inline]
    pub fn forced_displacement(&self, unforced: &SpanState, load_end: &[f64], out: &mut SpanState) {
        let n = self.maps.len();
        let (u, f1, q1) = (&unforced.q_m[..n], &load_end[..n], &mut out.q_m[..n]);
        let b1q = &self.soa.b1q[..n];
        for i in 0..n {
            q1[i] = u[i] + b1q[i] * f1[i];
        }
    }

    /// Advance an unloaded span in place (load zero at both ends of the step).
    #[inline]
    pub fn step_free(&self, state: &mut SpanState) {
        for n in 0..self.maps.len() {
            let m = &self.maps[n];
            let q = state.q_m[n];
            let v = state.qd_mps[n];
            let f0 = state.load_mps2[n];
            state.q_m[n] = m.a[0][0] * q + m.a[0][1] * v + m.b0[0] * f0;
            state.qd_mps[n] = m.a[1][0] * q + m.a[1][1] * v + m.b0[1] * f0;
            state.load_mps2[n] = 0.0;
        }
    }

    /// [`SpanModel::step_free`] for the odd modes n = 1, 3, 5, … only (the ones that do not
    /// vanish at mid-span); the even modes are left for [`SpanModel::catch_up_even`].
    #[inline]
    pub fn step_free_odd(&self, state: &mut SpanState) {
        let n = self.maps.len();
        let (q, v, f) = (
            &mut state.q_m[..n],
            &mut state.qd_mps[..n],
            &mut state.load_mps2[..n],
        );
        for (i, m) in self.maps.iter().enumerate().step_by(2) {
            let (q0, v0, f0) = (q[i], v[i], f[i]);
            q[i] = m.a[0][0] * q0 + m.a[0][1] * v0 + m.b0[0] * f0;
            v[i] = m.a[1][0] * q0 + m.a[1][1] * v0 + m.b0[1] * f0;
            f[i] = 0.0;
        }
    }

    /// Advance the even modes n = 2, 4, … of a free span by `steps` free steps at once: the
    /// first step with the load left at its start, then A^(steps−1) by repeated squaring.
    /// Equal to `steps` calls of [`SpanModel::step_free`] up to round-off.
    pub fn catch_up_even(&self, state: &mut SpanState, steps: u32) {
        if steps == 0 {
            return;
        }
        let mut n = 1;
        while n < self.maps.len() {
            let m = &self.maps[n];
            let q = state.q_m[n];
            let v = state.qd_mps[n];
            let f0 = state.load_mps2[n];
            let mut x = [
                m.a[0][0] * q + m.a[0][1] * v + m.b0[0] * f0,
                m.a[1][0] * q + m.a[1][1] * v + m.b0[1] * f0,
            ];
            let mut e = steps - 1;
            let mut p = m.a;
            while e > 0 {
                if e & 1 == 1 {
                    x = apply2(&p, x);
                }
                p = mul2(p, p);
                e >>= 1;
            }
            state.q_m[n] = x[0];
            state.qd_mps[n] = x[1];
            state.load_mps2[n] = 0.0;
            n += 2;
        }
    }
}
