//! The output directory of a run: checked before any work (it exists or is created, takes a
//! new file, and no output is in the way of something that is not a file).

use super::Job;
use crate::{Context, Result, bail};
use std::path::Path;

/// The files a job writes into the output directory (a superset for experiments without
/// plots, whose default plots depend on the metrics computed).
fn output_names(job: &Job, shard: Option<(u64, u64)>) -> Vec<String> {
    let exp = &job.exp;
    if let Some((i, n)) = shard {
        return vec![format!("{}.part-{i}-of-{n}", exp.name())];
    }
    let stems: Vec<String> = if exp.file.plots.is_empty() {
        let mut stems = vec![exp.name().to_string()];
        stems.extend(
            ["error_mean", "error_median", "iterations", "converged", "throughput_loss", "sum_rate", "peb"]
                .map(|m| format!("{}_{m}", exp.name())),
        );
        stems
    } else {
        let table = (exp.file.experiment.table && job.plots.is_none()).then(|| exp.name().to_string());
        table
            .into_iter()
            .chain(
                exp.file
                    .plots
                    .iter()
                    .filter(|p| job.plots.as_ref().is_none_or(|only| only.contains(&p.name)))
                    .map(|p| p.name.clone()),
            )
            .collect()
    };
    stems.iter().flat_map(|s| ["csv", "json", "svg", "png"].map(|e| format!("{s}.{e}"))).collect()
}

/// Checks, before any work, that the outputs can be written: the output directory exists (or
/// is created) and takes a new file, and no output or checkpoint path is taken by something
/// that is not a file. So a run that cannot write its results fails at once and leaves
/// nothing behind.
pub(super) fn preflight(jobs: &[Job], out: &Path, shard: Option<(u64, u64)>) -> Result<()> {
    check_output_dir(out)?;
    let mut names: Vec<String> = jobs.iter().flat_map(|j| output_names(j, shard)).collect();
    names.extend(["report.md".to_string(), ".isac-checkpoints".to_string()]);
    for name in names {
        let path = out.join(&name);
        let in_the_way =
            if name == ".isac-checkpoints" { path.exists() && !path.is_dir() } else { path.is_dir() };
        if in_the_way {
            bail!(
                "--out {}: `{name}` is in the way (a {} where the run writes a {})",
                out.display(),
                if path.is_dir() { "directory" } else { "file" },
                if name == ".isac-checkpoints" { "directory" } else { "file" }
            );
        }
    }
    Ok(())
}

/// The output directory `out` exists (or is created) and takes a new file.
pub fn check_output_dir(out: &Path) -> Result<()> {
    if out.exists() && !out.is_dir() {
        bail!("--out {}: a file is in the way (the output directory must be a directory)", out.display());
    }
    std::fs::create_dir_all(out)
        .with_context(|| format!("--out {}: cannot create the output directory", out.display()))
        .bad_input()?;
    let probe = out.join(format!(".isac-probe-{}", std::process::id()));
    std::fs::write(&probe, b"")
        .with_context(|| format!("--out {}: the output directory cannot be written", out.display()))
        .bad_input()?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}
