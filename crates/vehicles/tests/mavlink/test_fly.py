"""aeroswarm fly against a fake pymavlink fleet on loopback.

Usage: test_fly.py AEROSWARM PLAN_DIR WORK_DIR
Flies the plan (20 drones, 5x faster than real time) with one vehicle going silent and two
reporting GPS fixes only (GLOBAL_POSITION_INT), checks that every set-point lies on its drone's
certified trajectory in NED and carries velocity and acceleration feed-forward, that mode and
arm were commanded and reported back, that the GPS-only drones were tracked, that the silent
vehicle was landed by policy and shown so in the live status table, then uploads missions and
checks the items against the plan. Prints one line per check; exits 1 on the first failure.
"""
import json
import math
import os
import signal
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
checks = 0


# Show seconds per wall second, and set-points per second (aeroswarm fly's default rate).
SPEEDUP = 5
RATE_HZ = 10.0

def check(cond, what):
    global checks
    if not cond:
        print(f"FAIL: {what}")
        sys.exit(1)
    checks += 1
    print(f"ok: {what}")


def blend(seg, t):
    u = min(max((t - seg["t0"]) / seg["duration_s"], 0.0), 1.0)
    return u ** 3 * (10 - 15 * u + 6 * u * u)


def plan_ned(drone, t):
    segs = drone["segments"]
    i = 0
    while i < len(segs) - 1 and segs[i]["t0"] + segs[i]["duration_s"] < t:
        i += 1
    s = segs[i]
    b = blend(s, t)
    e = [s["p0"][a] + (s["p1"][a] - s["p0"][a]) * b for a in range(3)]
    return [e[1], e[0], -e[2]]  # ENU -> NED


def seg_dist(p, a, b):
    ab = [y - x for x, y in zip(a, b)]
    ap = [y - x for x, y in zip(a, p)]
    L = sum(v * v for v in ab)
    u = 0.0 if L == 0 else max(0.0, min(1.0, sum(x * y for x, y in zip(ab, ap)) / L))
    return math.dist(p, [x + u * y for x, y in zip(a, ab)])


def path_dist(p, curves):
    """Distance from p to the nearest of the sampled curves, as polylines."""
    best = math.inf
    for c in curves:
        i = min(range(len(c)), key=lambda k: (c[k][0] - p[0]) ** 2 + (c[k][1] - p[1]) ** 2 + (c[k][2] - p[2]) ** 2)
        for j in (i - 1, i):
            if 0 <= j < len(c) - 1:
                best = min(best, seg_dist(p, c[j], c[j + 1]))
        best = min(best, math.dist(p, c[i]))
    return best


def fleet(bin_, plan_dir, work, n, base, extra, silent=None, fake_extra=()):
    log = os.path.join(work, f"fake-{base}.json")
    cmd = [sys.executable, os.path.join(HERE, "fake_vehicle.py"), "--ports", f"{base}-{base + n - 1}", "--log", log]
    if silent:
        cmd += ["--silent", silent]
    cmd += list(fake_extra)
    fake = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    fake.stdout.readline()  # "ready"
    links = ",".join(f"udpout:127.0.0.1:{p}" for p in range(base, base + n))
    run = subprocess.run([bin_, "fly", plan_dir, "--mavlink", links] + extra, capture_output=True, text=True, timeout=120)
    time.sleep(0.3)
    fake.terminate()
    fake.wait(timeout=10)
    with open(log) as f:
        return run, json.load(f)


def main():
    bin_, plan_dir, work = sys.argv[1:4]
    os.makedirs(work, exist_ok=True)
    with open(os.path.join(plan_dir, "trajectories.json")) as f:
        traj = json.load(f)
    drones = traj["drones"]
    n = len(drones)
    duration = traj["duration_s"]
    samples = [[[plan_ned(d, k * duration / 2000) for k in range(2001)]] for d in drones]

    lat0, lon0, alt0 = 47.3977, 8.5456, 488.0
    origin = f"{lat0},{lon0},{alt0}"
    gps = [3, 12]
    run, log = fleet(bin_, plan_dir, work, n, 14600,
                     ["--speedup", str(SPEEDUP), "--policy", "land", "--silence", "1.0", "--max-deviation", "5",
                      "--origin", origin, "--status", "table"],
                     silent="7:3.0", fake_extra=["--global", ",".join(map(str, gps)), "--origin", origin])
    # Drone 7 went silent and was handled by the policy: the flight ran, but not every vehicle
    # flew the show, so the exit code says so (5) and the summary names the vehicle.
    check(run.returncode == 5, f"aeroswarm fly exits 5 when a vehicle was lost (got {run.returncode}: {run.stderr[-300:]})")
    check("1 of 20 vehicles did not fly the show to its end: drone 7" in run.stderr,
          f"the summary names the lost vehicle ({run.stderr[-300:]})")
    check("flew 19 of 20 drones to the end" in run.stdout, f"the last line counts the drones that flew ({run.stdout[-200:]})")
    fly = json.load(open(os.path.join(plan_dir, "fly.json")))
    report = fly["drones"]
    # The live table: printed every second; its last drawing lists drone 7 first, landed.
    tables = [t for t in run.stderr.split("\n\n") if "link:sys" in t]
    check(len(tables) >= 5, f"the status table was drawn every second ({len(tables)} times)")
    last = tables[-1].strip().splitlines()
    check(last[0].startswith("t =") and f"{n} drones: {n - 1} flying, 1 handled by policy" in last[0],
          f"the last table's summary counts the landed drone ({last[0]})")
    rows = {int(l.split()[0]): l for l in last[2:] if l.split()[0].isdigit()}
    check(len(rows) == n and last[2].split()[0] == "7" and " land " in last[2] and "no telemetry" in last[2],
          f"drone 7 heads the table, landed for its silence ({last[2]})")
    check(all(" yes " in rows[i] and " offboard " in rows[i] for i in rows if i != 7),
          "the table shows every flying drone armed in offboard mode")
    check(all((" gps " in rows[i]) == (i in gps) for i in rows if i != 7),
          "the table names the GPS-only drones' position source")
    for i in gps:
        r = report[i]
        check(r["global_positions"] > 20 and r["local_positions"] == 0 and r["position_source"] == "global"
              and r["state"] == "Flying",
              f"drone {i} (GLOBAL_POSITION_INT only): {r['global_positions']} fixes placed, flew the whole show")
    check(all(report[i]["armed"] is True and report[i]["mode"] == "offboard" for i in range(n) if i != 7),
          "fly.json: every vehicle's heartbeat reported armed and offboard")
    check(all(v["refused_modes"] == 0 for v in log),
          "no offboard switch was refused: each came after more than a second of set-points (PX4's rule)")
    check(not any("heartbeat names" in e or "GLOBAL_POSITION_INT only" in e for e in fly["events"]),
          "no firmware or placement warnings")
    # After the silent drone is taken out, the others fly the certified gap-fill: a set-point
    # lies on the original trajectory or on the replanned one.
    check("replanned" in fly and any("gap-fill replan certified" in e for e in fly["events"]),
          f"a certified gap-fill replan took over ({fly.get('events')})")
    with open(os.path.join(plan_dir, fly["replanned"]["file"])) as f:
        new = json.load(f)
    ids = fly["replanned"]["original_ids"]
    check(7 not in ids and len(ids) == n - 1, "the gap-fill flies everyone but drone 7")
    for k, o in enumerate(ids):
        samples[o].append([plan_ned(new["drones"][k], j * new["duration_s"] / 2000) for j in range(2001)])
    for i, v in enumerate(log):
        sps = v["setpoints"]
        if i == 7:
            continue
        check(len(sps) > 40, f"drone {i}: {len(sps)} set-points received")
        worst = 0.0
        for sp in sps:
            if sp["type_mask"] & 0b111:
                continue
            worst = max(worst, path_dist(sp["ned"], samples[i]))
        check(worst < 0.01, f"drone {i}: every set-point on its certified trajectory (or the gap-fill's) in NED (worst {worst:.4f} m)")
        moving = [sp for sp in sps if any(abs(x) > 1e-3 for x in sp["vel"])]
        check(moving and all(sp["frame"] == 1 for sp in sps), f"drone {i}: velocity feed-forward, LOCAL_NED frame")
        end = sps[-1]["ned"]
        k = ids.index(i)
        last = plan_ned(new["drones"][k], new["duration_s"])
        check(math.dist(end, last) < 0.1, f"drone {i}: ends at its slot of the replanned show")
        modes = [c for c in v["commands"] if c["command"] == 176]
        arms = [c for c in v["commands"] if c["command"] == 400]
        check(modes and modes[0]["params"][1] == 6.0 and arms and arms[0]["params"][0] == 1.0,
              f"drone {i}: offboard mode (PX4 main mode 6) and arm commanded")
        check(report[i]["state"] == "Flying", f"drone {i}: flew the whole show")
    lands = [c for c in log[7]["commands"] if c["command"] == 21]
    check(lands, "drone 7 (silent) was commanded to land")
    st = report[7]["state"]
    check(isinstance(st, dict) and st["Handled"]["policy"] == "land" and "no telemetry" in st["Handled"]["reason"],
          f"fly.json: drone 7 handled by policy for its silence ({st})")
    worst = max(d["max_deviation_m"] for k, d in enumerate(report) if k != 7)
    # Telemetry runs up to a set-point behind: 1/rate wall seconds, `speedup` times that in show
    # time, at up to the plan's top speed; half again for telemetry jitter on a busy machine.
    dt = duration / 2000
    vmax = max(math.dist(a[j], a[j + 1]) / dt for per in samples for a in per for j in range(len(a) - 1))
    bound = 1.5 * vmax * SPEEDUP / RATE_HZ + 0.2
    check(worst < bound, f"the others tracked within {worst:.2f} m of the plan (bound {bound:.2f} m: a set-point "
                         f"behind at {SPEEDUP}x speed and {vmax:.2f} m/s)")

    # A fleet file: two links of 10 vehicles each, system ids 1-10 on both (each link its own id
    # space); drones 0 and 11 have their LOCAL_NED origin away from the show's.
    per = n // 2
    offsets = {0: [5.0, -3.0, 0.0], 11: [-2.5, 4.0, 0.5]}
    vehicles = []
    for d in range(n):
        v = {"link": d // per, "system_id": d % per + 1}
        if d in offsets:
            v["local_origin"] = offsets[d]
        vehicles.append(v)
    fleet_file = os.path.join(work, "fleet.json")
    with open(fleet_file, "w") as f:
        json.dump({"links": ["udpout:127.0.0.1:14700", "udpout:127.0.0.1:14701"], "vehicles": vehicles}, f)
    log_path = os.path.join(work, "fake-fleet.json")
    fake = subprocess.Popen([sys.executable, os.path.join(HERE, "fake_vehicle.py"), "--ports", "14700-14701",
                             "--per-port", str(per), "--log", log_path], stdout=subprocess.PIPE, text=True)
    fake.stdout.readline()
    run = subprocess.run([bin_, "fly", plan_dir, "--fleet", fleet_file, "--speedup", str(SPEEDUP), "--status", "off"],
                         capture_output=True, text=True, timeout=120)
    time.sleep(0.3)
    fake.terminate()
    fake.wait(timeout=10)
    log = json.load(open(log_path))
    check(run.returncode == 0, f"fleet file: aeroswarm fly exits 0 ({run.stderr[-300:] if run.returncode else ''})")
    check([(v["port"], v["system_id"]) for v in log] == [(14700 + d // per, d % per + 1) for d in range(n)],
          "fleet file: 20 vehicles on 2 links, system ids 1-10 on each")
    # One ground-station HEARTBEAT per link and second (plus the lead-in's), not one per vehicle.
    beats = {v["port"]: v["station_heartbeats"] for v in log}
    run_s = max(v["run_s"] for v in log)
    check(all(0 < b <= 1.5 * run_s + 40 for b in beats.values()) and len(beats) == 2,
          f"fleet file: station heartbeats per link {beats} in {run_s:.0f} s, not {per} per second")
    fly = json.load(open(os.path.join(plan_dir, "fly.json")))
    plain = [[plan_ned(d, k * duration / 2000) for k in range(2001)] for d in drones]
    worst_sp = 0.0
    for i, v in enumerate(log):
        off = offsets.get(i, [0.0, 0.0, 0.0])
        off_ned = [off[1], off[0], -off[2]]
        sps = [sp for sp in v["setpoints"] if not sp["type_mask"] & 0b111]
        check(len(sps) > 40, f"fleet file: drone {i} (link {i // per}, system id {i % per + 1}) got {len(sps)} set-points")
        worst_sp = max([worst_sp] + [path_dist([a + b for a, b in zip(sp["ned"], off_ned)], [plain[i]]) for sp in sps])
    check(worst_sp < 0.01, f"fleet file: every set-point, shifted by the vehicle's local origin, on its trajectory "
                           f"(worst {worst_sp:.4f} m)")
    raw0 = max(path_dist(sp["ned"], [plain[0]]) for sp in log[0]["setpoints"])
    check(raw0 > 4.0, f"fleet file: drone 0's set-points are in its own frame, {raw0:.1f} m from the show's")
    check(all(r["state"] == "Flying" for r in fly["drones"]), "fleet file: every drone flew the whole show")
    worst = max(r["max_deviation_m"] for r in fly["drones"])
    check(worst < bound, f"fleet file: tracked within {worst:.2f} m (telemetry shifted back by the local origin)")

    # Missions: the plan as waypoints, placed at the origin, through the mission protocol.
    run, log = fleet(bin_, plan_dir, work, n, 14650, ["--mission", "--origin", f"{lat0},{lon0},{alt0}"])
    check(run.returncode == 0, f"mission upload exits 0 ({run.stderr[-300:]})")
    R = 6378137.0
    for i, v in enumerate(log):
        check(v["mission_acked"], f"drone {i}: mission accepted ({len(v['mission'])} items)")
        ends = []
        segs = drones[i]["segments"]
        k = 0
        while k < len(segs):
            j = k + 1
            while j < len(segs) and segs[j]["p0"] == segs[j]["p1"]:
                j += 1
            ends.append(segs[k]["p1"])
            k = j
        check(len(ends) == len(v["mission"]), f"drone {i}: one waypoint per move ({len(ends)})")
        bad = []
        for e, it in zip(ends, v["mission"]):
            # Flat-earth check, good to millimetres over a few tens of metres.
            lat = lat0 + math.degrees(e[1] / R)
            lon = lon0 + math.degrees(e[0] / (R * math.cos(math.radians(lat0))))
            if not (abs(it["lat"] - lat) < 2e-6 and abs(it["lon"] - lon) < 3e-6 and abs(it["alt"] - e[2]) < 0.01):
                bad.append((it, (lat, lon, e[2])))
        check(not bad, f"drone {i}: every mission item matches the plan ({bad[:1]})")
    # ArduCopter: GUIDED, armed, then MAV_CMD_NAV_TAKEOFF to the first altitude, or it ignores
    # every position target (the fake follows ArduCopter's rule).
    run, log = fleet(bin_, plan_dir, work, n, 14850, ["--autopilot", "ardupilot", "--speedup", str(SPEEDUP),
                                                      "--status", "off"],
                     fake_extra=["--autopilot", "ardupilot"])
    check(run.returncode == 0, f"ArduPilot: aeroswarm fly exits 0 ({run.stderr[-300:] if run.returncode else ''})")
    for i, v in enumerate(log):
        takeoffs = [c for c in v["commands"] if c["command"] == 22]
        want = -plan_ned(drones[i], 0.0)[2]
        check(v["mode"] == 4 and v["armed"] and v["taken_off"], f"ArduPilot drone {i}: GUIDED, armed, taken off")
        check(len(takeoffs) == 1 and abs(takeoffs[0]["param7"] - want) < 1e-3,
              f"ArduPilot drone {i}: one takeoff to its first altitude {want:.2f} m "
              f"({[round(c['param7'], 2) for c in takeoffs]})")
    fly = json.load(open(os.path.join(plan_dir, "fly.json")))
    check(all(r["state"] == "Flying" for r in fly["drones"]), "ArduPilot: every drone flew the whole show")
    print(f"ardupilot: {sum(v['ignored_setpoints'] for v in log)} set-points before the takeoff ignored, as ArduCopter does")

    # Ctrl-C mid-show: every vehicle still flying is told to land (the policy), the flight ends
    # within the linger, exits 5 and says it was aborted.
    log_path = os.path.join(work, "fake-abort.json")
    fake = subprocess.Popen([sys.executable, os.path.join(HERE, "fake_vehicle.py"), "--ports", "14800-14819",
                             "--log", log_path], stdout=subprocess.PIPE, text=True)
    fake.stdout.readline()
    links = ",".join(f"udpout:127.0.0.1:{p}" for p in range(14800, 14820))
    proc = subprocess.Popen([bin_, "fly", plan_dir, "--mavlink", links, "--policy", "land", "--status", "off"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)
    asked = time.time()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    took = time.time() - asked
    time.sleep(0.3)
    fake.terminate()
    fake.wait(timeout=10)
    log = json.load(open(log_path))
    check(proc.returncode == 5, f"Ctrl-C: aeroswarm fly exits 5 (got {proc.returncode}: {err[-300:]})")
    check("aborted by the operator" in err and "20 of 20 vehicles did not fly the show" in err,
          f"Ctrl-C: the summary says every vehicle was aborted ({err[-200:]})")
    check(took < 10.0, f"Ctrl-C: the flight ended {took:.1f} s after the signal")
    check(all(v["landing"] for v in log), f"Ctrl-C: every vehicle was told to land "
                                          f"({sum(v['landing'] for v in log)} of {len(log)})")
    print(f"mavlink: {checks} checks passed")


if __name__ == "__main__":
    main()
