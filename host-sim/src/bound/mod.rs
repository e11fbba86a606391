//! The best any rigid-car law could do on a recorded track (issue 10 item 4).
//!
//! A rigid car can only move in heave u_v and pitch θ_v (Eq. 1), so the gap of magnet k is
//! h_k − h0 = u_v + d_k θ_v − z_k with the *track under the magnet* z_k = u_j(x_k) − r(x_k)
//! (Eq. 2: span deflection minus irregularity). Given the whole z_k(t) in advance (perfect
//! preview), the trade-off between the gap half-band max |h_k − h0| and the vertical
//! acceleration a_v,max = max |ü_v + d_k θ̈_v| (Eq. 31) over every trajectory (u_v, θ_v) is a
//! linear programme:
//!
//! ```text
//! minimise  b        subject to  |u_n + d_k θ_n − z_{k,n}| ≤ b,   |Δ²(u + d_k θ)_n| / Δt² ≤ A
//! ```
//!
//! for every tick n and magnet k (the reverse, minimise A for a given b, is the same LP), with
//! accelerations as central second differences at the step Δt (the control period, or a
//! coarser step: [`BoundOptions::step_ticks`]). The acceleration is affine in d_k, so its
//! largest magnitude over the magnets is at the outermost two: only those get acceleration rows.
//! Solved with Clarabel (interior point). The track is taken as given, i.e. the span deflection
//! the recorded run's own forces caused; a different law loads the spans slightly differently.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus,
    SupportedConeT, ZeroConeT,
};
use maglev_plant::Recording;

pub mod mean;
pub use mean::{MeanPoint, min_last_mean};

/// Positions are solved in mm (the LP's natural scale).
const MM: f64 = 1e3;

/// Errors of the bound.
#[derive(Debug, thiserror::Error)]
pub enum BoundError {
    /// The track has too few ticks, magnets, or non-finite values.
    #[error("bound: {0}")]
    BadTrack(TrackProblem),
    /// The solver did not reach a solution.
    #[error("bound: the LP solver stopped with {stop} ({goal})")]
    Solver {
        /// Where and how it stopped.
        stop: SolverStop,
        /// Which LP.
        goal: Goal,
    },
}

/// What makes a track unusable for the bound.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TrackProblem {
    /// Not one position per recorded magnet.
    #[error("{positions} magnet positions for a recording of {magnets} magnets")]
    Positions {
        /// Positions given.
        positions: usize,
        /// Magnets recorded.
        magnets: usize,
    },
    /// No magnet, or fewer than 3 ticks.
    #[error("{magnets} magnets and {ticks} ticks (need ≥ 1 and ≥ 3)")]
    TooSmall {
        /// Magnets.
        magnets: usize,
        /// Ticks.
        ticks: usize,
    },
    /// The time step is not a positive number [s].
    #[error("step {0} s")]
    Step(f64),
    /// A magnet's rail has the wrong length or a non-finite value.
    #[error("magnet {magnet}: {samples} samples (expected {expected}) or a non-finite value")]
    Rail {
        /// The magnet, from 1.
        magnet: usize,
        /// Its samples.
        samples: usize,
        /// The track's ticks.
        expected: usize,
    },
}

/// How the LP solver stopped short of a solution.
#[derive(Debug, thiserror::Error)]
pub enum SolverStop {
    /// Its settings were refused.
    #[error("settings: {0}")]
    Settings(clarabel::solver::DefaultSettingsBuilderError),
    /// It could not be set up on the LP.
    #[error("setup: {0}")]
    Setup(clarabel::solver::SolverError),
    /// It ended without a solution.
    #[error("{0:?}")]
    Status(SolverStatus),
}

/// The track under each magnet, one value per tick.
#[derive(Clone, Debug, PartialEq)]
pub struct Track {
    /// Time step between samples [s].
    pub step_s: f64,
    /// d_k of each magnet from the car's midpoint [m] (Eq. 1).
    pub positions_m: Vec<f64>,
    /// z_k = u_j(x_k) − r(x_k) [m] per magnet (outer) and tick (inner).
    pub rail_m: Vec<Vec<f64>>,
}

impl Track {
    /// The track from a recording: z_k = (u_v + d_k θ_v) + h0 − h_k (Eq. 2 solved for the
    /// track), from the columns `u_magnet{k}_m` and `gap{k}_m`.
    pub fn from_recording(
        rec: &Recording,
        nominal_gap_m: f64,
        positions_m: &[f64],
        control_period_s: f64,
    ) -> Result<Self, BoundError> {
        let c = &rec.cols;
        if positions_m.len() != c.magnets {
            return Err(BoundError::BadTrack(TrackProblem::Positions {
                positions: positions_m.len(),
                magnets: c.magnets,
            }));
        }
        let rail_m = (0..c.magnets)
            .map(|k| {
                let disp = rec.col(c.disp_magnet + k);
                let gap = rec.col(c.gap + k);
                disp.iter()
                    .zip(gap)
                    .map(|(d, g)| d + nominal_gap_m - g)
                    .collect()
            })
            .collect();
        let t = Self {
            step_s: control_period_s,
            positions_m: positions_m.to_vec(),
            rail_m,
        };
        t.check()?;
        Ok(t)
    }

    /// Ticks held.
    pub fn len(&self) -> usize {
        self.rail_m.first().map(|r| r.len()).unwrap_or(0)
    }

    /// No ticks.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every `step`-th sample (step ≥ 1), the time step scaled accordingly.
    pub fn every(&self, step: usize) -> Self {
        let step = step.max(1);
        Self {
            step_s: self.step_s * step as f64,
            positions_m: self.positions_m.clone(),
            rail_m: self
                .rail_m
                .iter()
                .map(|r| r.iter().step_by(step).copied().collect())
                .collect(),
        }
    }

    fn check(&self) -> Result<(), BoundError> {
        let n = self.len();
        if self.positions_m.is_empty() || n < 3 {
            return Err(BoundError::BadTrack(TrackProblem::TooSmall {
                magnets: self.positions_m.len(),
                ticks: n,
            }));
        }
        if !(self.step_s.is_finite() && self.step_s > 0.0) {
            return Err(BoundError::BadTrack(TrackProblem::Step(self.step_s)));
        }
        for (k, r) in self.rail_m.iter().enumerate() {
            if r.len() != n || r.iter().any(|v| !v.is_finite()) {
                return Err(BoundError::BadTrack(TrackProblem::Rail {
                    magnet: k + 1,
                    samples: r.len(),
                    expected: n,
                }));
            }
        }
        Ok(())
    }
}

/// How the LP is set up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BoundOptions {
    /// Solve on every `step_ticks`-th tick (1 = the control period).
    pub step_ticks: usize,
    /// Start from rest at equilibrium, as every run does (u_v = θ_v = 0, zero velocity);
    /// false leaves the initial state free.
    pub start_at_rest: bool,
}

impl Default for BoundOptions {
    fn default() -> Self {
        Self {
            step_ticks: 1,
            start_at_rest: true,
        }
    }
}

/// One point of the trade-off.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct BoundPoint {
    /// a_v,max of the optimal trajectory [m/s²] (Eq. 31, finite differences).
    pub a_v_max_mps2: f64,
    /// Smallest reachable gap half-band max |h_k − h0| [m].
    pub half_band_m: f64,
}

/// What the LP minimises; the other figure is held at or below the given value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Goal {
    /// The half-band, at a_v,max ≤ `a_max_mps2` [m/s²].
    Band {
        /// The acceleration held [m/s²].
        a_max_mps2: f64,
    },
    /// a_v,max, at a half-band ≤ `half_band_m` [m].
    Accel {
        /// The half-band held [m].
        half_band_m: f64,
    },
    /// The worst per-magnet mean error over the last `window_s`, at a_v,max ≤ `a_max_mps2`
    /// ([`mean`]).
    LastMean {
        /// The acceleration held [m/s²].
        a_max_mps2: f64,
        /// The window [s].
        window_s: f64,
    },
}

impl std::fmt::Display for Goal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Goal::Band { a_max_mps2 } => write!(f, "min half-band at a_v,max ≤ {a_max_mps2} m/s²"),
            Goal::Accel { half_band_m } => write!(f, "min a_v,max at half-band ≤ {half_band_m} m"),
            Goal::LastMean {
                a_max_mps2,
                window_s,
            } => write!(
                f,
                "min last-{window_s}-s mean error at a_v,max ≤ {a_max_mps2} m/s²"
            ),
        }
    }
}

/// The smallest gap half-band any rigid-car trajectory reaches with a_v,max ≤ `a_max_mps2`.
pub fn min_half_band(
    track: &Track,
    a_max_mps2: f64,
    opts: BoundOptions,
) -> Result<BoundPoint, BoundError> {
    solve(track, Goal::Band { a_max_mps2 }, opts)
}

/// The smallest a_v,max any rigid-car trajectory needs to keep every gap within
/// h0 ± `half_band_m`.
pub fn min_accel(
    track: &Track,
    half_band_m: f64,
    opts: BoundOptions,
) -> Result<BoundPoint, BoundError> {
    solve(track, Goal::Accel { half_band_m }, opts)
}

/// The trade-off curve: [`min_half_band`] at each of `a_max_mps2` (in the given order).
pub fn curve(
    track: &Track,
    a_max_mps2: &[f64],
    opts: BoundOptions,
) -> Result<Vec<BoundPoint>, BoundError> {
    a_max_mps2
        .iter()
        .map(|&a| min_half_band(track, a, opts))
        .collect()
}

/// Sparse matrix by rows of triplets, grouped by cone (zero rows first).
struct Lp {
    rows: usize,
    cols: usize,
    i: Vec<usize>,
    j: Vec<usize>,
    v: Vec<f64>,
    b: Vec<f64>,
}

impl Lp {
    fn row(&mut self, entries: &[(usize, f64)], rhs: f64) {
        for &(j, v) in entries {
            if v != 0.0 {
                self.i.push(self.rows);
                self.j.push(j);
                self.v.push(v);
            }
        }
        self.b.push(rhs);
        self.rows += 1;
    }
}

/// Where the LP's variables sit and what the acceleration rows need: positions in mm,
/// u_0..u_{N−1}, φ_0..φ_{N−1} with φ = d_ref θ (d_ref = max |d_k|, so both are displacements),
/// the half-band b [mm] and the acceleration bound a [m/s²].
struct Layout {
    /// Samples N.
    n: usize,
    /// First column of u, of φ; the column of b, of a.
    u: usize,
    phi: usize,
    band: usize,
    acc: usize,
    /// d_k / d_ref per magnet.
    c: Vec<f64>,
    /// c of the outermost magnets (where |ü + d θ̈| is largest).
    outer: Vec<f64>,
    /// mm second difference → m/s².
    scale: f64,
}

impl Layout {
    fn new(t: &Track) -> Self {
        let n = t.len();
        let d_ref = t
            .positions_m
            .iter()
            .fold(0.0f64, |m, d| m.max(d.abs()))
            .max(1e-9);
        let c: Vec<f64> = t.positions_m.iter().map(|d| d / d_ref).collect();
        let (c_lo, c_hi) = c
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
                (lo.min(x), hi.max(x))
            });
        let outer = if (c_hi - c_lo).abs() < 1e-12 {
            vec![c_lo]
        } else {
            vec![c_lo, c_hi]
        };
        Self {
            n,
            u: 0,
            phi: n,
            band: 2 * n,
            acc: 2 * n + 1,
            c,
            outer,
            scale: 1.0 / (t.step_s * t.step_s * MM),
        }
    }

    /// The coefficients of Δ²(u + c φ)_s / Δt² (m/s²).
    fn second_difference(&self, ck: f64, s: usize) -> [(usize, f64); 6] {
        let (u, phi, k) = (self.u, self.phi, self.scale);
        [
            (u + s - 1, k),
            (u + s, -2.0 * k),
            (u + s + 1, k),
            (phi + s - 1, ck * k),
            (phi + s, -2.0 * ck * k),
            (phi + s + 1, ck * k),
        ]
    }
}

/// Build and solve one LP (see [`Layout`] for its variables).
fn solve(track: &Track, goal: Goal, opts: BoundOptions) -> Result<BoundPoint, BoundError> {
    track.check()?;
    let t = track.every(opts.step_ticks);
    t.check()?;
    let at = Layout::new(&t);
    let (lp, zero_rows) = build_lp(&t, &at, goal, opts);
    let x = solve_lp(lp, zero_rows, &at, goal)?;
    Ok(trajectory_point(&t, &at, &x))
}

/// The rows of the LP: the rest start (4 equality rows, counted in the second value), the
/// goal's other figure held, every gap within ±b, the outer magnets' accelerations within ±a.
fn build_lp(t: &Track, at: &Layout, goal: Goal, opts: BoundOptions) -> (Lp, usize) {
    let (mut lp, zero_rows) = start_rows(at, opts);
    // the goal's other figure, held
    match goal {
        Goal::Band { a_max_mps2 } | Goal::LastMean { a_max_mps2, .. } => {
            lp.row(&[(at.acc, 1.0)], a_max_mps2.max(0.0))
        }
        Goal::Accel { half_band_m } => lp.row(&[(at.band, 1.0)], half_band_m.max(0.0) * MM),
    }
    gap_rows(&mut lp, t, at, None);
    accel_rows(&mut lp, at);
    (lp, zero_rows)
}

/// An empty LP over the layout's columns with the rest start's equality rows (when asked;
/// their count is the second value: they come first, in the zero cone).
fn start_rows(at: &Layout, opts: BoundOptions) -> (Lp, usize) {
    let (u, phi) = (at.u, at.phi);
    let mut lp = Lp {
        rows: 0,
        cols: 2 * at.n + 2,
        i: Vec::new(),
        j: Vec::new(),
        v: Vec::new(),
        b: Vec::new(),
    };
    let mut zero_rows = 0;
    if opts.start_at_rest {
        lp.row(&[(u, 1.0)], 0.0);
        lp.row(&[(phi, 1.0)], 0.0);
        lp.row(&[(u + 1, 1.0), (u, -1.0)], 0.0);
        lp.row(&[(phi + 1, 1.0), (phi, -1.0)], 0.0);
        zero_rows = 4;
    }
    (lp, zero_rows)
}

/// Every gap within ±b: ±(u + c_k φ − z) ≤ b, with b the band column (`fixed_mm` None) or
/// the given half-band [mm].
fn gap_rows(lp: &mut Lp, t: &Track, at: &Layout, fixed_mm: Option<f64>) {
    let (u, phi, band) = (at.u, at.phi, at.band);
    for (k, rail) in t.rail_m.iter().enumerate() {
        for (s, &z) in rail.iter().enumerate() {
            let z = z * MM;
            match fixed_mm {
                None => {
                    lp.row(&[(u + s, 1.0), (phi + s, at.c[k]), (band, -1.0)], z);
                    lp.row(&[(u + s, -1.0), (phi + s, -at.c[k]), (band, -1.0)], -z);
                }
                Some(b) => {
                    lp.row(&[(u + s, 1.0), (phi + s, at.c[k])], z + b);
                    lp.row(&[(u + s, -1.0), (phi + s, -at.c[k])], b - z);
                }
            }
        }
    }
}

/// The outermost magnets' accelerations within the acceleration column:
/// ±Δ²(u + c φ)/Δt² ≤ a.
fn accel_rows(lp: &mut Lp, at: &Layout) {
    for &ck in &at.outer {
        for s in 1..at.n - 1 {
            let e = at.second_difference(ck, s);
            let mut pos = e.to_vec();
            pos.push((at.acc, -1.0));
            let mut neg: Vec<(usize, f64)> = e.iter().map(|&(j, v)| (j, -v)).collect();
            neg.push((at.acc, -1.0));
            lp.row(&pos, 0.0);
            lp.row(&neg, 0.0);
        }
    }
}

/// Minimise b or a (the goal) over the LP's rows with Clarabel; the solution vector.
fn solve_lp(lp: Lp, zero_rows: usize, at: &Layout, goal: Goal) -> Result<Vec<f64>, BoundError> {
    let mut q = vec![0.0; lp.cols];
    match goal {
        Goal::Band { .. } | Goal::LastMean { .. } => q[at.band] = 1.0,
        Goal::Accel { .. } => q[at.acc] = 1.0,
    }
    let a = CscMatrix::new_from_triplets(lp.rows, lp.cols, lp.i, lp.j, lp.v);
    let p = CscMatrix::<f64>::zeros((lp.cols, lp.cols));
    let mut cones: Vec<SupportedConeT<f64>> = Vec::new();
    if zero_rows > 0 {
        cones.push(ZeroConeT(zero_rows));
    }
    cones.push(NonnegativeConeT(lp.rows - zero_rows));
    let stopped = |stop| BoundError::Solver { stop, goal };
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(200)
        .build()
        .map_err(|e| stopped(SolverStop::Settings(e)))?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &lp.b, &cones, settings)
        .map_err(|e| stopped(SolverStop::Setup(e)))?;
    solver.solve();
    let sol = &solver.solution;
    if !matches!(
        sol.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    ) {
        return Err(stopped(SolverStop::Status(sol.status)));
    }
    Ok(sol.x.clone())
}

/// The figures of the trajectory `x` found (not the bound variables), so a point is always
/// one that a trajectory reaches.
fn trajectory_point(t: &Track, at: &Layout, x: &[f64]) -> BoundPoint {
    let (u, phi) = (at.u, at.phi);
    let mut half = 0.0f64;
    for (k, rail) in t.rail_m.iter().enumerate() {
        for (s, &z) in rail.iter().enumerate() {
            half = half.max((x[u + s] + at.c[k] * x[phi + s] - z * MM).abs());
        }
    }
    let mut amax = 0.0f64;
    for &ck in &at.outer {
        for s in 1..at.n - 1 {
            let d2 = (x[u + s - 1] - 2.0 * x[u + s] + x[u + s + 1])
                + ck * (x[phi + s - 1] - 2.0 * x[phi + s] + x[phi + s + 1]);
            amax = amax.max((d2 * at.scale).abs());
        }
    }
    BoundPoint {
        a_v_max_mps2: amax,
        half_band_m: half / MM,
    }
}

/// The run's own point: its largest |h_k − h0| [m] from the recording's gap columns, and
/// its a_v,max (Eq. 31).
pub fn run_point(rec: &Recording, nominal_gap_m: f64) -> BoundPoint {
    let c = &rec.cols;
    let half = (0..c.magnets)
        .flat_map(|k| rec.col(c.gap + k).iter())
        .fold(0.0f64, |m, g| m.max((g - nominal_gap_m).abs()));
    BoundPoint {
        a_v_max_mps2: rec.metrics().a_v_max_mps2,
        half_band_m: half,
    }
}

/// The a_v,max values [m/s²] the default curve is evaluated at (the ride limit 0.49 = 0.05 g,
/// and the figures the issue quotes, included).
pub const DEFAULT_ACCELS_MPS2: &[f64] = &[
    0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.49, 0.6, 0.8, 1.0, 1.5, 2.0,
];

/// The bound beside one recorded run: the curve, the run's own point, and the bound at the
/// run's a_v,max (how far the law is from the best possible on that track).
#[derive(Clone, Debug, serde::Serialize)]
pub struct BoundReport {
    /// The trade-off curve, one point per requested a_v,max.
    pub curve: Vec<BoundPoint>,
    /// The run's own (half-band, a_v,max).
    pub run: BoundPoint,
    /// The smallest half-band at a_v,max ≤ the run's (None when the run's a_v,max is 0 or
    /// not finite).
    pub at_run_accel: Option<BoundPoint>,
    /// The run's half-band over the bound's at its a_v,max (≥ 1 up to solver tolerance).
    pub band_ratio: Option<f64>,
    /// The options the LPs were solved with.
    pub step_s: f64,
    /// Whether the trajectories started at rest.
    pub start_at_rest: bool,
}

/// [`BoundReport`] for a recording of a scenario (the entry point for `host-sim bound`,
/// `design --bound` and the reproduction).
pub fn analyse(
    rec: &Recording,
    nominal_gap_m: f64,
    positions_m: &[f64],
    control_period_s: f64,
    accels_mps2: &[f64],
    opts: BoundOptions,
) -> Result<BoundReport, BoundError> {
    let track = Track::from_recording(rec, nominal_gap_m, positions_m, control_period_s)?;
    let run = run_point(rec, nominal_gap_m);
    let curve = curve(&track, accels_mps2, opts)?;
    let at_run_accel = if run.a_v_max_mps2.is_finite() && run.a_v_max_mps2 > 0.0 {
        Some(min_half_band(&track, run.a_v_max_mps2, opts)?)
    } else {
        None
    };
    let band_ratio = at_run_accel
        .filter(|b| b.half_band_m > 0.0)
        .map(|b| run.half_band_m / b.half_band_m);
    Ok(BoundReport {
        curve,
        run,
        at_run_accel,
        band_ratio,
        step_s: control_period_s * opts.step_ticks.max(1) as f64,
        start_at_rest: opts.start_at_rest,
    })
}
