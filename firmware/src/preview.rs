//! Rail preview from the leading magnet (issue 10): what the magnets behind it will meet.
//!
//! By Eq. 2, h_k − h0 = u_v + d_k θ_v − z(x_k) with z = u_j − r the rail's height under magnet k
//! (span deflection and irregularity). The leading magnet (largest d_k) measures it where the
//! others will be: ẑ = û_v + d_1 θ̂_v − (h_1 − h0), with the estimated heave and pitch
//! ([`crate::estimator`]). The magnets behind pass the same point (d_1 − d_k)/v later.
//!
//! The gap law ([`crate::gap_law`]) follows the rail below its gap bandwidth with a lag: its
//! modal law k_gap e + k_vel v, with v ≈ ė below the crossover, is k_gap (e + τ ė) with
//! τ = k_vel/k_gap, i.e. the car tracks z(t − τ) (0.22 s on EMS-MG, close to the exact phase
//! delay of the closed loop, 0.22–0.24 s at 0.5–1 Hz). Giving magnet k the reference
//! z(x_k + v τ_p), τ_p ≈ τ, removes that lag as far as the rail is known: the preview
//! distance is capped at d_1 − d_k (nothing ahead of the leading magnet is known; the leading
//! magnet itself gets none). The law then regulates e'_k = û_v + d_k θ̂_v − z_ref,k instead of
//! h_k − h0.
//!
//! Memory: a ring of [`BINS`] rail heights, one per [`BIN_M`] of travelled distance (the
//! distance integrates the speed, so a varying speed would index it correctly too); the first
//! sample entering a bin is kept (the rail at the bin's start; read back from the nearest bin), a tick crossing several bins
//! fills each. Unfilled bins, or a look-back
//! beyond the ring (a car longer than ~31 m), give no preview for that magnet. A preview
//! distance or speed that is not finite and positive switches it off.

use maglev_shared::MAX_MAGNETS;

use crate::pid::finite_or;

/// Ring length [bins] (a power of two: the index wraps with a mask).
pub const BINS: usize = 128;
/// Distance per bin [m].
pub const BIN_M: f32 = 0.25;
const INV_BIN: f32 = 1.0 / BIN_M;
/// Farthest look-back behind the newest bin [m] (two bins kept for interpolation and writing).
const REACH_M: f32 = (BINS - 3) as f32 * BIN_M;

/// The ring buffer of rail heights under the leading magnet, indexed by travelled distance.
/// `#[repr(C)]` with the ring last (the fields a tick reads stay near the start).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct RailPreview {
    step_m: f32,
    lead: usize,
    /// The bin under the leading magnet (a wrapping count; its ring slot is `head & (BINS − 1)`).
    head: usize,
    /// The leading magnet's distance into the head bin [m], in [0, BIN_M): the travelled
    /// distance is kept as bins + remainder, so f32 resolution does not decay over a long run.
    offset_m: f32,
    /// Consecutive written bins up to the head (0: nothing recorded yet; at most `BINS`).
    valid: usize,
    /// Look-back of magnet k's preview point behind the leading magnet [bins] (< 0: none).
    lookback_bins: [f32; MAX_MAGNETS],
    ring: [f32; BINS],
}

impl RailPreview {
    /// Keep the rail recorded so far under new constants (a live parameter change): the ring,
    /// its head and how much of it is valid, if the leading magnet is the same one.
    pub fn carry_state_from(&mut self, old: &RailPreview) {
        if self.lead == old.lead {
            self.ring = old.ring;
            self.head = old.head;
            self.offset_m = old.offset_m;
            self.valid = old.valid;
        }
    }

    /// For `k` magnets at `positions_m`, speed `speed_mps` and preview time `preview_s`
    /// (module docs). Off (every magnet keeps its own gap) unless both are finite and > 0.
    pub fn new(positions_m: &[f32; MAX_MAGNETS], k: usize, speed_mps: f32, preview_s: f32) -> Self {
        let k = k.min(MAX_MAGNETS);
        let v = finite_or(speed_mps, 0.0);
        let tp = finite_or(preview_s, 0.0);
        let on = v > 0.0 && tp > 0.0;
        let mut lead = 0usize;
        for (j, d) in positions_m.iter().enumerate().take(k) {
            if *d > positions_m.get(lead).copied().unwrap_or(*d) {
                lead = j;
            }
        }
        let d_lead = positions_m.get(lead).copied().unwrap_or(0.0);
        let mut lookback_bins = [-1.0f32; MAX_MAGNETS];
        for (l, d) in lookback_bins.iter_mut().zip(positions_m.iter()).take(k) {
            let behind = d_lead - *d;
            let back = behind - (v * tp).min(behind);
            *l = if on && behind > 0.0 && back <= REACH_M {
                back * INV_BIN
            } else {
                -1.0
            };
        }
        Self {
            step_m: if on { v } else { 0.0 },
            lead,
            lookback_bins,
            ring: [0.0; BINS],
            head: 0,
            offset_m: 0.0,
            valid: 0,
        }
    }

    /// Index of the leading magnet.
    pub fn lead(&self) -> usize {
        self.lead
    }

    /// Whether any magnet gets a preview.
    pub fn active(&self) -> bool {
        self.step_m > 0.0
    }

    /// Record the leading magnet's rail height `rail_m` after `dt_s` of travel (a non-finite
    /// value is not recorded, and the ring restarts: what it held is no longer continuous).
    #[inline]
    pub fn record(&mut self, rail_m: f32, dt_s: f32) {
        if !self.active() {
            return;
        }
        if !rail_m.is_finite() {
            self.valid = 0;
            return;
        }
        self.offset_m += self.step_m * dt_s;
        // Every bin the leading magnet entered this tick gets this tick's height: a bin holds
        // the rail at its start (to within one tick of travel).
        let mut n = 0usize;
        while self.offset_m >= BIN_M && n < BINS {
            self.offset_m -= BIN_M;
            self.head = self.head.wrapping_add(1);
            self.valid = (self.valid + 1).min(BINS);
            n += 1;
            self.put(rail_m);
        }
        if !(self.offset_m < BIN_M) {
            self.offset_m = 0.0; // a step beyond the whole ring (or NaN travel)
        }
        if self.valid == 0 {
            self.valid = 1;
            self.put(rail_m);
        }
    }

    #[inline]
    fn put(&mut self, rail_m: f32) {
        if let Some(c) = self.ring.get_mut(self.head & (BINS - 1)) {
            *c = rail_m;
        }
    }

    #[inline]
    fn at(&self, bins_back: usize) -> f32 {
        let i = self.head.wrapping_sub(bins_back) & (BINS - 1);
        self.ring.get(i).copied().unwrap_or(0.0)
    }

    /// The previewed rail height for magnet `j` [m], if it has one (module docs): the bin
    /// nearest its preview point (±BIN_M/2: at 300 km/h ±1.5 ms against τ_p ≈ 0.2 s).
    #[inline]
    pub fn rail_ahead_m(&self, j: usize) -> Option<f32> {
        let back = self.lookback_bins.get(j).copied().unwrap_or(-1.0);
        if back < 0.0 {
            return None;
        }
        // Bins behind the head bin's start, rounded to the nearest (≤ 0: the head bin).
        let behind = back - self.offset_m * INV_BIN + 0.5;
        let n = if behind > 0.0 { behind as usize } else { 0 };
        if n >= self.valid {
            return None;
        }
        Some(self.at(n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A rail z(x) = sin(x/5) seen by the leading magnet is returned to a trailing magnet at its
    /// own position plus the preview distance.
    #[test]
    fn trailing_magnet_gets_the_rail_ahead_of_it() {
        let mut d = [0.0f32; MAX_MAGNETS];
        d[..4].copy_from_slice(&[9.375, 3.125, -3.125, -9.375]);
        let (v, tp, dt) = (83.333f32, 0.05f32, 1.0e-3f32);
        let mut p = RailPreview::new(&d, 4, v, tp);
        assert!(p.active() && p.lead() == 0);
        let rail = |x: f32| libm::sinf(x / 5.0);
        let mut worst = 0.0f32;
        for n in 1..2000 {
            let s = v * dt * n as f32; // the leading magnet's travelled distance
            p.record(rail(s), dt);
            assert_eq!(p.rail_ahead_m(0), None, "the leading magnet has no preview");
            if n > 400 {
                for j in 1..4 {
                    let want = rail(s - (d[0] - d[j]) + v * tp);
                    let got = p.rail_ahead_m(j).expect("filled");
                    worst = worst.max((got - want).abs());
                }
            }
        }
        // Nearest bin: |z'| · (BIN_M/2 + one tick of travel) = 0.2 · 0.21 m.
        assert!(worst < 0.045, "{worst}");
    }

    #[test]
    fn off_without_speed_or_preview_time() {
        let mut d = [0.0f32; MAX_MAGNETS];
        d[..2].copy_from_slice(&[12.5, -12.5]);
        for (v, tp) in [
            (0.0, 0.2),
            (80.0, 0.0),
            (f32::NAN, 0.2),
            (80.0, f32::INFINITY),
        ] {
            let mut p = RailPreview::new(&d, 2, v, tp);
            p.record(0.01, 1.0e-3);
            assert!(!p.active() && p.rail_ahead_m(1).is_none());
        }
    }
}
