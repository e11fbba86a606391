//! The `socketcan` link (not yet implemented).
