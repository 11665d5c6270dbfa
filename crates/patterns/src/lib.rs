//! The formation pattern library: a spec and a drone count in, exactly that many evenly spaced
//! points out.
//!
//! Points are metres in a pattern frame centred on the origin (ENU: x east, y north, z up);
//! planar patterns lie in the xy plane and a [`Transform`] or the show's placement turns them.
//! Sampling is even by construction — curves by arc length, surfaces by area, everything else by
//! farthest-point (blue-noise) sampling — and every [`Formation`] reports the minimum spacing it
//! achieved.
//!
//! ```
//! use aeroswarm_patterns::{formation, NoAssets, PatternNode, Shape};
//! let node = PatternNode::new(Shape::Circle { radius: Some(10.0) });
//! let f = formation(&node, 20, &NoAssets).unwrap();
//! assert_eq!(f.points.len(), 20);
//! assert!((f.min_spacing_m - 2.0 * 10.0 * (std::f64::consts::PI / 20.0).sin()).abs() < 1e-9);
//! ```
//!
//! This crate does no IO: file-backed shapes (logos, SVG, point lists) get their data through
//! [`Assets`], which the show crate implements.

pub mod assets;
pub mod catalog;
pub mod error;
pub mod fps;
pub mod generate;
pub mod poisson;
pub mod sample;
pub mod spec;
pub mod text;
pub mod transform;

pub use assets::{Assets, Bitmap, Drawing, NoAssets};
pub use error::PatternError;
pub use generate::{Formation, Measure, build, formation, measure};
pub use spec::{Align, CubeVariant, MirrorAxis, PatternNode, Shape, Split, Transform};
