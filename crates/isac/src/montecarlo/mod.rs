//! The Monte Carlo engine: trials → per-trial metrics → statistics.
//!
//! A **trial** is one random deployment run through every method of a point; a **point** is
//! many trials of one configuration. Trials run in parallel (rayon) in fixed-size chunks;
//! each trial's random streams come from (seed, stream, trial) only ([`seeding`]). Per-trial
//! results are kept in trial order ([`Storage::Exact`]) or as streaming statistics whose merge
//! does not depend on the split ([`Storage::Streaming`]: [`moments`], [`sketch`]), so a point's
//! results are bit-identical for any thread count and can be split into trial ranges (shards)
//! and joined.
//!
//! By default every point of an experiment uses stream 0: trial t sees the same deployment
//! at every point and in every method (common random numbers), so differences between
//! curves are not masked by deployment noise. Each method's world and edge server streams
//! start afresh from the trial's key, so methods that do the same thing (all of them at
//! J_max = 1) give the same numbers.

pub mod moments;
pub mod seeding;
pub mod sketch;
pub mod stats;
pub mod track;

use crate::bounds::{add_bearing_information, crlb_angle, crlb_range, invertible};
use crate::channel::inf::Link;
use crate::deployment::{Deployment, drop_users};
use crate::edge_server::{Diagnostics, EdgeServer, Method, Outcome, ServerModel, Session};
use crate::error::{Error, Result};
use crate::frame::{downlink_sum_rate, rbs_per_iteration, throughput_loss};
use crate::geometry::{Point, Sym2};
use crate::params::Ranging;
use crate::scenario::Scenario;
use crate::sensing::{OccasionEvents, Sensor, SimulatedWorld};
use crate::weights::WeightModel;
use moments::TrialMoments;
use rayon::prelude::*;
use seeding::{Purpose, trial_rng};
use serde::{Deserialize, Serialize};
use stats::{IterationHistogram, Stream, Summary};
use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};

/// Trials per parallel work unit at most. Results do not depend on it.
pub const CHUNK_TRIALS: u64 = 256;

/// Work units a point is split into at least, when its trials allow (whole batches).
const MIN_CHUNKS: u64 = 8;

/// The trials per work unit of a point of `trials` trials: [`CHUNK_TRIALS`], or fewer, so
/// that a point of a few hundred trials still makes [`MIN_CHUNKS`] units for the threads to
/// share (whole lock-step batches of [`BATCH_TRIALS`], at least one). It depends on the trial
/// count alone, never on the threads; results do not depend on it either.
pub fn chunk_trials(trials: u64) -> u64 {
    let batch = BATCH_TRIALS as u64;
    trials.div_ceil(MIN_CHUNKS).div_ceil(batch).max(1).saturating_mul(batch).min(CHUNK_TRIALS)
}

/// Trials whose runs of a method advance together, so that their P2 solves share the rounds
/// of one lock-step batch ([`crate::estimation::WlsEstimator::estimate_batch`]). Results do not depend on it.
pub const BATCH_TRIALS: usize = 64;

/// What to simulate at one point.
#[derive(Debug, Clone, PartialEq)]
pub struct PointSpec {
    /// The configuration.
    pub scenario: Scenario,
    /// The methods compared (each trial runs all of them on the same deployment).
    pub methods: Vec<Method>,
    /// The budgets J_max to report. Methods whose truncation is exact run once with the
    /// largest budget and are truncated (identical to separate runs); the others run per
    /// budget. Empty means the scenario's own J_max.
    pub j_values: Vec<u32>,
    /// Also draw users and compute the DL sum-rate of eqs. (6)-(7) per trial.
    pub sum_rate: bool,
    /// Also compute the position error bound of the final subset at the true target.
    pub peb: bool,
}

impl PointSpec {
    /// A point of `scenario` for `methods` at the scenario's J_max.
    pub fn new(scenario: Scenario, methods: Vec<Method>) -> Self {
        PointSpec { scenario, methods, j_values: Vec::new(), sum_rate: false, peb: false }
    }

    /// The budgets reported, resolved.
    pub fn budgets(&self) -> Result<Vec<u32>> {
        if self.j_values.is_empty() {
            return Ok(vec![self.scenario.frame.j_max()?]);
        }
        if let Some(&bad) = self.j_values.iter().find(|&&j| j == 0) {
            return Err(Error::invalid("frame.j_max", bad, "must be >= 1"));
        }
        Ok(self.j_values.clone())
    }

    /// Checks the scenario, the methods and the budgets, and the pilot layout of every RB
    /// count the methods give an AP (it must fit the carrier, and the multipath its
    /// unambiguous delay).
    pub fn validate(&self) -> Result<()> {
        self.scenario.validate()?;
        if self.methods.is_empty() {
            return Err(Error::invalid("methods", "[]", "at least one method is needed"));
        }
        let f = &self.scenario.frame;
        let available = f.slots_per_iteration as u64 * f.n_rb as u64;
        for m in &self.methods {
            m.validate(self.scenario.selection.k, available)?;
        }
        for rbs in self.rbs_per_ap()? {
            self.scenario.validate_pilots(rbs)?;
        }
        WeightModel::new(&self.scenario)?;
        if self.scenario.is_track() {
            self.validate_epoch()?;
        }
        Ok(())
    }

    /// A track's epoch must hold the occasions of its largest budget: J·(T_s + T_L) ≤ T_e.
    fn validate_epoch(&self) -> Result<()> {
        let s = &self.scenario;
        let (epoch, occasion) = (s.epoch_s(), s.occasion_s());
        let budgets = self.budgets()?;
        for m in &self.methods {
            for &j in &budgets {
                let occasions = m.max_occasions(j);
                let needed = f64::from(occasions) * occasion;
                if needed > epoch * (1.0 + 1e-9) {
                    return Err(Error::invalid(
                        "track.epoch_ms",
                        epoch * 1e3,
                        format!(
                            "an epoch must hold its occasions: the {occasions} occasions of {} at J_max = {j} take \
                             {} ms at T_s + T_L = {} ms",
                            m.label,
                            needed * 1e3,
                            occasion * 1e3
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The RBs per AP of every sensing occasion the point's methods and budgets give, sorted,
    /// without repeats.
    pub fn rbs_per_ap(&self) -> Result<Vec<u32>> {
        let budgets = self.budgets()?;
        let mut rbs: Vec<u32> =
            self.methods.iter().flat_map(|m| budgets.iter().map(move |&j| m.rbs_per_occasion(j))).collect();
        rbs.sort_unstable();
        rbs.dedup();
        Ok(rbs)
    }
}

/// Which trials to run, under which seed, and how their results are kept.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    /// Master seed.
    pub seed: u64,
    /// Point stream (0 for common random numbers across points).
    pub stream: u64,
    /// Trial indices to run.
    pub trials: Range<u64>,
    /// Every trial's values, or their streaming statistics.
    pub storage: Storage,
}

impl RunConfig {
    /// Trials `trials` of point stream `stream` under `seed`, every trial's values kept.
    pub fn new(seed: u64, stream: u64, trials: Range<u64>) -> Self {
        RunConfig { seed, stream, trials, storage: Storage::Exact }
    }
}

/// The trials a run keeps every value of by default ([`Storage::for_run`]): the paper's
/// figures' 10⁵, whose outputs are thus exact.
pub const DEFAULT_EXACT_TRIALS: u64 = 100_000;

/// How a point's per-trial results are kept.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Storage {
    /// Every trial's values, in trial order: every statistic exact, memory growing with the
    /// trials (13-21 bytes per trial and cell).
    Exact,
    /// Streaming statistics: exact counts and histograms, mergeable moments (exact to
    /// rounding, [`moments`]) and a quantile sketch of relative accuracy
    /// `relative_accuracy` ([`sketch`]); memory independent of the trials.
    Streaming {
        /// The sketch's relative accuracy α.
        relative_accuracy: f64,
    },
}

impl Storage {
    /// Exact when the whole run (every shard of it) has at most `exact_trials` trials per
    /// point, else streaming with relative accuracy `relative_accuracy` (checked).
    pub fn for_run(trials: u64, exact_trials: u64, relative_accuracy: f64) -> Result<Storage> {
        Storage::Streaming { relative_accuracy }.check()?;
        Ok(if trials <= exact_trials { Storage::Exact } else { Storage::Streaming { relative_accuracy } })
    }

    /// Checks the sketch's accuracy: it must lie in [[`sketch::MIN_RELATIVE_ACCURACY`], 0.5].
    pub fn check(&self) -> Result<()> {
        match *self {
            Storage::Streaming { relative_accuracy } => {
                Stream::new(relative_accuracy).map(|_| ()).ok_or_else(|| invalid_accuracy(relative_accuracy))
            }
            Storage::Exact => Ok(()),
        }
    }
}

/// The error of a sketch accuracy outside [[`sketch::MIN_RELATIVE_ACCURACY`], 0.5].
fn invalid_accuracy(relative_accuracy: f64) -> Error {
    Error::invalid(
        "experiment.sketch_accuracy",
        relative_accuracy,
        format!("must lie in [{}, 0.5]", sketch::MIN_RELATIVE_ACCURACY),
    )
}

/// Per-trial results of one method at one budget, in trial order.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Cell {
    /// ‖q̂* − q‖, m.
    pub errors: Vec<f64>,
    /// Sensing iterations used.
    pub iterations: Vec<u16>,
    /// Iteration of convergence, 0 when the run did not converge.
    pub converged_at: Vec<u16>,
    /// A two-subset cycle occurred.
    pub cycled: Vec<bool>,
    /// Position error bound of the last sensed subset at the true target, m (when requested;
    /// 0 when the subset's geometry is singular).
    pub peb: Vec<f64>,
    /// Degenerate events, summed over the trials.
    pub diagnostics: Diagnostics,
    /// The streaming statistics of the trials ([`Storage::Streaming`]), in place of the
    /// per-trial columns above (which are then empty).
    pub stream: Option<CellStream>,
}

/// The streaming statistics of one method at one budget ([`Storage::Streaming`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellStream {
    /// ‖q̂* − q‖, m.
    pub error: Stream,
    /// Position error bound of the last sensed subset, m (no values unless requested).
    pub peb: TrialMoments,
    /// `iterations[i]`: trials that used i sensing iterations.
    pub iterations: Vec<u64>,
    /// `converged_at[c]`: trials that converged at iteration c (c = 0: did not converge).
    pub converged_at: Vec<u64>,
    /// Trials with a two-subset cycle.
    pub cycled: u64,
}

/// Adds `other`'s counts to `counts`, index by index.
fn add_counts(counts: &mut Vec<u64>, other: &[u64]) {
    if counts.len() < other.len() {
        counts.resize(other.len(), 0);
    }
    for (c, o) in counts.iter_mut().zip(other) {
        *c += o;
    }
}

/// Counts one trial in `counts[i]`.
fn count(counts: &mut Vec<u64>, i: usize) {
    if counts.len() <= i {
        counts.resize(i + 1, 0);
    }
    counts[i] += 1;
}

impl CellStream {
    fn new(relative_accuracy: f64) -> Result<Self> {
        let error = Stream::new(relative_accuracy).ok_or_else(|| invalid_accuracy(relative_accuracy))?;
        Ok(CellStream {
            error,
            peb: TrialMoments::default(),
            iterations: Vec::new(),
            converged_at: Vec::new(),
            cycled: 0,
        })
    }

    fn append(&mut self, other: CellStream) -> Result<()> {
        self.error.append(other.error).map_err(Error::Incompatible)?;
        self.peb.append(other.peb)?;
        add_counts(&mut self.iterations, &other.iterations);
        add_counts(&mut self.converged_at, &other.converged_at);
        self.cycled += other.cycled;
        Ok(())
    }

    /// Trials counted.
    pub fn trials(&self) -> u64 {
        self.error.count()
    }
}

impl Cell {
    fn new(storage: Storage) -> Result<Self> {
        let stream = match storage {
            Storage::Exact => None,
            Storage::Streaming { relative_accuracy } => Some(CellStream::new(relative_accuracy)?),
        };
        Ok(Cell { stream, ..Cell::default() })
    }

    fn push(&mut self, trial: u64, o: &Outcome, error: f64, peb: Option<f64>) -> Result<()> {
        let iterations = o.iterations.min(u16::MAX as u32) as u16;
        let converged_at = o.converged_at.map_or(0, |c| c.min(u16::MAX as u32) as u16);
        self.diagnostics.add(&o.diagnostics);
        let Some(s) = &mut self.stream else {
            self.errors.push(error);
            self.iterations.push(iterations);
            self.converged_at.push(converged_at);
            self.cycled.push(o.cycled_at.is_some());
            if let Some(p) = peb {
                self.peb.push(p);
            }
            return Ok(());
        };
        s.error.push(trial, error)?;
        if let Some(p) = peb {
            s.peb.push(trial, p)?;
        }
        count(&mut s.iterations, usize::from(iterations));
        count(&mut s.converged_at, usize::from(converged_at));
        s.cycled += u64::from(o.cycled_at.is_some());
        Ok(())
    }

    fn append(&mut self, mut other: Cell) -> Result<()> {
        match (&mut self.stream, other.stream.take()) {
            (Some(a), Some(b)) => a.append(b)?,
            (None, None) => {
                self.errors.append(&mut other.errors);
                self.iterations.append(&mut other.iterations);
                self.converged_at.append(&mut other.converged_at);
                self.cycled.append(&mut other.cycled);
                self.peb.append(&mut other.peb);
            }
            _ => {
                return Err(Error::Incompatible(
                    "the parts keep their trials differently (every value and streaming statistics)".into(),
                ));
            }
        }
        self.diagnostics.add(&other.diagnostics);
        Ok(())
    }

    /// Trials the cell holds.
    pub fn trials(&self) -> u64 {
        self.stream.as_ref().map_or(self.errors.len() as u64, CellStream::trials)
    }

    /// Drops the PEBs (a restriction to a spec that did not ask for them).
    pub fn clear_peb(&mut self) {
        self.peb.clear();
        if let Some(s) = &mut self.stream {
            s.peb = TrialMoments::default();
        }
    }
}

/// Per-trial results of one point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointResult {
    /// Budgets, in the order of `cells`' outer index.
    pub j_values: Vec<u32>,
    /// Method labels, in the order of `cells`' inner index.
    pub methods: Vec<String>,
    /// `cells[j_index * methods.len() + method_index]`.
    pub cells: Vec<Cell>,
    /// DL sum-rate R_0 per trial, bit/s (empty unless requested, and when streaming).
    pub sum_rate: Vec<f64>,
    /// The streaming statistics of the DL sum-rate ([`Storage::Streaming`], when requested).
    pub sum_rate_stream: Option<Stream>,
    /// The trials these results cover.
    pub trials: Range<u64>,
    /// Values per trial in every per-trial column: 1, or a track's judged epochs E − B
    /// (docs/tracking.md), each epoch's values in epoch order within its trial's.
    pub values_per_trial: u64,
}

impl PointResult {
    fn empty(
        j_values: Vec<u32>,
        methods: Vec<String>,
        trials: Range<u64>,
        storage: Storage,
        values_per_trial: u64,
    ) -> Result<Self> {
        let cell = Cell::new(storage)?;
        let cells = vec![cell; j_values.len() * methods.len()];
        Ok(PointResult {
            j_values,
            methods,
            cells,
            sum_rate: Vec::new(),
            sum_rate_stream: None,
            trials,
            values_per_trial,
        })
    }

    /// The DL sum-rate's statistics over the trials, when computed.
    pub fn sum_rate_summary(&self) -> Option<Summary> {
        match &self.sum_rate_stream {
            Some(s) => Some(Summary::of_stream(s).0),
            None => (!self.sum_rate.is_empty()).then(|| Summary::of(&self.sum_rate)),
        }
    }

    /// The cell of budget index `j` and method index `m`.
    pub fn cell(&self, j: usize, m: usize) -> &Cell {
        &self.cells[j * self.methods.len() + m]
    }

    /// Checks that the results are what they claim: one cell per (budget, method), and every
    /// per-trial column (errors, iterations, convergence, cycles, and the PEB and sum-rate
    /// when present) holding one value per trial of `trials`. Data read from disk is checked
    /// before it is trusted.
    pub fn check_consistent(&self) -> Result<()> {
        let n =
            self.trials.end.checked_sub(self.trials.start).ok_or_else(|| {
                Error::Incompatible(format!("the trial range {:?} is reversed", self.trials))
            })?;
        let trials_n = usize::try_from(n).map_err(|_| Error::Incompatible(format!("{n} trials")))?;
        // the per-trial columns hold `values_per_trial` values per trial (a track's epochs),
        // indexed trial·(values per trial) + epoch
        let per = self.values_per_trial;
        let values = |t: u64| t.checked_mul(per);
        let (Some(n), Some(v_start), Some(v_end)) =
            (values(n), values(self.trials.start), values(self.trials.end))
        else {
            return Err(Error::Incompatible(format!("{n} trials of {per} values")));
        };
        if per == 0 {
            return Err(Error::Incompatible("0 values per trial".into()));
        }
        let value_range = v_start..v_end;
        let n = usize::try_from(n).map_err(|_| Error::Incompatible(format!("{n} values")))?;
        if self.cells.len() != self.j_values.len() * self.methods.len() {
            return Err(Error::Incompatible(format!(
                "{} cells for {} budgets x {} methods",
                self.cells.len(),
                self.j_values.len(),
                self.methods.len()
            )));
        }
        let streaming = self.cells.first().is_some_and(|c| c.stream.is_some());
        for (i, c) in self.cells.iter().enumerate() {
            if let Some(s) = &c.stream {
                let trials = self.trials.clone();
                let bad =
                    |what: String| Error::Incompatible(format!("cell {i}: {what} for the trials {trials:?}"));
                s.error.check().map_err(&bad)?;
                s.peb.check().map_err(&bad)?;
                let counted = [s.iterations.iter().sum::<u64>(), s.converged_at.iter().sum::<u64>()];
                if s.error.moments.trials() != value_range && n > 0
                    || s.error.count() != n as u64
                    || counted.iter().any(|&c| c != n as u64)
                    || s.cycled > n as u64
                    || !(s.peb.count() == 0 || s.peb.trials() == value_range)
                    || !c.errors.is_empty()
                {
                    return Err(bad(format!(
                        "streaming statistics of {} errors, {} iteration counts, {} convergences and {} PEBs",
                        s.error.count(),
                        counted[0],
                        counted[1],
                        s.peb.count()
                    )));
                }
                continue;
            }
            if streaming {
                return Err(Error::Incompatible(format!("cell {i} keeps its trials unlike cell 0")));
            }
            let lengths = [c.errors.len(), c.iterations.len(), c.converged_at.len(), c.cycled.len()];
            if lengths.iter().any(|&l| l != n) || !(c.peb.is_empty() || c.peb.len() == n) {
                return Err(Error::Incompatible(format!(
                    "cell {i} holds {} errors, {} iteration counts, {} convergences, {} cycle flags and {} PEBs \
                     for the {n} values of the trials {:?}",
                    c.errors.len(),
                    c.iterations.len(),
                    c.converged_at.len(),
                    c.cycled.len(),
                    c.peb.len(),
                    self.trials
                )));
            }
        }
        let n = trials_n;
        if let Some(s) = &self.sum_rate_stream {
            s.check().map_err(Error::Incompatible)?;
            if s.count() != n as u64 || !self.sum_rate.is_empty() || !streaming {
                return Err(Error::Incompatible(format!(
                    "streaming sum-rates of {} trials for the {n} trials {:?}",
                    s.count(),
                    self.trials
                )));
            }
        }
        if !(self.sum_rate.is_empty() || self.sum_rate.len() == n) {
            return Err(Error::Incompatible(format!(
                "{} sum-rates for the {n} trials {:?}",
                self.sum_rate.len(),
                self.trials
            )));
        }
        Ok(())
    }

    /// Appends the results of the trials that follow these (shards are merged in order).
    pub fn append(&mut self, other: PointResult) -> Result<()> {
        if other.j_values != self.j_values
            || other.methods != self.methods
            || other.values_per_trial != self.values_per_trial
        {
            return Err(Error::Incompatible(
                "the parts have different budgets, methods or values per trial".into(),
            ));
        }
        if other.trials.start != self.trials.end {
            return Err(Error::Incompatible(format!(
                "trials {:?} do not continue trials {:?}",
                other.trials, self.trials
            )));
        }
        for (a, b) in self.cells.iter_mut().zip(other.cells) {
            a.append(b)?;
        }
        match (&mut self.sum_rate_stream, other.sum_rate_stream) {
            (Some(a), Some(b)) => a.append(b).map_err(Error::Incompatible)?,
            (None, None) => {}
            _ => return Err(Error::Incompatible("the parts differ in their sum-rates".into())),
        }
        self.sum_rate.extend(other.sum_rate);
        self.trials.end = other.trials.end;
        Ok(())
    }
}

/// Everything shared by the trials of a point: validated once, then used by every trial.
pub struct PointRunner<'a> {
    spec: &'a PointSpec,
    budgets: Vec<u32>,
    labels: Vec<String>,
    sensor: Sensor,
    /// The edge server's parts, from the scenario.
    model: ServerModel,
    seed: u64,
    stream: u64,
    storage: Storage,
    /// The tracker of a track's epochs (its gates computed once per point; `None` for the
    /// paper's single localization, which has no epochs to track).
    tracker: Option<crate::tracking::tracker::TrackerModel>,
}

impl<'a> PointRunner<'a> {
    /// Validates `spec` and prepares its trials under `seed` and point stream `stream`.
    pub fn new(spec: &'a PointSpec, seed: u64, stream: u64) -> Result<Self> {
        spec.validate()?;
        Ok(PointRunner {
            spec,
            budgets: spec.budgets()?,
            labels: spec.methods.iter().map(|m| m.label.clone()).collect(),
            sensor: Sensor::new(&spec.scenario),
            model: ServerModel::new(&spec.scenario)?,
            seed,
            stream,
            storage: Storage::Exact,
            tracker: spec.scenario.is_track().then(|| {
                crate::tracking::tracker::TrackerModel::new(
                    &spec.scenario.estimator,
                    spec.scenario.deployment.area(),
                )
            }),
        })
    }

    /// The runner keeping its results as `storage` says (every value by default).
    pub fn with_storage(mut self, storage: Storage) -> Result<Self> {
        storage.check()?;
        self.storage = storage;
        Ok(self)
    }

    /// No results yet, for the trials `range` (none of them run).
    fn empty_result(&self, range: Range<u64>) -> Result<PointResult> {
        let per =
            if self.spec.scenario.is_track() { u64::from(self.spec.scenario.track.scored()) } else { 1 };
        let mut r = PointResult::empty(self.budgets.clone(), self.labels.clone(), range, self.storage, per)?;
        if let (Storage::Streaming { relative_accuracy }, true) = (self.storage, self.spec.sum_rate) {
            r.sum_rate_stream = Stream::new(relative_accuracy);
        }
        Ok(r)
    }

    /// Runs the trials `range` on the calling thread, [`BATCH_TRIALS`] at a time, with the
    /// results of each trial exactly those of the trial run on its own, kept in trial order.
    pub fn run_trials(&self, range: Range<u64>) -> Result<PointResult> {
        let mut part = self.empty_result(range.clone())?;
        let trials: Vec<u64> = range.collect();
        for batch in trials.chunks(BATCH_TRIALS) {
            self.run_batch(batch, &mut part)?;
        }
        Ok(part)
    }

    fn key(&self, trial: u64, purpose: Purpose) -> seeding::TrialRng {
        trial_rng(self.seed, self.stream, trial, purpose)
    }

    fn deployment(&self, trial: u64) -> Deployment {
        trial_deployment(&self.spec.scenario, self.seed, self.stream, trial)
    }

    fn server<'s>(&'s self, deployment: &'s Deployment) -> EdgeServer<'s> {
        self.model.server(&deployment.aps, &deployment.axes)
    }

    /// One method's run in trial `trial` with budget `j_max`, exactly as the Monte Carlo trial
    /// runs it; with `record`, every iteration is kept.
    fn run_method(
        &self,
        trial: u64,
        deployment: &Deployment,
        method: &Method,
        j_max: u32,
        record: bool,
    ) -> Result<Outcome> {
        let mut world = SimulatedWorld::new(deployment, &self.sensor, self.key(trial, Purpose::World));
        let mut outcome = self.server(deployment).run(
            method,
            j_max,
            &mut world,
            &mut self.key(trial, Purpose::Server),
            record,
        )?;
        add_world_events(&mut outcome, &world.events, &world.deployment.links);
        Ok(outcome)
    }

    /// The deployment of trial `trial` and the recorded run of method `method` (an index into
    /// the spec's methods) with the largest budget: the trial as the Monte Carlo engine saw it.
    pub fn trace(&self, trial: u64, method: usize) -> Result<(Deployment, Outcome)> {
        let m = self.spec.methods.get(method).ok_or_else(|| {
            Error::invalid("method", method, format!("must be < {}", self.spec.methods.len()))
        })?;
        let deployment = self.deployment(trial);
        let outcome = self.run_method(trial, &deployment, m, self.top_budget(), true)?;
        Ok((deployment, outcome))
    }

    /// The trials `trials`: every method's runs in all of them first (batched), then each
    /// trial's results in trial order, with the first error that the trials run one by one
    /// (method by method, budget by budget) would have met.
    fn run_batch(&self, trials: &[u64], out: &mut PointResult) -> Result<()> {
        if self.spec.scenario.is_track() {
            return trials.iter().try_for_each(|&t| self.record_track_trial(t, out));
        }
        let deployments: Vec<Deployment> = trials.iter().map(|&t| self.deployment(t)).collect();
        let mut outcomes: Vec<Vec<Result<Vec<Outcome>>>> = self
            .spec
            .methods
            .iter()
            .map(|method| self.budget_outcomes(trials, &deployments, method))
            .collect();
        for (ti, (&trial, deployment)) in trials.iter().zip(&deployments).enumerate() {
            let per_method = outcomes
                .iter_mut()
                .map(|of_method| std::mem::replace(&mut of_method[ti], Ok(Vec::new())))
                .collect::<Result<Vec<_>>>()?;
            self.record_trial(trial, deployment, per_method, out)?;
        }
        Ok(())
    }

    /// Appends one trial's results: `per_method[m][j]` is method m's outcome at budget index
    /// j; the PEB and the sum-rate are computed here when the spec asks for them.
    fn record_trial(
        &self,
        trial: u64,
        deployment: &Deployment,
        per_method: Vec<Vec<Outcome>>,
        out: &mut PointResult,
    ) -> Result<()> {
        let n_methods = self.spec.methods.len();
        for ((mi, method), per_budget) in self.spec.methods.iter().enumerate().zip(per_method) {
            for ((ji, &j), outcome) in self.budgets.iter().enumerate().zip(per_budget) {
                let peb = self.spec.peb.then(|| self.peb(deployment, &outcome, method, j));
                let error = outcome.estimate.distance(deployment.target);
                out.cells[ji * n_methods + mi].push(trial, &outcome, error, peb)?;
            }
        }
        self.record_sum_rate(trial, deployment, out)
    }

    /// The DL sum-rate of trial `trial` (eqs. 6-7), when the spec asks for it: users dropped
    /// around the deployment's APs from the trial's own stream.
    fn record_sum_rate(&self, trial: u64, deployment: &Deployment, out: &mut PointResult) -> Result<()> {
        if self.spec.sum_rate {
            let s = &self.spec.scenario;
            let users = drop_users(&deployment.aps, &s.deployment, &mut self.key(trial, Purpose::Users));
            let rate = downlink_sum_rate(&deployment.aps, &users, &s.radio);
            match &mut out.sum_rate_stream {
                Some(stream) => stream.push(trial, rate)?,
                None => out.sum_rate.push(rate),
            }
        }
        Ok(())
    }

    /// `method`'s outcome at every budget in each of the trials `trials`: truncations of the
    /// run with the largest budget where that is exact ([`Method::truncation_exact`]), else
    /// one run per budget (a trial's error, if any, that of its first failing budget in the
    /// point's order).
    fn budget_outcomes(
        &self,
        trials: &[u64],
        deployments: &[Deployment],
        method: &Method,
    ) -> Vec<Result<Vec<Outcome>>> {
        if method.truncation_exact() {
            return self
                .run_methods(trials, deployments, method, self.top_budget())
                .into_iter()
                .map(|r| r.map(|long| self.truncations(&long)))
                .collect();
        }
        let mut per_trial: Vec<Vec<Result<Outcome>>> = trials.iter().map(|_| Vec::new()).collect();
        for &j in &self.budgets {
            for (runs, run) in per_trial.iter_mut().zip(self.run_methods(trials, deployments, method, j)) {
                runs.push(run);
            }
        }
        per_trial.into_iter().map(|runs| runs.into_iter().collect()).collect()
    }

    /// The largest budget of the point.
    fn top_budget(&self) -> u32 {
        self.budgets.iter().copied().max().unwrap_or(1)
    }

    /// The outcome at every budget of the point, from the run `long` with the largest budget
    /// (where truncating is exact, [`Method::truncation_exact`]).
    fn truncations(&self, long: &Outcome) -> Vec<Outcome> {
        let j_top = self.top_budget();
        self.budgets.iter().map(|&j| if j == j_top { long.clone() } else { long.truncated(j) }).collect()
    }

    /// `method`'s run with budget `j_max` in each of the trials `trials` (deployments
    /// `deployments`), each exactly as [`PointRunner::run_method`] runs it: the sessions advance
    /// together, one sensing occasion at a time, and their P2 problems are solved in one batch.
    fn run_methods(
        &self,
        trials: &[u64],
        deployments: &[Deployment],
        method: &Method,
        j_max: u32,
    ) -> Vec<Result<Outcome>> {
        let servers: Vec<EdgeServer> = deployments.iter().map(|d| self.server(d)).collect();
        let mut worlds: Vec<SimulatedWorld<'_, seeding::TrialRng>> = trials
            .iter()
            .zip(deployments)
            .map(|(&t, deployment)| {
                SimulatedWorld::new(deployment, &self.sensor, self.key(t, Purpose::World))
            })
            .collect();
        let mut rngs: Vec<seeding::TrialRng> = trials.iter().map(|&t| self.key(t, Purpose::Server)).collect();
        let mut sessions: Vec<Result<Session>> = servers
            .iter()
            .zip(&mut rngs)
            .map(|(server, rng)| server.session(method, j_max, rng, false))
            .collect();
        loop {
            let mut owners = Vec::with_capacity(sessions.len());
            let mut problems = Vec::with_capacity(sessions.len());
            let mut failed = Vec::new();
            for (i, (session, world)) in sessions.iter_mut().zip(&mut worlds).enumerate() {
                let Ok(session) = session else { continue };
                match session.observe(world) {
                    Ok(Some(problem)) => {
                        owners.push(i);
                        problems.push(problem);
                    }
                    Ok(None) => {}
                    Err(e) => failed.push((i, e)),
                }
            }
            if problems.is_empty() && failed.is_empty() {
                break;
            }
            let estimates = self.model.estimator.estimate_batch(&problems);
            drop(problems);
            for (i, e) in failed {
                sessions[i] = Err(e);
            }
            for (i, estimate) in owners.into_iter().zip(estimates) {
                // (an owner's session is one that returned a problem, so it is `Ok`)
                if let Ok(session) = &mut sessions[i]
                    && let Err(e) = estimate.and_then(|e| session.conclude(e, &mut rngs[i]))
                {
                    sessions[i] = Err(e);
                }
            }
        }
        sessions
            .into_iter()
            .zip(&worlds)
            .map(|(session, world)| {
                session.map(|s| {
                    let mut outcome = s.finish();
                    add_world_events(&mut outcome, &world.events, &world.deployment.links);
                    outcome
                })
            })
            .collect()
    }

    /// PEB of the last subset the run sensed, at the true target, with its samples: the
    /// noise-only bound of the point's ranging (the complex-noise RSS bound, the ToA bound of
    /// the pilot layout, or both for hybrid ranging).
    fn peb(&self, d: &Deployment, o: &Outcome, method: &Method, j: u32) -> f64 {
        let Some(last) = o.steps.last() else { return 0.0 };
        if last.subset.iter().any(|&n| d.target.distance(d.aps[n]) < 1e-9) {
            return 0.0;
        }
        let fim = self.occasion_information(d, &last.subset, d.target, method.rbs_per_occasion(j));
        invertible(&fim).map_or(0.0, |det| (fim.trace() / det).sqrt())
    }

    /// The noise-only Fisher information (1/m²) of the reports of `subset` with `rbs` RBs of
    /// pilots each about a target at `target`: Σ_n u_n u_nᵀ / CRLB(d_n) of the point's ranging
    /// (the complex-noise RSS bound, the ToA bound of the pilot layout, or both for hybrid
    /// ranging) and, with angles, the bearings' terms at the angle bound of the channel's
    /// coherent part. APs on the target (within 1 nm) have no direction and are left out. The
    /// PEB's matrix, and each occasion's term of a track's posterior CRB.
    fn occasion_information(&self, d: &Deployment, subset: &[usize], target: Point, rbs: u32) -> Sym2 {
        let samples = self.sensor.antennas as u64 * self.sensor.res_per_rb as u64 * rbs as u64;
        let link = &self.sensor.link;
        let ranging = self.spec.scenario.sensing.ranging;
        // the layout was validated for every occasion of the point (RSS has no bandwidth term)
        let beta = match ranging {
            Ranging::Rss => 0.0,
            _ => self.spec.scenario.pilot_layout(rbs).map_or(0.0, |l| l.rms_bandwidth_hz()),
        };
        let mut info = Sym2::default();
        for &n in subset {
            let s = d.aps[n];
            let v = target - s;
            let r = v.norm();
            if r < 1e-9 {
                continue;
            }
            info.add_rank_one(1.0 / crlb_range(ranging, link, r, samples, beta), v * (1.0 / r));
            if let Some(array) = self.sensor.array() {
                let res = samples as f64 / f64::from(self.sensor.antennas);
                let a = array.angular_information(v.y.atan2(v.x) - d.axis(n));
                let var_b = crlb_angle(link, r, res, self.model.weights.coherence, a);
                add_bearing_information(&mut info, target, s, var_b);
            }
        }
        info
    }
}

/// The deployment of trial `trial` of point stream `stream` under `seed`, as every trial of the
/// engine draws it: the positions from the trial's deployment stream and, when the scenario
/// measures angles, the arrays' axes from a stream of their own (so positions do not change).
pub fn trial_deployment(scenario: &Scenario, seed: u64, stream: u64, trial: u64) -> Deployment {
    let params = &scenario.deployment;
    let mut d = Deployment::random(params, &mut trial_rng(seed, stream, trial, Purpose::Deployment));
    if scenario.sensing.ranging.uses_aoa() {
        d.orient(params, &mut trial_rng(seed, stream, trial, Purpose::Arrays));
    }
    if let Some(hall) = scenario.hall() {
        d.draw_links(&hall, &mut trial_rng(seed, stream, trial, Purpose::Links));
    }
    d
}

/// Adds the world's truth-based counts of each sensing occasion to the step it belongs to
/// (so that truncated outcomes keep exactly their own) and to the run's total.
/// In a factory hall (`links` of the deployment, one per AP), also classifies each occasion's
/// reports by the truth: over blocked links excluded or kept, over LOS links excluded.
fn add_world_events(outcome: &mut Outcome, events: &[OccasionEvents], links: &[Link]) {
    for (step, e) in outcome.steps.iter_mut().zip(events) {
        let (mut nlos_excluded, mut nlos_kept, mut los_excluded) = (0, 0, 0);
        for (ap, l) in step.subset.iter().filter_map(|&ap| links.get(ap).map(|l| (ap, l))) {
            match (l.los, step.excluded.contains(&ap)) {
                (false, true) => nlos_excluded += 1,
                (false, false) => nlos_kept += 1,
                (true, true) => los_excluded += 1,
                (true, false) => {}
            }
        }
        for d in [&mut step.diagnostics, &mut outcome.diagnostics] {
            d.toa_outliers += e.toa_outliers;
            d.sensed_reports += e.reports;
            d.los_reports += e.los_reports;
            d.nlos_excluded += nlos_excluded;
            d.nlos_kept += nlos_kept;
            d.los_excluded += los_excluded;
        }
    }
}

/// Runs the trials `cfg.trials` of a point; `progress` is told how many trials finished.
pub fn run_point(spec: &PointSpec, cfg: &RunConfig, progress: &(dyn Fn(u64) + Sync)) -> Result<PointResult> {
    run_point_cancellable(spec, cfg, progress, &AtomicBool::new(false))
}

/// [`run_point`] that gives up with [`Error::Interrupted`] once `cancel` is set (checked
/// before each chunk of [`chunk_trials`] trials starts). The results of a run that is not
/// cancelled are those of [`run_point`].
pub fn run_point_cancellable(
    spec: &PointSpec,
    cfg: &RunConfig,
    progress: &(dyn Fn(u64) + Sync),
    cancel: &AtomicBool,
) -> Result<PointResult> {
    let runner = PointRunner::new(spec, cfg.seed, cfg.stream)?.with_storage(cfg.storage)?;
    let chunk = chunk_trials(cfg.trials.end - cfg.trials.start);
    let chunks = (cfg.trials.end - cfg.trials.start).div_ceil(chunk);
    // the units' results are joined as they finish, neighbour to neighbour (rayon's reduction
    // keeps their order): a join is exact and independent of the split (concatenation, or the
    // streaming statistics' merge), so the result is the same for any thread count, and memory
    // holds a few units' results at a time, not every unit's
    let joined = (0..chunks)
        .into_par_iter()
        .map(|c| {
            let start = cfg.trials.start + c * chunk;
            let range = start..(start + chunk).min(cfg.trials.end);
            if cancel.load(Ordering::Relaxed) {
                return Err(Error::Interrupted("the run was cancelled".into()));
            }
            let part = runner.run_trials(range.clone());
            progress(range.end - range.start);
            part
        })
        .reduce_with(|a, b| {
            // the first error in trial order wins
            let mut a = a?;
            a.append(b?)?;
            Ok(a)
        });
    joined.unwrap_or_else(|| runner.empty_result(cfg.trials.clone()))
}

/// Statistics of one method at one budget.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellSummary {
    /// J_max.
    pub j_max: u32,
    /// Method label.
    pub method: String,
    /// Localisation error ‖q̂* − q‖, m.
    pub error: Summary,
    /// The error's CDF: its quantiles at the levels (i + ½)/[`stats::CDF_POINTS`], m.
    pub error_cdf: Vec<f64>,
    /// Mean sensing iterations used.
    pub iterations_mean: f64,
    /// Iterations to convergence.
    pub iterations: IterationHistogram,
    /// Fraction of trials that converged within the budget.
    pub converged_fraction: f64,
    /// Fraction of trials with a two-subset cycle.
    pub cycled_fraction: f64,
    /// Throughput loss with the whole budget reserved: J_max·ρ/(F·N_RB) (Fig. 5a).
    pub loss_reserved: f64,
    /// Mean throughput loss if unused iterations' RBs are released after convergence.
    pub loss_released_mean: f64,
    /// Mean position error bound of the last subset at the true target, m (0 if not computed).
    pub peb_mean: f64,
    /// Degenerate events.
    pub diagnostics: Diagnostics,
    /// A track's statistics (docs/tracking.md); the ones above are then per judged epoch,
    /// over the epochs of every track.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub track: Option<TrackSummary>,
}

/// The statistics of a point's tracks, over their judged epochs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackSummary {
    /// Tracks.
    pub tracks: u64,
    /// Judged epochs per track, E − B.
    pub epochs: u64,
    /// RMSE of the epochs' errors, √(mean e²), m.
    pub rmse_m: f64,
    /// The share of the judged epochs whose error exceeded `track.loss_threshold_m`.
    pub loss_rate: f64,
}

impl CellSummary {
    /// Adds the track statistics of a cell whose values are `epochs` judged epochs per track.
    fn with_track(mut self, scenario: &Scenario) -> Self {
        if !scenario.is_track() {
            return self;
        }
        let e = &self.error;
        let epochs = u64::from(scenario.track.scored());
        let n = e.n.max(1) as f64;
        let mean_square = e.mean * e.mean + e.std * e.std * (n - 1.0) / n;
        self.track = Some(TrackSummary {
            tracks: e.n / epochs,
            epochs,
            rmse_m: mean_square.max(0.0).sqrt(),
            loss_rate: f64::from(self.diagnostics.lost_epochs) / n,
        });
        self
    }

    /// Summarises a cell of `method` at budget `j_max`.
    pub fn of(cell: &Cell, scenario: &Scenario, method: &Method, j_max: u32) -> Self {
        // RBs per sensing occasion (Benchmark 1 spends J_max·ρ in its one occasion)
        let rbs = rbs_per_iteration(scenario.selection.k, method.rbs_per_occasion(j_max));
        if let Some(s) = &cell.stream {
            return Self::of_stream(s, cell.diagnostics, scenario, method, j_max, rbs).with_track(scenario);
        }
        let n = cell.errors.len().max(1) as f64;
        let released: f64 =
            cell.iterations.iter().map(|&i| throughput_loss(&scenario.frame, rbs, i as u32)).sum::<f64>() / n;
        let (error, error_cdf) = Summary::of_with_cdf(&cell.errors);
        CellSummary {
            j_max,
            method: method.label.clone(),
            error,
            error_cdf,
            iterations_mean: cell.iterations.iter().map(|&i| i as f64).sum::<f64>() / n,
            iterations: IterationHistogram::of(&cell.converged_at, j_max),
            converged_fraction: cell.converged_at.iter().filter(|&&c| c > 0).count() as f64 / n,
            cycled_fraction: cell.cycled.iter().filter(|&&c| c).count() as f64 / n,
            loss_reserved: throughput_loss(&scenario.frame, rbs, method.max_occasions(j_max)),
            loss_released_mean: released,
            peb_mean: if cell.peb.is_empty() {
                0.0
            } else {
                cell.peb.iter().sum::<f64>() / cell.peb.len() as f64
            },
            diagnostics: cell.diagnostics,
            track: None,
        }
        .with_track(scenario)
    }
}

impl CellSummary {
    /// [`CellSummary::of`] a cell's streaming statistics: the counts and histograms exact,
    /// the error's moments exact to rounding and its quantiles within the sketch's bound.
    fn of_stream(
        s: &CellStream,
        diagnostics: Diagnostics,
        scenario: &Scenario,
        method: &Method,
        j_max: u32,
        rbs: u64,
    ) -> Self {
        let n = s.trials().max(1) as f64;
        let used: u64 = s.iterations.iter().enumerate().map(|(i, &c)| i as u64 * c).sum();
        let released: f64 = s
            .iterations
            .iter()
            .enumerate()
            .map(|(i, &c)| c as f64 * throughput_loss(&scenario.frame, rbs, i as u32))
            .sum::<f64>()
            / n;
        let (error, error_cdf) = Summary::of_stream(&s.error);
        let converged = s.trials() - s.converged_at.first().copied().unwrap_or(0);
        CellSummary {
            j_max,
            method: method.label.clone(),
            error,
            error_cdf,
            iterations_mean: used as f64 / n,
            iterations: IterationHistogram::of_counts(&s.converged_at, j_max),
            converged_fraction: converged as f64 / n,
            cycled_fraction: s.cycled as f64 / n,
            loss_reserved: throughput_loss(&scenario.frame, rbs, method.max_occasions(j_max)),
            loss_released_mean: released,
            peb_mean: s.peb.moments().mean,
            diagnostics,
            track: None,
        }
    }
}

impl PointResult {
    /// Summaries of every (budget, method) cell, budget-major.
    pub fn summaries(&self, spec: &PointSpec) -> Vec<CellSummary> {
        let mut out = Vec::with_capacity(self.cells.len());
        for (ji, &j) in self.j_values.iter().enumerate() {
            for (mi, m) in spec.methods.iter().enumerate() {
                out.push(CellSummary::of(self.cell(ji, mi), &spec.scenario, m, j));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{
        BiasCorrection, FadingKind, Fuse, PilotKind, StartKind, ToaEstimatorKind, WeightsKind,
    };

    #[test]
    fn work_units_are_whole_batches_and_split_small_points() {
        let batch = BATCH_TRIALS as u64;
        for trials in [0, 1, 63, 64, 65, 256, 400, 511, 512, 2048, 100_000, u64::MAX] {
            let c = chunk_trials(trials);
            assert!(c >= batch && c <= CHUNK_TRIALS && c.is_multiple_of(batch), "{trials}: {c}");
        }
        // a point of 256 or 400 trials makes at least 4 units; a large one keeps 256 each
        assert_eq!((chunk_trials(256), chunk_trials(400), chunk_trials(100_000)), (64, 64, 256));
    }

    /// One trial run on its own, method by method and budget by budget, with
    /// [`EdgeServer::run`] and one P2 solve at a time: the definition that
    /// [`PointRunner::run_trials`] must reproduce.
    fn run_trial_alone(r: &PointRunner, trial: u64, out: &mut PointResult) -> Result<()> {
        let deployment = r.deployment(trial);
        let mut per_method = Vec::new();
        for method in &r.spec.methods {
            let run = |j| r.run_method(trial, &deployment, method, j, false);
            per_method.push(if method.truncation_exact() {
                r.truncations(&run(r.top_budget())?)
            } else {
                r.budgets.iter().map(|&j| run(j)).collect::<Result<_>>()?
            });
        }
        r.record_trial(trial, &deployment, per_method, out)
    }

    #[test]
    fn batched_trials_are_the_trials_run_one_by_one() {
        let mut rayleigh = Scenario::default();
        rayleigh.channel.fading = FadingKind::Rayleigh;
        rayleigh.channel.antennas = 2;
        rayleigh.selection.k = 4;
        let mut single_start = Scenario::default();
        single_start.estimator.start = StartKind::Centroid;
        // beyond the paper: ToA and hybrid ranging, fusion of every report, fading-aware
        // weights, bias correction, multipath (the world's outlier counts included)
        let mut toa = Scenario::default();
        toa.channel.fading = FadingKind::Rayleigh;
        toa.sensing.ranging = Ranging::Toa;
        toa.sensing.pilots = PilotKind::Comb;
        toa.estimator.fuse = Fuse::All;
        let mut hybrid = toa.clone();
        hybrid.sensing.ranging = Ranging::Hybrid;
        hybrid.estimator.weights = WeightsKind::FadingAware;
        hybrid.sensing.bias_correction = BiasCorrection::FadingMean;
        hybrid.estimator.fuse = Fuse::Latest;
        let mut tdl = toa.clone();
        tdl.channel.fading = FadingKind::Tdl;
        tdl.sensing.toa_estimator = ToaEstimatorKind::FirstPath;
        for (scenario, j_values) in [
            (Scenario::default(), vec![1, 2, 4]),
            (rayleigh, vec![3, 1]),
            (single_start, vec![2]),
            (toa, vec![1, 3]),
            (hybrid, vec![2, 4]),
            (tdl, vec![3]),
        ] {
            let spec =
                PointSpec { scenario, methods: Method::paper_fig3(), j_values, sum_rate: true, peb: true };
            let runner = PointRunner::new(&spec, 11, 3).unwrap();
            // more than two batches, the last one partial, and a range that does not start at 0
            for range in [0..150, 37..101] {
                let batched = runner.run_trials(range.clone()).unwrap();
                let mut alone = runner.empty_result(range.clone()).unwrap();
                for t in range {
                    run_trial_alone(&runner, t, &mut alone).unwrap();
                }
                assert_eq!(batched, alone);
                assert!(batched.cells.iter().all(|c| !c.errors.is_empty()));
            }
        }
    }
}
