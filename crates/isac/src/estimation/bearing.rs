//! P2 with bearings (docs/angles.md): weighted least squares over range residuals and wrapped
//! bearing residuals, by the same projected, line-searched Gauss-Newton from the same
//! multi-start set (`WlsEstimator::push_starts`), plus the polar points of each AP's own range
//! and bearing after the grid ([`polar_starts`]).
//!
//! The cost is `Σ_n w_n (‖q − s_n‖ − d̂_n)² + Σ_n wb_n e_n(q)²` with
//! `e_n = wrap(θ̂_n − ∠(q − s_n))` in (−π, π], taken for whichever of a linear array's two
//! candidates is nearer to the bearing of q (so the cost is the minimum over the mirror
//! assignments, and the multi-start search finds the assignment that fits best). A bearing's
//! row of H is `(−sin θ, cos θ)/‖q − s_n‖`.
//!
//! **Ambiguity.** When another run ends farther than `estimator.ambiguity_distance_m` from the
//! winner with a χ² within `estimator.ambiguity_chi2` of it, the reports cannot tell the two
//! apart (K = 1 with a ULA: both mirror points fit exactly, unless one lies outside the area);
//! the estimate carries that alternative ([`super::Estimate::alternative`]) and the edge
//! server flags it, or resolves it with an earlier estimate.

use super::lockstep::Settings;
use super::{
    BearingObservation, Best, Estimate, Linearisation, MIN_JACOBIAN_RANGE_M, Observation, Problem, Run,
    WlsEstimator,
};
use crate::array::wrap_angle;
use crate::error::Result;
use crate::geometry::Point;
use std::f64::consts::PI;

/// The bearing residual of observation `b` at `q`: the candidate nearest to ∠(q − s).
#[inline]
pub fn bearing_residual(b: &BearingObservation, q: Point) -> f64 {
    let v = q - b.anchor;
    let theta = v.y.atan2(v.x);
    let mut e = wrap_angle(b.bearing - theta);
    let nearer = |e: f64, c: f64| {
        let e2 = wrap_angle(c - theta);
        if e2.abs() < e.abs() { e2 } else { e }
    };
    if let Some(m) = b.mirror {
        e = nearer(e, m);
    }
    if b.turned {
        e = nearer(e, b.bearing + PI);
        if let Some(m) = b.mirror {
            e = nearer(e, m + PI);
        }
    }
    e
}

/// The linearisation of the range-and-bearing cost at `q`.
fn linearise(obs: &[Observation], bearings: &[BearingObservation], q: Point) -> Linearisation {
    let mut lin = Linearisation::at(obs, q);
    for b in bearings {
        let v = q - b.anchor;
        let d2 = v.norm_sq().max(MIN_JACOBIAN_RANGE_M * MIN_JACOBIAN_RANGE_M);
        let e = bearing_residual(b, q);
        let g = Point::new(-v.y, v.x) * (1.0 / d2);
        lin.cost += b.weight * e * e;
        lin.a.add_rank_one(b.weight, g);
        lin.b = lin.b + g * (b.weight * e);
    }
    lin
}

/// The range-and-bearing WLS cost at `q`, as the runs compute it.
pub fn wls_cost_with_bearings(obs: &[Observation], bearings: &[BearingObservation], q: Point) -> f64 {
    linearise(obs, bearings, q).cost
}

/// One Gauss-Newton run from `start` (projected), with the line search and the stopping rules
/// of the range-only runs (the same loop, [`super::lockstep::reference::run_with`]).
fn run(s: &Settings, obs: &[Observation], bearings: &[BearingObservation], start: Point) -> Run {
    super::lockstep::reference::run_with(s, start, |q| linearise(obs, bearings, q))
}

/// The polar points `s + d̂ (cos θ, sin θ)` of every bearing candidate whose anchor also
/// reports a range: the last starts of a multi-start problem with bearings
/// (`WlsEstimator::push_starts`).
pub(super) fn polar_starts<'p>(problem: &'p Problem) -> impl Iterator<Item = Point> + 'p {
    problem.bearings.iter().flat_map(move |b| {
        let range = problem.obs.iter().find(|o| o.anchor == b.anchor).map(|o| o.range);
        let base = std::iter::once(b.bearing).chain(b.mirror);
        let turned = base.clone().filter(|_| b.turned).map(|t| t + PI);
        base.chain(turned).filter_map(move |t| range.map(|d| b.anchor + Point::new(t.cos(), t.sin()) * d))
    })
}

/// Solves a P2 problem with bearings (module docs).
pub(super) fn solve(e: &WlsEstimator, s: &Settings, problem: &Problem) -> Result<Estimate> {
    let (obs, bearings) = (problem.obs, problem.bearings);
    let mut points = Vec::with_capacity(8 + (e.params.grid as usize).pow(2));
    e.push_starts(s, problem, &mut points)?;
    let runs: Vec<Run> = points.iter().map(|&p| run(s, obs, bearings, p)).collect();
    let mut best = Best::default();
    for r in &runs {
        best.offer(*r);
    }
    let mut estimate = best.finish()?;
    let winner = estimate.best;
    let threshold = e.params.ambiguity_chi2 / problem.chi2_scale;
    estimate.alternative = runs
        .iter()
        .filter(|r| r.position.distance(winner.position) > e.params.ambiguity_distance_m)
        .filter(|r| r.cost - winner.cost < threshold)
        .min_by(|a, b| a.cost.total_cmp(&b.cost))
        .map(|r| r.position);
    Ok(estimate)
}
