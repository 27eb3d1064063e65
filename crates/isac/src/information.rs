//! The Fisher information about the target's position (1/m²) of range and bearing
//! measurements, and the bounds it gives: the position error bound √tr(J⁻¹).
//!
//! A range from an anchor s with variance σ² carries u uᵀ/σ² about a position q, u = (q − s)/‖q − s‖
//! (the rows of H in eq. 11; Σ_n u_n u_nᵀ/σ_n² is the HᵀWH of eq. 10); a bearing θ = ∠(q − s)
//! with variance var θ̂ carries g gᵀ/var θ̂, g = (−sin θ, cos θ)/‖q − s‖ (docs/angles.md). Every
//! information the library builds is a sum of these terms, whatever weighs them:
//! - the edge server's, with the variances behind its weights
//!   ([`crate::weights::WeightModel::report_information`]): a fix's information for a tracker
//!   ([`crate::edge_server::Session::fix_information`]) and `isac localize`'s covariance;
//! - the engine's noise-only bound at the truth ([`NoiseOnly`]): the PEB of a trial's last
//!   subset and each occasion's term of a track's posterior CRB.

use crate::array::ArrayGeometry;
use crate::bounds::{Coherence, crlb_angle, crlb_range, crlb_range_complex};
use crate::geometry::{Point, Sym2};
use crate::params::{LinkBudget, Ranging};
use crate::scenario::Scenario;

/// Adds the information of a range from anchor `s` with variance `var` (m²) about a position
/// `q` to `fim`: u uᵀ / var with u = (q − s)/‖q − s‖. Anchors within 1 nm of `q` have no
/// direction and are skipped.
pub fn add_range_information(fim: &mut Sym2, q: Point, s: Point, var: f64) {
    let v = q - s;
    let d = v.norm();
    if d > 1e-9 {
        fim.add_rank_one(1.0 / var, v * (1.0 / d));
    }
}

/// Adds the information of a bearing from anchor `s` about a position `q` to `fim`:
/// `g gᵀ / var` with `g = (−sin θ, cos θ)/‖q − s‖`, the gradient of the bearing θ = ∠(q − s)
/// (the unit vector perpendicular to the line of sight over the range, docs/angles.md). Anchors
/// within 1 nm of `q` are skipped.
pub fn add_bearing_information(fim: &mut Sym2, q: Point, s: Point, var: f64) {
    let v = q - s;
    let d2 = v.norm_sq();
    if d2 > 1e-18 {
        fim.add_rank_one(1.0 / (var * d2), Point::new(-v.y, v.x) * (1.0 / d2.sqrt()));
    }
}

/// Fisher information of independent range measurements about a position `q`:
/// `J = Σ_n u_n u_nᵀ / var_n` (the `HᵀWH` of eq. 10 with `W = diag(1/var_n)`), for `(s_n, var_n)`
/// pairs ([`add_range_information`]).
pub fn range_fisher_information(q: Point, anchors: impl IntoIterator<Item = (Point, f64)>) -> Sym2 {
    let mut fim = Sym2::default();
    for (s, var) in anchors {
        add_range_information(&mut fim, q, s, var);
    }
    fim
}

/// The determinant of an information matrix, when it is invertible (det > 1e-12 · tr²).
pub fn invertible(fim: &Sym2) -> Option<f64> {
    let det = fim.det();
    (det > 1e-12 * fim.trace().powi(2)).then_some(det)
}

/// √tr(J⁻¹) of an information matrix `fim` (1/m²), m; `None` when it is singular.
pub fn error_bound(fim: &Sym2) -> Option<f64> {
    invertible(fim).map(|det| (fim.trace() / det).sqrt())
}

/// Position error bound √tr(J⁻¹) at the true target `target` for independent ranges from
/// `aps` with variances `variance(d)` at the true ranges d, m. `None` when J is singular or the
/// target sits on an AP.
pub fn position_error_bound_with(aps: &[Point], target: Point, variance: impl Fn(f64) -> f64) -> Option<f64> {
    if aps.iter().any(|s| target.distance(*s) < 1e-9) {
        return None;
    }
    error_bound(&range_fisher_information(target, aps.iter().map(|&s| (s, variance(target.distance(s))))))
}

/// Position error bound √tr(J⁻¹) at the true target `target` for ranges and bearings from
/// `aps`: `variances(n, d, θ)` gives the range and bearing variances of AP `n` at the true
/// range d and bearing θ of the target from it (m², rad²). `None` when J is singular or the
/// target sits on an AP.
pub fn position_error_bound_angles(
    aps: &[Point],
    target: Point,
    variances: impl Fn(usize, f64, f64) -> (f64, f64),
) -> Option<f64> {
    if aps.iter().any(|s| target.distance(*s) < 1e-9) {
        return None;
    }
    let mut fim = Sym2::default();
    for (n, &s) in aps.iter().enumerate() {
        let v = target - s;
        let (var_r, var_b) = variances(n, v.norm(), v.y.atan2(v.x));
        add_range_information(&mut fim, target, s, var_r);
        add_bearing_information(&mut fim, target, s, var_b);
    }
    error_bound(&fim)
}

/// Position error bound √tr(J⁻¹) at the true target with the complex-noise range bounds —
/// the WGDOP of eq. (10) evaluated with true distances. `None` when J is singular or the
/// target sits on an AP.
pub fn position_error_bound(link: &LinkBudget, aps: &[Point], target: Point, samples: u64) -> Option<f64> {
    position_error_bound_with(aps, target, |d| crlb_range_complex(link, d, samples))
}

/// The noise-only information of a scenario's reports at the truth: each range at the
/// noise-only bound of the scenario's ranging (the complex-noise RSS bound, the ToA bound of
/// the pilot layout, or both for hybrid ranging) and, with angles, each bearing at the angle
/// bound of the channel's coherent part. It knows neither the fading nor blocked links: the
/// bound of the PEB and of a track's posterior CRB.
#[derive(Debug, Clone)]
pub struct NoiseOnly {
    ranging: Ranging,
    link: LinkBudget,
    /// M.
    antennas: u32,
    /// R, REs per RB.
    res_per_rb: u32,
    array: Option<ArrayGeometry>,
    coherence: Coherence,
    /// The scenario, whose pilot layouts give the ToA bound its bandwidth.
    scenario: Scenario,
}

impl NoiseOnly {
    /// The noise-only information of `scenario`'s reports.
    pub fn new(scenario: &Scenario) -> Self {
        let s = scenario;
        NoiseOnly {
            ranging: s.sensing.ranging,
            link: s.radio.link_budget(),
            antennas: s.channel.antennas,
            res_per_rb: s.frame.res_per_rb(),
            array: s
                .sensing
                .ranging
                .uses_aoa()
                .then(|| ArrayGeometry::new(s.deployment.array, s.channel.antennas)),
            coherence: crate::channel::coherence(&s.channel),
            scenario: s.clone(),
        }
    }

    /// The information (1/m²) of the reports of `subset` (indices into `aps`, whose arrays
    /// point along `axes`, rad; empty: all along x) with `rbs` RBs of pilots each about a
    /// target at `target`. APs on the target (within 1 nm) have no direction and are left out.
    pub fn occasion(&self, aps: &[Point], axes: &[f64], subset: &[usize], target: Point, rbs: u32) -> Sym2 {
        let samples = self.antennas as u64 * self.res_per_rb as u64 * rbs as u64;
        // a layout the point validated for every occasion it plans (RSS has no bandwidth term)
        let beta = match self.ranging {
            Ranging::Rss => 0.0,
            _ => self.scenario.pilot_layout(rbs).map_or(0.0, |l| l.rms_bandwidth_hz()),
        };
        let mut info = Sym2::default();
        for &n in subset {
            let s = aps[n];
            let v = target - s;
            let r = v.norm();
            if r < 1e-9 {
                continue;
            }
            add_range_information(
                &mut info,
                target,
                s,
                crlb_range(self.ranging, &self.link, r, samples, beta),
            );
            if let Some(array) = &self.array {
                let res = samples as f64 / f64::from(self.antennas);
                let axis = axes.get(n).copied().unwrap_or(0.0);
                let a = array.angular_information(v.y.atan2(v.x) - axis);
                let var_b = crlb_angle(&self.link, r, res, self.coherence, a);
                add_bearing_information(&mut info, target, s, var_b);
            }
        }
        info
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::RadioParams;

    #[test]
    fn peb_of_a_symmetric_geometry() {
        // three APs at 120° on a circle of radius d: J = (3/2)/CRLB · I, tr J⁻¹ = 4 CRLB / 3.
        let link = RadioParams::default().link_budget();
        let d = 50.0;
        let aps: Vec<Point> = (0..3)
            .map(|i| {
                let phi = i as f64 * std::f64::consts::TAU / 3.0;
                Point::new(d * phi.cos(), d * phi.sin())
            })
            .collect();
        let peb = position_error_bound(&link, &aps, Point::default(), 168).unwrap();
        let expected = (4.0 * crlb_range_complex(&link, d, 168) / 3.0).sqrt();
        assert!((peb / expected - 1.0).abs() < 1e-12);
        // collinear anchors through the target: singular
        let line = [Point::new(-1.0, 0.0), Point::new(2.0, 0.0), Point::new(5.0, 0.0)];
        assert_eq!(position_error_bound(&link, &line, Point::new(10.0, 0.0), 168), None);
        // the general form with the RSS bound is the same number
        let general =
            position_error_bound_with(&aps, Point::default(), |d| crlb_range_complex(&link, d, 168)).unwrap();
        assert_eq!(general.to_bits(), peb.to_bits());
    }
}
