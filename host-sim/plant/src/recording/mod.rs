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

use std::sync::OnceLock;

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

/// Rows gathered in a block before they are moved into the columns (issue 16: a row is
/// stored into a fixed block, L1-resident — 32 rows of 112 columns are 28 KiB — instead of one
/// `Vec::push` per column into 112 vectors a page or more apart; a full block is appended to
/// the columns by one copy per column).
const BLOCK_ROWS: usize = 32;

/// Everything recorded per tick, one `Vec<f64>` per kept column, plus the events. Row i is the
/// state at t = i · control period.
///
/// The history is filled a block at a time: each row goes into a block of [`BLOCK_ROWS`] rows
/// (one fixed array per kept column), which is appended to the columns when it is full and when
/// the run ends ([`Recording::settle`]). A read while rows are pending sees them too (the columns with the
/// pending rows appended, built once on that read, dropped by the next push).
#[derive(Clone, Debug)]
pub struct Recording {
    /// Column indices.
    pub cols: Columns,
    channels: Vec<Channel>,
    names: Vec<String>,
    keep: Vec<bool>,
    /// The kept columns' indices, ascending (a pending row's layout).
    kept: Vec<usize>,
    /// Settled history: every row up to the pending block, one vector per column (empty for a
    /// column not kept).
    data: Vec<Vec<f64>>,
    /// The pending block: row r of kept column `kept[s]` at `pending[s][r]`.
    pending: Vec<[f64; BLOCK_ROWS]>,
    /// Rows in the pending block.
    pending_rows: usize,
    /// `data` with the pending rows appended, built by the first read while rows are pending.
    view: OnceLock<Vec<Vec<f64>>>,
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
            kept: (0..cols.count).collect(),
            pending: vec![[0.0; BLOCK_ROWS]; cols.count],
            pending_rows: 0,
            view: OnceLock::new(),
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
        self.settle();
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
        self.kept = (0..keep.len()).filter(|&i| keep[i]).collect();
        self.pending.resize(self.kept.len(), [0.0; BLOCK_ROWS]);
        self.keep = keep;
        self.view = OnceLock::new();
    }

    /// Move the pending rows into the columns (done when a block is full, by
    /// [`crate::Plant::advance`] when the run ends, and before a retention change). Reads do
    /// not need it; after it they borrow the columns without a copy.
    pub fn settle(&mut self) {
        let n = self.pending_rows;
        if n == 0 {
            return;
        }
        for (block, &c) in self.pending.iter().zip(&self.kept) {
            self.data[c].extend_from_slice(&block[..n]);
        }
        self.pending_rows = 0;
        self.view = OnceLock::new();
    }

    /// The whole kept history, one vector per column (pending rows included).
    fn history(&self) -> &[Vec<f64>] {
        let n = self.pending_rows;
        if n == 0 {
            return &self.data;
        }
        self.view.get_or_init(|| {
            let mut cols = self.data.clone();
            for (block, &c) in self.pending.iter().zip(&self.kept) {
                cols[c].extend_from_slice(&block[..n]);
            }
            cols
        })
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
        self.history()
    }

    /// One column by index.
    pub fn col(&self, i: usize) -> &[f64] {
        self.history().get(i).map(|v| v.as_slice()).unwrap_or(&[])
    }

    /// One channel's history (None when this layout has no such magnet/span or it is not kept).
    pub fn channel(&self, c: Channel) -> Option<&[f64]> {
        let i = self.cols.index(c)?;
        self.keep[i].then(|| self.history()[i].as_slice())
    }

    /// One column by CSV name.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        let i = self.names.iter().position(|n| n == name)?;
        self.keep[i].then(|| self.history()[i].as_slice())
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

    /// Append one row; `row` must have `cols.count` entries, and its spans from `spans_live`
    /// on mid-span values of 0 (spans never loaded).
    pub(crate) fn push_row(&mut self, row: &[f64], spans_live: usize) {
        self.peaks.update(&self.cols, row, spans_live);
        self.last.copy_from_slice(row);
        self.rows += 1;
        if self.kept.is_empty() {
            // `Retention::LastRow`: no history to append to
            return;
        }
        if self.view.get().is_some() {
            self.view = OnceLock::new();
        }
        // the pending block is never full here (settled below as it fills): r = pending_rows
        let r = self.pending_rows.min(BLOCK_ROWS - 1);
        if self.kept.len() == row.len() {
            for (block, v) in self.pending.iter_mut().zip(row) {
                block[r] = *v;
            }
        } else {
            for (block, &c) in self.pending.iter_mut().zip(&self.kept) {
                block[r] = row.get(c).copied().unwrap_or(f64::NAN);
            }
        }
        self.pending_rows = r + 1;
        if self.pending_rows == BLOCK_ROWS {
            self.settle();
        }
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
            r.push_row(&row, c.spans);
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

    /// The block-filled history against a plain one: reads between blocks (pending rows seen),
    /// at block edges, after `settle`, and across retention changes mid-run.
    #[test]
    fn block_history_reads_as_the_rows_pushed() {
        let mut r = Recording::new(2, 3, 8);
        let c = r.cols.clone();
        let value = |i: usize, col: usize| (i * 1000 + col) as f64 + 0.5;
        let mut plain: Vec<Vec<f64>> = vec![Vec::new(); c.count];
        for i in 0..(3 * BLOCK_ROWS + 5) {
            let row: Vec<f64> = (0..c.count).map(|col| value(i, col)).collect();
            r.push_row(&row, c.spans);
            for (p, v) in plain.iter_mut().zip(&row) {
                p.push(*v);
            }
            if i % 7 == 0 || i % BLOCK_ROWS == BLOCK_ROWS - 1 {
                assert_eq!(r.columns(), &plain[..], "row {i}");
                assert_eq!(r.col(c.gap + 1), &plain[c.gap + 1][..]);
            }
        }
        r.settle();
        assert_eq!(r.columns(), &plain[..]);
        // keep the gaps only from here on: their history stays, the rest is dropped
        r.set_retention(Retention::Channels(vec![Channel::Gap(0), Channel::Gap(1)]));
        for i in 0..(BLOCK_ROWS + 3) {
            let row: Vec<f64> = (0..c.count).map(|col| value(1000 + i, col)).collect();
            r.push_row(&row, c.spans);
            for k in 0..2 {
                plain[c.gap + k].push(row[c.gap + k]);
            }
        }
        assert_eq!(r.channel(Channel::Gap(0)), Some(&plain[c.gap][..]));
        assert_eq!(r.channel(Channel::Gap(1)), Some(&plain[c.gap + 1][..]));
        assert_eq!(r.channel(Channel::Time), None);
        assert!(r.col(c.t).is_empty());
        // everything again: the time column starts empty here
        r.set_retention(Retention::All);
        let row: Vec<f64> = (0..c.count).map(|col| value(5000, col)).collect();
        r.push_row(&row, c.spans);
        assert_eq!(r.col(c.t), &[row[c.t]][..]);
        assert_eq!(r.col(c.gap).len(), plain[c.gap].len() + 1);
        assert_eq!(r.last_row(), &row[..]);
    }
}
