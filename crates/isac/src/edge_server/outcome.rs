//! What a run of a method leaves: one [`Step`] per sensing occasion, the run's [`Outcome`],
//! and on request the full record of each occasion ([`IterationTrace`]).

use super::diagnostics::Diagnostics;
use crate::estimation::Estimate;
use crate::geometry::Point;
use crate::report::{RangeReport, SensingPlan};
use crate::selection::Selection;

/// What the edge server knows after one sensing iteration.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// S^(j), the subnetworks that sensed in this iteration.
    pub subset: Vec<usize>,
    /// The iteration's WLS estimate, m.
    pub estimate: Point,
    /// The method's final estimate if it stopped here (fusion of estimates 1..=j), m.
    pub fused: Point,
    /// The iteration's estimate is ambiguous: another solution fits as well and no earlier
    /// unambiguous estimate tells them apart ([`Estimate::alternative`]).
    pub ambiguous: bool,
    /// The APs whose ranges this iteration's solve excluded or downweighted as blocked
    /// (`estimator.nlos`; with fuse-all an AP may stand for an earlier occasion's report).
    pub excluded: Vec<usize>,
    /// Degenerate events of this iteration (including drawing its subset).
    pub diagnostics: Diagnostics,
}

/// Everything about one iteration, for pictures and debugging (recorded on request).
#[derive(Debug, Clone, PartialEq)]
pub struct IterationTrace {
    /// The plan that was sensed.
    pub plan: SensingPlan,
    /// The reports received.
    pub reports: Vec<RangeReport>,
    /// The WLS solution.
    pub estimate: Estimate,
    /// The next subset chosen by WGDOP, if the method selects.
    pub selection: Option<Selection>,
}

/// How a run of a method ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// q̂*, the final estimate, m.
    pub estimate: Point,
    /// Sensing iterations used.
    pub iterations: u32,
    /// Iteration at which the chosen subset repeated (Algorithm 1's convergence).
    pub converged_at: Option<u32>,
    /// First iteration at which the WGDOP choice returned to the subset of two iterations
    /// before (a two-subset cycle).
    pub cycled_at: Option<u32>,
    /// One entry per iteration.
    pub steps: Vec<Step>,
    /// Degenerate events, summed over the steps.
    pub diagnostics: Diagnostics,
    /// Full per-iteration record (empty unless requested).
    pub trace: Vec<IterationTrace>,
}

impl Outcome {
    /// The outcome this run would have had with budget `j` ≤ J_max (exact when
    /// [`super::Method::truncation_exact`] holds).
    pub fn truncated(&self, j: u32) -> Outcome {
        let used = self.iterations.min(j);
        let mut diagnostics = Diagnostics::default();
        for s in &self.steps[..used as usize] {
            diagnostics.add(&s.diagnostics);
        }
        diagnostics.ambiguous_final =
            self.steps[..used as usize].last().map_or(0, |s| u32::from(s.ambiguous));
        Outcome {
            estimate: self.steps.get(used.saturating_sub(1) as usize).map_or(self.estimate, |s| s.fused),
            iterations: used,
            converged_at: self.converged_at.filter(|&c| c <= j),
            cycled_at: self.cycled_at.filter(|&c| c <= j),
            steps: self.steps[..used as usize].to_vec(),
            diagnostics,
            trace: Vec::new(),
        }
    }
}
