//! The spans the car has left, advanced together (issue 16). A free span needs only its odd
//! modes every step (the even ones vanish at mid-span and catch up on demand), and its mid-span
//! figures for the recording. Here the odd modes of every held span sit mode-major, span-minor
//! (`q[m·S + j]` for odd mode n = 2m + 1 of span j), so one free step of all of them is, per
//! mode, a loop over spans that the compiler vectorises, and the mid-span sums are accumulated
//! in the same pass. Per span it does the operations of [`SpanModel::step_free_odd`] followed by
//! [`SpanModel::midspan`], in the same order: the same numbers bit for bit.

use core::ops::Range;

use super::{SpanModel, SpanState};

/// The held spans' odd modes and their mid-span figures after the last step.
#[derive(Clone, Debug, Default)]
pub struct FreeBank {
    /// Number of spans S (the lane stride).
    spans: usize,
    /// Odd modes per span.
    odd: usize,
    /// Modes with f_n ≤ the low-pass limit (the first `low`; ω_n ascends).
    low: usize,
    /// q of odd mode m of span j at `m·S + j` [m].
    q_m: Vec<f64>,
    /// dq/dt, laid out like `q_m` [m/s].
    qd_mps: Vec<f64>,
    /// Whether span j's odd modes live here (its [`SpanState`]'s odd entries are stale).
    held: Vec<bool>,
    /// Mid-span deflection, acceleration and ≤ limit acceleration of each span after the last
    /// step [m, m/s², m/s²] (valid for held spans).
    mid_disp_m: Vec<f64>,
    mid_acc_mps2: Vec<f64>,
    mid_acc_low_mps2: Vec<f64>,
}

impl FreeBank {
    /// An empty bank for `spans` spans of `model`, the low-pass limit `f_limit_hz` of
    /// [`SpanModel::midspan`].
    pub fn new(model: &SpanModel, spans: usize, f_limit_hz: f64) -> Self {
        let odd = model.modes().div_ceil(2);
        let w_lim = 2.0 * core::f64::consts::PI * f_limit_hz;
        Self {
            spans,
            odd,
            low: model.omega_radps.partition_point(|w| *w <= w_lim),
            q_m: vec![0.0; odd * spans],
            qd_mps: vec![0.0; odd * spans],
            held: vec![false; spans],
            mid_disp_m: vec![0.0; spans],
            mid_acc_mps2: vec![0.0; spans],
            mid_acc_low_mps2: vec![0.0; spans],
        }
    }

    /// Whether span `j` is held here.
    #[inline]
    pub fn is_held(&self, j: usize) -> bool {
        self.held.get(j).copied().unwrap_or(false)
    }

    /// Take span `j` in after its first free step (its odd loads are then zero, as every later
    /// step leaves them); its mid-span figures are those of `state` now.
    pub fn hold(&mut self, model: &SpanModel, j: usize, state: &SpanState, f_limit_hz: f64) {
        if j >= self.spans {
            return;
        }
        for m in 0..self.odd {
            self.q_m[m * self.spans + j] = state.q_m[2 * m];
            self.qd_mps[m * self.spans + j] = state.qd_mps[2 * m];
        }
        let (d, a, a_low) = model.midspan(state, f_limit_hz);
        self.mid_disp_m[j] = d;
        self.mid_acc_mps2[j] = a;
        self.mid_acc_low_mps2[j] = a_low;
        self.held[j] = true;
    }

    /// Give span `j`'s odd modes back to `state` (the car reaches it again, or the run ends).
    pub fn release(&mut self, j: usize, state: &mut SpanState) {
        if !self.is_held(j) {
            return;
        }
        for m in 0..self.odd {
            state.q_m[2 * m] = self.q_m[m * self.spans + j];
            state.qd_mps[2 * m] = self.qd_mps[m * self.spans + j];
            state.load_mps2[2 * m] = 0.0;
        }
        self.held[j] = false;
    }

    /// Mid-span deflection, acceleration and ≤ limit acceleration of a held span after the last
    /// step (as [`SpanModel::midspan`] of its state).
    #[inline]
    pub fn midspan(&self, j: usize) -> Option<(f64, f64, f64)> {
        self.is_held(j).then(|| {
            (
                self.mid_disp_m[j],
                self.mid_acc_mps2[j],
                self.mid_acc_low_mps2[j],
            )
        })
    }

    /// The lanes from the first to the last held span.
    fn lanes(&self) -> Range<usize> {
        let lo = self.held.iter().position(|h| *h);
        let hi = self.held.iter().rposition(|h| *h);
        match (lo, hi) {
            (Some(lo), Some(hi)) => lo..hi + 1,
            _ => 0..0,
        }
    }

    /// One free step of every held span's odd modes and their mid-span figures (lanes between
    /// held spans that are not held are stepped too and ignored: they are overwritten by
    /// [`FreeBank::hold`] before they are read).
    pub fn step(&mut self, model: &SpanModel) {
        let lanes = self.lanes();
        if lanes.is_empty() {
            return;
        }
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above). The same additions and
            // multiplications four lanes at a time (no FMA): the same bits as below.
            unsafe { self.step_lanes_avx2(model, lanes) };
            return;
        }
        self.step_all(model, lanes);
    }

    /// [`FreeBank::step_all`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn step_lanes_avx2(&mut self, model: &SpanModel, lanes: Range<usize>) {
        self.step_all(model, lanes);
    }

    /// Every odd mode of the lanes `lanes`, mode by mode (the sums in ascending mode order).
    #[inline(always)]
    fn step_all(&mut self, model: &SpanModel, lanes: Range<usize>) {
        let (lo, hi) = (lanes.start, lanes.end);
        let d = &mut self.mid_disp_m[lo..hi];
        let a = &mut self.mid_acc_mps2[lo..hi];
        let a_low = &mut self.mid_acc_low_mps2[lo..hi];
        d.fill(0.0);
        a.fill(0.0);
        a_low.fill(0.0);
        let cm = model.damping_per_mass_ps;
        for m in 0..self.odd {
            let n = 2 * m;
            let map = &model.maps[n];
            let row = m * self.spans;
            let coef = OddMode {
                a: map.a,
                // b₀ f₀ with f₀ = 0 (the load a free step leaves), as step_free_odd adds it
                bf: [map.b0[0] * 0.0, map.b0[1] * 0.0],
                shape: model.mid_shape[n],
                cm,
                w2: model.omega_sq[n],
                low: n < self.low,
            };
            step_lanes(
                &coef,
                &mut self.q_m[row + lo..row + hi],
                &mut self.qd_mps[row + lo..row + hi],
                Sums { d, a, a_low },
            );
        }
    }
}

/// The constants of one odd mode for [`step_lanes`].
struct OddMode {
    a: [[f64; 2]; 2],
    bf: [f64; 2],
    shape: f64,
    cm: f64,
    w2: f64,
    low: bool,
}

/// The mid-span sums of the lanes being stepped.
struct Sums<'a> {
    d: &'a mut [f64],
    a: &'a mut [f64],
    a_low: &'a mut [f64],
}

/// One mode of every lane: x₁ = A x₀ + b₀·0, then the mid-span terms of `midspan` added to
/// each lane's sums (the acceleration f − (c/m) q̇ − ω² q with f = 0).
#[inline(always)]
fn step_lanes(c: &OddMode, q: &mut [f64], v: &mut [f64], s: Sums<'_>) {
    let n = q.len();
    let (v, d, a, a_low) = (&mut v[..n], &mut s.d[..n], &mut s.a[..n], &mut s.a_low[..n]);
    for i in 0..n {
        let (q0, v0) = (q[i], v[i]);
        let q1 = c.a[0][0] * q0 + c.a[0][1] * v0 + c.bf[0];
        let v1 = c.a[1][0] * q0 + c.a[1][1] * v0 + c.bf[1];
        q[i] = q1;
        v[i] = v1;
        d[i] += c.shape * q1;
        let acc = c.shape * (0.0 - c.cm * v1 - c.w2 * q1);
        a[i] += acc;
        if c.low {
            a_low[i] += acc;
        }
    }
}
