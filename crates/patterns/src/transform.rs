//! Applying a [`Transform`] to points, and checking its numbers.

use crate::error::{PatternError, finite, positive};
use crate::spec::{MirrorAxis, Transform};
use aeroswarm_types::Vec3;
use nalgebra::Rotation3;

/// A transform with its numbers checked and its angles in radians.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resolved {
    /// Offset (m).
    pub translate: Vec3,
    /// Roll, pitch, yaw (rad).
    pub rpy: [f64; 3],
    /// Uniform scale factor.
    pub scale: f64,
    /// Mirror plane.
    pub mirror: Option<MirrorAxis>,
}

fn angle(rad: Option<f64>, deg: Option<f64>, name: &str) -> Result<f64, PatternError> {
    match (rad, deg) {
        (Some(_), Some(_)) => Err(PatternError::param(
            format!("{name}_deg"),
            format!("give `{name}` (radians) or `{name}_deg` (degrees), not both"),
        )),
        (Some(r), None) => finite(name, r),
        (None, Some(d)) => Ok(finite(&format!("{name}_deg"), d)?.to_radians()),
        (None, None) => Ok(0.0),
    }
}

impl Transform {
    /// Checks the numbers and converts degrees.
    pub fn resolve(&self) -> Result<Resolved, PatternError> {
        let translate = match self.translate {
            Some(t) => {
                for (i, c) in t.iter().enumerate() {
                    finite(&format!("translate[{i}]"), *c)?;
                }
                Vec3::new(t[0], t[1], t[2])
            }
            None => Vec3::zeros(),
        };
        Ok(Resolved {
            translate,
            rpy: [
                angle(self.roll, self.roll_deg, "roll")?,
                angle(self.pitch, self.pitch_deg, "pitch")?,
                angle(self.yaw, self.yaw_deg, "yaw")?,
            ],
            scale: match self.scale {
                Some(s) => positive("scale", s)?,
                None => 1.0,
            },
            mirror: self.mirror,
        })
    }
}

impl Resolved {
    /// Scale, mirror, rotate, translate every point in place.
    pub fn apply(&self, points: &mut [Vec3]) {
        let rot = Rotation3::from_euler_angles(self.rpy[0], self.rpy[1], self.rpy[2]);
        for p in points.iter_mut() {
            let mut q = *p * self.scale;
            match self.mirror {
                Some(MirrorAxis::X) => q.x = -q.x,
                Some(MirrorAxis::Y) => q.y = -q.y,
                Some(MirrorAxis::Z) => q.z = -q.z,
                None => {}
            }
            *p = rot * q + self.translate;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_is_scale_mirror_rotate_translate() {
        let t = Transform {
            translate: Some([1.0, 0.0, 0.0]),
            yaw_deg: Some(90.0),
            scale: Some(2.0),
            mirror: Some(MirrorAxis::X),
            ..Default::default()
        };
        let mut p = [Vec3::new(1.0, 0.0, 0.0)];
        t.resolve().unwrap().apply(&mut p);
        // (1,0,0) → scale (2,0,0) → mirror (−2,0,0) → yaw 90° (0,−2,0) → +x (1,−2,0)
        assert!(
            (p[0] - Vec3::new(1.0, -2.0, 0.0)).norm() < 1e-12,
            "{:?}",
            p[0]
        );
    }

    #[test]
    fn both_angle_forms_is_an_error() {
        let t = Transform {
            yaw: Some(1.0),
            yaw_deg: Some(10.0),
            ..Default::default()
        };
        assert_eq!(t.resolve().unwrap_err().field, "yaw_deg");
        let bad = Transform {
            scale: Some(-1.0),
            ..Default::default()
        };
        assert_eq!(bad.resolve().unwrap_err().field, "scale");
    }
}
