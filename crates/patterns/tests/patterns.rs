//! Every pattern, for many drone counts: exact count, finite points, honest spacing, and the
//! shape's own geometric properties.

use aeroswarm_patterns::{
    Align, CubeVariant, NoAssets, PatternNode, Shape, Split, Transform, formation,
};
use aeroswarm_types::{Aabb, Vec3, spatial::closest_pair_brute};
use proptest::prelude::*;
use std::f64::consts::PI;

const COUNTS: &[usize] = &[1, 2, 7, 50, 333, 1000, 5000];

fn text(s: &str, h: f64) -> Shape {
    Shape::Text {
        text: s.into(),
        height: Some(h),
        spacing: None,
        line_spacing: None,
        align: None,
        font: None,
    }
}

/// Every shape that needs no file, with parameters sized so spacing stays sensible.
fn shapes() -> Vec<Shape> {
    vec![
        Shape::Line {
            length: Some(100.0),
            spacing: None,
        },
        Shape::Line {
            length: None,
            spacing: Some(1.5),
        },
        Shape::Wedge {
            spacing: Some(2.0),
            half_angle: None,
            half_angle_deg: Some(30.0),
        },
        Shape::Triangle { spacing: Some(2.0) },
        Shape::Circle { radius: Some(30.0) },
        Shape::Polygon {
            sides: Some(5),
            radius: Some(30.0),
        },
        Shape::Star {
            points: Some(5),
            radius: Some(40.0),
            inner_ratio: None,
        },
        Shape::Grid {
            spacing: Some(1.5),
            width: None,
            columns: None,
        },
        Shape::Grid {
            spacing: None,
            width: Some(50.0),
            columns: Some(7),
        },
        Shape::Rectangle {
            width: Some(40.0),
            height: Some(20.0),
            fill: None,
        },
        Shape::Rectangle {
            width: Some(40.0),
            height: Some(20.0),
            fill: Some(true),
        },
        Shape::Heart { size: Some(30.0) },
        Shape::Sphere { radius: Some(30.0) },
        Shape::Helix {
            radius: Some(10.0),
            height: Some(40.0),
            turns: Some(4.0),
        },
        Shape::Cube {
            size: Some(30.0),
            variant: None,
        },
        Shape::Cube {
            size: Some(30.0),
            variant: Some(CubeVariant::Edges),
        },
        Shape::Box {
            size: Some([40.0, 20.0, 10.0]),
            variant: Some(CubeVariant::Surface),
        },
        text("AERO\nSWARM", 20.0),
        Shape::Union {
            parts: vec![
                PatternNode {
                    shape: text("HI", 8.0),
                    transform: Transform {
                        translate: Some([0.0, 20.0, 0.0]),
                        ..Default::default()
                    },
                    count: None,
                },
                PatternNode::new(Shape::Heart { size: Some(10.0) }),
                PatternNode::new(Shape::Circle { radius: Some(35.0) }),
            ],
            split: Some(Split::Even),
        },
    ]
}

#[test]
fn every_pattern_gives_exactly_n_finite_points_with_honest_spacing() {
    for shape in shapes() {
        let node = PatternNode::new(shape.clone());
        for &n in COUNTS {
            let f = formation(&node, n, &NoAssets)
                .unwrap_or_else(|e| panic!("{} n={n}: {e}", shape.kind()));
            assert_eq!(f.points.len(), n, "{} n={n}", shape.kind());
            assert!(
                f.points.iter().all(aeroswarm_types::is_finite),
                "{} n={n}",
                shape.kind()
            );
            if n <= 1000 {
                let brute = closest_pair_brute(&f.points).map_or(f64::INFINITY, |c| c.distance_m);
                assert_eq!(f.min_spacing_m, brute, "{} n={n}", shape.kind());
            }
            if n >= 2 {
                assert!(
                    f.min_spacing_m > 0.0,
                    "{} n={n}: coincident points",
                    shape.kind()
                );
            }
        }
    }
}

/// Curves sampled by arc length must come close to the ideal spacing `L / n`; a sampler that
/// bunched points (the seed's heart) fails this.
#[test]
fn curves_are_evenly_spaced() {
    let cases: Vec<(Shape, f64)> = vec![
        (Shape::Circle { radius: Some(30.0) }, 2.0 * PI * 30.0),
        (Shape::Heart { size: Some(30.0) }, 0.0),
        (
            Shape::Polygon {
                sides: Some(6),
                radius: Some(30.0),
            },
            180.0,
        ),
    ];
    for (shape, mut len) in cases {
        if len == 0.0 {
            len = aeroswarm_patterns::measure(&PatternNode::new(shape.clone()), &NoAssets)
                .unwrap()
                .length_m;
        }
        for &n in &[20usize, 100, 500] {
            let f = formation(&PatternNode::new(shape.clone()), n, &NoAssets).unwrap();
            let ideal = len / n as f64;
            // Chords are shorter than arcs; corners and the heart's notch cost a little more.
            assert!(
                f.min_spacing_m > 0.55 * ideal,
                "{} n={n}: {} vs ideal {ideal}",
                shape.kind(),
                f.min_spacing_m
            );
        }
    }
    // The seed's heart with equal parameter steps: bunched at the notch, far below the ideal.
    let n = 100;
    let seed: Vec<Vec3> = (0..n)
        .map(|i| {
            let t = 2.0 * PI * i as f64 / (n - 1) as f64;
            Vec3::new(
                30.0 * t.sin().powi(3),
                30.0 * (13.0 * t.cos()
                    - 5.0 * (2.0 * t).cos()
                    - 2.0 * (3.0 * t).cos()
                    - (4.0 * t).cos())
                    / 16.0,
                0.0,
            )
        })
        .collect();
    let ours = formation(
        &PatternNode::new(Shape::Heart { size: Some(30.0) }),
        n,
        &NoAssets,
    )
    .unwrap();
    let seed_spacing = aeroswarm_types::spatial::min_spacing(&seed);
    assert!(
        ours.min_spacing_m > 3.0 * seed_spacing,
        "ours {} seed {seed_spacing}",
        ours.min_spacing_m
    );
}

#[test]
fn circle_points_lie_on_the_radius_and_sphere_points_on_the_surface() {
    for &n in COUNTS {
        let c = formation(
            &PatternNode::new(Shape::Circle { radius: Some(12.0) }),
            n,
            &NoAssets,
        )
        .unwrap();
        assert!(
            c.points
                .iter()
                .all(|p| (p.norm() - 12.0).abs() < 1e-9 && p.z == 0.0)
        );
        let s = formation(
            &PatternNode::new(Shape::Sphere { radius: Some(7.0) }),
            n,
            &NoAssets,
        )
        .unwrap();
        assert!(s.points.iter().all(|p| (p.norm() - 7.0).abs() < 1e-9));
    }
    // The Fibonacci lattice's spacing is close to the hexagonal ideal sqrt(2·A/(√3·n)).
    let n = 1000;
    let s = formation(
        &PatternNode::new(Shape::Sphere { radius: Some(30.0) }),
        n,
        &NoAssets,
    )
    .unwrap();
    let ideal = (2.0 * 4.0 * PI * 900.0 / (3f64.sqrt() * n as f64)).sqrt();
    assert!(
        s.min_spacing_m > 0.6 * ideal,
        "{} vs {ideal}",
        s.min_spacing_m
    );
}

#[test]
fn heart_is_mirror_symmetric_for_every_count() {
    for &n in COUNTS {
        let h = formation(
            &PatternNode::new(Shape::Heart { size: Some(10.0) }),
            n,
            &NoAssets,
        )
        .unwrap();
        for p in &h.points {
            let m = Vec3::new(-p.x, p.y, p.z);
            let best = h
                .points
                .iter()
                .map(|q| (q - m).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(best < 1e-6, "n={n}: mirror of {p:?} missing ({best})");
        }
    }
}

#[test]
fn grid_never_drops_drones_and_keeps_its_spacing() {
    for n in [2usize, 3, 5, 10, 17, 20, 99, 101] {
        let g = formation(
            &PatternNode::new(Shape::Grid {
                spacing: Some(3.0),
                width: None,
                columns: None,
            }),
            n,
            &NoAssets,
        )
        .unwrap();
        assert_eq!(g.points.len(), n);
        assert!(
            (g.min_spacing_m - 3.0).abs() < 1e-9,
            "n={n} {}",
            g.min_spacing_m
        );
        // Centred on the origin in x.
        let b = Aabb::from_points(&g.points).unwrap();
        assert!((b.centre().x).abs() < 1e-9);
    }
}

#[test]
fn text_stays_inside_its_box_and_is_spread() {
    let st = text("SWARM", 10.0);
    let f = formation(&PatternNode::new(st), 200, &NoAssets).unwrap();
    let b = Aabb::from_points(&f.points).unwrap();
    // Capitals: exactly the capital height tall, centred.
    assert!(
        b.size().y <= 10.0 + 1e-9 && b.size().y > 9.0,
        "{:?}",
        b.size()
    );
    assert!(b.centre().norm() < 1.0);
    // Five letters at 0.3 gap are much wider than tall.
    assert!(b.size().x > 3.0 * 10.0);
    assert!(f.min_spacing_m > 0.3, "{}", f.min_spacing_m);
    // Alignment moves the short line.
    let lines = |align| {
        let s = Shape::Text {
            text: "WWWW\nI".into(),
            height: Some(5.0),
            spacing: None,
            line_spacing: None,
            align: Some(align),
            font: None,
        };
        let f = formation(&PatternNode::new(s), 120, &NoAssets).unwrap();
        let low: Vec<Vec3> = f.points.into_iter().filter(|p| p.y < -2.0).collect();
        Aabb::from_points(&low).unwrap().centre().x
    };
    assert!(lines(Align::Left) < lines(Align::Center));
    assert!(lines(Align::Center) < lines(Align::Right));
}

#[test]
fn union_shares_drones_for_even_spacing_and_honours_counts() {
    let u = Shape::Union {
        parts: vec![
            PatternNode::new(Shape::Circle { radius: Some(10.0) }),
            PatternNode::new(Shape::Circle { radius: Some(30.0) }),
        ],
        split: None,
    };
    let f = formation(&PatternNode::new(u), 80, &NoAssets).unwrap();
    let inner = f.points.iter().filter(|p| p.norm() < 20.0).count();
    assert_eq!(inner, 20, "length 1:3 shares 80 drones 20:60");

    let counted = Shape::Union {
        parts: vec![
            PatternNode {
                count: Some(5),
                ..PatternNode::new(Shape::Circle { radius: Some(10.0) })
            },
            PatternNode {
                count: Some(7),
                ..PatternNode::new(Shape::Circle { radius: Some(30.0) })
            },
        ],
        split: Some(Split::Count),
    };
    let f = formation(&PatternNode::new(counted.clone()), 12, &NoAssets).unwrap();
    assert_eq!(f.points.iter().filter(|p| p.norm() < 20.0).count(), 5);
    let e = formation(&PatternNode::new(counted), 13, &NoAssets).unwrap_err();
    assert!(e.message.contains("add up to 12"), "{e}");

    let stack = Shape::Stack {
        layers: vec![
            PatternNode::new(Shape::Circle { radius: Some(10.0) }),
            PatternNode::new(Shape::Circle { radius: Some(10.0) }),
            PatternNode::new(Shape::Circle { radius: Some(10.0) }),
        ],
        gap: Some(4.0),
        split: None,
    };
    let f = formation(&PatternNode::new(stack), 30, &NoAssets).unwrap();
    for z in [-4.0, 0.0, 4.0] {
        assert_eq!(
            f.points.iter().filter(|p| (p.z - z).abs() < 1e-9).count(),
            10
        );
    }
}

#[test]
fn bad_parameters_name_their_field() {
    let cases: Vec<(Shape, &str)> = vec![
        (Shape::Circle { radius: Some(-1.0) }, "radius"),
        (
            Shape::Circle {
                radius: Some(f64::NAN),
            },
            "radius",
        ),
        (Shape::Sphere { radius: Some(0.0) }, "radius"),
        (
            Shape::Polygon {
                sides: Some(2),
                radius: None,
            },
            "sides",
        ),
        (
            Shape::Star {
                points: None,
                radius: None,
                inner_ratio: Some(1.5),
            },
            "inner_ratio",
        ),
        (
            Shape::Grid {
                spacing: Some(1.0),
                width: Some(3.0),
                columns: None,
            },
            "width",
        ),
        (
            Shape::Box {
                size: Some([1.0, f64::INFINITY, 1.0]),
                variant: None,
            },
            "size[1]",
        ),
        (
            Shape::Helix {
                radius: None,
                height: None,
                turns: Some(0.0),
            },
            "turns",
        ),
        (
            Shape::Logo {
                image: "x.png".into(),
                width: None,
                threshold: None,
                color: None,
                tolerance: None,
            },
            "image",
        ),
    ];
    for (s, field) in cases {
        let e = formation(&PatternNode::new(s.clone()), 10, &NoAssets).unwrap_err();
        assert_eq!(e.field, field, "{}: {e}", s.kind());
    }
    let nested = Shape::Union {
        parts: vec![
            PatternNode::new(Shape::Circle { radius: Some(3.0) }),
            PatternNode::new(Shape::Heart { size: Some(-2.0) }),
        ],
        split: None,
    };
    let e = formation(&PatternNode::new(nested), 10, &NoAssets).unwrap_err();
    assert_eq!(e.field, "parts[1].size");
}

#[test]
fn nodes_parse_flat_tables_and_reject_unknown_keys() {
    let v: serde_json::Value = serde_json::json!({"kind": "circle", "radius": 4.0, "translate": [0, 0, 10], "yaw_deg": 90});
    let node = PatternNode::from_json(v).unwrap();
    assert_eq!(node.shape, Shape::Circle { radius: Some(4.0) });
    assert_eq!(node.transform.translate, Some([0.0, 0.0, 10.0]));
    let back = PatternNode::from_json(node.to_json()).unwrap();
    assert_eq!(back, node);
    let e =
        PatternNode::from_json(serde_json::json!({"kind": "circle", "radus": 4.0})).unwrap_err();
    assert!(
        e.contains("unknown field `radus`") && e.contains("`radius`"),
        "{e}"
    );
    let e = PatternNode::from_json(serde_json::json!({"kind": "hart"})).unwrap_err();
    assert!(
        e.contains("unknown variant `hart`") && e.contains("`heart`"),
        "{e}"
    );
    let e = PatternNode::from_json(serde_json::json!({"radius": 4})).unwrap_err();
    assert!(
        e.contains("missing field `kind`") && e.contains("circle"),
        "{e}"
    );
}

#[test]
fn catalog_lists_every_kind_and_each_kind_parses_with_defaults() {
    for k in aeroswarm_patterns::catalog::KINDS {
        let mut v = serde_json::json!({ "kind": k.name });
        for p in k.params.iter().filter(|p| p.default == "required") {
            v[p.name] = match p.ty {
                "string" | "path" => serde_json::json!("A"),
                _ => serde_json::json!([]),
            };
        }
        PatternNode::from_json(v).unwrap_or_else(|e| panic!("{}: {e}", k.name));
        // Every documented parameter is a real key: an unknown one is rejected by name.
        for p in k.params {
            let mut v = serde_json::json!({ "kind": k.name, p.name: serde_json::Value::Null });
            for r in k.params.iter().filter(|p| p.default == "required") {
                if r.name != p.name {
                    v[r.name] = serde_json::json!("A");
                }
            }
            if let Err(e) = PatternNode::from_json(v) {
                assert!(!e.contains("unknown field"), "{}.{}: {e}", k.name, p.name);
            }
        }
    }
    assert_eq!(aeroswarm_patterns::catalog::KINDS.len(), 19);
}

fn any_simple_shape() -> impl Strategy<Value = Shape> {
    prop_oneof![
        (1.0..50.0f64).prop_map(|r| Shape::Circle { radius: Some(r) }),
        (1.0..50.0f64).prop_map(|r| Shape::Sphere { radius: Some(r) }),
        (1.0..50.0f64).prop_map(|s| Shape::Heart { size: Some(s) }),
        (3u32..9, 1.0..50.0f64).prop_map(|(s, r)| Shape::Polygon {
            sides: Some(s),
            radius: Some(r)
        }),
        (2u32..8, 1.0..50.0f64, 0.2..0.8f64).prop_map(|(p, r, q)| Shape::Star {
            points: Some(p),
            radius: Some(r),
            inner_ratio: Some(q)
        }),
        (0.5..5.0f64).prop_map(|s| Shape::Grid {
            spacing: Some(s),
            width: None,
            columns: None
        }),
        (1.0..30.0f64, 1.0..30.0f64, 0.5..6.0f64).prop_map(|(r, h, t)| Shape::Helix {
            radius: Some(r),
            height: Some(h),
            turns: Some(t)
        }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn any_count_scale_and_transform_keeps_count_and_scales_spacing(
        shape in any_simple_shape(),
        n in 1usize..400,
        scale in 0.2..5.0f64,
        yaw in -PI..PI, pitch in -PI..PI, roll in -PI..PI,
        t in prop::array::uniform3(-100.0..100.0f64),
    ) {
        let plain = formation(&PatternNode::new(shape.clone()), n, &NoAssets).unwrap();
        let moved = PatternNode {
            shape,
            transform: Transform { translate: Some(t), yaw: Some(yaw), pitch: Some(pitch), roll: Some(roll), scale: Some(scale), ..Default::default() },
            count: None,
        };
        let f = formation(&moved, n, &NoAssets).unwrap();
        prop_assert_eq!(f.points.len(), n);
        prop_assert!(f.points.iter().all(aeroswarm_types::is_finite));
        if n >= 2 {
            // A rigid motion keeps distances; a uniform scale scales them.
            prop_assert!((f.min_spacing_m - plain.min_spacing_m * scale).abs() < 1e-6 * (1.0 + f.min_spacing_m));
        }
        // The centroid moves with the translation.
        let c0 = plain.points.iter().fold(Vec3::zeros(), |a, p| a + p) / n as f64;
        let c1 = f.points.iter().fold(Vec3::zeros(), |a, p| a + p) / n as f64;
        prop_assert!(((c1 - Vec3::from(t)).norm() - (c0 * scale).norm()).abs() < 1e-6 * (1.0 + c1.norm()));
    }
}

/// In-memory assets, so file-backed patterns are tested without files.
struct MemAssets;

impl aeroswarm_patterns::Assets for MemAssets {
    fn bitmap(&self, _: &str) -> Result<std::sync::Arc<aeroswarm_patterns::Bitmap>, String> {
        // A dark ring on white, with a light pink (not dark) square in a corner.
        let (w, h) = (64u32, 48u32);
        let mut rgba = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let r = ((x as f64 - 32.0).powi(2) + (y as f64 - 24.0).powi(2)).sqrt();
                rgba.push(if (12.0..20.0).contains(&r) {
                    [10, 10, 10, 255]
                } else if x < 8 && y < 8 {
                    [255, 200, 200, 255]
                } else {
                    [255, 255, 255, 255]
                });
            }
        }
        Ok(std::sync::Arc::new(aeroswarm_patterns::Bitmap {
            width: w,
            height: h,
            rgba,
        }))
    }
    fn drawing(&self, _: &str) -> Result<std::sync::Arc<aeroswarm_patterns::Drawing>, String> {
        Ok(std::sync::Arc::new(aeroswarm_patterns::Drawing {
            paths: vec![
                (
                    vec![[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0]],
                    true,
                ),
                (vec![[20.0, 50.0], [80.0, 50.0]], false),
            ],
        }))
    }
    fn points(&self, _: &str) -> Result<std::sync::Arc<Vec<Vec3>>, String> {
        Ok(std::sync::Arc::new(
            (0..100)
                .map(|i| Vec3::new((i % 10) as f64, (i / 10) as f64, 0.0))
                .collect(),
        ))
    }
}

#[test]
fn file_backed_patterns_for_many_counts() {
    let logo = Shape::Logo {
        image: "m.png".into(),
        width: Some(64.0),
        threshold: None,
        color: None,
        tolerance: None,
    };
    let red = Shape::Logo {
        image: "m.png".into(),
        width: Some(64.0),
        threshold: None,
        color: Some("#ffc8c8".into()),
        tolerance: Some(30.0),
    };
    let svg = Shape::Svg {
        file: "d.svg".into(),
        width: Some(50.0),
        fill: None,
    };
    let svg_fill = Shape::Svg {
        file: "d.svg".into(),
        width: Some(50.0),
        fill: Some(true),
    };
    for &n in COUNTS {
        for s in [&logo, &svg, &svg_fill] {
            let f = formation(&PatternNode::new(s.clone()), n, &MemAssets)
                .unwrap_or_else(|e| panic!("{} n={n}: {e}", s.kind()));
            assert_eq!(f.points.len(), n);
            if n >= 2 {
                assert!(f.min_spacing_m > 0.0);
            }
        }
        // The dark ring: every point between radius 12 and 20 pixels (1 px = 1 m here).
        let f = formation(&PatternNode::new(logo.clone()), n, &MemAssets).unwrap();
        assert!(
            f.points
                .iter()
                .all(|p| (10.5..=21.5).contains(&p.xy().norm())),
            "n={n}"
        );
        // The drawing is scaled to 50 m and centred; the outline stays on its lines.
        let f = formation(&PatternNode::new(svg.clone()), n, &MemAssets).unwrap();
        assert!(
            f.points
                .iter()
                .all(|p| p.x.abs() <= 25.0 + 1e-9 && p.y.abs() <= 25.0 + 1e-9)
        );
        let on_lines = |p: &Vec3| {
            (p.x.abs() - 25.0).abs() < 1e-6 || (p.y.abs() - 25.0).abs() < 1e-6 || p.y.abs() < 1e-6
        };
        assert!(f.points.iter().all(on_lines), "n={n}");
    }
    // Chosen colour: only the pink corner (top-left, so x < 0 and y > 0).
    let f = formation(&PatternNode::new(red), 20, &MemAssets).unwrap();
    assert!(
        f.points.iter().all(|p| p.x < -20.0 && p.y > 14.0),
        "{:?}",
        f.points
    );
    // A point file with more points than drones is thinned; with fewer it is an error.
    let pts = Shape::Points {
        file: "p.csv".into(),
    };
    let f = formation(&PatternNode::new(pts.clone()), 25, &MemAssets).unwrap();
    assert_eq!(f.points.len(), 25);
    assert!(f.min_spacing_m >= 2.0 - 1e-9, "{}", f.min_spacing_m);
    assert_eq!(
        formation(&PatternNode::new(pts.clone()), 100, &MemAssets)
            .unwrap()
            .points
            .len(),
        100
    );
    let e = formation(&PatternNode::new(pts), 101, &MemAssets).unwrap_err();
    assert_eq!(e.field, "file");
    assert!(e.message.contains("fewer than the 101 drones"));
}
