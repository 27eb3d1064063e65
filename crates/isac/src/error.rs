//! One error type for the whole library.
//!
//! Two kinds of failure are kept apart: **bad input** (a parameter outside its
//! allowed range, a malformed report) and **numerical outcomes** that make a
//! requested computation impossible (no feasible subset, a singular geometry).
//! Events that happen *inside* a Monte Carlo trial (a noise-dominated echo, a
//! Gauss-Newton run that does not converge) are not errors: they are counted in
//! [`crate::edge_server::Diagnostics`].

use std::fmt;

/// Errors returned by the library.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A parameter is outside its allowed range.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// Dotted path of the parameter, e.g. `selection.k`.
        name: String,
        /// The rejected value, as text.
        value: String,
        /// What the parameter must satisfy.
        reason: String,
    },
    /// A measurement report handed to the edge server is unusable.
    #[error("invalid report: {0}")]
    InvalidReport(String),
    /// No subset satisfies the full-rank constraint of P1.1 (eq. 13).
    #[error("no feasible subset: {0}")]
    NoFeasibleSubset(String),
    /// The geometry is singular (e.g. all anchors collinear with the estimate).
    #[error("singular geometry: {0}")]
    SingularGeometry(String),
    /// Per-trial results that cannot be merged (different configurations or seeds).
    #[error("cannot merge results: {0}")]
    Incompatible(String),
    /// A computation exceeded its work limit (e.g. a subset search over many exact ties).
    #[error("work limit exceeded: {0}")]
    LimitExceeded(String),
    /// A run was cancelled by its caller before it finished.
    #[error("interrupted: {0}")]
    Interrupted(String),
}

impl Error {
    /// Shorthand for [`Error::InvalidParameter`]; the value is printed [`readable`].
    pub fn invalid(name: impl Into<String>, value: impl fmt::Display, reason: impl Into<String>) -> Self {
        Error::InvalidParameter {
            name: name.into(),
            value: readable(value.to_string()),
            reason: reason.into(),
        }
    }

    /// True for errors caused by the caller's input (as opposed to numerical outcomes).
    pub fn is_bad_input(&self) -> bool {
        matches!(self, Error::InvalidParameter { .. } | Error::InvalidReport(_) | Error::Incompatible(_))
    }
}

/// A number's text as a person reads it: a floating-point number that `Display` writes with
/// hundreds of digits (1e300, 1e-300) in scientific notation (`1e300`, `1e-300`); every other
/// text (integers of up to 20 digits, ordinary decimals, words) as it is.
pub fn readable(text: String) -> String {
    let long = text.len() > 20 || (text.contains('.') && text.len() > 12);
    match text.parse::<f64>() {
        Ok(x) if long && x.is_finite() && x != 0.0 && !(1e-4..1e15).contains(&x.abs()) => format!("{x:e}"),
        _ => text,
    }
}

/// Result alias used throughout the library.
pub type Result<T> = std::result::Result<T, Error>;

/// Validation helpers: each returns an [`Error::InvalidParameter`] naming the parameter.
pub(crate) mod check {
    use super::{Error, Result};

    /// `x` is finite and strictly positive.
    pub fn positive(name: &str, x: f64) -> Result<()> {
        if x.is_finite() && x > 0.0 {
            Ok(())
        } else {
            Err(Error::invalid(name, x, "must be a finite number > 0"))
        }
    }

    /// `x` is finite and ≥ 0.
    pub fn non_negative(name: &str, x: f64) -> Result<()> {
        if x.is_finite() && x >= 0.0 {
            Ok(())
        } else {
            Err(Error::invalid(name, x, "must be a finite number >= 0"))
        }
    }

    /// `x` is finite.
    pub fn finite(name: &str, x: f64) -> Result<()> {
        if x.is_finite() { Ok(()) } else { Err(Error::invalid(name, x, "must be a finite number")) }
    }

    /// `x` lies in the open interval (0, 1).
    pub fn unit_open(name: &str, x: f64) -> Result<()> {
        if x.is_finite() && x > 0.0 && x < 1.0 {
            Ok(())
        } else {
            Err(Error::invalid(name, x, "must lie strictly between 0 and 1"))
        }
    }

    /// Integer `x` in `min..=max`.
    pub fn within(name: &str, x: u64, min: u64, max: u64) -> Result<()> {
        if (min..=max).contains(&x) {
            Ok(())
        } else {
            Err(Error::invalid(name, x, format!("must lie in {min}..={max}")))
        }
    }

    /// Integer `x` ≥ `min`.
    pub fn at_least(name: &str, x: u64, min: u64) -> Result<()> {
        if x >= min { Ok(()) } else { Err(Error::invalid(name, x, format!("must be >= {min}"))) }
    }

    /// `x` does not exceed the parameter `other` = `limit` (errors name `name` and `other`).
    pub fn not_above(name: &str, x: u64, other: &str, limit: u64) -> Result<()> {
        if x <= limit {
            Ok(())
        } else {
            Err(Error::invalid(name, x, format!("must not exceed {other} = {limit}")))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_in_messages_are_readable() {
        let value = |x: f64| match Error::invalid("p", x, "r") {
            Error::InvalidParameter { value, .. } => value,
            e => panic!("{e:?}"),
        };
        assert_eq!(
            (value(1e-300), value(1e300), value(-2.5e-12)),
            ("1e-300".into(), "1e300".into(), "-2.5e-12".into())
        );
        // ordinary numbers and integers as they are
        assert_eq!(
            (value(0.1 + 0.2), value(1.5), value(1e-5)),
            ("0.30000000000000004".into(), "1.5".into(), "0.00001".into())
        );
        assert_eq!(readable(u64::MAX.to_string()), "18446744073709551615");
        assert_eq!(readable("static".into()), "static");
        assert!(Error::invalid("track.epoch_ms", 1e-300, "r").to_string().len() < 60);
    }
}
