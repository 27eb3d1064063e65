//! Uniformly random full-rank subsets (iteration 0 of Algorithm 1 and Benchmarks 1-3).

use crate::error::{Error, Result};
use crate::geometry::{Point, Sym2};
use rand::Rng;

/// Draws tried before declaring that no non-collinear K-subset can be found.
pub const MAX_ATTEMPTS: u32 = 1000;

/// Whether the AP positions of `subset` span the plane (P1, eq. 9e: rank[s_j − s_i₀] = 2),
/// with the relative tolerance `tol` on det(scatter)/tr(scatter)².
pub fn spans_plane(aps: &[Point], subset: &[usize], tol: f64) -> bool {
    let Some(mean) = Point::centroid(subset.iter().map(|&i| aps[i])) else {
        return false;
    };
    let mut scatter = Sym2::default();
    let mut det = 0.0;
    for (a, &i) in subset.iter().enumerate() {
        let di = aps[i] - mean;
        for &j in &subset[..a] {
            det += di.cross(aps[j] - mean).powi(2);
        }
        scatter.add_rank_one(1.0, di);
    }
    det > tol * scatter.trace().powi(2)
}

/// A uniformly random K-subset (sorted) whose APs are not collinear, by rejection, together
/// with the number of draws it took.
pub fn random_subset_attempts<R: Rng + ?Sized>(
    aps: &[Point],
    k: usize,
    tol: f64,
    rng: &mut R,
) -> Result<(Vec<usize>, u32)> {
    random_subset_attempts_with(aps, k, tol, true, rng)
}

/// [`random_subset_attempts`], or with `spread = false` (angles measured: any subset locates
/// the target, K ≥ 1) one uniformly random K-subset in one draw.
pub fn random_subset_attempts_with<R: Rng + ?Sized>(
    aps: &[Point],
    k: usize,
    tol: f64,
    spread: bool,
    rng: &mut R,
) -> Result<(Vec<usize>, u32)> {
    if !spread {
        if k == 0 || k > aps.len() {
            return Err(Error::invalid("selection.k", k, format!("must lie in 1..={}", aps.len())));
        }
        let mut subset = rand::seq::index::sample(rng, aps.len(), k).into_vec();
        subset.sort_unstable();
        return Ok((subset, 1));
    }
    if k < 3 || k > aps.len() {
        return Err(Error::invalid("selection.k", k, format!("must lie in 3..={}", aps.len())));
    }
    for attempt in 1..=MAX_ATTEMPTS {
        let mut subset = rand::seq::index::sample(rng, aps.len(), k).into_vec();
        subset.sort_unstable();
        if spans_plane(aps, &subset, tol) {
            return Ok((subset, attempt));
        }
    }
    Err(Error::NoFeasibleSubset(format!(
        "{MAX_ATTEMPTS} random {k}-subsets of the {} APs were all collinear",
        aps.len()
    )))
}

/// A uniformly random non-collinear K-subset (sorted).
pub fn random_subset<R: Rng + ?Sized>(aps: &[Point], k: usize, tol: f64, rng: &mut R) -> Result<Vec<usize>> {
    random_subset_attempts(aps, k, tol, rng).map(|(s, _)| s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn collinear_positions_are_rejected() {
        let aps = [Point::new(0.0, 0.0), Point::new(1.0, 1.0), Point::new(5.0, 5.0), Point::new(0.0, 3.0)];
        assert!(!spans_plane(&aps, &[0, 1, 2], 1e-12));
        assert!(spans_plane(&aps, &[0, 1, 3], 1e-12));
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(0);
        for _ in 0..50 {
            let s = random_subset(&aps, 3, 1e-12, &mut rng).unwrap();
            assert!(s.contains(&3));
        }
        let line = [Point::new(0.0, 0.0), Point::new(1.0, 0.0), Point::new(2.0, 0.0)];
        assert!(matches!(random_subset(&line, 3, 1e-12, &mut rng), Err(Error::NoFeasibleSubset(_))));
    }

    #[test]
    fn subsets_are_uniform() {
        // every AP of 6 appears in a random 3-subset with probability 1/2
        let aps: Vec<Point> = (0..6).map(|i| Point::new(i as f64, (i * i) as f64)).collect();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
        let mut hits = [0u32; 6];
        let n = 20_000;
        for _ in 0..n {
            for i in random_subset(&aps, 3, 1e-12, &mut rng).unwrap() {
                hits[i] += 1;
            }
        }
        for h in hits {
            let p = h as f64 / n as f64;
            assert!((p - 0.5).abs() < 5.0 * (0.25 / n as f64).sqrt(), "{p}");
        }
    }
}
