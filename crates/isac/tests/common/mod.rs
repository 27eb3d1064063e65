//! Shared by the integration tests: the unit tests' property-test configuration and
//! two-sample Kolmogorov-Smirnov statistic, and the engine tests' point.

// each test binary uses its own part of it
#[allow(dead_code)]
#[path = "../../src/test_support.rs"]
mod test_support;

#[allow(unused_imports)]
pub use test_support::{ks_two_sample, ks_two_sample_critical, proptest_config};

/// The engine tests' point: Rician fading with M = 2, Fig. 3's methods at J_max = 1, 3 and 10,
/// with the sum-rate and the PEB.
#[allow(dead_code)]
pub fn rician_fig3_point() -> isac::montecarlo::PointSpec {
    let mut s = isac::scenario::Scenario::default();
    s.channel.fading = isac::params::FadingKind::Rician;
    s.channel.antennas = 2;
    let mut spec = isac::montecarlo::PointSpec::new(s, isac::edge_server::Method::paper_fig3());
    spec.j_values = vec![1, 3, 10];
    spec.sum_rate = true;
    spec.peb = true;
    spec
}
