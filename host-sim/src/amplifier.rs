//! Emulated magnet amplifiers and accelerometer node on a CAN bus (not yet implemented).
