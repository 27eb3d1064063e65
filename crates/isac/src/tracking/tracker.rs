//! The edge server's tracker across the epochs of a track (docs/tracking.md). It sees only
//! what the edge server sees: the epochs' fixes and their information, or the reports
//! themselves, and the times they were taken at.
//!
//! - [`TrackerKind::None`]: every epoch starts from the previous epoch's estimate, which is
//!   the epoch's output (the paper's localization repeated).
//! - [`TrackerKind::Kalman`] (loosely coupled): the constant-velocity filter of
//!   [`crate::tracking::filter`] updated with each epoch's fix z and covariance R = J_fix⁻¹
//!   (the fit's information, [`crate::edge_server::Session::fix_information`]) at the time of
//!   the epoch's last occasion; an epoch starts from the prediction, with the prediction's
//!   information P_pred⁻¹ as the selection's prior.
//! - [`TrackerKind::Ekf`] (tightly coupled): the same filter updated by every range (and
//!   bearing, and range rate with `sensing.doppler`) at its own occasion time, each a scalar
//!   extended-Kalman update with the variance behind its weight; each occasion's selection adds
//!   the filter's information predicted to the next occasion. The first epoch of a track is a
//!   fix (3 ranges, or one report with a bearing) that starts the filter.
//!
//! The Kalman filter gates its fixes (`estimator.tracker_gate`); the EKF is not gated, but an
//! occasion whose normalised innovations sum beyond their χ² gate counts as inconsistent.
//! After `estimator.tracker_reset_after` rejections in a row (or an EKF that leaves the area)
//! the filter restarts at the next epoch.
//!
//! A filter starts at the first fix with its covariance and a velocity of zero with variance
//! `estimator.tracker_speed_sd_mps`² per axis.

use crate::edge_server::EdgeServer;
use crate::error::{Error, Result};
use crate::estimation::bearing_residual;
use crate::geometry::{Area, Point, Sym2};
use crate::params::{EstimatorParams, TrackerKind};
use crate::report::RangeReport;
use crate::special::chi2_quantile;
use crate::tracking::filter::{CvKalman, Innovation};
use serde::{Deserialize, Serialize};

/// The tracker's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerModel {
    /// Which tracker.
    pub kind: TrackerKind,
    /// q assumed, m²/s³.
    pub accel_psd: f64,
    /// The initial velocity's standard deviation per axis, m/s.
    pub speed_sd_mps: f64,
    /// The Kalman filter's gate: the χ²(2) threshold of a fix's normalised innovation
    /// (infinite without a gate).
    pub gate_fix: f64,
    /// Consecutive rejections after which the filter restarts.
    pub reset_after: u32,
    /// The EKF's consistency test of an occasion: `gate_occasion[n]` is the χ²(n) threshold
    /// of the sum of its n normalised innovations (n ≤ 16; Wilson-Hilferty beyond).
    pub gate_occasion: [f64; 17],
    /// The area the target moves in (a filter that leaves it restarts).
    pub area: Area,
}

/// What the tracker did besides updating, counted per epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct TrackerEvents {
    /// Fixes the Kalman filter's gate rejected (`estimator.tracker_gate`).
    pub gated: u32,
    /// Restarts of the filter (after `estimator.tracker_reset_after` rejections, or an EKF
    /// that left the area).
    pub resets: u32,
}

impl TrackerEvents {
    /// Adds another's counts.
    pub fn add(&mut self, o: &TrackerEvents) {
        self.gated += o.gated;
        self.resets += o.resets;
    }
}

impl TrackerModel {
    /// The tracker of the estimator parameters (`estimator.tracker*`) over `area`.
    pub fn new(params: &EstimatorParams, area: Area) -> Self {
        let p = params.tracker_gate;
        TrackerModel {
            kind: params.tracker,
            accel_psd: params.tracker_accel_psd,
            speed_sd_mps: params.tracker_speed_sd_mps,
            gate_fix: chi2_quantile(p, 2),
            reset_after: params.tracker_reset_after,
            gate_occasion: std::array::from_fn(|n| if n == 0 { f64::INFINITY } else { chi2_quantile(p, n) }),
            area,
        }
    }

    /// The χ²(n) threshold of an occasion's n normalised innovations.
    fn occasion_threshold(&self, n: usize) -> f64 {
        if let Some(&x) = self.gate_occasion.get(n) {
            return x;
        }
        // Wilson-Hilferty: (χ²_n / n)^(1/3) is nearly normal, with the z of the 16-dof quantile
        let x16 = self.gate_occasion[16];
        if !x16.is_finite() {
            return f64::INFINITY;
        }
        let c = |k: f64| (1.0 - 2.0 / (9.0 * k), (2.0 / (9.0 * k)).sqrt());
        let (m16, s16) = c(16.0);
        let z = ((x16 / 16.0).cbrt() - m16) / s16;
        let k = n as f64;
        let (m, sd) = c(k);
        k * (m + z * sd).max(0.0).powi(3)
    }
}

/// Where an epoch starts: the position its selection and its P2 start from, and the prior
/// information (1/m²) every subset's is added to.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EpochStart {
    /// The predicted (or previous) position, m; `None` at a track's first epoch.
    pub position: Option<Point>,
    /// P_pred⁻¹ of the position, 1/m² (Kalman and EKF once started).
    pub prior: Option<Sym2>,
}

/// One track's tracker state.
#[derive(Debug, Clone, PartialEq)]
pub struct Tracker {
    model: TrackerModel,
    filter: Option<CvKalman>,
    /// The time of the filter's state (or of the last estimate), s.
    time: f64,
    last: Option<Point>,
    /// Consecutive rejections so far.
    rejected: u32,
    /// The filter restarts at the next epoch (after `reset_after` rejections, or having left
    /// the area).
    restart: bool,
    /// The innovation of the last loosely coupled update.
    pub last_innovation: Option<Innovation>,
    /// Gated measurements and restarts since the last [`Tracker::take_events`].
    events: TrackerEvents,
}

impl Tracker {
    /// A tracker before its first epoch.
    pub fn new(model: TrackerModel) -> Self {
        Tracker {
            model,
            filter: None,
            time: 0.0,
            last: None,
            rejected: 0,
            restart: false,
            last_innovation: None,
            events: TrackerEvents::default(),
        }
    }

    /// The gated measurements and restarts since the last call.
    pub fn take_events(&mut self) -> TrackerEvents {
        std::mem::take(&mut self.events)
    }

    /// Counts a rejection; after `reset_after` in a row, the filter restarts from the next
    /// epoch's fix.
    fn reject(&mut self) {
        self.rejected += 1;
        if self.rejected >= self.model.reset_after {
            self.restart = true;
        }
    }

    /// Drops the filter when a restart is due (the next fix starts a new one).
    fn apply_restart(&mut self) {
        if self.restart {
            self.filter = None;
            self.restart = false;
            self.rejected = 0;
            self.events.resets += 1;
        }
    }

    /// Which tracker it is.
    pub fn kind(&self) -> TrackerKind {
        self.model.kind
    }

    /// The filter, once started.
    pub fn filter(&self) -> Option<&CvKalman> {
        self.filter.as_ref()
    }

    /// Whether the EKF takes the reports of the next epoch (its filter has started).
    pub fn takes_reports(&self) -> bool {
        self.model.kind == TrackerKind::Ekf && self.filter.is_some()
    }

    /// The filter predicted to time `t` (s), without changing it.
    fn predicted(&self, t: f64) -> Option<CvKalman> {
        let mut f = self.filter.clone()?;
        f.predict((t - self.time).max(0.0));
        Some(f)
    }

    /// Where the epoch whose first occasion is at `t` (s) starts (a restart that is due
    /// happens here).
    pub fn start(&mut self, t: f64) -> EpochStart {
        self.apply_restart();
        match (self.model.kind, self.predicted(t)) {
            (TrackerKind::None, _) | (_, None) => EpochStart { position: self.last, prior: None },
            (_, Some(f)) => EpochStart { position: Some(f.position()), prior: f.position_information() },
        }
    }

    /// The prior for the selection of an occasion at `t` (s): the filter's information
    /// predicted there (`None` without a filter).
    pub fn prior_at(&self, t: f64) -> Option<Sym2> {
        self.predicted(t)?.position_information()
    }

    /// Takes an epoch's fix `z` (m) at time `t` (s) with its information `info` (1/m²) and
    /// returns the epoch's estimate: the fix itself without a filter, else the filtered
    /// position (the filter starts at the first fix). A fix whose information is singular
    /// (a geometry P2 could not resolve) is not an update: the prediction stands.
    pub fn fix(&mut self, t: f64, z: Point, info: Option<Sym2>) -> Result<Point> {
        self.last_innovation = None;
        self.apply_restart();
        if self.model.kind == TrackerKind::None {
            self.last = Some(z);
            self.time = t;
            return Ok(z);
        }
        let r = info.and_then(|i| i.spd_inverse());
        match (&mut self.filter, r) {
            (None, Some(r)) => {
                let v = self.model.speed_sd_mps.powi(2);
                self.filter = Some(CvKalman::new(z, r, v, self.model.accel_psd)?);
            }
            (None, None) => {
                self.last = Some(z);
                self.time = t;
                return Ok(z);
            }
            (Some(f), Some(r)) => {
                f.predict((t - self.time).max(0.0));
                // a fix beyond the gate leaves the prediction standing
                if f.fix_nis(z, &r).is_some_and(|nis| nis <= self.model.gate_fix) {
                    self.last_innovation = Some(f.update(z, r)?);
                    self.rejected = 0;
                } else {
                    self.events.gated += 1;
                    let p = f.position();
                    self.time = t;
                    self.last = Some(p);
                    self.reject();
                    return Ok(p);
                }
            }
            (Some(f), None) => f.predict((t - self.time).max(0.0)),
        }
        self.time = t;
        let p = self.filter.as_ref().map_or(z, CvKalman::position);
        self.last = Some(p);
        Ok(p)
    }

    /// The EKF's update with one occasion's `reports` at time `t` (s), each range (and
    /// bearing) with the variance the edge server's weight model gives it; returns the
    /// filtered position. An error when the filter has not started. An occasion whose
    /// normalised innovations sum beyond their χ² gate counts as a rejection (its update is
    /// kept: the EKF is not gated), and a filter that leaves the area restarts at the next
    /// epoch.
    pub fn update_reports(&mut self, t: f64, reports: &[RangeReport], server: &EdgeServer) -> Result<Point> {
        let Some(f) = &mut self.filter else {
            return Err(Error::invalid(
                "estimator.tracker",
                "ekf",
                "the filter starts at a track's first fix",
            ));
        };
        f.predict((t - self.time).max(0.0));
        self.time = t;
        let weights = &server.weights;
        let (mut nis, mut n) = (0.0, 0usize);
        for r in reports {
            let anchor = crate::estimation::WlsEstimator::check_report(server.aps, r)?;
            let (range, variance) = weights.report_range(r)?;
            let p = f.position();
            let v = p - anchor;
            let d = v.norm();
            if d < 1e-6 {
                continue;
            }
            nis += f.update_scalar(v * (1.0 / d), range - d, variance)?;
            n += 1;
            if weights.array.is_some() {
                let b = weights.report_bearing(r, anchor, range)?;
                let p = f.position();
                let v = p - anchor;
                let d2 = v.norm_sq();
                if d2 < 1e-12 {
                    continue;
                }
                let g = Point::new(-v.y, v.x) * (1.0 / d2);
                nis += f.update_scalar(g, bearing_residual(&b, p), 1.0 / b.weight)?;
                n += 1;
            }
            if let Some(dp) = r.doppler {
                // the range rate ṙ = u·v (u = (p − s)/d): ∂ṙ/∂p = (v − ṙ u)/d, ∂ṙ/∂v = u; a
                // 3-D range's rate projected on the floor (the ranges' projection, docs/factory.md)
                let p = f.position();
                let v = p - anchor;
                let d = v.norm();
                if d < 1e-6 {
                    continue;
                }
                let u = v * (1.0 / d);
                let (vx, vy) = (f.state[2], f.state[3]);
                let rate = u.x * vx + u.y * vy;
                let h = weights.height_offset_m;
                let scale = if h == 0.0 { 1.0 } else { d.hypot(h) / d };
                let grad = [(vx - rate * u.x) / d, (vy - rate * u.y) / d, u.x, u.y];
                let measured = dp.range_rate_mps * scale;
                nis += f.update_linearised(grad, measured - rate, dp.variance_m2s2 * scale * scale)?;
                n += 1;
            }
        }
        let p = f.position();
        self.last = Some(p);
        let area = self.model.area;
        let inside = (0.0..=area.width).contains(&p.x) && (0.0..=area.height).contains(&p.y);
        if !inside {
            self.restart = true;
        } else if n > 0 && nis > self.model.occasion_threshold(n) {
            self.reject();
        } else {
            self.rejected = 0;
        }
        Ok(p)
    }
}
