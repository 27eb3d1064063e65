//! Time-of-arrival ranging (docs/beyond.md): the maximum-likelihood delay of the per-subcarrier
//! echo and the range d̂ = c·τ̂/2.
//!
//! With one unknown complex gain per antenna (flat fading), the ML delay maximises the delay
//! spectrum `Λ(τ) = Σ_m |Σ_k Y_{m,k} e^{+j2π f_k τ}|²` over the unambiguous interval
//! [0, 1/(sΔf)) of the layout. A zero-padded inverse FFT over the pilot subcarriers evaluates
//! Λ on a grid of at least `oversampling` (and at least 2) points per subcarrier; the best few
//! local maxima of the grid are refined by a safeguarded Newton iteration on Λ' = 0 (analytic
//! derivatives, bracketed by the neighbouring grid points) to 10⁻⁹ of the main lobe, far below
//! the bound.
//!
//! The refinement does not go back to the antennas: Λ is a trigonometric polynomial,
//! `Λ(τ) = R_0 + 2 Re Σ_{k≥1} R_k e^{j2π k sΔf τ}`, whose coefficients are the antenna-summed
//! autocorrelation of Y, `R_k = Σ_m Σ_i Y_{m,i+k} Y*_{m,i}`. With a grid of at least 2n − 1
//! points they are the forward FFT of the grid values divided by its length (exactly: the
//! circular autocorrelation of the zero-padded sequences is the linear one), so one FFT of the
//! grid makes every later evaluation of Λ, Λ' and Λ'' cost O(n) whatever M.
//!
//! Under multipath the strongest peak of Λ lies at a later, stronger path: a biased range. The
//! first-path estimator takes instead the earliest peak within X dB of the maximum, looking back
//! up to half the unambiguous interval from the strongest one.

use super::echo::Echo;
use crate::params::ToaEstimatorKind;
use crate::pilots::PilotLayout;
use rustfft::num_complex::Complex64;
use rustfft::{Fft, FftPlanner};
use std::f64::consts::TAU;
use std::sync::Arc;

/// Local maxima of the grid that the peak estimator refines, at most.
pub const PEAK_CANDIDATES: usize = 3;

/// Only grid maxima within this factor (3 dB) of the largest are refined.
const CANDIDATE_WINDOW: f64 = 0.5;

/// The refinement stops when a step is below this fraction of the main-lobe width.
const REFINE_TOLERANCE: f64 = 1e-9;

/// Steps of the refinement at most (bisection halves the bracket 2⁶⁰ times before this).
const REFINE_STEPS: usize = 60;

/// The grid search of one pilot layout: inverse and forward FFTs of a power-of-two length.
#[derive(Clone)]
pub struct DelaySearch {
    inverse: Arc<dyn Fft<f64>>,
    forward: Arc<dyn Fft<f64>>,
    /// Grid points over the unambiguous interval (at least 2n).
    pub len: usize,
}

impl std::fmt::Debug for DelaySearch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DelaySearch").field("len", &self.len).finish()
    }
}

impl DelaySearch {
    /// The search of `layout` with at least `oversampling` grid points per pilot subcarrier
    /// (and at least 2, which the autocorrelation needs).
    pub fn new(layout: &PilotLayout, oversampling: u32) -> Self {
        let len = (layout.subcarriers as usize * oversampling.max(2) as usize).next_power_of_two().max(8);
        let mut planner = FftPlanner::new();
        DelaySearch { inverse: planner.plan_fft_inverse(len), forward: planner.plan_fft_forward(len), len }
    }
}

/// Buffers of the delay search, reused from one estimate to the next.
#[derive(Debug, Clone, Default)]
pub struct ToaScratch {
    buffer: Vec<Complex64>,
    fft: Vec<Complex64>,
    spectrum: Vec<f64>,
    /// R_k, k = 0..n − 1.
    autocorrelation: Vec<Complex64>,
}

/// The delay estimate of one echo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayEstimate {
    /// τ̂ in [0, 1/(sΔf)), s.
    pub delay_s: f64,
    /// Λ(τ̂).
    pub spectrum: f64,
}

/// Steps of each phasor recursion between exact anchors.
const ANCHOR_EVERY: usize = 16;

/// Independent phasor recursions interleaved in [`spectrum_at`] (so that consecutive complex
/// products do not wait on each other).
const CHAINS: usize = 4;

/// Λ and its first two derivatives at `tau` from the autocorrelation `r` of a layout with
/// angular frequency step `w` = 2π sΔf: `Λ = R_0 + 2 Re Σ R_k e^{jwkτ}`,
/// `Λ' = −2 Σ wk Im(R_k e^{jwkτ})`, `Λ'' = −2 Σ (wk)² Re(R_k e^{jwkτ})`.
fn spectrum_at(r: &[Complex64], w: f64, tau: f64) -> (f64, f64, f64) {
    let mut value = [0.0; CHAINS];
    let mut slope = [0.0; CHAINS];
    let mut curvature = [0.0; CHAINS];
    let stride = Complex64::from_polar(1.0, w * CHAINS as f64 * tau);
    // chain c carries e^{jwkτ} for the lags k ≡ c + 1 (mod CHAINS), k ≥ 1
    let lags = &r[1.min(r.len())..];
    for (block, rs) in lags.chunks(CHAINS * ANCHOR_EVERY).enumerate() {
        let first = 1 + block * CHAINS * ANCHOR_EVERY;
        let mut e: [Complex64; CHAINS] =
            std::array::from_fn(|c| Complex64::from_polar(1.0, w * (first + c) as f64 * tau));
        for (i, group) in rs.chunks(CHAINS).enumerate() {
            for (c, rk) in group.iter().enumerate() {
                let k = (first + i * CHAINS + c) as f64;
                let t = rk * e[c];
                let wk = w * k;
                value[c] += t.re;
                slope[c] += wk * t.im;
                curvature[c] += wk * wk * t.re;
                e[c] *= stride;
            }
        }
    }
    let sum = |x: [f64; CHAINS]| x.iter().sum::<f64>();
    (r[0].re + 2.0 * sum(value), -2.0 * sum(slope), -2.0 * sum(curvature))
}

/// The local maximum of Λ within `[centre − h, centre + h]`: Newton steps on Λ' = 0, each
/// replaced by a bisection of the bracket when it would leave it or Λ is not concave there;
/// done when a Newton step is below the tolerance (it is then taken: quadratic convergence
/// leaves an error of the order of its square).
fn refine(r: &[Complex64], layout: &PilotLayout, centre: f64, h: f64) -> DelayEstimate {
    let tol = REFINE_TOLERANCE * layout.main_lobe_s();
    let w = TAU * layout.step_hz();
    let (mut lo, mut hi) = (centre - h, centre + h);
    let mut tau = centre;
    let (mut value, mut slope, mut curvature) = spectrum_at(r, w, tau);
    let mut best = DelayEstimate { delay_s: tau, spectrum: value };
    for _ in 0..REFINE_STEPS {
        let newton = -slope / curvature;
        if curvature < 0.0 && newton.abs() <= tol {
            tau = (tau + newton).clamp(lo, hi);
            value = spectrum_at(r, w, tau).0;
            break;
        }
        if slope > 0.0 {
            lo = tau;
        } else {
            hi = tau;
        }
        let target = tau + newton;
        tau = if curvature < 0.0 && target > lo && target < hi { target } else { 0.5 * (lo + hi) };
        (value, slope, curvature) = spectrum_at(r, w, tau);
        if value > best.spectrum {
            best = DelayEstimate { delay_s: tau, spectrum: value };
        }
    }
    // At the top Λ is flat to the last bits, so its values cannot rank iterates there: the
    // root of Λ' the iteration ended on is the estimate, unless a bracket step left the peak.
    if value >= best.spectrum * (1.0 - 1e-12) {
        DelayEstimate { delay_s: tau, spectrum: value }
    } else {
        best
    }
}

/// The delay estimate of `echo` (pilots `layout`) by `kind`; `threshold_db` is the
/// first-path estimator's threshold below the maximum.
pub fn estimate_delay(
    echo: &Echo,
    layout: &PilotLayout,
    search: &DelaySearch,
    kind: ToaEstimatorKind,
    threshold_db: f64,
    scratch: &mut ToaScratch,
) -> DelayEstimate {
    let len = search.len;
    let period = layout.unambiguous_delay_s();
    let h = period / len as f64;
    grid_spectrum(echo, search, scratch);
    autocorrelation(echo.subcarriers, search, scratch);
    let (p, r) = (&scratch.spectrum, &scratch.autocorrelation[..]);
    // len is a power of two: indices wrap with a mask
    let wrap = len - 1;
    let is_peak = |q: usize| p[q] > p[(q + wrap) & wrap] && p[q] >= p[(q + 1) & wrap];
    // the best local maxima of the grid, refined
    let mut candidates: Vec<(f64, usize)> = Vec::with_capacity(PEAK_CANDIDATES + 1);
    for q in (0..len).filter(|&q| is_peak(q)) {
        if candidates.len() < PEAK_CANDIDATES || p[q] > candidates[candidates.len() - 1].0 {
            let at = candidates.partition_point(|c| c.0 >= p[q]);
            candidates.insert(at, (p[q], q));
            candidates.truncate(PEAK_CANDIDATES);
        }
    }
    if candidates.is_empty() {
        // a flat spectrum (no echo, no noise): any delay is as likely; take the first bin's
        candidates.push((p[0], 0));
    }
    let mut best = DelayEstimate { delay_s: 0.0, spectrum: f64::NEG_INFINITY };
    let mut best_bin = 0;
    // a local maximum more than 3 dB below the best one on the grid cannot overtake it: the
    // grid sits below a peak of Λ by less than 1 dB at 2 or more points per subcarrier
    let floor = candidates[0].0 * CANDIDATE_WINDOW;
    for &(_, q) in candidates.iter().filter(|c| c.0 >= floor) {
        let refined = refine(r, layout, q as f64 * h, h);
        if refined.spectrum > best.spectrum {
            best = refined;
            best_bin = q;
        }
    }
    if kind == ToaEstimatorKind::FirstPath {
        let threshold = best.spectrum * 10f64.powf(-threshold_db / 10.0);
        // the grid can sit below a peak by the scalloping of the grid (< 1 dB at 2 points
        // per subcarrier): screen with that margin, decide on the refined value
        let screen = threshold * 10f64.powf(-0.1);
        for back in (1..len / 2).rev() {
            let q = (best_bin + len - back) & wrap;
            if p[q] >= screen && is_peak(q) {
                let refined = refine(r, layout, q as f64 * h, h);
                if refined.spectrum >= threshold {
                    best = refined;
                    break;
                }
            }
        }
    }
    best.delay_s = best.delay_s.rem_euclid(period);
    best
}

/// Λ on the grid τ_q = q/(len·sΔf): the inverse FFT of each antenna's zero-padded Y, squared
/// and summed over the antennas, into `scratch.spectrum`.
fn grid_spectrum(echo: &Echo, search: &DelaySearch, scratch: &mut ToaScratch) {
    let len = search.len;
    scratch.spectrum.clear();
    scratch.spectrum.resize(len, 0.0);
    let need = search.inverse.get_inplace_scratch_len().max(search.forward.get_inplace_scratch_len());
    scratch.fft.resize(need, Complex64::new(0.0, 0.0));
    for m in 0..echo.antennas {
        scratch.buffer.clear();
        scratch.buffer.extend_from_slice(echo.antenna(m));
        scratch.buffer.resize(len, Complex64::new(0.0, 0.0));
        search.inverse.process_with_scratch(&mut scratch.buffer, &mut scratch.fft);
        for (s, x) in scratch.spectrum.iter_mut().zip(&scratch.buffer) {
            *s += x.norm_sqr();
        }
    }
}

/// R_k = Σ_m Σ_i Y_{m,i+k} Y*_{m,i} for k = 0..n − 1 into `scratch.autocorrelation`: the
/// forward FFT of the grid spectrum divided by its length (exact, as the grid has at least
/// 2n − 1 points).
fn autocorrelation(n: usize, search: &DelaySearch, scratch: &mut ToaScratch) {
    let len = search.len;
    scratch.buffer.clear();
    scratch.buffer.extend(scratch.spectrum.iter().map(|&p| Complex64::new(p, 0.0)));
    search.forward.process_with_scratch(&mut scratch.buffer, &mut scratch.fft);
    let scale = 1.0 / len as f64;
    scratch.autocorrelation.clear();
    scratch.autocorrelation.extend(scratch.buffer[..n].iter().map(|x| x * scale));
}
