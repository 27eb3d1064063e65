//! Plane geometry: points, the deployment area and symmetric 2×2 information matrices.

use serde::{Deserialize, Serialize};
use std::ops::{Add, Mul, Sub};

/// A point (or vector) of the plane, in metres.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    /// x coordinate, m.
    pub x: f64,
    /// y coordinate, m.
    pub y: f64,
}

impl Point {
    /// A point at (x, y), in metres.
    pub const fn new(x: f64, y: f64) -> Self {
        Point { x, y }
    }

    /// Euclidean norm, m. (`sqrt(x² + y²)`: plane coordinates here are far from overflow, and
    /// `hypot` costs several times more.)
    pub fn norm(self) -> f64 {
        self.norm_sq().sqrt()
    }

    /// Squared Euclidean norm, m².
    pub fn norm_sq(self) -> f64 {
        self.x * self.x + self.y * self.y
    }

    /// Euclidean distance to `other`, m.
    pub fn distance(self, other: Point) -> f64 {
        (self - other).norm()
    }

    /// Cross product `self × other` (z component), m².
    pub fn cross(self, other: Point) -> f64 {
        self.x * other.y - self.y * other.x
    }

    /// Dot product, m².
    pub fn dot(self, other: Point) -> f64 {
        self.x * other.x + self.y * other.y
    }

    /// Both coordinates are finite.
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }

    /// Centroid of a non-empty set of points; `None` when empty.
    pub fn centroid(points: impl IntoIterator<Item = Point>) -> Option<Point> {
        let mut n = 0usize;
        let mut sum = Point::default();
        for p in points {
            sum = sum + p;
            n += 1;
        }
        (n > 0).then(|| sum * (1.0 / n as f64))
    }
}

impl Add for Point {
    type Output = Point;
    fn add(self, o: Point) -> Point {
        Point::new(self.x + o.x, self.y + o.y)
    }
}

impl Sub for Point {
    type Output = Point;
    fn sub(self, o: Point) -> Point {
        Point::new(self.x - o.x, self.y - o.y)
    }
}

impl Mul<f64> for Point {
    type Output = Point;
    fn mul(self, s: f64) -> Point {
        Point::new(self.x * s, self.y * s)
    }
}

/// The rectangular deployment area `[0, width] × [0, height]`, in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Area {
    /// Width along x, m.
    pub width: f64,
    /// Height along y, m.
    pub height: f64,
}

impl Area {
    /// The area `[0, width] × [0, height]`.
    pub const fn new(width: f64, height: f64) -> Self {
        Area { width, height }
    }

    /// Centre of the area.
    pub fn centre(&self) -> Point {
        Point::new(self.width / 2.0, self.height / 2.0)
    }

    /// Whether `p` lies in the closed area.
    pub fn contains(&self, p: Point) -> bool {
        (0.0..=self.width).contains(&p.x) && (0.0..=self.height).contains(&p.y)
    }

    /// The nearest point of the area to `p` (non-finite coordinates map to the centre).
    pub fn clamp(&self, p: Point) -> Point {
        let c = self.centre();
        let x = if p.x.is_nan() { c.x } else { p.x.clamp(0.0, self.width) };
        let y = if p.y.is_nan() { c.y } else { p.y.clamp(0.0, self.height) };
        Point::new(x, y)
    }

    /// Centres of a `g × g` grid of cells covering the area (row by row, from the origin).
    pub fn grid(&self, g: u32) -> impl Iterator<Item = Point> + '_ {
        let g = g.max(1);
        let step_x = self.width / g as f64;
        let step_y = self.height / g as f64;
        (0..g).flat_map(move |j| {
            (0..g).map(move |i| Point::new((i as f64 + 0.5) * step_x, (j as f64 + 0.5) * step_y))
        })
    }
}

/// A symmetric 2×2 matrix `[[xx, xy], [xy, yy]]`, such as `Hᵀ W H` of eqs. (10) and (16).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sym2 {
    /// Entry (1,1).
    pub xx: f64,
    /// Entries (1,2) and (2,1).
    pub xy: f64,
    /// Entry (2,2).
    pub yy: f64,
}

impl Sym2 {
    /// Adds the rank-one term `w · u uᵀ`.
    pub fn add_rank_one(&mut self, w: f64, u: Point) {
        self.xx += w * u.x * u.x;
        self.xy += w * u.x * u.y;
        self.yy += w * u.y * u.y;
    }

    /// Adds `other` entry by entry.
    pub fn add(&mut self, other: &Sym2) {
        self.xx += other.xx;
        self.xy += other.xy;
        self.yy += other.yy;
    }

    /// The matrix times `a`.
    pub fn scaled(&self, a: f64) -> Sym2 {
        Sym2 { xx: a * self.xx, xy: a * self.xy, yy: a * self.yy }
    }

    /// Trace.
    pub fn trace(&self) -> f64 {
        self.xx + self.yy
    }

    /// vᵀ adj(S) v for v = (x, y): the determinant's increment per unit weight of the
    /// rank-one term v vᵀ, det(S + w v vᵀ) = det S + w vᵀ adj(S) v.
    #[inline]
    pub fn adjugate_form(&self, x: f64, y: f64) -> f64 {
        self.yy * x * x - 2.0 * self.xy * x * y + self.xx * y * y
    }

    /// Determinant computed from the entries (may suffer cancellation; see
    /// [`crate::selection`] for the cancellation-free Cauchy–Binet form).
    pub fn det(&self) -> f64 {
        self.xx * self.yy - self.xy * self.xy
    }

    /// Half the trace and the radius of the eigenvalues around it: λ = half ± radius.
    fn eigen_centre_radius(&self) -> (f64, f64) {
        let (a, b) = self.radius_legs();
        (0.5 * self.trace(), a.hypot(b))
    }

    /// The legs of the eigenvalues' radius: `radius = √(a² + b²)` with a = (xx − yy)/2, b = xy.
    fn radius_legs(&self) -> (f64, f64) {
        (0.5 * (self.xx - self.yy), self.xy)
    }

    /// Largest eigenvalue (cheap: in the branch-and-bound's inner loop). The radius is
    /// `√(a² + b²)` (within 2 ulp) where the squares can neither overflow nor lose bits to
    /// underflow, and `hypot` (within 1 ulp) elsewhere, which costs several times more.
    pub fn max_eigenvalue(&self) -> f64 {
        let (a, b) = self.radius_legs();
        let r2 = a * a + b * b;
        let radius = if r2 > 1e-290 && r2 < 1e290 { r2.sqrt() } else { a.hypot(b) };
        0.5 * self.trace() + radius
    }

    /// Eigenvalues (largest, smallest) and the angle of the first eigenvector from the x axis,
    /// radians.
    pub fn eigen(&self) -> (f64, f64, f64) {
        let (half, radius) = self.eigen_centre_radius();
        (half + radius, half - radius, 0.5 * (2.0 * self.xy).atan2(self.xx - self.yy))
    }

    /// Solves `self · x = b` given the determinant `det` (computed by the caller).
    pub fn solve_with_det(&self, b: Point, det: f64) -> Point {
        Point::new((self.yy * b.x - self.xy * b.y) / det, (self.xx * b.y - self.xy * b.x) / det)
    }

    /// The inverse given the determinant `det`.
    pub fn inverse_with_det(&self, det: f64) -> Sym2 {
        Sym2 { xx: self.yy / det, xy: -self.xy / det, yy: self.xx / det }
    }

    /// The inverse of a positive definite matrix (a covariance, an information); `None` when
    /// it is not positive definite.
    pub fn spd_inverse(&self) -> Option<Sym2> {
        let det = self.det();
        (det.is_finite() && det > 0.0 && self.xx > 0.0).then(|| self.inverse_with_det(det))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_algebra() {
        let a = Point::new(3.0, 4.0);
        assert_eq!(a.norm(), 5.0);
        assert_eq!(a.distance(Point::new(0.0, 0.0)), 5.0);
        assert_eq!(Point::new(1.0, 0.0).cross(Point::new(0.0, 1.0)), 1.0);
        assert_eq!(Point::centroid([a, Point::new(1.0, 2.0)]), Some(Point::new(2.0, 3.0)));
        assert_eq!(Point::centroid(std::iter::empty()), None);
    }

    #[test]
    fn area_clamp_and_grid() {
        let area = Area::new(200.0, 100.0);
        assert_eq!(area.clamp(Point::new(-5.0, 300.0)), Point::new(0.0, 100.0));
        assert_eq!(area.clamp(Point::new(f64::NAN, 1.0)), Point::new(100.0, 1.0));
        let g: Vec<_> = area.grid(2).collect();
        assert_eq!(
            g,
            vec![
                Point::new(50.0, 25.0),
                Point::new(150.0, 25.0),
                Point::new(50.0, 75.0),
                Point::new(150.0, 75.0)
            ]
        );
    }

    #[test]
    fn sym2_inverse_and_eigen() {
        let mut m = Sym2::default();
        m.add_rank_one(2.0, Point::new(1.0, 0.0));
        m.add_rank_one(1.0, Point::new(0.0, 1.0));
        assert_eq!(m.det(), 2.0);
        assert_eq!(m.max_eigenvalue(), 2.0);
        // outside the range where the squares are exact enough, hypot
        for scale in [1e-200, 1e-150, 1.0, 1e150, 1e200] {
            let big = Sym2 { xx: 3.0 * scale, xy: 2.0 * scale, yy: -scale };
            let expected = scale * (1.0 + 8f64.sqrt());
            assert!((big.max_eigenvalue() / expected - 1.0).abs() < 1e-15, "{scale:e}");
        }
        let x = m.solve_with_det(Point::new(2.0, 1.0), m.det());
        assert_eq!(x, Point::new(1.0, 1.0));
    }
}
