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
//! Memory: a ring of [`TICKS`] rail heights, one per control tick (the speed is the configured
//! one, `gap_preview_speed_mps`, so a distance behind the leading magnet is a fixed number of
//! ticks). Each magnet's look-back, (d_1 − d_k − v τ_p)/(v T) rounded to the nearest tick, is
//! computed once in [`RailPreview::new`]; a tick costs one store, and one load a magnet (an
//! earlier version indexed the ring by 0.25 m of travelled distance and converted every
//! magnet's float position to a bin each tick: ~45 instructions a magnet on the Cortex-M4F,
//! which kept the preview out of the step budget). Unfilled slots, or a look-back beyond the
//! ring ([`TICKS`] − 1 ticks: at 150 km/h 10.6 m behind the preview point, at 50 km/h 3.5 m),
//! give no preview for that magnet. A preview time or speed that is not finite and positive
//! switches it off.

use maglev_shared::MAX_MAGNETS;

use crate::pid::finite_or;

/// Ring length [ticks] (a power of two: the index wraps with a mask).
pub const TICKS: usize = 256;
/// No preview for this magnet (a look-back no ring slot can hold).
const NONE: u32 = u32::MAX;

/// The ring buffer of rail heights under the leading magnet, one per tick.
/// `#[repr(C)]` with the ring last (the fields a tick reads stay near the start).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct RailPreview {
    on: bool,
    lead: usize,
    /// The newest record's slot count (wrapping; its ring slot is `head & (TICKS − 1)`).
    head: u32,
    /// Consecutive records up to the head (0: nothing recorded yet; at most `TICKS`).
    valid: u32,
    /// Look-back of magnet k's preview point behind the newest record [ticks] (`NONE`: none).
    lag_ticks: [u32; MAX_MAGNETS],
    ring: [f32; TICKS],
}

impl RailPreview {
    /// Keep the rail recorded so far under new constants (a live parameter change): the ring,
    /// its head and how much of it is valid, if the leading magnet is the same one.
    pub fn carry_state_from(&mut self, old: &RailPreview) {
        if self.lead == old.lead {
            self.ring = old.ring;
            self.head = old.head;
            self.valid = old.valid;
        }
    }

    /// For `k` magnets at `positions_m`, speed `speed_mps`, preview time `preview_s` and
    /// control period `period_s` (module docs). Off (every magnet keeps its own gap) unless all
    /// three are finite and > 0.
    pub fn new(
        positions_m: &[f32; MAX_MAGNETS],
        k: usize,
        speed_mps: f32,
        preview_s: f32,
        period_s: f32,
    ) -> Self {
        let k = k.min(MAX_MAGNETS);
        let v = finite_or(speed_mps, 0.0);
        let tp = finite_or(preview_s, 0.0);
        let t = finite_or(period_s, 0.0);
        let on = v > 0.0 && tp > 0.0 && t > 0.0;
        let mut lead = 0usize;
        for (j, d) in positions_m.iter().enumerate().take(k) {
            if *d > positions_m.get(lead).copied().unwrap_or(*d) {
                lead = j;
            }
        }
        let d_lead = positions_m.get(lead).copied().unwrap_or(0.0);
        let mut lag_ticks = [NONE; MAX_MAGNETS];
        if on {
            for (l, d) in lag_ticks.iter_mut().zip(positions_m.iter()).take(k) {
                let behind = d_lead - *d;
                let back_ticks = (behind - (v * tp).min(behind)) / (v * t) + 0.5;
                // Written so that NaN gives no preview.
                *l = if behind > 0.0 && back_ticks < (TICKS - 1) as f32 {
                    back_ticks as u32
                } else {
                    NONE
                };
            }
        }
        Self {
            on,
            lead,
            head: 0,
            valid: 0,
            lag_ticks,
            ring: [0.0; TICKS],
        }
    }

    /// Index of the leading magnet.
    pub fn lead(&self) -> usize {
        self.lead
    }

    /// Whether any magnet gets a preview.
    pub fn active(&self) -> bool {
        self.on
    }

    /// Record this tick's rail height under the leading magnet, `rail_m` (a non-finite value is
    /// not recorded, and the ring restarts: what it held is no longer continuous).
    #[inline]
    pub fn record(&mut self, rail_m: f32) {
        if !self.on {
            return;
        }
        if !rail_m.is_finite() {
            self.valid = 0;
            return;
        }
        self.head = self.head.wrapping_add(1);
        self.valid = (self.valid + 1).min(TICKS as u32);
        if let Some(c) = self.ring.get_mut(self.head as usize & (TICKS - 1)) {
            *c = rail_m;
        }
    }

    /// The previewed rail height for magnet `j` [m], if it has one (module docs): the record
    /// nearest its preview point (± half a tick of travel).
    #[inline]
    pub fn rail_ahead_m(&self, j: usize) -> Option<f32> {
        self.rail_at_lag(self.lag_ticks.get(j).copied().unwrap_or(NONE))
    }

    /// Each magnet's look-back [ticks] (`u32::MAX`: no preview), for [`Self::rail_at_lag`].
    #[inline]
    pub fn lag_ticks(&self) -> &[u32; MAX_MAGNETS] {
        &self.lag_ticks
    }

    /// The record `lag` ticks before the newest, if the ring holds it.
    #[inline]
    pub fn rail_at_lag(&self, lag: u32) -> Option<f32> {
        if lag >= self.valid {
            return None;
        }
        self.ring
            .get(self.head.wrapping_sub(lag) as usize & (TICKS - 1))
            .copied()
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
        let mut p = RailPreview::new(&d, 4, v, tp, dt);
        assert!(p.active() && p.lead() == 0);
        let rail = |x: f32| libm::sinf(x / 5.0);
        let mut worst = 0.0f32;
        for n in 1..2000 {
            let s = v * dt * n as f32; // the leading magnet's travelled distance
            p.record(rail(s));
            assert_eq!(p.rail_ahead_m(0), None, "the leading magnet has no preview");
            if n > 400 {
                for j in 1..4 {
                    let want = rail(s - (d[0] - d[j]) + v * tp);
                    let got = p.rail_ahead_m(j).expect("filled");
                    worst = worst.max((got - want).abs());
                }
            }
        }
        // Nearest tick: |z'| · (half a tick of travel + rounding of the start) = 0.2 · 0.09 m.
        assert!(worst < 0.02, "{worst}");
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
            let mut p = RailPreview::new(&d, 2, v, tp, 1.0e-3);
            p.record(0.01);
            assert!(!p.active() && p.rail_ahead_m(1).is_none());
        }
    }
}
