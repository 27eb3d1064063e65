//! System parameters (Table I and Section IV of the paper) with validation.
//!
//! [`Scenario::default()`] is the paper's configuration, with the ambiguities resolved as in
//! `MODEL.md`. Every field is public and (de)serialisable, so a scenario file that is empty
//! means "the paper". [`Scenario::validate`] checks every value and names the offending
//! parameter by its dotted path.

use crate::error::{Error, Result, check};
use crate::geometry::Area;
use crate::units::{db_to_linear, dbm_to_watts, noise_power_watts};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A complete simulation scenario: the world and the edge server's configuration.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// Random drop of APs, target and users.
    pub deployment: DeploymentParams,
    /// Link budget of the sensing and communication links.
    pub radio: RadioParams,
    /// Sensing-channel fading and receive antennas.
    pub channel: ChannelParams,
    /// Frame structure (eq. 1) and resource grid.
    pub frame: FrameParams,
    /// RSS measurement (eqs. 4-5).
    pub sensing: SensingParams,
    /// Subset selection (P1.1, eqs. 10-13).
    pub selection: SelectionParams,
    /// Gauss-Newton WLS (P2, eqs. 14-17).
    pub estimator: EstimatorParams,
}

/// Deployment of the N subnetworks (APs), the target and the users (Section IV).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DeploymentParams {
    /// N, number of subnetworks (APs). Paper: 40.
    pub n_aps: usize,
    /// Width of the square deployment area, m. Paper: 200.
    pub area_width_m: f64,
    /// Height of the deployment area, m. Paper: 200.
    pub area_height_m: f64,
    /// U, users per subnetwork. Paper: 5.
    pub users_per_ap: usize,
    /// Inner radius of the annulus where each AP's users are dropped, m. Paper: 2.
    pub user_radius_min_m: f64,
    /// Outer radius of the users' annulus, m. Paper: 6.
    pub user_radius_max_m: f64,
    /// Geometry of each AP's M receive antennas (BEYOND.md §6). It matters only when angles
    /// are measured (`sensing.ranging = "rss_aoa" | "toa_aoa"`).
    pub array: ArrayKind,
    /// How the array of each AP is turned: a uniformly random axis per AP (drawn from a
    /// stream of its own, so the positions of today's deployments do not change), or every
    /// axis along x.
    pub array_orientation: ArrayOrientation,
}

/// The receive array of every AP (BEYOND.md §6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArrayKind {
    /// Uniform linear array, λ/2 spacing: direction cos φ from its axis, mirror-ambiguous.
    Ula,
    /// Uniform circular array (M ≥ 3), neighbours λ/2 apart: no mirror.
    Uca,
}

impl ArrayKind {
    /// Lower-case name, as in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            ArrayKind::Ula => "ula",
            ArrayKind::Uca => "uca",
        }
    }
}

/// The orientation of the APs' arrays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArrayOrientation {
    /// ψ_n uniform in [0, 2π), independent across APs and trials.
    Random,
    /// ψ_n = 0 for every AP.
    XAxis,
}

impl Default for DeploymentParams {
    fn default() -> Self {
        DeploymentParams {
            n_aps: 40,
            area_width_m: 200.0,
            area_height_m: 200.0,
            users_per_ap: 5,
            user_radius_min_m: 2.0,
            user_radius_max_m: 6.0,
            array: ArrayKind::Ula,
            array_orientation: ArrayOrientation::Random,
        }
    }
}

impl DeploymentParams {
    /// The deployment area.
    pub fn area(&self) -> Area {
        Area::new(self.area_width_m, self.area_height_m)
    }
}

/// Radio parameters (Table I).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RadioParams {
    /// λ, carrier wavelength, m. Paper: 0.03 (10 GHz).
    pub wavelength_m: f64,
    /// p_n, transmit power of every AP, dBm. Paper: 23.
    pub tx_power_dbm: f64,
    /// σ_rcs, radar cross-section of the target, dBsm. Paper: 0.
    pub rcs_dbsm: f64,
    /// G_t, transmit antenna gain, dBi. Paper: 0.
    pub tx_gain_dbi: f64,
    /// G_r, receive antenna gain, dBi. Paper: 0.
    pub rx_gain_dbi: f64,
    /// Thermal noise power spectral density, dBm/Hz. Paper: −174.
    pub noise_psd_dbm_per_hz: f64,
    /// Receiver noise figure, dB (not in the paper; MODEL.md: 0).
    pub noise_figure_db: f64,
    /// Subcarrier spacing, Hz: the noise bandwidth of one resource element. Paper: 15 kHz.
    pub subcarrier_spacing_hz: f64,
    /// B_T, system bandwidth, Hz. Paper: 20 MHz.
    pub bandwidth_hz: f64,
}

impl Default for RadioParams {
    fn default() -> Self {
        RadioParams {
            wavelength_m: 0.03,
            tx_power_dbm: 23.0,
            rcs_dbsm: 0.0,
            tx_gain_dbi: 0.0,
            rx_gain_dbi: 0.0,
            noise_psd_dbm_per_hz: -174.0,
            noise_figure_db: 0.0,
            subcarrier_spacing_hz: 15e3,
            bandwidth_hz: 20e6,
        }
    }
}

impl RadioParams {
    /// Transmit power p_n, W.
    pub fn tx_power_w(&self) -> f64 {
        dbm_to_watts(self.tx_power_dbm)
    }

    /// σ² of one resource element: N0 · Δf · NF, W (MODEL.md: ≈ −132.2 dBm).
    pub fn noise_per_re_w(&self) -> f64 {
        noise_power_watts(self.noise_psd_dbm_per_hz, self.subcarrier_spacing_hz, self.noise_figure_db)
    }

    /// The sensing link budget (eqs. 3, 5 and 20).
    pub fn link_budget(&self) -> LinkBudget {
        let gains = db_to_linear(self.tx_gain_dbi + self.rx_gain_dbi);
        let rcs = db_to_linear(self.rcs_dbsm);
        LinkBudget {
            radar_constant: self.tx_power_w() * gains * rcs * self.wavelength_m.powi(2) / (4.0 * PI).powi(3),
            noise_w: self.noise_per_re_w(),
        }
    }
}

/// What the radar equation and the noise level give; known to the world and to the edge server.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkBudget {
    /// `p G_t G_r σ_rcs λ² / (4π)³`, W·m⁴: the echo power at 1 m (eq. 3).
    pub radar_constant: f64,
    /// σ², noise power per resource element, W.
    pub noise_w: f64,
}

impl LinkBudget {
    /// Eq. (3): expected echo power at range `d_m`, W.
    pub fn echo_power_w(&self, d_m: f64) -> f64 {
        self.radar_constant / d_m.powi(4)
    }

    /// Eq. (5): the range, m, at which the echo power is `power_w`.
    pub fn range_from_power(&self, power_w: f64) -> f64 {
        (self.radar_constant / power_w).sqrt().sqrt()
    }

    /// Per-RE echo SNR at range `d_m` (linear).
    pub fn snr(&self, d_m: f64) -> f64 {
        self.echo_power_w(d_m) / self.noise_w
    }
}

/// Small-scale fading of the sensing channel α (Section IV).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FadingKind {
    /// α = 1.
    Awgn,
    /// α ~ CN(0, 1).
    Rayleigh,
    /// Unit-power Rician with K-factor [`ChannelParams::rician_k`].
    Rician,
    /// Frequency-selective: a 3GPP TR 38.901 tapped delay line ([`ChannelParams::tdl_profile`],
    /// [`ChannelParams::delay_spread_ns`]) whose first tap is the direct echo (BEYOND.md §2).
    Tdl,
}

impl FadingKind {
    /// Lower-case name, as in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            FadingKind::Awgn => "awgn",
            FadingKind::Rayleigh => "rayleigh",
            FadingKind::Rician => "rician",
            FadingKind::Tdl => "tdl",
        }
    }

    /// Flat (frequency-nonselective) fading: one α per antenna for all subcarriers.
    pub fn is_flat(self) -> bool {
        self != FadingKind::Tdl
    }
}

/// The tapped-delay-line profiles of TR 38.901 Tables 7.7.2-1 to 7.7.2-5 (TDL.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum TdlProfile {
    /// TDL-A, NLOS, 23 taps.
    #[serde(rename = "A")]
    A,
    /// TDL-B, NLOS, 23 taps.
    #[serde(rename = "B")]
    B,
    /// TDL-C, NLOS, 24 taps.
    #[serde(rename = "C")]
    C,
    /// TDL-D, LOS (first tap specular, K = 13.3 dB), 13 taps.
    #[serde(rename = "D")]
    D,
    /// TDL-E, LOS (first tap specular, K = 22 dB), 14 taps.
    #[serde(rename = "E")]
    E,
}

impl TdlProfile {
    /// The profile's letter, as in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            TdlProfile::A => "A",
            TdlProfile::B => "B",
            TdlProfile::C => "C",
            TdlProfile::D => "D",
            TdlProfile::E => "E",
        }
    }
}

/// Sensing channel (Section IV): fading model and receive antennas.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ChannelParams {
    /// Fading model of α. Paper: AWGN (Fig. 3), Rayleigh and Rician (Figs. 4-5).
    pub fading: FadingKind,
    /// κ, Rician K-factor (linear). Paper: 7.
    pub rician_k: f64,
    /// M, receive antennas per AP; fading is independent across antennas. Paper: 1 (Figs. 3, 5).
    pub antennas: u32,
    /// TDL profile of `fading = "tdl"` (TR 38.901 Section 7.7.2).
    pub tdl_profile: TdlProfile,
    /// RMS delay spread DS of `fading = "tdl"`, ns: tap delays are the profile's normalised
    /// delays × DS (TR 38.901 Section 7.7.3; 10 ns very short, 30 ns short, 100 ns nominal).
    pub delay_spread_ns: f64,
}

impl Default for ChannelParams {
    fn default() -> Self {
        ChannelParams {
            fading: FadingKind::Awgn,
            rician_k: 7.0,
            antennas: 1,
            tdl_profile: TdlProfile::A,
            delay_spread_ns: 30.0,
        }
    }
}

/// Frame structure (Section II-A, eq. 1) and the resource grid (5G NR numerology 0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FrameParams {
    /// T, frame duration, ms. Paper: 10.
    pub frame_ms: f64,
    /// F, time slots per frame. Paper: 10.
    pub slots_per_frame: u32,
    /// N_RB, resource blocks over the bandwidth. Paper: 106.
    pub n_rb: u32,
    /// Subcarriers per RB. 5G NR: 12.
    pub subcarriers_per_rb: u32,
    /// OFDM symbols per RB (one slot). 5G NR numerology 0: 14.
    pub symbols_per_rb: u32,
    /// T_s, sensing period of one iteration, ms. Paper: 1.
    pub sensing_ms: f64,
    /// T_L, localization-feedback period of one iteration, ms. Paper: 0 (Figs. 3-4), 0..5 (Fig. 5).
    pub feedback_ms: f64,
    /// T_c, time budget of the sensing process, ms; absent means T_c = T (Section IV).
    pub budget_ms: Option<f64>,
    /// F_S, slots spanned by one sensing iteration. Paper: 1.
    pub slots_per_iteration: u32,
    /// J_max given directly (Figs. 3-4); absent means eq. (1) from T_c, T_s and T_L.
    pub j_max: Option<u32>,
}

impl Default for FrameParams {
    fn default() -> Self {
        FrameParams {
            frame_ms: 10.0,
            slots_per_frame: 10,
            n_rb: 106,
            subcarriers_per_rb: 12,
            symbols_per_rb: 14,
            sensing_ms: 1.0,
            feedback_ms: 0.0,
            budget_ms: None,
            slots_per_iteration: 1,
            j_max: None,
        }
    }
}

impl FrameParams {
    /// R, resource elements per RB (168 in 5G NR).
    pub fn res_per_rb(&self) -> u32 {
        self.subcarriers_per_rb * self.symbols_per_rb
    }

    /// T_c, ms.
    pub fn budget(&self) -> f64 {
        self.budget_ms.unwrap_or(self.frame_ms)
    }

    /// J_max: given directly, or eq. (1), ⌊T_c / (T_s + T_L)⌋. Zero is an error, and so is
    /// more than [`MAX_ITERATIONS`].
    pub fn j_max(&self) -> Result<u32> {
        if let Some(j) = self.j_max {
            check::within("frame.j_max", j as u64, 1, MAX_ITERATIONS as u64)?;
            return Ok(j);
        }
        let j = crate::frame::max_iterations(self.budget(), self.sensing_ms, self.feedback_ms);
        if j > MAX_ITERATIONS {
            return Err(Error::invalid(
                "frame.budget_ms",
                self.budget(),
                format!("gives J_max = {j} sensing iterations, more than {MAX_ITERATIONS}"),
            ));
        }
        if j == 0 {
            return Err(Error::invalid(
                "frame.budget_ms",
                self.budget(),
                format!(
                    "the time budget T_c holds no sensing iteration of T_s + T_L = {} ms (J_max = 0)",
                    self.sensing_ms + self.feedback_ms
                ),
            ));
        }
        Ok(j)
    }

    fn validate(&self) -> Result<()> {
        check::positive("frame.frame_ms", self.frame_ms)?;
        check::at_least("frame.slots_per_frame", self.slots_per_frame as u64, 1)?;
        check::at_least("frame.n_rb", self.n_rb as u64, 1)?;
        check::at_least("frame.subcarriers_per_rb", self.subcarriers_per_rb as u64, 1)?;
        check::at_least("frame.symbols_per_rb", self.symbols_per_rb as u64, 1)?;
        check::positive("frame.sensing_ms", self.sensing_ms)?;
        check::non_negative("frame.feedback_ms", self.feedback_ms)?;
        if let Some(b) = self.budget_ms {
            check::positive("frame.budget_ms", b)?;
        }
        check::at_least("frame.slots_per_iteration", self.slots_per_iteration as u64, 1)?;
        if self.slots_per_iteration > self.slots_per_frame {
            return Err(Error::invalid(
                "frame.slots_per_iteration",
                self.slots_per_iteration,
                format!("must not exceed frame.slots_per_frame = {}", self.slots_per_frame),
            ));
        }
        self.j_max().map(|_| ())
    }
}

/// How the world draws the RSS statistic of eq. (4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sampler {
    /// Exact distributional sampler: O(1) draws per AP (MODEL.md, noncentral chi-square).
    Exact,
    /// Reference: every antenna's α and every RE's noise drawn one by one, O(M·R) per AP.
    PerRe,
}

/// Which measurement of the echo the ranges come from (BEYOND.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ranging {
    /// Received signal strength, eqs. (4)-(5) (the paper's).
    Rss,
    /// Time of arrival: the ML delay of the per-subcarrier echo, d̂ = c·τ̂/2.
    Toa,
    /// Both from the same pilots, fused per AP by their variances.
    Hybrid,
    /// The RSS range and the angle of arrival measured by the array (BEYOND.md §6).
    RssAoa,
    /// The ToA range and the angle of arrival measured by the array (BEYOND.md §6).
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

/// Where an AP's pilot REs sit on the carrier (BEYOND.md §1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PilotKind {
    /// r whole RBs side by side: 12·r subcarriers × 14 symbols (the paper's).
    Contiguous,
    /// R/L subcarriers spread evenly over the carrier, L symbols each (NR PRS-like comb).
    Comb,
}

/// How the delay is taken from the delay spectrum Λ(τ) (BEYOND.md §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ToaEstimatorKind {
    /// The maximum of Λ: the ML delay under flat fading.
    Peak,
    /// The earliest peak of Λ within [`SensingParams::first_path_threshold_db`] of its
    /// maximum (the usual remedy against the later, stronger paths of multipath).
    FirstPath,
}

/// Correction of the fading bias of RSS ranges (BEYOND.md §4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BiasCorrection {
    /// Eq. (5) as it is.
    None,
    /// d̂ / E[G^(−1/4)]: removes the mean of the noise-free fading error d̂ = d·G^(−1/4).
    /// Assumes the edge server knows the fading law and M (it applies the correction).
    FadingMean,
}

/// Ranging measurement (eqs. 4-5; BEYOND.md §1-4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensingParams {
    /// Sampler of the received energy (RSS) and of the per-subcarrier echo (ToA).
    pub sampler: Sampler,
    /// A noise-dominated estimate P̂ ≤ 0 is floored to this fraction of σ² (and counted), so
    /// that eq. (5) gives a large but finite range. MODEL.md: a tiny positive power.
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
}

impl Default for SelectionParams {
    fn default() -> Self {
        SelectionParams { k: 3, selector: SelectorKind::BranchAndBound, full_rank_rel_tol: 1e-12 }
    }
}

/// Where Gauss-Newton starts (P2 says "an arbitrary initial guess").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartKind {
    /// Global minimiser: a grid of starts, the centroid, the linearised LS solution and the
    /// previous estimate; the lowest cost wins (MODEL.md default).
    MultiStart,
    /// The centre of the area.
    AreaCentre,
    /// The centroid of the sensing APs.
    Centroid,
    /// The linearised least-squares solution (falls back to the centroid when singular).
    LinearLs,
    /// The previous estimate (multi-start when there is none).
    Previous,
}

/// Which reports the WLS of P2 fuses (BEYOND.md §5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fuse {
    /// The reports of the latest subset only (Algorithm 1).
    Latest,
    /// Every report of the trial so far, each with its own weight.
    All,
}

/// The variances behind the WLS and WGDOP weights (eqs. 12, 14; BEYOND.md §4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WeightsKind {
    /// The noise-only eCRLB of the ranging at the estimated range (∝ d⁶ for RSS, the paper's;
    /// ∝ d⁴ for ToA).
    Paper,
    /// RSS: c_M·d² + eCRLB(d), with c_M the variance of d̂/d that the fading causes; ToA: the
    /// bound at the echo power the AP measured. Assumes the edge server knows the fading law
    /// and M.
    FadingAware,
}

/// Gauss-Newton WLS (P2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EstimatorParams {
    /// Initialisation of Gauss-Newton.
    pub start: StartKind,
    /// Multi-start grid size g (g × g starts over the area). MODEL.md: 5.
    pub grid: u32,
    /// I_max, Gauss-Newton iterations per start. MODEL.md: 50.
    pub max_iterations: u32,
    /// ε, step-size threshold of convergence, m. MODEL.md: 1e-6.
    pub tolerance_m: f64,
    /// Keep the iterates in the deployment area (projected Gauss-Newton: every iterate is
    /// clipped to the area). MODEL.md: estimates are clipped to the area.
    pub clip_to_area: bool,
    /// Backtracking on the step of eq. (16): halve it until the WLS cost does not increase
    /// (damped Gauss-Newton; `false` is the paper's undamped update of eq. 17).
    pub line_search: bool,
    /// Relative determinant threshold below which a Gauss-Newton step is singular.
    pub singular_rel_tol: f64,
    /// Which reports are fused. Paper: the latest subset's.
    pub fuse: Fuse,
    /// Which variances weigh the reports (WLS) and the candidates (WGDOP). Paper: eCRLB.
    pub weights: WeightsKind,
    /// With angles: an estimate is ambiguous when another local solution farther than
    /// [`EstimatorParams::ambiguity_distance_m`] fits the reports within this much χ² of it
    /// (the ULA mirror that nothing resolves, BEYOND.md §6).
    pub ambiguity_chi2: f64,
    /// With angles: solutions nearer to each other than this are one solution, m.
    pub ambiguity_distance_m: f64,
}

impl Default for EstimatorParams {
    fn default() -> Self {
        EstimatorParams {
            start: StartKind::MultiStart,
            grid: 5,
            max_iterations: 50,
            tolerance_m: 1e-6,
            clip_to_area: true,
            line_search: true,
            singular_rel_tol: 1e-14,
            fuse: Fuse::Latest,
            weights: WeightsKind::Paper,
            ambiguity_chi2: 1.0,
            ambiguity_distance_m: 0.1,
        }
    }
}

impl Scenario {
    /// Checks every parameter; the error names the first offending one.
    pub fn validate(&self) -> Result<()> {
        let d = &self.deployment;
        check::within("deployment.n_aps", d.n_aps as u64, 1, MAX_APS)?;
        check::positive("deployment.area_width_m", d.area_width_m)?;
        check::positive("deployment.area_height_m", d.area_height_m)?;
        check::within("deployment.users_per_ap", d.users_per_ap as u64, 1, 10_000)?;
        check::non_negative("deployment.user_radius_min_m", d.user_radius_min_m)?;
        check::positive("deployment.user_radius_max_m", d.user_radius_max_m)?;
        if d.user_radius_max_m < d.user_radius_min_m {
            return Err(Error::invalid(
                "deployment.user_radius_max_m",
                d.user_radius_max_m,
                format!("must be >= deployment.user_radius_min_m = {}", d.user_radius_min_m),
            ));
        }

        let r = &self.radio;
        check::positive("radio.wavelength_m", r.wavelength_m)?;
        check::finite("radio.tx_power_dbm", r.tx_power_dbm)?;
        check::finite("radio.rcs_dbsm", r.rcs_dbsm)?;
        check::finite("radio.tx_gain_dbi", r.tx_gain_dbi)?;
        check::finite("radio.rx_gain_dbi", r.rx_gain_dbi)?;
        check::finite("radio.noise_psd_dbm_per_hz", r.noise_psd_dbm_per_hz)?;
        check::non_negative("radio.noise_figure_db", r.noise_figure_db)?;
        check::positive("radio.subcarrier_spacing_hz", r.subcarrier_spacing_hz)?;
        check::positive("radio.bandwidth_hz", r.bandwidth_hz)?;
        let link = r.link_budget();
        if !(link.radar_constant.is_normal() && link.noise_w.is_normal()) {
            return Err(Error::invalid(
                "radio",
                format!("radar constant {:e} W m^4, noise {:e} W", link.radar_constant, link.noise_w),
                "the link budget over- or underflows; check the powers and gains",
            ));
        }

        let c = &self.channel;
        check::non_negative("channel.rician_k", c.rician_k)?;
        check::within("channel.antennas", c.antennas as u64, 1, 1_000_000)?;
        check::positive("channel.delay_spread_ns", c.delay_spread_ns)?;
        if c.delay_spread_ns > MAX_DELAY_SPREAD_NS {
            return Err(Error::invalid(
                "channel.delay_spread_ns",
                c.delay_spread_ns,
                format!("must not exceed {MAX_DELAY_SPREAD_NS} ns (TR 38.901 lists 10 to 1000 ns)"),
            ));
        }

        self.frame.validate()?;
        let grid_bw = self.frame.n_rb as f64 * self.frame.subcarriers_per_rb as f64 * r.subcarrier_spacing_hz;
        if grid_bw > r.bandwidth_hz * (1.0 + 1e-9) {
            return Err(Error::invalid(
                "frame.n_rb",
                self.frame.n_rb,
                format!(
                    "{} RBs of {} subcarriers at {} Hz need {grid_bw} Hz, more than radio.bandwidth_hz = {}",
                    self.frame.n_rb, self.frame.subcarriers_per_rb, r.subcarrier_spacing_hz, r.bandwidth_hz
                ),
            ));
        }

        let sn = &self.sensing;
        check::positive("sensing.rss_floor_rel_noise", sn.rss_floor_rel_noise)?;
        check::within("sensing.comb_symbols", sn.comb_symbols as u64, 1, self.frame.symbols_per_rb as u64)?;
        if sn.pilots == PilotKind::Comb && !self.frame.res_per_rb().is_multiple_of(sn.comb_symbols) {
            return Err(Error::invalid(
                "sensing.comb_symbols",
                sn.comb_symbols,
                format!("L must divide the R = {} REs of an RB", self.frame.res_per_rb()),
            ));
        }
        check::positive("sensing.first_path_threshold_db", sn.first_path_threshold_db)?;
        if sn.first_path_threshold_db > 60.0 {
            return Err(Error::invalid(
                "sensing.first_path_threshold_db",
                sn.first_path_threshold_db,
                "must not exceed 60 dB",
            ));
        }
        check::within("sensing.toa_oversampling", sn.toa_oversampling as u64, 1, 64)?;

        let s = &self.selection;
        if self.sensing.ranging.uses_aoa() {
            check::at_least("selection.k", s.k as u64, 1)?;
        } else {
            check::at_least("selection.k", s.k as u64, 3)?;
        }
        if s.k > d.n_aps {
            return Err(Error::invalid(
                "selection.k",
                s.k,
                format!("must not exceed deployment.n_aps = {}", d.n_aps),
            ));
        }
        check::unit_open("selection.full_rank_rel_tol", s.full_rank_rel_tol)?;
        if s.selector == SelectorKind::Exhaustive {
            let subsets = crate::selection::binomial(d.n_aps as u64, s.k as u64);
            if subsets > EXHAUSTIVE_LIMIT {
                return Err(Error::invalid(
                    "selection.selector",
                    "exhaustive",
                    format!(
                        "C({}, {}) = {subsets:.3e} subsets is beyond {EXHAUSTIVE_LIMIT:.0e}; use \"branch_and_bound\" (exact, same result)",
                        d.n_aps, s.k
                    ),
                ));
            }
        }

        let e = &self.estimator;
        check::within("estimator.grid", e.grid as u64, 1, 64)?;
        check::within("estimator.max_iterations", e.max_iterations as u64, 1, 100_000)?;
        check::positive("estimator.tolerance_m", e.tolerance_m)?;
        check::unit_open("estimator.singular_rel_tol", e.singular_rel_tol)?;
        check::positive("estimator.ambiguity_chi2", e.ambiguity_chi2)?;
        check::positive("estimator.ambiguity_distance_m", e.ambiguity_distance_m)?;
        self.validate_angles()?;
        self.validate_pilots(1)
    }

    /// Checks what angle measurement needs: an array of at least 2 antennas (3 for a UCA), and
    /// fusion choices it supports. Errors name the parameter.
    fn validate_angles(&self) -> Result<()> {
        let m = self.channel.antennas;
        if self.sensing.ranging.uses_aoa() && m < 2 {
            return Err(Error::invalid(
                "channel.antennas",
                m,
                format!(
                    "sensing.ranging = \"{}\" measures angles with the array: at least 2 antennas are needed",
                    self.sensing.ranging.name()
                ),
            ));
        }
        if self.deployment.array == ArrayKind::Uca && m < 3 {
            return Err(Error::invalid(
                "deployment.array",
                "uca",
                format!("a uniform circular array needs channel.antennas >= 3 (got {m}); use \"ula\""),
            ));
        }
        Ok(())
    }

    /// Checks the pilot layout of APs with `rbs` RBs each: it exists and fits the carrier
    /// (with K APs on disjoint REs), and a tapped delay line's taps stay within its
    /// unambiguous delay. Errors name the parameter.
    pub fn validate_pilots(&self, rbs: u32) -> Result<()> {
        let layout = crate::pilots::PilotLayout::of(self, rbs)?;
        let k = self.selection.k as u64;
        if self.sensing.pilots == PilotKind::Comb && layout.capacity(&self.frame) < k {
            return Err(Error::invalid(
                "sensing.comb_symbols",
                self.sensing.comb_symbols,
                format!(
                    "the comb of {} subcarriers × {} symbols ({rbs} RB(s) per AP) has room for {} APs on disjoint REs, \
                     fewer than K = {k}",
                    layout.subcarriers,
                    layout.symbols,
                    layout.capacity(&self.frame)
                ),
            ));
        }
        if self.channel.fading == FadingKind::Tdl {
            let c = &self.channel;
            let reach = crate::channel::tdl::max_normalised_delay(c.tdl_profile) * c.delay_spread_ns * 1e-9;
            let period = layout.unambiguous_delay_s();
            if reach >= period {
                return Err(Error::invalid(
                    "channel.delay_spread_ns",
                    c.delay_spread_ns,
                    format!(
                        "the taps of TDL-{} reach {:.1} ns, beyond the {:.1} ns unambiguous delay of the pilots \
                         ({} RB(s) per AP): the multipath would alias",
                        c.tdl_profile.name(),
                        reach * 1e9,
                        period * 1e9,
                        rbs
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Legal but questionable settings, for the user to see (the library prints nothing): a
    /// ToA unambiguous range shorter than the area diagonal (ranges wrap around), a first-path
    /// threshold above the pilots' 13.3 dB sidelobes.
    pub fn warnings(&self, rbs: &[u32]) -> Vec<String> {
        let mut out = Vec::new();
        if self.sensing.ranging.uses_aoa() {
            let m = self.channel.antennas;
            if self.deployment.array == ArrayKind::Uca && m <= 4 {
                out.push(format!(
                    "deployment.array = \"uca\" with channel.antennas = {m}: with neighbours λ/2 apart its steering \
                     vectors nearly repeat (M = 4: φ and φ + π are the same along its diagonals), so some directions \
                     are ambiguous; M >= 5 has none"
                ));
            }
            if self.channel.fading == FadingKind::Rayleigh
                || (self.channel.fading == FadingKind::Tdl
                    && matches!(self.channel.tdl_profile, TdlProfile::A | TdlProfile::B | TdlProfile::C))
            {
                out.push(format!(
                    "sensing.ranging = \"{}\" under channel.fading = \"{}\": the echo has no coherent part across the \
                     antennas, so the angles are uniform guesses (weighed as such)",
                    self.sensing.ranging.name(),
                    self.channel.fading.name()
                ));
            }
        }
        if !self.sensing.ranging.uses_toa() {
            return out;
        }
        let diagonal = self.deployment.area_width_m.hypot(self.deployment.area_height_m);
        for &r in rbs {
            if let Ok(layout) = crate::pilots::PilotLayout::of(self, r) {
                let range = layout.unambiguous_range_m();
                if range < diagonal {
                    out.push(format!(
                        "sensing.pilots: the unambiguous range of the pilots ({r} RB(s) per AP, {} subcarriers {} apart) \
                         is {range:.1} m, shorter than the {diagonal:.1} m diagonal of the area: ToA ranges beyond it wrap around",
                        layout.subcarriers, layout.spacing
                    ));
                }
            }
        }
        if self.sensing.toa_estimator == ToaEstimatorKind::FirstPath
            && self.sensing.first_path_threshold_db >= 13.0
        {
            out.push(format!(
                "sensing.first_path_threshold_db = {}: at 13 dB or more below the maximum the first-path estimator \
                 can take a sidelobe (13.3 dB for the pilots' rectangular window) for a path",
                self.sensing.first_path_threshold_db
            ));
        }
        out
    }
}

/// Largest RMS delay spread accepted, ns.
pub const MAX_DELAY_SPREAD_NS: f64 = 100_000.0;

/// Largest J_max accepted.
pub const MAX_ITERATIONS: u32 = 100_000;

/// Largest N accepted.
pub const MAX_APS: u64 = 1_000_000;

/// Largest number of subsets the exhaustive selector accepts.
pub const EXHAUSTIVE_LIMIT: f64 = 1e10;

#[cfg(test)]
mod tests {
    use super::*;

    fn name_of(err: Error) -> String {
        match err {
            Error::InvalidParameter { name, .. } => name,
            other => panic!("expected an invalid parameter, got {other:?}"),
        }
    }

    #[test]
    fn paper_defaults_are_valid() {
        let s = Scenario::default();
        s.validate().unwrap();
        assert_eq!(s.frame.res_per_rb(), 168);
        assert_eq!(s.frame.j_max().unwrap(), 10);
    }

    #[test]
    fn link_budget_matches_the_radar_equation() {
        let link = RadioParams::default().link_budget();
        // p = 23 dBm = 0.19953 W, λ² = 9e-4, (4π)³ = 1984.40.
        let expected = 0.199_526_231_496_887_9 * 9e-4 / (4.0 * PI).powi(3);
        assert!((link.radar_constant / expected - 1.0).abs() < 1e-12);
        let d = 87.3;
        assert!((link.range_from_power(link.echo_power_w(d)) / d - 1.0).abs() < 1e-14);
    }

    #[test]
    fn bad_inputs_name_the_parameter() {
        type Mutation = fn(&mut Scenario);
        let cases: Vec<(Mutation, &str)> = vec![
            (|s| s.selection.k = 2, "selection.k"),
            (|s| s.selection.k = 41, "selection.k"),
            (|s| s.channel.antennas = 0, "channel.antennas"),
            (|s| s.frame.j_max = Some(0), "frame.j_max"),
            (|s| s.radio.wavelength_m = -1.0, "radio.wavelength_m"),
            (|s| s.radio.tx_power_dbm = f64::NAN, "radio.tx_power_dbm"),
            (|s| s.deployment.area_width_m = f64::INFINITY, "deployment.area_width_m"),
            (|s| s.deployment.n_aps = 0, "deployment.n_aps"),
            (|s| s.frame.feedback_ms = 20.0, "frame.budget_ms"),
            (|s| s.channel.rician_k = -1.0, "channel.rician_k"),
            (|s| s.estimator.tolerance_m = 0.0, "estimator.tolerance_m"),
            (|s| s.frame.n_rb = 200, "frame.n_rb"),
            (|s| s.radio.tx_power_dbm = 4000.0, "radio"),
        ];
        for (mutate, expected) in cases {
            let mut s = Scenario::default();
            mutate(&mut s);
            assert_eq!(name_of(s.validate().unwrap_err()), expected);
        }
    }

    #[test]
    fn exhaustive_refuses_astronomical_searches() {
        let mut s = Scenario::default();
        s.deployment.n_aps = 10_000;
        s.selection.k = 4;
        s.selection.selector = SelectorKind::Exhaustive;
        assert_eq!(name_of(s.validate().unwrap_err()), "selection.selector");
        s.selection.selector = SelectorKind::BranchAndBound;
        s.validate().unwrap();
    }
}
