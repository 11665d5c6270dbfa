//! A mutation fuzzer for every parser that reads untrusted input: show TOML and JSON,
//! `trajectories.json` (parsed, checked and certified), faults files, launch files, fleet files,
//! `/formation_command` JSON (parsed and drawn), SVG drawings and PNG images.
//!
//! `cargo fuzz` needs a nightly toolchain, which this project's machines do not have, so this
//! is a deterministic harness on the stable toolchain instead: each target starts from valid
//! seed inputs and applies byte- and token-level mutations (extreme numbers, cut, duplicated
//! or deleted ranges, stray bytes), drawn by a SplitMix64 stream from a fixed seed per case.
//! A case passes when the parser returns (an `Ok` or an `Err`) without panicking and within
//! a watchdog's 20 s. Every target runs for a fixed time, `AEROSWARM_FUZZ_SECS` (default 2 s),
//! so CI spends a known budget; `AEROSWARM_FUZZ_SECS=600` is a soak. A failure prints the
//! input; inputs that once broke a parser are kept in `REGRESSIONS` below with what broke.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// SplitMix64: a tiny, well-known generator, enough to drive mutations reproducibly.
struct Mix(u64);

impl Mix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Values that have broken numeric code before: overflow, underflow, signs, integer edges.
const EXTREMES: &[&str] = &[
    "1e308",
    "-1e308",
    "1e-308",
    "0",
    "-0",
    "1e400",
    "4294967295",
    "4294967296",
    "18446744073709551615",
    "-1",
    "1e20",
    "1e-20",
    "nan",
    "inf",
    "2147483648",
    "99999999999",
    "0.0000001",
    "1e15",
    "-1e15",
];

/// One mutated copy of `seed`.
fn mutate(seed: &[u8], rng: &mut Mix) -> Vec<u8> {
    let mut v = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        match rng.below(6) {
            // Replace a number with an extreme value (the most fruitful mutation here).
            0 | 1 => {
                let starts: Vec<usize> = (0..v.len())
                    .filter(|&i| {
                        v[i].is_ascii_digit() && (i == 0 || !v[i - 1].is_ascii_alphanumeric())
                    })
                    .collect();
                if starts.is_empty() {
                    continue;
                }
                let s = starts[rng.below(starts.len())];
                let mut e = s;
                while e < v.len() && (v[e].is_ascii_digit() || b".eE-+".contains(&v[e])) {
                    e += 1;
                }
                let x = EXTREMES[rng.below(EXTREMES.len())].as_bytes();
                v.splice(s..e, x.iter().copied());
            }
            2 if !v.is_empty() => {
                let a = rng.below(v.len());
                let b = (a + rng.below(64)).min(v.len());
                v.drain(a..b);
            }
            3 if !v.is_empty() => {
                let a = rng.below(v.len());
                let b = (a + rng.below(64)).min(v.len());
                let piece: Vec<u8> = v[a..b].to_vec();
                let at = rng.below(v.len());
                v.splice(at..at, piece);
            }
            4 => {
                let at = rng.below(v.len() + 1);
                let stray = b"{}[]\",:=\n#0-.e\xff";
                let b = stray[rng.below(stray.len())];
                v.insert(at, b);
            }
            _ => {
                let at = rng.below(v.len() + 1);
                v.truncate(at);
            }
        }
    }
    v
}

/// Runs `target` on mutations of `seeds` for the budget, each case under a watchdog.
fn fuzz(name: &str, seeds: &[Vec<u8>], target: Target) {
    let secs: f64 = std::env::var("AEROSWARM_FUZZ_SECS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2.0);
    let deadline = Instant::now() + Duration::from_secs_f64(secs);
    let mut case = 0u64;
    while Instant::now() < deadline {
        let mut rng = Mix(case.wrapping_mul(0x2545_f491_4f6c_dd1d) ^ name.len() as u64);
        let seed = &seeds[rng.below(seeds.len())];
        let input = mutate(seed, &mut rng);
        run_case(name, case, input, target);
        case += 1;
    }
    assert!(case > 0, "{name}: no case ran");
    eprintln!("fuzz {name}: {case} cases in {secs} s");
}

fn run_case(name: &str, case: u64, input: Vec<u8>, target: Target) {
    let (tx, rx) = mpsc::channel();
    let shown = String::from_utf8_lossy(&input).into_owned();
    std::thread::spawn(move || {
        let r = std::panic::catch_unwind(|| target(&input));
        let _ = tx.send(r.is_ok());
    });
    match rx.recv_timeout(Duration::from_secs(20)) {
        Ok(true) => {}
        Ok(false) => panic!("{name} case {case} panicked on:\n{shown}"),
        Err(_) => panic!("{name} case {case} ran past 20 s on:\n{shown}"),
    }
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn read(p: &str) -> Vec<u8> {
    std::fs::read(repo().join(p)).unwrap_or_else(|e| panic!("{p}: {e}"))
}

fn show_target(b: &[u8]) {
    let dir = repo().join("examples");
    let assets = aeroswarm_show::FileAssets::new(&dir);
    let t = text(b);
    let _ = aeroswarm_show::load_str(&t, &dir.join("fuzz.toml"), &assets);
    let _ = aeroswarm_show::load_str(&t, &dir.join("fuzz.json"), &assets);
}

fn trajectories_target(b: &[u8]) {
    if let Ok(f) = serde_json::from_slice::<aeroswarm_plan::file::TrajectoriesFile>(b)
        && let Ok((plan, limits)) = f.to_plan()
    {
        let _ = aeroswarm_plan::certify(&plan, &limits);
    }
}

fn faults_target(b: &[u8]) {
    if let Ok(f) = toml::from_str::<aeroswarm_sim::Faults>(&text(b)) {
        let _ = f.check(20);
    }
}

fn launch_target(b: &[u8]) {
    let _ = aeroswarm_ros2::launch::parse(Path::new("fuzz.launch.toml"), &text(b));
}

fn fleet_target(b: &[u8]) {
    if let Ok(f) = serde_json::from_slice::<aeroswarm_vehicles::offboard::Fleet>(b) {
        let _ = f.check(20);
    }
}

fn command_target(b: &[u8]) {
    if let Ok(c) = aeroswarm_ros2::control::parse_command(&text(b)) {
        let assets = aeroswarm_show::FileAssets::new(repo().join("examples"));
        let _ = aeroswarm_patterns::formation(&c.pattern, 20, &assets);
    }
}

fn svg_target(b: &[u8]) {
    if let Ok(d) = aeroswarm_show::assets::parse_svg(&text(b)) {
        // Draw it filled and along its paths, as a show would.
        let dir = tempfile::tempdir().unwrap();
        let svg = dir.path().join("f.svg");
        std::fs::write(&svg, b).unwrap();
        let assets = aeroswarm_show::FileAssets::new(dir.path());
        for fill in [false, true] {
            let node = aeroswarm_patterns::PatternNode::from_json(serde_json::json!({
                "kind": "svg", "file": "f.svg", "fill": fill,
            }));
            if let Ok(node) = node {
                let _ = aeroswarm_patterns::formation(&node, 20, &assets);
            }
        }
        drop(d);
    }
}

fn png_target(b: &[u8]) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("f.png"), b).unwrap();
    let assets = aeroswarm_show::FileAssets::new(dir.path());
    let node = aeroswarm_patterns::PatternNode::from_json(serde_json::json!({
        "kind": "logo", "image": "f.png",
    }))
    .unwrap();
    let _ = aeroswarm_patterns::formation(&node, 20, &assets);
}

/// A small certified plan's `trajectories.json`, made once by the binary.
fn trajectory_seed() -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let show = repo().join("examples/seed-demo.toml");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_aeroswarm"))
        .args(["plan", show.to_str().unwrap(), "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{o:?}");
    std::fs::read(dir.path().join("trajectories.json")).unwrap()
}

/// Inputs that once broke a parser, with what broke; each must now be answered.
/// A parser under test.
type Target = fn(&[u8]);

const REGRESSIONS: &[(&str, Target, &str)] = &[
    (
        "an SVG spanning 1e20 units overflowed the Poisson walk's cell keys (found by fuzz_svg)",
        svg_target,
        r#"<svg xmlns="http://w#ww.w3.org/2000/svg" width="100" height="40"><rect x="1e20" y="1" width="98" height="38"/><path d="M 0 0 C 30 40 70 40 100 0"/></svg>"#,
    ),
    (
        "star with 2^31 + 1 points wrapped `2 · points` in u32 and drew a 2-point star",
        command_target,
        r#"{"pattern": {"kind": "star", "points": 2147483649}}"#,
    ),
    (
        "a polygon of 2^32 − 1 sides allocated 100 GB",
        command_target,
        r#"{"pattern": {"kind": "polygon", "sides": 4294967295}}"#,
    ),
    (
        "a box 1e10 m by 1e-10 m asked for 1.4e11 candidates",
        command_target,
        r#"{"pattern": {"kind": "box", "size": [1e10, 1e-10, 1e-10]}}"#,
    ),
    (
        "proof potentials of -1e308 made the proven leg's grid cell infinite (a panic)",
        trajectories_target,
        r#"{"format":"aeroswarm-trajectories","version":1,"frame":"ENU","duration_s":4.0,
        "limits":{"separation":{"horizontal_m":1.5,"vertical_m":1.5},"max_speed_horizontal_mps":10,
        "max_speed_vertical_mps":10,"max_accel_mps2":10,"geofence":null,"altitude_ceiling_m":100},
        "drones":[{"id":0,"segments":[{"t0":0,"duration_s":4,"p0":[-3,0,5],"p1":[3,0,5]}]},
        {"id":1,"segments":[{"t0":0,"duration_s":4,"p0":[3,0,5],"p1":[-3,0,5]}]}],
        "proofs":[{"t0":0,"duration_s":4,"start":[-1e308,-1e308],"goal":[-1e308,-1e308]}]}"#,
    ),
    (
        "a 1e-300 m separation asked for usize::MAX slices",
        trajectories_target,
        r#"{"format":"aeroswarm-trajectories","version":1,"frame":"ENU","duration_s":4.0,
        "limits":{"separation":{"horizontal_m":1e-300,"vertical_m":1e-300},"max_speed_horizontal_mps":10,
        "max_speed_vertical_mps":10,"max_accel_mps2":10,"geofence":null,"altitude_ceiling_m":100},
        "drones":[{"id":0,"segments":[{"t0":0,"duration_s":4,"p0":[-3,0,5],"p1":[3,0,5]}]},
        {"id":1,"segments":[{"t0":0,"duration_s":4,"p0":[0,1,5],"p1":[0,1,5]}]}]}"#,
    ),
];

#[test]
fn regressions_are_answered() {
    for (what, target, input) in REGRESSIONS {
        run_case(what, 0, input.as_bytes().to_vec(), *target);
    }
}

#[test]
fn fuzz_show_files() {
    let seeds = vec![
        read("examples/seed-demo.toml"),
        read("examples/spares.toml"),
        br#"{"version": 1, "drones": 3, "start": {"kind": "grid", "spacing": 2},
        "formations": [{"pattern": {"kind": "circle", "radius": 4}, "transition": "auto"}]}"#
            .to_vec(),
    ];
    fuzz("show", &seeds, show_target);
}

#[test]
fn fuzz_trajectory_files() {
    fuzz("trajectories", &[trajectory_seed()], trajectories_target);
}

#[test]
fn fuzz_faults_files() {
    // The example of the faults file format (crates/sim/src/faults.rs).
    let seed = br#"gps_sigma_m = 0.3
gps_rate_hz = 10.0
obstacle_margin_m = 1.0
[wind]
mean = [3.0, 0.0, 0.0]
gust_sigma = 1.5
gust_tau_s = 2.0
turbulence_sigma = 0.3
turbulence_rate_hz = 10.0
[comm]
range_m = 25.0
loss = 0.05
latency_s = 0.05
[[failures]]
drone = 3
at_s = 30.0
mode = "fall"
[[link_drops]]
drone = 5
from_s = 10.0
to_s = 20.0
[[obstacles]]
kind = "sphere"
centre = [0.0, 0.0, 20.0]
radius = 3.0
[[obstacles]]
kind = "box"
min = [10.0, -5.0, 0.0]
max = [14.0, 5.0, 30.0]
"#;
    assert!(toml::from_str::<aeroswarm_sim::Faults>(std::str::from_utf8(seed).unwrap()).is_ok());
    fuzz("faults", &[seed.to_vec()], faults_target);
}

#[test]
fn fuzz_launch_files() {
    let seeds = vec![
        read("examples/ros2/show.launch.toml"),
        read("examples/ros2/six.toml"),
    ];
    fuzz("launch", &seeds, launch_target);
}

#[test]
fn fuzz_fleet_files() {
    let seed = br#"{"links": ["udpout:127.0.0.1:14550"],
    "vehicles": [{"link": 0, "system_id": 1, "local_origin": [2.0, -1.0, 0.0]},
    {"link": 0, "system_id": 2}]}"#;
    assert!(serde_json::from_slice::<aeroswarm_vehicles::offboard::Fleet>(seed).is_ok());
    fuzz("fleet", &[seed.to_vec()], fleet_target);
}

#[test]
fn fuzz_formation_commands() {
    let seeds: Vec<Vec<u8>> = [
        r#"{"pattern_type": "circle", "scale": 5.0, "center": [0, 0, 10], "transition_s": 4}"#,
        r#"{"pattern": {"kind": "star", "points": 5, "radius": 8}}"#,
        r#"{"pattern": {"kind": "box", "size": [20, 10, 10]}}"#,
        r#"{"pattern": {"kind": "text", "text": "HI", "height": 5}}"#,
    ]
    .iter()
    .map(|s| s.as_bytes().to_vec())
    .collect();
    fuzz("command", &seeds, command_target);
}

#[test]
fn fuzz_svg_drawings() {
    let seeds = vec![
        br#"<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 100 100"><path d="M 10 10 L 90 10 L 50 90 Z"/><circle cx="50" cy="50" r="20"/></svg>"#.to_vec(),
        br#"<svg xmlns="http://www.w3.org/2000/svg" width="100" height="40"><rect x="1" y="1" width="98" height="38"/><path d="M 0 0 C 30 40 70 40 100 0"/></svg>"#.to_vec(),
    ];
    fuzz("svg", &seeds, svg_target);
}

#[test]
fn fuzz_png_images() {
    let mut seeds = Vec::new();
    for entry in std::fs::read_dir(repo().join("examples/assets")).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "png") {
            seeds.push(std::fs::read(&p).unwrap());
        }
    }
    assert!(!seeds.is_empty(), "no PNG in examples/assets");
    fuzz("png", &seeds, png_target);
}
