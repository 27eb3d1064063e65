//! Angle of arrival from the per-subcarrier echo of the M-antenna array (docs/angles.md).
//!
//! With one unknown complex gain per subcarrier (the delay is not known to the angle search)
//! and white noise, the maximum-likelihood direction maximises the beam-scan spectrum
//! `Λ(φ) = Σ_k |Σ_m Y_{m,k} e^{−jθ_m(φ)}|²` (θ_m the steering phase of [`ArrayGeometry`]). With
//! the spatial covariance `R_{mm'} = Σ_k Y_{m,k} Y*_{m',k}` (one pass over the echo, O(n M²/2)),
//! `Λ(φ) = Σ_m R_mm + 2 Re Σ_{m<m'} R_{mm'} e^{j(θ_{m'} − θ_m)}`:
//! - **ULA**: θ_{m'} − θ_m = −π (m' − m) u with u = cos φ, so Λ is a trigonometric polynomial in u
//!   with the lag sums `r_l = Σ_m R_{m+l,m}` as coefficients, `Λ(u) = r_0 + 2 Re Σ_{l≥1} r_l e^{jπ l u}`
//!   (the beam-scan spectrum `Σ_k |Σ_m Y e^{+jπ m u}|²` of docs/angles.md), O(M) per evaluation; u is searched over one
//!   period [−1, 1) (λ/2 spacing: u = ±1, the two endfire directions, are the same to it);
//! - **UCA**: O(M²) per evaluation, φ searched over [0, 2π).
//!
//! A grid finds the peaks (a ULA's from one FFT of its lag sums, 8 points per main lobe; a
//! UCA's 3 per main lobe, from steering phasors tabulated once per array in [`AngleSearch`]);
//! the best few (within 3 dB of the largest) are refined by a safeguarded Newton iteration
//! with analytic derivatives between their grid neighbours, to 10⁻⁹ of the grid step, far
//! below the bound.

use super::echo::Echo;
use crate::array::ArrayGeometry;
use crate::params::ArrayKind;
use rustfft::num_complex::Complex64;
use rustfft::{Fft, FftPlanner};
use std::f64::consts::{PI, TAU};
use std::sync::Arc;

/// Grid maxima refined, at most.
const PEAK_CANDIDATES: usize = 3;

/// Only grid maxima within this factor (3 dB) of the largest are refined.
const CANDIDATE_WINDOW: f64 = 0.5;

/// The refinement stops when a Newton step is below this fraction of the grid step.
const REFINE_TOLERANCE: f64 = 1e-9;

/// Steps of the refinement at most (bisection halves the bracket 2⁶⁰ times before this).
const REFINE_STEPS: usize = 60;

/// Buffers of the angle search, reused from one estimate to the next.
#[derive(Debug, Clone, Default)]
pub struct AoaScratch {
    /// R_{mm'} for m ≤ m', row-major upper triangle.
    covariance: Vec<Complex64>,
    /// The echo's real and imaginary parts.
    re: Vec<f64>,
    im: Vec<f64>,
    /// r_l of a ULA.
    lags: Vec<Complex64>,
    /// The FFT buffer of a ULA's grid.
    fft: Vec<Complex64>,
    spectrum: Vec<f64>,
    /// Per-evaluation buffers of a UCA: e^{jθ_m}, θ_m, θ'_m.
    phases: Vec<Complex64>,
    thetas: Vec<f64>,
    slopes: Vec<f64>,
}

/// What the angle search of one array needs, computed once: its grid, a ULA's FFT over it and
/// a UCA's steering phasors on it.
#[derive(Clone)]
pub struct AngleSearch {
    /// The array.
    pub array: ArrayGeometry,
    /// Grid points over one period (cos φ ∈ [−1, 1) for a ULA, φ ∈ [0, 2π) for a UCA).
    pub grid: usize,
    /// e^{jθ_m(φ_g)} of a UCA's grid, grid-point-major (empty for a ULA).
    steering: Vec<Complex64>,
    /// The inverse FFT of the grid's length (a ULA's Λ on the grid from its lag sums).
    fft: Option<Arc<dyn Fft<f64>>>,
}

/// Two searches of one array are the same search (the FFT plan is derived from the grid).
impl PartialEq for AngleSearch {
    fn eq(&self, other: &Self) -> bool {
        self.array == other.array && self.grid == other.grid
    }
}

impl std::fmt::Debug for AngleSearch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AngleSearch").field("array", &self.array).field("grid", &self.grid).finish()
    }
}

impl AngleSearch {
    /// The search of `array`: 8 points per main lobe at least, in cos φ for a ULA (8M over
    /// [−1, 1), lobe half-width 2/M) and in φ for a UCA (2M over 2π: its lobe half-width
    /// 2.4/(2πr/λ) ≈ 4.7/M rad holds 3 of them), and never fewer than 32.
    pub fn new(array: ArrayGeometry) -> Self {
        let size = array.elements as usize;
        let (grid, steering) = match array.kind {
            // a power of two for the FFT
            ArrayKind::Ula => (grid_size(8 * size).next_power_of_two(), Vec::new()),
            ArrayKind::Uca => {
                let g = grid_size(2 * size);
                let h = TAU / g as f64;
                let steering = (0..g)
                    .flat_map(|i| {
                        (0..size).map(move |m| Complex64::from_polar(1.0, array.phase(m, h * i as f64)))
                    })
                    .collect();
                (g, steering)
            }
        };
        let fft = (array.kind == ArrayKind::Ula).then(|| FftPlanner::new().plan_fft_inverse(grid));
        AngleSearch { array, grid, steering, fft }
    }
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
/// The ML direction of `echo` with the prepared `search` (module docs).
pub fn estimate_angle_with(echo: &Echo, search: &AngleSearch, scratch: &mut AoaScratch) -> AngleEstimate {
    let array = &search.array;
    let size = echo.antennas;
    // a UCA's spectrum from the echo itself needs no covariance (and it would cost as much as
    // the search: M²/2 dot products over the subcarriers)
    if array.kind == ArrayKind::Ula || !uses_direct(echo) {
        covariance_split(echo, &mut scratch.re, &mut scratch.im, &mut scratch.covariance);
    }
    match array.kind {
        ArrayKind::Ula => {
            // r_l = Σ_m R_{m+l,m} = Σ_m conj(R_{m,m+l})
            let lags = &mut scratch.lags;
            lags.clear();
            lags.extend((0..size).map(|l| {
                (0..size - l).map(|m| scratch.covariance[upper(m, m + l, size)].conj()).sum::<Complex64>()
            }));
            let lags = &scratch.lags;
            let g = search.grid;
            let h = 2.0 / g as f64;
            // on the grid u_p = −1 + 2p/G: e^{jπ l u_p} = (−1)^l e^{j2π lp/G}, so Λ_p is r_0 plus
            // twice the real part of the inverse FFT of (−1)^l r_l (l ≥ 1)
            let buffer = &mut scratch.fft;
            buffer.clear();
            buffer.push(Complex64::new(0.0, 0.0));
            buffer.extend(lags.iter().enumerate().skip(1).map(|(l, r)| if l % 2 == 0 { *r } else { -r }));
            buffer.resize(g, Complex64::new(0.0, 0.0));
            if let Some(fft) = &search.fft {
                fft.process(buffer);
            }
            let r0 = lags.first().map_or(0.0, |r| r.re);
            scratch.spectrum.clear();
            scratch.spectrum.extend(buffer.iter().map(|b| r0 + 2.0 * b.re));
            let best = refine_peaks(&scratch.spectrum, -1.0, h, |u| lag_spectrum(lags, u));
            let u = wrap_unit(best.0);
            AngleEstimate { local_rad: u.clamp(-1.0, 1.0).acos(), spectrum: best.1 }
        }
        ArrayKind::Uca => {
            let h = TAU / search.grid as f64;
            let direct = uses_direct(echo);
            scratch.spectrum.clear();
            for steering in search.steering.chunks_exact(size) {
                let v = if direct {
                    uca_direct(echo, steering, None).0
                } else {
                    uca_covariance(&scratch.covariance, steering, None).0
                };
                scratch.spectrum.push(v);
            }
            let cov = &scratch.covariance;
            let (phases, thetas, slopes) = (&mut scratch.phases, &mut scratch.thetas, &mut scratch.slopes);
            let kappa = array.uca_radius_wavenumbers();
            let best = refine_peaks(&scratch.spectrum, 0.0, h, |phi| {
                phases.clear();
                thetas.clear();
                slopes.clear();
                for m in 0..size {
                    let gamma = TAU * m as f64 / size as f64;
                    let (sin, cos) = (phi - gamma).sin_cos();
                    thetas.push(kappa * cos);
                    phases.push(Complex64::from_polar(1.0, kappa * cos));
                    slopes.push(-kappa * sin);
                }
                let derivatives = Some((&thetas[..], &slopes[..]));
                if direct {
                    uca_direct(echo, phases, derivatives)
                } else {
                    uca_covariance(cov, phases, derivatives)
                }
            });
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

/// Whether a UCA's spectrum is cheaper from the echo itself (n subcarriers, O(n M) per
/// evaluation) than from the covariance (O(M²/2)).
fn uses_direct(echo: &Echo) -> bool {
    2 * echo.subcarriers < echo.antennas
}

/// The upper triangle of R_{mm'} = Σ_k Y_{m,k} Y*_{m',k}, from the echo split into real and
/// imaginary parts (`re`, `im`: buffers), so that each dot product is four plain sums of
/// products over contiguous `f64`s, which vectorise.
fn covariance_split(echo: &Echo, re: &mut Vec<f64>, im: &mut Vec<f64>, out: &mut Vec<Complex64>) {
    let (size, n) = (echo.antennas, echo.subcarriers);
    re.clear();
    im.clear();
    re.extend(echo.y.iter().map(|y| y.re));
    im.extend(echo.y.iter().map(|y| y.im));
    out.clear();
    for m in 0..size {
        let (ar, ai) = (&re[m * n..(m + 1) * n], &im[m * n..(m + 1) * n]);
        for mp in m..size {
            let (br, bi) = (&re[mp * n..(mp + 1) * n], &im[mp * n..(mp + 1) * n]);
            out.push(Complex64::new(dot(ar, br) + dot(ai, bi), dot(ai, br) - dot(ar, bi)));
        }
    }
}

/// Σ a_i b_i with eight independent partial sums (vectorises; the order is fixed, so the
/// result is deterministic).
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f64 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    acc.iter().sum::<f64>() + tail
}

/// The upper triangle of R_{mm'} (the reference of [`covariance_split`]).
#[cfg(test)]
fn covariance(echo: &Echo, out: &mut Vec<Complex64>) {
    let size = echo.antennas;
    out.clear();
    for m in 0..size {
        for mp in m..size {
            out.push(echo.antenna(m).iter().zip(echo.antenna(mp)).map(|(x, y)| x * y.conj()).sum());
        }
    }
}

/// Λ(u) of a ULA and its first two derivatives from its lag sums:
/// `Λ = r_0 + 2 Re Σ r_l e^{jπlu}`, `Λ' = −2 Σ πl Im(r_l e^{jπlu})`, `Λ'' = −2 Σ (πl)² Re(r_l e^{jπlu})`.
/// (The same form is the Doppler objective across pilot symbols, [`super::doppler`].)
pub(crate) fn lag_spectrum(lags: &[Complex64], u: f64) -> (f64, f64, f64) {
    let step = Complex64::from_polar(1.0, PI * u);
    let mut e = Complex64::new(1.0, 0.0);
    let (mut value, mut slope, mut curvature) = (0.0, 0.0, 0.0);
    for (l, r) in lags.iter().enumerate().skip(1) {
        // re-anchored every 32 lags so that the recursion's rounding stays small
        e = if l % 32 == 0 { Complex64::from_polar(1.0, PI * u * l as f64) } else { e * step };
        let t = r * e;
        let w = PI * l as f64;
        value += t.re;
        slope += w * t.im;
        curvature += w * w * t.re;
    }
    (lags.first().map_or(0.0, |r| r.re) + 2.0 * value, -2.0 * slope, -2.0 * curvature)
}

/// Λ(φ) of a UCA from the upper triangle of R and the steering phasors p_m = e^{jθ_m};
/// with the slopes θ'_m also Λ' and Λ'' (θ''_m = −θ_m for a circle):
/// `Λ = Σ R_mm + 2 Re Σ_{m<m'} R_{mm'} e^{jΔ}` with Δ = θ_{m'} − θ_m, so
/// `Λ' = −2 Σ Im(R e^{jΔ}) Δ'` and `Λ'' = 2 Σ [Im(R e^{jΔ}) Δ − Re(R e^{jΔ}) Δ'²]`.
fn uca_covariance(
    cov: &[Complex64],
    phases: &[Complex64],
    slopes: Option<(&[f64], &[f64])>,
) -> (f64, f64, f64) {
    let size = phases.len();
    let (mut diagonal, mut value, mut slope, mut curvature) = (0.0, 0.0, 0.0, 0.0);
    for m in 0..size {
        let row = &cov[upper(m, m, size)..upper(m, size - 1, size) + 1];
        diagonal += row[0].re;
        let conj_m = phases[m].conj();
        match slopes {
            None => {
                for (r, p) in row[1..].iter().zip(&phases[m + 1..]) {
                    value += (r * (conj_m * p)).re;
                }
            }
            Some((theta, d)) => {
                for (i, (r, p)) in row[1..].iter().zip(&phases[m + 1..]).enumerate() {
                    let mp = m + 1 + i;
                    let t = r * (conj_m * p);
                    let dd = d[mp] - d[m];
                    let delta = theta[mp] - theta[m];
                    value += t.re;
                    slope += t.im * dd;
                    curvature += t.im * delta - t.re * dd * dd;
                }
            }
        }
    }
    (diagonal + 2.0 * value, -2.0 * slope, 2.0 * curvature)
}

/// Λ(φ) of a UCA directly from the echo, `Σ_k |b_k|²` with `b_k = Σ_m p_m* Y_{m,k}`; with the
/// slopes also Λ' = 2 Re Σ b_k* b'_k and Λ'' = 2 Σ (|b'_k|² + Re(b_k* b''_k)), where
/// b'_k = Σ_m (−jθ'_m) p_m* Y_{m,k} and b''_k = Σ_m (jθ_m − θ'_m²) p_m* Y_{m,k}.
fn uca_direct(echo: &Echo, phases: &[Complex64], slopes: Option<(&[f64], &[f64])>) -> (f64, f64, f64) {
    let (mut value, mut slope, mut curvature) = (0.0, 0.0, 0.0);
    for k in 0..echo.subcarriers {
        let (mut b, mut b1, mut b2) =
            (Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0));
        for (m, p) in phases.iter().enumerate() {
            let x = p.conj() * echo.y[m * echo.subcarriers + k];
            b += x;
            if let Some((theta, d)) = slopes {
                b1 += x * Complex64::new(0.0, -d[m]);
                b2 += x * Complex64::new(-d[m] * d[m], theta[m]);
            }
        }
        value += b.norm_sqr();
        if slopes.is_some() {
            slope += 2.0 * (b.conj() * b1).re;
            curvature += 2.0 * (b1.norm_sqr() + (b.conj() * b2).re);
        }
    }
    (value, slope, curvature)
}

/// The best local maximum of a periodic function sampled as `spectrum` on the grid
/// `from + h·i`: the grid maxima within 3 dB of the largest (at most [`PEAK_CANDIDATES`]) are
/// refined by [`newton_max`] between their neighbours. `f` gives (value, first, second
/// derivative). Returns (argmax, max).
pub(crate) fn refine_peaks(
    spectrum: &[f64],
    from: f64,
    h: f64,
    mut f: impl FnMut(f64) -> (f64, f64, f64),
) -> (f64, f64) {
    let g = spectrum.len();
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
        let (x, v) = newton_max(&mut f, centre, h, REFINE_TOLERANCE * h);
        if v > best.1 {
            best = (x, v);
        }
    }
    best
}

/// The local maximum of `f` within `[centre − h, centre + h]`: Newton steps on f' = 0, each
/// replaced by a bisection of the bracket when it would leave it or f is not concave there;
/// done when a Newton step is below `tol` (it is then taken).
fn newton_max(f: &mut impl FnMut(f64) -> (f64, f64, f64), centre: f64, h: f64, tol: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (centre - h, centre + h);
    let mut x = centre;
    let (mut value, mut slope, mut curvature) = f(x);
    let mut best = (x, value);
    for _ in 0..REFINE_STEPS {
        let newton = -slope / curvature;
        if curvature < 0.0 && newton.abs() <= tol {
            x = (x + newton).clamp(lo, hi);
            value = f(x).0;
            break;
        }
        if slope > 0.0 {
            lo = x;
        } else {
            hi = x;
        }
        let next = x + newton;
        x = if curvature < 0.0 && next > lo && next < hi { next } else { 0.5 * (lo + hi) };
        (value, slope, curvature) = f(x);
        if value > best.1 {
            best = (x, value);
        }
        if hi - lo <= tol {
            break;
        }
    }
    if value > best.1 { (x, value) } else { best }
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
        for (kind, m) in [
            (ArrayKind::Ula, 2u32),
            (ArrayKind::Ula, 8),
            (ArrayKind::Ula, 64),
            (ArrayKind::Uca, 3),
            (ArrayKind::Uca, 16),
            (ArrayKind::Uca, 64),
        ] {
            let array = ArrayGeometry::new(kind, m);
            for phi in [0.05, 0.7, 1.5, 2.9, 3.3, 5.9] {
                let est = estimate_angle_with(&echo(&array, phi, 12), &AngleSearch::new(array), &mut scratch);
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
                            .map(|l| {
                                (0..size - l).map(|a| scratch.covariance[upper(a, a + l, size)].conj()).sum()
                            })
                            .collect();
                        lag_spectrum(&lags, phi.cos()).0
                    }
                    ArrayKind::Uca => {
                        let p: Vec<Complex64> =
                            (0..size).map(|a| Complex64::from_polar(1.0, array.phase(a, phi))).collect();
                        let via_cov = uca_covariance(&scratch.covariance, &p, None).0;
                        let direct = uca_direct(&e, &p, None).0;
                        assert!((via_cov / direct - 1.0).abs() < 1e-12);
                        via_cov
                    }
                };
                assert!((got / direct - 1.0).abs() < 1e-12, "{kind:?} φ={phi}: {got} vs {direct}");
            }
        }
    }

    #[test]
    fn the_split_covariance_is_the_covariance() {
        let array = ArrayGeometry::new(ArrayKind::Uca, 5);
        let mut e = echo(&array, 0.4, 19);
        for (i, y) in e.y.iter_mut().enumerate() {
            *y += Complex64::new((i as f64 * 0.9).sin(), (i as f64 * 0.2).cos());
        }
        let (mut a, mut b) = (Vec::new(), Vec::new());
        covariance(&e, &mut a);
        covariance_split(&e, &mut Vec::new(), &mut Vec::new(), &mut b);
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).norm() < 1e-12 * x.norm().max(1.0), "{x} vs {y}");
        }
    }

    #[test]
    fn analytic_derivatives_match_finite_differences() {
        let mut scratch = AoaScratch::default();
        for (kind, m, n) in [(ArrayKind::Ula, 6u32, 5usize), (ArrayKind::Uca, 7, 2), (ArrayKind::Uca, 7, 9)] {
            let array = ArrayGeometry::new(kind, m);
            let mut e = echo(&array, 0.9, n);
            for (i, y) in e.y.iter_mut().enumerate() {
                *y += Complex64::new((i as f64 * 0.3).cos(), (i as f64 * 2.1).sin());
            }
            covariance(&e, &mut scratch.covariance);
            let size = m as usize;
            let lags: Vec<Complex64> = (0..size)
                .map(|l| (0..size - l).map(|a| scratch.covariance[upper(a, a + l, size)].conj()).sum())
                .collect();
            let kappa = array.uca_radius_wavenumbers();
            let eval = |x: f64, direct: bool| match kind {
                ArrayKind::Ula => lag_spectrum(&lags, x),
                ArrayKind::Uca => {
                    let thetas: Vec<f64> =
                        (0..size).map(|a| kappa * (x - TAU * a as f64 / size as f64).cos()).collect();
                    let slopes: Vec<f64> =
                        (0..size).map(|a| -kappa * (x - TAU * a as f64 / size as f64).sin()).collect();
                    let p: Vec<Complex64> = thetas.iter().map(|&t| Complex64::from_polar(1.0, t)).collect();
                    if direct {
                        uca_direct(&e, &p, Some((&thetas, &slopes)))
                    } else {
                        uca_covariance(&scratch.covariance, &p, Some((&thetas, &slopes)))
                    }
                }
            };
            for x in [0.2, 0.7, 2.9] {
                for direct in [false, true] {
                    let h = 1e-5;
                    let (v, d1, d2) = eval(x, direct);
                    let (vp, d1p, _) = eval(x + h, direct);
                    let (vm, d1m, _) = eval(x - h, direct);
                    let scale = v.abs().max(1.0);
                    assert!(((vp - vm) / (2.0 * h) - d1).abs() < 1e-5 * scale, "{kind:?} x={x}: Λ' {d1}");
                    assert!(((d1p - d1m) / (2.0 * h) - d2).abs() < 1e-4 * scale, "{kind:?} x={x}: Λ'' {d2}");
                }
            }
        }
    }
}
