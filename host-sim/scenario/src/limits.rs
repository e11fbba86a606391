//! The limits of a numeric field, shared by the field rules (`section`) and the errors that
//! name them (`error`).

/// The limits of a numeric field: `lo ≤ v ≤ hi`, or `lo < v ≤ hi` when `lo_open`; always finite.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Lower limit.
    pub lo: f64,
    /// Upper limit (inclusive).
    pub hi: f64,
    /// The lower limit itself is not allowed.
    pub lo_open: bool,
}

impl Limits {
    /// Whether `v` is finite and within the limits.
    pub fn contains(&self, v: f64) -> bool {
        let above = if self.lo_open {
            v > self.lo
        } else {
            v >= self.lo
        };
        v.is_finite() && above && v <= self.hi
    }
}
