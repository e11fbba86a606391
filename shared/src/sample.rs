//! Per-tick samples exchanged between the plant and the controller.
//!
//! Both are `#[repr(C)]`, `Copy`, fixed size and pointer-free, so they can be placed in shared
//! memory as they are. [`SAMPLE_VERSION`] changes whenever a layout changes; a receiver rejects a
//! sample of another version.

/// The largest number of magnets a sample can carry.
pub const MAX_MAGNETS: usize = 8;

/// Layout version of [`SensorSample`] and [`CommandSample`]; bump on any change.
pub const SAMPLE_VERSION: u32 = 2;

/// What the plant (or the magnet amplifiers and the accelerometer node) measured at one tick.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorSample {
    /// Layout version, [`SAMPLE_VERSION`].
    pub version: u32,
    /// Tick counter: the sample taken at t = tick · 1 ms.
    pub tick: u32,
    /// Number of magnets K whose entries are valid (1..=[`MAX_MAGNETS`]).
    pub magnet_count: u32,
    /// Status bits, [`crate::status::sensor`].
    pub status: u32,
    /// Measured levitation gap h_k of each magnet [m] (Eq. 2).
    pub gap_m: [f32; MAX_MAGNETS],
    /// Measured coil current i_k of each magnet [A].
    pub current_a: [f32; MAX_MAGNETS],
    /// Car-body vertical acceleration at its midpoint from the onboard accelerometer [m/s²]
    /// (positive up, gravity removed).
    pub accel_mps2: f32,
    /// Plant truth: car midpoint displacement u_v from equilibrium [m]; valid only when
    /// [`crate::status::sensor::TRUTH_VALID`] is set (simulation only, for paper-faithful runs).
    pub truth_disp_m: f32,
    /// Plant truth: car midpoint vertical velocity du_v/dt [m/s]; see `truth_disp_m`.
    pub truth_vel_mps: f32,
    /// Car-body vertical acceleration at the leading magnet's position d_1 (the first entry of
    /// the magnet positions) from the front accelerometer [m/s²]: ü_v + d_1 θ̈_v (positive up,
    /// gravity removed); valid only when [`crate::status::sensor::ACCEL_FRONT_VALID`] is set.
    pub accel_front_mps2: f32,
}

/// What the controller commands for one tick: held by the amplifiers until the next command.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommandSample {
    /// Layout version, [`SAMPLE_VERSION`].
    pub version: u32,
    /// The sensor tick this command answers.
    pub tick: u32,
    /// Number of magnets K whose entries are valid.
    pub magnet_count: u32,
    /// Controller status and fault bits, [`crate::status::command`].
    pub status: u32,
    /// Coil voltage V_k for each magnet [V] (Eqs. 4–5).
    pub voltage_v: [f32; MAX_MAGNETS],
    /// LQR actuator force g on the car body, positive up [N] (Eq. 14).
    pub lqr_force_n: f32,
    /// Reserved, zero.
    pub reserved: [f32; 3],
}

impl SensorSample {
    /// An all-zero sample of the current version for `magnet_count` magnets.
    pub const fn zeroed(magnet_count: u32) -> Self {
        Self {
            version: SAMPLE_VERSION,
            tick: 0,
            magnet_count,
            status: 0,
            gap_m: [0.0; MAX_MAGNETS],
            current_a: [0.0; MAX_MAGNETS],
            accel_mps2: 0.0,
            truth_disp_m: 0.0,
            truth_vel_mps: 0.0,
            accel_front_mps2: 0.0,
        }
    }
}

impl CommandSample {
    /// An all-zero command of the current version for `magnet_count` magnets.
    pub const fn zeroed(magnet_count: u32) -> Self {
        Self {
            version: SAMPLE_VERSION,
            tick: 0,
            magnet_count,
            status: 0,
            voltage_v: [0.0; MAX_MAGNETS],
            lqr_force_n: 0.0,
            reserved: [0.0; 3],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_are_fixed() {
        assert_eq!(core::mem::size_of::<SensorSample>(), 96);
        assert_eq!(core::mem::size_of::<CommandSample>(), 64);
        assert_eq!(core::mem::align_of::<SensorSample>(), 4);
    }
}
