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

/// A standard normal from `rng`, by `rand_distr`'s ziggurat. (A hand-written 128-layer
/// ziggurat that took a third fewer instructions per draw was measured end to end once the
/// noises were held between draws: within the noise of the machine, so the crate's.)
#[inline]
pub fn normal(rng: &mut Draws) -> f64 {
    rand_distr::Distribution::sample(&rand_distr::StandardNormal, rng)
}

/// Three standard normals from `rng`, in order.
#[inline]
pub fn normal3(rng: &mut Draws) -> [f64; 3] {
    [normal(rng), normal(rng), normal(rng)]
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
    /// Per-drone turbulence at `TURBULENCE + drone` (the GPS error is at `drone`).
    pub const TURBULENCE: u64 = 1 << 42;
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

    /// The standard normal CDF, to ~1e-7 (Abramowitz and Stegun 7.1.26 for erf).
    fn phi(x: f64) -> f64 {
        let z = x.abs() / std::f64::consts::SQRT_2;
        let t = 1.0 / (1.0 + 0.327_591_1 * z);
        let poly = t
            * (0.254_829_592
                + t * (-0.284_496_736
                    + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
        let erf = 1.0 - poly * (-z * z).exp();
        if x >= 0.0 {
            0.5 * (1.0 + erf)
        } else {
            0.5 * (1.0 - erf)
        }
    }

    #[test]
    fn normals_have_the_normal_distribution() {
        let n = 400_000;
        let mut xs: Vec<f64> = (0..n as u64)
            .map(|k| normal(&mut at(3, k % 97, k / 97)))
            .collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let kurt = xs.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n as f64 / (var * var);
        // Standard errors at n = 400,000: mean 0.0016, variance 0.0022, kurtosis 0.008.
        assert!(mean.abs() < 0.008, "mean {mean}");
        assert!((var - 1.0).abs() < 0.011, "variance {var}");
        assert!((kurt - 3.0).abs() < 0.04, "kurtosis {kurt}");
        // Both tails, including the far one (a ziggurat samples beyond its base layer,
        // R ≈ 3.44 for 128 layers, by a separate method).
        let beyond = |r: f64| xs.iter().filter(|x| x.abs() > r).count() as f64 / n as f64;
        let want3 = 2.0 * (1.0 - phi(3.0));
        assert!(
            (beyond(3.0) - want3).abs() < 0.2 * want3,
            "P(|x| > 3) = {}",
            beyond(3.0)
        );
        let far = 3.442_619_855_899;
        let want = 2.0 * (1.0 - phi(far));
        assert!(
            (beyond(far) - want).abs() < 0.25 * want,
            "tail {}",
            beyond(far)
        );
        assert!(xs.iter().all(|x| x.is_finite()));
        // Kolmogorov–Smirnov: the 0.1 % critical value is 1.95 / √n ≈ 0.0031.
        xs.sort_by(f64::total_cmp);
        let d = xs
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                let c = phi(x);
                (c - i as f64 / n as f64)
                    .abs()
                    .max(((i + 1) as f64 / n as f64 - c).abs())
            })
            .fold(0.0, f64::max);
        assert!(d < 0.0031, "KS distance {d}");
    }
}
