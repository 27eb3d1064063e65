//! Runs an experiment: groups the points that differ only in J_max (their trajectories are
//! shared, exactly), runs each group through the Monte Carlo engine, and summarises.

use crate::experiment::{Experiment, Point};
use anyhow::Result;
use isac::montecarlo::stats::Summary;
use isac::montecarlo::{CellSummary, PointResult, PointSpec, RunConfig, run_point};
use isac::params::{FrameParams, Scenario};
use std::ops::Range;

/// The results of one point.
#[derive(Debug, Clone)]
pub struct PointOutcome {
    /// The point.
    pub point: Point,
    /// One summary per method, in the experiment's method order.
    pub cells: Vec<CellSummary>,
    /// DL sum-rate R_0 over the trials, bit/s (when computed).
    pub sum_rate: Option<Summary>,
}

/// A set of points simulated together.
pub struct Group {
    /// What the engine runs (all budgets of the members).
    pub spec: PointSpec,
    /// Random stream of the group.
    pub stream: u64,
    /// Indices of the member points.
    pub members: Vec<usize>,
}

/// The scenario with every parameter that acts only through J_max (eq. 1) neutralised.
fn trajectory_key(s: &Scenario) -> Scenario {
    let defaults = FrameParams::default();
    let mut key = s.clone();
    key.frame.j_max = None;
    key.frame.feedback_ms = defaults.feedback_ms;
    key.frame.sensing_ms = defaults.sensing_ms;
    key.frame.budget_ms = None;
    key
}

/// The point groups of an experiment, in a fixed order.
pub fn groups(exp: &Experiment) -> Vec<Group> {
    let meta = &exp.file.experiment;
    let mut groups: Vec<(Scenario, Group)> = Vec::new();
    for (i, p) in exp.points.iter().enumerate() {
        let key = trajectory_key(&p.scenario);
        let existing =
            if meta.independent_points { None } else { groups.iter_mut().find(|(k, _)| *k == key) };
        match existing {
            Some((_, g)) => {
                if !g.spec.j_values.contains(&p.j_max) {
                    g.spec.j_values.push(p.j_max);
                }
                g.members.push(i);
            }
            None => {
                let mut spec = PointSpec::new(p.scenario.clone(), exp.methods.clone());
                spec.j_values = vec![p.j_max];
                spec.sum_rate = meta.sum_rate;
                spec.peb = meta.peb;
                let stream = if meta.independent_points { i as u64 + 1 } else { 0 };
                groups.push((key, Group { spec, stream, members: vec![i] }));
            }
        }
    }
    groups.into_iter().map(|(_, g)| g).collect()
}

/// Runs trials `trials` of one group.
pub fn compute(
    group: &Group,
    trials: Range<u64>,
    seed: u64,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<PointResult> {
    Ok(run_point(&group.spec, &RunConfig { seed, stream: group.stream, trials }, progress)?)
}

/// The per-point summaries from every group's (complete) results.
pub fn summarise(exp: &Experiment, groups: &[Group], results: &[PointResult]) -> Vec<PointOutcome> {
    let mut outcomes: Vec<Option<PointOutcome>> = vec![None; exp.points.len()];
    let n_methods = exp.methods.len();
    for (group, result) in groups.iter().zip(results) {
        let summaries = result.summaries(&group.spec);
        let sum_rate = (!result.sum_rate.is_empty()).then(|| Summary::of(&result.sum_rate));
        for &i in &group.members {
            let point = &exp.points[i];
            let ji = result.j_values.iter().position(|&j| j == point.j_max).unwrap_or(0);
            let cells = summaries[ji * n_methods..(ji + 1) * n_methods].to_vec();
            outcomes[i] = Some(PointOutcome { point: point.clone(), cells, sum_rate });
        }
    }
    outcomes.into_iter().flatten().collect()
}
