//! The edge server: Algorithm 1 as one loop over range reports, with the paper's methods as
//! strategies over that loop.
//!
//! The edge server knows the AP positions, K and its solvers; it never sees the target. Each
//! sensing iteration is: plan (which subnetworks sense, with how many RBs) → the world senses
//! ([`RangeSource`]) → reports → WLS estimate (P2) → next plan. A [`Method`] differs from
//! another only in how it plans ([`Planning`]), where its WLS starts ([`Method::warm_start`])
//! and how it combines the intermediate estimates ([`Fusion`]).
//!
//! [`EdgeServer::run`] is that loop against a [`RangeSource`]; a [`Session`] is the same run
//! driven by its caller one sensing occasion at a time, which is how the Monte Carlo engine
//! solves the P2 problems of many trials in one batch, and how reports that arrive one
//! occasion at a time can be fed in.

use crate::error::{Error, Result};
use crate::estimation::{BearingObservation, Estimate, Observation, Problem, StopReason, WlsEstimator};
use crate::geometry::{Point, Sym2};
use crate::params::{Fuse, NlosMode, SelectorKind, StartKind};
use crate::report::{RangeReport, RangeSource, SensingPlan};
use crate::scenario::Scenario;
use crate::selection::{Candidates, Selection, Selector, random_subset_attempts_with, selector};
use crate::weights::WeightModel;
use rand::Rng;
use serde::{Deserialize, Serialize};

/// How the subnetworks of each iteration are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Planning {
    /// Algorithm 1: a random S^(0), then the WGDOP argmin (P1.1) at the current estimate;
    /// stop when the chosen subset repeats.
    Wgdop,
    /// A new uniformly random subset every iteration, for all J_max iterations (Benchmarks 2, 3).
    RandomEachIteration,
    /// One random subset sensed once with all J_max·ρ RBs in one occasion (Benchmark 1).
    SingleShot,
}

/// How the final estimate is formed from the intermediate ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fusion {
    /// The last estimate (Algorithm 1).
    Last,
    /// The mean of all intermediate estimates (Benchmarks 2, 3).
    MeanOfIterations,
}

/// A localisation method: the proposed algorithm or a benchmark (Section IV).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Method {
    /// Name used in tables and plots.
    pub label: String,
    /// Subset planning.
    pub planning: Planning,
    /// Combination of intermediate estimates.
    pub fusion: Fusion,
    /// Start the WLS only from the previous intermediate estimate (Benchmark 3); the first
    /// iteration uses the estimator's default.
    pub warm_start: bool,
    /// ρ/K, RBs per sensing subnetwork per iteration (ρ = K: 1; ρ = 2K: 2).
    pub rbs_per_ap: u32,
}

impl Method {
    /// The proposed method (Algorithm 1) with ρ = `rbs_per_ap`·K.
    pub fn proposed(rbs_per_ap: u32) -> Self {
        let label = match rbs_per_ap {
            1 => "Proposed (rho = K)".to_string(),
            r => format!("Proposed (rho = {r}K)"),
        };
        Method { label, planning: Planning::Wgdop, fusion: Fusion::Last, warm_start: false, rbs_per_ap }
    }

    /// Benchmark 1: one random subset, one iteration with J_max·ρ RBs.
    pub fn benchmark1() -> Self {
        Method {
            label: "Benchmark 1".into(),
            planning: Planning::SingleShot,
            fusion: Fusion::Last,
            warm_start: false,
            rbs_per_ap: 1,
        }
    }

    /// Benchmark 2: a random subset every iteration, ρ = K, mean of the intermediate estimates.
    pub fn benchmark2() -> Self {
        Method {
            label: "Benchmark 2".into(),
            planning: Planning::RandomEachIteration,
            fusion: Fusion::MeanOfIterations,
            warm_start: false,
            rbs_per_ap: 1,
        }
    }

    /// Benchmark 3: Benchmark 2 with the WLS started from the previous intermediate estimate.
    pub fn benchmark3() -> Self {
        Method { label: "Benchmark 3".into(), warm_start: true, ..Method::benchmark2() }
    }

    /// The five curves of Fig. 3.
    pub fn paper_fig3() -> Vec<Method> {
        vec![
            Method::proposed(1),
            Method::proposed(2),
            Method::benchmark1(),
            Method::benchmark2(),
            Method::benchmark3(),
        ]
    }

    /// RBs given to each sensing subnetwork in each sensing occasion.
    pub fn rbs_per_occasion(&self, j_max: u32) -> u32 {
        match self.planning {
            Planning::SingleShot => self.rbs_per_ap.saturating_mul(j_max),
            _ => self.rbs_per_ap,
        }
    }

    /// Sensing occasions the method may use.
    pub fn max_occasions(&self, j_max: u32) -> u32 {
        match self.planning {
            Planning::SingleShot => 1,
            _ => j_max,
        }
    }

    /// Whether a run with budget J_max, truncated after J iterations, is identical to a run
    /// with budget J (true unless J_max changes the sensing itself, as in Benchmark 1).
    pub fn truncation_exact(&self) -> bool {
        self.planning != Planning::SingleShot
    }

    /// Checks the method against K and the resource grid.
    pub fn validate(&self, k: usize, rbs_available: u64) -> Result<()> {
        if self.rbs_per_ap == 0 {
            return Err(Error::invalid("method.rbs_per_ap", 0, "must be >= 1"));
        }
        let rho = k as u64 * self.rbs_per_ap as u64;
        if rho > rbs_available {
            return Err(Error::invalid(
                "method.rbs_per_ap",
                self.rbs_per_ap,
                format!(
                    "rho = K * rbs_per_ap = {rho} RBs exceed the {rbs_available} RBs of one sensing period"
                ),
            ));
        }
        Ok(())
    }
}

/// Counts of degenerate events in one run (handled, never hidden).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Diagnostics {
    /// Range reports whose RSS estimate was noise-dominated (P̂ ≤ 0) and floored.
    pub floored_reports: u32,
    /// Gauss-Newton starts that ended on a singular HᵀWH.
    pub singular_starts: u32,
    /// WLS solutions whose winning start did not converge within I_max.
    pub wls_not_converged: u32,
    /// Selections with no feasible subset (the run stopped there).
    pub no_feasible_subset: u32,
    /// Random subsets redrawn because their APs were collinear.
    pub collinear_redraws: u32,
    /// ToA ranges more than 5 √CRLB from the true range (docs/beyond.md). Counted by the world,
    /// which knows the truth (the Monte Carlo engine adds them; the edge server cannot).
    pub toa_outliers: u32,
    /// Estimates (one per iteration) that another solution fitted as well and nothing
    /// resolved: the mirror of a linear array (docs/angles.md).
    #[serde(default)]
    pub ambiguous_estimates: u32,
    /// Runs whose final estimate is ambiguous (0 or 1 per run).
    #[serde(default)]
    pub ambiguous_final: u32,
    /// Reports the world sensed from the per-subcarrier echo (counted by the world).
    #[serde(default)]
    pub sensed_reports: u32,
    /// Of those, reports over a factory hall's links in line of sight (docs/factory.md;
    /// counted by the world, which knows the links).
    #[serde(default)]
    pub los_reports: u32,
    /// Ranges the edge server excluded or downweighted as blocked (`estimator.nlos`): the
    /// residual test's exclusions, Huber's and Tukey's residuals beyond c.
    #[serde(default)]
    pub excluded_reports: u32,
    /// Of a factory hall's reports over blocked links, those excluded in their own occasion's
    /// solve (counted by the world).
    #[serde(default)]
    pub nlos_excluded: u32,
    /// Reports over blocked links kept.
    #[serde(default)]
    pub nlos_kept: u32,
    /// Reports over links in LOS excluded (the false alarms).
    #[serde(default)]
    pub los_excluded: u32,
    /// A track's judged epochs whose error exceeded `track.loss_threshold_m` (counted by the
    /// world, which knows the truth; docs/tracking.md).
    #[serde(default)]
    pub lost_epochs: u32,
    /// Fixes the Kalman filter's gate rejected (`estimator.tracker_gate`).
    #[serde(default)]
    pub gated: u32,
    /// Restarts of the tracker's filter (after `estimator.tracker_reset_after` rejections, or
    /// an EKF that left the area).
    #[serde(default)]
    pub tracker_resets: u32,
}

impl Diagnostics {
    /// Adds another run's counts.
    pub fn add(&mut self, o: &Diagnostics) {
        self.floored_reports += o.floored_reports;
        self.singular_starts += o.singular_starts;
        self.wls_not_converged += o.wls_not_converged;
        self.no_feasible_subset += o.no_feasible_subset;
        self.collinear_redraws += o.collinear_redraws;
        self.toa_outliers += o.toa_outliers;
        self.ambiguous_estimates += o.ambiguous_estimates;
        self.ambiguous_final += o.ambiguous_final;
        self.sensed_reports += o.sensed_reports;
        self.los_reports += o.los_reports;
        self.excluded_reports += o.excluded_reports;
        self.nlos_excluded += o.nlos_excluded;
        self.nlos_kept += o.nlos_kept;
        self.los_excluded += o.los_excluded;
        self.lost_epochs += o.lost_epochs;
        self.gated += o.gated;
        self.tracker_resets += o.tracker_resets;
    }

    /// The share of the sensed reports over links in LOS; `None` before any was sensed.
    pub fn los_fraction(&self) -> Option<f64> {
        ratio(self.los_reports, self.sensed_reports)
    }

    /// The share of the blocked reports the edge server set aside (by the world's truth);
    /// `None` without a blocked report.
    pub fn nlos_detection(&self) -> Option<f64> {
        ratio(self.nlos_excluded, self.nlos_excluded + self.nlos_kept)
    }

    /// The share of the reports in LOS the edge server set aside; `None` without one.
    pub fn los_false_exclusion(&self) -> Option<f64> {
        ratio(self.los_excluded, self.los_reports)
    }
}

/// a / b, or `None` when b = 0.
fn ratio(a: u32, b: u32) -> Option<f64> {
    (b > 0).then(|| f64::from(a) / f64::from(b))
}

/// Iterations of the robust IRLS (`estimator.nlos = "huber" | "tukey"`) at most.
pub const ROBUST_ITERATIONS: usize = 20;

/// What the edge server knows after one sensing iteration.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// S^(j), the subnetworks that sensed in this iteration.
    pub subset: Vec<usize>,
    /// The iteration's WLS estimate, m.
    pub estimate: Point,
    /// The method's final estimate if it stopped here (fusion of estimates 1..=j), m.
    pub fused: Point,
    /// The iteration's estimate is ambiguous: another solution fits as well and no earlier
    /// unambiguous estimate tells them apart ([`Estimate::alternative`]).
    pub ambiguous: bool,
    /// The APs whose ranges this iteration's solve excluded or downweighted as blocked
    /// (`estimator.nlos`; with fuse-all an AP may stand for an earlier occasion's report).
    pub excluded: Vec<usize>,
    /// Degenerate events of this iteration (including drawing its subset).
    pub diagnostics: Diagnostics,
}

/// Everything about one iteration, for pictures and debugging (recorded on request).
#[derive(Debug, Clone, PartialEq)]
pub struct IterationTrace {
    /// The plan that was sensed.
    pub plan: SensingPlan,
    /// The reports received.
    pub reports: Vec<RangeReport>,
    /// The WLS solution.
    pub estimate: Estimate,
    /// The next subset chosen by WGDOP, if the method selects.
    pub selection: Option<Selection>,
}

/// How a run of a method ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// q̂*, the final estimate, m.
    pub estimate: Point,
    /// Sensing iterations used.
    pub iterations: u32,
    /// Iteration at which the chosen subset repeated (Algorithm 1's convergence).
    pub converged_at: Option<u32>,
    /// First iteration at which the WGDOP choice returned to the subset of two iterations
    /// before (a two-subset cycle).
    pub cycled_at: Option<u32>,
    /// One entry per iteration.
    pub steps: Vec<Step>,
    /// Degenerate events, summed over the steps.
    pub diagnostics: Diagnostics,
    /// Full per-iteration record (empty unless requested).
    pub trace: Vec<IterationTrace>,
}

impl Outcome {
    /// The outcome this run would have had with budget `j` ≤ J_max (exact when
    /// [`Method::truncation_exact`] holds).
    pub fn truncated(&self, j: u32) -> Outcome {
        let used = self.iterations.min(j);
        let mut diagnostics = Diagnostics::default();
        for s in &self.steps[..used as usize] {
            diagnostics.add(&s.diagnostics);
        }
        diagnostics.ambiguous_final =
            self.steps[..used as usize].last().map_or(0, |s| u32::from(s.ambiguous));
        Outcome {
            estimate: self.steps.get(used.saturating_sub(1) as usize).map_or(self.estimate, |s| s.fused),
            iterations: used,
            converged_at: self.converged_at.filter(|&c| c <= j),
            cycled_at: self.cycled_at.filter(|&c| c <= j),
            steps: self.steps[..used as usize].to_vec(),
            diagnostics,
            trace: Vec::new(),
        }
    }
}

/// The edge server: selection (P1.1) and fusion (P2) over range reports. A small value of
/// references (copied into each [`Session`] it starts).
#[derive(Clone, Copy)]
pub struct EdgeServer<'a> {
    /// s_n, the AP positions, m.
    pub aps: &'a [Point],
    /// K.
    pub k: usize,
    /// Solver of P1.1.
    pub selector: &'a dyn Selector,
    /// Full-rank tolerance of eq. (13) (also used for the AP-collinearity test of random subsets).
    pub full_rank_tol: f64,
    /// Solver of P2.
    pub estimator: &'a WlsEstimator,
    /// The variances behind the weights of P1.1 and P2 ([`WeightModel::paper`] is the paper's).
    pub weights: WeightModel,
    /// ψ_n, the axis of each AP's array, rad (used when angles are measured; empty: all
    /// along x).
    pub axes: &'a [f64],
}

/// What an edge server is made of for one scenario, owned: K, the selector of P1.1 and its
/// full-rank tolerance, the WLS estimator of P2 over the deployment area and the weight model,
/// all from one validated [`Scenario`]. [`ServerModel::server`] lends them, with the APs, to
/// an [`EdgeServer`]; build the model once and a server per deployment.
#[derive(Debug, Clone)]
pub struct ServerModel {
    /// K, subnetworks per occasion (`selection.k`).
    pub k: usize,
    /// The selector of P1.1 (`selection.selector`).
    pub selector: SelectorKind,
    /// Full-rank tolerance of eq. (13) (`selection.full_rank_rel_tol`).
    pub full_rank_tol: f64,
    /// The WLS estimator of P2 (`estimator.*`, over the deployment area).
    pub estimator: WlsEstimator,
    /// The variances behind the weights (`estimator.weights`, `sensing.ranging`, …).
    pub weights: WeightModel,
    /// The scenario it was built from (its frame and pilots check a planned RB count).
    scenario: Scenario,
}

impl ServerModel {
    /// The edge server of `scenario`, which is validated first (errors name the parameter).
    pub fn new(scenario: &Scenario) -> Result<ServerModel> {
        scenario.validate()?;
        Ok(ServerModel {
            k: scenario.selection.k,
            selector: scenario.selection.selector,
            full_rank_tol: scenario.selection.full_rank_rel_tol,
            estimator: WlsEstimator::new(scenario.estimator.clone(), scenario.deployment.area()),
            weights: WeightModel::new(scenario)?,
            scenario: scenario.clone(),
        })
    }

    /// The scenario the model was built from.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The edge server over the APs at `aps` whose arrays point along `axes` (rad; empty: all
    /// along x). [`ServerModel::check_aps`] checks them for data from outside.
    pub fn server<'a>(&'a self, aps: &'a [Point], axes: &'a [f64]) -> EdgeServer<'a> {
        EdgeServer {
            aps,
            k: self.k,
            selector: selector(self.selector),
            full_rank_tol: self.full_rank_tol,
            estimator: &self.estimator,
            weights: self.weights,
            axes,
        }
    }

    /// Checks APs given from outside: at least K of them, finite positions, one finite axis per
    /// AP (or none). Errors name `aps` or `axes`.
    pub fn check_aps(&self, aps: &[Point], axes: &[f64]) -> Result<()> {
        if aps.len() < self.k {
            return Err(Error::invalid(
                "aps",
                aps.len(),
                format!("K = {} APs sense per occasion: give at least K", self.k),
            ));
        }
        if let Some((i, p)) = aps.iter().enumerate().find(|(_, p)| !p.is_finite()) {
            return Err(Error::invalid(
                "aps",
                format!("({}, {})", p.x, p.y),
                format!("AP {i} is not finite"),
            ));
        }
        if !axes.is_empty() && axes.len() != aps.len() {
            return Err(Error::invalid(
                "axes",
                axes.len(),
                format!("give one axis per AP ({} APs) or none", aps.len()),
            ));
        }
        if let Some((i, a)) = axes.iter().enumerate().find(|(_, a)| !a.is_finite()) {
            return Err(Error::invalid("axes", a, format!("axis {i} is not finite")));
        }
        Ok(())
    }

    /// Checks a planned `rbs_per_ap`: K APs with that many RBs each fit one sensing period
    /// (F_S slots of N_RB RBs) and the pilot layout exists and fits the channel. Errors name
    /// `rbs_per_ap` (or the pilot parameter at fault).
    pub fn check_rbs_per_ap(&self, rbs_per_ap: u32) -> Result<()> {
        let f = &self.scenario.frame;
        let period_rbs = u64::from(f.slots_per_iteration) * u64::from(f.n_rb);
        let most = period_rbs / self.k as u64;
        if rbs_per_ap == 0 || u64::from(rbs_per_ap) > most {
            return Err(Error::invalid(
                "rbs_per_ap",
                rbs_per_ap,
                format!(
                    "must lie in 1..={most} (K = {} APs share the {} RBs of one sensing period)",
                    self.k, period_rbs
                ),
            ));
        }
        self.scenario.validate_pilots(rbs_per_ap)
    }
}

/// Reusable buffers of one run.
#[derive(Default)]
struct Scratch {
    /// The reports of the latest occasion.
    reports: Vec<RangeReport>,
    /// Every report of the run so far (fusion of all reports).
    all_reports: Vec<RangeReport>,
    observations: Vec<Observation>,
    bearings: Vec<BearingObservation>,
    /// The factor from relative WLS cost to χ² of the current observations.
    chi2_scale: f64,
    candidates: Candidates,
}

/// The edge server's state during one run of a method.
struct RunState {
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
    /// Degenerate events to charge to the next iteration (drawing its subset).
    pending: Diagnostics,
    /// The APs whose ranges were excluded so far (avoided by LOS-aware selection).
    avoided: Vec<usize>,
    /// A tracker's information about the position, 1/m², common to every subset the run
    /// selects (docs/tracking.md); `None`: the paper's selection.
    prior: Option<Sym2>,
    scratch: Scratch,
    out: Outcome,
}

impl RunState {
    fn new(occasions: u32) -> Self {
        RunState {
            plan: SensingPlan { subset: Vec::new(), rbs_per_ap: 0 },
            before: None,
            previous: None,
            previous_ambiguous: false,
            sum: Point::default(),
            pending: Diagnostics::default(),
            avoided: Vec::new(),
            prior: None,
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
        }
    }
}

impl<'a> EdgeServer<'a> {
    /// P1.1 at `estimate`: the WGDOP-optimal K-subset, with one RB of pilots per AP.
    pub fn select(&self, estimate: Point) -> Result<Selection> {
        self.select_with_rbs(estimate, 1)
    }

    /// P1.1 at `estimate` with `rbs_per_ap` planned RBs of pilots per AP (which the weights of
    /// ToA and hybrid ranging depend on).
    pub fn select_with_rbs(&self, estimate: Point, rbs_per_ap: u32) -> Result<Selection> {
        let mut c = Candidates::default();
        self.candidates(estimate, rbs_per_ap, &mut c)?;
        self.selector.select(&c, self.k, self.full_rank_tol)
    }

    /// The selection terms of every AP at `estimate` with `rbs_per_ap` planned RBs.
    pub fn candidates(&self, estimate: Point, rbs_per_ap: u32, out: &mut Candidates) -> Result<()> {
        self.weights.candidates_with_axes(self.aps, self.axes, estimate, rbs_per_ap, out)
    }

    /// P2 for a set of reports (with their bearings when the weight model measures angles).
    pub fn localize(&self, reports: &[RangeReport], previous: Option<Point>) -> Result<Estimate> {
        self.weights.check_reports(reports)?;
        let (mut obs, mut bearings) = (Vec::with_capacity(reports.len()), Vec::new());
        let chi2_scale = self.weights.fill_observations(self.aps, reports, &mut obs, &mut bearings)?;
        let start = self.estimator.params.start;
        self.estimator.solve(&Problem { obs: &obs, start, previous, bearings: &bearings, chi2_scale })
    }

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
        let occasions = method.max_occasions(j_max);
        let mut run = RunState::new(occasions);
        run.prior = prior;
        run.previous = start;
        let rbs_per_ap = method.rbs_per_occasion(j_max);
        let planned = match (start, method.planning) {
            (Some(q), Planning::Wgdop) => {
                self.candidates(q, rbs_per_ap, &mut run.scratch.candidates)?;
                self.apply_prior(&mut run.scratch.candidates, prior, rbs_per_ap)?;
                match self.selector.select(&run.scratch.candidates, self.k, self.full_rank_tol) {
                    Ok(sel) => Some(sel.subset),
                    Err(Error::NoFeasibleSubset(_)) => None,
                    Err(e) => return Err(e),
                }
            }
            _ => None,
        };
        let subset = match planned {
            Some(subset) => subset,
            None => self.random_subset(rng, &mut run.pending)?,
        };
        run.plan = SensingPlan { subset, rbs_per_ap };
        Ok(Session {
            server: *self,
            method,
            occasions,
            record,
            sensed: None,
            diag: Diagnostics::default(),
            stopped: false,
            awaiting_estimate: false,
            last_estimate: None,
            run,
        })
    }

    /// Algorithm 1's next subset: the WGDOP argmin at `estimate`. Returns the selection and
    /// whether the run stops (the subset repeated, or none is feasible).
    fn next_by_wgdop(
        &self,
        run: &mut RunState,
        estimate: Point,
        j: u32,
        diag: &mut Diagnostics,
    ) -> Result<(Option<Selection>, bool)> {
        self.candidates(estimate, run.plan.rbs_per_ap, &mut run.scratch.candidates)?;
        if run.prior.is_some() {
            self.apply_prior(&mut run.scratch.candidates, run.prior, run.plan.rbs_per_ap)?;
        }
        // LOS-aware selection avoids the APs whose ranges were excluded earlier in the run
        if self.weights.los_law.is_some() {
            for &ap in &run.avoided {
                let c = &mut run.scratch.candidates;
                for w in [c.w.get_mut(ap), c.wb.get_mut(ap)].into_iter().flatten() {
                    *w = 0.0;
                }
            }
        }
        let sel = match self.selector.select(&run.scratch.candidates, self.k, self.full_rank_tol) {
            Ok(sel) => sel,
            Err(Error::NoFeasibleSubset(_)) => {
                diag.no_feasible_subset += 1;
                return Ok((None, true));
            }
            Err(e) => return Err(e),
        };
        if sel.subset == run.plan.subset {
            run.out.converged_at = Some(j);
            return Ok((Some(sel), true));
        }
        if run.out.cycled_at.is_none() && run.before.as_ref() == Some(&sel.subset) {
            run.out.cycled_at = Some(j);
        }
        run.before = Some(std::mem::replace(&mut run.plan.subset, sel.subset.clone()));
        Ok((Some(sel), false))
    }

    /// Puts the information `prior` (1/m²) into the candidates' relative units (or removes a
    /// prior left from an earlier selection).
    fn apply_prior(&self, c: &mut Candidates, prior: Option<Sym2>, rbs_per_ap: u32) -> Result<()> {
        c.prior = match prior {
            None => None,
            Some(p) => {
                let unit = self.weights.unit_variance(c, rbs_per_ap)?;
                (unit > 0.0).then(|| p.scaled(unit))
            }
        };
        Ok(())
    }

    fn random_subset<R: Rng>(&self, rng: &mut R, diag: &mut Diagnostics) -> Result<Vec<usize>> {
        // with angles any subset locates the target; without, it must not be collinear
        let spread = self.weights.array.is_none();
        let (subset, attempts) =
            random_subset_attempts_with(self.aps, self.k, self.full_rank_tol, spread, rng)?;
        diag.collinear_redraws += attempts - 1;
        Ok(subset)
    }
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
    /// The plan of the occasion being processed (recorded runs only).
    sensed: Option<SensingPlan>,
    /// Degenerate events of the occasion being processed.
    diag: Diagnostics,
    /// The run stopped before its budget (the subset repeated, or none was feasible).
    stopped: bool,
    /// The reports of the occasion being processed are in, its estimate not yet.
    awaiting_estimate: bool,
    /// The estimate the last [`Session::conclude`] ended with (after `estimator.nlos`).
    last_estimate: Option<Estimate>,
    run: RunState,
}

impl Session<'_> {
    /// The plan of the next sensing occasion, or `None` when the run is over.
    pub fn plan(&self) -> Option<&SensingPlan> {
        (!self.stopped && self.run.out.iterations < self.occasions).then_some(&self.run.plan)
    }

    /// Has `world` carry out the next plan and returns the P2 problem of its reports, or
    /// `None` (and senses nothing) when the run is over. Until [`Session::conclude`] takes its
    /// estimate, it returns the same problem again without sensing.
    pub fn observe<W: RangeSource>(&mut self, world: &mut W) -> Result<Option<Problem<'_>>> {
        if self.plan().is_none() {
            return Ok(None);
        }
        if !self.awaiting_estimate {
            self.sense(world)?;
            self.awaiting_estimate = true;
        }
        let start = if self.method.warm_start && self.run.previous.is_some() {
            StartKind::Previous
        } else {
            self.server.estimator.params.start
        };
        let scratch = &self.run.scratch;
        Ok(Some(Problem {
            obs: &scratch.observations,
            start,
            previous: self.run.previous,
            bearings: &scratch.bearings,
            chi2_scale: scratch.chi2_scale,
        }))
    }

    /// Senses the current plan and turns the reports into observations: the latest
    /// occasion's, or every occasion's so far (`estimator.fuse = "all"`, docs/beyond.md).
    /// Nothing of the session changes before the reports are taken (a source's error or a
    /// refused report leaves the occasion to be sensed again).
    fn sense<W: RangeSource>(&mut self, world: &mut W) -> Result<()> {
        let scratch = &mut self.run.scratch;
        scratch.reports.clear();
        world.sense(&self.run.plan, &mut scratch.reports)?;
        self.server.weights.check_reports(&scratch.reports)?;
        self.sensed = self.record.then(|| self.run.plan.clone());
        self.diag = std::mem::take(&mut self.run.pending);
        self.diag.floored_reports += scratch.reports.iter().filter(|r| r.floored).count() as u32;
        let fused = match self.server.estimator.params.fuse {
            Fuse::Latest => &scratch.reports,
            Fuse::All => {
                scratch.all_reports.extend_from_slice(&scratch.reports);
                &scratch.all_reports
            }
        };
        scratch.chi2_scale = self.server.weights.fill_observations(
            self.server.aps,
            fused,
            &mut scratch.observations,
            &mut scratch.bearings,
        )?;
        Ok(())
    }

    /// Takes the estimate of the problem that [`Session::observe`] returned: records the
    /// iteration, fuses, and plans the next occasion (the WGDOP choice, or a random subset
    /// drawn from `rng`) or stops.
    pub fn conclude<R: Rng>(&mut self, est: Estimate, rng: &mut R) -> Result<()> {
        if !self.awaiting_estimate {
            return Err(Error::invalid(
                "estimate",
                "Session::conclude",
                "must answer the problem of a Session::observe",
            ));
        }
        self.awaiting_estimate = false;
        let (est, excluded) = self.robust(est)?;
        self.last_estimate = Some(est);
        let (server, method, run) = (&self.server, self.method, &mut self.run);
        for &ap in &excluded {
            if !run.avoided.contains(&ap) {
                run.avoided.push(ap);
            }
        }
        let mut diag = std::mem::take(&mut self.diag);
        diag.excluded_reports += excluded.len() as u32;
        diag.singular_starts += est.singular_starts;
        if est.best.stop != StopReason::Converged {
            diag.wls_not_converged += 1;
        }
        let j = run.out.iterations + 1;
        // an ambiguous estimate is resolved by an earlier unambiguous one: the solution nearer
        // to it is taken (docs/angles.md); with none, the estimate is flagged
        let (position, ambiguous) = match (est.alternative, run.previous) {
            (None, _) => (est.position(), false),
            (Some(alt), Some(prev)) if !run.previous_ambiguous => {
                let nearer =
                    if alt.distance(prev) < est.position().distance(prev) { alt } else { est.position() };
                (nearer, false)
            }
            (Some(_), _) => (est.position(), true),
        };
        diag.ambiguous_estimates += u32::from(ambiguous);
        run.previous = Some(position);
        run.previous_ambiguous = ambiguous;
        run.sum = run.sum + position;
        let fused = match method.fusion {
            Fusion::Last => position,
            Fusion::MeanOfIterations => run.sum * (1.0 / j as f64),
        };
        run.out.iterations = j;
        let subset = run.plan.subset.clone();
        let (selection, stop) = match method.planning {
            Planning::Wgdop => server.next_by_wgdop(run, position, j, &mut diag)?,
            Planning::RandomEachIteration if j < self.occasions => {
                let next = server.random_subset(rng, &mut run.pending)?;
                run.before = Some(std::mem::replace(&mut run.plan.subset, next));
                (None, false)
            }
            Planning::RandomEachIteration | Planning::SingleShot => (None, false),
        };
        run.out.diagnostics.add(&diag);
        run.out.diagnostics.ambiguous_final = u32::from(ambiguous);
        run.out.steps.push(Step {
            subset,
            estimate: position,
            fused,
            ambiguous,
            excluded,
            diagnostics: diag,
        });
        run.out.estimate = fused;
        if let Some(plan) = self.sensed.take() {
            let reports = run.scratch.reports.clone();
            run.out.trace.push(IterationTrace { plan, reports, estimate: est, selection });
        }
        self.stopped = stop;
        Ok(())
    }

    /// The handling of blocked links (`estimator.nlos`, docs/factory.md) on the estimate of the
    /// current observations: the estimate it ends with, and the APs of the reports it excluded
    /// (residual test) or found beyond c (Huber, Tukey). The normalised residual of range n is
    /// (d̂_n − ‖q̂ − s_n‖)/σ_n with σ_n² the variance behind its weight; with angles, the
    /// bearing's is wrap(θ̂_n − ∠(q̂ − s_n))/σ_θ,n, and a report (its range and its bearing: one
    /// link) is excluded as a whole.
    fn robust(&self, est: Estimate) -> Result<(Estimate, Vec<usize>)> {
        let params = &self.server.estimator.params;
        if params.nlos == NlosMode::None && params.los_ratio_min.is_none() {
            return Ok((est, Vec::new()));
        }
        let scratch = &self.run.scratch;
        let reports = match params.fuse {
            Fuse::Latest => &scratch.reports,
            Fuse::All => &scratch.all_reports,
        };
        let (obs, bearings) = (&scratch.observations, &scratch.bearings);
        let angles = !bearings.is_empty();
        // σ of each range and, with angles, of each bearing (its weight is 1/σ² over the
        // problem's χ² scale)
        let sigma: Vec<f64> = reports
            .iter()
            .map(|r| self.server.weights.report_range(r).map(|(_, v)| v.sqrt()))
            .collect::<Result<_>>()?;
        let sigma_b: Vec<f64> =
            bearings.iter().map(|b| 1.0 / (b.weight * scratch.chi2_scale).sqrt()).collect();
        let u_range = |q: Point, i: usize| (obs[i].range - q.distance(obs[i].anchor)) / sigma[i];
        let u_bearing =
            |q: Point, i: usize| crate::estimation::bearing_residual(&bearings[i], q) / sigma_b[i];
        // a report's squared normalised residual: its range's, plus its bearing's
        let u2 =
            |q: Point, i: usize| u_range(q, i).powi(2) + if angles { u_bearing(q, i).powi(2) } else { 0.0 };
        // measurements per report
        let per = if angles { 2 } else { 1 };
        let start = if self.method.warm_start && self.run.previous.is_some() {
            StartKind::Previous
        } else {
            params.start
        };
        // P2 again with the ranges' and the bearings' weights multiplied by `wr` and `wb`
        // (reports with both zero left out), all divided by the largest
        let solve = |wr: &[f64], wb: &[f64], start: StartKind, previous: Option<Point>| -> Result<Estimate> {
            let max = wr.iter().chain(wb).copied().fold(0.0, f64::max);
            let live = |i: &usize| wr[*i] > 0.0 || wb.get(*i).is_some_and(|w| *w > 0.0);
            let idx: Vec<usize> = (0..obs.len()).filter(live).collect();
            let sub: Vec<Observation> =
                idx.iter().map(|&i| Observation { weight: wr[i] / max, ..obs[i] }).collect();
            let sub_b: Vec<BearingObservation> = if angles {
                idx.iter().map(|&i| BearingObservation { weight: wb[i] / max, ..bearings[i] }).collect()
            } else {
                Vec::new()
            };
            self.server.estimator.solve(&Problem {
                obs: &sub,
                start,
                previous,
                bearings: &sub_b,
                chi2_scale: scratch.chi2_scale * max,
            })
        };
        let n = obs.len();
        let bearing_weights = |keep: &dyn Fn(usize) -> f64| -> Vec<f64> {
            if angles { (0..n).map(|i| bearings[i].weight * keep(i)).collect() } else { Vec::new() }
        };
        // the ranges' and the bearings' weights of the kept reports
        let mask_weights = |kept: &[bool]| -> (Vec<f64>, Vec<f64>) {
            let wr = obs.iter().zip(kept).map(|(o, k)| if *k { o.weight } else { 0.0 }).collect();
            (wr, bearing_weights(&|i| f64::from(u8::from(kept[i]))))
        };
        // the APs' own verdicts (`estimator.los_ratio_min`): the reports whose echo's first
        // path carries too little of its energy are set aside, the lowest ratio first, while a
        // fix remains (3 ranges, or 2 reports with bearings)
        let mut kept = vec![true; n];
        let mut est = est;
        if let Some(min) = params.los_ratio_min {
            let ratio = |i: usize| reports[i].features.map_or(f64::INFINITY, |f| f.first_path_ratio);
            let mut low: Vec<usize> = (0..n).filter(|&i| ratio(i) < min).collect();
            low.sort_by(|&a, &b| ratio(a).total_cmp(&ratio(b)));
            let fix = if angles { 2 } else { 3 };
            let mut live = n;
            for i in low {
                if live <= fix {
                    break;
                }
                kept[i] = false;
                live -= 1;
            }
            if live < n {
                let (wr, wb) = mask_weights(&kept);
                est = solve(&wr, &wb, start, self.run.previous)?;
            }
        }
        let set_aside =
            |kept: &[bool]| (0..n).filter(|&i| !kept[i]).map(|i| reports[i].ap).collect::<Vec<_>>();
        match params.nlos {
            NlosMode::None => Ok((est, set_aside(&kept))),
            NlosMode::ResidualTest => {
                loop {
                    let live: Vec<usize> = (0..n).filter(|&i| kept[i]).collect();
                    let q = est.position();
                    let chi2: f64 = live.iter().map(|&i| u2(q, i)).sum();
                    // one report less must still leave a degree of freedom to test
                    let spare = per * live.len().saturating_sub(1) >= 3;
                    if !spare
                        || crate::bounds::chi2_survival(chi2, per * live.len() - 2) >= params.nlos_false_alarm
                    {
                        break;
                    }
                    let worst = live.iter().copied().max_by(|&a, &b| u2(q, a).total_cmp(&u2(q, b)));
                    let Some(worst) = worst else { break };
                    kept[worst] = false;
                    // P2 again without it, from the estimate it pulled and from the linearised
                    // LS of the rest, the lower cost winning (a full multi-start per exclusion
                    // costs more than the rest of the occasion when many ranges are late)
                    let (wr, wb) = mask_weights(&kept);
                    let near = solve(&wr, &wb, StartKind::Previous, Some(q))?;
                    let fresh = solve(&wr, &wb, StartKind::LinearLs, None)?;
                    est = if fresh.best.cost < near.best.cost { fresh } else { near };
                }
                Ok((est, set_aside(&kept)))
            }
            NlosMode::Huber | NlosMode::Tukey => {
                let c = params.robust_tuning.unwrap_or(params.nlos.default_tuning());
                let huber_c =
                    if params.nlos == NlosMode::Huber { c } else { NlosMode::Huber.default_tuning() };
                let huber = |u: f64| if u.abs() <= huber_c { 1.0 } else { huber_c / u.abs() };
                let tukey = |u: f64| if u.abs() < c { (1.0 - (u / c).powi(2)).powi(2) } else { 0.0 };
                // IRLS from the WLS estimate, each range and each bearing reweighed by ψ(u)/u of
                // its own residual; Tukey's biweight, which redescends to 0 and so cannot leave
                // an estimate that every residual disagrees with, starts from Huber's
                let irls = |mut est: Estimate, psi: &dyn Fn(f64) -> f64| -> Result<Estimate> {
                    for _ in 0..ROBUST_ITERATIONS {
                        let q = est.position();
                        let on = |i: usize| f64::from(u8::from(kept[i]));
                        let wr: Vec<f64> =
                            (0..n).map(|i| obs[i].weight * on(i) * psi(u_range(q, i))).collect();
                        let wb = bearing_weights(&|i| on(i) * psi(u_bearing(q, i)));
                        let measurements = wr.iter().chain(&wb).filter(|w| **w > 0.0).count();
                        if measurements < 3 {
                            break;
                        }
                        let next = solve(&wr, &wb, StartKind::Previous, Some(q))?;
                        let moved = next.position().distance(q);
                        est = next;
                        if moved < params.tolerance_m {
                            break;
                        }
                    }
                    Ok(est)
                };
                let mut est = irls(est, &huber)?;
                if params.nlos == NlosMode::Tukey {
                    est = irls(est, &tukey)?;
                }
                let q = est.position();
                let beyond =
                    |i: usize| !kept[i] || u_range(q, i).abs() > c || (angles && u_bearing(q, i).abs() > c);
                Ok((est, (0..n).filter(|&i| beyond(i)).map(|i| reports[i].ap).collect()))
            }
        }
    }

    /// Sets the tracker's information (1/m²) that the next selections add to every subset's
    /// (the EKF's, which changes with each occasion); `None` removes it.
    pub fn set_prior(&mut self, prior: Option<Sym2>) {
        self.run.prior = prior;
    }

    /// The reports of the occasion being processed (after [`Session::observe`]) or of the last
    /// one concluded.
    pub fn reports(&self) -> &[RangeReport] {
        &self.run.scratch.reports
    }

    /// The Fisher information (1/m²) of the fix the last occasion ended with: Σ_n u_n u_nᵀ/σ_n²
    /// over the reports it kept (with their bearings' terms when angles are measured) at its
    /// estimate, σ_n² the variance behind each weight: the inverse of the fix's covariance
    /// (HᵀWH)⁻¹ that a loosely coupled tracker takes (docs/tracking.md). `None` before the
    /// first occasion.
    pub fn fix_information(&self) -> Result<Option<Sym2>> {
        let Some(step) = self.run.out.steps.last() else { return Ok(None) };
        let q = step.estimate;
        let scratch = &self.run.scratch;
        let reports = match self.server.estimator.params.fuse {
            Fuse::Latest => &scratch.reports,
            Fuse::All => &scratch.all_reports,
        };
        let mut info = Sym2::default();
        for r in reports.iter().filter(|r| !step.excluded.contains(&r.ap)) {
            info.add(&self.server.weights.report_information(self.server.aps, r, q)?);
        }
        Ok(Some(info))
    }

    /// The P2 solution the last occasion ended with: the estimate given to
    /// [`Session::conclude`], or what the handling of blocked links made of it
    /// (`estimator.nlos`); `None` before the first.
    pub fn last_estimate(&self) -> Option<&Estimate> {
        self.last_estimate.as_ref()
    }

    /// The outcome of the run so far, without ending the session.
    pub fn outcome(&self) -> &Outcome {
        &self.run.out
    }

    /// The outcome of the run so far (of the whole run once [`Session::plan`] is `None`).
    pub fn finish(self) -> Outcome {
        self.run.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Area;
    use crate::params::EstimatorParams;
    use crate::selection::BranchAndBound;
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
        // the rules a front end used to keep for itself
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
