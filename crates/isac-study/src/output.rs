//! Tidy CSV tables, JSON provenance sidecars and atomic file writes.

use crate::experiment::Experiment;
use crate::runner::PointOutcome;
use crate::{Context, Result};
use isac::frame::effective_sum_rate;
use isac::montecarlo::CellSummary;
use serde_json::json;
use std::fmt::Write as _;
use std::path::Path;

/// A value with an optional 90 % interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Value {
    /// The estimate.
    pub value: f64,
    /// Its 90 % interval, when it has one.
    pub ci: Option<(f64, f64)>,
}

impl Value {
    fn exact(value: f64) -> Self {
        Value { value, ci: None }
    }
}

/// Metric `name` of one method at one point.
pub fn metric(o: &PointOutcome, c: &CellSummary, name: &str) -> Option<Value> {
    let e = &c.error;
    Some(match name {
        "error_mean" => Value { value: e.mean, ci: Some((e.ci90_lo, e.ci90_hi)) },
        "error_median" => Value { value: e.median, ci: Some((e.median_ci90_lo, e.median_ci90_hi)) },
        // the percentiles' CIs are distribution-free, from order statistics (stats::quantile_ci)
        "error_p67" => Value { value: e.p67, ci: Some(e.p67_ci90) },
        "error_p80" => Value { value: e.p80, ci: Some(e.p80_ci90) },
        "error_p90" => Value { value: e.p90, ci: Some(e.p90_ci90) },
        "error_p99" => Value::exact(e.p99),
        "iterations_mean" => Value::exact(c.iterations_mean),
        "converged_fraction" => Value::exact(c.converged_fraction),
        "cycled_fraction" => Value::exact(c.cycled_fraction),
        "loss_reserved" => Value::exact(c.loss_reserved),
        "loss_released" => Value::exact(c.loss_released_mean),
        "sum_rate" => {
            let s = o.sum_rate.as_ref()?;
            Value { value: s.mean, ci: Some((s.ci90_lo, s.ci90_hi)) }
        }
        "effective_sum_rate" => Value::exact(effective_sum_rate(o.sum_rate.as_ref()?.mean, c.loss_reserved)),
        "peb_mean" if c.peb_mean > 0.0 => Value::exact(c.peb_mean),
        "toa_outliers_per_trial" => Value::exact(c.counts.world.toa_outliers as f64 / e.n.max(1) as f64),
        "ambiguous_fraction" => Value::exact(c.counts.server.ambiguous_final as f64 / e.n.max(1) as f64),
        // a factory hall's counts, from the world's truth (docs/factory.md)
        "los_fraction" => Value::exact(c.counts.world.los_fraction()?),
        "nlos_detection" => Value::exact(c.counts.world.nlos_detection()?),
        "los_false_exclusion" => Value::exact(c.counts.world.los_false_exclusion()?),
        "excluded_per_trial" => Value::exact(f64::from(c.counts.server.excluded_reports) / e.n.max(1) as f64),
        // a track's (docs/tracking.md)
        "track_rmse" => Value::exact(c.track?.rmse_m),
        "track_loss_rate" => Value::exact(c.track?.loss_rate),
        // a track's reference line: its PEB column holds the posterior CRB
        "pcrb_mean" if c.track.is_some() && c.peb_mean > 0.0 => Value::exact(c.peb_mean),
        _ => return None,
    })
}

/// A swept value as CSV/label text (strings without quotes).
pub fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) { format!("\"{}\"", s.replace('"', "\"\"")) } else { s.to_string() }
}

/// Writes `path` atomically: `write` fills a temporary file in the same directory (named
/// `.tmp<pid>.<name>`, so that its extension is the target's), which is then renamed over
/// `path`. A reader never sees a half-written file.
pub fn write_atomic_with(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".tmp{}.{name}", std::process::id()));
    if let Err(e) = write(&tmp) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e.context(format!("writing {}", tmp.display())));
    }
    std::fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    Ok(())
}

/// Writes `contents` to `path` atomically (see [`write_atomic_with`]).
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<()> {
    write_atomic_with(path, |tmp| Ok(std::fs::write(tmp, contents)?))
}

/// The columns of the per-point table, after the swept parameters.
const STAT_COLUMNS: &[&str] = &[
    "j_max",
    "method",
    "trials",
    "error_mean_m",
    "error_ci90_lo_m",
    "error_ci90_hi_m",
    "error_std_m",
    "error_median_m",
    "error_median_ci90_lo_m",
    "error_median_ci90_hi_m",
    "error_p90_m",
    "error_p99_m",
    "error_max_m",
    "iterations_mean",
    "converged_fraction",
    "cycled_fraction",
    "loss_reserved",
    "loss_released_mean",
    "sum_rate_mean_bps",
    "sum_rate_ci90_lo_bps",
    "sum_rate_ci90_hi_bps",
    "effective_sum_rate_bps",
    "peb_mean_m",
    "floored_reports",
    "singular_starts",
    "wls_not_converged",
    "no_feasible_subset",
    "collinear_redraws",
];

/// The header line of a table: the point index, the swept parameters, then `columns`.
fn header_line(exp: &Experiment, columns: &[&str]) -> String {
    let swept = exp.swept();
    let header: Vec<&str> = ["point"]
        .into_iter()
        .chain(swept.iter().map(String::as_str))
        .chain(columns.iter().copied())
        .collect();
    format!("{}\n", header.join(","))
}

/// The first fields of a point's rows: its index and its swept values.
fn point_fields(o: &PointOutcome) -> Vec<String> {
    let mut row = vec![o.point.index.to_string()];
    row.extend(o.point.values.iter().map(|(_, v)| csv_field(&value_text(v))));
    row
}

/// Whether any point of `exp` measures delays (its tables then count the ToA outliers).
fn uses_toa(exp: &Experiment) -> bool {
    exp.points.iter().any(|p| p.scenario.sensing.ranging.uses_toa())
}

/// Whether any point of `exp` measures angles (its tables then count the ambiguous estimates).
fn uses_aoa(exp: &Experiment) -> bool {
    exp.points.iter().any(|p| p.scenario.sensing.ranging.uses_aoa())
}

/// 3GPP's reporting points of the error with their 90 % CIs (order statistics), in the tables of
/// a factory hall (docs/factory.md).
const PERCENTILE_COLUMNS: &[&str] = &[
    "error_p67_m",
    "error_p67_ci90_lo_m",
    "error_p67_ci90_hi_m",
    "error_p80_m",
    "error_p80_ci90_lo_m",
    "error_p80_ci90_hi_m",
    "error_p90_ci90_lo_m",
    "error_p90_ci90_hi_m",
];

/// The handling of blocked links in the tables of a factory hall: the edge server's exclusions,
/// and the world's truth about them (docs/factory.md): NLOS reports excluded and kept, LOS
/// reports excluded, the detection rate (NLOS excluded over NLOS) and the false-alarm rate
/// (LOS excluded over LOS).
const NLOS_COLUMNS: &[&str] = &[
    "excluded_reports",
    "nlos_excluded",
    "nlos_kept",
    "los_excluded",
    "nlos_detection",
    "los_false_exclusion",
];

/// The columns of a track (docs/tracking.md): the statistics above are then over the judged
/// epochs of every track (`trials` counts those epochs).
const TRACK_COLUMNS: &[&str] = &[
    "tracks",
    "epochs_per_track",
    "track_rmse_m",
    "track_loss_rate",
    "lost_epochs",
    "gated_fixes",
    "tracker_resets",
];

/// Whether any point of `exp` is a track (its tables then have the track columns).
fn uses_track(exp: &Experiment) -> bool {
    exp.points.iter().any(|p| p.scenario.is_track())
}

/// Whether any point of `exp` is a factory hall (its tables then count the reports in LOS).
fn uses_hall(exp: &Experiment) -> bool {
    exp.points.iter().any(|p| p.scenario.channel.fading == isac::params::FadingKind::Inf)
}

/// One row per point × method with every statistic (and the ToA outliers when the experiment
/// measures delays).
pub fn points_csv(exp: &Experiment, outcomes: &[&PointOutcome]) -> String {
    let toa = uses_toa(exp);
    let aoa = uses_aoa(exp);
    let hall = uses_hall(exp);
    let track = uses_track(exp);
    let columns: Vec<&str> = STAT_COLUMNS
        .iter()
        .copied()
        .chain(toa.then_some("toa_outliers"))
        .chain(aoa.then_some("ambiguous_final"))
        .chain(aoa.then_some("ambiguous_estimates"))
        .chain(hall.then_some("sensed_reports"))
        .chain(hall.then_some("los_reports"))
        .chain(hall.then_some("los_fraction"))
        .chain(hall.then_some(NLOS_COLUMNS).into_iter().flatten().copied())
        .chain(hall.then_some(PERCENTILE_COLUMNS).into_iter().flatten().copied())
        .chain(track.then_some(TRACK_COLUMNS).into_iter().flatten().copied())
        .collect();
    let mut out = header_line(exp, &columns);
    for o in outcomes {
        for c in &o.cells {
            let mut row = point_fields(o);
            row.extend(stat_cells(o, c));
            if toa {
                row.push(c.counts.world.toa_outliers.to_string());
            }
            if aoa {
                row.push(c.counts.server.ambiguous_final.to_string());
                row.push(c.counts.server.ambiguous_estimates.to_string());
            }
            if hall {
                row.extend(hall_cells(c));
            }
            if track {
                row.extend(track_cells(c));
            }
            out.push_str(&row.join(","));
            out.push('\n');
        }
    }
    out
}

/// The cells of [`STAT_COLUMNS`] of method cell `c` at point `o`.
fn stat_cells(o: &PointOutcome, c: &CellSummary) -> [String; STAT_COLUMNS.len()] {
    let e = &c.error;
    let (sr, sr_lo, sr_hi, sr_eff) = match &o.sum_rate {
        Some(s) => (
            s.mean.to_string(),
            s.ci90_lo.to_string(),
            s.ci90_hi.to_string(),
            effective_sum_rate(s.mean, c.loss_reserved).to_string(),
        ),
        None => Default::default(),
    };
    let d = &c.counts.server;
    [
        c.j_max.to_string(),
        csv_field(&c.method),
        e.n.to_string(),
        e.mean.to_string(),
        e.ci90_lo.to_string(),
        e.ci90_hi.to_string(),
        e.std.to_string(),
        e.median.to_string(),
        e.median_ci90_lo.to_string(),
        e.median_ci90_hi.to_string(),
        e.p90.to_string(),
        e.p99.to_string(),
        e.max.to_string(),
        c.iterations_mean.to_string(),
        c.converged_fraction.to_string(),
        c.cycled_fraction.to_string(),
        c.loss_reserved.to_string(),
        c.loss_released_mean.to_string(),
        sr,
        sr_lo,
        sr_hi,
        sr_eff,
        if c.peb_mean > 0.0 { c.peb_mean.to_string() } else { String::new() },
        d.floored_reports.to_string(),
        d.singular_starts.to_string(),
        d.wls_not_converged.to_string(),
        d.no_feasible_subset.to_string(),
        d.collinear_redraws.to_string(),
    ]
}

/// The cells of a factory hall's columns: the reports in LOS, the handling of blocked links
/// ([`NLOS_COLUMNS`]) and the percentiles with their CIs ([`PERCENTILE_COLUMNS`]).
fn hall_cells(c: &CellSummary) -> Vec<String> {
    let (e, w) = (&c.error, &c.counts.world);
    // a share without reports to count is an empty cell
    let share = |r: Option<f64>| r.map_or(String::new(), |x| x.to_string());
    let mut row = vec![
        w.sensed_reports.to_string(),
        w.los_reports.to_string(),
        share(w.los_fraction()),
        c.counts.server.excluded_reports.to_string(),
        w.nlos_excluded.to_string(),
        w.nlos_kept.to_string(),
        w.los_excluded.to_string(),
        share(w.nlos_detection()),
        share(w.los_false_exclusion()),
    ];
    for (p, (lo, hi)) in [(e.p67, e.p67_ci90), (e.p80, e.p80_ci90)] {
        row.extend([p.to_string(), lo.to_string(), hi.to_string()]);
    }
    // the 90th percentile itself is a column of every table (error_p90_m)
    row.extend([e.p90_ci90.0.to_string(), e.p90_ci90.1.to_string()]);
    row
}

/// The cells of a track's columns ([`TRACK_COLUMNS`]); empty for a static point among tracks.
fn track_cells(c: &CellSummary) -> Vec<String> {
    match &c.track {
        Some(t) => vec![
            t.tracks.to_string(),
            t.epochs.to_string(),
            t.rmse_m.to_string(),
            t.loss_rate.to_string(),
            c.counts.world.lost_epochs.to_string(),
            c.counts.tracker.gated.to_string(),
            c.counts.tracker.resets.to_string(),
        ],
        None => vec![String::new(); TRACK_COLUMNS.len()],
    }
}

/// The CDF of the localization error, one row per point × method × level of the table
/// (the levels of [`isac::montecarlo::stats::cdf_level`]: the error below which that fraction
/// of the trials lies).
pub fn error_cdf_csv(exp: &Experiment, outcomes: &[&PointOutcome]) -> String {
    let columns = ["j_max", "method", "trials", "cdf", "error_m"];
    let mut out = header_line(exp, &columns);
    for o in outcomes {
        for c in &o.cells {
            for (i, e) in c.error_cdf.iter().enumerate() {
                let mut row = point_fields(o);
                row.extend([
                    c.j_max.to_string(),
                    csv_field(&c.method),
                    c.error.n.to_string(),
                    isac::montecarlo::stats::cdf_level(i).to_string(),
                    e.to_string(),
                ]);
                let _ = writeln!(out, "{}", row.join(","));
            }
        }
    }
    out
}

/// The CDF of iterations to convergence, one row per point × method × iteration count.
pub fn iterations_csv(exp: &Experiment, outcomes: &[&PointOutcome]) -> String {
    let columns = ["j_max", "method", "trials", "iterations", "converged", "cdf", "not_converged"];
    let mut out = header_line(exp, &columns);
    for o in outcomes {
        for c in &o.cells {
            let cdf = c.iterations.cdf();
            for (j, (&count, p)) in c.iterations.converged.iter().zip(cdf).enumerate() {
                let mut row = point_fields(o);
                row.extend([
                    c.j_max.to_string(),
                    csv_field(&c.method),
                    c.error.n.to_string(),
                    (j + 1).to_string(),
                    count.to_string(),
                    p.to_string(),
                    c.iterations.not_converged.to_string(),
                ]);
                let _ = writeln!(out, "{}", row.join(","));
            }
        }
    }
    out
}

/// Provenance of one output: configuration, seed, trials, version, timing.
pub struct Provenance<'a> {
    /// The experiment.
    pub exp: &'a Experiment,
    /// Trials per point.
    pub trials: u64,
    /// Seed.
    pub seed: u64,
    /// Worker threads.
    pub threads: usize,
    /// The vector registers the computation ran in, written by the name `--registers` takes
    /// (`None` when it is not known here, as in `merge`).
    pub registers: Option<isac::simd::Registers>,
    /// Wall time of the experiment, s.
    pub elapsed_s: f64,
    /// The command line.
    pub command: Vec<String>,
    /// The part files a merged result came from (empty otherwise).
    pub parts: Vec<PartChecksum>,
}

/// One part file behind a merged result: its name, shard, trials and checksum.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct PartChecksum {
    /// File name.
    pub file: String,
    /// Shard index.
    pub shard: u64,
    /// The trials it holds.
    pub trials: std::ops::Range<u64>,
    /// SHA-256 of its content (verified before the merge), hex.
    pub sha256: String,
}

/// The JSON sidecar of one plot/table.
pub fn sidecar(
    p: &Provenance<'_>,
    output: &str,
    plot: Option<&crate::experiment::PlotEntry>,
) -> Result<String> {
    let exp = p.exp;
    let points: Vec<_> = exp
        .points
        .iter()
        .map(|pt| {
            json!({
                "index": pt.index,
                "values": pt.values.iter().map(|(n, v)| (n.clone(), toml_to_json(v))).collect::<serde_json::Map<_, _>>(),
                "j_max": pt.j_max,
                "scenario": pt.scenario,
                "pilots": pilots_json(pt),
            })
        })
        .collect();
    let mut doc = json!({
        "output": output,
        "tool": "isac",
        "version": env!("CARGO_PKG_VERSION"),
        "experiment": exp.file.experiment,
        "seed": p.seed,
        "trials_per_point": p.trials,
        "threads": p.threads,
        "registers": p.registers.map(isac::simd::Registers::name),
        "elapsed_s": p.elapsed_s,
        "command": p.command,
        "base_scenario": exp.base,
        "methods": exp.methods,
        "sweep": exp.file.sweep,
        "plot": plot,
        "points": points,
        "config_source": exp.source,
        "random_streams": "xoshiro256++ per (seed, stream, trial, purpose); stream 0 = common random numbers across points",
        "statistics": statistics_json(&exp.file.experiment, p.trials),
    });
    if !p.parts.is_empty() {
        doc["merged_from"] = serde_json::to_value(&p.parts)?;
    }
    Ok(serde_json::to_string_pretty(&doc)?)
}

/// How the statistics were computed: from every trial's values, or streaming, with the
/// sketch's bound.
fn statistics_json(meta: &crate::experiment::Meta, trials: u64) -> serde_json::Value {
    match meta.storage(trials) {
        Ok(isac::montecarlo::Storage::Streaming { relative_accuracy }) => json!({
            "storage": "streaming",
            "exact_trials": meta.exact_trials,
            "relative_accuracy": relative_accuracy,
            "bound": "every median, percentile, percentile CI end and error-CDF entry is within relative_accuracy x its value of the one every trial's values give; means, standard deviations and their CIs are exact to rounding (mergeable moments); counts, fractions and histograms are exact",
        }),
        _ => json!({ "storage": "exact", "exact_trials": meta.exact_trials }),
    }
}

/// The pilot layout of every RB count an AP gets at a point (docs/beyond.md): subcarriers,
/// spacing, symbols, RMS bandwidth and unambiguous range.
fn pilots_json(pt: &crate::experiment::Point) -> serde_json::Value {
    let spec = isac::montecarlo::PointSpec::new(pt.scenario.clone(), pt.methods.clone());
    let layouts: Vec<_> = spec
        .rbs_per_ap()
        .unwrap_or_default()
        .into_iter()
        .filter_map(|rbs| {
            let l = pt.scenario.pilot_layout(rbs).ok()?;
            Some(json!({
                "rbs_per_ap": rbs,
                "subcarriers": l.subcarriers,
                "spacing_subcarriers": l.spacing,
                "symbols": l.symbols,
                "rms_bandwidth_hz": l.rms_bandwidth_hz(),
                "unambiguous_range_m": l.unambiguous_range_m(),
            }))
        })
        .collect();
    serde_json::Value::Array(layouts)
}

/// A TOML value as JSON.
pub fn toml_to_json(v: &toml::Value) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
}
