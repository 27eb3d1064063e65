//! The edge server of a scenario: K, the selector of P1.1, the WLS estimator of P2 and the
//! weight model, built once from one validated [`Scenario`] and lent, with the APs of a
//! deployment, to an [`EdgeServer`]; and the checks of what a front end gives it from outside
//! (APs, axes, a planned RB count).

use super::server::{EdgeServer, MapUse};
use crate::error::{Error, Result};
use crate::estimation::WlsEstimator;
use crate::geometry::Point;
use crate::params::LosAware;
use crate::params::SelectorKind;
use crate::scenario::Scenario;
use crate::selection::selector;
use crate::weights::WeightModel;

/// What an edge server is made of for one scenario, owned: K, the selector of P1.1 and its
/// full-rank tolerance, the WLS estimator of P2 over the deployment area and the weight model,
/// all from one validated [`Scenario`]. [`ServerModel::server`] lends them, with the APs, to
/// an [`EdgeServer`]; build the model once and a server per deployment.
#[derive(Debug, Clone)]
pub struct ServerModel {
    /// K, subnetworks per occasion (`selection.k`).
    pub k: usize,
    /// The selector of P1.1 (`selection.selector`).
    pub selector: SelectorKind,
    /// Full-rank tolerance of eq. (13) (`selection.full_rank_rel_tol`).
    pub full_rank_tol: f64,
    /// The WLS estimator of P2 (`estimator.*`, over the deployment area).
    pub estimator: WlsEstimator,
    /// The variances behind the weights (`estimator.weights`, `sensing.ranging`, …).
    pub weights: WeightModel,
    /// What a floor plan given to its edge servers is used for (docs/hall.md).
    pub map_use: MapUse,
    /// The scenario it was built from (its frame and pilots check a planned RB count).
    scenario: Scenario,
}

impl ServerModel {
    /// The edge server of `scenario`, which is validated first (errors name the parameter).
    pub fn new(scenario: &Scenario) -> Result<ServerModel> {
        scenario.validate()?;
        Ok(ServerModel {
            k: scenario.selection.k,
            selector: scenario.selection.selector,
            full_rank_tol: scenario.selection.full_rank_rel_tol,
            estimator: WlsEstimator::new(scenario.estimator.clone(), scenario.deployment.area()),
            weights: WeightModel::new(scenario)?,
            map_use: MapUse {
                selection: scenario.selection.los_aware == LosAware::Map,
                exclusion: scenario.estimator.nlos.uses_map(),
                first: scenario.selection.first,
                heights_m: scenario.hall().map_or((0.0, 0.0), |h| (h.ap_height_m, h.target_height_m)),
            },
            scenario: scenario.clone(),
        })
    }

    /// The scenario the model was built from.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The edge server over the APs at `aps` whose arrays point along `axes` (rad; empty: all
    /// along x). [`ServerModel::check_aps`] checks them for data from outside.
    pub fn server<'a>(&'a self, aps: &'a [Point], axes: &'a [f64]) -> EdgeServer<'a> {
        EdgeServer {
            aps,
            k: self.k,
            selector: selector(self.selector),
            full_rank_tol: self.full_rank_tol,
            estimator: &self.estimator,
            weights: self.weights,
            axes,
            map_use: self.map_use,
            map: None,
            oracle_start: None,
        }
    }

    /// Checks APs given from outside: at least K of them, finite positions, one finite axis per
    /// AP (or none). Errors name `aps` or `axes`.
    pub fn check_aps(&self, aps: &[Point], axes: &[f64]) -> Result<()> {
        if aps.len() < self.k {
            return Err(Error::invalid(
                "aps",
                aps.len(),
                format!("K = {} APs sense per occasion: give at least K", self.k),
            ));
        }
        if let Some((i, p)) = aps.iter().enumerate().find(|(_, p)| !p.is_finite()) {
            return Err(Error::invalid(
                "aps",
                format!("({}, {})", p.x, p.y),
                format!("AP {i} is not finite"),
            ));
        }
        if !axes.is_empty() && axes.len() != aps.len() {
            return Err(Error::invalid(
                "axes",
                axes.len(),
                format!("give one axis per AP ({} APs) or none", aps.len()),
            ));
        }
        if let Some((i, a)) = axes.iter().enumerate().find(|(_, a)| !a.is_finite()) {
            return Err(Error::invalid("axes", a, format!("axis {i} is not finite")));
        }
        Ok(())
    }

    /// Checks a planned `rbs_per_ap`: K APs with that many RBs each fit one sensing period
    /// (F_S slots of N_RB RBs) and the pilot layout exists and fits the channel. Errors name
    /// `rbs_per_ap` (or the pilot parameter at fault).
    pub fn check_rbs_per_ap(&self, rbs_per_ap: u32) -> Result<()> {
        let f = &self.scenario.frame;
        let period_rbs = u64::from(f.slots_per_iteration) * u64::from(f.n_rb);
        let most = period_rbs / self.k as u64;
        if rbs_per_ap == 0 || u64::from(rbs_per_ap) > most {
            return Err(Error::invalid(
                "rbs_per_ap",
                rbs_per_ap,
                format!(
                    "must lie in 1..={most} (K = {} APs share the {} RBs of one sensing period)",
                    self.k, period_rbs
                ),
            ));
        }
        self.scenario.validate_pilots(rbs_per_ap)
    }
}
