//! The `inproc` link (not yet implemented).
