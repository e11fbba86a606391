//! The live [`TickSink`]: in front of the run's own sink, it offers every `decimation`-th tick
//! (and every `/link` update) to a publisher thread while a client is subscribed. The tick loop
//! only copies the row into a pooled buffer and `try_send`s it: when the pool or the queue is
//! empty/full the tick is dropped and counted, never waited for. With no client the cost is
//! the SDK's `has_sinks` check on the offered ticks.

use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use maglev_plant::Recording;

use super::params::ParamChange;
use super::{LiveError, LiveOptions, LiveServer, LiveStats};
use crate::link::LinkStats;
use crate::output::topics;
use crate::runner::{SinkError, TickRecord, TickSink};

/// Messages queued to the publisher at most (also the number of pooled row buffers).
const QUEUE: usize = 256;
/// Least wall time between two time announcements (~20 Hz; the SDK disconnects a client
/// whose control queue overflows).
const TIME_EVERY: Duration = Duration::from_millis(50);

enum Msg {
    Tick { rec: TickRecord, row: Vec<f64> },
    Link { rec: TickRecord, stats: LinkStats },
    Param { tick: u64, change: ParamChange },
}

/// What the publisher thread counted.
struct Published {
    time_broadcasts: u64,
    max_clients: u64,
}

/// See the module doc.
pub struct LiveSink<'a> {
    inner: &'a mut dyn TickSink,
    decimation: u32,
    period_s: f64,
    /// The server before the run starts (then it moves behind `server`).
    pending: Option<LiveServer>,
    server: Option<Arc<LiveServer>>,
    tx: Option<SyncSender<Msg>>,
    free: Option<Receiver<Vec<f64>>>,
    /// A buffer whose message was dropped, reused first.
    spare: Option<Vec<f64>>,
    thread: Option<JoinHandle<Published>>,
    stats: LiveStats,
}

impl<'a> LiveSink<'a> {
    /// Stream through `server`, passing every tick on to `inner`.
    pub fn new(
        inner: &'a mut dyn TickSink,
        server: LiveServer,
        o: &LiveOptions,
        period_s: f64,
    ) -> Self {
        let stats = LiveStats {
            addr: server.addr().to_string(),
            decimation: o.decimation,
            ..LiveStats::default()
        };
        Self {
            inner,
            decimation: o.decimation,
            period_s,
            pending: Some(server),
            server: None,
            tx: None,
            free: None,
            spare: None,
            thread: None,
            stats,
        }
    }

    /// Declare `/plant` and start the publisher thread.
    fn open(&mut self, names: &[String], width: usize) -> Result<(), LiveError> {
        let Some(mut server) = self.pending.take() else {
            return Ok(());
        };
        server.add_plant(names)?;
        let server = Arc::new(server);
        let (tx, rx) = sync_channel::<Msg>(QUEUE);
        let (free_tx, free) = sync_channel::<Vec<f64>>(QUEUE);
        for _ in 0..QUEUE {
            let _ = free_tx.try_send(Vec::with_capacity(width));
        }
        let s = server.clone();
        let names = names.to_vec();
        let period_s = self.period_s;
        let thread = std::thread::Builder::new()
            .name("live-publisher".into())
            .spawn(move || publish(&s, &names, period_s, &rx, &free_tx))
            .map_err(|e| LiveError::Thread(e.to_string()))?;
        self.server = Some(server);
        self.tx = Some(tx);
        self.free = Some(free);
        self.thread = Some(thread);
        Ok(())
    }

    fn subscribed(&self) -> bool {
        self.server.as_ref().is_some_and(|s| s.any_subscriber())
    }

    fn send(&mut self, msg: Msg) {
        let Some(tx) = &self.tx else { return };
        match tx.try_send(msg) {
            Ok(()) => self.stats.ticks_published += 1,
            Err(TrySendError::Full(m) | TrySendError::Disconnected(m)) => {
                self.stats.ticks_dropped += 1;
                if let Msg::Tick { row, .. } = m {
                    self.spare = Some(row);
                }
            }
        }
    }

    fn offer_tick(&mut self, row: &[f64], rec: &TickRecord) {
        if !self.subscribed() {
            return;
        }
        let buf = self
            .spare
            .take()
            .or_else(|| self.free.as_ref().and_then(|f| f.try_recv().ok()));
        let Some(mut buf) = buf else {
            self.stats.ticks_dropped += 1;
            return;
        };
        buf.clear();
        buf.extend_from_slice(row);
        self.send(Msg::Tick {
            rec: *rec,
            row: buf,
        });
    }

    /// End the stream: wait for the publisher, stop the server, return what it did.
    pub fn finish(mut self) -> Result<LiveStats, LiveError> {
        drop(self.tx.take());
        if let Some(t) = self.thread.take() {
            let p = t.join().map_err(|_| LiveError::Thread("panicked".into()))?;
            self.stats.time_broadcasts = p.time_broadcasts;
            self.stats.max_clients = p.max_clients;
        }
        let server = match self.server.take() {
            Some(s) => Arc::into_inner(s),
            None => self.pending.take(),
        };
        if let Some(s) = server {
            self.stats.stopped_cleanly = s.stop();
        }
        Ok(self.stats)
    }
}

impl TickSink for LiveSink<'_> {
    fn start(&mut self, recording: &Recording) -> Result<(), SinkError> {
        self.inner.start(recording)?;
        self.open(recording.names(), recording.cols.count)
            .map_err(|e| SinkError::Other(Box::new(e)))
    }

    fn tick(&mut self, row: &[f64], record: &TickRecord) -> Result<(), SinkError> {
        self.inner.tick(row, record)?;
        if record.sample.tick.is_multiple_of(self.decimation) {
            self.offer_tick(row, record);
        }
        Ok(())
    }

    fn link_stats_every(&self) -> u64 {
        topics::LINK_EVERY_TICKS
    }

    fn parameter_change(&mut self, tick: u64, change: &ParamChange) -> Result<(), SinkError> {
        self.inner.parameter_change(tick, change)?;
        // Rare and small: sent whenever a client is connected, dropped (and counted) only when
        // the queue is full.
        self.send(Msg::Param {
            tick,
            change: change.clone(),
        });
        Ok(())
    }

    fn link_stats(&mut self, record: &TickRecord, stats: &LinkStats) -> Result<(), SinkError> {
        self.inner.link_stats(record, stats)?;
        if self.subscribed() {
            self.send(Msg::Link {
                rec: *record,
                stats: *stats,
            });
        }
        Ok(())
    }
}

/// The publisher thread: encode each queued tick once per subscribed channel, log it stamped
/// with simulated time, return the row buffer, announce the time at most every [`TIME_EVERY`].
fn publish(
    s: &LiveServer,
    names: &[String],
    period_s: f64,
    rx: &Receiver<Msg>,
    free: &SyncSender<Vec<f64>>,
) -> Published {
    let mut out = Published {
        time_broadcasts: 0,
        max_clients: 0,
    };
    let mut buf = Vec::with_capacity(4096);
    let mut text = String::with_capacity(4096);
    let mut last_time: Option<Instant> = None;
    for msg in rx {
        let tick = match &msg {
            Msg::Tick { rec, .. } | Msg::Link { rec, .. } => u64::from(rec.sample.tick),
            Msg::Param { tick, .. } => *tick,
        };
        let t_ns = topics::tick_time_ns(tick as u32, period_s);
        match msg {
            Msg::Tick { rec, row } => {
                for (ch, v) in s.tick.iter().zip(topics::tick_messages(&rec)) {
                    if ch.has_sinks() {
                        buf.clear();
                        if serde_json::to_writer(&mut buf, &v).is_ok() {
                            LiveServer::log(ch, t_ns, &buf);
                        }
                    }
                }
                if let Some(ch) = s.plant.as_ref().filter(|c| c.has_sinks()) {
                    topics::plant_json(names, &row, &mut text);
                    LiveServer::log(ch, t_ns, text.as_bytes());
                }
                let _ = free.try_send(row);
            }
            Msg::Link { rec, stats } => {
                if let Ok(b) = serde_json::to_vec(&topics::link_json(&rec, &stats)) {
                    LiveServer::log(&s.link, t_ns, &b);
                }
            }
            Msg::Param { tick, change: c } => {
                let v = topics::parameter_change_json(tick, &c.name, c.old, c.new);
                if let Ok(b) = serde_json::to_vec(&v) {
                    LiveServer::log(&s.changes, t_ns, &b);
                }
            }
        }
        if last_time.is_none_or(|t| t.elapsed() >= TIME_EVERY) {
            s.broadcast_time(t_ns);
            out.time_broadcasts += 1;
            out.max_clients = out.max_clients.max(s.clients() as u64);
            last_time = Some(Instant::now());
        }
    }
    out
}
