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
//!
//! | concept | file |
//! |---|---|
//! | the file's tables as parsed | `file.rs` |
//! | scenario parameters by dotted path, their schema, the scenario of overrides | `parameters.rs` |
//! | the file resolved: checks, the grid of points | `resolve.rs` |

mod file;
mod parameters;
mod resolve;

pub use file::{
    CompareEntry, ExperimentFile, Goal, Meta, MethodEntry, PaperQuote, PlotEntry, PlotKind, Preset,
    RangeSpec, ReachEntry, ReferenceLine, Relation, SweepEntry, Variant,
};
pub use parameters::{
    check_parameter_path, expand_dotted_keys, nearest, parameters, scenario_from, set_path, with_suggestion,
};
pub use resolve::{METHOD_RBS, matches, same_value};

use isac::edge_server::Method;
use isac::scenario::Scenario;
use serde::Serialize;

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

impl Experiment {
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
