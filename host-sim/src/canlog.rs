//! candump -L log writer (not yet implemented).
