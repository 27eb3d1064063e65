//! The run of the study crate as a front end drives it: progress through an `Observer`, no
//! files without an output directory, cancellation, and the part-file checks on parts made in
//! memory.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

use isac_study::execute::{self, Job, Observer, RunOptions};
use isac_study::experiment::Experiment;
use isac_study::parts;
use isac_study::{Kind, studies};
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

const TINY: &str = "[experiment]\nname = \"tiny\"\ntrials = 40\nseed = 3\n\n[scenario]\ndeployment.n_aps = 12\n\n\
                    [[method]]\npreset = \"proposed\"\n\n[[sweep]]\nparameter = \"selection.k\"\nvalues = [3, 4]\n";

#[derive(Default)]
struct Recorder {
    total: AtomicU64,
    done: AtomicU64,
    lines: Mutex<Vec<String>>,
    finished: AtomicBool,
}

impl Observer for Recorder {
    fn start(&self, trials: u64) {
        self.total.store(trials, Ordering::Relaxed);
    }
    fn advance(&self, trials: u64) {
        self.done.fetch_add(trials, Ordering::Relaxed);
    }
    fn message(&self, line: &str) {
        self.lines.lock().unwrap().push(line.to_string());
    }
    fn finish(&self) {
        self.finished.store(true, Ordering::Relaxed);
    }
}

fn job() -> Job {
    Job { exp: Experiment::parse(TINY, "test").unwrap(), plots: None }
}

#[test]
fn without_an_output_directory_nothing_is_written_and_progress_adds_up() {
    let rec = Recorder::default();
    let opts = RunOptions { threads: Some(2), always_report: true, ..RunOptions::default() };
    let inv = execute::execute(vec![job()], &opts, &rec).unwrap();
    // two points (K = 3, 4) of different trajectories: two groups of 40 trials
    assert_eq!(rec.total.load(Ordering::Relaxed), 80);
    assert_eq!(rec.done.load(Ordering::Relaxed), 80);
    assert!(rec.finished.load(Ordering::Relaxed));
    assert!(inv.written().is_empty() && inv.report_path.is_none());
    let run = &inv.runs[0];
    assert!(run.results.is_empty(), "per-trial results are dropped unless kept");
    assert_eq!(run.outcomes.len(), 2);
    let csv = run.csv(None).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    assert!(inv.report.as_deref().is_some_and(|r| r.starts_with("# Results")));
    assert!(rec.lines.lock().unwrap()[0].starts_with("tiny: 2 points x 40 trials"));
    // the same numbers on one thread
    let one = RunOptions { threads: Some(1), ..RunOptions::default() };
    assert_eq!(
        execute::execute(vec![job()], &one, &execute::Silent).unwrap().runs[0].csv(None).unwrap(),
        csv
    );
}

#[test]
fn a_cancelled_run_ends_as_interrupted() {
    let cancel = Arc::new(AtomicBool::new(true));
    let opts = RunOptions { cancel: Some(cancel), ..RunOptions::default() };
    let e = execute::execute(vec![job()], &opts, &execute::Silent).unwrap_err();
    assert_eq!(e.kind(), Kind::Interrupted, "{e:#}");
    assert!(!e.is_bad_input());
}

#[test]
fn bad_options_name_the_argument() {
    for (opts, name) in [
        (RunOptions { trials: Some(0), ..RunOptions::default() }, "`trials`"),
        (RunOptions { threads: Some(0), ..RunOptions::default() }, "`threads`"),
        (RunOptions { shard: Some((2, 2)), ..RunOptions::default() }, "`shard`"),
    ] {
        let e = execute::execute(vec![job()], &opts, &execute::Silent).unwrap_err();
        assert_eq!(e.kind(), Kind::InvalidParameter);
        assert!(format!("{e:#}").contains(name), "{e:#}");
    }
    let e = studies::jobs("fig6").err().unwrap();
    assert!(e.is_bad_input() && format!("{e}").contains("fig6"), "{e}");
}

#[test]
fn parts_made_in_memory_are_checked_against_their_payload() {
    let dir = std::env::temp_dir().join(format!("isac-study-parts-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let opts = RunOptions { shard: Some((0, 2)), keep_results: true, ..RunOptions::default() };
    let inv = execute::execute(vec![job()], &opts, &execute::Silent).unwrap();
    let path = dir.join("tiny.part-0-of-2");
    inv.runs[0].write_part(&path).unwrap();
    let good = parts::read(&path).unwrap();
    good.check_payload().unwrap();
    assert_eq!(good.header.trial_range, 0..20);
    // each field a header can lie about
    let mut lie = good.clone();
    lie.header.shards = 1;
    assert!(format!("{:#}", lie.check_payload().unwrap_err()).contains("field `trial_range`"));
    let mut lie = good.clone();
    lie.header.trial_range = 0..40;
    lie.header.trials = 40;
    lie.header.shards = 1;
    let e = lie.check_payload().unwrap_err();
    assert_eq!(e.kind(), Kind::Incompatible);
    assert!(format!("{e:#}").contains("holds trials 0..20"), "{e:#}");
    let mut lie = good.clone();
    lie.header.shard = 2;
    assert!(format!("{:#}", lie.check_payload().unwrap_err()).contains("field `shard`"));
    let mut lie = good.clone();
    lie.header.groups = vec![1, 0];
    assert!(format!("{:#}", lie.check_payload().unwrap_err()).contains("field `groups`"));
    let mut lie = good.clone();
    lie.results[0].cells[0].errors.pop();
    assert!(format!("{:#}", lie.check_payload().unwrap_err()).contains("inconsistent"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn reach_goals_and_error_cdfs_come_from_the_points_own_numbers() {
    // two values of K on a small hall; goals on the median and on p90 with a shown metric, and
    // an error CDF plot
    let text = r#"
[experiment]
name = "goals"
trials = 300
seed = 2

[scenario]
deployment.n_aps = 12
deployment.area_width_m = 60.0
deployment.area_height_m = 60.0
channel.fading = "inf"
channel.inf_subscenario = "sh"
channel.inf_los = "los"

[[method]]
preset = "proposed"

[[sweep]]
parameter = "selection.k"
values = [4, 3]

[[plot]]
name = "cdf"
kind = "error_cdf"

[[reach]]
title = "Goals"
per = []
cheapest = ["selection.k"]
show = ["los_fraction"]
goals = [
  { label = "median below 1 km", below = { error_median = 1000.0 } },
  { label = "p90 below 1 nm", below = { error_p90 = 1e-9, error_median = 1000.0 } },
]
"#;
    let exp = Experiment::parse(text, "test").unwrap();
    let opts = RunOptions { threads: Some(2), always_report: true, ..RunOptions::default() };
    let inv = execute::execute(vec![Job { exp, plots: None }], &opts, &Recorder::default()).unwrap();
    let run = &inv.runs[0];
    let report = inv.report.as_deref().unwrap();
    // the cheapest K first (3, though the sweep lists 4 first); a goal nothing meets names the
    // best point instead
    let row = report.lines().find(|l| l.contains("K = 3: median")).unwrap_or_else(|| panic!("{report}"));
    assert!(row.contains("LOS fraction 1"), "{row}");
    assert!(
        row.contains("not reached in the range studied (best: median") && row.contains(", p90 "),
        "{row}"
    );
    // the CDF table: 100 levels per point, the quantiles non-decreasing, the median level's
    // neighbours bracketing the point's median
    let csv = run.csv(Some("cdf")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + 2 * 100, "{}", lines[0]);
    for (o, chunk) in run.outcomes.iter().zip(lines[1..].chunks(100)) {
        let errors: Vec<f64> = chunk.iter().map(|l| l.rsplit(',').next().unwrap().parse().unwrap()).collect();
        assert!(errors.windows(2).all(|w| w[0] <= w[1]));
        let median = o.cells[0].error.median;
        assert!(errors[49] <= median && median <= errors[50], "{} {median} {}", errors[49], errors[50]);
    }
    // a goal needs a known metric and a positive bound, and the table one kind of goal
    for bad in [
        "goals = [{ label = \"x\", below = { error_p95 = 1.0 } }]",
        "goals = [{ label = \"x\", below = { error_p90 = -1.0 } }]",
        "goals = [{ label = \"x\", below = {} }]",
        "threshold_m = 0.1\ngoals = [{ label = \"x\", below = { error_p90 = 1.0 } }]",
        "threshold_m = 0.1\nshow = [\"los_fractoin\"]",
        "",
    ] {
        let text = format!(
            "[experiment]\nname = \"g\"\n[[sweep]]\nparameter = \"selection.k\"\nvalues = [3]\n[[reach]]\ntitle = \"t\"\n\
             per = []\ncheapest = [\"selection.k\"]\n{bad}\n"
        );
        let e = Experiment::parse(&text, "test").unwrap_err().to_string();
        assert!(e.contains("reach \"t\""), "{bad}: {e}");
    }
}
