//! Statistics of per-trial samples: mean with 90 % CI, median (with its order-statistic CI),
//! percentiles and the CDF of iterations to convergence.
//!
//! Samples are kept per trial in trial order; every statistic is computed by one sequential
//! pass over them, so the result is bit-identical however the trials were scheduled.

use serde::{Deserialize, Serialize};

/// z quantile of the two-sided 90 % normal interval.
pub const Z90: f64 = 1.644_853_626_951_472_2;

/// Summary statistics of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Sample size.
    pub n: u64,
    /// Sample mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1).
    pub std: f64,
    /// Lower end of the 90 % CI of the mean (normal approximation).
    pub ci90_lo: f64,
    /// Upper end of the 90 % CI of the mean.
    pub ci90_hi: f64,
    /// Median.
    pub median: f64,
    /// Lower end of the distribution-free 90 % CI of the median (order statistics).
    pub median_ci90_lo: f64,
    /// Upper end of the 90 % CI of the median.
    pub median_ci90_hi: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
}

impl Summary {
    /// Summarises `xs` (finite values). An empty sample gives all zeros with n = 0.
    pub fn of(xs: &[f64]) -> Summary {
        let n = xs.len();
        if n == 0 {
            return Summary {
                n: 0,
                mean: 0.0,
                std: 0.0,
                ci90_lo: 0.0,
                ci90_hi: 0.0,
                median: 0.0,
                median_ci90_lo: 0.0,
                median_ci90_hi: 0.0,
                p90: 0.0,
                p99: 0.0,
                min: 0.0,
                max: 0.0,
            };
        }
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var =
            if n > 1 { xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64 } else { 0.0 };
        let std = var.sqrt();
        let half = Z90 * std / (n as f64).sqrt();
        let mut sorted = xs.to_vec();
        sorted.sort_by(f64::total_cmp);
        let (lo, hi) = median_ci_ranks(n);
        Summary {
            n: n as u64,
            mean,
            std,
            ci90_lo: mean - half,
            ci90_hi: mean + half,
            median: quantile_sorted(&sorted, 0.5),
            median_ci90_lo: sorted[lo],
            median_ci90_hi: sorted[hi],
            p90: quantile_sorted(&sorted, 0.9),
            p99: quantile_sorted(&sorted, 0.99),
            min: sorted[0],
            max: sorted[n - 1],
        }
    }

    /// Whether `value` lies in the 90 % CI of the mean.
    pub fn ci_contains(&self, value: f64) -> bool {
        (self.ci90_lo..=self.ci90_hi).contains(&value)
    }
}

/// Quantile `p` of sorted data, linear interpolation between order statistics (type 7).
pub fn quantile_sorted(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    if n == 0 {
        return 0.0;
    }
    let h = (n - 1) as f64 * p.clamp(0.0, 1.0);
    let i = h.floor() as usize;
    let frac = h - i as f64;
    if i + 1 < n { sorted[i] + frac * (sorted[i + 1] - sorted[i]) } else { sorted[n - 1] }
}

/// 0-based ranks bracketing the median with ≥ 90 % coverage (normal approximation of the
/// binomial, clamped to the sample).
fn median_ci_ranks(n: usize) -> (usize, usize) {
    let centre = n as f64 / 2.0;
    let half = Z90 * (n as f64).sqrt() / 2.0;
    let lo = (centre - half).floor().max(1.0) as usize - 1;
    let hi = ((centre + half).ceil() as usize).clamp(1, n) - 1;
    (lo.min(n - 1), hi)
}

/// Histogram of the sensing iterations a method used, split by convergence.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct IterationHistogram {
    /// `converged[j-1]`: trials that converged after exactly j iterations.
    pub converged: Vec<u64>,
    /// Trials that did not converge within the budget.
    pub not_converged: u64,
}

impl IterationHistogram {
    /// Builds the histogram from per-trial convergence iterations (0 = did not converge).
    pub fn of(converged_at: &[u16], j_max: u32) -> Self {
        let mut h = IterationHistogram { converged: vec![0; j_max as usize], not_converged: 0 };
        for &c in converged_at {
            match (c as usize).checked_sub(1).and_then(|i| h.converged.get_mut(i)) {
                Some(slot) => *slot += 1,
                None => h.not_converged += 1,
            }
        }
        h
    }

    /// Trials counted.
    pub fn total(&self) -> u64 {
        self.converged.iter().sum::<u64>() + self.not_converged
    }

    /// CDF of iterations to convergence: `P(converged within j)`, j = 1..=J_max. Trials that
    /// never converged keep the CDF below 1 at J_max.
    pub fn cdf(&self) -> Vec<f64> {
        let total = self.total().max(1) as f64;
        let mut acc = 0;
        self.converged
            .iter()
            .map(|c| {
                acc += c;
                acc as f64 / total
            })
            .collect()
    }
}

/// ln Γ(a) for a > 0 (Lanczos, g = 7, nine coefficients: about 15 digits).
pub fn ln_gamma(a: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if a < 0.5 {
        // reflection
        let pi = std::f64::consts::PI;
        return (pi / (pi * a).sin()).ln() - ln_gamma(1.0 - a);
    }
    let x = a - 1.0;
    let t = x + 7.5;
    let mut sum = C[0];
    for (i, c) in C.iter().enumerate().skip(1) {
        sum += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// Q(a, x) = Γ(a, x)/Γ(a), the upper regularised incomplete gamma function (a > 0, x ≥ 0): its
/// series below x = a + 1, its continued fraction (modified Lentz) above.
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if x.is_nan() || x <= 0.0 {
        return 1.0;
    }
    let log_prefactor = -x + a * x.ln() - ln_gamma(a);
    if x < a + 1.0 {
        let (mut term, mut sum, mut n) = (1.0 / a, 1.0 / a, a);
        for _ in 0..1000 {
            n += 1.0;
            term *= x / n;
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        (1.0 - sum * log_prefactor.exp()).clamp(0.0, 1.0)
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..1000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-16 {
                break;
            }
        }
        (log_prefactor.exp() * h).clamp(0.0, 1.0)
    }
}

/// P(χ²_dof ≥ x), the survival function of the chi-square law with `dof` ≥ 1 degrees of freedom.
pub fn chi2_survival(x: f64, dof: usize) -> f64 {
    gamma_q(dof.max(1) as f64 / 2.0, x / 2.0)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_chi_square_tail_has_its_tabulated_values() {
        use super::{chi2_survival, ln_gamma};
        // the 5 % and 0.1 % points of χ²_1, χ²_2, χ²_5, χ²_30
        for (x, dof, p) in [
            (3.841_458_820_694_124, 1, 0.05),
            (10.827_566_170_662_733, 1, 0.001),
            (5.991_464_547_107_979, 2, 0.05),
            (11.070_497_693_516_351, 5, 0.05),
            (43.772_971_825_742_19, 30, 0.05),
        ] {
            let got = chi2_survival(x, dof);
            assert!((got / p - 1.0).abs() < 1e-9, "χ²_{dof} at {x}: {got} vs {p}");
        }
        // even dof: Q(m, y) = e^{−y} Σ_{k<m} y^k/k! exactly (dof = 30: m = 15)
        for x in [5.0, 20.0, 29.0, 31.0, 59.703_066_461_166_5, 120.0] {
            let y: f64 = x / 2.0;
            let (mut term, mut sum) = (1.0, 1.0);
            for k in 1..15 {
                term *= y / k as f64;
                sum += term;
            }
            let exact = (-y).exp() * sum;
            assert!(
                (chi2_survival(x, 30) / exact - 1.0).abs() < 1e-10,
                "{x}: {} vs {exact}",
                chi2_survival(x, 30)
            );
        }
        // χ²_2 is exponential: exp(−x/2), on both sides of the series/fraction switch
        for x in [0.1, 1.0, 2.9, 3.1, 20.0, 200.0] {
            assert!((chi2_survival(x, 2) / (-x / 2.0f64).exp() - 1.0).abs() < 1e-12, "{x}");
        }
        assert_eq!(chi2_survival(0.0, 3), 1.0);
        assert!(chi2_survival(1e6, 3) == 0.0);
        // Γ(5) = 24, Γ(1/2) = √π
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-13);
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-13);
    }

    use super::*;

    #[test]
    fn summary_of_a_known_sample() {
        let xs: Vec<f64> = (1..=101).map(f64::from).collect();
        let s = Summary::of(&xs);
        assert_eq!(s.mean, 51.0);
        assert_eq!(s.median, 51.0);
        assert_eq!((s.min, s.max), (1.0, 101.0));
        assert_eq!(s.p90, 91.0);
        assert_eq!(s.p99, 100.0);
        let std = (xs.iter().map(|x| (x - 51.0_f64).powi(2)).sum::<f64>() / 100.0).sqrt();
        assert!((s.std - std).abs() < 1e-12);
        assert!((s.ci90_hi - s.mean - Z90 * std / 101f64.sqrt()).abs() < 1e-12);
        assert!(s.median_ci90_lo < 51.0 && s.median_ci90_hi > 51.0);
        assert!(s.ci_contains(51.0) && !s.ci_contains(60.0));
        let one = Summary::of(&[3.0]);
        assert_eq!(
            (one.mean, one.median, one.std, one.median_ci90_lo, one.median_ci90_hi),
            (3.0, 3.0, 0.0, 3.0, 3.0)
        );
    }

    #[test]
    fn median_ci_covers_ninety_percent() {
        // exact binomial coverage of ranks (lo, hi) for n = 1000
        let n = 1000usize;
        let (lo, hi) = median_ci_ranks(n);
        // P(lo < #below ≤ hi) = Σ_{k=lo+1}^{hi} C(n,k)/2^n, by the recursion C(n,k) = C(n,k−1)(n−k+1)/k
        let mut p = 0.5f64.powi(n as i32);
        let mut coverage = 0.0;
        for k in 1..=hi {
            p *= (n - k + 1) as f64 / k as f64;
            if k > lo {
                coverage += p;
            }
        }
        assert!((0.89..0.93).contains(&coverage), "{coverage}");
    }

    #[test]
    fn iteration_cdf() {
        let h = IterationHistogram::of(&[2, 2, 3, 0, 10], 10);
        assert_eq!(h.converged[1], 2);
        assert_eq!(h.not_converged, 1);
        let cdf = h.cdf();
        assert_eq!(cdf[0], 0.0);
        assert_eq!(cdf[1], 0.4);
        assert_eq!(cdf[2], 0.6);
        assert_eq!(cdf[9], 0.8);
    }
}
