//! Cramér–Rao bounds of the Appendix and the position error bound.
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

use crate::geometry::{Point, Sym2};
use crate::params::{FadingKind, LinkBudget, Ranging};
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

/// Adds the information of a bearing from anchor `s` about a position `q` to `fim`:
/// `g gᵀ / var` with `g = (−sin θ, cos θ)/‖q − s‖`, the gradient of the bearing θ = ∠(q − s)
/// (the unit vector perpendicular to the line of sight over the range, docs/angles.md). Anchors
/// within 1 nm of `q` are skipped.
pub fn add_bearing_information(fim: &mut Sym2, q: Point, s: Point, var: f64) {
    let v = q - s;
    let d2 = v.norm_sq();
    if d2 > 1e-18 {
        fim.add_rank_one(1.0 / (var * d2), Point::new(-v.y, v.x) * (1.0 / d2.sqrt()));
    }
}

/// ln Γ(x) for x > 0 (Lanczos, g = 7, 9 terms: relative error below 1e-14).
pub fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // reflection: Γ(x) Γ(1 − x) = π / sin(πx)
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + 7.5;
    let sum = G.iter().enumerate().skip(1).fold(G[0], |acc, (i, g)| acc + g / (x + i as f64));
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// Q(a, x) = Γ(a, x)/Γ(a), the upper regularised incomplete gamma function (a > 0, x ≥ 0): its
/// series below x = a + 1, its continued fraction (modified Lentz) above.
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if x.is_nan() || x <= 0.0 {
        return 1.0;
    }
    let log_prefactor = -x + a * x.ln() - ln_gamma(a);
    if x < a + 1.0 {
        let (mut term, mut sum, mut n) = (1.0 / a, 1.0 / a, a);
        for _ in 0..1000 {
            n += 1.0;
            term *= x / n;
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        (1.0 - sum * log_prefactor.exp()).clamp(0.0, 1.0)
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..1000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-16 {
                break;
            }
        }
        (log_prefactor.exp() * h).clamp(0.0, 1.0)
    }
}

/// P(χ²_dof ≥ x), the survival function of the chi-square law with `dof` ≥ 1 degrees of freedom.
pub fn chi2_survival(x: f64, dof: usize) -> f64 {
    gamma_q(dof.max(1) as f64 / 2.0, x / 2.0)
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

/// Fisher information of independent range measurements about a position `q`:
/// `J = Σ_n u_n u_nᵀ / var_n` with `u_n = (q − s_n)/‖q − s_n‖` (the `HᵀWH` of eq. 10 with
/// `W = diag(1/var_n)`), for `(s_n, var_n)` pairs. Anchors within 1 nm of `q` have no direction
/// and are skipped.
pub fn range_fisher_information(q: Point, anchors: impl IntoIterator<Item = (Point, f64)>) -> Sym2 {
    let mut fim = Sym2::default();
    for (s, var) in anchors {
        let d = q.distance(s);
        if d > 1e-9 {
            fim.add_rank_one(1.0 / var, (q - s) * (1.0 / d));
        }
    }
    fim
}

/// The determinant of an information matrix, when it is invertible (det > 1e-12 · tr²).
pub fn invertible(fim: &Sym2) -> Option<f64> {
    let det = fim.det();
    (det > 1e-12 * fim.trace().powi(2)).then_some(det)
}

/// Position error bound √tr(J⁻¹) at the true target `target` for independent ranges from
/// `aps` with variances `variance(d)` at the true ranges d, m. `None` when J is singular or the
/// target sits on an AP.
pub fn position_error_bound_with(aps: &[Point], target: Point, variance: impl Fn(f64) -> f64) -> Option<f64> {
    if aps.iter().any(|s| target.distance(*s) < 1e-9) {
        return None;
    }
    let fim = range_fisher_information(target, aps.iter().map(|&s| (s, variance(target.distance(s)))));
    invertible(&fim).map(|det| (fim.trace() / det).sqrt())
}

/// Position error bound √tr(J⁻¹) at the true target `target` for ranges and bearings from
/// `aps`: `variances(n, d, θ)` gives the range and bearing variances of AP `n` at the true
/// range d and bearing θ of the target from it (m², rad²). `None` when J is singular or the
/// target sits on an AP.
pub fn position_error_bound_angles(
    aps: &[Point],
    target: Point,
    variances: impl Fn(usize, f64, f64) -> (f64, f64),
) -> Option<f64> {
    if aps.iter().any(|s| target.distance(*s) < 1e-9) {
        return None;
    }
    let mut fim = Sym2::default();
    for (n, &s) in aps.iter().enumerate() {
        let v = target - s;
        let d = v.norm();
        let (var_r, var_b) = variances(n, d, v.y.atan2(v.x));
        fim.add_rank_one(1.0 / var_r, v * (1.0 / d));
        add_bearing_information(&mut fim, target, s, var_b);
    }
    invertible(&fim).map(|det| (fim.trace() / det).sqrt())
}

/// Position error bound √tr(J⁻¹) at the true target with the complex-noise range bounds —
/// the WGDOP of eq. (10) evaluated with true distances. `None` when J is singular or the
/// target sits on an AP.
pub fn position_error_bound(link: &LinkBudget, aps: &[Point], target: Point, samples: u64) -> Option<f64> {
    if aps.iter().any(|s| target.distance(*s) < 1e-9) {
        return None;
    }
    let fim = range_fisher_information(
        target,
        aps.iter().map(|&s| (s, crlb_range_complex(link, target.distance(s), samples))),
    );
    invertible(&fim).map(|det| (fim.trace() / det).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::RadioParams;

    #[test]
    fn the_chi_square_tail_has_its_tabulated_values() {
        // the 5 % and 0.1 % points of χ²_1, χ²_2, χ²_5, χ²_30
        for (x, dof, p) in [
            (3.841_458_820_694_124, 1, 0.05),
            (10.827_566_170_662_733, 1, 0.001),
            (5.991_464_547_107_979, 2, 0.05),
            (11.070_497_693_516_351, 5, 0.05),
            (43.772_971_825_742_19, 30, 0.05),
        ] {
            let got = chi2_survival(x, dof);
            assert!((got / p - 1.0).abs() < 1e-9, "χ²_{dof} at {x}: {got} vs {p}");
        }
        // even dof: Q(m, y) = e^{−y} Σ_{k<m} y^k/k! exactly (dof = 30: m = 15)
        for x in [5.0, 20.0, 29.0, 31.0, 59.703_066_461_166_5, 120.0] {
            let y: f64 = x / 2.0;
            let (mut term, mut sum) = (1.0, 1.0);
            for k in 1..15 {
                term *= y / k as f64;
                sum += term;
            }
            let exact = (-y).exp() * sum;
            assert!(
                (chi2_survival(x, 30) / exact - 1.0).abs() < 1e-10,
                "{x}: {} vs {exact}",
                chi2_survival(x, 30)
            );
        }
        // χ²_2 is exponential: exp(−x/2), on both sides of the series/fraction switch
        for x in [0.1, 1.0, 2.9, 3.1, 20.0, 200.0] {
            assert!((chi2_survival(x, 2) / (-x / 2.0f64).exp() - 1.0).abs() < 1e-12, "{x}");
        }
        assert_eq!(chi2_survival(0.0, 3), 1.0);
        assert!(chi2_survival(1e6, 3) == 0.0);
        // Γ(5) = 24, Γ(1/2) = √π
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-13);
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-13);
    }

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
    fn peb_of_a_symmetric_geometry() {
        // three APs at 120° on a circle of radius d: J = (3/2)/CRLB · I, tr J⁻¹ = 4 CRLB / 3.
        let link = RadioParams::default().link_budget();
        let d = 50.0;
        let aps: Vec<Point> = (0..3)
            .map(|i| {
                let phi = i as f64 * std::f64::consts::TAU / 3.0;
                Point::new(d * phi.cos(), d * phi.sin())
            })
            .collect();
        let peb = position_error_bound(&link, &aps, Point::default(), 168).unwrap();
        let expected = (4.0 * crlb_range_complex(&link, d, 168) / 3.0).sqrt();
        assert!((peb / expected - 1.0).abs() < 1e-12);
        // collinear anchors through the target: singular
        let line = [Point::new(-1.0, 0.0), Point::new(2.0, 0.0), Point::new(5.0, 0.0)];
        assert_eq!(position_error_bound(&link, &line, Point::new(10.0, 0.0), 168), None);
        // the general form with the RSS bound is the same number
        let general =
            position_error_bound_with(&aps, Point::default(), |d| crlb_range_complex(&link, d, 168)).unwrap();
        assert_eq!(general.to_bits(), peb.to_bits());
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
    fn gamma_function() {
        // Γ(n) = (n − 1)!, Γ(1/2) = √π, Γ(3/4) = 1.2254167024651776
        for (n, fact) in [(1.0, 1.0), (2.0, 1.0), (5.0, 24.0), (11.0, 3_628_800.0)] {
            assert!((ln_gamma(n) - f64::ln(fact)).abs() < 1e-12, "{n}");
        }
        assert!((ln_gamma(0.5).exp() - PI.sqrt()).abs() < 1e-13);
        assert!((ln_gamma(0.75).exp() - 1.225_416_702_465_177_6).abs() < 1e-13);
        assert!((ln_gamma(0.25).exp() - 3.625_609_908_221_908).abs() < 1e-12);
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
