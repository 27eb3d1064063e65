//! The feasible region of a target at an edge server given APs from outside (`isac localize`,
//! Python's `EdgeServer`): a rectangle the user gives, the scenario's area, or the APs'
//! bounding box widened; and the shift into the region's own coordinates, in which the WLS
//! estimator confines the target to [0, w] × [0, h].

use crate::{Result, bail};
use isac::geometry::Point;
use isac::scenario::Scenario;
use serde::{Deserialize, Serialize};

/// Longest range a report may give, and the largest coordinate of an AP or a region, m.
pub const MAX_RANGE_M: f64 = 1e9;

/// An axis-aligned rectangle of the plane, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    /// Smallest x, m.
    pub x_min: f64,
    /// Largest x, m.
    pub x_max: f64,
    /// Smallest y, m.
    pub y_min: f64,
    /// Largest y, m.
    pub y_max: f64,
}

impl Region {
    /// The APs' bounding box widened on every side by its diagonal (at least 1 m), and that
    /// margin, m: a target the APs can range lies within it unless it is farther from all of
    /// them than they are from each other.
    pub fn around(aps: &[Point]) -> (Region, f64) {
        let (mut x0, mut x1, mut y0, mut y1) =
            (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for p in aps {
            (x0, x1, y0, y1) = (x0.min(p.x), x1.max(p.x), y0.min(p.y), y1.max(p.y));
        }
        let margin = (x1 - x0).hypot(y1 - y0).max(1.0);
        (Region { x_min: x0 - margin, x_max: x1 + margin, y_min: y0 - margin, y_max: y1 + margin }, margin)
    }

    /// Checks that the region is a finite rectangle of positive size, naming `region`.
    pub fn check(&self) -> Result<()> {
        let r = self;
        let finite =
            [r.x_min, r.x_max, r.y_min, r.y_max].iter().all(|v| v.is_finite() && v.abs() <= MAX_RANGE_M);
        if !finite || r.x_min >= r.x_max || r.y_min >= r.y_max {
            bail!(
                "invalid parameter `region` = [{}, {}] × [{}, {}] m: needs finite x_min < x_max and y_min < y_max \
                 within ±{MAX_RANGE_M:e} m",
                r.x_min,
                r.x_max,
                r.y_min,
                r.y_max
            );
        }
        Ok(())
    }

    /// The farthest point of the region from `p`, m.
    pub fn farthest_from(&self, p: Point) -> f64 {
        let dx = (p.x - self.x_min).abs().max((p.x - self.x_max).abs());
        let dy = (p.y - self.y_min).abs().max((p.y - self.y_max).abs());
        dx.hypot(dy)
    }

    /// Its corner (x_min, y_min), m.
    pub fn corner(&self) -> Point {
        Point::new(self.x_min, self.y_min)
    }

    /// `p` (m) in the region's own coordinates, its corner at the origin: what the edge server's
    /// estimator sees, which confines the target to [0, w] × [0, h] (ranges do not change).
    pub fn to_local(&self, p: Point) -> Point {
        Point::new(p.x - self.x_min, p.y - self.y_min)
    }

    /// `p` (m) in the region's own coordinates ([`Region::to_local`]) back in the plane's.
    pub fn from_local(&self, p: Point) -> Point {
        Point::new(p.x + self.x_min, p.y + self.y_min)
    }

    /// `scenario` with the region's width and height as its deployment area: the scenario of
    /// an edge server that works in the region's own coordinates ([`Region::to_local`]).
    pub fn local_scenario(&self, scenario: &Scenario) -> Scenario {
        let mut local = scenario.clone();
        local.deployment.area_width_m = self.x_max - self.x_min;
        local.deployment.area_height_m = self.y_max - self.y_min;
        local
    }

    /// Whether `p` lies on the region's boundary (within a millionth of its diagonal).
    pub fn on_boundary(&self, p: Point) -> bool {
        let eps = 1e-6 * (self.x_max - self.x_min).hypot(self.y_max - self.y_min);
        (p.x - self.x_min).abs() <= eps
            || (p.x - self.x_max).abs() <= eps
            || (p.y - self.y_min).abs() <= eps
            || (p.y - self.y_max).abs() <= eps
    }
}

/// The feasible region of a target ranged by `aps`, and where it came from: `given` (checked),
/// else the scenario's deployment area when `overrides` set it, else the APs' bounding box
/// widened by its diagonal ([`Region::around`]), never the simulation's default area.
pub fn feasible_region(
    given: Option<Region>,
    overrides: &toml::Table,
    scenario: &Scenario,
    aps: &[Point],
) -> Result<(Region, String)> {
    let given_area = ["area_width_m", "area_height_m"].iter().any(|key| {
        overrides.get("deployment").and_then(|d| d.as_table()).is_some_and(|d| d.contains_key(*key))
    });
    Ok(match given {
        Some(r) => {
            r.check()?;
            (r, "given".to_string())
        }
        None if given_area => {
            let d = &scenario.deployment;
            (
                Region { x_min: 0.0, x_max: d.area_width_m, y_min: 0.0, y_max: d.area_height_m },
                "the scenario's deployment area".to_string(),
            )
        }
        None if aps.is_empty() => bail!("no APs: `aps` must list the APs that may report"),
        None => {
            let (r, margin) = Region::around(aps);
            (r, format!("the APs' bounding box widened by its diagonal, {margin:.1} m, on every side"))
        }
    })
}
