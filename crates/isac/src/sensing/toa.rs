//! Time-of-arrival ranging (BEYOND.md §3): the maximum-likelihood delay of the per-subcarrier
//! echo and the range d̂ = c·τ̂/2.
//!
//! With one unknown complex gain per antenna (flat fading), the ML delay maximises the delay
//! spectrum `Λ(τ) = Σ_m |Σ_k Y_{m,k} e^{+j2π f_k τ}|²` over the unambiguous interval
//! [0, 1/(sΔf)) of the layout. A zero-padded inverse FFT over the pilot subcarriers evaluates
//! Λ on a grid of at least `oversampling` points per subcarrier; the best few local maxima of
//! the grid are refined by a safeguarded Newton iteration on Λ' = 0 (analytic derivatives,
//! bracketed by the neighbouring grid points) to 10⁻⁹ of the main lobe, far below the bound.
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

/// Local maxima of the grid that the peak estimator refines.
pub const PEAK_CANDIDATES: usize = 3;

/// The refinement stops when a step is below this fraction of the main-lobe width.
const REFINE_TOLERANCE: f64 = 1e-9;

/// Steps of the refinement at most (bisection halves the bracket 2⁶⁰ times before this).
const REFINE_STEPS: usize = 60;

/// The grid search of one pilot layout: an inverse FFT of a power-of-two length.
#[derive(Clone)]
pub struct DelaySearch {
    fft: Arc<dyn Fft<f64>>,
    /// Grid points over the unambiguous interval.
    pub len: usize,
}

impl std::fmt::Debug for DelaySearch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DelaySearch").field("len", &self.len).finish()
    }
}

impl DelaySearch {
    /// The search of `layout` with at least `oversampling` grid points per pilot subcarrier.
    pub fn new(layout: &PilotLayout, oversampling: u32) -> Self {
        let len = (layout.subcarriers as usize * oversampling.max(1) as usize).next_power_of_two().max(8);
        let fft = FftPlanner::new().plan_fft_inverse(len);
        DelaySearch { fft, len }
    }
}

/// Buffers of the delay search, reused from one estimate to the next.
#[derive(Debug, Clone, Default)]
pub struct ToaScratch {
    buffer: Vec<Complex64>,
    fft: Vec<Complex64>,
    spectrum: Vec<f64>,
}

/// The delay estimate of one echo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayEstimate {
    /// τ̂ in [0, 1/(sΔf)), s.
    pub delay_s: f64,
    /// Λ(τ̂).
    pub spectrum: f64,
}

/// Λ and its first two derivatives at `tau`, with the frequencies centred on the layout's mean
/// (the magnitude of each antenna's sum does not depend on the reference frequency).
fn spectrum_at(echo: &Echo, layout: &PilotLayout, tau: f64) -> (f64, f64, f64) {
    let n = echo.subcarriers;
    let w = TAU * layout.step_hz();
    let centre = (n as f64 - 1.0) / 2.0;
    let step = Complex64::from_polar(1.0, w * tau);
    let start = Complex64::from_polar(1.0, -w * centre * tau);
    let (mut value, mut slope, mut curvature) = (0.0, 0.0, 0.0);
    for m in 0..echo.antennas {
        let mut f = Complex64::new(0.0, 0.0);
        let mut f1 = Complex64::new(0.0, 0.0);
        let mut f2 = Complex64::new(0.0, 0.0);
        let mut e = start;
        for (i, y) in echo.antenna(m).iter().enumerate() {
            let omega = (i as f64 - centre) * w;
            let t = y * e;
            f += t;
            f1 += t * omega;
            f2 += t * (omega * omega);
            e *= step;
        }
        value += f.norm_sqr();
        slope += -2.0 * (f.conj() * f1).im;
        curvature += 2.0 * (f1.norm_sqr() - (f.conj() * f2).re);
    }
    (value, slope, curvature)
}

/// The local maximum of Λ within `[centre − h, centre + h]`: Newton steps on Λ' = 0, each
/// replaced by a bisection of the bracket when it would leave it or Λ is not concave there.
fn refine(echo: &Echo, layout: &PilotLayout, centre: f64, h: f64) -> DelayEstimate {
    let tol = REFINE_TOLERANCE * layout.main_lobe_s();
    let (mut lo, mut hi) = (centre - h, centre + h);
    let mut tau = centre;
    let (mut value, mut slope, mut curvature) = spectrum_at(echo, layout, tau);
    let mut best = DelayEstimate { delay_s: tau, spectrum: value };
    for _ in 0..REFINE_STEPS {
        if slope > 0.0 {
            lo = tau;
        } else {
            hi = tau;
        }
        let newton = tau - slope / curvature;
        let next = if curvature < 0.0 && newton > lo && newton < hi { newton } else { 0.5 * (lo + hi) };
        let moved = (next - tau).abs();
        tau = next;
        (value, slope, curvature) = spectrum_at(echo, layout, tau);
        if value > best.spectrum {
            best = DelayEstimate { delay_s: tau, spectrum: value };
        }
        if moved <= tol {
            break;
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
    let p = &scratch.spectrum;
    let is_peak = |q: usize| {
        let (before, after) = (p[(q + len - 1) % len], p[(q + 1) % len]);
        p[q] > before && p[q] >= after
    };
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
    for &(_, q) in &candidates {
        let r = refine(echo, layout, q as f64 * h, h);
        if r.spectrum > best.spectrum {
            best = r;
            best_bin = q;
        }
    }
    if kind == ToaEstimatorKind::FirstPath {
        let threshold = best.spectrum * 10f64.powf(-threshold_db / 10.0);
        // the grid can sit below a peak by the scalloping of the grid (< 1 dB at 2 points
        // per subcarrier): screen with that margin, decide on the refined value
        let screen = threshold * 10f64.powf(-0.1);
        for back in (1..len / 2).rev() {
            let q = (best_bin + len - back) % len;
            if p[q] >= screen && is_peak(q) {
                let r = refine(echo, layout, q as f64 * h, h);
                if r.spectrum >= threshold {
                    best = r;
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
    scratch.fft.resize(search.fft.get_inplace_scratch_len(), Complex64::new(0.0, 0.0));
    for m in 0..echo.antennas {
        scratch.buffer.clear();
        scratch.buffer.extend_from_slice(echo.antenna(m));
        scratch.buffer.resize(len, Complex64::new(0.0, 0.0));
        search.fft.process_with_scratch(&mut scratch.buffer, &mut scratch.fft);
        for (s, x) in scratch.spectrum.iter_mut().zip(&scratch.buffer) {
            *s += x.norm_sqr();
        }
    }
}
