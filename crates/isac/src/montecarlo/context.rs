//! What the trials of a point share: the validated spec, the sensor, the edge server's
//! model, the noise-only bound, the seeds and the storage; the trials' random streams and
//! deployments. The runners of single localizations ([`super::trials`]) and of tracks
//! ([`super::track`]) work on it.

use super::result::PointResult;
use super::seeding::{self, Purpose, trial_rng};
use super::spec::{PointSpec, Storage};
use super::stats::Stream;
use crate::deployment::{Deployment, drop_users};
use crate::edge_server::{EdgeServer, ServerModel};
use crate::error::Result;
use crate::floor_plan::FloorPlan;
use crate::frame::downlink_sum_rate;
use crate::information::NoiseOnly;
use crate::scenario::Scenario;
use crate::sensing::Sensor;
use crate::tracking::tracker::TrackerModel;
use std::ops::Range;
use std::sync::Arc;

/// Everything shared by the trials of a point: validated once, then used by every trial.
pub struct PointContext<'a> {
    pub(super) spec: &'a PointSpec,
    pub(super) budgets: Vec<u32>,
    labels: Vec<String>,
    pub(super) sensor: Sensor,
    /// The edge server's parts, from the scenario.
    pub(super) model: ServerModel,
    /// The noise-only information behind the PEB and the posterior CRB.
    pub(super) bound: NoiseOnly,
    seed: u64,
    stream: u64,
    storage: Storage,
    /// The tracker of a track's epochs (its gates computed once per point; `None` for the
    /// paper's single localization, which has no epochs to track).
    pub(super) tracker: Option<TrackerModel>,
    /// The floor plan of `channel.hall_layout = "plan"`, built once for every trial.
    plan: Option<Arc<FloorPlan>>,
}

impl<'a> PointContext<'a> {
    /// Validates `spec` and prepares its trials under `seed` and point stream `stream`.
    pub(super) fn new(spec: &'a PointSpec, seed: u64, stream: u64) -> Result<Self> {
        spec.validate()?;
        let s = &spec.scenario;
        Ok(PointContext {
            spec,
            budgets: spec.budgets()?,
            labels: spec.methods.iter().map(|m| m.label.clone()).collect(),
            sensor: Sensor::new(s),
            model: ServerModel::new(s)?,
            bound: NoiseOnly::new(s),
            seed,
            stream,
            storage: Storage::Exact,
            tracker: s.is_track().then(|| TrackerModel::new(&s.estimator, s.deployment.area())),
            plan: s.floor_plan()?.map(Arc::new),
        })
    }

    /// The results kept as `storage` says (every value by default).
    pub(super) fn with_storage(mut self, storage: Storage) -> Result<Self> {
        storage.check()?;
        self.storage = storage;
        Ok(self)
    }

    /// No results yet, for the trials `range` (none of them run).
    pub(super) fn empty_result(&self, range: Range<u64>) -> Result<PointResult> {
        let per =
            if self.spec.scenario.is_track() { u64::from(self.spec.scenario.track.scored()) } else { 1 };
        let mut r = PointResult::empty(self.budgets.clone(), self.labels.clone(), range, self.storage, per)?;
        if let (Storage::Streaming { relative_accuracy }, true) = (self.storage, self.spec.sum_rate) {
            r.sum_rate_stream = Stream::new(relative_accuracy);
        }
        Ok(r)
    }

    /// The random stream of trial `trial` for `purpose`.
    pub(super) fn key(&self, trial: u64, purpose: Purpose) -> seeding::TrialRng {
        trial_rng(self.seed, self.stream, trial, purpose)
    }

    /// The deployment of trial `trial`.
    pub(super) fn deployment(&self, trial: u64) -> Result<Deployment> {
        trial_deployment_in(&self.spec.scenario, self.plan.as_ref(), self.seed, self.stream, trial)
    }

    /// The edge server over `deployment`'s APs, given the hall's floor plan when a map-aware
    /// option asks for it (docs/hall.md: the boxes, never the target).
    pub(super) fn server<'s>(&'s self, deployment: &'s Deployment) -> EdgeServer<'s> {
        let s = &self.spec.scenario;
        let mut server = self.model.server(&deployment.aps, &deployment.axes);
        if let (Some(plan), true) = (&deployment.hall, s.uses_floor_plan()) {
            server = server.with_floor_plan(plan);
        }
        // the bound of selection.first = "truth": S^(0) chosen at the true position
        if s.selection.first == crate::params::FirstSubset::Truth {
            server = server.with_oracle_start(deployment.target);
        }
        server
    }

    /// The DL sum-rate of trial `trial` (eqs. 6-7), when the spec asks for it: users dropped
    /// around the deployment's APs from the trial's own stream.
    pub(super) fn record_sum_rate(
        &self,
        trial: u64,
        deployment: &Deployment,
        out: &mut PointResult,
    ) -> Result<()> {
        if self.spec.sum_rate {
            let s = &self.spec.scenario;
            let users = drop_users(&deployment.aps, &s.deployment, &mut self.key(trial, Purpose::Users));
            let rate = downlink_sum_rate(&deployment.aps, &users, &s.radio);
            match &mut out.sum_rate_stream {
                Some(stream) => stream.push(trial, rate)?,
                None => out.sum_rate.push(rate),
            }
        }
        Ok(())
    }

    /// The largest budget of the point.
    pub(super) fn top_budget(&self) -> u32 {
        self.budgets.iter().copied().max().unwrap_or(1)
    }
}

/// The deployment of trial `trial` of point stream `stream` under `seed`, as every trial of the
/// engine draws it: the positions from the trial's deployment stream and, when the scenario
/// measures angles, the arrays' axes from a stream of their own (so positions do not change).
/// In a hall with machines (docs/hall.md) the machines come first (a drawn hall from a stream
/// of its own; a plan the same in every trial), then the APs and the target on free floor.
/// Errors: a hall with no free floor left.
pub fn trial_deployment(scenario: &Scenario, seed: u64, stream: u64, trial: u64) -> Result<Deployment> {
    let plan = scenario.floor_plan()?.map(Arc::new);
    trial_deployment_in(scenario, plan.as_ref(), seed, stream, trial)
}

/// [`trial_deployment`] with the floor plan of `channel.hall_layout = "plan"` built once
/// (`plan`, shared by the trials of a point).
pub fn trial_deployment_in(
    scenario: &Scenario,
    plan: Option<&Arc<FloorPlan>>,
    seed: u64,
    stream: u64,
    trial: u64,
) -> Result<Deployment> {
    let params = &scenario.deployment;
    let rng = &mut trial_rng(seed, stream, trial, Purpose::Deployment);
    let hall = scenario.hall();
    let drawn = scenario.machine_model().map(|m| -> Result<Arc<FloorPlan>> {
        let machines = m.draw(&mut trial_rng(seed, stream, trial, Purpose::Hall));
        Ok(Arc::new(FloorPlan::new(m.area, scenario.channel.hall_height_m, machines, "channel.hall_layout")?))
    });
    let plan = match drawn {
        Some(p) => Some(p?),
        None => plan.cloned(),
    };
    let mut d = match (plan, &hall) {
        (Some(plan), Some(h)) => {
            let parameter = match scenario.channel.hall_layout {
                crate::params::HallLayout::Plan => "channel.machines",
                _ => "channel.clutter_density",
            };
            Deployment::random_in_hall(params, plan, (h.ap_height_m, h.target_height_m), parameter, rng)?
        }
        _ => Deployment::random(params, rng),
    };
    if scenario.sensing.ranging.uses_aoa() {
        d.orient(params, &mut trial_rng(seed, stream, trial, Purpose::Arrays));
    }
    if let Some(hall) = hall {
        d.draw_links(&hall, &mut trial_rng(seed, stream, trial, Purpose::Links));
    }
    Ok(d)
}
