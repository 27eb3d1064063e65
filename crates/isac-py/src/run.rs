//! Experiments from Python: `isac.run`, `isac.reproduce`, `isac.merge`. They call the study
//! crate's `execute` and `merge`, as the `isac` command does, so the same seed gives the same
//! numbers, tables and `report.md`. The run goes on a worker thread while the calling thread
//! waits without the GIL, checking for Ctrl-C (which cancels the run) and reporting progress
//! every 50 ms.

use crate::{convert, errors};
use isac_study::execute::{self, ExperimentRun, Job, Observer, RunOptions};
use isac_study::experiment::Experiment;
use pyo3::prelude::*;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The results of one experiment: its tables are the CSV files of the `isac` command, text for
/// text.
#[pyclass(module = "isac._isac", name = "Run", frozen)]
pub struct Run(ExperimentRun);

#[pymethods]
impl Run {
    /// The extension's run is not pickled itself: `isac.RunResult`, which wraps it, pickles
    /// (its outputs as text and, when sharded, its part file).
    fn __reduce__(&self) -> PyResult<()> {
        Err(pyo3::exceptions::PyTypeError::new_err(
            "isac._isac.Run is not pickled itself: pickle the isac.RunResult that isac.run returns",
        ))
    }

    /// The experiment's name.
    #[getter]
    fn name(&self) -> &str {
        self.0.name()
    }

    /// Monte Carlo trials per point of the whole run.
    #[getter]
    fn trials(&self) -> u64 {
        self.0.trials
    }

    /// The master seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.0.seed
    }

    /// (I, N) when only shard I of N of the trials was computed.
    #[getter]
    fn shard(&self) -> Option<(u64, u64)> {
        self.0.shard
    }

    /// Wall time of the computation, s.
    #[getter]
    fn elapsed_s(&self) -> f64 {
        self.0.elapsed_s
    }

    /// The experiment's plots (each has its own table).
    #[getter]
    fn plot_names(&self) -> Vec<String> {
        self.0.exp.file.plots.iter().map(|p| p.name.clone()).collect()
    }

    /// The plots `reproduce` asked for (all when `None`).
    #[getter]
    fn selected_plots(&self) -> Option<Vec<String>> {
        self.0.plots.clone()
    }

    /// The experiment file's text.
    #[getter]
    fn source(&self) -> &str {
        &self.0.exp.source
    }

    /// The tidy table, as CSV text: every point × method with every statistic (`plot=None`),
    /// or the table of one plot (its filter; a CDF table for an iterations CDF). The `isac`
    /// command writes the same text to `<name>.csv` (or `<plot>.csv`).
    #[pyo3(signature = (plot=None))]
    fn csv(&self, py: Python<'_>, plot: Option<&str>) -> PyResult<String> {
        self.0.csv(plot).map_err(|e| errors::key_or(py, &e, plot.is_some()))
    }

    /// The JSON provenance sidecar of the table (`plot=None`) or of one plot: the resolved
    /// configuration of every point, seed, trials, version, threads, registers, wall time.
    #[pyo3(signature = (plot=None))]
    fn sidecar(&self, py: Python<'_>, plot: Option<&str>) -> PyResult<String> {
        self.0.sidecar(plot).map_err(|e| errors::key_or(py, &e, plot.is_some()))
    }

    /// Writes the part file of a sharded run (`shard=(I, N)`), exactly as
    /// `isac run --shard I/N` writes it, for `isac merge` or `isac.merge`; returns its SHA-256.
    fn write_part(&self, py: Python<'_>, path: PathBuf) -> PyResult<String> {
        if self.0.shard.is_none() {
            return Err(pyo3::exceptions::PyValueError::new_err(
                "write_part: this run is not sharded (run it with shard=(i, n))",
            ));
        }
        self.0.write_part(&path).map_err(|e| errors::from_study(py, &e))
    }
}

/// Counts the trials done (from the worker threads) and keeps the warnings for Python.
#[derive(Default)]
struct Counting {
    done: AtomicU64,
    total: AtomicU64,
    warnings: Mutex<Vec<String>>,
}

impl Observer for Counting {
    fn start(&self, trials: u64) {
        self.total.store(trials, Ordering::Relaxed);
    }
    fn advance(&self, trials: u64) {
        self.done.fetch_add(trials, Ordering::Relaxed);
    }
    fn warning(&self, text: &str) {
        if let Ok(mut w) = self.warnings.lock() {
            w.push(text.to_string());
        }
    }
}

/// What a run returns to Python: every experiment, `report.md`, the files written and the
/// warnings.
pub type Outcome = (Vec<Run>, Option<String>, Vec<PathBuf>, Vec<String>);

/// Runs `work` on a worker thread with a counting observer and a cancel flag, off the GIL,
/// calling `progress(done, total)` every 50 ms and cancelling on Ctrl-C or when `progress`
/// raises.
fn drive(
    py: Python<'_>,
    progress: Option<Py<PyAny>>,
    work: impl FnOnce(&Counting, Arc<AtomicBool>) -> isac_study::Result<execute::Invocation> + Send + 'static,
) -> PyResult<Outcome> {
    let observer = Arc::new(Counting::default());
    let cancel = Arc::new(AtomicBool::new(false));
    let worker = {
        let (observer, cancel) = (observer.clone(), cancel.clone());
        std::thread::spawn(move || work(&observer, cancel))
    };
    let stop = |py: Python<'_>, worker: std::thread::JoinHandle<_>, cancel: &AtomicBool| {
        cancel.store(true, Ordering::Relaxed);
        py.detach(|| drop(worker.join()));
    };
    loop {
        let finished = py.detach(|| {
            let t0 = Instant::now();
            while !worker.is_finished() && t0.elapsed() < Duration::from_millis(50) {
                std::thread::sleep(Duration::from_millis(2));
            }
            worker.is_finished()
        });
        if let Err(e) = py.check_signals() {
            stop(py, worker, &cancel);
            return Err(e);
        }
        let (done, total) = (observer.done.load(Ordering::Relaxed), observer.total.load(Ordering::Relaxed));
        // the total is known once the run has planned its groups: no call before it
        if let Some(cb) = progress.as_ref().filter(|_| total > 0)
            && let Err(e) = cb.call1(py, (done, total))
        {
            stop(py, worker, &cancel);
            return Err(e);
        }
        if finished {
            break;
        }
    }
    let invocation = match worker.join() {
        Ok(Ok(r)) => r,
        Ok(Err(e)) => return Err(errors::from_study(py, &e)),
        Err(_) => return Err(errors::internal(py, "internal error: the computation panicked")),
    };
    let warnings = observer.warnings.lock().map(|w| w.clone()).unwrap_or_default();
    Ok(outcome(invocation, warnings))
}

fn outcome(invocation: execute::Invocation, warnings: Vec<String>) -> Outcome {
    let written = invocation.written();
    (invocation.runs.into_iter().map(Run).collect(), invocation.report, written, warnings)
}

/// The options of one Python call.
pub struct Args {
    pub trials: Option<u64>,
    pub seed: Option<u64>,
    pub threads: Option<usize>,
    pub shard: Option<(u64, u64)>,
    pub out: Option<PathBuf>,
}

impl Args {
    /// The arguments of a Python call: counts as [`crate::convert::count`] takes them (any
    /// integral number, not a bool), each error naming its parameter; `shard` a pair (i, n).
    pub fn from_python(
        py: Python<'_>,
        trials: Option<&Bound<'_, PyAny>>,
        seed: Option<&Bound<'_, PyAny>>,
        threads: Option<&Bound<'_, PyAny>>,
        shard: Option<&Bound<'_, PyAny>>,
        out: Option<PathBuf>,
    ) -> PyResult<Self> {
        let count = |o: Option<&Bound<'_, PyAny>>, name: &str| -> PyResult<Option<u64>> {
            o.filter(|o| !o.is_none())
                .map(|o| convert::count(o, name, u64::MAX).map_err(|b| b.param(py)))
                .transpose()
        };
        let shard = match shard.filter(|o| !o.is_none()) {
            None => None,
            Some(pair) => {
                let items: Vec<Bound<'_, PyAny>> = match pair.try_iter() {
                    Ok(it) if !pair.is_instance_of::<pyo3::types::PyString>() => {
                        it.collect::<PyResult<_>>()?
                    }
                    _ => Vec::new(),
                };
                let [i, n] = &items[..] else {
                    return Err(convert::Bad::Type(format!(
                        "`shard` = {}: a pair (i, n) is needed",
                        pair.repr().map(|r| r.to_string()).unwrap_or_default()
                    ))
                    .param(py));
                };
                Some((count(Some(i), "shard")?.unwrap_or(0), count(Some(n), "shard")?.unwrap_or(0)))
            }
        };
        let threads = count(threads, "threads")?.map(|t| usize::try_from(t).unwrap_or(usize::MAX));
        Ok(Args { trials: count(trials, "trials")?, seed: count(seed, "seed")?, threads, shard, out })
    }

    fn options(self, command: Vec<String>, always_report: bool) -> RunOptions {
        RunOptions {
            trials: self.trials,
            seed: self.seed,
            threads: self.threads,
            keep_results: self.shard.is_some(),
            shard: self.shard,
            out: self.out,
            always_report,
            command,
            ..RunOptions::default()
        }
    }
}

/// `isac.run`: one experiment, as `isac run` runs it (its tables and `report.md` written when
/// `out` is given).
pub fn run(py: Python<'_>, exp: Experiment, args: Args, progress: Option<Py<PyAny>>) -> PyResult<Outcome> {
    let mut opts = args.options(vec!["python".into(), "isac.run".into()], false);
    opts.check().map_err(|e| errors::from_study(py, &e))?;
    drive(py, progress, move |observer, cancel| {
        opts.cancel = Some(cancel);
        execute::execute(vec![Job { exp, plots: None }], &opts, observer)
    })
}

/// `isac.reproduce`: the target's experiments of the one table the `isac` command uses, with
/// `report.md`.
pub fn reproduce(py: Python<'_>, target: &str, args: Args, progress: Option<Py<PyAny>>) -> PyResult<Outcome> {
    let jobs = isac_study::studies::jobs(target).map_err(|e| errors::from_study(py, &e))?;
    let command = vec!["python".into(), format!("isac.reproduce(\"{target}\")")];
    let mut opts = args.options(command, true);
    opts.check().map_err(|e| errors::from_study(py, &e))?;
    drive(py, progress, move |observer, cancel| {
        opts.cancel = Some(cancel);
        execute::execute(jobs, &opts, observer)
    })
}

/// The check of a sharded run before anything runs (`isac.dask`): the experiments of `what`
/// (an experiment's text when `kind` is `"run"`, else a `reproduce` target) and the options
/// of `args`; (the experiments' names, their warnings as `run` reports them).
pub fn check_shards(
    py: Python<'_>,
    kind: &str,
    what: &str,
    origin: &str,
    args: Args,
) -> PyResult<(Vec<String>, Vec<String>)> {
    let jobs = match kind {
        "run" => vec![Job { exp: parse(py, what, origin)?, plots: None }],
        "reproduce" => isac_study::studies::jobs(what).map_err(|e| errors::from_study(py, &e))?,
        other => {
            return Err(errors::bad_input(
                py,
                &isac_study::err!("invalid parameter `kind` = {other:?}: \"run\" or \"reproduce\""),
            ));
        }
    };
    args.options(Vec::new(), false).check().map_err(|e| errors::from_study(py, &e))?;
    let names = jobs.iter().map(|j| j.exp.name().to_string()).collect();
    let warnings = jobs
        .iter()
        .flat_map(|j| j.exp.warnings().into_iter().map(move |w| format!("{}: {w}", j.exp.name())))
        .collect();
    Ok((names, warnings))
}

/// Parses an experiment's text (`origin` names it in errors).
pub fn parse(py: Python<'_>, source: &str, origin: &str) -> PyResult<Experiment> {
    Experiment::parse(source, origin).map_err(|e| errors::bad_input(py, &e))
}

/// `isac.merge`: the parts of sharded runs, verified and merged, one result per experiment
/// (the outputs written too when `out` is given).
pub fn merge(py: Python<'_>, paths: Vec<PathBuf>, out: Option<PathBuf>, call: String) -> PyResult<Outcome> {
    let command = vec!["python".to_string(), call];
    let invocation = py
        .detach(|| execute::merge(&paths, out.as_deref(), &command, &execute::Silent))
        .map_err(|e| errors::from_merge(py, &e))?;
    Ok(outcome(invocation, Vec::new()))
}
