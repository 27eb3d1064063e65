//! A run of a method in Python (`isac.Session`), driven one sensing occasion at a time, and the
//! [`Step`] each occasion makes, in the user's coordinates.

use crate::errors;
use crate::reports::Plan;
use crate::reports::{Given, Report, reports};
use crate::server_parts::ServerParts;
use isac::edge_server::{Method, Session};
use isac::montecarlo::seeding::TrialRng;
use isac::report::RangeReport;
use pyo3::prelude::*;
use self_cell::self_cell;

/// What a session owns: the edge server's parts and its method.
pub(crate) struct Owner {
    pub(crate) parts: ServerParts,
    pub(crate) method: Method,
}

self_cell!(
    pub(crate) struct SessionCell {
        owner: Owner,
        #[covariant]
        dependent: Session,
    }
);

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
    pub(crate) cell: SessionCell,
    pub(crate) rng: TrialRng,
    /// Every step so far, in the user's frame.
    pub(crate) steps: Vec<Step>,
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
pub(crate) fn step_of(
    parts: &ServerParts,
    out: &isac::edge_server::Outcome,
    est: &isac::estimation::Estimate,
) -> Option<Step> {
    out.steps.last().map(|s| Step {
        subset: s.subset.clone(),
        on_boundary: parts.region.on_boundary(parts.region.from_local(s.estimate)),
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
