//! The simulated world of one Monte Carlo trial in Python (`isac.World`): its deployment, its
//! sensing and the target's motion on the world's clock.

use crate::args::{overrides, scenario, trial_key};
use crate::edge_server::PyEdgeServer;
use crate::reports::{Plan, Report};
use crate::{convert, errors};
use isac::deployment::Deployment;
use isac::montecarlo::seeding::{Purpose, TrialRng, trial_rng};
use isac::montecarlo::trial_deployment;
use isac::report::{RangeSource, SensingPlan};
use isac::scenario::Scenario;
use isac::sensing::{Sensor, SimulatedWorld};
use isac::tracking::motion::{Motion, Trajectory};
use isac_study::region::Region;
use numpy::PyArray2;
use pyo3::prelude::*;

/// One AP's echo as CSI: a complex array (antennas, pilot subcarriers, symbols).
type Echo<'py> = Bound<'py, numpy::PyArray3<numpy::Complex64>>;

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
        let deployment = errors::lib(py, trial_deployment(&s, seed, stream, trial))?;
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
        // in a hall with machines the target drives around them (as in the engine's tracks)
        let trajectory = match &deployment.hall {
            Some(plan) => trajectory.avoiding(plan.clone(), deployment.heights_m.1),
            None => trajectory,
        };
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

    /// The hall's machines, m, shape (B, 5): rows `[x_min, y_min, x_max, y_max, height]` of the
    /// boxes of a hall with machines (`channel.hall_layout = "drawn"` or `"plan"`, docs/hall.md);
    /// shape (0, 5) in a hall without machines. A factory's floor plan: the edge server may be
    /// given it (it never sees the target).
    #[getter]
    fn hall<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<[f64; 5]> = self
            .deployment
            .hall
            .as_ref()
            .map(|p| p.machines().iter().map(|m| m.row()).collect())
            .unwrap_or_default();
        let flat: Vec<f64> = rows.iter().flatten().copied().collect();
        numpy::ndarray::Array2::from_shape_vec((rows.len(), 5), flat)
            .map(|a| PyArray2::from_owned_array(py, a))
            .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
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

    /// `sense(plan)`, with each report's echo: (reports, echoes), the echo of report i a
    /// complex array of shape (M, n, L) — the REs the AP received on its pilots, the pilot
    /// symbols removed (docs/csi.md) — that `Sensor(scenario).report(echo, rbs=plan.rbs_per_ap,
    /// ap=…, axis_rad=axes[ap])` turns back into the same report, bit for bit. The world draws
    /// the same as `sense`; it needs `sensing.sampler = "symbols"` (or `sensing.doppler`).
    fn echo<'py>(&mut self, py: Python<'py>, plan: &Plan) -> PyResult<(Vec<Report>, Vec<Echo<'py>>)> {
        let lib_plan = SensingPlan { subset: plan.subset.clone(), rbs_per_ap: plan.rbs_per_ap };
        errors::lib(py, lib_plan.check(self.deployment.aps.len()))?;
        errors::lib(py, self.scenario.validate_pilots(plan.rbs_per_ap))?;
        let mut world = SimulatedWorld::new(&self.deployment, &self.sensor, &mut self.rng);
        errors::lib(py, world.keep_echoes(true))?;
        world.move_target(self.trajectory.state.position);
        world.set_velocity(self.trajectory.state.velocity);
        let mut out = Vec::new();
        errors::lib(py, world.sense(&lib_plan, &mut out))?;
        let echoes = world
            .take_echoes()
            .into_iter()
            .map(|c| {
                numpy::ndarray::Array3::from_shape_vec((c.antennas, c.subcarriers, c.symbols as usize), c.y)
                    .map(|a| numpy::PyArray3::from_owned_array(py, a))
                    .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
            })
            .collect::<PyResult<Vec<_>>>()?;
        Ok((out.iter().map(Report::from_lib).collect(), echoes))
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
            // a hall with machines: its floor plan, which a map-aware option consults
            self.deployment.hall.as_ref().map(|p| p.machines().iter().map(|m| m.row()).collect()),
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
