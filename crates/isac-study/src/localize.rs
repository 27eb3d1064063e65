//! `isac localize`: the edge server on measured reports.
//!
//! Input (JSON):
//!
//! ```json
//! {
//!   "aps": [{"x": 0.0, "y": 0.0}, {"x": 100.0, "y": 0.0}, {"x": 0.0, "y": 100.0}],
//!   "reports": [{"ap": 0, "range_m": 50.0, "samples": 168, "variance_m2": 0.0004},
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
//!
//! A hall's floor plan (`"hall": {"machines": [[x_min, y_min, x_max, y_max, height], …]}`, or
//! `isac localize --hall-plan FILE`; docs/hall.md) lets the edge server set aside the reports of
//! APs it predicts blocked at the estimate and weigh the next subset by predicted visibility.

use crate::experiment::scenario_from;
pub use crate::region::{MAX_RANGE_M, Region, feasible_region};
use crate::{Context, Result, bail, err};
use isac::bounds::crlb_range_complex;
use isac::edge_server::ServerModel;
use isac::floor_plan::{FloorPlan, Machine};
use isac::geometry::{Area, Point, Sym2};
use isac::information::{invertible, range_fisher_information};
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
    /// The feasible region of the target, m (default: the area the scenario gives explicitly,
    /// else the APs' bounding box widened by its diagonal on every side: [`Region::around`]).
    #[serde(default)]
    pub region: Option<Region>,
    /// The false-alarm level of the goodness-of-fit test (default [`FIT_FALSE_ALARM`]).
    #[serde(default)]
    pub fit_false_alarm: Option<f64>,
    /// The hall's floor plan (docs/hall.md), when the edge server knows it.
    #[serde(default)]
    pub hall: Option<HallIn>,
}

/// A hall's floor plan at `isac localize` (docs/hall.md): the machines, in the plane's
/// coordinates, and the heights the line-of-sight test needs.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HallIn {
    /// The machines, each `[x_min, y_min, x_max, y_max, height]`, m; inside the feasible region.
    #[serde(default)]
    pub machines: Vec<[f64; 5]>,
    /// The hall's height, m: no machine above it.
    #[serde(default = "default_ceiling_m")]
    pub ceiling_m: f64,
    /// h_AP, the APs' antennas above the floor, m.
    #[serde(default = "default_antenna_height_m")]
    pub ap_height_m: f64,
    /// h_UT, the target's height above the floor, m.
    #[serde(default = "default_antenna_height_m")]
    pub target_height_m: f64,
    /// Set aside the reports of APs predicted blocked at the estimate, solving again while the
    /// estimate moves (`estimator.nlos = "map"`).
    #[serde(default = "yes")]
    pub exclude_blocked: bool,
    /// Weigh each candidate of the next subset by its predicted visibility from the estimate
    /// and its ellipse (`selection.los_aware = "map"`).
    #[serde(default = "yes")]
    pub map_selection: bool,
}

/// The hall's default height, m (a 10 m hall, TR 38.901's InF).
pub const DEFAULT_CEILING_M: f64 = 10.0;
/// The default height of the APs' antennas and the target, m (TR 38.901's h_UT).
pub const DEFAULT_ANTENNA_HEIGHT_M: f64 = 1.5;

fn default_ceiling_m() -> f64 {
    DEFAULT_CEILING_M
}
fn default_antenna_height_m() -> f64 {
    DEFAULT_ANTENNA_HEIGHT_M
}
fn yes() -> bool {
    true
}

impl HallIn {
    /// A hall of `machines` with the default heights, both map options on.
    pub fn of(machines: Vec<[f64; 5]>) -> HallIn {
        HallIn {
            machines,
            ceiling_m: DEFAULT_CEILING_M,
            ap_height_m: DEFAULT_ANTENNA_HEIGHT_M,
            target_height_m: DEFAULT_ANTENNA_HEIGHT_M,
            exclude_blocked: true,
            map_selection: true,
        }
    }

    /// The floor plan in the coordinates of `region` (the estimator's), checked: the heights,
    /// every machine inside the region and below the ceiling, every AP inside the region and
    /// outside the machines. Errors name the field (`hall.machines[3]`, `aps[2]`).
    fn plan(&self, region: &Region, source: &str, aps: &[Point]) -> Result<FloorPlan> {
        let max = isac::params::channel::MAX_HALL_HEIGHT_M;
        if !(self.ceiling_m.is_finite() && self.ceiling_m > 0.0 && self.ceiling_m <= max) {
            bail!("invalid parameter `hall.ceiling_m` = {}: must lie in (0, {max}] m", self.ceiling_m);
        }
        for (name, h) in
            [("hall.ap_height_m", self.ap_height_m), ("hall.target_height_m", self.target_height_m)]
        {
            if !(h.is_finite() && h > 0.0 && h <= self.ceiling_m) {
                bail!(
                    "invalid parameter `{name}` = {h}: must lie in (0, {}] m (above the floor, below the ceiling \
                     hall.ceiling_m)",
                    self.ceiling_m
                );
            }
        }
        let r = region;
        for (i, m) in self.machines.iter().enumerate() {
            let [x0, y0, x1, y1, h] = *m;
            let shown = format!("[{x0}, {y0}, {x1}, {y1}, {h}]");
            if !m.iter().all(|v| v.is_finite()) || x1 <= x0 || y1 <= y0 || h <= 0.0 {
                bail!(
                    "invalid parameter `hall.machines[{i}]` = {shown}: needs finite x_min < x_max, y_min < y_max \
                     and a positive height (m)"
                );
            }
            if x0 < r.x_min || y0 < r.y_min || x1 > r.x_max || y1 > r.y_max {
                bail!(
                    "invalid parameter `hall.machines[{i}]` = {shown}: outside the feasible region ({source}: \
                     [{}, {}] × [{}, {}] m; give `region` to hold the hall)",
                    r.x_min,
                    r.x_max,
                    r.y_min,
                    r.y_max
                );
            }
            if h > self.ceiling_m {
                bail!(
                    "invalid parameter `hall.machines[{i}]` = {shown}: above the ceiling (hall.ceiling_m = {} m)",
                    self.ceiling_m
                );
            }
        }
        let local: Vec<Machine> = self
            .machines
            .iter()
            .map(|m| {
                let (a, b) = (r.to_local(Point::new(m[0], m[1])), r.to_local(Point::new(m[2], m[3])));
                Machine::from_row([a.x, a.y, b.x, b.y, m[4]])
            })
            .collect();
        let area = Area { width: r.x_max - r.x_min, height: r.y_max - r.y_min };
        let plan = FloorPlan::new(area, self.ceiling_m, local, "hall.machines")?;
        for (i, &p) in aps.iter().enumerate() {
            if p.x < r.x_min || p.x > r.x_max || p.y < r.y_min || p.y > r.y_max {
                bail!(
                    "invalid parameter `aps[{i}]` = ({}, {}): outside the feasible region ({source}) that holds \
                     the hall's floor plan",
                    p.x,
                    p.y
                );
            }
            if plan.inside(r.to_local(p), self.ap_height_m) {
                bail!(
                    "invalid parameter `aps[{i}]` = ({}, {}): its antenna (hall.ap_height_m = {} m) is inside a \
                     machine of the floor plan",
                    p.x,
                    p.y,
                    self.ap_height_m
                );
            }
        }
        Ok(plan)
    }
}

/// The default false-alarm level of the χ² test of the residuals.
pub const FIT_FALSE_ALARM: f64 = 1e-3;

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
    /// The variance of the range, m², when the reporter knows it (its own channel model): it
    /// then replaces the paper's eCRLB in the weights, the covariance, the ellipse, the fit and
    /// the next subset's WGDOP.
    #[serde(default)]
    pub variance_m2: Option<f64>,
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
    /// The feasible region the estimate was confined to, m.
    pub region: Region,
    /// Where the region came from.
    pub region_source: String,
    /// The estimate lies on the region's boundary: the reports put the target outside it, or
    /// they are inconsistent; the estimate is not a stationary point of the fit.
    pub on_boundary: bool,
    /// The goodness of fit of the residuals against their variances.
    pub fit: Fit,
    /// The APs whose reports were set aside (the floor plan's exclusion, `estimator.nlos`,
    /// `estimator.los_ratio_min`): out of the estimate, its covariance and the fit.
    pub set_aside: Vec<usize>,
    /// Things the user should know (e.g. an ambiguous geometry).
    pub warnings: Vec<String>,
}

/// The χ² test of the normalised residuals: Σ (r_n/σ_n)² against χ² with N − 2 degrees of
/// freedom (two coordinates fitted).
#[derive(Debug, Serialize)]
pub struct Fit {
    /// Σ (r_n/σ_n)².
    pub chi2: f64,
    /// N − 2.
    pub dof: usize,
    /// P(χ²_dof ≥ chi2): small when the reports are inconsistent with their variances.
    pub p_value: f64,
    /// The false-alarm level the p-value is held to.
    pub false_alarm: f64,
    /// p_value ≥ false_alarm.
    pub consistent: bool,
    /// The AP of the largest |r/σ|.
    pub worst_ap: usize,
    /// Its r/σ.
    pub worst_normalised: f64,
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
#[derive(Debug, Clone, Serialize)]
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
    /// The report was set aside (not in the estimate, its covariance or the fit).
    pub set_aside: bool,
    /// The floor plan predicts the AP in line of sight of the estimate (`None`: no plan).
    pub visible: Option<bool>,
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
        reports.push(ReportIn { ap, range_m, rss_dbm, samples, variance_m2: None });
    }
    Ok(Input {
        aps,
        reports,
        k: None,
        previous_estimate: None,
        scenario: toml::Table::new(),
        region: None,
        fit_false_alarm: None,
        hall: None,
    })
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

/// Converts the reports to ranges and checks them against the APs and the region: a range
/// beyond twice the farthest point of the region from its AP belongs to no target in it.
fn reports(input: &Input, s: &Scenario, region: &Region, source: &str) -> Result<Vec<RangeReport>> {
    let link = s.radio.link_budget();
    let mut out = Vec::with_capacity(input.reports.len());
    for (i, r) in input.reports.iter().enumerate() {
        let at = |field: &str| format!("reports[{i}].{field}");
        if r.ap >= input.aps.len() {
            bail!(Kind::InvalidReport, "{} = {}: there are only {} APs", at("ap"), r.ap, input.aps.len());
        }
        if out.iter().any(|o: &RangeReport| o.ap == r.ap) {
            bail!(Kind::InvalidReport, "{} = {}: this AP reported twice", at("ap"), r.ap);
        }
        if r.samples == 0 {
            bail!(Kind::InvalidReport, "{} = 0: must be >= 1", at("samples"));
        }
        let plausible = |d: f64| (MIN_RANGE_M..=MAX_RANGE_M).contains(&d);
        let range_m = match (r.range_m, r.rss_dbm) {
            (Some(d), None) if plausible(d) => d,
            (Some(d), None) => {
                bail!(
                    Kind::InvalidReport,
                    "{} = {d}: must lie in [{MIN_RANGE_M:e}, {MAX_RANGE_M:e}] m",
                    at("range_m")
                )
            }
            (None, Some(p)) => {
                let d = link.range_from_power(dbm_to_watts(p));
                if !plausible(d) {
                    bail!(
                        Kind::InvalidReport,
                        "{} = {p}: gives a range of {d:e} m by eq. (5), outside [{MIN_RANGE_M:e}, {MAX_RANGE_M:e}] m",
                        at("rss_dbm")
                    );
                }
                d
            }
            (Some(_), Some(_)) => {
                bail!(Kind::InvalidReport, "reports[{i}]: give `range_m` or `rss_dbm`, not both")
            }
            (None, None) => bail!(Kind::InvalidReport, "reports[{i}]: needs `range_m` or `rss_dbm`"),
        };
        let reach = 2.0 * region.farthest_from(input.aps[r.ap]);
        if range_m > reach {
            let field = if r.range_m.is_some() { "range_m" } else { "rss_dbm" };
            bail!(
                Kind::InvalidReport,
                "{} gives a range of {range_m:e} m from AP {}: more than twice the {:.1} m to the farthest point of \
                 the region ({source}), so no target in it; a wrong report (give `region` if the target may lie \
                 farther out)",
                at(field),
                r.ap,
                reach / 2.0
            );
        }
        if let Some(v) = r.variance_m2
            && !(v.is_finite() && v > 0.0)
        {
            bail!(
                Kind::InvalidReport,
                "{} = {v}: the variance of a range must be a finite number > 0 (m²)",
                at("variance_m2")
            );
        }
        out.push(RangeReport { variance_m2: r.variance_m2, ..RangeReport::rss(r.ap, range_m, r.samples) });
    }
    Ok(out)
}

fn ellipse(cov: &Sym2) -> Ellipse {
    let (major, minor, angle) = cov.eigen();
    Ellipse { major_m: major.max(0.0).sqrt(), minor_m: minor.max(0.0).sqrt(), angle_deg: angle.to_degrees() }
}

/// Localizes the reports in the file `path` (CSV when it ends in `.csv`, JSON otherwise);
/// `k` overrides the file's subset size; `hall_plan`, a floor-plan file (the CSV rows of
/// `channel.hall_plan`, docs/hall.md), gives the hall's machines (`hall.machines`).
pub fn localize(path: &Path, k: Option<usize>, hall_plan: Option<&Path>) -> Result<Localization> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let csv = path.extension().is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    let mut input = parse(&text, csv).with_context(|| format!("in {}", path.display()))?;
    if let Some(file) = hall_plan {
        let plan = std::fs::read_to_string(file).map_err(|e| {
            err!("invalid parameter `--hall-plan` = {}: cannot read the file: {e}", file.display())
        })?;
        let machines = crate::hall_plan::parse_plan(&plan, &file.display().to_string())
            .map_err(|e| err!("{}", e.to_string().replace("`channel.hall_plan`", "`--hall-plan`")))?;
        match &mut input.hall {
            Some(h) if !h.machines.is_empty() => bail!(
                "invalid parameter `--hall-plan` = {}: {} already gives `hall.machines`: give the machines in one place",
                file.display(),
                path.display()
            ),
            Some(h) => h.machines = machines,
            None => input.hall = Some(HallIn::of(machines)),
        }
    }
    localize_input(&input, k).with_context(|| format!("in {}", path.display()))
}

/// Localizes the reports in `text` (CSV or JSON).
pub fn localize_text(text: &str, csv: bool, k: Option<usize>) -> Result<Localization> {
    localize_input(&parse(text, csv)?, k)
}

/// Localizes the reports of `input`; `k` overrides its subset size.
pub fn localize_input(input: &Input, k: Option<usize>) -> Result<Localization> {
    let given = Given::of(input, k)?;
    let (scenario, region, reports) = (&given.scenario, &given.region, &given.reports);
    // the estimator works on [0, w] × [0, h]: the APs, the previous estimate and the estimate
    // are taken into the region's coordinates (ranges do not change)
    let mut model = ServerModel::new(&region.local_scenario(scenario)).context("in `scenario`")?;
    model.k = given.k;
    if !model.weights.is_paper() {
        bail!(
            "localize takes RSS reports with the paper's weights: `scenario` must keep sensing.ranging = \"rss\", \
             estimator.weights = \"paper\" and sensing.bias_correction = \"none\""
        );
    }
    let local_aps: Vec<Point> = input.aps.iter().map(|&p| region.to_local(p)).collect();
    let mut server = model.server(&local_aps, &[]);
    if let (Some(plan), Some(hall)) = (&given.plan, &input.hall) {
        server.map_use.exclusion = hall.exclude_blocked;
        server.map_use.selection = hall.map_selection;
        server.map_use.heights_m = (hall.ap_height_m, hall.target_height_m);
        server = server.with_floor_plan(plan);
    }
    // P2, then the handling of blocked links asked for (the plan's exclusion, estimator.nlos)
    let (est, set_aside) = server.fuse(reports, input.previous_estimate.map(|p| region.to_local(p)))?;
    let q = region.from_local(est.position());
    let on_boundary = region.on_boundary(q);
    let link = scenario.radio.link_budget();
    // the variances behind the weights: the reporter's when given, else the paper's eCRLB
    let model_variances: Vec<f64> =
        reports.iter().map(|r| crlb_range_complex(&link, r.range_m, r.samples)).collect();
    let variances: Vec<f64> =
        reports.iter().zip(&model_variances).map(|(r, &m)| r.variance_m2.unwrap_or(m)).collect();
    // the reports set aside are out of the covariance and the fit (Huber's and Tukey's, beyond
    // c, are only down-weighted: all count when fewer than a fix would remain)
    let out = |r: &RangeReport| set_aside.contains(&r.ap);
    let all_in = reports.iter().filter(|r| !out(r)).count() < 3;
    let kept = |r: &RangeReport| all_in || !out(r);
    let fim = range_fisher_information(
        q,
        reports.iter().zip(&variances).filter(|(r, _)| kept(r)).map(|(r, &v)| (input.aps[r.ap], v)),
    );
    let cov = invertible(&fim).map(|det| fim.inverse_with_det(det));
    let map = server.map;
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
                set_aside: out(r),
                visible: map.map(|m| m.visible(local_aps[r.ap], est.position())),
            }
        })
        .collect();
    let fitted: Vec<Residual> = residuals.iter().filter(|r| all_in || !r.set_aside).cloned().collect();
    let fit = Fit::of(&fitted, given.false_alarm);
    let mut warnings = given.warnings(input, &fit, cov.is_some(), on_boundary);
    if let (Some(plan), Some(hall)) = (&given.plan, &input.hall) {
        if plan.inside(est.position(), hall.target_height_m) {
            warnings.push(format!(
                "the estimate ({:.2}, {:.2}) m lies inside a machine of the floor plan: the reports put the target \
                 where it cannot be, or the plan is wrong",
                q.x, q.y
            ));
        }
        let blocked_kept: Vec<usize> =
            residuals.iter().filter(|r| !r.set_aside && r.visible == Some(false)).map(|r| r.ap).collect();
        if !blocked_kept.is_empty() {
            warnings.push(format!(
                "the floor plan predicts AP(s) {blocked_kept:?} blocked at the estimate, yet their reports are fused{}",
                if hall.exclude_blocked {
                    " (setting them aside would leave less than a fix)"
                } else {
                    " (hall.exclude_blocked = false)"
                }
            ));
        }
    }
    let mut candidates = Candidates::at(&input.aps, q);
    // the next subset: with the map, each candidate weighed by its predicted visibility from the
    // estimate and its ellipse; the APs set aside carry no information
    if let Some(map) = map.filter(|_| server.map_use.selection) {
        map.weigh(&mut candidates, &local_aps, est.position(), cov);
    }
    for &ap in &set_aside {
        candidates.w[ap] = 0.0;
    }
    let selection = server.selector.select(&candidates, given.k, server.full_rank_tol)?;
    let samples = reports.iter().map(|r| r.samples).max().unwrap_or(1);
    // with the reporters' own variances, the model's WGDOP of the next subset is scaled by
    // their mean ratio to the model's (the only calibration of the model the reports give)
    let scale =
        model_variances.iter().zip(&variances).map(|(m, v)| v / m).sum::<f64>() / reports.len() as f64;
    let next_wgdop_m = candidates.wgdop_m(selection.wgdop_sq_rel, &link, samples) * scale.sqrt();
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
        region: given.region,
        region_source: given.source,
        on_boundary,
        fit,
        set_aside,
        warnings,
    })
}

/// What `isac localize` is given, checked: the scenario, K, the feasible region, the fit's
/// false-alarm level and the reports as ranges.
struct Given {
    scenario: Scenario,
    k: usize,
    region: Region,
    /// Where the region came from.
    source: String,
    false_alarm: f64,
    reports: Vec<RangeReport>,
    /// The hall's floor plan in the region's coordinates (`hall`).
    plan: Option<FloorPlan>,
}

impl Given {
    /// The checked input of `input`, `k` overriding its subset size.
    fn of(input: &Input, k: Option<usize>) -> Result<Given> {
        // dotted keys (`{"channel.antennas": 4}`) mean what they mean in TOML
        let overrides =
            crate::experiment::expand_dotted_keys(input.scenario.clone()).context("in `scenario`")?;
        let scenario = scenario_from(&overrides).context("in `scenario`")?;
        for (i, p) in input.aps.iter().enumerate() {
            if !(p.is_finite() && p.x.abs() <= MAX_RANGE_M && p.y.abs() <= MAX_RANGE_M) {
                bail!(
                    "aps[{i}] = ({}, {}): coordinates must be finite and within ±{MAX_RANGE_M:e} m",
                    p.x,
                    p.y
                );
            }
        }
        if let Some(p) = input.previous_estimate.filter(|p| !p.is_finite()) {
            bail!("previous_estimate = ({}, {}): coordinates must be finite", p.x, p.y);
        }
        let k = k.or(input.k).unwrap_or(scenario.selection.k);
        if k < 3 || k > input.aps.len() {
            bail!("invalid parameter `k` = {k}: must lie in 3..={} (the number of APs)", input.aps.len());
        }
        let (region, source) = feasible_region(input.region, &overrides, &scenario, &input.aps)?;
        let false_alarm = input.fit_false_alarm.unwrap_or(FIT_FALSE_ALARM);
        if !(false_alarm > 0.0 && false_alarm < 1.0) {
            bail!("invalid parameter `fit_false_alarm` = {false_alarm}: must lie strictly between 0 and 1");
        }
        let plan = input.hall.as_ref().map(|h| h.plan(&region, &source, &input.aps)).transpose()?;
        let reports = reports(input, &scenario, &region, &source)?;
        if reports.len() < 3 {
            bail!(Kind::InvalidReport, "{} report(s): at least 3 are needed for a position", reports.len());
        }
        Ok(Given { scenario, k, region, source, false_alarm, reports, plan })
    }

    /// What the user should know about the localization: a collinear geometry, a singular
    /// information, an estimate on the region's boundary, reports inconsistent with their
    /// variances.
    fn warnings(&self, input: &Input, fit: &Fit, regular: bool, on_boundary: bool) -> Vec<String> {
        let mut warnings = Vec::new();
        let reporting: Vec<usize> = (0..self.reports.len()).collect();
        let anchors: Vec<Point> = self.reports.iter().map(|r| input.aps[r.ap]).collect();
        if !isac::selection::spans_plane(&anchors, &reporting, self.scenario.selection.full_rank_rel_tol) {
            warnings.push(
                "the reporting APs are collinear: the position is ambiguous (its mirror image across their line fits as well)".into(),
            );
        }
        if !regular {
            warnings.push("the Fisher information is singular at the estimate: no covariance".into());
        }
        if on_boundary {
            let (r, source) = (&self.region, &self.source);
            warnings.push(format!(
                "the estimate lies on the boundary of the feasible region ({source}: [{:.1}, {:.1}] × [{:.1}, {:.1}] m): \
                 the reports put the target outside it, or they are inconsistent; it is not a fit of the reports \
                 (widen `region` if the target may lie outside)",
                r.x_min, r.x_max, r.y_min, r.y_max
            ));
        }
        if !fit.consistent {
            warnings.push(format!(
                "the reports are inconsistent with their variances: χ² = {:.4e} on {} degree(s) of freedom, \
                 p = {:.3e} below the false-alarm level {}; the worst is AP {} (residual {:+.3e} σ)",
                fit.chi2, fit.dof, fit.p_value, fit.false_alarm, fit.worst_ap, fit.worst_normalised
            ));
        }
        warnings
    }
}

impl Fit {
    /// The goodness of fit of `residuals`: Σ (r/σ)² against χ² with N − 2 degrees of freedom,
    /// held to `false_alarm`.
    fn of(residuals: &[Residual], false_alarm: f64) -> Fit {
        let chi2: f64 = residuals.iter().map(|r| (r.residual_m / r.sigma_m).powi(2)).sum();
        let dof = residuals.len() - 2;
        let p_value = isac::special::chi2_survival(chi2, dof);
        let worst = residuals
            .iter()
            .max_by(|a, b| (a.residual_m / a.sigma_m).abs().total_cmp(&(b.residual_m / b.sigma_m).abs()))
            .map_or((0, 0.0), |r| (r.ap, r.residual_m / r.sigma_m));
        Fit {
            chi2,
            dof,
            p_value,
            false_alarm,
            consistent: p_value >= false_alarm,
            worst_ap: worst.0,
            worst_normalised: worst.1,
        }
    }
}

/// A length with four decimals, or in scientific notation below a millimetre.
fn length(x: f64) -> String {
    if x != 0.0 && x.abs() < 1e-3 { format!("{x:.3e}") } else { format!("{x:.4}") }
}

/// Human-readable text of a localization.
pub fn text(l: &Localization) -> String {
    let flags = match (l.on_boundary, l.fit.consistent) {
        (false, true) => String::new(),
        (true, true) => "; ON THE REGION'S BOUNDARY".into(),
        (false, false) => "; REPORTS INCONSISTENT".into(),
        (true, false) => "; ON THE REGION'S BOUNDARY, REPORTS INCONSISTENT".into(),
    };
    let mut s = format!(
        "estimate: ({:.4}, {:.4}) m   [WLS cost {:.3e}; {}{flags}]\n",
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
    let plan = l.residuals.iter().any(|r| r.visible.is_some());
    s += "   ap     range_m    fitted_m  residual_m     sigma_m  residual/sigma";
    s += if plan { "  los (plan)\n" } else { "\n" };
    for r in &l.residuals {
        s += &format!(
            "{:5} {:11.4} {:11.4} {:11.4} {:11.4} {:15.3}",
            r.ap,
            r.range_m,
            r.fitted_m,
            r.residual_m,
            r.sigma_m,
            r.residual_m / r.sigma_m
        );
        if let Some(v) = r.visible {
            s += if v { "  yes" } else { "  no " };
        }
        s += if r.set_aside { "  set aside\n" } else { "\n" };
    }
    s += &format!(
        "fit: chi2 = {:.4e} on {} degree(s) of freedom, p = {:.3e} ({} at the false-alarm level {})\n",
        l.fit.chi2,
        l.fit.dof,
        l.fit.p_value,
        if l.fit.consistent { "consistent" } else { "inconsistent" },
        l.fit.false_alarm
    );
    if !l.set_aside.is_empty() {
        s += &format!("set aside (out of the estimate and the fit): APs {:?}\n", l.set_aside);
    }
    s += &format!(
        "region: [{:.1}, {:.1}] x [{:.1}, {:.1}] m ({})\n",
        l.region.x_min, l.region.x_max, l.region.y_min, l.region.y_max, l.region_source
    );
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
