//! The range rate from the Doppler shift of an echo across its pilot symbols (a foundation of
//! the moving-target work: the echo model does not keep its symbols apart yet).
//!
//! A target closing at radial velocity v_r shifts the echo by f_D = 2 v_r/λ (200 Hz at 3 m/s and
//! λ = 3 cm). On subcarrier k of antenna m, the L pilot symbols T_sym apart (71.4 µs at 15 kHz
//! with the cyclic prefix) see
//!
//! Y_{m,k,l} = b_{m,k} e^{j2π f_D l T_sym} + N_{m,k,l},  N ~ CN(0, σ²),
//!
//! with unknown complex gains b_{m,k} (the echo's amplitude, delay phase and fading). The ML
//! estimate maximises Φ(f) = Σ_{m,k} |Σ_l Y_{m,k,l} e^{−j2π f l T_sym}|², computed from the lag
//! sums r_d = Σ_{m,k} Σ_l Y_{m,k,l+d} Y*_{m,k,l} as Φ(f) = r_0 + 2 Re Σ_{d≥1} r_d e^{−j2π f d T_sym}:
//! a grid over the unambiguous band [−1/(2T_sym), 1/(2T_sym)), then Newton steps with the
//! analytic derivatives between the best grid point's neighbours. Its bound, for unknown gains,
//!
//! var(f̂_D) ≥ 6σ² / (4π² T_sym² · Σ_{m,k} |b_{m,k}|² · L(L² − 1)),
//!
//! is [`doppler_crlb`]; v̂_r = λ f̂_D/2.

use crate::error::{Error, Result};
use rustfft::num_complex::Complex64;
use std::f64::consts::{PI, TAU};

/// Grid points over the unambiguous band: 16 per symbol, at least 64.
fn grid_points(symbols: usize) -> usize {
    (16 * symbols).max(64)
}

/// Φ(f) and its first two derivatives from the lag sums `lags` (r_0, r_1, …), T = `t_sym`.
fn objective(lags: &[Complex64], f: f64, t_sym: f64) -> (f64, f64, f64) {
    let (mut value, mut slope, mut curvature) = (lags.first().map_or(0.0, |r| r.re), 0.0, 0.0);
    for (d, r) in lags.iter().enumerate().skip(1) {
        let w = TAU * d as f64 * t_sym;
        let e = Complex64::from_polar(1.0, -w * f);
        let t = r * e;
        value += 2.0 * t.re;
        // d/df Re(r e^{−jwf}) = w Im(r e^{−jwf}); d²/df² = −w² Re(r e^{−jwf})
        slope += 2.0 * w * t.im;
        curvature -= 2.0 * w * w * t.re;
    }
    (value, slope, curvature)
}

/// The Doppler shift (Hz) of the echoes `y`: `y[c][l]` is symbol l of channel c (one channel per
/// antenna and subcarrier), every channel with the same L ≥ 2 symbols, `t_sym` seconds apart.
pub fn estimate_doppler(y: &[Vec<Complex64>], t_sym: f64) -> Result<f64> {
    let symbols = y.first().map_or(0, Vec::len);
    if symbols < 2 {
        return Err(Error::invalid(
            "sensing.doppler",
            true,
            format!("the Doppler shift needs L >= 2 pilot symbols per subcarrier; the echo has {symbols}"),
        ));
    }
    if let Some(c) = y.iter().position(|c| c.len() != symbols) {
        return Err(Error::InvalidReport(format!(
            "channel {c} has {} symbols, channel 0 {symbols}",
            y[c].len()
        )));
    }
    if !(t_sym.is_finite() && t_sym > 0.0) {
        return Err(Error::invalid("t_sym", t_sym, "must be a finite symbol period > 0 s"));
    }
    let lags: Vec<Complex64> = (0..symbols)
        .map(|d| y.iter().map(|c| (d..symbols).map(|l| c[l] * c[l - d].conj()).sum::<Complex64>()).sum())
        .collect();
    let band = 1.0 / t_sym;
    let g = grid_points(symbols);
    let h = band / g as f64;
    let at = |i: usize| -0.5 * band + h * i as f64;
    let best = (0..g).map(|i| (objective(&lags, at(i), t_sym).0, i)).max_by(|a, b| a.0.total_cmp(&b.0));
    let centre = at(best.map_or(0, |b| b.1));
    // Newton on Φ' = 0 within [centre − h, centre + h], bisecting where Φ is not concave there
    let (mut lo, mut hi, mut f) = (centre - h, centre + h, centre);
    let mut best = (f, objective(&lags, f, t_sym).0);
    for _ in 0..60 {
        let (value, slope, curvature) = objective(&lags, f, t_sym);
        if value > best.1 {
            best = (f, value);
        }
        if slope > 0.0 {
            lo = f;
        } else {
            hi = f;
        }
        let next = f - slope / curvature;
        let step = if curvature < 0.0 && next > lo && next < hi { next } else { 0.5 * (lo + hi) };
        if (step - f).abs() <= 1e-12 * h || hi - lo <= 1e-12 * h {
            f = step;
            break;
        }
        f = step;
    }
    let v = objective(&lags, f, t_sym).0;
    let f = if v >= best.1 { f } else { best.0 };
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
