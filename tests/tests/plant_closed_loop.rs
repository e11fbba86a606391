//! Closed loop with the Table 3 gains on a smooth guideway in calm air (issue 3): the firmware
//! `Controller` sampled at 1 kHz with a zero-order hold, and the paper's continuous law inside
//! the plant, EMS-MG and EDS-MG at 300 km/h over the 24 spans of Table 1.
use maglev_firmware::Controller;
use maglev_plant::{EventKind, Metrics, Plant};
use maglev_scenario::ValidScenario;
use maglev_tests::hil_config;

fn scenario(file: &str, sets: &[&str]) -> ValidScenario {
    let mut all: Vec<String> = vec![
        "irregularity.enabled=false".into(),
        "wind.enabled=false".into(),
        "speed_kmh=300".into(),
        // Table 3's gains: the paper's law (issue 10 made the gap law the files' default).
        "controller.law=paper".into(),
        "controller.estimator=ideal".into(),
    ];
    all.extend(sets.iter().map(|s| s.to_string()));
    maglev_host_sim::scenario::load(&hil_config(file), &all).unwrap()
}

/// Run to the end (or to a stopping event) and return the plant.
fn run(s: &ValidScenario) -> Plant {
    let mut plant = Plant::new(s).unwrap();
    let sampled = s.controller.loop_form == maglev_scenario::LoopForm::Sampled;
    let mut ctrl = Controller::new(maglev_scenario::controller_params(s));
    while !plant.is_finished() {
        if sampled {
            let cmd = ctrl.step(&plant.sense());
            plant.apply(&cmd);
        }
        match plant.advance() {
            Ok(r) if r.stop => break,
            Ok(_) => {}
            Err(e) => panic!("{e}"),
        }
    }
    plant
}

fn kinds(m: &Metrics) -> Vec<EventKind> {
    m.events.iter().map(|e| e.kind).collect()
}

fn levitated_and_bounded(name: &str, plant: &Plant, h0: f64, a_bound: f64) -> Metrics {
    let m = plant.metrics();
    println!(
        "{name}: ticks {} a_v_max {:.4e} m/s² a_mid(car) {:.4e} gap [{:.5}, {:.5}] m, \
         mid-span disp {:.3e} m, acc {:.3e} (≤100 Hz {:.3e}) m/s², events {:?}",
        m.ticks,
        m.a_v_max_mps2,
        m.a_car_mid_max_mps2,
        m.gap_min_m,
        m.gap_max_m,
        m.mid_disp_max_m,
        m.a_mid_max_mps2,
        m.a_mid_max_le100hz_mps2,
        kinds(&m)
    );
    assert_eq!(
        m.ticks as u32,
        plant.total_ticks(),
        "{name}: the run must reach t_end"
    );
    assert!(
        m.events
            .iter()
            .all(|e| !matches!(e.kind, EventKind::Contact | EventKind::NonFinite)),
        "{name}: {:?}",
        m.events
    );
    assert!(m.a_v_max_mps2.is_finite() && m.a_v_max_mps2 > 0.0 && m.a_v_max_mps2 < a_bound);
    assert!(
        m.gap_min_m > 0.5 * h0 && m.gap_max_m < 1.5 * h0,
        "{name}: gap"
    );
    // the girder deflects by the static order of magnitude, P L³/(48 EI) ≈ 6.8 mm for the whole
    // weight at mid-span, and no more than twice that
    assert!(
        m.mid_disp_max_m > 2e-3 && m.mid_disp_max_m < 1.4e-2,
        "{name}: deflection"
    );
    m
}

#[test]
fn ems_mg_300kmh_sampled_and_paper_stay_levitated() {
    let paper = run(&scenario("ems-mg.toml", &["controller.loop=paper"]));
    let sampled = run(&scenario("ems-mg.toml", &["controller.loop=sampled"]));
    let mp = levitated_and_bounded("EMS-MG paper", &paper, 0.02, 0.5);
    let ms = levitated_and_bounded("EMS-MG sampled", &sampled, 0.02, 0.5);
    // sampling at 1 kHz with a hold changes the loop only slightly (NOTES #9)
    let rp = paper.recording();
    let rs = sampled.recording();
    let gp = rp.col(rp.cols.gap);
    let gs = rs.col(rs.cols.gap);
    let dev = gp
        .iter()
        .zip(gs.iter())
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    let excursion = mp.gap_max_m - mp.gap_min_m;
    println!(
        "EMS-MG sampled vs paper: gap difference {dev:.3e} m of excursion {excursion:.3e} m, \
         a_v_max {:.4e} vs {:.4e}",
        ms.a_v_max_mps2, mp.a_v_max_mps2
    );
    assert!(
        dev < 0.1 * excursion,
        "sampled and paper loops differ too much"
    );
    assert!((ms.a_v_max_mps2 / mp.a_v_max_mps2 - 1.0).abs() < 0.25);
}

/// EDS-MG: NOTES #19 says the literal loop is slowly divergent (+0.34 ± 1.12i). At 300 km/h the
/// 24-span run lasts 7.5 s: the car stays levitated, but the pitch already grows (the pitch
/// mode, ≈ +0.54 ± 1.34i, diverges fastest); at 150 km/h (15.3 s) the same loop reaches contact.
#[test]
fn eds_mg_300kmh_levitates_but_the_literal_loop_diverges() {
    let paper = run(&scenario("eds-mg.toml", &["controller.loop=paper"]));
    let sampled = run(&scenario("eds-mg.toml", &["controller.loop=sampled"]));
    levitated_and_bounded("EDS-MG paper", &paper, 0.15, 0.5);
    levitated_and_bounded("EDS-MG sampled", &sampled, 0.15, 0.5);

    // the gap excursion grows: last third of the run vs first third
    let r = paper.recording();
    let u = r.col(r.cols.u[0]);
    let th = r.col(r.cols.theta[0]);
    let n = u.len();
    let dev = |x: &[f64], a: usize, b: usize| x[a..b].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let (early, late) = (dev(th, 0, n / 3), dev(th, 2 * n / 3, n));
    println!(
        "EDS-MG paper: |θ_v| max first third {early:.3e} rad, last third {late:.3e} rad; \
         |u_v| {:.3e} m, {:.3e} m",
        dev(u, 0, n / 3),
        dev(u, 2 * n / 3, n)
    );
    // the pitch mode (+0.54 ± 1.34i) grows ≈ e^{0.54 · 5 s} ≈ 15× between the thirds
    assert!(late > 5.0 * early, "the divergent pitch mode should show");

    let slow = run(&scenario(
        "eds-mg.toml",
        &["controller.loop=paper", "speed_kmh=150"],
    ));
    let m = slow.metrics();
    let contact = m.events.iter().find(|e| e.kind == EventKind::Contact);
    println!(
        "EDS-MG paper at 150 km/h: {} of {} ticks, first contact {:?}",
        m.ticks,
        slow.total_ticks(),
        contact
    );
    assert!(
        contact.is_some(),
        "NOTES #19: the literal EDS-MG loop reaches contact"
    );
    assert!(slow.is_finished() && (m.ticks as u32) < slow.total_ticks());
}

/// Section 6.6: with the LQR actuator (χ = 100) the paper loop inside the plant and the
/// firmware's sampled LQR (ideal state) must agree, and the actuator must act (g_max > 0).
#[test]
fn lqr_actuator_agrees_between_paper_and_sampled_loops() {
    for file in ["ems-mg.toml", "eds-mg.toml"] {
        let paper = run(&scenario(
            file,
            &["controller.loop=paper", "controller.lqr.chi=100"],
        ));
        let sampled = run(&scenario(
            file,
            &[
                "controller.loop=sampled",
                "controller.lqr.chi=100",
                "controller.estimator=ideal",
            ],
        ));
        let (mp, ms) = (paper.metrics(), sampled.metrics());
        println!(
            "{file} chi=100: g_max/f0 paper {:.4e} sampled {:.4e}; a_v_max paper {:.4e} sampled {:.4e}",
            mp.g_max_over_f0, ms.g_max_over_f0, mp.a_v_max_mps2, ms.a_v_max_mps2
        );
        assert!(mp.g_max_over_f0 > 0.0 && mp.g_max_over_f0 < 0.01);
        assert!(
            (ms.g_max_over_f0 / mp.g_max_over_f0 - 1.0).abs() < 0.05,
            "{file}: g_max"
        );
        assert!(
            (ms.a_v_max_mps2 / mp.a_v_max_mps2 - 1.0).abs() < 0.25,
            "{file}: a_v_max"
        );
        // the recorded force is the law g = −(χ u_v + √(2 M0 χ) u̇_v) of Eq. 14
        let r = paper.recording();
        let m0 = maglev_scenario::VehicleDerived::from_scenario(&scenario(file, &[])).total_mass_kg;
        let kv = (2.0 * m0 * 100.0f64).sqrt();
        for i in (1..r.len()).step_by(501) {
            let g = -(100.0 * r.col(r.cols.u[0])[i] + kv * r.col(r.cols.u[1])[i]);
            assert!((r.col(r.cols.lqr)[i] - g).abs() < 1e-9 * g.abs().max(1.0));
        }
    }
}
