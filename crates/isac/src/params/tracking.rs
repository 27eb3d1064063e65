//! A moving target and its track (docs/tracking.md): how the target moves (`[target]`, the
//! world's), and how long a track is and how it is judged (`[track]`). The defaults (a static
//! target, one epoch) are the paper's localization. The tracker the edge server runs across
//! the epochs is an estimator's, with its parameters (`estimator.tracker*`,
//! [`crate::params::estimator::TrackerKind`]).

use crate::error::{Error, Result, check};
use crate::units::SPEED_OF_LIGHT;
use serde::{Deserialize, Serialize};

/// Largest number of epochs of one track.
pub const MAX_EPOCHS: u32 = 1_000_000;

/// The fastest target, m/s: the speed of light (no target outruns the echo that senses it).
/// A target at it crosses a 200 m hall in 0.7 µs; the motion model handles any number of
/// crossings per step exactly (docs/tracking.md), and the scenario warns when the target crosses
/// the area within one sensing occasion.
pub const MAX_SPEED_MPS: f64 = SPEED_OF_LIGHT;

/// The largest acceleration PSD q, m²/s³: over the longest track ([`MAX_EPOCHS`] epochs of
/// [`MAX_EPOCH_MS`]) the velocity's random walk has the standard deviation √(q·t) ≤ 1.9·10⁸ m/s,
/// below [`MAX_SPEED_MPS`], and one step's noise √(q·Δt³/3) ≤ 4·10⁸ m stays far inside the
/// sampler's arithmetic (docs/tracking.md).
pub const MAX_ACCEL_PSD: f64 = 1e7;

/// The longest epoch, ms: an hour between localizations.
pub const MAX_EPOCH_MS: f64 = 3.6e6;

/// A number in [0, `max`], naming the parameter `name` and its physical range (`what`).
fn within(name: &str, x: f64, max: f64, what: &str) -> Result<()> {
    if x.is_finite() && (0.0..=max).contains(&x) {
        Ok(())
    } else {
        Err(Error::invalid(name, x, format!("must lie in [0, {max:e}] {what}")))
    }
}

/// How the target moves (the world's side).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionKind {
    /// It stands still at its drop (the paper's target).
    #[default]
    Static,
    /// White-acceleration constant velocity: starts at `target.speed_mps` in a uniform
    /// direction, its velocity a random walk of PSD `target.accel_psd`.
    ConstantVelocity,
    /// A closed route through `target.waypoints` at `target.speed_mps`.
    Waypoints,
    /// Legs to waypoints drawn uniformly in the area, each at a speed uniform in
    /// [`target.speed_min_mps`, `target.speed_mps`].
    RandomWaypoint,
}

impl MotionKind {
    /// The name used in experiment files.
    pub fn name(self) -> &'static str {
        match self {
            MotionKind::Static => "static",
            MotionKind::ConstantVelocity => "constant_velocity",
            MotionKind::Waypoints => "waypoints",
            MotionKind::RandomWaypoint => "random_waypoint",
        }
    }
}

/// The target's motion. It starts where the deployment drops it; the area's border reflects it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TargetParams {
    /// The motion model.
    pub motion: MotionKind,
    /// v, m/s: the constant-velocity model's initial speed, the route's speed, the random
    /// waypoints' fastest leg.
    pub speed_mps: f64,
    /// The random waypoints' slowest leg, m/s.
    pub speed_min_mps: f64,
    /// q, the constant-velocity model's acceleration PSD, m²/s³.
    pub accel_psd: f64,
    /// The route of `motion = "waypoints"`: (x, y) points inside the area, m, visited in
    /// order, back to the first after the last.
    pub waypoints: Vec<[f64; 2]>,
}

impl Default for TargetParams {
    fn default() -> Self {
        TargetParams {
            motion: MotionKind::Static,
            speed_mps: 1.0,
            speed_min_mps: 0.0,
            accel_psd: 0.1,
            waypoints: Vec::new(),
        }
    }
}

/// A track: `epochs` localizations, one every `epoch_ms`, judged after `burn_in`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackParams {
    /// E, epochs per track (1: one localization, the paper's).
    pub epochs: u32,
    /// T_e, time between epochs, ms; absent: one frame (`frame.frame_ms`).
    pub epoch_ms: Option<f64>,
    /// B, epochs at the start of each track left out of its statistics.
    pub burn_in: u32,
    /// An epoch whose error exceeds this is lost (the track-loss rate), m.
    pub loss_threshold_m: f64,
}

impl Default for TrackParams {
    fn default() -> Self {
        TrackParams { epochs: 1, epoch_ms: None, burn_in: 0, loss_threshold_m: 1.0 }
    }
}

impl TrackParams {
    /// Checks the track on its own; errors name the parameter (`track.…`).
    pub fn validate(&self) -> Result<()> {
        check::within("track.epochs", u64::from(self.epochs), 1, u64::from(MAX_EPOCHS))?;
        if let Some(t) = self.epoch_ms {
            check::positive("track.epoch_ms", t)?;
            within("track.epoch_ms", t, MAX_EPOCH_MS, "ms (an hour between epochs at most)")?;
        }
        if self.burn_in >= self.epochs {
            return Err(Error::invalid(
                "track.burn_in",
                self.burn_in,
                format!("must leave an epoch to judge: below track.epochs = {}", self.epochs),
            ));
        }
        check::positive("track.loss_threshold_m", self.loss_threshold_m)
    }

    /// Epochs judged per track, E − B.
    pub fn scored(&self) -> u32 {
        self.epochs - self.burn_in
    }
}

impl TargetParams {
    /// Checks the speeds and the PSD (the waypoints are checked against the area by the
    /// scenario); errors name the parameter (`target.…`).
    pub fn validate(&self) -> Result<()> {
        let c = "m/s (no target outruns the echo that senses it: at most the speed of light)";
        within("target.speed_mps", self.speed_mps, MAX_SPEED_MPS, c)?;
        within("target.speed_min_mps", self.speed_min_mps, MAX_SPEED_MPS, c)?;
        within("target.accel_psd", self.accel_psd, MAX_ACCEL_PSD, "m^2/s^3")?;
        if self.motion == MotionKind::RandomWaypoint
            && (self.speed_mps == 0.0 || self.speed_min_mps > self.speed_mps)
        {
            return Err(Error::invalid(
                "target.speed_mps",
                self.speed_mps,
                format!(
                    "the random waypoints' fastest leg must be > 0 and >= target.speed_min_mps = {}",
                    self.speed_min_mps
                ),
            ));
        }
        if self.motion == MotionKind::Waypoints && self.waypoints.is_empty() {
            return Err(Error::invalid("target.waypoints", "[]", "a route needs at least one waypoint"));
        }
        if let Some(p) = self.waypoints.iter().find(|p| !(p[0].is_finite() && p[1].is_finite())) {
            return Err(Error::invalid(
                "target.waypoints",
                format!("[{}, {}]", p[0], p[1]),
                "must be finite",
            ));
        }
        Ok(())
    }
}
