//! Deployment parameters: the N subnetworks (APs), the target and the users (Section IV),
//! and the geometry of the APs' receive arrays (docs/angles.md).

use super::MAX_APS;
use crate::error::{Error, Result, check};
use crate::geometry::Area;
use serde::{Deserialize, Serialize};

/// Deployment of the N subnetworks (APs), the target and the users (Section IV).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DeploymentParams {
    /// N, number of subnetworks (APs). Paper: 40.
    pub n_aps: usize,
    /// Width of the square deployment area, m. Paper: 200.
    pub area_width_m: f64,
    /// Height of the deployment area, m. Paper: 200.
    pub area_height_m: f64,
    /// U, users per subnetwork. Paper: 5.
    pub users_per_ap: usize,
    /// Inner radius of the annulus where each AP's users are dropped, m. Paper: 2.
    pub user_radius_min_m: f64,
    /// Outer radius of the users' annulus, m. Paper: 6.
    pub user_radius_max_m: f64,
    /// Geometry of each AP's M receive antennas (docs/angles.md). It matters only when angles
    /// are measured (`sensing.ranging = "rss_aoa" | "toa_aoa"`).
    pub array: ArrayKind,
    /// How the array of each AP is turned: a uniformly random axis per AP (drawn from a
    /// stream of its own, so the positions of today's deployments do not change), or every
    /// axis along x.
    pub array_orientation: ArrayOrientation,
    /// The APs' height above the floor, m, under `channel.fading = "inf"` (default: the
    /// sub-scenario's, 1.5 for low and 8 for high APs). Ranges are then 3-D.
    pub ap_height_m: Option<f64>,
    /// The target's height above the floor, m, under `channel.fading = "inf"` (default 1.5).
    pub target_height_m: Option<f64>,
    /// Where the APs stand in a hall with machines (`channel.hall_layout` other than
    /// `"stochastic"`, docs/hall.md): on free floor (no antenna inside a machine; high APs
    /// anywhere above the machines), or on the machines' tops (subnetworks mounted on machines;
    /// the antenna at `ap_height_m` must clear the machine it stands on).
    pub ap_placement: ApPlacement,
}

/// Where the APs of a hall with machines stand.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ApPlacement {
    /// Uniform over the floor, outside every machine.
    #[default]
    Floor,
    /// Uniform over the machines' footprints whose tops are below the antenna.
    Machines,
}

impl ApPlacement {
    /// Lower-case name, as in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            ApPlacement::Floor => "floor",
            ApPlacement::Machines => "machines",
        }
    }
}

/// The receive array of every AP (docs/angles.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArrayKind {
    /// Uniform linear array, λ/2 spacing: direction cos φ from its axis, mirror-ambiguous.
    Ula,
    /// Uniform circular array (M ≥ 3), neighbours λ/2 apart: no mirror.
    Uca,
}

impl ArrayKind {
    /// Lower-case name, as in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            ArrayKind::Ula => "ula",
            ArrayKind::Uca => "uca",
        }
    }
}

/// The orientation of the APs' arrays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ArrayOrientation {
    /// ψ_n uniform in [0, 2π), independent across APs and trials.
    Random,
    /// ψ_n = 0 for every AP.
    XAxis,
}

impl Default for DeploymentParams {
    fn default() -> Self {
        DeploymentParams {
            n_aps: 40,
            area_width_m: 200.0,
            area_height_m: 200.0,
            users_per_ap: 5,
            user_radius_min_m: 2.0,
            user_radius_max_m: 6.0,
            array: ArrayKind::Ula,
            array_orientation: ArrayOrientation::Random,
            ap_height_m: None,
            target_height_m: None,
            ap_placement: ApPlacement::Floor,
        }
    }
}

impl DeploymentParams {
    /// The deployment area.
    pub fn area(&self) -> Area {
        Area::new(self.area_width_m, self.area_height_m)
    }
}

impl DeploymentParams {
    /// Checks the deployment parameters; errors name the parameter (`deployment.…`).
    pub fn validate(&self) -> Result<()> {
        let d = self;
        check::within("deployment.n_aps", d.n_aps as u64, 1, MAX_APS)?;
        check::positive("deployment.area_width_m", d.area_width_m)?;
        check::positive("deployment.area_height_m", d.area_height_m)?;
        check::within("deployment.users_per_ap", d.users_per_ap as u64, 1, 10_000)?;
        check::non_negative("deployment.user_radius_min_m", d.user_radius_min_m)?;
        check::positive("deployment.user_radius_max_m", d.user_radius_max_m)?;
        if d.user_radius_max_m < d.user_radius_min_m {
            return Err(Error::invalid(
                "deployment.user_radius_max_m",
                d.user_radius_max_m,
                format!("must be >= deployment.user_radius_min_m = {}", d.user_radius_min_m),
            ));
        }

        Ok(())
    }
}
