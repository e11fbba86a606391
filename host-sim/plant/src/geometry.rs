//! Where the magnets are: the car's path over the approach and the spans (NOTES #21).
//!
//! The nose is at x = v t, the midpoint at v t − l/2, magnet k at v t − l/2 + d_k. Span 1
//! starts at x = `approach_length_m`; before it every magnet is on rigid ground.

use core::ops::Range;

/// The car's layout and the guideway's, as the integrator needs them.
#[derive(Clone, Debug)]
pub(crate) struct Geometry {
    /// d_k of each magnet from the car's midpoint, + towards the nose [m].
    pub d: Vec<f64>,
    /// Running speed v [m/s].
    pub v: f64,
    /// Car length l [m].
    pub car_length: f64,
    /// Rigid ground before span 1 [m].
    pub approach: f64,
    /// Span length L [m].
    pub span_length: f64,
    /// Number of spans N.
    pub spans: usize,
    /// Treat the guideway as rigid (no magnet is ever on a span).
    pub rigid: bool,
}

impl Geometry {
    /// Position of magnet k along the track at time t [m].
    #[inline]
    pub fn magnet_x(&self, i: usize, t: f64) -> f64 {
        self.v * t - self.car_length / 2.0 + self.d[i]
    }

    /// The car's midpoint measured from span 1's left support [m] (where the wind is looked up).
    #[inline]
    pub fn midpoint_on_guideway_m(&self, t: f64) -> f64 {
        self.v * t - self.car_length / 2.0 - self.approach
    }

    /// Span index and local coordinate of a track position, if it is on a span.
    #[inline]
    pub fn locate(&self, x: f64) -> Option<(usize, f64)> {
        if self.rigid {
            return None;
        }
        let rel = x - self.approach;
        if rel.is_nan() || rel < 0.0 {
            return None;
        }
        let j = (rel / self.span_length) as usize;
        if j >= self.spans {
            return None;
        }
        Some((j, rel - j as f64 * self.span_length))
    }

    /// Room for every span the car can touch at once, plus one on each side.
    pub fn max_active_spans(&self) -> usize {
        ((self.car_length / self.span_length).ceil() as usize + 3).min(self.spans)
    }
}

/// The contiguous range of spans loaded at either end of a step, at most `max_len` long.
pub(crate) fn active_range(
    at_start: &[Option<(usize, f64)>],
    at_end: &[Option<(usize, f64)>],
    max_len: usize,
) -> Range<usize> {
    let mut lo = usize::MAX;
    let mut hi = 0usize;
    for s in at_start.iter().chain(at_end.iter()).flatten() {
        lo = lo.min(s.0);
        hi = hi.max(s.0);
    }
    if lo <= hi {
        let n = (hi - lo + 1).min(max_len);
        lo..lo + n
    } else {
        0..0
    }
}
