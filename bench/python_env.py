"""Environment steps per second: aeroswarm's FormationVectorEnv against a vectorised numpy
environment of the same task (the same dynamics, observations and reward, in numpy's best
vectorised form: one (envs, n, n) distance tensor, argpartition for the nearest neighbours),
side by side in one run, interleaved, medians of `reps` runs; prints the ratio at each size.
(gym-pybullet-drones and PyFlyt need PyBullet, which does not build here; the numpy env is the
issue's named fallback.)

usage: python bench/python_env.py [ENVS:DRONES ...]   (default 1:100 16:100 1:1000 64:100)
"""
import statistics
import sys
import time

import numpy as np

from aeroswarm.env import FormationVectorEnv

DT, TAU, VMAX, AMAX, SEP, SENSE, K = 0.05, 0.2, 4.0, 4.0, 1.0, 6.0, 4


class NumpyFormation:
    """The task of aeroswarm.env in numpy: velocity set-points followed with a first-order
    lag (acceleration capped), point-mass integration, k nearest neighbours within sensing,
    reward −|offset| − 10·[too close] − 0.01·|a|²."""

    def __init__(self, envs, n, rng):
        self.p = rng.uniform(-20, 20, (envs, n, 3))
        self.v = np.zeros((envs, n, 3))
        self.slots = rng.uniform(-20, 20, (envs, n, 3))

    def step(self, action):
        s = np.linalg.norm(action, axis=2, keepdims=True)
        cmd = action * np.minimum(1.0, VMAX / np.maximum(s, 1e-12))
        a = (cmd - self.v) / TAU
        an = np.linalg.norm(a, axis=2, keepdims=True)
        a *= np.minimum(1.0, AMAX / np.maximum(an, 1e-12))
        self.v += a * DT
        self.p += self.v * DT
        d = self.p[:, :, None, :] - self.p[:, None, :, :]
        dist = np.linalg.norm(d, axis=3)
        n = dist.shape[1]
        dist[:, np.arange(n), np.arange(n)] = np.inf
        near = np.argpartition(dist, K, axis=2)[:, :, :K]
        nd = np.take_along_axis(dist, near, axis=2)
        order = np.argsort(nd, axis=2)
        near = np.take_along_axis(near, order, axis=2)
        nd = np.take_along_axis(nd, order, axis=2)
        e = np.arange(self.p.shape[0])[:, None, None]
        rel_p = self.p[e, near] - self.p[:, :, None, :]
        rel_v = self.v[e, near] - self.v[:, :, None, :]
        seen = (nd <= SENSE)[..., None]
        feats = np.concatenate([rel_p * seen, rel_v * seen], axis=3).reshape(*self.p.shape[:2], 6 * K)
        off = self.p - self.slots
        obs = np.concatenate([off, self.v, feats], axis=2)
        closest = dist.min(axis=2)
        reward = -np.linalg.norm(off, axis=2) - 10.0 * (closest < SEP) - 0.01 * (a * a).sum(axis=2)
        return obs, reward, (closest < SEP).any(axis=1)


def rate(step, steps):
    t = time.perf_counter()
    for _ in range(steps):
        step()
    return steps / (time.perf_counter() - t)


def main():
    sizes = [tuple(int(x) for x in a.split(":")) for a in sys.argv[1:]] or [(1, 100), (16, 100), (64, 100), (1, 1000)]
    reps = 5
    print(f"{'envs':>5} {'drones':>6} {'numpy env-steps/s':>18} {'aeroswarm env-steps/s':>22} {'ratio':>7}"
          f"   (medians of {reps} interleaved runs)")
    for envs, n in sizes:
        rng = np.random.default_rng(0)
        ours = FormationVectorEnv(num_envs=envs, drones=n, max_steps=10**9, spread=10.0)
        ours.reset(seed=0)
        ref = NumpyFormation(envs, n, rng)
        zero = np.zeros((envs, n, 3), np.float32)
        zero64 = np.zeros((envs, n, 3))
        steps = max(20, 20000 // (envs * n))
        a, b = [], []
        for _ in range(reps):
            a.append(rate(lambda: ref.step(zero64), steps) * envs)
            b.append(rate(lambda: ours.step(zero), steps) * envs)
        pa, pb = statistics.median(a), statistics.median(b)
        print(f"{envs:>5} {n:>6} {pa:>18.0f} {pb:>22.0f} {pb / pa:>7.1f}")


if __name__ == "__main__":
    main()
