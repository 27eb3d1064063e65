//! Validation of the first-path delay estimators and the wide carriers (docs/multipath.md):
//! each estimator's range RMSE at high SNR against the bound times its known loss (1 for the
//! rectangular spectrum, the taper's computed ratio for the windowed one, the smoothing loss for
//! MUSIC), the causal search (no range before zero or beyond the area, near and far APs), the
//! resolution of two close paths, and the numerology's grid. Fixed seeds; tolerances from the
//! estimators' own standard errors. `cargo test --release -p isac --test multipath -- --nocapture`
//! prints the measured values.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

use isac::bounds::crlb_range_toa;
use isac::channel::tdl::Tap;
use isac::params::{FadingKind, PilotKind, Ranging, Taper, TdlProfile, ToaEstimatorKind};
use isac::scenario::Scenario;
use isac::sensing::echo::EchoChannel;
use isac::sensing::toa::taper_variance_ratio;
use isac::sensing::{EchoScratch, Sensor};
use isac::units::SPEED_OF_LIGHT;
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

fn comb(fading: FadingKind, antennas: u32, estimator: ToaEstimatorKind) -> Scenario {
    let mut s = Scenario::default();
    s.channel.fading = fading;
    s.channel.antennas = antennas;
    s.sensing.ranging = Ranging::Toa;
    s.sensing.pilots = PilotKind::Comb;
    s.sensing.toa_estimator = estimator;
    s
}

/// `n` ToA range errors of an AP at range `d` with `rbs` RBs of pilots.
fn errors(s: &Sensor, d: f64, rbs: u32, n: usize, seed: u64) -> Vec<f64> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut scratch = EchoScratch::default();
    (0..n)
        .map(|_| s.measure_echo(0, d, rbs, &mut rng, &mut scratch).unwrap().0.toa.unwrap().range_m - d)
        .collect()
}

fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|e| e * e).sum::<f64>() / x.len() as f64).sqrt()
}

/// The range at which the echo's total SNR (over the R REs and M antennas) is `snr_db`.
fn range_at_snr(s: &Sensor, res: u64, snr_db: f64) -> f64 {
    let per_re = 10f64.powf(snr_db / 10.0) / (res as f64 * f64::from(s.antennas));
    s.link.range_from_power(s.link.noise_w * per_re)
}

#[test]
fn each_estimator_attains_its_bound_times_its_known_loss_at_high_snr() {
    // AWGN, comb L = 1 (168 subcarriers), total SNR 30 dB. The RMSE estimate of n draws has a
    // relative standard error of about 1/√(2n) (1.6 % at n = 2000): 4 of them is the tolerance.
    let n = 2000;
    let tolerance = 4.0 / (2.0 * n as f64).sqrt();
    for m in [1u32, 8] {
        for (kind, taper) in [
            (ToaEstimatorKind::Peak, Taper::Hann),
            (ToaEstimatorKind::FirstPath, Taper::Hann),
            (ToaEstimatorKind::WindowedFirstPath, Taper::Hann),
            (ToaEstimatorKind::WindowedFirstPath, Taper::Blackman),
            (ToaEstimatorKind::Music, Taper::Hann),
            (ToaEstimatorKind::Esprit, Taper::Hann),
        ] {
            let mut sc = comb(FadingKind::Awgn, m, kind);
            sc.sensing.toa_window = taper;
            let s = Sensor::new(&sc);
            let layout = s.layout(1).unwrap();
            let d = range_at_snr(&s, layout.res(), 30.0);
            let bound = crlb_range_toa(&s.link, d, f64::from(m), layout.frequency_spread_hz2()).sqrt();
            let ratio = rms(&errors(&s, d, 1, n, 5 + u64::from(m))) / bound;
            let expected = match kind {
                ToaEstimatorKind::WindowedFirstPath => taper_variance_ratio(taper, 168).sqrt(),
                // spatial smoothing's loss at P = 2n/3 (docs/multipath.md): var/CRLB ≈ 1.75
                ToaEstimatorKind::Music => 1.75f64.sqrt(),
                _ => 1.0,
            };
            if kind == ToaEstimatorKind::Esprit {
                println!("M = {m}, {kind:?}: RMSE/√CRLB = {ratio:.4} (between 1 and MUSIC's)");
                // no closed form here for ESPRIT's loss (docs/first-path.md): unbiased, it cannot
                // beat the bound, and it loses less than MUSIC's smoothing on a single path
                assert!(ratio > 1.0 - tolerance && ratio < 1.75f64.sqrt() - 0.1, "M = {m}, ESPRIT: {ratio}");
                continue;
            }
            println!("M = {m}, {kind:?} {taper:?}: RMSE/√CRLB = {ratio:.4} (expected {expected:.4})");
            // MUSIC's 1.75 is an approximation of the smoothing loss (an independent simulation
            // gives 1.28-1.35 in RMSE): 3 % more for it
            let band = if kind.uses_subspace() { tolerance + 0.03 } else { tolerance };
            assert!(
                (ratio / expected - 1.0).abs() < band,
                "M = {m}, {kind:?} {taper:?}: {ratio} vs {expected}"
            );
        }
    }
    // the computed losses of the tapers: 1.52× and 1.76× in RMSE
    assert!((taper_variance_ratio(Taper::Hann, 168).sqrt() - 1.52).abs() < 0.01);
    assert!((taper_variance_ratio(Taper::Blackman, 168).sqrt() - 1.76).abs() < 0.01);
}

#[test]
fn every_delay_search_is_causal_for_near_and_far_aps() {
    // TDL-A at 30 ns on the comb L = 1 (1427.6 m unambiguous): before the search was causal,
    // about 2 % of the ranges of APs closer than 13 m came out at 1418-1427 m and far APs
    // returned noise peaks at 900-1400 m (the peak estimator's, until it searched the causal
    // window too: 0.5 % at 0.5 m and 2.1 % at 250 m under TDL-A, 13.8 % at 0.5 m under
    // TDL-D). Now no range lies beyond the area's diagonal plus the channel's tail and one main
    // lobe (and a grid step), for every estimator.
    let cases = [
        (
            TdlProfile::A,
            &[(0.5, 1500), (2.0, 1500), (8.0, 1500), (12.5, 1500), (200.0, 600), (250.0, 600), (280.0, 600)]
                [..],
        ),
        (TdlProfile::D, &[(0.5, 1500), (250.0, 600)][..]),
    ];
    for kind in [
        ToaEstimatorKind::Peak,
        ToaEstimatorKind::FirstPath,
        ToaEstimatorKind::WindowedFirstPath,
        ToaEstimatorKind::Music,
        ToaEstimatorKind::Esprit,
    ] {
        for (profile, distances) in cases {
            let mut sc = comb(FadingKind::Tdl, 1, kind);
            sc.channel.tdl_profile = profile;
            sc.channel.delay_spread_ns = 30.0;
            let s = Sensor::new(&sc);
            let lobe = s.layout(1).unwrap().main_lobe_s();
            // the window: τ_max plus one main lobe, and the refinement of its last grid point may
            // move up to one grid step (a quarter of the main lobe at 2 points per subcarrier) on
            let reach = SPEED_OF_LIGHT * (sc.max_delay_s() + 1.25 * lobe) / 2.0;
            for &(d, n) in distances {
                let ranges: Vec<f64> = errors(&s, d, 1, n, 40).iter().map(|e| e + d).collect();
                let worst = ranges.iter().copied().fold(0.0, f64::max);
                println!(
                    "{kind:?} TDL-{profile:?} at {d} m: largest range {worst:.1} m (window {reach:.1} m)"
                );
                assert!(ranges.iter().all(|&r| r > 0.0 && r <= reach + 1e-9), "{kind:?} at {d} m: {worst}");
                if d < 20.0 {
                    // near APs at high SNR: the range is within the channel's spread of the truth
                    let far = ranges.iter().filter(|&&r| r > 60.0).count();
                    assert_eq!(far, 0, "{kind:?} TDL-{profile:?} at {d} m: {far} ranges beyond 60 m");
                }
            }
        }
    }
}

#[test]
fn music_and_esprit_resolve_two_paths_one_over_the_bandwidth_apart() {
    // two specular paths Δτ = 1/B apart (B the comb's span), the second 13.4 dB stronger, at a
    // total SNR of 40 dB, D = 20 dB: the rectangular and tapered spectra merge them (their main
    // lobe is 2/B wide), MUSIC and ESPRIT separate them. The counts are binomial: a detection rate of
    // 0.99 against one below 0.3 is far beyond their standard errors at n = 400.
    let n = 400;
    let rates: Vec<(ToaEstimatorKind, f64)> = [
        ToaEstimatorKind::FirstPath,
        ToaEstimatorKind::WindowedFirstPath,
        ToaEstimatorKind::Music,
        ToaEstimatorKind::Esprit,
    ]
    .into_iter()
    .map(|kind| {
        let mut sc = comb(FadingKind::Awgn, 1, kind);
        sc.sensing.first_path_threshold_db = 20.0;
        let mut s = Sensor::new(&sc);
        let layout = s.layout(1).unwrap();
        let dt = 1.0 / (f64::from(layout.subcarriers) * layout.step_hz());
        s.echo_channel = EchoChannel::Tdl(vec![
            Tap { delay_s: 0.0, amplitude: 1.0, specular: true },
            Tap { delay_s: dt, amplitude: 10f64.powf(13.4 / 20.0), specular: true },
        ]);
        let d = range_at_snr(&s, layout.res(), 40.0);
        let half = SPEED_OF_LIGHT * dt / 4.0;
        let hits = errors(&s, d, 1, n, 77).iter().filter(|e| e.abs() < half).count();
        (kind, hits as f64 / n as f64)
    })
    .collect();
    println!("{rates:?}");
    assert!(rates[0].1 < 0.3 && rates[1].1 < 0.3, "{rates:?}");
    assert!(rates[2].1 > 0.9 && rates[3].1 > 0.9, "{rates:?}");
}

#[test]
fn the_numerology_sets_the_grid_and_the_frame() {
    // μ = 3 alone: the 400 MHz FR2 carrier of 264 RBs at 120 kHz, 80 slots of 0.125 ms, T_s of
    // one slot, so eq. (1) gives J_max = 80 in a 10 ms frame
    let mut s = Scenario::default();
    s.radio.numerology = Some(3);
    s.follow_numerology(|_| false);
    s.validate().unwrap();
    assert_eq!(s.radio.subcarrier_spacing_hz, 120e3);
    assert_eq!(s.radio.bandwidth_hz, 400e6);
    assert_eq!((s.frame.n_rb, s.frame.slots_per_frame), (264, 80));
    assert_eq!(s.frame.sensing_ms, 0.125);
    assert_eq!(s.frame.j_max().unwrap(), 80);
    // the noise per RE follows Δf: 8 times the paper's (+9.03 dB)
    let paper = Scenario::default().radio.noise_per_re_w();
    assert!((s.radio.noise_per_re_w() / paper - 8.0).abs() < 1e-12);
    // one RB of comb REs spreads over the wider carrier: β ≈ 104.8 MHz for two RBs, and the
    // unambiguous range of one RB's 168 REs shrinks to about 69 m
    let comb1 = isac::pilots::PilotLayout::new(PilotKind::Comb, 1, 1, &s.frame, 120e3).unwrap();
    assert!((comb1.unambiguous_range_m() - 69.4).abs() < 0.1, "{}", comb1.unambiguous_range_m());
    let comb2 = isac::pilots::PilotLayout::new(PilotKind::Comb, 1, 2, &s.frame, 120e3).unwrap();
    assert!((comb2.rms_bandwidth_hz() / 104.8e6 - 1.0).abs() < 0.01, "{}", comb2.rms_bandwidth_hz());
    // μ = 1 at 100 MHz: 273 RBs. One RB of comb REs: 168 subcarriers 19 apart, β = 27.6 MHz and
    // 263 m; two RBs: 336 subcarriers 9 apart (the largest whole spacing on 3276), β = 26.2 MHz
    // and 555 m; at 400 MHz seven RBs: 1176 subcarriers 2 apart, β = 81.5 MHz and 625 m
    let mut s1 = Scenario::default();
    s1.radio.numerology = Some(1);
    s1.follow_numerology(|_| false);
    s1.validate().unwrap();
    assert_eq!((s1.frame.n_rb, s1.frame.slots_per_frame), (273, 20));
    for (frame, spacing, rbs, beta, range) in [
        (&s1.frame, 30e3, 1, 27.64e6, 263.0),
        (&s1.frame, 30e3, 2, 26.19e6, 555.2),
        (&s.frame, 120e3, 1, 104.7e6, 69.4),
        (&s.frame, 120e3, 7, 81.5e6, 624.6),
    ] {
        let c = isac::pilots::PilotLayout::new(PilotKind::Comb, 1, rbs, frame, spacing).unwrap();
        assert!((c.rms_bandwidth_hz() / beta - 1.0).abs() < 0.002, "{rbs} RB: {}", c.rms_bandwidth_hz());
        assert!((c.unambiguous_range_m() - range).abs() < 0.1, "{rbs} RB: {}", c.unambiguous_range_m());
    }
    // what the user gives is kept and checked: 100 RBs of a 400 MHz carrier
    let mut given = Scenario::default();
    given.radio.numerology = Some(3);
    given.frame.n_rb = 100;
    given.follow_numerology(|p| p == "frame.n_rb");
    given.validate().unwrap();
    assert_eq!(given.frame.n_rb, 100);
    // no numerology: nothing changes (the paper)
    let mut paper = Scenario::default();
    paper.follow_numerology(|_| false);
    assert_eq!(paper, Scenario::default());
}
