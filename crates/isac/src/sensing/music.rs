//! The MUSIC signal subspace of one echo (docs/multipath.md).
//!
//! On a uniform layout the noise-free response is a sum of complex exponentials in the
//! subcarrier index k, `Y_{m,k} = Σ_i g_{m,i} e^{−j2π k sΔf τ_i}`. Spatial smoothing takes the
//! n − P + 1 sub-bands of P consecutive pilot subcarriers of every antenna as snapshots,
//! `y_{m,s} = (Y_{m,s}, …, Y_{m,s+P−1})`, so that paths whose gains are fully correlated
//! (one antenna, one occasion) still span a subspace of their own:
//!
//! - the forward covariance `R_f = Σ_{m,s} y_{m,s} y_{m,s}ᴴ`, computed in O(M·P²) by its
//!   diagonals (`R_f[i+1][j+1] = R_f[i][j] − Σ_m Y_{m,i} Y*_{m,j} + Σ_m Y_{m,i+K} Y*_{m,j+K}`,
//!   K = n − P + 1), and its forward-backward average `R = (R_f + J R_f* J) / (2MK)`;
//! - R is centro-Hermitian, so the unitary `Q` of Lee and Huarng–Yeh (`[[I, jI], [J, −jJ]]/√2`,
//!   with a middle row and column √2 for odd P) makes `C = Qᴴ R Q` real and symmetric with R's
//!   eigenvalues: the eigendecomposition is a real one (faer's self-adjoint solver), about three
//!   times faster than the complex one, and the signal eigenvectors of R are `Q v`;
//! - the model order by MDL or AIC on the eigenvalues, with M·K independent snapshots
//!   (forward-backward averaging does not double them), or given.
//!
//! The signal subspace E_s (its q eigenvectors of the largest eigenvalues) gives the
//! pseudo-spectrum `1/(P − ‖E_sᴴ a(τ)‖²)`, `a(τ)_p = e^{−j2π p sΔf τ}` ([`super::toa`]).

use crate::params::MusicOrder;
pub use crate::params::sensing::{
    MUSIC_SUBCOMB, music_decimation as decimation, music_snapshots as snapshots, music_subband as subband,
};
use faer::{Mat, Side};
use rustfft::num_complex::Complex64;
use std::f64::consts::FRAC_1_SQRT_2;

/// Buffers of the subspace estimate, reused from one echo to the next.
#[derive(Debug, Clone, Default)]
pub struct MusicScratch {
    /// R_f, row-major P×P (upper triangle).
    forward: Vec<Complex64>,
    /// The eigenvalues of the last estimate, ascending.
    pub eigenvalues: Vec<f64>,
}

/// The model order of the eigenvalues `ascending` by `rule` (at least 1, at most P − 1) with
/// `snapshots` independent snapshots. MDL(k) = −N(P−k) ln(g_k/a_k) + ½ k(2P−k) ln N and
/// AIC(k) = −2N(P−k) ln(g_k/a_k) + 2k(2P−k), with g_k and a_k the geometric and arithmetic
/// means of the P − k smallest eigenvalues (Wax & Kailath).
pub fn model_order(ascending: &[f64], rule: MusicOrder, snapshots: usize) -> usize {
    let p = ascending.len();
    if p < 2 {
        return p;
    }
    let cap = p - 1;
    let (penalty, scale) = match rule {
        MusicOrder::Paths(q) => return (q as usize).clamp(1, cap),
        MusicOrder::Mdl => (0.5 * (snapshots as f64).ln(), 1.0),
        MusicOrder::Aic => (2.0, 2.0),
    };
    let n = snapshots as f64;
    let top = ascending[p - 1].max(f64::MIN_POSITIVE);
    // floored: a rank-deficient covariance has (numerically) zero or negative eigenvalues
    let floor = top * 1e-15;
    let (mut best, mut best_k) = (f64::INFINITY, 1);
    // the tail of the P − k smallest: accumulate from the smallest up
    let mut log_sum = 0.0;
    let mut sum = 0.0;
    let mut tails = vec![(0.0, 0.0); p + 1];
    for (count, &l) in ascending.iter().enumerate() {
        let l = l.max(floor);
        log_sum += l.ln();
        sum += l;
        tails[count + 1] = (log_sum, sum);
    }
    for k in 0..=cap {
        let rest = (p - k) as f64;
        let (ls, s) = tails[p - k];
        let log_ratio = ls / rest - (s / rest).ln();
        let value = -scale * n * rest * log_ratio + penalty * (k * (2 * p - k)) as f64;
        if value < best {
            best = value;
            best_k = k;
        }
    }
    best_k.clamp(1, cap)
}

/// The q signal eigenvectors of the smoothed covariance of `data` (`rows` rows of `width`
/// subcarriers: the antennas, or the antennas' sub-combs) with sub-bands of `p` subcarriers,
/// written row by row (each of length P) into `out`; returns q, or `None` when the
/// eigensolver does not converge.
pub fn signal_subspace(
    data: &[Complex64],
    rows: usize,
    width: usize,
    p: usize,
    order: MusicOrder,
    scratch: &mut MusicScratch,
    out: &mut Vec<Complex64>,
) -> Option<usize> {
    let n = width;
    let k = (n + 1).saturating_sub(p);
    out.clear();
    if p < 2 || k == 0 || rows == 0 || data.len() < rows * width {
        return None;
    }
    let row = |m: usize| &data[m * width..(m + 1) * width];
    // R_f by diagonals: the first row directly, then down each diagonal
    let f = &mut scratch.forward;
    f.clear();
    f.resize(p * p, Complex64::new(0.0, 0.0));
    for m in 0..rows {
        let y = row(m);
        for d in 0..p {
            let mut acc = Complex64::new(0.0, 0.0);
            for s in 0..k {
                acc += y[s] * y[s + d].conj();
            }
            f[d] += acc;
        }
    }
    for d in 0..p {
        for i in 0..p - d - 1 {
            let j = i + d;
            let mut next = f[i * p + j];
            for m in 0..rows {
                let y = row(m);
                next += y[i + k] * y[j + k].conj() - y[i] * y[j].conj();
            }
            f[(i + 1) * p + j + 1] = next;
        }
    }
    let forward = |i: usize, j: usize| if j >= i { f[i * p + j] } else { f[j * p + i].conj() };
    let scale = 1.0 / (2.0 * rows as f64 * k as f64);
    // R = (R_f + J R_f* J)/(2MK)
    let r = |i: usize, j: usize| (forward(i, j) + forward(p - 1 - i, p - 1 - j).conj()) * scale;
    // the columns of Q: (row, coefficient), at most two each
    let h = p / 2;
    let odd = p % 2 == 1;
    let column = |a: usize| -> [(usize, Complex64); 2] {
        let c = Complex64::new(FRAC_1_SQRT_2, 0.0);
        let jc = Complex64::new(0.0, FRAC_1_SQRT_2);
        if a < h {
            [(a, c), (p - 1 - a, c)]
        } else if odd && a == h {
            // the middle column of odd P: one entry (the second is a zero placeholder)
            [(h, Complex64::new(1.0, 0.0)), (h, Complex64::new(0.0, 0.0))]
        } else {
            let t = a - h - usize::from(odd);
            [(t, jc), (p - 1 - t, -jc)]
        }
    };
    let columns: Vec<[(usize, Complex64); 2]> = (0..p).map(column).collect();
    let c = Mat::<f64>::from_fn(p, p, |a, b| {
        let mut acc = Complex64::new(0.0, 0.0);
        for &(i, qa) in &columns[a] {
            for &(j, qb) in &columns[b] {
                acc += qa.conj() * r(i, j) * qb;
            }
        }
        acc.re
    });
    let eigen = c.self_adjoint_eigen(Side::Lower).ok()?;
    let values = eigen.S().column_vector();
    scratch.eigenvalues.clear();
    scratch.eigenvalues.extend((0..p).map(|i| values[i]));
    if !scratch.eigenvalues.iter().all(|l| l.is_finite()) {
        return None;
    }
    let q = model_order(&scratch.eigenvalues, order, snapshots(rows, n, p));
    let u = eigen.U();
    for e in (p - q..p).rev() {
        let v = u.col(e);
        let start = out.len();
        out.resize(start + p, Complex64::new(0.0, 0.0));
        let vector = &mut out[start..];
        for (b, qs) in columns.iter().enumerate() {
            for &(i, coefficient) in qs {
                vector[i] += coefficient * v[b];
            }
        }
    }
    Some(q)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_model_order_finds_the_signal_eigenvalues() {
        // three strong eigenvalues over a flat noise floor with a little spread
        let mut values: Vec<f64> = (0..40).map(|i| 1.0 + 0.01 * (i as f64).sin()).collect();
        values.extend([50.0, 200.0, 1000.0]);
        values.sort_by(f64::total_cmp);
        assert_eq!(model_order(&values, MusicOrder::Mdl, 60), 3);
        assert_eq!(model_order(&values, MusicOrder::Aic, 60), 3);
        assert_eq!(model_order(&values, MusicOrder::Paths(5), 60), 5);
        // a fixed order beyond P − 1 is capped, and the order is never 0
        assert_eq!(model_order(&values, MusicOrder::Paths(100), 60), 42);
        let flat = vec![1.0; 10];
        assert_eq!(model_order(&flat, MusicOrder::Mdl, 60), 1);
    }

    #[test]
    fn the_default_subband_is_two_thirds_of_the_comb() {
        assert_eq!(subband(None, 168), 112);
        assert_eq!(subband(None, 12), 8);
        assert_eq!(subband(Some(200), 168), 168);
        assert_eq!(snapshots(2, 168, 112), 114);
    }

    #[test]
    fn the_decimation_keeps_the_channel_within_a_period() {
        // 168 subcarriers: two sub-combs of 84
        assert_eq!(decimation(None, 168, 105e3, 300e-9), 2);
        // 1176 subcarriers 240 kHz apart (400 MHz): 14 of 84 each, when the tail allows it
        assert_eq!(decimation(None, 1176, 240e3, 30e-9), 14);
        // a tail of 966 ns: the period 1/(D·240 kHz) must be at least twice it (and four
        // lobes), so D = 2
        let d = decimation(None, 1176, 240e3, 966e-9);
        assert_eq!(d, 2);
        assert!(1.0 / (d as f64 * 240e3) > 2.0 * 966e-9 && 1.0 / ((d + 1) as f64 * 240e3) < 2.0 * 966e-9);
        // a short comb is not cut below 24 subcarriers
        assert_eq!(decimation(None, 48, 1e6, 0.0), 1);
        assert_eq!(decimation(Some(3), 1176, 240e3, 966e-9), 3);
    }
}
