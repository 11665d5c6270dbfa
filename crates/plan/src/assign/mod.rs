//! Assignment of drones to formation slots, behind the [`Assigner`] trait.
//!
//! [`Exact`] minimises one of three [`Objective`]s exactly, without an `n × n` matrix (see
//! [`sparse`]); every answer carries a [`DualCertificate`] that proves it optimal over all
//! pairs. With more drones than slots the extra drones stay unassigned (`None`) and the caller
//! gives them parking or hover slots.

pub mod dense;
pub(crate) mod power;
pub mod sparse;

use aeroswarm_types::{Aabb, Vec3};
pub use sparse::{DualCertificate, PairCost};

/// What an assignment minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// Sum of squared distances (CAPT): with one common time scaling, straight paths of this
    /// assignment never cross when starts and goals are well separated.
    #[default]
    SumSquared,
    /// Sum of distances: total distance flown.
    SumDistance,
    /// The longest single flight, then the sum of squares among assignments that achieve it.
    Bottleneck,
}

/// A solved assignment.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Assignment {
    /// `slot_of_drone[d]`: the slot drone `d` flies to, `None` for a drone left over.
    pub slot_of_drone: Vec<Option<usize>>,
    /// The objective minimised.
    pub objective: Objective,
    /// Sum of squared flight distances (m²).
    pub sum_sq_m2: f64,
    /// Sum of flight distances (m).
    pub sum_m: f64,
    /// Longest flight (m).
    pub longest_m: f64,
    /// The proof of optimality for the objective's sum.
    pub certificate: DualCertificate,
    /// For the sum of squares: the dual potentials behind the certificate, per slot and per
    /// drone (m²), `|drone_j − slot_i|² − slot[i] − drone[j] ≥ −tolerance` for every pair.
    /// They let the separation certificate use CAPT's theorem on the transition (see
    /// [`crate::certify::LegProof`]).
    #[serde(skip)]
    pub duals: Option<Duals>,
}

/// Dual potentials of a sum-of-squares assignment (m²).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Duals {
    /// One per slot.
    pub slot: Vec<f64>,
    /// One per drone.
    pub drone: Vec<f64>,
}

/// Why an assignment could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AssignError {
    /// More slots than drones.
    #[error("{slots} slots for only {drones} drones")]
    TooFewDrones {
        /// Slots to fill.
        slots: usize,
        /// Drones available.
        drones: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("{what} {index} is not finite")]
    NotFinite {
        /// `drone` or `slot`.
        what: &'static str,
        /// Its index.
        index: usize,
    },
}

/// Chooses which drone flies to which slot.
pub trait Assigner: Send + Sync {
    /// Assigns every slot a distinct drone.
    fn assign(&self, drones: &[Vec3], slots: &[Vec3]) -> Result<Assignment, AssignError>;
}

/// The exact sparse solver for an [`Objective`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exact {
    /// What to minimise.
    pub objective: Objective,
    /// Initial candidate drones per slot (more are added where the certificate asks).
    pub candidates: usize,
}

impl Default for Exact {
    fn default() -> Self {
        Exact {
            objective: Objective::SumSquared,
            candidates: 48,
        }
    }
}

impl Exact {
    /// The exact solver for `objective`.
    pub fn new(objective: Objective) -> Self {
        Exact {
            objective,
            ..Default::default()
        }
    }
}

fn check(drones: &[Vec3], slots: &[Vec3]) -> Result<(), AssignError> {
    if slots.len() > drones.len() {
        return Err(AssignError::TooFewDrones {
            slots: slots.len(),
            drones: drones.len(),
        });
    }
    if let Some(i) = drones.iter().position(|p| !aeroswarm_types::is_finite(p)) {
        return Err(AssignError::NotFinite {
            what: "drone",
            index: i,
        });
    }
    if let Some(i) = slots.iter().position(|p| !aeroswarm_types::is_finite(p)) {
        return Err(AssignError::NotFinite {
            what: "slot",
            index: i,
        });
    }
    Ok(())
}

impl Assigner for Exact {
    fn assign(&self, drones: &[Vec3], slots: &[Vec3]) -> Result<Assignment, AssignError> {
        check(drones, slots)?;
        let mut duals = None;
        let solved = match self.objective {
            Objective::SumSquared => {
                let (s, (u, v)) = sparse::solve_with_duals(
                    slots,
                    drones,
                    PairCost::SquaredDistance,
                    self.candidates,
                );
                duals = Some(Duals { slot: u, drone: v });
                s
            }
            Objective::SumDistance => {
                sparse::solve(slots, drones, PairCost::Distance, self.candidates)
            }
            Objective::Bottleneck => {
                let limit = bottleneck(drones, slots, self.candidates);
                let all =
                    Aabb::from_points(drones.iter().chain(slots)).map_or(0.0, |b| b.diagonal());
                let penalty_m2 = 4.0 * (slots.len() as f64 + 1.0) * (all * all).max(1.0);
                sparse::solve(
                    slots,
                    drones,
                    PairCost::CappedSquared {
                        limit_m: limit,
                        penalty_m2,
                    },
                    self.candidates,
                )
            }
        };
        let mut slot_of_drone = vec![None; drones.len()];
        let (mut sum_sq, mut sum, mut longest) = (0.0, 0.0, 0.0f64);
        for (slot, &d) in solved.drone_of_slot.iter().enumerate() {
            slot_of_drone[d] = Some(slot);
            let dist = (drones[d] - slots[slot]).norm();
            sum_sq += dist * dist;
            sum += dist;
            longest = longest.max(dist);
        }
        Ok(Assignment {
            slot_of_drone,
            objective: self.objective,
            sum_sq_m2: sum_sq,
            sum_m: sum,
            longest_m: longest,
            certificate: solved.certificate,
            duals,
        })
    }
}

/// The smallest `L` such that every slot can get a distinct drone within `L` metres, to a
/// relative precision of 1e-9 (bisection over `L`, Hopcroft–Karp on the pairs within `L`).
pub fn bottleneck(drones: &[Vec3], slots: &[Vec3], k: usize) -> f64 {
    // Feasible upper bound: the sum-of-squares optimum's longest flight.
    let ss = sparse::solve(slots, drones, PairCost::SquaredDistance, k);
    let mut hi = ss
        .drone_of_slot
        .iter()
        .enumerate()
        .map(|(i, &d)| (drones[d] - slots[i]).norm())
        .fold(0.0, f64::max);
    // Lower bound: every slot needs its nearest drone (all weights 0: a plain k-d tree).
    let tree = power::PowerTree::new(drones);
    let mut best = Vec::with_capacity(1);
    let mut lo = slots
        .iter()
        .map(|s| {
            best.clear();
            tree.k_best(s, 1, &mut best);
            best.first().map_or(f64::INFINITY, |b| b.0.max(0.0).sqrt())
        })
        .fold(0.0, f64::max);
    if feasible(drones, slots, &tree, lo) {
        return lo;
    }
    while hi - lo > 1e-9 * hi.max(1e-12) {
        let mid = 0.5 * (lo + hi);
        if feasible(drones, slots, &tree, mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// Whether every slot can get a distinct drone within `limit` metres (Hopcroft–Karp).
fn feasible(drones: &[Vec3], slots: &[Vec3], tree: &power::PowerTree, limit: f64) -> bool {
    // Strictly below a hair more than `limit²`: a drone at exactly `limit` counts.
    let r2 = limit * limit * (1.0 + 1e-12) + f64::MIN_POSITIVE;
    let adj: Vec<Vec<u32>> = slots
        .iter()
        .map(|s| {
            let mut v = Vec::new();
            tree.all_below(s, r2, &mut v);
            v.sort_unstable();
            v
        })
        .collect();
    if adj.iter().any(Vec::is_empty) {
        return false;
    }
    hopcroft_karp(&adj, drones.len()) == slots.len()
}

/// Size of a maximum matching of rows (`adj`) to `n_cols` columns. Iterative, no recursion.
pub fn hopcroft_karp(adj: &[Vec<u32>], n_cols: usize) -> usize {
    const NIL: u32 = u32::MAX;
    let m = adj.len();
    let mut match_row = vec![NIL; m];
    let mut match_col = vec![NIL; n_cols];
    let mut dist = vec![u32::MAX; m];
    let mut size = 0;
    loop {
        // BFS from free rows over alternating paths.
        let mut queue: std::collections::VecDeque<u32> = std::collections::VecDeque::new();
        for i in 0..m {
            if match_row[i] == NIL {
                dist[i] = 0;
                queue.push_back(i as u32);
            } else {
                dist[i] = u32::MAX;
            }
        }
        let mut found = false;
        while let Some(i) = queue.pop_front() {
            for &j in &adj[i as usize] {
                let r = match_col[j as usize];
                if r == NIL {
                    found = true;
                } else if dist[r as usize] == u32::MAX {
                    dist[r as usize] = dist[i as usize] + 1;
                    queue.push_back(r);
                }
            }
        }
        if !found {
            return size;
        }
        // DFS along layers with an explicit stack.
        let mut next = vec![0usize; m];
        for root in 0..m {
            if match_row[root] != NIL {
                continue;
            }
            let mut stack: Vec<u32> = vec![root as u32];
            while let Some(&i) = stack.last() {
                let iu = i as usize;
                if next[iu] >= adj[iu].len() {
                    dist[iu] = u32::MAX; // dead end
                    stack.pop();
                    continue;
                }
                let j = adj[iu][next[iu]];
                next[iu] += 1;
                let r = match_col[j as usize];
                if r == NIL {
                    // Augment along the stack.
                    let mut col = j;
                    for &row in stack.iter().rev() {
                        let prev = match_row[row as usize];
                        match_row[row as usize] = col;
                        match_col[col as usize] = row;
                        col = prev;
                    }
                    size += 1;
                    break;
                } else if dist[r as usize] == dist[iu] + 1 {
                    stack.push(r);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests;
