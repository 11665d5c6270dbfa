//! Why a mission step failed, in three kinds the command line maps to its exit codes.

use std::path::PathBuf;

/// A mission step that failed.
#[derive(Debug, thiserror::Error)]
pub enum MissionError {
    /// Input that cannot be used (a file that does not parse or check, a show the planner
    /// refuses): the message says where and what.
    #[error("{0}")]
    Invalid(String),
    /// An output that could not be written.
    #[error("cannot write `{}`: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// Trajectories that do not certify, or a folder whose certificate is not the one of its
    /// trajectories: nothing may fly or be exported from it.
    #[error("{0}")]
    Uncertified(String),
}

impl MissionError {
    /// A write of `path` that failed.
    pub fn write(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        MissionError::Write {
            path: path.into(),
            source,
        }
    }
}
