//! Status and fault bits carried in [`crate::SensorSample::status`] and
//! [`crate::CommandSample::status`].

/// Bits of [`crate::SensorSample::status`].
pub mod sensor {
    /// `truth_disp_m` / `truth_vel_mps` hold the plant's true vertical state (simulation only).
    pub const TRUTH_VALID: u32 = 1 << 0;
    /// `accel_mps2` holds a fresh accelerometer reading.
    pub const ACCEL_VALID: u32 = 1 << 1;
    /// Set by a CAN receiver when at least one frame of this tick was missing or rejected
    /// (the affected values are the last good ones).
    pub const LINK_DEGRADED: u32 = 1 << 2;
    /// `accel_front_mps2` holds a fresh reading of the front accelerometer (at the leading
    /// magnet, d_1); without it the gap law's pitch mode falls back to the force model.
    pub const ACCEL_FRONT_VALID: u32 = 1 << 3;
    /// Bit `MAGNET_VALID_SHIFT + k` set: magnet k's gap and current are fresh this tick.
    pub const MAGNET_VALID_SHIFT: u32 = 8;
    /// Mask of all per-magnet valid bits.
    pub const MAGNET_VALID_MASK: u32 = 0xFF << MAGNET_VALID_SHIFT;
}

/// Bits of [`crate::CommandSample::status`].
pub mod command {
    /// The controller is running its normal law.
    pub const ACTIVE: u32 = 1 << 0;
    /// A measured gap was outside its plausible range (or non-finite).
    pub const FAULT_GAP_IMPLAUSIBLE: u32 = 1 << 1;
    /// A measured current was outside its plausible range (or non-finite).
    pub const FAULT_CURRENT_IMPLAUSIBLE: u32 = 1 << 2;
    /// A sample value was NaN or infinite.
    pub const FAULT_NON_FINITE: u32 = 1 << 3;
    /// The sample's tick jumped forward by more than one (samples missing).
    pub const FAULT_TICK_JUMP: u32 = 1 << 4;
    /// The sample repeated the previous tick (or went backwards).
    pub const FAULT_REPEATED: u32 = 1 << 5;
    /// No fresh sample arrived in time (stale).
    pub const FAULT_STALE: u32 = 1 << 6;
    /// The sample had the wrong layout version or magnet count.
    pub const FAULT_BAD_SAMPLE: u32 = 1 << 7;
    /// Outputs are held at their last good values this tick.
    pub const HOLDING: u32 = 1 << 8;
    /// Outputs are ramping to the safe voltage (persistent fault).
    pub const SAFE_RAMP: u32 = 1 << 9;
    /// At least one coil voltage hit the amplifier limit this tick.
    pub const VOLTAGE_LIMITED: u32 = 1 << 10;
    /// The LQR actuator force hit its limit this tick.
    pub const FORCE_LIMITED: u32 = 1 << 11;
    /// The accelerometer is judged stuck (its reading bit for bit the same for
    /// `maglev_firmware::controller::ACCEL_STUCK_TICKS` ticks while the acceleration the
    /// measured magnet forces give moved by more than `ACCEL_STUCK_MOVE_MPS2`) and is not used:
    /// the estimator and the gap law's force observer run without it until the reading moves
    /// again. A degraded sensor, not a fault of the tick: the law keeps running on gaps and
    /// currents, so it is neither in [`ANY_FAULT`] nor a [`TRIP`]. Carried on the wire (bit 12).
    pub const ACCEL_REJECTED: u32 = 1 << 12;
    /// The gap law's pitch mode ran on the force model this tick: no usable front accelerometer
    /// reading (`sensor::ACCEL_FRONT_VALID` clear, out of range, or the midpoint reading missing
    /// or rejected), so the pitch estimator took Σ d_k G_k / I_vT + δ̂_p and the pitch force
    /// observer δ̂_p held (`maglev_firmware::gap_law`, module docs item 5b). A degraded sensor,
    /// like [`ACCEL_REJECTED`]: neither in [`ANY_FAULT`] nor a [`TRIP`]. Never set by the paper
    /// law. Carried on the wire (bit 13).
    pub const PITCH_FORCE_MODEL: u32 = 1 << 13;
    /// Any fault bit.
    pub const ANY_FAULT: u32 = FAULT_GAP_IMPLAUSIBLE
        | FAULT_CURRENT_IMPLAUSIBLE
        | FAULT_NON_FINITE
        | FAULT_TICK_JUMP
        | FAULT_REPEATED
        | FAULT_STALE
        | FAULT_BAD_SAMPLE;
    /// Transport faults: the sample was missing, late or repeated; its data was not judged.
    /// Held for at most `hold_ticks` consecutive ticks they are *bridged* (the last good output
    /// stands in for the missing tick) and are not a trip.
    pub const TRANSPORT_FAULTS: u32 = FAULT_TICK_JUMP | FAULT_REPEATED | FAULT_STALE;
    /// A tick with any of these bits is a *safety trip*: the data was implausible or malformed
    /// (judged, whether held or not), or the outputs are ramping to the safe voltage (a fault
    /// persisted beyond `hold_ticks`). A bridged hold (`HOLDING` with only
    /// [`TRANSPORT_FAULTS`]) is not one.
    pub const TRIP: u32 = (ANY_FAULT & !TRANSPORT_FAULTS) | SAFE_RAMP;
}
