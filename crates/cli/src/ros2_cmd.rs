//! `aeroswarm ros2 control`: the swarm controller node on ROS 2 (DDS; `ROS_DOMAIN_ID` selects
//! the domain).

use aeroswarm_ros2::control::{ControlConfig, run};
use anyhow::Result;

use crate::cmd::invalid;

/// The ROS 2 nodes.
#[derive(Debug, Clone, clap::Subcommand)]
pub enum Ros2Cmd {
    /// The swarm controller: formation commands in, certified transitions and cmd_vel out.
    Control {
        /// Drones (/drone_0 ... /drone_{N-1}).
        #[arg(long, default_value_t = 4)]
        drones: usize,
        /// cmd_vel rate (Hz).
        #[arg(long, default_value_t = 10.0)]
        rate: f64,
        /// Separation to certify transitions against (m).
        #[arg(long, default_value_t = 1.5)]
        separation: f64,
        /// Stop after this many seconds (default: run until killed).
        #[arg(long)]
        run_for: Option<f64>,
    },
}

/// Runs a node.
pub fn ros2(c: &Ros2Cmd) -> Result<()> {
    let domain_id = match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if !v.is_empty() => v
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= 232)
            .ok_or_else(|| invalid(format!("error: ROS_DOMAIN_ID must be 0–232, got `{v}`")))?,
        _ => 0,
    };
    match c {
        Ros2Cmd::Control {
            drones,
            rate,
            separation,
            run_for,
        } => {
            if *drones == 0
                || !(rate.is_finite() && *rate > 0.0 && *rate <= 100.0)
                || separation.is_nan()
                || *separation <= 0.0
            {
                return Err(invalid(
                    "error: --drones must be positive, --rate within (0, 100] Hz, --separation positive",
                ));
            }
            let cfg = ControlConfig {
                drones: *drones,
                rate_hz: *rate,
                domain_id,
                separation_m: *separation,
                run_for_s: *run_for,
                ..ControlConfig::default()
            };
            run(&cfg, &mut |line| println!("{line}")).map_err(|e| invalid(format!("error: {e}")))
        }
    }
}
