//! The edge server's weights for every ranging (eqs. 12 and 14; docs/beyond.md): the variance
//! it attributes to a report (the WLS of P2) and to a candidate subnetwork at the current
//! estimate (the WGDOP of P1.1). Part of the edge server: it sees reports, never the target.
//!
//! | ranging | `weights = "paper"` | `weights = "fading_aware"` |
//! |---|---|---|
//! | RSS | eCRLB ∝ d̂⁶ (the paper's) | c_M·d̂² + eCRLB(d̂), c_M = Var(d̂/d) of the fading (docs/beyond.md) |
//! | ToA | ToA bound at d̂ ∝ d̂⁴ | ToA bound at the echo power the AP measured, P̂ = C/d̂_RSS⁴ |
//! | hybrid | both, fused per AP: d̄ = (d̂_RSS/v_RSS + d̂_ToA/v_ToA)/(1/v_RSS + 1/v_ToA), weight 1/v_RSS + 1/v_ToA | the same with the fading-aware variances |
//!
//! At the selection, before anything is measured, the variance of a candidate is evaluated at
//! d̃ = ‖q̂ − s_n‖ with the planned pilots; for ToA it is the bound at the mean fading gain
//! (the inverse of the expected Fisher information), in both weightings.
//!
//! Whenever two kinds of variance meet (hybrid ranging, or a fading term beside a noise
//! bound), the absolute variances matter: they are the complex-noise bounds of `bounds`
//! (docs/model.md, complex noise), which the estimators attain. The paper's weights (RSS, eCRLB, no bias
//! correction) take the paper's own arithmetic ([`WeightModel::is_paper`]).
//!
//! Fading-aware weights and the bias correction ([`BiasCorrection::FadingMean`]: RSS ranges
//! divided by E[G^(−1/4)]) assume that **the edge server knows the fading law and M** (flat
//! fading: AWGN, Rayleigh, or Rician with its κ); they are errors under a tapped delay line.

use crate::array::ArrayGeometry;
use crate::bounds::{Coherence, crlb_angle, crlb_range_complex, crlb_range_toa_report, rss_fading_moments};
use crate::error::{Error, Result};
use crate::estimation::{BearingObservation, Observation, WlsEstimator};
use crate::geometry::{Point, Sym2};
use crate::information::{add_bearing_information, add_range_information};
use crate::params::{
    BiasCorrection, FrameParams, LinkBudget, PilotKind, Ranging, Taper, ToaEstimatorKind, ToaVariance,
    WeightsKind,
};
use crate::pilots::PilotLayout;
use crate::report::RangeReport;
use crate::scenario::Scenario;
use crate::selection::Candidates;

/// The edge server's model of the variance of a range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeightModel {
    /// Which range of the reports the edge server uses.
    pub ranging: Ranging,
    /// Noise-only bounds or fading-aware variances.
    pub kind: WeightsKind,
    /// RSS ranges are divided by this: E[G^(−1/4)] with the bias correction, else 1.
    pub rss_bias: f64,
    /// Var(d̂/d) of an RSS range (after the correction) caused by the fading, c_M.
    pub rss_fading_rel_var: f64,
    /// The link budget of the bounds.
    pub link: LinkBudget,
    /// M, antennas of every AP (the planned samples M·R).
    pub antennas: u32,
    /// The pilot grid of the planned layouts.
    grid: PilotGrid,
    /// The APs' array, when the ranging measures angles (docs/angles.md).
    pub array: Option<ArrayGeometry>,
    /// The coherent and diffuse power fractions of the channel, which the bearing variances
    /// need: the edge server is assumed to know the channel's K-factor (as the fading-aware
    /// weights assume the fading law), because without it a bearing under Rayleigh fading, a
    /// uniform guess, would be weighed as if it were exact.
    pub coherence: Coherence,
    /// h_AP − h_UT of a factory hall (docs/factory.md), m; 0 elsewhere. The edge server knows
    /// the heights (the APs' mounting, the target's class) and takes the horizontal range
    /// √(d̂² − Δh²) of every report, its variance scaled by (d̂/d_h)².
    pub height_offset_m: f64,
    /// σ_floor² of a ToA range, m² (`estimator.toa_floor_m` squared), added to its bound.
    pub toa_floor_m2: f64,
    /// The hall whose P_LOS(d̃) scales each candidate's information (`selection.los_aware`).
    pub los_law: Option<crate::channel::inf::Hall>,
    /// With `estimator.toa_variance = "multipath"`: the APs' delay estimator and taper, whose
    /// loss against the bound multiplies it, and the multipath variance of each report's echo
    /// features is added ([`WeightModel::toa_variance`]).
    pub toa_multipath: Option<(ToaEstimatorKind, Taper)>,
    /// `selection.reported_multipath`: the selection weighs the APs that have reported by
    /// their reported multipath variance too ([`WeightModel::add_reported_multipath`]).
    pub selection_multipath: bool,
}

/// MUSIC's variance over the bound at P = 2n/3 on one path (the smoothing's loss,
/// docs/first-path.md: measured 1.32² = 1.74).
pub const MUSIC_SMOOTHING_LOSS: f64 = 1.75;

/// The smallest P_LOS that LOS-aware selection divides a candidate's variance by (a candidate
/// the hall all but hides keeps a finite, tiny weight).
pub const MIN_LOS_PROBABILITY: f64 = 1e-9;

/// (d/d_h)², the factor by which taking the horizontal part d_h of a 3-D range d inflates its
/// variance, at most [`MAX_PROJECTION_INFLATION`].
fn projection_inflation(d: f64, d_h: f64) -> f64 {
    (d / d_h.max(d / MAX_PROJECTION_INFLATION.sqrt())).powi(2)
}

/// The largest factor by which the horizontal projection of a range inflates its variance (a
/// range shorter than the height offset carries no horizontal information).
pub const MAX_PROJECTION_INFLATION: f64 = 1e6;

/// What the edge server knows of the pilots it plans: their layout and the resource grid.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PilotGrid {
    pilots: PilotKind,
    comb_symbols: u32,
    n_rb: u32,
    subcarriers_per_rb: u32,
    symbols_per_rb: u32,
    subcarrier_spacing_hz: f64,
}

impl PilotGrid {
    fn layout(&self, rbs: u32) -> Result<PilotLayout> {
        let frame = FrameParams {
            n_rb: self.n_rb,
            subcarriers_per_rb: self.subcarriers_per_rb,
            symbols_per_rb: self.symbols_per_rb,
            ..FrameParams::default()
        };
        PilotLayout::new(self.pilots, self.comb_symbols, rbs, &frame, self.subcarrier_spacing_hz)
    }
}

impl WeightModel {
    /// The paper's weights: RSS ranges, eCRLB ∝ d̂⁶ (eqs. 12, 14, 20).
    pub const fn paper() -> Self {
        WeightModel {
            ranging: Ranging::Rss,
            kind: WeightsKind::Paper,
            rss_bias: 1.0,
            rss_fading_rel_var: 0.0,
            // unused by the paper's weights, which depend on ratios only
            link: LinkBudget { radar_constant: 1.0, noise_w: 1.0 },
            antennas: 1,
            grid: PilotGrid {
                pilots: PilotKind::Contiguous,
                comb_symbols: 1,
                n_rb: 106,
                subcarriers_per_rb: 12,
                symbols_per_rb: 14,
                subcarrier_spacing_hz: 15e3,
            },
            array: None,
            coherence: Coherence { specular: 1.0, diffuse: 0.0 },
            height_offset_m: 0.0,
            toa_floor_m2: 0.0,
            los_law: None,
            toa_multipath: None,
            selection_multipath: false,
        }
    }

    /// Checks that every report carries what this model fuses and nothing it would drop: a
    /// ToA range needs a ranging that uses it (`"toa"`, `"hybrid"`, `"toa_aoa"`), a bearing a
    /// ranging with angles (`"rss_aoa"`, `"toa_aoa"`). A report that does not fit is an
    /// [`Error::InvalidReport`] naming its subnetwork, never silently reduced to its RSS range.
    pub fn check_reports(&self, reports: &[RangeReport]) -> Result<()> {
        let ranging = self.ranging;
        if !ranging.uses_toa()
            && let Some(r) = reports.iter().find(|r| r.toa.is_some())
        {
            return Err(Error::InvalidReport(format!(
                "subnetwork {}: the report has a ToA range, but this edge server fuses RSS ranges \
                 (sensing.ranging = \"{}\"): give it sensing.ranging = \"toa\" (or \"hybrid\", \"toa_aoa\")",
                r.ap,
                ranging.name()
            )));
        }
        if !ranging.uses_aoa()
            && let Some(r) = reports.iter().find(|r| r.aoa.is_some())
        {
            return Err(Error::InvalidReport(format!(
                "subnetwork {}: the report has a bearing, but this edge server fuses ranges only \
                 (sensing.ranging = \"{}\"): give it sensing.ranging = \"rss_aoa\" or \"toa_aoa\"",
                r.ap,
                ranging.name()
            )));
        }
        for r in reports {
            if let Some(f) = r.features
                && !((0.0..=1.0).contains(&f.first_path_ratio)
                    && f.delay_spread_s.is_finite()
                    && f.delay_spread_s >= 0.0
                    && f.multipath_variance_m2.is_finite()
                    && f.multipath_variance_m2 >= 0.0)
            {
                return Err(Error::InvalidReport(format!(
                    "subnetwork {}: echo features with first_path_ratio = {} (in [0, 1]), delay_spread_s = {} \
                     and multipath_variance_m2 = {} (finite numbers >= 0)",
                    r.ap, f.first_path_ratio, f.delay_spread_s, f.multipath_variance_m2
                )));
            }
        }
        Ok(())
    }

    /// The model of a scenario: its ranging (`sensing.ranging`), weights (`estimator.weights`),
    /// bias correction (`sensing.bias_correction`), link budget, M and pilots. Fading-aware
    /// weights and the bias correction need flat fading (an error naming the parameter
    /// otherwise).
    pub fn new(s: &Scenario) -> Result<Self> {
        let c = &s.channel;
        let needs_moments = s.estimator.weights == WeightsKind::FadingAware
            || s.sensing.bias_correction == BiasCorrection::FadingMean;
        let (bias, rel_var) = if needs_moments {
            let Some((mean, var)) = rss_fading_moments(c.fading, c.rician_k, c.antennas) else {
                let name = if s.estimator.weights == WeightsKind::FadingAware {
                    "estimator.weights"
                } else {
                    "sensing.bias_correction"
                };
                return Err(Error::invalid(
                    name,
                    if name == "estimator.weights" { "fading_aware" } else { "fading_mean" },
                    format!(
                        "needs the moments of flat fading (awgn, rayleigh, rician), not channel.fading = \"{}\"",
                        c.fading.name()
                    ),
                ));
            };
            match s.sensing.bias_correction {
                BiasCorrection::FadingMean => (mean, var / (mean * mean)),
                BiasCorrection::None => (1.0, var),
            }
        } else {
            (1.0, 0.0)
        };
        Ok(WeightModel {
            ranging: s.sensing.ranging,
            kind: s.estimator.weights,
            rss_bias: bias,
            rss_fading_rel_var: rel_var,
            link: s.radio.link_budget(),
            antennas: c.antennas,
            height_offset_m: s.hall().map_or(0.0, |h| h.height_offset_m()),
            toa_floor_m2: s.estimator.toa_floor_m * s.estimator.toa_floor_m,
            los_law: if s.selection.los_aware == crate::params::LosAware::Law { s.hall() } else { None },
            toa_multipath: (s.estimator.toa_variance == ToaVariance::Multipath)
                .then_some((s.sensing.toa_estimator, s.sensing.toa_window)),
            selection_multipath: s.selection.reported_multipath,
            grid: PilotGrid {
                pilots: s.sensing.pilots,
                comb_symbols: s.sensing.comb_symbols,
                n_rb: s.frame.n_rb,
                subcarriers_per_rb: s.frame.subcarriers_per_rb,
                symbols_per_rb: s.frame.symbols_per_rb,
                subcarrier_spacing_hz: s.radio.subcarrier_spacing_hz,
            },
            array: s.sensing.ranging.uses_aoa().then(|| ArrayGeometry::new(s.deployment.array, c.antennas)),
            coherence: crate::channel::coherence(c),
        })
    }

    /// Whether these are the paper's weights, whose selection and fusion take the paper's own
    /// arithmetic (eq. 14's d̂⁶ eCRLB: [`Candidates::update`], [`WlsEstimator::observations`]).
    pub fn is_paper(&self) -> bool {
        self.ranging == Ranging::Rss
            && self.kind == WeightsKind::Paper
            && self.rss_bias == 1.0
            && self.height_offset_m == 0.0
            && self.los_law.is_none()
    }

    /// A 3-D range `d` (m) and its variance as the horizontal range and its variance, when the
    /// APs and the target are at different heights (docs/factory.md); unchanged otherwise.
    pub fn horizontal(&self, d: f64, variance: f64) -> (f64, f64) {
        let h = self.height_offset_m;
        if h == 0.0 {
            return (d, variance);
        }
        let d_h = (d * d - h * h).max(0.0).sqrt();
        (d_h.max(d / MAX_PROJECTION_INFLATION.sqrt()), variance * projection_inflation(d, d_h))
    }

    /// Variance of an RSS range `d` (already bias-corrected) from `samples` samples, m².
    fn rss_variance(&self, d: f64, samples: u64) -> f64 {
        let noise = crlb_range_complex(&self.link, d, samples);
        match self.kind {
            WeightsKind::Paper => noise,
            WeightsKind::FadingAware => noise + self.rss_fading_rel_var * d * d,
        }
    }

    /// The range P2 uses from `report` and the variance it is weighed by, m and m²: the
    /// report's own variance when it carries one ([`RangeReport::variance_m2`]), else the
    /// model's.
    pub fn report_range(&self, report: &RangeReport) -> Result<(f64, f64)> {
        let (range, model) = self.model_range(report)?;
        match report.variance_m2 {
            None => Ok(self.horizontal(range, model)),
            Some(v) if v.is_finite() && v > 0.0 => Ok(self.horizontal(range, v)),
            Some(v) => Err(Error::InvalidReport(format!(
                "subnetwork {}: variance_m2 = {v}: the variance of a range must be a finite number > 0",
                report.ap
            ))),
        }
    }

    /// The range P2 uses from `report` and the model's variance of it, m and m².
    fn model_range(&self, report: &RangeReport) -> Result<(f64, f64)> {
        let samples = report.samples;
        let rss = report.range_m / self.rss_bias;
        let ranging = self.ranging.range_kind();
        if ranging == Ranging::Rss {
            return Ok((rss, self.rss_variance(rss, samples)));
        }
        let Some(toa) = report.toa else {
            return Err(Error::InvalidReport(format!(
                "subnetwork {}: sensing.ranging = \"{}\" needs a ToA range in the report",
                report.ap,
                self.ranging.name()
            )));
        };
        if !(toa.range_m.is_finite()
            && toa.range_m > 0.0
            && toa.rms_bandwidth_hz.is_finite()
            && toa.rms_bandwidth_hz > 0.0)
        {
            return Err(Error::InvalidReport(format!(
                "subnetwork {}: ToA range {} m with RMS bandwidth {} Hz is not usable (finite positive numbers needed)",
                report.ap, toa.range_m, toa.rms_bandwidth_hz
            )));
        }
        // the ToA bound at the ToA range, or at the echo power the AP measured (its RSS range)
        let at = match self.kind {
            WeightsKind::Paper => toa.range_m,
            WeightsKind::FadingAware => report.range_m,
        };
        let v_toa =
            self.toa_variance(crlb_range_toa_report(&self.link, at, samples, toa.rms_bandwidth_hz), report);
        match ranging {
            Ranging::Toa => Ok((toa.range_m, v_toa)),
            _ => {
                let v_rss = self.rss_variance(rss, samples);
                let (w_rss, w_toa) = (1.0 / v_rss, 1.0 / v_toa);
                let w = w_rss + w_toa;
                Ok(((w_rss * rss + w_toa * toa.range_m) / w, 1.0 / w))
            }
        }
    }

    /// The variance of `report`'s ToA range from the noise bound `bound` (m²): the bound plus
    /// σ_floor², and with `estimator.toa_variance = "multipath"` the bound times the delay
    /// estimator's loss against it plus the multipath variance of the report's echo features
    /// (a report without features has none).
    pub fn toa_variance(&self, bound: f64, report: &RangeReport) -> f64 {
        let Some((kind, taper)) = self.toa_multipath else {
            return bound + self.toa_floor_m2;
        };
        let multipath = report.features.map_or(0.0, |f| f.multipath_variance_m2);
        bound * self.toa_loss(kind, taper, report.samples) + self.toa_floor_m2 + multipath
    }

    /// The variance of the delay estimator `kind` (with `taper`) over the bound on one path at
    /// high SNR (docs/first-path.md): the taper's computed ratio on the comb's n subcarriers
    /// (n from the report's samples), MUSIC's smoothing loss 1.75; 1 for the rectangular
    /// spectrum and for ESPRIT (measured 1.06²: no closed form here).
    fn toa_loss(&self, kind: ToaEstimatorKind, taper: Taper, samples: u64) -> f64 {
        match kind {
            ToaEstimatorKind::WindowedFirstPath => {
                let per_subcarrier = match self.grid.pilots {
                    PilotKind::Comb => self.grid.comb_symbols,
                    PilotKind::Contiguous => self.grid.symbols_per_rb,
                };
                let n = samples / (u64::from(self.antennas.max(1)) * u64::from(per_subcarrier.max(1)));
                crate::sensing::toa::taper_variance_ratio(taper, n.max(2) as usize)
            }
            ToaEstimatorKind::Music => MUSIC_SMOOTHING_LOSS,
            _ => 1.0,
        }
    }

    /// The bearing observation P2 uses from `report` of the AP at `anchor`, at the range
    /// `range_m` the edge server takes for it: its candidates and their weight 1/var, the angle
    /// bound of [`crlb_angle`] at the echo power C/range⁴ with R = samples/M pilot REs per
    /// antenna and the reported angular information (capped at a uniform guess's π²/3).
    pub fn report_bearing(
        &self,
        report: &RangeReport,
        anchor: Point,
        range_m: f64,
    ) -> Result<BearingObservation> {
        let Some(aoa) = report.aoa else {
            return Err(Error::InvalidReport(format!(
                "subnetwork {}: sensing.ranging = \"{}\" needs an angle in the report",
                report.ap,
                self.ranging.name()
            )));
        };
        let finite = aoa.bearing_rad.is_finite() && aoa.mirror_rad.is_none_or(f64::is_finite);
        if !(finite && aoa.angular_information.is_finite() && aoa.angular_information >= 0.0) {
            return Err(Error::InvalidReport(format!(
                "subnetwork {}: bearing {} rad (mirror {:?}) with angular information {} is not usable",
                report.ap, aoa.bearing_rad, aoa.mirror_rad, aoa.angular_information
            )));
        }
        let res = report.samples as f64 / f64::from(self.antennas.max(1));
        let var = crlb_angle(&self.link, range_m, res, self.coherence, aoa.angular_information);
        Ok(BearingObservation {
            anchor,
            bearing: aoa.bearing_rad,
            mirror: aoa.mirror_rad,
            turned: aoa.endfire_alias,
            weight: 1.0 / var,
        })
    }

    /// The weighted observations of P2 from `reports`: the ranges, and with angles the
    /// bearings (else `bearings` is left empty). Returns the factor that turns the relative WLS
    /// cost into χ² (the largest absolute weight; 1 without angles, where it is not used).
    pub fn fill_observations(
        &self,
        aps: &[Point],
        reports: &[RangeReport],
        out: &mut Vec<Observation>,
        bearings: &mut Vec<BearingObservation>,
    ) -> Result<f64> {
        if self.array.is_some() {
            return self.observations_with_bearings(aps, reports, out, bearings);
        }
        bearings.clear();
        self.observations(aps, reports, out)?;
        Ok(1.0)
    }

    /// The weighted range and bearing observations of P2 from `reports` (angles measured):
    /// weights 1/variance, all divided by the largest, which is returned (the factor that turns
    /// the relative WLS cost into χ²).
    fn observations_with_bearings(
        &self,
        aps: &[Point],
        reports: &[RangeReport],
        out: &mut Vec<Observation>,
        bearings: &mut Vec<BearingObservation>,
    ) -> Result<f64> {
        out.clear();
        bearings.clear();
        for r in reports {
            let anchor = WlsEstimator::check_report(aps, r)?;
            let (range, variance) = self.report_range(r)?;
            out.push(Observation { anchor, range, weight: 1.0 / variance });
            bearings.push(self.report_bearing(r, anchor, range)?);
        }
        let max = out.iter().map(|o| o.weight).chain(bearings.iter().map(|b| b.weight)).fold(0.0, f64::max);
        let bad = |w: f64| !(w.is_finite() && w > 0.0);
        if bad(max) || out.iter().any(|o| bad(o.weight)) || bearings.iter().any(|b| bad(b.weight)) {
            return Err(Error::InvalidReport(
                "the reports' variances over- or underflow (ranges or samples far out of scale)".into(),
            ));
        }
        for o in out.iter_mut() {
            o.weight /= max;
        }
        for b in bearings.iter_mut() {
            b.weight /= max;
        }
        Ok(max)
    }

    /// The weighted observations of P2 from `reports` of subnetworks at `aps` (weights
    /// 1/variance, normalised by the largest). The paper's weights are
    /// [`WlsEstimator::observations`].
    pub fn observations(
        &self,
        aps: &[Point],
        reports: &[RangeReport],
        out: &mut Vec<Observation>,
    ) -> Result<()> {
        // the paper's weights (eq. 14), unless a report brings its own variance
        if self.is_paper() && reports.iter().all(|r| r.variance_m2.is_none()) {
            return WlsEstimator::observations(aps, reports, out);
        }
        out.clear();
        for r in reports {
            let anchor = WlsEstimator::check_report(aps, r)?;
            let (range, variance) = self.report_range(r)?;
            out.push(Observation { anchor, range, weight: 1.0 / variance });
        }
        let max = out.iter().map(|o| o.weight).fold(0.0, f64::max);
        if !(max.is_finite() && max > 0.0) || out.iter().any(|o| !(o.weight.is_finite() && o.weight > 0.0)) {
            return Err(Error::InvalidReport(
                "the reports' variances over- or underflow (ranges or samples far out of scale)".into(),
            ));
        }
        for o in out.iter_mut() {
            o.weight /= max;
        }
        Ok(())
    }

    /// The pilots the edge server plans for an AP with `rbs` RBs: its samples M·R and, for ToA
    /// and hybrid ranging, the RMS bandwidth of the layout.
    fn planned(&self, rbs: u32) -> Result<Planned> {
        let res =
            u64::from(rbs) * u64::from(self.grid.subcarriers_per_rb) * u64::from(self.grid.symbols_per_rb);
        let beta = match self.ranging.range_kind() {
            Ranging::Rss | Ranging::RssAoa => 0.0,
            Ranging::Toa | Ranging::Hybrid | Ranging::ToaAoa => self.grid.layout(rbs)?.rms_bandwidth_hz(),
        };
        let samples = u64::from(self.antennas) * res;
        // the estimator's loss: once per plan, not per candidate (the taper's is an O(n) sum)
        let toa_loss = self.toa_multipath.map_or(1.0, |(kind, taper)| self.toa_loss(kind, taper, samples));
        Ok(Planned { samples, rms_bandwidth_hz: beta, toa_loss })
    }

    /// The variance of a range by this model's ranging from a candidate at distance `d` with
    /// the pilots `p`, m² (the WGDOP weight of eq. 12 is its inverse).
    fn variance_at(&self, d_h: f64, p: &Planned) -> f64 {
        // the 3-D range of a candidate at horizontal distance d_h; its variance, horizontal
        let d = if self.height_offset_m == 0.0 { d_h } else { d_h.hypot(self.height_offset_m) };
        let mut v = self.variance_3d(d, p);
        if self.height_offset_m != 0.0 {
            v *= projection_inflation(d, d_h);
        }
        // LOS-aware selection: the expected information P_LOS(d̃)·J(d̃)
        if self.los_law.is_some() {
            v /= self.los_probability(d_h);
        }
        v
    }

    /// With `selection.reported_multipath` (which needs `estimator.toa_variance =
    /// "multipath"`): adds to the range variance of each candidate in `reported` (AP, the
    /// multipath variance of its latest report, m²) that variance (as a horizontal one at its
    /// distance from `q`, when the heights differ): an AP whose echo showed multipath is worth
    /// less to the next subset. Relative weights w of
    /// `c` (information w / `c.reference_variance`) become 1/(1/w + v/reference).
    pub fn add_reported_multipath(
        &self,
        c: &mut Candidates,
        aps: &[Point],
        q: Point,
        reported: &[(usize, f64)],
    ) {
        if self.toa_multipath.is_none() || c.reference_variance.is_nan() || c.reference_variance <= 0.0 {
            return;
        }
        for &(ap, v) in reported {
            let (Some(w), Some(&s)) = (c.w.get_mut(ap), aps.get(ap)) else { continue };
            if *w <= 0.0 || v <= 0.0 {
                continue;
            }
            let d_h = (q - s).norm();
            let v = if self.height_offset_m == 0.0 {
                v
            } else {
                v * projection_inflation(d_h.hypot(self.height_offset_m), d_h)
            };
            *w = 1.0 / (1.0 / *w + v / c.reference_variance);
        }
    }

    /// The probability P_LOS(d) (at least [`MIN_LOS_PROBABILITY`]) that LOS-aware selection
    /// (`selection.los_aware`) expects a candidate at horizontal distance `d` (m) to be in line
    /// of sight, by the hall's law; 1 without LOS-aware selection.
    fn los_probability(&self, d: f64) -> f64 {
        self.los_law.as_ref().map_or(1.0, |hall| hall.p_los(d).max(MIN_LOS_PROBABILITY))
    }

    /// [`WeightModel::variance_at`] of a 3-D range `d`.
    fn variance_3d(&self, d: f64, p: &Planned) -> f64 {
        let rss = || self.rss_variance(d, p.samples);
        let toa = || {
            // (a candidate's multipath is unknown until it reports: the session adds it)
            crlb_range_toa_report(&self.link, d, p.samples, p.rms_bandwidth_hz) * p.toa_loss
                + self.toa_floor_m2
        };
        match self.ranging.range_kind() {
            Ranging::Rss | Ranging::RssAoa => rss(),
            Ranging::Toa | Ranging::ToaAoa => toa(),
            Ranging::Hybrid => 1.0 / (1.0 / rss() + 1.0 / toa()),
        }
    }

    /// The variance of a range by this model's ranging from a candidate at distance `d` with
    /// `rbs` planned RBs of pilots, m² (the WGDOP weight of eq. 12 is its inverse).
    pub fn planned_variance(&self, d: f64, rbs: u32) -> Result<f64> {
        Ok(self.variance_at(d, &self.planned(rbs)?))
    }

    /// The variance (m²) of the candidates' relative unit: a weight w in `c` is the
    /// information w / (this) in 1/m² (the variance model's smallest variance, or for the
    /// paper's d⁶ weights the eCRLB at the nearest candidate's distance). 0 when the
    /// candidates carry no weight.
    pub fn unit_variance(&self, c: &Candidates, rbs: u32) -> Result<f64> {
        if c.reference_variance > 0.0 {
            return Ok(c.reference_variance);
        }
        if c.reference_d6 > 0.0 && c.reference_d6.is_finite() {
            return self.planned_variance(c.reference_d6.powf(1.0 / 6.0), rbs);
        }
        Ok(0.0)
    }

    /// The Fisher information (1/m²) that `report` of an AP in `aps` carries about a target at
    /// `q`: u uᵀ/σ² of its range (σ² the variance behind its weight, u the unit vector from
    /// the AP to `q`) plus, when angles are measured, its bearing's g gᵀ/var θ̂
    /// ([`crate::information`]).
    pub fn report_information(&self, aps: &[Point], report: &RangeReport, q: Point) -> Result<Sym2> {
        let anchor = WlsEstimator::check_report(aps, report)?;
        let (range, variance) = self.report_range(report)?;
        let mut info = Sym2::default();
        add_range_information(&mut info, q, anchor, variance);
        if self.array.is_some() {
            let b = self.report_bearing(report, anchor, range)?;
            add_bearing_information(&mut info, q, anchor, 1.0 / b.weight);
        }
        Ok(info)
    }

    /// The Fisher information (1/m²) of `reports` together about a target at `q`: the sum of
    /// their [`WeightModel::report_information`].
    pub fn reports_information<'r>(
        &self,
        aps: &[Point],
        reports: impl IntoIterator<Item = &'r RangeReport>,
        q: Point,
    ) -> Result<Sym2> {
        let mut info = Sym2::default();
        for r in reports {
            info.add(&self.report_information(aps, r, q)?);
        }
        Ok(info)
    }

    /// The selection terms of the candidates `aps` at `estimate` with `rbs` planned RBs per AP:
    /// [`Candidates::update`] for the paper's weights, else [`Candidates::update_with`] the
    /// model's variances.
    pub fn candidates(&self, aps: &[Point], estimate: Point, rbs: u32, out: &mut Candidates) -> Result<()> {
        self.candidates_with_axes(aps, &[], estimate, rbs, out)
    }

    /// [`WeightModel::candidates`] for arrays whose axes are `axes` (ψ_n, rad; empty: all along
    /// x). With angles, each candidate's bearing variance is the angle bound at d̃ with the
    /// planned pilots and the array's angular information towards the estimate
    /// ([`Candidates::update_with_angles`]).
    pub fn candidates_with_axes(
        &self,
        aps: &[Point],
        axes: &[f64],
        estimate: Point,
        rbs: u32,
        out: &mut Candidates,
    ) -> Result<()> {
        if self.is_paper() {
            out.update(aps, estimate);
            return Ok(());
        }
        let planned = self.planned(rbs)?;
        match &self.array {
            None => out.update_with(aps, estimate, |d| self.variance_at(d, &planned)),
            Some(array) => {
                let res = planned.samples as f64 / f64::from(self.antennas.max(1));
                out.update_with_angles(aps, estimate, |n, d, bearing| {
                    let axis = axes.get(n).copied().unwrap_or(0.0);
                    let info = array.angular_information(bearing - axis);
                    // LOS-aware selection: a blocked link brings no bearing either
                    (
                        self.variance_at(d, &planned),
                        crlb_angle(&self.link, d, res, self.coherence, info) / self.los_probability(d),
                    )
                });
            }
        }
        Ok(())
    }
}

/// The planned pilots of one AP.
struct Planned {
    samples: u64,
    rms_bandwidth_hz: f64,
    /// The delay estimator's loss against the ToA bound ([`WeightModel::toa_loss`]; 1 with
    /// `estimator.toa_variance = "noise"`).
    toa_loss: f64,
}

impl Default for WeightModel {
    fn default() -> Self {
        WeightModel::paper()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::FadingKind;
    use crate::report::ToaReport;

    fn scenario(ranging: Ranging, kind: WeightsKind, fading: FadingKind) -> Scenario {
        let mut s = Scenario::default();
        s.sensing.ranging = ranging;
        s.estimator.weights = kind;
        s.channel.fading = fading;
        s
    }

    fn report(rss: f64, toa: f64, beta: f64) -> RangeReport {
        RangeReport {
            ap: 0,
            range_m: rss,
            samples: 168,
            floored: false,
            toa: Some(ToaReport { range_m: toa, rms_bandwidth_hz: beta }),
            aoa: None,
            variance_m2: None,
            features: None,
            doppler: None,
        }
    }

    #[test]
    fn hybrid_fusion_is_the_inverse_variance_mean() {
        let s = scenario(Ranging::Hybrid, WeightsKind::Paper, FadingKind::Awgn);
        let m = WeightModel::new(&s).unwrap();
        let link = s.radio.link_budget();
        let (d, v) = m.report_range(&report(50.2, 49.9, 5e6)).unwrap();
        let (vr, vt) = (crlb_range_complex(&link, 50.2, 168), crlb_range_toa_report(&link, 49.9, 168, 5e6));
        assert!((v - 1.0 / (1.0 / vr + 1.0 / vt)).abs() < 1e-15 * v.abs().max(1.0));
        assert!((d - (50.2 / vr + 49.9 / vt) * v).abs() < 1e-12);
        assert!(d > 49.9 && d < 50.2);
        // the planned variance combines the same way; ToA alone ∝ d⁴
        let toa = WeightModel::new(&scenario(Ranging::Toa, WeightsKind::Paper, FadingKind::Awgn)).unwrap();
        let r = toa.planned_variance(80.0, 1).unwrap() / toa.planned_variance(40.0, 1).unwrap();
        assert!((r - 16.0).abs() < 1e-9);
    }

    #[test]
    fn fading_aware_rss_variance_adds_the_fading_term() {
        let s = scenario(Ranging::Rss, WeightsKind::FadingAware, FadingKind::Rayleigh);
        let m = WeightModel::new(&s).unwrap();
        assert!(!m.is_paper());
        // M = 1 Rayleigh: c_M = 0.52², far above the noise bound at 50 m
        let (_, v) = m.report_range(&RangeReport::rss(0, 50.0, 168)).unwrap();
        assert!((v / (0.2709 * 2500.0) - 1.0).abs() < 1e-3, "{v}");
        // bias correction divides by Γ(3/4) and rescales c_M
        let mut s2 = s.clone();
        s2.sensing.bias_correction = BiasCorrection::FadingMean;
        let m2 = WeightModel::new(&s2).unwrap();
        let (d, _) = m2.report_range(&RangeReport::rss(0, 50.0, 168)).unwrap();
        assert!((d - 50.0 / 1.225_416_702_465_177_6).abs() < 1e-9, "{d}");
        // under a tapped delay line the moments are unknown: an error naming the parameter
        let tdl = scenario(Ranging::Rss, WeightsKind::FadingAware, FadingKind::Tdl);
        assert!(
            matches!(WeightModel::new(&tdl), Err(Error::InvalidParameter { name, .. }) if name == "estimator.weights")
        );
    }

    #[test]
    fn toa_ranging_needs_toa_reports() {
        let m = WeightModel::new(&scenario(Ranging::Toa, WeightsKind::Paper, FadingKind::Awgn)).unwrap();
        let aps = [Point::new(0.0, 0.0)];
        let mut out = Vec::new();
        let err = m.observations(&aps, &[RangeReport::rss(0, 10.0, 168)], &mut out).unwrap_err();
        assert!(matches!(err, Error::InvalidReport(_)), "{err}");
        let err = m.observations(&aps, &[report(10.0, f64::NAN, 5e6)], &mut out).unwrap_err();
        assert!(matches!(err, Error::InvalidReport(_)), "{err}");
    }

    #[test]
    fn paper_model_is_the_paper_path() {
        assert!(WeightModel::paper().is_paper());
        assert!(WeightModel::new(&Scenario::default()).unwrap().is_paper());
    }
}
