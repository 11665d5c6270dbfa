//! The safety filter's Verlet neighbour lists: built on the spatial grid for a radius plus a
//! skin, kept while no drone has moved half the skin, so every pair within the radius is listed.

use super::*;

/// Steps after which a neighbour list is rebuilt if it was built for a radius more than a
/// third larger than the one wanted now (the fleet has slowed down since): a list that
/// still holds is otherwise kept, however old (a hovering fleet's lists last until a drone
/// has drifted half the skin).
pub(super) const VERLET_EVERY: u64 = 25;

/// Verlet neighbour lists for the safety filter: every drone's neighbours within
/// `radius + skin`, rebuilt on the grid at most every [`VERLET_EVERY`] steps. Valid while no
/// drone has moved more than `skin / 2` since the build (checked every step) and the radius
/// asked for stays within the one built for, so every pair within `radius` is in the lists.
pub(super) struct Verlet {
    pub(super) lists: NeighbourLists,
    pub(super) at: Vec<Vec3>,
    pub(super) radius: f64,
    pub(super) skin: f64,
    pub(super) built_k: u64,
    pub(super) failures: usize,
}

impl Verlet {
    /// Whether the lists still contain every pair within `radius` at `positions`: built for
    /// this fleet (no failure since) and no drone has moved half the skin. `moved2`, when
    /// known, is the largest squared distance of `positions` from `at`.
    pub(super) fn holds(&self, positions: &[Vec3], failures: usize, moved2: Option<f64>) -> bool {
        let half_skin2 = 0.25 * self.skin * self.skin;
        self.failures == failures
            && self.lists.len() == positions.len()
            && match moved2 {
                Some(m) => m <= half_skin2,
                None => positions
                    .par_iter()
                    .zip(&self.at)
                    .all(|(p, q)| (p - q).norm_squared() <= half_skin2),
            }
    }
}

/// Every drone's neighbours in one flat array (drone `d`'s are
/// `flat[starts[d] .. starts[d + 1]]`): one allocation instead of one per drone.
#[derive(Default)]
pub(super) struct NeighbourLists {
    pub(super) starts: Vec<u32>,
    pub(super) flat: Vec<u32>,
}

impl NeighbourLists {
    pub(super) fn neighbours(&self, d: usize) -> &[u32] {
        &self.flat[self.starts[d] as usize..self.starts[d + 1] as usize]
    }

    pub(super) fn len(&self) -> usize {
        self.starts.len().saturating_sub(1)
    }
}

/// The current lists, rebuilt when stale. `skin_hint` is how far drones may move before the
/// next planned rebuild; `written` is what the last filtered pass found, if it wrote
/// `positions`.
pub(super) fn verlet_lists<'a>(
    cache: &'a mut Option<Verlet>,
    positions: &[Vec3],
    radius: f64,
    skin_hint: f64,
    (k, failures): (u64, usize),
    written: Option<Written>,
) -> &'a Verlet {
    let fresh = cache.as_ref().is_some_and(|v| {
        (k - v.built_k < VERLET_EVERY || 1.2 * radius >= 0.75 * v.radius)
            && radius <= v.radius
            && v.holds(positions, failures, moved_since(written, v))
    });
    if !fresh {
        // Headroom on the radius, so that a slowly growing radius does not rebuild each step.
        let radius = 1.2 * radius;
        let skin = skin_hint.max(0.1 * radius).max(0.05);
        let reach = radius + skin;
        let grid = Grid::build(positions, reach.max(1e-3));
        // Per chunk of drones, their lists back to back; then the chunks concatenated.
        let chunks: Vec<(Vec<u32>, Vec<u32>)> = positions
            .par_chunks(256)
            .enumerate()
            .map(|(c, chunk)| {
                let (mut lens, mut flat) = (Vec::with_capacity(chunk.len()), Vec::new());
                for (o, p) in chunk.iter().enumerate() {
                    let i = c * 256 + o;
                    let before = flat.len();
                    grid.for_each_candidate(p, reach, |j| {
                        if j != i && (positions[j] - p).norm_squared() <= reach * reach {
                            flat.push(j as u32);
                        }
                    });
                    lens.push((flat.len() - before) as u32);
                }
                (lens, flat)
            })
            .collect();
        let mut lists = NeighbourLists {
            starts: Vec::with_capacity(positions.len() + 1),
            flat: Vec::with_capacity(chunks.iter().map(|c| c.1.len()).sum()),
        };
        lists.starts.push(0);
        for (lens, flat) in chunks {
            for l in lens {
                let last = *lists.starts.last().unwrap_or(&0);
                lists.starts.push(last + l);
            }
            lists.flat.extend_from_slice(&flat);
        }
        let mut at = cache.take().map(|v| v.at).unwrap_or_default();
        at.clear();
        at.extend_from_slice(positions);
        *cache = Some(Verlet {
            lists,
            at,
            radius,
            skin,
            built_k: k,
            failures,
        });
    }
    match cache {
        Some(v) => v,
        None => unreachable!("built above"),
    }
}

/// What the filtered pass found in the states it wrote, so that the next step (and the
/// metrics row before it) need not read every body again: their positions and velocities
/// (left in `Sim::positions` and `Sim::velocities`), the fastest speed, and the farthest any
/// drone is from where the neighbour lists the pass used were built. Only the passes change
/// the bodies, and each pass advances the step count, so a record is current when its `k` is
/// the step's.
#[derive(Debug, Clone, Copy)]
pub(super) struct Written {
    /// The step the states are at.
    pub(super) k: u64,
    /// The largest squared speed.
    pub(super) speed2: f64,
    /// The largest squared distance from the build positions of the neighbour lists built
    /// at step `built_k` (infinite if a position is not a number).
    pub(super) moved2: f64,
    pub(super) built_k: u64,
}

/// The largest squared move since `v` was built, when `written` measured it against `v`.
pub(super) fn moved_since(written: Option<Written>, v: &Verlet) -> Option<f64> {
    written.filter(|w| w.built_k == v.built_k).map(|w| w.moved2)
}
