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

/// LOS-aware selection (`selection.los_aware`): what weighs a candidate's information.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum LosAware {
    /// The paper's selection.
    #[default]
    Off,
    /// P_LOS(d̃) of the hall's law (TR 38.901 Table 7.4.2-1).
    Law,
    /// The visibility predicted on the floor plan from the estimate and its covariance.
    Map,
}

impl LosAware {
    /// As in scenario files: `false`, `true` or `"map"`.
    pub fn name(self) -> &'static str {
        match self {
            LosAware::Off => "false",
            LosAware::Law => "true",
            LosAware::Map => "map",
        }
    }

    /// Any LOS-aware selection.
    pub fn is_on(self) -> bool {
        self != LosAware::Off
    }
}

impl Serialize for LosAware {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match self {
            LosAware::Off => s.serialize_bool(false),
            LosAware::Law => s.serialize_bool(true),
            LosAware::Map => s.serialize_str("map"),
        }
    }
}

impl<'de> Deserialize<'de> for LosAware {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            Bool(bool),
            Name(String),
        }
        match Raw::deserialize(d)? {
            Raw::Bool(false) => Ok(LosAware::Off),
            Raw::Bool(true) => Ok(LosAware::Law),
            Raw::Name(n) => match n.as_str() {
                "off" => Ok(LosAware::Off),
                "law" => Ok(LosAware::Law),
                "map" => Ok(LosAware::Map),
                other => Err(serde::de::Error::custom(format!(
                    "unknown selection.los_aware `{other}`: expected false, true, \"law\" or \"map\""
                ))),
            },
        }
    }
}

/// The first occasion's subset S^(0) (`selection.first`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FirstSubset {
    /// A random feasible subset (the paper's).
    #[default]
    Random,
    /// The K APs that see the most free floor on the floor plan (greedy; docs/hall.md).
    Coverage,
    /// The WGDOP choice at the true position: a bound for studies, never a method.
    Truth,
}

impl FirstSubset {
    /// Lower-case name, as in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            FirstSubset::Random => "random",
            FirstSubset::Coverage => "coverage",
            FirstSubset::Truth => "truth",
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
    /// LOS-aware selection in a factory hall (docs/factory.md, docs/hall.md): `true` (or
    /// `"law"`) weighs each candidate's information by P_LOS(d̃) (the edge server is assumed to
    /// know the hall's law); `"map"` by its visibility from the estimate predicted on the floor
    /// plan (the share of the estimate's 1-σ and 2-σ ellipses that sees the AP; needs a hall
    /// with machines). Either avoids the APs whose ranges were excluded earlier in the run.
    /// `false` (or `"off"`): the paper's selection. Needs `channel.fading = "inf"`.
    pub los_aware: LosAware,
    /// How the first occasion's subset S^(0) is chosen: the paper's random subset
    /// (`"random"`); with a floor plan at the edge server (`"coverage"`, docs/hall.md) the K
    /// APs that together see the most of the free floor, greedily; or (`"truth"`, a bound and
    /// never a method) the WGDOP choice at the true position, which only a simulation knows.
    pub first: FirstSubset,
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
            los_aware: LosAware::Off,
            first: FirstSubset::Random,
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
