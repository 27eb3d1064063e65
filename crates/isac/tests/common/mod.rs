//! Shared by the integration tests: the unit tests' property-test configuration and
//! two-sample Kolmogorov-Smirnov statistic.

// each test binary uses its own part of it
#[allow(dead_code)]
#[path = "../../src/test_support.rs"]
mod test_support;

#[allow(unused_imports)]
pub use test_support::{ks_two_sample, ks_two_sample_critical, proptest_config};
