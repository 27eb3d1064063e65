//! Python values in, numpy-native: a point is any length-2 array-like, points any (N, 2)
//! array-like (lists, tuples, int or float32 arrays, DataFrames: `numpy.asarray(…, float64)`);
//! a count is any integral number (`numbers.Integral`: int, numpy integers) but not a bool; a
//! real is any real number but not a bool. Every failure names its parameter: a wrong type is
//! `isac.InvalidTypeError` (an `InvalidParameterError` and a `TypeError`), a wrong value
//! `isac.InvalidParameterError`, and inside a report both are `isac.InvalidReportError`.

use crate::errors;
use isac::geometry::Point;
use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyString, PyTuple};

/// Why a value was refused: its type, or its value (the message names the parameter).
pub enum Bad {
    Type(String),
    Value(String),
}

impl Bad {
    /// As the error of an argument: "invalid parameter `name` …".
    pub fn param(self, py: Python<'_>) -> PyErr {
        match self {
            Bad::Type(m) => errors::raise(py, "InvalidTypeError", format!("invalid parameter {m}")),
            Bad::Value(m) => errors::raise(py, "InvalidParameterError", format!("invalid parameter {m}")),
        }
    }

    /// As the error of a field of a report: "invalid report: `reports[i].field` …".
    pub fn report(self, py: Python<'_>) -> PyErr {
        match self {
            Bad::Type(m) | Bad::Value(m) => {
                errors::raise(py, "InvalidReportError", format!("invalid report: {m}"))
            }
        }
    }
}

/// A short text of `obj` for a message (its repr, cut at 60 characters).
fn shown(obj: &Bound<'_, PyAny>) -> String {
    let text = obj.repr().map(|r| r.to_string()).unwrap_or_else(|_| "?".into());
    if text.chars().count() > 60 { format!("{}…", text.chars().take(60).collect::<String>()) } else { text }
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into())
}

/// A count in `0..=max`: an int or any object with `__index__` (numpy integers), not a bool.
pub fn count(obj: &Bound<'_, PyAny>, name: &str, max: u64) -> Result<u64, Bad> {
    if obj.is_instance_of::<PyBool>() {
        return Err(Bad::Type(format!("`{name}` = {}: an integer is needed, not a bool", shown(obj))));
    }
    let int = if obj.is_instance_of::<PyInt>() {
        obj.clone()
    } else {
        let index = PyModule::import(obj.py(), "operator").and_then(|m| m.getattr("index"));
        match index.and_then(|f| f.call1((obj,))) {
            Ok(i) => i,
            Err(_) => {
                return Err(Bad::Type(format!(
                    "`{name}` = {}: an integer is needed, not {}",
                    shown(obj),
                    type_name(obj)
                )));
            }
        }
    };
    let out_of_range = |negative: bool| {
        let range = match (negative, max == u64::MAX) {
            (true, _) => "an integer >= 0 is needed".to_string(),
            (false, true) => "must be below 2^64".to_string(),
            (false, false) => format!("must lie in 0..={max}"),
        };
        Bad::Value(format!("`{name}` = {}: {range}", shown(obj)))
    };
    match int.extract::<i64>() {
        Ok(v) if v < 0 => Err(out_of_range(true)),
        Ok(v) => u64::try_from(v).ok().filter(|&v| v <= max).ok_or_else(|| out_of_range(false)),
        Err(_) => {
            let negative = int.lt(0).unwrap_or(false);
            int.extract::<u64>().ok().filter(|&v| v <= max).ok_or_else(|| out_of_range(negative))
        }
    }
}

/// A count that fits `u32`.
pub fn count_u32(obj: &Bound<'_, PyAny>, name: &str) -> Result<u32, Bad> {
    count(obj, name, u64::from(u32::MAX)).map(|v| v as u32)
}

/// A count that fits `usize`.
pub fn count_usize(obj: &Bound<'_, PyAny>, name: &str) -> Result<usize, Bad> {
    count(obj, name, usize::MAX as u64).map(|v| v as usize)
}

/// A real number (a float, an int, a numpy scalar: anything with `__float__`), not a bool or
/// text. Not checked for finiteness (the caller's check says what the value must be).
pub fn real(obj: &Bound<'_, PyAny>, name: &str) -> Result<f64, Bad> {
    if obj.is_instance_of::<PyFloat>() {
        return obj.extract::<f64>().map_err(|_| Bad::Type(format!("`{name}`: not a float")));
    }
    if obj.is_instance_of::<PyBool>() || obj.is_instance_of::<PyString>() {
        return Err(Bad::Type(format!(
            "`{name}` = {}: a number is needed, not {}",
            shown(obj),
            type_name(obj)
        )));
    }
    obj.extract::<f64>().map_err(|_| {
        Bad::Type(format!("`{name}` = {}: a number is needed, not {}", shown(obj), type_name(obj)))
    })
}

/// A flag: a bool (or numpy's bool), nothing else.
pub fn flag(obj: &Bound<'_, PyAny>, name: &str) -> Result<bool, Bad> {
    // numpy's bool is `numpy.bool_` (`numpy.bool` from numpy 2), not a subclass of bool
    if (obj.is_instance_of::<PyBool>() || matches!(type_name(obj).as_str(), "bool_" | "bool"))
        && let Ok(b) = obj.extract::<bool>()
    {
        return Ok(b);
    }
    Err(Bad::Type(format!("`{name}` = {}: True or False is needed, not {}", shown(obj), type_name(obj))))
}

/// `numpy.asarray(obj, dtype=float64)`, or why it is not an array of numbers.
fn as_float_array<'py>(obj: &Bound<'py, PyAny>, name: &str, need: &str) -> Result<Bound<'py, PyAny>, Bad> {
    let refused = || Bad::Type(format!("`{name}` = {}: {need}, not {}", shown(obj), type_name(obj)));
    if obj.is_instance_of::<PyString>() {
        return Err(refused());
    }
    let asarray =
        PyModule::import(obj.py(), "numpy").and_then(|np| np.getattr("asarray")).map_err(|_| refused())?;
    let kw = PyDict::new(obj.py());
    kw.set_item("dtype", "float64").map_err(|_| refused())?;
    asarray.call((obj,), Some(&kw)).map_err(|_| refused())
}

/// One point (x, y), m: any length-2 array-like of finite numbers.
pub fn point(obj: &Bound<'_, PyAny>, name: &str) -> Result<Point, Bad> {
    const NEED: &str = "a point (x, y) in m is needed: a length-2 sequence or array of numbers";
    // the fast path: a tuple of two floats
    let p = match obj
        .cast::<PyTuple>()
        .ok()
        .filter(|t| t.len() == 2)
        .and_then(|t| t.extract::<(f64, f64)>().ok())
    {
        Some((x, y)) if !obj.get_item(0).is_ok_and(|v| v.is_instance_of::<PyBool>()) => Point::new(x, y),
        // a float64 row of an array, without the copy of numpy.asarray
        _ if let Ok(a) = obj.extract::<PyReadonlyArray1<'_, f64>>()
            && a.len() == 2 =>
        {
            let v = a.as_array();
            Point::new(v[0], v[1])
        }
        _ => {
            let a = as_float_array(obj, name, NEED)?;
            let a = a
                .extract::<PyReadonlyArray1<'_, f64>>()
                .map_err(|_| Bad::Type(format!("`{name}` = {}: {NEED}", shown(obj))))?;
            if a.len() != 2 {
                return Err(Bad::Value(format!(
                    "`{name}` = {}: {NEED} (this one has {} numbers)",
                    shown(obj),
                    a.len()
                )));
            }
            let v = a.as_array();
            Point::new(v[0], v[1])
        }
    };
    if !p.is_finite() {
        return Err(Bad::Value(format!("`{name}` = ({}, {}): not finite", p.x, p.y)));
    }
    Ok(p)
}

/// Points, m: any (N, 2) array-like of finite numbers (an array of any numeric dtype, a list
/// of pairs, a DataFrame of two columns).
pub fn points(obj: &Bound<'_, PyAny>, name: &str) -> Result<Vec<Point>, Bad> {
    const NEED: &str = "an (N, 2) array-like of (x, y) in m is needed";
    let owned;
    let a = match obj.extract::<PyReadonlyArray2<'_, f64>>() {
        Ok(a) => a,
        Err(_) => {
            owned = as_float_array(obj, name, NEED)?;
            let shape: Vec<usize> = owned
                .getattr("shape")
                .and_then(|s| s.extract())
                .map_err(|_| Bad::Type(format!("`{name}`: {NEED}")))?;
            // an empty list is no points (numpy makes it shape (0,))
            if shape == [0] {
                return Ok(Vec::new());
            }
            owned
                .extract::<PyReadonlyArray2<'_, f64>>()
                .map_err(|_| Bad::Value(format!("`{name}`: {NEED}, not an array of shape {shape:?}")))?
        }
    };
    if a.shape()[1] != 2 {
        return Err(Bad::Value(format!("`{name}`: {NEED}, not an array of shape {:?}", a.shape())));
    }
    let v = a.as_array();
    let pts: Vec<Point> = (0..v.nrows()).map(|i| Point::new(v[[i, 0]], v[[i, 1]])).collect();
    if let Some((i, p)) = pts.iter().enumerate().find(|(_, p)| !p.is_finite()) {
        return Err(Bad::Value(format!("`{name}`: row {i} = ({}, {}) is not finite", p.x, p.y)));
    }
    Ok(pts)
}

/// Boxes: any (B, 5) array-like of rows `[x_min, y_min, x_max, y_max, height]`, m (a hall's
/// machines, docs/hall.md; the scenario's validation checks them against the hall).
pub fn boxes(obj: &Bound<'_, PyAny>, name: &str) -> Result<Vec<[f64; 5]>, Bad> {
    const NEED: &str = "a (B, 5) array-like of [x_min, y_min, x_max, y_max, height] in m is needed";
    let a = as_float_array(obj, name, NEED)?;
    let shape: Vec<usize> =
        a.getattr("shape").and_then(|s| s.extract()).map_err(|_| Bad::Type(format!("`{name}`: {NEED}")))?;
    if shape == [0] {
        return Ok(Vec::new());
    }
    let a = a
        .extract::<PyReadonlyArray2<'_, f64>>()
        .map_err(|_| Bad::Value(format!("`{name}`: {NEED}, not an array of shape {shape:?}")))?;
    if a.shape()[1] != 5 {
        return Err(Bad::Value(format!("`{name}`: {NEED}, not an array of shape {:?}", a.shape())));
    }
    let v = a.as_array();
    Ok((0..v.nrows()).map(|i| [v[[i, 0]], v[[i, 1]], v[[i, 2]], v[[i, 3]], v[[i, 4]]]).collect())
}

/// Numbers: any 1-D array-like of reals (the arrays' axes, rad).
pub fn reals(obj: &Bound<'_, PyAny>, name: &str) -> Result<Vec<f64>, Bad> {
    const NEED: &str = "a sequence of numbers is needed";
    let a = as_float_array(obj, name, NEED)?;
    let a = a
        .extract::<PyReadonlyArray1<'_, f64>>()
        .map_err(|_| Bad::Value(format!("`{name}` = {}: {NEED}", shown(obj))))?;
    Ok(a.as_array().to_vec())
}

/// JSON's `default=` for the values of numpy and the number tower inside dicts: numpy scalars
/// and arrays become Python numbers and lists (`tolist`), other integral and real numbers int
/// and float; anything else stays the TypeError `json.dumps` raises.
#[pyfunction]
pub fn _plain<'py>(obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let py = obj.py();
    if let Ok(tolist) = obj.getattr("tolist")
        && tolist.is_callable()
    {
        return tolist.call0();
    }
    let numbers = PyModule::import(py, "numbers")?;
    if obj.is_instance(&numbers.getattr("Integral")?)? {
        return py.get_type::<PyInt>().call1((obj,));
    }
    if obj.is_instance(&numbers.getattr("Real")?)? {
        return py.get_type::<PyFloat>().call1((obj,));
    }
    Err(pyo3::exceptions::PyTypeError::new_err(format!(
        "a value of type {} cannot be a parameter (give numbers, text, bools, lists and dicts)",
        type_name(obj)
    )))
}
