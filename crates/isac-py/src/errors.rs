//! Errors across the boundary: the library's bad-input errors become `ValueError` subclasses
//! with the same messages, numerical outcomes and internal errors other classes of
//! `isac.IsacError` (defined in `isac/_errors.py`, so that they can also be `ValueError`s).

use pyo3::prelude::*;

/// The Python class of an error, by name, from `isac._errors`.
fn raise(py: Python<'_>, class: &str, message: String) -> PyErr {
    let made = PyModule::import(py, "isac._errors")
        .and_then(|m| m.getattr(class))
        .and_then(|cls| cls.call1((message.clone(),)));
    match made {
        Ok(instance) => PyErr::from_value(instance),
        // the package is broken (no isac._errors): still say what went wrong
        Err(e) => pyo3::exceptions::PyRuntimeError::new_err(format!("{message} (and: {e})")),
    }
}

/// The message of an error and its causes, as the CLI prints them (`{:#}`).
fn message(e: &anyhow::Error) -> String {
    format!("{e:#}")
}

/// An error of the library (`isac::Error`) as its Python class.
pub fn from_library(py: Python<'_>, e: &isac::Error) -> PyErr {
    let class = match e {
        isac::Error::InvalidParameter { .. } => "InvalidParameterError",
        isac::Error::InvalidReport(_) => "InvalidReportError",
        isac::Error::Incompatible(_) => "IncompatibleError",
        isac::Error::NoFeasibleSubset(_)
        | isac::Error::SingularGeometry(_)
        | isac::Error::LimitExceeded(_) => "NumericalError",
        isac::Error::Interrupted(_) => return pyo3::exceptions::PyKeyboardInterrupt::new_err(e.to_string()),
        _ => "InternalError",
    };
    raise(py, class, e.to_string())
}

/// An error of user input (an experiment file, a scenario, arguments): the library's class when
/// it is one, else `InvalidParameterError`.
pub fn bad_input(py: Python<'_>, e: &anyhow::Error) -> PyErr {
    match e.chain().find_map(|c| c.downcast_ref::<isac::Error>()) {
        Some(lib) if !lib.is_bad_input() => from_library(py, lib),
        Some(isac::Error::InvalidReport(_)) => raise(py, "InvalidReportError", message(e)),
        Some(isac::Error::Incompatible(_)) => raise(py, "IncompatibleError", message(e)),
        _ => raise(py, "InvalidParameterError", message(e)),
    }
}

/// An error of the CLI's machinery (reading or writing files, merging parts): bad input when
/// the CLI would exit with 2, else an internal error.
pub fn from_cli(py: Python<'_>, e: &anyhow::Error) -> PyErr {
    let cli_bad = e.downcast_ref::<isac_cli::execute::BadInput>().is_some()
        || e.chain().any(|c| c.downcast_ref::<isac::Error>().is_some_and(isac::Error::is_bad_input));
    if cli_bad { bad_input(py, e) } else { raise(py, "InternalError", message(e)) }
}

/// An error of `merge`: parts that cannot be merged (corrupt, truncated, of other runs) are
/// `IncompatibleError`s; the rest as [`from_cli`].
pub fn from_merge(py: Python<'_>, e: &anyhow::Error) -> PyErr {
    if e.downcast_ref::<isac_cli::execute::BadInput>().is_some() {
        raise(py, "IncompatibleError", message(e))
    } else {
        from_cli(py, e)
    }
}

/// `result` with its library error as a Python exception.
pub fn lib<T>(py: Python<'_>, result: isac::Result<T>) -> PyResult<T> {
    result.map_err(|e| from_library(py, &e))
}
