//! `isac trace`: a picture of one trial — the deployment, the subsets the edge server chose,
//! the range annuli d̂ ± √CRLB~ of every iteration and the estimates moving to the target.

use crate::experiment::Experiment;
use crate::output::write_atomic;
use crate::plot::{Picture, colour, write_picture};
use crate::{Result, bail, err};
use isac::bounds::crlb_range_paper;
use isac::deployment::Deployment;
use isac::edge_server::Outcome;
use isac::geometry::Point;
use isac::montecarlo::{PointRunner, PointSpec};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde_json::json;
use std::path::{Path, PathBuf};

/// The experiment traced when no `--config` is given: the paper's AWGN setting, J_max = 10.
pub const DEFAULT_CONFIG: &str = r#"
[experiment]
name = "trace"
[scenario]
frame.j_max = 10
[[method]]
preset = "proposed"
"#;

const SIZE: (u32, u32) = (1500, 720);
const LEGEND: u32 = 330;

/// One iteration as drawn.
struct Drawn {
    subset: Vec<usize>,
    /// (AP position, d̂, σ) per report.
    rings: Vec<(usize, Point, f64, f64)>,
    estimate: Point,
}

/// The part of the circle (centre `c`, radius `r`) near the window centred at `w_c` with
/// half-size `w`, as a polyline fine enough for the window; empty when it misses the window.
fn arc(c: Point, r: f64, w_c: Point, w: f64) -> Vec<(f64, f64)> {
    let reach = w * std::f64::consts::SQRT_2;
    let d = c.distance(w_c);
    if (d - r).abs() > reach {
        return Vec::new();
    }
    let theta0 = (w_c.y - c.y).atan2(w_c.x - c.x);
    let delta = if r <= reach || d <= reach {
        std::f64::consts::PI
    } else {
        (2.0 * reach / r).min(std::f64::consts::PI)
    };
    let n = 600;
    (0..=n)
        .map(|i| {
            let t = theta0 - delta + 2.0 * delta * i as f64 / n as f64;
            (c.x + r * t.cos(), c.y + r * t.sin())
        })
        .collect()
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    (x0, x1, y0, y1): (f64, f64, f64, f64),
    d: &Deployment,
    its: &[Drawn],
    links: &[(Point, bool)],
    annuli: bool,
) -> Result<()> {
    let err = |e: String| err!(Kind::Internal, "drawing the trace: {e}");
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 17))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(50)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(format!("{e:?}")))?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style(("sans-serif", 12))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()
        .map_err(|e| err(format!("{e:?}")))?;
    let inside = |p: Point| p.x >= x0 && p.x <= x1 && p.y >= y0 && p.y <= y1;
    let window = (Point::new(0.5 * (x0 + x1), 0.5 * (y0 + y1)), 0.5 * (x1 - x0).max(y1 - y0));
    // a hall with machines (docs/hall.md): the boxes, clipped to the panel, and the sensed
    // APs' links to the target, solid in line of sight and dashed when a machine blocks them
    if let Some(plan) = &d.hall {
        let boxes = plan.machines().iter().filter_map(|m| {
            let (a, b) = ((m.x_min.max(x0), m.y_min.max(y0)), (m.x_max.min(x1), m.y_max.min(y1)));
            (a.0 < b.0 && a.1 < b.1).then(|| Rectangle::new([a, b], RGBColor(205, 205, 215).filled()))
        });
        chart.draw_series(boxes).map_err(|e| err(format!("{e:?}")))?;
        let t = d.target;
        for &(s, los) in links {
            let pieces: Vec<[(f64, f64); 2]> = if los {
                vec![[(s.x, s.y), (t.x, t.y)]]
            } else {
                // dashes of 1/80 of the panel, every other drawn
                let dash = (x1 - x0).max(y1 - y0) / 80.0;
                let n = ((s.distance(t) / dash).ceil() as usize).max(1);
                let at = |k: usize| {
                    let f = k as f64 / n as f64;
                    (s.x + f * (t.x - s.x), s.y + f * (t.y - s.y))
                };
                (0..n).step_by(2).map(|k| [at(k), at(k + 1)]).collect()
            };
            for [a, b] in pieces {
                if inside(Point::new(a.0, a.1)) && inside(Point::new(b.0, b.1)) {
                    let c = if los { RGBColor(30, 130, 60) } else { RGBColor(200, 60, 40) };
                    chart
                        .draw_series(LineSeries::new([a, b], c.stroke_width(1)))
                        .map_err(|e| err(format!("{e:?}")))?;
                }
            }
        }
    }
    chart
        .draw_series(
            d.aps
                .iter()
                .filter(|p| inside(**p))
                .map(|p| Circle::new((p.x, p.y), 3, RGBColor(150, 150, 150).filled())),
        )
        .map_err(|e| err(format!("{e:?}")))?;
    for (j, it) in its.iter().enumerate() {
        let c = colour(j);
        for &(n, s, range, sigma) in &it.rings {
            let radii: &[f64] = if annuli { &[range - sigma, range, range + sigma] } else { &[range] };
            for &r in radii.iter().filter(|r| **r > 0.0) {
                let width = if annuli && r != range { 1 } else { 2 };
                // plotters draws points outside the axes on their edge: keep the inside runs
                let pts = arc(s, r, window.0, window.1);
                for run in pts.split(|&(x, y)| !inside(Point::new(x, y))).filter(|run| run.len() > 1) {
                    chart
                        .draw_series(LineSeries::new(run.iter().copied(), c.mix(0.55).stroke_width(width)))
                        .map_err(|e| err(format!("{e:?}")))?;
                }
            }
            if inside(s) {
                chart
                    .draw_series([Circle::new((s.x, s.y), 6 + 3 * j as i32, c.stroke_width(2))])
                    .map_err(|e| err(format!("{e:?}")))?;
                chart
                    .draw_series([Text::new(
                        format!("AP {n}"),
                        (s.x, s.y),
                        ("sans-serif", 12).into_font().color(&c),
                    )])
                    .map_err(|e| err(format!("{e:?}")))?;
            }
        }
    }
    let path: Vec<(f64, f64)> = its.iter().map(|it| (it.estimate.x, it.estimate.y)).collect();
    chart
        .draw_series(LineSeries::new(path, BLACK.mix(0.6).stroke_width(1)))
        .map_err(|e| err(format!("{e:?}")))?;
    for (j, it) in its.iter().enumerate() {
        let e = it.estimate;
        chart
            .draw_series([Circle::new((e.x, e.y), 5, colour(j).filled())])
            .map_err(|e| err(format!("{e:?}")))?;
        if inside(e) {
            chart
                .draw_series([Text::new(format!("q{}", j + 1), (e.x, e.y), ("sans-serif", 13).into_font())])
                .map_err(|e| err(format!("{e:?}")))?;
        }
    }
    let t = d.target;
    chart
        .draw_series([Cross::new((t.x, t.y), 8, BLACK.stroke_width(3))])
        .map_err(|e| err(format!("{e:?}")))?;
    Ok(())
}

/// The picture of one trial.
struct TracePicture<'a> {
    title: &'a str,
    d: &'a Deployment,
    its: &'a [Drawn],
    /// In a hall with machines: each sensing AP and whether it sees the target.
    links: &'a [(Point, bool)],
    area: (f64, f64),
    legend: &'a [String],
}

impl Picture for TracePicture<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let TracePicture { title, d, its, links, area, legend } = *self;
        let err = |e: String| err!(Kind::Internal, "drawing the trace: {e}");
        root.fill(&WHITE).map_err(|e| err(format!("{e:?}")))?;
        let root = root.titled(title, ("sans-serif", 18)).map_err(|e| err(format!("{e:?}")))?;
        let (main, side) = root.split_horizontally(SIZE.0 - LEGEND);
        let (left, right) = main.split_horizontally((SIZE.0 - LEGEND) / 2);
        let pad = 0.03 * area.0.max(area.1);
        draw_panel(&left, "deployment", (-pad, area.0 + pad, -pad, area.1 + pad), d, its, links, false)?;
        let last = its.last().map_or(0.0, |it| it.estimate.distance(d.target));
        let w = (4.0 * last).clamp(1.0, 0.5 * area.0.max(area.1));
        let t = d.target;
        draw_panel(
            &right,
            &format!("around the target (±{w:.2} m), annuli: measured range ± √CRLB"),
            (t.x - w, t.x + w, t.y - w, t.y + w),
            d,
            its,
            links,
            true,
        )?;
        for (j, line) in legend.iter().enumerate() {
            let y = 40 + 22 * j as i32;
            if j < its.len() {
                side.draw(&Circle::new((10, y + 7), 5, colour(j).filled()))
                    .map_err(|e| err(format!("{e:?}")))?;
            }
            side.draw(&Text::new(line.clone(), (22, y), ("sans-serif", 13).into_font()))
                .map_err(|e| err(format!("{e:?}")))?;
        }
        root.present().map_err(|e| err(format!("{e:?}")))?;
        Ok(())
    }
}

/// Point `point` of `exp` as one drawn trial or track runs it: the point, the index of the
/// method labelled `method` (the first by default), its spec at the point's J_max (with the
/// PEB) and the random stream the engine gives it. Bad indices and labels are errors naming the
/// argument.
pub(crate) fn one_point<'e>(
    exp: &'e Experiment,
    point: usize,
    method: Option<&str>,
) -> Result<(&'e crate::experiment::Point, usize, PointSpec, u64)> {
    let p = exp.points.get(point).ok_or_else(|| {
        err!("invalid argument --point {point}: the experiment has {} points", exp.points.len())
    })?;
    let mi = match method {
        None => 0,
        Some(l) => exp.methods.iter().position(|m| m.label == l).ok_or_else(|| {
            err!(
                "invalid argument --method \"{l}\": the methods are {:?}",
                exp.methods.iter().map(|m| &m.label).collect::<Vec<_>>()
            )
        })?,
    };
    // the point's methods: a sweep of `method.rbs_per_ap` sets their RBs per AP
    let mut spec = PointSpec::new(p.scenario.clone(), p.methods.clone());
    spec.j_values = vec![p.j_max];
    spec.peb = true;
    let stream = if exp.file.experiment.independent_points { point as u64 + 1 } else { 0 };
    Ok((p, mi, spec, stream))
}

/// Traces trial `trial` of point `point` of `exp` for the method labelled `method` (the first
/// one by default); writes `<stem>.svg`, `<stem>.png` and `<stem>.json` into `dir`.
pub fn trace(
    exp: &Experiment,
    point: usize,
    method: Option<&str>,
    seed: u64,
    trial: u64,
    dir: &Path,
) -> Result<Vec<PathBuf>> {
    let (p, mi, spec, stream) = one_point(exp, point, method)?;
    let runner = PointRunner::new(&spec, seed, stream)?;
    let (d, outcome): (Deployment, Outcome) = runner.trace(trial, mi)?;
    if outcome.trace.is_empty() {
        bail!(Kind::Internal, "the run recorded no iteration");
    }
    let link = p.scenario.radio.link_budget();
    // the iteration's estimate as the edge server concluded it (with angles an ambiguous WLS
    // solution may have been resolved by the previous estimate: `Step::estimate`)
    let its: Vec<Drawn> = outcome
        .trace
        .iter()
        .zip(&outcome.steps)
        .map(|(it, step)| Drawn {
            subset: it.plan.subset.clone(),
            rings: it
                .reports
                .iter()
                .map(|r| (r.ap, d.aps[r.ap], r.range_m, crlb_range_paper(&link, r.range_m, r.samples).sqrt()))
                .collect(),
            estimate: step.estimate,
        })
        .collect();
    let m = &p.methods[mi];
    let mut legend: Vec<String> = its
        .iter()
        .enumerate()
        .map(|(j, it)| {
            format!("j = {}: S = {:?}, error {:.3} m", j + 1, it.subset, it.estimate.distance(d.target))
        })
        .collect();
    legend.push(String::new());
    legend.push(format!("final: error {:.4} m", outcome.estimate.distance(d.target)));
    legend.push(match outcome.converged_at {
        Some(j) => format!("converged at iteration {j}"),
        None => format!("not converged within J_max = {}", p.j_max),
    });
    legend.push("x = target; rings = sensing APs;".into());
    legend.push("circles = measured ranges".into());
    // a hall with machines: the links of the APs that sensed, LOS or blocked at the target
    let mut sensing: Vec<usize> = its.iter().flat_map(|it| it.subset.iter().copied()).collect();
    sensing.sort_unstable();
    sensing.dedup();
    let links: Vec<(Point, bool)> =
        sensing.iter().filter_map(|&n| d.los_at(n, d.target).map(|los| (d.aps[n], los))).collect();
    if let Some(plan) = &d.hall {
        let clear = links.iter().filter(|(_, los)| *los).count();
        legend.push(format!("grey: {} machines; links of the", plan.machines().len()));
        legend.push(format!("sensing APs: {clear} LOS (solid green),"));
        legend.push(format!("{} blocked (dashed red)", links.len() - clear));
    }
    let s = &p.scenario;
    let hall =
        if d.hall.is_some() { format!(" ({} hall)", s.channel.hall_layout.name()) } else { String::new() };
    let title = format!(
        "{}, trial {trial}, seed {seed}: {} fading{hall}, M = {}, K = {}",
        m.label,
        s.channel.fading.name(),
        s.channel.antennas,
        s.selection.k
    );
    let stem = format!("trace-seed{seed}-trial{trial}");
    let area = (s.deployment.area_width_m, s.deployment.area_height_m);
    let (svg_path, png_path) = write_picture(
        dir,
        &stem,
        SIZE,
        &TracePicture { title: &title, d: &d, its: &its, links: &links, area, legend: &legend },
    )?;
    let doc = json!({
        "seed": seed, "trial": trial, "method": m, "scenario": s,
        "aps": d.aps, "target": d.target,
        "machines": d.hall.as_ref().map(|p| p.machines().iter().map(|m| m.row()).collect::<Vec<_>>()),
        "links_los": (0..d.aps.len()).map(|n| d.los_at(n, d.target)).collect::<Vec<_>>(),
        "iterations": outcome.trace.iter().zip(&outcome.steps).map(|(it, step)| json!({
            "subset": it.plan.subset, "rbs_per_ap": it.plan.rbs_per_ap, "reports": it.reports,
            "estimate": step.estimate, "error_m": step.estimate.distance(d.target),
            "ambiguous": step.ambiguous, "alternative": it.estimate.alternative,
            "next_subset": it.selection.as_ref().map(|s| &s.subset),
        })).collect::<Vec<_>>(),
        "final_estimate": outcome.estimate, "final_error_m": outcome.estimate.distance(d.target),
        "converged_at": outcome.converged_at,
    });
    let json_path = dir.join(format!("{stem}.json"));
    write_atomic(&json_path, serde_json::to_string_pretty(&doc)?.as_bytes())?;
    Ok(vec![svg_path, png_path, json_path])
}
