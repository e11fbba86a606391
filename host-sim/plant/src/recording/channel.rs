//! The recorded quantities: typed [`Channel`]s with their CSV/MCAP names and units, and the
//! [`Columns`] layout they take in a [`Recording`](super::Recording).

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

/// Column indices of a [`Recording`](super::Recording) for K magnets and N spans (first column of each block;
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
}
