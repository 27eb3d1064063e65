//! Random drops of the APs, the target and the users (Section IV).

use crate::channel::inf::{Hall, Link};
use crate::geometry::Point;
use crate::params::{ArrayOrientation, DeploymentParams};
use rand::{Rng, RngExt};

/// One random deployment: the world's ground truth.
#[derive(Debug, Clone, PartialEq)]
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
    /// the edge server never sees them.
    pub links: Vec<Link>,
}

impl Deployment {
    /// Drops N APs and then the target uniformly in the area.
    pub fn random<R: Rng + ?Sized>(params: &DeploymentParams, rng: &mut R) -> Self {
        let aps = (0..params.n_aps).map(|_| uniform_point(params, rng)).collect();
        let target = uniform_point(params, rng);
        Deployment { aps, target, axes: Vec::new(), links: Vec::new() }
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
