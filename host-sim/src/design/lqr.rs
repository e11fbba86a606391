//! The discrete algebraic Riccati equation P = Q + AᵀPA − AᵀPB (R + BᵀPB)⁻¹ BᵀPA for one
//! input, solved by the structured doubling algorithm (quadratic convergence, no eigenvector
//! computation), and the LQR gain K = (R + BᵀPB)⁻¹ BᵀPA (u = −K x).

use nalgebra::{DMatrix, DVector};

use super::DesignError;

/// A solved LQR problem.
#[derive(Clone, Debug)]
pub struct Lqr {
    /// The stabilising solution P of the DARE.
    pub p: DMatrix<f64>,
    /// The gain K (u = −Kᵀ·x as a column vector).
    pub gain: DVector<f64>,
    /// Doublings the solver needed.
    pub iterations: usize,
}

/// Solve the DARE for (A, B, Q, R) and return P and K (module docs).
pub fn dare(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    q: &DMatrix<f64>,
    r: f64,
) -> Result<Lqr, DesignError> {
    let n = a.nrows();
    let eye = DMatrix::<f64>::identity(n, n);
    // SDA: A_0 = A, G_0 = B R⁻¹ Bᵀ, H_0 = Q;
    // W = I + G H; A⁺ = A W⁻¹ A; G⁺ = G + A W⁻¹ G Aᵀ; H⁺ = H + Aᵀ H W⁻¹ A; H → P.
    let mut ak = a.clone();
    let mut gk = b * b.transpose() / r;
    let mut hk = q.clone();
    for it in 1..=60 {
        let w = &eye + &gk * &hk;
        let w_inv = w.try_inverse().ok_or(DesignError::Singular)?;
        let a_next = &ak * &w_inv * &ak;
        let g_next = &gk + &ak * &w_inv * &gk * ak.transpose();
        let h_next = &hk + ak.transpose() * &hk * &w_inv * &ak;
        let change = (&h_next - &hk).norm() / h_next.norm().max(f64::MIN_POSITIVE);
        ak = a_next;
        gk = g_next;
        hk = h_next;
        if change < 1e-13 {
            let p = (&hk + hk.transpose()) * 0.5;
            let gain = gain(a, b, &p, r);
            return Ok(Lqr {
                p,
                gain,
                iterations: it,
            });
        }
    }
    Err(DesignError::NoConvergence(60))
}

/// K = (R + BᵀPB)⁻¹ BᵀPA as a column vector.
pub fn gain(a: &DMatrix<f64>, b: &DVector<f64>, p: &DMatrix<f64>, r: f64) -> DVector<f64> {
    let s = r + (b.transpose() * p * b)[0];
    (a.transpose() * p * b) / s
}

/// The DARE residual Q + AᵀPA − AᵀPB (R + BᵀPB)⁻¹ BᵀPA − P (Frobenius norm relative to ‖P‖).
pub fn residual(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    q: &DMatrix<f64>,
    r: f64,
    p: &DMatrix<f64>,
) -> f64 {
    let s = r + (b.transpose() * p * b)[0];
    let pb = a.transpose() * p * b;
    let res = q + a.transpose() * p * a - &pb * pb.transpose() / s - p;
    res.norm() / p.norm()
}

/// Closed-loop matrix A − B Kᵀ.
pub fn closed_loop(a: &DMatrix<f64>, b: &DVector<f64>, k: &DVector<f64>) -> DMatrix<f64> {
    a - b * k.transpose()
}
