//! Subset selection: P1.1 (eqs. 10-13), the WGDOP criterion and its exact solvers.
//!
//! For an estimate q̂, subnetwork n contributes the rank-one term `w_n u_n u_nᵀ` to `Hᵀ W H`,
//! with the unit row `u_n = (q̂ − s_n)/‖q̂ − s_n‖` of eq. (11) and the weight
//! `w_n = 1/eCRLB_n ∝ ‖q̂ − s_n‖⁻⁶` of eq. (12). P1.1 minimises
//! `WGDOP(S)² = tr((Hᵀ W H)⁻¹) = tr / det` over the K-subsets that satisfy the full-rank
//! constraint (eq. 13).
//!
//! The determinant is computed in the cancellation-free Cauchy–Binet form
//! `det = Σ_{i<j} w_i w_j (u_i × u_j)²`, so it is accurate even when the weights span many
//! orders of magnitude (they do: d⁻⁶). A subset is feasible when
//! `det > tol · Σ_{i<j} w_i w_j`, i.e. the weighted mean of sin² of its pair angles exceeds
//! `tol` (a relative tolerance: exactly collinear subsets are infeasible, docs/model.md).
//!
//! [`Exhaustive`] enumerates all C(N, K) subsets (the paper's method, the reference);
//! [`BranchAndBound`] returns the same subset without enumerating. Both evaluate a subset with
//! [`SubsetScore::of`], in ascending index order, so their WGDOP values are bit-identical and
//! ties go to the lexicographically smallest subset in both.

mod baselines;
mod branch_and_bound;
mod exhaustive;
mod random;

pub use crate::params::selection::binomial;
pub use baselines::{Greedy, Nearest};
pub use branch_and_bound::BranchAndBound;
pub use exhaustive::Exhaustive;
pub use random::{random_subset, random_subset_attempts, random_subset_attempts_with, spans_plane};

use crate::error::{Error, Result};
use crate::geometry::{Point, Sym2};
use crate::params::{LinkBudget, SelectorKind};

/// Ranges below this are treated as zero: the node carries no direction information.
pub const MIN_RANGE_M: f64 = 1e-9;

/// The per-subnetwork terms of `Hᵀ W H` at one estimate (eqs. 11-12), with relative weights.
///
/// With angles (docs/angles.md, [`Candidates::update_with_angles`]) subnetwork n adds the
/// rank-two term `w_n u_n u_nᵀ + wb_n v_n v_nᵀ` of its range and its bearing, v_n = u_n turned
/// by 90° (the bearing's gradient is v_n / d̃_n; its weight wb_n = 1/(d̃_n² var θ̂_n)). The
/// criterion stays tr((Σ_n A_n)⁻¹) of the summed Fisher information, and WGDOP is its
/// range-only case (`wb` empty).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Candidates {
    /// Relative weights `w_n = (d_min / d_n)⁶ ∈ [0, 1]` (0 when d_n < [`MIN_RANGE_M`]).
    pub w: Vec<f64>,
    /// Relative bearing weights wb_n (empty without angles).
    pub wb: Vec<f64>,
    /// d̃_n, m (filled with angles only, for the nearest-first baseline; without angles every
    /// weight falls with the distance, so the weights order the candidates by distance).
    pub range_m: Vec<f64>,
    /// x components of the unit rows u_n.
    pub ux: Vec<f64>,
    /// y components of the unit rows u_n.
    pub uy: Vec<f64>,
    /// d_min⁶, m⁶: converts relative WGDOP² to physical units (see [`Candidates::wgdop_m`]).
    pub reference_d6: f64,
    /// With weights from a variance model ([`Candidates::update_with`]): the smallest variance,
    /// m², so that WGDOP² = `reference_variance` × the relative score; 0 otherwise.
    pub reference_variance: f64,
    /// Prior information about the position, common to every subset (a tracker's P_pred⁻¹,
    /// in the weights' relative units: ×`reference_variance` from 1/m²). With it the criterion
    /// is tr((P + Σ_n A_n)⁻¹), the Bayesian information's, and every selector scores it; the
    /// branch-and-bound stays exact (module docs of [`BranchAndBound`]). `None`: the paper's.
    pub prior: Option<Sym2>,
}

impl Candidates {
    /// The terms for anchors `aps` at the estimate `estimate` (d̃_n = ‖q̂ − s_n‖).
    pub fn at(aps: &[Point], estimate: Point) -> Self {
        let mut c = Candidates::default();
        c.update(aps, estimate);
        c
    }

    /// Recomputes the terms in place (no allocation once the buffers have grown). The
    /// loops are branch-free so that they vectorise (`crate::simd`); each term is the same
    /// IEEE expression as in a plain loop, and the minimum is exact in any order.
    pub fn update(&mut self, aps: &[Point], estimate: Point) {
        let n = aps.len();
        self.w.resize(n, 0.0);
        self.ux.resize(n, 0.0);
        self.uy.resize(n, 0.0);
        let (w, ux, uy) = (&mut self.w[..], &mut self.ux[..], &mut self.uy[..]);
        let d2_min = crate::simd::dispatch(
            #[inline(always)]
            || {
                for (((s, w), ux), uy) in aps.iter().zip(&mut *w).zip(ux).zip(uy) {
                    let v = estimate - *s;
                    let d2 = v.norm_sq();
                    // nearer than MIN_RANGE_M (or NaN): no direction and no weight
                    let far = d2 >= MIN_RANGE_M * MIN_RANGE_M;
                    let inv = 1.0 / d2.sqrt();
                    *ux = if far { v.x * inv } else { 0.0 };
                    *uy = if far { v.y * inv } else { 0.0 };
                    *w = if far { d2 } else { f64::INFINITY };
                }
                let d2_min = min_of(w);
                for w in w.iter_mut() {
                    *w = if w.is_finite() { (d2_min / *w).powi(3) } else { 0.0 };
                }
                d2_min
            },
        );
        self.reference_d6 = if d2_min.is_finite() { d2_min.powi(3) } else { 0.0 };
        self.reference_variance = 0.0;
        self.wb.clear();
        self.range_m.clear();
    }

    /// The terms with the weights of any variance model: `w_n = 1/variance(d̃_n)` divided by the
    /// largest (0 for candidates nearer than [`MIN_RANGE_M`], which have no direction, and for
    /// a variance that is not a finite positive number). The ToA and hybrid rangings and the
    /// fading-aware weights select with these ([`crate::weights::WeightModel::candidates`]).
    pub fn update_with(&mut self, aps: &[Point], estimate: Point, variance: impl Fn(f64) -> f64) {
        self.wb.clear();
        self.range_m.clear();
        let n = aps.len();
        self.w.resize(n, 0.0);
        self.ux.resize(n, 0.0);
        self.uy.resize(n, 0.0);
        let mut w_max = 0.0f64;
        for (i, s) in aps.iter().enumerate() {
            let v = estimate - *s;
            let d2 = v.norm_sq();
            let (mut w, mut ux, mut uy) = (0.0, 0.0, 0.0);
            if d2 >= MIN_RANGE_M * MIN_RANGE_M && d2.is_finite() {
                let d = d2.sqrt();
                let inv = 1.0 / d;
                (ux, uy) = (v.x * inv, v.y * inv);
                let var = variance(d);
                if var.is_finite() && var > 0.0 {
                    w = 1.0 / var;
                }
            }
            self.w[i] = w;
            self.ux[i] = ux;
            self.uy[i] = uy;
            w_max = w_max.max(w);
        }
        if w_max > 0.0 && w_max.is_finite() {
            for w in &mut self.w {
                *w /= w_max;
            }
            self.reference_variance = 1.0 / w_max;
        } else {
            self.w.fill(0.0);
            self.reference_variance = 0.0;
        }
        self.reference_d6 = 0.0;
    }

    /// The terms of ranges and bearings (docs/angles.md): `variances(n, d̃, θ̃)` gives the range
    /// and bearing variances (m², rad²) of candidate n at distance d̃ and bearing θ̃ of the
    /// estimate from it; w_n = 1/var_r and wb_n = 1/(d̃² var_θ), both divided by the largest
    /// of all (candidates nearer than [`MIN_RANGE_M`] and non-finite or non-positive variances
    /// get weight 0).
    pub fn update_with_angles(
        &mut self,
        aps: &[Point],
        estimate: Point,
        variances: impl Fn(usize, f64, f64) -> (f64, f64),
    ) {
        let n = aps.len();
        for v in [&mut self.w, &mut self.wb, &mut self.ux, &mut self.uy, &mut self.range_m] {
            v.clear();
            v.resize(n, 0.0);
        }
        let weight = |var: f64| if var.is_finite() && var > 0.0 { 1.0 / var } else { 0.0 };
        let mut w_max = 0.0f64;
        for (i, s) in aps.iter().enumerate() {
            let v = estimate - *s;
            let d2 = v.norm_sq();
            let d = d2.sqrt();
            self.range_m[i] = d;
            if d2 >= MIN_RANGE_M * MIN_RANGE_M && d2.is_finite() {
                (self.ux[i], self.uy[i]) = (v.x / d, v.y / d);
                let (var_r, var_b) = variances(i, d, v.y.atan2(v.x));
                self.w[i] = weight(var_r);
                self.wb[i] = weight(var_b * d2);
                w_max = w_max.max(self.w[i]).max(self.wb[i]);
            }
        }
        if w_max > 0.0 && w_max.is_finite() {
            for w in self.w.iter_mut().chain(self.wb.iter_mut()) {
                *w /= w_max;
            }
            self.reference_variance = 1.0 / w_max;
        } else {
            self.w.fill(0.0);
            self.wb.fill(0.0);
            self.reference_variance = 0.0;
        }
        self.reference_d6 = 0.0;
    }

    /// The candidates carry bearing terms.
    pub fn has_angles(&self) -> bool {
        !self.wb.is_empty()
    }

    /// The trace of candidate `n`'s term: w_n, plus wb_n with angles.
    #[inline]
    pub fn trace_of(&self, n: usize) -> f64 {
        if self.wb.is_empty() { self.w[n] } else { self.w[n] + self.wb[n] }
    }

    /// Physical WGDOP, m, of a relative score `wgdop_sq_rel` of terms from
    /// [`Candidates::update_with`].
    pub fn wgdop_from_variances_m(&self, wgdop_sq_rel: f64) -> f64 {
        (self.reference_variance * wgdop_sq_rel).sqrt()
    }

    /// N, the number of candidates.
    pub fn len(&self) -> usize {
        self.w.len()
    }

    /// No candidates.
    pub fn is_empty(&self) -> bool {
        self.w.is_empty()
    }

    /// `u_i × u_j`.
    #[inline]
    pub fn cross(&self, i: usize, j: usize) -> f64 {
        self.ux[i] * self.uy[j] - self.uy[i] * self.ux[j]
    }

    /// The prior's cross term with candidate `i`'s range: u_iᵀ adj(P) u_i (0 without a prior),
    /// so that det(P + Σ w_n u_n u_nᵀ) gains w_i times it with i.
    #[inline]
    pub fn prior_cross(&self, i: usize) -> f64 {
        self.prior.as_ref().map_or(0.0, |p| p.adjugate_form(self.ux[i], self.uy[i]))
    }

    /// Physical WGDOP, m, of a subset with relative score `wgdop_sq_rel`, when every sensing
    /// AP uses `samples` observations: eCRLB_n = κ d_n⁶ with κ = σ² / (4 C R) (eq. 20).
    pub fn wgdop_m(&self, wgdop_sq_rel: f64, link: &LinkBudget, samples: u64) -> f64 {
        let kappa = link.noise_w / (4.0 * link.radar_constant * samples as f64);
        (kappa * self.reference_d6 * wgdop_sq_rel).sqrt()
    }
}

/// The smallest of `xs` (+∞ when empty; no NaN expected), with eight independent running
/// minima so that the loop vectorises: the minimum does not depend on the order.
#[inline(always)]
fn min_of(xs: &[f64]) -> f64 {
    let mut lanes = [f64::INFINITY; 8];
    let chunks = xs.chunks_exact(8);
    let rest = chunks.remainder();
    for chunk in chunks {
        for (m, &x) in lanes.iter_mut().zip(chunk) {
            *m = m.min(x);
        }
    }
    lanes.iter().chain(rest).fold(f64::INFINITY, |m, &x| m.min(x))
}

/// `tr`, `det` (Cauchy–Binet) and `Σ_{i<j} w_i w_j` of a (partial) subset's `Hᵀ W H`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SubsetScore {
    /// tr(Hᵀ W H) = Σ w_i.
    pub trace: f64,
    /// det(Hᵀ W H) = Σ_{i<j} w_i w_j (u_i × u_j)².
    pub det: f64,
    /// Σ_{i<j} w_i w_j, the determinant if every pair were orthogonal.
    pub pairs: f64,
}

impl SubsetScore {
    /// Adds candidate `n` to a score that holds the candidates `previous` (in that order).
    ///
    /// With angles, the Cauchy–Binet sum runs over the rank-one terms of all members: n's own
    /// pair (u_n ⊥ v_n) gives w_n wb_n, and with an earlier member p, whose terms are
    /// (w_p, u_p) and (wb_p, v_p), `(u_p × u_n)² = (v_p × v_n)² = sin²` and
    /// `(u_p × v_n)² = (v_p × u_n)² = cos²` of the angle between their lines of sight.
    #[inline]
    pub fn push(&self, c: &Candidates, previous: &[usize], n: usize) -> SubsetScore {
        if c.has_angles() {
            let (wr, wb) = (c.w[n], c.wb[n]);
            let mut s = wr * wb;
            if let Some(prior) = &c.prior {
                // tr(adj(P) A_n): the prior's cross terms with both of n's terms
                let (ux, uy) = (c.ux[n], c.uy[n]);
                s += wr * prior.adjugate_form(ux, uy) + wb * prior.adjugate_form(-uy, ux);
            }
            for &p in previous {
                let sin2 = c.cross(p, n).powi(2);
                let cos2 = (c.ux[p] * c.ux[n] + c.uy[p] * c.uy[n]).powi(2);
                s += sin2 * (c.w[p] * wr + c.wb[p] * wb) + cos2 * (c.w[p] * wb + c.wb[p] * wr);
            }
            let t = wr + wb;
            return SubsetScore {
                trace: self.trace + t,
                det: self.det + s,
                pairs: self.pairs + t * self.trace + wr * wb,
            };
        }
        let mut s = c.prior_cross(n);
        for &p in previous {
            let x = c.cross(p, n);
            s += c.w[p] * x * x;
        }
        let w = c.w[n];
        SubsetScore { trace: self.trace + w, det: self.det + w * s, pairs: self.pairs + w * self.trace }
    }

    /// The score of no member: zero, or the prior's own (its trace and determinant; as two
    /// orthogonal rank-one terms its pair sum is its determinant).
    pub fn start(c: &Candidates) -> SubsetScore {
        match c.prior {
            Some(p) => SubsetScore { trace: p.xx + p.yy, det: p.det(), pairs: p.det() },
            None => SubsetScore::default(),
        }
    }

    /// The score of `subset`, accumulated in the order given (selectors pass ascending order).
    pub fn of(c: &Candidates, subset: &[usize]) -> SubsetScore {
        let mut score = SubsetScore::start(c);
        for (i, &n) in subset.iter().enumerate() {
            score = score.push(c, &subset[..i], n);
        }
        score
    }

    /// The full-rank constraint of eq. (13), with relative tolerance `tol`.
    #[inline]
    pub fn feasible(&self, tol: f64) -> bool {
        self.det > tol * self.pairs
    }

    /// WGDOP² = tr((HᵀWH)⁻¹) = tr/det, in relative units.
    #[inline]
    pub fn wgdop_sq(&self) -> f64 {
        self.trace / self.det
    }
}

impl SubsetScore {
    /// The criterion tr(J⁻¹) of a feasible score, else +∞ (for comparisons across selectors).
    pub fn criterion(&self, tol: f64) -> f64 {
        if self.feasible(tol) { self.wgdop_sq() } else { f64::INFINITY }
    }
}

/// The outcome of P1.1.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    /// S*, sorted ascending.
    pub subset: Vec<usize>,
    /// WGDOP(S*)² in the relative units of [`Candidates`].
    pub wgdop_sq_rel: f64,
}

/// A solver of P1.1.
pub trait Selector: Send + Sync {
    /// The feasible K-subset of minimum WGDOP (ties: lexicographically smallest), or
    /// [`Error::NoFeasibleSubset`].
    fn select(&self, candidates: &Candidates, k: usize, tol: f64) -> Result<Selection>;
}

/// The selector named by the parameters.
pub fn selector(kind: SelectorKind) -> &'static dyn Selector {
    match kind {
        SelectorKind::BranchAndBound => &BranchAndBound,
        SelectorKind::Exhaustive => &Exhaustive,
        SelectorKind::Nearest => &Nearest,
        SelectorKind::Greedy => &Greedy,
    }
}

pub(crate) fn check_k(c: &Candidates, k: usize) -> Result<()> {
    if k == 0 || k > c.len() {
        return Err(Error::invalid("selection.k", k, format!("must lie in 1..={}", c.len())));
    }
    Ok(())
}

pub(crate) fn no_feasible(n: usize, k: usize) -> Error {
    Error::NoFeasibleSubset(format!(
        "none of the C({n}, {k}) subsets has full rank at this estimate (all directions collinear)"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bounds::crlb_range_paper;
    use crate::params::RadioParams;
    use crate::simd::Registers;
    use proptest::prelude::*;

    /// The terms as a plain loop computes them: the definition `Candidates::update` keeps.
    fn plain_terms(aps: &[Point], estimate: Point) -> Candidates {
        let mut c = Candidates::default();
        let mut d2_min = f64::INFINITY;
        for &s in aps {
            let v = estimate - s;
            let d2 = v.norm_sq();
            if d2 >= MIN_RANGE_M * MIN_RANGE_M {
                let inv = 1.0 / d2.sqrt();
                c.ux.push(v.x * inv);
                c.uy.push(v.y * inv);
                c.w.push(d2);
                d2_min = d2_min.min(d2);
            } else {
                c.ux.push(0.0);
                c.uy.push(0.0);
                c.w.push(f64::INFINITY);
            }
        }
        for w in &mut c.w {
            *w = if w.is_finite() { (d2_min / *w).powi(3) } else { 0.0 };
        }
        c.reference_d6 = if d2_min.is_finite() { d2_min.powi(3) } else { 0.0 };
        c.reference_variance = 0.0;
        c
    }

    fn bits(xs: &[f64]) -> Vec<u64> {
        xs.iter().map(|x| x.to_bits()).collect()
    }

    proptest! {
        #![proptest_config(crate::test_support::proptest_config(512))]

        /// The vectorised terms are the plain loop's, bit for bit, in every register width,
        /// with APs on the estimate (no weight) and reused buffers of another length.
        #[test]
        fn candidate_terms_are_the_plain_loops(
            aps in prop::collection::vec((-1e3..1e3f64, -1e3..1e3f64, 0..4u8), 0..70),
            estimate in (-1e3..1e3f64, -1e3..1e3f64),
            reused in 0..90usize,
        ) {
            let estimate = Point::new(estimate.0, estimate.1);
            let aps: Vec<Point> = aps
                .iter()
                .map(|&(x, y, kind)| match kind {
                    0 => estimate,
                    1 => Point::new(estimate.x + 1e-10, estimate.y),
                    _ => Point::new(x, y),
                })
                .collect();
            let expected = plain_terms(&aps, estimate);
            for limit in Registers::ALL {
                let mut got = Candidates::at(&vec![Point::new(1.0, 2.0); reused], Point::new(0.0, 0.0));
                crate::simd::with_register_limit(limit, || got.update(&aps, estimate));
                prop_assert_eq!(bits(&got.w), bits(&expected.w), "{:?}", limit);
                prop_assert_eq!(bits(&got.ux), bits(&expected.ux), "{:?}", limit);
                prop_assert_eq!(bits(&got.uy), bits(&expected.uy), "{:?}", limit);
                prop_assert_eq!(got.reference_d6.to_bits(), expected.reference_d6.to_bits());
            }
        }
    }

    fn on_circle(r: f64, degrees: &[f64]) -> Vec<Point> {
        degrees
            .iter()
            .map(|a| {
                let t = a.to_radians();
                Point::new(r * t.cos(), r * t.sin())
            })
            .collect()
    }

    #[test]
    fn wgdop_of_a_known_geometry() {
        // three APs at 120° and equal range d: HᵀWH = (3/2) w I, WGDOP = sqrt(4/(3w)), w = 1/eCRLB.
        let link = RadioParams::default().link_budget();
        let d = 60.0;
        let aps = on_circle(d, &[90.0, 210.0, 330.0]);
        let c = Candidates::at(&aps, Point::default());
        let score = SubsetScore::of(&c, &[0, 1, 2]);
        assert!((score.det - 0.75 * 3.0).abs() < 1e-12, "{score:?}"); // 3 pairs · sin²120°
        let wgdop = c.wgdop_m(score.wgdop_sq(), &link, 168);
        let expected = (4.0 * crlb_range_paper(&link, d, 168) / 3.0).sqrt();
        assert!((wgdop / expected - 1.0).abs() < 1e-12, "{wgdop} vs {expected}");
    }

    #[test]
    fn wgdop_of_two_orthogonal_anchors_by_hand() {
        // anchors at range 10 (east) and 20 (north): w = (1, 1/64), A = diag(1, 1/64) → tr A⁻¹ = 65.
        let aps = [Point::new(-10.0, 0.0), Point::new(0.0, -20.0)];
        let c = Candidates::at(&aps, Point::default());
        let score = SubsetScore::of(&c, &[0, 1]);
        assert!((score.wgdop_sq() - 65.0).abs() < 1e-12);
        assert!(score.feasible(1e-12));
    }

    #[test]
    fn collinear_subsets_are_infeasible() {
        let aps = [Point::new(1.0, 0.0), Point::new(2.0, 0.0), Point::new(7.0, 0.0)];
        let c = Candidates::at(&aps, Point::new(30.0, 0.0));
        assert!(!SubsetScore::of(&c, &[0, 1, 2]).feasible(1e-12));
        for s in [&Exhaustive as &dyn Selector, &BranchAndBound] {
            assert!(matches!(s.select(&c, 3, 1e-12), Err(Error::NoFeasibleSubset(_))));
        }
    }

    #[test]
    fn estimate_on_an_anchor_gives_no_nan() {
        let aps = [Point::new(0.0, 0.0), Point::new(10.0, 0.0), Point::new(0.0, 10.0), Point::new(7.0, 7.0)];
        let c = Candidates::at(&aps, Point::new(0.0, 0.0));
        assert_eq!(c.w[0], 0.0);
        let a = Exhaustive.select(&c, 3, 1e-12).unwrap();
        let b = BranchAndBound.select(&c, 3, 1e-12).unwrap();
        assert_eq!(a, b);
        assert!(a.wgdop_sq_rel.is_finite());
    }

    #[test]
    fn binomials() {
        assert_eq!(binomial(40, 3), 9880.0);
        assert_eq!(binomial(40, 4), 91390.0);
        assert_eq!(binomial(3, 4), 0.0);
    }
}
