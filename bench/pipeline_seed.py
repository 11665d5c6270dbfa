"""A faithful port of the seed's transition code (FormationTransition in
../shared/seeds/000_6f87649381cb2f49.txt): a Euclidean cost matrix filled in a double loop,
scipy's Hungarian solver, a quintic sampled at dt = 0.1 s per drone, and the O(N²·T) pairwise
check. One change for fairness: the check scans every step instead of returning at the first
close pair, so that it reports the same thing as the certificate (the minimum distance).

Usage: pipeline_seed.py START.csv TARGET.csv DURATION_S SAFETY_M
Prints `seconds safe min_distance_m` (and the per-part seconds on stderr)."""
import sys
import time

import numpy as np
from scipy.optimize import linear_sum_assignment


def read(path):
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def hungarian_assignment(current_positions, target_positions):
    cost_matrix = np.zeros((len(current_positions), len(target_positions)))
    for i in range(len(current_positions)):
        for j in range(len(target_positions)):
            cost_matrix[i, j] = np.linalg.norm(current_positions[i] - target_positions[j])
    row_ind, col_ind = linear_sum_assignment(cost_matrix)
    return {i: j for i, j in zip(row_ind, col_ind)}


def generate_transition_trajectory(start_pos, end_pos, t_total):
    def quintic_polynomial(t, t_f, x_0, x_f):
        tau = t / t_f
        return x_0 + (x_f - x_0) * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)

    dt = 0.1
    time_steps = np.arange(0, t_total + dt, dt)
    return np.array([quintic_polynomial(t, t_total, start_pos, end_pos) for t in time_steps])


def check_collision_free(trajectories, safety_distance):
    num_drones = len(trajectories)
    num_steps = len(trajectories[0])
    safe, closest = True, float("inf")
    for step in range(num_steps):
        for i in range(num_drones):
            for j in range(i + 1, num_drones):
                dist = np.linalg.norm(trajectories[i][step] - trajectories[j][step])
                closest = min(closest, dist)
                if dist < safety_distance:
                    safe = False
    return safe, closest


def main():
    start, target = read(sys.argv[1]), read(sys.argv[2])
    duration, safety = float(sys.argv[3]), float(sys.argv[4])
    t0 = time.perf_counter()
    assignments = hungarian_assignment(start, target)
    t1 = time.perf_counter()
    reordered = np.zeros_like(target)
    for d, s in assignments.items():
        reordered[d] = target[s]
    trajectories = [
        generate_transition_trajectory(start[j], reordered[j], duration) for j in range(len(start))
    ]
    t2 = time.perf_counter()
    safe, closest = check_collision_free(trajectories, safety)
    t3 = time.perf_counter()
    print(f"assign {t1 - t0:.3f} s, trajectories {t2 - t1:.3f} s, check {t3 - t2:.3f} s", file=sys.stderr)
    print(f"{t3 - t0:.6f} {safe} {closest:.6f}")


main()
