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
//!
//! | concept | file |
//! |---|---|
//! | a point and how its results are kept ([`PointSpec`], [`RunConfig`], [`Storage`]) | `spec.rs` |
//! | its results, cell by cell, checked and appended ([`Cell`], [`PointResult`]) | `result.rs` |
//! | a point's trials run batch by batch ([`PointRunner`]) | `runner.rs` |
//! | what a point's trials share, their streams and deployments | `context.rs` |
//! | the runner of single localizations, batched | `trials.rs` |
//! | the runner of tracks, and the posterior CRB | `track.rs` |
//! | the counts by who makes them, the world's classification of blocked reports | `counts.rs` |
//! | the statistics of a cell ([`CellSummary`], [`TrackSummary`]) | `summary.rs` |
//! | random streams; streaming moments, the sketch, summaries | `seeding.rs`; `moments.rs`, `sketch.rs`, `stats.rs` |

mod context;
pub mod counts;
pub mod moments;
mod result;
mod runner;
pub mod seeding;
pub mod sketch;
mod spec;
pub mod stats;
mod summary;
pub mod track;
mod trials;

pub use context::{trial_deployment, trial_deployment_in};
pub use counts::{Counts, TrialRun, WorldCounts};
pub use result::{Cell, CellStream, PointResult};
pub use runner::PointRunner;
pub use spec::{DEFAULT_EXACT_TRIALS, PointSpec, RunConfig, Storage};
pub use summary::{CellSummary, TrackSummary};
pub use track::EpochOutcome;

use crate::error::{Error, Result};
use rayon::prelude::*;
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
