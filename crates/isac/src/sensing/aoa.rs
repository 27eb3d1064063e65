//! Angle of arrival from the per-subcarrier echo of the M-antenna array (BEYOND.md §6).
//!
//! With one unknown complex gain per subcarrier (the delay is not known to the angle search)
//! and white noise, the maximum-likelihood direction maximises the beam-scan spectrum
//! `Λ(φ) = Σ_k |Σ_m Y_{m,k} e^{−jθ_m(φ)}|²` (θ_m the steering phase of [`ArrayGeometry`]). With
//! the spatial covariance `R_{mm'} = Σ_k Y_{m,k} Y*_{m',k}` (one pass over the echo, O(n M²/2)),
//! `Λ(φ) = Σ_m R_mm + 2 Re Σ_{m<m'} R_{mm'} e^{j(θ_{m'} − θ_m)}`:
//! - **ULA**: θ_{m'} − θ_m = −π (m' − m) u with u = cos φ, so Λ is a trigonometric polynomial in u
//!   with the lag sums `r_l = Σ_m R_{m+l,m}` as coefficients, `Λ(u) = r_0 + 2 Re Σ_{l≥1} r_l e^{jπ l u}`
//!   (BEYOND.md's `Σ_k |Σ_m Y e^{+jπ m u}|²`), O(M) per evaluation; u is searched over one
//!   period [−1, 1) (λ/2 spacing: u = ±1, the two endfire directions, are the same to it);
//! - **UCA**: O(M²) per evaluation, φ searched over [0, 2π).
//!
//! A grid of at least 8 points per main lobe finds the peaks; the best few (within 3 dB of the
//! largest) are refined by golden-section search between their grid neighbours, to 10⁻⁹ of the
//! grid step, far below the bound.

use super::echo::Echo;
use crate::array::ArrayGeometry;
use crate::params::ArrayKind;
use rustfft::num_complex::Complex64;
use std::f64::consts::{PI, TAU};

/// Grid maxima refined, at most.
const PEAK_CANDIDATES: usize = 3;

/// Only grid maxima within this factor (3 dB) of the largest are refined.
const CANDIDATE_WINDOW: f64 = 0.5;

/// The refinement stops when the bracket is below this fraction of the grid step.
const REFINE_TOLERANCE: f64 = 1e-9;

/// Buffers of the angle search, reused from one estimate to the next.
#[derive(Debug, Clone, Default)]
pub struct AoaScratch {
    /// R_{mm'} for m ≤ m', row-major upper triangle.
    covariance: Vec<Complex64>,
    /// r_l of a ULA.
    lags: Vec<Complex64>,
    spectrum: Vec<f64>,
    phases: Vec<Complex64>,
}

/// The angle estimate of one echo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AngleEstimate {
    /// φ̂ from the array axis, rad: in [0, π] for a ULA (the mirror −φ̂ fits as well), in
    /// [0, 2π) for a UCA.
    pub local_rad: f64,
    /// Λ(φ̂).
    pub spectrum: f64,
}

/// Index of R_{m,m'} (m ≤ m') in the upper triangle of an M×M matrix.
#[inline]
fn upper(m: usize, mp: usize, size: usize) -> usize {
    m * size - m * (m + 1) / 2 + mp
}

/// The ML direction of `echo` for `array` (module docs).
pub fn estimate_angle(echo: &Echo, array: &ArrayGeometry, scratch: &mut AoaScratch) -> AngleEstimate {
    let size = echo.antennas;
    covariance(echo, &mut scratch.covariance);
    match array.kind {
        ArrayKind::Ula => {
            let lags = &mut scratch.lags;
            lags.clear();
            lags.extend((0..size).map(|l| {
                (0..size - l).map(|m| scratch.covariance[upper(m, m + l, size)].conj()).sum::<Complex64>()
            }));
            // Λ(u) = r_0 + 2 Re Σ r_l e^{jπ l u}, with r_l = Σ_m R_{m+l,m} = Σ_m conj(R_{m,m+l})
            let lags = &scratch.lags;
            let f = |u: f64| ula_spectrum(lags, u);
            let g = grid_size(8 * size);
            let best = search(&mut scratch.spectrum, g, -1.0, 2.0, f);
            let u = wrap_unit(best.0);
            AngleEstimate { local_rad: u.clamp(-1.0, 1.0).acos(), spectrum: best.1 }
        }
        ArrayKind::Uca => {
            let cov = &scratch.covariance;
            let phases = &mut scratch.phases;
            let f = |phi: f64| uca_spectrum(cov, array, phi, phases);
            let g = grid_size(4 * size);
            let mut spectrum = std::mem::take(&mut scratch.spectrum);
            let best = search(&mut spectrum, g, 0.0, TAU, f);
            scratch.spectrum = spectrum;
            AngleEstimate { local_rad: best.0.rem_euclid(TAU), spectrum: best.1 }
        }
    }
}

/// At least 32 grid points.
fn grid_size(points: usize) -> usize {
    points.max(32)
}

/// u wrapped to (−1, 1].
fn wrap_unit(u: f64) -> f64 {
    let v = (u + 1.0).rem_euclid(2.0) - 1.0;
    if v == -1.0 { 1.0 } else { v }
}

/// The upper triangle of R_{mm'} = Σ_k Y_{m,k} Y*_{m',k}.
fn covariance(echo: &Echo, out: &mut Vec<Complex64>) {
    let size = echo.antennas;
    out.clear();
    for m in 0..size {
        let a = echo.antenna(m);
        for mp in m..size {
            let b = echo.antenna(mp);
            out.push(a.iter().zip(b).map(|(x, y)| x * y.conj()).sum());
        }
    }
}

/// Λ(u) of a ULA from its lag sums.
fn ula_spectrum(lags: &[Complex64], u: f64) -> f64 {
    let step = Complex64::from_polar(1.0, PI * u);
    let mut e = Complex64::new(1.0, 0.0);
    let mut sum = 0.0;
    for (l, r) in lags.iter().enumerate().skip(1) {
        // re-anchored every 32 lags so that the recursion's rounding stays small
        e = if l % 32 == 0 { Complex64::from_polar(1.0, PI * u * l as f64) } else { e * step };
        sum += (r * e).re;
    }
    lags.first().map_or(0.0, |r| r.re) + 2.0 * sum
}

/// Λ(φ) of a UCA from the upper triangle of R.
fn uca_spectrum(cov: &[Complex64], array: &ArrayGeometry, phi: f64, phases: &mut Vec<Complex64>) -> f64 {
    let size = array.elements as usize;
    phases.clear();
    phases.extend((0..size).map(|m| Complex64::from_polar(1.0, array.phase(m, phi))));
    let mut diagonal = 0.0;
    let mut off = 0.0;
    for m in 0..size {
        let row = &cov[upper(m, m, size)..upper(m, size - 1, size) + 1];
        diagonal += row[0].re;
        let conj_m = phases[m].conj();
        for (r, p) in row[1..].iter().zip(&phases[m + 1..]) {
            off += (r * (conj_m * p)).re;
        }
    }
    diagonal + 2.0 * off
}

/// The maximum of `f` over `[from, from + span)` (periodic with period `span`): a grid of `g`
/// points, then golden-section refinement of the best few grid maxima. Returns (argmax, max).
fn search(spectrum: &mut Vec<f64>, g: usize, from: f64, span: f64, mut f: impl FnMut(f64) -> f64) -> (f64, f64) {
    let h = span / g as f64;
    spectrum.clear();
    spectrum.extend((0..g).map(|i| f(from + h * i as f64)));
    let top = spectrum.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut peaks: Vec<(f64, usize)> = (0..g)
        .filter(|&i| {
            let (prev, next) = (spectrum[(i + g - 1) % g], spectrum[(i + 1) % g]);
            spectrum[i] >= prev && spectrum[i] > next && spectrum[i] >= CANDIDATE_WINDOW * top
        })
        .map(|i| (spectrum[i], i))
        .collect();
    if peaks.is_empty() {
        // a flat spectrum (no echo energy): the grid's first maximum
        let i = spectrum.iter().position(|&v| v == top).unwrap_or(0);
        peaks.push((top, i));
    }
    peaks.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    peaks.truncate(PEAK_CANDIDATES);
    let mut best = (from, f64::NEG_INFINITY);
    for &(_, i) in &peaks {
        let centre = from + h * i as f64;
        let (x, v) = golden_max(&mut f, centre - h, centre + h, REFINE_TOLERANCE * h);
        if v > best.1 {
            best = (x, v);
        }
    }
    best
}

/// Golden-section search for the maximum of a unimodal `f` on [a, b], to a bracket below `tol`.
fn golden_max(f: &mut impl FnMut(f64) -> f64, mut a: f64, mut b: f64, tol: f64) -> (f64, f64) {
    let ratio = (5f64.sqrt() - 1.0) / 2.0;
    let mut c = b - ratio * (b - a);
    let mut d = a + ratio * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    while b - a > tol {
        if fc >= fd {
            b = d;
            (d, fd) = (c, fc);
            c = b - ratio * (b - a);
            fc = f(c);
        } else {
            a = c;
            (c, fc) = (d, fd);
            d = a + ratio * (b - a);
            fd = f(d);
        }
    }
    let x = 0.5 * (a + b);
    (x, f(x))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A noise-free echo of a plane wave from `phi` on `n` subcarriers with random-ish delays.
    fn echo(array: &ArrayGeometry, phi: f64, n: usize) -> Echo {
        let size = array.elements as usize;
        let mut e = Echo::default();
        (e.antennas, e.subcarriers, e.symbols) = (size, n, 1);
        for m in 0..size {
            for k in 0..n {
                let delay = Complex64::from_polar(1.0, -0.37 * k as f64);
                e.y.push(delay * Complex64::from_polar(2.0, array.phase(m, phi) + 0.3));
            }
        }
        e
    }

    #[test]
    fn noise_free_angles_are_exact() {
        let mut scratch = AoaScratch::default();
        for (kind, m) in [(ArrayKind::Ula, 2u32), (ArrayKind::Ula, 8), (ArrayKind::Ula, 64), (ArrayKind::Uca, 3), (ArrayKind::Uca, 16), (ArrayKind::Uca, 64)] {
            let array = ArrayGeometry::new(kind, m);
            for phi in [0.05, 0.7, 1.5707, 2.9, 3.3, 5.9] {
                let est = estimate_angle(&echo(&array, phi, 12), &array, &mut scratch);
                let want = match kind {
                    // a ULA sees cos φ: φ and 2π − φ are the same to it
                    ArrayKind::Ula => phi.cos().acos(),
                    ArrayKind::Uca => phi,
                };
                assert!((est.local_rad - want).abs() < 1e-7, "{kind:?} M={m} φ={phi}: {}", est.local_rad);
            }
        }
    }

    #[test]
    fn the_spectrum_is_the_beam_scan() {
        // Λ from the covariance against Σ_k |Σ_m Y e^{−jθ_m}|² directly
        let mut scratch = AoaScratch::default();
        for (kind, m) in [(ArrayKind::Ula, 5u32), (ArrayKind::Uca, 7)] {
            let array = ArrayGeometry::new(kind, m);
            let mut e = echo(&array, 1.1, 9);
            for (i, y) in e.y.iter_mut().enumerate() {
                *y += Complex64::new((i as f64 * 0.7).sin(), (i as f64 * 1.3).cos());
            }
            covariance(&e, &mut scratch.covariance);
            for phi in [0.2, 1.0, 2.5, 4.0] {
                let direct: f64 = (0..9)
                    .map(|k| {
                        (0..m as usize)
                            .map(|a| e.antenna(a)[k] * Complex64::from_polar(1.0, -array.phase(a, phi)))
                            .sum::<Complex64>()
                            .norm_sqr()
                    })
                    .sum();
                let size = m as usize;
                let got = match kind {
                    ArrayKind::Ula => {
                        let lags: Vec<Complex64> = (0..size)
                            .map(|l| (0..size - l).map(|a| scratch.covariance[upper(a, a + l, size)].conj()).sum())
                            .collect();
                        ula_spectrum(&lags, phi.cos())
                    }
                    ArrayKind::Uca => uca_spectrum(&scratch.covariance, &array, phi, &mut Vec::new()),
                };
                assert!((got / direct - 1.0).abs() < 1e-12, "{kind:?} φ={phi}: {got} vs {direct}");
            }
        }
    }
}
