//! A track at the edge server, driven by its caller epoch by epoch and occasion by occasion:
//! each epoch is a run of Algorithm 1 ([`Session`]) that starts from the tracker's prediction,
//! and whose reports feed the tracker ([`Tracker`]). The Monte Carlo engine drives it against
//! the simulated world; a front end drives it with reports from outside (Python's
//! `EdgeServer.tracker`). It sees reports and times, never the truth.
//!
//! Per epoch: [`TrackSession::begin_epoch`] at its start time; while [`TrackSession::plan`] is
//! `Some`, [`TrackSession::sense`] has a source carry it out at the occasion's time (the WLS of
//! P2, or the EKF's update, then the next plan); [`TrackSession::end_epoch`] gives the epoch's
//! estimate (the Kalman filter's update with the epoch's fix happens there).

use crate::edge_server::{EdgeServer, Method, Outcome, Session};
use crate::error::{Error, Result};
use crate::estimation::Estimate;
use crate::geometry::{Point, Sym2};
use crate::params::TrackerKind;
use crate::report::{RangeSource, SensingPlan};
use crate::tracking::tracker::{Tracker, TrackerEvents, TrackerModel};
use rand::Rng;

/// What an epoch ended with.
#[derive(Debug, Clone, PartialEq)]
pub struct EpochEstimate {
    /// The time of the estimate (the epoch's last occasion), s.
    pub time_s: f64,
    /// The tracker's estimate, m.
    pub estimate: Point,
    /// Its covariance, m²: the filter's position block, or without a filter the inverse of the
    /// fix's information (`None` when singular).
    pub position_cov: Option<Sym2>,
    /// The epoch's run of Algorithm 1.
    pub run: Outcome,
    /// The filter's velocity estimate, m/s (Kalman and EKF, once started).
    pub velocity: Option<(f64, f64)>,
    /// The normalised innovation squared of the Kalman filter's update with the epoch's fix.
    pub nis: Option<f64>,
    /// The tracker's gated fixes and restarts during the epoch.
    pub events: TrackerEvents,
}

/// A track in progress (module docs).
pub struct TrackSession<'a> {
    server: EdgeServer<'a>,
    /// The server of an EKF's first epoch: enough subnetworks for a fix (3 ranges, or one
    /// report with a bearing).
    acquisition: EdgeServer<'a>,
    method: &'a Method,
    j_max: u32,
    tracker: Tracker,
    occasion_s: f64,
    session: Option<Session<'a>>,
    /// The open epoch's reports go to the EKF.
    ekf: bool,
    /// The open epoch's start, s.
    t0: f64,
    /// The time of the latest occasion sensed, s.
    t: f64,
    /// Occasions sensed in the open epoch.
    occasion: u32,
}

impl<'a> TrackSession<'a> {
    /// A track of `method` with `j_max` occasions per epoch on `server`, followed by a tracker
    /// of `model`, its occasions `occasion_s` seconds apart.
    pub fn new(
        server: EdgeServer<'a>,
        method: &'a Method,
        j_max: u32,
        model: TrackerModel,
        occasion_s: f64,
    ) -> Self {
        let fix_k = if server.weights.array.is_some() { 1 } else { 3 };
        TrackSession {
            server,
            acquisition: EdgeServer { k: server.k.max(fix_k), ..server },
            method,
            j_max,
            tracker: Tracker::new(model),
            occasion_s,
            session: None,
            ekf: false,
            t0: 0.0,
            t: 0.0,
            occasion: 0,
        }
    }

    /// The tracker.
    pub fn tracker(&self) -> &Tracker {
        &self.tracker
    }

    /// The open epoch's run so far (`None` between epochs).
    pub fn session(&self) -> Option<&Session<'a>> {
        self.session.as_ref()
    }

    /// Opens an epoch starting at `t0` seconds (not before the previous epoch's last
    /// occasion): its first subset is the WGDOP choice at the tracker's prediction with the
    /// prediction's information as the prior (a random subset at a track's start); `rng`
    /// draws random subsets. With `record`, every iteration is kept in the epoch's run.
    pub fn begin_epoch<R: Rng>(&mut self, t0: f64, rng: &mut R, record: bool) -> Result<()> {
        if self.session.is_some() {
            return Err(Error::invalid("epoch", t0, "the open epoch must end first (end_epoch)"));
        }
        if !(t0.is_finite() && t0 >= self.t) {
            return Err(Error::invalid(
                "time_s",
                t0,
                format!("an epoch starts at a finite time not before the last occasion ({} s)", self.t),
            ));
        }
        let start = self.tracker.start(t0);
        self.ekf = self.tracker.takes_reports();
        let acquiring = self.tracker.kind() == TrackerKind::Ekf && !self.ekf;
        let server = if acquiring { &self.acquisition } else { &self.server };
        self.session =
            Some(server.session_from(self.method, self.j_max, start.position, start.prior, rng, record)?);
        (self.t0, self.t, self.occasion) = (t0, t0, 0);
        Ok(())
    }

    /// The plan of the open epoch's next occasion (`None` between epochs and once its run is
    /// over).
    pub fn plan(&self) -> Option<&SensingPlan> {
        self.session.as_ref().and_then(Session::plan)
    }

    /// When the next occasion is due by the frame's schedule: t0 + j·(T_s + T_L), s.
    pub fn occasion_time(&self) -> f64 {
        self.t0 + f64::from(self.occasion) * self.occasion_s
    }

    /// Has `source` carry out the next plan at time `t` (s; [`TrackSession::occasion_time`]
    /// on the frame's schedule, not before the previous occasion) and takes its reports: the
    /// WLS of P2 (many sessions' problems can be solved at once elsewhere, this solves one), or
    /// the EKF's update; then plans the next occasion. Returns `false`, sensing nothing, when
    /// the epoch's run is over.
    pub fn sense<W: RangeSource, R: Rng>(&mut self, source: &mut W, t: f64, rng: &mut R) -> Result<bool> {
        let Some(session) = &mut self.session else {
            return Err(Error::invalid("epoch", "none", "no epoch is open (begin_epoch)"));
        };
        if session.plan().is_none() {
            return Ok(false);
        }
        if !(t.is_finite() && t >= self.t) {
            return Err(Error::invalid(
                "time_s",
                t,
                format!("an occasion's time must be finite and not before the previous one ({} s)", self.t),
            ));
        }
        // (the acquisition server differs in K alone: the estimator and the weights are these)
        let server = &self.server;
        let solved = match session.observe(source)? {
            None => return Ok(false),
            Some(problem) if !self.ekf => Some(server.estimator.solve(&problem)?),
            Some(_) => None,
        };
        let estimate = match solved {
            Some(est) => est,
            None => Estimate::given(self.tracker.update_reports(t, session.reports(), server)?),
        };
        if self.ekf {
            session.set_prior(self.tracker.prior_at(t + self.occasion_s));
        }
        session.conclude(estimate, rng)?;
        self.t = t;
        self.occasion += 1;
        Ok(true)
    }

    /// Ends the open epoch: the Kalman filter takes its fix (the run's estimate with the
    /// information of its last occasion, the reports it set aside as blocked left out; an
    /// ambiguous fix is not taken) at the time of its last occasion; the EKF's estimate is its
    /// filter's.
    pub fn end_epoch(&mut self) -> Result<EpochEstimate> {
        let Some(session) = self.session.take() else {
            return Err(Error::invalid("epoch", "none", "no epoch is open (begin_epoch)"));
        };
        // an ambiguous fix (the unresolved mirror of a linear array) is no measurement: the
        // prediction stands (its covariance inflated without bound)
        let ambiguous = session.outcome().steps.last().is_some_and(|s| s.ambiguous);
        let info = if ambiguous { None } else { session.fix_information()? };
        let run = session.finish();
        let t = self.t;
        let estimate = if self.ekf {
            self.tracker.filter().map_or(run.estimate, |f| f.position())
        } else {
            self.tracker.fix(t, run.estimate, info)?
        };
        let position_cov = match self.tracker.filter() {
            Some(f) => Some(f.position_cov()),
            None => info.and_then(|i| i.spd_inverse()),
        };
        let velocity = self.tracker.filter().map(|f| (f.state[2], f.state[3]));
        let nis = self.tracker.last_innovation.map(|i| i.nis);
        let events = self.tracker.take_events();
        Ok(EpochEstimate { time_s: t, estimate, position_cov, run, velocity, nis, events })
    }
}
