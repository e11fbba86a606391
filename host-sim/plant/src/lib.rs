//! # maglev-plant: the paper's maglev vehicle / guideway model (Sections 2–4, 6)
//!
//! The plant is plain data ([`PlantState`]) plus an integrator that owns only workspace.
//! The runner calls, once per control period: [`Plant::sense`] → (controller) →
//! [`Plant::apply`] → [`Plant::advance`].
//!
//! * **Car** (Eq. 1): rigid 2D body, vertical u_v and pitch θ_v, M0 = m_v l + K m_w, I_vT per
//!   NOTES #3; levitation forces G_k = κ0 γ_k², γ_k = i_k/h_k (Eqs. 2–3); aerodynamic F_y, M_z
//!   (Eq. 26, via `maglev_wind`) evaluated inside the iteration so they follow θ_v (Section 3.2);
//!   the LQR actuator force g (Eq. 14).
//! * **Coils** (Eq. 4): Γ0 dγ_k/dt + R0 γ_k h_k = V_k, Γ0 = 2κ0.
//! * **Gap** (Eq. 2): h_k = h0 + u_v + d_k θ_v − u_j(x_k) + r(x_k).
//! * **Guideway** (Eqs. 18–22): N simply supported spans in sine modes ([`span`]); each magnet
//!   loads the span it is on with G_k (or the paper's G_k + F_y/K + M_z/d_k, NOTES #11).
//! * **Entry** (NOTES #21): the nose reaches span 1 (at x = `approach_length_m`) at
//!   t = approach/v; before that every magnet is on rigid ground, so the run starts in the exact
//!   static equilibrium (γ_k = γ0, V_k = R0 γ0 h_k, u_v = θ_v = 0).
//! * **Integration** (Section 4): each plant step is one Newmark constant-average-acceleration
//!   step of the car, one trapezoidal step of the coils (the same rule for first-order
//!   equations) and, per mode, the exact solution of the modal equation for a load linear over
//!   the step (NOTES #20; Newmark per mode is selectable, [`span::ModalScheme`]). The end state
//!   is found by predictor → corrector → equilibrium check, repeated until the relative RMS
//!   unbalanced force is ≤ `sim.tolerance`. Only spans under the car take part in the
//!   iteration; the others evolve freely by their exact step map.
//! * **Loop forms**: `sampled` holds the command's voltages and LQR force over the control
//!   period (zero-order hold, as on the rig); `paper` evaluates the paper's continuous-time law
//!   V_k = V0_k + K_p e_k + K_i ∫e_k + K_d ė_k, e_k = γ0 − γ_k (Eq. 5, whose derivative is Eq. 6
//!   with NOTES #2) and g = −(χ u_v + √(2M0χ) u̇_v) (Eq. 14) at the end of every plant step
//!   (implicitly), so [`Plant::apply`] is ignored. No voltage or force limits apply in that form.
pub mod irregularity;
pub mod plant_error;
pub mod recording;
pub mod sensors;
pub mod span;

use maglev_shared::config::{EventAction, GuidewayLoadForm, LoopForm, ModalIntegration, Scenario};
use maglev_shared::params::{VehicleDerived, lqr_gains};
use maglev_shared::sample::MAX_MAGNETS;
use maglev_shared::status::sensor;
use maglev_shared::{CommandSample, SAMPLE_VERSION, SensorSample};
use maglev_wind::{AeroForces, Aerodynamics, WindField};

pub use irregularity::Irregularity;
pub use recording::{Columns, Event, EventKind, Metrics, Recording};
pub use span::{ModalScheme, SpanModel, SpanState};

/// Modes above this frequency are left out of the "≤ 100 Hz" mid-span acceleration (NOTES #20).
pub const LOW_MODE_LIMIT_HZ: f64 = 100.0;

/// Errors building or stepping the plant.
#[derive(Debug, thiserror::Error)]
pub enum PlantError {
    /// The scenario cannot be simulated.
    #[error("plant: {0}")]
    Invalid(String),
    /// The wind field or the aerodynamics could not be built.
    #[error("plant: {0}")]
    Wind(#[from] maglev_wind::WindError),
    /// `advance` was called after the run finished or stopped.
    #[error("plant: the run is over (finished at t_end or stopped by an event) at tick {0}")]
    Finished(u32),
}

/// Options of the plant that are not part of the scenario file.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlantOptions {
    /// Modal integration scheme (NOTES #20).
    pub modal_scheme: ModalScheme,
    /// Treat the guideway as rigid (u_j ≡ 0): for tests and comparisons.
    pub rigid_guideway: bool,
}

/// Rigid-body state of the car at its midpoint (Eq. 1).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CarState {
    /// u_v: vertical displacement from equilibrium, positive up [m].
    pub u_m: f64,
    /// du_v/dt [m/s].
    pub du_mps: f64,
    /// d²u_v/dt² [m/s²].
    pub ddu_mps2: f64,
    /// θ_v: pitch, nose up [rad].
    pub theta_rad: f64,
    /// dθ_v/dt [rad/s].
    pub dtheta_radps: f64,
    /// d²θ_v/dt² [rad/s²].
    pub ddtheta_radps2: f64,
}

/// The plant's state (plain data): everything needed to continue the run.
#[derive(Clone, Debug, Default)]
pub struct PlantState {
    /// Control ticks completed (state time = tick · control period + substep time).
    pub tick: u32,
    /// Time [s].
    pub t_s: f64,
    /// The car.
    pub car: CarState,
    /// γ_k = i_k/h_k of each coil [A/m] (Eq. 4).
    pub gamma_apm: Vec<f64>,
    /// Paper loop: ∫ e_k dt of each PID [A·s/m] (Eq. 5).
    pub pid_integral: Vec<f64>,
    /// Gap h_k now [m] (Eq. 2).
    pub gap_m: Vec<f64>,
    /// G_k now [N] (Eq. 2).
    pub force_n: Vec<f64>,
    /// Coil voltage in effect now [V].
    pub voltage_v: Vec<f64>,
    /// Sampled loop: voltages held for the next control period [V].
    pub held_voltage_v: Vec<f64>,
    /// Sampled loop: LQR force held for the next control period [N].
    pub held_lqr_n: f64,
    /// LQR force in effect now [N].
    pub lqr_force_n: f64,
    /// F_y, M_z now (Eq. 26).
    pub aero: AeroForces,
    /// Modal state of every span (Eq. 20).
    pub spans: Vec<SpanState>,
    /// Whether a span has ever been loaded (untouched spans are exactly at rest).
    pub span_touched: Vec<bool>,
    /// Corrector iterations of the last plant step.
    pub last_iterations: u32,
    /// Relative RMS unbalanced force of the last plant step.
    pub last_residual: f64,
    /// The run was stopped by an event.
    pub stopped: bool,
    in_contact: Vec<bool>,
    out_of_band: Vec<bool>,
    not_converged_run: bool,
}

/// What one call of [`Plant::advance`] did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepReport {
    /// The tick now reached.
    pub tick: u32,
    /// Largest number of corrector iterations among the plant sub-steps.
    pub iterations: u32,
    /// Largest final residual among the sub-steps.
    pub residual: f64,
    /// Events since the previous report (this period's, and bad commands given to `apply`).
    pub events: Vec<Event>,
    /// The run must stop (an event configured to stop, or a non-finite state).
    pub stop: bool,
    /// The run reached t_end (or stopped): do not call `advance` again.
    pub finished: bool,
}

/// Constants of one run, derived once from the scenario.
#[derive(Clone, Debug)]
struct Params {
    k: usize,
    d: Vec<f64>,
    m0: f64,
    inertia: f64,
    f0: f64,
    gamma0: f64,
    kappa0: f64,
    ind: f64,
    r0: f64,
    h0: f64,
    v: f64,
    car_length: f64,
    approach: f64,
    span_length: f64,
    spans: usize,
    period: f64,
    h: f64,
    substeps: u32,
    paper: bool,
    kp: f64,
    ki: f64,
    kd: f64,
    lqr_pos: f64,
    lqr_vel: f64,
    lqr_limit: f64,
    v_min: f64,
    v_max: f64,
    v_bias: Vec<f64>,
    tol: f64,
    max_iter: u32,
    band: (f64, f64),
    stop_contact: bool,
    stop_band: bool,
    paper_load: bool,
    rigid: bool,
}

/// Scratch buffers of the integrator (no state lives here).
#[derive(Clone, Debug, Default)]
struct Workspace {
    trial: Vec<SpanState>,
    load: Vec<Vec<f64>>,
    scratch: Vec<f64>,
    span1: Vec<Option<(usize, f64)>>,
    span0: Vec<Option<(usize, f64)>>,
    gap1: Vec<f64>,
    gamma1: Vec<f64>,
    integ1: Vec<f64>,
    g1: Vec<f64>,
    g_new: Vec<f64>,
    volt1: Vec<f64>,
    row: Vec<f64>,
}

/// The whole plant: state, constants, models, workspace and the recording.
pub struct Plant {
    /// State.
    pub state: PlantState,
    p: Params,
    span: SpanModel,
    irregularity: Irregularity,
    wind: Option<(WindField, Aerodynamics)>,
    ws: Workspace,
    recording: Recording,
    total_ticks: u32,
    events_reported: usize,
    sensor_noise: sensors::SensorNoise,
}

impl Plant {
    /// Build the plant of a validated scenario: derived parameters
    /// (`maglev_shared::params::VehicleDerived`), the irregularity profile (Eq. 30), the wind
    /// field (Eqs. 23–25, only when `wind.enabled`), and the equilibrium initial state.
    pub fn new(scenario: &Scenario) -> Result<Self, PlantError> {
        let modal_scheme = match scenario.sim.modal_scheme {
            ModalIntegration::Exact => ModalScheme::Exact,
            ModalIntegration::Newmark => ModalScheme::Newmark,
        };
        Self::with_options(
            scenario,
            PlantOptions {
                modal_scheme,
                rigid_guideway: false,
            },
        )
    }

    /// [`Plant::new`] with explicit options (`opts.modal_scheme` overrides
    /// `sim.modal_scheme`).
    pub fn with_options(scenario: &Scenario, opts: PlantOptions) -> Result<Self, PlantError> {
        scenario
            .validate()
            .map_err(|e| PlantError::Invalid(e.to_string()))?;
        let (dv, r0_true) = plant_error::true_plant(
            VehicleDerived::from_scenario(scenario),
            scenario.magnets.resistance_ohm,
            &scenario.plant_error,
        );
        let s = scenario;
        let k = dv.magnet_count;
        if k == 0 || k > MAX_MAGNETS {
            return Err(PlantError::Invalid(format!(
                "vehicle.magnet_positions_m: {k} magnets (1..={MAX_MAGNETS})"
            )));
        }
        let d: Vec<f64> = s.vehicle.magnet_positions_m.iter().copied().collect();
        let paper_load = s.guideway.load_form == GuidewayLoadForm::Paper;
        if paper_load && d.iter().any(|x| x.abs() < 1e-9) {
            return Err(PlantError::Invalid(
                "guideway.load_form = \"paper\" divides M_z by d_k (Eq. 18): no magnet may sit \
                 at d_k = 0"
                    .into(),
            ));
        }
        let period = s.sim.control_period_s;
        let h = period / s.sim.substeps as f64;
        let span = SpanModel::new(
            s.guideway.span_length_m,
            s.guideway.flexural_rigidity_nm2,
            s.guideway.mass_per_m_kgpm,
            s.guideway.damping_nspm2,
            s.guideway.modes as usize,
            h,
            opts.modal_scheme,
        )?;
        let duration = s.duration_s();
        let total = ((duration / period) - 1e-9).ceil();
        if !(1.0..2.0e8).contains(&total) {
            return Err(PlantError::Invalid(format!(
                "run length {duration} s at control period {period} s gives {total} ticks"
            )));
        }
        let total_ticks = total as u32;
        let v = s.speed_mps();
        let approach = s.guideway.approach_length_m;
        let n_spans = s.guideway.spans as usize;
        let guideway_end = approach + n_spans as f64 * s.guideway.span_length_m;
        let irregularity = if s.irregularity.enabled {
            Irregularity::generate(
                &s.irregularity,
                approach,
                guideway_end.max(v * duration) + s.vehicle.length_m + 1.0,
                s.seed,
            )?
        } else {
            Irregularity::smooth()
        };
        let wind = if s.wind.enabled {
            let aero = Aerodynamics::new(&s.wind, &s.vehicle, s.guideway.span_length_m)?;
            let field = if s.wind.turbulence {
                WindField::generate(&s.wind, duration, s.seed)?
            } else {
                WindField::calm()
            };
            Some((field, aero))
        } else {
            None
        };
        let paper = s.controller.loop_form == LoopForm::Paper;
        let (lqr_pos, lqr_vel) = lqr_gains(dv.total_mass_kg, s.controller.lqr.chi);
        let p = Params {
            k,
            d,
            m0: dv.total_mass_kg,
            inertia: dv.pitch_inertia_kgm2,
            f0: dv.weight_n,
            gamma0: dv.gamma0_apm,
            kappa0: dv.kappa0,
            ind: dv.inductance_hm,
            r0: r0_true,
            h0: s.magnets.nominal_gap_m,
            v,
            car_length: s.vehicle.length_m,
            approach,
            span_length: s.guideway.span_length_m,
            spans: n_spans,
            period,
            h,
            substeps: s.sim.substeps,
            paper,
            kp: s.controller.kp,
            ki: s.controller.ki,
            kd: s.controller.kd,
            lqr_pos,
            lqr_vel,
            lqr_limit: s.controller.lqr.force_limit_n,
            v_min: s.magnets.voltage_min_v,
            v_max: s.magnets.voltage_max_v,
            v_bias: vec![0.0; k],
            tol: s.sim.tolerance,
            max_iter: s.sim.max_iterations,
            band: (s.sim.gap_band_min_m, s.sim.gap_band_max_m),
            stop_contact: s.sim.on_contact == EventAction::Stop,
            stop_band: s.sim.on_gap_band == EventAction::Stop,
            paper_load,
            rigid: opts.rigid_guideway,
        };
        let modes = span.modes();
        // room for every span the car can touch at once, plus one on each side
        let active_max = ((p.car_length / p.span_length).ceil() as usize + 3).min(n_spans);
        let mut recording = Recording::new(k, n_spans, total_ticks as usize + 1);
        recording.load_form = if paper_load { "paper" } else { "physical" };
        recording.modal_scheme = match opts.modal_scheme {
            ModalScheme::Exact => "exact",
            ModalScheme::Newmark => "newmark",
        };
        recording.plant_step_s = h;
        recording.weight_n = p.f0;
        let ws = Workspace {
            trial: vec![SpanState::at_rest(modes); active_max],
            load: vec![vec![0.0; modes]; active_max],
            scratch: vec![0.0; modes],
            span1: vec![None; k],
            span0: vec![None; k],
            gap1: vec![0.0; k],
            gamma1: vec![0.0; k],
            integ1: vec![0.0; k],
            g1: vec![0.0; k],
            g_new: vec![0.0; k],
            volt1: vec![0.0; k],
            row: vec![0.0; recording.cols.count],
        };
        let mut plant = Self {
            state: PlantState::default(),
            p,
            span,
            irregularity,
            wind,
            ws,
            recording,
            total_ticks,
            events_reported: 0,
            sensor_noise: sensors::SensorNoise::new(&s.sensors, s.seed),
        };
        plant.init_equilibrium();
        plant.record_row();
        Ok(plant)
    }

    /// The exact static equilibrium on rigid ground (NOTES #21): γ = γ0, G_k = f0/K,
    /// V_k = R0 γ0 h_k.
    fn init_equilibrium(&mut self) {
        let k = self.p.k;
        let g0 = self.p.gamma0;
        let mut st = PlantState {
            gamma_apm: vec![g0; k],
            pid_integral: vec![0.0; k],
            gap_m: vec![0.0; k],
            force_n: vec![self.p.kappa0 * g0 * g0; k],
            voltage_v: vec![0.0; k],
            held_voltage_v: vec![0.0; k],
            spans: vec![SpanState::at_rest(self.span.modes()); self.p.spans],
            span_touched: vec![false; self.p.spans],
            in_contact: vec![false; k],
            out_of_band: vec![false; k],
            ..PlantState::default()
        };
        for i in 0..k {
            let x = self.magnet_x(i, 0.0);
            let gap = self.p.h0 + self.irregularity.at(x);
            st.gap_m[i] = gap;
            let vb = self.p.r0 * self.p.gamma0 * gap;
            self.p.v_bias[i] = vb;
            st.voltage_v[i] = vb;
            st.held_voltage_v[i] = vb;
        }
        let sum_g: f64 = st.force_n.iter().sum();
        let sum_gd: f64 = st.force_n.iter().zip(&self.p.d).map(|(g, d)| g * d).sum();
        st.car.ddu_mps2 = (sum_g - self.p.f0) / self.p.m0;
        st.car.ddtheta_radps2 = sum_gd / self.p.inertia;
        st.aero = self.aero_at(0.0, 0.0);
        st.car.ddu_mps2 += st.aero.lift_n / self.p.m0;
        st.car.ddtheta_radps2 += st.aero.moment_nm / self.p.inertia;
        self.state = st;
    }

    /// The equilibrium coil voltages V_k = R0 γ0 h_k(0) [V] (the bias of NOTES #7 per magnet).
    pub fn bias_voltages_v(&self) -> &[f64] {
        &self.p.v_bias
    }

    /// The span model (frequencies, maps).
    pub fn span_model(&self) -> &SpanModel {
        &self.span
    }

    /// The irregularity profile in use.
    pub fn irregularity(&self) -> &Irregularity {
        &self.irregularity
    }

    /// Number of magnets K.
    pub fn magnet_count(&self) -> usize {
        self.p.k
    }

    /// Ticks completed so far.
    pub fn tick(&self) -> u32 {
        self.state.tick
    }

    /// Ticks of the whole run (t_end / control period, NOTES #16, #21).
    pub fn total_ticks(&self) -> u32 {
        self.total_ticks
    }

    /// Time now [s].
    pub fn time_s(&self) -> f64 {
        self.state.t_s
    }

    /// The run reached t_end or was stopped by an event.
    pub fn is_finished(&self) -> bool {
        self.state.stopped || self.state.tick >= self.total_ticks
    }

    /// Everything recorded so far.
    pub fn recording(&self) -> &Recording {
        &self.recording
    }

    /// The run's metrics from the recording (Eq. 31, NOTES #20).
    pub fn metrics(&self) -> Metrics {
        self.recording.metrics()
    }

    /// Position of magnet k along the track at time t [m]: nose at v t, midpoint at v t − l/2.
    #[inline]
    fn magnet_x(&self, i: usize, t: f64) -> f64 {
        self.p.v * t - self.p.car_length / 2.0 + self.p.d[i]
    }

    /// Span index and local coordinate of a track position, if it is on a span.
    #[inline]
    fn locate(&self, x: f64) -> Option<(usize, f64)> {
        if self.p.rigid {
            return None;
        }
        let rel = x - self.p.approach;
        if rel.is_nan() || rel < 0.0 {
            return None;
        }
        let j = (rel / self.p.span_length) as usize;
        if j >= self.p.spans {
            return None;
        }
        Some((j, rel - j as f64 * self.p.span_length))
    }

    fn aero_at(&self, t: f64, theta: f64) -> AeroForces {
        match &self.wind {
            None => AeroForces::default(),
            Some((field, aero)) => {
                let x_mid = self.p.v * t - self.p.car_length / 2.0 - self.p.approach;
                let w = field.at(x_mid, t);
                aero.forces(self.p.v, self.p.v * t, w, theta)
            }
        }
    }

    /// What the sensors read now: gaps, currents i_k = γ_k h_k, the midpoint accelerometer
    /// (ü_v, gravity removed) and the truth state (`TRUTH_VALID`).
    pub fn sense(&self) -> SensorSample {
        let k = self.p.k;
        let mut s = SensorSample::zeroed(k as u32);
        s.tick = self.state.tick;
        for i in 0..k {
            s.gap_m[i] = self.state.gap_m[i] as f32;
            s.current_a[i] = (self.state.gamma_apm[i] * self.state.gap_m[i]) as f32;
        }
        s.accel_mps2 = self.state.car.ddu_mps2 as f32;
        s.truth_disp_m = self.state.car.u_m as f32;
        s.truth_vel_mps = self.state.car.du_mps as f32;
        let valid = ((1u32 << k) - 1) << sensor::MAGNET_VALID_SHIFT;
        s.status = sensor::TRUTH_VALID | sensor::ACCEL_VALID | (valid & sensor::MAGNET_VALID_MASK);
        self.sensor_noise.corrupt(&mut s);
        s
    }

    /// Hold this command for the next control period (sampled loop; ignored in the paper loop).
    /// Voltages are clamped to the amplifier range and the force to ±`force_limit_n`; a
    /// non-finite value, a wrong version or magnet count keeps the previous value and is
    /// recorded as a [`EventKind::BadCommand`] event.
    pub fn apply(&mut self, cmd: &CommandSample) {
        if self.p.paper {
            return;
        }
        let k = self.p.k;
        let mut bad = cmd.version != SAMPLE_VERSION || cmd.magnet_count as usize != k;
        if !bad {
            for i in 0..k {
                let v = cmd.voltage_v[i] as f64;
                if v.is_finite() {
                    self.state.held_voltage_v[i] = v.clamp(self.p.v_min, self.p.v_max);
                } else {
                    bad = true;
                }
            }
            let f = cmd.lqr_force_n as f64;
            if f.is_finite() {
                self.state.held_lqr_n = f.clamp(-self.p.lqr_limit, self.p.lqr_limit);
            } else {
                bad = true;
            }
        }
        if bad {
            self.recording.events.push(Event {
                tick: self.state.tick,
                t_s: self.state.t_s,
                kind: EventKind::BadCommand,
                magnet: None,
                value: cmd.magnet_count as f64,
            });
        }
    }

    /// Integrate one control period (`sim.substeps` plant steps), check for events, record
    /// the new tick. Never panics; after the run is over it returns [`PlantError::Finished`].
    pub fn advance(&mut self) -> Result<StepReport, PlantError> {
        if self.is_finished() {
            return Err(PlantError::Finished(self.state.tick));
        }
        let events_before = self.events_reported.min(self.recording.events.len());
        let mut report = StepReport::default();
        let mut non_finite = false;
        for _ in 0..self.p.substeps {
            let (iters, resid, converged) = self.substep();
            report.iterations = report.iterations.max(iters);
            report.residual = report.residual.max(resid);
            if !converged && resid.is_finite() {
                self.recording.not_converged_steps += 1;
                if !self.state.not_converged_run {
                    self.push_event(EventKind::NotConverged, None, resid);
                }
                self.state.not_converged_run = true;
            } else {
                self.state.not_converged_run = false;
            }
            if !self.state_is_finite() {
                non_finite = true;
                break;
            }
        }
        self.state.tick += 1;
        self.state.t_s = self.state.tick as f64 * self.p.period;
        let mut stop = false;
        if non_finite {
            self.push_event(EventKind::NonFinite, None, f64::NAN);
            stop = true;
        } else {
            for i in 0..self.p.k {
                let g = self.state.gap_m[i];
                let contact = g <= 0.0;
                if contact && !self.state.in_contact[i] {
                    self.push_event(EventKind::Contact, Some(i as u32), g);
                    stop |= self.p.stop_contact;
                }
                self.state.in_contact[i] = contact;
                let out = g < self.p.band.0 || g > self.p.band.1;
                if out && !self.state.out_of_band[i] {
                    self.push_event(EventKind::GapBand, Some(i as u32), g);
                    stop |= self.p.stop_band;
                }
                self.state.out_of_band[i] = out;
            }
            self.record_row();
        }
        if stop {
            self.state.stopped = true;
        }
        report.tick = self.state.tick;
        report.events = self.recording.events[events_before..].to_vec();
        self.events_reported = self.recording.events.len();
        report.stop = stop;
        report.finished = self.is_finished();
        Ok(report)
    }

    fn push_event(&mut self, kind: EventKind, magnet: Option<u32>, value: f64) {
        self.recording.events.push(Event {
            tick: self.state.tick,
            t_s: self.state.t_s,
            kind,
            magnet,
            value,
        });
    }

    fn state_is_finite(&self) -> bool {
        let c = &self.state.car;
        [c.u_m, c.du_mps, c.ddu_mps2, c.theta_rad, c.dtheta_radps]
            .iter()
            .all(|v| v.is_finite())
            && self.state.gamma_apm.iter().all(|v| v.is_finite())
            && self.state.gap_m.iter().all(|v| v.is_finite())
    }

    /// One plant step of length h: predictor, then corrector/equilibrium-check iterations
    /// (Section 4). Returns (iterations, final residual, converged).
    fn substep(&mut self) -> (u32, f64, bool) {
        let h = self.p.h;
        let k = self.p.k;
        let t0 = self.state.t_s;
        let t1 = t0 + h;
        // where each magnet is at both ends of the step
        for i in 0..k {
            self.ws.span0[i] = self.locate(self.magnet_x(i, t0));
            self.ws.span1[i] = self.locate(self.magnet_x(i, t1));
        }
        // the contiguous range of spans loaded at either end of the step
        let mut lo = usize::MAX;
        let mut hi = 0usize;
        for s in self.ws.span0.iter().chain(self.ws.span1.iter()).flatten() {
            lo = lo.min(s.0);
            hi = hi.max(s.0);
        }
        let active = if lo <= hi {
            let n = (hi - lo + 1).min(self.ws.trial.len());
            lo..lo + n
        } else {
            0..0
        };
        for j in active.clone() {
            self.state.span_touched[j] = true;
        }
        // spans not under the car evolve freely (exactly)
        for j in 0..self.p.spans {
            if self.state.span_touched[j] && !active.contains(&j) {
                self.span.step_free(&mut self.state.spans[j]);
            }
        }

        // predictor: forces held, car extrapolated
        let c0 = self.state.car;
        let mut car1 = CarState {
            u_m: c0.u_m + h * c0.du_mps + 0.5 * h * h * c0.ddu_mps2,
            du_mps: c0.du_mps + h * c0.ddu_mps2,
            ddu_mps2: c0.ddu_mps2,
            theta_rad: c0.theta_rad + h * c0.dtheta_radps + 0.5 * h * h * c0.ddtheta_radps2,
            dtheta_radps: c0.dtheta_radps + h * c0.ddtheta_radps2,
            ddtheta_radps2: c0.ddtheta_radps2,
        };
        self.ws.g1.copy_from_slice(&self.state.force_n);
        let mut aero1 = self.state.aero;
        let mut lqr1 = self.state.lqr_force_n;
        let mut iterations = 0;
        let mut residual = f64::INFINITY;
        let mut converged = false;
        while iterations < self.p.max_iter {
            iterations += 1;
            self.girder_trial(&active, &aero1);
            // gaps at t1 (Eq. 2)
            for i in 0..k {
                let x = self.magnet_x(i, t1);
                let uj = match self.ws.span1[i] {
                    Some((j, xi)) if active.contains(&j) => self.span.deflection_m(
                        &self.ws.trial[j - active.start],
                        xi,
                        &mut self.ws.scratch,
                    ),
                    _ => 0.0,
                };
                self.ws.gap1[i] = self.p.h0 + car1.u_m + self.p.d[i] * car1.theta_rad - uj
                    + self.irregularity.at(x);
            }
            // coils (Eq. 4), trapezoidal
            self.coils();
            // aerodynamics at the trial pitch (Section 3.2)
            let aero_new = self.aero_at(t1, car1.theta_rad);
            // car (Eq. 1), Newmark constant average acceleration
            let (car_new, lqr_new) = self.car_step(&c0, &aero_new);
            // equilibrium check: forces from the new state vs the forces the step used
            let mut sum2 = 0.0;
            for i in 0..k {
                let dg = self.ws.g_new[i] - self.ws.g1[i];
                sum2 += dg * dg;
            }
            let scale = self.p.f0 / k as f64;
            let da = (aero_new.lift_n - aero1.lift_n).abs() / self.p.f0
                + (aero_new.moment_nm - aero1.moment_nm).abs()
                    / (self.p.f0 * self.p.car_length / 2.0);
            residual = (sum2 / k as f64).sqrt() / scale + da;
            self.ws.g1.copy_from_slice(&self.ws.g_new);
            aero1 = aero_new;
            car1 = car_new;
            lqr1 = lqr_new;
            if residual <= self.p.tol || !residual.is_finite() {
                converged = residual.is_finite();
                break;
            }
        }
        // the girder with the final forces, then commit
        self.girder_trial(&active, &aero1);
        for j in active.clone() {
            std::mem::swap(
                &mut self.state.spans[j],
                &mut self.ws.trial[j - active.start],
            );
        }
        // final gaps consistent with the committed girder
        for i in 0..k {
            let x = self.magnet_x(i, t1);
            let uj = match self.ws.span1[i] {
                Some((j, xi)) => {
                    self.span
                        .deflection_m(&self.state.spans[j], xi, &mut self.ws.scratch)
                }
                None => 0.0,
            };
            self.state.gap_m[i] =
                self.p.h0 + car1.u_m + self.p.d[i] * car1.theta_rad - uj + self.irregularity.at(x);
        }
        self.state.car = car1;
        self.state.gamma_apm.copy_from_slice(&self.ws.gamma1);
        self.state.pid_integral.copy_from_slice(&self.ws.integ1);
        self.state.force_n.copy_from_slice(&self.ws.g1);
        self.state.voltage_v.copy_from_slice(&self.ws.volt1);
        self.state.aero = aero1;
        self.state.lqr_force_n = lqr1;
        self.state.t_s = t1;
        self.state.last_iterations = iterations;
        self.state.last_residual = residual;
        (iterations, residual, converged)
    }

    /// Trial end state of the active spans for the current force guesses `ws.g1` (Eq. 22).
    fn girder_trial(&mut self, active: &core::ops::Range<usize>, aero: &AeroForces) {
        let k = self.p.k;
        for j in active.clone() {
            let slot = j - active.start;
            self.ws.load[slot].iter_mut().for_each(|v| *v = 0.0);
        }
        for i in 0..k {
            if let Some((j, xi)) = self.ws.span1[i]
                && active.contains(&j)
            {
                {
                    let mut p = self.ws.g1[i];
                    if self.p.paper_load {
                        p += aero.lift_n / k as f64 + aero.moment_nm / self.p.d[i];
                    }
                    let slot = j - active.start;
                    self.span
                        .add_point_load(xi, p, &mut self.ws.load[slot], &mut self.ws.scratch);
                }
            }
        }
        for j in active.clone() {
            let slot = j - active.start;
            self.span.step_into(
                &self.state.spans[j],
                &self.ws.load[slot],
                &mut self.ws.trial[slot],
            );
        }
    }

    /// Coil step (Eq. 4, trapezoidal) to the trial gaps `ws.gap1`; fills γ, ∫e, V and G = κ0γ².
    fn coils(&mut self) {
        let h = self.p.h;
        let p = &self.p;
        for i in 0..p.k {
            let g0 = self.state.gamma_apm[i];
            let hg0 = self.state.gap_m[i];
            let hg1 = self.ws.gap1[i];
            if p.paper {
                // (Γ0 + K_d) γ̇ = V0 + K_p e + K_i E − R0 γ h, e = γ0 − γ, Ė = e (Eq. 5 in Eq. 4)
                let gp = p.ind + p.kd;
                let e0 = p.gamma0 - g0;
                let big_e0 = self.state.pid_integral[i];
                let phi0 = (p.v_bias[i] + p.kp * e0 + p.ki * big_e0 - p.r0 * g0 * hg0) / gp;
                let rhs = g0
                    + 0.5 * h * phi0
                    + 0.5
                        * h
                        * (p.v_bias[i]
                            + p.kp * p.gamma0
                            + p.ki * (big_e0 + 0.5 * h * (e0 + p.gamma0)))
                        / gp;
                let lhs = 1.0 + 0.5 * h * (p.kp + 0.5 * h * p.ki + p.r0 * hg1) / gp;
                let g1 = rhs / lhs;
                let e1 = p.gamma0 - g1;
                let big_e1 = big_e0 + 0.5 * h * (e0 + e1);
                let phi1 = (p.v_bias[i] + p.kp * e1 + p.ki * big_e1 - p.r0 * g1 * hg1) / gp;
                self.ws.gamma1[i] = g1;
                self.ws.integ1[i] = big_e1;
                // V = Γ0 γ̇ + R0 γ h
                self.ws.volt1[i] = p.ind * phi1 + p.r0 * g1 * hg1;
            } else {
                let vh = self.state.held_voltage_v[i];
                let g1 = (p.ind * g0 + h * vh - 0.5 * h * p.r0 * g0 * hg0)
                    / (p.ind + 0.5 * h * p.r0 * hg1);
                self.ws.gamma1[i] = g1;
                self.ws.integ1[i] = self.state.pid_integral[i];
                self.ws.volt1[i] = vh;
            }
            let g1 = self.ws.gamma1[i];
            self.ws.g_new[i] = p.kappa0 * g1 * g1;
        }
    }

    /// Newmark constant-average-acceleration step of the car (Eq. 1 with Eq. 15 in the paper
    /// loop) with the end-of-step forces `ws.g_new` and `aero`; returns the end state and the
    /// LQR force in effect.
    fn car_step(&self, c0: &CarState, aero: &AeroForces) -> (CarState, f64) {
        let p = &self.p;
        let h = p.h;
        let sum_g: f64 = self.ws.g_new.iter().sum();
        let sum_gd: f64 = self.ws.g_new.iter().zip(&p.d).map(|(g, d)| g * d).sum();
        let f_ext = -p.f0 + aero.lift_n + sum_g;
        let (ddu1, lqr) = if p.paper {
            // M ü + c_v u̇ + χ u = f (Eq. 15), solved for ü1 with u1, u̇1 from Newmark
            let u_pred = c0.u_m + h * c0.du_mps + 0.25 * h * h * c0.ddu_mps2;
            let v_pred = c0.du_mps + 0.5 * h * c0.ddu_mps2;
            let a1 = (f_ext - p.lqr_pos * u_pred - p.lqr_vel * v_pred)
                / (p.m0 + 0.25 * h * h * p.lqr_pos + 0.5 * h * p.lqr_vel);
            let u1 = u_pred + 0.25 * h * h * a1;
            let v1 = v_pred + 0.5 * h * a1;
            (a1, -(p.lqr_pos * u1 + p.lqr_vel * v1))
        } else {
            let g = self.state.held_lqr_n;
            ((f_ext + g) / p.m0, g)
        };
        let ddth1 = (aero.moment_nm + sum_gd) / p.inertia;
        let car = CarState {
            u_m: c0.u_m + h * c0.du_mps + 0.25 * h * h * (c0.ddu_mps2 + ddu1),
            du_mps: c0.du_mps + 0.5 * h * (c0.ddu_mps2 + ddu1),
            ddu_mps2: ddu1,
            theta_rad: c0.theta_rad
                + h * c0.dtheta_radps
                + 0.25 * h * h * (c0.ddtheta_radps2 + ddth1),
            dtheta_radps: c0.dtheta_radps + 0.5 * h * (c0.ddtheta_radps2 + ddth1),
            ddtheta_radps2: ddth1,
        };
        (car, lqr)
    }

    fn record_row(&mut self) {
        let c = &self.recording.cols;
        let st = &self.state;
        let row = &mut self.ws.row;
        row[c.t] = st.t_s;
        row[c.x] = self.p.v * st.t_s;
        row[c.u[0]] = st.car.u_m;
        row[c.u[1]] = st.car.du_mps;
        row[c.u[2]] = st.car.ddu_mps2;
        row[c.theta[0]] = st.car.theta_rad;
        row[c.theta[1]] = st.car.dtheta_radps;
        row[c.theta[2]] = st.car.ddtheta_radps2;
        for i in 0..self.p.k {
            row[c.disp_magnet + i] = st.car.u_m + self.p.d[i] * st.car.theta_rad;
            row[c.vel_magnet + i] = st.car.du_mps + self.p.d[i] * st.car.dtheta_radps;
            row[c.accel_magnet + i] = st.car.ddu_mps2 + self.p.d[i] * st.car.ddtheta_radps2;
            row[c.gap + i] = st.gap_m[i];
            row[c.current + i] = st.gamma_apm[i] * st.gap_m[i];
            row[c.voltage + i] = st.voltage_v[i];
            row[c.force + i] = st.force_n[i];
        }
        row[c.lqr] = st.lqr_force_n;
        row[c.aero[0]] = st.aero.lift_n;
        row[c.aero[1]] = st.aero.moment_nm;
        row[c.iter[0]] = st.last_iterations as f64;
        row[c.iter[1]] = st.last_residual;
        for j in 0..self.p.spans {
            let (d, a, a_low) = if st.span_touched[j] {
                self.span.midspan(&st.spans[j], LOW_MODE_LIMIT_HZ)
            } else {
                (0.0, 0.0, 0.0)
            };
            row[c.mid_disp + j] = d;
            row[c.mid_acc + j] = a;
            row[c.mid_acc_low + j] = a_low;
        }
        self.recording.push_row(row);
    }
}
