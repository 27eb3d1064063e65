//! Absurd magnitudes (docs/tracking.md, "Physical ranges"): for any motion and track parameters
//! a scenario accepts, the target's motion and a whole track stay finite and inside the area;
//! values beyond the physical ranges are refused naming the parameter, in a readable message.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

mod common;

use isac::edge_server::Method;
use isac::montecarlo::seeding::{Purpose, trial_rng};
use isac::montecarlo::{PointRunner, PointSpec, trial_deployment};
use isac::params::tracking::{MAX_ACCEL_PSD, MAX_EPOCH_MS, MAX_SPEED_MPS};
use isac::params::{MotionKind, TrackerKind};
use isac::scenario::Scenario;
use isac::tracking::motion::{Motion, Trajectory};
use proptest::prelude::*;

/// 10^e.
fn decade(e: f64) -> f64 {
    10f64.powf(e)
}

/// A scenario of a moving target with the given motion, speed (m/s), PSD (m²/s³), epoch (ms)
/// and area (m); a route of three waypoints in the area for `waypoints`.
fn moving(motion: MotionKind, speed: f64, psd: f64, epoch_ms: f64, (w, h): (f64, f64)) -> Scenario {
    let mut s = Scenario::default();
    s.deployment.area_width_m = w;
    s.deployment.area_height_m = h;
    s.target.motion = motion;
    s.target.speed_mps = speed;
    s.target.speed_min_mps = speed / 2.0;
    s.target.accel_psd = psd;
    s.target.waypoints = vec![[0.1 * w, 0.2 * h], [0.9 * w, 0.5 * h], [0.3 * w, 0.95 * h]];
    s.track.epochs = 6;
    s.track.epoch_ms = Some(epoch_ms);
    s.frame.j_max = Some(2);
    s
}

/// An exponent of ten: mostly within the physical range (up to `max_e`), a third of the time
/// anywhere up to 10³⁰⁰ (values the scenario must refuse, or handle).
fn exponent(min_e: f64, max_e: f64) -> impl Strategy<Value = f64> {
    prop_oneof![2 => min_e..max_e, 1 => min_e..300.0]
}

fn motion_kind() -> impl Strategy<Value = MotionKind> {
    prop_oneof![
        Just(MotionKind::ConstantVelocity),
        Just(MotionKind::Waypoints),
        Just(MotionKind::RandomWaypoint)
    ]
}

proptest! {
    #![proptest_config(common::proptest_config(96))]

    /// The motion models, any accepted speed (up to c), PSD (up to its maximum), epoch (up to an
    /// hour) and area: 40 steps of an epoch's length and 40 of an occasion's, every position and
    /// velocity finite and every position in the area.
    #[test]
    fn motion_stays_finite_and_in_the_area(
        motion in motion_kind(),
        speed_e in exponent(-3.0, MAX_SPEED_MPS.log10()),
        psd_e in exponent(-6.0, MAX_ACCEL_PSD.log10()),
        epoch_e in exponent(0.5, MAX_EPOCH_MS.log10()),
        w_e in 0.0..4.0f64,
        h_e in 0.0..4.0f64,
        seed in 0u64..1000,
    ) {
        let area = (decade(w_e), decade(h_e));
        let s = moving(motion, decade(speed_e), decade(psd_e), decade(epoch_e), area);
        prop_assume!(PointSpec::new(s.clone(), vec![Method::proposed(1)]).validate().is_ok());
        let mut rng = trial_rng(seed, 0, 0, Purpose::Motion);
        let start = isac::geometry::Point::new(area.0 / 2.0, area.1 / 3.0);
        let mut t = Trajectory::new(Motion::from_params(&s.target), start, area.0, area.1, &mut rng).unwrap();
        for dt in std::iter::repeat_n(s.epoch_s(), 40).chain(std::iter::repeat_n(s.occasion_s(), 40)) {
            t.advance(dt, &mut rng);
            let (p, v) = (t.state.position, t.state.velocity);
            prop_assert!(p.is_finite() && v.0.is_finite() && v.1.is_finite(), "{p:?} {v:?}");
            prop_assert!((0.0..=area.0).contains(&p.x) && (0.0..=area.1).contains(&p.y), "{p:?} in {area:?}");
        }
    }

    /// A whole track in the engine, any accepted motion and tracker: every epoch's truth in the
    /// area, and its estimate, error, covariance, velocity, NIS, NEES and posterior CRB finite.
    #[test]
    fn a_track_stays_finite(
        motion in motion_kind(),
        speed_e in exponent(-2.0, MAX_SPEED_MPS.log10()),
        psd_e in exponent(-3.0, MAX_ACCEL_PSD.log10()),
        epoch_e in exponent(1.0, MAX_EPOCH_MS.log10()),
        tracker in prop_oneof![Just(TrackerKind::None), Just(TrackerKind::Kalman), Just(TrackerKind::Ekf)],
        tracker_psd_e in exponent(-3.0, MAX_ACCEL_PSD.log10()),
        trial in 0u64..1000,
    ) {
        let mut s = moving(motion, decade(speed_e), decade(psd_e), decade(epoch_e), (200.0, 200.0));
        s.estimator.tracker = tracker;
        s.estimator.tracker_accel_psd = decade(tracker_psd_e);
        prop_assume!(PointSpec::new(s.clone(), vec![Method::proposed(1)]).validate().is_ok());
        let spec = PointSpec { peb: true, ..PointSpec::new(s, vec![Method::proposed(1)]) };
        let runner = PointRunner::new(&spec, 1, 0).unwrap();
        let d = trial_deployment(&spec.scenario, 1, 0, trial).unwrap();
        let epochs = runner.run_track(trial, &d, &spec.methods[0], 2, false).unwrap();
        for e in &epochs {
            let finite = |x: f64| x.is_finite();
            let (q, p) = (e.truth, e.server.estimate);
            prop_assert!((0.0..=200.0).contains(&q.x) && (0.0..=200.0).contains(&q.y), "{q:?}");
            prop_assert!(p.is_finite() && finite(e.error_m) && finite(e.server.time_s), "{e:?}");
            if let Some(c) = e.server.position_cov {
                prop_assert!(finite(c.xx) && finite(c.xy) && finite(c.yy), "{c:?}");
            }
            let optional = [e.server.velocity.map(|v| v.0), e.server.velocity.map(|v| v.1), e.server.nis, e.nees, e.pcrb_m];
            prop_assert!(optional.iter().flatten().all(|x| x.is_finite()), "{optional:?}");
        }
    }
}

/// The values of the table are refused, naming the parameter, in a message that prints
/// the number as a person reads it.
#[test]
fn values_beyond_the_physical_ranges_are_refused_readably() {
    let refused = |s: &Scenario| match PointSpec::new(s.clone(), vec![Method::proposed(1)]).validate() {
        Err(isac::Error::InvalidParameter { name, value, .. }) => (name, value),
        other => panic!("{other:?}"),
    };
    let cv = moving(MotionKind::ConstantVelocity, 3.0, 0.1, 10.0, (200.0, 200.0));
    let mut s = cv.clone();
    s.target.speed_mps = 1e308;
    assert_eq!(refused(&s), ("target.speed_mps".into(), "1e308".into()));
    let mut s = cv.clone();
    s.target.accel_psd = 1e300;
    assert_eq!(refused(&s), ("target.accel_psd".into(), "1e300".into()));
    let mut s = moving(MotionKind::RandomWaypoint, 1e200, 0.1, 10.0, (200.0, 200.0));
    s.target.speed_min_mps = 0.0;
    assert_eq!(refused(&s), ("target.speed_mps".into(), "1e200".into()));
    let mut s = cv.clone();
    s.track.epoch_ms = Some(1e-300);
    assert_eq!(refused(&s), ("track.epoch_ms".into(), "1e-300".into()));
    let mut s = cv.clone();
    s.estimator.tracker = TrackerKind::Kalman;
    s.estimator.tracker_accel_psd = 1e300;
    assert_eq!(refused(&s).0, "estimator.tracker_accel_psd");
    // legal but odd: a target crossing the area within one occasion is warned about
    let mut s = cv;
    s.target.speed_mps = 1e6;
    s.validate().unwrap();
    assert!(
        s.warnings(&[1]).iter().any(|w| w.contains("target.speed_mps = 1000000")),
        "{:?}",
        s.warnings(&[1])
    );
}

/// A step across the area many times is folded exactly: a constant-velocity target without
/// noise at 10⁴ m/s for 1 s from x = 30 m in a 100 m wide area is at the unfolded 10 030 m,
/// which the reflections fold to 30 m, moving on in +x (an even number of walls crossed); at
/// 10 040 m it is at 40 m. A closed route skips whole rounds: 10⁷ rounds and a quarter of a
/// square route later, the target stands at the next corner.
#[test]
fn long_steps_are_folded_exactly() {
    let mut rng = trial_rng(1, 0, 0, Purpose::Motion);
    let cv = Motion::ConstantVelocity { speed_mps: 0.0, accel_psd: 0.0 };
    let mut t =
        Trajectory::new(cv.clone(), isac::geometry::Point::new(30.0, 50.0), 100.0, 100.0, &mut rng).unwrap();
    t.state.velocity = (1e4, 0.0);
    t.advance(1.0, &mut rng);
    assert!((t.state.position.x - 30.0).abs() < 1e-9 && t.state.velocity.0 == 1e4, "{:?}", t.state);
    t.state.velocity = (-1e4 - 10.0, 0.0);
    t.advance(1.0, &mut rng);
    // from 30 m by −10 010 m: −9 980 m, folded to 20 m (the period is 200 m), moving in −x
    assert!((t.state.position.x - 20.0).abs() < 1e-9 && t.state.velocity.0 < 0.0, "{:?}", t.state);
    let corners: Vec<isac::geometry::Point> = [(10.0, 10.0), (90.0, 10.0), (90.0, 90.0), (10.0, 90.0)]
        .map(|(x, y)| isac::geometry::Point::new(x, y))
        .to_vec();
    let route = Motion::Waypoints { points: corners.clone(), speed_mps: 80.0 };
    let mut t = Trajectory::new(route, corners[0], 100.0, 100.0, &mut rng).unwrap();
    // one round is 320 m at 80 m/s: 4 s; the first leg starts at the first corner itself
    t.advance(4.0 * 1e7 + 1.0, &mut rng);
    assert!(t.state.position.distance(corners[1]) < 1e-6, "{:?}", t.state);
}
