//! Exhaustive search over all C(N, K) subsets (the paper's solver of P1.1).

use super::{Candidates, Selection, Selector, SubsetScore, check_k, no_feasible};
use crate::error::Result;

/// Enumerates every K-subset in lexicographic order, with the partial sums of the first
/// K − 1 members hoisted out of the innermost loop, and keeps the first one of minimum WGDOP.
#[derive(Debug, Clone, Copy, Default)]
pub struct Exhaustive;

struct Search<'a> {
    c: &'a Candidates,
    k: usize,
    tol: f64,
    chosen: Vec<usize>,
    best: f64,
    best_subset: Vec<usize>,
}

impl Search<'_> {
    fn descend(&mut self, start: usize, score: SubsetScore) {
        let depth = self.chosen.len();
        let n = self.c.len();
        if depth + 1 == self.k {
            self.last_level(start, score);
            return;
        }
        for i in start..=(n - (self.k - depth)) {
            let next = score.push(self.c, &self.chosen, i);
            self.chosen.push(i);
            self.descend(i + 1, next);
            self.chosen.pop();
        }
    }

    /// The innermost loop: one candidate completes the subset.
    fn last_level(&mut self, start: usize, score: SubsetScore) {
        for i in start..self.c.len() {
            let s = score.push(self.c, &self.chosen, i);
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

impl Selector for Exhaustive {
    fn select(&self, c: &Candidates, k: usize, tol: f64) -> Result<Selection> {
        check_k(c, k)?;
        let mut search = Search {
            c,
            k,
            tol,
            chosen: Vec::with_capacity(k),
            best: f64::INFINITY,
            best_subset: Vec::with_capacity(k),
        };
        search.descend(0, SubsetScore::default());
        if search.best_subset.is_empty() {
            return Err(no_feasible(c.len(), k));
        }
        Ok(Selection { subset: search.best_subset, wgdop_sq_rel: search.best })
    }
}
