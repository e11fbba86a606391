//! The controller process `maglev-ctl`: the firmware `Controller` behind a transport, and its
//! one lifecycle ([`process`]: argv, hand-over, spawn, ready, stop, reap) used by every link.
pub mod can;
pub mod iceoryx;
pub mod process;
