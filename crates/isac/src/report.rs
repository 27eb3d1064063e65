//! What crosses between the world and the edge server — the only vocabulary both share.
//!
//! The edge server sends a [`SensingPlan`] (which subnetworks sense, with how many RBs each);
//! the world answers with one [`RangeReport`] per sensing subnetwork. Anything that produces
//! reports — the simulator, or a file of real measurements — implements [`RangeSource`].

use serde::{Deserialize, Serialize};

/// The edge server's configuration of one sensing iteration.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SensingPlan {
    /// S^(j): indices of the sensing subnetworks, sorted ascending.
    pub subset: Vec<usize>,
    /// ρ/K: RBs given to each sensing subnetwork.
    pub rbs_per_ap: u32,
}

/// One subnetwork's range measurement, eq. (5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RangeReport {
    /// Index n of the reporting subnetwork.
    pub ap: usize,
    /// d̂_n, estimated range, m.
    pub range_m: f64,
    /// M·R_n: received samples behind the estimate (antennas × pilot REs). The WLS weights
    /// 1/CRLB~ of eq. (14) scale with it.
    pub samples: u64,
    /// The RSS estimate was noise-dominated (P̂ ≤ 0) and was floored.
    pub floored: bool,
}

/// A producer of range reports: the simulated world, or recorded measurements.
pub trait RangeSource {
    /// Carries out `plan` and appends one report per sensing subnetwork to `out`.
    fn sense(&mut self, plan: &SensingPlan, out: &mut Vec<RangeReport>);
}
