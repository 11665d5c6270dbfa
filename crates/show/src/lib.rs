//! Show files: the versioned TOML (or JSON) format that describes a whole drone show, and the
//! checks that run before anything is planned.
//!
//! A show holds a fleet size, a start layout, limits and a sequence of formations, each a
//! pattern (from [`aeroswarm_patterns`]) with a placement, a transition duration and a hold.
//! [`load`] parses with source positions and reports every problem as a [`Diagnostic`] with
//! `file:line:column`; a loaded [`Show`] has every formation placed in the world and checked.
//! The format is specified in `docs/show-format.md`.
//!
//! This crate is the file-format adapter: it reads files (shows, PNGs, SVGs, point lists) and
//! writes outputs atomically ([`io::write_atomic`]); the maths crates never touch the filesystem.

pub mod assets;
pub mod diag;
pub mod fleet;
pub mod io;
pub mod load;
pub mod model;
mod motion;
pub mod parking;
pub mod source;

pub use assets::FileAssets;
pub use diag::{Diagnostic, Severity};
pub use load::{
    Effect, Formation, Heading, Light, Limits, Loaded, Show, ShowError, Volumes, clock, extent,
    load, load_str, load_volumes, mix, parse_file,
};
pub use model::{Axis, Duration, EffectKind, FORMAT_VERSION, LightTransition, ShowFile};
