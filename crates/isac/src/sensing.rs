//! Mono-static RSS ranging (eqs. 2-5): pilots → received energy → P̂ → d̂.
//!
//! Over one sensing occasion, subnetwork n receives on each of M antennas and R_n pilot REs
//! `y = a·α_m + z` (eq. 2) with a = √(p G_t G_r σ_rcs λ² / ((4π)³ d⁴)) and z ~ CN(0, σ²)
//! (MODEL.md: circular complex noise). Eq. (4) estimates the echo power,
//! `P̂ = (1/(M R_n)) Σ |y|² − σ²`, and eq. (5) inverts the radar equation.

use crate::channel::{Complex, Fading, complex_gaussian, gamma_unit};
use crate::deployment::Deployment;
use crate::params::{LinkBudget, Sampler, Scenario};
use crate::report::{RangeReport, RangeSource, SensingPlan};
use rand::Rng;

/// Ranges below this are sensed as if the target were this far (the radar equation has no
/// near field; a target exactly on an AP would otherwise return an infinite echo), m.
pub const MIN_SENSING_RANGE_M: f64 = 1e-3;

/// One RSS estimate, eq. (4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RssEstimate {
    /// P̂, W (after flooring).
    pub power_w: f64,
    /// P̂ ≤ 0 before flooring.
    pub floored: bool,
}

/// The sensing receiver of every subnetwork.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensor {
    /// Radar link budget and σ².
    pub link: LinkBudget,
    /// Fading model of α.
    pub fading: Fading,
    /// M, receive antennas.
    pub antennas: u32,
    /// R, REs per RB.
    pub res_per_rb: u32,
    /// Sampler of the received energy.
    pub sampler: Sampler,
    /// Floor for noise-dominated estimates, W.
    pub floor_w: f64,
}

impl Sensor {
    /// The sensor of a (validated) scenario.
    pub fn new(s: &Scenario) -> Self {
        let link = s.radio.link_budget();
        Sensor {
            link,
            fading: Fading::from_params(&s.channel),
            antennas: s.channel.antennas,
            res_per_rb: s.frame.res_per_rb(),
            sampler: s.sensing.sampler,
            floor_w: s.sensing.rss_floor_rel_noise * link.noise_w,
        }
    }

    /// Echo amplitude a at range `d_m` (eq. 3), with the range floored at
    /// [`MIN_SENSING_RANGE_M`] so that a target on top of an AP gives a large finite echo.
    pub fn amplitude(&self, d_m: f64) -> f64 {
        self.link.echo_power_w(d_m.max(MIN_SENSING_RANGE_M)).sqrt()
    }

    /// `Σ_{m,r} |y_m[r]|²` over M antennas and `res` REs at true range `d_m`.
    pub fn received_energy<R: Rng + ?Sized>(&self, d_m: f64, res: u64, rng: &mut R) -> f64 {
        let amplitude = self.amplitude(d_m);
        match self.sampler {
            Sampler::Exact => {
                let gain = self.fading.sample_gain_sum(self.antennas, rng);
                self.energy_given_gain(amplitude, res, gain, rng)
            }
            Sampler::PerRe => {
                let mut energy = 0.0;
                for _ in 0..self.antennas {
                    let alpha = self.fading.sample(rng);
                    energy += self.energy_per_re_given(amplitude, alpha, res, rng);
                }
                energy
            }
        }
    }

    /// The exact sampler given the fading gain ‖α‖² = Σ_m |α_m|², O(1): rotating the
    /// M·R-dimensional sample vector so that its mean a·(α_1 1_R, …, α_M 1_R) lies on the first
    /// axis gives `Σ|y|² = |a √R ‖α‖ + w|² + σ² · Gamma(M R − 1, 1)` with w ~ CN(0, σ²).
    /// ([`Fading::sample_gain_sum`] draws ‖α‖² exactly.)
    pub fn energy_given_gain<R: Rng + ?Sized>(
        &self,
        amplitude: f64,
        res: u64,
        gain: f64,
        rng: &mut R,
    ) -> f64 {
        let sigma2 = self.link.noise_w;
        let mean = amplitude * (res as f64 * gain).sqrt();
        let w = complex_gaussian(sigma2, rng);
        let along_mean = Complex::new(mean + w.re, w.im).norm_sq();
        let samples = self.antennas as f64 * res as f64;
        along_mean + sigma2 * gamma_unit(samples - 1.0, rng)
    }

    /// The reference sampler for one antenna with fading `alpha`: one noise draw per RE, O(R).
    pub fn energy_per_re_given<R: Rng + ?Sized>(
        &self,
        amplitude: f64,
        alpha: Complex,
        res: u64,
        rng: &mut R,
    ) -> f64 {
        let signal = Complex::new(amplitude * alpha.re, amplitude * alpha.im);
        let mut energy = 0.0;
        for _ in 0..res {
            let z = complex_gaussian(self.link.noise_w, rng);
            energy += Complex::new(signal.re + z.re, signal.im + z.im).norm_sq();
        }
        energy
    }

    /// Eq. (4): P̂ with `res` pilot REs per antenna; P̂ ≤ 0 is floored and flagged.
    pub fn estimate_power<R: Rng + ?Sized>(&self, d_m: f64, res: u64, rng: &mut R) -> RssEstimate {
        let samples = self.antennas as f64 * res as f64;
        let p_hat = self.received_energy(d_m, res, rng) / samples - self.link.noise_w;
        if p_hat > self.floor_w {
            RssEstimate { power_w: p_hat, floored: false }
        } else {
            RssEstimate { power_w: self.floor_w, floored: p_hat <= 0.0 }
        }
    }

    /// Eqs. (4)-(5): one range report of subnetwork `ap` at true range `d_m`.
    pub fn measure<R: Rng + ?Sized>(&self, ap: usize, d_m: f64, res: u64, rng: &mut R) -> RangeReport {
        let rss = self.estimate_power(d_m, res, rng);
        RangeReport {
            ap,
            range_m: self.link.range_from_power(rss.power_w),
            samples: self.antennas as u64 * res,
            floored: rss.floored,
        }
    }
}

/// The simulated world of one trial: a deployment, the sensor and the world's random stream.
#[derive(Debug)]
pub struct SimulatedWorld<'a, R> {
    /// Ground truth.
    pub deployment: &'a Deployment,
    /// The receiver model.
    pub sensor: &'a Sensor,
    /// Noise and fading draws.
    pub rng: R,
}

impl<R: Rng> RangeSource for SimulatedWorld<'_, R> {
    fn sense(&mut self, plan: &SensingPlan, out: &mut Vec<RangeReport>) {
        let res = self.sensor.res_per_rb as u64 * plan.rbs_per_ap as u64;
        for &n in &plan.subset {
            let d = self.deployment.range(n);
            out.push(self.sensor.measure(n, d, res, &mut self.rng));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::montecarlo::stats::Summary;
    use crate::params::FadingKind;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn sensor(fading: FadingKind, antennas: u32, sampler: Sampler) -> Sensor {
        let mut s = Scenario::default();
        s.channel.fading = fading;
        s.channel.antennas = antennas;
        s.sensing.sampler = sampler;
        Sensor::new(&s)
    }

    #[test]
    fn noise_free_range_is_exact() {
        for sampler in [Sampler::Exact, Sampler::PerRe] {
            let mut s = sensor(FadingKind::Awgn, 4, sampler);
            s.link.noise_w = 0.0;
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
            for d in [0.5, 17.0, 141.4, 282.8] {
                let r = s.measure(0, d, 168, &mut rng);
                assert!((r.range_m / d - 1.0).abs() < 1e-12, "{sampler:?} d={d}: {}", r.range_m);
                assert!(!r.floored);
                assert_eq!(r.samples, 4 * 168);
            }
        }
    }

    /// Two-sample Kolmogorov-Smirnov statistic.
    fn ks_statistic(mut a: Vec<f64>, mut b: Vec<f64>) -> f64 {
        a.sort_by(f64::total_cmp);
        b.sort_by(f64::total_cmp);
        let (mut i, mut j, mut d) = (0usize, 0usize, 0f64);
        while i < a.len() && j < b.len() {
            if a[i] <= b[j] {
                i += 1;
            } else {
                j += 1;
            }
            d = d.max((i as f64 / a.len() as f64 - j as f64 / b.len() as f64).abs());
        }
        d
    }

    #[test]
    fn exact_and_per_re_samplers_agree_in_distribution() {
        // KS critical value at α = 0.001 for n = m: 1.95·sqrt(2/n).
        let n = 4000;
        let critical = 1.95 * (2.0 / n as f64).sqrt();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(2024);
        for (fading, m, d) in [
            (FadingKind::Awgn, 1, 150.0),
            (FadingKind::Awgn, 1, 300.0),
            (FadingKind::Rayleigh, 1, 100.0),
            (FadingKind::Rayleigh, 4, 200.0),
            (FadingKind::Rician, 2, 120.0),
        ] {
            let fast = sensor(fading, m, Sampler::Exact);
            let slow = sensor(fading, m, Sampler::PerRe);
            let a: Vec<f64> = (0..n).map(|_| fast.received_energy(d, 168, &mut rng)).collect();
            let b: Vec<f64> = (0..n).map(|_| slow.received_energy(d, 168, &mut rng)).collect();
            let ks = ks_statistic(a, b);
            assert!(ks < critical, "{fading:?} M={m} d={d}: KS = {ks} ≥ {critical}");
        }
    }

    #[test]
    fn samplers_differ_when_they_should() {
        // The KS check above can fail: a sampler using half the REs is detected.
        let n = 4000;
        let critical = 1.95 * (2.0 / n as f64).sqrt();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
        let s = sensor(FadingKind::Awgn, 1, Sampler::Exact);
        let a: Vec<f64> = (0..n).map(|_| s.received_energy(200.0, 168, &mut rng) / 168.0).collect();
        let b: Vec<f64> = (0..n).map(|_| s.received_energy(200.0, 84, &mut rng) / 84.0).collect();
        assert!(ks_statistic(a, b) > critical);
    }

    #[test]
    fn rss_estimator_is_unbiased() {
        // E[P̂] = a² (eq. 4) and Var[P̂] = (2 a² σ² + σ⁴)/(M R) for AWGN and complex noise.
        let s = sensor(FadingKind::Awgn, 1, Sampler::Exact);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(77);
        let d = 200.0;
        let a2 = s.link.echo_power_w(d);
        let sigma2 = s.link.noise_w;
        let n = 100_000;
        let xs: Vec<f64> = (0..n).map(|_| s.received_energy(d, 168, &mut rng) / 168.0 - sigma2).collect();
        let Summary { mean, std, .. } = Summary::of(&xs);
        let var = std * std;
        let true_var = (2.0 * a2 * sigma2 + sigma2 * sigma2) / 168.0;
        assert!((mean - a2).abs() < 5.0 * (true_var / n as f64).sqrt());
        assert!((var / true_var - 1.0).abs() < 0.02, "{}", var / true_var);
    }

    #[test]
    fn range_variance_attains_the_complex_noise_crlb_at_high_snr() {
        // MODEL.md errata 1: Var(d̂) → d²σ²/(8a²R), half of eq. (20), at high SNR.
        for (d, m) in [(30.0, 1u32), (45.0, 4)] {
            let s = sensor(FadingKind::Awgn, m, Sampler::Exact);
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(31);
            let n = 40_000;
            let samples = m as u64 * 168;
            let ds: Vec<f64> = (0..n).map(|_| s.measure(0, d, 168, &mut rng).range_m).collect();
            let var = Summary::of(&ds).std.powi(2);
            let bound = crate::bounds::crlb_range_complex(&s.link, d, samples);
            // the sample variance has relative std sqrt(2/n) = 0.7 %; the 1/SNR² term adds < 0.1 %
            assert!((var / bound - 1.0).abs() < 0.04, "d = {d}, M = {m}: var/CRLB = {}", var / bound);
            let paper = crate::bounds::crlb_range_paper(&s.link, d, samples);
            assert!(var < 0.6 * paper, "the estimator beats the real-noise bound of eq. (20)");
        }
    }

    #[test]
    fn noise_dominated_estimates_are_floored_and_counted() {
        let s = sensor(FadingKind::Rayleigh, 1, Sampler::Exact);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let reports: Vec<RangeReport> = (0..20_000).map(|_| s.measure(0, 280.0, 168, &mut rng)).collect();
        let floored = reports.iter().filter(|r| r.floored).count();
        assert!(floored > 0, "deep fades at 280 m must sometimes leave P̂ ≤ 0");
        assert!(reports.iter().all(|r| r.range_m.is_finite() && r.range_m > 0.0));
        let floor_range = s.link.range_from_power(s.floor_w);
        assert!(reports.iter().filter(|r| r.floored).all(|r| r.range_m == floor_range));
    }
}
