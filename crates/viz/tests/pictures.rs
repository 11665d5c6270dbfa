//! The pictures decoded and checked: GIF frame count, size and drones where the plan puts them;
//! the metrics PNG's safety line at the height its value maps to; the viewer page
//! self-contained and carrying the plan exactly; bad folders and files named with positions.

use std::path::Path;

use aeroswarm_viz::animation::{GifOptions, Scene, frame_times, render_gif};
use aeroswarm_viz::frames::{Source, StatesReader};
use aeroswarm_viz::plots::{Metrics, SAFETY, render_png};
use aeroswarm_viz::viewer::{ViewerOptions, viewer_data, viewer_html};
use aeroswarm_viz::{ShowFolder, VizError};
use image::AnimationDecoder;
use serde_json::json;

const SEP: f64 = 1.5;

/// A three-drone show: red, green and blue drones hold for 2 s, then fly 6 m east in 4 s and
/// hold 2 s. Planned files written through `aeroswarm-mission` (a real certificate, bound to
/// the trajectories); every pair keeps its distance, drones 0 and 1 the closest (√61 m).
fn folder(dir: &Path) {
    folder_with(dir, None);
}

fn folder_with(dir: &Path, no_fly: Option<aeroswarm_plan::envelope::NoFly>) {
    folder_typed(dir, no_fly, None);
}

fn folder_typed(
    dir: &Path,
    no_fly: Option<aeroswarm_plan::envelope::NoFly>,
    vehicles: Option<aeroswarm_plan::fleet::Vehicles>,
) {
    let starts = [[-6.0, 0.0, 5.0], [0.0, 0.0, 10.0], [6.0, 4.0, 15.0]];
    let drones: Vec<_> = starts
        .iter()
        .enumerate()
        .map(|(id, p)| {
            let q = [p[0] + 6.0, p[1], p[2]];
            json!({ "id": id, "segments": [
                { "t0": 0.0, "duration_s": 2.0, "p0": p, "p1": p },
                { "t0": 2.0, "duration_s": 4.0, "p0": p, "p1": q },
                { "t0": 6.0, "duration_s": 2.0, "p0": q, "p1": q },
            ]})
        })
        .collect();
    let traj = json!({
        "format": "aeroswarm-trajectories", "version": 1, "frame": "ENU", "duration_s": 8.0,
        "limits": {
            "separation": { "horizontal_m": SEP, "vertical_m": SEP },
            "max_speed_horizontal_mps": 10.0, "max_speed_vertical_mps": 5.0,
            "max_accel_mps2": 6.0, "altitude_ceiling_m": 60.0
        },
        "drones": drones,
    });
    let file: aeroswarm_plan::file::TrajectoriesFile = serde_json::from_value(traj).unwrap();
    let (mut plan, mut envelope) = file.to_plan().unwrap();
    envelope.no_fly = no_fly;
    envelope.vehicles = vehicles;
    let phase = |name: &str, start_s: f64, transition_s: f64| aeroswarm_plan::Phase {
        transition_certified: Some(true),
        ..aeroswarm_plan::Phase::timed(name, start_s, transition_s, 2.0, 3)
    };
    plan.phases = vec![phase("hold", 0.0, 0.0), phase("east", 2.0, 4.0)];
    let certificate = aeroswarm_plan::certify(&plan, &envelope);
    assert!(certificate.certified);
    let summary = aeroswarm_mission::PlanSummary {
        format: aeroswarm_mission::PlanSummary::FORMAT.into(),
        version: aeroswarm_mission::PlanSummary::VERSION,
        show: "Three".into(),
        source: "three.toml".into(),
        frame: "ENU".into(),
        drones: 3,
        formations: 2,
        duration_s: 8.0,
        rate_hz: 10.0,
        samples_per_drone: 81,
        planner: "by hand".into(),
        certified: true,
        limits: (&envelope).into(),
        repair_bounds: None,
        ground_z_m: None,
        phases: plan
            .phases
            .iter()
            .enumerate()
            .map(|(k, ph)| aeroswarm_mission::PhaseSummary {
                name: ph.name.clone(),
                start_s: ph.start_s,
                transition_s: ph.transition_s,
                hold_s: ph.hold_s,
                legs: 1,
                repair: None,
                transition_certified: Some(true),
                formation: Some(k),
                heading: None,
                motion: None,
                details: (k == 0).then(|| aeroswarm_mission::PhaseDetails {
                    min_spacing_m: Some(61f64.sqrt()),
                    requested_transition_s: None,
                    cue_s: None,
                    heading_late_s: None,
                    parked_drones: Some(Vec::new()),
                    colors: Some(vec!["#ff0000".into(), "#00ff00".into(), "#0000ff".into()]),
                    assignment: aeroswarm_plan::Objective::SumSquared,
                    assignment_optimal: true,
                    cost_sum_sq_m2: 0.0,
                    longest_flight_m: 0.0,
                    peak_speed_horizontal_mps: 0.0,
                    peak_speed_vertical_mps: 0.0,
                    peak_accel_mps2: 0.0,
                    limit_violations: Vec::new(),
                }),
            })
            .collect(),
        original_ids: None,
        lost: None,
    };
    aeroswarm_mission::PlanFolder::new(dir)
        .write_plan(&plan, &envelope, &certificate, &summary, 10.0)
        .unwrap();
}

fn opened() -> (tempfile::TempDir, ShowFolder) {
    let dir = tempfile::tempdir().unwrap();
    folder(dir.path());
    let f = ShowFolder::open(dir.path()).unwrap();
    (dir, f)
}

fn near(a: [u8; 3], b: [u8; 3], tol: i32) -> bool {
    a.iter()
        .zip(b)
        .all(|(x, y)| (*x as i32 - y as i32).abs() <= tol)
}

#[test]
fn gif_has_the_frames_and_the_drones_where_the_plan_puts_them() {
    let (dir, f) = opened();
    let opts = GifOptions {
        fps: 4.0,
        size: (320, 240),
        trail: 0,
        ..GifOptions::default()
    };
    let path = dir.path().join("swarm.gif");
    let report = render_gif(&f, &opts, &path, &|_, _| {}).unwrap();
    assert_eq!(report.frames, 33, "8 s at 4 fps, both ends");
    assert_eq!(report.times, frame_times(&f, &opts).unwrap());

    let file = std::io::BufReader::new(std::fs::File::open(&path).unwrap());
    let frames: Vec<_> = image::codecs::gif::GifDecoder::new(file)
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap();
    assert_eq!(frames.len(), 33);
    let scene = Scene::new(&f, &opts);
    // Frame 0 (t = 0): the first formation's colours; frame 28 (t = 7 s): moved 6 m east,
    // drawn in the second formation's palette colour.
    for (k, t) in [(0usize, 0.0), (28, 7.0)] {
        let img = frames[k].buffer();
        assert_eq!(img.dimensions(), (320, 240));
        let positions = f.planned(t);
        let px = scene.project(t, &positions).unwrap();
        let colors = aeroswarm_viz::colors::colors_for_phase(&f, f.phase_at(t));
        for (d, &(x, y)) in px.iter().enumerate() {
            let p = img.get_pixel(x as u32, y as u32);
            assert!(
                near([p[0], p[1], p[2]], colors[d], 40),
                "frame {k}, drone {d} at ({x}, {y}): {p:?}, want {:?}",
                colors[d]
            );
        }
        // Where drone 0 was at the start, nothing of its colour remains by t = 7 s.
        if k == 28 {
            let (x0, y0) = scene.project(0.0, &f.planned(0.0)).unwrap()[0];
            let p = img.get_pixel(x0 as u32, y0 as u32);
            assert!(!near([p[0], p[1], p[2]], colors[0], 40), "{p:?}");
        }
    }
}

/// A mixed fleet's large drone is drawn larger (its body radius three times the others'), and
/// the legend names the types in the top right corner.
#[test]
fn gif_draws_a_mixed_fleets_types_by_size_with_a_legend() {
    use aeroswarm_plan::fleet::{VehicleType, Vehicles};
    let kind = |name: &str, sep: f64, body: f64| VehicleType {
        name: name.into(),
        separation: aeroswarm_plan::Separation::sphere(sep),
        body_radius_m: body,
        max_speed_horizontal_mps: 10.0,
        max_speed_vertical_mps: 5.0,
        max_accel_mps2: 6.0,
        ground: false,
    };
    let dir = tempfile::tempdir().unwrap();
    folder_typed(
        dir.path(),
        None,
        Some(Vehicles {
            types: vec![kind("small", SEP, 0.25), kind("big", 4.0, 0.75)],
            of_drone: vec![0, 0, 1],
        }),
    );
    let f = ShowFolder::open(dir.path()).unwrap();
    let opts = GifOptions {
        fps: 1.0,
        size: (320, 240),
        trail: 0,
        ..GifOptions::default()
    };
    let path = dir.path().join("swarm.gif");
    render_gif(&f, &opts, &path, &|_, _| {}).unwrap();
    let file = std::io::BufReader::new(std::fs::File::open(&path).unwrap());
    let frames: Vec<_> = image::codecs::gif::GifDecoder::new(file)
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap();
    let img = frames[0].buffer();
    let scene = Scene::new(&f, &opts);
    let px = scene.project(0.0, &f.planned(0.0)).unwrap();
    let colors = aeroswarm_viz::colors::colors_for_phase(&f, f.phase_at(0.0));
    let r = scene.dot_radius();
    // Two and a half small radii to the side: inside the big drone's dot, outside the small's.
    let lit = |d: usize| {
        let (x, y) = px[d];
        let off = (2.5 * r as f64).round() as i32;
        let p = img.get_pixel((x + off) as u32, y as u32);
        near([p[0], p[1], p[2]], colors[d], 40)
    };
    assert!(lit(2), "the big drone's dot reaches 2.5 small radii");
    assert!(!lit(0), "the small drone's does not");
    // The legend: grey pixels in the top right corner, more than the same show of one type
    // has there.
    let grey = |img: &image::RgbaImage| {
        (200..320)
            .flat_map(|x| (0..40).map(move |y| (x, y)))
            .filter(|&(x, y)| {
                let p = img.get_pixel(x, y);
                near([p[0], p[1], p[2]], [170, 170, 170], 20)
            })
            .count()
    };
    let (plain_dir, plain) = opened();
    let plain_path = plain_dir.path().join("swarm.gif");
    render_gif(&plain, &opts, &plain_path, &|_, _| {}).unwrap();
    let file = std::io::BufReader::new(std::fs::File::open(&plain_path).unwrap());
    let plain_frames: Vec<_> = image::codecs::gif::GifDecoder::new(file)
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap();
    let (typed, one) = (grey(img), grey(plain_frames[0].buffer()));
    assert!(
        typed > one + 20,
        "a legend is drawn ({typed} grey pixels against {one})"
    );
}

/// A no-fly box is drawn as a wire frame in the volumes' colour: the middles of its four
/// uprights, projected as the drones are, are that colour in the first frame.
#[test]
fn gif_draws_the_no_fly_volumes() {
    let dir = tempfile::tempdir().unwrap();
    let volume = aeroswarm_types::obstacles::Obstacle::Box {
        min: [-2.0, 8.0, 2.0],
        max: [2.0, 10.0, 12.0],
    };
    folder_with(
        dir.path(),
        Some(aeroswarm_plan::envelope::NoFly {
            clearance_m: 1.0,
            volumes: vec![volume],
        }),
    );
    let f = ShowFolder::open(dir.path()).unwrap();
    let opts = GifOptions {
        fps: 1.0,
        size: (480, 360),
        trail: 0,
        ..GifOptions::default()
    };
    let path = dir.path().join("swarm.gif");
    render_gif(&f, &opts, &path, &|_, _| {}).unwrap();
    let file = std::io::BufReader::new(std::fs::File::open(&path).unwrap());
    let frames: Vec<_> = image::codecs::gif::GifDecoder::new(file)
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap();
    let scene = Scene::new(&f, &opts);
    let uprights: Vec<aeroswarm_types::Vec3> = [(-2.0, 8.0), (2.0, 8.0), (-2.0, 10.0), (2.0, 10.0)]
        .iter()
        .map(|&(x, y)| aeroswarm_types::Vec3::new(x, y, 7.0))
        .collect();
    let want = aeroswarm_viz::animation::VOLUME;
    let px = scene.project(0.0, &uprights).unwrap();
    let drawn = |img: &image::RgbaImage| {
        px.iter()
            .filter(|&&(x, y)| {
                // The line is one pixel wide: look within a pixel of the projection.
                (-1..=1).any(|dx| {
                    (-1..=1).any(|dy| {
                        let p = img.get_pixel((x + dx) as u32, (y + dy) as u32);
                        near([p[0], p[1], p[2]], [want.0, want.1, want.2], 40)
                    })
                })
            })
            .count()
    };
    let n = drawn(frames[0].buffer());
    assert!(n >= 3, "{n} of 4 uprights drawn");
    // Without volumes nothing is drawn in that colour there (same scene, same camera).
    let (plain_dir, plain) = opened();
    let p2 = plain_dir.path().join("swarm.gif");
    render_gif(&plain, &opts, &p2, &|_, _| {}).unwrap();
    let file = std::io::BufReader::new(std::fs::File::open(&p2).unwrap());
    let plain_frames: Vec<_> = image::codecs::gif::GifDecoder::new(file)
        .unwrap()
        .into_frames()
        .collect_frames()
        .unwrap();
    assert_eq!(drawn(plain_frames[0].buffer()), 0);
}

#[test]
fn gif_rejects_bad_options_by_name() {
    let (dir, f) = opened();
    let path = dir.path().join("swarm.gif");
    let cases = [
        (
            GifOptions {
                fps: 0.0,
                ..GifOptions::default()
            },
            "--fps",
        ),
        (
            GifOptions {
                from: Some(5.0),
                to: Some(4.0),
                ..GifOptions::default()
            },
            "--from/--to",
        ),
        (
            GifOptions {
                size: (10, 10),
                ..GifOptions::default()
            },
            "--size",
        ),
        (
            GifOptions {
                source: Source::Flown,
                ..GifOptions::default()
            },
            "states.csv",
        ),
    ];
    for (opts, want) in cases {
        let e = render_gif(&f, &opts, &path, &|_, _| {}).unwrap_err();
        assert!(e.to_string().contains(want), "{e}");
    }
    assert!(!path.exists(), "no half-written GIF");
}

#[test]
fn metrics_png_draws_the_safety_line_at_its_value() {
    let (dir, f) = opened();
    // A flight whose closest pair stays at three times the separation.
    let t: Vec<f64> = (0..=80).map(|k| k as f64 * 0.1).collect();
    let mut m = Metrics {
        t: t.clone(),
        flown: true,
        ..Metrics::default()
    };
    m.columns
        .insert("min_distance_m".into(), vec![3.0 * SEP; t.len()]);
    m.columns
        .insert("mean_speed_mps".into(), vec![1.0; t.len()]);
    let path = dir.path().join("metrics.png");
    let layout = render_png(&f, &m, &path).unwrap();
    let img = image::open(&path).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), aeroswarm_viz::plots::figure_size());
    let (x0, x1) = layout.safety_line_x;
    assert!(x1 - x0 > 200, "{layout:?}");
    let red_in_row = |y: i32| {
        (x0..x1)
            .filter(|&x| {
                let p = img.get_pixel(x as u32, y as u32);
                near([p[0], p[1], p[2]], [SAFETY.0, SAFETY.1, SAFETY.2], 40)
            })
            .count()
    };
    let span = (x1 - x0) as usize;
    assert!(
        red_in_row(layout.safety_line_y) > span / 3,
        "dashed line at its row"
    );
    assert!(
        red_in_row(layout.safety_line_y - 12) < span / 20,
        "and not above"
    );
    assert!(
        red_in_row(layout.safety_line_y + 12) < span / 20,
        "nor below"
    );
    // The curve at 3 × separation sits three times as far above the zero line: find the
    // dark curve pixels in the middle column and compare heights.
    let xm = ((x0 + x1) / 2) as u32;
    let dark: Vec<i32> = (0..img.height())
        .filter(|&y| near(img.get_pixel(xm, y).0, [30, 30, 30], 30))
        .map(|y| y as i32)
        .filter(|&y| y < layout.safety_line_y && y > layout.safety_line_y - 200)
        .collect();
    assert!(!dark.is_empty(), "curve drawn above the line");
    let curve_y = dark.iter().sum::<i32>() as f64 / dark.len() as f64;
    let zero_y = layout.zero_y as f64;
    let ratio = (zero_y - layout.safety_line_y as f64) / (zero_y - curve_y);
    assert!((ratio - 1.0 / 3.0).abs() < 0.03, "ratio {ratio}");
}

#[test]
fn viewer_page_is_self_contained_and_carries_the_plan() {
    let (_dir, f) = opened();
    let (page, report) = viewer_html(&f, &ViewerOptions::default()).unwrap();
    for banned in ["src=\"http", "href=\"http", "<link", "import(", "fetch("] {
        assert!(!page.contains(banned), "page contains {banned}");
    }
    assert!(page.contains("window.__aeroswarm"));
    let (data, _) = viewer_data(&f, &ViewerOptions::default()).unwrap();
    assert_eq!(data["drones"], 3);
    assert_eq!(data["phases"].as_array().unwrap().len(), 2);
    // The segments decode to the plan's numbers.
    let b64 = data["motion"]["segments"].as_str().unwrap();
    use base64::Engine;
    let raw = base64::engine::general_purpose::STANDARD
        .decode(b64)
        .unwrap();
    let floats: Vec<f32> = raw
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    assert_eq!(floats.len(), 3 * 3 * 8);
    let q = &f.plan.segments[2][1];
    let s = &floats[(2 * 3 + 1) * 8..(2 * 3 + 2) * 8];
    assert_eq!(s[0] as f64, q.t0);
    assert_eq!(s[5] as f64, q.p1.x);
    // The certificate's closest approach is on the curve, no higher than its lowest point.
    let low = report.lowest.unwrap();
    let cert = f.closest.unwrap();
    assert_eq!(low.pair, (0, 1));
    assert!((cert.distance_m - 61f64.sqrt()).abs() < 1e-9, "{cert:?}");
    assert!(cert.distance_m <= low.distance_m + 1e-9, "{cert:?} {low:?}");
}

#[test]
fn states_reader_names_the_line_of_bad_rows() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("t,drone,x,y,z\n", 1, "header must start with"),
        (
            "drone,t,x,y,z\n0,0,1,2,3\n1,0,1,2,x\n",
            3,
            "`z` is not a number",
        ),
        ("drone,t,x,y,z\n1,0,1,2,3\n", 2, "expected drone 0"),
        (
            "drone,t,x,y,z\n0,0,1,2,3\n0,0.1,1,2,3\n",
            2,
            "has 1 drones, the plan 2",
        ),
        ("drone,t,x,y,z\n0,0,1,2,inf\n", 2, "not finite"),
    ];
    for (text, line, want) in cases {
        let path = dir.path().join("states.csv");
        std::fs::write(&path, text).unwrap();
        let r = StatesReader::open(&path, 2).and_then(|mut r| {
            while r.next_frame()?.is_some() {}
            Ok(())
        });
        let e = r.unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains(want), "{text:?}: {msg}");
        match e {
            VizError::Csv { line: l, .. } => assert_eq!(l, line, "{text:?}: {msg}"),
            other => panic!("{other:?}"),
        }
    }
}

#[test]
fn bad_folders_say_what_is_wrong_and_where() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path();
    assert!(matches!(
        ShowFolder::open(&p.join("nope")),
        Err(VizError::NotAFolder(_))
    ));
    let e = ShowFolder::open(p).unwrap_err().to_string();
    assert!(e.contains("no trajectories.json"), "{e}");
    folder(p);
    let good: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(p.join("plan.json")).unwrap()).unwrap();
    std::fs::write(p.join("plan.json"), "{\n  \"phases\": [1,\n").unwrap();
    let e = ShowFolder::open(p).unwrap_err().to_string();
    assert!(e.contains("plan.json:2:"), "{e}");
    let bad_colors = [
        (json!(["#ff0000"]), "has 1 colours for 3 drones"),
        (json!(["#ff0000", "red", "#000000"]), "colors[1]: `red`"),
    ];
    for (colors, want) in bad_colors {
        let mut plan = good.clone();
        plan["phases"][0]["colors"] = colors;
        std::fs::write(p.join("plan.json"), plan.to_string()).unwrap();
        let e = ShowFolder::open(p).unwrap_err().to_string();
        assert!(e.contains(want), "{e}");
    }
    // A plan.json of another format or version is refused by name.
    let mut other = good.clone();
    other["version"] = json!(7);
    std::fs::write(p.join("plan.json"), other.to_string()).unwrap();
    let e = ShowFolder::open(p).unwrap_err().to_string();
    assert!(
        e.contains("not an `aeroswarm-plan` file of version 1"),
        "{e}"
    );
}

#[test]
fn flown_frames_are_the_recorded_ones_nearest_each_time() {
    let (dir, _) = opened();
    // A recording at 2 Hz for 3 drones: x = t for every drone.
    let mut text = String::from("drone,t,x,y,z,vx,vy,vz\n");
    for k in 0..=16 {
        let t = k as f64 * 0.5;
        for d in 0..3 {
            text.push_str(&format!("{d},{t},{t},{d},5,0,0,0\n"));
        }
    }
    std::fs::write(dir.path().join("states.csv"), text).unwrap();
    let f = ShowFolder::open(dir.path()).unwrap();
    assert_eq!(Source::default_for(&f), Source::Flown);
    let mut s = aeroswarm_viz::frames::FrameStream::new(
        &f,
        Source::Flown,
        vec![0.0, 0.2, 0.3, 1.0, 7.9, 8.4, 9.0],
    )
    .unwrap();
    let mut got = Vec::new();
    while let Some(fr) = s.next_frame().unwrap() {
        assert_eq!(fr.positions[2].x, fr.t);
        got.push(fr.t);
    }
    // 8.4 is within a step of the last frame (8.0); 9.0 is past the recording.
    assert_eq!(got, vec![0.0, 0.0, 0.5, 1.0, 8.0, 8.0]);
}
