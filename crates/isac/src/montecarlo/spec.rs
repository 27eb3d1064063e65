//! What a point is and how its trials' results are kept: the [`PointSpec`] (a scenario, the
//! methods compared and the budgets reported), the [`RunConfig`] (which trials under which
//! seed) and the [`Storage`] (every value, or streaming statistics).

use super::sketch;
use super::stats::Stream;
use crate::edge_server::Method;
use crate::error::{Error, Result};
use crate::scenario::Scenario;
use crate::weights::WeightModel;
use serde::{Deserialize, Serialize};
use std::ops::Range;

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
pub(super) fn invalid_accuracy(relative_accuracy: f64) -> Error {
    Error::invalid(
        "experiment.sketch_accuracy",
        relative_accuracy,
        format!("must lie in [{}, 0.5]", sketch::MIN_RELATIVE_ACCURACY),
    )
}
