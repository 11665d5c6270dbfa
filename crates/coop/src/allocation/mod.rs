//! Task allocation: which robot does which tasks, in which order.
//!
//! - [`greedy`]: the second seed's market auction done right — fixed costs (no random draw per
//!   call), robots that travel from task to task (the next bid starts where the last task
//!   ends), and cached best bids so a round costs one scan per affected robot;
//! - [`optimal`]: the exact optimum when every robot takes at most one task (the planner's
//!   rectangular assignment solver);
//! - [`cbba`]: the consensus-based bundle algorithm (Choi, Brunet and How, 2009), decentralised
//!   over a communication graph with message loss, bundles of several tasks, task arrival and
//!   robot failure.
//!
//! Positions are in the plane (m, ENU x/y); travel is straight-line unless a [`Travel`] says
//! otherwise ([`paths::GridPaths`]: shortest paths round the walls of an occupancy grid).

pub mod cbba;
pub mod greedy;
pub mod optimal;
pub mod paths;

use nalgebra::Vector2;

/// A point in the plane (m).
pub type P2 = Vector2<f64>;

/// A task: where, and what doing it is worth.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Task {
    /// Where (m).
    pub position: [f64; 2],
    /// What it is worth (same unit as travel cost for [`Score::NetReward`]).
    pub reward: f64,
}

impl Task {
    /// The position as a vector.
    pub fn at(&self) -> P2 {
        P2::new(self.position[0], self.position[1])
    }
}

/// How far it is between two points for a robot (m).
pub trait Travel: Sync {
    /// Travel distance from `a` to `b` (m).
    fn distance(&self, a: P2, b: P2) -> f64;
}

/// Straight lines.
#[derive(Debug, Clone, Copy, Default)]
pub struct Euclidean;

impl Travel for Euclidean {
    fn distance(&self, a: P2, b: P2) -> f64 {
        (a - b).norm()
    }
}

/// What a robot's route is worth.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Score {
    /// The seed's: each task's reward minus the distance travelled to reach it.
    NetReward,
    /// Each task's reward discounted by `lambda` per second of arrival time at `speed_mps`:
    /// marginal gains only shrink as a route grows (diminishing marginal gain), which CBBA's
    /// convergence and 50 % guarantees need.
    TimeDiscounted {
        /// Discount per second (0 < λ ≤ 1).
        lambda: f64,
        /// Travel speed (m/s).
        speed_mps: f64,
    },
}

impl Score {
    /// The worth of visiting `route` (task indices in order) from `start`.
    pub fn route(&self, start: P2, route: &[usize], tasks: &[Task], travel: &dyn Travel) -> f64 {
        let mut at = start;
        let mut dist = 0.0;
        let mut total = 0.0;
        for &j in route {
            let leg = travel.distance(at, tasks[j].at());
            dist += leg;
            at = tasks[j].at();
            total += match *self {
                Score::NetReward => tasks[j].reward - leg,
                Score::TimeDiscounted { lambda, speed_mps } => {
                    tasks[j].reward * lambda.powf(dist / speed_mps)
                }
            };
        }
        total
    }
}

/// Who does what: each robot's route (task indices in visiting order).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct Allocation {
    /// `routes[r]`: robot `r`'s tasks in order.
    pub routes: Vec<Vec<usize>>,
}

impl Allocation {
    /// The total score of every route.
    pub fn total(&self, score: &Score, starts: &[P2], tasks: &[Task], travel: &dyn Travel) -> f64 {
        self.routes
            .iter()
            .zip(starts)
            .map(|(r, &s)| score.route(s, r, tasks, travel))
            .sum()
    }

    /// Whether no task is given to two robots (or twice to one).
    pub fn conflict_free(&self, tasks: usize) -> bool {
        let mut seen = vec![false; tasks];
        for &j in self.routes.iter().flatten() {
            if j >= tasks || seen[j] {
                return false;
            }
            seen[j] = true;
        }
        true
    }

    /// Tasks that nobody does.
    pub fn unassigned(&self, tasks: usize) -> Vec<usize> {
        let mut seen = vec![false; tasks];
        for &j in self.routes.iter().flatten() {
            if j < tasks {
                seen[j] = true;
            }
        }
        (0..tasks).filter(|&j| !seen[j]).collect()
    }
}
