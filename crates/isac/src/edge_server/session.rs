//! A run of a method driven by its caller one sensing occasion at a time: the edge server's
//! side of Algorithm 1 as a state machine ([`Phase`]), with the world and the P2 solve outside;
//! and the runs an [`EdgeServer`] starts ([`EdgeServer::run`], [`EdgeServer::session`]).

use super::diagnostics::Diagnostics;
use super::method::{Method, OccasionFusion, Planning};
use super::nlos::{self, Fit, Start};
use super::outcome::{IterationTrace, Outcome, Step};
use super::server::EdgeServer;
use crate::error::{Error, Result};
use crate::estimation::{BearingObservation, Estimate, Observation, Problem, StopReason};
use crate::geometry::{Point, Sym2};
use crate::params::{FirstSubset, ReportFusion, StartKind};
use crate::report::{RangeReport, RangeSource, SensingPlan};
use crate::selection::{Candidates, Selection};
use rand::Rng;

/// The runs of a method on an edge server.
impl<'a> EdgeServer<'a> {
    /// Runs `method` with budget `j_max` against `world`; `rng` draws the random subsets.
    /// With `record`, every iteration's plan, reports, estimate and selection are kept.
    ///
    /// The plain loop over a [`Session`]: sense, solve P2, conclude the iteration.
    pub fn run<W: RangeSource, R: Rng>(
        &self,
        method: &Method,
        j_max: u32,
        world: &mut W,
        rng: &mut R,
        record: bool,
    ) -> Result<Outcome> {
        let mut session = self.session(method, j_max, rng, record)?;
        while let Some(problem) = session.observe(world)? {
            let estimate = self.estimator.solve(&problem)?;
            session.conclude(estimate, rng)?;
        }
        Ok(session.finish())
    }

    /// A run of `method` with budget `j_max` that its caller drives one sensing occasion at
    /// a time; `rng` draws S^(0) now (and later random subsets, passed to
    /// [`Session::conclude`]).
    pub fn session<R: Rng>(
        &self,
        method: &'a Method,
        j_max: u32,
        rng: &mut R,
        record: bool,
    ) -> Result<Session<'a>> {
        self.session_from(method, j_max, None, None, rng, record)
    }

    /// [`EdgeServer::session`] that starts from a tracker's prediction (docs/tracking.md):
    /// `start` is taken as the previous estimate (P2's warm start and multi-start use it) and,
    /// for a method that plans by WGDOP, S^(0) is the WGDOP choice there instead of a random
    /// subset (a random one when none is feasible); `prior` (1/m²) joins every selection of
    /// the run, which then minimises tr((P + Σ_n J_n)⁻¹). Without either it is
    /// [`EdgeServer::session`].
    pub fn session_from<R: Rng>(
        &self,
        method: &'a Method,
        j_max: u32,
        start: Option<Point>,
        prior: Option<Sym2>,
        rng: &mut R,
        record: bool,
    ) -> Result<Session<'a>> {
        Session::start(*self, method, j_max, start, prior, rng, record)
    }
}

/// Where a session stands between its caller's calls.
#[derive(Debug, Clone, PartialEq)]
enum Phase {
    /// The plan of the next occasion is out; its reports are not in.
    Planned,
    /// The plan's reports are in and turned into the P2 problem; its estimate is not.
    Sensed {
        /// The occasion's degenerate events so far (with those of drawing its subset).
        diagnostics: Diagnostics,
        /// The plan that was sensed (recorded runs only).
        plan: Option<SensingPlan>,
    },
    /// The run is over: its budget is used, the subset repeated or none was feasible.
    Done,
}

/// The reports of a run.
#[derive(Default)]
struct Reports {
    /// The latest occasion's.
    latest: Vec<RangeReport>,
    /// Every occasion's so far (kept with `estimator.fuse = "all"`).
    all: Vec<RangeReport>,
}

impl Reports {
    /// The reports an occasion's solve fuses: the latest occasion's, or every occasion's so
    /// far (`estimator.fuse = "all"`, docs/beyond.md).
    fn fused(&self, fuse: ReportFusion) -> &[RangeReport] {
        match fuse {
            ReportFusion::Latest => &self.latest,
            ReportFusion::All => &self.all,
        }
    }
}

/// Reusable buffers of one run.
#[derive(Default)]
struct Scratch {
    reports: Reports,
    observations: Vec<Observation>,
    bearings: Vec<BearingObservation>,
    /// The factor from relative WLS cost to χ² of the current observations.
    chi2_scale: f64,
    candidates: Candidates,
}

/// One run of a method, driven by its caller one sensing occasion at a time: the edge
/// server's side of Algorithm 1, with the world and the P2 solve outside. Per occasion:
/// [`Session::observe`] has the world carry out the plan and turns its reports into a P2
/// [`Problem`]; the caller solves it ([`WlsEstimator::solve`], or many
/// sessions' problems at once with [`WlsEstimator::estimate_batch`]: the same estimates);
/// [`Session::conclude`] takes the estimate, fuses it and plans the next occasion.
/// [`EdgeServer::run`] is this loop for one session.
///
/// ```
/// use isac::edge_server::{Method, ServerModel};
/// use isac::geometry::Point;
/// use isac::report::{RangeReport, RangeSource, SensingPlan};
/// use isac::scenario::Scenario;
/// use rand::SeedableRng;
///
/// /// Exact ranges to a target at (83, 121) m.
/// struct Exact<'a>(&'a [Point]);
/// impl RangeSource for Exact<'_> {
///     fn sense(&mut self, plan: &SensingPlan, out: &mut Vec<RangeReport>) -> isac::Result<()> {
///         for &ap in &plan.subset {
///             let range_m = self.0[ap].distance(Point::new(83.0, 121.0));
///             out.push(RangeReport::rss(ap, range_m, 168));
///         }
///         Ok(())
///     }
/// }
///
/// let aps: Vec<Point> = (0..16)
///     .map(|i| Point::new(20.0 + 50.0 * (i % 4) as f64, 15.0 + 55.0 * (i / 4) as f64 + (i % 3) as f64))
///     .collect();
/// // the paper's edge server (K = 3, branch-and-bound, eCRLB weights), built from its scenario
/// let model = ServerModel::new(&Scenario::default())?;
/// let server = model.server(&aps, &[]);
/// let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
/// let method = Method::proposed(1);
/// let mut session = server.session(&method, 10, &mut rng, false)?;
/// let mut world = Exact(&aps);
/// while let Some(problem) = session.observe(&mut world)? {
///     let estimate = model.estimator.solve(&problem)?;
///     session.conclude(estimate, &mut rng)?;
/// }
/// let outcome = session.finish();
/// assert!(outcome.estimate.distance(Point::new(83.0, 121.0)) < 1e-6);
/// assert_eq!(outcome.converged_at, Some(2));
/// # Ok::<(), isac::Error>(())
/// ```
pub struct Session<'s> {
    server: EdgeServer<'s>,
    method: &'s Method,
    occasions: u32,
    record: bool,
    phase: Phase,
    /// The plan of the next sensing occasion.
    plan: SensingPlan,
    /// The subset sensed before the current one (two-subset cycles).
    before: Option<Vec<usize>>,
    /// The last WLS estimate.
    previous: Option<Point>,
    /// The last estimate was ambiguous.
    previous_ambiguous: bool,
    /// Sum of the estimates so far (mean fusion).
    sum: Point,
    /// Degenerate events to charge to the next occasion (drawing its subset).
    pending: Diagnostics,
    /// The APs whose ranges were set aside so far (avoided by LOS-aware selection).
    avoided: Vec<usize>,
    /// The multipath variance of each AP's latest report that gave one, m² (with
    /// `selection.reported_multipath`, the selection weighs those APs by it).
    reported_multipath: Vec<(usize, f64)>,
    /// A tracker's information about the position, 1/m², common to every subset the run
    /// selects (docs/tracking.md); `None`: the paper's selection.
    prior: Option<Sym2>,
    /// The estimate the last [`Session::conclude`] ended with (after `estimator.nlos`).
    last_estimate: Option<Estimate>,
    /// The covariance of the last fix (m², its information's inverse inflated by the fit's
    /// χ² per degree of freedom when above 1), which map-aware selection takes the estimate's
    /// uncertainty from (docs/hall.md).
    map_cov: Option<Sym2>,
    scratch: Scratch,
    out: Outcome,
}

impl<'s> Session<'s> {
    /// The session of [`EdgeServer::session_from`]: S^(0) is the WGDOP choice at `start` for a
    /// method that plans by WGDOP (with `prior` in every selection), else (or when none is
    /// feasible) a random subset drawn from `rng`.
    pub(super) fn start<R: Rng>(
        server: EdgeServer<'s>,
        method: &'s Method,
        j_max: u32,
        start: Option<Point>,
        prior: Option<Sym2>,
        rng: &mut R,
        record: bool,
    ) -> Result<Self> {
        let occasions = method.max_occasions(j_max);
        let mut session = Session {
            server,
            method,
            occasions,
            record,
            phase: if occasions == 0 { Phase::Done } else { Phase::Planned },
            plan: SensingPlan { subset: Vec::new(), rbs_per_ap: method.rbs_per_occasion(j_max) },
            before: None,
            previous: start,
            previous_ambiguous: false,
            sum: Point::default(),
            pending: Diagnostics::default(),
            avoided: Vec::new(),
            reported_multipath: Vec::new(),
            prior,
            last_estimate: None,
            map_cov: None,
            scratch: Scratch::default(),
            out: Outcome {
                estimate: Point::default(),
                iterations: 0,
                converged_at: None,
                cycled_at: None,
                steps: Vec::with_capacity(occasions as usize),
                diagnostics: Diagnostics::default(),
                trace: Vec::new(),
            },
        };
        let planned = match (start, method.planning) {
            (Some(q), Planning::Wgdop) => match session.select_at(q) {
                Ok(sel) => Some(sel.subset),
                Err(Error::NoFeasibleSubset(_)) => None,
                Err(e) => return Err(e),
            },
            (None, Planning::Wgdop) => session.first_subset()?,
            _ => None,
        };
        session.plan.subset = match planned {
            Some(subset) => subset,
            None => server.random_subset(rng, &mut session.pending)?,
        };
        Ok(session)
    }

    /// S^(0) of a method that plans by WGDOP when `selection.first` is not the paper's random
    /// subset (docs/hall.md): the coverage subset of the floor plan, or the WGDOP choice at the
    /// oracle's true position (a bound); `None` for a random one (also when the coverage
    /// subset is collinear or there is no plan).
    fn first_subset(&mut self) -> Result<Option<Vec<usize>>> {
        let server = self.server;
        match server.map_use.first {
            FirstSubset::Random => Ok(None),
            FirstSubset::Coverage => Ok(server.map.and_then(|m| {
                m.coverage_subset(server.aps, server.k, server.weights.array.is_some(), server.full_rank_tol)
            })),
            FirstSubset::Truth => match server.oracle_start.map(|q| self.select_at(q)) {
                Some(Ok(sel)) => Ok(Some(sel.subset)),
                Some(Err(Error::NoFeasibleSubset(_))) | None => Ok(None),
                Some(Err(e)) => Err(e),
            },
        }
    }

    /// The plan of the next sensing occasion, or `None` when the run is over.
    pub fn plan(&self) -> Option<&SensingPlan> {
        (self.phase != Phase::Done).then_some(&self.plan)
    }

    /// Where the occasion's P2 starts: from the previous estimate for a warm-started method
    /// (Benchmark 3) once there is one, else where the estimator starts.
    fn start_kind(&self) -> StartKind {
        if self.method.warm_start && self.previous.is_some() {
            StartKind::Previous
        } else {
            self.server.estimator.params.start
        }
    }

    /// The reports the occasion's solve fuses ([`Reports::fused`]).
    fn fused_reports(&self) -> &[RangeReport] {
        self.scratch.reports.fused(self.server.estimator.params.fuse)
    }

    /// Has `world` carry out the next plan and returns the P2 problem of its reports, or
    /// `None` (and senses nothing) when the run is over. Until [`Session::conclude`] takes its
    /// estimate, it returns the same problem again without sensing.
    pub fn observe<W: RangeSource>(&mut self, world: &mut W) -> Result<Option<Problem<'_>>> {
        match self.phase {
            Phase::Done => return Ok(None),
            Phase::Planned => self.sense(world)?,
            Phase::Sensed { .. } => {}
        }
        let scratch = &self.scratch;
        Ok(Some(Problem {
            obs: &scratch.observations,
            start: self.start_kind(),
            previous: self.previous,
            bearings: &scratch.bearings,
            chi2_scale: scratch.chi2_scale,
        }))
    }

    /// Senses the current plan and turns the fused reports into observations. Nothing of the
    /// session changes unless the reports are taken: a source's error or a refused report
    /// leaves the occasion to be sensed again.
    fn sense<W: RangeSource>(&mut self, world: &mut W) -> Result<()> {
        let (scratch, fuse) = (&mut self.scratch, self.server.estimator.params.fuse);
        let reports = &mut scratch.reports;
        reports.latest.clear();
        world.sense(&self.plan, &mut reports.latest)?;
        let weights = &self.server.weights;
        weights.check_reports(&reports.latest)?;
        let kept = reports.all.len();
        if fuse == ReportFusion::All {
            reports.all.extend_from_slice(&reports.latest);
        }
        let (obs, bearings) = (&mut scratch.observations, &mut scratch.bearings);
        match weights.fill_observations(self.server.aps, reports.fused(fuse), obs, bearings) {
            Ok(chi2_scale) => scratch.chi2_scale = chi2_scale,
            Err(e) => {
                reports.all.truncate(kept);
                return Err(e);
            }
        }
        let mut diagnostics = std::mem::take(&mut self.pending);
        diagnostics.floored_reports += reports.latest.iter().filter(|r| r.floored).count() as u32;
        let plan = self.record.then(|| self.plan.clone());
        self.phase = Phase::Sensed { diagnostics, plan };
        Ok(())
    }

    /// Takes the estimate of the problem that [`Session::observe`] returned: records the
    /// iteration, fuses, and plans the next occasion (the WGDOP choice, or a random subset
    /// drawn from `rng`) or stops.
    pub fn conclude<R: Rng>(&mut self, est: Estimate, rng: &mut R) -> Result<()> {
        // (an error after this leaves the occasion to be sensed again)
        let (mut diag, sensed) = match std::mem::replace(&mut self.phase, Phase::Planned) {
            Phase::Sensed { diagnostics, plan } => (diagnostics, plan),
            other => {
                self.phase = other;
                return Err(Error::invalid(
                    "estimate",
                    "Session::conclude",
                    "must answer the problem of a Session::observe",
                ));
            }
        };
        let (est, excluded) = self.handle_blocked(est)?;
        if self.server.map_use.selection && self.server.map.is_some() {
            self.map_cov = self.fix_covariance(&est, &excluded)?;
        }
        self.last_estimate = Some(est);
        if self.server.weights.selection_multipath {
            for r in &self.scratch.reports.latest {
                let Some(f) = r.features else { continue };
                match self.reported_multipath.iter_mut().find(|(ap, _)| *ap == r.ap) {
                    Some(entry) => entry.1 = f.multipath_variance_m2,
                    None => self.reported_multipath.push((r.ap, f.multipath_variance_m2)),
                }
            }
        }
        for &ap in &excluded {
            if !self.avoided.contains(&ap) {
                self.avoided.push(ap);
            }
        }
        diag.excluded_reports += excluded.len() as u32;
        diag.singular_starts += est.singular_starts;
        if est.best.stop != StopReason::Converged {
            diag.wls_not_converged += 1;
        }
        let j = self.out.iterations + 1;
        let (position, ambiguous) = self.resolve(&est);
        diag.ambiguous_estimates += u32::from(ambiguous);
        self.previous = Some(position);
        self.previous_ambiguous = ambiguous;
        self.sum = self.sum + position;
        let fused = match self.method.fusion {
            OccasionFusion::Last => position,
            OccasionFusion::MeanOfIterations => self.sum * (1.0 / j as f64),
        };
        self.out.iterations = j;
        let subset = self.plan.subset.clone();
        let (selection, stop) = match self.method.planning {
            Planning::Wgdop => self.next_by_wgdop(position, j, &mut diag)?,
            Planning::RandomEachIteration if j < self.occasions => {
                let next = self.server.random_subset(rng, &mut self.pending)?;
                self.before = Some(std::mem::replace(&mut self.plan.subset, next));
                (None, false)
            }
            Planning::RandomEachIteration | Planning::SingleShot => (None, false),
        };
        let out = &mut self.out;
        out.diagnostics.add(&diag);
        out.diagnostics.ambiguous_final = u32::from(ambiguous);
        out.steps.push(Step { subset, estimate: position, fused, ambiguous, excluded, diagnostics: diag });
        out.estimate = fused;
        if let Some(plan) = sensed {
            let reports = self.scratch.reports.latest.clone();
            out.trace.push(IterationTrace { plan, reports, estimate: est, selection });
        }
        if stop || j >= self.occasions {
            self.phase = Phase::Done;
        }
        Ok(())
    }

    /// The estimate's position, resolved against the run's earlier estimates: an ambiguous
    /// estimate (docs/angles.md) is resolved by an earlier unambiguous one, the solution nearer
    /// to it taken; with none, it is flagged (the second value).
    fn resolve(&self, est: &Estimate) -> (Point, bool) {
        match (est.alternative, self.previous) {
            (None, _) => (est.position(), false),
            (Some(alt), Some(prev)) if !self.previous_ambiguous => {
                let nearer =
                    if alt.distance(prev) < est.position().distance(prev) { alt } else { est.position() };
                (nearer, false)
            }
            (Some(_), _) => (est.position(), true),
        }
    }

    /// The handling of blocked links (`estimator.nlos`, `estimator.los_ratio_min`;
    /// [`super::nlos`]) on the estimate of the current observations: the estimate it ends
    /// with, and the APs of the reports it set aside.
    fn handle_blocked(&self, est: Estimate) -> Result<(Estimate, Vec<usize>)> {
        let (params, weights) = (&self.server.estimator.params, &self.server.weights);
        let map = self.server.map.filter(|_| self.server.map_use.exclusion);
        if !nlos::active(params) && map.is_none() {
            return Ok((est, Vec::new()));
        }
        let scratch = &self.scratch;
        let reports = self.fused_reports();
        let (obs, bearings) = (&scratch.observations, &scratch.bearings);
        let fit = Fit::new(self.server.estimator, weights, reports, obs, bearings, scratch.chi2_scale)?;
        let start = Start { kind: self.start_kind(), previous: self.previous };
        let aps = self.server.aps;
        let visible = |ap: usize, q: Point| map.is_none_or(|m| m.visible(aps[ap], q));
        let visible: Option<&dyn Fn(usize, Point) -> bool> =
            if map.is_some() { Some(&visible) } else { None };
        nlos::handle(params, &fit, reports, est, start, visible)
    }

    /// The covariance of the fix `est` of the fused reports but the `excluded` APs' (m²): the
    /// inverse of their information at it, times the fit's χ² per degree of freedom when that
    /// is above 1 (reports that disagree with their variances widen the region where the
    /// target may be); `None` when the information is singular.
    fn fix_covariance(&self, est: &Estimate, excluded: &[usize]) -> Result<Option<Sym2>> {
        let kept: Vec<&RangeReport> =
            self.fused_reports().iter().filter(|r| !excluded.contains(&r.ap)).collect();
        let q = est.position();
        let info = self.server.weights.reports_information(self.server.aps, kept.iter().copied(), q)?;
        let per = if self.scratch.bearings.is_empty() { 1 } else { 2 };
        let dof = (per * kept.len()).saturating_sub(2);
        let chi2 = est.best.cost * self.scratch.chi2_scale;
        let inflation = if dof > 0 && chi2.is_finite() { (chi2 / dof as f64).max(1.0) } else { 1.0 };
        Ok(info.spd_inverse().map(|c| c.scaled(inflation)))
    }

    /// The candidates at `q` with the run's prior, and the WGDOP choice among them.
    fn select_at(&mut self, q: Point) -> Result<Selection> {
        let (server, rbs) = (&self.server, self.plan.rbs_per_ap);
        let c = &mut self.scratch.candidates;
        server.candidates(q, rbs, c)?;
        server.apply_prior(c, self.prior, rbs)?;
        // map-aware selection weighs each candidate by its predicted visibility from q
        let map = server.map.filter(|_| server.map_use.selection);
        if let Some(map) = map {
            map.weigh(c, server.aps, q, self.map_cov);
        }
        // LOS-aware selection avoids the APs whose ranges were set aside earlier in the run
        if server.weights.los_law.is_some() || map.is_some() {
            nlos::avoid_set_aside(c, &self.avoided);
        }
        if server.weights.selection_multipath {
            server.weights.add_reported_multipath(c, server.aps, q, &self.reported_multipath);
        }
        server.selector.select(c, server.k, server.full_rank_tol)
    }

    /// Algorithm 1's next subset: the WGDOP argmin at `estimate`. Returns the selection and
    /// whether the run stops (the subset repeated, or none is feasible).
    fn next_by_wgdop(
        &mut self,
        estimate: Point,
        j: u32,
        diag: &mut Diagnostics,
    ) -> Result<(Option<Selection>, bool)> {
        let sel = match self.select_at(estimate) {
            Ok(sel) => sel,
            Err(Error::NoFeasibleSubset(_)) => {
                diag.no_feasible_subset += 1;
                return Ok((None, true));
            }
            Err(e) => return Err(e),
        };
        if sel.subset == self.plan.subset {
            self.out.converged_at = Some(j);
            return Ok((Some(sel), true));
        }
        if self.out.cycled_at.is_none() && self.before.as_ref() == Some(&sel.subset) {
            self.out.cycled_at = Some(j);
        }
        self.before = Some(std::mem::replace(&mut self.plan.subset, sel.subset.clone()));
        Ok((Some(sel), false))
    }

    /// Sets the tracker's information (1/m²) that the next selections add to every subset's
    /// (the EKF's, which changes with each occasion); `None` removes it.
    pub fn set_prior(&mut self, prior: Option<Sym2>) {
        self.prior = prior;
    }

    /// The reports of the occasion being processed (after [`Session::observe`]) or of the last
    /// one concluded.
    pub fn reports(&self) -> &[RangeReport] {
        &self.scratch.reports.latest
    }

    /// The Fisher information (1/m²) of the fix the last occasion ended with: Σ_n u_n u_nᵀ/σ_n²
    /// over the reports it kept (with their bearings' terms when angles are measured) at its
    /// estimate, σ_n² the variance behind each weight: the inverse of the fix's covariance
    /// (HᵀWH)⁻¹ that a loosely coupled tracker takes (docs/tracking.md). `None` before the
    /// first occasion.
    pub fn fix_information(&self) -> Result<Option<Sym2>> {
        let Some(step) = self.out.steps.last() else { return Ok(None) };
        let kept = self.fused_reports().iter().filter(|r| !step.excluded.contains(&r.ap));
        self.server.weights.reports_information(self.server.aps, kept, step.estimate).map(Some)
    }

    /// The P2 solution the last occasion ended with: the estimate given to
    /// [`Session::conclude`], or what the handling of blocked links made of it
    /// (`estimator.nlos`); `None` before the first.
    pub fn last_estimate(&self) -> Option<&Estimate> {
        self.last_estimate.as_ref()
    }

    /// The outcome of the run so far, without ending the session.
    pub fn outcome(&self) -> &Outcome {
        &self.out
    }

    /// The outcome of the run so far (of the whole run once [`Session::plan`] is `None`).
    pub fn finish(self) -> Outcome {
        self.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::edge_server::ServerModel;
    use crate::estimation::WlsEstimator;
    use crate::geometry::Area;
    use crate::params::{EstimatorParams, ReportFusion, SelectorKind};
    use crate::scenario::Scenario;
    use crate::selection::BranchAndBound;
    use crate::weights::WeightModel;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// Exact ranges to a fixed target: a world without noise.
    struct NoiseFree {
        aps: Vec<Point>,
        target: Point,
        plans: Vec<SensingPlan>,
    }

    impl RangeSource for NoiseFree {
        fn sense(&mut self, plan: &SensingPlan, out: &mut Vec<RangeReport>) -> Result<()> {
            self.plans.push(plan.clone());
            for &n in &plan.subset {
                out.push(RangeReport::rss(n, self.aps[n].distance(self.target), 168));
            }
            Ok(())
        }
    }

    fn estimator() -> WlsEstimator {
        WlsEstimator::new(EstimatorParams::default(), Area::new(200.0, 200.0))
    }

    /// The edge server over `aps` with K = 3 and the branch-and-bound selector.
    fn server<'a>(aps: &'a [Point], estimator: &'a WlsEstimator) -> EdgeServer<'a> {
        EdgeServer {
            aps,
            k: 3,
            selector: &BranchAndBound,
            full_rank_tol: 1e-12,
            estimator,
            weights: WeightModel::paper(),
            axes: &[],
            map_use: Default::default(),
            map: None,
            oracle_start: None,
        }
    }

    fn grid_aps() -> Vec<Point> {
        (0..16)
            .map(|i| Point::new(20.0 + 50.0 * (i % 4) as f64, 15.0 + 55.0 * (i / 4) as f64 + (i % 3) as f64))
            .collect()
    }

    #[test]
    fn noise_free_algorithm1_converges_on_the_target() {
        let aps = grid_aps();
        let target = Point::new(83.0, 121.0);
        for selector in [SelectorKind::BranchAndBound, SelectorKind::Exhaustive] {
            let mut scenario = Scenario::default();
            scenario.selection.selector = selector;
            let model = ServerModel::new(&scenario).unwrap();
            let server = model.server(&aps, &[]);
            let mut world = NoiseFree { aps: aps.clone(), target, plans: vec![] };
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
            let out = server.run(&Method::proposed(1), 10, &mut world, &mut rng, true).unwrap();
            assert!(out.estimate.distance(target) < 1e-6);
            // iteration 1 senses the random subset, iteration 2 the WGDOP choice, which repeats
            assert_eq!(out.converged_at, Some(2));
            assert_eq!(out.iterations, 2);
            assert_eq!(world.plans.len(), 2);
            assert_eq!(world.plans[1].subset, server.select(target).unwrap().subset);
            assert_eq!(out.trace.len(), 2);
            assert_eq!(out.trace[0].plan, world.plans[0]);
            assert_eq!(out.trace[1].plan, world.plans[1]);
        }
    }

    #[test]
    fn a_finished_session_stays_finished_and_a_refused_report_is_not_fused_later() {
        let aps = grid_aps();
        let target = Point::new(83.0, 121.0);
        let estimator = estimator();
        let server = server(&aps, &estimator);
        let method = Method::proposed(1);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mut session = server.session(&method, 10, &mut rng, false).unwrap();
        let mut world = NoiseFree { aps: aps.clone(), target, plans: vec![] };
        while let Some(problem) = session.observe(&mut world).unwrap() {
            let estimate = estimator.solve(&problem).unwrap();
            session.conclude(estimate, &mut rng).unwrap();
        }
        // the subset repeated at occasion 2: the run is over, and an estimate changes nothing
        assert_eq!(session.outcome().converged_at, Some(2));
        assert!(session.conclude(Estimate::given(target), &mut rng).is_err());
        assert!(session.plan().is_none() && session.observe(&mut world).unwrap().is_none());

        // fusing every report: an occasion refused for a report's variance is sensed again,
        // and the refused report is not among the fused ones
        let all = EstimatorParams { fuse: ReportFusion::All, ..EstimatorParams::default() };
        let estimator = WlsEstimator::new(all, Area::new(200.0, 200.0));
        let server = EdgeServer { estimator: &estimator, ..server };
        let method = Method::benchmark2();
        let mut session = server.session(&method, 4, &mut rng, false).unwrap();
        let problem = session.observe(&mut world).unwrap().unwrap();
        let estimate = estimator.solve(&problem).unwrap();
        session.conclude(estimate, &mut rng).unwrap();
        struct BadVariance;
        impl RangeSource for BadVariance {
            fn sense(&mut self, plan: &SensingPlan, out: &mut Vec<RangeReport>) -> Result<()> {
                for &n in &plan.subset {
                    out.push(RangeReport { variance_m2: Some(-1.0), ..RangeReport::rss(n, 50.0, 168) });
                }
                Ok(())
            }
        }
        assert!(matches!(session.observe(&mut BadVariance), Err(Error::InvalidReport(_))));
        let problem = session.observe(&mut world).unwrap().unwrap();
        assert_eq!(problem.obs.len(), 6);
    }

    #[test]
    fn a_session_senses_once_per_occasion_and_refuses_an_unasked_estimate() {
        let aps = grid_aps();
        let target = Point::new(83.0, 121.0);
        let estimator = estimator();
        let server = server(&aps, &estimator);
        let method = Method::proposed(1);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mut session = server.session(&method, 10, &mut rng, false).unwrap();
        let mut world = NoiseFree { aps: aps.clone(), target, plans: vec![] };
        let first = session.observe(&mut world).unwrap().unwrap().obs.to_vec();
        let again = session.observe(&mut world).unwrap().unwrap();
        assert_eq!((again.obs, world.plans.len()), (&first[..], 1));
        let estimate = estimator.solve(&again).unwrap();
        session.conclude(estimate, &mut rng).unwrap();
        assert!(matches!(session.conclude(estimate, &mut rng), Err(Error::InvalidParameter { .. })));
        assert_eq!(session.plan().map(|p| p.subset.clone()), Some(server.select(target).unwrap().subset));
    }

    #[test]
    fn benchmarks_use_their_budgets() {
        let aps = grid_aps();
        let target = Point::new(150.0, 40.0);
        let estimator = estimator();
        let server = server(&aps, &estimator);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);

        let mut world = NoiseFree { aps: aps.clone(), target, plans: vec![] };
        let b1 = server.run(&Method::benchmark1(), 7, &mut world, &mut rng, false).unwrap();
        assert_eq!((b1.iterations, world.plans.len(), world.plans[0].rbs_per_ap), (1, 1, 7));

        for method in [Method::benchmark2(), Method::benchmark3()] {
            let mut world = NoiseFree { aps: aps.clone(), target, plans: vec![] };
            let out = server.run(&method, 6, &mut world, &mut rng, false).unwrap();
            assert_eq!(out.iterations, 6);
            assert!(world.plans.iter().all(|p| p.rbs_per_ap == 1 && p.subset.len() == 3));
            let mean = Point::centroid(out.steps.iter().map(|s| s.estimate)).unwrap();
            assert!(out.estimate.distance(mean) < 1e-12);
            assert!(out.estimate.distance(target) < 1e-6);
        }
    }

    #[test]
    fn truncation_matches_a_shorter_budget() {
        let aps = grid_aps();
        let target = Point::new(47.0, 160.0);
        let estimator = estimator();
        let server = server(&aps, &estimator);
        let method = Method::benchmark2();
        let run = |j| {
            let mut world = NoiseFree { aps: aps.clone(), target, plans: vec![] };
            server.run(&method, j, &mut world, &mut Xoshiro256PlusPlus::seed_from_u64(3), false).unwrap()
        };
        let long = run(8);
        for j in 1..=8 {
            assert_eq!(long.truncated(j), run(j));
        }
    }

    #[test]
    fn the_model_of_a_scenario_is_the_paper_server_and_checks_what_it_is_given() {
        let model = ServerModel::new(&Scenario::default()).unwrap();
        let aps = grid_aps();
        let target = Point::new(83.0, 121.0);
        // the same run as the hand-assembled paper server
        let est = estimator();
        let by_hand = server(&aps, &est);
        let mut w1 = NoiseFree { aps: aps.clone(), target, plans: vec![] };
        let mut w2 = NoiseFree { aps: aps.clone(), target, plans: vec![] };
        let m = Method::proposed(1);
        let a = by_hand.run(&m, 10, &mut w1, &mut Xoshiro256PlusPlus::seed_from_u64(3), true).unwrap();
        let b = model
            .server(&aps, &[])
            .run(&m, 10, &mut w2, &mut Xoshiro256PlusPlus::seed_from_u64(3), true)
            .unwrap();
        assert_eq!(a, b);
        // the checks of what a front end gives the model
        let name = |e: Error| match e {
            Error::InvalidParameter { name, .. } => name,
            other => panic!("{other:?}"),
        };
        assert_eq!(name(model.check_rbs_per_ap(0).unwrap_err()), "rbs_per_ap");
        model.check_rbs_per_ap(35).unwrap(); // 106 RBs shared by K = 3
        assert_eq!(name(model.check_rbs_per_ap(36).unwrap_err()), "rbs_per_ap");
        assert_eq!(name(model.check_aps(&aps[..2], &[]).unwrap_err()), "aps");
        assert_eq!(name(model.check_aps(&aps, &[0.0; 3]).unwrap_err()), "axes");
        assert_eq!(name(model.check_aps(&aps, &vec![f64::NAN; aps.len()]).unwrap_err()), "axes");
        model.check_aps(&aps, &[]).unwrap();
        // an RSS server refuses a ToA range or a bearing instead of dropping it, in localize
        // and in a session
        let mut with_toa = RangeReport::rss(0, 50.0, 168);
        with_toa.toa = Some(crate::report::ToaReport { range_m: 50.0, rms_bandwidth_hz: 1e6 });
        let reports = [with_toa, RangeReport::rss(1, 60.0, 168), RangeReport::rss(2, 70.0, 168)];
        let srv = model.server(&aps, &[]);
        assert!(matches!(srv.localize(&reports, None), Err(Error::InvalidReport(_))));
        struct Given(Vec<RangeReport>);
        impl RangeSource for Given {
            fn sense(&mut self, _: &SensingPlan, out: &mut Vec<RangeReport>) -> Result<()> {
                out.extend(self.0.iter().cloned());
                Ok(())
            }
        }
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let mut session = srv.session(&m, 10, &mut rng, false).unwrap();
        let e = session.observe(&mut Given(reports.to_vec())).err().unwrap();
        assert!(e.to_string().contains("ToA range"), "{e}");
        // the refused occasion is sensed again: the same plan, and the run goes on
        let plan = session.plan().unwrap().clone();
        let exact: Vec<RangeReport> =
            plan.subset.iter().map(|&n| RangeReport::rss(n, aps[n].distance(target), 168)).collect();
        let problem = session.observe(&mut Given(exact)).unwrap().unwrap();
        let estimate = model.estimator.solve(&problem).unwrap();
        session.conclude(estimate, &mut rng).unwrap();
        assert_eq!(session.outcome().iterations, 1);
    }
}
