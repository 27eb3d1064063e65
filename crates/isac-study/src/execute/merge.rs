//! `isac merge`: the part files of a sharded run verified, checked to belong together and to
//! cover every shard once, and merged into what the unsharded run computes.

use super::output_dir::check_output_dir;
use super::{ExperimentRun, Invocation, Observer, has_report, report_text, write_report};
use crate::experiment::Experiment;
use crate::output::PartChecksum;
use crate::{Context, Error, Result, bail, parts, runner};
use isac::montecarlo::PointResult;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Verifies every part (format version, length, checksum, header against payload), checks
/// that they belong together and cover every shard once, and merges them, experiment by
/// experiment (in the order of their first part). The runs keep no per-trial results.
pub fn merge_parts(paths: &[PathBuf]) -> Result<Vec<ExperimentRun>> {
    // read and verify the parts in parallel (the checksums are most of the reading's work)
    let read: Vec<Result<parts::Part>> = {
        use rayon::prelude::*;
        paths.par_iter().map(|p| parts::read(p)).collect()
    };
    merge_read(paths.iter().cloned().zip(read).collect())
}

/// [`merge_parts`] of parts already read (each with its path, or the error reading it).
pub fn merge_read(read: Vec<(PathBuf, Result<parts::Part>)>) -> Result<Vec<ExperimentRun>> {
    let mut by_experiment: Vec<(parts::Header, Vec<(parts::Part, PathBuf)>)> = Vec::new();
    for (p, part) in read {
        let part = part?;
        // the merge summarises the raw results with this isac's statistics: a part another
        // version computed may hold other values for the same configuration
        if part.header.version != env!("CARGO_PKG_VERSION") {
            bail!(
                Kind::Incompatible,
                "{}: computed by isac {}, this is isac {}: merge it with the isac that computed it, or compute the \
                 shard again with this one",
                p.display(),
                part.header.version,
                env!("CARGO_PKG_VERSION")
            );
        }
        match by_experiment.iter_mut().find(|(first, _)| first.experiment == part.header.experiment) {
            Some((first, list)) => {
                first.compatible(&part.header).map_err(|e| {
                    Error::incompatible(format!("{} does not belong with the other parts: {e}", p.display()))
                })?;
                list.push((part, p));
            }
            None => by_experiment.push((part.header.clone(), vec![(part, p)])),
        }
    }
    let mut merged_experiments = Vec::new();
    for (first, mut list) in by_experiment {
        list.sort_by_key(|(part, _)| part.header.shard);
        let shards: Vec<u64> = list.iter().map(|(part, _)| part.header.shard).collect();
        if shards != (0..first.shards).collect::<Vec<_>>() {
            bail!(
                Kind::Incompatible,
                "experiment `{}`: need each of the {} shards exactly once, got shards {shards:?}",
                first.experiment,
                first.shards
            );
        }
        let exp = Experiment::parse(&first.source, &format!("the parts of `{}`", first.experiment))?;
        if parts::config_hash(&exp) != first.config_hash {
            bail!(
                Kind::Incompatible,
                "the parts of `{}` were written by a different isac version",
                first.experiment
            );
        }
        let groups = runner::groups(&exp);
        let mut merged: Vec<Option<PointResult>> = vec![None; groups.len()];
        let mut checksums = Vec::with_capacity(list.len());
        for (part, path) in list {
            parts::check_against_groups(&part, &groups, &path)?;
            let h = &part.header;
            checksums.push(PartChecksum {
                file: path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
                shard: h.shard,
                trials: h.trial_range.clone(),
                sha256: part.sha256.clone(),
            });
            for (slot, r) in merged.iter_mut().zip(part.results) {
                match slot {
                    Some(acc) => acc.append(r).map_err(Error::from).context(path.display())?,
                    None => *slot = Some(r),
                }
            }
        }
        let results: Vec<_> = merged.into_iter().flatten().collect();
        let outcomes = runner::summarise(&exp, &groups, &results);
        merged_experiments.push(ExperimentRun {
            plots: first.plots.clone(),
            results: Vec::new(),
            outcomes,
            seed: first.seed,
            trials: first.trials,
            shard: None,
            threads: 0,
            registers: None,
            elapsed_s: 0.0,
            command: Vec::new(),
            parts: checksums,
            resumed: 0,
            shared: 0,
            written: Vec::new(),
            exp,
        });
    }
    Ok(merged_experiments)
}

/// `isac merge`: [`merge_parts`], then, when `out` is given, the outputs the unsharded run
/// would have written (with the parts' checksums in the sidecars) and `report.md` when an
/// experiment has tables for it.
pub fn merge(
    paths: &[PathBuf],
    out: Option<&Path>,
    command: &[String],
    observer: &dyn Observer,
) -> Result<Invocation> {
    let invocation = merge_into(paths, out, command, observer);
    observer.finish();
    invocation
}

/// [`merge`] but for the observer's [`Observer::finish`].
fn merge_into(
    paths: &[PathBuf],
    out: Option<&Path>,
    command: &[String],
    observer: &dyn Observer,
) -> Result<Invocation> {
    let started = Instant::now();
    let mut runs = merge_parts(paths)?;
    if let Some(out) = out {
        check_output_dir(out)?;
    }
    for run in &mut runs {
        run.elapsed_s = started.elapsed().as_secs_f64();
        run.command = command.to_vec();
        if let Some(out) = out {
            run.written = run.write_outputs(out)?;
            for w in &run.written {
                observer.message(&format!("  wrote {}", w.display()));
            }
        }
    }
    let report = runs.iter().any(|r| has_report(&r.exp)).then(|| report_text(&runs));
    let report_path = write_report(out, report.as_deref(), observer)?;
    Ok(Invocation { runs, report, report_path })
}
