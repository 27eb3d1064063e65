//! Mean and variance of a per-trial quantity in memory that does not grow with the trials, and
//! the same bits however the trials were split (chunks, threads, shards, checkpoints).
//!
//! The trials are grouped into **leaves** of [`LEAF_TRIALS`] consecutive trial indices
//! (leaf ℓ holds trials ℓ·64 … ℓ·64 + 63); a leaf's moments come from its values in trial order
//! (two passes: the mean, then the sum of squared deviations). Leaves are combined along one
//! fixed binary tree over the leaf indices: block (level l, index i) covers leaves i·2^l …
//! (i + 1)·2^l − 1 and is Chan's merge of its two halves,
//!
//! n = n_a + n_b, δ = x̄_b − x̄_a, x̄ = x̄_a + δ·n_b/n, M₂ = M₂,a + M₂,b + δ²·n_a·n_b/n
//!
//! (Chan, Golub and LeVeque's pairwise update, the stable form of Welford's). A range of trials
//! keeps the blocks of the tree it covers whole, at most two per level, and the values of
//! the leaves it covers only in part (at most two, so at most 2·64 values): appending the next
//! range completes those leaves from the values themselves and joins sibling blocks. Every
//! block is thus computed from the same numbers in the same order whatever the split, and the
//! moments of the whole range, the left-to-right merge of its blocks, are bit-identical for
//! any partition into consecutive ranges (tested below against random splits).

use serde::{Deserialize, Serialize};

/// Trials per leaf of the merge tree.
pub const LEAF_TRIALS: u64 = 64;

/// Count, mean and sum of squared deviations M₂ of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Moments {
    /// Sample size.
    pub n: u64,
    /// Sample mean.
    pub mean: f64,
    /// Σ (x − x̄)².
    pub m2: f64,
}

impl Moments {
    /// The moments of `xs`, by two passes (mean, then squared deviations).
    pub fn of(xs: &[f64]) -> Moments {
        if xs.is_empty() {
            return Moments::default();
        }
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let m2 = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>();
        Moments { n: xs.len() as u64, mean, m2 }
    }

    /// Chan's merge of the moments of two disjoint samples (`self` first).
    pub fn merge(self, b: Moments) -> Moments {
        if b.n == 0 {
            return self;
        }
        if self.n == 0 {
            return b;
        }
        let n = self.n + b.n;
        let (na, nb, nf) = (self.n as f64, b.n as f64, n as f64);
        let delta = b.mean - self.mean;
        Moments {
            n,
            mean: self.mean + delta * (nb / nf),
            m2: self.m2 + b.m2 + delta * delta * (na * nb / nf),
        }
    }

    /// Sample variance (n − 1); 0 for fewer than two values.
    pub fn variance(&self) -> f64 {
        if self.n > 1 { (self.m2 / (self.n - 1) as f64).max(0.0) } else { 0.0 }
    }
}

/// A piece of a range of trials: a leaf covered in part (its values) or a whole block.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
enum Piece {
    /// The values of trials `first`, `first + 1`, … of one leaf that the range does not cover
    /// whole (yet).
    Open { first: u64, values: Vec<f64> },
    /// The moments of block (`level`, `index`) of the tree: leaves index·2^level … .
    Block { level: u8, index: u64, moments: Moments },
}

/// The mergeable moments of one quantity over a range of consecutive trials.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TrialMoments {
    /// The first trial covered and one past the last (equal when empty).
    start: u64,
    end: u64,
    pieces: Vec<Piece>,
}

/// The error of appending a range that does not continue this one.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NotConsecutive {
    /// One past the last trial of the range appended to.
    pub end: u64,
    /// The first trial of the range appended.
    pub start: u64,
}

impl std::fmt::Display for NotConsecutive {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "trials from {} do not continue trials up to {}", self.start, self.end)
    }
}

/// Results whose trials do not follow each other cannot be joined.
impl From<NotConsecutive> for crate::error::Error {
    fn from(e: NotConsecutive) -> Self {
        crate::error::Error::Incompatible(e.to_string())
    }
}

impl TrialMoments {
    /// Values counted.
    pub fn count(&self) -> u64 {
        self.end - self.start
    }

    /// The trials covered.
    pub fn trials(&self) -> std::ops::Range<u64> {
        self.start..self.end
    }

    /// Adds the value of trial `trial`, which must follow the last one added (the first value
    /// may be of any trial).
    pub fn push(&mut self, trial: u64, x: f64) -> Result<(), NotConsecutive> {
        if self.count() == 0 {
            *self = TrialMoments { start: trial, end: trial, pieces: Vec::new() };
        } else if trial != self.end {
            return Err(NotConsecutive { end: self.end, start: trial });
        }
        let leaf = trial / LEAF_TRIALS;
        match self.pieces.last_mut() {
            Some(Piece::Open { first, values }) if *first / LEAF_TRIALS == leaf => values.push(x),
            _ => self.pieces.push(Piece::Open { first: trial, values: vec![x] }),
        }
        self.end = trial + 1;
        self.close_last();
        Ok(())
    }

    /// Appends the moments of the range that follows this one.
    pub fn append(&mut self, other: TrialMoments) -> Result<(), NotConsecutive> {
        if other.count() == 0 {
            return Ok(());
        }
        if self.count() == 0 {
            *self = other;
            return Ok(());
        }
        if other.start != self.end {
            return Err(NotConsecutive { end: self.end, start: other.start });
        }
        self.end = other.end;
        for piece in other.pieces {
            match (self.pieces.last_mut(), piece) {
                (Some(Piece::Open { first, values }), Piece::Open { first: next, values: more })
                    if *first / LEAF_TRIALS == next / LEAF_TRIALS =>
                {
                    values.extend(more);
                    self.close_last();
                }
                (_, piece) => {
                    self.pieces.push(piece);
                    self.carry();
                }
            }
        }
        Ok(())
    }

    /// The moments of every value: the blocks and open leaves merged left to right.
    pub fn moments(&self) -> Moments {
        self.pieces.iter().fold(Moments::default(), |acc, p| {
            acc.merge(match p {
                Piece::Open { values, .. } => Moments::of(values),
                Piece::Block { moments, .. } => *moments,
            })
        })
    }

    /// Checks the structure of data read from disk: the pieces tile the range in order,
    /// open leaves within one leaf and blocks on the tree.
    pub fn check(&self) -> Result<(), String> {
        let mut at = self.start;
        for p in &self.pieces {
            match p {
                Piece::Open { first, values } => {
                    let last = first + values.len() as u64;
                    if *first != at || values.is_empty() || (last - 1) / LEAF_TRIALS != first / LEAF_TRIALS {
                        return Err(format!(
                            "an open leaf at trial {first} of {} values does not continue trial {at}",
                            values.len()
                        ));
                    }
                    at = last;
                }
                Piece::Block { level, index, moments } => {
                    let span = LEAF_TRIALS.checked_shl(u32::from(*level)).unwrap_or(0);
                    if span == 0 || index.checked_mul(span) != Some(at) || moments.n != span {
                        return Err(format!(
                            "block ({level}, {index}) of {} values does not continue trial {at}",
                            moments.n
                        ));
                    }
                    at += span;
                }
            }
        }
        if at != self.end {
            return Err(format!("the pieces end at trial {at}, the range at {}", self.end));
        }
        Ok(())
    }

    /// Turns the last piece into a leaf block once it covers its whole leaf, and carries.
    fn close_last(&mut self) {
        let full = matches!(self.pieces.last(),
            Some(Piece::Open { first, values }) if first % LEAF_TRIALS == 0 && values.len() as u64 == LEAF_TRIALS);
        if full && let Some(Piece::Open { first, values }) = self.pieces.pop() {
            self.pieces.push(Piece::Block {
                level: 0,
                index: first / LEAF_TRIALS,
                moments: Moments::of(&values),
            });
            self.carry();
        }
    }

    /// Joins the last two pieces while they are the two halves of one block.
    fn carry(&mut self) {
        while let [
            ..,
            Piece::Block { level: la, index: ia, moments: a },
            Piece::Block { level: lb, index: ib, moments: b },
        ] = self.pieces[..]
        {
            if la != lb || ia % 2 != 0 || ib != ia + 1 {
                return;
            }
            self.pieces.truncate(self.pieces.len() - 2);
            self.pieces.push(Piece::Block { level: la + 1, index: ia / 2, moments: a.merge(b) });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn values(n: u64) -> Vec<f64> {
        // heavy-tailed and of mixed magnitudes, so that summation order shows in the bits
        (0..n)
            .map(|t| ((t * 2_654_435_761) % 1000) as f64 * 1e-3 + 1.0 / (1.0 + (t % 7) as f64).powi(3))
            .collect()
    }

    fn whole(start: u64, xs: &[f64]) -> TrialMoments {
        let mut m = TrialMoments::default();
        for (i, &x) in xs.iter().enumerate() {
            m.push(start + i as u64, x).unwrap();
        }
        m
    }

    #[test]
    fn moments_of_a_known_sample_and_chans_merge() {
        let m = Moments::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!((m.n, m.mean, m.m2), (4, 2.5, 5.0));
        assert!((m.variance() - 5.0 / 3.0).abs() < 1e-15);
        let merged = Moments::of(&[1.0, 2.0]).merge(Moments::of(&[3.0, 4.0]));
        assert_eq!((merged.n, merged.mean, merged.m2), (4, 2.5, 5.0));
        assert_eq!(Moments::default().merge(m), m);
        assert_eq!(m.merge(Moments::default()), m);
    }

    #[test]
    fn the_tree_gives_the_two_pass_moments_to_rounding() {
        let xs = values(10_007);
        let tree = whole(0, &xs).moments();
        let direct = Moments::of(&xs);
        assert_eq!(tree.n, direct.n);
        assert!((tree.mean - direct.mean).abs() <= 1e-14 * direct.mean.abs());
        assert!((tree.m2 - direct.m2).abs() <= 1e-12 * direct.m2);
        // memory: a handful of blocks and at most one open leaf
        assert!(whole(0, &xs).pieces.len() <= 2 * 64);
    }

    #[test]
    fn a_range_that_does_not_continue_is_refused() {
        let mut a = whole(0, &values(10));
        assert_eq!(a.push(11, 1.0), Err(NotConsecutive { end: 10, start: 11 }));
        assert!(a.append(whole(12, &values(3))).is_err());
        assert!(a.check().is_ok());
    }

    proptest! {
        /// The moments of trials start..start + n are the same bits however the range is cut into
        /// consecutive parts and in whatever tree the parts are appended.
        #[test]
        fn any_split_gives_the_same_bits(start in 0u64..300, n in 1u64..1500, cuts in prop::collection::vec(0.0f64..1.0, 0..12), tree in any::<bool>()) {
            let xs = values(start + n)[start as usize..].to_vec();
            let reference = whole(start, &xs);
            let mut at: Vec<u64> = cuts.iter().map(|c| (c * n as f64) as u64).collect();
            at.push(0);
            at.push(n);
            at.sort_unstable();
            at.dedup();
            let mut parts: Vec<TrialMoments> =
                at.windows(2).map(|w| whole(start + w[0], &xs[w[0] as usize..w[1] as usize])).collect();
            prop_assert!(parts.iter().all(|p| p.check().is_ok()));
            let joined = if tree {
                // pairwise, as a parallel reduction joins them
                while parts.len() > 1 {
                    let mut next = Vec::new();
                    for pair in parts.chunks(2) {
                        let mut a = pair[0].clone();
                        if let Some(b) = pair.get(1) {
                            a.append(b.clone()).unwrap();
                        }
                        next.push(a);
                    }
                    parts = next;
                }
                parts.pop().unwrap()
            } else {
                let mut acc = TrialMoments::default();
                for p in parts {
                    acc.append(p).unwrap();
                }
                acc
            };
            prop_assert_eq!(&joined, &reference);
            let (a, b) = (joined.moments(), reference.moments());
            prop_assert_eq!((a.n, a.mean.to_bits(), a.m2.to_bits()), (b.n, b.mean.to_bits(), b.m2.to_bits()));
            prop_assert!(joined.check().is_ok());
        }
    }
}
