//! Value stability: numbers pinned for fixed seeds. They change only when the model or the
//! random streams change — and such a change is recorded as value-breaking in CHANGELOG.md.
//! If one of these fails after a change you meant to make, update the pins *and* the
//! CHANGELOG; if you did not mean to change results, the change has a bug.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

use isac::edge_server::Method;
use isac::montecarlo::seeding::{Purpose, trial_rng};
use isac::montecarlo::{PointRunner, PointSpec, RunConfig, run_point};
use isac::params::FadingKind;
use isac::scenario::Scenario;
use rand::Rng;

// the pins of `angle_points_are_pinned`
const PIN_ARRAYS_STREAM: u64 = 0x0748_2226_1561_33ea;
const PIN_UCA: u64 = 0x3f63_62df_6f49_7a37; // 0.0023664821585918333 m
const PIN_ULA: u64 = 0x3f5e_93e3_368b_c256; // 0.0018663138272893196 m
const PIN_AMBIGUOUS: (u32, u32) = (34, 99);

fn awgn_j3() -> PointSpec {
    let mut s = Scenario::default();
    s.frame.j_max = Some(3);
    PointSpec::new(s, vec![Method::proposed(1)])
}

#[test]
fn the_random_streams_are_pinned() {
    // xoshiro256++ seeded by SplitMix64 mixing of (seed, stream, trial, purpose)
    let first = |seed, stream, trial, purpose| trial_rng(seed, stream, trial, purpose).next_u64();
    assert_eq!(first(1, 0, 0, Purpose::Deployment), 0x994d11f430d81f11);
    assert_eq!(first(1, 0, 0, Purpose::Users), 0xbba62077daeb3c49);
    assert_eq!(first(1, 0, 0, Purpose::World), 0x0c52bfe4bd4d001d);
    assert_eq!(first(1, 0, 0, Purpose::Server), 0xf1bf9c85b7a75d36);
    assert_eq!(first(2, 3, 5, Purpose::World), 0xef1a2dc2e1eca6ef);
}

#[test]
fn one_trial_is_pinned() {
    // seed 1, trial 0, the paper's AWGN setting with J_max = 3, the proposed method
    let spec = awgn_j3();
    let (d, o) = PointRunner::new(&spec, 1, 0).unwrap().trace(0, 0).unwrap();
    assert_eq!(d.target.x.to_bits(), 0x4052b71b9a65de29, "target x = {}", d.target.x); // 74.86105976055173 m
    assert_eq!(d.target.y.to_bits(), 0x4050814774463285, "target y = {}", d.target.y); // 66.0199862180253 m
    assert_eq!(d.aps[0].x.to_bits(), 0x405df10d81b18a35, "AP 0 x = {}", d.aps[0].x); // 119.76644937837484 m
    assert_eq!(o.trace[0].plan.subset, vec![8, 9, 35]);
    let r = o.trace[0].reports[0].range_m;
    assert_eq!(r.to_bits(), 0x4050bfe990c50c23, "first range = {r}"); // 66.99863070719634 m
    assert_eq!(o.estimate.x.to_bits(), 0x4052b682d8543500, "estimate x = {}", o.estimate.x); // 74.8517361471495 m
    assert_eq!(o.estimate.y.to_bits(), 0x40508415ce7b9d2e, "estimate y = {}", o.estimate.y); // 66.06383096763304 m
}

#[test]
fn one_point_is_pinned() {
    let spec = awgn_j3();
    let r = run_point(&spec, &RunConfig::new(1, 0, 0..500), &|_| {}).unwrap();
    let c = &r.summaries(&spec)[0];
    assert_eq!(c.error.mean.to_bits(), 0x3f946f44720b6ad8, "mean = {}", c.error.mean); // 0.019955701313714908 m
    assert_eq!(c.error.median.to_bits(), 0x3f835a633fafb1e8, "median = {}", c.error.median); // 0.009449744587947742 m

    let mut s = Scenario::default();
    s.frame.j_max = Some(3);
    s.channel.fading = FadingKind::Rayleigh;
    s.channel.antennas = 4;
    let spec = PointSpec::new(s, vec![Method::proposed(1), Method::benchmark1()]);
    let r = run_point(&spec, &RunConfig::new(7, 0, 0..300), &|_| {}).unwrap();
    let cells = r.summaries(&spec);
    assert_eq!(cells[0].error.mean.to_bits(), 0x40211005676990aa, "proposed = {}", cells[0].error.mean); // 8.531291228901257 m
    assert_eq!(cells[1].error.mean.to_bits(), 0x403989f450c9dce0, "benchmark 1 = {}", cells[1].error.mean); // 25.538884209902676 m
}

#[test]
fn beyond_the_paper_points_are_pinned() {
    // docs/beyond.md: ToA on a comb under Rayleigh fading with every report fused, and the hybrid
    // ranging with fading-aware weights under Rician fading (seed 3, 200 trials each)
    use isac::params::{PilotKind, Ranging, ReportFusion, WeightsKind};
    let mut s = Scenario::default();
    s.frame.j_max = Some(4);
    s.channel.fading = FadingKind::Rayleigh;
    s.sensing.ranging = Ranging::Toa;
    s.sensing.pilots = PilotKind::Comb;
    s.estimator.fuse = ReportFusion::All;
    let spec = PointSpec::new(s.clone(), vec![Method::proposed(1)]);
    let r = run_point(&spec, &RunConfig::new(3, 0, 0..200), &|_| {}).unwrap();
    let toa = &r.summaries(&spec)[0];
    s.channel.fading = FadingKind::Rician;
    s.sensing.ranging = Ranging::Hybrid;
    s.estimator.weights = WeightsKind::FadingAware;
    s.estimator.fuse = ReportFusion::Latest;
    let spec = PointSpec::new(s, vec![Method::proposed(1)]);
    let r = run_point(&spec, &RunConfig::new(3, 0, 0..200), &|_| {}).unwrap();
    let hybrid = &r.summaries(&spec)[0];
    assert_eq!(toa.error.mean.to_bits(), 0x3f8b0126335b0edb, "ToA comb = {}", toa.error.mean); // 0.013185785715342948 m (the causal peak)
    assert_eq!(hybrid.error.mean.to_bits(), 0x3f79e523109828b2, "hybrid = {}", hybrid.error.mean); // 0.006322037670097357 m
}

#[test]
fn angle_points_are_pinned() {
    // docs/angles.md: ToA + AoA with UCAs of 8 under Rician fading at K = 2, and RSS + AoA with
    // ULAs of 8 under AWGN at K = 1 (whose first estimates are often ambiguous), seed 5
    use isac::params::{ArrayKind, PilotKind, Ranging};
    assert_eq!(trial_rng(1, 0, 0, Purpose::Arrays).next_u64(), PIN_ARRAYS_STREAM);
    let mut s = Scenario::default();
    s.frame.j_max = Some(4);
    s.channel.fading = FadingKind::Rician;
    s.channel.antennas = 8;
    s.deployment.array = ArrayKind::Uca;
    s.sensing.ranging = Ranging::ToaAoa;
    s.sensing.pilots = PilotKind::Comb;
    s.selection.k = 2;
    let spec = PointSpec::new(s.clone(), vec![Method::proposed(1)]);
    let r = run_point(&spec, &RunConfig::new(5, 0, 0..100), &|_| {}).unwrap();
    let uca = &r.summaries(&spec)[0];
    s.channel.fading = FadingKind::Awgn;
    s.deployment.array = ArrayKind::Ula;
    s.sensing.ranging = Ranging::RssAoa;
    s.sensing.pilots = PilotKind::Contiguous;
    s.selection.k = 1;
    let spec = PointSpec::new(s, vec![Method::proposed(1)]);
    let r = run_point(&spec, &RunConfig::new(5, 0, 0..100), &|_| {}).unwrap();
    let ula = &r.summaries(&spec)[0];
    assert_eq!(uca.error.mean.to_bits(), PIN_UCA, "ToA + AoA UCA = {}", uca.error.mean);
    assert_eq!(ula.error.median.to_bits(), PIN_ULA, "RSS + AoA ULA, K = 1 = {}", ula.error.median);
    assert_eq!((ula.counts.server.ambiguous_final, ula.counts.server.ambiguous_estimates), PIN_AMBIGUOUS);
}
