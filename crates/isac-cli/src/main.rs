//! `isac`: reproduce the paper's figures, run experiment files, shard and merge them.
//!
//! Exit codes: 0 success, 2 bad input (arguments, configuration, reports), 1 internal error.

use isac_cli::execute::{BadInput, Job, RunOptions, bad_input, execute, merge};
use isac_cli::experiment::Experiment;
use isac_cli::{bench_select, localize, trace};

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// Cooperative RSS localization with ISAC-empowered in-X subnetworks: reproduce the paper,
/// run your own scenarios.
#[derive(Parser)]
#[command(name = "isac", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// The widest vector registers the inner loops may use (default: the widest this CPU has).
    /// Results do not depend on it; it exists to measure the difference.
    #[arg(long, global = true, default_value = "avx512", value_parser = registers_parser())]
    registers: isac::simd::Registers,
}

/// `--registers`: the names of [`isac::simd::Registers`], offered in the help and completions.
fn registers_parser() -> impl clap::builder::TypedValueParser<Value = isac::simd::Registers> {
    use clap::builder::{PossibleValuesParser, TypedValueParser};
    PossibleValuesParser::new(isac::simd::Registers::ALL.map(isac::simd::Registers::name))
        .try_map(|name| name.parse::<isac::simd::Registers>())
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
    /// Combine the part files of a sharded run into the outputs of an unsharded one.
    Merge {
        /// Part files written by `--shard I/N` runs (all N of them).
        #[arg(required = true)]
        parts: Vec<PathBuf>,
        /// Output directory.
        #[arg(long, default_value = "results")]
        out: PathBuf,
    },
    /// Localize a target from measured range or RSS reports (JSON or CSV): the WLS estimate,
    /// its error ellipse, the per-AP residuals and the next WGDOP-optimal subset.
    Localize {
        /// The reports (`.json`, or `.csv` with the header ap,x,y,range_m,rss_dbm,samples).
        reports: PathBuf,
        /// K of the next subset (default: the file's, else 3).
        #[arg(long)]
        k: Option<usize>,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Draw one trial: APs, target, chosen subsets, range annuli and the estimates.
    Trace {
        /// Master seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Trial index.
        #[arg(long, default_value_t = 0)]
        trial: u64,
        /// Experiment file whose scenario and methods to use (default: the paper's AWGN
        /// setting with J_max = 10 and the proposed method).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Sweep point of the experiment (index into its grid).
        #[arg(long, default_value_t = 0)]
        point: usize,
        /// Method label (default: the experiment's first method).
        #[arg(long)]
        method: Option<String>,
        /// Output directory.
        #[arg(long, default_value = "results")]
        out: PathBuf,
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
    /// Monte Carlo trials per point (default: the file's; 100000 for the paper's figures, 10000
    /// for `beyond`).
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
    /// Compute only shard I of N (0-based) of every point's trials and write a part file;
    /// `isac merge` combines the N parts.
    #[arg(long, value_name = "I/N", value_parser = parse_shard)]
    shard: Option<(u64, u64)>,
    /// Reuse the checkpoints an interrupted run left in the output directory.
    #[arg(long)]
    resume: bool,
    /// Testing aid: stop (as if interrupted) after computing this many point groups.
    #[arg(long, hide = true)]
    stop_after_groups: Option<usize>,
    /// Testing aid: end the process with SIGKILL after computing this many point groups.
    #[arg(long, hide = true)]
    kill_after_groups: Option<usize>,
}

impl RunArgs {
    /// The options of [`execute`].
    fn options(&self) -> RunOptions {
        RunOptions {
            trials: self.trials,
            seed: self.seed,
            threads: self.threads,
            out: self.out.clone(),
            shard: self.shard,
            resume: self.resume,
            stop_after_groups: self.stop_after_groups,
            kill_after_groups: self.kill_after_groups,
        }
    }
}

fn parse_shard(s: &str) -> std::result::Result<(u64, u64), String> {
    let (i, n) = s.split_once('/').ok_or_else(|| format!("`{s}`: expected I/N, e.g. 0/4"))?;
    let i: u64 = i.trim().parse().map_err(|_| format!("`{s}`: I is not a number"))?;
    let n: u64 = n.trim().parse().map_err(|_| format!("`{s}`: N is not a number"))?;
    if n == 0 || i >= n {
        return Err(format!("`{s}`: need 0 <= I < N"));
    }
    Ok((i, n))
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Target {
    /// Fig. 3: error vs. J_max under AWGN, the proposed method and the benchmarks.
    Fig3,
    /// Fig. 4a: error at convergence vs. M under Rayleigh and Rician fading.
    Fig4a,
    /// Fig. 4b: CDF of the iterations to convergence.
    Fig4b,
    /// Fig. 5a: throughput loss vs. T_L.
    Fig5a,
    /// Fig. 5b: error vs. T_L for K = 3, 4.
    Fig5b,
    /// Every figure of the paper (Figs. 3-5).
    All,
    /// Beyond the paper: ToA, pilot layouts and fusion in fading, multipath, angles of arrival
    /// and selection baselines (BEYOND.md).
    Beyond,
}

/// The shipped experiment files: one per figure of the paper, four for the study beyond it (one
/// source of truth).
const CONFIGS: [(&str, &str); 7] = [
    ("fig3", include_str!("../../../configs/fig3.toml")),
    ("fig4", include_str!("../../../configs/fig4.toml")),
    ("fig5", include_str!("../../../configs/fig5.toml")),
    ("beyond", include_str!("../../../configs/beyond.toml")),
    ("beyond_tdl", include_str!("../../../configs/beyond_tdl.toml")),
    ("beyond_aoa", include_str!("../../../configs/beyond_aoa.toml")),
    ("beyond_select", include_str!("../../../configs/beyond_select.toml")),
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
            Target::Beyond => {
                vec![("beyond", None), ("beyond_tdl", None), ("beyond_aoa", None), ("beyond_select", None)]
            }
        }
    }
}

fn exit_code(e: &anyhow::Error) -> i32 {
    let library_bad_input =
        e.chain().any(|c| c.downcast_ref::<isac::Error>().is_some_and(isac::Error::is_bad_input));
    if e.downcast_ref::<BadInput>().is_some() || library_bad_input { 2 } else { 1 }
}

fn main() {
    let cli = Cli::parse();
    isac::simd::set_register_limit(cli.registers);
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
            let jobs = target
                .jobs()
                .into_iter()
                .map(|(name, plot)| {
                    let source =
                        CONFIGS.iter().find(|(n, _)| *n == name).map(|(_, s)| *s).unwrap_or_default();
                    let exp =
                        Experiment::parse(source, &format!("configs/{name}.toml")).map_err(bad_input)?;
                    Ok(Job { exp, plots: plot.map(|p| vec![p.to_string()]) })
                })
                .collect::<Result<Vec<_>>>()?;
            execute(jobs, &run.options(), true)
        }
        Command::Run { file, run } => {
            let source = std::fs::read_to_string(&file)
                .with_context(|| format!("reading {}", file.display()))
                .map_err(bad_input)?;
            let exp = Experiment::parse(&source, &file.display().to_string()).map_err(bad_input)?;
            execute(vec![Job { exp, plots: None }], &run.options(), false)
        }
        Command::Merge { parts, out } => merge(&parts, &out),
        Command::Trace { seed, trial, config, point, method, out } => {
            let exp = match &config {
                Some(f) => {
                    let source = std::fs::read_to_string(f)
                        .with_context(|| format!("reading {}", f.display()))
                        .map_err(bad_input)?;
                    Experiment::parse(&source, &f.display().to_string()).map_err(bad_input)?
                }
                None => Experiment::parse(trace::DEFAULT_CONFIG, "the default trace configuration")?,
            };
            std::fs::create_dir_all(&out)
                .with_context(|| format!("creating {}", out.display()))
                .map_err(bad_input)?;
            for w in trace::trace(&exp, point, method.as_deref(), seed, trial, &out).map_err(bad_input)? {
                println!("  wrote {}", w.display());
            }
            Ok(())
        }
        Command::Localize { reports, k, json } => {
            let l = localize::localize(&reports, k).map_err(bad_input)?;
            if json {
                println!("{}", localize::to_json(&l)?);
            } else {
                print!("{}", localize::text(&l));
            }
            Ok(())
        }
        Command::BenchSelect { n, k, trials, seed, side } => {
            bench_select::run(n, k, trials, seed, side).map_err(bad_input)
        }
    }
}
