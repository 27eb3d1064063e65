//! Time-of-arrival ranging (docs/beyond.md): the maximum-likelihood delay of the per-subcarrier
//! echo and the range d̂ = c·τ̂/2.
//!
//! With one unknown complex gain per antenna (flat fading), the ML delay maximises the delay
//! spectrum `Λ(τ) = Σ_m |Σ_k Y_{m,k} e^{+j2π f_k τ}|²`; the peak estimator maximises it over
//! the causal delays [0, τ_max] (below) within the unambiguous interval [0, 1/(sΔf)) of the
//! layout. A zero-padded inverse FFT over the pilot subcarriers evaluates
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
//! Every estimator searches only the causal delays [0, τ_max] (τ_max from the area and the
//! channel, [`ToaConfig::max_delay_s`]): no echo arrives before the transmission, so a peak is
//! never looked for "before" zero around the period, a refined delay is never negative, and no
//! delay is reported wrapped to the end of the period.
//!
//! Under multipath the strongest peak of Λ lies at a later, stronger path: a biased range. The
//! first-path estimators (docs/multipath.md) take instead the earliest peak within D dB of the
//! strongest.
//! - **first path**: on Λ itself (rectangular window, −13.3 dB sidelobes);
//! - **windowed first path**: on Λ_w of the tapered Y, `Λ_w(τ) = Σ_m |Σ_k w_k Y_{m,k} e^{+j2π f_k τ}|²`;
//! - **MUSIC**: on the pseudo-spectrum `1/(P − S(τ))` with `S(τ) = ‖E_sᴴ a(τ)‖²` the power of
//!   the steering vector in the signal subspace ([`super::music`]). S is a delay spectrum of the
//!   signal eigenvectors as if they were antennas, so the same grid, autocorrelation and
//!   refinement find its peaks; the threshold D applies to the refined heights 1/(P − S).

use super::echo::Echo;
use super::esprit;
use super::multipath_variance::MultipathKernel;
use super::music::{self, MusicScratch};
use crate::params::{MusicOrder, Taper, ToaEstimatorKind};
use crate::pilots::PilotLayout;
use crate::special::gamma_q;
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

/// The delay estimator of one pilot layout: its inverse and forward FFTs of a power-of-two
/// length, and what a first-path estimator needs of the layout, computed once.
#[derive(Clone)]
pub struct DelaySearch {
    inverse: Arc<dyn Fft<f64>>,
    forward: Arc<dyn Fft<f64>>,
    /// Grid points over the unambiguous interval (at least 2n).
    pub len: usize,
    /// The pilots it searches.
    pub layout: PilotLayout,
    /// The estimator and its settings.
    pub config: ToaConfig,
    /// The causal window every estimator searches: 0 to τ_max (at most the period) plus one
    /// main lobe, s.
    causal: (f64, f64),
    /// The first-path estimators' per-layout data (`None` for the peak estimator).
    first_path: Option<FirstPathPlan>,
    /// The kernel of the multipath variance the echo features report (when they are measured).
    multipath: Option<MultipathKernel>,
}

/// What a first-path estimator needs of a layout ([`DelaySearch::new`]).
#[derive(Debug, Clone)]
struct FirstPathPlan {
    /// The noise test's level of the spectrum a candidate must clear: γ times the mean of the
    /// spectrum of noise alone, M·L·σ²·Σw² (w = 1 but for the windowed estimator's taper).
    level: f64,
    /// The taper's weights (the windowed estimator's; empty otherwise).
    taper: Vec<f64>,
    /// MUSIC's decimation D and sub-band P (on the sub-combs of n/D subcarriers).
    music: (usize, usize),
}

impl std::fmt::Debug for DelaySearch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DelaySearch").field("len", &self.len).finish()
    }
}

impl DelaySearch {
    /// The estimator `config` on `layout` received by `antennas` antennas, with at least
    /// `oversampling` grid points per pilot subcarrier (and at least 2, which the
    /// autocorrelation needs).
    pub fn new(layout: &PilotLayout, oversampling: u32, config: &ToaConfig, antennas: usize) -> Self {
        let len = (layout.subcarriers as usize * oversampling.max(2) as usize).next_power_of_two().max(8);
        let mut planner = FftPlanner::new();
        let causal = (0.0, config.max_delay_s.min(layout.unambiguous_delay_s()) + layout.main_lobe_s());
        let n = layout.subcarriers as usize;
        // the taper of the spectrum whose first path is the range: the windowed estimator's
        // (none, the rectangular one, otherwise)
        let taper = (config.kind == ToaEstimatorKind::WindowedFirstPath)
            .then(|| (0..n).map(|k| config.taper.weight(k, n)).collect::<Vec<f64>>());
        let first_path = (config.kind != ToaEstimatorKind::Peak).then(|| {
            let taper = taper.clone().unwrap_or_default();
            let sum_w2 = if taper.is_empty() { n as f64 } else { taper.iter().map(|w| w * w).sum() };
            // the spectrum of noise alone at one delay: Gamma(M) with mean M·L·σ²·Σw²
            let cells = (causal.1 - causal.0) * n as f64 * layout.step_hz();
            let gamma = detection_threshold(antennas, cells, config.false_alarm);
            let level = gamma * antennas as f64 * f64::from(layout.symbols) * config.noise_w * sum_w2;
            let d = music::decimation(config.music_decimation, n, layout.step_hz(), config.channel_tail_s);
            let p = music::subband(config.music_subband, n / d);
            FirstPathPlan { level, taper, music: (d, p) }
        });
        // the multipath variance of that spectrum (for MUSIC and ESPRIT the rectangular one's,
        // an approximation: docs/factory.md)
        let multipath = config.echo_features.then(|| match &taper {
            Some(w) => MultipathKernel::new(w, layout.step_hz()),
            None => MultipathKernel::new(&vec![1.0; n], layout.step_hz()),
        });
        DelaySearch {
            inverse: planner.plan_fft_inverse(len),
            forward: planner.plan_fft_forward(len),
            len,
            layout: *layout,
            config: *config,
            causal,
            first_path,
            multipath,
        }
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
    /// The tapered Y, or the signal eigenvectors (rows of the spectrum a first path is sought in).
    rows: Vec<Complex64>,
    /// The echo's sub-combs of MUSIC, rows of n/D subcarriers.
    decimated: Vec<Complex64>,
    /// R_k of the rectangular Λ while MUSIC's S is in the other buffers.
    detection: Vec<Complex64>,
    music: MusicScratch,
}

/// The delay estimator of ToA ranging and its settings (`sensing.*`, docs/multipath.md).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToaConfig {
    /// Which estimator.
    pub kind: ToaEstimatorKind,
    /// D, the first-path threshold below the strongest peak, dB.
    pub threshold_db: f64,
    /// Taper of the windowed first path.
    pub taper: Taper,
    /// P of MUSIC (absent: round(2n/3)).
    pub music_subband: Option<u32>,
    /// MUSIC's model order.
    pub music_order: MusicOrder,
    /// D, MUSIC's decimation into interleaved sub-combs (absent: [`music::decimation`]'s choice).
    pub music_decimation: Option<u32>,
    /// τ_max, the latest delay a search considers, s (∞: the whole period).
    pub max_delay_s: f64,
    /// The channel's longest tap after the first, s (0 for flat fading): what a decimated
    /// MUSIC's period must leave room for (twice: MUSIC's peaks do not scale with a path's
    /// power, so even a weak late tap must not alias into the window).
    pub channel_tail_s: f64,
    /// σ², the receiver's noise power per RE, W: the noise floor of the spectra.
    pub noise_w: f64,
    /// The probability that noise alone puts a first-path candidate above the detection
    /// threshold somewhere in the causal window ([`detection_threshold`]).
    pub false_alarm: f64,
    /// The echo features are measured (`sensing.echo_features`): the search tabulates the
    /// kernel of their multipath variance.
    pub echo_features: bool,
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
fn refine(r: &[Complex64], lobe: Lobe, centre: f64, h: f64) -> DelayEstimate {
    let Lobe { w, tol } = lobe;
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

/// The angular step and the refinement's tolerance of a spectrum over `width` subcarriers.
#[derive(Debug, Clone, Copy)]
struct Lobe {
    /// 2π sΔf, rad/s.
    w: f64,
    /// [`REFINE_TOLERANCE`] of the main lobe 2/(width·sΔf), s.
    tol: f64,
}

/// The delay estimate of `echo` by the estimator of `search` (on its layout).
pub fn estimate_delay(echo: &Echo, search: &DelaySearch, scratch: &mut ToaScratch) -> DelayEstimate {
    let layout = &search.layout;
    let Some(plan) = &search.first_path else {
        // the ML delay in the causal window: no threshold, no noise test
        return peak_delay(echo, search, scratch);
    };
    let config = &search.config;
    let full = Spectrum::of(layout, echo.subcarriers, 1, None);
    let n = echo.subcarriers;
    let detect = Detection { own: !config.kind.uses_subspace(), level: plan.level, lobe: full.lobe };
    match config.kind {
        ToaEstimatorKind::Music | ToaEstimatorKind::Esprit => {
            subspace_first_path(echo, search, plan, (&full, &detect), scratch)
        }
        ToaEstimatorKind::WindowedFirstPath => {
            let mut rows = std::mem::take(&mut scratch.rows);
            rows.clear();
            for m in 0..echo.antennas {
                rows.extend(echo.antenna(m).iter().zip(&plan.taper).map(|(y, w)| y * w));
            }
            grid_spectrum(&rows, n, search, scratch);
            scratch.rows = rows;
            autocorrelation(n, search, scratch);
            first_path(&full, search, search.causal, config.threshold_db, &detect, scratch)
        }
        _ => {
            grid_spectrum(&echo.y, n, search, scratch);
            autocorrelation(n, search, scratch);
            first_path(&full, search, search.causal, config.threshold_db, &detect, scratch)
        }
    }
}

/// The dynamic range of the delay profile behind the delay-spread feature, dB: cells further
/// below the strongest are left out (the taper's far sidelobes).
const PROFILE_RANGE_DB: f64 = 30.0;

/// The features of `echo` an AP reports with its range (`sensing.echo_features`,
/// [`EchoFeatures`], docs/factory.md), at its first-path delay `first_path_s`, from the
/// untapered spectrum Λ(τ) = Σ_m |Σ_k Y_{m,k} e^{jωkτ}|² of `search`'s layout:
/// - the first-path ratio (Λ(τ̂) − μ)/(n·(Σ|Y|² − μ)), clamped to [0, 1], where μ = M·n·L·σ² is
///   the mean of Λ and of Σ|Y|² under noise alone (the ratio is 1 for a single path);
/// - the RMS delay spread of the Hann-tapered spectrum Λ_w on the grid cells from τ̂ − one main
///   lobe to τ̂ + the causal window (cyclically) whose Λ_w clears both γ·μ_w (the detection
///   threshold over the window's cells at the first-path false-alarm level; μ_w = M·L·σ²·Σw²)
///   and the strongest cell less [`PROFILE_RANGE_DB`], weighted by Λ_w − μ_w.
pub fn echo_features(
    echo: &Echo,
    search: &DelaySearch,
    scratch: &mut ToaScratch,
    first_path_s: f64,
) -> crate::report::EchoFeatures {
    let layout = &search.layout;
    let config = &search.config;
    let n = echo.subcarriers;
    let w = TAU * layout.step_hz();
    let noise = echo.antennas as f64 * n as f64 * f64::from(layout.symbols) * config.noise_w;
    // Λ(τ̂), exactly
    let step = Complex64::from_polar(1.0, w * first_path_s);
    let mut at_first = 0.0;
    for m in 0..echo.antennas {
        let (mut sum, mut e) = (Complex64::new(0.0, 0.0), Complex64::new(1.0, 0.0));
        for (k, y) in echo.antenna(m).iter().enumerate() {
            if k % ANCHOR_EVERY == 0 {
                e = Complex64::from_polar(1.0, w * k as f64 * first_path_s);
            }
            sum += y * e;
            e *= step;
        }
        at_first += sum.norm_sqr();
    }
    let energy: f64 = echo.y.iter().map(|y| y.norm_sqr()).sum::<f64>() - noise;
    let ratio = if energy > 0.0 { ((at_first - noise) / (n as f64 * energy)).clamp(0.0, 1.0) } else { 0.0 };
    // the delay profile on the grid, through a Hann taper (its sidelobes, −31.5 dB and
    // falling fast, would otherwise spread a single path over the whole period)
    let mut rows = std::mem::take(&mut scratch.rows);
    rows.clear();
    let mut sum_w2 = 0.0;
    for k in 0..n {
        sum_w2 += Taper::Hann.weight(k, n).powi(2);
    }
    for m in 0..echo.antennas {
        rows.extend(echo.antenna(m).iter().enumerate().map(|(k, y)| y * Taper::Hann.weight(k, n)));
    }
    grid_spectrum(&rows, n, search, scratch);
    scratch.rows = rows;
    let noise = noise / n as f64 * sum_w2;
    let period = layout.unambiguous_delay_s();
    let window = config.max_delay_s.min(period);
    let lead = layout.main_lobe_s();
    let cells = (window * n as f64 * layout.step_hz()).max(1.0);
    let strongest = scratch.spectrum.iter().copied().fold(0.0, f64::max);
    let level = (detection_threshold(echo.antennas, cells, config.false_alarm) * noise)
        .max(strongest * 10f64.powf(-PROFILE_RANGE_DB / 10.0));
    let cell_s = period / search.len as f64;
    let (mut p0, mut p1, mut p2) = (0.0, 0.0, 0.0);
    for (g, &lambda) in scratch.spectrum.iter().enumerate() {
        let lag = (g as f64 * cell_s - first_path_s + lead).rem_euclid(period) - lead;
        if lag > window || lambda <= level {
            continue;
        }
        let p = lambda - noise;
        p0 += p;
        p1 += p * lag;
        p2 += p * lag * lag;
    }
    let spread = if p0 > 0.0 { (p2 / p0 - (p1 / p0).powi(2)).max(0.0).sqrt() } else { 0.0 };
    let multipath_variance_m2 = search.multipath.as_ref().map_or(0.0, |k| k.range_variance(ratio, spread));
    crate::report::EchoFeatures { first_path_ratio: ratio, delay_spread_s: spread, multipath_variance_m2 }
}

/// γ, the multiple of the noise mean a first-path candidate's spectrum must exceed: the
/// spectrum of noise alone at one delay is Gamma(M, mean) (a sum of M exponentials), and with
/// `cells` independent delay cells in the window, `cells · Q(M, γ) = false_alarm` (Q the upper
/// regularised gamma function, [`gamma_q`]), solved by bisection.
pub fn detection_threshold(antennas: usize, cells: f64, false_alarm: f64) -> f64 {
    let m = antennas.max(1) as f64;
    let target = false_alarm / cells.max(1.0);
    let (mut lo, mut hi) = (0.0, 4.0 * m + 800.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if gamma_q(m, mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// The noise floor a first-path candidate must clear (docs/first-path.md): the rectangular (or
/// tapered) spectrum at its delay above `level`. `own`: that spectrum is the one searched (in
/// the scratch); otherwise (MUSIC) it is the rectangular Λ kept in `scratch.detection`.
#[derive(Debug, Clone, Copy)]
struct Detection {
    own: bool,
    level: f64,
    lobe: Lobe,
}

/// MUSIC's or ESPRIT's first path. The subspace is taken on D interleaved sub-combs of n/D
/// subcarriers each ([`music::decimation`]): every sub-comb spans the whole carrier (the
/// resolution stays) and counts as M more snapshots, at 1/D³ of the eigendecomposition's cost,
/// but its pseudo-spectrum (and ESPRIT's delays) repeat every T = 1/(D sΔf). The window it is
/// searched in then ends just after the strongest peak of the full comb's spectrum Λ in the
/// causal window and is T less the channel's longest tap and two main lobes long: the first
/// path precedes the strongest by at most the tail, and no alias of a path falls in it as T is
/// at least twice the tail plus four lobes.
fn subspace_first_path(
    echo: &Echo,
    search: &DelaySearch,
    plan: &FirstPathPlan,
    (full, detect): (&Spectrum, &Detection),
    scratch: &mut ToaScratch,
) -> DelayEstimate {
    let (layout, config, causal) = (&search.layout, &search.config, search.causal);
    let n = echo.subcarriers;
    // the rectangular Λ, for the strongest peak and the noise test of MUSIC's candidates
    grid_spectrum(&echo.y, n, search, scratch);
    autocorrelation(n, search, scratch);
    scratch.detection.clone_from(&scratch.autocorrelation);
    let own = Detection { own: true, ..*detect };
    let (d, p) = plan.music;
    let width = n / d;
    let mut data = std::mem::take(&mut scratch.decimated);
    data.clear();
    for m in 0..echo.antennas {
        let y = echo.antenna(m);
        for o in 0..d {
            data.extend((0..width).map(|k| y[o + d * k]));
        }
    }
    let mut rows = std::mem::take(&mut scratch.rows);
    let subspace = music::signal_subspace(
        &data,
        echo.antennas * d,
        width,
        p,
        config.music_order,
        &mut scratch.music,
        &mut rows,
    );
    scratch.decimated = data;
    let estimate = match subspace {
        Some(_) => {
            let window = if d == 1 {
                causal
            } else {
                // the strongest peak of the full comb's Λ in the causal window
                let strongest = first_path(full, search, causal, f64::INFINITY, &own, scratch).delay_s;
                // one period less the channel's tail and two main lobes, ending
                // just after the strongest: it holds the first path (at most a tail earlier)
                // and no alias of any path (the period is at least twice the tail, four lobes)
                let period = 1.0 / (d as f64 * layout.step_hz());
                let lobe = layout.main_lobe_s();
                let end = strongest + lobe;
                ((end - (period - config.channel_tail_s - 2.0 * lobe)).max(0.0), end)
            };
            if config.kind == ToaEstimatorKind::Esprit {
                // the full comb's Λ is still in the scratch, for when ESPRIT has no root
                esprit_first_path(echo, search, (window, d, p), &rows, detect, scratch)
                    .unwrap_or_else(|| first_path(full, search, causal, config.threshold_db, &own, scratch))
            } else {
                grid_spectrum(&rows, p, search, scratch);
                autocorrelation(p, search, scratch);
                let spectrum = Spectrum::of(layout, p, d, Some(p as f64));
                first_path(&spectrum, search, window, config.threshold_db, detect, scratch)
            }
        }
        // the eigensolver did not converge (not seen on finite data): the rectangular first
        // path of the same echo (its Λ is still in the scratch)
        None => first_path(full, search, causal, config.threshold_db, &own, scratch),
    };
    scratch.rows = rows;
    estimate
}

/// ESPRIT's first path ([`esprit`]) from the signal eigenvectors `rows` of sub-bands of P on
/// sub-combs D apart: of the roots whose image modulo the sub-combs' period T falls in `window`
/// (from half a main lobe before its start: a first path at 0 estimated just before it), the
/// earliest whose power is within the threshold of the strongest's and whose rectangular Λ
/// clears the noise test ([`Detection`]), or else the strongest; at 0 or later. `None` when
/// no root falls in the window or the powers cannot be fitted: the caller falls back to the
/// rectangular first path.
fn esprit_first_path(
    echo: &Echo,
    search: &DelaySearch,
    (window, d, p): ((f64, f64), usize, usize),
    rows: &[Complex64],
    detect: &Detection,
    scratch: &ToaScratch,
) -> Option<DelayEstimate> {
    let layout = &search.layout;
    let step = layout.step_hz() * d as f64;
    let from = window.0 - 0.5 * layout.main_lobe_s();
    let mut inside: Vec<f64> = esprit::delays(rows, p, step)?
        .into_iter()
        .map(|tau| from + (tau - from).rem_euclid(1.0 / step))
        .filter(|&tau| tau <= window.1)
        .collect();
    inside.sort_by(f64::total_cmp);
    let inside = esprit::merge_close(&inside, 1.0 / (echo.subcarriers as f64 * layout.step_hz()));
    let powers = esprit::powers(&echo.y, echo.antennas, echo.subcarriers, layout.step_hz(), &inside)?;
    let (strongest, top) = powers
        .iter()
        .copied()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .filter(|&(_, top)| top > 0.0)?;
    let threshold = top * 10f64.powf(-search.config.threshold_db / 10.0);
    let estimate = |i: usize| DelayEstimate { delay_s: inside[i].max(0.0), spectrum: powers[i] };
    let detected = |tau: f64| spectrum_at(&scratch.detection, detect.lobe.w, tau).0 >= detect.level;
    Some(
        (0..strongest)
            .find(|&i| powers[i] >= threshold && detected(inside[i].max(0.0)))
            .map_or_else(|| estimate(strongest), estimate),
    )
}

/// A delay spectrum on the grid of a [`DelaySearch`]: over `width` subcarriers `decimation`
/// pilot subcarriers apart (its period 1/(decimation·sΔf)); `music = Some(P)` when it is MUSIC's
/// S(τ), whose heights are 1/(P − S).
#[derive(Debug, Clone, Copy)]
struct Spectrum {
    period_s: f64,
    lobe: Lobe,
    music: Option<f64>,
}

impl Spectrum {
    fn of(layout: &PilotLayout, width: usize, decimation: usize, music: Option<f64>) -> Self {
        let step = layout.step_hz() * decimation as f64;
        let main_lobe_s = 2.0 / (width as f64 * step);
        Spectrum {
            period_s: 1.0 / step,
            lobe: Lobe { w: TAU * step, tol: REFINE_TOLERANCE * main_lobe_s },
            music,
        }
    }
}

/// The first path of the spectrum in `scratch` (grid and autocorrelation computed): the
/// earliest local maximum in `window` (s, shorter than the spectrum's period, from 0 or later)
/// whose refined height is within `threshold_db` of the strongest refined one there (∞: the
/// strongest); a peak refining to a negative delay is passed over, and the strongest is clamped at 0.
fn first_path(
    spectrum: &Spectrum,
    search: &DelaySearch,
    window: (f64, f64),
    threshold_db: f64,
    detect: &Detection,
    scratch: &ToaScratch,
) -> DelayEstimate {
    let len = search.len;
    let h = spectrum.period_s / len as f64;
    let (p, r) = (&scratch.spectrum, &scratch.autocorrelation[..]);
    // bins are counted from delay 0 without wrapping (the spectrum is periodic: bin q is
    // p[q mod len]); the window holds less than one period
    let wrap = len - 1;
    let at = |q: usize| p[q & wrap];
    let is_peak = |q: usize| at(q) > at((q + wrap) & wrap) && at(q) >= at(q + 1);
    let first = (window.0 / h).floor().max(0.0) as usize;
    let last = ((window.1 / h).ceil() as usize).clamp(first, first + len - 1);
    let height = |e: &DelayEstimate| match spectrum.music {
        // 1/(P − S), with S ≤ P up to rounding
        Some(width) => 1.0 / (width - e.spectrum).max(width * 1e-15),
        None => e.spectrum,
    };
    let mut candidates: Vec<(f64, usize)> = Vec::with_capacity(PEAK_CANDIDATES + 1);
    for q in (first..=last).filter(|&q| is_peak(q)) {
        if candidates.len() < PEAK_CANDIDATES || at(q) > candidates[candidates.len() - 1].0 {
            let place = candidates.partition_point(|c| c.0 >= at(q));
            candidates.insert(place, (at(q), q));
            candidates.truncate(PEAK_CANDIDATES);
        }
    }
    if candidates.is_empty() {
        // no local maximum in the window (a flat spectrum, or one rising past its end): its
        // largest grid value
        let q = (first..=last).max_by(|&a, &b| at(a).total_cmp(&at(b))).unwrap_or(first);
        candidates.push((at(q), q));
    }
    let causal = |mut e: DelayEstimate| {
        e.delay_s = e.delay_s.max(0.0);
        e
    };
    let floor = candidates[0].0 * CANDIDATE_WINDOW;
    let mut best = DelayEstimate { delay_s: 0.0, spectrum: f64::NEG_INFINITY };
    let mut best_bin = first;
    for &(_, q) in candidates.iter().filter(|c| c.0 >= floor) {
        let refined = refine(r, spectrum.lobe, q as f64 * h, h);
        if refined.spectrum > best.spectrum {
            best = refined;
            best_bin = q;
        }
    }
    if threshold_db.is_infinite() {
        return causal(best);
    }
    let threshold = height(&best) * 10f64.powf(-threshold_db / 10.0);
    // the grid can sit below a peak of the spectrum by its scalloping (< 1 dB at 2 points per
    // subcarrier): screen with that margin on the spectrum, decide on the refined height
    let screen = match spectrum.music {
        Some(width) => (width - 1.0 / threshold) * 10f64.powf(-0.1),
        None => threshold * 10f64.powf(-0.1),
    };
    // a candidate must also stand above the noise: a noise peak within D dB of a weak
    // strongest path would otherwise be a range of a few metres from a far AP
    let detected = |e: &DelayEstimate| {
        if detect.own {
            e.spectrum >= detect.level
        } else {
            spectrum_at(&scratch.detection, detect.lobe.w, e.delay_s).0 >= detect.level
        }
    };
    let screen = if detect.own { screen.max(detect.level * 10f64.powf(-0.1)) } else { screen };
    for q in first..best_bin {
        if at(q) >= screen && is_peak(q) {
            let refined = refine(r, spectrum.lobe, q as f64 * h, h);
            // a peak that refines to before the transmission is not a path (the sidelobe or a
            // noise peak of an early one): the search goes on
            if height(&refined) >= threshold && refined.delay_s >= 0.0 && detected(&refined) {
                return refined;
            }
        }
    }
    causal(best)
}

/// The peak estimator: the maximum of Λ over the causal window (the ML delay under flat fading
/// where it lies in the window, and no echo arrives outside it): the strongest refined local
/// maximum there, at 0 or later; never a delay "before" 0 wrapped to the end of the period.
fn peak_delay(echo: &Echo, search: &DelaySearch, scratch: &mut ToaScratch) -> DelayEstimate {
    let full = Spectrum::of(&search.layout, echo.subcarriers, 1, None);
    grid_spectrum(&echo.y, echo.subcarriers, search, scratch);
    autocorrelation(echo.subcarriers, search, scratch);
    // no noise test: with the threshold at ∞ no candidate before the strongest is weighed
    let detect = Detection { own: true, level: 0.0, lobe: full.lobe };
    first_path(&full, search, search.causal, f64::INFINITY, &detect, scratch)
}

/// Λ on the grid τ_q = q/(len·sΔf): the inverse FFT of each row (an antenna's Y, of `width`
/// subcarriers) zero-padded, squared and summed over the rows, into `scratch.spectrum`.
fn grid_spectrum(rows: &[Complex64], width: usize, search: &DelaySearch, scratch: &mut ToaScratch) {
    let len = search.len;
    scratch.spectrum.clear();
    scratch.spectrum.resize(len, 0.0);
    let need = search.inverse.get_inplace_scratch_len().max(search.forward.get_inplace_scratch_len());
    scratch.fft.resize(need, Complex64::new(0.0, 0.0));
    for row in rows.chunks_exact(width.max(1)) {
        scratch.buffer.clear();
        scratch.buffer.extend_from_slice(row);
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

/// The high-SNR variance of the windowed delay estimate of one path relative to the bound, on
/// a uniform layout of `n` subcarriers (docs/multipath.md): maximising `|Σ_k w_k Y_k e^{jωkτ}|²`
/// gives `Var τ̂ = σ² Σ w_k² u_k² / (2|a|² ω² (Σ w_k u_k²)²)`, u_k = k − (n − 1)/2, against the
/// bound's `σ² / (2|a|² ω² Σ u_k²)`: the ratio `Σw²u² · Σu² / (Σwu²)²` (1 for w = 1).
pub fn taper_variance_ratio(taper: Taper, n: usize) -> f64 {
    let centre = (n as f64 - 1.0) / 2.0;
    let (mut w2u2, mut u2, mut wu2) = (0.0, 0.0, 0.0);
    for k in 0..n {
        let (w, u) = (taper.weight(k, n), k as f64 - centre);
        w2u2 += w * w * u * u;
        u2 += u * u;
        wu2 += w * u * u;
    }
    w2u2 * u2 / (wu2 * wu2)
}
