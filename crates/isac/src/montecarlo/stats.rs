//! Statistics of per-trial samples: mean with 90 % CI, median (with its order-statistic CI),
//! percentiles and the CDF of iterations to convergence.
//!
//! Up to a bound on the trials (the run's `exact_trials`), samples are kept per trial in trial
//! order and every statistic is computed by one sequential pass over them, so the result is
//! bit-identical however the trials were scheduled. Above it, a [`Stream`] keeps the moments
//! ([`super::moments`]) and a quantile sketch ([`super::sketch`]) in memory that does not grow
//! with the trials, and gives the same statistics within the sketch's stated bound, again
//! bit-identical however the trials were split.

use super::moments::{Moments, NotConsecutive, TrialMoments};
use super::sketch::QuantileSketch;
use serde::{Deserialize, Serialize};

/// z quantile of the two-sided 90 % normal interval.
pub const Z90: f64 = 1.644_853_626_951_472_2;

/// The levels of a sample's CDF table ([`Summary::of_with_cdf`]).
pub const CDF_POINTS: usize = 100;

/// The level of entry `i` of a CDF table: (i + ½)/[`CDF_POINTS`].
pub fn cdf_level(i: usize) -> f64 {
    (i as f64 + 0.5) / CDF_POINTS as f64
}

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
    /// 67th percentile (3GPP's reporting points: 50, 67, 80, 90 %).
    pub p67: f64,
    /// 80th percentile.
    pub p80: f64,
    /// The distribution-free 90 % CIs (order statistics) of the 67th, 80th and 90th
    /// percentiles, (lo, hi) each.
    pub p67_ci90: (f64, f64),
    /// The 80th percentile's 90 % CI.
    pub p80_ci90: (f64, f64),
    /// The 90th percentile's 90 % CI.
    pub p90_ci90: (f64, f64),
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
}

impl Summary {
    /// Summarises `xs` (finite values). An empty sample gives all zeros with n = 0.
    pub fn of(xs: &[f64]) -> Summary {
        Summary::of_with_cdf(xs).0
    }

    /// [`Summary::of`] and the sample's quantiles at the [`CDF_POINTS`] levels
    /// q_i = (i + ½)/[`CDF_POINTS`] (the CDF's table; empty for an empty sample), from one sort.
    pub fn of_with_cdf(xs: &[f64]) -> (Summary, Vec<f64>) {
        let n = xs.len();
        if n == 0 {
            return (
                Summary {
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
                    p67: 0.0,
                    p80: 0.0,
                    p67_ci90: (0.0, 0.0),
                    p80_ci90: (0.0, 0.0),
                    p90_ci90: (0.0, 0.0),
                    min: 0.0,
                    max: 0.0,
                },
                Vec::new(),
            );
        }
        let mut sorted = xs.to_vec();
        sorted.sort_by(f64::total_cmp);
        Summary::assemble(Moments::of(xs), n as u64, |r| sorted[r as usize])
    }

    /// [`Summary::of_with_cdf`] of the values a [`Stream`] has seen: n, mean, standard
    /// deviation and its CI from the exact moments, min and max exact, and every quantile, CI
    /// end and CDF entry from the sketch (within its relative accuracy α of the exact one).
    pub fn of_stream(stream: &Stream) -> (Summary, Vec<f64>) {
        let n = stream.count();
        if n == 0 {
            return Summary::of_with_cdf(&[]);
        }
        Summary::assemble(stream.moments.moments(), n, |r| stream.sketch.value_at_rank(r))
    }

    /// The summary and CDF table of n ≥ 1 values from their moments `m` and their order
    /// statistics `at(r)` (0-based ranks): the mean's normal CI, the type-7 quantiles
    /// ([`quantile_by_rank`]) and their order-statistic CIs ([`quantile_ci_ranks`]).
    fn assemble(m: Moments, n: u64, at: impl Fn(u64) -> f64) -> (Summary, Vec<f64>) {
        let std = m.variance().sqrt();
        let half = Z90 * std / (n as f64).sqrt();
        let quantile = |p: f64| quantile_by_rank(n, p, &at);
        let ci = |q: f64| {
            let (lo, hi) = quantile_ci_ranks(n as usize, q);
            (at(lo as u64), at(hi as u64))
        };
        let (median_ci90_lo, median_ci90_hi) = ci(0.5);
        let summary = Summary {
            n,
            mean: m.mean,
            std,
            ci90_lo: m.mean - half,
            ci90_hi: m.mean + half,
            median: quantile(0.5),
            median_ci90_lo,
            median_ci90_hi,
            p90: quantile(0.9),
            p99: quantile(0.99),
            p67: quantile(0.67),
            p80: quantile(0.8),
            p67_ci90: ci(0.67),
            p80_ci90: ci(0.8),
            p90_ci90: ci(0.9),
            min: at(0),
            max: at(n - 1),
        };
        (summary, (0..CDF_POINTS).map(|i| quantile(cdf_level(i))).collect())
    }

    /// Whether `value` lies in the 90 % CI of the mean.
    pub fn ci_contains(&self, value: f64) -> bool {
        (self.ci90_lo..=self.ci90_hi).contains(&value)
    }
}

/// Quantile `p` of sorted data, linear interpolation between order statistics (type 7).
pub fn quantile_sorted(sorted: &[f64], p: f64) -> f64 {
    quantile_by_rank(sorted.len() as u64, p, |r| sorted[r as usize])
}

/// Quantile `p` of n values given by their order statistics `at(r)` (0-based ranks), linear
/// interpolation between the two around (n − 1)·p (type 7); 0 for no values.
pub fn quantile_by_rank(n: u64, p: f64, at: impl Fn(u64) -> f64) -> f64 {
    if n == 0 {
        return 0.0;
    }
    let h = (n - 1) as f64 * p.clamp(0.0, 1.0);
    let i = h.floor() as u64;
    let frac = h - i as f64;
    if i + 1 < n {
        let lo = at(i);
        lo + frac * (at(i + 1) - lo)
    } else {
        at(n - 1)
    }
}

/// The distribution-free 90 % CI of quantile `q` of sorted data: the order statistics of
/// [`quantile_ci_ranks`].
pub fn quantile_ci(sorted: &[f64], q: f64) -> (f64, f64) {
    if sorted.is_empty() {
        return (0.0, 0.0);
    }
    let (lo, hi) = quantile_ci_ranks(sorted.len(), q);
    (sorted[lo], sorted[hi])
}

/// 0-based ranks bracketing quantile `q` of n ≥ 1 samples with ≥ 90 % coverage: n·q ∓
/// z₉₀·√(n q (1 − q)) (1-based), rounded outwards and clamped to the sample. The number of
/// samples below the true quantile is Binomial(n, q), here in its normal approximation. (For the
/// median, q = 1/2, these are the ranks n/2 ∓ z₉₀·√n/2, to the bit: the factors are powers of 2.)
pub fn quantile_ci_ranks(n: usize, q: f64) -> (usize, usize) {
    let centre = n as f64 * q;
    let half = Z90 * (n as f64 * q * (1.0 - q)).sqrt();
    let lo = (centre - half).floor().max(1.0) as usize - 1;
    let hi = ((centre + half).ceil() as usize).clamp(1, n) - 1;
    (lo.min(n - 1), hi)
}

/// The streaming statistics of one non-negative per-trial quantity over a range of trials:
/// its mergeable moments and its quantile sketch. Appending the stream of the trials that
/// follow gives the stream of the whole range, whatever the split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stream {
    /// Mean and variance.
    pub moments: TrialMoments,
    /// Quantiles, min and max.
    pub sketch: QuantileSketch,
}

impl Stream {
    /// An empty stream whose sketch has relative accuracy `alpha` (`None` outside the
    /// accuracies [`QuantileSketch::new`] accepts).
    pub fn new(alpha: f64) -> Option<Stream> {
        Some(Stream { moments: TrialMoments::default(), sketch: QuantileSketch::new(alpha)? })
    }

    /// Values counted.
    pub fn count(&self) -> u64 {
        self.moments.count()
    }

    /// Adds the value of trial `trial` (the trial after the last one added).
    pub fn push(&mut self, trial: u64, x: f64) -> Result<(), NotConsecutive> {
        self.moments.push(trial, x)?;
        self.sketch.add(x);
        Ok(())
    }

    /// Appends the stream of the trials that follow.
    pub fn append(&mut self, other: Stream) -> Result<(), String> {
        self.sketch.merge(&other.sketch)?;
        self.moments.append(other.moments).map_err(|e| e.to_string())
    }

    /// Checks data read from disk: the moments' structure, and as many values in the sketch.
    pub fn check(&self) -> Result<(), String> {
        self.moments.check()?;
        if self.sketch.count() != self.count() {
            return Err(format!("a sketch of {} values for {} trials", self.sketch.count(), self.count()));
        }
        Ok(())
    }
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
        let mut counts = vec![0u64; j_max as usize + 1];
        for &c in converged_at {
            match counts.get_mut(usize::from(c)) {
                Some(slot) => *slot += 1,
                None => counts[0] += 1,
            }
        }
        IterationHistogram::of_counts(&counts, j_max)
    }

    /// The histogram from counts of trials by their iteration of convergence (`counts[c]`:
    /// converged after c iterations; `counts[0]`: did not converge), as [`IterationHistogram::of`].
    pub fn of_counts(counts: &[u64], j_max: u32) -> Self {
        let mut h = IterationHistogram { converged: vec![0; j_max as usize], not_converged: 0 };
        for (c, &count) in counts.iter().enumerate() {
            match c.checked_sub(1).and_then(|i| h.converged.get_mut(i)) {
                Some(slot) => *slot += count,
                None => h.not_converged += count,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_percentiles_cis_cover_the_true_quantiles_nine_times_in_ten() {
        // Exp(1): the q-quantile is −ln(1 − q). Over 2000 samples of 400, each CI covers it in
        // a fraction whose standard error is √(0.9·0.1/2000) = 0.0067; the order-statistic
        // interval rounds outwards, so its coverage is at least 90 % and a little more
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(12);
        let reps = 2000;
        let mut covered = [0usize; 3];
        for _ in 0..reps {
            let xs: Vec<f64> = (0..400).map(|_| -(1.0 - rng.random::<f64>()).ln()).collect();
            let s = Summary::of(&xs);
            for (i, ((lo, hi), q)) in
                [(s.p67_ci90, 0.67), (s.p80_ci90, 0.8), (s.p90_ci90, 0.9)].into_iter().enumerate()
            {
                let truth = -(1.0f64 - q).ln();
                covered[i] += usize::from(lo <= truth && truth <= hi);
            }
        }
        for (c, q) in covered.iter().zip([0.67, 0.8, 0.9]) {
            let f = *c as f64 / reps as f64;
            assert!(f > 0.9 - 4.0 * 0.0067 && f < 0.96, "p{q}: coverage {f}");
        }
    }

    #[test]
    fn summary_of_a_known_sample() {
        let xs: Vec<f64> = (1..=101).map(f64::from).collect();
        let s = Summary::of(&xs);
        assert_eq!(s.mean, 51.0);
        assert_eq!(s.median, 51.0);
        assert_eq!((s.min, s.max), (1.0, 101.0));
        assert_eq!(s.p90, 91.0);
        assert_eq!(s.p99, 100.0);
        assert_eq!((s.p67, s.p80), (68.0, 81.0));
        for ((lo, hi), p) in [(s.p67_ci90, s.p67), (s.p80_ci90, s.p80), (s.p90_ci90, s.p90)] {
            assert!(lo < p && p < hi, "{lo} {p} {hi}");
        }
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
        let (lo, hi) = quantile_ci_ranks(n, 0.5);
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
