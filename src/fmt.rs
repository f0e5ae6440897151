//! Numbers in error messages: `Display` of f64 writes every digit of 1e300;
//! messages show such values in exponent form instead.

use std::fmt;

/// Displays an f64 as `{}` does when that is short (|x| in [1e-4, 1e6) or 0,
/// NaN, ±inf), else in exponent form (`1e300`, `1e-7`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Num(pub f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let a = self.0.abs();
        if a == 0.0 || !a.is_finite() || (1e-4..1e6).contains(&a) {
            write!(f, "{}", self.0)
        } else {
            write!(f, "{:e}", self.0)
        }
    }
}
