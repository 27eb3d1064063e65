//! The edge server over one deployment's APs: P1.1 at an estimate, P2 for a set of reports,
//! and the subsets it draws at random. Its runs of a method (whole, or a
//! [`Session`](super::Session) driven one occasion at a time: [`EdgeServer::run`],
//! [`EdgeServer::session`]) start in `session.rs`.

use super::diagnostics::Diagnostics;
use super::map::HallMap;
use super::nlos::{self, Fit, Start};
use crate::error::Result;
use crate::estimation::{Estimate, Problem, WlsEstimator};
use crate::floor_plan::FloorPlan;
use crate::geometry::{Point, Sym2};
use crate::params::FirstSubset;
use crate::report::RangeReport;
use crate::selection::{Candidates, Selection, Selector, random_subset_attempts_with};
use crate::weights::WeightModel;
use rand::Rng;

/// The edge server: selection (P1.1) and fusion (P2) over range reports. A small value of
/// references (copied into each [`Session`](super::Session) it starts).
#[derive(Clone, Copy)]
pub struct EdgeServer<'a> {
    /// s_n, the AP positions, m.
    pub aps: &'a [Point],
    /// K.
    pub k: usize,
    /// Solver of P1.1.
    pub selector: &'a dyn Selector,
    /// Full-rank tolerance of eq. (13) (also used for the AP-collinearity test of random subsets).
    pub full_rank_tol: f64,
    /// Solver of P2.
    pub estimator: &'a WlsEstimator,
    /// The variances behind the weights of P1.1 and P2 ([`WeightModel::paper`] is the paper's).
    pub weights: WeightModel,
    /// ψ_n, the axis of each AP's array, rad (used when angles are measured; empty: all
    /// along x).
    pub axes: &'a [f64],
    /// How the map-aware options use the hall's floor plan, when the edge server is given one
    /// ([`EdgeServer::with_floor_plan`]).
    pub map_use: MapUse,
    /// The hall's floor plan, when the edge server is given one (docs/hall.md).
    pub map: Option<HallMap<'a>>,
    /// The WGDOP choice at this point is S^(0) (`selection.first = "truth"`): a bound that only
    /// a simulation can set (the engine, from the true position), never a method.
    pub oracle_start: Option<Point>,
}

/// What the edge server does with a floor plan (docs/hall.md), from the scenario.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MapUse {
    /// `selection.los_aware = "map"`.
    pub selection: bool,
    /// `estimator.nlos = "map" | "map_residual_test"`: the reports of APs predicted blocked at
    /// the estimate are set aside.
    pub exclusion: bool,
    /// `selection.first`.
    pub first: FirstSubset,
    /// h_AP and h_UT, m (the hall's; 0 without one).
    pub heights_m: (f64, f64),
}

impl<'a> EdgeServer<'a> {
    /// This edge server, given the hall's floor plan `plan` (the machines, never the target).
    pub fn with_floor_plan(self, plan: &'a FloorPlan) -> Self {
        let (ap_height_m, target_height_m) = self.map_use.heights_m;
        EdgeServer { map: Some(HallMap { plan, ap_height_m, target_height_m }), ..self }
    }

    /// This edge server with S^(0) the WGDOP choice at `truth` (`selection.first = "truth"`, a
    /// bound for studies).
    pub fn with_oracle_start(self, truth: Point) -> Self {
        EdgeServer { oracle_start: Some(truth), ..self }
    }

    /// P1.1 at `estimate`: the WGDOP-optimal K-subset, with one RB of pilots per AP.
    pub fn select(&self, estimate: Point) -> Result<Selection> {
        self.select_with_rbs(estimate, 1)
    }

    /// P1.1 at `estimate` with `rbs_per_ap` planned RBs of pilots per AP (which the weights of
    /// ToA and hybrid ranging depend on).
    pub fn select_with_rbs(&self, estimate: Point, rbs_per_ap: u32) -> Result<Selection> {
        let mut c = Candidates::default();
        self.candidates(estimate, rbs_per_ap, &mut c)?;
        self.selector.select(&c, self.k, self.full_rank_tol)
    }

    /// The selection terms of every AP at `estimate` with `rbs_per_ap` planned RBs.
    pub fn candidates(&self, estimate: Point, rbs_per_ap: u32, out: &mut Candidates) -> Result<()> {
        self.weights.candidates_with_axes(self.aps, self.axes, estimate, rbs_per_ap, out)
    }

    /// P2 for a set of reports (with their bearings when the weight model measures angles).
    pub fn localize(&self, reports: &[RangeReport], previous: Option<Point>) -> Result<Estimate> {
        self.weights.check_reports(reports)?;
        let (mut obs, mut bearings) = (Vec::with_capacity(reports.len()), Vec::new());
        let chi2_scale = self.weights.fill_observations(self.aps, reports, &mut obs, &mut bearings)?;
        let start = self.estimator.params.start;
        self.estimator.solve(&Problem { obs: &obs, start, previous, bearings: &bearings, chi2_scale })
    }

    /// P2 for a set of reports followed by the handling of blocked links the scenario asks for
    /// (`estimator.los_ratio_min`, `estimator.nlos`, and with a floor plan the map's exclusion
    /// when [`MapUse::exclusion`]): the estimate it ends with and the APs of the reports it set
    /// aside (none when no handling is asked for).
    pub fn fuse(&self, reports: &[RangeReport], previous: Option<Point>) -> Result<(Estimate, Vec<usize>)> {
        self.weights.check_reports(reports)?;
        let (mut obs, mut bearings) = (Vec::with_capacity(reports.len()), Vec::new());
        let chi2_scale = self.weights.fill_observations(self.aps, reports, &mut obs, &mut bearings)?;
        let params = &self.estimator.params;
        let start = params.start;
        let est =
            self.estimator.solve(&Problem { obs: &obs, start, previous, bearings: &bearings, chi2_scale })?;
        let map = self.map.filter(|_| self.map_use.exclusion);
        if !nlos::active(params) && map.is_none() {
            return Ok((est, Vec::new()));
        }
        let fit = Fit::new(self.estimator, &self.weights, reports, &obs, &bearings, chi2_scale)?;
        let aps = self.aps;
        let visible = |ap: usize, q: Point| map.is_none_or(|m| m.visible(aps[ap], q));
        let visible: Option<&dyn Fn(usize, Point) -> bool> =
            if map.is_some() { Some(&visible) } else { None };
        nlos::handle(params, &fit, reports, est, Start { kind: start, previous }, visible)
    }

    /// Puts the information `prior` (1/m²) into the candidates' relative units (or removes a
    /// prior left from an earlier selection).
    pub(super) fn apply_prior(&self, c: &mut Candidates, prior: Option<Sym2>, rbs_per_ap: u32) -> Result<()> {
        c.prior = match prior {
            None => None,
            Some(p) => {
                let unit = self.weights.unit_variance(c, rbs_per_ap)?;
                (unit > 0.0).then(|| p.scaled(unit))
            }
        };
        Ok(())
    }

    /// A uniformly random K-subset (Algorithm 1's S^(0), the benchmarks' subsets); the redraws
    /// of collinear subsets are counted in `diag`.
    pub(super) fn random_subset<R: Rng>(&self, rng: &mut R, diag: &mut Diagnostics) -> Result<Vec<usize>> {
        // with angles any subset locates the target; without, it must not be collinear
        let spread = self.weights.array.is_none();
        let (subset, attempts) =
            random_subset_attempts_with(self.aps, self.k, self.full_rank_tol, spread, rng)?;
        diag.collinear_redraws += attempts - 1;
        Ok(subset)
    }
}
