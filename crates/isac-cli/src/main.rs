//! `isac`: reproduce the paper's figures and run scenario files.
//!
//! Exit codes: 0 success, 2 bad input (arguments, configuration, reports), 1 internal error.

mod bench_select;
mod experiment;
mod output;
mod plot;
mod report;
mod runner;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};
use experiment::{Experiment, PlotEntry, PlotKind};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use output::{Provenance, write_atomic};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Cooperative RSS localization with ISAC-empowered in-X subnetworks: reproduce the paper,
/// run your own scenarios.
#[derive(Parser)]
#[command(name = "isac", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Reproduce a figure of the paper's Section IV (or all of them) with the shipped configs.
    Reproduce {
        /// Which figure.
        target: Target,
        #[command(flatten)]
        run: RunArgs,
    },
    /// Run an experiment file (TOML; see configs/ for examples).
    Run {
        /// The experiment file.
        file: PathBuf,
        #[command(flatten)]
        run: RunArgs,
    },
    /// Time the P1.1 selectors (branch-and-bound vs. exhaustive) on random deployments.
    BenchSelect {
        /// N, number of APs.
        #[arg(long, default_value_t = 40)]
        n: usize,
        /// K, subset size.
        #[arg(long, default_value_t = 3)]
        k: usize,
        /// Random deployments to time.
        #[arg(long, default_value_t = 1000)]
        trials: usize,
        /// Seed of the deployments.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Side of the square area, m.
        #[arg(long, default_value_t = 200.0)]
        side: f64,
    },
}

#[derive(clap::Args)]
struct RunArgs {
    /// Monte Carlo trials per point (default: the file's, 100000 for the paper's figures).
    #[arg(long)]
    trials: Option<u64>,
    /// Master seed (default: the file's).
    #[arg(long)]
    seed: Option<u64>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    /// Output directory.
    #[arg(long, default_value = "results")]
    out: PathBuf,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Target {
    Fig3,
    Fig4a,
    Fig4b,
    Fig5a,
    Fig5b,
    All,
}

/// The shipped experiment files: one per figure of the paper (one source of truth).
const CONFIGS: [(&str, &str); 3] = [
    ("fig3", include_str!("../../../configs/fig3.toml")),
    ("fig4", include_str!("../../../configs/fig4.toml")),
    ("fig5", include_str!("../../../configs/fig5.toml")),
];

impl Target {
    /// (config name, plots) to produce.
    fn jobs(self) -> Vec<(&'static str, Option<&'static str>)> {
        match self {
            Target::Fig3 => vec![("fig3", Some("fig3"))],
            Target::Fig4a => vec![("fig4", Some("fig4a"))],
            Target::Fig4b => vec![("fig4", Some("fig4b"))],
            Target::Fig5a => vec![("fig5", Some("fig5a"))],
            Target::Fig5b => vec![("fig5", Some("fig5b"))],
            Target::All => vec![("fig3", None), ("fig4", None), ("fig5", None)],
        }
    }
}

/// An error caused by the user's input (exit code 2).
#[derive(Debug)]
struct BadInput(anyhow::Error);

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:#}", self.0)
    }
}

impl std::error::Error for BadInput {}

fn bad_input(e: anyhow::Error) -> anyhow::Error {
    anyhow::Error::new(BadInput(e))
}

fn exit_code(e: &anyhow::Error) -> i32 {
    let library_bad_input =
        e.chain().any(|c| c.downcast_ref::<isac::Error>().is_some_and(isac::Error::is_bad_input));
    if e.downcast_ref::<BadInput>().is_some() || library_bad_input { 2 } else { 1 }
}

fn main() {
    let cli = Cli::parse();
    if let Err(e) = dispatch(cli) {
        eprintln!("error: {e}");
        for cause in e.chain().skip(1) {
            eprintln!("  caused by: {cause}");
        }
        std::process::exit(exit_code(&e));
    }
}

fn dispatch(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Reproduce { target, run } => {
            let jobs: Vec<(Experiment, Option<&str>)> = target
                .jobs()
                .into_iter()
                .map(|(name, plot)| {
                    let source =
                        CONFIGS.iter().find(|(n, _)| *n == name).map(|(_, s)| *s).unwrap_or_default();
                    Ok((Experiment::parse(source, &format!("configs/{name}.toml")).map_err(bad_input)?, plot))
                })
                .collect::<Result<_>>()?;
            execute(jobs, &run, true)
        }
        Command::BenchSelect { n, k, trials, seed, side } => bench_select::run(n, k, trials, seed, side).map_err(bad_input),
        Command::Run { file, run } => {
            let source = std::fs::read_to_string(&file)
                .with_context(|| format!("reading {}", file.display()))
                .map_err(bad_input)?;
            let exp = Experiment::parse(&source, &file.display().to_string()).map_err(bad_input)?;
            execute(vec![(exp, None)], &run, false)
        }
    }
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

fn execute(jobs: Vec<(Experiment, Option<&str>)>, args: &RunArgs, always_report: bool) -> Result<()> {
    if args.trials == Some(0) {
        return Err(bad_input(anyhow::anyhow!("invalid argument --trials 0: at least one trial is needed")));
    }
    if args.threads == Some(0) {
        return Err(bad_input(anyhow::anyhow!(
            "invalid argument --threads 0: at least one thread is needed"
        )));
    }
    let pool = rayon::ThreadPoolBuilder::new().num_threads(args.threads.unwrap_or(0)).build()?;
    let threads = pool.current_num_threads();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))
        .map_err(bad_input)?;
    let command: Vec<String> = std::env::args().collect();
    let total: u64 = jobs
        .iter()
        .map(|(e, _)| runner::work_units(e, args.trials.unwrap_or(e.file.experiment.trials)))
        .sum();
    let bar = progress_bar(total);
    let mut sections = Vec::new();
    let mut seeds = Vec::new();
    let mut trial_counts = Vec::new();
    for (exp, only) in &jobs {
        let trials = args.trials.unwrap_or(exp.file.experiment.trials);
        let seed = args.seed.unwrap_or(exp.file.experiment.seed);
        bar.set_message(exp.name().to_string());
        let started = Instant::now();
        let outcomes = pool.install(|| runner::run(exp, trials, seed, &|n| bar.inc(n)))?;
        let elapsed_s = started.elapsed().as_secs_f64();
        let prov = Provenance { exp, trials, seed, threads, elapsed_s, command: command.clone() };
        let plots: Vec<&PlotEntry> =
            exp.file.plots.iter().filter(|p| only.is_none_or(|o| o == p.name)).collect();
        if let (Some(o), true) = (only, plots.is_empty()) {
            bail!("experiment `{}` has no plot named `{o}`", exp.name());
        }
        let mut written = Vec::new();
        for plot in &plots {
            written.extend(write_plot(&args.out, &prov, plot, &outcomes)?);
        }
        if plots.is_empty() {
            let rows: Vec<_> = outcomes.iter().collect();
            let csv = args.out.join(format!("{}.csv", exp.name()));
            write_atomic(&csv, output::points_csv(exp, &rows).as_bytes())?;
            let json = args.out.join(format!("{}.json", exp.name()));
            write_atomic(&json, output::sidecar(&prov, exp.name(), None)?.as_bytes())?;
            written.extend([csv, json]);
        }
        bar.suspend(|| {
            println!("{}: {} points x {} trials in {:.1} s", exp.name(), exp.points.len(), trials, elapsed_s);
            for w in &written {
                println!("  wrote {}", w.display());
            }
        });
        seeds.push(seed.to_string());
        trial_counts.push(trials.to_string());
        sections.push((exp, outcomes, elapsed_s));
    }
    bar.finish_and_clear();
    let has_quotes = jobs.iter().any(|(e, _)| !e.file.paper.is_empty());
    if always_report || has_quotes {
        let secs: Vec<report::Section<'_>> = sections
            .iter()
            .map(|(exp, outcomes, t)| report::Section { exp, outcomes, elapsed_s: *t })
            .collect();
        let md =
            report::markdown(&secs, &unique(&trial_counts), &unique(&seeds), threads, &command.join(" "));
        let path = args.out.join("report.md");
        write_atomic(&path, md.as_bytes())?;
        println!("  wrote {}", path.display());
    }
    Ok(())
}

fn unique(values: &[String]) -> String {
    let mut v = values.to_vec();
    v.dedup();
    v.join("/")
}

fn write_plot(
    dir: &Path,
    prov: &Provenance<'_>,
    plot: &PlotEntry,
    outcomes: &[runner::PointOutcome],
) -> Result<Vec<PathBuf>> {
    let exp = prov.exp;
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
    plot::write(&fig, dir, &plot.name)?;
    Ok(vec![
        csv_path,
        json_path,
        dir.join(format!("{}.svg", plot.name)),
        dir.join(format!("{}.png", plot.name)),
    ])
}
