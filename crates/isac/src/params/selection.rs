//! Selection parameters (P1.1, eqs. 10-13): K, the selector and the full-rank tolerance.

use crate::error::{Result, check};
use serde::{Deserialize, Serialize};

/// Which algorithm solves P1.1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SelectorKind {
    /// Exact branch-and-bound (same subset as exhaustive search, without enumerating).
    BranchAndBound,
    /// Exhaustive search over all C(N, K) subsets (the paper's method, the reference).
    Exhaustive,
    /// Baseline: the K subnetworks nearest to the estimate (ties by index).
    Nearest,
    /// Baseline: K times, add the subnetwork that lowers the criterion most.
    Greedy,
}

impl SelectorKind {
    /// Lower-case name, as in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            SelectorKind::BranchAndBound => "branch_and_bound",
            SelectorKind::Exhaustive => "exhaustive",
            SelectorKind::Nearest => "nearest",
            SelectorKind::Greedy => "greedy",
        }
    }
}

/// Subset selection (P1.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SelectionParams {
    /// K, subnetworks sensing per iteration: K ≥ 3 for ranges alone, K ≥ 1 with angles
    /// (`sensing.ranging = "rss_aoa" | "toa_aoa"`). Paper: 3 (and 4 in Fig. 5).
    pub k: usize,
    /// Algorithm for P1.1.
    pub selector: SelectorKind,
    /// Relative tolerance of the full-rank constraint (eq. 13): a subset is feasible when
    /// det(HᵀWH) > tol · Σ_{i<j} w_i w_j, i.e. its weighted mean sin² of pair angles exceeds tol.
    pub full_rank_rel_tol: f64,
    /// LOS-aware selection in a factory hall (docs/factory.md): each candidate's information
    /// is P_LOS(d̃)·J(d̃) (the edge server is assumed to know the hall's law), and the APs whose
    /// ranges were excluded earlier in the run are avoided. Needs `channel.fading = "inf"`.
    pub los_aware: bool,
    /// With `estimator.toa_variance = "multipath"`: an AP that has reported is weighed in the
    /// next selections by the multipath variance of its latest report besides the bound (the
    /// others by the bound alone). Off by default: it steers the selection from the near APs
    /// whose echoes show multipath to the far and unreported ones, which in a drawn hall are
    /// more often blocked (docs/factory.md measures it).
    pub reported_multipath: bool,
}

impl Default for SelectionParams {
    fn default() -> Self {
        SelectionParams {
            k: 3,
            selector: SelectorKind::BranchAndBound,
            full_rank_rel_tol: 1e-12,
            los_aware: false,
            reported_multipath: false,
        }
    }
}

impl SelectionParams {
    /// Checks the selection parameters on their own; errors name the parameter
    /// (`selection.…`). (K against N and the ranging is the scenario's check.)
    pub fn validate(&self) -> Result<()> {
        check::unit_open("selection.full_rank_rel_tol", self.full_rank_rel_tol)
    }
}

/// C(n, k) as a float (exact up to 2⁵³): the size of the search space of P1.1.
pub fn binomial(n: u64, k: u64) -> f64 {
    if k > n {
        return 0.0;
    }
    let k = k.min(n - k);
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}
