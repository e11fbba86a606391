//! Quasi-steady forces (Eq. 26), coefficient tables (Eq. 27) and the transition (Eq. 29).

use maglev_scenario::{CoefficientTable, VehicleConfig, WindConfig};
use maglev_wind::{Aerodynamics, CoefficientCurve, transition_factor};

fn table(a: &[f64], v: &[f64]) -> CoefficientTable {
    let mut t = CoefficientTable::default();
    for &x in a {
        t.alpha_deg.push(x);
    }
    for &x in v {
        t.value.push(x);
    }
    t
}

#[test]
fn transition_profile_values_and_c1_smoothness() {
    let lw = 300.0;
    assert_eq!(transition_factor(0.0, lw), 0.0);
    assert_eq!(transition_factor(-5.0, lw), 0.0);
    assert_eq!(transition_factor(lw, lw), 1.0);
    assert_eq!(transition_factor(2.0 * lw, lw), 1.0);
    assert!((transition_factor(0.5 * lw, lw) - 0.5).abs() < 1e-15);
    // 3s² − 2s³ at s = 0.25: 0.15625.
    assert!((transition_factor(0.25 * lw, lw) - 0.15625).abs() < 1e-15);
    // C¹: one-sided slopes agree at 0 and at L_w (both 0), slope 1.5/L_w at L_w/2.
    let h = 1e-4;
    let d = |x: f64| (transition_factor(x + h, lw) - transition_factor(x - h, lw)) / (2.0 * h);
    assert!(
        d(0.0).abs() < 1e-6 && d(lw).abs() < 1e-6,
        "{} {}",
        d(0.0),
        d(lw)
    );
    assert!((d(0.5 * lw) - 1.5 / lw).abs() < 1e-9);
    // Monotone.
    let mut prev = 0.0;
    for k in 0..=100 {
        let p = transition_factor(k as f64 * lw / 100.0, lw);
        assert!(p >= prev);
        prev = p;
    }
    // L_w = 0: sudden (Section 6.3, L_w/L = 0).
    assert_eq!(transition_factor(0.0, 0.0), 1.0);
}

#[test]
fn coefficient_interpolation_at_between_and_outside_breakpoints() {
    let c = CoefficientCurve::from_table("t", &table(&[-10.0, -0.4, 10.0], &[-0.48, 0.0, 0.5]))
        .unwrap();
    assert_eq!(c.eval(-10.0), -0.48);
    assert_eq!(c.eval(-0.4), 0.0);
    assert_eq!(c.eval(10.0), 0.5);
    assert!((c.eval(-5.2) - (-0.24)).abs() < 1e-15);
    assert!((c.eval(0.0) - 0.5 * 0.4 / 10.4).abs() < 1e-15);
    assert!((c.eval(4.8) - 0.25).abs() < 1e-15);
    // Outside: clamped to the end values.
    assert_eq!(c.eval(-30.0), -0.48);
    assert_eq!(c.eval(45.0), 0.5);
    assert!(c.eval(f64::NAN).is_nan());
}

#[test]
fn bad_tables_are_rejected_naming_the_field() {
    let wind = |lift: CoefficientTable| WindConfig {
        lift,
        ..WindConfig::default()
    };
    let v = VehicleConfig::default();
    let cases = [
        (
            table(&[0.0, -1.0, 2.0], &[0.0, 0.1, 0.2]),
            "wind.lift.alpha_deg[1]",
        ),
        (table(&[0.0, 0.0], &[0.0, 0.1]), "wind.lift.alpha_deg[1]"),
        (table(&[0.0, 1.0], &[0.0, f64::NAN]), "wind.lift.value[1]"),
        (
            table(&[0.0, f64::INFINITY], &[0.0, 1.0]),
            "wind.lift.alpha_deg[1]",
        ),
        (table(&[0.0], &[0.0]), "wind.lift"),
        (table(&[0.0, 1.0, 2.0], &[0.0, 1.0]), "wind.lift"),
    ];
    for (t, field) in cases {
        let e = Aerodynamics::new(&wind(t), &v, 25.0).unwrap_err();
        assert!(e.to_string().contains(field), "{e} should name {field}");
    }
    let e = Aerodynamics::new(&WindConfig::default(), &v, f64::NAN).unwrap_err();
    assert!(e.to_string().contains("span_length"), "{e}");
}

#[test]
fn forces_follow_eq_26_with_pitch_and_transition() {
    let wind = WindConfig {
        enabled: true,
        ..WindConfig::default()
    };
    let v = VehicleConfig::default();
    let aero = Aerodynamics::new(&wind, &v, 25.0).unwrap();
    assert_eq!(aero.transition_length_m(), 300.0);
    let speed = 300.0 / 3.6;
    let w = 1.3;
    let ur: f64 = speed + 15.0 + w;
    let q = 0.5 * 1.2 * 75.0 * ur * ur;
    // Past L_w, θ = 0: α = 0, C_y = 0.5·0.4/10.4, C_M = 0.
    let f = aero.forces(speed, 400.0, w, 0.0);
    assert!((f.lift_n - q * 0.5 * 0.4 / 10.4).abs() < 1e-9 * q);
    assert!(f.moment_nm.abs() < 1e-12);
    // θ = −0.4°: C_y = 0 (the one number the paper gives, NOTES #15).
    let f = aero.forces(speed, 400.0, w, (-0.4f64).to_radians());
    assert!(f.lift_n.abs() < 1e-9 * q);
    // θ = +5°: C_M = 0.05, M_z = q h_v C_M.
    let f = aero.forces(speed, 400.0, w, 5f64.to_radians());
    assert!((f.moment_nm - q * 1.5 * 0.05).abs() < 1e-9 * q);
    // Halfway through the transition U_r is halved: forces are a quarter.
    let f_half = aero.forces(speed, 150.0, w, 5f64.to_radians());
    assert!((f_half.moment_nm - 0.25 * q * 1.5 * 0.05).abs() < 1e-9 * q);
    // At the start: nothing.
    assert_eq!(aero.forces(speed, 0.0, w, 0.1).lift_n, 0.0);

    // Disabled wind: zero forces whatever the inputs.
    let off = Aerodynamics::new(&WindConfig::default(), &v, 25.0).unwrap();
    assert_eq!(
        off.forces(speed, 400.0, w, 0.01),
        maglev_wind::AeroForces::default()
    );
}
