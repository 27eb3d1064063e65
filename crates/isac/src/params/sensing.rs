//! Sensing parameters: which measurement the ranges come from (RSS of eqs. 4-5, ToA,
//! hybrid, with angles), the pilots and the delay estimator (docs/beyond.md).

use crate::error::{Error, Result, check};
use serde::{Deserialize, Serialize};

/// How the world draws the RSS statistic of eq. (4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sampler {
    /// Exact distributional sampler: O(1) draws per AP (docs/model.md, noncentral chi-square).
    Exact,
    /// Reference: every antenna's α and every RE's noise drawn one by one, O(M·R) per AP.
    PerRe,
}

/// Which measurement of the echo the ranges come from (docs/beyond.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ranging {
    /// Received signal strength, eqs. (4)-(5) (the paper's).
    Rss,
    /// Time of arrival: the ML delay of the per-subcarrier echo, d̂ = c·τ̂/2.
    Toa,
    /// Both from the same pilots, fused per AP by their variances.
    Hybrid,
    /// The RSS range and the angle of arrival measured by the array (docs/angles.md).
    RssAoa,
    /// The ToA range and the angle of arrival measured by the array (docs/angles.md).
    ToaAoa,
}

impl Ranging {
    /// Lower-case name, as in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            Ranging::Rss => "rss",
            Ranging::Toa => "toa",
            Ranging::Hybrid => "hybrid",
            Ranging::RssAoa => "rss_aoa",
            Ranging::ToaAoa => "toa_aoa",
        }
    }

    /// The ranging measures a delay (ToA, hybrid, ToA + AoA).
    pub fn uses_toa(self) -> bool {
        matches!(self, Ranging::Toa | Ranging::Hybrid | Ranging::ToaAoa)
    }

    /// The ranging measures the angle of arrival (RSS + AoA, ToA + AoA).
    pub fn uses_aoa(self) -> bool {
        matches!(self, Ranging::RssAoa | Ranging::ToaAoa)
    }

    /// The range part alone: RSS + AoA ranges as RSS, ToA + AoA as ToA.
    pub fn range_kind(self) -> Ranging {
        match self {
            Ranging::RssAoa => Ranging::Rss,
            Ranging::ToaAoa => Ranging::Toa,
            r => r,
        }
    }
}

/// Where an AP's pilot REs sit on the carrier (docs/beyond.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PilotKind {
    /// r whole RBs side by side: 12·r subcarriers × 14 symbols (the paper's).
    Contiguous,
    /// R/L subcarriers spread evenly over the carrier, L symbols each (NR PRS-like comb).
    Comb,
}

/// How the delay is taken from the delay spectrum Λ(τ) (docs/beyond.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ToaEstimatorKind {
    /// The maximum of Λ: the ML delay under flat fading.
    Peak,
    /// The earliest peak of Λ within [`SensingParams::first_path_threshold_db`] of its
    /// maximum (the usual remedy against the later, stronger paths of multipath).
    FirstPath,
}

/// Correction of the fading bias of RSS ranges (docs/beyond.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BiasCorrection {
    /// Eq. (5) as it is.
    None,
    /// d̂ / E[G^(−1/4)]: removes the mean of the noise-free fading error d̂ = d·G^(−1/4).
    /// Assumes the edge server knows the fading law and M (it applies the correction).
    FadingMean,
}

/// Ranging measurement (eqs. 4-5; docs/beyond.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensingParams {
    /// Sampler of the received energy (RSS) and of the per-subcarrier echo (ToA).
    pub sampler: Sampler,
    /// A noise-dominated estimate P̂ ≤ 0 is floored to this fraction of σ² (and counted), so
    /// that eq. (5) gives a large but finite range. docs/model.md: a tiny positive power.
    pub rss_floor_rel_noise: f64,
    /// Which measurement the ranges come from. Paper: RSS.
    pub ranging: Ranging,
    /// Layout of an AP's R = 168·r pilot REs. Paper: whole RBs (contiguous).
    pub pilots: PilotKind,
    /// L, pilot symbols per subcarrier of a comb (1, 2, 4, 7 or 14; L must divide the REs of
    /// an RB). A comb of r RBs has 168·r/L subcarriers.
    pub comb_symbols: u32,
    /// Delay estimator of ToA ranging.
    pub toa_estimator: ToaEstimatorKind,
    /// The first-path estimator's threshold below the maximum of Λ, dB. Keep it below the
    /// 13.3 dB sidelobes of the pilots' rectangular window, or it can take a sidelobe.
    pub first_path_threshold_db: f64,
    /// Oversampling of the delay search: the FFT has at least this many points per pilot
    /// subcarrier (a power of two), before the refinement.
    pub toa_oversampling: u32,
    /// Correction of the RSS ranges for the fading bias.
    pub bias_correction: BiasCorrection,
}

impl Default for SensingParams {
    fn default() -> Self {
        SensingParams {
            sampler: Sampler::Exact,
            rss_floor_rel_noise: 1e-6,
            ranging: Ranging::Rss,
            pilots: PilotKind::Contiguous,
            comb_symbols: 1,
            toa_estimator: ToaEstimatorKind::Peak,
            first_path_threshold_db: 10.0,
            toa_oversampling: 2,
            bias_correction: BiasCorrection::None,
        }
    }
}

impl SensingParams {
    /// Checks the sensing parameters on their own; errors name the parameter (`sensing.…`).
    /// (That the comb fits the frame is the scenario's check.)
    pub fn validate(&self) -> Result<()> {
        let sn = self;
        check::positive("sensing.rss_floor_rel_noise", sn.rss_floor_rel_noise)?;
        check::positive("sensing.first_path_threshold_db", sn.first_path_threshold_db)?;
        if sn.first_path_threshold_db > 60.0 {
            return Err(Error::invalid(
                "sensing.first_path_threshold_db",
                sn.first_path_threshold_db,
                "must not exceed 60 dB",
            ));
        }
        check::within("sensing.toa_oversampling", sn.toa_oversampling as u64, 1, 64)?;

        Ok(())
    }
}
