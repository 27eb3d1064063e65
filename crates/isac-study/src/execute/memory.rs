//! The memory a run's per-trial results need, checked up front against what the machine has.

use super::{Job, RunOptions};
use crate::experiment::Experiment;
use crate::{Result, bail, runner};
use isac::montecarlo::Storage;

/// Bytes of per-trial results one trial of `group` keeps until it is summarised (every value
/// kept, [`Storage::Exact`]): per (budget, method) cell the error (8), iterations and
/// convergence (2 + 2) and the cycle flag (1), the PEB (8) when asked for; the sum-rate (8) per
/// trial when asked for. Streaming statistics keep none.
fn bytes_per_trial(group: &runner::Group) -> u128 {
    let spec = &group.spec;
    let cells = (spec.budgets().map_or(1, |b| b.len()) * spec.methods.len()) as u128;
    // a track keeps every judged epoch's values (docs/tracking.md)
    let s = &spec.scenario;
    let values = if s.is_track() { u128::from(s.track.scored()) } else { 1 };
    cells * values * (13 + if spec.peb { 8 } else { 0 }) + if spec.sum_rate { 8 } else { 0 }
}

/// The memory this machine has available for a run, bytes (Linux: `MemAvailable` of
/// /proc/meminfo; `None` where it cannot be read, and the size check is then skipped).
pub fn available_memory() -> Option<u128> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u128 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Refuses up front a run whose per-trial results would not fit in `available` bytes (with
/// room to spare: the growth of the vectors holding them can double them), naming `trials`,
/// instead of letting an allocation abort the process. An experiment's results are held until
/// its tables are made; with `keep_results` every experiment's are. (Only the per-trial results
/// are counted: a run that passes can still be too large for a machine short of memory for
/// everything else, but not by a factor that aborts on a typo of the trial count.)
pub(super) fn check_memory(
    jobs: &[Job],
    groups: &[Vec<runner::Group>],
    storages: &[Storage],
    range: impl Fn(&Experiment) -> std::ops::Range<u64>,
    opts: &RunOptions,
    available: Option<u128>,
) -> Result<()> {
    let Some(available) = available else { return Ok(()) };
    let need: Vec<(u128, u64, &str)> = jobs
        .iter()
        .zip(groups)
        .zip(storages)
        .filter(|(_, storage)| **storage == Storage::Exact)
        .map(|((j, g), _)| {
            let r = range(&j.exp);
            let trials = r.end - r.start;
            (g.iter().map(bytes_per_trial).sum::<u128>() * u128::from(trials) * 2, trials, j.exp.name())
        })
        .collect();
    let worst = if opts.keep_results {
        need.iter().map(|n| n.0).sum::<u128>()
    } else {
        need.iter().map(|n| n.0).max().unwrap_or(0)
    };
    if worst > available {
        let (bytes, trials, name) = need.iter().max_by_key(|n| n.0).copied().unwrap_or((0, 0, ""));
        let gib = |b: u128| b as f64 / (1u128 << 30) as f64;
        let fit = (available * u128::from(trials.max(1)) / bytes.max(1)).min(u128::from(u64::MAX));
        bail!(
            "invalid argument `trials` (--trials) = {trials}: experiment `{name}` would keep about {:.3e} GiB of \
             per-trial results in memory (every point's errors, iterations and flags, until its tables are made), \
             more than the {:.1} GiB this machine has available: at most about {fit} trials per point fit (a merge \
             of shards holds them all as well)",
            gib(bytes),
            gib(available)
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn job(src: &str) -> (Vec<Job>, Vec<Vec<runner::Group>>) {
        let exp = Experiment::parse(src, "test").expect("a valid experiment");
        let groups = vec![runner::groups(&exp)];
        (vec![Job { exp, plots: None }], groups)
    }

    #[test]
    fn a_run_too_large_for_the_memory_is_refused_naming_the_trials() {
        // two methods at one budget: 2 cells of 13 bytes a trial, doubled for growth: 52 bytes
        let (jobs, groups) = job(
            "[experiment]\nname = \"t\"\n[[method]]\npreset = \"proposed\"\n[[method]]\npreset = \"benchmark1\"",
        );
        assert_eq!(groups[0].iter().map(bytes_per_trial).sum::<u128>(), 26);
        let opts = RunOptions::default();
        let at = |trials: u64| move |_: &Experiment| 0..trials;
        // 1 MB holds 20 164 trials of it
        assert!(check_memory(&jobs, &groups, &[Storage::Exact], at(20_000), &opts, Some(1 << 20)).is_ok());
        let err =
            check_memory(&jobs, &groups, &[Storage::Exact], at(30_000), &opts, Some(1 << 20)).unwrap_err();
        assert_eq!(err.kind(), crate::Kind::InvalidParameter);
        let text = format!("{err:#}");
        assert!(
            text.contains("`trials` (--trials) = 30000") && text.contains("about 20164 trials"),
            "{text}"
        );
        // unknown memory: no check; and 10^12 trials overflow nothing
        assert!(check_memory(&jobs, &groups, &[Storage::Exact], at(u64::MAX), &opts, None).is_ok());
        assert!(
            check_memory(&jobs, &groups, &[Storage::Exact], at(u64::MAX), &opts, Some(u128::from(u64::MAX)))
                .is_err()
        );
    }
}
