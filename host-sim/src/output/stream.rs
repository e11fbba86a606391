//! Streaming a run to disk as it goes: the tick loop hands each row to a [`Streamer`] (a
//! [`TickSink`]), which batches rows into chunks and passes them through a bounded channel to a
//! writer thread; the thread appends them to `timeseries.csv` and `samples.mcap` (under their
//! temporary names) and feeds the bounded plot histories ([`PlotHistories`]). Chunks come back
//! through a second channel for reuse, so in steady state nothing is allocated per tick, and at
//! most [`QUEUE_BYTES`] of rows are queued: memory does not grow with the run. The queue is
//! deep enough that the simulation does not wait for the disk unless the writer falls that far
//! behind: a default 7.5 s run (7 500 rows) is simulated at the tick loop's own rate and its
//! files are finished after it (what [`Streamed::wait_s`] measures).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;
use std::time::Instant;

type Result<T, E = WriteError> = std::result::Result<T, E>;
use maglev_plant::{Columns, Recording};

use super::error::WriteError;
use super::float_text::Shortest;
use super::mcap_log::McapLog;
use super::outdir::OutDir;
use super::plots::MinMax;
use super::topics;
use crate::campaign::cpu::thread_cpu_s;
use crate::link::LinkStats;
use crate::live::params::ParamChange;
use crate::runner::{SinkError, TickRecord, TickSink};

/// Rows per chunk handed to the writer thread.
const CHUNK_ROWS: usize = 256;
/// Bytes of row values queued to the writer at most (the tick loop waits when the writer falls
/// this far behind): 64 MiB, about 70 000 rows of the default recording.
pub const QUEUE_BYTES: usize = 64 << 20;
/// Fewest chunks in flight, however wide a row.
const MIN_CHUNKS_IN_FLIGHT: usize = 8;

/// Chunks queued to the writer at most for rows of `width` values ([`QUEUE_BYTES`]).
fn chunks_in_flight(width: usize) -> usize {
    let chunk_bytes = width.max(1) * CHUNK_ROWS * std::mem::size_of::<f64>();
    (QUEUE_BYTES / chunk_bytes).max(MIN_CHUNKS_IN_FLIGHT)
}

/// The link-side columns of `timeseries.csv`, after the recording's channels.
pub const LINK_COLUMNS: &str = "cmd_tick,cmd_status,cmd_lqr_force_n,lateness_us,command_late";

/// A batch of rows (flat, `width` values each), the record of each row (None for row 0) and
/// the link's counters at every [`topics::LINK_EVERY_TICKS`]-th tick (`/link`).
struct Chunk {
    values: Vec<f64>,
    records: Vec<Option<TickRecord>>,
    links: Vec<(TickRecord, LinkStats)>,
    /// Live parameter changes (`/parameter_changes`): tick, name, old, new.
    changes: Vec<(u64, String, f64, f64)>,
}

impl Chunk {
    fn new(width: usize) -> Self {
        Self {
            values: Vec::with_capacity(width * CHUNK_ROWS),
            records: Vec::with_capacity(CHUNK_ROWS),
            links: Vec::with_capacity(CHUNK_ROWS / topics::LINK_EVERY_TICKS as usize + 1),
            changes: Vec::new(),
        }
    }
}

/// The decimated histories the PNG plots are drawn from (bounded: see [`MinMax`]).
#[derive(Clone, Debug, Default)]
pub struct PlotHistories {
    /// First and last time [s].
    pub t_span_s: (f64, f64),
    /// ü_v at the midpoint, then Eq. 31 at each magnet [m/s²].
    pub car_accel: Vec<MinMax>,
    /// Gap of each magnet [mm].
    pub gaps_mm: Vec<MinMax>,
    /// Mid-span deflection of each span [mm].
    pub mid_disp_mm: Vec<MinMax>,
    /// Tick lateness [µs] (realtime runs).
    pub lateness_us: Option<MinMax>,
    /// Rows seen.
    pub rows: u64,
}

impl PlotHistories {
    fn new(c: &Columns, realtime: bool) -> Self {
        Self {
            t_span_s: (f64::NAN, f64::NAN),
            car_accel: vec![MinMax::default(); 1 + c.magnets],
            gaps_mm: vec![MinMax::default(); c.magnets],
            mid_disp_mm: vec![MinMax::default(); c.spans],
            lateness_us: realtime.then(MinMax::default),
            rows: 0,
        }
    }

    fn push(&mut self, c: &Columns, row: &[f64], rec: Option<&TickRecord>, period_s: f64) {
        let t = row[c.t];
        if self.rows == 0 {
            self.t_span_s.0 = t;
        }
        self.t_span_s.1 = t;
        self.rows += 1;
        self.car_accel[0].push(t, row[c.u[2]]);
        for k in 0..c.magnets {
            self.car_accel[k + 1].push(t, row[c.accel_magnet + k]);
            self.gaps_mm[k].push(t, row[c.gap + k] * 1e3);
        }
        for j in 0..c.spans {
            self.mid_disp_mm[j].push(t, row[c.mid_disp + j] * 1e3);
        }
        if let (Some(l), Some(r)) = (self.lateness_us.as_mut(), rec) {
            l.push(r.sample.tick as f64 * period_s, r.lateness_ns as f64 / 1e3);
        }
    }
}

/// What the writer thread leaves: the complete temporary files and the plot histories.
pub struct Streamed {
    /// Rows written to the CSV (ticks + 1).
    pub rows: u64,
    /// `timeseries.csv` under its temporary name.
    pub timeseries_partial: PathBuf,
    /// `samples.mcap` under its temporary name.
    pub mcap_partial: PathBuf,
    /// For the plots.
    pub plots: PlotHistories,
    /// Where the writer thread's time went (what `run_path --end-to-end` reports).
    pub times: WriterTimes,
    /// Wall time [`Streamer::finish`] waited for the writer after the last row [s]: how much
    /// longer than the simulation the files took.
    pub wait_s: f64,
}

/// The writer thread's own accounting of a run.
#[derive(Clone, Copy, Debug, Default)]
pub struct WriterTimes {
    /// Thread CPU time of the writer [s]: formatting, compression, writes and syncs.
    pub cpu_s: f64,
    /// Wall time of the two `fsync`s (`timeseries.csv`, `samples.mcap`) [s].
    pub fsync_wall_s: f64,
    /// Thread CPU time spent in the final flushes and syncs (included in `cpu_s`) [s].
    pub finish_cpu_s: f64,
}

/// The [`TickSink`] that streams a run to disk (see the module doc).
pub struct Streamer {
    dir: OutDir,
    period_s: f64,
    realtime: bool,
    tx: Option<SyncSender<Chunk>>,
    free: Option<Receiver<Chunk>>,
    cur: Chunk,
    width: usize,
    handle: Option<JoinHandle<Result<Streamed>>>,
    /// The effective scenario as TOML, recorded in `samples.mcap` for `host-sim replay`.
    scenario_toml: Option<String>,
}

/// Everything the writer thread owns.
struct Writer {
    cols: Columns,
    csv: BufWriter<File>,
    mcap: McapLog<BufWriter<File>>,
    plots: PlotHistories,
    period_s: f64,
    line: String,
    /// The current row's values with their digits (printed into the CSV and `/plant`).
    digits: Vec<Shortest>,
}

impl Streamer {
    /// A streamer into `dir`; the files are created by [`Streamer::open`] (or when the run
    /// starts, [`TickSink::start`]).
    pub fn new(dir: &OutDir, period_s: f64, realtime: bool) -> Self {
        Self {
            dir: dir.clone(),
            period_s,
            realtime,
            tx: None,
            free: None,
            cur: Chunk::new(0),
            width: 0,
            handle: None,
            scenario_toml: None,
        }
    }

    /// Record `toml` (the run's effective scenario) in `samples.mcap` when it is opened.
    pub fn with_scenario(mut self, toml: String) -> Self {
        self.scenario_toml = Some(toml);
        self
    }

    /// Create the temporary `timeseries.csv` (header written) and `samples.mcap` and start the
    /// writer thread. `names` are the recording's column names.
    pub fn open(&mut self, cols: &Columns, names: &[String]) -> Result<()> {
        let (csv_file, csv_partial) = self.dir.create_partial("timeseries.csv")?;
        let (mcap_file, mcap_partial) = self.dir.create_partial("samples.mcap")?;
        let mut csv = BufWriter::with_capacity(1 << 20, csv_file);
        let header = format!("{},{LINK_COLUMNS}\n", names.join(","));
        csv.write_all(header.as_bytes())
            .map_err(|e| WriteError::io("cannot write", &csv_partial, e))?;
        let mut mcap = McapLog::new(BufWriter::with_capacity(1 << 20, mcap_file), self.period_s)?;
        mcap.add_plant(names)?;
        if let Some(t) = &self.scenario_toml {
            mcap.add_scenario(t)?;
        }
        let width = cols.count;
        let mut w = Writer {
            cols: cols.clone(),
            csv,
            mcap,
            plots: PlotHistories::new(cols, self.realtime),
            period_s: self.period_s,
            line: String::with_capacity(32 * width),
            digits: Vec::with_capacity(width),
        };
        let in_flight = chunks_in_flight(width);
        let (tx, rx) = sync_channel::<Chunk>(in_flight);
        let (free_tx, free) = sync_channel::<Chunk>(in_flight + 2);
        let handle = std::thread::Builder::new()
            .name("output-writer".into())
            .spawn(move || -> Result<Streamed> {
                let cpu0 = thread_cpu_s();
                for mut chunk in rx {
                    w.write_chunk(&chunk)?;
                    chunk.values.clear();
                    chunk.records.clear();
                    chunk.links.clear();
                    chunk.changes.clear();
                    let _ = free_tx.try_send(chunk);
                }
                let mut done = w.finish(csv_partial, mcap_partial)?;
                done.times.cpu_s = thread_cpu_s() - cpu0;
                Ok(done)
            })
            .map_err(|source| WriteError::Named {
                action: "cannot start the output writer thread",
                source,
            })?;
        self.tx = Some(tx);
        self.free = Some(free);
        self.cur = Chunk::new(width);
        self.width = width;
        self.handle = Some(handle);
        Ok(())
    }

    /// Queue one row (`record`: the tick that ended at it; None for row 0).
    pub fn push_row(&mut self, row: &[f64], record: Option<&TickRecord>) -> Result<(), SinkError> {
        self.push(row, record)
    }

    fn push(&mut self, row: &[f64], record: Option<&TickRecord>) -> Result<(), SinkError> {
        self.cur
            .values
            .extend_from_slice(&row[..self.width.min(row.len())]);
        self.cur.records.push(record.copied());
        if self.cur.records.len() >= CHUNK_ROWS {
            self.send()?;
        }
        Ok(())
    }

    fn send(&mut self) -> Result<(), SinkError> {
        let next = self
            .free
            .as_ref()
            .and_then(|f| f.try_recv().ok())
            .unwrap_or_else(|| Chunk::new(self.width));
        let full = std::mem::replace(&mut self.cur, next);
        self.tx
            .as_ref()
            .ok_or(SinkError::WriterStopped)?
            .send(full)
            .map_err(|_| SinkError::WriterStopped)
    }

    /// Hand over the last rows, wait for the writer and return the complete temporary files.
    pub fn finish(mut self) -> Result<Streamed> {
        let waited = Instant::now();
        let sent = if self.cur.records.is_empty() {
            Ok(())
        } else {
            self.send()
        };
        drop(self.tx.take());
        let handle = self.handle.take().ok_or(WriteError::NeverOpened)?;
        let mut done = handle.join().map_err(|_| WriteError::WriterPanicked)??;
        sent.map_err(|_| WriteError::WriterStopped)?;
        done.wait_s = waited.elapsed().as_secs_f64();
        Ok(done)
    }
}

impl TickSink for Streamer {
    fn start(&mut self, recording: &Recording) -> Result<(), SinkError> {
        self.open(&recording.cols, recording.names())
            .map_err(SinkError::Open)?;
        self.push(recording.last_row(), None)
    }
    fn tick(&mut self, row: &[f64], record: &TickRecord) -> Result<(), SinkError> {
        self.push(row, Some(record))
    }
    fn link_stats_every(&self) -> u64 {
        topics::LINK_EVERY_TICKS
    }
    fn link_stats(&mut self, record: &TickRecord, stats: &LinkStats) -> Result<(), SinkError> {
        // Pushed after the tick's row, so it belongs to the current chunk (or the next one).
        self.cur.links.push((*record, *stats));
        Ok(())
    }
    fn parameter_change(&mut self, tick: u64, c: &ParamChange) -> Result<(), SinkError> {
        self.cur.changes.push((tick, c.name.clone(), c.old, c.new));
        Ok(())
    }
}

impl Writer {
    fn write_chunk(&mut self, chunk: &Chunk) -> Result<()> {
        let width = self.cols.count;
        for (row, rec) in chunk.values.chunks_exact(width).zip(&chunk.records) {
            self.digits.clear();
            self.digits.extend(row.iter().map(|v| Shortest::of(*v)));
            self.csv_line(rec.as_ref());
            self.csv
                .write_all(self.line.as_bytes())
                .map_err(|source| WriteError::Named {
                    action: "cannot write timeseries.csv",
                    source,
                })?;
            if let Some(r) = rec {
                self.mcap.push(r)?;
            }
            self.mcap
                .push_plant_digits(row[self.cols.t], self.digits.iter().copied())?;
            self.plots
                .push(&self.cols, row, rec.as_ref(), self.period_s);
        }
        for (rec, stats) in &chunk.links {
            self.mcap.push_link(rec, stats)?;
        }
        for (tick, name, old, new) in &chunk.changes {
            self.mcap.push_parameter_change(*tick, name, *old, *new)?;
        }
        Ok(())
    }

    /// One CSV line: every recording column (Rust's shortest round-trip form), then the
    /// command of the step that ended at this row (empty cells for row 0).
    fn csv_line(&mut self, rec: Option<&TickRecord>) {
        use std::fmt::Write as _;
        self.line.clear();
        for (j, v) in self.digits.iter().enumerate() {
            if j > 0 {
                self.line.push(',');
            }
            push_f64(&mut self.line, v);
        }
        match rec {
            Some(t) => {
                let _ = write!(
                    self.line,
                    ",{},{},{},{},{}",
                    t.command.tick,
                    t.command.status,
                    t.command.lqr_force_n,
                    t.lateness_ns as f64 / 1000.0,
                    u8::from(t.command_late)
                );
            }
            None => self.line.push_str(",,,,,"),
        }
        self.line.push('\n');
    }

    fn finish(self, csv_partial: PathBuf, mcap_partial: PathBuf) -> Result<Streamed> {
        let cpu0 = thread_cpu_s();
        let csv = self
            .csv
            .into_inner()
            .map_err(|e| named("cannot write timeseries.csv", e.into_error()))?;
        let t0 = Instant::now();
        csv.sync_all()
            .map_err(|e| named("cannot sync timeseries.csv", e))?;
        let mut fsync_wall_s = t0.elapsed().as_secs_f64();
        let mut mcap = self.mcap.finish()?;
        mcap.flush()
            .map_err(|e| named("cannot write samples.mcap", e))?;
        let mcap = mcap
            .into_inner()
            .map_err(|e| named("cannot write samples.mcap", e.into_error()))?;
        let t1 = Instant::now();
        mcap.sync_all()
            .map_err(|e| named("cannot sync samples.mcap", e))?;
        fsync_wall_s += t1.elapsed().as_secs_f64();
        Ok(Streamed {
            rows: self.plots.rows,
            timeseries_partial: csv_partial,
            mcap_partial,
            plots: self.plots,
            times: WriterTimes {
                cpu_s: f64::NAN,
                fsync_wall_s,
                finish_cpu_s: thread_cpu_s() - cpu0,
            },
            wait_s: 0.0,
        })
    }
}

/// The error of `action` on an output named in it.
fn named(action: &'static str, source: std::io::Error) -> WriteError {
    WriteError::Named { action, source }
}

/// A float in Rust's shortest round-trip form (exponent form for tiny and huge values), so
/// equal files mean bit-identical runs.
fn push_f64(s: &mut String, d: &Shortest) {
    let v = d.value();
    if v.is_finite() {
        let a = v.abs();
        if a == 0.0 || (1e-4..1e15).contains(&a) {
            d.push_display(s);
        } else {
            d.push_exp(s);
        }
    } else {
        s.push_str("nan");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_queue_holds_a_default_run_within_its_byte_budget() {
        // The default recording is 112 plant columns; any width stays within QUEUE_BYTES
        // (apart from the floor of MIN_CHUNKS_IN_FLIGHT chunks for very wide rows).
        for width in [1, 112, 118, 500] {
            let chunks = chunks_in_flight(width);
            let bytes = chunks * CHUNK_ROWS * width * std::mem::size_of::<f64>();
            assert!(bytes <= QUEUE_BYTES, "width {width}: {bytes} B queued");
            assert!(chunks >= MIN_CHUNKS_IN_FLIGHT);
        }
        // A 7.5 s run at 1 kHz (7 501 rows) fits, so its simulation never waits for the disk.
        assert!(chunks_in_flight(118) * CHUNK_ROWS >= 7_501);
        // Absurdly wide rows still get the floor.
        assert_eq!(chunks_in_flight(1 << 20), MIN_CHUNKS_IN_FLIGHT);
    }
}
