//! Random draws that do not depend on the order or thread they are drawn in.
//!
//! Each draw is addressed by `(seed, stream, counter)`: ChaCha8 seeded with the run's seed, its
//! stream set to the drone (or a channel id), and its word position to the step. The same run
//! therefore gives bit-identical results on one thread or many.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

/// Words reserved per `(stream, counter)`: enough for a few normals.
const WORDS: u128 = 64;

/// A generator positioned at `(stream, counter)` of the run `seed`.
pub fn at(seed: u64, stream: u64, counter: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r.set_word_pos(counter as u128 * WORDS);
    r
}

/// A standard normal from `rng`.
pub fn normal(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// A uniform number in `[0, 1)` from `rng`.
pub fn uniform(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
}

/// Stream ids of the channels that are not per drone (drone streams are `0..n`).
pub mod channel {
    /// The shared wind gust.
    pub const GUST: u64 = u64::MAX;
    /// Packet loss draws live at `LINKS + sender`.
    pub const LINKS: u64 = 1 << 40;
    /// Leader-to-follower message loss at `LEADER + follower`.
    pub const LEADER: u64 = 1 << 41;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_addressed_not_ordered() {
        let a: Vec<f64> = (0..5).map(|k| normal(&mut at(7, 3, k))).collect();
        let b: Vec<f64> = (0..5).rev().map(|k| normal(&mut at(7, 3, k))).collect();
        let b: Vec<f64> = b.into_iter().rev().collect();
        assert_eq!(a, b);
        assert_ne!(normal(&mut at(7, 3, 0)), normal(&mut at(7, 4, 0)));
        assert_ne!(normal(&mut at(7, 3, 0)), normal(&mut at(8, 3, 0)));
        let u = uniform(&mut at(1, 1, 1));
        assert!((0.0..1.0).contains(&u));
    }
}
