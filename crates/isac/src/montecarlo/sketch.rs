//! Quantiles of a non-negative per-trial quantity in memory that does not grow with the trials:
//! a DDSketch (Masson, Rim and Lee, VLDB 2019), from the `ddsketchy` crate.
//!
//! A value x > 0 is counted in bucket k = ⌈ln x / ln γ⌉, γ = (1 + α)/(1 − α), and a bucket is
//! read back as 2γ^k/(1 + γ), which is within a relative α of every value in it; zero has a
//! bucket of its own. The buckets hold integer counts, so merging two sketches (adding their
//! counts) is exact and the merged sketch is the same whatever the order and the split of the
//! values. The store is sized at construction to hold every bucket a finite f64 can fall in
//! ([`QuantileSketch::new`]), so the crate never collapses buckets (which would make merges
//! order-dependent); it holds only the span of buckets the data reach (8 bytes each:
//! ln(max/min)/(2α) of them, 64 KiB for six decades at α = 10⁻³).
//!
//! **The bound.** Every order statistic x₍ᵣ₎ is read back as x̃₍ᵣ₎ with |x̃₍ᵣ₎ − x₍ᵣ₎| ≤ α·x₍ᵣ₎,
//! and the type-7 quantile (linear between x₍ᵢ₎ and x₍ᵢ₊₁₎, [`super::stats::quantile_by_rank`])
//! interpolated between the two read-back order statistics is within α·Q of the exact Q: the
//! interpolation is a convex combination. (Clamping to the exact minimum and maximum, which the
//! sketch keeps, only moves a value towards the truth.) The bound holds up to the rounding of
//! ln and exp, ~10⁻¹⁵ relative. Why this sketch: the quantities are errors in metres whose
//! tails span decades, where a relative bound on the value is what a percentile needs; a rank
//! sketch (KLL, t-digest) bounds the rank, which in a heavy tail can be far off in metres, and
//! its merges depend on their order.
//!
//! Why `ddsketchy`: it is maintained, follows Datadog's reference (and tests against it),
//! derives serde and equality, and exposes the bucket of a rank, which the order-statistic CIs
//! need; `sketches-ddsketch` answers only by level q with a floating-point rank.

use ddsketchy::DDSketch;
use serde::{Deserialize, Serialize};

/// The sketch's relative accuracy α by default.
pub const DEFAULT_RELATIVE_ACCURACY: f64 = 1e-3;

/// The smallest relative accuracy accepted (the buckets of every finite value must fit).
pub const MIN_RELATIVE_ACCURACY: f64 = 1e-5;

/// A mergeable quantile sketch of non-negative values with relative accuracy α.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QuantileSketch {
    sketch: DDSketch,
    /// α as given.
    alpha: f64,
    /// The exact extremes (the crate's are read back from buckets).
    min: f64,
    max: f64,
}

impl QuantileSketch {
    /// An empty sketch of relative accuracy `alpha`, which must lie in
    /// [[`MIN_RELATIVE_ACCURACY`], 0.5] (else `None`).
    pub fn new(alpha: f64) -> Option<Self> {
        if !(MIN_RELATIVE_ACCURACY..=0.5).contains(&alpha) {
            return None;
        }
        let ln_gamma = (2.0 * alpha / (1.0 - alpha)).ln_1p();
        // ln of the largest over the smallest positive f64 is < 745 + 710 = 1455: every bucket a
        // finite value can reach fits, so the store never collapses
        let max_bins = (1456.0 / ln_gamma).ceil() as usize + 256;
        let sketch = DDSketch::builder(alpha).max_bins(max_bins).build().ok()?;
        Some(QuantileSketch { sketch, alpha, min: f64::INFINITY, max: f64::NEG_INFINITY })
    }

    /// Counts `x` (finite and ≥ 0; anything else is counted as 0, which a caller never passes).
    pub fn add(&mut self, x: f64) {
        let x = if x.is_finite() && x > 0.0 { x } else { 0.0 };
        self.sketch.add(x);
        self.min = self.min.min(x);
        self.max = self.max.max(x);
    }

    /// Adds the counts of `other` (of the same α, else an error).
    pub fn merge(&mut self, other: &QuantileSketch) -> Result<(), String> {
        if self.alpha != other.alpha {
            return Err(format!(
                "sketches of relative accuracy {} and {} do not merge",
                self.alpha, other.alpha
            ));
        }
        self.sketch.merge(&other.sketch).map_err(|e| format!("the quantile sketches do not merge: {e:?}"))?;
        self.min = self.min.min(other.min);
        self.max = self.max.max(other.max);
        Ok(())
    }

    /// Values counted.
    pub fn count(&self) -> u64 {
        self.sketch.count()
    }

    /// The smallest value counted (exact; 0 when empty).
    pub fn min(&self) -> f64 {
        if self.count() == 0 { 0.0 } else { self.min }
    }

    /// The largest value counted (exact; 0 when empty).
    pub fn max(&self) -> f64 {
        if self.count() == 0 { 0.0 } else { self.max }
    }

    /// The order statistic of 0-based rank `rank` (< count), within α of the exact one.
    pub fn value_at_rank(&self, rank: u64) -> f64 {
        let n = self.count();
        if n == 0 {
            return 0.0;
        }
        let rank = rank.min(n - 1);
        if rank == 0 {
            return self.min();
        }
        if rank == n - 1 {
            return self.max();
        }
        let zeros = self.sketch.get_zero_count();
        if rank < zeros {
            return 0.0;
        }
        let key = self.sketch.positive_key_at_rank(rank - zeros);
        self.sketch.value(key).clamp(self.min(), self.max())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::montecarlo::stats::{quantile_by_rank, quantile_sorted};
    use rand::{RngExt, SeedableRng};

    #[test]
    fn quantiles_of_a_heavy_tail_are_within_the_bound_and_merges_are_exact() {
        // Pareto(1.2) times a log-uniform scale: eight decades
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(5);
        let xs: Vec<f64> = (0..50_000)
            .map(|_| {
                (1.0 - rng.random::<f64>()).powf(-1.0 / 1.2) * 10f64.powf(rng.random::<f64>() * 3.0 - 4.0)
            })
            .collect();
        let alpha = 1e-3;
        let mut whole = QuantileSketch::new(alpha).unwrap();
        let (mut a, mut b) = (whole.clone(), whole.clone());
        for (i, &x) in xs.iter().enumerate() {
            whole.add(x);
            if i % 3 == 0 { a.add(x) } else { b.add(x) }
        }
        b.merge(&a).unwrap();
        let mut sorted = xs.clone();
        sorted.sort_by(f64::total_cmp);
        let tol = alpha * (1.0 + 1e-12);
        for r in [0, 1, 17, 25_000, 45_000, 49_500, 49_998, 49_999] {
            let (s, exact) = (whole.value_at_rank(r), sorted[r as usize]);
            assert!((s - exact).abs() <= tol * exact, "rank {r}: {s} against {exact}");
            assert_eq!(b.value_at_rank(r), s);
        }
        for p in [0.0, 0.1, 0.5, 0.67, 0.9, 0.99, 0.999, 1.0] {
            let (s, exact) =
                (quantile_by_rank(50_000, p, |r| whole.value_at_rank(r)), quantile_sorted(&sorted, p));
            assert!((s - exact).abs() <= tol * exact, "p {p}: {s} against {exact}");
        }
        assert_eq!((whole.min(), whole.max()), (sorted[0], sorted[49_999]));
    }

    #[test]
    fn zeros_an_empty_sketch_and_bad_accuracies() {
        let mut s = QuantileSketch::new(0.01).unwrap();
        assert_eq!((s.count(), s.value_at_rank(3)), (0, 0.0));
        for x in [0.0, 0.0, 0.0, 2.0, 4.0] {
            s.add(x);
        }
        assert_eq!((s.value_at_rank(1), s.value_at_rank(2), s.value_at_rank(4)), (0.0, 0.0, 4.0));
        assert!((s.value_at_rank(3) - 2.0).abs() <= 0.02 * 2.0);
        for bad in [0.0, -0.1, 0.6, f64::NAN, 1e-7] {
            assert!(QuantileSketch::new(bad).is_none(), "{bad}");
        }
        assert!(QuantileSketch::new(0.01).unwrap().merge(&QuantileSketch::new(0.02).unwrap()).is_err());
    }
}
