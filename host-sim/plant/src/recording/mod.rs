//! Per-tick recording: typed [`Channel`]s laid out in [`Columns`], a [`Retention`] policy
//! (everything, some channels, or only the last row for a run streamed to disk), events, and
//! the run's [`Metrics`] computed online row by row (Eq. 31, NOTES #20), so they do not need the
//! history.

mod channel;
mod events;
mod metrics;

pub use channel::{Channel, Columns};
pub use events::{Event, EventKind};
pub use metrics::Metrics;
use metrics::Peaks;

use maglev_scenario::{GuidewayLoadForm, ModalIntegration};

/// Which rows a [`Recording`] keeps in memory. The metrics and the last row are kept in every
/// case.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Retention {
    /// Every row of every channel (the default; tests and short in-process runs).
    #[default]
    All,
    /// Every row of these channels only (time histories a study asked for).
    Channels(Vec<Channel>),
    /// No history: the caller takes each row with [`Recording::last_row`] as it is pushed
    /// (a run streamed to disk; memory does not grow with the run).
    LastRow,
}

/// Rows preallocated at most (≈ 17 min at 1 kHz); longer kept histories grow by doubling.
const MAX_PREALLOCATED_ROWS: usize = 1 << 20;

/// Everything recorded per tick, one `Vec<f64>` per kept column, plus the events. Row i is the
/// state at t = i · control period.
#[derive(Clone, Debug)]
pub struct Recording {
    /// Column indices.
    pub cols: Columns,
    channels: Vec<Channel>,
    names: Vec<String>,
    keep: Vec<bool>,
    /// Some entry of `keep` is set.
    any_kept: bool,
    data: Vec<Vec<f64>>,
    last: Vec<f64>,
    rows: usize,
    peaks: Peaks,
    /// Events in the order they happened.
    pub events: Vec<Event>,
    /// Steps whose corrector iteration did not converge.
    pub not_converged_steps: u64,
    /// The girder load form the run used (NOTES #11).
    pub load_form: GuidewayLoadForm,
    /// The modal integration scheme (NOTES #20).
    pub modal_scheme: ModalIntegration,
    /// Plant step [s].
    pub plant_step_s: f64,
    /// The car's weight f0 [N] (for g_max/f0).
    pub weight_n: f64,
}

impl Recording {
    pub(crate) fn new(magnets: usize, spans: usize, rows: usize) -> Self {
        let cols = Columns::new(magnets, spans);
        let channels = Channel::layout(magnets, spans);
        debug_assert_eq!(channels.len(), cols.count);
        let names = channels.iter().map(|c| c.csv_name()).collect();
        let cap = rows.min(MAX_PREALLOCATED_ROWS);
        let data = (0..cols.count).map(|_| Vec::with_capacity(cap)).collect();
        Self {
            keep: vec![true; cols.count],
            any_kept: true,
            last: vec![0.0; cols.count],
            cols,
            channels,
            names,
            data,
            rows: 0,
            peaks: Peaks::default(),
            events: Vec::new(),
            not_converged_steps: 0,
            load_form: GuidewayLoadForm::Physical,
            modal_scheme: ModalIntegration::Exact,
            plant_step_s: 0.0,
            weight_n: f64::NAN,
        }
    }

    /// Keep only what `r` asks for from now on; history already kept of a dropped channel is
    /// freed.
    pub fn set_retention(&mut self, r: Retention) {
        let keep: Vec<bool> = match &r {
            Retention::All => vec![true; self.cols.count],
            Retention::LastRow => vec![false; self.cols.count],
            Retention::Channels(list) => {
                let mut k = vec![false; self.cols.count];
                for i in list.iter().filter_map(|c| self.cols.index(*c)) {
                    k[i] = true;
                }
                k
            }
        };
        for (i, (col, &kept)) in self.data.iter_mut().zip(&keep).enumerate() {
            if !kept {
                *col = Vec::new();
            } else if !self.keep[i] {
                // A channel kept from now on only: its column starts here (empty before).
                col.clear();
            }
        }
        self.any_kept = keep.iter().any(|k| *k);
        self.keep = keep;
    }

    /// The channels, in column order.
    pub fn channels(&self) -> &[Channel] {
        &self.channels
    }

    /// Column names, in column order (for CSV headers).
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// All columns, in the order of [`Recording::names`] (empty for channels not kept).
    pub fn columns(&self) -> &[Vec<f64>] {
        &self.data
    }

    /// One column by index.
    pub fn col(&self, i: usize) -> &[f64] {
        self.data.get(i).map(|v| v.as_slice()).unwrap_or(&[])
    }

    /// One channel's history (None when this layout has no such magnet/span or it is not kept).
    pub fn channel(&self, c: Channel) -> Option<&[f64]> {
        let i = self.cols.index(c)?;
        self.keep[i].then(|| self.data[i].as_slice())
    }

    /// One column by CSV name.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        let i = self.names.iter().position(|n| n == name)?;
        self.keep[i].then(|| self.data[i].as_slice())
    }

    /// The row pushed last (row 0 right after the plant is built), in column order.
    pub fn last_row(&self) -> &[f64] {
        &self.last
    }

    /// Number of recorded rows (ticks, including t = 0), kept in memory or not.
    pub fn len(&self) -> usize {
        self.rows
    }

    /// No rows yet.
    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }

    /// Append one row; `row` must have `cols.count` entries.
    pub(crate) fn push_row(&mut self, row: &[f64]) {
        self.peaks.update(&self.cols, row);
        self.last.copy_from_slice(row);
        if !self.any_kept {
            // `Retention::LastRow`: no history to append to
            self.rows += 1;
            return;
        }
        for ((c, v), &kept) in self.data.iter_mut().zip(row.iter()).zip(&self.keep) {
            if kept {
                c.push(*v);
            }
        }
        self.rows += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn online_metrics_and_retention() {
        let mut r = Recording::new(1, 1, 4);
        r.weight_n = 2.0;
        r.set_retention(Retention::Channels(vec![Channel::Gap(0)]));
        let c = r.cols.clone();
        for (i, g) in [0.02, 0.01, 0.03].iter().enumerate() {
            let mut row = vec![0.0; c.count];
            row[c.gap] = *g;
            row[c.lqr] = -(i as f64);
            r.push_row(&row);
        }
        let m = r.metrics();
        assert_eq!(
            (m.gap_min_m, m.gap_max_m, m.lqr_force_max_n),
            (0.01, 0.03, 2.0)
        );
        assert_eq!(m.g_max_over_f0, 1.0);
        assert_eq!(m.ticks, 2);
        assert_eq!(r.channel(Channel::Gap(0)), Some(&[0.02, 0.01, 0.03][..]));
        assert_eq!(r.channel(Channel::Time), None);
        assert_eq!(r.last_row()[c.gap], 0.03);
        assert_eq!(m.figures()[5], ("gap_min_m", 0.01));
    }
}
