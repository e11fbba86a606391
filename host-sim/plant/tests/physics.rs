//! Verification of the plant against closed-form results (issue 3). Each test compares with an
//! independent formula, so a wrong factor, sign or index makes it fail.
use maglev_plant::{ModalScheme, Plant, PlantOptions, SpanModel, SpanState};
use maglev_shared::config::{LoopForm, Scenario};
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
    let mut plant = Plant::new(&s).unwrap();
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
        let mut plant = Plant::new(&ems_paper(300.0, 4, modes)).unwrap();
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
    let mut plant = Plant::new(&s).unwrap();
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
        &s,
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
