//! Blocks of steps four drones at a time, for runs whose drones do not interact (see
//! `Sim::independent`) and whose commands are the plain case: every drone flying its planned
//! route under PID or tracking, on the point mass or `ideal`.
//!
//! The engine's block pass takes a drone at a time, as a [`Body`], and looks its segment up
//! at every step. Here a chunk's states, controller states and current segments are packed
//! four drones to a [`Packet`] of [`F64x4`] lanes, and the steps run in stretches during
//! which no drone changes segment (found from the segments' end times before the stretch),
//! so that the step is straight-line arithmetic on four drones at once. The arithmetic is the
//! scalar step's own functions, written over [`aeroswarm_types::lanes::Lane`] (the route's
//! [`eval_lanes`], [`pid_lanes`] or [`track_lanes`], the model's `*_lanes`), so each lane
//! goes through exactly the operations of a single step: the same results, bit for bit
//! (`engine`'s block test compares with single steps).
//!
//! The quadrotor is not here: its packets also carry attitude and thrust, and its blocks go
//! through the engine's per-step pass four drones at a time (`Model::step_quadrotors`); what
//! this module adds, the segment lookups hoisted out of stretches of steps, matters little
//! beside the quadrotor's own arithmetic.

use crate::dynamics::{Body, DynamicsKind, Model};
use crate::engine::ControllerKind;
use crate::routes::Routes;
use aeroswarm_control::pid::pid_lanes;
use aeroswarm_control::track::track_lanes;
use aeroswarm_plan::quintic::{Quintic, eval_lanes};
use aeroswarm_types::Vec3;
use aeroswarm_types::lanes::{F64x4, extract, replace};
use nalgebra::Vector3;
use simba::simd::SimdValue;

/// Drones per packet.
const L: usize = 4;

type V4 = Vector3<F64x4>;

/// A reference `(position, velocity, acceleration)` on four lanes.
type Ref4 = (V4, V4, V4);

/// Four drones' states and current segments.
#[derive(Debug, Clone, Copy)]
struct Packet {
    position: V4,
    velocity: V4,
    /// The controller's state (the PID's integral; unused by tracking).
    state: V4,
    energy: F64x4,
    /// The current segments.
    t0: F64x4,
    duration_s: F64x4,
    p0: V4,
    p1: V4,
    /// Lanes whose segment turns (a moving hold), evaluated one by one.
    turning: [Option<Quintic>; L],
}

/// Whether a run's model and controller have a lane form here.
pub(crate) fn supports(dynamics: &DynamicsKind, controller: &ControllerKind) -> bool {
    matches!(
        dynamics,
        DynamicsKind::Ideal | DynamicsKind::PointMass { .. }
    ) && matches!(
        controller,
        ControllerKind::Pid(_) | ControllerKind::Track(_)
    )
}

/// A chunk's drones `first..first + bodies.len()` through the steps at reference times
/// `t_refs` (model `model` of `dynamics`, controller `controller`, step `dt`), in place:
/// bodies, controller states (the PID's integrals), cursors into `routes`, energies.
///
/// Every drone must be flying and have a route, the command plain (no noise, no overrides),
/// and [`supports`] hold: the caller checks.
#[allow(clippy::too_many_arguments)]
pub(crate) fn run_chunk(
    dynamics: &DynamicsKind,
    controller: &ControllerKind,
    model: &Model,
    routes: &Routes,
    first: usize,
    t_refs: &[f64],
    bodies: &mut [Body],
    states: &mut [Vec3],
    cursors: &mut [u32],
    energy: &mut [f64],
) {
    let dt = model.dt();
    // The model and the controller are picked here, once, so that the loop is compiled for
    // each pair.
    macro_rules! with_model {
        ($command:expr) => {{
            let command = $command;
            let parts = (routes, first, t_refs);
            let out = (bodies, states, cursors, energy);
            match *dynamics {
                DynamicsKind::PointMass { v_max, a_max } => {
                    let advance = |p: &mut V4, v: &mut V4, a: V4, _: Ref4| {
                        model.point_mass_lanes(p, v, a, v_max, a_max)
                    };
                    run_block(parts, out, &command, &advance)
                }
                DynamicsKind::Ideal => {
                    let advance =
                        |p: &mut V4, v: &mut V4, _: V4, r: Ref4| model.ideal_lanes(p, v, r);
                    run_block(parts, out, &command, &advance)
                }
                DynamicsKind::Quadrotor(_) => unreachable!("`supports` leaves the quadrotor out"),
            }
        }};
    }
    match controller {
        ControllerKind::Pid(g) => {
            with_model!(|i: &mut V4, p: V4, v: V4, r: Ref4| pid_lanes(g, i, p, v, r.0, r.1, dt))
        }
        ControllerKind::Track(g) => {
            with_model!(|_: &mut V4, p: V4, v: V4, r: Ref4| track_lanes(g, p, v, r.0, r.1, r.2))
        }
        ControllerKind::Mpc(_) => unreachable!("`supports` leaves the MPC out"),
    }
}

/// [`run_chunk`] for one controller (`command`: its state, the measured position and
/// velocity, the reference) and one model (`advance`: position, velocity, command,
/// reference; the energy spent).
#[inline(always)]
fn run_block<C, F>(
    (routes, first, t_refs): (&Routes, usize, &[f64]),
    (bodies, states, cursors, energy): (&mut [Body], &mut [Vec3], &mut [u32], &mut [f64]),
    command: &C,
    advance: &F,
) where
    C: Fn(&mut V4, V4, V4, Ref4) -> V4,
    F: Fn(&mut V4, &mut V4, V4, Ref4) -> F64x4,
{
    let n = bodies.len();
    if n == 0 || t_refs.is_empty() {
        return;
    }
    // The last packet's spare lanes repeat drone 0 (real numbers; their results are dropped).
    let lane = |o: usize| if o < n { o } else { 0 };
    let zero = V4::repeat(F64x4::splat(0.0));
    let mut packets: Vec<Packet> = (0..n.div_ceil(L))
        .map(|k| {
            let mut pk = Packet {
                position: zero,
                velocity: zero,
                state: zero,
                energy: F64x4::splat(0.0),
                t0: F64x4::splat(0.0),
                duration_s: F64x4::splat(1.0),
                p0: zero,
                p1: zero,
                turning: [None; L],
            };
            for l in 0..L {
                let o = lane(k * L + l);
                replace(&mut pk.position, l, bodies[o].position);
                replace(&mut pk.velocity, l, bodies[o].velocity);
                replace(&mut pk.state, l, states[o]);
                pk.energy.replace(l, energy[o]);
            }
            pk
        })
        .collect();
    let mut s = 0;
    while s < t_refs.len() {
        // Every drone's segment at this step, and the stretch of steps it stays on.
        let mut until = f64::INFINITY;
        for (k, pk) in packets.iter_mut().enumerate() {
            for l in 0..L {
                let o = lane(k * L + l);
                let Some((q, q_until)) = routes.segment_from(first + o, t_refs[s], &mut cursors[o])
                else {
                    unreachable!("the caller runs only drones with a route");
                };
                until = until.min(q_until);
                pk.t0.replace(l, q.t0);
                pk.duration_s.replace(l, q.duration_s);
                replace(&mut pk.p0, l, q.p0);
                replace(&mut pk.p1, l, q.p1);
                pk.turning[l] = q.turn.is_some().then_some(*q);
            }
        }
        let end = s + t_refs[s..]
            .iter()
            .take_while(|&&t| t <= until)
            .count()
            .max(1);
        for &t_ref in &t_refs[s..end] {
            let t_ref = F64x4::splat(t_ref);
            for pk in packets.iter_mut() {
                let mut r = eval_lanes(pk.t0, pk.duration_s, pk.p0, pk.p1, t_ref);
                for (l, q) in pk.turning.iter().enumerate() {
                    if let Some(q) = q {
                        let (p, v, a) = q.eval(t_ref.extract(l));
                        replace(&mut r.0, l, p);
                        replace(&mut r.1, l, v);
                        replace(&mut r.2, l, a);
                    }
                }
                let a = command(&mut pk.state, pk.position, pk.velocity, r);
                pk.energy += advance(&mut pk.position, &mut pk.velocity, a, r);
            }
        }
        s = end;
    }
    for (o, b) in bodies.iter_mut().enumerate() {
        let (pk, l) = (&packets[o / L], o % L);
        b.position = extract(&pk.position, l);
        b.velocity = extract(&pk.velocity, l);
        // The plain command's heading (`engine::cx_inputs`), set by every step.
        b.attitude.z = 0.0;
        states[o] = extract(&pk.state, l);
        energy[o] = pk.energy.extract(l);
    }
}
