//! `isac bench-select`: time the P1.1 solvers on your own N and K.

use isac::geometry::Point;
use isac::montecarlo::seeding::{Purpose, trial_rng};
use isac::selection::{BranchAndBound, Candidates, Exhaustive, Selection, Selector, binomial};
use isac_study::{Result, bail};
use rand::RngExt;
use std::time::Instant;

/// Subset evaluations the exhaustive baseline may spend in all (about 10 s).
const EXHAUSTIVE_BUDGET: f64 = 2e9;

/// Median and mean of per-call times, s.
fn stats(t: &[f64]) -> (f64, f64) {
    let s = isac::montecarlo::stats::Summary::of(t);
    (s.median, s.mean)
}

fn time(
    selector: &dyn Selector,
    cases: &[(Vec<Point>, Point)],
    k: usize,
) -> Result<(Vec<f64>, Vec<Selection>)> {
    let mut c = Candidates::default();
    let mut times = Vec::with_capacity(cases.len());
    let mut picks = Vec::with_capacity(cases.len());
    for (aps, q) in cases {
        let t = Instant::now();
        c.update(aps, *q);
        let s = selector.select(&c, k, 1e-12)?;
        times.push(t.elapsed().as_secs_f64());
        picks.push(s);
    }
    Ok((times, picks))
}

/// Times both selectors on `trials` random deployments of `n` APs in a `side` × `side` area.
pub fn run(n: usize, k: usize, trials: usize, seed: u64, side: f64) -> Result<()> {
    if k < 3 || k > n {
        bail!("invalid parameter `--k` = {k}: must lie in 3..={n} (= --n)");
    }
    if trials == 0 {
        bail!("invalid argument --trials 0: at least one trial is needed");
    }
    if !(side.is_finite() && side > 0.0) {
        bail!("invalid argument --side {side}: must be a finite number > 0");
    }
    let cases: Vec<(Vec<Point>, Point)> = (0..trials as u64)
        .map(|t| {
            let mut rng = trial_rng(seed, 0, t, Purpose::Deployment);
            let mut point = || Point::new(side * rng.random::<f64>(), side * rng.random::<f64>());
            ((0..n).map(|_| point()).collect(), point())
        })
        .collect();
    let subsets = binomial(n as u64, k as u64);
    println!("N = {n}, K = {k}: C(N, K) = {subsets:.4e} subsets, {trials} random deployments (seed {seed})");
    let (bb_times, bb_picks) = time(&BranchAndBound, &cases, k)?;
    let (bb_median, bb_mean) = stats(&bb_times);
    println!(
        "  branch-and-bound: median {:.3} us, mean {:.3} us per selection ({:.3e} subsets/s equivalent)",
        bb_median * 1e6,
        bb_mean * 1e6,
        subsets / bb_mean
    );
    let runs = ((EXHAUSTIVE_BUDGET / subsets).floor() as usize).min(trials);
    if runs == 0 {
        println!(
            "  exhaustive: skipped ({subsets:.3e} subsets per selection is beyond the {EXHAUSTIVE_BUDGET:.0e} budget)"
        );
        return Ok(());
    }
    let (ex_times, ex_picks) = time(&Exhaustive, &cases[..runs], k)?;
    let (ex_median, ex_mean) = stats(&ex_times);
    let same = ex_picks.iter().zip(&bb_picks).filter(|(a, b)| a == b).count();
    println!(
        "  exhaustive:       median {:.3} us, mean {:.3} us per selection ({:.3e} subsets/s) on {runs} deployments",
        ex_median * 1e6,
        ex_mean * 1e6,
        subsets / ex_mean
    );
    println!("  speed-up (median): {:.1}x; identical selections: {same} of {runs}", ex_median / bb_median);
    if same != runs {
        bail!(Kind::Internal, "the selectors disagree on {} deployments: please report this", runs - same);
    }
    Ok(())
}
