//! Task allocation against its guarantees: conflict-free, optimal where it should be, CBBA
//! within `N · D` rounds and at least half the optimum, reallocation after a failure.

use aeroswarm_coop::allocation::cbba::{Cbba, CbbaAgent, CbbaConfig, diameter, disc_graph};
use aeroswarm_coop::allocation::optimal::one_each;
use aeroswarm_coop::allocation::{Allocation, Euclidean, P2, Score, Task};
use proptest::prelude::*;

const DMG: Score = Score::TimeDiscounted {
    lambda: 0.95,
    speed_mps: 2.0,
};

fn instance(coords: &[f64], robots: usize, tasks: usize) -> (Vec<P2>, Vec<Task>) {
    let c = |k: usize| coords[k % coords.len()];
    let starts = (0..robots)
        .map(|i| P2::new(c(2 * i) * 50.0, c(2 * i + 1) * 50.0))
        .collect();
    let tasks = (0..tasks)
        .map(|j| Task {
            position: [c(7 * j + 3) * 50.0, c(7 * j + 5) * 50.0],
            reward: 10.0 + 90.0 * c(3 * j + 11),
        })
        .collect();
    (starts, tasks)
}

/// Every allocation with at most `l` tasks per robot, each robot's tasks in their best order.
fn brute_optimum(starts: &[P2], tasks: &[Task], l: usize, score: &Score) -> f64 {
    fn best_order(start: P2, set: &mut Vec<usize>, k: usize, tasks: &[Task], score: &Score) -> f64 {
        if k == set.len() {
            return score.route(start, set, tasks, &Euclidean);
        }
        let mut best = f64::NEG_INFINITY;
        for i in k..set.len() {
            set.swap(k, i);
            best = best.max(best_order(start, set, k + 1, tasks, score));
            set.swap(k, i);
        }
        best
    }
    let (r, t) = (starts.len(), tasks.len());
    let mut best = 0.0f64;
    let combos = (r + 1).pow(t as u32);
    for code in 0..combos {
        let mut c = code;
        let mut sets = vec![Vec::new(); r];
        for j in 0..t {
            let who = c % (r + 1);
            c /= r + 1;
            if who < r {
                sets[who].push(j);
            }
        }
        if sets.iter().any(|s| s.len() > l) {
            continue;
        }
        let total: f64 = sets
            .iter_mut()
            .zip(starts)
            .map(|(s, &p)| best_order(p, s, 0, tasks, score))
            .sum();
        best = best.max(total);
    }
    best
}

fn line_graph(n: usize) -> Vec<Vec<usize>> {
    (0..n)
        .map(|i| {
            let mut v = Vec::new();
            if i > 0 {
                v.push(i - 1);
            }
            if i + 1 < n {
                v.push(i + 1);
            }
            v
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn cbba_is_conflict_free_within_n_d_rounds_and_at_least_half_optimal(
        coords in prop::collection::vec(0.0..1.0f64, 40),
        robots in 2usize..4,
        tasks in 2usize..6,
        bundle in 1usize..3,
        line in any::<bool>(),
    ) {
        let (starts, tasks_v) = instance(&coords, robots, tasks);
        let graph = if line { line_graph(robots) } else { disc_graph(&starts, 1e9) };
        let d = diameter(&graph).unwrap();
        let mut c = Cbba::new(&starts, &tasks_v, graph, DMG, &Euclidean, CbbaConfig {
            max_bundle: bundle, ..CbbaConfig::default()
        });
        let rep = c.run();
        prop_assert!(rep.converged);
        prop_assert!(rep.allocation.conflict_free(tasks));
        // Agreement on a conflict-free allocation within N·D rounds, N = min(tasks, robots ·
        // bundle) the assignments to make (Choi et al., Theorem 1); one more round confirms.
        let agreed = rep.agreed_round.unwrap();
        let n = tasks.min(robots * bundle);
        prop_assert!(agreed <= n * d, "agreed after {agreed} rounds, N·D = {}", n * d);
        prop_assert_eq!(rep.rounds, agreed + 1);
        let opt = brute_optimum(&starts, &tasks_v, bundle, &DMG);
        prop_assert!(rep.total >= 0.5 * opt - 1e-9, "CBBA {} vs optimum {opt}", rep.total);
        prop_assert!(rep.total <= opt + 1e-9);
        for r in &rep.allocation.routes { prop_assert!(r.len() <= bundle); }
    }

    #[test]
    fn one_each_optimum_matches_brute_force(
        coords in prop::collection::vec(0.0..1.0f64, 40),
        robots in 1usize..4,
        tasks in 1usize..6,
    ) {
        let (starts, tasks_v) = instance(&coords, robots, tasks);
        for score in [DMG, Score::NetReward] {
            let (alloc, total) = one_each(&starts, &tasks_v, &score, &Euclidean);
            prop_assert!(alloc.conflict_free(tasks));
            prop_assert!((alloc.total(&score, &starts, &tasks_v, &Euclidean) - total).abs() < 1e-9);
            let opt = brute_optimum(&starts, &tasks_v, 1, &score);
            prop_assert!((total - opt).abs() < 1e-9 * (1.0 + opt.abs()), "{total} vs {opt}");
        }
    }
}

fn grid_instance(robots: usize, tasks: usize) -> (Vec<P2>, Vec<Task>) {
    let starts = (0..robots)
        .map(|i| P2::new((i % 5) as f64 * 20.0, (i / 5) as f64 * 20.0))
        .collect();
    let tasks = (0..tasks)
        .map(|j| Task {
            position: [((j * 37) % 100) as f64, ((j * 61) % 90) as f64],
            reward: 20.0 + ((j * 13) % 50) as f64,
        })
        .collect();
    (starts, tasks)
}

#[test]
fn cbba_converges_through_message_loss_and_is_reproducible() {
    let (starts, tasks) = grid_instance(10, 30);
    let graph = disc_graph(&starts, 25.0);
    assert!(diameter(&graph).is_some(), "connected");
    let config = CbbaConfig {
        max_bundle: 3,
        loss: 0.3,
        seed: 7,
        max_rounds: 2000,
    };
    let run = || Cbba::new(&starts, &tasks, graph.clone(), DMG, &Euclidean, config).run();
    let a = run();
    assert!(
        a.converged && a.allocation.conflict_free(tasks.len()),
        "{a:?}"
    );
    assert!(
        a.lost > 0 && a.lost < a.messages,
        "{} of {}",
        a.lost,
        a.messages
    );
    assert_eq!(a, run(), "same seed, same run");
    let lossless = Cbba::new(
        &starts,
        &tasks,
        graph.clone(),
        DMG,
        &Euclidean,
        CbbaConfig {
            loss: 0.0,
            ..config
        },
    )
    .run();
    assert!(lossless.rounds <= a.rounds, "loss slows agreement");
}

#[test]
fn a_failed_robots_tasks_are_reallocated_and_new_tasks_taken() {
    let (starts, tasks) = grid_instance(6, 12);
    let graph = disc_graph(&starts, 1e9);
    let mut c = Cbba::new(
        &starts,
        &tasks,
        graph,
        DMG,
        &Euclidean,
        CbbaConfig::default(),
    );
    let first = c.run();
    assert!(first.converged);
    let busy = (0..6)
        .max_by_key(|&r| first.allocation.routes[r].len())
        .unwrap();
    let orphaned = first.allocation.routes[busy].clone();
    assert!(!orphaned.is_empty());
    c.fail(busy);
    c.add_task(Task {
        position: [45.0, 45.0],
        reward: 80.0,
    });
    let after = c.run();
    assert!(after.converged);
    let Allocation { routes } = &after.allocation;
    assert!(routes[busy].is_empty(), "the failed robot does nothing");
    assert!(after.allocation.conflict_free(13));
    let done: Vec<usize> = routes.iter().flatten().copied().collect();
    assert!(done.contains(&12), "the new task is taken: {routes:?}");
    let taken = orphaned.iter().filter(|j| done.contains(j)).count();
    assert!(
        taken > 0,
        "the failed robot's tasks go to others: {routes:?}"
    );
}

/// Robots each running their own [`CbbaAgent`], hearing neighbours' messages in a shuffled
/// order, a random subset at a time (as over a network), until nothing changes for a while.
fn asynchronous(
    starts: &[P2],
    tasks: &[Task],
    graph: &[Vec<usize>],
    bundle: usize,
    seed: u64,
) -> Vec<CbbaAgent> {
    use rand_chacha::ChaCha8Rng;
    use rand_chacha::rand_core::{Rng, SeedableRng};
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut agents: Vec<CbbaAgent> = starts
        .iter()
        .enumerate()
        .map(|(i, &p)| CbbaAgent::new(i, starts.len(), p, DMG, bundle))
        .collect();
    for a in &mut agents {
        for t in tasks {
            a.add_task(*t);
        }
    }
    let (mut now, mut quiet) = (1u64, 0);
    while quiet < 200 && now < 100_000 {
        now += 1;
        let mut changed = false;
        for a in &mut agents {
            changed |= a.bid(&Euclidean);
        }
        let sent: Vec<_> = agents.iter().map(|a| a.consensus(now)).collect();
        for (i, a) in agents.iter_mut().enumerate() {
            for &k in &graph[i] {
                // Each message arrives with probability 1/2 (late ones are simply not heard).
                if rng.next_u32() % 2 == 0 {
                    changed |= a.hear(&sent[k]);
                }
            }
        }
        quiet = if changed { 0 } else { quiet + 1 };
    }
    agents
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Robots running CBBA alone over an unreliable network (each message heard with
    /// probability 1/2, in a shuffled order of rounds) settle on one conflict-free allocation
    /// that every robot agrees on, their bids summing to its score, worth at least half the
    /// optimum as CBBA guarantees for diminishing marginal gain. (Not always the synchronous
    /// run's: which messages are heard when can change where it settles, by about 1 % in the
    /// cases seen; the ROS 2 test compares the two over DDS.)
    #[test]
    fn cbba_agents_over_a_lossy_network_agree_conflict_free_and_at_least_half_optimal(
        coords in proptest::collection::vec(0.0f64..1.0, 40),
        robots in 2usize..4,
        tasks in 1usize..6,
        bundle in 1usize..3,
        seed in 0u64..1000,
    ) {
        let (starts, tasks) = instance(&coords, robots, tasks);
        let graph = line_graph(robots);
        let agents = asynchronous(&starts, &tasks, &graph, bundle, seed);
        let routes: Vec<Vec<usize>> = agents.iter().map(|a| a.path().to_vec()).collect();
        let got = Allocation { routes };
        prop_assert!(got.conflict_free(tasks.len()));
        for a in &agents {
            prop_assert!(a.path().len() <= bundle);
            for j in 0..tasks.len() {
                let holder = agents.iter().position(|b| b.path().contains(&j));
                prop_assert_eq!(a.winner(j), holder, "robot {} disagrees on task {}", a.id(), j);
            }
        }
        let total = got.total(&DMG, &starts, &tasks, &Euclidean);
        let opt = brute_optimum(&starts, &tasks, bundle, &DMG);
        prop_assert!(total >= 0.5 * opt - 1e-9 && total <= opt + 1e-9, "asynchronous {} vs optimum {}", total, opt);
        let bids: f64 = agents.iter().flat_map(|a| a.won()).map(|(_, b)| b).sum();
        prop_assert!((bids - total).abs() <= 1e-6 * (1.0 + total.abs()), "bids {} vs score {}", bids, total);
    }
}
