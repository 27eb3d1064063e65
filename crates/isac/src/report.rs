//! What crosses between the world and the edge server — the only vocabulary both share.
//!
//! The edge server sends a [`SensingPlan`] (which subnetworks sense, with how many RBs each);
//! the world answers with one [`RangeReport`] per sensing subnetwork. Anything that produces
//! reports — the simulator, or a file of real measurements — implements [`RangeSource`].

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// The edge server's configuration of one sensing iteration.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SensingPlan {
    /// S^(j): indices of the sensing subnetworks, sorted ascending.
    pub subset: Vec<usize>,
    /// ρ/K: RBs given to each sensing subnetwork.
    pub rbs_per_ap: u32,
}

impl SensingPlan {
    /// A plan that a world of `n_aps` subnetworks can carry out: at least one subnetwork,
    /// indices strictly ascending (so distinct) and below `n_aps`, at least one RB each; an
    /// error naming `plan.subset` or `plan.rbs_per_ap` otherwise.
    pub fn check(&self, n_aps: usize) -> Result<()> {
        let s = &self.subset;
        if s.is_empty() || s.windows(2).any(|w| w[0] >= w[1]) {
            return Err(Error::invalid(
                "plan.subset",
                format!("{s:?}"),
                "distinct subnetworks in ascending order are needed, at least one",
            ));
        }
        if let Some(&last) = s.last()
            && last >= n_aps
        {
            return Err(Error::invalid(
                "plan.subset",
                format!("{s:?}"),
                format!("names AP {last}, but there are {n_aps}"),
            ));
        }
        if self.rbs_per_ap == 0 {
            return Err(Error::invalid("plan.rbs_per_ap", 0, "must be >= 1"));
        }
        Ok(())
    }
}

/// One subnetwork's range measurement: the RSS range of eq. (5) and, when the AP also
/// measured the delay of its echo (ToA or hybrid ranging, docs/beyond.md), the ToA range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RangeReport {
    /// Index n of the reporting subnetwork.
    pub ap: usize,
    /// d̂_n, the RSS range estimate of eq. (5), m.
    pub range_m: f64,
    /// M·R_n: received samples behind the estimate (antennas × pilot REs). The WLS weights
    /// 1/CRLB~ of eq. (14) scale with it.
    pub samples: u64,
    /// The RSS estimate was noise-dominated (P̂ ≤ 0) and was floored.
    pub floored: bool,
    /// The ToA range from the same pilots, when measured.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub toa: Option<ToaReport>,
    /// The angle of arrival from the array, when measured (docs/angles.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aoa: Option<AoaReport>,
    /// The variance of the range P2 uses from this report, m², when the reporter knows it (its
    /// own channel model or calibration): it then replaces the edge server's model of it in the
    /// weights, the covariance and the goodness of fit (docs/localize.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variance_m2: Option<f64>,
    /// Features of the echo the AP measured with its range (`sensing.echo_features`,
    /// docs/factory.md), when it reports them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub features: Option<EchoFeatures>,
    /// The range rate from the echo's Doppler shift (`sensing.doppler`, docs/tracking.md), when
    /// measured.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub doppler: Option<DopplerReport>,
}

/// A range rate measured from the Doppler shift of an echo across its pilot symbols.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DopplerReport {
    /// ṙ, the rate of change of the range (positive: the target recedes), m/s.
    pub range_rate_mps: f64,
    /// Its variance, m²/s²: the AP's bound at the echo energy it measured.
    pub variance_m2s2: f64,
}

impl RangeReport {
    /// An RSS report (the paper's): range `range_m` (m) from `samples` = M·R_n samples.
    pub fn rss(ap: usize, range_m: f64, samples: u64) -> Self {
        RangeReport {
            ap,
            range_m,
            samples,
            floored: false,
            toa: None,
            aoa: None,
            variance_m2: None,
            features: None,
            doppler: None,
        }
    }
}

/// What an AP can tell of its own echo's channel from its delay profile (docs/factory.md): a
/// line of sight shows as a first path that carries most of the energy and a short profile.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EchoFeatures {
    /// The share of the echo's energy in its first path, in [0, 1]: the delay spectrum at the
    /// first-path delay over n times the echo's energy, both less their noise means (1 for a
    /// single path).
    pub first_path_ratio: f64,
    /// The RMS delay spread of the delay profile after the first path, s: over the cells of
    /// the delay grid whose spectrum clears the noise, weighted by their power above it.
    pub delay_spread_s: f64,
    /// The variance the first-path range takes from the multipath these features describe,
    /// m² ([`crate::sensing::multipath_variance`]); 0 when not given. The edge server adds it
    /// to the noise bound with `estimator.toa_variance = "multipath"`.
    #[serde(default)]
    pub multipath_variance_m2: f64,
}

/// A time-of-arrival range (docs/beyond.md) and what the edge server needs to weigh it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ToaReport {
    /// d̂ = c·τ̂/2, m.
    pub range_m: f64,
    /// β = √(S_f / R), the RMS bandwidth of the pilots, Hz: the ToA bound is
    /// c²σ²/(32π² a² M R β²).
    pub rms_bandwidth_hz: f64,
}

/// An angle of arrival (docs/angles.md), as bearings in the common frame of the AP positions
/// (the AP knows its array's axis and turns its local angle into a bearing).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AoaReport {
    /// θ̂, the bearing of the target from the AP, rad in (−π, π], counter-clockwise from x.
    pub bearing_rad: f64,
    /// The mirror candidate of a linear array (its axis ± the local angle): the target may
    /// be at either bearing, and the edge server must resolve which (or flag its estimate as
    /// ambiguous). `None` for an array without mirror (UCA).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mirror_rad: Option<f64>,
    /// G(φ̂), the array's angular information at the measured direction, rad⁻²: the angle
    /// bound is σ²_eff/(E·G) for a coherent energy E per antenna
    /// ([`crate::bounds::crlb_angle`]).
    pub angular_information: f64,
    /// A linear array's estimate within a few standard deviations of endfire, where its λ/2
    /// spacing cannot tell one endfire from the other: the bearings turned by π are
    /// candidates too ([`crate::array::ArrayGeometry::may_alias`]).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub endfire_alias: bool,
}

impl AoaReport {
    /// The candidate bearings: one, two for a mirror-ambiguous array, four near its endfire.
    pub fn candidates(&self) -> impl Iterator<Item = f64> + '_ {
        let base = std::iter::once(self.bearing_rad).chain(self.mirror_rad);
        let turned = base
            .clone()
            .filter(|_| self.endfire_alias)
            .map(|b| crate::array::wrap_angle(b + std::f64::consts::PI));
        base.chain(turned)
    }
}

/// A producer of range reports: the simulated world, or recorded measurements.
pub trait RangeSource {
    /// Carries out `plan` and appends one report per sensing subnetwork to `out`; an error
    /// when the plan cannot be carried out (e.g. a pilot layout the carrier cannot hold).
    fn sense(&mut self, plan: &SensingPlan, out: &mut Vec<RangeReport>) -> Result<()>;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans_a_world_cannot_carry_out_are_errors_naming_the_field() {
        let plan = |subset: Vec<usize>, rbs_per_ap| SensingPlan { subset, rbs_per_ap };
        let name = |p: SensingPlan| match p.check(5) {
            Err(Error::InvalidParameter { name, .. }) => name,
            other => panic!("{other:?}"),
        };
        assert!(plan(vec![0, 2, 4], 1).check(5).is_ok());
        assert!(plan(vec![3], 7).check(5).is_ok());
        for bad in [vec![], vec![0, 0, 2], vec![2, 1, 3], vec![0, 1, 5]] {
            assert_eq!(name(plan(bad, 1)), "plan.subset");
        }
        assert_eq!(name(plan(vec![0, 1, 2], 0)), "plan.rbs_per_ap");
    }
}
