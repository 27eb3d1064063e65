//! Cramér–Rao bounds of the Appendix and beyond it: of a range (RSS, ToA, hybrid) and of a
//! bearing, and the moments of the fading error of an RSS range. The information these bounds
//! give about a position, and the position error bound, are [`crate::information`]'s.
//!
//! With a² = C/d⁴ (C the radar constant of [`LinkBudget`]) and R samples:
//! - eq. (20), the paper's bound for *real* noise: `Var(d̂) ≥ d² σ² / (4 a² R) = d⁶ σ² / (4 C R)`;
//! - for the *circular complex* noise the model actually has (docs/model.md, complex noise), the Fisher
//!   information per sample doubles: `Var(d̂) ≥ d⁶ σ² / (8 C R)`, which the RSS estimator
//!   attains at high SNR.
//!
//! The edge server uses eq. (20) evaluated at an estimated range (the eCRLB) for its weights;
//! only ratios of weights matter there, so the factor 2 changes no result.
//!
//! Beyond the paper (docs/beyond.md): the ToA bound of the per-subcarrier echo,
//! `Var(d̂) ≥ c² σ² / (32π² Σ_m |b_m|² S_f)` with b_m = a·α_m and S_f the pilots' frequency
//! spread (∝ d⁴), and the moments of the noise-free RSS range d̂ = d·G^(−1/4) under flat fading,
//! G = (1/M) Σ_m |α_m|², that the fading-aware weights and the bias correction use.

use crate::geometry::Point;
use crate::params::{FadingKind, LinkBudget, Ranging};
use crate::special::ln_gamma;
use crate::units::SPEED_OF_LIGHT;
use std::f64::consts::PI;

/// Eq. (20): the paper's CRLB of the range at true range `d_m` with `samples` observations, m².
pub fn crlb_range_paper(link: &LinkBudget, d_m: f64, samples: u64) -> f64 {
    d_m.powi(6) * link.noise_w / (4.0 * link.radar_constant * samples as f64)
}

/// The CRLB of the range for circular complex noise: half of eq. (20), m².
pub fn crlb_range_complex(link: &LinkBudget, d_m: f64, samples: u64) -> f64 {
    0.5 * crlb_range_paper(link, d_m, samples)
}

/// eCRLB of the Appendix: eq. (20) at the range d̃ = ‖q̂ − s_n‖ implied by an estimate, m².
pub fn ecrlb(link: &LinkBudget, estimate: Point, ap: Point, samples: u64) -> f64 {
    crlb_range_paper(link, estimate.distance(ap), samples)
}

/// Standard deviation of the RSS range estimator at high SNR (delta method):
/// `(d / (4 √R)) · √(2/SNR + 1/SNR²)` with SNR = a²/σ² per sample, m.
pub fn range_std_delta_method(link: &LinkBudget, d_m: f64, samples: u64) -> f64 {
    let snr = link.snr(d_m);
    d_m / (4.0 * (samples as f64).sqrt()) * (2.0 / snr + 1.0 / (snr * snr)).sqrt()
}

/// The ToA CRLB of the range (docs/beyond.md), m², at true range `d_m` for an echo whose channel
/// energy over the antennas is `antenna_gain_sum` = Σ_m |α_m|² (M under AWGN) and pilots of
/// frequency spread `s_f` = Σ_k L_k (f_k − f̄)² (Hz²): `c² σ² / (32π² a² Σ|α_m|² S_f)` with
/// a² = C/d⁴, so ∝ d⁴.
pub fn crlb_range_toa(link: &LinkBudget, d_m: f64, antenna_gain_sum: f64, s_f: f64) -> f64 {
    SPEED_OF_LIGHT.powi(2) * link.noise_w * d_m.powi(4)
        / (32.0 * PI * PI * link.radar_constant * antenna_gain_sum * s_f)
}

/// [`crlb_range_toa`] at unit mean fading gain, in the terms of a report: `samples` = M·R and
/// the pilots' RMS bandwidth β (S_f = β² R), m².
pub fn crlb_range_toa_report(link: &LinkBudget, d_m: f64, samples: u64, rms_bandwidth_hz: f64) -> f64 {
    crlb_range_toa(link, d_m, 1.0, samples as f64 * rms_bandwidth_hz * rms_bandwidth_hz)
}

/// The noise-only bound of a range by `ranging` at true range `d_m`, m²: the complex-noise RSS
/// bound, the ToA bound at unit mean fading gain, or for hybrid ranging the bound of both
/// measurements of the same pilots combined (1/(1/v_RSS + 1/v_ToA)).
pub fn crlb_range(ranging: Ranging, link: &LinkBudget, d_m: f64, samples: u64, rms_bandwidth_hz: f64) -> f64 {
    match ranging.range_kind() {
        Ranging::Rss | Ranging::RssAoa => crlb_range_complex(link, d_m, samples),
        Ranging::Toa | Ranging::ToaAoa => crlb_range_toa_report(link, d_m, samples, rms_bandwidth_hz),
        Ranging::Hybrid => {
            let rss = crlb_range_complex(link, d_m, samples);
            let toa = crlb_range_toa_report(link, d_m, samples, rms_bandwidth_hz);
            1.0 / (1.0 / rss + 1.0 / toa)
        }
    }
}

/// The variance of a bearing that carries no information: a uniform guess on (−π, π], π²/3
/// rad². Angle variances are capped at it (under Rayleigh fading the echo has no coherent
/// part, and a bound of +∞ would make a one-AP problem singular instead of merely bad).
pub const UNIFORM_BEARING_VARIANCE: f64 = PI * PI / 3.0;

/// How much of the echo is coherent across the antennas (docs/angles.md): the specular power
/// fraction c² (1 under AWGN, κ/(κ+1) under Rician, 0 under Rayleigh) and the diffuse
/// fraction s² = 1 − c², independent across antennas.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coherence {
    /// c², the coherent (specular) power fraction.
    pub specular: f64,
    /// s², the diffuse power fraction.
    pub diffuse: f64,
}

/// The angle CRLB of one AP's echo, rad²: `(s² + σ²/(R a²)) / (c² · G)` with a² = C/d⁴ the echo
/// power at range `d_m`, R = `res` pilot REs per antenna and G the array's angular information
/// ([`crate::array::ArrayGeometry::angular_information`]), capped at
/// [`UNIFORM_BEARING_VARIANCE`].
///
/// With all of the echo coherent (AWGN: c² = 1, s² = 0) this is docs/angles.md's bound,
/// σ²/(Σ_k L_k |b_k|² · G). Under Rician fading the diffuse part σ_s·g_m is, across the
/// antennas, one more white complex Gaussian term of power s²·a² per RE that the pilots sum
/// coherently (it is constant over the subcarriers): after the coherent sum over the R REs of
/// an antenna it has variance s²a²R², beside the noise's σ²R, against the specular signal's
/// c²a²R². The same bound with this total noise is the formula above: at high SNR the angle
/// error no longer falls with the power but stays at s²/(c²G), the Rician floor.
pub fn crlb_angle(link: &LinkBudget, d_m: f64, res: f64, coherence: Coherence, information: f64) -> f64 {
    let a2 = link.echo_power_w(d_m);
    let v = (coherence.diffuse + link.noise_w / (res * a2)) / (coherence.specular * information);
    if v.is_finite() && v > 0.0 { v.min(UNIFORM_BEARING_VARIANCE) } else { UNIFORM_BEARING_VARIANCE }
}

/// E[G^(−s)] for G = (1/M) Σ_m |α_m|² over `antennas` independent unit-power fading draws
/// (docs/beyond.md), 0 < s < M; `None` for frequency-selective fading (and outside 0 < s < M).
///
/// AWGN: 1. Rayleigh: G ~ Gamma(M, 1/M), `E[G^(−s)] = Γ(M − s) M^s / Γ(M)`. Rician(κ): from the
/// Laplace transform of S = Σ|α_m|², `E[e^(−tS)] = (1 + tσ²)^(−M) exp(−tMμ²/(1 + tσ²))` with
/// μ² = κ/(κ+1), σ² = 1/(κ+1), through `E[S^(−s)] = (1/Γ(s)) ∫₀^∞ t^(s−1) E[e^(−tS)] dt`,
/// integrated by the trapezoid rule in ln t (exponentially convergent here).
pub fn fading_inverse_moment(fading: FadingKind, rician_k: f64, antennas: u32, s: f64) -> Option<f64> {
    let m = f64::from(antennas);
    if !(s > 0.0 && s < m) {
        return None;
    }
    match fading {
        FadingKind::Awgn => Some(1.0),
        FadingKind::Tdl | FadingKind::Inf => None,
        FadingKind::Rayleigh => Some((ln_gamma(m - s) - ln_gamma(m) + s * m.ln()).exp()),
        FadingKind::Rician => {
            let sigma2 = 1.0 / (rician_k + 1.0);
            let mu2 = rician_k / (rician_k + 1.0);
            let log_laplace = |t: f64| {
                let d = 1.0 + t * sigma2;
                -m * d.ln() - t * m * mu2 / d
            };
            // ∫ e^{s u} E[e^{−e^u S}] du over u = ln t: the integrand decays as e^{su} below
            // and at least as e^{(s−M)u} above
            let (lo, hi, step) = (-(40.0 / s).min(400.0), (40.0 / (m - s)).min(400.0), 0.01);
            let steps = ((hi - lo) / step) as usize;
            let mut sum = 0.0;
            for i in 0..=steps {
                let u = lo + i as f64 * step;
                let w = if i == 0 || i == steps { 0.5 } else { 1.0 };
                sum += w * (s * u + log_laplace(u.exp())).exp();
            }
            let e_s = sum * step / ln_gamma(s).exp();
            Some(e_s * m.powf(s))
        }
    }
}

/// The noise-free fading error of RSS ranging: (E[d̂/d], Var(d̂/d)) = (E[G^(−1/4)],
/// E[G^(−1/2)] − E[G^(−1/4)]²) for d̂ = d·G^(−1/4) (docs/beyond.md); `None` for frequency-selective
/// fading.
pub fn rss_fading_moments(fading: FadingKind, rician_k: f64, antennas: u32) -> Option<(f64, f64)> {
    let mean = fading_inverse_moment(fading, rician_k, antennas, 0.25)?;
    let second = fading_inverse_moment(fading, rician_k, antennas, 0.5)?;
    Some((mean, (second - mean * mean).max(0.0)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::RadioParams;

    #[test]
    fn ecrlb_formula_by_hand() {
        // d = 100 m, R = 168: d⁶ σ² (4π)³ / (4 R p G σ λ²).
        let radio = RadioParams::default();
        let link = radio.link_budget();
        let sigma2 = 1e-3 * 10f64.powf(-17.4) * 15e3;
        let p = 1e-3 * 10f64.powf(2.3);
        let by_hand = 1e12 * sigma2 * (4.0 * std::f64::consts::PI).powi(3) / (4.0 * 168.0 * p * 0.03 * 0.03);
        let value = ecrlb(&link, Point::new(100.0, 0.0), Point::new(0.0, 0.0), 168);
        assert!((value / by_hand - 1.0).abs() < 1e-12, "{value} vs {by_hand}");
        // docs/model.md: √CRLB of eq. (20) at 100 m is 0.99 m; the complex bound is 0.70 m.
        assert!((value.sqrt() - 0.99).abs() < 0.01, "{}", value.sqrt());
        assert!((crlb_range_complex(&link, 100.0, 168).sqrt() - 0.70).abs() < 0.01);
        // the estimator's std at high SNR approaches the complex bound (docs/model.md: 0.71 m)
        assert!((range_std_delta_method(&link, 100.0, 168) - 0.71).abs() < 0.01);
    }

    #[test]
    fn toa_bound_matches_its_closed_form() {
        // At 50 m, M = 1, one RB of REs: about 1.6 m (contiguous, β ≈ 52 kHz) vs 1.6 cm (comb
        // L = 1 over 106 RBs, β ≈ 5.09 MHz).
        use crate::params::{FrameParams, PilotKind};
        use crate::pilots::PilotLayout;
        let link = RadioParams::default().link_budget();
        let f = FrameParams::default();
        let contiguous = PilotLayout::new(PilotKind::Contiguous, 1, 1, &f, 15e3).unwrap();
        let comb = PilotLayout::new(PilotKind::Comb, 1, 1, &f, 15e3).unwrap();
        let std = |p: &PilotLayout| crlb_range_toa(&link, 50.0, 1.0, p.frequency_spread_hz2()).sqrt();
        assert!((std(&contiguous) - 1.6).abs() < 0.05, "{}", std(&contiguous));
        assert!((std(&comb) - 0.016).abs() < 0.0005, "{}", std(&comb));
        // the report form, and ∝ d⁴
        let r = crlb_range_toa_report(&link, 50.0, 168, comb.rms_bandwidth_hz());
        assert!((r / std(&comb).powi(2) - 1.0).abs() < 1e-12);
        assert!((crlb_range_toa_report(&link, 100.0, 168, comb.rms_bandwidth_hz()) / r - 16.0).abs() < 1e-9);
        // hybrid: both informations add
        let h = crlb_range(Ranging::Hybrid, &link, 50.0, 168, comb.rms_bandwidth_hz());
        let sum = 1.0 / crlb_range_complex(&link, 50.0, 168) + 1.0 / r;
        assert!((h * sum - 1.0).abs() < 1e-12);
    }

    #[test]
    fn fading_moments_match_their_closed_forms() {
        // M = 1 Rayleigh: E[d̂] = Γ(3/4) d = 1.225 d (a 22 % bias), std 0.52 d
        let (mean, var) = rss_fading_moments(FadingKind::Rayleigh, 7.0, 1).unwrap();
        assert!((mean - 1.2254).abs() < 1e-4 && (var.sqrt() - 0.520_39).abs() < 1e-5, "{mean} {var}");
        // the Laplace-transform integral reproduces the Rayleigh closed form (κ = 0)
        for m in [1u32, 2, 4, 16, 64] {
            for s in [0.25, 0.5] {
                let closed = fading_inverse_moment(FadingKind::Rayleigh, 0.0, m, s).unwrap();
                let integral = fading_inverse_moment(FadingKind::Rician, 0.0, m, s).unwrap();
                assert!((integral / closed - 1.0).abs() < 1e-10, "M = {m}, s = {s}: {integral} vs {closed}");
            }
        }
        // Rician tends to AWGN as κ grows, and the moments shrink with M
        let strong = rss_fading_moments(FadingKind::Rician, 1e6, 4).unwrap();
        assert!((strong.0 - 1.0).abs() < 1e-5 && strong.1 < 1e-6, "{strong:?}");
        let (m1, m16) = (
            rss_fading_moments(FadingKind::Rician, 7.0, 1).unwrap(),
            rss_fading_moments(FadingKind::Rician, 7.0, 16).unwrap(),
        );
        assert!(m1.0 > m16.0 && m1.1 > m16.1 && m16.0 > 1.0);
        assert_eq!(rss_fading_moments(FadingKind::Awgn, 7.0, 3), Some((1.0, 0.0)));
        assert_eq!(rss_fading_moments(FadingKind::Tdl, 7.0, 3), None);
    }
}
