//! `isac._isac`: the Python extension module of isac (PyO3), a thin front end over the library
//! and the CLI's experiment machinery: experiments (`run`, `reproduce`, `merge`), the edge
//! server as a component (`EdgeServer`, `Session`), the simulated world (`World`) and what
//! crosses between them (`Report`, `Plan`, `Step`). The pure-Python layer (`isac/__init__.py`)
//! adds the numpy tables, pandas, progress bars and the exception classes.

// PyO3's macros expand to the FFI glue of the module, which is unsafe code in this crate;
// the crate's own code has none (`grep unsafe crates/isac-py/src` finds only this comment).
#![allow(unsafe_code)]

mod errors;
mod run;
mod server;

use pyo3::prelude::*;
use std::path::PathBuf;

/// Runs the experiment whose TOML text is `source` (`origin` names it in error messages);
/// `progress(done, total)` is called on the calling thread every 50 ms.
#[pyfunction]
#[pyo3(signature = (source, origin, *, trials=None, seed=None, threads=None, shard=None, progress=None))]
#[allow(clippy::too_many_arguments)] // the keyword arguments of one Python function
fn run_source(
    py: Python<'_>,
    source: &str,
    origin: &str,
    trials: Option<u64>,
    seed: Option<u64>,
    threads: Option<usize>,
    shard: Option<(u64, u64)>,
    progress: Option<Py<PyAny>>,
) -> PyResult<run::Run> {
    let exp = run::parse(py, source, origin)?;
    run::run(py, exp, run::RunArgs { trials, seed, threads, shard, plots: None }, progress)
}

/// Runs a figure of the paper (`fig3`, `fig4a`, `fig4b`, `fig5a`, `fig5b`) or the study
/// beyond it (`beyond`, `beyond_tdl`) with the shipped experiment files, as `isac reproduce`.
#[pyfunction]
#[pyo3(signature = (target, *, trials=None, seed=None, threads=None, progress=None))]
fn reproduce(
    py: Python<'_>,
    target: &str,
    trials: Option<u64>,
    seed: Option<u64>,
    threads: Option<usize>,
    progress: Option<Py<PyAny>>,
) -> PyResult<run::Run> {
    let Some((config, plot)) = run::target(target) else {
        return Err(errors::bad_input(
            py,
            &anyhow::anyhow!(
                "invalid parameter `target` = \"{target}\": one of fig3, fig4a, fig4b, fig5a, fig5b, beyond, beyond_tdl"
            ),
        ));
    };
    let source = run::CONFIGS.iter().find(|(n, _)| *n == config).map(|(_, s)| *s).unwrap_or_default();
    let exp = run::parse(py, source, &format!("configs/{config}.toml"))?;
    let plots = plot.map(|p| vec![p.to_string()]);
    run::run(py, exp, run::RunArgs { trials, seed, threads, shard: None, plots }, progress)
}

/// The text of a shipped experiment file (`fig3`, `fig4`, `fig5`, `beyond`, `beyond_tdl`).
#[pyfunction]
fn config(py: Python<'_>, name: &str) -> PyResult<&'static str> {
    run::CONFIGS.iter().find(|(n, _)| *n == name).map(|(_, s)| *s).ok_or_else(|| {
        errors::bad_input(
            py,
            &anyhow::anyhow!(
                "invalid parameter `name` = \"{name}\": one of fig3, fig4, fig5, beyond, beyond_tdl"
            ),
        )
    })
}

/// Verifies and merges the part files of sharded runs: one result per experiment.
#[pyfunction]
fn merge(py: Python<'_>, paths: Vec<PathBuf>) -> PyResult<Vec<run::Run>> {
    run::merge(py, paths)
}

/// The TOML text of an experiment given as a dict (serialised as JSON by the caller).
#[pyfunction]
fn toml_from_json(py: Python<'_>, json: &str) -> PyResult<String> {
    let table: toml::Table = serde_json::from_str(json).map_err(|e| {
        errors::bad_input(py, &anyhow::anyhow!("the experiment dict is not a table of TOML values: {e}"))
    })?;
    toml::to_string(&table)
        .map_err(|e| errors::bad_input(py, &anyhow::anyhow!("the experiment dict cannot be TOML: {e}")))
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
    m.add_function(wrap_pyfunction!(merge, m)?)?;
    m.add_function(wrap_pyfunction!(toml_from_json, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_tests, m)?)?;
    m.add_class::<run::Run>()?;
    m.add_class::<server::PyEdgeServer>()?;
    m.add_class::<server::PySession>()?;
    m.add_class::<server::PyWorld>()?;
    m.add_class::<server::Report>()?;
    m.add_class::<server::Plan>()?;
    m.add_class::<server::Step>()?;
    Ok(())
}
