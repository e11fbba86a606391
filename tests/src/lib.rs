//! Helpers shared by the closed-loop tests in `tests/tests/`.
