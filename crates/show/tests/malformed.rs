//! A table of malformed show files: each must fail with its own message, at the right place.

use aeroswarm_show::{ShowError, load};
use std::path::Path;

const BASE: &str = r#"version = 1
drones = 4

[start]
kind = "grid"
spacing = 3.0

[limits]
min_separation = 1.0
geofence = { min = [-50.0, -50.0, 0.0], max = [50.0, 50.0, 60.0] }

[[formations]]
name = "ring"
pattern = { kind = "circle", radius = 5.0 }
placement = { centre = [0.0, 0.0, 10.0] }
transition = 4.0
hold = 1.0
"#;

struct Case {
    name: &'static str,
    /// Replace the first occurrence of `from` in the base show with `to`.
    from: &'static str,
    to: &'static str,
    /// The diagnostic must point at the first occurrence of this text in the edited show
    /// (`None`: no position, as for a missing key).
    at: Option<&'static str>,
    /// The message must contain each of these.
    says: &'static [&'static str],
}

const CASES: &[Case] = &[
    Case {
        name: "a hold shorter than a segment",
        from: "hold = 1.0",
        to: "hold = 0.0004",
        at: Some("0.0004"),
        says: &[
            "`formations[0].hold`",
            "0 or at least 0.001 s (MIN_SEGMENT_S)",
        ],
    },
    Case {
        name: "a cue that is no time",
        from: "hold = 1.0",
        to: "hold = 1.0\nat = \"1:75\"",
        at: Some("\"1:75\""),
        says: &[
            "`formations[0].at`",
            "`1:75` is not a time of the form mm:ss.fff",
        ],
    },
    Case {
        name: "a cue in beats without a grid",
        from: "hold = 1.0",
        to: "hold = 1.0\nat = { beat = 8 }",
        at: Some("{ beat = 8 }"),
        says: &["a cue in beats needs `planner.beat`"],
    },
    Case {
        name: "a beat grid without beats",
        from: "[limits]",
        to: "[planner]\nbeat = { bpm = 0.0 }\n\n[limits]",
        at: Some("0.0 }"),
        says: &["`planner.beat.bpm`", "must be within [0.000694, 1000]"],
    },
    Case {
        name: "cues out of order",
        from: "hold = 1.0\n",
        to: "hold = 1.0\nat = 30.0\n\n[[formations]]\nname = \"again\"\npattern = { kind = \"circle\", radius = 6.0 }\nplacement = { centre = [0.0, 0.0, 10.0] }\ntransition = 4.0\nat = \"0:20\"\n",
        at: Some("\"0:20\""),
        says: &[
            "`formations[1].at`",
            "cue 0:20.000 comes before or at the cue of `ring` (0:30.000)",
        ],
    },
    Case {
        name: "a light effect past the hold",
        from: "hold = 1.0",
        to: "hold = 1.0\ncolor = \"#ff0000\"\nlight = { effects = [{ kind = \"blink\", start = 0.5, duration = 2.0, color = \"#ffffff\" }] }",
        at: Some("2.0, color"),
        says: &[
            "`formations[0].light.effects[0].duration`",
            "ends 2.5 s after the drones arrive, after the hold (1 s)",
        ],
    },
    Case {
        name: "overlapping light effects",
        from: "hold = 1.0",
        to: "hold = 9.0\ncolor = \"#ff0000\"\nlight = { effects = [{ kind = \"pulse\", duration = 3.0, color = \"#ffffff\" }, { kind = \"blink\", start = 2.0, duration = 1.0, color = \"#ffffff\" }] }",
        at: Some("2.0, duration = 1.0"),
        says: &[
            "`formations[0].light.effects[1].start`",
            "before the previous effect ends (3 s)",
        ],
    },
    Case {
        name: "a blink too fast",
        from: "hold = 1.0",
        to: "hold = 1.0\ncolor = \"#ff0000\"\nlight = { effects = [{ kind = \"blink\", duration = 1.0, period = 0.01, color = \"#ffffff\" }] }",
        at: Some("0.01"),
        says: &["MIN_EFFECT_PERIOD_S", "got 0.01"],
    },
    Case {
        name: "a sweep with a period",
        from: "hold = 1.0",
        to: "hold = 1.0\ncolor = \"#ff0000\"\nlight = { effects = [{ kind = \"sweep\", duration = 1.0, period = 0.5, color = \"#ffffff\" }] }",
        at: Some("0.5, color"),
        says: &["only `blink` and `pulse` have a period"],
    },
    Case {
        name: "a bad effect colour",
        from: "hold = 1.0",
        to: "hold = 1.0\ncolor = \"#ff0000\"\nlight = { effects = [{ kind = \"pulse\", duration = 1.0, color = \"white\" }] }",
        at: Some("\"white\""),
        says: &["`white` is not a colour of the form #rrggbb"],
    },
    Case {
        name: "an unknown effect",
        from: "hold = 1.0",
        to: "hold = 1.0\nlight = { effects = [{ kind = \"strobe\", duration = 1.0, color = \"#ffffff\" }] }",
        at: Some("\"strobe\""),
        says: &["unknown variant `strobe`", "blink", "pulse", "sweep"],
    },
    Case {
        name: "a motion without a hold",
        from: "hold = 1.0",
        to: "hold = 0.0\nmotion = { degrees = 90.0 }",
        at: Some("{ degrees"),
        says: &[
            "`formations[0].motion`",
            "moves during its hold: give it a `hold`",
        ],
    },
    Case {
        name: "a motion with an angle and a rate",
        from: "hold = 1.0",
        to: "hold = 10.0\nmotion = { degrees = 90.0, rate_dps = 7.5 }",
        at: Some("7.5"),
        says: &[
            "`formations[0].motion.rate_dps`",
            "give `degrees` or `rate_dps`, not both",
        ],
    },
    Case {
        name: "a motion too fast for the limits",
        from: "hold = 1.0",
        to: "hold = 1.0\nmotion = { degrees = 360.0 }",
        at: Some("{ degrees"),
        says: &[
            "formation `ring` turns 360.0°",
            "need at least",
            "lengthen the hold",
        ],
    },
    Case {
        name: "a motion out of the geofence",
        from: "hold = 1.0",
        to: "hold = 100.0\nmotion = { translate = [0.0, 48.0, 0.0] }",
        at: Some("{ translate"),
        says: &["the motion carries point", "out of the geofence"],
    },
    Case {
        name: "a motion about no axis",
        from: "hold = 1.0",
        to: "hold = 10.0\nmotion = { axis = [0.0, 0.0, 0.0], degrees = 10.0 }",
        at: Some("[0.0, 0.0, 0.0]"),
        says: &["`formations[0].motion.axis`", "must be a direction"],
    },
    Case {
        name: "a motion that moves nothing",
        from: "hold = 1.0",
        to: "hold = 10.0\nmotion = { axis = \"x\" }",
        at: Some("{ axis"),
        says: &["`formations[0].motion`", "moves nothing"],
    },
    Case {
        name: "a motion longer than its hold",
        from: "hold = 1.0",
        to: "hold = 10.0\nmotion = { degrees = 10.0, duration = 12.5 }",
        at: Some("12.5"),
        says: &["`formations[0].motion.duration`", "fit the 10 s hold"],
    },
    Case {
        name: "a motion with an unknown key",
        from: "hold = 1.0",
        to: "hold = 10.0\nmotion = { spin = 3.0 }",
        at: Some("spin"),
        says: &["unknown field `spin`"],
    },
    Case {
        name: "a gradient and a colour",
        from: "hold = 1.0",
        to: "hold = 1.0\ncolor = \"#ff0000\"\ngradient = { axis = \"z\", from = \"#000000\", to = \"#ffffff\" }",
        at: Some("{ axis"),
        says: &["give one of `color`, `colors`, `gradient` and `image`"],
    },
    Case {
        name: "an image and a gradient",
        from: "hold = 1.0",
        to: "hold = 1.0\ngradient = { axis = \"z\", from = \"#000000\", to = \"#ffffff\" }\nimage = { path = \"sky.png\" }",
        at: Some("{ path"),
        says: &[
            "`formations[0].image`",
            "give one of `color`, `colors`, `gradient` and `image`",
        ],
    },
    Case {
        name: "an image that is not there",
        from: "hold = 1.0",
        to: "hold = 1.0\nimage = { path = \"missing.png\" }",
        at: Some("\"missing.png\""),
        says: &["`formations[0].image.path`", "missing.png", "not found"],
    },
    Case {
        name: "an image that is no PNG",
        from: "hold = 1.0",
        to: "hold = 1.0\nimage = { path = \"garbage.png\" }",
        at: Some("\"garbage.png\""),
        says: &["`formations[0].image.path`", "is not a readable PNG image"],
    },
    Case {
        name: "an image of no width",
        from: "hold = 1.0",
        to: "hold = 1.0\nimage = { path = \"sky.png\", width = -2.0 }",
        at: Some("-2.0"),
        says: &[
            "`formations[0].image.width`",
            "must be greater than zero, got -2",
        ],
    },
    Case {
        name: "an image wider than the world",
        from: "hold = 1.0",
        to: "hold = 1.0\nimage = { path = \"sky.png\", width = 1e9 }",
        at: Some("1e9"),
        says: &["`formations[0].image.width`", "2 × MAX_COORDINATE_M"],
    },
    Case {
        name: "an image with an unknown key",
        from: "hold = 1.0",
        to: "hold = 1.0\nimage = { path = \"sky.png\", plane = \"xz\" }",
        at: Some("plane"),
        says: &["unknown field `plane`", "path", "width"],
    },
    Case {
        name: "a gradient along no axis",
        from: "hold = 1.0",
        to: "hold = 1.0\ngradient = { axis = \"w\", from = \"#000000\", to = \"#ffffff\" }",
        at: Some("\"w\""),
        says: &["unknown variant `w`"],
    },
    Case {
        name: "syntax error",
        from: "drones = 4",
        to: "drones = ",
        at: Some("\n\n[start]"),
        says: &["string values must be quoted", "expected"],
    },
    Case {
        name: "unknown top-level key",
        from: "drones = 4",
        to: "drones = 4\ndornes = 5",
        at: Some("dornes"),
        says: &["unknown field `dornes`", "`drones`"],
    },
    Case {
        name: "unknown pattern kind",
        from: "kind = \"circle\"",
        to: "kind = \"hart\"",
        at: Some("\"hart\""),
        says: &["unknown variant `hart`", "`heart`"],
    },
    Case {
        name: "unknown pattern key",
        from: "radius = 5.0",
        to: "radus = 5.0",
        at: Some("radus"),
        says: &["unknown field `radus`", "`radius`"],
    },
    Case {
        name: "negative drone count",
        from: "drones = 4",
        to: "drones = -4",
        at: Some("-4"),
        says: &["invalid value", "-4"],
    },
    Case {
        name: "zero drones",
        from: "drones = 4",
        to: "drones = 0",
        at: Some("0\n"),
        says: &["at least one drone"],
    },
    Case {
        name: "NaN radius",
        from: "radius = 5.0",
        to: "radius = nan",
        at: Some("nan"),
        says: &["`formations[0].pattern.radius`", "finite"],
    },
    Case {
        name: "negative radius",
        from: "radius = 5.0",
        to: "radius = -5.0",
        at: Some("-5.0"),
        says: &["greater than zero", "-5"],
    },
    Case {
        name: "zero transition",
        from: "transition = 4.0",
        to: "transition = 0",
        at: Some("0\nhold"),
        says: &["`formations[0].transition`", "greater than zero"],
    },
    Case {
        name: "transition word",
        from: "transition = 4.0",
        to: "transition = \"fast\"",
        at: Some("\"fast\""),
        says: &["\"auto\""],
    },
    Case {
        name: "future version",
        from: "version = 1",
        to: "version = 2",
        at: Some("2\n"),
        says: &["unsupported show format version 2"],
    },
    Case {
        name: "infinite separation",
        from: "min_separation = 1.0",
        to: "min_separation = inf",
        at: Some("inf"),
        says: &["`limits.min_separation`", "finite"],
    },
    Case {
        name: "floor above ceiling",
        from: "min_separation = 1.0",
        to: "min_separation = 1.0\naltitude_floor = 200.0",
        at: Some("200.0"),
        says: &["below altitude_ceiling"],
    },
    Case {
        name: "inverted geofence",
        from: "max = [50.0, 50.0, 60.0]",
        to: "max = [50.0, -60.0, 60.0]",
        at: Some("[50.0, -60.0"),
        says: &["axis y", "min -50 ≥ max -60"],
    },
    Case {
        name: "formation outside geofence",
        from: "radius = 5.0",
        to: "radius = 80.0",
        at: Some("[0.0, 0.0, 10.0]"),
        says: &["outside the geofence"],
    },
    Case {
        name: "formation below the floor",
        from: "centre = [0.0, 0.0, 10.0]",
        to: "centre = [0.0, 0.0, 1.0]",
        at: Some("[0.0, 0.0, 1.0]"),
        says: &[
            "below altitude_floor",
            "raise `placement.centre` by at least 1.00 m",
        ],
    },
    Case {
        name: "too tight for min separation",
        from: "radius = 5.0",
        to: "radius = 0.5",
        at: Some("{ kind = \"circle\""),
        says: &[
            "cannot fit 4 drones 1 m apart",
            "smallest scale that fits is 1.415",
        ],
    },
    Case {
        name: "missing logo",
        from: "{ kind = \"circle\", radius = 5.0 }",
        to: "{ kind = \"logo\", image = \"nope.png\" }",
        at: Some("\"nope.png\""),
        says: &["`formations[0].pattern.image`", "nope.png", "not found"],
    },
    Case {
        name: "unreadable PNG",
        from: "{ kind = \"circle\", radius = 5.0 }",
        to: "{ kind = \"logo\", image = \"garbage.png\" }",
        at: Some("\"garbage.png\""),
        says: &["not a readable PNG"],
    },
    Case {
        name: "SVG without paths",
        from: "{ kind = \"circle\", radius = 5.0 }",
        to: "{ kind = \"svg\", file = \"empty.svg\" }",
        at: Some("\"empty.svg\""),
        says: &["has no path"],
    },
    Case {
        name: "colour list too short",
        from: "hold = 1.0",
        to: "hold = 1.0\ncolors = [\"#ff0000\"]",
        at: Some("[\"#ff0000\"]"),
        says: &["has 1 colours for 4 drones"],
    },
    Case {
        name: "bad colour",
        from: "hold = 1.0",
        to: "hold = 1.0\ncolor = \"#ggg\"",
        at: Some("\"#ggg\""),
        says: &["not a colour of the form #rrggbb"],
    },
    Case {
        name: "no formations key",
        from: "[[formations]]",
        to: "[[formation]]",
        at: Some("formation]]"),
        says: &["unknown field `formation`"],
    },
    Case {
        name: "zero start spacing",
        from: "spacing = 3.0",
        to: "spacing = 0.0",
        at: Some("0.0\n"),
        says: &["`start.spacing`", "greater than zero"],
    },
    Case {
        name: "union counts disagree",
        from: "{ kind = \"circle\", radius = 5.0 }",
        to: "{ kind = \"union\", split = \"count\", parts = [{ kind = \"circle\", radius = 5.0, count = 1 }, { kind = \"circle\", radius = 9.0, count = 1 }] }",
        at: Some("[{ kind"),
        says: &["add up to 2", "4 drones"],
    },
    Case {
        name: "string for a number",
        from: "radius = 5.0",
        to: "radius = \"ten\"",
        at: Some("{ kind = \"circle\""),
        says: &["invalid type", "f64"],
    },
    Case {
        name: "nested pattern error",
        from: "{ kind = \"circle\", radius = 5.0 }",
        to: "{ kind = \"union\", parts = [{ kind = \"circle\", radius = 5.0 }, { kind = \"heart\", size = -1.0 }] }",
        at: Some("-1.0"),
        says: &["`formations[0].pattern.parts[1].size`"],
    },
    Case {
        name: "both angle forms",
        from: "centre = [0.0, 0.0, 10.0]",
        to: "centre = [0.0, 0.0, 10.0], yaw = 1.0, yaw_deg = 5.0",
        at: Some("5.0 }\ntransition"),
        says: &["not both"],
    },
    Case {
        name: "no drones fly a formation",
        from: "name = \"ring\"",
        to: "name = \"ring\"\ndrones = 0",
        at: Some("0\npattern"),
        says: &[
            "`formations[0].drones`",
            "between 1 and the fleet's 4 drones, got 0",
        ],
    },
    Case {
        name: "more drones than the fleet",
        from: "name = \"ring\"",
        to: "name = \"ring\"\ndrones = 9",
        at: Some("9\npattern"),
        says: &["between 1 and the fleet's 4 drones, got 9"],
    },
    Case {
        name: "parking grid tighter than the separation",
        from: "name = \"ring\"",
        to: "name = \"ring\"\ndrones = 2\nspares = { spacing = 0.5 }",
        at: Some("0.5 }"),
        says: &[
            "`formations[0].spares.spacing`",
            "at least min_separation (1 m)",
        ],
    },
    Case {
        name: "parking layer on top of the formation",
        from: "name = \"ring\"",
        to: "name = \"ring\"\ndrones = 2\nspares = { centre = [0.0, 5.0, 10.0] }",
        at: Some("[0.0, 5.0, 10.0] }"),
        says: &["`formations[0].spares.centre`", "inside the separation"],
    },
    Case {
        name: "no room to park",
        from: "min_separation = 1.0\ngeofence = { min = [-50.0, -50.0, 0.0], max = [50.0, 50.0, 60.0] }\n\n[[formations]]\nname = \"ring\"",
        to: "min_separation = 1.0\naltitude_floor = 9.5\naltitude_ceiling = 10.5\n\n[[formations]]\nname = \"ring\"\ndrones = 2",
        at: Some("2\npattern"),
        says: &["`formations[0].drones`", "no room to park 2 spare drones"],
    },
];

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, text[start..offset].chars().count() + 1)
}

#[test]
fn the_base_show_is_valid() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("base.toml");
    std::fs::write(&p, BASE).unwrap();
    let l = load(&p).unwrap();
    assert_eq!(l.show.formations[0].points.len(), 4);
}

#[test]
fn every_malformed_show_fails_with_its_message_at_its_place() {
    assert!(CASES.len() >= 15);
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("garbage.png"), b"this is not a png").unwrap();
    image::RgbaImage::from_pixel(4, 2, image::Rgba([9, 9, 9, 255]))
        .save(dir.path().join("sky.png"))
        .unwrap();
    std::fs::write(
        dir.path().join("empty.svg"),
        "<svg xmlns=\"http://www.w3.org/2000/svg\"><g/></svg>",
    )
    .unwrap();
    let mut failures = Vec::new();
    for c in CASES {
        assert!(BASE.contains(c.from), "{}: base lacks {:?}", c.name, c.from);
        let text = BASE.replacen(c.from, c.to, 1);
        let path = dir.path().join("show.toml");
        std::fs::write(&path, &text).unwrap();
        let diags = match load(&path) {
            Err(ShowError::Invalid(d)) => d,
            other => {
                failures.push(format!(
                    "{}: expected an invalid show, got {other:?}",
                    c.name
                ));
                continue;
            }
        };
        let d = &diags[0];
        let shown = d.to_string();
        for s in c.says {
            if !shown.contains(s) {
                failures.push(format!("{}: message lacks {s:?}:\n{shown}", c.name));
            }
        }
        assert!(
            shown.contains("show.toml"),
            "{}: no file name in {shown}",
            c.name
        );
        let want = c.at.map(|a| {
            line_col(
                &text,
                text.find(a)
                    .unwrap_or_else(|| panic!("{}: marker {a:?}", c.name)),
            )
        });
        if d.position != want {
            failures.push(format!(
                "{}: position {:?}, want {want:?}:\n{shown}",
                c.name, d.position
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n\n{}",
        failures.len(),
        CASES.len(),
        failures.join("\n\n")
    );
}

#[test]
fn json_shows_are_read_and_their_errors_located() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("show.json");
    let good = r#"{"version": 1, "drones": 3, "start": {"kind": "grid", "spacing": 2.0},
  "limits": {"min_separation": 1.0},
  "formations": [{"pattern": {"kind": "circle", "radius": 4}, "placement": {"centre": [0, 0, 10]}, "transition": "auto"}]}"#;
    std::fs::write(&p, good).unwrap();
    assert_eq!(load(&p).unwrap().show.drones, 3);
    std::fs::write(&p, good.replace("\"spacing\": 2.0}", "\"spacing\": 2.0,}")).unwrap();
    let Err(ShowError::Invalid(d)) = load(&p) else {
        panic!("expected invalid")
    };
    assert_eq!(d[0].position.map(|p| p.0), Some(1));
    // Semantic errors in JSON name the key even without a position.
    std::fs::write(&p, good.replace("\"radius\": 4", "\"radius\": -4")).unwrap();
    let Err(ShowError::Invalid(d)) = load(&p) else {
        panic!("expected invalid")
    };
    assert_eq!(d[0].key.as_deref(), Some("formations[0].pattern.radius"));
}

#[test]
fn missing_file_is_an_io_error() {
    assert!(matches!(
        load(Path::new("/nonexistent/show.toml")),
        Err(ShowError::Io { .. })
    ));
}

#[test]
fn warnings_do_not_stop_a_show() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("tight.toml");
    // A ground grid denser than the separation is an error (a drone taking off beside a
    // parked one must keep the separation); other start layouts only warn.
    std::fs::write(&p, BASE.replace("spacing = 3.0", "spacing = 0.5")).unwrap();
    let Err(ShowError::Invalid(d)) = load(&p) else {
        panic!("a dense ground grid must be refused")
    };
    assert_eq!(d[0].key.as_deref(), Some("start.spacing"));
    assert_eq!(d[0].position, Some((6, 11)));
    std::fs::write(
        dir.path().join("start.csv"),
        "x,y,z\n0,0,5\n0.5,0,5\n10,0,5\n20,0,5\n",
    )
    .unwrap();
    std::fs::write(
        &p,
        BASE.replace(
            "kind = \"grid\"\nspacing = 3.0",
            "kind = \"file\"\nfile = \"start.csv\"",
        ),
    )
    .unwrap();
    let l = load(&p).unwrap();
    assert!(
        l.warnings
            .iter()
            .any(|w| w.message.contains("start 0.50 m apart")),
        "{:?}",
        l.warnings
    );
}

/// Colours from an image: each point takes the pixel under it in the pattern's own plane,
/// before the placement stands the formation up, dimmed by the pixel's alpha.
#[test]
fn image_colours_follow_the_pattern_frame() {
    let dir = tempfile::tempdir().unwrap();
    // 4 × 2 pixels: top row red, green, blue, white; bottom row dark, half-transparent white,
    // transparent red, yellow.
    let px = [
        [255, 0, 0, 255],
        [0, 255, 0, 255],
        [0, 0, 255, 255],
        [255, 255, 255, 255],
        [10, 20, 30, 255],
        [255, 255, 255, 128],
        [255, 0, 0, 0],
        [255, 255, 0, 255],
    ];
    let img = image::RgbaImage::from_fn(4, 2, |x, y| image::Rgba(px[(y * 4 + x) as usize]));
    img.save(dir.path().join("sky.png")).unwrap();
    // Eight points on the pixel centres of an 8 m × 4 m image centred on the origin, stood up
    // and turned by the placement (which must not change who gets which colour).
    let pts: Vec<String> = (0..8)
        .map(|k| {
            let (x, y) = (k % 4, k / 4);
            format!("[{}, {}, 0.0]", -3.0 + 2.0 * x as f64, 1.0 - 2.0 * y as f64)
        })
        .collect();
    std::fs::write(dir.path().join("pts.json"), format!("[{}]", pts.join(", "))).unwrap();
    let show = |image: &str| {
        BASE.replace("drones = 4", "drones = 8")
            .replace(
                "pattern = { kind = \"circle\", radius = 5.0 }",
                "pattern = { kind = \"points\", file = \"pts.json\" }",
            )
            .replace(
                "placement = { centre = [0.0, 0.0, 10.0] }",
                &format!(
                    "placement = {{ centre = [0.0, 0.0, 20.0], roll_deg = 90.0, yaw_deg = 30.0 }}\n{image}"
                ),
            )
    };
    let want: Vec<[u8; 3]> = vec![
        [255, 0, 0],
        [0, 255, 0],
        [0, 0, 255],
        [255, 255, 255],
        [10, 20, 30],
        [128, 128, 128],
        [0, 0, 0],
        [255, 255, 0],
    ];
    let p = dir.path().join("show.toml");
    for image in [
        "image = { path = \"sky.png\", width = 8.0 }",
        // Stretched over the points' extent (6 m × 2 m), the same pixels fall under them.
        "image = { path = \"sky.png\" }",
    ] {
        std::fs::write(&p, show(image)).unwrap();
        let l = load(&p).unwrap_or_else(|e| panic!("{image}: {e}"));
        let f = &l.show.formations[0];
        assert!(
            f.points.iter().all(|q| q.z > 10.0),
            "stood up: {:?}",
            f.points
        );
        assert_eq!(f.colors.as_deref(), Some(&want[..]), "{image}");
    }
    // A wider image lays its middle pixels under the points: at 16 m the points span the
    // middle half, so each point takes the pixel of its half of the image's middle.
    std::fs::write(&p, show("image = { path = \"sky.png\", width = 16.0 }")).unwrap();
    let f = &load(&p).unwrap().show.formations[0];
    let c = f.colors.as_ref().unwrap();
    assert_eq!(
        c[0],
        [0, 255, 0],
        "x = −3 m of a 16 m image is its second pixel"
    );
    assert_eq!(c[3], [0, 0, 255], "x = 3 m is its third");
}

/// A mixed fleet: four show drones and two large ones that keep 3 m, each type on its own
/// part of the formation.
const MIXED: &str = r#"version = 1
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
name = "big"
count = 2
separation = 3.0
start = { kind = "grid", spacing = 4.0, origin = [0.0, -20.0, 0.0] }

[[formations]]
name = "pair"
transition = 4.0
hold = 1.0
vehicles = ["show", "big"]

[formations.pattern]
kind = "union"

[[formations.pattern.parts]]
kind = "circle"
radius = 2.0
count = 4
translate = [0.0, 0.0, 10.0]

[[formations.pattern.parts]]
kind = "line"
length = 6.0
count = 2
translate = [0.0, -10.0, 10.0]
"#;

const MIXED_CASES: &[Case] = &[
    Case {
        name: "counts that do not add up to the fleet",
        from: "count = 4\n",
        to: "count = 3\n",
        at: Some("vehicles]]"),
        says: &["`vehicles`", "add up to 5, but the show has 6 drones"],
    },
    Case {
        name: "a type below the show's separation",
        from: "separation = 3.0",
        to: "separation = 0.5",
        at: Some("0.5"),
        says: &["`vehicles[1].separation`", "must be within [1, 1000] m"],
    },
    Case {
        name: "a type faster than the show allows",
        from: "separation = 3.0",
        to: "separation = 3.0\nmax_speed_horizontal = 50.0",
        at: Some("50.0\nstart"),
        says: &["`vehicles[1].max_speed_horizontal`", "at most the show's"],
    },
    Case {
        name: "two types of one name",
        from: "name = \"big\"",
        to: "name = \"show\"",
        at: Some("\"show\"\ncount = 2"),
        says: &["`vehicles[1].name`", "`show` names two types"],
    },
    Case {
        name: "a body wider than its separation allows",
        from: "separation = 3.0",
        to: "separation = 3.0\nbody_radius = 2.0",
        at: Some("2.0\nstart"),
        says: &["`vehicles[1].body_radius`", "half the type's separation"],
    },
    Case {
        name: "a formation naming a type the show has not",
        from: "vehicles = [\"show\", \"big\"]",
        to: "vehicles = [\"show\", \"blimp\"]",
        at: Some("\"blimp\""),
        says: &[
            "`formations[0].vehicles[1]`",
            "no vehicle type `blimp`",
            "`show`, `big`",
        ],
    },
    Case {
        name: "fewer entries than parts",
        from: "vehicles = [\"show\", \"big\"]",
        to: "vehicles = [\"show\"]",
        at: Some("[\"show\"]"),
        says: &[
            "`formations[0].vehicles`",
            "a `union` of 2 parts, the list has 1",
        ],
    },
    Case {
        name: "a part with the wrong number of points for its type",
        from: "count = 4\ntranslate = [0.0, 0.0, 10.0]\n\n[[formations.pattern.parts]]\nkind = \"line\"\nlength = 6.0\ncount = 2",
        to: "count = 3\ntranslate = [0.0, 0.0, 10.0]\n\n[[formations.pattern.parts]]\nkind = \"line\"\nlength = 6.0\ncount = 3",
        at: Some("[\"show\", \"big\"]"),
        says: &[
            "`formations[0].vehicles`",
            "3 slots for `show`, which has 4 drones",
        ],
    },
    Case {
        name: "choices that share a type",
        from: "vehicles = [\"show\", \"big\"]",
        to: "vehicles = [\"show\", [\"show\", \"big\"]]",
        at: Some("[\"show\", [\"show\""),
        says: &["`show|big`", "share a type"],
    },
    Case {
        name: "points closer than the large type keeps",
        from: "length = 6.0",
        to: "length = 2.0",
        at: Some("pattern]\nkind = \"union\""),
        says: &[
            "`formations[0].pattern`",
            "points 4 and 5 are 2.000 m apart",
            "(3 m side by side",
        ],
    },
    Case {
        name: "spares in a mixed fleet",
        from: "name = \"pair\"",
        to: "name = \"pair\"\ndrones = 5",
        at: Some("5\ntransition"),
        says: &[
            "`formations[0].drones`",
            "every formation with all its drones",
        ],
    },
    Case {
        name: "a type's pads closer than it keeps",
        from: "spacing = 4.0, origin",
        to: "spacing = 2.0, origin",
        at: Some("{ kind = \"grid\", spacing = 2.0"),
        says: &[
            "`vehicles[1].start`",
            "drones 4 (big) and 5 (big) start 2.00 m apart",
        ],
    },
    Case {
        name: "ground robots that start in the air",
        from: "separation = 3.0\nstart = { kind = \"grid\", spacing = 4.0, origin = [0.0, -20.0, 0.0] }",
        to: "separation = 3.0\nkind = \"ground\"\nstart = { kind = \"grid\", spacing = 4.0, origin = [0.0, -20.0, 1.0] }",
        at: Some("{ kind = \"grid\", spacing = 4.0"),
        says: &["`vehicles[1].start`", "must start on the ground (z = 0 m)"],
    },
    Case {
        name: "ground robots a formation does not place",
        from: "separation = 3.0\nstart = { kind = \"grid\", spacing = 4.0, origin = [0.0, -20.0, 0.0] }\n\n[[formations]]\nname = \"pair\"\ntransition = 4.0\nhold = 1.0\nvehicles = [\"show\", \"big\"]\n",
        to: "separation = 3.0\nkind = \"ground\"\nstart = { kind = \"grid\", spacing = 4.0, origin = [0.0, -20.0, 0.0] }\n\n[[formations]]\nname = \"pair\"\ntransition = 4.0\nhold = 1.0\n",
        at: Some("[[formations]]"),
        says: &[
            "`formations[0].vehicles`",
            "the fleet has ground robots (`big`)",
        ],
    },
];

#[test]
fn every_malformed_mixed_fleet_fails_with_its_message_at_its_place() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("mixed.toml");
    std::fs::write(&p, MIXED).unwrap();
    let l = load(&p).unwrap();
    assert_eq!(l.show.vehicles.as_ref().unwrap().counts(), vec![4, 2]);
    let mut failures = Vec::new();
    for c in MIXED_CASES {
        assert!(
            MIXED.contains(c.from),
            "{}: base lacks {:?}",
            c.name,
            c.from
        );
        let text = MIXED.replacen(c.from, c.to, 1);
        std::fs::write(&p, &text).unwrap();
        let diags = match load(&p) {
            Err(ShowError::Invalid(d)) => d,
            other => {
                failures.push(format!(
                    "{}: expected an invalid show, got {other:?}",
                    c.name
                ));
                continue;
            }
        };
        let d = &diags[0];
        let shown = d.to_string();
        for s in c.says {
            if !shown.contains(s) {
                failures.push(format!("{}: message lacks {s:?}:\n{shown}", c.name));
            }
        }
        let want = c.at.map(|a| {
            line_col(
                &text,
                text.find(a)
                    .unwrap_or_else(|| panic!("{}: marker {a:?}", c.name)),
            )
        });
        if d.position != want {
            failures.push(format!(
                "{}: position {:?}, want {want:?}:\n{shown}",
                c.name, d.position
            ));
        }
    }
    // A formation naming types in a show of one type.
    let plain = BASE.replacen("hold = 1.0", "hold = 1.0\nvehicles = [\"show\"]", 1);
    std::fs::write(&p, &plain).unwrap();
    match load(&p) {
        Err(ShowError::Invalid(d)) => assert!(
            d[0].to_string().contains("the show has no `[[vehicles]]`"),
            "{}",
            d[0]
        ),
        other => failures.push(format!("vehicles without types: {other:?}")),
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n\n{}",
        failures.len(),
        MIXED_CASES.len(),
        failures.join("\n\n")
    );
}
