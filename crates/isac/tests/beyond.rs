//! Validation beyond the paper (docs/beyond.md): ToA ranging against its Cramér–Rao bound, the
//! ratio of the layouts' accuracies against their RMS bandwidths, the outlier threshold, the
//! multipath bias of the delay estimators, and the fading moments of RSS ranges against
//! simulation. Fixed seeds; tolerances from the estimators' own standard errors. Run with
//! `cargo test --release -p isac --test beyond -- --nocapture` to see the measured values.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

mod common;

use common::{ks_two_sample, ks_two_sample_critical};
use isac::bounds::{crlb_range_toa, fading_inverse_moment, rss_fading_moments};
use isac::channel::Fading;
use isac::params::{FadingKind, PilotKind, Ranging, TdlProfile, ToaEstimatorKind};
use isac::scenario::Scenario;
use isac::sensing::{EchoScratch, Sensor};
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

fn rng(seed: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(seed)
}

/// A sensor with ToA ranging on `pilots` (`l` symbols per subcarrier of a comb).
fn toa_sensor(fading: FadingKind, antennas: u32, pilots: PilotKind, l: u32) -> Sensor {
    let mut s = Scenario::default();
    s.channel.fading = fading;
    s.channel.antennas = antennas;
    s.sensing.ranging = Ranging::Toa;
    s.sensing.pilots = pilots;
    s.sensing.comb_symbols = l;
    Sensor::new(&s)
}

/// `n` ToA ranges of an AP at range `d` (one RB of pilots) and whether each was an outlier.
fn toa_ranges(s: &Sensor, d: f64, n: usize, seed: u64) -> (Vec<f64>, usize) {
    let mut r = rng(seed);
    let mut scratch = EchoScratch::default();
    let mut outliers = 0;
    let ranges = (0..n)
        .map(|_| {
            let (report, ev) = s.measure_echo(0, d, 1, &mut r, &mut scratch).unwrap();
            outliers += usize::from(ev.toa_outlier);
            report.toa.unwrap().range_m
        })
        .collect();
    (ranges, outliers)
}

fn rmse(xs: &[f64], truth: f64) -> f64 {
    (xs.iter().map(|x| (x - truth).powi(2)).sum::<f64>() / xs.len() as f64).sqrt()
}

fn mean_se(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (v / n).sqrt())
}

mod toa {
    use super::*;

    /// RMSE / √CRLB of the ToA range under AWGN at `d` with one RB of pilots.
    fn ratio(pilots: PilotKind, m: u32, d: f64, n: usize) -> (f64, f64) {
        let s = toa_sensor(FadingKind::Awgn, m, pilots, 1);
        let layout = s.layout(1).unwrap();
        let (ranges, _) = toa_ranges(&s, d, n, 17 + m as u64);
        let bound = crlb_range_toa(&s.link, d, m as f64, layout.frequency_spread_hz2()).sqrt();
        (rmse(&ranges, d), bound)
    }

    #[test]
    fn range_rmse_attains_the_toa_crlb_at_high_snr() {
        // docs/beyond.md: var(d̂) ≥ c²σ²/(32π² Σ|b_m|² S_f); the sample RMSE of n draws has a
        // relative standard error of 1/√(2n) = 1.1 % at n = 4000
        let n = 4000;
        for pilots in [PilotKind::Contiguous, PilotKind::Comb] {
            for m in [1u32, 8] {
                for d in [30.0, 60.0] {
                    let (rmse, bound) = ratio(pilots, m, d, n);
                    println!(
                        "{pilots:?}, M = {m}, d = {d} m: RMSE {rmse:.5} m, sqrt(CRLB) {bound:.5} m, ratio {:.4}",
                        rmse / bound
                    );
                    assert!((rmse / bound - 1.0).abs() < 0.10, "{pilots:?} M = {m} d = {d}");
                }
            }
        }
    }

    #[test]
    fn the_layouts_accuracies_are_in_the_ratio_of_their_rms_bandwidths() {
        // the same REs, the same SNR: RMSE_contiguous / RMSE_comb = β_comb / β_contiguous
        let n = 4000;
        let d = 40.0;
        let layout = |p| toa_sensor(FadingKind::Awgn, 1, p, 1).layout(1).unwrap();
        let expected =
            layout(PilotKind::Comb).rms_bandwidth_hz() / layout(PilotKind::Contiguous).rms_bandwidth_hz();
        let (contiguous, _) = ratio(PilotKind::Contiguous, 1, d, n);
        let (comb, _) = ratio(PilotKind::Comb, 1, d, n);
        let measured = contiguous / comb;
        // each RMSE has a relative SE of 1/√(2n); their ratio √2 times that
        let se = (1.0f64 / n as f64).sqrt();
        println!(
            "RMSE contiguous / comb = {contiguous:.4} / {comb:.6} = {measured:.2}; β ratio {expected:.2} (±{:.1} %)",
            100.0 * se
        );
        assert!((measured / expected - 1.0).abs() < 4.0 * se);
    }

    #[test]
    fn outliers_rise_as_the_snr_falls() {
        // comb L = 1, M = 1, AWGN: the total SNR R·a²/σ² from 30 dB down to 6 dB. Above the
        // threshold the estimate stays on the main lobe; below it, it jumps to noise peaks.
        let s = toa_sensor(FadingKind::Awgn, 1, PilotKind::Comb, 1);
        let n = 3000;
        let mut rates = Vec::new();
        for snr_db in [30.0, 20.0, 16.0, 14.0, 12.0, 10.0, 8.0, 6.0] {
            let snr_re = 10f64.powf(snr_db / 10.0) / 168.0;
            let d = (s.link.radar_constant / (s.link.noise_w * snr_re)).powf(0.25);
            let (_, outliers) = toa_ranges(&s, d, n, 3);
            let rate = outliers as f64 / n as f64;
            println!("total SNR {snr_db:4.1} dB (d = {d:6.1} m): outlier rate {rate:.4}");
            rates.push((snr_db, rate));
        }
        assert_eq!(rates[0].1, 0.0, "no outlier at 30 dB");
        assert!(rates[rates.len() - 1].1 > 0.3, "most estimates are outliers at 6 dB");
        for w in rates.windows(2) {
            // non-decreasing as the SNR falls, up to 3 binomial standard errors
            let se = (w[0].1.max(w[1].1).max(1.0 / n as f64) / n as f64).sqrt();
            assert!(w[1].1 >= w[0].1 - 3.0 * se, "{w:?}");
        }
        let threshold = rates.iter().find(|(_, r)| *r > 0.1).map(|(s, _)| *s).unwrap();
        println!("threshold (outlier rate above 10 %): {threshold} dB of total SNR");
        assert!((8.0..=16.0).contains(&threshold));
    }

    #[test]
    fn multipath_biases_the_peak_and_the_first_path_estimator_reduces_it() {
        // comb L = 1 at 30 m (high SNR). TDL-A (NLOS): the peak of Λ lies at the later,
        // stronger paths, so the range is too long; the earliest peak within 10 dB is earlier
        // (but not at the direct echo, 13.4 dB below the strongest tap). TDL-D (LOS): the first
        // path is the strongest, and both estimators stay within centimetres.
        let n = 1500;
        let d = 30.0;
        for (profile, ds_ns) in [
            (TdlProfile::A, 10.0),
            (TdlProfile::A, 30.0),
            (TdlProfile::A, 100.0),
            (TdlProfile::D, 30.0),
            (TdlProfile::D, 100.0),
        ] {
            let mut biases = Vec::new();
            for estimator in [ToaEstimatorKind::Peak, ToaEstimatorKind::FirstPath] {
                let mut sc = Scenario::default();
                sc.channel.fading = FadingKind::Tdl;
                sc.channel.tdl_profile = profile;
                sc.channel.delay_spread_ns = ds_ns;
                sc.sensing.ranging = Ranging::Toa;
                sc.sensing.pilots = PilotKind::Comb;
                sc.sensing.toa_estimator = estimator;
                let s = Sensor::new(&sc);
                let (ranges, _) = toa_ranges(&s, d, n, 5);
                let errors: Vec<f64> = ranges.iter().map(|r| r - d).collect();
                let (bias, se) = mean_se(&errors);
                println!("TDL-{profile:?}, DS {ds_ns} ns, {estimator:?}: bias {bias:.3} ± {se:.3} m");
                biases.push((bias, se));
            }
            let (peak, first) = (biases[0], biases[1]);
            match profile {
                TdlProfile::A => {
                    assert!(peak.0 > 4.0 * peak.1, "TDL-A {ds_ns} ns: the peak estimator's bias is positive");
                    assert!(
                        first.0 < peak.0 - 4.0 * (peak.1 + first.1),
                        "TDL-A {ds_ns} ns: first path reduces it"
                    );
                }
                _ => assert!(peak.0.abs() < 0.05 && first.0.abs() < 0.05, "TDL-{profile:?} {ds_ns} ns"),
            }
        }
    }
}

mod position_error_bound {
    use super::*;
    use isac::bounds::crlb_range;
    use isac::edge_server::ServerModel;
    use isac::geometry::Point;
    use isac::information::position_error_bound_with;

    #[test]
    fn wls_rmse_approaches_the_peb_of_each_ranging_at_high_snr() {
        // three APs 25-40 m from a fixed target, AWGN: the WLS with the ranging's weights
        // against √tr(J⁻¹) of that ranging's bounds (ToA contiguous and comb, hybrid comb)
        let target = Point::new(100.0, 100.0);
        let aps = [Point::new(130.0, 100.0), Point::new(85.0, 125.0), Point::new(80.0, 72.0)];
        let n = 4000;
        for (ranging, pilots) in [
            (Ranging::Toa, PilotKind::Contiguous),
            (Ranging::Toa, PilotKind::Comb),
            (Ranging::Hybrid, PilotKind::Comb),
        ] {
            let mut sc = Scenario::default();
            sc.sensing.ranging = ranging;
            sc.sensing.pilots = pilots;
            let s = Sensor::new(&sc);
            let model = ServerModel::new(&sc).unwrap();
            let server = model.server(&aps, &[]);
            let mut r = rng(13);
            let mut scratch = EchoScratch::default();
            let mut sq = 0.0;
            for _ in 0..n {
                let reports: Vec<_> = (0..3)
                    .map(|i| s.measure_echo(i, aps[i].distance(target), 1, &mut r, &mut scratch).unwrap().0)
                    .collect();
                sq += server.localize(&reports, None).unwrap().position().distance(target).powi(2);
            }
            let rmse = (sq / n as f64).sqrt();
            let beta = s.layout(1).unwrap().rms_bandwidth_hz();
            let peb = position_error_bound_with(&aps, target, |d| crlb_range(ranging, &s.link, d, 168, beta))
                .unwrap();
            // relative std of the RMSE ≈ 1/√(2n) = 1.1 %
            println!("{ranging:?} {pilots:?}: WLS RMSE {rmse:.6} m, PEB {peb:.6} m, ratio {:.4}", rmse / peb);
            assert!((rmse / peb - 1.0).abs() < 0.10, "{ranging:?} {pilots:?}");
        }
    }
}

mod fading_moments {
    use super::*;

    /// `n` draws of G^(−1/4) = d̂/d (noise-free RSS range) with G = (1/M) Σ|α_m|².
    fn ratios(fading: &Fading, m: u32, n: usize, seed: u64) -> Vec<f64> {
        let mut r = rng(seed);
        (0..n)
            .map(|_| {
                let g = (0..m).map(|_| fading.sample(&mut r).norm_sq()).sum::<f64>() / m as f64;
                g.powf(-0.25)
            })
            .collect()
    }

    #[test]
    fn the_rss_fading_moments_match_simulation() {
        // E[d̂/d] = E[G^(−1/4)] within 4 SE, for Rayleigh and Rician(7), M = 1, 4, 16. The
        // variance E[G^(−1/2)] − E[G^(−1/4)]² within 4 SE of the sample variance where that SE
        // exists (E[G^(−1)] < ∞, i.e. M ≥ 2); for M = 1 its fourth moment is infinite, so the
        // whole law is checked instead (KS against draws of the closed form's quantiles).
        let n = 200_000;
        for (fading, kind) in
            [(Fading::Rayleigh, FadingKind::Rayleigh), (Fading::Rician { k_factor: 7.0 }, FadingKind::Rician)]
        {
            for m in [1u32, 4, 16] {
                let xs = ratios(&fading, m, n, 100 + m as u64);
                let (mean, var) = rss_fading_moments(kind, 7.0, m).unwrap();
                let (sample_mean, se) = mean_se(&xs);
                let sample_var = xs.iter().map(|x| (x - sample_mean).powi(2)).sum::<f64>() / (n as f64 - 1.0);
                println!(
                    "{kind:?} M = {m}: E[d/d] {mean:.5} vs {sample_mean:.5} ± {se:.5}; Var {var:.5} vs {sample_var:.5}"
                );
                assert!((sample_mean - mean).abs() < 4.0 * se, "{kind:?} M = {m}: mean");
                if m >= 2 {
                    // SE of the sample variance: √((μ₄ − σ⁴)/n) with μ₄ = E[(X − μ)⁴]
                    let mu4 = xs.iter().map(|x| (x - sample_mean).powi(4)).sum::<f64>() / n as f64;
                    let se_var = ((mu4 - sample_var * sample_var) / n as f64).sqrt();
                    assert!((sample_var - var).abs() < 4.0 * se_var, "{kind:?} M = {m}: variance ± {se_var}");
                    // and the fourth moment the SE relies on is finite
                    assert!(fading_inverse_moment(kind, 7.0, m, 1.0).is_some());
                }
            }
        }
        // M = 1 Rayleigh: P(d̂/d ≤ x) = exp(−x⁻⁴), compared through draws of its inverse CDF
        let xs = ratios(&Fading::Rayleigh, 1, 20_000, 9);
        let mut r = rng(10);
        let exact: Vec<f64> = (0..20_000)
            .map(|_| {
                let u: f64 = rand::RngExt::random(&mut r);
                (-u.ln()).powf(-0.25)
            })
            .collect();
        let ks = ks_two_sample(xs, exact);
        println!("Rayleigh M = 1: KS {ks:.4} against exp(-x^-4)");
        assert!(ks < ks_two_sample_critical(20_000, 20_000));
    }
}
