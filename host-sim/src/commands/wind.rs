//! `host-sim wind` (not yet implemented).

/// Arguments of `host-sim wind`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Remaining arguments.
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    pub rest: Vec<String>,
}

/// Run the subcommand.
pub fn execute(args: Args) -> anyhow::Result<()> {
    let _ = args;
    anyhow::bail!("`host-sim wind` is not implemented yet")
}
