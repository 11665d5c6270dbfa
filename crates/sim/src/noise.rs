//! Random draws that do not depend on the order or thread they are drawn in.
//!
//! Each draw is addressed by `(seed, stream, counter)`: the run's seed, the drone (or a channel
//! id) and the step. The generator is SplitMix64 (Steele, Lea and Flood, OOPSLA 2014) started
//! from a hash of the address: a counter-based generator whose outputs pass BigCrush. Written
//! here rather than positioning ChaCha8 per draw because a ChaCha8 positioned per drone and
//! step refills a 256-byte block every time, which was a tenth of a 20,000-drone step; this is
//! a few multiplications a word. The same run therefore gives bit-identical results on one
//! thread or many.

use rand_core::{Rng, TryRng};
use rand_distr::{Distribution, StandardNormal};
use std::convert::Infallible;

/// A SplitMix64 stream at one `(seed, stream, counter)` address.
#[derive(Debug, Clone)]
pub struct Draws {
    state: u64,
}

const GOLDEN: u64 = 0x9e37_79b9_7f4a_7c15;

/// SplitMix64's output function (a bijective mixer).
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl TryRng for Draws {
    type Error = Infallible;

    fn try_next_u32(&mut self) -> Result<u32, Infallible> {
        Ok((self.next_u64() >> 32) as u32)
    }

    fn try_next_u64(&mut self) -> Result<u64, Infallible> {
        self.state = self.state.wrapping_add(GOLDEN);
        Ok(mix(self.state))
    }

    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Infallible> {
        for chunk in dst.chunks_mut(8) {
            let w = self.next_u64().to_le_bytes();
            chunk.copy_from_slice(&w[..chunk.len()]);
        }
        Ok(())
    }
}

/// A generator positioned at `(stream, counter)` of the run `seed`.
pub fn at(seed: u64, stream: u64, counter: u64) -> Draws {
    // Each part goes through the mixer before the next is added, so nearby addresses start
    // far apart.
    let h = mix(mix(mix(seed ^ GOLDEN) ^ stream) ^ counter.wrapping_mul(GOLDEN));
    Draws { state: h }
}

/// A standard normal from `rng`.
pub fn normal(rng: &mut Draws) -> f64 {
    StandardNormal.sample(rng)
}

/// A uniform number in `[0, 1)` from `rng`.
pub fn uniform(rng: &mut Draws) -> f64 {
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
