//! # maglev-host-sim
//!
//! The host side of the HIL: scenario loading, the 1 kHz runner (lockstep or realtime), the links
//! that carry samples to a controller (in-process, iceoryx2, SocketCAN, CAN loopback), and the
//! outputs (summary, time series, plots, CAN logs). The physics lives in `maglev-plant` and
//! `maglev-wind`; the control law in `maglev-firmware`.
#![deny(missing_docs)]

pub mod amplifier;
pub mod analysis;
pub mod batch;
pub mod bound;
pub mod campaign;
pub mod canlog;
pub mod commands;
pub mod ctl;
pub mod dbc;
pub mod design;
pub mod fault_matrix;
pub mod faults;
pub mod figures;
pub mod link;
pub mod live;
pub mod output;
pub mod progress;
pub mod replay;
pub mod report;
pub mod runner;
pub mod scenario;
pub mod studies;

/// `e` and its causes on one line, `outer: cause: …` (as `anyhow`'s `{:#}`): how a typed
/// error with sources is written into a report cell or a CSV row.
pub fn error_chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        s.push_str(": ");
        s.push_str(&c.to_string());
        cause = c.source();
    }
    s
}
