//! Seeded randomness. Every random draw in modpol comes from a ChaCha generator
//! that is passed in explicitly; parallel work derives one independent stream per
//! (seed, trial, episode) so results do not depend on the thread count.

use rand::SeedableRng;

/// The generator used everywhere in modpol.
pub type Rng = rand_chacha::ChaCha8Rng;

/// A generator seeded from one number.
pub fn from_seed(seed: u64) -> Rng {
    Rng::seed_from_u64(seed)
}

/// An independent stream for one (seed, trial, episode) triple.
///
/// The triple is mixed with SplitMix64 so that neighbouring indices give
/// unrelated streams, and the ChaCha stream id separates trials.
pub fn stream(seed: u64, trial: u64, episode: u64) -> Rng {
    let mut rng = Rng::seed_from_u64(splitmix64(seed ^ splitmix64(episode)));
    rng.set_stream(trial);
    rng
}

/// One round of SplitMix64 (Steele, Lea & Flood 2014): a cheap bijective mixer.
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng as _;

    #[test]
    fn streams_differ_and_repeat() {
        let a: f64 = stream(1, 0, 0).random();
        let b: f64 = stream(1, 0, 1).random();
        let c: f64 = stream(1, 1, 0).random();
        let a2: f64 = stream(1, 0, 0).random();
        assert_eq!(a, a2);
        assert_ne!(a, b);
        assert_ne!(a, c);
    }
}
