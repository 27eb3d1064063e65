//! The edge server as a component (`isac.EdgeServer`): the library's edge server of a scenario
//! over the user's APs, in the coordinates of its feasible region; P1.1 and P2 on demand, and
//! the sessions and trackers it starts.

use crate::args::{count_arg, method, overrides, point, points, region_arg, scenario, trial_key};
use crate::reports::{DEFAULT_SAMPLES, ReportArg, report_args};
use crate::server_parts::ServerParts;
use crate::session::{Owner, PySession, SessionCell};
use crate::tracker::{PyTracker, TrackCell, TrackOwner};
use crate::{convert, errors};
use isac::edge_server::{Method, ServerModel};
use isac::geometry::Point;
use isac::montecarlo::PointSpec;
use isac::montecarlo::seeding::{Purpose, TrialRng, trial_rng};
use isac::scenario::Scenario;
use isac::selection::Candidates;
use isac::tracking::session::TrackSession;
use isac::tracking::tracker::TrackerModel;
use isac_study::region::Region;
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

/// The edge server: subset selection (P1.1) and WLS fusion (P2) over the reports of APs at
/// known positions, with the parameters of a scenario (the paper's by default).
#[pyclass(module = "isac._isac", name = "EdgeServer", frozen)]
pub struct PyEdgeServer {
    pub(crate) parts: ServerParts,
    pub(crate) overrides: toml::Table,
    /// The region the user gave (`region=`), if any.
    pub(crate) given_region: Option<Region>,
    /// The resolved scenario, as given (the model's has the region's size as its area).
    pub(crate) scenario: Scenario,
    /// The hall's machines the user gave (`hall=`), in the user's coordinates.
    pub(crate) hall: Option<Vec<[f64; 5]>>,
}

impl PyEdgeServer {
    pub(crate) fn build(
        py: Python<'_>,
        aps: Vec<Point>,
        k: Option<usize>,
        axes: Vec<f64>,
        table: toml::Table,
        given_region: Option<Region>,
        hall: Option<Vec<[f64; 5]>>,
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
            isac_study::region::feasible_region(given_region, &table, &scenario, &aps)
                .map_err(|e| errors::bad_input(py, &e))?;
        // the estimator's box is [0, w] × [0, h]: the region, moved to the origin
        let mut local = region.local_scenario(&scenario);
        // the hall's floor plan (docs/hall.md), in the region's coordinates: the boxes the edge
        // server is given, as channel.machines of a plan
        if let Some(rows) = &hall {
            let (dx, dy) = (region.x_min, region.y_min);
            local.channel.hall_layout = isac::params::HallLayout::Plan;
            local.channel.machine_size_m = None;
            local.channel.hall_plan = None;
            local.channel.machines =
                rows.iter().map(|r| [r[0] - dx, r[1] - dy, r[2] - dx, r[3] - dy, r[4]]).collect();
        }
        let model = errors::lib(py, ServerModel::new(&local))?;
        errors::lib(py, model.check_aps(&aps, &axes))?;
        let plan = errors::lib(py, local.floor_plan())?;
        let local_aps = aps.iter().map(|&p| region.to_local(p)).collect();
        let parts = ServerParts { model, aps, local_aps, axes, region, region_source, plan };
        Ok(PyEdgeServer { parts, overrides: table, given_region, scenario, hall })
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

/// Rows of [`PyEdgeServer::select_batch`] per parallel work unit.
pub(crate) const SELECT_CHUNK: usize = 1024;

/// The subsets (n, K) and WGDOPs (n,) of [`PyEdgeServer::select_batch`].
pub(crate) type SubsetsAndWgdop<'py> = (Bound<'py, PyArray2<i64>>, Bound<'py, PyArray1<f64>>);

#[pymethods]
impl PyEdgeServer {
    #[new]
    #[pyo3(signature = (aps, k=None, *, scenario=None, axes=None, region=None, hall=None))]
    fn new(
        py: Python<'_>,
        aps: &Bound<'_, PyAny>,
        k: Option<&Bound<'_, PyAny>>,
        scenario: Option<&Bound<'_, PyAny>>,
        axes: Option<&Bound<'_, PyAny>>,
        region: Option<&Bound<'_, PyAny>>,
        hall: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let hall = match hall.filter(|h| !h.is_none()) {
            Some(h) => Some(convert::boxes(h, "hall").map_err(|b| b.param(py))?),
            None => None,
        };
        let aps = points(py, aps, "aps")?;
        let k = count_arg(py, k, "k", convert::count_usize)?;
        let axes = match axes.filter(|a| !a.is_none()) {
            Some(a) => convert::reals(a, "axes").map_err(|b| b.param(py))?,
            None => Vec::new(),
        };
        let region = region_arg(py, region)?;
        let table = overrides(py, scenario)?;
        PyEdgeServer::build(py, aps, k, axes, table, region, hall)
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
        kw.set_item(
            "hall",
            self.hall.clone().map(|rows| rows.into_iter().map(|r| r.to_vec()).collect::<Vec<_>>()),
        )?;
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
            // localize takes the paper's RSS weights, an edge server with a hall an InF scenario
            hall: None,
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
