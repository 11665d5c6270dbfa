"""Formation keeping as a PettingZoo parallel environment: one agent per drone, each seeing
its own offset from its slot, its velocity and its nearest neighbours, and rewarded for its
own formation error, closeness and effort (see ``aeroswarm.env``). When the fleet collides or
leaves the geofence every agent terminates; after ``max_steps`` every agent is truncated.
"""
import functools

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from .env import _DEFAULTS, _Task, _info


class FormationParallelEnv(ParallelEnv):
    """``drones`` agents ``drone_0`` … flying to a formation together."""

    metadata = {"name": "aeroswarm_formation_v0", "render_modes": []}

    def __init__(self, drones=8, **options):
        unknown = set(options) - set(_DEFAULTS)
        if unknown:
            raise TypeError(f"unknown options {sorted(unknown)}")
        self._task = _Task(1, drones, **{**_DEFAULTS, **options})
        self.possible_agents = [f"drone_{i}" for i in range(drones)]
        self.agents = []
        self._steps = 0
        self._rng = np.random.default_rng()
        limit = float(self._task.single_action.high.flat[0])
        self._obs_space = spaces.Box(-1e4, 1e4, (self._task.fleets.obs_dim,), np.float32)
        self._act_space = spaces.Box(-limit, limit, (3,), np.float32)

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return self._obs_space

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return self._act_space

    def reset(self, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        starts, slots = self._task.layout(self._rng)
        obs = self._task.fleets.reset(starts[None], slots[None])[0]
        self.agents = list(self.possible_agents)
        self._steps = 0
        info = _info(np.linalg.norm(starts - slots, axis=1).mean(), np.inf, False, False)
        return ({a: obs[i] for i, a in enumerate(self.agents)},
                {a: dict(info) for a in self.agents})

    def step(self, actions):
        if not isinstance(actions, dict):
            raise TypeError(f"actions must be a dict of agent name to action, got {type(actions).__name__}")
        unknown = set(actions) - set(self.agents)
        if unknown:
            raise ValueError(f"actions for agents that are not live: {sorted(map(str, unknown))}")
        a = np.zeros((1, self._task.drones, 3))
        for i, name in enumerate(self.possible_agents):
            if name in actions:
                v = np.asarray(actions[name], dtype=np.float64)
                if v.shape != (3,):
                    raise ValueError(f"{name}'s action must have shape (3,), got {v.shape}")
                a[0, i] = v
        obs, reward, collided, outside, closest, error = self._task.fleets.step(a)
        self._steps += 1
        ended = bool(collided[0] or outside[0])
        late = self._steps >= self._task.max_steps
        info = _info(error[0], closest[0], collided[0], outside[0])
        index = {n: i for i, n in enumerate(self.possible_agents)}
        out = (
            {n: obs[0, index[n]] for n in self.agents},
            {n: float(reward[0, index[n]]) for n in self.agents},
            {n: ended for n in self.agents},
            {n: late and not ended for n in self.agents},
            {n: dict(info) for n in self.agents},
        )
        if ended or late:
            self.agents = []
        return out

    def render(self):
        return None

    def close(self):
        pass
