//! The `iceoryx` link (not yet implemented).
