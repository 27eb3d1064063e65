//! Tapped-delay-line profiles of 3GPP TR 38.901 Section 7.7.2 (Tables 7.7.2-1 to 7.7.2-5), as
//! data (docs/multipath.md): normalised delays (× the RMS delay spread DS, Section 7.7.3) and powers.
//!
//! TDL-D and TDL-E are line-of-sight profiles: their first tap is split into a specular (LOS)
//! part and a Rayleigh part at the same delay 0. Every other tap is Rayleigh. The powers are
//! normalised to a total of 1, so the radar equation keeps the mean echo power and the profile
//! only shapes it across frequency.

use crate::params::TdlProfile;

/// One tap of a profile as tabulated: (normalised delay, power in dB, specular).
pub type TableTap = (f64, f64, bool);

const A: [TableTap; 23] = [
    (0.0000, -13.4, false),
    (0.3819, 0.0, false),
    (0.4025, -2.2, false),
    (0.5868, -4.0, false),
    (0.4610, -6.0, false),
    (0.5375, -8.2, false),
    (0.6708, -9.9, false),
    (0.5750, -10.5, false),
    (0.7618, -7.5, false),
    (1.5375, -15.9, false),
    (1.8978, -6.6, false),
    (2.2242, -16.7, false),
    (2.1718, -12.4, false),
    (2.4942, -15.2, false),
    (2.5119, -10.8, false),
    (3.0582, -11.3, false),
    (4.0810, -12.7, false),
    (4.4579, -16.2, false),
    (4.5695, -18.3, false),
    (4.7966, -18.9, false),
    (5.0066, -16.6, false),
    (5.3043, -19.9, false),
    (9.6586, -29.7, false),
];

const B: [TableTap; 23] = [
    (0.0000, 0.0, false),
    (0.1072, -2.2, false),
    (0.2155, -4.0, false),
    (0.2095, -3.2, false),
    (0.2870, -9.8, false),
    (0.2986, -1.2, false),
    (0.3752, -3.4, false),
    (0.5055, -5.2, false),
    (0.3681, -7.6, false),
    (0.3697, -3.0, false),
    (0.5700, -8.9, false),
    (0.5283, -9.0, false),
    (1.1021, -4.8, false),
    (1.2756, -5.7, false),
    (1.5474, -7.5, false),
    (1.7842, -1.9, false),
    (2.0169, -7.6, false),
    (2.8294, -12.2, false),
    (3.0219, -9.8, false),
    (3.6187, -11.4, false),
    (4.1067, -14.9, false),
    (4.2790, -9.2, false),
    (4.7834, -11.3, false),
];

// 0.6366 is TR 38.901's tabulated delay, not 2/π
#[allow(clippy::approx_constant)]
const C: [TableTap; 24] = [
    (0.0000, -4.4, false),
    (0.2099, -1.2, false),
    (0.2219, -3.5, false),
    (0.2329, -5.2, false),
    (0.2176, -2.5, false),
    (0.6366, 0.0, false),
    (0.6448, -2.2, false),
    (0.6560, -3.9, false),
    (0.6584, -7.4, false),
    (0.7935, -7.1, false),
    (0.8213, -10.7, false),
    (0.9336, -11.1, false),
    (1.2285, -5.1, false),
    (1.3083, -6.8, false),
    (2.1704, -8.7, false),
    (2.7105, -13.2, false),
    (4.2589, -13.9, false),
    (4.6003, -13.9, false),
    (5.4902, -15.8, false),
    (5.6077, -17.1, false),
    (6.3065, -16.0, false),
    (6.6374, -15.7, false),
    (7.0427, -21.6, false),
    (8.6523, -22.8, false),
];

const D: [TableTap; 14] = [
    (0.000, -0.2, true),
    (0.000, -13.5, false),
    (0.035, -18.8, false),
    (0.612, -21.0, false),
    (1.363, -22.8, false),
    (1.405, -17.9, false),
    (1.804, -20.1, false),
    (2.596, -21.9, false),
    (1.775, -22.9, false),
    (4.042, -27.8, false),
    (7.937, -23.6, false),
    (9.424, -24.8, false),
    (9.708, -30.0, false),
    (12.525, -27.7, false),
];

const E: [TableTap; 15] = [
    (0.0000, -0.03, true),
    (0.0000, -22.03, false),
    (0.5133, -15.8, false),
    (0.5440, -18.1, false),
    (0.5630, -19.8, false),
    (0.5440, -22.9, false),
    (0.7112, -22.4, false),
    (1.9092, -18.6, false),
    (1.9293, -20.8, false),
    (1.9589, -22.6, false),
    (2.6426, -22.3, false),
    (3.7136, -25.6, false),
    (5.4524, -20.2, false),
    (12.0034, -29.8, false),
    (20.6519, -29.2, false),
];

/// The rows of `profile`'s table, in table order.
pub fn table(profile: TdlProfile) -> &'static [TableTap] {
    match profile {
        TdlProfile::A => &A,
        TdlProfile::B => &B,
        TdlProfile::C => &C,
        TdlProfile::D => &D,
        TdlProfile::E => &E,
    }
}

/// The largest normalised delay of `profile` (its last path, × DS).
pub fn max_normalised_delay(profile: TdlProfile) -> f64 {
    table(profile).iter().map(|t| t.0).fold(0.0, f64::max)
}

/// One tap of a scaled, normalised profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tap {
    /// τ_i, excess delay after the direct echo, s.
    pub delay_s: f64,
    /// √p_i, amplitude (Σ p_i = 1 over the profile).
    pub amplitude: f64,
    /// Specular (LOS) tap: fixed amplitude with a uniform phase, instead of CN(0, p_i).
    pub specular: bool,
}

/// The taps of `profile` at RMS delay spread `delay_spread_s`, with powers normalised to 1.
pub fn taps(profile: TdlProfile, delay_spread_s: f64) -> Vec<Tap> {
    let rows = table(profile);
    let total: f64 = rows.iter().map(|t| 10f64.powf(t.1 / 10.0)).sum();
    rows.iter()
        .map(|&(delay, db, specular)| Tap {
            delay_s: delay * delay_spread_s,
            amplitude: (10f64.powf(db / 10.0) / total).sqrt(),
            specular,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: [TdlProfile; 5] = [TdlProfile::A, TdlProfile::B, TdlProfile::C, TdlProfile::D, TdlProfile::E];

    #[test]
    fn tables_have_their_sizes_and_unit_power() {
        let sizes: Vec<usize> = ALL.iter().map(|&p| table(p).len()).collect();
        assert_eq!(sizes, [23, 23, 24, 14, 15]); // D and E list the split first tap twice
        for p in ALL {
            let t = taps(p, 30e-9);
            let power: f64 = t.iter().map(|t| t.amplitude * t.amplitude).sum();
            assert!((power - 1.0).abs() < 1e-12, "{p:?}");
            assert_eq!(t[0].delay_s, 0.0, "{p:?}: the first tap is the direct echo");
            assert_eq!(
                t.iter().filter(|t| t.specular).count(),
                usize::from(matches!(p, TdlProfile::D | TdlProfile::E))
            );
        }
        assert_eq!(max_normalised_delay(TdlProfile::E), 20.6519);
    }

    #[test]
    fn the_profiles_have_unit_rms_delay_spread() {
        // TR 38.901 normalises the profiles to an RMS delay spread of 1: check it within the
        // rounding of the tabulated values (the LOS profiles' K-factors, 13.3 and 22 dB, too).
        for p in ALL {
            let t = taps(p, 1.0);
            let mean: f64 = t.iter().map(|t| t.amplitude.powi(2) * t.delay_s).sum();
            let rms =
                (t.iter().map(|t| t.amplitude.powi(2) * (t.delay_s - mean).powi(2)).sum::<f64>()).sqrt();
            assert!((rms - 1.0).abs() < 0.05, "{p:?}: DS = {rms}");
        }
        for (p, k_db) in [(TdlProfile::D, 13.3), (TdlProfile::E, 22.0)] {
            let t = table(p);
            assert!(((t[0].1 - t[1].1) - k_db).abs() < 1e-9);
        }
    }
}
