//! The machines of a drawn hall (`channel.hall_layout = "drawn"`, docs/hall.md): a Boolean
//! model of boxes. Square footprints of side a (`channel.machine_size_m`, default the clutter
//! size d_c) and height h_c, axis-aligned, their centres a homogeneous Poisson process of
//! intensity λ = −ln(1 − r)/a² per m² (overlaps allowed), so that a fraction 1 − e^{−λa²} = r
//! of the floor is covered. Centres are drawn over the floor grown by a/2 on every side and
//! the boxes clipped to the floor, so that the coverage is the same at the walls as inside.
//!
//! The law of a link's line of sight that this implies (docs/hall.md): a low link of
//! horizontal length d at angle θ to the axes is clear when no centre lies in the segment's
//! dilation by the square (area a² + d·a·(|cos θ| + |sin θ|)), given that its two ends are on
//! free floor (no centre within a/2 of either end, the union of two squares):
//! P_LOS(d, θ) = exp(−λ·(d·a·(|cos θ| + |sin θ|) − a² + A_∩(d, θ))), A_∩ the two end squares'
//! overlap; 1 at d = 0, and at long range the average over θ decays like exp(−(4/π)·λ·a·d):
//! faster than TR 38.901's exp(−d/k), k = −d_c/ln(1 − r), by 4/π for a = d_c, and as fast for
//! a = 4·d_c/π. Heights: only the part of a link below h_c can be blocked (high APs see over
//! the machines near them), the share (h_c − h_UT)/(h_AP − h_UT) of its length, the TR's scaling.

use crate::floor_plan::Machine;
use crate::geometry::Area;
use rand::{Rng, RngExt};
use rand_distr::{Distribution, Poisson};

/// The most machines a drawn hall may hold (a 300 × 150 m hall in the dense clutter of
/// TR 38.901 holds about 10,000).
pub const MAX_DRAWN_MACHINES: f64 = 5e6;

/// The Boolean model of a drawn hall: boxes of side `size_m` and height `height_m` (m) covering
/// a share `density` of the floor `area` in the mean.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MachineModel {
    /// The floor.
    pub area: Area,
    /// r, the share of the floor covered, in [0, 1).
    pub density: f64,
    /// a, the side of a footprint, m.
    pub size_m: f64,
    /// h_c, m.
    pub height_m: f64,
}

impl MachineModel {
    /// λ = −ln(1 − r)/a², centres per m².
    pub fn intensity(&self) -> f64 {
        -(1.0 - self.density).ln() / (self.size_m * self.size_m)
    }

    /// The mean number of centres drawn (over the grown floor).
    pub fn mean_count(&self) -> f64 {
        let a = self.size_m;
        self.intensity() * (self.area.width + a) * (self.area.height + a)
    }

    /// One hall's machines.
    pub fn draw<R: Rng + ?Sized>(&self, rng: &mut R) -> Vec<Machine> {
        let mean = self.mean_count();
        if mean <= 0.0 || self.density <= 0.0 {
            return Vec::new();
        }
        let n = Poisson::new(mean).map_or(0.0, |p| p.sample(rng)) as usize;
        let (a, w, h) = (self.size_m, self.area.width, self.area.height);
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            let cx = -a / 2.0 + rng.random::<f64>() * (w + a);
            let cy = -a / 2.0 + rng.random::<f64>() * (h + a);
            let m = Machine {
                x_min: (cx - a / 2.0).max(0.0),
                y_min: (cy - a / 2.0).max(0.0),
                x_max: (cx + a / 2.0).min(w),
                y_max: (cy + a / 2.0).min(h),
                height_m: self.height_m,
            };
            if m.x_max > m.x_min && m.y_max > m.y_min {
                out.push(m);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::floor_plan::FloorPlan;
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn drawn_halls_cover_the_share_r_of_the_floor() {
        // the covered share of a 100 × 100 grid, averaged over 40 halls, against r; its
        // standard error from the spread between halls
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
        for (r, a) in [(0.2, 10.0), (0.6, 2.0), (0.4, 5.0)] {
            let model = MachineModel { area: Area::new(120.0, 60.0), density: r, size_m: a, height_m: 2.0 };
            let shares: Vec<f64> = (0..40)
                .map(|_| {
                    let plan = FloorPlan::new(model.area, 10.0, model.draw(&mut rng), "m").unwrap();
                    1.0 - plan.free_share(100)
                })
                .collect();
            let n = shares.len() as f64;
            let mean = shares.iter().sum::<f64>() / n;
            let sd = (shares.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            println!("r = {r}, a = {a}: covered {mean:.4} ± {:.4}", sd / n.sqrt());
            assert!((mean - r).abs() < 4.0 * sd / n.sqrt() + 0.002, "r = {r}: {mean}");
        }
    }
}
