//! Streaming statistics (`Storage::Streaming`): the same summaries whatever the thread count and
//! the split of the trials, bit for bit; the counts, histograms and means of the exact run; and
//! every quantile within the sketch's stated bound of the exact one, on a heavy-tailed point.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

mod common;

use isac::edge_server::Method;
use isac::montecarlo::stats::{Stream, Summary, quantile_ci_ranks};
use isac::montecarlo::{CellSummary, PointResult, PointSpec, RunConfig, Storage, run_point};
use isac::params::FadingKind;
use isac::scenario::Scenario;

const ALPHA: f64 = 1e-3;

fn streaming() -> Storage {
    Storage::Streaming { relative_accuracy: ALPHA }
}

fn run(spec: &PointSpec, trials: std::ops::Range<u64>, storage: Storage) -> PointResult {
    run_point(spec, &RunConfig { seed: 9, stream: 0, trials, storage }, &|_| {}).unwrap()
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(f)
}

fn spec() -> PointSpec {
    common::rician_fig3_point()
}

/// Every number of the summaries, as bits.
fn bits(summaries: &[CellSummary], sum_rate: Option<Summary>) -> String {
    format!("{:?}", (summaries.iter().map(|c| format!("{c:?}")).collect::<Vec<_>>(), sum_rate))
}

#[test]
fn threads_and_shards_give_bit_identical_streaming_summaries() {
    let spec = spec();
    let trials = 0..1300;
    let one = in_pool(1, || run(&spec, trials.clone(), streaming()));
    let two = in_pool(2, || run(&spec, trials.clone(), streaming()));
    let reference = bits(&one.summaries(&spec), one.sum_rate_summary());
    assert_eq!(reference, bits(&two.summaries(&spec), two.sum_rate_summary()));
    assert!(one.check_consistent().is_ok() && one.cells.iter().all(|c| c.errors.is_empty()));
    // shards cut anywhere (not on the engine's work units), merged in order
    for cuts in [vec![700], vec![1, 64, 333, 1299], vec![129, 130, 1000]] {
        let mut at = vec![0];
        at.extend(&cuts);
        at.push(trials.end);
        let mut parts = at.windows(2).map(|w| in_pool(2, || run(&spec, w[0]..w[1], streaming())));
        let mut merged = parts.next().unwrap();
        for p in parts {
            merged.append(p).unwrap();
        }
        assert!(merged.check_consistent().is_ok());
        assert_eq!(reference, bits(&merged.summaries(&spec), merged.sum_rate_summary()), "cuts {cuts:?}");
    }
    // exact and streaming parts do not mix
    let mut exact = run(&spec, 0..10, Storage::Exact);
    assert!(exact.append(run(&spec, 10..20, streaming())).is_err());
}

/// Streaming results that claim what they do not hold (as a re-signed part file could) are
/// refused by the consistency check that every part and checkpoint passes before it is used.
#[test]
fn inconsistent_streaming_results_are_refused() {
    let spec = spec();
    let good = run(&spec, 0..200, streaming());
    assert!(good.check_consistent().is_ok());
    let tamper = |f: &dyn Fn(&mut PointResult)| {
        let mut r = good.clone();
        f(&mut r);
        r.check_consistent().unwrap_err().to_string()
    };
    let stream = |r: &mut PointResult| r.cells[1].stream.clone().unwrap();
    for e in [
        tamper(&|r| r.trials = 0..201),
        tamper(&|r| r.cells[1].stream.as_mut().unwrap().cycled = 201),
        tamper(&|r| r.cells[1].stream.as_mut().unwrap().iterations[1] += 1),
        tamper(&|r| r.cells[1].stream.as_mut().unwrap().converged_at.push(3)),
        tamper(&|r| {
            let mut s = stream(r);
            s.error.sketch.add(1.0);
            r.cells[1].stream = Some(s);
        }),
        tamper(&|r| r.cells[2].stream = None),
        tamper(&|r| r.cells[0].errors.push(1.0)),
        tamper(&|r| {
            let mut s = r.sum_rate_stream.clone().unwrap();
            s.sketch.add(2.0);
            r.sum_rate_stream = Some(s);
        }),
    ] {
        assert!(e.contains("cannot merge results"), "{e}");
    }
}

#[test]
fn streaming_counts_and_means_are_the_exact_runs_and_quantiles_within_the_bound() {
    let spec = spec();
    let exact = run(&spec, 0..3000, Storage::Exact);
    let stream = run(&spec, 0..3000, streaming());
    let (e, s) = (exact.summaries(&spec), stream.summaries(&spec));
    for (a, b) in e.iter().zip(&s) {
        let at = format!("{} J_max {}", a.method, a.j_max);
        // exact: counts, histograms, fractions, mean iterations, the reserved loss, events
        assert_eq!(
            (
                a.error.n,
                &a.iterations,
                a.converged_fraction,
                a.cycled_fraction,
                a.iterations_mean,
                a.loss_reserved
            ),
            (
                b.error.n,
                &b.iterations,
                b.converged_fraction,
                b.cycled_fraction,
                b.iterations_mean,
                b.loss_reserved
            ),
            "{at}"
        );
        assert_eq!(a.counts, b.counts, "{at}");
        assert_eq!((a.error.min, a.error.max), (b.error.min, b.error.max), "{at}");
        // to rounding: the moments and the released loss
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * x.abs().max(1e-300);
        for (x, y) in [
            (a.error.mean, b.error.mean),
            (a.error.std, b.error.std),
            (a.error.ci90_lo, b.error.ci90_lo),
            (a.loss_released_mean, b.loss_released_mean),
            (a.peb_mean, b.peb_mean),
        ] {
            assert!(close(x, y), "{at}: {x} against {y}");
        }
        // within the sketch's bound: every percentile, CI end and CDF entry
        let within = |x: f64, y: f64| (x - y).abs() <= ALPHA * (1.0 + 1e-12) * x;
        let (p, q) = (&a.error, &b.error);
        for (x, y) in [
            (p.median, q.median),
            (p.median_ci90_lo, q.median_ci90_lo),
            (p.median_ci90_hi, q.median_ci90_hi),
            (p.p67, q.p67),
            (p.p80, q.p80),
            (p.p90, q.p90),
            (p.p99, q.p99),
            (p.p90_ci90.0, q.p90_ci90.0),
            (p.p90_ci90.1, q.p90_ci90.1),
        ] {
            assert!(within(x, y), "{at}: {x} against {y}");
        }
        for (x, y) in a.error_cdf.iter().zip(&b.error_cdf) {
            assert!(within(*x, *y), "{at}: CDF {x} against {y}");
        }
    }
    let (a, b) = (exact.sum_rate_summary().unwrap(), stream.sum_rate_summary().unwrap());
    assert!((a.mean - b.mean).abs() <= 1e-12 * a.mean && (a.median - b.median).abs() <= ALPHA * a.median);
}

/// The check of the bound: 10⁶ errors of the heavy-tailed Rayleigh M = 1 point (the
/// proposed method at J_max = 1, metres to hundreds of metres), the sketch's quantiles against
/// the exact ones, with the sketch fed in the trial order of a sharded run (cut at arbitrary
/// trials, merged).
#[test]
fn sketch_quantiles_of_a_million_rayleigh_errors_are_within_the_bound() {
    let mut s = Scenario::default();
    s.channel.fading = FadingKind::Rayleigh;
    s.channel.antennas = 1;
    let mut spec = PointSpec::new(s, vec![Method::proposed(1)]);
    spec.j_values = vec![1];
    let n = 1_000_000u64;
    let exact = run(&spec, 0..n, Storage::Exact);
    let errors = &exact.cells[0].errors;
    let cut = [0, 123_457, 500_001, 999_999, n];
    let mut merged: Option<Stream> = None;
    for w in cut.windows(2) {
        let mut part = Stream::new(ALPHA).unwrap();
        for t in w[0]..w[1] {
            part.push(t, errors[t as usize]).unwrap();
        }
        match &mut merged {
            Some(m) => m.append(part).unwrap(),
            None => merged = Some(part),
        }
    }
    let merged = merged.unwrap();
    let mut sorted = errors.clone();
    sorted.sort_by(f64::total_cmp);
    // the tail is long (the 99th percentile six times the median) and the errors span four
    // decades, centimetres to hundreds of metres
    let (exact_summary, exact_cdf) = Summary::of_with_cdf(errors);
    let e = &exact_summary;
    assert!(e.p99 > 5.0 * e.median && e.min < 1e-3 * e.max, "{exact_summary:?}");
    let (sketched, sketched_cdf) = Summary::of_stream(&merged);
    let tol = ALPHA * (1.0 + 1e-12);
    let mut worst: f64 = 0.0;
    let mut check = |x: f64, y: f64, what: &str| {
        let rel = (x - y).abs() / x;
        worst = worst.max(rel);
        assert!(rel <= tol, "{what}: exact {x}, sketch {y}");
    };
    let k = &sketched;
    for (x, y, what) in [
        (e.median, k.median, "median"),
        (e.p67, k.p67, "p67"),
        (e.p80, k.p80, "p80"),
        (e.p90, k.p90, "p90"),
        (e.p99, k.p99, "p99"),
        (e.median_ci90_lo, k.median_ci90_lo, "median CI lo"),
        (e.median_ci90_hi, k.median_ci90_hi, "median CI hi"),
        (e.p90_ci90.0, k.p90_ci90.0, "p90 CI lo"),
        (e.p90_ci90.1, k.p90_ci90.1, "p90 CI hi"),
    ] {
        check(x, y, what);
    }
    for (i, (x, y)) in exact_cdf.iter().zip(&sketched_cdf).enumerate() {
        check(*x, *y, &format!("CDF entry {i}"));
    }
    // and every order statistic at 1000 ranks across the sample, the far tail included
    for r in (0..1000).map(|i| i * (n - 1) / 999) {
        check(sorted[r as usize], merged.sketch.value_at_rank(r), &format!("rank {r}"));
    }
    let (lo, hi) = quantile_ci_ranks(n as usize, 0.99);
    check(sorted[lo], merged.sketch.value_at_rank(lo as u64), "p99 CI lo");
    check(sorted[hi], merged.sketch.value_at_rank(hi as u64), "p99 CI hi");
    assert_eq!((e.n, e.min, e.max), (k.n, k.min, k.max));
    assert!((e.mean - k.mean).abs() <= 1e-12 * e.mean && (e.std - k.std).abs() <= 1e-10 * e.std);
    println!(
        "10^6 Rayleigh M = 1 errors: median {} m, p99 {} m; worst relative deviation {worst:.3e} (bound {ALPHA})",
        e.median, e.p99
    );
}
