//! What crosses between the world and the edge server in Python: a subnetwork's [`Report`]
//! (from a `Report`, or a dict of its fields with `rss_dbm` in place of `range_m`), and the
//! [`Plan`] of an occasion; and the reports a user submits, handed to a session as a source.

use crate::{convert, errors};
use isac::params::channel::LinkBudget;
use isac::report::{
    AoaReport, DopplerReport, EchoFeatures, RangeReport, RangeSource, SensingPlan, ToaReport,
};
use isac::units::dbm_to_watts;
use pyo3::prelude::*;
use pyo3::types::PyDict;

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
    /// The variance the multipath near the first path adds to the range, m², from the two
    /// features (`estimator.toa_variance = "multipath"` adds it; absent: 0).
    #[pyo3(get)]
    pub multipath_variance_m2: Option<f64>,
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
        first_path_ratio=None, delay_spread_s=None, multipath_variance_m2=None, range_rate_mps=None,
        range_rate_var_m2s2=None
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
        multipath_variance_m2: Option<&Bound<'_, PyAny>>,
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
            multipath_variance_m2: real(multipath_variance_m2, "multipath_variance_m2")?,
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
            (Some(r), Some(ds)) => {
                let mp = self
                    .multipath_variance_m2
                    .map_or(String::new(), |v| format!(", multipath_variance_m2={v}"));
                format!(", first_path_ratio={r}, delay_spread_s={ds}{mp}")
            }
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
        kw.set_item("multipath_variance_m2", self.multipath_variance_m2)?;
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
                _ if self.multipath_variance_m2.is_some() && self.first_path_ratio.is_none() => {
                    "first_path_ratio` and `delay_spread_s"
                }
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

    pub(crate) fn from_lib(r: &RangeReport) -> Self {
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
            multipath_variance_m2: r.features.map(|f| f.multipath_variance_m2),
            range_rate_mps: r.doppler.map(|d| d.range_rate_mps),
            range_rate_var_m2s2: r.doppler.map(|d| d.variance_m2s2),
        }
    }

    pub(crate) fn to_lib(&self) -> RangeReport {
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
                (Some(first_path_ratio), Some(delay_spread_s)) => Some(EchoFeatures {
                    first_path_ratio,
                    delay_spread_s,
                    multipath_variance_m2: self.multipath_variance_m2.unwrap_or(0.0),
                }),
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
pub(crate) enum ReportArg<'py> {
    Report(Report),
    Dict(ReportDict<'py>),
}

/// A report given as a dict: item `i` of its argument.
pub(crate) struct ReportDict<'py> {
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
    pub(crate) fn count(&self, key: &str, max: u64) -> PyResult<Option<u64>> {
        let py = self.d.py();
        self.item(key)?
            .map(|v| convert::count(&v, &self.name(key), max).map_err(|b| b.report(py)))
            .transpose()
    }

    /// A real field.
    pub(crate) fn real(&self, key: &str) -> PyResult<Option<f64>> {
        let py = self.d.py();
        self.item(key)?.map(|v| convert::real(&v, &self.name(key)).map_err(|b| b.report(py))).transpose()
    }

    /// A flag field.
    fn flag(&self, key: &str) -> PyResult<Option<bool>> {
        let py = self.d.py();
        self.item(key)?.map(|v| convert::flag(&v, &self.name(key)).map_err(|b| b.report(py))).transpose()
    }

    /// The AP of the report, which must be present.
    pub(crate) fn ap(&self) -> PyResult<usize> {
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
pub(crate) const DEFAULT_SAMPLES: u64 = 168;

/// The items of a `reports` argument (`Report`s, or dicts with only `allowed` keys: a
/// misspelt key is an error, not a silent default).
pub(crate) fn report_args<'py>(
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
pub(crate) fn reports(py: Python<'_>, obj: &Bound<'_, PyAny>, link: &LinkBudget) -> PyResult<Vec<Report>> {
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
        "multipath_variance_m2",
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
                multipath_variance_m2: d.real("multipath_variance_m2")?,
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

/// The reports a user submits for a plan: a `RangeSource` that hands them over, after
/// checking that they answer the plan (each of its APs once).
pub(crate) struct Given(pub Vec<RangeReport>);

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
