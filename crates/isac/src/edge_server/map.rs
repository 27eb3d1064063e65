//! The hall's floor plan at the edge server (docs/hall.md): a factory knows where its machines
//! stand, and the edge server may be given the boxes (never the target). From an estimate and
//! its covariance it predicts which APs see the target:
//!
//! - **map-aware selection** (`selection.los_aware = "map"`): each candidate's information is
//!   weighed by its predicted visibility, the share of the estimate and of the points of its
//!   1-σ and 2-σ ellipses, on free floor, from which the segment to the AP is clear
//!   ([`FloorPlan::visibility`]);
//! - **map-aware fusion** (`estimator.nlos = "map"`, `"map_residual_test"`): the reports of APs
//!   predicted blocked at the estimate are set aside and P2 solved again while the estimate
//!   moves (`nlos.rs`);
//! - **a first subset for coverage** (`selection.first = "coverage"`): before any estimate, the
//!   K APs that together see the most of the free floor ([`HallMap::coverage_subset`]).

use crate::floor_plan::FloorPlan;
use crate::geometry::{Point, Sym2};
use crate::selection::Candidates;
use crate::selection::spans_plane;
use crate::weights::MIN_LOS_PROBABILITY;

/// Points of the floor per side of the coverage grid at most ([`HallMap::coverage_subset`]).
pub const COVERAGE_GRID: u32 = 24;

/// The floor plan the edge server is given, with the heights it knows (the APs' mounting and
/// the target's class).
#[derive(Debug, Clone, Copy)]
pub struct HallMap<'a> {
    /// The boxes.
    pub plan: &'a FloorPlan,
    /// h_AP, m.
    pub ap_height_m: f64,
    /// h_UT, m.
    pub target_height_m: f64,
}

impl HallMap<'_> {
    /// The predicted visibility of the AP at `ap` from an estimate `q` with covariance `cov`
    /// (m²), in [0, 1] ([`FloorPlan::visibility`]).
    pub fn visibility(&self, ap: Point, q: Point, cov: Option<Sym2>) -> f64 {
        self.plan.visibility(ap, self.ap_height_m, q, self.target_height_m, cov)
    }

    /// The AP at `ap` sees a target at `q`.
    pub fn visible(&self, ap: Point, q: Point) -> bool {
        self.plan.clear(ap, self.ap_height_m, q, self.target_height_m)
    }

    /// Weighs the candidates' information (ranges and bearings) at `q` by their predicted
    /// visibility (at least [`MIN_LOS_PROBABILITY`], so that a subset of blocked APs still
    /// ranks by geometry).
    pub fn weigh(&self, c: &mut Candidates, aps: &[Point], q: Point, cov: Option<Sym2>) {
        for (n, &ap) in aps.iter().enumerate() {
            let v = self.visibility(ap, q, cov).max(MIN_LOS_PROBABILITY);
            for w in [c.w.get_mut(n), c.wb.get_mut(n)].into_iter().flatten() {
                *w *= v;
            }
        }
    }

    /// S^(0) for coverage: on a grid of at most [`COVERAGE_GRID`]² points of the free floor,
    /// the K APs chosen greedily (ties to the lower index) to maximise Σ_p min(c_p, m), c_p the
    /// chosen APs that see point p and m the reports a fix needs (3 ranges; 1 with bearings);
    /// `None` when the subset found is collinear (ranges alone) or there is no free floor.
    pub fn coverage_subset(&self, aps: &[Point], k: usize, angles: bool, tol: f64) -> Option<Vec<usize>> {
        let area = self.plan.area();
        let side = (area.width.max(area.height) / COVERAGE_GRID as f64).max(1e-9);
        let (gx, gy) =
            ((area.width / side).ceil().max(1.0) as u32, (area.height / side).ceil().max(1.0) as u32);
        let points: Vec<Point> = (0..gy)
            .flat_map(|j| {
                (0..gx).map(move |i| {
                    Point::new(
                        (i as f64 + 0.5) * area.width / gx as f64,
                        (j as f64 + 0.5) * area.height / gy as f64,
                    )
                })
            })
            .filter(|p| !self.plan.inside(*p, self.target_height_m))
            .collect();
        if points.is_empty() || k > aps.len() {
            return None;
        }
        let need: u32 = if angles { 1 } else { 3 };
        let seen: Vec<Vec<bool>> =
            aps.iter().map(|&ap| points.iter().map(|&p| self.visible(ap, p)).collect()).collect();
        let mut count = vec![0u32; points.len()];
        let mut chosen: Vec<usize> = Vec::with_capacity(k);
        for _ in 0..k {
            let gain = |n: usize| seen[n].iter().zip(&count).filter(|(s, c)| **s && **c < need).count();
            let best = (0..aps.len())
                .filter(|n| !chosen.contains(n))
                .max_by(|&a, &b| gain(a).cmp(&gain(b)).then(b.cmp(&a)))?;
            for (c, s) in count.iter_mut().zip(&seen[best]) {
                *c += u32::from(*s);
            }
            chosen.push(best);
        }
        chosen.sort_unstable();
        (angles || spans_plane(aps, &chosen, tol)).then_some(chosen)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::floor_plan::Machine;
    use crate::geometry::Area;

    #[test]
    fn coverage_picks_the_aps_that_see_the_hall() {
        // a hall cut in two by a wall of machines along x = 10: APs 0-2 stand in the left
        // half, APs 3-5 in the right, AP 6 behind a box in a corner that hides it from most
        // of the floor; with K = 3 and ranges alone the greedy choice puts three APs in one
        // half (each of those sees its half thrice) and never AP 6
        let plan = FloorPlan::new(
            Area::new(20.0, 10.0),
            10.0,
            vec![
                Machine::from_row([9.5, 0.0, 10.5, 10.0, 3.0]),
                Machine::from_row([0.0, 1.0, 2.0, 1.5, 3.0]),
                Machine::from_row([1.5, 0.0, 2.0, 1.0, 3.0]),
            ],
            "m",
        )
        .unwrap();
        let map = HallMap { plan: &plan, ap_height_m: 1.5, target_height_m: 1.5 };
        let aps = vec![
            Point::new(3.0, 2.0),
            Point::new(5.0, 8.0),
            Point::new(8.0, 4.0),
            Point::new(12.0, 2.0),
            Point::new(15.0, 8.0),
            Point::new(18.0, 4.0),
            Point::new(0.5, 0.5),
        ];
        let s = map.coverage_subset(&aps, 3, false, 1e-12).unwrap();
        assert!(s == vec![0, 1, 2] || s == vec![3, 4, 5], "{s:?}");
        // with bearings one AP a point suffices: one AP in each half
        let s = map.coverage_subset(&aps, 2, true, 1e-12).unwrap();
        assert!(s.iter().any(|&n| n < 3) && s.iter().any(|&n| (3..6).contains(&n)), "{s:?}");
        // the visibility weighting: the right-hand APs are blocked from a point on the left
        let mut c = Candidates::at(&aps, Point::new(5.0, 5.0));
        let before = c.w.clone();
        map.weigh(&mut c, &aps, Point::new(5.0, 5.0), None);
        assert!((3..6).all(|n| c.w[n] <= before[n] * 1e-9));
        assert!((0..3).all(|n| c.w[n] == before[n]));
    }
}
