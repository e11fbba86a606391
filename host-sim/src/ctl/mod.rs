//! The controller process `maglev-ctl`: the firmware `Controller` behind a transport.
pub mod can;
pub mod iceoryx;
