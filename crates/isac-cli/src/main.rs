//! `isac`: reproduce the paper's figures, run experiment files, shard and merge them.
//!
//! Exit codes: 0 success, 2 bad input (arguments, configuration, reports), 1 internal error.

//! The binary is argument parsing, the progress bar and printing: every check, table and
//! target it uses is `isac-study`'s, shared with the Python package.

use isac_cli::bench_select;
use isac_study::execute::{self, Job, RunOptions};
use isac_study::experiment::Experiment;
use isac_study::{Context, Result, localize, studies, trace, track};

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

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
        /// Which figure or study.
        #[arg(value_parser = target_parser())]
        target: String,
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
    /// The APs' sensing on CSI from a NumPy .npz archive (docs/csi.md): the reports each AP
    /// would send, as the JSON input of `isac localize`.
    Sense {
        /// The archive: `csi` (complex, reports × antennas × subcarriers × symbols), `ap`, and
        /// optionally `rbs`, `noise_w`, `axis_rad`, `aps`.
        file: PathBuf,
        /// A TOML file of scenario overrides (as an experiment's `[scenario]`): the link budget,
        /// the pilots, the ranging and the estimators the APs use.
        #[arg(long, value_name = "FILE")]
        scenario: Option<PathBuf>,
        /// Every field of every report instead of `isac localize`'s input.
        #[arg(long)]
        full: bool,
    },
    /// Localize a target from measured range or RSS reports (JSON or CSV): the WLS estimate,
    /// its error ellipse, the per-AP residuals and the next WGDOP-optimal subset.
    Localize {
        /// The reports (`.json`, or `.csv` with the header ap,x,y,range_m,rss_dbm,samples).
        reports: PathBuf,
        /// K of the next subset (default: the file's, else 3).
        #[arg(long)]
        k: Option<usize>,
        /// The hall's floor plan (CSV rows x_min,y_min,x_max,y_max,height in m; docs/hall.md):
        /// reports of APs predicted blocked at the estimate are set aside.
        #[arg(long, value_name = "FILE")]
        hall_plan: Option<PathBuf>,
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
    /// Draw one track of an experiment (docs/tracking.md): the true path, the estimates, the
    /// APs and the subsets chosen along the way, the error over time; with its per-epoch CSV.
    Track {
        /// Experiment file (a track: track.epochs > 1, a target.motion or a tracker).
        file: PathBuf,
        /// Master seed (default: the file's).
        #[arg(long)]
        seed: Option<u64>,
        /// Track (trial) index.
        #[arg(long, default_value_t = 0)]
        trial: u64,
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
    /// The options of [`execute::execute`].
    fn options(&self, always_report: bool) -> RunOptions {
        RunOptions {
            trials: self.trials,
            seed: self.seed,
            threads: self.threads,
            out: Some(self.out.clone()),
            shard: self.shard,
            resume: self.resume,
            always_report,
            keep_results: false,
            command: std::env::args().collect(),
            cancel: None,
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

/// `reproduce`'s targets, from the one table of [`studies::TARGETS`] (the help lists each with
/// its line).
fn target_parser() -> clap::builder::PossibleValuesParser {
    clap::builder::PossibleValuesParser::new(
        studies::TARGETS.iter().map(|t| clap::builder::PossibleValue::new(t.name).help(t.about)),
    )
}

/// The progress bar (drawn only on a terminal) and the printing of a run.
struct Bar(ProgressBar);

impl Bar {
    fn new() -> Bar {
        let target = if std::io::stderr().is_terminal() {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        };
        let bar = ProgressBar::with_draw_target(None, target);
        if let Ok(style) = ProgressStyle::with_template(
            "{msg:8} [{elapsed_precise}] {wide_bar} {pos}/{len} trials (eta {eta})",
        ) {
            bar.set_style(style);
        }
        Bar(bar)
    }
}

impl execute::Observer for Bar {
    fn start(&self, trials: u64) {
        self.0.set_length(trials);
    }
    fn experiment(&self, name: &str) {
        self.0.set_message(name.to_string());
    }
    fn advance(&self, trials: u64) {
        self.0.inc(trials);
    }
    fn message(&self, line: &str) {
        self.0.suspend(|| println!("{line}"));
    }
    fn warning(&self, text: &str) {
        self.0.suspend(|| eprintln!("warning: {text}"));
    }
    fn finish(&self) {
        self.0.finish_and_clear();
    }
}

/// Reads and parses an experiment file (bad input when it cannot be read).
fn read_experiment(file: &Path) -> Result<Experiment> {
    let source =
        std::fs::read_to_string(file).with_context(|| format!("reading {}", file.display())).bad_input()?;
    Experiment::parse(&source, &file.display().to_string())
}

/// 2 for bad input, 1 for anything else.
fn exit_code(e: &isac_study::Error) -> i32 {
    if e.is_bad_input() { 2 } else { 1 }
}

fn main() {
    let cli = Cli::parse();
    isac::simd::set_register_limit(cli.registers);
    if let Err(e) = dispatch(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(exit_code(&e));
    }
}

fn dispatch(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Reproduce { target, run } => {
            execute::execute(studies::jobs(&target)?, &run.options(true), &Bar::new()).map(drop)
        }
        Command::Run { file, run } => {
            let jobs = vec![Job { exp: read_experiment(&file)?, plots: None }];
            execute::execute(jobs, &run.options(false), &Bar::new()).map(drop)
        }
        Command::Merge { parts, out } => {
            let command: Vec<String> = std::env::args().collect();
            execute::merge(&parts, Some(&out), &command, &Bar::new()).map(drop)
        }
        Command::Trace { seed, trial, config, point, method, out } => {
            let exp = match &config {
                Some(f) => read_experiment(f)?,
                None => Experiment::parse(trace::DEFAULT_CONFIG, "the default trace configuration")
                    .map_err(|e| e.with_kind(isac_study::Kind::Internal))?,
            };
            std::fs::create_dir_all(&out)
                .with_context(|| format!("creating {}", out.display()))
                .bad_input()?;
            for w in trace::trace(&exp, point, method.as_deref(), seed, trial, &out).bad_input()? {
                println!("  wrote {}", w.display());
            }
            Ok(())
        }
        Command::Track { file, seed, trial, point, method, out } => {
            let exp = read_experiment(&file)?;
            let seed = seed.unwrap_or(exp.file.experiment.seed);
            std::fs::create_dir_all(&out)
                .with_context(|| format!("creating {}", out.display()))
                .bad_input()?;
            for w in track::track(&exp, point, method.as_deref(), seed, trial, &out).bad_input()? {
                println!("  wrote {}", w.display());
            }
            Ok(())
        }
        Command::Sense { file, scenario, full } => {
            println!("{}", isac_study::sense::run(&file, scenario.as_deref(), full).bad_input()?);
            Ok(())
        }
        Command::Localize { reports, k, hall_plan, json } => {
            let l = localize::localize(&reports, k, hall_plan.as_deref()).bad_input()?;
            if json {
                println!("{}", localize::to_json(&l)?);
            } else {
                print!("{}", localize::text(&l));
            }
            Ok(())
        }
        Command::BenchSelect { n, k, trials, seed, side } => {
            bench_select::run(n, k, trials, seed, side).bad_input()
        }
    }
}
