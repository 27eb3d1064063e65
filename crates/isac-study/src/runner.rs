//! Runs an experiment: groups the points that differ only in J_max (their trajectories are
//! shared, exactly), runs each group through the Monte Carlo engine, and summarises. Groups
//! of different experiments that run the same trajectories (`isac reproduce all`: Fig. 5's
//! K = 3 curves are Fig. 3's and Fig. 4's) are computed once ([`Sharing`]).

use crate::Result;
use crate::experiment::{Experiment, Point};
use isac::edge_server::Method;
use isac::montecarlo::stats::Summary;
use isac::montecarlo::{CellSummary, PointResult, PointSpec, RunConfig, Storage, run_point_cancellable};
use isac::params::FrameParams;
use isac::scenario::Scenario;
use std::collections::HashMap;
use std::ops::Range;
use std::sync::atomic::AtomicBool;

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
                let mut spec = PointSpec::new(p.scenario.clone(), p.methods.clone());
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

/// Runs trials `trials` of `spec` (a group's, or its widened one) in the group's stream, its
/// results kept as `storage` says.
pub fn compute(
    spec: &PointSpec,
    stream: u64,
    trials: Range<u64>,
    seed: u64,
    storage: Storage,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<PointResult> {
    compute_cancellable(spec, &RunConfig { seed, stream, trials, storage }, progress, &AtomicBool::new(false))
}

/// [`compute`] of `cfg` that gives up once `cancel` is set (the Python front end's Ctrl-C);
/// the same results when it is not.
pub fn compute_cancellable(
    spec: &PointSpec,
    cfg: &RunConfig,
    progress: &(dyn Fn(u64) + Sync),
    cancel: &AtomicBool,
) -> Result<PointResult> {
    Ok(run_point_cancellable(spec, cfg, progress, cancel)?)
}

/// The summaries of the points of one group, from its (complete) results: (point index,
/// outcome) per member.
pub fn summarise_group(exp: &Experiment, group: &Group, result: &PointResult) -> Vec<(usize, PointOutcome)> {
    let n_methods = exp.methods.len();
    let summaries = result.summaries(&group.spec);
    let sum_rate: Option<Summary> = result.sum_rate_summary();
    group
        .members
        .iter()
        .map(|&i| {
            let point = &exp.points[i];
            let ji = result.j_values.iter().position(|&j| j == point.j_max).unwrap_or(0);
            let cells = summaries[ji * n_methods..(ji + 1) * n_methods].to_vec();
            (i, PointOutcome { point: point.clone(), cells, sum_rate })
        })
        .collect()
}

/// The per-point summaries from every group's (complete) results.
pub fn summarise(exp: &Experiment, groups: &[Group], results: &[PointResult]) -> Vec<PointOutcome> {
    let summaries: Vec<Vec<(usize, PointOutcome)>> =
        groups.iter().zip(results).map(|(group, result)| summarise_group(exp, group, result)).collect();
    in_point_order(exp, summaries.into_iter().flatten())
}

/// Outcomes given with their point indices, in the experiment's point order.
pub fn in_point_order(
    exp: &Experiment,
    outcomes: impl IntoIterator<Item = (usize, PointOutcome)>,
) -> Vec<PointOutcome> {
    let mut ordered: Vec<Option<PointOutcome>> = vec![None; exp.points.len()];
    for (i, o) in outcomes {
        ordered[i] = Some(o);
    }
    ordered.into_iter().flatten().collect()
}

/// What fixes a group's per-trial results, whatever methods, budgets and extras it asks
/// for: every (trial, method, budget) draws its random numbers from (seed, stream, trial,
/// purpose) alone, so two groups with the same identity compute the same cells.
#[derive(PartialEq)]
struct Identity {
    trajectories: Scenario,
    seed: u64,
    stream: u64,
    trials: Range<u64>,
    storage: Storage,
}

/// Whether two methods compute the same thing (they may be labelled differently).
fn same_computation(a: &Method, b: &Method) -> bool {
    Method { label: String::new(), ..a.clone() } == Method { label: String::new(), ..b.clone() }
}

/// One group of one experiment of the invocation: (experiment index, group index).
pub type GroupId = (usize, usize);

/// Groups computed once for several experiments of one invocation.
///
/// The first group with a given identity (scenario up to J_max, seed, stream, trials) hosts
/// the later ones: it computes its spec widened by their methods, budgets, PEB and sum-rate,
/// keeps the result until its last guest has taken its part, and gives each its cells
/// ([`restrict`]): the cells a separate computation gives, bit for bit (asserted by the
/// tests). A guest whose host was resumed from a checkpoint (so never computed here)
/// computes itself.
#[derive(Default)]
pub struct Sharing {
    host: HashMap<GroupId, GroupId>,
    widened: HashMap<GroupId, PointSpec>,
    guests_left: HashMap<GroupId, usize>,
    cache: HashMap<GroupId, PointResult>,
}

impl Sharing {
    /// Plans the sharing for experiments given as (groups, seed, trial range, storage), in run
    /// order.
    pub fn plan(experiments: &[(&[Group], u64, Range<u64>, Storage)]) -> Sharing {
        let mut sharing = Sharing::default();
        let mut hosts: Vec<(Identity, GroupId)> = Vec::new();
        for (e, (groups, seed, trials, storage)) in experiments.iter().enumerate() {
            for (g, group) in groups.iter().enumerate() {
                let identity = Identity {
                    trajectories: trajectory_key(&group.spec.scenario),
                    seed: *seed,
                    stream: group.stream,
                    trials: trials.clone(),
                    storage: *storage,
                };
                let Some(&(_, host)) = hosts.iter().find(|(i, _)| *i == identity) else {
                    hosts.push((identity, (e, g)));
                    continue;
                };
                let spec = sharing.widened.entry(host).or_insert_with(|| {
                    let (he, hg) = host;
                    experiments[he].0[hg].spec.clone()
                });
                widen(spec, &group.spec);
                sharing.host.insert((e, g), host);
                *sharing.guests_left.entry(host).or_default() += 1;
            }
        }
        sharing
    }

    /// Groups that take their results from an earlier one.
    #[cfg(test)]
    fn guests(&self) -> usize {
        self.host.len()
    }

    /// The results of group `id`: its part of its host's results when the host has been
    /// computed, else computed by `compute` (with the widened spec when `id` hosts others).
    /// The flag tells whether the results were shared.
    pub fn results(
        &mut self,
        id: GroupId,
        group: &Group,
        compute: impl FnOnce(&PointSpec) -> Result<PointResult>,
    ) -> Result<(PointResult, bool)> {
        if let Some(&host) = self.host.get(&id) {
            if let (Some(full), Some(spec)) = (self.cache.get(&host), self.widened.get(&host)) {
                let mine = restrict(full, spec, &group.spec)?;
                let left = self.guests_left.entry(host).or_default();
                *left = left.saturating_sub(1);
                if *left == 0 {
                    self.cache.remove(&host);
                }
                return Ok((mine, true));
            }
            return Ok((compute(&group.spec)?, false));
        }
        let Some(spec) = self.widened.get(&id) else {
            return Ok((compute(&group.spec)?, false));
        };
        let full = compute(spec)?;
        let mine = restrict(&full, spec, &group.spec)?;
        self.cache.insert(id, full);
        Ok((mine, false))
    }
}

/// Adds `guest`'s methods, budgets and extras to `host`.
fn widen(host: &mut PointSpec, guest: &PointSpec) {
    for m in &guest.methods {
        if !host.methods.iter().any(|h| same_computation(h, m)) {
            host.methods.push(m.clone());
        }
    }
    for &j in &guest.j_values {
        if !host.j_values.contains(&j) {
            host.j_values.push(j);
        }
    }
    host.peb |= guest.peb;
    host.sum_rate |= guest.sum_rate;
}

/// The results `wanted` would have computed, taken from `full`, computed for `computed`
/// (which covers `wanted`: same trajectories, a superset of methods, budgets and extras).
pub fn restrict(full: &PointResult, computed: &PointSpec, wanted: &PointSpec) -> Result<PointResult> {
    let missing = || crate::err!(Kind::Internal, "internal error: shared results do not cover a group");
    let mut cells = Vec::with_capacity(wanted.j_values.len() * wanted.methods.len());
    for j in &wanted.j_values {
        let ji = full.j_values.iter().position(|h| h == j).ok_or_else(missing)?;
        for m in &wanted.methods {
            let mi = computed.methods.iter().position(|h| same_computation(h, m)).ok_or_else(missing)?;
            let mut cell = full.cell(ji, mi).clone();
            if !wanted.peb {
                cell.clear_peb();
            }
            cells.push(cell);
        }
    }
    Ok(PointResult {
        j_values: wanted.j_values.clone(),
        methods: wanted.methods.iter().map(|m| m.label.clone()).collect(),
        cells,
        sum_rate: if wanted.sum_rate { full.sum_rate.clone() } else { Vec::new() },
        sum_rate_stream: if wanted.sum_rate { full.sum_rate_stream.clone() } else { None },
        trials: full.trials.clone(),
        values_per_trial: full.values_per_trial,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn experiment(source: &str) -> Experiment {
        Experiment::parse(source, "test").unwrap()
    }

    fn direct(group: &Group, seed: u64, trials: Range<u64>) -> PointResult {
        compute(&group.spec, group.stream, trials, seed, Storage::Exact, &|_| {}).unwrap()
    }

    /// A host widened by a guest's methods, budgets and extras gives both the results of
    /// their own computations, bit for bit.
    #[test]
    fn shared_results_are_those_of_separate_computations() {
        let host = experiment(
            r#"
            [experiment]
            name = "host"
            peb = true
            [[method]]
            preset = "proposed"
            [[method]]
            preset = "benchmark1"
            [[sweep]]
            parameter = "frame.j_max"
            values = [1, 3]
            "#,
        );
        let guest = experiment(
            r#"
            [experiment]
            name = "guest"
            sum_rate = true
            [scenario]
            frame.feedback_ms = 0.0
            [[method]]
            preset = "proposed"
            rbs_per_ap = 2
            [[method]]
            preset = "proposed"
            label = "renamed"
            [[sweep]]
            parameter = "frame.feedback_ms"
            values = [0.0, 3.0]
            "#,
        );
        let (hg, gg) = (groups(&host), groups(&guest));
        assert_eq!((hg.len(), gg.len()), (1, 1));
        let trials = 40..110;
        let exact = Storage::Exact;
        let mut sharing = Sharing::plan(&[(&hg, 7, trials.clone(), exact), (&gg, 7, trials.clone(), exact)]);
        assert_eq!(sharing.guests(), 1);
        let widened = |spec: &PointSpec| {
            assert_eq!(spec.methods.len(), 3, "proposed, benchmark 1, proposed with 2 RBs");
            assert!(spec.peb && spec.sum_rate);
            compute(spec, 0, trials.clone(), 7, exact, &|_| {})
        };
        let (h, shared) = sharing.results((0, 0), &hg[0], widened).unwrap();
        assert!(!shared);
        assert_eq!(h, direct(&hg[0], 7, trials.clone()));
        let (g, shared) = sharing.results((1, 0), &gg[0], |_| panic!("the guest is served")).unwrap();
        assert!(shared);
        assert_eq!(g, direct(&gg[0], 7, trials.clone()));
        assert_eq!(g.methods, ["Proposed (rho = 2K)", "renamed"]);
        assert!(g.cells.iter().all(|c| c.peb.is_empty()) && g.sum_rate.len() == 70);

        // streaming statistics: the guest's summaries are those of its own computation
        let streaming = Storage::Streaming { relative_accuracy: 1e-3 };
        let mut sharing =
            Sharing::plan(&[(&hg, 7, trials.clone(), streaming), (&gg, 7, trials.clone(), streaming)]);
        let widened = |spec: &PointSpec| compute(spec, 0, trials.clone(), 7, streaming, &|_| {});
        sharing.results((0, 0), &hg[0], widened).unwrap();
        let (g, shared) = sharing.results((1, 0), &gg[0], |_| panic!("the guest is served")).unwrap();
        let alone = compute(&gg[0].spec, 0, trials.clone(), 7, streaming, &|_| {}).unwrap();
        assert!(shared && g.check_consistent().is_ok());
        let summaries =
            |r: &PointResult| format!("{:?} {:?}", r.summaries(&gg[0].spec), r.sum_rate_summary());
        assert_eq!(summaries(&g), summaries(&alone));
        assert!(g.cells.iter().all(|c| c.stream.as_ref().is_some_and(|s| s.peb.count() == 0)));
    }

    #[test]
    fn other_seeds_or_trials_are_not_shared() {
        let e = experiment("[experiment]\nname = \"a\"\n[[method]]\npreset = \"proposed\"\n");
        let g = groups(&e);
        let (e, s) = (Storage::Exact, Storage::Streaming { relative_accuracy: 1e-3 });
        assert_eq!(Sharing::plan(&[(&g, 1, 0..10, e), (&g, 2, 0..10, e)]).guests(), 0);
        assert_eq!(Sharing::plan(&[(&g, 1, 0..10, e), (&g, 1, 0..20, e)]).guests(), 0);
        assert_eq!(Sharing::plan(&[(&g, 1, 0..10, e), (&g, 1, 0..10, s)]).guests(), 0);
        assert_eq!(Sharing::plan(&[(&g, 1, 0..10, e), (&g, 1, 0..10, e)]).guests(), 1);
    }
}
