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

/// The one-sample Kolmogorov-Smirnov statistic sup |F_n − F| of `xs` against the CDF `cdf`,
/// and its critical value at level α = 0.001, 1.95/√n.
pub fn ks_one_sample(xs: &[f64], cdf: impl Fn(f64) -> f64) -> (f64, f64) {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len() as f64;
    let d = v.iter().enumerate().fold(0f64, |d, (i, &x)| {
        let f = cdf(x);
        d.max((f - i as f64 / n).abs()).max(((i + 1) as f64 / n - f).abs())
    });
    (d, 1.95 / n.sqrt())
}

/// Φ(x), the standard normal CDF, by the Chebyshev fit of erfc with fractional error below
/// 1.2·10⁻⁷ everywhere (Press et al., Numerical Recipes, `erfcc`): far below what a KS test of
/// any sample size here can see.
pub fn normal_cdf(x: f64) -> f64 {
    let z = (x / std::f64::consts::SQRT_2).abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let erfc = t * poly.exp();
    if x >= 0.0 { 1.0 - 0.5 * erfc } else { 0.5 * erfc }
}
