//! Per-tick recording (columnar, preallocated), events, and the run's metrics (Eq. 31, NOTES #20).

/// What happened (each [`Event`] also carries its tick and magnet).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EventKind {
    /// The gap of a magnet reached h ≤ 0 (assumption 2 of Section 2 violated).
    Contact,
    /// The gap of a magnet left `[sim.gap_band_min_m, sim.gap_band_max_m]`.
    GapBand,
    /// The corrector iteration of Section 4 did not reach `sim.tolerance` in
    /// `sim.max_iterations` (first step of a run of such steps; the plant goes on).
    NotConverged,
    /// The state became NaN or infinite; the run stops.
    NonFinite,
    /// A command carried a non-finite voltage or force; the previous value was held.
    BadCommand,
}

/// One event.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Event {
    /// Tick at whose end it was detected (t = tick · control period).
    pub tick: u32,
    /// Time [s].
    pub t_s: f64,
    /// What happened.
    pub kind: EventKind,
    /// Magnet index k (0-based, nose first as in `vehicle.magnet_positions_m`), if any.
    pub magnet: Option<u32>,
    /// The offending value: the gap [m] for contact/gap band, the residual for non-convergence.
    pub value: f64,
}

/// Column indices of a [`Recording`] for K magnets and N spans.
#[derive(Clone, Debug)]
pub struct Columns {
    /// Time t [s].
    pub t: usize,
    /// Car nose position x = v t [m] (span 1 starts at `guideway.approach_length_m`).
    pub x: usize,
    /// u_v [m], u̇_v [m/s], ü_v [m/s²] at the car's midpoint (Eq. 1).
    pub u: [usize; 3],
    /// θ_v [rad], θ̇_v [rad/s], θ̈_v [rad/s²] (Eq. 1).
    pub theta: [usize; 3],
    /// u_v + d_k θ_v at each magnet [m], K columns from here.
    pub disp_magnet: usize,
    /// u̇_v + d_k θ̇_v at each magnet [m/s], K columns.
    pub vel_magnet: usize,
    /// ü_v + d_k θ̈_v at each magnet [m/s²] (Eq. 31), K columns.
    pub accel_magnet: usize,
    /// Gap h_k [m] (Eq. 2), K columns from here.
    pub gap: usize,
    /// Current i_k [A], K columns.
    pub current: usize,
    /// Coil voltage V_k in effect over the step that ended at this tick [V], K columns.
    pub voltage: usize,
    /// Levitation force G_k [N] (Eq. 2), K columns.
    pub force: usize,
    /// LQR force g in effect [N] (Eq. 14).
    pub lqr: usize,
    /// Aerodynamic lift F_y [N] and moment M_z [N m] (Eq. 26).
    pub aero: [usize; 2],
    /// Corrector iterations of the last plant step, and its residual.
    pub iter: [usize; 2],
    /// Mid-span deflection of span j [m], N columns.
    pub mid_disp: usize,
    /// Mid-span acceleration of span j, all modes [m/s²], N columns.
    pub mid_acc: usize,
    /// Mid-span acceleration of span j, modes ≤ 100 Hz only [m/s²] (NOTES #20), N columns.
    pub mid_acc_low: usize,
    /// Total number of columns.
    pub count: usize,
    /// K.
    pub magnets: usize,
    /// N.
    pub spans: usize,
}

impl Columns {
    fn new(magnets: usize, spans: usize) -> (Self, Vec<String>) {
        let mut names: Vec<String> = Vec::new();
        let mut add = |n: String| {
            names.push(n);
            names.len() - 1
        };
        let t = add("t_s".into());
        let x = add("x_m".into());
        let u = [
            add("u_v_m".into()),
            add("du_v_mps".into()),
            add("ddu_v_mps2".into()),
        ];
        let theta = [
            add("theta_v_rad".into()),
            add("dtheta_v_radps".into()),
            add("ddtheta_v_radps2".into()),
        ];
        let mut block = |prefix: &str, unit: &str, n: usize| {
            let first = names.len();
            for k in 1..=n {
                names.push(format!("{prefix}{k}_{unit}"));
            }
            first
        };
        let disp_magnet = block("u_magnet", "m", magnets);
        let vel_magnet = block("du_magnet", "mps", magnets);
        let accel_magnet = block("a_magnet", "mps2", magnets);
        let gap = block("gap", "m", magnets);
        let current = block("current", "a", magnets);
        let voltage = block("voltage", "v", magnets);
        let force = block("force", "n", magnets);
        let mut add = |n: &str| {
            names.push(n.into());
            names.len() - 1
        };
        let lqr = add("lqr_force_n");
        let aero = [add("f_y_n"), add("m_z_nm")];
        let iter = [add("iterations"), add("residual")];
        let mut block = |prefix: &str, unit: &str, n: usize| {
            let first = names.len();
            for k in 1..=n {
                names.push(format!("span{k}_{prefix}_{unit}"));
            }
            first
        };
        let mid_disp = block("mid_disp", "m", spans);
        let mid_acc = block("mid_acc", "mps2", spans);
        let mid_acc_low = block("mid_acc_le100hz", "mps2", spans);
        let count = names.len();
        (
            Self {
                t,
                x,
                u,
                theta,
                disp_magnet,
                vel_magnet,
                accel_magnet,
                gap,
                current,
                voltage,
                force,
                lqr,
                aero,
                iter,
                mid_disp,
                mid_acc,
                mid_acc_low,
                count,
                magnets,
                spans,
            },
            names,
        )
    }
}

/// Everything recorded per tick, one `Vec<f64>` per column (preallocated for the whole run),
/// plus the events. Row i is the state at t = i · control period.
#[derive(Clone, Debug)]
pub struct Recording {
    /// Column indices.
    pub cols: Columns,
    names: Vec<String>,
    data: Vec<Vec<f64>>,
    /// Events in the order they happened.
    pub events: Vec<Event>,
    /// Steps whose corrector iteration did not converge.
    pub not_converged_steps: u64,
    /// The girder load form the run used (NOTES #11): "physical" or "paper".
    pub load_form: &'static str,
    /// The modal integration scheme: "exact" or "newmark" (NOTES #20).
    pub modal_scheme: &'static str,
    /// Plant step [s].
    pub plant_step_s: f64,
    /// The car's weight f0 [N] (for g_max/f0).
    pub weight_n: f64,
}

impl Recording {
    pub(crate) fn new(magnets: usize, spans: usize, rows: usize) -> Self {
        let (cols, names) = Columns::new(magnets, spans);
        let data = (0..cols.count).map(|_| Vec::with_capacity(rows)).collect();
        Self {
            cols,
            names,
            data,
            events: Vec::new(),
            not_converged_steps: 0,
            load_form: "physical",
            modal_scheme: "exact",
            plant_step_s: 0.0,
            weight_n: f64::NAN,
        }
    }

    /// Column names, in column order (for CSV headers).
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// All columns, in the order of [`Recording::names`].
    pub fn columns(&self) -> &[Vec<f64>] {
        &self.data
    }

    /// One column by index.
    pub fn col(&self, i: usize) -> &[f64] {
        self.data.get(i).map(|v| v.as_slice()).unwrap_or(&[])
    }

    /// One column by name.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.data[i].as_slice())
    }

    /// Number of recorded rows (ticks, including t = 0).
    pub fn len(&self) -> usize {
        self.data.first().map(|c| c.len()).unwrap_or(0)
    }

    /// No rows yet.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Append one row; `row` must have `cols.count` entries.
    pub(crate) fn push_row(&mut self, row: &[f64]) {
        for (c, v) in self.data.iter_mut().zip(row.iter()) {
            c.push(*v);
        }
    }

    /// The run's summary figures (Eq. 31, NOTES #20).
    pub fn metrics(&self) -> Metrics {
        let c = &self.cols;
        let max_abs = |first: usize, n: usize| -> f64 {
            (first..first + n)
                .flat_map(|i| self.data[i].iter())
                .fold(0.0f64, |m, v| m.max(v.abs()))
        };
        let gaps = (c.gap..c.gap + c.magnets).flat_map(|i| self.data[i].iter());
        let (gmin, gmax) = gaps.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(*v), hi.max(*v))
        });
        Metrics {
            a_v_max_mps2: max_abs(c.accel_magnet, c.magnets),
            a_mid_max_mps2: max_abs(c.mid_acc, c.spans),
            a_mid_max_le100hz_mps2: max_abs(c.mid_acc_low, c.spans),
            a_mid_max_midpoint_mps2: max_abs(c.u[2], 1),
            mid_disp_max_m: max_abs(c.mid_disp, c.spans),
            gap_min_m: gmin,
            gap_max_m: gmax,
            lqr_force_max_n: max_abs(c.lqr, 1),
            g_max_over_f0: max_abs(c.lqr, 1) / self.weight_n,
            ticks: self.len().saturating_sub(1) as u64,
            not_converged_steps: self.not_converged_steps,
            events: self.events.clone(),
        }
    }
}

/// Summary figures of one run, computed from its [`Recording`].
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Metrics {
    /// a_v,max = max |ü_v + d_k θ̈_v| over ticks and magnets [m/s²] (Eq. 31).
    pub a_v_max_mps2: f64,
    /// Largest |mid-span acceleration| of any span, all modes [m/s²] (Figs. 12, 18; NOTES #20).
    pub a_mid_max_mps2: f64,
    /// The same limited to modes ≤ 100 Hz [m/s²] (NOTES #20).
    pub a_mid_max_le100hz_mps2: f64,
    /// Largest |ü_v| at the car's midpoint [m/s²] (Figs. 20–21).
    pub a_mid_max_midpoint_mps2: f64,
    /// Largest |mid-span deflection| of any span [m].
    pub mid_disp_max_m: f64,
    /// Smallest gap of any magnet [m].
    pub gap_min_m: f64,
    /// Largest gap of any magnet [m].
    pub gap_max_m: f64,
    /// Largest |LQR force| [N].
    pub lqr_force_max_n: f64,
    /// g_max/f0: largest |LQR force| over the weight (Fig. 19).
    pub g_max_over_f0: f64,
    /// Ticks simulated.
    pub ticks: u64,
    /// Plant steps whose iteration did not converge.
    pub not_converged_steps: u64,
    /// All events.
    pub events: Vec<Event>,
}

impl Metrics {
    /// Whether any magnet touched the guideway (a [`EventKind::Contact`] event).
    pub fn contact(&self) -> bool {
        self.events.iter().any(|e| e.kind == EventKind::Contact)
    }
}
