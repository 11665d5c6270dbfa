"""The viewer in a real browser: headless Debian Chromium driven by Playwright.

Usage: test_viewer.py PAGE DIR SOURCE ARTEFACTS
  PAGE       a viewer.html written by `aeroswarm view DIR --source SOURCE --out PAGE`
  DIR        the folder it was made from (trajectories.json, states.csv, certificate.json)
  SOURCE     plan | flown
  ARTEFACTS  where screenshots go

Expected values are computed here, independently of the page, from the folder's files: the
quintic blends of trajectories.json for the plan, linear interpolation of states.csv for a
flight, and a brute-force closest pair. Prints one line per check; exits 1 on the first failure.
"""

import csv
import json
import math
import os
import sys
import tempfile

from playwright.sync_api import sync_playwright

FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-quic",
]

checks = 0


def check(cond, what):
    global checks
    if not cond:
        print(f"FAIL: {what}")
        sys.exit(1)
    checks += 1
    print(f"ok: {what}")


def plan_positions(traj, t):
    out = []
    for d in traj["drones"]:
        segs = d["segments"]
        i = 0
        while i < len(segs) - 1 and segs[i]["t0"] + segs[i]["duration_s"] < t:
            i += 1
        s = segs[i]
        u = min(max((t - s["t0"]) / s["duration_s"], 0.0), 1.0)
        b = u**3 * (10 - 15 * u + 6 * u * u)
        if "turn" in s:
            out.append(turned(s, b))
        else:
            out.append([s["p0"][a] + (s["p1"][a] - s["p0"][a]) * b for a in range(3)])
    return out


def rotate(v, k, th):
    # Rodrigues: v cos θ + (k × v) sin θ + k (k · v)(1 − cos θ).
    c, s = math.cos(th), math.sin(th)
    kv = sum(k[a] * v[a] for a in range(3))
    kx = [k[1] * v[2] - k[2] * v[1], k[2] * v[0] - k[0] * v[2], k[0] * v[1] - k[1] * v[0]]
    return [v[a] * c + kx[a] * s + k[a] * kv * (1 - c) for a in range(3)]


def turned(s, b):
    # docs/trajectory-format.md: the start's offset from the axis turned by angle·b about it,
    # plus the translation (what takes the fully turned start to p1) times b.
    c, k, th = s["turn"]["centre"], s["turn"]["axis"], s["turn"]["angle_rad"]
    r = [s["p0"][a] - c[a] for a in range(3)]
    end = rotate(r, k, th)
    move = [s["p1"][a] - c[a] - end[a] for a in range(3)]
    now = rotate(r, k, th * b)
    return [c[a] + now[a] + move[a] * b for a in range(3)]


def read_states(path, n):
    frames = {}
    with open(path) as f:
        for row in csv.DictReader(f):
            t = float(row["t"])
            frames.setdefault(t, [None] * n)[int(row["drone"])] = [
                float(row["x"]),
                float(row["y"]),
                float(row["z"]),
            ]
    times = sorted(frames)
    return times, [frames[t] for t in times]


def flown_positions(times, frames, t):
    k = max(i for i, tt in enumerate(times) if tt <= t + 1e-12)
    k1 = min(k + 1, len(times) - 1)
    w = 0.0 if k1 == k else (t - times[k]) / (times[k1] - times[k])
    return [
        [a + (b - a) * w for a, b in zip(frames[k][d], frames[k1][d])]
        for d in range(len(frames[k]))
    ]


def light_at(keys, t):
    """A light track's colour at t (lights.json's rule; off shown as the viewer's dim grey)."""
    i = 0
    while i < len(keys) and keys[i]["t"] <= t:
        i += 1
    if i == 0:
        return [70, 70, 78]
    k = keys[i - 1]
    c = list(k["rgb"])
    if k["fade"] and i < len(keys) and keys[i]["t"] > k["t"]:
        w = min(1.0, max(0.0, (t - k["t"]) / (keys[i]["t"] - k["t"])))
        c = [math.floor(a + (b - a) * w + 0.5) for a, b in zip(k["rgb"], keys[i]["rgb"])]
    return [70, 70, 78] if c == [0, 0, 0] else c


def clearance(a, b, sep):
    """The pair's clearance in the show's separation (an ellipsoid H across, V tall)."""
    h, v = sep["horizontal_m"], sep["vertical_m"]
    dx, dy, dz = (a[k] - b[k] for k in range(3))
    return math.sqrt((dx * dx + dy * dy) / (h * h) + dz * dz / (v * v))


def pair_separation(sep, vehicles, i, j):
    """The separation drones i and j keep: the show's, or in a mixed fleet the larger of their
    two types' on each axis."""
    if not vehicles:
        return sep
    a, b = (vehicles["types"][vehicles["of_drone"][k]]["separation"] for k in (i, j))
    return {"horizontal_m": max(a["horizontal_m"], b["horizontal_m"]),
            "vertical_m": max(a["vertical_m"], b["vertical_m"])}


def closest(points, ground, sep, vehicles=None):
    """(clearance, pair, centre distance) of the pair with the smallest clearance."""
    best = (math.inf, None, math.inf)
    for i in range(len(points)):
        for j in range(i + 1, len(points)):
            if ground is not None and (points[i][2] <= ground + 0.05 or points[j][2] <= ground + 0.05):
                continue
            c = clearance(points[i], points[j], pair_separation(sep, vehicles, i, j))
            if c < best[0]:
                best = (c, (i, j), math.dist(points[i], points[j]))
    return best


def main():
    page_path, folder, source, artefacts = sys.argv[1:5]
    os.makedirs(artefacts, exist_ok=True)
    with open(os.path.join(folder, "trajectories.json")) as f:
        traj = json.load(f)
    with open(os.path.join(folder, "plan.json")) as f:
        plan = json.load(f)
    n = len(traj["drones"])
    ground = plan.get("ground_z_m")
    sep = traj["limits"]["separation"]
    vehicles = traj["limits"].get("vehicles")
    if source == "flown":
        times, frames = read_states(os.path.join(folder, "states.csv"), n)
        expect = lambda t: flown_positions(times, frames, t)  # noqa: E731
        tol = 0.01  # 16-bit key frames over the show's box
    else:
        expect = lambda t: plan_positions(traj, t)  # noqa: E731
        tol = 2e-3  # float32 in the page

    errors = []
    with sync_playwright() as p, tempfile.TemporaryDirectory() as profile:
        ctx = p.chromium.launch_persistent_context(
            profile, executable_path="/usr/bin/chromium", args=FLAGS, headless=True,
            viewport={"width": 1200, "height": 800},
        )
        page = ctx.new_page()
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: errors.append(str(e)))
        # Nothing may leave the machine: the page must not fetch anything.
        fetched = []
        page.on("request", lambda r: fetched.append(r.url) if not r.url.startswith(("file:", "data:")) else None)
        page.goto("file://" + os.path.abspath(page_path))
        page.wait_for_function("window.__aeroswarm && window.__aeroswarm.ready", timeout=30000)
        check(page.evaluate("window.__aeroswarm.drones") == n, f"the page holds {n} drones")

        names = page.locator("#names span").all_inner_texts()
        check(names == [ph["name"] for ph in plan["phases"]], f"timeline names {names}")

        lit = page.evaluate("window.__aeroswarm.litPixels()")
        check(lit > 50, f"the 3D view is not blank ({lit} lit pixels)")
        page.screenshot(path=os.path.join(artefacts, f"viewer-{source}-start.png"))

        # Scrub with the real timeline control, then read back what the page drew.
        duration = traj["duration_s"]
        for frac in (0.37, 0.71):
            t = round(duration * frac, 2)
            page.locator("#timeline").fill(str(t))
            got_t = page.evaluate("window.__aeroswarm.time()")
            check(abs(got_t - t) < 1e-6, f"scrubbed to t = {t} (page says {got_t})")
            got = page.evaluate("window.__aeroswarm.positions()")
            want = expect(t)
            err = max(abs(got[3 * d + a] - want[d][a]) for d in range(n) for a in range(3))
            check(err < tol, f"positions at t = {t} match the {source} within {err:.2e} m (< {tol})")
            page.screenshot(path=os.path.join(artefacts, f"viewer-{source}-t{t}.png"))

        # Click the lowest point of the separation curve: it must select the closest pair.
        if source == "flown":
            best = (math.inf, None, None, None)
            for tt, fr in zip(times, frames):
                c, pair, d = closest(fr, ground, sep, vehicles)
                if c < best[0] - 1e-12:
                    best = (c, pair, tt, d)
            want_c, want_pair, want_t, want_d = best
        else:
            with open(os.path.join(folder, "certificate.json")) as f:
                cert = json.load(f)
            want_pair = tuple(sorted(cert["closest_pair"]))
            want_t = cert["closest_time_s"]
            want_d = cert["min_separation_m"]
            want_c = cert["min_clearance"]
        i = page.evaluate("window.__aeroswarm.lowest()")
        x, y = page.evaluate(f"window.__aeroswarm.curveXY({i})")
        page.mouse.click(x, y)
        sel = page.evaluate("window.__aeroswarm.selected()")
        check(sel is not None and tuple(sel) == want_pair, f"clicking the lowest point selects pair {want_pair} (got {sel})")
        got_t = page.evaluate("window.__aeroswarm.time()")
        check(abs(got_t - want_t) < 0.051, f"and jumps to t = {want_t:.2f} s (got {got_t:.2f})")
        pick = page.locator("#pick").inner_text()
        check(f"{want_d:.3f}" in pick, f"the panel names the distance: {pick!r}")
        color = page.evaluate("window.__aeroswarm.pairColor()")
        inside = want_c < 1.0
        check(color == ("red" if inside else "yellow"),
              f"the pair is drawn {color}: clearance {want_c:.3f} is {'inside' if inside else 'outside'} the separation")
        check(("INSIDE THE SEPARATION" in pick) == inside, f"the panel says whether it is inside: {pick!r}")
        page.screenshot(path=os.path.join(artefacts, f"viewer-{source}-closest.png"))

        # Play advances time; pause stops it.
        page.locator("#timeline").fill("0")
        page.locator("#play").click()
        page.wait_for_timeout(600)
        page.locator("#play").click()
        t1 = page.evaluate("window.__aeroswarm.time()")
        page.wait_for_timeout(300)
        t2 = page.evaluate("window.__aeroswarm.time()")
        check(0.2 < t1 < 5 and t1 == t2, f"play advanced to {t1:.2f} s and pause held it")

        # Light tracks: the page shows what lights.json says, by the same rule evaluated here
        # (off drawn dim grey).
        lights_path = os.path.join(folder, "lights.json")
        if os.path.exists(lights_path):
            tracks = json.load(open(lights_path))["drones"]
            for t in [0.0, 3.3, 7.7, 12.1, 14.2, 15.0, 20.5, 29.9, 41.2]:
                page.evaluate(f"window.__aeroswarm.seek({t})")
                shown = page.evaluate("window.__aeroswarm.colors()")
                want = [c for keys in tracks for c in light_at(keys, t)]
                bad = [d for d in range(len(tracks)) if shown[3 * d:3 * d + 3] != want[3 * d:3 * d + 3]]
                check(not bad, f"t = {t} s: every drone shows its light track's colour (wrong: {bad[:5]})")

        # Headings: the page's ticks face each drone's planned yaw (trajectories.json's blends).
        if traj["drones"][0].get("yaw"):
            def yaw_at(track, t):
                s = next((s for s in track if s["t0"] + s["duration_s"] >= t), track[-1])
                u = max(0.0, min(1.0, (t - s["t0"]) / s["duration_s"]))
                return s["y0"] + (s["y1"] - s["y0"]) * u ** 3 * (10 - 15 * u + 6 * u * u)
            for t in (0.0, round(duration * 0.3, 2), round(duration * 0.55, 2)):
                page.evaluate(f"window.__aeroswarm.seek({t})")
                got = page.evaluate("window.__aeroswarm.headings()")
                err = max(abs(g - yaw_at(d["yaw"], t)) for g, d in zip(got, traj["drones"]))
                check(err < 2e-3, f"t = {t} s: every drone's heading tick faces its planned yaw ({err:.1e} rad)")
        else:
            check(page.evaluate("window.__aeroswarm.headings()") is None, "no headings drawn without them")
        # No-fly volumes: drawn as wire frames, and they light pixels of their own.
        volumes = traj["limits"].get("no_fly")
        edges = page.evaluate("window.__aeroswarm.volumeEdges()")
        if volumes:
            check(edges >= 12 * len(volumes["volumes"]) // 2, f"{len(volumes['volumes'])} no-fly volumes drawn ({edges} edges)")
        else:
            check(edges == 0, "no volumes drawn without them")

        # A mixed fleet: each drone at its type's dot size, the legend counts the types, and
        # coloured by type every drone of a type shows one colour, each type its own.
        if vehicles:
            of = vehicles["of_drone"]
            check(page.evaluate("window.__aeroswarm.types()") == of, "the page knows each drone's type")
            radii = [t["body_radius_m"] for t in vehicles["types"]]
            small = min(r for r in radii if r > 0)
            sizes = page.evaluate("window.__aeroswarm.sizes()")
            want_sizes = [min(6.0, max(1.0, radii[t] / small)) for t in of]
            check(max(abs(a - b) for a, b in zip(sizes, want_sizes)) < 1e-6,
                  "each drone is drawn at its type's size (body radius against the smallest)")
            legend = page.locator("#types .type").all_inner_texts()
            want_legend = [f"{t['name']} × {of.count(k)}" for k, t in enumerate(vehicles["types"])]
            check([x.strip() for x in legend] == want_legend, f"the legend lists {want_legend} (got {legend})")
            page.evaluate("window.__aeroswarm.colorByType(true)")
            shown = page.evaluate("window.__aeroswarm.colors()")
            by_type = {}
            for d, t in enumerate(of):
                by_type.setdefault(t, set()).add(tuple(shown[3 * d:3 * d + 3]))
            check(all(len(c) == 1 for c in by_type.values()), "coloured by type: one colour per type")
            check(len({next(iter(c)) for c in by_type.values()}) == len(by_type), "and each type its own")
            page.screenshot(path=os.path.join(artefacts, f"viewer-{source}-types.png"))
            page.evaluate("window.__aeroswarm.colorByType(false)")
        else:
            check(page.evaluate("window.__aeroswarm.types()") is None, "no types without a mixed fleet")
            check(page.locator("#types").is_hidden(), "and no type legend")

        page.locator("#trails").check()
        lit_trails = page.evaluate("window.__aeroswarm.litPixels()")
        check(lit_trails > 50, f"trails on: still drawing ({lit_trails} lit pixels)")

        ctx.close()
    check(not errors, f"no console errors ({errors[:3]})")
    check(not fetched, f"no network requests ({fetched[:3]})")
    print(f"viewer ({source}): {checks} checks passed")


if __name__ == "__main__":
    main()
