//! The grid types, the lidar and the log-odds mapper.

/// A pose in the plane: position (m) and heading (rad).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Pose2 {
    /// East (m).
    pub x: f64,
    /// North (m).
    pub y: f64,
    /// Heading (rad).
    pub theta: f64,
}

impl Pose2 {
    /// `self ∘ p`: `p` given in this pose's frame, expressed in the parent frame.
    pub fn apply(&self, px: f64, py: f64) -> (f64, f64) {
        let (s, c) = self.theta.sin_cos();
        (self.x + c * px - s * py, self.y + s * px + c * py)
    }

    /// `self ∘ other`: the pose `other` (given in this pose's frame) in the parent frame.
    pub fn compose(&self, other: &Pose2) -> Pose2 {
        let (x, y) = self.apply(other.x, other.y);
        Pose2 {
            x,
            y,
            theta: self.theta + other.theta,
        }
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Pose2 {
        let (s, c) = self.theta.sin_cos();
        Pose2 {
            x: -(c * self.x + s * self.y),
            y: -(-s * self.x + c * self.y),
            theta: -self.theta,
        }
    }
}

/// An occupancy grid, as `nav_msgs/OccupancyGrid`: cell `(i, j)` (column, row) covers
/// `origin ∘ [(i, i+1) × (j, j+1)] · resolution`; `data[j · width + i]` is `-1` (unknown) or an
/// occupancy probability in percent.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Cells per row.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Cell size (m).
    pub resolution: f64,
    /// Pose of cell (0, 0)'s corner in the world.
    pub origin: Pose2,
    /// Row-major cells.
    pub data: Vec<i8>,
}

impl Grid {
    /// An all-unknown grid.
    pub fn unknown(width: usize, height: usize, resolution: f64, origin: Pose2) -> Grid {
        Grid {
            width,
            height,
            resolution,
            origin,
            data: vec![-1; width * height],
        }
    }

    /// The cell holding world point `(x, y)`, if inside.
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let (lx, ly) = self.origin.inverse().apply(x, y);
        let (i, j) = (
            (lx / self.resolution).floor(),
            (ly / self.resolution).floor(),
        );
        if i >= 0.0 && j >= 0.0 && (i as usize) < self.width && (j as usize) < self.height {
            Some((i as usize, j as usize))
        } else {
            None
        }
    }

    /// The world position of cell `(i, j)`'s centre.
    pub fn centre(&self, i: usize, j: usize) -> (f64, f64) {
        self.origin.apply(
            (i as f64 + 0.5) * self.resolution,
            (j as f64 + 0.5) * self.resolution,
        )
    }

    /// The value at a world point (`-1` outside).
    pub fn at(&self, x: f64, y: f64) -> i8 {
        self.cell_of(x, y)
            .map_or(-1, |(i, j)| self.data[j * self.width + i])
    }
}

/// One lidar sweep (`sensor_msgs/LaserScan`-like): ranges at evenly spaced angles.
#[derive(Debug, Clone, PartialEq)]
pub struct Scan {
    /// First beam's angle in the sensor frame (rad).
    pub angle_min: f64,
    /// Angle between beams (rad).
    pub angle_increment: f64,
    /// Longest range (m); a beam that hits nothing reports it.
    pub range_max: f64,
    /// Measured ranges (m).
    pub ranges: Vec<f64>,
}

/// Ray-casts a sweep of `beams` beams over 360° from `pose` in a ground-truth `world` (cells
/// ≥ 50 % are walls), stepping a quarter cell along each beam.
pub fn cast_scan(world: &Grid, pose: Pose2, beams: usize, range_max: f64) -> Scan {
    let inc = std::f64::consts::TAU / beams as f64;
    let step = world.resolution / 4.0;
    let ranges = (0..beams)
        .map(|b| {
            let a = pose.theta + b as f64 * inc;
            let (s, c) = a.sin_cos();
            let mut r = 0.0;
            while r < range_max {
                if world.at(pose.x + c * r, pose.y + s * r) >= 50 {
                    return r;
                }
                r += step;
            }
            range_max
        })
        .collect();
    Scan {
        angle_min: 0.0,
        angle_increment: inc,
        range_max,
        ranges,
    }
}

/// A log-odds occupancy map under construction.
#[derive(Debug, Clone, PartialEq)]
pub struct LogOdds {
    /// The grid's geometry (its `data` is not used).
    pub frame: Grid,
    /// Log-odds per cell; 0 is "never observed" together with `seen == false`.
    pub l: Vec<f32>,
    /// Whether a beam ever touched the cell.
    pub seen: Vec<bool>,
    /// Log-odds added by a hit.
    pub hit: f32,
    /// Log-odds added by a pass-through.
    pub miss: f32,
}

impl LogOdds {
    /// An empty map with `frame`'s geometry.
    pub fn new(frame: Grid) -> LogOdds {
        let n = frame.width * frame.height;
        LogOdds {
            frame,
            l: vec![0.0; n],
            seen: vec![false; n],
            hit: 0.85,
            miss: -0.4,
        }
    }

    /// Integrates one sweep taken at `pose`: cells along each beam are free, the end cell (when
    /// the beam hit something before `range_max`) occupied.
    pub fn integrate(&mut self, pose: Pose2, scan: &Scan) {
        let f = &self.frame;
        let step = f.resolution / 2.0;
        for (b, &r) in scan.ranges.iter().enumerate() {
            let a = pose.theta + scan.angle_min + b as f64 * scan.angle_increment;
            let (s, c) = a.sin_cos();
            let mut last = None;
            let mut d = 0.0;
            while d < r - f.resolution * 0.5 {
                if let Some((i, j)) = f.cell_of(pose.x + c * d, pose.y + s * d) {
                    let k = j * f.width + i;
                    if last != Some(k) {
                        self.l[k] += self.miss;
                        self.seen[k] = true;
                        last = Some(k);
                    }
                }
                d += step;
            }
            if r < scan.range_max
                && let Some((i, j)) = f.cell_of(pose.x + c * r, pose.y + s * r)
            {
                let k = j * f.width + i;
                self.l[k] += self.hit;
                self.seen[k] = true;
            }
        }
    }

    /// The map as an occupancy grid: unseen cells `-1`, the rest `100 · p`.
    pub fn to_grid(&self) -> Grid {
        let mut g = self.frame.clone();
        g.data = self
            .l
            .iter()
            .zip(&self.seen)
            .map(|(&l, &seen)| {
                if seen {
                    (100.0 / (1.0 + (-l).exp())).round() as i8
                } else {
                    -1
                }
            })
            .collect();
        g
    }
}

/// Log-odds of an occupancy percentage (`None` for unknown).
pub fn logit(v: i8) -> Option<f32> {
    if v < 0 {
        return None;
    }
    let p = (v as f32 / 100.0).clamp(0.01, 0.99);
    Some((p / (1.0 - p)).ln())
}
