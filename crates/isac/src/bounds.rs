//! Cramér–Rao bounds of the Appendix and the position error bound.
//!
//! With a² = C/d⁴ (C the radar constant of [`LinkBudget`]) and R samples:
//! - eq. (20), the paper's bound for *real* noise: `Var(d̂) ≥ d² σ² / (4 a² R) = d⁶ σ² / (4 C R)`;
//! - for the *circular complex* noise the model actually has (MODEL.md, errata 1), the Fisher
//!   information per sample doubles: `Var(d̂) ≥ d⁶ σ² / (8 C R)`, which the RSS estimator
//!   attains at high SNR.
//!
//! The edge server uses eq. (20) evaluated at an estimated range (the eCRLB) for its weights;
//! only ratios of weights matter there, so the factor 2 changes no result.

use crate::geometry::{Point, Sym2};
use crate::params::LinkBudget;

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
    fn ecrlb_formula_by_hand() {
        // d = 100 m, R = 168: d⁶ σ² (4π)³ / (4 R p G σ λ²).
        let radio = RadioParams::default();
        let link = radio.link_budget();
        let sigma2 = 1e-3 * 10f64.powf(-17.4) * 15e3;
        let p = 1e-3 * 10f64.powf(2.3);
        let by_hand = 1e12 * sigma2 * (4.0 * std::f64::consts::PI).powi(3) / (4.0 * 168.0 * p * 0.03 * 0.03);
        let value = ecrlb(&link, Point::new(100.0, 0.0), Point::new(0.0, 0.0), 168);
        assert!((value / by_hand - 1.0).abs() < 1e-12, "{value} vs {by_hand}");
        // MODEL.md: √CRLB of eq. (20) at 100 m is 0.99 m; the complex bound is 0.70 m.
        assert!((value.sqrt() - 0.99).abs() < 0.01, "{}", value.sqrt());
        assert!((crlb_range_complex(&link, 100.0, 168).sqrt() - 0.70).abs() < 0.01);
        // the estimator's std at high SNR approaches the complex bound (MODEL.md: 0.71 m)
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
    }
}
