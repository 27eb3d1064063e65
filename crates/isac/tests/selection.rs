//! The branch-and-bound selector returns exactly what exhaustive search returns (P1.1).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

mod common;

use isac::Error;
use isac::geometry::Point;
use isac::params::{FadingKind, PilotKind, Ranging, WeightsKind};
use isac::scenario::Scenario;
use isac::selection::{BranchAndBound, Candidates, Exhaustive, Selector, SubsetScore, binomial};
use isac::weights::WeightModel;
use proptest::prelude::*;

const TOL: f64 = 1e-12;

/// A deployment with some exact duplicates and some nearly collinear points.
fn deployment() -> impl Strategy<Value = (Vec<Point>, Point, usize)> {
    (3usize..=5, 5usize..=60)
        .prop_flat_map(|(k, n)| {
            let n = n.max(k);
            (
                proptest::collection::vec((0.0..200.0f64, 0.0..200.0f64, 0u8..10), n),
                (0.0..200.0f64, 0.0..200.0f64),
                Just(k),
                0usize..n,
            )
        })
        .prop_map(|(raw, (qx, qy), k, on_ap)| {
            let mut aps: Vec<Point> = Vec::with_capacity(raw.len());
            for (i, &(x, y, kind)) in raw.iter().enumerate() {
                let p = match kind {
                    // an exact duplicate of an earlier AP
                    0 if i > 0 => aps[(x as usize) % i],
                    // on the line y = 50 + x/4, perturbed by at most 1e-9 m
                    1 | 2 => Point::new(x, 50.0 + x / 4.0 + (y - 100.0) * 1e-11),
                    _ => Point::new(x, y),
                };
                aps.push(p);
            }
            // sometimes the estimate sits exactly on an AP
            let q = if on_ap % 7 == 0 { aps[on_ap] } else { Point::new(qx, qy) };
            (aps, q, k)
        })
}

fn valid(c: &Candidates, subset: &[usize], k: usize) -> bool {
    subset.len() == k
        && subset.windows(2).all(|w| w[0] < w[1])
        && subset.iter().all(|&i| i < c.len())
        && SubsetScore::of(c, subset).feasible(TOL)
}

proptest! {
    #![proptest_config(common::proptest_config(600))]

    #[test]
    fn branch_and_bound_equals_exhaustive((aps, q, k) in deployment()) {
        prop_assume!(binomial(aps.len() as u64, k as u64) <= 6e6);
        let c = Candidates::at(&aps, q);
        match (Exhaustive.select(&c, k, TOL), BranchAndBound.select(&c, k, TOL)) {
            (Ok(a), Ok(b)) => {
                prop_assert!(valid(&c, &a.subset, k));
                prop_assert_eq!(&a.subset, &b.subset);
                prop_assert_eq!(a.wgdop_sq_rel.to_bits(), b.wgdop_sq_rel.to_bits());
                prop_assert_eq!(SubsetScore::of(&c, &a.subset).wgdop_sq().to_bits(), a.wgdop_sq_rel.to_bits());
            }
            (Err(Error::NoFeasibleSubset(_)), Err(Error::NoFeasibleSubset(_))) => {}
            (a, b) => prop_assert!(false, "exhaustive {:?} vs branch-and-bound {:?}", a, b),
        }
    }

    /// The same with the weights of the other rangings (ToA ∝ d⁻⁴, hybrid, fading-aware RSS
    /// c_M d² + eCRLB), through the edge server's weight model.
    #[test]
    fn branch_and_bound_equals_exhaustive_for_every_ranging((aps, q, k) in deployment(), model in 0usize..4, rbs in 1u32..4) {
        prop_assume!(binomial(aps.len() as u64, k as u64) <= 6e6);
        let mut s = Scenario::default();
        match model {
            0 => s.sensing.ranging = Ranging::Toa,
            1 => {
                s.sensing.ranging = Ranging::Hybrid;
                s.sensing.pilots = PilotKind::Comb;
            }
            2 => {
                s.channel.fading = FadingKind::Rayleigh;
                s.estimator.weights = WeightsKind::FadingAware;
            }
            _ => {
                s.channel.fading = FadingKind::Rician;
                s.sensing.ranging = Ranging::Hybrid;
                s.estimator.weights = WeightsKind::FadingAware;
            }
        }
        let weights = WeightModel::new(&s).unwrap();
        let mut c = Candidates::default();
        weights.candidates(&aps, q, rbs, &mut c).unwrap();
        prop_assert!(c.w.iter().all(|w| w.is_finite() && (0.0..=1.0).contains(w)));
        match (Exhaustive.select(&c, k, TOL), BranchAndBound.select(&c, k, TOL)) {
            (Ok(a), Ok(b)) => {
                prop_assert!(valid(&c, &a.subset, k));
                prop_assert_eq!(&a.subset, &b.subset);
                prop_assert_eq!(a.wgdop_sq_rel.to_bits(), b.wgdop_sq_rel.to_bits());
            }
            (Err(Error::NoFeasibleSubset(_)), Err(Error::NoFeasibleSubset(_))) => {}
            (a, b) => prop_assert!(false, "exhaustive {:?} vs branch-and-bound {:?}", a, b),
        }
    }
}

proptest! {
    #![proptest_config(common::proptest_config(400))]

    /// With a tracker's prior information P (a random positive definite matrix, from far below
    /// to far above the candidates' own information), the branch-and-bound selector still
    /// returns exactly what exhaustive search returns, ranges alone or with bearings, down to
    /// K = 1 (which the prior makes feasible), and the score is tr((P + Σ A_n)⁻¹).
    #[test]
    fn branch_and_bound_equals_exhaustive_with_a_prior(
        (aps, q, k) in deployment(),
        scale in -6.0f64..3.0,
        (l1, l2, angle) in (0.05f64..1.0, 0.05f64..1.0, 0.0f64..std::f64::consts::PI),
        angles in any::<bool>(),
        k_small in 1usize..3,
    ) {
        prop_assume!(binomial(aps.len() as u64, k as u64) <= 2e6);
        let mut c = Candidates::default();
        if angles {
            c.update_with_angles(&aps, q, |i, d, _| (0.01 * d.powi(4), 1e-3 * (1.0 + (i % 3) as f64)));
        } else {
            c.update_with(&aps, q, |d| d.powi(4));
        }
        // P = R diag(l1, l2) Rᵀ × 10^scale
        let (cs, sn) = (angle.cos(), angle.sin());
        let f = 10f64.powf(scale);
        let prior = isac::geometry::Sym2 {
            xx: f * (l1 * cs * cs + l2 * sn * sn),
            xy: f * (l1 - l2) * cs * sn,
            yy: f * (l1 * sn * sn + l2 * cs * cs),
        };
        c.prior = Some(prior);
        for k in [k, k_small] {
            match (Exhaustive.select(&c, k, TOL), BranchAndBound.select(&c, k, TOL)) {
                (Ok(a), Ok(b)) => {
                    prop_assert!(valid(&c, &a.subset, k));
                    prop_assert_eq!(&a.subset, &b.subset);
                    prop_assert_eq!(a.wgdop_sq_rel.to_bits(), b.wgdop_sq_rel.to_bits());
                    // the score is the Bayesian criterion, computed from the matrix
                    let mut m = prior;
                    for &n in &a.subset {
                        let u = Point::new(c.ux[n], c.uy[n]);
                        m.add_rank_one(c.w[n], u);
                        if angles {
                            m.add_rank_one(c.wb[n], Point::new(-u.y, u.x));
                        }
                    }
                    let direct = m.trace() / m.det();
                    prop_assert!((a.wgdop_sq_rel - direct).abs() <= 1e-6 * direct, "{} against {}", a.wgdop_sq_rel, direct);
                }
                (Err(Error::NoFeasibleSubset(_)), Err(Error::NoFeasibleSubset(_))) => {}
                (a, b) => prop_assert!(false, "exhaustive {:?} vs branch-and-bound {:?}", a, b),
            }
        }
    }
}

/// A prior that dominates makes the selection follow it: with a prior that knows x far better
/// than y, the best single range is the one along y.
#[test]
fn a_prior_steers_the_selection_to_the_direction_it_lacks() {
    let aps = [Point::new(10.0, 0.0), Point::new(0.0, 10.0), Point::new(-7.0, 0.0)];
    let q = Point::new(0.0, 0.0);
    let mut c = Candidates::default();
    c.update_with(&aps, q, |d| d.powi(4));
    // without a prior a single range has no full rank
    assert!(matches!(BranchAndBound.select(&c, 1, TOL), Err(Error::NoFeasibleSubset(_))));
    c.prior = Some(isac::geometry::Sym2 { xx: 100.0, xy: 0.0, yy: 0.01 });
    for s in [&BranchAndBound as &dyn Selector, &Exhaustive] {
        assert_eq!(s.select(&c, 1, TOL).unwrap().subset, vec![1], "the AP along y");
    }
    // and without it the nearest pair along x and y is the paper's choice
    c.prior = None;
    assert_eq!(BranchAndBound.select(&c, 2, TOL).unwrap().subset.len(), 2);
}

/// The weights of a variance model are 1/variance, relative to the best candidate's, and the
/// physical WGDOP comes back from the smallest variance.
#[test]
fn weights_from_a_variance_model_are_inverse_variances() {
    let aps = [Point::new(0.0, 0.0), Point::new(30.0, 0.0), Point::new(0.0, 60.0)];
    let q = Point::new(10.0, 10.0);
    let mut c = Candidates::default();
    c.update_with(&aps, q, |d| 0.5 * d.powi(4));
    let d: Vec<f64> = aps.iter().map(|a| a.distance(q)).collect();
    for i in 0..3 {
        let expected = (d[0] / d[i]).powi(4);
        assert!((c.w[i] - expected).abs() < 1e-12, "{i}: {} vs {expected}", c.w[i]);
    }
    assert!((c.reference_variance - 0.5 * d[0].powi(4)).abs() < 1e-9);
    // tr((HᵀWH)⁻¹) in m² from the relative score
    let score = SubsetScore::of(&c, &[0, 1, 2]);
    let direct = isac::information::range_fisher_information(
        q,
        aps.iter().zip(&d).map(|(&a, &di)| (a, 0.5 * di.powi(4))),
    );
    let trace_inv = direct.trace() / direct.det();
    assert!((c.wgdop_from_variances_m(score.wgdop_sq()).powi(2) / trace_inv - 1.0).abs() < 1e-12);
}

/// Found by the property test: weights spanning 10⁶² (the estimate 1 nm from two APs) made
/// prefix sums of the weights absorb the small ones, so the bound pruned an optimal branch.
#[test]
fn weights_spanning_sixty_orders_of_magnitude_are_bounded_correctly() {
    let mut aps = vec![Point::new(0.0, 0.0); 39];
    aps[18] = Point::new(19.015388673531618, 54.75384716738291);
    aps[30] = Point::new(0.0, 49.999999999);
    aps[35] = Point::new(0.0, 50.000000000565315);
    aps[36] = Point::new(0.0, 94.13637355460922);
    aps[38] = Point::new(0.0, 49.99999999933543);
    let c = Candidates::at(&aps, Point::new(0.0, 50.000000000565315));
    let a = Exhaustive.select(&c, 5, TOL).unwrap();
    assert_eq!(a, BranchAndBound.select(&c, 5, TOL).unwrap());
    assert_eq!(a.subset, vec![0, 1, 2, 18, 30]);
}

#[test]
fn optimum_beats_every_other_subset_on_a_small_case() {
    // brute force by hand for N = 7, K = 3: the selection has the minimum score of all 35
    let aps: Vec<Point> = (0..7).map(|i| Point::new(30.0 * i as f64, 17.0 * ((i * i) % 5) as f64)).collect();
    let c = Candidates::at(&aps, Point::new(80.0, 40.0));
    let best = BranchAndBound.select(&c, 3, TOL).unwrap();
    for a in 0..7 {
        for b in a + 1..7 {
            for d in b + 1..7 {
                let s = SubsetScore::of(&c, &[a, b, d]);
                if s.feasible(TOL) {
                    assert!(s.wgdop_sq() >= best.wgdop_sq_rel);
                }
            }
        }
    }
}

#[test]
fn ties_go_to_the_lexicographically_smallest_subset() {
    // a regular hexagon around the estimate: many subsets share the optimal value
    let aps: Vec<Point> = (0..6)
        .map(|i| {
            let t = i as f64 * std::f64::consts::TAU / 6.0;
            Point::new(100.0 + 20.0 * t.cos(), 100.0 + 20.0 * t.sin())
        })
        .collect();
    let c = Candidates::at(&aps, Point::new(100.0, 100.0));
    let a = Exhaustive.select(&c, 3, TOL).unwrap();
    let b = BranchAndBound.select(&c, 3, TOL).unwrap();
    assert_eq!(a, b);
    // directions are sign-free, so {0°, 60°, 300°} is as isotropic as {0°, 120°, 240°}: both
    // give HᵀWH = (3/2) w I. The answer is the first subset, in lexicographic order, that
    // attains the minimum computed value.
    let mut first = None;
    for i in 0..6 {
        for j in i + 1..6 {
            for k in j + 1..6 {
                let v = SubsetScore::of(&c, &[i, j, k]).wgdop_sq();
                if first.as_ref().is_none_or(|(best, _): &(f64, Vec<usize>)| v < *best) {
                    first = Some((v, vec![i, j, k]));
                }
            }
        }
    }
    assert_eq!(Some(a.subset), first.map(|f| f.1));
    let isotropic = SubsetScore::of(&c, &[0, 2, 4]).wgdop_sq();
    assert!((a.wgdop_sq_rel / isotropic - 1.0).abs() < 1e-14);
}

#[test]
fn large_deployments_are_handled_without_enumeration() {
    let mut state = 12345u64;
    let mut uniform = || {
        state = isac::montecarlo::seeding::mix64(state);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let aps: Vec<Point> = (0..10_000).map(|_| Point::new(200.0 * uniform(), 200.0 * uniform())).collect();
    let c = Candidates::at(&aps, Point::new(100.0, 100.0));
    let s = BranchAndBound.select(&c, 4, TOL).unwrap();
    assert!(valid(&c, &s.subset, 4));
    // the optimum uses near APs: all four within the 30 closest to the estimate
    let mut by_distance: Vec<usize> = (0..aps.len()).collect();
    by_distance.sort_by(|&a, &b| c.w[b].total_cmp(&c.w[a]));
    assert!(s.subset.iter().all(|i| by_distance[..30].contains(i)));
}
