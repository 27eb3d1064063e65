//! Estimator parameters (P2, eqs. 14-17): Gauss-Newton WLS, which reports it fuses and their
//! weights, its handling of blocked links, and the tracker that carries it across a track's
//! epochs (docs/tracking.md).

use crate::error::{Result, check};
use serde::{Deserialize, Serialize};

/// Where Gauss-Newton starts (P2 says "an arbitrary initial guess").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartKind {
    /// Global minimiser: a grid of starts, the centroid, the linearised LS solution and the
    /// previous estimate; the lowest cost wins (docs/model.md default).
    MultiStart,
    /// The centre of the area.
    AreaCentre,
    /// The centroid of the sensing APs.
    Centroid,
    /// The linearised least-squares solution (falls back to the centroid when singular).
    LinearLs,
    /// The previous estimate (multi-start when there is none).
    Previous,
}

/// Which reports each occasion's WLS of P2 fuses (`estimator.fuse`, docs/beyond.md); which
/// occasions' estimates make a method's final one is [`crate::edge_server::OccasionFusion`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReportFusion {
    /// The reports of the latest subset only (Algorithm 1).
    Latest,
    /// Every report of the trial so far, each with its own weight.
    All,
}

/// The variances behind the WLS and WGDOP weights (eqs. 12, 14; docs/beyond.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WeightsKind {
    /// The noise-only eCRLB of the ranging at the estimated range (∝ d⁶ for RSS, the paper's;
    /// ∝ d⁴ for ToA).
    Paper,
    /// RSS: c_M·d² + eCRLB(d), with c_M the variance of d̂/d that the fading causes; ToA: the
    /// bound at the echo power the AP measured. Assumes the edge server knows the fading law
    /// and M.
    FadingAware,
}

/// The variance a ToA range is weighed by (docs/factory.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ToaVariance {
    /// The noise-only bound (plus `estimator.toa_floor_m`).
    #[default]
    Noise,
    /// The bound times the delay estimator's own loss against it, plus the multipath variance
    /// the AP's echo features report (`sensing.echo_features`): in the weights, the residual
    /// test and Huber/Tukey; the selection weighs every candidate by the bound times the loss
    /// (and the APs that have reported by their multipath too with
    /// `selection.reported_multipath`).
    Multipath,
}

impl ToaVariance {
    /// Lower-case name, as in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            ToaVariance::Noise => "noise",
            ToaVariance::Multipath => "multipath",
        }
    }
}

/// How the edge server treats ranges that disagree with their variances: blocked links
/// (docs/factory.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NlosMode {
    /// Every range trusted with its weight (the paper's WLS).
    None,
    /// The χ² test of the normalised residuals at `estimator.nlos_false_alarm`: while it fails
    /// and more than 3 ranges remain, the worst is excluded and P2 solved again.
    ResidualTest,
    /// Huber's M-estimator by iteratively re-weighted least squares (tuning c, in σ).
    Huber,
    /// Tukey's biweight by iteratively re-weighted least squares (tuning c, in σ), started
    /// from Huber's solution (a redescending estimator needs a start near the truth).
    Tukey,
    /// With a floor plan at the edge server (docs/hall.md): the reports of APs predicted
    /// blocked at the estimate are set aside and P2 solved again, while the estimate moves.
    Map,
    /// The map's exclusion, then the residual test on the reports it kept.
    MapResidualTest,
}

impl NlosMode {
    /// Lower-case name, as in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            NlosMode::None => "none",
            NlosMode::ResidualTest => "residual_test",
            NlosMode::Huber => "huber",
            NlosMode::Tukey => "tukey",
            NlosMode::Map => "map",
            NlosMode::MapResidualTest => "map_residual_test",
        }
    }

    /// Consults the floor plan.
    pub fn uses_map(self) -> bool {
        matches!(self, NlosMode::Map | NlosMode::MapResidualTest)
    }

    /// The tuning constant c of the robust modes when not given: 1.345 (Huber) and 4.685
    /// (Tukey), 95 % efficiency under Gaussian residuals.
    pub fn default_tuning(self) -> f64 {
        match self {
            NlosMode::Tukey => 4.685,
            _ => 1.345,
        }
    }
}

/// Gauss-Newton WLS (P2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EstimatorParams {
    /// Initialisation of Gauss-Newton.
    pub start: StartKind,
    /// Multi-start grid size g (g × g starts over the area). docs/model.md: 5.
    pub grid: u32,
    /// I_max, Gauss-Newton iterations per start. docs/model.md: 50.
    pub max_iterations: u32,
    /// ε, step-size threshold of convergence, m. docs/model.md: 1e-6.
    pub tolerance_m: f64,
    /// Keep the iterates in the deployment area (projected Gauss-Newton: every iterate is
    /// clipped to the area). docs/model.md: estimates are clipped to the area.
    pub clip_to_area: bool,
    /// Backtracking on the step of eq. (16): halve it until the WLS cost does not increase
    /// (damped Gauss-Newton; `false` is the paper's undamped update of eq. 17).
    pub line_search: bool,
    /// Relative determinant threshold below which a Gauss-Newton step is singular.
    pub singular_rel_tol: f64,
    /// Which reports are fused. Paper: the latest subset's.
    pub fuse: ReportFusion,
    /// Which variances weigh the reports (WLS) and the candidates (WGDOP). Paper: eCRLB.
    pub weights: WeightsKind,
    /// With angles: an estimate is ambiguous when another local solution farther than
    /// [`EstimatorParams::ambiguity_distance_m`] fits the reports within this much χ² of it
    /// (the ULA mirror that nothing resolves, docs/angles.md).
    pub ambiguity_chi2: f64,
    /// With angles: solutions nearer to each other than this are one solution, m.
    pub ambiguity_distance_m: f64,
    /// Blocked links (docs/factory.md): the residual test with exclusion, or a robust
    /// M-estimator. Needs a report to spare, more measurements than the two unknowns and one
    /// to test once one is set aside: K ≥ 4 with ranges alone, K ≥ 3 with angles, or
    /// `estimator.fuse = "all"`.
    pub nlos: NlosMode,
    /// The false-alarm level of the residual test: the probability that consistent reports
    /// fail it.
    pub nlos_false_alarm: f64,
    /// c of Huber or Tukey, in σ of the normalised residual (absent: 1.345 and 4.685).
    pub robust_tuning: Option<f64>,
    /// A floor under the standard deviation of a ToA range, m, added in quadrature to the
    /// noise bound behind its weight: the multipath bias the bound does not see
    /// (docs/factory.md). 0: the bound alone.
    pub toa_floor_m: f64,
    /// The variance behind a ToA range: the noise bound, or the bound with the estimator's
    /// loss and the multipath the AP's echo reports (docs/factory.md).
    pub toa_variance: ToaVariance,
    /// Reports whose echo features (`sensing.echo_features`) give a first-path ratio below
    /// this are taken as blocked and set aside before `estimator.nlos` acts (while enough
    /// remain); absent: the features are not used (docs/factory.md).
    pub los_ratio_min: Option<f64>,
    /// The tracker across a track's epochs (docs/tracking.md). Default: none.
    pub tracker: TrackerKind,
    /// q the tracker assumes: the acceleration PSD of its constant-velocity model, m²/s³.
    pub tracker_accel_psd: f64,
    /// The standard deviation of the velocity the tracker starts with (per axis), m/s.
    pub tracker_speed_sd_mps: f64,
    /// The Kalman filter's validation gate on fixes: the probability with which a fix
    /// consistent with the prediction is rejected (its normalised innovation beyond the χ²(2)
    /// quantile); 0: no gate. A WLS fix can be a wrong local solution far from the target,
    /// which the gate keeps out of the filter (the EKF, linearised at the prediction, never
    /// sees one, and takes every report).
    pub tracker_gate: f64,
    /// After this many consecutive gated fixes the Kalman filter restarts from the next fix.
    pub tracker_reset_after: u32,
}

impl Default for EstimatorParams {
    fn default() -> Self {
        EstimatorParams {
            start: StartKind::MultiStart,
            grid: 5,
            max_iterations: 50,
            tolerance_m: 1e-6,
            clip_to_area: true,
            line_search: true,
            singular_rel_tol: 1e-14,
            fuse: ReportFusion::Latest,
            weights: WeightsKind::Paper,
            ambiguity_chi2: 1.0,
            ambiguity_distance_m: 0.1,
            nlos: NlosMode::None,
            nlos_false_alarm: 1e-3,
            robust_tuning: None,
            toa_floor_m: 0.0,
            toa_variance: ToaVariance::Noise,
            los_ratio_min: None,
            tracker: TrackerKind::None,
            tracker_accel_psd: 0.1,
            tracker_speed_sd_mps: 3.0,
            tracker_gate: 1e-3,
            tracker_reset_after: 3,
        }
    }
}

impl EstimatorParams {
    /// Checks the estimator parameters; errors name the parameter (`estimator.…`).
    pub fn validate(&self) -> Result<()> {
        let e = self;
        check::within("estimator.grid", e.grid as u64, 1, 64)?;
        check::within("estimator.max_iterations", e.max_iterations as u64, 1, 100_000)?;
        check::positive("estimator.tolerance_m", e.tolerance_m)?;
        check::unit_open("estimator.singular_rel_tol", e.singular_rel_tol)?;
        check::positive("estimator.ambiguity_chi2", e.ambiguity_chi2)?;
        check::positive("estimator.ambiguity_distance_m", e.ambiguity_distance_m)?;
        check::unit_open("estimator.nlos_false_alarm", e.nlos_false_alarm)?;
        if let Some(c) = e.robust_tuning {
            check::positive("estimator.robust_tuning", c)?;
        }
        check::non_negative("estimator.toa_floor_m", e.toa_floor_m)?;
        if let Some(r) = e.los_ratio_min {
            check::unit_open("estimator.los_ratio_min", r)?;
        }
        self.validate_tracker()
    }

    /// Checks the tracker's parameters (`estimator.tracker_*`).
    fn validate_tracker(&self) -> Result<()> {
        let e = self;
        let (max_q, max_v) = (super::tracking::MAX_ACCEL_PSD, super::tracking::MAX_SPEED_MPS);
        if !(e.tracker_accel_psd.is_finite() && (0.0..=max_q).contains(&e.tracker_accel_psd)) {
            return Err(crate::error::Error::invalid(
                "estimator.tracker_accel_psd",
                e.tracker_accel_psd,
                format!("must lie in [0, {max_q:e}] m^2/s^3 (the largest target.accel_psd)"),
            ));
        }
        check::positive("estimator.tracker_speed_sd_mps", e.tracker_speed_sd_mps)?;
        if e.tracker_speed_sd_mps > max_v {
            return Err(crate::error::Error::invalid(
                "estimator.tracker_speed_sd_mps",
                e.tracker_speed_sd_mps,
                format!("must be at most {max_v:e} m/s (the speed of light)"),
            ));
        }
        if !(e.tracker_gate.is_finite() && (0.0..1.0).contains(&e.tracker_gate)) {
            return Err(crate::error::Error::invalid(
                "estimator.tracker_gate",
                e.tracker_gate,
                "must be a probability in [0, 1) (0: no gate)",
            ));
        }
        check::at_least("estimator.tracker_reset_after", u64::from(e.tracker_reset_after), 1)?;
        Ok(())
    }
}

/// The edge server's tracker (docs/tracking.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrackerKind {
    /// None: each epoch is Algorithm 1 started from the previous epoch's estimate (the
    /// paper's localization repeated).
    #[default]
    None,
    /// Loosely coupled: a constant-velocity Kalman filter on each epoch's WLS fix and its
    /// covariance; the epoch's selection starts from the prediction, with its information as
    /// a prior.
    Kalman,
    /// Tightly coupled: an extended Kalman filter on the ranges (and bearings) at their own
    /// occasion times; fewer than 3 reports per occasion are then enough.
    Ekf,
}

impl TrackerKind {
    /// The name used in experiment files.
    pub fn name(self) -> &'static str {
        match self {
            TrackerKind::None => "none",
            TrackerKind::Kalman => "kalman",
            TrackerKind::Ekf => "ekf",
        }
    }
}
