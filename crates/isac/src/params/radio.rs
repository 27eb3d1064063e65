//! Radio parameters (Table I): powers, gains, noise and the carrier, with the 5G NR
//! numerology μ (docs/multipath.md): Δf = 15·2^μ kHz, a slot of 1/2^μ ms, and the largest
//! carrier of N_RB resource blocks per channel bandwidth (TS 38.101-1/-2, Table 5.3.2-1).

use crate::error::{Error, Result, check};
use crate::units::{dbm_to_watts, noise_power_watts};
use serde::{Deserialize, Serialize};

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
    /// Receiver noise figure, dB (not in the paper; docs/model.md: 0).
    pub noise_figure_db: f64,
    /// Subcarrier spacing, Hz: the noise bandwidth of one resource element. Paper: 15 kHz.
    pub subcarrier_spacing_hz: f64,
    /// B_T, system bandwidth, Hz. Paper: 20 MHz.
    pub bandwidth_hz: f64,
    /// μ, the 5G NR numerology (0..=3). Absent: the grid is the one given by
    /// `radio.subcarrier_spacing_hz` and `frame.*` (the paper's: μ = 0 in effect). Given, it
    /// fixes Δf = 15·2^μ kHz, the slot (1/2^μ ms) and the frame's 10·2^μ slots, and the carrier
    /// must be an NR channel bandwidth of that spacing (docs/multipath.md).
    pub numerology: Option<u32>,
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
            numerology: None,
        }
    }
}

impl RadioParams {
    /// Transmit power p_n, W.
    pub fn tx_power_w(&self) -> f64 {
        dbm_to_watts(self.tx_power_dbm)
    }

    /// σ² of one resource element: N0 · Δf · NF, W (docs/model.md: ≈ −132.2 dBm).
    pub fn noise_per_re_w(&self) -> f64 {
        noise_power_watts(self.noise_psd_dbm_per_hz, self.subcarrier_spacing_hz, self.noise_figure_db)
    }
}

impl RadioParams {
    /// Checks the radio parameters, and that their link budget is representable; errors name
    /// the parameter (`radio.…`).
    pub fn validate(&self) -> Result<()> {
        let r = self;
        check::positive("radio.wavelength_m", r.wavelength_m)?;
        check::finite("radio.tx_power_dbm", r.tx_power_dbm)?;
        check::finite("radio.rcs_dbsm", r.rcs_dbsm)?;
        check::finite("radio.tx_gain_dbi", r.tx_gain_dbi)?;
        check::finite("radio.rx_gain_dbi", r.rx_gain_dbi)?;
        check::finite("radio.noise_psd_dbm_per_hz", r.noise_psd_dbm_per_hz)?;
        check::non_negative("radio.noise_figure_db", r.noise_figure_db)?;
        check::positive("radio.subcarrier_spacing_hz", r.subcarrier_spacing_hz)?;
        check::positive("radio.bandwidth_hz", r.bandwidth_hz)?;
        if let Some(mu) = r.numerology {
            check::within("radio.numerology", mu.into(), 0, MAX_NUMEROLOGY.into())?;
            let spacing = Numerology(mu).subcarrier_spacing_hz();
            if r.subcarrier_spacing_hz != spacing {
                return Err(Error::invalid(
                    "radio.subcarrier_spacing_hz",
                    r.subcarrier_spacing_hz,
                    format!(
                        "radio.numerology = {mu} fixes the subcarrier spacing at {spacing} Hz (leave it out)"
                    ),
                ));
            }
            let widths = channel_bandwidths(spacing);
            if !widths.iter().any(|(b, _)| *b == r.bandwidth_hz) {
                let list: Vec<String> = widths.iter().map(|(b, _)| format!("{}", b / 1e6)).collect();
                return Err(Error::invalid(
                    "radio.bandwidth_hz",
                    r.bandwidth_hz,
                    format!(
                        "not an NR channel bandwidth at {} kHz (radio.numerology = {mu}): one of {} MHz",
                        spacing / 1e3,
                        list.join(", ")
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The largest N_RB of the carrier in 5G NR (TS 38.101-1/-2, Table 5.3.2-1), when its
    /// (Δf, B_T) is an NR pair; `None` for a carrier NR does not define.
    pub fn max_rbs(&self) -> Option<u32> {
        channel_bandwidths(self.subcarrier_spacing_hz)
            .iter()
            .find(|(b, _)| *b == self.bandwidth_hz)
            .map(|(_, n)| *n)
    }
}

/// The largest numerology μ accepted (120 kHz, FR2).
pub const MAX_NUMEROLOGY: u32 = 3;

/// A 5G NR numerology μ: Δf = 15·2^μ kHz, slots of 1/2^μ ms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Numerology(pub u32);

impl Numerology {
    /// Δf = 15·2^μ kHz, Hz.
    pub fn subcarrier_spacing_hz(self) -> f64 {
        15e3 * f64::from(1u32 << self.0.min(16))
    }

    /// The slot of 14 OFDM symbols, 1/2^μ ms.
    pub fn slot_ms(self) -> f64 {
        1.0 / f64::from(1u32 << self.0.min(16))
    }

    /// The carrier a study of this numerology uses when it names no bandwidth: the paper's
    /// 20 MHz at 15 kHz, 100 MHz at 30 and 60 kHz (FR1), 400 MHz at 120 kHz (FR2), Hz.
    pub fn default_bandwidth_hz(self) -> f64 {
        match self.0 {
            0 => 20e6,
            1 | 2 => 100e6,
            _ => 400e6,
        }
    }
}

/// (channel bandwidth B_T in Hz, the largest N_RB) of the NR carriers at spacing `scs_hz`
/// (TS 38.101-1 Table 5.3.2-1 for FR1 at 15, 30, 60 kHz; TS 38.101-2 Table 5.3.2-1 for FR2 at
/// 60 and 120 kHz; 60 kHz lists both ranges). Empty for a spacing NR does not use.
pub fn channel_bandwidths(scs_hz: f64) -> &'static [(f64, u32)] {
    const KHZ15: [(f64, u32); 8] =
        [(5e6, 25), (10e6, 52), (15e6, 79), (20e6, 106), (25e6, 133), (30e6, 160), (40e6, 216), (50e6, 270)];
    const KHZ30: [(f64, u32); 13] = [
        (5e6, 11),
        (10e6, 24),
        (15e6, 38),
        (20e6, 51),
        (25e6, 65),
        (30e6, 78),
        (40e6, 106),
        (50e6, 133),
        (60e6, 162),
        (70e6, 189),
        (80e6, 217),
        (90e6, 245),
        (100e6, 273),
    ];
    const KHZ60: [(f64, u32); 13] = [
        (10e6, 11),
        (15e6, 18),
        (20e6, 24),
        (25e6, 31),
        (30e6, 38),
        (40e6, 51),
        (50e6, 65),
        (60e6, 79),
        (70e6, 93),
        (80e6, 107),
        (90e6, 121),
        (100e6, 135),
        (200e6, 264),
    ];
    const KHZ120: [(f64, u32); 4] = [(50e6, 32), (100e6, 66), (200e6, 132), (400e6, 264)];
    match scs_hz {
        15e3 => &KHZ15,
        30e3 => &KHZ30,
        60e3 => &KHZ60,
        120e3 => &KHZ120,
        _ => &[],
    }
}
