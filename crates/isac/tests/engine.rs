//! Integration tests of the Monte Carlo engine: reproducibility, exact reuse of trajectories,
//! and regressions against the paper's claims at reduced trial counts.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

mod common;

use isac::edge_server::Method;
use isac::montecarlo::{CellSummary, PointResult, PointSpec, RunConfig, run_point};
use isac::params::FadingKind;
use isac::scenario::Scenario;

fn run(spec: &PointSpec, seed: u64, trials: std::ops::Range<u64>) -> PointResult {
    run_point(spec, &RunConfig::new(seed, 0, trials), &|_| {}).unwrap()
}

fn in_pool<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(f)
}

fn bits(r: &PointResult) -> Vec<u64> {
    r.cells
        .iter()
        .flat_map(|c| c.errors.iter().chain(&c.peb).map(|x| x.to_bits()))
        .chain(r.sum_rate.iter().map(|x| x.to_bits()))
        .collect()
}

mod reproducibility {
    use super::*;

    fn spec() -> PointSpec {
        crate::common::rician_fig3_point()
    }

    #[test]
    fn one_and_two_threads_give_bit_identical_results() {
        let spec = spec();
        let one = in_pool(1, || run(&spec, 42, 0..600));
        let two = in_pool(2, || run(&spec, 42, 0..600));
        assert_eq!(bits(&one), bits(&two));
        assert_eq!(one, two);
        // and a different seed gives different numbers
        assert_ne!(bits(&one), bits(&in_pool(2, || run(&spec, 43, 0..600))));
    }

    /// The AVX2 and AVX-512 paths (`isac::simd`) change no bit: whole points, every method,
    /// with the sum-rate and the PEB, under fading and without. (A CPU without them runs the
    /// next narrower path, down to the baseline.)
    #[test]
    fn wide_registers_do_not_change_any_number() {
        use isac::simd::{Registers, with_register_limit};
        let mut awgn = spec();
        awgn.scenario.channel.fading = FadingKind::Awgn;
        awgn.scenario.channel.antennas = 1;
        for spec in [spec(), awgn] {
            let portable = with_register_limit(Registers::Baseline, || run(&spec, 11, 0..400));
            for limit in [Registers::Avx2, Registers::Avx512] {
                let wide = with_register_limit(limit, || run(&spec, 11, 0..400));
                assert_eq!(bits(&portable), bits(&wide), "{limit:?}");
                assert_eq!(portable, wide, "{limit:?}");
            }
        }
    }

    #[test]
    fn shards_concatenate_to_the_whole_run() {
        let spec = spec();
        let whole = run(&spec, 7, 0..500);
        let mut merged = run(&spec, 7, 0..123);
        merged.append(run(&spec, 7, 123..400)).unwrap();
        merged.append(run(&spec, 7, 400..500)).unwrap();
        assert_eq!(bits(&whole), bits(&merged));
        assert_eq!(whole, merged);
        // parts must be contiguous
        assert!(run(&spec, 7, 0..10).append(run(&spec, 7, 20..30)).is_err());
    }
}

mod selectors {
    use super::*;
    use isac::params::SelectorKind;

    /// Whole Monte Carlo points are bit-identical with either P1.1 solver (same subsets, same
    /// tie-breaking), here for K = 3 and K = 4 under fading, where many iterations select.
    #[test]
    fn exhaustive_and_branch_and_bound_give_identical_points() {
        for k in [3, 4] {
            let mut s = Scenario::default();
            s.channel.fading = FadingKind::Rayleigh;
            s.selection.k = k;
            let mut exact = PointSpec::new(s.clone(), vec![Method::proposed(1)]);
            exact.j_values = vec![2, 5, 10];
            let mut reference = exact.clone();
            reference.scenario.selection.selector = SelectorKind::Exhaustive;
            let a = run(&exact, 9, 0..200);
            let b = run(&reference, 9, 0..200);
            assert_eq!(bits(&a), bits(&b), "K = {k}");
            assert_eq!(a, b, "K = {k}");
        }
    }
}

mod trajectory_reuse {
    use super::*;

    /// A sweep over J_max served by one trajectory per trial equals separate runs per J_max.
    #[test]
    fn jmax_sweep_equals_separate_runs() {
        for (seed, fading) in [(1, FadingKind::Awgn), (2, FadingKind::Rayleigh), (3, FadingKind::Rician)] {
            let mut s = Scenario::default();
            s.channel.fading = fading;
            let mut sweep = PointSpec::new(s.clone(), Method::paper_fig3());
            sweep.j_values = (1..=6).collect();
            let together = run(&sweep, seed, 0..150);
            for (ji, &j) in sweep.j_values.iter().enumerate() {
                let mut single = PointSpec::new(s.clone(), Method::paper_fig3());
                single.scenario.frame.j_max = Some(j);
                let alone = run(&single, seed, 0..150);
                for m in 0..sweep.methods.len() {
                    assert_eq!(
                        together.cell(ji, m),
                        alone.cell(0, m),
                        "seed {seed}, J_max = {j}, method {m}"
                    );
                }
            }
        }
    }
}

mod beyond {
    use super::*;
    use isac::params::{
        BiasCorrection, PilotKind, Ranging, ReportFusion, TdlProfile, ToaEstimatorKind, WeightsKind,
    };

    /// The new capabilities, each in one scenario: ToA comb under Rayleigh with every report
    /// fused, hybrid with fading-aware weights and bias correction, RSS enhanced, ToA
    /// contiguous, ToA comb under TDL-A with the first-path estimator.
    fn scenarios() -> Vec<(&'static str, Scenario)> {
        let mut toa = Scenario::default();
        toa.channel.fading = FadingKind::Rayleigh;
        toa.channel.antennas = 2;
        toa.sensing.ranging = Ranging::Toa;
        toa.sensing.pilots = PilotKind::Comb;
        toa.estimator.fuse = ReportFusion::All;
        let mut hybrid = toa.clone();
        hybrid.channel.fading = FadingKind::Rician;
        hybrid.sensing.ranging = Ranging::Hybrid;
        hybrid.estimator.weights = WeightsKind::FadingAware;
        hybrid.sensing.bias_correction = BiasCorrection::FadingMean;
        let mut rss = Scenario::default();
        rss.channel.fading = FadingKind::Rayleigh;
        rss.estimator.fuse = ReportFusion::All;
        rss.estimator.weights = WeightsKind::FadingAware;
        rss.sensing.bias_correction = BiasCorrection::FadingMean;
        let mut contiguous = Scenario::default();
        contiguous.sensing.ranging = Ranging::Toa;
        let mut tdl = toa.clone();
        tdl.channel.fading = FadingKind::Tdl;
        tdl.channel.tdl_profile = TdlProfile::A;
        tdl.sensing.toa_estimator = ToaEstimatorKind::FirstPath;
        tdl.estimator.fuse = ReportFusion::Latest;
        vec![("toa", toa), ("hybrid", hybrid), ("rss", rss), ("contiguous", contiguous), ("tdl", tdl)]
    }

    fn spec(s: Scenario) -> PointSpec {
        let mut spec =
            PointSpec::new(s, vec![Method::proposed(1), Method::benchmark1(), Method::benchmark3()]);
        spec.j_values = vec![1, 3, 6];
        spec.peb = true;
        spec
    }

    #[test]
    fn threads_and_shards_do_not_change_any_number() {
        for (name, s) in scenarios() {
            let spec = spec(s);
            let one = in_pool(1, || run(&spec, 5, 0..300));
            let two = in_pool(2, || run(&spec, 5, 0..300));
            assert_eq!(bits(&one), bits(&two), "{name}");
            assert_eq!(one, two, "{name}");
            let mut merged = run(&spec, 5, 0..111);
            merged.append(run(&spec, 5, 111..300)).unwrap();
            assert_eq!(one, merged, "{name}");
            assert!(one.cells.iter().all(|c| c.peb.iter().all(|p| p.is_finite() && *p > 0.0)), "{name}: PEB");
        }
    }

    #[test]
    fn jmax_sweep_equals_separate_runs() {
        // truncating the longest run stays exact with fusion of every report and ToA
        for (name, s) in scenarios().into_iter().take(3) {
            let mut sweep = PointSpec::new(s.clone(), vec![Method::proposed(1), Method::benchmark2()]);
            sweep.j_values = vec![1, 2, 5];
            let together = run(&sweep, 3, 0..120);
            for (ji, &j) in sweep.j_values.iter().enumerate() {
                let mut single = PointSpec::new(s.clone(), sweep.methods.clone());
                single.scenario.frame.j_max = Some(j);
                let alone = run(&single, 3, 0..120);
                for m in 0..2 {
                    assert_eq!(together.cell(ji, m), alone.cell(0, m), "{name}, J_max = {j}, method {m}");
                }
            }
        }
    }

    #[test]
    fn toa_comb_reaches_centimetres_under_rayleigh_where_rss_does_not() {
        // the study's headline at 2000 trials: under Rayleigh fading, M = 1, J_max = 10, the
        // ToA comb's mean is below the 10 cm target and 100x below RSS's
        let mut rss = Scenario::default();
        rss.channel.fading = FadingKind::Rayleigh;
        let mut toa = rss.clone();
        toa.sensing.ranging = Ranging::Toa;
        toa.sensing.pilots = PilotKind::Comb;
        let summary = |s: Scenario| {
            let spec = PointSpec::new(s, vec![Method::proposed(1)]);
            run(&spec, 21, 0..2000).summaries(&spec).remove(0)
        };
        let (r, t) = (summary(rss), summary(toa));
        assert!(
            t.error.ci90_hi < 0.10,
            "ToA comb: mean {} [{}, {}]",
            t.error.mean,
            t.error.ci90_lo,
            t.error.ci90_hi
        );
        assert!(t.error.mean * 100.0 < r.error.mean, "ToA {} vs RSS {}", t.error.mean, r.error.mean);
        assert!(t.error.median < 0.02 && t.converged_fraction > 0.95, "{t:?}");
    }

    #[test]
    fn fusing_every_report_does_not_worsen_the_median() {
        // docs/beyond.md: a WLS over every report can only add information. At 2000 trials the
        // medians of fuse = "all" stay below those of "latest" up to the latter's CI.
        for (fading, ranging, pilots) in [
            (FadingKind::Rayleigh, Ranging::Rss, PilotKind::Contiguous),
            (FadingKind::Rician, Ranging::Rss, PilotKind::Contiguous),
            (FadingKind::Rayleigh, Ranging::Toa, PilotKind::Contiguous),
            (FadingKind::Rayleigh, Ranging::Toa, PilotKind::Comb),
        ] {
            let mut latest = Scenario::default();
            latest.channel.fading = fading;
            latest.sensing.ranging = ranging;
            latest.sensing.pilots = pilots;
            let mut all = latest.clone();
            all.estimator.fuse = ReportFusion::All;
            let median = |s: Scenario| {
                let spec = PointSpec::new(s, vec![Method::proposed(1)]);
                run(&spec, 8, 0..2000).summaries(&spec).remove(0).error
            };
            let (l, a) = (median(latest), median(all));
            assert!(
                a.median <= l.median_ci90_hi,
                "{fading:?} {ranging:?} {pilots:?}: all {} vs latest {} [{}, {}]",
                a.median,
                l.median,
                l.median_ci90_lo,
                l.median_ci90_hi
            );
        }
    }
}

mod paper_claims {
    use super::*;

    fn fig3(trials: u64, j_values: Vec<u32>) -> Vec<CellSummary> {
        let mut spec = PointSpec::new(Scenario::default(), Method::paper_fig3());
        spec.j_values = j_values;
        run(&spec, 2025, 0..trials).summaries(&spec)
    }

    #[test]
    fn proposed_reaches_centimetres_within_three_iterations() {
        // Section IV: "for J_max = 3, ... around 6.7 cm and 6.1 cm"; docs/model.md: medians ≈ 1 cm.
        for c in fig3(3000, vec![3, 5, 10]).iter().filter(|c| c.method.starts_with("Proposed")) {
            assert!(c.error.median < 0.02, "{} at J_max = {}: median {}", c.method, c.j_max, c.error.median);
            assert!(c.error.mean < 0.3, "{} at J_max = {}: mean {}", c.method, c.j_max, c.error.mean);
            assert!(c.converged_fraction > 0.95, "{}: converged {}", c.method, c.converged_fraction);
        }
    }

    #[test]
    fn benchmarks_stay_above_one_metre() {
        // Section IV: "none of them achieve errors below 1 m"
        for c in fig3(3000, vec![1, 2, 3, 4, 5]).iter().filter(|c| c.method.starts_with("Benchmark")) {
            assert!(c.error.mean > 1.0, "{} at J_max = {}: mean {}", c.method, c.j_max, c.error.mean);
        }
    }

    #[test]
    fn all_methods_coincide_at_one_iteration() {
        // With J_max = 1 no method has optimised anything yet: proposed (rho = K) and the three
        // benchmarks sense the same random subset with the same RBs.
        let cells = fig3(300, vec![1]);
        let reference = &cells[0].error;
        for c in cells.iter().filter(|c| c.method != "Proposed (rho = 2K)") {
            assert_eq!(c.error.mean.to_bits(), reference.mean.to_bits(), "{}", c.method);
        }
        assert!(cells[1].error.mean < reference.mean, "twice the RBs must help");
    }

    #[test]
    fn fading_errors_are_near_the_paper() {
        // Fig. 4a: Rayleigh 3.5 / 1.2 m and Rician 1.5 / 0.6 m at M = 8 / 64. The tolerance is
        // 35 % of the paper's value plus twice our CI half-width (at 10⁵ trials we measure 3.61 / 1.23
        // and 1.70 / 0.598 m, docs/model.md).
        for (fading, m, paper) in [
            (FadingKind::Rayleigh, 8, 3.5),
            (FadingKind::Rayleigh, 64, 1.2),
            (FadingKind::Rician, 8, 1.5),
            (FadingKind::Rician, 64, 0.6),
        ] {
            let mut s = Scenario::default();
            s.channel.fading = fading;
            s.channel.antennas = m;
            let spec = PointSpec::new(s, vec![Method::proposed(1)]);
            let c = &run(&spec, 11, 0..2000).summaries(&spec)[0];
            let half_ci = (c.error.ci90_hi - c.error.ci90_lo) / 2.0;
            assert!(
                (c.error.mean - paper).abs() < 0.35 * paper + 2.0 * half_ci,
                "{fading:?} M = {m}: {} vs paper {paper}",
                c.error.mean
            );
        }
    }
}
