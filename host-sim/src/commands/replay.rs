//! `host-sim replay RUN_DIR/samples.mcap [--set KEY=VALUE]…`: feed a recorded run's sensor
//! samples to the controller open-loop and check its commands equal the recorded ones bit for
//! bit ([`crate::replay`]). Exit 0 and one line when they do; otherwise exit 1 naming the first
//! differing tick and field. `--set` changes the recorded scenario on the controller side (e.g.
//! a gain), which is how a controller change is checked against a recording.

use std::path::PathBuf;

use anyhow::Result;

/// Arguments of `host-sim replay`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The run's `samples.mcap`.
    pub mcap: PathBuf,
    /// Override a field of the recorded scenario, e.g. `--set controller.gap.flux_tau_s=0.02`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

/// Run the subcommand.
pub fn execute(args: Args) -> Result<()> {
    let r = crate::replay::replay(&args.mcap, &args.sets)?;
    println!(
        "replay: {} ticks of {}: every command bit-identical to the recording",
        r.ticks,
        args.mcap.display()
    );
    Ok(())
}
