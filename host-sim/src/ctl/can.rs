//! maglev-ctl over can (not yet implemented).
