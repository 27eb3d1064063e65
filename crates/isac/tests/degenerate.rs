//! Degenerate and extreme inputs: duplicate APs, collinear APs, the target on an AP or outside
//! the area, N = K, extreme powers and distances. The library returns a typed error or finite
//! numbers; it never panics and never produces NaN or infinity.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

mod common;

use isac::Error;
use isac::deployment::Deployment;
use isac::edge_server::{Method, ServerModel};
use isac::geometry::Point;
use isac::montecarlo::{PointSpec, RunConfig, run_point};
use isac::params::{
    BiasCorrection, FadingKind, PilotKind, Ranging, ReportFusion, ToaEstimatorKind, WeightsKind,
};
use isac::scenario::Scenario;
use isac::selection::{Candidates, selector};
use isac::sensing::{Sensor, SimulatedWorld};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// Builds a deployment with the requested pathologies.
fn deployment(raw: &[(f64, f64, u8)], target: (f64, f64), target_kind: u8) -> Deployment {
    let mut aps: Vec<Point> = Vec::new();
    for (i, &(x, y, kind)) in raw.iter().enumerate() {
        aps.push(match kind {
            0 if i > 0 => aps[i / 2],                      // exact duplicate
            1 => Point::new(x, 0.5 * x + 20.0),            // on a line
            2 => Point::new(x * 1e-6, y * 1e-6),           // piled up near the origin
            3 => Point::new(x * 1e3 - 1e5, y * 1e3 - 1e5), // far outside the area
            _ => Point::new(x, y),
        });
    }
    let target = match target_kind {
        0 => aps[0],                                                // on top of an AP
        1 => Point::new(target.0 * 10.0 + 500.0, target.1 - 900.0), // outside the area
        _ => Point::new(target.0, target.1),
    };
    Deployment { aps, target, axes: Vec::new(), links: Vec::new(), ..Default::default() }
}

fn check_run(
    scenario: &Scenario,
    d: &Deployment,
    method: &Method,
    j_max: u32,
    seed: u64,
) -> Result<(), TestCaseError> {
    let sensor = Sensor::new(scenario);
    let mut model = ServerModel::new(scenario).unwrap();
    model.k = model.k.min(d.aps.len());
    let server = model.server(&d.aps, &[]);
    let mut world = SimulatedWorld::new(d, &sensor, Xoshiro256PlusPlus::seed_from_u64(seed));
    match server.run(method, j_max, &mut world, &mut Xoshiro256PlusPlus::seed_from_u64(seed + 1), true) {
        Ok(o) => {
            prop_assert!(o.estimate.is_finite(), "non-finite estimate {:?}", o.estimate);
            for it in &o.trace {
                prop_assert!(it.reports.iter().all(|r| r.range_m.is_finite() && r.range_m > 0.0));
                prop_assert!(
                    it.reports.iter().all(|r| r.toa.is_none_or(|t| t.range_m.is_finite() && t.range_m > 0.0))
                );
                prop_assert!(it.estimate.position().is_finite() && it.estimate.best.cost.is_finite());
                if let Some(s) = &it.selection {
                    prop_assert!(s.wgdop_sq_rel.is_finite() && s.wgdop_sq_rel > 0.0);
                }
            }
        }
        Err(Error::NoFeasibleSubset(_) | Error::SingularGeometry(_)) => {}
        Err(e) => prop_assert!(false, "unexpected error {e:?}"),
    }
    Ok(())
}

proptest! {
    #![proptest_config(common::proptest_config(400))]

    #[test]
    fn degenerate_geometry_gives_typed_errors_or_finite_numbers(
        raw in proptest::collection::vec((0.0..200.0f64, 0.0..200.0f64, 0u8..8), 3..12),
        target in (0.0..200.0f64, 0.0..200.0f64),
        target_kind in 0u8..4,
        fading in 0u8..3,
        power in prop_oneof![Just(23.0), Just(-250.0), Just(200.0), -60.0..60.0f64],
        method in 0usize..4,
        ranging in 0u8..6,
        seed in any::<u64>(),
    ) {
        let d = deployment(&raw, target, target_kind);
        let mut s = Scenario::default();
        s.radio.tx_power_dbm = power;
        s.channel.fading = [FadingKind::Awgn, FadingKind::Rayleigh, FadingKind::Rician][fading as usize];
        s.channel.antennas = 2;
        s.deployment.n_aps = d.aps.len();
        s.selection.k = 3;
        // beyond the paper: ToA (contiguous, comb, under multipath), hybrid with fading-aware
        // weights and bias correction, RSS fusing every report
        match ranging {
            1 => s.sensing.ranging = Ranging::Toa,
            2 | 3 => {
                s.sensing.ranging = Ranging::Toa;
                s.sensing.pilots = PilotKind::Comb;
                s.estimator.fuse = ReportFusion::All;
                if ranging == 3 {
                    s.channel.fading = FadingKind::Tdl;
                    s.sensing.toa_estimator = ToaEstimatorKind::FirstPath;
                }
            }
            4 => {
                s.sensing.ranging = Ranging::Hybrid;
                s.sensing.pilots = PilotKind::Comb;
                s.estimator.weights = WeightsKind::FadingAware;
                s.sensing.bias_correction = BiasCorrection::FadingMean;
            }
            5 => {
                s.estimator.fuse = ReportFusion::All;
                s.estimator.weights = WeightsKind::FadingAware;
            }
            _ => {}
        }
        let methods = [Method::proposed(1), Method::benchmark1(), Method::benchmark2(), Method::benchmark3()];
        check_run(&s, &d, &methods[method], 4, seed)?;
    }

    #[test]
    fn selection_never_returns_nan(
        raw in proptest::collection::vec((0.0..200.0f64, 0.0..200.0f64, 0u8..8), 3..30),
        target in (0.0..200.0f64, 0.0..200.0f64),
        target_kind in 0u8..4,
    ) {
        let d = deployment(&raw, target, target_kind);
        let c = Candidates::at(&d.aps, d.target);
        prop_assert!(c.w.iter().chain(&c.ux).chain(&c.uy).all(|x| x.is_finite()));
        for k in 3..=d.aps.len().min(5) {
            match selector(isac::params::SelectorKind::BranchAndBound).select(&c, k, 1e-12) {
                Ok(s) => prop_assert!(s.wgdop_sq_rel.is_finite() && s.subset.len() == k),
                Err(Error::NoFeasibleSubset(_)) => {}
                Err(e) => prop_assert!(false, "unexpected error {e:?}"),
            }
        }
    }
}

#[test]
fn all_aps_collinear_is_a_typed_error() {
    let aps: Vec<Point> = (0..6).map(|i| Point::new(10.0 * i as f64, 5.0 * i as f64)).collect();
    let d = Deployment {
        aps,
        target: Point::new(100.0, 10.0),
        axes: Vec::new(),
        links: Vec::new(),
        ..Default::default()
    };
    let s = Scenario::default();
    let sensor = Sensor::new(&s);
    let model = ServerModel::new(&s).unwrap();
    let server = model.server(&d.aps, &[]);
    let mut world = SimulatedWorld::new(&d, &sensor, Xoshiro256PlusPlus::seed_from_u64(1));
    let r = server.run(&Method::proposed(1), 5, &mut world, &mut Xoshiro256PlusPlus::seed_from_u64(2), false);
    assert!(matches!(r, Err(Error::NoFeasibleSubset(_))), "{r:?}");
}

#[test]
fn target_on_an_ap_is_sensed_as_a_near_target() {
    let s = Scenario::default();
    let sensor = Sensor::new(&s);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let r = sensor.measure(0, 0.0, 168, &mut rng);
    assert!(r.range_m.is_finite() && r.range_m > 0.0 && r.range_m < 0.01, "{r:?}");
}

#[test]
fn n_equal_to_k_and_extreme_scenarios_run_end_to_end() {
    type Mutation = fn(&mut Scenario);
    let cases: Vec<Mutation> = vec![
        |s| {
            s.deployment.n_aps = 3;
            s.selection.k = 3;
        },
        |s| s.radio.tx_power_dbm = -100.0, // noise everywhere: every echo floored
        |s| s.radio.tx_power_dbm = 120.0,
        |s| {
            s.deployment.area_width_m = 1e5;
            s.deployment.area_height_m = 1e5;
        },
        |s| {
            s.deployment.area_width_m = 0.01;
            s.deployment.area_height_m = 0.01;
        },
        |s| {
            s.channel.fading = FadingKind::Rayleigh;
            s.channel.antennas = 1024;
        },
    ];
    for (i, mutate) in cases.iter().enumerate() {
        let mut s = Scenario::default();
        mutate(&mut s);
        let mut spec = PointSpec::new(s, Method::paper_fig3());
        spec.j_values = vec![1, 3];
        spec.sum_rate = true;
        spec.peb = true;
        let r = run_point(&spec, &RunConfig::new(1, 0, 0..60), &|_| {}).unwrap();
        for c in r.summaries(&spec) {
            let e = &c.error;
            for x in
                [e.mean, e.std, e.median, e.p99, e.max, e.ci90_lo, e.ci90_hi, c.iterations_mean, c.peb_mean]
            {
                assert!(x.is_finite(), "case {i}: {} has a non-finite statistic: {c:?}", c.method);
            }
        }
        assert!(r.sum_rate.iter().all(|x| x.is_finite()), "case {i}");
    }
}
