//! Errors across the boundary: the study crate's typed errors (and the library's, through
//! them) become classes of `isac.IsacError` (defined in `isac/_errors.py`, so that the bad-input
//! ones can also be `ValueError`s), with the same messages the `isac` command prints.

use isac_study::{Error, Kind};
use pyo3::prelude::*;

/// The Python class of an error, by name, from `isac._errors`.
pub fn raise(py: Python<'_>, class: &str, message: String) -> PyErr {
    let made = PyModule::import(py, "isac._errors")
        .and_then(|m| m.getattr(class))
        .and_then(|cls| cls.call1((message.clone(),)));
    match made {
        Ok(instance) => PyErr::from_value(instance),
        // the package is broken (no isac._errors): still say what went wrong
        Err(e) => pyo3::exceptions::PyRuntimeError::new_err(format!("{message} (and: {e})")),
    }
}

/// A study error as its Python class: one class per [`Kind`].
pub fn from_study(py: Python<'_>, e: &Error) -> PyErr {
    let class = match e.kind() {
        Kind::InvalidParameter => "InvalidParameterError",
        Kind::InvalidReport => "InvalidReportError",
        Kind::Incompatible => "IncompatibleError",
        Kind::Numerical => "NumericalError",
        Kind::Interrupted => return pyo3::exceptions::PyKeyboardInterrupt::new_err(format!("{e:#}")),
        Kind::Internal => "InternalError",
    };
    raise(py, class, format!("{e:#}"))
}

/// An error of the library (`isac::Error`) as its Python class.
pub fn from_library(py: Python<'_>, e: &isac::Error) -> PyErr {
    from_study(py, &Error::from(e.clone()))
}

/// An error of user input (an experiment file, a scenario, arguments): its own class when it
/// is bad input or a numerical outcome, else `InvalidParameterError`.
pub fn bad_input(py: Python<'_>, e: &Error) -> PyErr {
    match e.kind() {
        Kind::Internal => raise(py, "InvalidParameterError", format!("{e:#}")),
        _ => from_study(py, e),
    }
}

/// An internal error with `message`.
pub fn internal(py: Python<'_>, message: &str) -> PyErr {
    raise(py, "InternalError", message.to_string())
}

/// A `KeyError` for a name that is not there (a plot), else the error's class.
pub fn key_or(py: Python<'_>, e: &Error, named: bool) -> PyErr {
    if named && e.is_bad_input() {
        pyo3::exceptions::PyKeyError::new_err(format!("{e:#}"))
    } else {
        from_study(py, e)
    }
}

/// An error of `merge`: parts that cannot be merged (corrupt, truncated, forged, of other
/// runs, unreadable) are `IncompatibleError`s; the rest as [`from_study`].
pub fn from_merge(py: Python<'_>, e: &Error) -> PyErr {
    if e.is_bad_input() { raise(py, "IncompatibleError", format!("{e:#}")) } else { from_study(py, e) }
}

/// `result` with its library error as a Python exception.
pub fn lib<T>(py: Python<'_>, result: isac::Result<T>) -> PyResult<T> {
    result.map_err(|e| from_library(py, &e))
}
