//! End-to-end tests: run the `aeroswarm` binary as a user would.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_aeroswarm"))
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn run(args: &[&str]) -> Output {
    bin()
        .args(args)
        .current_dir(repo())
        .output()
        .expect("run aeroswarm")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Reads a JSON output file.
fn json(path: &Path) -> serde_json::Value {
    let t = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&t).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Whether a `report.json` failure says the gap-fill replanned and certified (the typed
/// outcome: a replan that did not certify has `certified: false` and its violations).
fn gapfill_certified(failure: &serde_json::Value) -> bool {
    let g = &failure["gapfill"];
    g["outcome"] == "replanned" && g["certified"] == true && g["violations"] == 0
}

/// Plans `show` into `out` at `rate` Hz and asserts that it succeeded.
fn plan_ok(show: &str, out: &Path, rate: &str) -> Output {
    let o = run(&["plan", show, "--out", out.to_str().unwrap(), "--rate", rate]);
    assert!(
        o.status.success(),
        "{show}: {}{}",
        text(&o.stdout),
        text(&o.stderr)
    );
    o
}

/// `show` planned into `dir/plan` (at 5 Hz) and exported as `dir/show.skyc`: the plan folder
/// and the archive.
fn plan_and_skyc(show: &str, dir: &Path) -> (PathBuf, PathBuf) {
    let plan = dir.join("plan");
    plan_ok(show, &plan, "5");
    let skyc = dir.join("show.skyc");
    let o = run(&[
        "export",
        plan.to_str().unwrap(),
        "--skyc",
        skyc.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{show}: {}", text(&o.stderr));
    (plan, skyc)
}

/// Moves drone 1's last segment onto drone 0's final position in a `trajectories.json`
/// value: a collision made by hand (the coefficients of the moved segments are left stale).
fn collide_drone_1_with_drone_0(v: &mut serde_json::Value) -> usize {
    let last0 = v["drones"][0]["segments"]
        .as_array()
        .unwrap()
        .last()
        .unwrap()["p1"]
        .clone();
    let segs1 = v["drones"][1]["segments"].as_array_mut().unwrap();
    let n = segs1.len();
    segs1[n - 1]["p1"] = last0.clone();
    segs1[n - 1]["p0"] = last0.clone();
    segs1[n - 2]["p1"] = last0;
    n
}

#[test]
fn patterns_lists_every_kind_with_parameters() {
    let o = run(&["patterns"]);
    assert!(o.status.success());
    let out = text(&o.stdout);
    for k in [
        "line",
        "wedge",
        "triangle",
        "circle",
        "polygon",
        "star",
        "grid",
        "rectangle",
        "heart",
        "sphere",
        "helix",
        "cube",
        "box",
        "text",
        "logo",
        "svg",
        "points",
        "union",
        "stack",
    ] {
        assert!(out.lines().any(|l| l.starts_with(k)), "missing {k}");
    }
    assert!(out.contains("inner_ratio") && out.contains("translate"));
    let o = run(&["patterns", "hart"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("heart"));
}

#[test]
fn pattern_writes_exactly_n_points_as_csv_and_json() {
    let o = run(&["pattern", "circle", "--drones", "7", "--set", "radius=3"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    let mut lines = out.lines();
    assert_eq!(lines.next(), Some("x,y,z"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 7);
    for r in rows {
        assert!(((r[0] * r[0] + r[1] * r[1]).sqrt() - 3.0).abs() < 1e-9);
    }
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("t.json");
    let o = run(&[
        "pattern",
        "text",
        "-n",
        "40",
        "--set",
        "text=HI",
        "--set",
        "height=4",
        "--format",
        "json",
        "--out",
        f.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&f).unwrap()).unwrap();
    assert_eq!(v["points"].as_array().unwrap().len(), 40);
    assert!(v["min_spacing_m"].as_f64().unwrap() > 0.1);
}

#[test]
fn bad_pattern_input_exits_1_and_usage_errors_exit_2() {
    let cases: &[(&[&str], &str)] = &[
        (
            &["pattern", "circle", "-n", "5", "--set", "radus=3"],
            "unknown field `radus`",
        ),
        (&["pattern", "hart", "-n", "5"], "unknown variant `hart`"),
        (
            &["pattern", "circle", "-n", "5", "--set", "radius=-1"],
            "`radius`: must be greater than zero",
        ),
        (
            &["pattern", "circle", "-n", "5", "--set", "radius=nan"],
            "`radius`: must be a finite number",
        ),
        (
            &["pattern", "circle", "-n", "5", "--set", "radius"],
            "expected KEY=VALUE",
        ),
        (
            &["pattern", "logo", "-n", "5", "--set", "image=missing.png"],
            "not found",
        ),
        (
            &["pattern", "text", "-n", "5", "--set", "text=é"],
            "not in font",
        ),
    ];
    for (args, says) in cases {
        let o = run(args);
        assert_eq!(o.status.code(), Some(1), "{args:?}");
        assert!(
            text(&o.stderr).contains(says),
            "{args:?}: {}",
            text(&o.stderr)
        );
    }
    let o = run(&["pattern", "circle"]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "missing --drones is a usage error"
    );
    let o = run(&["plan", "--help"]);
    assert!(o.status.success() && text(&o.stdout).contains("--rate"));
}

#[test]
fn every_example_validates() {
    for e in [
        "examples/seed-demo.toml",
        "examples/show-500.toml",
        "examples/show-5000.toml",
    ] {
        let o = run(&["validate", e]);
        assert!(o.status.success(), "{e}: {}", text(&o.stderr));
        assert!(text(&o.stdout).contains("valid"));
    }
}

#[test]
fn invalid_show_reports_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.toml");
    let src = std::fs::read_to_string(repo().join("examples/seed-demo.toml")).unwrap();
    std::fs::write(&p, src.replacen("radius = 10.0 }", "radius = -10.0 }", 1)).unwrap();
    let o = run(&["validate", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    let line = src
        .lines()
        .position(|l| l.contains("radius = 10.0 }"))
        .unwrap()
        + 1;
    assert!(err.contains(&format!("bad.toml:{line}:")), "{err}");
    assert!(
        err.contains("formations[1].pattern.radius") && err.contains("1 error"),
        "{err}"
    );
    let o = run(&["validate", "no/such/show.toml"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("cannot read show file"));
}

#[test]
fn plan_writes_trajectories_that_reach_every_formation() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("seed");
    let o = run(&[
        "plan",
        "examples/seed-demo.toml",
        "--out",
        out.to_str().unwrap(),
        "--rate",
        "10",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("plan.json")).unwrap()).unwrap();
    assert_eq!(plan["drones"], 20);
    let phases = plan["phases"].as_array().unwrap();
    assert_eq!(phases.len(), 5);
    let csv = std::fs::read_to_string(out.join("trajectories.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("drone,t,x,y,z,vx,vy,vz"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let per = plan["samples_per_drone"].as_u64().unwrap() as usize;
    assert_eq!(rows.len(), 20 * per);
    // At the end of each transition, the drones stand exactly on the circle (formation 2).
    let circle = &phases[1];
    let t_end = circle["start_s"].as_f64().unwrap() + circle["transition_s"].as_f64().unwrap();
    let at: Vec<&Vec<f64>> = rows
        .iter()
        .filter(|r| (r[1] - t_end).abs() < 1e-6)
        .collect();
    assert_eq!(at.len(), 20);
    for r in at {
        let rad = (r[2] * r[2] + r[3] * r[3]).sqrt();
        assert!(
            (rad - 10.0).abs() < 1e-3 && (r[4] - 15.0).abs() < 1e-3,
            "{r:?}"
        );
        assert!(
            r[5].abs() + r[6].abs() + r[7].abs() < 1e-3,
            "at rest on arrival"
        );
    }
    assert!(text(&o.stdout).contains("planned `Seed demo`"));
    // The seed demo (exact CAPT assignment, synchronised straight lines) is certified.
    let cert: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("certificate.json")).unwrap())
            .unwrap();
    for key in [
        "certified",
        "min_separation_m",
        "closest_pair",
        "closest_time_s",
        "max_speed_horizontal_mps",
        "max_speed_vertical_mps",
        "max_accel_mps2",
        "repairs",
        "violations",
    ] {
        assert!(cert.get(key).is_some(), "certificate.json lacks {key}");
    }
    assert_eq!(cert["certified"], true, "{cert}");
    assert!(cert["min_separation_m"].as_f64().unwrap() >= 1.5);
    // Its minimum is never above what the exported samples show.
    let mut sampled = f64::INFINITY;
    for k in 0..per {
        let at: Vec<&Vec<f64>> = rows.iter().skip(k).step_by(per).collect();
        for a in 0..at.len() {
            for b in a + 1..at.len() {
                let d = ((at[a][2] - at[b][2]).powi(2)
                    + (at[a][3] - at[b][3]).powi(2)
                    + (at[a][4] - at[b][4]).powi(2))
                .sqrt();
                sampled = sampled.min(d);
            }
        }
    }
    assert!(
        cert["min_separation_m"].as_f64().unwrap() <= sampled + 1e-3,
        "{} vs sampled {sampled}",
        cert["min_separation_m"]
    );
    assert!(text(&o.stdout).contains("CERTIFIED"));
}

#[test]
fn plan_runs_the_large_examples() {
    // Both are certified. The 500-drone example's formations are closer than CAPT's
    // √2·separation, so straight synchronised transitions are not safe there: the planner
    // repairs them, and auto durations keep every leg within the limits.
    let dir = tempfile::tempdir().unwrap();
    for (e, rate) in [
        ("examples/show-500.toml", "1"),
        ("examples/show-5000.toml", "0.2"),
    ] {
        let out = dir.path().join(e.replace('/', "_"));
        plan_ok(e, &out, rate);
        for ph in json(&out.join("plan.json"))["phases"].as_array().unwrap() {
            assert!(
                ph["limit_violations"].as_array().unwrap().is_empty(),
                "{e}: {ph}"
            );
        }
        let cert = json(&out.join("certificate.json"));
        assert_eq!(cert["certified"], true, "{e}: {cert}");
        assert!(
            !cert["repairs"].as_array().unwrap().is_empty(),
            "{e}: repaired"
        );
    }
}

#[test]
fn unwritable_output_exits_3_and_keeps_earlier_files() {
    let dir = tempfile::tempdir().unwrap();
    let blocker = dir.path().join("file");
    std::fs::write(&blocker, "x").unwrap();
    let o = run(&[
        "plan",
        "examples/seed-demo.toml",
        "--out",
        blocker.join("sub").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o.stderr));
    // A folder standing where plan.json should go makes the second write fail; the first
    // output is complete and no temporary file is left behind.
    let out = dir.path().join("out");
    std::fs::create_dir_all(out.join("plan.json")).unwrap();
    let o = run(&[
        "plan",
        "examples/seed-demo.toml",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(3));
    let csv = std::fs::read_to_string(out.join("trajectories.csv")).unwrap();
    assert!(csv.starts_with("drone,t,") && csv.ends_with('\n'));
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");
}

#[test]
fn bad_rate_is_rejected() {
    let o = run(&[
        "plan",
        "examples/seed-demo.toml",
        "--out",
        "/tmp/x",
        "--rate",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("--rate"));
}

#[test]
fn an_uncertifiable_plan_is_written_but_exits_4() {
    // Two drones start hovering 0.5 m apart, closer than the 1.5 m separation: no transition
    // can repair the start, so the plan is written for inspection, the certificate names the
    // pair, and the exit code says "do not fly".
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("start.csv"),
        "x,y,z\n0,0,20\n0.5,0,20\n9,0,20\n",
    )
    .unwrap();
    let show = dir.path().join("tight.toml");
    std::fs::write(
        &show,
        r#"version = 1
drones = 3
[start]
kind = "file"
file = "start.csv"
[limits]
min_separation = 1.5
[[formations]]
pattern = { kind = "circle", radius = 5.0 }
placement = { centre = [0.0, 0.0, 20.0] }
transition = "auto"
"#,
    )
    .unwrap();
    let out = dir.path().join("out");
    let o = run(&[
        "plan",
        show.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(4), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("NOT CERTIFIED"));
    let cert: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("certificate.json")).unwrap())
            .unwrap();
    assert_eq!(cert["certified"], false);
    assert_eq!(cert["closest_pair"], serde_json::json!([0, 1]));
    assert!((cert["min_separation_m"].as_f64().unwrap() - 0.5).abs() < 1e-9);
    assert!(out.join("trajectories.csv").exists());
    // The simulator refuses to fly it: exit 4, the plan written, no flight.
    let flown = dir.path().join("flown");
    let o = run(&[
        "sim",
        show.to_str().unwrap(),
        "--out",
        flown.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(4), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("will not be flown"),
        "{}",
        text(&o.stderr)
    );
    assert!(flown.join("certificate.json").exists());
    assert!(!flown.join("states.csv").exists());
    // Bad simulation settings are usage errors with their reason.
    for (flag, value, says) in [
        ("--dt", "0.5", "--dt"),
        ("--until", "0", "--until"),
        ("--rate", "0", "--rate"),
    ] {
        let o = run(&[
            "sim",
            "examples/seed-demo.toml",
            "--out",
            dir.path().join("bad").to_str().unwrap(),
            flag,
            value,
        ]);
        assert_eq!(o.status.code(), Some(1), "{flag} {value}");
        assert!(
            text(&o.stderr).contains(says),
            "{flag}: {}",
            text(&o.stderr)
        );
    }
}

#[test]
fn certify_rechecks_a_plan_from_its_files_and_catches_hand_edits() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("seed");
    assert!(
        run(&[
            "plan",
            "examples/seed-demo.toml",
            "--out",
            out.to_str().unwrap()
        ])
        .status
        .success()
    );
    let o = run(&["certify", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stdout).starts_with("CERTIFIED"));
    // The file carries the assignments' potentials, and the re-check uses them.
    let o = run(&["certify", out.to_str().unwrap(), "--json"]);
    let cert: serde_json::Value = serde_json::from_str(&text(&o.stdout)).unwrap();
    let plan_cert: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("certificate.json")).unwrap())
            .unwrap();
    assert!(cert["legs_by_theorem"].as_u64().unwrap() >= 5, "{cert}");
    assert_eq!(cert["legs_by_theorem"], plan_cert["legs_by_theorem"]);
    assert_eq!(cert["min_clearance"], plan_cert["min_clearance"]);
    // Move drone 1's last segment onto drone 0's final position: a collision made by hand.
    let path = out.join("trajectories.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let n = collide_drone_1_with_drone_0(&mut v);
    // Coefficients left from the old segments disagree with the new ends: refused as such.
    std::fs::write(&path, serde_json::to_string(&v).unwrap()).unwrap();
    let o = run(&["certify", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("`coefficients["),
        "{}",
        text(&o.stderr)
    );
    let segs1 = v["drones"][1]["segments"].as_array_mut().unwrap();
    for s in &mut segs1[n - 2..] {
        s.as_object_mut().unwrap().remove("coefficients");
    }
    std::fs::write(&path, serde_json::to_string(&v).unwrap()).unwrap();
    let o = run(&["certify", out.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(4), "{}", text(&o.stderr));
    let cert: serde_json::Value = serde_json::from_str(&text(&o.stdout)).unwrap();
    assert_eq!(cert["certified"], false);
    assert_eq!(cert["closest_pair"], serde_json::json!([0, 1]));
    // A broken file is invalid input with its position.
    std::fs::write(&path, "{\"format\": 3}").unwrap();
    let o = run(&["certify", path.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("trajectories.json:1:"),
        "{}",
        text(&o.stderr)
    );
}

/// Rows of trajectories.csv at time `t` (to 1 µs): `(drone, [x, y, z])`.
fn positions_at(csv: &str, t: f64) -> Vec<(usize, [f64; 3])> {
    csv.lines()
        .skip(1)
        .filter_map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            ((v[1] - t).abs() < 1e-6).then(|| (v[0] as usize, [v[2], v[3], v[4]]))
        })
        .collect()
}

#[test]
fn formations_with_fewer_drones_park_the_rest_and_certify() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = plan_ok("examples/spares.toml", &out, "2");
    assert!(text(&o.stdout).contains("CERTIFIED"), "{}", text(&o.stdout));
    let plan = json(&out.join("plan.json"));
    let csv = std::fs::read_to_string(out.join("trajectories.csv")).unwrap();
    let phases = plan["phases"].as_array().unwrap();
    let phase = |name: &str| {
        phases
            .iter()
            .find(|p| p["name"] == name)
            .unwrap_or_else(|| panic!("no phase {name}"))
    };
    for (name, parked, layer) in [("star of 40", 20, None), ("HI", 36, Some((30.0, 20.0)))] {
        let ph = phase(name);
        let who: Vec<usize> = ph["parked_drones"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as usize)
            .collect();
        assert_eq!(who.len(), parked, "{name}");
        // Mid-hold, sampled on the 2 Hz grid.
        let t = ((ph["start_s"].as_f64().unwrap()
            + ph["transition_s"].as_f64().unwrap()
            + ph["hold_s"].as_f64().unwrap() / 2.0)
            * 2.0)
            .round()
            / 2.0;
        let at = positions_at(&csv, t);
        assert_eq!(at.len(), 60, "{name} at {t}");
        let flyer_low = at
            .iter()
            .filter(|(d, _)| !who.contains(d))
            .map(|(_, p)| p[2])
            .fold(f64::INFINITY, f64::min);
        let park_z: Vec<f64> = at
            .iter()
            .filter(|(d, _)| who.contains(d))
            .map(|(_, p)| p[2])
            .collect();
        assert!(
            park_z.iter().all(|z| (z - park_z[0]).abs() < 1e-6),
            "{name}: one layer"
        );
        match layer {
            // By default the layer sits one grid step (1.5 × 2 m) under the formation.
            None => assert!(
                (flyer_low - park_z[0] - 3.0).abs() < 1e-6,
                "{name}: {flyer_low} vs {}",
                park_z[0]
            ),
            Some((y, z)) => {
                assert!((park_z[0] - z).abs() < 1e-6, "{name}: at z = {z}");
                for (_, p) in at.iter().filter(|(d, _)| who.contains(d)) {
                    assert!(
                        (p[1] - y).abs() <= 9.0,
                        "{name}: parked near y = {y}: {p:?}"
                    );
                }
            }
        }
    }
    // Every drone flies the full-fleet sphere again, the parked ones included.
    assert_eq!(
        phase("sphere")["parked_drones"].as_array().unwrap().len(),
        0
    );
    assert_eq!(json(&out.join("certificate.json"))["certified"], true);
}

#[test]
fn a_ground_grid_takes_off_in_groups_and_certifies_and_a_dense_one_is_refused() {
    // A drone taking off beside a parked one is measured against it (only a pair of two parked
    // drones is exempt), so a ground grid denser than the separation is an error at
    // `start.spacing`; one at the separation takes off in groups and lands back.
    let dir = tempfile::tempdir().unwrap();
    let show = dir.path().join("dense.toml");
    let write = |spacing: &str| {
        std::fs::write(
            &show,
            format!(
                r#"version = 1
drones = 64
[start]
kind = "grid"
spacing = {spacing}
[limits]
min_separation = 1.5
altitude_floor = 5.0
[[formations]]
pattern = {{ kind = "circle", radius = 25.0 }}
placement = {{ centre = [0.0, 0.0, 30.0] }}
transition = "auto"
hold = 2.0
"#
            ),
        )
        .unwrap()
    };
    write("1.0");
    let o = run(&["validate", show.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let err = text(&o.stderr);
    assert!(
        err.contains("dense.toml:5:11: `start.spacing`") && err.contains("use spacing ≥ 1.5"),
        "{err}"
    );
    write("1.5");
    let out = dir.path().join("out");
    let o = run(&[
        "plan",
        show.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--rate",
        "2",
    ]);
    assert!(o.status.success(), "{}{}", text(&o.stdout), text(&o.stderr));
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("plan.json")).unwrap()).unwrap();
    let phases = plan["phases"].as_array().unwrap();
    assert_eq!(phases[0]["name"], "takeoff");
    assert_eq!(phases.last().unwrap()["name"], "landing");
    let cert: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("certificate.json")).unwrap())
            .unwrap();
    assert_eq!(cert["certified"], true, "{cert}");
    // Back on the ground grid at the end.
    let csv = std::fs::read_to_string(out.join("trajectories.csv")).unwrap();
    let last: Vec<f64> = csv
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert!(last[4].abs() < 1e-9, "lands at z = 0: {last:?}");
}

#[test]
fn losing_a_drone_mid_show_replans_the_rest_and_certifies() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("500");
    plan_ok("examples/show-500.toml", &out, "1");
    // The first and last drones and one in the middle, then a drone spread over the fleet in
    // the middle of every transition and every hold after the takeoff.
    let mut cases: Vec<(String, String)> = [("0", "150"), ("250", "30"), ("499", "300")]
        .iter()
        .map(|&(d, t)| (d.to_string(), t.to_string()))
        .collect();
    let planned = json(&out.join("plan.json"));
    for (k, ph) in planned["phases"].as_array().unwrap()[1..]
        .iter()
        .enumerate()
    {
        let (t0, tr, hold) = (
            ph["start_s"].as_f64().unwrap(),
            ph["transition_s"].as_f64().unwrap(),
            ph["hold_s"].as_f64().unwrap(),
        );
        if ph["name"] == "landing" {
            continue;
        }
        cases.push((
            ((2 * k * 97 + 13) % 500).to_string(),
            format!("{:.2}", t0 + tr / 2.0),
        ));
        if hold > 0.0 {
            cases.push((
                ((2 * k * 97 + 110) % 500).to_string(),
                format!("{:.2}", t0 + tr + hold / 2.0),
            ));
        }
    }
    assert!(cases.len() >= 12, "{cases:?}");
    for (lost, at) in &cases {
        let (lost, at) = (lost.as_str(), at.as_str());
        let new = dir.path().join(format!("lost-{lost}"));
        let o = run(&[
            "replan",
            out.to_str().unwrap(),
            "--lost",
            lost,
            "--at",
            at,
            "--out",
            new.to_str().unwrap(),
            "--rate",
            "1",
        ]);
        assert!(
            o.status.success(),
            "lost {lost} at {at}: {}{}",
            text(&o.stdout),
            text(&o.stderr)
        );
        let plan: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(new.join("plan.json")).unwrap()).unwrap();
        assert_eq!(plan["drones"], 499);
        let ids = plan["original_ids"].as_array().unwrap();
        assert!(!ids.contains(&serde_json::json!(lost.parse::<u64>().unwrap())));
        let cert: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(new.join("certificate.json")).unwrap())
                .unwrap();
        assert_eq!(cert["certified"], true, "lost {lost}: {cert}");
        // The replanned file certifies on its own too.
        let o = run(&["certify", new.to_str().unwrap()]);
        assert!(o.status.success(), "{}", text(&o.stdout));
        // Keeping the hole: nobody changes slot, and it certifies too.
        let kept = dir.path().join(format!("kept-{lost}"));
        let o = run(&[
            "replan",
            out.to_str().unwrap(),
            "--lost",
            lost,
            "--at",
            at,
            "--out",
            kept.to_str().unwrap(),
            "--rate",
            "1",
            "--keep-hole",
        ]);
        assert!(o.status.success(), "{}{}", text(&o.stdout), text(&o.stderr));
        assert!(
            text(&o.stdout).contains(" 0 drone(s) shift"),
            "{}",
            text(&o.stdout)
        );
        assert_eq!(json(&kept.join("certificate.json"))["certified"], true);
    }
    // Bad requests are clear errors.
    let o = run(&[
        "replan",
        out.to_str().unwrap(),
        "--lost",
        "9999",
        "--at",
        "10",
        "--out",
        dir.path().join("x").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("drone 9999 is not in the plan"));
    let o = run(&[
        "replan",
        out.to_str().unwrap(),
        "--lost",
        "3",
        "--at",
        "1",
        "--out",
        dir.path().join("y").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("during the takeoff"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn demo_plans_flies_and_reports_the_seed_show() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let o = run(&["demo", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}{}", text(&o.stdout), text(&o.stderr));
    let stdout = text(&o.stdout);
    assert!(
        stdout.contains("CERTIFIED") && stdout.contains("simulated 20 drones"),
        "{stdout}"
    );
    let states = std::fs::read_to_string(out.join("states.csv")).unwrap();
    let mut lines = states.lines();
    assert_eq!(lines.next(), Some("drone,t,x,y,z,vx,vy,vz,roll,pitch,yaw"));
    let report = json(&out.join("report.json"));
    let duration = report["duration_s"].as_f64().unwrap();
    assert_eq!(
        lines.count(),
        20 * ((duration * 10.0).round() as usize + 1),
        "20 drones at 10 Hz"
    );
    assert_eq!(report["separation_kept"], true, "{report}");
    assert!(
        report["metrics"]["formation_error_max_m"]["max"]
            .as_f64()
            .unwrap()
            < 0.5
    );
    for key in ["mean", "std", "min", "max"] {
        assert!(
            report["metrics"]["min_distance_m"][key].is_number(),
            "{key}"
        );
    }
    let metrics = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    assert!(metrics.starts_with("t,formation_error_mean_m,formation_error_max_m,min_distance_m"));
    // The demo's seed makes it reproducible.
    let again = dir.path().join("again");
    assert!(
        run(&["demo", "--out", again.to_str().unwrap()])
            .status
            .success()
    );
    assert_eq!(
        states,
        std::fs::read_to_string(again.join("states.csv")).unwrap()
    );
    // `--seed N` starts from another random scatter, the same one for the same N.
    let first_rows = |dir: &Path| -> Vec<String> {
        std::fs::read_to_string(dir.join("trajectories.csv"))
            .unwrap()
            .lines()
            .filter(|l| l.split(',').nth(1) == Some("0.0000"))
            .map(str::to_string)
            .collect()
    };
    let (s3, s3b) = (dir.path().join("s3"), dir.path().join("s3b"));
    for d in [&s3, &s3b] {
        let o = run(&["demo", "--out", d.to_str().unwrap(), "--seed", "3"]);
        assert!(o.status.success(), "{}", text(&o.stderr));
    }
    assert_eq!(first_rows(&out).len(), 20);
    assert_ne!(
        first_rows(&out),
        first_rows(&s3),
        "--seed changes the start"
    );
    assert_eq!(
        first_rows(&s3),
        first_rows(&s3b),
        "the same seed, the same start"
    );
}

#[test]
fn sim_flies_through_failures_and_rejects_bad_fault_files() {
    let dir = tempfile::tempdir().unwrap();
    let faults = dir.path().join("faults.toml");
    std::fs::write(
        &faults,
        "gps_sigma_m = 0.1\n[wind]\nmean = [2.0, 0.0, 0.0]\ngust_sigma = 0.5\n[[failures]]\ndrone = 4\nat_s = 23.0\nmode = \"land\"\n",
    )
    .unwrap();
    let out = dir.path().join("sim");
    let o = run(&[
        "sim",
        "examples/seed-demo.toml",
        "--out",
        out.to_str().unwrap(),
        "--dynamics",
        "point-mass",
        "--faults",
        faults.to_str().unwrap(),
        "--seed",
        "3",
    ]);
    assert!(o.status.success(), "{}{}", text(&o.stdout), text(&o.stderr));
    let report = json(&out.join("report.json"));
    let f = &report["failures"][0];
    assert_eq!(f["drone"], 4);
    assert!(gapfill_certified(f), "{f}");
    assert_eq!(report["separation_kept"], true, "{report}");
    // Bad fault files: exit 1, the file and the field named.
    for (body, says) in [
        ("[comm]\nloss = 2.0\n", "comm.loss"),
        (
            "[[failures]]\ndrone = 99\nat_s = 1.0\nmode = \"fall\"\n",
            "fleet has 20 drones",
        ),
        ("[wind]\nspeed = 3\n", "unknown field `speed`"),
        ("gps_sigma_m = \"x\"\n", "line 1"),
        ("gps_rate_hz = 0.0\n", "`gps_rate_hz` must be > 0"),
        (
            "[wind]\nturbulence_rate_hz = -1.0\n",
            "`wind.turbulence_rate_hz` must be > 0",
        ),
    ] {
        std::fs::write(&faults, body).unwrap();
        let o = run(&[
            "sim",
            "examples/seed-demo.toml",
            "--out",
            dir.path().join("bad").to_str().unwrap(),
            "--faults",
            faults.to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(1), "{body}: {}", text(&o.stderr));
        let err = text(&o.stderr);
        assert!(
            err.contains("faults.toml") && err.contains(says),
            "{body}: {err}"
        );
    }
}

#[test]
fn failures_in_the_500_drone_example_are_absorbed_with_separation_kept() {
    let dir = tempfile::tempdir().unwrap();
    let faults = dir.path().join("faults.toml");
    // Three drones fail during the logo's hold and the next transition (one falls).
    std::fs::write(
        &faults,
        "[[failures]]\ndrone = 10\nat_s = 60.0\nmode = \"land\"\n\
         [[failures]]\ndrone = 250\nat_s = 61.0\nmode = \"fall\"\n\
         [[failures]]\ndrone = 480\nat_s = 62.0\nmode = \"land\"\n",
    )
    .unwrap();
    let out = dir.path().join("sim");
    let o = run(&[
        "sim",
        "examples/show-500.toml",
        "--out",
        out.to_str().unwrap(),
        "--dynamics",
        "point-mass",
        "--dt",
        "0.02",
        "--rate",
        "1",
        "--until",
        "125",
        "--faults",
        faults.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}{}", text(&o.stdout), text(&o.stderr));
    let report = json(&out.join("report.json"));
    let failures = report["failures"].as_array().unwrap();
    assert_eq!(failures.len(), 3);
    for f in failures {
        assert!(gapfill_certified(f), "{f}");
    }
    assert_eq!(report["separation_kept"], true, "{}", report["closest"]);
    assert_eq!(report["metrics"]["flying"]["min"], 497.0);
}

#[test]
fn render_and_view_draw_a_plan_folder_and_name_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let o = run(&["demo", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let d = out.to_str().unwrap();
    let o = run(&[
        "render", d, "--fps", "2", "--size", "200x150", "--svg", "--orbit", "5",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    // The flight lasts 52 s: 2 fps from 0 to 52 s is 105 frames.
    assert!(
        stdout.contains("swarm.gif (105 frames, 200x150, flown positions)"),
        "{stdout}"
    );
    let gif = std::fs::read(out.join("swarm.gif")).unwrap();
    assert_eq!(&gif[..6], b"GIF89a");
    assert_eq!(u16::from_le_bytes([gif[6], gif[7]]), 200);
    assert_eq!(u16::from_le_bytes([gif[8], gif[9]]), 150);
    assert_eq!(
        &std::fs::read(out.join("metrics.png")).unwrap()[1..4],
        b"PNG"
    );
    let svg = std::fs::read_to_string(out.join("metrics.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("Minimum inter-drone distance"));

    let o = run(&["view", d, "--source", "plan"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("20 drones"), "{}", text(&o.stdout));
    let page = std::fs::read_to_string(out.join("viewer.html")).unwrap();
    assert!(page.contains("\"kind\":\"plan\"") && page.contains("Seed demo"));

    // Bad input: exit 1 with what is wrong; usage errors exit 2; nothing half written.
    let before = std::fs::read(out.join("swarm.gif")).unwrap();
    std::fs::remove_file(out.join("metrics.png")).unwrap();
    let cases: [(&[&str], i32, &str); 5] = [
        (&["render", "no/such/dir"], 1, "not a folder"),
        (&["render", d, "--fps", "0"], 1, "--fps must be within"),
        (&["render", d, "--from", "60"], 1, "--from/--to"),
        (&["render", d, "--size", "big"], 2, "WIDTHxHEIGHT"),
        (
            &["view", dir.path().to_str().unwrap()],
            1,
            "no trajectories.json",
        ),
    ];
    for (args, code, want) in cases {
        let o = run(args);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {}", text(&o.stderr));
        assert!(
            text(&o.stderr).contains(want),
            "{args:?}: {}",
            text(&o.stderr)
        );
    }
    assert_eq!(before, std::fs::read(out.join("swarm.gif")).unwrap());
    assert!(
        !out.join("metrics.png").exists(),
        "bad options write nothing"
    );
}

#[test]
fn coop_scenarios_run_and_bad_ones_name_the_place() {
    let dir = tempfile::tempdir().unwrap();
    for (kind, file, picture) in [
        (
            "localize",
            "examples/coop/localize.toml",
            "localization.png",
        ),
        ("map", "examples/coop/map.toml", "map.png"),
        ("allocate", "examples/coop/allocate.toml", "allocation.png"),
    ] {
        let out = dir.path().join(kind);
        let o = run(&["coop", kind, file, "--out", out.to_str().unwrap()]);
        assert!(o.status.success(), "{kind}: {}", text(&o.stderr));
        let png = std::fs::read(out.join(picture)).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{kind}");
        let r = json(&out.join("report.json"));
        match kind {
            "localize" => {
                let (dr, ekf, ci) = (
                    r["rmse_dead_reckoning_m"].as_f64().unwrap(),
                    r["rmse_central_m"].as_f64().unwrap(),
                    r["rmse_distributed_m"].as_f64().unwrap(),
                );
                assert!(ekf < ci && ci < dr, "{r}");
                assert!(
                    std::fs::read_to_string(out.join("tracks.csv"))
                        .unwrap()
                        .lines()
                        .count()
                        > 1000
                );
            }
            "map" => {
                assert!(r["accuracy"].as_f64().unwrap() > 0.95, "{r}");
                assert!(r["estimates"][0]["error_m"].as_f64().unwrap() < 0.3, "{r}");
            }
            _ => {
                assert_eq!(r["cbba"]["conflict_free"], true, "{r}");
                assert_eq!(r["rebalanced"]["conflict_free"], true, "{r}");
                assert!(
                    r["cbba_routes"][3].as_array().unwrap().is_empty(),
                    "robot 3 failed: {r}"
                );
                assert!(r["one_each"]["ratio"].as_f64().unwrap() >= 0.5, "{r}");
            }
        }
    }
    // Bad scenarios: exit 1, with the file, line and column, or the field.
    let bad = dir.path().join("bad.toml");
    let cases: [(&str, &str, &str); 4] = [
        ("localize", "robots = 10\nspeed = 3\n", "bad.toml:2:1"),
        ("localize", "robots = \"ten\"\n", "bad.toml:1:10"),
        ("localize", "robots = 0\n", "`robots` must be at least 1"),
        ("allocate", "bundle = 0\n", "bundle must be at least 1"),
    ];
    for (kind, body, want) in cases {
        std::fs::write(&bad, body).unwrap();
        let o = run(&[
            "coop",
            kind,
            bad.to_str().unwrap(),
            "--out",
            dir.path().join("x").to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(1), "{body}: {}", text(&o.stderr));
        assert!(
            text(&o.stderr).contains(want),
            "{body}: {}",
            text(&o.stderr)
        );
    }
}

#[test]
fn export_writes_crazyflie_csv_kml_and_geojson_and_names_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let plan_dir = dir.path().join("plan");
    plan_ok("examples/seed-demo.toml", &plan_dir, "10");
    let p = |x: &str| dir.path().join(x).to_str().unwrap().to_string();
    let o = run(&[
        "export",
        plan_dir.to_str().unwrap(),
        "--crazyflie",
        &p("cf"),
        "--csv",
        &p("csv"),
        "--kml",
        &p("show.kml"),
        "--geojson",
        &p("show.geojson"),
        "--origin",
        "47.3977,8.5456,488,30",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains("20 Crazyswarm2 trajectories"),
        "{}",
        text(&o.stdout)
    );
    for d in 0..20 {
        let cf = std::fs::read_to_string(dir.path().join(format!("cf/drone_{d}.csv"))).unwrap();
        assert!(cf.starts_with("Duration,x^0"));
        assert!(cf.lines().count() >= 2 && cf.lines().count() <= 32);
        let csv = std::fs::read_to_string(dir.path().join(format!("csv/drone_{d}.csv"))).unwrap();
        assert!(csv.starts_with("t,x,y,z,r,g,b\n"));
    }
    // The seed demo's first formation is blue (#3388ff) at its first hold.
    let csv0 = std::fs::read_to_string(dir.path().join("csv/drone_0.csv")).unwrap();
    assert!(
        csv0.lines()
            .any(|l| l.starts_with("7.000,") && l.ends_with(",51,136,255")),
        "{csv0:.300}"
    );
    let g = json(&dir.path().join("show.geojson"));
    let features = g["features"].as_array().unwrap();
    assert_eq!(features.len(), 20);
    for f in features {
        for c in f["geometry"]["coordinates"].as_array().unwrap() {
            let (lon, lat) = (c[0].as_f64().unwrap(), c[1].as_f64().unwrap());
            assert!(
                (lat - 47.3977).abs() < 0.001 && (lon - 8.5456).abs() < 0.001,
                "{c}"
            );
        }
    }
    let kml = std::fs::read_to_string(dir.path().join("show.kml")).unwrap();
    assert_eq!(kml.matches("<Placemark>").count(), 20);
    let d = plan_dir.to_str().unwrap();
    let cases: [(&[&str], i32, &str); 4] = [
        (&["export", d], 1, "nothing to export"),
        (&["export", d, "--kml", "x.kml"], 1, "need --origin"),
        (
            &["export", d, "--geojson", "x.json", "--origin", "95,0,0"],
            2,
            "latitude within",
        ),
        (
            &["export", d, "--crazyflie", "cf", "--tolerance", "0"],
            1,
            "--tolerance must be positive",
        ),
    ];
    for (args, code, want) in cases {
        let o = run(args);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {}", text(&o.stderr));
        assert!(
            text(&o.stderr).contains(want),
            "{args:?}: {}",
            text(&o.stderr)
        );
    }
}

#[test]
fn a_fixed_transition_planned_otherwise_warns_or_with_strict_timing_fails() {
    // Twelve drones from a tight ring (2.05 m between neighbours, against 2 m) to a tight
    // line: the transitions are repaired, so they are not flown for the durations asked.
    let dir = tempfile::tempdir().unwrap();
    let show = |timing: &str| {
        format!(
            "version = 1\ndrones = 12\n[start]\nkind = \"grid\"\nspacing = 3.0\n[limits]\nmin_separation = 2.0\n{timing}\
             [[formations]]\nname = \"ring\"\npattern = {{ kind = \"circle\", radius = 3.95 }}\nplacement = {{ centre = [0.0, 0.0, 12.0] }}\ntransition = 20.0\nhold = 1.0\n\
             [[formations]]\nname = \"line\"\npattern = {{ kind = \"line\", spacing = 2.05 }}\nplacement = {{ centre = [0.0, 0.0, 12.0] }}\ntransition = 3.0\nhold = 1.0\n"
        )
    };
    let loose = dir.path().join("loose.toml");
    std::fs::write(&loose, show("")).unwrap();
    let out = dir.path().join("loose");
    let o = plan_ok(loose.to_str().unwrap(), &out, "10");
    let err = text(&o.stderr);
    assert!(
        err.contains("warning: formation `line`: transition 3 s requested,")
            && err.contains("`planner.timing = \"strict\"` makes this an error"),
        "{err}"
    );
    let summary = json(&out.join("plan.json"));
    let line = summary["phases"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "line")
        .unwrap();
    let (requested, planned) = (
        line["requested_transition_s"].as_f64().unwrap(),
        line["transition_s"].as_f64().unwrap(),
    );
    assert_eq!(requested, 3.0);
    assert!(planned > requested, "{planned}");
    assert!(
        err.contains(&format!("3 s requested, {planned:.2} s planned")),
        "{err}"
    );
    let strict = dir.path().join("strict.toml");
    std::fs::write(&strict, show("[planner]\ntiming = \"strict\"\n")).unwrap();
    let out = dir.path().join("strict");
    let o = run(&[
        "plan",
        strict.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(
        err.contains("`planner.timing = \"strict\"`")
            && err.contains("formation `line`: transition 3 s requested"),
        "{err}"
    );
    assert!(!out.exists(), "nothing is written");
}

#[test]
fn export_certifies_refitted_crazyflie_pieces_before_writing_them() {
    // Seventeen formations: 34 pieces a drone, more than the Crazyflie's 31, so pieces are
    // refitted, and the refit is certified again (the plan against the separation enlarged
    // by how far the refit may stray) before anything is written.
    let dir = tempfile::tempdir().unwrap();
    let mut show = String::from(
        "version = 1\ndrones = 3\n[start]\nkind = \"grid\"\nspacing = 4.0\n[limits]\nmin_separation = 1.0\n",
    );
    for k in 0..17 {
        let r = if k % 2 == 0 { 4.0 } else { 4.6 };
        show.push_str(&format!(
            "[[formations]]\nname = \"f{k}\"\npattern = {{ kind = \"circle\", radius = {r} }}\nplacement = {{ centre = [0.0, 0.0, 10.0] }}\ntransition = \"auto\"\nhold = 0.5\n"
        ));
    }
    let path = dir.path().join("many.toml");
    std::fs::write(&path, show).unwrap();
    let plan_dir = dir.path().join("plan");
    plan_ok(path.to_str().unwrap(), &plan_dir, "10");
    let cf = dir.path().join("cf");
    let o = run(&[
        "export",
        plan_dir.to_str().unwrap(),
        "--crazyflie",
        cf.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    assert!(out.contains("at most 31 of 31 pieces"), "{out}");
    assert!(
        out.contains("over continuous time, certified against 1.0"),
        "{out}"
    );
    let refit: f64 = out
        .split("worst refit ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap();
    assert!(refit > 0.0 && refit <= 0.05, "{out}");
    for d in 0..3 {
        let rows = std::fs::read_to_string(cf.join(format!("drone_{d}.csv"))).unwrap();
        assert!(
            rows.lines().count() <= 32,
            "drone {d}: {} rows",
            rows.lines().count()
        );
    }
}

#[test]
fn fly_refuses_uncertified_plans_and_bad_fleets_before_sending() {
    let dir = tempfile::tempdir().unwrap();
    let plan_dir = dir.path().join("plan");
    plan_ok("examples/seed-demo.toml", &plan_dir, "10");
    let d = plan_dir.to_str().unwrap();
    let fleet = dir.path().join("fleet.json");
    std::fs::write(
        &fleet,
        r#"{"links": ["udpout:127.0.0.1:9"], "vehicles": [{"link": 0, "system_id": 1}]}"#,
    )
    .unwrap();
    let bad_json = dir.path().join("bad.json");
    std::fs::write(&bad_json, "{\n  \"links\": [1,\n").unwrap();
    let cases: [(&[&str], i32, &str); 5] = [
        (&["fly", d], 1, "give --mavlink"),
        (
            &["fly", d, "--mavlink", "udpout:127.0.0.1:9"],
            1,
            "1 vehicles for 20 drones",
        ),
        (
            &["fly", d, "--fleet", fleet.to_str().unwrap()],
            1,
            "1 vehicles for 20 drones",
        ),
        (
            &["fly", d, "--fleet", bad_json.to_str().unwrap()],
            1,
            "bad.json:2:",
        ),
        (
            &[
                "fly",
                d,
                "--mission",
                "--mavlink",
                &vec!["udpout:127.0.0.1:9"; 20].join(","),
            ],
            1,
            "--mission needs --origin",
        ),
    ];
    for (args, code, want) in cases {
        let o = run(args);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {}", text(&o.stderr));
        assert!(
            text(&o.stderr).contains(want),
            "{args:?}: {}",
            text(&o.stderr)
        );
    }
    // An uncertified plan never flies (exit 4), whatever certificate.json claims: drone 1
    // moved onto drone 0's last position by hand, certificate.json left saying true.
    let path = plan_dir.join("trajectories.json");
    let original = std::fs::read_to_string(&path).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&original).unwrap();
    let n = collide_drone_1_with_drone_0(&mut v);
    let segs1 = v["drones"][1]["segments"].as_array_mut().unwrap();
    for s in &mut segs1[n - 2..] {
        s.as_object_mut().unwrap().remove("coefficients");
    }
    std::fs::write(&path, serde_json::to_string(&v).unwrap()).unwrap();
    assert!(
        std::fs::read_to_string(plan_dir.join("certificate.json"))
            .unwrap()
            .contains("\"certified\": true")
    );
    let mav = vec!["udpout:127.0.0.1:9"; 20].join(",");
    let o = run(&["fly", d, "--mavlink", &mav]);
    assert_eq!(o.status.code(), Some(4), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("not certified"),
        "{}",
        text(&o.stderr)
    );
    // Limits loosened in trajectories.json alone are caught against plan.json.
    let mut v: serde_json::Value = serde_json::from_str(&original).unwrap();
    v["limits"]["separation"] = serde_json::json!({"horizontal_m": 0.01, "vertical_m": 0.01});
    std::fs::write(&path, serde_json::to_string(&v).unwrap()).unwrap();
    let o = run(&["fly", d, "--mavlink", &mav]);
    assert_eq!(o.status.code(), Some(4), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("plan.json says"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn an_unwritable_output_says_error_once() {
    let dir = tempfile::tempdir().unwrap();
    let blocker = dir.path().join("file");
    std::fs::write(&blocker, "x").unwrap();
    // A file where the output folder should be: the folder cannot be made.
    let out = blocker.join("out");
    let o = run(&[
        "plan",
        "examples/seed-demo.toml",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o.stderr));
    let err = text(&o.stderr);
    assert!(
        err.contains("error: cannot write") && !err.contains("error: error"),
        "{err}"
    );
}

#[test]
fn a_downwash_show_keeps_the_ellipsoid_from_the_plan_to_the_viewer() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("dw");
    let o = run(&[
        "sim",
        "examples/downwash.toml",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}{}", text(&o.stdout), text(&o.stderr));
    let stdout = text(&o.stdout);
    assert!(
        stdout.contains("limit 1.5 m horizontal, 3 m vertical"),
        "{stdout}"
    );
    let ellipsoid = serde_json::json!({"horizontal_m": 1.5, "vertical_m": 3.0});
    let cert = json(&out.join("certificate.json"));
    assert_eq!(cert["certified"], true);
    assert_eq!(cert["separation"], ellipsoid);
    let report = json(&out.join("report.json"));
    assert_eq!(report["separation"], ellipsoid, "{report}");
    assert_eq!(report["setup"]["safety_filter"]["separation"], ellipsoid);
    let c = report["closest"]["clearance"].as_f64().unwrap();
    assert!(c >= 1.0 && report["separation_kept"] == true, "{report}");
    // The flight rewritten so that drone 1 hangs 2 m above drone 0 for a second of the wide
    // ring's hold (its neighbours 3 m away): inside the
    // 3 m of downwash, though farther apart than 1.5 m. The viewer's curve finds that pair.
    let states = std::fs::read_to_string(out.join("states.csv")).unwrap();
    let mut rows: Vec<Vec<String>> = states
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    let mut zero: std::collections::HashMap<String, [f64; 3]> = Default::default();
    for r in &rows {
        if r[0] == "0" {
            let p = |k: usize| r[k].parse::<f64>().unwrap();
            zero.insert(r[1].clone(), [p(2), p(3), p(4)]);
        }
    }
    for r in rows.iter_mut() {
        let t: f64 = r[1].parse().unwrap();
        if r[0] == "1" && (24.8..25.8).contains(&t) {
            let p = zero[&r[1]];
            r[2] = format!("{:.4}", p[0]);
            r[3] = format!("{:.4}", p[1]);
            r[4] = format!("{:.4}", p[2] + 2.0);
        }
    }
    let body: String = rows.iter().map(|r| r.join(",") + "\n").collect();
    let header = states.lines().next().unwrap();
    std::fs::write(out.join("states.csv"), format!("{header}\n{body}")).unwrap();
    let o = run(&["view", out.to_str().unwrap(), "--source", "flown"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let said = text(&o.stdout);
    assert!(
        said.contains("drones 0 and 1") && said.contains("clearance 0.667"),
        "the viewer's closest pair is the stacked one: {said}"
    );
}

/// `--ros-args` on the command line, each case stopped before a node joins a domain (a flag
/// the node refuses, checked after the parameters became flags), so no DDS traffic is sent.
#[test]
fn ros_arguments_become_flags_or_clear_errors() {
    for (args, code, want) in [
        (
            vec!["ros2", "control", "--ros-args", "--foo"],
            1,
            "found unknown ROS arguments: '--foo'",
        ),
        (
            vec!["ros2", "control", "--ros-args", "-p", "nosuch:=1"],
            1,
            "has no parameter `nosuch`; its parameters are plan, drones, rate",
        ),
        (
            vec![
                "ros2",
                "control",
                "--rate",
                "5",
                "--ros-args",
                "-p",
                "rate:=20",
            ],
            1,
            "parameter `rate` and --rate are both given",
        ),
        (
            vec!["ros2", "control", "--ros-args", "-p", "use_sim_time:=3"],
            1,
            "is a switch",
        ),
        // The values reached the flags: the refusal is the flag's own.
        (
            vec!["ros2", "control", "--ros-args", "-p", "rate:=0x1F4"],
            1,
            "--rate within (0, 100] Hz",
        ),
        (
            vec![
                "ros2",
                "control",
                "--drones",
                "0",
                "--ros-args",
                "-p",
                "floor:=-1.0",
            ],
            1,
            "--drones must be positive",
        ),
        (
            vec![
                "ros2",
                "agent",
                "--id",
                "0",
                "--ros-args",
                "-p",
                "start:=[1.0,-2.0,3.0]",
                "-p",
                "pose_rate:=0",
            ],
            1,
            "--pose-rate must be within",
        ),
        // --start as its help says (x,y,z): it used to be refused by clap's count.
        (
            vec![
                "ros2",
                "agent",
                "--id",
                "0",
                "--start",
                "1,-2,3",
                "--pose-rate",
                "0",
            ],
            1,
            "--pose-rate must be within",
        ),
        (
            vec!["ros2", "agent", "--id", "0", "--start", "1,2"],
            1,
            "give --plan DIR or --start x,y,z",
        ),
        (
            vec![
                "validate",
                "examples/seed-demo.toml",
                "--ros-args",
                "-r",
                "a:=b",
            ],
            1,
            "--ros-args is for the ROS 2 nodes",
        ),
        (
            vec![
                "ros2",
                "control",
                "--ros-args",
                "--params-file",
                "/dev/zero",
            ],
            1,
            "not a regular file",
        ),
    ] {
        let o = run(&args);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
    // Not a ROS node: `:=` in an argument is the command's own, and text that is not UTF-8 is
    // an ordinary error, not a crash.
    let o = run(&["validate", "a:=b.toml"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o.stderr).contains("cannot read show file `a:=b.toml`"));
    use std::os::unix::ffi::OsStrExt;
    let o = bin()
        .arg("validate")
        .arg(std::ffi::OsStr::from_bytes(b"\xff.toml"))
        .current_dir(repo())
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
}

/// The live coordination nodes and the player refuse what they cannot run before any node joins
/// a domain (no DDS traffic): flags of another kind, robots outside the team, sizes beyond the
/// documented limits, scenarios the ROS 2 nodes cannot play.
#[test]
fn ros2_coop_and_play_refuse_bad_settings_clearly() {
    for (args, want) in [
        (
            vec!["ros2", "coop", "map", "--robots", "2", "--gate", "0.9"],
            "--gate is a flag of `ros2 coop localize`, not of `ros2 coop map`",
        ),
        (
            vec!["ros2", "coop", "localize", "--robots", "4", "--bundle", "3"],
            "--bundle is a flag of `ros2 coop allocate`",
        ),
        (
            vec!["ros2", "coop", "localize", "--robots", "4", "--host", "2-7"],
            "robot 4 is not in a team of 4",
        ),
        (
            vec!["ros2", "coop", "allocate", "--robots", "4", "--host", "3-1"],
            "--host: `3-1` is not a robot number or range",
        ),
        (
            vec!["ros2", "coop", "allocate", "--robots", "0"],
            "robots must be 1 to 1000, got 0",
        ),
        (
            vec!["ros2", "coop", "localize", "--robots", "1001"],
            "robots must be 1 to 1000",
        ),
        (
            vec!["ros2", "coop", "map", "--robots", "2", "--host", "1"],
            "--host is for localize and allocate",
        ),
        (
            vec![
                "ros2",
                "coop",
                "map",
                "--robots",
                "3",
                "--init-pose=1,2,0",
                "--init-pose=0,0,0",
            ],
            "give one initial pose per robot (3), or robot 0's alone",
        ),
        (
            vec!["ros2", "coop", "map", "--robots", "2", "--init-pose=1,2"],
            "--init-pose `1,2`: give x,y,theta",
        ),
        (
            vec![
                "ros2",
                "coop",
                "map",
                "--robots",
                "2",
                "--map-size",
                "1000",
                "--resolution",
                "0.01",
            ],
            "at most 8000 cells a side",
        ),
        (
            vec!["ros2", "coop", "localize", "--robots", "2", "--gate", "1.5"],
            "--gate must be within (0, 1], got 1.5",
        ),
        (
            vec![
                "ros2", "coop", "allocate", "--robots", "2", "--period", "20",
            ],
            "--period must be within [0.001, 10], got 20",
        ),
        (
            vec!["ros2", "play", "allocate", "examples/coop/allocate.toml"],
            "a scenario with walls cannot be played",
        ),
        (
            vec![
                "ros2",
                "play",
                "localize",
                "examples/coop/localize.toml",
                "--speed",
                "0",
            ],
            "--speed must be within [0.001, 1000], got 0",
        ),
        (
            vec!["ros2", "play", "map", "examples/coop/nosuch.toml"],
            "cannot read `examples/coop/nosuch.toml`",
        ),
    ] {
        let o = run(&args);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
}

/// The second seed's ground formation without DDS: the files, and a formation reached and kept.
#[test]
fn sim_ground_runs_the_ground_formation_offline() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("g");
    let o = run(&[
        "sim",
        "--ground",
        "--robots",
        "6",
        "--shape",
        "line",
        "--seconds",
        "60",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let states = std::fs::read_to_string(out.join("states.csv")).unwrap();
    assert_eq!(
        states.lines().count(),
        1 + 6 * 600,
        "10 rows a second per robot"
    );
    let r = json(&out.join("report.json"));
    assert!(r["worst_error_last_third_m"].as_f64().unwrap() < 0.1, "{r}");
    // Held in a line 2 m apart: the last second's closest pair is the spacing.
    let metrics = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    let last: Vec<f64> = metrics
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap())
        .collect();
    assert!((last[2] - 2.0).abs() < 0.05, "closest pair {}", last[2]);
    assert!(out.join("formation.png").exists());
    for (args, want) in [
        (
            vec!["sim", "--ground", "--shape", "hexagon"],
            "--shape must be triangle, line or circle",
        ),
        (
            vec!["sim", "--ground", "--robots", "0"],
            "--robots within 1–1000",
        ),
        (vec!["sim", "--ground", "--seconds=-1"], "--seconds within"),
        (
            vec!["sim", "examples/seed-demo.toml", "--ground"],
            "cannot be used with",
        ),
    ] {
        let mut a = args.clone();
        a.extend(["--out", out.to_str().unwrap()]);
        let o = run(&a);
        assert!(
            !o.status.success() && text(&o.stderr).contains(want),
            "{args:?}: {}",
            text(&o.stderr)
        );
    }
}

/// A light program from the show file to the files a show tool reads: `plan` writes
/// `lights.json`, the per-drone CSVs carry the fades and effects, the GIF and the viewer take
/// the tracks, and a replan (which has none yet) falls back to each phase's colours.
#[test]
fn light_programs_reach_the_exports_and_the_pictures() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("lights");
    let o = plan_ok("examples/lights.toml", &out, "2");
    assert!(
        text(&o.stdout).contains("lights.json"),
        "{}",
        text(&o.stdout)
    );
    let lights = json(&out.join("lights.json"));
    assert_eq!(lights["format"], "aeroswarm-lights");
    assert_eq!(lights["drones"].as_array().unwrap().len(), 24);
    let plan = json(&out.join("plan.json"));
    let phase = |name: &str| {
        plan["phases"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["name"] == name)
            .unwrap()
            .clone()
    };
    let ring = phase("ring");
    let arrive = ring["start_s"].as_f64().unwrap() + ring["transition_s"].as_f64().unwrap();
    // The upright grid takes its colours from the picture: the sun and the sky's shades.
    let sunset: std::collections::BTreeSet<String> = phase("sunset")["colors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap().to_string())
        .collect();
    assert!(
        sunset.len() >= 5 && sunset.contains("#ffdc3c"),
        "{sunset:?}"
    );
    let csv = dir.path().join("csv");
    let o = run(&[
        "export",
        out.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
        "--rate",
        "20",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let rows: Vec<Vec<f64>> = std::fs::read_to_string(csv.join("drone_5.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let at = |t: f64| {
        let r = rows
            .iter()
            .min_by(|a, b| (a[0] - t).abs().total_cmp(&(b[0] - t).abs()))
            .unwrap();
        [r[4], r[5], r[6]]
    };
    // Off on the ground; the ring's blink: white, gold, white every quarter second.
    assert_eq!(at(0.0), [0.0, 0.0, 0.0]);
    assert_eq!(at(arrive + 1.1), [255.0, 255.0, 255.0]);
    assert_eq!(at(arrive + 1.35), [255.0, 204.0, 0.0]);
    assert_eq!(at(arrive + 1.6), [255.0, 255.0, 255.0]);
    // Half way through the ring's eased transition: between the line's colour and gold.
    let mid = at(ring["start_s"].as_f64().unwrap() + ring["transition_s"].as_f64().unwrap() / 2.0);
    assert!(mid != [255.0, 204.0, 0.0] && mid[1] > 0.0, "{mid:?}");
    let d = out.to_str().unwrap();
    let o = run(&["render", d, "--fps", "1", "--size", "160x120"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let o = run(&["view", d, "--source", "plan"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let page = std::fs::read_to_string(out.join("viewer.html")).unwrap();
    assert!(
        page.contains("\"lights\":{\"fade\""),
        "the page carries the tracks"
    );
    // A replan carries the light tracks: before the loss every drone shows its own, after it
    // the one of the slot it flies — at every moment a colour one of the original drones shows.
    let again = dir.path().join("again");
    let o = run(&[
        "replan",
        d,
        "--lost",
        "3",
        "--at",
        &format!("{arrive}"),
        "--out",
        again.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}{}", text(&o.stdout), text(&o.stderr));
    assert!(again.join("lights.json").exists());
    let csv2 = dir.path().join("csv2");
    let o = run(&[
        "export",
        again.to_str().unwrap(),
        "--csv",
        csv2.to_str().unwrap(),
        "--rate",
        "20",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let colours = |dir: &Path, d: usize| -> Vec<[u8; 3]> {
        std::fs::read_to_string(dir.join(format!("drone_{d}.csv")))
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| {
                let v: Vec<f64> = l.split(',').map(|v| v.parse().unwrap()).collect();
                [v[4] as u8, v[5] as u8, v[6] as u8]
            })
            .collect()
    };
    let before: Vec<Vec<[u8; 3]>> = (0..24).map(|d| colours(&csv, d)).collect();
    let ids: Vec<usize> = json(&again.join("plan.json"))["original_ids"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    let from = (arrive * 20.0).round() as usize;
    for (k, &id) in ids.iter().enumerate() {
        let after = colours(&csv2, k);
        assert_eq!(
            after[..from],
            before[id][..from],
            "drone {k} before the loss"
        );
        for (i, c) in after.iter().enumerate().skip(from) {
            assert!(
                before.iter().any(|b| b.get(i) == Some(c)),
                "drone {k} at sample {i} shows {c:?}, which no original drone does"
            );
        }
    }
}

/// Cues: formations reached on the clock (the hold before lengthened), snapped to the beat
/// grid; a cue too soon is a warning (an error with strict timing) that names the formation,
/// the cue and the arrival; a replan keeps every cue.
#[test]
fn cues_are_met_snapped_to_the_beat_and_kept_by_replan() {
    let dir = tempfile::tempdir().unwrap();
    let show = |timing: &str, second_cue: &str| {
        format!(
            "version = 1\nname = \"cues\"\ndrones = 8\n\n[start]\nkind = \"grid\"\nspacing = 2.5\n\n\
             [limits]\nmin_separation = 1.5\n\n[planner]\ntiming = \"{timing}\"\nbeat = {{ bpm = 120.0, offset = 0.25 }}\n\n\
             [[formations]]\nname = \"ring\"\npattern = {{ kind = \"circle\", radius = 5.0 }}\n\
             placement = {{ centre = [0.0, 0.0, 10.0] }}\ntransition = \"auto\"\nat = \"0:20.1\"\n\n\
             [[formations]]\nname = \"line\"\npattern = {{ kind = \"line\", length = 14.0 }}\n\
             placement = {{ centre = [0.0, 0.0, 12.0] }}\ntransition = 6.0\nhold = 4.0\nat = {second_cue}\n\n\
             [[formations]]\nname = \"high\"\npattern = {{ kind = \"circle\", radius = 6.0 }}\n\
             placement = {{ centre = [0.0, 0.0, 16.0] }}\ntransition = \"auto\"\n"
        )
    };
    let path = dir.path().join("cues.toml");
    std::fs::write(&path, show("stretch", "{ beat = 80 }")).unwrap();
    let o = run(&["validate", path.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    // 20.1 s is beat 39.7: snapped to beat 40 at 20.25 s.
    assert!(
        text(&o.stderr).contains("cue 0:20.100 snapped to beat 40 at 0:20.250"),
        "{}",
        text(&o.stderr)
    );
    let out = dir.path().join("p");
    let o = run(&[
        "plan",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--rate",
        "1",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        !text(&o.stderr).contains("reached at"),
        "{}",
        text(&o.stderr)
    );
    let plan = json(&out.join("plan.json"));
    let phases = plan["phases"].as_array().unwrap().clone();
    let arrival = |p: &serde_json::Value| {
        p["start_s"].as_f64().unwrap() + p["transition_s"].as_f64().unwrap()
    };
    let by = |name: &str| phases.iter().find(|p| p["name"] == name).unwrap().clone();
    assert!(
        (arrival(&by("ring")) - 20.25).abs() < 1e-6,
        "{}",
        by("ring")
    );
    assert!(
        (arrival(&by("line")) - 40.25).abs() < 1e-6,
        "{}",
        by("line")
    );
    assert_eq!(by("line")["cue_s"], 40.25);
    assert!(
        by("takeoff")["hold_s"].as_f64().unwrap() > 1.0,
        "the takeoff's hold waits for the cue"
    );
    assert_eq!(json(&out.join("certificate.json"))["certified"], true);
    // A replan after a loss keeps both cues and the end.
    let again = dir.path().join("r");
    let o = run(&[
        "replan",
        out.to_str().unwrap(),
        "--lost",
        "2",
        "--at",
        "21",
        "--out",
        again.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}{}", text(&o.stdout), text(&o.stderr));
    let r = json(&again.join("plan.json"));
    let rp = r["phases"].as_array().unwrap();
    let line = rp.iter().find(|p| p["name"] == "line").unwrap();
    assert!((arrival(line) - 40.25).abs() < 1e-6, "{line}");
    assert_eq!(r["duration_s"], plan["duration_s"]);
    // Too soon: the line one beat after the ring cannot be flown in time.
    std::fs::write(&path, show("stretch", "\"0:20.75\"")).unwrap();
    let o = run(&[
        "plan",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--rate",
        "1",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let said = text(&o.stderr);
    assert!(
        said.contains("warning: formation `line`: cue 0:20.750 (20.750 s), reached at")
            && said.contains("the earliest the limits and the separation allow"),
        "{said}"
    );
    std::fs::write(&path, show("strict", "\"0:20.75\"")).unwrap();
    let strict = dir.path().join("s");
    let o = run(&[
        "plan",
        path.to_str().unwrap(),
        "--out",
        strict.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("formation `line`: cue 0:20.750"),
        "{}",
        text(&o.stderr)
    );
    assert!(
        !strict.join("trajectories.json").exists(),
        "nothing written"
    );
}

/// `export --skyc` writes Skybrush's compiled show, read back independently by Skybrush's
/// rules (`crates/vehicles/tests/check_skyc.py`: the ZIP, the Bézier points in NWU against the
/// plan's samples, the light bytecode against lights.json, the cues).
#[test]
fn skyc_export_reads_back_by_skybrush_rules() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("lights");
    plan_ok("examples/lights.toml", &out, "5");
    let skyc = dir.path().join("show.skyc");
    let o = run(&[
        "export",
        out.to_str().unwrap(),
        "--skyc",
        skyc.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains("Skybrush show (24 drones"),
        "{}",
        text(&o.stdout)
    );
    let o = std::process::Command::new("python3")
        .arg(repo().join("crates/vehicles/tests/check_skyc.py"))
        .arg(&skyc)
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        o.status.success() && text(&o.stdout).contains("skyc: 4 checks passed"),
        "{}{}",
        text(&o.stdout),
        text(&o.stderr)
    );
    let o = run(&[
        "export",
        out.to_str().unwrap(),
        "--skyc",
        skyc.to_str().unwrap(),
        "--skyc-tolerance",
        "5",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("--skyc-tolerance must be within"),
        "{}",
        text(&o.stderr)
    );
}

/// Headings leave the plan in every export that has a yaw channel: `.skyc` yawControl (read
/// back by Skybrush's rules against the planned blends), the per-drone CSV's `yaw_deg`; the
/// certificate reports the peak rate within the show's limit.
#[test]
fn headings_reach_the_exports() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("heading");
    plan_ok("examples/heading.toml", &out, "5");
    let cert: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("certificate.json")).unwrap()).unwrap();
    let peak = cert["max_yaw_rate_rad_s"].as_f64().unwrap();
    assert!(
        peak > 0.5 && peak <= 60f64.to_radians() * (1.0 + 1e-9),
        "{peak}"
    );
    let skyc = dir.path().join("show.skyc");
    let csv = dir.path().join("csv");
    let o = run(&[
        "export",
        out.to_str().unwrap(),
        "--skyc",
        skyc.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let o = std::process::Command::new("python3")
        .arg(repo().join("crates/vehicles/tests/check_skyc.py"))
        .arg(&skyc)
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        o.status.success() && text(&o.stdout).contains("skyc: 5 checks passed"),
        "{}{}",
        text(&o.stdout),
        text(&o.stderr)
    );
    // Drone 0 holds the ring facing its centre: its CSV yaw points from it to (0, 0).
    let rows = std::fs::read_to_string(csv.join("drone_0.csv")).unwrap();
    assert!(
        rows.starts_with("t,x,y,z,r,g,b,yaw_deg\n"),
        "{}",
        &rows[..40]
    );
    let on_ring: Vec<Vec<f64>> = rows
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .filter(|r: &Vec<f64>| (r[3] - 12.0).abs() < 1e-4 && (r[1].hypot(r[2]) - 8.0).abs() < 1e-3)
        .collect();
    assert!(on_ring.len() > 10, "{}", on_ring.len());
    for r in on_ring {
        let want = (-r[2]).atan2(-r[1]).to_degrees();
        let diff = (r[7] - want + 540.0).rem_euclid(360.0) - 180.0;
        assert!(diff.abs() < 0.01, "{r:?}: {want}");
    }
    // Imported back: the yaw of every drone checked against the file's maxYawRate, and the
    // same headings as the export's CSV (same 5 Hz times) within the setpoints' 0.25°.
    let imp = dir.path().join("imported");
    let o = run(&[
        "import",
        skyc.to_str().unwrap(),
        "--out",
        imp.to_str().unwrap(),
        "--csv-rate",
        "10",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains("yaw of 24 drones at most 59.9"),
        "{}",
        text(&o.stdout)
    );
    let positions = std::fs::read_to_string(imp.join("positions.csv")).unwrap();
    assert!(positions.starts_with("drone,t,x,y,z,yaw_deg\n"));
    let exported: Vec<f64> = rows
        .lines()
        .skip(1)
        .map(|l| l.rsplit(',').next().unwrap().parse().unwrap())
        .collect();
    let imported: Vec<f64> = positions
        .lines()
        .skip(1)
        .filter(|l| l.starts_with("0,"))
        .map(|l| l.rsplit(',').next().unwrap().parse().unwrap())
        .collect();
    assert_eq!(exported.len(), imported.len());
    let worst = exported
        .iter()
        .zip(&imported)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 0.3, "imported yaw strays {worst}°");
    // Drone 3 told to turn twice as fast: refused, named.
    let fast = dir.path().join("fast.skyc");
    edit_skyc(&skyc, &fast, |v| {
        let sp = v["swarm"]["drones"][3]["settings"]["yawControl"]["setpoints"]
            .as_array_mut()
            .unwrap();
        for p in sp.iter_mut() {
            let t = p[0].as_f64().unwrap();
            p[0] = serde_json::json!(t / 2.0);
        }
    });
    let o = run(&[
        "import",
        fast.to_str().unwrap(),
        "--out",
        dir.path().join("f").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(4), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("drone 3 turns at"),
        "{}",
        text(&o.stderr)
    );
}

/// After a gap-fill the headings of the rest are planned again for the paths the drones now
/// fly: in every formation after the loss each drone faces its centre, away from it, or the way
/// it came, computed here from the new trajectories alone; the new plan certifies.
#[test]
fn headings_are_planned_again_after_a_gap_fill() {
    use aeroswarm_plan::yaw::{Heading, sample, wrap_difference};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("heading");
    plan_ok("examples/heading.toml", &out, "5");
    for (lost, at) in [("5", "5"), ("10", "20"), ("3", "27"), ("17", "35")] {
        let new = dir.path().join(format!("lost-{lost}"));
        let o = run(&[
            "replan",
            out.to_str().unwrap(),
            "--lost",
            lost,
            "--at",
            at,
            "--out",
            new.to_str().unwrap(),
        ]);
        assert!(
            o.status.success(),
            "lost {lost} at {at}: {}",
            text(&o.stderr)
        );
        assert_eq!(json(&new.join("certificate.json"))["certified"], true);
        let file: aeroswarm_plan::file::TrajectoriesFile =
            serde_json::from_slice(&std::fs::read(new.join("trajectories.json")).unwrap()).unwrap();
        let (plan, _) = file.to_plan().unwrap();
        assert_eq!(plan.yaw.len(), 23);
        let summary = json(&new.join("plan.json"));
        let from = summary["lost"]["replanned_from_s"].as_f64().unwrap();
        let mut checked = 0;
        for ph in summary["phases"].as_array().unwrap() {
            let Some(h) = ph.get("heading") else { continue };
            let heading: Heading = serde_json::from_value(h.clone()).unwrap();
            let (t0, tr) = (
                ph["start_s"].as_f64().unwrap(),
                ph["transition_s"].as_f64().unwrap(),
            );
            if t0 < from {
                continue;
            }
            // On arrival every drone faces its heading (a turn for a `travel` formation after
            // it may start later in the hold).
            let arrive = t0 + tr;
            for d in 0..plan.segments.len() {
                let (a, b) = (
                    plan.sample(d, t0).position,
                    plan.sample(d, t0 + tr).position,
                );
                let v = match heading {
                    Heading::Centre { centre } => aeroswarm_types::Vec3::from(centre) - b,
                    Heading::Outward { centre } => b - aeroswarm_types::Vec3::from(centre),
                    Heading::Travel => b - a,
                    Heading::Fixed { yaw_rad } => {
                        aeroswarm_types::Vec3::new(yaw_rad.cos(), yaw_rad.sin(), 0.0)
                    }
                };
                if v.xy().norm() < 0.01 {
                    continue;
                }
                let got = sample(&plan.yaw[d], arrive).0;
                let err = wrap_difference(got, v.y.atan2(v.x)).abs();
                assert!(
                    err < 1e-6,
                    "lost {lost}: drone {d}, {}: off by {err} rad",
                    ph["name"]
                );
                checked += 1;
            }
        }
        assert!(checked >= 23, "lost {lost}: {checked} checked");
    }
}

/// Bad headings are refused at their line and column; a turn too long for its transition is
/// a warning with the numbers, and an error with strict timing.
#[test]
fn headings_are_checked_and_late_turns_reported() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(repo().join("examples/heading.toml")).unwrap();
    for (from, to, want) in [
        ("heading = \"centre\"", "heading = \"sideways\"", "heading"),
        ("heading = \"centre\"", "heading = 1e300", "finite angle"),
        (
            "heading_deg = 90.0",
            "heading_deg = 90.0\nheading = \"travel\"",
            "not both",
        ),
        (
            "max_yaw_rate_deg = 60.0",
            "max_yaw_rate_deg = 0.0",
            "max_yaw_rate_deg",
        ),
        (
            "max_yaw_rate_deg = 60.0",
            "max_yaw_rate_deg = 1e9",
            "MAX_YAW_RATE_RAD_S",
        ),
    ] {
        assert!(base.contains(from), "{from}");
        let path = dir.path().join("bad.toml");
        std::fs::write(&path, base.replacen(from, to, 1)).unwrap();
        let o = run(&["validate", path.to_str().unwrap()]);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{to}: {err}");
        assert!(
            err.contains(want) && err.contains("bad.toml:"),
            "{to}: {err}"
        );
    }
    // 20 deg/s: the outward half-turn needs 15/8 * 180 / 20 = 16.9 s, the transition has 8.
    let slow = base.replacen("max_yaw_rate_deg = 60.0", "max_yaw_rate_deg = 20.0", 1);
    let path = dir.path().join("slow.toml");
    std::fs::write(&path, &slow).unwrap();
    let o = run(&[
        "plan",
        path.to_str().unwrap(),
        "--out",
        dir.path().join("p").to_str().unwrap(),
    ]);
    let err = text(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(
        err.contains("warning: formation `wide ring`: heading reached")
            && err.contains("the longest turn takes 16.88 s"),
        "{err}"
    );
    let plan: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("p/plan.json")).unwrap()).unwrap();
    let late: Vec<f64> = plan["phases"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|p| p["heading_late_s"].as_f64())
        .collect();
    assert!(
        !late.is_empty() && late.iter().all(|&v| v > 0.0),
        "{late:?}"
    );
    let strict = slow.replacen("[limits]", "[planner]\ntiming = \"strict\"\n\n[limits]", 1);
    std::fs::write(&path, strict).unwrap();
    let o = run(&[
        "plan",
        path.to_str().unwrap(),
        "--out",
        dir.path().join("q").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("heading reached"),
        "{}",
        text(&o.stderr)
    );
    assert!(!dir.path().join("q/trajectories.json").exists());
}

/// Rewrites `show.json` inside a `.skyc` with `edit`.
fn edit_skyc(from: &Path, to: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    use std::io::{Read, Write};
    let mut zip = zip::ZipArchive::new(std::fs::File::open(from).unwrap()).unwrap();
    let mut text = String::new();
    zip.by_name("show.json")
        .unwrap()
        .read_to_string(&mut text)
        .unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    edit(&mut v);
    let mut w = zip::ZipWriter::new(std::fs::File::create(to).unwrap());
    w.start_file("show.json", zip::write::SimpleFileOptions::default())
        .unwrap();
    w.write_all(v.to_string().as_bytes()).unwrap();
    w.finish().unwrap();
}

/// `import` checks a `.skyc` with aeroswarm's certificate: the show aeroswarm exported comes
/// back certified with the plan's closest approach and its colours; the same file with one
/// drone's trajectory moved onto another's is refused (exit 4, the pair named); a file without
/// the limits to check against, or one that is broken, says what and where (exit 1).
#[test]
fn import_certifies_a_skyc_and_catches_a_tampered_one() {
    let dir = tempfile::tempdir().unwrap();
    let (plan, skyc) = plan_and_skyc("examples/lights.toml", dir.path());
    let out = dir.path().join("imported");
    let o = run(&[
        "import",
        skyc.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--csv-rate",
        "5",
    ]);
    assert!(o.status.success(), "{}{}", text(&o.stdout), text(&o.stderr));
    assert!(text(&o.stdout).contains("24 drones") && text(&o.stdout).contains("CERTIFIED"));
    let imported = json(&out.join("import.json"));
    let planned = json(&plan.join("certificate.json"));
    let (got, want) = (
        imported["certificate"]["min_separation_m"]
            .as_f64()
            .unwrap(),
        planned["min_separation_m"].as_f64().unwrap(),
    );
    assert!(
        (got - want).abs() < 0.011,
        "closest {got} m imported, {want} m planned"
    );
    assert_eq!(imported["drones"], 24);
    // Positions within the export's tolerance (0.01 m) of the plan's samples, colours those of
    // the plan's lights.json away from key times.
    let planned_csv = std::fs::read_to_string(plan.join("trajectories.csv")).unwrap();
    let imported_csv = std::fs::read_to_string(out.join("positions.csv")).unwrap();
    for t in [0.0, 7.4, 20.2, 33.0] {
        let (a, b) = (
            positions_at(&planned_csv, t),
            positions_at(&imported_csv, t),
        );
        assert_eq!(a.len(), 24);
        for ((d, p), (e, q)) in a.iter().zip(&b) {
            assert_eq!(d, e);
            let dist = (0..3).map(|i| (p[i] - q[i]).powi(2)).sum::<f64>().sqrt();
            assert!(dist < 0.011, "drone {d} at {t} s: {dist} m apart");
        }
    }
    let (lp, li) = (
        json(&plan.join("lights.json")),
        json(&out.join("lights.json")),
    );
    let color = |l: &serde_json::Value, d: usize, t: f64| -> Vec<f64> {
        let keys = l["drones"][d].as_array().unwrap();
        let k = keys.iter().rposition(|k| k["t"].as_f64().unwrap() <= t);
        let Some(k) = k else { return vec![0.0; 3] };
        let rgb = |k: &serde_json::Value| -> Vec<f64> {
            k["rgb"]
                .as_array()
                .unwrap()
                .iter()
                .map(|c| c.as_f64().unwrap())
                .collect()
        };
        match keys.get(k + 1) {
            Some(n) if keys[k]["fade"].as_bool().unwrap() => {
                let (t0, t1) = (keys[k]["t"].as_f64().unwrap(), n["t"].as_f64().unwrap());
                let u = (t - t0) / (t1 - t0);
                rgb(&keys[k])
                    .iter()
                    .zip(rgb(n))
                    .map(|(a, b)| a + (b - a) * u)
                    .collect()
            }
            _ => rgb(&keys[k]),
        }
    };
    for d in 0..24 {
        for t in [3.3, 12.1, 25.7, 41.9] {
            let (a, b) = (color(&lp, d, t), color(&li, d, t));
            let off = a
                .iter()
                .zip(&b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            assert!(
                off <= 3.0,
                "drone {d} at {t} s: {a:?} planned, {b:?} imported"
            );
        }
    }

    // Drone 1 flies drone 0's trajectory: caught.
    let tampered = dir.path().join("tampered.skyc");
    edit_skyc(&skyc, &tampered, |v| {
        let t0 = v["swarm"]["drones"][0]["settings"]["trajectory"].clone();
        v["swarm"]["drones"][1]["settings"]["trajectory"] = t0;
    });
    let o = run(&[
        "import",
        tampered.to_str().unwrap(),
        "--out",
        dir.path().join("t").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(4), "{}", text(&o.stderr));
    assert!(
        text(&o.stderr).contains("NOT CERTIFIED") && text(&o.stderr).contains("\"drones\":[0,1]"),
        "{}",
        text(&o.stderr)
    );
    // No limits in the file: named, and given on the command line they are used.
    let bare = dir.path().join("bare.skyc");
    edit_skyc(&skyc, &bare, |v| {
        v["settings"].as_object_mut().unwrap().remove("validation");
    });
    let o = run(&[
        "import",
        bare.to_str().unwrap(),
        "--out",
        dir.path().join("b").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("give --separation"),
        "{}",
        text(&o.stderr)
    );
    let o = run(&[
        "import",
        bare.to_str().unwrap(),
        "--out",
        dir.path().join("b").to_str().unwrap(),
        "--separation",
        "1.5",
        "--max-speed-horizontal",
        "12",
        "--max-speed-vertical",
        "4",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    // Broken files: where and what.
    for (edit, want) in [
        (
            Box::new(|v: &mut serde_json::Value| {
                v["swarm"]["drones"][2]["settings"]["trajectory"]["points"][3][2] =
                    serde_json::json!([[0, 0, 1], [0, 0, 2], [0, 0, 3]]);
            }) as Box<dyn FnOnce(&mut serde_json::Value)>,
            "swarm.drones[2].settings.trajectory.points[3]`: 3 control points",
        ),
        (
            Box::new(|v: &mut serde_json::Value| {
                v["swarm"]["drones"][0]["settings"]["trajectory"]["points"][2][0] =
                    serde_json::json!(-5.0);
            }),
            "swarm.drones[0].settings.trajectory.points[2]`: time -5 s is -5.1 s after the point before it: a segment lasts 1 ms to 65.535 s",
        ),
        (
            Box::new(|v: &mut serde_json::Value| {
                v["swarm"]["drones"][1]["settings"]["lights"]["data"] = serde_json::json!("QkJC");
            }),
            "swarm.drones[1].settings.lights`: byte 0: unknown command code 0x42",
        ),
        (
            Box::new(|v: &mut serde_json::Value| v["version"] = serde_json::json!(2)),
            "`version`: version 2 is not 1",
        ),
    ] {
        let bad = dir.path().join("bad.skyc");
        edit_skyc(&skyc, &bad, edit);
        let o = run(&[
            "import",
            bad.to_str().unwrap(),
            "--out",
            dir.path().join("x").to_str().unwrap(),
        ]);
        assert_eq!(o.status.code(), Some(1), "{want}: {}", text(&o.stderr));
        assert!(
            text(&o.stderr).contains(want),
            "{want}: {}",
            text(&o.stderr)
        );
    }
    std::fs::write(dir.path().join("not.skyc"), "{}").unwrap();
    let o = run(&[
        "import",
        dir.path().join("not.skyc").to_str().unwrap(),
        "--out",
        dir.path().join("x").to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("not a .skyc archive"),
        "{}",
        text(&o.stderr)
    );
}

/// No-fly volumes: the example plans certified with the smallest distance from them reported,
/// and the simulator measures its drones against them; a formation point inside one, a
/// transition through one and a broken volume are each refused, naming the volume.
#[test]
fn no_fly_volumes_are_validated_certified_and_simulated() {
    let dir = tempfile::tempdir().unwrap();
    let show = std::fs::read_to_string(repo().join("examples/no-fly.toml")).unwrap();
    let plan = dir.path().join("plan");
    plan_ok("examples/no-fly.toml", &plan, "5");
    let cert = json(&plan.join("certificate.json"));
    let d = cert["no_fly_distance_m"].as_f64().unwrap();
    assert!(cert["certified"] == true && (2.0..40.0).contains(&d), "{d}");
    assert_eq!(
        json(&plan.join("trajectories.json"))["limits"]["no_fly"]["volumes"]
            .as_array()
            .unwrap()
            .len(),
        5
    );
    // The straight way to the far ring crosses the crane: flown round it, there and back.
    let phases = json(&plan.join("plan.json"))["phases"].clone();
    let repair = |name: &str| {
        phases
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["name"] == name)
            .unwrap()["repair"]
            .as_str()
            .unwrap_or("")
            .to_string()
    };
    for name in ["far ring", "landing approach"] {
        assert!(
            repair(name).starts_with("detour around the no-fly volumes: shifted by ("),
            "{name}: {}",
            repair(name)
        );
    }
    let sim = dir.path().join("sim");
    let o = run(&[
        "sim",
        "examples/no-fly.toml",
        "--out",
        sim.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let metrics = std::fs::read_to_string(sim.join("metrics.csv")).unwrap();
    let col = metrics
        .lines()
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == "obstacle_clearance_m")
        .unwrap();
    let least = metrics
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(col).unwrap().parse::<f64>().unwrap())
        .fold(f64::INFINITY, f64::min);
    assert!(least > 2.0 && least.is_finite(), "closest flown {least} m");

    let variant = |name: &str, from: &str, to: &str| {
        assert!(show.contains(from), "{from}");
        let path = dir.path().join(name);
        std::fs::write(&path, show.replacen(from, to, 1)).unwrap();
        path
    };
    // The tower in the middle of the line.
    let inside = variant("inside.toml", "centre = [48.0, 0.0]", "centre = [0.0, 0.0]");
    let o = run(&["validate", inside.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let e = text(&o.stderr);
    assert!(
        e.contains("formation `line`: point")
            && e.contains("limits.no_fly[0] (cylinder")
            && e.contains("within the no-fly clearance 2 m"),
        "{e}"
    );
    // A building where the repaired takeoff would fly out past the line's end: flown round.
    let across = variant(
        "across.toml",
        "min = [-56.0, -5.0, 0.0]\nmax = [-46.0, 5.0, 20.0]",
        "min = [22.5, -1.0, 0.0]\nmax = [24.0, 1.0, 30.0]",
    );
    let out = dir.path().join("across");
    let o = run(&[
        "plan",
        across.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let c = json(&out.join("certificate.json"));
    assert!(c["certified"] == true && c["no_fly_distance_m"].as_f64().unwrap() >= 2.0);
    // A wall from the ground to the ceiling across the whole geofence between the grid and
    // the far ring: no detour fits, and the certificate names the wall.
    let wall = variant(
        "wall.toml",
        "min = [23.0, -10.0, 0.0]\nmax = [25.0, 10.0, 18.0]",
        "min = [23.0, -70.0, 0.0]\nmax = [25.0, 70.0, 50.0]",
    );
    let out = dir.path().join("wall");
    let o = run(&[
        "plan",
        wall.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(4), "{}", text(&o.stderr));
    let c = json(&out.join("certificate.json"));
    let v = &c["violations"].as_array().unwrap()[0];
    assert!(
        v["kind"] == "no_fly" && v["volume"] == 4 && v["distance_m"].as_f64().unwrap() < 2.0,
        "{v}"
    );
    // A cylinder with no radius.
    let broken = variant("broken.toml", "radius = 3.0", "radius = -1.0");
    let o = run(&["validate", broken.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        text(&o.stderr).contains("limits.no_fly[0]") && text(&o.stderr).contains("radius > 0"),
        "{}",
        text(&o.stderr)
    );
}

/// Drone `d` of a VVIZ file decoded by its documented rules: home plus the running sum of
/// the deltas, each sample `dt` after the one before; `(t, [x, y, z] (ENU), heading°)`.
fn vviz_track(v: &serde_json::Value, d: usize) -> Vec<(f64, [f64; 3], Option<f64>)> {
    let a = &v["performances"][d]["agentDescription"];
    let num = |x: &serde_json::Value| x.as_f64().unwrap();
    let (mut t, mut p) = (0.0, [num(&a["homeX"]), num(&a["homeY"]), num(&a["homeZ"])]);
    let mut h = a.get("homeH").map(num);
    let mut out = Vec::new();
    for s in a["agentTraversal"].as_array().unwrap() {
        t += num(&s["dt"]);
        p = [
            p[0] + num(&s["dx"]),
            p[1] + num(&s["dy"]),
            p[2] + num(&s["dz"]),
        ];
        h = h.map(|h| h + s.get("dh").map_or(0.0, num));
        // The file's x right (east), y up, z into the scene (north) back to ENU.
        out.push((t, [p[0], p[2], p[1]], h));
    }
    out
}

/// Drone `d`'s colour frames of a VVIZ file, read as Verge documents `frames` (how many frames
/// a colour holds).
fn vviz_frames(v: &serde_json::Value, d: usize) -> Vec<[f64; 3]> {
    let mut out = Vec::new();
    for s in v["performances"][d]["payloadDescription"][0]["payloadActions"]
        .as_array()
        .unwrap()
    {
        let c = [
            s["r"].as_f64().unwrap(),
            s["g"].as_f64().unwrap(),
            s["b"].as_f64().unwrap(),
        ];
        let n = s.get("frames").map_or(1, |f| f.as_u64().unwrap());
        out.extend(std::iter::repeat_n(c, n as usize));
    }
    out
}

/// The VVIZ export decoded by the format's rules gives the plan's positions, headings and
/// colours: the same samples as the per-drone CSV (same rate) within the file's millimetre and
/// the CSV's 0.1 mm, headings within 0.01°, every colour frame.
#[test]
fn vviz_decodes_to_the_plan() {
    let dir = tempfile::tempdir().unwrap();
    for (show, drones) in [("examples/lights.toml", 24), ("examples/heading.toml", 24)] {
        let out = dir.path().join("plan");
        plan_ok(show, &out, "5");
        let (vviz, csv) = (dir.path().join("show.vviz"), dir.path().join("csv"));
        let o = run(&[
            "export",
            out.to_str().unwrap(),
            "--vviz",
            vviz.to_str().unwrap(),
            "--csv",
            csv.to_str().unwrap(),
            "--rate",
            "10",
            "--vviz-color-rate",
            "10",
        ]);
        assert!(o.status.success(), "{show}: {}", text(&o.stderr));
        assert!(
            text(&o.stdout).contains("Finale 3D VVIZ show (24 drones"),
            "{}",
            text(&o.stdout)
        );
        let v = json(&vviz);
        assert_eq!(v["version"], "1.0");
        assert_eq!(v["performances"].as_array().unwrap().len(), drones);
        let headings = show.contains("heading");
        for d in [0, 7, 23] {
            let rows: Vec<Vec<f64>> = std::fs::read_to_string(csv.join(format!("drone_{d}.csv")))
                .unwrap()
                .lines()
                .skip(1)
                .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
                .collect();
            let track = vviz_track(&v, d);
            assert!(track.len() < rows.len(), "{show}: holds are not compressed");
            // Between samples the track is a line: a still stretch is its two ends.
            let at = |t: f64| {
                let i = track
                    .partition_point(|s| s.0 < t - 1e-6)
                    .min(track.len() - 1);
                if (track[i].0 - t).abs() < 1e-6 || i == 0 {
                    return (track[i].1, track[i].2);
                }
                let (a, b) = (&track[i - 1], &track[i]);
                let s = (t - a.0) / (b.0 - a.0);
                let lerp = |x: f64, y: f64| x + (y - x) * s;
                (
                    [
                        lerp(a.1[0], b.1[0]),
                        lerp(a.1[1], b.1[1]),
                        lerp(a.1[2], b.1[2]),
                    ],
                    a.2.zip(b.2).map(|(x, y)| lerp(x, y)),
                )
            };
            for r in &rows {
                let (p, h) = at(r[0]);
                let err = (0..3).map(|k| (p[k] - r[1 + k]).abs()).fold(0.0, f64::max);
                assert!(err < 6e-4, "{show} drone {d} at {}: {p:?} vs {r:?}", r[0]);
                if headings {
                    let h = h.expect("headings carried");
                    assert!(
                        (h - 90.0 - r[7]).abs() < 0.011,
                        "{show} drone {d} at {}: {h}",
                        r[0]
                    );
                } else {
                    assert!(h.is_none());
                }
            }
            let frames = vviz_frames(&v, d);
            for (k, r) in rows.iter().enumerate().take(rows.len() - 1) {
                assert_eq!(frames[k], [r[4], r[5], r[6]], "{show} drone {d} frame {k}");
            }
        }
    }
    let o = run(&[
        "export",
        dir.path().join("plan").to_str().unwrap(),
        "--vviz",
        "x.vviz",
        "--vviz-color-rate",
        "0.5",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("--vviz-color-rate must be within [1, 1000] Hz"));
}

/// `import --no-fly`: a venue's volumes checked against a Skybrush show. The no-fly example,
/// exported, imports certified against its own crane and tower; a balloon where the ring holds
/// is a `no_fly` violation (exit 4, the volume named); a broken volumes file is refused at its
/// line.
#[test]
fn imported_shows_are_checked_against_no_fly_volumes() {
    let dir = tempfile::tempdir().unwrap();
    let (_, skyc) = plan_and_skyc("examples/no-fly.toml", dir.path());
    let venue = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let crane_and_tower = "no_fly_clearance = 2.0\n\n\
        [[no_fly]]\nkind = \"box\"\nmin = [23.0, -10.0, 0.0]\nmax = [25.0, 10.0, 18.0]\n\n\
        [[no_fly]]\nkind = \"cylinder\"\ncentre = [48.0, 0.0]\nradius = 3.0\nz = [0.0, 35.0]\n";
    let import = |volumes: &Path, out: &str| {
        let out = dir.path().join(out);
        let o = run(&[
            "import",
            skyc.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--no-fly",
            volumes.to_str().unwrap(),
            // The export certifies its pieces with the limits 2 % wider, and a `.skyc`
            // carries no acceleration limit.
            "--max-accel",
            "4.08",
        ]);
        (o, out)
    };
    let (o, out) = import(&venue("venue.toml", crane_and_tower), "ok");
    assert!(o.status.success(), "{}{}", text(&o.stdout), text(&o.stderr));
    let j = json(&out.join("import.json"));
    assert_eq!(j["no_fly"]["volumes"], 2);
    assert_eq!(j["no_fly"]["clearance_m"], 2.0);
    let d = j["certificate"]["no_fly_distance_m"].as_f64().unwrap();
    assert!((2.0..10.0).contains(&d), "{d}");
    // A balloon in the ring's middle, where no aeroswarm plan would have gone.
    let balloon = "[[no_fly]]\nkind = \"sphere\"\ncentre = [0.0, 8.0, 14.0]\nradius = 1.0\n";
    let (o, out) = import(&venue("balloon.toml", balloon), "balloon");
    assert_eq!(o.status.code(), Some(4), "{}", text(&o.stderr));
    let j = json(&out.join("import.json"));
    assert_eq!(
        j["no_fly"]["clearance_m"], 0.75,
        "half the separation by default"
    );
    let v = &j["certificate"]["violations"].as_array().unwrap()[0];
    assert!(v["kind"] == "no_fly" && v["volume"] == 0, "{v}");
    // A cylinder with no radius, on line 4 of its file.
    let broken = "no_fly_clearance = 2.0\n\n[[no_fly]]\nkind = \"cylinder\"\ncentre = [1.0, 2.0]\nradius = -1.0\nz = [0.0, 5.0]\n";
    let (o, _) = import(&venue("broken.toml", broken), "broken");
    assert_eq!(o.status.code(), Some(1));
    let e = text(&o.stderr);
    assert!(
        e.contains("broken.toml:") && e.contains("no_fly[0]") && e.contains("radius"),
        "{e}"
    );
}

/// The show that uses every feature (`examples/finale.toml`: light programs, cues on a beat
/// grid, headings, a turning ring, a drifting picture, a rolling wheel, a no-fly tower):
/// planned and certified, its moving holds rigid, simulated, rendered, exported to every
/// format and read back — the `.skyc` re-certified with the tower and the Crazyswarm2 pieces
/// evaluated by an independent reader — each within its format's precision of the plan.
#[test]
fn a_show_with_every_feature_plans_flies_renders_exports_and_imports() {
    use aeroswarm_types::Vec3;
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan");
    plan_ok("examples/finale.toml", &plan, "5");
    let cert = json(&plan.join("certificate.json"));
    assert_eq!(cert["certified"], true, "{cert}");
    assert!(cert["no_fly_distance_m"].as_f64().unwrap() >= 2.0);
    assert!(cert["max_yaw_rate_rad_s"].as_f64().unwrap() > 0.0);
    let summary = json(&plan.join("plan.json"));
    let phases = summary["phases"].as_array().unwrap();
    let phase = |name: &str| phases.iter().find(|p| p["name"] == name).unwrap().clone();
    let (ring, wheel) = (phase("ring"), phase("wheel"));
    // The cues on the beat grid (120 bpm from 0.5 s): 12 s, and beat 114 = 57.5 s.
    let arrive = |p: &serde_json::Value| {
        p["start_s"].as_f64().unwrap() + p["transition_s"].as_f64().unwrap()
    };
    assert!((arrive(&ring) - 12.0).abs() < 1e-6 && (arrive(&wheel) - 57.5).abs() < 1e-6);
    let turned = ring["motion"]["angle_rad"].as_f64().unwrap();
    assert!((turned - std::f64::consts::PI).abs() < 1e-12, "{ring}");
    // Read with the library: the ring turns half round about its centre rigidly (every drone
    // ends opposite where it arrived) and the wheel about the north axis.
    let file: aeroswarm_plan::file::TrajectoriesFile =
        serde_json::from_slice(&std::fs::read(plan.join("trajectories.json")).unwrap()).unwrap();
    let (p, _) = file.to_plan().unwrap();
    let t0 = arrive(&ring);
    for d in 0..24 {
        let (a, b) = (p.sample(d, t0).position, p.sample(d, t0 + 16.0).position);
        let c = Vec3::new(0.0, 0.0, 15.0);
        assert!((b - (2.0 * c - a)).xy().norm() < 1e-9 && (b.z - a.z).abs() < 1e-9);
        let mid = p.sample(d, t0 + 8.0).position;
        assert!(((mid - c).xy().norm() - 10.0).abs() < 1e-9);
    }
    let tw = arrive(&wheel);
    for d in 0..24 {
        let (a, b) = (p.sample(d, tw).position, p.sample(d, tw + 12.0).position);
        // 108° about +y through the wheel's centre: y and the distance from the centre kept.
        let c = Vec3::new(0.0, 0.0, 20.0);
        assert!((a.y - b.y).abs() < 1e-9 && ((a - c).norm() - (b - c).norm()).abs() < 1e-9);
        let cos = (a - c).dot(&(b - c)) / (a - c).norm_squared();
        assert!((cos - 108f64.to_radians().cos()).abs() < 1e-9, "{cos}");
    }
    // Flown with the controllers, then drawn.
    let sim = dir.path().join("sim");
    let o = run(&[
        "sim",
        "examples/finale.toml",
        "--out",
        sim.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains("separation 1.5 m kept"),
        "{}",
        text(&o.stdout)
    );
    let o = run(&["render", sim.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(sim.join("swarm.gif").is_file() && sim.join("metrics.png").is_file());
    let html = plan.join("viewer.html");
    let o = run(&[
        "view",
        plan.to_str().unwrap(),
        "--out",
        html.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    // Every export.
    let out = dir.path().join("out");
    let path = |f: &str| out.join(f).to_str().unwrap().to_string();
    let o = run(&[
        "export",
        plan.to_str().unwrap(),
        "--crazyflie",
        &path("cf"),
        "--csv",
        &path("csv"),
        "--kml",
        &path("show.kml"),
        "--geojson",
        &path("show.geojson"),
        "--origin",
        "47.0,8.0,400",
        "--skyc",
        &path("show.skyc"),
        "--vviz",
        &path("show.vviz"),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    for f in ["show.kml", "show.geojson", "show.vviz", "csv/drone_0.csv"] {
        assert!(out.join(f).is_file(), "{f}");
    }
    // The Crazyswarm2 pieces, read back by the format's rules: within the fit's tolerance of
    // the plan through the turns, at 100 Hz.
    for d in [0, 11, 23] {
        let rows = std::fs::read_to_string(out.join(format!("cf/drone_{d}.csv"))).unwrap();
        let mut t0 = p.segments[d][0].t0;
        let mut worst = 0.0f64;
        for line in rows.lines().skip(1) {
            let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
            let poly = |a: usize, t: f64| (0..8).rev().fold(0.0, |s, k| s * t + v[1 + 8 * a + k]);
            let steps = (v[0] * 100.0).ceil() as usize;
            for k in 0..=steps {
                let t = v[0] * k as f64 / steps.max(1) as f64;
                let got = Vec3::new(poly(0, t), poly(1, t), poly(2, t));
                worst = worst.max((got - p.sample(d, t0 + t).position).norm());
            }
            t0 += v[0];
        }
        assert!(worst < 0.05, "drone {d}: {worst} m");
    }
    // The .skyc read back and certified again, the tower included.
    let vol = dir.path().join("tower.toml");
    std::fs::write(
        &vol,
        "no_fly_clearance = 2.0\n[[no_fly]]\nkind = \"cylinder\"\ncentre = [0.0, -22.0]\nradius = 2.0\nz = [0.0, 32.0]\n",
    )
    .unwrap();
    let imp = dir.path().join("imported");
    let o = run(&[
        "import",
        &path("show.skyc"),
        "--out",
        imp.to_str().unwrap(),
        "--no-fly",
        vol.to_str().unwrap(),
        "--csv-rate",
        "10",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("CERTIFIED"), "{}", text(&o.stdout));
    let positions = std::fs::read_to_string(imp.join("positions.csv")).unwrap();
    let mut worst = 0.0f64;
    for line in positions.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        let got = Vec3::new(v[2], v[3], v[4]);
        worst = worst.max((got - p.sample(v[0] as usize, v[1]).position).norm());
    }
    // The export's 0.01 m fit and the file's millimetres.
    assert!(worst < 0.012, "imported positions stray {worst} m");
}

/// A small mixed fleet (12 show drones, 3 camera drones keeping 5 m / 7 m, 3 rovers): each
/// type on its own pads and slots.
const SMALL_MIXED: &str = r#"version = 1
name = "small mixed"
drones = 18
[start]
kind = "grid"
spacing = 2.5
[limits]
min_separation = 1.5
max_speed_horizontal = 6.0
max_speed_vertical = 3.0
max_acceleration = 3.0
altitude_floor = 8.0
altitude_ceiling = 60.0
geofence = { min = [-80.0, -80.0, 0.0], max = [80.0, 80.0, 60.0] }
[[vehicles]]
name = "show"
count = 12
[[vehicles]]
name = "camera"
count = 3
separation = 5.0
separation_vertical = 7.0
body_radius = 0.5
max_speed_horizontal = 3.0
start = { kind = "grid", spacing = 8.0, origin = [0.0, -30.0, 0.0] }
[[vehicles]]
name = "rover"
count = 3
kind = "ground"
separation = 2.0
max_speed_horizontal = 1.5
max_acceleration = 1.0
start = { kind = "grid", spacing = 4.0, origin = [0.0, 30.0, 0.0] }
[[formations]]
name = "ring"
transition = "auto"
hold = 16.0
vehicles = ["show", "camera", "rover"]
motion = { degrees = 60.0 }
[formations.pattern]
kind = "union"
[[formations.pattern.parts]]
kind = "circle"
radius = 6.0
count = 12
translate = [0.0, 0.0, 20.0]
[[formations.pattern.parts]]
kind = "line"
length = 16.0
count = 3
translate = [0.0, -20.0, 12.0]
[[formations.pattern.parts]]
kind = "circle"
radius = 5.0
count = 3
"#;

#[test]
fn a_mixed_fleet_plans_certifies_per_pair_flies_replans_exports_and_refuses_tampering() {
    let dir = tempfile::tempdir().unwrap();
    let show = dir.path().join("mixed.toml");
    std::fs::write(&show, SMALL_MIXED).unwrap();
    let plan = dir.path().join("plan");
    let o = plan_ok(show.to_str().unwrap(), &plan, "5");
    let out = text(&o.stdout);
    assert!(out.contains("show–camera"), "{out}");
    let cert = json(&plan.join("certificate.json"));
    assert_eq!(cert["certified"], true, "{cert}");
    // Every class above the smallest separation reported with its own closest approach.
    let classes = cert["pair_classes"].as_array().unwrap();
    assert_eq!(classes.len(), 2, "{cert}");
    for c in classes {
        assert!(
            c["min_clearance"].as_f64().unwrap_or(f64::INFINITY) >= 1.0,
            "{c}"
        );
    }
    // Each type took only its own slots, flew within its own limits and the rovers kept to
    // the ground (checked from the trajectories, independently of the certificate).
    let file: aeroswarm_plan::file::TrajectoriesFile =
        serde_json::from_slice(&std::fs::read(plan.join("trajectories.json")).unwrap()).unwrap();
    let (p, env) = file.to_plan().unwrap();
    let v = env
        .vehicles
        .clone()
        .expect("the table rides in trajectories.json");
    assert_eq!(v.counts(), vec![12, 3, 3]);
    let phases = json(&plan.join("plan.json"))["phases"].clone();
    let ring = phases
        .as_array()
        .unwrap()
        .iter()
        .find(|ph| ph["name"] == "ring")
        .unwrap()
        .clone();
    let t_arrive = ring["start_s"].as_f64().unwrap() + ring["transition_s"].as_f64().unwrap();
    for d in 0..18 {
        let at = p.sample(d, t_arrive).position;
        match v.of_drone[d] {
            0 => assert!((at.z - 20.0).abs() < 1e-6, "show drone {d} at {at}"),
            1 => assert!((at.z - 12.0).abs() < 1e-6 && (at.y + 20.0).abs() < 1e-6),
            _ => assert!(at.z.abs() < 1e-9 && (at.xy().norm() - 5.0).abs() < 1e-6),
        }
        let limit = v.type_of(d).max_speed_horizontal_mps;
        for q in &p.segments[d] {
            assert!(q.peaks().0 <= limit * (1.0 + 1e-9), "drone {d}");
            if v.type_of(d).ground {
                assert!(
                    q.p0.z.abs() < 1e-9 && q.p1.z.abs() < 1e-9,
                    "rover {d} left the ground"
                );
            }
        }
    }
    let mut worst = f64::INFINITY;
    for k in 0..=4000 {
        let t = p.duration_s * k as f64 / 4000.0;
        let pos: Vec<_> = (0..18).map(|d| p.sample(d, t).position).collect();
        for a in 0..18 {
            for b in a + 1..18 {
                let on_ground = pos[a].z < 1e-6 && pos[b].z < 1e-6;
                if !on_ground {
                    worst = worst.min(v.pair(a, b).clearance(&(pos[a] - pos[b])));
                }
            }
        }
    }
    assert!(worst >= 1.0 - 1e-6, "sampled clearance {worst}");
    // Flown in the simulator: every pair kept in its own separation, metrics per type.
    let sim = dir.path().join("sim");
    let o = run(&[
        "sim",
        show.to_str().unwrap(),
        "--out",
        sim.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let report = json(&sim.join("report.json"));
    assert_eq!(report["separation_kept"], true, "{}", report["closest"]);
    let types = report["types"].as_array().unwrap();
    assert_eq!(types.len(), 3);
    assert_eq!(types[1]["name"], "camera");
    assert_eq!(types[2]["drones"], 3);
    // Losing a camera mid-show: the others keep their slots, the table follows them.
    let re = dir.path().join("re");
    let o = run(&[
        "replan",
        plan.to_str().unwrap(),
        "--lost",
        "13",
        "--at",
        &format!("{}", t_arrive + 1.0),
        "--out",
        re.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let summary = json(&re.join("plan.json"));
    let of = summary["limits"]["vehicles"]["of_drone"]
        .as_array()
        .unwrap();
    assert_eq!(of.iter().filter(|t| **t == 1).count(), 2, "{of:?}");
    let o = run(&["certify", re.to_str().unwrap()]);
    assert!(o.status.success(), "{}{}", text(&o.stdout), text(&o.stderr));
    // Exports carry the types.
    let csv = dir.path().join("csv");
    let o = run(&[
        "export",
        plan.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
        "--crazyflie",
        dir.path().join("cf").to_str().unwrap(),
        "--skyc",
        dir.path().join("show.skyc").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let types_csv = std::fs::read_to_string(csv.join("types.csv")).unwrap();
    assert!(
        types_csv
            .lines()
            .nth(14)
            .unwrap()
            .starts_with("13,camera,false,0.5,5,7,")
    );
    assert!(dir.path().join("cf/types.csv").is_file());
    // A camera's separation lowered by hand in trajectories.json: certified only against
    // limits that differ from plan.json's and the show's, so refused (exit 4).
    let path = plan.join("trajectories.json");
    let mut t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    t["limits"]["vehicles"]["types"][1]["separation"]["horizontal_m"] = 1.5.into();
    std::fs::write(&path, serde_json::to_string(&t).unwrap()).unwrap();
    let o = run(&["certify", plan.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(4), "{}", text(&o.stdout));
    assert!(
        text(&o.stdout).contains("`vehicles`"),
        "{}",
        text(&o.stdout)
    );
}
