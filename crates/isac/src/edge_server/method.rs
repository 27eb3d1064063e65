//! The paper's localisation methods (Section IV): the proposed Algorithm 1 and Benchmarks 1-3,
//! each a choice of how it plans its subsets ([`Planning`]), where its WLS starts
//! ([`Method::warm_start`]) and how its occasions' estimates make the final one
//! ([`OccasionFusion`]).

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// How the subnetworks of each iteration are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Planning {
    /// Algorithm 1: a random S^(0), then the WGDOP argmin (P1.1) at the current estimate;
    /// stop when the chosen subset repeats.
    Wgdop,
    /// A new uniformly random subset every iteration, for all J_max iterations (Benchmarks 2, 3).
    RandomEachIteration,
    /// One random subset sensed once with all J_max·ρ RBs in one occasion (Benchmark 1).
    SingleShot,
}

/// Which occasions' estimates make a method's final estimate (the method's `fusion`); which
/// reports enter each occasion's solve is [`crate::params::ReportFusion`] (`estimator.fuse`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OccasionFusion {
    /// The last estimate (Algorithm 1).
    Last,
    /// The mean of all intermediate estimates (Benchmarks 2, 3).
    MeanOfIterations,
}

/// A localisation method: the proposed algorithm or a benchmark (Section IV).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Method {
    /// Name used in tables and plots.
    pub label: String,
    /// Subset planning.
    pub planning: Planning,
    /// Combination of intermediate estimates.
    pub fusion: OccasionFusion,
    /// Start the WLS only from the previous intermediate estimate (Benchmark 3); the first
    /// iteration uses the estimator's default.
    pub warm_start: bool,
    /// ρ/K, RBs per sensing subnetwork per iteration (ρ = K: 1; ρ = 2K: 2).
    pub rbs_per_ap: u32,
}

impl Method {
    /// The proposed method (Algorithm 1) with ρ = `rbs_per_ap`·K.
    pub fn proposed(rbs_per_ap: u32) -> Self {
        let label = match rbs_per_ap {
            1 => "Proposed (rho = K)".to_string(),
            r => format!("Proposed (rho = {r}K)"),
        };
        Method {
            label,
            planning: Planning::Wgdop,
            fusion: OccasionFusion::Last,
            warm_start: false,
            rbs_per_ap,
        }
    }

    /// Benchmark 1: one random subset, one iteration with J_max·ρ RBs.
    pub fn benchmark1() -> Self {
        Method {
            label: "Benchmark 1".into(),
            planning: Planning::SingleShot,
            fusion: OccasionFusion::Last,
            warm_start: false,
            rbs_per_ap: 1,
        }
    }

    /// Benchmark 2: a random subset every iteration, ρ = K, mean of the intermediate estimates.
    pub fn benchmark2() -> Self {
        Method {
            label: "Benchmark 2".into(),
            planning: Planning::RandomEachIteration,
            fusion: OccasionFusion::MeanOfIterations,
            warm_start: false,
            rbs_per_ap: 1,
        }
    }

    /// Benchmark 3: Benchmark 2 with the WLS started from the previous intermediate estimate.
    pub fn benchmark3() -> Self {
        Method { label: "Benchmark 3".into(), warm_start: true, ..Method::benchmark2() }
    }

    /// The five curves of Fig. 3.
    pub fn paper_fig3() -> Vec<Method> {
        vec![
            Method::proposed(1),
            Method::proposed(2),
            Method::benchmark1(),
            Method::benchmark2(),
            Method::benchmark3(),
        ]
    }

    /// RBs given to each sensing subnetwork in each sensing occasion.
    pub fn rbs_per_occasion(&self, j_max: u32) -> u32 {
        match self.planning {
            Planning::SingleShot => self.rbs_per_ap.saturating_mul(j_max),
            _ => self.rbs_per_ap,
        }
    }

    /// Sensing occasions the method may use.
    pub fn max_occasions(&self, j_max: u32) -> u32 {
        match self.planning {
            Planning::SingleShot => 1,
            _ => j_max,
        }
    }

    /// Whether a run with budget J_max, truncated after J iterations, is identical to a run
    /// with budget J (true unless J_max changes the sensing itself, as in Benchmark 1).
    pub fn truncation_exact(&self) -> bool {
        self.planning != Planning::SingleShot
    }

    /// Checks the method against K and the resource grid.
    pub fn validate(&self, k: usize, rbs_available: u64) -> Result<()> {
        if self.rbs_per_ap == 0 {
            return Err(Error::invalid("method.rbs_per_ap", 0, "must be >= 1"));
        }
        let rho = k as u64 * self.rbs_per_ap as u64;
        if rho > rbs_available {
            return Err(Error::invalid(
                "method.rbs_per_ap",
                self.rbs_per_ap,
                format!(
                    "rho = K * rbs_per_ap = {rho} RBs exceed the {rbs_available} RBs of one sensing period"
                ),
            ));
        }
        Ok(())
    }
}
