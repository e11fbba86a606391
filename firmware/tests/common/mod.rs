//! A test plant: K ideal coils (Γ0 dγ/dt + R0 γ h = V, Eq. 4) on a rigid car that only moves
//! vertically (M0 ü = Σ κ0 γ_k² − f0 + g + F, Eqs. 1–3 and 7, pitch and guideway excluded),
//! in f64 and integrated by RK4 with the command held over each control period.
#![allow(dead_code)]

use maglev_firmware::Controller;
use maglev_scenario::VehicleDerived;
use maglev_scenario::{LawForm, Scenario, ValidScenario};
use maglev_shared::status::sensor;
use maglev_shared::{CommandSample, MAX_MAGNETS, SensorSample};

/// The rigid-car-plus-coils plant.
pub struct Plant {
    pub k: usize,
    pub m0: f64,
    pub f0: f64,
    pub kappa0: f64,
    pub gamma_l: f64,
    pub r0: f64,
    pub h0: f64,
    /// Car displacement u_v [m] and velocity [m/s].
    pub u: f64,
    pub v: f64,
    /// γ_k = i_k/h_k [A/m].
    pub gamma: [f64; MAX_MAGNETS],
    /// Held command.
    pub volt: [f64; MAX_MAGNETS],
    pub lqr_n: f64,
    /// External force on the car [N].
    pub ext_n: f64,
    pub substeps: usize,
    pub dt: f64,
}

impl Plant {
    /// At rest at equilibrium for a scenario.
    pub fn at_rest(s: &Scenario) -> Self {
        let d = VehicleDerived::from_scenario(s);
        let mut gamma = [0.0; MAX_MAGNETS];
        let mut volt = [0.0; MAX_MAGNETS];
        for k in 0..d.magnet_count {
            gamma[k] = d.gamma0_apm;
            volt[k] = d.bias_voltage_v;
        }
        Self {
            k: d.magnet_count,
            m0: d.total_mass_kg,
            f0: d.weight_n,
            kappa0: d.kappa0,
            gamma_l: d.inductance_hm,
            r0: s.magnets.resistance_ohm,
            h0: s.magnets.nominal_gap_m,
            u: 0.0,
            v: 0.0,
            gamma,
            volt,
            lqr_n: 0.0,
            ext_n: 0.0,
            substeps: 10,
            dt: s.sim.control_period_s,
        }
    }

    pub fn gap(&self, u: f64) -> f64 {
        self.h0 + u
    }

    fn accel(&self, u: f64, gamma: &[f64; MAX_MAGNETS]) -> f64 {
        let _ = u;
        let lift: f64 = gamma[..self.k].iter().map(|g| self.kappa0 * g * g).sum();
        (lift - self.f0 + self.lqr_n + self.ext_n) / self.m0
    }

    fn deriv(&self, u: f64, v: f64, g: &[f64; MAX_MAGNETS]) -> (f64, f64, [f64; MAX_MAGNETS]) {
        let h = self.gap(u);
        let mut dg = [0.0; MAX_MAGNETS];
        for k in 0..self.k {
            dg[k] = (self.volt[k] - self.r0 * g[k] * h) / self.gamma_l;
        }
        (v, self.accel(u, g), dg)
    }

    /// Advance one control period with the held command.
    pub fn advance(&mut self) {
        let h = self.dt / self.substeps as f64;
        for _ in 0..self.substeps {
            let (u0, v0, g0) = (self.u, self.v, self.gamma);
            let add = |g: &[f64; MAX_MAGNETS], d: &[f64; MAX_MAGNETS], s: f64| {
                let mut o = *g;
                for k in 0..MAX_MAGNETS {
                    o[k] += s * d[k];
                }
                o
            };
            let (a1, b1, c1) = self.deriv(u0, v0, &g0);
            let (a2, b2, c2) = self.deriv(
                u0 + 0.5 * h * a1,
                v0 + 0.5 * h * b1,
                &add(&g0, &c1, 0.5 * h),
            );
            let (a3, b3, c3) = self.deriv(
                u0 + 0.5 * h * a2,
                v0 + 0.5 * h * b2,
                &add(&g0, &c2, 0.5 * h),
            );
            let (a4, b4, c4) = self.deriv(u0 + h * a3, v0 + h * b3, &add(&g0, &c3, h));
            self.u = u0 + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
            self.v = v0 + h / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
            for k in 0..self.k {
                self.gamma[k] = g0[k] + h / 6.0 * (c1[k] + 2.0 * c2[k] + 2.0 * c3[k] + c4[k]);
            }
        }
    }

    /// What the car measures at tick `tick`.
    pub fn sense(&self, tick: u32) -> SensorSample {
        let mut s = SensorSample::zeroed(self.k as u32);
        s.tick = tick;
        let h = self.gap(self.u);
        for k in 0..self.k {
            s.gap_m[k] = h as f32;
            s.current_a[k] = (self.gamma[k] * h) as f32;
        }
        s.accel_mps2 = self.accel(self.u, &self.gamma) as f32;
        // Heave only (θ̈ = 0): the front accelerometer reads what the midpoint one does.
        s.accel_front_mps2 = s.accel_mps2;
        s.truth_disp_m = self.u as f32;
        s.truth_vel_mps = self.v as f32;
        s.status = sensor::TRUTH_VALID
            | sensor::ACCEL_VALID
            | sensor::ACCEL_FRONT_VALID
            | sensor::MAGNET_VALID_MASK;
        s
    }

    /// Hold a command for the next period.
    pub fn apply(&mut self, c: &CommandSample) {
        for k in 0..self.k {
            self.volt[k] = c.voltage_v[k] as f64;
        }
        self.lqr_n = c.lqr_force_n as f64;
    }
}

/// Controller parameters of the default (EMS-MG) scenario with LQR χ and estimator choice.
pub fn scenario(chi: f64, ideal: bool) -> Scenario {
    let mut s = Scenario::default();
    s.controller.lqr.chi = chi;
    s.controller.estimator = if ideal {
        maglev_scenario::EstimatorForm::Ideal
    } else {
        maglev_scenario::EstimatorForm::Measured
    };
    s
}

/// Run the closed loop for `ticks` ticks; `force(t)` is the external force at time t [s];
/// `each(tick, plant, command)` sees every tick. Returns the plant.
pub fn run(
    s: &Scenario,
    ticks: u32,
    force: impl Fn(f64) -> f64,
    mut each: impl FnMut(u32, &Plant, &CommandSample),
) -> Plant {
    let valid = s.clone().validate().expect("valid scenario");
    let mut plant = Plant::at_rest(s);
    let mut ctl = Controller::new(maglev_scenario::controller_params(&valid));
    for n in 0..ticks {
        plant.ext_n = force(n as f64 * plant.dt);
        let cmd = ctl.step(&plant.sense(n));
        each(n, &plant, &cmd);
        plant.apply(&cmd);
        plant.advance();
    }
    plant
}

/// EMS-MG's designed gains (`host-sim design hil-configs/ems-mg.toml`, f_g = 1 Hz,
/// f_i = 0.3 Hz, one tick of delay), as plain numbers.
pub const EMS_GAINS: [f64; 5] = [
    469.2347926258875,
    370.40850807475897,
    79.98035368244446,
    4.990926618799686,
    0.5501108998337789,
];

/// The test plant's scenario under the gap law with [`EMS_GAINS`] (no LQR, measured state).
pub fn gap_law_scenario() -> ValidScenario {
    let mut s = scenario(0.0, false);
    s.controller.law = LawForm::Gap;
    s.controller.gap.gains = Some(EMS_GAINS);
    s.validate().expect("valid scenario")
}
