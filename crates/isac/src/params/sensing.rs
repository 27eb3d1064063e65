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
    /// Every pilot RE of the echo drawn with the pilot symbol removed (y x*, docs/csi.md) and
    /// kept, O(M·R) per AP, so that the world can hand out each echo as CSI
    /// ([`crate::sensing::csi`]); every ranging then senses from the echo.
    Symbols,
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
    /// maximum (the usual remedy against the later, stronger paths of multipath), searched
    /// over the causal delays ([`SensingParams::max_range_m`]).
    FirstPath,
    /// The first path of the tapered spectrum Λ_w (`sensing.toa_window`): lower sidelobes
    /// (Hann −31.5 dB, Blackman −58 dB) for a wider main lobe and an SNR loss.
    WindowedFirstPath,
    /// The first path of the MUSIC pseudo-spectrum from the spatially smoothed, forward-backward
    /// averaged covariance (`sensing.music_subband`, `sensing.music_order`).
    Music,
    /// The earliest path within the threshold among ESPRIT's delays, from the shift invariance
    /// of MUSIC's signal subspace (the same `sensing.music_*` settings), with powers by least
    /// squares on the whole comb.
    Esprit,
}

impl ToaEstimatorKind {
    /// Whether the estimator looks for the first path (every kind but the peak).
    pub fn is_first_path(self) -> bool {
        self != ToaEstimatorKind::Peak
    }

    /// Whether the estimator works on the signal subspace of the smoothed covariance (MUSIC
    /// and ESPRIT, `sensing.music_*`).
    pub fn uses_subspace(self) -> bool {
        matches!(self, ToaEstimatorKind::Music | ToaEstimatorKind::Esprit)
    }
}

/// The taper of the windowed first-path estimator (`sensing.toa_window`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Taper {
    /// w_k = sin²(π(k + 1)/(n + 1)): sidelobes −31.5 dB.
    Hann,
    /// w_k = 0.42 − 0.5 cos(2πx) + 0.08 cos(4πx), x = (k + 1)/(n + 1): sidelobes −58 dB.
    Blackman,
}

impl Taper {
    /// The weight of pilot subcarrier k of n.
    pub fn weight(self, k: usize, n: usize) -> f64 {
        let x = (k as f64 + 1.0) / (n as f64 + 1.0);
        let c = (std::f64::consts::TAU * x).cos();
        match self {
            Taper::Hann => 0.5 - 0.5 * c,
            Taper::Blackman => 0.42 - 0.5 * c + 0.08 * (2.0 * std::f64::consts::TAU * x).cos(),
        }
    }
}

/// How MUSIC chooses the number of paths (`sensing.music_order`): `"mdl"`, `"aic"` or a
/// number of paths.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MusicOrder {
    /// Rissanen's minimum description length (consistent).
    Mdl,
    /// Akaike's information criterion (tends to overestimate).
    Aic,
    /// A fixed number of paths.
    Paths(u32),
}

impl Serialize for MusicOrder {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match self {
            MusicOrder::Mdl => s.serialize_str("mdl"),
            MusicOrder::Aic => s.serialize_str("aic"),
            MusicOrder::Paths(n) => s.serialize_u32(*n),
        }
    }
}

impl<'de> Deserialize<'de> for MusicOrder {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct Visitor;
        impl serde::de::Visitor<'_> for Visitor {
            type Value = MusicOrder;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("\"mdl\", \"aic\" or a number of paths >= 1")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> std::result::Result<MusicOrder, E> {
                match v {
                    "mdl" => Ok(MusicOrder::Mdl),
                    "aic" => Ok(MusicOrder::Aic),
                    _ => Err(E::unknown_variant(v, &["mdl", "aic"])),
                }
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> std::result::Result<MusicOrder, E> {
                u32::try_from(v).ok().filter(|&n| n >= 1).map(MusicOrder::Paths).ok_or_else(|| {
                    E::custom(format!("{v} paths: expected \"mdl\", \"aic\" or a number >= 1"))
                })
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> std::result::Result<MusicOrder, E> {
                self.visit_i64(i64::try_from(v).unwrap_or(-1))
            }
        }
        d.deserialize_any(Visitor)
    }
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
    /// The false-alarm probability of the first-path estimators' noise test: a candidate must
    /// stand above the level that noise alone exceeds somewhere in the causal window with this
    /// probability (docs/first-path.md).
    pub first_path_false_alarm: f64,
    /// Taper of the windowed first-path estimator.
    pub toa_window: Taper,
    /// P, the sub-band length of MUSIC's spatial smoothing, in pilot subcarriers; absent:
    /// round(2n/3) of the layout's n. At least the order + 1, at most n.
    pub music_subband: Option<u32>,
    /// How MUSIC chooses the number of paths.
    pub music_order: MusicOrder,
    /// D, MUSIC on D interleaved sub-combs of n/D subcarriers (each spans the carrier; their
    /// pseudo-spectrum repeats every 1/(D sΔf)). Absent: the smallest D bringing a sub-comb to
    /// 84 subcarriers whose period still exceeds the channel's longest tap.
    pub music_decimation: Option<u32>,
    /// The largest range a first-path search considers, m: delays from 0 to 2·max_range/c plus
    /// the channel's longest tap are searched (no echo arrives before the transmission, none
    /// from beyond the area). Absent: the diagonal of the area.
    pub max_range_m: Option<f64>,
    /// Oversampling of the delay search: the FFT has at least this many points per pilot
    /// subcarrier (a power of two), before the refinement.
    pub toa_oversampling: u32,
    /// Correction of the RSS ranges for the fading bias.
    pub bias_correction: BiasCorrection,
    /// The AP reports features of its echo with its range: the first path's share of the
    /// energy and the delay spread ([`crate::report::EchoFeatures`], docs/factory.md). ToA
    /// rangings only.
    pub echo_features: bool,
    /// The echo's Doppler shift across the L ≥ 2 pilot symbols of each subcarrier
    /// (docs/tracking.md): the echo is drawn symbol by symbol with the phase a moving target
    /// gives it, the AP estimates the shift, reports the range rate with its variance and sums
    /// its symbols derotated by it. ToA rangings (the per-subcarrier echo) only.
    pub doppler: bool,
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
            first_path_false_alarm: 1e-3,
            toa_window: Taper::Hann,
            music_subband: None,
            music_order: MusicOrder::Mdl,
            music_decimation: None,
            max_range_m: None,
            toa_oversampling: 2,
            bias_correction: BiasCorrection::None,
            echo_features: false,
            doppler: false,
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
        check::unit_open("sensing.first_path_false_alarm", sn.first_path_false_alarm)?;
        if let Some(m) = sn.max_range_m {
            check::positive("sensing.max_range_m", m)?;
        }
        if let Some(p) = sn.music_subband {
            check::at_least("sensing.music_subband", p.into(), 2)?;
        }
        if let MusicOrder::Paths(q) = sn.music_order {
            check::at_least("sensing.music_order", q.into(), 1)?;
        }
        if let Some(d) = sn.music_decimation {
            check::at_least("sensing.music_decimation", d.into(), 1)?;
        }

        Ok(())
    }
}

/// P, MUSIC's sub-band length on (sub-)combs of `n` subcarriers: `given`, or round(2n/3)
/// (the aperture of 2/3 of the subcarriers the method senses: no cap, as the signal subspace
/// of a long sub-band comes from a partial eigensolver, docs/first-path.md); within 2..=n.
pub fn music_subband(given: Option<u32>, n: usize) -> usize {
    let p = given.map(|p| p as usize).unwrap_or_else(|| (2.0 * n as f64 / 3.0).round() as usize);
    p.clamp(2.min(n), n)
}

/// Independent snapshots of MUSIC's spatial smoothing, M·(n − P + 1).
pub fn music_snapshots(antennas: usize, n: usize, p: usize) -> usize {
    antennas * (n + 1).saturating_sub(p)
}

/// D, the decimation of a comb of `n` subcarriers `step_hz` apart into interleaved sub-combs:
/// `given`, or the smallest D that brings a sub-comb to at most [`MUSIC_SUBCOMB`] subcarriers
/// while its period T = 1/(D·step) stays at least twice the channel's tail `tail_s` (its longest tap)
/// plus four main lobes of the full comb, so that the window MUSIC searches (T less the tail
/// and two lobes, ending at the strongest path) holds the first path and no alias of any path
/// (docs/first-path.md); at least 1, and a sub-comb keeps at least 24 subcarriers.
pub fn music_decimation(given: Option<u32>, n: usize, step_hz: f64, tail_s: f64) -> usize {
    if let Some(d) = given {
        return (d as usize).clamp(1, n.max(1));
    }
    let guard = 2.0 * tail_s + 8.0 / (n as f64 * step_hz);
    let widest = ((1.0 / (guard * step_hz)).floor() as usize).max(1);
    let wanted = n.div_ceil(MUSIC_SUBCOMB);
    wanted.min(widest).min((n / 24).max(1)).max(1)
}

/// The sub-comb length a decimated MUSIC aims at: the 168 subcarriers of one RB's comb become
/// two sub-combs of 84, whose P = 56 eigendecomposition costs a quarter of P = 112's, with the
/// same accuracy and a finer resolution (docs/first-path.md).
pub const MUSIC_SUBCOMB: usize = 84;
