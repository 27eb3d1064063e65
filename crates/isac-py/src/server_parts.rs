//! What a Python edge server is made of, and what its sessions and trackers share: the
//! library's edge server of the scenario over the user's APs, in the coordinates of the feasible
//! region.

use isac::edge_server::{EdgeServer, ServerModel};
use isac::floor_plan::FloorPlan;
use isac::geometry::Point;
use isac_study::region::Region;

/// What an [`EdgeServer`] borrows, owned: the library's [`ServerModel`] of the scenario and the
/// APs, kept by the Python edge server and copied into each session it starts.
///
/// The estimator confines the target to [0, w] × [0, h] (the model's area): the library works in
/// the feasible region's own coordinates ([`Region::to_local`]), and the estimates come back
/// in the user's (ranges and selections do not change; with the region of a simulated world,
/// its corner is (0, 0) and nothing moves).
#[derive(Clone)]
pub(crate) struct ServerParts {
    pub(crate) model: ServerModel,
    /// s_n as the user gave them, m.
    pub(crate) aps: Vec<Point>,
    /// s_n − corner, m: what the library sees.
    pub(crate) local_aps: Vec<Point>,
    /// ψ_n, the arrays' axes, rad (angles measured; empty: all along x).
    pub(crate) axes: Vec<f64>,
    /// The feasible region of the target, m.
    pub(crate) region: Region,
    /// Where it came from (given, the scenario's area, around the APs).
    pub(crate) region_source: String,
    /// The hall's floor plan in the region's coordinates (`hall=`, docs/hall.md), when given.
    pub(crate) plan: Option<FloorPlan>,
}

impl ServerParts {
    pub(crate) fn server(&self) -> EdgeServer<'_> {
        let server = self.model.server(&self.local_aps, &self.axes);
        match &self.plan {
            Some(plan) => server.with_floor_plan(plan),
            None => server,
        }
    }

    /// A point of the library's frame in the user's.
    pub(crate) fn to_user(&self, p: Point) -> (f64, f64) {
        let q = self.region.from_local(p);
        (q.x, q.y)
    }

    /// A point of the user's frame in the library's.
    pub(crate) fn to_local(&self, p: Point) -> Point {
        self.region.to_local(p)
    }
}
