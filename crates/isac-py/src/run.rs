//! Experiments from Python: `isac.run`, `isac.reproduce`, `isac.merge`. The same engine,
//! groups and tables as the `isac` command, so the same seed gives the same numbers, bit for
//! bit. The trials run on a worker thread while the calling thread waits without the GIL,
//! checking for Ctrl-C (which cancels the run) and reporting progress every 50 ms.

use crate::errors;
use isac::montecarlo::PointResult;
use isac_cli::experiment::{Experiment, PlotKind};
use isac_cli::output::{self, PartChecksum, Provenance};
use isac_cli::{parts, plot, runner};
use pyo3::prelude::*;
use std::ops::Range;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// The experiment files the paper's figures and the study beyond it are made of (the binary
/// embeds the same files).
pub const CONFIGS: [(&str, &str); 5] = [
    ("fig3", include_str!("../../../configs/fig3.toml")),
    ("fig4", include_str!("../../../configs/fig4.toml")),
    ("fig5", include_str!("../../../configs/fig5.toml")),
    ("beyond", include_str!("../../../configs/beyond.toml")),
    ("beyond_tdl", include_str!("../../../configs/beyond_tdl.toml")),
];

/// `reproduce`'s targets: (config, the plot it is about), as `isac reproduce` has them.
pub fn target(name: &str) -> Option<(&'static str, Option<&'static str>)> {
    Some(match name {
        "fig3" => ("fig3", Some("fig3")),
        "fig4a" => ("fig4", Some("fig4a")),
        "fig4b" => ("fig4", Some("fig4b")),
        "fig5a" => ("fig5", Some("fig5a")),
        "fig5b" => ("fig5", Some("fig5b")),
        "beyond" => ("beyond", None),
        "beyond_tdl" => ("beyond_tdl", None),
        _ => return None,
    })
}

/// The results of one experiment: per-trial results of every point group, and how they were
/// computed. Its tables are the CSV files of the `isac` command, text for text.
#[pyclass(module = "isac._isac", name = "Run", frozen)]
pub struct Run {
    exp: Experiment,
    plots: Option<Vec<String>>,
    results: Vec<PointResult>,
    outcomes: Vec<runner::PointOutcome>,
    seed: u64,
    trials: u64,
    shard: Option<(u64, u64)>,
    threads: usize,
    registers: Option<isac::simd::Registers>,
    elapsed_s: f64,
    parts: Vec<PartChecksum>,
}

impl Run {
    fn provenance(&self) -> Provenance<'_> {
        Provenance {
            exp: &self.exp,
            trials: self.trials,
            seed: self.seed,
            threads: self.threads,
            registers: self.registers,
            elapsed_s: self.elapsed_s,
            command: vec!["python".into(), "isac.run".into()],
            parts: self.parts.clone(),
        }
    }

    fn plot_entry(&self, name: &str) -> PyResult<&isac_cli::experiment::PlotEntry> {
        self.exp.file.plots.iter().find(|p| p.name == name).ok_or_else(|| {
            let names: Vec<&str> = self.exp.file.plots.iter().map(|p| p.name.as_str()).collect();
            pyo3::exceptions::PyKeyError::new_err(format!(
                "experiment `{}` has no plot `{name}` (its plots: {names:?})",
                self.exp.name()
            ))
        })
    }
}

#[pymethods]
impl Run {
    /// The experiment's name.
    #[getter]
    fn name(&self) -> &str {
        self.exp.name()
    }

    /// Monte Carlo trials per point of the whole run.
    #[getter]
    fn trials(&self) -> u64 {
        self.trials
    }

    /// The master seed.
    #[getter]
    fn seed(&self) -> u64 {
        self.seed
    }

    /// (I, N) when only shard I of N of the trials was computed.
    #[getter]
    fn shard(&self) -> Option<(u64, u64)> {
        self.shard
    }

    /// Wall time of the computation, s.
    #[getter]
    fn elapsed_s(&self) -> f64 {
        self.elapsed_s
    }

    /// The experiment's plots (each has its own table).
    #[getter]
    fn plot_names(&self) -> Vec<String> {
        self.exp.file.plots.iter().map(|p| p.name.clone()).collect()
    }

    /// The plots `reproduce` asked for (all when `None`).
    #[getter]
    fn selected_plots(&self) -> Option<Vec<String>> {
        self.plots.clone()
    }

    /// The experiment file's text.
    #[getter]
    fn source(&self) -> &str {
        &self.exp.source
    }

    /// The tidy table, as CSV text: every point × method with every statistic (`plot=None`),
    /// or the table of one plot (its filter; a CDF table for an iterations CDF). The `isac`
    /// command writes the same text to `<name>.csv` (or `<plot>.csv`).
    #[pyo3(signature = (plot=None))]
    fn csv(&self, plot: Option<&str>) -> PyResult<String> {
        let Some(name) = plot else {
            return Ok(output::points_csv(&self.exp, &self.outcomes.iter().collect::<Vec<_>>()));
        };
        let entry = self.plot_entry(name)?;
        let shown = plot::selected(entry, &self.outcomes);
        Ok(match entry.kind {
            PlotKind::Line => output::points_csv(&self.exp, &shown),
            PlotKind::IterationsCdf => output::iterations_csv(&self.exp, &shown),
        })
    }

    /// The JSON provenance sidecar of the table (`plot=None`) or of one plot: the resolved
    /// configuration of every point, seed, trials, version, threads, registers, wall time.
    #[pyo3(signature = (plot=None))]
    fn sidecar(&self, py: Python<'_>, plot: Option<&str>) -> PyResult<String> {
        let entry = plot.map(|p| self.plot_entry(p)).transpose()?;
        let name = plot.unwrap_or(self.exp.name());
        output::sidecar(&self.provenance(), name, entry).map_err(|e| errors::from_cli(py, &e))
    }

    /// Writes the part file of a sharded run (`shard=(I, N)`), exactly as
    /// `isac run --shard I/N` writes it, for `isac merge` or `isac.merge`; returns its SHA-256.
    fn write_part(&self, py: Python<'_>, path: PathBuf) -> PyResult<String> {
        let Some(shard) = self.shard else {
            return Err(pyo3::exceptions::PyValueError::new_err(
                "write_part: this run is not sharded (run it with shard=(i, n))",
            ));
        };
        let mut header = parts::Header::new(&self.exp, self.plots.clone(), self.seed, self.trials, shard);
        header.groups = (0..self.results.len()).collect();
        parts::write(&path, &header, &self.results).map_err(|e| errors::from_cli(py, &e))
    }
}

/// Runs `groups` over `range` on a pool of `threads` (all cores when `None`), as the `isac`
/// command runs them, counting finished trials in `done` and giving up when `cancel` is set.
fn compute(
    groups: &[runner::Group],
    seed: u64,
    range: Range<u64>,
    threads: Option<usize>,
    done: &AtomicU64,
    cancel: &AtomicBool,
) -> anyhow::Result<(Vec<PointResult>, usize)> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads.unwrap_or(0)).build()?;
    let progress = |n: u64| {
        done.fetch_add(n, Ordering::Relaxed);
    };
    let results = pool.install(|| {
        groups
            .iter()
            .map(|g| runner::compute_cancellable(&g.spec, g.stream, range.clone(), seed, &progress, cancel))
            .collect::<anyhow::Result<Vec<_>>>()
    })?;
    Ok((results, pool.current_num_threads()))
}

/// The arguments of one run.
pub struct RunArgs {
    pub trials: Option<u64>,
    pub seed: Option<u64>,
    pub threads: Option<usize>,
    pub shard: Option<(u64, u64)>,
    pub plots: Option<Vec<String>>,
}

/// Runs `exp` as `args` say, off the GIL, with Ctrl-C and `progress(done, total)`.
pub fn run(py: Python<'_>, exp: Experiment, args: RunArgs, progress: Option<Py<PyAny>>) -> PyResult<Run> {
    let trials = args.trials.unwrap_or(exp.file.experiment.trials);
    if trials == 0 {
        return Err(errors::bad_input(
            py,
            &anyhow::anyhow!("invalid argument `trials` = 0: at least one trial is needed"),
        ));
    }
    if args.threads == Some(0) {
        return Err(errors::bad_input(
            py,
            &anyhow::anyhow!("invalid argument `threads` = 0: at least one thread is needed"),
        ));
    }
    if let Some((i, n)) = args.shard
        && (n == 0 || i >= n)
    {
        return Err(errors::bad_input(
            py,
            &anyhow::anyhow!("invalid argument `shard` = ({i}, {n}): need 0 <= I < N"),
        ));
    }
    let seed = args.seed.unwrap_or(exp.file.experiment.seed);
    let (i, n) = args.shard.unwrap_or((0, 1));
    let range = parts::shard_range(trials, i, n);
    let groups = Arc::new(runner::groups(&exp));
    let total = groups.len() as u64 * (range.end - range.start);
    let done = Arc::new(AtomicU64::new(0));
    let cancel = Arc::new(AtomicBool::new(false));
    let started = Instant::now();
    let worker = {
        let (groups, done, cancel, range, threads) =
            (groups.clone(), done.clone(), cancel.clone(), range.clone(), args.threads);
        std::thread::spawn(move || compute(&groups, seed, range, threads, &done, &cancel))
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
        if let Some(cb) = &progress
            && let Err(e) = cb.call1(py, (done.load(Ordering::Relaxed), total))
        {
            stop(py, worker, &cancel);
            return Err(e);
        }
        if finished {
            break;
        }
    }
    let (results, threads) = match worker.join() {
        Ok(Ok(r)) => r,
        Ok(Err(e)) => return Err(errors::from_cli(py, &e)),
        Err(_) => {
            return Err(errors::from_cli(py, &anyhow::anyhow!("internal error: the computation panicked")));
        }
    };
    let outcomes = runner::summarise(&exp, &groups, &results);
    Ok(Run {
        exp,
        plots: args.plots,
        results,
        outcomes,
        seed,
        trials,
        shard: args.shard,
        threads,
        registers: Some(isac::simd::registers()),
        elapsed_s: started.elapsed().as_secs_f64(),
        parts: Vec::new(),
    })
}

/// Parses an experiment's text (`origin` names it in errors).
pub fn parse(py: Python<'_>, source: &str, origin: &str) -> PyResult<Experiment> {
    Experiment::parse(source, origin).map_err(|e| errors::bad_input(py, &e))
}

/// `isac.merge`: the parts of sharded runs, verified and merged, one result per experiment.
pub fn merge(py: Python<'_>, paths: Vec<PathBuf>) -> PyResult<Vec<Run>> {
    let merged = isac_cli::execute::merge_parts(&paths).map_err(|e| errors::from_merge(py, &e))?;
    Ok(merged
        .into_iter()
        .map(|m| Run {
            plots: m.header.plots.clone(),
            results: Vec::new(),
            outcomes: m.outcomes,
            seed: m.header.seed,
            trials: m.header.trials,
            shard: None,
            threads: 0,
            registers: None,
            elapsed_s: 0.0,
            parts: m.parts,
            exp: m.exp,
        })
        .collect())
}
