//! `isac._isac`: the Python extension module of isac (PyO3), a thin front end over the library
//! and the study crate (`isac-study`, the machinery the `isac` command runs too): experiments (`run`, `reproduce`, `merge`), the edge
//! server as a component (`EdgeServer`, `Session`), the simulated world (`World`) and what
//! crosses between them (`Report`, `Plan`, `Step`). The pure-Python layer (`isac/__init__.py`)
//! adds the numpy tables, pandas, progress bars and the exception classes.

// PyO3's macros expand to the FFI glue of the module, which is unsafe code in this crate;
// the crate's own code has none (`grep unsafe crates/isac-py/src` finds only this comment).
#![allow(unsafe_code)]

mod args;
mod convert;
mod edge_server;
mod errors;
mod reports;
mod run;
mod sensor;
mod server_parts;
mod session;
mod tracker;
mod world;

use pyo3::prelude::*;
use std::path::PathBuf;

/// Runs the experiment whose TOML text is `source` (`origin` names it in error messages);
/// `progress(done, total)` is called on the calling thread every 50 ms. Returns (runs, report,
/// written, warnings); the outputs are written into `out` when given, as `isac run` writes them.
#[pyfunction]
#[pyo3(signature = (source, origin, *, trials=None, seed=None, threads=None, shard=None, progress=None, out=None))]
#[allow(clippy::too_many_arguments)] // the keyword arguments of one Python function
fn run_source(
    py: Python<'_>,
    source: &str,
    origin: &str,
    trials: Option<&Bound<'_, PyAny>>,
    seed: Option<&Bound<'_, PyAny>>,
    threads: Option<&Bound<'_, PyAny>>,
    shard: Option<&Bound<'_, PyAny>>,
    progress: Option<Py<PyAny>>,
    out: Option<PathBuf>,
) -> PyResult<run::Outcome> {
    let args = run::Args::from_python(py, trials, seed, threads, shard, out)?;
    let exp = run::parse(py, source, origin)?;
    run::run(py, exp, args, progress)
}

/// Runs a `reproduce` target (the names of `targets()`, the table `isac reproduce` uses):
/// (runs, report.md, written, warnings).
#[pyfunction]
#[pyo3(signature = (target, *, trials=None, seed=None, threads=None, shard=None, progress=None, out=None))]
#[allow(clippy::too_many_arguments)] // the keyword arguments of `isac.reproduce`
fn reproduce(
    py: Python<'_>,
    target: &str,
    trials: Option<&Bound<'_, PyAny>>,
    seed: Option<&Bound<'_, PyAny>>,
    threads: Option<&Bound<'_, PyAny>>,
    shard: Option<&Bound<'_, PyAny>>,
    progress: Option<Py<PyAny>>,
    out: Option<PathBuf>,
) -> PyResult<run::Outcome> {
    let args = run::Args::from_python(py, trials, seed, threads, shard, out)?;
    run::reproduce(py, target, args, progress)
}

/// Checks a sharded run before its shards are sent anywhere (`isac.dask`): the experiment's
/// text (`kind = "run"`) or the `reproduce` target `what` parses, and the options hold for
/// `shards` shards. Returns the experiments' names and their warnings, as `run` gives them.
#[pyfunction]
#[pyo3(signature = (kind, what, origin, *, trials=None, seed=None, threads=None, shards))]
#[allow(clippy::too_many_arguments)] // the keyword arguments of `isac.dask.submit`
fn check_shards(
    py: Python<'_>,
    kind: &str,
    what: &str,
    origin: &str,
    trials: Option<&Bound<'_, PyAny>>,
    seed: Option<&Bound<'_, PyAny>>,
    threads: Option<&Bound<'_, PyAny>>,
    shards: &Bound<'_, PyAny>,
) -> PyResult<(Vec<String>, Vec<String>)> {
    let shard = (0u64, shards.clone()).into_pyobject(py)?;
    let args = run::Args::from_python(py, trials, seed, threads, Some(shard.as_any()), None)?;
    run::check_shards(py, kind, what, origin, args)
}

/// A `reproduce` target for Python: (name, what it reproduces, [(experiment file, plot or None)]).
type TargetRow = (&'static str, &'static str, Vec<(&'static str, Option<&'static str>)>);

/// The `reproduce` targets: (name, what it reproduces, [(experiment file, plot or None)]).
#[pyfunction]
fn targets() -> Vec<TargetRow> {
    isac_study::studies::TARGETS.iter().map(|t| (t.name, t.about, t.jobs.to_vec())).collect()
}

/// The text of a shipped experiment file (the names of `configs()`).
#[pyfunction]
fn config(py: Python<'_>, name: &str) -> PyResult<&'static str> {
    isac_study::studies::config(name).ok_or_else(|| {
        let names: Vec<&str> = isac_study::studies::CONFIGS.iter().map(|(n, _)| *n).collect();
        errors::bad_input(
            py,
            &isac_study::err!("invalid parameter `name` = \"{name}\": one of {}", names.join(", ")),
        )
    })
}

/// The names of the shipped experiment files.
#[pyfunction]
fn configs() -> Vec<&'static str> {
    isac_study::studies::CONFIGS.iter().map(|(n, _)| *n).collect()
}

/// Verifies and merges the part files of sharded runs: one result per experiment (the outputs
/// written into `out` when given, as `isac merge` writes them); `command`, the call that
/// report.md and the sidecars name (default `isac.merge`).
#[pyfunction]
#[pyo3(signature = (paths, *, out=None, command=None))]
fn merge(
    py: Python<'_>,
    paths: Vec<PathBuf>,
    out: Option<PathBuf>,
    command: Option<String>,
) -> PyResult<run::Outcome> {
    run::merge(py, paths, out, command.unwrap_or_else(|| "isac.merge".into()))
}

/// The TOML text of an experiment given as a dict (serialised as JSON by the caller, numpy
/// values as numbers by `_plain`).
#[pyfunction]
fn toml_from_json(py: Python<'_>, json: &str) -> PyResult<String> {
    let table: toml::Table = serde_json::from_str(json).map_err(|e| {
        errors::bad_input(py, &isac_study::err!("the experiment dict is not a table of TOML values: {e}"))
    })?;
    // dotted keys (`{"channel.antennas": 4}`) mean what they mean in TOML
    let table = isac_study::experiment::expand_dotted_keys(table)
        .map_err(|e| errors::bad_input(py, &e.context("in the experiment dict")))?;
    toml::to_string(&table)
        .map_err(|e| errors::bad_input(py, &isac_study::err!("the experiment dict cannot be TOML: {e}")))
}

/// Panics in Rust, to show that a panic reaches Python as an exception (tests only).
#[pyfunction]
fn _panic_for_tests() {
    panic!("a deliberate panic, to test the boundary");
}

#[pymodule]
fn _isac(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(run_source, m)?)?;
    m.add_function(wrap_pyfunction!(reproduce, m)?)?;
    m.add_function(wrap_pyfunction!(config, m)?)?;
    m.add_function(wrap_pyfunction!(configs, m)?)?;
    m.add_function(wrap_pyfunction!(targets, m)?)?;
    m.add_function(wrap_pyfunction!(merge, m)?)?;
    m.add_function(wrap_pyfunction!(check_shards, m)?)?;
    m.add_function(wrap_pyfunction!(toml_from_json, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_tests, m)?)?;
    m.add_function(wrap_pyfunction!(convert::_plain, m)?)?;
    m.add_class::<run::Run>()?;
    m.add_class::<edge_server::PyEdgeServer>()?;
    m.add_class::<session::PySession>()?;
    m.add_class::<world::PyWorld>()?;
    m.add_class::<sensor::PySensor>()?;
    m.add_class::<reports::Report>()?;
    m.add_class::<reports::Plan>()?;
    m.add_class::<session::Step>()?;
    m.add_class::<tracker::PyTracker>()?;
    m.add_class::<tracker::Epoch>()?;
    Ok(())
}
