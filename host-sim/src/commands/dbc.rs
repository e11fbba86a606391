//! `host-sim dbc --magnets K [--bus fd|classic|reference] [--out FILE]`: the DBC of one bus,
//! generated from the protocol layout the codec uses (`host-sim/src/dbc.rs`). Without `--out`
//! it goes to stdout. `hil-configs/maglev-kK.dbc` (FD, the shipped scenarios' buses),
//! `maglev-kK-classic.dbc` (`can.fd = false`) and `maglev.dbc` (the reference) are its output.

use std::path::PathBuf;

use anyhow::{Context, Result};
use maglev_shared::can::BusMode;
use maglev_shared::can::layout::Bus;

/// Which bus the DBC describes.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum BusArg {
    /// CAN FD (`can.fd = true`, every shipped scenario): every frame sent as FD.
    Fd,
    /// Classic CAN (`can.fd = false`).
    Classic,
    /// Every message of both modes (the protocol reference; not for decoding one bus's log).
    Reference,
}

impl From<BusArg> for Bus {
    fn from(b: BusArg) -> Self {
        match b {
            BusArg::Fd => Bus::Mode(BusMode::Fd),
            BusArg::Classic => Bus::Mode(BusMode::Classic),
            BusArg::Reference => Bus::Reference,
        }
    }
}

/// Arguments of `host-sim dbc`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Number of magnets K (the scenario's `vehicle.magnet_positions_m` length).
    #[arg(long)]
    pub magnets: usize,
    /// Bus mode.
    #[arg(long, value_enum, default_value = "fd")]
    pub bus: BusArg,
    /// Write the DBC here instead of stdout.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// Run the subcommand.
pub fn execute(args: Args) -> Result<()> {
    let text = crate::dbc::render(args.magnets, args.bus.into())?;
    match args.out {
        Some(p) => std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))?,
        None => print!("{text}"),
    }
    Ok(())
}
