"""The learning environments pass Gymnasium's and PettingZoo's own checkers and do what they
document."""
import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

from aeroswarm.env import FormationEnv, FormationVectorEnv  # noqa: E402
from aeroswarm.multi import FormationParallelEnv  # noqa: E402


def test_gymnasium_checker_passes():
    check_env(FormationEnv(drones=6), skip_render_check=True)


def test_pettingzoo_parallel_api_test_passes():
    from pettingzoo.test import parallel_api_test
    parallel_api_test(FormationParallelEnv(drones=5), num_cycles=200)


def test_the_same_seed_gives_the_same_episode():
    runs = []
    for _ in range(2):
        env = FormationEnv(drones=6)
        obs, _ = env.reset(seed=11)
        rng = np.random.default_rng(3)
        total = 0.0
        for _ in range(50):
            obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, (6, 3)).astype(np.float32))
            total += r
        runs.append((obs, total))
    assert np.array_equal(runs[0][0], runs[1][0]) and runs[0][1] == runs[1][1]
    other, _ = FormationEnv(drones=6).reset(seed=12)
    assert not np.array_equal(other, FormationEnv(drones=6).reset(seed=11)[0])


def test_a_proportional_policy_reaches_the_formation_without_collisions():
    env = FormationEnv(drones=8, max_steps=600)
    obs, info = env.reset(seed=0)
    start = info["formation_error_m"]
    for _ in range(600):
        obs, r, term, trunc, info = env.step(np.clip(-1.0 * obs[:, :3], -4, 4))
        assert not term, info
        if trunc:
            break
    assert info["formation_error_m"] < 0.05 * start and info["closest_m"] >= 1.0


def test_driving_two_drones_together_terminates_the_episode():
    env = FormationEnv(drones=2, spread=0.0)
    env.reset(seed=1)
    p = env.positions
    towards = np.stack([p[1] - p[0], p[0] - p[1]])
    for k in range(200):
        _, r, term, _, info = env.step((2.0 * towards / np.linalg.norm(towards[0])).astype(np.float32))
        if term:
            break
    assert term and info["collided"] and info["closest_m"] < 1.0


def test_the_vector_env_steps_many_fleets_and_resets_the_next_step():
    venv = FormationVectorEnv(num_envs=4, drones=3, max_steps=5)
    obs, _ = venv.reset(seed=5)
    assert obs.shape == (4, 3, venv.single_observation_space.shape[1])
    for k in range(5):
        obs, rew, term, trunc, info = venv.step(np.zeros((4, 3, 3), np.float32))
    assert trunc.all() and rew.shape == (4,)
    obs, rew, term, trunc, info = venv.step(np.zeros((4, 3, 3), np.float32))
    assert not trunc.any() and (rew == 0).all()
    assert venv.observation_space.contains(obs)


@pytest.mark.parametrize("dynamics, mode", [("quadrotor", "velocity"), ("point-mass", "acceleration")])
def test_the_other_dynamics_and_action_modes_fly(dynamics, mode):
    env = FormationEnv(drones=4, dynamics=dynamics, mode=mode)
    obs, info = env.reset(seed=3)
    start = info["formation_error_m"]
    for _ in range(300):
        # A PD law on the offset: a velocity set-point, or an acceleration with damping.
        act = -obs[:, :3] if mode == "velocity" else -1.0 * obs[:, :3] - 1.5 * obs[:, 3:6]
        obs, r, term, trunc, info = env.step(np.clip(act, env.action_space.low, env.action_space.high))
        assert np.isfinite(obs).all() and not term
    assert info["formation_error_m"] < 0.2 * start


def test_actions_of_the_wrong_shape_are_refused_not_reshaped():
    env = FormationEnv(drones=4)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros((3, 4)))
    venv = FormationVectorEnv(num_envs=3, drones=4)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((4, 3, 3)))
    par = FormationParallelEnv(drones=2)
    par.reset(seed=0)
    with pytest.raises(TypeError):
        par.step([0, 0, 0])
    with pytest.raises(ValueError, match="not live"):
        par.step({"drone_9": np.zeros(3)})
    with pytest.raises(ValueError, match="max_steps"):
        FormationEnv(drones=2, max_steps=0)
