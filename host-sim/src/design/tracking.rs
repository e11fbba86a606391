//! The rail → car tracking transfer of the designed loop (issue 10, the last-second mean).
//!
//! The LQR of [`super::design`] is designed with the rail at rest. With the rail moving, the gap
//! error is e = p − r (car position p, rail r under the car, both absolute, Eq. 2), the skyhook
//! acts on the *estimated* absolute velocity v̂ and the integral on e. This module writes the
//! whole sampled loop of one mode as a discrete LTI system driven by the rail,
//! X⁺ = F X + G r, p = X_p, in the firmware's own order within a tick:
//!
//! 1. sense e_n = p_n − r_n and the accelerometer a_n (the true acceleration, no bias);
//! 2. the complementary estimator ([`maglev_firmware::estimator`], third order, bandwidth f_e)
//!    updates (û, v̂, b̂) from y = e_n, a_n and a_{n−1} — or, with `estimator = None`, v̂ = v
//!    (the design model's assumption);
//! 3. u_n = −(k_int q_n + k_gap e_n + k_vel v̂_n + k_acc a_n + k_prev w_n), w_n = u_{n−1};
//! 4. q_{n+1} = q_n + T e_n and the flux-loop chain of [`super::ModeModel`] driven by w_n
//!    (one tick of delay) or by u_n (none).
//!
//! The tracking transfer is T(e^{jωT}) = C (e^{jωT} I − F)⁻¹ G. Below the estimator's
//! bandwidth v̂ follows the gap rate, so the skyhook turns into a damper on the gap there.
//! |T| > 1 is the car overshooting the rail's waves: that error is what the per-magnet mean
//! over the last second carries (docs/gap-law-measurements.md, sixth session).

use nalgebra::{Complex, DMatrix, DVector};

use super::Design;

// State indices: car position, velocity, acceleration, the command acting this tick (u⁻),
// ∫e, the estimator's (û, v̂, b̂) of the previous tick, the previous accelerometer reading.
const P: usize = 0;
const V: usize = 1;
const A: usize = 2;
const W: usize = 3;
const Q: usize = 4;
const UH: usize = 5;
const VH: usize = 6;
const BH: usize = 7;
const AP: usize = 8;
// The rail-reference option's states: the previous gap error and the two low-pass stages.
const EP: usize = 9;
const R1: usize = 10;
const R2: usize = 11;
/// States.
const N: usize = 12;
/// The rail's column of an affine row.
const R: usize = N;

/// The closed loop of one mode driven by the rail (module docs).
#[derive(Clone, Debug)]
pub struct TrackingLoop {
    /// X⁺ = F X + G r.
    pub f: DMatrix<f64>,
    /// Rail input column.
    pub g: DVector<f64>,
    /// Control period [s].
    pub period_s: f64,
}

/// The complementary estimator's correction gains L = (L_u, L_v, L_b) for bandwidth
/// `bandwidth_hz` at period `period_s` (triple pole at e^{−2π f T}; the firmware's formula in
/// f64, `maglev_firmware::estimator::VerticalEstimator::new`).
pub fn estimator_gains(period_s: f64, bandwidth_hz: f64) -> [f64; 3] {
    let t = period_s;
    let q = -(-2.0 * core::f64::consts::PI * bandwidth_hz * t).exp_m1();
    let (l1, l2, l3) = (
        3.0 * q,
        (3.0 * q * q - 0.5 * q * q * q) / t,
        -q * q * q / (t * t),
    );
    [l1 - t * l2 - 0.5 * t * t * l3, l2 + t * l3, l3]
}

type Row = DVector<f64>;

fn unit(i: usize) -> Row {
    let mut r = DVector::zeros(N + 1);
    r[i] = 1.0;
    r
}

impl TrackingLoop {
    /// The loop of design `d` with the gains `gains` (firmware order), flux time constant
    /// `tau_s`, `delay_ticks` (0 or 1) and the estimator's bandwidth (None: ideal velocity).
    pub fn new(d: &Design, tau_s: f64, delay_ticks: u32, estimator_hz: Option<f64>) -> Self {
        Self::with_reference(d, tau_s, delay_ticks, estimator_hz, None)
    }

    /// The same loop with a *rail reference* at `reference_hz` (None: none, the law as it
    /// is): the rail's velocity estimate ṙ̂ = v̂ − ė (ė a backward difference) through two
    /// first-order low-passes ρ₁, ρ₂ at f_c (critically damped, F(s) = ω_c²/(s + ω_c)²) gives
    /// the reference velocity v_ref = ρ₂ = F ṙ̂ and acceleration a_ref = ω_c (ρ₁ − ρ₂) = F s ṙ̂;
    /// the command becomes u = (1 + k_acc + k_prev) a_ref − (k_int q + k_gap e +
    /// k_vel (v̂ − v_ref) + k_acc a + k_prev u⁻). In continuous time, with the ideal velocity,
    /// T = 1 − (1 − F)(g s³ + k_vel s²)/D (g = 1 + k_acc + k_prev, D the loop's characteristic
    /// polynomial): close to 1 only where F is, f ≪ f_c, and the law's own T above f_c. A
    /// design study (docs/gap-law-measurements.md, sixth session), not in the firmware.
    pub fn with_reference(
        d: &Design,
        tau_s: f64,
        delay_ticks: u32,
        estimator_hz: Option<f64>,
        reference_hz: Option<f64>,
    ) -> Self {
        let t = d.model.period_s;
        let [ki, kg, kv, ka, kp] = d.gains;
        let e = unit(P) - unit(R);
        // 2. the estimator's update from y = e, a_n, a_{n−1}
        let net = unit(A) - unit(BH);
        let net_prev = unit(AP) - unit(BH);
        let u_pred = unit(UH) + unit(VH) * t + (net_prev * 2.0 + &net) * (t * t / 6.0);
        let v_pred = unit(VH) + (&net + unit(AP) - unit(BH)) * (t / 2.0);
        let res = &e - &u_pred;
        let (uh, vh, bh, vel) = match estimator_hz {
            Some(f) => {
                let l = estimator_gains(t, f);
                let vh = &v_pred + &res * l[1];
                (
                    &u_pred + &res * l[0],
                    vh.clone(),
                    unit(BH) + &res * l[2],
                    vh,
                )
            }
            None => (unit(UH), unit(VH), unit(BH), unit(V)),
        };
        // 3. the rail reference and the command
        let (r1, r2, v_ref, a_ref) = match reference_hz {
            Some(fc) => {
                let wc = 2.0 * core::f64::consts::PI * fc;
                let alpha = -(-wc * t).exp_m1();
                let e_dot = (&e - unit(EP)) / t;
                let rail_vel = &vel - e_dot;
                let r1 = unit(R1) + (rail_vel - unit(R1)) * alpha;
                let r2 = unit(R2) + (&r1 - unit(R2)) * alpha;
                let a_ref = (&r1 - &r2) * wc;
                (r1, r2.clone(), r2, a_ref)
            }
            None => {
                let z = DVector::zeros(N + 1);
                (z.clone(), z.clone(), z.clone(), z)
            }
        };
        let u = -(unit(Q) * ki + &e * kg + (vel - v_ref) * kv + unit(A) * ka + unit(W) * kp)
            + a_ref * (1.0 + ka + kp);
        // 4. integral and the flux-loop chain
        let c = t / tau_s;
        let drive = if delay_ticks == 1 { unit(W) } else { u.clone() };
        let p = unit(P)
            + unit(V) * t
            + unit(A) * (t * t / 2.0 - t * t * c / 6.0)
            + &drive * (t * t * c / 6.0);
        let v = unit(V) + unit(A) * (t - t * c / 2.0) + &drive * (t * c / 2.0);
        let a = unit(A) * (1.0 - c) + &drive * c;
        let rows = [
            (P, p),
            (V, v),
            (A, a),
            (W, u),
            (Q, unit(Q) + &e * t),
            (UH, uh),
            (VH, vh),
            (BH, bh),
            (AP, unit(A)),
            (EP, e.clone()),
            (R1, r1),
            (R2, r2),
        ];
        let mut f = DMatrix::zeros(N, N);
        let mut g = DVector::zeros(N);
        for (i, row) in rows {
            for j in 0..N {
                f[(i, j)] = row[j];
            }
            g[i] = row[R];
        }
        Self { f, g, period_s: t }
    }

    /// T(e^{jωT}) at `f_hz`: car position over rail position.
    pub fn response(&self, f_hz: f64) -> Complex<f64> {
        let z = Complex::from_polar(1.0, 2.0 * core::f64::consts::PI * f_hz * self.period_s);
        let m = DMatrix::<Complex<f64>>::from_fn(N, N, |i, j| {
            let d = if i == j { z } else { Complex::new(0.0, 0.0) };
            d - Complex::new(self.f[(i, j)], 0.0)
        });
        let g = self.g.map(|x| Complex::new(x, 0.0));
        m.lu()
            .solve(&g)
            .map(|x| x[P])
            .unwrap_or(Complex::new(f64::NAN, f64::NAN))
    }

    /// The largest |T| over 1 mHz – 20 Hz (logarithmic sweep, 2000 points) and where.
    pub fn peak(&self) -> TrackingPeak {
        let (lo, hi, n) = (1e-3f64, 20.0f64, 2000);
        let mut best = TrackingPeak {
            gain: 0.0,
            at_hz: lo,
        };
        for i in 0..=n {
            let f = lo * (hi / lo).powf(i as f64 / n as f64);
            let g = self.response(f).norm();
            if g > best.gain {
                best = TrackingPeak { gain: g, at_hz: f };
            }
        }
        best
    }

    /// Spectral radius of F (< 1: the loop with its estimator is stable).
    pub fn spectral_radius(&self) -> f64 {
        self.f
            .complex_eigenvalues()
            .iter()
            .fold(0.0f64, |m, z| m.max(z.norm()))
    }
}

/// The peak of |T(f)|.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackingPeak {
    /// max |T| [-].
    pub gain: f64,
    /// Where [Hz].
    pub at_hz: f64,
}
