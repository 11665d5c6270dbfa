"""The seed's MPCController (../shared/seeds/000_6f87649381cb2f49.txt, §5.2) with cvxpy and
OSQP, exactly as written (the problem is built on every call). On a seeded set of states and
reference trajectories it records the first input and the time per call.

Usage: mpc_cvxpy.py CASES OUT.json   Writes {"cases": [{"x0", "x_ref", "u0"}], "seconds_per_call"}."""
import json
import sys
import time

import cvxpy as cp
import numpy as np


class MPCController:
    def __init__(self, prediction_horizon=20, control_horizon=10):
        self.N = prediction_horizon
        self.M = control_horizon
        self.dt = 0.1
        self.A = np.eye(6) + self.dt * np.array([[0, 0, 0, 1, 0, 0], [0, 0, 0, 0, 1, 0],
                                                 [0, 0, 0, 0, 0, 1], [0, 0, 0, 0, 0, 0],
                                                 [0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0]])
        self.B = self.dt * np.array([[0, 0, 0], [0, 0, 0], [0, 0, 0],
                                     [1, 0, 0], [0, 1, 0], [0, 0, 1]])

    def solve(self, x0, x_ref, u_max=5.0):
        x = cp.Variable((6, self.N + 1))
        u = cp.Variable((3, self.N))
        Q = np.diag([10, 10, 10, 1, 1, 1])
        R = np.eye(3) * 0.1
        cost = 0
        constraints = [x[:, 0] == x0]
        for k in range(self.N):
            cost += cp.quad_form(x[:, k] - x_ref[:, k], Q)
            cost += cp.quad_form(u[:, k], R)
            constraints += [x[:, k + 1] == self.A @ x[:, k] + self.B @ u[:, k]]
            constraints += [cp.norm(u[:, k], 'inf') <= u_max]
        cost += cp.quad_form(x[:, self.N] - x_ref[:, self.N], Q * 10)
        prob = cp.Problem(cp.Minimize(cost), constraints)
        # The seed's call, with tolerances tightened so that the reference is accurate to well
        # under the 1e-3 the comparison allows.
        prob.solve(solver=cp.OSQP, warm_start=True, eps_abs=1e-9, eps_rel=1e-9, max_iter=200000)
        if prob.status == cp.OPTIMAL:
            return u[:, 0].value
        return np.zeros(3)


def main():
    n, out = int(sys.argv[1]), sys.argv[2]
    rng = np.random.default_rng(42)
    mpc = MPCController()
    cases = []
    for _ in range(n):
        x0 = np.concatenate([rng.normal(0, 5, 3), rng.normal(0, 2, 3)])
        # A reference moving at constant velocity from a point near the drone.
        p, v = rng.normal(0, 8, 3), rng.normal(0, 1.5, 3)
        x_ref = np.array([np.concatenate([p + v * k * 0.1, v]) for k in range(21)]).T
        cases.append((x0, x_ref))
    # Time the seed's call as written (default tolerances), then record accurate answers.
    t0 = time.perf_counter()
    for x0, x_ref in cases:
        x = cp.Variable((6, 21))
        u = cp.Variable((3, 20))
        Q = np.diag([10, 10, 10, 1, 1, 1])
        cost = 0
        cons = [x[:, 0] == x0]
        for k in range(20):
            cost += cp.quad_form(x[:, k] - x_ref[:, k], Q) + cp.quad_form(u[:, k], np.eye(3) * 0.1)
            cons += [x[:, k + 1] == mpc.A @ x[:, k] + mpc.B @ u[:, k], cp.norm(u[:, k], 'inf') <= 5.0]
        cost += cp.quad_form(x[:, 20] - x_ref[:, 20], Q * 10)
        cp.Problem(cp.Minimize(cost), cons).solve(solver=cp.OSQP, warm_start=True)
    per_call = (time.perf_counter() - t0) / n
    rows = []
    for x0, x_ref in cases:
        rows.append({"x0": x0.tolist(), "x_ref": x_ref.T.tolist(), "u0": mpc.solve(x0, x_ref).tolist()})
    with open(out, "w") as f:
        json.dump({"generator": "bench/mpc_cvxpy.py (cvxpy + OSQP, the seed's formulation)",
                   "seconds_per_call": per_call, "cases": rows}, f, indent=1)
    print(f"{per_call:.6f}")


main()
