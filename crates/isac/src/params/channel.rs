//! Channel parameters: the sensing channel's fading (flat, or a tapped delay line of
//! docs/multipath.md) and receive antennas, and the link budget of the radar equation (eq. 3),
//! which both the world and the edge server know.

use super::MAX_DELAY_SPREAD_NS;

/// The highest hall `channel.hall_height_m` may describe, m.
pub const MAX_HALL_HEIGHT_M: f64 = 1000.0;
use super::radio::RadioParams;
use crate::error::{Error, Result, check};
use crate::units::db_to_linear;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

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
    /// [`ChannelParams::delay_spread_ns`]) whose first tap is the direct echo (docs/beyond.md).
    Tdl,
    /// The indoor factory (docs/factory.md): per AP-target link and trial, a line-of-sight
    /// state, the excess path loss and shadowing of NLOS links, and a random cluster-delay
    /// profile (TR 38.901 InF, [`ChannelParams::inf_subscenario`]), crossed twice by the echo.
    Inf,
}

impl FadingKind {
    /// Lower-case name, as in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            FadingKind::Awgn => "awgn",
            FadingKind::Rayleigh => "rayleigh",
            FadingKind::Rician => "rician",
            FadingKind::Tdl => "tdl",
            FadingKind::Inf => "inf",
        }
    }

    /// Flat (frequency-nonselective) fading: one α per antenna for all subcarriers.
    pub fn is_flat(self) -> bool {
        !matches!(self, FadingKind::Tdl | FadingKind::Inf)
    }
}

/// The indoor-factory sub-scenarios of TR 38.901 Table 7.2-4 (docs/factory.md): sparse or
/// dense clutter, low or high APs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InfSubscenario {
    /// InF-SL: sparse clutter (r = 0.2, d_c = 10 m, h_c = 2 m), low APs (1.5 m).
    Sl,
    /// InF-DL: dense clutter (r = 0.6, d_c = 2 m, h_c = 6 m), low APs (1.5 m).
    Dl,
    /// InF-SH: sparse clutter, high APs (8 m).
    Sh,
    /// InF-DH: dense clutter, high APs (8 m).
    Dh,
}

impl InfSubscenario {
    /// Lower-case name, as in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            InfSubscenario::Sl => "sl",
            InfSubscenario::Dl => "dl",
            InfSubscenario::Sh => "sh",
            InfSubscenario::Dh => "dh",
        }
    }

    /// Dense clutter (DL, DH).
    pub fn dense(self) -> bool {
        matches!(self, InfSubscenario::Dl | InfSubscenario::Dh)
    }

    /// High APs (SH, DH): above the clutter.
    pub fn high(self) -> bool {
        matches!(self, InfSubscenario::Sh | InfSubscenario::Dh)
    }

    /// (r, d_c m, h_c m) of Table 7.2-4: clutter density, size and height.
    pub fn clutter(self) -> (f64, f64, f64) {
        if self.dense() { (0.6, 2.0, 6.0) } else { (0.2, 10.0, 2.0) }
    }

    /// The AP height of Table 7.2-4, m.
    pub fn ap_height_m(self) -> f64 {
        if self.high() { 8.0 } else { 1.5 }
    }
}

/// The line-of-sight state of the links of `fading = "inf"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LosMode {
    /// Drawn per link and trial with probability P_LOS(d_2D) (TR 38.901 Table 7.4.2-1).
    Drawn,
    /// Every link in LOS (clutter that blocks nothing).
    Los,
    /// Every link blocked.
    Nlos,
}

impl LosMode {
    /// Lower-case name, as in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            LosMode::Drawn => "drawn",
            LosMode::Los => "los",
            LosMode::Nlos => "nlos",
        }
    }
}

/// Where a factory hall's lines of sight come from (docs/hall.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum HallLayout {
    /// No machines: each link's state an independent coin by P_LOS(d_2D) (TR 38.901 Table
    /// 7.4.2-1), as `channel.inf_los` says.
    #[default]
    Stochastic,
    /// Machines drawn per trial from the sub-scenario's clutter (a Boolean model of boxes,
    /// docs/hall.md); a link is in LOS when its segment meets no box.
    Drawn,
    /// The machines of `channel.machines` (a user's floor plan; `channel.hall_plan` names a
    /// file that the front end reads into them).
    Plan,
}

impl HallLayout {
    /// Lower-case name, as in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            HallLayout::Stochastic => "stochastic",
            HallLayout::Drawn => "drawn",
            HallLayout::Plan => "plan",
        }
    }

    /// Machines stand in the hall and lines of sight come from geometry.
    pub fn has_machines(self) -> bool {
        self != HallLayout::Stochastic
    }
}

/// The tapped-delay-line profiles of TR 38.901 Tables 7.7.2-1 to 7.7.2-5 (docs/multipath.md).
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
    /// The indoor-factory sub-scenario of `fading = "inf"` (TR 38.901 Table 7.2-4).
    pub inf_subscenario: InfSubscenario,
    /// The hall's height H, m (the hall's floor is the deployment area). TR 38.901: 10.
    pub hall_height_m: f64,
    /// r, the clutter density of `fading = "inf"` in [0, 1) (default: the sub-scenario's; 0
    /// gives a hall where every link is in LOS).
    pub clutter_density: Option<f64>,
    /// d_c, the clutter size, m (default: the sub-scenario's).
    pub clutter_size_m: Option<f64>,
    /// h_c, the clutter height, m (default: the sub-scenario's).
    pub clutter_height_m: Option<f64>,
    /// The LOS state of the links of `fading = "inf"`: drawn by P_LOS, or forced.
    pub inf_los: LosMode,
    /// Log-normal shadowing of the links of `fading = "inf"` (σ_SF of TR 38.901 Table 7.4.1-1).
    pub inf_shadowing: bool,
    /// Where the hall's lines of sight come from (docs/hall.md): independent coins
    /// (`"stochastic"`, TR 38.901's), machines drawn per trial (`"drawn"`), or a floor plan
    /// (`"plan"`: `channel.machines`).
    pub hall_layout: HallLayout,
    /// The side of a drawn machine's square footprint, m (default d_c, the clutter size;
    /// docs/hall.md derives 4·d_c/π as the side whose long-range LOS decay is the TR's).
    pub machine_size_m: Option<f64>,
    /// The machines of `hall_layout = "plan"`, rows `[x_min, y_min, x_max, y_max, height]` in m
    /// (axis-aligned boxes on the floor, inside the hall and below its ceiling).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub machines: Vec<[f64; 5]>,
    /// A floor-plan file (CSV rows `x_min,y_min,x_max,y_max,height`, m) that the front end
    /// (the CLI, an experiment file, Python) reads into `channel.machines`; kept as given for
    /// the record. The library does no I/O and ignores it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hall_plan: Option<String>,
}

impl Default for ChannelParams {
    fn default() -> Self {
        ChannelParams {
            fading: FadingKind::Awgn,
            rician_k: 7.0,
            antennas: 1,
            tdl_profile: TdlProfile::A,
            delay_spread_ns: 30.0,
            inf_subscenario: InfSubscenario::Sl,
            hall_height_m: 10.0,
            clutter_density: None,
            clutter_size_m: None,
            clutter_height_m: None,
            inf_los: LosMode::Drawn,
            inf_shadowing: true,
            hall_layout: HallLayout::Stochastic,
            machine_size_m: None,
            machines: Vec::new(),
            hall_plan: None,
        }
    }
}

impl ChannelParams {
    /// Checks the channel parameters; errors name the parameter (`channel.…`).
    pub fn validate(&self) -> Result<()> {
        let c = self;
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
        check::positive("channel.hall_height_m", c.hall_height_m)?;
        if c.hall_height_m > MAX_HALL_HEIGHT_M {
            return Err(Error::invalid(
                "channel.hall_height_m",
                c.hall_height_m,
                format!("at most {MAX_HALL_HEIGHT_M} m"),
            ));
        }
        if let Some(r) = c.clutter_density
            && !(0.0..1.0).contains(&r)
        {
            return Err(Error::invalid("channel.clutter_density", r, "must lie in [0, 1)"));
        }
        if let Some(d) = c.clutter_size_m {
            check::positive("channel.clutter_size_m", d)?;
        }
        if let Some(h) = c.clutter_height_m {
            check::non_negative("channel.clutter_height_m", h)?;
            if h > c.hall_height_m {
                return Err(Error::invalid(
                    "channel.clutter_height_m",
                    h,
                    format!("above the hall's height, channel.hall_height_m = {} m", c.hall_height_m),
                ));
            }
        }
        if let Some(d) = c.machine_size_m {
            check::positive("channel.machine_size_m", d)?;
        }
        if c.hall_layout.has_machines() && c.inf_los != LosMode::Drawn {
            return Err(Error::invalid(
                "channel.inf_los",
                c.inf_los.name(),
                format!(
                    "with channel.hall_layout = \"{}\" the machines decide every link's state: leave it \"drawn\"",
                    c.hall_layout.name()
                ),
            ));
        }
        if c.hall_layout != HallLayout::Plan && !c.machines.is_empty() {
            return Err(Error::invalid(
                "channel.machines",
                format!("{} boxes", c.machines.len()),
                "a floor plan is used only with channel.hall_layout = \"plan\"",
            ));
        }
        if c.hall_layout != HallLayout::Drawn && c.machine_size_m.is_some() {
            return Err(Error::invalid(
                "channel.machine_size_m",
                "given",
                "sizes the drawn machines: only with channel.hall_layout = \"drawn\"",
            ));
        }
        if c.fading != FadingKind::Inf && c.hall_layout.has_machines() {
            return Err(Error::invalid(
                "channel.hall_layout",
                c.hall_layout.name(),
                "machines stand in a factory hall: only with channel.fading = \"inf\"",
            ));
        }
        if c.fading != FadingKind::Inf {
            let inf_only = [
                ("channel.clutter_density", c.clutter_density.is_some()),
                ("channel.clutter_size_m", c.clutter_size_m.is_some()),
                ("channel.clutter_height_m", c.clutter_height_m.is_some()),
            ];
            if let Some((name, _)) = inf_only.iter().find(|(_, given)| *given) {
                return Err(Error::invalid(
                    *name,
                    "given",
                    "describes the factory hall: only with channel.fading = \"inf\"",
                ));
            }
        }
        Ok(())
    }

    /// (r, d_c, h_c): the clutter of `fading = "inf"`, the sub-scenario's where not given.
    pub fn clutter(&self) -> (f64, f64, f64) {
        let (r, d, h) = self.inf_subscenario.clutter();
        (
            self.clutter_density.unwrap_or(r),
            self.clutter_size_m.unwrap_or(d),
            self.clutter_height_m.unwrap_or(h),
        )
    }

    /// The side of a drawn machine, m: `machine_size_m`, else d_c.
    pub fn machine_size(&self) -> f64 {
        self.machine_size_m.unwrap_or(self.clutter().1)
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

impl RadioParams {
    /// The sensing link budget (eqs. 3, 5 and 20) of these radio parameters:
    /// [`LinkBudget::of`] them. (It lives with the channel: the radar equation is channel
    /// physics, and the radio parameters know nothing of it.)
    pub fn link_budget(&self) -> LinkBudget {
        LinkBudget::of(self)
    }
}

impl LinkBudget {
    /// Checks that the budget is representable: a radar constant and a noise power that are
    /// normal floating-point numbers. Errors name `radio` (the powers and gains behind it).
    pub fn check(&self) -> Result<()> {
        if self.radar_constant.is_normal() && self.noise_w.is_normal() {
            Ok(())
        } else {
            Err(Error::invalid(
                "radio",
                format!("radar constant {:e} W m^4, noise {:e} W", self.radar_constant, self.noise_w),
                "the link budget over- or underflows; check the powers and gains",
            ))
        }
    }

    /// The radar equation of eq. (3) for the radio parameters `r`: the radar constant
    /// p G_t G_r σ_rcs λ² / (4π)³ and the noise per resource element N0 · Δf · NF.
    pub fn of(r: &RadioParams) -> LinkBudget {
        let gains = db_to_linear(r.tx_gain_dbi + r.rx_gain_dbi);
        let rcs = db_to_linear(r.rcs_dbsm);
        LinkBudget {
            radar_constant: r.tx_power_w() * gains * rcs * r.wavelength_m.powi(2) / (4.0 * PI).powi(3),
            noise_w: r.noise_per_re_w(),
        }
    }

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
