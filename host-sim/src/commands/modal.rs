//! `host-sim modal <scenario.toml>`: the natural frequencies of one guideway span (Eq. 21),
//! mode by mode, beside the closed form f_n = n² (π/2L²) √(EI/m) (NOTES #13).

use maglev_plant::{ModalScheme, SpanModel};

/// Arguments of `host-sim modal`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The scenario file and its `--set` overrides.
    #[command(flatten)]
    pub input: super::scenario_args::ScenarioArgs,
}

/// Run the subcommand: print one line per mode.
pub fn execute(args: Args) -> anyhow::Result<()> {
    let s = args.input.load()?;
    let g = &s.guideway;
    let model = SpanModel::new(
        g.span_length_m,
        g.flexural_rigidity_nm2,
        g.mass_per_m_kgpm,
        g.damping_nspm2,
        g.modes as usize,
        s.sim.control_period_s / s.sim.substeps as f64,
        ModalScheme::Exact,
    )?;
    let root = (g.flexural_rigidity_nm2 / g.mass_per_m_kgpm).sqrt();
    let base = core::f64::consts::PI / (2.0 * g.span_length_m * g.span_length_m) * root;
    println!(
        "span: L = {} m, EI = {:.4e} N m^2, m = {} kg/m, c = {} N s/m^2, {} modes",
        g.span_length_m, g.flexural_rigidity_nm2, g.mass_per_m_kgpm, g.damping_nspm2, g.modes
    );
    println!(
        "{:>4} {:>14} {:>16} {:>12} {:>10}",
        "n", "f_n model [Hz]", "closed form [Hz]", "rel. diff", "zeta_n"
    );
    for (i, f) in model.frequencies_hz().iter().enumerate() {
        let n = (i + 1) as f64;
        let closed = n * n * base;
        let zeta = model.damping_per_mass_ps / (2.0 * model.omega_radps[i]);
        println!(
            "{:>4} {:>14.4} {:>16.4} {:>12.2e} {:>10.5}",
            i + 1,
            f,
            closed,
            (f - closed) / closed,
            zeta
        );
    }
    Ok(())
}
