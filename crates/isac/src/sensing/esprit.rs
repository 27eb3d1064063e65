//! ESPRIT's path delays and powers from MUSIC's signal subspace (docs/first-path.md).
//!
//! The q signal eigenvectors E_s (P × q, [`super::music::signal_subspace`]) span the steering
//! vectors `a(τ_i)_p = e^{−j2π p D sΔf τ_i}` of the q paths on sub-combs D pilot subcarriers
//! apart, which are shift invariant: with E₁ the first P − 1 rows of E_s and E₂ the last,
//! `E₂ = E₁ Ψ` with Ψ's eigenvalues `φ_i = e^{−j2π D sΔf τ_i}`. Least squares gives
//! `Ψ = (E₁ᴴ E₁)⁻¹ E₁ᴴ E₂` (q × q), and each eigenvalue a delay
//! `τ_i = −arg φ_i / (2π D sΔf)` modulo the sub-comb's period 1/(D sΔf): no search, no grid.
//!
//! The paths' powers come from the least-squares fit of their steering vectors on the whole
//! comb (n subcarriers sΔf apart) to each antenna's echo: with A the n × q matrix
//! `A_{k,i} = e^{−j2π k sΔf τ_i}`, the gains of antenna m are `g_m = (AᴴA)⁻¹ Aᴴ Y_m` and a path's
//! power `Σ_m |g_{m,i}|²`.

use faer::Mat;
use faer::linalg::solvers::{DenseSolveCore, Solve};
use rustfft::num_complex::Complex64;
use std::f64::consts::TAU;

/// The delays of the q paths whose signal eigenvectors are the rows of `rows` (q rows of P,
/// the steering vectors' sub-band on sub-combs `step_hz` apart, Hz), in [0, 1/step_hz), s;
/// `None` when E₁ᴴE₁ is singular or an eigenvalue of Ψ does not converge.
pub fn delays(rows: &[Complex64], p: usize, step_hz: f64) -> Option<Vec<f64>> {
    if p < 2 || rows.is_empty() || !rows.len().is_multiple_of(p) {
        return None;
    }
    let q = rows.len() / p;
    if q >= p {
        return None;
    }
    let e = |shift: usize| Mat::<Complex64>::from_fn(p - 1, q, |i, k| rows[k * p + i + shift]);
    let (e1, e2) = (e(0), e(1));
    let gram = e1.adjoint() * &e1;
    let cross = e1.adjoint() * &e2;
    let factor = gram.llt(faer::Side::Lower).ok()?;
    let psi = factor.solve(&cross);
    let phis = psi.eigenvalues().ok()?;
    let period = 1.0 / step_hz;
    let mut out = Vec::with_capacity(q);
    for phi in phis {
        if !(phi.re.is_finite() && phi.im.is_finite()) || phi.norm() == 0.0 {
            return None;
        }
        let tau = (-phi.arg() / (TAU * step_hz)).rem_euclid(period);
        // rem_euclid of a value just below 0 can round to the period itself
        out.push(if tau >= period { 0.0 } else { tau });
    }
    Some(out)
}

/// Roots closer than this fraction of the comb's resolution 1/(n sΔf) are one path: the
/// least-squares fit cannot tell their gains apart (it returns two large ones that cancel).
pub const MERGE_FRACTION: f64 = 0.25;

/// `delays` (ascending, s) with every run of neighbours closer than [`MERGE_FRACTION`] of
/// `resolution_s` replaced by its mean.
pub fn merge_close(delays: &[f64], resolution_s: f64) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::with_capacity(delays.len());
    let mut run = (0.0, 0usize, f64::NEG_INFINITY);
    for &tau in delays {
        if tau - run.2 < MERGE_FRACTION * resolution_s {
            run = (run.0 + tau, run.1 + 1, tau);
        } else {
            if run.1 > 0 {
                out.push(run.0 / run.1 as f64);
            }
            run = (tau, 1, tau);
        }
    }
    if run.1 > 0 {
        out.push(run.0 / run.1 as f64);
    }
    out
}

/// The power of each path at `delays` (s) in the echo `y` (`antennas` rows of `n` subcarriers
/// `step_hz` apart) by the least-squares fit of the module docs; `None` when the steering
/// vectors are (numerically) dependent.
pub fn powers(y: &[Complex64], antennas: usize, n: usize, step_hz: f64, delays: &[f64]) -> Option<Vec<f64>> {
    let q = delays.len();
    if q == 0 || q > n || y.len() < antennas * n {
        return None;
    }
    let a = Mat::<Complex64>::from_fn(n, q, |k, i| {
        Complex64::from_polar(1.0, -TAU * k as f64 * step_hz * delays[i])
    });
    let data = Mat::<Complex64>::from_fn(n, antennas, |k, m| y[m * n + k]);
    let gram = a.adjoint() * &a;
    let factor = gram.llt(faer::Side::Lower).ok()?;
    // a Gram matrix whose inverse is far larger than its scale: two delays within a fraction
    // of the resolution, whose gains the data cannot tell apart
    let inverse = factor.inverse();
    let conditioning = (0..q).map(|i| inverse[(i, i)].re).fold(0.0, f64::max) * n as f64;
    if !(conditioning.is_finite() && conditioning < 1e8) {
        return None;
    }
    let gains = factor.solve(a.adjoint() * &data);
    let out: Vec<f64> = (0..q).map(|i| (0..antennas).map(|m| gains[(i, m)].norm_sqr()).sum()).collect();
    out.iter().all(|p| p.is_finite()).then_some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::MusicOrder;
    use crate::sensing::music::{MusicScratch, signal_subspace};

    /// Noise-free echo of paths (delay s, complex gain) on `n` subcarriers `step` apart, on
    /// `antennas` antennas whose gains turn by a fixed phase per antenna.
    fn echo(paths: &[(f64, Complex64)], n: usize, step: f64, antennas: usize) -> Vec<Complex64> {
        let mut y = Vec::with_capacity(n * antennas);
        for m in 0..antennas {
            for k in 0..n {
                y.push(
                    paths
                        .iter()
                        .enumerate()
                        .map(|(i, &(tau, g))| {
                            g * Complex64::from_polar(1.0, 0.9 * (m * (i + 1)) as f64)
                                * Complex64::from_polar(1.0, -TAU * k as f64 * step * tau)
                        })
                        .sum::<Complex64>(),
                );
            }
        }
        y
    }

    #[test]
    fn noise_free_paths_give_their_delays_and_powers() {
        let (n, step) = (96, 480e3);
        let paths = [
            (50e-9, Complex64::new(0.3, 0.1)),
            (57e-9, Complex64::new(1.0, -0.5)),
            (140e-9, Complex64::new(-0.4, 0.6)),
        ];
        for antennas in [1, 4] {
            let y = echo(&paths, n, step, antennas);
            let mut scratch = MusicScratch::default();
            let mut rows = Vec::new();
            let p = 64;
            let q =
                signal_subspace(&y, antennas, n, p, MusicOrder::Paths(3), &mut scratch, &mut rows).unwrap();
            assert_eq!(q, 3);
            let mut found = delays(&rows, p, step).unwrap();
            found.sort_by(f64::total_cmp);
            for (f, (tau, _)) in found.iter().zip(&paths) {
                assert!((f - tau).abs() < 1e-15, "{f:e} against {tau:e} (M = {antennas})");
            }
            let power = powers(&y, antennas, n, step, &found).unwrap();
            for (p, (_, g)) in power.iter().zip(&paths) {
                let want = antennas as f64 * g.norm_sqr();
                assert!((p - want).abs() < 1e-9 * want, "{p} against {want}");
            }
        }
    }

    #[test]
    fn a_delay_just_before_zero_wraps_to_the_end_of_the_period() {
        let (n, step) = (32, 1e6);
        let y = echo(&[(-1e-12, Complex64::new(1.0, 0.0))], n, step, 1);
        let mut rows = Vec::new();
        signal_subspace(&y, 1, n, 16, MusicOrder::Paths(1), &mut MusicScratch::default(), &mut rows).unwrap();
        let tau = delays(&rows, 16, step).unwrap()[0];
        assert!(tau < 1.0 / step && tau > 1.0 / step - 1e-9, "{tau:e}");
    }

    #[test]
    fn close_roots_are_one_path() {
        let merged = merge_close(&[1.0, 1.1, 1.2, 3.0, 5.0, 5.2], 1.0);
        assert_eq!(merged.len(), 3);
        assert!((merged[0] - 1.1).abs() < 1e-12 && merged[1] == 3.0 && (merged[2] - 5.1).abs() < 1e-12);
        assert!(merge_close(&[], 1.0).is_empty());
    }

    #[test]
    fn coinciding_delays_have_no_powers() {
        let y = vec![Complex64::new(1.0, 0.0); 16];
        assert!(powers(&y, 1, 16, 1e6, &[1e-7, 1e-7]).is_none());
        assert!(delays(&[Complex64::new(1.0, 0.0); 4], 2, 1e6).is_none(), "q = P has no shift invariance");
    }
}
