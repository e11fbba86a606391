//! `host-sim reproduce --out DIR`: the paper's studies in one command, written to
//! `DIR/REPORT.md` with PNG figures. Beside each figure: the paper's claim in one line, what this
//! run found, and whether they agree (the verdicts are computed from the runs, not written in).
//!
//! Studies: TR06 verification (Figs. 7–8), tuning (Table 3, Fig. 10), no wind (Figs. 11–12),
//! transition length (Fig. 14), wind speed (Fig. 16), wind with and without the LQR (Figs. 17–18),
//! LQR effort (Fig. 19), time histories at 350 km/h (Figs. 20–21), and the gap histories that the
//! paper does not show (NOTES #8).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, anyhow};
use maglev_shared::GRAVITY_MPS2;
use maglev_shared::config::Scenario;
use maglev_shared::params::VehicleDerived;

use crate::analysis::{Gains, linear_stability};
use crate::batch::{PointResult, default_jobs, run_many};
use crate::commands::sweep::{parse_speeds, write_csv};
use crate::figures::{Reference, Series, line_chart};

/// Arguments of `host-sim reproduce`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Output directory (REPORT.md, PNGs, CSVs).
    #[arg(long)]
    pub out: PathBuf,
    /// Directory holding ems-mg.toml, eds-mg.toml and tr06.toml.
    #[arg(long, default_value = "hil-configs")]
    pub configs: PathBuf,
    /// Speed grid `start:stop:step` [km/h] of the speed studies (paper: 150:600:10).
    #[arg(long, default_value = "150:600:10")]
    pub speeds: String,
    /// A coarse grid for a quick look (150:600:50, fewer wind speeds and tuning gains).
    #[arg(long)]
    pub quick: bool,
    /// Parallel runs (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Override a field of every scenario (repeatable), e.g. `--set guideway.modes=10`.
    #[arg(long = "set")]
    pub sets: Vec<String>,
}

const COMFORT_MPS2: f64 = 0.05 * GRAVITY_MPS2;

/// LQR weights χ [N/m] of the extra study "what χ keeps 0.05 g" (600 km/h, U = 15 m/s).
const CHIS: [f64; 7] = [0.0, 1.0e2, 1.0e3, 1.0e4, 1.0e5, 1.0e6, 1.0e7];

/// Which study a run belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Study {
    Tr06,
    NoWind,
    Transition,
    WindSpeed,
    WindNoLqr,
    WindLqr,
    History,
    Chi,
}

struct Job {
    study: Study,
    vehicle: usize, // 0 = EMS-MG, 1 = EDS-MG (TR06: 0)
    x: f64,         // the study's abscissa (speed, L_w/L, U, χ)
    scenario: Scenario,
}

fn verdict(ok: bool) -> &'static str {
    if ok { "**agrees**" } else { "**differs**" }
}

/// Pearson correlation of x and y.
fn correlation(p: &[(f64, f64)]) -> f64 {
    let n = p.len() as f64;
    if p.len() < 3 {
        return f64::NAN;
    }
    let (mx, my) = p
        .iter()
        .fold((0.0, 0.0), |(a, b), q| (a + q.0 / n, b + q.1 / n));
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (x, y) in p {
        sxy += (x - mx) * (y - my);
        sxx += (x - mx) * (x - mx);
        syy += (y - my) * (y - my);
    }
    sxy / (sxx * syy).sqrt()
}

fn max_y(p: &[(f64, f64)]) -> f64 {
    p.iter().map(|q| q.1).fold(f64::NAN, f64::max)
}

fn y_at(p: &[(f64, f64)], x: f64) -> f64 {
    p.iter()
        .find(|q| (q.0 - x).abs() < 1e-9)
        .map(|q| q.1)
        .unwrap_or(f64::NAN)
}

fn contact_count(results: &[&PointResult]) -> usize {
    results.iter().filter(|p| p.metrics.contact()).count()
}

/// Run everything and write the report.
pub fn execute(args: Args) -> Result<()> {
    let start = Instant::now();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create `{}`", args.out.display()))?;
    let load = |name: &str| {
        crate::scenario::load(&args.configs.join(name), &args.sets).map(Scenario::with_paper_law)
    };
    let ems = load("ems-mg.toml")?;
    let eds = load("eds-mg.toml")?;
    let tr06 = load("tr06.toml")?;
    let vehicles = [ems, eds];
    let names = ["EMS-MG", "EDS-MG"];
    let speeds = parse_speeds(if args.quick {
        "150:600:50"
    } else {
        &args.speeds
    })?;
    let winds: Vec<f64> = if args.quick {
        vec![0.0, 10.0, 20.0, 30.0, 40.0]
    } else {
        (0..=8).map(|i| 5.0 * i as f64).collect()
    };
    let transitions = [0.0, 1.0, 3.0, 5.0, 7.0, 10.0, 11.0, 12.0];
    let jobs_n = args.jobs.unwrap_or_else(default_jobs).max(1);

    // ---- the job list -------------------------------------------------------------------
    let mut jobs: Vec<Job> = Vec::new();
    jobs.push(Job {
        study: Study::Tr06,
        vehicle: 0,
        x: tr06.speed_kmh,
        scenario: tr06.clone(),
    });
    for (vi, base) in vehicles.iter().enumerate() {
        for &v in &speeds {
            let mut s = base.clone();
            s.speed_kmh = v;
            s.wind.enabled = false;
            s.controller.lqr.chi = 0.0;
            jobs.push(Job {
                study: Study::NoWind,
                vehicle: vi,
                x: v,
                scenario: s,
            });
            for (study, chi) in [(Study::WindNoLqr, 0.0), (Study::WindLqr, 100.0)] {
                let mut s = base.clone();
                s.speed_kmh = v;
                s.wind.enabled = true;
                s.wind.mean_speed_mps = 15.0;
                s.controller.lqr.chi = chi;
                jobs.push(Job {
                    study,
                    vehicle: vi,
                    x: v,
                    scenario: s,
                });
            }
        }
        for &lw in &transitions {
            let mut s = base.clone();
            s.speed_kmh = 600.0;
            s.wind.enabled = true;
            s.wind.mean_speed_mps = 0.0; // calm: U + w = 0, the car's own speed only (Section 6.3)
            s.wind.turbulence = false;
            s.wind.transition_length_spans = lw;
            s.controller.lqr.chi = 0.0;
            jobs.push(Job {
                study: Study::Transition,
                vehicle: vi,
                x: lw,
                scenario: s,
            });
        }
        for &u in &winds {
            let mut s = base.clone();
            s.speed_kmh = 600.0;
            s.wind.enabled = true;
            s.wind.mean_speed_mps = u;
            s.controller.lqr.chi = 0.0;
            jobs.push(Job {
                study: Study::WindSpeed,
                vehicle: vi,
                x: u,
                scenario: s,
            });
        }
        for chi in CHIS {
            let mut s = base.clone();
            s.speed_kmh = 600.0;
            s.wind.enabled = true;
            s.wind.mean_speed_mps = 15.0;
            s.controller.lqr.chi = chi;
            jobs.push(Job {
                study: Study::Chi,
                vehicle: vi,
                x: chi,
                scenario: s,
            });
        }
        for chi in [0.0, 100.0] {
            let mut s = base.clone();
            s.speed_kmh = 350.0;
            s.wind.enabled = true;
            s.wind.mean_speed_mps = 15.0;
            s.controller.lqr.chi = chi;
            jobs.push(Job {
                study: Study::History,
                vehicle: vi,
                x: chi,
                scenario: s,
            });
        }
    }
    for j in &jobs {
        j.scenario
            .validate()
            .map_err(|e| anyhow!("{}: {e}", j.scenario.name))?;
    }
    let scenarios: Vec<Scenario> = jobs.iter().map(|j| j.scenario.clone()).collect();
    let mut keep: Vec<String> = vec![
        "ddu_v_mps2".into(),
        "u_v_m".into(),
        "span1_mid_disp_m".into(),
        "lqr_force_n".into(),
    ];
    for k in 1..=8 {
        keep.push(format!("gap{k}_m"));
    }
    let keep_ref: Vec<&str> = keep.iter().map(|s| s.as_str()).collect();
    eprintln!("reproduce: {} runs on {} jobs", scenarios.len(), jobs_n);
    let results = run_many(&scenarios, &keep_ref, jobs_n, "reproduce");
    let sim_wall = start.elapsed().as_secs_f64();
    let mut failures = Vec::new();
    for (j, r) in jobs.iter().zip(&results) {
        if let Err(e) = r {
            failures.push(format!(
                "{} {:?} x={}: {e:#}",
                j.scenario.name, j.study, j.x
            ));
        }
    }
    let pick = |study: Study, vehicle: usize| -> Vec<(f64, &PointResult)> {
        jobs.iter()
            .zip(&results)
            .filter(|(j, _)| j.study == study && j.vehicle == vehicle)
            .filter_map(|(j, r)| r.as_ref().ok().map(|p| (j.x, p)))
            .collect()
    };
    let series =
        |study: Study, vehicle: usize, f: &dyn Fn(&PointResult) -> f64| -> Vec<(f64, f64)> {
            pick(study, vehicle)
                .into_iter()
                .map(|(x, p)| (x, f(p)))
                .collect()
        };
    let av = |p: &PointResult| p.metrics.a_v_max_mps2;
    let amid = |p: &PointResult| p.metrics.a_mid_max_mps2;
    let amid_low = |p: &PointResult| p.metrics.a_mid_max_le100hz_mps2;

    let out = &args.out;
    let mut md = String::new();
    let _ = writeln!(md, "# Reproduction of Yau's maglev/guideway/wind study\n");
    let _ = writeln!(
        md,
        "Generated by `host-sim reproduce` ({} runs, {} speeds from {} to {} km/h, {} jobs, {:.1} s wall). \
         Loop: the firmware controller sampled at 1 kHz with a zero-order hold (`controller.loop = sampled`), \
         ideal LQR state, guideway load form `{}`, {} modes per span, irregularity {}. Coefficient tables are \
         **assumed** (Fig. 13 is not in the text; only C_y(−0.4°) = 0 is). The 0.05 g ride-comfort limit is {:.2} m/s².\n",
        scenarios.len(),
        speeds.len(),
        speeds.first().copied().unwrap_or(0.0),
        speeds.last().copied().unwrap_or(0.0),
        jobs_n,
        sim_wall,
        if vehicles[0].guideway.load_form == maglev_shared::config::GuidewayLoadForm::Paper {
            "paper (Eq. 18)"
        } else {
            "physical"
        },
        vehicles[0].guideway.modes,
        if vehicles[0].irregularity.enabled {
            "on (Eq. 30, paper's parameters)"
        } else {
            "off"
        },
        COMFORT_MPS2
    );
    if !failures.is_empty() {
        let _ = writeln!(md, "**{} runs failed:**\n", failures.len());
        for f in &failures {
            let _ = writeln!(md, "- {f}");
        }
        let _ = writeln!(md);
    }
    let mut table: Vec<(String, String, String, String)> = Vec::new();

    // ---- linear stability first: it explains the EDS-MG results --------------------------
    let _ = writeln!(md, "## Stability of the literal model (NOTES #19)\n");
    let _ = writeln!(
        md,
        "| vehicle | gains (Kp, Ki, Kd) | vertical poles [1/s] | pitch poles [1/s] | stable |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|");
    let mut eds_unstable = false;
    for (vi, s) in vehicles.iter().enumerate() {
        let g = Gains {
            kp: s.controller.kp,
            ki: s.controller.ki,
            kd: s.controller.kd,
        };
        let st = linear_stability(s, g);
        let fmt = |p: &[crate::analysis::Pole]| {
            p.iter()
                .map(|z| format!("{:.3}{:+.3}i", z.re, z.im))
                .collect::<Vec<_>>()
                .join(", ")
        };
        if vi == 1 {
            eds_unstable = !st.is_stable();
        }
        let _ = writeln!(
            md,
            "| {} | {}, {}, {} | {} | {} | {} |",
            names[vi],
            g.kp,
            g.ki,
            g.kd,
            fmt(&st.vertical),
            fmt(&st.pitch),
            if st.is_stable() { "yes" } else { "**no**" }
        );
    }
    let _ = writeln!(
        md,
        "\nLinearised on a rigid guideway (Eqs. 1–6 with Γ0 = 2κ0): the loop is stable only if \
         M0 (K_p + R0 h0) K_i > 2 (Γ0 + K_d) f0 R0. With h0 = 0.15 m the EDS-MG coil's Γ0 ≈ 18.7 is \
         100× the EMS-MG's, and the Table 3 gains leave a slow divergent oscillation: every EDS-MG \
         figure below is the transient of an unstable loop, long runs (low speeds) reach contact.\n"
    );

    // ---- TR06 (Figs. 7–8) ------------------------------------------------------------------
    let _ = writeln!(
        md,
        "## TR06 verification (Section 5, Figs. 7–8, 400 km/h)\n"
    );
    if let Some((_, p)) = pick(Study::Tr06, 0).first() {
        let h = |name: &str| p.histories.iter().find(|h| h.0 == name);
        if let Some((_, t, y)) = h("span1_mid_disp_m") {
            let pts: Vec<(f64, f64)> = t.iter().zip(y).map(|(a, b)| (*a, b * 1e3)).collect();
            line_chart(
                &out.join("fig07-tr06-midspan.png"),
                "TR06: mid-span deflection (cf. Fig. 7)",
                "t [s]",
                "u(L/2) [mm] (+ up)",
                &[Series::line("this model", pts)],
                None,
            )?;
        }
        if let Some((_, t, y)) = h("ddu_v_mps2") {
            let pts: Vec<(f64, f64)> = t.iter().copied().zip(y.iter().copied()).collect();
            line_chart(
                &out.join("fig08-tr06-accel.png"),
                "TR06: car midpoint acceleration (cf. Fig. 8)",
                "t [s]",
                "ü_v [m/s²]",
                &[Series::line("this model", pts)],
                None,
            )?;
        }
        let d = VehicleDerived::from_scenario(&tr06);
        let g = &tr06.guideway;
        // quasi-static: the car's weight as a uniform load over its length, centred on the span
        let q = d.weight_n / tr06.vehicle.length_m;
        let (l, c) = (g.span_length_m, tr06.vehicle.length_m.min(g.span_length_m));
        let static_m = q * c * (8.0 * l.powi(3) - 4.0 * l * c * c + c.powi(3))
            / (384.0 * g.flexural_rigidity_nm2);
        let dyn_m = p.metrics.mid_disp_max_m;
        let _ = writeln!(
            md,
            "![](fig07-tr06-midspan.png)\n![](fig08-tr06-accel.png)\n\n\
             Largest mid-span deflection {:.2} mm; the car's weight as a static uniform load over its length gives {:.2} mm \
             (dynamic factor {:.2}); largest car acceleration a_v,max = {:.3} m/s², gap range {:.2}–{:.2} mm. \
             The paper's Figs. 7–8 are not in the text, so only their shape can be compared by eye: \
             a single deflection bowl lasting the crossing time ({:.2} s) and car accelerations of order 0.1 m/s².\n",
            dyn_m * 1e3,
            static_m * 1e3,
            dyn_m / static_m,
            p.metrics.a_v_max_mps2,
            p.metrics.gap_min_m * 1e3,
            p.metrics.gap_max_m * 1e3,
            (l + tr06.vehicle.length_m) / (tr06.speed_kmh / 3.6)
        );
        let ok = (0.8..1.6).contains(&(dyn_m / static_m));
        table.push((
            "Figs. 7–8 TR06".into(),
            "the model simulates the TR06 crossing".into(),
            format!(
                "max deflection {:.2} mm vs static {:.2} mm (×{:.2}); a_v,max {:.3} m/s²",
                dyn_m * 1e3,
                static_m * 1e3,
                dyn_m / static_m,
                p.metrics.a_v_max_mps2
            ),
            verdict(ok).into(),
        ));
    }

    // ---- tuning (Table 3, Fig. 10) --------------------------------------------------------
    let _ = writeln!(
        md,
        "## Ziegler–Nichols tuning (Section 6.1, Table 3, Fig. 10)\n"
    );
    let _ = writeln!(
        md,
        "| vehicle | P-only runs | steady oscillation (K_cr, T_cr) | relay K_u, T_u | relay Z–N gains | linear model with them |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|");
    for (vi, s) in vehicles.iter().enumerate() {
        let targs = crate::commands::tune::Args {
            scenario: PathBuf::new(),
            sets: Vec::new(),
            speed_kmh: 600.0,
            kp: if args.quick {
                "1:3:1".into()
            } else {
                "0.5:4:0.5".into()
            },
            duration_s: 3.0,
            relay_v: 25.0,
            out: out.clone(),
        };
        match crate::commands::tune::tune(s, &targs) {
            Ok((rep, traces)) => {
                let runs = rep
                    .p_only
                    .iter()
                    .map(|r| {
                        format!(
                            "Kp {:.1}: growth {:+.2}/s",
                            r.kp, r.oscillation.growth_per_s
                        )
                    })
                    .collect::<Vec<_>>()
                    .join("; ");
                let zn = rep
                    .zn_critical
                    .map(|(k, t)| format!("{k:.2}, {t:.3} s"))
                    .unwrap_or_else(|| "none".into());
                let relay = rep
                    .relay_critical
                    .map(|(k, t)| format!("{k:.1}, {t:.4} s"))
                    .unwrap_or_else(|| "none".into());
                let rg = rep
                    .relay_gains
                    .map(|g| format!("{:.2}, {:.1}, {:.4}", g.kp, g.ki, g.kd))
                    .unwrap_or_else(|| "—".into());
                let rs = rep
                    .relay_gains_stability
                    .as_ref()
                    .map(|st| {
                        format!(
                            "{} ({:+.3}/s)",
                            if st.is_stable() { "stable" } else { "unstable" },
                            st.max_growth_per_s()
                        )
                    })
                    .unwrap_or_else(|| "—".into());
                let _ = writeln!(
                    md,
                    "| {} | {} | {} | {} | {} | {} |",
                    names[vi], runs, zn, relay, rg, rs
                );
                let series: Vec<Series> = traces
                    .iter()
                    .step_by((traces.len() / 3).max(1))
                    .map(|(kp, t, e)| {
                        Series::line(
                            format!("Kp = {kp:.1}"),
                            t.iter().copied().zip(e.iter().copied()).collect(),
                        )
                    })
                    .collect();
                let file = format!("fig10-{}-zn.png", names[vi].to_lowercase());
                line_chart(
                    &out.join(&file),
                    &format!(
                        "{}: P-only, Σe_k/(Kγ0) at 600 km/h (cf. Fig. 10)",
                        names[vi]
                    ),
                    "t [s]",
                    "Σe_k/(Kγ0)",
                    &series,
                    None,
                )?;
                let _ = writeln!(md, "\n![]({file})\n");
                table.push((
                    format!("Table 3 {}", names[vi]),
                    format!(
                        "K_cr = 2.0, T_cr = {} s",
                        if vi == 0 { "0.16" } else { "0.15" }
                    ),
                    format!("P-only steady oscillation: {zn}; relay: {relay}"),
                    verdict(
                        rep.zn_critical.is_some_and(|(k, t)| {
                            (k - 2.0).abs() < 0.5 && (t - 0.155).abs() < 0.03
                        }),
                    )
                    .into(),
                ));
            }
            Err(e) => {
                let _ = writeln!(md, "| {} | failed: {e:#} | | | | |", names[vi]);
            }
        }
    }
    let _ = writeln!(
        md,
        "\nP-only control of Eqs. 1–6 has no s¹ term in its characteristic polynomial, so it is unstable for \
         every K_p (NOTES #19): the oscillation of Fig. 10 always grows and K_cr is undefined here. The paper's \
         K_cr, T_cr came from its authors' own simulation; the figures below use the Table 3 gains as given.\n"
    );

    // ---- Figs. 11–12 no wind ---------------------------------------------------------------
    let comfort = Reference {
        label: "0.05 g".into(),
        y: COMFORT_MPS2,
    };
    let nw: Vec<Vec<(f64, f64)>> = (0..2).map(|v| series(Study::NoWind, v, &av)).collect();
    line_chart(
        &out.join("fig11-av-v-nowind.png"),
        "a_v,max against speed, no wind (cf. Fig. 11)",
        "v [km/h]",
        "a_v,max [m/s²]",
        &[
            Series::new("EMS-MG", nw[0].clone()),
            Series::new("EDS-MG", nw[1].clone()),
        ],
        Some(&comfort),
    )?;
    let nwm: Vec<Vec<(f64, f64)>> = (0..2).map(|v| series(Study::NoWind, v, &amid)).collect();
    let nwl: Vec<Vec<(f64, f64)>> = (0..2)
        .map(|v| series(Study::NoWind, v, &amid_low))
        .collect();
    line_chart(
        &out.join("fig12-amid-v-nowind.png"),
        "largest mid-span acceleration, no wind (cf. Fig. 12)",
        "v [km/h]",
        "a_max [m/s²]",
        &[
            Series::new("EMS-MG", nwm[0].clone()),
            Series::new("EDS-MG", nwm[1].clone()),
            Series::new("EMS-MG, modes <= 100 Hz", nwl[0].clone()),
            Series::new("EDS-MG, modes <= 100 Hz", nwl[1].clone()),
        ],
        None,
    )?;
    for (vi, name) in names.iter().enumerate() {
        let pts: Vec<(f64, PointResult)> = pick(Study::NoWind, vi)
            .into_iter()
            .map(|(x, p)| (x, p.clone()))
            .collect();
        let res: Vec<Result<PointResult>> = pts.iter().map(|(_, p)| Ok(p.clone())).collect();
        let xs: Vec<f64> = pts.iter().map(|(x, _)| *x).collect();
        write_csv(
            &out.join(format!("sweep-nowind-{}.csv", name.to_lowercase())),
            &xs,
            &res,
        )?;
    }
    let nw_contacts: Vec<usize> = (0..2)
        .map(|v| {
            contact_count(
                &pick(Study::NoWind, v)
                    .iter()
                    .map(|p| p.1)
                    .collect::<Vec<_>>(),
            )
        })
        .collect();
    let _ = writeln!(
        md,
        "## No wind, 150–600 km/h (Figs. 11–12)\n\n![](fig11-av-v-nowind.png)\n![](fig12-amid-v-nowind.png)\n"
    );
    let r_ems = correlation(&nw[0]);
    let eds_higher = nw[0].iter().zip(&nw[1]).filter(|(a, b)| b.1 > a.1).count();
    let _ = writeln!(
        md,
        "a_v,max: EMS-MG {:.3}–{:.3} m/s² (correlation with v {:.2}); EDS-MG {:.3}–{:.3} m/s², above EMS-MG at {} of {} speeds; \
         runs reaching contact: EMS-MG {}, EDS-MG {}. Mid-span acceleration (all modes) EMS-MG up to {:.3}, EDS-MG up to {:.3} m/s²; \
         limited to modes ≤ 100 Hz {:.3} / {:.3} m/s² (NOTES #20: the all-mode peak depends on the step and the scheme).\n",
        nw[0].iter().map(|p| p.1).fold(f64::INFINITY, f64::min),
        max_y(&nw[0]),
        r_ems,
        nw[1].iter().map(|p| p.1).fold(f64::INFINITY, f64::min),
        max_y(&nw[1]),
        eds_higher,
        nw[0].len().min(nw[1].len()),
        nw_contacts[0],
        nw_contacts[1],
        max_y(&nwm[0]),
        max_y(&nwm[1]),
        max_y(&nwl[0]),
        max_y(&nwl[1])
    );
    table.push((
        "Fig. 11".into(),
        "a_v,max grows with speed; EDS-MG above EMS-MG".into(),
        format!(
            "EMS-MG corr(v, a_v,max) = {r_ems:.2}; EDS-MG higher at {eds_higher}/{} speeds",
            nw[0].len()
        ),
        verdict(r_ems > 0.5 && eds_higher * 2 > nw[0].len()).into(),
    ));
    let r_mid = correlation(&nwm[0]);
    table.push((
        "Fig. 12".into(),
        "mid-span a_max grows with speed; EDS-MG above EMS-MG".into(),
        format!(
            "EMS-MG corr(v, a_max) = {r_mid:.2}; max EMS {:.3} / EDS {:.3} m/s²",
            max_y(&nwm[0]),
            max_y(&nwm[1])
        ),
        verdict(r_mid > 0.5 && max_y(&nwm[1]) > max_y(&nwm[0])).into(),
    ));

    // ---- Fig. 14 transition length ---------------------------------------------------------
    let tl: Vec<Vec<(f64, f64)>> = (0..2).map(|v| series(Study::Transition, v, &av)).collect();
    line_chart(
        &out.join("fig14-transition.png"),
        "a_v,max against L_w/L, 600 km/h, calm air (cf. Fig. 14)",
        "L_w / L",
        "a_v,max [m/s²]",
        &[
            Series::new("EMS-MG", tl[0].clone()),
            Series::new("EDS-MG", tl[1].clone()),
        ],
        None,
    )?;
    let _ = writeln!(
        md,
        "## Transition length (Section 6.3, Fig. 14)\n\n![](fig14-transition.png)\n"
    );
    for (vi, name) in names.iter().enumerate() {
        let a0 = y_at(&tl[vi], 0.0);
        let a11 = y_at(&tl[vi], 11.0);
        let a12 = y_at(&tl[vi], 12.0);
        let _ = writeln!(
            md,
            "{name}: a_v,max {:.3} m/s² at L_w = 0, {:.3} at 11 L, {:.3} at 12 L.\n",
            a0, a11, a12
        );
        table.push((
            format!("Fig. 14 {name}"),
            "L_w = 0 amplifies a_v,max; it converges by L_w = 12 L".into(),
            format!(
                "a(0)/a(12L) = {:.2}, abs(a(11L) − a(12L))/a(12L) = {:.1} %",
                a0 / a12,
                100.0 * (a11 - a12).abs() / a12
            ),
            verdict(a0 / a12 > 1.1 && (a11 - a12).abs() / a12 < 0.1).into(),
        ));
    }

    // ---- Fig. 16 wind speed ----------------------------------------------------------------
    let ws: Vec<Vec<(f64, f64)>> = (0..2).map(|v| series(Study::WindSpeed, v, &av)).collect();
    line_chart(
        &out.join("fig16-wind-speed.png"),
        "a_v,max against mean wind speed U, 600 km/h (cf. Fig. 16)",
        "U [m/s]",
        "a_v,max [m/s²]",
        &[
            Series::new("EMS-MG", ws[0].clone()),
            Series::new("EDS-MG", ws[1].clone()),
        ],
        Some(&comfort),
    )?;
    let _ = writeln!(
        md,
        "## Mean wind speed (Section 6.4, Fig. 16)\n\n![](fig16-wind-speed.png)\n"
    );
    for (vi, name) in names.iter().enumerate() {
        let r = correlation(&ws[vi]);
        let _ = writeln!(
            md,
            "{name}: a_v,max {:.3} m/s² at U = 0, {:.3} at U = 40 m/s (corr {:.2}).\n",
            y_at(&ws[vi], 0.0),
            y_at(&ws[vi], 40.0),
            r
        );
        table.push((
            format!("Fig. 16 {name}"),
            "higher U amplifies a_v,max".into(),
            format!(
                "a(U=40)/a(U=0) = {:.2}, corr {:.2}",
                y_at(&ws[vi], 40.0) / y_at(&ws[vi], 0.0),
                r
            ),
            verdict(r > 0.5 && y_at(&ws[vi], 40.0) > y_at(&ws[vi], 0.0)).into(),
        ));
    }

    // ---- Figs. 17–19 wind with and without LQR ---------------------------------------------
    let wn: Vec<Vec<(f64, f64)>> = (0..2).map(|v| series(Study::WindNoLqr, v, &av)).collect();
    let wl: Vec<Vec<(f64, f64)>> = (0..2).map(|v| series(Study::WindLqr, v, &av)).collect();
    line_chart(
        &out.join("fig17-av-v-wind.png"),
        "a_v,max against speed, U = 15 m/s (cf. Fig. 17)",
        "v [km/h]",
        "a_v,max [m/s²]",
        &[
            Series::new("EMS-MG no wind", nw[0].clone()),
            Series::new("EDS-MG no wind", nw[1].clone()),
            Series::new("EMS-MG wind", wn[0].clone()),
            Series::new("EDS-MG wind", wn[1].clone()),
            Series::new("EMS-MG wind + LQR χ=100", wl[0].clone()),
            Series::new("EDS-MG wind + LQR χ=100", wl[1].clone()),
        ],
        Some(&comfort),
    )?;
    let wnm: Vec<Vec<(f64, f64)>> = (0..2).map(|v| series(Study::WindNoLqr, v, &amid)).collect();
    let wlm: Vec<Vec<(f64, f64)>> = (0..2).map(|v| series(Study::WindLqr, v, &amid)).collect();
    line_chart(
        &out.join("fig18-amid-v-wind.png"),
        "largest mid-span acceleration, U = 15 m/s (cf. Fig. 18)",
        "v [km/h]",
        "a_max [m/s²]",
        &[
            Series::new("EMS-MG wind", wnm[0].clone()),
            Series::new("EDS-MG wind", wnm[1].clone()),
            Series::new("EMS-MG wind + LQR", wlm[0].clone()),
            Series::new("EDS-MG wind + LQR", wlm[1].clone()),
        ],
        None,
    )?;
    let gm: Vec<Vec<(f64, f64)>> = (0..2)
        .map(|v| {
            series(Study::WindLqr, v, &|p: &PointResult| {
                p.metrics.g_max_over_f0
            })
        })
        .collect();
    line_chart(
        &out.join("fig19-gmax.png"),
        "LQR effort g_max/f0, χ = 100, U = 15 m/s (cf. Fig. 19)",
        "v [km/h]",
        "g_max / f0 [-]",
        &[
            Series::new("EMS-MG", gm[0].clone()),
            Series::new("EDS-MG", gm[1].clone()),
        ],
        None,
    )?;
    let _ = writeln!(
        md,
        "## Wind U = 15 m/s, with and without the LQR (Sections 6.5–6.6, Figs. 17–19)\n\n![](fig17-av-v-wind.png)\n![](fig18-amid-v-wind.png)\n![](fig19-gmax.png)\n"
    );
    for (vi, name) in names.iter().enumerate() {
        let amp: Vec<f64> = wn[vi]
            .iter()
            .filter_map(|(v, a)| {
                let b = y_at(&nw[vi], *v);
                (b > 0.0).then(|| a / b)
            })
            .collect();
        let amp_hi = wn[vi]
            .iter()
            .filter(|(v, _)| *v >= 400.0)
            .filter_map(|(v, a)| {
                let b = y_at(&nw[vi], *v);
                (b > 0.0).then(|| a / b)
            })
            .fold(0.0, f64::max);
        let red: Vec<f64> = wl[vi]
            .iter()
            .filter_map(|(v, a)| {
                let b = y_at(&wn[vi], *v);
                (b > 0.0).then(|| a / b)
            })
            .collect();
        let mean = |v: &[f64]| {
            if v.is_empty() {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        let lqr_max = max_y(&wl[vi]);
        let _ = writeln!(
            md,
            "{name}: wind/no-wind a_v,max ratio {:.2} on average, up to {:.2} at ≥ 400 km/h; with the LQR a_v,max is {:.0} % of the no-LQR value on average, \
             at most {:.3} m/s² ({} the 0.05 g limit); no-LQR a_v,max at 600 km/h {:.3} m/s²; g_max/f0 up to {:.4}.\n",
            mean(&amp),
            amp_hi,
            100.0 * mean(&red),
            lqr_max,
            if lqr_max <= COMFORT_MPS2 {
                "within"
            } else {
                "above"
            },
            y_at(&wn[vi], 600.0),
            max_y(&gm[vi])
        );
        table.push((
            format!("Fig. 17 {name}"),
            "aerodynamic forces amplify a_v,max, EDS-MG most above 400 km/h".into(),
            format!(
                "wind/no-wind ratio mean {:.2}, max ≥ 400 km/h {:.2}",
                mean(&amp),
                amp_hi
            ),
            verdict(mean(&amp) > 1.05).into(),
        ));
        table.push((
            format!("Fig. 17 LQR {name}"),
            "the LQR (χ = 100) keeps a_v,max within 0.05 g".into(),
            format!(
                "max a_v,max with LQR {:.3} m/s² (mean ratio to no-LQR {:.2})",
                lqr_max,
                mean(&red)
            ),
            verdict(lqr_max <= COMFORT_MPS2 && mean(&red) < 1.0).into(),
        ));
    }
    table.push((
        "Fig. 19".into(),
        "EDS-MG needs a larger g_max/f0 than EMS-MG".into(),
        format!(
            "max g_max/f0: EMS-MG {:.4}, EDS-MG {:.4}",
            max_y(&gm[0]),
            max_y(&gm[1])
        ),
        verdict(max_y(&gm[1]) > max_y(&gm[0])).into(),
    ));

    // ---- extra: which χ keeps the ride within 0.05 g -----------------------------------------
    let cs: Vec<Vec<(f64, f64)>> = (0..2)
        .map(|v| {
            series(Study::Chi, v, &av)
                .into_iter()
                .filter(|p| p.0 > 0.0)
                .map(|(x, y)| (x.log10(), y))
                .collect()
        })
        .collect();
    line_chart(
        &out.join("extra-chi.png"),
        "a_v,max against the LQR weight χ, 600 km/h, U = 15 m/s (not in the paper)",
        "log10 χ [N/m]",
        "a_v,max [m/s²]",
        &[
            Series::new("EMS-MG", cs[0].clone()),
            Series::new("EDS-MG", cs[1].clone()),
        ],
        Some(&comfort),
    )?;
    let _ = writeln!(
        md,
        "## Extra: the LQR weight χ that keeps 0.05 g (600 km/h, U = 15 m/s)\n\n![](extra-chi.png)\n"
    );
    let _ = writeln!(
        md,
        "With R = k_w/χ² the LQR is a spring χ and a damper √(2 M0 χ) on the car's heave (Eq. 15). χ = 100 N/m on a \
         {:.0} t car is a 0.007 Hz spring and a {:.0} N·s/m damper: too weak to matter, unless the paper's χ is in other units.\n",
        VehicleDerived::from_scenario(&vehicles[0]).total_mass_kg / 1e3,
        (2.0 * VehicleDerived::from_scenario(&vehicles[0]).total_mass_kg * 100.0).sqrt()
    );
    for (vi, name) in names.iter().enumerate() {
        let runs = pick(Study::Chi, vi);
        let first_ok = runs
            .iter()
            .find(|(c, p)| *c > 0.0 && p.metrics.a_v_max_mps2 <= COMFORT_MPS2)
            .map(|(c, _)| *c);
        let row = runs
            .iter()
            .map(|(c, p)| {
                format!(
                    "χ={c:.0e}: {:.3}{}",
                    p.metrics.a_v_max_mps2,
                    if p.safety_trip_s.is_some() {
                        " (safety trip)"
                    } else {
                        ""
                    }
                )
            })
            .collect::<Vec<_>>()
            .join(", ");
        let _ = writeln!(md, "{name}: a_v,max [m/s²] {row}.\n");
        table.push((
            format!("extra χ {name}"),
            "(not in the paper) smallest χ within 0.05 g at 600 km/h".into(),
            first_ok
                .map(|c| format!("χ = {c:.0e} N/m"))
                .unwrap_or_else(|| "none up to 1e7 N/m".into()),
            "—".into(),
        ));
    }

    // ---- Figs. 20–21 time histories, gap histories ---------------------------------------
    let _ = writeln!(
        md,
        "## Time histories at 350 km/h, U = 15 m/s (Figs. 20–21) and the gaps (NOTES #8)\n"
    );
    for (vi, name) in names.iter().enumerate() {
        let runs = pick(Study::History, vi);
        let mut acc = Vec::new();
        let mut gaps = Vec::new();
        let mut peaks = Vec::new();
        for (chi, p) in &runs {
            let label = if *chi > 0.0 {
                "PID + LQR χ=100"
            } else {
                "PID only"
            };
            if let Some((_, t, y)) = p.histories.iter().find(|h| h.0 == "ddu_v_mps2") {
                acc.push(Series::line(
                    label,
                    t.iter().copied().zip(y.iter().copied()).collect(),
                ));
                peaks.push(y.iter().fold(0.0f64, |m, v| m.max(v.abs())));
            }
            for (k, h) in p
                .histories
                .iter()
                .filter(|h| h.0.starts_with("gap"))
                .enumerate()
            {
                if k == 0
                    || k + 1
                        == p.histories
                            .iter()
                            .filter(|h| h.0.starts_with("gap"))
                            .count()
                {
                    gaps.push(Series::line(
                        format!("{label}, {}", h.0),
                        h.1.iter()
                            .copied()
                            .zip(h.2.iter().map(|g| g * 1e3))
                            .collect(),
                    ));
                }
            }
        }
        let fig = if vi == 1 { "fig20" } else { "fig21" };
        line_chart(
            &out.join(format!("{fig}-{}-accel.png", name.to_lowercase())),
            &format!(
                "{name}: car midpoint acceleration, 350 km/h (cf. Fig. {})",
                if vi == 1 { 20 } else { 21 }
            ),
            "t [s]",
            "ü_v [m/s²]",
            &acc,
            None,
        )?;
        line_chart(
            &out.join(format!("gaps-{}.png", name.to_lowercase())),
            &format!("{name}: gaps of the first and last magnet, 350 km/h"),
            "t [s]",
            "h [mm]",
            &gaps,
            None,
        )?;
        let _ = writeln!(
            md,
            "![]({fig}-{}-accel.png)\n![](gaps-{}.png)\n",
            name.to_lowercase(),
            name.to_lowercase()
        );
        if peaks.len() == 2 {
            let _ = writeln!(
                md,
                "{name}: peak abs(ü_v) {:.3} m/s² without, {:.3} m/s² with the LQR ({:.0} %).\n",
                peaks[0],
                peaks[1],
                100.0 * peaks[1] / peaks[0]
            );
        }
        let reduction = if peaks.len() == 2 {
            peaks[1] / peaks[0]
        } else {
            f64::NAN
        };
        table.push((
            format!("Fig. {} {name}", if vi == 1 { 20 } else { 21 }),
            "the LQR suppresses the car's acceleration (more for EDS-MG)".into(),
            format!("peak abs(ü_v) with/without LQR = {:.2}", reduction),
            verdict(reduction < 1.0).into(),
        ));
    }
    let all: Vec<&PointResult> = results.iter().filter_map(|r| r.as_ref().ok()).collect();
    let gap_min = |vi: usize| {
        jobs.iter()
            .zip(&results)
            .filter(|(j, _)| j.vehicle == vi && j.study != Study::Tr06)
            .filter_map(|(_, r)| r.as_ref().ok())
            .map(|p| p.metrics.gap_min_m)
            .fold(f64::INFINITY, f64::min)
    };
    let _ = writeln!(
        md,
        "The PID regulates γ = i/h, i.e. the force, not the gap (NOTES #8): a steady lift makes the car drift. \
         Smallest gap over all runs: EMS-MG {:.2} mm (h0 = {:.0} mm), EDS-MG {:.2} mm (h0 = {:.0} mm); \
         runs with a contact event: {} of {}; runs in which the controller's safety logic acted (implausible \
         gap or current: fault bits, hold, ramp to the safe voltage): {} of {}. A trip is the controller's defined \
         reaction to the drift, and the acceleration peaks it causes dominate a_v,max in those runs.\n",
        gap_min(0) * 1e3,
        vehicles[0].magnets.nominal_gap_m * 1e3,
        gap_min(1) * 1e3,
        vehicles[1].magnets.nominal_gap_m * 1e3,
        contact_count(&all),
        all.len(),
        all.iter().filter(|p| p.safety_trip_s.is_some()).count(),
        all.len()
    );
    table.push((
        "EDS-MG stability".into(),
        "Table 3 gains control the EDS-MG".into(),
        format!(
            "linear model {}; {} EDS-MG runs reached contact",
            if eds_unstable {
                "unstable (NOTES #19)"
            } else {
                "stable"
            },
            contact_count(
                &jobs
                    .iter()
                    .zip(&results)
                    .filter(|(j, _)| j.vehicle == 1 && j.study != Study::Tr06)
                    .filter_map(|(_, r)| r.as_ref().ok())
                    .collect::<Vec<_>>()
            )
        ),
        verdict(!eds_unstable).into(),
    ));

    // ---- the summary table at the top -------------------------------------------------------
    let mut head = String::new();
    let _ = writeln!(head, "## The paper's claims and this run's findings\n");
    let _ = writeln!(head, "| figure | paper's claim | this run | verdict |");
    let _ = writeln!(head, "|---|---|---|---|");
    for (a, b, c, d) in &table {
        let _ = writeln!(head, "| {a} | {b} | {c} | {d} |");
    }
    let _ = writeln!(head);
    let split = md.find("## Stability").unwrap_or(md.len());
    md.insert_str(split, &head);
    let _ = writeln!(
        md,
        "\n---\nTotal wall time {:.1} s.",
        start.elapsed().as_secs_f64()
    );
    let report = out.join("REPORT.md");
    std::fs::write(&report, &md).with_context(|| format!("cannot write `{}`", report.display()))?;
    println!("{}", head.trim_end());
    println!(
        "reproduce: {} runs ({} failed) in {:.1} s; wrote {}",
        scenarios.len(),
        failures.len(),
        start.elapsed().as_secs_f64(),
        report.display()
    );
    if !failures.is_empty() {
        return Err(anyhow!(
            "{} runs failed; see {}",
            failures.len(),
            report.display()
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn correlation_of_lines() {
        let up: Vec<(f64, f64)> = (0..10).map(|i| (i as f64, 2.0 * i as f64 + 1.0)).collect();
        assert!((correlation(&up) - 1.0).abs() < 1e-12);
        let down: Vec<(f64, f64)> = (0..10).map(|i| (i as f64, -(i as f64))).collect();
        assert!((correlation(&down) + 1.0).abs() < 1e-12);
    }
}
