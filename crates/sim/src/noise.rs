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

/// A standard normal from `rng`: Marsaglia and Tsang's ziggurat ("The Ziggurat Method for
/// Generating Random Variables", J. Stat. Softw. 5(8), 2000) with 128 layers. Written here
/// rather than taken from `rand_distr::StandardNormal` (also a ziggurat) because the
/// simulator draws six normals per drone and step with wind and GPS noise, and this one
/// takes a third fewer instructions (callgrind, 2,000 quadrotors × 200 steps: 58 → 38 per
/// draw, the generator included): one 64-bit word gives both the layer (low 7 bits) and the
/// signed abscissa (high 32 bits), so 97 % of draws are a table lookup, a compare and a
/// multiply. Exact in distribution
/// (the wedges and the tail are sampled by rejection); a test checks moments, tails and
/// the Kolmogorov–Smirnov distance.
#[inline]
pub fn normal(rng: &mut Draws) -> f64 {
    normal_from(rng, zig())
}

/// Three standard normals from `rng` (the tables looked up once). Always inlined: called,
/// it returns the three through memory and the caller's packed reads of them stall on the
/// three separate stores (perf: a quarter of the noisy command's samples).
#[inline(always)]
pub fn normal3(rng: &mut Draws) -> [f64; 3] {
    let z = zig();
    [
        normal_from(rng, z),
        normal_from(rng, z),
        normal_from(rng, z),
    ]
}

#[inline(always)]
fn normal_from(rng: &mut Draws, z: &Zig) -> f64 {
    let u = rng.next_u64();
    let (i, h) = ((u & 127) as usize, (u >> 32) as u32 as i32);
    if h.unsigned_abs() < z.k[i] {
        return f64::from(h) * z.w[i];
    }
    normal_slow(rng, z, i, h)
}

/// The rejection part of [`normal`]: the base layer's tail and the layers' wedges.
#[cold]
fn normal_slow(rng: &mut Draws, z: &Zig, mut i: usize, mut h: i32) -> f64 {
    loop {
        let x = f64::from(h) * z.w[i];
        if i == 0 {
            // The tail beyond R, by Marsaglia's exponential method.
            loop {
                let x = -open01(rng).ln() / ZIG_R;
                let y = -open01(rng).ln();
                if y + y >= x * x {
                    return if h > 0 { ZIG_R + x } else { -ZIG_R - x };
                }
            }
        }
        if z.f[i] + uniform(rng) * (z.f[i - 1] - z.f[i]) < (-0.5 * x * x).exp() {
            return x;
        }
        let u = rng.next_u64();
        (i, h) = ((u & 127) as usize, (u >> 32) as u32 as i32);
        if h.unsigned_abs() < z.k[i] {
            return f64::from(h) * z.w[i];
        }
    }
}

/// Where the 128-layer ziggurat's base layer meets its tail, and each layer's area.
const ZIG_R: f64 = 3.442_619_855_899;
const ZIG_V: f64 = 9.912_563_035_262_17e-3;

/// The ziggurat's tables: per layer, the acceptance threshold on `|h|`, the scale from `h`
/// to `x`, and the density at the layer's edge.
struct Zig {
    k: [u32; 128],
    w: [f64; 128],
    f: [f64; 128],
}

fn zig() -> &'static Zig {
    static TABLES: std::sync::LazyLock<Zig> = std::sync::LazyLock::new(|| {
        // Marsaglia and Tsang's `zigset`, for 32-bit signed abscissae.
        let m = 2_147_483_648.0;
        let (mut d, mut t) = (ZIG_R, ZIG_R);
        let q = ZIG_V / (-0.5 * d * d).exp();
        let mut z = Zig {
            k: [0; 128],
            w: [0.0; 128],
            f: [0.0; 128],
        };
        z.k[0] = (d / q * m) as u32;
        z.k[1] = 0;
        z.w[0] = q / m;
        z.w[127] = d / m;
        z.f[0] = 1.0;
        z.f[127] = (-0.5 * d * d).exp();
        for i in (1..=126).rev() {
            d = (-2.0 * (ZIG_V / d + (-0.5 * d * d).exp()).ln()).sqrt();
            z.k[i + 1] = (d / t * m) as u32;
            t = d;
            z.f[i] = (-0.5 * d * d).exp();
            z.w[i] = d / m;
        }
        z
    });
    &TABLES
}

/// A uniform number in `(0, 1]` (never 0, for logarithms).
fn open01(rng: &mut Draws) -> f64 {
    ((rng.next_u64() >> 11) + 1) as f64 / (1u64 << 53) as f64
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
        // Both tails, including the part beyond the base layer (R ≈ 3.44).
        let beyond = |r: f64| xs.iter().filter(|x| x.abs() > r).count() as f64 / n as f64;
        let want3 = 2.0 * (1.0 - phi(3.0));
        assert!(
            (beyond(3.0) - want3).abs() < 0.2 * want3,
            "P(|x| > 3) = {}",
            beyond(3.0)
        );
        let want = 2.0 * (1.0 - phi(ZIG_R));
        assert!(
            (beyond(ZIG_R) - want).abs() < 0.25 * want,
            "tail {}",
            beyond(ZIG_R)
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
