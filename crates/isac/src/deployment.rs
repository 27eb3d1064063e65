//! Random drops of the APs, the target and the users (Section IV).

use crate::channel::inf::{Hall, Link};
use crate::error::{Error, Result};
use crate::floor_plan::FloorPlan;
use crate::geometry::Point;
use crate::params::{ApPlacement, ArrayOrientation, DeploymentParams};
use rand::{Rng, RngExt};
use std::sync::Arc;

/// Draws of a point of the floor that may fail (a machine there) before a drop gives up.
pub const MAX_DROP_ATTEMPTS: u32 = 100_000;

/// One random deployment: the world's ground truth.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Deployment {
    /// s_n, AP positions, m.
    pub aps: Vec<Point>,
    /// q, the true target position, m.
    pub target: Point,
    /// ψ_n, the axis of each AP's array, rad from x ([`Deployment::orient`]); empty means every
    /// axis along x. Known to the edge server as well as to the world (an AP knows how it is
    /// mounted).
    pub axes: Vec<f64>,
    /// The AP-target links of a factory hall (`channel.fading = "inf"`, docs/factory.md), one
    /// per AP, drawn per trial ([`Deployment::draw_links`]); empty otherwise. The world's truth:
    /// the edge server never sees them. In a hall with machines, each is the link in the state
    /// the geometry gives at the deployment's target.
    pub links: Vec<Link>,
    /// In a hall with machines: each link drawn in the other state (blocked for a link in LOS
    /// and the reverse), which a moving target's link takes when its segment crosses a machine's
    /// edge ([`Deployment::link_at`]); empty otherwise.
    pub other_links: Vec<Link>,
    /// The hall's machines (`channel.hall_layout` other than `"stochastic"`, docs/hall.md);
    /// `None` in a hall without machines.
    pub hall: Option<Arc<FloorPlan>>,
    /// The APs' and the target's antenna heights (h_AP, h_UT) in a hall with machines, m.
    pub heights_m: (f64, f64),
}

impl Deployment {
    /// Drops N APs and then the target uniformly in the area.
    pub fn random<R: Rng + ?Sized>(params: &DeploymentParams, rng: &mut R) -> Self {
        let aps = (0..params.n_aps).map(|_| uniform_point(params, rng)).collect();
        let target = uniform_point(params, rng);
        Deployment {
            aps,
            target,
            axes: Vec::new(),
            links: Vec::new(),
            other_links: Vec::new(),
            hall: None,
            heights_m: (0.0, 0.0),
        }
    }

    /// Drops N APs and then the target uniformly over the free floor of `plan` (rejecting the
    /// points where a machine stands: the APs' antennas at `h_ap`, the target's at `h_ut`, m,
    /// outside every box), or the APs on the machines' tops (`deployment.ap_placement =
    /// "machines"`: uniform over the footprints of the machines below the antenna). Errors name
    /// `parameter` (where the machines came from) when [`MAX_DROP_ATTEMPTS`] draws find no place.
    pub fn random_in_hall<R: Rng + ?Sized>(
        params: &DeploymentParams,
        plan: Arc<FloorPlan>,
        (h_ap, h_ut): (f64, f64),
        parameter: &str,
        rng: &mut R,
    ) -> Result<Self> {
        let mut drop = |ok: &dyn Fn(Point) -> bool, what: &str| -> Result<Point> {
            for _ in 0..MAX_DROP_ATTEMPTS {
                let p = uniform_point(params, rng);
                if ok(p) {
                    return Ok(p);
                }
            }
            Err(Error::invalid(
                parameter,
                format!("{} machines", plan.machines().len()),
                format!(
                    "{MAX_DROP_ATTEMPTS} random points of the floor found no place for {what}: no free floor left"
                ),
            ))
        };
        let on_floor = |p: Point| !plan.inside(p, h_ap);
        let on_machine = |p: Point| plan.top_at(p).is_some_and(|t| t < h_ap);
        let ap_ok: &dyn Fn(Point) -> bool = match params.ap_placement {
            ApPlacement::Floor => &on_floor,
            ApPlacement::Machines => &on_machine,
        };
        let what = match params.ap_placement {
            ApPlacement::Floor => "an AP",
            ApPlacement::Machines => "an AP on a machine below its antenna",
        };
        let aps = (0..params.n_aps).map(|_| drop(ap_ok, what)).collect::<Result<Vec<_>>>()?;
        let target = drop(&|p| !plan.inside(p, h_ut), "the target")?;
        Ok(Deployment {
            aps,
            target,
            axes: Vec::new(),
            links: Vec::new(),
            other_links: Vec::new(),
            hall: Some(plan),
            heights_m: (h_ap, h_ut),
        })
    }

    /// Whether AP `n` sees the target at `q` (m): the hall's segment test, always with no
    /// machines; `None` in a hall without machines (whose states are the links').
    pub fn los_at(&self, n: usize, q: Point) -> Option<bool> {
        let (h_ap, h_ut) = self.heights_m;
        self.hall.as_ref().map(|plan| plan.clear(self.aps[n], h_ap, q, h_ut))
    }

    /// The link of AP `n` to a target at `q`: in a hall with machines the one in the state the
    /// geometry gives there (the trial's link or its other), else the trial's.
    pub fn link_at(&self, n: usize, q: Point) -> Option<&Link> {
        let link = self.links.get(n)?;
        match self.los_at(n, q) {
            Some(los) if los != link.los => self.other_links.get(n),
            _ => Some(link),
        }
    }

    /// Turns the arrays as `params.array_orientation` says: ψ_n uniform in [0, 2π) from `rng`
    /// (a stream of its own, so that the positions drawn by [`Deployment::random`] do not
    /// change), or all along x.
    pub fn orient<R: Rng + ?Sized>(&mut self, params: &DeploymentParams, rng: &mut R) {
        self.axes = match params.array_orientation {
            ArrayOrientation::Random => {
                (0..self.aps.len()).map(|_| std::f64::consts::TAU * rng.random::<f64>()).collect()
            }
            ArrayOrientation::XAxis => vec![0.0; self.aps.len()],
        };
    }

    /// Draws the link of every AP to the target in `hall` from `rng` (a stream of its own, so
    /// that the positions and axes do not change).
    pub fn draw_links<R: Rng + ?Sized>(&mut self, hall: &Hall, rng: &mut R) {
        if self.hall.is_some() {
            // the state from geometry; the link in the other state too, for a moving target
            let (mut links, mut others) =
                (Vec::with_capacity(self.aps.len()), Vec::with_capacity(self.aps.len()));
            for n in 0..self.aps.len() {
                let los = self.los_at(n, self.target).unwrap_or(true);
                let d = self.range(n);
                links.push(hall.draw_link_in(los, d, rng));
                others.push(hall.draw_link_in(!los, d, rng));
            }
            self.links = links;
            self.other_links = others;
            return;
        }
        self.links = (0..self.aps.len()).map(|n| hall.draw_link(self.range(n), rng)).collect();
    }

    /// ψ_n of AP `n`, rad (0 when the arrays were not turned).
    pub fn axis(&self, n: usize) -> f64 {
        self.axes.get(n).copied().unwrap_or(0.0)
    }

    /// The true bearing of the target from AP `n`, rad in (−π, π].
    pub fn bearing(&self, n: usize) -> f64 {
        let v = self.target - self.aps[n];
        v.y.atan2(v.x)
    }

    /// True distance from AP `n` to the target, m.
    pub fn range(&self, n: usize) -> f64 {
        self.aps[n].distance(self.target)
    }
}

fn uniform_point<R: Rng + ?Sized>(params: &DeploymentParams, rng: &mut R) -> Point {
    Point::new(rng.random::<f64>() * params.area_width_m, rng.random::<f64>() * params.area_height_m)
}

/// Drops U users around every AP, uniformly (in area) in the annulus
/// `user_radius_min_m ≤ r ≤ user_radius_max_m` (Section IV).
pub fn drop_users<R: Rng + ?Sized>(aps: &[Point], params: &DeploymentParams, rng: &mut R) -> Vec<Vec<Point>> {
    let r0 = params.user_radius_min_m.powi(2);
    let r1 = params.user_radius_max_m.powi(2);
    aps.iter()
        .map(|&ap| {
            (0..params.users_per_ap)
                .map(|_| {
                    let r = (r0 + (r1 - r0) * rng.random::<f64>()).sqrt();
                    let phi = std::f64::consts::TAU * rng.random::<f64>();
                    ap + Point::new(r * phi.cos(), r * phi.sin())
                })
                .collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn drops_stay_in_the_area_and_annulus() {
        let p = DeploymentParams::default();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
        let d = Deployment::random(&p, &mut rng);
        assert_eq!(d.aps.len(), 40);
        assert!(d.aps.iter().chain([&d.target]).all(|q| p.area().contains(*q)));
        let users = drop_users(&d.aps, &p, &mut rng);
        for (ap, us) in d.aps.iter().zip(&users) {
            assert_eq!(us.len(), 5);
            for u in us {
                let r = u.distance(*ap);
                assert!((2.0 - 1e-12..=6.0 + 1e-12).contains(&r));
            }
        }
    }

    #[test]
    fn user_radii_are_uniform_in_area() {
        // P(r ≤ ρ) = (ρ² − r0²) / (r1² − r0²); at ρ = 4: (16 − 4) / 32 = 0.375.
        let p = DeploymentParams { users_per_ap: 20_000, ..Default::default() };
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let users = drop_users(&[Point::default()], &p, &mut rng);
        let inside = users[0].iter().filter(|u| u.norm() <= 4.0).count() as f64 / 20_000.0;
        // binomial std = sqrt(0.375·0.625/20000) = 0.0034; 5 sigma
        assert!((inside - 0.375).abs() < 0.017, "{inside}");
    }
}
