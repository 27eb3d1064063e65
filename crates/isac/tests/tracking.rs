//! Tracks (docs/tracking.md): the engine's epochs against a moving target, the trackers'
//! consistency against their χ² laws, the EKF against the posterior CRB, the static anchor,
//! and a track's first epoch being today's localization.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

use isac::edge_server::Method;
use isac::montecarlo::seeding::{Purpose, trial_rng};
use isac::montecarlo::track::EpochOutcome;
use isac::montecarlo::{CellSummary, PointResult, PointRunner, PointSpec, RunConfig, Storage, run_point};
use isac::params::{FadingKind, MotionKind, PilotKind, Ranging, TrackerKind};
use isac::scenario::Scenario;
use isac::tracking::motion::{Motion, Trajectory};

const SEED: u64 = 1;

/// The paper's AWGN point (K = 3, J_max = 2 occasions per 10 ms epoch) as a 50-epoch track of
/// a target at 3 m/s (constant velocity, q = 0.1 m²/s³, the tracker's q).
fn cv_scenario(tracker: TrackerKind) -> Scenario {
    let mut s = Scenario::default();
    s.channel.fading = FadingKind::Awgn;
    s.frame.j_max = Some(2);
    s.track.epochs = 50;
    s.target.motion = MotionKind::ConstantVelocity;
    s.target.speed_mps = 3.0;
    s.estimator.tracker = tracker;
    s
}

fn spec(s: Scenario) -> PointSpec {
    PointSpec { peb: true, ..PointSpec::new(s, vec![Method::proposed(3)]) }
}

/// The epochs of tracks `trials` of the point's first method at its J_max.
fn tracks(spec: &PointSpec, trials: std::ops::Range<u64>) -> Vec<Vec<EpochOutcome>> {
    let runner = PointRunner::new(spec, SEED, 0).unwrap();
    let j = spec.scenario.frame.j_max.unwrap();
    trials
        .map(|t| {
            let d = isac::montecarlo::trial_deployment(&spec.scenario, SEED, 0, t).unwrap();
            runner.run_track(t, &d, &spec.methods[0], j, false).unwrap()
        })
        .collect()
}

/// The position block's normalised error squared (eᵀ P⁻¹ e, ~ χ²(2) when consistent).
fn position_nees(e: &EpochOutcome) -> f64 {
    let c = e.server.position_cov.unwrap();
    let v = e.server.estimate - e.truth;
    c.adjugate_form(v.x, v.y) / c.det()
}

/// The mean over tracks of each track's fraction of `values` below `x`, and its standard error
/// from the spread of the track means (epochs within a track are correlated; tracks are not).
fn fraction_below(per_track: &[Vec<f64>], x: f64) -> (f64, f64) {
    let f: Vec<f64> =
        per_track.iter().map(|v| v.iter().filter(|&&y| y < x).count() as f64 / v.len() as f64).collect();
    let n = f.len() as f64;
    let mean = f.iter().sum::<f64>() / n;
    let var = f.iter().map(|y| (y - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// A track's first epoch is the paper's localization: with the target standing still for
/// it, the same run, report for report, as the engine's trial of the same deployment (RSS,
/// ToA, and ranges with bearings).
#[test]
fn a_tracks_first_epoch_is_todays_localization() {
    let mut toa = Scenario::default();
    toa.channel.fading = FadingKind::Rayleigh;
    toa.sensing.ranging = Ranging::Toa;
    toa.sensing.pilots = PilotKind::Comb;
    let mut aoa = Scenario::default();
    aoa.sensing.ranging = Ranging::RssAoa;
    aoa.channel.antennas = 4;
    for mut s in [Scenario::default(), toa, aoa] {
        s.frame.j_max = Some(4);
        let spec = PointSpec::new(s, Method::paper_fig3());
        let runner = PointRunner::new(&spec, SEED, 0).unwrap();
        for trial in 0..20 {
            for m in 0..spec.methods.len() {
                let (d, alone) = runner.trace(trial, m).unwrap();
                let track = runner.run_track(trial, &d, &spec.methods[m], 4, true).unwrap();
                assert_eq!(track.len(), 1);
                assert_eq!(track[0].server.run, alone, "trial {trial}, method {m}");
                assert_eq!(track[0].error_m, alone.estimate.distance(d.target));
            }
        }
    }
}

/// Each epoch's reports see the target where it is at their own time: the epoch is judged at
/// its last occasion, t = e·T_e + (J_e − 1)(T_s + T_L), against the motion drawn on its own.
#[test]
fn every_epoch_is_judged_at_its_last_occasion_against_the_moving_truth() {
    let mut s = cv_scenario(TrackerKind::Kalman);
    s.target.speed_mps = 10.0;
    s.frame.j_max = Some(5);
    s.frame.feedback_ms = 0.5;
    s.track.epoch_ms = Some(20.0);
    s.track.epochs = 30;
    let spec = spec(s.clone());
    for (trial, epochs) in tracks(&spec, 0..10).into_iter().enumerate() {
        let d = isac::montecarlo::trial_deployment(&s, SEED, 0, trial as u64).unwrap();
        let mut rng = trial_rng(SEED, 0, trial as u64, Purpose::Motion);
        let motion = Motion::from_params(&s.target);
        let mut truth = Trajectory::new(motion, d.target, 200.0, 200.0, &mut rng).unwrap();
        let mut now = 0.0;
        for (e, epoch) in epochs.iter().enumerate() {
            assert!((1..=5).contains(&epoch.server.run.iterations));
            let t = e as f64 * 0.02 + f64::from(epoch.server.run.iterations - 1) * 1.5e-3;
            assert!(
                (epoch.server.time_s - t).abs() < 1e-12,
                "epoch {e}: {} s, not {t} s",
                epoch.server.time_s
            );
            // the motion advanced occasion by occasion, as the engine did
            for j in 0..epoch.server.run.iterations {
                let tj = e as f64 * 0.02 + f64::from(j) * 1.5e-3;
                truth.advance(tj - now, &mut rng);
                now = tj;
            }
            assert_eq!(epoch.truth, truth.state.position, "trial {trial}, epoch {e}");
            assert_eq!(epoch.error_m, epoch.server.estimate.distance(epoch.truth));
        }
    }
}

/// Filter consistency on constant-velocity tracks. The gated Kalman filter's NIS averages
/// χ²(2)'s 2 (the 99.9 % gate truncates it by less than 0.02) within 4 standard errors of the
/// track means; the share of its NEES (χ²(4)) and of the EKF's position NEES (χ²(2)) below
/// their χ² medians is ½ within 4 standard errors plus 0.03 (the WLS fixes' heavy tail, from
/// wrong local solutions, is the reason the mean NEES is no test here). And the EKF's RMSE
/// over the epochs after a burn-in of 20 stays within [1, 1.15] × the posterior CRB's RMS (the
/// bound of the filter's model: it cannot be beaten by more than the estimate's noise, and
/// the EKF, linearised at the prediction, attains it).
#[test]
fn the_filters_are_consistent_and_the_ekf_attains_the_posterior_crb() {
    let n_tracks = 300;
    let kalman = tracks(&spec(cv_scenario(TrackerKind::Kalman)), 0..n_tracks);
    let nis: Vec<f64> = kalman.iter().flat_map(|t| t[20..].iter().filter_map(|e| e.server.nis)).collect();
    let track_nis: Vec<f64> = kalman
        .iter()
        .map(|t| {
            let v: Vec<f64> = t[20..].iter().filter_map(|e| e.server.nis).collect();
            v.iter().sum::<f64>() / v.len() as f64
        })
        .collect();
    let m = track_nis.iter().sum::<f64>() / n_tracks as f64;
    let se =
        (track_nis.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n_tracks as f64 - 1.0) / n_tracks as f64)
            .sqrt();
    assert!(nis.len() > 8000, "{} NIS values", nis.len());
    eprintln!("Kalman: mean NIS {m:.4} ± {se:.4} over {} updates", nis.len());
    assert!((m - 2.0).abs() < 4.0 * se + 0.02, "mean NIS {m} ± {se}");

    // χ²(4) median 3.3567, χ²(2) median 2 ln 2
    // (an epoch right after a restart of the filter has no NEES)
    let nees: Vec<Vec<f64>> =
        kalman.iter().map(|t| t[20..].iter().filter_map(|e| e.nees).collect()).collect();
    let (f, se) = fraction_below(&nees, 3.356_694);
    eprintln!("Kalman: {f:.4} ± {se:.4} of the NEES below the chi2(4) median");
    assert!((f - 0.5).abs() < 4.0 * se + 0.03, "Kalman: {f} ± {se} of the NEES below the chi2(4) median");

    let ekf = tracks(&spec(cv_scenario(TrackerKind::Ekf)), 0..n_tracks);
    let pos: Vec<Vec<f64>> = ekf.iter().map(|t| t[20..].iter().map(position_nees).collect()).collect();
    let (f, se) = fraction_below(&pos, 2.0 * std::f64::consts::LN_2);
    eprintln!("EKF: {f:.4} ± {se:.4} of the position NEES below the chi2(2) median");
    assert!(
        (f - 0.5).abs() < 4.0 * se + 0.03,
        "EKF: {f} ± {se} of the position NEES below the chi2(2) median"
    );

    let epochs = ekf.iter().flat_map(|t| &t[20..]);
    let (e2, p2, n) = epochs.fold((0.0, 0.0, 0.0), |(e2, p2, n), e| {
        (e2 + e.error_m.powi(2), p2 + e.pcrb_m.unwrap().powi(2), n + 1.0)
    });
    let ratio = (e2 / p2).sqrt();
    eprintln!(
        "EKF: RMSE {:.5} m, PCRB {:.5} m, ratio {ratio:.4} over {n} epochs",
        (e2 / n).sqrt(),
        (p2 / n).sqrt()
    );
    assert!(
        (1.0..1.15).contains(&ratio),
        "EKF RMSE / PCRB = {ratio} ({} m over {n} epochs)",
        (e2 / n).sqrt()
    );
}

/// At 0 m/s the trackers are not worse than today's localization repeated: over the same
/// deployments and the same reports' statistics, the Kalman filter's and the EKF's median
/// error is at most the median of the epochs' own fixes (the tracker `none`), and falls well
/// below it as the epochs accumulate.
#[test]
fn at_rest_a_tracker_is_not_worse_than_localizing_every_epoch() {
    let median = |tracker| {
        let mut s = cv_scenario(tracker);
        s.target.motion = MotionKind::Static;
        s.track.epochs = 30;
        s.track.burn_in = 10;
        let spec = spec(s);
        let result = run_point(&spec, &RunConfig::new(SEED, 0, 0..200), &|_| {}).unwrap();
        let c = &result.summaries(&spec)[0];
        assert_eq!(c.track.unwrap().tracks, 200);
        c.error.median
    };
    let none = median(TrackerKind::None);
    for tracker in [TrackerKind::Kalman, TrackerKind::Ekf] {
        let m = median(tracker);
        assert!(m < 0.7 * none, "{tracker:?}: median {m} m against {none} m without a tracker");
    }
}

/// The EKF takes fewer than 3 ranges per occasion (after its first epoch, a fix with 3): with
/// K = 2 and K = 1 the track is followed, within a few PCRBs.
#[test]
fn the_ekf_follows_a_target_with_fewer_than_three_ranges_per_occasion() {
    for k in [1, 2] {
        let mut s = cv_scenario(TrackerKind::Ekf);
        s.selection.k = k;
        s.frame.j_max = Some(3);
        let epochs = tracks(&spec(s), 0..60);
        let mut errors: Vec<f64> = epochs.iter().flat_map(|t| t[20..].iter().map(|e| e.error_m)).collect();
        errors.sort_by(f64::total_cmp);
        let pcrb: f64 = epochs.iter().flat_map(|t| t[20..].iter().map(|e| e.pcrb_m.unwrap())).sum::<f64>()
            / errors.len() as f64;
        let median = errors[errors.len() / 2];
        assert!(
            epochs.iter().all(|t| t[1..].iter().all(|e| e
                .server
                .run
                .steps
                .iter()
                .all(|s| s.subset.len() == k)))
        );
        assert!(median < 3.0 * pcrb && median < 0.1, "K = {k}: median {median} m, PCRB {pcrb} m");
    }
}

/// A track's judged epochs are the cells' values: E − B per track, their indices consecutive
/// so that shards join exactly (every value and streaming statistics alike), and the loss
/// rate is the share of those beyond the threshold.
#[test]
fn track_results_join_across_shards_and_count_their_losses() {
    let mut s = cv_scenario(TrackerKind::Kalman);
    s.track.epochs = 12;
    s.track.burn_in = 2;
    s.track.loss_threshold_m = 0.01;
    let spec = spec(s);
    for storage in [Storage::Exact, Storage::Streaming { relative_accuracy: 1e-3 }] {
        let cfg = |trials| RunConfig { storage, ..RunConfig::new(SEED, 0, trials) };
        let whole = run_point(&spec, &cfg(0..150), &|_| {}).unwrap();
        let mut joined: PointResult = run_point(&spec, &cfg(0..70), &|_| {}).unwrap();
        joined.append(run_point(&spec, &cfg(70..150), &|_| {}).unwrap()).unwrap();
        // (the sketch crate keeps a float sum of its own, which no statistic reads: the
        // summaries are compared, and with every value kept the results themselves)
        if storage == Storage::Exact {
            assert!(joined == whole, "the joined shards differ from the whole");
        }
        assert_eq!(format!("{:?}", joined.summaries(&spec)), format!("{:?}", whole.summaries(&spec)));
        whole.check_consistent().unwrap();
        assert_eq!(whole.values_per_trial, 10);
        let c: &CellSummary = &whole.summaries(&spec)[0];
        let t = c.track.unwrap();
        assert_eq!((t.tracks, t.epochs, c.error.n), (150, 10, 1500));
        if storage == Storage::Exact {
            let cell = whole.cell(0, 0);
            let lost = cell.errors.iter().filter(|&&e| e > 0.01).count();
            assert_eq!(t.loss_rate, lost as f64 / 1500.0);
            let rmse = (cell.errors.iter().map(|e| e * e).sum::<f64>() / 1500.0).sqrt();
            assert!((t.rmse_m - rmse).abs() < 1e-12 * rmse);
        }
    }
}

/// Bad tracks are refused, naming the parameter.
#[test]
fn bad_tracks_are_refused_naming_the_parameter() {
    type Edit = fn(&mut Scenario);
    let cases: [(Edit, &str); 9] = [
        (|s| s.target.speed_mps = -1.0, "target.speed_mps"),
        (|s| s.target.accel_psd = f64::NAN, "target.accel_psd"),
        (|s| s.target.motion = MotionKind::Waypoints, "target.waypoints"),
        (
            |s| {
                s.target.motion = MotionKind::Waypoints;
                s.target.waypoints = vec![[10.0, 10.0], [250.0, 10.0]];
            },
            "target.waypoints",
        ),
        (|s| s.track.epochs = 0, "track.epochs"),
        (|s| s.track.burn_in = 50, "track.burn_in"),
        (|s| s.track.epoch_ms = Some(1.5), "track.epoch_ms"),
        (|s| s.estimator.nlos = isac::params::NlosMode::Huber, "estimator.nlos"),
        (|s| s.estimator.tracker_gate = 1.0, "estimator.tracker_gate"),
    ];
    for (edit, name) in cases {
        let mut s = cv_scenario(TrackerKind::Ekf);
        s.selection.k = 4;
        edit(&mut s);
        let err = PointRunner::new(&spec(s), SEED, 0).err().unwrap_or_else(|| panic!("{name} accepted"));
        assert!(err.to_string().contains(name), "{name}: {err}");
        assert!(err.is_bad_input());
    }
}

/// The echo kept symbol by symbol (`sensing.doppler`): the AP's range rate from the Doppler
/// shift reaches its bound (λ/2)²·6σ²/(4π²T²·Σ|b|²·L(L² − 1)) at the true gain energy
/// Σ|b|² = M n a² (AWGN), its reported variance is that bound at the energy it measured, and the
/// ToA range of the derotated echo is as accurate as a static target's.
#[test]
fn the_range_rate_from_the_doppler_shift_reaches_its_bound() {
    use isac::sensing::doppler::doppler_crlb;
    use isac::sensing::{EchoScratch, Look, Sensor};
    use rand::SeedableRng;
    let mut s = Scenario::default();
    s.sensing.ranging = Ranging::Toa;
    s.sensing.doppler = true;
    s.validate().unwrap();
    let sensor = Sensor::new(&s);
    let (d, draws) = (40.0, 3000);
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(5);
    let mut scratch = EchoScratch::default();
    let layout = s.pilot_layout(1).unwrap();
    let (n, l) = (f64::from(layout.subcarriers), layout.symbols as usize);
    let a = sensor.amplitude(d);
    let lambda = s.radio.wavelength_m;
    let bound = (lambda / 2.0).powi(2) * doppler_crlb(sensor.link.noise_w, n * a * a, l, s.symbol_s());
    for rate in [0.0, 3.0, -10.0] {
        let look = Look { range_rate_mps: rate, ..Look::broadside(d) };
        let (mut se, mut var, mut toa_se) = (0.0, 0.0, 0.0);
        for _ in 0..draws {
            let (r, _) = sensor.measure_echo_link(0, look, None, 1, &mut rng, &mut scratch).unwrap();
            let dp = r.doppler.unwrap();
            se += (dp.range_rate_mps - rate).powi(2);
            var += dp.variance_m2s2;
            toa_se += (r.toa.unwrap().range_m - d).powi(2);
        }
        let ratio = (se / draws as f64 / bound).sqrt();
        let reported = var / draws as f64 / bound;
        eprintln!(
            "range rate {rate} m/s: RMSE / sqrt(CRLB) = {ratio:.4} (sqrt(CRLB) = {:.4} m/s), reported variance / CRLB = \
             {reported:.4}, ToA RMSE {:.4} m",
            bound.sqrt(),
            (toa_se / draws as f64).sqrt()
        );
        // the RMSE of 3000 draws is within 3 % of its value at 3 sigma (SE of a variance: sqrt(2/n))
        assert!((ratio - 1.0).abs() < 0.08, "{rate} m/s: RMSE / sqrt(CRLB) = {ratio}");
        assert!((reported - 1.0).abs() < 0.05, "{rate} m/s: reported variance / CRLB = {reported}");
        TOA_RMSE.with(|t| t.borrow_mut().push((toa_se / draws as f64).sqrt()));
    }
    // the derotated echo ranges as well at 3 and 10 m/s as at rest (within 10 %)
    TOA_RMSE.with(|t| {
        let t = t.borrow();
        assert!(t.iter().all(|x| (x / t[0] - 1.0).abs() < 0.1), "ToA RMSE at 0, 3, -10 m/s: {t:?}");
    });
}

thread_local! {
    static TOA_RMSE: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// The EKF with range rates (`sensing.doppler`): on constant-velocity tracks at 3 m/s it knows
/// the target's velocity far better than from ranges alone (RMSE below half), and its position
/// is not worse.
#[test]
fn range_rates_give_the_ekf_the_velocity() {
    let run = |doppler: bool| {
        let mut s = cv_scenario(TrackerKind::Ekf);
        s.sensing.ranging = Ranging::Toa;
        s.sensing.doppler = doppler;
        s.track.epochs = 40;
        let epochs = tracks(&spec(s), 0..60);
        let (mut v2, mut p2, mut n) = (0.0, 0.0, 0.0);
        for e in epochs.iter().flat_map(|t| &t[15..]) {
            let (vx, vy) = e.server.velocity.unwrap();
            v2 += (vx - e.truth_velocity.0).powi(2) + (vy - e.truth_velocity.1).powi(2);
            p2 += e.error_m * e.error_m;
            n += 1.0;
        }
        ((v2 / n).sqrt(), (p2 / n).sqrt())
    };
    let (v_without, p_without) = run(false);
    let (v_with, p_with) = run(true);
    eprintln!(
        "EKF, ToA, 3 m/s: velocity RMSE {v_without:.4} -> {v_with:.4} m/s, position RMSE {p_without:.5} -> {p_with:.5} m"
    );
    assert!(v_with < 0.5 * v_without, "velocity RMSE {v_with} against {v_without} m/s");
    assert!(p_with <= 1.05 * p_without, "position RMSE {p_with} against {p_without} m");
}

/// An ambiguous fix (the unresolved mirror of a linear array, K = 1 with a ULA) is not a
/// measurement for the Kalman filter: at a track's first epoch, where no earlier estimate
/// resolves the mirror, the filter does not start from it (later epochs' predictions resolve
/// the mirror, so they are not ambiguous).
#[test]
fn an_ambiguous_fix_is_not_taken_by_the_kalman_filter() {
    let mut s = cv_scenario(TrackerKind::Kalman);
    s.sensing.ranging = Ranging::RssAoa;
    s.channel.antennas = 8;
    s.selection.k = 1;
    s.track.epochs = 5;
    let epochs = tracks(&spec(s), 0..200);
    let ambiguous = |e: &EpochOutcome| e.server.run.steps.last().is_some_and(|s| s.ambiguous);
    let (amb, clear): (Vec<&Vec<EpochOutcome>>, Vec<&Vec<EpochOutcome>>) =
        epochs.iter().partition(|t| ambiguous(&t[0]));
    assert!(amb.len() >= 10, "{} tracks start ambiguous", amb.len());
    assert!(amb.iter().all(|t| t[0].nees.is_none()), "a filter started from an ambiguous fix");
    assert!(clear.iter().all(|t| t[0].nees.is_some()));
    // later epochs start from the prediction, which resolves the mirror
    assert!(epochs.iter().flat_map(|t| &t[1..]).all(|e| !ambiguous(e)));
}
