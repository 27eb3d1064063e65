//! The indoor-factory channel (docs/factory.md), from TR 38.901 (v19): per AP-target link and
//! trial, a line-of-sight state (Table 7.4.2-1), the excess path loss of a blocked link and the
//! shadowing (Table 7.4.1-1), and a random cluster-delay profile (Table 7.5-6 Part-3, Section
//! 7.5) with, when blocked, an excess delay (Table 7.6.9-1). The echo crosses the link twice
//! ([`crate::sensing::echo`]).
//!
//! What is left out, and said so in docs/factory.md: sub-clusters and the intra-cluster delay
//! spread (c_DS = 3.91 ns, below the resolution of all but the widest carrier), the −0.7
//! correlation of the delay spread with the K-factor, and spatial consistency (the target does
//! not move within a localization; a link's state holds for every occasion of the trial).

use crate::channel::tdl::Tap;
use crate::params::{ChannelParams, DeploymentParams, InfSubscenario, LosMode};
use crate::units::{SPEED_OF_LIGHT, db_to_linear};
use rand::{Rng, RngExt};
use rand_distr::{Distribution, StandardNormal};

/// N, clusters drawn per link (Table 7.5-6 Part-3).
pub const CLUSTERS: usize = 25;

/// Clusters weaker than this below the strongest are dropped (Section 7.5 step 6), dB.
pub const CLUSTER_FLOOR_DB: f64 = 25.0;

/// The hall's LOS K-factor: K_dB ~ N(7, 8) (Table 7.5-6 Part-3).
pub const K_DB: (f64, f64) = (7.0, 8.0);

/// lg Δτ ~ N(−7.5, 0.4) in lg(s), the excess delay of a blocked link (Table 7.6.9-1).
pub const LG_EXCESS_DELAY: (f64, f64) = (-7.5, 0.4);

/// The hall of `channel.fading = "inf"` and what the world draws of its links.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hall {
    /// The sub-scenario.
    pub sub: InfSubscenario,
    /// r, the clutter density.
    pub clutter_density: f64,
    /// d_c, the clutter size, m.
    pub clutter_size_m: f64,
    /// h_c, the clutter height, m.
    pub clutter_height_m: f64,
    /// h_AP, m.
    pub ap_height_m: f64,
    /// h_UT, the target's height, m.
    pub target_height_m: f64,
    /// L, the hall's longest side, m (caps the excess delay at 2L/c).
    pub length_m: f64,
    /// V/S, the hall's volume over its surface, m (enters the delay spread).
    pub volume_over_surface_m: f64,
    /// f_c, GHz (from `radio.wavelength_m`).
    pub carrier_ghz: f64,
    /// Drawn or forced LOS states.
    pub los: LosMode,
    /// Log-normal shadowing on.
    pub shadowing: bool,
}

/// One AP-target link of a trial, as the world draws it.
#[derive(Debug, Clone, PartialEq)]
pub struct Link {
    /// The link is in line of sight.
    pub los: bool,
    /// ΔPL + X, the one-way loss beyond the radar equation, dB: the excess path loss of a
    /// blocked link and the shadowing (the echo carries twice this).
    pub loss_db: f64,
    /// The drawn delay spread DS, s.
    pub delay_spread_s: f64,
    /// K_R of a LOS link, dB (`None` when blocked).
    pub k_factor_db: Option<f64>,
    /// Δτ, the excess delay of a blocked link (0 in LOS), s, one way.
    pub excess_delay_s: f64,
    /// The one-way profile: the clusters after the first arrival (delays from it, s), and in
    /// LOS the specular ray at delay 0; powers sum to 1.
    pub taps: Vec<Tap>,
}

impl Link {
    /// 10^(−2·loss/20): the echo's amplitude factor beyond the radar equation (both ways).
    pub fn amplitude_factor(&self) -> f64 {
        db_to_linear(-self.loss_db)
    }

    /// The power of the direct echo (specular both ways) in the echo's mean power.
    pub fn direct_share(&self) -> f64 {
        let s: f64 = self.taps.iter().filter(|t| t.specular).map(|t| t.amplitude * t.amplitude).sum();
        s * s
    }
}

/// The share of the echo power that the edge server, for the angles' weights, takes to be
/// coherent across the array: a LOS link at the median K (7 dB), specular both ways.
pub fn median_direct_share() -> f64 {
    let k = db_to_linear(K_DB.0);
    (k / (k + 1.0)).powi(2)
}

/// lg of a log-normal parameter's median plus `z` of its standard deviations.
fn lg_quantile((mu, sigma): (f64, f64), z: f64) -> f64 {
    10f64.powf(mu + z * sigma)
}

impl Hall {
    /// The hall of `channel.fading = "inf"` with the deployment's area as its floor and the
    /// carrier of wavelength `wavelength_m`; `None` for any other fading
    /// ([`crate::scenario::Scenario::hall`]).
    pub fn new(c: &ChannelParams, d: &DeploymentParams, wavelength_m: f64) -> Option<Hall> {
        if c.fading != crate::params::FadingKind::Inf {
            return None;
        }
        let (r, d_c, h_c) = c.clutter();
        let (l, w, h) = (d.area_width_m, d.area_height_m, c.hall_height_m);
        Some(Hall {
            sub: c.inf_subscenario,
            clutter_density: r,
            clutter_size_m: d_c,
            clutter_height_m: h_c,
            ap_height_m: d.ap_height_m.unwrap_or(c.inf_subscenario.ap_height_m()),
            target_height_m: d.target_height_m.unwrap_or(DEFAULT_TARGET_HEIGHT_M),
            length_m: l.max(w),
            volume_over_surface_m: l * w * h / (2.0 * (l * w + l * h + w * h)),
            carrier_ghz: SPEED_OF_LIGHT / wavelength_m / 1e9,
            los: c.inf_los,
            shadowing: c.inf_shadowing,
        })
    }

    /// h_AP − h_UT, m: a 2-D distance d gives the 3-D range √(d² + Δh²).
    pub fn height_offset_m(&self) -> f64 {
        self.ap_height_m - self.target_height_m
    }

    /// √(d_2D² + Δh²), m.
    pub fn range_3d(&self, d_2d: f64) -> f64 {
        d_2d.hypot(self.height_offset_m())
    }

    /// P_LOS(d_2D) of Table 7.4.2-1: exp(−d/k) with k = −d_c/ln(1 − r), for high APs
    /// k·(h_AP − h_UT)/(h_c − h_UT); 1 without clutter, or with the target above it and high APs.
    pub fn p_los(&self, d_2d: f64) -> f64 {
        let r = self.clutter_density;
        if r <= 0.0 {
            return 1.0;
        }
        let mut k = -self.clutter_size_m / (1.0 - r).ln();
        if self.sub.high() {
            let below = self.clutter_height_m - self.target_height_m;
            if below <= 0.0 {
                return 1.0;
            }
            k *= (self.ap_height_m - self.target_height_m) / below;
        }
        (-d_2d.max(0.0) / k).exp()
    }

    /// PL_LOS of Table 7.4.1-1, dB, at d_3D (m, at least 1) and f_c.
    pub fn path_loss_los_db(&self, d_3d: f64) -> f64 {
        let (lg_d, lg_f) = (d_3d.max(1.0).log10(), self.carrier_ghz.log10());
        31.84 + 21.5 * lg_d + 19.0 * lg_f
    }

    /// PL_NLOS of Table 7.4.1-1, dB: SL max(LOS, SL); DL max(LOS, SL, DL); SH max(LOS, SH);
    /// DH max(LOS, DH).
    pub fn path_loss_nlos_db(&self, d_3d: f64) -> f64 {
        let (lg_d, lg_f) = (d_3d.max(1.0).log10(), self.carrier_ghz.log10());
        let los = self.path_loss_los_db(d_3d);
        let sl = 33.0 + 25.5 * lg_d + 20.0 * lg_f;
        match self.sub {
            InfSubscenario::Sl => los.max(sl),
            InfSubscenario::Dl => los.max(sl).max(18.6 + 35.7 * lg_d + 20.0 * lg_f),
            InfSubscenario::Sh => los.max(32.4 + 23.0 * lg_d + 20.0 * lg_f),
            InfSubscenario::Dh => los.max(33.63 + 21.9 * lg_d + 20.0 * lg_f),
        }
    }

    /// σ_SF, dB: 4.3 in LOS; in NLOS SL 5.7, DL 7.2, SH 5.9, DH 4.0 (Table 7.4.1-1).
    pub fn shadow_sigma_db(&self, los: bool) -> f64 {
        if los {
            return 4.3;
        }
        match self.sub {
            InfSubscenario::Sl => 5.7,
            InfSubscenario::Dl => 7.2,
            InfSubscenario::Sh => 5.9,
            InfSubscenario::Dh => 4.0,
        }
    }

    /// (μ, σ) of lg DS in lg(s) (Table 7.5-6 Part-3): LOS lg(26·V/S + 14) − 9.35, 0.15; NLOS
    /// lg(30·V/S + 32) − 9.44, 0.19.
    pub fn lg_delay_spread(&self, los: bool) -> (f64, f64) {
        let vs = self.volume_over_surface_m;
        if los {
            ((26.0 * vs + 14.0).log10() - 9.35, 0.15)
        } else {
            ((30.0 * vs + 32.0).log10() - 9.44, 0.19)
        }
    }

    /// 2L/c, the cap of the excess delay, s.
    pub fn excess_delay_cap_s(&self) -> f64 {
        2.0 * self.length_m / SPEED_OF_LIGHT
    }

    /// The round-trip delay after the first arrival that the delay search and the alias check
    /// cover, s: twice the excess delay's 99.9th percentile (capped at 2L/c) plus twice the time
    /// a blocked link's mean cluster power at its median delay spread takes to fall by
    /// [`CLUSTER_FLOOR_DB`] (docs/factory.md; later echoes are rarer or weaker and may alias).
    pub fn channel_tail_s(&self) -> f64 {
        let excess = lg_quantile(LG_EXCESS_DELAY, 3.09).min(self.excess_delay_cap_s());
        let (mu, _) = self.lg_delay_spread(false);
        let r_tau = 3.0;
        let decay =
            CLUSTER_FLOOR_DB * std::f64::consts::LN_10 / 10.0 * r_tau / (r_tau - 1.0) * 10f64.powf(mu);
        2.0 * (excess + decay)
    }

    /// Draws the link of an AP at horizontal distance `d_2d` (m) from the target.
    pub fn draw_link<R: Rng + ?Sized>(&self, d_2d: f64, rng: &mut R) -> Link {
        let los = match self.los {
            LosMode::Los => true,
            LosMode::Nlos => false,
            LosMode::Drawn => rng.random::<f64>() < self.p_los(d_2d),
        };
        self.draw_link_in(los, d_2d, rng)
    }

    /// Draws the link of an AP at horizontal distance `d_2d` (m) in the state `los` (given by a
    /// hall's geometry, docs/hall.md): its loss, delay spread, K-factor, clusters and excess
    /// delay as [`Hall::draw_link`] draws them for that state.
    pub fn draw_link_in<R: Rng + ?Sized>(&self, los: bool, d_2d: f64, rng: &mut R) -> Link {
        let d_3d = self.range_3d(d_2d);
        let excess_pl = if los { 0.0 } else { self.path_loss_nlos_db(d_3d) - self.path_loss_los_db(d_3d) };
        let normal = |rng: &mut R| -> f64 { StandardNormal.sample(rng) };
        let shadow = if self.shadowing { self.shadow_sigma_db(los) * normal(rng) } else { 0.0 };
        let (mu, sigma) = self.lg_delay_spread(los);
        let ds = 10f64.powf(mu + sigma * normal(rng));
        let k_db = los.then(|| K_DB.0 + K_DB.1 * normal(rng));
        let (r_tau, zeta) = if los { (2.7, 4.0) } else { (3.0, 3.0) };
        // delays τ'_n = −r_τ DS ln X_n, sorted, from the first
        let mut delays: Vec<f64> =
            (0..CLUSTERS).map(|_| -r_tau * ds * (1.0 - rng.random::<f64>()).ln()).collect();
        delays.sort_by(f64::total_cmp);
        let first = delays[0];
        delays.iter_mut().for_each(|t| *t -= first);
        // powers exp(−τ (r_τ − 1)/(r_τ DS)) 10^(−Z/10), Z ~ N(0, ζ²), normalised
        let mut powers: Vec<f64> = delays
            .iter()
            .map(|t| (-t * (r_tau - 1.0) / (r_tau * ds)).exp() * db_to_linear(-zeta * normal(rng)))
            .collect();
        let total: f64 = powers.iter().sum();
        powers.iter_mut().for_each(|p| *p /= total);
        let mut specular = 0.0;
        if let Some(k_db) = k_db {
            // the specular ray joins the first cluster; every cluster scaled by 1/(K_R + 1);
            // the delays (not the powers) scaled by C_τ
            let k = db_to_linear(k_db);
            specular = k / (k + 1.0);
            powers.iter_mut().for_each(|p| *p /= k + 1.0);
            let kc = k_db.clamp(-20.0, 40.0);
            let c_tau = 0.7705 - 0.0433 * kc + 0.0002 * kc * kc + 0.000017 * kc * kc * kc;
            delays.iter_mut().for_each(|t| *t /= c_tau);
        }
        // drop the clusters 25 dB below the strongest (the first counts with the specular ray)
        let strongest = powers
            .iter()
            .enumerate()
            .map(|(i, p)| if i == 0 { p + specular } else { *p })
            .fold(0.0, f64::max);
        let floor = strongest * db_to_linear(-CLUSTER_FLOOR_DB);
        let kept: Vec<(f64, f64)> = delays
            .iter()
            .zip(&powers)
            .enumerate()
            .filter(|(i, (_, p))| (if *i == 0 { *p + specular } else { **p }) >= floor)
            .map(|(_, (t, p))| (*t, *p))
            .collect();
        let total = specular + kept.iter().map(|(_, p)| p).sum::<f64>();
        let mut taps = Vec::with_capacity(kept.len() + 1);
        if specular > 0.0 {
            taps.push(Tap { delay_s: 0.0, amplitude: (specular / total).sqrt(), specular: true });
        }
        taps.extend(kept.iter().map(|&(t, p)| Tap {
            delay_s: t,
            amplitude: (p / total).sqrt(),
            specular: false,
        }));
        let excess_delay_s = if los {
            0.0
        } else {
            let (mu, sigma) = LG_EXCESS_DELAY;
            10f64.powf(mu + sigma * normal(rng)).min(self.excess_delay_cap_s())
        };
        Link { los, loss_db: excess_pl + shadow, delay_spread_s: ds, k_factor_db: k_db, excess_delay_s, taps }
    }
}

/// The target's height under `fading = "inf"` when not given (Table 7.2-4: UT 1.5 m), m.
pub const DEFAULT_TARGET_HEIGHT_M: f64 = 1.5;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::FadingKind;
    use crate::scenario::Scenario;
    use crate::test_support::{ks_one_sample, normal_cdf};
    use rand::SeedableRng;
    use rand_xoshiro::Xoshiro256PlusPlus;

    fn hall(sub: InfSubscenario, l: f64, w: f64) -> Hall {
        let mut s = Scenario::default();
        s.channel.fading = FadingKind::Inf;
        s.channel.inf_subscenario = sub;
        s.deployment.area_width_m = l;
        s.deployment.area_height_m = w;
        s.hall().unwrap()
    }

    #[test]
    fn p_los_at_ten_metres_is_the_tables() {
        // TR 38.901 Table 7.4.2-1 at d_2D = 10 m (docs/factory.md): SL 0.80, DL 0.010, SH 0.98, DH 0.042
        for (sub, want) in [
            (InfSubscenario::Sl, 0.80),
            (InfSubscenario::Dl, 0.010),
            (InfSubscenario::Sh, 0.98),
            (InfSubscenario::Dh, 0.042),
        ] {
            let p = hall(sub, 120.0, 60.0).p_los(10.0);
            assert!((p - want).abs() < 0.005 + 0.01 * want, "{sub:?}: {p}");
        }
        assert!((hall(InfSubscenario::Sl, 120.0, 60.0).volume_over_surface_m - 4.0).abs() < 1e-12);
        assert!((hall(InfSubscenario::Dl, 300.0, 150.0).volume_over_surface_m - 4.545).abs() < 1e-3);
    }

    #[test]
    fn drawn_los_states_follow_p_los() {
        // the fraction of LOS links among n draws at each distance, within 4 binomial σ
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        for sub in [InfSubscenario::Sl, InfSubscenario::Dl, InfSubscenario::Sh, InfSubscenario::Dh] {
            let h = hall(sub, 120.0, 60.0);
            for d in [2.0, 10.0, 40.0] {
                let n = 20_000;
                let los = (0..n).filter(|_| h.draw_link(d, &mut rng).los).count() as f64 / n as f64;
                let p = h.p_los(d);
                let se = (p * (1.0 - p) / n as f64).sqrt().max(1e-4);
                println!("{sub:?} at {d} m: LOS fraction {los:.4}, P_LOS {p:.4} (SE {se:.4})");
                assert!((los - p).abs() < 4.0 * se, "{sub:?} at {d} m: {los} vs {p}");
            }
        }
    }

    #[test]
    fn delay_spread_k_and_excess_delay_follow_their_laws() {
        // KS of lg DS against N(μ, σ) in LOS and NLOS, of K_dB against N(7, 8), of lg Δτ against
        // N(−7.5, 0.4) (its cap 2L/c = 800 ns is 3.4σ above the median: a 3e-4 tail, left in)
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
        let normal_cdf = |mu: f64, sigma: f64| move |x: f64| normal_cdf((x - mu) / sigma);
        for mode in [LosMode::Los, LosMode::Nlos] {
            let mut h = hall(InfSubscenario::Sl, 120.0, 60.0);
            h.los = mode;
            let links: Vec<Link> = (0..5000).map(|_| h.draw_link(20.0, &mut rng)).collect();
            let los = mode == LosMode::Los;
            let (mu, sigma) = h.lg_delay_spread(los);
            let lg_ds: Vec<f64> = links.iter().map(|l| l.delay_spread_s.log10()).collect();
            let (stat, crit) = ks_one_sample(&lg_ds, normal_cdf(mu, sigma));
            println!("lg DS {mode:?} against N({mu:.3}, {sigma}): KS {stat:.4} (critical {crit:.4})");
            assert!(stat < crit, "lg DS {mode:?}: KS {stat} ≥ {crit}");
            if los {
                let k: Vec<f64> = links.iter().map(|l| l.k_factor_db.unwrap()).collect();
                let (stat, crit) = ks_one_sample(&k, normal_cdf(K_DB.0, K_DB.1));
                println!("K_dB against N({}, {}): KS {stat:.4} (critical {crit:.4})", K_DB.0, K_DB.1);
                assert!(stat < crit, "K: KS {stat} ≥ {crit}");
                assert!(links.iter().all(|l| l.excess_delay_s == 0.0 && l.taps[0].specular));
            } else {
                let lg_dt: Vec<f64> = links.iter().map(|l| l.excess_delay_s.log10()).collect();
                let (stat, crit) = ks_one_sample(&lg_dt, normal_cdf(LG_EXCESS_DELAY.0, LG_EXCESS_DELAY.1));
                println!(
                    "lg Δτ against N({}, {}): KS {stat:.4} (critical {crit:.4})",
                    LG_EXCESS_DELAY.0, LG_EXCESS_DELAY.1
                );
                assert!(stat < crit, "lg Δτ: KS {stat} ≥ {crit}");
                assert!(links.iter().all(|l| l.k_factor_db.is_none() && l.taps.iter().all(|t| !t.specular)));
            }
            // the RMS delay spread of the generated profile comes out below the drawn DS (the
            // 25 dB drop, and in LOS the specular ray): measured and printed, the ratio of
            // medians bounded loosely (an independent simulation: 0.79 in LOS, 0.96 in NLOS)
            let rms: Vec<f64> = links
                .iter()
                .map(|l| {
                    let m1: f64 = l.taps.iter().map(|t| t.amplitude.powi(2) * t.delay_s).sum();
                    let m2: f64 = l.taps.iter().map(|t| t.amplitude.powi(2) * t.delay_s.powi(2)).sum();
                    (m2 - m1 * m1).max(0.0).sqrt()
                })
                .collect();
            let median = |mut v: Vec<f64>| {
                v.sort_by(f64::total_cmp);
                v[v.len() / 2]
            };
            let ratio = median(rms) / median(links.iter().map(|l| l.delay_spread_s).collect());
            println!("{mode:?}: median RMS DS of the profiles / median drawn DS = {ratio:.3}");
            assert!(ratio > 0.3 && ratio < 1.2, "{mode:?}: {ratio}");
            // every profile: unit power, the first arrival at 0, nothing 25 dB below the strongest
            for l in &links {
                let total: f64 = l.taps.iter().map(|t| t.amplitude * t.amplitude).sum();
                assert!((total - 1.0).abs() < 1e-12);
                assert!(l.taps.iter().any(|t| t.delay_s == 0.0) && l.taps.iter().all(|t| t.delay_s >= 0.0));
                assert!(l.taps.len() <= CLUSTERS + 1);
            }
        }
    }

    #[test]
    fn path_loss_and_shadowing_of_blocked_links() {
        // the excess loss is the table's NLOS form over the LOS one, never negative; the
        // shadowing's standard deviation is the table's
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
        for sub in [InfSubscenario::Sl, InfSubscenario::Dl, InfSubscenario::Sh, InfSubscenario::Dh] {
            let mut h = hall(sub, 300.0, 150.0);
            h.los = LosMode::Nlos;
            let d = 30.0;
            let excess = h.path_loss_nlos_db(h.range_3d(d)) - h.path_loss_los_db(h.range_3d(d));
            assert!(excess >= 0.0);
            let x: Vec<f64> = (0..20_000).map(|_| h.draw_link(d, &mut rng).loss_db - excess).collect();
            let n = x.len() as f64;
            let mean = x.iter().sum::<f64>() / n;
            let sd = (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            let sigma = h.shadow_sigma_db(false);
            assert!(mean.abs() < 4.0 * sigma / n.sqrt(), "{sub:?}: mean {mean}");
            assert!((sd / sigma - 1.0).abs() < 4.0 / (2.0 * n).sqrt(), "{sub:?}: σ {sd} vs {sigma}");
        }
        // DL: below about 26 m the SL form binds, beyond it the DL form
        let h = hall(InfSubscenario::Dl, 300.0, 150.0);
        let sl = |d: f64| 33.0 + 25.5 * d.log10() + 20.0 * h.carrier_ghz.log10();
        assert!((h.path_loss_nlos_db(10.0) - sl(10.0)).abs() < 1e-9);
        assert!(h.path_loss_nlos_db(60.0) > sl(60.0));
    }
}
