//! The range rate from the Doppler shift of an echo across its pilot symbols (a foundation of
//! the moving-target work; the echo keeps its symbols apart with `sensing.doppler`).
//!
//! A target closing at radial velocity v_r shifts the echo by f_D = 2 v_r/λ (200 Hz at 3 m/s and
//! λ = 3 cm). On subcarrier k of antenna m, the L pilot symbols T_sym apart (71.4 µs at 15 kHz
//! with the cyclic prefix) see
//!
//! Y_{m,k,l} = b_{m,k} e^{j2π f_D l T_sym} + N_{m,k,l},  N ~ CN(0, σ²),
//!
//! with unknown complex gains b_{m,k} (the echo's amplitude, delay phase and fading). The ML
//! estimate maximises Φ(f) = Σ_{m,k} |Σ_l Y_{m,k,l} e^{−j2π f l T_sym}|², computed from the lag
//! sums r_d = Σ_{m,k} Σ_l Y_{m,k,l+d} Y*_{m,k,l} as Φ(f) = r_0 + 2 Re Σ_{d≥1} r_d e^{−j2π f d T_sym}
//! (a ULA's lag-sum spectrum, [`super::aoa`], at u = −2 f T_sym): a grid over the unambiguous
//! band [−1/(2T_sym), 1/(2T_sym)), then the angle search's refinement of its best maxima
//! (Newton steps with the analytic derivatives between their neighbours). Its bound, for unknown gains,
//!
//! var(f̂_D) ≥ 6σ² / (4π² T_sym² · Σ_{m,k} |b_{m,k}|² · L(L² − 1)),
//!
//! is [`doppler_crlb`]; v̂_r = λ f̂_D/2.

use super::aoa::{lag_spectrum, refine_peaks};
use crate::error::{Error, Result};
use rustfft::num_complex::Complex64;
use std::f64::consts::PI;

/// Grid points over the unambiguous band: 16 per symbol, at least 64.
fn grid_points(symbols: usize) -> usize {
    (16 * symbols).max(64)
}

/// The Doppler shift (Hz) of the echoes `y`: `y[c][l]` is symbol l of channel c (one channel per
/// antenna and subcarrier), every channel with the same L ≥ 2 symbols, `t_sym` seconds apart.
pub fn estimate_doppler(y: &[Vec<Complex64>], t_sym: f64) -> Result<f64> {
    let symbols = y.first().map_or(0, Vec::len);
    if let Some(c) = y.iter().position(|c| c.len() != symbols) {
        return Err(Error::InvalidReport(format!(
            "channel {c} has {} symbols, channel 0 {symbols}",
            y[c].len()
        )));
    }
    let flat: Vec<Complex64> = y.iter().flatten().copied().collect();
    estimate_doppler_symbols(&flat, symbols, t_sym)
}

/// [`estimate_doppler`] of channels laid out one after the other: `y[c·L + l]` is symbol l of
/// channel c, L = `symbols`.
pub fn estimate_doppler_symbols(y: &[Complex64], symbols: usize, t_sym: f64) -> Result<f64> {
    if symbols < 2 {
        return Err(Error::invalid(
            "sensing.doppler",
            true,
            format!("the Doppler shift needs L >= 2 pilot symbols per subcarrier; the echo has {symbols}"),
        ));
    }
    if !y.len().is_multiple_of(symbols) {
        return Err(Error::InvalidReport(format!(
            "{} samples are not channels of {symbols} symbols",
            y.len()
        )));
    }
    if !(t_sym.is_finite() && t_sym > 0.0) {
        return Err(Error::invalid("t_sym", t_sym, "must be a finite symbol period > 0 s"));
    }
    let lags: Vec<Complex64> = (0..symbols)
        .map(|d| {
            y.chunks_exact(symbols)
                .map(|c| (d..symbols).map(|l| c[l] * c[l - d].conj()).sum::<Complex64>())
                .sum()
        })
        .collect();
    // Φ(f) is the lag-sum spectrum Λ(u) at u = −2 f T_sym (πlu = −2π f l T_sym), so
    // Φ' = −2T Λ' and Φ'' = 4T² Λ''
    let phi = |f: f64| {
        let (value, slope, curvature) = lag_spectrum(&lags, -2.0 * f * t_sym);
        (value, -2.0 * t_sym * slope, 4.0 * t_sym * t_sym * curvature)
    };
    let band = 1.0 / t_sym;
    let g = grid_points(symbols);
    let h = band / g as f64;
    let from = -0.5 * band;
    let spectrum: Vec<f64> = (0..g).map(|i| phi(from + h * i as f64).0).collect();
    let (f, _) = refine_peaks(&spectrum, from, h, phi);
    // wrapped into the band
    Ok((f + 0.5 * band).rem_euclid(band) - 0.5 * band)
}

/// The CRLB of f̂_D (Hz²) for unknown gains: 6σ²/(4π² T² Σ|b|² L(L² − 1)), with `gain_energy`
/// = Σ_{m,k} |b_{m,k}|² and σ² = `noise_var` (per symbol and channel).
pub fn doppler_crlb(noise_var: f64, gain_energy: f64, symbols: usize, t_sym: f64) -> f64 {
    let l = symbols as f64;
    6.0 * noise_var / (4.0 * PI * PI * t_sym * t_sym * gain_energy * l * (l * l - 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_distr::{Distribution, StandardNormal};
    use std::f64::consts::TAU;

    /// RMSE of `draws` estimates of f_D = 200 Hz over `channels` channels of random unit gains,
    /// L = `symbols` symbols 71.4 µs apart at `snr_db` per symbol, over √CRLB.
    fn rmse_over_bound(snr_db: f64, symbols: usize, channels: usize, draws: usize, seed: u64) -> f64 {
        let (t_sym, f_d) = (71.4e-6, 200.0);
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
        let noise_var = 10f64.powf(-snr_db / 10.0);
        let sd = (noise_var / 2.0).sqrt();
        let mut se = 0.0;
        for _ in 0..draws {
            let y: Vec<Vec<Complex64>> = (0..channels)
                .map(|_| {
                    let b = Complex64::from_polar(1.0, rng.random::<f64>() * TAU);
                    (0..symbols)
                        .map(|l| {
                            let (re, im): (f64, f64) =
                                (StandardNormal.sample(&mut rng), StandardNormal.sample(&mut rng));
                            b * Complex64::from_polar(1.0, TAU * f_d * l as f64 * t_sym)
                                + Complex64::new(sd * re, sd * im)
                        })
                        .collect()
                })
                .collect();
            se += (estimate_doppler(&y, t_sym).unwrap() - f_d).powi(2);
        }
        (se / draws as f64).sqrt() / doppler_crlb(noise_var, channels as f64, symbols, t_sym).sqrt()
    }

    /// The estimator against its bound, 24 channels (12 subcarriers × 2 antennas), 4000 draws
    /// per case (the RMSE ratio's standard error is about 1.1 %, so ±5 % is over 4 SE):
    /// at 10 dB per symbol it reaches the CRLB; at 0 dB per symbol the unknown gains cost what
    /// the noise-by-noise terms of the lag sums add, a factor √(1 + 1/(L·SNR)) on the RMSE
    /// (1.118 at L = 4, 1.035 at L = 14), which the measured ratios follow.
    #[test]
    fn the_doppler_estimate_reaches_its_bound() {
        for (snr_db, symbols, seed) in [(10.0f64, 4usize, 4u64), (0.0, 4, 5), (0.0, 14, 6), (10.0, 14, 7)] {
            let ratio = rmse_over_bound(snr_db, symbols, 24, 4000, seed);
            let snr = 10f64.powf(snr_db / 10.0);
            let expected = (1.0 + 1.0 / (symbols as f64 * snr)).sqrt();
            println!(
                "Doppler, L = {symbols}, {snr_db} dB per symbol: RMSE / sqrt(CRLB) = {ratio:.4} (expected {expected:.4})"
            );
            assert!(
                (ratio / expected - 1.0).abs() < 0.05,
                "L = {symbols}, {snr_db} dB: {ratio} against {expected}"
            );
        }
    }

    #[test]
    fn noise_free_shifts_are_exact_and_one_symbol_is_an_error() {
        let t_sym = 71.4e-6;
        for f_d in [-6000.0, -200.0, 0.0, 13.7, 3100.0] {
            let y = vec![
                (0..6).map(|l| Complex64::from_polar(2.0, 0.3 + TAU * f_d * l as f64 * t_sym)).collect(),
            ];
            let f = estimate_doppler(&y, t_sym).unwrap();
            assert!((f - f_d).abs() < 1e-6, "{f_d}: {f}");
        }
        let e = estimate_doppler(&[vec![Complex64::new(1.0, 0.0)]], t_sym).unwrap_err().to_string();
        assert!(e.contains("sensing.doppler") && e.contains("L >= 2"), "{e}");
        assert!(
            estimate_doppler(&[vec![Complex64::new(1.0, 0.0); 3], vec![Complex64::new(1.0, 0.0); 2]], t_sym)
                .is_err()
        );
    }
}
