//! Validation against theory: fading laws, the RSS estimator, ranging against the Cramér–Rao
//! bound, the WLS position error against the position error bound, and the estimator's
//! noise-free exactness. Fixed seeds; every tolerance comes from the estimator's own
//! confidence interval (or a Kolmogorov-Smirnov critical value). Run with
//! `cargo test --release -p isac --test validation -- --nocapture` to see the measured values.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

mod common;

use isac::bounds::crlb_range_complex;
use isac::channel::{Complex, Fading};
use isac::deployment::Deployment;
use isac::estimation::WlsEstimator;
use isac::geometry::{Area, Point};
use isac::information::position_error_bound;
use isac::params::{EstimatorParams, FadingKind, Sampler, StartKind};
use isac::report::RangeReport;
use isac::scenario::Scenario;
use isac::sensing::Sensor;
use rand::{RngExt, SeedableRng};
use rand_xoshiro::Xoshiro256PlusPlus;

fn rng(seed: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(seed)
}

fn mean_var(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    (m, xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0))
}

/// One-sample Kolmogorov-Smirnov statistic of `xs` against the CDF `f`.
fn ks(mut xs: Vec<f64>, f: impl Fn(f64) -> f64) -> f64 {
    xs.sort_by(f64::total_cmp);
    let n = xs.len() as f64;
    xs.iter()
        .enumerate()
        .map(|(i, &x)| {
            let c = f(x);
            (c - i as f64 / n).abs().max(((i + 1) as f64 / n - c).abs())
        })
        .fold(0.0, f64::max)
}

/// Critical value of the one-sample KS test at significance 0.001.
fn ks_critical(n: usize) -> f64 {
    1.949 / (n as f64).sqrt()
}

fn sensor(fading: FadingKind, antennas: u32, sampler: Sampler) -> Sensor {
    let mut s = Scenario::default();
    s.channel.fading = fading;
    s.channel.antennas = antennas;
    s.sensing.sampler = sampler;
    Sensor::new(&s)
}

mod fading_laws {
    use super::*;

    /// e^{-x} I₀(x), by its power series (x ≤ 60 here).
    fn i0_scaled(x: f64) -> f64 {
        let q = x * x / 4.0;
        let (mut term, mut sum) = (1.0, 1.0);
        for k in 1..400 {
            term *= q / (k * k) as f64;
            sum += term;
            if term < 1e-17 * sum {
                break;
            }
        }
        sum * (-x).exp()
    }

    /// CDF of |α| for the unit-power Rice law with K-factor κ, by Simpson integration of
    /// f(r) = (r/s²) exp(−(r² + ν²)/(2s²)) I₀(rν/s²), ν² = κ/(κ+1), 2s² = 1/(κ+1).
    fn rice_cdf_table(kappa: f64) -> impl Fn(f64) -> f64 {
        let nu = (kappa / (kappa + 1.0)).sqrt();
        let s2 = 0.5 / (kappa + 1.0);
        let pdf = move |r: f64| r / s2 * (-(r - nu).powi(2) / (2.0 * s2)).exp() * i0_scaled(r * nu / s2);
        let (top, steps) = (4.0, 40_000usize);
        let h = top / steps as f64;
        let mut cdf = vec![0.0; steps + 1];
        for i in 0..steps {
            let (a, b) = (i as f64 * h, (i + 1) as f64 * h);
            cdf[i + 1] = cdf[i] + h / 6.0 * (pdf(a) + 4.0 * pdf(0.5 * (a + b)) + pdf(b));
        }
        move |r: f64| {
            let x = (r / h).clamp(0.0, steps as f64 - 1e-9);
            let i = x.floor() as usize;
            cdf[i] + (x - i as f64) * (cdf[i + 1] - cdf[i])
        }
    }

    #[test]
    fn rayleigh_amplitude_follows_its_cdf() {
        let n = 50_000;
        let mut r = rng(1);
        let xs: Vec<f64> = (0..n).map(|_| Fading::Rayleigh.sample(&mut r).abs()).collect();
        let d = ks(xs.clone(), |x| 1.0 - (-x * x).exp());
        println!("Rayleigh |alpha|: KS = {d:.5} (critical {:.5})", ks_critical(n));
        assert!(d < ks_critical(n));
        let (m, v) = mean_var(&xs.iter().map(|x| x * x).collect::<Vec<_>>());
        assert!((m - 1.0).abs() < 4.0 * (v / n as f64).sqrt(), "E|a|^2 = {m}");
    }

    #[test]
    fn rician_amplitude_follows_its_cdf() {
        let n = 50_000;
        let kappa = 7.0;
        let cdf = rice_cdf_table(kappa);
        assert!((cdf(4.0) - 1.0).abs() < 1e-9, "the Rice pdf integrates to {}", cdf(4.0));
        let mut r = rng(2);
        let fading = Fading::Rician { k_factor: kappa };
        let xs: Vec<f64> = (0..n).map(|_| fading.sample(&mut r).abs()).collect();
        let d = ks(xs.clone(), &cdf);
        println!("Rice(7) |alpha|: KS = {d:.5} (critical {:.5})", ks_critical(n));
        assert!(d < ks_critical(n));
        let (m, v) = mean_var(&xs.iter().map(|x| x * x).collect::<Vec<_>>());
        assert!((m - 1.0).abs() < 4.0 * (v / n as f64).sqrt(), "E|a|^2 = {m}");
        // the test has power: the Rayleigh law is rejected for these samples
        assert!(ks(xs, |x| 1.0 - (-x * x).exp()) > 10.0 * ks_critical(n));
    }
}

mod rss_estimator {
    use super::*;

    /// P̂ = Σ|y|²/(M R) − σ² over `n` draws of `energy`.
    fn p_hat(s: &Sensor, n: usize, res: u64, mut energy: impl FnMut() -> f64) -> Vec<f64> {
        let samples = s.antennas as f64 * res as f64;
        (0..n).map(|_| energy() / samples - s.link.noise_w).collect()
    }

    fn check(label: &str, xs: &[f64], mean: f64, var: f64) {
        let n = xs.len() as f64;
        let (m, v) = mean_var(xs);
        let se_mean = (var / n).sqrt();
        // the sample variance of a near-Gaussian statistic has relative std sqrt(2/(n-1))
        let se_var = (2.0 / (n - 1.0)).sqrt();
        println!(
            "{label}: mean {m:.4e} vs {mean:.4e} ({:+.2} SE); var ratio {:.4} (SE {se_var:.4})",
            (m - mean) / se_mean,
            v / var
        );
        assert!((m - mean).abs() < 4.0 * se_mean, "{label}: biased");
        assert!((v / var - 1.0).abs() < 5.0 * se_var, "{label}: variance");
    }

    #[test]
    fn unbiased_with_the_closed_form_variance_under_awgn() {
        // E[P̂] = a² (eq. 4); Var[P̂] = (2a²σ² + σ⁴)/(M R) for circular complex noise
        for (m, d) in [(1u32, 150.0), (1, 250.0), (4, 200.0)] {
            for sampler in [Sampler::Exact, Sampler::PerRe] {
                let s = sensor(FadingKind::Awgn, m, sampler);
                let mut r = rng(3 + m as u64);
                let res = 168;
                let n = if sampler == Sampler::Exact { 100_000 } else { 20_000 };
                let xs = p_hat(&s, n, res, || s.received_energy(d, res, &mut r));
                let (a2, s2) = (s.link.echo_power_w(d), s.link.noise_w);
                check(
                    &format!("AWGN M={m} d={d} {sampler:?}"),
                    &xs,
                    a2,
                    (2.0 * a2 * s2 + s2 * s2) / (m as f64 * res as f64),
                );
            }
        }
    }

    #[test]
    fn unbiased_with_the_closed_form_variance_for_a_fixed_fading_draw() {
        // given α: E[P̂] = a²‖α‖²/M and Var[P̂] = (2a²σ²‖α‖²/M + σ⁴)/(M R)
        let alphas = [Complex::new(0.3, -1.1), Complex::new(0.9, 0.2), Complex::new(-0.05, 0.4)];
        let m = alphas.len() as u32;
        let gain: f64 = alphas.iter().map(|a| a.norm_sq()).sum();
        let d = 180.0;
        let res = 168;
        let s = sensor(FadingKind::Rayleigh, m, Sampler::Exact);
        let a = s.amplitude(d);
        let (a2, s2) = (a * a, s.link.noise_w);
        let mean = a2 * gain / m as f64;
        let var = (2.0 * a2 * s2 * gain / m as f64 + s2 * s2) / (m as f64 * res as f64);
        let mut r = rng(5);
        let exact = p_hat(&s, 100_000, res, || s.energy_given_gain(a, res, gain, &mut r));
        check("fixed alpha, exact sampler", &exact, mean, var);
        let per_re = p_hat(&s, 20_000, res, || {
            alphas.iter().map(|&al| s.energy_per_re_given(a, al, res, &mut r)).sum()
        });
        check("fixed alpha, per-RE sampler", &per_re, mean, var);
    }
}

mod ranging {
    use super::*;

    #[test]
    fn range_rmse_is_within_ten_percent_of_the_complex_noise_crlb_at_high_snr() {
        // docs/model.md, complex noise: Var(d̂) ≥ d²σ²/(8a²R), half of eq. (20), with R → M·R_n
        for (d, m) in [(20.0, 1u32), (40.0, 1), (60.0, 1), (60.0, 8)] {
            let s = sensor(FadingKind::Awgn, m, Sampler::Exact);
            let mut r = rng(7);
            let n = 40_000;
            let errs: Vec<f64> = (0..n).map(|_| s.measure(0, d, 168, &mut r).range_m - d).collect();
            let rmse = (errs.iter().map(|e| e * e).sum::<f64>() / n as f64).sqrt();
            let bound = crlb_range_complex(&s.link, d, m as u64 * 168).sqrt();
            println!(
                "d = {d} m, M = {m}: RMSE {rmse:.5} m, sqrt(CRLB) {bound:.5} m, ratio {:.4}",
                rmse / bound
            );
            assert!((rmse / bound - 1.0).abs() < 0.10);
        }
    }

    #[test]
    fn low_snr_bias_matches_the_second_order_prediction() {
        // d̂ = (C/P̂)^{1/4} is convex in P̂: E[d̂] − d ≈ (5/32) d Var(P̂)/a⁴
        //   = (5/32) d (2/SNR + 1/SNR²)/R   (SNR = a²/σ² per sample).
        for d in [150.0, 200.0, 230.0] {
            let s = sensor(FadingKind::Awgn, 1, Sampler::Exact);
            let mut r = rng(11);
            let n = 200_000;
            let xs: Vec<f64> = (0..n).map(|_| s.measure(0, d, 168, &mut r).range_m).collect();
            let (m, v) = mean_var(&xs);
            let snr = s.link.snr(d);
            let predicted = 5.0 / 32.0 * d * (2.0 / snr + 1.0 / (snr * snr)) / 168.0;
            let se = (v / n as f64).sqrt();
            println!(
                "d = {d} m (SNR {:.2} dB per RE): bias {:.4} m ± {se:.4}, second-order prediction {predicted:.4} m",
                10.0 * snr.log10(),
                m - d
            );
            assert!(m - d > 0.0, "the bias is positive (convexity)");
            assert!((m - d - predicted).abs() < 4.0 * se + 0.25 * predicted);
        }
    }
}

mod position_error_bound_check {
    use super::*;

    #[test]
    fn wls_rmse_approaches_the_peb_at_high_snr() {
        // three APs 25-40 m from a fixed target: WLS RMSE vs √tr(FIM⁻¹)
        let target = Point::new(100.0, 100.0);
        let aps = [Point::new(130.0, 100.0), Point::new(85.0, 125.0), Point::new(80.0, 72.0)];
        let deployment = Deployment {
            aps: aps.to_vec(),
            target,
            axes: Vec::new(),
            links: Vec::new(),
            ..Default::default()
        };
        let s = sensor(FadingKind::Awgn, 1, Sampler::Exact);
        let est = WlsEstimator::new(EstimatorParams::default(), Area::new(200.0, 200.0));
        let mut r = rng(13);
        let n = 20_000;
        let mut sq = 0.0;
        for _ in 0..n {
            let reports: Vec<RangeReport> =
                (0..3).map(|i| s.measure(i, deployment.range(i), 168, &mut r)).collect();
            let e = est.estimate(&aps, &reports, None).unwrap();
            sq += e.position().distance(target).powi(2);
        }
        let rmse = (sq / n as f64).sqrt();
        let peb = position_error_bound(&s.link, &aps, target, 168).unwrap();
        // the RMSE estimate has relative std ≈ 1/sqrt(2n) = 0.5 %
        println!("WLS RMSE {rmse:.5} m, PEB {peb:.5} m, ratio {:.4}", rmse / peb);
        assert!((rmse / peb - 1.0).abs() < 0.10);
    }
}

mod estimator_exactness {
    use super::*;
    use proptest::prelude::*;

    fn exact_reports(aps: &[Point], target: Point) -> Vec<RangeReport> {
        aps.iter().enumerate().map(|(ap, s)| RangeReport::rss(ap, s.distance(target), 168)).collect()
    }

    /// Smallest angle of the triangle, degrees.
    fn min_angle(p: &[Point]) -> f64 {
        (0..3)
            .map(|i| {
                let (a, b, c) = (p[i], p[(i + 1) % 3], p[(i + 2) % 3]);
                let (u, v) = (b - a, c - a);
                (u.dot(v) / (u.norm() * v.norm())).clamp(-1.0, 1.0).acos().to_degrees()
            })
            .fold(180.0, f64::min)
    }

    proptest! {
        #![proptest_config(common::proptest_config(2000))]

        /// Without noise the multi-start WLS recovers the target of any non-degenerate 3-AP
        /// geometry (smallest angle ≥ 2°, target ≥ 1 m from every AP) to 1e-6 m.
        #[test]
        fn noise_free_multistart_is_exact(coords in proptest::collection::vec(0.0..200.0f64, 8)) {
            let aps: Vec<Point> = coords[..6].chunks(2).map(|c| Point::new(c[0], c[1])).collect();
            let target = Point::new(coords[6], coords[7]);
            prop_assume!(min_angle(&aps) >= 2.0);
            prop_assume!(aps.iter().all(|s| s.distance(target) >= 1.0));
            let est = WlsEstimator::new(EstimatorParams::default(), Area::new(200.0, 200.0));
            let e = est.estimate(&aps, &exact_reports(&aps, target), None).unwrap();
            prop_assert!(e.position().distance(target) < 1e-6, "{:?} vs {:?}", e.position(), target);
        }
    }

    #[test]
    fn single_start_variants_land_in_mirror_solutions() {
        // noise-free reports of a random non-collinear 3-subset of a random deployment, as in
        // iteration 0 of Algorithm 1: how often does each start policy miss by more than 1 m?
        let s = Scenario::default();
        let mut r = rng(17);
        let n = 4000;
        let policies = [
            StartKind::MultiStart,
            StartKind::AreaCentre,
            StartKind::Centroid,
            StartKind::LinearLs,
            StartKind::Previous,
        ];
        let mut misses = [0usize; 5];
        for _ in 0..n {
            let d = Deployment::random(&s.deployment, &mut r);
            let subset = isac::selection::random_subset(&d.aps, 3, 1e-12, &mut r).unwrap();
            let aps: Vec<Point> = subset.iter().map(|&i| d.aps[i]).collect();
            let reports = exact_reports(&aps, d.target);
            let random_point = Point::new(200.0 * r.random::<f64>(), 200.0 * r.random::<f64>());
            for (k, &start) in policies.iter().enumerate() {
                let est =
                    WlsEstimator::new(EstimatorParams { start, ..Default::default() }, s.deployment.area());
                let e = est.estimate(&aps, &reports, Some(random_point)).unwrap();
                if e.position().distance(d.target) > 1.0 {
                    misses[k] += 1;
                }
            }
        }
        let rate = |k: usize| misses[k] as f64 / n as f64;
        for (k, p) in policies.iter().enumerate() {
            println!("{p:?}: mirror-solution rate {:.2} %", 100.0 * rate(k));
        }
        assert_eq!(misses[0], 0, "the multi-start WLS never misses without noise");
        assert_eq!(misses[3], 0, "the linearised LS start is exact without noise");
        // docs/model.md: a fixed single start lands in a wrong minimum in 20-45 % of trials
        for k in [1, 2, 4] {
            assert!(rate(k) > 0.05 && rate(k) < 0.6, "{:?}: {}", policies[k], rate(k));
        }
    }
}
