//! A point's results: per (budget, method) a [`Cell`] of every trial's values in trial order
//! (or their streaming statistics), gathered in a [`PointResult`] that shards append to and
//! that is checked before it is trusted.

use super::counts::Counts;
use super::moments::TrialMoments;
use super::spec::{Storage, invalid_accuracy};
use super::stats::{Stream, Summary};
use crate::edge_server::Outcome;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::ops::Range;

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
    /// Degenerate events, summed over the trials: the edge server's, its tracker's and the
    /// world's.
    pub counts: Counts,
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

    /// Appends one trial's (or one track epoch's, indexed `trial`) run `o` with its `counts`,
    /// its error and its PEB.
    pub(super) fn push(
        &mut self,
        trial: u64,
        o: &Outcome,
        counts: &Counts,
        error: f64,
        peb: Option<f64>,
    ) -> Result<()> {
        let iterations = o.iterations.min(u16::MAX as u32) as u16;
        let converged_at = o.converged_at.map_or(0, |c| c.min(u16::MAX as u32) as u16);
        self.counts.add(counts);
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
        self.counts.add(&other.counts);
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
    pub(super) fn empty(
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
