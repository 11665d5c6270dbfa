//! The list of pattern kinds and their parameters, for `aeroswarm patterns` and for messages.

/// One parameter of a pattern kind.
#[derive(Debug, Clone, Copy)]
pub struct Param {
    /// Key in the pattern table.
    pub name: &'static str,
    /// Value type as written in files.
    pub ty: &'static str,
    /// Default, or `required`.
    pub default: &'static str,
    /// What it means, with its unit.
    pub doc: &'static str,
}

/// One pattern kind.
#[derive(Debug, Clone, Copy)]
pub struct Kind {
    /// The `kind` value.
    pub name: &'static str,
    /// One line on what it draws.
    pub doc: &'static str,
    /// Its own parameters (node keys such as `count` and `translate` apply to every kind).
    pub params: &'static [Param],
}

macro_rules! p {
    ($n:literal, $t:literal, $d:literal, $doc:literal) => {
        Param {
            name: $n,
            ty: $t,
            default: $d,
            doc: $doc,
        }
    };
}

/// Every pattern kind, in the order `aeroswarm patterns` lists them.
pub const KINDS: &[Kind] = &[
    Kind {
        name: "line",
        doc: "points on a segment along x, centred",
        params: &[
            p!("length", "metres", "10", "length of the segment"),
            p!(
                "spacing",
                "metres",
                "-",
                "distance between neighbours (overrides length)"
            ),
        ],
    },
    Kind {
        name: "wedge",
        doc: "leader-follower V: leader at the origin, two arms trailing towards -x",
        params: &[
            p!(
                "spacing",
                "metres",
                "2",
                "distance between neighbours on an arm"
            ),
            p!(
                "half_angle",
                "radians",
                "0.785",
                "angle between each arm and -x (or half_angle_deg)"
            ),
        ],
    },
    Kind {
        name: "triangle",
        doc: "the seed's filled leader-follower triangle, row r holds r+1 drones",
        params: &[p!(
            "spacing",
            "metres",
            "2",
            "distance between neighbours and between rows"
        )],
    },
    Kind {
        name: "circle",
        doc: "points evenly around a circle",
        params: &[p!("radius", "metres", "10", "radius")],
    },
    Kind {
        name: "polygon",
        doc: "outline of a regular polygon, a point on every vertex",
        params: &[
            p!("sides", "integer", "6", "number of sides (>= 3)"),
            p!("radius", "metres", "10", "centre-to-vertex distance"),
        ],
    },
    Kind {
        name: "star",
        doc: "outline of a star, evenly spread, points on tips and notches",
        params: &[
            p!("points", "integer", "5", "number of tips (>= 2)"),
            p!("radius", "metres", "10", "centre-to-tip distance"),
            p!(
                "inner_ratio",
                "number",
                "0.4",
                "notch radius / tip radius (0..1)"
            ),
        ],
    },
    Kind {
        name: "grid",
        doc: "square lattice of exactly n points; a short last row is centred",
        params: &[
            p!("spacing", "metres", "2", "distance between neighbours"),
            p!(
                "width",
                "metres",
                "-",
                "extent of a full row (instead of spacing)"
            ),
            p!("columns", "integer", "ceil(sqrt(n))", "drones per row"),
        ],
    },
    Kind {
        name: "rectangle",
        doc: "outline (or filled area) of a rectangle",
        params: &[
            p!("width", "metres", "20", "extent along x"),
            p!("height", "metres", "10", "extent along y"),
            p!(
                "fill",
                "bool",
                "false",
                "spread over the area instead of the outline"
            ),
        ],
    },
    Kind {
        name: "heart",
        doc: "heart curve sampled by arc length, symmetric for every n",
        params: &[p!("size", "metres", "10", "half-width")],
    },
    Kind {
        name: "sphere",
        doc: "Fibonacci lattice on a sphere (equal area per drone)",
        params: &[p!("radius", "metres", "10", "radius")],
    },
    Kind {
        name: "helix",
        doc: "points evenly along a helix about z",
        params: &[
            p!("radius", "metres", "5", "radius"),
            p!("height", "metres", "10", "bottom-to-top height"),
            p!("turns", "number", "3", "number of turns"),
        ],
    },
    Kind {
        name: "cube",
        doc: "cube surface or edges, blue-noise spread",
        params: &[
            p!("size", "metres", "10", "edge length"),
            p!("variant", "surface|edges", "surface", "where the points go"),
        ],
    },
    Kind {
        name: "box",
        doc: "box surface or edges, blue-noise spread",
        params: &[
            p!("size", "[x, y, z] metres", "[20, 10, 10]", "edge lengths"),
            p!("variant", "surface|edges", "surface", "where the points go"),
        ],
    },
    Kind {
        name: "text",
        doc: "text in a single-stroke Hershey font, points along the strokes",
        params: &[
            p!(
                "text",
                "string",
                "required",
                "the text; \\n starts a new line"
            ),
            p!("height", "metres", "5", "capital height"),
            p!(
                "spacing",
                "number",
                "0.3",
                "gap between letters, fraction of height"
            ),
            p!(
                "line_spacing",
                "number",
                "1.6",
                "baseline distance, multiple of height"
            ),
            p!("align", "left|center|right", "center", "line alignment"),
            p!(
                "font",
                "string",
                "romans",
                "romans romand romant romanc scripts scriptc italicc greeks cyrilc gotheng"
            ),
        ],
    },
    Kind {
        name: "logo",
        doc: "PNG logo: points spread over its dark (or chosen-colour) pixels",
        params: &[
            p!(
                "image",
                "path",
                "required",
                "PNG file, relative to the show file"
            ),
            p!("width", "metres", "20", "width in the world"),
            p!(
                "threshold",
                "number",
                "0.5",
                "keep pixels darker than this luminance (0..1)"
            ),
            p!(
                "color",
                "#rrggbb",
                "-",
                "keep pixels of this colour instead"
            ),
            p!(
                "tolerance",
                "number",
                "60",
                "RGB distance from color that still counts"
            ),
        ],
    },
    Kind {
        name: "svg",
        doc: "SVG logo: points along its paths (or over their filled area)",
        params: &[
            p!(
                "file",
                "path",
                "required",
                "SVG file, relative to the show file"
            ),
            p!("width", "metres", "20", "width in the world"),
            p!(
                "fill",
                "bool",
                "false",
                "spread over the inside (even-odd rule)"
            ),
        ],
    },
    Kind {
        name: "points",
        doc: "custom points from CSV (x,y,z header) or JSON ([[x,y,z],...])",
        params: &[p!(
            "file",
            "path",
            "required",
            "point file, relative to the show file; extra points are thinned"
        )],
    },
    Kind {
        name: "union",
        doc: "several patterns at once, drones shared by count or for even spacing",
        params: &[
            p!(
                "parts",
                "array of patterns",
                "required",
                "sub-patterns, each with optional count and transform"
            ),
            p!("split", "even|count", "even", "how drones are shared"),
        ],
    },
    Kind {
        name: "stack",
        doc: "patterns stacked in z layers, centred",
        params: &[
            p!(
                "layers",
                "array of patterns",
                "required",
                "layers, bottom first"
            ),
            p!("gap", "metres", "5", "vertical distance between layers"),
            p!("split", "even|count", "even", "how drones are shared"),
        ],
    },
];

/// Keys every pattern node accepts, with their meaning.
pub const NODE_PARAMS: &[Param] = &[
    p!(
        "count",
        "integer",
        "-",
        "drones for this part inside a union or stack"
    ),
    p!(
        "translate",
        "[x, y, z] metres",
        "[0, 0, 0]",
        "offset, applied last"
    ),
    p!("yaw", "radians", "0", "rotation about z (or yaw_deg)"),
    p!("pitch", "radians", "0", "rotation about y (or pitch_deg)"),
    p!("roll", "radians", "0", "rotation about x (or roll_deg)"),
    p!("scale", "number", "1", "uniform scale, applied first"),
    p!("mirror", "x|y|z", "-", "flip that axis"),
];

/// The kind names, in catalog order.
pub fn kind_names() -> Vec<&'static str> {
    KINDS.iter().map(|k| k.name).collect()
}

/// The catalog entry of a kind.
pub fn kind(name: &str) -> Option<&'static Kind> {
    KINDS.iter().find(|k| k.name == name)
}
