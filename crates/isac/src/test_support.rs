//! Shared by the unit tests and (through `tests/common`) the integration tests.

use proptest::test_runner::{Config, FileFailurePersistence, RngSeed};

/// Property-test configuration: `cases` cases from a fixed seed, so that CI runs are
/// reproducible. `ISAC_PROPTEST_SEED=<u64>` explores another part of the input space and
/// `ISAC_PROPTEST_CASES=<n>` runs more cases.
pub fn proptest_config(cases: u32) -> Config {
    let env = |name: &str| std::env::var(name).ok().and_then(|v| v.parse::<u64>().ok());
    Config {
        cases: env("ISAC_PROPTEST_CASES").map_or(cases, |c| c as u32),
        rng_seed: RngSeed::Fixed(env("ISAC_PROPTEST_SEED").unwrap_or(20261213)),
        failure_persistence: Some(Box::new(FileFailurePersistence::Off)),
        ..Config::default()
    }
}
