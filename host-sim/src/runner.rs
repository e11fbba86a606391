//! The 1 kHz runner: lockstep and realtime (not yet implemented).
