//! Tracks in the Monte Carlo engine (docs/tracking.md): a trial whose scenario is a track
//! ([`crate::scenario::Scenario::is_track`]) runs `track.epochs` epochs of Algorithm 1 against a moving
//! target, the edge server's tracker carrying each epoch into the next.
//!
//! Epoch e starts at t = e·T_e; its occasion j is sensed at t_{e,j} = e·T_e + j·(T_s + T_L)
//! with the target where its motion has taken it by then (each report sees the position at
//! its own time). The epoch's estimate is the tracker's at the time of its last occasion and
//! is judged against the truth at that time. The world's streams (fading and noise, the edge
//! server's random subsets) run on across the epochs of a trial; the motion has a stream of its
//! own ([`Purpose::Motion`]). Each judged epoch (after `track.burn_in`) is one value of every
//! per-trial column, indexed trial·(E − B) + (e − B).
//!
//! With `peb` requested, the per-epoch bound is the posterior Cramér-Rao bound of the filter's
//! model: J ← (Q + F J⁻¹ Fᵀ)⁻¹ + J_n over the occasions in time order, J_n the noise-only
//! information of occasion n's subset at the true position (the PEB's), J starting at the
//! first occasion's information and the tracker's velocity prior, q = `estimator.tracker_accel_psd`.

use super::context::PointContext;
use super::counts::{Counts, WorldCounts};
use super::result::PointResult;
use super::seeding::Purpose;
use crate::deployment::Deployment;
use crate::edge_server::Method;
use crate::error::{Error, Result};
use crate::geometry::Point;
use crate::sensing::SimulatedWorld;
use crate::tracking::filter::{Mat4, information_start, inverse, pcrb_step_information, position_bound};
use crate::tracking::motion::{Motion, Trajectory};
use crate::tracking::session::{EpochEstimate, TrackSession};
use crate::tracking::tracker::TrackerModel;

/// One epoch of a track as the engine ran it: what the edge server concluded, and what only the
/// world knows about it.
#[derive(Debug, Clone, PartialEq)]
pub struct EpochOutcome {
    /// The edge server's epoch: its time, estimate, covariance, run of Algorithm 1, the
    /// filter's state and the tracker's events.
    pub server: EpochEstimate,
    /// The world's counts of the epoch's occasions.
    pub world: WorldCounts,
    /// Where the target was at the epoch's time, m.
    pub truth: Point,
    /// Its velocity then, m/s.
    pub truth_velocity: (f64, f64),
    /// ‖estimate − truth‖, m.
    pub error_m: f64,
    /// The posterior Cramér-Rao bound at the epoch's end, m (with `peb` requested and a
    /// regular information).
    pub pcrb_m: Option<f64>,
    /// The normalised estimation error squared of the filter's state against the truth.
    pub nees: Option<f64>,
}

/// The tracks of a point whose scenario is a track.
pub(super) struct TrackRunner<'r, 'a> {
    /// What the point's trials share.
    point: &'r PointContext<'a>,
    /// The tracker of the point (built here for a static point run as a track, e.g. to compare
    /// its first epoch).
    model: TrackerModel,
}

impl<'r, 'a> TrackRunner<'r, 'a> {
    /// The tracks of `point`.
    pub fn new(point: &'r PointContext<'a>) -> Self {
        let s = &point.spec.scenario;
        let model = point.tracker.unwrap_or_else(|| TrackerModel::new(&s.estimator, s.deployment.area()));
        TrackRunner { point, model }
    }

    /// One track of `method` with `j_max` occasions per epoch in trial `trial`; with `record`,
    /// every iteration's plan, reports and estimate are kept in the epochs' runs.
    pub fn run(
        &self,
        trial: u64,
        deployment: &Deployment,
        method: &Method,
        j_max: u32,
        record: bool,
    ) -> Result<Vec<EpochOutcome>> {
        let p = self.point;
        let s = &p.spec.scenario;
        let (epoch_s, occasion_s) = (s.epoch_s(), s.occasion_s());
        let mut world = SimulatedWorld::new(deployment, &p.sensor, p.key(trial, Purpose::World));
        let mut rng = p.key(trial, Purpose::Server);
        let mut motion_rng = p.key(trial, Purpose::Motion);
        let area = &s.deployment;
        let mut truth = Trajectory::new(
            Motion::from_params(&s.target),
            deployment.target,
            area.area_width_m,
            area.area_height_m,
            &mut motion_rng,
        )?;
        // in a hall with machines the target drives around them (docs/hall.md)
        if let Some(plan) = &deployment.hall {
            truth = truth.avoiding(plan.clone(), deployment.heights_m.1);
        }
        let model = self.model;
        let mut track = TrackSession::new(p.server(deployment), method, j_max, model, occasion_s);
        let rbs = method.rbs_per_occasion(j_max);
        let (q, velocity_var) = (model.accel_psd, model.speed_sd_mps.powi(2));
        let mut now = 0.0;
        let mut bound: Option<(Mat4, f64)> = None;
        let mut epochs = Vec::with_capacity(s.track.epochs as usize);
        for e in 0..s.track.epochs {
            track.begin_epoch(f64::from(e) * epoch_s, &mut rng, record)?;
            world.events.clear();
            while track.plan().is_some() {
                let t = track.occasion_time();
                truth.advance(t - now, &mut motion_rng);
                now = t;
                world.move_target(truth.state.position);
                world.set_velocity(truth.state.velocity);
                if !track.sense(&mut world, t, &mut rng)? {
                    break;
                }
                if p.spec.peb
                    && let Some(step) = track.session().and_then(|s| s.outcome().steps.last())
                {
                    let info = p.bound.occasion(
                        &deployment.aps,
                        &deployment.axes,
                        &step.subset,
                        truth.state.position,
                        rbs,
                    );
                    bound = posterior_step(bound, &info, t, q, velocity_var);
                }
            }
            let server = track.end_epoch()?;
            let world_counts = WorldCounts::of_run(&server.run, &world.events, &deployment.links);
            epochs.push(EpochOutcome {
                error_m: server.estimate.distance(truth.state.position),
                world: WorldCounts::total(&world_counts),
                server,
                truth: truth.state.position,
                truth_velocity: truth.state.velocity,
                pcrb_m: bound.as_ref().and_then(|(j, _)| position_bound(j)),
                nees: track.tracker().filter().and_then(|f| f.nees(&truth.state)),
            });
        }
        Ok(epochs)
    }

    /// Runs trial `trial`'s tracks (every method, every budget) and appends their judged
    /// epochs to `out`.
    pub fn record_trial(&self, trial: u64, out: &mut PointResult) -> Result<()> {
        let p = self.point;
        let deployment = p.deployment(trial)?;
        let track = &p.spec.scenario.track;
        let per = u64::from(track.scored());
        let n_methods = p.spec.methods.len();
        for (ji, &j) in p.budgets.iter().enumerate() {
            for (mi, method) in p.spec.methods.iter().enumerate() {
                let epochs = self.run(trial, &deployment, method, j, false)?;
                let cell = &mut out.cells[ji * n_methods + mi];
                for (i, epoch) in epochs.iter().skip(track.burn_in as usize).enumerate() {
                    let index = trial
                        .checked_mul(per)
                        .and_then(|v| v.checked_add(i as u64))
                        .ok_or_else(|| Error::invalid("trials", trial, "too many track epochs to index"))?;
                    let lost = u32::from(epoch.error_m > track.loss_threshold_m);
                    let counts = Counts {
                        server: epoch.server.run.diagnostics,
                        tracker: epoch.server.events,
                        world: WorldCounts { lost_epochs: lost, ..epoch.world },
                    };
                    let peb = p.spec.peb.then(|| epoch.pcrb_m.unwrap_or(0.0));
                    cell.push(index, &epoch.server.run, &counts, epoch.error_m, peb)?;
                }
            }
        }
        p.record_sum_rate(trial, &deployment, out)
    }
}

/// The posterior CRB's information after an occasion at `t` (s) whose information at the
/// truth is `info`: J ← (Q + F J⁻¹ Fᵀ)⁻¹ + J_n from the last one's `(J, time)`, or at the
/// first (or after a singular step) the occasion's information with the tracker's velocity
/// prior (`velocity_var`, m²/s²); q the filter's acceleration PSD.
fn posterior_step(
    last: Option<(Mat4, f64)>,
    info: &crate::geometry::Sym2,
    t: f64,
    q: f64,
    velocity_var: f64,
) -> Option<(Mat4, f64)> {
    let next = last.and_then(|(j, at)| pcrb_step_information(&j, t - at, q, info));
    let next = next.or_else(|| {
        let j0 = information_start(info, velocity_var);
        inverse(&j0).is_some().then_some(j0)
    });
    next.map(|j| (j, t))
}
