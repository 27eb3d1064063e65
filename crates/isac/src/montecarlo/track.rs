//! Tracks in the Monte Carlo engine (docs/tracking.md): a trial whose scenario is a track
//! ([`Scenario::is_track`]) runs `track.epochs` epochs of Algorithm 1 against a moving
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

use super::*;
use crate::tracking::filter::{Mat4, information_start, inverse, pcrb_step_information, position_bound};
use crate::tracking::motion::{Motion, Trajectory};
use crate::tracking::session::{EpochEstimate, TrackSession};
use crate::tracking::tracker::TrackerModel;

/// One epoch of a track as the engine ran it: what the edge server concluded, and what only the
/// world knows about it.
#[derive(Debug, Clone, PartialEq)]
pub struct EpochOutcome {
    /// The edge server's epoch: its time, estimate, covariance, run of Algorithm 1 (with the
    /// world's counts of its occasions added) and the filter's state.
    pub server: EpochEstimate,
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

impl PointRunner<'_> {
    /// One track of `method` with `j_max` occasions per epoch in trial `trial`; with `record`,
    /// every iteration's plan, reports and estimate are kept in the epochs' runs.
    pub fn run_track(
        &self,
        trial: u64,
        deployment: &Deployment,
        method: &Method,
        j_max: u32,
        record: bool,
    ) -> Result<Vec<EpochOutcome>> {
        let s = &self.spec.scenario;
        let (epoch_s, occasion_s) = (s.epoch_s(), s.occasion_s());
        let mut world = SimulatedWorld::new(deployment, &self.sensor, self.key(trial, Purpose::World));
        let mut rng = self.key(trial, Purpose::Server);
        let mut motion_rng = self.key(trial, Purpose::Motion);
        let area = &s.deployment;
        let mut truth = Trajectory::new(
            Motion::from_params(&s.target),
            deployment.target,
            area.area_width_m,
            area.area_height_m,
            &mut motion_rng,
        )?;
        // (a static point run as a track, e.g. to compare its first epoch, builds its tracker here)
        let model = self.tracker.unwrap_or_else(|| TrackerModel::new(&s.estimator, s.deployment.area()));
        let mut track = TrackSession::new(self.server(deployment), method, j_max, model, occasion_s);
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
                if self.spec.peb
                    && let Some(step) = track.session().and_then(|s| s.outcome().steps.last())
                {
                    let info = self.occasion_information(deployment, &step.subset, truth.state.position, rbs);
                    let next = bound.and_then(|(j, at)| pcrb_step_information(&j, t - at, q, &info));
                    let next = next.or_else(|| {
                        let j0 = information_start(&info, velocity_var);
                        inverse(&j0).is_some().then_some(j0)
                    });
                    bound = next.map(|j| (j, t));
                }
            }
            let mut server = track.end_epoch()?;
            let run = &mut server.run;
            add_world_events(run, &world.events, &deployment.links);
            run.diagnostics.gated += server.events.gated;
            run.diagnostics.tracker_resets += server.events.resets;
            epochs.push(EpochOutcome {
                error_m: server.estimate.distance(truth.state.position),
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
    pub(super) fn record_track_trial(&self, trial: u64, out: &mut PointResult) -> Result<()> {
        let deployment = self.deployment(trial);
        let track = &self.spec.scenario.track;
        let per = u64::from(track.scored());
        let n_methods = self.spec.methods.len();
        for (ji, &j) in self.budgets.iter().enumerate() {
            for (mi, method) in self.spec.methods.iter().enumerate() {
                let epochs = self.run_track(trial, &deployment, method, j, false)?;
                let cell = &mut out.cells[ji * n_methods + mi];
                for (i, epoch) in epochs.iter().skip(track.burn_in as usize).enumerate() {
                    let index = trial
                        .checked_mul(per)
                        .and_then(|v| v.checked_add(i as u64))
                        .ok_or_else(|| Error::invalid("trials", trial, "too many track epochs to index"))?;
                    let mut run = epoch.server.run.clone();
                    run.diagnostics.lost_epochs = u32::from(epoch.error_m > track.loss_threshold_m);
                    let peb = self.spec.peb.then(|| epoch.pcrb_m.unwrap_or(0.0));
                    cell.push(index, &run, epoch.error_m, peb)?;
                }
            }
        }
        self.record_sum_rate(trial, &deployment, out)
    }
}
