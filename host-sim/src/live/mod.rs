//! `host-sim run --live [ADDR]`: the run streamed over the Foxglove WebSocket protocol with the
//! official `foxglove` SDK, so Foxglove (or any client of the protocol) can watch it as it goes.
//!
//! - `server`: the WebSocket server on its own context, one channel per
//!   [`crate::output::topics`] entry (the same topics, schemas and payloads as `samples.mcap`),
//!   the Time capability announcing simulated time (throttled to ~20 Hz of wall time).
//! - `sink`: a [`crate::runner::TickSink`] in front of the run's own sink; every
//!   `decimation`-th tick, and only while a client is subscribed, it hands a copy of the tick to
//!   a publisher thread through a bounded queue. A full queue drops the tick and counts it; the
//!   tick loop never waits for a client ([`LiveStats`] in `summary.json`).
//! - `params`: `--live-params`, the controller's gains and limits through the Parameters
//!   capability, validated like `--set`, applied at a tick boundary over the run's link.

pub mod params;
mod server;
mod sink;

use std::time::Duration;

pub use server::LiveServer;
pub use sink::LiveSink;

/// Default address of `--live`.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// How a run is streamed live.
#[derive(Clone, Debug)]
pub struct LiveOptions {
    /// Host to bind, e.g. `127.0.0.1`.
    pub host: String,
    /// Port to bind (0: any free port; the chosen one is printed).
    pub port: u16,
    /// Publish every n-th tick (1 = every tick, 10 = 100 Hz at a 1 ms period).
    pub decimation: u32,
    /// Before the first tick, wait up to this long for a client to subscribe to a channel.
    pub wait_client: Option<Duration>,
}

/// Errors of the live stream.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// `--live ADDR` is not `HOST:PORT`.
    #[error("--live `{0}`: expected HOST:PORT, e.g. {DEFAULT_ADDR}")]
    Address(String),
    /// `--live-decimation 0`.
    #[error("--live-decimation must be at least 1")]
    Decimation,
    /// The SDK refused to start the server or to declare a channel.
    #[error("live server on {addr}: {source}")]
    Server {
        /// Address it was to listen on.
        addr: String,
        /// The SDK's error.
        source: foxglove::FoxgloveError,
    },
    /// `--live-wait-client` ran out.
    #[error("--live-wait-client: no client subscribed within {0:?}")]
    NoClient(Duration),
    /// The publisher thread could not be started or panicked.
    #[error("live publisher thread: {0}")]
    Thread(String),
}

impl LiveOptions {
    /// Parse `HOST:PORT` and check the decimation.
    pub fn new(
        addr: &str,
        decimation: u32,
        wait_client: Option<Duration>,
    ) -> Result<Self, LiveError> {
        let (host, port) = addr
            .rsplit_once(':')
            .and_then(|(h, p)| Some((h, p.parse::<u16>().ok()?)))
            .filter(|(h, _)| !h.is_empty())
            .ok_or_else(|| LiveError::Address(addr.to_string()))?;
        if decimation == 0 {
            return Err(LiveError::Decimation);
        }
        Ok(Self {
            host: host.to_string(),
            port,
            decimation,
            wait_client,
        })
    }
}

/// What the live stream did during a run (`summary.json` → `live`).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct LiveStats {
    /// Where the server listened (`HOST:PORT`, the port actually bound).
    pub addr: String,
    /// Every n-th tick was offered.
    pub decimation: u32,
    /// Ticks handed to the publisher (while a client was subscribed).
    pub ticks_published: u64,
    /// Ticks dropped because the publisher's queue was full (a slow client or machine).
    pub ticks_dropped: u64,
    /// Time announcements sent (Time capability).
    pub time_broadcasts: u64,
    /// Most clients connected at once, as seen by the publisher.
    pub max_clients: u64,
    /// The server's connections closed within `server::STOP_WAIT` at the end (false: a slow
    /// client was still draining and was cut off with the process).
    pub stopped_cleanly: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_and_decimation_are_checked() {
        let o = LiveOptions::new("127.0.0.1:8765", 10, None).unwrap();
        assert_eq!((o.host.as_str(), o.port), ("127.0.0.1", 8765));
        assert!(matches!(
            LiveOptions::new("8765", 1, None),
            Err(LiveError::Address(_))
        ));
        assert!(matches!(
            LiveOptions::new(":8765", 1, None),
            Err(LiveError::Address(_))
        ));
        assert!(matches!(
            LiveOptions::new("h:99999", 1, None),
            Err(LiveError::Address(_))
        ));
        assert!(matches!(
            LiveOptions::new("h:1", 0, None),
            Err(LiveError::Decimation)
        ));
    }
}
