//! maglev-ctl over iceoryx (not yet implemented).
