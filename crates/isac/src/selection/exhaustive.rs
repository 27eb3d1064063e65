//! Exhaustive search over all C(N, K) subsets (the paper's solver of P1.1).

use super::{Candidates, Selection, Selector, SubsetScore, check_k, no_feasible};
use crate::error::Result;

/// Enumerates every K-subset in lexicographic order and keeps the first one of minimum WGDOP.
///
/// The partial scores of the first K − 1 members are hoisted out of the innermost loop, and
/// the pair terms `w_p (u_p × u_n)²` of the Cauchy–Binet determinant are tabulated once per
/// call (for N ≤ `PAIR_TABLE_MAX_N` = 1024), so the innermost loop does K − 1 additions, one
/// division and one comparison per subset, with no allocation. The arithmetic is exactly that
/// of [`SubsetScore::of`], so the values are bit-identical to the branch-and-bound selector's.
#[derive(Debug, Clone, Copy, Default)]
pub struct Exhaustive;

/// Largest N for which the N × N table of pair terms is built (8 MB at N = 1024).
pub const PAIR_TABLE_MAX_N: usize = 1024;

struct Search<'a> {
    c: &'a Candidates,
    /// `pairs[p * n + q] = w_p (u_p × u_q)²` (empty: computed on the fly).
    pairs: Vec<f64>,
    k: usize,
    tol: f64,
    chosen: Vec<usize>,
    best: f64,
    best_subset: Vec<usize>,
}

impl Search<'_> {
    /// [`SubsetScore::push`] with the pair terms read from the table.
    #[inline]
    fn push(&self, score: &SubsetScore, n: usize) -> SubsetScore {
        if self.pairs.is_empty() {
            return score.push(self.c, &self.chosen, n);
        }
        let stride = self.c.len();
        let mut s = self.c.prior_cross(n);
        for &p in &self.chosen {
            s += self.pairs[p * stride + n];
        }
        let w = self.c.w[n];
        SubsetScore { trace: score.trace + w, det: score.det + w * s, pairs: score.pairs + w * score.trace }
    }

    fn descend(&mut self, start: usize, score: SubsetScore) {
        let depth = self.chosen.len();
        let n = self.c.len();
        if depth + 1 == self.k {
            self.last_level(start, score);
            return;
        }
        for i in start..=(n - (self.k - depth)) {
            let next = self.push(&score, i);
            self.chosen.push(i);
            self.descend(i + 1, next);
            self.chosen.pop();
        }
    }

    /// The innermost loop: one candidate completes the subset.
    fn last_level(&mut self, start: usize, score: SubsetScore) {
        for i in start..self.c.len() {
            let s = self.push(&score, i);
            if s.feasible(self.tol) {
                let v = s.wgdop_sq();
                if v < self.best {
                    self.best = v;
                    self.best_subset.clear();
                    self.best_subset.extend_from_slice(&self.chosen);
                    self.best_subset.push(i);
                }
            }
        }
    }
}

fn pair_table(c: &Candidates) -> Vec<f64> {
    let n = c.len();
    // (with angles every push takes SubsetScore::push's own path)
    if n > PAIR_TABLE_MAX_N || c.has_angles() {
        return Vec::new();
    }
    let mut t = Vec::with_capacity(n * n);
    for p in 0..n {
        for q in 0..n {
            let x = c.cross(p, q);
            t.push(c.w[p] * x * x);
        }
    }
    t
}

impl Selector for Exhaustive {
    fn select(&self, c: &Candidates, k: usize, tol: f64) -> Result<Selection> {
        check_k(c, k)?;
        let mut search = Search {
            c,
            pairs: pair_table(c),
            k,
            tol,
            chosen: Vec::with_capacity(k),
            best: f64::INFINITY,
            best_subset: Vec::with_capacity(k),
        };
        search.descend(0, SubsetScore::start(c));
        if search.best_subset.is_empty() {
            return Err(no_feasible(c.len(), k));
        }
        Ok(Selection { subset: search.best_subset, wgdop_sq_rel: search.best })
    }
}
