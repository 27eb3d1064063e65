//! The runner of a point ([`PointRunner`]): its trials, one batch at a time, each dispatched
//! to the runner of its kind (single localizations or tracks), and one trial or track run on
//! its own for a picture.

use super::BATCH_TRIALS;
use super::context::PointContext;
use super::counts::TrialRun;
use super::result::PointResult;
use super::spec::{PointSpec, Storage};
use super::track::{EpochOutcome, TrackRunner};
use super::trials::TrialRunner;
use crate::deployment::Deployment;
use crate::edge_server::{Method, Outcome};
use crate::error::{Error, Result};
use std::ops::Range;

/// The trials of a point: validated once, then run batch by batch on any thread.
pub struct PointRunner<'a> {
    point: PointContext<'a>,
}

impl<'a> PointRunner<'a> {
    /// Validates `spec` and prepares its trials under `seed` and point stream `stream`.
    pub fn new(spec: &'a PointSpec, seed: u64, stream: u64) -> Result<Self> {
        Ok(PointRunner { point: PointContext::new(spec, seed, stream)? })
    }

    /// The runner keeping its results as `storage` says (every value by default).
    pub fn with_storage(self, storage: Storage) -> Result<Self> {
        Ok(PointRunner { point: self.point.with_storage(storage)? })
    }

    /// No results yet, for the trials `range` (none of them run).
    pub(super) fn empty_result(&self, range: Range<u64>) -> Result<PointResult> {
        self.point.empty_result(range)
    }

    /// Runs the trials `range` on the calling thread, [`BATCH_TRIALS`] at a time, with the
    /// results of each trial exactly those of the trial run on its own, kept in trial order.
    pub fn run_trials(&self, range: Range<u64>) -> Result<PointResult> {
        let p = &self.point;
        let mut part = p.empty_result(range.clone())?;
        let trials: Vec<u64> = range.collect();
        for batch in trials.chunks(BATCH_TRIALS) {
            if p.spec.scenario.is_track() {
                let tracks = TrackRunner::new(p);
                batch.iter().try_for_each(|&t| tracks.record_trial(t, &mut part))?;
            } else {
                TrialRunner { point: p }.run_batch(batch, &mut part)?;
            }
        }
        Ok(part)
    }

    /// The deployment of trial `trial` and the recorded run of method `method` (an index into
    /// the spec's methods) with the largest budget: the trial as the Monte Carlo engine saw it.
    pub fn trace(&self, trial: u64, method: usize) -> Result<(Deployment, Outcome)> {
        let p = &self.point;
        let m = self.method(method)?;
        let deployment = p.deployment(trial)?;
        let run: TrialRun =
            TrialRunner { point: p }.run_method(trial, &deployment, m, p.top_budget(), true)?;
        Ok((deployment, run.outcome))
    }

    /// One track of `method` with `j_max` occasions per epoch in trial `trial` (its
    /// deployment `deployment`); with `record`, every iteration's plan, reports and estimate
    /// are kept in the epochs' runs.
    pub fn run_track(
        &self,
        trial: u64,
        deployment: &Deployment,
        method: &Method,
        j_max: u32,
        record: bool,
    ) -> Result<Vec<EpochOutcome>> {
        TrackRunner::new(&self.point).run(trial, deployment, method, j_max, record)
    }

    /// The spec's method of index `method`.
    fn method(&self, method: usize) -> Result<&Method> {
        let methods = &self.point.spec.methods;
        methods
            .get(method)
            .ok_or_else(|| Error::invalid("method", method, format!("must be < {}", methods.len())))
    }

    /// What the point's trials share.
    #[cfg(test)]
    pub(super) fn context(&self) -> &PointContext<'a> {
        &self.point
    }
}
