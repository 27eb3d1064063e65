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
    /// R_f, row-major P×P.
    forward: Vec<Complex64>,
    /// The first ⌈P/2⌉ rows of R, row-major.
    smoothed: Vec<Complex64>,
    /// The upper triangle of C, row-major P×P.
    real: Vec<f64>,
    /// The Lanczos vectors, P × (steps + 1) (each column written before it is read).
    lanczos: Option<Mat<f64>>,
    /// The eigenvalues of the last estimate, ascending: every one, or the largest when the
    /// partial eigensolver computed them.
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
    let criterion = match Criterion::of(rule, snapshots) {
        Ok(c) => c,
        Err(q) => return q.clamp(1, cap),
    };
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
        let (ls, s) = tails[p - k];
        let value = criterion.value(p, k, ls, s);
        if value < best {
            best = value;
            best_k = k;
        }
    }
    best_k.clamp(1, cap)
}

/// MDL's or AIC's weights ([`model_order`]): the penalty per free parameter and the scale of
/// the log-likelihood term, with N snapshots.
struct Criterion {
    penalty: f64,
    scale: f64,
    snapshots: f64,
}

impl Criterion {
    /// The criterion of `rule`, or `Err(q)` for a fixed order q.
    fn of(rule: MusicOrder, snapshots: usize) -> Result<Self, usize> {
        let (penalty, scale) = match rule {
            MusicOrder::Paths(q) => return Err(q as usize),
            MusicOrder::Mdl => (0.5 * (snapshots as f64).ln(), 1.0),
            MusicOrder::Aic => (2.0, 2.0),
        };
        Ok(Criterion { penalty, scale, snapshots: snapshots as f64 })
    }

    /// Its value at order k of a P × P covariance whose P − k smallest eigenvalues have the
    /// log-sum `log_sum` and the sum `sum`.
    fn value(&self, p: usize, k: usize, log_sum: f64, sum: f64) -> f64 {
        let rest = (p - k) as f64;
        let log_ratio = log_sum / rest - (sum / rest).ln();
        -self.scale * self.snapshots * rest * log_ratio + self.penalty * (k * (2 * p - k)) as f64
    }
}

/// Column `a` of the unitary Q of Lee and Huarng–Yeh for sub-bands of `p`: (row, coefficient),
/// at most two entries (the middle column of odd P has one; the second is a zero placeholder).
fn q_column(p: usize, a: usize) -> [(usize, Complex64); 2] {
    let h = p / 2;
    let odd = p % 2 == 1;
    let c = Complex64::new(FRAC_1_SQRT_2, 0.0);
    let jc = Complex64::new(0.0, FRAC_1_SQRT_2);
    if a < h {
        [(a, c), (p - 1 - a, c)]
    } else if odd && a == h {
        [(h, Complex64::new(1.0, 0.0)), (h, Complex64::new(0.0, 0.0))]
    } else {
        let t = a - h - usize::from(odd);
        [(t, jc), (p - 1 - t, -jc)]
    }
}

/// The smoothed covariance of one echo in real form: `C = Qᴴ R Q` (P × P, real symmetric, with
/// R's eigenvalues) and the columns of Q, whose product with an eigenvector v of C is R's.
pub struct RealCovariance {
    /// C.
    pub c: Mat<f64>,
    /// The columns of Q: (row, coefficient), at most two entries each.
    columns: Vec<[(usize, Complex64); 2]>,
}

impl RealCovariance {
    /// The forward-backward smoothed covariance of `data` (`rows` rows of `width` subcarriers:
    /// the antennas, or the antennas' sub-combs) with sub-bands of `p` subcarriers (module docs);
    /// `None` when `data` is too short for one sub-band.
    pub fn of(
        data: &[Complex64],
        rows: usize,
        width: usize,
        p: usize,
        scratch: &mut MusicScratch,
    ) -> Option<Self> {
        let n = width;
        let k = (n + 1).saturating_sub(p);
        if p < 2 || k == 0 || rows == 0 || data.len() < rows * width {
            return None;
        }
        let row = |m: usize| &data[m * width..(m + 1) * width];
        // R_f from its first row (directly) by R_f[i+1][j+1] = R_f[i][j] + y_{i+K} y*_{j+K} − y_i y*_j
        // (every entry of the upper triangle but the first row's is assigned below)
        let f = &mut scratch.forward;
        f.resize(p * p, Complex64::new(0.0, 0.0));
        f[..p].fill(Complex64::new(0.0, 0.0));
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
        // row by row (each entry from the one above-left, which an earlier row holds): the
        // same sums as down the diagonals, but two contiguous rows at a time (a P = 784
        // R_f of 9.8 MB walked along its diagonals missed the cache at every entry)
        for i in 0..p - 1 {
            let (upper, lower) = f.split_at_mut((i + 1) * p);
            let above = &upper[i * p..];
            let below = &mut lower[..p];
            for j in i..p - 1 {
                let mut next = above[j];
                for m in 0..rows {
                    let y = row(m);
                    next += y[i + k] * y[j + k].conj() - y[i] * y[j].conj();
                }
                below[j + 1] = next;
            }
        }
        // R_f's lower triangle is the conjugate of its upper, which alone is assigned
        let fv = |i: usize, j: usize| if i <= j { f[i * p + j] } else { f[j * p + i].conj() };
        let scale = 1.0 / (2.0 * rows as f64 * k as f64);
        // the first half of R = (R_f + J R_f* J)/(2MK) (Hermitian and centro-Hermitian: these
        // rows hold every entry C needs), row by row: R[a][j] = (R_f[a][j] + R_f*[a'][j'])/(2MK)
        let half = &mut scratch.smoothed;
        half.resize(p.div_ceil(2) * p, Complex64::new(0.0, 0.0));
        for a in 0..p.div_ceil(2) {
            for (j, x) in half[a * p..(a + 1) * p].iter_mut().enumerate() {
                *x = (fv(a, j) + fv(p - 1 - a, p - 1 - j).conj()) * scale;
            }
        }
        let r = |i: usize, j: usize| half[i * p + j];
        let h = p / 2;
        let odd = p % 2 == 1;
        let columns: Vec<[(usize, Complex64); 2]> = (0..p).map(|a| q_column(p, a)).collect();
        // C = Re(Qᴴ R Q) by R's symmetries: for the columns (a, a')/√2 (a < h), (t, t')j/√2 −
        // … (the last h) and the middle one e_h (odd P), with a' = P − 1 − a:
        // C[a][b] = Re R[a][b] + Re R[a][b'], C[a][t] = Im R[a][t'] − Im R[a][t],
        // C[s][t] = Re R[s][t] − Re R[s][t'], C[a][h] = √2 Re R[a][h], C[h][t] = √2 Im R[t][h],
        // C[h][h] = Re R[h][h]; computed row by row into a symmetric row-major buffer
        let flip = |i: usize| p - 1 - i;
        let second = h + usize::from(odd);
        // (every entry of the upper triangle is assigned below)
        let cc = &mut scratch.real;
        cc.resize(p * p, 0.0);
        for a in 0..h {
            for b in a..h {
                cc[a * p + b] = r(a, b).re + r(a, flip(b)).re;
            }
            for t in 0..h {
                cc[a * p + second + t] = r(a, flip(t)).im - r(a, t).im;
            }
        }
        for s in 0..h {
            for t in s..h {
                cc[(second + s) * p + second + t] = r(s, t).re - r(s, flip(t)).re;
            }
        }
        if odd {
            let root2 = std::f64::consts::SQRT_2;
            for a in 0..h {
                cc[a * p + h] = root2 * r(a, h).re;
                cc[h * p + second + a] = root2 * r(a, h).im;
            }
            cc[h * p + h] = r(h, h).re;
        }
        // C column-major from the upper triangle (column j's lower part is row j's upper)
        let c = Mat::<f64>::from_fn(p, p, |i, j| if i >= j { cc[j * p + i] } else { cc[i * p + j] });
        Some(RealCovariance { c, columns })
    }

    /// P.
    pub fn dim(&self) -> usize {
        self.c.nrows()
    }

    /// Appends R's eigenvector Q v of C's eigenvector `v` (length P) to `out`.
    fn push_vector(&self, v: faer::ColRef<'_, f64>, out: &mut Vec<Complex64>) {
        let p = self.dim();
        let start = out.len();
        out.resize(start + p, Complex64::new(0.0, 0.0));
        let vector = &mut out[start..];
        for (b, qs) in self.columns.iter().enumerate() {
            for &(i, coefficient) in qs {
                vector[i] += coefficient * v[b];
            }
        }
    }
}

/// Lanczos steps at most before the full decomposition decides.
pub const LANCZOS_STEPS: usize = 96;

/// The Ritz values are examined every this many Lanczos steps.
const LANCZOS_CHECK: usize = 4;

/// A Ritz pair has converged when its residual ‖C v − θ v‖ is below this fraction of the
/// largest eigenvalue.
const LANCZOS_TOLERANCE: f64 = 1e-12;

/// The orders beyond the model order by MDL or AIC whose criterion is evaluated before it is
/// taken (the criterion rises past the signal eigenvalues; the full decomposition weighs every
/// order).
const ORDER_MARGIN: usize = 4;

/// The sub-band from which the few signal eigenvectors come from the Lanczos iteration rather
/// than the full decomposition: measured, the full one is faster below it
/// (`cargo bench -p isac -- subspace`).
pub const PARTIAL_FROM: usize = 96;

/// The q signal eigenvectors of the smoothed covariance of `data` (`rows` rows of `width`
/// subcarriers: the antennas, or the antennas' sub-combs) with sub-bands of `p` subcarriers,
/// written row by row (each of length P) into `out`; returns q, or `None` when the
/// eigensolver does not converge.
///
/// From [`PARTIAL_FROM`] subcarriers on, the largest eigenpairs come from a Lanczos iteration
/// with full reorthogonalization, and the model order from them with the trace and the
/// log-determinant (a Cholesky factor): the P − k smallest eigenvalues that MDL and AIC weigh
/// have the trace less the k largest for their sum and the log-determinant less theirs for
/// their log-sum; the same order as from every eigenvalue, in O(P²·m) for m ≪ P steps rather
/// than O(P³). When the order is not settled within [`LANCZOS_STEPS`], or the covariance is
/// singular, the full decomposition decides.
pub fn signal_subspace(
    data: &[Complex64],
    rows: usize,
    width: usize,
    p: usize,
    order: MusicOrder,
    scratch: &mut MusicScratch,
    out: &mut Vec<Complex64>,
) -> Option<usize> {
    subspace((data, rows, width), p, order, PARTIAL_FROM, scratch, out)
}

/// [`signal_subspace`] by the full eigendecomposition whatever P: the reference the partial
/// one is tested and measured against (`cargo bench -p isac -- subspace`).
pub fn signal_subspace_full(
    data: &[Complex64],
    rows: usize,
    width: usize,
    p: usize,
    order: MusicOrder,
    scratch: &mut MusicScratch,
    out: &mut Vec<Complex64>,
) -> Option<usize> {
    subspace((data, rows, width), p, order, usize::MAX, scratch, out)
}

/// [`signal_subspace`] with the Lanczos iteration from sub-bands of `partial_from` on.
fn subspace(
    (data, rows, width): (&[Complex64], usize, usize),
    p: usize,
    order: MusicOrder,
    partial_from: usize,
    scratch: &mut MusicScratch,
    out: &mut Vec<Complex64>,
) -> Option<usize> {
    out.clear();
    let cov = RealCovariance::of(data, rows, width, p, scratch)?;
    let snapshots = snapshots(rows, width, p);
    if p >= partial_from
        && let Some(q) = lanczos_subspace(&cov, order, snapshots, scratch, out)
    {
        return Some(q);
    }
    out.clear();
    full_subspace(&cov, order, snapshots, scratch, out)
}

/// [`signal_subspace`] by the Lanczos iteration (its docs); `None` when the full
/// decomposition must decide.
fn lanczos_subspace(
    cov: &RealCovariance,
    order: MusicOrder,
    snapshots: usize,
    scratch: &mut MusicScratch,
    out: &mut Vec<Complex64>,
) -> Option<usize> {
    use faer::Col;
    let p = cov.dim();
    let c = cov.c.as_ref();
    let steps = LANCZOS_STEPS.min(p);
    let trace: f64 = (0..p).map(|i| c[(i, i)]).sum();
    let log_det = match order {
        MusicOrder::Paths(_) => 0.0,
        _ => {
            let l = c.llt(Side::Lower).ok()?;
            let l = l.L();
            2.0 * (0..p).map(|i| l[(i, i)].ln()).sum::<f64>()
        }
    };
    // the Lanczos vectors as columns; a deterministic start with a component along every
    // eigenvector (the same bits for the same echo)
    let v = match &mut scratch.lanczos {
        Some(v) if v.nrows() == p && v.ncols() == steps + 1 => v,
        slot => slot.insert(Mat::<f64>::zeros(p, steps + 1)),
    };
    let start = Col::<f64>::from_fn(p, |i| 1.0 + 0.5 * (0.7 * i as f64 + 0.3).sin());
    let norm = start.norm_l2();
    for i in 0..p {
        v[(i, 0)] = start[i] / norm;
    }
    let (mut alpha, mut beta) = (Vec::with_capacity(steps), Vec::with_capacity(steps));
    let mut w = Col::<f64>::zeros(p);
    let mut h = Col::<f64>::zeros(steps + 1);
    for j in 0..steps {
        alpha.push(lanczos_step(c, v.get(.., ..j + 1), &mut w, &mut h));
        let b = w.norm_l2();
        beta.push(b);
        // (a NaN norm counts as exhausted)
        let exhausted = b.is_nan() || b <= f64::EPSILON * trace.abs();
        if !exhausted {
            for i in 0..p {
                v[(i, j + 1)] = w[i] / b;
            }
        }
        let m = j + 1;
        if !(m % LANCZOS_CHECK == 0 || m == steps || exhausted) {
            continue;
        }
        // the Ritz values of the tridiagonal T_m and the last components of its eigenvectors
        let (theta, last) = tridiagonal_eigen(&alpha, &beta[..m - 1])?;
        let largest = theta.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if !(largest.is_finite() && largest > 0.0) {
            return None;
        }
        let mut by_size: Vec<usize> = (0..m).collect();
        by_size.sort_by(|&x, &y| theta[y].total_cmp(&theta[x]));
        // the converged ones, from the largest down (residual |β_m s_{m,i}|)
        let residual = |i: usize| if exhausted { 0.0 } else { (b * last[i]).abs() };
        let converged = by_size.iter().take_while(|&&i| residual(i) <= LANCZOS_TOLERANCE * largest).count();
        let top: Vec<f64> = by_size[..converged].iter().map(|&i| theta[i]).collect();
        let q = match order {
            MusicOrder::Paths(q) => Some((q as usize).clamp(1, p - 1)).filter(|&q| q <= converged),
            _ => order_from_top(&top, trace, log_det, p, order, snapshots)
                .filter(|&q| q + ORDER_MARGIN <= converged || exhausted && q < converged),
        };
        let Some(q) = q else {
            if exhausted {
                return None;
            }
            continue;
        };
        scratch.eigenvalues.clear();
        scratch.eigenvalues.extend(top.iter().rev());
        push_ritz_vectors(cov, v.get(.., ..m), (&alpha, &beta[..m - 1]), &top[..q], out)?;
        return Some(q);
    }
    None
}

/// One Lanczos step: `w = C v_j` orthogonalized twice against every vector of `basis`
/// (v_0 … v_j, classical Gram-Schmidt: full reorthogonalization); returns α_j = v_jᵀ C v_j.
/// `h` holds at least j + 1 entries of scratch.
fn lanczos_step(
    c: faer::MatRef<'_, f64>,
    basis: faer::MatRef<'_, f64>,
    w: &mut faer::Col<f64>,
    h: &mut faer::Col<f64>,
) -> f64 {
    use faer::linalg::matmul::matmul;
    use faer::{Accum, Par};
    let j = basis.ncols() - 1;
    matmul(w.as_mat_mut(), Accum::Replace, c, basis.col(j).as_mat(), 1.0, Par::Seq);
    let mut alpha = 0.0;
    for pass in 0..2 {
        matmul(h.get_mut(..j + 1).as_mat_mut(), Accum::Replace, basis.transpose(), w.as_mat(), 1.0, Par::Seq);
        if pass == 0 {
            alpha = h[j];
        }
        matmul(w.as_mat_mut(), Accum::Add, basis, h.get(..j + 1).as_mat(), -1.0, Par::Seq);
    }
    alpha
}

/// Appends to `out` R's eigenvectors of the Ritz values `wanted` (in that order) of the
/// Lanczos `basis` (V_m, P × m) with tridiagonal `alpha`, `beta`: `Q V_m s_i`, with s_i by
/// inverse iteration ([`tridiagonal_vectors`]); `None` when one does not converge.
fn push_ritz_vectors(
    cov: &RealCovariance,
    basis: faer::MatRef<'_, f64>,
    (alpha, beta): (&[f64], &[f64]),
    wanted: &[f64],
    out: &mut Vec<Complex64>,
) -> Option<()> {
    use faer::linalg::matmul::matmul;
    use faer::{Accum, Col, Par};
    let s = tridiagonal_vectors(alpha, beta, wanted)?;
    let mut ritz = Col::<f64>::zeros(cov.dim());
    for vector in &s {
        let z = faer::ColRef::from_slice(vector);
        matmul(ritz.as_mat_mut(), Accum::Replace, basis, z.as_mat(), 1.0, Par::Seq);
        cov.push_vector(ritz.as_ref(), out);
    }
    Some(())
}

/// Inverse-iteration steps per eigenvector of the tridiagonal matrix (each multiplies the
/// wanted component's share by the gap over the eigenvalue's error, ~10¹² and more).
const INVERSE_STEPS: usize = 3;

/// Eigenvalues closer than this fraction of the largest are a cluster, whose eigenvectors
/// are orthogonalized against each other (LAPACK's dstein does the same at 10⁻³).
const CLUSTER: f64 = 1e-3;

/// The unit eigenvectors of the symmetric tridiagonal matrix T (diagonal `diag`, off-diagonal
/// `off`) of its eigenvalues `values` (accurate ones, in the order wanted), by inverse
/// iteration: LU with partial pivoting of T − λI (a pivot that vanishes is replaced by a tiny
/// one: T − λI is meant to be nearly singular), [`INVERSE_STEPS`] solves from a fixed start,
/// each followed by Gram-Schmidt against the vectors of the same cluster. O(m) per vector,
/// where the QL iteration's vectors cost O(m³). `None` when a residual ‖T s − λ s‖ is not small.
fn tridiagonal_vectors(diag: &[f64], off: &[f64], values: &[f64]) -> Option<Vec<Vec<f64>>> {
    let n = diag.len();
    let scale = diag.iter().chain(off).fold(0.0f64, |a, x| a.max(x.abs()));
    // (the zero matrix: every vector is an eigenvector)
    let tiny = f64::EPSILON * if scale > 0.0 { scale } else { 1.0 };
    let mut vectors: Vec<Vec<f64>> = Vec::with_capacity(values.len());
    for &lambda in values {
        // T − λI = P L U: sub-diagonal multipliers, U's diagonal and two super-diagonals
        let (mut l, mut d, mut u1, mut u2) = (off.to_vec(), diag.to_vec(), off.to_vec(), vec![0.0; n]);
        d.iter_mut().for_each(|x| *x -= lambda);
        let mut swapped = vec![false; n];
        for i in 0..n.saturating_sub(1) {
            if d[i].abs() >= l[i].abs() {
                let f = if d[i] == 0.0 { 0.0 } else { l[i] / d[i] };
                l[i] = f;
                d[i + 1] -= f * u1[i];
            } else {
                let f = d[i] / l[i];
                d[i] = l[i];
                l[i] = f;
                let t = u1[i];
                u1[i] = d[i + 1];
                d[i + 1] = t - f * d[i + 1];
                if i + 2 < n {
                    u2[i] = u1[i + 1];
                    u1[i + 1] *= -f;
                }
                swapped[i] = true;
            }
        }
        d.iter_mut().filter(|x| x.abs() < tiny).for_each(|x| *x = tiny.copysign(*x));
        let mut x: Vec<f64> = (0..n).map(|i| 1.0 + 0.3 * (1.7 * i as f64 + 0.2).sin()).collect();
        for _ in 0..INVERSE_STEPS {
            for i in 0..n.saturating_sub(1) {
                if swapped[i] {
                    x.swap(i, i + 1);
                }
                x[i + 1] -= l[i] * x[i];
            }
            for i in (0..n).rev() {
                let mut v = x[i];
                if i + 1 < n {
                    v -= u1[i] * x[i + 1];
                }
                if i + 2 < n {
                    v -= u2[i] * x[i + 2];
                }
                x[i] = v / d[i];
            }
            for (other, _) in
                vectors.iter().zip(values).filter(|(_, mu)| (*mu - lambda).abs() <= CLUSTER * scale)
            {
                let dot: f64 = other.iter().zip(&x).map(|(a, b)| a * b).sum();
                x.iter_mut().zip(other).for_each(|(b, a)| *b -= dot * a);
            }
            let norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
            if !norm.is_finite() || norm <= 0.0 {
                return None;
            }
            x.iter_mut().for_each(|v| *v /= norm);
        }
        // ‖T x − λ x‖ against the matrix's scale
        let residual = (0..n)
            .map(|i| {
                let mut t = (diag[i] - lambda) * x[i];
                if i > 0 {
                    t += off[i - 1] * x[i - 1];
                }
                if i + 1 < n {
                    t += off[i] * x[i + 1];
                }
                t.abs()
            })
            .fold(0.0, f64::max);
        if residual.is_nan() || residual > 1e-9 * scale {
            return None;
        }
        vectors.push(x);
    }
    Some(vectors)
}

/// [`signal_subspace`] by the full eigendecomposition.
fn full_subspace(
    cov: &RealCovariance,
    order: MusicOrder,
    snapshots: usize,
    scratch: &mut MusicScratch,
    out: &mut Vec<Complex64>,
) -> Option<usize> {
    let p = cov.dim();
    let eigen = cov.c.self_adjoint_eigen(Side::Lower).ok()?;
    let values = eigen.S().column_vector();
    scratch.eigenvalues.clear();
    scratch.eigenvalues.extend((0..p).map(|i| values[i]));
    if !scratch.eigenvalues.iter().all(|l| l.is_finite()) {
        return None;
    }
    let q = model_order(&scratch.eigenvalues, order, snapshots);
    let u = eigen.U();
    for e in (p - q..p).rev() {
        cov.push_vector(u.col(e), out);
    }
    Some(q)
}

/// The eigenvalues of the symmetric tridiagonal matrix with diagonal `diag` and off-diagonal
/// `off` (one shorter), by the implicit QL iteration with Wilkinson shifts (tql2), and the
/// last components of its eigenvectors (what a Ritz pair's residual needs, in O(m²)). `None`
/// when an eigenvalue takes more than 60 iterations.
fn tridiagonal_eigen(diag: &[f64], off: &[f64]) -> Option<(Vec<f64>, Vec<f64>)> {
    let n = diag.len();
    let mut d = diag.to_vec();
    let mut e: Vec<f64> = off.iter().copied().chain(std::iter::once(0.0)).collect();
    // the last row of the eigenvector matrix, starting from the identity's
    let mut last = vec![0.0; n];
    if n > 0 {
        last[n - 1] = 1.0;
    }
    for l in 0..n {
        let mut iterations = 0;
        loop {
            // the first negligible off-diagonal element from l on
            let mut m = l;
            while m + 1 < n {
                let dd = d[m].abs() + d[m + 1].abs();
                if e[m].abs() <= f64::EPSILON * dd {
                    break;
                }
                m += 1;
            }
            if m == l {
                break;
            }
            iterations += 1;
            if iterations > 60 {
                return None;
            }
            let mut g = (d[l + 1] - d[l]) / (2.0 * e[l]);
            let mut r = g.hypot(1.0);
            g = d[m] - d[l] + e[l] / (g + r.copysign(g));
            let (mut s, mut c, mut p) = (1.0, 1.0, 0.0);
            let mut i = m;
            let mut underflow = false;
            while i > l {
                i -= 1;
                let f = s * e[i];
                let b = c * e[i];
                r = f.hypot(g);
                e[i + 1] = r;
                if r == 0.0 {
                    d[i + 1] -= p;
                    e[m] = 0.0;
                    underflow = true;
                    break;
                }
                s = f / r;
                c = g / r;
                g = d[i + 1] - p;
                r = (d[i] - g) * s + 2.0 * c * b;
                p = s * r;
                d[i + 1] = g + p;
                g = c * r - b;
                // the rotation of columns i and i + 1
                let turn = |x: &mut f64, y: &mut f64| {
                    let (a, b) = (*x, *y);
                    *y = s * a + c * b;
                    *x = c * a - s * b;
                };
                let (head, tail) = last.split_at_mut(i + 1);
                turn(&mut head[i], &mut tail[0]);
            }
            if underflow {
                continue;
            }
            d[l] -= p;
            e[l] = g;
            e[m] = 0.0;
        }
    }
    d.iter().all(|x| x.is_finite()).then_some((d, last))
}

/// The model order by `rule` (MDL or AIC, as [`model_order`]) from the largest eigenvalues
/// `top` (descending) of a P × P covariance with `trace` and log-determinant `log_det`, among
/// the orders 1..=`top.len()`; `None` when the tails are not positive (a singular covariance).
fn order_from_top(
    top: &[f64],
    trace: f64,
    log_det: f64,
    p: usize,
    rule: MusicOrder,
    snapshots: usize,
) -> Option<usize> {
    let criterion = match Criterion::of(rule, snapshots) {
        Ok(c) => c,
        Err(q) => return Some(q),
    };
    let r = top.len();
    // the P − r smallest: their sum and log-sum
    let (mut sum, mut log_sum) =
        (trace - top.iter().sum::<f64>(), log_det - top.iter().map(|l| l.ln()).sum::<f64>());
    if !(sum > 0.0 && log_sum.is_finite()) {
        return None;
    }
    let (mut best, mut best_k) = (f64::INFINITY, 1);
    for k in (0..=r).rev() {
        if k < r {
            // the tail of the P − k smallest takes the (k+1)-th largest in
            sum += top[k];
            log_sum += top[k].ln();
        }
        let value = criterion.value(p, k, log_sum, sum);
        if value <= best {
            best = value;
            best_k = k;
        }
    }
    Some(best_k.clamp(1, p - 1))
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

    /// The Lanczos iteration gives the order of every eigenvalue and the full
    /// decomposition's signal subspace: on echoes of the 336-subcarrier comb at 400 MHz under
    /// TDL-A (30 ns) at P = 224 and 112, M = 1 and 4, the MDL and AIC orders of all the
    /// eigenvalues (faer's eigenvalues alone: its decomposition with vectors can return the
    /// smallest of a covariance this ill-conditioned, ~10⁻²⁰ of 10⁻¹⁴, as negative, which the
    /// floor of [`model_order`] then turns into another order), and projectors onto the
    /// subspaces within 10⁻⁸.
    #[test]
    fn the_partial_eigensolver_is_the_full_decomposition() {
        use crate::params::{FadingKind, PilotKind, Ranging, ToaEstimatorKind};
        use crate::scenario::Scenario;
        use crate::sensing::{EchoScratch, Sensor};
        use rand::SeedableRng;
        let mut compared = 0;
        for antennas in [1u32, 4] {
            let mut s = Scenario::default();
            s.radio.numerology = Some(3);
            s.frame.n_rb = 264;
            s.radio.wavelength_m = 0.0107;
            s.follow_numerology(|_| false);
            s.channel.fading = FadingKind::Tdl;
            s.channel.delay_spread_ns = 30.0;
            s.channel.antennas = antennas;
            s.sensing.ranging = Ranging::Toa;
            s.sensing.pilots = PilotKind::Comb;
            s.sensing.comb_symbols = 1;
            s.sensing.toa_estimator = ToaEstimatorKind::Music;
            let sensor = Sensor::new(&s);
            let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
            let mut echo = EchoScratch::default();
            for (trial, range) in [20.0, 45.0, 80.0].into_iter().enumerate() {
                sensor.measure_echo(trial, range, 2, &mut rng, &mut echo).unwrap();
                let e = &echo.echo;
                for p in [224, 112] {
                    let mut scratch = MusicScratch::default();
                    let cov = RealCovariance::of(&e.y, e.antennas, e.subcarriers, p, &mut scratch).unwrap();
                    let shots = snapshots(e.antennas, e.subcarriers, p);
                    let values: Vec<f64> = cov.c.self_adjoint_eigenvalues(Side::Lower).unwrap();
                    for order in [MusicOrder::Mdl, MusicOrder::Aic, MusicOrder::Paths(5)] {
                        let reference = model_order(&values, order, shots);
                        let (mut a, mut b) = (Vec::new(), Vec::new());
                        let Some(q) = lanczos_subspace(&cov, order, shots, &mut scratch, &mut b) else {
                            continue;
                        };
                        assert_eq!(q, reference, "{order:?} at P = {p}, M = {antennas}, {range} m");
                        full_subspace(&cov, MusicOrder::Paths(q as u32), shots, &mut scratch, &mut a)
                            .unwrap();
                        // the projectors E Eᴴ onto both subspaces
                        let projector = |v: &[Complex64], i: usize, j: usize| -> Complex64 {
                            (0..q).map(|k| v[k * p + i] * v[k * p + j].conj()).sum()
                        };
                        let mut worst = 0.0f64;
                        for i in 0..p {
                            for j in 0..p {
                                worst = worst.max((projector(&a, i, j) - projector(&b, i, j)).norm());
                            }
                        }
                        assert!(worst < 1e-8, "{order:?} at P = {p}, M = {antennas}: {worst:e}");
                        compared += 1;
                    }
                }
            }
        }
        assert!(compared >= 30, "only {compared} cases compared");
    }

    /// The real form C built by R's symmetries is Re(Qᴴ R Q) term by term, for even and odd P.
    #[test]
    fn the_real_covariance_is_q_hermitian_r_q() {
        let y: Vec<Complex64> = (0..2 * 41)
            .map(|i| Complex64::new((0.37 * i as f64).sin(), (0.11 * i as f64 * i as f64).cos()))
            .collect();
        for p in [8usize, 9, 20, 27] {
            let cov = RealCovariance::of(&y, 2, 41, p, &mut MusicScratch::default()).unwrap();
            // R directly: forward-backward smoothed over both rows
            let k = 41 + 1 - p;
            let fwd = |i: usize, j: usize| -> Complex64 {
                (0..2)
                    .map(|m| (0..k).map(|s| y[m * 41 + s + i] * y[m * 41 + s + j].conj()).sum::<Complex64>())
                    .sum()
            };
            let r = |i: usize, j: usize| (fwd(i, j) + fwd(p - 1 - i, p - 1 - j).conj()) / (4.0 * k as f64);
            for a in 0..p {
                for b in 0..p {
                    let mut acc = Complex64::new(0.0, 0.0);
                    for &(i, qa) in &q_column(p, a) {
                        for &(j, qb) in &q_column(p, b) {
                            acc += qa.conj() * r(i, j) * qb;
                        }
                    }
                    assert!(
                        acc.im.abs() < 1e-12 && (cov.c[(a, b)] - acc.re).abs() < 1e-12,
                        "P = {p}: ({a}, {b})"
                    );
                }
            }
        }
    }

    /// The QL iteration's eigenvalues and eigenvectors are faer's, and its last row is theirs.
    #[test]
    fn the_tridiagonal_eigensolver_is_the_dense_one() {
        for n in [1usize, 2, 5, 17, 48, 96] {
            let diag: Vec<f64> = (0..n).map(|i| (1.3 * i as f64).sin() + 0.1 * i as f64).collect();
            let off: Vec<f64> = (0..n.saturating_sub(1)).map(|i| 0.5 + (0.7 * i as f64).cos()).collect();
            let (values, last) = tridiagonal_eigen(&diag, &off).unwrap();
            let t = Mat::<f64>::from_fn(n, n, |a, b| match a.abs_diff(b) {
                0 => diag[a],
                1 => off[a.min(b)],
                _ => 0.0,
            });
            let dense = t.self_adjoint_eigen(Side::Lower).unwrap();
            let mut sorted = values.clone();
            sorted.sort_by(f64::total_cmp);
            for (a, b) in sorted.iter().zip(dense.S().column_vector().iter()) {
                assert!((a - b).abs() < 1e-12, "n = {n}: {a} vs {b}");
            }
            // the inverse iteration's vectors: T z = λ z, unit, the dense ones up to sign, and
            // their last components those of the QL iteration
            let vectors = tridiagonal_vectors(&diag, &off, &values).unwrap();
            for (i, z) in vectors.iter().enumerate() {
                let k = (0..n)
                    .min_by(|&a, &b| (sorted[a] - values[i]).abs().total_cmp(&(sorted[b] - values[i]).abs()))
                    .unwrap();
                let reference = dense.U().col(k);
                let dot: f64 = (0..n).map(|r| reference[r] * z[r]).sum();
                assert!((dot.abs() - 1.0).abs() < 1e-10, "n = {n}, vector {i}: {dot}");
                assert!((last[i].abs() - z[n - 1].abs()).abs() < 1e-10, "n = {n}, vector {i}");
            }
        }
        // a cluster: a double eigenvalue gets two orthogonal vectors
        let (diag, off) = (vec![2.0, 2.0, 5.0], vec![0.0, 1.0]);
        let (values, _) = tridiagonal_eigen(&diag, &off).unwrap();
        let twos: Vec<f64> = values.iter().copied().filter(|v| (v - 2.0).abs() < 1e-12).collect();
        assert_eq!(twos.len(), 1, "{values:?}");
        let doubled = tridiagonal_vectors(&[3.0, 3.0, 7.0], &[0.0, 0.0], &[3.0, 3.0]).unwrap();
        let dot: f64 = doubled[0].iter().zip(&doubled[1]).map(|(a, b)| a * b).sum();
        assert!(dot.abs() < 1e-12, "{doubled:?}");
    }
}

#[cfg(test)]
mod cost {
    use super::*;

    /// Runs the subspace of one 400 MHz echo (P = 224, M = 1) `REPS` times (20), then its
    /// covariance alone and the full decomposition as many times, and prints their times: for
    /// instruction counts under callgrind (`--toggle-collect='*signal_subspace*'`) and a quick
    /// in-process timing, not a test of its own.
    #[test]
    #[ignore]
    fn subspace_of_one_wide_echo() {
        use crate::params::{FadingKind, PilotKind, Ranging, ToaEstimatorKind};
        use crate::scenario::Scenario;
        use crate::sensing::{EchoScratch, Sensor};
        use rand::SeedableRng;
        let mut s = Scenario::default();
        s.radio.numerology = Some(3);
        s.frame.n_rb = 264;
        s.radio.wavelength_m = 0.0107;
        s.follow_numerology(|_| false);
        s.channel.fading = FadingKind::Tdl;
        s.channel.delay_spread_ns = 30.0;
        s.sensing.ranging = Ranging::Toa;
        s.sensing.pilots = PilotKind::Comb;
        s.sensing.comb_symbols = 1;
        s.sensing.toa_estimator = ToaEstimatorKind::Music;
        let sensor = Sensor::new(&s);
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(1);
        let mut echo = EchoScratch::default();
        sensor.measure_echo(0, 40.0, 2, &mut rng, &mut echo).unwrap();
        let e = &echo.echo;
        let mut scratch = MusicScratch::default();
        let mut out = Vec::new();
        let reps = std::env::var("REPS").ok().and_then(|r| r.parse().ok()).unwrap_or(20);
        let t = std::time::Instant::now();
        for _ in 0..reps {
            let _ = signal_subspace(&e.y, 1, 336, 224, MusicOrder::Mdl, &mut scratch, &mut out);
        }
        let whole = t.elapsed().as_secs_f64() / reps as f64;
        let t = std::time::Instant::now();
        for _ in 0..reps {
            let _ = RealCovariance::of(&e.y, 1, 336, 224, &mut scratch).map(|c| c.dim());
        }
        let cov = t.elapsed().as_secs_f64() / reps as f64;
        let t = std::time::Instant::now();
        for _ in 0..reps {
            let _ = signal_subspace_full(&e.y, 1, 336, 224, MusicOrder::Mdl, &mut scratch, &mut out);
        }
        let full = t.elapsed().as_secs_f64() / reps as f64;
        eprintln!(
            "subspace {:.1} us, covariance {:.1} us, full {:.1} us",
            whole * 1e6,
            cov * 1e6,
            full * 1e6
        );
    }
}
