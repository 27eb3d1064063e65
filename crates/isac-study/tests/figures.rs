//! Every shipped study at a trial or two: its figures readable (each logarithmic axis with at
//! least three labelled ticks, each goal line drawn and named), and no table or sidecar with a
//! NaN or an infinity.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

use isac_study::execute::{self, Job, RunOptions, Silent};
use isac_study::experiment::{Experiment, PlotKind};
use isac_study::{plot, studies, ticks};

/// The cells of a CSV text and the lines of a JSON text that hold a non-finite number.
fn non_finite(text: &str, csv: bool) -> Vec<String> {
    text.lines()
        .filter(|line| {
            if csv {
                line.split(',').any(|c| c.trim_matches('"').parse::<f64>().is_ok_and(|x| !x.is_finite()))
            } else {
                line.contains("NaN") || line.contains("Infinity")
            }
        })
        .map(String::from)
        .collect()
}

#[test]
fn every_shipped_study_draws_readable_figures_of_finite_numbers() {
    let mut checked_log_axes = 0;
    let mut checked_goals = 0;
    for (name, text) in studies::CONFIGS {
        let exp = Experiment::parse(text, name).unwrap();
        // the factory and multipath studies have hundreds of costly points: one trial each
        let trials = if ["factory", "multipath"].contains(&name) { 1 } else { 2 };
        let opts = RunOptions { trials: Some(trials), ..RunOptions::default() };
        let inv = execute::execute(vec![Job { exp, plots: None }], &opts, &Silent).unwrap();
        let run = &inv.runs[0];
        let bad = non_finite(&run.csv(None).unwrap(), true);
        assert!(bad.is_empty(), "{name}: non-finite cells in its table: {bad:?}");
        for entry in &run.exp.file.plots {
            let at = format!("{name}: plot {}", entry.name);
            let bad = non_finite(&run.csv(Some(&entry.name)).unwrap(), true);
            assert!(bad.is_empty(), "{at}: non-finite cells: {bad:?}");
            let bad = non_finite(&run.sidecar(Some(&entry.name)).unwrap(), false);
            assert!(bad.is_empty(), "{at}: non-finite numbers in the sidecar: {bad:?}");
            let fig = plot::figure(&run.exp, entry, &run.outcomes).unwrap();
            let svg = plot::svg(&fig).unwrap();
            let (xt, yt) = plot::log_axis_ticks(&fig);
            for (log, t, label) in [(fig.log_x, &xt, &fig.x_label), (fig.log_y, &yt, &fig.y_label)] {
                if !log {
                    continue;
                }
                let unit = ticks::Unit::of_label(label);
                // plotters writes a text element's content on a line of its own
                let labelled = t
                    .iter()
                    .filter(|&&v| svg.contains(&format!(">\n{}\n</text>", ticks::label(v, unit))))
                    .count();
                assert!(labelled >= 3, "{at}: a log axis with {labelled} labelled ticks ({t:?})");
                checked_log_axes += 1;
            }
            // the goals: 10 cm on every error figure, 0.2 m in a factory hall, each named
            let error_axis = entry.kind == PlotKind::ErrorCdf
                || (entry.kind == PlotKind::Line
                    && entry.y.iter().all(|m| {
                        m.starts_with("error_")
                            || ["peb_mean", "pcrb_mean", "track_rmse"].contains(&m.as_str())
                    }));
            if error_axis {
                let mut goals = vec![0.1];
                if name.starts_with("factory") {
                    goals.push(0.2);
                }
                for g in goals {
                    let lines =
                        if entry.kind == PlotKind::ErrorCdf { &fig.x_references } else { &fig.references };
                    let line = lines.iter().find(|(v, _)| (v - g).abs() < 1e-9);
                    let (_, label) = line.unwrap_or_else(|| panic!("{at}: no goal line at {g} m"));
                    assert!(
                        svg.contains(&format!(">\n{label}\n</text>")),
                        "{at}: the {g} m line is not named in the legend"
                    );
                    checked_goals += 1;
                }
            }
            // reference lines are told apart: no two of them in the same style
            let refs = fig.references.len() + fig.x_references.len();
            assert!(refs <= 4, "{at}: {refs} reference lines, more than the styles that tell them apart");
        }
    }
    assert!(
        checked_log_axes >= 40 && checked_goals >= 40,
        "{checked_log_axes} log axes, {checked_goals} goals"
    );
}
