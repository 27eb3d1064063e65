//! SVG and PNG plots in the paper's layout, rendered with an embedded font (no system fonts).

use crate::experiment::{Experiment, PlotEntry, PlotKind, matches};
use crate::output::{metric, value_text, write_atomic, write_atomic_with};
use crate::runner::PointOutcome;
use crate::ticks;
use crate::{Result, bail, err};
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::{CoordTranslate, Shift};
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

/// One point of a curve: (x, y, optional 90 % interval of y).
pub type XY = (f64, f64, Option<(f64, f64)>);

/// One curve.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Its points.
    pub points: Vec<XY>,
    /// Palette index: the metrics of one series share a colour.
    pub colour: usize,
    /// Drawn dashed (the second and later metrics of a plot).
    pub dashed: bool,
}

/// A plot, independent of the backend.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// Title.
    pub title: String,
    /// x label.
    pub x_label: String,
    /// y label.
    pub y_label: String,
    /// Logarithmic x.
    pub log_x: bool,
    /// Logarithmic y.
    pub log_y: bool,
    /// Step curves (CDFs).
    pub steps: bool,
    /// Factor applied to every y value (e.g. 100 for percent).
    pub y_scale: f64,
    /// Curves.
    pub series: Vec<Series>,
    /// Horizontal reference lines (height after `y_scale`, legend text).
    pub references: Vec<(f64, String)>,
    /// Vertical reference lines (x, legend text).
    pub x_references: Vec<(f64, String)>,
}

const SIZE: (u32, u32) = (1100, 620);
/// Width of the legend column right of the chart, px (widened for longer labels).
const LEGEND_WIDTH: u32 = 250;

/// Legend labels up to this many characters fit [`LEGEND_WIDTH`].
const LEGEND_CHARS: usize = 32;

/// The legend column's width for the labels of `fig`: [`LEGEND_WIDTH`], or about 7.5 px per
/// character beyond [`LEGEND_CHARS`] (at most half the figure).
fn legend_width(fig: &Figure) -> u32 {
    let longest = fig
        .series
        .iter()
        .map(|s| s.label.chars().count())
        .chain(fig.references.iter().chain(&fig.x_references).map(|r| r.1.chars().count()))
        .max()
        .unwrap_or(0);
    let extra = longest.saturating_sub(LEGEND_CHARS) as f64 * 7.5;
    (LEGEND_WIDTH + extra.ceil() as u32).min(SIZE.0 / 2)
}
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// A picture drawn on any plotters backend (`isac trace`, `isac track`).
pub trait Picture {
    /// Draws the whole picture on `root`.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>;
}

/// Writes `picture` as `<stem>.svg` and `<stem>.png` (`size` pixels) into `dir`, atomically;
/// returns their paths.
pub fn write_picture(
    dir: &Path,
    stem: &str,
    size: (u32, u32),
    picture: &impl Picture,
) -> Result<(std::path::PathBuf, std::path::PathBuf)> {
    register_fonts();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        picture.draw(&root)?;
    }
    let svg_path = dir.join(format!("{stem}.svg"));
    write_atomic(&svg_path, svg.as_bytes())?;
    let png_path = dir.join(format!("{stem}.png"));
    write_atomic_with(&png_path, |tmp| picture.draw(&BitMapBackend::new(tmp, size).into_drawing_area()))?;
    Ok((svg_path, png_path))
}

/// Registers the embedded DejaVu Sans as "sans-serif" (once per process).
pub fn register_fonts() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded font is a valid TTF; a failure would only leave text unrendered.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// Short legend text for a swept parameter's value.
pub fn param_label(name: &str, v: &toml::Value) -> String {
    let text = value_text(v);
    match name {
        "channel.fading" => match text.as_str() {
            "awgn" => "AWGN".into(),
            "rayleigh" => "Rayleigh".into(),
            "rician" => "Rician".into(),
            _ => text,
        },
        "selection.k" => format!("K = {text}"),
        "channel.antennas" => format!("M = {text}"),
        "frame.feedback_ms" => format!("T_L = {text} ms"),
        "frame.j_max" => format!("J_max = {text}"),
        "channel.delay_spread_ns" => format!("DS = {text} ns"),
        "channel.tdl_profile" => format!("TDL-{text}"),
        "sensing.toa_estimator" => match text.as_str() {
            "first_path" => "first path".into(),
            "windowed_first_path" => "windowed".into(),
            "music" => "MUSIC".into(),
            "esprit" => "ESPRIT".into(),
            _ => text,
        },
        "sensing.first_path_threshold_db" => format!("D = {text} dB"),
        "method.rbs_per_ap" => format!("{text} RB/AP"),
        // a sweep of variants (its name has no dot): the variant's label says it all
        _ if !name.contains('.') => text,
        _ => format!("{} = {text}", name.rsplit('.').next().unwrap_or(name)),
    }
}

fn metric_label(name: &str) -> &str {
    match name {
        "error_mean" => "mean error",
        "error_median" => "median error",
        "loss_reserved" => "reserved",
        "loss_released" => "released after convergence",
        "peb_mean" => "PEB",
        "pcrb_mean" => "posterior CRB",
        "track_rmse" => "RMSE",
        other => other,
    }
}

fn numeric(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Float(f) => Some(*f),
        // a variants axis whose labels are numbers (`carrier_mhz = "400"`)
        toml::Value::String(s) => s.parse().ok().filter(|x: &f64| x.is_finite()),
        _ => None,
    }
}

/// The series key of a cell: its method and the swept values other than `x` that vary.
fn series_label(
    exp: &Experiment,
    o: &PointOutcome,
    method: &str,
    x: Option<&str>,
    varying: &[String],
) -> String {
    let mut parts = Vec::new();
    if exp.methods.len() > 1 {
        parts.push(method.to_string());
    }
    for (name, v) in &o.point.values {
        if Some(name.as_str()) != x && varying.contains(name) {
            parts.push(param_label(name, v));
        }
    }
    if parts.is_empty() { method.to_string() } else { parts.join(", ") }
}

/// Swept parameters that take more than one value among `outcomes`.
fn varying(exp: &Experiment, outcomes: &[&PointOutcome]) -> Vec<String> {
    exp.swept()
        .into_iter()
        .filter(|name| {
            let mut seen: Vec<&toml::Value> = Vec::new();
            for o in outcomes {
                if let Some(v) = o.point.value(name).filter(|v| !seen.contains(v)) {
                    seen.push(v);
                }
            }
            seen.len() > 1
        })
        .collect()
}

/// The plots of an experiment file that names none: every metric against the first numeric
/// swept parameter (the other swept parameters and the methods make the series).
pub fn default_plots(exp: &Experiment, outcomes: &[PointOutcome]) -> Vec<PlotEntry> {
    let Some(x) = exp
        .swept()
        .into_iter()
        .find(|name| outcomes.iter().all(|o| o.point.value(name).and_then(numeric).is_some()))
    else {
        return Vec::new();
    };
    let has = |name: &str| outcomes.iter().any(|o| o.cells.iter().any(|c| metric(o, c, name).is_some()));
    let mut plots = vec![
        ("error_mean", vec!["error_mean"], true, "average localization error (m)"),
        ("error_median", vec!["error_median"], true, "median localization error (m)"),
        ("iterations", vec!["iterations_mean"], false, "mean sensing iterations"),
        ("converged", vec!["converged_fraction"], false, "fraction of trials converged"),
        (
            "throughput_loss",
            vec!["loss_reserved", "loss_released"],
            false,
            "throughput loss (fraction of RBs)",
        ),
    ];
    if has("sum_rate") {
        plots.push(("sum_rate", vec!["sum_rate"], false, "DL sum-rate R_0 (bit/s)"));
    }
    if has("peb_mean") {
        plots.push(("peb", vec!["error_mean", "peb_mean"], true, "error and position error bound (m)"));
    }
    plots
        .into_iter()
        .map(|(stem, y, log_y, y_label)| PlotEntry {
            name: format!("{}_{stem}", exp.name()),
            kind: PlotKind::Line,
            x: Some(x.clone()),
            y: y.into_iter().map(String::from).collect(),
            filter: Default::default(),
            log_x: false,
            log_y,
            title: format!("{}: {y_label}", exp.name()),
            x_label: x.clone(),
            y_label: y_label.into(),
            y_scale: 1.0,
            reference: Vec::new(),
            goals: true,
        })
        .collect()
}

/// The outcomes a plot shows.
pub fn selected<'a>(plot: &PlotEntry, outcomes: &'a [PointOutcome]) -> Vec<&'a PointOutcome> {
    outcomes.iter().filter(|o| matches(&o.point, &plot.filter)).collect()
}

/// Builds the figure of `plot` from the outcomes.
pub fn figure(exp: &Experiment, plot: &PlotEntry, outcomes: &[PointOutcome]) -> Result<Figure> {
    let shown = selected(plot, outcomes);
    if shown.is_empty() {
        bail!("plot `{}`: its filter selects no point", plot.name);
    }
    let vary = varying(exp, &shown);
    let mut series: Vec<Series> = Vec::new();
    let mut bases: Vec<String> = Vec::new();
    let mut push = |base: String, metric: usize, label: String, p: XY| match series
        .iter_mut()
        .find(|s| s.label == label)
    {
        Some(s) => s.points.push(p),
        None => {
            let colour = bases.iter().position(|b| *b == base).unwrap_or_else(|| {
                bases.push(base.clone());
                bases.len() - 1
            });
            series.push(Series { label, points: vec![p], colour, dashed: metric > 0 });
        }
    };
    match plot.kind {
        PlotKind::Line => {
            let x = line_axis(exp, plot)?;
            for o in &shown {
                let Some(xv) = o.point.value(x).and_then(numeric) else {
                    bail!("plot `{}`: x = `{x}` must be numeric", plot.name);
                };
                for c in &o.cells {
                    for (k, name) in plot.y.iter().enumerate() {
                        let Some(v) = metric(o, c, name) else { continue };
                        let base = series_label(exp, o, &c.method, Some(x), &vary);
                        let label = if plot.y.len() > 1 {
                            format!("{base} ({})", metric_label(name))
                        } else {
                            base.clone()
                        };
                        push(base, k, label, (xv, v.value, v.ci));
                    }
                }
            }
        }
        PlotKind::IterationsCdf => {
            for o in &shown {
                for c in &o.cells {
                    let label = series_label(exp, o, &c.method, None, &vary);
                    for (j, p) in c.iterations.cdf().into_iter().enumerate() {
                        push(label.clone(), 0, label.clone(), ((j + 1) as f64, p, None));
                    }
                }
            }
        }
        PlotKind::ErrorCdf => {
            for o in &shown {
                for c in &o.cells {
                    let label = series_label(exp, o, &c.method, None, &vary);
                    for (i, &e) in c.error_cdf.iter().enumerate() {
                        let q = isac::montecarlo::stats::cdf_level(i);
                        // a log axis cannot show an error of 0 (an exact fix)
                        if !plot.log_x || e > 0.0 {
                            push(label.clone(), 0, label.clone(), (e, q, None));
                        }
                    }
                }
            }
        }
    }
    for s in &mut series {
        s.points.sort_by(|a, b| a.0.total_cmp(&b.0));
        for p in &mut s.points {
            p.1 *= plot.y_scale;
            p.2 = p.2.map(|(lo, hi)| (lo * plot.y_scale, hi * plot.y_scale));
        }
    }
    note_coinciding(&mut series);
    let (references, x_references) = reference_lines(exp, plot);
    Ok(Figure {
        title: plot.title.clone(),
        x_label: plot.x_label.clone(),
        y_label: plot.y_label.clone(),
        log_x: plot.log_x,
        log_y: plot.log_y,
        steps: plot.kind == PlotKind::IterationsCdf,
        y_scale: plot.y_scale,
        series,
        references,
        x_references,
    })
}

/// The swept parameter on the x axis of the line plot `plot`, its metrics checked.
fn line_axis<'p>(exp: &Experiment, plot: &'p PlotEntry) -> Result<&'p str> {
    let x = plot.x.as_deref().ok_or_else(|| err!("plot `{}`: a line plot needs `x`", plot.name))?;
    if !exp.swept().iter().any(|s| s == x) {
        bail!("plot `{}`: x = `{x}` is not a swept parameter", plot.name);
    }
    for name in &plot.y {
        if !crate::experiment::METRICS.contains(&name.as_str()) {
            bail!("plot `{}`: unknown metric `{name}` (one of {:?})", plot.name, crate::experiment::METRICS);
        }
    }
    Ok(x)
}

/// Reference lines at a value each, with their legend text.
type Lines = Vec<(f64, String)>;

/// The reference lines of `plot`, horizontal (y after `y_scale`) and vertical (x), each with
/// its legend text: the plot's own, then the study's goals where the plot has an error axis
/// ([`goals`]; `goals = false` leaves them out, a line of the plot's at the same value replaces
/// one).
fn reference_lines(exp: &Experiment, plot: &PlotEntry) -> (Lines, Lines) {
    let mut horizontal: Lines =
        plot.reference.iter().filter_map(|r| Some((r.y? * plot.y_scale, r.label.clone()))).collect();
    let mut vertical: Lines = plot.reference.iter().filter_map(|r| Some((r.x?, r.label.clone()))).collect();
    let error_axis = plot.kind == PlotKind::Line && plot.y.iter().all(|m| is_error_metric(m));
    let lines = match plot.kind {
        _ if !plot.goals => None,
        PlotKind::ErrorCdf => Some(&mut vertical),
        _ if error_axis && plot.y_scale == 1.0 => Some(&mut horizontal),
        _ => None,
    };
    if let Some(lines) = lines {
        for (at, label) in goals(exp) {
            if !lines.iter().any(|(v, _)| (v - at).abs() <= 1e-9 * at) {
                lines.push((at, label.to_string()));
            }
        }
    }
    (horizontal, vertical)
}

/// The metrics that are localization errors or their bounds, in metres.
fn is_error_metric(name: &str) -> bool {
    name.starts_with("error_") || matches!(name, "peb_mean" | "pcrb_mean" | "track_rmse")
}

/// The goals of a study: the 10 cm indoor target, and in a factory hall 3GPP's IIoT target
/// (0.2 m at 90 %), m.
fn goals(exp: &Experiment) -> Vec<(f64, &'static str)> {
    let mut out = vec![(0.1, "10 cm target")];
    if exp.points.iter().any(|p| p.scenario.channel.fading == isac::params::FadingKind::Inf) {
        out.push((0.2, "0.2 m: 3GPP IIoT target (p90)"));
    }
    out
}

/// A series drawn exactly over an earlier one (the same points) says so in its legend text,
/// "(= the earlier one's label)": the line on top hides the one below, its markers do not.
fn note_coinciding(series: &mut [Series]) {
    for j in 1..series.len() {
        let same = |a: &Series, b: &Series| {
            a.points.len() == b.points.len()
                && a.points.iter().zip(&b.points).all(|(p, q)| p.0 == q.0 && p.1 == q.1)
        };
        if let Some(i) = (0..j).find(|&i| same(&series[i], &series[j])) {
            let earlier = series[i].label.clone();
            series[j].label = format!("{} (= {earlier})", series[j].label);
        }
    }
}

fn ranges(fig: &Figure) -> ((f64, f64), (f64, f64)) {
    let xs = fig.series.iter().flat_map(|s| s.points.iter().map(|p| p.0));
    let xs =
        xs.chain(fig.x_references.iter().map(|r| r.0)).filter(|x| x.is_finite() && (!fig.log_x || *x > 0.0));
    let (mut x0, mut x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    let ys = fig.series.iter().flat_map(|s| {
        s.points.iter().flat_map(|&(_, y, ci)| {
            let (lo, hi) = ci.unwrap_or((y, y));
            [y, lo, hi]
        })
    });
    let ys = ys.chain(fig.references.iter().map(|r| r.0));
    let ys: Vec<f64> = ys.filter(|y| y.is_finite() && (!fig.log_y || *y > 0.0)).collect();
    let (mut y0, mut y1) =
        ys.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &y| (a.min(y), b.max(y)));
    if !(x0.is_finite() && x1.is_finite()) {
        (x0, x1) = (0.0, 1.0);
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if !(y0.is_finite() && y1.is_finite()) {
        (y0, y1) = (if fig.log_y { 1e-3 } else { 0.0 }, 1.0);
    }
    if fig.log_y {
        (y0, y1) = (y0 / 1.6, y1 * 1.6);
    } else {
        let pad = 0.06 * (y1 - y0).max(1e-12);
        (y0, y1) = ((y0 - pad).min(0.0f64.max(y0 - pad)), y1 + pad);
        if fig.steps {
            (y0, y1) = (0.0, 1.02);
        }
    }
    if fig.log_x {
        (x0, x1) = (x0 / 1.2, x1 * 1.2);
    } else {
        let pad = 0.04 * (x1 - x0);
        (x0, x1) = (x0 - pad, x1 + pad);
    }
    ((x0, x1), (y0, y1))
}

/// Colour `i` of the palette shared by every plot (it repeats after ten).
pub fn colour(i: usize) -> RGBColor {
    const C: [RGBColor; 10] = [
        RGBColor(0, 114, 189),
        RGBColor(217, 83, 25),
        RGBColor(237, 177, 32),
        RGBColor(126, 47, 142),
        RGBColor(119, 172, 48),
        RGBColor(77, 190, 238),
        RGBColor(162, 20, 47),
        RGBColor(0, 0, 0),
        RGBColor(128, 128, 128),
        RGBColor(255, 0, 255),
    ];
    C[i % C.len()]
}

/// How the axes of a figure are drawn: their tick labels, and the floor below which values are
/// drawn at it (a logarithmic axis cannot show 0).
struct Axes<'a> {
    x_label: &'a dyn Fn(&f64) -> String,
    y_label: &'a dyn Fn(&f64) -> String,
    floor: f64,
}

/// Draws `fig` on `root` with the axes `x` and `y` (ranged coordinates, their ticks chosen by
/// the caller): the mesh, each series with its markers and CI bars, the reference lines, and
/// the legend beside the plot.
fn draw_chart<DB, X, Y>(
    root: &DrawingArea<DB, Shift>,
    fig: &Figure,
    x: X,
    y: Y,
    axes: &Axes<'_>,
) -> Result<()>
where
    DB: DrawingBackend,
    X: AsRangedCoord<Value = f64>,
    Y: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    root.fill(&WHITE).map_err(drawing)?;
    let (plot_area, legend_area) = root.split_horizontally(SIZE.0 - legend_width(fig));
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(&fig.title, ("sans-serif", 20))
        .margin(16)
        .x_label_area_size(46)
        .y_label_area_size(70)
        .build_cartesian_2d(x, y)
        .map_err(drawing)?;
    chart
        .configure_mesh()
        .x_desc(fig.x_label.as_str())
        .y_desc(fig.y_label.as_str())
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .x_label_formatter(axes.x_label)
        .y_label_formatter(axes.y_label)
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(drawing)?;
    let floor = axes.floor;
    let legend = Legend { area: &legend_area };
    for (i, s) in fig.series.iter().enumerate() {
        draw_series(&mut chart, s, i, fig.steps, floor)?;
        let c = colour(s.colour);
        legend.entry(i, &s.label, c.stroke_width(3), s.dashed.then_some((6, 4)), Some((i, c)))?;
    }
    let (xr, yr) = (chart.x_range(), chart.y_range());
    let rows = fig.series.len();
    for (i, (y, label)) in fig.references.iter().enumerate() {
        let (style, (dash, gap)) = reference_style(i);
        let line = vec![(xr.start, y.max(floor)), (xr.end, y.max(floor))];
        chart.draw_series(DashedLineSeries::new(line, dash, gap, style)).map_err(drawing)?;
        legend.entry(rows + i, label, style, Some((dash, gap)), None)?;
    }
    for (i, (x, label)) in fig.x_references.iter().enumerate() {
        let k = fig.references.len() + i;
        let (style, (dash, gap)) = reference_style(k);
        let line = vec![(*x, yr.start), (*x, yr.end)];
        chart.draw_series(DashedLineSeries::new(line, dash, gap, style)).map_err(drawing)?;
        legend.entry(rows + k, label, style, Some((dash, gap)), None)?;
    }
    if fig.series.iter().any(|s| s.points.iter().any(|p| p.2.is_some())) {
        let row = 60 + 22 * (rows + fig.references.len() + fig.x_references.len()) as i32 + 10;
        legend_area
            .draw(&Text::new("bars: 90 % CI of the mean", (4, row), ("sans-serif", 12).into_font()))
            .map_err(drawing)?;
    }
    root.present().map_err(drawing)?;
    Ok(())
}

/// The style of reference line `i`: a colour and a dash pattern (dash, gap, px) of its own,
/// none of them a series' colour, so that two references are told apart and from the curves.
fn reference_style(i: usize) -> (ShapeStyle, (u32, u32)) {
    const STYLES: [(RGBColor, (u32, u32)); 4] = [
        (RGBColor(200, 0, 40), (10, 5)),
        (RGBColor(40, 40, 40), (3, 4)),
        (RGBColor(0, 130, 110), (14, 4)),
        (RGBColor(150, 90, 0), (2, 2)),
    ];
    let (c, dashes) = STYLES[i % STYLES.len()];
    (c.stroke_width(2), dashes)
}

/// The error of a drawing backend, as an internal error.
fn drawing<E: std::fmt::Debug>(e: E) -> crate::Error {
    err!(Kind::Internal, "drawing the plot: {e:?}")
}

/// One series on `chart`: its line (as steps when `steps`), its points with the marker of
/// series `index` and its CI bars, values below `floor` at it.
fn draw_series<DB, CT>(
    chart: &mut ChartContext<'_, DB, CT>,
    s: &Series,
    index: usize,
    steps: bool,
    floor: f64,
) -> Result<()>
where
    DB: DrawingBackend,
    CT: CoordTranslate<From = (f64, f64)>,
{
    let c = colour(s.colour);
    let mut line: Vec<(f64, f64)> = Vec::new();
    for (k, &(x, y, _)) in s.points.iter().enumerate() {
        if steps && k > 0 {
            line.push((x, s.points[k - 1].1.max(floor)));
        }
        line.push((x, y.max(floor)));
    }
    if s.dashed {
        chart.draw_series(DashedLineSeries::new(line, 8, 5, c.stroke_width(2))).map_err(drawing)?;
    } else {
        chart.draw_series(LineSeries::new(line, c.stroke_width(2))).map_err(drawing)?;
    }
    let points: Vec<(f64, f64)> = s.points.iter().map(|&(x, y, _)| (x, y.max(floor))).collect();
    draw_markers(chart, &points, index, c)?;
    let bars = s.points.iter().filter_map(|&(x, y, ci)| {
        ci.map(|(lo, hi)| {
            ErrorBar::new_vertical(x, lo.max(floor), y.max(floor), hi.max(floor), c.stroke_width(1), 8)
        })
    });
    chart.draw_series(bars).map_err(drawing)?;
    Ok(())
}

/// The markers of series `index` in colour `c` at `points`: a filled circle, a filled triangle,
/// a cross, a hollow circle, a hollow triangle, then again; series that coincide stay visible by
/// their markers.
fn draw_markers<DB, CT>(
    chart: &mut ChartContext<'_, DB, CT>,
    points: &[(f64, f64)],
    index: usize,
    c: RGBColor,
) -> Result<()>
where
    DB: DrawingBackend,
    CT: CoordTranslate<From = (f64, f64)>,
{
    let at = points.iter().copied();
    match index % 5 {
        0 => chart.draw_series(at.map(|p| Circle::new(p, 3, c.filled()))),
        1 => chart.draw_series(at.map(|p| TriangleMarker::new(p, 5, c.filled()))),
        2 => chart.draw_series(at.map(|p| Cross::new(p, 4, c.stroke_width(2)))),
        3 => chart.draw_series(at.map(|p| Circle::new(p, 4, c.stroke_width(2)))),
        _ => chart.draw_series(at.map(|p| TriangleMarker::new(p, 6, c.stroke_width(2)))),
    }
    .map_err(drawing)?;
    Ok(())
}

/// The legend beside a plot: one row per entry, a line sample and its label.
struct Legend<'a, DB: DrawingBackend> {
    area: &'a DrawingArea<DB, Shift>,
}

impl<DB: DrawingBackend> Legend<'_, DB> {
    /// Entry `row` (from the top): a line sample in `style`, dashed with (dash, gap) pixels when
    /// `dashes` is given, with the marker of series `marker.0` in colour `marker.1` on it, and
    /// `label`.
    fn entry(
        &self,
        row: usize,
        label: &str,
        style: ShapeStyle,
        dashes: Option<(u32, u32)>,
        marker: Option<(usize, RGBColor)>,
    ) -> Result<()> {
        let y = 60 + 22 * row as i32;
        let sample = vec![(4, y), (30, y)];
        match dashes {
            Some((dash, gap)) => self
                .area
                .draw(&plotters::element::DashedPathElement::new(sample, dash, gap, style))
                .map_err(drawing)?,
            None => self.area.draw(&PathElement::new(sample, style)).map_err(drawing)?,
        }
        if let Some((index, c)) = marker {
            let at = (17, y);
            match index % 5 {
                0 => self.area.draw(&Circle::new(at, 3, c.filled())),
                1 => self.area.draw(&TriangleMarker::new(at, 5, c.filled())),
                2 => self.area.draw(&Cross::new(at, 4, c.stroke_width(2))),
                3 => self.area.draw(&Circle::new(at, 4, c.stroke_width(2))),
                _ => self.area.draw(&TriangleMarker::new(at, 6, c.stroke_width(2))),
            }
            .map_err(drawing)?;
        }
        self.area
            .draw(&Text::new(label.to_string(), (38, y - 8), ("sans-serif", 14).into_font()))
            .map_err(drawing)?;
        Ok(())
    }
}

/// Axis tick text: integers without decimals, other values with up to 4 significant digits.
fn tick(v: f64) -> String {
    if v != 0.0 && (v.abs() >= 1e5 || v.abs() < 1e-3) {
        return format!("{v:.1e}");
    }
    if (v - v.round()).abs() < 1e-9 * v.abs().max(1.0) {
        return format!("{}", v.round());
    }
    let digits = (3 - v.abs().log10().floor() as i32).clamp(0, 8) as usize;
    let s = format!("{v:.digits$}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The ticks of each logarithmic axis of `fig` over its ranges: (x, y), empty for a linear axis.
pub fn log_axis_ticks(fig: &Figure) -> (Vec<f64>, Vec<f64>) {
    let ((x0, x1), (y0, y1)) = ranges(fig);
    let xs: Vec<f64> = if fig.steps {
        Vec::new()
    } else {
        fig.series.iter().flat_map(|s| s.points.iter().map(|p| p.0)).collect()
    };
    let x = if fig.log_x { ticks::log_ticks(x0, x1, &xs) } else { Vec::new() };
    let y = if fig.log_y { ticks::log_ticks(y0, y1, &[]) } else { Vec::new() };
    (x, y)
}

/// The label of a tick at `v` of an axis labelled `label`: on a logarithmic axis in the unit a
/// reader thinks in ([`ticks::label`]), on a linear one as a plain number.
fn tick_text(v: f64, log: bool, label: &str) -> String {
    if log { ticks::label(v, ticks::Unit::of_label(label)) } else { tick(v) }
}

fn draw_any<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, fig: &Figure) -> Result<()> {
    let ((x0, x1), (y0, y1)) = ranges(fig);
    let (xt, yt) = log_axis_ticks(fig);
    let x_label = |x: &f64| tick_text(*x, fig.log_x, &fig.x_label);
    let y_label = |y: &f64| tick_text(*y, fig.log_y, &fig.y_label);
    let floor = if fig.log_y { y0 } else { f64::NEG_INFINITY };
    let axes = Axes { x_label: &x_label, y_label: &y_label, floor };
    let log_x =
        || (x0..x1).log_scale().with_key_points(xt.clone()).with_light_points(ticks::log_minor_ticks(x0, x1));
    let log_y =
        || (y0..y1).log_scale().with_key_points(yt.clone()).with_light_points(ticks::log_minor_ticks(y0, y1));
    match (fig.log_x, fig.log_y) {
        (false, false) => draw_chart(root, fig, x0..x1, y0..y1, &axes),
        (true, false) => draw_chart(root, fig, log_x(), y0..y1, &axes),
        (false, true) => draw_chart(root, fig, x0..x1, log_y(), &axes),
        (true, true) => draw_chart(root, fig, log_x(), log_y(), &axes),
    }
}

/// The figure as SVG text.
pub fn svg(fig: &Figure) -> Result<String> {
    register_fonts();
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, SIZE).into_drawing_area();
        draw_any(&root, fig)?;
    }
    Ok(buf)
}

/// Writes the figure as `<stem>.svg` and `<stem>.png` in `dir`; returns both paths.
pub fn write(fig: &Figure, dir: &Path, stem: &str) -> Result<Vec<std::path::PathBuf>> {
    let svg_path = dir.join(format!("{stem}.svg"));
    write_atomic(&svg_path, svg(fig)?.as_bytes())?;
    let png_path = dir.join(format!("{stem}.png"));
    write_atomic_with(&png_path, |tmp| draw_any(&BitMapBackend::new(tmp, SIZE).into_drawing_area(), fig))?;
    Ok(vec![svg_path, png_path])
}
