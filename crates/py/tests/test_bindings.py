"""The native bindings against what the library and the CLI document."""
import itertools
import json
import math
import pathlib
import subprocess

import numpy as np
import pytest

import aeroswarm

REPO = pathlib.Path(__file__).resolve().parents[3]
EXAMPLES = REPO / "examples"


def test_a_circle_pattern_is_n_points_on_its_circle():
    p = aeroswarm.pattern({"kind": "circle", "radius": 5.0}, 12)
    assert p.shape == (12, 3) and p.dtype == np.float64
    assert np.allclose(np.hypot(p[:, 0], p[:, 1]), 5.0)
    # Neighbours a twelfth of a turn apart: 2·5·sin(15°).
    gaps = np.linalg.norm(p - np.roll(p, 1, axis=0), axis=1)
    assert np.allclose(gaps, 10 * math.sin(math.pi / 12))


@pytest.mark.parametrize("spec, says", [
    ({"kind": "circle", "radius": -1.0}, "radius"),
    ({"kind": "no-such-pattern"}, "no-such-pattern"),
    ("{not json", "pattern"),
])
def test_bad_patterns_say_what_is_wrong(spec, says):
    with pytest.raises(ValueError, match=says):
        aeroswarm.pattern(spec, 10)


def test_a_show_loads_with_its_formations():
    s = aeroswarm.load_show(EXAMPLES / "heading.toml")
    assert s.name == "Headings" and s.drones == 24
    assert s.start.shape == (24, 3)
    names = [f["name"] for f in s.formations]
    assert names == ["ring", "wide ring", "line", "north"]
    ring = s.formations[0]["points"]
    assert np.allclose(np.hypot(ring[:, 0], ring[:, 1]), 8.0) and np.allclose(ring[:, 2], 12.0)


def test_a_broken_show_raises_with_file_line_and_column(tmp_path):
    text = (EXAMPLES / "heading.toml").read_text().replace("radius = 8.0", "radius = -8.0", 1)
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    with pytest.raises(aeroswarm.ShowError) as e:
        aeroswarm.load_show(bad)
    d = e.value.diagnostics[0]
    line = next(i for i, l in enumerate(text.splitlines(), 1) if "radius = -8.0" in l)
    assert d["file"].endswith("bad.toml") and d["line"] == line and d["column"] > 0
    assert "formations[0].pattern" in d["key"]
    assert f"bad.toml:{line}:" in str(e.value)
    with pytest.raises(OSError):
        aeroswarm.load_show(tmp_path / "missing.toml")


def test_a_plan_is_certified_and_samples_as_the_cli_writes_it(tmp_path):
    plan = aeroswarm.plan_show(EXAMPLES / "heading.toml")
    c = plan.certificate
    assert c["certified"] and c["min_separation_m"] >= 1.5
    assert plan.certify()["min_separation_m"] == pytest.approx(c["min_separation_m"], abs=1e-9)
    s = aeroswarm.load_show(EXAMPLES / "heading.toml")
    assert np.allclose(plan.sample(0.0), s.start)
    # The same trajectories as `aeroswarm plan` writes (trajectories.csv at 5 Hz, 4 decimals).
    out = tmp_path / "cli"
    subprocess.run([str(REPO / "target/debug/aeroswarm"), "plan", str(EXAMPLES / "heading.toml"),
                    "--out", str(out), "--rate", "5"], check=True, capture_output=True)
    rows = np.loadtxt(out / "trajectories.csv", delimiter=",", skiprows=1)
    times = np.unique(rows[:, 1])
    pos = plan.positions(times)
    assert pos.shape == (len(times), 24, 3)
    for r in rows[:: 97]:
        k = np.searchsorted(times, r[1])
        assert np.allclose(pos[k, int(r[0])], r[2:5], atol=6e-5)
    p, v, a = plan.state(times[len(times) // 2])
    assert p.shape == v.shape == a.shape == (24, 3)
    assert plan.yaw(0.0).shape == (24,)
    # Written here, certified by the CLI.
    plan.write(tmp_path / "py", rate_hz=2.0)
    r = subprocess.run([str(REPO / "target/debug/aeroswarm"), "certify", str(tmp_path / "py")],
                       capture_output=True, text=True)
    assert r.returncode == 0 and "CERTIFIED" in r.stdout, r.stdout + r.stderr
    again = aeroswarm.open_plan(tmp_path / "py")
    assert again.certificate["certified"] and again.summary is None


def test_a_tampered_plan_folder_does_not_open(tmp_path):
    plan = aeroswarm.plan_show(EXAMPLES / "heading.toml")
    plan.write(tmp_path / "p")
    t = tmp_path / "p" / "trajectories.json"
    v = json.loads(t.read_text())
    v["drones"][0]["segments"][-1]["p1"][0] += 1.0
    t.write_text(json.dumps(v))
    with pytest.raises((aeroswarm.PlanError, ValueError)):
        aeroswarm.open_plan(tmp_path / "p")


def test_fleets_follow_velocity_set_points_and_report_collisions():
    f = aeroswarm.Fleets(2, 3, dt=0.05, max_speed=4.0, separation=1.0, neighbours=2)
    starts = np.array([[[0.0, 0, 10], [5, 0, 10], [10, 0, 10]], [[0.0, 0, 10], [0.5, 0, 10], [10, 0, 10]]])
    obs = f.reset(starts, starts.copy())
    assert obs.shape == (2, 3, f.obs_dim) and f.obs_dim == 6 + 6 * 2
    pos = f.positions
    # Fleet 1 starts with two drones 0.5 m apart: collided at once.
    act = np.zeros((2, 3, 3))
    act[:, :, 0] = 2.0
    for _ in range(60):
        obs, reward, collided, outside, closest, error = f.step(act)
    # The array handed out before the steps is the one they updated: no copies.
    assert np.shares_memory(f.positions, pos) and pos[0, 0, 0] > 5.0
    # 3 s at 2 m/s less what the 0.2 s first-order lag (and the 4 m/s² cap on it) loses.
    moved = f.positions[0, :, 0] - starts[0, :, 0]
    assert np.all((moved > 5.3) & (moved < 6.0)) and np.allclose(moved, moved[0])
    assert np.allclose(f.velocities[0, :, 0], 2.0, atol=1e-3)
    assert not collided[0] and collided[1] and closest[1] == pytest.approx(0.5)
    assert reward.shape == (2, 3) and (reward[1] < -9).any()
    with pytest.raises(ValueError, match="shape"):
        f.step(np.zeros((1, 3, 3)))
    with pytest.raises(ValueError, match="finite"):
        f.step(np.full((2, 3, 3), np.nan))


def test_allocation_matches_brute_force_and_cbba_agrees():
    rng = np.random.default_rng(7)
    robots = rng.uniform(0, 20, (3, 2))
    tasks = rng.uniform(0, 20, (4, 2))
    rewards = rng.uniform(10, 30, 4)
    routes, total = aeroswarm.allocate_optimal(robots, tasks, rewards)
    best = 0.0
    for perm in itertools.permutations(range(4), 3):
        gains = [max(rewards[t] - np.linalg.norm(robots[r] - tasks[t]), 0.0) for r, t in enumerate(perm)]
        best = max(best, sum(gains))
    assert total == pytest.approx(best)
    assert all(len(r) <= 1 for r in routes)
    routes_a, net = aeroswarm.auction(robots, tasks, rewards)
    assert sorted(t for r in routes_a for t in r) == sorted(set(t for r in routes_a for t in r))
    c = aeroswarm.cbba(robots, tasks, rewards, comm_range_m=100.0)
    assert c["converged"] and c["total"] <= best + 1e-9
    with pytest.raises(ValueError):
        aeroswarm.auction(robots, tasks, rewards[:2])


def test_the_assignment_is_the_brute_force_optimum_and_takes_spare_slots():
    rng = np.random.default_rng(2)
    drones = rng.uniform(-10, 10, (6, 3))
    slots = rng.uniform(-10, 10, (6, 3))
    slot, optimal = aeroswarm.assign(drones, slots)
    assert optimal and sorted(slot) == list(range(6))
    cost = lambda s: sum(np.sum((drones[i] - slots[j]) ** 2) for i, j in enumerate(s))  # noqa: E731
    assert cost(slot) == pytest.approx(min(cost(p) for p in itertools.permutations(range(6))))
    # More slots than drones: the cheapest ones are taken.
    extra = np.vstack([slots, drones + 0.01])
    slot, _ = aeroswarm.assign(drones, extra)
    assert list(slot) == list(range(6, 12))
    with pytest.raises(ValueError, match="slots"):
        aeroswarm.assign(drones, slots[:3])


def test_a_plan_flies_in_the_simulator_as_the_cli_flies_it(tmp_path):
    plan = aeroswarm.plan_show(EXAMPLES / "heading.toml")
    flight = plan.simulate(dynamics="quadrotor", controller="track", seed=0)
    t, pos = flight["times"], flight["positions"]
    assert pos.shape == (len(t), 24, 3) and flight["velocities"].shape == pos.shape
    assert flight["report"]["separation_kept"]
    assert np.nanmax(flight["metrics"]["formation_error_mean_m"]) < 0.5
    # The same flight as `aeroswarm sim DIR` of the written plan (same defaults, same seed).
    plan.write(tmp_path / "p")
    r = subprocess.run([str(REPO / "target/debug/aeroswarm"), "sim", str(tmp_path / "p"),
                        "--out", str(tmp_path / "s")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    cli = json.loads((tmp_path / "s" / "report.json").read_text())
    ours = flight["report"]["closest"]["distance_m"]
    assert ours == pytest.approx(cli["closest"]["distance_m"], abs=1e-9)
    rows = np.loadtxt(tmp_path / "s" / "states.csv", delimiter=",", skiprows=1)
    last = rows[rows[:, 1] == rows[:, 1].max()]
    assert np.allclose(pos[-1][last[:, 0].astype(int)], last[:, 2:5], atol=1e-3)
    with pytest.raises(ValueError, match="controller"):
        plan.simulate(controller="lqr")


@pytest.mark.parametrize("call, err", [
    (lambda p: p.simulate(dt=1e-9), "dt must be within"),
    (lambda p: p.simulate(duration_s=float("inf")), "duration_s"),
    (lambda p: p.simulate(duration_s=80000.0, dt=1e-4, rate_hz=1.0), "at most 1e10"),
    (lambda p: p.sample(float("nan")), "NaN"),
    (lambda p: p.positions(np.zeros(10**8)), "2e9 bytes"),
    (lambda p: p.write(""), "empty path"),
])
def test_hostile_plan_calls_are_refused_promptly(call, err):
    plan = aeroswarm.plan_show(EXAMPLES / "heading.toml")
    with pytest.raises(ValueError, match=err):
        call(plan)


def test_hostile_fleet_and_allocation_inputs_are_refused_without_changing_state():
    f = aeroswarm.Fleets(2, 3)
    s = np.zeros((2, 3, 3)); s[:, :, 0] = 2.0 * np.arange(3)
    f.reset(s, s)
    # Its own arrays as inputs: copied, not a borrow error.
    f.reset(f.positions, s)
    before = f.positions.copy()
    f.positions.flags.writeable = False
    with pytest.raises(ValueError, match="writeable"):
        f.step(np.ones((2, 3, 3)))
    f.positions.flags.writeable = True
    assert np.array_equal(f.positions, before)
    with pytest.raises(ValueError, match="MAX_COORDINATE_M"):
        f.reset(s + 1e300, s)
    with pytest.raises(ValueError, match="geofence"):
        aeroswarm.Fleets(1, 2, geofence=((1, 1, 1), (0, 0, 0)))
    with pytest.raises(ValueError, match="MAX_COORDINATE_M"):
        aeroswarm.assign(np.array([[0.0, 0, 0], [1e154, 0, 0]]), np.zeros((2, 3)))
    big = np.zeros((20000, 2))
    with pytest.raises(ValueError, match="split the instance"):
        aeroswarm.allocate_optimal(big, big, np.ones(20000))
