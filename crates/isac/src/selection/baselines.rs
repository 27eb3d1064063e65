//! Selection baselines that a reviewer asks the paper to compare with: the nearest
//! subnetworks, and greedy addition. Neither is exact; both are scored with
//! [`SubsetScore::of`] in ascending index order, as the exact selectors are, so their criterion
//! is comparable bit for bit and can never beat the exact one (it may tie).

use super::{Candidates, Selection, Selector, SubsetScore, check_k, no_feasible};
use crate::error::Result;
use std::cmp::Ordering;

/// The K candidates nearest to the estimate (ties by index). Without angles every weight
/// falls with the distance, so they are the K largest weights (a candidate on the estimate
/// itself has weight 0 and comes last); with angles, by [`Candidates::range_m`].
#[derive(Debug, Clone, Copy, Default)]
pub struct Nearest;

/// K times, the candidate whose addition gives the smallest criterion tr(J⁻¹) (ties by index).
/// While no addition gives a full-rank subset (the first and, for ranges alone, the second
/// pick), the one with the largest trace is added: the most information.
#[derive(Debug, Clone, Copy, Default)]
pub struct Greedy;

fn finish(c: &Candidates, mut subset: Vec<usize>, k: usize, tol: f64) -> Result<Selection> {
    subset.sort_unstable();
    let score = SubsetScore::of(c, &subset);
    if !score.feasible(tol) {
        return Err(no_feasible(c.len(), k));
    }
    Ok(Selection { subset, wgdop_sq_rel: score.wgdop_sq() })
}

impl Selector for Nearest {
    fn select(&self, c: &Candidates, k: usize, tol: f64) -> Result<Selection> {
        check_k(c, k)?;
        let mut order: Vec<usize> = (0..c.len()).collect();
        if c.range_m.len() == c.len() {
            order.sort_by(|&a, &b| c.range_m[a].total_cmp(&c.range_m[b]).then(a.cmp(&b)));
        } else {
            order.sort_by(|&a, &b| c.w[b].total_cmp(&c.w[a]).then(a.cmp(&b)));
        }
        order.truncate(k);
        finish(c, order, k, tol)
    }
}

impl Selector for Greedy {
    fn select(&self, c: &Candidates, k: usize, tol: f64) -> Result<Selection> {
        check_k(c, k)?;
        let mut chosen: Vec<usize> = Vec::with_capacity(k);
        let mut taken = vec![false; c.len()];
        let mut score = SubsetScore::start(c);
        for _ in 0..k {
            // (criterion, −trace) of the best addition so far, smallest first
            let mut best: Option<(f64, f64, usize, SubsetScore)> = None;
            for (n, _) in taken.iter().enumerate().filter(|(_, t)| !**t) {
                let next = score.push(c, &chosen, n);
                let key = (next.criterion(tol), -next.trace);
                let better = match &best {
                    None => true,
                    Some((v, t, _, _)) => match key.0.total_cmp(v) {
                        Ordering::Less => true,
                        Ordering::Equal => key.1 < *t,
                        Ordering::Greater => false,
                    },
                };
                if better {
                    best = Some((key.0, key.1, n, next));
                }
            }
            let Some((_, _, n, next)) = best else { break };
            chosen.push(n);
            taken[n] = true;
            score = next;
        }
        finish(c, chosen, k, tol)
    }
}
