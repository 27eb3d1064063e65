//! Checkpoints of a run's point groups (`.isac-checkpoints/` in the output directory): where a
//! group's is, and whether one found there may be trusted for this run.

use super::Observer;
use crate::parts;
use isac::montecarlo::PointResult;
use std::path::{Path, PathBuf};

/// The checkpoint of group `group` of the run of `header` in the output directory `dir`.
pub(super) fn checkpoint_path(dir: &Path, header: &parts::Header, group: usize) -> PathBuf {
    dir.join(".isac-checkpoints").join(format!(
        "{}-{}-seed{}-trials{}-shard{}of{}-group{group}.part",
        header.experiment, header.config_hash, header.seed, header.trials, header.shard, header.shards
    ))
}

/// Loads a checkpoint if it exists, passes verification and belongs to exactly this run and
/// group. A checkpoint that fails verification (truncated, corrupt, another format version)
/// is not trusted: the user is warned, and the group is computed again.
pub(super) fn load_checkpoint(
    path: &Path,
    header: &parts::Header,
    group: usize,
    observer: &dyn Observer,
) -> Option<PointResult> {
    if !path.exists() {
        return None;
    }
    let mut part = match parts::read(path) {
        Ok(part) => part,
        Err(e) => {
            observer.warning(&format!("checkpoint not used, group {group} is computed again: {e:#}"));
            return None;
        }
    };
    let h = &part.header;
    let ours = h.compatible(header).is_ok() && h.trial_range == header.trial_range && h.groups == [group];
    ours.then(|| part.results.pop()).flatten()
}

/// Ends the process with SIGKILL (no unwinding, no cleanup), for the fault tests.
pub(super) fn kill_self() -> ! {
    let pid = std::process::id().to_string();
    let _ = std::process::Command::new("kill").args(["-KILL", &pid]).status();
    // `kill` is not there or did not act: abort, which ends the process as abruptly
    std::process::abort()
}
