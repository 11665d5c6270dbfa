//! Axis-aligned boxes in the world frame.

use crate::Vec3;
use serde::{Deserialize, Serialize};

/// An axis-aligned box `[min, max]` in the ENU world frame, metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Aabb {
    /// The corner with the smallest coordinates (m).
    pub min: Vec3,
    /// The corner with the largest coordinates (m).
    pub max: Vec3,
}

impl Aabb {
    /// The smallest box holding every point, or `None` for no points.
    pub fn from_points<'a>(points: impl IntoIterator<Item = &'a Vec3>) -> Option<Self> {
        let mut it = points.into_iter();
        let first = *it.next()?;
        let mut b = Aabb {
            min: first,
            max: first,
        };
        for p in it {
            b.min = b.min.inf(p);
            b.max = b.max.sup(p);
        }
        Some(b)
    }

    /// True when `p` lies inside the box or on its boundary.
    pub fn contains(&self, p: &Vec3) -> bool {
        (0..3).all(|i| p[i] >= self.min[i] && p[i] <= self.max[i])
    }

    /// Edge lengths (m).
    pub fn size(&self) -> Vec3 {
        self.max - self.min
    }

    /// The centre of the box.
    pub fn centre(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// Length of the diagonal (m).
    pub fn diagonal(&self) -> f64 {
        self.size().norm()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_and_containment() {
        let pts = [Vec3::new(1.0, -2.0, 3.0), Vec3::new(-1.0, 4.0, 0.5)];
        let b = Aabb::from_points(&pts).unwrap();
        assert_eq!(b.min, Vec3::new(-1.0, -2.0, 0.5));
        assert_eq!(b.max, Vec3::new(1.0, 4.0, 3.0));
        assert!(b.contains(&Vec3::new(0.0, 0.0, 1.0)));
        assert!(!b.contains(&Vec3::new(0.0, 0.0, 3.1)));
        assert!(Aabb::from_points(&[]).is_none());
    }
}
