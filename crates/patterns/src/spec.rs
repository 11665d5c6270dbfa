//! Pattern specifications: what a show file or the command line says a formation looks like.
//!
//! A [`PatternNode`] is one shape ([`Shape`]) plus an optional [`Transform`] and, inside a
//! union, an optional drone `count`. Nodes nest through [`Shape::Union`] and [`Shape::Stack`],
//! which is how formations are combined ("text above a heart inside a circle").
//!
//! Planar shapes lie in the xy plane centred on the origin (x east, y north); a transform or the
//! formation's placement turns them upright. All lengths are metres and all angles radians
//! (each angle also has a `_deg` twin for hand-written files).

use serde::{Deserialize, Serialize};

/// Which variant of a cube or box to build.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CubeVariant {
    /// Points spread over the six faces.
    #[default]
    Surface,
    /// Points spread along the twelve edges.
    Edges,
}

/// Horizontal alignment of text lines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Align {
    /// Lines start at the left edge of the block.
    Left,
    /// Lines are centred.
    #[default]
    Center,
    /// Lines end at the right edge of the block.
    Right,
}

/// How a union shares its drones among its parts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    /// Parts without a `count` share the remaining drones so that all get the same spacing:
    /// curves by length, surfaces by area.
    #[default]
    Even,
    /// Every part gives its own `count`, and the counts must add up.
    Count,
}

/// A mirror plane through the origin, named by the axis it flips.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MirrorAxis {
    /// Flip x (mirror in the yz plane).
    X,
    /// Flip y (mirror in the xz plane).
    Y,
    /// Flip z (mirror in the xy plane).
    Z,
}

/// One shape and its parameters. `kind` in a file selects the variant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Shape {
    /// Points on a segment along x, centred on the origin.
    Line {
        /// Length of the segment (m); default 10. Ignored when `spacing` is set.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        length: Option<f64>,
        /// Distance between neighbours (m); the length becomes `(n - 1) · spacing`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        spacing: Option<f64>,
    },
    /// The seed's leader-follower V: the leader at the origin, followers alternating on two arms
    /// trailing behind it (towards −x).
    Wedge {
        /// Distance between neighbours on an arm (m); default 2.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        spacing: Option<f64>,
        /// Angle between each arm and the −x axis (rad); default π/4.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        half_angle: Option<f64>,
        /// `half_angle` in degrees.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        half_angle_deg: Option<f64>,
    },
    /// The seed's filled leader-follower triangle: row `r` holds `r + 1` drones, `spacing`
    /// behind the row before it, the leader at the origin.
    Triangle {
        /// Distance between neighbours in a row and between rows (m); default 2.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        spacing: Option<f64>,
    },
    /// Points evenly around a circle in the xy plane.
    Circle {
        /// Radius (m); default 10.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        radius: Option<f64>,
    },
    /// The outline of a regular polygon with a vertex at the top (+y).
    Polygon {
        /// Number of sides (≥ 3); default 6.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        sides: Option<u32>,
        /// Distance from centre to a vertex (m); default 10.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        radius: Option<f64>,
    },
    /// The outline of a star, points spread evenly along it with one on every tip and notch when
    /// there are enough drones.
    Star {
        /// Number of tips (≥ 2); default 5.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        points: Option<u32>,
        /// Distance from centre to a tip (m); default 10.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        radius: Option<f64>,
        /// Notch radius as a fraction of `radius` (0 < ratio < 1); default 0.4 as in the seed.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        inner_ratio: Option<f64>,
    },
    /// A square lattice holding exactly n points (the last row is centred when n is not a
    /// rectangle number).
    Grid {
        /// Distance between neighbours (m). Default: `width / (columns - 1)`, else 2.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        spacing: Option<f64>,
        /// Extent along x of a full row (m), when `spacing` is not given.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        width: Option<f64>,
        /// Drones per row; default `ceil(sqrt(n))`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        columns: Option<u32>,
    },
    /// A rectangle's outline (or its area with `fill = true`).
    Rectangle {
        /// Extent along x (m); default 20.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        width: Option<f64>,
        /// Extent along y (m); default 10.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        height: Option<f64>,
        /// Spread points over the area instead of the outline; default false.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        fill: Option<bool>,
    },
    /// The classic heart curve `x = s·sin³t, y = s·(13cos t − 5cos 2t − 2cos 3t − cos 4t)/16`,
    /// sampled by arc length from the top notch, so it is symmetric for every n.
    Heart {
        /// Half-width of the heart (m); default 10.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        size: Option<f64>,
    },
    /// Points on a sphere by the Fibonacci lattice (equal area per point).
    Sphere {
        /// Radius (m); default 10.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        radius: Option<f64>,
    },
    /// Points along a helix about the z axis, centred on the origin.
    Helix {
        /// Radius (m); default 5.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        radius: Option<f64>,
        /// Height from bottom to top (m); default 10.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        height: Option<f64>,
        /// Number of turns; default 3.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        turns: Option<f64>,
    },
    /// A cube centred on the origin.
    Cube {
        /// Edge length (m); default 10.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        size: Option<f64>,
        /// `surface` (default) or `edges`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        variant: Option<CubeVariant>,
    },
    /// A box centred on the origin.
    Box {
        /// Edge lengths along x, y, z (m); default [20, 10, 10].
        #[serde(default, skip_serializing_if = "Option::is_none")]
        size: Option<[f64; 3]>,
        /// `surface` (default) or `edges`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        variant: Option<CubeVariant>,
    },
    /// Text in the built-in single-stroke Hershey font, points spread evenly along the strokes.
    Text {
        /// The text; `\n` starts a new line.
        text: String,
        /// Capital height (m); default 5.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        height: Option<f64>,
        /// Gap between letters as a fraction of `height`; default 0.3.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        spacing: Option<f64>,
        /// Distance between baselines as a multiple of `height`; default 1.6.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        line_spacing: Option<f64>,
        /// `left`, `center` (default) or `right`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        align: Option<Align>,
        /// Hershey font name; default `romans` (Roman simplex). See the catalog for the list.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        font: Option<String>,
    },
    /// A raster logo: points spread over its dark pixels (or pixels of one colour).
    Logo {
        /// Path of a PNG file, relative to the show file.
        image: String,
        /// Width of the logo in the world (m); default 20.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        width: Option<f64>,
        /// Keep pixels whose luminance is below this (0–1); default 0.5.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        threshold: Option<f64>,
        /// Keep pixels of this colour (`#rrggbb`) instead of dark ones.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        color: Option<String>,
        /// Largest RGB distance (0–441) from `color` that still counts; default 60.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        tolerance: Option<f64>,
    },
    /// A vector logo: points spread along the paths of an SVG file (or over their inside).
    Svg {
        /// Path of an SVG file, relative to the show file.
        file: String,
        /// Width of the drawing in the world (m); default 20.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        width: Option<f64>,
        /// Spread points over the filled area (even-odd rule); default false.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        fill: Option<bool>,
    },
    /// Points read from a CSV (`x,y,z` header) or JSON (`[[x,y,z], ...]`) file. More points than
    /// drones are thinned by farthest-point sampling; fewer is an error.
    Points {
        /// Path of the file, relative to the show file.
        file: String,
    },
    /// Several patterns flown at once, sharing the formation's drones.
    Union {
        /// The sub-patterns; each may carry `count` and a transform.
        parts: Vec<PatternNode>,
        /// `even` (default) or `count`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        split: Option<Split>,
    },
    /// Patterns stacked in layers along z, `gap` apart, centred on the origin.
    Stack {
        /// The layers, bottom first; each may carry `count` and a transform.
        layers: Vec<PatternNode>,
        /// Vertical distance between layers (m); default 5.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        gap: Option<f64>,
        /// `even` (default) or `count`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        split: Option<Split>,
    },
}

/// Scale, mirror, rotate, then translate, in that order. Rotation is yaw about z after pitch
/// about y after roll about x (`R = Rz(yaw)·Ry(pitch)·Rx(roll)`, as ROS's RPY).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Transform {
    /// Offset added last (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub translate: Option<[f64; 3]>,
    /// Rotation about z (rad).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw: Option<f64>,
    /// Rotation about y (rad).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pitch: Option<f64>,
    /// Rotation about x (rad).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roll: Option<f64>,
    /// `yaw` in degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw_deg: Option<f64>,
    /// `pitch` in degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pitch_deg: Option<f64>,
    /// `roll` in degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roll_deg: Option<f64>,
    /// Uniform scale factor (> 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<f64>,
    /// Mirror plane, by the axis it flips.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mirror: Option<MirrorAxis>,
}

/// The keys a pattern node takes besides its shape's own.
pub const NODE_KEYS: &[&str] = &[
    "count",
    "translate",
    "yaw",
    "pitch",
    "roll",
    "yaw_deg",
    "pitch_deg",
    "roll_deg",
    "scale",
    "mirror",
];

/// A shape with its placement inside its parent and, inside a union, its share of drones.
#[derive(Debug, Clone, PartialEq)]
pub struct PatternNode {
    /// What to draw.
    pub shape: Shape,
    /// Where to put it relative to the parent.
    pub transform: Transform,
    /// How many drones this part takes inside a union or stack (`None`: shared evenly).
    pub count: Option<usize>,
}

impl PatternNode {
    /// A node with no transform and no count.
    pub fn new(shape: Shape) -> Self {
        PatternNode {
            shape,
            transform: Transform::default(),
            count: None,
        }
    }

    /// The `kind` name of this node's shape.
    pub fn kind(&self) -> &'static str {
        self.shape.kind()
    }
}

impl Shape {
    /// The `kind` name of this shape, as written in files.
    pub fn kind(&self) -> &'static str {
        match self {
            Shape::Line { .. } => "line",
            Shape::Wedge { .. } => "wedge",
            Shape::Triangle { .. } => "triangle",
            Shape::Circle { .. } => "circle",
            Shape::Polygon { .. } => "polygon",
            Shape::Star { .. } => "star",
            Shape::Grid { .. } => "grid",
            Shape::Rectangle { .. } => "rectangle",
            Shape::Heart { .. } => "heart",
            Shape::Sphere { .. } => "sphere",
            Shape::Helix { .. } => "helix",
            Shape::Cube { .. } => "cube",
            Shape::Box { .. } => "box",
            Shape::Text { .. } => "text",
            Shape::Logo { .. } => "logo",
            Shape::Svg { .. } => "svg",
            Shape::Points { .. } => "points",
            Shape::Union { .. } => "union",
            Shape::Stack { .. } => "stack",
        }
    }
}

// A node is one flat table in files: the shape's keys, `kind`, and the node keys side by side.
// serde's `flatten` would silently accept misspelt keys, so the node keys are taken out first
// and the rest must match the shape exactly (`deny_unknown_fields`). The table is buffered as a
// `toml::Value`, which (unlike JSON values) keeps NaN and infinities, so they reach the checks
// and are rejected by name instead of silently becoming "missing".
impl<'de> Deserialize<'de> for PatternNode {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let value = toml::Value::deserialize(d)?;
        PatternNode::from_value(value).map_err(D::Error::custom)
    }
}

impl PatternNode {
    /// Reads a node from a JSON value (the command line's `--set` pairs, JSON files).
    pub fn from_json(value: serde_json::Value) -> Result<Self, String> {
        if value.is_null() {
            return Err("a pattern must be a table with a `kind`, got nothing".into());
        }
        let v = toml::Value::try_from(&value)
            .map_err(|e| format!("{e} (null values are not allowed)"))?;
        PatternNode::from_value(v)
    }

    /// Reads a node from a TOML value.
    pub fn from_value(value: toml::Value) -> Result<Self, String> {
        let toml::Value::Table(mut map) = value else {
            return Err(format!(
                "a pattern must be a table with a `kind`, got {}",
                value.type_str()
            ));
        };
        if !map.contains_key("kind") {
            return Err(format!(
                "missing field `kind`: a pattern needs one of {}",
                crate::catalog::kind_names().join(", ")
            ));
        }
        let mut node_map = toml::Table::new();
        for k in NODE_KEYS {
            if let Some(v) = map.remove(*k) {
                node_map.insert((*k).to_string(), v);
            }
        }
        let count = match node_map.remove("count") {
            None => None,
            Some(toml::Value::Integer(c)) if c >= 0 => Some(c as usize),
            Some(v) => return Err(format!("`count` must be a whole number ≥ 0, got {v}")),
        };
        let transform: Transform = toml::Value::Table(node_map)
            .try_into()
            .map_err(|e: toml::de::Error| e.message().to_string())?;
        let shape: Shape = toml::Value::Table(map)
            .try_into()
            .map_err(|e: toml::de::Error| {
                let msg = e.message().to_string();
                // serde lists the shape's own keys; remind that node keys exist too.
                if msg.starts_with("unknown field") {
                    format!("{msg} (or a node key: {})", NODE_KEYS.join(", "))
                } else {
                    msg
                }
            })?;
        Ok(PatternNode {
            shape,
            transform,
            count,
        })
    }

    /// The node as one flat JSON table, the form files use (non-finite numbers become null).
    pub fn to_json(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(&self.shape).unwrap_or(serde_json::Value::Null);
        if let (serde_json::Value::Object(m), Ok(serde_json::Value::Object(t))) =
            (&mut v, serde_json::to_value(&self.transform))
        {
            m.extend(t);
            if let Some(c) = self.count {
                m.insert("count".into(), c.into());
            }
        }
        v
    }
}

impl Serialize for PatternNode {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        self.to_json().serialize(s)
    }
}
