//! `host-sim design <scenario.toml>`: the gap-holding law's gains from the scenario (discrete
//! LQR per rigid mode, `crate::design`), its closed-loop poles and loop margins, and the numbers
//! the firmware receives in `ControllerParams`.

use anyhow::Context;

use crate::design::{self, lqr};

/// Arguments of `host-sim design`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The scenario file and its `--set` overrides.
    #[command(flatten)]
    pub input: super::scenario_args::ScenarioArgs,
}

/// Run the subcommand.
pub fn execute(args: Args) -> anyhow::Result<()> {
    let mut s = args.input.load()?.into_inner();
    s.controller.gap.gains = None;
    let d = design::design(&s).context("gap-law design")?;
    let g = &s.controller.gap;
    println!(
        "{}: T = {} s, f_g = {} Hz, f_i = {} Hz, w_a = {}, w_v = {}, w_u = {}, tau_c = {} s, delay = {} tick(s)",
        s.name,
        s.sim.control_period_s,
        g.bandwidth_hz,
        g.integral_hz,
        g.comfort_weight,
        g.skyhook_weight,
        g.control_weight,
        g.flux_tau_s,
        g.delay_ticks
    );
    println!(
        "Q = diag{:?}, R = {:.4e}; DARE by doubling: {} iterations, residual {:.2e}",
        d.q_diag,
        d.r,
        d.lqr.iterations,
        lqr::residual(
            &d.model.a,
            &d.model.b,
            &nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_vec(d.q_diag.clone())),
            d.r,
            &d.lqr.p
        )
    );
    println!("closed-loop poles (z, |z|, f [Hz], zeta):");
    let cl = lqr::closed_loop(&d.model.a, &d.model.b, &d.lqr.gain);
    let t = s.sim.control_period_s;
    for z in cl.complex_eigenvalues().iter() {
        let sc = z.ln() / t;
        let wn = sc.norm();
        println!(
            "  {:>+.6} {:>+.6}i  |z| = {:.6}  f = {:8.4}  zeta = {:.3}",
            z.re,
            z.im,
            z.norm(),
            wn / (2.0 * core::f64::consts::PI),
            if wn > 0.0 { -sc.re / wn } else { 1.0 }
        );
    }
    let m = &d.margins;
    println!(
        "margins at the plant input: gain x{:.2} up / x{:.3} down ({:.1} dB / {:.1} dB), phase {:.1} deg at {:.3} Hz, delay {:.1} ms ({:.1} ticks)",
        m.gain_up,
        m.gain_down,
        20.0 * m.gain_up.log10(),
        20.0 * m.gain_down.log10(),
        m.phase_deg,
        m.crossover_hz,
        m.delay_s * 1e3,
        m.delay_s / t
    );
    print_tracking(&s, &d);
    let (mass, inertia) = design::modal_masses(&s);
    println!(
        "modal masses: heave M0 = {mass:.0} kg, pitch I_vT = {inertia:.4e} kg m^2 (force = M0 (g + u_h), moment = I_vT u_p)"
    );
    let s = s.validate()?.with_gap_gains(d.gains)?;
    let p = maglev_scenario::controller_params(&s);
    println!("ControllerParams (gap law):");
    println!("  gap_law: {}", p.gap_law);
    println!("  gap_k_int: {:e}  [1/s^3]", p.gap_k_int);
    println!("  gap_k_gap: {:e}  [1/s^2]", p.gap_k_gap);
    println!("  gap_k_vel: {:e}  [1/s]", p.gap_k_vel);
    println!("  gap_k_acc: {:e}", p.gap_k_acc);
    println!("  gap_k_prev: {:e}", p.gap_k_prev);
    println!("  gap_flux_tau_s: {:e}", p.gap_flux_tau_s);
    println!("  gap_accel_limit_mps2: {:e}", p.gap_accel_limit_mps2);
    println!(
        "  gap_force_observer_hz: {:e}  (heave force observer, not in the LQR model: it makes the plant the nominal one)",
        p.gap_force_observer_hz
    );
    println!(
        "  gap_preview_speed_mps: {:e}  gap_preview_s: {:e}  (rail preview from the leading magnet: tau_p = preview_scale * k_vel/k_gap)",
        p.gap_preview_speed_mps, p.gap_preview_s
    );
    print_bowl(&p);
    println!(
        "  resistance_ohm: {:e}  inductance_hm: {:e}  kappa0: {:e}  pitch_inertia_kgm2: {:e}  total_mass_kg: {:e}",
        p.resistance_ohm, p.inductance_hm, p.kappa0, p.pitch_inertia_kgm2, p.total_mass_kg
    );
    println!(
        "as a scenario override: --set 'controller.gap.gains=[{}, {}, {}, {}, {}]'",
        d.gains[0], d.gains[1], d.gains[2], d.gains[3], d.gains[4]
    );
    Ok(())
}

/// The rail → car tracking transfer |T| (`design::tracking`): its peak, and at the track's long
/// waves, with the scenario's estimator and with the ideal velocity.
fn print_tracking(s: &maglev_scenario::Scenario, d: &design::Design) {
    let g = &s.controller.gap;
    let with = design::tracking_loop(s, d);
    let ideal = design::TrackingLoop::new(d, g.flux_tau_s, g.delay_ticks, None);
    let est = match s.controller.estimator {
        maglev_scenario::EstimatorForm::Measured => Some(s.controller.estimator_bandwidth_hz),
        _ => None,
    };
    let refs: Vec<(String, design::TrackingLoop)> = [0.5, 1.0, 2.0]
        .iter()
        .map(|&fc| {
            (
                format!("study: rail reference at {fc} Hz, scenario estimator"),
                design::TrackingLoop::with_reference(d, g.flux_tau_s, g.delay_ticks, est, Some(fc)),
            )
        })
        .collect();
    let mut loops: Vec<(String, &design::TrackingLoop)> = vec![
        ("scenario estimator".into(), &with),
        ("ideal velocity".into(), &ideal),
    ];
    loops.extend(refs.iter().map(|(n, l)| (n.clone(), l)));
    for (name, l) in loops {
        let pk = l.peak();
        let at: Vec<String> = [0.05, 0.1, 0.15, 0.2, 0.3, 0.5, 1.0, 2.0, 5.0]
            .iter()
            .map(|&f| {
                let t = l.response(f);
                format!("{f}: {:.3} (|1-T| {:.3})", t.norm(), (t - 1.0).norm())
            })
            .collect();
        println!(
            "rail -> car |T| ({name}): peak {:.3} at {:.3} Hz, spectral radius {:.6}; |T| at [Hz] {}",
            pk.gain,
            pk.at_hz,
            l.spectral_radius(),
            at.join(", ")
        );
    }
}

/// The own-deflection preview's parameters and what the firmware's model computes from them
/// (`maglev_firmware::span_bowl`): the deepest rail under each magnet over one span passage.
fn print_bowl(p: &maglev_shared::params::ControllerParams) {
    println!(
        "  gap_bowl_preview_s: {:e}  gap_bowl_follow: {:e}  gap_bowl_span_length_m: {:e}  gap_bowl_spans: {}  gap_bowl_flexural_rigidity_nm2: {:e}  gap_bowl_start_m: {:e}  (own-deflection preview, every magnet: tau_p = bowl_preview_scale * k_vel/k_gap)",
        p.gap_bowl_preview_s,
        p.gap_bowl_follow,
        p.gap_bowl_span_length_m,
        p.gap_bowl_spans,
        p.gap_bowl_flexural_rigidity_nm2,
        p.gap_bowl_start_m
    );
    let law = maglev_firmware::gap_law::GapLaw::new(p, p.period_s, p.magnet_count);
    let bowl = law.bowl();
    if !bowl.active() {
        return;
    }
    // The car's midpoint over the first two spans (or the only one), in 5 cm steps.
    let reach_m = p.gap_bowl_span_length_m * p.gap_bowl_spans.min(2) as f32;
    let mut deepest = [0.0f32; maglev_shared::MAX_MAGNETS];
    let steps = (reach_m / 0.05) as u32;
    for n in 0..=steps {
        let z = bowl.rail_m(0.05 * n as f32);
        for (d, z) in deepest.iter_mut().zip(z.iter()) {
            *d = d.min(*z);
        }
    }
    let k = p.magnet_count.min(maglev_shared::MAX_MAGNETS);
    let mm: Vec<String> = deepest[..k]
        .iter()
        .map(|z| format!("{:.2}", z * 1.0e3))
        .collect();
    println!(
        "  own-weight bowl: deepest rail under each magnet over a span passage [mm]: {}",
        mm.join(" ")
    );
}
