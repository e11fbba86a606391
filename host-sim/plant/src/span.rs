//! One simply supported guideway span in Galerkin sine modes (Eqs. 18–22).
//!
//! u_j(x, t) = Σ_n q_n(t) sin(nπx/L) (Eq. 20) and, per mode (Eq. 21 divided by m),
//! q̈_n + (c/m) q̇_n + ω_n² q_n = f_n(t),  f_n = p_n/m = −(2/(m L)) Σ_k P_k sin(nπ ξ_k/L) (Eq. 22),
//! with ω_n = (nπ/L)² √(EI/m) and P_k the downward load of magnet k at local position ξ_k.
//!
//! Each modal equation is advanced over a step of length h by a fixed linear map
//! x₁ = A x₀ + b₀ f(t₀) + b₁ f(t₀+h) of the modal state x = (q, q̇). Two schemes are offered:
//! [`ModalScheme::Exact`] integrates the modal equation exactly for a load that varies linearly
//! over the step (NOTES #20: no period error, no artificial damping even for the 2.6 kHz modes);
//! [`ModalScheme::Newmark`] is the constant-average-acceleration Newmark rule of Section 4.

/// How each modal equation is advanced over one plant step (NOTES #20).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum ModalScheme {
    /// Exact solution of the modal equation for a load linear over the step (default).
    #[default]
    Exact,
    /// Newmark constant average acceleration (γ = 1/2, β = 1/4), as in Section 4.
    Newmark,
}

/// The step map of one mode: x₁ = A x₀ + b₀ f₀ + b₁ f₁ with x = (q, q̇).
#[derive(Clone, Copy, Debug, PartialEq)]
struct ModeMap {
    a: [[f64; 2]; 2],
    b0: [f64; 2],
    b1: [f64; 2],
}

/// The modal model of one span: frequencies, damping and the per-mode step maps (Eqs. 20–22).
#[derive(Clone, Debug)]
pub struct SpanModel {
    /// Span length L [m].
    pub length_m: f64,
    /// Mass per unit length m [kg/m].
    pub mass_per_m_kgpm: f64,
    /// ω_n = (nπ/L)² √(EI/m) [rad/s], n = 1.. (Eq. 21).
    pub omega_radps: Vec<f64>,
    /// ω_n² [rad²/s²] (the stiffness term of Eq. 21, squared once here).
    omega_sq: Vec<f64>,
    /// c/m [1/s] (Eq. 21; the same for every mode).
    pub damping_per_mass_ps: f64,
    /// Plant step h [s].
    pub step_s: f64,
    /// The scheme the maps were built for.
    pub scheme: ModalScheme,
    maps: Vec<ModeMap>,
    /// sin(nπ/2): the mode shapes at mid-span.
    mid_shape: Vec<f64>,
}

/// The state of one span: modal displacements and velocities, and the modal load per unit
/// mass f_n at the state's time (Eqs. 21–22).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SpanState {
    /// q_n [m].
    pub q_m: Vec<f64>,
    /// dq_n/dt [m/s].
    pub qd_mps: Vec<f64>,
    /// f_n = p_n/m [m/s²] acting now.
    pub load_mps2: Vec<f64>,
}

impl SpanState {
    /// A span at rest, unloaded, with `modes` modes.
    pub fn at_rest(modes: usize) -> Self {
        Self {
            q_m: vec![0.0; modes],
            qd_mps: vec![0.0; modes],
            load_mps2: vec![0.0; modes],
        }
    }
}

/// Fill `out[n-1] = sin(nθ)` for n = 1..=out.len() by the Chebyshev recurrence.
#[inline]
pub fn sines(theta: f64, out: &mut [f64]) {
    let (s1, c1) = theta.sin_cos();
    let two_c = 2.0 * c1;
    let mut prev = 0.0;
    let mut cur = s1;
    for o in out.iter_mut() {
        *o = cur;
        let next = two_c * cur - prev;
        prev = cur;
        cur = next;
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

fn mul2(a: [[f64; 2]; 2], b: [[f64; 2]; 2]) -> [[f64; 2]; 2] {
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

fn apply2(a: &[[f64; 2]; 2], x: [f64; 2]) -> [f64; 2] {
    [
        a[0][0] * x[0] + a[0][1] * x[1],
        a[1][0] * x[0] + a[1][1] * x[1],
    ]
}

impl ModeMap {
    /// Exact map for q̈ + 2ζω q̇ + ω² q = f, f linear over the step: x = x_p + z with the
    /// particular solution x_p(τ) = ((f₀ + sτ)/ω² − 2ζω s/ω⁴, s/ω²), s = (f₁ − f₀)/h.
    fn exact(omega: f64, cm: f64, h: f64) -> Self {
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
    fn newmark(omega: f64, cm: f64, h: f64) -> Self {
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

impl SpanModel {
    /// Build the modal model of a span with `modes` sine modes, advanced by steps of `step_s`.
    /// Fails when a parameter is not positive and finite.
    pub fn new(
        length_m: f64,
        flexural_rigidity_nm2: f64,
        mass_per_m_kgpm: f64,
        damping_nspm2: f64,
        modes: usize,
        step_s: f64,
        scheme: ModalScheme,
    ) -> Result<Self, crate::PlantError> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !(pos(length_m)
            && pos(flexural_rigidity_nm2)
            && pos(mass_per_m_kgpm)
            && pos(step_s)
            && damping_nspm2.is_finite()
            && damping_nspm2 >= 0.0
            && modes >= 1)
        {
            return Err(crate::Unusable::SpanModel {
                length_m,
                flexural_rigidity_nm2,
                mass_per_m_kgpm,
                damping_nspm2,
                modes,
                step_s,
            }
            .into());
        }
        let root = (flexural_rigidity_nm2 / mass_per_m_kgpm).sqrt();
        let cm = damping_nspm2 / mass_per_m_kgpm;
        let omega: Vec<f64> = (1..=modes)
            .map(|n| {
                let k = n as f64 * core::f64::consts::PI / length_m;
                k * k * root
            })
            .collect();
        let maps = omega
            .iter()
            .map(|&w| match scheme {
                ModalScheme::Exact => ModeMap::exact(w, cm, step_s),
                ModalScheme::Newmark => ModeMap::newmark(w, cm, step_s),
            })
            .collect();
        let mid_shape = (1..=modes)
            .map(|n| match n % 4 {
                1 => 1.0,
                3 => -1.0,
                _ => 0.0,
            })
            .collect();
        let omega_sq = omega.iter().map(|w| w * w).collect();
        Ok(Self {
            length_m,
            mass_per_m_kgpm,
            omega_radps: omega,
            omega_sq,
            damping_per_mass_ps: cm,
            step_s,
            scheme,
            maps,
            mid_shape,
        })
    }

    /// Number of modes.
    pub fn modes(&self) -> usize {
        self.omega_radps.len()
    }

    /// Undamped natural frequencies f_n = ω_n/2π [Hz] (Eq. 21).
    pub fn frequencies_hz(&self) -> Vec<f64> {
        self.omega_radps
            .iter()
            .map(|w| w / (2.0 * core::f64::consts::PI))
            .collect()
    }

    /// Damped frequency of each mode as the step map itself propagates it [Hz]: the argument of
    /// the eigenvalues of A divided by 2π h (aliased above the Nyquist rate 1/(2h)).
    pub fn propagated_frequencies_hz(&self) -> Vec<f64> {
        self.maps
            .iter()
            .map(|m| {
                let tr = m.a[0][0] + m.a[1][1];
                let det = m.a[0][0] * m.a[1][1] - m.a[0][1] * m.a[1][0];
                // eigenvalues r e^{±iφ}: r² = det, 2 r cos φ = tr
                let r = det.max(0.0).sqrt();
                let c = if r > 0.0 {
                    (tr / (2.0 * r)).clamp(-1.0, 1.0)
                } else {
                    1.0
                };
                c.acos() / (2.0 * core::f64::consts::PI * self.step_s)
            })
            .collect()
    }

    /// Add the modal load per unit mass of a downward force `force_n` at local position
    /// `x_local_m` (0..L) to `load`: f_n −= (2/(m L)) P sin(nπξ/L) (Eq. 22). `scratch` needs
    /// `modes()` entries.
    #[inline]
    pub fn add_point_load(
        &self,
        x_local_m: f64,
        force_n: f64,
        load: &mut [f64],
        scratch: &mut [f64],
    ) {
        if !(0.0..=self.length_m).contains(&x_local_m) {
            return;
        }
        sines(
            core::f64::consts::PI * x_local_m / self.length_m,
            &mut scratch[..load.len()],
        );
        let k = -2.0 * force_n / (self.mass_per_m_kgpm * self.length_m);
        for (l, s) in load.iter_mut().zip(scratch.iter()) {
            *l += k * s;
        }
    }

    /// Advance `state` by one step to the new modal load `load_end` (per unit mass) at the end
    /// of the step; `state.load_mps2` is the load at the start. Writes the end state to `out`.
    #[inline]
    #[allow(clippy::needless_range_loop)]
    pub fn step_into(&self, state: &SpanState, load_end: &[f64], out: &mut SpanState) {
        for n in 0..self.maps.len() {
            let m = &self.maps[n];
            let q = state.q_m[n];
            let v = state.qd_mps[n];
            let f0 = state.load_mps2[n];
            let f1 = load_end[n];
            out.q_m[n] = m.a[0][0] * q + m.a[0][1] * v + m.b0[0] * f0 + m.b1[0] * f1;
            out.qd_mps[n] = m.a[1][0] * q + m.a[1][1] * v + m.b0[1] * f0 + m.b1[1] * f1;
            out.load_mps2[n] = f1;
        }
    }

    /// The part of [`SpanModel::step_into`] that does not depend on the end load,
    /// A x₀ + b₀ f₀, into `unforced` (q and q̇; its loads untouched). The iteration computes it
    /// once per step and [`SpanModel::forced_step`] adds b₁ f₁ per trial load.
    #[inline]
    pub fn unforced_step(&self, state: &SpanState, unforced: &mut SpanState) {
        let n = self.maps.len();
        let (q0, v0, f0) = (&state.q_m[..n], &state.qd_mps[..n], &state.load_mps2[..n]);
        let (q1, v1) = (&mut unforced.q_m[..n], &mut unforced.qd_mps[..n]);
        for (i, m) in self.maps.iter().enumerate() {
            q1[i] = m.a[0][0] * q0[i] + m.a[0][1] * v0[i] + m.b0[0] * f0[i];
            v1[i] = m.a[1][0] * q0[i] + m.a[1][1] * v0[i] + m.b0[1] * f0[i];
        }
    }

    /// [`SpanModel::step_into`] from its unforced part: x₁ = (A x₀ + b₀ f₀) + b₁ f₁, the same
    /// sum in the same order, so the same numbers bit for bit.
    #[inline]
    pub fn forced_step(&self, unforced: &SpanState, load_end: &[f64], out: &mut SpanState) {
        let n = self.maps.len();
        let (u, w, f1) = (&unforced.q_m[..n], &unforced.qd_mps[..n], &load_end[..n]);
        let (q1, v1, l1) = (
            &mut out.q_m[..n],
            &mut out.qd_mps[..n],
            &mut out.load_mps2[..n],
        );
        for (i, m) in self.maps.iter().enumerate() {
            q1[i] = u[i] + m.b1[0] * f1[i];
            v1[i] = w[i] + m.b1[1] * f1[i];
            l1[i] = f1[i];
        }
    }

    /// Advance an unloaded span in place (load zero at both ends of the step).
    #[inline]
    pub fn step_free(&self, state: &mut SpanState) {
        for n in 0..self.maps.len() {
            let m = &self.maps[n];
            let q = state.q_m[n];
            let v = state.qd_mps[n];
            let f0 = state.load_mps2[n];
            state.q_m[n] = m.a[0][0] * q + m.a[0][1] * v + m.b0[0] * f0;
            state.qd_mps[n] = m.a[1][0] * q + m.a[1][1] * v + m.b0[1] * f0;
            state.load_mps2[n] = 0.0;
        }
    }

    /// The mode shapes sin(nπξ/L), n = 1..=modes, at local position `x_local_m` into `shape`
    /// (Chebyshev recurrence, one `sin_cos` in all); false (and `shape` untouched) off the span.
    /// With it, [`SpanModel::add_shaped_load`] and [`SpanModel::deflection_from_shape`] give
    /// exactly [`SpanModel::add_point_load`] and [`SpanModel::deflection_m`].
    #[inline]
    pub fn shape_at(&self, x_local_m: f64, shape: &mut [f64]) -> bool {
        if !(0.0..=self.length_m).contains(&x_local_m) {
            return false;
        }
        let n = self.modes();
        sines(
            core::f64::consts::PI * x_local_m / self.length_m,
            &mut shape[..n],
        );
        true
    }

    /// [`SpanModel::add_point_load`] with the shapes from [`SpanModel::shape_at`].
    #[inline]
    pub fn add_shaped_load(&self, shape: &[f64], force_n: f64, load: &mut [f64]) {
        let k = -2.0 * force_n / (self.mass_per_m_kgpm * self.length_m);
        for (l, s) in load.iter_mut().zip(shape.iter()) {
            *l += k * s;
        }
    }

    /// [`SpanModel::deflection_m`] with the shapes from [`SpanModel::shape_at`].
    #[inline]
    pub fn deflection_from_shape(&self, state: &SpanState, shape: &[f64]) -> f64 {
        state.q_m.iter().zip(shape.iter()).map(|(q, s)| q * s).sum()
    }

    /// [`SpanModel::step_free`] for the odd modes n = 1, 3, 5, … only (the ones that do not
    /// vanish at mid-span); the even modes are left for [`SpanModel::catch_up_even`].
    #[inline]
    pub fn step_free_odd(&self, state: &mut SpanState) {
        let n = self.maps.len();
        let (q, v, f) = (
            &mut state.q_m[..n],
            &mut state.qd_mps[..n],
            &mut state.load_mps2[..n],
        );
        for (i, m) in self.maps.iter().enumerate().step_by(2) {
            let (q0, v0, f0) = (q[i], v[i], f[i]);
            q[i] = m.a[0][0] * q0 + m.a[0][1] * v0 + m.b0[0] * f0;
            v[i] = m.a[1][0] * q0 + m.a[1][1] * v0 + m.b0[1] * f0;
            f[i] = 0.0;
        }
    }

    /// Advance the even modes n = 2, 4, … of a free span by `steps` free steps at once: the
    /// first step with the load left at its start, then A^(steps−1) by repeated squaring.
    /// Equal to `steps` calls of [`SpanModel::step_free`] up to round-off.
    pub fn catch_up_even(&self, state: &mut SpanState, steps: u32) {
        if steps == 0 {
            return;
        }
        let mut n = 1;
        while n < self.maps.len() {
            let m = &self.maps[n];
            let q = state.q_m[n];
            let v = state.qd_mps[n];
            let f0 = state.load_mps2[n];
            let mut x = [
                m.a[0][0] * q + m.a[0][1] * v + m.b0[0] * f0,
                m.a[1][0] * q + m.a[1][1] * v + m.b0[1] * f0,
            ];
            let mut e = steps - 1;
            let mut p = m.a;
            while e > 0 {
                if e & 1 == 1 {
                    x = apply2(&p, x);
                }
                p = mul2(p, p);
                e >>= 1;
            }
            state.q_m[n] = x[0];
            state.qd_mps[n] = x[1];
            state.load_mps2[n] = 0.0;
            n += 2;
        }
    }

    /// Deflection u(x) = Σ q_n sin(nπx/L) at local position `x_local_m` (0 outside the span)
    /// [m] (Eq. 20). `scratch` needs `modes()` entries.
    #[inline]
    pub fn deflection_m(&self, state: &SpanState, x_local_m: f64, scratch: &mut [f64]) -> f64 {
        if !(0.0..=self.length_m).contains(&x_local_m) {
            return 0.0;
        }
        let n = self.modes();
        sines(
            core::f64::consts::PI * x_local_m / self.length_m,
            &mut scratch[..n],
        );
        state
            .q_m
            .iter()
            .zip(scratch.iter())
            .map(|(q, s)| q * s)
            .sum()
    }

    /// Modal acceleration q̈_n = f_n − (c/m) q̇_n − ω_n² q_n from the modal equation (Eq. 21).
    #[inline]
    pub fn modal_acceleration(&self, state: &SpanState, n: usize) -> f64 {
        state.load_mps2[n]
            - self.damping_per_mass_ps * state.qd_mps[n]
            - self.omega_sq[n] * state.q_m[n]
    }

    /// Mid-span deflection [m], and mid-span acceleration [m/s²] summed over all modes and over
    /// the modes with f_n ≤ `f_limit_hz` only (NOTES #20).
    #[inline]
    pub fn midspan(&self, state: &SpanState, f_limit_hz: f64) -> (f64, f64, f64) {
        let w_lim = 2.0 * core::f64::consts::PI * f_limit_hz;
        let m = self.modes();
        let (q, v, f) = (&state.q_m[..m], &state.qd_mps[..m], &state.load_mps2[..m]);
        let (shape, w, w2) = (
            &self.mid_shape[..m],
            &self.omega_radps[..m],
            &self.omega_sq[..m],
        );
        let mut d = 0.0;
        let mut a = 0.0;
        let mut a_low = 0.0;
        // odd modes only: sin(nπ/2) = 0 for even n; the acceleration as in `modal_acceleration`;
        // ω_n grows with n, so the modes up to the limit are the first `low`.
        let low = w.partition_point(|w| *w <= w_lim);
        for n in (0..m).step_by(2) {
            let s = shape[n];
            d += s * q[n];
            let acc = s * (f[n] - self.damping_per_mass_ps * v[n] - w2[n] * q[n]);
            a += acc;
            if n < low {
                a_low += acc;
            }
        }
        (d, a, a_low)
    }

    /// Mechanical energy of the span (per the modal masses m L/2): Σ (mL/4)(q̇_n² + ω_n² q_n²) [J].
    pub fn energy_j(&self, state: &SpanState) -> f64 {
        let half_mass = self.mass_per_m_kgpm * self.length_m / 2.0;
        state
            .q_m
            .iter()
            .zip(state.qd_mps.iter())
            .zip(self.omega_radps.iter())
            .map(|((q, v), w)| 0.5 * half_mass * (v * v + w * w * q * q))
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sines_match_direct() {
        let mut s = [0.0; 40];
        sines(0.37, &mut s);
        for (i, v) in s.iter().enumerate() {
            let n = (i + 1) as f64;
            assert!((v - (n * 0.37).sin()).abs() < 1e-12, "n = {n}");
        }
    }

    #[test]
    fn exact_map_matches_free_oscillator() {
        // undamped ω = 3: q = cos(3t) from q=1, v=0
        let m = ModeMap::exact(3.0, 0.0, 0.1);
        let x = apply2(&m.a, [1.0, 0.0]);
        assert!((x[0] - (0.3f64).cos()).abs() < 1e-14);
        assert!((x[1] + 3.0 * (0.3f64).sin()).abs() < 1e-13);
        // constant load f: static response q = f/ω² is a fixed point
        let f = 2.0;
        let q0 = f / 9.0;
        let q1 = m.a[0][0] * q0 + (m.b0[0] + m.b1[0]) * f;
        assert!((q1 - q0).abs() < 1e-14);
    }

    #[test]
    fn shaped_helpers_equal_the_point_forms_and_even_catch_up_matches_stepping() {
        let sp =
            SpanModel::new(25.0, 2.5e10, 3760.0, 15400.0, 20, 1e-3, ModalScheme::Exact).unwrap();
        let mut scratch = vec![0.0; 20];
        let mut shape = vec![0.0; 20];
        assert!(sp.shape_at(7.3, &mut shape));
        assert!(!sp.shape_at(-1e-9, &mut shape));
        let (mut a, mut b) = (vec![0.0; 20], vec![0.0; 20]);
        sp.add_point_load(7.3, 1.0e5, &mut a, &mut scratch);
        sp.add_shaped_load(&shape, 1.0e5, &mut b);
        assert_eq!(a, b);
        let mut st = SpanState::at_rest(20);
        let prev = st.clone();
        sp.step_into(&prev, &a, &mut st);
        let prev = st.clone();
        sp.step_into(&prev, &a, &mut st);
        assert_eq!(
            sp.deflection_m(&st, 7.3, &mut scratch),
            sp.deflection_from_shape(&st, &shape)
        );
        // 777 free steps: all modes stepped vs odd stepped + even caught up
        let (mut full, mut lazy) = (st.clone(), st.clone());
        for _ in 0..777 {
            sp.step_free(&mut full);
            sp.step_free_odd(&mut lazy);
        }
        for n in (0..20).step_by(2) {
            assert_eq!(full.q_m[n], lazy.q_m[n]);
            assert_eq!(full.qd_mps[n], lazy.qd_mps[n]);
        }
        sp.catch_up_even(&mut lazy, 777);
        for n in 0..20 {
            let scale = full.q_m[n].abs().max(1e-30);
            assert!((full.q_m[n] - lazy.q_m[n]).abs() <= 1e-10 * scale, "q{n}");
            let scale = full.qd_mps[n].abs().max(1e-30);
            assert!(
                (full.qd_mps[n] - lazy.qd_mps[n]).abs() <= 1e-10 * scale,
                "v{n}"
            );
        }
        assert_eq!(full.load_mps2, lazy.load_mps2);
    }

    #[test]
    fn unforced_then_forced_step_is_step_into_bit_for_bit() {
        for scheme in [ModalScheme::Exact, ModalScheme::Newmark] {
            let sp = SpanModel::new(25.0, 2.5e10, 3760.0, 15400.0, 20, 1e-3, scheme).unwrap();
            let mut scratch = vec![0.0; 20];
            let mut st = SpanState::at_rest(20);
            let mut load = vec![0.0; 20];
            sp.add_point_load(3.1, 2.0e5, &mut load, &mut scratch);
            let mut next = st.clone();
            sp.step_into(&st, &load, &mut next);
            st = next;
            let mut load_end = vec![0.0; 20];
            sp.add_point_load(11.9, 1.7e5, &mut load_end, &mut scratch);
            let (mut direct, mut unforced, mut split) = (st.clone(), st.clone(), st.clone());
            sp.step_into(&st, &load_end, &mut direct);
            sp.unforced_step(&st, &mut unforced);
            sp.forced_step(&unforced, &load_end, &mut split);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&direct.q_m), bits(&split.q_m));
            assert_eq!(bits(&direct.qd_mps), bits(&split.qd_mps));
            assert_eq!(bits(&direct.load_mps2), bits(&split.load_mps2));
            assert_ne!(direct.q_m, st.q_m);
        }
    }

    #[test]
    fn static_midspan_deflection_is_pl3_48ei() {
        let (l, ei, m) = (25.0, 2.5e10, 3760.0);
        let sp = SpanModel::new(l, ei, m, 0.0, 40, 1e-3, ModalScheme::Exact).unwrap();
        let mut load = vec![0.0; 40];
        let mut scratch = vec![0.0; 40];
        sp.add_point_load(l / 2.0, 1.0e5, &mut load, &mut scratch);
        // static q_n = f_n/ω_n²
        let st = SpanState {
            q_m: load
                .iter()
                .zip(sp.omega_radps.iter())
                .map(|(f, w)| f / (w * w))
                .collect(),
            qd_mps: vec![0.0; 40],
            load_mps2: load.clone(),
        };
        let d = sp.deflection_m(&st, l / 2.0, &mut scratch);
        let exact = -1.0e5 * l * l * l / (48.0 * ei);
        assert!((d - exact).abs() < 1e-5 * exact.abs(), "{d} vs {exact}");
    }
}
