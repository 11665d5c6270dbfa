//! What patterns need from files, without doing any IO here.
//!
//! Logos, SVG drawings and point lists live in files; the show crate reads and decodes them and
//! hands them over through the [`Assets`] trait, so this crate stays pure geometry.

use aeroswarm_types::Vec3;
use std::sync::Arc;

/// A decoded raster image, row-major from the top-left pixel.
#[derive(Debug, Clone, PartialEq)]
pub struct Bitmap {
    /// Pixels per row.
    pub width: u32,
    /// Number of rows.
    pub height: u32,
    /// `width · height` RGBA pixels, row-major from the top-left.
    pub rgba: Vec<[u8; 4]>,
}

/// A flattened vector drawing: polylines in the drawing's own units, y pointing down as in SVG.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Drawing {
    /// Each path: its vertices and whether it is closed.
    pub paths: Vec<(Vec<[f64; 2]>, bool)>,
}

/// Source of file-backed pattern data. Paths are as written in the pattern spec.
pub trait Assets {
    /// The raster image at `path`.
    fn bitmap(&self, path: &str) -> Result<Arc<Bitmap>, String>;
    /// The vector drawing at `path`.
    fn drawing(&self, path: &str) -> Result<Arc<Drawing>, String>;
    /// The point list at `path` (metres, ENU).
    fn points(&self, path: &str) -> Result<Arc<Vec<Vec3>>, String>;
}

/// An [`Assets`] with no files: every file-backed pattern fails with a clear message.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoAssets;

impl Assets for NoAssets {
    fn bitmap(&self, path: &str) -> Result<Arc<Bitmap>, String> {
        Err(format!("no file access here to read `{path}`"))
    }
    fn drawing(&self, path: &str) -> Result<Arc<Drawing>, String> {
        Err(format!("no file access here to read `{path}`"))
    }
    fn points(&self, path: &str) -> Result<Arc<Vec<Vec3>>, String> {
        Err(format!("no file access here to read `{path}`"))
    }
}
