//! Faults and environment of a run: drone failures, GPS noise, wind and gusts, dropped links,
//! and the network's range, loss and latency. Read from a TOML file by the CLI:
//!
//! ```toml
//! gps_sigma_m = 0.3                        # GPS noise per axis (m, 1σ)
//! gps_rate_hz = 10.0                       # fix rate: each fix's error holds until the next
//! [wind]
//! mean = [3.0, 0.0, 0.0]                   # steady wind (m/s, ENU)
//! gust_sigma = 1.5                         # gusts: Ornstein–Uhlenbeck, shared by the fleet
//! gust_tau_s = 2.0
//! turbulence_sigma = 0.3                   # per-drone turbulence (m/s), drawn …
//! turbulence_rate_hz = 10.0                # … at this rate and held in between
//! [comm]
//! range_m = 25.0
//! loss = 0.05                              # probability a message is lost
//! latency_s = 0.05
//! [[failures]]
//! drone = 3
//! at_s = 30.0
//! mode = "fall"                            # or "land"
//! [[link_drops]]
//! drone = 5
//! from_s = 10.0
//! to_s = 20.0
//! obstacle_margin_m = 1.0                  # kept from obstacle surfaces by the safety filter
//! [[obstacles]]
//! kind = "sphere"
//! centre = [0.0, 0.0, 20.0]
//! radius = 3.0
//! [[obstacles]]
//! kind = "box"
//! min = [10.0, -5.0, 0.0]
//! max = [14.0, 5.0, 30.0]
//! ```
//!
//! Obstacles act twice: the seed's potential field (5 m/s² at the surface, fading to zero 3 m
//! out) is added to every command, and the safety filter keeps `obstacle_margin_m` from them.

use aeroswarm_types::Vec3;

/// How a drone fails.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureMode {
    /// Motors stop: it falls.
    Fall,
    /// It leaves the show and descends vertically at 1 m/s.
    Land,
}

/// One drone failure.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Failure {
    /// Which drone.
    pub drone: usize,
    /// When (s).
    pub at_s: f64,
    /// How.
    pub mode: FailureMode,
}

/// A drone's radio link down for a while.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkDrop {
    /// Which drone.
    pub drone: usize,
    /// From (s).
    pub from_s: f64,
    /// To (s).
    pub to_s: f64,
}

/// Steady wind with gusts.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wind {
    /// Mean wind (m/s, ENU).
    #[serde(default)]
    pub mean: [f64; 3],
    /// Gust strength (m/s, 1σ of the stationary Ornstein–Uhlenbeck process).
    #[serde(default)]
    pub gust_sigma: f64,
    /// Gust correlation time (s).
    #[serde(default = "one")]
    pub gust_tau_s: f64,
    /// Per-drone turbulence (m/s, 1σ): drawn independently at `turbulence_rate_hz` and held
    /// in between (white at that rate, whatever the simulation step).
    #[serde(default)]
    pub turbulence_sigma: f64,
    /// How often each drone's turbulence is drawn (Hz).
    #[serde(default = "ten")]
    pub turbulence_rate_hz: f64,
}

/// The default rate of the per-drone noises, GPS and turbulence (Hz): a GNSS receiver's
/// usual fix rate.
fn ten() -> f64 {
    10.0
}

fn one() -> f64 {
    1.0
}

impl Default for Wind {
    fn default() -> Self {
        Wind {
            mean: [0.0; 3],
            gust_sigma: 0.0,
            gust_tau_s: 1.0,
            turbulence_sigma: 0.0,
            turbulence_rate_hz: 10.0,
        }
    }
}

/// The network.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Comm {
    /// Radio range (m); the seed's 20.
    #[serde(default = "twenty")]
    pub range_m: f64,
    /// Probability that one message is lost.
    #[serde(default)]
    pub loss: f64,
    /// Delivery delay (s).
    #[serde(default)]
    pub latency_s: f64,
}

fn twenty() -> f64 {
    20.0
}

impl Default for Comm {
    fn default() -> Self {
        Comm {
            range_m: 20.0,
            loss: 0.0,
            latency_s: 0.0,
        }
    }
}

/// Everything that can go wrong, and the environment.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Faults {
    /// GPS noise per axis (m, 1σ) of each fix; the measured position between fixes is the
    /// true one plus the last fix's error (what a GNSS-aided estimator's error looks like).
    #[serde(default)]
    pub gps_sigma_m: f64,
    /// GNSS fix rate (Hz); at the simulation's own rate or above, a fresh error every step.
    #[serde(default = "ten")]
    pub gps_rate_hz: f64,
    /// Wind.
    #[serde(default)]
    pub wind: Wind,
    /// Network.
    #[serde(default)]
    pub comm: Comm,
    /// Failures.
    #[serde(default)]
    pub failures: Vec<Failure>,
    /// Dropped links.
    #[serde(default)]
    pub link_drops: Vec<LinkDrop>,
    /// Static obstacles (`kind = "sphere"` with `centre`, `radius`; `kind = "box"` with
    /// `min`, `max`).
    #[serde(default)]
    pub obstacles: Vec<aeroswarm_control::obstacles::Obstacle>,
    /// Clearance the safety filter keeps from obstacle surfaces (m).
    #[serde(default = "one")]
    pub obstacle_margin_m: f64,
}

impl Default for Faults {
    fn default() -> Self {
        Faults {
            gps_sigma_m: 0.0,
            gps_rate_hz: 10.0,
            wind: Wind::default(),
            comm: Comm::default(),
            failures: Vec::new(),
            link_drops: Vec::new(),
            obstacles: Vec::new(),
            obstacle_margin_m: 1.0,
        }
    }
}

impl Faults {
    /// Checks values; the message names the field.
    pub fn check(&self, drones: usize) -> Result<(), String> {
        let finite_nonneg = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(format!("`{name}` must be a finite number ≥ 0, got {v}"))
            }
        };
        finite_nonneg("gps_sigma_m", self.gps_sigma_m)?;
        finite_nonneg("wind.gust_sigma", self.wind.gust_sigma)?;
        finite_nonneg("wind.turbulence_sigma", self.wind.turbulence_sigma)?;
        for (name, rate) in [
            ("gps_rate_hz", self.gps_rate_hz),
            ("wind.turbulence_rate_hz", self.wind.turbulence_rate_hz),
        ] {
            if !(rate.is_finite() && rate > 0.0) {
                return Err(format!("`{name}` must be > 0 (Hz), got {rate}"));
            }
        }
        if !(self.wind.gust_tau_s.is_finite() && self.wind.gust_tau_s > 0.0) {
            return Err(format!(
                "`wind.gust_tau_s` must be > 0, got {}",
                self.wind.gust_tau_s
            ));
        }
        if !self.wind.mean.iter().all(|v| v.is_finite()) {
            return Err("`wind.mean` must be finite".into());
        }
        if !(self.comm.range_m.is_finite() && self.comm.range_m > 0.0) {
            return Err(format!(
                "`comm.range_m` must be > 0, got {}",
                self.comm.range_m
            ));
        }
        if !(0.0..=1.0).contains(&self.comm.loss) {
            return Err(format!(
                "`comm.loss` must be within [0, 1], got {}",
                self.comm.loss
            ));
        }
        finite_nonneg("comm.latency_s", self.comm.latency_s)?;
        for (i, f) in self.failures.iter().enumerate() {
            if f.drone >= drones {
                return Err(format!(
                    "`failures[{i}].drone` is {} but the fleet has {drones} drones",
                    f.drone
                ));
            }
            finite_nonneg(&format!("failures[{i}].at_s"), f.at_s)?;
        }
        for (i, o) in self.obstacles.iter().enumerate() {
            o.check().map_err(|e| format!("`obstacles[{i}]`: {e}"))?;
        }
        if !(self.obstacle_margin_m.is_finite() && self.obstacle_margin_m > 0.0) {
            return Err(format!(
                "`obstacle_margin_m` must be > 0, got {}",
                self.obstacle_margin_m
            ));
        }
        for (i, l) in self.link_drops.iter().enumerate() {
            if l.drone >= drones {
                return Err(format!(
                    "`link_drops[{i}].drone` is {} but the fleet has {drones} drones",
                    l.drone
                ));
            }
            if !(l.from_s.is_finite() && l.to_s.is_finite() && l.from_s <= l.to_s) {
                return Err(format!("`link_drops[{i}]` needs finite from_s ≤ to_s"));
            }
        }
        Ok(())
    }

    /// The steady wind as a vector.
    pub fn mean_wind(&self) -> Vec3 {
        Vec3::new(self.wind.mean[0], self.wind.mean[1], self.wind.mean[2])
    }

    /// Whether drone `d`'s link is down at `t`.
    pub fn link_down(&self, d: usize, t: f64) -> bool {
        self.link_drops
            .iter()
            .any(|l| l.drone == d && t >= l.from_s && t < l.to_s)
    }
}
