//! Verification of the plant against closed-form results (issue 3). Each test compares with an
//! independent formula, so a wrong factor, sign or index makes it fail.
use maglev_plant::{ModalScheme, Plant, PlantOptions, SpanModel, SpanState};
use maglev_scenario::{LoopForm, Scenario};
use std::f64::consts::PI;

const L: f64 = 25.0;
const EI: f64 = 2.5e10;
const M: f64 = 3760.0;
const C: f64 = 15_400.0;

fn closed_form_f1() -> f64 {
    PI / (2.0 * L * L) * (EI / M).sqrt()
}

#[test]
fn modal_frequencies_table1() {
    let sp = SpanModel::new(L, EI, M, C, 20, 1e-3, ModalScheme::Exact).unwrap();
    let f = sp.frequencies_hz();
    assert!((f[0] - 6.48).abs() < 0.005, "f1 = {}", f[0]);
    for (i, fi) in f.iter().enumerate() {
        let n = (i + 1) as f64;
        assert!(
            (fi - n * n * closed_form_f1()).abs() < 1e-9 * fi,
            "mode {n}"
        );
    }
    // the step map itself propagates mode 1 at the damped frequency f1 √(1 − ζ²)
    let zeta = C / M / (2.0 * 2.0 * PI * f[0]);
    let fd = f[0] * (1.0 - zeta * zeta).sqrt();
    let prop = sp.propagated_frequencies_hz();
    assert!((prop[0] - fd).abs() < 1e-6 * fd, "{} vs {fd}", prop[0]);
    // Newmark has the known period elongation: Ω h small -> still close, but not exact
    let nm = SpanModel::new(L, EI, M, C, 20, 1e-3, ModalScheme::Newmark).unwrap();
    let pn = nm.propagated_frequencies_hz();
    assert!((pn[0] - fd).abs() / fd < 1e-3 && (pn[0] - fd).abs() / fd > 1e-7);
}

/// Frýba's modal solution for a constant force P moving at v across a damped simple beam:
/// q̈ + 2ζω q̇ + ω² q = F sin(Ωt), F = −2P/(mL), Ω = nπv/L, at rest at t = 0, free after L/v.
fn fryba_midspan(modes: usize, p: f64, v: f64, t: f64) -> f64 {
    let cm = C / M;
    let t_exit = L / v;
    let mut u = 0.0;
    for n in 1..=modes {
        let nf = n as f64;
        let w = (nf * PI / L).powi(2) * (EI / M).sqrt();
        let zeta = cm / (2.0 * w);
        let wd = w * (1.0 - zeta * zeta).sqrt();
        let om = nf * PI * v / L;
        let f = -2.0 * p / (M * L);
        let d = (w * w - om * om).powi(2) + (2.0 * zeta * w * om).powi(2);
        let c1 = 2.0 * zeta * w * om * f / d;
        let c2 = (zeta * w * c1 - f * (w * w - om * om) * om / d) / wd;
        let forced = |t: f64| -> (f64, f64) {
            let e = (-zeta * w * t).exp();
            let (s, c) = (om * t).sin_cos();
            let (sd, cd) = (wd * t).sin_cos();
            let q =
                f * ((w * w - om * om) * s - 2.0 * zeta * w * om * c) / d + e * (c1 * cd + c2 * sd);
            let qd = f * om * ((w * w - om * om) * c + 2.0 * zeta * w * om * s) / d
                + e * ((-zeta * w * c1 + wd * c2) * cd + (-zeta * w * c2 - wd * c1) * sd);
            (q, qd)
        };
        let q = if t <= t_exit {
            forced(t).0
        } else {
            let (q0, v0) = forced(t_exit);
            let tau = t - t_exit;
            let e = (-zeta * w * tau).exp();
            e * (q0 * (wd * tau).cos() + (v0 + zeta * w * q0) / wd * (wd * tau).sin())
        };
        u += q * (nf * PI / 2.0).sin();
    }
    u
}

/// Mid-span deflection history of the span model under the moving force.
fn simulate_moving_force(
    scheme: ModalScheme,
    modes: usize,
    p: f64,
    v: f64,
    h: f64,
    t_end: f64,
) -> Vec<(f64, f64)> {
    let sp = SpanModel::new(L, EI, M, C, modes, h, scheme).unwrap();
    let mut st = SpanState::at_rest(modes);
    let mut next = SpanState::at_rest(modes);
    let mut load = vec![0.0; modes];
    let mut scratch = vec![0.0; modes];
    let steps = (t_end / h).round() as usize;
    let mut out = Vec::with_capacity(steps);
    for i in 1..=steps {
        let t1 = i as f64 * h;
        load.iter_mut().for_each(|x| *x = 0.0);
        sp.add_point_load(v * t1, p, &mut load, &mut scratch);
        sp.step_into(&st, &load, &mut next);
        std::mem::swap(&mut st, &mut next);
        out.push((t1, sp.deflection_m(&st, L / 2.0, &mut scratch)));
    }
    out
}

#[test]
fn fryba_moving_constant_force_within_1_percent() {
    let f1 = closed_form_f1();
    let p = 1.0e5;
    for alpha in [0.1, 0.3, 0.6] {
        let v = alpha * 2.0 * f1 * L;
        let t_end = L / v + 0.5;
        for (scheme, tol) in [(ModalScheme::Exact, 0.01), (ModalScheme::Newmark, 0.01)] {
            let hist = simulate_moving_force(scheme, 20, p, v, 1e-3, t_end);
            let peak = hist
                .iter()
                .map(|(t, _)| fryba_midspan(20, p, v, *t).abs())
                .fold(0.0, f64::max);
            let err = hist
                .iter()
                .map(|(t, u)| (u - fryba_midspan(20, p, v, *t)).abs())
                .fold(0.0, f64::max);
            println!(
                "alpha {alpha}: {scheme:?} max error {:.3e} of peak",
                err / peak
            );
            assert!(
                err < tol * peak,
                "alpha {alpha} {scheme:?}: {err} vs {peak}"
            );
        }
    }
}

#[test]
fn undamped_free_vibration_conserves_energy() {
    for scheme in [ModalScheme::Exact, ModalScheme::Newmark] {
        let sp = SpanModel::new(L, EI, M, 0.0, 20, 1e-3, scheme).unwrap();
        let mut st = SpanState::at_rest(20);
        for n in 0..20 {
            st.q_m[n] = 1e-3 / (n + 1) as f64;
            st.qd_mps[n] = 1e-2 * ((n as f64) * 0.7).sin();
        }
        let e0 = sp.energy_j(&st);
        let mut drift: f64 = 0.0;
        for _ in 0..100_000 {
            sp.step_free(&mut st);
            drift = drift.max((sp.energy_j(&st) / e0 - 1.0).abs());
        }
        println!("{scheme:?}: energy drift over 100 s: {drift:.2e}");
        assert!(drift < 1e-9, "{scheme:?}: {drift}");
        // with damping the energy must decay (and not grow)
        let spd = SpanModel::new(L, EI, M, C, 20, 1e-3, scheme).unwrap();
        let e_start = spd.energy_j(&st);
        for _ in 0..1000 {
            spd.step_free(&mut st);
        }
        // E ~ exp(−(c/m) t) for light damping: after 1 s ≈ e^{−4.1}
        let ratio = spd.energy_j(&st) / e_start;
        println!(
            "{scheme:?}: damped energy ratio after 1 s {ratio:.3e} (e^-(c/m) = {:.3e})",
            (-C / M).exp()
        );
        if scheme == ModalScheme::Exact {
            assert!(
                ratio < 0.03 && ratio > 0.005,
                "{scheme:?} damped energy ratio {ratio}"
            );
        } else {
            // Newmark barely damps modes with ω h ≫ 1 (NOTES #20): the energy still decays
            assert!(ratio < 1.0, "{scheme:?} damped energy ratio {ratio}");
        }
    }
}

fn ems_paper(speed_kmh: f64, spans: u32, modes: u32) -> Scenario {
    let mut s = Scenario::default();
    s.speed_kmh = speed_kmh;
    s.guideway.spans = spans;
    s.guideway.modes = modes;
    s.controller.loop_form = LoopForm::Paper;
    s
}

fn run(plant: &mut Plant) {
    while !plant.is_finished() {
        match plant.advance() {
            Ok(r) if r.stop => break,
            Ok(_) => {}
            Err(e) => panic!("{e}"),
        }
    }
}

/// Static mid-span deflection of a simple beam under a downward P at a (influence line).
fn static_mid(p: f64, a: f64) -> f64 {
    let a = if a > L / 2.0 { L - a } else { a };
    -p * a * (3.0 * L * L - 4.0 * a * a) / (48.0 * EI)
}

#[test]
fn slow_car_deflects_span_as_statics() {
    let s = ems_paper(10.0, 1, 20);
    let mut plant = Plant::from_scenario(s.clone()).unwrap();
    run(&mut plant);
    let rec = plant.recording();
    let c = &rec.cols;
    let x = rec.col(c.x);
    let mid = rec.col(c.mid_disp);
    let f0 = 53_000.0 * 9.80665;
    let (mut peak, mut err): (f64, f64) = (0.0, 0.0);
    for i in 0..rec.len() {
        let mut u = 0.0;
        for k in 0..4 {
            let xk = x[i] - 12.5 + s.vehicle.magnet_positions_m[k];
            if (0.0..=L).contains(&xk) {
                // the forces the plant applied, which must also be ≈ f0/K
                let g = rec.col(c.force + k)[i];
                assert!((g / (f0 / 4.0) - 1.0).abs() < 0.01, "G = {g}");
                u += static_mid(g, xk);
            }
        }
        peak = peak.max(u.abs());
        err = err.max((mid[i] - u).abs());
    }
    println!(
        "slow car: static peak {peak:.4e} m, max deviation {:.2e}",
        err / peak
    );
    // distributed 4-magnet car centred on the span
    let centred: f64 = [3.125, 9.375, 15.625, 21.875]
        .iter()
        .map(|a| static_mid(f0 / 4.0, *a))
        .sum();
    assert!(
        (peak / centred.abs() - 1.0).abs() < 0.01,
        "{peak} vs {centred}"
    );
    assert!(err < 0.01 * peak, "{err} vs {peak}");
}

#[test]
fn mode_convergence_10_20_40() {
    let mut res = Vec::new();
    for modes in [10, 20, 40] {
        let mut plant = Plant::from_scenario(ems_paper(300.0, 4, modes).clone()).unwrap();
        run(&mut plant);
        res.push((modes, plant.metrics()));
    }
    for (n, m) in &res {
        println!(
            "{n} modes: mid_disp_max {:.5e} m, a_v_max {:.5e}, a_mid {:.4e}, a_mid<=100Hz {:.4e}",
            m.mid_disp_max_m, m.a_v_max_mps2, m.a_mid_max_mps2, m.a_mid_max_le100hz_mps2
        );
    }
    let d = |i: usize| res[i].1.mid_disp_max_m;
    assert!((d(0) / d(1) - 1.0).abs() < 0.01, "10 vs 20 modes");
    assert!((d(2) / d(1) - 1.0).abs() < 0.001, "40 vs 20 modes");
}

#[test]
fn span_crossing_has_no_spurious_jumps() {
    let s = ems_paper(300.0, 3, 20);
    let mut plant = Plant::from_scenario(s.clone()).unwrap();
    run(&mut plant);
    let rec = plant.recording();
    let c = &rec.cols;
    let x = rec.col(c.x);
    let dt = 1e-3;
    let v = 300.0 / 3.6;
    let mut crossings = 0;
    for k in 0..4 {
        let gap = rec.col(c.gap + k);
        let force = rec.col(c.force + k);
        let d = s.vehicle.magnet_positions_m[k];
        for i in 2..rec.len() - 2 {
            let xa = x[i - 1] - 12.5 + d;
            let xb = x[i] - 12.5 + d;
            // a support at 25 m or 50 m between ticks i−1 and i
            let crossed = [25.0, 50.0].iter().any(|s| xa < *s && xb >= *s);
            if !crossed {
                continue;
            }
            crossings += 1;
            let dh = |j: usize| (gap[j] - gap[j - 1]).abs();
            let neighbours = dh(i - 1).max(dh(i + 1));
            assert!(
                dh(i) <= 3.0 * neighbours + 1e-8,
                "magnet {k} gap jump {:.3e} at x = {xb:.2} (neighbours {:.3e})",
                dh(i),
                neighbours
            );
            let dg = |j: usize| (force[j] - force[j - 1]).abs();
            let ng = dg(i - 1).max(dg(i + 1));
            assert!(
                dg(i) <= 3.0 * ng + 1e-6,
                "magnet {k} force jump at x = {xb:.2}"
            );
            // the gap rate may change only by what the girder's slope kink implies: v·Δslope,
            // |slope| at a support ≤ 2 × peak deflection × π/L (first-mode bound) ·2 spans
            let peak = plant.metrics().mid_disp_max_m;
            let kink = v * dt * 4.0 * peak * PI / L;
            let d2 = ((gap[i + 1] - gap[i]) - (gap[i - 1] - gap[i - 2])).abs();
            assert!(d2 <= 2.0 * kink + 1e-8, "gap kink {d2:.3e} > {kink:.3e}");
        }
    }
    assert_eq!(crossings, 8, "each magnet crosses two supports");
}

#[test]
fn rigid_guideway_paper_loop_stays_in_equilibrium() {
    // NOTES #21: the car starts in exact equilibrium; with no excitation nothing moves
    let s = ems_paper(300.0, 2, 20);
    let mut plant = Plant::with_options(
        &s.clone().validate().expect("valid scenario"),
        PlantOptions {
            rigid_guideway: true,
            ..PlantOptions::default()
        },
    )
    .unwrap();
    run(&mut plant);
    let m = plant.metrics();
    assert!(m.a_v_max_mps2 < 1e-9, "{}", m.a_v_max_mps2);
    assert!((m.gap_min_m - 0.02).abs() < 1e-12 && (m.gap_max_m - 0.02).abs() < 1e-12);
}

fn eds_paper(speed_kmh: f64) -> Scenario {
    let mut s = ems_paper(speed_kmh, 24, 20);
    s.vehicle.magnet_positions_m.clear();
    s.vehicle.magnet_positions_m.push(12.5);
    s.vehicle.magnet_positions_m.push(-12.5);
    s.vehicle.magnet_mass_kg = 4000.0;
    s.magnets.nominal_gap_m = 0.15;
    s.controller.ki = 16.0;
    s.controller.kd = 0.036;
    s
}

/// The linearised vertical loop of NOTES #19 (rigid guideway, K identical magnets, paper law):
/// M0 ü = −(2 f0/γ0) e, Γ' ė + (K_p + R0 h0) e + K_i E = R0 γ0 u, Ė = e, integrated by RK4.
fn linear_vertical(s: &Scenario, u0: f64, t_end: f64, dt: f64) -> Vec<f64> {
    let d = maglev_scenario::VehicleDerived::from_scenario(s);
    let (m0, f0, g0) = (d.total_mass_kg, d.weight_n, d.gamma0_apm);
    let gp = d.inductance_hm + s.controller.kd;
    let (kp, ki) = (s.controller.kp, s.controller.ki);
    let (r0, h0) = (s.magnets.resistance_ohm, s.magnets.nominal_gap_m);
    let f = |x: [f64; 4]| -> [f64; 4] {
        [
            x[1],
            -(2.0 * f0 / g0) * x[2] / m0,
            (r0 * g0 * x[0] - (kp + r0 * h0) * x[2] - ki * x[3]) / gp,
            x[2],
        ]
    };
    let mut x = [u0, 0.0, 0.0, 0.0];
    let sub = 10;
    let h = dt / sub as f64;
    let mut out = vec![u0];
    for _ in 0..(t_end / dt).round() as usize {
        for _ in 0..sub {
            let k1 = f(x);
            let k2 = f(std::array::from_fn(|i| x[i] + 0.5 * h * k1[i]));
            let k3 = f(std::array::from_fn(|i| x[i] + 0.5 * h * k2[i]));
            let k4 = f(std::array::from_fn(|i| x[i] + h * k3[i]));
            for i in 0..4 {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        out.push(x[0]);
    }
    out
}

/// NOTES #19: the plant's paper loop on a rigid guideway, started from a small vertical
/// displacement, must follow the linearised loop (EMS-MG stable, EDS-MG slowly divergent,
/// +0.34 ± 1.12i: the envelope grows ≈ e^{0.34 t}).
#[test]
fn vertical_response_matches_linearised_loop() {
    for (name, mut s, u0, secs) in [
        ("ems", ems_paper(300.0, 24, 20), 1e-5, 4.0),
        ("eds", eds_paper(300.0), 1e-6, 20.0),
    ] {
        s.sim.duration_s = Some(secs);
        let mut plant = Plant::with_options(
            &s.clone().validate().expect("valid scenario"),
            PlantOptions {
                rigid_guideway: true,
                ..PlantOptions::default()
            },
        )
        .unwrap();
        plant.state.car.u_m = u0;
        for g in plant.state.gap_m.iter_mut() {
            *g += u0;
        }
        run(&mut plant);
        let rec = plant.recording();
        let u = rec.col(rec.cols.u[0]);
        let lin = linear_vertical(&s, u0, secs, 1e-3);
        let peak = lin.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        // row 0 was recorded before the perturbation was set
        let err = u
            .iter()
            .zip(lin.iter())
            .skip(1)
            .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
        // envelope growth over the last 10 s (EDS) / decay to the neutral offset (EMS)
        let late = |from: f64| {
            lin.iter()
                .skip((from * 1000.0) as usize)
                .fold(0.0f64, |m, v| m.max(v.abs()))
        };
        println!(
            "{name}: max |u| {peak:.3e} m, plant vs linear max error {:.2e} of peak, |u| max after 10 s {:.3e}",
            err / peak,
            late(secs.min(10.0) - 1.0)
        );
        assert!(err < 0.02 * peak, "{name}: {err} vs {peak}");
        if name == "eds" {
            // e^{0.34·20} ≈ 900: the 1 µm start has grown by more than two decades
            assert!(peak > 100.0 * u0, "EDS-MG should diverge: {peak}");
        } else {
            assert!(peak < 2.0 * u0, "EMS-MG should not grow: {peak}");
        }
    }
}

/// Section 3.2: F_y and M_z are evaluated at the iterated pitch (α = α0 + θ_v, Eq. 26 with the
/// table of Eq. 27); NOTES #8: the steady lift makes the force-holding loop drift upwards.
#[test]
fn aerodynamic_forces_follow_pitch_and_steady_lift_drifts_the_car() {
    let mut s = ems_paper(300.0, 24, 20);
    s.wind.enabled = true;
    s.wind.turbulence = false;
    let mut plant = Plant::from_scenario(s.clone()).unwrap();
    run(&mut plant);
    let rec = plant.recording();
    let c = &rec.cols;
    let interp = |t: &maglev_scenario::CoefficientTable, a: f64| {
        let (x, y) = (&t.alpha_deg, &t.value);
        let i = (0..x.len() - 1)
            .find(|&i| a <= x[i + 1])
            .unwrap_or(x.len() - 2);
        y[i] + (y[i + 1] - y[i]) * (a - x[i]) / (x[i + 1] - x[i])
    };
    let v = s.speed_mps();
    let lw = s.wind.transition_length_spans * s.guideway.span_length_m;
    let mut checked = 0;
    for i in (0..rec.len()).step_by(97) {
        if rec.col(c.x)[i] <= lw {
            continue;
        }
        let th = rec.col(c.theta[0])[i];
        let alpha = s.wind.alpha0_deg + th.to_degrees();
        let q = 0.5
            * s.wind.air_density_kgpm3
            * s.vehicle.top_area_m2
            * (v + s.wind.mean_speed_mps).powi(2);
        let fy = q * interp(&s.wind.lift, alpha);
        let mz = q * s.vehicle.reference_height_m * interp(&s.wind.moment, alpha);
        assert!(
            (rec.col(c.aero[0])[i] - fy).abs() < 1e-9 * fy.abs().max(1.0),
            "F_y at {i}"
        );
        assert!(
            (rec.col(c.aero[1])[i] - mz).abs() < 1e-9 * mz.abs().max(1.0),
            "M_z at {i}"
        );
        checked += 1;
    }
    assert!(checked > 10);
    let m = plant.metrics();
    let du = rec.col(c.u[1]);
    println!(
        "steady lift {:.3e} N: gap max {:.4} m, final du_v {:.3e} m/s",
        rec.col(c.aero[0])[rec.len() - 1],
        m.gap_max_m,
        du[du.len() - 1]
    );
    assert!(
        du[du.len() - 1] > 0.0 && m.gap_max_m > 0.03,
        "NOTES #8 drift"
    );
    // steady drift of the linearised loop: (K_p + R0 h0) ė + K_i e = R0 γ0 u̇ with ė = 0 and
    // (2 f0/γ0) e = F_y gives u̇ = F_y K_i / (2 f0 R0)
    let f0 = 53_000.0 * 9.80665;
    let fy = rec.col(c.aero[0])[rec.len() - 1];
    let drift = fy * s.controller.ki / (2.0 * f0 * s.magnets.resistance_ohm);
    println!(
        "drift velocity {:.4e} m/s, linear prediction {drift:.4e}",
        du[du.len() - 1]
    );
    assert!((du[du.len() - 1] / drift - 1.0).abs() < 0.05);
}

/// The control period may be sub-stepped: the car's response converges with the step
/// (Newmark is second order), so 1 and 4 sub-steps agree closely.
#[test]
fn substeps_converge() {
    let mut out = Vec::new();
    for sub in [1, 4] {
        let mut s = ems_paper(300.0, 4, 20);
        s.sim.substeps = sub;
        let mut plant = Plant::from_scenario(s.clone()).unwrap();
        run(&mut plant);
        out.push(plant.metrics());
    }
    println!(
        "substeps 1 vs 4: a_v_max {:.6e} / {:.6e}, mid disp {:.6e} / {:.6e}, a_mid<=100Hz {:.5e} / {:.5e}",
        out[0].a_v_max_mps2,
        out[1].a_v_max_mps2,
        out[0].mid_disp_max_m,
        out[1].mid_disp_max_m,
        out[0].a_mid_max_le100hz_mps2,
        out[1].a_mid_max_le100hz_mps2
    );
    assert!((out[0].a_v_max_mps2 / out[1].a_v_max_mps2 - 1.0).abs() < 0.01);
    assert!((out[0].mid_disp_max_m / out[1].mid_disp_max_m - 1.0).abs() < 1e-3);
    assert!((out[0].a_mid_max_le100hz_mps2 / out[1].a_mid_max_le100hz_mps2 - 1.0).abs() < 0.01);
}

/// NOTES #11: the paper's girder load G_k + F_y/K + M_z/d_k is selectable and recorded. With
/// a steady lift the extra F_y/K pushes the girder down by about its static effect.
#[test]
fn paper_load_form_adds_the_aerodynamic_terms() {
    let mut res = Vec::new();
    for form in [
        maglev_scenario::GuidewayLoadForm::Physical,
        maglev_scenario::GuidewayLoadForm::Paper,
    ] {
        let mut s = ems_paper(300.0, 24, 20);
        s.wind.enabled = true;
        s.wind.turbulence = false;
        s.guideway.load_form = form;
        let mut plant = Plant::from_scenario(s.clone()).unwrap();
        run(&mut plant);
        let rec = plant.recording();
        // the last span: the lift has reached its steady value (L_w = 12 L)
        let mid = rec.col(rec.cols.mid_disp + 23);
        let peak = mid.iter().fold(0.0f64, |m, v| m.min(*v));
        let lift = rec.col(rec.cols.aero[0])[rec.len() - 1];
        res.push((rec.load_form, peak, lift));
    }
    println!("{res:?}");
    assert_eq!(res[0].0, maglev_scenario::GuidewayLoadForm::Physical);
    assert_eq!(res[1].0, maglev_scenario::GuidewayLoadForm::Paper);
    // extra static deflection of F_y spread over the 4 magnets of the centred car (same
    // influence line as the weight); M_z/d_k cancels pairwise for the symmetric layout
    let extra: f64 = [3.125, 9.375, 15.625, 21.875]
        .iter()
        .map(|a| static_mid(res[1].2 / 4.0, *a))
        .sum();
    let diff = res[1].1 - res[0].1;
    assert!(
        (diff / extra - 1.0).abs() < 0.1,
        "diff {diff:.3e} vs static {extra:.3e}"
    );
}

/// Eq. 2: h_k = h0 + u_v + d_k θ_v − u_j(x_k) + r(x_k). On a rigid guideway the recorded gap
/// minus h0 + u_v + d_k θ_v is exactly the irregularity at the magnet (0 on the approach).
#[test]
fn gap_contains_the_irregularity_at_each_magnet() {
    let mut s = ems_paper(300.0, 4, 20);
    s.irregularity.enabled = true;
    let mut plant = Plant::with_options(
        &s.clone().validate().expect("valid scenario"),
        PlantOptions {
            rigid_guideway: true,
            ..PlantOptions::default()
        },
    )
    .unwrap();
    run(&mut plant);
    let rec = plant.recording();
    let c = &rec.cols;
    let mut largest: f64 = 0.0;
    for k in 0..4 {
        let d = s.vehicle.magnet_positions_m[k];
        for i in (0..rec.len()).step_by(7) {
            let x = rec.col(c.x)[i] - 12.5 + d;
            let r = plant.irregularity().at(x);
            let h = rec.col(c.gap + k)[i];
            let um = rec.col(c.disp_magnet + k)[i];
            assert!((h - (0.02 + um + r)).abs() < 1e-12, "magnet {k} tick {i}");
            if x < 0.0 {
                assert_eq!(r, 0.0);
            }
            largest = largest.max(r.abs());
        }
    }
    assert!(largest > 1e-4, "the profile should be felt: {largest}");
}
