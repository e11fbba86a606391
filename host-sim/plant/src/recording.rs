//! Per-tick recording: typed [`Channel`]s laid out in [`Columns`], a [`Retention`] policy
//! (everything, some channels, or only the last row for a run streamed to disk), events, and
//! the run's [`Metrics`] computed online row by row (Eq. 31, NOTES #20), so they do not need the
//! history.

use maglev_scenario::{GuidewayLoadForm, ModalIntegration};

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

/// One recorded quantity. Magnets `k` and spans `j` are 0-based (nose first, span 1 first);
/// their CSV names count from 1 (`gap1_m`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Channel {
    /// Time t [s].
    Time,
    /// Car nose position x = v t [m] (span 1 starts at `guideway.approach_length_m`).
    Position,
    /// u_v at the car's midpoint [m] (Eq. 1).
    CarDisp,
    /// u̇_v [m/s].
    CarVel,
    /// ü_v [m/s²].
    CarAccel,
    /// θ_v [rad] (Eq. 1).
    Pitch,
    /// θ̇_v [rad/s].
    PitchRate,
    /// θ̈_v [rad/s²].
    PitchAccel,
    /// u_v + d_k θ_v at magnet k [m].
    MagnetDisp(u16),
    /// u̇_v + d_k θ̇_v at magnet k [m/s].
    MagnetVel(u16),
    /// ü_v + d_k θ̈_v at magnet k [m/s²] (Eq. 31).
    MagnetAccel(u16),
    /// Gap h_k [m] (Eq. 2).
    Gap(u16),
    /// Current i_k [A].
    Current(u16),
    /// Coil voltage V_k in effect over the step that ended at this tick [V].
    Voltage(u16),
    /// Levitation force G_k [N] (Eq. 2).
    Force(u16),
    /// LQR force g in effect [N] (Eq. 14).
    LqrForce,
    /// Aerodynamic lift F_y [N] (Eq. 26).
    AeroLift,
    /// Aerodynamic moment M_z [N m] (Eq. 26).
    AeroMoment,
    /// Corrector iterations of the last plant step (Section 4).
    Iterations,
    /// Residual of the last corrector iteration.
    Residual,
    /// Mid-span deflection of span j [m].
    SpanMidDisp(u16),
    /// Mid-span acceleration of span j, all modes [m/s²].
    SpanMidAcc(u16),
    /// Mid-span acceleration of span j, modes ≤ 100 Hz only [m/s²] (NOTES #20).
    SpanMidAccLe100Hz(u16),
}

impl Channel {
    /// `(prefix, index, suffix)` of the CSV name: `prefix{index+1}_suffix` or `prefix_suffix`.
    fn name_parts(self) -> (&'static str, Option<u16>, &'static str) {
        use Channel::*;
        match self {
            Time => ("t", None, "s"),
            Position => ("x", None, "m"),
            CarDisp => ("u_v", None, "m"),
            CarVel => ("du_v", None, "mps"),
            CarAccel => ("ddu_v", None, "mps2"),
            Pitch => ("theta_v", None, "rad"),
            PitchRate => ("dtheta_v", None, "radps"),
            PitchAccel => ("ddtheta_v", None, "radps2"),
            MagnetDisp(k) => ("u_magnet", Some(k), "m"),
            MagnetVel(k) => ("du_magnet", Some(k), "mps"),
            MagnetAccel(k) => ("a_magnet", Some(k), "mps2"),
            Gap(k) => ("gap", Some(k), "m"),
            Current(k) => ("current", Some(k), "a"),
            Voltage(k) => ("voltage", Some(k), "v"),
            Force(k) => ("force", Some(k), "n"),
            LqrForce => ("lqr_force", None, "n"),
            AeroLift => ("f_y", None, "n"),
            AeroMoment => ("m_z", None, "nm"),
            Iterations => ("iterations", None, ""),
            Residual => ("residual", None, ""),
            SpanMidDisp(j) => ("mid_disp", Some(j), "m"),
            SpanMidAcc(j) => ("mid_acc", Some(j), "mps2"),
            SpanMidAccLe100Hz(j) => ("mid_acc_le100hz", Some(j), "mps2"),
        }
    }

    /// The column name in `timeseries.csv` (e.g. `gap1_m`, `span2_mid_disp_m`, `iterations`).
    pub fn csv_name(self) -> String {
        let (prefix, index, suffix) = self.name_parts();
        let sep = if suffix.is_empty() { "" } else { "_" };
        match (self, index) {
            (
                Channel::SpanMidDisp(_) | Channel::SpanMidAcc(_) | Channel::SpanMidAccLe100Hz(_),
                Some(j),
            ) => {
                format!("span{}_{prefix}{sep}{suffix}", j + 1)
            }
            (_, Some(k)) => format!("{prefix}{}{sep}{suffix}", k + 1),
            (_, None) => format!("{prefix}{sep}{suffix}"),
        }
    }

    /// Its place in the MCAP file: the topic and the field of the JSON message (`/plant`, one
    /// message per recorded row; the field is the CSV name).
    pub fn mcap_name(self) -> (&'static str, String) {
        ("/plant", self.csv_name())
    }

    /// The SI unit (`1` for dimensionless counts and residuals).
    pub fn unit(self) -> &'static str {
        match self.name_parts().2 {
            "s" => "s",
            "m" => "m",
            "mps" => "m/s",
            "mps2" => "m/s²",
            "rad" => "rad",
            "radps" => "rad/s",
            "radps2" => "rad/s²",
            "a" => "A",
            "v" => "V",
            "n" => "N",
            "nm" => "N m",
            _ => "1",
        }
    }

    /// The channels of a recording of K magnets and N spans, in column order.
    pub fn layout(magnets: usize, spans: usize) -> Vec<Channel> {
        use Channel::*;
        let mut v = vec![
            Time, Position, CarDisp, CarVel, CarAccel, Pitch, PitchRate, PitchAccel,
        ];
        let per_magnet: [fn(u16) -> Channel; 7] = [
            MagnetDisp,
            MagnetVel,
            MagnetAccel,
            Gap,
            Current,
            Voltage,
            Force,
        ];
        for f in per_magnet {
            v.extend((0..magnets as u16).map(f));
        }
        v.extend([LqrForce, AeroLift, AeroMoment, Iterations, Residual]);
        let per_span: [fn(u16) -> Channel; 3] = [SpanMidDisp, SpanMidAcc, SpanMidAccLe100Hz];
        for f in per_span {
            v.extend((0..spans as u16).map(f));
        }
        v
    }
}

impl std::fmt::Display for Channel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.csv_name())
    }
}

/// Column indices of a [`Recording`] for K magnets and N spans (first column of each block;
/// [`Columns::index`] maps any [`Channel`]).
#[derive(Clone, Debug)]
pub struct Columns {
    /// [`Channel::Time`].
    pub t: usize,
    /// [`Channel::Position`].
    pub x: usize,
    /// u_v, u̇_v, ü_v ([`Channel::CarDisp`], …).
    pub u: [usize; 3],
    /// θ_v, θ̇_v, θ̈_v ([`Channel::Pitch`], …).
    pub theta: [usize; 3],
    /// [`Channel::MagnetDisp`] of magnet 0; K columns from here.
    pub disp_magnet: usize,
    /// [`Channel::MagnetVel`], K columns.
    pub vel_magnet: usize,
    /// [`Channel::MagnetAccel`], K columns.
    pub accel_magnet: usize,
    /// [`Channel::Gap`], K columns.
    pub gap: usize,
    /// [`Channel::Current`], K columns.
    pub current: usize,
    /// [`Channel::Voltage`], K columns.
    pub voltage: usize,
    /// [`Channel::Force`], K columns.
    pub force: usize,
    /// [`Channel::LqrForce`].
    pub lqr: usize,
    /// [`Channel::AeroLift`], [`Channel::AeroMoment`].
    pub aero: [usize; 2],
    /// [`Channel::Iterations`], [`Channel::Residual`].
    pub iter: [usize; 2],
    /// [`Channel::SpanMidDisp`], N columns.
    pub mid_disp: usize,
    /// [`Channel::SpanMidAcc`], N columns.
    pub mid_acc: usize,
    /// [`Channel::SpanMidAccLe100Hz`], N columns.
    pub mid_acc_low: usize,
    /// Total number of columns.
    pub count: usize,
    /// K.
    pub magnets: usize,
    /// N.
    pub spans: usize,
}

impl Columns {
    /// The layout of [`Channel::layout`].
    pub fn new(magnets: usize, spans: usize) -> Self {
        let (k, n) = (magnets, spans);
        // Column order of Channel::layout: 8 car columns, 7 K-blocks, 5 scalars, 3 N-blocks.
        let magnet0 = 8;
        let scalars = magnet0 + 7 * k;
        let span0 = scalars + 5;
        Self {
            t: 0,
            x: 1,
            u: [2, 3, 4],
            theta: [5, 6, 7],
            disp_magnet: magnet0,
            vel_magnet: magnet0 + k,
            accel_magnet: magnet0 + 2 * k,
            gap: magnet0 + 3 * k,
            current: magnet0 + 4 * k,
            voltage: magnet0 + 5 * k,
            force: magnet0 + 6 * k,
            lqr: scalars,
            aero: [scalars + 1, scalars + 2],
            iter: [scalars + 3, scalars + 4],
            mid_disp: span0,
            mid_acc: span0 + n,
            mid_acc_low: span0 + 2 * n,
            count: span0 + 3 * n,
            magnets,
            spans,
        }
    }

    /// The column of a channel (None for a magnet or span this layout does not have).
    pub fn index(&self, c: Channel) -> Option<usize> {
        use Channel::*;
        let magnet =
            |first: usize, k: u16| (usize::from(k) < self.magnets).then(|| first + usize::from(k));
        let span =
            |first: usize, j: u16| (usize::from(j) < self.spans).then(|| first + usize::from(j));
        match c {
            Time => Some(self.t),
            Position => Some(self.x),
            CarDisp => Some(self.u[0]),
            CarVel => Some(self.u[1]),
            CarAccel => Some(self.u[2]),
            Pitch => Some(self.theta[0]),
            PitchRate => Some(self.theta[1]),
            PitchAccel => Some(self.theta[2]),
            MagnetDisp(k) => magnet(self.disp_magnet, k),
            MagnetVel(k) => magnet(self.vel_magnet, k),
            MagnetAccel(k) => magnet(self.accel_magnet, k),
            Gap(k) => magnet(self.gap, k),
            Current(k) => magnet(self.current, k),
            Voltage(k) => magnet(self.voltage, k),
            Force(k) => magnet(self.force, k),
            LqrForce => Some(self.lqr),
            AeroLift => Some(self.aero[0]),
            AeroMoment => Some(self.aero[1]),
            Iterations => Some(self.iter[0]),
            Residual => Some(self.iter[1]),
            SpanMidDisp(j) => span(self.mid_disp, j),
            SpanMidAcc(j) => span(self.mid_acc, j),
            SpanMidAccLe100Hz(j) => span(self.mid_acc_low, j),
        }
    }
}

/// Which rows a [`Recording`] keeps in memory. The metrics and the last row are kept in every
/// case.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Retention {
    /// Every row of every channel (the default; tests and short in-process runs).
    #[default]
    All,
    /// Every row of these channels only (time histories a study asked for).
    Channels(Vec<Channel>),
    /// No history: the caller takes each row with [`Recording::last_row`] as it is pushed
    /// (a run streamed to disk; memory does not grow with the run).
    LastRow,
}

/// Rows preallocated at most (≈ 17 min at 1 kHz); longer kept histories grow by doubling.
const MAX_PREALLOCATED_ROWS: usize = 1 << 20;

/// Everything recorded per tick, one `Vec<f64>` per kept column, plus the events. Row i is the
/// state at t = i · control period.
#[derive(Clone, Debug)]
pub struct Recording {
    /// Column indices.
    pub cols: Columns,
    channels: Vec<Channel>,
    names: Vec<String>,
    keep: Vec<bool>,
    /// Some entry of `keep` is set.
    any_kept: bool,
    data: Vec<Vec<f64>>,
    last: Vec<f64>,
    rows: usize,
    peaks: Peaks,
    /// Events in the order they happened.
    pub events: Vec<Event>,
    /// Steps whose corrector iteration did not converge.
    pub not_converged_steps: u64,
    /// The girder load form the run used (NOTES #11).
    pub load_form: GuidewayLoadForm,
    /// The modal integration scheme (NOTES #20).
    pub modal_scheme: ModalIntegration,
    /// Plant step [s].
    pub plant_step_s: f64,
    /// The car's weight f0 [N] (for g_max/f0).
    pub weight_n: f64,
}

impl Recording {
    pub(crate) fn new(magnets: usize, spans: usize, rows: usize) -> Self {
        let cols = Columns::new(magnets, spans);
        let channels = Channel::layout(magnets, spans);
        debug_assert_eq!(channels.len(), cols.count);
        let names = channels.iter().map(|c| c.csv_name()).collect();
        let cap = rows.min(MAX_PREALLOCATED_ROWS);
        let data = (0..cols.count).map(|_| Vec::with_capacity(cap)).collect();
        Self {
            keep: vec![true; cols.count],
            any_kept: true,
            last: vec![0.0; cols.count],
            cols,
            channels,
            names,
            data,
            rows: 0,
            peaks: Peaks::default(),
            events: Vec::new(),
            not_converged_steps: 0,
            load_form: GuidewayLoadForm::Physical,
            modal_scheme: ModalIntegration::Exact,
            plant_step_s: 0.0,
            weight_n: f64::NAN,
        }
    }

    /// Keep only what `r` asks for from now on; history already kept of a dropped channel is
    /// freed.
    pub fn set_retention(&mut self, r: Retention) {
        let keep: Vec<bool> = match &r {
            Retention::All => vec![true; self.cols.count],
            Retention::LastRow => vec![false; self.cols.count],
            Retention::Channels(list) => {
                let mut k = vec![false; self.cols.count];
                for i in list.iter().filter_map(|c| self.cols.index(*c)) {
                    k[i] = true;
                }
                k
            }
        };
        for (i, (col, &kept)) in self.data.iter_mut().zip(&keep).enumerate() {
            if !kept {
                *col = Vec::new();
            } else if !self.keep[i] {
                // A channel kept from now on only: its column starts here (empty before).
                col.clear();
            }
        }
        self.any_kept = keep.iter().any(|k| *k);
        self.keep = keep;
    }

    /// The channels, in column order.
    pub fn channels(&self) -> &[Channel] {
        &self.channels
    }

    /// Column names, in column order (for CSV headers).
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// All columns, in the order of [`Recording::names`] (empty for channels not kept).
    pub fn columns(&self) -> &[Vec<f64>] {
        &self.data
    }

    /// One column by index.
    pub fn col(&self, i: usize) -> &[f64] {
        self.data.get(i).map(|v| v.as_slice()).unwrap_or(&[])
    }

    /// One channel's history (None when this layout has no such magnet/span or it is not kept).
    pub fn channel(&self, c: Channel) -> Option<&[f64]> {
        let i = self.cols.index(c)?;
        self.keep[i].then(|| self.data[i].as_slice())
    }

    /// One column by CSV name.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        let i = self.names.iter().position(|n| n == name)?;
        self.keep[i].then(|| self.data[i].as_slice())
    }

    /// The row pushed last (row 0 right after the plant is built), in column order.
    pub fn last_row(&self) -> &[f64] {
        &self.last
    }

    /// Number of recorded rows (ticks, including t = 0), kept in memory or not.
    pub fn len(&self) -> usize {
        self.rows
    }

    /// No rows yet.
    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }

    /// Append one row; `row` must have `cols.count` entries.
    pub(crate) fn push_row(&mut self, row: &[f64]) {
        self.peaks.update(&self.cols, row);
        self.last.copy_from_slice(row);
        if !self.any_kept {
            // `Retention::LastRow`: no history to append to
            self.rows += 1;
            return;
        }
        for ((c, v), &kept) in self.data.iter_mut().zip(row.iter()).zip(&self.keep) {
            if kept {
                c.push(*v);
            }
        }
        self.rows += 1;
    }

    /// The run's summary figures (Eq. 31, NOTES #20), from the rows pushed so far.
    pub fn metrics(&self) -> Metrics {
        let p = &self.peaks;
        Metrics {
            a_v_max_mps2: p.a_v,
            a_mid_max_mps2: p.a_mid,
            a_mid_max_le100hz_mps2: p.a_mid_low,
            a_car_mid_max_mps2: p.a_car_mid,
            mid_disp_max_m: p.mid_disp,
            gap_min_m: p.gap_min,
            gap_max_m: p.gap_max,
            lqr_force_max_n: p.lqr,
            g_max_over_f0: p.lqr / self.weight_n,
            ticks: self.rows.saturating_sub(1) as u64,
            not_converged_steps: self.not_converged_steps,
            events: self.events.clone(),
        }
    }
}

/// Running extremes behind [`Metrics`] (max |·| starts at 0, as a fold over the history would).
#[derive(Clone, Copy, Debug)]
struct Peaks {
    a_v: f64,
    a_mid: f64,
    a_mid_low: f64,
    a_car_mid: f64,
    mid_disp: f64,
    gap_min: f64,
    gap_max: f64,
    lqr: f64,
}

impl Default for Peaks {
    fn default() -> Self {
        Self {
            a_v: 0.0,
            a_mid: 0.0,
            a_mid_low: 0.0,
            a_car_mid: 0.0,
            mid_disp: 0.0,
            gap_min: f64::INFINITY,
            gap_max: f64::NEG_INFINITY,
            lqr: 0.0,
        }
    }
}

impl Peaks {
    fn update(&mut self, c: &Columns, row: &[f64]) {
        // m.max(|v|) as a compare (m is never NaN and |v| never −0, so the same value; a NaN
        // |v| leaves m, as max does), without max's serial dependency through m
        let max_abs = |m: f64, first: usize, n: usize| -> f64 {
            row.get(first..first + n)
                .unwrap_or(&[])
                .iter()
                .fold(m, |m, v| if v.abs() > m { v.abs() } else { m })
        };
        self.a_v = max_abs(self.a_v, c.accel_magnet, c.magnets);
        self.a_mid = max_abs(self.a_mid, c.mid_acc, c.spans);
        self.a_mid_low = max_abs(self.a_mid_low, c.mid_acc_low, c.spans);
        self.a_car_mid = max_abs(self.a_car_mid, c.u[2], 1);
        self.mid_disp = max_abs(self.mid_disp, c.mid_disp, c.spans);
        self.lqr = max_abs(self.lqr, c.lqr, 1);
        for v in row.get(c.gap..c.gap + c.magnets).unwrap_or(&[]) {
            self.gap_min = self.gap_min.min(*v);
            self.gap_max = self.gap_max.max(*v);
        }
    }
}

/// Declares [`Metrics`]: each scalar figure once, with its doc, its field name and the key it
/// has in `summary.json` and `sweep.csv` (the field name), so the summary, the sweep rows and
/// [`Metrics::FIGURES`] cannot drift apart.
macro_rules! metrics {
    ($( $(#[doc = $doc:literal])* $field:ident, )*) => {
        /// Summary figures of one run, computed online from its [`Recording`].
        #[derive(Clone, Debug, PartialEq, serde::Serialize)]
        pub struct Metrics {
            $( $(#[doc = $doc])* pub $field: f64, )*
            /// Ticks simulated.
            pub ticks: u64,
            /// Plant steps whose iteration did not converge.
            pub not_converged_steps: u64,
            /// All events.
            pub events: Vec<Event>,
        }

        impl Metrics {
            /// The names of the scalar figures, in declaration order.
            pub const FIGURES: &'static [&'static str] = &[$(stringify!($field)),*];

            /// The scalar figures `(name, value)`, in the order of [`Metrics::FIGURES`].
            pub fn figures(&self) -> [(&'static str, f64); Self::FIGURES.len()] {
                [$((stringify!($field), self.$field)),*]
            }
        }
    };
}

metrics! {
    /// a_v,max = max |ü_v + d_k θ̈_v| over ticks and magnets [m/s²] (Eq. 31).
    a_v_max_mps2,
    /// Largest |mid-span acceleration| of any span, all modes [m/s²] (Figs. 12, 18; NOTES #20).
    a_mid_max_mps2,
    /// The same limited to modes ≤ 100 Hz [m/s²] (NOTES #20).
    a_mid_max_le100hz_mps2,
    /// Largest |ü_v| at the car's midpoint [m/s²] (Figs. 20–21).
    a_car_mid_max_mps2,
    /// Largest |mid-span deflection| of any span [m].
    mid_disp_max_m,
    /// Smallest gap of any magnet [m].
    gap_min_m,
    /// Largest gap of any magnet [m].
    gap_max_m,
    /// Largest |LQR force| [N].
    lqr_force_max_n,
    /// g_max/f0: largest |LQR force| over the weight (Fig. 19).
    g_max_over_f0,
}

impl Metrics {
    /// Whether any magnet touched the guideway (a [`EventKind::Contact`] event).
    pub fn contact(&self) -> bool {
        self.has(EventKind::Contact)
    }

    /// Whether any event of this kind happened.
    pub fn has(&self, kind: EventKind) -> bool {
        self.events.iter().any(|e| e.kind == kind)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn channel_names_and_columns_agree() {
        let cols = Columns::new(4, 3);
        let layout = Channel::layout(4, 3);
        assert_eq!(layout.len(), cols.count);
        for (i, c) in layout.iter().enumerate() {
            assert_eq!(cols.index(*c), Some(i), "{c}");
        }
        assert_eq!(Channel::Gap(0).csv_name(), "gap1_m");
        assert_eq!(
            Channel::SpanMidAccLe100Hz(1).csv_name(),
            "span2_mid_acc_le100hz_mps2"
        );
        assert_eq!(Channel::Iterations.csv_name(), "iterations");
        assert_eq!(Channel::AeroMoment.csv_name(), "m_z_nm");
        assert_eq!(Channel::CarAccel.unit(), "m/s²");
        assert_eq!(cols.index(Channel::Gap(4)), None);
        assert_eq!(cols.index(Channel::SpanMidDisp(3)), None);
    }

    #[test]
    fn online_metrics_and_retention() {
        let mut r = Recording::new(1, 1, 4);
        r.weight_n = 2.0;
        r.set_retention(Retention::Channels(vec![Channel::Gap(0)]));
        let c = r.cols.clone();
        for (i, g) in [0.02, 0.01, 0.03].iter().enumerate() {
            let mut row = vec![0.0; c.count];
            row[c.gap] = *g;
            row[c.lqr] = -(i as f64);
            r.push_row(&row);
        }
        let m = r.metrics();
        assert_eq!(
            (m.gap_min_m, m.gap_max_m, m.lqr_force_max_n),
            (0.01, 0.03, 2.0)
        );
        assert_eq!(m.g_max_over_f0, 1.0);
        assert_eq!(m.ticks, 2);
        assert_eq!(r.channel(Channel::Gap(0)), Some(&[0.02, 0.01, 0.03][..]));
        assert_eq!(r.channel(Channel::Time), None);
        assert_eq!(r.last_row()[c.gap], 0.03);
        assert_eq!(m.figures()[5], ("gap_min_m", 0.01));
    }
}
