//! The LQR gain of Eq. 14 (closed form, NOTES #10) against a numeric solution of the continuous
//! algebraic Riccati equation for A = [[0, 1], [0, 0]], B = [0, 1/M0]ᵀ, Q = diag(k_w, 0),
//! R = k_w/χ² (Eqs. 8–12), by Newton–Kleinman iteration (each step a Lyapunov equation solved
//! through its Kronecker form). Also: the paper's factor-2 convention (Eqs. 10–11) gives the same
//! gain, and Eq. 13's Riccati matrix.

use maglev_firmware::lqr::LqrGains;
use maglev_shared::params::lqr_gains;
use nalgebra::{Matrix2, Matrix4, RowVector2, Vector2, Vector4};

struct Care {
    p: Matrix2<f64>,
    k: RowVector2<f64>,
    residual: f64,
}

/// Standard CARE Aᵀ P + P A − P B R⁻¹ Bᵀ P + Q = 0, gain K = R⁻¹ Bᵀ P (u = −K x).
fn solve_care(
    a: Matrix2<f64>,
    b: Vector2<f64>,
    q: Matrix2<f64>,
    r: f64,
    k0: RowVector2<f64>,
) -> Care {
    let mut k = k0;
    let i2 = Matrix2::<f64>::identity();
    let mut p = Matrix2::zeros();
    for _ in 0..100 {
        let ac = a - b * k;
        // (I ⊗ Acᵀ + Acᵀ ⊗ I) vec(P) = −vec(Q + Kᵀ R K)
        let lhs: Matrix4<f64> = i2.kronecker(&ac.transpose()) + ac.transpose().kronecker(&i2);
        let rhs_m = -(q + k.transpose() * k * r);
        let rhs = Vector4::new(rhs_m[(0, 0)], rhs_m[(1, 0)], rhs_m[(0, 1)], rhs_m[(1, 1)]);
        let x = lhs
            .lu()
            .solve(&rhs)
            .expect("Lyapunov system is regular for a stabilising K");
        let p_new = Matrix2::new(x[0], x[2], x[1], x[3]);
        let p_new = (p_new + p_new.transpose()) * 0.5;
        let k_new = (b.transpose() * p_new) / r;
        let done = (k_new - k).norm() <= 1e-15 * k_new.norm();
        p = p_new;
        k = k_new;
        if done {
            break;
        }
    }
    let res = a.transpose() * p + p * a - p * b * b.transpose() * p / r + q;
    Care {
        p,
        k,
        residual: res.norm() / p.norm().max(q.norm()),
    }
}

const CASES: [(f64, f64); 7] = [
    (53_000.0, 100.0), // EMS-MG, the paper's χ (Section 6.6)
    (53_000.0, 1.0e4),
    (53_000.0, 1.0e6),
    (61_000.0, 100.0), // EDS-MG mass
    (1_000.0, 1.0),
    (2.0e5, 37.0),
    (500.0, 5.0e7),
];

#[test]
fn closed_form_gain_equals_the_riccati_solution() {
    for (m0, chi) in CASES {
        for kw in [1.0, 1.0e3, 1.0e6] {
            let r = kw / (chi * chi);
            let a = Matrix2::new(0.0, 1.0, 0.0, 0.0);
            let b = Vector2::new(0.0, 1.0 / m0);
            let q = Matrix2::new(kw, 0.0, 0.0, 0.0);
            // A stabilising start: poles of s² + 2s + 1 (scaled by M0).
            let care = solve_care(a, b, q, r, RowVector2::new(m0, 2.0 * m0));
            assert!(care.residual < 1e-10, "CARE residual {:e}", care.residual);
            let (k_pos, k_vel) = lqr_gains(m0, chi);
            let rel = |x: f64, y: f64| (x - y).abs() / y.abs();
            assert!(
                rel(care.k[0], k_pos) < 1e-9,
                "M0 {m0} χ {chi} k_w {kw}: {} vs {k_pos}",
                care.k[0]
            );
            assert!(
                rel(care.k[1], k_vel) < 1e-9,
                "M0 {m0} χ {chi} k_w {kw}: {} vs {k_vel}",
                care.k[1]
            );
            // The firmware's f32 closed form.
            let g = LqrGains::closed_form(m0 as f32, chi as f32, 1e9);
            assert!(
                rel(g.k_pos_npm as f64, k_pos) < 1e-6 && rel(g.k_vel_nspm as f64, k_vel) < 1e-6
            );

            // The paper's convention (Eqs. 10–11): P' A + Aᵀ P' − ½ P' B R⁻¹ Bᵀ P' + 2Q = 0,
            // G = −½ R⁻¹ Bᵀ P'. With P' = 2 P both hold and G = −K.
            let pp = care.p * 2.0;
            let res10 =
                pp * a + a.transpose() * pp - pp * b * b.transpose() * pp * (0.5 / r) + q * 2.0;
            assert!(
                res10.norm() < 1e-9 * pp.norm(),
                "Eq. 10 residual {:e}",
                res10.norm()
            );
            let g11 = -(b.transpose() * pp) * (0.5 / r);
            assert!(rel(-g11[0], k_pos) < 1e-9 && rel(-g11[1], k_vel) < 1e-9);

            // Eq. 13: P' = 2 M0 [[·, √(k_w R)], [√(k_w R), √(2 M0 R √(k_w R))]].
            let p12 = 2.0 * m0 * (kw * r).sqrt();
            let p22 = 2.0 * m0 * (2.0 * m0 * r * (kw * r).sqrt()).sqrt();
            assert!(rel(pp[(0, 1)], p12) < 1e-9 && rel(pp[(1, 0)], p12) < 1e-9);
            assert!(rel(pp[(1, 1)], p22) < 1e-9, "{} vs {p22}", pp[(1, 1)]);
            // P'11 as derived from the (1,2) entry of Eq. 10: 2 √(2 k_w M0 √(k_w R)). Eq. 13 prints
            // 2 M0 √(√(k_w/R) k_w/M0), which is the true value divided by √(2R) (a slip: not dimensionally consistent); it
            // does not enter the gain (Eq. 11 uses only the second row of P').
            let p11 = 2.0 * (2.0 * kw * m0 * (kw * r).sqrt()).sqrt();
            assert!(rel(pp[(0, 0)], p11) < 1e-9, "{} vs {p11}", pp[(0, 0)]);
            let printed = 2.0 * m0 * ((kw / r).sqrt() * kw / m0).sqrt();
            assert!(
                rel(printed * (2.0 * r).sqrt(), p11) < 1e-9,
                "Eq. 13 (1,1) = true value / √(2R)"
            );
        }
    }
}

/// Eq. 15: the closed loop M0 ü + √(2 M0 χ) u̇ + χ u = 0 has damping ratio 1/√2 for every χ.
#[test]
fn closed_loop_damping_ratio_is_one_over_root_two() {
    for (m0, chi) in CASES {
        let (k_pos, k_vel) = lqr_gains(m0, chi);
        let zeta = k_vel / (2.0 * (k_pos * m0).sqrt());
        assert!((zeta - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
    }
}
