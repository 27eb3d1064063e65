//! A hall with machines (docs/hall.md): the geometry decides every link's state, the APs and
//! the target stand on free floor, a moving target's links follow the machines, the stochastic
//! hall is untouched, and the floor plan at the edge server sends it to the APs in line of
//! sight. Fixed seeds; tolerances from the estimates' own standard errors.
//! `cargo test --release -p isac --test hall -- --nocapture` prints the measured values.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

use isac::edge_server::Method;
use isac::geometry::Point;
use isac::montecarlo::{PointRunner, PointSpec, trial_deployment};
use isac::params::{
    ApPlacement, FadingKind, FirstSubset, HallLayout, InfSubscenario, LosAware, NlosMode, PilotKind, Ranging,
    ReportFusion, ToaEstimatorKind,
};
use isac::scenario::Scenario;

fn hall(sub: InfSubscenario, layout: HallLayout) -> Scenario {
    let mut s = Scenario::default();
    s.channel.fading = FadingKind::Inf;
    s.channel.inf_subscenario = sub;
    s.channel.hall_layout = layout;
    s.deployment.area_width_m = 120.0;
    s.deployment.area_height_m = 60.0;
    s.sensing.ranging = Ranging::Toa;
    s.sensing.pilots = PilotKind::Comb;
    s
}

#[test]
fn the_geometry_decides_every_link_and_nothing_stands_in_a_machine() {
    for sub in [InfSubscenario::Sl, InfSubscenario::Dl, InfSubscenario::Sh, InfSubscenario::Dh] {
        let s = hall(sub, HallLayout::Drawn);
        let h = s.hall().unwrap();
        for trial in 0..20 {
            let d = trial_deployment(&s, 3, 0, trial).unwrap();
            let plan = d.hall.as_ref().unwrap();
            assert!(!plan.machines().is_empty(), "{sub:?}: no machines drawn");
            assert!(!plan.inside(d.target, h.target_height_m));
            for n in 0..d.aps.len() {
                assert!(!plan.inside(d.aps[n], h.ap_height_m), "{sub:?}: AP {n} in a machine");
                let clear = plan.clear_brute_force(d.aps[n], h.ap_height_m, d.target, h.target_height_m);
                assert_eq!(d.links[n].los, clear, "{sub:?} trial {trial} AP {n}");
                assert_eq!(d.other_links[n].los, !clear);
                // the link in each state has that state's law: a blocked link has its excess delay
                assert_eq!(d.links[n].excess_delay_s > 0.0, !clear);
            }
        }
    }
}

#[test]
fn a_moving_target_s_links_follow_the_machines() {
    // along a line through the hall, each AP's link is the one in the state the geometry
    // gives at each point: the trial's where it agrees, the other where it does not
    let s = hall(InfSubscenario::Sl, HallLayout::Drawn);
    let d = trial_deployment(&s, 4, 0, 1).unwrap();
    let mut changes = 0;
    for n in 0..d.aps.len() {
        let mut last = None;
        for i in 0..=120 {
            let q = Point::new(i as f64, 30.0);
            let los = d.los_at(n, q).unwrap();
            assert_eq!(d.link_at(n, q).unwrap().los, los);
            changes += u32::from(last.is_some_and(|l| l != los));
            last = Some(los);
        }
    }
    println!("LOS transitions of 40 links along a 120 m line: {changes}");
    assert!(changes > 40, "{changes}");
}

#[test]
fn the_stochastic_hall_is_the_coins_of_before() {
    // the default layout: no machines, no second links; the deployment of a hall with the
    // default layout named is the same as without naming it
    let s = hall(InfSubscenario::Sl, HallLayout::Stochastic);
    let mut named = s.clone();
    named.channel.hall_layout = HallLayout::Stochastic;
    named.deployment.ap_placement = ApPlacement::Floor;
    for trial in 0..5 {
        let (a, b) =
            (trial_deployment(&s, 5, 0, trial).unwrap(), trial_deployment(&named, 5, 0, trial).unwrap());
        assert!(a.hall.is_none() && a.other_links.is_empty());
        assert_eq!(a, b);
    }
}

#[test]
fn aps_on_machines_stand_on_their_tops() {
    let mut s = hall(InfSubscenario::Dh, HallLayout::Drawn);
    s.deployment.ap_placement = ApPlacement::Machines;
    s.deployment.ap_height_m = Some(6.5);
    s.validate().unwrap();
    let d = trial_deployment(&s, 6, 0, 0).unwrap();
    let plan = d.hall.as_ref().unwrap();
    for ap in &d.aps {
        let top = plan.top_at(*ap).expect("on a machine");
        assert!(top < 6.5);
    }
}

#[test]
fn a_user_plan_is_the_hall_of_every_trial() {
    let mut s = hall(InfSubscenario::Sl, HallLayout::Plan);
    s.channel.machines = vec![[10.0, 10.0, 30.0, 20.0, 4.0], [60.0, 0.0, 62.0, 60.0, 3.0]];
    s.validate().unwrap();
    let (a, b) = (trial_deployment(&s, 7, 0, 0).unwrap(), trial_deployment(&s, 7, 0, 1).unwrap());
    assert_eq!(a.hall.as_ref().unwrap().machines(), b.hall.as_ref().unwrap().machines());
    // the wall along x = 60..62 blocks every low link across it
    for d in [&a, &b] {
        for (n, ap) in d.aps.iter().enumerate() {
            if (ap.x < 60.0) != (d.target.x < 60.0) {
                assert!(!d.links[n].los, "AP {n} across the wall");
            }
        }
    }
}

/// The LOS fraction of the fused reports of `points` of a drawn InF-SL hall, 100 APs, 400 MHz,
/// K = 4, the windowed first path and every report fused, for the fusions given.
/// A labelled change of the scenario.
type Configure<'a> = (&'a str, &'a dyn Fn(&mut Scenario));

fn los_fractions(configure: &[Configure], trials: u64) -> Vec<(f64, f64)> {
    configure
        .iter()
        .map(|(label, f)| {
            let mut s = hall(InfSubscenario::Sl, HallLayout::Drawn);
            s.deployment.n_aps = 100;
            s.radio.numerology = Some(3);
            s.follow_numerology(|p| p == "radio.numerology");
            s.selection.k = 4;
            s.frame.j_max = Some(10);
            s.sensing.comb_symbols = 1;
            s.sensing.first_path_threshold_db = 20.0;
            s.sensing.toa_estimator = ToaEstimatorKind::WindowedFirstPath;
            s.estimator.fuse = ReportFusion::All;
            s.estimator.nlos = NlosMode::ResidualTest;
            f(&mut s);
            let spec = PointSpec::new(s, vec![Method::proposed(7)]);
            let r = PointRunner::new(&spec, 1, 0).unwrap().run_trials(0..trials).unwrap();
            let c = &r.cells[0].counts;
            let (los, reports) = (f64::from(c.world.los_reports), f64::from(c.world.sensed_reports));
            let p = los / reports;
            println!("{label}: LOS fraction of the sensed reports {p:.3} of {reports}");
            (p, (p * (1.0 - p) / reports).sqrt())
        })
        .collect()
}

#[test]
fn the_floor_plan_sends_the_edge_server_to_aps_in_line_of_sight() {
    // the share of sensed reports in LOS: P_LOS-law selection below map-aware selection by more
    // than 3 binomial SE (the reports of one trial are correlated: the SE understates, so the
    // margin is taken at 3 times it); a first subset for coverage not below it by as much
    let law: &dyn Fn(&mut Scenario) = &|s| s.selection.los_aware = LosAware::Law;
    let map: &dyn Fn(&mut Scenario) = &|s| s.selection.los_aware = LosAware::Map;
    let coverage: &dyn Fn(&mut Scenario) = &|s| {
        s.selection.los_aware = LosAware::Map;
        s.estimator.nlos = NlosMode::MapResidualTest;
        s.selection.first = FirstSubset::Coverage;
    };
    let f = los_fractions(&[("law", law), ("map", map), ("map + coverage", coverage)], 24);
    let se = |a: (f64, f64), b: (f64, f64)| (a.1.powi(2) + b.1.powi(2)).sqrt();
    assert!(f[1].0 - f[0].0 > 3.0 * se(f[0], f[1]), "law {:?}, map {:?}", f[0], f[1]);
    assert!(f[2].0 - f[1].0 > -3.0 * se(f[1], f[2]), "map {:?}, coverage {:?}", f[1], f[2]);
}

#[test]
fn a_constant_velocity_target_drives_around_the_machines() {
    // 60 s at 3 m/s in a drawn InF-SL hall (every 10 ms): never inside a machine, never outside
    // the hall, and it keeps its speed up to the white acceleration
    use isac::tracking::motion::{Motion, Trajectory};
    use rand::SeedableRng;
    let s = hall(InfSubscenario::Sl, HallLayout::Drawn);
    let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(8);
    for trial in 0..5 {
        let d = trial_deployment(&s, 9, 0, trial).unwrap();
        let plan = d.hall.clone().unwrap();
        let motion = Motion::ConstantVelocity { speed_mps: 3.0, accel_psd: 0.01 };
        let mut t =
            Trajectory::new(motion, d.target, 120.0, 60.0, &mut rng).unwrap().avoiding(plan.clone(), 1.5);
        for _ in 0..6000 {
            t.advance(0.01, &mut rng);
            let p = t.state.position;
            assert!(!plan.inside(p, 1.5), "trial {trial}: inside a machine at {p:?}");
            assert!(s.deployment.area().contains(p));
        }
    }
}
