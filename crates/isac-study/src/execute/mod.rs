//! Running experiments: the groups of points through the Monte Carlo engine (shared across the
//! experiments of one invocation, checkpointed, resumable, cancellable), their outputs (tables,
//! sidecars, plots, part files, `report.md`), and `merge` of the part files of a sharded run.
//!
//! A front end builds [`Job`]s (from a file, a dict, or a `reproduce` target of
//! [`crate::studies`]) and [`RunOptions`], calls [`execute`] or [`merge`] with an
//! [`Observer`] that shows progress and prints, and gets an [`Invocation`] back: every
//! experiment's results and tables, and `report.md` as text. Nothing here prints.

mod checkpoint;
pub mod memory;
mod merge;
mod output_dir;

pub use memory::available_memory;
pub use merge::{merge, merge_parts, merge_read};
pub use output_dir::check_output_dir;

use crate::experiment::{Experiment, PlotEntry, PlotKind};
use crate::output::{PartChecksum, Provenance, write_atomic};
use crate::runner::PointOutcome;
use crate::{Result, bail, err};
use crate::{output, parts, plot, report, runner};
use checkpoint::{checkpoint_path, kill_self, load_checkpoint};
use isac::montecarlo::{PointResult, RunConfig, Storage};
use memory::check_memory;
use output_dir::preflight;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// What a run tells its front end as it goes. Every method has a default that ignores it.
/// [`Observer::advance`] is called from the worker threads.
pub trait Observer: Sync {
    /// The run starts: `trials` trials in all (over every group of every experiment).
    fn start(&self, _trials: u64) {}
    /// Experiment `name` starts.
    fn experiment(&self, _name: &str) {}
    /// `trials` more trials are done.
    fn advance(&self, _trials: u64) {}
    /// A line for the user (what was computed, what was written).
    fn message(&self, _line: &str) {}
    /// A warning for the user (a questionable setting, a checkpoint that is not used).
    fn warning(&self, _text: &str) {}
    /// The run ends (successfully or not).
    fn finish(&self) {}
}

/// An [`Observer`] that ignores everything.
pub struct Silent;

impl Observer for Silent {}

/// How to run the experiments of one invocation.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Monte Carlo trials per point (default: each experiment's).
    pub trials: Option<u64>,
    /// Master seed (default: each experiment's).
    pub seed: Option<u64>,
    /// Worker threads (default: all cores). Results do not depend on it.
    pub threads: Option<usize>,
    /// Output directory; `None` computes without writing anything (no checkpoints either).
    pub out: Option<PathBuf>,
    /// Compute only shard I of N (0-based) of every point's trials (a part file when `out`
    /// is given).
    pub shard: Option<(u64, u64)>,
    /// Reuse the checkpoints an interrupted run left in the output directory.
    pub resume: bool,
    /// Write `report.md` even when no experiment has tables for it (`reproduce` does).
    pub always_report: bool,
    /// Keep every group's per-trial results in the [`ExperimentRun`]s (for a part file written
    /// later); otherwise they are dropped once the tables are made.
    pub keep_results: bool,
    /// The command line recorded in the sidecars and `report.md`.
    pub command: Vec<String>,
    /// Set by another thread to cancel the run (it then ends with [`crate::Kind::Interrupted`]).
    pub cancel: Option<Arc<AtomicBool>>,
    /// Testing aid: stop (as if interrupted) after computing this many point groups.
    pub stop_after_groups: Option<usize>,
    /// Testing aid: the process kills itself with SIGKILL after computing (and checkpointing)
    /// this many point groups, as a crash or an evicted cluster job would end it.
    pub kill_after_groups: Option<usize>,
}

impl RunOptions {
    /// Checks the options that do not depend on an experiment; errors name the argument.
    pub fn check(&self) -> Result<()> {
        if self.trials == Some(0) {
            bail!("invalid argument `trials` (--trials) = 0: at least one trial is needed");
        }
        if self.threads == Some(0) {
            bail!("invalid argument `threads` (--threads) = 0: at least one thread is needed");
        }
        if let Some((i, n)) = self.shard
            && (n == 0 || i >= n)
        {
            bail!("invalid argument `shard` (--shard) = {i}/{n}: need 0 <= I < N");
        }
        Ok(())
    }
}

/// One experiment to run, and which of its plots to produce (all when `None`).
pub struct Job {
    /// The experiment.
    pub exp: Experiment,
    /// Its plots to produce (all when `None`).
    pub plots: Option<Vec<String>>,
}

/// One experiment's results: its per-point summaries (and, when kept, its per-trial results),
/// how they were computed, and what was written.
#[derive(Debug, Clone)]
pub struct ExperimentRun {
    /// The experiment.
    pub exp: Experiment,
    /// The plots asked for (all when `None`).
    pub plots: Option<Vec<String>>,
    /// Per-trial results of every point group (empty unless [`RunOptions::keep_results`]).
    pub results: Vec<PointResult>,
    /// Per-point summaries, in the experiment's point order.
    pub outcomes: Vec<PointOutcome>,
    /// The master seed.
    pub seed: u64,
    /// Trials per point of the whole run.
    pub trials: u64,
    /// (I, N) when only shard I of N was computed.
    pub shard: Option<(u64, u64)>,
    /// Worker threads (0 for a merge).
    pub threads: usize,
    /// The vector registers the computation ran in (`None` for a merge).
    pub registers: Option<isac::simd::Registers>,
    /// Wall time of the experiment, s.
    pub elapsed_s: f64,
    /// The command line.
    pub command: Vec<String>,
    /// The part files a merged result came from (empty otherwise).
    pub parts: Vec<PartChecksum>,
    /// Groups resumed from checkpoints.
    pub resumed: usize,
    /// Groups computed with an earlier experiment's.
    pub shared: usize,
    /// The files written.
    pub written: Vec<PathBuf>,
}

/// Every experiment of one invocation, and `report.md`.
#[derive(Debug, Clone)]
pub struct Invocation {
    /// The experiments, in order.
    pub runs: Vec<ExperimentRun>,
    /// `report.md`, when the invocation makes one.
    pub report: Option<String>,
    /// Where `report.md` was written (with an output directory).
    pub report_path: Option<PathBuf>,
}

impl Invocation {
    /// Every file written: each experiment's, then `report.md`.
    pub fn written(&self) -> Vec<PathBuf> {
        self.runs.iter().flat_map(|r| r.written.iter().cloned()).chain(self.report_path.clone()).collect()
    }
}

impl ExperimentRun {
    /// The experiment's name.
    pub fn name(&self) -> &str {
        self.exp.name()
    }

    /// The provenance of its outputs.
    pub fn provenance(&self) -> Provenance<'_> {
        Provenance {
            exp: &self.exp,
            trials: self.trials,
            seed: self.seed,
            threads: self.threads,
            registers: self.registers,
            elapsed_s: self.elapsed_s,
            command: self.command.clone(),
            parts: self.parts.clone(),
        }
    }

    /// The plot `name` of the experiment (an error naming its plots otherwise).
    pub fn plot_entry(&self, name: &str) -> Result<&PlotEntry> {
        self.exp.file.plots.iter().find(|p| p.name == name).ok_or_else(|| {
            let names: Vec<&str> = self.exp.file.plots.iter().map(|p| p.name.as_str()).collect();
            err!("experiment `{}` has no plot `{name}` (its plots: {names:?})", self.exp.name())
        })
    }

    /// The tidy table as CSV text: every point × method (`plot = None`), or the table of one
    /// plot (its filter; a CDF table for an iterations or error CDF), as written to `<name>.csv`.
    pub fn csv(&self, plot: Option<&str>) -> Result<String> {
        let Some(name) = plot else {
            return Ok(output::points_csv(&self.exp, &self.outcomes.iter().collect::<Vec<_>>()));
        };
        let entry = self.plot_entry(name)?;
        let shown = plot::selected(entry, &self.outcomes);
        Ok(match entry.kind {
            PlotKind::Line => output::points_csv(&self.exp, &shown),
            PlotKind::IterationsCdf => output::iterations_csv(&self.exp, &shown),
            PlotKind::ErrorCdf => output::error_cdf_csv(&self.exp, &shown),
        })
    }

    /// The JSON provenance sidecar of the table (`plot = None`) or of one plot.
    pub fn sidecar(&self, plot: Option<&str>) -> Result<String> {
        let entry = plot.map(|p| self.plot_entry(p)).transpose()?;
        output::sidecar(&self.provenance(), plot.unwrap_or(self.exp.name()), entry)
    }

    /// The part file of a sharded run whose results were kept, written to `path` exactly as
    /// `isac run --shard I/N` writes it; returns its SHA-256.
    pub fn write_part(&self, path: &Path) -> Result<String> {
        let Some(shard) = self.shard else {
            bail!("write_part: this run is not sharded (run it with a shard)");
        };
        if self.results.is_empty() {
            bail!(Kind::Internal, "write_part: the per-trial results were not kept");
        }
        let mut header = parts::Header::new(&self.exp, self.plots.clone(), self.seed, self.trials, shard);
        header.groups = (0..self.results.len()).collect();
        parts::write(path, &header, &self.results)
    }

    /// Writes every output of the experiment into `dir`: per-plot CSV/JSON/SVG/PNG, or, for an
    /// experiment without plots, its table, sidecar and one plot per metric. Returns the paths.
    pub fn write_outputs(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        let exp = &self.exp;
        let prov = self.provenance();
        let mut written = Vec::new();
        // the table of every point and its sidecar
        let table = |written: &mut Vec<PathBuf>| -> Result<()> {
            let csv = dir.join(format!("{}.csv", exp.name()));
            write_atomic(&csv, self.csv(None)?.as_bytes())?;
            let json = dir.join(format!("{}.json", exp.name()));
            write_atomic(&json, output::sidecar(&prov, exp.name(), None)?.as_bytes())?;
            written.extend([csv, json]);
            Ok(())
        };
        if exp.file.plots.is_empty() {
            table(&mut written)?;
            for plot in plot::default_plots(exp, &self.outcomes) {
                let fig = plot::figure(exp, &plot, &self.outcomes)?;
                written.extend(plot::write(&fig, dir, &plot.name)?);
            }
            return Ok(written);
        }
        let only = self.plots.as_deref();
        if exp.file.experiment.table && only.is_none() {
            table(&mut written)?;
        }
        let plots: Vec<&PlotEntry> =
            exp.file.plots.iter().filter(|p| only.is_none_or(|o| o.contains(&p.name))).collect();
        if let Some(o) = only.filter(|o| o.len() != plots.len()) {
            bail!("experiment `{}` lacks some of the plots {o:?}", exp.name());
        }
        for plot in plots {
            let fig = plot::figure(exp, plot, &self.outcomes)?;
            let csv_path = dir.join(format!("{}.csv", plot.name));
            write_atomic(&csv_path, self.csv(Some(&plot.name))?.as_bytes())?;
            let json_path = dir.join(format!("{}.json", plot.name));
            write_atomic(&json_path, output::sidecar(&prov, &plot.name, Some(plot))?.as_bytes())?;
            written.extend([csv_path, json_path]);
            written.extend(plot::write(&fig, dir, &plot.name)?);
        }
        Ok(written)
    }

    fn section(&self) -> report::Section<'_> {
        report::Section {
            exp: &self.exp,
            outcomes: &self.outcomes,
            elapsed_s: self.elapsed_s,
            seed: self.seed,
            trials: self.trials,
        }
    }
}

/// Runs `jobs` (the experiments of one invocation) as `opts` says: every group of points
/// computed (or shared with an earlier experiment's, or resumed from a checkpoint), then each
/// experiment's tables, sidecars and plots, or its part file when sharded, and `report.md`
/// when `opts.always_report` or an experiment has tables for it.
pub fn execute(jobs: Vec<Job>, opts: &RunOptions, observer: &dyn Observer) -> Result<Invocation> {
    let invocation = run_jobs(jobs, opts, observer);
    observer.finish();
    invocation
}

/// [`execute`] but for the observer's [`Observer::finish`].
fn run_jobs(jobs: Vec<Job>, opts: &RunOptions, observer: &dyn Observer) -> Result<Invocation> {
    opts.check()?;
    for job in &jobs {
        for w in job.exp.warnings() {
            observer.warning(&format!("{}: {w}", job.exp.name()));
        }
    }
    let pool = rayon::ThreadPoolBuilder::new().num_threads(opts.threads.unwrap_or(0)).build()?;
    let threads = pool.current_num_threads();
    if let Some(out) = &opts.out {
        preflight(&jobs, out, opts.shard)?;
    }
    let shard = opts.shard.unwrap_or((0, 1));
    let trials_of = |e: &Experiment| opts.trials.unwrap_or(e.file.experiment.trials);
    let seed_of = |e: &Experiment| opts.seed.unwrap_or(e.file.experiment.seed);
    let range_of = |e: &Experiment| parts::shard_range(trials_of(e), shard.0, shard.1);
    let all_groups: Vec<Vec<runner::Group>> = jobs.iter().map(|j| runner::groups(&j.exp)).collect();
    let total: u64 = jobs
        .iter()
        .zip(&all_groups)
        .map(|(j, g)| {
            let range = range_of(&j.exp);
            g.len() as u64 * (range.end - range.start)
        })
        .sum();
    observer.start(total);
    let storages: Vec<Storage> =
        jobs.iter().map(|j| j.exp.file.experiment.storage(trials_of(&j.exp))).collect::<Result<_>>()?;
    let plan: Vec<_> = jobs
        .iter()
        .zip(&all_groups)
        .zip(&storages)
        .map(|((j, g), &storage)| (g.as_slice(), seed_of(&j.exp), range_of(&j.exp), storage))
        .collect();
    check_memory(&jobs, &all_groups, &storages, range_of, opts, available_memory())?;
    let mut sharing = runner::Sharing::plan(&plan);
    let never = AtomicBool::new(false);
    let cancel = opts.cancel.as_deref().unwrap_or(&never);
    let mut computed_groups = 0usize;
    let mut runs = Vec::with_capacity(jobs.len());
    for (e, (job, groups)) in jobs.into_iter().zip(&all_groups).enumerate() {
        let (trials, seed) = (trials_of(&job.exp), seed_of(&job.exp));
        let storage = storages[e];
        let mut run =
            GroupRun { sharing: &mut sharing, experiment: e, opts, pool: &pool, observer, cancel, storage };
        runs.push(run_experiment(job, groups, (trials, seed, threads), &mut run, &mut computed_groups)?);
    }
    if let Some(out) = &opts.out {
        let _ = std::fs::remove_dir(out.join(".isac-checkpoints"));
    }
    let wants_report = opts.always_report || runs.iter().any(|r| has_report(&r.exp));
    let report = (opts.shard.is_none() && wants_report).then(|| report_text(&runs));
    let report_path = write_report(opts.out.as_deref(), report.as_deref(), observer)?;
    Ok(Invocation { runs, report, report_path })
}

/// One experiment of an invocation with `trials` trials per point under `seed` on `threads`
/// threads: its groups computed ([`compute_groups`]), then its outputs written (its part file
/// when sharded) and its checkpoints removed when there is an output directory.
fn run_experiment(
    job: Job,
    groups: &[runner::Group],
    (trials, seed, threads): (u64, u64, usize),
    run: &mut GroupRun<'_>,
    computed_groups: &mut usize,
) -> Result<ExperimentRun> {
    let (opts, observer) = (run.opts, run.observer);
    let shard = opts.shard.unwrap_or((0, 1));
    let exp = job.exp;
    let mut header = parts::Header::new(&exp, job.plots.clone(), seed, trials, shard);
    observer.experiment(exp.name());
    let started = Instant::now();
    let (results, outcomes, resumed, shared) = compute_groups(&exp, groups, &header, run, computed_groups)?;
    let elapsed_s = started.elapsed().as_secs_f64();
    let mut done = ExperimentRun {
        plots: job.plots,
        results,
        outcomes,
        seed,
        trials,
        shard: opts.shard,
        threads,
        registers: Some(isac::simd::registers()),
        elapsed_s,
        command: opts.command.clone(),
        parts: Vec::new(),
        resumed,
        shared,
        written: Vec::new(),
        exp,
    };
    if let Some(out) = &opts.out {
        if opts.shard.is_some() {
            header.groups = (0..groups.len()).collect();
            let path = out.join(format!("{}.part-{}-of-{}", done.name(), shard.0, shard.1));
            parts::write(&path, &header, &done.results)?;
            done.written.push(path);
        } else {
            done.written = done.write_outputs(out)?;
        }
        for k in 0..groups.len() {
            let _ = std::fs::remove_file(checkpoint_path(out, &header, k));
        }
    }
    if !opts.keep_results {
        done.results = Vec::new();
    }
    observer.message(&summary_line(&done, groups.len(), &header));
    for w in &done.written {
        observer.message(&format!("  wrote {}", w.display()));
    }
    Ok(done)
}

/// Writes `report` (when there is one) as `report.md` into `out` (when given), telling the
/// observer; returns its path.
fn write_report(
    out: Option<&Path>,
    report: Option<&str>,
    observer: &dyn Observer,
) -> Result<Option<PathBuf>> {
    let (Some(out), Some(text)) = (out, report) else { return Ok(None) };
    let path = out.join("report.md");
    write_atomic(&path, text.as_bytes())?;
    observer.message(&format!("  wrote {}", path.display()));
    Ok(Some(path))
}

/// "`name`: P points x T trials in S s (…)", the line printed after each experiment.
fn summary_line(run: &ExperimentRun, groups: usize, header: &parts::Header) -> String {
    let resumed = if run.resumed > 0 {
        format!(" ({} of {groups} groups from checkpoints)", run.resumed)
    } else {
        String::new()
    };
    let shared = if run.shared > 0 {
        format!(" ({} of {groups} groups computed with an earlier experiment's)", run.shared)
    } else {
        String::new()
    };
    let range = &header.trial_range;
    let what = if run.shard.is_some() {
        format!("trials {}..{} of {}", range.start, range.end, run.trials)
    } else {
        format!("{} trials", run.trials)
    };
    format!(
        "{}: {} points x {what} in {:.1} s{resumed}{shared}",
        run.name(),
        run.exp.points.len(),
        run.elapsed_s
    )
}

/// What computing the groups of one experiment needs.
struct GroupRun<'a> {
    sharing: &'a mut runner::Sharing,
    experiment: usize,
    opts: &'a RunOptions,
    pool: &'a rayon::ThreadPool,
    observer: &'a dyn Observer,
    cancel: &'a AtomicBool,
    /// How the experiment's results keep their trials.
    storage: Storage,
}

/// Every group of one experiment: loaded from its checkpoint when resuming and it has one,
/// else computed, or taken from an earlier experiment's computation (and checkpointed when
/// there is an output directory), and summarised at once. Returns the results (kept only for
/// a part file or when [`RunOptions::keep_results`] asks: otherwise a group's per-trial results
/// are dropped once summarised, so that an experiment holds one group's at a time), the
/// outcomes in point order, how many groups were resumed and how many shared.
fn compute_groups(
    exp: &Experiment,
    groups: &[runner::Group],
    header: &parts::Header,
    run: &mut GroupRun<'_>,
    computed: &mut usize,
) -> Result<(Vec<PointResult>, Vec<runner::PointOutcome>, usize, usize)> {
    let mut results = Vec::new();
    let mut outcomes = Vec::with_capacity(exp.points.len());
    let (mut resumed, mut shared) = (0, 0);
    let (opts, observer) = (run.opts, run.observer);
    let keep = opts.keep_results || opts.shard.is_some();
    let mut done = |r: PointResult, group: &runner::Group, results: &mut Vec<PointResult>| {
        outcomes.extend(runner::summarise_group(exp, group, &r));
        if keep {
            results.push(r);
        }
    };
    for (k, group) in groups.iter().enumerate() {
        let ckpt = opts.out.as_ref().map(|out| checkpoint_path(out, header, k));
        let resumable = ckpt.as_ref().filter(|_| opts.resume);
        if let Some(r) = resumable.and_then(|p| load_checkpoint(p, header, k, observer)) {
            observer.advance(r.trials.end - r.trials.start);
            done(r, group, &mut results);
            resumed += 1;
            continue;
        }
        let cfg = RunConfig {
            seed: header.seed,
            stream: group.stream,
            trials: header.trial_range.clone(),
            storage: run.storage,
        };
        let (pool, cancel) = (run.pool, run.cancel);
        let (r, was_shared) = run.sharing.results((run.experiment, k), group, |spec| {
            let progress = |n| observer.advance(n);
            pool.install(|| runner::compute_cancellable(spec, &cfg, &progress, cancel))
        })?;
        if let Some(ckpt) = &ckpt {
            let one = parts::Header { groups: vec![k], ..header.clone() };
            parts::write(ckpt, &one, std::slice::from_ref(&r))?;
        }
        done(r, group, &mut results);
        let range = cfg.trials;
        if was_shared {
            observer.advance(range.end - range.start);
            shared += 1;
            continue;
        }
        *computed += 1;
        if opts.kill_after_groups == Some(*computed) {
            kill_self();
        }
        if opts.stop_after_groups == Some(*computed) {
            bail!(
                Kind::Interrupted,
                "stopped after computing {computed} point group(s) (--stop-after-groups); rerun with --resume"
            );
        }
    }
    // groups resumed or shared compute nothing that would notice a cancellation
    if run.cancel.load(Ordering::Relaxed) {
        bail!(Kind::Interrupted, "the run was cancelled");
    }
    let outcomes = runner::in_point_order(exp, outcomes);
    Ok((results, outcomes, resumed, shared))
}

/// Whether an experiment has tables for `report.md` (paper quotes, reach or compare entries).
pub(super) fn has_report(exp: &Experiment) -> bool {
    let f = &exp.file;
    !(f.paper.is_empty() && f.reach.is_empty() && f.compare.is_empty())
}

/// `report.md` of `runs` (which share their thread count and command line).
pub(super) fn report_text(runs: &[ExperimentRun]) -> String {
    let sections: Vec<_> = runs.iter().map(ExperimentRun::section).collect();
    let command = runs.first().map_or(String::new(), |r| r.command.join(" "));
    // a merged run was computed elsewhere, by its parts' threads
    let computed = match runs.first() {
        Some(r) if !r.parts.is_empty() => {
            format!("merged from {} part(s)", runs.iter().map(|r| r.parts.len()).max().unwrap_or(0))
        }
        Some(r) => format!("{} thread(s)", r.threads),
        None => String::new(),
    };
    report::markdown(&sections, &computed, &command)
}
