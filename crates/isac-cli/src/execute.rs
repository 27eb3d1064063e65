//! Running experiments: the groups of points through the Monte Carlo engine (shared across the
//! experiments of one invocation, checkpointed, resumable), their outputs (tables, sidecars,
//! plots, part files, `report.md`), and `merge` of the part files of a sharded run. The `isac`
//! binary parses its arguments into a [`RunOptions`] and calls [`execute`] or [`merge`].

use crate::experiment::{Experiment, PlotEntry, PlotKind};
use crate::output::{Provenance, write_atomic};
use crate::{output, parts, plot, report, runner};
use anyhow::{Context, Result, anyhow, bail};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How to run the experiments of one invocation.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RunOptions {
    /// Monte Carlo trials per point (default: each experiment's).
    pub trials: Option<u64>,
    /// Master seed (default: each experiment's).
    pub seed: Option<u64>,
    /// Worker threads (default: all cores). Results do not depend on it.
    pub threads: Option<usize>,
    /// Output directory.
    pub out: PathBuf,
    /// Compute only shard I of N (0-based) of every point's trials and write a part file.
    pub shard: Option<(u64, u64)>,
    /// Reuse the checkpoints an interrupted run left in the output directory.
    pub resume: bool,
    /// Testing aid: stop (as if interrupted) after computing this many point groups.
    pub stop_after_groups: Option<usize>,
    /// Testing aid: the process kills itself with SIGKILL after computing (and checkpointing)
    /// this many point groups, as a crash or an evicted cluster job would end it.
    pub kill_after_groups: Option<usize>,
}

/// An error caused by the user's input (exit code 2).
#[derive(Debug)]
pub struct BadInput(pub anyhow::Error);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:#}", self.0)
    }
}

impl std::error::Error for BadInput {}

/// Marks `e` as caused by the user's input (the command exits with 2).
pub fn bad_input(e: anyhow::Error) -> anyhow::Error {
    anyhow::Error::new(BadInput(e))
}

/// One experiment to run, and which of its plots to produce (all when `None`).
pub struct Job {
    /// The experiment.
    pub exp: Experiment,
    /// Its plots to produce (all when `None`).
    pub plots: Option<Vec<String>>,
}

fn progress_bar(total: u64) -> ProgressBar {
    let target = if std::io::stderr().is_terminal() {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    };
    let bar = ProgressBar::with_draw_target(Some(total), target);
    if let Ok(style) =
        ProgressStyle::with_template("{msg:8} [{elapsed_precise}] {wide_bar} {pos}/{len} trials (eta {eta})")
    {
        bar.set_style(style);
    }
    bar
}

fn checkpoint_path(dir: &Path, header: &parts::Header, group: usize) -> PathBuf {
    dir.join(".isac-checkpoints").join(format!(
        "{}-{}-seed{}-trials{}-shard{}of{}-group{group}.part",
        header.experiment, header.config_hash, header.seed, header.trials, header.shard, header.shards
    ))
}

/// Loads a checkpoint if it exists, passes verification and belongs to exactly this run and
/// group. A checkpoint that fails verification (truncated, corrupt, another format version)
/// is not trusted: the user is told, and the group is computed again.
fn load_checkpoint(
    path: &Path,
    header: &parts::Header,
    group: usize,
    bar: &ProgressBar,
) -> Option<isac::montecarlo::PointResult> {
    if !path.exists() {
        return None;
    }
    let mut part = match parts::read(path) {
        Ok(part) => part,
        Err(e) => {
            bar.suspend(|| eprintln!("warning: checkpoint not used, group {group} is computed again: {e:#}"));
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
        exp.file
            .plots
            .iter()
            .filter(|p| job.plots.as_ref().is_none_or(|only| only.contains(&p.name)))
            .map(|p| p.name.clone())
            .collect()
    };
    stems.iter().flat_map(|s| ["csv", "json", "svg", "png"].map(|e| format!("{s}.{e}"))).collect()
}

/// Checks, before any work, that the outputs can be written: the output directory exists (or
/// is created) and takes a new file, and no output or checkpoint path is taken by something
/// that is not a file. So a run that cannot write its results fails at once and leaves
/// nothing behind.
fn preflight(jobs: &[Job], args: &RunOptions) -> Result<()> {
    let out = &args.out;
    check_output_dir(out)?;
    let mut names: Vec<String> = jobs.iter().flat_map(|j| output_names(j, args.shard)).collect();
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
fn check_output_dir(out: &Path) -> Result<()> {
    if out.exists() && !out.is_dir() {
        bail!("--out {}: a file is in the way (the output directory must be a directory)", out.display());
    }
    std::fs::create_dir_all(out)
        .with_context(|| format!("--out {}: cannot create the output directory", out.display()))?;
    let probe = out.join(format!(".isac-probe-{}", std::process::id()));
    std::fs::write(&probe, b"")
        .with_context(|| format!("--out {}: the output directory cannot be written", out.display()))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Runs `jobs` (the experiments of one invocation) as `args` says: every group of points
/// computed (or shared with an earlier experiment's, or resumed from a checkpoint), then each
/// experiment's tables, sidecars and plots, or its part file when sharded, and `report.md`
/// when `always_report` or an experiment has tables for it.
pub fn execute(jobs: Vec<Job>, args: &RunOptions, always_report: bool) -> Result<()> {
    if args.trials == Some(0) {
        return Err(bad_input(anyhow!("invalid argument --trials 0: at least one trial is needed")));
    }
    if args.threads == Some(0) {
        return Err(bad_input(anyhow!("invalid argument --threads 0: at least one thread is needed")));
    }
    for job in &jobs {
        for w in job.exp.warnings() {
            eprintln!("warning: {}: {w}", job.exp.name());
        }
    }
    let pool = rayon::ThreadPoolBuilder::new().num_threads(args.threads.unwrap_or(0)).build()?;
    let threads = pool.current_num_threads();
    preflight(&jobs, args).map_err(bad_input)?;
    let command: Vec<String> = std::env::args().collect();
    let shard = args.shard.unwrap_or((0, 1));
    let trials_of = |e: &Experiment| args.trials.unwrap_or(e.file.experiment.trials);
    let all_groups: Vec<Vec<runner::Group>> = jobs.iter().map(|j| runner::groups(&j.exp)).collect();
    let total: u64 = jobs
        .iter()
        .zip(&all_groups)
        .map(|(j, g)| {
            let range = parts::shard_range(trials_of(&j.exp), shard.0, shard.1);
            g.len() as u64 * (range.end - range.start)
        })
        .sum();
    let bar = progress_bar(total);
    let mut sections = Vec::new();
    let mut computed_groups = 0usize;
    let seed_of = |e: &Experiment| args.seed.unwrap_or(e.file.experiment.seed);
    let plan: Vec<_> = jobs
        .iter()
        .zip(&all_groups)
        .map(|(j, g)| {
            (g.as_slice(), seed_of(&j.exp), parts::shard_range(trials_of(&j.exp), shard.0, shard.1))
        })
        .collect();
    let mut sharing = runner::Sharing::plan(&plan);
    for (e, (job, groups)) in jobs.iter().zip(&all_groups).enumerate() {
        let exp = &job.exp;
        let trials = trials_of(exp);
        let seed = seed_of(exp);
        let mut header = parts::Header::new(exp, job.plots.clone(), seed, trials, shard);
        bar.set_message(exp.name().to_string());
        let started = Instant::now();
        let mut run = GroupRun { sharing: &mut sharing, experiment: e, args, pool: &pool, bar: &bar };
        let (results, resumed, shared) = compute_groups(groups, &header, &mut run, &mut computed_groups)
            .inspect_err(|_| bar.finish_and_clear())?;
        let elapsed_s = started.elapsed().as_secs_f64();
        let mut written = Vec::new();
        if args.shard.is_some() {
            header.groups = (0..groups.len()).collect();
            let path = args.out.join(format!("{}.part-{}-of-{}", exp.name(), shard.0, shard.1));
            parts::write(&path, &header, &results)?;
            written.push(path);
        } else {
            let outcomes = runner::summarise(exp, groups, &results);
            let registers = Some(isac::simd::registers());
            let prov = Provenance {
                exp,
                trials,
                seed,
                threads,
                registers,
                elapsed_s,
                command: command.clone(),
                parts: Vec::new(),
            };
            written = produce(&args.out, &prov, job.plots.as_deref(), &outcomes)?;
            sections.push(report::Section { exp, outcomes, elapsed_s, seed, trials });
        }
        for k in 0..groups.len() {
            let _ = std::fs::remove_file(checkpoint_path(&args.out, &header, k));
        }
        bar.suspend(|| {
            let resumed = if resumed > 0 {
                format!(" ({resumed} of {} groups from checkpoints)", groups.len())
            } else {
                String::new()
            };
            let shared = if shared > 0 {
                format!(" ({shared} of {} groups computed with an earlier experiment's)", groups.len())
            } else {
                String::new()
            };
            let range = &header.trial_range;
            let what = if args.shard.is_some() {
                format!("trials {}..{} of {trials}", range.start, range.end)
            } else {
                format!("{trials} trials")
            };
            println!(
                "{}: {} points x {what} in {elapsed_s:.1} s{resumed}{shared}",
                exp.name(),
                exp.points.len()
            );
            for w in &written {
                println!("  wrote {}", w.display());
            }
        });
    }
    bar.finish_and_clear();
    let _ = std::fs::remove_dir(args.out.join(".isac-checkpoints"));
    if args.shard.is_none() && (always_report || jobs.iter().any(|j| has_report(&j.exp))) {
        write_report(&args.out, &sections, threads, &command)?;
    }
    Ok(())
}

/// What computing the groups of one experiment needs.
struct GroupRun<'a> {
    sharing: &'a mut runner::Sharing,
    experiment: usize,
    args: &'a RunOptions,
    pool: &'a rayon::ThreadPool,
    bar: &'a ProgressBar,
}

/// Every group of one experiment: loaded from its checkpoint when resuming and it has one,
/// else computed, or taken from an earlier experiment's computation (and checkpointed).
/// Returns the results, how many were resumed and how many shared.
fn compute_groups(
    groups: &[runner::Group],
    header: &parts::Header,
    run: &mut GroupRun<'_>,
    computed: &mut usize,
) -> Result<(Vec<isac::montecarlo::PointResult>, usize, usize)> {
    let mut results = Vec::with_capacity(groups.len());
    let (mut resumed, mut shared) = (0, 0);
    let (args, bar) = (run.args, run.bar);
    for (k, group) in groups.iter().enumerate() {
        let ckpt = checkpoint_path(&args.out, header, k);
        if let Some(r) = args.resume.then(|| load_checkpoint(&ckpt, header, k, bar)).flatten() {
            bar.inc(r.trials.end - r.trials.start);
            results.push(r);
            resumed += 1;
            continue;
        }
        let range = header.trial_range.clone();
        let pool = run.pool;
        let (r, was_shared) = run.sharing.results((run.experiment, k), group, |spec| {
            pool.install(|| runner::compute(spec, group.stream, range.clone(), header.seed, &|n| bar.inc(n)))
        })?;
        parts::write(&ckpt, &parts::Header { groups: vec![k], ..header.clone() }, std::slice::from_ref(&r))?;
        results.push(r);
        if was_shared {
            bar.inc(range.end - range.start);
            shared += 1;
            continue;
        }
        *computed += 1;
        if args.kill_after_groups == Some(*computed) {
            kill_self();
        }
        if args.stop_after_groups == Some(*computed) {
            bail!(
                "stopped after computing {computed} point group(s) (--stop-after-groups); rerun with --resume"
            );
        }
    }
    Ok((results, resumed, shared))
}

/// Whether an experiment has tables for `report.md` (paper quotes, reach or compare entries).
fn has_report(exp: &Experiment) -> bool {
    let f = &exp.file;
    !(f.paper.is_empty() && f.reach.is_empty() && f.compare.is_empty())
}

fn write_report(
    out: &Path,
    sections: &[report::Section<'_>],
    threads: usize,
    command: &[String],
) -> Result<()> {
    let path = out.join("report.md");
    write_atomic(&path, report::markdown(sections, threads, &command.join(" ")).as_bytes())?;
    println!("  wrote {}", path.display());
    Ok(())
}

/// Writes every output of one experiment: per-plot CSV/JSON/SVG/PNG, or, for an experiment
/// without plots, its table, sidecar and one plot per metric.
fn produce(
    dir: &Path,
    prov: &Provenance<'_>,
    only: Option<&[String]>,
    outcomes: &[runner::PointOutcome],
) -> Result<Vec<PathBuf>> {
    let exp = prov.exp;
    let mut written = Vec::new();
    if exp.file.plots.is_empty() {
        let rows: Vec<_> = outcomes.iter().collect();
        let csv = dir.join(format!("{}.csv", exp.name()));
        write_atomic(&csv, output::points_csv(exp, &rows).as_bytes())?;
        let json = dir.join(format!("{}.json", exp.name()));
        write_atomic(&json, output::sidecar(prov, exp.name(), None)?.as_bytes())?;
        written.extend([csv, json]);
        for plot in plot::default_plots(exp, outcomes) {
            let fig = plot::figure(exp, &plot, outcomes).map_err(bad_input)?;
            written.extend(plot::write(&fig, dir, &plot.name)?);
        }
        return Ok(written);
    }
    let plots: Vec<&PlotEntry> =
        exp.file.plots.iter().filter(|p| only.is_none_or(|o| o.contains(&p.name))).collect();
    if let Some(o) = only.filter(|o| o.len() != plots.len()) {
        bail!("experiment `{}` lacks some of the plots {o:?}", exp.name());
    }
    for plot in plots {
        let shown = plot::selected(plot, outcomes);
        let csv = match plot.kind {
            PlotKind::Line => output::points_csv(exp, &shown),
            PlotKind::IterationsCdf => output::iterations_csv(exp, &shown),
        };
        let fig = plot::figure(exp, plot, outcomes).map_err(bad_input)?;
        let csv_path = dir.join(format!("{}.csv", plot.name));
        write_atomic(&csv_path, csv.as_bytes())?;
        let json_path = dir.join(format!("{}.json", plot.name));
        write_atomic(&json_path, output::sidecar(prov, &plot.name, Some(plot))?.as_bytes())?;
        written.extend([csv_path, json_path]);
        written.extend(plot::write(&fig, dir, &plot.name)?);
    }
    Ok(written)
}

/// The merged results of one experiment's parts.
pub struct Merged {
    /// The experiment, rebuilt from the parts' source text.
    pub exp: Experiment,
    /// Its per-point summaries, as the unsharded run computes them.
    pub outcomes: Vec<runner::PointOutcome>,
    /// The header of its first part (seed, trials, plots).
    pub header: parts::Header,
    /// The parts it came from, verified, with their checksums.
    pub parts: Vec<output::PartChecksum>,
}

/// Verifies every part (format version, length, checksum), checks that they belong together
/// and cover every shard once, and merges them, experiment by experiment (in the order of
/// their first part).
pub fn merge_parts(paths: &[PathBuf]) -> Result<Vec<Merged>> {
    let mut by_experiment: Vec<(parts::Header, Vec<(parts::Part, &PathBuf)>)> = Vec::new();
    // read and verify the parts in parallel (the checksums are most of the reading's work)
    let read: Vec<Result<parts::Part>> = {
        use rayon::prelude::*;
        paths.par_iter().map(|p| parts::read(p)).collect()
    };
    for (p, part) in paths.iter().zip(read) {
        let part = part.map_err(bad_input)?;
        match by_experiment.iter_mut().find(|(first, _)| first.experiment == part.header.experiment) {
            Some((first, list)) => {
                first.compatible(&part.header).map_err(|e| {
                    bad_input(anyhow!("{} does not belong with the other parts: {e}", p.display()))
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
            return Err(bad_input(anyhow!(
                "experiment `{}`: need each of the {} shards exactly once, got shards {shards:?}",
                first.experiment,
                first.shards
            )));
        }
        let exp = Experiment::parse(&first.source, &format!("the parts of `{}`", first.experiment))
            .map_err(bad_input)?;
        if parts::config_hash(&exp) != first.config_hash {
            return Err(bad_input(anyhow!(
                "the parts of `{}` were written by a different isac version",
                first.experiment
            )));
        }
        let groups = runner::groups(&exp);
        let mut merged: Vec<Option<isac::montecarlo::PointResult>> = vec![None; groups.len()];
        let mut checksums = Vec::with_capacity(list.len());
        for (part, path) in list {
            let h = &part.header;
            if h.groups != (0..groups.len()).collect::<Vec<_>>() {
                return Err(bad_input(anyhow!("shard {} of `{}` is incomplete", h.shard, h.experiment)));
            }
            checksums.push(output::PartChecksum {
                file: path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
                shard: h.shard,
                trials: h.trial_range.clone(),
                sha256: part.sha256.clone(),
            });
            for (slot, r) in merged.iter_mut().zip(part.results) {
                match slot {
                    Some(acc) => acc.append(r).map_err(|e| bad_input(e.into()))?,
                    None => *slot = Some(r),
                }
            }
        }
        let results: Vec<_> = merged.into_iter().flatten().collect();
        let outcomes = runner::summarise(&exp, &groups, &results);
        merged_experiments.push(Merged { exp, outcomes, header: first, parts: checksums });
    }
    Ok(merged_experiments)
}

/// `isac merge`: [`merge_parts`], then the outputs the unsharded run would have written, with
/// the parts' checksums in the sidecars.
pub fn merge(paths: &[PathBuf], out: &Path) -> Result<()> {
    let started = Instant::now();
    let merged = merge_parts(paths)?;
    check_output_dir(out).map_err(bad_input)?;
    let command: Vec<String> = std::env::args().collect();
    let mut sections = Vec::with_capacity(merged.len());
    for m in &merged {
        let elapsed_s = started.elapsed().as_secs_f64();
        let prov = Provenance {
            exp: &m.exp,
            trials: m.header.trials,
            seed: m.header.seed,
            threads: 0,
            registers: None,
            elapsed_s,
            command: command.clone(),
            parts: m.parts.clone(),
        };
        for w in produce(out, &prov, m.header.plots.as_deref(), &m.outcomes)? {
            println!("  wrote {}", w.display());
        }
        let (seed, trials) = (m.header.seed, m.header.trials);
        sections.push(report::Section { exp: &m.exp, outcomes: m.outcomes.clone(), elapsed_s, seed, trials });
    }
    if sections.iter().any(|s| has_report(s.exp)) {
        write_report(out, &sections, 0, &command)?;
    }
    Ok(())
}
