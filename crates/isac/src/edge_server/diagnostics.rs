//! The edge server's counts of the degenerate events of a run: what it knows happened, from
//! the reports and its own solves (handled, never hidden). What only the world knows about the
//! same run (which links were blocked, which ranges were outliers) the Monte Carlo engine
//! counts beside it ([`crate::montecarlo::counts`]).

use serde::{Deserialize, Serialize};

/// Counts of degenerate events in one run, as the edge server sees them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Diagnostics {
    /// Range reports whose RSS estimate was noise-dominated (P̂ ≤ 0) and floored.
    pub floored_reports: u32,
    /// Gauss-Newton starts that ended on a singular HᵀWH.
    pub singular_starts: u32,
    /// WLS solutions whose winning start did not converge within I_max.
    pub wls_not_converged: u32,
    /// Selections with no feasible subset (the run stopped there).
    pub no_feasible_subset: u32,
    /// Random subsets redrawn because their APs were collinear.
    pub collinear_redraws: u32,
    /// Estimates (one per iteration) that another solution fitted as well and nothing
    /// resolved: the mirror of a linear array (docs/angles.md).
    pub ambiguous_estimates: u32,
    /// Runs whose final estimate is ambiguous (0 or 1 per run).
    pub ambiguous_final: u32,
    /// Ranges the edge server excluded or downweighted as blocked (`estimator.nlos`,
    /// `estimator.los_ratio_min`): the screen's and the residual test's exclusions, Huber's
    /// and Tukey's residuals beyond c.
    pub excluded_reports: u32,
}

impl Diagnostics {
    /// Adds another run's counts.
    pub fn add(&mut self, o: &Diagnostics) {
        self.floored_reports += o.floored_reports;
        self.singular_starts += o.singular_starts;
        self.wls_not_converged += o.wls_not_converged;
        self.no_feasible_subset += o.no_feasible_subset;
        self.collinear_redraws += o.collinear_redraws;
        self.ambiguous_estimates += o.ambiguous_estimates;
        self.ambiguous_final += o.ambiguous_final;
        self.excluded_reports += o.excluded_reports;
    }
}
