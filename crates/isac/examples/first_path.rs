//! The first-path delay estimators measured on single links (docs/multipath.md):
//!
//! 1. flat AWGN at high SNR: each estimator's range RMSE against √CRLB (the windowed one also
//!    against its taper's computed loss), M = 1 and 8, and the SNR below which outliers begin;
//! 2. resolution: how often the first of two paths Δτ apart, the second 13.4 dB stronger, is
//!    found, against Δτ·B;
//! 3. per-link bias and RMSE under TDL-A and TDL-D at 10/30/100 ns on 20, 100 and 400 MHz;
//! 4. the peak estimator's wrapped ranges: the share of the ranges of near and far APs beyond
//!    the causal window under TDL-A and TDL-D;
//! 5. the report variance against the errors in a factory hall's LOS links, per InF
//!    sub-scenario: E[z²] and the share of z² beyond χ²₁'s 0.999 quantile, z² = error²/variance,
//!    for the noise-only variance and the one that knows the multipath (docs/factory.md).
//!
//! `cargo run --release -p isac --example first_path [-- --trials N] [--part 1|2|3|4|5]`

// a measurement program on layouts it builds itself: a failed layout is a bug, shown by the panic
#![allow(clippy::expect_used)]

use isac::bounds::crlb_range_toa;
use isac::bounds::crlb_range_toa_report;
use isac::channel::tdl::Tap;
use isac::params::{
    FadingKind, InfSubscenario, LosMode, PilotKind, Ranging, Taper, TdlProfile, ToaEstimatorKind, ToaVariance,
};
use isac::scenario::Scenario;
use isac::sensing::echo::EchoChannel;
use isac::sensing::toa::taper_variance_ratio;
use isac::sensing::{EchoScratch, Look, Sensor};
use isac::units::SPEED_OF_LIGHT;
use isac::weights::WeightModel;
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// An estimator of the tables: its kind, taper and MUSIC's decimation.
#[derive(Clone, Copy)]
struct Estimator {
    name: &'static str,
    kind: ToaEstimatorKind,
    taper: Taper,
    /// MUSIC's and ESPRIT's decimation (None: the default, two sub-combs of 84 on one RB's comb).
    decimation: Option<u32>,
}

const fn estimator(name: &'static str, kind: ToaEstimatorKind, taper: Taper) -> Estimator {
    Estimator { name, kind, taper, decimation: None }
}

const ESTIMATORS: [Estimator; 8] = [
    estimator("peak", ToaEstimatorKind::Peak, Taper::Hann),
    estimator("first path", ToaEstimatorKind::FirstPath, Taper::Hann),
    estimator("windowed (Hann)", ToaEstimatorKind::WindowedFirstPath, Taper::Hann),
    estimator("windowed (Blackman)", ToaEstimatorKind::WindowedFirstPath, Taper::Blackman),
    estimator("MUSIC (MDL)", ToaEstimatorKind::Music, Taper::Hann),
    Estimator {
        name: "MUSIC (MDL), one comb",
        kind: ToaEstimatorKind::Music,
        taper: Taper::Hann,
        decimation: Some(1),
    },
    estimator("ESPRIT (MDL)", ToaEstimatorKind::Esprit, Taper::Hann),
    Estimator {
        name: "ESPRIT (MDL), one comb",
        kind: ToaEstimatorKind::Esprit,
        taper: Taper::Hann,
        decimation: Some(1),
    },
];

fn comb(carrier: Option<u32>) -> Scenario {
    let mut s = Scenario::default();
    s.sensing.ranging = Ranging::Toa;
    s.sensing.pilots = PilotKind::Comb;
    s.sensing.comb_symbols = 1;
    if let Some(mu) = carrier {
        s.radio.numerology = Some(mu);
        s.follow_numerology(|_| false);
    }
    s
}

fn sensor(s: &Scenario, e: Estimator, threshold_db: f64) -> Sensor {
    let mut s = s.clone();
    s.sensing.toa_estimator = e.kind;
    s.sensing.toa_window = e.taper;
    s.sensing.music_decimation = e.decimation;
    s.sensing.first_path_threshold_db = threshold_db;
    Sensor::new(&s)
}

/// The range errors of `n` echoes at range `d`.
fn errors(sensor: &Sensor, d: f64, rbs: u32, n: usize, seed: u64) -> Vec<f64> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut scratch = EchoScratch::default();
    (0..n)
        .map(|_| {
            let (r, _) = sensor.measure_echo(0, d, rbs, &mut rng, &mut scratch).expect("a valid layout");
            r.toa.expect("ToA ranging").range_m - d
        })
        .collect()
}

fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|e| e * e).sum::<f64>() / x.len() as f64).sqrt()
}

/// The range at which the total echo SNR over the layout's REs and M antennas is `snr_db`.
fn range_at_snr(sensor: &Sensor, res: u64, snr_db: f64) -> f64 {
    let per_re = 10f64.powf(snr_db / 10.0) / (res as f64 * f64::from(sensor.antennas));
    sensor.link.range_from_power(sensor.link.noise_w * per_re)
}

fn part_awgn(trials: usize) {
    println!("## 1. Flat AWGN at high SNR (comb L = 1, 1 RB, 20 MHz; total SNR 30 dB)\n");
    println!("| estimator | M | RMSE/√CRLB | predicted | outliers begin below (total SNR, dB) |");
    println!("|---|---|---|---|---|");
    for m in [1u32, 8] {
        let mut s = comb(None);
        s.channel.fading = FadingKind::Awgn;
        s.channel.antennas = m;
        for e in ESTIMATORS {
            let sn = sensor(&s, e, 10.0);
            let layout = sn.layout(1).expect("layout");
            let d = range_at_snr(&sn, layout.res(), 30.0);
            let crlb = crlb_range_toa(&sn.link, d, f64::from(m), layout.frequency_spread_hz2()).sqrt();
            let ratio = rms(&errors(&sn, d, 1, trials, 11)) / crlb;
            let predicted = match e.kind {
                ToaEstimatorKind::WindowedFirstPath => {
                    format!("{:.3}", taper_variance_ratio(e.taper, layout.subcarriers as usize).sqrt())
                }
                ToaEstimatorKind::Music => "≈1.32 (the smoothing's loss)".into(),
                ToaEstimatorKind::Esprit => "1 to 1.32 (no closed form here)".into(),
                _ => "1".into(),
            };
            // the outlier threshold: the highest total SNR (2 dB steps) at which more than
            // 1 % of the ranges miss by more than 5 times the high-SNR RMSE
            let mut threshold = None;
            for snr in (0..=30).rev().step_by(2) {
                let d = range_at_snr(&sn, layout.res(), snr as f64);
                let crlb = crlb_range_toa(&sn.link, d, f64::from(m), layout.frequency_spread_hz2()).sqrt();
                let errs = errors(&sn, d, 1, trials.min(2000), 12 + snr as u64);
                let out = errs.iter().filter(|x| x.abs() > 5.0 * ratio * crlb).count();
                if out as f64 > 0.01 * errs.len() as f64 {
                    threshold = Some(snr);
                    break;
                }
            }
            let threshold = threshold.map_or("below 0".to_string(), |t| format!("{t}"));
            println!("| {} | {m} | {ratio:.3} | {predicted} | {threshold} |", e.name);
        }
    }
    println!();
}

fn part_resolution(trials: usize) {
    println!(
        "## 2. Resolution: two paths Δτ apart, the second 13.4 dB stronger (comb L = 1, 20 MHz, M = 1, D = 20 dB)\n"
    );
    let s = comb(None);
    let probe = Sensor::new(&s);
    let layout = probe.layout(1).expect("layout");
    // B, the span of the comb
    let b = f64::from(layout.subcarriers) * layout.step_hz();
    print!("| estimator |");
    let spans = [0.5, 1.0, 1.5, 2.0, 4.0];
    for x in spans {
        print!(" Δτ·B = {x} |");
    }
    println!("\n|---|---|---|---|---|---|");
    for e in ESTIMATORS {
        print!("| {} |", e.name);
        for x in spans {
            let dt = x / b;
            let mut sn = sensor(&s, e, 20.0);
            let strong = 10f64.powf(13.4 / 20.0);
            sn.echo_channel = EchoChannel::Tdl(vec![
                Tap { delay_s: 0.0, amplitude: 1.0, specular: true },
                Tap { delay_s: dt, amplitude: strong, specular: true },
            ]);
            let d = range_at_snr(&sn, layout.res(), 40.0);
            let half = SPEED_OF_LIGHT * dt / 4.0;
            let errs = errors(&sn, d, 1, trials, 21);
            let hit = errs.iter().filter(|x| x.abs() < half).count() as f64 / errs.len() as f64;
            print!(" {hit:.3} |");
        }
        println!();
    }
    println!("\n(detected: the range within half the separation of the first path; total SNR 40 dB)\n");
}

fn part_links(trials: usize) {
    println!("## 3. Per-link bias and RMSE (m) under TDL at 30 m, M = 1, comb L = 1 (total SNR ≥ 40 dB)\n");
    println!("| profile | DS (ns) | carrier | RBs | estimator | D (dB) | bias | RMSE | median abs |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for (mu, label) in [(None, "20 MHz"), (Some(1), "100 MHz"), (Some(3), "400 MHz")] {
        for profile in [TdlProfile::A, TdlProfile::D] {
            for ds in [10.0, 30.0, 100.0] {
                let mut s = comb(mu);
                s.channel.fading = FadingKind::Tdl;
                s.channel.tdl_profile = profile;
                s.channel.delay_spread_ns = ds;
                // the fewest RBs whose unambiguous delay holds the area and the channel
                let rbs = (1..=32)
                    .find(|&r| {
                        s.validate_pilots(r).is_ok()
                            && s.pilot_layout(r).is_ok_and(|l| l.unambiguous_delay_s() > s.max_delay_s())
                    })
                    .unwrap_or(1);
                for e in ESTIMATORS.into_iter().filter(|e| e.decimation.is_none()) {
                    for threshold in [10.0, 20.0] {
                        if e.kind == ToaEstimatorKind::Peak && threshold > 10.0 {
                            continue;
                        }
                        let sn = sensor(&s, e, threshold);
                        let errs = errors(&sn, 30.0, rbs, trials, 31);
                        let bias = errs.iter().sum::<f64>() / errs.len() as f64;
                        let mut abs: Vec<f64> = errs.iter().map(|x| x.abs()).collect();
                        abs.sort_by(f64::total_cmp);
                        let median = abs[abs.len() / 2];
                        println!(
                            "| TDL-{profile:?} | {ds} | {label} | {rbs} | {} | {threshold} | {bias:.3} | {:.3} | {median:.3} |",
                            e.name,
                            rms(&errs)
                        );
                    }
                }
            }
        }
    }
    println!();
}

fn part_wrapped(trials: usize) {
    println!(
        "## 4. The peak estimator's wrapped ranges (comb L = 1, 1 RB, 20 MHz: period 1427.6 m; M = 1, 30 ns)\n"
    );
    println!("| profile | range (m) | beyond the causal window | beyond 400 m | median abs error (m) |");
    println!("|---|---|---|---|---|");
    for profile in [TdlProfile::A, TdlProfile::D] {
        let mut s = comb(None);
        s.channel.fading = FadingKind::Tdl;
        s.channel.tdl_profile = profile;
        s.channel.delay_spread_ns = 30.0;
        let sn = sensor(&s, ESTIMATORS[0], 10.0);
        let lobe = sn.layout(1).expect("layout").main_lobe_s();
        // the window's reach, with the refinement of its last grid point (a quarter lobe on)
        let reach = SPEED_OF_LIGHT * (s.max_delay_s() + 1.25 * lobe) / 2.0;
        for d in [0.5, 2.0, 10.0, 30.0, 100.0, 250.0] {
            let errs = errors(&sn, d, 1, trials, 41);
            let share =
                |limit: f64| errs.iter().filter(|e| *e + d > limit).count() as f64 / errs.len() as f64;
            let mut abs: Vec<f64> = errs.iter().map(|x| x.abs()).collect();
            abs.sort_by(f64::total_cmp);
            println!(
                "| TDL-{profile:?} | {d} | {:.2} % | {:.2} % | {:.3} |",
                100.0 * share(reach),
                100.0 * share(400.0),
                abs[abs.len() / 2]
            );
        }
    }
    println!();
}

/// z² of the LOS links of a hall: (E[z²], the share beyond the quantile) for the noise-only
/// variance and for the multipath one.
fn part_variance(trials: usize) {
    const CHI2_1_999: f64 = 10.827_566_170_662_733;
    println!(
        "## 5. Report variance against the error in a factory hall's LOS links (120 × 60 m, 100 MHz, comb, 2 RBs)\n"
    );
    println!(
        "(z² = (r̂ − d)²/v, d uniform in 2…80 m; for a Gaussian error E[z²] = 1, the median 0.455 and 0.001 \
         beyond χ²₁'s 0.999 quantile 10.83. In LOS, DL's links are SL's and DH's are SH's: the \
         sub-scenarios differ in blockage and NLOS loss, and low and high in the heights.)\n"
    );
    println!(
        "| sub-scenario | estimator | noise: median z² | beyond | multipath: E[z²] | median z² | beyond | median √v_mp (m) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for sub in [InfSubscenario::Sl, InfSubscenario::Sh] {
        for e in [ESTIMATORS[2], ESTIMATORS[4], ESTIMATORS[6]] {
            let mut s = Scenario::default();
            s.sensing.ranging = Ranging::Toa;
            s.sensing.pilots = PilotKind::Comb;
            s.radio.numerology = Some(1);
            s.follow_numerology(|_| false);
            s.deployment.area_width_m = 120.0;
            s.deployment.area_height_m = 60.0;
            s.channel.fading = FadingKind::Inf;
            s.channel.inf_subscenario = sub;
            s.channel.inf_los = LosMode::Los;
            s.sensing.echo_features = true;
            s.estimator.toa_variance = ToaVariance::Multipath;
            s.sensing.toa_estimator = e.kind;
            s.sensing.toa_window = e.taper;
            let sn = Sensor::new(&s);
            let hall = s.hall().expect("an InF hall");
            let weights = WeightModel::new(&s).expect("valid weights");
            let noise_only =
                WeightModel::new(&Scenario { estimator: Default::default(), ..s.clone() }).expect("valid");
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(51);
            let mut scratch = EchoScratch::default();
            let (mut z_noise, mut z_mp, mut sd) = (Vec::new(), Vec::new(), Vec::new());
            for _ in 0..trials {
                let d2 = 2.0 + 78.0 * rand::RngExt::random::<f64>(&mut rng);
                let link = hall.draw_link(d2, &mut rng);
                let d = hall.range_3d(d2);
                let (r, _) = sn
                    .measure_echo_link(0, Look::broadside(d), Some(&link), 2, &mut rng, &mut scratch)
                    .expect("a valid layout");
                let toa = r.toa.expect("ToA ranging");
                let bound = crlb_range_toa_report(&sn.link, toa.range_m, r.samples, toa.rms_bandwidth_hz);
                let err2 = (toa.range_m - d).powi(2);
                z_noise.push(err2 / noise_only.toa_variance(bound, &r));
                z_mp.push(err2 / weights.toa_variance(bound, &r));
                sd.push(r.features.map_or(0.0, |f| f.multipath_variance_m2).sqrt());
            }
            let mean = |z: &[f64]| z.iter().sum::<f64>() / z.len() as f64;
            let beyond = |z: &[f64]| z.iter().filter(|&&x| x > CHI2_1_999).count() as f64 / z.len() as f64;
            let median = |z: &mut Vec<f64>| {
                z.sort_by(f64::total_cmp);
                z[z.len() / 2]
            };
            println!(
                "| InF-{} | {} | {:.1} | {:.4} | {:.2} | {:.3} | {:.4} | {:.3} |",
                sub.name().to_uppercase(),
                e.name,
                median(&mut z_noise.clone()),
                beyond(&z_noise),
                mean(&z_mp),
                median(&mut z_mp.clone()),
                beyond(&z_mp),
                median(&mut sd)
            );
        }
    }
    println!();
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let value = |flag: &str| args.iter().position(|a| a == flag).and_then(|i| args.get(i + 1)).cloned();
    let trials: usize = value("--trials").and_then(|t| t.parse().ok()).unwrap_or(4000);
    let part: Option<u32> = value("--part").and_then(|p| p.parse().ok());
    if part.is_none_or(|p| p == 1) {
        part_awgn(trials);
    }
    if part.is_none_or(|p| p == 2) {
        part_resolution(trials);
    }
    if part.is_none_or(|p| p == 3) {
        part_links(trials);
    }
    if part.is_none_or(|p| p == 4) {
        part_wrapped(trials);
    }
    if part.is_none_or(|p| p == 5) {
        part_variance(trials);
    }
}
