//! Gauss-Newton weighted least squares (P2, eqs. 14-17).
//!
//! P2 minimises `Σ_n (‖q − s_n‖ − d̂_n)² / CRLB~_n` over the target position, with
//! `CRLB~_n` of the Appendix's form evaluated at the measured range d̂_n, so the weights are
//! `w_n ∝ R_n / d̂_n⁶` (normalised by the largest). Gauss-Newton iterates
//! `Δq = (HᵀWH)⁻¹ HᵀW e` (eq. 16) with the residuals `e_n = d̂_n − ‖q − s_n‖` (eq. 15) and
//! the rows `(q − s_n)/‖q − s_n‖` (eq. 11) until `‖Δq‖ ≤ ε` or I_max iterations (eq. 17).
//!
//! With K = 3 ranges the cost has local minima (mirror solutions); Gauss-Newton from one
//! arbitrary point lands in a wrong one in 20-45 % of trials even without noise (docs/model.md).
//! The default, [`StartKind::MultiStart`], is the global minimiser: Gauss-Newton from the
//! linearised LS solution, the previous estimate, the centroid of the sensing APs and a g × g
//! grid over the area; the lowest cost wins. Estimates are clipped to the area.
//!
//! All starts of a solve run in lock-step (`lockstep.rs`): the same runs, bit for bit, as the
//! plain loop of [`WlsEstimator::run`], vectorised across starts. The solves of many trials
//! can share one lock-step batch ([`WlsEstimator::estimate_batch`]): the same estimates, with
//! fuller rounds.

use crate::error::{Error, Result};
use crate::geometry::{Area, Point, Sym2};
use crate::params::{EstimatorParams, StartKind};
use crate::report::RangeReport;
use std::ops::Range;

mod bearing;
pub use bearing::{bearing_residual, wls_cost_with_bearings};
mod lockstep;

use lockstep::Solve;

/// Ranges below this are floored in the Gauss-Newton Jacobian (docs/model.md).
pub const MIN_JACOBIAN_RANGE_M: f64 = 1e-12;

/// A start that wanders farther than this many area diagonals from the area's centre is
/// abandoned: its clipped end point cannot beat the starts that stay.
const ESCAPE_DIAGONALS: f64 = 10.0;

/// One weighted range observation of P2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// s_n, m.
    pub anchor: Point,
    /// d̂_n, m.
    pub range: f64,
    /// Relative weight 1/CRLB~_n (largest = 1).
    pub weight: f64,
}

/// One weighted bearing observation of P2 (docs/angles.md): the bearing of the target from
/// `anchor`, with the mirror candidate of a linear array.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BearingObservation {
    /// s_n, m.
    pub anchor: Point,
    /// θ̂_n, rad.
    pub bearing: f64,
    /// The other candidate of a mirror-ambiguous array, rad: the residual is that of the
    /// candidate nearer to the bearing of the iterate.
    pub mirror: Option<f64>,
    /// Near a linear array's endfire: the candidates turned by π are candidates too.
    pub turned: bool,
    /// Relative weight 1/var(θ̂_n) on the scale of the range weights.
    pub weight: f64,
}

/// How one Gauss-Newton run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// ‖Δq‖ ≤ ε.
    Converged,
    /// I_max iterations without convergence.
    MaxIterations,
    /// HᵀWH became singular (all rows parallel at the iterate).
    Singular,
    /// The iterate left the neighbourhood of the area.
    Escaped,
}

/// The result of one Gauss-Newton run from one start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Run {
    /// End point (clipped to the area when clipping is on), m.
    pub position: Point,
    /// WLS cost at `position` (relative weights).
    pub cost: f64,
    /// Why the run stopped.
    pub stop: StopReason,
    /// Gauss-Newton iterations performed.
    pub iterations: u32,
}

/// The solution of P2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The winning run (the lowest cost; its end point is q̂).
    pub best: Run,
    /// Starts tried.
    pub starts: u32,
    /// Starts that ended on a singular step.
    pub singular_starts: u32,
    /// With bearings: another solution, farther than `estimator.ambiguity_distance_m`, that
    /// fits the reports within `estimator.ambiguity_chi2` of the estimate (the mirror of a
    /// linear array that the reports do not resolve). `None` when the estimate is unique.
    pub alternative: Option<Point>,
}

impl Estimate {
    /// An estimate from outside P2 at `position` (a tracker's, docs/tracking.md): one
    /// converged run of no iterations and no cost.
    pub fn given(position: Point) -> Self {
        Estimate {
            best: Run { position, cost: 0.0, stop: StopReason::Converged, iterations: 0 },
            starts: 0,
            singular_starts: 0,
            alternative: None,
        }
    }

    /// q̂, m: the end point of the winning run.
    pub fn position(&self) -> Point {
        self.best.position
    }
}

/// One P2 problem: weighted observations, the start policy and the previous estimate
/// ([`WlsEstimator::solve`]).
#[derive(Debug, Clone, Copy)]
pub struct Problem<'a> {
    /// The weighted range observations.
    pub obs: &'a [Observation],
    /// Where Gauss-Newton starts.
    pub start: StartKind,
    /// The previous estimate, if any.
    pub previous: Option<Point>,
    /// Weighted bearings (angles measured; empty otherwise).
    pub bearings: &'a [BearingObservation],
    /// The factor that turns the relative cost into χ² (the largest absolute weight); used
    /// with bearings to tell an ambiguous estimate.
    pub chi2_scale: f64,
}

impl<'a> Problem<'a> {
    /// A problem of range observations alone.
    pub fn ranges(obs: &'a [Observation], start: StartKind, previous: Option<Point>) -> Self {
        Problem { obs, start, previous, bearings: &[], chi2_scale: 1.0 }
    }
}

/// The Gauss-Newton WLS estimator of the edge server.
#[derive(Debug, Clone, PartialEq)]
pub struct WlsEstimator {
    /// Solver settings.
    pub params: EstimatorParams,
    /// The deployment area (starts grid and clipping).
    pub area: Area,
}

impl WlsEstimator {
    /// An estimator over `area`.
    pub fn new(params: EstimatorParams, area: Area) -> Self {
        WlsEstimator { params, area }
    }

    /// Weighted observations from RSS range reports (eq. 14's weights `∝ R_n / d̂_n⁶`, the
    /// paper's; [`crate::weights::WeightModel::observations`] for the other rangings).
    pub fn observations(aps: &[Point], reports: &[RangeReport], out: &mut Vec<Observation>) -> Result<()> {
        out.clear();
        for r in reports {
            let anchor = Self::check_report(aps, r)?;
            out.push(Observation { anchor, range: r.range_m, weight: r.samples as f64 / r.range_m.powi(6) });
        }
        normalise_weights(out, reports);
        Ok(())
    }

    /// The position of the subnetwork that sent `r`, after checking that `r` names a known
    /// subnetwork, has a finite positive RSS range and at least one sample.
    pub fn check_report(aps: &[Point], r: &RangeReport) -> Result<Point> {
        let Some(&anchor) = aps.get(r.ap) else {
            return Err(Error::InvalidReport(format!(
                "report names subnetwork {} but only {} are known",
                r.ap,
                aps.len()
            )));
        };
        if !(r.range_m.is_finite() && r.range_m > 0.0) {
            return Err(Error::InvalidReport(format!(
                "subnetwork {}: range {} m is not a finite positive number",
                r.ap, r.range_m
            )));
        }
        if r.samples == 0 {
            return Err(Error::InvalidReport(format!("subnetwork {}: zero samples", r.ap)));
        }
        Ok(anchor)
    }

    /// Solves P2 for `reports` from subnetworks at `aps`; `previous` is the last estimate.
    pub fn estimate(
        &self,
        aps: &[Point],
        reports: &[RangeReport],
        previous: Option<Point>,
    ) -> Result<Estimate> {
        let mut obs = Vec::with_capacity(reports.len());
        Self::observations(aps, reports, &mut obs)?;
        self.estimate_observations(&obs, self.params.start, previous)
    }

    /// Solves P2 for weighted observations with the given start policy.
    pub fn estimate_observations(
        &self,
        obs: &[Observation],
        start: StartKind,
        previous: Option<Point>,
    ) -> Result<Estimate> {
        self.solve(&Problem::ranges(obs, start, previous))
    }

    /// Solves one P2 problem (as [`WlsEstimator::estimate_observations`] does). With bearings,
    /// the runs are those of the range-and-bearing WLS (module `bearing`).
    pub fn solve(&self, problem: &Problem) -> Result<Estimate> {
        let s = self.settings();
        if !problem.bearings.is_empty() {
            return bearing::solve(self, &s, problem);
        }
        let mut starts = Vec::with_capacity(self.max_starts());
        self.push_starts(&s, problem, &mut starts)?;
        let mut runs = Vec::with_capacity(starts.len());
        lockstep::run_all(&s, problem.obs, &starts, &mut runs);
        best_of(runs)
    }

    /// [`WlsEstimator::solve`] for many problems at once, with the same result for each, bit
    /// for bit: the Gauss-Newton runs of all of them share the rounds of one lock-step batch
    /// (per number of observations), so that the rounds stay full.
    pub fn estimate_batch(&self, problems: &[Problem]) -> Vec<Result<Estimate>> {
        let s = self.settings();
        // the starts of every problem, one after the other
        let mut all_starts = Vec::with_capacity(problems.len() * self.max_starts());
        let spans: Vec<Result<Range<usize>>> = problems
            .iter()
            .map(|p| {
                let from = all_starts.len();
                self.push_starts(&s, p, &mut all_starts)?;
                Ok(from..all_starts.len())
            })
            .collect();
        // a problem without starts has no estimate, as in `solve`; problems with bearings are
        // solved one by one (their runs are not the lock-step ones)
        let mut estimates: Vec<Result<Estimate>> = spans
            .iter()
            .zip(problems)
            .map(|(span, p)| match span {
                Err(e) => Err(e.clone()),
                Ok(_) if !p.bearings.is_empty() => self.solve(p),
                Ok(_) => best_of([]),
            })
            .collect();
        // one lock-step batch per number of observations
        let mut solvable: Vec<(usize, Range<usize>)> = spans
            .iter()
            .enumerate()
            .filter(|(i, _)| problems[*i].bearings.is_empty())
            .filter_map(|(i, span)| Some((i, span.as_ref().ok()?.clone())))
            .collect();
        solvable.sort_by_key(|(i, _)| problems[*i].obs.len());
        let (mut solves, mut runs) = (Vec::new(), Vec::new());
        for group in solvable.chunk_by(|(a, _), (b, _)| problems[*a].obs.len() == problems[*b].obs.len()) {
            solves.clear();
            solves.extend(
                group
                    .iter()
                    .map(|(i, span)| Solve { obs: problems[*i].obs, starts: &all_starts[span.clone()] }),
            );
            lockstep::run_batch(&s, &solves, &mut runs);
            let mut rest = &runs[..];
            for (i, span) in group {
                let (mine, others) = rest.split_at(span.len());
                estimates[*i] = best_of(mine.iter().copied());
                rest = others;
            }
        }
        estimates
    }

    /// The most starts a problem has: the linearised LS solution, the previous estimate, the
    /// centroid and the grid.
    fn max_starts(&self) -> usize {
        3 + (self.params.grid as usize).pow(2)
    }

    /// Appends the Gauss-Newton starts of a problem to `starts`, in the order of docs/model.md and
    /// projected as `s` projects.
    ///
    /// With bearings (module `bearing`) two measurements of any kind suffice, the centroid is
    /// that of every anchor, and the multi-start set ends with the polar points
    /// `s + d̂ (cos θ, sin θ)` of each bearing candidate whose anchor also reports a range.
    fn push_starts(&self, s: &lockstep::Settings, problem: &Problem, starts: &mut Vec<Point>) -> Result<()> {
        let Problem { obs, start, previous, bearings, .. } = *problem;
        if bearings.is_empty() && obs.len() < 2 {
            return Err(Error::InvalidReport(format!(
                "{} range report(s): at least 2 are needed for a position (3 for a unique one)",
                obs.len()
            )));
        }
        if obs.len() + bearings.len() < 2 {
            return Err(Error::InvalidReport(format!(
                "{} range and {} bearing report(s): at least 2 measurements are needed for a position",
                obs.len(),
                bearings.len()
            )));
        }
        let anchors = obs.iter().map(|o| o.anchor).chain(bearings.iter().map(|b| b.anchor));
        let centroid = Point::centroid(anchors).unwrap_or(self.area.centre());
        let from = starts.len();
        match (start, previous) {
            (StartKind::AreaCentre, _) => starts.push(self.area.centre()),
            (StartKind::Centroid, _) => starts.push(centroid),
            (StartKind::LinearLs, _) => starts.push(linearised_ls(obs).unwrap_or(centroid)),
            (StartKind::Previous, Some(p)) => starts.push(p),
            (StartKind::MultiStart | StartKind::Previous, previous) => {
                starts.extend(linearised_ls(obs));
                starts.extend(previous);
                starts.push(centroid);
                starts.extend(self.area.grid(self.params.grid));
                starts.extend(bearing::polar_starts(problem));
            }
        }
        for q in &mut starts[from..] {
            *q = s.project_point(*q);
        }
        Ok(())
    }

    /// One Gauss-Newton run (eqs. 15-17) from `start`.
    ///
    /// With [`EstimatorParams::clip_to_area`] every iterate is projected on the area; with
    /// [`EstimatorParams::line_search`] a step that raises the cost is halved (up to
    /// [`MAX_HALVINGS`] times; a point where no halving descends is stationary and counts as
    /// converged). Convergence is ‖q^(i+1) − q^(i)‖ ≤ ε (eq. 17's criterion).
    pub fn run(&self, obs: &[Observation], start: Point) -> Run {
        let s = self.settings();
        lockstep::reference::run(&s, obs, s.project_point(start))
    }

    /// Gauss-Newton runs from every start, in start order: the runs of [`WlsEstimator::run`]
    /// from each start, bit for bit, computed 32 at a time in lock-step (module `lockstep`).
    pub fn run_all(&self, obs: &[Observation], starts: &[Point]) -> Vec<Run> {
        let s = self.settings();
        let projected: Vec<Point> = starts.iter().map(|&p| s.project_point(p)).collect();
        let mut out = Vec::with_capacity(starts.len());
        lockstep::run_all(&s, obs, &projected, &mut out);
        out
    }

    fn settings(&self) -> lockstep::Settings {
        lockstep::Settings::new(&self.params, self.area, ESCAPE_DIAGONALS)
    }
}

/// The WLS cost and the normal equations of eq. (16) at one point, from one pass over the
/// observations (the line search needs the cost where the next step needs the Jacobian).
#[derive(Debug, Clone, Copy)]
struct Linearisation {
    /// Σ w_n (‖q − s_n‖ − d̂_n)².
    cost: f64,
    /// HᵀWH.
    a: Sym2,
    /// HᵀW e.
    b: Point,
}

impl Linearisation {
    #[inline]
    fn at(obs: &[Observation], q: Point) -> Self {
        let mut lin = Linearisation { cost: 0.0, a: Sym2::default(), b: Point::default() };
        for o in obs {
            let v = q - o.anchor;
            let d = v.norm();
            lin.cost += o.weight * (d - o.range).powi(2);
            let r = d.max(MIN_JACOBIAN_RANGE_M);
            let u = v * (1.0 / r);
            lin.a.add_rank_one(o.weight, u);
            lin.b = lin.b + u * (o.weight * (o.range - r));
        }
        lin
    }

    /// Eq. (16), or `None` when HᵀWH is singular (det ≤ tol · a₁₁ a₂₂).
    #[inline]
    fn step(&self, tol: f64) -> Option<Point> {
        let det = self.a.det();
        (det > tol * self.a.xx * self.a.yy && det > 0.0).then(|| self.a.solve_with_det(self.b, det))
    }
}

/// Step halvings tried by the line search before a point is declared stationary.
pub const MAX_HALVINGS: i32 = 20;

/// The lowest-cost run of `runs`, the first one of equal lowest cost.
fn best_of(runs: impl IntoIterator<Item = Run>) -> Result<Estimate> {
    let mut tracker = Best::default();
    for run in runs {
        tracker.offer(run);
    }
    tracker.finish()
}

/// The lowest-cost run seen so far (first one wins ties).
#[derive(Default)]
struct Best {
    best: Option<Run>,
    starts: u32,
    singular: u32,
}

impl Best {
    fn offer(&mut self, run: Run) {
        self.starts += 1;
        if run.stop == StopReason::Singular {
            self.singular += 1;
        }
        if self.best.is_none_or(|b| run.cost < b.cost) {
            self.best = Some(run);
        }
    }

    fn finish(self) -> Result<Estimate> {
        let best = self.best.ok_or_else(|| Error::SingularGeometry("no Gauss-Newton start".into()))?;
        Ok(Estimate { best, starts: self.starts, singular_starts: self.singular, alternative: None })
    }
}

/// Divides the weights `R_n / d̂_n⁶` by the largest. When that largest over- or underflows
/// (ranges far from metres), the same relative weights are computed as ratios,
/// `(R_n / R_max) · (d̂_min / d̂_n)⁶`, which cannot overflow.
fn normalise_weights(obs: &mut [Observation], reports: &[RangeReport]) {
    let max = obs.iter().map(|o| o.weight).fold(0.0, f64::max);
    if max > 0.0 && max.is_finite() {
        for o in obs.iter_mut() {
            o.weight /= max;
        }
        return;
    }
    let d_min = obs.iter().map(|o| o.range).fold(f64::INFINITY, f64::min);
    let s_max = reports.iter().map(|r| r.samples).max().unwrap_or(1) as f64;
    for (o, r) in obs.iter_mut().zip(reports) {
        o.weight = (r.samples as f64 / s_max) * (d_min / o.range).powi(6);
    }
}

/// Eq. (16): the Gauss-Newton step at `q`, or `None` when HᵀWH is singular
/// (det ≤ tol · a₁₁ a₂₂, a relative threshold).
pub fn gauss_newton_step(obs: &[Observation], q: Point, tol: f64) -> Option<Point> {
    Linearisation::at(obs, q).step(tol)
}

/// The P2 cost Σ w_n (‖q − s_n‖ − d̂_n)², as the estimator computes it ([`Run::cost`]).
pub fn wls_cost(obs: &[Observation], q: Point) -> f64 {
    Linearisation::at(obs, q).cost
}

/// Linearised LS: subtracting the equation of the most reliable anchor r from the others,
/// `2 (s_i − s_r)ᵀ q = d̂_r² − d̂_i² + ‖s_i‖² − ‖s_r‖²`, solved in the weighted LS sense.
pub fn linearised_ls(obs: &[Observation]) -> Option<Point> {
    let r = obs.iter().enumerate().max_by(|a, b| a.1.weight.total_cmp(&b.1.weight))?.0;
    let reference = obs[r];
    let mut a = Sym2::default();
    let mut b = Point::default();
    for (i, o) in obs.iter().enumerate() {
        if i == r {
            continue;
        }
        let g = (o.anchor - reference.anchor) * 2.0;
        let rhs = reference.range.powi(2) - o.range.powi(2) + o.anchor.norm_sq() - reference.anchor.norm_sq();
        a.add_rank_one(o.weight, g);
        b = b + g * (o.weight * rhs);
    }
    let det = a.det();
    let q = (det > 1e-12 * a.xx * a.yy && det > 0.0).then(|| a.solve_with_det(b, det))?;
    q.is_finite().then_some(q)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn exact_reports(aps: &[Point], target: Point) -> Vec<RangeReport> {
        aps.iter().enumerate().map(|(ap, &s)| RangeReport::rss(ap, s.distance(target), 168)).collect()
    }

    fn estimator() -> WlsEstimator {
        WlsEstimator::new(EstimatorParams::default(), Area::new(200.0, 200.0))
    }

    #[test]
    fn noise_free_multistart_recovers_the_target() {
        let aps = [Point::new(20.0, 30.0), Point::new(150.0, 60.0), Point::new(90.0, 180.0)];
        let target = Point::new(101.3, 77.7);
        let e = estimator().estimate(&aps, &exact_reports(&aps, target), None).unwrap();
        assert!(e.position().distance(target) < 1e-6, "{:?}", e.position());
        assert_eq!(e.best.stop, StopReason::Converged);
        assert_eq!(e.starts, 1 + 1 + 25);
    }

    #[test]
    fn a_batch_of_problems_is_solved_as_each_one_alone() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(5);
        let estimator = estimator();
        // 2-5 observations (so several lock-step batches), noisy, every start policy, with and
        // without a previous estimate, and problems that are errors
        let sets: Vec<Vec<Observation>> = (0..120)
            .map(|i| {
                let target = Point::new(rng.random_range(0.0..200.0), rng.random_range(0.0..200.0));
                (0..[2, 3, 3, 4, 5, 1, 0][i % 7])
                    .map(|_| {
                        let anchor = Point::new(rng.random_range(0.0..200.0), rng.random_range(0.0..200.0));
                        let range = anchor.distance(target) + rng.random_range(-3.0..3.0f64);
                        Observation {
                            anchor,
                            range: range.abs().max(1e-3),
                            weight: rng.random_range(1e-3..1.0),
                        }
                    })
                    .collect()
            })
            .collect();
        let kinds = [StartKind::MultiStart, StartKind::Previous, StartKind::Centroid, StartKind::LinearLs];
        let problems: Vec<Problem> = sets
            .iter()
            .enumerate()
            .map(|(i, obs)| {
                Problem::ranges(
                    obs,
                    kinds[i % kinds.len()],
                    (i % 3 != 0).then(|| Point::new(10.0 * (i % 20) as f64, 150.0)),
                )
            })
            .collect();
        let batch = estimator.estimate_batch(&problems);
        assert_eq!(batch.len(), problems.len());
        for (p, got) in problems.iter().zip(&batch) {
            let alone = estimator.solve(p);
            assert_eq!(got, &alone, "{p:?}");
            if let (Ok(a), Ok(b)) = (got, &alone) {
                assert_eq!(a.position().x.to_bits(), b.position().x.to_bits());
                assert_eq!(a.position().y.to_bits(), b.position().y.to_bits());
            }
        }
        assert!(batch.iter().filter(|r| r.is_err()).count() >= 30);
    }

    #[test]
    fn linearised_ls_is_exact_without_noise() {
        let aps =
            [Point::new(0.0, 0.0), Point::new(100.0, 0.0), Point::new(0.0, 100.0), Point::new(70.0, 90.0)];
        let target = Point::new(33.0, 44.0);
        let mut obs = Vec::new();
        WlsEstimator::observations(&aps, &exact_reports(&aps, target), &mut obs).unwrap();
        let q = linearised_ls(&obs).unwrap();
        assert!(q.distance(target) < 1e-9);
    }

    #[test]
    fn single_start_can_land_in_a_mirror() {
        // APs nearly on a line: the mirror image of the target across it fits the ranges
        // almost as well; from a start on the mirror side GN converges there.
        let aps = [Point::new(0.0, 100.0), Point::new(100.0, 101.0), Point::new(200.0, 100.0)];
        let target = Point::new(120.0, 150.0);
        let reports = exact_reports(&aps, target);
        let mut p = EstimatorParams { start: StartKind::Previous, ..Default::default() };
        p.clip_to_area = false;
        let e = WlsEstimator::new(p, Area::new(200.0, 200.0));
        let mirror = e.estimate(&aps, &reports, Some(Point::new(120.0, 40.0))).unwrap();
        assert!(mirror.position().y < 100.0, "{:?}", mirror.position());
        let global = estimator().estimate(&aps, &reports, Some(Point::new(120.0, 40.0))).unwrap();
        assert!(global.position().distance(target) < 1e-6);
    }

    #[test]
    fn bad_reports_are_rejected() {
        let aps = [Point::new(0.0, 0.0), Point::new(1.0, 0.0), Point::new(0.0, 1.0)];
        let mut r = exact_reports(&aps, Point::new(3.0, 3.0));
        r[1].range_m = f64::NAN;
        assert!(matches!(estimator().estimate(&aps, &r, None), Err(Error::InvalidReport(_))));
        r[1].range_m = 1.0;
        r[2].ap = 7;
        assert!(matches!(estimator().estimate(&aps, &r, None), Err(Error::InvalidReport(_))));
        assert!(estimator().estimate(&aps, &r[..1], None).is_err());
    }

    #[test]
    fn the_cost_of_a_run_is_the_p2_cost_at_its_end() {
        let aps = [Point::new(20.0, 30.0), Point::new(150.0, 60.0), Point::new(90.0, 180.0)];
        let mut reports = exact_reports(&aps, Point::new(101.3, 77.7));
        reports[0].range_m += 3.0;
        let mut obs = Vec::new();
        WlsEstimator::observations(&aps, &reports, &mut obs).unwrap();
        let run = estimator().run(&obs, Point::new(10.0, 190.0));
        assert_eq!(wls_cost(&obs, run.position).to_bits(), run.cost.to_bits());
        assert!(run.cost > 0.0);
    }

    #[test]
    fn collinear_anchors_through_the_iterate_are_singular() {
        let obs: Vec<Observation> = [0.0, 10.0, 20.0]
            .iter()
            .map(|&x| Observation { anchor: Point::new(x, 0.0), range: 5.0, weight: 1.0 })
            .collect();
        assert_eq!(gauss_newton_step(&obs, Point::new(50.0, 0.0), 1e-14), None);
        let run = estimator().run(&obs, Point::new(50.0, 0.0));
        assert_eq!(run.stop, StopReason::Singular);
        assert!(run.position.is_finite() && run.cost.is_finite());
    }
}
