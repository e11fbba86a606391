//! The design against independent computations.
use nalgebra::{DMatrix, DVector};

use super::*;

fn ems() -> Scenario {
    let mut s = Scenario::default();
    s.controller.law = maglev_scenario::LawForm::Gap;
    s
}

/// The plain Riccati recursion P ← Q + AᵀPA − AᵀPB(R + BᵀPB)⁻¹BᵀPA, iterated to its fixed
/// point: an independent check of the doubling algorithm.
fn riccati_recursion(a: &DMatrix<f64>, b: &DVector<f64>, q: &DMatrix<f64>, r: f64) -> DMatrix<f64> {
    let mut p = q.clone();
    for _ in 0..2_000_000 {
        let s = r + (b.transpose() * &p * b)[0];
        let pb = a.transpose() * &p * b;
        let next = q + a.transpose() * &p * a - &pb * pb.transpose() / s;
        let done = (&next - &p).norm() <= 1e-12 * next.norm();
        p = next;
        if done {
            break;
        }
    }
    p
}

#[test]
fn riccati_residual_and_poles() {
    for delay in [0, 1] {
        let mut s = ems();
        s.controller.gap.delay_ticks = delay;
        let d = design(&s).unwrap();
        let q = DMatrix::from_diagonal(&DVector::from_vec(d.q_diag.clone()));
        let res = lqr::residual(&d.model.a, &d.model.b, &q, d.r, &d.lqr.p);
        assert!(res < 1e-9, "residual {res}");
        let cl = lqr::closed_loop(&d.model.a, &d.model.b, &d.lqr.gain);
        for z in cl.complex_eigenvalues().iter() {
            assert!(z.norm() < 1.0 - 1e-6, "pole {z} not inside the unit circle");
        }
        // LQR margins: at least 6 dB down / up-to-2 gain and 30° phase in discrete time.
        assert!(d.margins.phase_deg > 30.0, "{:?}", d.margins);
        assert!(d.margins.gain_up > 2.0, "{:?}", d.margins);
    }
}

#[test]
fn doubling_matches_the_plain_recursion() {
    // A coarser period so the plain recursion converges in reasonable time.
    let mut s = ems();
    s.sim.control_period_s = 0.005;
    s.controller.gap.integral_hz = 0.5;
    s.controller.gap.flux_tau_s = 0.02;
    let d = design(&s).unwrap();
    let q = DMatrix::from_diagonal(&DVector::from_vec(d.q_diag.clone()));
    let p = riccati_recursion(&d.model.a, &d.model.b, &q, d.r);
    let rel = (&p - &d.lqr.p).norm() / p.norm();
    assert!(rel < 1e-6, "SDA vs recursion {rel}");
    let k = lqr::gain(&d.model.a, &d.model.b, &p, d.r);
    assert!((&k - &d.lqr.gain).norm() / k.norm() < 1e-6);
}

#[test]
fn model_matches_the_continuous_chain_for_a_held_command() {
    // With the command held, a follows the Euler flux step and v, e integrate it exactly
    // (a linear within each tick): compare with a 1000-substep integration of the same law.
    let (t, tau) = (1e-3, 0.01);
    let m = ModeModel::new(t, tau, 0).unwrap();
    let mut x = DVector::from_vec(vec![0.0, 0.001, -0.01, 0.2]);
    let u = 0.7;
    let x_model = &m.a * &x + &m.b * u;
    let (mut e, mut v, a0) = (x[1], x[2], x[3]);
    let slope = (u - a0) / tau; // dγ/dt constant over the tick
    let n = 1000;
    let h = t / n as f64;
    for i in 0..n {
        let tm = (i as f64 + 0.5) * h;
        let a = a0 + slope * tm;
        e += h * (v + 0.5 * h * a);
        v += h * a;
    }
    x[0] += t * 0.001;
    assert!((x_model[0] - x[0]).abs() < 1e-15);
    assert!((x_model[1] - e).abs() < 1e-12, "{} {e}", x_model[1]);
    assert!((x_model[2] - v).abs() < 1e-12);
    assert!((x_model[3] - (a0 + slope * t)).abs() < 1e-12);
}

#[test]
fn rail_step_settles_without_steady_error() {
    let d = design(&ems()).unwrap();
    let y = rail_step_response(&d, 30_000);
    assert!(y.last().unwrap().abs() < 1e-3, "{}", y.last().unwrap());
    // Overshoot bounded (well damped).
    let peak = y.iter().cloned().fold(f64::MIN, f64::max);
    assert!(peak < 0.5, "overshoot {peak}");
}

/// The sampled loop of one mode driven by a sinusoidal rail, written tick by tick as the
/// firmware runs it (the estimator's update of `maglev_firmware::estimator`, the command of
/// `gap_law::mode_command`, the flux-loop chain of [`ModeModel`]): the car's steady amplitude
/// over the rail's, by a least-squares fit over whole periods after the transient.
fn simulated_tracking_gain(d: &Design, tau: f64, f_e: Option<f64>, f_hz: f64) -> f64 {
    let t = d.model.period_s;
    let [ki, kg, kv, ka, kp] = d.gains;
    let l = f_e.map(|f| tracking::estimator_gains(t, f));
    let c = t / tau;
    let (mut p, mut v, mut a, mut w, mut q) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
    let (mut uh, mut vh, mut bh, mut a_prev) = (0.0f64, 0.0, 0.0, 0.0);
    let period_ticks = (1.0 / (f_hz * t)).round() as usize;
    let settle = 40_000usize.div_ceil(period_ticks) * period_ticks;
    let fit = 4 * period_ticks;
    let (mut sc, mut ss, mut cc, mut css, mut cs) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for n in 0..settle + fit {
        let ph = 2.0 * std::f64::consts::PI * (n as f64 * t * f_hz);
        let r = ph.sin();
        let e = p - r;
        let vel = match l {
            Some(l) => {
                let (net, net_prev) = (a - bh, a_prev - bh);
                let u_pred = uh + t * vh + t * t / 6.0 * (2.0 * net_prev + net);
                let v_pred = vh + t / 2.0 * (net_prev + net);
                let res = e - u_pred;
                uh = u_pred + l[0] * res;
                vh = v_pred + l[1] * res;
                bh += l[2] * res;
                vh
            }
            None => v,
        };
        a_prev = a;
        let u = -(ki * q + kg * e + kv * vel + ka * a + kp * w);
        q += t * e;
        let drive = w; // one tick of delay
        p += t * v + (t * t / 2.0 - t * t * c / 6.0) * a + t * t * c / 6.0 * drive;
        v += (t - t * c / 2.0) * a + t * c / 2.0 * drive;
        a = (1.0 - c) * a + c * drive;
        w = u;
        if n >= settle {
            // p sampled before this tick's advance is the T(z) output; re-derive it
            let p_n = e + r;
            sc += p_n * ph.cos();
            ss += p_n * ph.sin();
            cc += ph.cos() * ph.cos();
            css += ph.sin() * ph.sin();
            cs += ph.sin() * ph.cos();
        }
    }
    // p ≈ A sin + B cos: normal equations.
    let det = css * cc - cs * cs;
    let a_s = (ss * cc - sc * cs) / det;
    let b_c = (sc * css - ss * cs) / det;
    a_s.hypot(b_c)
}

#[test]
fn tracking_transfer_matches_a_tick_by_tick_simulation() {
    let mut s = Scenario::default();
    s.controller.law = maglev_scenario::LawForm::Gap;
    s.controller.estimator = maglev_scenario::EstimatorForm::Measured;
    s.controller.gap.delay_ticks = 1;
    let d = design(&s).unwrap();
    let tau = s.controller.gap.flux_tau_s;
    let f_e = s.controller.estimator_bandwidth_hz;
    let measured = tracking_loop(&s, &d);
    let ideal = TrackingLoop::new(&d, tau, 1, None);
    assert!(measured.spectral_radius() < 1.0);
    for (l, est) in [(&measured, Some(f_e)), (&ideal, None)] {
        let pk = l.peak();
        for f in [0.1, 0.25, pk.at_hz, 1.0, 3.0] {
            let model = l.response(f).norm();
            let sim = simulated_tracking_gain(&d, tau, est, f);
            assert!(
                (model - sim).abs() < 2e-3 * model.max(0.05),
                "{est:?} at {f} Hz: |T| {model} vs simulated {sim}"
            );
            assert!(sim <= pk.gain * (1.0 + 2e-3), "{sim} above the peak {pk:?}");
        }
    }
}

#[test]
fn integral_with_an_absolute_skyhook_overshoots_the_rail_at_low_frequency() {
    // T = (k_gap s + k_int)/(… + k_vel s² + k_gap s + k_int) ⇒ |T|² − 1 ≈ 2 k_vel ω²/k_int at
    // small ω, > 0 for any positive weights (docs/gap-law-measurements.md, sixth session).
    for (fg, fi, wv) in [
        (0.5, 0.15, 1.0),
        (1.0, 0.3, 1.0),
        (0.5, 0.05, 0.3),
        (0.7, 0.3, 3.0),
    ] {
        let mut s = ems();
        s.controller.gap.bandwidth_hz = fg;
        s.controller.gap.integral_hz = fi;
        s.controller.gap.skyhook_weight = wv;
        let d = design(&s).unwrap();
        let l = TrackingLoop::new(&d, s.controller.gap.flux_tau_s, 1, None);
        let [ki, _, kv, _, _] = d.gains;
        let f = 0.002;
        let w = 2.0 * std::f64::consts::PI * f;
        let excess = l.response(f).norm_sqr() - 1.0;
        let expect = 2.0 * kv * w * w / ki;
        assert!(
            (excess - expect).abs() < 0.05 * expect,
            "f_g {fg} f_i {fi} w_v {wv}: |T|² − 1 = {excess} vs 2 k_vel ω²/k_int = {expect}"
        );
        assert!(l.peak().gain > 1.05, "{:?}", l.peak());
    }
}
