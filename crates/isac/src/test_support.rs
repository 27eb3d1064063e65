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

/// Two-sample Kolmogorov-Smirnov statistic sup |F_a − F_b|.
pub fn ks_two_sample(mut a: Vec<f64>, mut b: Vec<f64>) -> f64 {
    a.sort_by(f64::total_cmp);
    b.sort_by(f64::total_cmp);
    let (mut i, mut j, mut d) = (0usize, 0usize, 0f64);
    while i < a.len() && j < b.len() {
        if a[i] <= b[j] {
            i += 1;
        } else {
            j += 1;
        }
        d = d.max((i as f64 / a.len() as f64 - j as f64 / b.len() as f64).abs());
    }
    d
}

/// The critical value of the two-sample KS statistic at level α = 0.001 for samples of `n`
/// and `m`: 1.95·√((n + m)/(n m)).
pub fn ks_two_sample_critical(n: usize, m: usize) -> f64 {
    1.95 * ((n + m) as f64 / (n as f64 * m as f64)).sqrt()
}
