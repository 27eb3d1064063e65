//! A point's statistics: per (budget, method) the [`CellSummary`] of its cell (the error's
//! moments, quantiles and CDF, the iterations, the throughput loss, the PEB, the counts) and,
//! for tracks, the [`TrackSummary`].

use super::counts::Counts;
use super::result::{Cell, CellStream, PointResult};
use super::spec::PointSpec;
use super::stats::{IterationHistogram, Summary};
use crate::edge_server::Method;
use crate::frame::{rbs_per_iteration, throughput_loss};
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};

/// Statistics of one method at one budget.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellSummary {
    /// J_max.
    pub j_max: u32,
    /// Method label.
    pub method: String,
    /// Localisation error ‖q̂* − q‖, m.
    pub error: Summary,
    /// The error's CDF: its quantiles at the levels (i + ½)/[`super::stats::CDF_POINTS`], m.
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
    /// Degenerate events: the edge server's, its tracker's and the world's.
    pub counts: Counts,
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
            loss_rate: f64::from(self.counts.world.lost_epochs) / n,
        });
        self
    }

    /// Summarises a cell of `method` at budget `j_max`.
    pub fn of(cell: &Cell, scenario: &Scenario, method: &Method, j_max: u32) -> Self {
        // RBs per sensing occasion (Benchmark 1 spends J_max·ρ in its one occasion)
        let rbs = rbs_per_iteration(scenario.selection.k, method.rbs_per_occasion(j_max));
        if let Some(s) = &cell.stream {
            return Self::of_stream(s, cell.counts, scenario, method, j_max, rbs).with_track(scenario);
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
            counts: cell.counts,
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
        counts: Counts,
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
            counts,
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
