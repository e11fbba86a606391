//! The run's [`Metrics`], computed online row by row from running extremes (Eq. 31, NOTES #20),
//! so they do not need the history.

use super::{Columns, Event, EventKind, Recording};

impl Recording {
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
pub(super) struct Peaks {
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
    /// Spans from `spans_live` on have all their mid-span values 0 (never loaded): they
    /// cannot change a max |·| and are skipped.
    pub(super) fn update(&mut self, c: &Columns, row: &[f64], spans_live: usize) {
        let live = spans_live.min(c.spans);
        // m.max(|v|) as a compare (m is never NaN and |v| never −0, so the same value; a NaN
        // |v| leaves m, as max does), without max's serial dependency through m
        let max_abs = |m: f64, first: usize, n: usize| -> f64 {
            row.get(first..first + n)
                .unwrap_or(&[])
                .iter()
                .fold(m, |m, v| if v.abs() > m { v.abs() } else { m })
        };
        self.a_v = max_abs(self.a_v, c.accel_magnet, c.magnets);
        self.a_mid = max_abs(self.a_mid, c.mid_acc, live);
        self.a_mid_low = max_abs(self.a_mid_low, c.mid_acc_low, live);
        self.a_car_mid = max_abs(self.a_car_mid, c.u[2], 1);
        self.mid_disp = max_abs(self.mid_disp, c.mid_disp, live);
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
