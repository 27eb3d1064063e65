//! The arguments Python gives the classes, converted and checked: scenario overrides (TOML
//! text or a dict), points, counts, a trial's key, a region, a method's name.

use crate::{convert, errors};
use isac::edge_server::Method;
use isac::geometry::Point;
use isac::scenario::Scenario;
use isac_study::region::Region;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Scenario overrides from Python: `None`, TOML text or a dict (as JSON; numpy values become
/// numbers, dotted keys nested tables, as in TOML).
pub fn overrides(py: Python<'_>, scenario: Option<&Bound<'_, PyAny>>) -> PyResult<toml::Table> {
    let Some(obj) = scenario.filter(|o| !o.is_none()) else { return Ok(toml::Table::new()) };
    let parsed = if let Ok(text) = obj.extract::<String>() {
        toml::from_str::<toml::Table>(&text).map_err(|e| isac_study::err!("the scenario is not TOML: {e}"))
    } else if obj.is_instance_of::<PyDict>() {
        let json = json_of(py, obj)?;
        serde_json::from_str::<toml::Table>(&json)
            .map_err(|e| isac_study::err!("the scenario dict is not a table of parameters: {e}"))
            .and_then(isac_study::experiment::expand_dotted_keys)
    } else {
        Err(isac_study::err!("the scenario must be None, TOML text or a dict"))
    };
    parsed.map_err(|e| errors::bad_input(py, &e.context("in `scenario`")))
}

/// `json.dumps(obj)` with numpy values as plain numbers ([`convert::_plain`]); a value JSON
/// cannot hold is bad input.
pub fn json_of(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<String> {
    let kw = PyDict::new(py);
    kw.set_item("default", pyo3::wrap_pyfunction!(convert::_plain, py)?)?;
    kw.set_item("allow_nan", false)?;
    let dumped = PyModule::import(py, "json")?.getattr("dumps")?.call((obj,), Some(&kw));
    match dumped {
        Ok(text) => text.extract(),
        Err(e) => {
            Err(errors::bad_input(py, &isac_study::err!("the dict cannot be parameters: {}", e.value(py))))
        }
    }
}

/// The scenario of overrides (the paper's defaults for the rest), validated.
pub fn scenario(py: Python<'_>, table: &toml::Table) -> PyResult<Scenario> {
    isac_study::experiment::scenario_from(table)
        .map_err(|e| errors::bad_input(py, &e.context("in `scenario`")))
}

/// Points from an (N, 2) array-like, m (`what` names the parameter).
pub(crate) fn points(py: Python<'_>, obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<Point>> {
    convert::points(obj, what).map_err(|b| b.param(py))
}

/// One point (x, y), m: any length-2 array-like.
pub(crate) fn point(py: Python<'_>, obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Point> {
    convert::point(obj, what).map_err(|b| b.param(py))
}

/// A count argument (`None`: absent).
pub(crate) fn count_arg<T>(
    py: Python<'_>,
    obj: Option<&Bound<'_, PyAny>>,
    what: &str,
    f: impl Fn(&Bound<'_, PyAny>, &str) -> Result<T, convert::Bad>,
) -> PyResult<Option<T>> {
    obj.filter(|o| !o.is_none()).map(|o| f(o, what).map_err(|b| b.param(py))).transpose()
}

/// (seed, trial, stream) of a trial's random streams, from Python (defaults 1, 0, 0).
pub(crate) fn trial_key(
    py: Python<'_>,
    seed: Option<&Bound<'_, PyAny>>,
    trial: Option<&Bound<'_, PyAny>>,
    stream: Option<&Bound<'_, PyAny>>,
) -> PyResult<(u64, u64, u64)> {
    let key = |o, name, default| {
        Ok::<u64, PyErr>(count_arg(py, o, name, |v, n| convert::count(v, n, u64::MAX))?.unwrap_or(default))
    };
    Ok((key(seed, "seed", 1)?, key(trial, "trial", 0)?, key(stream, "stream", 0)?))
}

/// A region given as (x_min, x_max, y_min, y_max), m.
pub(crate) fn region_arg(py: Python<'_>, obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<Region>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else { return Ok(None) };
    let v = convert::reals(obj, "region").map_err(|b| b.param(py))?;
    let [x_min, x_max, y_min, y_max] = v[..] else {
        return Err(convert::Bad::Value(format!(
            "`region`: (x_min, x_max, y_min, y_max) in m is needed, not {} numbers",
            v.len()
        ))
        .param(py));
    };
    Ok(Some(Region { x_min, x_max, y_min, y_max }))
}

/// The method of a name (`proposed`, `benchmark1`, `benchmark2`, `benchmark3`).
pub(crate) fn method(py: Python<'_>, name: &str, rbs_per_ap: u32) -> PyResult<Method> {
    let mut m = match name {
        "proposed" => Method::proposed(rbs_per_ap),
        "benchmark1" => Method::benchmark1(),
        "benchmark2" => Method::benchmark2(),
        "benchmark3" => Method::benchmark3(),
        other => {
            return Err(errors::bad_input(
                py,
                &isac_study::err!(
                    "invalid parameter `method` = \"{other}\": one of \"proposed\", \"benchmark1\", \"benchmark2\", \"benchmark3\""
                ),
            ));
        }
    };
    m.rbs_per_ap = rbs_per_ap;
    Ok(m)
}
