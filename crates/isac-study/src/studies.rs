//! The embedded studies: the experiment files shipped in `configs/` and the `reproduce`
//! targets made of them. One table for every front end: `isac reproduce X` and
//! `isac.reproduce("X")` look their target up here.

use crate::execute::Job;
use crate::experiment::Experiment;
use crate::{Error, Result};

/// The shipped experiment files: one per figure of the paper, four for the study beyond it,
/// one for the first-path estimators on wide carriers, two for the factory hall, one for the
/// hall with machines, one for a moving target.
pub const CONFIGS: [(&str, &str); 12] = [
    ("fig3", include_str!("../../../configs/fig3.toml")),
    ("fig4", include_str!("../../../configs/fig4.toml")),
    ("fig5", include_str!("../../../configs/fig5.toml")),
    ("beyond", include_str!("../../../configs/beyond.toml")),
    ("beyond_tdl", include_str!("../../../configs/beyond_tdl.toml")),
    ("beyond_aoa", include_str!("../../../configs/beyond_aoa.toml")),
    ("beyond_select", include_str!("../../../configs/beyond_select.toml")),
    ("multipath", include_str!("../../../configs/multipath.toml")),
    ("factory", include_str!("../../../configs/factory.toml")),
    ("factory_subspace", include_str!("../../../configs/factory_subspace.toml")),
    ("hall", include_str!("../../../configs/hall.toml")),
    ("tracking", include_str!("../../../configs/tracking.toml")),
];

/// A `reproduce` target: its name, what it reproduces, and the (experiment file, plot) pairs it
/// runs (every plot of the file when the plot is `None`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Target {
    /// The name (`isac reproduce NAME`, `isac.reproduce("NAME")`).
    pub name: &'static str,
    /// One line for the help.
    pub about: &'static str,
    /// (experiment file of [`CONFIGS`], the one plot to produce or every plot).
    pub jobs: &'static [(&'static str, Option<&'static str>)],
}

/// Every `reproduce` target, in the order the help lists them.
pub const TARGETS: [Target; 11] = [
    Target {
        name: "fig3",
        about: "Fig. 3: error vs. J_max under AWGN, the proposed method and the benchmarks",
        jobs: &[("fig3", Some("fig3"))],
    },
    Target {
        name: "fig4a",
        about: "Fig. 4a: error at convergence vs. M under Rayleigh and Rician fading",
        jobs: &[("fig4", Some("fig4a"))],
    },
    Target {
        name: "fig4b",
        about: "Fig. 4b: CDF of the iterations to convergence",
        jobs: &[("fig4", Some("fig4b"))],
    },
    Target { name: "fig5a", about: "Fig. 5a: throughput loss vs. T_L", jobs: &[("fig5", Some("fig5a"))] },
    Target { name: "fig5b", about: "Fig. 5b: error vs. T_L for K = 3, 4", jobs: &[("fig5", Some("fig5b"))] },
    Target {
        name: "all",
        about: "Every figure of the paper (Figs. 3-5)",
        jobs: &[("fig3", None), ("fig4", None), ("fig5", None)],
    },
    Target {
        name: "beyond",
        about: "Beyond the paper: ToA, pilot layouts and fusion in fading, multipath, angles of arrival and \
                selection baselines (docs/beyond.md, docs/angles.md)",
        jobs: &[("beyond", None), ("beyond_tdl", None), ("beyond_aoa", None), ("beyond_select", None)],
    },
    Target {
        name: "multipath",
        about: "Beyond the paper: first-path estimators (first path, windowed, MUSIC) on 20, 100 and 400 MHz \
                carriers under TDL-A and TDL-D (docs/first-path.md)",
        jobs: &[("multipath", None)],
    },
    Target {
        name: "factory",
        about: "Beyond the paper: the four TR 38.901 factory halls, carriers, rangings and the edge server's \
                handling of blocked links, with \"Reaching the targets in a factory\"; MUSIC and ESPRIT in \
                InF-SL (docs/factory.md)",
        jobs: &[("factory", None), ("factory_subspace", None)],
    },
    Target {
        name: "hall",
        about: "Beyond the paper: a hall with machines (lines of sight from geometry), a floor plan at the \
                edge server and the density each TR 38.901 hall needs, with \"The density a hall needs\" \
                (docs/hall.md)",
        jobs: &[("hall", None)],
    },
    Target {
        name: "tracking",
        about: "Beyond the paper: a moving target tracked across frames: speed x tracker (none, Kalman, EKF) x \
                occasions per epoch x ranging x channel, with \"Tracking at 10 cm\" (docs/tracking.md)",
        jobs: &[("tracking", None)],
    },
];

/// The names of every target.
pub fn target_names() -> Vec<&'static str> {
    TARGETS.iter().map(|t| t.name).collect()
}

/// The text of a shipped experiment file.
pub fn config(name: &str) -> Option<&'static str> {
    CONFIGS.iter().find(|(n, _)| *n == name).map(|(_, s)| *s)
}

/// The target `name`, or an error listing the targets (with a suggestion).
pub fn target(name: &str) -> Result<&'static Target> {
    TARGETS.iter().find(|t| t.name == name).ok_or_else(|| {
        let names = target_names();
        let hint = crate::experiment::nearest(name, names.iter().copied())
            .map(|c| format!(" (did you mean `{c}`?)"))
            .unwrap_or_default();
        Error::bad_input(format!("unknown reproduce target `{name}`{hint}: one of {}", names.join(", ")))
    })
}

/// The jobs of target `name`: its experiments, parsed, each with the plots to produce.
pub fn jobs(name: &str) -> Result<Vec<Job>> {
    target(name)?
        .jobs
        .iter()
        .map(|&(file, plot)| {
            let source =
                config(file).ok_or_else(|| Error::internal(format!("no embedded config `{file}`")))?;
            let exp = Experiment::parse(source, &format!("configs/{file}.toml"))?;
            Ok(Job { exp, plots: plot.map(|p| vec![p.to_string()]) })
        })
        .collect()
}

/// The `reproduce` targets as a Markdown table (`| target | what it runs |`, one row per
/// target in the order of [`TARGETS`]): the README's list, which a test keeps equal to it.
pub fn targets_markdown() -> String {
    let mut out = String::from("| target | what it runs |\n|---|---|\n");
    for t in TARGETS {
        out.push_str(&format!("| `{}` | {} |\n", t.name, t.about));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_target_parses_and_names_its_plots() {
        for t in TARGETS {
            for job in jobs(t.name).unwrap() {
                for p in job.plots.iter().flatten() {
                    assert!(job.exp.file.plots.iter().any(|e| &e.name == p), "{}: plot {p}", t.name);
                }
            }
        }
    }

    #[test]
    fn every_config_is_in_some_target() {
        for (name, _) in CONFIGS {
            assert!(TARGETS.iter().any(|t| t.jobs.iter().any(|(f, _)| *f == name)), "{name}");
        }
    }

    #[test]
    fn unknown_targets_are_named() {
        let e = target("fig4c").unwrap_err();
        assert!(e.is_bad_input());
        assert!(format!("{e}").contains("fig4c"), "{e}");
    }

    #[test]
    fn the_readme_lists_every_target_from_this_table() {
        let readme = include_str!("../../../README.md");
        let (start, end) =
            ("<!-- reproduce targets: from isac_study::studies::TARGETS -->\n", "<!-- end of targets -->");
        let from = readme.find(start).map(|i| i + start.len()).expect("the README marks its list of targets");
        let to = from + readme[from..].find(end).expect("the README ends its list of targets");
        assert_eq!(&readme[from..to], targets_markdown(), "the README's targets; paste the right side");
    }
}
