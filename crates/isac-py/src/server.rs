//! The edge server as a component (`isac.EdgeServer`, `isac.Session`), the simulated world
//! (`isac.World`) and what crosses between them (`isac.Report`, `isac.Plan`).
//!
//! A session seeded with a world's (seed, trial, stream) draws what the Monte Carlo engine
//! draws in that trial: the world's and the edge server's random streams are the engine's, so
//! a session driven by `World.sense` is the trial of `isac trace`, report for report.

use crate::errors;
use isac::deployment::Deployment;
use isac::edge_server::{EdgeServer, Method, ServerModel, Session};
use isac::geometry::Point;
use isac::montecarlo::seeding::{Purpose, TrialRng, trial_rng};
use isac::montecarlo::{PointSpec, trial_deployment};
use isac::report::{AoaReport, RangeReport, RangeSource, SensingPlan, ToaReport};
use isac::scenario::Scenario;
use isac::selection::Candidates;
use isac::sensing::{Sensor, SimulatedWorld};
use numpy::{PyArray1, PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;
use self_cell::self_cell;

/// Scenario overrides from Python: `None`, TOML text or a dict (as JSON).
pub fn overrides(py: Python<'_>, scenario: Option<&Bound<'_, PyAny>>) -> PyResult<toml::Table> {
    let Some(obj) = scenario.filter(|o| !o.is_none()) else { return Ok(toml::Table::new()) };
    let parsed = if let Ok(text) = obj.extract::<String>() {
        toml::from_str::<toml::Table>(&text).map_err(|e| isac_study::err!("the scenario is not TOML: {e}"))
    } else if obj.is_instance_of::<PyDict>() {
        let json: String = PyModule::import(py, "json")?.getattr("dumps")?.call1((obj,))?.extract()?;
        serde_json::from_str::<toml::Table>(&json)
            .map_err(|e| isac_study::err!("the scenario dict is not a table of parameters: {e}"))
    } else {
        Err(isac_study::err!("the scenario must be None, TOML text or a dict"))
    };
    parsed.map_err(|e| errors::bad_input(py, &e))
}

/// The scenario of overrides (the paper's defaults for the rest), validated.
pub fn scenario(py: Python<'_>, table: &toml::Table) -> PyResult<Scenario> {
    isac_study::experiment::scenario_from(table)
        .map_err(|e| errors::bad_input(py, &e.context("in `scenario`")))
}

/// Points from an (N, 2) array or a sequence of (x, y).
fn points(py: Python<'_>, obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<Point>> {
    let bad =
        |detail: String| errors::bad_input(py, &isac_study::err!("invalid parameter `{what}`: {detail}"));
    let pts: Vec<Point> = if let Ok(a) = obj.extract::<PyReadonlyArray2<'_, f64>>() {
        if a.shape()[1] != 2 {
            return Err(bad(format!("an array of shape (N, 2) is needed, not {:?}", a.shape())));
        }
        let v = a.as_array();
        (0..v.nrows()).map(|i| Point::new(v[[i, 0]], v[[i, 1]])).collect()
    } else if let Ok(v) = obj.extract::<Vec<(f64, f64)>>() {
        v.into_iter().map(|(x, y)| Point::new(x, y)).collect()
    } else {
        return Err(bad("give an (N, 2) array or a sequence of (x, y) pairs, in m".into()));
    };
    if let Some((i, p)) = pts.iter().enumerate().find(|(_, p)| !p.is_finite()) {
        return Err(bad(format!("point {i} = ({}, {}) is not finite", p.x, p.y)));
    }
    Ok(pts)
}

/// One point (x, y), m.
fn point(py: Python<'_>, obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Point> {
    let (x, y): (f64, f64) = obj.extract().map_err(|_| {
        errors::bad_input(py, &isac_study::err!("invalid parameter `{what}`: give (x, y) in m"))
    })?;
    let p = Point::new(x, y);
    if !p.is_finite() {
        return Err(errors::bad_input(
            py,
            &isac_study::err!("invalid parameter `{what}` = ({x}, {y}): not finite"),
        ));
    }
    Ok(p)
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
}

#[pymethods]
impl Report {
    #[new]
    #[pyo3(signature = (
        ap, range_m, samples=168, *, floored=false, toa_range_m=None, rms_bandwidth_hz=None,
        bearing_rad=None, mirror_rad=None, angular_information=None, endfire_alias=false, variance_m2=None
    ))]
    #[allow(clippy::too_many_arguments)] // the keyword arguments of one Python constructor
    fn new(
        ap: usize,
        range_m: f64,
        samples: u64,
        floored: bool,
        toa_range_m: Option<f64>,
        rms_bandwidth_hz: Option<f64>,
        bearing_rad: Option<f64>,
        mirror_rad: Option<f64>,
        angular_information: Option<f64>,
        endfire_alias: bool,
        variance_m2: Option<f64>,
    ) -> Self {
        Report {
            ap,
            range_m,
            samples,
            floored,
            toa_range_m,
            rms_bandwidth_hz,
            bearing_rad,
            mirror_rad,
            angular_information,
            endfire_alias,
            variance_m2,
        }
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
        format!("Report(ap={}, range_m={}, samples={}{toa}{aoa}{var})", self.ap, self.range_m, self.samples)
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
        Ok(((self.ap, self.range_m, self.samples), kw))
    }
}

impl Report {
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
    /// The value of `key`, if present.
    fn get<T: pyo3::conversion::FromPyObjectOwned<'py>>(&self, key: &str) -> PyResult<Option<T>> {
        self.d.get_item(key)?.map(|v| v.extract::<T>().map_err(Into::into)).transpose()
    }

    /// The value of `key`, which must be present.
    fn need<T: pyo3::conversion::FromPyObjectOwned<'py>>(&self, key: &str) -> PyResult<T> {
        self.get(key)?.ok_or_else(|| {
            errors::bad_input(self.d.py(), &isac_study::err!("reports[{}]: needs `{key}`", self.i))
        })
    }
}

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
            return Err(errors::bad_input(
                py,
                &isac_study::err!("reports[{i}]: give an isac.Report or a dict"),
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

/// Reports for a session: `Report`s or dicts with the same fields.
fn reports(py: Python<'_>, obj: &Bound<'_, PyAny>) -> PyResult<Vec<Report>> {
    let keys = [
        "ap",
        "range_m",
        "samples",
        "floored",
        "toa_range_m",
        "rms_bandwidth_hz",
        "bearing_rad",
        "mirror_rad",
        "angular_information",
        "endfire_alias",
        "variance_m2",
    ];
    report_args(py, obj, &keys)?
        .into_iter()
        .map(|arg| match arg {
            ReportArg::Report(r) => Ok(r),
            ReportArg::Dict(d) => Ok(Report {
                ap: d.need("ap")?,
                range_m: d.need("range_m")?,
                samples: d.get("samples")?.unwrap_or(168),
                floored: d.get("floored")?.unwrap_or(false),
                toa_range_m: d.get("toa_range_m")?,
                rms_bandwidth_hz: d.get("rms_bandwidth_hz")?,
                bearing_rad: d.get("bearing_rad")?,
                mirror_rad: d.get("mirror_rad")?,
                angular_information: d.get("angular_information")?,
                endfire_alias: d.get("endfire_alias")?.unwrap_or(false),
                variance_m2: d.get("variance_m2")?,
            }),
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
    fn new(subset: Vec<usize>, rbs_per_ap: u32) -> Self {
        Plan { subset, rbs_per_ap }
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
}

/// What an [`EdgeServer`] borrows, owned: the library's [`ServerModel`] of the scenario and the
/// APs, kept by the Python edge server and copied into each session it starts.
#[derive(Clone)]
struct ServerParts {
    model: ServerModel,
    aps: Vec<Point>,
    /// ψ_n, the arrays' axes, rad (angles measured; empty: all along x).
    axes: Vec<f64>,
}

impl ServerParts {
    fn server(&self) -> EdgeServer<'_> {
        self.model.server(&self.aps, &self.axes)
    }
}

impl PyEdgeServer {
    fn build(
        py: Python<'_>,
        aps: Vec<Point>,
        k: Option<usize>,
        axes: Vec<f64>,
        table: toml::Table,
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
        let model = errors::lib(py, ServerModel::new(&scenario))?;
        errors::lib(py, model.check_aps(&aps, &axes))?;
        let parts = ServerParts { model, aps, axes };
        Ok(PyEdgeServer { parts, overrides: table })
    }

    /// `rbs_per_ap` RBs of pilots for each of K APs fit one sensing period and the pilot layout
    /// (the library's check).
    fn check_rbs(&self, py: Python<'_>, rbs_per_ap: u32) -> PyResult<()> {
        errors::lib(py, self.parts.model.check_rbs_per_ap(rbs_per_ap))
    }

    /// P1.1 at `q` with `rbs` planned RBs per AP (the terms in `c`): the subset and its
    /// physical WGDOP, m.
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

#[pymethods]
impl PyEdgeServer {
    #[new]
    #[pyo3(signature = (aps, k=None, *, scenario=None, axes=None))]
    fn new(
        py: Python<'_>,
        aps: &Bound<'_, PyAny>,
        k: Option<usize>,
        scenario: Option<&Bound<'_, PyAny>>,
        axes: Option<Vec<f64>>,
    ) -> PyResult<Self> {
        let aps = points(py, aps, "aps")?;
        let table = overrides(py, scenario)?;
        PyEdgeServer::build(py, aps, k, axes.unwrap_or_default(), table)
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
        Ok(((self.parts.aps.iter().map(|p| (p.x, p.y)).collect(),), kw))
    }

    /// K, the subset size.
    #[getter]
    fn k(&self) -> usize {
        self.parts.model.k
    }

    /// The resolved scenario, as JSON text.
    #[getter]
    fn scenario_json(&self) -> PyResult<String> {
        serde_json::to_string(self.parts.model.scenario())
            .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
    }

    /// P1.1 at `estimate` (x, y): the WGDOP-optimal K-subset and its WGDOP, m (eqs. 10-13),
    /// with `rbs_per_ap` planned RBs of pilots per AP.
    #[pyo3(signature = (estimate, rbs_per_ap=1))]
    fn select(
        &self,
        py: Python<'_>,
        estimate: &Bound<'_, PyAny>,
        rbs_per_ap: u32,
    ) -> PyResult<(Vec<usize>, f64)> {
        let q = point(py, estimate, "estimate")?;
        self.check_rbs(py, rbs_per_ap)?;
        errors::lib(py, self.select_at(q, rbs_per_ap, &mut Candidates::default()))
    }

    /// P1.1 at each row of `estimates` (shape (n, 2)), off the GIL and on all cores: the
    /// subsets (n, K) and their WGDOP (n,), m. A row with no feasible subset gets −1s and NaN.
    #[pyo3(signature = (estimates, rbs_per_ap=1))]
    fn select_batch<'py>(
        &self,
        py: Python<'py>,
        estimates: PyReadonlyArray2<'py, f64>,
        rbs_per_ap: u32,
    ) -> PyResult<SubsetsAndWgdop<'py>> {
        if estimates.shape()[1] != 2 {
            return Err(errors::bad_input(
                py,
                &isac_study::err!("invalid parameter `estimates`: shape (n, 2) is needed"),
            ));
        }
        let qs: Vec<Point> = {
            let v = estimates.as_array();
            (0..v.nrows()).map(|i| Point::new(v[[i, 0]], v[[i, 1]])).collect()
        };
        if let Some((i, q)) = qs.iter().enumerate().find(|(_, q)| !q.is_finite()) {
            return Err(errors::bad_input(
                py,
                &isac_study::err!(
                    "invalid parameter `estimates`: row {i} = ({}, {}) is not finite",
                    q.x,
                    q.y
                ),
            ));
        }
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

    /// P2 on `reports` (`Report`s or dicts with `ap`, `range_m` or `rss_dbm`, `samples`), as
    /// `isac localize` does it: the estimate, its covariance and error ellipse, the residuals,
    /// the goodness of fit, the feasible region and the next WGDOP-optimal subset, as a dict
    /// (the keys of `isac localize --json`). `region` = (x_min, x_max, y_min, y_max) in metres
    /// bounds the target (default: the APs' bounding box widened by its diagonal); its
    /// warnings are also issued as `UserWarning`s.
    #[pyo3(signature = (reports, previous=None, k=None, *, region=None, fit_false_alarm=None))]
    fn localize(
        &self,
        py: Python<'_>,
        reports: &Bound<'_, PyAny>,
        previous: Option<&Bound<'_, PyAny>>,
        k: Option<usize>,
        region: Option<(f64, f64, f64, f64)>,
        fit_false_alarm: Option<f64>,
    ) -> PyResult<Py<PyAny>> {
        let args = report_args(py, reports, &["ap", "range_m", "rss_dbm", "samples", "variance_m2"])?;
        let mut input_reports = Vec::with_capacity(args.len());
        for (i, arg) in args.into_iter().enumerate() {
            input_reports.push(match arg {
                ReportArg::Report(r) => {
                    if r.toa_range_m.is_some() || r.rms_bandwidth_hz.is_some() {
                        return Err(errors::bad_input(
                            py,
                            &isac::Error::InvalidReport(format!(
                                "reports[{i}]: localize fuses RSS ranges with the paper's weights (as `isac localize`); \
                                 a report with a ToA part goes to a session (EdgeServer.session) instead"
                            ))
                            .into(),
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
                    ap: d.need("ap")?,
                    range_m: d.get("range_m")?,
                    rss_dbm: d.get("rss_dbm")?,
                    samples: d.get("samples")?.unwrap_or(168),
                    variance_m2: d.get("variance_m2")?,
                },
            });
        }
        let previous = previous.filter(|p| !p.is_none()).map(|p| point(py, p, "previous")).transpose()?;
        let input = isac_study::localize::Input {
            aps: self.parts.aps.clone(),
            reports: input_reports,
            k: Some(k.unwrap_or(self.parts.model.k)),
            previous_estimate: previous,
            scenario: self.overrides.clone(),
            region: region.map(|(x_min, x_max, y_min, y_max)| isac_study::localize::Region {
                x_min,
                x_max,
                y_min,
                y_max,
            }),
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
        Ok(PyModule::import(py, "json")?.getattr("loads")?.call1((json,))?.unbind())
    }

    /// A run of Algorithm 1 (or a benchmark) driven one sensing occasion at a time: its
    /// `plan` says which APs sense; `submit` takes their reports. Seeded with (seed, trial,
    /// stream), it draws its random subsets as the Monte Carlo engine does in that trial.
    #[pyo3(signature = (method="proposed", *, seed=1, trial=0, stream=0, j_max=None, rbs_per_ap=1))]
    #[allow(clippy::too_many_arguments)] // the keyword arguments of one Python method
    fn session(
        &self,
        py: Python<'_>,
        method: &str,
        seed: u64,
        trial: u64,
        stream: u64,
        j_max: Option<u32>,
        rbs_per_ap: u32,
    ) -> PyResult<PySession> {
        let m = self::method(py, method, rbs_per_ap)?;
        let j_max = match j_max {
            Some(j) => j,
            None => errors::lib(py, self.parts.model.scenario().frame.j_max())?,
        };
        // the checks of a Monte Carlo point with this method and budget (J_max, the RBs of
        // each occasion, the pilot layout)
        let mut checked = self.parts.model.scenario().clone();
        checked.frame.j_max = Some(j_max);
        errors::lib(py, PointSpec::new(checked, vec![m.clone()]).validate())?;
        let mut rng = trial_rng(seed, stream, trial, Purpose::Server);
        let owner = Owner { parts: self.parts.clone(), method: m };
        let cell =
            SessionCell::try_new(owner, |o| o.parts.server().session(&o.method, j_max, &mut rng, false))
                .map_err(|e| errors::from_library(py, &e))?;
        Ok(PySession { cell, rng })
    }

    fn __repr__(&self) -> String {
        format!("EdgeServer(N={}, k={})", self.parts.aps.len(), self.parts.model.k)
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
}

#[pymethods]
impl Step {
    #[new]
    #[pyo3(signature = (subset, estimate, fused, cost, stop, iteration, converged_at=None, ambiguous=false))]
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
    ) -> Self {
        Step { subset, estimate, fused, cost, stop, iteration, converged_at, ambiguous }
    }

    /// Pickle and copy: the constructor's arguments.
    #[allow(clippy::type_complexity)] // the fields of one Python value class
    fn __getnewargs__(&self) -> (Vec<usize>, (f64, f64), (f64, f64), f64, String, u32, Option<u32>, bool) {
        (
            self.subset.clone(),
            self.estimate,
            self.fused,
            self.cost,
            self.stop.clone(),
            self.iteration,
            self.converged_at,
            self.ambiguous,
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
    }

    fn __repr__(&self) -> String {
        let converged = self.converged_at.map_or("None".to_string(), |c| c.to_string());
        format!(
            "Step(iteration={}, subset={:?}, estimate=({:.4}, {:.4}), converged_at={converged})",
            self.iteration, self.subset, self.estimate.0, self.estimate.1
        )
    }
}

/// A run of a method driven one sensing occasion at a time (`EdgeServer.session`).
#[pyclass(module = "isac._isac", name = "Session")]
pub struct PySession {
    cell: SessionCell,
    rng: TrialRng,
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

    /// Takes the reports of the current plan (one per AP of `plan.subset`), solves P2 and
    /// plans the next occasion; returns the step.
    fn submit(&mut self, py: Python<'_>, reports: &Bound<'_, PyAny>) -> PyResult<Step> {
        let given: Vec<RangeReport> = self::reports(py, reports)?.iter().map(Report::to_lib).collect();
        let rng = &mut self.rng;
        let step = self.cell.with_dependent_mut(|owner, session| -> isac::Result<Option<Step>> {
            let mut world = Given(given);
            let Some(problem) = session.observe(&mut world)? else { return Ok(None) };
            let est = owner.parts.model.estimator.solve(&problem)?;
            session.conclude(est, rng)?;
            let out = session.outcome();
            let last = out.steps.last();
            Ok(last.map(|s| Step {
                subset: s.subset.clone(),
                estimate: (s.estimate.x, s.estimate.y),
                fused: (s.fused.x, s.fused.y),
                cost: est.best.cost,
                stop: format!("{:?}", est.best.stop),
                iteration: out.iterations,
                converged_at: out.converged_at,
                ambiguous: s.ambiguous,
            }))
        });
        errors::lib(py, step)?
            .ok_or_else(|| errors::bad_input(py, &isac_study::err!("submit: the run is over (plan is None)")))
    }

    /// The final estimate so far (x, y), m: the method's fusion of the iterations.
    #[getter]
    fn estimate(&self) -> Option<(f64, f64)> {
        let out = self.cell.borrow_dependent().outcome();
        out.steps.last().map(|s| (s.fused.x, s.fused.y))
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

    /// Every step so far.
    #[getter]
    fn steps(&self) -> Vec<StepTuple> {
        self.cell
            .borrow_dependent()
            .outcome()
            .steps
            .iter()
            .map(|s| (s.subset.clone(), (s.estimate.x, s.estimate.y), (s.fused.x, s.fused.y)))
            .collect()
    }
}

/// Rows of [`PyEdgeServer::select_batch`] per parallel work unit.
const SELECT_CHUNK: usize = 1024;

/// The subsets (n, K) and WGDOPs (n,) of [`PyEdgeServer::select_batch`].
type SubsetsAndWgdop<'py> = (Bound<'py, PyArray2<i64>>, Bound<'py, PyArray1<f64>>);

/// One step of a session as Python sees it: (subset, estimate (x, y) m, fused (x, y) m).
type StepTuple = (Vec<usize>, (f64, f64), (f64, f64));

/// The simulated world of one Monte Carlo trial: the deployment (APs and the target) drawn as
/// the engine draws trial `trial` of `seed`, and the sensing of its scenario.
#[pyclass(module = "isac._isac", name = "World")]
pub struct PyWorld {
    deployment: Deployment,
    sensor: Sensor,
    overrides: toml::Table,
    scenario: Scenario,
    rng: TrialRng,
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
    #[pyo3(signature = (scenario=None, *, seed=1, trial=0, stream=0))]
    fn new(
        py: Python<'_>,
        scenario: Option<&Bound<'_, PyAny>>,
        seed: u64,
        trial: u64,
        stream: u64,
    ) -> PyResult<Self> {
        let table = overrides(py, scenario)?;
        let s = self::scenario(py, &table)?;
        errors::lib(py, s.validate())?;
        let deployment = trial_deployment(&s, seed, stream, trial);
        Ok(PyWorld {
            deployment,
            sensor: Sensor::new(&s),
            overrides: table,
            scenario: s,
            rng: trial_rng(seed, stream, trial, Purpose::World),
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

    /// q, the true target, m (the world knows it; the edge server never sees it).
    #[getter]
    fn target(&self) -> (f64, f64) {
        (self.deployment.target.x, self.deployment.target.y)
    }

    /// Carries out `plan`: one report per AP of its subset, drawn from the world's stream.
    fn sense(&mut self, py: Python<'_>, plan: &Plan) -> PyResult<Vec<Report>> {
        // the plan first (the world checks it too), so that its errors name `plan`; then the
        // pilot layout of its RBs, by the scenario
        let lib_plan = SensingPlan { subset: plan.subset.clone(), rbs_per_ap: plan.rbs_per_ap };
        errors::lib(py, lib_plan.check(self.deployment.aps.len()))?;
        errors::lib(py, self.scenario.validate_pilots(plan.rbs_per_ap))?;
        let mut world = SimulatedWorld::new(&self.deployment, &self.sensor, &mut self.rng);
        let mut out = Vec::new();
        errors::lib(py, world.sense(&lib_plan, &mut out))?;
        Ok(out.iter().map(Report::from_lib).collect())
    }

    /// The edge server of this world: its APs and its scenario's parameters.
    fn edge_server(&self, py: Python<'_>) -> PyResult<PyEdgeServer> {
        PyEdgeServer::build(
            py,
            self.deployment.aps.clone(),
            Some(self.scenario.selection.k),
            self.deployment.axes.clone(),
            self.overrides.clone(),
        )
    }

    fn __repr__(&self) -> String {
        format!(
            "World(N={}, target=({:.3}, {:.3}))",
            self.deployment.aps.len(),
            self.deployment.target.x,
            self.deployment.target.y
        )
    }
}
