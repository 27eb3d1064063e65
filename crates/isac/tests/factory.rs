//! Validation of the indoor-factory channel (docs/factory.md) by simulation: the echo's mean
//! power is the radar equation's (E|β|² = 1 over the links' random profiles, the direct echo's
//! share (K/(K+1))² in LOS), the large-scale loss of blocked links, the world's LOS counts and
//! 3-D ranges, and the range bias of blocked links: the first-path estimators late by about
//! c·Δτ, the peak about one delay spread later. Fixed seeds; tolerances from the estimates' own
//! standard errors. `cargo test --release -p isac --test factory -- --nocapture` prints the
//! measured values.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

use isac::channel::inf::Link;
use isac::deployment::Deployment;
use isac::montecarlo::trial_deployment;
use isac::params::{FadingKind, InfSubscenario, LosMode, PilotKind, Ranging, ToaEstimatorKind, ToaVariance};
use isac::report::{RangeSource, SensingPlan};
use isac::scenario::Scenario;
use isac::sensing::echo::{Echo, EchoChannel, EchoSpec, PilotTables, sample_exact};
use isac::sensing::{EchoScratch, Look, Sensor, SimulatedWorld};
use isac::units::SPEED_OF_LIGHT;
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

fn hall_scenario(sub: InfSubscenario, los: LosMode) -> Scenario {
    let mut s = Scenario::default();
    s.channel.fading = FadingKind::Inf;
    s.channel.inf_subscenario = sub;
    s.channel.inf_los = los;
    s.deployment.area_width_m = 120.0;
    s.deployment.area_height_m = 60.0;
    s.sensing.ranging = Ranging::Toa;
    s.sensing.pilots = PilotKind::Comb;
    s
}

fn mean_se(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (v / n).sqrt())
}

fn median(mut x: Vec<f64>) -> f64 {
    x.sort_by(f64::total_cmp);
    x[x.len() / 2]
}

#[test]
fn the_echo_keeps_the_radar_equations_mean_power() {
    // E|β_m(f)|² = E|H_tx|²·E|H_m|² = 1 over the links' profiles and the Rayleigh draws, so the
    // mean echo power is the radar equation's times the link's large-scale factor; in LOS the
    // direct echo (specular both ways) carries (K/(K+1))² of it on average over the links
    for los in [LosMode::Los, LosMode::Nlos] {
        let s = hall_scenario(InfSubscenario::Sl, los);
        let hall = s.hall().unwrap();
        let sensor = Sensor::new(&s);
        let layout = sensor.layout(1).unwrap();
        let tables = PilotTables::new(layout, &EchoChannel::TwoWay(Vec::new()));
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(21);
        let mut echo = Echo::default();
        let (mut gains, mut direct) = (Vec::new(), Vec::new());
        for _ in 0..20_000 {
            let link = hall.draw_link(25.0, &mut rng);
            // the specular ray's K_R/(K_R + 1), squared for both ways, only grows when the
            // clusters 25 dB below the strongest are dropped and the rest renormalised
            if let Some(k_db) = link.k_factor_db {
                let k = 10f64.powf(k_db / 10.0);
                assert!(link.direct_share() >= (k / (k + 1.0)).powi(2) * (1.0 - 1e-12));
            }
            direct.push(link.direct_share());
            let spec = EchoSpec { amplitude: 1.0, tau_s: 1e-7, noise_w: 1e-30, antennas: 2 };
            sample_exact(&mut echo, &tables, &EchoChannel::TwoWay(link.taps), &spec, &mut rng);
            gains.push(echo.channel_gain);
        }
        let (g, se) = mean_se(&gains);
        println!("{los:?}: E|β|² = {g:.4} ± {se:.4}; mean direct share {:.4}", mean_se(&direct).0);
        assert!((g - 1.0).abs() < 4.0 * se, "{los:?}: E|β|² = {g} ± {se}");
        if los == LosMode::Nlos {
            assert!(direct.iter().all(|&d| d == 0.0));
        } else {
            assert!(direct.iter().all(|&d| d > 0.0 && d < 1.0));
        }
    }
}

#[test]
fn the_world_counts_los_reports_and_ranges_in_3d() {
    // a high-AP hall: every report over a link the deployment drew, the LOS count its own, the
    // echo's delay the 3-D round trip (a noise-free comb at 400 MHz-like resolution is not
    // needed: the peak of a LOS link with a strong specular ray lands near 2·d_3D/c)
    let mut s = hall_scenario(InfSubscenario::Sh, LosMode::Drawn);
    s.deployment.n_aps = 12;
    s.selection.k = 3;
    let sensor = Sensor::new(&s);
    let (mut reports, mut los) = (0u32, 0u32);
    for trial in 0..200 {
        let d: Deployment = trial_deployment(&s, 5, 0, trial).unwrap();
        assert_eq!(d.links.len(), d.aps.len());
        let expect = d.links.iter().take(3).filter(|l| l.los).count() as u32;
        let mut world = SimulatedWorld::new(&d, &sensor, Xoshiro256PlusPlus::seed_from_u64(trial));
        let mut out = Vec::new();
        world.sense(&SensingPlan { subset: vec![0, 1, 2], rbs_per_ap: 1 }, &mut out).unwrap();
        let e = world.events[0];
        assert_eq!((e.reports, e.los_reports), (3, expect));
        reports += e.reports;
        los += e.los_reports;
    }
    let fraction = f64::from(los) / f64::from(reports);
    println!("SH: {los} of {reports} reports in LOS ({fraction:.3})");
    assert!(fraction > 0.8, "SH with high APs sees over most clutter: {fraction}");
    // the deployment's links are a stream of their own: the positions are the flat channel's
    let mut flat = s.clone();
    flat.channel.fading = FadingKind::Awgn;
    let (a, b) = (trial_deployment(&s, 5, 0, 7).unwrap(), trial_deployment(&flat, 5, 0, 7).unwrap());
    assert_eq!((a.aps, a.target), (b.aps, b.target));
    assert!(b.links.is_empty());
}

/// ToA range errors (reported range − true 3-D range) of blocked links at `d` m, and the links'
/// c·Δτ, with `kind` on the 100 MHz carrier (μ = 1, 273 RBs, a comb of 2 RBs' REs).
fn nlos_errors(kind: ToaEstimatorKind, d: f64, n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut s = hall_scenario(InfSubscenario::Dl, LosMode::Nlos);
    s.radio.numerology = Some(1);
    s.follow_numerology(|_| false);
    s.sensing.toa_estimator = kind;
    s.sensing.first_path_threshold_db = 20.0;
    s.sensing.toa_window = isac::params::Taper::Hann;
    s.radio.tx_power_dbm = 40.0; // high SNR: the bias is the channel's, not the noise's
    s.validate().unwrap();
    let hall = s.hall().unwrap();
    let sensor = Sensor::new(&s);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(31);
    let mut scratch = EchoScratch::default();
    let (mut errors, mut excess) = (Vec::new(), Vec::new());
    for _ in 0..n {
        let link: Link = hall.draw_link(d, &mut rng);
        let r3 = hall.range_3d(d);
        let look = Look { range_m: r3, bearing_rad: 0.0, axis_rad: 0.0, range_rate_mps: 0.0 };
        let (report, _) = sensor.measure_echo_link(0, look, Some(&link), 2, &mut rng, &mut scratch).unwrap();
        errors.push(report.toa.unwrap().range_m - r3);
        excess.push(SPEED_OF_LIGHT * link.excess_delay_s);
    }
    (errors, excess)
}

#[test]
fn blocked_links_bias_first_paths_by_the_excess_delay_and_the_peak_by_a_delay_spread_more() {
    // at 30 m in InF-DL, every link blocked: the earliest echo is 2Δτ late, so a first-path
    // range is late by about c·Δτ (median 9.5 m); the strongest echo comes about one delay
    // spread (c·DS ≈ 17 m one way at V/S = 4) later still
    let n = 1500;
    let (peak, excess) = nlos_errors(ToaEstimatorKind::Peak, 30.0, n);
    let (first, _) = nlos_errors(ToaEstimatorKind::WindowedFirstPath, 30.0, n);
    let (m_peak, m_first, m_excess) = (median(peak.clone()), median(first.clone()), median(excess.clone()));
    println!(
        "NLOS at 30 m, 100 MHz: median c·Δτ {m_excess:.2} m; median bias: peak {m_peak:.2} m, windowed first path {m_first:.2} m"
    );
    // the median of c·Δτ is 9.49 m (lg Δτ ~ N(−7.5, 0.4)); its sample median within 10 %
    assert!((m_excess / (SPEED_OF_LIGHT * 10f64.powf(-7.5)) - 1.0).abs() < 0.1, "{m_excess}");
    // a first path is never much earlier than the first echo, and late by about c·Δτ
    let early = first.iter().zip(&excess).filter(|(e, x)| **e < **x - 3.0).count() as f64 / n as f64;
    assert!(early < 0.05, "{early} of the first-path ranges are earlier than c·Δτ − 3 m");
    assert!(m_first > 0.9 * m_excess && m_first < m_excess + 10.0, "first path {m_first} vs c·Δτ {m_excess}");
    // the peak is later still, by a delay spread or so
    assert!(m_peak > m_first + 3.0, "peak {m_peak} vs first path {m_first}");
}

/// A change to a scenario, and the parameter its error must name.
type BadCase = (Box<dyn Fn(&mut Scenario)>, &'static str);

#[test]
fn bad_hall_input_names_the_parameter() {
    let cases: Vec<BadCase> = vec![
        (Box::new(|s| s.deployment.ap_height_m = Some(12.0)), "deployment.ap_height_m"),
        (Box::new(|s| s.deployment.target_height_m = Some(-1.0)), "deployment.target_height_m"),
        (Box::new(|s| s.channel.clutter_density = Some(1.0)), "channel.clutter_density"),
        (Box::new(|s| s.channel.clutter_height_m = Some(11.0)), "channel.clutter_height_m"),
        (Box::new(|s| s.channel.hall_height_m = 0.0), "channel.hall_height_m"),
        (Box::new(|s| s.channel.clutter_size_m = Some(-2.0)), "channel.clutter_size_m"),
        (
            Box::new(|s| {
                s.channel.fading = FadingKind::Rayleigh;
                s.deployment.ap_height_m = Some(3.0);
            }),
            "deployment.ap_height_m",
        ),
        (
            Box::new(|s| {
                s.channel.fading = FadingKind::Awgn;
                s.channel.clutter_density = Some(0.3);
            }),
            "channel.clutter_density",
        ),
        // the echo features: from a ToA ranging's delay profile, and used only when reported
        (
            Box::new(|s| {
                s.sensing.echo_features = true;
                s.sensing.ranging = Ranging::Rss;
            }),
            "sensing.echo_features",
        ),
        (Box::new(|s| s.estimator.los_ratio_min = Some(0.3)), "estimator.los_ratio_min"),
        (
            Box::new(|s| {
                s.sensing.echo_features = true;
                s.estimator.los_ratio_min = Some(1.5);
            }),
            "estimator.los_ratio_min",
        ),
        // the multipath variance comes from the echo features, and the selection's use of it
        // from that variance
        (Box::new(|s| s.estimator.toa_variance = ToaVariance::Multipath), "estimator.toa_variance"),
        (
            Box::new(|s| {
                s.sensing.echo_features = true;
                s.selection.reported_multipath = true;
            }),
            "selection.reported_multipath",
        ),
    ];
    for (set, name) in cases {
        let mut s = hall_scenario(InfSubscenario::Sl, LosMode::Drawn);
        set(&mut s);
        let e = s.validate().unwrap_err().to_string();
        assert!(e.contains(name), "{name}: {e}");
    }
    hall_scenario(InfSubscenario::Dh, LosMode::Drawn).validate().unwrap();
}

/// Exact ranges with a 1 cm σ that the reports carry, one AP's range late by `bias` m (a
/// blocked link's excess path).
struct Biased {
    aps: Vec<isac::geometry::Point>,
    target: isac::geometry::Point,
    late_ap: usize,
    bias: f64,
}

impl RangeSource for Biased {
    fn sense(&mut self, plan: &SensingPlan, out: &mut Vec<isac::report::RangeReport>) -> isac::Result<()> {
        for &n in &plan.subset {
            let d = self.aps[n].distance(self.target) + if n == self.late_ap { self.bias } else { 0.0 };
            out.push(isac::report::RangeReport {
                variance_m2: Some(1e-4),
                ..isac::report::RangeReport::rss(n, d, 168)
            });
        }
        Ok(())
    }
}

/// Five APs around a target in a 120 × 60 m hall, no three of them collinear.
fn five_aps() -> (Vec<isac::geometry::Point>, isac::geometry::Point) {
    use isac::geometry::Point;
    let aps = [(10.0, 10.0), (110.0, 15.0), (60.0, 55.0), (15.0, 50.0), (105.0, 45.0)];
    (aps.iter().map(|&(x, y)| Point::new(x, y)).collect(), Point::new(52.0, 31.0))
}

#[test]
fn the_residual_test_and_the_robust_estimators_set_a_late_range_aside() {
    // five APs all sensing, one range 5 m late (500 σ): the paper's WLS is pulled by it; the
    // residual test excludes exactly that AP and lands on the target; Huber and Tukey flag it
    // and come far closer than the WLS
    use isac::edge_server::{Method, ServerModel};
    use isac::params::NlosMode;
    let (aps, target) = five_aps();
    let mut errors = Vec::new();
    for mode in [NlosMode::None, NlosMode::ResidualTest, NlosMode::Huber, NlosMode::Tukey] {
        let mut s = Scenario::default();
        s.deployment.area_width_m = 120.0;
        s.deployment.area_height_m = 60.0;
        s.deployment.n_aps = 5;
        s.selection.k = 5;
        s.estimator.nlos = mode;
        let model = ServerModel::new(&s).unwrap();
        let server = model.server(&aps, &[]);
        let method = Method::benchmark1();
        let mut world = Biased { aps: aps.clone(), target, late_ap: 2, bias: 5.0 };
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let out = server.run(&method, 1, &mut world, &mut rng, false).unwrap();
        let step = &out.steps[0];
        let error = out.estimate.distance(target);
        println!("{}: error {error:.4} m, excluded {:?}", mode.name(), step.excluded);
        match mode {
            NlosMode::None => assert!(step.excluded.is_empty() && error > 0.5),
            NlosMode::ResidualTest => {
                assert_eq!(step.excluded, vec![2]);
                assert!(error < 0.01, "{error}");
                assert_eq!(out.diagnostics.excluded_reports, 1);
            }
            _ => assert!(step.excluded.contains(&2)),
        }
        errors.push(error);
    }
    assert!(errors[2] < 0.5 * errors[0] && errors[3] < 0.5 * errors[0], "{errors:?}");
    // consistent reports pass the residual test untouched
    let mut s = Scenario::default();
    s.deployment.n_aps = 5;
    s.selection.k = 5;
    s.estimator.nlos = NlosMode::ResidualTest;
    let model = ServerModel::new(&s).unwrap();
    let mut world = Biased { aps: aps.clone(), target, late_ap: 2, bias: 0.0 };
    let out = model
        .server(&aps, &[])
        .run(&Method::benchmark1(), 1, &mut world, &mut Xoshiro256PlusPlus::seed_from_u64(1), false)
        .unwrap();
    assert!(out.steps[0].excluded.is_empty() && out.estimate.distance(target) < 1e-3);
}

/// [`Biased`] with angles: every report carries its exact bearing but the late AP's, which is
/// off by `turn` rad (a blocked link's echo comes from elsewhere).
struct BiasedWithAngles {
    ranges: Biased,
    turn: f64,
}

impl RangeSource for BiasedWithAngles {
    fn sense(&mut self, plan: &SensingPlan, out: &mut Vec<isac::report::RangeReport>) -> isac::Result<()> {
        let from = out.len();
        self.ranges.sense(plan, out)?;
        for r in &mut out[from..] {
            let v = self.ranges.target - self.ranges.aps[r.ap];
            let turn = if r.ap == self.ranges.late_ap { self.turn } else { 0.0 };
            r.samples *= 4;
            r.aoa = Some(isac::report::AoaReport {
                bearing_rad: v.y.atan2(v.x) + turn,
                mirror_rad: None,
                angular_information: 4.0,
                endfire_alias: false,
            });
        }
        Ok(())
    }
}

#[test]
fn with_angles_a_blocked_report_is_set_aside_range_and_bearing() {
    // the five APs of the test above with a UCA of 4: AP 2's range 5 m late and its bearing
    // 0.2 rad off; three reports already leave a degree of freedom once one is set aside, so
    // the residual test lands on the target with K = 3 as with K = 5
    use isac::edge_server::{Method, ServerModel};
    use isac::params::NlosMode;
    let (aps, target) = five_aps();
    for (k, subset) in [(5, vec![0, 1, 2, 3, 4]), (3, vec![0, 1, 2])] {
        for mode in [NlosMode::None, NlosMode::ResidualTest, NlosMode::Huber, NlosMode::Tukey] {
            let mut s = Scenario::default();
            s.deployment.area_width_m = 120.0;
            s.deployment.area_height_m = 60.0;
            s.deployment.n_aps = 5;
            s.deployment.array = isac::params::ArrayKind::Uca;
            s.channel.antennas = 4;
            s.sensing.ranging = Ranging::RssAoa;
            s.selection.k = k;
            s.estimator.nlos = mode;
            s.validate().unwrap();
            let model = ServerModel::new(&s).unwrap();
            let axes = vec![0.0; 5];
            let server = model.server(&aps, &axes);
            let mut world = BiasedWithAngles {
                ranges: Biased { aps: aps.clone(), target, late_ap: 2, bias: 5.0 },
                turn: 0.2,
            };
            let method = Method::benchmark1();
            let mut session =
                server.session(&method, 1, &mut Xoshiro256PlusPlus::seed_from_u64(1), false).unwrap();
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
            while let Some(problem) = session.observe(&mut world).unwrap() {
                assert_eq!(problem.bearings.len(), k);
                let est = model.estimator.solve(&problem).unwrap();
                session.conclude(est, &mut rng).unwrap();
            }
            let out = session.finish();
            let step = &out.steps[0];
            assert_eq!(step.subset.len(), subset.len());
            let error = out.estimate.distance(target);
            println!("K = {k}, {}: error {error:.4} m, excluded {:?}", mode.name(), step.excluded);
            match mode {
                NlosMode::None => assert!(step.excluded.is_empty() && error > 0.1, "{error}"),
                NlosMode::ResidualTest => {
                    assert_eq!(step.excluded, vec![2]);
                    assert!(error < 0.01, "{error}");
                }
                // with three reports Huber's down-weighting is not enough (one bad report in
                // three has the leverage to drag it: 5.4 m here); with five it is
                _ if k == 5 => assert!(step.excluded.contains(&2) && error < 0.5, "{error}"),
                _ => {}
            }
        }
    }
}

#[test]
fn the_world_tells_the_exclusions_of_blocked_and_clear_links_apart() {
    // InF-SL, K = 4, the residual test: every report of every occasion is blocked-and-excluded,
    // blocked-and-kept, clear-and-excluded or clear-and-kept, and the edge server's exclusions
    // are the world's excluded ones (the latest occasion is fused alone)
    use isac::edge_server::Method;
    use isac::montecarlo::{PointSpec, RunConfig, run_point};
    use isac::params::NlosMode;
    let mut s = hall_scenario(InfSubscenario::Sl, LosMode::Drawn);
    s.selection.k = 4;
    s.frame.j_max = Some(4);
    s.estimator.nlos = NlosMode::ResidualTest;
    s.radio.numerology = Some(1);
    s.follow_numerology(|_| false);
    let spec = PointSpec::new(s, vec![Method::proposed(2)]);
    let result = run_point(&spec, &RunConfig::new(3, 0, 0..200), &|_| {}).unwrap();
    let counts = result.summaries(&spec).last().unwrap().counts;
    let d = counts.world;
    println!("{counts:?}");
    assert!(d.sensed_reports > 0 && d.los_reports < d.sensed_reports);
    assert_eq!(d.nlos_excluded + d.nlos_kept, d.sensed_reports - d.los_reports);
    assert_eq!(counts.server.excluded_reports, d.nlos_excluded + d.los_excluded);
    assert!(d.los_excluded <= d.los_reports && d.nlos_excluded > 0);
    // the APs' own verdicts, by the first-path ratio of their echoes at 400 MHz, and nothing
    // else: many blocked reports are set aside and few clear ones
    let mut s = spec.scenario.clone();
    s.estimator.nlos = NlosMode::None;
    s.radio.numerology = Some(3);
    s.follow_numerology(|_| false);
    s.sensing.toa_estimator = ToaEstimatorKind::WindowedFirstPath;
    s.sensing.first_path_threshold_db = 20.0;
    s.sensing.echo_features = true;
    s.estimator.los_ratio_min = Some(0.3);
    let spec = PointSpec::new(s, vec![Method::proposed(7)]);
    let result = run_point(&spec, &RunConfig::new(3, 0, 0..200), &|_| {}).unwrap();
    let counts = result.summaries(&spec).last().unwrap().counts;
    let d = counts.world;
    let detection = f64::from(d.nlos_excluded) / f64::from(d.nlos_excluded + d.nlos_kept);
    let false_exclusion = f64::from(d.los_excluded) / f64::from(d.los_reports);
    println!("features at 0.3: {counts:?}: detection {detection:.3}, false exclusion {false_exclusion:.3}");
    assert_eq!(counts.server.excluded_reports, d.nlos_excluded + d.los_excluded);
    // K = 4 keeps a fix of 3: at most one report in four goes per occasion, which caps the
    // detection (1.7 of the 4 are blocked on average here); the classifier alone finds 98 % of
    // the blocked links at 20 m (the test above)
    assert!(detection > 0.35 && false_exclusion < 0.15, "{detection} {false_exclusion}");
}

#[test]
fn the_nlos_options_need_a_report_to_spare() {
    use isac::params::{NlosMode, ReportFusion};
    let mut s = hall_scenario(InfSubscenario::Sl, LosMode::Drawn);
    s.estimator.nlos = NlosMode::Huber;
    let e = s.validate().unwrap_err().to_string();
    assert!(e.contains("estimator.nlos") && e.contains("K >= 4"), "{e}");
    s.estimator.fuse = ReportFusion::All;
    s.validate().unwrap();
    // with angles a report is a range and a bearing: K = 3 leaves a degree of freedom once one
    // is set aside, K = 2 does not
    s.sensing.ranging = Ranging::ToaAoa;
    s.channel.antennas = 4;
    s.estimator.fuse = ReportFusion::Latest;
    s.validate().unwrap();
    s.selection.k = 2;
    let e = s.validate().unwrap_err().to_string();
    assert!(e.contains("estimator.nlos") && e.contains("K >= 3"), "{e}");
}

#[test]
fn los_aware_selection_weighs_by_p_los_and_avoids_the_excluded() {
    use isac::edge_server::{Method, ServerModel};
    use isac::geometry::Point;
    use isac::params::NlosMode;
    use isac::weights::WeightModel;
    // each candidate's variance is divided by P_LOS(d̃): its information is P_LOS·J
    let mut s = hall_scenario(InfSubscenario::Dl, LosMode::Drawn);
    let plain = WeightModel::new(&s).unwrap();
    s.selection.los_aware = isac::params::LosAware::Law;
    let aware = WeightModel::new(&s).unwrap();
    let hall = s.hall().unwrap();
    for d in [1.0, 5.0, 20.0] {
        let (a, b) = (plain.planned_variance(d, 1).unwrap(), aware.planned_variance(d, 1).unwrap());
        assert!((b * hall.p_los(d) / a - 1.0).abs() < 1e-12, "at {d} m: {a} vs {b}");
    }
    // an AP whose range was excluded is not chosen again: six APs, K = 4, AP 2's range late
    let aps: Vec<Point> =
        [(10.0, 10.0), (110.0, 15.0), (60.0, 55.0), (15.0, 50.0), (105.0, 45.0), (60.0, 5.0)]
            .iter()
            .map(|&(x, y)| Point::new(x, y))
            .collect();
    let target = Point::new(52.0, 31.0);
    s.deployment.n_aps = 6;
    s.selection.k = 4;
    s.estimator.nlos = NlosMode::ResidualTest;
    s.sensing.ranging = Ranging::Rss;
    let model = ServerModel::new(&s).unwrap();
    let server = model.server(&aps, &[]);
    let method = Method::proposed(1);
    let mut checked = 0;
    for seed in 0..40 {
        let mut world = Biased { aps: aps.clone(), target, late_ap: 2, bias: 5.0 };
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let out = server.run(&method, 3, &mut world, &mut rng, false).unwrap();
        if out.steps[0].excluded == vec![2] {
            checked += 1;
            assert!(out.steps[1..].iter().all(|st| !st.subset.contains(&2)), "seed {seed}: {:?}", out.steps);
        }
    }
    assert!(checked > 0, "no run excluded AP 2 in its first occasion");
    // and it needs a hall
    let mut flat = Scenario::default();
    flat.selection.los_aware = isac::params::LosAware::Law;
    assert!(flat.validate().unwrap_err().to_string().contains("selection.los_aware"));
}

/// The echo features of `n` links at `d` m in InF-`sub` with the LOS state forced, on the
/// 400 MHz carrier (μ = 3, a comb of 7 RBs' REs), the windowed first path at D = 20 dB.
fn features(sub: InfSubscenario, los: LosMode, d: f64, n: usize) -> Vec<isac::report::EchoFeatures> {
    let mut s = hall_scenario(sub, los);
    s.radio.numerology = Some(3);
    s.follow_numerology(|_| false);
    s.sensing.toa_estimator = ToaEstimatorKind::WindowedFirstPath;
    s.sensing.first_path_threshold_db = 20.0;
    s.sensing.echo_features = true;
    s.validate().unwrap();
    let hall = s.hall().unwrap();
    let sensor = Sensor::new(&s);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(41);
    let mut scratch = EchoScratch::default();
    (0..n)
        .map(|_| {
            let link: Link = hall.draw_link(d, &mut rng);
            let look =
                Look { range_m: hall.range_3d(d), bearing_rad: 0.0, axis_rad: 0.0, range_rate_mps: 0.0 };
            let (report, _) =
                sensor.measure_echo_link(0, look, Some(&link), 7, &mut rng, &mut scratch).unwrap();
            report.features.unwrap()
        })
        .collect()
}

#[test]
fn the_echo_features_are_one_and_zero_for_a_single_path_and_tell_blocked_links_apart() {
    // one path (AWGN, high SNR): the first path carries all the energy and the profile has no
    // spread beyond the main lobe of its taper
    let mut s = Scenario::default();
    s.sensing.ranging = Ranging::Toa;
    s.sensing.pilots = PilotKind::Comb;
    s.sensing.echo_features = true;
    s.radio.tx_power_dbm = 60.0;
    s.validate().unwrap();
    let sensor = Sensor::new(&s);
    let lobe = sensor.layout(1).unwrap().main_lobe_s();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
    let mut scratch = EchoScratch::default();
    for d in [5.0, 40.0, 120.0] {
        let look = Look { range_m: d, bearing_rad: 0.0, axis_rad: 0.0, range_rate_mps: 0.0 };
        let (report, _) = sensor.measure_echo_link(0, look, None, 1, &mut rng, &mut scratch).unwrap();
        let f = report.features.unwrap();
        println!("one path at {d} m: {f:?} (main lobe {lobe:.3e} s)");
        assert!(f.first_path_ratio > 0.99, "{f:?}");
        // the floor is the taper's main lobe itself: 0.29 of 2/(n·sΔf) here
        assert!(f.delay_spread_s < 0.35 * lobe, "{f:?}");
    }
    // in a hall, 400 MHz at 20 m: a blocked link's first path carries a small share of its
    // echo and its profile is long; a clear link's first path (the specular ray both ways)
    // carries most of it
    let n = 600;
    let ratio_median =
        |f: &[isac::report::EchoFeatures]| median(f.iter().map(|x| x.first_path_ratio).collect());
    let spread_median =
        |f: &[isac::report::EchoFeatures]| median(f.iter().map(|x| x.delay_spread_s).collect());
    let los = features(InfSubscenario::Sl, LosMode::Los, 20.0, n);
    let nlos = features(InfSubscenario::Sl, LosMode::Nlos, 20.0, n);
    let (r_los, r_nlos) = (ratio_median(&los), ratio_median(&nlos));
    let (s_los, s_nlos) = (spread_median(&los), spread_median(&nlos));
    // at a threshold of 0.3: the share of each state called blocked
    let below = |f: &[isac::report::EchoFeatures], t: f64| {
        f.iter().filter(|x| x.first_path_ratio < t).count() as f64 / f.len() as f64
    };
    println!(
        "InF-SL at 20 m, 400 MHz: median first-path ratio LOS {r_los:.3}, NLOS {r_nlos:.3}; median delay spread \
         LOS {s_los:.3e} s, NLOS {s_nlos:.3e} s; below 0.3: LOS {:.3}, NLOS {:.3}",
        below(&los, 0.3),
        below(&nlos, 0.3)
    );
    assert!(r_los > 0.4 && r_nlos < 0.5 * r_los, "{r_los} vs {r_nlos}");
    // the delay spread tells them apart far less (51 vs 66 ns here): within 30 dB of its
    // strongest cell a clear link's profile holds its clusters too
    assert!(s_nlos > 1.1 * s_los, "{s_los} vs {s_nlos}");
    assert!(below(&nlos, 0.3) > 0.7 && below(&los, 0.3) < 0.3);
}

#[test]
fn the_multipath_variance_brings_clear_links_errors_toward_their_variance() {
    // InF-SL, every link in LOS, 100 MHz, 2 RBs, the windowed first path, 1500 links at 2-80 m:
    // z² = error²/variance. The noise-only variance puts most clear links beyond χ²₁'s 0.999
    // quantile (measured 0.73); the one with the multipath puts a few percent there (0.055) and
    // its median z² near the Gaussian's 0.455 (0.17: the bulk is overstated, the tail of missed
    // first paths is not covered; docs/factory.md). Bounds well outside the binomial errors of
    // 1500 links (about 0.006 on a share of 0.05).
    let mut s = hall_scenario(InfSubscenario::Sl, LosMode::Los);
    s.radio.numerology = Some(1);
    s.follow_numerology(|_| false);
    s.sensing.toa_estimator = ToaEstimatorKind::WindowedFirstPath;
    s.sensing.echo_features = true;
    s.estimator.toa_variance = ToaVariance::Multipath;
    s.validate().unwrap();
    let noise_only =
        isac::weights::WeightModel::new(&Scenario { estimator: Default::default(), ..s.clone() }).unwrap();
    let multipath = isac::weights::WeightModel::new(&s).unwrap();
    let hall = s.hall().unwrap();
    let sensor = Sensor::new(&s);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(51);
    let mut scratch = EchoScratch::default();
    let (mut z_noise, mut z_mp) = (Vec::new(), Vec::new());
    for i in 0..1500 {
        let d2 = 2.0 + 78.0 * (i as f64 + 0.5) / 1500.0;
        let link: Link = hall.draw_link(d2, &mut rng);
        let d = hall.range_3d(d2);
        let (r, _) =
            sensor.measure_echo_link(0, Look::broadside(d), Some(&link), 2, &mut rng, &mut scratch).unwrap();
        let toa = r.toa.unwrap();
        let f = r.features.unwrap();
        assert!(f.multipath_variance_m2.is_finite() && f.multipath_variance_m2 >= 0.0, "{f:?}");
        let bound =
            isac::bounds::crlb_range_toa_report(&sensor.link, toa.range_m, r.samples, toa.rms_bandwidth_hz);
        let e2 = (toa.range_m - d).powi(2);
        z_noise.push(e2 / noise_only.toa_variance(bound, &r));
        z_mp.push(e2 / multipath.toa_variance(bound, &r));
    }
    let beyond = |z: &[f64]| z.iter().filter(|&&x| x > 10.83).count() as f64 / z.len() as f64;
    let (b_noise, b_mp) = (beyond(&z_noise), beyond(&z_mp));
    let m_mp = median(z_mp.clone());
    println!(
        "beyond 10.83: noise only {b_noise:.4}, multipath {b_mp:.4}; median z² with multipath {m_mp:.3}"
    );
    assert!(b_noise > 0.6, "{b_noise}");
    assert!(b_mp < 0.08 && b_mp > 0.03, "{b_mp}");
    assert!(m_mp > 0.1 && m_mp < 0.3, "{m_mp}");
}
