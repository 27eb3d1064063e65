//! Blocked links at the edge server (docs/factory.md): what it does with reports that disagree
//! with their variances, on the estimate of one occasion's P2.
//!
//! - **The screen** (`estimator.los_ratio_min`): the APs' own verdicts from their echoes; a
//!   report whose first path carries too little of the echo's energy is set aside, the lowest
//!   ratio first, while a fix remains ([`screen`]).
//! - **The residual test** (`estimator.nlos = "residual_test"`): the χ² test of the normalised
//!   residuals at `estimator.nlos_false_alarm`; while it fails and a degree of freedom remains
//!   to test, the worst report is excluded and P2 solved again ([`residual_test`]).
//! - **Robust fusion** (`"huber"`, `"tukey"`): M-estimators by iteratively re-weighted least
//!   squares, Tukey's started from Huber's ([`robust_fusion`]).
//! - **LOS-aware selection** (`selection.los_aware`) leaves out the APs set aside earlier in the
//!   run ([`avoid_set_aside`]); its P_LOS weighting of the candidates is the weight model's.
//!
//! Each acts on a [`Fit`]: the occasion's observations with the σ of every measurement and one
//! masked re-solve. The normalised residual of range n is (d̂_n − ‖q̂ − s_n‖)/σ_n with σ_n² the
//! variance behind its weight; with angles, the bearing's is wrap(θ̂_n − ∠(q̂ − s_n))/σ_θ,n, and a
//! report (its range and its bearing: one link) is set aside as a whole.

use crate::error::Result;
use crate::estimation::{BearingObservation, Estimate, Observation, Problem, WlsEstimator, bearing_residual};
use crate::geometry::Point;
use crate::params::{EstimatorParams, NlosMode, StartKind};
use crate::report::RangeReport;
use crate::selection::Candidates;
use crate::special::chi2_survival;
use crate::weights::WeightModel;

/// Iterations of the robust IRLS (`estimator.nlos = "huber" | "tukey"`) at most.
pub const ROBUST_ITERATIONS: usize = 20;

/// Where an occasion's solves start: P2's start and the previous estimate.
#[derive(Debug, Clone, Copy)]
pub(super) struct Start {
    /// Where Gauss-Newton starts.
    pub kind: StartKind,
    /// The run's previous estimate, m.
    pub previous: Option<Point>,
}

/// One occasion's P2 as the handling of blocked links sees it: the weighted observations, the
/// σ of each measurement, and the re-solve with some of them masked or reweighed.
pub(super) struct Fit<'a> {
    estimator: &'a WlsEstimator,
    obs: &'a [Observation],
    bearings: &'a [BearingObservation],
    chi2_scale: f64,
    /// σ of each range, m.
    sigma: Vec<f64>,
    /// σ of each bearing, rad (angles measured; else empty).
    sigma_b: Vec<f64>,
}

impl<'a> Fit<'a> {
    /// The fit of `reports`, whose observations `obs` and `bearings` (relative weights over
    /// `chi2_scale`, from the variances of `weights`) `estimator` solved.
    pub fn new(
        estimator: &'a WlsEstimator,
        weights: &WeightModel,
        reports: &[RangeReport],
        obs: &'a [Observation],
        bearings: &'a [BearingObservation],
        chi2_scale: f64,
    ) -> Result<Self> {
        // σ of each range and, with angles, of each bearing (its weight is 1/σ² over the
        // problem's χ² scale)
        let sigma =
            reports.iter().map(|r| weights.report_range(r).map(|(_, v)| v.sqrt())).collect::<Result<_>>()?;
        let sigma_b = bearings.iter().map(|b| 1.0 / (b.weight * chi2_scale).sqrt()).collect();
        Ok(Fit { estimator, obs, bearings, chi2_scale, sigma, sigma_b })
    }

    /// Reports in the fit.
    fn len(&self) -> usize {
        self.obs.len()
    }

    /// Whether the reports carry bearings.
    fn angles(&self) -> bool {
        !self.bearings.is_empty()
    }

    /// Measurements per report: a range, and with angles a bearing.
    fn per_report(&self) -> usize {
        if self.angles() { 2 } else { 1 }
    }

    /// The normalised residual of range `i` at `q`.
    fn u_range(&self, q: Point, i: usize) -> f64 {
        (self.obs[i].range - q.distance(self.obs[i].anchor)) / self.sigma[i]
    }

    /// The normalised residual of bearing `i` at `q`.
    fn u_bearing(&self, q: Point, i: usize) -> f64 {
        bearing_residual(&self.bearings[i], q) / self.sigma_b[i]
    }

    /// A report's squared normalised residual at `q`: its range's, plus its bearing's.
    fn u2(&self, q: Point, i: usize) -> f64 {
        self.u_range(q, i).powi(2) + if self.angles() { self.u_bearing(q, i).powi(2) } else { 0.0 }
    }

    /// The bearings' weights, each multiplied by `factor(i)` (empty without angles).
    fn bearing_weights(&self, factor: impl Fn(usize) -> f64) -> Vec<f64> {
        if self.angles() {
            (0..self.len()).map(|i| self.bearings[i].weight * factor(i)).collect()
        } else {
            Vec::new()
        }
    }

    /// P2 again with the ranges' and the bearings' weights `wr` and `wb` (reports with both
    /// zero left out), all divided by the largest: the one solve every handling makes.
    fn solve(&self, wr: &[f64], wb: &[f64], start: Start) -> Result<Estimate> {
        let max = wr.iter().chain(wb).copied().fold(0.0, f64::max);
        let live = |i: &usize| wr[*i] > 0.0 || wb.get(*i).is_some_and(|w| *w > 0.0);
        let idx: Vec<usize> = (0..self.len()).filter(live).collect();
        let sub: Vec<Observation> =
            idx.iter().map(|&i| Observation { weight: wr[i] / max, ..self.obs[i] }).collect();
        let sub_b: Vec<BearingObservation> = if self.angles() {
            idx.iter().map(|&i| BearingObservation { weight: wb[i] / max, ..self.bearings[i] }).collect()
        } else {
            Vec::new()
        };
        self.estimator.solve(&Problem {
            obs: &sub,
            start: start.kind,
            previous: start.previous,
            bearings: &sub_b,
            chi2_scale: self.chi2_scale * max,
        })
    }

    /// P2 again with the reports `kept` alone, at their own weights.
    fn solve_kept(&self, kept: &[bool], start: Start) -> Result<Estimate> {
        let wr: Vec<f64> = self.obs.iter().zip(kept).map(|(o, k)| if *k { o.weight } else { 0.0 }).collect();
        let wb = self.bearing_weights(|i| f64::from(u8::from(kept[i])));
        self.solve(&wr, &wb, start)
    }
}

/// The handling of blocked links that `params.nlos` and `params.los_ratio_min` ask for, on the
/// estimate `est` of the occasion's `reports` (the observations of `fit`): the estimate it ends
/// with, and the APs of the reports it set aside (screened, excluded by the residual test, or
/// found beyond c by Huber or Tukey).
pub(super) fn handle(
    params: &EstimatorParams,
    fit: &Fit,
    reports: &[RangeReport],
    est: Estimate,
    start: Start,
    visible: Option<&dyn Fn(usize, Point) -> bool>,
) -> Result<(Estimate, Vec<usize>)> {
    let mut kept = vec![true; fit.len()];
    let mut est = est;
    if let Some(min) = params.los_ratio_min
        && screen(fit, reports, min, &mut kept)
    {
        est = fit.solve_kept(&kept, start)?;
    }
    if let Some(visible) = visible {
        est = map_exclusion(fit, reports, est, &mut kept, visible)?;
    }
    match params.nlos {
        NlosMode::None | NlosMode::Map => Ok((est, set_aside(reports, &kept))),
        NlosMode::ResidualTest | NlosMode::MapResidualTest => {
            let est = residual_test(fit, est, &mut kept, params.nlos_false_alarm)?;
            Ok((est, set_aside(reports, &kept)))
        }
        NlosMode::Huber | NlosMode::Tukey => {
            let c = params.robust_tuning.unwrap_or(params.nlos.default_tuning());
            let est = robust_fusion(fit, est, &kept, params.nlos, c, params.tolerance_m)?;
            let q = est.position();
            let beyond = |i: usize| {
                !kept[i] || fit.u_range(q, i).abs() > c || (fit.angles() && fit.u_bearing(q, i).abs() > c)
            };
            Ok((est, (0..fit.len()).filter(|&i| beyond(i)).map(|i| reports[i].ap).collect()))
        }
    }
}

/// Rounds of the map's exclusion at most ([`map_exclusion`]).
pub const MAP_ROUNDS: usize = 8;

/// The map's exclusion (`estimator.nlos = "map" | "map_residual_test"`, docs/hall.md): the
/// reports of the APs that the floor plan predicts blocked at the estimate (`visible(ap, q)`
/// false) are set aside and P2 solved again from it, while the set changes (at most
/// [`MAP_ROUNDS`] rounds); a round that would leave less than a fix (3 ranges, or 2 reports with
/// bearings) keeps the set it had. The screen's verdicts (`kept` false on entry) stand.
fn map_exclusion(
    fit: &Fit,
    reports: &[RangeReport],
    mut est: Estimate,
    kept: &mut [bool],
    visible: &dyn Fn(usize, Point) -> bool,
) -> Result<Estimate> {
    let screened: Vec<bool> = kept.to_vec();
    let fix = if fit.angles() { 2 } else { 3 };
    let mut seen: Vec<Vec<bool>> = vec![kept.to_vec()];
    for _ in 0..MAP_ROUNDS {
        let q = est.position();
        let next: Vec<bool> = (0..fit.len()).map(|i| screened[i] && visible(reports[i].ap, q)).collect();
        if next == kept || next.iter().filter(|k| **k).count() < fix || seen.contains(&next) {
            break;
        }
        est = fit.solve_kept(&next, Start { kind: StartKind::Previous, previous: Some(q) })?;
        kept.copy_from_slice(&next);
        seen.push(next);
    }
    Ok(est)
}

/// Whether the edge server handles blocked links at all (`estimator.nlos` or
/// `estimator.los_ratio_min` set).
pub(super) fn active(params: &EstimatorParams) -> bool {
    params.nlos != NlosMode::None || params.los_ratio_min.is_some()
}

/// The APs of the reports not `kept`.
fn set_aside(reports: &[RangeReport], kept: &[bool]) -> Vec<usize> {
    (0..kept.len()).filter(|&i| !kept[i]).map(|i| reports[i].ap).collect()
}

/// The screen by the APs' own verdicts (`estimator.los_ratio_min` = `min`): the reports whose
/// echo's first path carries less than `min` of its energy are marked not `kept`, the lowest
/// ratio first, while a fix remains (3 ranges, or 2 reports with bearings). Returns whether any
/// was set aside.
fn screen(fit: &Fit, reports: &[RangeReport], min: f64, kept: &mut [bool]) -> bool {
    let n = fit.len();
    let ratio = |i: usize| reports[i].features.map_or(f64::INFINITY, |f| f.first_path_ratio);
    let mut low: Vec<usize> = (0..n).filter(|&i| ratio(i) < min).collect();
    low.sort_by(|&a, &b| ratio(a).total_cmp(&ratio(b)));
    let fix = if fit.angles() { 2 } else { 3 };
    let mut live = n;
    for i in low {
        if live <= fix {
            break;
        }
        kept[i] = false;
        live -= 1;
    }
    live < n
}

/// The residual test at false-alarm level `false_alarm`: while the χ² of the kept reports'
/// normalised residuals at the estimate is improbable and one report less still leaves a
/// degree of freedom to test, the worst is marked not `kept` and P2 solved again without it.
fn residual_test(fit: &Fit, mut est: Estimate, kept: &mut [bool], false_alarm: f64) -> Result<Estimate> {
    let per = fit.per_report();
    loop {
        let live: Vec<usize> = (0..fit.len()).filter(|&i| kept[i]).collect();
        let q = est.position();
        let chi2: f64 = live.iter().map(|&i| fit.u2(q, i)).sum();
        // one report less must still leave a degree of freedom to test
        let spare = per * live.len().saturating_sub(1) >= 3;
        if !spare || chi2_survival(chi2, per * live.len() - 2) >= false_alarm {
            return Ok(est);
        }
        let worst = live.iter().copied().max_by(|&a, &b| fit.u2(q, a).total_cmp(&fit.u2(q, b)));
        let Some(worst) = worst else { return Ok(est) };
        kept[worst] = false;
        // P2 again without it, from the estimate it pulled and from the linearised LS of the
        // rest, the lower cost winning (a full multi-start per exclusion costs more than the
        // rest of the occasion when many ranges are late)
        let near = fit.solve_kept(kept, Start { kind: StartKind::Previous, previous: Some(q) })?;
        let fresh = fit.solve_kept(kept, Start { kind: StartKind::LinearLs, previous: None })?;
        est = if fresh.best.cost < near.best.cost { fresh } else { near };
    }
}

/// Huber's M-estimator (`mode` Huber, tuning `c`) or Tukey's biweight started from Huber's
/// solution at the default Huber tuning (`mode` Tukey), by IRLS from `est` over the `kept`
/// reports, each range and each bearing reweighed by ψ(u)/u of its own residual until the
/// estimate moves less than `tolerance_m` or [`ROBUST_ITERATIONS`] are done.
fn robust_fusion(
    fit: &Fit,
    est: Estimate,
    kept: &[bool],
    mode: NlosMode,
    c: f64,
    tolerance_m: f64,
) -> Result<Estimate> {
    let huber_c = if mode == NlosMode::Huber { c } else { NlosMode::Huber.default_tuning() };
    let huber = |u: f64| if u.abs() <= huber_c { 1.0 } else { huber_c / u.abs() };
    let tukey = |u: f64| if u.abs() < c { (1.0 - (u / c).powi(2)).powi(2) } else { 0.0 };
    // Tukey's biweight, which redescends to 0 and so cannot leave an estimate that every
    // residual disagrees with, starts from Huber's
    let irls = |mut est: Estimate, psi: &dyn Fn(f64) -> f64| -> Result<Estimate> {
        for _ in 0..ROBUST_ITERATIONS {
            let q = est.position();
            let on = |i: usize| f64::from(u8::from(kept[i]));
            let wr: Vec<f64> =
                (0..fit.len()).map(|i| fit.obs[i].weight * on(i) * psi(fit.u_range(q, i))).collect();
            let wb = fit.bearing_weights(|i| on(i) * psi(fit.u_bearing(q, i)));
            let measurements = wr.iter().chain(&wb).filter(|w| **w > 0.0).count();
            if measurements < 3 {
                break;
            }
            let next = fit.solve(&wr, &wb, Start { kind: StartKind::Previous, previous: Some(q) })?;
            let moved = next.position().distance(q);
            est = next;
            if moved < tolerance_m {
                break;
            }
        }
        Ok(est)
    };
    let est = irls(est, &huber)?;
    if mode == NlosMode::Tukey { irls(est, &tukey) } else { Ok(est) }
}

/// LOS-aware selection (`selection.los_aware`) avoids the APs whose ranges were set aside
/// earlier in the run: their candidates carry no information.
pub(super) fn avoid_set_aside(c: &mut Candidates, avoided: &[usize]) {
    for &ap in avoided {
        for w in [c.w.get_mut(ap), c.wb.get_mut(ap)].into_iter().flatten() {
            *w = 0.0;
        }
    }
}
