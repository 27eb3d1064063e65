//! Running experiments: the groups of points through the Monte Carlo engine (shared across the
//! experiments of one invocation, checkpointed, resumable, cancellable), their outputs (tables,
//! sidecars, plots, part files, `report.md`), and `merge` of the part files of a sharded run.
//!
//! A front end builds [`Job`]s (from a file, a dict, or a `reproduce` target of
//! [`crate::studies`]) and [`RunOptions`], calls [`execute`] or [`merge`] with an
//! [`Observer`] that shows progress and prints, and gets an [`Invocation`] back: every
//! experiment's results and tables, and `report.md` as text. Nothing here prints.

use crate::experiment::{Experiment, PlotEntry, PlotKind};
use crate::output::{PartChecksum, Provenance, write_atomic};
use crate::runner::PointOutcome;
use crate::{Context, Error, Result, bail, err};
use crate::{output, parts, plot, report, runner};
use isac::montecarlo::{PointResult, RunConfig, Storage};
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

fn checkpoint_path(dir: &Path, header: &parts::Header, group: usize) -> PathBuf {
    dir.join(".isac-checkpoints").join(format!(
        "{}-{}-seed{}-trials{}-shard{}of{}-group{group}.part",
        header.experiment, header.config_hash, header.seed, header.trials, header.shard, header.shards
    ))
}

/// Loads a checkpoint if it exists, passes verification and belongs to exactly this run and
/// group. A checkpoint that fails verification (truncated, corrupt, another format version)
/// is not trusted: the user is warned, and the group is computed again.
fn load_checkpoint(
    path: &Path,
    header: &parts::Header,
    group: usize,
    observer: &dyn Observer,
) -> Option<PointResult> {
    if !path.exists() {
        return None;
    }
    let mut part = match parts::read(path) {
        Ok(part) => part,
        Err(e) => {
            observer.warning(&format!("checkpoint not used, group {group} is computed again: {e:#}"));
            return None;
        }
    };
    let h = &part.header;
    let ours = h.compatible(header).is_ok() && h.trial_range == header.trial_range && h.groups == [group];
    ours.then(|| part.results.pop()).flatten()
}

/// Ends the process with SIGKILL (no unwinding, no cleanup), for the fault tests.
fn kill_self() -> ! {
    let pid = std::process::id().to_string();
    let _ = std::process::Command::new("kill").args(["-KILL", &pid]).status();
    // `kill` is not there or did not act: abort, which ends the process as abruptly
    std::process::abort()
}

/// The files a job writes into the output directory (a superset for experiments without
/// plots, whose default plots depend on the metrics computed).
fn output_names(job: &Job, shard: Option<(u64, u64)>) -> Vec<String> {
    let exp = &job.exp;
    if let Some((i, n)) = shard {
        return vec![format!("{}.part-{i}-of-{n}", exp.name())];
    }
    let stems: Vec<String> = if exp.file.plots.is_empty() {
        let mut stems = vec![exp.name().to_string()];
        stems.extend(
            ["error_mean", "error_median", "iterations", "converged", "throughput_loss", "sum_rate", "peb"]
                .map(|m| format!("{}_{m}", exp.name())),
        );
        stems
    } else {
        let table = (exp.file.experiment.table && job.plots.is_none()).then(|| exp.name().to_string());
        table
            .into_iter()
            .chain(
                exp.file
                    .plots
                    .iter()
                    .filter(|p| job.plots.as_ref().is_none_or(|only| only.contains(&p.name)))
                    .map(|p| p.name.clone()),
            )
            .collect()
    };
    stems.iter().flat_map(|s| ["csv", "json", "svg", "png"].map(|e| format!("{s}.{e}"))).collect()
}

/// Checks, before any work, that the outputs can be written: the output directory exists (or
/// is created) and takes a new file, and no output or checkpoint path is taken by something
/// that is not a file. So a run that cannot write its results fails at once and leaves
/// nothing behind.
fn preflight(jobs: &[Job], out: &Path, shard: Option<(u64, u64)>) -> Result<()> {
    check_output_dir(out)?;
    let mut names: Vec<String> = jobs.iter().flat_map(|j| output_names(j, shard)).collect();
    names.extend(["report.md".to_string(), ".isac-checkpoints".to_string()]);
    for name in names {
        let path = out.join(&name);
        let in_the_way =
            if name == ".isac-checkpoints" { path.exists() && !path.is_dir() } else { path.is_dir() };
        if in_the_way {
            bail!(
                "--out {}: `{name}` is in the way (a {} where the run writes a {})",
                out.display(),
                if path.is_dir() { "directory" } else { "file" },
                if name == ".isac-checkpoints" { "directory" } else { "file" }
            );
        }
    }
    Ok(())
}

/// The output directory `out` exists (or is created) and takes a new file.
pub fn check_output_dir(out: &Path) -> Result<()> {
    if out.exists() && !out.is_dir() {
        bail!("--out {}: a file is in the way (the output directory must be a directory)", out.display());
    }
    std::fs::create_dir_all(out)
        .with_context(|| format!("--out {}: cannot create the output directory", out.display()))
        .bad_input()?;
    let probe = out.join(format!(".isac-probe-{}", std::process::id()));
    std::fs::write(&probe, b"")
        .with_context(|| format!("--out {}: the output directory cannot be written", out.display()))
        .bad_input()?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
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
    let all_groups: Vec<Vec<runner::Group>> = jobs.iter().map(|j| runner::groups(&j.exp)).collect();
    let total: u64 = jobs
        .iter()
        .zip(&all_groups)
        .map(|(j, g)| {
            let range = parts::shard_range(trials_of(&j.exp), shard.0, shard.1);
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
        .map(|((j, g), &storage)| {
            (g.as_slice(), seed_of(&j.exp), parts::shard_range(trials_of(&j.exp), shard.0, shard.1), storage)
        })
        .collect();
    check_memory(
        &jobs,
        &all_groups,
        &storages,
        |e| parts::shard_range(trials_of(e), shard.0, shard.1),
        opts,
        available_memory(),
    )?;
    let mut sharing = runner::Sharing::plan(&plan);
    let never = AtomicBool::new(false);
    let cancel = opts.cancel.as_deref().unwrap_or(&never);
    let mut computed_groups = 0usize;
    let mut runs = Vec::with_capacity(jobs.len());
    for (e, (job, groups)) in jobs.into_iter().zip(&all_groups).enumerate() {
        let exp = job.exp;
        let trials = trials_of(&exp);
        let seed = seed_of(&exp);
        let mut header = parts::Header::new(&exp, job.plots.clone(), seed, trials, shard);
        observer.experiment(exp.name());
        let started = Instant::now();
        let storage = storages[e];
        let mut run =
            GroupRun { sharing: &mut sharing, experiment: e, opts, pool: &pool, observer, cancel, storage };
        let (results, outcomes, resumed, shared) =
            compute_groups(&exp, groups, &header, &mut run, &mut computed_groups)?;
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
        runs.push(done);
    }
    if let Some(out) = &opts.out {
        let _ = std::fs::remove_dir(out.join(".isac-checkpoints"));
    }
    let wants_report = opts.always_report || runs.iter().any(|r| has_report(&r.exp));
    let report = (opts.shard.is_none() && wants_report).then(|| report_text(&runs));
    let mut report_path = None;
    if let (Some(out), Some(text)) = (&opts.out, &report) {
        let path = out.join("report.md");
        write_atomic(&path, text.as_bytes())?;
        observer.message(&format!("  wrote {}", path.display()));
        report_path = Some(path);
    }
    Ok(Invocation { runs, report, report_path })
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

/// Bytes of per-trial results one trial of `group` keeps until it is summarised (every value
/// kept, [`Storage::Exact`]): per (budget, method) cell the error (8), iterations and
/// convergence (2 + 2) and the cycle flag (1), the PEB (8) when asked for; the sum-rate (8) per
/// trial when asked for. Streaming statistics keep none.
fn bytes_per_trial(group: &runner::Group) -> u128 {
    let spec = &group.spec;
    let cells = (spec.budgets().map_or(1, |b| b.len()) * spec.methods.len()) as u128;
    // a track keeps every judged epoch's values (docs/tracking.md)
    let s = &spec.scenario;
    let values = if s.is_track() { u128::from(s.track.scored()) } else { 1 };
    cells * values * (13 + if spec.peb { 8 } else { 0 }) + if spec.sum_rate { 8 } else { 0 }
}

/// The memory this machine has available for a run, bytes (Linux: `MemAvailable` of
/// /proc/meminfo; `None` where it cannot be read, and the size check is then skipped).
pub fn available_memory() -> Option<u128> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u128 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Refuses up front a run whose per-trial results would not fit in `available` bytes (with
/// room to spare: the growth of the vectors holding them can double them), naming `trials`,
/// instead of letting an allocation abort the process. An experiment's results are held until
/// its tables are made; with `keep_results` every experiment's are. (Only the per-trial results
/// are counted: a run that passes can still be too large for a machine short of memory for
/// everything else, but not by a factor that aborts on a typo of the trial count.)
fn check_memory(
    jobs: &[Job],
    groups: &[Vec<runner::Group>],
    storages: &[Storage],
    range: impl Fn(&Experiment) -> std::ops::Range<u64>,
    opts: &RunOptions,
    available: Option<u128>,
) -> Result<()> {
    let Some(available) = available else { return Ok(()) };
    let need: Vec<(u128, u64, &str)> = jobs
        .iter()
        .zip(groups)
        .zip(storages)
        .filter(|(_, storage)| **storage == Storage::Exact)
        .map(|((j, g), _)| {
            let r = range(&j.exp);
            let trials = r.end - r.start;
            (g.iter().map(bytes_per_trial).sum::<u128>() * u128::from(trials) * 2, trials, j.exp.name())
        })
        .collect();
    let worst = if opts.keep_results {
        need.iter().map(|n| n.0).sum::<u128>()
    } else {
        need.iter().map(|n| n.0).max().unwrap_or(0)
    };
    if worst > available {
        let (bytes, trials, name) = need.iter().max_by_key(|n| n.0).copied().unwrap_or((0, 0, ""));
        let gib = |b: u128| b as f64 / (1u128 << 30) as f64;
        let fit = (available * u128::from(trials.max(1)) / bytes.max(1)).min(u128::from(u64::MAX));
        bail!(
            "invalid argument `trials` (--trials) = {trials}: experiment `{name}` would keep about {:.3e} GiB of \
             per-trial results in memory (every point's errors, iterations and flags, until its tables are made), \
             more than the {:.1} GiB this machine has available: at most about {fit} trials per point fit (a merge \
             of shards holds them all as well)",
            gib(bytes),
            gib(available)
        );
    }
    Ok(())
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
fn has_report(exp: &Experiment) -> bool {
    let f = &exp.file;
    !(f.paper.is_empty() && f.reach.is_empty() && f.compare.is_empty())
}

/// `report.md` of `runs` (which share their thread count and command line).
fn report_text(runs: &[ExperimentRun]) -> String {
    let sections: Vec<_> = runs.iter().map(ExperimentRun::section).collect();
    let (threads, command) = runs.first().map_or((0, String::new()), |r| (r.threads, r.command.join(" ")));
    report::markdown(&sections, threads, &command)
}

/// Verifies every part (format version, length, checksum, header against payload), checks
/// that they belong together and cover every shard once, and merges them, experiment by
/// experiment (in the order of their first part). The runs keep no per-trial results.
pub fn merge_parts(paths: &[PathBuf]) -> Result<Vec<ExperimentRun>> {
    // read and verify the parts in parallel (the checksums are most of the reading's work)
    let read: Vec<Result<parts::Part>> = {
        use rayon::prelude::*;
        paths.par_iter().map(|p| parts::read(p)).collect()
    };
    merge_read(paths.iter().cloned().zip(read).collect())
}

/// [`merge_parts`] of parts already read (each with its path, or the error reading it).
pub fn merge_read(read: Vec<(PathBuf, Result<parts::Part>)>) -> Result<Vec<ExperimentRun>> {
    let mut by_experiment: Vec<(parts::Header, Vec<(parts::Part, PathBuf)>)> = Vec::new();
    for (p, part) in read {
        let part = part?;
        match by_experiment.iter_mut().find(|(first, _)| first.experiment == part.header.experiment) {
            Some((first, list)) => {
                first.compatible(&part.header).map_err(|e| {
                    Error::incompatible(format!("{} does not belong with the other parts: {e}", p.display()))
                })?;
                list.push((part, p));
            }
            None => by_experiment.push((part.header.clone(), vec![(part, p)])),
        }
    }
    let mut merged_experiments = Vec::new();
    for (first, mut list) in by_experiment {
        list.sort_by_key(|(part, _)| part.header.shard);
        let shards: Vec<u64> = list.iter().map(|(part, _)| part.header.shard).collect();
        if shards != (0..first.shards).collect::<Vec<_>>() {
            bail!(
                Kind::Incompatible,
                "experiment `{}`: need each of the {} shards exactly once, got shards {shards:?}",
                first.experiment,
                first.shards
            );
        }
        let exp = Experiment::parse(&first.source, &format!("the parts of `{}`", first.experiment))?;
        if parts::config_hash(&exp) != first.config_hash {
            bail!(
                Kind::Incompatible,
                "the parts of `{}` were written by a different isac version",
                first.experiment
            );
        }
        let groups = runner::groups(&exp);
        let mut merged: Vec<Option<PointResult>> = vec![None; groups.len()];
        let mut checksums = Vec::with_capacity(list.len());
        for (part, path) in list {
            parts::check_against_groups(&part, &groups, &path)?;
            let h = &part.header;
            checksums.push(PartChecksum {
                file: path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
                shard: h.shard,
                trials: h.trial_range.clone(),
                sha256: part.sha256.clone(),
            });
            for (slot, r) in merged.iter_mut().zip(part.results) {
                match slot {
                    Some(acc) => acc.append(r).map_err(Error::from).context(path.display())?,
                    None => *slot = Some(r),
                }
            }
        }
        let results: Vec<_> = merged.into_iter().flatten().collect();
        let outcomes = runner::summarise(&exp, &groups, &results);
        merged_experiments.push(ExperimentRun {
            plots: first.plots.clone(),
            results: Vec::new(),
            outcomes,
            seed: first.seed,
            trials: first.trials,
            shard: None,
            threads: 0,
            registers: None,
            elapsed_s: 0.0,
            command: Vec::new(),
            parts: checksums,
            resumed: 0,
            shared: 0,
            written: Vec::new(),
            exp,
        });
    }
    Ok(merged_experiments)
}

/// `isac merge`: [`merge_parts`], then, when `out` is given, the outputs the unsharded run
/// would have written (with the parts' checksums in the sidecars) and `report.md` when an
/// experiment has tables for it.
pub fn merge(
    paths: &[PathBuf],
    out: Option<&Path>,
    command: &[String],
    observer: &dyn Observer,
) -> Result<Invocation> {
    let invocation = merge_into(paths, out, command, observer);
    observer.finish();
    invocation
}

/// [`merge`] but for the observer's [`Observer::finish`].
fn merge_into(
    paths: &[PathBuf],
    out: Option<&Path>,
    command: &[String],
    observer: &dyn Observer,
) -> Result<Invocation> {
    let started = Instant::now();
    let mut runs = merge_parts(paths)?;
    if let Some(out) = out {
        check_output_dir(out)?;
    }
    for run in &mut runs {
        run.elapsed_s = started.elapsed().as_secs_f64();
        run.command = command.to_vec();
        if let Some(out) = out {
            run.written = run.write_outputs(out)?;
            for w in &run.written {
                observer.message(&format!("  wrote {}", w.display()));
            }
        }
    }
    let report = runs.iter().any(|r| has_report(&r.exp)).then(|| report_text(&runs));
    let mut report_path = None;
    if let (Some(out), Some(text)) = (out, &report) {
        let path = out.join("report.md");
        write_atomic(&path, text.as_bytes())?;
        observer.message(&format!("  wrote {}", path.display()));
        report_path = Some(path);
    }
    Ok(Invocation { runs, report, report_path })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn job(src: &str) -> (Vec<Job>, Vec<Vec<runner::Group>>) {
        let exp = Experiment::parse(src, "test").expect("a valid experiment");
        let groups = vec![runner::groups(&exp)];
        (vec![Job { exp, plots: None }], groups)
    }

    #[test]
    fn a_run_too_large_for_the_memory_is_refused_naming_the_trials() {
        // two methods at one budget: 2 cells of 13 bytes a trial, doubled for growth: 52 bytes
        let (jobs, groups) = job(
            "[experiment]\nname = \"t\"\n[[method]]\npreset = \"proposed\"\n[[method]]\npreset = \"benchmark1\"",
        );
        assert_eq!(groups[0].iter().map(bytes_per_trial).sum::<u128>(), 26);
        let opts = RunOptions::default();
        let at = |trials: u64| move |_: &Experiment| 0..trials;
        // 1 MB holds 20 164 trials of it
        assert!(check_memory(&jobs, &groups, &[Storage::Exact], at(20_000), &opts, Some(1 << 20)).is_ok());
        let err =
            check_memory(&jobs, &groups, &[Storage::Exact], at(30_000), &opts, Some(1 << 20)).unwrap_err();
        assert_eq!(err.kind(), crate::Kind::InvalidParameter);
        let text = format!("{err:#}");
        assert!(
            text.contains("`trials` (--trials) = 30000") && text.contains("about 20164 trials"),
            "{text}"
        );
        // unknown memory: no check; and 10^12 trials overflow nothing
        assert!(check_memory(&jobs, &groups, &[Storage::Exact], at(u64::MAX), &opts, None).is_ok());
        assert!(
            check_memory(&jobs, &groups, &[Storage::Exact], at(u64::MAX), &opts, Some(u128::from(u64::MAX)))
                .is_err()
        );
    }
}
