//! Placing a show on the Earth: the show's local frame (x, y, z in metres, y towards the
//! show's front) sits at a geographic origin (latitude, longitude, altitude) turned by a
//! heading. Exact on the WGS-84 ellipsoid through Earth-centred coordinates (ECEF), so a
//! kilometre-wide show bends with the Earth's surface instead of drifting off a flat map.
//!
//! Conventions: `heading_deg` is the compass direction of the show's +y axis (0 = north, 90 =
//! east); the show's +x axis is then 90° clockwise from it. Altitudes are ellipsoidal heights:
//! the origin's altitude plus the local height (give the origin's ellipsoidal height; for an
//! altitude above mean sea level add the geoid separation first).

use aeroswarm_types::Vec3;

/// WGS-84 semi-major axis (m).
pub const A: f64 = 6_378_137.0;
/// WGS-84 flattening.
pub const F: f64 = 1.0 / 298.257_223_563;

fn e2() -> f64 {
    F * (2.0 - F)
}

/// A geographic point.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Geodetic {
    /// Latitude (degrees, north positive).
    pub lat_deg: f64,
    /// Longitude (degrees, east positive).
    pub lon_deg: f64,
    /// Ellipsoidal height (m).
    pub alt_m: f64,
}

/// Where the show's origin is and which way it faces.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Origin {
    /// The show's (0, 0, 0).
    pub at: Geodetic,
    /// Compass direction of the show's +y axis (degrees clockwise from north).
    pub heading_deg: f64,
}

/// Geodetic → ECEF (m).
pub fn to_ecef(g: &Geodetic) -> Vec3 {
    let (lat, lon) = (g.lat_deg.to_radians(), g.lon_deg.to_radians());
    let n = A / (1.0 - e2() * lat.sin().powi(2)).sqrt();
    Vec3::new(
        (n + g.alt_m) * lat.cos() * lon.cos(),
        (n + g.alt_m) * lat.cos() * lon.sin(),
        (n * (1.0 - e2()) + g.alt_m) * lat.sin(),
    )
}

/// ECEF → geodetic, iterated to well below a millimetre.
pub fn from_ecef(p: Vec3) -> Geodetic {
    let lon = p.y.atan2(p.x);
    let r = (p.x * p.x + p.y * p.y).sqrt();
    let mut lat = p.z.atan2(r * (1.0 - e2()));
    let mut h = 0.0;
    for _ in 0..10 {
        let n = A / (1.0 - e2() * lat.sin().powi(2)).sqrt();
        h = r / lat.cos() - n;
        lat = p.z.atan2(r * (1.0 - e2() * n / (n + h)));
    }
    Geodetic {
        lat_deg: lat.to_degrees(),
        lon_deg: lon.to_degrees(),
        alt_m: h,
    }
}

/// East, north and up unit vectors at a point, in ECEF.
fn enu_axes(g: &Geodetic) -> [Vec3; 3] {
    let (lat, lon) = (g.lat_deg.to_radians(), g.lon_deg.to_radians());
    [
        Vec3::new(-lon.sin(), lon.cos(), 0.0),
        Vec3::new(-lat.sin() * lon.cos(), -lat.sin() * lon.sin(), lat.cos()),
        Vec3::new(lat.cos() * lon.cos(), lat.cos() * lon.sin(), lat.sin()),
    ]
}

/// A show-frame vector as ENU, the show's +y axis facing compass heading `heading_deg`.
pub fn show_to_enu(heading_deg: f64, p: Vec3) -> Vec3 {
    let (s, c) = heading_deg.to_radians().sin_cos();
    // +y faces the heading: (x, y) = (0, 1) → (sin ψ, cos ψ) east/north.
    Vec3::new(p.x * c + p.y * s, -p.x * s + p.y * c, p.z)
}

/// An ENU vector in the show frame (the inverse of [`show_to_enu`]).
pub fn enu_to_show(heading_deg: f64, e: Vec3) -> Vec3 {
    let (s, c) = heading_deg.to_radians().sin_cos();
    Vec3::new(e.x * c - e.y * s, e.x * s + e.y * c, e.z)
}

impl Origin {
    /// A show point (m, local frame) as ENU metres at the origin.
    pub fn local_to_enu(&self, p: Vec3) -> Vec3 {
        show_to_enu(self.heading_deg, p)
    }

    /// ENU metres at the origin as a show point.
    pub fn enu_to_local(&self, e: Vec3) -> Vec3 {
        enu_to_show(self.heading_deg, e)
    }

    /// A show point (m) on the Earth.
    pub fn to_geodetic(&self, p: Vec3) -> Geodetic {
        let e = self.local_to_enu(p);
        let [ea, na, ua] = enu_axes(&self.at);
        from_ecef(to_ecef(&self.at) + ea * e.x + na * e.y + ua * e.z)
    }

    /// A point on the Earth in the show's frame (m).
    pub fn to_local(&self, g: &Geodetic) -> Vec3 {
        let d = to_ecef(g) - to_ecef(&self.at);
        let [ea, na, ua] = enu_axes(&self.at);
        self.enu_to_local(Vec3::new(ea.dot(&d), na.dot(&d), ua.dot(&d)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn show_points_round_trip_within_a_millimetre(
            lat in -80.0..80.0f64, lon in -179.0..179.0f64, alt in -100.0..3000.0f64,
            heading in 0.0..360.0f64,
            x in -2000.0..2000.0f64, y in -2000.0..2000.0f64, z in 0.0..500.0f64,
        ) {
            let o = Origin { at: Geodetic { lat_deg: lat, lon_deg: lon, alt_m: alt }, heading_deg: heading };
            let p = Vec3::new(x, y, z);
            let back = o.to_local(&o.to_geodetic(p));
            prop_assert!((back - p).norm() < 1e-3, "{p:?} -> {back:?}");
        }
    }

    #[test]
    fn known_points() {
        // The equator at the prime meridian is (a, 0, 0) in ECEF.
        let e = to_ecef(&Geodetic {
            lat_deg: 0.0,
            lon_deg: 0.0,
            alt_m: 0.0,
        });
        assert!((e - Vec3::new(A, 0.0, 0.0)).norm() < 1e-6);
        // The pole is b = a (1 − f) from the centre.
        let p = to_ecef(&Geodetic {
            lat_deg: 90.0,
            lon_deg: 0.0,
            alt_m: 0.0,
        });
        assert!((p.z - A * (1.0 - F)).abs() < 1e-6);
        // 100 m up the show's y axis facing east (heading 90) is 100 m east: the longitude
        // grows by 100 m / (N cos φ) and the latitude stays (to the mm of curvature).
        let o = Origin {
            at: Geodetic {
                lat_deg: 45.0,
                lon_deg: 10.0,
                alt_m: 100.0,
            },
            heading_deg: 90.0,
        };
        let g = o.to_geodetic(Vec3::new(0.0, 100.0, 0.0));
        let lat = 45f64.to_radians();
        let n = A / (1.0 - e2() * lat.sin().powi(2)).sqrt();
        let dlon = (100.0 / ((n + 100.0) * lat.cos())).to_degrees();
        assert!((g.lon_deg - 10.0 - dlon).abs() < 1e-8, "{g:?}");
        assert!((g.lat_deg - 45.0).abs() < 1e-6);
        // ... and it sits 0.8 mm above the origin's height (the Earth curves away).
        assert!(g.alt_m > 100.0 && g.alt_m < 100.002, "{g:?}");
    }
}
