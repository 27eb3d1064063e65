//! `isac localize`: the edge server on measured reports.
//!
//! Input (JSON):
//!
//! ```json
//! {
//!   "aps": [{"x": 0.0, "y": 0.0}, {"x": 100.0, "y": 0.0}, {"x": 0.0, "y": 100.0}],
//!   "reports": [{"ap": 0, "range_m": 50.0, "samples": 168},
//!               {"ap": 1, "rss_dbm": -121.3, "samples": 168}],
//!   "k": 3,
//!   "previous_estimate": {"x": 40.0, "y": 30.0},
//!   "scenario": {"radio": {"tx_power_dbm": 23.0}}
//! }
//! ```
//!
//! or CSV with the header `ap,x,y,range_m,rss_dbm,samples` (one row per AP; leave both
//! measurement columns empty for an AP that did not sense). A report gives either a range
//! (m, eq. 5) or an RSS P̂ (dBm, eq. 4), converted with the scenario's link budget.

use crate::experiment::scenario_from;
use crate::{Context, Result, bail, err};
use isac::bounds::{crlb_range_complex, invertible, range_fisher_information};
use isac::edge_server::ServerModel;
use isac::geometry::{Point, Sym2};
use isac::report::RangeReport;
use isac::scenario::Scenario;
use isac::selection::Candidates;
use isac::units::dbm_to_watts;
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::path::Path;

/// The input of `localize`: the APs, their reports and the options.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Input {
    /// s_n, the AP positions, m.
    pub aps: Vec<Point>,
    /// One report per sensing AP.
    pub reports: Vec<ReportIn>,
    /// K of the next subset (default: the scenario's).
    #[serde(default)]
    pub k: Option<usize>,
    /// The previous estimate, a start of the WLS, m.
    #[serde(default)]
    pub previous_estimate: Option<Point>,
    /// Overrides of the paper's scenario (link budget, estimator, …).
    #[serde(default)]
    pub scenario: toml::Table,
}

/// One AP's report: a range or an RSS, and the samples behind it.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportIn {
    /// Index of the AP in `aps`.
    pub ap: usize,
    /// d̂, m.
    pub range_m: Option<f64>,
    /// P̂, dBm (converted by eq. 5).
    pub rss_dbm: Option<f64>,
    /// M·R_n.
    pub samples: u64,
}

/// Everything the edge server can say about one set of reports.
#[derive(Debug, Serialize)]
pub struct Localization {
    /// q̂, m.
    pub estimate: Point,
    /// WLS cost at q̂ (relative weights).
    pub cost: f64,
    /// Gauss-Newton stop reason of the winning start.
    pub stop: String,
    /// Covariance J⁻¹ of the weighted Fisher information at q̂, m² (`None`: singular).
    pub covariance: Option<[[f64; 2]; 2]>,
    /// 1-σ ellipse: semi-axes (m) and the major axis' angle from x (degrees).
    pub ellipse: Option<Ellipse>,
    /// One row per report.
    pub residuals: Vec<Residual>,
    /// The WGDOP-optimal subset for the next iteration.
    pub next_subset: Vec<usize>,
    /// Its WGDOP, m.
    pub next_wgdop_m: f64,
    /// Things the user should know (e.g. an ambiguous geometry).
    pub warnings: Vec<String>,
}

/// A 1-σ error ellipse.
#[derive(Debug, Serialize)]
pub struct Ellipse {
    /// Semi-major axis, m.
    pub major_m: f64,
    /// Semi-minor axis, m.
    pub minor_m: f64,
    /// Angle of the major axis from the x axis, degrees.
    pub angle_deg: f64,
}

/// One AP's fit.
#[derive(Debug, Serialize)]
pub struct Residual {
    /// AP index.
    pub ap: usize,
    /// Measured range d̂, m.
    pub range_m: f64,
    /// ‖q̂ − s_n‖, m.
    pub fitted_m: f64,
    /// d̂ − ‖q̂ − s_n‖, m.
    pub residual_m: f64,
    /// √CRLB of the range at d̂ (complex-noise bound), m.
    pub sigma_m: f64,
}

fn parse_number(s: &str, line: usize, field: &str) -> Result<Option<f64>> {
    let s = s.trim();
    if s.is_empty() {
        return Ok(None);
    }
    let x: f64 = s.parse().map_err(|_| err!("line {line}, field `{field}`: `{s}` is not a number"))?;
    if !x.is_finite() {
        bail!("line {line}, field `{field}`: `{s}` is not finite");
    }
    Ok(Some(x))
}

fn parse_csv(text: &str) -> Result<Input> {
    let mut lines =
        text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let Some((_, header)) = lines.next() else { bail!("the CSV file is empty") };
    let columns: Vec<&str> = header.split(',').map(str::trim).collect();
    let expected = ["ap", "x", "y", "range_m", "rss_dbm", "samples"];
    if columns != expected {
        bail!("line 1: the header must be `{}`, found `{header}`", expected.join(","));
    }
    let mut aps = Vec::new();
    let mut reports = Vec::new();
    for (i, line) in lines {
        let n = i + 1;
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != expected.len() {
            bail!("line {n}: {} fields, expected {}", f.len(), expected.len());
        }
        let ap: usize = f[0]
            .trim()
            .parse()
            .map_err(|_| err!("line {n}, field `ap`: `{}` is not an index", f[0].trim()))?;
        if ap != aps.len() {
            bail!("line {n}, field `ap`: APs must be numbered 0, 1, 2, … in order; expected {}", aps.len());
        }
        let x = parse_number(f[1], n, "x")?.ok_or_else(|| err!("line {n}, field `x`: missing"))?;
        let y = parse_number(f[2], n, "y")?.ok_or_else(|| err!("line {n}, field `y`: missing"))?;
        aps.push(Point::new(x, y));
        let range_m = parse_number(f[3], n, "range_m")?;
        let rss_dbm = parse_number(f[4], n, "rss_dbm")?;
        if range_m.is_none() && rss_dbm.is_none() {
            continue;
        }
        let samples = f[5]
            .trim()
            .parse()
            .map_err(|_| err!("line {n}, field `samples`: `{}` is not a count", f[5].trim()))?;
        reports.push(ReportIn { ap, range_m, rss_dbm, samples });
    }
    Ok(Input { aps, reports, k: None, previous_estimate: None, scenario: toml::Table::new() })
}

fn parse(text: &str, csv: bool) -> Result<Input> {
    if csv {
        parse_csv(text)
    } else {
        serde_json::from_str(text).map_err(|e| err!("{}", crate::experiment::with_suggestion(&e.to_string())))
    }
}

/// Shortest range a report may give, m.
pub const MIN_RANGE_M: f64 = 1e-6;
/// Longest range a report may give, m.
pub const MAX_RANGE_M: f64 = 1e9;

/// Converts the reports to ranges and checks them against the APs.
fn reports(input: &Input, s: &Scenario) -> Result<Vec<RangeReport>> {
    let link = s.radio.link_budget();
    let mut out = Vec::with_capacity(input.reports.len());
    for (i, r) in input.reports.iter().enumerate() {
        let at = |field: &str| format!("reports[{i}].{field}");
        if r.ap >= input.aps.len() {
            bail!("{} = {}: there are only {} APs", at("ap"), r.ap, input.aps.len());
        }
        if out.iter().any(|o: &RangeReport| o.ap == r.ap) {
            bail!("{} = {}: this AP reported twice", at("ap"), r.ap);
        }
        if r.samples == 0 {
            bail!("{} = 0: must be >= 1", at("samples"));
        }
        let plausible = |d: f64| (MIN_RANGE_M..=MAX_RANGE_M).contains(&d);
        let range_m = match (r.range_m, r.rss_dbm) {
            (Some(d), None) if plausible(d) => d,
            (Some(d), None) => {
                bail!("{} = {d}: must lie in [{MIN_RANGE_M:e}, {MAX_RANGE_M:e}] m", at("range_m"))
            }
            (None, Some(p)) => {
                let d = link.range_from_power(dbm_to_watts(p));
                if !plausible(d) {
                    bail!(
                        "{} = {p}: gives a range of {d:e} m by eq. (5), outside [{MIN_RANGE_M:e}, {MAX_RANGE_M:e}] m",
                        at("rss_dbm")
                    );
                }
                d
            }
            (Some(_), Some(_)) => bail!("reports[{i}]: give `range_m` or `rss_dbm`, not both"),
            (None, None) => bail!("reports[{i}]: needs `range_m` or `rss_dbm`"),
        };
        out.push(RangeReport::rss(r.ap, range_m, r.samples));
    }
    Ok(out)
}

fn ellipse(cov: &Sym2) -> Ellipse {
    let (major, minor, angle) = cov.eigen();
    Ellipse { major_m: major.max(0.0).sqrt(), minor_m: minor.max(0.0).sqrt(), angle_deg: angle.to_degrees() }
}

/// Localizes the reports in the file `path` (CSV when it ends in `.csv`, JSON otherwise);
/// `k` overrides the file's subset size.
pub fn localize(path: &Path, k: Option<usize>) -> Result<Localization> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let csv = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    localize_text(&text, csv, k).with_context(|| format!("in {}", path.display()))
}

/// Localizes the reports in `text` (CSV or JSON).
pub fn localize_text(text: &str, csv: bool, k: Option<usize>) -> Result<Localization> {
    localize_input(&parse(text, csv)?, k)
}

/// Localizes the reports of `input`; `k` overrides its subset size.
pub fn localize_input(input: &Input, k: Option<usize>) -> Result<Localization> {
    let scenario = scenario_from(&input.scenario).context("in `scenario`")?;
    for (i, p) in input.aps.iter().enumerate() {
        if !(p.is_finite() && p.x.abs() <= MAX_RANGE_M && p.y.abs() <= MAX_RANGE_M) {
            bail!("aps[{i}] = ({}, {}): coordinates must be finite and within ±{MAX_RANGE_M:e} m", p.x, p.y);
        }
    }
    if let Some(p) = input.previous_estimate.filter(|p| !p.is_finite()) {
        bail!("previous_estimate = ({}, {}): coordinates must be finite", p.x, p.y);
    }
    let k = k.or(input.k).unwrap_or(scenario.selection.k);
    if k < 3 || k > input.aps.len() {
        bail!("invalid parameter `k` = {k}: must lie in 3..={} (the number of APs)", input.aps.len());
    }
    let reports = reports(input, &scenario)?;
    if reports.len() < 3 {
        bail!("{} report(s): at least 3 are needed for a position", reports.len());
    }
    let mut model = ServerModel::new(&scenario).context("in `scenario`")?;
    model.k = k;
    if !model.weights.is_paper() {
        bail!(
            "localize takes RSS reports with the paper's weights: `scenario` must keep sensing.ranging = \"rss\", \
             estimator.weights = \"paper\" and sensing.bias_correction = \"none\""
        );
    }
    let server = model.server(&input.aps, &[]);
    let est = server.localize(&reports, input.previous_estimate)?;
    let q = est.position();
    let link = scenario.radio.link_budget();
    let variances: Vec<f64> =
        reports.iter().map(|r| crlb_range_complex(&link, r.range_m, r.samples)).collect();
    let fim = range_fisher_information(q, reports.iter().zip(&variances).map(|(r, &v)| (input.aps[r.ap], v)));
    let cov = invertible(&fim).map(|det| fim.inverse_with_det(det));
    let residuals: Vec<Residual> = reports
        .iter()
        .zip(&variances)
        .map(|(r, var)| {
            let fitted = q.distance(input.aps[r.ap]);
            Residual {
                ap: r.ap,
                range_m: r.range_m,
                fitted_m: fitted,
                residual_m: r.range_m - fitted,
                sigma_m: var.sqrt(),
            }
        })
        .collect();
    let mut warnings = Vec::new();
    let reporting: Vec<usize> = (0..reports.len()).collect();
    let anchors: Vec<Point> = reports.iter().map(|r| input.aps[r.ap]).collect();
    if !isac::selection::spans_plane(&anchors, &reporting, scenario.selection.full_rank_rel_tol) {
        warnings.push(
            "the reporting APs are collinear: the position is ambiguous (its mirror image across their line fits as well)".into(),
        );
    }
    if cov.is_none() {
        warnings.push("the Fisher information is singular at the estimate: no covariance".into());
    }
    let candidates = Candidates::at(&input.aps, q);
    let selection = server.selector.select(&candidates, k, server.full_rank_tol)?;
    let samples = reports.iter().map(|r| r.samples).max().unwrap_or(1);
    let next_wgdop_m = candidates.wgdop_m(selection.wgdop_sq_rel, &link, samples);
    Ok(Localization {
        estimate: q,
        cost: est.best.cost,
        stop: format!(
            "{:?} after {} iterations (best of {} starts)",
            est.best.stop, est.best.iterations, est.starts
        ),
        covariance: cov.map(|c| [[c.xx, c.xy], [c.xy, c.yy]]),
        ellipse: cov.as_ref().map(ellipse),
        residuals,
        next_subset: selection.subset,
        next_wgdop_m,
        warnings,
    })
}

/// A length with four decimals, or in scientific notation below a millimetre.
fn length(x: f64) -> String {
    if x != 0.0 && x.abs() < 1e-3 { format!("{x:.3e}") } else { format!("{x:.4}") }
}

/// Human-readable text of a localization.
pub fn text(l: &Localization) -> String {
    let mut s = format!(
        "estimate: ({:.4}, {:.4}) m   [WLS cost {:.3e}; {}]\n",
        l.estimate.x, l.estimate.y, l.cost, l.stop
    );
    match (&l.covariance, &l.ellipse) {
        (Some(c), Some(e)) => {
            s += &format!(
                "covariance (inverse Fisher information at the estimate): [[{:.4e}, {:.4e}], [{:.4e}, {:.4e}]] m^2\n",
                c[0][0], c[0][1], c[1][0], c[1][1]
            );
            s += &format!(
                "1-sigma error ellipse: {} m x {} m, major axis at {:.1} deg from x\n",
                length(e.major_m),
                length(e.minor_m),
                e.angle_deg
            );
        }
        _ => s += "covariance: singular geometry (the directions to the APs are parallel)\n",
    }
    s += "   ap     range_m    fitted_m  residual_m     sigma_m  residual/sigma\n";
    for r in &l.residuals {
        s += &format!(
            "{:5} {:11.4} {:11.4} {:11.4} {:11.4} {:15.3}\n",
            r.ap,
            r.range_m,
            r.fitted_m,
            r.residual_m,
            r.sigma_m,
            r.residual_m / r.sigma_m
        );
    }
    s += &format!(
        "next subset (WGDOP-optimal at the estimate): {:?}, WGDOP {:.4} m\n",
        l.next_subset, l.next_wgdop_m
    );
    for w in &l.warnings {
        s += &format!("warning: {w}\n");
    }
    s
}

/// The localization as JSON.
pub fn to_json(l: &Localization) -> Result<String> {
    Ok(serde_json::to_string_pretty(&json!(l))?)
}
