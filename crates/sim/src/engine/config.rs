//! A run's settings: model, controller, strategy, faults, outputs, and the envelope the
//! report measures against and gap-fill replans within.

use super::*;

/// Which controller every drone runs.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum ControllerKind {
    /// PID on position (the seed's gains, fixed).
    Pid(PidGains),
    /// Feed-forward tracking of the plan.
    Track(TrackGains),
    /// The seed's MPC, re-solved at its own period.
    Mpc(MpcParams),
}

/// How the fleet decides where each drone should be.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Strategy {
    /// Every drone flies its planned trajectory.
    Plan,
    /// Drone 0 flies its planned route; the others keep the seed's `line` or `triangle`
    /// offsets behind it, from the leader's state as the network delivers it (range, loss,
    /// latency; dead-reckoned between messages). A lost leader is replaced by promotion.
    LeaderFollower {
        /// `line` or `triangle`.
        pattern: String,
        /// Distance between neighbouring slots (m).
        spacing_m: f64,
    },
    /// A virtual structure: the plan's formations become a rigid frame about their centroid
    /// that spins at `yaw_rate_rad_s` about the vertical. A rotation moves every drone by the
    /// same isometry, so every pairwise distance — and with it the plan's separation
    /// certificate — is unchanged; the geofence is not re-checked.
    VirtualStructure {
        /// Spin of the formation frame (rad/s, counter-clockwise seen from above).
        yaw_rate_rad_s: f64,
    },
    /// The seed's behaviour-based formation: each drone steers by cohesion, separation and
    /// alignment over the neighbours the mesh reports (their states as of the last 0.1 s
    /// exchange) plus formation keeping towards its planned slot; no trajectory tracking.
    Behaviour(aeroswarm_control::formation::behaviour::Weights),
}

/// A run's settings.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// Step (s).
    pub dt_s: f64,
    /// Vehicle model.
    pub dynamics: DynamicsKind,
    /// Controller.
    pub controller: ControllerKind,
    /// The safety filter, when on.
    pub safety: Option<SafetyParams>,
    /// Faults and environment.
    pub faults: Faults,
    /// Seed of every random draw.
    pub seed: u64,
    /// Gap-fill on failures (the rest of the show replanned within `envelope` and certified
    /// against it), when wanted.
    pub gapfill: bool,
    /// Steps between metric rows.
    pub metrics_every: u64,
    /// Steps between state snapshots.
    pub states_every: u64,
    /// Simulated time (s); the plan's end plus 2 s when `None`.
    pub duration_s: Option<f64>,
    /// The show's safety envelope: the separation the report measures against, and what a
    /// gap-fill replans within and certifies against (the geofence and ceiling included).
    pub envelope: Envelope,
    /// Formation strategy.
    pub strategy: Strategy,
    /// With [`Strategy::Plan`], the filter keeps this fraction of its distance. A certified
    /// plan keeps the separation itself, and the filter is the last line against wind, noise
    /// and failures: at the full distance its braking barrier acts on pairs the plan brings
    /// close on purpose, pushes them off their certified paths and starts conflicts in dense
    /// formations (docs/simulation.md has the 500-drone example's figures). Set 1.0 for plans
    /// that are not certified.
    pub filter_fraction_on_plan: f64,
}

impl SimConfig {
    /// Defaults: 100 Hz, quadrotor, tracking, the safety filter keeping the envelope's
    /// separation, metrics at 10 Hz, states at 10 Hz.
    pub fn new(envelope: Envelope) -> Self {
        SimConfig {
            dt_s: 0.01,
            dynamics: DynamicsKind::quadrotor(),
            controller: ControllerKind::Track(TrackGains::default()),
            safety: Some(SafetyParams {
                separation: envelope.separation,
                ..SafetyParams::default()
            }),
            filter_fraction_on_plan: 0.9,
            faults: Faults::default(),
            seed: 0,
            gapfill: false,
            metrics_every: 10,
            states_every: 10,
            duration_s: None,
            envelope,
            strategy: Strategy::Plan,
        }
    }
}

/// Why a run could not start.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A setting is out of range.
    #[error("{0}")]
    Config(String),
    /// The MPC could not be built.
    #[error(transparent)]
    Mpc(#[from] aeroswarm_control::mpc::MpcError),
}
