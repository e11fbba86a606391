//! The subcommands of `host-sim`; each module has its `Args` (clap) and `execute`.
pub mod bound;
pub mod campaign;
pub mod dbc;
pub mod design;
pub mod faults;
pub mod levitation;
pub mod modal;
pub mod replay;
pub mod reproduce;
pub mod run;
pub mod scenario_args;
pub mod sweep;
pub mod sweep_report;
pub mod tune;
pub mod wind;
