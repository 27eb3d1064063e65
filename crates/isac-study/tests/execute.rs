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
