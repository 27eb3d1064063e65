//! A factory hall's floor plan (docs/hall.md): machines as axis-aligned boxes standing on the
//! floor, and the line of sight between two points of the hall. The world's hall
//! (`channel.hall_layout = "drawn"` or a user's plan) is one; the edge server may be given the
//! same boxes, as a factory's floor plan, to predict which APs see an estimate
//! (`selection.los_aware = "map"`, `estimator.nlos = "map"`): it never sees the target.
//!
//! A link is in line of sight when the 3-D segment from one antenna to the other meets no box
//! (the slab test per box, [`Machine::blocks`]); a uniform grid over the floor keeps the test to
//! the boxes near the segment's projection ([`FloorPlan::clear`]: a 2-D digital differential
//! analyser walks the cells the projection crosses, nearest first, and stops at the first box
//! hit).

use crate::error::{Error, Result};
use crate::geometry::{Area, Point, Sym2};

/// One machine: the box [x_min, x_max] × [y_min, y_max] × [0, height_m], m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Machine {
    /// Lower x edge, m.
    pub x_min: f64,
    /// Lower y edge, m.
    pub y_min: f64,
    /// Upper x edge, m.
    pub x_max: f64,
    /// Upper y edge, m.
    pub y_max: f64,
    /// Height above the floor, m.
    pub height_m: f64,
}

impl Machine {
    /// The machine of the corners (x_min, y_min), (x_max, y_max) and height `height_m`, m, as in
    /// a plan's rows `[x_min, y_min, x_max, y_max, height]`.
    pub fn from_row(row: [f64; 5]) -> Machine {
        Machine { x_min: row[0], y_min: row[1], x_max: row[2], y_max: row[3], height_m: row[4] }
    }

    /// `[x_min, y_min, x_max, y_max, height]`.
    pub fn row(&self) -> [f64; 5] {
        [self.x_min, self.y_min, self.x_max, self.y_max, self.height_m]
    }

    /// The footprint holds `p` (edges included).
    pub fn covers(&self, p: Point) -> bool {
        p.x >= self.x_min && p.x <= self.x_max && p.y >= self.y_min && p.y <= self.y_max
    }

    /// The point (`p`, height `z` m) is inside the box (faces included).
    pub fn contains(&self, p: Point, z: f64) -> bool {
        self.covers(p) && z >= 0.0 && z <= self.height_m
    }

    /// The segment from (`a`, `za`) to (`b`, `zb`) (m) runs through the box: the slab test,
    /// the parameter intervals of the three slabs overlapping over a positive length.
    pub fn blocks(&self, a: Point, za: f64, b: Point, zb: f64) -> bool {
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for (o, d, lo, hi) in [
            (a.x, b.x - a.x, self.x_min, self.x_max),
            (a.y, b.y - a.y, self.y_min, self.y_max),
            (za, zb - za, 0.0, self.height_m),
        ] {
            if d == 0.0 {
                if o < lo || o > hi {
                    return false;
                }
                continue;
            }
            let (u, v) = ((lo - o) / d, (hi - o) / d);
            let (u, v) = if u < v { (u, v) } else { (v, u) };
            t0 = t0.max(u);
            t1 = t1.min(v);
            if t0 >= t1 {
                return false;
            }
        }
        true
    }
}

/// The most cells the grid of a plan may have (a hall of a million machines gets cells of
/// several machines each).
pub const MAX_GRID_CELLS: usize = 1 << 22;

/// A hall's floor plan: its floor (the deployment area), its height and its machines, with a
/// uniform grid over the floor listing the machines each cell overlaps.
#[derive(Debug, Clone, PartialEq)]
pub struct FloorPlan {
    area: Area,
    ceiling_m: f64,
    machines: Vec<Machine>,
    cell_m: f64,
    nx: usize,
    ny: usize,
    /// Cell c's machines are `items[start[c]..start[c + 1]]`.
    start: Vec<u32>,
    items: Vec<u32>,
}

impl FloorPlan {
    /// The plan of `machines` on the floor `area` under a ceiling at `ceiling_m` (m). Each box
    /// must be finite, of positive width, depth and height, inside the floor and not above the
    /// ceiling; errors name `parameter` (where the boxes came from, e.g. `channel.machines`)
    /// and the box.
    pub fn new(area: Area, ceiling_m: f64, machines: Vec<Machine>, parameter: &str) -> Result<FloorPlan> {
        if machines.len() > u32::MAX as usize {
            return Err(Error::invalid(parameter, machines.len(), "too many machines"));
        }
        let slack = 1e-9 * area.width.max(area.height);
        for (i, m) in machines.iter().enumerate() {
            let row = m.row();
            let shown = format!("[{}, {}, {}, {}, {}]", row[0], row[1], row[2], row[3], row[4]);
            let bad = |why: String| Err(Error::invalid(parameter, &shown, format!("machine {i}: {why}")));
            if row.iter().any(|v| !v.is_finite()) {
                return bad("not finite".into());
            }
            if m.x_max <= m.x_min || m.y_max <= m.y_min || m.height_m <= 0.0 {
                return bad("needs x_min < x_max, y_min < y_max and a positive height".into());
            }
            if m.x_min < -slack
                || m.y_min < -slack
                || m.x_max > area.width + slack
                || m.y_max > area.height + slack
            {
                return bad(format!("outside the hall's floor [0, {}] × [0, {}] m", area.width, area.height));
            }
            if m.height_m > ceiling_m {
                return bad(format!("above the ceiling ({ceiling_m} m, channel.hall_height_m)"));
            }
        }
        // cells of about one machine's area each, at least a metre... unless the hall is small
        let n = machines.len().max(1) as f64;
        let mut cell_m = (area.width * area.height / n).sqrt().max(area.width.max(area.height) / 4096.0);
        loop {
            let nx = ((area.width / cell_m).ceil() as usize).max(1);
            let ny = ((area.height / cell_m).ceil() as usize).max(1);
            if nx.saturating_mul(ny) <= MAX_GRID_CELLS {
                let mut plan = FloorPlan {
                    area,
                    ceiling_m,
                    machines,
                    cell_m,
                    nx,
                    ny,
                    start: Vec::new(),
                    items: Vec::new(),
                };
                plan.index();
                return Ok(plan);
            }
            cell_m *= 2.0;
        }
    }

    /// Fills the grid's lists.
    fn index(&mut self) {
        let cells = self.nx * self.ny;
        let mut count = vec![0u32; cells + 1];
        for m in &self.machines {
            let (i0, i1, j0, j1) = self.cell_span(m);
            for j in j0..=j1 {
                for i in i0..=i1 {
                    count[j * self.nx + i + 1] += 1;
                }
            }
        }
        for c in 0..cells {
            count[c + 1] += count[c];
        }
        let mut fill = count.clone();
        let mut items = vec![0u32; count[cells] as usize];
        for (k, m) in self.machines.iter().enumerate() {
            let (i0, i1, j0, j1) = self.cell_span(m);
            for j in j0..=j1 {
                for i in i0..=i1 {
                    let c = j * self.nx + i;
                    items[fill[c] as usize] = k as u32;
                    fill[c] += 1;
                }
            }
        }
        self.start = count;
        self.items = items;
    }

    /// The cells (i0..=i1, j0..=j1) a machine's footprint overlaps.
    fn cell_span(&self, m: &Machine) -> (usize, usize, usize, usize) {
        let (a, b) = (self.cell_of(Point::new(m.x_min, m.y_min)), self.cell_of(Point::new(m.x_max, m.y_max)));
        (a.0, b.0, a.1, b.1)
    }

    /// The cell holding `p` (clamped to the grid).
    fn cell_of(&self, p: Point) -> (usize, usize) {
        let i = ((p.x / self.cell_m).floor().max(0.0) as usize).min(self.nx - 1);
        let j = ((p.y / self.cell_m).floor().max(0.0) as usize).min(self.ny - 1);
        (i, j)
    }

    fn cell_machines(&self, i: usize, j: usize) -> impl Iterator<Item = &Machine> {
        let c = j * self.nx + i;
        self.items[self.start[c] as usize..self.start[c + 1] as usize]
            .iter()
            .map(|&k| &self.machines[k as usize])
    }

    /// The machines.
    pub fn machines(&self) -> &[Machine] {
        &self.machines
    }

    /// The floor.
    pub fn area(&self) -> Area {
        self.area
    }

    /// The hall's height, m.
    pub fn ceiling_m(&self) -> f64 {
        self.ceiling_m
    }

    /// The point (`p`, height `z` m) is inside a machine.
    pub fn inside(&self, p: Point, z: f64) -> bool {
        let (i, j) = self.cell_of(p);
        self.cell_machines(i, j).any(|m| m.contains(p, z))
    }

    /// The highest machine whose footprint holds `p`, m (`None` on free floor).
    pub fn top_at(&self, p: Point) -> Option<f64> {
        let (i, j) = self.cell_of(p);
        self.cell_machines(i, j).filter(|m| m.covers(p)).map(|m| m.height_m).reduce(f64::max)
    }

    /// The segment from (`a`, height `za`) to (`b`, height `zb`), m, meets no machine: the
    /// cells its projection crosses are walked from `a` to `b`, each cell's machines tested
    /// ([`Machine::blocks`]) until one blocks.
    pub fn clear(&self, a: Point, za: f64, b: Point, zb: f64) -> bool {
        if self.machines.is_empty() {
            return true;
        }
        let (mut i, mut j) = self.cell_of(a);
        let (ie, je) = self.cell_of(b);
        let (dx, dy) = (b.x - a.x, b.y - a.y);
        let step_i: isize = if dx > 0.0 { 1 } else { -1 };
        let step_j: isize = if dy > 0.0 { 1 } else { -1 };
        let next_edge = |k: usize, step: isize| (k as f64 + if step > 0 { 1.0 } else { 0.0 }) * self.cell_m;
        let (mut t_x, delta_x) = if dx != 0.0 {
            ((next_edge(i, step_i) - a.x) / dx, self.cell_m / dx.abs())
        } else {
            (f64::INFINITY, f64::INFINITY)
        };
        let (mut t_y, delta_y) = if dy != 0.0 {
            ((next_edge(j, step_j) - a.y) / dy, self.cell_m / dy.abs())
        } else {
            (f64::INFINITY, f64::INFINITY)
        };
        for _ in 0..self.nx + self.ny + 2 {
            if self.cell_machines(i, j).any(|m| m.blocks(a, za, b, zb)) {
                return false;
            }
            if (i, j) == (ie, je) || t_x.min(t_y) > 1.0 {
                return true;
            }
            if t_x < t_y {
                let n = i as isize + step_i;
                if n < 0 || n >= self.nx as isize {
                    return true;
                }
                i = n as usize;
                t_x += delta_x;
            } else {
                let n = j as isize + step_j;
                if n < 0 || n >= self.ny as isize {
                    return true;
                }
                j = n as usize;
                t_y += delta_y;
            }
        }
        true
    }

    /// [`FloorPlan::clear`] by testing every machine (the reference of the grid's walk).
    pub fn clear_brute_force(&self, a: Point, za: f64, b: Point, zb: f64) -> bool {
        !self.machines.iter().any(|m| m.blocks(a, za, b, zb))
    }

    /// The share of the floor no machine covers, on a `g` × `g` grid of cell centres.
    pub fn free_share(&self, g: u32) -> f64 {
        let pts: Vec<Point> = self.area.grid(g).collect();
        pts.iter().filter(|p| self.top_at(**p).is_none()).count() as f64 / pts.len().max(1) as f64
    }

    /// The predicted visibility of an AP at (`ap`, height `h_ap`) from a target estimated at
    /// `q` (height `h_t`) with covariance `cov` (m²): the share of the points of
    /// [`visibility_points`] (the estimate and its 1-σ and 2-σ ellipses) on free floor from
    /// which the segment to the AP is clear; the estimate alone when no point of the ellipses
    /// is on free floor or the covariance is not usable.
    pub fn visibility(&self, ap: Point, h_ap: f64, q: Point, h_t: f64, cov: Option<Sym2>) -> f64 {
        let (mut seen, mut free) = (0u32, 0u32);
        for p in visibility_points(q, cov, &self.area) {
            if self.inside(p, h_t) {
                continue;
            }
            free += 1;
            seen += u32::from(self.clear(ap, h_ap, p, h_t));
        }
        if free == 0 {
            return f64::from(u8::from(self.clear(ap, h_ap, q, h_t)));
        }
        f64::from(seen) / f64::from(free)
    }
}

/// Points per ellipse in [`visibility_points`].
pub const ELLIPSE_POINTS: usize = 8;

/// The estimate `q` and [`ELLIPSE_POINTS`] points on each of its covariance's 1-σ and 2-σ
/// ellipses (clamped to the floor); `q` alone without a finite, positive-definite `cov`.
pub fn visibility_points(q: Point, cov: Option<Sym2>, area: &Area) -> Vec<Point> {
    let mut out = vec![q];
    let Some(c) = cov.filter(|c| c.det() > 0.0 && c.xx > 0.0 && c.xx.is_finite() && c.yy.is_finite()) else {
        return out;
    };
    // the Cholesky factor L of C: q + s·L·(cos φ, sin φ) runs over the s-σ ellipse
    let l11 = c.xx.sqrt();
    let l21 = c.xy / l11;
    let l22 = (c.yy - l21 * l21).max(0.0).sqrt();
    for s in [1.0, 2.0] {
        for k in 0..ELLIPSE_POINTS {
            let phi = std::f64::consts::TAU * k as f64 / ELLIPSE_POINTS as f64;
            let (u, v) = (phi.cos(), phi.sin());
            out.push(area.clamp(Point::new(q.x + s * l11 * u, q.y + s * (l21 * u + l22 * v))));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn plan(machines: Vec<Machine>) -> FloorPlan {
        FloorPlan::new(Area::new(20.0, 10.0), 10.0, machines, "channel.machines").unwrap()
    }

    #[test]
    fn a_box_between_two_points_blocks_and_one_beside_it_does_not() {
        let m = Machine::from_row([9.0, 4.0, 11.0, 6.0, 2.0]);
        let (a, b) = (Point::new(1.0, 5.0), Point::new(19.0, 5.0));
        assert!(m.blocks(a, 1.5, b, 1.5));
        // over it: both ends above its height
        assert!(!m.blocks(a, 2.5, b, 2.5));
        // a high end: the segment from 8 m down to 1.5 m crosses x = 9..11 at heights
        // 8 − 6.5·(8..10)/18 = 5.1..4.4 m, above the box
        assert!(!m.blocks(a, 8.0, b, 1.5));
        // ... and a box 6 m high blocks it
        assert!(Machine { height_m: 6.0, ..m }.blocks(a, 8.0, b, 1.5));
        // beside the segment, and a segment that stops short of the box
        assert!(!m.blocks(Point::new(1.0, 7.0), 1.5, Point::new(19.0, 7.0), 1.5));
        assert!(!m.blocks(a, 1.5, Point::new(8.9, 5.0), 1.5));
        // axis-parallel vertical segment through the box's footprint
        assert!(m.blocks(Point::new(10.0, 5.0), 1.0, Point::new(10.0, 5.0), 3.0));
        let p = plan(vec![m]);
        assert!(!p.clear(a, 1.5, b, 1.5) && p.clear(a, 2.5, b, 2.5));
        assert!(p.inside(Point::new(10.0, 5.0), 1.0) && !p.inside(Point::new(10.0, 5.0), 2.1));
        assert_eq!(p.top_at(Point::new(10.0, 5.0)), Some(2.0));
        assert_eq!(p.top_at(Point::new(1.0, 5.0)), None);
    }

    #[test]
    fn the_grid_walk_agrees_with_testing_every_box() {
        // random plans of many small boxes and random segments, low and high ends
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(5);
        let area = Area::new(120.0, 60.0);
        let (mut blocked, mut tested) = (0, 0);
        for trial in 0..20 {
            let n = 50 + 100 * trial;
            let side = 0.5 + 3.0 * rng.random::<f64>();
            let machines: Vec<Machine> = (0..n)
                .map(|_| {
                    let (x, y) = (rng.random::<f64>() * (120.0 - side), rng.random::<f64>() * (60.0 - side));
                    Machine::from_row([
                        x,
                        y,
                        x + side,
                        (y + side * (0.5 + rng.random::<f64>())).min(60.0),
                        1.0 + 5.0 * rng.random::<f64>(),
                    ])
                })
                .collect();
            let p = FloorPlan::new(area, 10.0, machines, "m").unwrap();
            for _ in 0..500 {
                let a = Point::new(rng.random::<f64>() * 120.0, rng.random::<f64>() * 60.0);
                let b = Point::new(rng.random::<f64>() * 120.0, rng.random::<f64>() * 60.0);
                let (za, zb) = (if rng.random::<bool>() { 1.5 } else { 8.0 }, 1.5);
                let (fast, slow) = (p.clear(a, za, b, zb), p.clear_brute_force(a, za, b, zb));
                assert_eq!(fast, slow, "trial {trial}: {a:?} {za} → {b:?}");
                blocked += u32::from(!slow);
                tested += 1;
                // axis-parallel segments too
                let c = Point::new(b.x, a.y);
                assert_eq!(p.clear(a, za, c, zb), p.clear_brute_force(a, za, c, zb));
            }
        }
        // both outcomes were exercised
        assert!(blocked > tested / 10 && blocked < tested * 9 / 10, "{blocked} of {tested} blocked");
    }

    #[test]
    fn bad_boxes_are_refused_by_name() {
        let area = Area::new(20.0, 10.0);
        for (row, why) in [
            ([-1.0, 0.0, 2.0, 2.0, 1.0], "outside"),
            ([0.0, 0.0, 21.0, 2.0, 1.0], "outside"),
            ([0.0, 0.0, 2.0, 2.0, 11.0], "ceiling"),
            ([2.0, 0.0, 1.0, 2.0, 1.0], "x_min < x_max"),
            ([0.0, 0.0, 2.0, 2.0, 0.0], "positive height"),
            ([0.0, 0.0, f64::NAN, 2.0, 1.0], "not finite"),
        ] {
            let e = FloorPlan::new(area, 10.0, vec![Machine::from_row(row)], "channel.machines").unwrap_err();
            let s = e.to_string();
            assert!(s.contains("channel.machines") && s.contains(why), "{row:?}: {s}");
            assert!(e.is_bad_input());
        }
    }

    #[test]
    fn visibility_is_the_share_of_the_ellipse_that_sees_the_ap() {
        // a wall of a box along y = 5 from x = 0 to 10: an AP at (5, 9) sees the points above
        // it; an estimate at (5, 5.5) with σ = 1 m in y has part of its ellipse behind it
        let p = plan(vec![Machine::from_row([0.0, 4.0, 10.0, 5.0, 3.0])]);
        let ap = Point::new(5.0, 9.0);
        assert_eq!(p.visibility(ap, 1.5, Point::new(5.0, 8.0), 1.5, None), 1.0);
        assert_eq!(p.visibility(ap, 1.5, Point::new(5.0, 2.0), 1.5, None), 0.0);
        let cov = Sym2 { xx: 0.01, xy: 0.0, yy: 4.0 };
        let v = p.visibility(ap, 1.5, Point::new(5.0, 5.5), 1.5, Some(cov));
        assert!(v > 0.3 && v < 0.9, "{v}");
        // an AP above the wall sees over it, but for the points just behind it
        let (low, high) = (
            p.visibility(ap, 1.5, Point::new(5.0, 2.0), 1.5, Some(cov)),
            p.visibility(ap, 8.0, Point::new(5.0, 2.0), 1.5, Some(cov)),
        );
        assert!(low < 0.2 && high > 0.5 && high < 1.0, "{low} {high}");
    }
}
