//! The sensing channel: radar equation (eq. 3, in [`crate::params::LinkBudget`]) and the
//! small-scale fading α of Section IV (AWGN, Rayleigh, Rician with K-factor κ).
//!
//! Fading is **block fading** (docs/model.md): one α per (AP, antenna), constant over the REs of
//! one sensing occasion, independent across antennas, redrawn at every sensing iteration.
//! The frequency-selective channel of docs/beyond.md is a tapped delay line of [`tdl`], drawn by
//! the per-subcarrier echo ([`crate::sensing::echo`]); the factory hall's ([`inf`], docs/factory.md)
//! is drawn per link and trial.

pub mod inf;
pub mod machines;
pub mod tdl;

use crate::bounds::Coherence;
use crate::params::{ChannelParams, FadingKind};
use rand::{Rng, RngExt};
use rand_distr::{Distribution, Gamma, StandardNormal};
use std::f64::consts::TAU;

/// A complex number (re, im); only what the sensing model needs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Complex {
    /// Real part.
    pub re: f64,
    /// Imaginary part.
    pub im: f64,
}

impl Complex {
    /// `re + j·im`.
    pub const fn new(re: f64, im: f64) -> Self {
        Complex { re, im }
    }

    /// |z|².
    pub fn norm_sq(self) -> f64 {
        self.re * self.re + self.im * self.im
    }

    /// |z|.
    pub fn abs(self) -> f64 {
        self.re.hypot(self.im)
    }
}

/// A draw of circular complex Gaussian noise CN(0, `variance`).
pub fn complex_gaussian<R: Rng + ?Sized>(variance: f64, rng: &mut R) -> Complex {
    let s = (variance / 2.0).sqrt();
    let re: f64 = StandardNormal.sample(rng);
    let im: f64 = StandardNormal.sample(rng);
    Complex::new(s * re, s * im)
}

/// A Gamma(`shape`, 1) draw; `shape ≤ 0` gives 0 (an empty sum of exponentials).
pub fn gamma_unit<R: Rng + ?Sized>(shape: f64, rng: &mut R) -> f64 {
    if shape <= 0.0 {
        return 0.0;
    }
    match Gamma::new(shape, 1.0) {
        Ok(g) => g.sample(rng),
        Err(_) => 0.0,
    }
}

/// The fading model of α, with unit mean power E|α|² = 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fading {
    /// α = 1.
    Awgn,
    /// α ~ CN(0, 1).
    Rayleigh,
    /// α = √(κ/(κ+1))·e^{jφ} + √(1/(κ+1))·CN(0, 1), φ uniform.
    Rician {
        /// κ, the K-factor (linear).
        k_factor: f64,
    },
}

impl Fading {
    /// The model selected by the channel parameters. A tapped delay line has no flat model: its
    /// echo is drawn per subcarrier ([`crate::sensing::echo`]); here it maps to Rayleigh, the
    /// law of its power gain at one frequency when it has no specular tap (not used by the
    /// simulator, which draws every report of a frequency-selective channel per subcarrier).
    pub fn from_params(p: &ChannelParams) -> Self {
        match p.fading {
            FadingKind::Awgn => Fading::Awgn,
            FadingKind::Rayleigh => Fading::Rayleigh,
            FadingKind::Rician => Fading::Rician { k_factor: p.rician_k },
            // frequency-selective: the per-subcarrier echo draws the taps; a flat draw of the
            // whole band has unit power gain on average
            FadingKind::Tdl | FadingKind::Inf => Fading::Rayleigh,
        }
    }

    /// Amplitudes (LoS, scattered σ) of the Rician form: |α|² = |los·e^{jφ} + σ·g|², g ~ CN(0,1).
    pub fn rician_parts(k: f64) -> (f64, f64) {
        ((k / (k + 1.0)).sqrt(), (1.0 / (k + 1.0)).sqrt())
    }

    /// One draw of α for one antenna.
    pub fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Complex {
        match *self {
            Fading::Awgn => Complex::new(1.0, 0.0),
            Fading::Rayleigh => complex_gaussian(1.0, rng),
            Fading::Rician { k_factor } => {
                let (los, sigma) = Self::rician_parts(k_factor);
                let phi = TAU * rng.random::<f64>();
                let g = complex_gaussian(1.0, rng);
                Complex::new(los * phi.cos() + sigma * g.re, los * phi.sin() + sigma * g.im)
            }
        }
    }

    /// ‖α‖² = Σ_{m=1}^{M} |α_m|² over `m` independent antennas, drawn exactly in distribution
    /// with O(1) work:
    /// - AWGN: M;
    /// - Rayleigh: Gamma(M, 1);
    /// - Rician: |√M·los + σ·g|² + σ²·Gamma(M − 1, 1), because a sum of noncentral χ² terms with
    ///   a common scale is noncentral χ² with the summed degrees of freedom and noncentrality,
    ///   and the phases φ_m do not change |α_m|'s law.
    pub fn sample_gain_sum<R: Rng + ?Sized>(&self, m: u32, rng: &mut R) -> f64 {
        let m_f = m as f64;
        match *self {
            Fading::Awgn => m_f,
            Fading::Rayleigh => gamma_unit(m_f, rng),
            Fading::Rician { k_factor } => {
                let (los, sigma) = Self::rician_parts(k_factor);
                let g = complex_gaussian(1.0, rng);
                let first = Complex::new(m_f.sqrt() * los + sigma * g.re, sigma * g.im).norm_sq();
                first + sigma * sigma * gamma_unit(m_f - 1.0, rng)
            }
        }
    }
}

/// The coherent and diffuse power fractions of the channel across the antennas (docs/angles.md):
/// AWGN all coherent, Rician κ/(κ+1) coherent, Rayleigh none; a tapped delay line its
/// specular (LOS) taps' share of the power.
pub fn coherence(p: &ChannelParams) -> Coherence {
    let specular = match p.fading {
        FadingKind::Awgn => 1.0,
        FadingKind::Rayleigh => 0.0,
        FadingKind::Rician => p.rician_k / (p.rician_k + 1.0),
        FadingKind::Tdl => tdl::taps(p.tdl_profile, p.delay_spread_ns * 1e-9)
            .iter()
            .filter(|t| t.specular)
            .map(|t| t.amplitude * t.amplitude)
            .sum(),
        // the factory's links differ: the edge server assumes a LOS link at the median K
        // (docs/factory.md), whose direct echo, specular both ways, carries (K/(K+1))²
        FadingKind::Inf => inf::median_direct_share(),
    };
    Coherence { specular, diffuse: (1.0 - specular).max(0.0) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::montecarlo::stats::Summary;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    /// Sample mean of `f` over `n` draws, with its standard error.
    fn moment(n: usize, mut f: impl FnMut() -> f64) -> (f64, f64) {
        let xs: Vec<f64> = (0..n).map(|_| f()).collect();
        let s = Summary::of(&xs);
        (s.mean, s.std / (n as f64).sqrt())
    }

    #[test]
    fn fading_moments() {
        // E|α|² = 1 for every model; E|α|⁴ = 2 (Rayleigh), (κ² + 4κ + 2)/(κ + 1)² (Rician).
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
        let k = 7.0;
        let cases = [
            (Fading::Rayleigh, 2.0),
            (Fading::Rician { k_factor: k }, (k * k + 4.0 * k + 2.0) / ((k + 1.0) * (k + 1.0))),
        ];
        for (fading, fourth) in cases {
            let (m2, se2) = moment(200_000, || fading.sample(&mut rng).norm_sq());
            assert!((m2 - 1.0).abs() < 5.0 * se2, "{fading:?}: E|a|^2 = {m2} ± {se2}");
            let (m4, se4) = moment(200_000, || fading.sample(&mut rng).norm_sq().powi(2));
            assert!((m4 - fourth).abs() < 5.0 * se4, "{fading:?}: E|a|^4 = {m4} vs {fourth} ± {se4}");
        }
        assert_eq!(Fading::Awgn.sample(&mut rng), Complex::new(1.0, 0.0));
    }

    #[test]
    fn gain_sum_matches_per_antenna_sums() {
        // mean M and variance M·(E|α|⁴ − 1) for the sum over M antennas.
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let k = 7.0;
        for fading in [Fading::Rayleigh, Fading::Rician { k_factor: k }] {
            for m in [1u32, 4, 64] {
                let n = 100_000;
                let fast: Vec<f64> = (0..n).map(|_| fading.sample_gain_sum(m, &mut rng)).collect();
                let slow: Vec<f64> =
                    (0..n).map(|_| (0..m).map(|_| fading.sample(&mut rng).norm_sq()).sum()).collect();
                let mean = |v: &[f64]| Summary::of(v).mean;
                let var = |v: &[f64]| Summary::of(v).std.powi(2);
                let fourth = match fading {
                    Fading::Rayleigh => 2.0,
                    _ => (k * k + 4.0 * k + 2.0) / ((k + 1.0) * (k + 1.0)),
                };
                let true_var = m as f64 * (fourth - 1.0);
                let se = (true_var / n as f64).sqrt();
                for v in [&fast, &slow] {
                    assert!((mean(v) - m as f64).abs() < 5.0 * se, "{fading:?} M={m}: {}", mean(v));
                    // variance of the sample variance ≈ 2σ⁴/n for near-Gaussian sums; be generous
                    assert!((var(v) / true_var - 1.0).abs() < 0.05, "{fading:?} M={m}: {}", var(v));
                }
            }
        }
        assert_eq!(Fading::Awgn.sample_gain_sum(8, &mut rng), 8.0);
    }
}
