//! Radio parameters (Table I): powers, gains, noise and the carrier.

use crate::error::{Result, check};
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
        Ok(())
    }
}
