//! Experiment files (TOML): a base scenario, methods, sweeps, plots and the paper's quotes.
//!
//! ```toml
//! [experiment]
//! name = "fig3"
//! trials = 100000
//! seed = 1
//!
//! [scenario]                  # overrides of the paper's defaults; empty = the paper
//! channel.fading = "awgn"
//!
//! [[method]]
//! preset = "proposed"         # proposed | benchmark1 | benchmark2 | benchmark3 | custom
//! rbs_per_ap = 2
//!
//! [[sweep]]
//! parameter = "frame.j_max"
//! values = [1, 2, 3]          # or: range = { start = 1, stop = 10, step = 1 }
//!
//! [[sweep]]                   # named variants: each sets several parameters at once
//! parameter = "ranging"       # the axis's name (no dot: it is not a scenario parameter)
//! variants = [
//!   { label = "RSS (paper)" },
//!   { label = "ToA comb", set = { "sensing.ranging" = "toa", "sensing.pilots" = "comb" } },
//! ]
//! ```
//!
//! Several sweeps form a grid (the first one varies slowest).

use crate::{Context, Result, bail};
use isac::edge_server::{Method, OccasionFusion, Planning};
use isac::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The parsed file, before resolution.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentFile {
    /// Name, trials, seed.
    pub experiment: Meta,
    /// Overrides of [`Scenario::default()`].
    #[serde(default)]
    pub scenario: toml::Table,
    /// Methods compared at every point (default: the proposed method with ρ = K).
    #[serde(default, rename = "method")]
    pub methods: Vec<MethodEntry>,
    /// Swept parameters (a grid).
    #[serde(default)]
    pub sweep: Vec<SweepEntry>,
    /// Plots to draw.
    #[serde(default, rename = "plot")]
    pub plots: Vec<PlotEntry>,
    /// Numbers the paper quotes, compared in `report.md`.
    #[serde(default)]
    pub paper: Vec<PaperQuote>,
    /// "Reaching a target" tables of `report.md`: per group of points, the cheapest point whose
    /// error is below a threshold.
    #[serde(default)]
    pub reach: Vec<ReachEntry>,
    /// Paired comparisons of `report.md`: two values of one sweep, point by point.
    #[serde(default)]
    pub compare: Vec<CompareEntry>,
}

/// `[experiment]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Meta {
    /// Output file stem.
    pub name: String,
    /// Human title.
    #[serde(default)]
    pub title: String,
    /// Monte Carlo trials per point (the paper: 10⁵).
    #[serde(default = "default_trials")]
    pub trials: u64,
    /// Master seed.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Give every point its own random streams instead of common random numbers.
    #[serde(default)]
    pub independent_points: bool,
    /// Compute the DL sum-rate (eqs. 6-8) per trial.
    #[serde(default)]
    pub sum_rate: bool,
    /// Compute the position error bound of the final subset per trial.
    #[serde(default)]
    pub peb: bool,
    /// Write the table of every point (`<name>.csv` and its sidecar) beside the plots' own
    /// tables (an experiment without plots always writes it).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub table: bool,
    /// Keep every trial's values (exact statistics) when the run has at most this many trials
    /// per point; above it, streaming statistics in memory independent of the trials: exact
    /// counts, mergeable moments, and quantiles from a sketch of relative accuracy
    /// `sketch_accuracy` (`isac::montecarlo::Storage`).
    #[serde(default = "default_exact_trials")]
    pub exact_trials: u64,
    /// The quantile sketch's relative accuracy α: every quantile, CI end and CDF entry of a
    /// streaming run is within α·value of the exact one.
    #[serde(default = "default_sketch_accuracy")]
    pub sketch_accuracy: f64,
}

fn default_trials() -> u64 {
    100_000
}

fn default_exact_trials() -> u64 {
    isac::montecarlo::DEFAULT_EXACT_TRIALS
}

fn default_sketch_accuracy() -> f64 {
    isac::montecarlo::sketch::DEFAULT_RELATIVE_ACCURACY
}

impl Meta {
    /// How a run of `trials` trials per point keeps its results.
    pub fn storage(&self, trials: u64) -> Result<isac::montecarlo::Storage> {
        Ok(isac::montecarlo::Storage::for_run(trials, self.exact_trials, self.sketch_accuracy)?)
    }
}

fn default_seed() -> u64 {
    1
}

/// The named methods of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// Algorithm 1.
    Proposed,
    /// Benchmark 1.
    Benchmark1,
    /// Benchmark 2.
    Benchmark2,
    /// Benchmark 3.
    Benchmark3,
    /// Everything given explicitly.
    Custom,
}

/// `[[method]]`: a preset, optionally with its parts overridden.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MethodEntry {
    /// Starting point.
    pub preset: Preset,
    /// Label in tables and plots.
    pub label: Option<String>,
    /// ρ/K.
    pub rbs_per_ap: Option<u32>,
    /// Planning override.
    pub planning: Option<Planning>,
    /// OccasionFusion override.
    pub fusion: Option<OccasionFusion>,
    /// Warm-start override.
    pub warm_start: Option<bool>,
}

impl MethodEntry {
    /// The library method.
    pub fn resolve(&self) -> Result<Method> {
        let rbs = self.rbs_per_ap.unwrap_or(1);
        let mut m = match self.preset {
            Preset::Proposed => Method::proposed(rbs),
            Preset::Benchmark1 => Method::benchmark1(),
            Preset::Benchmark2 => Method::benchmark2(),
            Preset::Benchmark3 => Method::benchmark3(),
            Preset::Custom => {
                let (Some(planning), Some(fusion)) = (self.planning, self.fusion) else {
                    bail!("a method with preset = \"custom\" needs `planning` and `fusion`");
                };
                Method {
                    label: self.label.clone().unwrap_or_else(|| "Custom".into()),
                    planning,
                    fusion,
                    warm_start: self.warm_start.unwrap_or(false),
                    rbs_per_ap: rbs,
                }
            }
        };
        m.rbs_per_ap = rbs;
        if let Some(p) = self.planning {
            m.planning = p;
        }
        if let Some(f) = self.fusion {
            m.fusion = f;
        }
        if let Some(w) = self.warm_start {
            m.warm_start = w;
        }
        if let Some(l) = &self.label {
            m.label = l.clone();
        }
        Ok(m)
    }
}

/// `[[sweep]]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SweepEntry {
    /// Dotted path of a scenario parameter, e.g. `channel.antennas`; for `variants`, the
    /// axis's own name (without a dot).
    pub parameter: String,
    /// Explicit values.
    pub values: Option<Vec<toml::Value>>,
    /// Or a numeric range.
    pub range: Option<RangeSpec>,
    /// Or named variants, each setting several scenario parameters.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variants: Option<Vec<Variant>>,
}

/// One value of a variants sweep: a label and the parameters it sets.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Variant {
    /// The axis's value at this variant (in tables, plots and filters).
    pub label: String,
    /// Scenario parameters by dotted path (`{ "sensing.ranging" = "toa" }`, or nested tables).
    #[serde(default)]
    pub set: toml::Table,
}

impl Variant {
    /// The parameters the variant sets, as (dotted path, value), nested tables flattened.
    pub fn assignments(&self) -> Vec<(String, toml::Value)> {
        fn walk(prefix: &str, t: &toml::Table, out: &mut Vec<(String, toml::Value)>) {
            for (k, v) in t {
                let path = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                match v {
                    toml::Value::Table(inner) => walk(&path, inner, out),
                    other => out.push((path, other.clone())),
                }
            }
        }
        let mut out = Vec::new();
        walk("", &self.set, &mut out);
        out
    }
}

/// `range = { start, stop, step }` (stop included when hit).
#[derive(Debug, Clone, Copy, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RangeSpec {
    /// First value.
    pub start: f64,
    /// Last value (inclusive).
    pub stop: f64,
    /// Increment (> 0).
    pub step: f64,
}

impl SweepEntry {
    fn values(&self) -> Result<Vec<toml::Value>> {
        if let Some(variants) = &self.variants {
            if self.values.is_some() || self.range.is_some() || variants.is_empty() {
                bail!(
                    "sweep of `{}` needs exactly one of a non-empty `values` list, a `range` or `variants`",
                    self.parameter
                );
            }
            return Ok(variants.iter().map(|v| toml::Value::String(v.label.clone())).collect());
        }
        match (&self.values, &self.range) {
            (Some(v), None) if !v.is_empty() => Ok(v.clone()),
            (None, Some(r)) => {
                if !(r.step.is_finite() && r.step > 0.0 && r.start.is_finite() && r.stop >= r.start) {
                    bail!("sweep of `{}`: range needs finite start <= stop and step > 0", self.parameter);
                }
                let n = ((r.stop - r.start) / r.step * (1.0 + 1e-12)).floor() as u64 + 1;
                if n > 100_000 {
                    bail!("sweep of `{}`: {n} values is too many", self.parameter);
                }
                let integral = [r.start, r.stop, r.step].iter().all(|x| x.fract() == 0.0);
                Ok((0..n)
                    .map(|i| {
                        let x = r.start + i as f64 * r.step;
                        if integral { toml::Value::Integer(x as i64) } else { toml::Value::Float(x) }
                    })
                    .collect())
            }
            _ => bail!(
                "sweep of `{}` needs exactly one of a non-empty `values` list or a `range`",
                self.parameter
            ),
        }
    }
}

/// `[[reach]]`: for each group of points, the cheapest one whose mean (and, separately,
/// median) error is below `threshold_m` with its whole 90 % CI; or, with `goals`, the cheapest
/// one that meets each goal.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ReachEntry {
    /// Section title.
    pub title: String,
    /// The error target, m: the goals "mean below it" and "median below it".
    #[serde(default)]
    pub threshold_m: Option<f64>,
    /// Goals, each a column: the metrics that must all be below their bounds with their whole
    /// 90 % CI (instead of `threshold_m`).
    #[serde(default)]
    pub goals: Vec<Goal>,
    /// Metrics shown beside each point found (e.g. `los_fraction`).
    #[serde(default)]
    pub show: Vec<String>,
    /// Swept parameters whose combinations make the rows.
    pub per: Vec<String>,
    /// Swept parameters in order of cost: points are tried by ascending values of the first,
    /// then the second, … (fewest antennas, then fewest iterations).
    pub cheapest: Vec<String>,
    /// Only the points whose parameters take these values.
    #[serde(default)]
    pub filter: BTreeMap<String, toml::Value>,
}

/// One goal of a `[[reach]]` table: every metric of `below` under its bound.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Goal {
    /// The column's title.
    pub label: String,
    /// metric (see [`METRICS`]) → the bound it must be below.
    pub below: BTreeMap<String, f64>,
}

impl ReachEntry {
    /// The goals: those given, or the mean's and the median's below `threshold_m`.
    pub fn goals(&self) -> Vec<Goal> {
        match self.threshold_m {
            Some(t) if self.goals.is_empty() => ["mean", "median"]
                .iter()
                .map(|m| Goal {
                    label: format!("{m} below the target"),
                    below: BTreeMap::from([(format!("error_{m}"), t)]),
                })
                .collect(),
            _ => self.goals.clone(),
        }
    }
}

/// `[[compare]]`: the values of two settings of one swept parameter, point by point.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CompareEntry {
    /// Section title.
    pub title: String,
    /// The swept parameter whose values are paired.
    pub parameter: String,
    /// (baseline, alternative) values of `parameter`.
    pub pairs: Vec<[toml::Value; 2]>,
    /// The metric compared (see [`METRICS`]).
    #[serde(default = "default_compare_metric")]
    pub metric: String,
    /// Rows only for the points whose parameters take these values (the summary counts every
    /// point).
    #[serde(default)]
    pub filter: BTreeMap<String, toml::Value>,
}

fn default_compare_metric() -> String {
    "error_median".into()
}

/// A horizontal line drawn across a plot (a target, a bound).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceLine {
    /// Its height, in the plot's y units (before `y_scale`).
    pub y: f64,
    /// Legend text.
    pub label: String,
}

/// What a plot shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlotKind {
    /// Metrics against the swept parameter `x`.
    Line,
    /// CDF of the iterations to convergence, one curve per series.
    IterationsCdf,
    /// CDF of the localization error, one curve per series (x: the error, m).
    ErrorCdf,
}

/// `[[plot]]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlotEntry {
    /// Output file stem.
    pub name: String,
    /// Kind of plot.
    pub kind: PlotKind,
    /// Swept parameter on the x axis (line plots).
    pub x: Option<String>,
    /// Metrics on the y axis (line plots): see [`METRICS`].
    #[serde(default = "default_metrics")]
    pub y: Vec<String>,
    /// Only the points whose parameters take these values.
    #[serde(default)]
    pub filter: BTreeMap<String, toml::Value>,
    /// Logarithmic x axis.
    #[serde(default)]
    pub log_x: bool,
    /// Logarithmic y axis.
    #[serde(default)]
    pub log_y: bool,
    /// Title.
    #[serde(default)]
    pub title: String,
    /// x label.
    #[serde(default)]
    pub x_label: String,
    /// y label.
    #[serde(default)]
    pub y_label: String,
    /// Factor applied to y values (100 plots fractions as percent).
    #[serde(default = "unit_scale")]
    pub y_scale: f64,
    /// Horizontal reference lines (e.g. a 10 cm target).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub reference: Vec<ReferenceLine>,
}

fn unit_scale() -> f64 {
    1.0
}

fn default_metrics() -> Vec<String> {
    vec!["error_mean".into()]
}

/// How a quoted number is compared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Relation {
    /// "approx. value".
    Approx,
    /// "below value".
    Below,
    /// "above value" (or above every compared cell).
    Above,
    /// `1 − ours/versus` is approx. `value` (a relative reduction).
    Reduction,
    /// `1 − ours/min(versus)` is at least `value`.
    ReductionAtLeast,
}

/// `[[paper]]`: one number of the paper's text.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PaperQuote {
    /// The claim, in words.
    pub quote: String,
    /// Method label(s) the claim is about (all methods when absent).
    #[serde(default)]
    pub method: Vec<String>,
    /// Parameter values selecting the points (a list means every listed value).
    #[serde(default)]
    pub at: BTreeMap<String, toml::Value>,
    /// Metric compared (see [`METRICS`]).
    #[serde(default = "default_metric")]
    pub metric: String,
    /// Comparison.
    pub relation: Relation,
    /// The paper's number.
    pub value: f64,
    /// For reductions: the cells compared against (overrides of `method` and `at`).
    #[serde(default)]
    pub versus_method: Vec<String>,
    /// For reductions: parameter overrides of the compared cells.
    #[serde(default)]
    pub versus_at: BTreeMap<String, toml::Value>,
}

fn default_metric() -> String {
    "error_mean".into()
}

/// One simulated configuration of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Point {
    /// Index in the sweep grid.
    pub index: usize,
    /// (parameter, value) of every sweep, in sweep order.
    pub values: Vec<(String, toml::Value)>,
    /// The resolved scenario.
    pub scenario: Scenario,
    /// Its J_max.
    pub j_max: u32,
    /// The methods at this point: the experiment's, with the RBs per AP of a sweep of
    /// [`METHOD_RBS`] (labels unchanged).
    pub methods: Vec<Method>,
}

impl Point {
    /// The value of swept parameter `name`, if it is swept.
    pub fn value(&self, name: &str) -> Option<&toml::Value> {
        self.values.iter().find(|(p, _)| p == name).map(|(_, v)| v)
    }
}

/// Metrics that plots and paper quotes can name.
pub const METRICS: &[&str] = &[
    "error_mean",
    "error_median",
    "error_p90",
    "error_p99",
    "iterations_mean",
    "converged_fraction",
    "cycled_fraction",
    "loss_reserved",
    "loss_released",
    "sum_rate",
    "effective_sum_rate",
    "peb_mean",
    "toa_outliers_per_trial",
    "ambiguous_fraction",
    "error_p67",
    "error_p80",
    "los_fraction",
    "nlos_detection",
    "los_false_exclusion",
    "excluded_per_trial",
    "track_rmse",
    "track_loss_rate",
    "pcrb_mean",
];

/// A resolved experiment.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// The file.
    pub file: ExperimentFile,
    /// The file's text (recorded in the provenance sidecar).
    pub source: String,
    /// The base scenario (paper defaults + overrides).
    pub base: Scenario,
    /// The methods.
    pub methods: Vec<Method>,
    /// The grid.
    pub points: Vec<Point>,
}

impl Experiment {
    /// The values of the swept parameter `name` in the order of its sweep (a variant sweep's
    /// labels); `None` when it is not swept.
    pub fn sweep_values(&self, name: &str) -> Option<Vec<toml::Value>> {
        self.file.sweep.iter().find(|s| s.parameter == name).and_then(|s| s.values().ok())
    }
}

/// Largest number of points of one experiment's grid.
pub const MAX_POINTS: usize = 100_000;

/// Sets `path` (dotted) in `table` to `value`, creating intermediate tables.
pub fn set_path(table: &mut toml::Table, path: &str, value: toml::Value) -> Result<()> {
    let mut parts = path.split('.').peekable();
    let mut current = table;
    while let Some(part) = parts.next() {
        if part.is_empty() {
            bail!("parameter path `{path}` has an empty component");
        }
        if parts.peek().is_none() {
            current.insert(part.to_string(), value);
            return Ok(());
        }
        let entry = current.entry(part.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        current = match entry {
            toml::Value::Table(t) => t,
            _ => bail!("parameter path `{path}`: `{part}` is a value, not a section"),
        };
    }
    Ok(())
}

/// A table whose keys may be dotted (`{"channel.antennas": 4}`, as a dict from Python or JSON
/// spells TOML's dotted keys) as the nested table TOML means by them (`[channel] antennas = 4`),
/// at every depth (tables inside arrays too). A parameter given twice (dotted and nested, or
/// a value where a section is needed) is an error naming it.
pub fn expand_dotted_keys(given: toml::Table) -> Result<toml::Table> {
    fn value(v: toml::Value, at: &str) -> Result<toml::Value> {
        Ok(match v {
            toml::Value::Table(t) => toml::Value::Table(table(t, at)?),
            toml::Value::Array(items) => toml::Value::Array(
                items
                    .into_iter()
                    .enumerate()
                    .map(|(i, v)| value(v, &format!("{at}[{i}]")))
                    .collect::<Result<_>>()?,
            ),
            other => other,
        })
    }
    fn insert(dst: &mut toml::Table, parts: &[&str], v: toml::Value, full: &str) -> Result<()> {
        let Some((first, rest)) = parts.split_first() else {
            bail!("parameter `{full}` has an empty component");
        };
        if first.is_empty() {
            bail!("parameter `{full}` has an empty component");
        }
        if rest.is_empty() {
            return match (dst.get_mut(*first), v) {
                (None, v) => {
                    dst.insert(first.to_string(), v);
                    Ok(())
                }
                (Some(toml::Value::Table(old)), toml::Value::Table(new)) => new
                    .into_iter()
                    .try_for_each(|(k, v)| insert(old, &[k.as_str()], v, &format!("{full}.{k}"))),
                _ => bail!("parameter `{full}` is given twice (as a dotted key and inside its section)"),
            };
        }
        match dst.entry(first.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new())) {
            toml::Value::Table(t) => insert(t, rest, v, full),
            _ => bail!("parameter `{full}`: `{first}` is given as a value, not as a section"),
        }
    }
    fn table(t: toml::Table, at: &str) -> Result<toml::Table> {
        let mut out = toml::Table::new();
        for (k, v) in t {
            let full = if at.is_empty() { k.clone() } else { format!("{at}.{k}") };
            let v = value(v, &full)?;
            let parts: Vec<&str> = k.split('.').collect();
            insert(&mut out, &parts, v, &full)?;
        }
        Ok(out)
    }
    table(given, "")
}

/// Merges `overrides` into `base` recursively.
fn merge(base: &mut toml::Table, overrides: &toml::Table) {
    for (k, v) in overrides {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// Every scenario parameter, as a table of defaults (optional ones filled in).
fn schema() -> toml::Table {
    let mut full = Scenario::default();
    full.frame.budget_ms = Some(full.frame.frame_ms);
    full.frame.j_max = Some(10);
    full.radio.numerology = Some(0);
    full.sensing.music_subband = Some(2);
    full.sensing.music_decimation = Some(1);
    full.sensing.max_range_m = Some(1.0);
    full.deployment.ap_height_m = Some(1.5);
    full.deployment.target_height_m = Some(1.5);
    full.channel.clutter_density = Some(0.2);
    full.channel.clutter_size_m = Some(10.0);
    full.channel.clutter_height_m = Some(2.0);
    full.estimator.robust_tuning = Some(1.345);
    full.estimator.los_ratio_min = Some(0.5);
    full.track.epoch_ms = Some(full.frame.frame_ms);
    toml::Table::try_from(full).unwrap_or_default()
}

/// Every scenario parameter: its dotted path and its default (`None` for the optional ones,
/// absent by default: `frame.budget_ms` and `frame.j_max`), in the schema's order.
pub fn parameters() -> Vec<(String, Option<toml::Value>)> {
    let defaults: BTreeMap<String, toml::Value> =
        leaves(&toml::Table::try_from(Scenario::default()).unwrap_or_default()).into_iter().collect();
    leaves(&schema())
        .into_iter()
        .map(|(path, _)| {
            let default = defaults.get(&path).cloned();
            (path, default)
        })
        .collect()
}

/// The valid name closest to `wrong`, if it is close enough to be a likely typo.
pub fn nearest<'a>(wrong: &str, valid: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let wrong = wrong.to_lowercase();
    valid
        .into_iter()
        .map(|v| (strsim::jaro_winkler(&wrong, &v.to_lowercase()), v))
        .filter(|(score, _)| *score > 0.8)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, v)| v)
}

fn unknown_key_error(path: &str, key: &str, level: &toml::Table) -> crate::Error {
    let valid: Vec<&str> = level.keys().map(String::as_str).collect();
    let full = if path.is_empty() { key.to_string() } else { format!("{path}.{key}") };
    let prefix = if path.is_empty() { String::new() } else { format!("{path}.") };
    match nearest(key, valid.iter().copied()) {
        Some(v) => crate::err!("unknown parameter `{full}`: did you mean `{prefix}{v}`?"),
        None => crate::err!("unknown parameter `{full}`: valid here are {}", valid.join(", ")),
    }
}

/// Checks that every key of `user` names a scenario parameter (or section), recursively.
fn check_keys(user: &toml::Table, schema: &toml::Table, path: &str) -> Result<()> {
    for (key, value) in user {
        let Some(expected) = schema.get(key) else {
            return Err(unknown_key_error(path, key, schema));
        };
        let here = if path.is_empty() { key.clone() } else { format!("{path}.{key}") };
        match (value, expected) {
            (toml::Value::Table(u), toml::Value::Table(s)) => check_keys(u, s, &here)?,
            (toml::Value::Table(_), _) => bail!("parameter `{here}` is a value, not a section"),
            (_, toml::Value::Table(s)) => {
                bail!(
                    "`{here}` is a section; give one of its parameters: {}",
                    s.keys().cloned().collect::<Vec<_>>().join(", ")
                )
            }
            _ => {}
        }
    }
    Ok(())
}

/// Checks that a dotted path names a scenario parameter (a leaf).
pub fn check_parameter_path(path: &str) -> Result<()> {
    let schema = schema();
    let mut level = &schema;
    let mut walked = String::new();
    for part in path.split('.') {
        let Some(v) = level.get(part) else {
            return Err(unknown_key_error(&walked, part, level));
        };
        walked = if walked.is_empty() { part.to_string() } else { format!("{walked}.{part}") };
        match v {
            toml::Value::Table(t) => level = t,
            _ if walked == path => return Ok(()),
            _ => bail!("parameter path `{path}`: `{walked}` is a value, not a section"),
        }
    }
    bail!("`{path}` is a section, not a parameter")
}

/// Adds a "did you mean" to serde's `unknown field` and `unknown variant` messages.
pub fn with_suggestion(message: &str) -> String {
    let Some(rest) =
        message.split("unknown field `").nth(1).or_else(|| message.split("unknown variant `").nth(1))
    else {
        return message.to_string();
    };
    let Some((wrong, rest)) = rest.split_once('`') else { return message.to_string() };
    let valid: Vec<&str> = rest.split('`').skip(1).step_by(2).collect();
    match nearest(wrong, valid) {
        Some(v) => format!("{message}\ndid you mean `{v}`?"),
        None => message.to_string(),
    }
}

/// The scenario given by `overrides` of the paper's defaults.
pub fn scenario_from(overrides: &toml::Table) -> Result<Scenario> {
    check_keys(overrides, &schema(), "")?;
    let defaults = toml::Table::try_from(Scenario::default()).context("serialising the defaults")?;
    let with = |overrides: &toml::Table| {
        let mut table = defaults.clone();
        merge(&mut table, overrides);
        let mut scenario = toml::Value::Table(table).try_into::<Scenario>()?;
        scenario.follow_numerology(|path| lookup(overrides, path).is_some());
        Ok::<Scenario, toml::de::Error>(scenario)
    };
    with(overrides).map_err(|e| {
        // name the parameter: the first override that fails on its own
        let culprit = leaves(overrides).into_iter().find(|(path, value)| {
            let mut one = toml::Table::new();
            set_path(&mut one, path, value.clone()).is_ok() && with(&one).is_err()
        });
        let message = with_suggestion(e.message());
        match culprit {
            Some((path, value)) => crate::err!("invalid parameter `{path}` = {value}: {message}"),
            None => crate::err!("{message}"),
        }
        .context("in [scenario]")
    })
}

/// The value at dotted `path` of a table, if there is one.
fn lookup<'a>(table: &'a toml::Table, path: &str) -> Option<&'a toml::Value> {
    let (head, rest) = match path.split_once('.') {
        Some((h, r)) => (h, Some(r)),
        None => (path, None),
    };
    match (table.get(head)?, rest) {
        (v, None) => Some(v),
        (toml::Value::Table(t), Some(r)) => lookup(t, r),
        _ => None,
    }
}

/// The (dotted path, value) leaves of a table.
fn leaves(t: &toml::Table) -> Vec<(String, toml::Value)> {
    Variant { label: String::new(), set: t.clone() }.assignments()
}

impl Experiment {
    /// Parses and resolves an experiment file; every point is validated.
    pub fn parse(source: &str, origin: &str) -> Result<Experiment> {
        let file: ExperimentFile = toml::from_str(source)
            .map_err(|e| crate::err!("{}", with_suggestion(&e.to_string())))
            .with_context(|| format!("reading {origin}"))?;
        Experiment::resolve(file, source.to_string())
    }

    /// Resolves a parsed file.
    pub fn resolve(file: ExperimentFile, source: String) -> Result<Experiment> {
        if file.experiment.trials == 0 {
            bail!("invalid parameter `experiment.trials` = 0: must be >= 1");
        }
        file.experiment.storage(file.experiment.trials)?;
        let base = scenario_from(&file.scenario)?;
        let methods = if file.methods.is_empty() {
            vec![Method::proposed(1)]
        } else {
            file.methods.iter().map(MethodEntry::resolve).collect::<Result<Vec<_>>>()?
        };
        let mut labels: Vec<&str> = methods.iter().map(|m| m.label.as_str()).collect();
        labels.sort_unstable();
        if let Some(w) = labels.windows(2).find(|w| w[0] == w[1]) {
            bail!("two methods are labelled \"{}\"; give them distinct `label`s", w[0]);
        }
        for s in &file.sweep {
            match &s.variants {
                None => check_sweep_path(&s.parameter)
                    .with_context(|| format!("in [[sweep]] `{}`", s.parameter))?,
                Some(variants) => check_variants(&s.parameter, variants, &file.sweep)?,
            }
        }
        let swept: Vec<&str> = file.sweep.iter().map(|s| s.parameter.as_str()).collect();
        let mut sorted = swept.clone();
        sorted.sort_unstable();
        if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
            bail!("`{}` is swept twice: give each parameter one [[sweep]]", w[0]);
        }
        let must_be_swept = |name: &str, place: &str| -> Result<()> {
            if swept.contains(&name) {
                return Ok(());
            }
            let hint = nearest(name, swept.iter().copied())
                .map(|v| format!("; did you mean `{v}`?"))
                .unwrap_or_default();
            if swept.is_empty() {
                bail!("{place}: `{name}` is not a swept parameter (this file sweeps nothing)");
            }
            bail!("{place}: `{name}` is not a swept parameter (swept: {}){hint}", swept.join(", "))
        };
        for p in &file.plots {
            if let Some(x) = &p.x {
                must_be_swept(x, &format!("plot `{}`", p.name))?;
            }
            for k in p.filter.keys() {
                must_be_swept(k, &format!("plot `{}` filter", p.name))?;
            }
        }
        for q in &file.paper {
            for k in q.at.keys().chain(q.versus_at.keys()) {
                must_be_swept(k, &format!("paper quote \"{}\"", q.quote))?;
            }
        }
        for r in &file.reach {
            let place = format!("reach \"{}\"", r.title);
            for k in r.per.iter().chain(&r.cheapest).chain(r.filter.keys()) {
                must_be_swept(k, &place)?;
            }
            match (r.threshold_m, r.goals.is_empty()) {
                (Some(t), true) if !(t.is_finite() && t > 0.0) => {
                    bail!("{place}: threshold_m = {t} must be a finite number > 0")
                }
                (Some(_), true) => {}
                (Some(_), false) => bail!("{place}: give `threshold_m` or `goals`, not both"),
                (None, true) => bail!("{place}: needs `threshold_m` or a non-empty `goals` list"),
                (None, false) => {}
            }
            for g in &r.goals {
                if g.below.is_empty() {
                    bail!("{place}: goal \"{}\" has no metric in `below`", g.label);
                }
                for (m, bound) in &g.below {
                    if !METRICS.contains(&m.as_str()) {
                        bail!("{place}: goal \"{}\": unknown metric `{m}` (one of {:?})", g.label, METRICS);
                    }
                    if !(bound.is_finite() && *bound > 0.0) {
                        bail!(
                            "{place}: goal \"{}\": the bound of `{m}` = {bound} must be a finite number > 0",
                            g.label
                        );
                    }
                }
            }
            for m in &r.show {
                if !METRICS.contains(&m.as_str()) {
                    bail!("{place}: `show`: unknown metric `{m}` (one of {:?})", METRICS);
                }
            }
        }
        for c in &file.compare {
            let place = format!("compare \"{}\"", c.title);
            for k in std::iter::once(&c.parameter).chain(c.filter.keys()) {
                must_be_swept(k, &place)?;
            }
            if !METRICS.contains(&c.metric.as_str()) {
                bail!("{place}: unknown metric `{}` (one of {:?})", c.metric, METRICS);
            }
        }
        let axes: Vec<(String, Vec<toml::Value>)> =
            file.sweep.iter().map(|s| Ok((s.parameter.clone(), s.values()?))).collect::<Result<_>>()?;
        let mut points = Vec::new();
        let total =
            axes.iter().try_fold(1usize, |acc, (_, v)| acc.checked_mul(v.len())).unwrap_or(usize::MAX);
        if total > MAX_POINTS {
            bail!("the sweeps make {total} points, more than {MAX_POINTS}: split the experiment");
        }
        for index in 0..total {
            let mut rest = index;
            let mut values = Vec::with_capacity(axes.len());
            for (name, vals) in axes.iter().rev() {
                values.push((name.clone(), vals[rest % vals.len()].clone()));
                rest /= vals.len();
            }
            values.reverse();
            let mut overrides = file.scenario.clone();
            for ((name, v), sweep) in values.iter().zip(&file.sweep) {
                match &sweep.variants {
                    None => set_path(&mut overrides, name, v.clone())?,
                    Some(variants) => {
                        let label = v.as_str().unwrap_or_default();
                        if let Some(variant) = variants.iter().find(|x| x.label == label) {
                            for (path, value) in variant.assignments() {
                                set_path(&mut overrides, &path, value)?;
                            }
                        }
                    }
                }
            }
            let describe = || {
                if values.is_empty() {
                    return "in [scenario]".to_string();
                }
                let at: Vec<String> = values.iter().map(|(n, v)| format!("{n} = {v}")).collect();
                format!("at sweep point {}", at.join(", "))
            };
            let mut point_methods = methods.clone();
            if let Some(rbs) = take_method_rbs(&mut overrides).with_context(describe)? {
                for m in &mut point_methods {
                    m.rbs_per_ap = rbs;
                }
            }
            let scenario = scenario_from(&overrides).with_context(describe)?;
            let spec = isac::montecarlo::PointSpec::new(scenario.clone(), point_methods.clone());
            spec.validate().with_context(describe)?;
            let j_max = scenario.frame.j_max()?;
            points.push(Point { index, values, scenario, j_max, methods: point_methods });
        }
        Ok(Experiment { file, source, base, methods, points })
    }

    /// Name of the experiment.
    pub fn name(&self) -> &str {
        &self.file.experiment.name
    }

    /// Names of the swept parameters.
    pub fn swept(&self) -> Vec<String> {
        self.file.sweep.iter().map(|s| s.parameter.clone()).collect()
    }

    /// The library's warnings about the experiment's points (each once, in point order).
    pub fn warnings(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for p in &self.points {
            let spec = isac::montecarlo::PointSpec::new(p.scenario.clone(), p.methods.clone());
            let rbs = spec.rbs_per_ap().unwrap_or_default();
            for w in p.scenario.warnings(&rbs) {
                if !out.contains(&w) {
                    out.push(w);
                }
            }
        }
        out
    }
}

/// The one sweepable parameter that is not the scenario's: every method's RBs per AP (ρ/K) at
/// the point (a study that needs more pilots on some carriers than on others).
pub const METHOD_RBS: &str = "method.rbs_per_ap";

/// `path`, a scenario parameter or [`METHOD_RBS`].
fn check_sweep_path(path: &str) -> Result<()> {
    if path == METHOD_RBS { Ok(()) } else { check_parameter_path(path) }
}

/// Takes [`METHOD_RBS`] out of a point's overrides: the RBs per AP its methods use, if given.
fn take_method_rbs(overrides: &mut toml::Table) -> Result<Option<u32>> {
    let Some(toml::Value::Table(method)) = overrides.get_mut("method") else { return Ok(None) };
    let value = method.remove("rbs_per_ap");
    if method.is_empty() {
        overrides.remove("method");
    }
    match value {
        None => Ok(None),
        Some(toml::Value::Integer(r)) if (1..=i64::from(u32::MAX)).contains(&r) => Ok(Some(r as u32)),
        Some(other) => bail!("`{METHOD_RBS}` = {other}: RBs per AP must be an integer >= 1"),
    }
}

/// Checks a variants sweep: a name without a dot, distinct labels, valid parameter paths that
/// no other sweep varies.
fn check_variants(name: &str, variants: &[Variant], sweeps: &[SweepEntry]) -> Result<()> {
    let place = format!("in [[sweep]] `{name}`");
    if name.contains('.') || name.is_empty() {
        bail!(
            "{place}: a sweep of variants names its axis without a dot (e.g. `ranging`); `{name}` looks like a scenario parameter"
        );
    }
    let mut labels: Vec<&str> = variants.iter().map(|v| v.label.as_str()).collect();
    labels.sort_unstable();
    if let Some(w) = labels.windows(2).find(|w| w[0] == w[1]) {
        bail!("{place}: two variants are labelled \"{}\"", w[0]);
    }
    for v in variants {
        for (path, _) in v.assignments() {
            check_sweep_path(&path).with_context(|| format!("{place}, variant \"{}\"", v.label))?;
            if sweeps.iter().any(|s| s.variants.is_none() && s.parameter == path) {
                bail!(
                    "{place}, variant \"{}\": `{path}` is also swept by its own [[sweep]]; set it in one place",
                    v.label
                );
            }
        }
    }
    Ok(())
}

/// Whether two TOML values denote the same parameter value (integers equal floats).
pub fn same_value(a: &toml::Value, b: &toml::Value) -> bool {
    match (a, b) {
        (toml::Value::Integer(x), toml::Value::Float(y))
        | (toml::Value::Float(y), toml::Value::Integer(x)) => (*x as f64) == *y,
        _ => a == b,
    }
}

/// Whether a point matches a filter (`value` or a list of accepted values per parameter).
pub fn matches(point: &Point, filter: &BTreeMap<String, toml::Value>) -> bool {
    filter.iter().all(|(name, wanted)| {
        let Some(v) = point.value(name) else { return false };
        match wanted {
            toml::Value::Array(options) => options.iter().any(|o| same_value(o, v)),
            w => same_value(w, v),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dotted_keys_mean_the_nested_tables_toml_means() {
        let dotted: toml::Table = serde_json::from_str(
            r#"{"channel.antennas": 4, "channel": {"fading": "rayleigh"}, "frame": {"radio.x": 1},
                "method": [{"name": "proposed", "a.b": 2}]}"#,
        )
        .unwrap();
        let nested: toml::Table = toml::from_str(
            "channel.antennas = 4\nchannel.fading = \"rayleigh\"\nframe.radio.x = 1\n[[method]]\nname = \"proposed\"\na.b = 2\n",
        )
        .unwrap();
        assert_eq!(expand_dotted_keys(dotted).unwrap(), nested);
        // a parameter given twice, or a value where a section is needed, is an error naming it
        for (json, named) in [
            (r#"{"channel": {"antennas": 2}, "channel.antennas": 4}"#, "channel.antennas"),
            (r#"{"channel": 3, "channel.antennas": 4}"#, "channel.antennas"),
            (r#"{"channel..antennas": 4}"#, "channel..antennas"),
        ] {
            let e = expand_dotted_keys(serde_json::from_str(json).unwrap()).unwrap_err();
            assert!(format!("{e:#}").contains(named), "{e:#}");
        }
        // and the paper's scenario, dotted, is the paper's scenario
        let paper: toml::Table = serde_json::from_str(r#"{"selection.k": 3, "frame.j_max": 10}"#).unwrap();
        let s = scenario_from(&expand_dotted_keys(paper).unwrap()).unwrap();
        assert_eq!((s.selection.k, s.frame.j_max), (3, Some(10)));
    }

    #[test]
    fn grid_sweeps_expand_in_order() {
        let src = r#"
            [experiment]
            name = "t"
            trials = 10
            [[sweep]]
            parameter = "channel.fading"
            values = ["rayleigh", "rician"]
            [[sweep]]
            parameter = "channel.antennas"
            range = { start = 1, stop = 3, step = 1 }
        "#;
        let e = Experiment::parse(src, "test").unwrap();
        assert_eq!(e.points.len(), 6);
        assert_eq!(e.points[4].scenario.channel.antennas, 2);
        assert_eq!(e.points[4].scenario.channel.fading, isac::params::FadingKind::Rician);
        assert_eq!(e.points[0].j_max, 10);
    }

    #[test]
    fn errors_name_the_parameter() {
        let bad = |body: &str| {
            let src = format!("[experiment]\nname = \"t\"\n{body}");
            format!("{:#}", Experiment::parse(&src, "test").unwrap_err())
        };
        assert!(bad("[scenario]\nchannel.antenas = 3").contains("did you mean `channel.antennas`?"));
        assert!(bad("[scenario]\nchanel.antennas = 3").contains("did you mean `channel`?"));
        assert!(bad("trails = 3").contains("did you mean `trials`?"));
        assert!(bad("[[methods]]\npreset = \"proposed\"").contains("did you mean `method`?"));
        assert!(bad("[scenario]\nchannel.fading = \"rayleig\"").contains("did you mean `rayleigh`?"));
        assert!(
            bad("[[sweep]]\nparameter = \"channel.antenas\"\nvalues = [1]")
                .contains("did you mean `channel.antennas`?")
        );
        assert!(bad("[[sweep]]\nparameter = \"channel\"\nvalues = [1]").contains("is a section"));
        assert!(
            bad("[[method]]\npreset = \"proposed\"\nrbs_per_app = 2").contains("did you mean `rbs_per_ap`?")
        );
        assert!(bad("[scenario]\nselection.k = 2").contains("selection.k"));
        assert!(
            bad("[[sweep]]\nparameter = \"channel.antennas\"\nvalues = [1, 0]").contains("channel.antennas")
        );
        assert!(bad("[[sweep]]\nparameter = \"frame.j_max\"\nvalues = []").contains("frame.j_max"));
        assert!(
            bad("[[sweep]]\nparameter = \"method.rbs_per_ap\"\nvalues = [0]").contains("method.rbs_per_ap")
        );
        assert!(bad("[[sweep]]\nparameter = \"method.rbs_per_app\"\nvalues = [1]").contains("method"));
    }

    #[test]
    fn the_methods_rbs_per_ap_is_a_sweep_axis() {
        // a variant sets the carrier and the RBs its pilots need together; the labels stay
        let src = "[experiment]\nname = \"t\"\n[scenario]\nsensing.ranging = \"toa\"\nsensing.pilots = \"comb\"\n\
                   [[method]]\npreset = \"proposed\"\nrbs_per_ap = 3\n\
                   [[sweep]]\nparameter = \"carrier\"\nvariants = [\
                   { label = \"20\" }, { label = \"400\", set = { \"radio.numerology\" = 3, \"method.rbs_per_ap\" = 7 } }]";
        let e = Experiment::parse(src, "test").unwrap();
        let rbs: Vec<u32> = e.points.iter().map(|p| p.methods[0].rbs_per_ap).collect();
        assert_eq!(rbs, [3, 7]);
        assert!(e.points.iter().all(|p| p.methods[0].label == e.methods[0].label));
        assert_eq!(e.points[1].scenario.frame.n_rb, 264);
        // and as a sweep of its own
        let plain = "[experiment]\nname = \"t\"\n[[method]]\npreset = \"proposed\"\n\
                     [[sweep]]\nparameter = \"method.rbs_per_ap\"\nvalues = [1, 2]";
        let e = Experiment::parse(plain, "test").unwrap();
        let rbs: Vec<u32> = e.points.iter().map(|p| p.methods[0].rbs_per_ap).collect();
        assert_eq!(rbs, [1, 2]);
    }
}
