//! The seed's market-based auction: every round, every robot bids `reward − cost` for every
//! open task from where it stands; the highest bid wins, and the winner stands at that task
//! for the next round. Rounds end when no bid is positive (or after `max_rounds`, the seed's
//! cap of 100).
//!
//! Fixed costs (the seed adds a fresh random draw to every cost, so the same instance gives a
//! different answer every call) and the same result as the seed's loop, but each robot keeps
//! its best bid and only robots whose best task was just taken, or who just moved, rescan: a
//! round is `O(robots + rescans × tasks)` instead of `O(robots × tasks)`.

use super::{Allocation, P2, Task, Travel};

/// The outcome of an auction.
#[derive(Debug, Clone, PartialEq)]
pub struct AuctionResult {
    /// Routes in winning order.
    pub allocation: Allocation,
    /// Sum of winning bids (reward minus travel cost).
    pub net_reward: f64,
    /// Rounds run (one task awarded per round).
    pub rounds: usize,
}

/// Runs the auction for robots starting at `starts`.
pub fn auction(
    starts: &[P2],
    tasks: &[Task],
    travel: &dyn Travel,
    max_rounds: Option<usize>,
) -> AuctionResult {
    let mut at = starts.to_vec();
    let mut open = vec![true; tasks.len()];
    let mut routes = vec![Vec::new(); starts.len()];
    // best[r] = (bid, task) over the open tasks from where r stands; ties to the lower task.
    let scan = |from: P2, open: &[bool]| -> Option<(f64, usize)> {
        let mut best: Option<(f64, usize)> = None;
        for (j, t) in tasks.iter().enumerate() {
            if open[j] {
                let bid = t.reward - travel.distance(from, t.at());
                if best.is_none_or(|(b, _)| bid > b) {
                    best = Some((bid, j));
                }
            }
        }
        best
    };
    let mut best: Vec<Option<(f64, usize)>> = at.iter().map(|&p| scan(p, &open)).collect();
    let mut net = 0.0;
    let mut rounds = 0;
    while max_rounds.is_none_or(|m| rounds < m) {
        // The highest bid; ties to the lower robot, as the seed's scan order gives.
        let mut win: Option<(f64, usize, usize)> = None;
        for (r, b) in best.iter().enumerate() {
            if let Some((bid, j)) = *b
                && win.is_none_or(|(wb, _, _)| bid > wb)
            {
                win = Some((bid, r, j));
            }
        }
        let Some((bid, r, j)) = win else { break };
        if bid <= 0.0 {
            break;
        }
        rounds += 1;
        net += bid;
        open[j] = false;
        routes[r].push(j);
        at[r] = tasks[j].at();
        for (k, b) in best.iter_mut().enumerate() {
            if k == r || b.is_some_and(|(_, t)| t == j) {
                *b = scan(at[k], &open);
            }
        }
    }
    AuctionResult {
        allocation: Allocation { routes },
        net_reward: net,
        rounds,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::allocation::{Euclidean, Score};

    /// The seed's loop, literally (every bid every round), with fixed costs.
    fn seed_loop(starts: &[P2], tasks: &[Task], max_rounds: usize) -> (Vec<Vec<usize>>, f64) {
        let mut at = starts.to_vec();
        let mut open: Vec<usize> = (0..tasks.len()).collect();
        let mut routes = vec![Vec::new(); starts.len()];
        let mut net = 0.0;
        let mut it = 0;
        while !open.is_empty() && it < max_rounds {
            it += 1;
            let mut best: Option<(f64, usize, usize)> = None;
            for (r, &p) in at.iter().enumerate() {
                for &j in &open {
                    let bid = tasks[j].reward - (p - tasks[j].at()).norm();
                    if best.is_none_or(|(b, _, _)| bid > b) {
                        best = Some((bid, r, j));
                    }
                }
            }
            let Some((bid, r, j)) = best else { break };
            if bid <= 0.0 {
                break;
            }
            net += bid;
            routes[r].push(j);
            open.retain(|&x| x != j);
            at[r] = tasks[j].at();
        }
        (routes, net)
    }

    #[test]
    fn same_answer_as_the_seed_loop() {
        let mut s = 12345u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for (robots, ntasks, cap) in [(3, 10, 100), (10, 60, 100), (5, 200, 30)] {
            let starts: Vec<P2> = (0..robots)
                .map(|_| P2::new(rnd() * 100.0, rnd() * 100.0))
                .collect();
            let tasks: Vec<Task> = (0..ntasks)
                .map(|_| Task {
                    position: [rnd() * 100.0, rnd() * 100.0],
                    reward: 20.0 + rnd() * 60.0,
                })
                .collect();
            let a = auction(&starts, &tasks, &Euclidean, Some(cap));
            let (routes, net) = seed_loop(&starts, &tasks, cap);
            assert_eq!(a.allocation.routes, routes);
            assert!((a.net_reward - net).abs() < 1e-9);
            assert!(a.allocation.conflict_free(ntasks));
            let total = a
                .allocation
                .total(&Score::NetReward, &starts, &tasks, &Euclidean);
            assert!((total - net).abs() < 1e-9, "routes are scored as bid");
        }
    }
}
