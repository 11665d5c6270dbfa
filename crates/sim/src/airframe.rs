//! The default airframe: a ~1.5 kg show quadrotor (the class of drone flown in light shows:
//! 250–350 mm frame, thrust-to-weight about 2.2, LED payload).

use aeroswarm_control::cascade::{GRAVITY, ThrustLimits};

/// Physical parameters of one quadrotor (SI).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Airframe {
    /// Mass (kg).
    pub mass_kg: f64,
    /// Largest collective thrust (N).
    pub max_thrust_n: f64,
    /// Largest tilt from level (rad).
    pub max_tilt_rad: f64,
    /// Time constant of the attitude loop (s): roll and pitch follow their set-points as a
    /// first-order lag (the closed inner loop of a flight controller).
    pub attitude_tau_s: f64,
    /// Time constant of the motors' thrust response (s).
    pub thrust_tau_s: f64,
    /// Linear drag coefficient (kg/s): force `−k (v − wind)`.
    pub drag_kg_per_s: f64,
    /// Total rotor disk area (m²), for the induced power `T^1.5 / √(2 ρ A)`.
    pub disk_area_m2: f64,
    /// Air density (kg/m³).
    pub air_density: f64,
}

impl Default for Airframe {
    fn default() -> Self {
        Airframe {
            mass_kg: 1.5,
            max_thrust_n: 2.2 * 1.5 * GRAVITY,
            max_tilt_rad: 35f64.to_radians(),
            attitude_tau_s: 0.08,
            thrust_tau_s: 0.03,
            drag_kg_per_s: 0.25,
            // Four 9-inch propellers.
            disk_area_m2: 4.0 * std::f64::consts::PI * 0.114 * 0.114,
            air_density: 1.225,
        }
    }
}

impl Airframe {
    /// The limits the thrust and attitude cascade needs.
    pub fn limits(&self) -> ThrustLimits {
        ThrustLimits {
            mass_kg: self.mass_kg,
            max_thrust_n: self.max_thrust_n,
            max_tilt_rad: self.max_tilt_rad,
        }
    }

    /// Induced (ideal rotor) power at thrust `t` (W), from momentum theory.
    pub fn induced_power_w(&self, thrust_n: f64) -> f64 {
        let t = thrust_n.max(0.0);
        t * t.sqrt() / (2.0 * self.air_density * self.disk_area_m2).sqrt()
    }
}
