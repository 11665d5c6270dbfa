//! Times the allocators on one instance file (`{"robots": [[x, y], ...], "tasks": [{"position":
//! [x, y], "reward": r}, ...]}`) and prints JSON: the seed's auction (capped at 100 rounds as
//! the seed, and uncapped), the one-task optimum, and CBBA on a disc graph.
//!
//! `cargo run --release -p aeroswarm-coop --example allocate_bench -- INSTANCE.json [REPEAT]`

use aeroswarm_coop::allocation::cbba::{Cbba, CbbaConfig, diameter, disc_graph};
use aeroswarm_coop::allocation::greedy::auction;
use aeroswarm_coop::allocation::optimal::one_each;
use aeroswarm_coop::allocation::{Euclidean, P2, Score, Task};
use std::time::Instant;

#[derive(serde::Deserialize)]
struct Instance {
    robots: Vec<[f64; 2]>,
    tasks: Vec<Task>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .ok_or("usage: allocate_bench INSTANCE.json [REPEAT]")?;
    let repeat: usize = args.next().map_or(Ok(20), |s| s.parse())?;
    let inst: Instance = serde_json::from_str(&std::fs::read_to_string(&path)?)?;
    let starts: Vec<P2> = inst.robots.iter().map(|p| P2::new(p[0], p[1])).collect();
    let time = |f: &mut dyn FnMut()| {
        let t = Instant::now();
        for _ in 0..repeat {
            f();
        }
        t.elapsed().as_secs_f64() / repeat as f64
    };
    let mut capped = None;
    let capped_s =
        time(&mut || capped = Some(auction(&starts, &inst.tasks, &Euclidean, Some(100))));
    let mut full = None;
    let full_s = time(&mut || full = Some(auction(&starts, &inst.tasks, &Euclidean, None)));
    let (capped, full) = (capped.ok_or("no run")?, full.ok_or("no run")?);
    let t = Instant::now();
    let (_, optimum_net) = one_each(&starts, &inst.tasks, &Score::NetReward, &Euclidean);
    let optimum_s = t.elapsed().as_secs_f64();
    // CBBA, one task each, on the same score as the optimum it is compared with.
    let dmg = Score::TimeDiscounted {
        lambda: 0.98,
        speed_mps: 2.0,
    };
    let graph = disc_graph(&starts, 30.0);
    let t = Instant::now();
    let cbba = Cbba::new(
        &starts,
        &inst.tasks,
        graph.clone(),
        dmg,
        &Euclidean,
        CbbaConfig {
            max_bundle: 1,
            ..CbbaConfig::default()
        },
    )
    .run();
    let cbba_s = t.elapsed().as_secs_f64();
    let (_, opt_dmg) = one_each(&starts, &inst.tasks, &dmg, &Euclidean);
    let out = serde_json::json!({
        "robots": starts.len(), "tasks": inst.tasks.len(),
        "auction_capped": { "seconds": capped_s, "net_reward": capped.net_reward, "rounds": capped.rounds,
                            "routes": capped.allocation.routes },
        "auction_full": { "seconds": full_s, "net_reward": full.net_reward, "rounds": full.rounds },
        "optimum_one_each": { "seconds": optimum_s, "net_reward": optimum_net },
        "cbba_one_each": { "seconds": cbba_s, "total": cbba.total, "optimum": opt_dmg,
                           "ratio": cbba.total / opt_dmg, "rounds": cbba.rounds,
                           "messages": cbba.messages, "diameter": diameter(&graph) },
    });
    println!("{out}");
    Ok(())
}
