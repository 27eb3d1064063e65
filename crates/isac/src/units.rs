//! Unit conversions: dB, dBm, watts and thermal noise; the speed of light.

/// c, the speed of light in vacuum, m/s.
pub const SPEED_OF_LIGHT: f64 = 299_792_458.0;

/// Converts a power ratio in dB to linear scale.
pub fn db_to_linear(db: f64) -> f64 {
    10f64.powf(db / 10.0)
}

/// Converts a linear power ratio to dB.
pub fn linear_to_db(linear: f64) -> f64 {
    10.0 * linear.log10()
}

/// Converts a power in dBm to watts.
pub fn dbm_to_watts(dbm: f64) -> f64 {
    db_to_linear(dbm - 30.0)
}

/// Converts a power in watts to dBm.
pub fn watts_to_dbm(watts: f64) -> f64 {
    linear_to_db(watts) + 30.0
}

/// Thermal noise power in watts over `bandwidth_hz`, for a noise power spectral density
/// `psd_dbm_per_hz` (−174 dBm/Hz at 290 K) and a receiver noise figure `noise_figure_db`.
pub fn noise_power_watts(psd_dbm_per_hz: f64, bandwidth_hz: f64, noise_figure_db: f64) -> f64 {
    dbm_to_watts(psd_dbm_per_hz + noise_figure_db) * bandwidth_hz
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dbm_round_trip() {
        assert!((dbm_to_watts(30.0) - 1.0).abs() < 1e-15);
        assert!((dbm_to_watts(23.0) - 0.199_526_231_496_887_9).abs() < 1e-15);
        assert!((watts_to_dbm(dbm_to_watts(-132.2)) + 132.2).abs() < 1e-12);
    }

    #[test]
    fn noise_over_one_subcarrier() {
        // −174 dBm/Hz over 15 kHz = −132.24 dBm (docs/model.md).
        let n = noise_power_watts(-174.0, 15e3, 0.0);
        assert!((watts_to_dbm(n) + 132.239_087_409_443_2).abs() < 1e-9);
    }
}
