//! The `can_loopback` link (not yet implemented).
