//! The AP's sensing as a component in Python (`isac.Sensor`, docs/csi.md): a report from an
//! echo's CSI on a numpy array.

use crate::args::{overrides, scenario};
use crate::reports::Report;
use crate::{convert, errors};
use isac::montecarlo::seeding::{Purpose, TrialRng, trial_rng};
use isac::scenario::Scenario;
use isac::sensing::csi::{Csi, PropagationPath};
use isac::sensing::{EchoScratch, Sensor};
use numpy::{Complex64, PyArray1, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;

/// The sensing receiver of every AP of a scenario (its link budget, pilots, estimators).
#[pyclass(module = "isac._isac", name = "Sensor")]
pub struct PySensor {
    sensor: Sensor,
    scenario: Scenario,
}

/// The RBs argument (default 1): a count of at least 1 whose pilot layout the scenario admits.
fn rbs_of(py: Python<'_>, scenario: &Scenario, rbs: Option<&Bound<'_, PyAny>>) -> PyResult<u32> {
    let Some(rbs) = rbs else { return Ok(1) };
    let rbs = convert::count_u32(rbs, "rbs").map_err(|b| b.param(py))?;
    errors::lib(py, scenario.validate_pilots(rbs))?;
    Ok(rbs)
}

#[pymethods]
impl PySensor {
    #[new]
    #[pyo3(signature = (scenario=None))]
    fn new(py: Python<'_>, scenario: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let table = overrides(py, scenario)?;
        let s = self::scenario(py, &table)?;
        errors::lib(py, s.validate())?;
        Ok(PySensor { sensor: Sensor::new(&s), scenario: s })
    }

    /// (M, n, L): the shape of the CSI of one AP with `rbs` RBs — receive antennas, pilot
    /// subcarriers, pilot symbols per subcarrier.
    #[pyo3(signature = (rbs=None))]
    fn shape(&self, py: Python<'_>, rbs: Option<&Bound<'_, PyAny>>) -> PyResult<(usize, usize, u32)> {
        let rbs = rbs_of(py, &self.scenario, rbs)?;
        let layout = errors::lib(py, self.sensor.layout(rbs))?;
        Ok((self.sensor.antennas as usize, layout.subcarriers as usize, layout.symbols))
    }

    /// f_k, the pilot subcarriers' offsets from the carrier's centre for `rbs` RBs, Hz (the
    /// order of the CSI's second axis).
    #[pyo3(signature = (rbs=None))]
    fn pilot_frequencies_hz<'py>(
        &self,
        py: Python<'py>,
        rbs: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let rbs = rbs_of(py, &self.scenario, rbs)?;
        Ok(PyArray1::from_vec(py, errors::lib(py, self.sensor.pilot_frequencies_hz(rbs))?))
    }

    /// σ², the scenario's noise variance per RE, W (the default of `report`'s `noise_w`).
    #[getter]
    fn noise_w(&self) -> f64 {
        self.sensor.link.noise_w
    }

    /// The report AP `ap` sends from `csi`, the REs of its pilots with the pilot symbols
    /// removed: a complex array of shape `shape(rbs)` = (M, n, L), √W; `noise_w` its noise
    /// variance per RE (W; default the scenario's); `axis_rad` its array's axis (rad).
    #[pyo3(signature = (csi, *, rbs=None, noise_w=None, ap=None, axis_rad=None))]
    fn report(
        &self,
        py: Python<'_>,
        csi: &Bound<'_, PyAny>,
        rbs: Option<&Bound<'_, PyAny>>,
        noise_w: Option<&Bound<'_, PyAny>>,
        ap: Option<&Bound<'_, PyAny>>,
        axis_rad: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Report> {
        let rbs = rbs_of(py, &self.scenario, rbs)?;
        let noise_w = match noise_w {
            Some(n) => convert::real(n, "noise_w").map_err(|b| b.param(py))?,
            None => self.sensor.link.noise_w,
        };
        let ap = match ap {
            Some(a) => convert::count(a, "ap", u64::from(u32::MAX)).map_err(|b| b.param(py))? as usize,
            None => 0,
        };
        let axis_rad = match axis_rad {
            Some(a) => convert::real(a, "axis_rad").map_err(|b| b.param(py))?,
            None => 0.0,
        };
        // any array-like of complex numbers, as numpy converts it
        let array = py.import("numpy")?.call_method1("asarray", (csi, "complex128"));
        let array = array.map_err(|e| {
            errors::bad_input(
                py,
                &isac_study::err!("invalid parameter `csi`: not an array of complex numbers ({e})"),
            )
        })?;
        let Ok(view) = array.extract::<PyReadonlyArray3<'_, Complex64>>() else {
            let ndim: usize = array.getattr("ndim")?.extract()?;
            return Err(errors::bad_input(
                py,
                &isac_study::err!(
                    "invalid parameter `csi`: an array of shape (antennas, pilot subcarriers, symbols) is needed, \
                     got {ndim} dimension(s)"
                ),
            ));
        };
        let shape = view.shape();
        let (m, n, l) = (shape[0], shape[1], shape[2]);
        let y: Vec<Complex64> = view.as_array().iter().copied().collect();
        let csi =
            Csi { y, antennas: m, subcarriers: n, symbols: u32::try_from(l).unwrap_or(u32::MAX), noise_w };
        let sensor = &self.sensor;
        let report = py.detach(|| sensor.sense_csi(ap, &csi, rbs, axis_rad, &mut EchoScratch::default()));
        Ok(Report::from_lib(&errors::lib(py, report)?))
    }

    /// The CSI of the echo of a point target over given propagation paths (one way, as a ray
    /// tracer gives them; docs/csi.md): `delay_s` (s), `gain` (complex, at the carrier) and
    /// `azimuth_rad` (their direction at the AP, rad; read only with an array), one entry per
    /// path; a complex array of shape `shape(rbs)`. With `seed` the noise CN(0, σ²) is drawn
    /// from it (the same seed, the same array), without it the echo is noise-free.
    #[pyo3(signature = (delay_s, gain, azimuth_rad=None, *, rbs=None, axis_rad=None, doppler_hz=None, seed=None))]
    #[allow(clippy::too_many_arguments)] // the keyword arguments of `Sensor.echo_from_paths`
    fn echo_from_paths<'py>(
        &self,
        py: Python<'py>,
        delay_s: &Bound<'_, PyAny>,
        gain: &Bound<'_, PyAny>,
        azimuth_rad: Option<&Bound<'_, PyAny>>,
        rbs: Option<&Bound<'_, PyAny>>,
        axis_rad: Option<&Bound<'_, PyAny>>,
        doppler_hz: Option<&Bound<'_, PyAny>>,
        seed: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Bound<'py, numpy::PyArray3<Complex64>>> {
        let rbs = rbs_of(py, &self.scenario, rbs)?;
        let real = |o: Option<&Bound<'_, PyAny>>, name: &str| -> PyResult<f64> {
            o.map_or(Ok(0.0), |o| convert::real(o, name).map_err(|b| b.param(py)))
        };
        let (axis_rad, doppler_hz) = (real(axis_rad, "axis_rad")?, real(doppler_hz, "doppler_hz")?);
        let delays = convert::reals(delay_s, "delay_s").map_err(|b| b.param(py))?;
        let gains = py.import("numpy")?.call_method1("asarray", (gain, "complex128")).map_err(|e| {
            errors::bad_input(py, &isac_study::err!("invalid parameter `gain`: not complex numbers ({e})"))
        })?;
        let gains: Vec<Complex64> =
            match gains.call_method0("ravel")?.extract::<numpy::PyReadonlyArray1<'_, Complex64>>() {
                Ok(a) => a.as_array().to_vec(),
                Err(_) => {
                    return Err(errors::bad_input(
                        py,
                        &isac_study::err!("invalid parameter `gain`: complex numbers"),
                    ));
                }
            };
        let azimuths = match azimuth_rad {
            Some(a) => convert::reals(a, "azimuth_rad").map_err(|b| b.param(py))?,
            None => vec![0.0; delays.len()],
        };
        if gains.len() != delays.len() || azimuths.len() != delays.len() {
            return Err(errors::bad_input(
                py,
                &isac_study::err!(
                    "invalid parameter `gain` / `azimuth_rad`: {} gain(s) and {} azimuth(s) for {} delay(s): one each per path",
                    gains.len(),
                    azimuths.len(),
                    delays.len()
                ),
            ));
        }
        let paths: Vec<PropagationPath> = delays
            .iter()
            .zip(&gains)
            .zip(&azimuths)
            .map(|((&delay_s, &gain), &azimuth_rad)| PropagationPath { delay_s, gain, azimuth_rad })
            .collect();
        let seed = seed
            .filter(|o| !o.is_none())
            .map(|o| convert::count(o, "seed", u64::MAX).map_err(|b| b.param(py)))
            .transpose()?;
        let sensor = &self.sensor;
        let csi = py.detach(|| match seed {
            Some(seed) => {
                let mut rng = trial_rng(seed, 0, 0, Purpose::World);
                sensor.echo_from_paths(&paths, rbs, axis_rad, doppler_hz, Some(&mut rng))
            }
            None => sensor.echo_from_paths::<TrialRng>(&paths, rbs, axis_rad, doppler_hz, None),
        });
        let csi = errors::lib(py, csi)?;
        numpy::ndarray::Array3::from_shape_vec((csi.antennas, csi.subcarriers, csi.symbols as usize), csi.y)
            .map(|a| numpy::PyArray3::from_owned_array(py, a))
            .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
    }

    fn __repr__(&self) -> String {
        format!(
            "Sensor(ranging={:?}, antennas={}, pilots={:?})",
            self.scenario.sensing.ranging.name(),
            self.sensor.antennas,
            format!("{:?}", self.sensor.pilots).to_lowercase()
        )
    }
}
