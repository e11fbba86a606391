//! The step map of one modal equation over one plant step: exact for a load linear over the
//! step (NOTES #20) or Newmark (Section 4), and the 2×2 matrix helpers it is built with.

/// The step map of one mode: x₁ = A x₀ + b₀ f₀ + b₁ f₁ with x = (q, q̇).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct ModeMap {
    pub(super) a: [[f64; 2]; 2],
    pub(super) b0: [f64; 2],
    pub(super) b1: [f64; 2],
}

/// The entries of the modes' maps one array per entry, mode by mode: A (`a00` … `a11`), b₀ and
/// b₁ (`b0q`, `b0v`, `b1q`, `b1v`) of x₁ = A x₀ + b₀ f₀ + b₁ f₁.
#[derive(Clone, Debug, Default, PartialEq)]
pub(super) struct MapColumns {
    pub a00: Vec<f64>,
    pub a01: Vec<f64>,
    pub a10: Vec<f64>,
    pub a11: Vec<f64>,
    pub b0q: Vec<f64>,
    pub b0v: Vec<f64>,
    pub b1q: Vec<f64>,
    pub b1v: Vec<f64>,
}

impl MapColumns {
    pub(super) fn of(maps: &[ModeMap]) -> Self {
        let col = |f: fn(&ModeMap) -> f64| maps.iter().map(f).collect();
        Self {
            a00: col(|m| m.a[0][0]),
            a01: col(|m| m.a[0][1]),
            a10: col(|m| m.a[1][0]),
            a11: col(|m| m.a[1][1]),
            b0q: col(|m| m.b0[0]),
            b0v: col(|m| m.b0[1]),
            b1q: col(|m| m.b1[0]),
            b1v: col(|m| m.b1[1]),
        }
    }
}

/// exp(M h) of a 2×2 matrix by scaling and squaring with a Taylor series.
fn expm2(m: [[f64; 2]; 2], h: f64) -> [[f64; 2]; 2] {
    let mut x = [[m[0][0] * h, m[0][1] * h], [m[1][0] * h, m[1][1] * h]];
    let norm = x
        .iter()
        .map(|r| r[0].abs() + r[1].abs())
        .fold(0.0f64, f64::max);
    let mut squarings = 0u32;
    let mut scale = 1.0;
    while norm * scale > 0.25 && squarings < 200 {
        scale *= 0.5;
        squarings += 1;
    }
    for r in x.iter_mut() {
        for v in r.iter_mut() {
            *v *= scale;
        }
    }
    let mut result = [[1.0, 0.0], [0.0, 1.0]];
    let mut term = [[1.0, 0.0], [0.0, 1.0]];
    for k in 1..=24 {
        term = mul2(term, x);
        let inv = 1.0 / k as f64;
        for r in term.iter_mut() {
            for v in r.iter_mut() {
                *v *= inv;
            }
        }
        for i in 0..2 {
            for j in 0..2 {
                result[i][j] += term[i][j];
            }
        }
    }
    for _ in 0..squarings {
        result = mul2(result, result);
    }
    result
}

pub(super) fn mul2(a: [[f64; 2]; 2], b: [[f64; 2]; 2]) -> [[f64; 2]; 2] {
    [
        [
            a[0][0] * b[0][0] + a[0][1] * b[1][0],
            a[0][0] * b[0][1] + a[0][1] * b[1][1],
        ],
        [
            a[1][0] * b[0][0] + a[1][1] * b[1][0],
            a[1][0] * b[0][1] + a[1][1] * b[1][1],
        ],
    ]
}

pub(super) fn apply2(a: &[[f64; 2]; 2], x: [f64; 2]) -> [f64; 2] {
    [
        a[0][0] * x[0] + a[0][1] * x[1],
        a[1][0] * x[0] + a[1][1] * x[1],
    ]
}

impl ModeMap {
    /// Exact map for q̈ + 2ζω q̇ + ω² q = f, f linear over the step: x = x_p + z with the
    /// particular solution x_p(τ) = ((f₀ + sτ)/ω² − 2ζω s/ω⁴, s/ω²), s = (f₁ − f₀)/h.
    pub(super) fn exact(omega: f64, cm: f64, h: f64) -> Self {
        let w2 = omega * omega;
        let sigma = 0.5 * cm;
        let a = if sigma < omega {
            // underdamped: e^{Mh} = e^{−σh} [cos(ω_d h) I + sin(ω_d h)/ω_d (M + σ I)]
            let wd = (w2 - sigma * sigma).sqrt();
            let e = (-sigma * h).exp();
            let (s, c) = (wd * h).sin_cos();
            let sw = s / wd;
            [
                [e * (c + sigma * sw), e * sw],
                [-e * w2 * sw, e * (c - sigma * sw)],
            ]
        } else {
            expm2([[0.0, 1.0], [-w2, -cm]], h)
        };
        // x1 = xp(h) + A (x0 - xp(0)); xp is linear in (f0, f1).
        let xp = |f0: f64, f1: f64, tau: f64| -> [f64; 2] {
            let s = (f1 - f0) / h;
            [(f0 + s * tau) / w2 - cm * s / (w2 * w2), s / w2]
        };
        let col = |f0: f64, f1: f64| -> [f64; 2] {
            let p0 = xp(f0, f1, 0.0);
            let ph = xp(f0, f1, h);
            let ap = apply2(&a, p0);
            [ph[0] - ap[0], ph[1] - ap[1]]
        };
        Self {
            a,
            b0: col(1.0, 0.0),
            b1: col(0.0, 1.0),
        }
    }

    /// Newmark constant average acceleration, with the start acceleration taken from the
    /// modal equation at t₀: a₀ = f₀ − c q̇₀ − ω² q₀.
    pub(super) fn newmark(omega: f64, cm: f64, h: f64) -> Self {
        let k = omega * omega;
        let keff = 1.0 + cm * h / 2.0 + k * h * h / 4.0;
        // a1 = (f1 - cm (v0 + h/2 a0) - k (q0 + h v0 + h²/4 a0)) / keff, a0 = f0 - cm v0 - k q0
        // express x1 = (q1, v1) as linear in (q0, v0, f0, f1) by evaluating unit inputs.
        let step = |q0: f64, v0: f64, f0: f64, f1: f64| -> [f64; 2] {
            let a0 = f0 - cm * v0 - k * q0;
            let a1 = (f1 - cm * (v0 + h / 2.0 * a0) - k * (q0 + h * v0 + h * h / 4.0 * a0)) / keff;
            [
                q0 + h * v0 + h * h / 4.0 * (a0 + a1),
                v0 + h / 2.0 * (a0 + a1),
            ]
        };
        let cq = step(1.0, 0.0, 0.0, 0.0);
        let cv = step(0.0, 1.0, 0.0, 0.0);
        Self {
            a: [[cq[0], cv[0]], [cq[1], cv[1]]],
            b0: step(0.0, 0.0, 1.0, 0.0),
            b1: step(0.0, 0.0, 0.0, 1.0),
        }
    }
}
