//! Arithmetic written once for one drone or for several side by side.
//!
//! The simulator's inner loop (reference, controller, model) is a few dozen floating-point
//! operations per drone and step. Written over [`Lane`] instead of `f64`, the same function
//! runs one drone (`T = f64`, where a select is a plain `if`) or four at once
//! (`T = `[`F64x4`], nalgebra's own SIMD scalar from `simba`, one register pair on baseline
//! x86-64), with the very same operations in the same order on every lane: IEEE arithmetic
//! is exact per lane, and a select only picks, so the two give the same bits.
//!
//! Branches become selects: [`Lane::pick`] where the scalar code had an `if`; where one side
//! costs (a square root), `mask.any()` skips it when no lane needs it.
//!
//! The quadrotor's trigonometry is only written over four lanes ([`sin_cos4`], [`atan2_4`],
//! [`asin4`]: fdlibm's polynomial kernels where they apply, the C library per lane
//! elsewhere); its one-drone forms take lane 0 ([`one`]), so a drone gets the same bits alone
//! or in a packet.

use nalgebra::Vector3;
use simba::simd::{SimdBool, SimdComplexField, SimdPartialOrd, SimdRealField, SimdValue};

/// A per-lane condition of [`F64x4`]s (`Mask4::from([bool; 4])`).
pub use simba::simd::WideBoolF64x4 as Mask4;
/// Four `f64` lanes.
pub use simba::simd::WideF64x4 as F64x4;

/// A number that is one drone's (`f64`) or several drones' ([`F64x4`]).
pub trait Lane: SimdRealField<Element = f64> + Copy {
    /// Every lane `x`.
    #[inline(always)]
    fn k(x: f64) -> Self {
        Self::splat(x)
    }

    /// `yes` where `mask` holds, else `no`, per lane.
    #[inline(always)]
    fn pick(mask: Self::SimdBool, yes: Self, no: Self) -> Self {
        yes.select(mask, no)
    }
}

impl<T: SimdRealField<Element = f64> + Copy> Lane for T {}

/// Whether any lane of `mask` holds.
#[inline(always)]
pub fn any<B: SimdBool>(mask: B) -> bool {
    mask.any()
}

/// Whether every lane of `mask` holds.
#[inline(always)]
pub fn all<B: SimdBool>(mask: B) -> bool {
    mask.all()
}

/// `x` within `[−limit, limit]` (`limit ≥ 0`); a NaN becomes `−limit`. For `f64` two
/// instructions (x86's `maxsd`, `minsd`), where `f64::clamp` also checks its bounds.
#[inline(always)]
pub fn limit_abs<T: Lane>(x: T, limit: T) -> T {
    let y = T::pick(x.simd_gt(-limit), x, -limit);
    T::pick(y.simd_lt(limit), y, limit)
}

/// Each component of `v` within `[−limit, limit]`.
#[inline(always)]
pub fn clamp_each<T: Lane>(v: Vector3<T>, limit: T) -> Vector3<T> {
    Vector3::new(
        limit_abs(v.x, limit),
        limit_abs(v.y, limit),
        limit_abs(v.z, limit),
    )
}

/// `x` within `[lo, hi]` as `f64::clamp` does it (a NaN stays NaN).
#[inline(always)]
pub fn clamp<T: Lane>(x: T, lo: T, hi: T) -> T {
    let x = T::pick(x.simd_lt(lo), lo, x);
    T::pick(x.simd_gt(hi), hi, x)
}

/// `v` scaled down to norm `limit` where it is longer (lanes of norm zero unchanged).
#[inline(always)]
pub fn clamp_norm<T: Lane>(v: Vector3<T>, limit: T) -> Vector3<T> {
    let n2 = v.norm_squared();
    let over = n2.simd_gt(limit * limit) & n2.simd_gt(T::k(0.0));
    if !any(over) {
        return v;
    }
    // `× 1` leaves the other lanes exactly as they were.
    v * T::pick(over, limit / n2.simd_sqrt(), T::k(1.0))
}

/// fdlibm's kernels (Sun Microsystems, 1993; the C library's ancestor), which are within
/// 1 ulp on their ranges without argument reduction: `sin` and `cos` on `|x| ≤ π/4`, `asin`
/// on `|x| ≤ 0.5`, `atan` on `|x| < 7/16` (measured against the C library on 400,000 points
/// of each range: at most 1 ulp apart; the property test allows 2). Lanes outside fall back
/// to the C library one by one, so a value gets the same bits whichever lanes it shares a
/// packet with. A quadrotor's tilts stay within those ranges in normal flight (the default
/// tilt limit is 35°), and four lanes of polynomials cost about what one library call does.
mod fdlibm {
    pub const S: [f64; 6] = [
        -1.666_666_666_666_663_2e-1,
        8.333_333_333_322_49e-3,
        -1.984_126_982_985_795e-4,
        2.755_731_370_707_006_8e-6,
        -2.505_076_025_340_686_3e-8,
        1.589_690_995_211_55e-10,
    ];
    pub const C: [f64; 6] = [
        4.166_666_666_666_66e-2,
        -1.388_888_888_887_411e-3,
        2.480_158_728_947_673e-5,
        -2.755_731_435_139_066_3e-7,
        2.087_572_321_298_175e-9,
        -1.135_964_755_778_819_5e-11,
    ];
    pub const PS: [f64; 6] = [
        1.666_666_666_666_666_6e-1,
        -3.255_658_186_224_009e-1,
        2.012_125_321_348_629_3e-1,
        -4.005_553_450_067_941e-2,
        7.915_349_942_898_145e-4,
        3.479_331_075_960_212e-5,
    ];
    pub const QS: [f64; 4] = [
        -2.403_394_911_734_414,
        2.020_945_760_233_505_7,
        -6.882_839_716_054_533e-1,
        7.703_815_055_590_194e-2,
    ];
    pub const AT: [f64; 11] = [
        3.333_333_333_333_293e-1,
        -1.999_999_999_987_648_3e-1,
        1.428_571_427_250_346_6e-1,
        -1.111_111_040_546_235_7e-1,
        9.090_887_133_436_507e-2,
        -7.691_876_205_044_83e-2,
        6.661_073_137_387_531e-2,
        -5.833_570_133_790_573_5e-2,
        4.976_877_994_615_932_4e-2,
        -3.653_157_274_421_691_6e-2,
        1.628_582_011_536_578_2e-2,
    ];
}

/// `(sin x, cos x)` on four lanes.
#[inline(always)]
pub fn sin_cos4(x: F64x4) -> (F64x4, F64x4) {
    use fdlibm::{C, S};
    let k = F64x4::splat;
    let z = x * x;
    let v = z * x;
    let r = k(S[1]) + z * (k(S[2]) + z * (k(S[3]) + z * (k(S[4]) + z * k(S[5]))));
    let sin = x + v * (k(S[0]) + z * r);
    let r =
        z * (k(C[0]) + z * (k(C[1]) + z * (k(C[2]) + z * (k(C[3]) + z * (k(C[4]) + z * k(C[5]))))));
    let hz = k(0.5) * z;
    let w = k(1.0) - hz;
    let cos = w + (((k(1.0) - w) - hz) + z * r);
    let near = x.simd_abs().simd_le(k(std::f64::consts::FRAC_PI_4));
    if all(near) {
        return (sin, cos);
    }
    (
        F64x4::pick(near, sin, map4(x, f64::sin)),
        F64x4::pick(near, cos, map4(x, f64::cos)),
    )
}

/// `atan2(y, x)` on four lanes.
#[inline(always)]
pub fn atan2_4(y: F64x4, x: F64x4) -> F64x4 {
    use fdlibm::AT;
    let k = F64x4::splat;
    // For x > 0 fdlibm's atan2 is atan(y / x).
    let t = y / x;
    let z = t * t;
    let w = z * z;
    let s1 = z
        * (k(AT[0])
            + w * (k(AT[2]) + w * (k(AT[4]) + w * (k(AT[6]) + w * (k(AT[8]) + w * k(AT[10]))))));
    let s2 = w * (k(AT[1]) + w * (k(AT[3]) + w * (k(AT[5]) + w * (k(AT[7]) + w * k(AT[9])))));
    let atan = t - t * (s1 + s2);
    let near = x.simd_gt(k(0.0)) & t.simd_abs().simd_lt(k(7.0 / 16.0));
    if all(near) {
        return atan;
    }
    let lib = F64x4::from(std::array::from_fn(|l| y.extract(l).atan2(x.extract(l))));
    F64x4::pick(near, atan, lib)
}

/// `asin x` on four lanes.
#[inline(always)]
pub fn asin4(x: F64x4) -> F64x4 {
    use fdlibm::{PS, QS};
    let k = F64x4::splat;
    let t = x * x;
    let p = t
        * (k(PS[0])
            + t * (k(PS[1]) + t * (k(PS[2]) + t * (k(PS[3]) + t * (k(PS[4]) + t * k(PS[5]))))));
    let q = k(1.0) + t * (k(QS[0]) + t * (k(QS[1]) + t * (k(QS[2]) + t * k(QS[3]))));
    let asin = x + x * (p / q);
    let near = x.simd_abs().simd_le(k(0.5));
    if all(near) {
        return asin;
    }
    F64x4::pick(near, asin, map4(x, f64::asin))
}

/// `f` on each lane of `x`.
#[inline(always)]
pub fn map4(x: F64x4, f: impl Fn(f64) -> f64) -> F64x4 {
    F64x4::from(x.0.to_array().map(f))
}

/// `x` in every lane: the input of a one-drone form of a function written only over four
/// lanes, whose answer is then lane 0 (so a drone alone gets the bits it gets in a packet).
#[inline(always)]
pub fn one(x: f64) -> F64x4 {
    F64x4::splat(x)
}

/// Lane `l` of each component.
#[inline(always)]
pub fn extract(v: &Vector3<F64x4>, l: usize) -> Vector3<f64> {
    Vector3::new(v.x.extract(l), v.y.extract(l), v.z.extract(l))
}

/// `v` into lane `l`.
#[inline(always)]
pub fn replace(v: &mut Vector3<F64x4>, l: usize, x: Vector3<f64>) {
    v.x.replace(l, x.x);
    v.y.replace(l, x.y);
    v.z.replace(l, x.z);
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn wide(x: [f64; 4]) -> F64x4 {
        F64x4::from(x)
    }

    fn special() -> impl Strategy<Value = f64> {
        prop_oneof![
            -1e3f64..1e3,
            Just(0.0),
            Just(-0.0),
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(5.0),
            Just(-5.0),
        ]
    }

    proptest! {
        /// Four lanes give each lane's scalar result bit for bit, specials included.
        #[test]
        fn lanes_match_the_scalar_per_lane(
            x in prop::array::uniform4(special()),
            y in prop::array::uniform4(special()),
            z in prop::array::uniform4(special()),
            limit in 0.0f64..10.0,
        ) {
            let v = Vector3::new(wide(x), wide(y), wide(z));
            let lim = F64x4::splat(limit);
            let each = clamp_each(v, lim);
            let norm = clamp_norm(v, lim);
            let c = clamp(v.x, F64x4::splat(-1.0), F64x4::splat(1.0));
            for l in 0..4 {
                let s = Vector3::new(x[l], y[l], z[l]);
                let bits = |v: Vector3<f64>| v.map(f64::to_bits);
                prop_assert_eq!(bits(extract(&each, l)), bits(clamp_each(s, limit)));
                prop_assert_eq!(bits(extract(&norm, l)), bits(clamp_norm(s, limit)));
                prop_assert_eq!(c.extract(l).to_bits(), clamp(x[l], -1.0, 1.0).to_bits());
            }
        }

        /// The scalar forms are the textbook ones.
        #[test]
        fn scalar_forms_are_the_usual_ones(x in -1e3f64..1e3, limit in 0.0f64..10.0) {
            prop_assert_eq!(limit_abs(x, limit), x.clamp(-limit, limit));
            prop_assert_eq!(clamp(x, -1.0, 1.0), x.clamp(-1.0, 1.0));
            let v = Vector3::new(x, 2.0 * x, -x);
            let c = clamp_norm(v, limit);
            if v.norm() <= limit {
                prop_assert_eq!(c, v);
            } else {
                prop_assert!((c.norm() - limit).abs() <= 1e-12 * limit.max(1.0));
                prop_assert!((c - v * (limit / v.norm())).norm() <= 1e-9 * v.norm());
            }
        }
    }

    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64).abs_diff(b.to_bits() as i64)
    }

    proptest! {
        /// The four-lane trigonometry is the C library's within 2 ulp on the ranges the
        /// quadrotor uses (tilts and their sines within ±1.2, mostly on the polynomials;
        /// headings anywhere) and agrees lane by lane with itself on one lane.
        #[test]
        fn lane_trigonometry_is_within_two_ulp(
            x in prop::array::uniform4(prop_oneof![3 => -1.2f64..1.2, 1 => -10.0f64..10.0]),
            y in prop::array::uniform4(-1.2f64..1.2),
            z in prop::array::uniform4(0.05f64..3.0),
        ) {
            let (s, c) = sin_cos4(F64x4::from(x));
            let at = atan2_4(F64x4::from(y), F64x4::from(z));
            let yy = y.map(|v| v * 0.8);
            let asn = asin4(F64x4::from(yy));
            for l in 0..4 {
                prop_assert!(ulps(s.extract(l), x[l].sin()) <= 2 || (s.extract(l) - x[l].sin()).abs() < 1e-16);
                prop_assert!(ulps(c.extract(l), x[l].cos()) <= 2 || (c.extract(l) - x[l].cos()).abs() < 1e-16);
                prop_assert!(ulps(at.extract(l), y[l].atan2(z[l])) <= 2);
                prop_assert!(ulps(asn.extract(l), yy[l].asin()) <= 2);
                let (s1, _) = sin_cos4(one(x[l]));
                prop_assert_eq!(s1.extract(0).to_bits(), s.extract(l).to_bits());
            }
        }
    }

    #[test]
    fn a_nan_is_limited_to_minus_limit_and_kept_by_clamp() {
        assert_eq!(limit_abs(f64::NAN, 2.0), -2.0);
        assert!(clamp(f64::NAN, 0.0, 1.0).is_nan());
    }
}
