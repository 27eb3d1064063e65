//! `isac track`: a picture of one track (docs/tracking.md) — the deployment with the subsets
//! the edge server chose along the way, the true path and the estimates around it, and the
//! error over time against the posterior CRB — with its per-epoch CSV and a JSON sidecar.

use crate::experiment::Experiment;
use crate::output::write_atomic;
use crate::plot::{Picture, colour, write_picture};
use crate::ticks;
use crate::{Result, bail, err};
use isac::deployment::Deployment;
use isac::montecarlo::track::EpochOutcome;
use isac::montecarlo::{PointRunner, trial_deployment};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde_json::json;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const SIZE: (u32, u32) = (1800, 640);

/// The per-epoch table of a track.
pub fn epochs_csv(epochs: &[EpochOutcome], burn_in: u32, loss_threshold_m: f64) -> String {
    let mut out = String::from(
        "epoch,time_s,true_x_m,true_y_m,estimate_x_m,estimate_y_m,error_m,judged,lost,occasions,converged_at,\
         subset,pcrb_m,nis,nees,cov_xx_m2,cov_xy_m2,cov_yy_m2\n",
    );
    let opt = |x: Option<f64>| x.map_or(String::new(), |v| v.to_string());
    for (e, ep) in epochs.iter().enumerate() {
        let judged = e as u32 >= burn_in;
        let subset =
            ep.server.run.steps.last().map_or(String::new(), |s| {
                s.subset.iter().map(usize::to_string).collect::<Vec<_>>().join(";")
            });
        let c = ep.server.position_cov;
        let _ = writeln!(
            out,
            "{e},{},{},{},{},{},{},{judged},{},{},{},{subset},{},{},{},{},{},{}",
            ep.server.time_s,
            ep.truth.x,
            ep.truth.y,
            ep.server.estimate.x,
            ep.server.estimate.y,
            ep.error_m,
            ep.error_m > loss_threshold_m,
            ep.server.run.iterations,
            ep.server.run.converged_at.map_or(String::new(), |c| c.to_string()),
            opt(ep.pcrb_m),
            opt(ep.server.nis),
            opt(ep.nees),
            opt(c.map(|c| c.xx)),
            opt(c.map(|c| c.xy)),
            opt(c.map(|c| c.yy)),
        );
    }
    out
}

fn plot_err(e: impl std::fmt::Debug) -> crate::Error {
    err!(Kind::Internal, "drawing the track: {e:?}")
}

/// The deployment: the APs, shaded by how often the track sensed them, the lines of sight of
/// every tenth epoch's last subset, and the true path.
fn draw_deployment<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    d: &Deployment,
    epochs: &[EpochOutcome],
    size: (f64, f64),
) -> Result<()> {
    let pad = 0.03 * size.0.max(size.1);
    let mut chart = ChartBuilder::on(area)
        .caption("deployment: APs (darker: sensed more often), subsets every 10th epoch", ("sans-serif", 15))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(50)
        .build_cartesian_2d(-pad..size.0 + pad, -pad..size.1 + pad)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style(("sans-serif", 12))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()
        .map_err(plot_err)?;
    let mut uses = vec![0u32; d.aps.len()];
    for ep in epochs {
        for s in &ep.server.run.steps {
            for &n in &s.subset {
                uses[n] += 1;
            }
        }
    }
    let most = uses.iter().copied().max().unwrap_or(0).max(1);
    for (e, ep) in epochs.iter().enumerate().step_by(10) {
        if let Some(s) = ep.server.run.steps.last() {
            let c = colour(e / 10);
            for &n in &s.subset {
                let a = d.aps[n];
                chart
                    .draw_series(LineSeries::new(
                        [(ep.truth.x, ep.truth.y), (a.x, a.y)],
                        c.mix(0.35).stroke_width(1),
                    ))
                    .map_err(plot_err)?;
            }
        }
    }
    for (n, a) in d.aps.iter().enumerate() {
        let shade = 200 - (170 * uses[n] / most) as u8;
        chart
            .draw_series([Circle::new((a.x, a.y), 4, RGBColor(shade, shade, shade).filled())])
            .map_err(plot_err)?;
        if uses[n] > 0 {
            chart
                .draw_series([Text::new(format!("{n}"), (a.x, a.y), ("sans-serif", 11).into_font())])
                .map_err(plot_err)?;
        }
    }
    let path: Vec<(f64, f64)> = epochs.iter().map(|e| (e.truth.x, e.truth.y)).collect();
    chart.draw_series(LineSeries::new(path, BLACK.stroke_width(2))).map_err(plot_err)?;
    Ok(())
}

/// Around the track: the true path and the estimates, epoch by epoch.
fn draw_path<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, epochs: &[EpochOutcome]) -> Result<()> {
    let pts = epochs.iter().flat_map(|e| [e.truth, e.server.estimate]);
    let (mut x0, mut x1, mut y0, mut y1) =
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    // the window holds the true path and the estimates near it (within 10 times the path's
    // size): a lost epoch far away is on the error panel, not a reason to shrink the path
    let truth_span = epochs.iter().fold(0.0f64, |m, e| m.max(e.truth.distance(epochs[0].truth)));
    let near = 10.0 * truth_span.max(0.05);
    for p in pts.filter(|p| p.distance(epochs[0].truth) <= near + truth_span) {
        x0 = x0.min(p.x);
        x1 = x1.max(p.x);
        y0 = y0.min(p.y);
        y1 = y1.max(p.y);
    }
    let half = (0.5 * (x1 - x0).max(y1 - y0)).max(0.02) * 1.1;
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("around the track (±{half:.2} m): truth (black), estimates (blue)"),
            ("sans-serif", 15),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(cx - half..cx + half, cy - half..cy + half)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style(("sans-serif", 12))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()
        .map_err(plot_err)?;
    let inside = |p: isac::geometry::Point| (p.x - cx).abs() <= half && (p.y - cy).abs() <= half;
    let truth: Vec<(f64, f64)> = epochs.iter().map(|e| (e.truth.x, e.truth.y)).collect();
    chart.draw_series(LineSeries::new(truth, BLACK.stroke_width(2))).map_err(plot_err)?;
    let blue = colour(0);
    let est: Vec<(f64, f64)> = epochs
        .iter()
        .filter(|e| inside(e.server.estimate))
        .map(|e| (e.server.estimate.x, e.server.estimate.y))
        .collect();
    chart.draw_series(LineSeries::new(est.clone(), blue.mix(0.5).stroke_width(1))).map_err(plot_err)?;
    chart.draw_series(est.iter().map(|&p| Circle::new(p, 3, blue.filled()))).map_err(plot_err)?;
    if let (Some(first), Some(last)) = (epochs.first(), epochs.last()) {
        for (p, label) in [(first.truth, "start"), (last.truth, "end")] {
            chart
                .draw_series([Text::new(label, (p.x, p.y), ("sans-serif", 13).into_font())])
                .map_err(plot_err)?;
        }
    }
    Ok(())
}

/// The error of every epoch over time, with the posterior CRB and the loss threshold.
/// The 10 cm indoor target the error panel draws, m.
const TARGET_M: f64 = 0.1;

fn draw_error<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    epochs: &[EpochOutcome],
    burn_in: u32,
    loss_threshold_m: f64,
) -> Result<()> {
    let t1 = epochs.last().map_or(1.0, |e| e.server.time_s).max(1e-3);
    let values = epochs.iter().map(|e| e.error_m).chain(epochs.iter().filter_map(|e| e.pcrb_m));
    let positive: Vec<f64> = values.filter(|v| *v > 0.0 && v.is_finite()).collect();
    let lo = positive.iter().copied().fold(f64::INFINITY, f64::min).min(loss_threshold_m).min(TARGET_M) / 2.0;
    let hi = positive.iter().copied().fold(0.0, f64::max).max(loss_threshold_m) * 2.0;
    let y = (lo..hi)
        .log_scale()
        .with_key_points(ticks::log_ticks(lo, hi, &[]))
        .with_light_points(ticks::log_minor_ticks(lo, hi));
    let mut chart = ChartBuilder::on(area)
        .caption(
            "error over time (blue), posterior CRB (black), loss threshold (red), 10 cm target (green)",
            ("sans-serif", 15),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t1 * 1.02, y)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("error (m)")
        .label_style(("sans-serif", 12))
        .y_label_formatter(&|v| ticks::label(*v, ticks::Unit::Metres))
        .light_line_style(RGBColor(240, 240, 240))
        .draw()
        .map_err(plot_err)?;
    let target = vec![(0.0, TARGET_M), (t1, TARGET_M)];
    chart
        .draw_series(DashedLineSeries::new(target, 10, 5, RGBColor(0, 130, 60).stroke_width(1)))
        .map_err(plot_err)?;
    let floor = |v: f64| v.max(lo);
    let err_pts: Vec<(f64, f64)> = epochs.iter().map(|e| (e.server.time_s, floor(e.error_m))).collect();
    chart.draw_series(LineSeries::new(err_pts.clone(), colour(0).stroke_width(2))).map_err(plot_err)?;
    chart.draw_series(err_pts.iter().map(|&p| Circle::new(p, 2, colour(0).filled()))).map_err(plot_err)?;
    let pcrb: Vec<(f64, f64)> =
        epochs.iter().filter_map(|e| e.pcrb_m.map(|p| (e.server.time_s, floor(p)))).collect();
    chart.draw_series(LineSeries::new(pcrb, BLACK.stroke_width(1))).map_err(plot_err)?;
    chart
        .draw_series(LineSeries::new([(0.0, loss_threshold_m), (t1, loss_threshold_m)], RED.stroke_width(1)))
        .map_err(plot_err)?;
    if let Some(b) = epochs.get(burn_in as usize).filter(|_| burn_in > 0) {
        chart
            .draw_series(LineSeries::new(
                [(b.server.time_s, lo), (b.server.time_s, hi)],
                RGBColor(150, 150, 150).stroke_width(1),
            ))
            .map_err(plot_err)?;
        chart
            .draw_series([Text::new(
                "burn-in ends",
                (b.server.time_s, hi / 1.5),
                ("sans-serif", 12).into_font(),
            )])
            .map_err(plot_err)?;
    }
    Ok(())
}

/// The picture of one track.
struct TrackPicture<'a> {
    title: &'a str,
    d: &'a Deployment,
    epochs: &'a [EpochOutcome],
    size: (f64, f64),
    judge: (u32, f64),
}

impl Picture for TrackPicture<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let TrackPicture { title, d, epochs, size, judge: (burn_in, loss_threshold_m) } = *self;
        root.fill(&WHITE).map_err(plot_err)?;
        let root = root.titled(title, ("sans-serif", 18)).map_err(plot_err)?;
        let panels = root.split_evenly((1, 3));
        draw_deployment(&panels[0], d, epochs, size)?;
        draw_path(&panels[1], epochs)?;
        draw_error(&panels[2], epochs, burn_in, loss_threshold_m)?;
        root.present().map_err(plot_err)?;
        Ok(())
    }
}

/// Draws track `trial` of point `point` of `exp` for the method labelled `method` (the first
/// one by default) at the point's J_max; writes `<stem>.svg`, `<stem>.png`, `<stem>.csv` (one
/// row per epoch) and `<stem>.json` into `dir`.
pub fn track(
    exp: &Experiment,
    point: usize,
    method: Option<&str>,
    seed: u64,
    trial: u64,
    dir: &Path,
) -> Result<Vec<PathBuf>> {
    let (p, mi, spec, stream) = crate::trace::one_point(exp, point, method)?;
    if !p.scenario.is_track() {
        bail!(
            "point {point} is not a track: set track.epochs > 1, a target.motion or an estimator.tracker \
             (docs/tracking.md)"
        );
    }
    let runner = PointRunner::new(&spec, seed, stream)?;
    let d = trial_deployment(&p.scenario, seed, stream, trial)?;
    let m = &p.methods[mi];
    let epochs = runner.run_track(trial, &d, m, p.j_max, false)?;
    let s = &p.scenario;
    let judged = &epochs[s.track.burn_in as usize..];
    let n = judged.len().max(1) as f64;
    let rmse = (judged.iter().map(|e| e.error_m * e.error_m).sum::<f64>() / n).sqrt();
    let lost = judged.iter().filter(|e| e.error_m > s.track.loss_threshold_m).count();
    let title = format!(
        "{}, track {trial}, seed {seed}: {} motion at {} m/s, tracker {}, {} ranging, {} fading, J_max = {}: \
         RMSE {rmse:.4} m after {} epochs, {lost} lost",
        m.label,
        s.target.motion.name(),
        s.target.speed_mps,
        s.estimator.tracker.name(),
        s.sensing.ranging.name(),
        s.channel.fading.name(),
        p.j_max,
        s.track.burn_in,
    );
    let stem = format!("track-seed{seed}-trial{trial}");
    let size = (s.deployment.area_width_m, s.deployment.area_height_m);
    let picture = TrackPicture {
        title: &title,
        d: &d,
        epochs: &epochs,
        size,
        judge: (s.track.burn_in, s.track.loss_threshold_m),
    };
    let (svg_path, png_path) = write_picture(dir, &stem, SIZE, &picture)?;
    let csv_path = dir.join(format!("{stem}.csv"));
    write_atomic(&csv_path, epochs_csv(&epochs, s.track.burn_in, s.track.loss_threshold_m).as_bytes())?;
    let doc = json!({
        "seed": seed, "trial": trial, "point": point, "method": m, "scenario": s,
        "aps": d.aps, "start": d.target,
        "epochs": epochs.len(), "burn_in": s.track.burn_in,
        "rmse_m": rmse, "lost_epochs": lost,
        "csv": csv_path.file_name().map(|f| f.to_string_lossy().into_owned()),
        "isac_version": env!("CARGO_PKG_VERSION"),
    });
    let json_path = dir.join(format!("{stem}.json"));
    write_atomic(&json_path, serde_json::to_string_pretty(&doc)?.as_bytes())?;
    Ok(vec![svg_path, png_path, csv_path, json_path])
}
