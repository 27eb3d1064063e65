//! The variance a first-path range takes from the multipath near it (docs/factory.md, "A
//! variance that knows the multipath").
//!
//! The delay spectrum of a (tapered) comb, `A(τ) = Σ_k w_k Y_k e^{jωkτ}` with ω = 2π sΔf, of a
//! first path a₁ at τ₁ and later paths a_i at τ₁ + Δ_i is `A = a₁ S(τ − τ₁) + Σ_i a_i S(τ − τ₁ −
//! Δ_i)`, S the taper's kernel `S(t) = Σ_k w_k e^{jω u_k t}` (u_k = k − (n−1)/2; a common phase
//! aside, real and even). To first order in the later paths the peak of |A|² moves from τ₁ by
//!
//! `δ = −Re(a₁* Σ_i a_i s'(−Δ_i)) / (|a₁|² s''(0))`, with s = S/S(0),
//!
//! and over the paths' independent uniform phases `E[δ²] = Σ_i |a_i|² s'(Δ_i)² / (2|a₁|² s''(0)²)`.
//! The AP does not know the paths, but its echo tells it the first path's share ρ of the energy
//! and the RMS spread τ_rms of its delay profile ([`super::toa::echo_features`]). Taking the later
//! paths as an exponential power-delay profile of total power P₁(1 − ρ)/ρ and mean excess delay
//! τ_e (the profile's spread is then √(1 − ρ²)·τ_e over a first path at 0, less the taper's own
//! width in quadrature; at least that width), the sum becomes an integral with a closed form:
//!
//! `E[δ²] = ((1 − ρ)/ρ) · Σ_{k,l} x_k x_l [1/(1 + ω²τ_e²(u_k − u_l)²) − 1/(1 + ω²τ_e²(u_k + u_l)²)]
//!          / (4 ω² (Σ_k w_k u_k²)²)`, x_k = w_k u_k,
//!
//! from `∫₀^∞ e^{−Δ/τ}/τ · sin(aΔ) sin(bΔ) dΔ = ½[1/(1 + (a − b)²τ²) − 1/(1 + (a + b)²τ²)]`. The
//! double sum depends on k − l and k + l only: with the autocorrelation `C(d) = Σ_k x_k x_{k+d}`
//! and the self-convolution `D(s) = Σ_{k+l=s} x_k x_l` of x, tabulated once per layout, a report
//! costs O(n). The range variance is (c/2)² E[δ²]. Far paths (τ_e ≫ 1/(n sΔf)) leave
//! `((1 − ρ)/ρ) Σ_k x_k² / (2ω²(Σ w u²)²)` (the terms l = k and u_l = −u_k): their sidelobes
//! reach the first path like noise of that power.

use crate::units::SPEED_OF_LIGHT;
use std::f64::consts::TAU;

/// The profile cells the delay spread counts lie within this many dB of the strongest (the
/// echo features' dynamic range).
const PROFILE_RANGE_DB: f64 = 30.0;

/// The smallest first-path ratio the model takes (a measured ratio of 0, the first path below
/// the noise of the estimate, counts as this: the later paths 99 times its power).
pub const MIN_FIRST_PATH_RATIO: f64 = 0.01;

/// The tabulated kernel of one layout and taper.
#[derive(Debug, Clone, Default)]
pub struct MultipathKernel {
    /// ω = 2π sΔf, rad/s.
    omega: f64,
    /// C(d), d = 0..n−1.
    autocorrelation: Vec<f64>,
    /// D(s), s = 0..2n−2.
    convolution: Vec<f64>,
    /// Σ_k w_k u_k².
    curvature: f64,
    /// The RMS spread a single path's Hann-tapered profile has on its own, s: what the
    /// measured spread is corrected by.
    floor_s: f64,
}

impl MultipathKernel {
    /// The kernel of `weights` (w_k, one per pilot subcarrier; all 1 for the rectangular
    /// spectrum) on a comb `step_hz` apart.
    pub fn new(weights: &[f64], step_hz: f64) -> Self {
        let n = weights.len();
        let centre = (n as f64 - 1.0) / 2.0;
        let x: Vec<f64> = weights.iter().enumerate().map(|(k, w)| w * (k as f64 - centre)).collect();
        let autocorrelation: Vec<f64> = (0..n).map(|d| (0..n - d).map(|k| x[k] * x[k + d]).sum()).collect();
        let convolution: Vec<f64> = (0..(2 * n).saturating_sub(1))
            .map(|s| {
                let lo = s.saturating_sub(n - 1);
                let hi = s.min(n - 1);
                (lo..=hi).map(|k| x[k] * x[s - k]).sum()
            })
            .collect();
        let curvature = weights.iter().enumerate().map(|(k, w)| w * (k as f64 - centre).powi(2)).sum();
        MultipathKernel {
            omega: TAU * step_hz,
            autocorrelation,
            convolution,
            curvature,
            floor_s: single_path_spread(n, step_hz),
        }
    }

    /// E[δ²] of the module docs, s², for the later paths' power over the first's `ratio` and
    /// their mean excess delay `excess_s`.
    pub fn delay_variance(&self, ratio: f64, excess_s: f64) -> f64 {
        let n = self.autocorrelation.len();
        if n == 0 || !(ratio > 0.0 && self.curvature > 0.0) {
            return 0.0;
        }
        let a = (self.omega * excess_s).powi(2);
        let lorentz = |m: f64| 1.0 / (1.0 + a * m * m);
        let minus: f64 = self.autocorrelation[0]
            + 2.0 * (1..n).map(|d| self.autocorrelation[d] * lorentz(d as f64)).sum::<f64>();
        let plus: f64 =
            self.convolution.iter().enumerate().map(|(s, &c)| c * lorentz(s as f64 - (n as f64 - 1.0))).sum();
        let sum = (minus - plus).max(0.0);
        ratio * sum / (4.0 * self.omega * self.omega * self.curvature * self.curvature)
    }

    /// The variance of the first-path range, m², from the echo's first-path ratio ρ and the
    /// RMS delay spread of its profile (s), by the module docs' model.
    pub fn range_variance(&self, first_path_ratio: f64, delay_spread_s: f64) -> f64 {
        if !(first_path_ratio < 1.0 && delay_spread_s.is_finite()) {
            // all of the energy in the first path
            return 0.0;
        }
        // a first path with (almost) none of the echo is worth little, not nothing unknown
        let rho = first_path_ratio.max(MIN_FIRST_PATH_RATIO);
        // a spread within the taper's own (paths the profile does not resolve) puts the later
        // paths one floor behind the first, not on it: a report with ρ < 1 always has some
        let excess = ((delay_spread_s.powi(2) - self.floor_s.powi(2)).max(0.0) / (1.0 - rho * rho))
            .sqrt()
            .max(self.floor_s);
        let half_c = SPEED_OF_LIGHT / 2.0;
        half_c * half_c * self.delay_variance((1.0 - rho) / rho, excess)
    }
}

/// The RMS width of the Hann-tapered delay profile of one path on `n` subcarriers `step_hz`
/// apart, over the delays within [`PROFILE_RANGE_DB`] of its peak (its main lobe), weighted by
/// power: what the echo features' spread of a single path is (on a fine grid of its main lobe).
fn single_path_spread(n: usize, step_hz: f64) -> f64 {
    if n == 0 {
        return 0.0;
    }
    let centre = (n as f64 - 1.0) / 2.0;
    let hann: Vec<f64> = (0..n).map(|k| crate::params::Taper::Hann.weight(k, n)).collect();
    let power = |t: f64| {
        let s: f64 =
            hann.iter().enumerate().map(|(k, w)| w * (TAU * step_hz * (k as f64 - centre) * t).cos()).sum();
        s * s
    };
    let lobe = 2.0 / (n as f64 * step_hz);
    let top = power(0.0);
    let level = top * 10f64.powf(-PROFILE_RANGE_DB / 10.0);
    let cells = 400;
    let (mut p0, mut p2) = (0.0, 0.0);
    for i in 0..=cells {
        let t = -2.0 * lobe + 4.0 * lobe * i as f64 / cells as f64;
        let p = power(t);
        if p > level {
            p0 += p;
            p2 += p * t * t;
        }
    }
    if p0 > 0.0 { (p2 / p0).sqrt() } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The double sum of the module docs, term by term.
    fn direct(weights: &[f64], step: f64, ratio: f64, excess: f64) -> f64 {
        let n = weights.len();
        let c = (n as f64 - 1.0) / 2.0;
        let w = TAU * step;
        let u = |k: usize| k as f64 - c;
        let mut sum = 0.0;
        for k in 0..n {
            for l in 0..n {
                let x = weights[k] * u(k) * weights[l] * u(l);
                let a = (w * excess).powi(2);
                sum +=
                    x * (1.0 / (1.0 + a * (u(k) - u(l)).powi(2)) - 1.0 / (1.0 + a * (u(k) + u(l)).powi(2)));
            }
        }
        let curvature: f64 = (0..n).map(|k| weights[k] * u(k) * u(k)).sum();
        ratio * sum / (4.0 * w * w * curvature * curvature)
    }

    #[test]
    fn the_tabulated_sums_are_the_double_sum() {
        let n = 37;
        let step = 2.5e6;
        for weights in [vec![1.0; n], (0..n).map(|k| crate::params::Taper::Hann.weight(k, n)).collect()] {
            let kernel = MultipathKernel::new(&weights, step);
            let scale = direct(&weights, step, 0.3, 1e-3);
            for excess in [0.0, 1e-9, 2e-8, 5e-7] {
                let (a, b) = (kernel.delay_variance(0.3, excess), direct(&weights, step, 0.3, excess));
                assert!((a - b).abs() <= 1e-12 * scale, "{excess:e}: {a:e} vs {b:e}");
            }
            // no later path (excess 0: they coincide with the first) moves nothing
            assert!(kernel.delay_variance(0.3, 0.0) < 1e-12 * kernel.delay_variance(0.3, 1e-6));
        }
    }

    /// The peak of |A(τ)|² near 0 of a first path at 0 and `paths` (delay s, complex amplitude)
    /// on the tapered comb, by golden-section search within a quarter of the main lobe.
    fn peak(weights: &[f64], step: f64, paths: &[(f64, rustfft::num_complex::Complex64)]) -> f64 {
        let n = weights.len();
        let c = (n as f64 - 1.0) / 2.0;
        let w = TAU * step;
        // Y_k of the paths, once; then A(t) = Σ_k w_k Y_k e^{jωu_k t}
        let y: Vec<rustfft::num_complex::Complex64> = (0..n)
            .map(|k| {
                let u = k as f64 - c;
                let mut y = rustfft::num_complex::Complex64::new(1.0, 0.0);
                for &(tau, amp) in paths {
                    y += amp * rustfft::num_complex::Complex64::from_polar(1.0, -w * u * tau);
                }
                weights[k] * y
            })
            .collect();
        let power = |t: f64| {
            let mut a = rustfft::num_complex::Complex64::new(0.0, 0.0);
            for (k, yk) in y.iter().enumerate() {
                a += yk * rustfft::num_complex::Complex64::from_polar(1.0, w * (k as f64 - c) * t);
            }
            a.norm_sqr()
        };
        let half = 0.25 / (n as f64 * step);
        let (mut lo, mut hi) = (-half, half);
        let g = (5f64.sqrt() - 1.0) / 2.0;
        for _ in 0..80 {
            let (a, b) = (hi - g * (hi - lo), lo + g * (hi - lo));
            if power(a) > power(b) {
                hi = b;
            } else {
                lo = a;
            }
        }
        (lo + hi) / 2.0
    }

    #[test]
    fn the_peak_shift_of_simulated_paths_has_the_first_order_variance() {
        use rand::{RngExt, SeedableRng};
        // an exponential profile of 40 weak paths (total 0.04 of the first path's power) at
        // a mean excess delay of half the resolution 1/(n sΔf): E[δ²] measured against the
        // formula (first order); the tolerance is 4 standard errors of the mean of δ² plus 10 % for the
        // second order in the paths' amplitudes
        let (n, step) = (48, 1e6);
        let (ratio, excess, count, trials) = (0.04, 0.5 / (48.0 * 1e6), 40, 1500);
        for weights in [vec![1.0; n], (0..n).map(|k| crate::params::Taper::Hann.weight(k, n)).collect()] {
            let kernel = MultipathKernel::new(&weights, step);
            let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(12);
            let amp = (ratio / count as f64).sqrt();
            let d2: Vec<f64> = (0..trials)
                .map(|_| {
                    let paths: Vec<(f64, rustfft::num_complex::Complex64)> = (0..count)
                        .map(|_| {
                            let tau = -excess * (1.0 - rng.random::<f64>()).ln();
                            (tau, rustfft::num_complex::Complex64::from_polar(amp, TAU * rng.random::<f64>()))
                        })
                        .collect();
                    peak(&weights, step, &paths).powi(2)
                })
                .collect();
            let mean = d2.iter().sum::<f64>() / trials as f64;
            let sd = (d2.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (trials - 1) as f64).sqrt();
            let model = kernel.delay_variance(ratio, excess);
            let tol = 4.0 * sd / (trials as f64).sqrt() + 0.1 * model;
            assert!((mean - model).abs() < tol, "measured {mean:e} vs model {model:e} (± {tol:e})");
        }
    }

    #[test]
    fn far_paths_act_as_noise_of_their_power() {
        // τ_e ≫ the resolution: E[δ²] → ratio Σx²/(2ω²(Σwu²)²)
        let n = 64;
        let step = 1e6;
        let ones = vec![1.0; n];
        let kernel = MultipathKernel::new(&ones, step);
        let c = (n as f64 - 1.0) / 2.0;
        let sx2: f64 = (0..n).map(|k| (k as f64 - c).powi(2)).sum();
        let w = TAU * step;
        let limit = 0.5 * sx2 / (2.0 * w * w * sx2 * sx2);
        let far = kernel.delay_variance(0.5, 1e-3);
        assert!((far / limit - 1.0).abs() < 1e-3, "{far:e} vs {limit:e}");
    }

    #[test]
    fn a_single_paths_profile_has_the_hann_main_lobes_width() {
        // the floor the echo features' test sees: about 0.29 of the main lobe 2/(n sΔf)
        let (n, step) = (168, 1.2e6);
        let lobe = 2.0 / (n as f64 * step);
        let floor = single_path_spread(n, step);
        assert!(floor > 0.2 * lobe && floor < 0.35 * lobe, "{}", floor / lobe);
        let kernel = MultipathKernel::new(&vec![1.0; n], step);
        assert_eq!(kernel.range_variance(1.0, 1e-7), 0.0);
        // a spread within the floor leaves the later paths unresolved: one floor behind the first
        let within = kernel.range_variance(0.8, floor * 0.5);
        assert_eq!(within, kernel.range_variance(0.8, floor));
        assert!(within > 0.0, "{within:e}");
    }
}
