//! The experiment file's tables as parsed, before resolution: `[experiment]`, `[[method]]`,
//! `[[sweep]]` with its variants, `[[plot]]`, `[[paper]]`, `[[reach]]` and `[[compare]]`.

use crate::{Result, bail};
use isac::edge_server::{Method, OccasionFusion, Planning};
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
    /// How the method's occasions make its final estimate (override).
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
    pub(super) fn values(&self) -> Result<Vec<toml::Value>> {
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
    /// A horizontal line at this height, in the plot's y units (before `y_scale`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y: Option<f64>,
    /// A vertical line at this x (e.g. a goal on an error CDF's error axis).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x: Option<f64>,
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
    /// Reference lines: horizontal (`y`, e.g. a 10 cm target on an error axis) or vertical
    /// (`x`, e.g. the target on an error CDF), each drawn in a style of its own and named in
    /// the legend.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub reference: Vec<ReferenceLine>,
    /// Draws the study's goal lines where the plot has an error axis: the 10 cm indoor target,
    /// and in a factory hall 3GPP's 0.2 m at 90 % (default true).
    #[serde(default = "yes")]
    pub goals: bool,
}

fn yes() -> bool {
    true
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
