//! Raw per-trial results on disk: shard outputs (`isac run --shard I/N`, combined by
//! `isac merge`) and the checkpoints that make an interrupted run resumable.
//!
//! A part file is one JSON header line (what was run: the experiment's source text, its
//! configuration hash, seed, trials, shard) followed by the postcard encoding of the raw
//! per-trial results of some of its point groups. Merging concatenates trial ranges in order,
//! so merged statistics are bit-identical to those of an unsharded run.

use crate::experiment::Experiment;
use crate::output::write_atomic_with;
use anyhow::{Context, Result, bail};
use isac::montecarlo::PointResult;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::ops::Range;
use std::path::Path;

/// Format tag of the header.
const FORMAT: &str = "isac-part-1";

/// What a part file holds.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    /// `FORMAT`.
    pub format: String,
    /// Crate version that wrote it.
    pub version: String,
    /// Experiment name.
    pub experiment: String,
    /// Hash of the resolved configuration (every point's scenario, the methods, the options).
    pub config_hash: String,
    /// The experiment file's text (so `merge` can rebuild the outputs).
    pub source: String,
    /// Plots to produce (all of the experiment's when absent).
    pub plots: Option<Vec<String>>,
    /// Master seed.
    pub seed: u64,
    /// Trials per point of the whole run.
    pub trials: u64,
    /// This shard's index (0-based) and the number of shards.
    pub shard: u64,
    /// Number of shards.
    pub shards: u64,
    /// The trials this part covers.
    pub trial_range: Range<u64>,
    /// Indices of the point groups in the body, in order.
    pub groups: Vec<usize>,
}

/// 64-bit FNV-1a of `bytes`, as hex.
fn fnv1a(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Hash of everything that determines an experiment's per-trial results (seed and trials
/// are checked separately).
pub fn config_hash(exp: &Experiment) -> String {
    let m = &exp.file.experiment;
    let canonical = serde_json::json!({
        "name": m.name,
        "independent_points": m.independent_points,
        "sum_rate": m.sum_rate,
        "peb": m.peb,
        "methods": exp.methods,
        "points": exp.points.iter().map(|p| &p.scenario).collect::<Vec<_>>(),
    });
    fnv1a(canonical.to_string().as_bytes())
}

/// Trials of shard `i` of `n` out of `trials`: contiguous, balanced, covering 0..trials.
pub fn shard_range(trials: u64, i: u64, n: u64) -> Range<u64> {
    let at = |k: u64| ((trials as u128 * k as u128) / n as u128) as u64;
    at(i)..at(i + 1)
}

/// Writes a part file atomically, streaming the results so that they are not copied in memory.
pub fn write(path: &Path, header: &Header, results: &[PointResult]) -> Result<()> {
    write_atomic_with(path, |tmp| {
        let mut out = std::io::BufWriter::new(std::fs::File::create(tmp)?);
        serde_json::to_writer(&mut out, header)?;
        out.write_all(b"\n")?;
        postcard::to_io(results, out).context("encoding the results")?.flush()?;
        Ok(())
    })
}

/// Reads a part file.
pub fn read(path: &Path) -> Result<(Header, Vec<PointResult>)> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let Some(split) = bytes.iter().position(|&b| b == b'\n') else {
        bail!("{} is not an isac part file (no header line)", path.display());
    };
    let header: Header = serde_json::from_slice(&bytes[..split])
        .with_context(|| format!("{} is not an isac part file (bad header)", path.display()))?;
    if header.format != FORMAT {
        bail!("{}: format `{}`, expected `{FORMAT}`", path.display(), header.format);
    }
    let results: Vec<PointResult> = postcard::from_bytes(&bytes[split + 1..])
        .with_context(|| format!("{}: the results are truncated or corrupt", path.display()))?;
    if results.len() != header.groups.len() {
        bail!("{}: {} results for {} groups", path.display(), results.len(), header.groups.len());
    }
    Ok((header, results))
}

impl Header {
    /// A header for `exp` and the given run.
    pub fn new(
        exp: &Experiment,
        plots: Option<Vec<String>>,
        seed: u64,
        trials: u64,
        shard: (u64, u64),
    ) -> Header {
        Header {
            format: FORMAT.into(),
            version: env!("CARGO_PKG_VERSION").into(),
            experiment: exp.name().into(),
            config_hash: config_hash(exp),
            source: exp.source.clone(),
            plots,
            seed,
            trials,
            shard: shard.0,
            shards: shard.1,
            trial_range: shard_range(trials, shard.0, shard.1),
            groups: Vec::new(),
        }
    }

    /// Whether `other` comes from the same configuration, seed, trials and sharding.
    pub fn compatible(&self, other: &Header) -> std::result::Result<(), String> {
        let differs = |what: &str, a: &dyn std::fmt::Display, b: &dyn std::fmt::Display| {
            Err(format!("{what} differs: {a} vs {b}"))
        };
        if self.experiment != other.experiment {
            return differs("the experiment", &self.experiment, &other.experiment);
        }
        if self.config_hash != other.config_hash {
            return differs("the configuration (hash)", &self.config_hash, &other.config_hash);
        }
        if self.seed != other.seed {
            return differs("the seed", &self.seed, &other.seed);
        }
        if self.trials != other.trials {
            return differs("the trial count", &self.trials, &other.trials);
        }
        if self.shards != other.shards {
            return differs("the number of shards", &self.shards, &other.shards);
        }
        if self.plots != other.plots {
            return Err("the requested plots differ".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_cover_the_trials() {
        for (trials, n) in [(10u64, 3u64), (100_000, 7), (5, 5), (2, 3)] {
            let mut next = 0;
            for i in 0..n {
                let r = shard_range(trials, i, n);
                assert_eq!(r.start, next);
                next = r.end;
            }
            assert_eq!(next, trials);
        }
    }
}
