"""Formation keeping and reconfiguration as learning environments, over ``aeroswarm.Fleets``.

- ``FormationEnv``: a Gymnasium environment; one policy moves the whole fleet (observation
  ``(drones, obs_dim)``, action ``(drones, 3)``).
- ``FormationVectorEnv``: ``num_envs`` fleets stepped in one native call (Gymnasium's vector
  API, next-step autoreset).
- ``FormationParallelEnv`` (in ``aeroswarm.multi``): PettingZoo's parallel API, one agent per
  drone.

Each episode the fleet starts at rest on a jittered grid (every two drones at least 1.4
separations apart), moved about by up to ``spread`` metres, and flies to the slots of
``formation`` placed at ``centre``, each drone to the slot the planner's exact assignment (sum
of squares, CAPT's) gives it. Per drone the observation is its offset from its slot,
its velocity, and its ``neighbours`` nearest drones within ``sensing`` (relative position and
velocity); the reward is ``−|offset| − 10·[too close] − 0.01·|a|²`` per step (the fleet's mean
in the single-agent environments). An episode ends when two drones come closer than
``separation`` or one leaves the geofence (terminated), or after ``max_steps`` (truncated).
Every random draw comes from the seed given to ``reset``.
"""
import numpy as np

import gymnasium as gym
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from . import Fleets, assign, pattern


class _Task:
    """What the environments share: the formation, the start layout, the native fleets."""

    def __init__(self, envs, drones, formation, centre, dynamics, mode, dt, max_speed,
                 max_accel, separation, sensing, neighbours, spread, max_steps, geofence):
        if not isinstance(drones, (int, np.integer)) or drones < 1:
            raise ValueError(f"drones must be a whole number ≥ 1, got {drones!r}")
        if not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
            raise ValueError(f"max_steps must be a whole number ≥ 1, got {max_steps!r}")
        if not (np.isfinite(spread) and spread >= 0):
            raise ValueError(f"spread must be a finite distance ≥ 0 m, got {spread!r}")
        self.drones = int(drones)
        self.separation = float(separation)
        self.spread = float(spread)
        self.max_steps = int(max_steps)
        self.centre = np.asarray(centre, dtype=np.float64)
        self.slots = pattern(formation, self.drones) + self.centre
        fence = None if geofence is None else (tuple(geofence[0]), tuple(geofence[1]))
        self.fleets = Fleets(envs, self.drones, dynamics=dynamics, dt=dt, mode=mode,
                             max_speed=max_speed, max_accel=max_accel, separation=separation,
                             sensing=sensing, neighbours=neighbours, geofence=fence)
        limit = max_speed if mode == "velocity" else max_accel
        # Offsets and velocities are metres and m/s within a geofence: ±1e4 holds them all
        # when it is smaller than that; without one, or with a larger one, they are unbounded.
        span = np.inf if geofence is None else float(np.max(np.abs(np.subtract(geofence[1], geofence[0]))))
        bound = 1e4 if span <= 5e3 else np.inf
        self.single_obs = spaces.Box(-bound, bound, (self.drones, self.fleets.obs_dim), np.float32)
        self.single_action = spaces.Box(-limit, limit, (self.drones, 3), np.float32)

    def layout(self, rng):
        """A start layout and each drone's slot, drawn from ``rng``."""
        side = int(np.ceil(np.sqrt(self.drones)))
        step = 2.0 * self.separation
        k = np.arange(self.drones)
        grid = np.stack([k % side, k // side, np.zeros(self.drones)], axis=1) * step
        grid -= grid.mean(axis=0)
        jitter = rng.uniform(-0.3 * self.separation, 0.3 * self.separation, grid.shape)
        jitter[:, 2] = 0.0
        offset = rng.uniform(-self.spread, self.spread, 3) * np.array([1.0, 1.0, 0.0])
        starts = self.centre + np.array([0.0, 0.0, -3.0]) + offset + grid + jitter
        slot, _ = assign(starts, self.slots)
        return starts, self.slots[slot]


def _info(error, closest, collided, outside):
    return {
        "formation_error_m": float(error),
        "closest_m": float(closest),
        "collided": bool(collided),
        "outside": bool(outside),
    }


_DEFAULTS = dict(formation={"kind": "circle", "radius": 6.0}, centre=(0.0, 0.0, 10.0),
                 dynamics="point-mass", mode="velocity", dt=0.05, max_speed=4.0,
                 max_accel=4.0, separation=1.0, sensing=6.0, neighbours=4, spread=5.0,
                 max_steps=400, geofence=((-60.0, -60.0, 0.0), (60.0, 60.0, 40.0)))


class FormationEnv(gym.Env):
    """One fleet flying to a formation; see the module documentation."""

    metadata = {"render_modes": []}

    def __init__(self, drones=8, **options):
        unknown = set(options) - set(_DEFAULTS)
        if unknown:
            raise TypeError(f"unknown options {sorted(unknown)}")
        self._task = _Task(1, drones, **{**_DEFAULTS, **options})
        self.observation_space = self._task.single_obs
        self.action_space = self._task.single_action
        self._steps = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        starts, slots = self._task.layout(self.np_random)
        obs = self._task.fleets.reset(starts[None], slots[None])[0]
        self._steps = 0
        error = np.linalg.norm(starts - slots, axis=1).mean()
        return obs, _info(error, np.inf, False, False)

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self._task.drones, 3):
            raise ValueError(f"action must have shape {(self._task.drones, 3)}, got {a.shape}")
        a = a[None]
        obs, reward, collided, outside, closest, error = self._task.fleets.step(a)
        self._steps += 1
        terminated = bool(collided[0] or outside[0])
        truncated = self._steps >= self._task.max_steps
        info = _info(error[0], closest[0], collided[0], outside[0])
        return obs[0], float(reward[0].mean()), terminated, truncated, info

    @property
    def positions(self):
        """The fleet's positions ``(drones, 3)`` (m), a view of the native array."""
        return self._task.fleets.positions[0]


class FormationVectorEnv(VectorEnv):
    """``num_envs`` fleets stepped in one native call; Gymnasium's vector API with next-step
    autoreset (an episode that ended is reset by the next ``step``, whose action it ignores)."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs=16, drones=8, **options):
        unknown = set(options) - set(_DEFAULTS)
        if unknown:
            raise TypeError(f"unknown options {sorted(unknown)}")
        self._task = _Task(num_envs, drones, **{**_DEFAULTS, **options})
        self.num_envs = int(num_envs)
        self.single_observation_space = self._task.single_obs
        self.single_action_space = self._task.single_action
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, self.num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, self.num_envs)
        self._steps = np.zeros(self.num_envs, dtype=np.int64)
        self._ended = np.zeros(self.num_envs, dtype=bool)
        self._rng = np.random.default_rng()

    def _layouts(self, count):
        pairs = [self._task.layout(self._rng) for _ in range(count)]
        return np.stack([p[0] for p in pairs]), np.stack([p[1] for p in pairs])

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        starts, slots = self._layouts(self.num_envs)
        obs = self._task.fleets.reset(starts, slots)
        self._steps[:] = 0
        self._ended[:] = False
        return obs, {}

    def step(self, actions):
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, self._task.drones, 3):
            raise ValueError(f"actions must have shape {(self.num_envs, self._task.drones, 3)}, got {a.shape}")
        obs, reward, collided, outside, closest, error = self._task.fleets.step(a)
        rewards = reward.mean(axis=1)
        self._steps += 1
        terminated = collided | outside
        truncated = self._steps >= self._task.max_steps
        restart = np.flatnonzero(self._ended)
        if restart.size:
            # Next-step autoreset: these ended last step; this step's action is ignored.
            starts, slots = self._layouts(restart.size)
            obs = self._task.fleets.reset_envs(restart.tolist(), starts, slots)
            rewards[restart] = 0.0
            terminated[restart] = False
            truncated[restart] = False
            self._steps[restart] = 0
        self._ended = terminated | truncated
        infos = {"closest_m": closest, "formation_error_m": error}
        return obs, rewards, terminated, truncated, infos
