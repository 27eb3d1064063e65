//! A track at the edge server in Python (`isac.Tracker`), fed epoch by epoch, and the [`Epoch`]
//! each epoch ends with, in the user's coordinates.

use crate::reports::{Given, Plan, Report, reports};
use crate::server_parts::ServerParts;
use crate::session::{Step, step_of};
use crate::{convert, errors};
use isac::edge_server::Method;
use isac::montecarlo::seeding::TrialRng;
use isac::report::RangeReport;
use isac::tracking::session::{EpochEstimate, TrackSession};
use pyo3::prelude::*;
use self_cell::self_cell;

/// What a track owns: the edge server's parts and its method.
pub(crate) struct TrackOwner {
    pub(crate) parts: ServerParts,
    pub(crate) method: Method,
}

self_cell!(
    pub(crate) struct TrackCell {
        owner: TrackOwner,
        #[covariant]
        dependent: TrackSession,
    }
);

/// A track at the edge server fed epoch by epoch (`EdgeServer.tracker`, docs/tracking.md):
/// each epoch is a run of Algorithm 1 started from the tracker's prediction.
#[pyclass(module = "isac._isac", name = "Tracker")]
pub struct PyTracker {
    pub(crate) cell: TrackCell,
    pub(crate) rng: TrialRng,
    /// Epochs begun.
    pub(crate) epochs: u32,
    /// T_e, s.
    pub(crate) epoch_s: f64,
    /// The open epoch's steps.
    pub(crate) steps: Vec<Step>,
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
