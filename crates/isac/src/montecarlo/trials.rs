//! The runner of single localizations (the paper's trials): each method of a point run in a
//! batch of trials at every budget, the sessions of the batch advancing together one sensing
//! occasion at a time so that their P2 problems are solved in one lock-step batch, each trial's
//! results exactly those of the trial run on its own.

use super::context::PointContext;
use super::counts::TrialRun;
use super::result::PointResult;
use super::seeding::{Purpose, TrialRng};
use crate::deployment::Deployment;
use crate::edge_server::{EdgeServer, Method, Session};
use crate::error::Result;
use crate::information::error_bound;
use crate::sensing::SimulatedWorld;

/// The trials of a point that localizes once per trial.
pub(super) struct TrialRunner<'r, 'a> {
    /// What the point's trials share.
    pub point: &'r PointContext<'a>,
}

impl TrialRunner<'_, '_> {
    /// One method's run in trial `trial` with budget `j_max`, exactly as the Monte Carlo trial
    /// runs it; with `record`, every iteration is kept.
    pub fn run_method(
        &self,
        trial: u64,
        deployment: &Deployment,
        method: &Method,
        j_max: u32,
        record: bool,
    ) -> Result<TrialRun> {
        let p = self.point;
        let mut world = SimulatedWorld::new(deployment, &p.sensor, p.key(trial, Purpose::World));
        let outcome = p.server(deployment).run(
            method,
            j_max,
            &mut world,
            &mut p.key(trial, Purpose::Server),
            record,
        )?;
        Ok(TrialRun::new(outcome, &world.events, &deployment.links))
    }

    /// The trials `trials`: every method's runs in all of them first (batched), then each
    /// trial's results in trial order, with the first error that the trials run one by one
    /// (method by method, budget by budget) would have met.
    pub fn run_batch(&self, trials: &[u64], out: &mut PointResult) -> Result<()> {
        let p = self.point;
        let deployments: Vec<Deployment> = trials.iter().map(|&t| p.deployment(t)).collect::<Result<_>>()?;
        let mut runs: Vec<Vec<Result<Vec<TrialRun>>>> =
            p.spec.methods.iter().map(|method| self.budget_runs(trials, &deployments, method)).collect();
        for (ti, (&trial, deployment)) in trials.iter().zip(&deployments).enumerate() {
            let per_method = runs
                .iter_mut()
                .map(|of_method| std::mem::replace(&mut of_method[ti], Ok(Vec::new())))
                .collect::<Result<Vec<_>>>()?;
            self.record_trial(trial, deployment, per_method, out)?;
        }
        Ok(())
    }

    /// Appends one trial's results: `per_method[m][j]` is method m's run at budget index j;
    /// the PEB and the sum-rate are computed here when the spec asks for them.
    pub fn record_trial(
        &self,
        trial: u64,
        deployment: &Deployment,
        per_method: Vec<Vec<TrialRun>>,
        out: &mut PointResult,
    ) -> Result<()> {
        let p = self.point;
        let n_methods = p.spec.methods.len();
        for ((mi, method), per_budget) in p.spec.methods.iter().enumerate().zip(per_method) {
            for ((ji, &j), run) in p.budgets.iter().enumerate().zip(per_budget) {
                let peb = p.spec.peb.then(|| self.peb(deployment, &run, method, j));
                let error = run.outcome.estimate.distance(deployment.target);
                out.cells[ji * n_methods + mi].push(trial, &run.outcome, &run.counts(), error, peb)?;
            }
        }
        p.record_sum_rate(trial, deployment, out)
    }

    /// `method`'s run at every budget in each of the trials `trials`: truncations of the run
    /// with the largest budget where that is exact ([`Method::truncation_exact`]), else one
    /// run per budget (a trial's error, if any, that of its first failing budget in the
    /// point's order).
    fn budget_runs(
        &self,
        trials: &[u64],
        deployments: &[Deployment],
        method: &Method,
    ) -> Vec<Result<Vec<TrialRun>>> {
        let p = self.point;
        if method.truncation_exact() {
            return self
                .run_methods(trials, deployments, method, p.top_budget())
                .into_iter()
                .map(|r| r.map(|long| self.truncations(&long)))
                .collect();
        }
        let mut per_trial: Vec<Vec<Result<TrialRun>>> = trials.iter().map(|_| Vec::new()).collect();
        for &j in &p.budgets {
            for (runs, run) in per_trial.iter_mut().zip(self.run_methods(trials, deployments, method, j)) {
                runs.push(run);
            }
        }
        per_trial.into_iter().map(|runs| runs.into_iter().collect()).collect()
    }

    /// The run at every budget of the point, from the run `long` with the largest budget
    /// (where truncating is exact, [`Method::truncation_exact`]).
    pub fn truncations(&self, long: &TrialRun) -> Vec<TrialRun> {
        let p = self.point;
        let j_top = p.top_budget();
        p.budgets.iter().map(|&j| if j == j_top { long.clone() } else { long.truncated(j) }).collect()
    }

    /// `method`'s run with budget `j_max` in each of the trials `trials` (deployments
    /// `deployments`), each exactly as [`TrialRunner::run_method`] runs it: the sessions
    /// advance together, one sensing occasion at a time, and their P2 problems are solved in
    /// one batch.
    fn run_methods(
        &self,
        trials: &[u64],
        deployments: &[Deployment],
        method: &Method,
        j_max: u32,
    ) -> Vec<Result<TrialRun>> {
        let p = self.point;
        let servers: Vec<EdgeServer> = deployments.iter().map(|d| p.server(d)).collect();
        let mut worlds: Vec<SimulatedWorld<'_, TrialRng>> = trials
            .iter()
            .zip(deployments)
            .map(|(&t, deployment)| SimulatedWorld::new(deployment, &p.sensor, p.key(t, Purpose::World)))
            .collect();
        let mut rngs: Vec<TrialRng> = trials.iter().map(|&t| p.key(t, Purpose::Server)).collect();
        let mut sessions: Vec<Result<Session>> = servers
            .iter()
            .zip(&mut rngs)
            .map(|(server, rng)| server.session(method, j_max, rng, false))
            .collect();
        loop {
            let mut owners = Vec::with_capacity(sessions.len());
            let mut problems = Vec::with_capacity(sessions.len());
            let mut failed = Vec::new();
            for (i, (session, world)) in sessions.iter_mut().zip(&mut worlds).enumerate() {
                let Ok(session) = session else { continue };
                match session.observe(world) {
                    Ok(Some(problem)) => {
                        owners.push(i);
                        problems.push(problem);
                    }
                    Ok(None) => {}
                    Err(e) => failed.push((i, e)),
                }
            }
            if problems.is_empty() && failed.is_empty() {
                break;
            }
            let estimates = p.model.estimator.estimate_batch(&problems);
            drop(problems);
            for (i, e) in failed {
                sessions[i] = Err(e);
            }
            for (i, estimate) in owners.into_iter().zip(estimates) {
                // (an owner's session is one that returned a problem, so it is `Ok`)
                if let Ok(session) = &mut sessions[i]
                    && let Err(e) = estimate.and_then(|e| session.conclude(e, &mut rngs[i]))
                {
                    sessions[i] = Err(e);
                }
            }
        }
        sessions
            .into_iter()
            .zip(&worlds)
            .map(|(session, world)| {
                session.map(|s| TrialRun::new(s.finish(), &world.events, &world.deployment.links))
            })
            .collect()
    }

    /// PEB of the last subset the run sensed, at the true target, with its samples: the
    /// noise-only bound of the point's ranging ([`crate::information::NoiseOnly`]); 0 when
    /// the subset's geometry is singular or an AP sits on the target.
    fn peb(&self, d: &Deployment, run: &TrialRun, method: &Method, j: u32) -> f64 {
        let Some(last) = run.outcome.steps.last() else { return 0.0 };
        if last.subset.iter().any(|&n| d.target.distance(d.aps[n]) < 1e-9) {
            return 0.0;
        }
        let fim =
            self.point.bound.occasion(&d.aps, &d.axes, &last.subset, d.target, method.rbs_per_occasion(j));
        error_bound(&fim).unwrap_or(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::montecarlo::{PointRunner, PointSpec};
    use crate::params::{
        BiasCorrection, FadingKind, PilotKind, Ranging, ReportFusion, StartKind, ToaEstimatorKind,
        WeightsKind,
    };
    use crate::scenario::Scenario;

    /// One trial run on its own, method by method and budget by budget, with
    /// [`EdgeServer::run`] and one P2 solve at a time: the definition that
    /// [`crate::montecarlo::PointRunner::run_trials`] must reproduce.
    fn run_trial_alone(point: &PointContext, trial: u64, out: &mut PointResult) -> Result<()> {
        let r = TrialRunner { point };
        let deployment = point.deployment(trial)?;
        let mut per_method = Vec::new();
        for method in &point.spec.methods {
            let run = |j| r.run_method(trial, &deployment, method, j, false);
            per_method.push(if method.truncation_exact() {
                r.truncations(&run(point.top_budget())?)
            } else {
                point.budgets.iter().map(|&j| run(j)).collect::<Result<_>>()?
            });
        }
        r.record_trial(trial, &deployment, per_method, out)
    }

    #[test]
    fn batched_trials_are_the_trials_run_one_by_one() {
        let mut rayleigh = Scenario::default();
        rayleigh.channel.fading = FadingKind::Rayleigh;
        rayleigh.channel.antennas = 2;
        rayleigh.selection.k = 4;
        let mut single_start = Scenario::default();
        single_start.estimator.start = StartKind::Centroid;
        // beyond the paper: ToA and hybrid ranging, fusion of every report, fading-aware
        // weights, bias correction, multipath (the world's outlier counts included)
        let mut toa = Scenario::default();
        toa.channel.fading = FadingKind::Rayleigh;
        toa.sensing.ranging = Ranging::Toa;
        toa.sensing.pilots = PilotKind::Comb;
        toa.estimator.fuse = ReportFusion::All;
        let mut hybrid = toa.clone();
        hybrid.sensing.ranging = Ranging::Hybrid;
        hybrid.estimator.weights = WeightsKind::FadingAware;
        hybrid.sensing.bias_correction = BiasCorrection::FadingMean;
        hybrid.estimator.fuse = ReportFusion::Latest;
        let mut tdl = toa.clone();
        tdl.channel.fading = FadingKind::Tdl;
        tdl.sensing.toa_estimator = ToaEstimatorKind::FirstPath;
        for (scenario, j_values) in [
            (Scenario::default(), vec![1, 2, 4]),
            (rayleigh, vec![3, 1]),
            (single_start, vec![2]),
            (toa, vec![1, 3]),
            (hybrid, vec![2, 4]),
            (tdl, vec![3]),
        ] {
            let spec =
                PointSpec { scenario, methods: Method::paper_fig3(), j_values, sum_rate: true, peb: true };
            let runner = PointRunner::new(&spec, 11, 3).unwrap();
            // more than two batches, the last one partial, and a range that does not start at 0
            for range in [0..150, 37..101] {
                let batched = runner.run_trials(range.clone()).unwrap();
                let mut alone = runner.empty_result(range.clone()).unwrap();
                for t in range {
                    run_trial_alone(runner.context(), t, &mut alone).unwrap();
                }
                assert_eq!(batched, alone);
                assert!(batched.cells.iter().all(|c| !c.errors.is_empty()));
            }
        }
    }
}
