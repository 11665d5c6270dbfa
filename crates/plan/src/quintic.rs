//! Rest-to-rest minimum-jerk segments: `p(τ) = p0 + (p1 − p0)·s(τ)`, `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`,
//! `τ = t/T`.
//!
//! Velocity and acceleration are zero at both ends. Along the straight path the speed peaks at
//! `15/8 · D/T` (τ = ½) and the acceleration at `10/√3 · D/T²` (τ = ½ ∓ √3/6), which gives the
//! shortest duration that respects given limits in closed form.
//!
//! A segment may also carry a [`Turn`]: the drone turns rigidly about an axis with the same
//! blend, `p(s) = p0 + d·s + R(Θ·s)·r − r` with `r` its offset from the axis and `d` the
//! translation that makes it end at `p1`. A formation whose drones share one turn moves as a
//! rigid body (a rotating hold); every drone still starts and ends at rest.

use aeroswarm_types::Vec3;
use aeroswarm_types::lanes::{Lane, all, any, clamp};
use nalgebra::Vector3;
use serde::Serialize;

/// Peak of `s'(τ)` for the quintic blend `s(τ)`.
pub const PEAK_VEL: f64 = 15.0 / 8.0;
/// Peak of `|s''(τ)|`.
pub const PEAK_ACC: f64 = 5.773_502_691_896_258; // 10/√3

/// One rest-to-rest segment from `p0` at `t0` to `p1` at `t0 + duration_s`: straight, or
/// turning about an axis ([`Turn`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Quintic {
    /// Start time (s).
    pub t0: f64,
    /// Duration (s, > 0).
    pub duration_s: f64,
    /// Start position (m, ENU).
    pub p0: Vec3,
    /// End position (m, ENU).
    pub p1: Vec3,
    /// The rotation the drone makes on the way; `None` for a straight segment.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub turn: Option<Turn>,
}

/// A rotation carried by a segment: about the line through `centre` along `axis`, by
/// `angle_rad` (right-handed: counter-clockwise seen from the axis' tip), with the segment's
/// blend. The translation is whatever takes the turned start to `p1`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Turn {
    /// A point of the axis (m, ENU).
    pub centre: Vec3,
    /// The axis' direction (unit).
    pub axis: Vec3,
    /// The angle turned over the segment (rad).
    pub angle_rad: f64,
}

/// A turning segment in the form its evaluation uses: `p(s) = p0 + d·s + (cos Θs − 1)·u +
/// sin Θs·w`, where `u` is the start's offset from the axis (perpendicular part) and
/// `w = axis × u`; `|u| = |w| = ρ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arc {
    /// Translation over the segment (m).
    pub d: Vec3,
    /// Perpendicular offset from the axis at the start (m).
    pub u: Vec3,
    /// `axis × u` (m).
    pub w: Vec3,
    /// Angle (rad).
    pub angle: f64,
}

impl Arc {
    /// Position offset from `p0`, `dp/ds` and `d²p/ds²` at blend `s`.
    #[inline]
    pub fn at(&self, s: f64) -> (Vec3, Vec3, Vec3) {
        let (sn, cs) = (self.angle * s).sin_cos();
        let th = self.angle;
        (
            self.d * s + self.u * (cs - 1.0) + self.w * sn,
            self.d + (self.w * cs - self.u * sn) * th,
            -(self.u * cs + self.w * sn) * (th * th),
        )
    }

    /// Radius of the circle the rotation moves the drone on (m): `|u|`, or `|w|` when larger
    /// (an axis a hair off unit length, as a file may carry it, makes them differ).
    pub fn radius(&self) -> f64 {
        self.u.norm().max(self.w.norm())
    }

    /// A bound on `|dp/ds|` over the segment (m): the translation plus the arc's length.
    pub fn path_rate(&self) -> f64 {
        self.d.norm() + self.angle.abs() * self.radius()
    }
}

/// Largest singular value of the 3×2 matrix `[u w]` restricted to the axes in `mask`: the
/// most `|(−sin φ·u + cos φ·w)|` there can be over `φ`, on those axes.
fn sigma_max(u: Vec3, w: Vec3, mask: Vec3) -> f64 {
    let (u, w) = (u.component_mul(&mask), w.component_mul(&mask));
    let (a, b, c) = (u.norm_squared(), u.dot(&w), w.norm_squared());
    let half = 0.5 * (a + c);
    (half + ((0.5 * (a - c)).powi(2) + b * b).sqrt()).sqrt()
}

impl Quintic {
    /// A straight segment.
    pub fn straight(t0: f64, duration_s: f64, p0: Vec3, p1: Vec3) -> Quintic {
        Quintic {
            t0,
            duration_s,
            p0,
            p1,
            turn: None,
        }
    }

    /// Position, velocity and acceleration at absolute time `t` (clamped to the segment).
    #[inline]
    pub fn eval(&self, t: f64) -> (Vec3, Vec3, Vec3) {
        match self.arc() {
            None => eval_lanes(self.t0, self.duration_s, self.p0, self.p1, t),
            Some(arc) => {
                let (s, ds, dds) = blend_at(self, t);
                let (p, dp, ddp) = arc.at(s);
                (self.p0 + p, dp * ds, ddp * (ds * ds) + dp * dds)
            }
        }
    }

    /// At rest throughout: the same point at both ends and no turn.
    #[inline]
    pub fn is_hold(&self) -> bool {
        self.p0 == self.p1 && self.turn.is_none()
    }

    /// The turn in evaluation form; `None` for a straight segment.
    pub fn arc(&self) -> Option<Arc> {
        let turn = self.turn?;
        let r = self.p0 - turn.centre;
        let u = r - turn.axis * turn.axis.dot(&r);
        let w = turn.axis.cross(&u);
        let (sn, cs) = turn.angle_rad.sin_cos();
        let end = u * (cs - 1.0) + w * sn;
        Some(Arc {
            d: self.p1 - self.p0 - end,
            u,
            w,
            angle: turn.angle_rad,
        })
    }

    /// The blend `s ∈ [0, 1]` at time `t` (clamped to the segment).
    #[inline]
    pub fn blend(&self, t: f64) -> f64 {
        blend_at(self, t).0
    }

    /// Where the drone is at blend `s ∈ [0, 1]`.
    #[inline]
    pub fn at_blend(&self, s: f64) -> Vec3 {
        match self.arc() {
            None => self.p0 + (self.p1 - self.p0) * s,
            Some(arc) => self.p0 + arc.at(s).0,
        }
    }

    /// A bound on how far the drone moves per unit of blend (m): `|p1 − p0|` when straight.
    pub fn path_rate(&self) -> f64 {
        self.arc()
            .map_or_else(|| (self.p1 - self.p0).norm(), |a| a.path_rate())
    }

    /// Straight pieces the path stays within `tolerance_m` of, as blend values `0 = s₀ < … <
    /// s_k = 1`: one piece when straight; a turn in steps short enough that the chord strays
    /// at most `ρΘ²/(8k²)` (linear interpolation's error bound with `|d²p/ds²| = ρΘ²`, the
    /// translation being linear in `s`), at most `max_pieces`. Returns the blends and the bound.
    pub fn chords(&self, tolerance_m: f64, max_pieces: usize) -> (Vec<f64>, f64) {
        let Some(arc) = self.arc() else {
            return (vec![0.0, 1.0], 0.0);
        };
        let bend = arc.radius() * arc.angle * arc.angle / 8.0;
        let k = ((bend / tolerance_m.max(1e-12)).sqrt().ceil() as usize).clamp(1, max_pieces);
        let s = (0..=k).map(|i| i as f64 / k as f64).collect();
        (s, bend / (k * k) as f64)
    }

    /// The lowest the path goes (m): the lower end when straight, its bounds' floor when
    /// turning.
    pub fn lowest_z(&self) -> f64 {
        if self.turn.is_some() {
            self.bounds().min.z
        } else {
            self.p0.z.min(self.p1.z)
        }
    }

    /// The box the path stays in (m): the ends when straight, the chords' points widened by
    /// their error bound when turning (within a centimetre), or, for a turn that would need
    /// more than 256 chords for that, the whole circle's box swept along the translation (a
    /// bound, not tight, in constant time: a file of long turns cannot make it slow).
    pub fn bounds(&self) -> aeroswarm_types::Aabb {
        let mut b = self.plane_bounds();
        // A turn about the vertical (an axis of exactly (0, 0, ±1), so the offset it turns has
        // no height) keeps each height of the drift's straight line: exact there (a ground
        // robot's turn stays on the ground, not a centimetre below it).
        if self
            .turn
            .is_some_and(|t| t.axis.x == 0.0 && t.axis.y == 0.0 && t.axis.z.abs() == 1.0)
        {
            b.min.z = self.p0.z.min(self.p1.z);
            b.max.z = self.p0.z.max(self.p1.z);
        }
        b
    }

    fn plane_bounds(&self) -> aeroswarm_types::Aabb {
        let (ss, err) = self.chords(1e-2, 256);
        if let Some(arc) = self.arc().filter(|_| err > 1e-2) {
            let axis = self.p0 - arc.u;
            let r = Vec3::from_fn(|i, _| arc.u[i].hypot(arc.w[i]));
            return aeroswarm_types::Aabb {
                min: axis + arc.d.inf(&Vec3::zeros()) - r,
                max: axis + arc.d.sup(&Vec3::zeros()) + r,
            };
        }
        let mut lo = Vec3::repeat(f64::INFINITY);
        let mut hi = Vec3::repeat(f64::NEG_INFINITY);
        for s in ss {
            let p = self.at_blend(s);
            lo = lo.inf(&p);
            hi = hi.sup(&p);
        }
        aeroswarm_types::Aabb {
            min: lo.add_scalar(-err),
            max: hi.add_scalar(err),
        }
    }

    /// End time (s).
    #[inline]
    pub fn t1(&self) -> f64 {
        self.t0 + self.duration_s
    }

    /// Peak horizontal speed, vertical speed and acceleration (m/s, m/s, m/s²): exact for a
    /// straight segment, proven upper bounds for a turn ([`turn_peaks`]).
    pub fn peaks(&self) -> (f64, f64, f64) {
        let t = self.duration_s;
        if let Some(arc) = self.arc() {
            return turn_peaks(&arc, t);
        }
        let d = self.p1 - self.p0;
        (
            PEAK_VEL * d.xy().norm() / t,
            PEAK_VEL * d.z.abs() / t,
            PEAK_ACC * d.norm() / (t * t),
        )
    }
}

/// The blend of segment `q` at `t` with its first two time derivatives.
#[inline]
fn blend_at(q: &Quintic, t: f64) -> (f64, f64, f64) {
    let tt = q.duration_s;
    let tau = ((t - q.t0) / tt).clamp(0.0, 1.0);
    let (t2, t3) = (tau * tau, tau * tau * tau);
    (
        (t3 * (10.0 - 15.0 * tau + 6.0 * t2)).clamp(0.0, 1.0),
        30.0 * t2 * (1.0 - tau) * (1.0 - tau) / tt,
        60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (tt * tt),
    )
}

/// Upper bounds on a turning segment's peak horizontal speed, vertical speed and acceleration
/// over `duration_s`. Speed: `|v| = |dp/ds|·s'` with the rotation's part of `dp/ds` at most
/// `|Θ|·σ` on the axes concerned (σ the largest singular value of `[u w]` there, so a turn
/// about a vertical axis adds nothing vertically). Acceleration: `|a| ≤ ρΘ²·s'² + L·|s''|`
/// (`L` [`Arc::path_rate`]), maximised over τ on a grid of 1000 steps plus the most the
/// bound can rise between grid points (its derivative is at most `2ρΘ²·max s'·max |s''| +
/// L·max |s'''|`, in units of `1/T²` per unit of τ), so a proof, not a sample.
pub fn turn_peaks(arc: &Arc, duration_s: f64) -> (f64, f64, f64) {
    let tt = duration_s;
    let th = arc.angle.abs();
    let h = arc.d.xy().norm() + th * sigma_max(arc.u, arc.w, Vec3::new(1.0, 1.0, 0.0));
    let z = arc.d.z.abs() + th * sigma_max(arc.u, arc.w, Vec3::new(0.0, 0.0, 1.0));
    let (k, l) = (arc.radius() * th * th, arc.path_rate());
    const STEPS: usize = 1000;
    let mut g = 0.0f64;
    for i in 0..=STEPS {
        let tau = i as f64 / STEPS as f64;
        let ds = 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau);
        let dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau);
        g = g.max(k * ds * ds + l * dds.abs());
    }
    // max |s'''| = 60 (at τ = 0 and 1).
    let slope = 2.0 * k * PEAK_VEL * PEAK_ACC + l * 60.0;
    let a = (g + slope * 0.5 / STEPS as f64) / (tt * tt);
    (PEAK_VEL * h / tt, PEAK_VEL * z / tt, a)
}

/// [`Quintic::eval`] of the segment `(t0, duration, p0, p1)` on one drone (`T = f64`) or
/// several side by side ([`aeroswarm_types::lanes`]), the same operations on every lane.
#[inline(always)]
pub fn eval_lanes<T: Lane>(
    t0: T,
    duration_s: T,
    p0: Vector3<T>,
    p1: Vector3<T>,
    t: T,
) -> (Vector3<T>, Vector3<T>, Vector3<T>) {
    // A hold (the same point at both ends) is that point at rest, whatever the time: the
    // polynomial's value too (d = 0, up to the sign of zero), without evaluating it.
    let hold = p0.x.simd_eq(p1.x) & p0.y.simd_eq(p1.y) & p0.z.simd_eq(p1.z);
    let rest = Vector3::repeat(T::k(0.0));
    if all(hold) {
        return (p0, rest, rest);
    }
    let one = T::k(1.0);
    let tau = clamp((t - t0) / duration_s, T::k(0.0), one);
    let (t2, t3) = (tau * tau, tau * tau * tau);
    let s = t3 * (T::k(10.0) - T::k(15.0) * tau + T::k(6.0) * t2);
    let ds = T::k(30.0) * t2 * (one - tau) * (one - tau) / duration_s;
    let dds = T::k(60.0) * tau * (one - tau) * (one - T::k(2.0) * tau) / (duration_s * duration_s);
    let d = p1 - p0;
    let (p, v, a) = (p0 + d * s, d * ds, d * dds);
    if !any(hold) {
        return (p, v, a);
    }
    let pick = |h: Vector3<T>, c: Vector3<T>| h.zip_map(&c, |h, c| T::pick(hold, h, c));
    (pick(p0, p), pick(rest, v), pick(rest, a))
}

/// The shortest duration for a straight quintic over `d` that keeps horizontal speed ≤ `vh`,
/// vertical speed ≤ `vz` and acceleration ≤ `a`.
pub fn min_duration(d: Vec3, vh: f64, vz: f64, a: f64) -> f64 {
    (PEAK_VEL * d.xy().norm() / vh)
        .max(PEAK_VEL * d.z.abs() / vz)
        .max((PEAK_ACC * d.norm() / a).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn min_duration_respects_limits_at_fine_sampling(
            d in prop::array::uniform3(-80.0..80.0f64), vh in 1.0..15.0f64, vz in 0.5..5.0f64, a in 0.5..8.0f64,
        ) {
            let d = Vec3::from(d);
            let t = min_duration(d, vh, vz, a);
            prop_assume!(t > 1e-6);
            let q = Quintic::straight(3.0, t, Vec3::zeros(), d);
            // Checked by sampling, independently of the closed-form peaks.
            let (mut mh, mut mz, mut ma) = (0.0f64, 0.0f64, 0.0f64);
            for k in 0..=2000 {
                let (_, v, acc) = q.eval(3.0 + t * k as f64 / 2000.0);
                mh = mh.max(v.xy().norm());
                mz = mz.max(v.z.abs());
                ma = ma.max(acc.norm());
            }
            prop_assert!(mh <= vh * (1.0 + 1e-9) && mz <= vz * (1.0 + 1e-9) && ma <= a * (1.0 + 1e-9));
            // And it is tight: one limit is reached (within sampling error).
            prop_assert!(mh > vh * 0.999 || mz > vz * 0.999 || ma > a * 0.995);
        }

        #[test]
        fn a_turn_is_smooth_rest_to_rest_and_within_its_bounds(
            p0 in prop::array::uniform3(-30.0..30.0f64),
            c in prop::array::uniform3(-30.0..30.0f64),
            axis in prop::array::uniform3(-1.0..1.0f64),
            angle in -7.0..7.0f64,
            d in prop::array::uniform3(-20.0..20.0f64),
            dur in 0.5..30.0f64,
        ) {
            let axis = Vec3::from(axis);
            prop_assume!(axis.norm() > 0.1);
            let q = turned(Vec3::from(p0), Vec3::from(c), axis.normalize(), angle, Vec3::from(d), 2.0, dur);
            // Rest at both ends, at p0 and p1.
            let (a0, v0, _) = q.eval(2.0);
            let (a1, v1, _) = q.eval(2.0 + dur);
            prop_assert!((a0 - q.p0).norm() < 1e-9 && (a1 - q.p1).norm() < 1e-9);
            prop_assert!(v0.norm() < 1e-9 && v1.norm() < 1e-9);
            // Velocity and acceleration are the position's derivatives.
            let (mut mh, mut mz, mut ma) = (0.0f64, 0.0f64, 0.0f64);
            let h = 1e-5 * dur;
            for k in 1..400 {
                let t = 2.0 + dur * k as f64 / 400.0;
                let (p, v, acc) = q.eval(t);
                let (pm, vm, _) = q.eval(t - h);
                let (pp, vp, _) = q.eval(t + h);
                let scale = 1.0 + v.norm() + acc.norm();
                prop_assert!(((pp - pm) / (2.0 * h) - v).norm() < 1e-4 * scale);
                prop_assert!(((vp - vm) / (2.0 * h) - acc).norm() < 1e-4 * scale);
                prop_assert!((q.at_blend(q.blend(t)) - p).norm() < 1e-9 * (1.0 + p.norm()));
                mh = mh.max(v.xy().norm());
                mz = mz.max(v.z.abs());
                ma = ma.max(acc.norm());
            }
            let (bh, bz, ba) = q.peaks();
            prop_assert!(mh <= bh * (1.0 + 1e-9) + 1e-12 && mz <= bz * (1.0 + 1e-9) + 1e-12 && ma <= ba * (1.0 + 1e-9) + 1e-12);
            // The chords stay within their bound of the path, and the box holds it.
            let (ss, err) = q.chords(0.05, 10_000);
            let bb = q.bounds();
            for w in ss.windows(2) {
                let (a, b) = (q.at_blend(w[0]), q.at_blend(w[1]));
                for j in 0..=16 {
                    let f = j as f64 / 16.0;
                    let p = q.at_blend(w[0] + (w[1] - w[0]) * f);
                    prop_assert!((p - (a + (b - a) * f)).norm() <= err * (1.0 + 1e-9) + 1e-12);
                    prop_assert!(bb.contains(&p));
                }
            }
            prop_assert!(err <= 0.05 + 1e-12);
        }
    }

    /// A turn of `angle` about `axis` through `c`, plus a translation `d`.
    fn turned(p0: Vec3, c: Vec3, axis: Vec3, angle: f64, d: Vec3, t0: f64, dur: f64) -> Quintic {
        let rot = nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
        Quintic {
            t0,
            duration_s: dur,
            p0,
            p1: c + rot * (p0 - c) + d,
            turn: Some(Turn {
                centre: c,
                axis,
                angle_rad: angle,
            }),
        }
    }

    #[test]
    fn a_quarter_turn_about_the_vertical_keeps_the_radius_and_the_height() {
        let q = turned(
            Vec3::new(10.0, 0.0, 5.0),
            Vec3::zeros(),
            Vec3::z(),
            std::f64::consts::FRAC_PI_2,
            Vec3::zeros(),
            0.0,
            8.0,
        );
        assert!((q.p1 - Vec3::new(0.0, 10.0, 5.0)).norm() < 1e-12);
        for k in 0..=20 {
            let (p, v, _) = q.eval(8.0 * k as f64 / 20.0);
            assert!((p.xy().norm() - 10.0).abs() < 1e-12 && (p.z - 5.0).abs() < 1e-12);
            assert!(v.z.abs() < 1e-12);
        }
        let (h, z, _) = q.peaks();
        // 15/8 · (π/2 · 10 m) / 8 s, and nothing vertical.
        assert!((h - PEAK_VEL * std::f64::consts::FRAC_PI_2 * 10.0 / 8.0).abs() < 1e-9);
        assert_eq!(z, 0.0);
        // A full turn ends where it starts but is not a hold.
        let full = turned(
            Vec3::new(10.0, 0.0, 5.0),
            Vec3::zeros(),
            Vec3::z(),
            std::f64::consts::TAU,
            Vec3::zeros(),
            0.0,
            8.0,
        );
        assert!(!full.is_hold());
        assert!((full.eval(4.0).0 - Vec3::new(-10.0, 0.0, 5.0)).norm() < 1e-9);
    }

    #[test]
    fn rest_to_rest() {
        let q = Quintic::straight(1.0, 2.0, Vec3::zeros(), Vec3::new(4.0, 0.0, 0.0));
        let (p, v, a) = q.eval(1.0);
        assert_eq!((p, v, a), (Vec3::zeros(), Vec3::zeros(), Vec3::zeros()));
        let (p, v, _) = q.eval(3.0);
        assert!((p.x - 4.0).abs() < 1e-12 && v.norm() < 1e-12);
        let (p, v, _) = q.eval(2.0);
        assert!((p.x - 2.0).abs() < 1e-12 && (v.x - PEAK_VEL * 2.0).abs() < 1e-12);
    }
}
