//! The time histories the studies read, typed. This is the one place that knows the recording's
//! column names (`maglev_plant::Recording`); when the recording gets its own channel enum, only
//! [`History::column`] changes.

use maglev_shared::MAX_MAGNETS;

use crate::batch::PointResult;

/// A recorded time history.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum History {
    /// ü_v, the car midpoint's vertical acceleration [m/s²] (Figs. 8, 20, 21).
    CarAccel,
    /// Mid-span deflection of span 1 [m], + up (Fig. 7).
    Span1MidDisp,
    /// Gap of magnet `k` (1-based) [m] (NOTES #8).
    Gap(usize),
    /// Car displacement u_v + d_k θ_v at magnet `k` (1-based) [m], + up (the bound's track).
    MagnetDisp(usize),
    /// Levitation force G_k of magnet `k` (1-based) [N] (Eq. 2).
    Force(usize),
}

impl History {
    /// Every magnet's gap, `Gap(1)` to `Gap(MAX_MAGNETS)` (a run records only its own K).
    pub fn gaps() -> impl Iterator<Item = History> {
        (1..=MAX_MAGNETS).map(History::Gap)
    }

    /// Every magnet's displacement, `MagnetDisp(1)` to `MagnetDisp(MAX_MAGNETS)`.
    pub fn magnet_disps() -> impl Iterator<Item = History> {
        (1..=MAX_MAGNETS).map(History::MagnetDisp)
    }

    /// Every magnet's force, `Force(1)` to `Force(MAX_MAGNETS)`.
    pub fn forces() -> impl Iterator<Item = History> {
        (1..=MAX_MAGNETS).map(History::Force)
    }

    /// The gaps of the first and the last magnet a run recorded (one if it recorded one).
    pub fn end_gaps(p: &PointResult) -> Vec<History> {
        let recorded: Vec<History> = History::gaps().filter(|h| of(p, *h).is_some()).collect();
        match (recorded.first(), recorded.last()) {
            (Some(a), Some(b)) if a != b => vec![*a, *b],
            (Some(a), _) => vec![*a],
            _ => Vec::new(),
        }
    }

    /// The recording column holding it.
    pub fn column(self) -> String {
        match self {
            History::CarAccel => "ddu_v_mps2".into(),
            History::Span1MidDisp => "span1_mid_disp_m".into(),
            History::Gap(k) => format!("gap{k}_m"),
            History::MagnetDisp(k) => format!("u_magnet{k}_m"),
            History::Force(k) => format!("force{k}_n"),
        }
    }
}

/// The recorded (t [s], values) of `h` in `p`, if the run kept it.
pub fn of(p: &PointResult, h: History) -> Option<(&[f64], &[f64])> {
    let name = h.column();
    p.histories
        .iter()
        .find(|(n, _, _)| *n == name)
        .map(|(_, t, y)| (t.as_slice(), y.as_slice()))
}

/// The column names to keep in a batch for `hs`.
pub fn columns(hs: &[History]) -> Vec<String> {
    hs.iter().map(|h| h.column()).collect()
}
