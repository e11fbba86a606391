//! Rail preview from the car's own span deflection (issue 10): the "bowl" every magnet, the
//! leading one too, will meet, computed from design constants instead of recorded.
//!
//! # Why this and not a learned span-periodic map
//! The sixth session of `docs/gap-law-measurements.md` measured the idea of a per-magnet map of
//! the rail over the phase within a span (learned by iterative-learning control) before building
//! it: on EMS-MG the span-periodic part of the rail under the car is the smaller part (rms 2.5–3.8
//! mm against 3.8 mm of the rest, peak 3.4–5.8 against 9.7 mm; of the gap error 1.2–1.8 mm rms
//! against 2.2–4.3 mm), because the worst gap errors are irregularity at 0.5–2 Hz, below the span
//! passing frequency v/L; TR06 crosses a single span, so no phase is visited twice. But the
//! periodic part *is* the deflection under the car's own weight, and that needs no learning: for
//! simply supported spans (Eqs. 18–22 quasi-statically) it is, on TR06, the whole rail to 0.03–0.14
//! mm rms (the same session). So this module computes it.
//!
//! # The model
//! Span j covers [j L, (j + 1) L) of the guideway, j = 0 … N − 1; outside them the ground is rigid.
//! Magnet k is at x_k = s0 + d_k + v T n on tick n (s0: the car midpoint's position relative to
//! span 0's start at tick 0, from the scenario's geometry; v the configured speed — a real vehicle
//! has both from its location system). Each magnet carries its static share of the weight,
//! F_j = (minimum-norm split of M0 g, no moment), and a load deflects only its own span:
//! the rail height under magnet k is
//!   z_k = −Σ_{j on k's span} F_j G(p_k, p_j),
//!   G(x, a) = b x (L² − b² − x²) / (6 E I L), x ≤ a, b = L − a (symmetric in x, a),
//! the simply supported beam's influence line (p the positions within the span). The bowl moves
//! with the car, so the rail magnet k meets τ_p later is z_k with every magnet moved by v τ_p.
//!
//! # In the law ([`crate::gap_law`], module docs item 7)
//! Each magnet regulates e'_k = (h_k − h0) + z_k(now) − α z_k(now + τ_p). With α = 1 that is
//! its measured gap error with the bowl's coming change taken out ahead of time, τ_p ≈
//! k_vel/k_gap the modal loop's rail-tracking lag (as [`crate::preview`]): the car follows the
//! bowl without lag. With α = 0 the car does not follow it at all and rides level at the
//! supports' height: the bowl is always a *downward* deflection, so not following it can only
//! widen the gaps over it (by at most its depth, the design's deepest rail printed by
//! `host-sim design`), never narrow one — the smallest gap no longer depends on it — at the cost
//! of a mean gap above h0 by the mean depth. α between blends the two. The rest of the rail (irregularity, the dynamic part
//! of the deflection, a model error) stays in the measured error, so the feedback still sees it:
//! the model can shift the reference by at most its own |Δz|, it is never fed back through the
//! estimates (no gap reading enters it: a faulty reading cannot poison it).
//!
//! When it is on it replaces the leading magnet's record preview ([`crate::preview`]): that
//! record carries the bowl the car dragged at the time of recording, which is what the trailing
//! magnets do *not* meet (TR06, third session); using both would count the bowl twice.
//!
//! # The table
//! The magnets are rigidly spaced, so which of them share magnet k's span, and where, depends
//! only on k's own position p within its span: magnet j is on it iff 0 ≤ p + d_j − d_k < L —
//! also on the first and last span, where the others may be on the ground. So
//! z_k = T_k(p), T_k(p) = −Σ_{j: 0 ≤ p + d_j − d_k < L} F_j G(p, p + d_j − d_k), on every span,
//! entry and exit included (z_k = 0 with magnet k itself on the ground): a per-magnet map of the
//! rail over the phase within a span — what a learned span map would converge to, computed.
//! [`SpanBowl::new`] tabulates T_k at [`BINS`] + 1 points; a tick interpolates linearly. T_k is
//! smooth (|T''| ≤ Σ F_j L/(4 E I)) except for slope jumps where another magnet enters or leaves
//! the span (each ≤ F_j · max_x (L − x) x (2L − x)/(6 E I L) = 0.0642 F_j L²/(E I)), so with
//! h = L/BINS the error is ≤ h²/8 · Σ F_j L/(4 E I) + h/4 · 0.0642 Σ F_j L²/(E I) (EMS-MG, 32
//! bins: 10 µm + 0.16 mm as a bound; a single kink, the usual case, is 40 µm — against a bowl of
//! 3.4–4.2 mm, and the quasi-static model's own 0.03–0.14 mm rms on TR06).
//!
//! # The position: a Q32 phase
//! Positions are in spans with 32 fraction bits (one span = 2³²), as a `u64`: the high word is
//! the span index, the low word the phase within it, so the bin is a shift and the fraction a
//! mask. [`SpanBowl::new`] computes each magnet's position at tick 0 and the travel per tick
//! v T / L; on tick n magnet k is at n · step + offset_k (wrapping): one 32 × 32 → 64-bit
//! multiply per tick (UMULL), restart-safe because it is computed from the sample's tick, and
//! exact in the phase (the f32 position `start + v T · n` lost ~3 cm over 300 km). Its only
//! error is the rounding of v T / L to 2⁻³² of a span (≤ 3 nm a tick), the same order as v T
//! itself in f32.
//!
//! Cost a tick: per magnet a 64-bit add, one compare against the span count, one table
//! interval and a lerp (twice with α > 0; α = 0 does not compute the ahead term at all); off
//! (span length, rigidity, speed or preview time not finite and > 0) it is one branch.

use maglev_shared::MAX_MAGNETS;

use crate::pid::finite_or;

/// Table bins over one span (module docs, "The table"): 32 (0.78 m on a 25 m span). A power of
/// two: the bin is the phase's top `log2 BINS` bits.
pub const BINS: usize = 32;
const _: () = assert!(BINS.is_power_of_two() && BINS >= 2);
/// Fraction bits of the phase below the bin index.
const FRAC_BITS: u32 = 32 - BINS.trailing_zeros();
const FRAC_MASK: u32 = (1u32 << FRAC_BITS) - 1;
/// One bin's fraction as f32: 2^-FRAC_BITS (exact).
const FRAC_SCALE: f32 = 1.0 / (1u32 << FRAC_BITS) as f32;
/// One magnet's table: per bin i, (T(p_i), (T(p_{i+1}) − T(p_i)) · 2^-FRAC_BITS) [m].
type Row = [[f32; 2]; BINS];
/// One span in Q32 units, as f32 (exact).
const SPAN_Q: f32 = 4_294_967_296.0;

/// The car's own-weight deflection of the spans under its magnets (module docs). `Copy`, no
/// heap; its table is 2 · BINS · `MAX_MAGNETS` words (2 048 bytes).
/// `#[repr(C)]`: the fields a tick reads first (flags, counts, the Q32 step and offsets), what
/// only [`Self::new`] and [`Self::rail_m`] read next, the table last.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct SpanBowl {
    on: bool,
    /// α > 0: the ahead term is computed.
    ahead_on: bool,
    /// The position is not known (a controller that joined a running plant; [`Self::lose_position`]).
    lost: bool,
    k: usize,
    /// Number of spans N (magnets on span index ≥ N, or before span 0, are on rigid ground).
    spans: u32,
    /// v T / L: travel per tick [span / 2³²].
    step_q: u32,
    /// α: how much of the bowl ahead the car follows (1: all, with preview; 0: it rides level).
    follow: f32,
    /// v τ_p / L: preview distance [span / 2³²].
    ahead_q: u64,
    /// (start + d_k) / L: magnet k's guideway position on tick 0 [span / 2³², two's complement].
    offset_q: [u64; MAX_MAGNETS],
    /// The first sample tick with every magnet on a span, and how many follow (0: none): the
    /// fast loop's range, computed in [`Self::new`] (`level_ticks`).
    level_from: u32,
    level_ticks: u32,
    /// The low words of `offset_q`: the phases on tick 0 (the fast loop's only per-magnet word).
    phase0_q: [u32; MAX_MAGNETS],
    span_m: f32,
    inv_span: f32,
    /// 1/(6 E I L) [1/(N·m³)].
    flexibility: f32,
    positions_m: [f32; MAX_MAGNETS],
    load_n: [f32; MAX_MAGNETS],
    /// Per magnet and bin i: T_k(p_i) and the bin's slope per phase unit, p_i = i L / BINS
    /// (module docs, "The table") [m].
    table_m: [Row; MAX_MAGNETS],
}

/// `x_m` [m] as a Q32 span position (module docs, "The position"); non-finite or out of
/// i64's range saturates (far outside every span).
fn to_q(x_m: f32, inv_span: f32) -> u64 {
    // f32 → i64 `as` saturates and maps NaN to 0; NaN is excluded by the callers' finite_or.
    ((x_m * inv_span) * SPAN_Q) as i64 as u64
}

/// The ticks with every magnet on one of `spans` spans, for tick-0 positions `offset_q` and
/// travel `step_q` a tick (all Q32): (first, count), with first + count ≤ 2³² (so that
/// `tick − first < count`, wrapping, is the test). None if there are none or on an overflow
/// (the general loop then runs on every tick, which is exact too). The spans are contiguous,
/// so all magnets are on them iff the rearmost and the foremost are.
fn level_ticks(offset_q: &[u64], spans: u32, step_q: u32) -> Option<(u32, u32)> {
    let rear = offset_q.iter().map(|o| *o as i64).min()?;
    let front = offset_q.iter().map(|o| *o as i64).max()?;
    let end = i64::from(spans).checked_mul(1i64 << 32)?;
    let step = i64::from(step_q);
    if step == 0 {
        return None;
    }
    // Smallest n ≥ 0 with n · step + rear ≥ 0, and with n · step + front ≥ end.
    let first_ge = |target: i64, at0: i64| -> Option<i64> {
        let gap = target.checked_sub(at0)?;
        if gap <= 0 {
            Some(0)
        } else {
            gap.checked_add(step - 1)?.checked_div(step)
        }
    };
    let from = first_ge(0, rear)?;
    let until = first_ge(end, front)?.min(1i64 << 32);
    if from >= until {
        return None;
    }
    Some((u32::try_from(from).ok()?, u32::try_from(until - from).ok()?))
}

/// T at the Q32 position `pos` from one magnet's table `row`: 0 off the `spans` spans, else
/// the lerp between the bin's ends (module docs, "The table"): a + u (b − a) with
/// u = frac · 2^-FRAC_BITS, as a + frac · ((b − a) 2^-FRAC_BITS) — the same real product (the
/// power-of-two scale is exact), so the same f32 bits, without the scaling on the tick.
#[inline(always)]
fn lerp_q(row: &Row, spans: u32, pos: u64) -> f32 {
    if ((pos >> 32) as u32) < spans {
        lerp_phase(row, pos as u32)
    } else {
        0.0
    }
}

/// T at phase `ph` within a span from one magnet's table `row` ([`lerp_q`] on a span).
#[inline(always)]
fn lerp_phase(row: &Row, ph: u32) -> f32 {
    let i = (ph >> FRAC_BITS) as usize; // < BINS
    match row.get(i) {
        Some([a, slope]) => a + (ph & FRAC_MASK) as f32 * slope,
        None => 0.0,
    }
}

/// The guideway and the bowl's use, as [`SpanBowl::new`] takes them (`ControllerParams`'
/// `gap_bowl_*`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BowlParams {
    /// Span length L [m].
    pub span_length_m: f32,
    /// Spans in the guideway.
    pub spans: u32,
    /// Flexural rigidity E I [N·m²].
    pub flexural_rigidity_nm2: f32,
    /// The car's midpoint on tick 0 [m].
    pub start_m: f32,
    /// The fraction α of the bowl followed (clamped to [0, 1]; non-finite: 1).
    pub follow: f32,
}

impl SpanBowl {
    /// For `k` magnets at `positions_m` (from the midpoint) carrying `load_n` each [N] on the
    /// guideway `g`, at speed `speed_mps`, preview time `preview_s`, period `period_s`. Off
    /// unless span length, rigidity, span count, speed, preview time and period are finite and
    /// > 0.
    pub fn new(
        positions_m: &[f32; MAX_MAGNETS],
        load_n: &[f32; MAX_MAGNETS],
        k: usize,
        g: BowlParams,
        speed_mps: f32,
        preview_s: f32,
        period_s: f32,
    ) -> Self {
        let BowlParams {
            span_length_m: span_m,
            spans,
            flexural_rigidity_nm2: ei_nm2,
            start_m,
            follow,
        } = g;
        let l = finite_or(span_m, 0.0);
        let ei = finite_or(ei_nm2, 0.0);
        let v = finite_or(speed_mps, 0.0);
        let tp = finite_or(preview_s, 0.0);
        let t = finite_or(period_s, 0.0);
        let on = l > 0.0 && spans >= 1 && ei > 0.0 && v > 0.0 && tp > 0.0 && t > 0.0;
        let flexibility = if on { 1.0 / (6.0 * ei * l) } else { 0.0 };
        let inv_span = if on { 1.0 / l } else { 0.0 };
        let follow = crate::pid::clampf(finite_or(follow, 1.0), 0.0, 1.0);
        let start = finite_or(start_m, 0.0);
        let kk = k.min(MAX_MAGNETS);
        let mut offset_q = [0u64; MAX_MAGNETS];
        let mut phase0_q = [0u32; MAX_MAGNETS];
        for ((o, ph), d) in offset_q
            .iter_mut()
            .zip(phase0_q.iter_mut())
            .zip(positions_m.iter())
            .take(kk)
        {
            *o = to_q(start + finite_or(*d, 0.0), inv_span);
            *ph = *o as u32;
        }
        let step_q = ((v * t * inv_span) * SPAN_Q) as u32;
        let (level_from, level_ticks) =
            level_ticks(&offset_q[..kk], spans, step_q).unwrap_or((0, 0));
        let mut bowl = Self {
            on: on && flexibility.is_finite(),
            ahead_on: follow > 0.0,
            lost: false,
            k: kk,
            // f32 → u32 `as` saturates.
            spans,
            step_q,
            follow,
            ahead_q: to_q(v * tp, inv_span),
            offset_q,
            level_from,
            level_ticks,
            phase0_q,
            span_m: l,
            inv_span,
            flexibility,
            positions_m: *positions_m,
            load_n: *load_n,
            table_m: [[[0.0; 2]; BINS]; MAX_MAGNETS],
        };
        if bowl.on {
            let mut table = [[[0.0f32; 2]; BINS]; MAX_MAGNETS];
            for (kk, row) in table.iter_mut().enumerate().take(bowl.k) {
                let mut a = bowl.own_span_rail_m(kk, 0.0);
                for (i, t) in row.iter_mut().enumerate() {
                    let b = bowl.own_span_rail_m(kk, l * (i + 1) as f32 / BINS as f32);
                    *t = [a, (b - a) * FRAC_SCALE];
                    a = b;
                }
            }
            bowl.table_m = table;
            // A finite table keeps the law's errors finite (`GapLaw::step` adds it unchecked).
            bowl.on = table.iter().flatten().flatten().all(|t| t.is_finite());
        }
        bowl
    }

    /// T_k(p): the rail under magnet `k` at `p_m` within its span, from every magnet on that
    /// span (module docs, "The table"; evaluated in [`Self::new`] only).
    pub fn own_span_rail_m(&self, k: usize, p_m: f32) -> f32 {
        let l = self.span_m;
        let dk = self.positions_m.get(k).copied().unwrap_or(0.0);
        let mut w = 0.0f32;
        for (dj, f) in self.positions_m.iter().zip(self.load_n.iter()).take(self.k) {
            let pj = p_m + (dj - dk);
            if (0.0..l).contains(&pj) {
                let (xs, xl) = if p_m <= pj { (p_m, pj) } else { (pj, p_m) };
                let b = l - xl;
                w += f * b * xs * (l * l - b * b - xs * xs);
            }
        }
        -w * self.flexibility
    }

    /// Whether the law uses it.
    #[inline]
    pub fn active(&self) -> bool {
        self.on
    }

    /// Stop using the model: the car's position is not known. A controller that joins a running
    /// plant has the sample's tick only as its link reconstructs it (CAN: from an 8-bit rolling
    /// counter, so ≡ the plant's tick mod 256, not equal to it), and a bowl out of phase is a
    /// wrong reference for the rest of the run (the restarted controller's first step was
    /// 75.30 V with it, sixth session). Kept through live parameter changes.
    #[cold]
    pub fn lose_position(&mut self) {
        self.on = false;
        self.lost = true;
    }

    /// Keep a lost position lost under new constants (a live parameter change).
    pub fn carry_state_from(&mut self, old: &SpanBowl) {
        if old.lost {
            self.lose_position();
        }
    }

    /// The rail height under each magnet [m] (negative: deflected down) with the car midpoint
    /// at `mid_m` (module docs): T_k at the magnet's position within its span, linearly
    /// interpolated in the table; 0 on rigid ground (inspection: `host-sim design`, tests).
    pub fn rail_m(&self, mid_m: f32) -> [f32; MAX_MAGNETS] {
        let mut z = [0.0f32; MAX_MAGNETS];
        for ((zk, d), row) in z
            .iter_mut()
            .zip(self.positions_m.iter())
            .zip(self.table_m.iter())
            .take(self.k)
        {
            *zk = lerp_q(row, self.spans, to_q(mid_m + d, self.inv_span));
        }
        z
    }

    /// z_k(n) − α z_k(n + τ_p/T) for each magnet on sample tick `tick` [m] (module docs): what
    /// [`Self::project`] sums (inspection and tests).
    pub fn shifts_m(&self, tick: u32) -> [f32; MAX_MAGNETS] {
        let mut out = [0.0f32; MAX_MAGNETS];
        let travel = u64::from(tick) * u64::from(self.step_q);
        for ((o, off), row) in out
            .iter_mut()
            .zip(self.offset_q.iter())
            .zip(self.table_m.iter())
            .take(self.k)
        {
            *o = self.shift_m(row, travel.wrapping_add(*off));
        }
        out
    }

    /// One magnet's shift at Q32 position `pos` (its table `row`).
    #[inline(always)]
    fn shift_m(&self, row: &Row, pos: u64) -> f32 {
        let now = lerp_q(row, self.spans, pos);
        if self.ahead_on {
            now - self.follow * lerp_q(row, self.spans, pos.wrapping_add(self.ahead_q))
        } else {
            now
        }
    }

    /// `e` (heave, pitch) plus the projections Σ w_k s_k of the shifts s_k = z_k − α z_k(ahead)
    /// on sample tick `tick` with the law's weights `heave_w`, `slope_w` (module docs; gap_law
    /// item 7). α = 0 (`ahead_on` false) has its own loop without the ahead look-up.
    #[inline(always)]
    pub fn project(
        &self,
        tick: u32,
        heave_w: &[f32; MAX_MAGNETS],
        slope_w: &[f32; MAX_MAGNETS],
        e: [f32; 2],
    ) -> [f32; 2] {
        let [mut e_h, mut e_p] = e;
        let weights = heave_w.iter().zip(slope_w.iter());
        if !self.ahead_on && tick.wrapping_sub(self.level_from) < self.level_ticks {
            // Every magnet on a span (all but the entry and exit ticks): a 32-bit phase each,
            // no span test — the low word of the general loop's position, so the same result.
            let t = tick.wrapping_mul(self.step_q);
            let rows = self.phase0_q.iter().zip(self.table_m.iter());
            for ((ph0, row), (hw, sw)) in rows.zip(weights).take(self.k) {
                let s = lerp_phase(row, t.wrapping_add(*ph0));
                e_h += hw * s;
                e_p += sw * s;
            }
            return [e_h, e_p];
        }
        let travel = u64::from(tick) * u64::from(self.step_q);
        let rows = self.offset_q.iter().zip(self.table_m.iter());
        if self.ahead_on {
            for ((off, row), (hw, sw)) in rows.zip(weights).take(self.k) {
                let s = self.shift_m(row, travel.wrapping_add(*off));
                e_h += hw * s;
                e_p += sw * s;
            }
        } else {
            for ((off, row), (hw, sw)) in rows.zip(weights).take(self.k) {
                let s = lerp_q(row, self.spans, travel.wrapping_add(*off));
                e_h += hw * s;
                e_p += sw * s;
            }
        }
        [e_h, e_p]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The guideway positionally (span length, spans, E I, start, α), as the tests vary it.
    fn geometry(span_m: f32, spans: f32, ei: f32, start_m: f32, follow: f32) -> BowlParams {
        BowlParams {
            span_length_m: span_m,
            spans: spans as u32,
            flexural_rigidity_nm2: ei,
            start_m,
            follow,
        }
    }

    fn bowl(preview_s: f32) -> SpanBowl {
        let mut d = [0.0f32; MAX_MAGNETS];
        d[..4].copy_from_slice(&[9.375, 3.125, -3.125, -9.375]);
        let mut f = [0.0f32; MAX_MAGNETS];
        f[..4].copy_from_slice(&[1.3e5; 4]);
        SpanBowl::new(
            &d,
            &f,
            4,
            geometry(25.0, 3.0, 2.5e10, -12.5, 1.0),
            83.333,
            preview_s,
            1.0e-3,
        )
    }

    /// One load P at mid-span (a table point): the mid-span deflection is P L³/(48 E I) (closed
    /// form).
    #[test]
    fn a_load_at_mid_span_deflects_it_by_pl3_over_48ei() {
        let mut d = [0.0f32; MAX_MAGNETS];
        d[1] = 0.0;
        let mut f = [0.0f32; MAX_MAGNETS];
        f[0] = 1.0e5;
        let (l, ei) = (25.0f32, 2.5e10f32);
        let b = SpanBowl::new(&d, &f, 2, geometry(l, 1.0, ei, 0.0, 1.0), 50.0, 0.2, 1.0e-3);
        let z = b.rail_m(l / 2.0);
        let want = -1.0e5 * l * l * l / (48.0 * ei);
        assert!((z[0] - want).abs() < 1.0e-6 * want.abs(), "{} {want}", z[0]);
        assert_eq!(z[0], z[1], "the second point sits where the load is");
    }

    /// Maxwell–Betti: the deflection at a from a load at x equals the one at x from a load at a.
    #[test]
    fn the_influence_is_reciprocal_and_zero_at_the_supports_and_off_span() {
        let mut d = [0.0f32; MAX_MAGNETS];
        d[1] = 6.0;
        let (l, ei) = (25.0f32, 2.5e10f32);
        let mk = |f0: f32, f1: f32| {
            let mut f = [0.0f32; MAX_MAGNETS];
            f[0] = f0;
            f[1] = f1;
            SpanBowl::new(&d, &f, 2, geometry(l, 2.0, ei, 0.0, 1.0), 50.0, 0.2, 1.0e-3)
        };
        let z01 = mk(0.0, 1.0e5).rail_m(4.0)[0];
        let z10 = mk(1.0e5, 0.0).rail_m(4.0)[1];
        // Within twice the table's interpolation bound (module docs): (L/BINS)²/8 · P L/(4 E I).
        let h = l / BINS as f32;
        let lerp = h * h / 8.0 * 1.0e5 * l / (4.0 * ei);
        assert!(
            (z01 - z10).abs() <= 2.0 * lerp && z01 < -1.0e-4,
            "{z01} {z10} {lerp}"
        );
        // Magnet 0 on the support (x = 0): no deflection there; magnet 1 at 6 m is deflected.
        let z = mk(1.0e5, 1.0e5).rail_m(0.0);
        assert!(z[0].abs() < 1.0e-9 && z[1] < 0.0, "{z:?}");
        // Magnets on different spans do not load each other; past the last span: rigid ground.
        let z = mk(1.0e5, 0.0).rail_m(22.0); // magnet 0 at 22 m (span 0), magnet 1 at 28 m (span 1)
        assert!(z[0] < 0.0 && z[1] == 0.0, "{z:?}");
        let z = mk(1.0e5, 1.0e5).rail_m(50.5);
        assert_eq!(z[..2], [0.0, 0.0]);
    }

    /// The shift is the change of the bowl over the preview distance (the Q32 position against
    /// the f32 one of `rail_m`, to round-off), α = 0 is the bowl itself, and the bowl repeats
    /// every span while all magnets are on spans.
    #[test]
    fn shifts_are_the_bowls_change_ahead_and_repeat_every_span() {
        let b = bowl(0.2);
        assert!(b.active());
        let ticks_per_span = (25.0f64 / 0.083333).round() as u32; // 300
        let tick = 300 + 40;
        let s1 = b.shifts_m(tick);
        let mid = -12.5 + 83.333f32 * 1.0e-3 * tick as f32;
        let now = b.rail_m(mid);
        let ahead = b.rail_m(mid + 83.333 * 0.2);
        for k in 0..4 {
            assert!((s1[k] - (now[k] - ahead[k])).abs() < 1.0e-7, "{k}");
        }
        let s2 = b.shifts_m(tick + ticks_per_span);
        for k in 0..4 {
            assert!((s1[k] - s2[k]).abs() < 2.0e-6, "{k}: {} {}", s1[k], s2[k]);
        }
        assert!(s1.iter().take(4).any(|s| s.abs() > 1.0e-4), "{s1:?}");
        // α = 0: the bowl itself, without the ahead term; project sums the same shifts.
        let mut d = [0.0f32; MAX_MAGNETS];
        d[..4].copy_from_slice(&[9.375, 3.125, -3.125, -9.375]);
        let level = SpanBowl::new(
            &d,
            &[1.3e5; MAX_MAGNETS],
            4,
            geometry(25.0, 3.0, 2.5e10, -12.5, 0.0),
            83.333,
            0.2,
            1.0e-3,
        );
        let z = level.shifts_m(tick);
        for k in 0..4 {
            assert!((z[k] - now[k]).abs() < 1.0e-7, "{k}: {} {}", z[k], now[k]);
        }
        let w = [0.25f32; MAX_MAGNETS];
        let [h, p] = level.project(tick, &w, &d, [1.0, 2.0]);
        let (mut hh, mut pp) = (1.0f32, 2.0f32);
        for k in 0..4 {
            hh += 0.25 * z[k];
            pp += d[k] * z[k];
        }
        assert_eq!((h, p), (hh, pp));
    }

    /// The fast loop (every magnet on a span, its tick range from `new`) gives the general
    /// loop's bits on every tick from before the entry to after the exit, at K = 4 and K = 2.
    #[test]
    fn the_level_loop_agrees_with_the_general_one_through_entry_and_exit() {
        let mut d = [0.0f32; MAX_MAGNETS];
        d[..4].copy_from_slice(&[9.375, 3.125, -3.125, -9.375]);
        let w = [0.3f32, 0.2, 0.25, 0.25, 0.0, 0.0, 0.0, 0.0];
        for (k, spans) in [(4usize, 3.0f32), (2, 1.0), (4, 1.0)] {
            let b = SpanBowl::new(
                &d,
                &[1.3e5; MAX_MAGNETS],
                k,
                geometry(25.0, spans, 2.5e10, -12.5, 0.0),
                83.333,
                0.2,
                1.0e-3,
            );
            let (mut level, mut other) = (0, 0);
            for tick in 0..(spans as u32 * 300 + 400) {
                let z = b.shifts_m(tick);
                let (mut h, mut p) = (0.5f32, -0.5f32);
                for kk in 0..k {
                    h += w[kk] * z[kk];
                    p += d[kk] * z[kk];
                }
                assert_eq!(
                    b.project(tick, &w, &d, [0.5, -0.5]),
                    [h, p],
                    "K={k} tick {tick}"
                );
                if tick.wrapping_sub(b.level_from) < b.level_ticks {
                    level += 1;
                    let travel = u64::from(tick) * u64::from(b.step_q);
                    assert!(
                        b.offset_q[..k]
                            .iter()
                            .all(|o| ((travel.wrapping_add(*o) >> 32) as u32) < b.spans)
                    );
                } else {
                    other += 1;
                }
            }
            assert!(level > 0 && other > 0, "K={k}: {level} {other}");
        }
        // One span, magnets 18.75 m apart: all on it for 25 − 18.75 = 6.25 m = 75 ticks.
        let b = SpanBowl::new(
            &d,
            &[1.3e5; MAX_MAGNETS],
            4,
            geometry(25.0, 1.0, 2.5e10, -12.5, 0.0),
            83.333,
            0.2,
            1.0e-3,
        );
        assert!((74..=76).contains(&b.level_ticks), "{}", b.level_ticks);
    }

    /// Positions before the first span and past the last (also a wrapped tick) are rigid ground.
    #[test]
    fn rigid_ground_outside_the_spans() {
        let b = bowl(0.2);
        // Tick 0: midpoint at −12.5 m, magnets at −3.1 … −21.9 m (the ahead term is on spans).
        assert_eq!(b.rail_m(-12.5)[..4], [0.0; 4]);
        assert!(b.shifts_m(0)[..4].iter().all(|s| *s >= 0.0));
        assert_eq!(b.rail_m(1.0e9)[..4], [0.0; 4]);
        assert_eq!(b.shifts_m(u32::MAX)[..4], [0.0; 4]);
    }

    #[test]
    fn off_without_rigidity_speed_or_preview() {
        let d = [0.0f32; MAX_MAGNETS];
        let f = [1.0e5f32; MAX_MAGNETS];
        for (ei, v, tp) in [
            (0.0, 80.0, 0.2),
            (2.5e10, 0.0, 0.2),
            (2.5e10, 80.0, f32::NAN),
        ] {
            let b = SpanBowl::new(&d, &f, 4, geometry(25.0, 1.0, ei, 0.0, 1.0), v, tp, 1.0e-3);
            assert!(!b.active());
        }
        assert!(!bowl(0.0).active());
    }
}
