//! The Foxglove WebSocket server of a live run and its channels, declared from
//! [`crate::output::topics`] (the same topics and schemas as `samples.mcap`).

use std::sync::Arc;

use foxglove::websocket::Capability;
use foxglove::{
    Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle,
};

use super::params::Tuner;
use super::{LiveError, LiveOptions};
use crate::output::topics::{self, Topic};

/// Longest wait for the server's connections to close when a run ends.
pub const STOP_WAIT: std::time::Duration = std::time::Duration::from_secs(2);

/// A running server with the per-tick channels, `/link` and (once known) `/plant`.
pub struct LiveServer {
    handle: Arc<WebSocketServerHandle>,
    ctx: Arc<Context>,
    /// The channels of [`topics::TICK_TOPICS`], in that order.
    pub(super) tick: Vec<Arc<RawChannel>>,
    /// `/link`.
    pub(super) link: Arc<RawChannel>,
    /// `/parameter_changes`.
    pub(super) changes: Arc<RawChannel>,
    /// `/plant` (declared by [`Self::add_plant`] when the recording's columns are known).
    pub(super) plant: Option<Arc<RawChannel>>,
    addr: String,
}

fn channel(ctx: &Arc<Context>, t: &Topic, addr: &str) -> Result<Arc<RawChannel>, LiveError> {
    ctx.channel_builder(t.topic)
        .message_encoding("json")
        .schema(Schema::new(
            t.schema_name,
            "jsonschema",
            t.schema.as_bytes(),
        ))
        .build_raw()
        .map_err(|source| LiveError::Server {
            addr: addr.to_string(),
            source,
        })
}

impl LiveServer {
    /// Bind and start the server (its own threads) and declare the channels; with a `tuner`,
    /// also the Parameters capability (`--live-params`).
    pub fn start(o: &LiveOptions, tuner: Option<Arc<Tuner>>) -> Result<Self, LiveError> {
        let addr = format!("{}:{}", o.host, o.port);
        let ctx = Context::new();
        let tick = topics::TICK_TOPICS
            .iter()
            .map(|t| channel(&ctx, t, &addr))
            .collect::<Result<Vec<_>, _>>()?;
        let link = channel(&ctx, &topics::LINK, &addr)?;
        let changes = channel(&ctx, &topics::PARAMETER_CHANGES, &addr)?;
        let mut server = WebSocketServer::new()
            .name("maglev host-sim")
            .context(&ctx)
            .bind(o.host.clone(), o.port)
            .capabilities([Capability::Time]);
        if let Some(t) = &tuner {
            server = server
                .capabilities([Capability::Time, Capability::Parameters])
                .parameter_handler(t.clone());
        }
        let handle = Arc::new(
            server
                .start_blocking()
                .map_err(|source| LiveError::Server {
                    addr: addr.clone(),
                    source,
                })?,
        );
        if let Some(t) = &tuner {
            t.attach(Arc::downgrade(&handle));
        }
        let addr = format!("{}:{}", o.host, handle.port());
        Ok(Self {
            handle,
            ctx,
            tick,
            link,
            changes,
            plant: None,
            addr,
        })
    }

    /// `HOST:PORT` with the port actually bound.
    pub fn addr(&self) -> &str {
        &self.addr
    }

    /// Declare `/plant` for a recording with these column names.
    pub fn add_plant(&mut self, names: &[String]) -> Result<(), LiveError> {
        let schema = topics::plant_schema(names);
        let ch = self
            .ctx
            .channel_builder(topics::PLANT_TOPIC)
            .message_encoding("json")
            .schema(Schema::new(
                topics::PLANT_SCHEMA_NAME,
                "jsonschema",
                schema.into_bytes(),
            ))
            .build_raw()
            .map_err(|source| LiveError::Server {
                addr: self.addr.clone(),
                source,
            })?;
        self.plant = Some(ch);
        Ok(())
    }

    /// Some client is subscribed to some channel (the SDK's `has_sinks`, ~16 ns a channel).
    pub fn any_subscriber(&self) -> bool {
        self.tick.iter().any(|c| c.has_sinks())
            || self.link.has_sinks()
            || self.changes.has_sinks()
            || self.plant.as_ref().is_some_and(|c| c.has_sinks())
    }

    /// Wait (polling every 10 ms) until a client subscribed to some channel, up to `limit`.
    pub fn wait_for_subscriber(&self, limit: std::time::Duration) -> Result<(), LiveError> {
        let start = std::time::Instant::now();
        while !self.any_subscriber() {
            if start.elapsed() >= limit {
                return Err(LiveError::NoClient(limit));
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        }
        Ok(())
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.handle.client_count()
    }

    /// Announce the simulated time [ns] (Time capability).
    pub fn broadcast_time(&self, t_ns: u64) {
        self.handle.broadcast_time(t_ns);
    }

    /// Log an encoded message on `ch` stamped with the simulated time `t_ns`.
    pub fn log(ch: &RawChannel, t_ns: u64, msg: &[u8]) {
        ch.log_with_meta(
            msg,
            PartialMetadata {
                log_time: Some(t_ns),
            },
        );
    }

    /// Stop the server and wait until its connections are closed, at most [`STOP_WAIT`] (a
    /// slow client still draining its backlog does not hold the process; its connection ends
    /// with the process). Returns whether the shutdown completed in time.
    pub fn stop(self) -> bool {
        let Some(h) = Arc::into_inner(self.handle) else {
            return true;
        };
        let shutdown = h.stop();
        let (tx, rx) = std::sync::mpsc::channel();
        let waiter = std::thread::Builder::new()
            .name("live-shutdown".into())
            .spawn(move || {
                shutdown.wait_blocking();
                let _ = tx.send(());
            });
        waiter.is_ok() && rx.recv_timeout(STOP_WAIT).is_ok()
    }
}
