//! Exact branch-and-bound solver of P1.1.
//!
//! Candidates are visited in order of decreasing weight (ties by index; with angles the weight
//! of a candidate is the trace w_n + wb_n of its rank-two term). At a partial subset
//! with information matrix A (eigenvalues μ₁ ≥ μ₂) and r members still to add from positions
//! ≥ q, every completion adds a PSD matrix of trace at most W = the r largest remaining
//! weights. By Weyl's inequality the eigenvalues of the completion are μ_i + x_i with x ≥ 0,
//! Σx = W, so
//!
//! `tr(A_full⁻¹) ≥ min_{x ≥ 0, Σx = W} Σ 1/(μ_i + x_i)` (water-filling),
//!
//! which is `4/(tr A + W)` when `W ≥ μ₁ − μ₂` and `1/μ₁ + 1/(μ₂ + W)` otherwise.
//!
//! **The bound with angles.** Each candidate then adds `A_n = w_n u_n u_nᵀ + wb_n v_n v_nᵀ`, PSD of
//! rank ≤ 2 and trace t_n = w_n + wb_n. Nothing above used rank one: for any PSD B with
//! tr B ≤ W, Weyl's inequality gives λ_i(A + B) = μ_i + x_i with x_i ≥ 0 and
//! Σ x_i = tr B ≤ W, and Σ 1/(μ_i + x_i) is decreasing in every x_i, so its minimum over
//! Σ x_i ≤ W is the water-filling value at Σ x_i = W. A completion by r candidates from
//! positions ≥ q adds B = Σ A_n with tr B = Σ t_n ≤ W = the r largest remaining traces. So the
//! same bound holds with the traces in place of the weights, and the search stays exact
//! (tested against exhaustive search with angle terms). W shrinks as
//! q grows, so once the bound exceeds the best WGDOP² found, no later position can help and
//! the loop stops. Weights fall off as d⁻⁶, so almost every branch is cut.
//!
//! **The bound with a prior.** A tracker's prior information P (PSD, common to every subset)
//! makes the criterion tr((P + Σ_n A_n)⁻¹). The search starts from the partial matrix A = P
//! instead of 0; nothing above assumed A = 0 at the root (Weyl's inequality holds for any PSD
//! A, and a completion still adds a PSD B with tr B ≤ W), so the bound and the pruning stay
//! valid and the search exact (tested against exhaustive search with priors, bit for bit).
//! With a positive definite prior every subset has full rank, so K = 1 of ranges alone is
//! feasible.
//!
//! Only a prefix of the sorted order is materialised; the rest is bounded by the last weight
//! of the prefix, and the prefix grows (×4) only when that bound cannot rule the tail out.
//! Leaves are scored with [`SubsetScore::of`] in ascending index order and ties are broken
//! lexicographically, exactly as [`super::Exhaustive`] does, so both return the same subset
//! with a bit-identical value.

use super::{Candidates, Selection, Selector, SubsetScore, check_k, no_feasible};
use crate::error::Result;
use crate::geometry::{Point, Sym2};
use std::cmp::Ordering;

/// The exact branch-and-bound selector (the default).
#[derive(Debug, Clone, Copy, Default)]
pub struct BranchAndBound;

/// Search nodes visited before the selector gives up with [`crate::Error::LimitExceeded`]. Random
/// deployments need hundreds; only contrived inputs with massive exact ties (every AP at the
/// same distance, K large) come near it.
pub const MAX_NODES: u64 = 200_000_000;

/// Pruning keeps branches whose bound is within this relative margin of the incumbent, so
/// rounding in the bound can never cut an optimal (or tied) subset.
const PRUNE_MARGIN: f64 = 1e-9;

/// A partial subset: its matrix and its score (with the Cauchy–Binet determinant).
#[derive(Clone, Copy, Default)]
struct Partial {
    matrix: Sym2,
    score: SubsetScore,
}

impl Partial {
    /// Lower bound of tr(A⁻¹) over all completions adding trace ≤ `w`.
    fn bound(&self, w: f64) -> f64 {
        let tr = self.score.trace;
        let mu1 = self.matrix.max_eigenvalue();
        let mu2 = if mu1 > 0.0 { (self.score.det / mu1).max(0.0) } else { 0.0 };
        if w >= mu1 - mu2 { 4.0 / (tr + w) } else { 1.0 / mu1 + 1.0 / (mu2 + w) }
    }
}

enum Outcome {
    Done,
    NeedLongerPrefix,
    TooManyNodes,
}

struct Search<'a> {
    c: &'a Candidates,
    k: usize,
    tol: f64,
    /// Candidate indices by decreasing weight (the materialised prefix).
    order: &'a [usize],
    /// Weights along `order` (decreasing).
    weights: &'a [f64],
    /// Upper bound of every weight outside the prefix.
    tail_weight: f64,
    chosen_idx: &'a mut Vec<usize>,
    leaf: &'a mut Vec<usize>,
    best: f64,
    best_subset: &'a mut Vec<usize>,
    nodes: u64,
}

impl Search<'_> {
    /// Upper bound of the total weight of `r` candidates taken from positions ≥ `q`: the sum
    /// of the next `r` weights, added directly (prefix sums would absorb weights smaller than
    /// 1e-16 of the largest, and the d⁻⁶ weights span far more than that).
    fn max_weight_from(&self, q: usize, r: usize) -> f64 {
        let len = self.weights.len();
        let end = (q + r).min(len);
        let inside: f64 = self.weights.get(q..end).map_or(0.0, |w| w.iter().sum());
        inside + (q + r - end.max(q)) as f64 * self.tail_weight
    }

    fn descend(&mut self, start: usize, partial: Partial) -> Outcome {
        let n = self.c.len();
        let depth = self.chosen_idx.len();
        let remaining = self.k - depth;
        for q in start..=(n - remaining) {
            self.nodes += 1;
            if self.nodes > MAX_NODES {
                return Outcome::TooManyNodes;
            }
            let lb = partial.bound(self.max_weight_from(q, remaining));
            if lb > self.best * (1.0 + PRUNE_MARGIN) {
                break;
            }
            if q >= self.order.len() {
                return Outcome::NeedLongerPrefix;
            }
            let idx = self.order[q];
            if remaining == 1 {
                self.evaluate_leaf(idx);
                continue;
            }
            let mut next = partial;
            next.score = partial.score.push(self.c, self.chosen_idx, idx);
            let u = Point::new(self.c.ux[idx], self.c.uy[idx]);
            next.matrix.add_rank_one(self.c.w[idx], u);
            if self.c.has_angles() {
                next.matrix.add_rank_one(self.c.wb[idx], Point::new(-u.y, u.x));
            }
            self.chosen_idx.push(idx);
            let outcome = self.descend(q + 1, next);
            self.chosen_idx.pop();
            if !matches!(outcome, Outcome::Done) {
                return outcome;
            }
        }
        Outcome::Done
    }

    /// Scores a complete subset exactly as the exhaustive selector does.
    fn evaluate_leaf(&mut self, last: usize) {
        self.leaf.clear();
        self.leaf.extend_from_slice(self.chosen_idx);
        self.leaf.push(last);
        self.leaf.sort_unstable();
        let s = SubsetScore::of(self.c, self.leaf);
        if !s.feasible(self.tol) {
            return;
        }
        let v = s.wgdop_sq();
        let better = match v.partial_cmp(&self.best) {
            Some(Ordering::Less) => true,
            Some(Ordering::Equal) => *self.leaf < *self.best_subset,
            _ => false,
        };
        if better {
            self.best = v;
            self.best_subset.clone_from(self.leaf);
        }
    }
}

/// `a` before `b` in the search order: decreasing weight `w`, ties by ascending index.
#[inline]
fn before(w: &[f64], a: usize, b: usize) -> bool {
    match w[a].total_cmp(&w[b]) {
        Ordering::Greater => true,
        Ordering::Less => false,
        Ordering::Equal => a < b,
    }
}

/// An integer whose ascending order is the search order of [`before`]: decreasing weight in
/// `f64::total_cmp`'s order (high 64 bits), then ascending index (low 64 bits).
#[inline]
fn search_key(w: f64, index: usize) -> u128 {
    let bits = w.to_bits();
    // total_cmp's order as unsigned integers: negatives reversed below the positives
    let total = if bits >> 63 == 1 { !bits } else { bits | (1 << 63) };
    (u128::from(!total) << 64) | index as u128
}

/// The first `len` candidates of the search order of weights `w`, in order. For large N, one
/// pass keeps a sorted top list (almost every candidate is rejected by one comparison with its
/// last element); for small N, a selection and a sort.
fn leading(w: &[f64], len: usize, out: &mut Vec<usize>, keys: &mut Vec<u128>) {
    out.clear();
    let n = w.len();
    if n <= 16 * len {
        // the order as one integer key per candidate: no comparator indirection
        keys.clear();
        keys.extend(w.iter().enumerate().map(|(i, &w)| search_key(w, i)));
        if len < n {
            keys.select_nth_unstable(len - 1);
            keys.truncate(len);
        }
        keys.sort_unstable();
        out.extend(keys.iter().map(|&k| k as u64 as usize));
        return;
    }
    for i in 0..n {
        if out.len() == len {
            match out.last() {
                Some(&last) if before(w, i, last) => {
                    out.pop();
                }
                _ => continue,
            }
        }
        let at = out.partition_point(|&j| before(w, j, i));
        out.insert(at, i);
    }
}

/// The buffers of a selection, kept by each thread from one call to the next, so that a
/// selection allocates only the subset it returns.
#[derive(Default)]
struct Buffers {
    order: Vec<usize>,
    keys: Vec<u128>,
    weights: Vec<f64>,
    chosen_idx: Vec<usize>,
    leaf: Vec<usize>,
    best_subset: Vec<usize>,
    /// The traces w_n + wb_n of candidates with angles.
    traces: Vec<f64>,
}

thread_local! {
    static BUFFERS: std::cell::RefCell<Buffers> = std::cell::RefCell::default();
}

impl Selector for BranchAndBound {
    fn select(&self, c: &Candidates, k: usize, tol: f64) -> Result<Selection> {
        check_k(c, k)?;
        BUFFERS.with_borrow_mut(|buffers| select_with(c, k, tol, buffers))
    }
}

/// [`BranchAndBound::select`] in the buffers `b`.
fn select_with(c: &Candidates, k: usize, tol: f64, b: &mut Buffers) -> Result<Selection> {
    let n = c.len();
    let mut len = n.min((2 * k + 2).max(8));
    let mut traces = std::mem::take(&mut b.traces);
    traces.clear();
    if c.has_angles() {
        traces.extend((0..n).map(|i| c.trace_of(i)));
    }
    let result = search_with(c, k, tol, b, if c.has_angles() { &traces } else { &c.w }, &mut len);
    b.traces = traces;
    result
}

/// The search of [`select_with`] in the order of the candidate weights `w` (w_n, or the traces
/// w_n + wb_n with angles).
fn search_with(
    c: &Candidates,
    k: usize,
    tol: f64,
    b: &mut Buffers,
    w: &[f64],
    len: &mut usize,
) -> Result<Selection> {
    let n = c.len();
    loop {
        let len_now = *len;
        leading(w, len_now, &mut b.order, &mut b.keys);
        b.weights.clear();
        b.weights.extend(b.order.iter().map(|&i| w[i]));
        let tail_weight = if len_now < n { w[b.order[len_now - 1]] } else { 0.0 };
        for v in [&mut b.chosen_idx, &mut b.leaf, &mut b.best_subset] {
            v.clear();
        }
        let mut search = Search {
            c,
            k,
            tol,
            order: &b.order,
            weights: &b.weights,
            tail_weight,
            chosen_idx: &mut b.chosen_idx,
            leaf: &mut b.leaf,
            best: f64::INFINITY,
            best_subset: &mut b.best_subset,
            nodes: 0,
        };
        let root = Partial { matrix: c.prior.unwrap_or_default(), score: SubsetScore::start(c) };
        match search.descend(0, root) {
            Outcome::Done if search.best_subset.is_empty() => return Err(no_feasible(n, k)),
            Outcome::Done => {
                return Ok(Selection { subset: search.best_subset.clone(), wgdop_sq_rel: search.best });
            }
            Outcome::NeedLongerPrefix => *len = n.min(len_now * 4),
            Outcome::TooManyNodes => {
                return Err(crate::Error::LimitExceeded(format!(
                    "the subset search visited {MAX_NODES} nodes (N = {n}, K = {k}): the weights tie massively"
                )));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn weight() -> impl Strategy<Value = f64> {
        prop_oneof![
            4 => 0.0..1.0f64,
            2 => (0..4u8).prop_map(|i| f64::from(i) * 0.25), // ties
            1 => any::<f64>(), // negative, infinite, NaN: any order must be total_cmp's
            1 => Just(-0.0),
        ]
    }

    proptest! {
        #![proptest_config(crate::test_support::proptest_config(512))]

        /// Both ways of taking the leading candidates (the keyed selection for small N, the
        /// streamed top list for large N) give the first `len` of the full sort by `before`.
        #[test]
        fn leading_candidates_follow_the_search_order(
            w in prop::collection::vec(weight(), 1..90),
            len_seed in any::<prop::sample::Index>(),
        ) {
            let n = w.len();
            let len = 1 + len_seed.index(n);
            let mut all: Vec<usize> = (0..n).collect();
            all.sort_by(|&a, &b| if before(&w, a, b) { Ordering::Less } else if before(&w, b, a) { Ordering::Greater } else { Ordering::Equal });
            let mut got = Vec::new();
            leading(&w, len, &mut got, &mut Vec::new());
            prop_assert_eq!(&got[..], &all[..len]);
        }
    }
}
