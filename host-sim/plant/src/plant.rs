//! [`Plant`]: the state, the constants, the models, the integrator's workspace and the
//! recording, and the per-tick interface the runner calls: [`Plant::sense`] → (controller) →
//! [`Plant::apply`] → [`Plant::advance`].

use maglev_scenario::VehicleDerived;
use maglev_scenario::{ModalIntegration, Scenario, ValidScenario};
use maglev_shared::status::sensor;
use maglev_shared::{CommandSample, SAMPLE_VERSION, SensorSample};
use maglev_wind::{Aerodynamics, WindField};

use crate::car::force_and_moment;
use crate::iteration::Workspace;
use crate::loop_closure::LoopClosure;
use crate::params::Params;
use crate::recording::{Event, EventKind, Metrics, Recording};
use crate::span::{FreeBank, ModalScheme, SpanModel, SpanState};
use crate::state::{PlantState, StepReport};
use crate::wind_path::WindPath;
use crate::{Irregularity, LOW_MODE_LIMIT_HZ, PlantError, PlantOptions};

/// The whole plant: state, constants, models, workspace and the recording.
pub struct Plant {
    /// State.
    pub state: PlantState,
    pub(crate) p: Params,
    pub(crate) closure: LoopClosure,
    pub(crate) span: SpanModel,
    pub(crate) irregularity: Irregularity,
    pub(crate) wind: Option<WindPath>,
    /// The odd modes of the spans the car has left (see [`FreeBank`]).
    pub(crate) free: FreeBank,
    pub(crate) ws: Workspace,
    pub(crate) recording: Recording,
    total_ticks: u32,
    events_reported: usize,
    sensor_noise: crate::sensors::SensorNoise,
}

impl Plant {
    /// Build the plant of a validated scenario: derived parameters
    /// (`maglev_scenario::VehicleDerived`), the irregularity profile (Eq. 30), the wind
    /// field (Eqs. 23–25, only when `wind.enabled`), and the equilibrium initial state.
    pub fn new(scenario: &ValidScenario) -> Result<Self, PlantError> {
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

    /// Validate `scenario` (the one validation) and build its plant ([`Plant::new`]).
    pub fn from_scenario(scenario: Scenario) -> Result<Self, PlantError> {
        Self::new(&scenario.validate()?)
    }

    /// [`Plant::new`] with explicit options (`opts.modal_scheme` overrides
    /// `sim.modal_scheme`).
    pub fn with_options(scenario: &ValidScenario, opts: PlantOptions) -> Result<Self, PlantError> {
        let s: &Scenario = scenario;
        // Plant ≠ model: the true plant's constants (plant_error.*); r0 is the true R0.
        let (dv, _r0_true) = crate::plant_error::true_plant(
            VehicleDerived::from_scenario(s),
            s.magnets.resistance_ohm,
            &s.plant_error,
        );
        let (p, closure) = Params::derive(s, &dv, &opts)?;
        let span = SpanModel::new(
            s.guideway.span_length_m,
            s.guideway.flexural_rigidity_nm2,
            s.guideway.mass_per_m_kgpm,
            s.guideway.damping_nspm2,
            s.guideway.modes as usize,
            p.h,
            opts.modal_scheme,
        )?;
        let duration = s.duration_s();
        // 1 ≤ ticks ≤ maglev_scenario::MAX_TICKS: a rule of the valid scenario.
        let total_ticks = s.tick_count() as u32;
        let guideway_end = p.geo.approach + p.geo.spans as f64 * p.geo.span_length;
        let irregularity = if s.irregularity.enabled {
            Irregularity::generate(
                &s.irregularity,
                p.geo.approach,
                guideway_end.max(p.geo.v * duration) + s.vehicle.length_m + 1.0,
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
            Some(WindPath::new(field, aero, p.period, p.h, p.substeps))
        } else {
            None
        };
        let mut recording = Recording::new(p.k, p.geo.spans, total_ticks as usize + 1);
        recording.load_form = s.guideway.load_form;
        recording.modal_scheme = match opts.modal_scheme {
            ModalScheme::Exact => ModalIntegration::Exact,
            ModalScheme::Newmark => ModalIntegration::Newmark,
        };
        recording.plant_step_s = p.h;
        recording.weight_n = p.car.f0;
        let ws = Workspace::sized(p.k, span.modes(), p.geo.max_active_spans(), &recording);
        let free = FreeBank::new(&span, p.geo.spans, LOW_MODE_LIMIT_HZ);
        let mut plant = Self {
            state: PlantState::default(),
            p,
            closure,
            span,
            irregularity,
            wind,
            free,
            ws,
            recording,
            total_ticks,
            events_reported: 0,
            sensor_noise: crate::sensors::SensorNoise::new(&s.sensors, s.seed),
        };
        plant.init_equilibrium();
        plant.record_row();
        Ok(plant)
    }

    /// The exact static equilibrium on rigid ground (NOTES #21): γ = γ0, G_k = f0/K,
    /// V_k = R0 γ0 h_k.
    fn init_equilibrium(&mut self) {
        let k = self.p.k;
        let g0 = self.p.coil.gamma0;
        let mut st = PlantState {
            gamma_apm: vec![g0; k],
            pid_integral: vec![0.0; k],
            gap_m: vec![0.0; k],
            force_n: vec![self.p.coil.force_n(g0); k],
            voltage_v: vec![0.0; k],
            held_voltage_v: vec![0.0; k],
            spans: vec![SpanState::at_rest(self.span.modes()); self.p.geo.spans],
            even_lag_steps: vec![0; self.p.geo.spans],
            span_touched: vec![false; self.p.geo.spans],
            in_contact: vec![false; k],
            out_of_band: vec![false; k],
            ..PlantState::default()
        };
        for i in 0..k {
            let x = self.p.geo.magnet_x(i, 0.0);
            let gap = self.p.coil.h0 + self.irregularity.at(x);
            st.gap_m[i] = gap;
            let vb = self.p.coil.r0 * self.p.coil.gamma0 * gap;
            self.p.v_bias[i] = vb;
            st.voltage_v[i] = vb;
            st.held_voltage_v[i] = vb;
        }
        let (sum_g, sum_gd) = force_and_moment(&st.force_n, &self.p.geo.d);
        st.car.ddu_mps2 = (sum_g - self.p.car.f0) / self.p.car.m0;
        st.car.ddtheta_radps2 = sum_gd / self.p.car.inertia;
        st.aero = match &self.wind {
            None => Default::default(),
            Some(w) => w.forces_at(&self.p.geo, 0.0, 0.0),
        };
        st.car.ddu_mps2 += st.aero.lift_n / self.p.car.m0;
        st.car.ddtheta_radps2 += st.aero.moment_nm / self.p.car.inertia;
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

    /// What the recording keeps in memory from now on (see [`crate::Retention`]).
    pub fn set_retention(&mut self, r: crate::Retention) {
        self.recording.set_retention(r);
    }

    /// The run's metrics from the recording (Eq. 31, NOTES #20).
    pub fn metrics(&self) -> Metrics {
        self.recording.metrics()
    }

    /// Bring the spans the car has left up to the current time in [`PlantState::spans`]: their
    /// odd modes back from the free bank, their lagging even modes stepped; done by
    /// [`Plant::advance`] when the run ends.
    pub fn catch_up_spans(&mut self) {
        for (j, st) in self.state.spans.iter_mut().enumerate() {
            self.free.release(j, st);
        }
        for (st, lag) in self
            .state
            .spans
            .iter_mut()
            .zip(self.state.even_lag_steps.iter_mut())
        {
            self.span.catch_up_even(st, core::mem::take(lag));
        }
    }

    /// What the sensors read now: gaps, currents i_k = γ_k h_k, the midpoint accelerometer
    /// (ü_v, gravity removed), the front one at the leading magnet d_1 (ü_v + d_1 θ̈_v, Eq. 1's
    /// rigid body) and the truth state (`TRUTH_VALID`).
    pub fn sense(&self) -> SensorSample {
        let k = self.p.k;
        let mut s = SensorSample::zeroed(k as u32);
        s.tick = self.state.tick;
        for i in 0..k {
            s.gap_m[i] = self.state.gap_m[i] as f32;
            s.current_a[i] = (self.state.gamma_apm[i] * self.state.gap_m[i]) as f32;
        }
        let car = &self.state.car;
        s.accel_mps2 = car.ddu_mps2 as f32;
        let d_front = self.p.geo.d.first().copied().unwrap_or(0.0);
        s.accel_front_mps2 = (car.ddu_mps2 + d_front * car.ddtheta_radps2) as f32;
        s.truth_disp_m = self.state.car.u_m as f32;
        s.truth_vel_mps = self.state.car.du_mps as f32;
        let valid = ((1u32 << k) - 1) << sensor::MAGNET_VALID_SHIFT;
        s.status = sensor::TRUTH_VALID
            | sensor::ACCEL_VALID
            | sensor::ACCEL_FRONT_VALID
            | (valid & sensor::MAGNET_VALID_MASK);
        self.sensor_noise.corrupt(&mut s);
        s
    }

    /// Hold this command for the next control period (sampled loop; ignored in the paper loop).
    /// Voltages are clamped to the amplifier range and the force to ±`force_limit_n`; a
    /// non-finite value, a wrong version or magnet count keeps the previous value and is
    /// recorded as a [`EventKind::BadCommand`] event.
    pub fn apply(&mut self, cmd: &CommandSample) {
        if !self.closure.takes_commands() {
            return;
        }
        let k = self.p.k;
        let mut bad = cmd.version != SAMPLE_VERSION || cmd.magnet_count as usize != k;
        if !bad {
            for i in 0..k {
                let v = cmd.voltage_v[i] as f64;
                if v.is_finite() {
                    self.state.held_voltage_v[i] = v.clamp(self.p.coil.v_min, self.p.coil.v_max);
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
            self.push_event(EventKind::BadCommand, None, cmd.magnet_count as f64);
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
        for sub in 0..self.p.substeps {
            let out = self.substep(sub);
            report.iterations = report.iterations.max(out.iterations);
            report.residual = report.residual.max(out.residual);
            if !out.converged && out.residual.is_finite() {
                self.recording.not_converged_steps += 1;
                if !self.state.not_converged_run {
                    self.push_event(EventKind::NotConverged, None, out.residual);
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
        let stop = if non_finite {
            self.push_event(EventKind::NonFinite, None, f64::NAN);
            true
        } else {
            let stop = self.check_gaps();
            self.record_row();
            stop
        };
        if stop {
            self.state.stopped = true;
        }
        report.tick = self.state.tick;
        report.events = self.recording.events[events_before..].to_vec();
        self.events_reported = self.recording.events.len();
        report.stop = stop;
        report.finished = self.is_finished();
        if report.finished {
            self.catch_up_spans();
            self.recording.settle();
        }
        Ok(report)
    }

    /// Contact and gap-band events (once per excursion); whether one asks the run to stop.
    fn check_gaps(&mut self) -> bool {
        let mut stop = false;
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
        stop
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
}
