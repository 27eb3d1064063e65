//! Per-trial random streams, independent of scheduling.
//!
//! Every random draw of a trial comes from a named portable generator (xoshiro256++) seeded
//! from the tuple (seed, point stream, trial, purpose) through SplitMix64 mixing. A trial's
//! results therefore depend only on that tuple — not on the thread that ran it, the order
//! of trials or how they were sharded. The mixing is part of the value-stability contract:
//! changing it changes every result, and is recorded as such in the CHANGELOG.

use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

/// The generator of every random stream of the library.
pub type TrialRng = Xoshiro256PlusPlus;

/// What a stream is used for; each purpose of a trial has its own stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Purpose {
    /// AP positions and the target.
    Deployment = 1,
    /// Users around the APs (sum-rate).
    Users = 2,
    /// The world's fading and noise draws (one stream per method run).
    World = 3,
    /// The edge server's random subsets (one stream per method run).
    Server = 4,
    /// The orientation of the APs' arrays (angles measured only; a stream of its own so that
    /// the deployment's positions do not change).
    Arrays = 5,
    /// The AP-target links of a factory hall (docs/factory.md; a stream of its own).
    Links = 6,
    /// The target's motion along a track (docs/tracking.md; a stream of its own).
    Motion = 7,
    /// The machines of a drawn hall (docs/hall.md; a stream of its own).
    Hall = 8,
}

/// SplitMix64 finaliser: a bijective 64-bit mixer.
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The generator of stream `purpose` of trial `trial` at point stream `stream` under `seed`.
pub fn trial_rng(seed: u64, stream: u64, trial: u64, purpose: Purpose) -> TrialRng {
    let mut h = mix64(seed);
    for part in [stream, trial, purpose as u64] {
        h = mix64(h ^ part);
    }
    let mut bytes = [0u8; 32];
    let mut state = h;
    for chunk in bytes.chunks_exact_mut(8) {
        state = mix64(state);
        chunk.copy_from_slice(&state.to_le_bytes());
    }
    TrialRng::from_seed(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_are_distinct_and_stable() {
        let a = trial_rng(1, 0, 0, Purpose::World).next_u64();
        let b = trial_rng(1, 0, 1, Purpose::World).next_u64();
        let c = trial_rng(1, 0, 0, Purpose::Server).next_u64();
        let d = trial_rng(2, 0, 0, Purpose::World).next_u64();
        let e = trial_rng(1, 1, 0, Purpose::World).next_u64();
        let all = [a, b, c, d, e];
        for i in 0..all.len() {
            for j in 0..i {
                assert_ne!(all[i], all[j]);
            }
        }
        assert_eq!(a, trial_rng(1, 0, 0, Purpose::World).next_u64());
        // value stability: pinned first output (changes only with the seeding scheme)
        assert_eq!(mix64(0), 0xE220_A839_7B1D_CDAF);
    }
}
