//! What the planner did to a transition that was not safe as one synchronised straight leg.
//!
//! Files carry a repair as the sentence [`Repair`]'s `Display` writes (`plan.json`'s phases,
//! `certificate.json`'s `repairs`), so the files read as before; the type parses it back.

use std::fmt;

/// A repair applied to a phase.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(into = "String", try_from = "String")]
pub enum Repair {
    /// Expand–CAPT–contract: the start and the target were scaled apart by these factors, the
    /// middle leg assigned by CAPT, then contracted; `certified` whether the three legs are.
    ExpandCaptContract {
        /// Scale of the start layout (≥ 1).
        expand_start: f64,
        /// Scale of the target layout (≥ 1).
        expand_target: f64,
        /// Whether the repaired transition certifies.
        certified: bool,
    },
    /// A takeoff from the ground in staggered vertical groups.
    StaggeredTakeoff {
        /// How many groups climb one after the other.
        groups: usize,
    },
    /// A landing on the ground in staggered vertical groups.
    StaggeredLanding {
        /// How many groups descend one after the other.
        groups: usize,
    },
    /// A mixed fleet's transition flown one group of vehicle types at a time while the others
    /// hold (the types' paths crossed when flown together); taken only certified.
    ByType {
        /// How many legs (groups that move).
        legs: usize,
    },
    /// A detour around no-fly volumes ([`crate::detour`]): the fleet shifted rigidly by this
    /// vector (m, ENU), the transition flown there, and shifted back; taken only certified.
    Detour {
        /// The shift (m, ENU), to three decimals.
        shift_m: [f64; 3],
    },
}

impl Repair {
    /// False only for an expand–CAPT–contract that still does not certify.
    pub fn certified(&self) -> bool {
        match self {
            Repair::ExpandCaptContract { certified, .. } => *certified,
            Repair::StaggeredTakeoff { .. }
            | Repair::StaggeredLanding { .. }
            | Repair::ByType { .. }
            | Repair::Detour { .. } => true,
        }
    }
}

impl fmt::Display for Repair {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Repair::ExpandCaptContract {
                expand_start,
                expand_target,
                certified,
            } => write!(
                f,
                "expand-capt-contract: expand start ×{expand_start:.3}, target ×{expand_target:.3}; {}",
                if *certified {
                    "certified"
                } else {
                    "still not certified"
                }
            ),
            Repair::StaggeredTakeoff { groups } => {
                write!(f, "staggered vertical takeoff in {groups} groups")
            }
            Repair::StaggeredLanding { groups } => {
                write!(f, "staggered vertical landing in {groups} groups")
            }
            Repair::ByType { legs } => {
                write!(f, "one vehicle type at a time in {legs} legs")
            }
            Repair::Detour { shift_m: [x, y, z] } => write!(
                f,
                "detour around the no-fly volumes: shifted by ({x:.3}, {y:.3}, {z:.3}) m"
            ),
        }
    }
}

impl From<Repair> for String {
    fn from(r: Repair) -> String {
        r.to_string()
    }
}

impl TryFrom<String> for Repair {
    type Error = String;

    fn try_from(s: String) -> Result<Repair, String> {
        s.parse()
    }
}

impl std::str::FromStr for Repair {
    type Err = String;

    /// Parses what `Display` writes (the factors to its three decimals).
    fn from_str(s: &str) -> Result<Repair, String> {
        let bad = || format!("`{s}` is not a repair this planner writes");
        let groups = |rest: &str| -> Result<usize, String> {
            rest.strip_suffix(" groups")
                .and_then(|n| n.parse().ok())
                .ok_or_else(bad)
        };
        if let Some(rest) = s.strip_prefix("staggered vertical takeoff in ") {
            return Ok(Repair::StaggeredTakeoff {
                groups: groups(rest)?,
            });
        }
        if let Some(rest) = s.strip_prefix("staggered vertical landing in ") {
            return Ok(Repair::StaggeredLanding {
                groups: groups(rest)?,
            });
        }
        if let Some(rest) = s.strip_prefix("one vehicle type at a time in ") {
            return Ok(Repair::ByType {
                legs: rest
                    .strip_suffix(" legs")
                    .and_then(|n| n.parse().ok())
                    .ok_or_else(bad)?,
            });
        }
        if let Some(rest) = s.strip_prefix("detour around the no-fly volumes: shifted by (") {
            let v: Vec<f64> = rest
                .strip_suffix(") m")
                .ok_or_else(bad)?
                .split(", ")
                .map(|x| x.parse().map_err(|_| bad()))
                .collect::<Result<_, _>>()?;
            let [x, y, z] = v[..] else {
                return Err(bad());
            };
            return Ok(Repair::Detour { shift_m: [x, y, z] });
        }
        let rest = s
            .strip_prefix("expand-capt-contract: expand start ×")
            .ok_or_else(bad)?;
        let (start, rest) = rest.split_once(", target ×").ok_or_else(bad)?;
        let (target, verdict) = rest.split_once("; ").ok_or_else(bad)?;
        let certified = match verdict {
            "certified" => true,
            "still not certified" => false,
            _ => return Err(bad()),
        };
        Ok(Repair::ExpandCaptContract {
            expand_start: start.parse().map_err(|_| bad())?,
            expand_target: target.parse().map_err(|_| bad())?,
            certified,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn every_repair_reads_back_from_its_text(
            a in 1.0f64..10.0, b in 1.0f64..10.0, ok: bool, g in 1usize..1000, kind in 0u8..5,
            shift in prop::array::uniform3(-500.0f64..500.0),
        ) {
            let r3 = |v: f64| (v * 1000.0).round() / 1000.0 + 0.0;
            let r = match kind {
                0 => Repair::ExpandCaptContract {
                    expand_start: (a * 1000.0).round() / 1000.0,
                    expand_target: (b * 1000.0).round() / 1000.0,
                    certified: ok,
                },
                1 => Repair::StaggeredTakeoff { groups: g },
                2 => Repair::StaggeredLanding { groups: g },
                3 => Repair::ByType { legs: g },
                _ => Repair::Detour { shift_m: shift.map(r3) },
            };
            let text = r.to_string();
            prop_assert_eq!(text.parse::<Repair>(), Ok(r));
            let json = serde_json::to_string(&r).unwrap();
            prop_assert_eq!(json.clone(), serde_json::to_string(&text).unwrap());
            prop_assert_eq!(serde_json::from_str::<Repair>(&json).unwrap(), r);
        }
    }

    #[test]
    fn text_that_is_not_a_repair_is_refused() {
        for s in [
            "",
            "expand-capt-contract: expand start ×1.0, target ×2.0; maybe",
            "staggered vertical takeoff in many groups",
            "one vehicle type at a time in 2 groups",
            "detour around the no-fly volumes: shifted by (1, 2) m",
            "detour around the no-fly volumes: shifted by (1, 2, up) m",
            "teleport",
        ] {
            assert!(s.parse::<Repair>().is_err(), "{s}");
        }
        assert!(
            !Repair::ExpandCaptContract {
                expand_start: 1.0,
                expand_target: 1.0,
                certified: false
            }
            .certified()
        );
    }
}
