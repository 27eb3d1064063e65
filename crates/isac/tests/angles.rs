//! Angles (docs/angles.md): the array's AoA estimate against its Cramér–Rao bound, noise-free
//! localisation with K = 1 and 2, the mirror ambiguity of a ULA, and the selection with angle
//! terms (exact solvers against each other, baselines never better). Fixed seeds; tolerances
//! from the estimators' own standard errors. Run with
//! `cargo test --release -p isac --test angles -- --nocapture` to see the measured values.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

mod common;

use common::{ks_two_sample, ks_two_sample_critical};
use isac::array::{ArrayGeometry, wrap_angle};
use isac::bounds::crlb_angle;
use isac::channel::coherence;
use isac::deployment::Deployment;
use isac::edge_server::{Method, ServerModel};
use isac::geometry::Point;
use isac::params::{ArrayKind, FadingKind, PilotKind, Ranging, SelectorKind};
use isac::scenario::Scenario;
use isac::selection::{BranchAndBound, Candidates, Exhaustive, Greedy, Nearest, Selector, SubsetScore};
use isac::sensing::{EchoScratch, Look, Sensor, SimulatedWorld};
use isac::weights::WeightModel;
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;
use std::f64::consts::{PI, TAU};

fn rng(seed: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(seed)
}

fn scenario(ranging: Ranging, array: ArrayKind, m: u32, fading: FadingKind) -> Scenario {
    let mut s = Scenario::default();
    s.sensing.ranging = ranging;
    s.deployment.array = array;
    s.channel.antennas = m;
    s.channel.fading = fading;
    if ranging == Ranging::ToaAoa {
        s.sensing.pilots = PilotKind::Comb;
    }
    s
}

/// The local angle error of `n` AoA reports of a target at range `d` and local angle `phi`,
/// and the angle CRLB there.
fn angle_errors(s: &Scenario, d: f64, phi: f64, n: usize, seed: u64) -> (Vec<f64>, f64) {
    let sensor = Sensor::new(s);
    let array = ArrayGeometry::new(s.deployment.array, s.channel.antennas);
    let mut r = rng(seed);
    let mut scratch = EchoScratch::default();
    let axis = 0.4;
    let look = Look { range_m: d, bearing_rad: axis + phi, axis_rad: axis, range_rate_mps: 0.0 };
    let errors = (0..n)
        .map(|_| {
            let (report, _) = sensor.measure_echo_at(0, look, 1, &mut r, &mut scratch).unwrap();
            let aoa = report.aoa.unwrap();
            // the candidate nearer the truth: a ULA's mirror is the fusion's business
            aoa.candidates()
                .map(|b| wrap_angle(b - look.bearing_rad))
                .min_by(|a, b| a.abs().total_cmp(&b.abs()))
                .unwrap()
        })
        .collect();
    let res = s.frame.res_per_rb() as f64;
    let bound =
        crlb_angle(&s.radio.link_budget(), d, res, coherence(&s.channel), array.angular_information(phi));
    (errors, bound)
}

fn rms(xs: &[f64]) -> f64 {
    (xs.iter().map(|x| x * x).sum::<f64>() / xs.len() as f64).sqrt()
}

mod aoa {
    use super::*;

    #[test]
    fn angle_rmse_attains_the_crlb_at_high_snr() {
        // the RMSE of 3000 draws has a relative standard error of about 1/√(2·3000) = 1.3 %
        // (Gaussian errors; 10 % is 7.7 of them)
        let n = 3000;
        let mut results = Vec::new();
        println!("| fading | array | M | φ | RMSE / √CRLB |");
        for fading in [FadingKind::Awgn, FadingKind::Rician] {
            for (array, m) in [
                (ArrayKind::Ula, 4u32),
                (ArrayKind::Ula, 8),
                (ArrayKind::Ula, 16),
                (ArrayKind::Uca, 4),
                (ArrayKind::Uca, 8),
                (ArrayKind::Uca, 16),
            ] {
                // (not along a diagonal of the 4-element UCA: there φ and φ + π are the same to it,
                // see `uca4_is_ambiguous_along_its_diagonals`)
                for (i, phi) in [1.2f64, 2.0].into_iter().enumerate() {
                    // AWGN at 100 m: 34 dB of SNR per antenna over the RB; Rician at 30 m, where
                    // the diffuse part (its floor) dominates the noise
                    let d = if fading == FadingKind::Awgn { 100.0 } else { 30.0 };
                    let s = scenario(Ranging::RssAoa, array, m, fading);
                    let (e, bound) = angle_errors(&s, d, phi, n, 100 + i as u64 + u64::from(m));
                    let ratio = rms(&e) / bound.sqrt();
                    println!("| {fading:?} | {array:?} | {m} | {phi} | {ratio:.3} |");
                    results.push((fading, array, m, phi, ratio));
                }
            }
        }
        for (fading, array, m, phi, ratio) in results {
            if (fading, array, m) == (FadingKind::Rician, ArrayKind::Uca, 4) {
                // below its threshold: the diffuse part (κ = 7 against the specular part) throws
                // some estimates across to φ + π, the 4-element UCA's near-ambiguity (see
                // `uca4_is_ambiguous_along_its_diagonals`), and they dominate the RMSE; the
                // measured below
                assert!(ratio > 1.1, "{ratio}");
                continue;
            }
            assert!((ratio - 1.0).abs() < 0.10, "{fading:?} {array:?} M={m} φ={phi}: {ratio}");
        }
        // the median |error| of a Gaussian is 0.6745 σ; its relative standard error at n = 3000
        // is about 1.9 %
        let s = scenario(Ranging::RssAoa, ArrayKind::Uca, 4, FadingKind::Rician);
        let (e, bound) = angle_errors(&s, 30.0, 1.2, n, 104);
        let mut abs: Vec<f64> = e.iter().map(|x| x.abs()).collect();
        abs.sort_by(f64::total_cmp);
        let flipped = abs.iter().filter(|&&x| x > PI / 2.0).count();
        let median_ratio = abs[n / 2] / (0.6745 * bound.sqrt());
        println!(
            "Rician UCA M = 4, φ = 1.2: median |error| / (0.6745 √CRLB) = {median_ratio:.3}, {flipped} of {n} beyond π/2"
        );
        // in its threshold region: a sixth of the estimates across at φ + π, and even the bulk
        // (the median) above the bound
        assert!(flipped > n / 20 && median_ratio > 1.0 && median_ratio < 1.5, "{flipped}, {median_ratio}");
    }

    #[test]
    fn uca4_is_ambiguous_along_its_diagonals() {
        // 4 elements with neighbours λ/2 apart: the diagonal pairs are 0.71 λ apart, and at
        // φ = π/4 the steering vector of φ + π is the same up to a common phase
        let a = ArrayGeometry::new(ArrayKind::Uca, 4);
        let phi = PI / 4.0;
        let corr = (0..4)
            .map(|m| num_complex_polar(a.phase(m, phi + PI) - a.phase(m, phi)))
            .fold((0.0, 0.0), |(re, im), (r, i)| (re + r, im + i));
        let c = (corr.0 * corr.0 + corr.1 * corr.1).sqrt() / 4.0;
        assert!((c - 1.0).abs() < 1e-12, "{c}");
        // and its estimate at φ = π/4 lands on φ + π about as often as on φ
        let s = scenario(Ranging::RssAoa, ArrayKind::Uca, 4, FadingKind::Awgn);
        let (e, _) = angle_errors(&s, 100.0, phi, 400, 3);
        let flipped = e.iter().filter(|x| x.abs() > PI / 2.0).count();
        println!("UCA M = 4 at φ = π/4: {flipped} of 400 estimates at φ + π");
        assert!(flipped > 100 && flipped < 300, "{flipped}");
    }

    fn num_complex_polar(t: f64) -> (f64, f64) {
        (t.cos(), t.sin())
    }

    #[test]
    fn under_rayleigh_the_angle_is_a_uniform_guess() {
        // no coherent part: the UCA's error is uniform on (−π, π] (KS against uniform draws)
        let n = 3000;
        let s = scenario(Ranging::RssAoa, ArrayKind::Uca, 8, FadingKind::Rayleigh);
        let (e, bound) = angle_errors(&s, 50.0, 1.0, n, 7);
        let mut r = rng(8);
        let uniform: Vec<f64> = (0..n).map(|_| PI * (2.0 * r.random::<f64>() - 1.0)).collect();
        let ks = ks_two_sample(e.clone(), uniform);
        println!(
            "Rayleigh UCA M = 8: RMS error {:.3} rad (uniform: π/√3 = {:.3}), KS = {ks:.4}",
            rms(&e),
            PI / 3f64.sqrt()
        );
        assert!(ks < ks_two_sample_critical(n, n), "KS = {ks}");
        assert!((bound - PI * PI / 3.0).abs() < 1e-12, "the bound is capped at a uniform guess");
    }
}

/// A noise-free world's deployment with `n` APs and the target, arrays turned at random.
fn deployment(s: &Scenario, seed: u64) -> Deployment {
    let mut r = rng(seed);
    let mut d = Deployment::random(&s.deployment, &mut r);
    d.orient(&s.deployment, &mut r);
    d
}

/// One occasion of K APs (the first K by index) sensing without noise, solved by the edge
/// server: (estimate, alternative).
fn noise_free_fix(s: &Scenario, d: &Deployment, subset: &[usize]) -> (Point, Option<Point>) {
    let mut sensor = Sensor::new(s);
    sensor.link.noise_w = 1e-30;
    let mut world = SimulatedWorld::new(d, &sensor, rng(1));
    let mut reports = Vec::new();
    use isac::report::RangeSource;
    world.sense(&isac::report::SensingPlan { subset: subset.to_vec(), rbs_per_ap: 1 }, &mut reports).unwrap();
    let mut model = ServerModel::new(s).unwrap();
    model.k = subset.len();
    let server = model.server(&d.aps, &d.axes);
    let e = server.localize(&reports, None).unwrap();
    (e.position(), e.alternative)
}

proptest! {
    #![proptest_config(common::proptest_config(48))]

    /// Without noise, two APs with ULAs and one AP with a UCA locate the target exactly.
    #[test]
    fn noise_free_k2_ula_and_k1_uca_are_exact(seed in any::<u64>(), toa in any::<bool>()) {
        let ranging = if toa { Ranging::ToaAoa } else { Ranging::RssAoa };
        for (array, k, m) in [(ArrayKind::Ula, 2usize, 4u32), (ArrayKind::Uca, 1, 8)] {
            let mut s = scenario(ranging, array, m, FadingKind::Awgn);
            s.deployment.n_aps = 6;
            let d = deployment(&s, seed);
            let subset: Vec<usize> = (0..k).collect();
            if subset.iter().any(|&i| d.range(i) < 1.0) { continue; }
            let (q, alternative) = noise_free_fix(&s, &d, &subset);
            if k == 2 && alternative.is_some() {
                // the two ULAs' mirrors can agree by accident (both axes parallel to the line
                // between the APs, or the target on that line): then the estimate is flagged
                prop_assert!(alternative.unwrap().distance(d.target) < 1e-4 || q.distance(d.target) < 1e-4);
                continue;
            }
            prop_assert!(q.distance(d.target) < 1e-4, "{array:?} K={k}: {q:?} vs {:?}", d.target);
        }
    }

    /// One AP with a ULA: the estimate is the target, or it is flagged ambiguous with the
    /// target as its alternative — never the mirror unflagged.
    #[test]
    fn noise_free_k1_ula_is_exact_or_flagged(seed in any::<u64>(), toa in any::<bool>()) {
        let ranging = if toa { Ranging::ToaAoa } else { Ranging::RssAoa };
        let mut s = scenario(ranging, ArrayKind::Ula, 4, FadingKind::Awgn);
        s.deployment.n_aps = 3;
        let d = deployment(&s, seed);
        prop_assume!(d.range(0) > 1.0);
        let (q, alternative) = noise_free_fix(&s, &d, &[0]);
        match alternative {
            None => prop_assert!(q.distance(d.target) < 1e-4, "unflagged {q:?} vs {:?}", d.target),
            Some(alt) => prop_assert!(
                q.distance(d.target) < 1e-4 || alt.distance(d.target) < 1e-4,
                "neither {q:?} nor {alt:?} is {:?}", d.target
            ),
        }
    }
}

#[test]
fn k1_ula_mirrors_are_flagged_and_counted_in_runs() {
    // Algorithm 1 with K = 1 and a ULA, one occasion: nothing but the area can resolve the
    // mirror. Every unflagged estimate must be on the target's side of the array axis, never
    // nearer the target's mirror image; the flags are counted in the diagnostics.
    let mut s = scenario(Ranging::RssAoa, ArrayKind::Ula, 8, FadingKind::Awgn);
    s.selection.k = 1;
    s.frame.j_max = Some(1);
    let spec = isac::montecarlo::PointSpec::new(s, vec![Method::proposed(1)]);
    let runner = isac::montecarlo::PointRunner::new(&spec, 3, 0).unwrap();
    let trials = 300;
    let (mut flagged, mut mirror_when_flagged, mut endfire) = (0, 0, 0);
    for t in 0..trials {
        let (d, o) = runner.trace(t, 0).unwrap();
        let n = o.trace[0].plan.subset[0];
        // the target reflected across the AP's array axis
        let (s_n, axis) = (d.aps[n], d.axis(n));
        let v = d.target - s_n;
        let dir = Point::new(axis.cos(), axis.sin());
        let along = dir * v.dot(dir);
        let mirror = s_n + along + (along - v);
        let (to_target, to_mirror) = (o.estimate.distance(d.target), o.estimate.distance(mirror));
        let aliased = o.trace[0].reports[0].aoa.unwrap().endfire_alias;
        endfire += usize::from(aliased);
        // ... and the target turned by π about the AP (the other endfire), and its mirror
        let turned = s_n + (s_n - d.target);
        let turned_mirror = s_n + (s_n - mirror);
        let to_wrong = to_mirror.min(o.estimate.distance(turned)).min(o.estimate.distance(turned_mirror));
        if o.steps[0].ambiguous {
            flagged += 1;
            mirror_when_flagged += usize::from(to_mirror < to_target);
        } else {
            assert!(
                to_target <= to_wrong,
                "trial {t}: unflagged estimate nearer the mirror: {:?} target {:?} mirror {mirror:?} alt {:?} {:?}",
                o.estimate,
                d.target,
                o.trace[0].estimate,
                o.trace[0].reports
            );
        }
        assert_eq!(o.diagnostics.ambiguous_final, u32::from(o.steps[0].ambiguous));
    }
    println!(
        "K = 1, ULA, J_max = 1: {flagged} of {trials} estimates flagged ambiguous, {mirror_when_flagged} of them the \
         mirror; {endfire} reports near endfire (four candidates)"
    );
    // a mirror point outside the area resolves the rest; about half of those left are flagged
    assert!(flagged > trials / 5 && flagged < trials * 4 / 5, "{flagged}");
    assert!(mirror_when_flagged > 0, "a flagged estimate is a genuine coin toss");
}

mod selection {
    use super::*;

    /// Angle terms of N random candidates at a random estimate, with the weights of a
    /// scenario's model (ranges d⁶ or d⁴, bearings over d²) and random ULA axes.
    fn candidates(n: usize, seed: u64, ranging: Ranging, array: ArrayKind) -> Candidates {
        let mut r = rng(seed);
        let s = scenario(ranging, array, 8, FadingKind::Rician);
        let model = WeightModel::new(&s).unwrap();
        let aps: Vec<Point> =
            (0..n).map(|_| Point::new(200.0 * r.random::<f64>(), 200.0 * r.random::<f64>())).collect();
        let axes: Vec<f64> = (0..n).map(|_| TAU * r.random::<f64>()).collect();
        let estimate = Point::new(200.0 * r.random::<f64>(), 200.0 * r.random::<f64>());
        let mut c = Candidates::default();
        model.candidates_with_axes(&aps, &axes, estimate, 1, &mut c).unwrap();
        c
    }

    proptest! {
        #![proptest_config(common::proptest_config(96))]

        /// Branch-and-bound returns exhaustive search's subset and value with angle terms,
        /// and the baselines never beat them.
        #[test]
        fn branch_and_bound_is_exhaustive_with_angles(
            n in 1usize..=60,
            k in 1usize..=3,
            seed in any::<u64>(),
            toa in any::<bool>(),
            uca in any::<bool>(),
        ) {
            prop_assume!(k <= n);
            let ranging = if toa { Ranging::ToaAoa } else { Ranging::RssAoa };
            let array = if uca { ArrayKind::Uca } else { ArrayKind::Ula };
            let c = candidates(n, seed, ranging, array);
            let exact = Exhaustive.select(&c, k, 1e-12).unwrap();
            let bnb = BranchAndBound.select(&c, k, 1e-12).unwrap();
            prop_assert_eq!(&exact.subset, &bnb.subset);
            prop_assert_eq!(exact.wgdop_sq_rel.to_bits(), bnb.wgdop_sq_rel.to_bits());
            for baseline in [&Nearest as &dyn Selector, &Greedy] {
                let b = baseline.select(&c, k, 1e-12).unwrap();
                prop_assert!(b.wgdop_sq_rel >= exact.wgdop_sq_rel, "{} < {}", b.wgdop_sq_rel, exact.wgdop_sq_rel);
                prop_assert_eq!(SubsetScore::of(&c, &b.subset).wgdop_sq().to_bits(), b.wgdop_sq_rel.to_bits());
            }
        }
    }

    /// The criterion with angles is tr(J⁻¹) of the summed information, by a direct 2×2 inverse.
    #[test]
    fn the_score_is_the_trace_of_the_inverse() {
        let c = candidates(12, 5, Ranging::RssAoa, ArrayKind::Ula);
        for subset in [vec![3], vec![0, 7], vec![1, 4, 9]] {
            let mut j = isac::geometry::Sym2::default();
            for &n in &subset {
                let u = Point::new(c.ux[n], c.uy[n]);
                j.add_rank_one(c.w[n], u);
                j.add_rank_one(c.wb[n], Point::new(-u.y, u.x));
            }
            let want = j.trace() / j.det();
            let got = SubsetScore::of(&c, &subset).wgdop_sq();
            assert!((got / want - 1.0).abs() < 1e-9, "{subset:?}: {got} vs {want}");
        }
    }

    /// How often and by how much the baselines lose against the exact criterion (printed
    /// with `--nocapture`), on random deployments of N = 40 at random estimates.
    #[test]
    fn baseline_losses() {
        println!("| ranging | K | selector | worse than exact | median ratio when worse | max ratio |");
        for (ranging, array, ks) in [
            (Ranging::Rss, ArrayKind::Ula, &[3usize][..]),
            (Ranging::Toa, ArrayKind::Ula, &[3][..]),
            (Ranging::RssAoa, ArrayKind::Uca, &[1, 2, 3][..]),
            (Ranging::ToaAoa, ArrayKind::Ula, &[1, 2, 3][..]),
        ] {
            for &k in ks {
                for (name, sel) in [("nearest", &Nearest as &dyn Selector), ("greedy", &Greedy)] {
                    let mut ratios = Vec::new();
                    let cases = 400;
                    for seed in 0..cases {
                        let c = if ranging.uses_aoa() {
                            candidates(40, seed, ranging, array)
                        } else {
                            let mut r = rng(seed);
                            let s = scenario(ranging, array, 1, FadingKind::Awgn);
                            let aps: Vec<Point> = (0..40)
                                .map(|_| Point::new(200.0 * r.random::<f64>(), 200.0 * r.random::<f64>()))
                                .collect();
                            let q = Point::new(200.0 * r.random::<f64>(), 200.0 * r.random::<f64>());
                            let mut c = Candidates::default();
                            WeightModel::new(&s).unwrap().candidates(&aps, q, 1, &mut c).unwrap();
                            c
                        };
                        let exact = BranchAndBound.select(&c, k, 1e-12).unwrap().wgdop_sq_rel;
                        let got = sel.select(&c, k, 1e-12).map_or(f64::INFINITY, |s| s.wgdop_sq_rel);
                        assert!(got >= exact);
                        ratios.push(got / exact);
                    }
                    let mut worse: Vec<f64> = ratios.iter().copied().filter(|&r| r > 1.0 + 1e-12).collect();
                    worse.sort_by(f64::total_cmp);
                    let median = worse.get(worse.len() / 2).copied().unwrap_or(1.0);
                    let max = worse.last().copied().unwrap_or(1.0);
                    println!(
                        "| {} | {k} | {name} | {:.1} % | {median:.3} | {max:.3} |",
                        ranging.name(),
                        100.0 * worse.len() as f64 / cases as f64
                    );
                }
            }
        }
        let _ = SelectorKind::Greedy;
    }
}
