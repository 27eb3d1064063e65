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
    /// Shorthand for [`Error::InvalidParameter`].
    pub fn invalid(name: impl Into<String>, value: impl fmt::Display, reason: impl Into<String>) -> Self {
        Error::InvalidParameter { name: name.into(), value: value.to_string(), reason: reason.into() }
    }

    /// True for errors caused by the caller's input (as opposed to numerical outcomes).
    pub fn is_bad_input(&self) -> bool {
        matches!(self, Error::InvalidParameter { .. } | Error::InvalidReport(_) | Error::Incompatible(_))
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
