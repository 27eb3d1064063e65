//! The edge server as a component (`isac.EdgeServer`, `isac.Session`), the simulated world
//! (`isac.World`) and what crosses between them (`isac.Report`, `isac.Plan`).
//!
//! A session seeded with a world's (seed, trial, stream) draws what the Monte Carlo engine
//! draws in that trial: the world's and the edge server's random streams are the engine's, so
//! a session driven by `World.sense` is the trial of `isac trace`, report for report.

use crate::{convert, errors};
use isac::deployment::Deployment;
use isac::edge_server::{EdgeServer, Method, ServerModel, Session};
use isac::geometry::Point;
use isac::montecarlo::seeding::{Purpose, TrialRng, trial_rng};
use isac::montecarlo::{PointSpec, trial_deployment};
use isac::params::channel::LinkBudget;
use isac::report::{
    AoaReport, DopplerReport, EchoFeatures, RangeReport, RangeSource, SensingPlan, ToaReport,
};
use isac::scenario::Scenario;
use isac::selection::Candidates;
use isac::sensing::{Sensor, SimulatedWorld};
use isac::tracking::motion::{Motion, Trajectory};
use isac::tracking::session::{EpochEstimate, TrackSession};
use isac::tracking::tracker::TrackerModel;
use isac::units::dbm_to_watts;
use isac_study::localize::Region;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use self_cell::self_cell;

/// Scenario overrides from Python: `None`, TOML text or a dict (as JSON; numpy values become
/// numbers, dotted keys nested tables, as in TOML).
pub fn overrides(py: Python<'_>, scenario: Option<&Bound<'_, PyAny>>) -> PyResult<toml::Table> {
    let Some(obj) = scenario.filter(|o| !o.is_none()) else { return Ok(toml::Table::new()) };
    let parsed = if let Ok(text) = obj.extract::<String>() {
        toml::from_str::<toml::Table>(&text).map_err(|e| isac_study::err!("the scenario is not TOML: {e}"))
    } else if obj.is_instance_of::<PyDict>() {
        let json = json_of(py, obj)?;
        serde_json::from_str::<toml::Table>(&json)
            .map_err(|e| isac_study::err!("the scenario dict is not a table of parameters: {e}"))
            .and_then(isac_study::experiment::expand_dotted_keys)
    } else {
        Err(isac_study::err!("the scenario must be None, TOML text or a dict"))
    };
    parsed.map_err(|e| errors::bad_input(py, &e.context("in `scenario`")))
}

/// `json.dumps(obj)` with numpy values as plain numbers ([`convert::_plain`]); a value JSON
/// cannot hold is bad input.
pub fn json_of(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<String> {
    let kw = PyDict::new(py);
    kw.set_item("default", pyo3::wrap_pyfunction!(convert::_plain, py)?)?;
    kw.set_item("allow_nan", false)?;
    let dumped = PyModule::import(py, "json")?.getattr("dumps")?.call((obj,), Some(&kw));
    match dumped {
        Ok(text) => text.extract(),
        Err(e) => {
            Err(errors::bad_input(py, &isac_study::err!("the dict cannot be parameters: {}", e.value(py))))
        }
    }
}

/// The scenario of overrides (the paper's defaults for the rest), validated.
pub fn scenario(py: Python<'_>, table: &toml::Table) -> PyResult<Scenario> {
    isac_study::experiment::scenario_from(table)
        .map_err(|e| errors::bad_input(py, &e.context("in `scenario`")))
}

/// Points from an (N, 2) array-like, m (`what` names the parameter).
fn points(py: Python<'_>, obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<Point>> {
    convert::points(obj, what).map_err(|b| b.param(py))
}

/// One point (x, y), m: any length-2 array-like.
fn point(py: Python<'_>, obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Point> {
    convert::point(obj, what).map_err(|b| b.param(py))
}

/// A count argument (`None`: absent).
fn count_arg<T>(
    py: Python<'_>,
    obj: Option<&Bound<'_, PyAny>>,
    what: &str,
    f: impl Fn(&Bound<'_, PyAny>, &str) -> Result<T, convert::Bad>,
) -> PyResult<Option<T>> {
    obj.filter(|o| !o.is_none()).map(|o| f(o, what).map_err(|b| b.param(py))).transpose()
}

/// (seed, trial, stream) of a trial's random streams, from Python (defaults 1, 0, 0).
fn trial_key(
    py: Python<'_>,
    seed: Option<&Bound<'_, PyAny>>,
    trial: Option<&Bound<'_, PyAny>>,
    stream: Option<&Bound<'_, PyAny>>,
) -> PyResult<(u64, u64, u64)> {
    let key = |o, name, default| {
        Ok::<u64, PyErr>(count_arg(py, o, name, |v, n| convert::count(v, n, u64::MAX))?.unwrap_or(default))
    };
    Ok((key(seed, "seed", 1)?, key(trial, "trial", 0)?, key(stream, "stream", 0)?))
}

/// One subnetwork's measurement, as the edge server receives it: the RSS range of eq. (5) and,
/// from ToA or hybrid ranging, the ToA range of the same pilots.
#[pyclass(module = "isac._isac", name = "Report", frozen, eq, from_py_object)]
#[derive(Clone, PartialEq)]
pub struct Report {
    /// Index of the subnetwork (AP).
    #[pyo3(get)]
    pub ap: usize,
    /// d̂, the RSS range, m.
    #[pyo3(get)]
    pub range_m: f64,
    /// M·R_n, the samples behind it.
    #[pyo3(get)]
    pub samples: u64,
    /// The RSS estimate was noise-dominated and floored.
    #[pyo3(get)]
    pub floored: bool,
    /// The ToA range c·τ̂/2, m (ToA and hybrid ranging).
    #[pyo3(get)]
    pub toa_range_m: Option<f64>,
    /// The RMS bandwidth of the pilots of the ToA range, Hz.
    #[pyo3(get)]
    pub rms_bandwidth_hz: Option<f64>,
    /// θ̂, the bearing of the target from the AP, rad (angles measured: `"rss_aoa"`, `"toa_aoa"`).
    #[pyo3(get)]
    pub bearing_rad: Option<f64>,
    /// The mirror candidate of a linear array, rad.
    #[pyo3(get)]
    pub mirror_rad: Option<f64>,
    /// G(φ̂), the array's angular information at the measured direction, rad⁻².
    #[pyo3(get)]
    pub angular_information: Option<f64>,
    /// The estimate lies near a linear array's endfire: the bearings turned by π are candidates too.
    #[pyo3(get)]
    pub endfire_alias: bool,
    /// The variance of the range, m², when the reporter knows it: it replaces the edge server's
    /// model in the weights, the covariance and the fit.
    #[pyo3(get)]
    pub variance_m2: Option<f64>,
    /// The first path's share of the echo's energy, in [0, 1] (`sensing.echo_features`).
    #[pyo3(get)]
    pub first_path_ratio: Option<f64>,
    /// The RMS delay spread of the echo's delay profile after its first path, s
    /// (`sensing.echo_features`).
    #[pyo3(get)]
    pub delay_spread_s: Option<f64>,
    /// ṙ̂, the range rate from the echo's Doppler shift, m/s (`sensing.doppler`).
    #[pyo3(get)]
    pub range_rate_mps: Option<f64>,
    /// Its variance, m²/s².
    #[pyo3(get)]
    pub range_rate_var_m2s2: Option<f64>,
}

#[pymethods]
impl Report {
    #[new]
    #[pyo3(signature = (
        ap, range_m, samples=None, *, floored=false, toa_range_m=None, rms_bandwidth_hz=None,
        bearing_rad=None, mirror_rad=None, angular_information=None, endfire_alias=false, variance_m2=None,
        first_path_ratio=None, delay_spread_s=None, range_rate_mps=None, range_rate_var_m2s2=None
    ))]
    #[allow(clippy::too_many_arguments)] // the keyword arguments of one Python constructor
    fn new(
        py: Python<'_>,
        ap: &Bound<'_, PyAny>,
        range_m: &Bound<'_, PyAny>,
        samples: Option<&Bound<'_, PyAny>>,
        floored: bool,
        toa_range_m: Option<&Bound<'_, PyAny>>,
        rms_bandwidth_hz: Option<&Bound<'_, PyAny>>,
        bearing_rad: Option<&Bound<'_, PyAny>>,
        mirror_rad: Option<&Bound<'_, PyAny>>,
        angular_information: Option<&Bound<'_, PyAny>>,
        endfire_alias: bool,
        variance_m2: Option<&Bound<'_, PyAny>>,
        first_path_ratio: Option<&Bound<'_, PyAny>>,
        delay_spread_s: Option<&Bound<'_, PyAny>>,
        range_rate_mps: Option<&Bound<'_, PyAny>>,
        range_rate_var_m2s2: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let real = |o: Option<&Bound<'_, PyAny>>, name: &str| -> PyResult<Option<f64>> {
            o.filter(|o| !o.is_none()).map(|o| convert::real(o, name).map_err(|b| b.report(py))).transpose()
        };
        let samples = match samples.filter(|o| !o.is_none()) {
            Some(o) => convert::count(o, "samples", u64::MAX).map_err(|b| b.report(py))?,
            None => DEFAULT_SAMPLES,
        };
        Report {
            ap: convert::count_usize(ap, "ap").map_err(|b| b.report(py))?,
            range_m: convert::real(range_m, "range_m").map_err(|b| b.report(py))?,
            samples,
            floored,
            toa_range_m: real(toa_range_m, "toa_range_m")?,
            rms_bandwidth_hz: real(rms_bandwidth_hz, "rms_bandwidth_hz")?,
            bearing_rad: real(bearing_rad, "bearing_rad")?,
            mirror_rad: real(mirror_rad, "mirror_rad")?,
            angular_information: real(angular_information, "angular_information")?,
            endfire_alias,
            variance_m2: real(variance_m2, "variance_m2")?,
            first_path_ratio: real(first_path_ratio, "first_path_ratio")?,
            delay_spread_s: real(delay_spread_s, "delay_spread_s")?,
            range_rate_mps: real(range_rate_mps, "range_rate_mps")?,
            range_rate_var_m2s2: real(range_rate_var_m2s2, "range_rate_var_m2s2")?,
        }
        .with_features_checked(py, "")
    }

    fn __repr__(&self) -> String {
        let toa = match (self.toa_range_m, self.rms_bandwidth_hz) {
            (Some(r), Some(b)) => format!(", toa_range_m={r}, rms_bandwidth_hz={b}"),
            _ => String::new(),
        };
        let aoa = match (self.bearing_rad, self.angular_information) {
            (Some(b), Some(g)) => {
                let mirror = self.mirror_rad.map_or(String::new(), |m| format!(", mirror_rad={m}"));
                format!(", bearing_rad={b}{mirror}, angular_information={g}")
            }
            _ => String::new(),
        };
        let var = self.variance_m2.map_or(String::new(), |v| format!(", variance_m2={v}"));
        let features = match (self.first_path_ratio, self.delay_spread_s) {
            (Some(r), Some(ds)) => format!(", first_path_ratio={r}, delay_spread_s={ds}"),
            _ => String::new(),
        };
        let rate = match (self.range_rate_mps, self.range_rate_var_m2s2) {
            (Some(r), Some(v)) => format!(", range_rate_mps={r}, range_rate_var_m2s2={v}"),
            _ => String::new(),
        };
        format!(
            "Report(ap={}, range_m={}, samples={}{toa}{aoa}{var}{features}{rate})",
            self.ap, self.range_m, self.samples
        )
    }

    /// Pickle and copy: the constructor's arguments.
    fn __getnewargs_ex__<'py>(&self, py: Python<'py>) -> PyResult<((usize, f64, u64), Bound<'py, PyDict>)> {
        let kw = PyDict::new(py);
        kw.set_item("floored", self.floored)?;
        kw.set_item("toa_range_m", self.toa_range_m)?;
        kw.set_item("rms_bandwidth_hz", self.rms_bandwidth_hz)?;
        kw.set_item("bearing_rad", self.bearing_rad)?;
        kw.set_item("mirror_rad", self.mirror_rad)?;
        kw.set_item("angular_information", self.angular_information)?;
        kw.set_item("endfire_alias", self.endfire_alias)?;
        kw.set_item("variance_m2", self.variance_m2)?;
        kw.set_item("first_path_ratio", self.first_path_ratio)?;
        kw.set_item("delay_spread_s", self.delay_spread_s)?;
        kw.set_item("range_rate_mps", self.range_rate_mps)?;
        kw.set_item("range_rate_var_m2s2", self.range_rate_var_m2s2)?;
        Ok(((self.ap, self.range_m, self.samples), kw))
    }
}

impl Report {
    /// The echo features come as a pair (`first_path_ratio` and `delay_spread_s`): one alone
    /// is an error naming the other (`at` prefixes the names, e.g. `reports[2].`).
    fn with_features_checked(self, py: Python<'_>, at: &str) -> PyResult<Self> {
        let missing =
            match (self.first_path_ratio, self.delay_spread_s, self.range_rate_mps, self.range_rate_var_m2s2)
            {
                (Some(_), None, _, _) => "delay_spread_s",
                (None, Some(_), _, _) => "first_path_ratio",
                (_, _, Some(_), None) => "range_rate_var_m2s2",
                (_, _, None, Some(_)) => "range_rate_mps",
                _ => return Ok(self),
            };
        Err(errors::from_library(
            py,
            &isac::Error::InvalidReport(format!(
                "`{at}{missing}` is missing: the echo features come as a pair (first_path_ratio and delay_spread_s), \
                 and so does a range rate (range_rate_mps and range_rate_var_m2s2)"
            )),
        ))
    }

    fn from_lib(r: &RangeReport) -> Self {
        Report {
            ap: r.ap,
            range_m: r.range_m,
            samples: r.samples,
            floored: r.floored,
            toa_range_m: r.toa.map(|t| t.range_m),
            rms_bandwidth_hz: r.toa.map(|t| t.rms_bandwidth_hz),
            bearing_rad: r.aoa.map(|a| a.bearing_rad),
            mirror_rad: r.aoa.and_then(|a| a.mirror_rad),
            angular_information: r.aoa.map(|a| a.angular_information),
            endfire_alias: r.aoa.is_some_and(|a| a.endfire_alias),
            variance_m2: r.variance_m2,
            first_path_ratio: r.features.map(|f| f.first_path_ratio),
            delay_spread_s: r.features.map(|f| f.delay_spread_s),
            range_rate_mps: r.doppler.map(|d| d.range_rate_mps),
            range_rate_var_m2s2: r.doppler.map(|d| d.variance_m2s2),
        }
    }

    fn to_lib(&self) -> RangeReport {
        let toa = match (self.toa_range_m, self.rms_bandwidth_hz) {
            (Some(range_m), Some(rms_bandwidth_hz)) => Some(ToaReport { range_m, rms_bandwidth_hz }),
            _ => None,
        };
        let aoa = match (self.bearing_rad, self.angular_information) {
            (Some(bearing_rad), Some(angular_information)) => Some(AoaReport {
                bearing_rad,
                mirror_rad: self.mirror_rad,
                angular_information,
                endfire_alias: self.endfire_alias,
            }),
            _ => None,
        };
        RangeReport {
            ap: self.ap,
            range_m: self.range_m,
            samples: self.samples,
            floored: self.floored,
            toa,
            aoa,
            variance_m2: self.variance_m2,
            features: match (self.first_path_ratio, self.delay_spread_s) {
                (Some(first_path_ratio), Some(delay_spread_s)) => {
                    Some(EchoFeatures { first_path_ratio, delay_spread_s })
                }
                _ => None,
            },
            doppler: match (self.range_rate_mps, self.range_rate_var_m2s2) {
                (Some(range_rate_mps), Some(variance_m2s2)) => {
                    Some(DopplerReport { range_rate_mps, variance_m2s2 })
                }
                _ => None,
            },
        }
    }
}

/// One item of a `reports` argument: an `isac.Report`, or a dict of report fields.
enum ReportArg<'py> {
    Report(Report),
    Dict(ReportDict<'py>),
}

/// A report given as a dict: item `i` of its argument.
struct ReportDict<'py> {
    i: usize,
    d: Bound<'py, PyDict>,
}

impl<'py> ReportDict<'py> {
    /// The value of `key`, if present and not `None`.
    fn item(&self, key: &str) -> PyResult<Option<Bound<'py, PyAny>>> {
        Ok(self.d.get_item(key)?.filter(|v| !v.is_none()))
    }

    /// `reports[i].key`, for messages.
    fn name(&self, key: &str) -> String {
        format!("reports[{}].{key}", self.i)
    }

    /// A count field.
    fn count(&self, key: &str, max: u64) -> PyResult<Option<u64>> {
        let py = self.d.py();
        self.item(key)?
            .map(|v| convert::count(&v, &self.name(key), max).map_err(|b| b.report(py)))
            .transpose()
    }

    /// A real field.
    fn real(&self, key: &str) -> PyResult<Option<f64>> {
        let py = self.d.py();
        self.item(key)?.map(|v| convert::real(&v, &self.name(key)).map_err(|b| b.report(py))).transpose()
    }

    /// A flag field.
    fn flag(&self, key: &str) -> PyResult<Option<bool>> {
        let py = self.d.py();
        self.item(key)?.map(|v| convert::flag(&v, &self.name(key)).map_err(|b| b.report(py))).transpose()
    }

    /// The AP of the report, which must be present.
    fn ap(&self) -> PyResult<usize> {
        self.count("ap", usize::MAX as u64)?.map(|v| v as usize).ok_or_else(|| self.missing("ap"))
    }

    fn missing(&self, key: &str) -> PyErr {
        errors::from_library(
            self.d.py(),
            &isac::Error::InvalidReport(format!("reports[{}]: needs `{key}`", self.i)),
        )
    }
}

/// The samples of a report that does not say (one RB of the paper's pilots: M·R_n = 168).
const DEFAULT_SAMPLES: u64 = 168;

/// The items of a `reports` argument (`Report`s, or dicts with only `allowed` keys: a
/// misspelt key is an error, not a silent default).
fn report_args<'py>(
    py: Python<'py>,
    obj: &Bound<'py, PyAny>,
    allowed: &[&str],
) -> PyResult<Vec<ReportArg<'py>>> {
    let mut out = Vec::new();
    for (i, item) in obj.try_iter()?.enumerate() {
        let item = item?;
        if let Ok(r) = item.extract::<Report>() {
            out.push(ReportArg::Report(r));
            continue;
        }
        let Ok(d) = item.cast_into::<PyDict>() else {
            return Err(errors::from_library(
                py,
                &isac::Error::InvalidReport(format!("reports[{i}]: give an isac.Report or a dict")),
            ));
        };
        for key in d.keys() {
            let key: String = key.extract()?;
            if !allowed.contains(&key.as_str()) {
                return Err(errors::bad_input(
                    py,
                    &isac::Error::InvalidReport(format!(
                        "reports[{i}]: unknown key `{key}` (the keys: {})",
                        allowed.join(", ")
                    ))
                    .into(),
                ));
            }
        }
        out.push(ReportArg::Dict(ReportDict { i, d }));
    }
    Ok(out)
}

/// Reports for a session: `Report`s or dicts with the same fields, where `rss_dbm` (the
/// received echo power, dBm) may stand for `range_m` (eq. 5 inverted by `link`, as
/// `EdgeServer.localize` does).
fn reports(py: Python<'_>, obj: &Bound<'_, PyAny>, link: &LinkBudget) -> PyResult<Vec<Report>> {
    let keys = [
        "ap",
        "range_m",
        "rss_dbm",
        "samples",
        "floored",
        "toa_range_m",
        "rms_bandwidth_hz",
        "bearing_rad",
        "mirror_rad",
        "angular_information",
        "endfire_alias",
        "variance_m2",
        "first_path_ratio",
        "delay_spread_s",
        "range_rate_mps",
        "range_rate_var_m2s2",
    ];
    report_args(py, obj, &keys)?
        .into_iter()
        .map(|arg| match arg {
            ReportArg::Report(r) => Ok(r),
            ReportArg::Dict(d) => Ok(Report {
                ap: d.ap()?,
                range_m: match (d.real("range_m")?, d.real("rss_dbm")?) {
                    (Some(r), None) => r,
                    (None, Some(p)) => link.range_from_power(dbm_to_watts(p)),
                    (Some(_), Some(_)) => {
                        return Err(errors::from_library(
                            py,
                            &isac::Error::InvalidReport(format!(
                                "reports[{}]: give `range_m` or `rss_dbm`, not both",
                                d.i
                            )),
                        ));
                    }
                    (None, None) => return Err(d.missing("range_m` or `rss_dbm")),
                },
                samples: d.count("samples", u64::MAX)?.unwrap_or(DEFAULT_SAMPLES),
                floored: d.flag("floored")?.unwrap_or(false),
                toa_range_m: d.real("toa_range_m")?,
                rms_bandwidth_hz: d.real("rms_bandwidth_hz")?,
                bearing_rad: d.real("bearing_rad")?,
                mirror_rad: d.real("mirror_rad")?,
                angular_information: d.real("angular_information")?,
                endfire_alias: d.flag("endfire_alias")?.unwrap_or(false),
                variance_m2: d.real("variance_m2")?,
                first_path_ratio: d.real("first_path_ratio")?,
                delay_spread_s: d.real("delay_spread_s")?,
                range_rate_mps: d.real("range_rate_mps")?,
                range_rate_var_m2s2: d.real("range_rate_var_m2s2")?,
            }
            .with_features_checked(py, &format!("reports[{}].", d.i))?),
        })
        .collect()
}

/// Which subnetworks sense next, with how many RBs each.
#[pyclass(module = "isac._isac", name = "Plan", frozen, eq, from_py_object)]
#[derive(Clone, PartialEq)]
pub struct Plan {
    /// S^(j), the sensing subnetworks, ascending.
    #[pyo3(get)]
    pub subset: Vec<usize>,
    /// ρ/K, RBs of pilots per sensing subnetwork.
    #[pyo3(get)]
    pub rbs_per_ap: u32,
}

#[pymethods]
impl Plan {
    #[new]
    fn new(py: Python<'_>, subset: &Bound<'_, PyAny>, rbs_per_ap: &Bound<'_, PyAny>) -> PyResult<Self> {
        let mut aps = Vec::new();
        let items = subset.try_iter().map_err(|_| {
            convert::Bad::Type("`subset`: a sequence of AP indices is needed".into()).param(py)
        })?;
        for (i, item) in items.enumerate() {
            aps.push(convert::count_usize(&item?, &format!("subset[{i}]")).map_err(|b| b.param(py))?);
        }
        Ok(Plan {
            subset: aps,
            rbs_per_ap: convert::count_u32(rbs_per_ap, "rbs_per_ap").map_err(|b| b.param(py))?,
        })
    }

    fn __repr__(&self) -> String {
        format!("Plan(subset={:?}, rbs_per_ap={})", self.subset, self.rbs_per_ap)
    }

    /// Pickle and copy: the constructor's arguments.
    fn __getnewargs__(&self) -> (Vec<usize>, u32) {
        (self.subset.clone(), self.rbs_per_ap)
    }
}

/// The method of a name (`proposed`, `benchmark1`, `benchmark2`, `benchmark3`).
fn method(py: Python<'_>, name: &str, rbs_per_ap: u32) -> PyResult<Method> {
    let mut m = match name {
        "proposed" => Method::proposed(rbs_per_ap),
        "benchmark1" => Method::benchmark1(),
        "benchmark2" => Method::benchmark2(),
        "benchmark3" => Method::benchmark3(),
        other => {
            return Err(errors::bad_input(
                py,
                &isac_study::err!(
                    "invalid parameter `method` = \"{other}\": one of \"proposed\", \"benchmark1\", \"benchmark2\", \"benchmark3\""
                ),
            ));
        }
    };
    m.rbs_per_ap = rbs_per_ap;
    Ok(m)
}

/// The edge server: subset selection (P1.1) and WLS fusion (P2) over the reports of APs at
/// known positions, with the parameters of a scenario (the paper's by default).
#[pyclass(module = "isac._isac", name = "EdgeServer", frozen)]
pub struct PyEdgeServer {
    parts: ServerParts,
    overrides: toml::Table,
    /// The region the user gave (`region=`), if any.
    given_region: Option<Region>,
    /// The resolved scenario, as given (the model's has the region's size as its area).
    scenario: Scenario,
}

/// What an [`EdgeServer`] borrows, owned: the library's [`ServerModel`] of the scenario and the
/// APs, kept by the Python edge server and copied into each session it starts.
///
/// The estimator confines the target to [0, w] × [0, h] (the model's area); the feasible region
/// is that rectangle moved to `corner`, so the library sees the APs shifted by −corner and the
/// estimates come back shifted by +corner (ranges and selections do not change; with the
/// region of a simulated world, corner = (0, 0) and nothing moves).
#[derive(Clone)]
struct ServerParts {
    model: ServerModel,
    /// s_n as the user gave them, m.
    aps: Vec<Point>,
    /// s_n − corner, m: what the library sees.
    local_aps: Vec<Point>,
    /// ψ_n, the arrays' axes, rad (angles measured; empty: all along x).
    axes: Vec<f64>,
    /// The feasible region of the target, m.
    region: Region,
    /// Where it came from (given, the scenario's area, around the APs).
    region_source: String,
}

impl ServerParts {
    fn server(&self) -> EdgeServer<'_> {
        self.model.server(&self.local_aps, &self.axes)
    }

    /// A point of the library's frame in the user's.
    fn to_user(&self, p: Point) -> (f64, f64) {
        (p.x + self.region.x_min, p.y + self.region.y_min)
    }

    /// A point of the user's frame in the library's.
    fn to_local(&self, p: Point) -> Point {
        Point::new(p.x - self.region.x_min, p.y - self.region.y_min)
    }
}

impl PyEdgeServer {
    fn build(
        py: Python<'_>,
        aps: Vec<Point>,
        k: Option<usize>,
        axes: Vec<f64>,
        table: toml::Table,
        given_region: Option<Region>,
    ) -> PyResult<Self> {
        let mut t = table.clone();
        let n = aps.len() as i64;
        let set =
            |t: &mut toml::Table, path: &str, v: toml::Value| isac_study::experiment::set_path(t, path, v);
        set(&mut t, "deployment.n_aps", toml::Value::Integer(n)).map_err(|e| errors::bad_input(py, &e))?;
        if let Some(k) = k {
            set(&mut t, "selection.k", toml::Value::Integer(k as i64))
                .map_err(|e| errors::bad_input(py, &e))?;
        }
        let scenario = scenario(py, &t)?;
        // the feasible region, as `localize` finds it: the user's, the scenario's area when the
        // scenario gave it, else around the APs (never the simulation's default area)
        let (region, region_source) =
            isac_study::localize::feasible_region(given_region, &table, &scenario, &aps)
                .map_err(|e| errors::bad_input(py, &e))?;
        let mut local = scenario.clone();
        // the estimator's box is [0, w] × [0, h]: the region, moved to the origin
        local.deployment.area_width_m = region.x_max - region.x_min;
        local.deployment.area_height_m = region.y_max - region.y_min;
        let model = errors::lib(py, ServerModel::new(&local))?;
        errors::lib(py, model.check_aps(&aps, &axes))?;
        let local_aps = aps.iter().map(|p| Point::new(p.x - region.x_min, p.y - region.y_min)).collect();
        let parts = ServerParts { model, aps, local_aps, axes, region, region_source };
        Ok(PyEdgeServer { parts, overrides: table, given_region, scenario })
    }

    /// The arguments of a session or a track: the edge server's random stream of trial (seed,
    /// trial, stream), the method with `rbs_per_ap` RBs per AP (default 1) and J_max (default
    /// the scenario's), checked as a Monte Carlo point with this method and budget is (J_max,
    /// the RBs of each occasion, the pilot layout, a track's epoch).
    #[allow(clippy::type_complexity)] // the optional Python arguments, as given
    fn run_args(
        &self,
        py: Python<'_>,
        method: &str,
        (seed, trial, stream): (
            Option<&Bound<'_, PyAny>>,
            Option<&Bound<'_, PyAny>>,
            Option<&Bound<'_, PyAny>>,
        ),
        j_max: Option<&Bound<'_, PyAny>>,
        rbs_per_ap: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<(TrialRng, Method, u32)> {
        let (seed, trial, stream) = trial_key(py, seed, trial, stream)?;
        let rbs_per_ap = count_arg(py, rbs_per_ap, "rbs_per_ap", convert::count_u32)?.unwrap_or(1);
        let m = self::method(py, method, rbs_per_ap)?;
        let j_max = match count_arg(py, j_max, "j_max", convert::count_u32)? {
            Some(j) => j,
            None => errors::lib(py, self.parts.model.scenario().frame.j_max())?,
        };
        let mut checked = self.parts.model.scenario().clone();
        checked.frame.j_max = Some(j_max);
        errors::lib(py, PointSpec::new(checked, vec![m.clone()]).validate())?;
        Ok((trial_rng(seed, stream, trial, Purpose::Server), m, j_max))
    }

    /// `rbs_per_ap` RBs of pilots for each of K APs fit one sensing period and the pilot layout
    /// (the library's check).
    fn check_rbs(&self, py: Python<'_>, rbs_per_ap: u32) -> PyResult<()> {
        errors::lib(py, self.parts.model.check_rbs_per_ap(rbs_per_ap))
    }

    /// P1.1 at `q` (the library's frame) with `rbs` planned RBs per AP (the terms in `c`): the
    /// subset and its physical WGDOP, m.
    fn select_at(&self, q: Point, rbs: u32, c: &mut Candidates) -> isac::Result<(Vec<usize>, f64)> {
        let server = self.parts.server();
        server.candidates(q, rbs, c)?;
        let s = server.selector.select(c, server.k, server.full_rank_tol)?;
        Ok((s.subset, self.wgdop_m(c, s.wgdop_sq_rel, rbs)))
    }

    /// The physical WGDOP of a selection of `c`, m.
    fn wgdop_m(&self, c: &Candidates, rel: f64, rbs: u32) -> f64 {
        if self.parts.model.weights.is_paper() {
            let model = &self.parts.model;
            let samples = u64::from(model.weights.antennas)
                * u64::from(model.scenario().frame.res_per_rb())
                * u64::from(rbs);
            c.wgdop_m(rel, &model.weights.link, samples)
        } else {
            c.wgdop_from_variances_m(rel)
        }
    }
}

/// A region given as (x_min, x_max, y_min, y_max), m.
fn region_arg(py: Python<'_>, obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<Region>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else { return Ok(None) };
    let v = convert::reals(obj, "region").map_err(|b| b.param(py))?;
    let [x_min, x_max, y_min, y_max] = v[..] else {
        return Err(convert::Bad::Value(format!(
            "`region`: (x_min, x_max, y_min, y_max) in m is needed, not {} numbers",
            v.len()
        ))
        .param(py));
    };
    Ok(Some(Region { x_min, x_max, y_min, y_max }))
}

#[pymethods]
impl PyEdgeServer {
    #[new]
    #[pyo3(signature = (aps, k=None, *, scenario=None, axes=None, region=None))]
    fn new(
        py: Python<'_>,
        aps: &Bound<'_, PyAny>,
        k: Option<&Bound<'_, PyAny>>,
        scenario: Option<&Bound<'_, PyAny>>,
        axes: Option<&Bound<'_, PyAny>>,
        region: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let aps = points(py, aps, "aps")?;
        let k = count_arg(py, k, "k", convert::count_usize)?;
        let axes = match axes.filter(|a| !a.is_none()) {
            Some(a) => convert::reals(a, "axes").map_err(|b| b.param(py))?,
            None => Vec::new(),
        };
        let region = region_arg(py, region)?;
        let table = overrides(py, scenario)?;
        PyEdgeServer::build(py, aps, k, axes, table, region)
    }

    /// s_n, the AP positions, m, shape (N, 2).
    #[getter]
    fn aps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<Vec<f64>> = self.parts.aps.iter().map(|p| vec![p.x, p.y]).collect();
        PyArray2::from_vec2(py, &rows).map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
    }

    /// Pickle and copy: an edge server is its APs, K, its scenario's overrides and the arrays'
    /// axes (it keeps no state between calls), rebuilt by the constructor.
    #[allow(clippy::type_complexity)] // the constructor's arguments
    fn __getnewargs_ex__<'py>(&self, py: Python<'py>) -> PyResult<((Vec<(f64, f64)>,), Bound<'py, PyDict>)> {
        let kw = PyDict::new(py);
        kw.set_item("k", self.parts.model.k)?;
        let text =
            toml::to_string(&self.overrides).map_err(|e| errors::from_study(py, &isac_study::err!("{e}")))?;
        kw.set_item("scenario", text)?;
        kw.set_item("axes", self.parts.axes.clone())?;
        kw.set_item("region", self.given_region.map(|r| (r.x_min, r.x_max, r.y_min, r.y_max)))?;
        Ok(((self.parts.aps.iter().map(|p| (p.x, p.y)).collect(),), kw))
    }

    /// The feasible region of the target (x_min, x_max, y_min, y_max), m: the one given, the
    /// scenario's deployment area when the scenario set it, else the APs' bounding box widened
    /// by its diagonal. Sessions confine their estimates to it; `localize` too, unless given
    /// its own.
    #[getter]
    fn region(&self) -> (f64, f64, f64, f64) {
        let r = self.parts.region;
        (r.x_min, r.x_max, r.y_min, r.y_max)
    }

    /// Where [`region`](Self::region) came from.
    #[getter]
    fn region_source(&self) -> &str {
        &self.parts.region_source
    }

    /// K, the subset size.
    #[getter]
    fn k(&self) -> usize {
        self.parts.model.k
    }

    /// The resolved scenario, as JSON text.
    #[getter]
    fn scenario_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.scenario)
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
    }

    /// P1.1 at `estimate` (x, y): the WGDOP-optimal K-subset and its WGDOP, m (eqs. 10-13),
    /// with `rbs_per_ap` planned RBs of pilots per AP.
    #[pyo3(signature = (estimate, rbs_per_ap=None))]
    fn select(
        &self,
        py: Python<'_>,
        estimate: &Bound<'_, PyAny>,
        rbs_per_ap: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<(Vec<usize>, f64)> {
        let q = self.parts.to_local(point(py, estimate, "estimate")?);
        let rbs = count_arg(py, rbs_per_ap, "rbs_per_ap", convert::count_u32)?.unwrap_or(1);
        self.check_rbs(py, rbs)?;
        errors::lib(py, self.select_at(q, rbs, &mut Candidates::default()))
    }

    /// P1.1 at each row of `estimates` (an (n, 2) array-like), off the GIL and on all cores:
    /// the subsets (n, K) and their WGDOP (n,), m. A row with no feasible subset gets −1s and
    /// NaN.
    #[pyo3(signature = (estimates, rbs_per_ap=None))]
    fn select_batch<'py>(
        &self,
        py: Python<'py>,
        estimates: &Bound<'py, PyAny>,
        rbs_per_ap: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<SubsetsAndWgdop<'py>> {
        let qs: Vec<Point> =
            points(py, estimates, "estimates")?.into_iter().map(|q| self.parts.to_local(q)).collect();
        let rbs_per_ap = count_arg(py, rbs_per_ap, "rbs_per_ap", convert::count_u32)?.unwrap_or(1);
        self.check_rbs(py, rbs_per_ap)?;
        let k = self.parts.model.k;
        // rows in chunks over the rayon pool; each row's result does not depend on the split
        let result = py.detach(|| -> isac::Result<(Vec<i64>, Vec<f64>)> {
            let chunks: Vec<isac::Result<(Vec<i64>, Vec<f64>)>> = qs
                .par_chunks(SELECT_CHUNK)
                .map(|rows| {
                    let mut c = Candidates::default();
                    let (mut subsets, mut wgdop) =
                        (Vec::with_capacity(rows.len() * k), Vec::with_capacity(rows.len()));
                    for q in rows {
                        match self.select_at(*q, rbs_per_ap, &mut c) {
                            Ok((subset, w)) => {
                                subsets.extend(subset.iter().map(|&i| i as i64));
                                wgdop.push(w);
                            }
                            Err(isac::Error::NoFeasibleSubset(_)) => {
                                subsets.extend(std::iter::repeat_n(-1, k));
                                wgdop.push(f64::NAN);
                            }
                            Err(e) => return Err(e),
                        }
                    }
                    Ok((subsets, wgdop))
                })
                .collect();
            let (mut subsets, mut wgdop) = (Vec::with_capacity(qs.len() * k), Vec::with_capacity(qs.len()));
            for chunk in chunks {
                let (s, w) = chunk?;
                subsets.extend(s);
                wgdop.extend(w);
            }
            Ok((subsets, wgdop))
        });
        let (subsets, wgdop) = errors::lib(py, result)?;
        let n = qs.len();
        let subsets = numpy::ndarray::Array2::from_shape_vec((n, k), subsets)
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
        Ok((numpy::IntoPyArray::into_pyarray(subsets, py), PyArray1::from_vec(py, wgdop)))
    }

    /// P2 on `reports` (`Report`s or dicts with `ap`, `range_m` or `rss_dbm`, `samples`,
    /// `variance_m2`), as `isac localize` does it: the estimate, its covariance and error
    /// ellipse, the residuals, the goodness of fit, the feasible region and the next
    /// WGDOP-optimal subset, as a dict (the keys of `isac localize --json`). `region` =
    /// (x_min, x_max, y_min, y_max) in metres bounds the target (default: the edge server's
    /// region); its warnings are also issued as `UserWarning`s.
    #[pyo3(signature = (reports, previous=None, k=None, *, region=None, fit_false_alarm=None))]
    fn localize(
        &self,
        py: Python<'_>,
        reports: &Bound<'_, PyAny>,
        previous: Option<&Bound<'_, PyAny>>,
        k: Option<&Bound<'_, PyAny>>,
        region: Option<&Bound<'_, PyAny>>,
        fit_false_alarm: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Py<PyAny>> {
        let args = report_args(py, reports, &["ap", "range_m", "rss_dbm", "samples", "variance_m2"])?;
        let mut input_reports = Vec::with_capacity(args.len());
        for (i, arg) in args.into_iter().enumerate() {
            input_reports.push(match arg {
                ReportArg::Report(r) => {
                    if r.toa_range_m.is_some() || r.rms_bandwidth_hz.is_some() {
                        return Err(errors::from_library(
                            py,
                            &isac::Error::InvalidReport(format!(
                                "reports[{i}]: localize fuses RSS ranges with the paper's weights (as `isac localize`); \
                                 a report with a ToA part goes to a session (EdgeServer.session) instead"
                            )),
                        ));
                    }
                    isac_study::localize::ReportIn {
                        ap: r.ap,
                        range_m: Some(r.range_m),
                        rss_dbm: None,
                        samples: r.samples,
                        variance_m2: r.variance_m2,
                    }
                }
                ReportArg::Dict(d) => isac_study::localize::ReportIn {
                    ap: d.ap()?,
                    range_m: d.real("range_m")?,
                    rss_dbm: d.real("rss_dbm")?,
                    samples: d.count("samples", u64::MAX)?.unwrap_or(DEFAULT_SAMPLES),
                    variance_m2: d.real("variance_m2")?,
                },
            });
        }
        let previous = previous.filter(|p| !p.is_none()).map(|p| point(py, p, "previous")).transpose()?;
        let k = count_arg(py, k, "k", convert::count_usize)?;
        let fit_false_alarm = fit_false_alarm
            .filter(|o| !o.is_none())
            .map(|o| convert::real(o, "fit_false_alarm").map_err(|b| b.param(py)))
            .transpose()?;
        let input = isac_study::localize::Input {
            aps: self.parts.aps.clone(),
            reports: input_reports,
            k: Some(k.unwrap_or(self.parts.model.k)),
            previous_estimate: previous,
            scenario: self.overrides.clone(),
            region: region_arg(py, region)?.or(self.given_region),
            fit_false_alarm,
        };
        let l = isac_study::localize::localize_input(&input, None).map_err(|e| errors::bad_input(py, &e))?;
        // what `isac localize` prints as warnings (an estimate on the region's boundary,
        // reports inconsistent with their variances, …) are UserWarnings too; the dict has them
        for w in &l.warnings {
            let text = std::ffi::CString::new(w.replace('\0', " ")).unwrap_or_default();
            PyErr::warn(py, &py.get_type::<pyo3::exceptions::PyUserWarning>(), &text, 1)?;
        }
        let json = isac_study::localize::to_json(&l).map_err(|e| errors::from_study(py, &e))?;
        let out = PyModule::import(py, "json")?.getattr("loads")?.call1((json,))?;
        // a point is (x, y) here as everywhere else in Python (the JSON's {"x", "y"})
        out.set_item("estimate", (l.estimate.x, l.estimate.y))?;
        Ok(out.unbind())
    }

    /// A track of `method` followed by the scenario's tracker (`estimator.tracker`: none,
    /// kalman or ekf), driven epoch by epoch (docs/tracking.md). Seeded with (seed, trial,
    /// stream), it draws its random subsets as the Monte Carlo engine does in that track.
    #[pyo3(signature = (method="proposed", *, seed=None, trial=None, stream=None, j_max=None, rbs_per_ap=None))]
    #[allow(clippy::too_many_arguments)] // the keyword arguments of one Python method
    fn tracker(
        &self,
        py: Python<'_>,
        method: &str,
        seed: Option<&Bound<'_, PyAny>>,
        trial: Option<&Bound<'_, PyAny>>,
        stream: Option<&Bound<'_, PyAny>>,
        j_max: Option<&Bound<'_, PyAny>>,
        rbs_per_ap: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PyTracker> {
        let (rng, m, j_max) = self.run_args(py, method, (seed, trial, stream), j_max, rbs_per_ap)?;
        let scenario = self.parts.model.scenario();
        let model = TrackerModel::new(&scenario.estimator, scenario.deployment.area());
        let (epoch_s, occasion_s) = (scenario.epoch_s(), scenario.occasion_s());
        let owner = TrackOwner { parts: self.parts.clone(), method: m };
        let cell = TrackCell::new(owner, |o| {
            TrackSession::new(o.parts.server(), &o.method, j_max, model, occasion_s)
        });
        Ok(PyTracker { cell, rng, epochs: 0, epoch_s, steps: Vec::new() })
    }

    /// A run of Algorithm 1 (or a benchmark) driven one sensing occasion at a time: its
    /// `plan` says which APs sense; `submit` takes their reports. Seeded with (seed, trial,
    /// stream), it draws its random subsets as the Monte Carlo engine does in that trial.
    #[pyo3(signature = (method="proposed", *, seed=None, trial=None, stream=None, j_max=None, rbs_per_ap=None))]
    #[allow(clippy::too_many_arguments)] // the keyword arguments of one Python method
    fn session(
        &self,
        py: Python<'_>,
        method: &str,
        seed: Option<&Bound<'_, PyAny>>,
        trial: Option<&Bound<'_, PyAny>>,
        stream: Option<&Bound<'_, PyAny>>,
        j_max: Option<&Bound<'_, PyAny>>,
        rbs_per_ap: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PySession> {
        let (mut rng, m, j_max) = self.run_args(py, method, (seed, trial, stream), j_max, rbs_per_ap)?;
        let owner = Owner { parts: self.parts.clone(), method: m };
        let cell =
            SessionCell::try_new(owner, |o| o.parts.server().session(&o.method, j_max, &mut rng, false))
                .map_err(|e| errors::from_library(py, &e))?;
        Ok(PySession { cell, rng, steps: Vec::new() })
    }

    fn __repr__(&self) -> String {
        let r = self.parts.region;
        format!(
            "EdgeServer(N={}, k={}, region=({}, {}, {}, {}))",
            self.parts.aps.len(),
            self.parts.model.k,
            r.x_min,
            r.x_max,
            r.y_min,
            r.y_max
        )
    }
}

/// What a session owns: the edge server's parts and its method.
struct Owner {
    parts: ServerParts,
    method: Method,
}

self_cell!(
    struct SessionCell {
        owner: Owner,
        #[covariant]
        dependent: Session,
    }
);

/// The reports a user submits for a plan: a `RangeSource` that hands them over, after
/// checking that they answer the plan (each of its APs once).
struct Given(Vec<RangeReport>);

impl RangeSource for Given {
    fn sense(&mut self, plan: &SensingPlan, out: &mut Vec<RangeReport>) -> isac::Result<()> {
        let mut got: Vec<usize> = self.0.iter().map(|r| r.ap).collect();
        got.sort_unstable();
        if got != plan.subset {
            return Err(isac::Error::InvalidReport(format!(
                "the reports must answer the plan, one per AP of {:?}; they come from {got:?}",
                plan.subset
            )));
        }
        out.append(&mut self.0);
        Ok(())
    }
}

/// One step of a session: what was sensed and what the edge server concluded.
#[pyclass(module = "isac._isac", name = "Step", frozen)]
#[derive(Clone)]
pub struct Step {
    /// The subset that sensed.
    #[pyo3(get)]
    pub subset: Vec<usize>,
    /// The iteration's WLS estimate (x, y), m.
    #[pyo3(get)]
    pub estimate: (f64, f64),
    /// The method's estimate if it stopped here (the mean of the iterations for Benchmarks 2-3), m.
    #[pyo3(get)]
    pub fused: (f64, f64),
    /// The WLS cost at the estimate (relative weights).
    #[pyo3(get)]
    pub cost: f64,
    /// How the winning Gauss-Newton run ended.
    #[pyo3(get)]
    pub stop: String,
    /// Sensing iterations so far.
    #[pyo3(get)]
    pub iteration: u32,
    /// The iteration at which the chosen subset repeated (Algorithm 1's convergence), if it did.
    #[pyo3(get)]
    pub converged_at: Option<u32>,
    /// With angles: another solution fitted as well and nothing resolved it (the estimate is
    /// one of two; docs/angles.md).
    #[pyo3(get)]
    pub ambiguous: bool,
    /// The iteration's estimate lies on the boundary of the edge server's feasible region
    /// (`EdgeServer.region`): the reports put the target outside it, or they are inconsistent.
    #[pyo3(get)]
    pub on_boundary: bool,
    /// The APs whose ranges this iteration's solve excluded (`estimator.nlos =
    /// "residual_test"`) or found beyond c (`"huber"`, `"tukey"`) as blocked.
    #[pyo3(get)]
    pub excluded: Vec<usize>,
}

#[pymethods]
impl Step {
    #[new]
    #[pyo3(signature = (
        subset, estimate, fused, cost, stop, iteration, converged_at=None, ambiguous=false, on_boundary=false,
        excluded=Vec::new()
    ))]
    #[allow(clippy::too_many_arguments)] // the fields of one Python value class
    fn new(
        subset: Vec<usize>,
        estimate: (f64, f64),
        fused: (f64, f64),
        cost: f64,
        stop: String,
        iteration: u32,
        converged_at: Option<u32>,
        ambiguous: bool,
        on_boundary: bool,
        excluded: Vec<usize>,
    ) -> Self {
        Step {
            subset,
            estimate,
            fused,
            cost,
            stop,
            iteration,
            converged_at,
            ambiguous,
            on_boundary,
            excluded,
        }
    }

    /// Pickle and copy: the constructor's arguments.
    #[allow(clippy::type_complexity)] // the fields of one Python value class
    fn __getnewargs__(
        &self,
    ) -> (Vec<usize>, (f64, f64), (f64, f64), f64, String, u32, Option<u32>, bool, bool, Vec<usize>) {
        (
            self.subset.clone(),
            self.estimate,
            self.fused,
            self.cost,
            self.stop.clone(),
            self.iteration,
            self.converged_at,
            self.ambiguous,
            self.on_boundary,
            self.excluded.clone(),
        )
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.subset == other.subset
            && self.estimate == other.estimate
            && self.fused == other.fused
            && self.cost.to_bits() == other.cost.to_bits()
            && self.stop == other.stop
            && self.iteration == other.iteration
            && self.converged_at == other.converged_at
            && self.ambiguous == other.ambiguous
            && self.on_boundary == other.on_boundary
            && self.excluded == other.excluded
    }

    fn __repr__(&self) -> String {
        let converged = self.converged_at.map_or("None".to_string(), |c| c.to_string());
        let flags = match (self.ambiguous, self.on_boundary) {
            (false, false) => "",
            (true, false) => ", ambiguous",
            (false, true) => ", on_boundary",
            (true, true) => ", ambiguous, on_boundary",
        };
        let excluded =
            if self.excluded.is_empty() { String::new() } else { format!(", excluded={:?}", self.excluded) };
        format!(
            "Step(iteration={}, subset={:?}, estimate=({:.4}, {:.4}), fused=({:.4}, {:.4}), stop={}, \
             converged_at={converged}{flags}{excluded})",
            self.iteration,
            self.subset,
            self.estimate.0,
            self.estimate.1,
            self.fused.0,
            self.fused.1,
            self.stop
        )
    }
}

/// A run of a method driven one sensing occasion at a time (`EdgeServer.session`).
#[pyclass(module = "isac._isac", name = "Session")]
pub struct PySession {
    cell: SessionCell,
    rng: TrialRng,
    /// Every step so far, in the user's frame.
    steps: Vec<Step>,
}

#[pymethods]
impl PySession {
    /// A session is not pickled: it is a run in progress (its random subsets drawn so far, the
    /// reports it fused), tied to the edge server that started it.
    fn __reduce__(&self) -> PyResult<()> {
        Err(pyo3::exceptions::PyTypeError::new_err(
            "an isac Session cannot be pickled or copied: it is a run in progress tied to its EdgeServer; pickle \
             the EdgeServer (and the steps so far, which pickle) and start a new session from it",
        ))
    }

    /// The plan of the next sensing occasion, or `None` when the run is over.
    #[getter]
    fn plan(&self) -> Option<Plan> {
        self.cell
            .borrow_dependent()
            .plan()
            .map(|p| Plan { subset: p.subset.clone(), rbs_per_ap: p.rbs_per_ap })
    }

    /// Whether the run is over (Algorithm 1 converged, or the budget is used up).
    #[getter]
    fn done(&self) -> bool {
        self.cell.borrow_dependent().plan().is_none()
    }

    /// Takes the reports of the current plan (one per AP of `plan.subset`: `Report`s, or dicts
    /// of their fields, with `rss_dbm` in place of `range_m` if you like), solves P2 and plans
    /// the next occasion; returns the step.
    fn submit(&mut self, py: Python<'_>, reports: &Bound<'_, PyAny>) -> PyResult<Step> {
        let link = self.cell.borrow_owner().parts.model.scenario().radio.link_budget();
        let given: Vec<RangeReport> = self::reports(py, reports, &link)?.iter().map(Report::to_lib).collect();
        let rng = &mut self.rng;
        let step = self.cell.with_dependent_mut(|owner, session| -> isac::Result<Option<Step>> {
            let mut world = Given(given);
            let Some(problem) = session.observe(&mut world)? else { return Ok(None) };
            let est = owner.parts.model.estimator.solve(&problem)?;
            session.conclude(est, rng)?;
            // the estimate the occasion ended with (after estimator.nlos, if any)
            let est = session.last_estimate().copied().unwrap_or(est);
            Ok(step_of(&owner.parts, session.outcome(), &est))
        });
        let step = errors::lib(py, step)?.ok_or_else(|| {
            errors::bad_input(py, &isac_study::err!("submit: the run is over (plan is None)"))
        })?;
        self.steps.push(step.clone());
        Ok(step)
    }

    /// The final estimate so far (x, y), m: the method's fusion of the iterations.
    #[getter]
    fn estimate(&self) -> Option<(f64, f64)> {
        self.steps.last().map(|s| s.fused)
    }

    /// Sensing iterations used so far.
    #[getter]
    fn iterations(&self) -> u32 {
        self.cell.borrow_dependent().outcome().iterations
    }

    /// The iteration at which the chosen subset repeated, if it did.
    #[getter]
    fn converged_at(&self) -> Option<u32> {
        self.cell.borrow_dependent().outcome().converged_at
    }

    /// Every step so far (`Step`s, as `submit` returned them).
    #[getter]
    fn steps(&self) -> Vec<Step> {
        self.steps.clone()
    }

    fn __repr__(&self) -> String {
        let owner = self.cell.borrow_owner();
        let estimate = self.estimate().map_or("None".to_string(), |(x, y)| format!("({x:.4}, {y:.4})"));
        let state = if self.done() { "done" } else { "running" };
        format!(
            "Session({}, iterations={}, estimate={estimate}, {state})",
            owner.method.label,
            self.iterations()
        )
    }
}

/// The step a session's latest occasion makes, in the user's frame (`est`: the estimate the
/// occasion ended with).
fn step_of(
    parts: &ServerParts,
    out: &isac::edge_server::Outcome,
    est: &isac::estimation::Estimate,
) -> Option<Step> {
    out.steps.last().map(|s| Step {
        subset: s.subset.clone(),
        on_boundary: parts
            .region
            .on_boundary(Point::new(parts.to_user(s.estimate).0, parts.to_user(s.estimate).1)),
        estimate: parts.to_user(s.estimate),
        fused: parts.to_user(s.fused),
        cost: est.best.cost,
        stop: format!("{:?}", est.best.stop),
        iteration: out.iterations,
        converged_at: out.converged_at,
        ambiguous: s.ambiguous,
        excluded: s.excluded.clone(),
    })
}

/// Rows of [`PyEdgeServer::select_batch`] per parallel work unit.
const SELECT_CHUNK: usize = 1024;

/// The subsets (n, K) and WGDOPs (n,) of [`PyEdgeServer::select_batch`].
type SubsetsAndWgdop<'py> = (Bound<'py, PyArray2<i64>>, Bound<'py, PyArray1<f64>>);

/// The simulated world of one Monte Carlo trial: the deployment (APs and the target) drawn as
/// the engine draws trial `trial` of `seed`, and the sensing of its scenario.
#[pyclass(module = "isac._isac", name = "World")]
pub struct PyWorld {
    deployment: Deployment,
    sensor: Sensor,
    overrides: toml::Table,
    scenario: Scenario,
    rng: TrialRng,
    /// The target's motion (`[target]`; static by default), from the trial's motion stream.
    trajectory: Trajectory,
    motion_rng: TrialRng,
    /// The world's clock, s.
    time_s: f64,
}

#[pymethods]
impl PyWorld {
    /// A world is not pickled: its random stream advances with every sensing occasion, and a
    /// copy would repeat or diverge from it.
    fn __reduce__(&self) -> PyResult<()> {
        Err(pyo3::exceptions::PyTypeError::new_err(
            "an isac World cannot be pickled or copied: its random stream advances with every sensing occasion; \
             recreate it with World(scenario, seed=…, trial=…, stream=…), which draws the same deployment and reports",
        ))
    }

    #[new]
    #[pyo3(signature = (scenario=None, *, seed=None, trial=None, stream=None))]
    fn new(
        py: Python<'_>,
        scenario: Option<&Bound<'_, PyAny>>,
        seed: Option<&Bound<'_, PyAny>>,
        trial: Option<&Bound<'_, PyAny>>,
        stream: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let (seed, trial, stream) = trial_key(py, seed, trial, stream)?;
        let table = overrides(py, scenario)?;
        let s = self::scenario(py, &table)?;
        errors::lib(py, s.validate())?;
        let deployment = trial_deployment(&s, seed, stream, trial);
        let mut motion_rng = trial_rng(seed, stream, trial, Purpose::Motion);
        let d = &s.deployment;
        let trajectory = errors::lib(
            py,
            Trajectory::new(
                Motion::from_params(&s.target),
                deployment.target,
                d.area_width_m,
                d.area_height_m,
                &mut motion_rng,
            ),
        )?;
        Ok(PyWorld {
            deployment,
            sensor: Sensor::new(&s),
            overrides: table,
            scenario: s,
            rng: trial_rng(seed, stream, trial, Purpose::World),
            trajectory,
            motion_rng,
            time_s: 0.0,
        })
    }

    /// s_n, the AP positions, m, shape (N, 2).
    #[getter]
    fn aps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<Vec<f64>> = self.deployment.aps.iter().map(|p| vec![p.x, p.y]).collect();
        PyArray2::from_vec2(py, &rows).map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
    }

    /// ψ_n, the axes of the APs' arrays, rad (drawn when the scenario measures angles; empty
    /// otherwise). The edge server knows them too (`World.edge_server` passes them on).
    #[getter]
    fn axes(&self) -> Vec<f64> {
        self.deployment.axes.clone()
    }

    /// q, the true target now, m (the world knows it; the edge server never sees it).
    #[getter]
    fn target(&self) -> (f64, f64) {
        let p = self.trajectory.state.position;
        (p.x, p.y)
    }

    /// The target's velocity now, m/s (zero for a static target).
    #[getter]
    fn velocity(&self) -> (f64, f64) {
        self.trajectory.state.velocity
    }

    /// The world's clock, s (0 at the start; `advance_to` moves it and the target).
    #[getter]
    fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Moves the clock to `time_s` (not before the current time) and the target with it, by
    /// the scenario's motion (`[target]`, docs/tracking.md); the reports of `sense` see the
    /// target where it is then.
    fn advance_to(&mut self, py: Python<'_>, time_s: &Bound<'_, PyAny>) -> PyResult<()> {
        let t = convert::real(time_s, "time_s").map_err(|b| b.param(py))?;
        if !(t.is_finite() && t >= self.time_s) {
            return Err(errors::bad_input(
                py,
                &isac_study::err!("invalid time_s = {t}: the clock moves forward, from {} s", self.time_s),
            ));
        }
        self.trajectory.advance(t - self.time_s, &mut self.motion_rng);
        self.time_s = t;
        Ok(())
    }

    /// Carries out `plan`: one report per AP of its subset, drawn from the world's stream.
    fn sense(&mut self, py: Python<'_>, plan: &Plan) -> PyResult<Vec<Report>> {
        // the plan first (the world checks it too), so that its errors name `plan`; then the
        // pilot layout of its RBs, by the scenario
        let lib_plan = SensingPlan { subset: plan.subset.clone(), rbs_per_ap: plan.rbs_per_ap };
        errors::lib(py, lib_plan.check(self.deployment.aps.len()))?;
        errors::lib(py, self.scenario.validate_pilots(plan.rbs_per_ap))?;
        let mut world = SimulatedWorld::new(&self.deployment, &self.sensor, &mut self.rng);
        world.move_target(self.trajectory.state.position);
        world.set_velocity(self.trajectory.state.velocity);
        let mut out = Vec::new();
        errors::lib(py, world.sense(&lib_plan, &mut out))?;
        Ok(out.iter().map(Report::from_lib).collect())
    }

    /// The edge server of this world: its APs and its scenario's parameters.
    fn edge_server(&self, py: Python<'_>) -> PyResult<PyEdgeServer> {
        // the world's deployment area is the feasible region (the engine's estimator's)
        let d = &self.scenario.deployment;
        PyEdgeServer::build(
            py,
            self.deployment.aps.clone(),
            Some(self.scenario.selection.k),
            self.deployment.axes.clone(),
            self.overrides.clone(),
            Some(Region { x_min: 0.0, x_max: d.area_width_m, y_min: 0.0, y_max: d.area_height_m }),
        )
    }

    fn __repr__(&self) -> String {
        let p = self.trajectory.state.position;
        format!(
            "World(N={}, target=({:.3}, {:.3}), time_s={})",
            self.deployment.aps.len(),
            p.x,
            p.y,
            self.time_s
        )
    }
}

/// What a track owns: the edge server's parts and its method.
struct TrackOwner {
    parts: ServerParts,
    method: Method,
}

self_cell!(
    struct TrackCell {
        owner: TrackOwner,
        #[covariant]
        dependent: TrackSession,
    }
);

/// A track at the edge server fed epoch by epoch (`EdgeServer.tracker`, docs/tracking.md):
/// each epoch is a run of Algorithm 1 started from the tracker's prediction.
#[pyclass(module = "isac._isac", name = "Tracker")]
pub struct PyTracker {
    cell: TrackCell,
    rng: TrialRng,
    /// Epochs begun.
    epochs: u32,
    /// T_e, s.
    epoch_s: f64,
    /// The open epoch's steps.
    steps: Vec<Step>,
}

/// One epoch's outcome, in the user's frame.
#[pyclass(module = "isac._isac", name = "Epoch", frozen)]
#[derive(Clone)]
pub struct Epoch {
    /// The time of the estimate (the epoch's last occasion), s.
    #[pyo3(get)]
    pub time_s: f64,
    /// The tracker's estimate (x, y), m.
    #[pyo3(get)]
    pub estimate: (f64, f64),
    /// Its covariance [[xx, xy], [xy, yy]], m² (None when singular).
    #[pyo3(get)]
    pub covariance: Option<[[f64; 2]; 2]>,
    /// Sensing occasions the epoch used.
    #[pyo3(get)]
    pub iterations: u32,
    /// The subsets it sensed, in order.
    #[pyo3(get)]
    pub subsets: Vec<Vec<usize>>,
    /// The Kalman filter's normalised innovation squared of the epoch's fix (~ χ²(2)).
    #[pyo3(get)]
    pub nis: Option<f64>,
    /// Fixes the Kalman filter's gate rejected during the epoch.
    #[pyo3(get)]
    pub gated: u32,
    /// Restarts of the filter during the epoch.
    #[pyo3(get)]
    pub restarts: u32,
}

impl Epoch {
    fn of(parts: &ServerParts, e: &EpochEstimate) -> Self {
        Epoch {
            time_s: e.time_s,
            estimate: parts.to_user(e.estimate),
            covariance: e.position_cov.map(|c| [[c.xx, c.xy], [c.xy, c.yy]]),
            iterations: e.run.iterations,
            subsets: e.run.steps.iter().map(|s| s.subset.clone()).collect(),
            nis: e.nis,
            gated: e.events.gated,
            restarts: e.events.resets,
        }
    }
}

#[pymethods]
impl Epoch {
    fn __repr__(&self) -> String {
        format!(
            "Epoch(time_s={}, estimate=({:.4}, {:.4}), iterations={}, subsets={:?})",
            self.time_s, self.estimate.0, self.estimate.1, self.iterations, self.subsets
        )
    }
}

#[pymethods]
impl PyTracker {
    /// A tracker is not pickled: it is a track in progress tied to its EdgeServer.
    fn __reduce__(&self) -> PyResult<()> {
        Err(pyo3::exceptions::PyTypeError::new_err(
            "an isac Tracker cannot be pickled or copied: it is a track in progress tied to its EdgeServer",
        ))
    }

    /// Opens the next epoch at `time_s` (default: epochs so far × T_e, `track.epoch_ms`): its
    /// first plan is the WGDOP choice at the tracker's prediction, with the prediction's
    /// information as the prior.
    #[pyo3(signature = (time_s=None))]
    fn begin_epoch(&mut self, py: Python<'_>, time_s: Option<&Bound<'_, PyAny>>) -> PyResult<()> {
        let t = match time_s.filter(|t| !t.is_none()) {
            Some(t) => convert::real(t, "time_s").map_err(|b| b.param(py))?,
            None => f64::from(self.epochs) * self.epoch_s,
        };
        let rng = &mut self.rng;
        errors::lib(py, self.cell.with_dependent_mut(|_, track| track.begin_epoch(t, rng, false)))?;
        self.epochs += 1;
        self.steps.clear();
        Ok(())
    }

    /// The plan of the open epoch's next occasion, or `None` (between epochs, or when the
    /// epoch's run is over).
    #[getter]
    fn plan(&self) -> Option<Plan> {
        self.cell
            .borrow_dependent()
            .plan()
            .map(|p| Plan { subset: p.subset.clone(), rbs_per_ap: p.rbs_per_ap })
    }

    /// When the next occasion is due by the frame: the epoch's start + j·(T_s + T_L), s.
    #[getter]
    fn occasion_time(&self) -> f64 {
        self.cell.borrow_dependent().occasion_time()
    }

    /// Takes the reports of the current plan, sensed at `time_s` (default: `occasion_time`):
    /// the WLS of P2 (or, with `estimator.tracker = "ekf"`, the filter's update with every
    /// range and bearing), then plans the next occasion; returns the step.
    #[pyo3(signature = (reports, time_s=None))]
    fn submit(
        &mut self,
        py: Python<'_>,
        reports: &Bound<'_, PyAny>,
        time_s: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Step> {
        let t = match time_s.filter(|t| !t.is_none()) {
            Some(t) => Some(convert::real(t, "time_s").map_err(|b| b.param(py))?),
            None => None,
        };
        let link = self.cell.borrow_owner().parts.model.scenario().radio.link_budget();
        let given: Vec<RangeReport> = self::reports(py, reports, &link)?.iter().map(Report::to_lib).collect();
        let rng = &mut self.rng;
        let step = self.cell.with_dependent_mut(|owner, track| -> isac::Result<Option<Step>> {
            if track.plan().is_none() {
                return Ok(None);
            }
            let t = t.unwrap_or(track.occasion_time());
            if !track.sense(&mut Given(given), t, rng)? {
                return Ok(None);
            }
            let Some(session) = track.session() else { return Ok(None) };
            let est = session.last_estimate().copied();
            Ok(est.and_then(|est| step_of(&owner.parts, session.outcome(), &est)))
        });
        let step = errors::lib(py, step)?.ok_or_else(|| {
            errors::bad_input(
                py,
                &isac_study::err!("submit: no occasion is planned (begin_epoch, or the epoch is over)"),
            )
        })?;
        self.steps.push(step.clone());
        Ok(step)
    }

    /// Ends the open epoch: the Kalman filter takes its fix; returns the epoch's estimate.
    fn end_epoch(&mut self, py: Python<'_>) -> PyResult<Epoch> {
        let e = self
            .cell
            .with_dependent_mut(|owner, track| track.end_epoch().map(|e| Epoch::of(&owner.parts, &e)));
        errors::lib(py, e)
    }

    /// The open epoch's steps so far.
    #[getter]
    fn steps(&self) -> Vec<Step> {
        self.steps.clone()
    }

    /// Epochs begun.
    #[getter]
    fn epochs(&self) -> u32 {
        self.epochs
    }

    /// The filter's state (x, y, vx, vy), m and m/s, once it has started (Kalman, EKF).
    #[getter]
    fn state(&self) -> Option<(f64, f64, f64, f64)> {
        let owner = self.cell.borrow_owner();
        self.cell.borrow_dependent().tracker().filter().map(|f| {
            let (x, y) = owner.parts.to_user(f.position());
            (x, y, f.state[2], f.state[3])
        })
    }

    fn __repr__(&self) -> String {
        let kind = self.cell.borrow_dependent().tracker().kind().name();
        format!("Tracker({kind}, {}, epochs={})", self.cell.borrow_owner().method.label, self.epochs)
    }
}
