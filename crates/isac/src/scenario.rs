//! A complete scenario: the parameters of every concept ([`crate::params`]) composed, with the
//! checks that involve several of them (K against N and the ranging, the grid against the
//! bandwidth, the comb against the frame, the pilots against the channel's delays, the size of
//! an exhaustive search) and the warnings for legal but questionable settings.
//!
//! [`Scenario::default()`] is the paper's configuration, with the ambiguities resolved as in
//! docs/model.md. Every field is public and (de)serialisable, so a scenario file that is empty
//! means "the paper". [`Scenario::validate`] checks every value and names the offending
//! parameter by its dotted path.

use crate::channel::tdl::max_normalised_delay;
use crate::error::{Error, Result, check};
use crate::params::radio::Numerology;
use crate::params::selection::binomial;
use crate::params::*;
use crate::pilots::PilotLayout;
use serde::{Deserialize, Serialize};

/// The random waypoints' step between two epochs covers at most this many diagonals of the area.
pub const ROUNDS_PER_STEP: f64 = 1000.0;

/// A complete simulation scenario: the world and the edge server's configuration.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// Random drop of APs, target and users.
    pub deployment: DeploymentParams,
    /// Link budget of the sensing and communication links.
    pub radio: RadioParams,
    /// Sensing-channel fading and receive antennas.
    pub channel: ChannelParams,
    /// Frame structure (eq. 1) and resource grid.
    pub frame: FrameParams,
    /// RSS measurement (eqs. 4-5).
    pub sensing: SensingParams,
    /// Subset selection (P1.1, eqs. 10-13).
    pub selection: SelectionParams,
    /// Gauss-Newton WLS (P2, eqs. 14-17) and the tracker.
    pub estimator: EstimatorParams,
    /// How the target moves (docs/tracking.md; default: it stands still).
    pub target: TargetParams,
    /// The track: epochs, their spacing, burn-in and loss threshold (default: one epoch).
    pub track: TrackParams,
}

impl Scenario {
    /// Checks every parameter; the error names the first offending one.
    pub fn validate(&self) -> Result<()> {
        self.deployment.validate()?;
        self.radio.validate()?;
        self.radio.link_budget().check()?;
        self.channel.validate()?;
        self.frame.validate()?;
        self.validate_numerology()?;
        let (d, r) = (&self.deployment, &self.radio);
        let grid_bw = self.frame.n_rb as f64 * self.frame.subcarriers_per_rb as f64 * r.subcarrier_spacing_hz;
        if grid_bw > r.bandwidth_hz * (1.0 + 1e-9) {
            return Err(Error::invalid(
                "frame.n_rb",
                self.frame.n_rb,
                format!(
                    "{} RBs of {} subcarriers at {} Hz need {grid_bw} Hz, more than radio.bandwidth_hz = {}",
                    self.frame.n_rb, self.frame.subcarriers_per_rb, r.subcarrier_spacing_hz, r.bandwidth_hz
                ),
            ));
        }

        let sn = &self.sensing;
        sn.validate()?;
        check::within("sensing.comb_symbols", sn.comb_symbols as u64, 1, self.frame.symbols_per_rb as u64)?;
        if sn.pilots == PilotKind::Comb && !self.frame.res_per_rb().is_multiple_of(sn.comb_symbols) {
            return Err(Error::invalid(
                "sensing.comb_symbols",
                sn.comb_symbols,
                format!("L must divide the R = {} REs of an RB", self.frame.res_per_rb()),
            ));
        }
        let s = &self.selection;
        // with angles one report locates the target; with the EKF the track's prediction
        // supplies what fewer than 3 ranges lack
        if self.sensing.ranging.uses_aoa() || self.estimator.tracker == TrackerKind::Ekf {
            check::at_least("selection.k", s.k as u64, 1)?;
        } else {
            check::at_least("selection.k", s.k as u64, 3)?;
        }
        check::not_above("selection.k", s.k as u64, "deployment.n_aps", d.n_aps as u64)?;
        s.validate()?;
        if s.selector == SelectorKind::Exhaustive {
            let subsets = binomial(d.n_aps as u64, s.k as u64);
            if subsets > EXHAUSTIVE_LIMIT {
                return Err(Error::invalid(
                    "selection.selector",
                    "exhaustive",
                    format!(
                        "C({}, {}) = {subsets:.3e} subsets is beyond {EXHAUSTIVE_LIMIT:.0e}; use \"branch_and_bound\" (exact, same result)",
                        d.n_aps, s.k
                    ),
                ));
            }
        }

        self.estimator.validate()?;
        self.validate_angles()?;
        self.validate_hall()?;
        self.validate_machines()?;
        self.validate_nlos()?;
        self.validate_track()?;
        // one RB has the comb's widest spacing: its layout existing and holding K APs is
        // necessary for any RB count (whether the channel aliases, and MUSIC's sub-band and
        // order, depend on the count, which the methods give: [`Scenario::validate_pilots`])
        self.validate_capacity(&self.pilot_layout(1)?, 1)
    }

    /// The handling of blocked links needs a report to spare: more measurements than the two
    /// unknowns and one to test once a report is set aside.
    fn validate_nlos(&self) -> Result<()> {
        if self.selection.los_aware.is_on() && self.channel.fading != FadingKind::Inf {
            return Err(Error::invalid(
                "selection.los_aware",
                self.selection.los_aware.name(),
                "weighs candidates by a factory hall's P_LOS: only with channel.fading = \"inf\"",
            ));
        }
        let e = &self.estimator;
        if self.sensing.echo_features && !self.sensing.ranging.uses_toa() {
            return Err(Error::invalid(
                "sensing.echo_features",
                true,
                format!(
                    "the features come from the echo's delay profile: a ToA ranging is needed (sensing.ranging = \
                     \"{}\")",
                    self.sensing.ranging.name()
                ),
            ));
        }
        if e.toa_variance == crate::params::ToaVariance::Multipath && !self.sensing.echo_features {
            return Err(Error::invalid(
                "estimator.toa_variance",
                "multipath",
                "adds the multipath variance of each report's echo features: needs sensing.echo_features = true",
            ));
        }
        if self.selection.reported_multipath && e.toa_variance != crate::params::ToaVariance::Multipath {
            return Err(Error::invalid(
                "selection.reported_multipath",
                true,
                "weighs the APs by the multipath variance of their reports: needs estimator.toa_variance = \"multipath\"",
            ));
        }
        if let Some(r) = e.los_ratio_min
            && !self.sensing.echo_features
        {
            return Err(Error::invalid(
                "estimator.los_ratio_min",
                r,
                "judges the reports by their echo features: needs sensing.echo_features = true",
            ));
        }
        if e.nlos == crate::params::NlosMode::None {
            return Ok(());
        }
        // a range per report, and a bearing with the angle rangings: the occasion's reports
        // must leave a degree of freedom after one of them is set aside
        let (per, needed) = if self.sensing.ranging.uses_aoa() { (2, 3) } else { (1, 4) };
        if self.selection.k < needed && e.fuse == crate::params::ReportFusion::Latest {
            return Err(Error::invalid(
                "estimator.nlos",
                e.nlos.name(),
                format!(
                    "needs more measurements than the two unknowns and one to test after one report is set \
                     aside: selection.k = {} gives {} per occasion ({} per report); use K >= {needed} or \
                     estimator.fuse = \"all\"",
                    self.selection.k,
                    per * self.selection.k,
                    if per == 2 { "a range and a bearing" } else { "a range" }
                ),
            ));
        }
        Ok(())
    }

    /// The target's motion, the track and the tracker (docs/tracking.md).
    fn validate_track(&self) -> Result<()> {
        if self.sensing.doppler {
            if !self.sensing.ranging.uses_toa() {
                return Err(Error::invalid(
                    "sensing.doppler",
                    true,
                    format!(
                        "the Doppler shift is measured on the per-subcarrier echo: a ToA ranging is needed \
                         (sensing.ranging = \"{}\")",
                        self.sensing.ranging.name()
                    ),
                ));
            }
            let symbols = self.pilot_layout(1)?.symbols;
            if symbols < 2 {
                return Err(Error::invalid(
                    "sensing.doppler",
                    true,
                    format!(
                        "the Doppler shift needs L >= 2 pilot symbols per subcarrier; the layout has L = {symbols} \
                         (sensing.comb_symbols)"
                    ),
                ));
            }
        }
        self.target.validate()?;
        self.track.validate()?;
        let d = &self.deployment;
        if let Some(p) = self
            .target
            .waypoints
            .iter()
            .find(|p| !(0.0..=d.area_width_m).contains(&p[0]) || !(0.0..=d.area_height_m).contains(&p[1]))
        {
            return Err(Error::invalid(
                "target.waypoints",
                format!("[{}, {}]", p[0], p[1]),
                format!("must lie in the area [0, {}] x [0, {}] m", d.area_width_m, d.area_height_m),
            ));
        }
        // the random waypoints walk leg by leg: a step may take at most a thousand rounds of
        // the area (a few thousand legs, far below the model's bound on legs per step)
        let diagonal = d.area_width_m.hypot(d.area_height_m);
        let step_m = self.target.speed_mps * self.epoch_s();
        if self.target.motion == MotionKind::RandomWaypoint && step_m > ROUNDS_PER_STEP * diagonal {
            return Err(Error::invalid(
                "target.speed_mps",
                self.target.speed_mps,
                format!(
                    "the random waypoints would cover {step_m:.3e} m between two epochs ({} ms), more than \
                     {ROUNDS_PER_STEP} times the area's {diagonal:.1} m diagonal",
                    self.epoch_s() * 1e3
                ),
            ));
        }
        let e = &self.estimator;
        if e.tracker == TrackerKind::Ekf {
            if e.nlos != NlosMode::None || e.los_ratio_min.is_some() {
                return Err(Error::invalid(
                    "estimator.nlos",
                    e.nlos.name(),
                    "the EKF takes every report with its variance: the handling of blocked links (estimator.nlos, \
                     estimator.los_ratio_min) works on WLS fixes (use estimator.tracker = \"kalman\")",
                ));
            }
            if e.fuse != ReportFusion::Latest {
                return Err(Error::invalid(
                    "estimator.fuse",
                    "all",
                    "the EKF takes each occasion's reports once, at their own time: needs estimator.fuse = \"latest\"",
                ));
            }
        }
        Ok(())
    }

    /// Whether the scenario is a track (several epochs, a moving target or a tracker) rather
    /// than the paper's single localization.
    pub fn is_track(&self) -> bool {
        self.track.epochs > 1
            || self.target.motion != MotionKind::Static
            || self.estimator.tracker != TrackerKind::None
    }

    /// T_e, the time between epochs, s.
    pub fn epoch_s(&self) -> f64 {
        self.track.epoch_ms.unwrap_or(self.frame.frame_ms) * 1e-3
    }

    /// T_sym, the OFDM symbol period with its cyclic prefix, s: one slot (1 ms at 15 kHz,
    /// halved per numerology step) over its `frame.symbols_per_rb` symbols (71.4 µs at 15 kHz).
    pub fn symbol_s(&self) -> f64 {
        1e-3 * (15e3 / self.radio.subcarrier_spacing_hz) / f64::from(self.frame.symbols_per_rb)
    }

    /// The time from one sensing occasion to the next, T_s + T_L, s.
    pub fn occasion_s(&self) -> f64 {
        (self.frame.sensing_ms + self.frame.feedback_ms) * 1e-3
    }

    /// The factory hall of `channel.fading = "inf"` (docs/factory.md): its clutter, heights and
    /// the deployment area as its floor; `None` for any other fading.
    pub fn hall(&self) -> Option<crate::channel::inf::Hall> {
        crate::channel::inf::Hall::new(&self.channel, &self.deployment, self.radio.wavelength_m)
    }

    /// The Boolean model of a drawn hall's machines (`channel.hall_layout = "drawn"`,
    /// docs/hall.md): the clutter's density and height, boxes of `channel.machine_size_m`.
    pub fn machine_model(&self) -> Option<crate::channel::machines::MachineModel> {
        if self.channel.hall_layout != HallLayout::Drawn || self.channel.fading != FadingKind::Inf {
            return None;
        }
        let (r, _, h_c) = self.channel.clutter();
        Some(crate::channel::machines::MachineModel {
            area: self.deployment.area(),
            density: r,
            size_m: self.channel.machine_size(),
            height_m: h_c,
        })
    }

    /// The floor plan of `channel.hall_layout = "plan"`: `channel.machines` on the deployment
    /// area under `channel.hall_height_m`, validated; `None` for the other layouts.
    pub fn floor_plan(&self) -> Result<Option<crate::floor_plan::FloorPlan>> {
        if self.channel.hall_layout != HallLayout::Plan {
            return Ok(None);
        }
        let machines =
            self.channel.machines.iter().map(|r| crate::floor_plan::Machine::from_row(*r)).collect();
        crate::floor_plan::FloorPlan::new(
            self.deployment.area(),
            self.channel.hall_height_m,
            machines,
            "channel.machines",
        )
        .map(Some)
    }

    /// The edge server is given the hall's floor plan: a map-aware option is on
    /// (`selection.los_aware = "map"`, `estimator.nlos = "map" | "map_residual_test"`,
    /// `selection.first = "coverage"`).
    pub fn uses_floor_plan(&self) -> bool {
        self.selection.los_aware == LosAware::Map
            || self.estimator.nlos.uses_map()
            || self.selection.first == FirstSubset::Coverage
    }

    /// A hall with machines (docs/hall.md): its plan valid with free floor for the target and
    /// the APs, and the map-aware options only where there is a map.
    fn validate_machines(&self) -> Result<()> {
        let layout = self.channel.hall_layout;
        let map_options = [
            ("selection.los_aware", self.selection.los_aware == LosAware::Map, "map"),
            ("estimator.nlos", self.estimator.nlos.uses_map(), self.estimator.nlos.name()),
            ("selection.first", self.selection.first == FirstSubset::Coverage, "coverage"),
        ];
        if !layout.has_machines() {
            if let Some((name, _, value)) = map_options.iter().find(|(_, on, _)| *on) {
                return Err(Error::invalid(
                    *name,
                    value,
                    "consults the hall's floor plan: needs a hall with machines (channel.fading = \"inf\" and \
                     channel.hall_layout = \"drawn\" or \"plan\")",
                ));
            }
            if self.deployment.ap_placement != crate::params::ApPlacement::Floor {
                return Err(Error::invalid(
                    "deployment.ap_placement",
                    self.deployment.ap_placement.name(),
                    "puts the APs on machines: needs channel.hall_layout = \"drawn\" or \"plan\"",
                ));
            }
            return Ok(());
        }
        let Some(hall) = self.hall() else { return Ok(()) };
        let (h_ap, h_ut) = (hall.ap_height_m, hall.target_height_m);
        let on_machines = self.deployment.ap_placement == crate::params::ApPlacement::Machines;
        if let Some(plan) = self.floor_plan()? {
            // free floor for the target (and the APs) on a fine grid of the floor
            let g = 512u32;
            let pts: Vec<crate::geometry::Point> = plan.area().grid(g).collect();
            if !pts.iter().any(|p| !plan.inside(*p, h_ut)) {
                return Err(Error::invalid(
                    "channel.machines",
                    format!("{} machines", plan.machines().len()),
                    format!("no free floor left for the target ({g} × {g} points of the floor tried)"),
                ));
            }
            let ap_place = |p: &crate::geometry::Point| match on_machines {
                false => !plan.inside(*p, h_ap),
                true => plan.top_at(*p).is_some_and(|t| t < h_ap),
            };
            if !pts.iter().any(ap_place) {
                let (name, why) = if on_machines {
                    (
                        "deployment.ap_placement",
                        format!("no machine of the plan is below the APs' antennas ({h_ap} m)"),
                    )
                } else {
                    ("channel.machines", "no free floor left for the APs".to_string())
                };
                return Err(Error::invalid(name, self.deployment.ap_placement.name(), why));
            }
        } else if on_machines && hall.clutter_height_m >= h_ap {
            return Err(Error::invalid(
                "deployment.ap_placement",
                "machines",
                format!(
                    "the drawn machines ({} m, the clutter height) reach the APs' antennas ({h_ap} m): raise \
                     deployment.ap_height_m above them",
                    hall.clutter_height_m
                ),
            ));
        }
        Ok(())
    }

    /// The heights of a factory hall (docs/factory.md): only with `channel.fading = "inf"`, the
    /// APs and the target between the floor and the ceiling.
    fn validate_hall(&self) -> Result<()> {
        let d = &self.deployment;
        let heights =
            [("deployment.ap_height_m", d.ap_height_m), ("deployment.target_height_m", d.target_height_m)];
        let Some(hall) = self.hall() else {
            if let Some((name, _)) = heights.iter().find(|(_, h)| h.is_some()) {
                return Err(Error::invalid(
                    *name,
                    "given",
                    "heights describe the factory hall: only with channel.fading = \"inf\"",
                ));
            }
            return Ok(());
        };
        let ceiling = self.channel.hall_height_m;
        for (name, h) in [
            ("deployment.ap_height_m", hall.ap_height_m),
            ("deployment.target_height_m", hall.target_height_m),
        ] {
            if !(h.is_finite() && (0.0..=ceiling).contains(&h)) {
                return Err(Error::invalid(
                    name,
                    h,
                    format!(
                        "must lie between the floor (0 m) and the ceiling (channel.hall_height_m = {ceiling} m)"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// τ_max, the latest delay a first-path search considers (docs/multipath.md): the round trip
    /// of `sensing.max_range_m` (absent: the area's diagonal) plus the channel's longest tap, s.
    pub fn max_delay_s(&self) -> f64 {
        let d = &self.deployment;
        // the diagonal, in 3-D in a factory hall
        let diagonal = d.area_width_m.hypot(d.area_height_m);
        let diagonal = self.hall().map_or(diagonal, |h| diagonal.hypot(h.height_offset_m()));
        let range = self.sensing.max_range_m.unwrap_or(diagonal);
        2.0 * range / crate::units::SPEED_OF_LIGHT + self.channel_tail_s()
    }

    /// The channel's longest tap after the direct echo, s: 0 for flat fading.
    pub fn channel_tail_s(&self) -> f64 {
        match self.channel.fading {
            FadingKind::Tdl => {
                max_normalised_delay(self.channel.tdl_profile) * self.channel.delay_spread_ns * 1e-9
            }
            FadingKind::Inf => self.hall().map_or(0.0, |h| h.channel_tail_s()),
            _ => 0.0,
        }
    }

    /// Fills in what `radio.numerology` = μ fixes, for every parameter the user did not give
    /// (`given(dotted path)` is false): Δf = 15·2^μ kHz, the frame's 10·2^μ slots, the sensing
    /// time T_s of F_S slots, the carrier of [`Numerology::default_bandwidth_hz`] and its largest
    /// N_RB. Parameters the user gave are kept, and [`Scenario::validate`] checks them against μ.
    /// Without a numerology nothing changes. (The front ends call this; they know what was given.)
    pub fn follow_numerology(&mut self, given: impl Fn(&str) -> bool) {
        let Some(mu) = self.radio.numerology else { return };
        let nu = Numerology(mu.min(crate::params::radio::MAX_NUMEROLOGY));
        let (r, f) = (&mut self.radio, &mut self.frame);
        if !given("radio.subcarrier_spacing_hz") {
            r.subcarrier_spacing_hz = nu.subcarrier_spacing_hz();
        }
        if !given("radio.bandwidth_hz") {
            r.bandwidth_hz = nu.default_bandwidth_hz();
        }
        if !given("frame.n_rb")
            && let Some(max) = r.max_rbs()
        {
            f.n_rb = max;
        }
        if !given("frame.slots_per_frame") {
            f.slots_per_frame = (f.frame_ms / nu.slot_ms()).round().clamp(1.0, f64::from(u32::MAX)) as u32;
        }
        if !given("frame.sensing_ms") {
            f.sensing_ms = f64::from(f.slots_per_iteration) * nu.slot_ms();
        }
    }

    /// Checks the grid against the numerology (docs/multipath.md): with `radio.numerology` = μ
    /// the frame holds 10·2^μ slots of 1/2^μ ms and the F_S slots of an iteration fit its sensing
    /// time T_s; on an NR carrier N_RB is at most the carrier's (TS 38.101 Table 5.3.2-1).
    fn validate_numerology(&self) -> Result<()> {
        let (r, f) = (&self.radio, &self.frame);
        if let Some(mu) = r.numerology {
            let nu = Numerology(mu);
            let slots = f.frame_ms / nu.slot_ms();
            if (slots - f64::from(f.slots_per_frame)).abs() > 1e-9 * slots {
                return Err(Error::invalid(
                    "frame.slots_per_frame",
                    f.slots_per_frame,
                    format!(
                        "radio.numerology = {mu} has slots of {} ms: a frame of {} ms holds {slots} of them (leave it out)",
                        nu.slot_ms(),
                        f.frame_ms
                    ),
                ));
            }
            let needed = f64::from(f.slots_per_iteration) * nu.slot_ms();
            if needed > f.sensing_ms * (1.0 + 1e-9) {
                return Err(Error::invalid(
                    "frame.sensing_ms",
                    f.sensing_ms,
                    format!(
                        "the F_S = {} slot(s) of {} ms of a sensing iteration (radio.numerology = {mu}) do not fit \
                         T_s = {} ms",
                        f.slots_per_iteration,
                        nu.slot_ms(),
                        f.sensing_ms
                    ),
                ));
            }
        }
        if let Some(max) = r.max_rbs()
            && f.n_rb > max
        {
            return Err(Error::invalid(
                "frame.n_rb",
                f.n_rb,
                format!(
                    "an NR carrier of {} MHz at {} kHz has at most {max} RBs",
                    r.bandwidth_hz / 1e6,
                    r.subcarrier_spacing_hz / 1e3
                ),
            ));
        }
        Ok(())
    }

    /// Checks what angle measurement needs: an array of at least 2 antennas (3 for a UCA), and
    /// fusion choices it supports. Errors name the parameter.
    fn validate_angles(&self) -> Result<()> {
        let m = self.channel.antennas;
        if self.sensing.ranging.uses_aoa() && m < 2 {
            return Err(Error::invalid(
                "channel.antennas",
                m,
                format!(
                    "sensing.ranging = \"{}\" measures angles with the array: at least 2 antennas are needed",
                    self.sensing.ranging.name()
                ),
            ));
        }
        if self.deployment.array == ArrayKind::Uca && m < 3 {
            return Err(Error::invalid(
                "deployment.array",
                "uca",
                format!("a uniform circular array needs channel.antennas >= 3 (got {m}); use \"ula\""),
            ));
        }
        Ok(())
    }

    /// The pilot layout of an AP with `rbs` RBs of pilots (`sensing.pilots`,
    /// `sensing.comb_symbols`). Errors name the parameter when the layout does not exist.
    pub fn pilot_layout(&self, rbs: u32) -> Result<PilotLayout> {
        let s = &self.sensing;
        PilotLayout::new(s.pilots, s.comb_symbols, rbs, &self.frame, self.radio.subcarrier_spacing_hz)
    }

    /// Checks the pilot layout of APs with `rbs` RBs each: it exists and fits the carrier
    /// (with K APs on disjoint REs), and a tapped delay line's taps stay within its
    /// unambiguous delay. Errors name the parameter.
    pub fn validate_pilots(&self, rbs: u32) -> Result<()> {
        let layout = self.pilot_layout(rbs)?;
        self.validate_capacity(&layout, rbs)?;
        if self.sensing.ranging.uses_toa() && self.sensing.toa_estimator.uses_subspace() {
            self.validate_music(&layout, rbs)?;
        }
        if self.channel.fading == FadingKind::Tdl {
            let c = &self.channel;
            let reach = self.channel_tail_s();
            let period = layout.unambiguous_delay_s();
            if reach >= period {
                return Err(Error::invalid(
                    "channel.delay_spread_ns",
                    c.delay_spread_ns,
                    format!(
                        "the taps of TDL-{} reach {:.1} ns, beyond the {:.1} ns unambiguous delay of the pilots \
                         ({} RB(s) per AP): the multipath would alias",
                        c.tdl_profile.name(),
                        reach * 1e9,
                        period * 1e9,
                        rbs
                    ),
                ));
            }
        }
        if self.channel.fading == FadingKind::Inf {
            let reach = self.channel_tail_s();
            let period = layout.unambiguous_delay_s();
            if reach >= period {
                return Err(Error::invalid(
                    "channel.inf_subscenario",
                    self.channel.inf_subscenario.name(),
                    format!(
                        "the hall's echoes reach {:.1} ns after the first (docs/factory.md), beyond the {:.1} ns \
                         unambiguous delay of the pilots ({rbs} RB(s) per AP): the multipath would alias",
                        reach * 1e9,
                        period * 1e9,
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Checks the layout of `rbs` RBs on its own: room for K APs on disjoint REs.
    fn validate_capacity(&self, layout: &PilotLayout, rbs: u32) -> Result<()> {
        let k = self.selection.k as u64;
        if self.sensing.pilots == PilotKind::Comb && layout.capacity(&self.frame) < k {
            return Err(Error::invalid(
                "sensing.comb_symbols",
                self.sensing.comb_symbols,
                format!(
                    "the comb of {} subcarriers × {} symbols ({rbs} RB(s) per AP) has room for {} APs on disjoint REs, \
                     fewer than K = {k}",
                    layout.subcarriers,
                    layout.symbols,
                    layout.capacity(&self.frame)
                ),
            ));
        }
        Ok(())
    }

    /// Checks MUSIC's sub-band and model order against the layout of `rbs` RBs: P within the
    /// n pilot subcarriers and above the order, and a fixed order within the snapshots.
    fn validate_music(&self, layout: &PilotLayout, rbs: u32) -> Result<()> {
        let n = layout.subcarriers as usize;
        let sn = &self.sensing;
        let d = crate::params::sensing::music_decimation(
            sn.music_decimation,
            n,
            layout.step_hz(),
            self.channel_tail_s(),
        );
        let (rows, n) = (self.channel.antennas as usize * d, n / d);
        if let Some(p) = sn.music_subband
            && p as usize > n
        {
            return Err(Error::invalid(
                "sensing.music_subband",
                p,
                format!(
                    "longer than the {n} subcarriers of MUSIC's sub-combs (D = {d} of the layout's {}; {rbs} RB(s) per AP)",
                    layout.subcarriers
                ),
            ));
        }
        if n < 3 {
            return Err(Error::invalid(
                "sensing.music_decimation",
                d,
                format!("leaves sub-combs of {n} subcarriers: MUSIC needs at least 3"),
            ));
        }
        let p = crate::params::sensing::music_subband(sn.music_subband, n);
        if let MusicOrder::Paths(q) = sn.music_order {
            if sn.toa_estimator == ToaEstimatorKind::Esprit && q as usize + 1 > p {
                return Err(Error::invalid(
                    "sensing.music_order",
                    q,
                    format!(
                        "ESPRIT's shift invariance needs the q paths within the P − 1 = {} shifted rows of the \
                         sub-band of P = {p} subcarriers ({rbs} RB(s) per AP): q must be at most {}, or lengthen \
                         sensing.music_subband",
                        p - 1,
                        p - 1
                    ),
                ));
            }
            if p <= q as usize {
                return Err(Error::invalid(
                    "sensing.music_subband",
                    p,
                    format!(
                        "a sub-band of P = {p} subcarriers cannot hold sensing.music_order = {q} paths and a noise \
                         subspace: P must be at least {}",
                        q + 1
                    ),
                ));
            }
            let snapshots = crate::params::sensing::music_snapshots(rows, n, p);
            if q as usize > snapshots {
                return Err(Error::invalid(
                    "sensing.music_order",
                    q,
                    format!(
                        "more paths than the {snapshots} snapshots of the smoothing allow ({rows} antennas and \
                         sub-combs × (n − P + 1) = {} sub-bands): lower it or shorten sensing.music_subband",
                        n + 1 - p
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Legal but questionable settings, for the user to see (the library prints nothing): a
    /// ToA unambiguous range shorter than the area diagonal (ranges wrap around), a first-path
    /// threshold above the pilots' 13.3 dB sidelobes.
    pub fn warnings(&self, rbs: &[u32]) -> Vec<String> {
        let mut out = Vec::new();
        let (d, t) = (&self.deployment, &self.target);
        let crossing_s = d.area_width_m.min(d.area_height_m) / t.speed_mps;
        if t.motion != MotionKind::Static && crossing_s < self.occasion_s() {
            out.push(format!(
                "target.speed_mps = {}: the target crosses the area in {crossing_s:.3e} s, within one sensing occasion \
                 ({} ms): the reports of an occasion see it in different places, and the reflections at the border \
                 fold its path many times",
                crate::error::readable(t.speed_mps.to_string()),
                self.occasion_s() * 1e3
            ));
        }
        if self.sensing.ranging.uses_aoa() {
            let m = self.channel.antennas;
            if self.deployment.array == ArrayKind::Uca && m <= 4 {
                out.push(format!(
                    "deployment.array = \"uca\" with channel.antennas = {m}: with neighbours λ/2 apart its steering \
                     vectors nearly repeat (M = 4: φ and φ + π are the same along its diagonals), so some directions \
                     are ambiguous; M >= 5 has none"
                ));
            }
            if self.channel.fading == FadingKind::Rayleigh
                || (self.channel.fading == FadingKind::Tdl
                    && matches!(self.channel.tdl_profile, TdlProfile::A | TdlProfile::B | TdlProfile::C))
            {
                out.push(format!(
                    "sensing.ranging = \"{}\" under channel.fading = \"{}\": the echo has no coherent part across the \
                     antennas, so the angles are uniform guesses (weighed as such)",
                    self.sensing.ranging.name(),
                    self.channel.fading.name()
                ));
            }
        }
        if !self.sensing.ranging.uses_toa() {
            return out;
        }
        let diagonal = self.deployment.area_width_m.hypot(self.deployment.area_height_m);
        for &r in rbs {
            if let Ok(layout) = self.pilot_layout(r) {
                let range = layout.unambiguous_range_m();
                if range < diagonal {
                    out.push(format!(
                        "sensing.pilots: the unambiguous range of the pilots ({r} RB(s) per AP, {} subcarriers {} apart) \
                         is {range:.1} m, shorter than the {diagonal:.1} m diagonal of the area: ToA ranges beyond it wrap around",
                        layout.subcarriers, layout.spacing
                    ));
                }
            }
        }
        if let (true, Some(d)) = (self.sensing.toa_estimator.uses_subspace(), self.sensing.music_decimation) {
            for &r in rbs {
                if let Ok(layout) = self.pilot_layout(r) {
                    let period = 1.0 / (f64::from(d) * layout.step_hz());
                    if period <= 2.0 * self.channel_tail_s() {
                        out.push(format!(
                            "sensing.music_decimation = {d}: the sub-combs' pseudo-spectrum repeats every {:.1} ns \
                             ({r} RB(s) per AP), within twice the channel's {:.1} ns tail: late paths \
                             alias before early ones",
                            period * 1e9,
                            self.channel_tail_s() * 1e9
                        ));
                    }
                }
            }
        }
        if self.sensing.toa_estimator == ToaEstimatorKind::FirstPath
            && self.sensing.first_path_threshold_db >= 13.0
        {
            out.push(format!(
                "sensing.first_path_threshold_db = {}: at 13 dB or more below the maximum the first-path estimator \
                 can take a sidelobe (13.3 dB for the pilots' rectangular window) for a path",
                self.sensing.first_path_threshold_db
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn name_of(err: Error) -> String {
        match err {
            Error::InvalidParameter { name, .. } => name,
            other => panic!("expected an invalid parameter, got {other:?}"),
        }
    }

    #[test]
    fn paper_defaults_are_valid() {
        let s = Scenario::default();
        s.validate().unwrap();
        assert_eq!(s.frame.res_per_rb(), 168);
        assert_eq!(s.frame.j_max().unwrap(), 10);
    }

    #[test]
    fn link_budget_matches_the_radar_equation() {
        let link = RadioParams::default().link_budget();
        // p = 23 dBm = 0.19953 W, λ² = 9e-4, (4π)³ = 1984.40.
        let expected = 0.199_526_231_496_887_9 * 9e-4 / (4.0 * PI).powi(3);
        assert!((link.radar_constant / expected - 1.0).abs() < 1e-12);
        let d = 87.3;
        assert!((link.range_from_power(link.echo_power_w(d)) / d - 1.0).abs() < 1e-14);
    }

    #[test]
    fn bad_inputs_name_the_parameter() {
        type Mutation = fn(&mut Scenario);
        let cases: Vec<(Mutation, &str)> = vec![
            (|s| s.selection.k = 2, "selection.k"),
            (|s| s.selection.k = 41, "selection.k"),
            (|s| s.channel.antennas = 0, "channel.antennas"),
            (|s| s.frame.j_max = Some(0), "frame.j_max"),
            (|s| s.radio.wavelength_m = -1.0, "radio.wavelength_m"),
            (|s| s.radio.tx_power_dbm = f64::NAN, "radio.tx_power_dbm"),
            (|s| s.deployment.area_width_m = f64::INFINITY, "deployment.area_width_m"),
            (|s| s.deployment.n_aps = 0, "deployment.n_aps"),
            (|s| s.frame.feedback_ms = 20.0, "frame.budget_ms"),
            (|s| s.channel.rician_k = -1.0, "channel.rician_k"),
            (|s| s.estimator.tolerance_m = 0.0, "estimator.tolerance_m"),
            (|s| s.frame.n_rb = 200, "frame.n_rb"),
            (|s| s.radio.tx_power_dbm = 4000.0, "radio"),
        ];
        for (mutate, expected) in cases {
            let mut s = Scenario::default();
            mutate(&mut s);
            assert_eq!(name_of(s.validate().unwrap_err()), expected);
        }
    }

    #[test]
    fn exhaustive_refuses_astronomical_searches() {
        let mut s = Scenario::default();
        s.deployment.n_aps = 10_000;
        s.selection.k = 4;
        s.selection.selector = SelectorKind::Exhaustive;
        assert_eq!(name_of(s.validate().unwrap_err()), "selection.selector");
        s.selection.selector = SelectorKind::BranchAndBound;
        s.validate().unwrap();
    }
}
