//! Hostile inputs, each run as a user would under process limits: a 4 GB address space and a
//! 30 s timeout (`ulimit -v`, `timeout`). Every case must answer with exit 1 (bad input) or
//! 2 (usage), a message that names the field and the limit, within those bounds, and must
//! leave nothing half written.

use std::path::{Path, PathBuf};
use std::process::Output;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs the binary in `dir` with `args` under the limits.
fn limited(dir: &Path, args: &[&str]) -> Output {
    std::process::Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 4000000; exec timeout 30 \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_aeroswarm"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run aeroswarm under sh")
}

/// Asserts exit `code` and that stderr holds every one of `needles`.
fn expect(o: &Output, code: i32, needles: &[&str], what: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        o.status.code(),
        Some(code),
        "{what}: exit {:?} (124 is the timeout, 134 an abort, 101 a panic)\n{err}",
        o.status.code()
    );
    for n in needles {
        assert!(err.contains(n), "{what}: stderr lacks `{n}`:\n{err}");
    }
}

/// A show of 20 drones on a grid with one formation `pattern` (a TOML inline table) and
/// `extra` keys for the formation.
fn show(dir: &Path, name: &str, pattern: &str, extra: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(
        &p,
        format!(
            "version = 1\ndrones = 20\n[start]\nkind = \"grid\"\nspacing = 3.0\n[limits]\n\
             min_separation = 1.5\n[[formations]]\npattern = {pattern}\n\
             placement = {{ centre = [0.0, 0.0, 30.0] }}\n{extra}\n"
        ),
    )
    .unwrap();
    p
}

/// The bytes of a PNG whose header says `w × h` (its pixel data is not valid: the size is
/// refused before any pixel is decoded).
fn png_header(w: u32, h: u32) -> Vec<u8> {
    fn crc(bytes: &[u8]) -> u32 {
        let mut c = 0xffff_ffffu32;
        for &b in bytes {
            c ^= b as u32;
            for _ in 0..8 {
                c = if c & 1 != 0 {
                    0xedb8_8320 ^ (c >> 1)
                } else {
                    c >> 1
                };
            }
        }
        !c
    }
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend(w.to_be_bytes());
    ihdr.extend(h.to_be_bytes());
    ihdr.extend([8, 0, 0, 0, 0]); // 8-bit greyscale
    let mut png = b"\x89PNG\r\n\x1a\n".to_vec();
    let mut chunk = |body: &[u8]| {
        png.extend((body.len() as u32 - 4).to_be_bytes());
        png.extend(body);
        png.extend(crc(body).to_be_bytes());
    };
    chunk(&ihdr);
    // The start of a compressed stream, cut short: decoders read the header up to here.
    chunk(b"IDAT\x78\x9c");
    chunk(b"IEND");
    png
}

#[test]
fn hostile_pattern_parameters_are_refused_with_the_limit() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    for (args, needles) in [
        (
            &["pattern", "cube", "-n", "50", "--set", "size=1e308"][..],
            &["`size`", "MAX_COORDINATE_M"][..],
        ),
        (
            &[
                "pattern",
                "box",
                "-n",
                "50",
                "--set",
                "size=[1e10,1e-10,1e-10]",
            ],
            &["`size[0]`", "MAX_COORDINATE_M"],
        ),
        (
            &["pattern", "sphere", "-n", "50", "--set", "radius=1e308"],
            &["`radius`", "100000"],
        ),
        (
            &["pattern", "star", "-n", "50", "--set", "points=1000000000"],
            &["`points`", "MAX_PATTERN_CORNERS"],
        ),
        (
            &[
                "pattern",
                "polygon",
                "-n",
                "50",
                "--set",
                "sides=4294967295",
            ],
            &["`sides`", "MAX_PATTERN_CORNERS"],
        ),
        (
            &["pattern", "grid", "-n", "100000000000"],
            &["-n", "MAX_DRONES"],
        ),
    ] {
        expect(&limited(dir, args), 1, needles, &args.join(" "));
    }
    // A thin box at the size limit is sampled within bounds (the candidate step widens).
    let o = limited(
        dir,
        &[
            "pattern",
            "box",
            "-n",
            "50",
            "--set",
            "size=[1e5,1e-3,1e-3]",
        ],
    );
    assert!(
        o.status.code() == Some(0) || o.status.code() == Some(1),
        "{o:?}"
    );
}

#[test]
fn hostile_assets_are_refused_before_they_are_read() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    std::fs::write(
        dir.join("line.svg"),
        r#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100"><path d="M 0 0 L 100 100"/></svg>"#,
    )
    .unwrap();
    show(
        dir,
        "svg.toml",
        r#"{ kind = "svg", file = "line.svg", fill = true }"#,
        "transition = \"auto\"",
    );
    expect(
        &limited(dir, &["validate", "svg.toml"]),
        1,
        &[
            "svg.toml:9:",
            "`formations[0].pattern.fill`",
            "encloses no area",
        ],
        "filled SVG of a line",
    );
    for (w, h) in [(5000u32, 5000u32), (20000, 20000)] {
        std::fs::write(dir.join("big.png"), png_header(w, h)).unwrap();
        show(
            dir,
            "logo.toml",
            r#"{ kind = "logo", image = "big.png" }"#,
            "transition = \"auto\"",
        );
        expect(
            &limited(dir, &["validate", "logo.toml"]),
            1,
            &[&format!("{w}×{h} pixels"), "MAX_IMAGE_PIXELS"],
            "a huge PNG",
        );
    }
    std::os::unix::fs::symlink("/dev/zero", dir.join("zero.png")).unwrap();
    let fifo = dir.join("fifo.svg");
    assert!(
        std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success()
    );
    std::fs::create_dir(dir.join("adir.csv")).unwrap();
    for (pattern, needle) in [
        (r#"{ kind = "logo", image = "zero.png" }"#, "device"),
        (r#"{ kind = "svg", file = "fifo.svg" }"#, "FIFO"),
        (r#"{ kind = "points", file = "adir.csv" }"#, "directory"),
    ] {
        show(dir, "asset.toml", pattern, "transition = \"auto\"");
        expect(
            &limited(dir, &["validate", "asset.toml"]),
            1,
            &[needle],
            pattern,
        );
    }
    expect(
        &limited(dir, &["validate", "fifo.svg"]),
        1,
        &["FIFO"],
        "a FIFO as the show file",
    );
}

#[test]
fn extreme_durations_and_limits_are_refused_by_validate() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let circle = r#"{ kind = "circle", radius = 10.0 }"#;
    for (extra, needle) in [
        ("transition = 1e300", "MAX_DURATION_S"),
        ("transition = 1e-300", "MIN_SEGMENT_S"),
        ("transition = \"auto\"\nhold = 1e300", "MAX_DURATION_S"),
    ] {
        show(dir, "d.toml", circle, extra);
        expect(&limited(dir, &["validate", "d.toml"]), 1, &[needle], extra);
    }
    for (limit, needle) in [
        ("max_acceleration = 1e-300", "MIN_SPEED_MPS"),
        ("max_acceleration = 1e300", "MAX_ACCEL_MPS2"),
        ("max_speed_horizontal = 1e-300", "MIN_SPEED_MPS"),
        ("min_separation = 1e-300", "MIN_SEPARATION_M"),
    ] {
        let p = show(dir, "l.toml", circle, "transition = \"auto\"");
        let t = std::fs::read_to_string(&p)
            .unwrap()
            .replace(
                "min_separation = 1.5",
                &format!("min_separation = 1.5\n{limit}"),
            )
            .replace(
                "min_separation = 1.5\nmin_separation = 1e-300",
                "min_separation = 1e-300",
            );
        std::fs::write(&p, t).unwrap();
        expect(&limited(dir, &["validate", "l.toml"]), 1, &[needle], limit);
    }
}

#[test]
fn oversized_outputs_and_runs_are_refused_before_anything_is_written() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let ex = repo().join("examples");
    let s500 = ex.join("show-500.toml");
    let seed = ex.join("seed-demo.toml");
    let o = limited(
        dir,
        &[
            "plan",
            s500.to_str().unwrap(),
            "--out",
            "p",
            "--rate",
            "1000",
        ],
    );
    expect(&o, 1, &["MAX_OUTPUT_BYTES", "--force"], "plan --rate 1000");
    assert!(!dir.join("p").exists(), "nothing is written");
    for (flag, value, needle) in [
        ("--until", "1e9", "MAX_DURATION_S"),
        ("--dt", "1e-9", "--dt must be within"),
        ("--spin", "1e300", "--spin"),
    ] {
        let o = limited(
            dir,
            &["sim", seed.to_str().unwrap(), "--out", "s", flag, value],
        );
        expect(&o, 1, &[needle], flag);
        assert!(!dir.join("s").exists(), "{flag}: nothing is written");
    }
    std::fs::write(
        dir.join("faults.toml"),
        "[[failures]]\ndrone = 999\nat_s = 1.0\n",
    )
    .unwrap();
    let o = limited(
        dir,
        &[
            "sim",
            seed.to_str().unwrap(),
            "--out",
            "f",
            "--faults",
            "faults.toml",
        ],
    );
    assert_eq!(o.status.code(), Some(1), "{o:?}");
    assert!(String::from_utf8_lossy(&o.stderr).contains("faults.toml"));
    assert!(
        !dir.join("f").exists(),
        "a bad faults file is found before planning"
    );
    let launch = repo().join("examples/ros2/show.launch.toml");
    let o = limited(
        dir,
        &["launch", launch.to_str().unwrap(), "--grace", "1e300"],
    );
    expect(&o, 1, &["--grace must be within"], "launch --grace 1e300");
}

#[test]
fn a_truncated_flight_is_bad_input_not_an_output_error() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let seed = repo().join("examples/seed-demo.toml");
    let o = limited(
        dir,
        &[
            "sim",
            seed.to_str().unwrap(),
            "--out",
            "s",
            "--dynamics",
            "ideal",
        ],
    );
    assert!(o.status.success(), "{o:?}");
    let states = dir.join("s/states.csv");
    let text = std::fs::read_to_string(&states).unwrap();
    std::fs::write(&states, &text[..text.len() / 2]).unwrap();
    let o = limited(dir, &["render", "s"]);
    expect(&o, 1, &["states.csv:"], "render of a truncated states.csv");
    // Found before anything is written.
    assert!(!dir.join("s/swarm.gif").exists());
    assert!(!dir.join("s/metrics.png").exists());
}

#[test]
fn hostile_trajectory_files_are_refused_by_certify() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let seed = repo().join("examples/seed-demo.toml");
    let o = limited(dir, &["plan", seed.to_str().unwrap(), "--out", "p"]);
    assert!(o.status.success(), "{o:?}");
    let original = std::fs::read_to_string(dir.join("p/trajectories.json")).unwrap();
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v: serde_json::Value = serde_json::from_str(&original).unwrap();
        f(&mut v);
        std::fs::write(dir.join("p/trajectories.json"), v.to_string()).unwrap();
    };
    let scale = |v: &mut serde_json::Value| {
        for d in v["drones"].as_array_mut().unwrap() {
            for s in d["segments"].as_array_mut().unwrap() {
                for k in ["p0", "p1"] {
                    let x = s[k][0].as_f64().unwrap();
                    s[k][0] = (x * 1e8).into();
                }
                s.as_object_mut().unwrap().remove("coefficients");
            }
        }
    };
    type Edit = Box<dyn Fn(&mut serde_json::Value)>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        ("a 1e8 m flight", Box::new(scale), "±100000 m"),
        (
            "a separation of 1e-300",
            Box::new(|v| v["limits"]["separation"]["horizontal_m"] = 1e-300.into()),
            "`limits.separation.horizontal_m`",
        ),
        (
            "a NED frame",
            Box::new(|v| v["frame"] = "NED".into()),
            "`frame`",
        ),
        (
            "an unknown limit",
            Box::new(|v| v["limits"]["exempt_below_m"] = 100.0.into()),
            "unknown field `exempt_below_m`",
        ),
        (
            "potentials of -1e308",
            Box::new(|v| {
                let n = v["drones"].as_array().unwrap().len();
                v["proofs"] = serde_json::json!([{
                    "t0": 0.0, "duration_s": 1.0,
                    "start": vec![-1e308; n], "goal": vec![-1e308; n],
                }]);
            }),
            "`proofs[0]`",
        ),
        (
            "a ground above the floor",
            Box::new(|v| v["limits"]["ground_z_m"] = 50.0.into()),
            "`limits.ground_z_m`",
        ),
    ];
    let turn = |axis: [f64; 3], angle: f64, version: u32| {
        move |v: &mut serde_json::Value| {
            v["version"] = version.into();
            let s = &mut v["drones"][0]["segments"][1];
            s.as_object_mut().unwrap().remove("coefficients");
            s["turn"] =
                serde_json::json!({ "centre": [0.0, 0.0, 10.0], "axis": axis, "angle_rad": angle });
        }
    };
    let cases: Vec<(&str, Edit, &str)> = cases
        .into_iter()
        .chain([
            (
                "a turn about a non-unit axis",
                Box::new(turn([0.0, 0.0, 3.0], 1.0, 2)) as Edit,
                "`turn.axis` must be a unit vector",
            ),
            (
                "a turn of a billion radians",
                Box::new(turn([0.0, 0.0, 1.0], 1e9, 2)) as Edit,
                "MAX_TURN_RAD",
            ),
            (
                "a turn in a version-1 file (a v1 reader would fly it straight)",
                Box::new(turn([0.0, 0.0, 1.0], 1.0, 1)) as Edit,
                "needs `version` 2",
            ),
        ])
        .collect();
    for (what, f, needle) in cases {
        edit(&*f);
        expect(&limited(dir, &["certify", "p"]), 1, &[needle], what);
    }
    // Every segment a hundred turns about an axis 50 km away: legal, so certified or refused
    // (exit 4, far too fast) within the limits, not hung in the arcs.
    edit(&|v| {
        v["version"] = 2.into();
        for d in v["drones"].as_array_mut().unwrap() {
            for s in d["segments"].as_array_mut().unwrap() {
                s.as_object_mut().unwrap().remove("coefficients");
                let p0 = s["p0"].clone();
                s["turn"] = serde_json::json!({
                    "centre": [p0[0].as_f64().unwrap() + 5e4, p0[1], p0[2]],
                    "axis": [0.0, 0.0, 1.0],
                    "angle_rad": 200.0 * std::f64::consts::PI,
                });
            }
        }
    });
    expect(
        &limited(dir, &["certify", "p"]),
        4,
        &["not certified"],
        "arcs 50 km wide",
    );
    // /dev/zero and a FIFO in place of the file.
    std::fs::remove_file(dir.join("p/trajectories.json")).unwrap();
    std::os::unix::fs::symlink("/dev/zero", dir.join("p/trajectories.json")).unwrap();
    expect(
        &limited(dir, &["certify", "p"]),
        1,
        &["device"],
        "/dev/zero",
    );
}

#[test]
fn the_limits_table_in_the_docs_is_the_one_the_binary_enforces() {
    let o = limited(&repo(), &["limits"]);
    assert!(o.status.success(), "{o:?}");
    let table = String::from_utf8_lossy(&o.stdout).into_owned();
    let docs = std::fs::read_to_string(repo().join("docs/show-format.md")).unwrap();
    let rows: Vec<&str> = table.lines().filter(|l| l.starts_with("| `")).collect();
    assert!(rows.len() >= 15, "{table}");
    for row in rows {
        assert!(
            docs.contains(row),
            "docs/show-format.md lacks the row\n{row}"
        );
    }
}

#[test]
fn a_certificate_of_other_trajectories_is_refused_until_certify_rebinds_it() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let ex = repo().join("examples");
    for (show, out) in [("seed-demo.toml", "a"), ("seed-demo.toml", "b")] {
        let o = limited(
            dir,
            &["plan", ex.join(show).to_str().unwrap(), "--out", out],
        );
        assert!(o.status.success(), "{o:?}");
    }
    let cert: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("a/certificate.json")).unwrap())
            .unwrap();
    assert_eq!(cert["trajectories_sha256"].as_str().map(str::len), Some(64));
    assert_eq!(cert["limits"]["separation"]["horizontal_m"], 1.5);
    // The same plan, written out again with other bytes (pretty-printed): the certificate no
    // longer names these bytes, so everything that flies or exports refuses the folder.
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("a/trajectories.json")).unwrap())
            .unwrap();
    std::fs::write(
        dir.join("a/trajectories.json"),
        serde_json::to_string_pretty(&t).unwrap(),
    )
    .unwrap();
    let refusal = "certificate.json is not the certificate of this trajectories.json";
    expect(
        &limited(dir, &["export", "a", "--csv", "x.csv"]),
        4,
        &[refusal, "run `aeroswarm certify a`"],
        "export",
    );
    assert!(!dir.join("x.csv").exists());
    expect(
        &limited(
            dir,
            &["replan", "a", "--lost", "1", "--at", "5", "--out", "c"],
        ),
        4,
        &[refusal],
        "replan",
    );
    expect(
        &limited(
            dir,
            &[
                "fly",
                "a",
                "--mavlink",
                &vec!["udpout:127.0.0.1:9"; 20].join(","),
            ],
        ),
        4,
        &[refusal],
        "fly",
    );
    expect(
        &limited(dir, &["sim", "a", "--out", "s"]),
        4,
        &[refusal],
        "sim of a plan folder",
    );
    assert!(!dir.join("s/states.csv").exists());
    // certify checks these trajectories and binds a new certificate to them.
    let o = limited(dir, &["certify", "a"]);
    assert!(o.status.success(), "{o:?}");
    assert!(String::from_utf8_lossy(&o.stdout).contains("wrote a/certificate.json"));
    let o = limited(dir, &["export", "a", "--csv", "x.csv"]);
    assert!(o.status.success(), "{o:?}");
    // Flown as planned in the simulator: the plan copied byte for byte (still bound), the
    // flight beside it.
    let o = limited(dir, &["sim", "a", "--out", "s", "--dynamics", "point-mass"]);
    assert!(o.status.success(), "{o:?}");
    for f in ["trajectories.json", "certificate.json", "plan.json"] {
        assert_eq!(
            std::fs::read(dir.join("a").join(f)).unwrap(),
            std::fs::read(dir.join("s").join(f)).unwrap(),
            "{f}"
        );
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("s/report.json")).unwrap()).unwrap();
    assert_eq!(report["separation_kept"], true, "{report}");
    assert!(limited(dir, &["certify", "s"]).status.success());
    // Another plan's certificate copied in is refused the same way.
    std::fs::copy(
        dir.join("b/certificate.json"),
        dir.join("a/certificate.json"),
    )
    .unwrap();
    expect(
        &limited(dir, &["export", "a", "--csv", "y.csv"]),
        4,
        &[refusal],
        "a copied certificate",
    );
}

/// Reads a JSON file of a test folder.
fn read_value(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Writes a JSON value into a test folder.
fn write_value(path: &Path, v: &serde_json::Value) {
    std::fs::write(path, serde_json::to_string(v).unwrap()).unwrap();
}

/// Copies plan folder `from` to `to` (the four plan files).
fn copy_plan(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for f in [
        "trajectories.csv",
        "trajectories.json",
        "plan.json",
        "certificate.json",
    ] {
        std::fs::copy(from.join(f), to.join(f)).unwrap();
    }
}

#[test]
fn tampered_plan_json_limits_and_phases_are_caught() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let show = repo().join("examples/downwash.toml");
    let o = limited(dir, &["plan", show.to_str().unwrap(), "--out", "a"]);
    assert!(o.status.success(), "{o:?}");
    let a = dir.join("a");
    // No ceiling (`null`, read as +∞) never agrees with the show's 40 m, even rebound.
    copy_plan(&a, &dir.join("c"));
    let mut t = read_value(&a.join("trajectories.json"));
    t["limits"]["altitude_ceiling_m"] = serde_json::Value::Null;
    write_value(&dir.join("c/trajectories.json"), &t);
    let o = limited(dir, &["certify", "c"]);
    expect(&o, 4, &["limits that differ"], "a null ceiling");
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(said.contains("`altitude_ceiling_m` is inf"), "{said}");
    // The floor is not part of trajectories.json.
    let mut t = read_value(&a.join("trajectories.json"));
    t["limits"]["altitude_floor_m"] = 2.0.into();
    write_value(&dir.join("c/trajectories.json"), &t);
    expect(
        &limited(dir, &["certify", "c"]),
        1,
        &["limits.altitude_floor_m", "plan.json records it"],
        "a floor in trajectories.json",
    );
    // plan.json is not covered by the certificate: its floor must be the show's, its phases
    // must be the trajectories' own, its original_ids a permutation.
    let cases: [(&str, serde_json::Value, i32, &str); 5] = [
        (
            "/limits/altitude_floor_m",
            (-90000.0).into(),
            4,
            "altitude_floor_m",
        ),
        ("/phases", serde_json::json!([]), 1, "`phases` is empty"),
        ("/phases/1/start_s", 7.0.into(), 1, "phases[1].start_s"),
        (
            "/phases/2/transition_s",
            1.0.into(),
            1,
            "is not where every drone's segment ends",
        ),
        (
            "/original_ids",
            serde_json::json!([]),
            1,
            // On a plan that lost nothing, refused before it could relabel the show's table.
            "`original_ids` without `lost`",
        ),
    ];
    for (pointer, value, code, says) in cases {
        copy_plan(&a, &dir.join("p"));
        let mut p = read_value(&a.join("plan.json"));
        match p.pointer_mut(pointer) {
            Some(v) => *v = value,
            None => {
                p["original_ids"] = value;
            }
        }
        write_value(&dir.join("p/plan.json"), &p);
        expect(
            &limited(
                dir,
                &["replan", "p", "--lost", "1", "--at", "20", "--out", "q"],
            ),
            code,
            &[says],
            pointer,
        );
        assert!(!dir.join("q").exists(), "{pointer}: nothing written");
    }
    // A replan of a replan still knows the takeoff, and still lands.
    let o = limited(
        dir,
        &["replan", "a", "--lost", "1", "--at", "20", "--out", "r1"],
    );
    assert!(o.status.success(), "{o:?}");
    expect(
        &limited(
            dir,
            &["replan", "r1", "--lost", "2", "--at", "2", "--out", "r2"],
        ),
        1,
        &["during the takeoff"],
        "a loss during the takeoff of a replanned plan",
    );
    let o = limited(
        dir,
        &["replan", "r1", "--lost", "2", "--at", "25", "--out", "r2"],
    );
    assert!(o.status.success(), "{o:?}");
    let summary = read_value(&dir.join("r2/plan.json"));
    let phases = summary["phases"].as_array().unwrap();
    assert_eq!(phases.first().unwrap()["name"], "takeoff", "{summary}");
    assert_eq!(phases.last().unwrap()["name"], "landing", "{summary}");
    let ids: Vec<u64> = summary["original_ids"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(ids.len(), 10);
    assert!(!ids.contains(&1) && !ids.contains(&3), "{ids:?}");
    let t = read_value(&dir.join("r2/trajectories.json"));
    for drone in t["drones"].as_array().unwrap() {
        let last = drone["segments"].as_array().unwrap().last().unwrap();
        assert!(
            last["p1"][2].as_f64().unwrap().abs() < 1e-9,
            "every drone ends on the ground: {last}"
        );
    }
}

#[test]
fn a_new_plan_clears_what_described_the_old_one() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let o = limited(dir, &["demo", "--out", "x"]);
    assert!(o.status.success(), "{o:?}");
    let x = dir.join("x");
    for f in ["fly.json", "swarm.gif", "viewer.html"] {
        std::fs::write(x.join(f), "old").unwrap();
    }
    // A report that claims an absurd flight is refused by the pictures.
    let mut r = read_value(&x.join("report.json"));
    r["duration_s"] = 1e300.into();
    write_value(&x.join("report.json"), &r);
    expect(
        &limited(dir, &["render", "x"]),
        1,
        &["report.json", "duration_s"],
        "a report of 1e300 s",
    );
    let show = repo().join("examples/spares.toml");
    let o = limited(dir, &["plan", show.to_str().unwrap(), "--out", "x"]);
    assert!(o.status.success(), "{o:?}");
    for f in [
        "states.csv",
        "metrics.csv",
        "report.json",
        "fly.json",
        "swarm.gif",
        "viewer.html",
    ] {
        assert!(!x.join(f).exists(), "{f} of the old plan is still there");
    }
    // A plan whose show has moved away is still checked, with a note that says so.
    std::fs::create_dir_all(dir.join("elsewhere")).unwrap();
    let mut p = read_value(&x.join("plan.json"));
    p["source"] = "gone.toml".into();
    write_value(&x.join("plan.json"), &p);
    let o = limited(dir, &["certify", "x"]);
    assert!(o.status.success(), "{o:?}");
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("note: the show `gone.toml`"),
        "{o:?}"
    );
}

/// `replan` takes the folder's certificate at its word (bound by SHA-256 to the trajectories)
/// instead of re-certifying it, and certifies the whole new plan: a lying certificate can make
/// it run, never make its result certified.
#[test]
fn replan_of_a_lying_certificate_is_not_certified() {
    use sha2::Digest;
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let show = repo().join("examples/downwash.toml");
    let o = limited(dir, &["plan", show.to_str().unwrap(), "--out", "a"]);
    assert!(o.status.success(), "{o:?}");
    let lie = dir.join("lie");
    copy_plan(&dir.join("a"), &lie);
    // Drone 1 flies drone 0's trajectory (a collision all show long); the certificate still
    // says certified and is rebound to the new bytes.
    let mut t = read_value(&lie.join("trajectories.json"));
    t["drones"][1]["segments"] = t["drones"][0]["segments"].clone();
    write_value(&lie.join("trajectories.json"), &t);
    let bytes = std::fs::read(lie.join("trajectories.json")).unwrap();
    let sha: String = sha2::Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let mut c = read_value(&lie.join("certificate.json"));
    assert_eq!(c["certified"], true);
    c["trajectories_sha256"] = sha.into();
    write_value(&lie.join("certificate.json"), &c);
    expect(
        &limited(dir, &["certify", "lie"]),
        4,
        &["not certified"],
        "certify",
    );
    let o = limited(
        dir,
        &["replan", "lie", "--lost", "5", "--at", "20", "--out", "q"],
    );
    expect(&o, 4, &["not certified"], "replan of the lie");
    let out = read_value(&dir.join("q/certificate.json"));
    assert_eq!(out["certified"], false, "{out}");
    assert!(out["violation_count"].as_u64().unwrap() > 0, "{out}");
    // And what replan wrote is refused downstream like any uncertified plan.
    expect(
        &limited(dir, &["export", "q", "--csv", "x.csv"]),
        4,
        &["not certified"],
        "export of the replan",
    );
}

/// A hand-written mixed-fleet trajectory file: drone `k` holds at `points[k]` for 10 s, its
/// boundary at a time of its own (so the sweep has a window per drone), of type `of[k]`.
fn mixed_file(points: &[[f64; 3]], of: &[u16], types: serde_json::Value) -> serde_json::Value {
    let drones: Vec<_> = points
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let tb = 1.0 + 8.0 * k as f64 / points.len() as f64;
            serde_json::json!({ "id": k, "segments": [
                { "t0": 0.0, "duration_s": tb, "p0": p, "p1": p },
                { "t0": tb, "duration_s": 10.0 - tb, "p0": p, "p1": p },
            ]})
        })
        .collect();
    serde_json::json!({
        "format": "aeroswarm-trajectories", "version": 1, "frame": "ENU", "duration_s": 10.0,
        "limits": {
            "separation": { "horizontal_m": 1.5, "vertical_m": 1.5 },
            "max_speed_horizontal_mps": 8.0, "max_speed_vertical_mps": 3.0,
            "max_accel_mps2": 3.0, "altitude_ceiling_m": null,
            "vehicles": { "types": types, "of_drone": of },
        },
        "drones": drones,
    })
}

fn kind(name: &str, sep: f64, speed: f64) -> serde_json::Value {
    serde_json::json!({
        "name": name, "separation": { "horizontal_m": sep, "vertical_m": sep },
        "body_radius_m": 0.1, "max_speed_horizontal_mps": speed,
        "max_speed_vertical_mps": 3.0, "max_accel_mps2": 3.0,
    })
}

#[test]
fn hostile_mixed_fleet_tables_are_refused_or_checked_in_bounded_time() {
    let dir = tempfile::tempdir().unwrap();
    // 2,000 small drones 2.9 m apart and one of a 1 km type 7 km away: the large type's
    // pass looks only around its own drone (it once listed every small pair in a cell 2 km
    // wide, one window per drone), and the plan certifies.
    let mut points: Vec<[f64; 3]> = (0..2000)
        .map(|i| [2.9 * (i % 45) as f64, 2.9 * (i / 45) as f64, 20.0])
        .collect();
    points.push([7000.0, 7000.0, 20.0]);
    let mut of = vec![0u16; 2000];
    of.push(1);
    let path = dir.path().join("far.json");
    let f = mixed_file(
        &points,
        &of,
        serde_json::json!([kind("show", 1.5, 8.0), kind("blimp", 1000.0, 8.0)]),
    );
    std::fs::write(&path, f.to_string()).unwrap();
    let o = limited(dir.path(), &["certify", path.to_str().unwrap()]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    // A type faster than the fleet's own limits: refused, not trusted.
    let f = mixed_file(
        &points[..3],
        &[0, 0, 1],
        serde_json::json!([kind("show", 1.5, 8.0), kind("fast", 1.5, 50.0)]),
    );
    std::fs::write(&path, f.to_string()).unwrap();
    let o = limited(dir.path(), &["certify", path.to_str().unwrap()]);
    expect(
        &o,
        1,
        &["`limits.vehicles`", "at most the fleet's"],
        "a type faster than the fleet",
    );
    // A table naming the wrong number of drones: bad input with the field.
    let f = mixed_file(
        &points[..3],
        &[0, 0],
        serde_json::json!([kind("show", 1.5, 8.0)]),
    );
    std::fs::write(&path, f.to_string()).unwrap();
    let o = limited(dir.path(), &["certify", path.to_str().unwrap()]);
    expect(
        &o,
        1,
        &[
            "`limits.vehicles.of_drone`",
            "names 2 drones, the file has 3",
        ],
        "short of_drone",
    );
    // A show whose counts would overflow a sum: refused at the count.
    let show = dir.path().join("wrap.toml");
    std::fs::write(
        &show,
        "version = 1\ndrones = 6\n[start]\nkind = \"grid\"\nspacing = 3.0\n\
         [[vehicles]]\nname = \"a\"\ncount = 8\n\
         [[vehicles]]\nname = \"b\"\ncount = 18446744073709551614\n\
         [[formations]]\npattern = { kind = \"circle\", radius = 9.0 }\n\
         placement = { centre = [0.0, 0.0, 10.0] }\ntransition = \"auto\"\n",
    )
    .unwrap();
    let o = limited(dir.path(), &["validate", show.to_str().unwrap()]);
    // (Past TOML's 64-bit signed integers the file has no positions to give.)
    expect(
        &o,
        1,
        &["wrap.toml", "`vehicles[1].count`", "MAX_DRONES"],
        "an overflowing count",
    );
    let text = std::fs::read_to_string(&show).unwrap();
    std::fs::write(&show, text.replace("18446744073709551614", "4000000000")).unwrap();
    let o = limited(dir.path(), &["validate", show.to_str().unwrap()]);
    expect(
        &o,
        1,
        &["wrap.toml:11:9", "`vehicles[1].count`", "MAX_DRONES"],
        "a huge count",
    );
}

#[test]
fn a_mixed_plans_tampered_tables_and_original_ids_are_caught() {
    let dir = tempfile::tempdir().unwrap();
    let show = dir.path().join("two.toml");
    std::fs::write(
        &show,
        r#"version = 1
drones = 6
[start]
kind = "grid"
spacing = 3.0
[limits]
min_separation = 1.0
geofence = { min = [-50.0, -50.0, 0.0], max = [50.0, 50.0, 60.0] }
[[vehicles]]
name = "show"
count = 4
[[vehicles]]
name = "camera"
count = 2
separation = 4.0
start = { kind = "grid", spacing = 5.0, origin = [0.0, -20.0, 0.0] }
[[formations]]
transition = "auto"
hold = 2.0
vehicles = ["show", "camera"]
[formations.pattern]
kind = "union"
[[formations.pattern.parts]]
kind = "circle"
radius = 2.0
count = 4
translate = [0.0, 0.0, 10.0]
[[formations.pattern.parts]]
kind = "line"
length = 8.0
count = 2
translate = [0.0, -12.0, 10.0]
"#,
    )
    .unwrap();
    let plan = dir.path().join("plan");
    let o = limited(
        dir.path(),
        &[
            "plan",
            show.to_str().unwrap(),
            "--out",
            plan.to_str().unwrap(),
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary = plan.join("plan.json");
    let honest = read_value(&summary);
    // `original_ids` on a plan that lost nothing, relabelling the show's table to match a
    // camera made a show drone: refused as bad input, not used.
    let mut v = honest.clone();
    v["original_ids"] = serde_json::json!([0, 1, 2, 3, 0, 5]);
    write_value(&summary, &v);
    let o = limited(dir.path(), &["certify", plan.to_str().unwrap()]);
    expect(
        &o,
        1,
        &["`original_ids` without `lost`"],
        "original_ids without a loss",
    );
    // A type out of range in plan.json's table: a difference named, never a panic.
    let mut v = honest.clone();
    v["limits"]["vehicles"]["of_drone"][5] = 7.into();
    write_value(&summary, &v);
    let o = limited(dir.path(), &["certify", plan.to_str().unwrap()]);
    assert_eq!(
        o.status.code(),
        Some(4),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        String::from_utf8_lossy(&o.stdout)
            .contains("drone 5 is of type 7, which is not in the table"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    write_value(&summary, &honest);
    let o = limited(dir.path(), &["certify", plan.to_str().unwrap()]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}
