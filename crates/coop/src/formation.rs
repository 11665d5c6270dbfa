//! Ground-robot formations (the second seed's `FormationController`): unicycle robots hold a
//! triangle, line or circle about a centre that drives and turns, as a virtual structure. The
//! body points come from the same shapes the drones use (the leader–follower offsets for line
//! and triangle, an even circle); each robot tracks its point with Kanayama's law from
//! `aeroswarm-control`, whose commands are the seed's `cmd_vel` (linear x, angular z).

use aeroswarm_control::formation::leader_follower::offsets;
use aeroswarm_control::formation::virtual_structure::unicycle::{Gains, Pose, advance, command};
use aeroswarm_control::formation::virtual_structure::{Frame, reference};
use aeroswarm_types::Vec3;

/// A ground formation's shape.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    /// A file behind the first robot.
    Line,
    /// Rows widening behind the first robot.
    Triangle,
    /// An even ring.
    Circle,
}

/// Body points (m, formation frame, x forward) of `n` robots `spacing` apart, centred on the
/// formation's centroid so the centre is the formation's middle.
pub fn body(shape: Shape, n: usize, spacing: f64) -> Vec<Vec3> {
    let pts: Vec<Vec3> = match shape {
        Shape::Circle => {
            let r = if n > 1 {
                spacing / (2.0 * (std::f64::consts::PI / n as f64).sin())
            } else {
                0.0
            };
            (0..n)
                .map(|k| {
                    let a = std::f64::consts::TAU * k as f64 / n as f64;
                    Vec3::new(r * a.cos(), r * a.sin(), 0.0)
                })
                .collect()
        }
        Shape::Line | Shape::Triangle => {
            let kind = if shape == Shape::Line {
                "line"
            } else {
                "triangle"
            };
            let mut v = vec![Vec3::zeros()];
            v.extend(offsets(kind, n.saturating_sub(1), spacing).unwrap_or_default());
            v
        }
    };
    let c = pts.iter().sum::<Vec3>() / pts.len().max(1) as f64;
    pts.into_iter().map(|p| p - c).collect()
}

/// The outcome of driving a formation.
#[derive(Debug, Clone, PartialEq)]
pub struct Driven {
    /// Worst distance of any robot from its point, per second (m).
    pub worst_error_m: Vec<f64>,
    /// Final poses.
    pub poses: Vec<Pose>,
}

/// The formation centre at `t`: along a circle of `radius_m` at `speed_mps` from the origin,
/// heading east at the start and turning with the circle.
fn centre_at(radius_m: f64, speed_mps: f64, t: f64) -> Frame {
    let w = speed_mps / radius_m;
    Frame {
        centre: Vec3::new(
            radius_m * (w * t).sin(),
            radius_m * (1.0 - (w * t).cos()),
            0.0,
        ),
        velocity: Vec3::new(speed_mps * (w * t).cos(), speed_mps * (w * t).sin(), 0.0),
        yaw: w * t,
        yaw_rate: w,
        scale: 1.0,
        scale_rate: 0.0,
    }
}

/// A ground run: the shape held, its spacing, the circle the centre drives and for how long.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundRun {
    /// The shape.
    pub shape: Shape,
    /// Distance between neighbours (m).
    pub spacing_m: f64,
    /// Radius of the centre's circle (m).
    pub radius_m: f64,
    /// The centre's speed (m/s).
    pub speed_mps: f64,
    /// Simulated seconds.
    pub seconds: f64,
}

/// Drives `starts` through `course` (the centre turning with its circle) at 100 Hz.
pub fn drive(course: &GroundRun, starts: &[Pose]) -> Driven {
    let mut worst = Vec::new();
    let poses = run(course, starts, &mut |s| {
        if s.step % 100 == 0 {
            worst.push(s.worst_error_m);
        }
    });
    Driven {
        worst_error_m: worst,
        poses,
    }
}

/// One 100 Hz step of a ground run, as [`run`] hands it out.
#[derive(Debug, Clone, Copy)]
pub struct Step<'a> {
    /// Step number (100 a second).
    pub step: usize,
    /// Time (s).
    pub t: f64,
    /// The formation frame at `t`.
    pub frame: &'a Frame,
    /// Every robot's pose at `t`, and the command it then takes (m/s, rad/s).
    pub robots: &'a [(Pose, f64, f64)],
    /// Worst distance of any robot from its point (m).
    pub worst_error_m: f64,
}

/// Drives `starts` as [`drive`] does, handing every step to `each`; the final poses.
pub fn run(course: &GroundRun, starts: &[Pose], each: &mut dyn FnMut(&Step)) -> Vec<Pose> {
    let b = body(course.shape, starts.len(), course.spacing_m);
    let mut poses = starts.to_vec();
    let g = Gains::default();
    let dt = 0.01;
    let steps = (course.seconds / dt).round() as usize;
    let mut robots = Vec::with_capacity(poses.len());
    for k in 0..steps {
        let t = k as f64 * dt;
        let frame = centre_at(course.radius_m, course.speed_mps, t);
        let mut err = 0.0f64;
        robots.clear();
        for (p, bp) in poses.iter().zip(&b) {
            let r = reference(&frame, *bp);
            err = err.max(((r.position.x - p.x).powi(2) + (r.position.y - p.y).powi(2)).sqrt());
            let (v, om) = command(p, &r, &g);
            robots.push((*p, v, om));
        }
        each(&Step {
            step: k,
            t,
            frame: &frame,
            robots: &robots,
            worst_error_m: err,
        });
        for (p, (_, v, om)) in poses.iter_mut().zip(&robots) {
            advance(p, *v, *om, dt);
        }
    }
    poses
}

/// Where `n` robots start a ground run: a row 1.5 m apart, 3 m south of the centre's start,
/// facing east (deterministic, so a run is the same every time).
pub fn row_starts(n: usize) -> Vec<Pose> {
    (0..n)
        .map(|i| Pose {
            x: -1.5 * (n as f64 - 1.0) / 2.0 + 1.5 * i as f64,
            y: -3.0,
            theta: 0.0,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn robots_reach_and_hold_each_shape_about_a_moving_centre() {
        for shape in [Shape::Triangle, Shape::Line, Shape::Circle] {
            let starts: Vec<Pose> = (0..6)
                .map(|i| Pose {
                    x: -4.0 + 1.3 * i as f64,
                    y: -3.0 + 0.7 * (i % 3) as f64,
                    theta: 0.4 * i as f64,
                })
                .collect();
            let course = GroundRun {
                shape,
                spacing_m: 2.0,
                radius_m: 15.0,
                speed_mps: 0.3,
                seconds: 90.0,
            };
            let d = drive(&course, &starts);
            let late = &d.worst_error_m[60..];
            let hold = late.iter().copied().fold(0.0, f64::max);
            assert!(d.worst_error_m[0] > 1.0, "{shape:?} starts off its shape");
            assert!(
                hold < 0.1,
                "{shape:?}: worst error {hold} m over the last 30 s"
            );
            // The shape is the shape: spacing between neighbours in the body.
            let b = body(shape, 6, 2.0);
            let min = (0..6)
                .flat_map(|i| (i + 1..6).map(move |j| (i, j)))
                .map(|(i, j)| (b[i] - b[j]).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(
                (min - 2.0).abs() < 1e-9 || shape == Shape::Triangle && min > 1.9,
                "{shape:?}: {min}"
            );
        }
    }
}
