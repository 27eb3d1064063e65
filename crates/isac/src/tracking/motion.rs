//! How the target moves. Every model advances a [`Kinematics`] state by a time step `dt` (s)
//! inside the rectangular area [0, W] × [0, H] (m):
//!
//! - [`Motion::Static`]: it stands still (the paper's target);
//! - [`Motion::ConstantVelocity`]: the white-acceleration model, per axis
//!   (p, v)_{t+Δ} = (p + Δ v, v) + w, w ~ N(0, q·[[Δ³/3, Δ²/2], [Δ²/2, Δ]]) with q the
//!   acceleration PSD (m²/s³), drawn exactly (the 2×2 Cholesky factor of Q), starting at
//!   `speed_mps` in a uniform direction;
//! - [`Motion::Waypoints`]: straight legs between the given points at `speed_mps`, turning at
//!   each, back to the first after the last (a closed AGV route);
//! - [`Motion::RandomWaypoint`]: straight legs to waypoints drawn uniformly in the area, each at
//!   a speed uniform in [`speed_min_mps`, `speed_max_mps`].
//!
//! **The border reflects**: a position past a wall is mirrored back into the area and the
//! velocity component across it changes sign (so a constant-velocity target bounces; the
//! waypoint models never leave the area, their points being inside it).
//!
//! **Machines reflect** too, in a hall with machines (docs/hall.md; [`Trajectory::avoiding`]):
//! a constant-velocity step that ends inside a machine is mirrored back across the face it
//! crossed, the velocity component across that face reversed (a vehicle in the aisles); a
//! mirror that lands in another machine (a corner, overlapping boxes) keeps the position before
//! the step and reverses the whole velocity. The waypoint models follow their straight legs
//! (a route is the user's, through the aisles or not).

use crate::error::{Error, Result};
use crate::floor_plan::FloorPlan;
use crate::geometry::Point;
use crate::params::{MotionKind, TargetParams};
use rand::{Rng, RngExt};
use rand_distr::{Distribution, StandardNormal};
use std::sync::Arc;

/// The legs a waypoint model walks in one step at most (a guard against legs that take no
/// time; the scenario keeps the random waypoints' steps far below it).
pub const MAX_LEGS_PER_STEP: usize = 1_000_000;

/// The target's position (m) and velocity (m/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// Position, m.
    pub position: Point,
    /// Velocity (x, y), m/s.
    pub velocity: (f64, f64),
}

/// A motion model (module docs).
#[derive(Debug, Clone, PartialEq)]
pub enum Motion {
    /// The target stands still.
    Static,
    /// White-acceleration constant velocity.
    ConstantVelocity {
        /// The initial speed, m/s (direction uniform).
        speed_mps: f64,
        /// The acceleration PSD q, m²/s³.
        accel_psd: f64,
    },
    /// A closed route of waypoints at one speed.
    Waypoints {
        /// The route's points (at least one), inside the area, m.
        points: Vec<Point>,
        /// The speed along it, m/s.
        speed_mps: f64,
    },
    /// Random waypoints, uniform in the area.
    RandomWaypoint {
        /// The slowest leg's speed, m/s.
        speed_min_mps: f64,
        /// The fastest leg's speed, m/s.
        speed_max_mps: f64,
    },
}

impl Motion {
    /// The model of the `[target]` parameters (`target.speed_mps` is the random waypoints'
    /// fastest leg).
    pub fn from_params(p: &TargetParams) -> Motion {
        match p.motion {
            MotionKind::Static => Motion::Static,
            MotionKind::ConstantVelocity => {
                Motion::ConstantVelocity { speed_mps: p.speed_mps, accel_psd: p.accel_psd }
            }
            MotionKind::Waypoints => Motion::Waypoints {
                points: p.waypoints.iter().map(|w| Point::new(w[0], w[1])).collect(),
                speed_mps: p.speed_mps,
            },
            MotionKind::RandomWaypoint => {
                Motion::RandomWaypoint { speed_min_mps: p.speed_min_mps, speed_max_mps: p.speed_mps }
            }
        }
    }

    /// Checks the model against the area (W × H, m), naming the parameter at fault.
    pub fn validate(&self, width_m: f64, height_m: f64) -> Result<()> {
        let speed = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(name, v, "must be a finite speed >= 0"))
            }
        };
        match self {
            Motion::Static => Ok(()),
            Motion::ConstantVelocity { speed_mps, accel_psd } => {
                speed("target.speed_mps", *speed_mps)?;
                if !(accel_psd.is_finite() && *accel_psd >= 0.0) {
                    return Err(Error::invalid(
                        "target.accel_psd",
                        accel_psd,
                        "must be a finite PSD >= 0 (m^2/s^3)",
                    ));
                }
                Ok(())
            }
            Motion::Waypoints { points, speed_mps } => {
                speed("target.speed_mps", *speed_mps)?;
                if points.is_empty() {
                    return Err(Error::invalid(
                        "target.waypoints",
                        "[]",
                        "a route needs at least one waypoint",
                    ));
                }
                if let Some(p) = points
                    .iter()
                    .find(|p| !(0.0..=width_m).contains(&p.x) || !(0.0..=height_m).contains(&p.y))
                {
                    return Err(Error::invalid(
                        "target.waypoints",
                        format!("({}, {})", p.x, p.y),
                        format!("must lie in the area [0, {width_m}] x [0, {height_m}] m"),
                    ));
                }
                Ok(())
            }
            Motion::RandomWaypoint { speed_min_mps, speed_max_mps } => {
                speed("target.speed_min_mps", *speed_min_mps)?;
                speed("target.speed_mps", *speed_max_mps)?;
                if speed_max_mps < speed_min_mps || *speed_max_mps == 0.0 {
                    return Err(Error::invalid(
                        "target.speed_mps",
                        speed_max_mps,
                        format!("must be > 0 and >= target.speed_min_mps = {speed_min_mps}"),
                    ));
                }
                Ok(())
            }
        }
    }
}

/// One target moving by a [`Motion`] in the area [0, W] × [0, H].
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    motion: Motion,
    width_m: f64,
    height_m: f64,
    /// Where the target is and how fast it goes.
    pub state: Kinematics,
    /// The waypoint models' current goal: its point and the leg's speed.
    goal: Option<(Point, f64)>,
    /// The next route index of [`Motion::Waypoints`].
    next: usize,
    /// The time of one round of [`Motion::Waypoints`]' route (its length over its speed), s,
    /// when positive and finite.
    route_period: Option<f64>,
    /// The machines a constant-velocity target drives around, and its height (m).
    obstacles: Option<(Arc<FloorPlan>, f64)>,
}

impl Trajectory {
    /// A target at `start` moving by `motion` (validated against the area); the constant
    /// velocity model draws its initial direction from `rng`, the random waypoint model its
    /// first leg.
    pub fn new<R: Rng + ?Sized>(
        motion: Motion,
        start: Point,
        width_m: f64,
        height_m: f64,
        rng: &mut R,
    ) -> Result<Self> {
        motion.validate(width_m, height_m)?;
        let mut t = Trajectory {
            motion,
            width_m,
            height_m,
            state: Kinematics { position: start, velocity: (0.0, 0.0) },
            goal: None,
            next: 0,
            route_period: None,
            obstacles: None,
        };
        if let Motion::Waypoints { points, speed_mps } = &t.motion {
            let length: f64 =
                (0..points.len()).map(|i| points[i].distance(points[(i + 1) % points.len()])).sum();
            let period = length / speed_mps;
            t.route_period = (period.is_finite() && period > 0.0).then_some(period);
        }
        if let Motion::ConstantVelocity { speed_mps, .. } = t.motion {
            let heading = rng.random::<f64>() * std::f64::consts::TAU;
            t.state.velocity = (speed_mps * heading.cos(), speed_mps * heading.sin());
        }
        t.next_goal(rng);
        Ok(t)
    }

    /// This trajectory among the machines of `plan`, the target at `height_m` (m): a
    /// constant-velocity target reflects off them (module docs).
    pub fn avoiding(self, plan: Arc<FloorPlan>, height_m: f64) -> Self {
        Trajectory { obstacles: Some((plan, height_m)), ..self }
    }

    /// A step from `before` that ended inside a machine, mirrored back across the face it
    /// crossed (module docs).
    fn reflect_off_machines(&mut self, before: Point) {
        let Some((plan, h)) = &self.obstacles else { return };
        let s = &mut self.state;
        let p = s.position;
        if !plan.inside(p, *h) {
            return;
        }
        let Some(m) = plan.machines().iter().find(|m| m.contains(p, *h)) else { return };
        let (mut q, mut v) = (p, s.velocity);
        if before.x <= m.x_min || before.x >= m.x_max {
            let face = if before.x <= m.x_min { m.x_min } else { m.x_max };
            q.x = 2.0 * face - q.x;
            v.0 = -v.0;
        }
        if before.y <= m.y_min || before.y >= m.y_max {
            let face = if before.y <= m.y_min { m.y_min } else { m.y_max };
            q.y = 2.0 * face - q.y;
            v.1 = -v.1;
        }
        let area = crate::geometry::Area::new(self.width_m, self.height_m);
        if q == p || !area.contains(q) || plan.inside(q, *h) {
            (q, v) = (before, (-s.velocity.0, -s.velocity.1));
        }
        s.position = q;
        s.velocity = v;
    }

    /// Advances the target by `dt` seconds (≥ 0).
    pub fn advance<R: Rng + ?Sized>(&mut self, dt: f64, rng: &mut R) {
        match self.motion {
            Motion::Static => {}
            Motion::ConstantVelocity { accel_psd: q, .. } => {
                // the exact discretisation: the Cholesky factor of q·[[Δ³/3, Δ²/2], [Δ²/2, Δ]]
                let l11 = (q * dt.powi(3) / 3.0).sqrt();
                let l21 = (3.0 * q * dt).sqrt() / 2.0;
                let l22 = (q * dt).sqrt() / 2.0;
                let s = &mut self.state;
                let mut axis = |p: &mut f64, v: &mut f64| {
                    let (z1, z2): (f64, f64) = (StandardNormal.sample(rng), StandardNormal.sample(rng));
                    *p += dt * *v + l11 * z1;
                    *v += l21 * z1 + l22 * z2;
                };
                let before = s.position;
                let (mut vx, mut vy) = s.velocity;
                axis(&mut s.position.x, &mut vx);
                axis(&mut s.position.y, &mut vy);
                s.velocity = (vx, vy);
                self.reflect();
                self.reflect_off_machines(before);
            }
            Motion::Waypoints { .. } | Motion::RandomWaypoint { .. } => {
                let mut left = dt;
                // (legs of zero length or speed would loop for ever: a bounded number of turns;
                // the scenario bounds the random waypoints' legs per step far below it)
                for _ in 0..MAX_LEGS_PER_STEP {
                    let Some((goal, speed)) = self.goal else { break };
                    let p = self.state.position;
                    let (dx, dy) = (goal.x - p.x, goal.y - p.y);
                    let dist = dx.hypot(dy);
                    if speed <= 0.0 {
                        self.state.velocity = (0.0, 0.0);
                        break;
                    }
                    if dist > speed * left {
                        let f = speed * left / dist;
                        self.state.position = Point::new(p.x + f * dx, p.y + f * dy);
                        self.state.velocity = (speed * dx / dist, speed * dy / dist);
                        break;
                    }
                    left -= dist / speed;
                    self.state.position = goal;
                    self.next_goal(rng);
                    // at a waypoint of a closed route, each round of it takes its period and
                    // ends there again: only the rest of the time moves the target
                    if let Some(period) = self.route_period {
                        left = left.rem_euclid(period);
                    }
                    if left <= 0.0 {
                        break;
                    }
                }
            }
        }
    }

    fn next_goal<R: Rng + ?Sized>(&mut self, rng: &mut R) {
        self.goal = match &self.motion {
            Motion::Waypoints { points, speed_mps } => {
                let goal = points[self.next % points.len()];
                self.next = (self.next + 1) % points.len();
                Some((goal, *speed_mps))
            }
            Motion::RandomWaypoint { speed_min_mps, speed_max_mps } => {
                let goal =
                    Point::new(rng.random::<f64>() * self.width_m, rng.random::<f64>() * self.height_m);
                Some((goal, speed_min_mps + (speed_max_mps - speed_min_mps) * rng.random::<f64>()))
            }
            _ => None,
        };
    }

    /// Mirrors a position past a wall back into the area, reversing the velocity across it.
    fn reflect(&mut self) {
        let s = &mut self.state;
        reflect_axis(&mut s.position.x, &mut s.velocity.0, self.width_m);
        reflect_axis(&mut s.position.y, &mut s.velocity.1, self.height_m);
    }
}

/// The reflection of one coordinate `p` (m) with its velocity `v` in [0, `wall`]: a step that
/// crossed a wall or two is mirrored back directly; a longer one (a step across the area many
/// times) is folded exactly by the period 2·wall of the reflections, the triangle wave, whose
/// slope gives the velocity's sign.
fn reflect_axis(p: &mut f64, v: &mut f64, wall: f64) {
    for _ in 0..2 {
        if *p < 0.0 {
            *p = -*p;
            *v = -*v;
        } else if *p > wall {
            *p = 2.0 * wall - *p;
            *v = -*v;
        } else {
            return;
        }
    }
    if (0.0..=wall).contains(p) {
        return;
    }
    let m = p.rem_euclid(2.0 * wall);
    if m > wall {
        *p = 2.0 * wall - m;
        *v = -*v;
    } else {
        *p = m;
    }
    *p = p.clamp(0.0, wall);
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn rng(seed: u64) -> rand_xoshiro::Xoshiro256PlusPlus {
        rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed)
    }

    #[test]
    fn constant_velocity_increments_have_the_covariance_q() {
        // one step of Δ = 0.1 s from the area's centre (far from the walls), 20 000 draws:
        // the increments' covariance against q·[[Δ³/3, Δ²/2], [Δ²/2, Δ]], within 4 standard errors
        let (q, dt, n) = (2.0, 0.1, 20_000);
        let mut r = rng(3);
        let (mut spp, mut spv, mut svv) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let mut t = Trajectory::new(
                Motion::ConstantVelocity { speed_mps: 0.0, accel_psd: q },
                Point::new(500.0, 500.0),
                1000.0,
                1000.0,
                &mut r,
            )
            .unwrap();
            t.advance(dt, &mut r);
            let (p, v) = (t.state.position.x - 500.0, t.state.velocity.0);
            spp += p * p;
            spv += p * v;
            svv += v * v;
        }
        let n = n as f64;
        let expected = [q * dt.powi(3) / 3.0, q * dt * dt / 2.0, q * dt];
        for (est, var_x, var_y, e) in [
            (spp / n, expected[0], expected[0], expected[0]),
            (spv / n, expected[0], expected[2], expected[1]),
            (svv / n, expected[2], expected[2], expected[2]),
        ] {
            // var(xy) = var(x) var(y) + cov²
            let se = ((var_x * var_y + e * e) / n).sqrt();
            assert!((est - e).abs() < 4.0 * se, "{est} against {e} (SE {se})");
        }
    }

    #[test]
    fn the_border_reflects_and_routes_are_followed() {
        let mut r = rng(1);
        let mut t = Trajectory::new(
            Motion::ConstantVelocity { speed_mps: 3.0, accel_psd: 0.0 },
            Point::new(1.0, 5.0),
            10.0,
            10.0,
            &mut r,
        )
        .unwrap();
        t.state.velocity = (-3.0, 0.0);
        t.advance(1.0, &mut r);
        assert_eq!((t.state.position.x, t.state.velocity.0), (2.0, 3.0));
        // a square route at 1 m/s: after 2.5 s, half-way along the third leg's start
        let square =
            vec![Point::new(0.0, 0.0), Point::new(1.0, 0.0), Point::new(1.0, 1.0), Point::new(0.0, 1.0)];
        let mut t = Trajectory::new(
            Motion::Waypoints { points: square, speed_mps: 1.0 },
            Point::new(0.0, 0.0),
            2.0,
            2.0,
            &mut r,
        )
        .unwrap();
        t.advance(2.5, &mut r);
        let p = t.state.position;
        assert!((p.x - 0.5).abs() < 1e-12 && (p.y - 1.0).abs() < 1e-12, "{p:?}");
        assert_eq!(t.state.velocity, (-1.0, 0.0));
        // random waypoints stay inside
        let mut t = Trajectory::new(
            Motion::RandomWaypoint { speed_min_mps: 1.0, speed_max_mps: 10.0 },
            Point::new(5.0, 5.0),
            10.0,
            10.0,
            &mut r,
        )
        .unwrap();
        for _ in 0..1000 {
            t.advance(0.37, &mut r);
            let p = t.state.position;
            assert!((0.0..=10.0).contains(&p.x) && (0.0..=10.0).contains(&p.y));
        }
    }

    #[test]
    fn bad_motions_name_their_parameter() {
        let start = Point::new(1.0, 1.0);
        for (m, name) in [
            (Motion::ConstantVelocity { speed_mps: -1.0, accel_psd: 0.1 }, "target.speed_mps"),
            (Motion::ConstantVelocity { speed_mps: 1.0, accel_psd: f64::NAN }, "target.accel_psd"),
            (Motion::Waypoints { points: vec![], speed_mps: 1.0 }, "target.waypoints"),
            (Motion::Waypoints { points: vec![Point::new(20.0, 1.0)], speed_mps: 1.0 }, "target.waypoints"),
            (Motion::RandomWaypoint { speed_min_mps: 2.0, speed_max_mps: 1.0 }, "target.speed_mps"),
        ] {
            let e = Trajectory::new(m, start, 10.0, 10.0, &mut rng(0)).unwrap_err().to_string();
            assert!(e.contains(name), "{e}");
        }
    }
}
