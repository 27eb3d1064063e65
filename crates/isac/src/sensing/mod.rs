//! Mono-static ranging: pilots → echo → range reports (eqs. 2-5; docs/beyond.md).
//!
//! Over one sensing occasion, subnetwork n receives on each of M antennas and R_n pilot REs
//! `y = a·α_m + z` (eq. 2) with a = √(p G_t G_r σ_rcs λ² / ((4π)³ d⁴)) and z ~ CN(0, σ²)
//! (docs/model.md: circular complex noise). Eq. (4) estimates the echo power,
//! `P̂ = (1/(M R_n)) Σ |y|² − σ²`, and eq. (5) inverts the radar equation.
//!
//! RSS ranging under flat fading draws the received energy exactly with O(1) work per AP (the
//! paper's path, [`Sensor::measure`]). ToA and hybrid ranging, and any ranging under a
//! frequency-selective channel, draw the per-subcarrier echo of the AP's pilot layout
//! ([`echo`]), take the RSS range from its energy and the ToA range from its delay ([`toa`]):
//! [`Sensor::measure_echo`].

pub mod aoa;
pub mod csi;
pub mod doppler;
pub mod echo;
pub mod esprit;
pub mod multipath_variance;
pub mod music;
pub mod toa;

use crate::array::{ArrayGeometry, wrap_angle};
use crate::bounds::crlb_range_toa;
use crate::channel::inf::{Hall, Link};
use crate::channel::tdl;
use crate::channel::{Complex, Fading, complex_gaussian, gamma_unit};
use crate::deployment::Deployment;
use crate::error::Result;
use crate::geometry::Point;
use crate::params::{FadingKind, FrameParams, LinkBudget, PilotKind, Ranging, Sampler};
use crate::pilots::PilotLayout;
use crate::report::{AoaReport, DopplerReport, RangeReport, RangeSource, SensingPlan, ToaReport};
use crate::scenario::Scenario;
use crate::units::SPEED_OF_LIGHT;
use echo::{Echo, EchoChannel, PilotTables};
use rand::Rng;
use std::f64::consts::FRAC_PI_2;
use std::sync::{Arc, RwLock};
use toa::{DelaySearch, ToaConfig, ToaScratch};

/// A ToA range farther than this many √CRLB from the true range is an outlier (docs/beyond.md).
pub const OUTLIER_SIGMAS: f64 = 5.0;

/// A ULA's cos φ̂ within this many of its standard deviations of ±1 may have aliased to the
/// other endfire ([`AoaReport::endfire_alias`]).
pub const ENDFIRE_SIGMAS: f64 = 5.0;

/// Ranges below this are sensed as if the target were this far (the radar equation has no
/// near field; a target exactly on an AP would otherwise return an infinite echo), m.
pub const MIN_SENSING_RANGE_M: f64 = 1e-3;

/// One RSS estimate, eq. (4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RssEstimate {
    /// P̂, W (after flooring).
    pub power_w: f64,
    /// P̂ ≤ 0 before flooring.
    pub floored: bool,
}

/// The sensing receiver of every subnetwork.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensor {
    /// Radar link budget and σ².
    pub link: LinkBudget,
    /// Fading model of α.
    pub fading: Fading,
    /// M, receive antennas.
    pub antennas: u32,
    /// R, REs per RB.
    pub res_per_rb: u32,
    /// Sampler of the received energy.
    pub sampler: Sampler,
    /// Floor for noise-dominated estimates, W.
    pub floor_w: f64,
    /// Which measurement the ranges come from.
    pub ranging: Ranging,
    /// The channel of the per-subcarrier echo: flat [`Sensor::fading`], or a tapped delay line.
    pub echo_channel: EchoChannel,
    /// Layout of the pilots.
    pub pilots: PilotKind,
    /// L of a comb layout.
    pub comb_symbols: u32,
    /// The resource grid the pilots sit on.
    pub frame: FrameParams,
    /// Δf, Hz.
    pub subcarrier_spacing_hz: f64,
    /// The delay estimator and its settings (read when a layout is first prepared, as the
    /// oversampling and the channel are: set them before the first measurement).
    pub toa: ToaConfig,
    /// Grid points of the delay search per pilot subcarrier (at least).
    pub toa_oversampling: u32,
    /// The factory hall (`channel.fading = "inf"`): its heights make the ranges 3-D.
    pub hall: Option<Hall>,
    /// Reports carry the features of their echo (`sensing.echo_features`; ToA rangings).
    pub echo_features: bool,
    /// The echo is drawn symbol by symbol with its Doppler shift, and the AP measures the range
    /// rate (`sensing.doppler`, docs/tracking.md).
    pub doppler: bool,
    /// T_sym, the pilot symbols' spacing, s.
    pub symbol_s: f64,
    /// λ, m.
    pub wavelength_m: f64,
    /// The angle search of the APs' array (its geometry and grid, prepared once), when the
    /// ranging measures angles (docs/angles.md): the steering phases enter the echo only then
    /// (the range-only statistics do not depend on per-antenna phases, so leaving them out
    /// changes no law, and a range-only ranging draws nothing for them).
    angle_search: Option<Arc<aoa::AngleSearch>>,
    /// Tables and FFT plans of the layouts used so far, by RBs per AP.
    layouts: LayoutCache,
}

/// The tables and delay search of one layout.
#[derive(Debug)]
struct Prepared {
    tables: PilotTables,
    search: DelaySearch,
}

/// Prepared layouts by RBs per AP, shared by the threads that use one sensor. A cache: it
/// changes no result, so clones start empty and every two caches compare equal.
#[derive(Debug, Default)]
struct LayoutCache(RwLock<Vec<(u32, Arc<Prepared>)>>);

impl Clone for LayoutCache {
    fn clone(&self) -> Self {
        LayoutCache::default()
    }
}

impl PartialEq for LayoutCache {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// Buffers of the per-subcarrier measurement, reused from one AP to the next.
#[derive(Debug, Clone, Default)]
pub struct EchoScratch {
    /// The last echo drawn.
    pub echo: Echo,
    /// The channel of the last link given (a buffer).
    channel: EchoChannel,
    toa: ToaScratch,
    aoa: aoa::AoaScratch,
}

/// Where the target lies as seen from one AP: what the per-subcarrier echo depends on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Look {
    /// d, the true range, m.
    pub range_m: f64,
    /// θ, the true bearing of the target from the AP, rad.
    pub bearing_rad: f64,
    /// ψ, the axis of the AP's array, rad.
    pub axis_rad: f64,
    /// ṙ, the true rate of change of the range (positive: receding), m/s (0 for a target
    /// that stands still; it shifts the echo only with `sensing.doppler`).
    pub range_rate_mps: f64,
}

impl Look {
    /// A target at range `d_m` broadside to an array along x (bearing π/2).
    pub fn broadside(d_m: f64) -> Self {
        Look { range_m: d_m, bearing_rad: std::f64::consts::FRAC_PI_2, axis_rad: 0.0, range_rate_mps: 0.0 }
    }
}

/// What the world knows of one measurement beyond its report: the truth-based events.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MeasurementEvents {
    /// The ToA range missed the true range by more than [`OUTLIER_SIGMAS`] √CRLB.
    pub toa_outlier: bool,
}

impl Sensor {
    /// The sensor of a (validated) scenario.
    pub fn new(s: &Scenario) -> Self {
        let link = s.radio.link_budget();
        let fading = Fading::from_params(&s.channel);
        let array =
            s.sensing.ranging.uses_aoa().then(|| ArrayGeometry::new(s.deployment.array, s.channel.antennas));
        let echo_channel = match s.channel.fading {
            FadingKind::Tdl => {
                EchoChannel::Tdl(tdl::taps(s.channel.tdl_profile, s.channel.delay_spread_ns * 1e-9))
            }
            // each link's own taps are given with it (Sensor::measure_echo_link)
            FadingKind::Inf => EchoChannel::TwoWay(Vec::new()),
            _ => EchoChannel::Flat(fading),
        };
        Sensor {
            link,
            fading,
            antennas: s.channel.antennas,
            res_per_rb: s.frame.res_per_rb(),
            sampler: s.sensing.sampler,
            floor_w: s.sensing.rss_floor_rel_noise * link.noise_w,
            ranging: s.sensing.ranging,
            echo_channel,
            pilots: s.sensing.pilots,
            comb_symbols: s.sensing.comb_symbols,
            frame: s.frame.clone(),
            subcarrier_spacing_hz: s.radio.subcarrier_spacing_hz,
            toa: ToaConfig {
                kind: s.sensing.toa_estimator,
                threshold_db: s.sensing.first_path_threshold_db,
                taper: s.sensing.toa_window,
                music_subband: s.sensing.music_subband,
                music_order: s.sensing.music_order,
                music_decimation: s.sensing.music_decimation,
                max_delay_s: s.max_delay_s(),
                channel_tail_s: s.channel_tail_s(),
                noise_w: link.noise_w,
                false_alarm: s.sensing.first_path_false_alarm,
                echo_features: s.sensing.echo_features,
            },
            toa_oversampling: s.sensing.toa_oversampling,
            angle_search: array.map(|a| Arc::new(aoa::AngleSearch::new(a))),
            doppler: s.sensing.doppler,
            symbol_s: s.symbol_s(),
            wavelength_m: s.radio.wavelength_m,
            hall: s.hall(),
            echo_features: s.sensing.echo_features,
            layouts: LayoutCache::default(),
        }
    }

    /// Whether reports come from the per-subcarrier echo ([`Sensor::measure_echo`]): ToA or
    /// hybrid ranging, or a frequency-selective channel. Otherwise RSS is drawn exactly with
    /// O(1) work per AP ([`Sensor::measure`]).
    pub fn uses_echo(&self) -> bool {
        self.ranging.uses_toa()
            || self.sampler == Sampler::Symbols
            || self.array().is_some()
            || matches!(self.echo_channel, EchoChannel::Tdl(_) | EchoChannel::TwoWay(_))
    }

    /// The APs' array, when the ranging measures angles.
    pub fn array(&self) -> Option<&ArrayGeometry> {
        self.angle_search.as_ref().map(|search| &search.array)
    }

    /// The pilot layout of an AP with `rbs` RBs.
    pub fn layout(&self, rbs: u32) -> Result<PilotLayout> {
        PilotLayout::new(self.pilots, self.comb_symbols, rbs, &self.frame, self.subcarrier_spacing_hz)
    }

    /// The tables and delay search of the layout of `rbs` RBs, prepared once.
    fn prepared(&self, rbs: u32) -> Result<Arc<Prepared>> {
        let find = |v: &Vec<(u32, Arc<Prepared>)>| v.iter().find(|(r, _)| *r == rbs).map(|(_, p)| p.clone());
        if let Some(p) = self.layouts.0.read().ok().and_then(|v| find(&v)) {
            return Ok(p);
        }
        let layout = self.layout(rbs)?;
        let prepared = Arc::new(Prepared {
            tables: PilotTables::new(layout, &self.echo_channel),
            search: DelaySearch::new(&layout, self.toa_oversampling, &self.toa, self.antennas as usize),
        });
        if let Ok(mut v) = self.layouts.0.write() {
            if let Some(p) = find(&v) {
                return Ok(p);
            }
            v.push((rbs, prepared.clone()));
        }
        Ok(prepared)
    }

    /// One range report of subnetwork `ap` at true range `d_m` from the per-subcarrier echo of
    /// `rbs` RBs of pilots: the RSS range from the echo's energy (eqs. 4-5) and, with ToA or
    /// hybrid ranging, the ToA range c·τ̂/2 (docs/beyond.md); with the events only the world can
    /// tell (a ToA outlier).
    /// With angles, the target is broadside to the AP's array ([`Look::broadside`]); see
    /// [`Sensor::measure_echo_at`].
    pub fn measure_echo<R: Rng + ?Sized>(
        &self,
        ap: usize,
        d_m: f64,
        rbs: u32,
        rng: &mut R,
        scratch: &mut EchoScratch,
    ) -> Result<(RangeReport, MeasurementEvents)> {
        self.measure_echo_at(ap, Look::broadside(d_m), rbs, rng, scratch)
    }

    /// [`Sensor::measure_echo`] of a target at `look`; with angles (docs/angles.md) the array's
    /// steering phases of the target's direction are on the coherent part of the echo and the
    /// report carries the ML bearing ([`aoa`]).
    pub fn measure_echo_at<R: Rng + ?Sized>(
        &self,
        ap: usize,
        look: Look,
        rbs: u32,
        rng: &mut R,
        scratch: &mut EchoScratch,
    ) -> Result<(RangeReport, MeasurementEvents)> {
        self.measure_echo_link(ap, look, None, rbs, rng, scratch)
    }

    /// The AP's range rate from the echo kept symbol by symbol (`sensing.doppler`): the ML
    /// Doppler shift f̂ ([`doppler::estimate_doppler_symbols`]), ṙ̂ = −λ f̂/2, and its bound
    /// (λ/2)²·[`doppler::doppler_crlb`] at the gain energy the AP measures, Σ|b|² =
    /// (Σ|Y|² − M n L σ²)/L² of the coherent sums; the echo's symbols are then summed
    /// derotated by f̂, so that the delay and angle estimators see a coherent echo.
    fn measure_doppler(&self, echo: &mut echo::Echo) -> Result<DopplerReport> {
        let l = echo.symbols as usize;
        let t = self.symbol_s;
        let f = doppler::estimate_doppler_symbols(&echo.symbol_y, l, t)?;
        echo.derotate(f, t);
        let noise = self.link.noise_w;
        let channels = (echo.antennas * echo.subcarriers) as f64;
        let coherent: f64 = echo.y.iter().map(|y| y.norm_sqr()).sum();
        // a noise-dominated echo still gets a finite (large) variance
        let gain_energy = ((coherent - channels * l as f64 * noise) / (l * l) as f64).max(noise * 1e-6);
        let half = self.wavelength_m / 2.0;
        Ok(DopplerReport {
            range_rate_mps: -half * f,
            variance_m2s2: half * half * doppler::doppler_crlb(noise, gain_energy, l, t),
        })
    }

    /// [`Sensor::measure_echo_at`] over a factory hall's `link` (docs/factory.md): the echo
    /// crosses it twice ([`EchoChannel::TwoWay`]), with its loss beyond the radar equation on
    /// the amplitude and, when it is blocked, its excess delay both ways on the round trip;
    /// `look.range_m` is the 3-D range. Without a link, the sensor's own channel.
    pub fn measure_echo_link<R: Rng + ?Sized>(
        &self,
        ap: usize,
        look: Look,
        link: Option<&Link>,
        rbs: u32,
        rng: &mut R,
        scratch: &mut EchoScratch,
    ) -> Result<(RangeReport, MeasurementEvents)> {
        let prepared = self.prepared(rbs)?;
        let layout = &prepared.tables.layout;
        let d = look.range_m.max(MIN_SENSING_RANGE_M);
        let local = look.bearing_rad - look.axis_rad;
        match self.array() {
            Some(array) => scratch.echo.steer((0..array.elements as usize).map(|m| array.phase(m, local))),
            None => scratch.echo.unsteer(),
        }
        let antennas = self.antennas as usize;
        let (loss, excess_s) = link.map_or((1.0, 0.0), |l| (l.amplitude_factor(), l.excess_delay_s));
        let spec = echo::EchoSpec {
            amplitude: self.amplitude(d) * loss,
            tau_s: 2.0 * (d / SPEED_OF_LIGHT + excess_s),
            noise_w: self.link.noise_w,
            antennas,
        };
        let echo = &mut scratch.echo;
        // with `sensing.doppler` the echo is drawn symbol by symbol with its shift f_D = −2ṙ/λ
        let shift = (-2.0 * look.range_rate_mps / self.wavelength_m, self.symbol_s);
        let channel = match link {
            Some(l) => {
                // the link's taps into the scratch's channel, whose buffer is reused
                if let EchoChannel::TwoWay(taps) = &mut scratch.channel {
                    taps.clear();
                    taps.extend_from_slice(&l.taps);
                } else {
                    scratch.channel = EchoChannel::TwoWay(l.taps.clone());
                }
                &scratch.channel
            }
            None => &self.echo_channel,
        };
        match self.sampler {
            // the symbols kept, with the target's Doppler shift (none when it is not measured)
            _ if self.doppler => echo::sample_symbols(echo, &prepared.tables, channel, &spec, shift, rng),
            Sampler::Symbols => echo::sample_symbols(echo, &prepared.tables, channel, &spec, (0.0, 0.0), rng),
            Sampler::Exact => echo::sample_exact(echo, &prepared.tables, channel, &spec, rng),
            Sampler::PerRe => echo::sample_per_re(echo, &prepared.tables, channel, &spec, rng),
        }
        let report = self.report_from_echo(ap, look.axis_rad, &prepared, scratch)?;
        let mut events = MeasurementEvents::default();
        if let Some(toa) = &report.toa {
            let gain = scratch.echo.channel_gain * antennas as f64;
            let crlb = crlb_range_toa(&self.link, d, gain, layout.frequency_spread_hz2());
            events.toa_outlier = (toa.range_m - d).abs() > OUTLIER_SIGMAS * crlb.sqrt();
        }
        Ok((report, events))
    }

    /// The report AP `ap` sends from the echo in `scratch` (drawn by the world or loaded from
    /// CSI, [`csi`]) on the layout `prepared`, its array's axis at `axis_rad`: with
    /// `sensing.doppler` the range rate first (and the symbols summed derotated), then the RSS
    /// range of eqs. (4)-(5), the bearing (arrays), the ToA range and the echo's features.
    /// Nothing of the truth enters.
    fn report_from_echo(
        &self,
        ap: usize,
        axis_rad: f64,
        prepared: &Prepared,
        scratch: &mut EchoScratch,
    ) -> Result<RangeReport> {
        let layout = &prepared.tables.layout;
        let echo = &mut scratch.echo;
        let doppler_report = if self.doppler { Some(self.measure_doppler(echo)?) } else { None };
        let samples = self.antennas as u64 * layout.res();
        let rss = self.floor(echo.energy() / samples as f64 - self.link.noise_w);
        let mut report = RangeReport {
            ap,
            range_m: self.link.range_from_power(rss.power_w),
            samples,
            floored: rss.floored,
            toa: None,
            aoa: None,
            variance_m2: None,
            features: None,
            doppler: doppler_report,
        };
        if let Some(search) = &self.angle_search {
            let array = &search.array;
            let est = aoa::estimate_angle_with(echo, search, &mut scratch.aoa);
            let phi = est.local_rad;
            // the AP's own view of its cos φ̂ accuracy: the bound at its measured echo power,
            // as if all of it were coherent (a ULA's information in cos φ is G at broadside)
            let coherent_snr = rss.power_w * layout.res() as f64 / self.link.noise_w;
            let std_u = (1.0 / (coherent_snr * array.angular_information(FRAC_PI_2))).sqrt();
            report.aoa = Some(AoaReport {
                bearing_rad: wrap_angle(axis_rad + phi),
                mirror_rad: array.mirrored().then(|| wrap_angle(axis_rad - phi)),
                angular_information: array.angular_information(phi),
                endfire_alias: array.may_alias(phi.cos(), std_u, ENDFIRE_SIGMAS),
            });
        }
        if self.ranging.uses_toa() {
            let est = toa::estimate_delay(echo, &prepared.search, &mut scratch.toa);
            let range_m = (SPEED_OF_LIGHT * est.delay_s / 2.0).max(MIN_SENSING_RANGE_M);
            report.toa = Some(ToaReport { range_m, rms_bandwidth_hz: layout.rms_bandwidth_hz() });
            if self.echo_features {
                report.features =
                    Some(toa::echo_features(echo, &prepared.search, &mut scratch.toa, est.delay_s));
            }
        }
        Ok(report)
    }

    /// Echo amplitude a at range `d_m` (eq. 3), with the range floored at
    /// [`MIN_SENSING_RANGE_M`] so that a target on top of an AP gives a large finite echo.
    pub fn amplitude(&self, d_m: f64) -> f64 {
        self.link.echo_power_w(d_m.max(MIN_SENSING_RANGE_M)).sqrt()
    }

    /// `Σ_{m,r} |y_m[r]|²` over M antennas and `res` REs at true range `d_m`.
    pub fn received_energy<R: Rng + ?Sized>(&self, d_m: f64, res: u64, rng: &mut R) -> f64 {
        let amplitude = self.amplitude(d_m);
        match self.sampler {
            Sampler::Exact => {
                let gain = self.fading.sample_gain_sum(self.antennas, rng);
                self.energy_given_gain(amplitude, res, gain, rng)
            }
            // (`Symbols` makes every ranging sense from the echo: this path is not taken)
            Sampler::PerRe | Sampler::Symbols => {
                let mut energy = 0.0;
                for _ in 0..self.antennas {
                    let alpha = self.fading.sample(rng);
                    energy += self.energy_per_re_given(amplitude, alpha, res, rng);
                }
                energy
            }
        }
    }

    /// The exact sampler given the fading gain ‖α‖² = Σ_m |α_m|², O(1): rotating the
    /// M·R-dimensional sample vector so that its mean a·(α_1 1_R, …, α_M 1_R) lies on the first
    /// axis gives `Σ|y|² = |a √R ‖α‖ + w|² + σ² · Gamma(M R − 1, 1)` with w ~ CN(0, σ²).
    /// ([`Fading::sample_gain_sum`] draws ‖α‖² exactly.)
    pub fn energy_given_gain<R: Rng + ?Sized>(
        &self,
        amplitude: f64,
        res: u64,
        gain: f64,
        rng: &mut R,
    ) -> f64 {
        let sigma2 = self.link.noise_w;
        let mean = amplitude * (res as f64 * gain).sqrt();
        let w = complex_gaussian(sigma2, rng);
        let along_mean = Complex::new(mean + w.re, w.im).norm_sq();
        let samples = self.antennas as f64 * res as f64;
        along_mean + sigma2 * gamma_unit(samples - 1.0, rng)
    }

    /// The reference sampler for one antenna with fading `alpha`: one noise draw per RE, O(R).
    pub fn energy_per_re_given<R: Rng + ?Sized>(
        &self,
        amplitude: f64,
        alpha: Complex,
        res: u64,
        rng: &mut R,
    ) -> f64 {
        let signal = Complex::new(amplitude * alpha.re, amplitude * alpha.im);
        let mut energy = 0.0;
        for _ in 0..res {
            let z = complex_gaussian(self.link.noise_w, rng);
            energy += Complex::new(signal.re + z.re, signal.im + z.im).norm_sq();
        }
        energy
    }

    /// Eq. (4): P̂ with `res` pilot REs per antenna; P̂ ≤ 0 is floored and flagged.
    pub fn estimate_power<R: Rng + ?Sized>(&self, d_m: f64, res: u64, rng: &mut R) -> RssEstimate {
        let samples = self.antennas as f64 * res as f64;
        self.floor(self.received_energy(d_m, res, rng) / samples - self.link.noise_w)
    }

    /// P̂ floored at [`Sensor::floor_w`], flagged when it was ≤ 0.
    fn floor(&self, p_hat: f64) -> RssEstimate {
        if p_hat > self.floor_w {
            RssEstimate { power_w: p_hat, floored: false }
        } else {
            RssEstimate { power_w: self.floor_w, floored: p_hat <= 0.0 }
        }
    }

    /// Eqs. (4)-(5): one range report of subnetwork `ap` at true range `d_m`.
    pub fn measure<R: Rng + ?Sized>(&self, ap: usize, d_m: f64, res: u64, rng: &mut R) -> RangeReport {
        let rss = self.estimate_power(d_m, res, rng);
        RangeReport {
            ap,
            range_m: self.link.range_from_power(rss.power_w),
            samples: self.antennas as u64 * res,
            floored: rss.floored,
            toa: None,
            aoa: None,
            variance_m2: None,
            features: None,
            doppler: None,
        }
    }
}

/// Truth-based counts of one sensing occasion, which only the world can make.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct OccasionEvents {
    /// ToA ranges more than [`OUTLIER_SIGMAS`] √CRLB from the true range.
    pub toa_outliers: u32,
    /// Reports of the occasion.
    pub reports: u32,
    /// Reports over a link in line of sight (a factory hall's; 0 elsewhere).
    pub los_reports: u32,
}

/// The simulated world of one trial: a deployment, the sensor and the world's random stream.
#[derive(Debug)]
pub struct SimulatedWorld<'a, R> {
    /// Ground truth.
    pub deployment: &'a Deployment,
    /// The receiver model.
    pub sensor: &'a Sensor,
    /// Noise and fading draws.
    pub rng: R,
    /// One entry per sensing occasion carried out, in order, when the sensor measures the
    /// per-subcarrier echo ([`Sensor::uses_echo`]); empty for the paper's RSS path, which has
    /// no truth-based event to count.
    pub events: Vec<OccasionEvents>,
    /// Where the target is now, m: the deployment's target until [`SimulatedWorld::move_target`]
    /// moves it (a track, docs/tracking.md).
    target: Point,
    /// Its velocity, m/s (zero until [`SimulatedWorld::set_velocity`]).
    velocity: (f64, f64),
    scratch: EchoScratch,
    /// Each sensing AP's echo is kept as CSI ([`SimulatedWorld::keep_echoes`]).
    keep_echoes: bool,
    /// The echoes kept since the last [`SimulatedWorld::take_echoes`], in the order of the reports.
    echoes: Vec<csi::Csi>,
}

impl<'a, R> SimulatedWorld<'a, R> {
    /// The world of `deployment` sensed by `sensor`, drawing from `rng`.
    pub fn new(deployment: &'a Deployment, sensor: &'a Sensor, rng: R) -> Self {
        let target = deployment.target;
        SimulatedWorld {
            deployment,
            sensor,
            rng,
            events: Vec::new(),
            target,
            velocity: (0.0, 0.0),
            scratch: EchoScratch::default(),
            keep_echoes: false,
            echoes: Vec::new(),
        }
    }

    /// From the next occasion on, keeps each sensing AP's echo as CSI ([`csi::Csi`]: the REs it
    /// received, the pilot symbols removed), which [`Sensor::sense_csi`] turns back into the
    /// same report, bit for bit. Only a world that draws its echoes symbol by symbol has them:
    /// `sensing.sampler = "symbols"` (or `sensing.doppler`). Keeping them draws nothing: the
    /// reports are those of a world that does not keep them.
    pub fn keep_echoes(&mut self, keep: bool) -> Result<()> {
        if keep
            && !(self.sensor.uses_echo() && (self.sensor.sampler == Sampler::Symbols || self.sensor.doppler))
        {
            return Err(crate::error::Error::invalid(
                "sensing.sampler",
                format!("{:?}", self.sensor.sampler).to_lowercase(),
                "the world keeps its echoes as CSI only when it draws them symbol by symbol: set \
                 sensing.sampler = \"symbols\" (or sensing.doppler = true)",
            ));
        }
        self.keep_echoes = keep;
        Ok(())
    }

    /// The echoes kept since the last call ([`SimulatedWorld::keep_echoes`]), one per report
    /// sensed, in order.
    pub fn take_echoes(&mut self) -> Vec<csi::Csi> {
        std::mem::take(&mut self.echoes)
    }

    /// Puts the target at `p` (m) for the occasions that follow (the APs, their arrays and a
    /// hall's links stay those of the deployment).
    pub fn move_target(&mut self, p: Point) {
        self.target = p;
    }

    /// Where the target is, m.
    pub fn target(&self) -> Point {
        self.target
    }

    /// Gives the target the velocity `v` (m/s) for the occasions that follow: the range rates
    /// of its echoes (their Doppler shift with `sensing.doppler`).
    pub fn set_velocity(&mut self, v: (f64, f64)) {
        self.velocity = v;
    }

    /// The true rate of change of the horizontal range from AP `n`, m/s.
    fn range_rate(&self, n: usize) -> f64 {
        let u = self.target - self.deployment.aps[n];
        let d = u.norm();
        if d < 1e-12 { 0.0 } else { (u.x * self.velocity.0 + u.y * self.velocity.1) / d }
    }

    /// The true distance from AP `n` to the target, m.
    fn range(&self, n: usize) -> f64 {
        self.deployment.aps[n].distance(self.target)
    }

    /// The true bearing of the target from AP `n`, rad.
    fn bearing(&self, n: usize) -> f64 {
        let v = self.target - self.deployment.aps[n];
        v.y.atan2(v.x)
    }
}

impl<R: Rng> RangeSource for SimulatedWorld<'_, R> {
    fn sense(&mut self, plan: &SensingPlan, out: &mut Vec<RangeReport>) -> Result<()> {
        plan.check(self.deployment.aps.len())?;
        if self.sensor.uses_echo() {
            let mut events = OccasionEvents::default();
            for &n in &plan.subset {
                let dep = self.deployment;
                // in a factory hall, the link of the trial (in a hall with machines, in the state
                // the target's position now gives it) and the 3-D range
                let link = dep.link_at(n, self.target);
                let range_m = match &self.sensor.hall {
                    Some(hall) => hall.range_3d(self.range(n)),
                    None => self.range(n),
                };
                let look = Look {
                    range_m,
                    bearing_rad: self.bearing(n),
                    axis_rad: dep.axis(n),
                    range_rate_mps: self.range_rate(n) * self.range(n) / range_m.max(1e-12),
                };
                let (report, ev) = self.sensor.measure_echo_link(
                    n,
                    look,
                    link,
                    plan.rbs_per_ap,
                    &mut self.rng,
                    &mut self.scratch,
                )?;
                if self.keep_echoes {
                    let echo = &self.scratch.echo;
                    self.echoes.push(csi::Csi {
                        y: echo.symbol_y.clone(),
                        antennas: echo.antennas,
                        subcarriers: echo.subcarriers,
                        symbols: echo.symbols,
                        noise_w: self.sensor.link.noise_w,
                    });
                }
                events.toa_outliers += u32::from(ev.toa_outlier);
                events.reports += 1;
                events.los_reports += u32::from(link.is_some_and(|l| l.los));
                out.push(report);
            }
            self.events.push(events);
        } else {
            // the paper's RSS path has no truth-based event to count
            let res = self.sensor.res_per_rb as u64 * plan.rbs_per_ap as u64;
            for &n in &plan.subset {
                let d = self.range(n);
                out.push(self.sensor.measure(n, d, res, &mut self.rng));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::montecarlo::stats::Summary;
    use crate::params::{FadingKind, TdlProfile, ToaEstimatorKind};
    use crate::test_support::{ks_two_sample, ks_two_sample_critical};
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn sensor(fading: FadingKind, antennas: u32, sampler: Sampler) -> Sensor {
        let mut s = Scenario::default();
        s.channel.fading = fading;
        s.channel.antennas = antennas;
        s.sensing.sampler = sampler;
        Sensor::new(&s)
    }

    #[test]
    fn noise_free_range_is_exact() {
        for sampler in [Sampler::Exact, Sampler::PerRe] {
            let mut s = sensor(FadingKind::Awgn, 4, sampler);
            s.link.noise_w = 0.0;
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
            for d in [0.5, 17.0, 141.4, 282.8] {
                let r = s.measure(0, d, 168, &mut rng);
                assert!((r.range_m / d - 1.0).abs() < 1e-12, "{sampler:?} d={d}: {}", r.range_m);
                assert!(!r.floored);
                assert_eq!(r.samples, 4 * 168);
            }
        }
    }

    #[test]
    fn exact_and_per_re_samplers_agree_in_distribution() {
        // KS critical value at α = 0.001 for n = m: 1.95·sqrt(2/n).
        let n = 4000;
        let critical = 1.95 * (2.0 / n as f64).sqrt();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(2024);
        for (fading, m, d) in [
            (FadingKind::Awgn, 1, 150.0),
            (FadingKind::Awgn, 1, 300.0),
            (FadingKind::Rayleigh, 1, 100.0),
            (FadingKind::Rayleigh, 4, 200.0),
            (FadingKind::Rician, 2, 120.0),
        ] {
            let fast = sensor(fading, m, Sampler::Exact);
            let slow = sensor(fading, m, Sampler::PerRe);
            let a: Vec<f64> = (0..n).map(|_| fast.received_energy(d, 168, &mut rng)).collect();
            let b: Vec<f64> = (0..n).map(|_| slow.received_energy(d, 168, &mut rng)).collect();
            let ks = ks_two_sample(a, b);
            assert!(ks < critical, "{fading:?} M={m} d={d}: KS = {ks} ≥ {critical}");
        }
    }

    #[test]
    fn samplers_differ_when_they_should() {
        // The KS check above can fail: a sampler using half the REs is detected.
        let n = 4000;
        let critical = 1.95 * (2.0 / n as f64).sqrt();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
        let s = sensor(FadingKind::Awgn, 1, Sampler::Exact);
        let a: Vec<f64> = (0..n).map(|_| s.received_energy(200.0, 168, &mut rng) / 168.0).collect();
        let b: Vec<f64> = (0..n).map(|_| s.received_energy(200.0, 84, &mut rng) / 84.0).collect();
        assert!(ks_two_sample(a, b) > critical);
    }

    #[test]
    fn rss_estimator_is_unbiased() {
        // E[P̂] = a² (eq. 4) and Var[P̂] = (2 a² σ² + σ⁴)/(M R) for AWGN and complex noise.
        let s = sensor(FadingKind::Awgn, 1, Sampler::Exact);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(77);
        let d = 200.0;
        let a2 = s.link.echo_power_w(d);
        let sigma2 = s.link.noise_w;
        let n = 100_000;
        let xs: Vec<f64> = (0..n).map(|_| s.received_energy(d, 168, &mut rng) / 168.0 - sigma2).collect();
        let Summary { mean, std, .. } = Summary::of(&xs);
        let var = std * std;
        let true_var = (2.0 * a2 * sigma2 + sigma2 * sigma2) / 168.0;
        assert!((mean - a2).abs() < 5.0 * (true_var / n as f64).sqrt());
        assert!((var / true_var - 1.0).abs() < 0.02, "{}", var / true_var);
    }

    #[test]
    fn range_variance_attains_the_complex_noise_crlb_at_high_snr() {
        // docs/model.md, complex noise: Var(d̂) → d²σ²/(8a²R), half of eq. (20), at high SNR.
        for (d, m) in [(30.0, 1u32), (45.0, 4)] {
            let s = sensor(FadingKind::Awgn, m, Sampler::Exact);
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(31);
            let n = 40_000;
            let samples = m as u64 * 168;
            let ds: Vec<f64> = (0..n).map(|_| s.measure(0, d, 168, &mut rng).range_m).collect();
            let var = Summary::of(&ds).std.powi(2);
            let bound = crate::bounds::crlb_range_complex(&s.link, d, samples);
            // the sample variance has relative std sqrt(2/n) = 0.7 %; the 1/SNR² term adds < 0.1 %
            assert!((var / bound - 1.0).abs() < 0.04, "d = {d}, M = {m}: var/CRLB = {}", var / bound);
            let paper = crate::bounds::crlb_range_paper(&s.link, d, samples);
            assert!(var < 0.6 * paper, "the estimator beats the real-noise bound of eq. (20)");
        }
    }

    #[test]
    fn noise_dominated_estimates_are_floored_and_counted() {
        let s = sensor(FadingKind::Rayleigh, 1, Sampler::Exact);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
        let reports: Vec<RangeReport> = (0..20_000).map(|_| s.measure(0, 280.0, 168, &mut rng)).collect();
        let floored = reports.iter().filter(|r| r.floored).count();
        assert!(floored > 0, "deep fades at 280 m must sometimes leave P̂ ≤ 0");
        assert!(reports.iter().all(|r| r.range_m.is_finite() && r.range_m > 0.0));
        let floor_range = s.link.range_from_power(s.floor_w);
        assert!(reports.iter().filter(|r| r.floored).all(|r| r.range_m == floor_range));
    }

    /// A sensor of `fading` with ToA ranging on `pilots` (comb of `l` symbols).
    fn toa_sensor(fading: FadingKind, antennas: u32, pilots: PilotKind, l: u32, sampler: Sampler) -> Sensor {
        let mut s = Scenario::default();
        s.channel.fading = fading;
        s.channel.antennas = antennas;
        s.channel.tdl_profile = TdlProfile::A;
        s.sensing.sampler = sampler;
        s.sensing.ranging = Ranging::Toa;
        s.sensing.pilots = pilots;
        s.sensing.comb_symbols = l;
        Sensor::new(&s)
    }

    #[test]
    fn noise_free_toa_range_is_exact() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(8);
        let mut scratch = EchoScratch::default();
        for (pilots, l) in [(PilotKind::Contiguous, 1), (PilotKind::Comb, 1), (PilotKind::Comb, 7)] {
            for (fading, m) in [(FadingKind::Awgn, 1), (FadingKind::Rician, 3), (FadingKind::Rayleigh, 2)] {
                for estimator in [
                    ToaEstimatorKind::Peak,
                    ToaEstimatorKind::FirstPath,
                    ToaEstimatorKind::WindowedFirstPath,
                    ToaEstimatorKind::Music,
                ] {
                    for sampler in [Sampler::Exact, Sampler::PerRe] {
                        let mut s = toa_sensor(fading, m, pilots, l, sampler);
                        s.link.noise_w = 0.0;
                        s.toa.kind = estimator;
                        for d in [0.7, 23.0, 141.4, 282.8] {
                            let (r, ev) = s.measure_echo(0, d, 1, &mut rng, &mut scratch).unwrap();
                            let toa = r.toa.unwrap();
                            // beyond the unambiguous range (188.6 m for L = 7) the range wraps
                            let expected = d % s.layout(1).unwrap().unambiguous_range_m();
                            assert!(
                                (toa.range_m - expected).abs() < 1e-6,
                                "{pilots:?} L={l} {fading:?} M={m} {estimator:?} {sampler:?} d={d}: {}",
                                toa.range_m
                            );
                            // (without noise the bound is 0: every rounding error is an "outlier")
                            let _ = ev;
                            let layout = s.layout(1).unwrap();
                            assert_eq!(toa.rms_bandwidth_hz, layout.rms_bandwidth_hz());
                            assert_eq!(r.samples, m as u64 * 168);
                            if fading == FadingKind::Awgn {
                                assert!(
                                    (r.range_m / d - 1.0).abs() < 1e-9,
                                    "RSS from the echo: {}",
                                    r.range_m
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn exact_and_per_re_echoes_agree_in_distribution() {
        // the per-subcarrier statistic, the received energy and the ToA range of the exact
        // sampler against the per-RE reference (random QPSK pilots), flat and frequency-selective
        let n = 2000;
        let critical = ks_two_sample_critical(n, n);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(2026);
        let mut scratch = EchoScratch::default();
        for (fading, m, pilots, l, d) in [
            (FadingKind::Awgn, 1, PilotKind::Contiguous, 1, 200.0),
            (FadingKind::Rayleigh, 2, PilotKind::Comb, 2, 150.0),
            (FadingKind::Rician, 1, PilotKind::Comb, 14, 120.0),
            (FadingKind::Tdl, 1, PilotKind::Comb, 4, 180.0),
        ] {
            let mut stats: Vec<[Vec<f64>; 4]> = Vec::new();
            for sampler in [Sampler::Exact, Sampler::PerRe] {
                let s = toa_sensor(fading, m, pilots, l, sampler);
                let mut columns: [Vec<f64>; 4] = Default::default();
                for _ in 0..n {
                    let (r, _) = s.measure_echo(0, d, 1, &mut rng, &mut scratch).unwrap();
                    let e = &scratch.echo;
                    columns[0].push(e.y[0].re);
                    columns[1].push(e.y[e.subcarriers - 1].norm_sqr());
                    columns[2].push(e.energy());
                    columns[3].push(r.toa.unwrap().range_m);
                }
                stats.push(columns);
            }
            let [exact, per_re] = [&stats[0], &stats[1]];
            for (what, (a, b)) in
                ["Re Y[0]", "|Y[n-1]|^2", "energy", "ToA range"].iter().zip(exact.iter().zip(per_re))
            {
                let ks = ks_two_sample(a.clone(), b.clone());
                assert!(ks < critical, "{fading:?} M={m} {pilots:?} L={l}, {what}: KS = {ks} >= {critical}");
            }
        }
    }

    #[test]
    fn rss_from_the_echo_agrees_with_the_exact_rss_sampler() {
        // eq. (4) from the per-subcarrier samples against today's O(1) sampler of the energy
        let n = 4000;
        let critical = ks_two_sample_critical(n, n);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
        let mut scratch = EchoScratch::default();
        for (fading, m, pilots, l, d) in [
            (FadingKind::Awgn, 1, PilotKind::Comb, 1, 250.0),
            (FadingKind::Rayleigh, 1, PilotKind::Contiguous, 1, 150.0),
            (FadingKind::Rayleigh, 4, PilotKind::Comb, 7, 200.0),
            (FadingKind::Rician, 2, PilotKind::Comb, 2, 180.0),
        ] {
            let echo = toa_sensor(fading, m, pilots, l, Sampler::Exact);
            let exact = sensor(fading, m, Sampler::Exact);
            let a: Vec<f64> = (0..n)
                .map(|_| echo.measure_echo(0, d, 1, &mut rng, &mut scratch).unwrap().0.range_m)
                .collect();
            let b: Vec<f64> = (0..n).map(|_| exact.measure(0, d, 168, &mut rng).range_m).collect();
            let ks = ks_two_sample(a, b);
            assert!(ks < critical, "{fading:?} M={m} {pilots:?} L={l}: KS = {ks} >= {critical}");
        }
    }

    #[test]
    fn steering_changes_no_law_of_the_range_statistics() {
        // the coherent steering (angles measured) against independent antennas (range-only
        // rangings): the RSS range and the ToA range of the same echo agree in distribution,
        // Rician M = 4 (one common specular phase + e^{jθ_m}) and AWGN M = 4
        let n = 3000;
        let critical = ks_two_sample_critical(n, n);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(12);
        let mut scratch = EchoScratch::default();
        for fading in [FadingKind::Rician, FadingKind::Awgn] {
            let plain = toa_sensor(fading, 4, PilotKind::Comb, 1, Sampler::Exact);
            let mut s = Scenario::default();
            s.channel.fading = fading;
            s.channel.antennas = 4;
            s.sensing.ranging = Ranging::ToaAoa;
            s.sensing.pilots = PilotKind::Comb;
            let steered = Sensor::new(&s);
            let look = Look { range_m: 150.0, bearing_rad: 1.1, axis_rad: 0.2, range_rate_mps: 0.0 };
            let mut draw = |sensor: &Sensor| {
                let (r, _) = sensor.measure_echo_at(0, look, 1, &mut rng, &mut scratch).unwrap();
                (r.range_m, r.toa.unwrap().range_m)
            };
            let a: Vec<(f64, f64)> = (0..n).map(|_| draw(&plain)).collect();
            let b: Vec<(f64, f64)> = (0..n).map(|_| draw(&steered)).collect();
            for (what, pick) in [("RSS", 0), ("ToA", 1)] {
                let get = |v: &[(f64, f64)]| {
                    v.iter().map(|x| if pick == 0 { x.0 } else { x.1 }).collect::<Vec<_>>()
                };
                let ks = ks_two_sample(get(&a), get(&b));
                assert!(ks < critical, "{fading:?} {what}: KS = {ks} >= {critical}");
            }
        }
    }

    #[test]
    fn a_different_echo_is_detected() {
        // the checks above can fail: a target 5 cm farther (a third of the ToA std at 150 m)
        let n = 2000;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(6);
        let mut scratch = EchoScratch::default();
        let mut range = |s: &Sensor, d: f64| {
            s.measure_echo(0, d, 1, &mut rng, &mut scratch).unwrap().0.toa.unwrap().range_m
        };
        let exact = toa_sensor(FadingKind::Awgn, 1, PilotKind::Comb, 2, Sampler::Exact);
        let per_re = toa_sensor(FadingKind::Awgn, 1, PilotKind::Comb, 2, Sampler::PerRe);
        let a: Vec<f64> = (0..n).map(|_| range(&exact, 150.0)).collect();
        let b: Vec<f64> = (0..n).map(|_| range(&per_re, 150.05)).collect();
        assert!(ks_two_sample(a, b) > ks_two_sample_critical(n, n));
    }
}
