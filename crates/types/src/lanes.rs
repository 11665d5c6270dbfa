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

use nalgebra::Vector3;
use simba::simd::{SimdBool, SimdRealField, SimdValue};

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
            prop_assert!(c.norm() <= limit.max(v.norm().min(limit)) * (1.0 + 1e-12) + 1e-12);
        }
    }

    #[test]
    fn a_nan_is_limited_to_minus_limit_and_kept_by_clamp() {
        assert_eq!(limit_abs(f64::NAN, 2.0), -2.0);
        assert!(clamp(f64::NAN, 0.0, 1.0).is_nan());
    }
}
