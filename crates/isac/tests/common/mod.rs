//! Shared by the integration tests: the unit tests' property-test configuration.

#[path = "../../src/test_support.rs"]
mod test_support;

pub use test_support::proptest_config;
